/*
 * mb-synth - a virtual material and a virtual key-measurement rig: the
 * ground-truth SVBRDF, M representatives drawn from it, N disk-light (plus
 * environment) lighting configurations seen from o*, and the key images of
 * eq. 2 under them (paper sec. 3.1, 4.2, 5.1).
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "mb.h"
#include "sim/mb-sim.h"
#include "brdf/mb-truth.h"


static const char usage[] =
	"mb-synth [-V] [-m material] [-s seed] [-W width] [-H height] [-M reps] "
	"[-N lights] [-r ndf_res] [-T truth_res] [-l light_res] [-d radius] "
	"[-e envmap] [-E scale] [-v degrees] [-n sigma] [-j threads] "
	"[-w outputs] -o dir | -m list";

enum { OUT_TRUTH, OUT_REPS, OUT_LIGHTS, OUT_KEYS, NOUT };
static const char *const out_names[NOUT] = { "truth", "reps", "lights", "keys" };

struct options {
	const char *material, *dir, *envmap;
	uint64_t seed;
	int width, height, reps, nlights, ndf_res, truth_res, light_res, threads;
	double disk_radius, env_scale, view_deg, noise;
	int want[NOUT];
	int verbose;
};

/* ---- coordinate noise: a pure function of (seed, position) ---- */

