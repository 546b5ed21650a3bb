/*
 * t-bv - inputs for the tests of mb-cull, mb-dim and mb-tau.
 *
 *   t-bv reps FAMILY M NDF_RES [seed]   M representatives on stdout
 *       line   GGX roughness 0.05..0.5, log-spaced (a 1-parameter family)
 *       plane  random roughness and diffuse level (2 parameters)
 *       space  random roughness, anisotropy and diffuse level (3 parameters)
 *       dup    M of "line", every fourth (0, 4, ...) followed by an exact
 *              copy and every fourth (2, 6, ...) by a copy with rho_d
 *              changed by 1e-4 relative
 *     every record carries tag i32 (the index of the distinct BRDF it is a
 *     copy of) and the header a key TESTKEY=passed, to check pass-through
 *   t-bv lights cells N LIGHT_RES [seed]      N distinct single light cells
 *   t-bv lights disk N LIGHT_RES RADIUS [seed] N disks of RADIUS radians
 *       lights.mbs (formats/mblight.5) on stdout, VIEW 45 degrees from the
 *       normal, white radiance 1 inside a light
 *   t-bv match lights.mbs reps.mbs      uniform matching vectors on stdout,
 *       computed the way core-spec defines them (eq. 4, 8, 10), independently
 *       of mb-svd and mb-proj
 *   t-bv tags FILE                      the tag of each record, one a line
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"


static const char usage[] = "t-bv reps FAMILY M NDF_RES [seed] | lights cells|disk ... | "
			    "match lights.mbs reps.mbs | tags FILE";

static void
put_rep(struct mbs_writer *w, const struct mb_brdf_fields *f, int tagf, const struct mbs_header *h,
	unsigned char *rec, double ax, double ay, double rho, int ndf_res, int tag)
{
	struct mb_ndf_param p = { MB_NDF_GGX, ax, ay, 0.3, 0 };
	float rd[3] = { (float)rho, (float)(0.8 * rho), (float)(0.6 * rho) };
	float cs[3] = { 0.5f, 0.5f, 0.5f };
	struct mb_brdf b;
	int64_t t = tag;

	mb_brdf_analytic(&b, ndf_res, &p, rd, cs, 1.5);
	memset(rec, 0, h->record_size);
	mb_brdf_put(&b, f, rec);
	mbs_put_i64(&h->fields[tagf], rec, &t);
	mbs_write(w, rec);
	mb_brdf_free(&b);
}

static void
cmd_reps(int argc, char **argv)
{
	const char *family = argv[0];
	int m = (int)mb_opt_int(argv[1], 1, 100000, "M");
	int res = (int)mb_opt_int(argv[2], 4, 400, "NDF_RES");
	uint64_t seed = argc > 3 ? (uint64_t)mb_opt_int(argv[3], 0, 1 << 30, "seed") : 1;
	struct mbs_header h;
	struct mb_brdf_fields f;
	struct mb_rng rng;
	struct mbs_writer *w;
	unsigned char *rec;
	int tagf, ndistinct = m;

	if (strcmp(family, "dup") == 0)
		m += (m + 3) / 4 + (m + 1) / 4;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "TESTKEY", "passed");
	mb_brdf_add_fields(&h, res);
	tagf = mbs_add_field(&h, "tag", MBS_I32, 1);
	h.count = m;
	mb_brdf_find_fields(&f, &h, "t-bv");
	w = mbs_create(NULL, &h);
	rec = mb_malloc(h.record_size);
	mb_rng_seed(&rng, seed);
	for (int i = 0; i < ndistinct; i++) {
		double t = ndistinct > 1 ? (double)i / (ndistinct - 1) : 0.5;
		double ax = 0.05 * pow(10, t), ay, rho = 0.05;

		if (strcmp(family, "line") == 0 || strcmp(family, "dup") == 0) {
			ay = ax;
		} else if (strcmp(family, "plane") == 0) {
			ax = ay = 0.05 * pow(10, mb_rng_uniform(&rng));
			rho = 0.2 * mb_rng_uniform(&rng);
		} else if (strcmp(family, "space") == 0) {
			ax = 0.05 * pow(10, mb_rng_uniform(&rng));
			ay = ax * pow(4, mb_rng_uniform(&rng));
			rho = 0.2 * mb_rng_uniform(&rng);
		} else
			mb_usage_error("unknown family '%s'", family);
		put_rep(w, &f, tagf, &h, rec, ax, ay, rho, res, i);
		if (strcmp(family, "dup") == 0 && i % 4 == 0)
			put_rep(w, &f, tagf, &h, rec, ax, ay, rho, res, i);
		if (strcmp(family, "dup") == 0 && i % 4 == 2)
			put_rep(w, &f, tagf, &h, rec, ax, ay, rho * (1 + 1e-4), res, i);
	}
	mbs_finish(w);
	free(rec);
	mbs_header_free(&h);
}

static void
cmd_lights(int argc, char **argv)
{
	int disk = strcmp(argv[0], "disk") == 0;
	int n, r, nc;
	double radius = 0;
	uint64_t seed = 1;
	struct mbs_header h;
	struct mbs_writer *w;
	struct mb_rng rng;
	float *rad;
	int *perm;

	if (!disk && strcmp(argv[0], "cells") != 0)
		mb_usage_error("unknown light kind '%s'", argv[0]);
	if (argc < 3 + disk)
		mb_usage();
	n = (int)mb_opt_int(argv[1], 1, 100000, "N");
	r = (int)mb_opt_int(argv[2], 1, 64, "LIGHT_RES");
	if (disk)
		radius = mb_opt_real(argv[3], 1e-3, MB_PI, "RADIUS");
	if (argc > 3 + disk)
		seed = (uint64_t)mb_opt_int(argv[3 + disk], 0, 1 << 30, "seed");
	nc = r * r;
	if (!disk && n > nc)
		mb_usage_error("%d cells asked of a %dx%d grid", n, r, r);
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "LIGHT_RES", "%d", r);
	mbs_set(&h, "VIEW", "%.9g,%.9g,%.9g", sin(MB_PI / 4), 0.0, cos(MB_PI / 4));
	mbs_set(&h, "N", "%d", n);
	if (disk)
		mbs_set(&h, "DISK_RADIUS", "%.9g", radius);
	mbs_add_field(&h, "radiance", MBS_F32, (size_t)3 * nc);
	h.count = n;
	w = mbs_create(NULL, &h);
	rad = mb_mallocarray((size_t)3 * nc, sizeof(float));
	perm = mb_mallocarray(nc, sizeof(int));
	for (int k = 0; k < nc; k++)
		perm[k] = k;
	mb_rng_seed(&rng, seed);
	/* a random order of the cells: cell lights take the first N */
	for (int k = nc - 1; k > 0; k--) {
		int q = (int)mb_rng_below(&rng, (uint64_t)k + 1), tmp = perm[k];
		perm[k] = perm[q], perm[q] = tmp;
	}
	for (int j = 0; j < n; j++) {
		memset(rad, 0, (size_t)3 * nc * sizeof(float));
		if (!disk) {
			for (int c = 0; c < 3; c++)
				rad[3 * perm[j] + c] = 1;
		} else {
			double centre[3];
			const int sub = 4;
			mb_sc_to_dir(mb_rng_uniform(&rng), mb_rng_uniform(&rng), centre);
			/* the radiance of a cell is the fraction of its 4 x 4
			 * sub-cells inside the disk */
			for (int cj = 0; cj < r; cj++)
				for (int ci = 0; ci < r; ci++) {
					int in = 0;
					for (int sj = 0; sj < sub; sj++)
						for (int si = 0; si < sub; si++) {
							double d[3];
							mb_sc_to_dir((ci + (si + .5) / sub) / r,
								(cj + (sj + .5) / sub) / r, d);
							if (d[0] * centre[0] + d[1] * centre[1] +
									d[2] * centre[2] >=
								cos(radius))
								in++;
						}
					for (int c = 0; c < 3; c++)
						rad[3 * (cj * r + ci) + c] = (float)in /
							(sub * sub);
				}
		}
		mbs_write(w, rad);
	}
	mbs_finish(w);
	free(rad);
	free(perm);
	mbs_header_free(&h);
}

