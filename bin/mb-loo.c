/*
 * mb-loo - how well the reconstruction would do, measured on the only texels
 * whose whole BRDF is known: the representatives.  Each sampled matching
 * vector is taken as a key and rebuilt from the others (every vector of the
 * same representative left out) with each candidate neighbourhood size and
 * sum weight of mb-lle's soft weights; the BRDF vector the weights give is
 * compared with its own (mb-eval's metric).  The choice it prints moves away
 * from mb's defaults only on evidence: a mean error lower by more than
 * T_CHOOSE standard errors of the paired differences.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "brdf/mb-vector-table.h"
#include "boot/mb-knn.h"
#include "boot/mb-match.h"

static const char usage[] =
	"mb-loo [-k k,...] [-s sum_weight,...] [-o outlier] [-n samples] [-b no,ni] [-j threads] "
	"match.mbs reps.mbs";

#define MAXGRID 32
#define CONVEX_S MB_LLE_SUM_HARD /* the sum weight that means convex */
#define T_CHOOSE 2.0             /* standard errors an alternative must win by */
/* A mean relative error this small is exact: float BRDF vectors round to
 * ~6e-8 an element, ~1e-14 in this metric, and below that the candidates
 * differ by rounding alone. */
#define EXACT 1e-12

struct options {
	int nk, ns;
	double kv[MAXGRID], sv[MAXGRID];
	double outlier;    /* -o */
	long long samples; /* -n */
	int no, ni;        /* -b */
	int threads;       /* -j */
	const char *match, *reps;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const double sdef[] = { 0, 0.01, 0.03, 0.1, 0.3, 1, 3, 10, CONVEX_S };
	/* nk 0: mb-knn's default k for the table */
	*o = (struct options){ .nk = 0,
		.outlier = 5,
		.samples = 500,
		.no = MB_BRDFVEC_NO,
		.ni = MB_BRDFVEC_NI,
		.threads = 2 };
	o->ns = (int)(sizeof sdef / sizeof *sdef);
	memcpy(o->sv, sdef, sizeof sdef);
	int c;
	while ((c = getopt(argc, argv, "k:s:o:n:b:j:")) != -1)
		switch (c) {
		case 'k': o->nk = mb_opt_reals(optarg, o->kv, MAXGRID, 1, 4096, "-k"); break;
		case 's': o->ns = mb_opt_reals(optarg, o->sv, MAXGRID, 0, CONVEX_S, "-s"); break;
		case 'o': o->outlier = mb_opt_real(optarg, 0, 1e30, "-o"); break;
		case 'n': o->samples = mb_opt_int(optarg, 1, 1LL << 40, "-n"); break;
		case 'b': mb_bvtable_parse_res(optarg, &o->no, &o->ni); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	for (int i = 0; i < o->nk; i++)
		if (o->kv[i] != floor(o->kv[i]))
			mb_usage_error("-k: %g is not a whole number", o->kv[i]);
	if (argc - optind != 2)
		mb_usage_error("need match.mbs and reps.mbs");
	o->match = argv[optind];
	o->reps = argv[optind + 1];
}

struct loo {
	const struct options *o;
	const char *name; /* of the matching table */
	size_t n, dim, ns, kmax;
	const float *mv;       /* n x dim matching vectors */
	const size_t *rep;     /* representative of each */
	size_t *sample;        /* the held-out items */
	int32_t *nbr;          /* ns x kmax nearest other-representative items, -1: none */
	float *dist;           /* their distances */
	double limit[MAXGRID]; /* outlier distance of each k */
	const struct mb_bvtable *bv;
	size_t *slot; /* item -> row of bv (or SIZE_MAX) */
	double *err;  /* per sample, k and sum weight (and last the
	                        * nearest): relative errors */
};

/* the kmax nearest items of another representative than sample s's, by
 * insertion into a sorted list (n is at most a few hundred thousand) */
static void
find_neighbours(void *ctx, int block, void *scratch)
{
	struct loo *l = ctx;
	(void)scratch;
	size_t s = (size_t)block, q = l->sample[s], km = l->kmax;
	int32_t *nb = l->nbr + s * km;
	float *di = l->dist + s * km;
	const float *key = l->mv + q * l->dim;
	int got = 0;
	for (size_t i = 0; i < l->n; i++) {
		if (l->rep[i] == l->rep[q])
			continue;
		float d = (float)sqrt(mb_brdfvec_dist2(key, l->mv + i * l->dim, l->dim));
		mb_knn_keep_best(di, nb, &got, (int)km, d, (int32_t)i);
	}
	for (size_t j = (size_t)got; j < km; j++)
		nb[j] = -1, di[j] = -1;
}

/* as mb-knn: neighbour j of a sample is kept when it exists and is the
 * nearest or within the outlier limit of k number ki */
static int
kept(const struct loo *l, int ki, const int32_t *nb, const float *di, size_t j)
{
	double lim = l->limit[ki];
	return nb[j] >= 0 && (j == 0 || lim <= 0 || di[j] <= lim);
}

struct scratch {
	double *w, *work;
	const float **cand; /* rows of l->mv: a candidate's item is its row */
	float *rec;
};

static void *
scratch_new(void *ctx)
{
	struct loo *l = ctx;
	size_t nwork = mb_lle_work_size(MB_LLE_SOFT, (int)l->dim, (int)l->kmax) + 1;
	struct scratch *s;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *s) +
		mb_arena_size(l->kmax, sizeof *s->w) + mb_arena_size(nwork, sizeof *s->work) +
		mb_arena_size(l->kmax, sizeof *s->cand) +
		mb_arena_size(l->bv->size, sizeof *s->rec));
	s = mb_arena_take(&a, 1, sizeof *s);
	s->w = mb_arena_take(&a, l->kmax, sizeof *s->w);
	s->work = mb_arena_take(&a, nwork, sizeof *s->work);
	s->cand = mb_arena_take(&a, l->kmax, sizeof *s->cand);
	s->rec = mb_arena_take(&a, l->bv->size, sizeof *s->rec);
	return s;
}

