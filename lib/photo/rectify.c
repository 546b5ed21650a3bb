/*
 * rectify.c - the key photos resampled to the texel grid (paper sec. 4.2,
 * mb-rectify.h): the plan of each texel's pixels and area weights through
 * the camera's homography, the least-squares unmixing of -m solve, and one
 * photo's three channels through them.  Out of mb-keys so that it is
 * tested on its own and shared.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "image/mb-image.h"
#include "photo/mb-camera.h"
#include "photo/mb-rectify.h"

void
mb_rectify_plan(
	struct mb_rectify_plan *p, const struct mb_camera *cam, int W, int H, const char *src)
{
	memset(p, 0, sizeof *p);
	p->ntex = (size_t)W * H;
	p->first = mb_mallocarray(p->ntex + 1, sizeof *p->first);
	for (int k = 0; k < 4; k++) {
		double px[2];
		mb_camera_uv_to_px(cam, k == 1 || k == 2, k >= 2, px);
		if (!isfinite(px[0]) || !isfinite(px[1]) || px[0] < 0 || px[1] < 0 ||
			px[0] > cam->width || px[1] > cam->height)
			mb_die("%s: corner %d of the sample is outside the image", src, k);
	}
	for (int j = 0; j < H; j++)
		for (int i = 0; i < W; i++) {
			double q[8], lo[2] = { HUGE_VAL, HUGE_VAL },
				     hi[2] = { -HUGE_VAL, -HUGE_VAL }, sum = 0;
			size_t t = (size_t)j * W + i, start = p->n;
			for (int k = 0; k < 4; k++) {
				double u = (double)(i + (k == 1 || k == 2)) / W,
				       v = (double)(j + (k >= 2)) / H;
				mb_camera_uv_to_px(cam, u, v, q + 2 * k);
				for (int a = 0; a < 2; a++) {
					lo[a] = fmin(lo[a], q[2 * k + a]);
					hi[a] = fmax(hi[a], q[2 * k + a]);
				}
			}
			double s = (q[2] - q[0]) * (q[5] - q[1]) - (q[3] - q[1]) * (q[4] - q[0]) > 0
				? 1
				: -1;
			/* the pixels of the footprint's bounding box, within the image */
			int x0 = (int)fmax(floor(lo[0]), 0),
			    x1 = (int)fmin(floor(hi[0]), cam->width - 1);
			int y0 = (int)fmax(floor(lo[1]), 0),
			    y1 = (int)fmin(floor(hi[1]), cam->height - 1);
			p->first[t] = start;
			for (int y = y0; y <= y1; y++)
				for (int x = x0; x <= x1; x++) {
					double a = mb_quad_pixel_overlap(q, s, x, y);
					if (a <= 0)
						continue;
					if (p->n == p->cap) {
						p->cap = p->cap ? 2 * p->cap : 4096;
						p->pix = mb_reallocarray(
							p->pix, p->cap, sizeof *p->pix);
						p->w = mb_reallocarray(p->w, p->cap, sizeof *p->w);
						p->area = mb_reallocarray(
							p->area, p->cap, sizeof *p->area);
					}
					p->area[p->n] = (float)a;
					p->pix[p->n] = (uint32_t)((size_t)y * cam->width + x);
					p->w[p->n] = (float)a;
					p->n++;
					sum += a;
				}
			if (!(sum > 0))
				mb_die("%s: texel %d,%d covers no pixel", src, i, j);
			for (size_t k = start; k < p->n; k++)
				p->w[k] = (float)(p->w[k] / sum);
		}
	p->first[p->ntex] = p->n;
}

/* ---- -m solve: the texels whose radiance, integrated over each pixel, gives
 * the photo ----
 *
 * A pixel integrates the radiance over its square, so one that straddles
 * a texel edge holds a blend of two texels; the area mean of the box filter
 * then mixes every texel with a ring of its neighbours.  With the pixels as
 * rows and the texels as columns of A (A_kt the area of pixel k inside texel
 * t), the photo is p = A x: -m solve finds the least-squares x by conjugate
 * gradients on the normal equations, Jacobi-preconditioned, started from the
 * box filter's estimate.  Only pixels wholly on the sample take part (the
 * others also see the table); a texel that has none keeps its box value.
 */

enum { UNMIX_MAXIT = 200 };
#define UNMIX_TOL 1e-7 /* relative residual of the normal equations */

void
mb_unmix_init(struct mb_unmix *u, const struct mb_rectify_plan *p, const struct mb_camera *cam)
{
	size_t npx = (size_t)cam->width * cam->height;
	uint32_t *map = mb_mallocarray(npx, sizeof *map);
	double *cover;

	for (size_t k = 0; k < npx; k++)
		map[k] = UINT32_MAX;
	memset(u, 0, sizeof *u);
	u->cpix = mb_mallocarray(p->n ? p->n : 1, sizeof *u->cpix);
	u->pixel = mb_mallocarray(p->n ? p->n : 1, sizeof *u->pixel);
	for (size_t e = 0; e < p->n; e++) {
		if (map[p->pix[e]] == UINT32_MAX) {
			map[p->pix[e]] = (uint32_t)u->npix;
			u->pixel[u->npix++] = p->pix[e];
		}
		u->cpix[e] = map[p->pix[e]];
	}
	free(map);
	cover = mb_calloc(u->npix, sizeof *cover);
	for (size_t e = 0; e < p->n; e++)
		cover[u->cpix[e]] += p->area[e];
	u->inside = mb_mallocarray(u->npix, 1);
	for (size_t k = 0; k < u->npix; k++)
		u->inside[k] = cover[k] > 1 - 1e-4;
	free(cover);
	u->diag = mb_calloc(p->ntex, sizeof *u->diag);
	for (size_t t = 0; t < p->ntex; t++)
		for (size_t e = p->first[t]; e < p->first[t + 1]; e++)
			if (u->inside[u->cpix[e]])
				u->diag[t] += (double)p->area[e] * p->area[e];
	u->work = mb_mallocarray(u->npix + 5 * p->ntex, sizeof *u->work);
}


