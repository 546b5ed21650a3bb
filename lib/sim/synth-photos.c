/*
 * synth-photos.c - "mb-synth photos": a virtual phase 2 session (paper sec.
 * 4.2).  A flat sample (the texels of a truth.mbs) and a mirror ball on a
 * dark table, a pinhole camera about 2 m away at about 45 degrees, a disk
 * lamp moved by hand to N jittered positions in a plane about 1.5 m from the
 * sample plus the room (an environment map).  Each photo is written as an
 * exposure bracket of TIFFs through a camera response curve, with EXIF
 * ExposureTime; beside them the ground truth: lights (mblight.5), BRDF-level
 * keys at o* (mbkeys.5), the same at each texel's own view, and the camera
 * (mbcamera.5).
 *
 * The lights are distant: the lamp's direction and angular size are those
 * seen from the sample centre, for every texel and the ball alike (the
 * paper's assumption).  The view is not: each texel is seen along its own
 * ray, so the photos hold the real perspective.
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/mb-core.h"
#include "core/mb-vec3.h"
#include "stream/mbs.h"
#include "image/mb-image.h"
#include "la/mb-la.h"
#include "brdf/mb-brdf.h"
#include "boot/mb-proj.h"
#include "photo/mb-camera.h"
#include "probe/mb-hdr.h"
#include "sim/mb-sim.h"
#include "brdf/mb-truth.h"


static const char usage[] =
	"mb-synth photos [-VX] -t truth.mbs [-N lights] [-s seed] [-l light_res] "
	"[-e envmap] [-E scale] [-d radius] [-D distance] [-v degrees] [-c distance] "
	"[-S size] [-f focal] [-x sensor] [-W width] [-H height] [-b radius] [-a r0] "
	"[-B brackets] [-k stops] [-g gamma[,g,b]] [-q bits] [-A super] [-n sigma] [-j threads] -o dir";

struct options {
	const char *truth, *dir, *envmap;
	uint64_t seed;
	int nlights, light_res, width, height, brackets, bits, super, threads, hdr, verbose;
	double env_scale, disk_radius, plane_dist, view_deg, cam_dist, size, focal, sensor;
	double ball_radius, ball_r0, stops, noise;
	double gamma[3]; /* the camera's response, per channel R, G, B */
};

/* ---- the scene ---- */

struct scene {
	/* sample */
	int tw, th; /* texels */
	struct mb_truth *texel;
	struct mb_truth_lib *lib; /* the measured tables texels name */
	int truth_res;
	struct mbs_header truth_hdr;
	double sw, sh, mark; /* metres */
	/* ball */
	double ball[3], rb, r0;
	/* camera */
	struct mb_camera cam;
	/* lights */
	int res, n;
	size_t cells;
	double *dirs;        /* 3 cells */
	struct mb_image env; /* scaled to env_factor */
	int have_env;
	double env_factor, env_mean, floor_rad;
	double *centre, *ang; /* disk directions (3 n) and angular radii (n) */
	double *pos;          /* 3 n: lamp positions, metres */
	double disk_rad, disk_edge, disk_nominal;
	float *radiance; /* n x 3 cells: cell means */
	double *irr;     /* 3 n: irradiance on the table */
	/* keys */
	float *key_star, *key_view; /* texels x 3n */
};


/* the radiance arriving from direction d (unit, sample frame) in photo j */
static void
radiance_at(const struct scene *s, int j, const double d[3], double rgb[3])
{
	if (d[2] <= 0) {
		rgb[0] = rgb[1] = rgb[2] = s->floor_rad;
		return;
	}
	if (s->have_env) {
		mb_image_equirect(&s->env, NULL, d, rgb);
		for (int c = 0; c < 3; c++)
			rgb[c] *= s->env_factor;
	} else {
		rgb[0] = rgb[1] = rgb[2] = 0;
	}
	const double *c = s->centre + 3 * j;
	double cs = mb_dot3(c, d);
	if (cs > cos(s->ang[j] + s->disk_edge)) {
		double w = mb_sim_disk_weight(acos(fmax(-1, fmin(1, cs))), s->ang[j], s->disk_edge);
		for (int q = 0; q < 3; q++)
			rgb[q] += w * s->disk_rad;
	}
}

static void
load_truth(struct scene *s, const char *path)
{
	struct mb_sim_sample smp;
	s->truth_res = mb_sim_sample_load(&smp, path, &s->truth_hdr);
	s->tw = smp.width;
	s->th = smp.height;
	s->texel = smp.texel;
	s->lib = smp.lib;
}

