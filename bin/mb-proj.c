/* mb-proj - project keys (paper eq. 9) or representatives (eq. 7, 10) into
 * the uniform space of an svd.mbs (sec. 3.3), a block of records at a time
 * through BLAS. */
#include <math.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "la/mb-la.h"
#include "boot/mb-proj.h"
#include "boot/mb-transport.h"

static const char usage[] = "mb-proj [-r [-v x,y,z] | -C camera [-t tiles]] [-j threads] svd.mbs "
			    "[keys.mbs | reps.mbs [refs.mbs]]";

struct options {
	int reps;     /* -r: matching vectors of representatives */
	int threads;  /* -j */
	int has_view; /* -v: project the representatives at this view, not o* */
	double view[3];
	const char *view_arg;
	const char *camera;    /* -C: carry each texel's key from its own view to o* */
	int tiles;             /* -t: the transport's grid of views, tiles x tiles */
	const char *reps_file; /* with -C */
	const char *svd;
	const char *input; /* NULL: stdin */
	const char *refs;  /* -r with a third file: enlarged references ("-": stdin) */
};

/*
 * Work is cut into sub-blocks of a fixed number of records, whatever the
 * thread count, and each sub-block is one BLAS call of its own shape: the
 * output is then byte-identical for any -j.
 */
enum { KEY_BLOCK = 1024, KEY_SUB = 64, REP_SUB = 16, REP_BLOCK_MAX = 256 };
#define REP_BLOCK_BYTES (64u << 20) /* raw representative records held at once */

/* ---- the sub-blocks of one block on mb_run_blocks, each told its worker
 * (the index of the per-thread buffers it uses) ---- */

struct indexed_job {
	void (*task)(void *ctx, size_t sub, int worker);
	void *ctx;
	atomic_int workers;
	int id[MB_MAX_THREADS];
};

static void *
take_worker(void *v)
{
	struct indexed_job *j = v;
	int w = atomic_fetch_add(&j->workers, 1);
	j->id[w] = w;
	return &j->id[w];
}

static void
run_indexed(void *v, int block, void *worker)
{
	struct indexed_job *j = v;
	j->task(j->ctx, (size_t)block, *(int *)worker);
}

static void
run_parallel(int threads, size_t nsub, void (*task)(void *, size_t, int), void *ctx)
{
	struct indexed_job j = { task, ctx, 0, { 0 } };
	struct mb_blocks b = { (int)nsub, run_indexed, take_worker, NULL, &j };
	mb_run_blocks(&b, threads < (int)nsub ? threads : (int)nsub);
}

/* VIEW of a stream must be the svd's o* when the stream names one. */
static void
check_view(
	const struct mbs_header *h, const struct mb_proj *p, const char *src, const char *svdname)
{
	double v[3];
	if (!mbs_get(h, "VIEW"))
		return;
	mbs_need_reals(h, "VIEW", v, 3, src);
	for (int k = 0; k < 3; k++)
		if (!(fabs(v[k] - p->view[k]) <= 1e-6))
			mb_die("%s: VIEW=%s is not the view of %s", src, mbs_get(h, "VIEW"),
				svdname);
}

/* ---- uniform keys (eq. 9) ---- */

struct key_block {
	const struct mb_proj *p;
	size_t m;
	float *keys, *ukeys;
	double **work;
	const struct mb_transport *tr; /* NULL: keys at o* */
	size_t base;                   /* texel index of the block's first record */
	double **twork;
};

static void
key_task(void *v, size_t sub, int worker)
{
	struct key_block *b = v;
	size_t first = sub * KEY_SUB, m = b->m - first < KEY_SUB ? b->m - first : KEY_SUB;
	mb_proj_ukeys(b->p, m, b->keys + first * 3 * (size_t)b->p->n,
		b->ukeys + first * (size_t)b->p->dim, b->work[worker]);
	if (b->tr)
		for (size_t i = 0; i < m; i++)
			mb_transport_apply(b->tr, b->p, b->base + first + i,
				b->ukeys + (first + i) * (size_t)b->p->dim, b->twork[worker]);
}

