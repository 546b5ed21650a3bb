/*
 * knn-internal.h - what the files of knn (lib/boot/knn*.c) share and nothing
 * else sees: the index, the kd-trees both forests are made of, the vector
 * lane types and kernels' attributes, and the pieces each search takes from
 * another.  knn.c says how the searches work.
 */
#ifndef MB_KNN_INTERNAL_H
#define MB_KNN_INTERNAL_H

#include <flann/flann.h>
#include <stdint.h>
#include <string.h>

#include "boot/mb-knn.h"
#include "core/mb-core.h"

#define SUB_QUERIES 64   /* queries in one sgemm, and in one block of any search */
#define SPLIT_SAMPLE 100 /* points whose variance chooses a split */
#define ROW_BLOCK 1024   /* data rows hashed or projected by one block */

/* the forest over principal components */
#define LANES 16         /* floats summed at once; a projected point is whole chunks */
#define RESIDUAL_LANE 15 /* the lane of the residual norm; components skip it */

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

/* A candidate neighbour: its data row and distance (ordered by
 * knn_by_distance). */
struct candidate {
	double dist;
	int32_t index;
};

/* A branch of a kd-tree not yet explored, and the queue of them, nearest
 * bound first (a binary heap). */
struct branch {
	float bound;
	int32_t tree, node;
};

struct branch_heap {
	struct branch *b;
	size_t n, cap;
};

/* ---- vector kernels ----
 *
 * Lane-wise arithmetic in GCC vector types, so the order of every sum is
 * fixed by the code and not by the instruction set; each kernel is compiled
 * for three of them, with multiply-add fused where the processor has it. */

typedef float lanes16 __attribute__((vector_size(16 * sizeof(float))));
typedef float lanes8 __attribute__((vector_size(8 * sizeof(float))));
typedef float lanes4 __attribute__((vector_size(4 * sizeof(float))));
typedef double dlanes4 __attribute__((vector_size(4 * sizeof(double))));

#define KERNEL MB_CLONES_FMA

/* The sum of 16 lanes held as two halves of 8, in a fixed order.  Kernels
 * keep 16 lanes as two halves: GCC lowers a 16-lane type through memory on a
 * processor whose registers hold 8 (AVX2), which made mb-knn's scans there
 * 3x slower than the vector width explains. */
static inline float
sum16(lanes8 lo, lanes8 hi)
{
	lo += hi;
	lanes4 l4, h4;
	memcpy(&l4, &lo, sizeof l4);
	memcpy(&h4, (const char *)&lo + sizeof l4, sizeof h4);
	l4 += h4;
	return (l4[0] + l4[2]) + (l4[1] + l4[3]);
}

/* The lane of principal component p in a projected point. */
static inline int
knn_component_lane(int p)
{
	return p < RESIDUAL_LANE ? p : p + 1;
}

/* knn.c: the common end of every search */
double knn_exact_distance2(const float *a, const float *b, int dim);
int knn_by_distance(const void *pa, const void *pb);
void knn_finish_query(const struct mb_knn *idx, const float *q, const int32_t *ind, int n, int k,
	struct candidate *c, int32_t *nbr, float *dist);

/* knn-exact.c: the brute-force scan */
void knn_exact_build(struct mb_knn *idx);
void knn_exact_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist);

/* knn-tree.c: the kd-tree pieces both forests share */
void knn_start_tree(struct kd_tree *t, size_t n, uint64_t seed, int tree, struct mb_rng *rng);
int32_t knn_new_node(struct kd_tree *t);
int knn_pick_split(const double *var, int n, struct mb_rng *rng);
int32_t knn_split_at(int32_t *ind, int32_t begin, int32_t end, const float *rows, size_t stride,
	size_t col, float cut);
void knn_heap_push(struct branch_heap *h, float bound, int32_t tree, int32_t node);
struct branch knn_heap_pop(struct branch_heap *h);
const struct kd_node *knn_to_leaf(const struct kd_tree *t, struct branch_heap *h, const float *q,
	int32_t tree, int32_t node, float bound, float worst);

/* knn-forest.c: the forest on all coordinates */
void knn_forest_build(struct mb_knn *idx);
void knn_forest_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist);

/* knn-sort.c */
void knn_radix_sort_high(uint64_t *a, uint64_t *tmp, size_t n, int bits);
int knn_bits_for(size_t n);

/* knn-pca.c: principal components and the projection onto them */
void knn_principal_components(struct mb_knn *idx, double energy);
void knn_project_rows(const struct pca *pc, const float *data, int dim, const int32_t *row,
	size_t p0, size_t p1, float *points);

/* knn-dup.c: exact duplicates, indexed once */
void knn_find_duplicates(struct mb_knn *idx);

/* knn-projected.c, knn-projected-search.c: the forest over principal
 * components */
void knn_projected_build(struct mb_knn *idx, const struct mb_knn_projection *p);
void knn_projected_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist);

/* knn-flann.c: FLANN's forest, the reference */
void knn_flann_build(struct mb_knn *idx);
void knn_flann_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist);

#endif
