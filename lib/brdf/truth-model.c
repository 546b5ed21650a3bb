/*
 * truth-model.c - evaluating a texel's truth of any kind (mb-truth.h,
 * formats/mbtruth.5, KINDS): the one way every tool reads a truth BRDF.
 *
 * A microfacet texel is its base, and every function here is then the
 * representative's own (mb_brdf_eval, mb_brdf_eval_lights,
 * mb_brdfvec_fill), so truths of mb's model give the same floats as they
 * did before kinds existed.  The other kinds are built around the base:
 * a coat over it, a diffuse term in place of its own, lobes beside it, a
 * measured table beside it.  Microfacet lobes (base and coat) are read
 * through the NDF pyramid, as mb's metric reads a representative; what has
 * no pyramid (a measured table, the analytic extras) is averaged by
 * sub-sampling, as finely as its lobe needs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "core/mb-vec3.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-measured.h"
#include "brdf/mb-truth.h"
#include "brdf/brdf-internal.h"

#define CAP_SPACING 0.6 /* cap samples: at most 0.6 lobe widths apart */
#define CAP_MAX 16      /* at most 16 x 16 */

static const double *
model_frame(const struct mb_truth_model *m)
{
	return mb_truth_frame(&m->t);
}

static int
nonzero3(const float v[3])
{
	return v[0] != 0 || v[1] != 0 || v[2] != 0;
}

void
mb_truth_prepare(
	struct mb_truth_model *m, const struct mb_truth *t, struct mb_truth_lib *lib, int ndf_res)
{
	struct mb_truth base = *t;
	const float *p = t->param;

	memset(m, 0, sizeof *m);
	m->t = *t;
	m->lib = lib;
	m->lobe = MB_PI / 2;
	if (t->kind == MB_TRUTH_OREN_NAYAR) /* its diffuse replaces the base's */
		memset(base.rho_d, 0, sizeof base.rho_d);
	m->have_base = t->kind == MB_TRUTH_MICROFACET || nonzero3(base.rho_d) || nonzero3(base.c_s);
	if (m->have_base) {
		mb_brdf_analytic(&m->base, ndf_res, &base.ndf, base.rho_d, base.c_s, 0);
		memcpy(m->base.ior, t->ior, sizeof m->base.ior);
		memcpy(m->base.kappa, t->kappa, sizeof m->base.kappa);
	}
	if (t->kind == MB_TRUTH_CLEARCOAT && p[0] > 0) {
		/* a lossless dielectric microsurface: c_s = pi/4 (mb-brdf.h) */
		struct mb_ndf_param g = { MB_NDF_GGX, p[1], p[1], 0, 0 };
		float zero[3] = { 0, 0, 0 }, cs = (float)(p[0] * MB_PI / 4);
		float c_s[3] = { cs, cs, cs };
		mb_brdf_analytic(&m->coat, ndf_res, &g, zero, c_s, p[2]);
	}
	if (t->kind == MB_TRUTH_FABRIC) {
		/* half widths at half height: the sheen's sin^(1/a) theta_h
		 * about the horizon, the retro lobe's cos^n about o */
		if (nonzero3(p))
			m->lobe = fmin(m->lobe, sqrt(2 * log(2) * p[3]));
		if (p[4] > 0)
			m->lobe = fmin(m->lobe, sqrt(2 * log(2) / p[5]));
	}
	if (t->kind == MB_TRUTH_MEASURED) {
		int k = (int)p[0];
		if (!(m->table = mb_truth_lib_table(lib, k)))
			mb_die("truth texel of kind measured: table %d, but %d are loaded", k,
				mb_truth_lib_count(lib));
	}
}

void
mb_truth_model_free(struct mb_truth_model *m)
{
	if (m->have_base)
		mb_brdf_free(&m->base);
	if (m->coat.ndf.lev[0])
		mb_brdf_free(&m->coat);
	memset(m, 0, sizeof *m);
}

/* ---- the analytic parts, in the local frame (z the texel's normal) ---- */