static void
project_keys(const struct options *o, const struct mb_proj *p, const struct mbs_table *svd)
{
	struct mbs_reader *rd = mbs_open(o->input);
	const char *name = mbs_reader_name(rd);
	size_t n3 = 3 * (size_t)p->n, dim = (size_t)p->dim;
	struct key_block b = { p, 0, NULL, NULL, NULL, NULL, 0, NULL };
	struct mb_transport tr;
	int have_tr = 0;

	b.keys = mb_mallocarray((size_t)KEY_BLOCK * n3, sizeof(float));
	b.ukeys = mb_mallocarray((size_t)KEY_BLOCK * dim, sizeof(float));
	b.work = mb_mallocarray((size_t)o->threads, sizeof *b.work);
	for (int t = 0; t < o->threads; t++)
		b.work[t] = mb_mallocarray(mb_proj_ukey_work_size(p, KEY_SUB), sizeof(double));
	do {
		const struct mbs_header *in = mbs_reader_header(rd);
		long long n = mbs_need_int(in, "N", 1, 1 << 20, name);
		if (n != p->n)
			mb_die("%s: N=%lld keys, but %s is for N=%d", name, n, svd->name, p->n);
		const struct mbs_field *kf = mbs_need_field(in, "key", n3, name);
		check_view(in, p, name, svd->name);
		if (mbs_get(in, "LIGHT_RES") &&
			mbs_need_int(in, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, name) != p->light_res)
			mb_die("%s: LIGHT_RES=%s, but %s is for LIGHT_RES=%d", name,
				mbs_get(in, "LIGHT_RES"), svd->name, p->light_res);
		if (mbs_find_field(in, "ukey") >= 0)
			mb_die("%s: already has a field 'ukey'", name);
		if (o->camera) {
			if (in->width <= 0 || in->height <= 0)
				mb_die("%s: not a spatial stream (-C needs each texel's position)",
					name);
			if (!have_tr) {
				mb_transport_make(&tr, p, o->camera, o->reps_file, o->tiles,
					(int)in->width, (int)in->height, o->threads);
				have_tr = 1;
				b.tr = &tr;
				b.twork = mb_mallocarray((size_t)o->threads, sizeof *b.twork);
				for (int t = 0; t < o->threads; t++)
					b.twork[t] = mb_mallocarray(
						mb_transport_work_size(&tr, p), sizeof(double));
			} else if (in->width != tr.width || in->height != tr.height)
				mb_die("%s: streams of different sizes (-C)", name);
		}
		b.base = 0;

		struct mbs_header out;
		mbs_header_derive(&out, in);
		mbs_nest(&out, svd->name, &svd->hdr);
		if (have_tr) {
			mbs_set(&out, "VIEW_TRANSPORT", "%s", o->camera);
			mbs_set(&out, "VIEW_TILES", "%d", tr.tiles);
			mbs_set(&out, "VIEW_SPREAD_DEG", "%.4f", tr.spread_deg);
			mbs_set(&out, "VIEW_FIT_ERR", "%.6g", tr.fit_err);
		}
		int ufi = mbs_add_field(&out, "ukey", MBS_F32, dim);
		const struct mbs_field *uf = &out.fields[ufi];
		size_t insize = in->record_size, outsize = out.record_size;
		unsigned char *recs = mb_calloc(KEY_BLOCK, outsize);
		struct mbs_writer *w = mbs_create("-", &out);
		struct mb_progress *pr = mb_progress_new("texels", in->count);
		const void *rec = (const void *)1;
		while (rec) {
			b.m = 0;
			while (b.m < KEY_BLOCK && (rec = mbs_read(rd))) {
				if (mbs_nonfinite(kf, rec))
					mbs_die_record(rd, "key has %zu non-finite elements",
						mbs_nonfinite(kf, rec));
				memcpy(recs + b.m * outsize, rec, insize);
				mbs_get_f32(kf, rec, b.keys + b.m * n3);
				b.m++;
			}
			run_parallel(o->threads, (b.m + KEY_SUB - 1) / KEY_SUB, key_task, &b);
			for (size_t i = 0; i < b.m; i++) {
				mbs_put_f32(uf, recs + i * outsize, b.ukeys + i * dim);
				mbs_write(w, recs + i * outsize);
			}
			mb_progress_step(pr, (int64_t)b.m);
			b.base += b.m;
			if (have_tr && b.base > (size_t)tr.width * tr.height)
				mb_die("%s: more records than WIDTH x HEIGHT", name);
		}
		mb_progress_end(pr);
		mbs_end_stream(w);
		free(recs);
		mbs_header_free(&out);
	} while (mbs_next_stream(rd));
	for (int t = 0; t < o->threads; t++)
		free(b.work[t]);
	free(b.work);
	if (have_tr) {
		for (int t = 0; t < o->threads; t++)
			free(b.twork[t]);
		free(b.twork);
		mb_transport_free(&tr);
	}
	free(b.keys);
	free(b.ukeys);
	mbs_close(rd);
	mb_close_stdout();
}

