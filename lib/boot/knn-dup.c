/*
 * knn-dup.c - exact duplicates among the data rows, so that the projected
 * forest indexes each distinct vector once (knn.c): rows hashed on the thread
 * pool, rows of equal hash compared.
 */
#include <stdlib.h>

#include "boot/knn-internal.h"

/* Exact duplicates: rows of equal hash are compared.  The hash runs 16
 * independent lanes over the row's bits, so that it vectorises; they are
 * held as two halves of 8 (see sum16 in knn-internal.h). */
struct row_hash {
	uint64_t hash;
	int32_t row;
};

typedef uint32_t words8 __attribute__((vector_size(8 * sizeof(uint32_t))));

KERNEL static uint64_t
hash_row(const float *v, int dim)
{
	words8 lo = { 1, 2, 3, 4, 5, 6, 7, 8 }, hi = { 9, 10, 11, 12, 13, 14, 15, 16 };
	int j = 0;
	for (; j + 16 <= dim; j += 16) {
		words8 x, y;
		memcpy(&x, v + j, sizeof x);
		memcpy(&y, v + j + 8, sizeof y);
		lo ^= x;
		hi ^= y;
		lo *= 0x9e3779b1u;
		hi *= 0x9e3779b1u;
		lo ^= lo >> 15;
		hi ^= hi >> 15;
	}
	uint64_t r = 0xcbf29ce484222325u;
	for (int l = 0; l < 16; l++)
		r = (r ^ (l < 8 ? lo[l] : hi[l - 8])) * 0x100000001b3u;
	for (; j < dim; j++) {
		uint32_t b;
		memcpy(&b, v + j, sizeof b);
		r = (r ^ b) * 0x100000001b3u;
	}
	return r ^ (r >> 31);
}

struct hash_job {
	const struct mb_knn *idx;
	struct row_hash *hashes;
};

static void
hash_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct hash_job *w = arg;
	size_t r0 = (size_t)block * ROW_BLOCK,
	       r1 = r0 + ROW_BLOCK < w->idx->m ? r0 + ROW_BLOCK : w->idx->m;
	for (size_t r = r0; r < r1; r++)
		w->hashes[r] = (struct row_hash){
			hash_row(w->idx->data + r * (size_t)w->idx->dim, w->idx->dim), (int32_t)r
		};
}

static int
by_hash(const void *pa, const void *pb)
{
	const struct row_hash *a = pa, *b = pb;
	if (a->hash != b->hash)
		return a->hash < b->hash ? -1 : 1;
	return (a->row > b->row) - (a->row < b->row);
}

/* pc->row (the lowest row of every distinct vector, ascending) and
 * pc->dup_next. */
void
knn_find_duplicates(struct mb_knn *idx)
{
	struct pca *pc = idx->pca;
	size_t m = idx->m, ud = (size_t)idx->dim;
	struct row_hash *h = mb_mallocarray(m, sizeof *h);
	struct hash_job w = { idx, h };
	mb_run_blocks(&(struct mb_blocks){ (int)((m + ROW_BLOCK - 1) / ROW_BLOCK), hash_block, NULL,
			      NULL, &w },
		idx->opts.threads);
	qsort(h, m, sizeof *h, by_hash);
	int32_t *leader = mb_mallocarray(m, sizeof *leader),
		*last = mb_mallocarray(m, sizeof *last);
	for (size_t i = 0; i < m; i++)
		leader[i] = -1;
	size_t nleaders = 0, nrun = 0, ndup = 0;
	int32_t *run = mb_mallocarray(m, sizeof *run); /* leaders of the current hash */
	for (size_t i = 0; i < m; i++) {
		if (i == 0 || h[i].hash != h[i - 1].hash)
			nrun = 0;
		int32_t r = h[i].row;
		size_t j = 0;
		while (j < nrun &&
			memcmp(idx->data + (size_t)run[j] * ud, idx->data + (size_t)r * ud,
				ud * sizeof(float)) != 0)
			j++;
		if (j < nrun) {
			leader[r] = run[j];
			ndup++;
		} else {
			run[nrun++] = r;
			leader[r] = r;
			nleaders++;
		}
	}
	free(run);
	free(h);
	pc->npoints = nleaders;
	pc->row = mb_mallocarray(nleaders, sizeof *pc->row);
	size_t n = 0;
	if (ndup) {
		pc->dup_next = mb_mallocarray(m, sizeof *pc->dup_next);
		for (size_t r = 0; r < m; r++)
			pc->dup_next[r] = -1;
	}
	/* rows ascending: each joins the end of its leader's chain */
	for (size_t r = 0; r < m; r++) {
		if (leader[r] == (int32_t)r) {
			pc->row[n++] = (int32_t)r;
			last[r] = (int32_t)r;
		} else {
			pc->dup_next[last[leader[r]]] = (int32_t)r;
			last[leader[r]] = (int32_t)r;
		}
	}
	free(leader);
	free(last);
}
