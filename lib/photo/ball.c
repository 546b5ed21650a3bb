/*
 * ball.c - the light field of a key photo from its mirror ball (mb-ball.h):
 * the mirror geometry, the sampling of the light cells and the cells'
 * radiance from a photo or an environment map.  Out of mb-probe so that it
 * can be tested and serve more than one tool.
 */
#include <limits.h>
#include <math.h>
#include <stdlib.h>

#include "core/mb-core.h"
#include "image/mb-image.h"
#include "brdf/mb-brdf.h"
#include "photo/mb-camera.h"
#include "photo/mb-ball.h"

/* the steepest ball normal used, from the direction toward the camera */
#define MAX_NORMAL_DEG 80.0

static int
clamp(int v, int lo, int hi)
{
	return v < lo ? lo : v > hi ? hi : v;
}

/* bilinear read at continuous pixel position (pixel centres at i + 1/2) */
static void
bilinear(const struct mb_image *img, const int ch[3], double x, double y, double rgb[3])
{
	double fx = x - 0.5, fy = y - 0.5;
	int x0 = (int)floor(fx), y0 = (int)floor(fy);
	double ax = fx - x0, ay = fy - y0;
	int x1 = clamp(x0 + 1, INT_MIN, img->width - 1),
	    y1 = clamp(y0 + 1, INT_MIN, img->height - 1);
	x0 = clamp(x0, 0, img->width - 1);
	y0 = clamp(y0, 0, img->height - 1);
	for (int c = 0; c < 3; c++) {
		const float *p = img->pixels;
		int nc = img->channels, k = ch[c];
		double v00 = p[((size_t)y0 * img->width + x0) * nc + k],
		       v10 = p[((size_t)y0 * img->width + x1) * nc + k];
		double v01 = p[((size_t)y1 * img->width + x0) * nc + k],
		       v11 = p[((size_t)y1 * img->width + x1) * nc + k];
		rgb[c] = (1 - ay) * ((1 - ax) * v00 + ax * v10) + ay * ((1 - ax) * v01 + ax * v11);
	}
}

void
mb_ball_init(struct mb_ball *b, const struct mb_camera *cam, const double circle[3], double r0)
{
	b->cam = cam;
	b->r0 = r0;
	for (int k = 0; k < 3; k++)
		b->circle[k] = circle[k];
	double px[2] = { circle[0], circle[1] }, u[3], sb = sin(atan(circle[2] / cam->fx));
	mb_camera_ray_c(cam, px, u);
	for (int k = 0; k < 3; k++)
		b->B[k] = u[k] / sb;
}

int
mb_ball_pixel(const struct mb_ball *p, const double d[3], double px[2], double *cosine)
{
	double dc[3], e[3], n[3], P[3], len;
	mb_camera_to_cam(p->cam, d, dc);
	len = sqrt(p->B[0] * p->B[0] + p->B[1] * p->B[1] + p->B[2] * p->B[2]);
	for (int k = 0; k < 3; k++)
		e[k] = p->B[k] / len;
	/* the mirror normal bisects the reflected direction and the way back */
	for (int it = 0; it < 8; it++) {
		double nn = 0, pe = 0;
		for (int k = 0; k < 3; k++) {
			n[k] = dc[k] - e[k];
			nn += n[k] * n[k];
		}
		nn = sqrt(nn);
		if (!(nn > 1e-12))
			return -1;
		for (int k = 0; k < 3; k++) {
			n[k] /= nn;
			P[k] = p->B[k] + n[k];
			pe += P[k] * P[k];
		}
		pe = sqrt(pe);
		for (int k = 0; k < 3; k++)
			e[k] = P[k] / pe;
	}
	double c = -(e[0] * n[0] + e[1] * n[1] + e[2] * n[2]);
	if (!(c > cos(MAX_NORMAL_DEG * MB_PI / 180)))
		return -1;
	if (mb_camera_project_c(p->cam, P, px) != 0)
		return -1;
	/* inside the image, and a pixel clear of the ball's outline */
	double dx = px[0] - p->circle[0], dy = px[1] - p->circle[1];
	if (px[0] < 0.5 || px[1] < 0.5 || px[0] > p->cam->width - 0.5 ||
		px[1] > p->cam->height - 0.5 ||
		dx * dx + dy * dy > (p->circle[2] - 1) * (p->circle[2] - 1))
		return -1;
	*cosine = c;
	return 0;
}

void
mb_ball_sampling_init(
	struct mb_ball_sampling *s, const struct mb_ball *ball, double scale, int res, int super)
{
	s->res = res;
	s->super = super;
	s->ball = ball;
	s->scale = scale;
	s->cells = (size_t)res * res;
	s->ns = (size_t)super * super;
	s->sub = mb_mallocarray(3 * s->ns * s->cells, sizeof *s->sub);
	s->spx = mb_mallocarray(2 * s->ns * s->cells, sizeof *s->spx);
	s->sfr = mb_mallocarray(s->ns * s->cells, sizeof *s->sfr);
	s->seen = mb_mallocarray(s->cells, sizeof *s->seen);
	s->unseen = 0;
	for (int j = 0; j < res; j++)
		for (int i = 0; i < res; i++) {
			size_t k = (size_t)j * res + i, got = 0;
			for (int b = 0; b < super; b++)
				for (int a = 0; a < super; a++) {
					size_t q = k * s->ns + (size_t)b * super + a;
					double *d = s->sub + 3 * q;
					mb_sc_to_dir((i + (a + 0.5) / super) / res,
						(j + (b + 0.5) / super) / res, d);
					s->sfr[q] = 0;
					if (ball &&
						mb_ball_pixel(
							ball, d, s->spx + 2 * q, &s->sfr[q]) == 0) {
						s->sfr[q] = mb_fresnel_schlick(ball->r0, s->sfr[q]);
						got++;
					}
				}
			s->seen[k] = !ball ? 1.0f : (float)((double)got / s->ns);
			if (s->seen[k] < 1)
				s->unseen++;
		}
}

void
mb_ball_lights(const struct mb_ball_sampling *s, const struct mb_image *img, const int ch[3],
	const char *name, float *rad)
{
	size_t ns = s->ns;
	for (size_t k = 0; k < s->cells; k++) {
		double acc[3] = { 0, 0, 0 }, cnt = 0;
		for (size_t q = k * ns; q < (k + 1) * ns; q++) {
			double rgb[3];
			if (!s->ball) {
				mb_image_equirect(img, ch, s->sub + 3 * q, rgb);
				for (int c2 = 0; c2 < 3; c2++)
					rgb[c2] *= s->scale;
			} else {
				if (s->sfr[q] <= 0)
					continue;
				bilinear(img, ch, s->spx[2 * q], s->spx[2 * q + 1], rgb);
				for (int c2 = 0; c2 < 3; c2++)
					rgb[c2] /= s->sfr[q];
			}
			for (int c2 = 0; c2 < 3; c2++)
				acc[c2] += rgb[c2];
			cnt++;
		}
		for (int c2 = 0; c2 < 3; c2++) {
			double v = cnt > 0 ? acc[c2] / cnt : 0;
			if (!isfinite(v) || v < 0)
				mb_die("%s: light cell %zu: negative or non-finite radiance", name,
					k);
			rad[3 * k + c2] = (float)v;
		}
	}
}

void
mb_ball_sampling_free(struct mb_ball_sampling *s)
{
	void *owned[] = { s->sub, s->spx, s->sfr, s->seen };
	for (size_t k = 0; k < sizeof owned / sizeof *owned; k++)
		free(owned[k]);
}