/* ---- uniform matching vectors (eq. 10) ---- */

/*
 * VIEW of a matching table is the view its slices were taken at: o* of the
 * svd, or that of -v, when it differs from o* (VIEW_STAR then keeps o*).
 */
static void
set_view(struct mbs_header *out, const struct mb_proj *p)
{
	double v[3];
	mbs_need_reals(out, "VIEW", v, 3, "svd.mbs");
	/* (the svd's VIEW is normalised on loading: not an exact comparison) */
	if (fabs(v[0] - p->view[0]) < 1e-7 && fabs(v[1] - p->view[1]) < 1e-7 &&
		fabs(v[2] - p->view[2]) < 1e-7)
		return;
	mbs_set(out, "VIEW_STAR", "%s", mbs_get(out, "VIEW"));
	mbs_set(out, "VIEW", "%.9g,%.9g,%.9g", p->view[0], p->view[1], p->view[2]);
}

struct rep_block {
	const struct mb_proj *p;
	const struct mb_brdf_fields *bf;
	size_t m, insize;
	const unsigned char *raw; /* m input records */
	float *slices;            /* per sub-block: 3 x REP_SUB x NI */
	float *match;             /* m x DIM */
	const char **err;         /* m: NULL or why the record was rejected */
	struct mb_brdf *brdf;     /* one a worker */
	struct mb_lightset *ls;   /* one a worker */
};

static void
rep_task(void *v, size_t sub, int worker)
{
	struct rep_block *b = v;
	size_t first = sub * REP_SUB, m = b->m - first < REP_SUB ? b->m - first : REP_SUB;
	size_t ni = (size_t)b->p->ni;
	float *sl = b->slices + first * 3 * ni;

	for (size_t i = 0; i < m; i++) {
		const char *why = mb_brdf_get(
			&b->brdf[worker], b->bf, b->raw + (first + i) * b->insize);
		b->err[first + i] = why;
		if (why) {
			for (int c = 0; c < 3; c++)
				memset(sl + (size_t)c * m * ni + i * ni, 0, ni * sizeof(float));
			continue;
		}
		mb_lightset_eval(&b->ls[worker], &b->brdf[worker], NULL, sl + i * ni, m * ni);
	}
	mb_proj_match(b->p, m, sl, b->match + first * (size_t)b->p->dim);
}

/* Every input field except the BRDF itself (and an earlier rep or match). */
static int
passes_through(const char *name)
{
	static const char *const dropped[] = { "rho_d", "c_s", "ior", "eta", "ndf", "rep", "match" };
	for (size_t i = 0; i < sizeof dropped / sizeof *dropped; i++)
		if (strcmp(name, dropped[i]) == 0)
			return 0;
	return 1;
}