/* Oren & Nayar 1994, their functional approximation with the
 * interreflection term, albedo rho = pi rho_d per channel, as a BRDF */
static void
oren_nayar(const float rho_d[3], double sigma, const double o[3], const double i[3], double rgb[3])
{
	double s2 = sigma * sigma, ci = fmin(1, i[2]), co = fmin(1, o[2]);
	double ti = acos(ci), tr = acos(co), alpha = fmax(ti, tr), beta = fmin(ti, tr);
	double si = sqrt(fmax(0, 1 - ci * ci)), so = sqrt(fmax(0, 1 - co * co)), cphi = 0;
	if (si > 1e-9 && so > 1e-9)
		cphi = fmax(-1, fmin(1, (o[0] * i[0] + o[1] * i[1]) / (si * so)));
	double b2 = 2 * beta / MB_PI, ab = 4 * alpha * beta / (MB_PI * MB_PI);
	double c1 = 1 - 0.5 * s2 / (s2 + 0.33);
	double c2 = 0.45 * s2 / (s2 + 0.09) * (cphi >= 0 ? sin(alpha) : sin(alpha) - b2 * b2 * b2);
	double c3 = 0.125 * s2 / (s2 + 0.09) * ab * ab;
	double l1 = c1 + cphi * c2 * tan(beta) + (1 - fabs(cphi)) * c3 * tan((alpha + beta) / 2);
	double l2 = 0.17 * s2 / (s2 + 0.13) * (1 - cphi * b2 * b2);
	for (int c = 0; c < 3; c++) {
		double rho = MB_PI * rho_d[c];
		rgb[c] += rho / MB_PI * l1 + rho * rho / MB_PI * l2;
	}
}

/* the fabric's lobes: Charlie sheen (Estevez & Kulla 2017) with the velvet
 * visibility of Neubelt & Pettineo 2013, and a normalised retro lobe */
static void
fabric(const float p[], const double o[3], const double i[3], double rgb[3])
{
	if (nonzero3(p)) {
		double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] };
		double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
		if (len > 1e-12) {
			double hz = h[2] / len, sh = sqrt(fmax(0, 1 - hz * hz)), a = p[3];
			double d = (2 + 1 / a) * pow(sh, 1 / a) / (2 * MB_PI);
			double vis = 1 / (4 * (i[2] + o[2] - i[2] * o[2]));
			for (int c = 0; c < 3; c++)
				rgb[c] += p[c] * d * vis;
		}
	}
	if (p[4] > 0) {
		double oi = o[0] * i[0] + o[1] * i[1] + o[2] * i[2];
		if (oi > 0) {
			double r = p[4] * (p[5] + 2) / (2 * MB_PI) * pow(oi, p[5]);
			for (int c = 0; c < 3; c++)
				rgb[c] += r;
		}
	}
}

static int
have_extras(const struct mb_truth_model *m)
{
	const float *p = m->t.param;
	return (m->t.kind == MB_TRUTH_OREN_NAYAR && nonzero3(m->t.rho_d)) ||
		(m->t.kind == MB_TRUTH_FABRIC && (nonzero3(p) || p[4] > 0));
}

/* the extras at local directions (0 below the horizon), added to rgb */
static void
extras_local(const struct mb_truth_model *m, const double lo[3], const double li[3], double rgb[3])
{
	if (lo[2] <= 0 || li[2] <= 0)
		return;
	if (m->t.kind == MB_TRUTH_OREN_NAYAR)
		oren_nayar(m->t.rho_d, m->t.param[0], lo, li, rgb);
	else if (m->t.kind == MB_TRUTH_FABRIC)
		fabric(m->t.param, lo, li, rgb);
}

/* the coat's Fresnel transmission, both ways: what reaches the base */
static double
coat_transmission(const struct mb_truth_model *m, const double lo[3], const double li[3])
{
	const float *p = m->t.param;
	if (m->t.kind != MB_TRUTH_CLEARCOAT || p[0] == 0)
		return 1;
	if (lo[2] <= 0 || li[2] <= 0)
		return 0;
	return (1 - p[0] * mb_fresnel(p[2], lo[2])) * (1 - p[0] * mb_fresnel(p[2], li[2]));
}

