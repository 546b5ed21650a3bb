/* mb-knn - the k nearest uniform matching vectors of each texel's uniform
 * key, with far outliers removed (paper §3.3, "Neighborhood Selection"). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "mb-match.h"
#include "mb-knn.h"

static const char usage[] =
	"mb-knn [-k n] [-x | -a | -F] [-t trees] [-c checks] [-o factor] [-j threads] match.mbs";

#define BLOCK 4096              /* records searched at once */
#define SELF_SAMPLES 2048       /* matching vectors behind KNN_MEAN_DIST */

struct options {
	int k;
	int search;                 /* -1 by size, else enum mb_knn_search */
	int trees, checks, threads;
	double outlier;             /* -o; 0 keeps every neighbour */
	const char *match;
};

static void parse_options(int argc, char **argv, struct options *o)
{
	/* k 64: mb-lle's convex weights improve with k up to a few dozen
	 * (mb-knn(1)), and lib/mb.mk asks for 64 */
	*o = (struct options){ .k = 64, .search = -1, .trees = 4, .checks = 256,
		.threads = 2, .outlier = 5 };
	int c;
	int nsearch = 0;
	while ((c = getopt(argc, argv, "k:xaFt:c:o:j:")) != -1) {
		switch (c) {
		case 'k': o->k = (int)mb_opt_int(optarg, 1, 4096, "-k"); break;
		case 'x': o->search = MB_KNN_EXACT; nsearch++; break;
		case 'a': o->search = MB_KNN_FOREST; nsearch++; break;
		case 'F': o->search = MB_KNN_FLANN; nsearch++; break;
		case 't': o->trees = (int)mb_opt_int(optarg, 1, 64, "-t"); break;
		case 'c': o->checks = (int)mb_opt_int(optarg, 1, 1 << 24, "-c"); break;
		case 'o': o->outlier = mb_opt_real(optarg, 0, 1e30, "-o"); break;
		case 'j': o->threads = (int)mb_opt_int(optarg, 1, 256, "-j"); break;
		default: mb_usage();
		}
	}
	if (nsearch > 1)
		mb_usage_error("-x, -a and -F exclude each other");
	if (argc - optind != 1)
		mb_usage_error(argc - optind ? "too many arguments" : "no matching vector table");
	o->match = argv[optind];
}

/* Output layout: the input's fields except any earlier nbr and nbr_dist
 * (ours, replaced), then nbr and nbr_dist. */
struct layout {
	struct mbs_header out;
	int *from;                  /* output field -> input field, -1 for ours */
	int nbr, nbr_dist;          /* output field indices */
};

static void make_layout(struct layout *l, const struct mbs_header *in, int k)
{
	mbs_header_derive(&l->out, in);
	int i;
	if ((i = mbs_find_field(&l->out, "nbr")) >= 0)
		mbs_remove_field(&l->out, i);
	if ((i = mbs_find_field(&l->out, "nbr_dist")) >= 0)
		mbs_remove_field(&l->out, i);
	l->nbr = mbs_add_field(&l->out, "nbr", MBS_I32, (size_t)k);
	l->nbr_dist = mbs_add_field(&l->out, "nbr_dist", MBS_F32, (size_t)k);
	l->from = mb_mallocarray(l->out.nfields, sizeof *l->from);
	for (size_t f = 0; f < l->out.nfields; f++)
		l->from[f] = (int)f == l->nbr || (int)f == l->nbr_dist ? -1 :
			mbs_find_field(in, l->out.fields[f].name);
}

static void copy_fields(const struct layout *l, const struct mbs_header *in,
	const unsigned char *src, unsigned char *dst)
{
	for (size_t f = 0; f < l->out.nfields; f++)
		if (l->from[f] >= 0)
			memcpy(dst + l->out.fields[f].offset, src + in->fields[l->from[f]].offset,
				l->out.fields[f].size);
}