static void
setup_camera(struct scene *s, const struct options *o)
{
	double th = o->view_deg * MB_PI / 180, C[3], f[3], r[3], dn[3], up[3] = { 0, 0, 1 };
	double ylo = -s->sh / 2 - s->mark, yhi = s->ball[1] + s->rb;
	double look[3] = { 0, 0.5 * (ylo + yhi), 0 };
	struct mb_camera *c = &s->cam;

	memset(c, 0, sizeof *c);
	mb_camera_intrinsics(c, o->width, o->height, o->focal, o->sensor);
	c->sample[0] = s->sw;
	c->sample[1] = s->sh;
	C[0] = look[0] + o->cam_dist * sin(th);
	C[1] = look[1];
	C[2] = look[2] + o->cam_dist * cos(th);
	for (int k = 0; k < 3; k++)
		f[k] = look[k] - C[k];
	mb_normalize3(f);
	mb_cross3(f, up, r);
	mb_normalize3(r);
	mb_cross3(f, r, dn);
	for (int k = 0; k < 3; k++) {
		c->R[k] = r[k];
		c->R[3 + k] = dn[k];
		c->R[6 + k] = f[k];
	}
	for (int q = 0; q < 3; q++)
		c->t[q] = -(c->R[3 * q] * C[0] + c->R[3 * q + 1] * C[1] + c->R[3 * q + 2] * C[2]);
	mb_camera_update(c);
	/* the corners, the marks and the ball must be in the image */
	for (int k = 0; k < 4; k++) {
		double u = k == 1 || k == 2, v = k >= 2, px[2];
		double X[3] = { (u - 0.5) * s->sw, (v - 0.5) * s->sh, 0 };
		mb_camera_project(c, X, px);
		c->corners[2 * k] = px[0];
		c->corners[2 * k + 1] = px[1];
		double M[3] = { (u - 0.5) * (s->sw + 2 * s->mark),
			(v - 0.5) * (s->sh + 2 * s->mark), 0 };
		if (mb_camera_project(c, M, px) || px[0] < 1 || px[1] < 1 || px[0] > c->width - 1 ||
			px[1] > c->height - 1)
			mb_die("the sample does not fit in a %dx%d image (-f, -c, -S)", c->width,
				c->height);
	}
	c->has_corners = 1;
	/* the ball's image circle: its centre's projection and f tan(asin(rb / dist)) */
	double bc[3], px[2];
	mb_camera_to_cam(c, s->ball, bc);
	for (int k = 0; k < 3; k++)
		bc[k] += c->t[k];
	double dist = sqrt(mb_dot3(bc, bc)), beta = asin(s->rb / dist);
	mb_camera_project_c(c, bc, px);
	c->ball[0] = px[0];
	c->ball[1] = px[1];
	c->ball[2] = c->fx * tan(beta);
	c->has_ball = 1;
	if (px[0] - 1.2 * c->ball[2] < 0 || px[1] - 1.2 * c->ball[2] < 0 ||
		px[0] + 1.2 * c->ball[2] > c->width || px[1] + 1.2 * c->ball[2] > c->height)
		mb_die("the ball does not fit in a %dx%d image (-f, -c, -b)", c->width, c->height);
}

/* Lamp positions: a jittered R2 sequence over a square of the plane whose
 * normal mirrors o* about the sample normal, `dist` from the sample centre;
 * positions lower than 10 degrees above the horizon are skipped. */
