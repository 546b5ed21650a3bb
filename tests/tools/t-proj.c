/*
 * t-proj - inputs and checks for tests/mb-svd.test, tests/mb-proj.test and
 * tests/bench/proj.sh.
 *
 *   t-proj lights R N SEED [NDUP]    lights.mbs on stdout: random RGB radiance
 *                                    per cell; the last NDUP lights are twice
 *                                    earlier ones (redundant)
 *   t-proj reps NDF_RES M SEED [DISTINCT]
 *                                    reps.mbs: analytic GGX/Beckmann lobes; with
 *                                    DISTINCT, only that many repeat cyclically
 *   t-proj keys lights.mbs reps.mbs  keys.mbs: one texel per representative,
 *                                    key = R b (eq. 3, 7) in double precision
 *   t-proj check-svd lights.mbs svd.mbs
 *                                    recon_rel, ortho_u, ortho_v, rank_R/G/B
 *   t-proj compare a.mbs FIELD b.mbs FIELD
 *                                    max over records of |a - b| / |b|
 *   t-proj poke FIELD RECORD ELEMENT VALUE < in > out
 *                                    one element changed (records from 0)
 *   t-proj bench-sgemm M NI DIM      sgemm_s: a bare mb_sgemm of that shape
 *   t-proj ukeys W H match.mbs SEED  synthetic spatial uniform keys near
 *                                    the matching vectors (bench)
 *   t-proj bench-slice svd.mbs reps.mbs
 *                                    get_ms_per_rep, slice_ms_per_rep
 *   t-proj refmatch svd.mbs reps.mbs refs.mbs
 *                                    matching vectors of references through
 *                                    mb_brdf_eval_lights, in double
 *
 * The key matrix and directions are computed here from mb_sc_to_dir, not
 * through lib/boot/proj.c, so that the checks do not share the code they check.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mb.h"
#include "boot/mb-proj.h"


static const char usage[] =
	"t-proj lights|reps|keys|check-svd|compare|poke|bench-sgemm|bench-slice|ukeys|refmatch "
	"args...";

static double
now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* a command's words, its name first */
struct args {
	int n;
	char **v;
};

static long long
arg_int(const char *s, long long min, long long max)
{
	long long v;
	if (mb_str_int(s, min, max, &v))
		mb_die("'%s' is not an integer in [%lld, %lld]", s, min, max);
	return v;
}

static void
cell_dirs(int r, double *dirs)
{
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++)
			mb_sc_to_dir((i + 0.5) / r, (j + 0.5) / r, dirs + 3 * (j * r + i));
}

/* ---- inputs ---- */

static void
cmd_lights(const struct args *arg)
{
	int r = (int)arg_int(arg->v[1], 1, 64);
	int n = (int)arg_int(arg->v[2], 1, 100000);
	struct mb_rng rng;
	mb_rng_seed(&rng, (uint64_t)arg_int(arg->v[3], 0, 1LL << 62));
	int ndup = arg->n > 4 ? (int)arg_int(arg->v[4], 0, n / 2) : 0;
	size_t len = 3 * (size_t)r * r;
	static const double gain[3] = { 1, 0.8, 0.6 };

	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "LIGHT_RES", "%d", r);
	mbs_set(&h, "VIEW", "%.9g,%.9g,%.9g", sin(MB_PI / 4), 0.0, cos(MB_PI / 4));
	mbs_set(&h, "LIGHTS_NOTE", "kept");
	h.count = n;
	int fe = mbs_add_field(&h, "exposure", MBS_F32, 1);
	int fr = mbs_add_field(&h, "radiance", MBS_F32, len);
	float *rad = mb_mallocarray((size_t)n * len, sizeof *rad);
	unsigned char *rec = mb_calloc(1, h.record_size);
	struct mbs_writer *w = mbs_create("-", &h);
	for (int j = 0; j < n; j++) {
		float *l = rad + (size_t)j * len, e = 1;
		if (j >= n - ndup) {
			const float *orig = rad + (size_t)(j - (n - ndup)) * len;
			for (size_t k = 0; k < len; k++)
				l[k] = 2 * orig[k];
		} else {
			for (size_t k = 0; k < len; k++)
				l[k] = (float)(mb_rng_uniform(&rng) * gain[k % 3]);
		}
		mbs_put_f32(&h.fields[fe], rec, &e);
		mbs_put_f32(&h.fields[fr], rec, l);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	free(rad);
	mbs_header_free(&h);
}

