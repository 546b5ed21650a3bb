/*
 * mb-transport.h - view transport: keys seen from each texel's own view,
 * carried to o* (mb-proj -C).  Code in lib/boot/transport.c.
 *
 * The paper takes one view o* for every texel (sec. 4.2); a camera at a
 * finite distance sees texel x along its own o(x), a few degrees off o*
 * across a sample, which moves a sharp highlight within the key.  The key
 * of x is r = R b_x(o(x), .); the matching vectors are V b_p(o*, .).  The
 * transport projects a sample of the representatives at a grid of views
 * over the sample (the centres of tiles x tiles tiles) as well as at o*,
 * and fits, per grid view and channel, the linear map A that takes the
 * uniform matching vectors at that view to those at o* (ridge-regularised
 * least squares over the representatives, toward the identity).  A texel's
 * uniform key (eq. 9) is then multiplied by the map of its own position,
 * interpolated bilinearly between the grid views (extrapolated linearly at
 * the borders): keys and matching vectors meet at o*, and one matching
 * table serves the whole sample.  The map is linear because a texel's BRDF
 * is a combination of representatives (eq. 5) and so is its key.
 */
#ifndef MB_TRANSPORT_H
#define MB_TRANSPORT_H

#include <stddef.h>

struct mb_proj;

struct mb_transport {
	int tiles, width, height;
	double centre[3], sample[2];
	double *map;       /* tiles^2 blocks, each the channels' rank x rank maps */
	size_t block;      /* doubles per grid view: sum of rank^2 */
	double fit_err;    /* worst relative residual of the fits */
	double spread_deg; /* largest angle of a texel's view from o* */
};

/*
 * Fits the maps of a width x height texel grid from the camera calibration
 * at path camera (its view must be o* of p) and the representatives in
 * reps, on `threads` threads (the result does not depend on them).  Dies
 * "camera: ..." or "reps: ..." on a problem.  Each fit is a single-threaded
 * BLAS call: the caller sets mb_blas_threads(1).
 */
void mb_transport_make(struct mb_transport *t, const struct mb_proj *p, const char *camera,
	const char *reps, int tiles, int width, int height, int threads);
/* Doubles of scratch mb_transport_apply needs. */
size_t mb_transport_work_size(const struct mb_transport *t, const struct mb_proj *p);
/* ukey (DIM, at the view of texel index `texel`) := the blend of the grid's
 * maps at that texel, applied to it: the uniform key at o*. */
void mb_transport_apply(const struct mb_transport *t, const struct mb_proj *p, size_t texel,
	float *ukey, double *work);
void mb_transport_free(struct mb_transport *t);

#endif
