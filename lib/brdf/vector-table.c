/*
 * vector-table.c - one vector per item of a representative table (by default the
 * BRDF vector) and all pairwise distances between them (mb-vector-table.h).
 *
 * Why threads and not BLAS for the distances: a Gram matrix (|a|^2 + |b|^2 -
 * 2 a.b) in single precision cancels catastrophically for the near-duplicates
 * that culling exists to find; summing squared differences never cancels.
 * The loops are tiled so that a block of vectors stays in cache while every
 * pair of it is visited.
 */
#include <math.h>
#include <pthread.h>
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-vector-table.h"

/* consecutive items of a block, so that items sharing a base reuse its load */
#define ITEMS_PER_GRAB 8
#define TILE 16    /* items per side of a distance tile */
#define CHUNK 4096 /* floats of each vector per pass over a tile */

/* ---- vectors ---- */

struct fill_job {
	struct mb_bvtable *t;
	const struct mbs_table *reps;
	struct mb_brdf_fields fields;
	const size_t *rep;
	const double *frames;
	mb_bvtable_fn *fn;
	const void *ctx;
	struct mb_brdfvec bv; /* when fn is NULL */
	pthread_mutex_t lock; /* for bad and msg */
	size_t bad;           /* first item that failed, SIZE_MAX: none */
	const char *msg;
};

/* a thread's prepared BRDF and the record it holds */
struct fill_scratch {
	struct mb_brdf b;
	size_t loaded; /* SIZE_MAX: none */
};

static void *
fill_scratch_new(void *arg)
{
	struct fill_job *j = arg;
	struct fill_scratch *x = mb_malloc(sizeof *x);
	mb_brdf_init(&x->b, j->fields.ndf_res);
	x->loaded = SIZE_MAX;
	return x;
}

static void
fill_scratch_free(void *p)
{
	struct fill_scratch *x = p;
	mb_brdf_free(&x->b);
	free(x);
}

static size_t
first_failure(struct fill_job *j)
{
	pthread_mutex_lock(&j->lock);
	size_t bad = j->bad;
	pthread_mutex_unlock(&j->lock);
	return bad;
}

/* The vectors of items [first, first + ITEMS_PER_GRAB).  The report is the
 * first bad item: a block after a known failure has nothing to add, one
 * before it still runs and may fail earlier. */
static void
fill_block(void *arg, int block, void *scratch)
{
	struct fill_job *j = arg;
	struct fill_scratch *x = scratch;
	struct mb_bvtable *t = j->t;
	size_t first = (size_t)block * ITEMS_PER_GRAB;
	size_t end = first + ITEMS_PER_GRAB < t->n ? first + ITEMS_PER_GRAB : t->n;
	if (first_failure(j) < first)
		return;
	for (size_t i = first; i < end; i++) {
		size_t r = j->rep ? j->rep[i] : i;
		const double *R = j->frames ? j->frames + 9 * i : NULL;
		float *out = t->vec + i * t->size;

		if (r != x->loaded) {
			const char *msg = mb_brdf_get(
				&x->b, &j->fields, mbs_table_record(j->reps, r));
			if (msg) {
				pthread_mutex_lock(&j->lock);
				if (i < j->bad) {
					j->bad = i;
					j->msg = msg;
				}
				pthread_mutex_unlock(&j->lock);
				x->loaded = SIZE_MAX;
				return;
			}
			x->loaded = r;
		}
		if (j->fn)
			j->fn(j->ctx, &x->b, R, out);
		else
			mb_brdfvec_fill(&j->bv, &x->b, R, out);
	}
}

static int
block_count(size_t n, const char *what)
{
	if (n > INT_MAX)
		mb_die("%zu %s: too many", n, what);
	return (int)n;
}

void
mb_bvtable_compute(struct mb_bvtable *t, const struct mbs_table *reps, size_t n, const size_t *rep,
	const double *frames, mb_bvtable_fn *fn, const void *ctx, size_t size, int no, int ni,
	int threads)
{
	struct fill_job job = { .t = t,
		.reps = reps,
		.rep = rep,
		.frames = frames,
		.fn = fn,
		.ctx = ctx,
		.bad = SIZE_MAX };

	memset(t, 0, sizeof *t);
	if (!rep)
		n = reps->n;
	for (size_t i = 0; rep && i < n; i++)
		if (rep[i] >= reps->n)
			mb_die("%s: item %zu refers to record %zu of %zu", reps->name, i + 1,
				rep[i] + 1, reps->n);
	mb_brdf_find_fields(&job.fields, &reps->hdr, reps->name);
	if (!fn) {
		mb_brdfvec_init(&job.bv, no > 0 ? no : MB_BRDFVEC_NO, ni > 0 ? ni : MB_BRDFVEC_NI);
		size = job.bv.size;
	}
	t->n = n;
	t->size = size;
	t->vec = mb_mallocarray(n ? n : 1, size * sizeof(float));
	pthread_mutex_init(&job.lock, NULL);
	mb_run_blocks(&(struct mb_blocks){ block_count((n + ITEMS_PER_GRAB - 1) / ITEMS_PER_GRAB,
						   "items"),
			      fill_block, fill_scratch_new, fill_scratch_free, &job },
		threads);
	pthread_mutex_destroy(&job.lock);
	if (!fn)
		mb_brdfvec_free(&job.bv);
	if (job.msg) {
		size_t r = rep ? rep[job.bad] : job.bad;
		mb_die("%s: record %zu: %s", reps->name, r + 1, job.msg);
	}
}