static uint64_t
mix64(uint64_t z)
{
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

static uint64_t
hash3(uint64_t seed, int64_t a, int64_t b)
{
	uint64_t h = mix64(seed + 0x9e3779b97f4a7c15ULL);
	h = mix64(h ^ ((uint64_t)a * 0xd6e8feb86659fd93ULL));
	return mix64(h ^ ((uint64_t)b * 0xa0761d6478bd642fULL));
}

static double
hash01(uint64_t seed, int64_t a, int64_t b)
{
	return (double)(hash3(seed, a, b) >> 11) * 0x1.0p-53;
}

static double
fade(double t)
{
	return t * t * t * (t * (6 * t - 15) + 10);
}

/* lattice value noise in [0, 1], C2 between lattice points */
static double
value_noise(uint64_t seed, double x, double y)
{
	double fx = floor(x), fy = floor(y), tx = fade(x - fx), ty = fade(y - fy);
	int64_t ix = (int64_t)fx, iy = (int64_t)fy;
	double a = hash01(seed, ix, iy), b = hash01(seed, ix + 1, iy);
	double c = hash01(seed, ix, iy + 1), d = hash01(seed, ix + 1, iy + 1);
	return (1 - ty) * ((1 - tx) * a + tx * b) + ty * ((1 - tx) * c + tx * d);
}

/* a few octaves, rescaled so that the result spreads over most of [0, 1] */
static double
fbm(uint64_t seed, double x, double y, int octaves)
{
	double sum = 0, amp = 1, norm = 0;
	for (int o = 0; o < octaves; o++) {
		sum += amp * value_noise(seed + (uint64_t)o * 7919, x, y);
		norm += amp;
		amp *= 0.5;
		x *= 2.03;
		y *= 2.03;
	}
	double v = (sum / norm - 0.5) * 2.2 + 0.5;
	return v < 0 ? 0 : v > 1 ? 1 : v;
}

/* Voronoi regions of jittered lattice points: the id of the nearest one */
static uint64_t
voronoi(uint64_t seed, double x, double y)
{
	int64_t ix = (int64_t)floor(x), iy = (int64_t)floor(y);
	double best = HUGE_VAL;
	uint64_t id = 0;
	for (int dy = -1; dy <= 1; dy++)
		for (int dx = -1; dx <= 1; dx++) {
			int64_t cx = ix + dx, cy = iy + dy;
			double px = cx + 0.1 + 0.8 * hash01(seed, cx, cy);
			double py = cy + 0.1 + 0.8 * hash01(seed + 1, cx, cy);
			double d = (px - x) * (px - x) + (py - y) * (py - y);
			if (d < best) {
				best = d;
				id = hash3(seed + 2, cx, cy);
			}
		}
	return id;
}

static double
lerp(double a, double b, double t)
{
	return a + (b - a) * t;
}
static double
loglerp(double a, double b, double t)
{
	return exp(lerp(log(a), log(b), t));
}

/* a saturated-ish colour on a hue circle, components in [lo, hi] */
static void
hue_colour(double hue, double lo, double hi, double rgb[3])
{
	for (int c = 0; c < 3; c++) {
		double v = 0.5 + 0.5 * cos(2 * MB_PI * (hue - c / 3.0));
		rgb[c] = lo + (hi - lo) * v;
	}
}

static void
set_rgb(float dst[3], double r, double g, double b)
{
	dst[0] = (float)r;
	dst[1] = (float)g;
	dst[2] = (float)b;
}

static void
set_ggx(struct mb_ndf_param *p, double ax, double ay, double angle)
{
	memset(p, 0, sizeof *p);
	p->kind = MB_NDF_GGX;
	p->ax = ax;
	p->ay = ay;
	p->angle = remainder(angle, 2 * MB_PI);
}

/* the tangent of a brushed disk: circles about (cx, cy) drifting into a spiral */
static double
swirl_angle(double x, double y, double cx, double cy, double spiral)
{
	double dx = x - cx, dy = y - cy, r = sqrt(dx * dx + dy * dy);
	return atan2(dy, dx) + MB_PI / 2 + spiral * r;
}

/* ---- the materials: (x, y) in [0, 1] along the longer side ---- */

typedef void material_fn(uint64_t seed, double x, double y, struct mb_truth *t);

static void
mat_default(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double n1 = fbm(seed + 11, 3 * x, 3 * y, 4), n2 = fbm(seed + 12, 2 * x, 2 * y, 3);
	double n3 = fbm(seed + 13, 5 * x, 5 * y, 3), ne = fbm(seed + 14, 1.5 * x, 1.5 * y, 2);
	double warp = 0.15 * (value_noise(seed + 15, 6 * x, 6 * y) - 0.5);
	uint64_t id = voronoi(seed + 16, 3.5 * x + warp, 3.5 * y - warp);
	int cls = (int)(id % 4);
	double col[3];

	/* a diagonal band of near-mirror lacquer with sharp edges across all regions */
	if (fabs(x - 0.8 * y - 0.1 + 0.05 * sin(9 * y)) < 0.045)
		cls = 1;
	t->eta = (float)(1.3 + 0.5 * ne);
	t->ndf.tilt = 0;
	switch (cls) {
	case 0: /* brushed metal whose grain swirls about one centre */
		set_ggx(&t->ndf, lerp(0.03, 0.06, n1), lerp(0.2, 0.4, n2),
			swirl_angle(x, y, 0.42, 0.55, 5.0) + 0.6 * (n3 - 0.5));
		set_rgb(t->rho_d, 0.02, 0.018, 0.015);
		set_rgb(t->c_s, 0.85, lerp(0.55, 0.75, n2), lerp(0.3, 0.5, n1));
		t->material = 0;
		break;
	case 1: /* near-mirror lacquer over a paint whose hue drifts */
		set_ggx(&t->ndf, lerp(0.01, 0.03, n1), lerp(0.01, 0.03, n1), 0);
		hue_colour(n3, 0.05, 0.6, col);
		set_rgb(t->rho_d, col[0] / MB_PI, col[1] / MB_PI, col[2] / MB_PI);
		set_rgb(t->c_s, 0.45, 0.45, 0.45);
		t->material = 1;
		break;
	case 2: /* a continuous two-parameter family: roughness and albedo */
		memset(&t->ndf, 0, sizeof t->ndf);
		t->ndf.kind = MB_NDF_BECKMANN;
		t->ndf.ax = t->ndf.ay = loglerp(0.06, 0.5, n1);
		set_rgb(t->rho_d, lerp(0.1, 0.75, n2) / MB_PI, lerp(0.35, 0.45, n1) / MB_PI,
			lerp(0.7, 0.15, n2) / MB_PI);
		set_rgb(t->c_s, lerp(0.5, 0.15, n1), lerp(0.5, 0.15, n1), lerp(0.5, 0.15, n1));
		t->material = 2;
		break;
	default: { /* a smooth blend from glossy paint to brushed metal */
		double m = n2;
		set_ggx(&t->ndf, lerp(0.03, 0.05, m), lerp(0.03, 0.35, m),
			swirl_angle(x, y, 0.42, 0.55, 5.0));
		hue_colour(0.6 + 0.3 * n3, 0.05, 0.5, col);
		set_rgb(t->rho_d, lerp(col[0] / MB_PI, 0.02, m), lerp(col[1] / MB_PI, 0.018, m),
			lerp(col[2] / MB_PI, 0.015, m));
		set_rgb(t->c_s, lerp(0.4, 0.85, m), lerp(0.4, 0.65, m), lerp(0.4, 0.4, m));
		t->material = m < 0.5 ? 3 : 0;
		break;
	}
	}
}

static void
mat_swirl(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double n = fbm(seed + 21, 4 * x, 4 * y, 3);
	set_ggx(&t->ndf, lerp(0.025, 0.04, n), 0.3, swirl_angle(x, y, 0.5, 0.5, 2.5));
	set_rgb(t->rho_d, 0.03, 0.03, 0.03);
	set_rgb(t->c_s, 0.85, 0.83, 0.8);
	t->eta = (float)(1.6 + 0.1 * n);
	t->material = 0;
}

static void
mat_paper(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double blob = fbm(seed + 31, 4 * x, 4 * y, 4);
	double gx = x * 10 - floor(x * 10) - 0.5, gy = y * 10 - floor(y * 10) - 0.5;
	double sy = y * 5 + 0.3 * value_noise(seed + 32, 2 * x, 0);

	memset(&t->ndf, 0, sizeof t->ndf);
	t->eta = 1.5f;
	if (sy - floor(sy) < 0.22) { /* glossy blue ink stripes */
		set_ggx(&t->ndf, 0.04, 0.04, 0);
		set_rgb(t->rho_d, 0.05 / MB_PI, 0.1 / MB_PI, 0.5 / MB_PI);
		set_rgb(t->c_s, 0.4, 0.4, 0.4);
		t->material = 1;
	} else if (blob > 0.65) { /* red ink */
		set_ggx(&t->ndf, 0.07, 0.07, 0);
		set_rgb(t->rho_d, 0.7 / MB_PI, 0.08 / MB_PI, 0.06 / MB_PI);
		set_rgb(t->c_s, 0.3, 0.3, 0.3);
		t->material = 2;
	} else if (gx * gx + gy * gy < 0.09) { /* gold foil dots */
		set_ggx(&t->ndf, 0.015, 0.02, 0.3);
		set_rgb(t->rho_d, 0.02, 0.015, 0.005);
		set_rgb(t->c_s, 0.9, 0.7, 0.3);
		t->eta = 1.8f;
		t->material = 3;
	} else { /* the paper */
		t->ndf.kind = MB_NDF_BECKMANN;
		t->ndf.ax = t->ndf.ay = 0.35;
		set_rgb(t->rho_d, 0.85 / MB_PI, 0.83 / MB_PI, 0.78 / MB_PI);
		set_rgb(t->c_s, 0.08, 0.08, 0.08);
		t->material = 0;
	}
}

static void
mat_satin(uint64_t seed, double x, double y, struct mb_truth *t)
{
	/* a five-harness satin: the weft shows where (2 i - j) mod 5 == 0 */
	int64_t i = (int64_t)floor(x * 20), j = (int64_t)floor(y * 20);
	int weft = ((2 * i - j) % 5 + 5) % 5 == 0;
	double n = fbm(seed + 41, 3 * x, 3 * y, 3);

	memset(&t->ndf, 0, sizeof t->ndf);
	t->ndf.kind = MB_NDF_SATIN;
	t->ndf.ax = 0.12;
	t->ndf.ay = 0.35;
	t->ndf.tilt = 25 * MB_PI / 180;
	t->ndf.angle = weft ? MB_PI / 2 : 0;
	set_rgb(t->rho_d, lerp(0.45, 0.6, n) / MB_PI, 0.08 / MB_PI, lerp(0.2, 0.1, n) / MB_PI);
	set_rgb(t->c_s, 0.6, 0.45, 0.5);
	t->eta = 1.5f;
	t->material = weft;
}

static void
mat_smooth(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double r = fbm(seed + 51, 2.5 * x, 2.5 * y, 4), h = fbm(seed + 52, 1.5 * x, 1.5 * y, 3);
	double col[3];
	set_ggx(&t->ndf, loglerp(0.6, 0.03, r), loglerp(0.6, 0.03, r), 0);
	hue_colour(h, 0.1, 0.7, col);
	set_rgb(t->rho_d, col[0] / MB_PI, col[1] / MB_PI, col[2] / MB_PI);
	set_rgb(t->c_s, 0.4, 0.4, 0.4);
	t->eta = 1.5f;
	t->material = 0;
}

static void
mat_lambert(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double a = fbm(seed + 61, 3 * x, 3 * y, 3);
	set_ggx(&t->ndf, 0.5, 0.5, 0);
	set_rgb(t->rho_d, lerp(0.2, 0.8, a) / MB_PI, 0.5 / MB_PI, lerp(0.8, 0.2, a) / MB_PI);
	set_rgb(t->c_s, 0, 0, 0);
	t->eta = 1.5f;
	t->material = 0;
}

/*
 * Materials with a spatially varying frame (paper sec. 3.4, 5.2, Fig. 12):
 * their analytic BRDF is given in the texel's local frame and the frame
 * varies, so a few representatives cover them only once enlarged
 * (mb-enlarge).  Their representatives are written in the local frame (see
 * write_reps): lobe angle 0, normal +z.
 */

/* a brushed pan (Fig. 1a): anisotropic metal, the grain swirling about the
 * centre; the tangent is the only thing that varies fast */
static void
mat_brushed(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double n = fbm(seed + 71, 3 * x, 3 * y, 3), m = fbm(seed + 72, 2 * x, 2 * y, 2);
	set_ggx(&t->ndf, lerp(0.03, 0.05, n), lerp(0.22, 0.32, m),
		swirl_angle(x, y, 0.5, 0.5, 4.0));
	set_rgb(t->rho_d, 0.02, 0.02, 0.018);
	set_rgb(t->c_s, lerp(0.75, 0.85, m), lerp(0.72, 0.8, m), lerp(0.65, 0.75, n));
	t->eta = 1.7f;
	t->material = 0;
}

/* the height field of `bumpy`, in units of the longer side */
static double
bump_height(uint64_t seed, double x, double y)
{
	return 0.04 * value_noise(seed + 81, 7 * x, 7 * y) +
		0.014 * value_noise(seed + 82, 17 * x, 17 * y);
}

/* wrinkled glossy paper (Fig. 12b): two isotropic glossy finishes over a
 * bumpy height field whose normals tilt up to about 40 degrees */
static void
mat_bumpy(uint64_t seed, double x, double y, struct mb_truth *t)
{
	const double e = 1e-4;
	double hx = (bump_height(seed, x + e, y) - bump_height(seed, x - e, y)) / (2 * e);
	double hy = (bump_height(seed, x, y + e) - bump_height(seed, x, y - e)) / (2 * e);
	double nrm[3] = { -hx, -hy, 1 }, a = fbm(seed + 83, 2 * x, 2 * y, 3);
	int ink = fbm(seed + 84, 3 * x, 3 * y, 3) > 0.6;

	set_ggx(&t->ndf, ink ? 0.06 : lerp(0.1, 0.16, a), ink ? 0.06 : lerp(0.1, 0.16, a), 0);
	if (ink)
		set_rgb(t->rho_d, 0.05 / MB_PI, 0.08 / MB_PI, 0.4 / MB_PI);
	else
		set_rgb(t->rho_d, lerp(0.6, 0.8, a) / MB_PI, lerp(0.6, 0.78, a) / MB_PI,
			0.7 / MB_PI);
	set_rgb(t->c_s, ink ? 0.5 : 0.3, ink ? 0.5 : 0.3, ink ? 0.5 : 0.3);
	t->eta = 1.5f;
	t->material = ink;
	mb_truth_set_normal(t, nrm);
}

static const struct material {
	const char *name;
	material_fn *fn;
	const char *what;
} materials[] = {
	{ "default", mat_default,
		"near-mirror lacquer, swirling brushed metal, a continuous "
		"roughness/albedo family and a blend, in Voronoi regions" },
	{ "swirl", mat_swirl, "one anisotropic brushed metal whose grain swirls (a pan)" },
	{ "paper", mat_paper, "glossy paper: paper, two inks and gold foil, sharp edges" },
	{ "satin", mat_satin, "two-lobe satin NDF woven in two orientations" },
	{ "smooth", mat_smooth, "isotropic, roughness and albedo varying continuously" },
	{ "lambert", mat_lambert, "pure diffuse, albedo varying continuously (for tests)" },
	{ "brushed", mat_brushed, "brushed pan: anisotropic metal, tangent swirling (enlarge -t)" },
	{ "bumpy", mat_bumpy, "wrinkled glossy paper: normals of a height field (enlarge -n)" },
};
#define NMATERIALS (sizeof materials / sizeof materials[0])

/* representatives of these are written in the texel's local frame */
static int
local_reps(const struct material *m)
{
	return m->fn == mat_brushed || m->fn == mat_bumpy;
}

static const struct material *
find_material(const char *name)
{
	for (size_t k = 0; k < NMATERIALS; k++)
		if (strcmp(materials[k].name, name) == 0)
			return &materials[k];
	return NULL;
}

/* ---- the virtual sample ---- */

struct sample {
	int width, height;
	struct mb_truth *texel; /* width * height, values as stored (f32) */
};

static void
make_sample(struct sample *s, const struct material *m, uint64_t seed, int width, int height)
{
	struct mbs_header h;
	struct mb_truth_fields f;
	unsigned char *rec;
	double scale = 1.0 / (width > height ? width : height);

	/* round every texel through its record, so that what the keys see is
	 * exactly what truth.mbs holds */
	mbs_header_init(&h);
	mb_truth_add_fields(&h);
	mb_truth_find_fields(&f, &h, "truth");
	rec = mb_calloc(1, h.record_size);
	s->width = width;
	s->height = height;
	s->texel = mb_mallocarray((size_t)width * height, sizeof *s->texel);
	for (int y = 0; y < height; y++)
		for (int x = 0; x < width; x++) {
			struct mb_truth t;
			const char *err;
			memset(&t, 0, sizeof t);
			m->fn(seed, (x + 0.5) * scale, (y + 0.5) * scale, &t);
			mb_truth_put(&t, &f, rec);
			if ((err = mb_truth_get(&s->texel[(size_t)y * width + x], &f, rec)))
				mb_die("material %s: texel %d,%d: %s", m->name, x, y, err);
		}
	free(rec);
	mbs_header_free(&h);
}

/* ---- lights ---- */

struct lights {
	int res, n;      /* LIGHT_RES, N */
	size_t cells;    /* res^2 */
	double view[3];  /* o* */
	double *dirs;    /* 3 cells: cell centres */
	double *centre;  /* 3 n: disk centres */
	float *radiance; /* n x 3 cells */
	double radius, edge, disk_radiance, env_scale, env_mean;
};

/* supersamples per light cell side: about 0.7 degrees apart at any LIGHT_RES */
static int
light_super(int res)
{
	int s = (8 * 32 + res - 1) / res;
	return s < 4 ? 4 : s > 32 ? 32 : s;
}

static void
cell_subdirs(int res, int s, int i, int j, double *d)
{
	for (int b = 0; b < s; b++)
		for (int a = 0; a < s; a++)
			mb_sc_to_dir((i + (a + 0.5) / s) / res, (j + (b + 0.5) / s) / res,
				d + 3 * (b * s + a));
}


/* the environment averaged over each light cell, scaled to a mean luminance
 * of env_scale over the hemisphere */
static double *
env_cells(const char *path, int res, double scale, double *mean_out)
{
	struct mb_image img;
	int s = light_super(res);
	size_t cells = (size_t)res * res;
	double *env = mb_calloc(3 * cells, sizeof *env),
	       *sub = mb_mallocarray(3 * (size_t)s * s, sizeof *sub);
	double lum = 0;

	mb_image_load(path, &img);
	for (size_t k = 0; k < (size_t)img.width * img.height * img.channels; k++)
		if (!isfinite(img.pixels[k]) || img.pixels[k] < 0)
			mb_die("%s: negative or non-finite radiance", path);
	for (int j = 0; j < res; j++)
		for (int i = 0; i < res; i++) {
			double *e = env + 3 * ((size_t)j * res + i);
			cell_subdirs(res, s, i, j, sub);
			for (int q = 0; q < s * s; q++) {
				double rgb[3];
				mb_image_equirect(&img, NULL, sub + 3 * q, rgb);
				for (int c = 0; c < 3; c++)
					e[c] += rgb[c];
			}
			for (int c = 0; c < 3; c++)
				e[c] /= (double)s * s;
			lum += 0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2];
		}
	lum /= (double)cells;
	if (!(lum > 0))
		mb_die("%s: no light in the upper hemisphere", path);
	for (size_t k = 0; k < 3 * cells; k++)
		env[k] *= scale / lum;
	*mean_out = lum;
	mb_image_free(&img);
	free(sub);
	return env;
}

