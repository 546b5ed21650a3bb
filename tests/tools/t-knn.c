/*
 * t-knn - inputs and independent checks for the mb-knn and mb-lle tests:
 *
 *   t-knn table M DIM SEED [random|manifold]   matching vectors (rep, match)
 *   t-knn keys N DIM SEED [random|manifold]    uniform keys (ukey, extra)
 *   t-knn brute match.mbs < nbrs.mbs     prints "mismatches n": neighbours
 *                                        differing from a plain double scan
 *   t-knn recall exact.mbs < approx.mbs  prints "recall r" (the exact
 *       neighbours found) and "recall_dist r" (the ranks whose neighbour is
 *       as near as the exact one's: ties at other indices count)
 *   t-knn convex match.mbs keys.mbs < w.mbs   prints "convex_dw d" and
 *                                        "convex_dobj o": the largest weight
 *                                        and objective difference against an
 *                                        enumeration of every face of the simplex
 *
 * "manifold" vectors are smooth functions of 3 parameters (sines of random
 * frequencies) plus noise 1e-3; keys get noise 3e-3, so they lie near, not on,
 * the manifold.  All from fixed seeds.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"

#define MANIFOLD_PARAMS 3

/* The same frequencies for table and keys: drawn from their own fixed seed. */
static void
manifold_vector(const double *phase, const double *freq, int dim, const double *u, double noise,
	struct mb_rng *rng, float *v)
{
	for (int j = 0; j < dim; j++) {
		double s = phase[j];
		for (int p = 0; p < MANIFOLD_PARAMS; p++)
			s += freq[j * MANIFOLD_PARAMS + p] * u[p];
		v[j] = (float)(sin(s) / sqrt(dim) + noise * mb_rng_normal(rng) / sqrt(dim));
	}
}

static void
generate(int keys, long n, int dim, unsigned long seed, const char *kind)
{
	int manifold = kind && strcmp(kind, "manifold") == 0;
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "DIM", "%d", dim);
	mbs_set(&h, "T_KNN_UNKNOWN", "kept");
	h.count = n;
	const struct mbs_field *f;
	int fi, ex = -1;
	if (keys) {
		fi = mbs_add_field(&h, "ukey", MBS_F32, (size_t)dim);
		ex = mbs_add_field(&h, "extra", MBS_U16, 2);
	} else {
		mbs_add_field(&h, "rep", MBS_I32, 1);
		fi = mbs_add_field(&h, "match", MBS_F32, (size_t)dim);
	}
	struct mbs_writer *w = mbs_create("-", &h);
	unsigned char *rec = mb_calloc(1, h.record_size);
	float *v = mb_mallocarray((size_t)dim, sizeof *v);
	struct mb_rng rng, shape;
	mb_rng_seed(&rng, seed);
	mb_rng_seed(&shape, 12345);
	double *phase = mb_mallocarray((size_t)dim, sizeof *phase);
	double *freq = mb_mallocarray((size_t)dim * MANIFOLD_PARAMS, sizeof *freq);
	for (int j = 0; j < dim; j++) {
		phase[j] = 2 * MB_PI * mb_rng_uniform(&shape);
		for (int p = 0; p < MANIFOLD_PARAMS; p++)
			freq[j * MANIFOLD_PARAMS + p] = 3 * mb_rng_normal(&shape);
	}
	for (long i = 0; i < n; i++) {
		if (manifold) {
			double u[MANIFOLD_PARAMS];
			for (int p = 0; p < MANIFOLD_PARAMS; p++)
				u[p] = mb_rng_uniform(&rng);
			manifold_vector(phase, freq, dim, u, keys ? 3e-3 : 1e-3, &rng, v);
		} else {
			for (int j = 0; j < dim; j++)
				v[j] = (float)mb_rng_normal(&rng);
		}
		f = &w->hdr.fields[fi];
		mbs_put_f32(f, rec, v);
		if (keys) {
			int64_t e[2] = { i % 65536, 7 };
			mbs_put_i64(&w->hdr.fields[ex], rec, e);
		} else {
			int64_t r = i;
			mbs_put_i64(&w->hdr.fields[0], rec, &r);
		}
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(phase);
	free(freq);
	free(v);
	free(rec);
	mbs_header_free(&h);
}

