/*
 * mb-brdf.h - the representative BRDF of mb: the general microfacet model of
 * Ashikhmin, Premoze & Shirley (2000) with a tabulated NDF, as used by the
 * paper's eq. 21 (Dong et al. 2010, sec. 4.1), and the BRDF vector that every
 * distance "in BRDF space" is measured on.  formats/mbrep.5 is the reference;
 * the conventions are repeated here next to the code that depends on them.
 *
 * Layer brdf (lib/brdf), above core, stream and la: reflectance as mb
 * represents it — the microfacet model with a tabulated NDF on the
 * Shirley-Chiu map (shirley-chiu.c, ndf.c, brdf.c), shading frames, the BRDF
 * vector on which every distance "in BRDF space" is measured (brdfvec.c),
 * vectors and distances of whole tables (vector-table.c), and the
 * ground-truth records of virtual materials (truth.c).  Both capture phases
 * and the bootstrap build on it.
 *
 * Directions are unit 3-vectors in the representative's local frame, the
 * surface normal n = z = (0,0,1), x the tangent.  o is toward the viewer, i
 * toward the light, h = (o + i) / |o + i| the half vector (eq. 1).
 *
 * The model (per colour channel c):
 *
 *   b(o,i) = rho_d[c] + c_s[c] D(h) S(i) S(o) F(i.h) / (pi (i.n) (o.n))
 *
 * for i.n > 0 and o.n > 0, and 0 otherwise.
 *   - rho_d is in BRDF units (1/sr) and is added as is: eq. 19 takes it as the
 *     minimum of measured reflectance values rho (eq. 18), which are BRDF
 *     values.  A Lambertian surface of albedo a has rho_d = a / pi.
 *   - D is normalised so that  integral D(h) (h.n) dw_h = 1  over the upper
 *     hemisphere (unit projected microfacet area).
 *   - S(k) = (k.n) / max(A(k), k.n) with A(k) = integral (k.h)+ D(h) dw_h, the
 *     shadowing term of Ashikhmin et al. 2000 (their "uncorrelated" form: the
 *     ratio of the macro-surface's projected area toward k to the visible
 *     microfacets' projected area toward k).  For a heightfield-consistent D,
 *     A(k) >= k.n and S <= 1 by itself; the max() keeps S <= 1 for fitted
 *     tables that are not.  S(n) = 1 because A(n) = 1 by the normalisation.
 *     Since S(i) S(o) / ((i.n)(o.n)) = 1 / (max(A(i), i.n) max(A(o), o.n)),
 *     the code tabulates A (smooth, finite up to the horizon) and never
 *     divides by a vanishing cosine.
 *   - F[c] is the exact unpolarised Fresnel reflectance at incidence cosine
 *     i.h (= o.h) of a surface of complex relative index n[c] + i k[c] per
 *     colour channel (ior, kappa): a dielectric has k = 0 (and one n for
 *     all channels), a metal k > 0.  n = k = 0 means F = 1 (an idealised
 *     "white" specular used by tests and virtual materials; records never
 *     carry it, see mb_brdf_get).
 *   - The pi (not 4) of eq. 21 is kept.  With F = 1 the directional albedo of
 *     the specular term is at most (4/pi) c_s, so c_s = pi/4 is a lossless
 *     single-scattering microsurface.
 *
 * Shirley-Chiu tables.  A table of R x R cells covers the unit square
 * [0,1]^2 = (u,v), mapped onto the upper hemisphere by the concentric map
 * (square -> unit disk) followed by the equal-area lift z = 1 - r^2,
 * (x,y) = disk * sqrt(2 - r^2).  The map is equal-area with constant
 * Jacobian 2 pi, so every cell covers exactly 2 pi / R^2 sr.  u grows with x,
 * v with y; (0.5,0.5) is the normal; the square's border is the horizon.
 * Storage is row-major, row j = v, column i = u: cell (i,j) is element
 * j*R + i and covers u in [i/R,(i+1)/R], v in [j/R,(j+1)/R].
 * Known limit: the concentric map has a kink along the square's diagonals,
 * so in the cells they cut, cell averages and bilinear lookups are only
 * first-order accurate (about cell width x |grad ln D|: 4% for alpha 0.12 at
 * R = 400, against 0.3% elsewhere).
 */
