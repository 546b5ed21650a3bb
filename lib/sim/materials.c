/*
 * materials.c - the procedural virtual materials of mb-synth (man/mb-synth.1,
 * -m): each a function from a position on the sample to the analytic truth
 * of that texel, built from the coordinate noise of noise.c so that a
 * material is a pure function of (seed, position).  (x, y) is in [0, 1]
 * along the longer side.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-truth.h"
#include "sim/mb-sim.h"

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

static void
mat_default(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double n1 = mb_sim_fbm(seed + 11, 3 * x, 3 * y, 4),
	       n2 = mb_sim_fbm(seed + 12, 2 * x, 2 * y, 3);
	double n3 = mb_sim_fbm(seed + 13, 5 * x, 5 * y, 3),
	       ne = mb_sim_fbm(seed + 14, 1.5 * x, 1.5 * y, 2);
	double warp = 0.15 * (mb_sim_value_noise(seed + 15, 6 * x, 6 * y) - 0.5);
	uint64_t id = mb_sim_voronoi(seed + 16, 3.5 * x + warp, 3.5 * y - warp);
	int cls = (int)(id % 4);
	double col[3];

	/* a diagonal band of near-mirror lacquer with sharp edges across all regions */
	if (fabs(x - 0.8 * y - 0.1 + 0.05 * sin(9 * y)) < 0.045)
		cls = 1;
	mb_truth_set_eta(t, (float)(1.3 + 0.5 * ne));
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
	double n = mb_sim_fbm(seed + 21, 4 * x, 4 * y, 3);
	set_ggx(&t->ndf, lerp(0.025, 0.04, n), 0.3, swirl_angle(x, y, 0.5, 0.5, 2.5));
	set_rgb(t->rho_d, 0.03, 0.03, 0.03);
	set_rgb(t->c_s, 0.85, 0.83, 0.8);
	mb_truth_set_eta(t, (float)(1.6 + 0.1 * n));
	t->material = 0;
}

static void
mat_paper(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double blob = mb_sim_fbm(seed + 31, 4 * x, 4 * y, 4);
	double gx = x * 10 - floor(x * 10) - 0.5, gy = y * 10 - floor(y * 10) - 0.5;
	double sy = y * 5 + 0.3 * mb_sim_value_noise(seed + 32, 2 * x, 0);

	memset(&t->ndf, 0, sizeof t->ndf);
	mb_truth_set_eta(t, 1.5f);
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
		mb_truth_set_eta(t, 1.8f);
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
	double n = mb_sim_fbm(seed + 41, 3 * x, 3 * y, 3);

	memset(&t->ndf, 0, sizeof t->ndf);
	t->ndf.kind = MB_NDF_SATIN;
	t->ndf.ax = 0.12;
	t->ndf.ay = 0.35;
	t->ndf.tilt = 25 * MB_PI / 180;
	t->ndf.angle = weft ? MB_PI / 2 : 0;
	set_rgb(t->rho_d, lerp(0.45, 0.6, n) / MB_PI, 0.08 / MB_PI, lerp(0.2, 0.1, n) / MB_PI);
	set_rgb(t->c_s, 0.6, 0.45, 0.5);
	mb_truth_set_eta(t, 1.5f);
	t->material = weft;
}

static void
mat_smooth(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double r = mb_sim_fbm(seed + 51, 2.5 * x, 2.5 * y, 4),
	       h = mb_sim_fbm(seed + 52, 1.5 * x, 1.5 * y, 3);
	double col[3];
	set_ggx(&t->ndf, loglerp(0.6, 0.03, r), loglerp(0.6, 0.03, r), 0);
	hue_colour(h, 0.1, 0.7, col);
	set_rgb(t->rho_d, col[0] / MB_PI, col[1] / MB_PI, col[2] / MB_PI);
	set_rgb(t->c_s, 0.4, 0.4, 0.4);
	mb_truth_set_eta(t, 1.5f);
	t->material = 0;
}

static void
mat_lambert(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double a = mb_sim_fbm(seed + 61, 3 * x, 3 * y, 3);
	set_ggx(&t->ndf, 0.5, 0.5, 0);
	set_rgb(t->rho_d, lerp(0.2, 0.8, a) / MB_PI, 0.5 / MB_PI, lerp(0.8, 0.2, a) / MB_PI);
	set_rgb(t->c_s, 0, 0, 0);
	mb_truth_set_eta(t, 1.5f);
	t->material = 0;
}

/*
 * Materials with a spatially varying frame (paper sec. 3.4, 5.2, Fig. 12):
 * their analytic BRDF is given in the texel's local frame and the frame
 * varies, so a few representatives cover them only once enlarged
 * (mb-enlarge).  Their representatives are written in the local frame (the
 * table's `local`, lib/sim/reps.c): lobe angle 0, normal +z.
 */

