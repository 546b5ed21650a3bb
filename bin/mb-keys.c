/*
 * mb-keys - the key stream from the key photographs (paper sec. 4.2): the
 * sample region of each HDR photo rectified to the W x H texel grid through
 * the homography of a camera calibration, each texel the area-weighted mean
 * of the pixels its footprint covers; one record per texel with its N RGB
 * responses (formats/mbkeys.5).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "photo/mb-camera.h"

static const char usage[] =
	"mb-keys -C camera [-W width] [-H height] [-L lights.mbs | -l light_res] "
	"[-m box | solve] [-o keys.mbs] photo.exr ... | -E list";

/* ---- area of a pixel square inside a convex quadrilateral ---- */

/* clips polygon p (n points) to the half plane left of a->b (s = +1) or
 * right of it (s = -1); returns the new count */
static int
clip(const double *p, int n, const double *a, const double *b, double s, double *q)
{
	int m = 0;
	for (int k = 0; k < n; k++) {
		const double *c = p + 2 * k, *d = p + 2 * ((k + 1) % n);
		double sc = s * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
		double sd = s * ((b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]));
		if (sc >= 0) {
			q[2 * m] = c[0];
			q[2 * m + 1] = c[1];
			m++;
		}
		if ((sc >= 0) != (sd >= 0)) {
			double t = sc / (sc - sd);
			q[2 * m] = c[0] + t * (d[0] - c[0]);
			q[2 * m + 1] = c[1] + t * (d[1] - c[1]);
			m++;
		}
	}
	return m;
}

static double
poly_area(const double *p, int n)
{
	double a = 0;
	for (int k = 0; k < n; k++) {
		const double *c = p + 2 * k, *d = p + 2 * ((k + 1) % n);
		a += c[0] * d[1] - d[0] * c[1];
	}
	return fabs(a) / 2;
}

static double
overlap(const double quad[8], double s, int x, int y)
{
	double a[32], b[32];
	double sq[8] = { x, y, x + 1, y, x + 1, y + 1, x, y + 1 };
	int n = 4;
	memcpy(a, sq, sizeof sq);
	for (int e = 0; e < 4 && n > 0; e++) {
		n = clip(a, n, quad + 2 * e, quad + 2 * ((e + 1) % 4), s, b);
		memcpy(a, b, (size_t)n * 2 * sizeof *a);
	}
	return n >= 3 ? poly_area(a, n) : 0;
}

/* ---- the resampling plan: per texel, pixels and weights summing to 1 ---- */

struct plan {
	size_t ntex, n, cap;
	size_t *first; /* ntex + 1 */
	uint32_t *pix;
	float *w;    /* the pixel's share of the texel's area mean */
	float *area; /* the area of the pixel inside the texel, pixels */
};