#ifndef MB_BRDF_H
#define MB_BRDF_H

#include <stddef.h>

struct mbs_header;
struct mbs_field;

/* ---- shirley-chiu.c: the Shirley-Chiu concentric equal-area map ---- */

/* unit square -> unit disk and back (concentric map, continuous, exact) */
void mb_sc_square_to_disk(double u, double v, double *x, double *y);
void mb_sc_disk_to_square(double x, double y, double *u, double *v);
/* unit square -> upper hemisphere (unit vector, z >= 0) */
void mb_sc_to_dir(double u, double v, double d[3]);
/* unit vector -> unit square; z < 0 is treated as the horizon (z = 0) */
void mb_sc_from_dir(const double d[3], double *u, double *v);
/*
 * Directions of the cell centres ((i + 0.5)/n, (j + 0.5)/n) of row j of an
 * n x n table that lie in the map's top or bottom wedge, |2i+1-n| <= |2j+1-n|:
 * i = *i0 .. *i1 - 1 into d[3 (i - *i0) ..] (room for n).  As mb_sc_to_dir to
 * rounding, without trigonometry per cell.  The map commutes with the swap
 * u <-> v, x <-> y, so the other cells are row-wedge cells of the transposed
 * table: cell (i,j) with |2i+1-n| > |2j+1-n| is (y,x,z) of (j,i)'s (x,y,z).
 */
void mb_sc_wedge_row(int n, int j, int *i0, int *i1, double *d);
/*
 * The square point of a direction given by its disk radius r = sqrt(1 - z)
 * (in [0,1]) and its azimuth s = atan2(y, x) / (pi/4) in [-1, 7), eighths of
 * a turn: mb_sc_from_dir's (u,v) to rounding, without an arctangent.  The
 * four wedges of s, [-1,1) right, [1,3) top, [3,5) left, [5,7) bottom, each
 * put one of a, b = 2u - 1, 2v - 1 at +-r and the other linear in s.  A turn
 * of the direction about z by phi is s - phi / (pi/4), wrapped.
 */
void mb_sc_from_polar(double r, double s, double *u, double *v);
/* The directions of the centres of an n x n grid's cells each split into
 * sub x sub: element (j n + i) sub^2 + sj sub + si, 3 doubles each, in a
 * new array (brdfvec.c, the BRDF vector's lights and sub-lights). */
double *mb_sc_grid_centres(int n, int sub);
/* sc-samples.c: the s x s midpoints of cell (i, j) of an n x n table, the
 * directions of mb_sc_to_dir((i + (si + 0.5)/s)/n, (j + (sj + 0.5)/s)/n) at
 * 3 (sj s + si), made once per process and shared by threads; NULL for
 * tables larger than 512 a side, s > 8, or when the 256 MB kept are full:
 * then the caller makes them itself. */
const double *mb_sc_cell_samples(int n, int s, int i, int j);
/* mb_sc_wedge_row's i0, i1 and directions of row j, from the rows of the
 * n x n table made once per process (returned), or made into row (room for
 * n directions, returned) when they cannot be kept. */
const double *mb_sc_wedge_row_kept(int n, int j, int *i0, int *i1, double *row);

/* ---- ndf.c: tabulated normal distribution functions ---- */

#define MB_NDF_RES_DEFAULT 400
#define MB_NDF_RES_MAX 2048
#define MB_NDF_MAXLEV 16

/*
 * A tabulated NDF: level 0 is the R x R table of cell averages of D (what a
 * record stores); levels 1.. are a box-filtered pyramid, each the 2x2 average
 * of the one before (a plain average: equal-area cells), halving while the
 * resolution stays even.  Every level is normalised on its own to unit
 * projected area, so a coarse level is the same distribution seen through a
 * wider box.  400 gives 400, 200, 100, 50, 25.
 */
struct mb_ndf {
	int res;                   /* R */
	int nlev;                  /* levels present, level 0 included */
	int lres[MB_NDF_MAXLEV];   /* resolution of each level */
	float *lev[MB_NDF_MAXLEV]; /* lev[0]: the table itself */
};