/* a brushed pan (Fig. 1a): anisotropic metal, the grain swirling about the
 * centre; the tangent is the only thing that varies fast */
static void
mat_brushed(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double n = mb_sim_fbm(seed + 71, 3 * x, 3 * y, 3),
	       m = mb_sim_fbm(seed + 72, 2 * x, 2 * y, 2);
	set_ggx(&t->ndf, lerp(0.03, 0.05, n), lerp(0.22, 0.32, m),
		swirl_angle(x, y, 0.5, 0.5, 4.0));
	set_rgb(t->rho_d, 0.02, 0.02, 0.018);
	set_rgb(t->c_s, lerp(0.75, 0.85, m), lerp(0.72, 0.8, m), lerp(0.65, 0.75, n));
	mb_truth_set_eta(t, 1.7f);
	t->material = 0;
}

/* the height field of `bumpy`, in units of the longer side */
static double
bump_height(uint64_t seed, double x, double y)
{
	return 0.04 * mb_sim_value_noise(seed + 81, 7 * x, 7 * y) +
		0.014 * mb_sim_value_noise(seed + 82, 17 * x, 17 * y);
}

/* wrinkled glossy paper (Fig. 12b): two isotropic glossy finishes over a
 * bumpy height field whose normals tilt up to about 40 degrees */
static void
mat_bumpy(uint64_t seed, double x, double y, struct mb_truth *t)
{
	const double e = 1e-4;
	double hx = (bump_height(seed, x + e, y) - bump_height(seed, x - e, y)) / (2 * e);
	double hy = (bump_height(seed, x, y + e) - bump_height(seed, x, y - e)) / (2 * e);
	double nrm[3] = { -hx, -hy, 1 }, a = mb_sim_fbm(seed + 83, 2 * x, 2 * y, 3);
	int ink = mb_sim_fbm(seed + 84, 3 * x, 3 * y, 3) > 0.6;

	set_ggx(&t->ndf, ink ? 0.06 : lerp(0.1, 0.16, a), ink ? 0.06 : lerp(0.1, 0.16, a), 0);
	if (ink)
		set_rgb(t->rho_d, 0.05 / MB_PI, 0.08 / MB_PI, 0.4 / MB_PI);
	else
		set_rgb(t->rho_d, lerp(0.6, 0.8, a) / MB_PI, lerp(0.6, 0.78, a) / MB_PI,
			0.7 / MB_PI);
	set_rgb(t->c_s, ink ? 0.5 : 0.3, ink ? 0.5 : 0.3, ink ? 0.5 : 0.3);
	mb_truth_set_eta(t, 1.5f);
	t->material = ink;
	mb_truth_set_normal(t, nrm);
}

/*
 * Materials outside mb's model (issue 15): conductors with published complex
 * indices, and truth kinds the representative model cannot represent
 * exactly (mb-truth.h, formats/mbtruth.5, KINDS).  Their truths are for
 * measuring model mismatch; they have no exact representatives (mb-synth
 * -w without reps; take representatives from mb-synth probe).
 */

/*
 * Complex indices n + ik at about 650, 550 and 450 nm (R, G, B), read from
 * the refractiveindex.info database (CC0): aluminium Rakic 1995 (Appl. Opt.
 * 34, 4755), interpolated between its nodes; gold, copper and silver Babar &
 * Weaver 2015 (Appl. Opt. 54, 477); chromium and nickel Johnson & Christy
 * 1974 (Phys. Rev. B 9, 5056), the nodes at 659, 549 and 451 nm.
 */
struct conductor {
	float n[3], k[3];
};
static const struct conductor aluminium = { { 1.56f, 1.02f, 0.63f }, { 7.71f, 6.63f, 5.45f } };
static const struct conductor gold = { { 0.109f, 0.29f, 1.47f }, { 3.529f, 2.39f, 1.77f } };
static const struct conductor copper = { { 0.088f, 0.77f, 1.16f }, { 3.76f, 2.41f, 2.33f } };
static const struct conductor silver = { { 0.050f, 0.051f, 0.052f }, { 4.43f, 3.58f, 2.68f } };
static const struct conductor chromium = { { 3.09f, 3.18f, 2.33f }, { 3.34f, 3.33f, 3.14f } };
static const struct conductor nickel = { { 1.99f, 1.92f, 1.73f }, { 4.26f, 3.61f, 2.95f } };

/* a bare metal: no diffuse, c_s = pi/4 (a lossless microsurface), GGX */
static void
set_conductor(struct mb_truth *t, const struct conductor *m, double alpha)
{
	memcpy(t->ior, m->n, sizeof t->ior);
	memcpy(t->kappa, m->k, sizeof t->kappa);
	set_rgb(t->rho_d, 0, 0, 0);
	set_rgb(t->c_s, MB_PI / 4, MB_PI / 4, MB_PI / 4);
	set_ggx(&t->ndf, alpha, alpha, 0);
	t->kind = MB_TRUTH_MICROFACET;
}

