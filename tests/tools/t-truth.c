/*
 * t-truth - independent checks of mb-synth's outputs, for tests/mb-synth.test.
 *
 *   t-truth keys DIR         brute-force eq. 2 for a few texels: every light
 *                            cell evaluated by mb_brdf_eval (not the batched
 *                            slice), summed in double; prints max_relerr
 *   t-truth diffuse DIR      key / (rho_d pi E) - 1 over all texels and
 *                            channels (E = ENV_SCALE); prints max_diffuse_err
 *                            and cosine_err, the quadrature error of
 *                            sum cos(centre) 2pi/r^2 against pi
 *   t-truth power FILE       for every disk wholly above the horizon, the
 *                            light's power sum L 2pi/r^2 against
 *                            DISK_RADIANCE 2pi (1 - cos DISK_RADIUS);
 *                            prints checked and max_power_err
 *   t-truth env OUT W H V    a uniform W x H map of radiance V (any format)
 *   t-truth check FILE       every texel of a truth of any kind: reciprocity
 *                            (max |b(o,i) - b(i,o)| / max |b|, 2000 random
 *                            pairs), directional albedo (max over 40 views,
 *                            128 x 128 light cells) and the BRDF vector's
 *                            convergence (default against 4x the
 *                            sub-samples); one line a texel, then
 *                            recip_max, albedo_max, vec_conv_max
 *   t-truth identity         kinds that reduce to the base: Oren-Nayar sigma
 *                            0, a zero coat, a fabric without sheen or
 *                            retro-reflection, against the microfacet base
 *                            (max relative difference of point values and
 *                            of the BRDF vector)
 *   t-truth measured OUT     writes a measured table (mbmeasured.5) from a
 *                            fabric-kind truth (a velvet: sheen,
 *                            retro-reflection and a diffuse), below-horizon
 *                            bins unmeasured
 *   t-truth measured-err OUT ...and the table's BRDF vector against the
 *                            analytic one's: prints measured_vec_err
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"
#include "brdf/mb-truth.h"
#include "brdf/mb-measured.h"


static void
load_truth(const struct mbs_table *t, size_t k, struct mb_truth *out)
{
	struct mb_truth_fields f;
	const char *err;
	mb_truth_find_fields(&f, &t->hdr, t->name);
	if ((err = mb_truth_get(out, &f, mbs_table_record(t, k))))
		mb_die("%s: record %zu: %s", t->name, k + 1, err);
}

static int
keys_check(const char *dir)
{
	char *tp = mb_path_join(dir, "truth.mbs"), *lp = mb_path_join(dir, "lights.mbs"),
	     *kp = mb_path_join(dir, "keys.mbs");
	struct mbs_table *truth = mbs_load_table(tp), *lights = mbs_load_table(lp),
			 *keys = mbs_load_table(kp);
	int r = (int)mbs_need_int(&lights->hdr, "LIGHT_RES", 1, 256, lp);
	int n = (int)lights->n, tres = mb_truth_res(&truth->hdr, tp);
	size_t cells = (size_t)r * r, ntex = truth->n;
	const struct mbs_field *fr = mbs_need_field(&lights->hdr, "radiance", 3 * cells, lp);
	const struct mbs_field *fk = mbs_need_field(&keys->hdr, "key", 3 * (size_t)n, kp);
	double view[3], worst = 0, footprint = 2 * MB_PI / (double)cells;
	float *rad = mb_mallocarray(3 * cells * n, sizeof(float)),
	      *key = mb_mallocarray(3 * (size_t)n, sizeof(float));
	size_t picks[] = { 0, ntex / 3, ntex / 2 + 1, (2 * ntex) / 3 + 5, ntex - 1 };
	struct mb_truth_fields tf;
	mb_truth_find_fields(&tf, &truth->hdr, tp);
	struct mb_truth_lib *lib = tf.nmeasured ? mb_truth_lib_open(&truth->hdr, tp) : NULL;

	mbs_need_reals(&lights->hdr, "VIEW", view, 3, lp);
	if (keys->n != ntex)
		mb_die("%s: %zu records, truth has %zu", kp, keys->n, ntex);
	for (int j = 0; j < n; j++)
		mbs_get_f32(fr, mbs_table_record(lights, j), rad + 3 * cells * j);
	for (size_t p = 0; p < sizeof picks / sizeof picks[0]; p++) {
		size_t x = picks[p] % ntex;
		struct mb_truth t;
		struct mb_truth_model b;
		double *sum = mb_calloc(3 * (size_t)n, sizeof *sum);
		load_truth(truth, x, &t);
		mb_truth_prepare(&b, &t, lib, tres);
		for (int jv = 0; jv < r; jv++)
			for (int iu = 0; iu < r; iu++) {
				double d[3], rgb[3];
				size_t q = (size_t)jv * r + iu;
				mb_sc_to_dir((iu + 0.5) / r, (jv + 0.5) / r, d);
				mb_truth_eval(&b, view, d, footprint, rgb);
				for (int j = 0; j < n; j++)
					for (int c = 0; c < 3; c++)
						sum[3 * j + c] += rgb[c] * d[2] *
							rad[3 * cells * j + 3 * q + c] * footprint;
			}
		mbs_get_f32(fk, mbs_table_record(keys, x), key);
		for (int q = 0; q < 3 * n; q++) {
			double e = fabs(key[q] - sum[q]) / fmax(fabs(sum[q]), 1e-6);
			if (e > worst)
				worst = e;
		}
		mb_truth_model_free(&b);
		free(sum);
	}
	mb_truth_lib_free(lib);
	printf("max_relerr %.3g\n", worst);
	free(rad);
	free(key);
	free(tp);
	free(lp);
	free(kp);
	mbs_free_table(truth);
	mbs_free_table(lights);
	mbs_free_table(keys);
	return 0;
}

static int
diffuse_check(const char *dir)
{
	char *tp = mb_path_join(dir, "truth.mbs"), *kp = mb_path_join(dir, "keys.mbs");
	struct mbs_table *truth = mbs_load_table(tp), *keys = mbs_load_table(kp);
	int r = (int)mbs_need_int(&keys->hdr, "LIGHT_RES", 1, 256, kp);
	int n = (int)mbs_need_int(&keys->hdr, "N", 1, 100000, kp);
	double e = mbs_need_real(&keys->hdr, "ENV_SCALE", 0, 1e9, kp), worst = 0, cosum = 0;
	const struct mbs_field *fk = mbs_need_field(&keys->hdr, "key", 3 * (size_t)n, kp);
	float *key = mb_mallocarray(3 * (size_t)n, sizeof(float));

	for (size_t x = 0; x < truth->n; x++) {
		struct mb_truth t;
		load_truth(truth, x, &t);
		mbs_get_f32(fk, mbs_table_record(keys, x), key);
		for (int q = 0; q < 3 * n; q++) {
			double want = t.rho_d[q % 3] * MB_PI * e, err = fabs(key[q] / want - 1);
			if (err > worst)
				worst = err;
		}
	}
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++) {
			double d[3];
			mb_sc_to_dir((i + 0.5) / r, (j + 0.5) / r, d);
			cosum += d[2] * 2 * MB_PI / ((double)r * r);
		}
	printf("max_diffuse_err %.9g\ncosine_err %.9g\n", worst, fabs(cosum / MB_PI - 1));
	free(key);
	free(tp);
	free(kp);
	mbs_free_table(truth);
	mbs_free_table(keys);
	return 0;
}

static int
power_check(const char *path)
{
	struct mbs_table *t = mbs_load_table(path);
	int r = (int)mbs_need_int(&t->hdr, "LIGHT_RES", 1, 256, path);
	double rad = mbs_need_real(&t->hdr, "DISK_RADIUS", 0, MB_PI, path);
	double edge = mbs_need_real(&t->hdr, "DISK_EDGE", 0, MB_PI, path);
	double l0 = mbs_need_real(&t->hdr, "DISK_RADIANCE", 0, 1e12, path), worst = 0;
	size_t cells = (size_t)r * r;
	const struct mbs_field *fr = mbs_need_field(&t->hdr, "radiance", 3 * cells, path);
	const struct mbs_field *fc = mbs_need_field(&t->hdr, "centre", 3, path);
	float *v = mb_mallocarray(3 * cells, sizeof(float)), c[3];
	int checked = 0;

	for (size_t j = 0; j < t->n; j++) {
		double sum[3] = { 0, 0, 0 }, want = l0 * 2 * MB_PI * (1 - cos(rad));
		mbs_get_f32(fc, mbs_table_record(t, j), c);
		if (asin(c[2]) < rad + edge)
			continue; /* the horizon cuts this disk */
		mbs_get_f32(fr, mbs_table_record(t, j), v);
		for (size_t q = 0; q < cells; q++)
			for (int ch = 0; ch < 3; ch++)
				sum[ch] += v[3 * q + ch] * 2 * MB_PI / (double)cells;
		for (int ch = 0; ch < 3; ch++)
			if (fabs(sum[ch] / want - 1) > worst)
				worst = fabs(sum[ch] / want - 1);
		checked++;
	}
	printf("checked %d\nmax_power_err %.3g\n", checked, worst);
	free(v);
	mbs_free_table(t);
	return 0;
}