static void
cmd_reps(const struct args *arg)
{
	int res = (int)arg_int(arg->v[1], 2, MB_NDF_RES_MAX);
	long long m = arg_int(arg->v[2], 1, 10000000);
	struct mb_rng rng;
	mb_rng_seed(&rng, (uint64_t)arg_int(arg->v[3], 0, 1LL << 62));
	long long distinct = arg->n > 4 ? arg_int(arg->v[4], 1, m) : m;

	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "REPS_NOTE", "kept");
	mb_brdf_add_fields(&h, res);
	int ft = mbs_add_field(&h, "tag", MBS_I32, 1);
	h.count = m;
	struct mb_brdf_fields bf;
	mb_brdf_find_fields(&bf, &h, "t-proj");
	unsigned char *recs = mb_calloc((size_t)distinct, h.record_size);
	for (long long p = 0; p < distinct; p++) {
		struct mb_ndf_param np = { p % 2 ? MB_NDF_BECKMANN : MB_NDF_GGX,
			0.08 + 0.4 * mb_rng_uniform(&rng), 0.08 + 0.4 * mb_rng_uniform(&rng),
			MB_PI * mb_rng_uniform(&rng), 0 };
		float rho_d[3], c_s[3];
		for (int c = 0; c < 3; c++) {
			rho_d[c] = (float)(0.02 + 0.3 * mb_rng_uniform(&rng));
			c_s[c] = (float)(0.2 + 0.8 * mb_rng_uniform(&rng));
		}
		struct mb_brdf b;
		mb_brdf_analytic(&b, res, &np, rho_d, c_s, 1.5);
		mb_brdf_put(&b, &bf, recs + p * h.record_size);
		mb_brdf_free(&b);
	}
	struct mbs_writer *w = mbs_create("-", &h);
	for (long long p = 0; p < m; p++) {
		unsigned char *rec = recs + (p % distinct) * h.record_size;
		int64_t tag = 1000 + p;
		mbs_put_i64(&h.fields[ft], rec, &tag);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(recs);
	mbs_header_free(&h);
}

/* lights as n x 3 r^2 floats */
static float *
load_lights(const char *path, int *r, size_t *n, struct mbs_table **tp)
{
	struct mbs_table *t = mbs_load_table(path);
	*r = (int)mbs_need_int(&t->hdr, "LIGHT_RES", 1, 64, path);
	size_t len = 3 * (size_t)*r * *r;
	const struct mbs_field *f = mbs_need_field(&t->hdr, "radiance", len, path);
	float *l = mb_mallocarray(t->n, len * sizeof *l);
	for (size_t j = 0; j < t->n; j++)
		mbs_get_f32(f, mbs_table_record(t, j), l + j * len);
	*n = t->n;
	*tp = t;
	return l;
}