static void
setup_lights(struct scene *s, const struct options *o, uint64_t seed)
{
	const double g = 1.32471795724474602596, a1 = 1 / g, a2 = 1 / (g * g);
	double m[3] = { -s->cam.view[0], -s->cam.view[1], s->cam.view[2] }, e1[3], e2[3],
	       z[3] = { 0, 0, 1 };
	double half = 1.2 * o->plane_dist, jit = 0.3 / sqrt((double)o->nlights), u0, v0;
	struct mb_rng rng;
	int got = 0, sup = mb_sim_light_super(o->light_res);
	double *sub = mb_mallocarray(3 * (size_t)sup * sup, sizeof *sub);

	mb_normalize3(m);
	mb_cross3(z, m, e1);
	if (mb_dot3(e1, e1) < 1e-12)
		e1[0] = 1, e1[1] = e1[2] = 0;
	mb_normalize3(e1);
	mb_cross3(m, e1, e2);
	s->n = o->nlights;
	s->res = o->light_res;
	s->cells = (size_t)s->res * s->res;
	s->dirs = mb_mallocarray(3 * s->cells, sizeof *s->dirs);
	mb_light_cells(s->res, s->dirs);
	s->centre = mb_mallocarray(3 * (size_t)s->n, sizeof *s->centre);
	s->pos = mb_mallocarray(3 * (size_t)s->n, sizeof *s->pos);
	s->ang = mb_mallocarray((size_t)s->n, sizeof *s->ang);
	s->disk_edge = 1.0 * MB_PI / 180;
	s->disk_nominal = atan(o->disk_radius / o->plane_dist);
	/* a white Lambertian texel under the lamp at the zenith, at the nominal
	 * distance, reads 1 */
	s->disk_rad = o->disk_radius > 0 ? 1 / (sin(s->disk_nominal) * sin(s->disk_nominal)) : 0;
	mb_rng_seed(&rng, seed);
	u0 = mb_rng_uniform(&rng);
	v0 = mb_rng_uniform(&rng);
	for (long k = 0; got < s->n; k++) {
		double a = u0 + k * a1, b = v0 + k * a2, *p = s->pos + 3 * got,
		       *c = s->centre + 3 * got;
		a = a - floor(a) + jit * (2 * mb_rng_uniform(&rng) - 1);
		b = b - floor(b) + jit * (2 * mb_rng_uniform(&rng) - 1);
		if (a < 0 || a > 1 || b < 0 || b > 1)
			continue;
		a = (2 * a - 1) * half;
		b = (2 * b - 1) * half;
		for (int q = 0; q < 3; q++)
			p[q] = o->plane_dist * m[q] + a * e1[q] + b * e2[q];
		double len = sqrt(mb_dot3(p, p));
		for (int q = 0; q < 3; q++)
			c[q] = p[q] / len;
		if (c[2] < sin(10 * MB_PI / 180))
			continue;
		s->ang[got] = atan(o->disk_radius / len);
		got++;
	}
	/* the truth: cell means of the radiance, by sup x sup sub-directions */
	s->radiance = mb_calloc(3 * s->cells * s->n, sizeof *s->radiance);
	s->irr = mb_calloc(3 * (size_t)s->n, sizeof *s->irr);
	for (int j = 0; j < s->n; j++)
		for (int cj = 0; cj < s->res; cj++)
			for (int ci = 0; ci < s->res; ci++) {
				size_t k = (size_t)cj * s->res + ci;
				double acc[3] = { 0, 0, 0 };
				mb_sim_cell_subdirs(s->res, sup, ci, cj, sub);
				for (int e = 0; e < sup * sup; e++) {
					double rgb[3];
					radiance_at(s, j, sub + 3 * e, rgb);
					for (int q = 0; q < 3; q++)
						acc[q] += rgb[q];
				}
				for (int q = 0; q < 3; q++) {
					double v = acc[q] / ((double)sup * sup);
					s->radiance[3 * s->cells * j + 3 * k + q] = (float)v;
					s->irr[3 * j + q] += s->dirs[3 * k + 2] * v *
						mb_light_footprint(s->res);
				}
			}
	free(sub);
}

static void
setup_env(struct scene *s, const struct options *o)
{
	int r = 32, sup = 8;
	double lum = 0;
	if (!o->envmap) {
		s->floor_rad = 0.01;
		return;
	}
	mb_image_load(o->envmap, &s->env);
	for (size_t k = 0; k < (size_t)s->env.width * s->env.height * s->env.channels; k++)
		if (!isfinite(s->env.pixels[k]) || s->env.pixels[k] < 0)
			mb_die("%s: negative or non-finite radiance", o->envmap);
	s->have_env = 1;
	s->env_factor = 1;
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++)
			for (int b = 0; b < sup; b++)
				for (int a = 0; a < sup; a++) {
					double d[3], rgb[3];
					mb_sc_to_dir((i + (a + 0.5) / sup) / r,
						(j + (b + 0.5) / sup) / r, d);
					mb_image_equirect(&s->env, NULL, d, rgb);
					lum += 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2];
				}
	lum /= (double)r * r * sup * sup;
	if (!(lum > 0))
		mb_die("%s: no light in the upper hemisphere", o->envmap);
	s->env_mean = lum;
	s->env_factor = o->env_scale / lum;
	/* the table around the sample: a dark grey under the room */
	s->floor_rad = 0.05 * o->env_scale;
}