/*
 * Disk centres, the way a person would wave a lamp so that highlights show
 * everywhere: half vectors h spread evenly (a jittered R2 low-discrepancy
 * sequence over the Shirley-Chiu square, i.e. even in solid angle), each
 * giving the light i = 2 (o.h) h - o that mirrors o* about h; lights lower
 * than 10 degrees above the horizon are skipped.
 */
static void
disk_centres(struct lights *L, uint64_t seed)
{
	struct mb_rng rng;
	const double g = 1.32471795724474602596, a1 = 1 / g, a2 = 1 / (g * g);
	double u0, v0, jit = 0.3 / sqrt((double)L->n);
	int got = 0;

	mb_rng_seed(&rng, seed);
	u0 = mb_rng_uniform(&rng);
	v0 = mb_rng_uniform(&rng);
	for (long k = 0; got < L->n; k++) {
		double u = u0 + k * a1, v = v0 + k * a2, h[3], oh, *c = L->centre + 3 * got;
		u = u - floor(u) + jit * (2 * mb_rng_uniform(&rng) - 1);
		v = v - floor(v) + jit * (2 * mb_rng_uniform(&rng) - 1);
		if (u < 0 || u > 1 || v < 0 || v > 1)
			continue;
		mb_sc_to_dir(u, v, h);
		oh = L->view[0] * h[0] + L->view[1] * h[1] + L->view[2] * h[2];
		for (int q = 0; q < 3; q++)
			c[q] = 2 * oh * h[q] - L->view[q];
		double len = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
		if (oh <= 0 || len == 0 || c[2] / len < sin(10 * MB_PI / 180))
			continue;
		for (int q = 0; q < 3; q++)
			c[q] /= len;
		got++;
	}
}

