/*
 * mb-cull - remove nearly identical representatives (paper sec. 3.1, 3.4):
 * one is dropped when it lies within eps of one already kept, eps a fraction
 * of the mean nearest-neighbour distance, in BRDF-vector space.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "mb.h"
#include "brdf/mb-vector-table.h"

static const char usage[] =
	"mb-cull [-v] [-e fraction] [-b no,ni] [-j threads] [-k n] [-x | -a] [-c checks] "
	"[reps.mbs | match.mbs]";

struct options {
	double fraction; /* -e: eps as a fraction of the mean NN distance */
	int no, ni;      /* -b: BRDF vector resolution */
	int threads;     /* -j */
	int verbose;     /* -v */
	int k;           /* -k: neighbours examined per matching vector */
	int search;      /* -x, -a: -1 by size */
	int checks;      /* -c */
	const char *input;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const struct options defaults = { .fraction = 0.1,
		.no = MB_BRDFVEC_NO,
		.ni = MB_BRDFVEC_NI,
		.threads = 2,
		.k = 16,
		.search = -1,
		.checks = 256 };
	int c;

	*o = defaults;
	while ((c = getopt(argc, argv, "e:b:j:vk:xac:")) != -1)
		switch (c) {
		case 'e': o->fraction = mb_opt_real(optarg, 0, 100, "-e"); break;
		case 'b': mb_bvtable_parse_res(optarg, &o->no, &o->ni); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'v': o->verbose = 1; break;
		case 'k': o->k = (int)mb_opt_int(optarg, 1, 1024, "-k"); break;
		case 'x': o->search = MB_KNN_EXACT; break;
		case 'a': o->search = MB_KNN_FOREST; break;
		case 'c': o->checks = (int)mb_opt_int(optarg, 1, 1 << 24, "-c"); break;
		default: mb_usage();
		}
	o->input = mb_operand(argc, argv, "-", "one input at most");
}

/*
 * Greedy in input order: record p is kept unless it lies within eps (closed
 * ball, so exact duplicates go even when eps is 0) of a record already kept.
 * The first of a cluster of near-duplicates therefore survives, and the
 * result depends only on the order and the distances.
 */
static size_t
cull(const struct mb_bvtable *t, double eps, unsigned char *keep)
{
	size_t *kept = mb_mallocarray(t->n ? t->n : 1, sizeof(size_t)), nkept = 0;
	double eps2 = eps * eps;

	for (size_t p = 0; p < t->n; p++) {
		keep[p] = 1;
		for (size_t q = 0; q < nkept; q++)
			if (mb_bvtable_d2(t, p, kept[q]) <= eps2) {
				keep[p] = 0;
				break;
			}
		if (keep[p])
			kept[nkept++] = p;
	}
	free(kept);
	return nkept;
}

/*
 * Enlarged sets (sec. 3.4): a stream of matching vectors of references
 * (mb-proj -r svd.mbs reps.mbs refs.mbs).  10^5..10^6 items: no distance
 * matrix and no BRDF vectors (49152 floats each at 8,16: 170 GB for 864k).
 * The distances are those of the matching vectors, which mb-proj already
 * computed and which are what the neighbour search of mb-knn sees.  Each
 * vector's k nearest others come from lib/boot/knn.c; greedy in input order, p is
 * dropped when one of them that comes earlier, was kept and lies within eps.
 */