static float *
load_vectors(const char *path, size_t *m, int *dim)
{
	struct mbs_table *t = mbs_load_table(path);
	const struct mbs_field *f = mbs_need_field(&t->hdr, "match", 0, path);
	*m = t->n;
	*dim = (int)f->count;
	float *v = mb_mallocarray(t->n, f->count * sizeof *v);
	for (size_t i = 0; i < t->n; i++)
		mbs_get_f32(f, mbs_table_record(t, i), v + i * f->count);
	mbs_free_table(t);
	return v;
}

static double
dist(const float *a, const float *b, int dim)
{
	double s = 0;
	for (int j = 0; j < dim; j++)
		s += ((double)a[j] - b[j]) * ((double)a[j] - b[j]);
	return sqrt(s);
}

/* The k nearest of the m rows of v to q by double distance, ties to the
 * lower index, into bi and bd (n of them: fewer when m < k): a selection,
 * k passes over every distance, as plain as a reference can be. */
static size_t
nearest(const float *v, size_t m, int dim, const float *q, size_t k, double *all,
	unsigned char *taken, long *bi, double *bd)
{
	for (size_t i = 0; i < m; i++) {
		all[i] = dist(q, v + i * (size_t)dim, dim);
		taken[i] = 0;
	}
	size_t n = 0;
	for (; n < k && n < m; n++) {
		size_t best = SIZE_MAX;
		for (size_t i = 0; i < m; i++)
			if (!taken[i] && (best == SIZE_MAX || all[i] < all[best]))
				best = i;
		taken[best] = 1;
		bi[n] = (long)best;
		bd[n] = all[best];
	}
	return n;
}

/* Plain scan: the neighbours of every record of stdin against nearest(). */
static void
brute(const char *path)
{
	size_t m;
	int dim;
	float *v = load_vectors(path, &m, &dim);
	struct mbs_reader *r = mbs_open("-");
	const struct mbs_field *uf = mbs_need_field(&r->hdr, "ukey", (size_t)dim, "stdin");
	const struct mbs_field *nf = mbs_need_field(&r->hdr, "nbr", 0, "stdin");
	const struct mbs_field *df = mbs_need_field(&r->hdr, "nbr_dist", nf->count, "stdin");
	size_t k = nf->count;
	/* one allocation for the arrays of a record */
	double *all = mb_mallocarray(m + k, sizeof *all), *bd = all + m;
	long *bi = mb_mallocarray(k, sizeof *bi);
	int64_t *got = mb_mallocarray(k, sizeof *got);
	float *q = mb_mallocarray((size_t)dim + k, sizeof *q), *gd = q + dim;
	unsigned char *taken = mb_mallocarray(m, 1);
	long mismatches = 0;
	double worst_dist = 0;
	const void *rec;
	while ((rec = mbs_read(r))) {
		mbs_get_f32(uf, rec, q);
		mbs_get_i64(nf, rec, got);
		mbs_get_f32(df, rec, gd);
		size_t n = nearest(v, m, dim, q, k, all, taken, bi, bd);
		for (size_t s = 0; s < k; s++) {
			long want = s < n ? bi[s] : -1;
			if (got[s] != want)
				mismatches++;
			else if (want >= 0 && fabs(gd[s] - bd[s]) > worst_dist)
				worst_dist = fabs(gd[s] - bd[s]);
		}
	}
	mbs_close(r);
	free(v);
	free(all);
	free(bi);
	free(got);
	free(q);
	free(taken);
	printf("mismatches %ld\nmax_dist_error %.3g\n", mismatches, worst_dist);
}

