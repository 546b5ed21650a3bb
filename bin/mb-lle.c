/* mb-lle - the weights that combine each texel's neighbouring matching
 * vectors into its uniform key (paper §3.2 eq. 5-6, §3.3 eq. 11-12). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-knn.h"
#include "boot/mb-match.h"

static const char usage[] = "mb-lle [-g] [-m soft|convex|nonneg|lle|nearest|global|nnls] [-e eps] "
			    "[-l locality] [-s sum_weight] [-j threads] match.mbs";

#define BLOCK 4096     /* records weighed at once */
#define READ_PIECE 256 /* records read at once: a few hundred kB */
#define WEIGH_SUB 64   /* records weighed by one thread at a time */

struct options {
	enum mb_lle_method method;
	struct mb_lle_params par;
	int threads;
	int gram; /* -g: the Gram matrices from nbr_gram, the table's header only */
	const char *match;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	*o = (struct options){ .method = MB_LLE_SOFT,
		.par = { .eps = 1e-6, .sum_weight = MB_LLE_SOFT_DEFAULT },
		.threads = 2 };
	int c, m, nl = 0, ns = 0;
	while ((c = getopt(argc, argv, "gm:e:l:s:j:")) != -1) {
		switch (c) {
		case 'g': o->gram = 1; break;
		case 'm':
			if ((m = mb_lle_method_parse(optarg)) < 0)
				mb_usage_error("-m: unknown method '%s' (soft, convex, nonneg, "
					       "lle, nearest, global, nnls)",
					optarg);
			o->method = (enum mb_lle_method)m;
			break;
		case 'e': o->par.eps = mb_opt_real(optarg, 0, 1, "-e"); break;
		case 'l':
			o->par.locality = mb_opt_real(optarg, 0, 1e6, "-l");
			nl = 1;
			break;
		case 's':
			o->par.sum_weight = mb_opt_real(optarg, 0, MB_LLE_SUM_HARD, "-s");
			ns = 1;
			break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	}
	if (nl && o->method != MB_LLE_CONVEX && o->method != MB_LLE_NONNEG &&
		o->method != MB_LLE_SOFT)
		mb_usage_error("-l applies to -m soft, convex and nonneg only");
	if (ns && o->method != MB_LLE_SOFT)
		mb_usage_error("-s applies to -m soft only");
	if (o->gram && o->method != MB_LLE_CONVEX && o->method != MB_LLE_NONNEG &&
		o->method != MB_LLE_SOFT)
		mb_usage_error("-g applies to -m soft, convex and nonneg only");
	if (o->method != MB_LLE_SOFT)
		o->par.sum_weight = 0;
	if (argc - optind != 1)
		mb_usage_error(argc - optind ? "too many arguments" : "no matching vector table");
	o->match = argv[optind];
}

static int
is_global(enum mb_lle_method m)
{
	return m == MB_LLE_GLOBAL || m == MB_LLE_NNLS;
}

/* The shared, read-only state of a run. */
struct context {
	const struct options *o;
	struct mbs_table *match; /* its header and name */
	int dim;
	size_t m;
	float *vectors;     /* M x DIM; NULL with -g */
	const float **rows; /* M pointers into vectors; NULL with -g */
	double *global_a;   /* DIM x M, global methods only */
	int k_in, k_out;    /* slots read (nbr) and written */
};

/* One block of records and its results. */
struct block {
	size_t n;
	float *keys;     /* n x DIM */
	int32_t *nbr_in; /* n x k_in (local methods) */
	double *gram;    /* -g: n x mb_lle_gram_elems(k_in), the records' nbr_gram */
	int32_t *nbr;    /* n x k_out */
	float *dist, *w; /* n x k_out */
	int *failed;     /* n */
};

/* A worker thread's scratch. */
struct scratch {
	double *work, *w;
	const float **cand;
	int *slot;
	double *c; /* -g: (n + 1)^2, one record's Gram matrix */
};


/* The weighing of one block: records in sub-blocks of WEIGH_SUB. */
struct weighing {
	const struct context *ctx;
	struct block *b;
};

static int
by_weight(const void *pa, const void *pb, void *arg)
{
	const double *w = arg;
	int a = *(const int *)pa, b = *(const int *)pb;
	if (w[a] != w[b])
		return w[a] > w[b] ? -1 : 1;
	return (a > b) - (a < b);
}

static int
candidates(const struct context *c)
{
	return is_global(c->o->method) ? (int)c->m : c->k_in;
}

static void *
scratch_new(void *arg)
{
	const struct weighing *g = arg;
	const struct context *c = g->ctx;
	size_t ncand = (size_t)candidates(c),
	       nwork = mb_lle_work_size(c->o->method, c->dim, (int)ncand) + 1;
	struct scratch *s;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *s) +
		mb_arena_size(nwork, sizeof *s->work) + mb_arena_size(ncand, sizeof *s->w) +
		mb_arena_size(ncand, sizeof *s->cand) + mb_arena_size(ncand + 1, sizeof *s->slot) +
		mb_arena_size((ncand + 1) * (ncand + 1), sizeof *s->c));
	s = mb_arena_take(&a, 1, sizeof *s);
	s->work = mb_arena_take(&a, nwork, sizeof *s->work);
	s->w = mb_arena_take(&a, ncand, sizeof *s->w);
	s->cand = mb_arena_take(&a, ncand, sizeof *s->cand);
	s->slot = mb_arena_take(&a, ncand + 1, sizeof *s->slot);
	s->c = mb_arena_take(&a, (ncand + 1) * (ncand + 1), sizeof *s->c);
	return s;
}

