/*
 * mb-resid.h - how far a reconstructed texel is from what was measured of
 * it (mb-resid(1)): its key re-rendered from the SVBRDF under the key
 * lights against the measured key, and the probe-fit residual of the
 * representatives it is made of.
 *
 * The matching vector m of a representative (eq. 10) is the uniform key a
 * texel of exactly its BRDF would have, so a texel of weights w over slots
 * s has the re-rendered uniform key u^ = sum_s w_s m_s, and, since a key is
 * r_c = U_c Lambda_c u_c within the kept singular directions of channel c
 * (eq. 8-9) and U_c has orthonormal columns, the key residual
 *
 *   |r - r^|^2 / |r|^2 = sum sigma^2 (u - u^)^2 / sum sigma^2 u^2
 *
 * over the DIM uniform coordinates, sigma that of the coordinate's
 * singular direction.  The same sum without sigma is the relative error of
 * the texel's BRDF slice at o* within the light directions the keys
 * resolve (V_c^T b_c).
 */
#ifndef MB_RESID_H
#define MB_RESID_H

#include <stddef.h>

struct mbs_table;
struct mb_proj;

/* The matching table as the residual needs it. */
struct mb_resid_table {
	size_t n, dim;
	float *vec;     /* n x dim uniform matching vectors */
	double *fit;    /* n: the representative's probe-fit residual (field
	                  * residual of mb-ndf), or NULL when the table has none */
	double *sigma2; /* dim: sigma^2 of each uniform coordinate */
	int plain;      /* record i is representative i, unframed: slots may
	                  * name representatives instead of records */
};
/*
 * Reads a loaded matching table (mbmatch(5)) against the svd it was
 * projected with: its N, DIM and ranks must be the svd's.  Dies
 * "name: ..." naming the record on a NaN, an infinity, or a negative
 * residual.
 */
void mb_resid_table_load(
	struct mb_resid_table *t, const struct mbs_table *match, const struct mb_proj *p);
void mb_resid_table_free(struct mb_resid_table *t);

/* One texel's figures; NaN where undefined (an all-zero key, no slot with
 * a fit residual). */
struct mb_resid {
	double key;   /* relative squared key residual */
	double slice; /* the same without sigma: the BRDF slice within the lights */
	double fit;   /* mean fit residual of the slots, weighted by |w| */
};
/*
 * The figures of a texel whose uniform key is ukey (dim floats), made of k
 * slots: slot[s] a record of the table (-1: empty) with weight w[s].
 * Accumulates in double in slot order: the result depends on the texel
 * alone.  work: scratch of dim doubles, left holding (u - u^)_e^2 / |u|^2
 * (zeros for an all-zero key), which mb_resid_noise_fit takes the mean of.
 */
void mb_resid_texel(const struct mb_resid_table *t, int k, const int *slot, const float *w,
	const float *ukey, double *work, struct mb_resid *out);

/*
 * Key noise, white in key space, reaches uniform coordinate e through
 * Lambda^-1: its part of the mean relative squared residual grows as
 * 1/sigma_e^2, while what the reconstruction gets wrong does not.  Fits
 * mean_sq[e] = signal + noise / sigma_e^2 over the coordinates (least
 * squares relative to mean_sq, both terms >= 0); share is the noise's part
 * of the summed model, noise sum 1/sigma^2 / (dim signal + noise sum
 * 1/sigma^2), 0 when mean_sq is all zero.
 */
struct mb_resid_noise {
	double signal, noise, share;
};
void mb_resid_noise_fit(
	const struct mb_resid_table *t, const double *mean_sq, struct mb_resid_noise *out);
/* Above this share the slice residual ranks the keys' noise, and the
 * estimate is the key residual instead (mb-resid(1)). */
#define MB_RESID_NOISE_SHARE 0.5

/* The estimate of a texel: the slice residual, or with use_key the key
 * residual, plus the fit residual where the slots have one. */
double mb_resid_estimate(const struct mb_resid *r, int use_key);

#endif
