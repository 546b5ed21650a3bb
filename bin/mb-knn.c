/* mb-knn - the k nearest uniform matching vectors of each texel's uniform
 * key, with far outliers removed (paper §3.3, "Neighborhood Selection"). */
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-match.h"
#include "boot/mb-knn.h"

static const char usage[] =
	"mb-knn [-k n] [-x | -a | -F] [-e energy] [-t trees] [-c checks] [-r candidates]\n"
	"              [-o factor] [-j threads] match.mbs";

#define BLOCK 8192        /* records searched at once */
#define SELF_SAMPLES 2048 /* matching vectors behind KNN_MEAN_DIST */

struct options {
	int k;
	int search; /* -1 by size, else enum mb_knn_search */
	int trees, checks, threads;
	double energy;  /* -e; 0: the forest on all coordinates */
	int candidates; /* -r; 0: mb_knn_default_candidates(k) */
	double outlier; /* -o; 0 keeps every neighbour */
	const char *match;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	/* k 0: mb_knn_default_k of the table, once it is read */
	*o = (struct options){ .k = 0,
		.search = -1,
		.trees = -1,
		.checks = -1,
		.threads = 2,
		.energy = MB_KNN_ENERGY_DEFAULT,
		.outlier = 5 };
	int c;
	int nsearch = 0;
	while ((c = getopt(argc, argv, "k:xaFe:t:c:r:o:j:")) != -1) {
		switch (c) {
		case 'k': o->k = (int)mb_opt_int(optarg, 1, 4096, "-k"); break;
		case 'x':
			o->search = MB_KNN_EXACT;
			nsearch++;
			break;
		case 'a':
			o->search = MB_KNN_FOREST;
			nsearch++;
			break;
		case 'F':
			o->search = MB_KNN_FLANN;
			nsearch++;
			break;
		case 'e': o->energy = mb_opt_real(optarg, 0, 1, "-e"); break;
		case 't': o->trees = (int)mb_opt_int(optarg, 1, 64, "-t"); break;
		case 'c': o->checks = (int)mb_opt_int(optarg, 1, 1 << 24, "-c"); break;
		case 'r': o->candidates = (int)mb_opt_int(optarg, 1, 1 << 20, "-r"); break;
		case 'o': o->outlier = mb_opt_real(optarg, 0, 1e30, "-o"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	}
	if (nsearch > 1)
		mb_usage_error("-x, -a and -F exclude each other");
	if (argc - optind != 1)
		mb_usage_error(argc - optind ? "too many arguments" : "no matching vector table");
	o->match = argv[optind];
	/* the projected forest needs fewer trees and checks (mb-knn(1)) */
	if (o->trees < 0)
		o->trees = o->energy > 0 ? MB_KNN_PCA_TREES_DEFAULT : 4;
	if (o->checks < 0)
		o->checks = o->energy > 0 ? MB_KNN_PCA_CHECKS_DEFAULT : 256;
}

/* Output layout: the input's fields except any earlier nbr and nbr_dist
 * (ours, replaced), then nbr and nbr_dist. */
struct layout {
	struct mbs_header out;
	int *from;         /* output field -> input field, -1 for ours */
	int nbr, nbr_dist; /* output field indices */
};

static void
make_layout(struct layout *l, const struct mbs_header *in, int k)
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
		l->from[f] = (int)f == l->nbr || (int)f == l->nbr_dist
			? -1
			: mbs_find_field(in, l->out.fields[f].name);
}

static void
copy_fields(const struct layout *l, const struct mbs_header *in, const unsigned char *src,
	unsigned char *dst)
{
	for (size_t f = 0; f < l->out.nfields; f++)
		if (l->from[f] >= 0)
			memcpy(dst + l->out.fields[f].offset, src + in->fields[l->from[f]].offset,
				l->out.fields[f].size);
}

/* A block of records: read, searched, written. */
struct block {
	size_t n;
	unsigned char *out; /* output records, the input's fields filled in */
	float *q;           /* their keys */
	int32_t *nbr;
	float *dist;
};

struct search_job {
	const struct mb_knn *idx;
	struct block *b;
	int k;
};

static void *
search_block(void *arg)
{
	struct search_job *j = arg;
	mb_knn_search(j->idx, j->b->q, j->b->n, j->k, j->b->nbr, j->b->dist);
	return NULL;
}

/* A block's records in one read (raw: BLOCK input records), then its keys
 * checked and taken out and the other fields copied to the output. */
static void
read_block(struct mbs_reader *r, const struct mbs_field *uf, const struct layout *l, int dim,
	unsigned char *raw, struct block *b)
{
	size_t out_rs = l->out.record_size, in_rs = r->hdr.record_size;
	int64_t first = r->index;
	b->n = mbs_read_records(r, raw, BLOCK);
	int64_t after = r->index;
	for (size_t i = 0; i < b->n; i++) {
		const unsigned char *rec = raw + i * in_rs;
		size_t bad = mbs_nonfinite(uf, rec);
		if (bad) {
			r->index = first + (int64_t)i + 1; /* for the message */
			mbs_die_record(r, "ukey has %zu NaN or infinite element%s", bad,
				bad > 1 ? "s" : "");
		}
		mbs_get_f32(uf, rec, b->q + i * (size_t)dim);
		copy_fields(l, &r->hdr, rec, b->out + i * out_rs);
	}
	r->index = after;
}

static void
write_block(
	struct mbs_writer *w, const struct layout *l, const struct block *b, int k, double limit)
{
	const struct mbs_field *nf = &l->out.fields[l->nbr], *df = &l->out.fields[l->nbr_dist];
	int64_t nb64[4096];
	for (size_t i = 0; i < b->n; i++) {
		int32_t *nb = b->nbr + i * (size_t)k;
		float *di = b->dist + i * (size_t)k;
		mb_knn_remove_outliers(k, nb, di, limit);
		unsigned char *dst = b->out + i * l->out.record_size;
		for (int s = 0; s < k; s++)
			nb64[s] = nb[s];
		mbs_put_i64(nf, dst, nb64);
		mbs_put_f32(df, dst, di);
		mbs_write(w, dst);
	}
}

/* Reading the next block and writing the last run beside the search of the
 * current one: the search threads and the stream overlap. */
static void
process_stream(struct mbs_reader *r, const struct mbs_table *match, const struct mb_knn *idx,
	int dim, const struct options *o, double mean_dist, const char *search_desc)
{
	const struct mbs_field *uf = mbs_need_field(&r->hdr, "ukey", 0, r->name);
	if (uf->count != (size_t)dim)
		mb_die("%s: ukey has %zu elements, %s has DIM %d", r->name, uf->count, match->name,
			dim);
	struct layout l;
	make_layout(&l, &r->hdr, o->k);
	mbs_nest(&l.out, match->name, &match->hdr);
	mbs_set(&l.out, "K", "%d", o->k);
	mbs_set(&l.out, "KNN_MEAN_DIST", "%.9g", mean_dist);
	mbs_set(&l.out, "KNN_OUTLIER", "%.9g", o->outlier);
	mbs_set(&l.out, "KNN_SEARCH", "%s", search_desc);
	struct mbs_writer *w = mbs_create("-", &l.out);
	size_t k = (size_t)o->k;
	if (k > 4096)
		mb_die("internal error: k too large");
	struct block blocks[2];
	for (int i = 0; i < 2; i++) {
		blocks[i].out = mb_calloc(BLOCK, l.out.record_size);
		blocks[i].q = mb_mallocarray(BLOCK, (size_t)dim * sizeof *blocks[i].q);
		blocks[i].nbr = mb_mallocarray(BLOCK * k, sizeof *blocks[i].nbr);
		blocks[i].dist = mb_mallocarray(BLOCK * k, sizeof *blocks[i].dist);
		blocks[i].n = 0;
	}
	unsigned char *raw = mb_mallocarray(BLOCK, r->hdr.record_size);
	double limit = o->outlier * mean_dist;
	struct mb_progress *pr = mb_progress_new("texels", r->hdr.count);
	int cur = 0;
	read_block(r, uf, &l, dim, raw, &blocks[cur]);
	while (blocks[cur].n) {
		struct search_job job = { idx, &blocks[cur], o->k };
		pthread_t tid;
		if (pthread_create(&tid, NULL, search_block, &job))
			mb_die("cannot start a search thread:");
		struct block *other = &blocks[1 - cur];
		if (other->n) {
			write_block(w, &l, other, o->k, limit);
			mb_progress_step(pr, (int64_t)other->n);
		}
		/* a short block ended the stream */
		if (blocks[cur].n == BLOCK)
			read_block(r, uf, &l, dim, raw, other);
		else
			other->n = 0;
		pthread_join(tid, NULL);
		cur = 1 - cur;
	}
	struct block *last = &blocks[1 - cur];
	if (last->n) {
		write_block(w, &l, last, o->k, limit);
		mb_progress_step(pr, (int64_t)last->n);
	}
	mb_progress_end(pr);
	mbs_end_stream(w);
	free(raw);
	for (int i = 0; i < 2; i++) {
		free(blocks[i].out);
		free(blocks[i].q);
		free(blocks[i].nbr);
		free(blocks[i].dist);
	}
	free(l.from);
	mbs_header_free(&l.out);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	mb_blas_threads(1);
	struct mbs_table *match;
	int dim;
	float *vectors = mb_match_load(o.match, &match, &dim);
	size_t m = match->n;
	if (!o.k)
		o.k = mb_knn_default_k(m);
	struct mb_knn_opts ko = {
		.trees = o.trees, .checks = o.checks, .threads = o.threads, .seed = 1
	};
	if (o.search >= 0)
		ko.search = (enum mb_knn_search)o.search;
	else
		ko.search = (double)m * dim <= (double)MB_KNN_EXACT_DEFAULT_ELEMS ? MB_KNN_EXACT
										  : MB_KNN_FOREST;
	struct mb_knn_projection kp = { ko.search == MB_KNN_FOREST ? o.energy : 0, o.candidates };
	struct mb_knn *idx = mb_knn_build_projected(vectors, m, dim, &ko, &kp);
	char search_desc[160];
	double kept;
	int pdims = mb_knn_dims(idx, &kept);
	if (ko.search == MB_KNN_EXACT)
		snprintf(search_desc, sizeof search_desc, "exact");
	else if (pdims > 0) /* candidates as the search takes them: at least k */
		snprintf(search_desc, sizeof search_desc,
			"kdtree trees=%d checks=%d components=%d energy=%.4f candidates=%d",
			o.trees, o.checks, pdims, kept,
			o.candidates <= 0            ? mb_knn_default_candidates(o.k)
				: o.candidates < o.k ? o.k
						     : o.candidates);
	else
		snprintf(search_desc, sizeof search_desc, "%s trees=%d checks=%d",
			ko.search == MB_KNN_FLANN ? "flann" : "kdtree", o.trees, o.checks);
	/* the spacing of a local neighbourhood, however large k (mb-knn(1)) */
	double mean_dist = mb_knn_self_mean(
		idx, o.k < MB_KNN_K_LOCAL ? o.k : MB_KNN_K_LOCAL, SELF_SAMPLES);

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