/* 1 inside the disk, 0 outside, a smoothstep of full width `edge` between */
static double
disk_weight(double angle, double radius, double edge)
{
	double t = (angle - (radius - edge / 2)) / edge;
	if (t <= 0)
		return 1;
	if (t >= 1)
		return 0;
	return 1 - t * t * (3 - 2 * t);
}

static void
make_lights(struct lights *L, const struct options *o, uint64_t seed)
{
	int r = o->light_res, s = light_super(r);
	double *env = NULL, *sub = mb_mallocarray(3 * (size_t)s * s, sizeof *sub);
	double th = o->view_deg * MB_PI / 180;
	double cell_size = 2.9 / r; /* a cell's widest extent, radians */

	memset(L, 0, sizeof *L);
	L->res = r;
	L->n = o->nlights;
	L->cells = (size_t)r * r;
	L->view[0] = sin(th);
	L->view[1] = 0;
	L->view[2] = cos(th);
	L->radius = o->disk_radius;
	L->edge = 1.5 * MB_PI / 180;
	/* a white Lambertian texel under the whole disk at the zenith reads 1 */
	L->disk_radiance = L->radius > 0
		? 1 / (sin(fmin(L->radius, MB_PI / 2)) * sin(fmin(L->radius, MB_PI / 2)))
		: 0;
	L->env_scale = o->envmap ? o->env_scale : 0;
	L->dirs = mb_mallocarray(3 * L->cells, sizeof *L->dirs);
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++)
			mb_sc_to_dir(
				(i + 0.5) / r, (j + 0.5) / r, L->dirs + 3 * ((size_t)j * r + i));
	if (o->envmap)
		env = env_cells(o->envmap, r, o->env_scale, &L->env_mean);
	L->centre = mb_mallocarray(3 * (size_t)L->n, sizeof *L->centre);
	disk_centres(L, seed);
	L->radiance = mb_calloc(3 * L->cells * L->n, sizeof *L->radiance);
	for (int l = 0; l < L->n; l++) {
		const double *c = L->centre + 3 * l;
		float *rad = L->radiance + 3 * L->cells * l;
		for (int j = 0; j < r; j++)
			for (int i = 0; i < r; i++) {
				size_t k = (size_t)j * r + i;
				const double *d = L->dirs + 3 * k;
				double w = 0,
				       ang = acos(fmax(-1,
					       fmin(1, c[0] * d[0] + c[1] * d[1] + c[2] * d[2])));
				if (L->radius > 0) {
					if (ang + cell_size < L->radius - L->edge / 2)
						w = 1;
					else if (ang - cell_size < L->radius + L->edge / 2) {
						cell_subdirs(r, s, i, j, sub);
						for (int q = 0; q < s * s; q++) {
							const double *e = sub + 3 * q;
							double a = acos(fmax(-1,
								fmin(1,
									c[0] * e[0] + c[1] * e[1] +
										c[2] * e[2])));
							w += disk_weight(a, L->radius, L->edge);
						}
						w /= (double)s * s;
					}
				}
				for (int ch = 0; ch < 3; ch++)
					rad[3 * k + ch] = (float)(w * L->disk_radiance +
						(env ? env[3 * k + ch] : 0));
			}
	}
	free(env);
	free(sub);
}

