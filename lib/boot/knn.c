/*
 * knn.c - the k nearest uniform matching vectors of uniform keys (§3.3,
 * "Neighborhood Selection").
 *
 * Three searches share one result convention.  This file holds the entry
 * points and that convention (the final distances, the sort, the padding);
 * each search has its own files: knn-exact.c (the scan), knn-forest.c (the
 * kd-forest on all coordinates), knn-projected.c and knn-projected-search.c
 * (the forest over principal components, with knn-pca.c, knn-dup.c and
 * knn-sort.c), knn-flann.c (FLANN); knn-tree.c holds what both forests are
 * made of and knn-streams.c the stdin loop of mb-knn and mb-lle.
 *
 * The approximate search the paper calls for (it used ANN, Mount and Arya
 * 1997) is a forest of randomised kd-trees searched best-bin-first, the
 * scheme of Silpa-Anan and Hartley (2008) that FLANN implements: each tree
 * splits at the mean of a dimension drawn at random among the five of highest
 * variance (estimated on a sample of the node's points), the trees are
 * descended together from one priority queue of unexplored branches ordered
 * by their distance bound, and the search stops after `checks` data vectors
 * have been examined.  We build it ourselves rather than take FLANN's because
 * FLANN 1.9 shuffles every tree's points from std::random_device: its trees,
 * and so its answers, change from run to run whatever seed it is given.  Ours
 * draw from mb_rng with a fixed seed.  FLANN stays available (MB_KNN_FLANN)
 * as the reference to compare against.
 *
 * At the paper's scale (864k matching vectors of DIM 600) a forest on all
 * coordinates is slow twice over: every check reads a 2.4 kB row from
 * anywhere in 2 GB, and 600 coordinates leave a tree's splits far from most
 * of the distance.  But matching vectors lie near a low-dimensional manifold
 * and their variance is concentrated: for the enlarged paper-scale set, 57
 * principal components keep 99% of it.  So with a projection (mb_knn_build_projected) the
 * forest works in principal components (a rotation computed from the data
 * itself: an evenly spaced sample's covariance, its eigenvectors through
 * LAPACK).  Each vector is stored as its leading d components plus, in one
 * more lane, the norm of the rest, its "residual"; for a query q and a vector
 * v with residuals rq and rv,
 *
 *     |P(q - v)|^2 + (rq - rv)^2  <=  |q - v|^2,
 *
 * the bound (P the projection) that the search ranks by.  These points, 64
 * floats for the paper's table, are stored in the trees' leaf order, so a
 * leaf is one contiguous read, and the bound is summed 16 lanes at a time and
 * abandoned as soon as it exceeds the worst candidate kept.  The best
 * `candidates` by the bound then get their full distance.  Those are the only
 * reads of the data rows, done per block of queries in increasing row order
 * (a sweep with prefetching rather than random reads), and the queries of a
 * block are searched in the order of the leaves they fall in, so consecutive
 * searches share the tree's memory.  Exactly repeated vectors (an enlarged set
 * has many: every tilt that leaves nothing above the horizon gives the zero
 * vector) are indexed once and expanded again, lowest index first, when the
 * answer is assembled; so among exact duplicates the forest returns the same
 * ones as the exact search.
 *
 * The exact search is a brute-force scan organised as matrix products: for a
 * sub-block of queries and a chunk of data rows, |q - d|^2 = |q|^2 + |d|^2 -
 * 2 q.d with the dot products from one sgemm.  Both sides are first centred on
 * the data mean, which keeps the cancellation in that formula small, and the
 * scan keeps a few more candidates than asked for.
 *
 * Whatever the search, every candidate's distance is finally recomputed in
 * double from the data and the list re-sorted (ties to the lower index), so
 * the order is that of the true distances.  Work is split into sub-blocks of
 * SUB_QUERIES queries whose shapes depend on the query count only, and each
 * query's answer depends on nothing but itself and the index (the projection
 * of a query is our own arithmetic, not a matrix product whose rounding
 * depends on the block's shape); so outputs are identical for any thread
 * count.  The vector kernels are compiled for AVX-512, FMA and plain x86-64
 * and the best one the processor has is used: results are reproducible on one
 * machine, and may differ in the last bits between machines.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "boot/knn-internal.h"

/* |a - b|^2 in double over dim elements; four partial sums of 8 lanes, so
 * that the additions do not wait on each other, each held as two halves of
 * 4 (registers of AVX2; see sum16). */
/* a - b in double, lanes 0-3 (a macro: a function returning a 4-double
 * vector would have another ABI in the plain x86-64 clone) */