/* Weighs records [first, end) of the block: each record independent of the
 * others, so the output does not depend on the thread count. */
static void
weigh_records(void *arg, int block, void *scratch_arg)
{
	const struct weighing *g = arg;
	const struct context *c = g->ctx;
	struct block *b = g->b;
	struct scratch *sc = scratch_arg;
	size_t first = (size_t)block * WEIGH_SUB,
	       end = first + WEIGH_SUB < b->n ? first + WEIGH_SUB : b->n;
	int global = is_global(c->o->method);
	int ncand = candidates(c);
	double *work = sc->work, *w = sc->w;
	const float **cand = sc->cand;
	int *slot = sc->slot;
	size_t ko = (size_t)c->k_out;
	for (size_t i = first; i < end; i++) {
		const float *key = b->keys + i * (size_t)c->dim;
		int32_t *nbr = b->nbr + i * ko;
		float *dist = b->dist + i * ko, *wo = b->w + i * ko;
		b->failed[i] = 0;
		if (global) {
			if (mb_lle_weights(c->o->method, c->dim, ncand, key, c->rows, c->global_a,
				    &c->o->par, w, work)) {
				b->failed[i] = 1;
				continue;
			}
			int nz = 0;
			for (int p = 0; p < ncand; p++)
				if (w[p] > 0)
					slot[nz++] = p;
			qsort_r(slot, (size_t)nz, sizeof *slot, by_weight, w);
			for (size_t s = 0; s < ko; s++) {
				int p = s < (size_t)nz ? slot[s] : -1;
				nbr[s] = p;
				dist[s] = p >= 0
					? (float)sqrt(mb_lle_dist2(key, c->rows[p], c->dim))
					: -1;
				wo[s] = p >= 0 ? (float)w[p] : 0;
			}
			continue;
		}
		const int32_t *in = b->nbr_in + i * (size_t)c->k_in;
		if (i + 1 < end && c->rows) {
			/* the next texel's candidates are scattered over a table of
			 * gigabytes: fetch them while this one is weighed */
			const int32_t *nx = in + c->k_in;
			for (int s = 0; s < c->k_in; s++)
				if (nx[s] >= 0)
					for (int e = 0; e < c->dim; e += 16)
						__builtin_prefetch(c->rows[nx[s]] + e);
		}
		int n = 0;
		for (int s = 0; s < c->k_in; s++)
			if (in[s] >= 0) {
				slot[n] = s;
				cand[n++] = c->rows ? c->rows[in[s]] : NULL;
			}
		for (size_t s = 0; s < ko; s++)
			wo[s] = 0;
		if (n == 0) {
			b->failed[i] = 2;
			continue;
		}
		struct mb_lle_params par = c->o->par;
		if (b->gram) {
			/* this record's candidates' part of nbr_gram, the key last */
			const double *packed = b->gram + i * mb_lle_gram_elems(c->k_in);
			size_t n1 = (size_t)n + 1;
			slot[n] = c->k_in;
			for (size_t q = 0; q < n1; q++)
				for (size_t p = 0; p <= q; p++) {
					size_t sp = (size_t)slot[p], sq = (size_t)slot[q];
					sc->c[q * n1 + p] = packed[sq * (sq + 1) / 2 + sp];
				}
			par.gram = sc->c;
		}
		if (mb_lle_weights(c->o->method, c->dim, n, key, cand, NULL, &par, w, work)) {
			b->failed[i] = 1;
			continue;
		}
		for (int p = 0; p < n; p++)
			wo[slot[p]] = (float)w[p];
	}
}