static void
match_header(struct mbs_header *out, const struct mbs_header *in, const struct mbs_table *svd,
	const struct mb_proj *p)
{
	static const char *const keys[] = { "N", "LIGHT_RES", "VIEW", "RANK_R", "RANK_G", "RANK_B",
		"DIM" };
	mbs_header_derive(out, in);
	mbs_nest(out, svd->name, &svd->hdr);
	for (size_t i = 0; i < sizeof keys / sizeof *keys; i++)
		mbs_set(out, keys[i], "%s", mbs_get(&svd->hdr, keys[i]));
	set_view(out, p);
	for (size_t f = out->nfields; f-- > 0;)
		if (!passes_through(out->fields[f].name))
			mbs_remove_field(out, (int)f);
	mbs_add_field(out, "rep", MBS_I32, 1);
	mbs_add_field(out, "match", MBS_F32, (size_t)p->dim);
}

static void
project_reps(const struct options *o, const struct mb_proj *p, const struct mbs_table *svd)
{
	struct mbs_reader *rd = mbs_open(o->input);
	const struct mbs_header *in = mbs_reader_header(rd);
	const char *name = mbs_reader_name(rd);
	struct mb_brdf_fields bf;
	struct mbs_header out;
	size_t ni = (size_t)p->ni, dim = (size_t)p->dim;

	/* (a representative is a whole 4D BRDF: a VIEW of its own, if any, is
	 * not o* and is not checked) */
	mb_brdf_find_fields(&bf, in, name);
	match_header(&out, in, svd, p);

	/* which input field feeds each passed-through output field */
	size_t npass = out.nfields - 2;
	const struct mbs_field **src = mb_mallocarray(npass + 1, sizeof *src);
	for (size_t f = 0; f < npass; f++)
		src[f] = &in->fields[mbs_find_field(in, out.fields[f].name)];
	const struct mbs_field *repf = &out.fields[npass], *matchf = &out.fields[npass + 1];

	/* the block holds at most REP_BLOCK_BYTES of raw records, in whole sub-blocks */
	size_t insize = in->record_size, cap = REP_BLOCK_BYTES / insize;
	cap = cap / REP_SUB * REP_SUB;
	if (cap < REP_SUB)
		cap = REP_SUB;
	if (cap > REP_BLOCK_MAX)
		cap = REP_BLOCK_MAX;

	struct rep_block b = { p, &bf, 0, insize, NULL, NULL, NULL, NULL, NULL, NULL };
	unsigned char *raw = mb_mallocarray(cap, insize);
	b.raw = raw;
	b.slices = mb_mallocarray(cap * 3, ni * sizeof(float));
	b.match = mb_mallocarray(cap, dim * sizeof(float));
	b.err = mb_calloc(cap, sizeof *b.err);
	b.brdf = mb_calloc((size_t)o->threads, sizeof *b.brdf);
	b.ls = mb_calloc((size_t)o->threads, sizeof *b.ls);
	for (int t = 0; t < o->threads; t++) {
		mb_brdf_init(&b.brdf[t], bf.ndf_res);
		mb_proj_lightset(p, &b.ls[t]);
	}
	unsigned char *orec = mb_calloc(1, out.record_size);
	struct mbs_writer *w = mbs_create("-", &out);
	struct mb_progress *pr = mb_progress_new("representatives", in->count);
	int64_t index = 0;
	const void *rec = (const void *)1;
	while (rec) {
		b.m = 0;
		while (b.m < cap && (rec = mbs_read(rd)))
			memcpy(raw + b.m++ * insize, rec, insize);
		run_parallel(o->threads, (b.m + REP_SUB - 1) / REP_SUB, rep_task, &b);
		for (size_t i = 0; i < b.m; i++, index++) {
			const unsigned char *r = raw + i * insize;
			const float *mv = b.match + i * dim;
			if (index > INT32_MAX)
				mb_die("%s: more than %d representatives", name, INT32_MAX);
			if (b.err[i])
				mbs_die_record_at(rd, index + 1, "%s", b.err[i]);
			for (size_t q = 0; q < dim; q++)
				if (!isfinite(mv[q]))
					mbs_die_record_at(
						rd, index + 1, "non-finite matching vector");
			for (size_t f = 0; f < npass; f++)
				memcpy(orec + out.fields[f].offset, r + src[f]->offset,
					src[f]->size);
			int64_t idx = index;
			mbs_put_i64(repf, orec, &idx);
			mbs_put_f32(matchf, orec, mv);
			mbs_write(w, orec);
		}
		mb_progress_step(pr, (int64_t)b.m);
	}
	mb_progress_end(pr);
	if (mbs_next_stream(rd))
		mb_die("%s: more than one stream (join them with mb-cat -j)", name);
	mbs_finish(w);

	for (int t = 0; t < o->threads; t++) {
		mb_brdf_free(&b.brdf[t]);
		mb_lightset_free(&b.ls[t]);
	}
	free(b.brdf);
	free(b.ls);
	free(b.err);
	free(b.match);
	free(b.slices);
	free(raw);
	free(orec);
	free(src);
	mbs_header_free(&out);
	mbs_close(rd);
}