static void
cmd_keys(const struct args *arg)
{
	int r;
	size_t n;
	struct mbs_table *lt;
	float *lights = load_lights(arg->v[1], &r, &n, &lt);
	size_t ni = (size_t)r * r;
	double view[3], w = 2 * MB_PI / (double)ni;
	mbs_need_reals(&lt->hdr, "VIEW", view, 3, arg->v[1]);
	double *dirs = mb_mallocarray(3 * ni, sizeof *dirs);
	cell_dirs(r, dirs);

	struct mbs_table *reps = mbs_load_table(arg->v[2]);
	struct mb_brdf_fields bf;
	mb_brdf_find_fields(&bf, &reps->hdr, arg->v[2]);
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "N", "%zu", n);
	mbs_set(&h, "VIEW", "%s", mbs_get(&lt->hdr, "VIEW"));
	mbs_set(&h, "KEYS_NOTE", "kept");
	h.width = (long)reps->n;
	h.height = 1;
	h.count = (int64_t)reps->n;
	int ft = mbs_add_field(&h, "texel", MBS_I32, 1);
	int fk = mbs_add_field(&h, "key", MBS_F32, 3 * n);
	unsigned char *rec = mb_calloc(1, h.record_size);
	float *rgb = mb_mallocarray(3 * ni, sizeof *rgb), *key = mb_mallocarray(3 * n, sizeof *key);
	struct mb_brdf b;
	mb_brdf_init(&b, bf.ndf_res);
	struct mbs_writer *wr = mbs_create("-", &h);
	for (size_t p = 0; p < reps->n; p++) {
		const char *why = mb_brdf_get(&b, &bf, mbs_table_record(reps, p));
		if (why)
			mb_die("%s: record %zu: %s", arg->v[2], p + 1, why);
		mb_brdf_eval_lights(&b, NULL, view, ni, dirs, w, rgb);
		for (size_t j = 0; j < n; j++)
			for (int c = 0; c < 3; c++) {
				double s = 0;
				for (size_t k = 0; k < ni; k++)
					s += rgb[3 * k + c] * dirs[3 * k + 2] *
						lights[j * 3 * ni + 3 * k + c] * w;
				key[3 * j + c] = (float)s;
			}
		int64_t texel = (int64_t)p;
		mbs_put_i64(&h.fields[ft], rec, &texel);
		mbs_put_f32(&h.fields[fk], rec, key);
		mbs_write(wr, rec);
	}
	mbs_finish(wr);
	mb_brdf_free(&b);
	free(rec);
	free(rgb);
	free(key);
	free(dirs);
	free(lights);
	mbs_header_free(&h);
	mbs_free_table(reps);
	mbs_free_table(lt);
}

/* ---- checks ---- */

static void
cmd_check_svd(const struct args *arg)
{
	int r;
	size_t n;
	struct mbs_table *lt;
	float *lights = load_lights(arg->v[1], &r, &n, &lt);
	size_t ni = (size_t)r * r;
	double *dirs = mb_mallocarray(3 * ni, sizeof *dirs), w = 2 * MB_PI / (double)ni;
	cell_dirs(r, dirs);
	struct mbs_table *st = mbs_load_table(arg->v[2]);
	struct mb_proj p;
	mb_proj_load(&p, st);
	if ((size_t)p.n != n || p.light_res != r)
		mb_die("%s does not match %s", arg->v[2], arg->v[1]);
	double recon = 0, ortho_u = 0, ortho_v = 0;
	for (int c = 0; c < 3; c++) {
		size_t k = (size_t)p.rank[c];
		double err2 = 0, norm2 = 0;
		for (size_t j = 0; j < n; j++)
			for (size_t q = 0; q < ni; q++) {
				double want = dirs[3 * q + 2] * lights[j * 3 * ni + 3 * q + c] * w,
				       got = 0;
				for (size_t m = 0; m < k; m++)
					got += p.u[c][j * n + m] * p.sigma[c][m] *
						p.vt[c][m * ni + q];
				err2 += (got - want) * (got - want);
				norm2 += want * want;
			}
		if (norm2 > 0 && sqrt(err2 / norm2) > recon)
			recon = sqrt(err2 / norm2);
		for (size_t a = 0; a < k; a++)
			for (size_t b = 0; b < k; b++) {
				double su = 0, sv = 0;
				for (size_t j = 0; j < n; j++)
					su += p.u[c][j * n + a] * p.u[c][j * n + b];
				for (size_t q = 0; q < ni; q++)
					sv += p.vt[c][a * ni + q] * p.vt[c][b * ni + q];
				su = fabs(su - (a == b));
				sv = fabs(sv - (a == b));
				if (su > ortho_u)
					ortho_u = su;
				if (sv > ortho_v)
					ortho_v = sv;
			}
	}
	printf("recon_rel %.3g\northo_u %.3g\northo_v %.3g\n", recon, ortho_u, ortho_v);
	printf("rank_R %d\nrank_G %d\nrank_B %d\ndim %d\n", p.rank[0], p.rank[1], p.rank[2], p.dim);
	mb_proj_free(&p);
	mbs_free_table(st);
	mbs_free_table(lt);
	free(lights);
	free(dirs);
}

