/*
 * mb-truth.h - the ground-truth SVBRDF of a virtual material (formats/mbtruth.5):
 * per texel the analytic parameters of the microfacet model of mb-brdf.h,
 * written by mb-synth as truth.mbs and read by the tools that measure a
 * reconstruction against it (mb-eval) or render the truth (mb-render).
 *
 * A texel's BRDF is defined as the representative that mb_brdf_analytic
 * tabulates from these parameters at TRUTH_RES (a key of truth.mbs, default
 * 100): every tool that needs the truth goes through mb_truth_brdf, so keys,
 * errors and renderings all see the same BRDF.
 */
#ifndef MB_TRUTH_H
#define MB_TRUTH_H

#include "brdf/mb-brdf.h"

struct mbs_header;
struct mbs_field;

#define MB_TRUTH_RES_DEFAULT 100

struct mb_truth {
	float rho_d[3];          /* diffuse, BRDF units (1/sr), >= 0 */
	float c_s[3];            /* specular coefficient, >= 0 */
	float ior[3], kappa[3];  /* complex index per channel, as mb_brdf's;
	                          * all 0 for F = 1 */
	struct mb_ndf_param ndf; /* the analytic NDF */
	int material;            /* base material the texel mostly belongs to, >= 0 */
	/*
	 * The texel's shading frame (paper eq. 13): the analytic BRDF above is
	 * defined in a local frame whose z is `normal` (unit, in sample
	 * coordinates, z > 0) and whose tangent is x tilted with it, i.e. the
	 * frame mb_frame_make(normal, 0).  The lobe's own turn about the normal
	 * stays in ndf.angle.  Set by mb_truth_get and mb_truth_set_normal;
	 * `tilted` is 0 for normal = +z (frame = identity), where every caller
	 * passes a NULL frame and flat materials evaluate exactly as before.
	 */
	float normal[3];
	double frame[9];
	int tilted;
};

/* The fields of a truth record in one stream's layout. */
struct mb_truth_fields {
	const struct mbs_field *rho_d, *c_s, *ndf, *material;
	struct mb_ior_field ior;
	const struct mbs_field *normal; /* NULL in streams older than issue 8: +z */
};

/* Appends rho_d f32[3], c_s f32[3], ior f32[6] (n then k per channel),
 * ndf f32[5], material i32, normal f32[3].  ndf holds kind (enum
 * mb_ndf_kind), ax, ay, angle, tilt (radians).  Older streams have eta f32
 * for ior: a dielectric (0: F = 1). */
void mb_truth_add_fields(struct mbs_header *h);
/* Finds them; dies "src: no field ..." when one is missing or malformed
 * (normal may be absent: every texel is then flat, normal +z). */
void mb_truth_find_fields(struct mb_truth_fields *f, const struct mbs_header *h, const char *src);
/* Reads a record into t.  Returns NULL, or a static message for the caller
 * to prefix with file and record (mbs_die_record): a value not finite,
 * rho_d or c_s negative, an index mb_fresnel_check rejects and not all 0
 * (an old eta outside (1, 3] and not 0), an unknown NDF kind,
 * roughness outside [1e-4, 2], tilt outside [0, pi/3], material < 0, a
 * normal not finite, not unit within 1e-3 or not above the horizon.  The
 * normal is renormalised and the frame set. */
const char *mb_truth_get(struct mb_truth *t, const struct mb_truth_fields *f, const void *rec);
/* Writes t (a normal of all zeros is written as +z). */
void mb_truth_put(const struct mb_truth *t, const struct mb_truth_fields *f, void *rec);
/* ior := eta, kappa := 0 in every channel (eta 0: F = 1) */
void mb_truth_set_eta(struct mb_truth *t, double eta);
/* normal := n / |n| (n = 0: +z), frame and tilted to match. */
void mb_truth_set_normal(struct mb_truth *t, const double n[3]);
/* The frame to evaluate the truth BRDF with: NULL when the texel is flat. */
const double *mb_truth_frame(const struct mb_truth *t);
/* The texel's tangent in sample coordinates: the lobe x axis, i.e. the frame
 * mb_frame_make(normal, ndf.angle) applied to x (unit). */
void mb_truth_tangent(const struct mb_truth *t, double tan[3]);

/* TRUTH_RES of a truth (or keys) header: MB_TRUTH_RES_DEFAULT when absent,
 * dies "src: ..." when malformed or outside [1, MB_NDF_RES_MAX]. */
int mb_truth_res(const struct mbs_header *h, const char *src);

/*
 * The texel's BRDF in its local frame: mb_brdf_analytic at ndf_res
 * (tabulate + prepare); evaluate it with mb_truth_frame(t).  Like
 * mb_brdf_analytic, b is overwritten without being freed: release it with
 * mb_brdf_free before the next call.
 */
void mb_truth_brdf(const struct mb_truth *t, int ndf_res, struct mb_brdf *b);

#endif
