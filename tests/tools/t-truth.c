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
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"
#include "brdf/mb-truth.h"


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

	mbs_need_reals(&lights->hdr, "VIEW", view, 3, lp);
	if (keys->n != ntex)
		mb_die("%s: %zu records, truth has %zu", kp, keys->n, ntex);
	for (int j = 0; j < n; j++)
		mbs_get_f32(fr, mbs_table_record(lights, j), rad + 3 * cells * j);
	for (size_t p = 0; p < sizeof picks / sizeof picks[0]; p++) {
		size_t x = picks[p] % ntex;
		struct mb_truth t;
		struct mb_brdf b;
		double *sum = mb_calloc(3 * (size_t)n, sizeof *sum);
		load_truth(truth, x, &t);
		mb_truth_brdf(&t, tres, &b);
		for (int jv = 0; jv < r; jv++)
			for (int iu = 0; iu < r; iu++) {
				double d[3], rgb[3];
				size_t q = (size_t)jv * r + iu;
				mb_sc_to_dir((iu + 0.5) / r, (jv + 0.5) / r, d);
				mb_brdf_eval(&b, NULL, view, d, footprint, rgb);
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
		mb_brdf_free(&b);
		free(sum);
	}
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

int
main(int argc, char **argv)
{
	mb_init(argc, argv, "t-truth keys|diffuse DIR | power FILE | env OUT W H VALUE");
	if (argc == 3 && strcmp(argv[1], "keys") == 0)
		return keys_check(argv[2]);
	if (argc == 3 && strcmp(argv[1], "diffuse") == 0)
		return diffuse_check(argv[2]);
	if (argc == 3 && strcmp(argv[1], "power") == 0)
		return power_check(argv[2]);
	if (argc == 6 && strcmp(argv[1], "env") == 0)
		return make_env(argv[2], (int)mb_opt_int(argv[3], 1, 4096, "W"),
			(int)mb_opt_int(argv[4], 1, 4096, "H"),
			mb_opt_real(argv[5], 0, 1e9, "VALUE"));
	mb_usage();
}