/* ---- keys: each texel's BRDF slice once, then a product with the lights ---- */

#define KB 32 /* texels per block */

struct keys_ctx {
	struct scene *s;
	const float *lm; /* 3 x n x cells: cos L footprint */
};

static void
keys_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct keys_ctx *k = arg;
	struct scene *s = k->s;
	size_t nt = (size_t)s->tw * s->th, t0 = (size_t)block * KB, cells = s->cells;
	size_t cnt = nt - t0 < KB ? nt - t0 : KB;
	int n = s->n;
	double fp = mb_light_footprint(s->res);
	float *rgb = mb_mallocarray(3 * cells, sizeof *rgb);
	float *sl = mb_mallocarray(2 * 3 * KB * cells, sizeof *sl);
	float *prod = mb_mallocarray((size_t)2 * KB * n, sizeof *prod);

	for (size_t q = 0; q < cnt; q++) {
		size_t t = t0 + q;
		int i = (int)(t % s->tw), j = (int)(t / s->tw);
		double P[3] = { ((i + 0.5) / s->tw - 0.5) * s->sw,
			((j + 0.5) / s->th - 0.5) * s->sh, 0 };
		double ov[3];
		struct mb_truth_model b;
		for (int c = 0; c < 3; c++)
			ov[c] = s->cam.centre[c] - P[c];
		mb_normalize3(ov);
		mb_truth_prepare(&b, &s->texel[t], s->lib, s->truth_res);
		for (int pass = 0; pass < 2; pass++) {
			mb_truth_eval_lights(&b, pass ? ov : s->cam.view, cells, s->dirs, fp, rgb);
			for (int c = 0; c < 3; c++) {
				float *dst = sl + (((size_t)pass * 3 + c) * KB + q) * cells;
				for (size_t e = 0; e < cells; e++)
					dst[e] = rgb[3 * e + c];
			}
		}
		mb_truth_model_free(&b);
	}
	for (int pass = 0; pass < 2; pass++) {
		float *out = pass ? s->key_view : s->key_star;
		for (int c = 0; c < 3; c++) {
			mb_sgemm(0, 1, (int)cnt, n, (int)cells, 1,
				sl + ((size_t)pass * 3 + c) * KB * cells, (int)cells,
				k->lm + (size_t)c * n * cells, (int)cells, 0, prod, n);
			for (size_t q = 0; q < cnt; q++)
				for (int l = 0; l < n; l++)
					out[(t0 + q) * 3 * n + 3 * l + c] = prod[q * n + l];
		}
	}
	free(rgb);
	free(sl);
	free(prod);
}

static void
make_keys(struct scene *s, int threads)
{
	size_t nt = (size_t)s->tw * s->th, cells = s->cells;
	int n = s->n;
	double fp = mb_light_footprint(s->res);
	float *lm = mb_mallocarray(3 * (size_t)n * cells, sizeof *lm);
	struct keys_ctx ctx = { s, lm };
	struct mb_blocks job = {
		.nblocks = (int)((nt + KB - 1) / KB), .run = keys_block, .ctx = &ctx
	};

	for (int c = 0; c < 3; c++)
		for (int j = 0; j < n; j++)
			for (size_t q = 0; q < cells; q++)
				lm[((size_t)c * n + j) * cells + q] = (float)(s->dirs[3 * q + 2] *
					s->radiance[3 * cells * j + 3 * q + c] * fp);
	s->key_star = mb_mallocarray(nt * 3 * n, sizeof(float));
	s->key_view = mb_mallocarray(nt * 3 * n, sizeof(float));
	mb_run_blocks(&job, threads);
	for (size_t k = 0; k < nt * 3 * n; k++)
		if (!isfinite(s->key_star[k]) || !isfinite(s->key_view[k]))
			mb_die("texel %zu: key not finite", k / (3 * n));
	free(lm);
}

/* ---- photos ---- */

#define ROWS 8 /* image rows per block */

struct photo_ctx {
	const struct scene *s;
	int j, super;
	float *hdr; /* width x height x 3 */
};