static void
cmd_compare(const struct args *arg)
{
	struct mbs_table *a = mbs_load_table(arg->v[1]), *b = mbs_load_table(arg->v[3]);
	const struct mbs_field *fa = mbs_need_field(&a->hdr, arg->v[2], 0, arg->v[1]);
	const struct mbs_field *fb = mbs_need_field(&b->hdr, arg->v[4], fa->count, arg->v[3]);
	if (a->n != b->n)
		mb_die("%zu records against %zu", a->n, b->n);
	double *va = mb_mallocarray(fa->count, sizeof *va),
	       *vb = mb_mallocarray(fa->count, sizeof *vb);
	double worst = 0;
	for (size_t i = 0; i < a->n; i++) {
		double d2 = 0, n2 = 0;
		mbs_get_f64(fa, mbs_table_record(a, i), va);
		mbs_get_f64(fb, mbs_table_record(b, i), vb);
		for (size_t q = 0; q < fa->count; q++) {
			d2 += (va[q] - vb[q]) * (va[q] - vb[q]);
			n2 += vb[q] * vb[q];
		}
		double rel = n2 > 0 ? sqrt(d2 / n2) : sqrt(d2);
		if (!(rel <= worst))
			worst = rel;
	}
	printf("max_rel %.3g\nrecords %zu\n", worst, a->n);
	free(va);
	free(vb);
	mbs_free_table(a);
	mbs_free_table(b);
}

