/*
 * keys.c - the key images of eq. 2 for mb-synth's virtual sample: each
 * texel's BRDF slice at o* under the light grid, times the lights' radiance
 * (one sgemm per block of texels), with optional noise that is seeded per
 * texel so that keys do not depend on the thread count.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "la/mb-la.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-truth.h"
#include "sim/mb-sim.h"

#define KEY_BLOCK 64 /* texels per block: the batch of one sgemm */

/* one thread's scratch, in one allocation that rgb owns */
struct keys_scratch {
	float *rgb;   /* 3 cells */
	float *slice; /* 3 channels x KEY_BLOCK x cells */
	float *prod;  /* KEY_BLOCK x N */
};

static void *
keys_scratch_new(void *arg)
{
	const struct mb_sim_keys *k = arg;
	size_t cells = k->L->cells, n = (size_t)k->L->n;
	struct keys_scratch *s = mb_malloc(sizeof *s);
	s->rgb = mb_mallocarray(3 * cells + 3 * KEY_BLOCK * cells + KEY_BLOCK * n, sizeof(float));
	s->slice = s->rgb + 3 * cells;
	s->prod = s->slice + 3 * KEY_BLOCK * cells;
	return s;
}

static void
keys_scratch_free(void *arg)
{
	struct keys_scratch *s = arg;
	free(s->rgb);
	free(s);
}

static void
keys_block(void *arg, int block, void *scr)
{
	struct mb_sim_keys *k = arg;
	struct keys_scratch *s = scr;
	const struct mb_sim_lights *L = k->L;
	size_t cells = L->cells, t0 = (size_t)block * KEY_BLOCK, nt;
	int n = L->n;
	double footprint = 2 * MB_PI / (double)cells;

	if (t0 >= k->count)
		return;
	nt = k->count - t0 < KEY_BLOCK ? k->count - t0 : KEY_BLOCK;
	for (size_t t = 0; t < nt; t++) {
		struct mb_truth_model b;
		mb_truth_prepare(&b, &k->s->texel[k->first + t0 + t], k->s->lib, k->truth_res);
		mb_truth_eval_lights(&b, L->view, cells, L->dirs, footprint, s->rgb);
		mb_truth_model_free(&b);
		for (int c = 0; c < 3; c++) {
			float *dst = s->slice + ((size_t)c * KEY_BLOCK + t) * cells;
			for (size_t q = 0; q < cells; q++)
				dst[q] = s->rgb[3 * q + c];
		}
	}
	for (int c = 0; c < 3; c++) {
		mb_sgemm(0, 1, (int)nt, n, (int)cells, 1, s->slice + (size_t)c * KEY_BLOCK * cells,
			(int)cells, k->light_matrix + (size_t)c * n * cells, (int)cells, 0, s->prod,
			n);
		for (size_t t = 0; t < nt; t++)
			for (int j = 0; j < n; j++)
				k->out[(t0 + t) * 3 * n + 3 * j + c] = s->prod[t * n + j];
	}
	if (k->noise > 0)
		for (size_t t = 0; t < nt; t++) {
			struct mb_rng rng;
			float *key = k->out + (t0 + t) * 3 * n;
			/* one stream per texel: the same noise for any thread count */
			mb_rng_seed(
				&rng, mb_sim_hash3(k->noise_seed, (int64_t)(k->first + t0 + t), 0));
			for (int q = 0; q < 3 * n; q++)
				key[q] = (float)(key[q] +
					k->noise * (fabs(key[q]) + 1e-3) * mb_rng_normal(&rng));
		}
}

void
mb_sim_keys_init(struct mb_sim_keys *k, const struct mb_sim_sample *s,
	const struct mb_sim_lights *L, int truth_res, double noise, uint64_t seed)
{
	size_t cells = L->cells;
	int n = L->n;
	double w0 = 2 * MB_PI / (double)cells;

	memset(k, 0, sizeof *k);
	k->s = s;
	k->L = L;
	k->truth_res = truth_res;
	k->noise = noise;
	k->noise_seed = seed;
	k->light_matrix = mb_mallocarray(3 * (size_t)n * cells, sizeof(float));
	for (int c = 0; c < 3; c++)
		for (int j = 0; j < n; j++)
			for (size_t q = 0; q < cells; q++)
				k->light_matrix[((size_t)c * n + j) * cells + q] =
					(float)(L->dirs[3 * q + 2] *
						L->radiance[3 * cells * j + 3 * q + c] * w0);
	k->out = mb_mallocarray(MB_SIM_KEYS_BATCH * 3 * (size_t)n, sizeof(float));
}

const float *
mb_sim_keys_batch(struct mb_sim_keys *k, size_t first, int threads)
{
	size_t ntex = (size_t)k->s->width * k->s->height, n3 = 3 * (size_t)k->L->n;
	struct mb_blocks job;

	k->first = first;
	k->count = ntex - first < MB_SIM_KEYS_BATCH ? ntex - first : MB_SIM_KEYS_BATCH;
	job = (struct mb_blocks){ .nblocks = (int)((k->count + KEY_BLOCK - 1) / KEY_BLOCK),
		.run = keys_block,
		.scratch_new = keys_scratch_new,
		.scratch_free = keys_scratch_free,
		.ctx = k };
	mb_run_blocks(&job, threads);
	for (size_t t = 0; t < k->count; t++)
		for (size_t q = 0; q < n3; q++)
			if (!isfinite(k->out[t * n3 + q]))
				mb_die("texel %zu: key not finite", first + t);
	return k->out;
}

void
mb_sim_keys_free(struct mb_sim_keys *k)
{
	free(k->light_matrix);
	free(k->out);
}