static const float *
bvec(const struct loo *l, size_t item)
{
	return l->bv->vec + l->slot[item] * l->bv->size;
}

/* every (k, s) reconstruction of sample `block`, and the nearest */
static void
rebuild(void *ctx, int block, void *scratch)
{
	struct loo *l = ctx;
	struct scratch *sc = scratch;
	const struct options *o = l->o;
	size_t s = (size_t)block, q = l->sample[s], size = l->bv->size;
	size_t nsw = (size_t)o->ns + 1;
	const int32_t *nb = l->nbr + s * l->kmax;
	const float *di = l->dist + s * l->kmax;
	const float *truth = bvec(l, q), *key = l->mv + q * l->dim;
	double *err = l->err + s * (size_t)o->nk * nsw;
	for (int ki = 0; ki < o->nk; ki++) {
		int n = 0;
		size_t kk = (size_t)o->kv[ki] < l->kmax ? (size_t)o->kv[ki] : l->kmax;
		for (size_t j = 0; j < kk; j++)
			if (kept(l, ki, nb, di, j))
				sc->cand[n++] = l->mv + (size_t)nb[j] * l->dim;
		for (int si = 0; si <= o->ns; si++) {
			double *e = err + (size_t)ki * nsw + (size_t)si;
			if (si == o->ns) {
				*e = mb_brdfvec_relerr(bvec(l, (size_t)nb[0]), truth, size);
				continue;
			}
			struct mb_lle_params par = { .eps = 1e-6, .sum_weight = o->sv[si] };
			enum mb_lle_method m = o->sv[si] > 0 ? MB_LLE_SOFT : MB_LLE_NONNEG;
			if (mb_lle_weights(m, (int)l->dim, n, key, sc->cand, NULL, &par, sc->w,
				    sc->work)) {
				*e = NAN;
				continue;
			}
			memset(sc->rec, 0, size * sizeof *sc->rec);
			for (int p = 0; p < n; p++) {
				float w = (float)sc->w[p];
				if (w == 0)
					continue;
				const float *v = bvec(l, (size_t)(sc->cand[p] - l->mv) / l->dim);
				for (size_t i = 0; i < size; i++)
					sc->rec[i] += w * v[i];
			}
			*e = mb_brdfvec_relerr(sc->rec, truth, size);
		}
	}
}

/* error of sample s with k number ki and sum weight number si (ns: nearest) */
static double
err_at(const struct loo *l, size_t s, int ki, int si)
{
	size_t nsw = (size_t)l->o->ns + 1;
	return l->err[(s * (size_t)l->o->nk + (size_t)ki) * nsw + (size_t)si];
}

/* mean of (k, s) over the samples that every candidate rebuilt, in sample
 * order; with rk >= 0, the mean and standard error of the paired difference
 * from the reference candidate instead */