/* ---- matching vectors of enlarged references (sec. 3.4, eq. 13) ---- */

/*
 * A reference (formats/mbref.5) is a base representative and a frame.  Every
 * base of reps.mbs is prepared once, up front; references are then read in
 * blocks of REF_BLOCK, ordered by base and then by normal within the block
 * (so that one base's tables stay in cache and the lightset's work per
 * normal, mb-brdf.h, is done once for all the tangent turns of a normal),
 * cut into sub-blocks of REF_SUB that are one sgemm each, and written back
 * in input order.  A sub-block's composition depends only on the input, so
 * the output is the same for any -j.  While the workers compute one block,
 * the main thread writes the one before and reads the one after.
 */
enum { REF_BLOCK = 8192, REF_SUB = 256 };

struct ref_block {
	size_t m, lit;       /* records; those whose view is above their horizon */
	int64_t first;       /* input index of the block's first record */
	unsigned char *raw;  /* m input records */
	int32_t *rep;        /* m, input order */
	double *frame;       /* 9 m, input order */
	unsigned char *dark; /* m: the view is below the frame's horizon */
	size_t *order;       /* m: input positions, lit ones first, by base,
	                              * then normal */
	size_t *pos;         /* m: position in order of each input record */
	float *match;        /* m x DIM, in order */
};

struct ref_job {
	const struct mb_proj *p;
	const struct mb_brdf *base; /* prepared bases */
	const struct ref_block *blk;
};

/* a thread's buffers for one sub-block at a time */
struct ref_scratch {
	float *slices; /* 3 x REF_SUB x NI */
	struct mb_lightset ls;
};

static void *
ref_scratch_new(void *v)
{
	const struct ref_job *j = v;
	struct ref_scratch *x;
	size_t nsl = (size_t)REF_SUB * 3 * (size_t)j->p->ni;
	struct mb_arena a = mb_arena_new(
		mb_arena_size(1, sizeof *x) + mb_arena_size(nsl, sizeof *x->slices));
	x = mb_arena_take(&a, 1, sizeof *x);
	x->slices = mb_arena_take(&a, nsl, sizeof *x->slices);
	mb_proj_lightset(j->p, &x->ls);
	return x;
}

static void
ref_scratch_free(void *v)
{
	struct ref_scratch *x = v;
	mb_lightset_free(&x->ls);
	free(x);
}

static void
ref_task(void *v, int sub, void *scratch)
{
	struct ref_job *j = v;
	struct ref_scratch *x = scratch;
	const struct ref_block *b = j->blk;
	size_t first = (size_t)sub * REF_SUB,
	       m = b->lit - first < REF_SUB ? b->lit - first : REF_SUB;
	size_t ni = (size_t)j->p->ni;
	float *sl = x->slices;

	for (size_t i = 0; i < m; i++) {
		size_t q = b->order[first + i];
		mb_lightset_eval(
			&x->ls, &j->base[b->rep[q]], b->frame + 9 * q, sl + i * ni, m * ni);
	}
	mb_proj_match(j->p, m, sl, b->match + first * (size_t)j->p->dim);
}

struct prep_ctx {
	const struct mb_reps *reps;
	struct mb_brdf *base;
};

static void
prep_task(void *v, size_t i, int worker)
{
	struct prep_ctx *c = v;
	(void)worker;
	mb_reps_get(c->reps, i, &c->base[i]);
}