static void
cmd_poke(const struct args *arg)
{
	struct mbs_reader *rd = mbs_open(NULL);
	const struct mbs_header *h = mbs_reader_header(rd);
	const struct mbs_field *f = mbs_need_field(h, arg->v[1], 0, "stdin");
	long long at = arg_int(arg->v[2], 0, 1LL << 40);
	size_t el = (size_t)arg_int(arg->v[3], 0, (long long)f->count - 1);
	double value = strtod(arg->v[4], NULL);
	double *v = mb_mallocarray(f->count, sizeof *v);
	struct mbs_writer *w = mbs_create("-", h);
	unsigned char *rec = mb_malloc(h->record_size);
	const void *in;
	while ((in = mbs_read(rd))) {
		memcpy(rec, in, h->record_size);
		if (mbs_reader_index(rd) - 1 == at) {
			mbs_get_f64(f, rec, v);
			v[el] = value;
			mbs_put_f64(f, rec, v);
		}
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	free(v);
	mbs_close(rd);
}

/* ---- timing ---- */

static void
cmd_bench_sgemm(const struct args *arg)
{
	int m = (int)arg_int(arg->v[1], 1, 1 << 20), ni = (int)arg_int(arg->v[2], 1, 1 << 16);
	int dim = (int)arg_int(arg->v[3], 1, 1 << 16);
	float *a = mb_mallocarray((size_t)m * ni, sizeof *a),
	      *b = mb_mallocarray((size_t)dim * ni, sizeof *b);
	float *c = mb_mallocarray((size_t)m * dim, sizeof *c);
	for (size_t q = 0; q < (size_t)m * ni; q++)
		a[q] = (float)(q % 7) * 0.1f;
	for (size_t q = 0; q < (size_t)dim * ni; q++)
		b[q] = (float)(q % 5) * 0.1f;
	mb_blas_threads(1);
	double best = HUGE_VAL;
	for (int rep = 0; rep < 3; rep++) {
		double t0 = now();
		mb_sgemm(0, 1, m, dim, ni, 1, a, ni, b, ni, 0, c, dim);
		double t = now() - t0;
		if (t < best)
			best = t;
	}
	printf("sgemm_s %.6f\n", best);
	free(a);
	free(b);
	free(c);
}

static void
cmd_bench_slice(const struct args *arg)
{
	struct mbs_table *st = mbs_load_table(arg->v[1]), *reps = mbs_load_table(arg->v[2]);
	struct mb_proj p;
	mb_proj_load(&p, st);
	struct mb_brdf_fields bf;
	mb_brdf_find_fields(&bf, &reps->hdr, arg->v[2]);
	size_t ni = (size_t)p.ni;
	struct mb_lightset ls;
	mb_proj_lightset(&p, &ls);
	float *out = mb_mallocarray(3 * ni, sizeof *out);
	struct mb_brdf b;
	mb_brdf_init(&b, bf.ndf_res);
	double tget = 0, tslice = 0;
	for (size_t i = 0; i < reps->n; i++) {
		double t0 = now();
		if (mb_brdf_get(&b, &bf, mbs_table_record(reps, i)))
			mb_die("%s: bad record %zu", arg->v[2], i + 1);
		double t1 = now();
		mb_lightset_eval(&ls, &b, NULL, out, ni);
		tget += t1 - t0;
		tslice += now() - t1;
	}
	printf("get_ms_per_rep %.4f\nslice_ms_per_rep %.4f\n", 1e3 * tget / (double)reps->n,
		1e3 * tslice / (double)reps->n);
	mb_brdf_free(&b);
	mb_lightset_free(&ls);
	free(out);
	mb_proj_free(&p);
	mbs_free_table(st);
	mbs_free_table(reps);
}

/*
 * t-proj ukeys W H match.mbs SEED: a W x H spatial stream of synthetic
 * uniform keys for timing the enlarged pipeline (tests/bench/paper_scale.sh):
 * texel (x, y) mixes two matching vectors whose record numbers vary smoothly
 * over the map (neighbouring texels pick neighbouring references, as real
 * samples do), weights 0.7 / 0.3, plus 1% Gaussian noise.
 */
static void
cmd_ukeys(const struct args *arg)
{
	long W = atol(arg->v[1]), H = atol(arg->v[2]);
	struct mbs_table *t = mbs_load_table(arg->v[3]);
	const struct mbs_field *mf = mbs_need_field(&t->hdr, "match", 0, t->name);
	size_t dim = mf->count, n = t->n;
	struct mb_rng rng;
	mb_rng_seed(&rng, (uint64_t)atol(arg->v[4]));
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "DIM", "%zu", dim);
	h.width = W;
	h.height = H;
	h.count = (int64_t)W * H;
	int fi = mbs_add_field(&h, "ukey", MBS_F32, dim);
	const struct mbs_field *uf = &h.fields[fi];
	float *a = mb_mallocarray(dim, sizeof(float)), *b = mb_mallocarray(dim, sizeof(float));
	float *k = mb_mallocarray(dim, sizeof(float));
	unsigned char *rec = mb_calloc(1, h.record_size);
	struct mbs_writer *w = mbs_create("-", &h);
	for (long y = 0; y < H; y++)
		for (long x = 0; x < W; x++) {
			double u = (double)x / W, v = (double)y / H;
			double f = 0.5 + 0.25 * sin(6.1 * u + 2.3 * v) +
				0.25 * sin(3.7 * v - 1.1 * u);
			size_t i = (size_t)(f * (double)(n - 1)),
			       j = (i + 1 + (size_t)(7 * v * u * 10)) % n;
			mbs_get_f32(mf, mbs_table_record(t, i), a);
			mbs_get_f32(mf, mbs_table_record(t, j), b);
			for (size_t e = 0; e < dim; e++)
				k[e] = (float)(0.7 * a[e] + 0.3 * b[e] +
					0.01 * fabs(a[e]) * mb_rng_normal(&rng));
			mbs_put_f32(uf, rec, k);
			mbs_write(w, rec);
		}
	mbs_finish(w);
	free(a);
	free(b);
	free(k);
	free(rec);
	mbs_header_free(&h);
	mbs_free_table(t);
}

/*
 * t-proj refmatch svd.mbs reps.mbs refs.mbs: the matching vectors of
 * enlarged references the slow, plain way, to check mb-proj -r against:
 * each slice from mb_brdf_eval_lights under the reference's frame, V b in
 * double precision.
 */
