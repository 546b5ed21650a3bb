/*
 * knn.c - the k nearest uniform matching vectors of uniform keys (§3.3,
 * "Neighborhood Selection").
 *
 * Three searches share one result convention.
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
#include <flann/flann.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "boot/mb-knn.h"
#include "la/mb-la.h"
#include "core/mb-core.h"

#define SUB_QUERIES 64     /* queries in one sgemm */
#define CHUNK_ROWS 1024    /* data rows in one sgemm */
#define EXTRA_CANDIDATES 8 /* kept beyond 2k by the exact scan, see above */
#define LEAF_SIZE 1        /* data vectors in a kd-tree leaf */
#define SPLIT_SAMPLE 100   /* points whose variance chooses a split */
#define SPLIT_CHOICES 5    /* dimensions of highest variance drawn from */

/* the forest over principal components */
#define LANES 16         /* floats summed at once; a projected point is whole chunks */
#define RESIDUAL_LANE 15 /* the lane of the residual norm; components skip it */
#define PCA_SAMPLES 8192 /* data vectors whose covariance gives the components */
#define PCA_LEAF_SIZE 16 /* points of a leaf, at most LANES (scan_leaf) */
#define PREFETCH_AHEAD 4 /* data rows fetched ahead of the one being read */
#define KEY_DEPTH 12     /* tree levels that order a block of queries */
_Static_assert(PCA_LEAF_SIZE <= LANES, "a leaf's first chunks are one block of LANES x LANES");
#define ROW_BLOCK 1024          /* data rows hashed or projected by one job */
#define PAIRS_AT_ONCE (1 << 17) /* full distances sorted and swept at once */
#ifndef EXACT_GROUP
#define EXACT_GROUP 64 /* queries whose full distances are taken together */
#endif

struct kd_node {
	int dim; /* split dimension, -1 for a leaf */
	float cut;
	int32_t a, b; /* children; for a leaf the range [a, b) of ind */
};

struct kd_tree {
	struct kd_node *nodes;
	size_t nnodes, cap;
	int32_t *ind; /* permutation of the data rows, leaves contiguous */
	int32_t root;
	/* projected forest.  A leaf's points are scanned together: heads holds,
	 * for each leaf, the first chunk of its points lane by lane (LANES x
	 * LANES floats, lane j of point s at [j][s], unused points infinite), so
	 * that one pass gives the bound of all of them; tail the rest of every
	 * point, in leaf order (NULL if one chunk is all). */
	float *heads;
	float *tail;
	size_t nleaves;
};

/* The projected forest's part of an index. */
struct pca {
	int dims;          /* principal components kept */
	int lanes;         /* floats of a projected point: dims + the residual, whole chunks */
	int kernel_lanes;  /* lanes rounded up to what project_vector computes */
	double energy;     /* fraction of the variance the components keep */
	float *centre;     /* dim: the sample mean */
	float *basis;      /* dim x kernel_lanes: lane l of component p, 0 elsewhere */
	size_t npoints;    /* distinct vectors indexed */
	int32_t *row;      /* point -> its data row, the lowest of its duplicates */
	int32_t *dup_next; /* row -> the next row equal to it, or -1; NULL: no duplicates */
	int candidates;    /* 0: mb_knn_default_candidates(k) */
};

struct mb_knn {
	const float *data;
	size_t m;
	int dim;
	struct mb_knn_opts opts;
	flann_index_t flann;
	struct FLANNParameters params;
	struct kd_tree *trees;
	double *mean;    /* exact search: data mean */
	float *norm2;    /* exact search: squared norms of the centred rows */
	struct pca *pca; /* projected forest, else NULL */
};

/* ---- vector kernels ----
 *
 * Lane-wise arithmetic in GCC vector types, so the order of every sum is
 * fixed by the code and not by the instruction set; each kernel is compiled
 * for three of them, with multiply-add fused where the processor has it. */

typedef float lanes16 __attribute__((vector_size(16 * sizeof(float))));
typedef float lanes8 __attribute__((vector_size(8 * sizeof(float))));
typedef float lanes4 __attribute__((vector_size(4 * sizeof(float))));
typedef double dlanes8 __attribute__((vector_size(8 * sizeof(double))));
typedef double dlanes4 __attribute__((vector_size(4 * sizeof(double))));

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define KERNEL \
	__attribute__((target_clones("avx512f", "fma", "default"), optimize("fp-contract=fast")))
#else
#define KERNEL
#endif

static inline float
sum16(lanes16 v)
{
	lanes8 lo, hi;
	memcpy(&lo, &v, sizeof lo);
	memcpy(&hi, (const char *)&v + sizeof lo, sizeof hi);
	lo += hi;
	lanes4 l4, h4;
	memcpy(&l4, &lo, sizeof l4);
	memcpy(&h4, (const char *)&lo + sizeof l4, sizeof h4);
	l4 += h4;
	return (l4[0] + l4[2]) + (l4[1] + l4[3]);
}

/* |a - b|^2 in double over dim elements; four partial sums, so that the
 * additions do not wait on each other. */
KERNEL static double
exact_distance2(const float *a, const float *b, int dim)
{
	dlanes8 acc0 = { 0 }, acc1 = { 0 }, acc2 = { 0 }, acc3 = { 0 };
	int j = 0;
	for (; j + 32 <= dim; j += 32) {
		lanes8 x0, x1, x2, x3, y0, y1, y2, y3;
		memcpy(&x0, a + j, sizeof x0);
		memcpy(&x1, a + j + 8, sizeof x1);
		memcpy(&x2, a + j + 16, sizeof x2);
		memcpy(&x3, a + j + 24, sizeof x3);
		memcpy(&y0, b + j, sizeof y0);
		memcpy(&y1, b + j + 8, sizeof y1);
		memcpy(&y2, b + j + 16, sizeof y2);
		memcpy(&y3, b + j + 24, sizeof y3);
		dlanes8 d0 = __builtin_convertvector(x0, dlanes8) -
			__builtin_convertvector(y0, dlanes8);
		dlanes8 d1 = __builtin_convertvector(x1, dlanes8) -
			__builtin_convertvector(y1, dlanes8);
		dlanes8 d2 = __builtin_convertvector(x2, dlanes8) -
			__builtin_convertvector(y2, dlanes8);
		dlanes8 d3 = __builtin_convertvector(x3, dlanes8) -
			__builtin_convertvector(y3, dlanes8);
		acc0 += d0 * d0;
		acc1 += d1 * d1;
		acc2 += d2 * d2;
		acc3 += d3 * d3;
	}
	for (; j + 8 <= dim; j += 8) {
		lanes8 x, y;
		memcpy(&x, a + j, sizeof x);
		memcpy(&y, b + j, sizeof y);
		dlanes8 d = __builtin_convertvector(x, dlanes8) -
			__builtin_convertvector(y, dlanes8);
		acc0 += d * d;
	}
	dlanes8 sum = (acc0 + acc1) + (acc2 + acc3);
	dlanes4 lo, hi;
	memcpy(&lo, &sum, sizeof lo);
	memcpy(&hi, (const char *)&sum + sizeof lo, sizeof hi);
	lo += hi;
	double s = (lo[0] + lo[2]) + (lo[1] + lo[3]);
	for (; j < dim; j++) {
		double d = (double)a[j] - (double)b[j];
		s += d * d;
	}
	return s;
}

