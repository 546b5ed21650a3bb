/*
 * t-measured - checks of the measured-BRDF tables (lib/brdf/measured.c,
 * formats/mbmeasured.5), driven by tests/measured.test.  Figures are
 * "name value" lines; the script holds the limits and their reasons.
 *
 *   t-measured lambert FILE A        write a Lambertian of albedo A (grey;
 *                                    below-horizon nodes unmeasured)
 *   t-measured ggx FILE ALPHA ETA    write mb's microfacet model: GGX of
 *                                    ALPHA, dielectric Fresnel ETA, coloured
 *                                    c_s and a small diffuse term
 *   t-measured holes FILE            write a table of known unmeasured bins
 *   t-measured load FILE             load; print unmeasured, unfilled, the
 *                                    value at normal incidence
 *   t-measured lambert-err FILE A    point and vector errors against A / pi
 *   t-measured ggx-err FILE ALPHA ETA  point and vector errors against the
 *                                    model the file was written from
 *   t-measured holes-check FILE      the fill of the unmeasured bins
 *   t-measured recip FILE            eval(o,i) against eval(i,o), a frame
 *   t-measured lights FILE           mb_measured_eval_lights: footprint 0
 *                                    against eval, footprints against Monte
 *                                    Carlo cone averages
 *   t-measured converge FILE REF SUB...  the vector at the default sub and at
 *                                    each SUB against that at sub REF
 *   t-measured bad KIND FILE         a broken file: short, dims, huge,
 *                                    truncated, trailing, nan, inf
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"
#include "brdf/mb-measured.h"

#define PAIRS 200000 /* random direction pairs of the point checks */

static void
load(struct mb_measured *m, const char *path)
{
	const char *err = mb_measured_load(m, path);
	if (err)
		mb_die("%s: %s", path, err);
}

static void
save(const char *path, mb_measured_fn *f, void *ctx)
{
	const char *err = mb_measured_write(path, f, ctx);
	if (err)
		mb_die("%s: %s", path, err);
}

static double
real_arg(const char *s, double min, double max, const char *what)
{
	return mb_opt_real(s, min, max, what);
}

/* a direction uniform over the upper hemisphere's solid angle */
static void
hemi(struct mb_rng *r, double d[3])
{
	double z = mb_rng_uniform(r), phi = 2 * MB_PI * mb_rng_uniform(r), s = sqrt(1 - z * z);
	d[0] = s * cos(phi);
	d[1] = s * sin(phi);
	d[2] = z;
}

static int
cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return x < y ? -1 : x > y;
}

/* the q-quantile of n values (sorted in place) */
static double
quantile(double *v, size_t n, double q)
{
	qsort(v, n, sizeof *v, cmp_double);
	return v[(size_t)(q * (double)(n - 1))];
}

/* ---- tables written from functions ---- */

static void
lambert_fn(void *ctx, double th, double td, double pd, double rgb[3])
{
	double o[3], i[3], a = *(const double *)ctx;
	mb_measured_dirs(th, td, pd, o, i);
	for (int c = 0; c < 3; c++)
		rgb[c] = o[2] > 0 && i[2] > 0 ? a / MB_PI : -1;
}

static void
ggx_model(struct mb_brdf *b, double alpha, double eta)
{
	struct mb_ndf_param p = { MB_NDF_GGX, alpha, alpha, 0, 0 };
	const float rho_d[3] = { 0.02f, 0.03f, 0.05f }, c_s[3] = { 0.7f, 0.5f, 0.35f };
	mb_brdf_analytic(b, MB_NDF_RES_DEFAULT, &p, rho_d, c_s, eta);
}

static void
model_fn(void *ctx, double th, double td, double pd, double rgb[3])
{
	double o[3], i[3];
	mb_measured_dirs(th, td, pd, o, i);
	if (o[2] > 0 && i[2] > 0)
		mb_brdf_eval(ctx, NULL, o, i, 0, rgb);
	else
		rgb[0] = rgb[1] = rgb[2] = -1;
}