/* the extras averaged over a cap of solid angle fp about light i (sample
 * coordinates): s x s equal-area points, s from the extras' lobe */
static void
extras_cap(const struct mb_truth_model *m, const double lo[3], const double i[3], double fp,
	double rgb[3])
{
	const double *R = model_frame(m);
	double li[3];
	int s = 1;

	if (fp > 2 * MB_PI)
		fp = 2 * MB_PI;
	if (fp > 0)
		s = (int)ceil(sqrt(fp) / (CAP_SPACING * m->lobe));
	if (s > CAP_MAX)
		s = CAP_MAX;
	if (s <= 1) {
		mb_frame_to_local(R, i, li);
		extras_local(m, lo, li, rgb);
		return;
	}
	/* a basis (t1, t2, i) and the cap's points by the concentric map */
	double t1[3], t2[3], acc[3] = { 0, 0, 0 };
	mb_plane_basis(i, t1, t2);
	double h = fp / (2 * MB_PI); /* 1 - cos of the cap's half angle */
	for (int b = 0; b < s; b++)
		for (int q = 0; q < s; q++) {
			double x, y, w[3];
			mb_sc_square_to_disk((q + 0.5) / s, (b + 0.5) / s, &x, &y);
			double r2 = x * x + y * y, z = 1 - r2 * h;
			double st = sqrt(fmax(0, 1 - z * z)), r = sqrt(r2);
			double cx = r > 0 ? x / r : 0, cy = r > 0 ? y / r : 0;
			for (int c = 0; c < 3; c++)
				w[c] = z * i[c] + st * (cx * t1[c] + cy * t2[c]);
			mb_frame_to_local(R, w, li);
			extras_local(m, lo, li, acc);
		}
	for (int c = 0; c < 3; c++)
		rgb[c] += acc[c] / ((double)s * s);
}

/* ---- evaluation ---- */

/* the microfacet part at (o, i), sample coordinates, lo = o in the texel's
 * frame: the base seen through the coat (transmission 1 unless a clear
 * coat), plus the coat */
static void
microfacet_part(const struct mb_truth_model *m, const double *R, const double o[3],
	const double lo[3], const double i[3], double fp, double rgb[3])
{
	double li[3], v[3], tr;

	rgb[0] = rgb[1] = rgb[2] = 0;
	if (m->have_base)
		mb_brdf_eval(&m->base, R, o, i, fp, rgb);
	if (m->t.kind != MB_TRUTH_CLEARCOAT)
		return;
	mb_frame_to_local(R, i, li);
	tr = coat_transmission(m, lo, li);
	for (int c = 0; c < 3; c++)
		rgb[c] *= tr;
	if (m->coat.ndf.lev[0]) {
		mb_brdf_eval(&m->coat, R, o, i, fp, v);
		for (int c = 0; c < 3; c++)
			rgb[c] += v[c];
	}
}

void
mb_truth_eval(const struct mb_truth_model *m, const double o[3], const double i[3],
	double footprint, double rgb[3])
{
	const double *R = model_frame(m);
	double lo[3];

	if (m->t.kind == MB_TRUTH_MICROFACET) {
		mb_brdf_eval(&m->base, R, o, i, footprint, rgb);
		return;
	}
	mb_frame_to_local(R, o, lo);
	microfacet_part(m, R, o, lo, i, footprint, rgb);
	if (m->table) {
		float f[3];
		mb_measured_eval_lights(m->table, R, o, 1, i, footprint, f);
		for (int c = 0; c < 3; c++)
			rgb[c] += f[c];
	}
	if (have_extras(m))
		extras_cap(m, lo, i, footprint, rgb);
}

