/*
 * mb-fit - a per-texel analytic fit of a reconstructed SVBRDF: one
 * anisotropic GGX lobe, a Lambertian base and a complex index a texel
 * (formats/mbfit.5), as a stream and as EXR maps.  The arithmetic is
 * lib/boot/fit.c; this file reads the SVBRDF a block of rows at a time,
 * fits the block's texels on the threads and writes them in order.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-fit.h"
#include "boot/mb-svbrdf.h"

static const char usage[] =
	"mb-fit [-j threads] [-o fit.mbs] [-m dir] [-E figures] [-n samples] reps.mbs svbrdf.mbs";

#define BLOCK 4096 /* texels read at once (whole rows, one row at least) */
#define SUB 128    /* texels one thread fits at a time */

struct options {
	int threads;
	const char *out;   /* -o, NULL: stdout */
	const char *dir;   /* -m */
	const char *figs;  /* -E */
	long long samples; /* -n */
	const char *reps, *svbrdf;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	*o = (struct options){ .threads = 2, .samples = 1024 };
	int c, n;
	while ((c = getopt(argc, argv, "j:o:m:E:n:")) != -1)
		switch (c) {
		case 'E': o->figs = optarg; break;
		case 'n': o->samples = mb_opt_int(optarg, 1, (long long)1 << 40, "-n"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'o': o->out = optarg; break;
		case 'm': o->dir = optarg; break;
		default: mb_usage();
		}
	char **f = mb_operands(argc, argv, 2, 2, "need reps.mbs and svbrdf.mbs", &n);
	o->reps = f[0], o->svbrdf = f[1];
	if (strcmp(o->reps, "-") == 0)
		mb_usage_error("reps.mbs must be a file");
}

/* The maps of -m: name, channels, and the fit's values that fill them. */
enum { M_BASE, M_SPEC, M_ALPHA, M_METALLIC, M_IOR, M_NORMAL, M_TANGENT, M_ERR, NMAPS };
static const char *const map_file[NMAPS] = { "base.exr", "spec.exr", "alpha.exr", "metallic.exr",
	"ior.exr", "normal.exr", "tangent.exr", "err.exr" };
static const int map_ch[NMAPS] = { 3, 3, 2, 1, 6, 3, 3, 1 };
static const char *const rgb[] = { "R", "G", "B" }, *const axy[] = { "ax", "ay" },
			 *const grey[] = { "Y" },
			 *const nk[] = { "n.R", "n.G", "n.B", "k.R", "k.G", "k.B" };
static const char *const *const map_names[NMAPS] = { rgb, rgb, axy, grey, nk, rgb, rgb, grey };

static const float *
map_values(const struct mb_ggx *g, int m, float *tmp)
{
	switch (m) {
	case M_BASE: return g->base;
	case M_SPEC: return g->spec;
	case M_ALPHA: return g->alpha;
	case M_METALLIC: return &g->metallic;
	case M_IOR:
		memcpy(tmp, g->ior, 3 * sizeof *tmp);
		memcpy(tmp + 3, g->kappa, 3 * sizeof *tmp);
		return tmp;
	case M_NORMAL: return g->normal;
	case M_TANGENT: return g->tangent;
	default: return &g->err;
	}
}

struct run {
	const struct options *o;
	struct mb_reps reps;
	struct mb_fit_table fits;
	struct mbs_reader *rd;
	struct mb_svbrdf_fields sf;
	int k;
	/* the block */
	unsigned char *in;
	size_t n, rec_size;
	struct mb_ggx *out;
	const char **bad; /* per texel: NULL or what is wrong */
	/* -E: the fit measured against the SVBRDF at sampled texels */
	struct mb_brdfvec vec;
	struct mb_brdf *base; /* every representative, prepared */
	float **rep_vec;      /* their BRDF vectors (unframed SVBRDFs) */
	int64_t first, total; /* texel index of the block's first, texels in all */
	double *err;          /* per texel of the block: NAN unless sampled */
};

/* texel t is sampled when it is the first of its share of total / samples:
 * exactly min(samples, total) texels */
static int
sampled(const struct run *r, int64_t t)
{
	long long n = r->o->samples < r->total ? r->o->samples : r->total;
	return t == 0 || (t * n) / r->total != ((t - 1) * n) / r->total;
}

struct scratch {
	int *rep;
	float *w;
	double *frames;
	float *tmp, *sv, *fv; /* -E: BRDF vectors */
	const float **vecs;
};

static void *
scratch_new(void *ctx)
{
	struct run *r = ctx;
	struct scratch *s = mb_calloc(1, sizeof *s);
	s->rep = mb_mallocarray((size_t)r->k, sizeof *s->rep);
	s->w = mb_mallocarray((size_t)r->k, sizeof *s->w);
	s->frames = mb_mallocarray((size_t)r->k * 9, sizeof *s->frames);
	if (r->o->figs) {
		s->tmp = mb_mallocarray(r->vec.size, sizeof(float));
		s->sv = mb_mallocarray(r->vec.size, sizeof(float));
		s->fv = mb_mallocarray(r->vec.size, sizeof(float));
		s->vecs = mb_calloc((size_t)r->k, sizeof *s->vecs);
	}
	return s;
}

static void
scratch_free(void *p)
{
	struct scratch *s = p;
	mb_free_all(7, s->rep, s->w, s->frames, s->tmp, s->sv, s->fv, s->vecs);
	free(s);
}

/* ||fit - svbrdf||^2 / ||svbrdf||^2 on the BRDF vector (NAN: a zero BRDF) */
static double
measure(const struct run *r, struct scratch *s, const struct mb_ggx *g)
{
	size_t size = r->vec.size;
	float *slot = s->tmp;
	double acc_den = 0, acc_num = 0;
	if (r->sf.frame) {
		/* each framed slot its own vector, summed in slot order */
		memset(s->sv, 0, size * sizeof(float));
		for (int q = 0; q < r->k; q++) {
			if (s->rep[q] < 0 || s->w[q] == 0)
				continue;
			mb_brdfvec_fill(&r->vec, &r->base[s->rep[q]], s->frames + 9 * q, slot);
			for (size_t j = 0; j < size; j++)
				s->sv[j] += s->w[q] * slot[j];
		}
	} else {
		for (int q = 0; q < r->k; q++)
			s->vecs[q] = s->rep[q] >= 0 ? r->rep_vec[s->rep[q]] : NULL;
		mb_svbrdf_mix(r->k, s->vecs, s->w, size, s->sv);
	}
	mb_ggx_vec(g, &r->vec, r->reps.f.ndf_res, s->fv);
	for (size_t j = 0; j < size; j++) {
		double d = (double)s->fv[j] - s->sv[j];
		acc_num += d * d;
		acc_den += (double)s->sv[j] * s->sv[j];
	}
	return acc_den > 0 ? acc_num / acc_den : NAN;
}

static void
fit_sub(void *ctx, int block, void *scratch)
{
	struct run *r = ctx;
	struct scratch *s = scratch;
	size_t a = (size_t)block * SUB, b = a + SUB < r->n ? a + SUB : r->n;
	for (size_t i = a; i < b; i++) {
		const void *rec = r->in + i * r->rec_size;
		const char *msg = mb_svbrdf_get(&r->sf, rec, r->reps.n, s->rep, s->w);
		if (!msg)
			msg = mb_svbrdf_frames(&r->sf, rec, s->frames);
		r->bad[i] = msg;
		if (msg)
			continue;
		double n0[3], *pn = NULL;
		if (r->sf.normal) {
			mbs_get_f64(r->sf.normal, rec, n0);
			pn = n0;
		}
		mb_fit_texel(&r->fits, r->k, s->rep, s->w, r->sf.frame ? s->frames : NULL, pn,
			&r->out[i]);
		r->err[i] = NAN;
		if (r->o->figs && sampled(r, r->first + (int64_t)i))
			r->err[i] = measure(r, s, &r->out[i]);
	}
}

static void
rep_vec_one(void *ctx, int i, void *scratch)
{
	(void)scratch;
	struct run *r = ctx;
	r->rep_vec[i] = mb_mallocarray(r->vec.size, sizeof(float));
	mb_brdfvec_fill(&r->vec, &r->base[i], NULL, r->rep_vec[i]);
}

/* -E: the representatives prepared, and their vectors for unframed slots */
static void
measure_prepare(struct run *r)
{
	mb_brdfvec_init(&r->vec, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	r->base = mb_calloc(r->reps.n, sizeof *r->base);
	for (size_t i = 0; i < r->reps.n; i++)
		mb_reps_get(&r->reps, i, &r->base[i]);
	if (!r->sf.frame) {
		r->rep_vec = mb_calloc(r->reps.n, sizeof *r->rep_vec);
		mb_run_blocks(
			&(struct mb_blocks){
				.nblocks = (int)r->reps.n, .run = rep_vec_one, .ctx = r },
			r->o->threads);
	}
}

static int
cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

/* -E: the figures, one "name value" a line */
static void
measure_report(struct run *r, double *err, size_t n)
{
	size_t ok = 0;
	double sum = 0, rsum = 0;
	for (size_t i = 0; i < n; i++)
		if (isfinite(err[i]))
			sum += err[ok++] = err[i];
	qsort(err, ok, sizeof *err, cmp_double);
	double *rerr = mb_mallocarray(r->fits.n, sizeof *rerr);
	for (size_t i = 0; i < r->fits.n; i++)
		rsum += rerr[i] = r->fits.rep[i].err;
	qsort(rerr, r->fits.n, sizeof *rerr, cmp_double);
	char *tmp;
	FILE *fp = mb_atomic_open(r->o->figs, &tmp);
	fprintf(fp, "fit_samples %zu\n", ok);
	if (ok) {
		double med = ok % 2 ? err[ok / 2] : (err[ok / 2 - 1] + err[ok / 2]) / 2;
		size_t p95 = (size_t)ceil(0.95 * (double)ok);
		fprintf(fp, "fit_brdf_rel_l2 %.9g\nfit_brdf_rel_l2_median %.9g\n", sum / ok, med);
		fprintf(fp, "fit_brdf_rel_l2_p95 %.9g\n", err[p95 > 0 ? p95 - 1 : 0]);
	}
	fprintf(fp, "fit_rep_ndf_rel_l2 %.9g\nfit_rep_ndf_rel_l2_median %.9g\n",
		rsum / (double)r->fits.n, rerr[r->fits.n / 2]);
	mb_atomic_commit(fp, tmp, r->o->figs);
	free(rerr);
}

static struct mbs_writer *
open_stream(struct run *r, struct mbs_header *h, struct mb_ggx_fields *gf)
{
	const struct mbs_header *in = mbs_reader_header(r->rd);
	mbs_header_derive(h, in);
	while (h->nfields > 0)
		mbs_remove_field(h, (int)h->nfields - 1);
	mbs_unset(h, "NREPS");
	mbs_unset(h, "REPS");
	mbs_unset(h, "LLE");
	mb_ggx_add_fields(h);
	mbs_nest(h, r->reps.table->name, &r->reps.table->hdr);
	h->count = (int64_t)in->width * in->height;
	mb_ggx_find_fields(gf, h, "mb-fit");
	return mbs_create(r->o->out, h);
}

int
main(int argc, char **argv)
{
	struct options o;
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	struct run r = { .o = &o };
	mb_reps_load(&r.reps, o.reps);
	r.rd = mbs_open(o.svbrdf);
	const struct mbs_header *in = mbs_reader_header(r.rd);
	const char *name = mbs_reader_name(r.rd);
	mb_svbrdf_find_fields(&r.sf, in, name);
	r.k = r.sf.k;
	const char *nr = mbs_get(in, "NREPS");
	if (nr && strtoll(nr, NULL, 10) != (long long)r.reps.n)
		mb_die("%s: NREPS=%s but %s has %zu representatives", name, nr, o.reps, r.reps.n);
	long W = in->width, H = in->height;
	if (o.dir && (W > MB_IMAGE_MAX_DIM || H > MB_IMAGE_MAX_DIM))
		mb_die("%s: %ldx%ld texels is larger than an image may be", name, W, H);
	mb_fit_table_build(&r.fits, &r.reps, o.threads);
	r.total = (int64_t)W * H;
	double *errs = NULL;
	size_t nerr = 0;
	if (o.figs) {
		measure_prepare(&r);
		long long ns = o.samples < r.total ? o.samples : r.total;
		errs = mb_mallocarray((size_t)ns + 1, sizeof *errs);
	}

	if (o.dir && mkdir(o.dir, 0777) != 0 && access(o.dir, W_OK) != 0)
		mb_die("%s:", o.dir);
	struct mbs_header h;
	struct mb_ggx_fields gf;
	struct mbs_writer *w = open_stream(&r, &h, &gf);
	unsigned char *orec = mb_calloc(1, h.record_size);
	long rows = BLOCK / W > 0 ? BLOCK / W : 1;
	size_t cap = (size_t)rows * (size_t)W;
	r.rec_size = in->record_size;
	r.in = mb_mallocarray(cap, r.rec_size);
	r.out = mb_mallocarray(cap, sizeof *r.out);
	r.bad = mb_mallocarray(cap, sizeof *r.bad);
	r.err = mb_mallocarray(cap, sizeof *r.err);
	struct mb_image_writer *map[NMAPS] = { 0 };
	float *mrow[NMAPS] = { 0 };
	if (o.dir) {
		char *hist = mbs_history_text(&h, MB_IMAGE_HISTORY_MAX);
		struct mb_image_opts io = { .bits = 32, .history = hist };
		for (int m = 0; m < NMAPS; m++) {
			char *p = mb_path_join(o.dir, map_file[m]);
			map[m] = mb_image_writer_open(
				p, MB_IMG_EXR, (int)W, (int)H, map_ch[m], map_names[m], &io);
			mrow[m] = mb_mallocarray(cap * (size_t)map_ch[m], sizeof(float));
			free(p);
		}
		free(hist);
	}
	int64_t done = 0;
	while ((r.n = mbs_read_chunk(r.rd, r.in, cap)) > 0) {
		r.first = done;
		struct mb_blocks blk = { .nblocks = (int)((r.n + SUB - 1) / SUB),
			.run = fit_sub,
			.scratch_new = scratch_new,
			.scratch_free = scratch_free,
			.ctx = &r };
		mb_run_blocks(&blk, o.threads);
		for (size_t i = 0; i < r.n; i++)
			if (r.bad[i])
				mbs_die_record_at(r.rd, done + (int64_t)i + 1, "%s", r.bad[i]);
		for (size_t i = 0; i < r.n; i++) {
			if (o.figs && !isnan(r.err[i]))
				errs[nerr++] = r.err[i];
			else if (o.figs && sampled(&r, done + (int64_t)i))
				errs[nerr++] = NAN;
			mb_ggx_put(&gf, orec, &r.out[i]);
			mbs_write(w, orec);
			for (int m = 0; o.dir && m < NMAPS; m++) {
				float tmp[6];
				memcpy(mrow[m] + i * (size_t)map_ch[m],
					map_values(&r.out[i], m, tmp),
					(size_t)map_ch[m] * sizeof(float));
			}
		}
		for (int m = 0; o.dir && m < NMAPS; m++)
			mb_image_writer_rows(map[m], mrow[m], (int)(r.n / (size_t)W));
		done += (int64_t)r.n;
	}
	mbs_finish(w);
	if (o.figs) {
		measure_report(&r, errs, nerr);
		for (size_t i = 0; i < r.reps.n; i++) {
			mb_brdf_free(&r.base[i]);
			if (r.rep_vec)
				free(r.rep_vec[i]);
		}
		mb_free_all(3, r.base, r.rep_vec, errs);
		mb_brdfvec_free(&r.vec);
	}
	for (int m = 0; o.dir && m < NMAPS; m++) {
		mb_image_writer_close(map[m]);
		free(mrow[m]);
	}
	mbs_close(r.rd);
	mbs_header_free(&h);
	mb_fit_table_free(&r.fits);
	mb_reps_free(&r.reps);
	mb_free_all(5, orec, r.in, r.out, r.bad, r.err);
	return 0;
}