/*
 * holes: row (jh, jd) = (10, 20) has R measured only at phi_d bins 10 (1.0)
 * and 50 (2.0); row (30, 40) none in any channel; everything else is 0.5
 * (R), 0.25 (G), 0.125 (B), and G is unmeasured at (10, 20, 100) alone.
 */
static void
holes_fn(void *ctx, double th, double td, double pd, double rgb[3])
{
	int jh = (int)lround(sqrt(th / (MB_PI / 2)) * MB_MEASURED_NH);
	int jd = (int)lround(td / (MB_PI / 2) * MB_MEASURED_ND);
	int jp = (int)lround(pd / MB_PI * MB_MEASURED_NP);
	(void)ctx;
	rgb[0] = 0.5;
	rgb[1] = 0.25;
	rgb[2] = 0.125;
	if (jh == 10 && jd == 20) {
		rgb[0] = jp == 10 ? 1.0 : jp == 50 ? 2.0 : -1;
		if (jp == 100)
			rgb[1] = -1;
	}
	if (jh == 30 && jd == 40)
		rgb[0] = rgb[1] = rgb[2] = -1;
}

static double
node_value(const struct mb_measured *m, int jh, int jd, int jp, int c)
{
	return m->v[3 * (((size_t)jh * MB_MEASURED_ND + jd) * MB_MEASURED_NP + jp) + c];
}

static void
cmd_holes_check(const char *path)
{
	struct mb_measured m;
	/* R of row (10, 20): nearest of bins 10 and 50, cyclically; equally
	 * near (30, and 120 at 70 from both): their mean, 1.5 */
	static const struct {
		int jp;
		double want;
	} r[] = { { 10, 1 }, { 50, 2 }, { 0, 1 }, { 20, 1 }, { 29, 1 }, { 30, 1.5 }, { 31, 2 },
		{ 100, 2 }, { 119, 2 }, { 120, 1.5 }, { 121, 1 }, { 179, 1 } };
	double worst = 0;

	load(&m, path);
	for (size_t k = 0; k < sizeof r / sizeof *r; k++)
		worst = fmax(worst, fabs(node_value(&m, 10, 20, r[k].jp, 0) - r[k].want));
	/* G at (10, 20, 100): its neighbours' 0.25; row (30, 40): 0 */
	worst = fmax(worst, fabs(node_value(&m, 10, 20, 100, 1) - 0.25));
	for (int jp = 0; jp < MB_MEASURED_NP; jp++)
		for (int c = 0; c < 3; c++)
			worst = fmax(worst, fabs(node_value(&m, 30, 40, jp, c)));
	printf("holes_unmeasured %zu\n", m.unmeasured);
	printf("holes_unfilled %zu\n", m.unfilled);
	printf("holes_max_err %.3g\n", worst);
	mb_measured_free(&m);
}

/* ---- comparisons ---- */

/* the BRDF vector of a function of directions, sampled as mb_measured_vec */
typedef void eval_fn(const void *ctx, const double o[3], const double i[3], double rgb[3]);

static void
brute_vec(const struct mb_brdfvec *v, int sub, eval_fn *f, const void *ctx, float *out)
{
	size_t nl = (size_t)v->ni * v->ni, ns = (size_t)sub * sub;

	for (int a = 0; a < v->no * v->no; a++) {
		const double *o = v->views + 3 * a;
		for (int jv = 0; jv < v->ni; jv++)
			for (int iu = 0; iu < v->ni; iu++) {
				size_t k = (size_t)jv * v->ni + iu;
				double s[3] = { 0, 0, 0 },
				       w = o[2] * v->lights[3 * k + 2] / (double)ns;
				for (int sj = 0; sj < sub; sj++)
					for (int si = 0; si < sub; si++) {
						double i[3], rgb[3];
						mb_sc_to_dir((iu + (si + 0.5) / sub) / v->ni,
							(jv + (sj + 0.5) / sub) / v->ni, i);
						f(ctx, o, i, rgb);
						for (int c = 0; c < 3; c++)
							s[c] += rgb[c];
					}
				for (int c = 0; c < 3; c++)
					out[3 * (a * nl + k) + c] = (float)(w * s[c]);
			}
	}
}

