/*
 * mb-dim - the local dimensionality of the representative set and the
 * neighbourhood size k it suggests (paper sec. 3.3, "Estimating Local BRDF
 * Dimensionality").
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "mb.h"
#include "brdf/mb-vector-table.h"

static const char usage[] =
	"mb-dim [-v] [-c centres] [-s seed] [-f energy] [-b no,ni] [-j threads] [reps.mbs]";

struct options {
	long centres;   /* -c: 0 means min(M, 50) */
	long long seed; /* -s */
	double energy;  /* -f: fraction of the energy to keep */
	int no, ni;     /* -b */
	int threads;    /* -j */
	int verbose;    /* -v: one line per centre on stderr */
	const char *input;
};

/* what one centre's growing neighbourhood found */
struct centre_result {
	size_t centre;
	int dim;      /* significant singular values at the fix */
	size_t size;  /* neighbourhood size at which dim was reached */
	size_t flat;  /* the doubled size that confirmed it (the largest
	                      * neighbourhood measured to be dim-dimensional) */
	int resolved; /* 0: ran out of neighbours while dim still grew */
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const struct options defaults = {
		.seed = 1, .energy = 0.95, .no = MB_BRDFVEC_NO, .ni = MB_BRDFVEC_NI, .threads = 2
	};
	int c;

	*o = defaults;
	while ((c = getopt(argc, argv, "c:s:f:b:j:v")) != -1)
		switch (c) {
		case 'c': o->centres = (long)mb_opt_int(optarg, 1, 1L << 30, "-c"); break;
		case 's': o->seed = mb_opt_int(optarg, 0, (1LL << 62), "-s"); break;
		case 'f': o->energy = mb_opt_real(optarg, 1e-6, 1, "-f"); break;
		case 'b': mb_bvtable_parse_res(optarg, &o->no, &o->ni); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'v': o->verbose = 1; break;
		default: mb_usage();
		}
	o->input = mb_operand(argc, argv, "-", "one input at most");
}

/* neighbour order: increasing distance from the centre, ties by index */
static const double *sort_key;
static int
cmp_by_key(const void *a, const void *b)
{
	size_t i = *(const size_t *)a, j = *(const size_t *)b;
	if (sort_key[i] != sort_key[j])
		return sort_key[i] < sort_key[j] ? -1 : 1;
	return (i > j) - (i < j);
}

/*
 * Number of singular values of the n x size matrix of differences (neighbour
 * - centre) needed for `energy` of its total energy, the sum of the squared
 * singular values (= its squared Frobenius norm).  The squared singular
 * values are the eigenvalues of the n x n Gram matrix, which the distances
 * give by polarisation: (x_a - c).(x_b - c) = (d_ac^2 + d_bc^2 - d_ab^2)/2.
 */
static int
dimension(const struct mb_bvtable *t, const char *name, size_t c, const size_t *nbr, size_t n,
	double energy, double *sv)
{
	double total = 0, sum = 0, *gram = mb_mallocarray(n * n, sizeof(double));
	int d = 0;

	for (size_t a = 0; a < n; a++)
		for (size_t b = a; b < n; b++) {
			double g = 0.5 *
				(mb_bvtable_d2(t, nbr[a], c) + mb_bvtable_d2(t, nbr[b], c) -
					mb_bvtable_d2(t, nbr[a], nbr[b]));
			gram[a * n + b] = gram[b * n + a] = g;
		}
	if (mb_svd((int)n, (int)n, gram, NULL, sv, NULL))
		mb_die("%s: record %zu: SVD of its %zu-neighbour Gram matrix failed", name, c, n);
	free(gram);
	for (size_t k = 0; k < n; k++)
		total += sv[k];
	if (!(total > 0))
		return 0; /* every neighbour is the centre itself */
	/* the relative slack keeps an exact fraction (one of two equal
	 * singular values at 50%) from depending on the last bit */
	while (d < (int)n && sum < energy * total * (1 - 1e-12))
		sum += sv[d++];
	return d;
}

/* The paper's heuristic: grow the neighbourhood 2, 4, 8, ... and fix the
 * dimension when doubling the neighbours fails to increase it. */
static void
centre_dimension(const struct mb_bvtable *t, const char *name, size_t c, double energy,
	size_t *nbr, double *dist, double *sv, struct centre_result *res)
{
	size_t m = 0, avail = t->n - 1, size;
	int d;

	for (size_t q = 0; q < t->n; q++) {
		dist[q] = mb_bvtable_d2(t, c, q);
		if (q != c)
			nbr[m++] = q;
	}
	sort_key = dist;
	qsort(nbr, m, sizeof *nbr, cmp_by_key);
	res->centre = c;
	size = avail < 2 ? avail : 2;
	d = dimension(t, name, c, nbr, size, energy, sv);
	for (;;) {
		size_t next = 2 * size < avail ? 2 * size : avail;
		if (next == size) {
			res->resolved = 0;
			res->flat = size;
			break;
		}
		int dn = dimension(t, name, c, nbr, next, energy, sv);
		if (dn <= d) {
			res->resolved = 1;
			res->flat = next;
			break;
		}
		d = dn;
		size = next;
	}
	res->dim = d;
	res->size = size;
}

