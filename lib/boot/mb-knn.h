/*
 * mb-knn.h - neighbourhoods and local weights in uniform key space (paper
 * §3.3): the k nearest uniform matching vectors of a uniform key (knn.c,
 * behind mb-knn) and the weights that combine them (lle.c, behind mb-lle).
 */
#ifndef MB_KNN_H
#define MB_KNN_H

/* mb-lle's default sum weight for MB_LLE_SOFT (mb-lle(1) says why) */
#define MB_LLE_SOFT_DEFAULT 0.1
/* the largest sum weight mb-lle takes, and the one that means sum w = 1 */
#define MB_LLE_SUM_HARD 1e6

#include <stddef.h>
#include <stdint.h>

/* ---- knn.c ---- */

/* mb-knn's default k (mb-knn(1) gives the measurements): a table of at most
 * MB_KNN_K_ALL vectors, a plain set of representatives, is taken whole (the
 * non-negative weights pick their own few); a larger one, an enlarged set
 * (§3.4), is searched for the MB_KNN_K_LOCAL nearest. */
#define MB_KNN_K_ALL 512
#define MB_KNN_K_LOCAL 64
static inline int
mb_knn_default_k(size_t m)
{
	return m <= MB_KNN_K_ALL ? (int)m : MB_KNN_K_LOCAL;
}

/* Below this many elements (M x DIM) an exact search is the default: it costs
 * about as much per query as a kd-tree search with the default checks. */
#define MB_KNN_EXACT_DEFAULT_ELEMS (1L << 21)

enum mb_knn_search {
	MB_KNN_EXACT,  /* blocked brute force */
	MB_KNN_FOREST, /* our randomised kd-trees, seeded: reproducible */
	MB_KNN_FLANN   /* FLANN's randomised kd-trees: not reproducible (FLANN
	                   1.9 shuffles from std::random_device), for comparison */
};

/* mb-knn's defaults for MB_KNN_FOREST over principal components (mb-knn(1)
 * gives the measurements behind them) */
#define MB_KNN_ENERGY_DEFAULT 0.99
#define MB_KNN_PCA_TREES_DEFAULT 1
#define MB_KNN_PCA_CHECKS_DEFAULT 256
/* at most this many principal components are searched */
#define MB_KNN_PCA_MAX_DIMS 120

struct mb_knn_opts {
	enum mb_knn_search search;
	int trees;     /* randomised kd-trees */
	int checks;    /* data vectors examined per query (FLANN's "checks") */
	int threads;   /* worker threads for searching */
	uint64_t seed; /* random seed of the trees */
};

/* MB_KNN_FOREST over principal components (mb_knn_build_projected). */
struct mb_knn_projection {
	/* > 0: the trees are built and searched on the leading principal
	 * components of the data (computed from the data, deterministically) that
	 * keep this fraction of its variance, at most MB_KNN_PCA_MAX_DIMS, and
	 * exactly repeated vectors are indexed once; 0: on all dim coordinates */
	double energy;
	/* the candidates nearest by their projected bound whose full distance
	 * decides the answer; 0: mb_knn_default_candidates(k) */
	int candidates;
};

/* 3k up to k = 32, then k + 64; at least k + 2: the default candidates for
 * k neighbours (mb-knn(1) -r) */
int mb_knn_default_candidates(int k);

struct mb_knn;

/* An index over the m x dim row-major vectors `data`, which must outlive it
 * (it is not copied).  Dies on m = 0 or a FLANN failure.  A forest is
 * unprojected. */
struct mb_knn *mb_knn_build(const float *data, size_t m, int dim, const struct mb_knn_opts *o);
/* The same with a projection for MB_KNN_FOREST (NULL: none; ignored by the
 * other searches).  The principal components come from single-precision
 * matrix products and LAPACK: set mb_blas_threads(1) first for results
 * independent of the machine's cores. */
struct mb_knn *mb_knn_build_projected(const float *data, size_t m, int dim,
	const struct mb_knn_opts *o, const struct mb_knn_projection *p);
void mb_knn_free(struct mb_knn *idx);

/* The principal components searched (0 when the search is not projected),
 * and the fraction of the data's variance they keep. */
int mb_knn_dims(const struct mb_knn *idx, double *energy_kept);

/* The k nearest data vectors of each of the nq queries (nq x dim): nbr and
 * dist are nq x k, nearest first, distances Euclidean and recomputed in double
 * from the data whatever the search, ties broken by the lower index.  Slots
 * beyond m get nbr -1, dist -1.  The result of a query depends only on the
 * query and the index, never on nq, the block it came in or the thread count. */
void mb_knn_search(const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr,
	float *dist);

/* The mean distance of data vectors to their k nearest others (self
 * excluded), over at most max_samples vectors evenly spaced through the data
 * (all of them when m <= max_samples).  0 when m = 1. */
double mb_knn_self_mean(const struct mb_knn *idx, int k, size_t max_samples);