static void
eval_model(const void *ctx, const double o[3], const double i[3], double rgb[3])
{
	mb_brdf_eval(ctx, NULL, o, i, 0, rgb);
}

static void
eval_lambert(const void *ctx, const double o[3], const double i[3], double rgb[3])
{
	double a = *(const double *)ctx;
	for (int c = 0; c < 3; c++)
		rgb[c] = o[2] > 0 && i[2] > 0 ? a / MB_PI : 0;
}

static void
eval_nearest(const void *ctx, const double o[3], const double i[3], double rgb[3])
{
	const struct mb_measured *m = ctx;
	double th, td, pd;
	int jh, jd, jp;

	if (!(o[2] > 0 && i[2] > 0)) {
		rgb[0] = rgb[1] = rgb[2] = 0;
		return;
	}
	/* the database reader's lookup: the bin the angles fall in */
	mb_measured_angles(o, i, &th, &td, &pd);
	jh = (int)(sqrt(th / (MB_PI / 2)) * MB_MEASURED_NH);
	jd = (int)(td / (MB_PI / 2) * MB_MEASURED_ND);
	jp = (int)(pd / MB_PI * MB_MEASURED_NP);
	jh = jh < MB_MEASURED_NH ? jh : MB_MEASURED_NH - 1;
	jd = jd < MB_MEASURED_ND ? jd : MB_MEASURED_ND - 1;
	jp = jp < MB_MEASURED_NP ? jp : MB_MEASURED_NP - 1;
	for (int c = 0; c < 3; c++)
		rgb[c] = node_value(m, jh, jd, jp, c);
}

/* |a - b| / b, the worst channel */
static double
relerr3(const double a[3], const double b[3])
{
	double e = 0;
	for (int c = 0; c < 3; c++)
		e = fmax(e, fabs(a[c] - b[c]) / fmax(fabs(b[c]), 1e-30));
	return e;
}

static void
cmd_lambert_err(const char *path, double albedo)
{
	struct mb_measured m;
	struct mb_brdfvec v;
	struct mb_rng r;
	double worst = 0;
	float *a, *b;

	load(&m, path);
	mb_rng_seed(&r, 15);
	for (int k = 0; k < PAIRS; k++) {
		double o[3], i[3], got[3], want[3];
		hemi(&r, o);
		hemi(&r, i);
		mb_measured_eval(&m, o, i, got);
		eval_lambert(&albedo, o, i, want);
		worst = fmax(worst, relerr3(got, want));
	}
	printf("lambert_point_relerr_max %.3g\n", worst);
	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	a = mb_mallocarray(v.size, sizeof(float));
	b = mb_mallocarray(v.size, sizeof(float));
	mb_measured_vec(&v, &m, NULL, 0, a);
	brute_vec(&v, mb_measured_sub(&m, v.ni), eval_lambert, &albedo, b);
	printf("lambert_vec_relerr %.3g\n", mb_brdfvec_relerr(a, b, v.size));
	mb_free_all(2, a, b);
	mb_brdfvec_free(&v);
	mb_measured_free(&m);
}