/* lit first, then by base, by normal (the frame's third column), input order */
static const struct ref_block *sort_block;
static int
by_base(const void *a, const void *b)
{
	size_t x = *(const size_t *)a, y = *(const size_t *)b;
	int32_t rx = sort_block->rep[x], ry = sort_block->rep[y];
	if (sort_block->dark[x] != sort_block->dark[y])
		return sort_block->dark[x] ? 1 : -1;
	if (rx != ry)
		return rx < ry ? -1 : 1;
	const double *fx = sort_block->frame + 9 * x, *fy = sort_block->frame + 9 * y;
	for (int e = 2; e < 9; e += 3)
		if (fx[e] != fy[e])
			return fx[e] < fy[e] ? -1 : 1;
	return x < y ? -1 : x > y;
}

struct ref_io {
	const struct mb_proj *p;
	struct mbs_reader *rd;
	const struct mbs_field *repf, *framef;
	const struct mb_reps *reps;
	size_t insize, dim;
	struct mbs_header out;
	const struct mbs_field *matchf, **src;
	size_t npass;
	unsigned char *orec;
	struct mbs_writer *w;
	struct mb_progress *pr;
	struct ref_block blk[2]; /* mb_overlap_run's slots */
	struct ref_job job;
	int threads;
};

/* up to REF_BLOCK references into b, checked and ordered; 0 at the end */
static size_t
read_refs(void *v, int slot)
{
	struct ref_io *io = v;
	struct ref_block *b = &io->blk[slot];
	const void *rec;
	b->m = 0;
	b->first = mbs_reader_index(io->rd);
	while (b->m < REF_BLOCK && (rec = mbs_read(io->rd))) {
		int64_t r;
		float fr[9];
		mbs_get_i64(io->repf, rec, &r);
		if (r < 0 || (uint64_t)r >= io->reps->n)
			mbs_die_record(io->rd, "rep %lld is not a record of %s (%zu)", (long long)r,
				io->reps->table->name, io->reps->n);
		mbs_get_f32(io->framef, rec, fr);
		for (int e = 0; e < 9; e++)
			b->frame[9 * b->m + e] = fr[e];
		const char *why = mb_frame_check(b->frame + 9 * b->m);
		if (why)
			mbs_die_record(io->rd, "%s", why);
		/* a reference that does not see o* has a zero slice (mb_brdf_eval
		 * is 0 there) and a zero matching vector: no work */
		double lo[3];
		mb_frame_to_local(b->frame + 9 * b->m, io->p->view, lo);
		b->dark[b->m] = lo[2] <= 0;
		b->rep[b->m] = (int32_t)r;
		b->order[b->m] = b->m;
		memcpy(b->raw + b->m++ * io->insize, rec, io->insize);
	}
	sort_block = b;
	qsort(b->order, b->m, sizeof *b->order, by_base);
	b->lit = 0;
	for (size_t i = 0; i < b->m; i++) {
		b->pos[b->order[i]] = i;
		b->lit += !b->dark[i];
	}
	memset(b->match + b->lit * io->dim, 0, (b->m - b->lit) * io->dim * sizeof(float));
	return b->m;
}

static void
compute_refs(void *v, int slot)
{
	struct ref_io *io = v;
	io->job.blk = &io->blk[slot];
	mb_run_blocks(&(struct mb_blocks){ (int)((io->blk[slot].lit + REF_SUB - 1) / REF_SUB),
			      ref_task, ref_scratch_new, ref_scratch_free, &io->job },
		io->threads);
}

static void
write_refs(void *v, int slot)
{
	struct ref_io *io = v;
	const struct ref_block *b = &io->blk[slot];
	for (size_t i = 0; i < b->m; i++) {
		const unsigned char *r = b->raw + i * io->insize;
		const float *mv = b->match + b->pos[i] * io->dim;
		for (size_t q = 0; q < io->dim; q++)
			if (!isfinite(mv[q]))
				mbs_die_record_at(io->rd, b->first + (int64_t)i + 1,
					"non-finite matching vector");
		for (size_t f = 0; f < io->npass; f++)
			memcpy(io->orec + io->out.fields[f].offset, r + io->src[f]->offset,
				io->src[f]->size);
		mbs_put_f32(io->matchf, io->orec, mv);
		mbs_write(io->w, io->orec);
	}
	mb_progress_step(io->pr, (int64_t)b->m);
}

