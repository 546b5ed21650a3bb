/*
 * knn-exact.c - the exact search: a brute-force scan organised as matrix
 * products (knn.c says why the rows are centred and a few more candidates
 * kept), a block of SUB_QUERIES queries at a time on the thread pool.
 */
#include <stdlib.h>

#include "boot/knn-internal.h"
#include "la/mb-la.h"

#define CHUNK_ROWS 1024    /* data rows in one sgemm */
#define EXTRA_CANDIDATES 8 /* kept beyond 2k by the scan, see knn.c */

/* The data mean and the squared norms of the centred rows. */
void
knn_exact_build(struct mb_knn *idx)
{
	const float *data = idx->data;
	size_t m = idx->m;
	int dim = idx->dim;
	idx->mean = mb_calloc((size_t)dim, sizeof *idx->mean);
	idx->norm2 = mb_mallocarray(m, sizeof *idx->norm2);
	for (size_t i = 0; i < m; i++)
		for (int j = 0; j < dim; j++)
			idx->mean[j] += data[i * (size_t)dim + (size_t)j];
	for (int j = 0; j < dim; j++)
		idx->mean[j] /= (double)m;
	for (size_t i = 0; i < m; i++) {
		double s = 0;
		for (int j = 0; j < dim; j++) {
			float c = (float)(data[i * (size_t)dim + (size_t)j] - idx->mean[j]);
			s += (double)c * c;
		}
		idx->norm2[i] = (float)s;
	}
}

struct exact_search {
	const struct mb_knn *idx;
	const float *queries;
	size_t nq;
	int k, keep; /* asked for, kept while scanning */
	int32_t *nbr;
	float *dist;
};

/* a thread's buffers, for one block at a time */
struct exact_scratch {
	float *qc, *qn, *chunk, *prod, *cd;
	int32_t *ci;
	int *count;
	struct candidate *cand;
};

static void *
exact_scratch_new(void *ctx)
{
	const struct exact_search *job = ctx;
	size_t ud = (size_t)job->idx->dim, keep = (size_t)job->keep;
	size_t nq = SUB_QUERIES, nc = (size_t)SUB_QUERIES * keep;
	struct exact_scratch *x;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *x) +
		mb_arena_size(nq * ud, sizeof *x->qc) + mb_arena_size(nq, sizeof *x->qn) +
		mb_arena_size((size_t)CHUNK_ROWS * ud, sizeof *x->chunk) +
		mb_arena_size(nq * CHUNK_ROWS, sizeof *x->prod) + mb_arena_size(nc, sizeof *x->cd) +
		mb_arena_size(nc, sizeof *x->ci) + mb_arena_size(nq, sizeof *x->count) +
		mb_arena_size(keep, sizeof *x->cand));
	x = mb_arena_take(&a, 1, sizeof *x);
	x->qc = mb_arena_take(&a, nq * ud, sizeof *x->qc);
	x->qn = mb_arena_take(&a, nq, sizeof *x->qn);
	x->chunk = mb_arena_take(&a, (size_t)CHUNK_ROWS * ud, sizeof *x->chunk);
	x->prod = mb_arena_take(&a, nq * CHUNK_ROWS, sizeof *x->prod);
	x->cd = mb_arena_take(&a, nc, sizeof *x->cd);
	x->ci = mb_arena_take(&a, nc, sizeof *x->ci);
	x->count = mb_arena_take(&a, nq, sizeof *x->count);
	x->cand = mb_arena_take(&a, keep, sizeof *x->cand);
	return x;
}

/* Sub-block sb of the queries against every chunk of data rows. */
static void
exact_block(void *ctx, int sb, void *scratch)
{
	const struct exact_search *job = ctx;
	struct exact_scratch *x = scratch;
	const struct mb_knn *idx = job->idx;
	int dim = idx->dim, keep = job->keep;
	size_t m = idx->m, ud = (size_t)dim;
	float *qc = x->qc, *qn = x->qn, *chunk = x->chunk, *prod = x->prod, *cd = x->cd;
	int32_t *ci = x->ci;
	int *count = x->count;
	struct candidate *cand = x->cand;
	size_t q0 = (size_t)sb * SUB_QUERIES;
	int nb = (int)(job->nq - q0 < SUB_QUERIES ? job->nq - q0 : SUB_QUERIES);
	for (int i = 0; i < nb; i++) {
		double s = 0;
		for (int j = 0; j < dim; j++) {
			float c = (float)(job->queries[(q0 + (size_t)i) * ud + (size_t)j] -
				idx->mean[j]);
			qc[(size_t)i * ud + (size_t)j] = c;
			s += (double)c * c;
		}
		qn[i] = (float)s;
		count[i] = 0;
	}
	for (size_t c0 = 0; c0 < m; c0 += CHUNK_ROWS) {
		int nr = (int)(m - c0 < CHUNK_ROWS ? m - c0 : CHUNK_ROWS);
		for (int r = 0; r < nr; r++)
			for (int j = 0; j < dim; j++)
				chunk[(size_t)r * ud + (size_t)j] =
					(float)(idx->data[(c0 + (size_t)r) * ud + (size_t)j] -
						idx->mean[j]);
		mb_sgemm(0, 1, nb, nr, dim, 1.0f, qc, dim, chunk, dim, 0.0f, prod, nr);
		for (int i = 0; i < nb; i++) {
			const float *pr = prod + (size_t)i * (size_t)nr;
			float *d = cd + (size_t)i * (size_t)keep;
			int32_t *ix = ci + (size_t)i * (size_t)keep;
			for (int r = 0; r < nr; r++) {
				float d2 = qn[i] + idx->norm2[c0 + (size_t)r] - 2 * pr[r];
				if (count[i] < keep || d2 < d[keep - 1])
					mb_knn_keep_best(d, ix, &count[i], keep, d2,
						(int32_t)(c0 + (size_t)r));
			}
		}
	}
	for (int i = 0; i < nb; i++) {
		size_t q = q0 + (size_t)i;
		knn_finish_query(idx, job->queries + q * ud, ci + (size_t)i * (size_t)keep,
			count[i], job->k, cand, job->nbr + q * (size_t)job->k,
			job->dist + q * (size_t)job->k);
	}
}

void
knn_exact_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	size_t keep = 2 * (size_t)k + EXTRA_CANDIDATES;
	if (keep > idx->m)
		keep = idx->m;
	struct exact_search job = { idx, queries, nq, k, (int)keep, nbr, dist };
	mb_run_blocks(&(struct mb_blocks){ (int)((nq + SUB_QUERIES - 1) / SUB_QUERIES), exact_block,
			      exact_scratch_new, free, &job },
		idx->opts.threads);
}