/* ---- keys ---- */

#define KEY_BLOCK 64 /* texels per block: the batch of one sgemm */
#define KEY_BATCH 64 /* blocks computed between two writes */

struct keys_ctx {
	const struct sample *s;
	const struct lights *L;
	int truth_res;
	double noise;
	uint64_t noise_seed;
	float *light_matrix; /* 3 channels x N x cells: cos * L * 2pi/r^2 */
	size_t first;        /* first texel of the batch */
	size_t count;        /* texels in the batch */
	float *out;          /* count x 3N */
};

struct keys_scratch {
	float *rgb;   /* 3 cells */
	float *slice; /* 3 channels x KEY_BLOCK x cells */
	float *prod;  /* KEY_BLOCK x N */
};

static void *
keys_scratch_new(void *arg)
{
	struct keys_ctx *k = arg;
	struct keys_scratch *s = mb_malloc(sizeof *s);
	s->rgb = mb_mallocarray(3 * k->L->cells, sizeof(float));
	s->slice = mb_mallocarray(3 * KEY_BLOCK * k->L->cells, sizeof(float));
	s->prod = mb_mallocarray((size_t)KEY_BLOCK * k->L->n, sizeof(float));
	return s;
}

static void
keys_scratch_free(void *arg)
{
	struct keys_scratch *s = arg;
	free(s->rgb);
	free(s->slice);
	free(s->prod);
	free(s);
}