/* Outliers (§3.3): neighbours after the first whose distance exceeds limit
 * get nbr -1 and dist -1.  The nearest is always kept, so every texel keeps a
 * representative.  Returns the number removed.  limit <= 0 removes nothing. */
int mb_knn_remove_outliers(int k, int32_t *nbr, float *dist, double limit);

/* Inserts (d, i) into the list cd, ci of *count entries ascending by d, of
 * at most keep: after the entries of equal d (the first found wins a tie),
 * and not at all when the list is full and d is not below its last.  The
 * scans of every search keep their candidates so. */
void mb_knn_keep_best(float *cd, int32_t *ci, int *count, int keep, float d, int32_t i);

/* knn-streams.c: fn(r, ctx) for every stream of stdin in turn (r at its
 * header), each written before the next is read; then stdout is closed. */
struct mbs_reader;
void mb_knn_each_stream(void (*fn)(struct mbs_reader *r, void *ctx), void *ctx);

/* ---- lle.c ---- */

enum mb_lle_method {
	MB_LLE_LLE,     /* eq. 11-12 with clamping, as in the paper */
	MB_LLE_CONVEX,  /* min ||key - sum w_p v_p||, w >= 0, sum w = 1 */
	MB_LLE_NEAREST, /* w = 1 on the nearest */
	MB_LLE_GLOBAL,  /* CONVEX over all M vectors */
	MB_LLE_NNLS,    /* w >= 0 only, over all M vectors */
	MB_LLE_NONNEG,  /* w >= 0 only, over the k neighbours */
	MB_LLE_SOFT,    /* w >= 0 and a penalty on (sum w - 1)^2 */
	MB_LLE_NMETHODS
};

/* eps: relative cut-off of small singular values for MB_LLE_LLE;
 * locality: weight of the penalty sum_p (w_p |key - cand_p|)^2 for
 * MB_LLE_CONVEX, MB_LLE_NONNEG and MB_LLE_SOFT (0: none); sum_weight: for
 * MB_LLE_SOFT, the weight of the penalty (sum w - 1)^2 relative to the mean
 * squared candidate norm (0: MB_LLE_NONNEG; MB_LLE_SUM_HARD or more:
 * MB_LLE_CONVEX). */
struct mb_lle_params {
	double eps, locality, sum_weight;
	/* for one key: its candidates' Gram matrix (mb_lle_gram) when the
	 * method reduces through one (mb_lle_reduces), used instead of cand,
	 * which may then be NULL; NULL: made from cand */
	const double *gram;
};

/* "lle", "convex", ... -> method, or -1 */
int mb_lle_method_parse(const char *name);
const char *mb_lle_method_name(enum mb_lle_method m);

/* Scratch, in doubles, for mb_lle_weights with n candidates of dim elements. */
size_t mb_lle_work_size(enum mb_lle_method m, int dim, int n);

/*
 * Weights of the n candidate vectors cand[0..n-1] (dim floats each) that
 * reconstruct key: w[0..n-1], each >= 0, summing to 1 (NNLS: >= 0 only).
 * eps: relative cut-off of small singular values for MB_LLE_LLE.  Returns 0,
 * or -1 if the solver failed (a non-finite input, no convergence).
 * For MB_LLE_GLOBAL and MB_LLE_NNLS, `a` may give the dim x n row-major
 * matrix of candidates in double (the same for every key, built once with
 * mb_lle_global_matrix) and cand is then unused.
 */
int mb_lle_weights(enum mb_lle_method m, int dim, int n, const float *key, const float *const *cand,
	const double *a, const struct mb_lle_params *par, double *w, double *work);
/* The dim x n matrix whose column p is cand[p]. */
double *mb_lle_global_matrix(int dim, int n, const float *const *cand);

/*
 * The reduction of convex, nonneg and soft when dim > n + 1 (mb_lle_reduces)
 * starts from the Gram matrix of [cand_0 - key, ..., cand_{n-1} - key, key]:
 * mb_lle_gram writes its upper triangle, c(i, j) at c[j * (n + 1) + i] for i
 * <= j, each element from its two rows alone (so the Gram matrix of some of
 * the candidates is the matching part of all of theirs); dm is scratch of
 * mb_lle_gram_scratch(dim, n) doubles.  mb-knn -g writes it, so that mb-lle
 * -g needs the table's header only.
 */
int mb_lle_reduces(enum mb_lle_method m, int dim, int n);
size_t mb_lle_gram_scratch(int dim, int n);
void mb_lle_gram(int dim, int n, const float *key, const float *const *cand, double *dm, double *c);
/* the elements of mbnbr(5)'s nbr_gram for k slots: the upper triangle of
 * k + 1 rows, the key last */
size_t mb_lle_gram_elems(int k);

/* |a - b|^2 over dim elements, in double: the distance the weights see. */
double mb_lle_dist2(const float *a, const float *b, int dim);

#endif
