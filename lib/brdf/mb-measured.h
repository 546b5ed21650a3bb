/*
 * mb-measured.h - measured isotropic BRDFs in the tabulated layout that
 * public measured-BRDF databases publish (Matusik, Pfister, Brand & McMillan
 * 2003, "A data-driven reflectance model"): reading and writing the file,
 * point evaluation, light-cell averages for BRDF vectors and footprint
 * averages for the simulators.  formats/mbmeasured.5 is the reference; the
 * conventions are repeated here next to the code that depends on them.
 *
 * Layer brdf.  These are reflectances mb's own model (mb-brdf.h) does not
 * represent exactly: truth for measuring model mismatch.  Loading and
 * writing return an error for the caller to print ("tool: path: message");
 * nothing here exits except on allocation failure (core's mb_mallocarray).
 *
 * Angles (Rusinkiewicz 1998).  For unit local directions o (viewer) and i
 * (light), z the normal: h = (o + i) / |o + i|, theta_h its angle from z,
 * phi_h its azimuth; the difference vector d is i turned by -phi_h about z
 * and then by -theta_h about y (h goes to z), theta_d its angle from z and
 * phi_d its azimuth.  Swapping o and i turns phi_d by pi, so a reciprocal
 * BRDF needs phi_d only over [0, pi): phi_d >= pi folds to phi_d - pi.
 *
 * The table: 90 x 90 x 180 bins (theta_h, theta_d, phi_d), phi_d fastest.
 * Bin (jh, jd, jp) is the BRDF at the node
 *   theta_h = (jh / 90)^2 pi/2,  theta_d = jd / 90 pi/2,  phi_d = jp / 180 pi
 * (the database's own reader takes bin floor(x) for the continuous index
 * x = 90 sqrt(theta_h / (pi/2)), 90 theta_d / (pi/2), 180 phi_d / pi, so a
 * node is where its bin begins).  Evaluation is trilinear in that index
 * space between the nodes, cyclic in phi_d (node 180 is node 0), clamped to
 * the last node beyond theta_h = 88 deg or theta_d = 89 deg: continuous, so
 * averages over light cells converge smoothly, where the reader's nearest
 * bin steps by a whole bin.  On a table of mb's model with GGX alpha 0.05
 * (t-measured ggx-err): point errors within 70 deg of the normal of median
 * 1.5e-5 and p99 1.1% trilinear, 2.6e-4 and 15% nearest-bin; BRDF vectors
 * off by 1.8e-4 and 2.5e-3.
 *
 * Unmeasured bins (negative values in the file, per channel) are filled at
 * load: each takes the value of the nearest measured bin of its row (same
 * theta_h, theta_d and channel) along phi_d, cyclically, the mean of the two
 * when two are equally near; a row with no measured bin is 0.  Below the
 * horizon (o.z <= 0 or i.z <= 0) the BRDF is 0.
 */
#ifndef MB_MEASURED_H
#define MB_MEASURED_H

#include <stddef.h>

struct mb_brdfvec;

#define MB_MEASURED_NH 90  /* theta_h bins */
#define MB_MEASURED_ND 90  /* theta_d bins */
#define MB_MEASURED_NP 180 /* phi_d bins over [0, pi) */
#define MB_MEASURED_BINS ((size_t)MB_MEASURED_NH * MB_MEASURED_ND * MB_MEASURED_NP)

/* The file's per-channel scales: BRDF (1/sr) = stored value x scale. */
#define MB_MEASURED_SCALE_R (1.0 / 1500.0)
#define MB_MEASURED_SCALE_G (1.15 / 1500.0)
#define MB_MEASURED_SCALE_B (1.66 / 1500.0)

/*
 * Sampling.  Averages over light cells (mb_measured_vec) and footprints
 * (mb_measured_eval_lights) take point samples spaced at most
 * MB_MEASURED_LOBE_SPACING times the table's specular lobe width (the field
 * lobe below), so a sharp lobe is resolved instead of aliased; at least
 * MB_MEASURED_SUB_MIN per side of a light cell, at most MB_MEASURED_SUB_MAX.
 * Calibrated on tabulated GGX lobes (t-measured converge, formats/mbmeasured.5):
 * the default vector is within about 1e-4 (relative squared L2) of its
 * converged value for alpha 0.02 to 0.2 (alpha 0.05 gets 9 x 9 samples a
 * 16 x 16 light cell; 2 x 2 are off by 0.06 there).
 */
#define MB_MEASURED_LOBE_SPACING 0.6
#define MB_MEASURED_SUB_MIN 4
#define MB_MEASURED_SUB_MAX 64
#define MB_MEASURED_CAP_MAX 16 /* footprint samples: at most 16 x 16 */

struct mb_measured {
	/* BRDF values (1/sr), unmeasured bins filled: bin (jh, jd, jp),
	 * channel c at v[3 ((jh ND + jd) NP + jp) + c] (RGB innermost, unlike
	 * the file, so that a lookup reads neighbouring memory) */
	float *v;
	size_t unmeasured; /* values (bins x channels) negative in the file */
	size_t unfilled;   /* of those, in rows with no measured value: 0 */
	/*
	 * The specular lobe's width (radians): along theta_h at theta_d = 10
	 * deg, phi_d = 90 deg (R + G + B), the distance from the peak to where
	 * the value above the row's minimum (theta_h <= 60 deg) has halved;
	 * pi/2 when the row varies by less than 5% (no lobe).
	 */
	double lobe;
};