/* Analytic NDFs, for virtual materials (mb-synth) and tests. */
enum mb_ndf_kind {
	MB_NDF_GGX,      /* anisotropic GGX (Trowbridge-Reitz) */
	MB_NDF_BECKMANN, /* anisotropic Beckmann */
	MB_NDF_SATIN     /* two GGX lobes tilted by +-tilt about the lobe y axis */
};
struct mb_ndf_param {
	enum mb_ndf_kind kind;
	double ax, ay; /* roughness (slope-space widths) along the lobe x and y axes */
	double angle;  /* radians: the lobe x axis is the tangent rotated by angle about n */
	double tilt;   /* radians, satin only: each lobe's axis is tilted by +-tilt
	                  * toward the lobe x axis, like warp threads floating over
	                  * the weft; 0 makes the satin a single GGX lobe */
};
/* "ggx:ax[,ay[,angle]]", "beckmann:ax[,ay[,angle]]", "satin:ax,ay,tilt[,angle]",
 * angles in degrees, ax, ay in [1e-4, 2], tilt in [0, 60].  Returns NULL or a
 * static message ("bad roughness"). */
const char *mb_ndf_param_parse(const char *s, struct mb_ndf_param *p);
/* The analytic D(h), normalised to unit projected area (satin: approximately,
 * its lobes leak below the horizon; tabulation renormalises). */
double mb_ndf_analytic(const struct mb_ndf_param *p, const double h[3]);

/* An R x R table of zeros with no pyramid (1 <= R <= MB_NDF_RES_MAX). */
void mb_ndf_init(struct mb_ndf *t, int res);
void mb_ndf_free(struct mb_ndf *t);
/*
 * Level 0 := cell averages of the analytic NDF, by super x super midpoint
 * supersampling of each cell (super = 0: chosen from the lobe width so that
 * samples are at most half a roughness apart, which conserves the shape and
 * mass of lobes much narrower than a cell), then normalised and the pyramid
 * built.
 */
void mb_ndf_tabulate(struct mb_ndf *t, const struct mb_ndf_param *p, int super);
/* integral D (h.n) dw of a level, by the cell-mean cosine of each cell */
double mb_ndf_mass(const struct mb_ndf *t, int level);
/* Scales level 0 to unit projected area; -1 (table untouched) if its mass
 * is not positive and finite. */
int mb_ndf_normalize(struct mb_ndf *t);
/* The same, given level 0's mass (mb_ndf_mass): for a caller that has
 * just worked it out. */
int mb_ndf_normalize_by(struct mb_ndf *t, double mass);
/* (Re)builds levels 1.. from level 0. */
void mb_ndf_pyramid(struct mb_ndf *t);
/* Bilinear lookup of a level at (u,v) between cell centres; the half cell
 * along the square's border (the horizon) repeats the border cells. */
double mb_ndf_lookup(const struct mb_ndf *t, int level, double u, double v);
/*
 * The bilinear cell of (u,v) in [0,1]^2 between the cell centres of an n x n
 * table: lower corner (i0,j0), upper (i1,j1), fractions fx, fy.  The outer
 * half cell along the border repeats the border cells (beyond it lies the
 * lower hemisphere, not the opposite edge).  Inline: it is the inner loop of
 * mb_ndf_lookup, and the NDF fit's sampling weights are the same cell.
 */
struct mb_ndf_cell {
	int i0, j0, i1, j1;
	double fx, fy;
};
static inline void
mb_ndf_cell(int n, double u, double v, struct mb_ndf_cell *c)
{
	/* x, y >= -0.5 for u, v in [0,1]: truncating x + 1 floors it */
	double x = u * n - 0.5, y = v * n - 0.5;
	int i0 = (int)(x + 1) - 1, j0 = (int)(y + 1) - 1;
	double fx = x - i0, fy = y - j0;

	if (i0 < 0) {
		i0 = 0;
		fx = 0;
	}
	if (j0 < 0) {
		j0 = 0;
		fy = 0;
	}
	if (i0 > n - 1) {
		i0 = n - 1;
		fx = 0;
	}
	if (j0 > n - 1) {
		j0 = n - 1;
		fy = 0;
	}
	c->i0 = i0;
	c->j0 = j0;
	c->i1 = i0 + 1 < n ? i0 + 1 : i0;
	c->j1 = j0 + 1 < n ? j0 + 1 : j0;
	c->fx = fx;
	c->fy = fy;
}
/*
 * D(h) for a unit h, seen through a box of solid angle `footprint` (sr, in
 * h-space; 0: a point, level 0): the level whose cells are `footprint` large,
 * interpolated between the two nearest levels and clamped to the coarsest.
 * Zero for h.z <= 0.
 */
