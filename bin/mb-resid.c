/*
 * mb-resid - how wrong a reconstructed SVBRDF is, per texel, without ground
 * truth: each texel's key re-rendered from its weights over the matching
 * vectors (the representatives' keys under the same lights) against the key
 * measured, and the probe-fit residual of the representatives it is made
 * of.  The arithmetic is lib/boot/resid.c; this file reads the streams in
 * step, a block of texels at a time, and writes the map and the figures.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-resid.h"

static const char usage[] = "mb-resid [-b auto|slice|key] [-o resid.mbs] [-m resid.exr] [-j "
			    "threads] svd.mbs match.mbs svbrdf.mbs [keys.mbs]";

#define BLOCK 4096 /* texels read and computed at once */
#define SUB 256    /* texels one thread computes at a time */

enum base { BASE_AUTO, BASE_SLICE, BASE_KEY };

struct options {
	enum base base;  /* -b: what the estimate is built on */
	const char *out; /* -o: the per-texel stream */
	const char *map; /* -m: the estimate as an EXR image */
	int threads;
	const char *svd, *match, *svbrdf, *keys;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	*o = (struct options){ .threads = 2 };
	int c, n;
	while ((c = getopt(argc, argv, "b:o:m:j:")) != -1)
		switch (c) {
		case 'b':
			if (strcmp(optarg, "auto") == 0)
				o->base = BASE_AUTO;
			else if (strcmp(optarg, "slice") == 0)
				o->base = BASE_SLICE;
			else if (strcmp(optarg, "key") == 0)
				o->base = BASE_KEY;
			else
				mb_usage_error("-b: '%s' is not auto, slice or key", optarg);
			break;
		case 'o': o->out = optarg; break;
		case 'm': o->map = optarg; break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	char **f = mb_operands(argc, argv, 3, 4, "need svd.mbs, match.mbs and svbrdf.mbs", &n);
	o->svd = f[0], o->match = f[1], o->svbrdf = f[2];
	o->keys = n > 3 ? f[3] : "-";
	for (int i = 0; i < 3; i++)
		if (strcmp(f[i], "-") == 0)
			mb_usage_error("%s must be a file (stdin carries the keys)",
				i == 0           ? "svd.mbs"
					: i == 1 ? "match.mbs"
						 : "svbrdf.mbs");
	if (o->out && strcmp(o->out, "-") == 0)
		mb_usage_error("-o: a file (the figures go to standard output)");
	if (o->map && mb_image_format_by_name(o->map) != MB_IMG_EXR)
		mb_usage_error("-m %s: the map is an OpenEXR file (.exr)", o->map);
	if (o->out && o->map && strcmp(o->out, o->map) == 0)
		mb_usage_error("-o and -m name the same file");
}

/* The inputs read in step, and what is known of them. */
struct run {
	const struct options *o;
	struct mb_proj p;
	struct mb_resid_table t;
	struct mbs_table *match;
	struct mbs_reader *sv, *kr;
	const struct mbs_field *slotf, *wf; /* nbr (or rep) and w of svbrdf.mbs */
	const struct mbs_field *ukeyf;      /* ukey of the keys, or NULL: */
	const struct mbs_field *keyf;       /* key, projected here (eq. 9) */
	struct mbs_header sv_hdr, k_hdr;    /* kept: the readers' end at the last record */
	int k, free_sum;
	size_t nslot; /* entries the slots index */
	long width, height;
	/* a block */
	size_t n;
	int *slot;
	float *w, *ukey, *key;
	struct mb_resid *res;
	double *sub_sq; /* per sub-block: the sum of its texels' work vectors */
};

/* svbrdf.mbs: the slots are the neighbours mb-lle chose (nbr, records of
 * match.mbs); a stream without them names representatives (rep), which is
 * the same only for a plain table */
static void
open_svbrdf(struct run *r)
{
	r->sv = mbs_open(r->o->svbrdf);
	const struct mbs_header *h = mbs_reader_header(r->sv);
	const char *src = mbs_reader_name(r->sv);
	if (mbs_find_field(h, "nbr") >= 0)
		r->k = mb_slot_fields(h, "nbr", "neighbours", src, &r->slotf, &r->wf);
	else {
		r->k = mb_slot_fields(h, "rep", "representative slots", src, &r->slotf, &r->wf);
		if (!r->t.plain)
			mb_die("%s: no field 'nbr', and the slots of 'rep' do not name records of "
			       "%s (enlarged references)",
				src, r->match->name);
	}
	mbs_header_copy(&r->sv_hdr, h);
	r->nslot = r->t.n;
	r->free_sum = mb_weights_free_sum(h);
	r->width = (long)h->width, r->height = (long)h->height;
	const char *nr = mbs_get(h, "NREPS");
	const char *mnr = mbs_get(&r->match->hdr, "NREPS");
	long long nreps, mnreps = r->t.plain ? (long long)r->t.n : -1;
	if (mnr && mb_str_int(mnr, 0, 1LL << 40, &mnreps))
		mb_die("%s: NREPS=%s is not a count", r->match->name, mnr);
	if (nr && mnreps >= 0) {
		if (mb_str_int(nr, 0, 1LL << 40, &nreps))
			mb_die("%s: NREPS=%s is not a count", src, nr);
		if (nreps != mnreps)
			mb_die("%s: NREPS=%lld, but %s is of %lld representatives", src, nreps,
				r->match->name, mnreps);
	}
}

/* the keys: uniform (ukey, mb-proj's output, carried to o* if it was) or
 * as measured (key), over the same texels */
static void
open_keys(struct run *r)
{
	r->kr = mbs_open(r->o->keys);
	const struct mbs_header *h = mbs_reader_header(r->kr);
	const char *src = mbs_reader_name(r->kr);
	const struct mbs_header *sh = mbs_reader_header(r->sv);
	if (h->width != sh->width || h->height != sh->height)
		mb_die("%s: %lldx%lld texels, but %s has %lldx%lld", src, (long long)h->width,
			(long long)h->height, mbs_reader_name(r->sv), (long long)sh->width,
			(long long)sh->height);
	mbs_header_copy(&r->k_hdr, h);
	if (mbs_find_field(h, "ukey") >= 0) {
		r->ukeyf = mbs_need_field(h, "ukey", 0, src);
		if (r->ukeyf->count != (size_t)r->p.dim)
			mb_die("%s: ukey of %zu elements, but the svd has DIM=%d", src,
				r->ukeyf->count, r->p.dim);
		return;
	}
	long long n = mbs_need_int(h, "N", 1, 1 << 20, src);
	if (n != r->p.n)
		mb_die("%s: N=%lld keys, but %s is for N=%d", src, n, r->o->svd, r->p.n);
	r->keyf = mbs_need_field(h, "key", 3 * (size_t)n, src);
	if (mbs_get(h, "VIEW_TRANSPORT"))
		mb_die("%s: keys from photographs carried to o* are in field ukey, which it lacks",
			src);
}

/* ---- a block ---- */

/* reads up to BLOCK texels of both streams, checked; 0 at the end */
static size_t
read_block(struct run *r)
{
	size_t dim = (size_t)r->p.dim, k = (size_t)r->k, n3 = 3 * (size_t)r->p.n;
	int64_t idx[1024];
	r->n = 0;
	while (r->n < BLOCK) {
		const void *a = mbs_read(r->sv);
		const void *b = mbs_read(r->kr);
		if (!a && !b)
			break;
		if (!a || !b)
			mb_die("%s: more texels than %s", mbs_reader_name(a ? r->sv : r->kr),
				mbs_reader_name(a ? r->kr : r->sv));
		int *slot = r->slot + r->n * k;
		float *w = r->w + r->n * k;
		mbs_get_i64(r->slotf, a, idx);
		for (size_t s = 0; s < k; s++)
			slot[s] = idx[s] < -2 ? -2 : idx[s] > 1 << 30 ? 1 << 30 : (int)idx[s];
		mbs_get_f32(r->wf, a, w);
		const char *why = mb_weights_check(r->k, slot, w, r->nslot, r->free_sum);
		if (why)
			mbs_die_record(r->sv, "%s (slots against %s's %zu records)", why,
				r->match->name, r->nslot);
		const struct mbs_field *kf = r->ukeyf ? r->ukeyf : r->keyf;
		if (mbs_nonfinite(kf, b))
			mbs_die_record(r->kr, "%s has non-finite elements", kf->name);
		if (r->ukeyf)
			mbs_get_f32(r->ukeyf, b, r->ukey + r->n * dim);
		else
			mbs_get_f32(r->keyf, b, r->key + r->n * n3);
		r->n++;
	}
	return r->n;
}

static void *
scratch_new(void *ctx)
{
	const struct run *r = ctx;
	return mb_mallocarray(
		mb_proj_ukey_work_size(&r->p, SUB) + (size_t)r->p.dim, sizeof(double));
}

static void
compute_sub(void *ctx, int sub, void *scratch)
{
	struct run *r = ctx;
	size_t first = (size_t)sub * SUB, m = r->n - first < SUB ? r->n - first : SUB;
	size_t dim = (size_t)r->p.dim, k = (size_t)r->k;
	double *work = scratch, *pwork = work + dim, *sq = r->sub_sq + (size_t)sub * dim;
	if (!r->ukeyf)
		mb_proj_ukeys(&r->p, m, r->key + first * 3 * (size_t)r->p.n, r->ukey + first * dim,
			pwork);
	memset(sq, 0, dim * sizeof *sq);
	for (size_t i = first; i < first + m; i++) {
		mb_resid_texel(&r->t, r->k, r->slot + i * k, r->w + i * k, r->ukey + i * dim, work,
			&r->res[i]);
		for (size_t e = 0; e < dim; e++)
			sq[e] += work[e];
	}
}

/* ---- output ---- */

/* every texel's figures, kept until the whole map is read: the choice of
 * the estimate's base needs them all */
struct texels {
	size_t n;      /* texels */
	float *fig;    /* n x 3: key, slice, fit */
	double *sq;    /* dim: sum of the texels' relative squared residuals */
	size_t nvalid; /* texels of a non-zero key */
};

static void
keep_block(struct texels *tx, const struct run *r)
{
	size_t dim = (size_t)r->p.dim, nsub = (r->n + SUB - 1) / SUB;
	for (size_t i = 0; i < r->n; i++) {
		const struct mb_resid *q = &r->res[i];
		float *f = tx->fig + 3 * (tx->n + i);
		f[0] = (float)q->key, f[1] = (float)q->slice, f[2] = (float)q->fit;
		tx->nvalid += !isnan(q->key);
	}
	for (size_t b = 0; b < nsub; b++)
		for (size_t e = 0; e < dim; e++)
			tx->sq[e] += r->sub_sq[b * dim + e];
	tx->n += r->n;
}

static int
cmp_float(const void *a, const void *b)
{
	float x = *(const float *)a, y = *(const float *)b;
	return (x > y) - (x < y);
}

/* the stream of -o: the history of svbrdf.mbs, the other inputs nested */
static struct mbs_writer *
stream_open(const struct run *r, struct mbs_header *h, int use_key, const struct mbs_field **f)
{
	static const char *const names[4] = { "resid", "resid_key", "resid_slice", "resid_fit" };
	int nf = r->t.fit ? 4 : 3, fi[4];
	mbs_header_derive(h, &r->sv_hdr);
	while (h->nfields)
		mbs_remove_field(h, (int)h->nfields - 1);
	mbs_nest(h, r->match->name, &r->match->hdr);
	mbs_nest(h, mbs_reader_name(r->kr), &r->k_hdr);
	mbs_set(h, "RESID_BASE", "%s", use_key ? "key" : "slice");
	mbs_set(h, "RESID_FIT", "%s", r->t.fit ? "residual" : "none");
	for (int i = 0; i < nf; i++)
		fi[i] = mbs_add_field(h, names[i], MBS_F32, 1);
	for (int i = 0; i < nf; i++)
		f[i] = &h->fields[fi[i]];
	return mbs_create(r->o->out, h);
}

static void
write_outputs(const struct run *r, const struct texels *tx, int use_key, float *est)
{
	struct mbs_header h;
	const struct mbs_field *f[4] = { 0 };
	struct mbs_writer *w = r->o->out ? stream_open(r, &h, use_key, f) : NULL;
	unsigned char *rec = w ? mb_calloc(1, h.record_size) : NULL;
	struct mb_image_writer *img = NULL;
	float *row = NULL;
	if (r->o->map) {
		if (r->width > MB_IMAGE_MAX_DIM || r->height > MB_IMAGE_MAX_DIM)
			mb_die("%s: %ldx%ld texels is larger than an image may be",
				mbs_reader_name(r->sv), r->width, r->height);
		static const char *const y[] = { "Y" };
		struct mb_image_opts io = { .bits = 32 };
		img = mb_image_writer_open(
			r->o->map, MB_IMG_EXR, (int)r->width, (int)r->height, 1, y, &io);
		row = mb_mallocarray((size_t)r->width, sizeof *row);
	}
	for (size_t i = 0; i < tx->n; i++) {
		const float *g = tx->fig + 3 * i;
		float v[4] = { est[i], g[0], g[1], g[2] };
		if (w) {
			for (int q = 0; q < 4 && f[q]; q++)
				mbs_put_f32(f[q], rec, &v[q]);
			mbs_write(w, rec);
		}
		if (img) {
			row[i % (size_t)r->width] = est[i];
			if (i % (size_t)r->width == (size_t)r->width - 1)
				mb_image_writer_rows(img, row, 1);
		}
	}
	if (w) {
		mbs_finish(w);
		mbs_header_free(&h);
	}
	if (img)
		mb_image_writer_close(img);
	free(rec);
	free(row);
}

/* the mean of a field over the texels where it is defined, in texel order */
static double
mean_of(const struct texels *tx, const float *v, size_t stride)
{
	double sum = 0;
	size_t n = 0;
	for (size_t i = 0; i < tx->n; i++)
		if (!isnan(v[i * stride]))
			sum += v[i * stride], n++;
	return n ? sum / (double)n : NAN;
}

static void
report(const struct run *r, struct texels *tx)
{
	size_t dim = (size_t)r->p.dim;
	if (tx->nvalid < tx->n)
		mb_warn("%s: %zu texels have an all-zero key; left out of the figures",
			mbs_reader_name(r->kr), tx->n - tx->nvalid);
	if (!tx->nvalid)
		mb_die("%s: no texel with a non-zero key", mbs_reader_name(r->kr));
	for (size_t e = 0; e < dim; e++)
		tx->sq[e] /= (double)tx->nvalid;
	struct mb_resid_noise nz;
	mb_resid_noise_fit(&r->t, tx->sq, &nz);
	int use_key = r->o->base == BASE_KEY ||
		(r->o->base == BASE_AUTO && nz.share > MB_RESID_NOISE_SHARE);

	float *est = mb_mallocarray(tx->n, sizeof *est);
	float *sorted = mb_mallocarray(tx->nvalid, sizeof *sorted);
	size_t n = 0;
	for (size_t i = 0; i < tx->n; i++) {
		const float *g = tx->fig + 3 * i;
		struct mb_resid q = { g[0], g[1], g[2] };
		est[i] = (float)mb_resid_estimate(&q, use_key);
		if (!isnan(est[i]))
			sorted[n++] = est[i];
	}
	write_outputs(r, tx, use_key, est);
	qsort(sorted, n, sizeof *sorted, cmp_float);
	double median = n % 2 ? sorted[n / 2] : ((double)sorted[n / 2 - 1] + sorted[n / 2]) / 2;
	size_t rank = (size_t)ceil(0.9 * (double)n);
	printf("resid_texels %zu\n", n);
	printf("resid_mean %.9g\n", mean_of(tx, est, 1));
	printf("resid_median %.9g\n", median);
	printf("resid_p90 %.9g\n", (double)sorted[rank ? rank - 1 : 0]);
	printf("resid_key_mean %.9g\n", mean_of(tx, tx->fig, 3));
	printf("resid_slice_mean %.9g\n", mean_of(tx, tx->fig + 1, 3));
	if (r->t.fit)
		printf("resid_fit_mean %.9g\n", mean_of(tx, tx->fig + 2, 3));
	printf("resid_noise_share %.4f\n", nz.share);
	printf("resid_base_key %d\n", use_key);
	mb_close_stdout();
	free(est);
	free(sorted);
}

int
main(int argc, char **argv)
{
	struct options o;
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_blas_threads(1);

	struct run r = { .o = &o };
	struct mbs_table *svd = mbs_load_table(o.svd);
	mb_proj_load(&r.p, svd);
	r.match = mbs_load_table(o.match);
	mb_resid_table_load(&r.t, r.match, &r.p);
	open_svbrdf(&r);
	open_keys(&r);

	size_t dim = (size_t)r.p.dim, k = (size_t)r.k;
	r.slot = mb_mallocarray(BLOCK, k * sizeof *r.slot);
	r.w = mb_mallocarray(BLOCK, k * sizeof *r.w);
	r.ukey = mb_mallocarray(BLOCK, dim * sizeof *r.ukey);
	if (!r.ukeyf)
		r.key = mb_mallocarray(BLOCK, 3 * (size_t)r.p.n * sizeof *r.key);
	r.res = mb_mallocarray(BLOCK, sizeof *r.res);

	size_t texels = (size_t)r.width * (size_t)r.height;
	struct texels tx = { 0 };
	tx.fig = mb_mallocarray(texels ? texels : 1, 3 * sizeof *tx.fig);
	tx.sq = mb_calloc(dim, sizeof *tx.sq);
	r.sub_sq = mb_mallocarray((BLOCK + SUB - 1) / SUB, dim * sizeof *r.sub_sq);
	struct mb_progress *pr = mb_progress_new("texels", (int64_t)texels);
	while (read_block(&r)) {
		if (tx.n + r.n > texels)
			mb_die("%s: more records than WIDTH x HEIGHT", mbs_reader_name(r.sv));
		struct mb_blocks b = { (int)((r.n + SUB - 1) / SUB), compute_sub, scratch_new, free,
			&r };
		mb_run_blocks(&b, o.threads);
		keep_block(&tx, &r);
		mb_progress_step(pr, (int64_t)r.n);
	}
	mb_progress_end(pr);
	if (tx.n != texels)
		mb_die("%s: %zu texels, but WIDTH x HEIGHT is %zu", mbs_reader_name(r.sv), tx.n,
			texels);
	if (mbs_next_stream(r.sv))
		mb_die("%s: more than one stream", mbs_reader_name(r.sv));
	if (mbs_next_stream(r.kr))
		mb_die("%s: more than one stream", mbs_reader_name(r.kr));
	report(&r, &tx);

	free(tx.fig), free(tx.sq), free(r.sub_sq);
	free(r.slot), free(r.w), free(r.ukey), free(r.key), free(r.res);
	mbs_header_free(&r.sv_hdr);
	mbs_header_free(&r.k_hdr);
	mbs_close(r.sv);
	mbs_close(r.kr);
	mb_resid_table_free(&r.t);
	mbs_free_table(r.match);
	mb_proj_free(&r.p);
	mbs_free_table(svd);
	return 0;
}
