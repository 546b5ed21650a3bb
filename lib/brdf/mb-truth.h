/*
 * mb-truth.h - the ground-truth SVBRDF of a virtual material (formats/mbtruth.5):
 * per texel the analytic parameters of the microfacet model of mb-brdf.h
 * (the "base") and a kind that says what the texel's BRDF is made of,
 * written by mb-synth as truth.mbs and read by the tools that measure a
 * reconstruction against it (mb-eval) or render the truth (mb-render, the
 * simulators of lib/sim).
 *
 * The base is the representative that mb_brdf_analytic tabulates from the
 * microfacet parameters at TRUTH_RES (a key of truth.mbs, default 100).
 * The kinds (formats/mbtruth.5, KINDS, has the equations):
 *   microfacet  the base alone: exactly mb's representative model
 *   clearcoat   a sharp dielectric GGX coat over the base, the base seen
 *               through the coat's Fresnel transmission both ways
 *   oren-nayar  the base's diffuse term replaced by Oren & Nayar's (1994)
 *               rough diffuse of slope deviation sigma
 *   fabric      the base plus a Charlie sheen (Estevez & Kulla 2017) with
 *               Neubelt & Pettineo's (2013) velvet visibility, and a
 *               retro-reflective lobe about the view
 *   measured    a tabulated isotropic BRDF (mb-measured.h) named by a key
 *               MEASURED_k of the stream, plus the base
 * Only microfacet texels are representatives; the others are the
 * reflectance mb's model does not represent exactly (issue 15).
 *
 * Every tool that needs a truth BRDF goes through one API (below,
 * truth-model.c): mb_truth_prepare a texel, then mb_truth_eval,
 * mb_truth_eval_lights or mb_truth_vec, then mb_truth_model_free; so keys,
 * errors and renderings all see the same BRDF.  For microfacet texels these
 * are exactly mb_brdf_eval, mb_brdf_eval_lights and mb_brdfvec_fill of
 * mb_truth_brdf's table (the same floats).
 */
#ifndef MB_TRUTH_H
#define MB_TRUTH_H

#include <stddef.h>

#include "brdf/mb-brdf.h"

struct mb_measured;
struct mbs_header;
struct mbs_field;

#define MB_TRUTH_RES_DEFAULT 100

/* A texel's kind (the field kind i32; absent: every texel microfacet). */
enum mb_truth_kind {
	MB_TRUTH_MICROFACET = 0,
	MB_TRUTH_CLEARCOAT = 1,
	MB_TRUTH_OREN_NAYAR = 2,
	MB_TRUTH_FABRIC = 3,
	MB_TRUTH_MEASURED = 4
};
#define MB_TRUTH_NKINDS 5
#define MB_TRUTH_NPARAM 8     /* the field param f32[8] */
#define MB_TRUTH_MEASURED_MAX 64 /* keys MEASURED_0 .. MEASURED_63 */

/*
 * The parameters of each kind, param[k] (the rest must be 0):
 *   clearcoat   0 coat weight w in [0, 1] (0: the base alone), 1 coat GGX
 *               roughness in [1e-3, 1], 2 coat index in [1.05, 3]
 *   oren-nayar  0 sigma, the facets' slope deviation, radians in [0, pi/2]
 *               (0: Lambertian, the base exactly)
 *   fabric      0-2 sheen colour (RGB) in [0, 1], 3 sheen roughness in
 *               [0.05, 1], 4 retro-reflection weight in [0, 1], 5 its
 *               exponent in [1, 200]
 *   measured    0 the table: k of MEASURED_k, an integer
 */
/* "microfacet", ... ; NULL for an unknown kind */
const char *mb_truth_kind_name(int kind);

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
	int kind;                     /* enum mb_truth_kind */
	float param[MB_TRUTH_NPARAM]; /* the kind's parameters, above */
};