static void
cmd_match(char **argv)
{
	struct mbs_table *lt = mbs_load_table(argv[0]), *rt = mbs_load_table(argv[1]);
	int r = (int)mbs_need_int(&lt->hdr, "LIGHT_RES", 1, 64, lt->name);
	int ni = r * r, n = (int)lt->n, rank[3], dim = 0;
	double o[3], foot = 2 * MB_PI / ni;
	const struct mbs_field *rf = mbs_need_field(&lt->hdr, "radiance", (size_t)3 * ni, lt->name);
	double *dirs = mb_mallocarray((size_t)3 * ni, sizeof(double));
	double *vt[3], *s = mb_mallocarray((size_t)(n < ni ? n : ni), sizeof(double));
	double *R = mb_mallocarray((size_t)n * ni, sizeof(double));
	float *rad = mb_mallocarray((size_t)3 * ni, sizeof(float)), *slice, *mv;
	struct mbs_header h;
	struct mbs_writer *w;
	struct mb_brdf_fields bf;
	struct mb_brdf b;
	unsigned char *rec;
	int minr = n < ni ? n : ni;

	mbs_need_reals(&lt->hdr, "VIEW", o, 3, lt->name);
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++)
			mb_sc_to_dir((i + .5) / r, (j + .5) / r, dirs + 3 * (j * r + i));
	for (int c = 0; c < 3; c++) {
		/* eq. 4 for channel c; eq. 8 by the thin SVD, rank cut at 1e-4 */
		for (int j = 0; j < n; j++) {
			mbs_get_f32(rf, mbs_table_record(lt, j), rad);
			for (int k = 0; k < ni; k++)
				R[(size_t)j * ni + k] = dirs[3 * k + 2] * rad[3 * k + c] * foot;
		}
		vt[c] = mb_mallocarray((size_t)minr * ni, sizeof(double));
		if (mb_svd(n, ni, R, NULL, s, vt[c]))
			mb_die("SVD failed");
		rank[c] = 0;
		while (rank[c] < minr && s[rank[c]] > 1e-4 * s[0])
			rank[c]++;
		dim += rank[c];
	}
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_nest(&h, lt->name, &lt->hdr);
	mbs_nest(&h, rt->name, &rt->hdr);
	mbs_set(&h, "N", "%d", n);
	mbs_set(&h, "LIGHT_RES", "%d", r);
	mbs_set(&h, "VIEW", "%s", mbs_get(&lt->hdr, "VIEW"));
	if (mbs_get(&lt->hdr, "DISK_RADIUS"))
		mbs_set(&h, "DISK_RADIUS", "%s", mbs_get(&lt->hdr, "DISK_RADIUS"));
	mbs_set(&h, "DIM", "%d", dim);
	mbs_add_field(&h, "rep", MBS_I32, 1);
	mbs_add_field(&h, "match", MBS_F32, (size_t)dim);
	h.count = (int64_t)rt->n;
	w = mbs_create(NULL, &h);
	rec = mb_malloc(h.record_size);
	slice = mb_mallocarray((size_t)3 * ni, sizeof(float));
	mv = mb_mallocarray((size_t)dim, sizeof(float));
	mb_brdf_find_fields(&bf, &rt->hdr, rt->name);
	mb_brdf_init(&b, bf.ndf_res);
	for (size_t p = 0; p < rt->n; p++) {
		const char *msg = mb_brdf_get(&b, &bf, mbs_table_record(rt, p));
		int64_t idx = (int64_t)p;
		int e = 0;

		if (msg)
			mb_die("%s: record %zu: %s", rt->name, p + 1, msg);
		mb_brdf_eval_lights(&b, NULL, o, (size_t)ni, dirs, foot, slice);
		for (int c = 0; c < 3; c++)
			for (int q = 0; q < rank[c]; q++, e++) {
				double acc = 0;
				for (int k = 0; k < ni; k++)
					acc += vt[c][(size_t)q * ni + k] * slice[3 * k + c];
				mv[e] = (float)acc;
			}
		mbs_put_i64(&h.fields[0], rec, &idx);
		mbs_put_f32(&h.fields[1], rec, mv);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	mb_brdf_free(&b);
	for (int c = 0; c < 3; c++)
		free(vt[c]);
	free(s), free(R), free(rad), free(slice), free(mv), free(rec), free(dirs);
	mbs_header_free(&h);
	mbs_free_table(lt);
	mbs_free_table(rt);
}

static void
cmd_tags(const char *path)
{
	struct mbs_table *t = mbs_load_table(path);
	const struct mbs_field *f = mbs_need_field(&t->hdr, "tag", 1, t->name);

	for (size_t i = 0; i < t->n; i++) {
		int64_t v;
		mbs_get_i64(f, mbs_table_record(t, i), &v);
		printf("%lld\n", (long long)v);
	}
	mbs_free_table(t);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	mb_blas_threads(1);
	if (argc >= 5 && strcmp(argv[1], "reps") == 0)
		cmd_reps(argc - 2, argv + 2);
	else if (argc >= 5 && strcmp(argv[1], "lights") == 0)
		cmd_lights(argc - 2, argv + 2);
	else if (argc == 4 && strcmp(argv[1], "match") == 0)
		cmd_match(argv + 2);
	else if (argc == 3 && strcmp(argv[1], "tags") == 0) {
		cmd_tags(argv[2]);
		mb_close_stdout(); /* the other commands closed it in mbs_finish */
	} else
		mb_usage();
	return 0;
}