static int
make_env(const char *out, int w, int h, double value)
{
	struct mb_image img;
	mb_image_alloc(&img, w, h, 3, NULL);
	for (size_t k = 0; k < (size_t)w * h * 3; k++)
		img.pixels[k] = (float)value;
	mb_image_save(out, &img, NULL);
	mb_image_free(&img);
	return 0;
}

/* ---- kinds ---- */

static void
random_dir(struct mb_rng *r, double d[3])
{
	mb_sc_to_dir(mb_rng_uniform(r), mb_rng_uniform(r), d);
}

static double
recip_err(const struct mb_truth_model *m)
{
	struct mb_rng r;
	double worst = 0, top = 0;
	mb_rng_seed(&r, 7);
	for (int k = 0; k < 2000; k++) {
		double o[3], i[3], a[3], b[3];
		random_dir(&r, o);
		random_dir(&r, i);
		mb_truth_eval(m, o, i, 0, a);
		mb_truth_eval(m, i, o, 0, b);
		for (int c = 0; c < 3; c++) {
			worst = fmax(worst, fabs(a[c] - b[c]));
			top = fmax(top, fmax(fabs(a[c]), fabs(b[c])));
		}
	}
	return top > 0 ? worst / top : 0;
}

/* the largest directional albedo over views from 0 to 87.75 degrees along
 * two azimuths, by 128 x 128 equal-area light cells */