/* The fields of a truth record in one stream's layout. */
struct mb_truth_fields {
	const struct mbs_field *rho_d, *c_s, *ndf, *material;
	struct mb_ior_field ior;
	const struct mbs_field *normal; /* NULL in streams older than issue 8: +z */
	const struct mbs_field *kind, *param; /* NULL in version 1 streams: microfacet */
	int nmeasured;                  /* keys MEASURED_0 .. MEASURED_{n-1} */
};

/* Appends rho_d f32[3], c_s f32[3], ior f32[6] (n then k per channel),
 * ndf f32[5], material i32, normal f32[3].  ndf holds kind (enum
 * mb_ndf_kind), ax, ay, angle, tilt (radians).  Older streams have eta f32
 * for ior: a dielectric (0: F = 1).  This is version 1 of the record: every
 * texel microfacet. */
void mb_truth_add_fields(struct mbs_header *h);
/* Version 2: the same and kind i32, param f32[8] (streams with texels of
 * other kinds; a stream of microfacet texels stays version 1, so that its
 * bytes do not change). */
void mb_truth_add_kind_fields(struct mbs_header *h);
/* Finds them; dies "src: no field ..." when one is missing or malformed
 * (normal may be absent: every texel is then flat, normal +z; kind and
 * param may be absent together: every texel microfacet), and counts the
 * MEASURED_k keys (consecutive from 0; dies on more than
 * MB_TRUTH_MEASURED_MAX or an empty value). */
void mb_truth_find_fields(struct mb_truth_fields *f, const struct mbs_header *h, const char *src);
/* Reads a record into t.  Returns NULL, or a static message for the caller
 * to prefix with file and record (mbs_die_record): a value not finite,
 * rho_d or c_s negative, an index mb_fresnel_check rejects and not all 0
 * (an old eta outside (1, 3] and not 0), an unknown NDF kind,
 * roughness outside [1e-4, 2], tilt outside [0, pi/3], material < 0, a
 * normal not finite, not unit within 1e-3 or not above the horizon, an
 * unknown kind, a kind's parameter outside its range (one message for each,
 * naming it), a measured table index that is not an integer naming a
 * MEASURED_k of the stream.  The normal is renormalised and the frame set. */
const char *mb_truth_get(struct mb_truth *t, const struct mb_truth_fields *f, const void *rec);
/* Writes t (a normal of all zeros is written as +z); dies when t is not
 * microfacet and the layout has no kind field. */
void mb_truth_put(const struct mb_truth *t, const struct mb_truth_fields *f, void *rec);
/* NULL, or what is wrong with t's kind and parameters (as mb_truth_get;
 * nmeasured: the tables the stream names) */
const char *mb_truth_check_kind(const struct mb_truth *t, int nmeasured);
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
 * The texel's base in its local frame: mb_brdf_analytic at ndf_res
 * (tabulate + prepare); evaluate it with mb_truth_frame(t).  Like
 * mb_brdf_analytic, b is overwritten without being freed: release it with
 * mb_brdf_free before the next call.  For a microfacet texel this is its
 * BRDF; for any other kind it is only a part of it, and mb_truth_brdf dies
 * ("truth kind K is not mb's model: ...") rather than give it as the BRDF:
 * use mb_truth_prepare.
 */
void mb_truth_brdf(const struct mb_truth *t, int ndf_res, struct mb_brdf *b);

/* ---- truth-lib.c: the measured tables a truth stream names ---- */

/*
 * A truth stream names its measured tables in keys MEASURED_0=path,
 * MEASURED_1=path, ...; a texel of kind measured picks one by param[0].
 * A relative path is taken from the truth file's directory (from the
 * working directory for a stream read from stdin).  The set loads every
 * named table once, shared by all texels and threads.
 */
struct mb_truth_lib;
/* The tables of a truth header read from file src; dies "src: MEASURED_k:
 * path: message" when one cannot be read (one line naming the file). */
struct mb_truth_lib *mb_truth_lib_open(const struct mbs_header *h, const char *src);
/* n tables from paths as given (relative to the working directory); dies
 * "path: message". */