static void
keys_block(void *arg, int block, void *scr)
{
	struct keys_ctx *k = arg;
	struct keys_scratch *s = scr;
	const struct lights *L = k->L;
	size_t cells = L->cells, t0 = (size_t)block * KEY_BLOCK, nt;
	int n = L->n;
	double footprint = 2 * MB_PI / (double)cells;

	if (t0 >= k->count)
		return;
	nt = k->count - t0 < KEY_BLOCK ? k->count - t0 : KEY_BLOCK;
	for (size_t t = 0; t < nt; t++) {
		struct mb_brdf b;
		mb_truth_brdf(&k->s->texel[k->first + t0 + t], k->truth_res, &b);
		mb_brdf_eval_lights(&b, mb_truth_frame(&k->s->texel[k->first + t0 + t]), L->view,
			cells, L->dirs, footprint, s->rgb);
		mb_brdf_free(&b);
		for (int c = 0; c < 3; c++) {
			float *dst = s->slice + ((size_t)c * KEY_BLOCK + t) * cells;
			for (size_t q = 0; q < cells; q++)
				dst[q] = s->rgb[3 * q + c];
		}
	}
	for (int c = 0; c < 3; c++) {
		mb_sgemm(0, 1, (int)nt, n, (int)cells, 1, s->slice + (size_t)c * KEY_BLOCK * cells,
			(int)cells, k->light_matrix + (size_t)c * n * cells, (int)cells, 0, s->prod,
			n);
		for (size_t t = 0; t < nt; t++)
			for (int j = 0; j < n; j++)
				k->out[(t0 + t) * 3 * n + 3 * j + c] = s->prod[t * n + j];
	}
	if (k->noise > 0)
		for (size_t t = 0; t < nt; t++) {
			struct mb_rng rng;
			float *key = k->out + (t0 + t) * 3 * n;
			/* one stream per texel: the same noise for any thread count */
			mb_rng_seed(&rng, hash3(k->noise_seed, (int64_t)(k->first + t0 + t), 0));
			for (int q = 0; q < 3 * n; q++)
				key[q] = (float)(key[q] +
					k->noise * (fabs(key[q]) + 1e-3) * mb_rng_normal(&rng));
		}
}

static double
seconds(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return t.tv_sec + t.tv_nsec * 1e-9;
}

/* ---- reps ---- */

struct reps_ctx {
	const struct sample *s;
	const size_t *texel;
	int ndf_res;
	const struct mb_brdf_fields *f;
	size_t record_size;
	unsigned char *out; /* M records */
	int local;          /* local_reps(): lobe angle removed */
};

static void
reps_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct reps_ctx *r = arg;
	struct mb_brdf b;
	struct mb_truth t = r->s->texel[r->texel[block]];
	if (r->local) /* as a probe on the texel sees it, in its own frame */
		t.ndf.angle = 0;
	mb_truth_brdf(&t, r->ndf_res, &b);
	mb_brdf_put(&b, r->f, r->out + (size_t)block * r->record_size);
	mb_brdf_free(&b);
}

/* ---- output ---- */

static void
common_keys(struct mbs_header *h, const struct options *o)
{
	mbs_history(h, mb_cmdline());
	mbs_set(h, "MATERIAL", "%s", o->material);
	mbs_set(h, "SEED", "%llu", (unsigned long long)o->seed);
}

static void
light_keys(struct mbs_header *h, const struct lights *L, const struct options *o)
{
	mbs_set(h, "N", "%d", L->n);
	mbs_set(h, "LIGHT_RES", "%d", L->res);
	mbs_set(h, "VIEW", "%.9g,%.9g,%.9g", L->view[0], L->view[1], L->view[2]);
	mbs_set(h, "DISK_RADIUS", "%.9g", L->radius);
	mbs_set(h, "DISK_EDGE", "%.9g", L->edge);
	mbs_set(h, "DISK_RADIANCE", "%.9g", L->disk_radiance);
	if (o->envmap) {
		mbs_set(h, "ENVMAP", "%s", o->envmap);
		mbs_set(h, "ENV_SCALE", "%.9g", L->env_scale);
		mbs_set(h, "ENV_MEAN", "%.9g", L->env_mean);
	}
}

static char *
out_path(const struct options *o, int which)
{
	char *p;
	size_t n;
	if (strcmp(o->dir, "-") == 0)
		return mb_strdup("-");
	n = strlen(o->dir) + strlen(out_names[which]) + 6;
	p = mb_malloc(n);
	snprintf(p, n, "%s/%s.mbs", o->dir, out_names[which]);
	return p;
}