void
mb_bvtable_brdfvec(struct mb_bvtable *t, const struct mbs_table *reps, int no, int ni, int threads)
{
	mb_bvtable_compute(t, reps, reps->n, NULL, NULL, NULL, NULL, 0, no, ni, threads);
}

/* ---- distances ---- */

/* sum of squared differences: eight float partial sums over short runs (exact
 * enough: 32 terms each), folded into a double */
static double
sqdiff(const float *a, const float *b, size_t n)
{
	double total = 0;
	size_t k = 0;

	while (k + 256 <= n) {
		float s[8] = { 0 };
		for (size_t e = k; e < k + 256; e += 8)
			for (int q = 0; q < 8; q++) {
				float d = a[e + q] - b[e + q];
				s[q] += d * d;
			}
		total += ((double)s[0] + s[1]) + ((double)s[2] + s[3]) + ((double)s[4] + s[5]) +
			((double)s[6] + s[7]);
		k += 256;
	}
	for (; k < n; k++) {
		double d = (double)a[k] - b[k];
		total += d * d;
	}
	return total;
}

struct dist_job {
	struct mb_bvtable *t;
	size_t ntiles;
};

/* The distances of tile pair p: the pairs (ti, tj), ti <= tj, row by row. */
static void
dist_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct dist_job *j = arg;
	struct mb_bvtable *t = j->t;
	double acc[TILE][TILE];
	size_t p = (size_t)block, ti = 0, tj;
	while (p >= j->ntiles - ti)
		p -= j->ntiles - ti, ti++;
	tj = ti + p;
	size_t i0 = ti * TILE, j0 = tj * TILE;
	size_t ni = t->n - i0 < TILE ? t->n - i0 : TILE;
	size_t nj = t->n - j0 < TILE ? t->n - j0 : TILE;

	memset(acc, 0, sizeof acc);
	/* the same fixed chunking for every pair: the sum for (i, j) does
	 * not depend on which tile or thread computes it */
	for (size_t c = 0; c < t->size; c += CHUNK) {
		size_t len = t->size - c < CHUNK ? t->size - c : CHUNK;
		for (size_t a = 0; a < ni; a++)
			for (size_t b = 0; b < nj; b++) {
				size_t i = i0 + a, k = j0 + b;
				if (k <= i)
					continue;
				acc[a][b] += sqdiff(
					t->vec + i * t->size + c, t->vec + k * t->size + c, len);
			}
	}
	for (size_t a = 0; a < ni; a++)
		for (size_t b = 0; b < nj; b++) {
			size_t i = i0 + a, k = j0 + b;
			if (k < i)
				continue;
			double d = k == i ? 0 : acc[a][b];
			t->dist2[i * t->n + k] = d;
			t->dist2[k * t->n + i] = d;
		}
}

void
mb_bvtable_distances(struct mb_bvtable *t, int threads)
{
	struct dist_job job;
	size_t nn;

	if (mb_mul_overflow(t->n, t->n, &nn))
		mb_die("%zu items: too many for a distance matrix", t->n);
	free(t->dist2);
	t->dist2 = mb_mallocarray(nn ? nn : 1, sizeof(double));
	job.t = t;
	job.ntiles = (t->n + TILE - 1) / TILE;
	mb_run_blocks(
		&(struct mb_blocks){ block_count(job.ntiles * (job.ntiles + 1) / 2, "tile pairs"),
			dist_block, NULL, NULL, &job },
		threads);
}

void
mb_bvtable_drop_vectors(struct mb_bvtable *t)
{
	free(t->vec);
	t->vec = NULL;
}

void
mb_bvtable_free(struct mb_bvtable *t)
{
	free(t->vec);
	free(t->dist2);
	memset(t, 0, sizeof *t);
}

static int
cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

double
mb_bvtable_mean_knn_dist(const struct mb_bvtable *t, size_t k)
{
	size_t n = t->n;
	double sum = 0, *row;

	if (n < 2 || k < 1)
		return 0;
	if (k > n - 1)
		k = n - 1;
	row = mb_mallocarray(n - 1, sizeof(double));
	for (size_t i = 0; i < n; i++) {
		size_t m = 0;
		for (size_t j = 0; j < n; j++)
			if (j != i)
				row[m++] = mb_bvtable_d2(t, i, j);
		if (k == 1) {
			double best = row[0];
			for (size_t q = 1; q < m; q++)
				if (row[q] < best)
					best = row[q];
			sum += sqrt(best);
		} else {
			qsort(row, m, sizeof *row, cmp_double);
			sum += sqrt(row[k - 1]);
		}
	}
	free(row);
	return sum / n;
}

void
mb_bvtable_parse_res(const char *s, int *no, int *ni)
{
	double v[2];

	if (mb_opt_reals(s, v, 2, 1, 64, "-b") != 2 || v[0] != floor(v[0]) || v[1] != floor(v[1]))
		mb_usage_error("-b: '%s' is not two integers no,ni in [1, 64]", s);
	*no = (int)v[0];
	*ni = (int)v[1];
}