double mb_ndf_eval(const struct mb_ndf *t, const double h[3], double footprint);
/* The same at a given (fractional) pyramid level: mb_ndf_eval is
 * mb_ndf_eval_level(t, h, log2(R sqrt(footprint / 2 pi))) for footprint > 0;
 * levels <= 0 read level 0, levels past the coarsest read the coarsest. */
double mb_ndf_eval_level(const struct mb_ndf *t, const double h[3], double lev);

/* ---- brdf.c: the representative and its shadowing ---- */

#define MB_AREA_RES 64 /* A(k) is tabulated at (64+1)^2 Shirley-Chiu nodes */

struct mb_brdf {
	float rho_d[3]; /* diffuse, BRDF units, >= 0 */
	float c_s[3];   /* specular coefficient of eq. 21, >= 0 */
	float ior[3];   /* per channel: real part n of the complex index */
	float kappa[3]; /* ... and its imaginary part k >= 0 (0: a dielectric) */
	struct mb_ndf ndf;
	/* derived by mb_brdf_prepare from ndf level 0: */
	int area_res; /* K: A(k) at nodes u = i/K, v = j/K, 0 <= i,j <= K */
	float *area;  /* (K+1)^2 values, row-major like the NDF */
};

/* A representative with an all-zero NDF of resolution res, rho_d = 0,
 * c_s = 1, a dielectric of index 1.5; fill ndf.lev[0] (or tabulate) then
 * prepare. */
void mb_brdf_init(struct mb_brdf *b, int ndf_res);
void mb_brdf_free(struct mb_brdf *b);
/* After level 0 changed: pyramid and shadowing table.  The NDF must already
 * be normalised. */
void mb_brdf_prepare(struct mb_brdf *b);
/* Convenience: init + tabulate an analytic NDF + prepare; a dielectric of
 * index eta (0: F = 1); set ior and kappa after it for others. */
void mb_brdf_analytic(struct mb_brdf *b, int ndf_res, const struct mb_ndf_param *p,
	const float rho_d[3], const float c_s[3], double eta);

/* A(k) = integral (k.h)+ D dw_h and S(k) = (k.n)/max(A, k.n); 0 for k.z <= 0 */
double mb_brdf_area(const struct mb_brdf *b, const double k[3]);
double mb_brdf_shadow(const struct mb_brdf *b, const double k[3]);
/* ---- fresnel.c ---- */

#define MB_IOR_MAX 10.0   /* n of a record: (1, 10] for k = 0, (0, 10] else */
#define MB_KAPPA_MAX 20.0 /* k of a record: [0, 20] */

/* unpolarised dielectric Fresnel reflectance, c = cosine of incidence;
 * eta <= 0 gives 1 */
double mb_fresnel(double eta, double c);
/* unpolarised reflectance of a conductor of complex index n + ik (k = 0:
 * mb_fresnel(n, c) exactly; n = k = 0: 1) */
double mb_fresnel_conductor(double n, double k, double c);
/* normal reflectance r in (0,1) and edge tint g in [0,1] -> n, k
 * (Gulbrandsen 2014; g = 0 is the dielectric of reflectance r), and back */
void mb_fresnel_from_tint(double r, double g, double *n, double *k);
void mb_fresnel_tint(double n, double k, double *r, double *g);
/* the representative's F per channel at incidence cosine c */
void mb_brdf_fresnel(const struct mb_brdf *b, double c, double f[3]);
/* 1 when every channel has the same real index and k = 0 */
int mb_brdf_is_dielectric(const struct mb_brdf *b);
/* ior := eta, kappa := 0 in every channel: of a record's fields, of a
 * representative */