/* Output layout: the input's fields except those we write, then ours. */
struct layout {
	struct mbs_header out;
	int *from;
	int nbr, dist, w; /* -1 when not written */
};

static void
drop_field(struct mbs_header *h, const char *name)
{
	int i = mbs_find_field(h, name);
	if (i >= 0)
		mbs_remove_field(h, i);
}

static void
make_layout(struct layout *l, const struct mbs_header *in, int global, int k)
{
	mbs_header_derive(&l->out, in);
	drop_field(&l->out, "w");
	/* the key is read, not written: at DIM 600 it is 96% of a record, and
	 * nothing downstream uses it (mb-lle(1)) */
	drop_field(&l->out, "ukey");
	drop_field(&l->out, "nbr_gram"); /* mb-knn -g's, for us alone */
	l->nbr = l->dist = -1;
	if (global) {
		drop_field(&l->out, "nbr");
		drop_field(&l->out, "nbr_dist");
		l->nbr = mbs_add_field(&l->out, "nbr", MBS_I32, (size_t)k);
		l->dist = mbs_add_field(&l->out, "nbr_dist", MBS_F32, (size_t)k);
	}
	l->w = mbs_add_field(&l->out, "w", MBS_F32, (size_t)k);
	l->from = mb_mallocarray(l->out.nfields, sizeof *l->from);
	for (size_t f = 0; f < l->out.nfields; f++)
		l->from[f] = (int)f == l->nbr || (int)f == l->dist || (int)f == l->w
			? -1
			: mbs_find_field(in, l->out.fields[f].name);
}

/* One stream's weighing: the two blocks in turn and what reading, weighing
 * and writing them needs. */
struct run {
	struct mbs_reader *r;
	const struct context *c;
	const struct mbs_field *uf, *nf; /* nf: local methods only */
	const struct mbs_field *gf;      /* -g: nbr_gram */
	struct layout l;
	struct block blk[2];
	unsigned char *raw[2]; /* the blocks' input records */
	unsigned char *out;    /* one output record */
	int64_t *i64;
	int64_t next, start; /* the first record of the next block read, written */
	struct mbs_writer *wr;
	struct mb_progress *pr;
};

/* Reads and checks the next block, in pieces that stay in cache while their
 * keys are checked and taken out. */
static size_t
read_block(void *arg, int slot)
{
	struct run *u = arg;
	struct mbs_reader *r = u->r;
	const struct context *c = u->c;
	struct block *b = &u->blk[slot];
	size_t in_rs = r->hdr.record_size, ki = (size_t)c->k_in;
	size_t n = 0, got;
	do {
		size_t want = BLOCK - n < READ_PIECE ? BLOCK - n : READ_PIECE;
		got = mbs_read_records(r, u->raw[slot] + n * in_rs, want);
		int64_t after = r->index;
		for (size_t i = n; i < n + got; i++) {
			const unsigned char *rec = u->raw[slot] + i * in_rs;
			size_t bad = mbs_nonfinite(u->uf, rec);
			r->index = u->next + (int64_t)i + 1; /* for the messages */
			if (bad)
				mbs_die_record(r, "ukey has %zu NaN or infinite element%s", bad,
					bad > 1 ? "s" : "");
			mbs_get_f32(u->uf, rec, b->keys + i * (size_t)c->dim);
			if (u->nf) {
				mbs_get_i64(u->nf, rec, u->i64);
				for (size_t s = 0; s < ki; s++) {
					if (u->i64[s] < -1 || u->i64[s] >= (int64_t)c->m)
						mbs_die_record(r,
							"nbr %lld is not a record of %s (%zu "
							"records)",
							(long long)u->i64[s], u->c->match->name,
							c->m);
					b->nbr_in[i * ki + s] = (int32_t)u->i64[s];
				}
			}
			if (u->gf) {
				if (mbs_nonfinite(u->gf, rec))
					mbs_die_record(r, "nbr_gram has a NaN or infinite element");
				mbs_get_f64(u->gf, rec, b->gram + i * mb_lle_gram_elems(c->k_in));
			}
		}
		r->index = after;
		n += got;
		if (got < want)
			break;
	} while (n < BLOCK);
	u->next += (int64_t)n;
	return b->n = n;
}