static void
recall(const char *exact_path)
{
	struct mbs_table *e = mbs_load_table(exact_path);
	struct mbs_reader *r = mbs_open("-");
	const struct mbs_field *ef = mbs_need_field(&e->hdr, "nbr", 0, exact_path);
	const struct mbs_field *af = mbs_need_field(&r->hdr, "nbr", ef->count, "stdin");
	const struct mbs_field *ed = mbs_need_field(&e->hdr, "nbr_dist", ef->count, exact_path);
	const struct mbs_field *ad = mbs_need_field(&r->hdr, "nbr_dist", ef->count, "stdin");
	size_t k = ef->count, found = 0, near = 0, total = 0, i = 0;
	int64_t *a = mb_mallocarray(k, sizeof *a), *x = mb_mallocarray(k, sizeof *x);
	double *da = mb_mallocarray(k, sizeof *da), *dx = mb_mallocarray(k, sizeof *dx);
	const void *rec;
	while ((rec = mbs_read(r))) {
		if (i >= e->n)
			mb_die("stdin: more records than %s", exact_path);
		const void *xr = mbs_table_record(e, i++);
		mbs_get_i64(af, rec, a);
		mbs_get_i64(ef, xr, x);
		mbs_get_f64(ad, rec, da);
		mbs_get_f64(ed, xr, dx);
		for (size_t s = 0; s < k; s++) {
			if (x[s] < 0)
				continue;
			total++;
			/* by distance: the s-th found is no farther than the s-th
			 * exact one (a tie at another index counts) */
			if (a[s] >= 0 && da[s] <= dx[s] * (1 + 1e-6))
				near++;
			for (size_t t = 0; t < k; t++)
				if (a[t] == x[s]) {
					found++;
					break;
				}
		}
	}
	printf("recall %.4f\n", total ? (double)found / (double)total : 0.0);
	printf("recall_dist %.4f\n", total ? (double)near / (double)total : 0.0);
	free(da);
	free(dx);
	mbs_close(r);
	mbs_free_table(e);
	free(a);
	free(x);
}

/* Solves the n x n system a x = b by Gaussian elimination with partial
 * pivoting (a, b destroyed); returns -1 if singular. */
static int
solve(int n, double *a, double *b, double *x)
{
	for (int c = 0; c < n; c++) {
		int p = c;
		for (int i = c + 1; i < n; i++)
			if (fabs(a[i * n + c]) > fabs(a[p * n + c]))
				p = i;
		if (fabs(a[p * n + c]) < 1e-13)
			return -1;
		for (int j = 0; j < n; j++) {
			double t = a[c * n + j];
			a[c * n + j] = a[p * n + j];
			a[p * n + j] = t;
		}
		double t = b[c];
		b[c] = b[p];
		b[p] = t;
		for (int i = c + 1; i < n; i++) {
			double f = a[i * n + c] / a[c * n + c];
			for (int j = c; j < n; j++)
				a[i * n + j] -= f * a[c * n + j];
			b[i] -= f * b[c];
		}
	}
	for (int i = n - 1; i >= 0; i--) {
		double s = b[i];
		for (int j = i + 1; j < n; j++)
			s -= a[i * n + j] * x[j];
		x[i] = s / a[i * n + i];
	}
	return 0;
}

static double
objective(int dim, int n, const float *key, const float *const *g, const double *w)
{
	double s = 0;
	for (int i = 0; i < dim; i++) {
		double r = key[i];
		for (int p = 0; p < n; p++)
			r -= w[p] * g[p][i];
		s += r * r;
	}
	return s;
}

/* The minimum over every subset S of the equality-constrained least squares
 * solution on S, kept when it is non-negative: the optimum of a convex
 * quadratic on the simplex lies in the relative interior of one face. */
