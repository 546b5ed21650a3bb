/*
 * mb-fit.h - a per-texel analytic fit of a reconstructed SVBRDF (mb-fit(1),
 * formats/mbfit.5): one anisotropic GGX lobe, a Lambertian base and a
 * complex index per texel, in the terms renderers take.
 *
 * Two steps (fit.c):
 *  1. once per representative, its tabulated NDF is fitted by a GGX lobe in
 *     the NDF's own metric (least squares on the table's cells near the
 *     lobe, at a pyramid level that resolves it), with the lobe's axis
 *     free to tilt off the normal; the representative's own fit error is
 *     the relative L2 distance of the two over the hemisphere;
 *  2. per texel, the slots' lobes, each turned by its frame, are merged by
 *     their specular energy into one: the normal is the energy-weighted
 *     mean of the lobe axes, and the widths and tangent are the
 *     eigen-decomposition of the energy-weighted mean of the slots' alpha^2
 *     tensors plus twice the outer products of their slopes about that
 *     normal (the rule of LEAN and Toksvig mapping: a spread of normals is
 *     roughness).  base, spec and the Fresnel's normal reflectance and edge
 *     tint are linear in the slots and exact.
 * Step 2 costs a few microseconds a texel; step 1 is bounded by the table.
 */
#ifndef MB_FIT_H
#define MB_FIT_H

#include <stddef.h>

#include "brdf/mb-brdf.h"

struct mb_reps;

/* One representative's fit. */
struct mb_fit_rep {
	double lobe[9]; /* the lobe's frame in the representative's: columns t, b, axis */
	double ax, ay;  /* GGX widths along t and b */
	double err;     /* ||D - GGX|| / ||D|| over the hemisphere */
	double rho[3];  /* rho_d */
	double spec[3]; /* 4 c_s / pi */
	double f0[3];   /* F at normal incidence, per channel */
	double tint[3]; /* edge tint (mb_fresnel_tint), 0 for a dielectric */
	double n_diel;  /* a dielectric's index; 0 for a conductor */
	double energy;  /* mean over channels of spec f0: the merge's weight */
};

struct mb_fit_table {
	size_t n;
	struct mb_fit_rep *rep;
};
/* Fits every representative of the table, on up to threads threads. */
void mb_fit_table_build(struct mb_fit_table *t, const struct mb_reps *reps, int threads);
void mb_fit_table_free(struct mb_fit_table *t);
/* Fits one representative (prepared). */
void mb_fit_rep(const struct mb_brdf *b, struct mb_fit_rep *f);

/*
 * One texel: k slots, rep[s] (-1: empty) with weight w[s] and frame
 * frames + 9 s (world = R local; NULL: every slot unframed).  normal0 is
 * the shading normal to fall back on when no slot has specular energy
 * (NULL: the sample's).  Writes every field of g.
 */
void mb_fit_texel(const struct mb_fit_table *t, int k, const int *rep, const float *w,
	const double *frames, const double *normal0, struct mb_ggx *g);

#endif