/* Finite values can still be too large to square and sum (3e38 in a
 * float): the Gram matrices would hold infinities, which no SVD takes. */
static void
check_distances(const struct mb_bvtable *t, const char *name)
{
	for (size_t a = 0; a < t->n; a++)
		for (size_t b = a + 1; b < t->n; b++)
			if (!isfinite(mb_bvtable_d2(t, a, b)))
				mb_die("%s: records %zu and %zu: their distance is not finite "
				       "(values too large)",
					name, a, b);
}

static int
cmp_int(const void *a, const void *b)
{
	int x = *(const int *)a, y = *(const int *)b;
	return (x > y) - (x < y);
}

int
main(int argc, char **argv)
{
	struct options o;
	struct mbs_table *reps;
	struct mb_bvtable bv;
	struct mb_rng rng;
	struct centre_result *res;
	size_t m, nc, *order, *nbr, unresolved = 0;
	double *dist, *sv, dim_sum = 0, size_sum = 0, flat_sum = 0, median;
	int *dims;
	long k_auto;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_blas_threads(1);
	reps = mbs_load_table(o.input);
	m = reps->n;
	if (reps->hdr.count >= 0 && (size_t)reps->hdr.count != m)
		mb_die("%s: %zu records, header says %lld", reps->name, m,
			(long long)reps->hdr.count);
	if (m < 3)
		mb_die("%s: %zu representatives; a dimension needs at least 3", reps->name, m);
	mb_bvtable_brdfvec(&bv, reps, o.no, o.ni, o.threads);
	mb_bvtable_distances(&bv, o.threads);
	mb_bvtable_drop_vectors(&bv);
	check_distances(&bv, reps->name);

	/* the centres: a seeded random subset (partial Fisher-Yates), all of
	 * them in input order when as many are asked for as there are */
	nc = o.centres ? (size_t)o.centres : 50;
	if (nc > m)
		nc = m;
	order = mb_mallocarray(m, sizeof(size_t));
	for (size_t i = 0; i < m; i++)
		order[i] = i;
	if (nc < m) {
		mb_rng_seed(&rng, (uint64_t)o.seed);
		for (size_t i = 0; i < nc; i++) {
			size_t j = i + (size_t)mb_rng_below(&rng, m - i), tmp = order[i];
			order[i] = order[j], order[j] = tmp;
		}
	}
	res = mb_mallocarray(nc, sizeof *res);
	dims = mb_mallocarray(nc, sizeof(int));
	nbr = mb_mallocarray(m, sizeof(size_t));
	dist = mb_mallocarray(m, sizeof(double));
	sv = mb_mallocarray(m - 1, sizeof(double));
	for (size_t i = 0; i < nc; i++) {
		centre_dimension(&bv, reps->name, order[i], o.energy, nbr, dist, sv, &res[i]);
		dims[i] = res[i].dim;
		dim_sum += res[i].dim;
		size_sum += res[i].size;
		flat_sum += res[i].flat;
		unresolved += !res[i].resolved;
		if (o.verbose)
			fprintf(stderr,
				"%s: centre %zu: dimension %d at %zu neighbours, "
				"still %d at %zu%s\n",
				mb_progname(), res[i].centre + 1, res[i].dim, res[i].size,
				res[i].dim, res[i].flat,
				res[i].resolved ? "" : " (still growing: out of neighbours)");
	}
	qsort(dims, nc, sizeof *dims, cmp_int);
	median = nc % 2 ? dims[nc / 2] : 0.5 * (dims[nc / 2 - 1] + dims[nc / 2]);
	/*
	 * k: the largest neighbourhood measured to stay d-dimensional (the
	 * doubling that confirmed the dimension), averaged over centres: it
	 * extends the spanning set of sec. 3.3 as far as the manifold is known
	 * to be flat, so that the weights of eq. 11 are over-determined against
	 * key noise without reaching across curvature.  At least ceil(dim) + 1,
	 * the points a d-dimensional convex combination (eq. 5) needs to
	 * surround a BRDF; never more than M.
	 */
	k_auto = lround(flat_sum / nc);
	if (k_auto < (long)ceil(dim_sum / nc) + 1)
		k_auto = (long)ceil(dim_sum / nc) + 1;
	if (k_auto > (long)m)
		k_auto = (long)m;
	if (unresolved)
		mb_warn("%zu of %zu centres ran out of neighbours before the dimension "
			"stopped growing: M = %zu is small for this manifold",
			unresolved, nc, m);
	printf("representatives %zu\n", m);
	printf("centres %zu\n", nc);
	printf("energy %.9g\n", o.energy);
	printf("dim_mean %.6g\n", dim_sum / nc);
	printf("dim_median %.6g\n", median);
	printf("nbhd_span %.6g\n", size_sum / nc);
	printf("nbhd_flat %.6g\n", flat_sum / nc);
	printf("unresolved %zu\n", unresolved);
	printf("k_auto %ld\n", k_auto);
	mb_close_stdout();
	free(res), free(dims), free(nbr), free(dist), free(sv), free(order);
	mb_bvtable_free(&bv);
	mbs_free_table(reps);
	return 0;
}