static void
cmd_ggx_err(const char *path, double alpha, double eta)
{
	struct mb_measured m;
	struct mb_brdf b;
	struct mb_brdfvec v;
	struct mb_rng r;
	double *e70 = mb_mallocarray(PAIRS, sizeof(double)),
	       *eall = mb_mallocarray(PAIRS, sizeof(double));
	double *enear = mb_mallocarray(PAIRS, sizeof(double)), c70 = cos(70 * MB_PI / 180);
	size_t n70 = 0;
	float *got, *want, *near;

	load(&m, path);
	ggx_model(&b, alpha, eta);
	mb_rng_seed(&r, 16);
	for (int k = 0; k < PAIRS; k++) {
		double o[3], i[3], gv[3], wv[3], nv[3];
		hemi(&r, o);
		hemi(&r, i);
		mb_measured_eval(&m, o, i, gv);
		eval_model(&b, o, i, wv);
		eval_nearest(&m, o, i, nv);
		eall[k] = relerr3(gv, wv);
		if (o[2] >= c70 && i[2] >= c70) {
			e70[n70] = eall[k];
			enear[n70++] = relerr3(nv, wv);
		}
	}
	printf("ggx_point_relerr70_median %.3g\n", quantile(e70, n70, 0.5));
	printf("ggx_point_relerr70_p99 %.3g\n", quantile(e70, n70, 0.99));
	printf("ggx_point_relerr70_max %.3g\n", e70[n70 - 1]);
	printf("ggx_point_relerr_median %.3g\n", quantile(eall, PAIRS, 0.5));
	printf("ggx_point_relerr_p99 %.3g\n", quantile(eall, PAIRS, 0.99));
	printf("nearest_point_relerr70_median %.3g\n", quantile(enear, n70, 0.5));
	printf("nearest_point_relerr70_p99 %.3g\n", quantile(enear, n70, 0.99));
	/* the metric: the table's vector against the model's, sampled alike */
	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	got = mb_mallocarray(v.size, sizeof(float));
	want = mb_mallocarray(v.size, sizeof(float));
	near = mb_mallocarray(v.size, sizeof(float));
	mb_measured_vec(&v, &m, NULL, 0, got);
	brute_vec(&v, mb_measured_sub(&m, v.ni), eval_model, &b, want);
	brute_vec(&v, mb_measured_sub(&m, v.ni), eval_nearest, &m, near);
	printf("ggx_vec_relerr %.3g\n", mb_brdfvec_relerr(got, want, v.size));
	printf("nearest_vec_relerr %.3g\n", mb_brdfvec_relerr(near, want, v.size));
	mb_free_all(6, e70, eall, enear, got, want, near);
	mb_brdfvec_free(&v);
	mb_brdf_free(&b);
	mb_measured_free(&m);
}

static void
cmd_load(const char *path)
{
	struct mb_measured m;
	double z[3] = { 0, 0, 1 }, rgb[3];

	load(&m, path);
	mb_measured_eval(&m, z, z, rgb);
	printf("unmeasured %zu\n", m.unmeasured);
	printf("unfilled %zu\n", m.unfilled);
	printf("lobe_deg %.4g\n", m.lobe * 180 / MB_PI);
	printf("default_sub %d\n", mb_measured_sub(&m, MB_BRDFVEC_NI));
	printf("normal_rgb %.9g %.9g %.9g\n", rgb[0], rgb[1], rgb[2]);
	mb_measured_free(&m);
}