static void
cull_matches(const struct options *o, struct mbs_table *t)
{
	const struct mbs_field *mf = mbs_need_field(&t->hdr, "match", 0, t->name);
	size_t n = t->n, dim = mf->count;
	int k = o->k + 1 < (int)n ? o->k + 1 : (int)n; /* + itself */
	double t0 = mb_monotonic();

	if (n == 0)
		mb_die("%s: no matching vectors", t->name);
	float *data = mb_mallocarray(n, dim * sizeof(float));
	for (size_t p = 0; p < n; p++) {
		const void *rec = mbs_table_record(t, p);
		if (mbs_nonfinite(mf, rec))
			mb_die("%s: record %zu: non-finite matching vector", t->name, p + 1);
		mbs_get_f32(mf, rec, data + p * dim);
	}
	struct mb_knn_opts ko = { o->search >= 0 ? (enum mb_knn_search)o->search
			: (long)(n * dim) <= MB_KNN_EXACT_DEFAULT_ELEMS ? MB_KNN_EXACT
									: MB_KNN_FOREST,
		4, o->checks, o->threads, 1 };
	struct mb_knn *idx = mb_knn_build(data, n, (int)dim, &ko);
	/* every vector's neighbours once (n (k + 1) slots) */
	int32_t *nbr = mb_mallocarray(n, (size_t)k * sizeof *nbr);
	float *dist = mb_mallocarray(n, (size_t)k * sizeof *dist);
	for (size_t b0 = 0; b0 < n; b0 += 4096) {
		size_t nb = n - b0 < 4096 ? n - b0 : 4096;
		mb_knn_search(idx, data + b0 * dim, nb, k, nbr + b0 * k, dist + b0 * k);
	}
	/* eps from the mean distance to the nearest *different* vector: an
	 * enlarged set holds exact duplicates (an isotropic base turned about its
	 * normal, an anisotropic one turned by 180 degrees), whose zero distances
	 * would otherwise make eps 0.  "Different" is farther than 1e-6 of the
	 * RMS vector length. */
	double rms = 0;
	for (size_t q = 0; q < n * dim; q++)
		rms += (double)data[q] * data[q];
	double tiny = 1e-6 * sqrt(rms / (double)n), sum = 0;
	size_t counted = 0;
	for (size_t p = 0; p < n; p++)
		for (int s = 0; s < k; s++) {
			int32_t r = nbr[p * k + s];
			if (r >= 0 && (size_t)r != p && dist[p * k + s] > tiny) {
				sum += dist[p * k + s];
				counted++;
				break;
			}
		}
	double mean_nn = counted ? sum / (double)counted : 0, eps = o->fraction * mean_nn;
	if (eps < tiny)
		eps = tiny;
	unsigned char *keep = mb_malloc(n);
	size_t nkept = 0;
	for (size_t p = 0; p < n; p++) {
		keep[p] = 1;
		for (int s = 0; s < k; s++) {
			int32_t r = nbr[p * k + s];
			if (r >= 0 && (size_t)r < p && keep[r] && dist[p * k + s] <= eps) {
				keep[p] = 0;
				break;
			}
		}
		nkept += keep[p];
	}
	struct mbs_header h;
	mbs_header_derive(&h, &t->hdr);
	mbs_set(&h, "CULL_EPS", "%.9g", eps);
	h.count = (int64_t)nkept;
	h.width = h.height = 0;
	struct mbs_writer *w = mbs_create(NULL, &h);
	for (size_t p = 0; p < n; p++)
		if (keep[p])
			mbs_write(w, mbs_table_record(t, p));
	if (o->verbose)
		fprintf(stderr,
			"%s: kept %zu of %zu matching vectors; eps %.6g = %g x mean "
			"nearest-neighbour distance %.6g; %.3g s\n",
			mb_progname(), nkept, n, eps, o->fraction, mean_nn, mb_monotonic() - t0);
	mbs_finish(w);
	mbs_header_free(&h);
	free(nbr);
	free(dist);
	free(keep);
	free(data);
	mb_knn_free(idx);
}

int
main(int argc, char **argv)
{
	struct options o;
	struct mbs_table *reps;
	struct mb_bvtable bv;
	struct mbs_header h;
	struct mbs_writer *w;
	unsigned char *keep;
	double mean_nn, eps, t0, t1, t2;
	size_t nkept;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	reps = mbs_load_table(o.input);
	if (reps->hdr.count >= 0 && (size_t)reps->hdr.count != reps->n)
		mb_die("%s: %zu records, header says %lld", reps->name, reps->n,
			(long long)reps->hdr.count);
	if (mbs_find_field(&reps->hdr, "match") >= 0 && mbs_find_field(&reps->hdr, "ndf") < 0) {
		cull_matches(&o, reps);
		mbs_free_table(reps);
		return 0;
	}
	t0 = mb_monotonic();
	mb_bvtable_brdfvec(&bv, reps, o.no, o.ni, o.threads);
	t1 = mb_monotonic();
	mb_bvtable_distances(&bv, o.threads);
	t2 = mb_monotonic();
	mb_bvtable_drop_vectors(&bv);
	mean_nn = mb_bvtable_mean_knn_dist(&bv, 1);
	eps = o.fraction * mean_nn;
	keep = mb_malloc(reps->n ? reps->n : 1);
	nkept = cull(&bv, eps, keep);

	mbs_header_derive(&h, &reps->hdr);
	mbs_set(&h, "CULL_EPS", "%.9g", eps);
	h.count = (int64_t)nkept;
	h.width = h.height = 0; /* a subset is no longer an image */
	w = mbs_create(NULL, &h);
	for (size_t p = 0; p < reps->n; p++)
		if (keep[p])
			mbs_write(w, mbs_table_record(reps, p));
	if (o.verbose) {
		fprintf(stderr, "%s: kept %zu of %zu\n", mb_progname(), nkept, reps->n);
		fprintf(stderr,
			"%s: eps %.6g = %g x mean nearest-neighbour distance %.6g; "
			"%zu BRDF vectors of %zu values in %.3g s, distances in %.3g s\n",
			mb_progname(), eps, o.fraction, mean_nn, reps->n, bv.size, t1 - t0,
			t2 - t1);
	}
	mbs_finish(w);
	free(keep);
	mb_bvtable_free(&bv);
	mbs_header_free(&h);
	mbs_free_table(reps);
	return 0;
}