#define DIFF4(a, b)                                                             \
	({                                                                      \
		lanes4 x_, y_;                                                  \
		memcpy(&x_, (a), sizeof x_);                                    \
		memcpy(&y_, (b), sizeof y_);                                    \
		__builtin_convertvector(x_, dlanes4) - __builtin_convertvector(y_, dlanes4); \
	})

KERNEL double
knn_exact_distance2(const float *a, const float *b, int dim)
{
	dlanes4 l0 = { 0 }, h0 = { 0 }, l1 = { 0 }, h1 = { 0 }, l2 = { 0 }, h2 = { 0 },
		l3 = { 0 }, h3 = { 0 };
	int j = 0;
	for (; j + 32 <= dim; j += 32) {
		dlanes4 d0l = DIFF4(a + j, b + j), d0h = DIFF4(a + j + 4, b + j + 4);
		dlanes4 d1l = DIFF4(a + j + 8, b + j + 8), d1h = DIFF4(a + j + 12, b + j + 12);
		dlanes4 d2l = DIFF4(a + j + 16, b + j + 16), d2h = DIFF4(a + j + 20, b + j + 20);
		dlanes4 d3l = DIFF4(a + j + 24, b + j + 24), d3h = DIFF4(a + j + 28, b + j + 28);
		l0 += d0l * d0l;
		h0 += d0h * d0h;
		l1 += d1l * d1l;
		h1 += d1h * d1h;
		l2 += d2l * d2l;
		h2 += d2h * d2h;
		l3 += d3l * d3l;
		h3 += d3h * d3h;
	}
	for (; j + 8 <= dim; j += 8) {
		dlanes4 dl = DIFF4(a + j, b + j), dh = DIFF4(a + j + 4, b + j + 4);
		l0 += dl * dl;
		h0 += dh * dh;
	}
	dlanes4 lo = (l0 + l1) + (l2 + l3), hi = (h0 + h1) + (h2 + h3);
	lo += hi;
	double s = (lo[0] + lo[2]) + (lo[1] + lo[3]);
	for (; j < dim; j++) {
		double d = (double)a[j] - (double)b[j];
		s += d * d;
	}
	return s;
}

struct mb_knn *
mb_knn_build(const float *data, size_t m, int dim, const struct mb_knn_opts *o)
{
	return mb_knn_build_projected(data, m, dim, o, NULL);
}

struct mb_knn *
mb_knn_build_projected(const float *data, size_t m, int dim, const struct mb_knn_opts *o,
	const struct mb_knn_projection *p)
{
	if (m == 0)
		mb_die("mb_knn_build: no data vectors");
	if (dim < 1)
		mb_die("mb_knn_build: bad dimension %d", dim);
	if (m > 0x7fffffff)
		mb_die("mb_knn_build: %zu vectors are more than an index can hold", m);
	struct mb_knn *idx = mb_calloc(1, sizeof *idx);
	idx->data = data;
	idx->m = m;
	idx->dim = dim;
	idx->opts = *o;
	if (idx->opts.threads < 1)
		idx->opts.threads = 1;
	if (o->search == MB_KNN_EXACT)
		knn_exact_build(idx);
	else if (o->search == MB_KNN_FOREST && p && p->energy > 0)
		knn_projected_build(idx, p);
	else if (o->search == MB_KNN_FOREST)
		knn_forest_build(idx);
	else
		knn_flann_build(idx);
	return idx;
}

void
mb_knn_free(struct mb_knn *idx)
{
	if (!idx)
		return;
	if (idx->flann)
		flann_free_index_float(idx->flann, &idx->params);
	for (int t = 0; idx->trees && t < idx->opts.trees; t++) {
		free(idx->trees[t].nodes);
		free(idx->trees[t].ind);
		free(idx->trees[t].heads);
		free(idx->trees[t].tail);
	}
	if (idx->pca) {
		free(idx->pca->centre);
		free(idx->pca->basis);
		free(idx->pca->row);
		free(idx->pca->dup_next);
		free(idx->pca);
	}
	free(idx->trees);
	free(idx->mean);
	free(idx->norm2);
	free(idx);
}

int
knn_by_distance(const void *pa, const void *pb)
{
	const struct candidate *a = pa, *b = pb;
	if (a->dist != b->dist)
		return a->dist < b->dist ? -1 : 1;
	return (a->index > b->index) - (a->index < b->index);
}

/* Recomputes the distances of n candidate indices, drops invalid and repeated
 * ones, sorts and writes the first k (padded with -1). */