void mb_ior_set_eta(float ior[3], float kappa[3], double eta);
void mb_brdf_set_eta(struct mb_brdf *b, double eta);
/* NULL, or what is wrong with a record's ior and kappa */
const char *mb_fresnel_check(const float ior[3], const float kappa[3]);
/* Schlick's approximation r0 + (1 - r0)(1 - c)^5, c = cosine of incidence */
double mb_fresnel_schlick(double r0, double c);

/* ---- frame.c ---- */

/*
 * Frames (paper eq. 13).  A frame is a 3x3 rotation R, row-major
 * (R[3*row + col]), whose columns are the representative's local x (tangent),
 * y (bitangent) and z (normal) axes in sample coordinates: world = R local.
 * The framed representative is b'(o,i) = b(R^T o, R^T i), and is 0 whenever
 * R^T o or R^T i points into b's lower hemisphere.  A NULL frame is the
 * identity.
 *
 * mb_frame_make(R, n, phi): R = M(n) Rz(phi), where Rz(phi) turns the tangent
 * by phi about z and M(n) is the smallest rotation taking z to n (about the
 * axis z x n; for n = -z a half turn about x).  So the frame's normal is n and
 * its tangent is x turned by phi about z, then tilted with the normal.  The
 * accessors read n, the tangent and phi back (phi in (-pi, pi]).
 */
void mb_frame_make(double R[9], const double n[3], double phi);
void mb_frame_normal(const double R[9], double n[3]);
void mb_frame_tangent(const double R[9], double t[3]);
double mb_frame_phi(const double R[9]);
/* l = R^T w (R NULL: l = w) */
void mb_frame_to_local(const double *R, const double w[3], double l[3]);

/* ---- brdf.c: evaluation ---- */

/*
 * RGB BRDF value b(o,i) of the (framed) representative.  `footprint` is the
 * solid angle (sr) of the light directions the value stands for (a light
 * cell, an environment texel; 0 for a point light): the NDF is read through
 * a box of footprint / (4 o.h) in h-space (dw_i = 4 (o.h) dw_h), so narrow
 * lobes are averaged, not aliased.
 */
void mb_brdf_eval(const struct mb_brdf *b, const double *R, const double o[3], const double i[3],
	double footprint, double rgb[3]);
/*
 * The same for one view o and n light directions dirs[3*k..3*k+2] (unit,
 * sample coordinates), RGB into rgb[3*k..3*k+2].  The work that depends only
 * on o is done once; this is the inner loop of mb-proj.
 */
void mb_brdf_eval_lights(const struct mb_brdf *b, const double *R, const double o[3], size_t n,
	const double *dirs, double footprint, float *rgb);

/* ---- lightset.c ---- */

/*
 * One view, a fixed set of lights, many representatives under many frames:
 * the inner loop of mb-proj (sec. 3.3, 3.4).  mb_lightset_eval gives the
 * values of mb_brdf_eval_lights with the work split by what it depends on:
 *   - only the view and the lights, once (mb_lightset_init): the half
 *     vectors h_k (a frame turns them with o and i, R^T h = normalize(R^T o
 *     + R^T i)) and o.h_k, which no frame changes;
 *   - the NDF's resolution and depth, and the complex index: the pyramid
 *     level of each light's footprint and F(o.h_k) per channel;
 *   - the frame's normal n: the heights n.i_k and n.h_k, which lights lie
 *     above n's horizon, and for each its disk radius and its azimuth about
 *     n from a fixed tangent basis of n (an arctangent and a square root);
 *   - the frame itself: its turn phi about n, which shifts every azimuth by
 *     phi (mb_sc_from_polar), then the NDF and shadowing lookups.
 * References from mb-enlarge turn the tangent many times about each normal,
 * so most of the trigonometry is paid once per normal, not per reference.
 * The last two are caches kept in the struct: one lightset per thread.
 *
 * A frame is taken as a turn of its normal's basis when its tangent and
 * bitangent are within MB_LIGHTSET_RIGID of such a turn (a frame of
 * mb_frame_make rounded to float is within about 1e-7); any other frame that
 * mb_frame_check accepts gets a basis of its own.  Against
 * mb_brdf_eval_lights (t-brdf lightset): frames in double give the same
 * floats; frames rounded to float differ by up to 2.4e-6 of a value, about
 * what that rounding does to mb_brdf_eval_lights itself (1.8e-6); frames
 * 5e-5 off a rotation by 7e-4 (o.h and the footprint's level are o*'s, as
 * under a rotation), where the 5e-5 itself changes mb_brdf_eval_lights by
 * far more.
 */