static void
cmd_recip(const char *path)
{
	struct mb_measured m;
	struct mb_brdfvec v;
	struct mb_rng r;
	double worst = 0, worst_frame = 0, angle_err = 0, R[9], n[3] = { 0.3, -0.2, 0.93 };
	float *plain, *framed;

	load(&m, path);
	mb_rng_seed(&r, 17);
	mb_frame_make(R, n, 0.7);
	for (int k = 0; k < PAIRS; k++) {
		double o[3], i[3], a[3], b[3], th, td, pd, o2[3], i2[3];
		float fa[3], fb[3];
		hemi(&r, o);
		hemi(&r, i);
		mb_measured_eval(&m, o, i, a);
		mb_measured_eval(&m, i, o, b);
		for (int c = 0; c < 3; c++)
			worst = fmax(worst, fabs(a[c] - b[c]));
		/* framed, through eval_lights: (R o, R i) against (R i, R o) */
		double wo[3], wi[3];
		for (int c = 0; c < 3; c++) {
			wo[c] = R[3 * c] * o[0] + R[3 * c + 1] * o[1] + R[3 * c + 2] * o[2];
			wi[c] = R[3 * c] * i[0] + R[3 * c + 1] * i[1] + R[3 * c + 2] * i[2];
		}
		mb_measured_eval_lights(&m, R, wo, 1, wi, 0, fa);
		mb_measured_eval_lights(&m, R, wi, 1, wo, 0, fb);
		for (int c = 0; c < 3; c++)
			worst_frame = fmax(worst_frame,
				fabs((double)fa[c] - fb[c]) / fmax(fabs(a[c]), 1e-30) *
					(a[c] != 0));
		/* angles -> directions -> angles */
		mb_measured_angles(o, i, &th, &td, &pd);
		mb_measured_dirs(th, td, pd, o2, i2);
		{
			double th2, td2, pd2, dp;
			mb_measured_angles(o2, i2, &th2, &td2, &pd2);
			dp = fabs(pd - pd2);
			dp = fmin(dp, MB_PI - dp);  /* phi_d is cyclic */
			if (td > 1e-6 && th > 1e-6) /* phi_d is undefined at the poles */
				angle_err = fmax(angle_err, dp);
			angle_err = fmax(angle_err, fmax(fabs(th - th2), fabs(td - td2)));
		}
	}
	printf("recip_max_diff %.3g\n", worst);
	printf("recip_frame_relerr %.3g\n", worst_frame);
	printf("angles_roundtrip_err %.3g\n", angle_err);
	/* the vector under the identity frame is the vector without one */
	mb_brdfvec_init(&v, 4, 8);
	plain = mb_mallocarray(v.size, sizeof(float));
	framed = mb_mallocarray(v.size, sizeof(float));
	{
		double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
		mb_measured_vec(&v, &m, NULL, 4, plain);
		mb_measured_vec(&v, &m, I, 4, framed);
	}
	printf("vec_identity_frame_diff %.3g\n", mb_brdfvec_dist2(plain, framed, v.size));
	mb_free_all(2, plain, framed);
	mb_brdfvec_free(&v);
	mb_measured_free(&m);
}

/* the mean of the table over the cone of solid angle f about the unit l
 * (view o), by uniform random points: z uniform over [cos a, 1] */
static void
cap_mc(const struct mb_measured *m, const double o[3], const double l[3], double f, int n,
	struct mb_rng *r, double rgb[3])
{
	double e1[3], e2[3], t[3] = { 1, 0, 0 }, one_minus_cos = f / (2 * MB_PI);

	if (fabs(l[0]) > 0.9)
		t[0] = 0, t[1] = 1;
	/* e1 = t x l normalised, e2 = l x e1 */
	mb_cross3(t, l, e1);
	mb_normalize3(e1);
	mb_cross3(l, e1, e2);
	rgb[0] = rgb[1] = rgb[2] = 0;
	for (int k = 0; k < n; k++) {
		double z = 1 - one_minus_cos * mb_rng_uniform(r),
		       phi = 2 * MB_PI * mb_rng_uniform(r);
		double s = sqrt(fmax(0, 1 - z * z)), d[3], v[3];
		for (int c = 0; c < 3; c++)
			d[c] = s * cos(phi) * e1[c] + s * sin(phi) * e2[c] + z * l[c];
		mb_measured_eval(m, o, d, v);
		for (int c = 0; c < 3; c++)
			rgb[c] += v[c] / n;
	}
}