void
mb_truth_eval_lights(const struct mb_truth_model *m, const double o[3], size_t n,
	const double *dirs, double footprint, float *rgb)
{
	const double *R = model_frame(m);
	double lo[3];

	if (m->t.kind == MB_TRUTH_MICROFACET) {
		mb_brdf_eval_lights(&m->base, R, o, n, dirs, footprint, rgb);
		return;
	}
	if (m->have_base)
		mb_brdf_eval_lights(&m->base, R, o, n, dirs, footprint, rgb);
	else
		memset(rgb, 0, 3 * n * sizeof *rgb);
	mb_frame_to_local(R, o, lo);
	float *tmp = NULL;
	if (m->coat.ndf.lev[0] || m->table)
		tmp = mb_mallocarray(3 * n + 3, sizeof *tmp);
	if (m->t.kind == MB_TRUTH_CLEARCOAT) {
		for (size_t k = 0; k < n; k++) {
			double li[3];
			mb_frame_to_local(R, dirs + 3 * k, li);
			double tr = coat_transmission(m, lo, li);
			for (int c = 0; c < 3; c++)
				rgb[3 * k + c] = (float)(rgb[3 * k + c] * tr);
		}
		if (m->coat.ndf.lev[0]) {
			mb_brdf_eval_lights(&m->coat, R, o, n, dirs, footprint, tmp);
			for (size_t k = 0; k < 3 * n; k++)
				rgb[k] += tmp[k];
		}
	}
	if (m->table) {
		mb_measured_eval_lights(m->table, R, o, n, dirs, footprint, tmp);
		for (size_t k = 0; k < 3 * n; k++)
			rgb[k] += tmp[k];
	}
	if (have_extras(m))
		for (size_t k = 0; k < n; k++) {
			double e[3] = { 0, 0, 0 };
			extras_cap(m, lo, dirs + 3 * k, footprint, e);
			for (int c = 0; c < 3; c++)
				rgb[3 * k + c] = (float)(rgb[3 * k + c] + e[c]);
		}
	free(tmp);
}

/* ---- the BRDF vector ---- */

/* the sub-cell centre (si, sj) of an s x s split of light cell k */
static void
sub_dir(int ni, size_t k, int s, int si, int sj, double d[3])
{
	int i = (int)(k % (size_t)ni), j = (int)(k / (size_t)ni);
	mb_sc_to_dir((i + (si + 0.5) / s) / ni, (j + (sj + 0.5) / s) / ni, d);
}

/* What a vector element sums over the sub-cells of light cell k for view o
 * (lo: o in the model's frame), added to acc. */
struct cell_sum {
	void (*add)(const struct cell_sum *c, const double *o, const double lo[3], size_t k,
		double acc[3]);
	const struct mb_truth_model *m;
	const double *R;
	int ni, s;        /* light grid side; s x s sub-cells */
	double fp;        /* footprint of a microfacet read */
	const double *li; /* local sub-cell directions of every light cell */
};

/* out[a, k] += o_z l_z (the sum over cell k's s x s sub-cells) / s^2 */
static void
add_cells(const struct mb_brdfvec *v, const struct cell_sum *c, float *out)
{
	size_t nl = (size_t)v->ni * v->ni, nv = (size_t)v->no * v->no;
	for (size_t a = 0; a < nv; a++) {
		const double *o = v->views + 3 * a;
		double lo[3];
		mb_frame_to_local(c->R, o, lo);
		for (size_t k = 0; k < nl; k++) {
			double acc[3] = { 0, 0, 0 }, w = o[2] * v->lights[3 * k + 2];
			c->add(c, o, lo, k, acc);
			for (int q = 0; q < 3; q++)
				out[3 * (a * nl + k) + q] += (float)(w * acc[q] / (c->s * c->s));
		}
	}
}

/* base (through the coat) and coat, each read at the footprint */
static void
microfacet_cell(
	const struct cell_sum *c, const double *o, const double lo[3], size_t k, double acc[3])
{
	for (int sj = 0; sj < c->s; sj++)
		for (int si = 0; si < c->s; si++) {
			double i[3], b[3];
			sub_dir(c->ni, k, c->s, si, sj, i);
			microfacet_part(c->m, c->R, o, lo, i, c->fp, b);
			for (int q = 0; q < 3; q++)
				acc[q] += b[q];
		}
}