#define MB_LIGHTSET_RIGID 1e-6

struct mb_lightset {
	size_t n;               /* lights */
	double o[3], footprint; /* as for mb_brdf_eval_lights */
	double *dirs, *half;    /* 3 n each: i_k, h_k */
	double *oh;             /* n: o.h_k, 0 where there is no half vector */
	/* cache: per light, the pyramid level (integer part and fraction) for
	 * tables of (lev_res, lev_nlev), and F(o.h_k) of channel c at
	 * fresnel[c n + k] for the index fresnel_ior, fresnel_kappa */
	int lev_res, lev_nlev, have_fresnel;
	float fresnel_ior[3], fresnel_kappa[3];
	int *lev0;
	double *levf, *fresnel;
	/* cache: the lights above the horizon of one normal (nact of them, act
	 * their indices), and for each n.i, the disk radius and azimuth (eighths
	 * of a turn about n) of i and of h (rh < 0: no specular term), and its
	 * level and Fresnel terms (qfr[c np + m], np the padded length); arrays
	 * padded to whole groups of lanes; idle: the nidle lights below the
	 * horizon */
	int have_normal, have_lanes;
	double normal[3], t0[3], b0[3];
	size_t nact, nidle;
	int *act, *ql0, *ql1, *idle;
	size_t np;
	double *zi, *ri, *si, *rh, *sh, *qlf, *qfr;
	/* scratch of the per-frame loop; simd: run it in 256-bit registers
	 * (set by mb_lightset_init where the processor has them; the values
	 * are the same either way) */
	int simd;
	int *lane_off;
	double *lane_w;
};
/* dirs: n unit light directions (sample coordinates), copied */
void mb_lightset_init(
	struct mb_lightset *s, const double o[3], size_t n, const double *dirs, double footprint);
void mb_lightset_free(struct mb_lightset *s);
/* b under frame R (NULL: none) at every light: channel c of light k into
 * out[c stride + k] (mb_brdf_eval_lights has rgb[3 k + c]) */
void mb_lightset_eval(
	struct mb_lightset *s, const struct mb_brdf *b, const double *R, float *out, size_t stride);

/* ---- brdf.c: the pieces ---- */

/*
 * The pieces, for loops that hoist work out (local directions, unit):
 * mb_brdf_projected(k) = max(A(k), k.n) (0 for k.n <= 0), and
 * mb_brdf_specular: s[c] = D(h) F_c(o.h) / (pi ao ai), the specular factor
 * per unit c_s of each channel, given ao, ai from mb_brdf_projected (0 if
 * either is 0).
 */
double mb_brdf_projected(const struct mb_brdf *b, const double k[3]);
/* the same, given k's square coordinates u, v (mb_sc_from_dir): for a
 * caller that looks the same directions up in table after table */
double mb_brdf_projected_sc(const struct mb_brdf *b, const double k[3], double u, double v);
void mb_brdf_specular(const struct mb_brdf *b, const double o[3], const double i[3], double ao,
	double ai, double footprint, double s[3]);

/* ---- albedo.c: energy ---- */

/*
 * The directional albedo a[c] = integral b_c(o, i) (i.n) dw_i over the
 * lights, at view o (sample coordinates, frame R or NULL): pi rho_d plus the
 * specular part integrated over half vectors on an NDF pyramid level at most
 * 128 cells wide.  Energy conservation wants a <= 1 for every view.
 */
void mb_brdf_albedo(const struct mb_brdf *b, const double *R, const double o[3], double a[3]);
/* The largest albedo of any channel over views at 0 to 87 degrees from the
 * normal (four azimuths each, for anisotropic lobes); each channel's own
 * largest into a, and the worst view's angle from the normal (degrees)
 * into theta. */