static void
weigh_block(void *arg, int slot)
{
	struct run *u = arg;
	struct weighing g = { u->c, &u->blk[slot] };
	size_t nsub = (g.b->n + WEIGH_SUB - 1) / WEIGH_SUB;
	mb_run_blocks(&(struct mb_blocks){ (int)nsub, weigh_records, scratch_new, free, &g },
		u->c->o->threads);
}

static void
write_block(void *arg, int slot)
{
	struct run *u = arg;
	const struct block *p = &u->blk[slot];
	const unsigned char *praw = u->raw[slot];
	const struct layout *l = &u->l;
	size_t in_rs = u->r->hdr.record_size, ko = (size_t)u->c->k_out;
	for (size_t i = 0; i < p->n; i++) {
		if (p->failed[i])
			mb_die("%s: record %lld: %s", u->r->name,
				(long long)(u->start + (int64_t)i + 1),
				p->failed[i] == 2 ? "no neighbour (every nbr is -1)"
						  : "the weights could not be solved for");
		for (size_t f = 0; f < l->out.nfields; f++)
			if (l->from[f] >= 0)
				memcpy(u->out + l->out.fields[f].offset,
					praw + i * in_rs + u->r->hdr.fields[l->from[f]].offset,
					l->out.fields[f].size);
		if (l->nbr >= 0) {
			for (size_t s = 0; s < ko; s++)
				u->i64[s] = p->nbr[i * ko + s];
			mbs_put_i64(&l->out.fields[l->nbr], u->out, u->i64);
			mbs_put_f32(&l->out.fields[l->dist], u->out, p->dist + i * ko);
		}
		mbs_put_f32(&l->out.fields[l->w], u->out, p->w + i * ko);
		mbs_write(u->wr, u->out);
	}
	u->start += (int64_t)p->n;
	mb_progress_step(u->pr, (int64_t)p->n);
}