static void
extras_cell(const struct cell_sum *c, const double *o, const double lo[3], size_t k, double acc[3])
{
	(void)o;
	int ns = c->s * c->s;
	for (int q = 0; q < ns; q++)
		extras_local(c->m, lo, c->li + 3 * (k * ns + q), acc);
}

/* base (through the coat) and coat at sb x sb sub-cells, each read at
 * footprint fp, added to out */
static void
vec_microfacet(
	const struct mb_truth_model *m, const struct mb_brdfvec *v, int sb, double fp, float *out)
{
	struct cell_sum c = {
		.add = microfacet_cell, .m = m, .R = model_frame(m), .ni = v->ni, .s = sb, .fp = fp
	};
	add_cells(v, &c, out);
}

static void
vec_extras(const struct mb_truth_model *m, const struct mb_brdfvec *v, int se, float *out)
{
	const double *R = model_frame(m);
	size_t nl = (size_t)v->ni * v->ni;
	double *li = mb_mallocarray(nl * se * se * 3, sizeof *li);

	/* the light side once: local sub-cell directions */
	for (size_t k = 0; k < nl; k++)
		for (int sj = 0; sj < se; sj++)
			for (int si = 0; si < se; si++) {
				double d[3];
				sub_dir(v->ni, k, se, si, sj, d);
				mb_frame_to_local(R, d, li + 3 * ((k * se + sj) * se + si));
			}
	struct cell_sum c = { .add = extras_cell, .m = m, .R = R, .ni = v->ni, .s = se, .li = li };
	add_cells(v, &c, out);
	free(li);
}

void
mb_truth_vec_sub(const struct mb_truth_model *m, const struct mb_brdfvec *v, int sub_base,
	int sub_extra, float *out)
{
	const double *R = model_frame(m);
	int k = m->t.kind;

	if (k == MB_TRUTH_MICROFACET && sub_base == 0) {
		mb_brdfvec_fill(v, &m->base, R, out);
		return;
	}
	memset(out, 0, v->size * sizeof *out);
	if (sub_base == 0 && k != MB_TRUTH_CLEARCOAT) {
		if (m->have_base)
			mb_brdfvec_fill(v, &m->base, R, out);
	} else if (m->have_base || m->coat.ndf.lev[0]) {
		int sb = sub_base ? sub_base : MB_BRDFVEC_SUB;
		double fp = sub_base ? v->footprint / ((double)sb * sb) : v->footprint;
		vec_microfacet(m, v, sb, fp, out);
	}
	if (m->table) {
		const float *cached = NULL;
		float *tmp = NULL;
		if (!R && sub_extra == 0)
			cached = mb_truth_lib_vec(m->lib, (int)m->t.param[0], v);
		if (!cached) {
			tmp = mb_mallocarray(v->size, sizeof *tmp);
			mb_measured_vec(v, m->table, R, sub_extra, tmp);
			cached = tmp;
		}
		for (size_t q = 0; q < v->size; q++)
			out[q] += cached[q];
		free(tmp);
	}
	if (have_extras(m)) {
		int se = sub_extra;
		if (se <= 0) {
			se = (int)ceil(sqrt(v->footprint) / (MB_TRUTH_VEC_SPACING * m->lobe));
			if (se < MB_TRUTH_VEC_SUB_MIN)
				se = MB_TRUTH_VEC_SUB_MIN;
		}
		if (se > MB_TRUTH_VEC_SUB_MAX)
			se = MB_TRUTH_VEC_SUB_MAX;
		vec_extras(m, v, se, out);
	}
}

void
mb_truth_vec(const struct mb_truth_model *m, const struct mb_brdfvec *v, float *out)
{
	mb_truth_vec_sub(m, v, 0, 0, out);
}