/* The squared distance of two projected points of nchunks x LANES floats,
 * summed a chunk at a time and abandoned (returning a partial sum >= limit)
 * once it reaches limit.  Inlined into the kernel that scans a leaf. */
static inline float
bound_distance2(const float *a, const float *b, int nchunks, float limit)
{
	float s = 0;
	for (int c = 0; c < nchunks; c++) {
		lanes16 x, y;
		memcpy(&x, a + c * LANES, sizeof x);
		memcpy(&y, b + c * LANES, sizeof y);
		x -= y;
		s += sum16(x * x);
		if (!(s < limit))
			break;
	}
	return s;
}

/* |x - centre|^2 in single precision, 16 partial sums (work: dim floats, the
 * centred vector). */
KERNEL static double
centre_vector(const float *x, const float *centre, int dim, float *work)
{
	lanes16 acc = { 0 };
	int j = 0;
	for (; j + LANES <= dim; j += LANES) {
		lanes16 a, c;
		memcpy(&a, x + j, sizeof a);
		memcpy(&c, centre + j, sizeof c);
		a -= c;
		memcpy(work + j, &a, sizeof a);
		acc += a * a;
	}
	double s = sum16(acc);
	for (; j < dim; j++) {
		work[j] = x[j] - centre[j];
		s += (double)work[j] * work[j];
	}
	return s;
}

/* out (4 x kernel_lanes) = four centred vectors (work, 4 x dim) times the
 * basis (dim x kernel_lanes), each basis chunk loaded once for the four.
 * Every vector has its own sums, taken in the order of j: its point does not
 * depend on the other three. */
KERNEL static void
project_centred4(const float *work, const float *basis, int dim, int kernel_lanes, float *out)
{
	const float *w0 = work, *w1 = w0 + dim, *w2 = w1 + dim, *w3 = w2 + dim;
	for (int c0 = 0; c0 < kernel_lanes; c0 += 4 * LANES) {
		lanes16 a[4][4] = { { { 0 } } };
		const float *b = basis + c0;
		for (int j = 0; j < dim; j++, b += kernel_lanes) {
			lanes16 v0, v1, v2, v3;
			memcpy(&v0, b, sizeof v0);
			memcpy(&v1, b + LANES, sizeof v1);
			memcpy(&v2, b + 2 * LANES, sizeof v2);
			memcpy(&v3, b + 3 * LANES, sizeof v3);
			lanes16 s0 = w0[j] - (lanes16){ 0 }, s1 = w1[j] - (lanes16){ 0 },
				s2 = w2[j] - (lanes16){ 0 }, s3 = w3[j] - (lanes16){ 0 };
			a[0][0] += s0 * v0;
			a[0][1] += s0 * v1;
			a[0][2] += s0 * v2;
			a[0][3] += s0 * v3;
			a[1][0] += s1 * v0;
			a[1][1] += s1 * v1;
			a[1][2] += s1 * v2;
			a[1][3] += s1 * v3;
			a[2][0] += s2 * v0;
			a[2][1] += s2 * v1;
			a[2][2] += s2 * v2;
			a[2][3] += s2 * v3;
			a[3][0] += s3 * v0;
			a[3][1] += s3 * v1;
			a[3][2] += s3 * v2;
			a[3][3] += s3 * v3;
		}
		for (int q = 0; q < 4; q++)
			for (int c = 0; c < 4; c++)
				memcpy(out + (size_t)q * (size_t)kernel_lanes +
						(size_t)(c0 + c * LANES),
					&a[q][c], sizeof a[q][c]);
	}
}

static void build_pca_forest(struct mb_knn *idx, const struct mb_knn_projection *p);

/* ---- kd-forest construction ---- */

static int32_t
new_node(struct kd_tree *t)
{
	if (t->nnodes == t->cap) {
		t->cap = t->cap ? 2 * t->cap : 256;
		t->nodes = mb_reallocarray(t->nodes, t->cap, sizeof *t->nodes);
	}
	return (int32_t)t->nnodes++;
}

/* One of the SPLIT_CHOICES coordinates of highest variance among n, drawn
 * from rng. */
static int
pick_split(const double *var, int n, struct mb_rng *rng)
{
	int top[SPLIT_CHOICES], ntop = 0;
	for (int j = 0; j < n; j++) {
		if (ntop == SPLIT_CHOICES && !(var[j] > var[top[ntop - 1]]))
			continue;
		int p = ntop < SPLIT_CHOICES ? ntop++ : ntop - 1;
		while (p > 0 && var[top[p - 1]] < var[j]) {
			top[p] = top[p - 1];
			p--;
		}
		top[p] = j;
	}
	return top[mb_rng_below(rng, (uint64_t)ntop)];
}

/* Partitions ind[begin, end) into the rows whose element col (rows of
 * stride floats) is below cut, then the others; the boundary, or the middle
 * when one side is empty (all sampled values equal: split anywhere). */
static int32_t
split_at(int32_t *ind, int32_t begin, int32_t end, const float *rows, size_t stride, size_t col,
	float cut)
{
	int32_t lo = begin, hi = end - 1;
	while (lo <= hi) {
		if (rows[(size_t)ind[lo] * stride + col] < cut) {
			lo++;
		} else {
			int32_t tmp = ind[lo];
			ind[lo] = ind[hi];
			ind[hi--] = tmp;
		}
	}
	return lo == begin || lo == end ? begin + (end - begin) / 2 : lo;
}

static int32_t
divide(const struct mb_knn *idx, struct kd_tree *t, struct mb_rng *rng, double *mean, double *var,
	int32_t begin, int32_t end)
{
	int dim = idx->dim;
	int32_t self = new_node(t), count = end - begin;
	if (count <= LEAF_SIZE) {
		t->nodes[self] = (struct kd_node){ -1, 0, begin, end };
		return self;
	}
	int ns = count < SPLIT_SAMPLE ? count : SPLIT_SAMPLE;
	for (int j = 0; j < dim; j++)
		mean[j] = var[j] = 0;
	for (int i = 0; i < ns; i++) {
		const float *v = idx->data + (size_t)t->ind[begin + i] * (size_t)dim;
		for (int j = 0; j < dim; j++)
			mean[j] += v[j];
	}
	for (int j = 0; j < dim; j++)
		mean[j] /= ns;
	for (int i = 0; i < ns; i++) {
		const float *v = idx->data + (size_t)t->ind[begin + i] * (size_t)dim;
		for (int j = 0; j < dim; j++)
			var[j] += (v[j] - mean[j]) * (v[j] - mean[j]);
	}
	int d = pick_split(var, dim, rng);
	float cut = (float)mean[d];
	int32_t mid = split_at(t->ind, begin, end, idx->data, (size_t)dim, (size_t)d, cut);
	int32_t left = divide(idx, t, rng, mean, var, begin, mid);
	int32_t right = divide(idx, t, rng, mean, var, mid, end);
	t->nodes[self] = (struct kd_node){ d, cut, left, right };
	return self;
}

