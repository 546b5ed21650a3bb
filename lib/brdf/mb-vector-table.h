/*
 * mb-vector-table.h - a vector per item of a representative table, and the
 * distances between them: the common core of mb-cull, mb-dim and mb-tau.
 *
 * An item is a base representative (a record of a reps table, formats/mbrep.5)
 * seen through an optional frame (eq. 13).  Today items are the records
 * themselves; enlarged references (a base index and a frame per item, issue
 * 8) use the same calls with rep[] and frames[] filled in.
 *
 * Each item's vector is computed once, by a caller-chosen function of the
 * prepared BRDF (the BRDF vector of mb-brdf.h by default), on `threads`
 * threads; every vector and distance depends only on its own item(s), so the
 * results are the same for any thread count.
 */
#ifndef MB_BVTABLE_H
#define MB_BVTABLE_H

#include <stddef.h>

struct mb_brdf;
struct mbs_table;

/* The vector of one item: writes `size` floats to out.  R is the item's
 * frame (NULL: none).  Must be safe to call from several threads. */
typedef void mb_bvtable_fn(const void *ctx, const struct mb_brdf *b, const double *R, float *out);

struct mb_bvtable {
	size_t n;      /* items */
	size_t size;   /* floats per vector */
	float *vec;    /* n * size, item-major */
	double *dist2; /* n * n squared Euclidean distances (symmetric, zero
	                   * diagonal), NULL until mb_bvtable_distances */
};

/*
 * Vectors of n items of the reps table: item i is record rep[i] (rep NULL:
 * record i, n = reps->n) with frame frames + 9 i (frames NULL: none).  fn
 * NULL means the BRDF vector at no x no views and ni x ni lights
 * (mb_brdfvec_fill; ctx is then unused and size is set from no, ni).
 * A representative that does not load dies "reps: record I: message".
 */
void mb_bvtable_compute(struct mb_bvtable *t, const struct mbs_table *reps, size_t n,
	const size_t *rep, const double *frames, mb_bvtable_fn *fn, const void *ctx, size_t size,
	int no, int ni, int threads);
/* BRDF vectors (default resolution when no or ni is 0) of every record. */
void
mb_bvtable_brdfvec(struct mb_bvtable *t, const struct mbs_table *reps, int no, int ni, int threads);
/* All pairwise squared distances, accumulated in double (no cancellation: a
 * sum of squared differences), O(n^2 size) work spread over threads. */
void mb_bvtable_distances(struct mb_bvtable *t, int threads);
/* Frees the vectors, keeping the distances. */
void mb_bvtable_drop_vectors(struct mb_bvtable *t);
void mb_bvtable_free(struct mb_bvtable *t);

static inline double
mb_bvtable_d2(const struct mb_bvtable *t, size_t i, size_t j)
{
	return t->dist2[i * t->n + j];
}

/* The mean over items of the distance to the k-th nearest other item
 * (k = 1: the nearest neighbour; k > n - 1 is clamped).  Needs distances;
 * 0 when n < 2. */
double mb_bvtable_mean_knn_dist(const struct mb_bvtable *t, size_t k);

/* "no,ni" (e.g. "8,16") for the -b option of the tools; exits 2 on bad text. */
void mb_bvtable_parse_res(const char *s, int *no, int *ni);

#endif
