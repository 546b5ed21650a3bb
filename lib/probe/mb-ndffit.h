/*
 * mb-ndffit.h - a representative from the probe's slices (paper sec. 4.1,
 * "Reconstruction", eq. 19-21): the diffuse term by the minimum filter, the
 * specular residual, and the general microfacet model of mb-brdf.h fitted to
 * it with a tabulated NDF, the shadowing term and the index of refraction.
 *
 * The slices of one point are the n_l reflectance images rho(o(u), i_l) of
 * formats/mbslice.5 on the S x S crop of the condenser disc; the view o(u) of
 * every crop pixel comes from the device (mb-device.h).  man/mb-ndf.1
 * gives the algorithm and the choices made where the paper is silent.
 */
#ifndef MB_NDFFIT_H
#define MB_NDFFIT_H

#include <stdint.h>

#include "brdf/mb-brdf.h"

struct mb_device;

struct mb_ndffit_opts {
	int res;             /* NDF resolution (MB_NDF_RES_DEFAULT) */
	int iters;           /* NDF/shadowing rounds before eta (3) */
	double eta;          /* > 1: a fixed dielectric index; 0: F chosen (ndffit.c) */
	double eta0;         /* the dielectric of the rounds before the choice (1.5) */
	double eta_none;     /* > 1: the dielectric kept where the data do not
	                       * determine F; 0: the prior of ndffit.c (default) */
	int box;             /* half-width of the minimum filter's box (2: 5x5) */
	double prior;        /* bilinear weight at which a cell counts as covered (0.5) */
	double max_residual; /* a fit whose relative residual exceeds this fails (0.25) */
	double eta_gain;     /* the fitted F is kept only if it lowers the residual
	                       * near the lobe by this fraction (0.005); else the prior */
};
void mb_ndffit_defaults(struct mb_ndffit_opts *o);

/* One slice: the unit direction toward the LED, channels x S x S
 * reflectance values (pixel-major, channels innermost) and S x S validity
 * codes of formats/mbslice.5 (0 outside, 1 measured, 2 filled, 3 unreliable). */
struct mb_ndffit_slice {
	double light[3];
	const float *rho;
	const uint8_t *valid;
};

/* What the fit found besides the representative. */
struct mb_ndffit_info {
	double residual;     /* sum (rho - model)^2 / sum rho^2 over the samples used */
	double eta_gain;     /* what the best F gained over the prior's near the lobe */
	int fresnel_fitted;  /* 1: F from the data; 0: the prior (or fixed) */
	int fresnel_bound;   /* 1: ... at an end of the searched range */
	long saturated;      /* unreliable samples at least as bright as any measured
	                       * one: a peak clipped in every exposure */
	double albedo;       /* the fit's largest directional albedo (mb_brdf_albedo_max) */
	double albedo_theta; /* ... at this view angle, degrees */
	double albedo_scale; /* < 1: the c_s factor that brought it down to 1 */
	double covered;      /* fraction of the NDF's cells the data cover */
	long samples;        /* samples used */
	double lobe[3];      /* the fill lobe: GGX ax, ay, angle (radians) */
	int lobe_kind;       /* MB_NDF_GGX or MB_NDF_BECKMANN */
};

struct mb_ndffit;
/* A fitter for slices of S x S pixels whose top-left pixel is frame pixel
 * (x0, y0) of device d (copied). */
struct mb_ndffit *
mb_ndffit_new(const struct mb_device *d, int S, int x0, int y0, const struct mb_ndffit_opts *o);
void mb_ndffit_free(struct mb_ndffit *f);
/*
 * Fits one point from its n slices of `channels` (1 or 3) channels into b
 * (made by mb_brdf_init at the fitter's resolution; overwritten and
 * prepared) and the coverage
 * mask cov (res x res: 0 where the lobe filled the cell, else 1 + the
 * largest angle between view and half vector measured in it, degrees).  A mono point
 * gives grey rho_d and c_s.  Returns NULL, or a static message saying why
 * the point cannot be fitted (b then holds nothing to keep).
 */
const char *mb_ndffit_point(struct mb_ndffit *f, int n, const struct mb_ndffit_slice *s,
	int channels, struct mb_brdf *b, uint8_t *cov, struct mb_ndffit_info *info);

#endif