static void process_stream(struct mbs_reader *r, const struct mbs_table *match,
	const struct mb_knn *idx, int dim, const struct options *o, double mean_dist,
	const char *search_desc)
{
	const struct mbs_field *uf = mbs_need_field(&r->hdr, "ukey", 0, r->name);
	if (uf->count != (size_t)dim)
		mb_die("%s: ukey has %zu elements, %s has DIM %d", r->name, uf->count, match->name, dim);
	struct layout l;
	make_layout(&l, &r->hdr, o->k);
	mbs_nest(&l.out, match->name, &match->hdr);
	mbs_set(&l.out, "K", "%d", o->k);
	mbs_set(&l.out, "KNN_MEAN_DIST", "%.9g", mean_dist);
	mbs_set(&l.out, "KNN_OUTLIER", "%.9g", o->outlier);
	mbs_set(&l.out, "KNN_SEARCH", "%s", search_desc);
	struct mbs_writer *w = mbs_create("-", &l.out);
	size_t in_rs = r->hdr.record_size, out_rs = l.out.record_size, k = (size_t)o->k;
	unsigned char *in = mb_mallocarray(BLOCK, in_rs);
	unsigned char *out = mb_calloc(BLOCK, out_rs);
	float *q = mb_mallocarray(BLOCK, (size_t)dim * sizeof *q);
	int32_t *nbr = mb_mallocarray(BLOCK * k, sizeof *nbr);
	float *dist = mb_mallocarray(BLOCK * k, sizeof *dist);
	double limit = o->outlier * mean_dist;
	const struct mbs_field *nf = &l.out.fields[l.nbr], *df = &l.out.fields[l.nbr_dist];
	int64_t nb64[4096];
	if (k > sizeof nb64 / sizeof nb64[0])
		mb_die("internal error: k too large");
	struct mb_progress *pr = mb_progress_new("texels", r->hdr.count);
	for (;;) {
		size_t n = 0;
		const void *rec;
		while (n < BLOCK && (rec = mbs_read(r))) {
			size_t bad = mbs_nonfinite(uf, rec);
			if (bad)
				mbs_die_record(r, "ukey has %zu NaN or infinite element%s", bad, bad > 1 ? "s" : "");
			memcpy(in + n * in_rs, rec, in_rs);
			mbs_get_f32(uf, rec, q + n * (size_t)dim);
			n++;
		}
		if (n == 0)
			break;
		mb_knn_search(idx, q, n, o->k, nbr, dist);
		for (size_t i = 0; i < n; i++) {
			int32_t *nb = nbr + i * k;
			float *di = dist + i * k;
			mb_knn_remove_outliers(o->k, nb, di, limit);
			unsigned char *dst = out + i * out_rs;
			copy_fields(&l, &r->hdr, in + i * in_rs, dst);
			for (size_t s = 0; s < k; s++)
				nb64[s] = nb[s];
			mbs_put_i64(nf, dst, nb64);
			mbs_put_f32(df, dst, di);
			mbs_write(w, dst);
		}
		mb_progress_step(pr, (int64_t)n);
		if (n < BLOCK)
			break;
	}
	mb_progress_end(pr);
	mbs_end_stream(w);
	free(in);
	free(out);
	free(q);
	free(nbr);
	free(dist);
	free(l.from);
	mbs_header_free(&l.out);
}

int main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	mb_blas_threads(1);
	struct mbs_table *match;
	int dim;
	float *vectors = mb_match_load(o.match, &match, &dim);
	size_t m = match->n;
	struct mb_knn_opts ko = { .trees = o.trees, .checks = o.checks, .threads = o.threads, .seed = 1 };
	if (o.search >= 0)
		ko.search = (enum mb_knn_search)o.search;
	else
		ko.search = (double)m * dim <= (double)MB_KNN_EXACT_DEFAULT_ELEMS ? MB_KNN_EXACT : MB_KNN_FOREST;
	char search_desc[96];
	if (ko.search == MB_KNN_EXACT)
		snprintf(search_desc, sizeof search_desc, "exact");
	else
		snprintf(search_desc, sizeof search_desc, "%s trees=%d checks=%d",
			ko.search == MB_KNN_FLANN ? "flann" : "kdtree", o.trees, o.checks);
	struct mb_knn *idx = mb_knn_build(vectors, m, dim, &ko);
	double mean_dist = mb_knn_self_mean(idx, o.k, SELF_SAMPLES);

	struct mbs_reader *r = mbs_open("-");
	int more;
	do {
		/* a stream is written before the next header is read */
		process_stream(r, match, idx, dim, &o, mean_dist, search_desc);
		more = mbs_next_stream(r);
	} while (more);
	mb_close_stdout();
	mbs_close(r);
	mb_knn_free(idx);
	free(vectors);
	mbs_free_table(match);
	return 0;
}