/* polished to rough across the sample */
static double
metal_roughness(uint64_t seed, double x, double y)
{
	return loglerp(0.04, 0.25, 0.6 * x + 0.4 * mb_sim_fbm(seed + 91, 3 * x, 3 * y, 3));
}

#define CONDUCTOR_MATERIAL(fn, metal)                                         \
	static void fn(uint64_t seed, double x, double y, struct mb_truth *t) \
	{                                                                     \
		set_conductor(t, &metal, metal_roughness(seed, x, y));        \
		t->material = 0;                                              \
	}
CONDUCTOR_MATERIAL(mat_aluminium, aluminium)
CONDUCTOR_MATERIAL(mat_gold, gold)
CONDUCTOR_MATERIAL(mat_copper, copper)
CONDUCTOR_MATERIAL(mat_silver, silver)
CONDUCTOR_MATERIAL(mat_chromium, chromium)
CONDUCTOR_MATERIAL(mat_nickel, nickel)

static void
set_kind(struct mb_truth *t, int kind, const double *p, int np)
{
	t->kind = kind;
	memset(t->param, 0, sizeof t->param);
	for (int k = 0; k < np; k++)
		t->param[k] = (float)p[k];
}

/* metallic paint: a sharp clear coat over a rough, tinted metallic base */
static void
carpaint(struct mb_truth *t, double n, double coat)
{
	double p[3] = { coat, 0.02, 1.5 };
	set_conductor(t, &copper, lerp(0.2, 0.35, n));
	set_rgb(t->c_s, lerp(0.35, 0.5, n), 0.3, 0.25);
	set_rgb(t->rho_d, 0.04 / MB_PI, 0.01 / MB_PI, 0.01 / MB_PI);
	set_kind(t, MB_TRUTH_CLEARCOAT, p, 3);
}

/* phenolic: a glossy coat over a brown diffuse body */
static void
phenolic(struct mb_truth *t, double n)
{
	double p[3] = { 1, lerp(0.04, 0.08, n), 1.55 };
	set_ggx(&t->ndf, 0.4, 0.4, 0);
	mb_truth_set_eta(t, 1.5f);
	set_rgb(t->rho_d, lerp(0.35, 0.5, n) / MB_PI, 0.12 / MB_PI, 0.06 / MB_PI);
	set_rgb(t->c_s, 0, 0, 0);
	set_kind(t, MB_TRUTH_CLEARCOAT, p, 3);
}

/* plaster: rough diffuse, no specular */
static void
plaster(struct mb_truth *t, double n)
{
	double p[1] = { lerp(0.25, 0.6, n) };
	set_ggx(&t->ndf, 0.5, 0.5, 0);
	mb_truth_set_eta(t, 1.5f);
	set_rgb(t->rho_d, 0.75 / MB_PI, 0.72 / MB_PI, 0.65 / MB_PI);
	set_rgb(t->c_s, 0, 0, 0);
	set_kind(t, MB_TRUTH_OREN_NAYAR, p, 1);
}

/* velvet: a red sheen toward grazing and retro-reflection over a dark diffuse */
static void
velvet(struct mb_truth *t, double n)
{
	double p[6] = { 0.8, lerp(0.1, 0.25, n), 0.15, lerp(0.3, 0.5, n), 0.15, 8 };
	set_ggx(&t->ndf, 0.5, 0.5, 0);
	mb_truth_set_eta(t, 1.5f);
	set_rgb(t->rho_d, 0.25 / MB_PI, lerp(0.03, 0.08, n) / MB_PI, 0.05 / MB_PI);
	set_rgb(t->c_s, 0, 0, 0);
	set_kind(t, MB_TRUTH_FABRIC, p, 6);
}

/* metallic paint with its coat whole */
static void
carpaint_coated(struct mb_truth *t, double n)
{
	carpaint(t, n, 1);
}

/* a material of one kind across the sample, set(t, n) by noise n of its own
 * seed offset */
#define NOISE_MATERIAL(fn, set, offset)                                       \
	static void fn(uint64_t seed, double x, double y, struct mb_truth *t) \
	{                                                                     \
		set(t, mb_sim_fbm(seed + (offset), 3 * x, 3 * y, 3));         \
		t->material = 0;                                              \
	}
NOISE_MATERIAL(mat_carpaint, carpaint_coated, 101)
NOISE_MATERIAL(mat_phenolic, phenolic, 102)
NOISE_MATERIAL(mat_plaster, plaster, 103)
NOISE_MATERIAL(mat_velvet, velvet, 104)

