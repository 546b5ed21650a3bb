/*
 * mb-svbrdf.h - the reconstructed SVBRDF (formats/mbsvbrdf.5): a spatial
 * stream whose texels name k representatives and their weights, and the
 * table of representatives they name.  The BRDF of texel x is
 *
 *   b_x = sum_s w[s] b_{rep[s]}        (paper eq. 5)
 *
 * or, for a reconstruction against enlarged references (sec. 3.4), with
 * the frame R_s of each slot (eq. 13; field frame f32[9k]):
 *
 *   b_x(o, i) = sum_s w[s] b_{rep[s]}(R_s^T o, R_s^T i)
 *
 * so anything linear in the BRDF (a rendering, a BRDF vector) is computed
 * once per representative and mixed per texel with mb_svbrdf_mix.
 */
#ifndef MB_SVBRDF_H
#define MB_SVBRDF_H

#include <stddef.h>

#include "brdf/mb-brdf.h"

struct mbs_header;
struct mbs_field;
struct mbs_table;

/* |sum w - 1| allowed: LLE weights are stored as f32, whose rounding leaves
 * sums within k * 6e-8 of 1; anything further off is not eq. 5. */
#define MB_SVBRDF_WSUM_TOL 1e-4

/* The representative table: records are read (and checked) one at a time,
 * so a large table never holds more than one tabulated NDF in memory. */
struct mb_reps {
	struct mbs_table *table;
	struct mb_brdf_fields f;
	size_t n;
};
/* Loads the table and finds its fields; dies "path: ..." */
void mb_reps_load(struct mb_reps *r, const char *path);
void mb_reps_free(struct mb_reps *r);
/* Fills b (zeroed or initialised) from record i and prepares it; dies
 * "path: record i+1: reason" on a bad record. */
void mb_reps_get(const struct mb_reps *r, size_t i, struct mb_brdf *b);

/* The rep i32[k] and w f32[k] fields of an SVBRDF stream. */
struct mb_svbrdf_fields {
	int k;
	const struct mbs_field *rep, *w;
	int free_sum;                  /* LLE=nnls, nonneg or soft: non-negative fits whose
	                 * weights need not sum to 1 (but must be >= 0) */
	const struct mbs_field *frame; /* f32[9k], or NULL: every slot unframed */
	const struct mbs_field *normal, *tangent; /* f32[3] each, or NULL */
};
/* 1 when the header's LLE key names a method whose weights need not sum to
 * 1 (nnls, the Lawrence et al. style global fit). */
int mb_weights_free_sum(const struct mbs_header *h);
/* The slots of a spatial stream of texels (an SVBRDF's rep, mb-lle's nbr):
 * the index field `index` and its weights w f32, k of each (at most 1024);
 * returns k.  Dies "src: ..." when either is missing, their sizes differ,
 * k is too large ("src: 2000 <what> a texel; at most 1024") or the stream
 * is not spatial. */
int mb_slot_fields(const struct mbs_header *h, const char *index, const char *what, const char *src,
	const struct mbs_field **fi, const struct mbs_field **fw);
/* Dies "src: ..." when rep or w is missing, their sizes differ, or the
 * stream is not spatial. */
void mb_svbrdf_find_fields(struct mb_svbrdf_fields *f, const struct mbs_header *h, const char *src);
/*
 * Reads a texel's slots and checks them against a table of n entries:
 * index in [-1, n), -1 with weight 0, weights finite, summing to 1 within
 * MB_SVBRDF_WSUM_TOL (with free_sum: non-negative instead).  Returns NULL or a static message for the caller to
 * prefix with file and record.
 */
const char *
mb_svbrdf_get(const struct mb_svbrdf_fields *f, const void *rec, size_t n, int *rep, float *w);
/* The frames of a texel's slots (9 doubles each, row-major, world = R
 * local), as stored; identity for every slot when the stream has none.
 * Returns NULL or a static message: a frame not finite or not a rotation
 * within f32 rounding (|R^T R - I| <= 1e-4, det > 0). */
const char *mb_svbrdf_frames(const struct mb_svbrdf_fields *f, const void *rec, double *frames);
/* The same check on one frame. */
const char *mb_frame_check(const double R[9]);
/* The same checks on slots already read (mb-maps checks nbr/w with it). */
const char *mb_weights_check(int k, const int *idx, const float *w, size_t n, int free_sum);

/*
 * out[0..dim) = sum_s w[s] vec[s][0..dim) over the slots whose vec is not
 * NULL (an empty slot), accumulated in double in slot order, so the result
 * does not depend on how the work was split.
 */
void mb_svbrdf_mix(int k, const float *const *vec, const float *w, size_t dim, float *out);

#endif
