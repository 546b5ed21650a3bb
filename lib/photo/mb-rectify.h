/*
 * mb-rectify.h - the key photos rectified to the texel grid (paper sec.
 * 4.2): each texel's footprint in a photo through the camera's homography
 * (mb-camera.h), the area of each pixel inside it, the area mean (-m box)
 * or the least-squares texels whose pixel integrals give the photo (-m
 * solve), and the key stream they make (formats/mbkeys.5).  Code in
 * lib/photo/polygon.c, rectify.c, keys.c, channels.c, photo-list.c.
 */
#ifndef MB_RECTIFY_H
#define MB_RECTIFY_H

#include <stddef.h>
#include <stdint.h>

struct mb_camera;
struct mb_image;
struct mbs_header;

/* The area of pixel (x, y) (the unit square at x, y) inside the convex
 * quadrilateral quad (four x, y corners), s = +1 when its corners turn
 * counter-clockwise, -1 clockwise. */
double mb_quad_pixel_overlap(const double quad[8], double s, int x, int y);

/* The resampling plan: per texel, pixels and weights summing to 1. */
struct mb_rectify_plan {
	size_t ntex, n, cap;
	size_t *first; /* ntex + 1 */
	uint32_t *pix;
	float *w;    /* the pixel's share of the texel's area mean */
	float *area; /* the area of the pixel inside the texel, pixels */
};
/* The plan of a W x H grid; dies "src: ..." when the sample leaves the
 * image or a texel covers no pixel. */
void mb_rectify_plan(
	struct mb_rectify_plan *p, const struct mb_camera *cam, int W, int H, const char *src);

/*
 * -m solve.  A pixel integrates the radiance over its square, so one that
 * straddles a texel edge holds a blend of two texels; the area mean of the
 * box filter then mixes every texel with a ring of its neighbours.  With
 * the pixels as rows and the texels as columns of A (A_kt the area of
 * pixel k inside texel t), the photo is p = A x: mb_unmix_solve finds the
 * least-squares x by conjugate gradients on the normal equations,
 * Jacobi-preconditioned, started from the box filter's estimate.  Only
 * pixels wholly on the sample take part (the others also see the table); a
 * texel that has none keeps its box value.
 */
struct mb_unmix {
	size_t npix;           /* pixels the texels touch */
	uint32_t *cpix;        /* per plan entry: its pixel, compact */
	uint32_t *pixel;       /* npix: compact -> image pixel */
	unsigned char *inside; /* npix: wholly on the sample */
	double *diag;          /* ntex: column norms^2 of A over those pixels */
	double *work;          /* npix + 5 ntex */
};
void
mb_unmix_init(struct mb_unmix *u, const struct mb_rectify_plan *p, const struct mb_camera *cam);
/* x: the box estimate in, the least-squares texels out; y: the npix pixels */
void mb_unmix_solve(
	const struct mb_rectify_plan *p, const struct mb_unmix *u, const double *y, double *x);

/* A plan, its unmixing with solve, and the rows of one channel. */
struct mb_rectify {
	int width, solve;
	struct mb_rectify_plan plan;
	struct mb_unmix unmix;
	double *texel, *pixel;
};
void mb_rectify_init(struct mb_rectify *r, const struct mb_camera *cam, int width, int height,
	int solve, const char *src);
/* Channels ch (R, G, B) of a photo of the camera's size into keys[t stride
 * + c] for texel t; dies "name: texel i,j: not a finite radiance". */
void mb_rectify_image(struct mb_rectify *r, const struct mb_image *img, const int ch[3],
	const char *name, float *keys, size_t stride);
void mb_rectify_free(struct mb_rectify *r);

/* The R, G and B channels of a photo: the named ones, else the first three,
 * else (grey) channel 0 three times. */
void mb_photo_channels(const struct mb_image *img, int ch[3]);

/* The photos a tool is given: those listed in the file list (-E), or
 * else the nargs file arguments args, a usage error when there are none.
 * *n receives the count. */
char **mb_photo_list(const char *list, int nargs, char **args, int *n);
/* Frees what mb_photo_list read from a list (arguments are not copied). */
void mb_photo_list_free(const char *list, char **photos, int n);

/* Writes a key stream of width x height texels, n3 key values each (keys,
 * texel-major) under header h (its keys and history; the structural keys
 * and the field 'key' are set here) to path ("-" or NULL: stdout).  The
 * writer of mb-keys and of the photo simulator. */
void mb_keys_write(const char *path, struct mbs_header *h, long width, long height, size_t n3,
	const float *keys);

#endif
