/* mb-eval - how far a reconstructed SVBRDF is from the ground truth: the
 * relative squared L2 error of each texel's BRDF vector (paper Fig. 10's
 * metric, sec. 5.1), or the relative RMSE between two renderings. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-svbrdf.h"
#include "brdf/mb-truth.h"

static const char usage[] =
	"mb-eval [-n samples] [-s seed] [-m errmap.exr] [-b no,ni] [-R truth_res] [-j threads] "
	"truth.mbs svbrdf.mbs [svbrdf.mbs ...] reps.mbs | mb-eval -i render.exr reference.exr";

#define MAX_RECON 64 /* reconstructions measured against one truth pass */

#define BLOCK 256 /* texels handed to the threads at once */

struct options {
	long long samples;  /* -n; 0: all */
	uint64_t seed;      /* -s */
	const char *errmap; /* -m */
	int no, ni;         /* -b */
	int truth_res;      /* -R, 0: TRUTH_RES of truth.mbs */
	int threads;        /* -j */
	int images;         /* -i */
	char **files;       /* the operands */
	int nfiles;
};

/* one sampled texel, and its reconstruction in each svbrdf */
struct texel {
	struct mb_truth truth;
	int *rep[MAX_RECON];
	float *w[MAX_RECON];
	double *frame[MAX_RECON]; /* 9 per slot, for framed reconstructions */
	double err[MAX_RECON];
};

struct eval {
	const struct options *o;
	struct mb_reps reps;
	struct mb_brdfvec vec;
	int nrecon, k[MAX_RECON], truth_res;
	float **rep_vec;       /* BRDF vector of each representative, when needed */
	int framed[MAX_RECON]; /* slots carry frames (enlarged references) */
	struct mb_brdf *base;  /* every representative prepared, when any is framed */
	/* the work of one parallel step */
	struct texel *block;
	size_t nblock;
	size_t *todo; /* representatives to compute */
	size_t ntodo;
};

/* A thread's buffers for the texel phase (the representative phase needs
 * only b). */
struct scratch {
	struct mb_brdf b;
	float *truth, *recon, *slotvec;
	const float **vecs;
};

static void *
scratch_new(void *arg)
{
	const struct eval *e = arg;
	size_t kmax = 0;
	for (int r = 0; r < e->nrecon; r++)
		kmax = (size_t)e->k[r] > kmax ? (size_t)e->k[r] : kmax;
	/* framed slots: each (representative, frame) pair is its own vector */
	size_t nslot = e->base ? (kmax + 1) * e->vec.size : 0;
	struct scratch *x;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *x) +
		2 * mb_arena_size(e->vec.size, sizeof(float)) +
		mb_arena_size(kmax + 1, sizeof(float *)) + mb_arena_size(nslot, sizeof(float)));
	x = mb_arena_take(&a, 1, sizeof *x);
	x->truth = mb_arena_take(&a, e->vec.size, sizeof(float));
	x->recon = mb_arena_take(&a, e->vec.size, sizeof(float));
	x->vecs = mb_arena_take(&a, kmax + 1, sizeof(float *));
	x->slotvec = e->base ? mb_arena_take(&a, nslot, sizeof(float)) : NULL;
	return x;
}

static void *
rep_scratch_new(void *arg)
{
	const struct eval *e = arg;
	struct mb_brdf *b = mb_malloc(sizeof *b);
	mb_brdf_init(b, e->reps.f.ndf_res);
	return b;
}

static void
rep_scratch_free(void *p)
{
	mb_brdf_free(p);
	free(p);
}

/* The BRDF vector of representative todo[q]. */
static void
rep_item(void *arg, int q, void *scratch)
{
	struct eval *e = arg;
	struct mb_brdf *b = scratch;
	size_t i = e->todo[q];
	mb_reps_get(&e->reps, i, b);
	mb_brdfvec_fill(&e->vec, b, NULL, e->rep_vec[i]);
}

/* The errors of texel q of the block.  Each item is computed the same way
 * whatever thread takes it, so the output does not depend on the thread
 * count. */