static double
albedo_max(const struct mb_truth_model *m)
{
	const int n = 128;
	size_t cells = (size_t)n * n;
	double *dirs = mb_mallocarray(3 * cells, sizeof *dirs), worst = 0, fp = 2 * MB_PI / cells;
	float *rgb = mb_mallocarray(3 * cells, sizeof *rgb);
	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++)
			mb_sc_to_dir((i + 0.5) / n, (j + 0.5) / n, dirs + 3 * ((size_t)j * n + i));
	for (int v = 0; v < 40; v++) {
		double th = (v % 20) * 4.5 * MB_PI / 180 + 0.01, ph = v < 20 ? 0 : 2.0;
		double o[3] = { sin(th) * cos(ph), sin(th) * sin(ph), cos(th) }, a[3] = { 0, 0, 0 };
		mb_truth_eval_lights(m, o, cells, dirs, fp, rgb);
		for (size_t k = 0; k < cells; k++)
			for (int c = 0; c < 3; c++)
				a[c] += rgb[3 * k + c] * dirs[3 * k + 2] * fp;
		for (int c = 0; c < 3; c++)
			worst = fmax(worst, a[c]);
	}
	free(dirs);
	free(rgb);
	return worst;
}

static int
check_kinds(const char *path)
{
	struct mbs_table *t = mbs_load_table(path);
	struct mb_truth_fields f;
	mb_truth_find_fields(&f, &t->hdr, path);
	int res = mb_truth_res(&t->hdr, path);
	struct mb_truth_lib *lib = f.nmeasured ? mb_truth_lib_open(&t->hdr, path) : NULL;
	struct mb_brdfvec v;
	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	float *a = mb_mallocarray(v.size, sizeof *a), *b = mb_mallocarray(v.size, sizeof *b);
	double rmax = 0, amax = 0, cmax = 0;
	for (size_t k = 0; k < t->n; k++) {
		struct mb_truth tr;
		struct mb_truth_model m;
		load_truth(t, k, &tr);
		mb_truth_prepare(&m, &tr, lib, res);
		double re = recip_err(&m), al = albedo_max(&m);
		/* the reference: 4x the sub-samples per side of the base, coat and
		 * extras (a measured table: 4x its default, capped at 64) */
		mb_truth_vec(&m, &v, a);
		int se = tr.kind == MB_TRUTH_MEASURED ? 4 * mb_measured_sub(m.table, v.ni) : 4 * 8;
		mb_truth_vec_sub(&m, &v, 8, se > 64 ? 64 : se, b);
		double ce = mb_brdfvec_relerr(a, b, v.size);
		printf("texel %zu %s recip %.3g albedo %.4f vec_conv %.3g\n", k,
			mb_truth_kind_name(tr.kind), re, al, ce);
		rmax = fmax(rmax, re);
		amax = fmax(amax, al);
		cmax = fmax(cmax, ce);
		mb_truth_model_free(&m);
	}
	printf("recip_max %.3g\nalbedo_max %.4f\nvec_conv_max %.3g\n", rmax, amax, cmax);
	mb_truth_lib_free(lib);
	mb_brdfvec_free(&v);
	free(a);
	free(b);
	mbs_free_table(t);
	return 0;
}

