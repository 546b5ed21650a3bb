/*
 * mb-ball.h - the light field of a key photo from the mirror ball in it
 * (paper sec. 4.2): each light cell of the sample's hemisphere (the
 * Shirley-Chiu cells of mb-proj.h) is cut into super x super
 * sub-directions, each traced back to the ball point that mirrors it into
 * the camera; the photo is read there and divided by the ball's Schlick
 * reflectance.  Sub-directions the ball cannot show are left out of their
 * cell's mean, and a cell's share of shown ones is its `seen'.  An
 * equirectangular environment map can stand for the photos instead.  Code
 * in lib/photo/ball.c.
 */
#ifndef MB_BALL_H
#define MB_BALL_H

#include <stddef.h>

struct mb_camera;
struct mb_image;

/* The ball: its image circle, the reflectance at normal incidence r0 and
 * its centre in the camera frame, in ball radii. */
struct mb_ball {
	const struct mb_camera *cam;
	double B[3];
	double r0;
	double circle[3]; /* cx, cy, r, pixels */
};
void
mb_ball_init(struct mb_ball *b, const struct mb_camera *cam, const double circle[3], double r0);
/*
 * The pixel at which the ball mirrors the sample-frame direction d into the
 * camera, and the cosine between the ball normal there and the ray back to
 * the camera.  Returns 0, or -1 when the ball cannot show d (too steep a
 * normal, off the image or on the ball's outline).
 */
int mb_ball_pixel(const struct mb_ball *b, const double d[3], double px[2], double *cosine);

/* The sub-directions of every cell of a res x res grid and, with a ball,
 * where it shows them. */
struct mb_ball_sampling {
	int res, super;
	size_t cells, ns;           /* res^2; super^2 sub-directions a cell */
	const struct mb_ball *ball; /* NULL: an environment map */
	double scale;               /* of an environment map's values */
	double *sub;                /* 3 ns cells: the sub-directions */
	double *spx;                /* 2 ns cells: where the ball shows them */
	double *sfr;                /* ns cells: the ball's reflectance there, 0: not shown */
	float *seen;                /* cells */
	size_t unseen;              /* cells not wholly seen */
};
void mb_ball_sampling_init(
	struct mb_ball_sampling *s, const struct mb_ball *ball, double scale, int res, int super);
/* The radiance of every cell (3 a cell) from one photo (or the map), its
 * channels ch; dies "name: light cell k: negative or non-finite radiance". */
void mb_ball_lights(const struct mb_ball_sampling *s, const struct mb_image *img, const int ch[3],
	const char *name, float *rad);
void mb_ball_sampling_free(struct mb_ball_sampling *s);

#endif