static void
build_forest(struct mb_knn *idx)
{
	int nt = idx->opts.trees < 1 ? 1 : idx->opts.trees;
	idx->opts.trees = nt;
	idx->trees = mb_calloc((size_t)nt, sizeof *idx->trees);
	double *mean = mb_mallocarray((size_t)idx->dim, sizeof *mean);
	double *var = mb_mallocarray((size_t)idx->dim, sizeof *var);
	for (int k = 0; k < nt; k++) {
		struct kd_tree *t = &idx->trees[k];
		struct mb_rng rng;
		mb_rng_seed(&rng, idx->opts.seed + (uint64_t)k * 0x9e3779b97f4a7c15u);
		t->ind = mb_mallocarray(idx->m, sizeof *t->ind);
		for (size_t i = 0; i < idx->m; i++)
			t->ind[i] = (int32_t)i;
		/* a random order makes the first SPLIT_SAMPLE points of a node a sample */
		for (size_t i = idx->m - 1; i > 0; i--) {
			size_t j = (size_t)mb_rng_below(&rng, (uint64_t)i + 1);
			int32_t tmp = t->ind[i];
			t->ind[i] = t->ind[j];
			t->ind[j] = tmp;
		}
		t->root = divide(idx, t, &rng, mean, var, 0, (int32_t)idx->m);
	}
	free(mean);
	free(var);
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
	if (o->search == MB_KNN_EXACT) {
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
		return idx;
	}
	if (o->search == MB_KNN_FOREST) {
		if (p && p->energy > 0)
			build_pca_forest(idx, p);
		else
			build_forest(idx);
		return idx;
	}
	idx->params = DEFAULT_FLANN_PARAMETERS;
	idx->params.algorithm = FLANN_INDEX_KDTREE;
	idx->params.trees = o->trees;
	idx->params.checks = o->checks;
	idx->params.cores = idx->opts.threads;
	idx->params.eps = 0;
	idx->params.sorted = 1;
	idx->params.log_level = FLANN_LOG_NONE;
	idx->params.random_seed = o->seed > 0 ? o->seed : 1;
	flann_set_distance_type(FLANN_DIST_EUCLIDEAN, 0);
	float speedup;
	/* FLANN keeps a pointer to the rows and never writes them */
	idx->flann = flann_build_index_float((float *)data, (int)m, dim, &speedup, &idx->params);
	if (!idx->flann)
		mb_die("mb_knn_build: FLANN could not build its kd-trees");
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

struct candidate {
	double dist;
	int32_t index;
};

static int
by_distance(const void *pa, const void *pb)
{
	const struct candidate *a = pa, *b = pb;
	if (a->dist != b->dist)
		return a->dist < b->dist ? -1 : 1;
	return (a->index > b->index) - (a->index < b->index);
}

/* Recomputes the distances of n candidate indices, drops invalid and repeated
 * ones, sorts and writes the first k (padded with -1). */
static void
finish_query(const struct mb_knn *idx, const float *q, const int32_t *ind, int n, int k,
	struct candidate *c, int32_t *nbr, float *dist)
{
	int nc = 0;
	for (int i = 0; i < n; i++) {
		if (ind[i] < 0 || (size_t)ind[i] >= idx->m)
			continue;
		c[nc].index = ind[i];
		c[nc].dist = sqrt(exact_distance2(
			q, idx->data + (size_t)ind[i] * (size_t)idx->dim, idx->dim));
		nc++;
	}
	qsort(c, (size_t)nc, sizeof *c, by_distance);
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

/* ---- exact search ---- */

struct exact_job {
	const struct mb_knn *idx;
	const float *queries;
	size_t nq;
	int k, keep; /* asked for, kept while scanning */
	int32_t *nbr;
	float *dist;
	int nthreads, thread;
};

/* Inserts (d, i) into the ascending list of at most keep entries. */
static void
keep_best(float *cd, int32_t *ci, int *count, int keep, float d, int32_t i)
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

static void *
exact_worker(void *arg)
{
	struct exact_job *job = arg;
	const struct mb_knn *idx = job->idx;
	int dim = idx->dim, keep = job->keep;
	size_t m = idx->m, ud = (size_t)dim;
	float *qc = mb_mallocarray((size_t)SUB_QUERIES * ud, sizeof *qc);
	float *qn = mb_mallocarray(SUB_QUERIES, sizeof *qn);
	float *chunk = mb_mallocarray((size_t)CHUNK_ROWS * ud, sizeof *chunk);
	float *prod = mb_mallocarray((size_t)SUB_QUERIES * CHUNK_ROWS, sizeof *prod);
	float *cd = mb_mallocarray((size_t)SUB_QUERIES * (size_t)keep, sizeof *cd);
	int32_t *ci = mb_mallocarray((size_t)SUB_QUERIES * (size_t)keep, sizeof *ci);
	int *count = mb_mallocarray(SUB_QUERIES, sizeof *count);
	struct candidate *cand = mb_mallocarray((size_t)keep, sizeof *cand);
	size_t nsub = (job->nq + SUB_QUERIES - 1) / SUB_QUERIES;
	for (size_t sb = (size_t)job->thread; sb < nsub; sb += (size_t)job->nthreads) {
		size_t q0 = sb * SUB_QUERIES;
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
						(float)(idx->data[(c0 + (size_t)r) * ud +
								(size_t)j] -
							idx->mean[j]);
			mb_sgemm(0, 1, nb, nr, dim, 1.0f, qc, dim, chunk, dim, 0.0f, prod, nr);
			for (int i = 0; i < nb; i++) {
				const float *pr = prod + (size_t)i * (size_t)nr;
				float *d = cd + (size_t)i * (size_t)keep;
				int32_t *ix = ci + (size_t)i * (size_t)keep;
				for (int r = 0; r < nr; r++) {
					float d2 = qn[i] + idx->norm2[c0 + (size_t)r] - 2 * pr[r];
					if (count[i] < keep || d2 < d[keep - 1])
						keep_best(d, ix, &count[i], keep, d2,
							(int32_t)(c0 + (size_t)r));
				}
			}
		}
		for (int i = 0; i < nb; i++) {
			size_t q = q0 + (size_t)i;
			finish_query(idx, job->queries + q * ud, ci + (size_t)i * (size_t)keep,
				count[i], job->k, cand, job->nbr + q * (size_t)job->k,
				job->dist + q * (size_t)job->k);
		}
	}
	free(qc);
	free(qn);
	free(chunk);
	free(prod);
	free(cd);
	free(ci);
	free(count);
	free(cand);
	return NULL;
}

/* Runs worker over the sub-blocks of the queries on the index's threads. */
static void
run_threads(void *(*worker)(void *), const struct mb_knn *idx, const float *queries, size_t nq,
	int k, int32_t *nbr, float *dist)
{
	int nthreads = idx->opts.threads;
	size_t nsub = (nq + SUB_QUERIES - 1) / SUB_QUERIES;
	if ((size_t)nthreads > nsub)
		nthreads = (int)nsub;
	if (nthreads < 1)
		nthreads = 1;
	size_t keep = 2 * (size_t)k + EXTRA_CANDIDATES;
	if (keep > idx->m)
		keep = idx->m;
	struct exact_job *jobs = mb_calloc((size_t)nthreads, sizeof *jobs);
	pthread_t *tid = mb_calloc((size_t)nthreads, sizeof *tid);
	for (int t = 0; t < nthreads; t++) {
		jobs[t] = (struct exact_job){ idx, queries, nq, k, (int)keep, nbr, dist, nthreads,
			t };
		if (t > 0 && pthread_create(&tid[t], NULL, worker, &jobs[t]))
			mb_die("cannot start a search thread:");
	}
	worker(&jobs[0]);
	for (int t = 1; t < nthreads; t++)
		pthread_join(tid[t], NULL);
	free(jobs);
	free(tid);
}

/* ---- kd-forest search ---- */

static float
distance2f(const float *a, const float *b, int dim)
{
	/* eight partial sums: independent chains the compiler can pipeline */
	float acc[8] = { 0 };
	int j = 0;
	for (; j + 8 <= dim; j += 8)
		for (int l = 0; l < 8; l++) {
			float d = a[j + l] - b[j + l];
			acc[l] += d * d;
		}
	float s = 0;
	for (; j < dim; j++)
		s += (a[j] - b[j]) * (a[j] - b[j]);
	for (int l = 0; l < 8; l++)
		s += acc[l];
	return s;
}

struct branch {
	float bound;
	int32_t tree, node;
};

/* The queue of unexplored branches, nearest bound first (a binary heap). */
struct branch_heap {
	struct branch *b;
	size_t n, cap;
};

struct forest_state {
	const struct mb_knn *idx;
	const float *q;
	uint32_t *stamp, query_id;
	struct branch_heap heap;
	float *rd;
	int32_t *ri;
	int keep, count, checks;
};

static void
heap_push(struct branch_heap *h, float bound, int32_t tree, int32_t node)
{
	if (h->n == h->cap) {
		h->cap = h->cap ? 2 * h->cap : 256;
		h->b = mb_reallocarray(h->b, h->cap, sizeof *h->b);
	}
	size_t i = h->n++;
	while (i > 0 && h->b[(i - 1) / 2].bound > bound) {
		h->b[i] = h->b[(i - 1) / 2];
		i = (i - 1) / 2;
	}
	h->b[i] = (struct branch){ bound, tree, node };
}

static struct branch
heap_pop(struct branch_heap *h)
{
	struct branch top = h->b[0], last = h->b[--h->n];
	size_t i = 0, n = h->n;
	for (;;) {
		size_t c = 2 * i + 1;
		if (c >= n)
			break;
		if (c + 1 < n && h->b[c + 1].bound < h->b[c].bound)
			c++;
		if (!(h->b[c].bound < last.bound))
			break;
		h->b[i] = h->b[c];
		i = c;
	}
	if (n)
		h->b[i] = last;
	return top;
}

/* Descends tree t from node to the leaf of q, queueing the far side of every
 * split whose bound is below worst (the worst candidate kept, which no
 * descent changes: candidates are only taken at the leaf). */
static const struct kd_node *
to_leaf(const struct kd_tree *t, struct branch_heap *h, const float *q, int32_t tree, int32_t node,
	float bound, float worst)
{
	const struct kd_node *nd = &t->nodes[node];
	while (nd->dim >= 0) {
		float diff = q[nd->dim] - nd->cut;
		int32_t near = diff < 0 ? nd->a : nd->b, far = diff < 0 ? nd->b : nd->a;
		float fb = bound + diff * diff;
		if (fb < worst)
			heap_push(h, fb, tree, far);
		nd = &t->nodes[near];
	}
	return nd;
}

/* Descends from node to a leaf and examines the leaf's vectors not seen
 * before in this query. */
static void
descend(struct forest_state *s, int32_t tree, int32_t node, float bound)
{
	const struct kd_tree *t = &s->idx->trees[tree];
	const struct kd_node *nd = to_leaf(t, &s->heap, s->q, tree, node, bound,
		s->count < s->keep ? INFINITY : s->rd[s->keep - 1]);
	int dim = s->idx->dim;
	for (int32_t i = nd->a; i < nd->b; i++) {
		int32_t p = t->ind[i];
		if (s->stamp[p] == s->query_id)
			continue;
		s->stamp[p] = s->query_id;
		s->checks++;
		float d2 = distance2f(s->q, s->idx->data + (size_t)p * (size_t)dim, dim);
		if (s->count < s->keep || d2 < s->rd[s->keep - 1])
			keep_best(s->rd, s->ri, &s->count, s->keep, d2, p);
	}
}

static void *
forest_worker(void *arg)
{
	struct exact_job *job = arg;
	const struct mb_knn *idx = job->idx;
	struct forest_state s = { .idx = idx, .keep = job->k < (int)idx->m ? job->k : (int)idx->m };
	s.stamp = mb_calloc(idx->m, sizeof *s.stamp);
	s.rd = mb_mallocarray((size_t)s.keep, sizeof *s.rd);
	s.ri = mb_mallocarray((size_t)s.keep, sizeof *s.ri);
	struct candidate *cand = mb_mallocarray((size_t)s.keep, sizeof *cand);
	size_t nsub = (job->nq + SUB_QUERIES - 1) / SUB_QUERIES, ud = (size_t)idx->dim;
	int max_checks = idx->opts.checks;
	for (size_t sb = (size_t)job->thread; sb < nsub; sb += (size_t)job->nthreads) {
		size_t q0 = sb * SUB_QUERIES,
		       q1 = q0 + SUB_QUERIES < job->nq ? q0 + SUB_QUERIES : job->nq;
		for (size_t q = q0; q < q1; q++) {
			if (++s.query_id == 0) { /* wrapped: forget every stamp */
				memset(s.stamp, 0, idx->m * sizeof *s.stamp);
				s.query_id = 1;
			}
			s.q = job->queries + q * ud;
			s.heap.n = 0;
			s.count = s.checks = 0;
			for (int t = 0; t < idx->opts.trees; t++)
				descend(&s, t, idx->trees[t].root, 0);
			while (s.heap.n && s.checks < max_checks) {
				struct branch b = heap_pop(&s.heap);
				if (s.count == s.keep && !(b.bound < s.rd[s.keep - 1]))
					break; /* the queue is ordered: nothing nearer remains */
				descend(&s, b.tree, b.node, b.bound);
			}
			finish_query(idx, s.q, s.ri, s.count, job->k, cand,
				job->nbr + q * (size_t)job->k, job->dist + q * (size_t)job->k);
		}
	}
	free(s.stamp);
	free(s.rd);
	free(s.ri);
	free(s.heap.b);
	free(cand);
	return NULL;
}

/* ---- the forest over principal components ---- */

int
mb_knn_default_candidates(int k)
{
	int extra = k / 2 > 2 ? k / 2 : 2;
	return k > INT32_MAX / 2 ? k : k + extra;
}

/* The lane of principal component p in a projected point. */
static int
component_lane(int p)
{
	return p < RESIDUAL_LANE ? p : p + 1;
}

/* Runs fn(arg, job) for job = 0 .. njobs-1 on nthreads threads, job j on
 * thread j mod nthreads: which thread runs a job never changes its result. */
struct job_pool {
	void (*fn)(void *arg, size_t job);
	void *arg;
	size_t njobs;
	int nthreads, thread;
};

static void *
pool_worker(void *p)
{
	struct job_pool *w = p;
	for (size_t j = (size_t)w->thread; j < w->njobs; j += (size_t)w->nthreads)
		w->fn(w->arg, j);
	return NULL;
}

static void
run_jobs(int nthreads, size_t njobs, void (*fn)(void *, size_t), void *arg)
{
	if ((size_t)nthreads > njobs)
		nthreads = (int)njobs;
	if (nthreads < 1)
		nthreads = 1;
	struct job_pool *w = mb_calloc((size_t)nthreads, sizeof *w);
	pthread_t *tid = mb_calloc((size_t)nthreads, sizeof *tid);
	for (int t = 0; t < nthreads; t++) {
		w[t] = (struct job_pool){ fn, arg, njobs, nthreads, t };
		if (t > 0 && pthread_create(&tid[t], NULL, pool_worker, &w[t]))
			mb_die("cannot start a search thread:");
	}
	pool_worker(&w[0]);
	for (int t = 1; t < nthreads; t++)
		pthread_join(tid[t], NULL);
	free(w);
	free(tid);
}

/* Stable LSD radix sort of a[0..n) by the high 32 bits (below 2^bits). */
static void
radix_sort_high(uint64_t *a, uint64_t *tmp, size_t n, int bits)
{
	for (int shift = 0; shift < bits; shift += 11) {
		size_t count[2049] = { 0 };
		for (size_t i = 0; i < n; i++)
			count[((a[i] >> 32 >> shift) & 2047) + 1]++;
		for (int b = 0; b < 2048; b++)
			count[b + 1] += count[b];
		for (size_t i = 0; i < n; i++)
			tmp[count[(a[i] >> 32 >> shift) & 2047]++] = a[i];
		memcpy(a, tmp, n * sizeof *a);
	}
}

static int
bits_for(size_t n)
{
	int bits = 1;
	while (bits < 63 && ((size_t)1 << bits) < n)
		bits++;
	return bits;
}

/* The components: eigenvectors of the covariance of an evenly spaced sample,
 * as many as keep `energy` of its variance. */
static void
principal_components(struct mb_knn *idx, double energy)
{
	struct pca *pc = idx->pca;
	int dim = idx->dim;
	size_t ud = (size_t)dim, m = idx->m, ns = m < PCA_SAMPLES ? m : PCA_SAMPLES;
	double *mean = mb_calloc(ud, sizeof *mean);
	for (size_t s = 0; s < ns; s++) {
		const float *v = idx->data + (size_t)((double)s * (double)m / (double)ns) * ud;
		for (size_t j = 0; j < ud; j++)
			mean[j] += v[j];
	}
	pc->centre = mb_mallocarray(ud, sizeof *pc->centre);
	for (size_t j = 0; j < ud; j++)
		pc->centre[j] = (float)(mean[j] / (double)ns);
	float *centred = mb_mallocarray(ns, ud * sizeof *centred);
	for (size_t s = 0; s < ns; s++) {
		const float *v = idx->data + (size_t)((double)s * (double)m / (double)ns) * ud;
		for (size_t j = 0; j < ud; j++)
			centred[s * ud + j] = v[j] - pc->centre[j];
	}
	float *cov = mb_mallocarray(ud, ud * sizeof *cov);
	mb_sgemm(1, 0, dim, dim, (int)ns, 1.0f / (float)ns, centred, dim, centred, dim, 0.0f, cov,
		dim);
	free(centred);
	double *covd = mb_mallocarray(ud, ud * sizeof *covd);
	for (size_t i = 0; i < ud; i++)
		for (size_t j = 0; j < ud; j++) /* symmetric up to rounding: make it so */
			covd[i * ud + j] = 0.5 *
				((double)cov[i * ud + j] + (double)cov[j * ud + i]);
	free(cov);
	double *u = mb_mallocarray(ud, ud * sizeof *u), *sv = mb_mallocarray(ud, sizeof *sv);
	if (mb_svd(dim, dim, covd, u, sv, NULL))
		mb_die("mb_knn_build: the covariance of the data has no eigen-decomposition");
	double total = 0, kept = 0;
	for (int j = 0; j < dim; j++)
		total += sv[j];
	int max_dims = dim < MB_KNN_PCA_MAX_DIMS ? dim : MB_KNN_PCA_MAX_DIMS, d = 0;
	while (d < max_dims && (d == 0 || kept < energy * total))
		kept += sv[d++];
	pc->dims = d;
	pc->energy = total > 0 ? kept / total : 1;
	int used = component_lane(d - 1) + 1 > RESIDUAL_LANE + 1 ? component_lane(d - 1) + 1
								 : RESIDUAL_LANE + 1;
	pc->lanes = (used + LANES - 1) / LANES * LANES;
	pc->kernel_lanes = (pc->lanes + 4 * LANES - 1) / (4 * LANES) * (4 * LANES);
	pc->basis = mb_calloc(ud, (size_t)pc->kernel_lanes * sizeof *pc->basis);
	for (size_t j = 0; j < ud; j++)
		for (int p = 0; p < d; p++) /* u's column p is component p */
			pc->basis[j * (size_t)pc->kernel_lanes + (size_t)component_lane(p)] =
				(float)u[j * ud + (size_t)p];
	free(mean);
	free(covd);
	free(u);
	free(sv);
}

/* The point of a projection (kernel_out) whose centred vector had squared
 * norm n2: the components, and the residual norm in its lane. */
static void
finish_point(const struct pca *pc, double n2, float *kernel_out, float *point)
{
	double p2 = 0;
	for (int l = 0; l < pc->lanes; l++)
		p2 += (double)kernel_out[l] * kernel_out[l];
	kernel_out[RESIDUAL_LANE] = (float)(n2 > p2 ? sqrt(n2 - p2) : 0);
	memcpy(point, kernel_out, (size_t)pc->lanes * sizeof *point);
}

/* The points of the vectors x[0..4) (the projection, and the residual norm
 * in its lane) into point[0..4) (rows of pc->lanes); work holds 4 x dim
 * floats and kernel_out 4 x kernel_lanes. */
static void
project_points4(const struct pca *pc, const float *const x[4], int dim, float *work,
	float *kernel_out, float *point)
{
	double n2[4];
	for (int q = 0; q < 4; q++)
		n2[q] = centre_vector(x[q], pc->centre, dim, work + (size_t)q * (size_t)dim);
	project_centred4(work, pc->basis, dim, pc->kernel_lanes, kernel_out);
	for (int q = 0; q < 4; q++)
		finish_point(pc, n2[q], kernel_out + (size_t)q * (size_t)pc->kernel_lanes,
			point + (size_t)q * (size_t)pc->lanes);
}

/* Exact duplicates: rows of equal hash are compared.  The hash runs 16
 * independent lanes over the row's bits, so that it vectorises. */
struct row_hash {
	uint64_t hash;
	int32_t row;
};

typedef uint32_t words16 __attribute__((vector_size(16 * sizeof(uint32_t))));

KERNEL static uint64_t
hash_row(const float *v, int dim)
{
	words16 h = { 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16 };
	int j = 0;
	for (; j + 16 <= dim; j += 16) {
		words16 x;
		memcpy(&x, v + j, sizeof x);
		h ^= x;
		h *= 0x9e3779b1u;
		h ^= h >> 15;
	}
	uint64_t r = 0xcbf29ce484222325u;
	for (int l = 0; l < 16; l++)
		r = (r ^ h[l]) * 0x100000001b3u;
	for (; j < dim; j++) {
		uint32_t b;
		memcpy(&b, v + j, sizeof b);
		r = (r ^ b) * 0x100000001b3u;
	}
	return r ^ (r >> 31);
}

struct row_job {
	const struct mb_knn *idx;
	struct row_hash *hashes;
	float *points; /* projection jobs: npoints x lanes */
};

static void
hash_job(void *arg, size_t job)
{
	struct row_job *w = arg;
	size_t r0 = job * ROW_BLOCK, r1 = r0 + ROW_BLOCK < w->idx->m ? r0 + ROW_BLOCK : w->idx->m;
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
static void
find_duplicates(struct mb_knn *idx)
{
	struct pca *pc = idx->pca;
	size_t m = idx->m, ud = (size_t)idx->dim;
	struct row_hash *h = mb_mallocarray(m, sizeof *h);
	struct row_job w = { idx, h, NULL };
	run_jobs(idx->opts.threads, (m + ROW_BLOCK - 1) / ROW_BLOCK, hash_job, &w);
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

/* Points [p0, p1) of the rows of data (row[p] of them, or p itself when row
 * is NULL), into points (pc->lanes each, from p0's), four at a time: a short
 * last group repeats its last vector and keeps only its own points, so every
 * point comes from the one kernel whatever its place. */
static void
project_rows(const struct pca *pc, const float *data, int dim, const int32_t *row, size_t p0,
	size_t p1, float *points)
{
	size_t ud = (size_t)dim, ul = (size_t)pc->lanes;
	float *work = mb_mallocarray(4 * ud, sizeof *work);
	float *out = mb_mallocarray(4 * (size_t)pc->kernel_lanes, sizeof *out);
	float *spare = mb_mallocarray(4 * ul, sizeof *spare);
	const float *x[4];
	for (size_t p = p0; p < p1; p += 4) {
		size_t n = p1 - p < 4 ? p1 - p : 4;
		for (size_t i = 0; i < 4; i++) {
			size_t q = p + (i < n ? i : n - 1);
			x[i] = data + (row ? (size_t)row[q] : q) * ud;
		}
		float *dst = points + (p - p0) * ul;
		project_points4(pc, x, dim, work, out, n == 4 ? dst : spare);
		if (n < 4)
			memcpy(dst, spare, n * ul * sizeof *spare);
	}
	free(work);
	free(out);
	free(spare);
}

static void
project_job(void *arg, size_t job)
{
	struct row_job *w = arg;
	const struct mb_knn *idx = w->idx;
	const struct pca *pc = idx->pca;
	size_t p0 = job * ROW_BLOCK,
	       p1 = p0 + ROW_BLOCK < pc->npoints ? p0 + ROW_BLOCK : pc->npoints;
	project_rows(pc, idx->data, idx->dim, pc->row, p0, p1, w->points + p0 * (size_t)pc->lanes);
}

/* Like divide(), on projected points: ind holds point numbers. */
static int32_t
divide_points(const struct pca *pc, const float *points, struct kd_tree *t, struct mb_rng *rng,
	int32_t begin, int32_t end)
{
	int32_t self = new_node(t), count = end - begin;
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
			mean[p] += v[component_lane(p)];
	}
	for (int p = 0; p < nd; p++)
		mean[p] /= ns;
	for (int i = 0; i < ns; i++) {
		const float *v = points + (size_t)t->ind[begin + i] * ul;
		for (int p = 0; p < nd; p++) {
			double e = v[component_lane(p)] - mean[p];
			var[p] += e * e;
		}
	}
	int chosen = pick_split(var, nd, rng), lane = component_lane(chosen);
	float cut = (float)mean[chosen];
	int32_t mid = split_at(t->ind, begin, end, points, ul, (size_t)lane, cut);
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

static void
build_pca_forest(struct mb_knn *idx, const struct mb_knn_projection *p)
{
	idx->pca = mb_calloc(1, sizeof *idx->pca);
	struct pca *pc = idx->pca;
	pc->candidates = p->candidates;
	principal_components(idx, p->energy);
	find_duplicates(idx);
	size_t np = pc->npoints, ul = (size_t)pc->lanes;
	float *points = mb_bigarray(np, ul * sizeof *points);
	struct row_job w = { idx, NULL, points };
	run_jobs(idx->opts.threads, (np + ROW_BLOCK - 1) / ROW_BLOCK, project_job, &w);
	int nt = idx->opts.trees < 1 ? 1 : idx->opts.trees;
	idx->opts.trees = nt;
	idx->trees = mb_calloc((size_t)nt, sizeof *idx->trees);
	for (int k = 0; k < nt; k++) {
		struct kd_tree *t = &idx->trees[k];
		struct mb_rng rng;
		mb_rng_seed(&rng, idx->opts.seed + (uint64_t)k * 0x9e3779b97f4a7c15u);
		t->ind = mb_mallocarray(np, sizeof *t->ind);
		for (size_t i = 0; i < np; i++)
			t->ind[i] = (int32_t)i;
		for (size_t i = np - 1; i > 0; i--) {
			size_t j = (size_t)mb_rng_below(&rng, (uint64_t)i + 1);
			int32_t tmp = t->ind[i];
			t->ind[i] = t->ind[j];
			t->ind[j] = tmp;
		}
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

/* A search of one block of queries: their projections, the order they are
 * searched in, the candidates and their distances. */
struct pca_search {
	const struct mb_knn *idx;
	const float *queries;
	size_t nq;
	int k, ncand;
	float *points;   /* nq x lanes */
	uint64_t *order; /* leaf position << 32 | query, sorted */
	int32_t *nbr;
	float *dist;
	int nthreads;
};

static void
project_queries_job(void *arg, size_t job)
{
	struct pca_search *s = arg;
	const struct mb_knn *idx = s->idx;
	const struct pca *pc = idx->pca;
	const struct kd_tree *t = &idx->trees[0];
	size_t q0 = job * SUB_QUERIES, q1 = q0 + SUB_QUERIES < s->nq ? q0 + SUB_QUERIES : s->nq;
	size_t ul = (size_t)pc->lanes;
	project_rows(pc, s->queries, idx->dim, NULL, q0, q1, s->points + q0 * ul);
	for (size_t q = q0; q < q1; q++) {
		const float *p = s->points + q * ul;
		/* the order: the subtree KEY_DEPTH levels down (nodes are numbered
		 * depth first, so a subtree's are consecutive) */
		int32_t node = t->root;
		for (int depth = 0; depth < KEY_DEPTH && t->nodes[node].dim >= 0; depth++) {
			const struct kd_node *nd = &t->nodes[node];
			node = p[nd->dim] < nd->cut ? nd->a : nd->b;
		}
		s->order[q] = (uint64_t)(uint32_t)node << 32 | (uint64_t)q;
	}
}

struct pca_state {
	const struct mb_knn *idx;
	const float *q; /* the query's projected point */
	struct branch_heap heap;
	float *cd;   /* candidates' bounds, ascending */
	int32_t *cp; /* their point numbers */
	int count, keep, checks, nchunks;
	uint32_t *stamp, query_id; /* several trees: points seen in this query */
};

static inline void
keep_candidate(struct pca_state *s, float d, int32_t point)
{
	int n = s->count;
	if (n == s->keep)
		n--;
	int p = n;
	while (p > 0 && s->cd[p - 1] > d) {
		s->cd[p] = s->cd[p - 1];
		s->cp[p] = s->cp[p - 1];
		p--;
	}
	s->cd[p] = d;
	s->cp[p] = point;
	s->count = n + 1;
}

/* Examines the points of a leaf of tree t: the one place where the time of a
 * search goes, so one call per leaf; the bounds of all its points after the
 * first chunk at once, the rest of a point's only while it stays below the
 * worst candidate kept. */
KERNEL static void
scan_leaf(struct pca_state *s, const struct kd_tree *t, const struct kd_node *leaf)
{
	const float *h = t->heads + (size_t)(-1 - leaf->dim) * LANES * LANES;
	lanes16 acc = { 0 };
	for (int j = 0; j < LANES; j++) {
		lanes16 v;
		memcpy(&v, h + j * LANES, sizeof v);
		v -= s->q[j];
		acc += v * v;
	}
	size_t ut = (size_t)s->idx->pca->lanes - LANES;
	for (int32_t i = leaf->a; i < leaf->b; i++) {
		int32_t point = t->ind[i];
		if (s->stamp) {
			if (s->stamp[point] == s->query_id)
				continue;
			s->stamp[point] = s->query_id;
		}
		s->checks++;
		float limit = s->count < s->keep ? INFINITY : s->cd[s->keep - 1];
		float d = acc[i - leaf->a];
		if (d < limit && t->tail)
			d += bound_distance2(
				s->q + LANES, t->tail + (size_t)i * ut, s->nchunks - 1, limit - d);
		if (d < limit)
			keep_candidate(s, d, point);
	}
}

static void
pca_descend(struct pca_state *s, int32_t tree, int32_t node, float bound)
{
	const struct kd_tree *t = &s->idx->trees[tree];
	scan_leaf(s, t,
		to_leaf(t, &s->heap, s->q, tree, node, bound,
			s->count < s->keep ? INFINITY : s->cd[s->keep - 1]));
}

/* One query's best-bin-first search: its candidates in st->cd, st->cp. */
static void
pca_search_one(struct pca_state *st, const float *point)
{
	const struct mb_knn *idx = st->idx;
	st->q = point;
	st->heap.n = 0;
	st->count = st->checks = 0;
	st->query_id++;
	for (int t = 0; t < idx->opts.trees; t++)
		pca_descend(st, t, idx->trees[t].root, 0);
	while (st->heap.n && st->checks < idx->opts.checks) {
		struct branch b = heap_pop(&st->heap);
		if (st->count == st->keep && !(b.bound < st->cd[st->keep - 1]))
			break; /* the queue is ordered: nothing nearer remains */
		pca_descend(st, b.tree, b.node, b.bound);
	}
}

/* A query's answer from its candidates' rows and squared distances: with
 * their duplicates (the same distance), sorted, the first k. */
static void
assemble(const struct pca *pc, const int32_t *rows, const double *d2, int n, int k,
	struct candidate **c, size_t *cap, int32_t *nbr, float *dist)
{
	size_t total = 0;
	for (int i = 0; i < n; i++)
		for (int32_t row = rows[i], copies = 0; row >= 0 && copies < k; copies++) {
			if (total == *cap) {
				*cap = 2 * *cap + 64;
				*c = mb_reallocarray(*c, *cap, sizeof **c);
			}
			(*c)[total++] = (struct candidate){ d2[i], row };
			row = pc->dup_next ? pc->dup_next[row] : -1;
		}
	struct candidate *a = *c;
	if (total > 64) {
		qsort(a, total, sizeof *a, by_distance);
	} else {
		for (size_t i = 1; i < total; i++) { /* in bound order: nearly sorted */
			struct candidate x = a[i];
			size_t j = i;
			while (j > 0 && by_distance(&a[j - 1], &x) > 0) {
				a[j] = a[j - 1];
				j--;
			}
			a[j] = x;
		}
	}
	for (int i = 0; i < k; i++) {
		nbr[i] = (size_t)i < total ? a[i].index : -1;
		dist[i] = (size_t)i < total ? (float)sqrt(a[i].dist) : -1;
	}
}

/* Searches the queries order[o0..o1) and writes their answers, a chunk of
 * queries at a time: the searches, then all the chunk's full distances in
 * increasing order of data row (a sweep through the data, prefetched, rather
 * than reads from anywhere), then the answers. */
static void
pca_search_range(struct pca_search *s, size_t o0, size_t o1)
{
	const struct mb_knn *idx = s->idx;
	const struct pca *pc = idx->pca;
	size_t nc = (size_t)s->ncand, ud = (size_t)idx->dim, uk = (size_t)s->k;
	size_t chunk = PAIRS_AT_ONCE / nc > 0 ? PAIRS_AT_ONCE / nc : 1;
	if (chunk > o1 - o0)
		chunk = o1 - o0;
	struct pca_state st = { .idx = idx, .keep = s->ncand, .nchunks = pc->lanes / LANES };
	st.cd = mb_mallocarray(nc, sizeof *st.cd);
	st.cp = mb_mallocarray(nc, sizeof *st.cp);
	if (idx->opts.trees > 1)
		st.stamp = mb_calloc(pc->npoints, sizeof *st.stamp);
	int32_t *rows = mb_mallocarray(chunk * nc, sizeof *rows);
	int *ncands = mb_mallocarray(chunk, sizeof *ncands);
	uint64_t *pairs = mb_mallocarray(chunk * nc, sizeof *pairs);
	uint64_t *tmp = mb_mallocarray(chunk * nc, sizeof *tmp);
	double *d2 = mb_mallocarray(chunk * nc, sizeof *d2);
	struct candidate *c = NULL;
	size_t ccap = 0;
	int bits = bits_for(idx->m);
	for (size_t c0 = o0; c0 < o1; c0 += chunk) {
		size_t c1 = c0 + chunk < o1 ? c0 + chunk : o1, npairs = 0;
		for (size_t o = c0; o < c1; o++) {
			size_t q = (size_t)(uint32_t)s->order[o], slot = o - c0;
			pca_search_one(&st, s->points + q * (size_t)pc->lanes);
			ncands[slot] = st.count;
			for (int i = 0; i < st.count; i++) {
				size_t at = slot * nc + (size_t)i;
				rows[at] = pc->row[st.cp[i]];
				pairs[npairs++] = (uint64_t)(uint32_t)rows[at] << 32 | (uint64_t)at;
			}
		}
		/* a group of queries at a time, whose rows stay in cache */
		for (size_t g0 = 0; g0 < npairs;) {
			size_t g1 = g0, group = (size_t)(uint32_t)pairs[g0] / nc / EXACT_GROUP;
			while (g1 < npairs &&
				(size_t)(uint32_t)pairs[g1] / nc / EXACT_GROUP == group)
				g1++;
			radix_sort_high(pairs + g0, tmp, g1 - g0, bits);
			for (size_t i = g0; i < g1; i++) {
				if (i + PREFETCH_AHEAD < g1) {
					const char *ahead = (const char *)(idx->data +
						(pairs[i + PREFETCH_AHEAD] >> 32) * ud);
					for (size_t b = 0; b < ud * sizeof(float); b += 64)
						__builtin_prefetch(ahead + b);
				}
				size_t at = (size_t)(uint32_t)pairs[i],
				       q = (size_t)(uint32_t)s->order[c0 + at / nc];
				d2[at] = exact_distance2(s->queries + q * ud,
					idx->data + (pairs[i] >> 32) * ud, idx->dim);
			}
			g0 = g1;
		}
		for (size_t o = c0; o < c1; o++) {
			size_t q = (size_t)(uint32_t)s->order[o], slot = o - c0;
			assemble(pc, rows + slot * nc, d2 + slot * nc, ncands[slot], s->k, &c,
				&ccap, s->nbr + q * uk, s->dist + q * uk);
		}
	}
	free(c);
	free(st.cd);
	free(st.cp);
	free(st.stamp);
	free(st.heap.b);
	free(rows);
	free(ncands);
	free(pairs);
	free(tmp);
	free(d2);
}

static void
pca_search_job(void *arg, size_t job)
{
	struct pca_search *s = arg;
	/* contiguous shares of the sorted order: neighbouring searches together */
	size_t per = (s->nq + (size_t)s->nthreads - 1) / (size_t)s->nthreads;
	size_t o0 = job * per, o1 = o0 + per < s->nq ? o0 + per : s->nq;
	if (o0 < o1)
		pca_search_range(s, o0, o1);
}

static void
pca_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	const struct pca *pc = idx->pca;
	int ncand = pc->candidates > 0 ? pc->candidates : mb_knn_default_candidates(k);
	if (ncand < k)
		ncand = k;
	if ((size_t)ncand > pc->npoints)
		ncand = (int)pc->npoints;
	struct pca_search s = { idx, queries, nq, k, ncand, NULL, NULL, nbr, dist,
		idx->opts.threads };
	s.points = mb_mallocarray(nq, (size_t)pc->lanes * sizeof *s.points);
	s.order = mb_mallocarray(nq, sizeof *s.order);
	run_jobs(idx->opts.threads, (nq + SUB_QUERIES - 1) / SUB_QUERIES, project_queries_job, &s);
	uint64_t *tmp = mb_mallocarray(nq, sizeof *tmp);
	radix_sort_high(s.order, tmp, nq, bits_for(idx->trees[0].nnodes));
	free(tmp);
	if ((size_t)s.nthreads > nq)
		s.nthreads = (int)nq;
	run_jobs(s.nthreads, (size_t)s.nthreads, pca_search_job, &s);
	free(s.points);
	free(s.order);
}

/* ---- FLANN search ---- */

static void
flann_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	int nn = (size_t)k < idx->m ? k : (int)idx->m;
	size_t nres = nq * (size_t)nn;
	int *ind = mb_mallocarray(nres, sizeof *ind);
	float *d2 = mb_mallocarray(nres, sizeof *d2);
	for (size_t i = 0; i < nres; i++)
		ind[i] = -1;
	struct FLANNParameters p = idx->params;
	if (flann_find_nearest_neighbors_index_float(
		    idx->flann, (float *)queries, (int)nq, ind, d2, nn, &p) < 0)
		mb_die("mb_knn_search: FLANN search failed");
	struct candidate *cand = mb_mallocarray((size_t)nn, sizeof *cand);
	int32_t *ind32 = mb_mallocarray((size_t)nn, sizeof *ind32);
	for (size_t q = 0; q < nq; q++) {
		for (int i = 0; i < nn; i++)
			ind32[i] = ind[q * (size_t)nn + (size_t)i];
		finish_query(idx, queries + q * (size_t)idx->dim, ind32, nn, k, cand,
			nbr + q * (size_t)k, dist + q * (size_t)k);
	}
	free(cand);
	free(ind32);
	free(ind);
	free(d2);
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
		flann_search(idx, queries, nq, k, nbr, dist);
	else if (idx->pca)
		pca_search(idx, queries, nq, k, nbr, dist);
	else
		run_threads(
			idx->trees ? forest_worker : exact_worker, idx, queries, nq, k, nbr, dist);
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