static void
test_truth(struct mb_truth *t, int kind)
{
	memset(t, 0, sizeof *t);
	t->rho_d[0] = 0.2f, t->rho_d[1] = 0.1f, t->rho_d[2] = 0.05f;
	t->c_s[0] = t->c_s[1] = t->c_s[2] = 0.4f;
	t->ndf.kind = MB_NDF_GGX;
	t->ndf.ax = 0.15, t->ndf.ay = 0.3, t->ndf.angle = 0.4;
	mb_truth_set_eta(t, 1.5);
	double n[3] = { 0.1, -0.2, 1 };
	mb_truth_set_normal(t, n);
	t->kind = kind;
}

/* max relative difference of a kind reducing to its base, in point values
 * (40000 random pairs) and BRDF vectors */
static void
identity_one(const char *name, const struct mb_truth *t, const struct mb_truth *base)
{
	struct mb_truth_model a, b;
	struct mb_brdfvec v;
	struct mb_rng r;
	double worst = 0;
	mb_truth_prepare(&a, t, NULL, 64);
	mb_truth_prepare(&b, base, NULL, 64);
	mb_rng_seed(&r, 3);
	for (int k = 0; k < 40000; k++) {
		double o[3], i[3], x[3], y[3];
		random_dir(&r, o);
		random_dir(&r, i);
		mb_truth_eval(&a, o, i, 0.01, x);
		mb_truth_eval(&b, o, i, 0.01, y);
		for (int c = 0; c < 3; c++)
			worst = fmax(worst, fabs(x[c] - y[c]) / fmax(fabs(y[c]), 1e-3));
	}
	mb_brdfvec_init(&v, 4, 8);
	float *va = mb_mallocarray(v.size, sizeof *va), *vb = mb_mallocarray(v.size, sizeof *vb);
	mb_truth_vec(&a, &v, va);
	mb_truth_vec(&b, &v, vb);
	printf("%s_point_err %.3g\n%s_vec_err %.3g\n", name, worst, name,
		mb_brdfvec_relerr(va, vb, v.size));
	free(va);
	free(vb);
	mb_brdfvec_free(&v);
	mb_truth_model_free(&a);
	mb_truth_model_free(&b);
}

static int
identity(void)
{
	struct mb_truth base, t;
	test_truth(&base, MB_TRUTH_MICROFACET);
	test_truth(&t, MB_TRUTH_OREN_NAYAR); /* sigma 0 */
	identity_one("oren_nayar_sigma0", &t, &base);
	test_truth(&t, MB_TRUTH_CLEARCOAT);
	t.param[0] = 0, t.param[1] = 0.03f, t.param[2] = 1.5f;
	identity_one("clearcoat_zero", &t, &base);
	test_truth(&t, MB_TRUTH_FABRIC);
	t.param[3] = 0.3f, t.param[5] = 10;
	identity_one("fabric_zero", &t, &base);
	/* Lambertian: Oren-Nayar sigma 0 with no specular is rho_d */
	test_truth(&t, MB_TRUTH_OREN_NAYAR);
	t.c_s[0] = t.c_s[1] = t.c_s[2] = 0;
	struct mb_truth_model m;
	struct mb_rng r;
	double worst = 0;
	mb_truth_prepare(&m, &t, NULL, 32);
	mb_rng_seed(&r, 5);
	for (int k = 0; k < 10000; k++) {
		double o[3], i[3], x[3];
		random_dir(&r, o);
		random_dir(&r, i);
		double lo[3], li[3];
		mb_frame_to_local(mb_truth_frame(&t), o, lo);
		mb_frame_to_local(mb_truth_frame(&t), i, li);
		mb_truth_eval(&m, o, i, 0, x);
		for (int c = 0; c < 3; c++) {
			double want = lo[2] > 0 && li[2] > 0 ? t.rho_d[c] : 0;
			worst = fmax(worst, fabs(x[c] - want) / t.rho_d[c]);
		}
	}
	printf("oren_nayar_lambert_err %.3g\n", worst);
	mb_truth_model_free(&m);
	return 0;
}