struct mb_truth_lib *mb_truth_lib_new(int n, const char *const *paths);
/* The path of table k as resolved (what mb-synth writes as MEASURED_k). */
const char *mb_truth_lib_path(const struct mb_truth_lib *lib, int k);
int mb_truth_lib_count(const struct mb_truth_lib *lib); /* 0 for NULL */
void mb_truth_lib_free(struct mb_truth_lib *lib);      /* NULL is fine */

/* ---- truth-model.c: evaluating any texel's truth ---- */

/*
 * A texel's truth prepared for evaluation: the base tabulated (skipped when
 * the kind adds nothing of it: a measured texel whose rho_d and c_s are 0),
 * a clearcoat's coat tabulated the same way, a measured texel's table from
 * lib.  Directions are in sample coordinates; the texel's frame
 * (mb_truth_frame) is applied inside.  Evaluation is read-only: one model
 * may be shared by threads.
 */
struct mb_truth_model {
	struct mb_truth t;   /* the texel (a copy: its frame) */
	int have_base;       /* base tabulated */
	struct mb_brdf base; /* the microfacet part */
	struct mb_brdf coat; /* clearcoat: the coat (rho_d 0, c_s w pi/4) */
	const struct mb_measured *table;
	struct mb_truth_lib *lib; /* measured: the vector cache */
	double lobe;              /* narrowest analytic extra lobe (radians) */
};
/* lib: the stream's tables (NULL when it names none; a measured texel
 * then dies); ndf_res: TRUTH_RES. */
void mb_truth_prepare(struct mb_truth_model *m, const struct mb_truth *t,
	struct mb_truth_lib *lib, int ndf_res);
void mb_truth_model_free(struct mb_truth_model *m);
/*
 * RGB BRDF b(o, i) of the texel, o toward the viewer and i toward the light
 * (unit, sample coordinates), 0 where either is below the texel's horizon.
 * footprint (sr) is the solid angle of light directions the value stands
 * for, as mb_brdf_eval's: the base and coat read their NDF through it, a
 * measured table and the analytic extras (Oren-Nayar, sheen, retro-
 * reflection) are averaged over a cap of that solid angle about i, sampled
 * finely enough for their lobe (mb_measured_eval_lights' rule).
 */
void mb_truth_eval(const struct mb_truth_model *m, const double o[3], const double i[3],
	double footprint, double rgb[3]);
/* The same for one view and n lights dirs[3 k ..], RGB into rgb[3 k ..]:
 * mb_brdf_eval_lights' layout. */
void mb_truth_eval_lights(const struct mb_truth_model *m, const double o[3], size_t n,
	const double *dirs, double footprint, float *rgb);
/*
 * The texel's BRDF vector (mb_brdfvec_fill's layout and weighting,
 * formats/mbrep.5).  Microfacet: mb_brdfvec_fill.  The base and a coat are
 * sampled as mb_brdfvec_fill samples a representative (2 x 2 sub-cells
 * read through the NDF pyramid at the light cell's footprint), so a
 * microfacet lobe has the same metric whatever its kind; the analytic
 * extras at s x s sub-cell centres, s from their narrowest lobe
 * (MB_TRUTH_VEC_SPACING, at least MB_TRUTH_VEC_SUB_MIN); a measured table by
 * mb_measured_vec, computed once per table and grid for flat texels.
 */
#define MB_TRUTH_VEC_SPACING 0.5
#define MB_TRUTH_VEC_SUB_MIN 3
#define MB_TRUTH_VEC_SUB_MAX 32
void mb_truth_vec(const struct mb_truth_model *m, const struct mb_brdfvec *v, float *out);
/* The same with the sub-sampling given (t-truth converge): sub_base per
 * side for the base and coat (0: mb_brdfvec_fill's), sub_extra for the
 * analytic extras and the measured table (0: the default). */
void mb_truth_vec_sub(const struct mb_truth_model *m, const struct mb_brdfvec *v, int sub_base,
	int sub_extra, float *out);

#endif