static void
project_refs(const struct options *o, const struct mb_proj *p, const struct mbs_table *svd)
{
	struct mb_reps reps;
	struct ref_io io;
	mb_reps_load(&reps, o->input);
	io.p = p;
	io.rd = mbs_open(strcmp(o->refs, "-") == 0 ? NULL : o->refs);
	io.reps = &reps;
	const struct mbs_header *in = mbs_reader_header(io.rd);
	io.repf = mbs_need_field(in, "rep", 1, mbs_reader_name(io.rd));
	io.framef = mbs_need_field(in, "frame", 9, mbs_reader_name(io.rd));
	size_t dim = (size_t)p->dim;
	const char *nr = mbs_get(in, "NREPS");
	long long nreps;
	if (nr && (mb_str_int(nr, 0, (long long)1 << 40, &nreps) || (size_t)nreps != reps.n))
		mb_die("%s: NREPS=%s but %s has %zu representatives", mbs_reader_name(io.rd), nr,
			reps.table->name, reps.n);

	/* every base once */
	struct mb_brdf *base = mb_calloc(reps.n, sizeof *base);
	struct prep_ctx pc = { &reps, base };
	run_parallel(o->threads, reps.n, prep_task, &pc);

	static const char *const keys[] = { "N", "LIGHT_RES", "VIEW", "RANK_R", "RANK_G", "RANK_B",
		"DIM" };
	mbs_header_derive(&io.out, in);
	mbs_nest(&io.out, reps.table->name, &reps.table->hdr);
	mbs_nest(&io.out, svd->name, &svd->hdr);
	for (size_t i = 0; i < sizeof keys / sizeof *keys; i++)
		mbs_set(&io.out, keys[i], "%s", mbs_get(&svd->hdr, keys[i]));
	set_view(&io.out, p);
	mbs_set(&io.out, "NREPS", "%zu", reps.n);
	int mi = mbs_find_field(&io.out, "match");
	if (mi >= 0)
		mbs_remove_field(&io.out, mi);
	int mfi = mbs_add_field(&io.out, "match", MBS_F32, dim);
	io.matchf = &io.out.fields[mfi];
	io.npass = io.out.nfields - 1;
	io.src = mb_mallocarray(io.npass + 1, sizeof *io.src);
	for (size_t f = 0; f < io.npass; f++)
		io.src[f] = &in->fields[mbs_find_field(in, io.out.fields[f].name)];
	io.insize = in->record_size;
	io.dim = dim;

	/* two blocks in turn: one being computed, the other written then read */
	for (int k = 0; k < 2; k++) {
		struct ref_block *b = &io.blk[k];
		size_t n = REF_BLOCK;
		struct mb_arena a = mb_arena_new(mb_arena_size(n, io.insize) +
			mb_arena_size(n, sizeof *b->rep) + mb_arena_size(9 * n, sizeof *b->frame) +
			mb_arena_size(n, 1) + mb_arena_size(n, sizeof *b->order) +
			mb_arena_size(n, sizeof *b->pos) + mb_arena_size(n * dim, sizeof(float)));
		b->raw = mb_arena_take(&a, n, io.insize); /* frees the block */
		b->rep = mb_arena_take(&a, n, sizeof *b->rep);
		b->frame = mb_arena_take(&a, 9 * n, sizeof *b->frame);
		b->dark = mb_arena_take(&a, n, 1);
		b->order = mb_arena_take(&a, n, sizeof *b->order);
		b->pos = mb_arena_take(&a, n, sizeof *b->pos);
		b->match = mb_arena_take(&a, n * dim, sizeof(float));
	}
	io.job = (struct ref_job){ p, base, NULL };
	io.threads = o->threads;
	io.orec = mb_calloc(1, io.out.record_size);
	io.w = mbs_create("-", &io.out);
	io.pr = mb_progress_new("references", in->count);
	mb_overlap_run(&(struct mb_overlap){ read_refs, compute_refs, write_refs, &io });
	mb_progress_end(io.pr);
	if (mbs_next_stream(io.rd))
		mb_die("%s: more than one stream (join them with mb-cat -j)",
			mbs_reader_name(io.rd));
	mbs_finish(io.w);

	for (int k = 0; k < 2; k++)
		free(io.blk[k].raw);
	for (size_t i = 0; i < reps.n; i++)
		mb_brdf_free(&base[i]);
	free(base);
	free(io.orec);
	free(io.src);
	mbs_header_free(&io.out);
	mbs_close(io.rd);
	mb_reps_free(&reps);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int ch, tiles_given = 0;

	o->threads = 2;
	o->tiles = 8;
	while ((ch = getopt(argc, argv, "rv:C:t:j:")) != -1) {
		switch (ch) {
		case 'r': o->reps = 1; break;
		case 'v':
			if (mb_opt_reals(optarg, o->view, 3, -1, 1, "-v") != 3)
				mb_usage_error("-v: expected a direction x,y,z");
			o->has_view = 1;
			o->view_arg = optarg;
			break;
		case 'C': o->camera = optarg; break;
		case 't':
			o->tiles = (int)mb_opt_int(optarg, 1, 64, "-t");
			tiles_given = 1;
			break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	}
	if (optind >= argc)
		mb_usage_error("no svd.mbs");
	if (argc - optind > 3 || (!o->reps && argc - optind > 2))
		mb_usage_error("too many files");
	o->svd = argv[optind];
	o->input = optind + 1 < argc ? argv[optind + 1] : NULL;
	o->refs = optind + 2 < argc ? argv[optind + 2] : NULL;
	if (o->refs && strcmp(o->input, "-") == 0)
		mb_usage_error("reps.mbs must be a file when references are given");
	if (o->has_view && !o->reps)
		mb_usage_error("-v needs -r (keys are measured, not projected, at a view)");
	if (tiles_given && !o->camera)
		mb_usage_error("-t needs -C");
	if (o->camera && o->reps)
		mb_usage_error("-C and -r conflict (-C carries keys to o*)");
	if (o->camera) {
		/* mb-proj -C camera svd.mbs reps.mbs < keys.mbs */
		if (!o->input)
			mb_usage_error("-C needs reps.mbs after svd.mbs (the keys come on stdin)");
		if (strcmp(o->input, "-") == 0)
			mb_usage_error("reps.mbs must be a file with -C");
		o->reps_file = o->input;
		o->input = NULL;
	}
	if (strcmp(o->svd, "-") == 0)
		mb_usage_error("svd.mbs must be a file (stdin carries the %s)",
			o->reps ? "representatives" : "keys");
}

/* o* of the svd, or the view of -v */
static void
set_proj_view(const struct options *o, struct mb_proj *p)
{
	if (!o->has_view)
		return;
	double n = sqrt(
		o->view[0] * o->view[0] + o->view[1] * o->view[1] + o->view[2] * o->view[2]);
	if (!(n > 0.5 && n < 1.5) || !(o->view[2] > 0))
		mb_usage_error("-v: %s is not a direction above the horizon", o->view_arg);
	for (int k = 0; k < 3; k++)
		p->view[k] = o->view[k] / n;
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };

	mb_init(argc, argv, usage);
	/* records of several kilobytes: one write(2) per megabyte, not per record */
	static char outbuf[1 << 20];
	setvbuf(stdout, outbuf, _IOFBF, sizeof outbuf);
	parse_options(argc, argv, &o);
	/* each sub-block is one single-threaded BLAS call (see above) */
	mb_blas_threads(1);

	struct mbs_table *svd = mbs_load_table(o.svd);
	struct mb_proj p;
	mb_proj_load(&p, svd);
	set_proj_view(&o, &p);
	if (o.refs)
		project_refs(&o, &p, svd);
	else if (o.reps)
		project_reps(&o, &p, svd);
	else
		project_keys(&o, &p, svd);
	mb_proj_free(&p);
	mbs_free_table(svd);
	return 0;
}