/* the radiance along one camera ray (sample-frame origin C, direction d) */
static void
trace(const struct scene *s, int j, const double C[3], const double d[3], double rgb[3])
{
	double oc[3], b, cc, disc, tb = -1;
	for (int k = 0; k < 3; k++)
		oc[k] = C[k] - s->ball[k];
	b = mb_dot3(oc, d);
	cc = mb_dot3(oc, oc) - s->rb * s->rb;
	disc = b * b - cc;
	if (disc > 0)
		tb = -b - sqrt(disc);
	double tp = d[2] < 0 ? -C[2] / d[2] : -1;
	if (tb > 0 && (tp < 0 || tb < tp)) {
		double P[3], n[3], r[3], dn;
		for (int k = 0; k < 3; k++) {
			P[k] = C[k] + tb * d[k];
			n[k] = (P[k] - s->ball[k]) / s->rb;
		}
		dn = mb_dot3(d, n);
		for (int k = 0; k < 3; k++)
			r[k] = d[k] - 2 * dn * n[k];
		mb_normalize3(r);
		radiance_at(s, j, r, rgb);
		double f = mb_fresnel_schlick(s->r0, fmin(1, -dn));
		for (int k = 0; k < 3; k++)
			rgb[k] *= f;
		return;
	}
	if (tp > 0) {
		double x = C[0] + tp * d[0], y = C[1] + tp * d[1];
		double u = x / s->sw + 0.5, v = y / s->sh + 0.5;
		if (u >= 0 && u < 1 && v >= 0 && v < 1) {
			int i = (int)(u * s->tw), jj = (int)(v * s->th);
			if (i >= s->tw)
				i = s->tw - 1;
			if (jj >= s->th)
				jj = s->th - 1;
			const float *key = s->key_view + ((size_t)jj * s->tw + i) * 3 * s->n +
				3 * j;
			for (int k = 0; k < 3; k++)
				rgb[k] = key[k];
			return;
		}
		/* a corner mark: white, just outside each corner of the sample */
		double ax = fabs(x) - s->sw / 2, ay = fabs(y) - s->sh / 2;
		double alb = ax >= 0 && ax < s->mark && ay >= 0 && ay < s->mark ? 0.8 : 0.05;
		for (int k = 0; k < 3; k++)
			rgb[k] = alb / MB_PI * s->irr[3 * j + k];
		return;
	}
	radiance_at(s, j, d, rgb);
}

static void
photo_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct photo_ctx *p = arg;
	const struct scene *s = p->s;
	const struct mb_camera *c = &s->cam;
	int ss = p->super;
	for (int y = block * ROWS; y < (block + 1) * ROWS && y < c->height; y++)
		for (int x = 0; x < c->width; x++) {
			double acc[3] = { 0, 0, 0 };
			for (int b = 0; b < ss; b++)
				for (int a = 0; a < ss; a++) {
					double px[2] = { x + (a + 0.5) / ss, y + (b + 0.5) / ss },
					       dc[3], d[3], rgb[3];
					mb_camera_ray_c(c, px, dc);
					mb_camera_to_sample(c, dc, d);
					trace(s, p->j, c->centre, d, rgb);
					for (int k = 0; k < 3; k++)
						acc[k] += rgb[k];
				}
			for (int k = 0; k < 3; k++)
				p->hdr[((size_t)y * c->width + x) * 3 + k] = (float)(acc[k] /
					(ss * ss));
		}
}

/* the camera's response in channel c: z / zmax = f(X) = X^(1/gamma_c), X
 * the relative exposure */
static double
response_f(const struct options *o, int c, double x)
{
	return pow(x, 1 / o->gamma[c]);
}

/* response.txt: one curve when the channels share it (as before -g), else
 * one per channel, each true to its full scale (g of the top level 0, not
 * pinned at mid-grey as mb-hdr -c pins what it recovers) */
static void
write_response(const char *path, const struct options *o)
{
	struct mb_response r;
	int bits = o->bits;
	double top = (double)((1 << bits) - 1);
	memset(&r, 0, sizeof r);
	r.bits = bits;
	r.levels = bits >= 8 ? 256 : 1 << bits;
	r.channels = o->gamma[0] == o->gamma[1] && o->gamma[1] == o->gamma[2] ? 1 : 3;
	double sp = (double)(1 << bits) / r.levels;
	for (int c = 0; c < r.channels; c++) {
		if (r.channels > 1)
			snprintf(r.names[c], sizeof r.names[c], "%s", (const char *[]){ "R", "G", "B" }[c]);
		for (int k = 0; k < r.levels; k++) {
			double z = ((k + 0.5) * sp - 0.5) / top;
			r.g[c][k] = o->gamma[c] * log(fmax(z, 0.25 / top));
		}
	}
	mb_response_save(path, &r);
}