static void
stats(const struct loo *l, const char *ok, int ki, int si, int rk, int rs, double *mean, double *se)
{
	double sum = 0, sum2 = 0;
	size_t n = 0;
	for (size_t s = 0; s < l->ns; s++) {
		if (!ok[s])
			continue;
		double d = err_at(l, s, ki, si) - (rk >= 0 ? err_at(l, s, rk, rs) : 0);
		sum += d, sum2 += d * d, n++;
	}
	*mean = n ? sum / (double)n : NAN;
	double var = n > 1 ? (sum2 - sum * *mean) / (double)(n - 1) : 0;
	*se = n ? sqrt(var > 0 ? var / (double)n : 0) : NAN;
}

static void
print_name(const char *what, double k, double s, double v)
{
	if (s >= CONVEX_S)
		printf("%s_k%g_convex %.9g\n", what, k, v);
	else
		printf("%s_k%g_s%g %.9g\n", what, k, s, v);
}

/* The figures, and the choice: the reference is the first k with mb-lle's
 * default sum weight (or the first given); the candidate of lowest mean
 * replaces it when its paired difference is below -T_CHOOSE standard errors
 * (of equal means, the first k and the largest sum weight).  When the
 * reference is EXACT, the largest sum weight that is EXACT too. */
static void
report(const struct loo *l)
{
	const struct options *o = l->o;
	char *ok = mb_malloc(l->ns);
	size_t nok = 0;
	for (size_t s = 0; s < l->ns; s++) {
		ok[s] = 1;
		for (int ki = 0; ki < o->nk; ki++)
			for (int si = 0; si <= o->ns; si++)
				if (!isfinite(err_at(l, s, ki, si)))
					ok[s] = 0;
		nok += ok[s];
	}
	if (!nok)
		mb_die("%s: no held-out vector could be rebuilt by every candidate", l->name);
	if (nok < l->ns)
		mb_warn("%s: %zu of %zu held-out vectors left out: a fit failed or the truth is 0",
			l->name, l->ns - nok, l->ns);
	int rs = 0;
	for (int si = 0; si < o->ns; si++)
		if (o->sv[si] == MB_LLE_SOFT_DEFAULT)
			rs = si;
	int bk = 0, bs = rs;
	double best = INFINITY, mean, se, ref;
	stats(l, ok, 0, rs, -1, 0, &ref, &se);
	for (int ki = 0; ki < o->nk; ki++)
		for (int si = 0; si < o->ns; si++) {
			stats(l, ok, ki, si, -1, 0, &mean, &se);
			print_name("loo_brdf_rel_l2", o->kv[ki], o->sv[si], mean);
			if (ref <= EXACT) {
				/* the reference is exact: so is eq. 5's prior, the
				 * largest sum weight whose error is as small */
				if (ki == 0 && mean <= EXACT)
					bs = si;
				continue;
			}
			double d, dse;
			stats(l, ok, ki, si, 0, rs, &d, &dse);
			/* of equal means, the larger sum weight: the stronger prior */
			if (d < -T_CHOOSE * dse && (mean < best || (mean == best && ki == bk)))
				best = mean, bk = ki, bs = si;
		}
	stats(l, ok, 0, o->ns, -1, 0, &mean, &se);
	printf("loo_brdf_rel_l2_nearest %.9g\n", mean);
	stats(l, ok, bk, bs, -1, 0, &mean, &se);
	printf("loo_brdf_rel_l2 %.9g\n", mean);
	printf("loo_brdf_rel_l2_se %.9g\n", se);
	printf("loo_k %g\n", o->kv[bk]);
	printf("loo_sum_weight %g\n", o->sv[bs]);
	printf("loo_samples %zu\n", nok);
	free(ok);
}

/* the held-out samples and their neighbours, and mb-knn's outlier limit for
 * each k: o times the mean distance over the neighbourhoods, of at most
 * MB_KNN_K_LOCAL */