void
knn_finish_query(const struct mb_knn *idx, const float *q, const int32_t *ind, int n, int k,
	struct candidate *c, int32_t *nbr, float *dist)
{
	int nc = 0;
	for (int i = 0; i < n; i++) {
		if (ind[i] < 0 || (size_t)ind[i] >= idx->m)
			continue;
		c[nc].index = ind[i];
		c[nc].dist = sqrt(knn_exact_distance2(
			q, idx->data + (size_t)ind[i] * (size_t)idx->dim, idx->dim));
		nc++;
	}
	qsort(c, (size_t)nc, sizeof *c, knn_by_distance);
	int out = 0;
	for (int i = 0; i < nc && out < k; i++) {
		if (out > 0 && c[i].index == nbr[out - 1])
			continue;
		nbr[out] = c[i].index;
		dist[out] = (float)c[i].dist;
		out++;
	}
	for (; out < k; out++) {
		nbr[out] = -1;
		dist[out] = -1;
	}
}

void
mb_knn_keep_best(float *cd, int32_t *ci, int *count, int keep, float d, int32_t i)
{
	int n = *count;
	if (n == keep) {
		if (!(d < cd[n - 1]))
			return;
		n--;
	}
	int p = n;
	while (p > 0 && cd[p - 1] > d) {
		cd[p] = cd[p - 1];
		ci[p] = ci[p - 1];
		p--;
	}
	cd[p] = d;
	ci[p] = i;
	*count = n + 1;
}

int
mb_knn_default_candidates(int k)
{
	int extra = k < 32 ? 2 * k : 64;
	if (extra < 2)
		extra = 2;
	return k > INT32_MAX / 2 ? k : k + extra;
}

void
mb_knn_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	if (k < 1)
		mb_die("mb_knn_search: k = %d", k);
	if (nq == 0)
		return;
	if (nq > 0x7fffffff / (size_t)k)
		mb_die("mb_knn_search: %zu queries in one call are too many", nq);
	if (idx->flann)
		knn_flann_search(idx, queries, nq, k, nbr, dist);
	else if (idx->pca)
		knn_projected_search(idx, queries, nq, k, nbr, dist);
	else if (idx->trees)
		knn_forest_search(idx, queries, nq, k, nbr, dist);
	else
		knn_exact_search(idx, queries, nq, k, nbr, dist);
}

double
mb_knn_self_mean(const struct mb_knn *idx, int k, size_t max_samples)
{
	size_t m = idx->m, ns = m < max_samples ? m : max_samples;
	if (m < 2 || ns == 0 || k < 1)
		return 0;
	int kk = (size_t)k + 1 < m ? k + 1 : (int)m;
	size_t ud = (size_t)idx->dim;
	float *q = mb_mallocarray(ns * ud, sizeof *q);
	size_t *who = mb_mallocarray(ns, sizeof *who);
	for (size_t s = 0; s < ns; s++) {
		/* evenly spaced, the same rows whatever the thread count */
		who[s] = (size_t)((double)s * (double)m / (double)ns);
		memcpy(q + s * ud, idx->data + who[s] * ud, ud * sizeof *q);
	}
	int32_t *nbr = mb_mallocarray(ns * (size_t)kk, sizeof *nbr);
	float *dist = mb_mallocarray(ns * (size_t)kk, sizeof *dist);
	mb_knn_search(idx, q, ns, kk, nbr, dist);
	double sum = 0;
	size_t n = 0;
	for (size_t s = 0; s < ns; s++) {
		const int32_t *nb = nbr + s * (size_t)kk;
		const float *di = dist + s * (size_t)kk;
		int self = -1;
		for (int i = 0; i < kk && self < 0; i++)
			if (nb[i] >= 0 && (size_t)nb[i] == who[s])
				self = i;
		int want = kk - 1, taken = 0; /* drop self, or the farthest if self was missed */
		for (int i = 0; i < kk && taken < want; i++) {
			if (i == self || nb[i] < 0)
				continue;
			sum += di[i];
			n++;
			taken++;
		}
	}
	free(q);
	free(who);
	free(nbr);
	free(dist);
	return n ? sum / (double)n : 0;
}

int
mb_knn_remove_outliers(int k, int32_t *nbr, float *dist, double limit)
{
	if (!(limit > 0))
		return 0;
	int removed = 0;
	for (int i = 1; i < k; i++)
		if (nbr[i] >= 0 && dist[i] > limit) {
			nbr[i] = -1;
			dist[i] = -1;
			removed++;
		}
	return removed;
}