double mb_brdf_albedo_max(const struct mb_brdf *b, double a[3], double *theta);

/* ---- rep-record.c: representatives in mb streams (formats/mbrep.5) ---- */

/* The Fresnel field of a record (representatives and truths alike): ior
 * f32[6], n then k per channel; older streams have eta f32, a dielectric. */
struct mb_ior_field {
	const struct mbs_field *ior, *eta; /* one of the two is NULL */
};
/* ior if the stream has it or has neither (dies "src: ..." then), else eta */
void mb_ior_find(struct mb_ior_field *f, const struct mbs_header *h, const char *src);
/* nk := n[3] then k[3] of a record; NULL or a static message (an index
 * mb_fresnel_check rejects, an eta outside (1, 3]); white: all zeros (F = 1,
 * an eta of 0) are allowed too */
const char *mb_ior_get(const struct mb_ior_field *f, const void *rec, int white, float nk[6]);
/* dies when a conductor is put into an eta field */
void mb_ior_put(const struct mb_ior_field *f, void *rec, const float n[3], const float k[3]);

/* The fields of a representative record in one stream's layout. */
struct mb_brdf_fields {
	int ndf_res;
	const struct mbs_field *rho_d, *c_s, *ndf;
	struct mb_ior_field ior;
};
/* Sets NDF_RES=res and appends the fields rho_d f32[3], c_s f32[3],
 * ior f32[6] (n then k per channel), ndf f32[res*res] (version 2 of the
 * record; version 1 had eta f32 for ior, read as a dielectric). */
void mb_brdf_add_fields(struct mbs_header *h, int ndf_res);
/* Finds the fields in a header (after mb_brdf_add_fields or a parsed header);
 * dies "src: ..." on a missing or malformed NDF_RES or field (ior or, in
 * version 1 streams, eta).  The pointers
 * are into h->fields: valid until h's field list changes. */
void mb_brdf_find_fields(struct mb_brdf_fields *f, const struct mbs_header *h, const char *src);
/*
 * Fills b (initialised at any resolution, or all zero: it is re-initialised
 * when the resolution differs) from
 * a record and prepares it.  Returns NULL, or a static message for the caller
 * to prefix with file and record: non-finite or negative rho_d/c_s, an
 * index mb_fresnel_check rejects (a version 1 eta outside (1, 3]), an NDF element negative or not finite, an NDF whose
 * projected area departs from 1 by more than 1% (the table is then rescaled
 * to exactly 1).
 */
const char *mb_brdf_get(struct mb_brdf *b, const struct mb_brdf_fields *f, const void *rec);
void mb_brdf_put(const struct mb_brdf *b, const struct mb_brdf_fields *f, void *rec);

/* ---- brdfvec.c: the BRDF vector ---- */

#define MB_BRDFVEC_NO 8  /* default: 8 x 8 views */
#define MB_BRDFVEC_NI 16 /* default: 16 x 16 lights */
#define MB_BRDFVEC_SUB 2 /* sub-samples per light cell side */

/*
 * The BRDF vector (formats/mbrep.5, BRDF VECTOR): views o_a at the centres of
 * an no x no Shirley-Chiu grid, lights i_b at the centres of an ni x ni grid
 * (sample coordinates, z the geometric normal).  Element
 *   v[3 (a ni^2 + b) + c] = b_c(o_a, i_b; footprint 2 pi / ni^2) o_a.z i_b.z
 * i.e. the paper's packing k = k_o N_i + k_i, RGB innermost, each value the
 * BRDF averaged over the light cell (the mean of its 2 x 2 sub-cell centres,
 * each read through the NDF pyramid at the light cell's footprint
 * 2 pi / ni^2) times both cosines.
 */