static void
texel_item(void *arg, int q, void *scratch)
{
	struct eval *e = arg;
	struct scratch *sc = scratch;
	struct mb_brdf *bp = &sc->b;
	float *truth = sc->truth, *recon = sc->recon, *slotvec = sc->slotvec;
	const float **vecs = sc->vecs;
	struct texel *x = &e->block[q];
	mb_truth_brdf(&x->truth, e->truth_res, bp);
	mb_brdfvec_fill(&e->vec, bp, mb_truth_frame(&x->truth), truth);
	mb_brdf_free(bp);
	for (int r = 0; r < e->nrecon; r++) {
		for (int s = 0; s < e->k[r]; s++) {
			int rp = x->rep[r][s];
			if (rp < 0 || !e->framed[r] || x->w[r][s] == 0) {
				vecs[s] = rp >= 0 && !e->framed[r] ? e->rep_vec[rp] : NULL;
				continue;
			}
			float *v = slotvec + (size_t)s * e->vec.size;
			mb_brdfvec_fill(&e->vec, &e->base[rp], x->frame[r] + 9 * s, v);
			vecs[s] = v;
		}
		mb_svbrdf_mix(e->k[r], vecs, x->w[r], e->vec.size, recon);
		x->err[r] = mb_brdfvec_relerr(recon, truth, e->vec.size);
	}
}

static void
run_block(struct eval *e)
{
	/* the representatives this block needs first, in index order */
	e->ntodo = 0;
	for (size_t q = 0; q < e->nblock; q++)
		for (int c = 0; c < e->nrecon; c++)
			for (int s = 0; s < e->k[c] && !e->framed[c]; s++) {
				int r = e->block[q].rep[c][s];
				if (r >= 0 && !e->rep_vec[r]) {
					e->rep_vec[r] = mb_mallocarray(e->vec.size, sizeof(float));
					e->todo[e->ntodo++] = (size_t)r;
				}
			}
	if (e->ntodo)
		mb_run_blocks(&(struct mb_blocks){ (int)e->ntodo, rep_item, rep_scratch_new,
				      rep_scratch_free, e },
			e->o->threads);
	mb_run_blocks(&(struct mb_blocks){ (int)e->nblock, texel_item, scratch_new, free, e },
		e->o->threads);
}

static int
cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return x < y ? -1 : x > y;
}

struct material {
	int id;
	double sum;
	size_t n;
};

static int
cmp_material(const void *a, const void *b)
{
	const struct material *x = a, *y = b;
	return (x->id > y->id) - (x->id < y->id);
}

/* Prints the figures of one reconstruction; `suffix` tells several apart. */
static void
print_stats(
	const double *err, const int *mat, int64_t n, const char *suffix, const char *truth_name)
{
	double *sorted = mb_mallocarray((size_t)n, sizeof(double));
	struct material *mats = NULL;
	size_t nmats = 0, nok = 0, nzero = 0;
	double sum = 0;
	for (int64_t q = 0; q < n; q++) {
		if (!isfinite(err[q])) {
			nzero++;
			continue;
		}
		sorted[nok++] = err[q];
		sum += err[q];
		size_t m = 0;
		while (m < nmats && mats[m].id != mat[q])
			m++;
		if (m == nmats) {
			mats = mb_reallocarray(mats, nmats + 1, sizeof *mats);
			mats[nmats++] = (struct material){ mat[q], 0, 0 };
		}
		mats[m].sum += err[q];
		mats[m].n++;
	}
	if (nzero && !*suffix)
		mb_warn("%s: %zu sampled texels have an all-zero truth BRDF; left out", truth_name,
			nzero);
	if (!nok)
		mb_die("%s: no texel with a non-zero BRDF to measure against", truth_name);
	qsort(sorted, nok, sizeof *sorted, cmp_double);
	qsort(mats, nmats, sizeof *mats, cmp_material);
	double median = nok % 2 ? sorted[nok / 2] : (sorted[nok / 2 - 1] + sorted[nok / 2]) / 2;
	size_t rank = (size_t)ceil(0.95 * (double)nok);
	printf("brdf_rel_l2%s %.9g\n", suffix, sum / (double)nok);
	printf("brdf_rel_l2_median%s %.9g\n", suffix, median);
	printf("brdf_rel_l2_p95%s %.9g\n", suffix, sorted[rank ? rank - 1 : 0]);
	for (size_t m = 0; m < nmats; m++)
		printf("brdf_rel_l2_mat%d%s %.9g\n", mats[m].id, suffix,
			mats[m].sum / (double)mats[m].n);
	free(sorted);
	free(mats);
}