/* out = A^T mask (y - A x), or A^T mask A x when y is NULL */
static void
normal_apply(const struct mb_rectify_plan *p, const struct mb_unmix *u, const double *x,
	const double *y, double *ax, double *out)
{
	for (size_t k = 0; k < u->npix; k++)
		ax[k] = 0;
	for (size_t t = 0; t < p->ntex; t++)
		for (size_t e = p->first[t]; e < p->first[t + 1]; e++)
			ax[u->cpix[e]] += p->area[e] * x[t];
	for (size_t k = 0; k < u->npix; k++)
		ax[k] = !u->inside[k] ? 0 : y ? y[k] - ax[k] : ax[k];
	for (size_t t = 0; t < p->ntex; t++) {
		double s = 0;
		for (size_t e = p->first[t]; e < p->first[t + 1]; e++)
			s += p->area[e] * ax[u->cpix[e]];
		out[t] = s;
	}
}

/* x: the box estimate in, the least-squares texels out; y: the pixels */
void
mb_unmix_solve(
	const struct mb_rectify_plan *p, const struct mb_unmix *u, const double *y, double *x)
{
	size_t nt = p->ntex;
	double *ax = u->work, *r = ax + u->npix, *z = r + nt, *d = z + nt, *q = d + nt;
	double rz = 0, r0 = 0;

	normal_apply(p, u, x, y, ax, r);
	for (size_t t = 0; t < nt; t++) {
		z[t] = u->diag[t] > 0 ? r[t] / u->diag[t] : 0;
		d[t] = z[t];
		rz += r[t] * z[t];
		r0 += r[t] * r[t];
	}
	for (int it = 0; it < UNMIX_MAXIT && rz > 0; it++) {
		double dq = 0, rr = 0, rz2 = 0;
		normal_apply(p, u, d, NULL, ax, q);
		for (size_t t = 0; t < nt; t++)
			dq += d[t] * q[t];
		if (!(dq > 0))
			break;
		double alpha = rz / dq;
		for (size_t t = 0; t < nt; t++) {
			x[t] += alpha * d[t];
			r[t] -= alpha * q[t];
			z[t] = u->diag[t] > 0 ? r[t] / u->diag[t] : 0;
			rr += r[t] * r[t];
			rz2 += r[t] * z[t];
		}
		if (rr <= UNMIX_TOL * UNMIX_TOL * r0)
			break;
		for (size_t t = 0; t < nt; t++)
			d[t] = z[t] + rz2 / rz * d[t];
		rz = rz2;
	}
}

void
mb_rectify_init(struct mb_rectify *r, const struct mb_camera *cam, int width, int height, int solve,
	const char *src)
{
	memset(r, 0, sizeof *r);
	r->width = width;
	r->solve = solve;
	mb_rectify_plan(&r->plan, cam, width, height, src);
	r->texel = mb_mallocarray(r->plan.ntex, sizeof *r->texel);
	if (solve) {
		mb_unmix_init(&r->unmix, &r->plan, cam);
		r->pixel = mb_mallocarray(r->unmix.npix ? r->unmix.npix : 1, sizeof *r->pixel);
	}
}

void
mb_rectify_image(struct mb_rectify *r, const struct mb_image *img, const int ch[3],
	const char *name, float *keys, size_t stride)
{
	const struct mb_rectify_plan *plan = &r->plan;
	size_t ntex = plan->ntex, W = (size_t)r->width;
	for (int q = 0; q < 3; q++) {
		for (size_t t = 0; t < ntex; t++) {
			double acc = 0;
			for (size_t k = plan->first[t]; k < plan->first[t + 1]; k++)
				acc += plan->w[k] *
					img->pixels[(size_t)plan->pix[k] * img->channels + ch[q]];
			if (!isfinite(acc))
				mb_die("%s: texel %zu,%zu: not a finite radiance", name, t % W,
					t / W);
			r->texel[t] = acc;
		}
		if (r->solve) {
			for (size_t k = 0; k < r->unmix.npix; k++)
				r->pixel[k] =
					img->pixels[(size_t)r->unmix.pixel[k] * img->channels +
						ch[q]];
			mb_unmix_solve(plan, &r->unmix, r->pixel, r->texel);
		}
		for (size_t t = 0; t < ntex; t++)
			keys[t * stride + (size_t)q] = (float)r->texel[t];
	}
}

/* (one list of what the plan, the unmixing and the rows own) */
void
mb_rectify_free(struct mb_rectify *r)
{
	void *owned[] = { r->plan.first, r->plan.pix, r->plan.w, r->plan.area, r->texel, r->pixel,
		r->unmix.cpix, r->unmix.pixel, r->unmix.inside, r->unmix.diag, r->unmix.work };
	for (size_t k = 0; k < sizeof owned / sizeof *owned; k++)
		free(owned[k]);
	memset(r, 0, sizeof *r);
}