static void
neighbours(struct loo *l, const struct options *o)
{
	if (l->n > INT32_MAX)
		mb_die("%s: %zu matching vectors are more than a neighbour list holds", l->name,
			l->n);
	/* evenly spaced samples: the same items whatever the thread count */
	l->ns = (size_t)o->samples < l->n ? (size_t)o->samples : l->n;
	l->sample = mb_mallocarray(l->ns, sizeof *l->sample);
	for (size_t s = 0; s < l->ns; s++)
		l->sample[s] = (size_t)((double)s * (double)l->n / (double)l->ns);
	for (int i = 0; i < o->nk; i++)
		if ((size_t)o->kv[i] > l->kmax)
			l->kmax = (size_t)o->kv[i];
	l->nbr = mb_mallocarray(l->ns, l->kmax * sizeof *l->nbr);
	l->dist = mb_mallocarray(l->ns, l->kmax * sizeof *l->dist);
	struct mb_blocks b = { .nblocks = (int)l->ns, .run = find_neighbours, .ctx = l };
	mb_run_blocks(&b, o->threads);
	for (int ki = 0; ki < o->nk; ki++) {
		double dsum = 0;
		size_t dn = 0, kk = (size_t)o->kv[ki];
		if (kk > MB_KNN_K_LOCAL)
			kk = MB_KNN_K_LOCAL;
		for (size_t s = 0; s < l->ns; s++)
			for (size_t j = 0; j < kk; j++)
				if (l->nbr[s * l->kmax + j] >= 0)
					dsum += l->dist[s * l->kmax + j], dn++;
		l->limit[ki] = dn ? o->outlier * dsum / (double)dn : 0;
	}
}

/* BRDF vectors of the samples and their neighbours only */
static void
brdf_vectors(struct loo *l, const struct options *o, const struct mbs_table *rt,
	const double *frames, struct mb_bvtable *bv)
{
	l->slot = mb_mallocarray(l->n, sizeof *l->slot);
	for (size_t i = 0; i < l->n; i++)
		l->slot[i] = SIZE_MAX;
	size_t n = 0, *item = mb_mallocarray(l->ns * (l->kmax + 1), sizeof *item);
	for (size_t s = 0; s < l->ns; s++)
		for (size_t j = 0; j <= l->kmax; j++) {
			int64_t it = j ? l->nbr[s * l->kmax + j - 1] : (int64_t)l->sample[s];
			if (it >= 0 && l->slot[it] == SIZE_MAX)
				l->slot[it] = n, item[n++] = (size_t)it;
		}
	size_t *irep = mb_mallocarray(n ? n : 1, sizeof *irep);
	double *iframe = frames ? mb_mallocarray(n ? n : 1, 9 * sizeof *iframe) : NULL;
	for (size_t i = 0; i < n; i++) {
		irep[i] = l->rep[item[i]];
		if (frames)
			memcpy(iframe + 9 * i, frames + 9 * item[i], 9 * sizeof *iframe);
	}
	mb_bvtable_compute(bv, rt, n, irep, iframe, NULL, NULL, 0, o->no, o->ni, o->threads);
	l->bv = bv;
	free(item);
	free(irep);
	free(iframe);
}

int
main(int argc, char **argv)
{
	struct options o;
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_blas_threads(1);

	struct mbs_table *mt = mbs_load_table(o.match), *rt = mbs_load_table(o.reps);
	struct loo l = { .o = &o, .n = mt->n, .name = mt->name };
	struct mb_match_items mi;
	mb_match_items(&mi, mt, rt);
	l.dim = mi.dim;
	l.mv = mi.vec;
	l.rep = mi.rep;
	if (!o.nk)
		o.nk = 1, o.kv[0] = mb_knn_default_k(l.n);
	/* a held-out item needs another representative to be rebuilt from */
	size_t nrep = 0;
	char *seen = mb_calloc(rt->n, 1);
	for (size_t i = 0; i < l.n; i++)
		nrep += !seen[l.rep[i]], seen[l.rep[i]] = 1;
	free(seen);
	if (nrep < 2)
		mb_die("%s: vectors of %zu representative; leaving one out needs 2", mt->name,
			nrep);

	neighbours(&l, &o);
	struct mb_bvtable bv;
	brdf_vectors(&l, &o, rt, mi.frames, &bv);
	size_t per = (size_t)o.nk * ((size_t)o.ns + 1);
	l.err = mb_mallocarray(l.ns, per * sizeof *l.err);
	struct mb_blocks b = { .nblocks = (int)l.ns,
		.run = rebuild,
		.scratch_new = scratch_new,
		.scratch_free = free,
		.ctx = &l };
	mb_run_blocks(&b, o.threads);
	report(&l);
	mb_close_stdout();

	free(l.sample), free(l.nbr), free(l.dist), free(l.slot), free(l.err);
	mb_bvtable_free(&bv);
	mb_match_items_free(&mi);
	mbs_free_table(mt);
	mbs_free_table(rt);
	return 0;
}