static void
cmd_refmatch(const struct args *arg)
{
	struct mbs_table *st = mbs_load_table(arg->v[1]), *rt = mbs_load_table(arg->v[3]);
	struct mb_proj p;
	mb_proj_load(&p, st);
	struct mb_reps reps;
	mb_reps_load(&reps, arg->v[2]);
	const struct mbs_field *repf = mbs_need_field(&rt->hdr, "rep", 1, arg->v[3]);
	const struct mbs_field *framef = mbs_need_field(&rt->hdr, "frame", 9, arg->v[3]);
	size_t ni = (size_t)p.ni, dim = (size_t)p.dim;
	double *dirs = mb_mallocarray(3 * ni, sizeof *dirs);
	cell_dirs(p.light_res, dirs);
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	h.count = (int64_t)rt->n;
	int fm = mbs_add_field(&h, "match", MBS_F32, dim);
	unsigned char *rec = mb_calloc(1, h.record_size);
	float *rgb = mb_mallocarray(3 * ni, sizeof *rgb), *mv = mb_mallocarray(dim, sizeof *mv);
	struct mb_brdf *base = mb_calloc(reps.n, sizeof *base);
	for (size_t i = 0; i < reps.n; i++)
		mb_reps_get(&reps, i, &base[i]);
	struct mbs_writer *w = mbs_create("-", &h);
	for (size_t q = 0; q < rt->n; q++) {
		int64_t r;
		float f[9];
		double R[9];
		mbs_get_i64(repf, mbs_table_record(rt, q), &r);
		mbs_get_f32(framef, mbs_table_record(rt, q), f);
		if (r < 0 || (size_t)r >= reps.n)
			mb_die("%s: record %zu: no such representative", arg->v[3], q + 1);
		for (int e = 0; e < 9; e++)
			R[e] = f[e];
		mb_brdf_eval_lights(&base[r], R, p.view, ni, dirs, 2 * MB_PI / (double)ni, rgb);
		for (int c = 0; c < 3; c++)
			for (int m = 0; m < p.rank[c]; m++) {
				double sum = 0;
				for (size_t k = 0; k < ni; k++)
					sum += p.vt[c][(size_t)m * ni + k] * rgb[3 * k + (size_t)c];
				mv[p.off[c] + m] = (float)sum;
			}
		mbs_put_f32(&h.fields[fm], rec, mv);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	for (size_t i = 0; i < reps.n; i++)
		mb_brdf_free(&base[i]);
	free(base);
	free(rgb);
	free(mv);
	free(rec);
	free(dirs);
	mbs_header_free(&h);
	mb_reps_free(&reps);
	mb_proj_free(&p);
	mbs_free_table(rt);
	mbs_free_table(st);
}

int
main(int argc, char **argv)
{
	/* each command with the words it takes, its name included (max 0: any
	 * number more) */
	static const struct {
		const char *name;
		int min, max;
		void (*fn)(const struct args *);
	} cmds[] = {
		{ "lights", 4, 0, cmd_lights },
		{ "reps", 4, 0, cmd_reps },
		{ "keys", 3, 0, cmd_keys },
		{ "check-svd", 3, 0, cmd_check_svd },
		{ "compare", 5, 0, cmd_compare },
		{ "poke", 5, 0, cmd_poke },
		{ "bench-sgemm", 4, 0, cmd_bench_sgemm },
		{ "bench-slice", 3, 0, cmd_bench_slice },
		{ "ukeys", 5, 5, cmd_ukeys },
		{ "refmatch", 4, 0, cmd_refmatch },
	};
	mb_init(argc, argv, usage);
	if (argc < 2)
		mb_usage();
	for (size_t i = 0; i < sizeof cmds / sizeof *cmds; i++)
		if (strcmp(argv[1], cmds[i].name) == 0) {
			struct args arg = { argc - 1, argv + 1 };
			if (arg.n < cmds[i].min || (cmds[i].max && arg.n > cmds[i].max))
				mb_usage();
			cmds[i].fn(&arg);
			return 0;
		}
	mb_usage();
}