static void
convex(const char *path, const char *keys)
{
	size_t m;
	int dim;
	float *v = load_vectors(path, &m, &dim);
	struct mbs_reader *r = mbs_open("-"), *kr = mbs_open(keys);
	const struct mbs_field *uf = mbs_need_field(&kr->hdr, "ukey", (size_t)dim, kr->name);
	const struct mbs_field *nf = mbs_need_field(&r->hdr, "nbr", 0, "stdin");
	const struct mbs_field *wf = mbs_need_field(&r->hdr, "w", nf->count, "stdin");
	int k = (int)nf->count;
	if (k > 12)
		mb_die("convex: k = %d is too many faces to enumerate", k);
	float *q = mb_mallocarray((size_t)dim, sizeof *q), wg[12];
	int64_t nb[12];
	const float *g[12];
	double wd[12], faces[2][12], *best = faces[0], *trial = faces[1];
	double kkt[14 * 14], rhs[14], sol[14];
	double max_dw = 0, max_dobj = 0;
	const void *rec;
	while ((rec = mbs_read(r))) {
		const void *krec = mbs_read(kr);
		if (!krec)
			mb_die("%s: fewer keys than weights", kr->name);
		mbs_get_f32(uf, krec, q);
		mbs_get_i64(nf, rec, nb);
		mbs_get_f32(wf, rec, wg);
		int n = 0, map[12];
		for (int s = 0; s < k; s++)
			if (nb[s] >= 0) {
				map[n] = s;
				g[n++] = v + (size_t)nb[s] * (size_t)dim;
			}
		double best_obj = INFINITY;
		for (unsigned set = 1; set < (1u << n); set++) {
			int idx[12], ns = 0;
			for (int p = 0; p < n; p++)
				if (set >> p & 1)
					idx[ns++] = p;
			int sz = ns + 1;
			for (int a = 0; a < ns; a++) {
				for (int b = 0; b < ns; b++) {
					double s = 0;
					for (int i = 0; i < dim; i++)
						s += (double)g[idx[a]][i] * g[idx[b]][i];
					kkt[a * sz + b] = s;
				}
				double s = 0;
				for (int i = 0; i < dim; i++)
					s += (double)g[idx[a]][i] * q[i];
				rhs[a] = s;
				kkt[a * sz + ns] = kkt[ns * sz + a] = 1;
			}
			kkt[ns * sz + ns] = 0;
			rhs[ns] = 1;
			if (solve(sz, kkt, rhs, sol))
				continue;
			int ok = 1;
			for (int p = 0; p < n; p++)
				trial[p] = 0;
			for (int a = 0; a < ns; a++) {
				if (sol[a] < -1e-12)
					ok = 0;
				trial[idx[a]] = sol[a] > 0 ? sol[a] : 0;
			}
			if (!ok)
				continue;
			double o = objective(dim, n, q, g, trial);
			if (o < best_obj) { /* the best so far: swap the buffers */
				double *was = best;
				best_obj = o;
				best = trial;
				trial = was;
			}
		}
		for (int p = 0; p < n; p++)
			wd[p] = wg[map[p]];
		double dobj = objective(dim, n, q, g, wd) - best_obj;
		if (dobj > max_dobj)
			max_dobj = dobj;
		for (int p = 0; p < n; p++)
			if (fabs(wd[p] - best[p]) > max_dw)
				max_dw = fabs(wd[p] - best[p]);
	}
	mbs_close(r);
	mbs_close(kr);
	free(v);
	free(q);
	printf("convex_dw %.3g\nconvex_dobj %.3g\n", max_dw, max_dobj);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, "t-knn table|keys|brute|recall|convex args");
	if (argc >= 5 && (strcmp(argv[1], "table") == 0 || strcmp(argv[1], "keys") == 0)) {
		long long n, dim, seed;
		if (mb_str_int(argv[2], 1, 1LL << 30, &n) ||
			mb_str_int(argv[3], 1, 1 << 16, &dim) ||
			mb_str_int(argv[4], 0, 1LL << 40, &seed))
			mb_usage();
		generate(argv[1][0] == 'k', (long)n, (int)dim, (unsigned long)seed,
			argc > 5 ? argv[5] : NULL);
		return 0; /* mbs_finish closed stdout */
	} else if (argc == 3 && strcmp(argv[1], "brute") == 0) {
		brute(argv[2]);
	} else if (argc == 3 && strcmp(argv[1], "recall") == 0) {
		recall(argv[2]);
	} else if (argc == 4 && strcmp(argv[1], "convex") == 0) {
		convex(argv[2], argv[3]);
	} else {
		mb_usage();
	}
	mb_close_stdout();
	return 0;
}