static void
cmd_lights(const char *path)
{
	struct mb_measured m;
	struct mb_rng r;
	/* a view 30 deg off the normal; lights at its mirror direction, 3 and
	 * 20 deg away from it, and one on the horizon */
	double o[3] = { sin(MB_PI / 6), 0, cos(MB_PI / 6) }, dirs[3 * 4], worst = 0, diff = 0;
	const double fp[2] = { 2 * MB_PI / 256, 2 * MB_PI / 1024 };
	const double off[3] = { 0, 3, 20 };
	float rgb[3 * 4], point[3 * 4];
	double horizon = 0;

	load(&m, path);
	mb_rng_seed(&r, 18);
	for (int k = 0; k < 3; k++) {
		double t = (30 + off[k]) * MB_PI / 180;
		dirs[3 * k] = -sin(t);
		dirs[3 * k + 1] = 0;
		dirs[3 * k + 2] = cos(t);
	}
	dirs[9] = 0.6, dirs[10] = 0.8, dirs[11] = 0;
	mb_measured_eval_lights(&m, NULL, o, 4, dirs, 0, point);
	for (int k = 0; k < 4; k++) {
		double want[3];
		mb_measured_eval(&m, o, dirs + 3 * k, want);
		for (int c = 0; c < 3; c++)
			diff = fmax(diff, fabs(point[3 * k + c] - (float)want[c]));
	}
	for (int f = 0; f < 2; f++) {
		mb_measured_eval_lights(&m, NULL, o, 4, dirs, fp[f], rgb);
		for (int k = 0; k < 4; k++) {
			double want[3];
			cap_mc(&m, o, dirs + 3 * k, fp[f], 1000000, &r, want);
			for (int c = 0; c < 3; c++) {
				double e = fabs(rgb[3 * k + c] - want[c]) / want[c];
				if (k < 3)
					worst = fmax(worst, e);
				else
					horizon = fmax(horizon, e);
			}
		}
	}
	printf("lights_point_diff %.3g\n", diff);
	printf("lights_cap_relerr %.3g\n", worst);
	printf("lights_horizon_relerr %.3g\n", horizon);
	mb_measured_free(&m);
}

static void
cmd_converge(const char *path, int refsub, int nsub, char **subs)
{
	struct mb_measured m;
	struct mb_brdfvec v;
	float *ref, *got;

	load(&m, path);
	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	ref = mb_mallocarray(v.size, sizeof(float));
	got = mb_mallocarray(v.size, sizeof(float));
	mb_measured_vec(&v, &m, NULL, refsub, ref);
	mb_measured_vec(&v, &m, NULL, 0, got);
	printf("default_sub %d\n", mb_measured_sub(&m, v.ni));
	printf("vec_relerr_default %.3g\n", mb_brdfvec_relerr(got, ref, v.size));
	for (int k = 0; k < nsub; k++) {
		int sub = (int)mb_opt_int(subs[k], 1, MB_MEASURED_SUB_MAX, "SUB");
		mb_measured_vec(&v, &m, NULL, sub, got);
		printf("vec_relerr_sub%d %.3g\n", sub, mb_brdfvec_relerr(got, ref, v.size));
	}
	mb_free_all(2, ref, got);
	mb_brdfvec_free(&v);
	mb_measured_free(&m);
}

/* ---- broken files ---- */

static void
put32(FILE *fp, int32_t v)
{
	unsigned char b[4];
	for (int k = 0; k < 4; k++)
		b[k] = (unsigned char)((uint32_t)v >> 8 * k);
	fwrite(b, 1, 4, fp);
}

static void
put64(FILE *fp, double d)
{
	unsigned char b[8];
	uint64_t u;
	memcpy(&u, &d, sizeof u);
	for (int k = 0; k < 8; k++)
		b[k] = (unsigned char)(u >> 8 * k);
	fwrite(b, 1, 8, fp);
}