struct mb_brdfvec {
	int no, ni;
	size_t size;       /* 3 no^2 ni^2 floats */
	double *views;     /* 3 no^2 */
	double *lights;    /* 3 ni^2: light cell centres */
	double *sublights; /* 3 ni^2 SUB^2: sub-cell centres, cell-major */
	double footprint;  /* 2 pi / ni^2 */
	double *plan;      /* per (view, sub-cell) pair: h, o.h, level offset (brdfvec.c) */
};
size_t mb_brdfvec_size(int no, int ni);
void mb_brdfvec_init(struct mb_brdfvec *v, int no, int ni); /* 1 <= no, ni <= 64 */
void mb_brdfvec_free(struct mb_brdfvec *v);
void
mb_brdfvec_fill(const struct mb_brdfvec *v, const struct mb_brdf *b, const double *R, float *out);
/* ||a - b||^2 / ||b||^2 (the paper's Fig. 10 metric); 0 if both are 0,
 * infinity if only b is */
double mb_brdfvec_relerr(const float *a, const float *b, size_t n);
/* ||a - b||^2 */
double mb_brdfvec_dist2(const float *a, const float *b, size_t n);

/* ---- ggx.c: the analytic BRDF of a per-texel fit (formats/mbfit.5) ---- */

#define MB_GGX_ALPHA_MIN 1e-3

/*
 * mbrep(5)'s model with an anisotropic GGX NDF of widths ax = alpha[0]
 * along the tangent t and ay = alpha[1] along b = n x t, Smith's G1 on each
 * direction, the exact Fresnel of ior + i kappa per channel, and c_s =
 * pi spec / 4:  b = base / pi + spec D G1(i) G1(o) F(i.h) / (4 (i.n) (o.n)),
 * 0 unless both directions are above the shading normal's horizon.
 * Directions and vectors in sample coordinates.
 */
struct mb_ggx {
	float base[3];  /* diffuse albedo, [0, 1] */
	float spec[3];  /* the lobe's weight, [0, 1] */
	float ior[3];   /* n per channel */
	float kappa[3]; /* k per channel, 0: a dielectric */
	float metallic; /* share of the specular energy from conductors */
	float alpha[2]; /* ax >= ay, in [MB_GGX_ALPHA_MIN, 1] */
	float normal[3], tangent[3];
	float err; /* the fit's error (mb-fit(1)) */
};
/* t, b = n x t, n of the fit */
void mb_ggx_frame(const struct mb_ggx *g, double t[3], double b[3], double n[3]);
/* RGB b(o, i); footprint > 0: the value averaged over lights of that solid
 * angle (sr), the lobe widened by the footprint's h-space area (ggx.c) */
void mb_ggx_eval(const struct mb_ggx *g, const double o[3], const double i[3], double footprint,
	double rgb[3]);
/* The fit as a representative: its GGX tabulated at res, turned in the
 * table (mb_brdf_analytic; the table's shadowing is Smith's for it), and
 * the frame R that tilts z to its normal, so that it is read exactly as
 * representatives and truths are. */
void mb_ggx_tabulate(const struct mb_ggx *g, int res, struct mb_brdf *b, double R[9]);
/* The BRDF vector of the fit (mb_brdfvec_fill's layout).  res > 0: of
 * mb_ggx_tabulate's representative, read through the NDF pyramid like
 * every table, the way to compare a fit with an SVBRDF or a truth (the
 * light cells' box filters of a table and of the closed form differ by up
 * to 1.4% for a lobe of alpha 0.05, more for narrower ones); 0: in closed
 * form, the lobe widened by each light cell's footprint as in mb_ggx_eval. */
void mb_ggx_vec(const struct mb_ggx *g, const struct mb_brdfvec *v, int res, float *out);

/* Records: FIT=ggx and the fields base, spec, ior f32[6], metallic, alpha
 * f32[2], normal, tangent, err. */
struct mb_ggx_fields {
	const struct mbs_field *base, *spec, *ior, *metallic, *alpha, *normal, *tangent, *err;
};
void mb_ggx_add_fields(struct mbs_header *h);
/* dies "src: ..." on a missing FIT=ggx or field */
void mb_ggx_find_fields(struct mb_ggx_fields *f, const struct mbs_header *h, const char *src);
/* NULL or a static message: a value outside mbfit(5)'s ranges */
const char *mb_ggx_check(const struct mb_ggx *g);
const char *mb_ggx_get(const struct mb_ggx_fields *f, const void *rec, struct mb_ggx *g);
void mb_ggx_put(const struct mb_ggx_fields *f, void *rec, const struct mb_ggx *g);

#endif