static void
process_stream(struct mbs_reader *r, void *arg)
{
	struct context *c = arg;
	const struct mbs_table *match = c->match;
	const struct options *o = c->o;
	int global = is_global(o->method);
	struct run u = { .r = r, .c = c };
	u.uf = mbs_need_field(&r->hdr, "ukey", 0, r->name);
	if (u.uf->count != (size_t)c->dim)
		mb_die("%s: ukey has %zu elements, %s has DIM %d", r->name, u.uf->count,
			match->name, c->dim);
	if (!global) {
		u.nf = mbs_need_field(&r->hdr, "nbr", 0, r->name);
		c->k_in = c->k_out = (int)u.nf->count;
		if (o->gram) {
			u.gf = mbs_need_field(
				&r->hdr, "nbr_gram", mb_lle_gram_elems(c->k_in), r->name);
			if (!mb_lle_reduces(o->method, c->dim, c->k_in))
				mb_die("%s: -g: DIM %d is not above K + 1 = %d, so the weights "
				       "need the vectors, not their Gram matrix",
					r->name, c->dim, c->k_in + 1);
		}
	} else {
		c->k_in = 0;
		/* basic solutions: at most DIM non-zero weights, DIM + 1 on the simplex */
		size_t kmax = (size_t)c->dim + (o->method == MB_LLE_GLOBAL);
		c->k_out = (int)(c->m < kmax ? c->m : kmax);
	}
	struct layout *l = &u.l;
	make_layout(l, &r->hdr, global, c->k_out);
	mbs_nest(&l->out, match->name, &match->hdr);
	mbs_set(&l->out, "LLE", "%s", mb_lle_method_name(o->method));
	if (o->method == MB_LLE_LLE)
		mbs_set(&l->out, "LLE_EPS", "%.9g", o->par.eps);
	else
		mbs_unset(&l->out, "LLE_EPS");
	if (o->par.locality > 0)
		mbs_set(&l->out, "LLE_LOCALITY", "%.9g", o->par.locality);
	else
		mbs_unset(&l->out, "LLE_LOCALITY");
	if (o->method == MB_LLE_SOFT)
		mbs_set(&l->out, "LLE_SUM_WEIGHT", "%.9g", o->par.sum_weight);
	else
		mbs_unset(&l->out, "LLE_SUM_WEIGHT");
	if (global)
		mbs_set(&l->out, "K", "%d", c->k_out);
	u.wr = mbs_create("-", &l->out);

	size_t in_rs = r->hdr.record_size, out_rs = l->out.record_size;
	size_t ki = (size_t)c->k_in, ko = (size_t)c->k_out;
	for (int h = 0; h < 2; h++) {
		struct block *b = &u.blk[h];
		b->keys = mb_mallocarray(BLOCK, (size_t)c->dim * sizeof *b->keys);
		b->nbr_in = mb_mallocarray(BLOCK * ki + 1, sizeof *b->nbr_in);
		b->gram = u.gf ? mb_mallocarray(BLOCK, mb_lle_gram_elems(c->k_in) * sizeof *b->gram)
			       : NULL;
		b->nbr = mb_mallocarray(BLOCK * ko, sizeof *b->nbr);
		b->dist = mb_mallocarray(BLOCK * ko, sizeof *b->dist);
		b->w = mb_mallocarray(BLOCK * ko, sizeof *b->w);
		b->failed = mb_calloc(BLOCK, sizeof *b->failed);
		u.raw[h] = mb_mallocarray(BLOCK, in_rs);
	}
	u.out = mb_calloc(1, out_rs);
	u.i64 = mb_mallocarray(ki > ko ? ki : ko, sizeof *u.i64);
	u.pr = mb_progress_new("texels", r->hdr.count);
	mb_overlap_run(&(struct mb_overlap){ read_block, weigh_block, write_block, &u });
	mb_progress_end(u.pr);
	mbs_end_stream(u.wr);
	for (int h = 0; h < 2; h++) {
		free(u.blk[h].keys);
		free(u.blk[h].nbr_in);
		free(u.blk[h].gram);
		free(u.blk[h].nbr);
		free(u.blk[h].dist);
		free(u.blk[h].w);
		free(u.blk[h].failed);
		free(u.raw[h]);
	}
	free(u.out);
	free(u.i64);
	free(l->from);
	mbs_header_free(&l->out);
}

/* The matching table and what the method needs of it. */
static void
load_context(struct context *c, const struct options *o)
{
	*c = (struct context){ .o = o };
	mb_blas_threads(1);
	if (o->gram) { /* the header: its COUNT bounds nbr, its DIM the keys */
		c->match = mb_match_header(o->match, &c->dim);
		c->m = c->match->n;
		return;
	}
	c->vectors = mb_match_load(o->match, &c->match, &c->dim);
	c->m = c->match->n;
	c->rows = mb_mallocarray(c->m, sizeof *c->rows);
	for (size_t i = 0; i < c->m; i++)
		c->rows[i] = c->vectors + i * (size_t)c->dim;
	if (is_global(o->method)) {
		if (c->m > 0x7fffffff)
			mb_die("%s: too many matching vectors for a global fit", c->match->name);
		c->global_a = mb_lle_global_matrix(c->dim, (int)c->m, c->rows);
	}
}

static void
free_context(struct context *c)
{
	free(c->global_a);
	free(c->rows);
	free(c->vectors);
	mbs_free_table(c->match);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	struct context c;
	load_context(&c, &o);
	mb_knn_each_stream(process_stream, &c);
	free_context(&c);
	return 0;
}