static void
write_photos(const struct scene *s, const struct options *o, uint64_t seed, double *t0_out)
{
	const struct mb_camera *c = &s->cam;
	size_t npix = (size_t)c->width * c->height;
	float *hdr = mb_mallocarray(3 * npix, sizeof *hdr),
	      *ldr = mb_mallocarray(3 * npix, sizeof *ldr);
	struct photo_ctx ctx = { s, 0, o->super, hdr };
	struct mb_blocks job = {
		.nblocks = (c->height + ROWS - 1) / ROWS, .run = photo_block, .ctx = &ctx
	};
	double lmax = s->disk_rad + s->floor_rad, top = (double)((1 << o->bits) - 1);
	char name[64], *list = mb_path_join(o->dir, "photos.txt"), *ltmp;
	FILE *lf = mb_atomic_open(list, &ltmp);

	if (s->have_env) {
		double m = 0;
		for (size_t k = 0; k < (size_t)s->env.width * s->env.height * s->env.channels; k++)
			m = fmax(m, s->env.pixels[k]);
		lmax += m * s->env_factor;
	}
	/* the shortest exposure: a power of two seconds that keeps the brightest
	 * radiance in the scene below 90% of full scale */
	double t0 = exp2(floor(log2(0.9 / lmax)));
	*t0_out = t0;
	for (int j = 0; j < s->n; j++) {
		ctx.j = j;
		mb_run_blocks(&job, o->threads);
		if (o->hdr) {
			snprintf(name, sizeof name, "photo-%03d.exr", j);
			char *p = mb_path_join(o->dir, name);
			struct mb_image_writer *w = mb_image_writer_open(p, MB_IMG_EXR, c->width,
				c->height, 3, NULL, &(struct mb_image_opts){ .bits = 32 });
			mb_image_writer_rows(w, hdr, c->height);
			mb_image_writer_close(w);
			free(p);
		}
		for (int e = 0; e < o->brackets; e++) {
			double t = t0 * exp2(o->stops * e);
			struct mb_rng rng;
			mb_rng_seed(&rng,
				mb_sim_splitmix(seed ^ mb_sim_splitmix((uint64_t)j * 64 + e)));
			for (size_t k = 0; k < 3 * npix; k++) {
				double x = hdr[k] * t;
				if (o->noise > 0)
					x *= 1 + o->noise * mb_rng_normal(&rng);
				x = x < 0 ? 0 : x > 1 ? 1 : x;
				ldr[k] = (float)(floor(response_f(o, (int)(k % 3), x) * top + 0.5) / top);
			}
			snprintf(name, sizeof name, "photo-%03d-%d.tif", j, e);
			char *p = mb_path_join(o->dir, name);
			struct mb_image_writer *w = mb_image_writer_open(p, MB_IMG_TIFF, c->width,
				c->height, 3, NULL,
				&(struct mb_image_opts){ .bits = o->bits, .exposure_time = t });
			mb_image_writer_rows(w, ldr, c->height);
			mb_image_writer_close(w);
			free(p);
			fprintf(lf, "%s%s", e ? " " : "", name);
		}
		fprintf(lf, "\n");
		if (o->verbose)
			fprintf(stderr, "%s: photo %d/%d\n", mb_progname(), j + 1, s->n);
	}
	mb_atomic_commit(lf, ltmp, list);
	free(list);
	free(hdr);
	free(ldr);
}

/* ---- the ground-truth streams ---- */

static void
common_keys(struct mbs_header *h, const struct scene *s, const struct options *o)
{
	static const char *const copy[] = { "MATERIAL", "SEED", "TRUTH_RES" };
	mbs_history(h, mb_cmdline());
	for (size_t k = 0; k < sizeof copy / sizeof *copy; k++)
		if (mbs_get(&s->truth_hdr, copy[k]))
			mbs_set(h, copy[k], "%s", mbs_get(&s->truth_hdr, copy[k]));
	mb_sim_light_header(
		h, s->n, s->res, s->cam.view, s->disk_nominal, s->disk_edge, s->disk_rad);
	mbs_set(h, "LAMP_RADIUS", "%.9g", o->disk_radius);
	mbs_set(h, "LAMP_PLANE", "%.9g", o->plane_dist);
	if (o->envmap) {
		mbs_set(h, "ENVMAP", "%s", o->envmap);
		mbs_set(h, "ENV_SCALE", "%.9g", o->env_scale);
		mbs_set(h, "ENV_MEAN", "%.9g", s->env_mean);
	}
	mbs_nest(h, o->truth, &s->truth_hdr);
}

