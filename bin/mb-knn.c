/* mb-knn - the k nearest uniform matching vectors of each texel's uniform
 * key, with far outliers removed (paper §3.3, "Neighborhood Selection"). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-match.h"
#include "boot/mb-knn.h"

static const char usage[] =
	"mb-knn [-gn] [-k n] [-x | -a | -F] [-e energy] [-t trees] [-c checks] [-r candidates]\n"
	"              [-o factor] [-j threads] match.mbs";

#define BLOCK 8192        /* records searched at once */
#define SELF_SAMPLES 2048 /* matching vectors behind KNN_MEAN_DIST */
#define GRAM_SUB 64       /* records whose Gram matrices one task makes */

struct options {
	int k;
	int search; /* -1 by size, else enum mb_knn_search */
	int trees, checks, threads;
	double energy;  /* -e; 0: the forest on all coordinates */
	int candidates; /* -r; 0: mb_knn_default_candidates(k) */
	double outlier; /* -o; 0 keeps every neighbour */
	int print_k;    /* -n: print k and stop */
	int gram;       /* -g: append nbr_gram */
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
	while ((c = getopt(argc, argv, "gnk:xaFe:t:c:r:o:j:")) != -1) {
		switch (c) {
		case 'g': o->gram = 1; break;
		case 'n': o->print_k = 1; break;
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

/* The index of the matching table and what every output stream says of it. */
struct search {
	const struct options *o;
	struct mbs_table *match;
	float *vectors;
	int dim;
	struct mb_knn *idx;
	char desc[160];   /* KNN_SEARCH */
	double mean_dist; /* KNN_MEAN_DIST */
};

/* Output layout: the input's fields except any earlier nbr, nbr_dist and
 * nbr_gram (ours, replaced), then nbr, nbr_dist and with -g nbr_gram. */
struct layout {
	struct mbs_header out;
	int *from;                   /* output field -> input field, -1 for ours */
	int nbr, nbr_dist, nbr_gram; /* output field indices; nbr_gram -1 without -g */
};


static void
make_layout(struct layout *l, const struct mbs_header *in, int k, int gram)
{
	mbs_header_derive(&l->out, in);
	static const char *const ours[] = { "nbr", "nbr_dist", "nbr_gram" };
	for (int o = 0; o < 3; o++) {
		int i = mbs_find_field(&l->out, ours[o]);
		if (i >= 0)
			mbs_remove_field(&l->out, i);
	}
	l->nbr = mbs_add_field(&l->out, "nbr", MBS_I32, (size_t)k);
	l->nbr_dist = mbs_add_field(&l->out, "nbr_dist", MBS_F32, (size_t)k);
	l->nbr_gram = gram ? mbs_add_field(&l->out, "nbr_gram", MBS_F64, mb_lle_gram_elems(k)) : -1;
	l->from = mb_mallocarray(l->out.nfields, sizeof *l->from);
	for (size_t f = 0; f < l->out.nfields; f++)
		l->from[f] = (int)f == l->nbr || (int)f == l->nbr_dist || (int)f == l->nbr_gram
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
	double *gram; /* -g: n x mb_lle_gram_elems(k) */
};

/* One stream's search: the blocks in turn and what reading, searching and
 * writing them needs. */
struct run {
	struct mbs_reader *r;
	const struct mbs_field *uf;
	struct layout l;
	const struct mb_knn *idx;
	const float *table; /* the matching vectors, M x dim */
	int dim, k, threads;
	unsigned char *raw; /* BLOCK input records */
	struct block blocks[2];
	struct mbs_writer *w;
	double limit;
	struct mb_progress *pr;
	int ended; /* a short block ended the stream */
};

/* A block's records in one read, then its keys checked and taken out and
 * the other fields copied to the output. */
static size_t
read_block(void *ctx, int slot)
{
	struct run *u = ctx;
	struct mbs_reader *r = u->r;
	struct block *b = &u->blocks[slot];
	if (u->ended)
		return b->n = 0;
	size_t out_rs = u->l.out.record_size, in_rs = r->hdr.record_size;
	int64_t first = r->index;
	b->n = mbs_read_records(r, u->raw, BLOCK);
	int64_t after = r->index;
	for (size_t i = 0; i < b->n; i++) {
		const unsigned char *rec = u->raw + i * in_rs;
		size_t bad = mbs_nonfinite(u->uf, rec);
		if (bad) {
			r->index = first + (int64_t)i + 1; /* for the message */
			mbs_die_record(r, "ukey has %zu NaN or infinite element%s", bad,
				bad > 1 ? "s" : "");
		}
		mbs_get_f32(u->uf, rec, b->q + i * (size_t)u->dim);
		copy_fields(&u->l, &r->hdr, rec, b->out + i * out_rs);
	}
	r->index = after;
	u->ended = b->n < BLOCK;
	return b->n;
}

/* A task's scratch for the Gram matrices: the candidates, mb_lle_gram's rows
 * and its matrix. */
struct gram_scratch {
	const float **cand;
	int *slot;
	double *dm, *c;
};

struct gram_job {
	struct run *u;
	struct block *b;
};

static void *
gram_scratch_new(void *ctx)
{
	const struct run *u = ((const struct gram_job *)ctx)->u;
	if (!u->blocks[0].gram)
		return NULL;
	size_t k = (size_t)u->k, n1 = k + 1;
	struct gram_scratch *g;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *g) +
		mb_arena_size(k, sizeof *g->cand) + mb_arena_size(n1, sizeof *g->slot) +
		mb_arena_size(mb_lle_gram_scratch(u->dim, u->k), sizeof *g->dm) +
		mb_arena_size(n1 * n1, sizeof *g->c));
	g = mb_arena_take(&a, 1, sizeof *g);
	g->cand = mb_arena_take(&a, k, sizeof *g->cand);
	g->slot = mb_arena_take(&a, n1, sizeof *g->slot); /* the key's too */
	g->dm = mb_arena_take(&a, mb_lle_gram_scratch(u->dim, u->k), sizeof *g->dm);
	g->c = mb_arena_take(&a, n1 * n1, sizeof *g->c);
	return g;
}

/* The outliers removed, then with -g each record's nbr_gram: the Gram
 * matrix of its neighbours less its key and its key (mb_lle_gram) in the
 * slots' order, the key last, upper triangle by columns (element (i, j), i
 * <= j, at j (j + 1) / 2 + i), 0 where a slot is empty (mbnbr(5)). */
static void
finish_records(void *ctx, int task, void *scratch)
{
	const struct gram_job *j = ctx;
	const struct run *u = j->u;
	struct block *b = j->b;
	struct gram_scratch *g = scratch;
	size_t first = (size_t)task * GRAM_SUB,
	       end = first + GRAM_SUB < b->n ? first + GRAM_SUB : b->n;
	int k = u->k;
	size_t ge = mb_lle_gram_elems(k);
	for (size_t i = first; i < end; i++) {
		int32_t *nb = b->nbr + i * (size_t)k;
		mb_knn_remove_outliers(k, nb, b->dist + i * (size_t)k, u->limit);
		if (!b->gram)
			continue;
		const float *key = b->q + i * (size_t)u->dim;
		int n = 0;
		for (int s = 0; s < k; s++)
			if (nb[s] >= 0) {
				g->slot[n] = s;
				g->cand[n++] = u->table + (size_t)nb[s] * (size_t)u->dim;
			}
		g->slot[n] = k; /* the key */
		double *out = b->gram + i * ge;
		memset(out, 0, ge * sizeof *out);
		mb_lle_gram(u->dim, n, key, g->cand, g->dm, g->c);
		for (int q = 0; q <= n; q++)
			for (int p = 0; p <= q; p++) {
				size_t sp = (size_t)g->slot[p], sq = (size_t)g->slot[q];
				out[sq * (sq + 1) / 2 + sp] =
					g->c[(size_t)q * (size_t)(n + 1) + (size_t)p];
			}
	}
}

static void
search_block(void *ctx, int slot)
{
	struct run *u = ctx;
	struct block *b = &u->blocks[slot];
	mb_knn_search(u->idx, b->q, b->n, u->k, b->nbr, b->dist);
	struct gram_job j = { u, b };
	mb_run_blocks(&(struct mb_blocks){ (int)((b->n + GRAM_SUB - 1) / GRAM_SUB), finish_records,
			      gram_scratch_new, free, &j },
		u->threads);
}

static void
write_block(void *ctx, int slot)
{
	struct run *u = ctx;
	const struct block *b = &u->blocks[slot];
	const struct mbs_field *nf = &u->l.out.fields[u->l.nbr],
			       *df = &u->l.out.fields[u->l.nbr_dist],
			       *gf = u->l.nbr_gram >= 0 ? &u->l.out.fields[u->l.nbr_gram] : NULL;
	int k = u->k;
	int64_t nb64[4096];
	for (size_t i = 0; i < b->n; i++) {
		const int32_t *nb = b->nbr + i * (size_t)k;
		unsigned char *dst = b->out + i * u->l.out.record_size;
		for (int s = 0; s < k; s++)
			nb64[s] = nb[s];
		mbs_put_i64(nf, dst, nb64);
		mbs_put_f32(df, dst, b->dist + i * (size_t)k);
		if (gf)
			mbs_put_f64(gf, dst, b->gram + i * mb_lle_gram_elems(k));
		mbs_write(u->w, dst);
	}
	mb_progress_step(u->pr, (int64_t)b->n);
}

/* Reading the next block and writing the last run beside the search of the
 * current one: the search threads and the stream overlap. */
static void
process_stream(struct mbs_reader *r, void *arg)
{
	const struct search *s = arg;
	const struct options *o = s->o;
	const struct mbs_table *match = s->match;
	int dim = s->dim;
	struct run u = { .r = r,
		.idx = s->idx,
		.table = s->vectors,
		.dim = dim,
		.k = o->k,
		.threads = o->threads };
	u.uf = mbs_need_field(&r->hdr, "ukey", 0, r->name);
	if (u.uf->count != (size_t)dim)
		mb_die("%s: ukey has %zu elements, %s has DIM %d", r->name, u.uf->count,
			match->name, dim);
	make_layout(&u.l, &r->hdr, o->k, o->gram);
	mbs_nest(&u.l.out, match->name, &match->hdr);
	mbs_set(&u.l.out, "K", "%d", o->k);
	mbs_set(&u.l.out, "KNN_MEAN_DIST", "%.9g", s->mean_dist);
	mbs_set(&u.l.out, "KNN_OUTLIER", "%.9g", o->outlier);
	mbs_set(&u.l.out, "KNN_SEARCH", "%s", s->desc);
	u.w = mbs_create("-", &u.l.out);
	size_t k = (size_t)o->k;
	if (k > 4096)
		mb_die("internal error: k too large");
	for (int i = 0; i < 2; i++) {
		struct block *b = &u.blocks[i];
		b->out = mb_calloc(BLOCK, u.l.out.record_size);
		b->q = mb_mallocarray(BLOCK, (size_t)dim * sizeof *b->q);
		b->nbr = mb_mallocarray(BLOCK * k, sizeof *b->nbr);
		b->dist = mb_mallocarray(BLOCK * k, sizeof *b->dist);
		b->gram = o->gram ? mb_mallocarray(BLOCK, mb_lle_gram_elems(o->k) * sizeof *b->gram)
				  : NULL;
	}
	u.raw = mb_mallocarray(BLOCK, r->hdr.record_size);
	u.limit = o->outlier * s->mean_dist;
	u.pr = mb_progress_new("texels", r->hdr.count);
	mb_overlap_run(&(struct mb_overlap){ read_block, search_block, write_block, &u });
	mb_progress_end(u.pr);
	mbs_end_stream(u.w);
	free(u.raw);
	for (int i = 0; i < 2; i++) {
		free(u.blocks[i].out);
		free(u.blocks[i].q);
		free(u.blocks[i].nbr);
		free(u.blocks[i].dist);
		free(u.blocks[i].gram);
	}
	free(u.l.from);
	mbs_header_free(&u.l.out);
}

/* Loads the table, sets o->k when it was left to the table, builds the index
 * the options ask for (by size when none) and measures its spacing. */
static void
build_search(struct search *s, struct options *o)
{
	s->o = o;
	mb_blas_threads(1);
	s->vectors = mb_match_load(o->match, &s->match, &s->dim);
	size_t m = s->match->n;
	if (!o->k)
		o->k = mb_knn_default_k(m);
	struct mb_knn_opts ko = {
		.trees = o->trees, .checks = o->checks, .threads = o->threads, .seed = 1
	};
	if (o->search >= 0)
		ko.search = (enum mb_knn_search)o->search;
	else
		ko.search = (double)m * s->dim <= (double)MB_KNN_EXACT_DEFAULT_ELEMS
			? MB_KNN_EXACT
			: MB_KNN_FOREST;
	struct mb_knn_projection kp = { ko.search == MB_KNN_FOREST ? o->energy : 0, o->candidates };
	s->idx = mb_knn_build_projected(s->vectors, m, s->dim, &ko, &kp);
	double kept;
	int pdims = mb_knn_dims(s->idx, &kept);
	if (ko.search == MB_KNN_EXACT)
		snprintf(s->desc, sizeof s->desc, "exact");
	else if (pdims > 0) /* candidates as the search takes them: at least k */
		snprintf(s->desc, sizeof s->desc,
			"kdtree trees=%d checks=%d components=%d energy=%.4f candidates=%d",
			o->trees, o->checks, pdims, kept,
			o->candidates <= 0             ? mb_knn_default_candidates(o->k)
				: o->candidates < o->k ? o->k
						       : o->candidates);
	else
		snprintf(s->desc, sizeof s->desc, "%s trees=%d checks=%d",
			ko.search == MB_KNN_FLANN ? "flann" : "kdtree", o->trees, o->checks);
	/* the spacing of a local neighbourhood, however large k (mb-knn(1)) */
	s->mean_dist = mb_knn_self_mean(
		s->idx, o->k < MB_KNN_K_LOCAL ? o->k : MB_KNN_K_LOCAL, SELF_SAMPLES);
}

static void
free_search(struct search *s)
{
	mb_knn_free(s->idx);
	free(s->vectors);
	mbs_free_table(s->match);
}

/* -n: the k a search would take, from the table's header alone (its COUNT),
 * for what must know k before any neighbour is found (mb.mk's tiles). */
static void
print_k(const struct options *o)
{
	struct mbs_reader *r = mbs_open(o->match);
	int64_t m = mbs_reader_header(r)->count;
	if (m < 0)
		mb_die("%s: no COUNT", mbs_reader_name(r));
	printf("%d\n", o->k ? o->k : mb_knn_default_k((size_t)m));
	mbs_close(r);
	mb_close_stdout();
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	if (o.print_k) {
		print_k(&o);
		return 0;
	}
	struct search s;
	build_search(&s, &o);
	mb_knn_each_stream(process_stream, &s);
	free_search(&s);
	return 0;
}