/* median and p95 (nearest rank) of n angles, sorted in place */
static void
print_angles(const char *name, double *a, size_t n, const char *suffix)
{
	if (!n) {
		printf("%s_median%s nan\n%s_p95%s nan\n", name, suffix, name, suffix);
		return;
	}
	qsort(a, n, sizeof *a, cmp_double);
	double median = n % 2 ? a[n / 2] : (a[n / 2 - 1] + a[n / 2]) / 2;
	size_t rank = (size_t)ceil(0.95 * (double)n);
	printf("%s_median%s %.9g\n", name, suffix, median);
	printf("%s_p95%s %.9g\n", name, suffix, a[rank ? rank - 1 : 0]);
}

/*
 * Angles (degrees) between a reconstruction's normal and tangent maps and
 * the truth's.  Tangents are lines: an anisotropic lobe is the same under a
 * half turn, so the angle is that between the two tangents projected onto
 * the truth's tangent plane, taken modulo 180 degrees (0..90).  Only texels
 * whose truth lobe is anisotropic (ax and ay differ by more than 10%) count
 * for tangents.
 */
static void
texel_angles(const struct mb_truth *t, const float *n, const float *tg, double *nerr, double *terr)
{
	double tn[3] = { t->normal[0], t->normal[1], t->normal[2] }, tt[3], d = 0, len = 0;
	for (int e = 0; e < 3; e++) {
		d += tn[e] * n[e];
		len += (double)n[e] * n[e];
	}
	d = len > 0 ? d / sqrt(len) : -1;
	*nerr = acos(fmax(-1, fmin(1, d))) * 180 / MB_PI;
	*terr = NAN;
	double ax = t->ndf.ax, ay = t->ndf.ay;
	if (fabs(ax - ay) <= 0.1 * fmax(ax, ay))
		return;
	mb_truth_tangent(t, tt);
	double p[3], pn = 0, pl = 0, pd = 0;
	for (int e = 0; e < 3; e++)
		pn += tg[e] * tn[e];
	for (int e = 0; e < 3; e++) {
		p[e] = tg[e] - pn * tn[e];
		pl += p[e] * p[e];
		pd += p[e] * tt[e];
	}
	if (!(pl > 0))
		return;
	*terr = acos(fmin(1, fabs(pd) / sqrt(pl))) * 180 / MB_PI;
}

static void
write_errmap(const char *path, const double *err, long W, long H)
{
	static const char *const y[] = { "Y" };
	struct mb_image_opts io = { 0 };
	io.bits = 32;
	struct mb_image_writer *w = mb_image_writer_open(
		path, MB_IMG_EXR, (int)W, (int)H, 1, y, &io);
	float *row = mb_mallocarray((size_t)W, sizeof(float));
	for (long yy = 0; yy < H; yy++) {
		for (long x = 0; x < W; x++) {
			double v = err[(size_t)yy * W + x];
			row[x] = isfinite(v) ? (float)v : NAN;
		}
		mb_image_writer_rows(w, row, 1);
	}
	mb_image_writer_close(w);
	free(row);
}

/* One pass over the truth, measuring nrecon reconstructions at once: the
 * truth's BRDF vectors are the expensive part and are shared. */