struct lights_fill {
	const struct scene *s;
	const struct mbs_field *radiance, *centre, *lamp;
};

static void
lights_fill(void *ctx, size_t j, unsigned char *rec)
{
	const struct lights_fill *f = ctx;
	mbs_put_f32(f->radiance, rec, f->s->radiance + 3 * f->s->cells * j);
	mbs_put_f64(f->centre, rec, f->s->centre + 3 * j);
	mbs_put_f64(f->lamp, rec, f->s->pos + 3 * j);
}

static void
write_lights(const struct scene *s, const struct options *o)
{
	struct mbs_header h;
	char *path = mb_path_join(o->dir, "lights.mbs");
	mbs_header_init(&h);
	common_keys(&h, s, o);
	h.count = s->n;
	mbs_add_field(&h, "radiance", MBS_F32, 3 * s->cells);
	mbs_add_field(&h, "centre", MBS_F32, 3);
	mbs_add_field(&h, "lamp", MBS_F32, 3);
	struct lights_fill f = { s, mbs_need_field(&h, "radiance", 0, path),
		mbs_need_field(&h, "centre", 0, path), mbs_need_field(&h, "lamp", 0, path) };
	mb_sim_write_records(path, &h, lights_fill, &f);
	free(path);
	mbs_header_free(&h);
}

struct keys_fill {
	const struct mbs_field *key;
	const float *keys;
};

static void
keys_fill(void *ctx, size_t t, unsigned char *rec)
{
	const struct keys_fill *f = ctx;
	mbs_put_f32(f->key, rec, f->keys + t * f->key->count);
}