/*
 * Reads a table (path "-": stdin).  Returns NULL, or a message for the caller
 * to print after the path, valid until the next call in the same thread:
 * a short header, dimensions other than 90 x 90 x 180 (checked before
 * anything is allocated), a size other than 12 + 24 x 90 x 90 x 180 bytes
 * (truncated or trailing bytes), a value not finite or beyond float range,
 * a read error.  On error m is all zero; mb_measured_free is safe either way.
 */
const char *mb_measured_load(struct mb_measured *m, const char *path);
void mb_measured_free(struct mb_measured *m);

/* (o, i) -> (theta_h, theta_d, phi_d), phi_d folded into [0, pi); d is
 * taken from i.  o and i unit, o + i != 0. */
void mb_measured_angles(const double o[3], const double i[3], double *th, double *td, double *pd);
/* The inverse, with phi_h = 0: unit o and i whose angles are (th, td, pd). */
void mb_measured_dirs(double th, double td, double pd, double o[3], double i[3]);

/* The trilinear lookup at given angles (th, td in [0, pi/2], pd any: it is
 * taken modulo pi); no horizon test. */
void
mb_measured_lookup(const struct mb_measured *m, double th, double td, double pd, double rgb[3]);
/*
 * RGB BRDF value at unit local directions o, i (z the normal), 0 below the
 * horizon.  The pair is put in a fixed order first, so eval(o, i) and
 * eval(i, o) are the same double, not only equal to rounding.
 */
void
mb_measured_eval(const struct mb_measured *m, const double o[3], const double i[3], double rgb[3]);

/* The default sub-samples per side of a light cell of an ni x ni grid:
 * ceil(sqrt(2 pi / ni^2) / (MB_MEASURED_LOBE_SPACING lobe)), clamped to
 * [MB_MEASURED_SUB_MIN, MB_MEASURED_SUB_MAX]. */
int mb_measured_sub(const struct mb_measured *m, int ni);

/*
 * The BRDF vector of the (framed) table, in mb_brdfvec_fill's layout and
 * weighting (formats/mbrep.5, BRDF VECTOR): views o_a at v's view cell
 * centres, element 3 (a ni^2 + b) + c = <b_c(o_a, i)> (o_a.z)(i_b.z), z in
 * sample coordinates, <> the mean over light cell b of mb_measured_eval at
 * its sub x sub sub-cell centres (0 where the framed o or i is below the
 * horizon).  sub <= 0: mb_measured_sub(m, v->ni); above
 * MB_MEASURED_SUB_MAX it is clamped.  Cost: no^2 ni^2 sub^2 evaluations
 * (about 0.2 us each; alpha 0.05 at the default 8 x 16 grids: 1.3 M, 0.25 s):
 * callers with many texels of few materials compute each material once.
 * R: a frame (mb-brdf.h), NULL the identity.
 */
void mb_measured_vec(const struct mb_brdfvec *v, const struct mb_measured *m, const double *R,
	int sub, float *out);

/*
 * One view o and n light directions dirs[3 k ..] (unit, sample coordinates;
 * R a frame or NULL), RGB into rgb[3 k ..], as mb_brdf_eval_lights.  Each
 * value stands for a cone of solid angle `footprint` (sr) about its light:
 * the mean over s x s equal-area points of that spherical cap (the centres
 * of an s x s grid through the concentric map), s = ceil(sqrt(footprint) /
 * (MB_MEASURED_LOBE_SPACING lobe)) clamped to [1, MB_MEASURED_CAP_MAX],
 * points below the horizon counting 0.  footprint 0, or one small against
 * the lobe (s = 1), is the point value, as mb_brdf_eval_lights, whose
 * footprint only widens the NDF: a light on the horizon is then 0.  Against
 * Monte Carlo cone averages (t-measured lights, GGX alpha 0.05, footprints
 * 2 pi / 256 and 2 pi / 1024): 1.3% at the lobe's peak, 4% for a cone
 * halved by the horizon.
 */
void mb_measured_eval_lights(const struct mb_measured *m, const double *R, const double o[3],
	size_t n, const double *dirs, double footprint, float *rgb);

/*
 * Writes a table from a function of the angles: f(ctx, th, td, pd, rgb)
 * gives the RGB BRDF (1/sr) at each node (th, td, pd as above), a negative
 * value an unmeasured bin.  The exact file layout: dimensions 90, 90, 180
 * as little-endian int32, then the R, G and B tables as little-endian
 * float64, each value rgb[c] / scale[c].  The file appears whole or not at
 * all (written under a temporary name, then renamed).  Returns NULL or a
 * message as mb_measured_load: a value of f not finite, a write error.
 */
typedef void mb_measured_fn(void *ctx, double th, double td, double pd, double rgb[3]);
const char *mb_measured_write(const char *path, mb_measured_fn *f, void *ctx);

#endif