static void
eval_brdf(const struct options *o, const char *truth_path, int nrecon, char *const *svbrdf_paths,
	const char *reps_path)
{
	struct eval e = { 0 };
	e.o = o;
	e.nrecon = nrecon;
	struct mbs_reader *tr = mbs_open(truth_path), *sr[MAX_RECON];
	struct mb_truth_fields tf;
	struct mb_svbrdf_fields sf[MAX_RECON];
	mb_truth_find_fields(&tf, &tr->hdr, tr->name);
	if (!tr->hdr.width || !tr->hdr.height)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", tr->name);
	long W = tr->hdr.width, H = tr->hdr.height;
	int64_t T = (int64_t)W * H;
	if (tr->hdr.count >= 0 && tr->hdr.count != T)
		mb_die("%s: COUNT=%lld but WIDTH x HEIGHT = %lld", tr->name,
			(long long)tr->hdr.count, (long long)T);
	mb_reps_load(&e.reps, reps_path);
	for (int r = 0; r < nrecon; r++) {
		sr[r] = mbs_open(svbrdf_paths[r]);
		mb_svbrdf_find_fields(&sf[r], &sr[r]->hdr, sr[r]->name);
		if (sr[r]->hdr.width != W || sr[r]->hdr.height != H)
			mb_die("%s: %ldx%ld texels, but %s has %ldx%ld", sr[r]->name,
				sr[r]->hdr.width, sr[r]->hdr.height, tr->name, W, H);
		if (sr[r]->hdr.count >= 0 && sr[r]->hdr.count != T)
			mb_die("%s: COUNT=%lld but WIDTH x HEIGHT = %lld", sr[r]->name,
				(long long)sr[r]->hdr.count, (long long)T);
		const char *nr = mbs_get(&sr[r]->hdr, "NREPS");
		long long nreps;
		if (nr &&
			(mb_str_int(nr, 0, (long long)1 << 40, &nreps) ||
				(size_t)nreps != e.reps.n))
			mb_die("%s: NREPS=%s but %s has %zu representatives", sr[r]->name, nr,
				e.reps.table->name, e.reps.n);
		e.k[r] = sf[r].k;
	}
	if (o->errmap && (W > MB_IMAGE_MAX_DIM || H > MB_IMAGE_MAX_DIM))
		mb_die("%s: %ldx%ld texels is larger than an image may be", tr->name, W, H);
	e.truth_res = o->truth_res ? o->truth_res : mb_truth_res(&tr->hdr, tr->name);
	mb_brdfvec_init(&e.vec, o->no, o->ni);
	e.rep_vec = mb_calloc(e.reps.n, sizeof(float *));
	size_t ksum = 0;
	for (int r = 0; r < nrecon; r++)
		ksum += (size_t)e.k[r];
	e.todo = mb_mallocarray((size_t)BLOCK * (ksum + 1), sizeof(size_t));
	e.block = mb_calloc(BLOCK, sizeof *e.block);
	for (int q = 0; q < BLOCK; q++)
		for (int r = 0; r < nrecon; r++) {
			e.block[q].rep[r] = mb_mallocarray((size_t)e.k[r] + 1, sizeof(int));
			e.block[q].w[r] = mb_mallocarray((size_t)e.k[r] + 1, sizeof(float));
			e.block[q].frame[r] = mb_mallocarray(
				9 * (size_t)e.k[r] + 9, sizeof(double));
		}
	for (int r = 0; r < nrecon; r++)
		if ((e.framed[r] = sf[r].frame != NULL) && !e.base) {
			/* framed slots are filled per texel from the prepared bases */
			e.base = mb_calloc(e.reps.n, sizeof *e.base);
			for (size_t i = 0; i < e.reps.n; i++)
				mb_reps_get(&e.reps, i, &e.base[i]);
		}

	/* which texels: selection sampling (Knuth's algorithm S), one uniform
	 * a texel, so the sample is a deterministic function of the seed */
	int64_t n = o->samples == 0 || o->samples >= T || o->errmap ? T : o->samples;
	struct mb_rng rng;
	mb_rng_seed(&rng, o->seed);
	double *err = mb_mallocarray((size_t)n * nrecon, sizeof(double));
	int *mat = mb_mallocarray((size_t)n, sizeof(int));
	int64_t taken = 0;
	size_t base = 0; /* sample index of block[0] */
	/* normal and tangent maps against the truth's, over every texel */
	int geom = 0;
	double *nerr[MAX_RECON] = { 0 }, *terr[MAX_RECON] = { 0 };
	size_t nn[MAX_RECON] = { 0 }, nt[MAX_RECON] = { 0 };
	for (int r = 0; r < nrecon; r++)
		if (sf[r].normal && sf[r].tangent) {
			geom = 1;
			nerr[r] = mb_mallocarray((size_t)T, sizeof(double));
			terr[r] = mb_mallocarray((size_t)T, sizeof(double));
		}
	struct mb_progress *pr = mb_progress_new("texels", n);
	for (int64_t t = 0; t < T; t++) {
		const void *trec = mbs_read(tr), *srec[MAX_RECON];
		if (!trec)
			mb_die("%s: stream ends after %lld of %lld texels", tr->name, (long long)t,
				(long long)T);
		for (int r = 0; r < nrecon; r++)
			if (!(srec[r] = mbs_read(sr[r])))
				mb_die("%s: stream ends after %lld of %lld texels", sr[r]->name,
					(long long)t, (long long)T);
		if (geom) {
			struct mb_truth gt;
			const char *msg = mb_truth_get(&gt, &tf, trec);
			if (msg)
				mbs_die_record(tr, "%s", msg);
			for (int r = 0; r < nrecon; r++) {
				float gn[3], gtan[3];
				double a, b;
				if (!nerr[r])
					continue;
				mbs_get_f32(sf[r].normal, srec[r], gn);
				mbs_get_f32(sf[r].tangent, srec[r], gtan);
				texel_angles(&gt, gn, gtan, &a, &b);
				nerr[r][nn[r]++] = a;
				if (!isnan(b))
					terr[r][nt[r]++] = b;
			}
		}
		if (!((double)(T - t) * mb_rng_uniform(&rng) < (double)(n - taken)))
			continue;
		struct texel *x = &e.block[e.nblock];
		const char *msg = mb_truth_get(&x->truth, &tf, trec);
		if (msg)
			mbs_die_record(tr, "%s", msg);
		for (int r = 0; r < nrecon; r++) {
			msg = mb_svbrdf_get(&sf[r], srec[r], e.reps.n, x->rep[r], x->w[r]);
			if (!msg && e.framed[r])
				msg = mb_svbrdf_frames(&sf[r], srec[r], x->frame[r]);
			if (msg)
				mbs_die_record(sr[r], "%s", msg);
		}
		mat[taken++] = x->truth.material;
		if (++e.nblock == BLOCK || taken == n) {
			run_block(&e);
			for (size_t q = 0; q < e.nblock; q++)
				for (int r = 0; r < nrecon; r++)
					err[(size_t)r * n + base + q] = e.block[q].err[r];
			base += e.nblock;
			mb_progress_step(pr, (int64_t)e.nblock);
			e.nblock = 0;
		}
	}
	mb_progress_end(pr);
	if (mbs_read(tr))
		mb_die("%s: more records than WIDTH x HEIGHT = %lld", tr->name, (long long)T);
	for (int r = 0; r < nrecon; r++)
		if (mbs_read(sr[r]))
			mb_die("%s: more records than WIDTH x HEIGHT = %lld", sr[r]->name,
				(long long)T);

	printf("brdf_samples %lld\n", (long long)n);
	for (int r = 0; r < nrecon; r++) {
		char suffix[16] = "";
		if (nrecon > 1)
			snprintf(suffix, sizeof suffix, "_%d", r + 1);
		print_stats(err + (size_t)r * n, mat, n, suffix, tr->name);
		if (nerr[r]) {
			print_angles("normal_err_deg", nerr[r], nn[r], suffix);
			print_angles("tangent_err_deg", terr[r], nt[r], suffix);
			printf("tangent_samples%s %zu\n", suffix, nt[r]);
		}
		free(nerr[r]);
		free(terr[r]);
	}
	if (o->errmap)
		write_errmap(o->errmap, err, W, H);

	free(err);
	free(mat);
	for (int q = 0; q < BLOCK; q++)
		for (int r = 0; r < nrecon; r++) {
			free(e.block[q].rep[r]);
			free(e.block[q].w[r]);
			free(e.block[q].frame[r]);
		}
	if (e.base) {
		for (size_t i = 0; i < e.reps.n; i++)
			mb_brdf_free(&e.base[i]);
		free(e.base);
	}
	free(e.block);
	free(e.todo);
	for (size_t i = 0; i < e.reps.n; i++)
		free(e.rep_vec[i]);
	free(e.rep_vec);
	mb_brdfvec_free(&e.vec);
	mb_reps_free(&e.reps);
	mbs_close(tr);
	for (int r = 0; r < nrecon; r++)
		mbs_close(sr[r]);
}