static void
write_keys(const struct scene *s, const struct options *o, const char *name, const float *keys,
	const char *what)
{
	struct mbs_header h;
	char *path = mb_path_join(o->dir, name);
	size_t n3 = 3 * (size_t)s->n;
	mbs_header_init(&h);
	common_keys(&h, s, o);
	mbs_set(&h, "KEY_VIEW", "%s", what);
	mbs_set(&h, "NOISE", "0");
	h.width = s->tw;
	h.height = s->th;
	h.count = (int64_t)s->tw * s->th;
	mbs_add_field(&h, "key", MBS_F32, n3);
	struct keys_fill f = { mbs_need_field(&h, "key", n3, path), keys };
	mb_sim_write_records(path, &h, keys_fill, &f);
	free(path);
	mbs_header_free(&h);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;

	argv[0] = (char *)"mb-synth photos"; /* messages and history name the mode */
	mb_init(argc, argv, usage);
	*o = (struct options){ .seed = 1,
		.nlights = 40,
		.light_res = 32,
		.env_scale = 0.25,
		.disk_radius = 0.5,
		.plane_dist = 1.5,
		.view_deg = 45,
		.cam_dist = 2.0,
		.size = 0.2,
		.focal = 100,
		.sensor = 22.5,
		.width = 1024,
		.height = 683,
		.ball_radius = 0.04,
		.ball_r0 = 0.6,
		.brackets = 3,
		.stops = 2,
		.bits = 8,
		.gamma = { 2.2, 2.2, 2.2 },
		.super = 3,
		.threads = 2 };
	while ((c = getopt(argc, argv, "VXt:N:s:l:e:E:d:D:v:c:S:f:x:W:H:b:a:B:k:g:q:A:n:j:o:")) !=
		-1) {
		switch (c) {
		case 'V': o->verbose = 1; break;
		case 'X': o->hdr = 1; break;
		case 't': o->truth = optarg; break;
		case 'N': o->nlights = (int)mb_opt_int(optarg, 1, 10000, "-N"); break;
		case 's': o->seed = (uint64_t)mb_opt_int(optarg, 0, INT64_MAX, "-s"); break;
		case 'l': o->light_res = (int)mb_opt_int(optarg, 1, MB_LIGHT_RES_MAX, "-l"); break;
		case 'e': o->envmap = optarg; break;
		case 'E': o->env_scale = mb_opt_real(optarg, 0, 1e6, "-E"); break;
		case 'd': o->disk_radius = mb_opt_real(optarg, 0, 10, "-d"); break;
		case 'D': o->plane_dist = mb_opt_real(optarg, 0.1, 100, "-D"); break;
		case 'v': o->view_deg = mb_opt_real(optarg, 0, 80, "-v"); break;
		case 'c': o->cam_dist = mb_opt_real(optarg, 0.1, 100, "-c"); break;
		case 'S': o->size = mb_opt_real(optarg, 1e-3, 10, "-S"); break;
		case 'f': o->focal = mb_opt_real(optarg, 1, 10000, "-f"); break;
		case 'x': o->sensor = mb_opt_real(optarg, 1, 1000, "-x"); break;
		case 'W': o->width = (int)mb_opt_int(optarg, 16, 16384, "-W"); break;
		case 'H': o->height = (int)mb_opt_int(optarg, 16, 16384, "-H"); break;
		case 'b': o->ball_radius = mb_opt_real(optarg, 1e-3, 10, "-b"); break;
		case 'a': o->ball_r0 = mb_opt_real(optarg, 0.01, 1, "-a"); break;
		case 'B': o->brackets = (int)mb_opt_int(optarg, 1, 16, "-B"); break;
		case 'k': o->stops = mb_opt_real(optarg, 0.25, 8, "-k"); break;
		case 'g': {
			int ng = mb_opt_reals(optarg, o->gamma, 3, 0.25, 4, "-g");
			if (ng == 2)
				mb_usage_error("-g: one gamma or three (R,G,B)");
			if (ng == 1)
				o->gamma[1] = o->gamma[2] = o->gamma[0];
			break;
		}
		case 'q': o->bits = (int)mb_opt_int(optarg, 8, 16, "-q"); break;
		case 'A': o->super = (int)mb_opt_int(optarg, 1, 16, "-A"); break;
		case 'n': o->noise = mb_opt_real(optarg, 0, 1, "-n"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'o': o->dir = optarg; break;
		default: mb_usage();
		}
	}
	mb_no_operands(argc, argv);
	if (!o->truth)
		mb_usage_error("no truth (-t truth.mbs)");
	if (!o->dir)
		mb_usage_error("no output directory (-o)");
	if (o->bits != 8 && o->bits != 16)
		mb_usage_error("-q: bits must be 8 or 16");
}

int
mb_synth_photos(int argc, char **argv)
{
	struct options o;
	struct scene s;
	double t0;

	parse_options(argc, argv, &o);
	mb_blas_threads(1);

	memset(&s, 0, sizeof s);
	load_truth(&s, o.truth);
	s.sw = o.size;
	s.sh = o.size * s.th / s.tw;
	s.mark = 0.04 * fmin(s.sw, s.sh);
	s.rb = o.ball_radius;
	s.r0 = o.ball_r0;
	s.ball[0] = 0;
	s.ball[1] = s.sh / 2 + s.mark + 0.02 + s.rb;
	s.ball[2] = s.rb;
	setup_camera(&s, &o);
	mb_path_mkdir(o.dir);
	uint64_t seed = mb_sim_splitmix(o.seed ^ 0x70686f746f73ULL);
	setup_env(&s, &o);
	setup_lights(&s, &o, mb_sim_splitmix(seed + 1));
	make_keys(&s, o.threads);
	write_lights(&s, &o);
	write_keys(&s, &o, "keys.mbs", s.key_star, "constant");
	write_keys(&s, &o, "keys-view.mbs", s.key_view, "texel");
	write_photos(&s, &o, mb_sim_splitmix(seed + 2), &t0);
	char *rp = mb_path_join(o.dir, "response.txt");
	write_response(rp, &o);
	free(rp);
	char *cp = mb_path_join(o.dir, "camera.txt");
	mb_camera_save(cp, &s.cam, "the true camera of mb-synth photos");
	free(cp);
	if (o.verbose)
		fprintf(stderr,
			"%s: %d photos of %dx%d, %d brackets from %g s, o* %.6f,%.6f,%.6f\n",
			mb_progname(), s.n, o.width, o.height, o.brackets, t0, s.cam.view[0],
			s.cam.view[1], s.cam.view[2]);
	free(s.texel);
	mb_truth_lib_free(s.lib);
	free(s.dirs);
	free(s.centre);
	free(s.pos);
	free(s.ang);
	free(s.radiance);
	free(s.irr);
	free(s.key_star);
	free(s.key_view);
	if (s.have_env)
		mb_image_free(&s.env);
	mbs_header_free(&s.truth_hdr);
	return 0;
}