/* a velvet as a fabric-kind truth (flat) */
static void
velvet_truth(struct mb_truth *t)
{
	memset(t, 0, sizeof *t);
	t->rho_d[0] = (float)(0.3 / MB_PI), t->rho_d[1] = (float)(0.15 / MB_PI);
	t->rho_d[2] = (float)(0.1 / MB_PI);
	t->ndf.kind = MB_NDF_GGX;
	t->ndf.ax = t->ndf.ay = 0.5;
	mb_truth_set_eta(t, 1.5);
	double n[3] = { 0, 0, 1 };
	mb_truth_set_normal(t, n);
	t->kind = MB_TRUTH_FABRIC;
	float p[6] = { 0.3f, 0.6f, 0.9f, 0.35f, 0.2f, 6 };
	memcpy(t->param, p, sizeof p);
}

static void
velvet_fn(void *ctx, double th, double td, double pd, double rgb[3])
{
	const struct mb_truth_model *m = ctx;
	double o[3], i[3];
	mb_measured_dirs(th, td, pd, o, i);
	if (o[2] <= 0 || i[2] <= 0) {
		rgb[0] = rgb[1] = rgb[2] = -1; /* unmeasured */
		return;
	}
	mb_truth_eval(m, o, i, 0, rgb);
}

static int
measured_write(const char *out, int check)
{
	struct mb_truth t;
	struct mb_truth_model m;
	const char *why;
	velvet_truth(&t);
	mb_truth_prepare(&m, &t, NULL, 64);
	if (!check) {
		if ((why = mb_measured_write(out, velvet_fn, &m)))
			mb_die("%s: %s", out, why);
	} else {
		const char *paths[1] = { out };
		struct mb_truth_lib *lib = mb_truth_lib_new(1, paths);
		struct mb_truth mt = t;
		struct mb_truth_model mm;
		struct mb_brdfvec v;
		memset(mt.rho_d, 0, sizeof mt.rho_d);
		mt.kind = MB_TRUTH_MEASURED;
		memset(mt.param, 0, sizeof mt.param);
		mb_truth_prepare(&mm, &mt, lib, 64);
		mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
		float *a = mb_mallocarray(v.size, sizeof *a),
		      *b = mb_mallocarray(v.size, sizeof *b);
		mb_truth_vec(&mm, &v, a);
		mb_truth_vec(&m, &v, b);
		printf("measured_vec_err %.3g\n", mb_brdfvec_relerr(a, b, v.size));
		free(a);
		free(b);
		mb_brdfvec_free(&v);
		mb_truth_model_free(&mm);
		mb_truth_lib_free(lib);
	}
	mb_truth_model_free(&m);
	return 0;
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv,
		"t-truth keys|diffuse DIR | power FILE | env OUT W H VALUE | check FILE | identity "
		"| measured|measured-err OUT");
	if (argc == 3 && strcmp(argv[1], "keys") == 0)
		return keys_check(argv[2]);
	if (argc == 3 && strcmp(argv[1], "diffuse") == 0)
		return diffuse_check(argv[2]);
	if (argc == 3 && strcmp(argv[1], "power") == 0)
		return power_check(argv[2]);
	if (argc == 3 && strcmp(argv[1], "check") == 0)
		return check_kinds(argv[2]);
	if (argc == 2 && strcmp(argv[1], "identity") == 0)
		return identity();
	if (argc == 3 && strcmp(argv[1], "measured") == 0)
		return measured_write(argv[2], 0);
	if (argc == 3 && strcmp(argv[1], "measured-err") == 0)
		return measured_write(argv[2], 1);
	if (argc == 6 && strcmp(argv[1], "env") == 0)
		return make_env(argv[2], (int)mb_opt_int(argv[3], 1, 4096, "W"),
			(int)mb_opt_int(argv[4], 1, 4096, "H"),
			mb_opt_real(argv[5], 0, 1e9, "VALUE"));
	mb_usage();
}
