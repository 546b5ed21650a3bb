/*
 * mb-cull - remove nearly identical representatives (paper sec. 3.1, 3.4):
 * one is dropped when it lies within eps of one already kept, eps a fraction
 * of the mean nearest-neighbour distance, in BRDF-vector space.
 */
#include <stdio.h>
#include <time.h>
#include <stdlib.h>
#include <unistd.h>

#include "mb.h"
#include "mb-bvtable.h"

static const char usage[] =
	"mb-cull [-v] [-e fraction] [-b no,ni] [-j threads] [reps.mbs]";

struct options {
	double fraction;     /* -e: eps as a fraction of the mean NN distance */
	int no, ni;          /* -b: BRDF vector resolution */
	int threads;         /* -j */
	int verbose;         /* -v */
	const char *input;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;

	o->fraction = 0.1;
	o->no = MB_BRDFVEC_NO;
	o->ni = MB_BRDFVEC_NI;
	o->threads = 2;
	o->verbose = 0;
	while ((c = getopt(argc, argv, "e:b:j:v")) != -1)
		switch (c) {
		case 'e': o->fraction = mb_opt_real(optarg, 0, 100, "-e"); break;
		case 'b': mb_bvtable_parse_res(optarg, &o->no, &o->ni); break;
		case 'j': o->threads = (int)mb_opt_int(optarg, 1, 256, "-j"); break;
		case 'v': o->verbose = 1; break;
		default: mb_usage();
		}
	if (argc - optind > 1)
		mb_usage_error("one input at most");
	o->input = optind < argc ? argv[optind] : "-";
}

/*
 * Greedy in input order: record p is kept unless it lies within eps (closed
 * ball, so exact duplicates go even when eps is 0) of a record already kept.
 * The first of a cluster of near-duplicates therefore survives, and the
 * result depends only on the order and the distances.
 */
static double
seconds(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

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
	t0 = seconds();
	mb_bvtable_brdfvec(&bv, reps, o.no, o.ni, o.threads);
	t1 = seconds();
	mb_bvtable_distances(&bv, o.threads);
	t2 = seconds();
	mb_bvtable_drop_vectors(&bv);
	mean_nn = mb_bvtable_mean_knn_dist(&bv, 1);
	eps = o.fraction * mean_nn;
	keep = mb_malloc(reps->n ? reps->n : 1);
	nkept = cull(&bv, eps, keep);

	mbs_header_derive(&h, &reps->hdr);
	mbs_set(&h, "CULL_EPS", "%.9g", eps);
	h.count = (int64_t)nkept;
	h.width = h.height = 0;   /* a subset is no longer an image */
	w = mbs_create(NULL, &h);
	for (size_t p = 0; p < reps->n; p++)
		if (keep[p])
			mbs_write(w, mbs_table_record(reps, p));
	if (o.verbose) {
		fprintf(stderr, "%s: kept %zu of %zu\n", mb_progname(), nkept, reps->n);
		fprintf(stderr, "%s: eps %.6g = %g x mean nearest-neighbour distance %.6g; "
			"%zu BRDF vectors of %zu values in %.3g s, distances in %.3g s\n",
			mb_progname(), eps, o.fraction, mean_nn, reps->n, bv.size,
			t1 - t0, t2 - t1);
	}
	mbs_finish(w);
	free(keep);
	mb_bvtable_free(&bv);
	mbs_header_free(&h);
	mbs_free_table(reps);
	return 0;
}