/* the table of mb-synth -F 0, as it is (base all zero) */
static void
mat_measured(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double p[1] = { 0 };
	(void)seed, (void)x, (void)y;
	set_ggx(&t->ndf, 0.5, 0.5, 0);
	mb_truth_set_eta(t, 1.5f);
	set_rgb(t->rho_d, 0, 0, 0);
	set_rgb(t->c_s, 0, 0, 0);
	set_kind(t, MB_TRUTH_MEASURED, p, 1);
	t->material = 0;
}

/*
 * The out-of-model blend for the whole bootstrap: metallic paint whose coat
 * fades out toward the left (a gradient from clear-coated to bare tinted
 * metal), phenolic, velvet and plaster in warped Voronoi regions with sharp
 * edges, and a band of bare gold across them all.
 */
static void
mat_oom(uint64_t seed, double x, double y, struct mb_truth *t)
{
	double n = mb_sim_fbm(seed + 111, 3 * x, 3 * y, 3);
	double warp = 0.12 * (mb_sim_value_noise(seed + 112, 5 * x, 5 * y) - 0.5);
	int cls = (int)(mb_sim_voronoi(seed + 113, 3 * x + warp, 3 * y - warp) % 4);

	if (fabs(y - 0.6 * x - 0.25 + 0.04 * sin(11 * x)) < 0.05)
		cls = 4;
	switch (cls) {
	case 0: carpaint(t, n, fmin(1, 0.2 + 1.2 * x)); break;
	case 1: phenolic(t, n); break;
	case 2: velvet(t, n); break;
	case 3: plaster(t, n); break;
	default: set_conductor(t, &gold, lerp(0.05, 0.15, n)); break;
	}
	t->material = cls;
}

const struct mb_sim_material mb_sim_materials[] = {
	{ "default", mat_default,
		"near-mirror lacquer, swirling brushed metal, a continuous "
		"roughness/albedo family and a blend, in Voronoi regions",
		0, 0 },
	{ "swirl", mat_swirl, "one anisotropic brushed metal whose grain swirls (a pan)", 0, 0 },
	{ "paper", mat_paper, "glossy paper: paper, two inks and gold foil, sharp edges", 0, 0 },
	{ "satin", mat_satin, "two-lobe satin NDF woven in two orientations", 0, 0 },
	{ "smooth", mat_smooth, "isotropic, roughness and albedo varying continuously", 0, 0 },
	{ "lambert", mat_lambert, "pure diffuse, albedo varying continuously (for tests)", 0, 0 },
	{ "brushed", mat_brushed, "brushed pan: anisotropic metal, tangent swirling (enlarge -t)",
		1, 0 },
	{ "bumpy", mat_bumpy, "wrinkled glossy paper: normals of a height field (enlarge -n)", 1,
		0 },
	{ "aluminium", mat_aluminium, "bare aluminium (Rakic 1995), polished to rough", 0, 0 },
	{ "gold", mat_gold, "bare gold (Babar & Weaver 2015), polished to rough", 0, 0 },
	{ "copper", mat_copper, "bare copper (Babar & Weaver 2015), polished to rough", 0, 0 },
	{ "silver", mat_silver, "bare silver (Babar & Weaver 2015), polished to rough", 0, 0 },
	{ "chromium", mat_chromium, "bare chromium (Johnson & Christy 1974), polished to rough", 0,
		0 },
	{ "nickel", mat_nickel, "bare nickel (Johnson & Christy 1974), polished to rough", 0, 0 },
	{ "carpaint", mat_carpaint, "clear coat over a tinted metallic base (clearcoat kind)", 0,
		0 },
	{ "phenolic", mat_phenolic, "clear coat over a brown diffuse body (clearcoat kind)", 0, 0 },
	{ "plaster", mat_plaster, "rough diffuse, Oren-Nayar sigma 0.25-0.6 (oren-nayar kind)", 0,
		0 },
	{ "velvet", mat_velvet, "red sheen and retro-reflection over a diffuse (fabric kind)", 0,
		0 },
	{ "measured", mat_measured, "the measured table of -F (measured kind)", 0, 1 },
	{ "oom", mat_oom,
		"out of the model: metallic paint (coat fading), phenolic, velvet, plaster "
		"and a gold band, sharp edges",
		0, 0 },
};
const int mb_sim_nmaterials = sizeof mb_sim_materials / sizeof mb_sim_materials[0];

const struct mb_sim_material *
mb_sim_material_find(const char *name)
{
	for (int k = 0; k < mb_sim_nmaterials; k++)
		if (strcmp(mb_sim_materials[k].name, name) == 0)
			return &mb_sim_materials[k];
	return NULL;
}
