/*
 * reps.c - the representatives of mb-synth (paper sec. 5.1): M distinct
 * texels of the virtual sample, drawn by a seeded shuffle, each tabulated as
 * a representative record at the NDF resolution asked for.
 */
#include <stdint.h>
#include <stdlib.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-truth.h"
#include "sim/mb-sim.h"

struct reps_ctx {
	const struct mb_sim_sample *s;
	const size_t *texel;
	int ndf_res;
	const struct mb_brdf_fields *f;
	size_t record_size;
	unsigned char *out; /* M records */
	int local;          /* lobe angle removed */
};

static void
reps_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct reps_ctx *r = arg;
	struct mb_brdf b;
	struct mb_truth t = r->s->texel[r->texel[block]];
	if (t.kind != MB_TRUTH_MICROFACET)
		mb_die("texel %zu,%zu: truth kind %s has no representative (mb's model cannot "
		       "represent it; leave reps out of -w, or take them from the probe)",
			r->texel[block] % (size_t)r->s->width,
			r->texel[block] / (size_t)r->s->width, mb_truth_kind_name(t.kind));
	if (r->local) /* as a probe on the texel sees it, in its own frame */
		t.ndf.angle = 0;
	mb_truth_brdf(&t, r->ndf_res, &b);
	mb_brdf_put(&b, r->f, r->out + (size_t)block * r->record_size);
	mb_brdf_free(&b);
}

unsigned char *
mb_sim_reps(const struct mb_sim_sample *s, size_t m, int ndf_res, int local, uint64_t seed,
	const struct mb_brdf_fields *f, size_t record_size, int threads)
{
	size_t ntex = (size_t)s->width * s->height, *perm;
	struct mb_rng rng;
	struct reps_ctx ctx;
	struct mb_blocks job;

	/* M distinct texels: the first M of a seeded Fisher-Yates shuffle */
	perm = mb_mallocarray(ntex, sizeof *perm);
	for (size_t k = 0; k < ntex; k++)
		perm[k] = k;
	mb_rng_seed(&rng, seed);
	for (size_t k = 0; k < m; k++) {
		size_t q = k + (size_t)mb_rng_below(&rng, ntex - k), tmp = perm[k];
		perm[k] = perm[q];
		perm[q] = tmp;
	}
	ctx = (struct reps_ctx){ s, perm, ndf_res, f, record_size, NULL, local };
	ctx.out = mb_calloc(m ? m : 1, record_size);
	job = (struct mb_blocks){ .nblocks = (int)m, .run = reps_block, .ctx = &ctx };
	mb_run_blocks(&job, threads);
	free(perm);
	return ctx.out;
}