/* sqrt(sum (a - b)^2 / sum b^2) over all pixels and channels, b the reference */
static void
eval_images(const char *a_path, const char *b_path)
{
	struct mb_image a, b;
	mb_image_load(a_path, &a);
	mb_image_load(b_path, &b);
	if (a.width != b.width || a.height != b.height || a.channels != b.channels)
		mb_die("%s: %dx%d with %d channels, but %s is %dx%d with %d", a_path, a.width,
			a.height, a.channels, b_path, b.width, b.height, b.channels);
	double num = 0, den = 0;
	size_t n = (size_t)a.width * a.height * a.channels;
	for (size_t k = 0; k < n; k++) {
		double d = (double)a.pixels[k] - b.pixels[k];
		if (!isfinite(d) || !isfinite(b.pixels[k]))
			mb_die("%s: pixel value not finite",
				isfinite(a.pixels[k]) ? b_path : a_path);
		num += d * d;
		den += (double)b.pixels[k] * b.pixels[k];
	}
	if (den == 0)
		mb_die("%s: the reference is black everywhere", b_path);
	printf("render_rel_rmse %.9g\n", sqrt(num / den));
	printf("render_rmse %.9g\n", sqrt(num / (double)n));
	mb_image_free(&a);
	mb_image_free(&b);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	*o = (struct options){ 0 };
	int c;
	double v[2];
	o->samples = 4096;
	o->seed = 1;
	o->no = MB_BRDFVEC_NO;
	o->ni = MB_BRDFVEC_NI;
	o->threads = 2;
	while ((c = getopt(argc, argv, "n:s:m:b:R:j:i")) != -1) {
		switch (c) {
		case 'n': o->samples = mb_opt_int(optarg, 0, (long long)1 << 40, "-n"); break;
		case 's':
			o->seed = (uint64_t)mb_opt_int(optarg, 0, (long long)1 << 62, "-s");
			break;
		case 'm': o->errmap = optarg; break;
		case 'b':
			if (mb_opt_reals(optarg, v, 2, 1, 64, "-b") != 2 || v[0] != floor(v[0]) ||
				v[1] != floor(v[1]))
				mb_usage_error(
					"-b: '%s' is not no,ni (integers in [1, 64])", optarg);
			o->no = (int)v[0];
			o->ni = (int)v[1];
			break;
		case 'R': o->truth_res = (int)mb_opt_int(optarg, 1, MB_NDF_RES_MAX, "-R"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'i': o->images = 1; break;
		default: mb_usage();
		}
	}
	if (o->images && argc - optind != 2)
		mb_usage_error("-i expects two images: render.exr reference.exr");
	if (!o->images) {
		int nrecon = argc - optind - 2;
		if (nrecon < 1)
			mb_usage_error("expected truth.mbs svbrdf.mbs reps.mbs");
		if (nrecon > MAX_RECON)
			mb_usage_error("at most %d reconstructions at once", MAX_RECON);
		if (o->errmap && mb_image_format_by_name(o->errmap) != MB_IMG_EXR)
			mb_usage_error("-m %s: the error map is an OpenEXR file (.exr)", o->errmap);
		if (o->errmap && nrecon > 1)
			mb_usage_error("-m writes the error map of one reconstruction");
	}
	o->files = argv + optind;
	o->nfiles = argc - optind;
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	if (o.images)
		eval_images(o.files[0], o.files[1]);
	else
		eval_brdf(&o, o.files[0], o.nfiles - 2, o.files + 1, o.files[o.nfiles - 1]);
	mb_close_stdout();
	return 0;
}