static void
write_truth(const struct options *o, const struct sample *s)
{
	struct mbs_header h;
	struct mb_truth_fields f;
	struct mbs_writer *w;
	char *path = out_path(o, OUT_TRUTH);
	unsigned char *rec;

	mbs_header_init(&h);
	common_keys(&h, o);
	mbs_set(&h, "TRUTH_RES", "%d", o->truth_res);
	h.width = s->width;
	h.height = s->height;
	h.count = (int64_t)s->width * s->height;
	mb_truth_add_fields(&h);
	mb_truth_find_fields(&f, &h, path);
	rec = mb_calloc(1, h.record_size);
	w = mbs_create(path, &h);
	for (size_t k = 0; k < (size_t)h.count; k++) {
		mb_truth_put(&s->texel[k], &f, rec);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	free(path);
	mbs_header_free(&h);
}

static void
write_reps(const struct options *o, const struct sample *s, uint64_t seed)
{
	struct mbs_header h;
	struct mb_brdf_fields f;
	struct mbs_writer *w;
	struct reps_ctx ctx;
	struct mb_blocks job;
	struct mb_rng rng;
	size_t ntex = (size_t)s->width * s->height, *perm, m = (size_t)o->reps;
	char *path = out_path(o, OUT_REPS);
	double t0 = seconds();

	if (m > ntex)
		mb_die("-M %zu: more representatives than the %zu texels", m, ntex);
	/* M distinct texels: the first M of a seeded Fisher-Yates shuffle */
	perm = mb_mallocarray(ntex, sizeof *perm);
	for (size_t k = 0; k < ntex; k++)
		perm[k] = k;
	mb_rng_seed(&rng, seed);
	for (size_t k = 0; k < m; k++) {
		size_t q = k + (size_t)mb_rng_below(&rng, ntex - k), tmp = perm[k];
		perm[k] = perm[q];
		perm[q] = tmp;
	}
	mbs_header_init(&h);
	common_keys(&h, o);
	h.count = (int64_t)m;
	mb_brdf_add_fields(&h, o->ndf_res);
	mb_brdf_find_fields(&f, &h, path);
	ctx = (struct reps_ctx){ s, perm, o->ndf_res, &f, h.record_size, NULL,
		local_reps(find_material(o->material)) };
	ctx.out = mb_calloc(m ? m : 1, h.record_size);
	job = (struct mb_blocks){ .nblocks = (int)m, .run = reps_block, .ctx = &ctx };
	mb_run_blocks(&job, o->threads);
	w = mbs_create(path, &h);
	for (size_t k = 0; k < m; k++)
		mbs_write(w, ctx.out + k * h.record_size);
	mbs_finish(w);
	if (o->verbose)
		fprintf(stderr, "%s: reps: %zu at NDF_RES %d, %.1f ms each\n", mb_progname(), m,
			o->ndf_res, m ? (seconds() - t0) * 1e3 / m : 0.0);
	free(ctx.out);
	free(perm);
	free(path);
	mbs_header_free(&h);
}

static void
write_lights(const struct options *o, const struct lights *L)
{
	struct mbs_header h;
	struct mbs_writer *w;
	const struct mbs_field *fr, *fc;
	char *path = out_path(o, OUT_LIGHTS);
	unsigned char *rec;

	mbs_header_init(&h);
	common_keys(&h, o);
	light_keys(&h, L, o);
	h.count = L->n;
	mbs_add_field(&h, "radiance", MBS_F32, 3 * L->cells);
	mbs_add_field(&h, "centre", MBS_F32, 3);
	fr = mbs_need_field(&h, "radiance", 3 * L->cells, path);
	fc = mbs_need_field(&h, "centre", 3, path);
	rec = mb_calloc(1, h.record_size);
	w = mbs_create(path, &h);
	for (int l = 0; l < L->n; l++) {
		mbs_put_f32(fr, rec, L->radiance + 3 * L->cells * l);
		mbs_put_f64(fc, rec, L->centre + 3 * l);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	free(path);
	mbs_header_free(&h);
}

static void
write_keys(const struct options *o, const struct sample *s, const struct lights *L, uint64_t seed)
{
	struct mbs_header h;
	struct mbs_writer *w;
	const struct mbs_field *fk;
	struct keys_ctx ctx;
	struct mb_blocks job;
	char *path = out_path(o, OUT_KEYS);
	unsigned char *rec;
	size_t ntex = (size_t)s->width * s->height, batch = (size_t)KEY_BLOCK * KEY_BATCH;
	size_t cells = L->cells;
	int n = L->n, progress = isatty(2);
	double t0 = seconds(), w0 = 2 * MB_PI / (double)cells;

	mbs_header_init(&h);
	common_keys(&h, o);
	light_keys(&h, L, o);
	mbs_set(&h, "TRUTH_RES", "%d", o->truth_res);
	mbs_set(&h, "NOISE", "%.9g", o->noise);
	h.width = s->width;
	h.height = s->height;
	h.count = (int64_t)ntex;
	mbs_add_field(&h, "key", MBS_F32, 3 * (size_t)n);
	fk = mbs_need_field(&h, "key", 3 * (size_t)n, path);

	memset(&ctx, 0, sizeof ctx);
	ctx.s = s;
	ctx.L = L;
	ctx.truth_res = o->truth_res;
	ctx.noise = o->noise;
	ctx.noise_seed = seed;
	ctx.light_matrix = mb_mallocarray(3 * (size_t)n * cells, sizeof(float));
	for (int c = 0; c < 3; c++)
		for (int j = 0; j < n; j++)
			for (size_t q = 0; q < cells; q++)
				ctx.light_matrix[((size_t)c * n + j) * cells + q] =
					(float)(L->dirs[3 * q + 2] *
						L->radiance[3 * cells * j + 3 * q + c] * w0);
	ctx.out = mb_mallocarray(batch * 3 * n, sizeof(float));
	rec = mb_calloc(1, h.record_size);

	w = mbs_create(path, &h);
	for (size_t first = 0; first < ntex; first += batch) {
		ctx.first = first;
		ctx.count = ntex - first < batch ? ntex - first : batch;
		job = (struct mb_blocks){ .nblocks = (int)((ctx.count + KEY_BLOCK - 1) / KEY_BLOCK),
			.run = keys_block,
			.scratch_new = keys_scratch_new,
			.scratch_free = keys_scratch_free,
			.ctx = &ctx };
		mb_run_blocks(&job, o->threads);
		for (size_t t = 0; t < ctx.count; t++) {
			const float *key = ctx.out + t * 3 * n;
			for (int q = 0; q < 3 * n; q++)
				if (!isfinite(key[q]))
					mb_die("texel %zu: key not finite", first + t);
			mbs_put_f32(fk, rec, key);
			mbs_write(w, rec);
		}
		if (progress)
			fprintf(stderr, "\r%s: keys %zu/%zu", mb_progname(), first + ctx.count,
				ntex);
	}
	if (progress)
		fprintf(stderr, "\n");
	mbs_finish(w);
	if (o->verbose)
		fprintf(stderr,
			"%s: keys: %zu texels, TRUTH_RES %d, LIGHT_RES %d, N %d, "
			"%d threads: %.3f ms per texel\n",
			mb_progname(), ntex, o->truth_res, L->res, n, o->threads,
			(seconds() - t0) * 1e3 / (double)ntex);
	free(ctx.light_matrix);
	free(ctx.out);
	free(rec);
	free(path);
	mbs_header_free(&h);
}

/* ---- main ---- */

static void
parse_outputs(const char *s, int want[NOUT])
{
	char *copy = mb_strdup(s), *save = NULL;
	for (int k = 0; k < NOUT; k++)
		want[k] = 0;
	for (char *w = strtok_r(copy, ",", &save); w; w = strtok_r(NULL, ",", &save)) {
		int k;
		for (k = 0; k < NOUT; k++)
			if (strcmp(w, out_names[k]) == 0)
				break;
		if (k == NOUT)
			mb_usage_error("-w: unknown output '%s' (truth, reps, lights, keys)", w);
		want[k] = 1;
	}
	free(copy);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c, nwant = 0;

	memset(o, 0, sizeof *o);
	o->material = "default";
	o->seed = 1;
	o->width = o->height = 256;
	o->reps = 300;
	o->nlights = 50;
	o->ndf_res = MB_NDF_RES_DEFAULT;
	o->truth_res = MB_TRUTH_RES_DEFAULT;
	o->light_res = 32;
	o->threads = 2;
	o->disk_radius = 0.4 * MB_PI;
	o->env_scale = 0.25;
	o->view_deg = 45;
	for (int k = 0; k < NOUT; k++)
		o->want[k] = 1;
	while ((c = getopt(argc, argv, "Vm:s:W:H:M:N:r:T:l:d:e:E:v:n:j:w:o:")) != -1) {
		switch (c) {
		case 'V': o->verbose = 1; break;
		case 'm': o->material = optarg; break;
		case 's': o->seed = (uint64_t)mb_opt_int(optarg, 0, INT64_MAX, "-s"); break;
		case 'W': o->width = (int)mb_opt_int(optarg, 1, 65536, "-W"); break;
		case 'H': o->height = (int)mb_opt_int(optarg, 1, 65536, "-H"); break;
		case 'M': o->reps = (int)mb_opt_int(optarg, 0, 1000000, "-M"); break;
		case 'N': o->nlights = (int)mb_opt_int(optarg, 1, 10000, "-N"); break;
		case 'r': o->ndf_res = (int)mb_opt_int(optarg, 2, MB_NDF_RES_MAX, "-r"); break;
		case 'T': o->truth_res = (int)mb_opt_int(optarg, 2, MB_NDF_RES_MAX, "-T"); break;
		case 'l': o->light_res = (int)mb_opt_int(optarg, 1, 256, "-l"); break;
		case 'd': o->disk_radius = mb_opt_real(optarg, 0, MB_PI, "-d"); break;
		case 'e': o->envmap = optarg; break;
		case 'E': o->env_scale = mb_opt_real(optarg, 0, 1e6, "-E"); break;
		case 'v': o->view_deg = mb_opt_real(optarg, 0, 89, "-v"); break;
		case 'n': o->noise = mb_opt_real(optarg, 0, 10, "-n"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'w': parse_outputs(optarg, o->want); break;
		case 'o': o->dir = optarg; break;
		default: mb_usage();
		}
	}
	if (optind != argc)
		mb_usage_error("unexpected argument '%s'", argv[optind]);
	if (strcmp(o->material, "list") == 0)
		return;
	if (!find_material(o->material))
		mb_usage_error("-m: unknown material '%s' (-m list shows them)", o->material);
	if (!o->dir)
		mb_usage_error("no output directory (-o)");
	for (int k = 0; k < NOUT; k++)
		nwant += o->want[k];
	if (nwant == 0)
		mb_usage_error("-w: no output selected");
	if (strcmp(o->dir, "-") == 0 && nwant != 1)
		mb_usage_error("-o -: select exactly one output with -w");
}

/*
 * The virtual devices, each a mode implemented in lib/synth-MODE.c.  To add
 * one: declare its function in lib/sim/mb-sim.h and list it here.
 */
static const struct mb_synth_mode modes[] = {
	{ "", NULL, "" }, /* (placeholder: the table is never empty) */
	{ "photos", mb_synth_photos, "the key photographs of phase 2 (sec. 4.2)" },
	{ "probe", mb_synth_probe, "the condenser probe's frames at truth texels (sec. 4.1)" },
};

int
main(int argc, char **argv)
{
	struct options o;
	struct sample s;
	struct lights L;
	uint64_t seed;

	/* a virtual device: "mb-synth MODE ..." (lib/sim/mb-sim.h) */
	for (size_t m = 0; argc > 1 && m < sizeof modes / sizeof *modes; m++)
		if (modes[m].fn && strcmp(argv[1], modes[m].name) == 0) {
			/* the mode's messages and history say "mb-synth MODE" */
			static char name[64];
			snprintf(name, sizeof name, "mb-synth %s", modes[m].name);
			argv[1] = name;
			return modes[m].fn(argc - 1, argv + 1);
		}
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	if (strcmp(o.material, "list") == 0) {
		for (size_t k = 0; k < NMATERIALS; k++)
			printf("%-8s %s\n", materials[k].name, materials[k].what);
		mb_close_stdout();
		return 0;
	}
	mb_blas_threads(1);
	if (strcmp(o.dir, "-") != 0 && mkdir(o.dir, 0777) != 0) {
		struct stat st;
		if (stat(o.dir, &st) != 0 || !S_ISDIR(st.st_mode))
			mb_die("%s:", o.dir);
	}
	seed = mix64(o.seed ^ 0x6d622d73796e7468ULL);
	if (o.want[OUT_LIGHTS] || o.want[OUT_KEYS])
		make_lights(&L, &o, hash3(seed, 3, 0));
	make_sample(&s, find_material(o.material), hash3(seed, 1, 0), o.width, o.height);
	if (o.want[OUT_TRUTH])
		write_truth(&o, &s);
	if (o.want[OUT_REPS])
		write_reps(&o, &s, hash3(seed, 2, 0));
	if (o.want[OUT_LIGHTS])
		write_lights(&o, &L);
	if (o.want[OUT_KEYS])
		write_keys(&o, &s, &L, hash3(seed, 4, 0));
	if (o.want[OUT_LIGHTS] || o.want[OUT_KEYS]) {
		free(L.dirs);
		free(L.centre);
		free(L.radiance);
	}
	free(s.texel);
	if (strcmp(o.dir, "-") != 0)
		mb_close_stdout();
	return 0;
}