static void
make_plan(struct plan *p, const struct mb_camera *cam, int W, int H, const char *src)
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
			int x0 = (int)floor(lo[0]), x1 = (int)floor(hi[0]), y0 = (int)floor(lo[1]),
			    y1 = (int)floor(hi[1]);
			if (x0 < 0)
				x0 = 0;
			if (y0 < 0)
				y0 = 0;
			if (x1 > cam->width - 1)
				x1 = cam->width - 1;
			if (y1 > cam->height - 1)
				y1 = cam->height - 1;
			p->first[t] = start;
			for (int y = y0; y <= y1; y++)
				for (int x = x0; x <= x1; x++) {
					double a = overlap(q, s, x, y);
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
struct unmix {
	size_t npix;           /* pixels the texels touch */
	uint32_t *cpix;        /* per plan entry: its pixel, compact */
	uint32_t *pixel;       /* npix: compact -> image pixel */
	unsigned char *inside; /* npix: wholly on the sample */
	double *diag;          /* ntex: column norms^2 of A over those pixels */
	double *work;          /* npix + 5 ntex */
};

enum { UNMIX_MAXIT = 200 };
#define UNMIX_TOL 1e-7 /* relative residual of the normal equations */

static void
make_unmix(struct unmix *u, const struct plan *p, const struct mb_camera *cam)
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

static void
free_unmix(struct unmix *u)
{
	free(u->cpix);
	free(u->pixel);
	free(u->inside);
	free(u->diag);
	free(u->work);
}

/* out = A^T mask (y - A x), or A^T mask A x when y is NULL */
static void
normal_apply(const struct plan *p, const struct unmix *u, const double *x, const double *y,
	double *ax, double *out)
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
static void
unmix_solve(const struct plan *p, const struct unmix *u, const double *y, double *x)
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

/* index of the named channel, or -1 */
static int
channel(const struct mb_image *img, const char *name)
{
	for (int c = 0; c < img->channels; c++)
		if (img->names && img->names[c] && strcmp(img->names[c], name) == 0)
			return c;
	return -1;
}


int
main(int argc, char **argv)
{
	const char *campath = NULL, *lights = NULL, *out = NULL, *list = NULL;
	int W = 0, H = 0, light_res = 0, c, n, solve = 0;
	char **photos;
	struct mb_camera cam;
	struct plan plan;
	struct mbs_header h, lh;

	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "C:W:H:L:l:m:o:E:")) != -1) {
		switch (c) {
		case 'C': campath = optarg; break;
		case 'W': W = (int)mb_opt_int(optarg, 1, MBS_MAX_DIM, "-W"); break;
		case 'H': H = (int)mb_opt_int(optarg, 1, MBS_MAX_DIM, "-H"); break;
		case 'L': lights = optarg; break;
		case 'l': light_res = (int)mb_opt_int(optarg, 1, MB_LIGHT_RES_MAX, "-l"); break;
		case 'm':
			if (strcmp(optarg, "box") == 0)
				solve = 0;
			else if (strcmp(optarg, "solve") == 0)
				solve = 1;
			else
				mb_usage_error("-m: '%s' is neither box nor solve", optarg);
			break;
		case 'o': out = optarg; break;
		case 'E': list = optarg; break;
		default: mb_usage();
		}
	}
	if (!campath)
		mb_usage_error("no camera calibration (-C)");
	if (lights && light_res)
		mb_usage_error("-L and -l conflict");
	if (list && optind != argc)
		mb_usage_error("-E names the photos; no file arguments");
	if (list) {
		photos = mb_read_list(list, &n, "photos");
	} else {
		n = argc - optind;
		photos = argv + optind;
		if (n == 0)
			mb_usage_error("no photos");
	}
	mb_camera_load(campath, &cam);
	if (!W && !H)
		W = H = 64;
	else if (!W)
		W = (int)fmax(1, floor(H * cam.sample[0] / cam.sample[1] + 0.5));
	else if (!H)
		H = (int)fmax(1, floor(W * cam.sample[1] / cam.sample[0] + 0.5));
	mbs_header_init(&lh);
	if (lights) {
		struct mbs_reader *rd = mbs_open(lights);
		mbs_header_copy(&lh, &rd->hdr);
		mbs_close(rd);
		long long ln = mbs_need_int(&lh, "N", 1, 1 << 20, lights);
		if (ln != n)
			mb_die("%s: N=%lld lights, but %d photos", lights, ln, n);
		light_res = (int)mbs_need_int(&lh, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, lights);
		if (mbs_get(&lh, "VIEW")) {
			double v[3];
			mbs_need_reals(&lh, "VIEW", v, 3, lights);
			for (int k = 0; k < 3; k++)
				if (!(fabs(v[k] - cam.view[k]) <= 1e-6))
					mb_die("%s: VIEW=%s is not the view of %s", lights,
						mbs_get(&lh, "VIEW"), campath);
		}
	}
	make_plan(&plan, &cam, W, H, campath);

	size_t ntex = (size_t)W * H, n3 = 3 * (size_t)n;
	float *keys = mb_mallocarray(ntex * n3, sizeof *keys);
	double *texel = mb_mallocarray(ntex, sizeof *texel), *pixel = NULL;
	struct unmix um;
	if (solve) {
		make_unmix(&um, &plan, &cam);
		pixel = mb_mallocarray(um.npix ? um.npix : 1, sizeof *pixel);
	}
	for (int j = 0; j < n; j++) {
		struct mb_image img;
		int ch[3];
		mb_image_load(photos[j], &img);
		if (img.width != cam.width || img.height != cam.height)
			mb_die("%s: %dx%d, but the camera's images are %dx%d", photos[j], img.width,
				img.height, cam.width, cam.height);
		ch[0] = channel(&img, "R");
		ch[1] = channel(&img, "G");
		ch[2] = channel(&img, "B");
		if (ch[0] < 0 || ch[1] < 0 || ch[2] < 0) {
			if (img.channels == 1 || img.channels == 2)
				ch[0] = ch[1] = ch[2] = 0;
			else if (img.channels >= 3)
				ch[0] = 0, ch[1] = 1, ch[2] = 2;
		}
		for (int q = 0; q < 3; q++) {
			for (size_t t = 0; t < ntex; t++) {
				double acc = 0;
				for (size_t k = plan.first[t]; k < plan.first[t + 1]; k++)
					acc += plan.w[k] *
						img.pixels[(size_t)plan.pix[k] * img.channels +
							ch[q]];
				if (!isfinite(acc))
					mb_die("%s: texel %zu,%zu: not a finite radiance",
						photos[j], t % (size_t)W, t / (size_t)W);
				texel[t] = acc;
			}
			if (solve) {
				for (size_t k = 0; k < um.npix; k++)
					pixel[k] = img.pixels[(size_t)um.pixel[k] * img.channels +
						ch[q]];
				unmix_solve(&plan, &um, pixel, texel);
			}
			for (size_t t = 0; t < ntex; t++)
				keys[t * n3 + 3 * (size_t)j + q] = (float)texel[t];
		}
		mb_image_free(&img);
	}

	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	if (lights) {
		static const char *const copy[] = { "MATERIAL", "SEED", "TRUTH_RES", "DISK_RADIUS",
			"DISK_EDGE", "DISK_RADIANCE", "ENVMAP", "ENV_SCALE" };
		for (size_t k = 0; k < sizeof copy / sizeof *copy; k++)
			if (mbs_get(&lh, copy[k]))
				mbs_set(&h, copy[k], "%s", mbs_get(&lh, copy[k]));
		mbs_nest(&h, lights, &lh);
	}
	mbs_set(&h, "N", "%d", n);
	mbs_set(&h, "VIEW", "%.9g,%.9g,%.9g", cam.view[0], cam.view[1], cam.view[2]);
	if (light_res)
		mbs_set(&h, "LIGHT_RES", "%d", light_res);
	mbs_set(&h, "CAMERA", "%s", campath);
	mbs_set(&h, "RECTIFY", "%s", solve ? "solve" : "box");
	h.width = W;
	h.height = H;
	h.count = (int64_t)ntex;
	mbs_add_field(&h, "key", MBS_F32, n3);
	const struct mbs_field *fk = mbs_need_field(&h, "key", n3, "keys");
	unsigned char *rec = mb_calloc(1, h.record_size);
	struct mbs_writer *w = mbs_create(out, &h);
	for (size_t t = 0; t < ntex; t++) {
		mbs_put_f32(fk, rec, keys + t * n3);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	free(keys);
	free(plan.first);
	free(plan.pix);
	free(plan.w);
	free(plan.area);
	free(texel);
	free(pixel);
	if (solve)
		free_unmix(&um);
	mbs_header_free(&h);
	mbs_header_free(&lh);
	if (list) {
		for (int j = 0; j < n; j++)
			free(photos[j]);
		free(photos);
	}
	return 0;
}
