/*
 * knn-projected.c - the building of the forest over principal components
 * (knn.c): the components, the distinct vectors' points (projected on the
 * thread pool), the trees, and each leaf's points laid out to be scanned in
 * one pass.
 */
#include <math.h>
#include <stdlib.h>

#include "boot/knn-internal.h"

#define PCA_LEAF_SIZE 16 /* points of a leaf, at most LANES (scan_leaf) */
_Static_assert(PCA_LEAF_SIZE <= LANES, "a leaf's first chunks are one block of LANES x LANES");

struct project_job {
	const struct mb_knn *idx;
	float *points; /* npoints x lanes */
};

static void
project_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct project_job *w = arg;
	const struct mb_knn *idx = w->idx;
	const struct pca *pc = idx->pca;
	size_t p0 = (size_t)block * ROW_BLOCK,
	       p1 = p0 + ROW_BLOCK < pc->npoints ? p0 + ROW_BLOCK : pc->npoints;
	knn_project_rows(
		pc, idx->data, idx->dim, pc->row, p0, p1, w->points + p0 * (size_t)pc->lanes);
}

/* Like divide(), on projected points: ind holds point numbers. */
static int32_t
divide_points(const struct pca *pc, const float *points, struct kd_tree *t, struct mb_rng *rng,
	int32_t begin, int32_t end)
{
	int32_t self = knn_new_node(t), count = end - begin;
	if (count <= PCA_LEAF_SIZE) { /* leaves are numbered in order: dim -1, -2, ... */
		t->nodes[self] = (struct kd_node){ -1 - (int)t->nleaves++, 0, begin, end };
		return self;
	}
	int nd = pc->dims;
	int ns = count < SPLIT_SAMPLE ? count : SPLIT_SAMPLE;
	double mean[MB_KNN_PCA_MAX_DIMS] = { 0 }, var[MB_KNN_PCA_MAX_DIMS] = { 0 };
	size_t ul = (size_t)pc->lanes;
	for (int i = 0; i < ns; i++) {
		const float *v = points + (size_t)t->ind[begin + i] * ul;
		for (int p = 0; p < nd; p++)
			mean[p] += v[knn_component_lane(p)];
	}
	for (int p = 0; p < nd; p++)
		mean[p] /= ns;
	for (int i = 0; i < ns; i++) {
		const float *v = points + (size_t)t->ind[begin + i] * ul;
		for (int p = 0; p < nd; p++) {
			double e = v[knn_component_lane(p)] - mean[p];
			var[p] += e * e;
		}
	}
	int chosen = knn_pick_split(var, nd, rng), lane = knn_component_lane(chosen);
	float cut = (float)mean[chosen];
	int32_t mid = knn_split_at(t->ind, begin, end, points, ul, (size_t)lane, cut);
	int32_t left = divide_points(pc, points, t, rng, begin, mid);
	int32_t right = divide_points(pc, points, t, rng, mid, end);
	t->nodes[self] = (struct kd_node){ lane, cut, left, right };
	return self;
}

/* Rows in place: row i becomes old row perm[i] (perm a permutation),
 * following its cycles with one row of scratch. */
static void
permute_rows(float *rows, size_t n, size_t width, const int32_t *perm)
{
	unsigned char *done = mb_calloc(n, 1);
	float *held = mb_mallocarray(width, sizeof *held);
	size_t bytes = width * sizeof *rows;
	for (size_t start = 0; start < n; start++) {
		if (done[start] || (size_t)perm[start] == start)
			continue;
		memcpy(held, rows + start * width, bytes);
		size_t i = start;
		for (;;) {
			size_t from = (size_t)perm[i];
			done[i] = 1;
			if (from == start) {
				memcpy(rows + i * width, held, bytes);
				break;
			}
			memcpy(rows + i * width, rows + from * width, bytes);
			i = from;
		}
	}
	free(done);
	free(held);
}

void
knn_projected_build(struct mb_knn *idx, const struct mb_knn_projection *p)
{
	idx->pca = mb_calloc(1, sizeof *idx->pca);
	struct pca *pc = idx->pca;
	pc->candidates = p->candidates;
	knn_principal_components(idx, p->energy);
	knn_find_duplicates(idx);
	size_t np = pc->npoints, ul = (size_t)pc->lanes;
	float *points = mb_bigarray(np, ul * sizeof *points);
	struct project_job w = { idx, points };
	mb_run_blocks(&(struct mb_blocks){ (int)((np + ROW_BLOCK - 1) / ROW_BLOCK), project_block,
			      NULL, NULL, &w },
		idx->opts.threads);
	int nt = idx->opts.trees < 1 ? 1 : idx->opts.trees;
	idx->opts.trees = nt;
	idx->trees = mb_calloc((size_t)nt, sizeof *idx->trees);
	for (int k = 0; k < nt; k++) {
		struct kd_tree *t = &idx->trees[k];
		struct mb_rng rng;
		knn_start_tree(t, np, idx->opts.seed, k, &rng);
		t->root = divide_points(pc, points, t, &rng, 0, (int32_t)np);
		size_t ut = ul - LANES;
		t->heads = mb_bigarray(t->nleaves, LANES * LANES * sizeof *t->heads);
		for (size_t n = 0; n < t->nnodes; n++) {
			const struct kd_node *nd = &t->nodes[n];
			if (nd->dim >= 0)
				continue;
			float *h = t->heads + (size_t)(-1 - nd->dim) * LANES * LANES;
			for (int s = 0; s < LANES; s++) {
				const float *p = nd->a + s < nd->b
					? points + (size_t)t->ind[nd->a + s] * ul
					: NULL;
				for (int j = 0; j < LANES; j++)
					h[j * LANES + s] = p ? p[j] : INFINITY;
			}
		}
		if (k < nt - 1) {
			if (ut) {
				t->tail = mb_bigarray(np, ut * sizeof *t->tail);
				for (size_t i = 0; i < np; i++)
					memcpy(t->tail + i * ut,
						points + (size_t)t->ind[i] * ul + LANES,
						ut * sizeof *points);
			}
			continue;
		}
		/* the last tree takes the points over: into leaf order in place, then
		 * the rest of each packed down (row i's never lands on a later row) */
		if (!ut) {
			free(points);
			break;
		}
		permute_rows(points, np, ul, t->ind);
		for (size_t i = 0; i < np; i++)
			memmove(points + i * ut, points + i * ul + LANES, ut * sizeof *points);
		t->tail = mb_reallocarray(points, np, ut * sizeof *points);
	}
}

int
mb_knn_dims(const struct mb_knn *idx, double *energy_kept)
{
	if (energy_kept)
		*energy_kept = idx->pca ? idx->pca->energy : 1;
	return idx->pca ? idx->pca->dims : 0;
}