static void
cmd_bad(const char *kind, const char *path)
{
	FILE *fp = fopen(path, "wb");
	size_t n = 3 * MB_MEASURED_BINS, values = n;
	int32_t dims[3] = { MB_MEASURED_NH, MB_MEASURED_ND, MB_MEASURED_NP };
	double special = 0;
	size_t at = (size_t)-1;

	if (!fp)
		mb_die("%s:", path);
	if (strcmp(kind, "short") == 0) {
		put32(fp, MB_MEASURED_NH);
		put32(fp, MB_MEASURED_ND);
		values = 0;
		goto done;
	} else if (strcmp(kind, "dims") == 0) {
		dims[2] = 360; /* the non-reciprocal variant, at the reciprocal size */
	} else if (strcmp(kind, "huge") == 0) {
		dims[0] = dims[1] = dims[2] = INT32_MAX;
		values = 0;
	} else if (strcmp(kind, "truncated") == 0) {
		values = n - 1;
	} else if (strcmp(kind, "trailing") == 0) {
		values = n + 1;
	} else if (strcmp(kind, "nan") == 0 || strcmp(kind, "inf") == 0) {
		special = kind[0] == 'n' ? NAN : -INFINITY;
		/* G of bin (theta_h 1, theta_d 2, phi_d 3) */
		at = MB_MEASURED_BINS + ((size_t)1 * MB_MEASURED_ND + 2) * MB_MEASURED_NP + 3;
	} else {
		mb_usage();
	}
	for (int k = 0; k < 3; k++)
		put32(fp, dims[k]);
	for (size_t k = 0; k < values; k++)
		put64(fp, k == at ? special : 0.5);
done:
	if (fclose(fp))
		mb_die("%s: write error:", path);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv,
		"t-measured lambert|lambert-err FILE A | lights FILE | ggx|ggx-err FILE ALPHA ETA "
		"| "
		"holes|holes-check|load|recip FILE | converge FILE REF SUB... | bad KIND FILE");
	if (argc < 3)
		mb_usage();
	const char *cmd = argv[1], *path = argv[2];
	if (strcmp(cmd, "lambert") == 0 && argc == 4) {
		double a = real_arg(argv[3], 0, 1, "A");
		save(path, lambert_fn, &a);
	} else if (strcmp(cmd, "ggx") == 0 && argc == 5) {
		struct mb_brdf b;
		ggx_model(
			&b, real_arg(argv[3], 1e-3, 2, "ALPHA"), real_arg(argv[4], 1.01, 3, "ETA"));
		save(path, model_fn, &b);
		mb_brdf_free(&b);
	} else if (strcmp(cmd, "holes") == 0 && argc == 3) {
		save(path, holes_fn, NULL);
	} else if (strcmp(cmd, "load") == 0 && argc == 3) {
		cmd_load(path);
	} else if (strcmp(cmd, "lambert-err") == 0 && argc == 4) {
		cmd_lambert_err(path, real_arg(argv[3], 1e-3, 1, "A"));
	} else if (strcmp(cmd, "ggx-err") == 0 && argc == 5) {
		cmd_ggx_err(path, real_arg(argv[3], 1e-3, 2, "ALPHA"),
			real_arg(argv[4], 1.01, 3, "ETA"));
	} else if (strcmp(cmd, "holes-check") == 0 && argc == 3) {
		cmd_holes_check(path);
	} else if (strcmp(cmd, "recip") == 0 && argc == 3) {
		cmd_recip(path);
	} else if (strcmp(cmd, "lights") == 0 && argc == 3) {
		cmd_lights(path);
	} else if (strcmp(cmd, "converge") == 0 && argc >= 4) {
		cmd_converge(path, (int)mb_opt_int(argv[3], 1, MB_MEASURED_SUB_MAX, "REF"),
			argc - 4, argv + 4);
	} else if (strcmp(cmd, "bad") == 0 && argc == 4) {
		cmd_bad(argv[2], argv[3]);
	} else {
		mb_usage();
	}
	mb_close_stdout();
	return 0;
}
