/* mb-eval - how far a reconstructed SVBRDF is from the ground truth: the
 * relative squared L2 error of each texel's BRDF vector (paper Fig. 10's
 * metric, sec. 5.1), over the whole hemisphere and within 70 degrees, the
 * grazing ratio, the oracle floor (the best non-negative combination of the
 * representatives), or the relative RMSE between two renderings.
 *
 * Every BRDF vector here (truth, representatives, reconstructions) is kept
 * with its elements reordered: first those whose view and light cell centres
 * are both within 70 degrees of z, then the rest (eval.perm), so each figure
 * restricted to one part is a sum over a contiguous range. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-svbrdf.h"
#include "brdf/mb-truth.h"
#include "la/mb-la.h"

static const char usage[] =
	"mb-eval [-O] [-n samples] [-s seed] [-m errmap.exr] [-b no,ni] [-R truth_res] "
	"[-j threads] truth.mbs svbrdf.mbs [svbrdf.mbs ...] reps.mbs | mb-eval -i render.exr "
	"reference.exr";

#define MAX_RECON 64 /* reconstructions measured against one truth pass */

#define BLOCK 256 /* texels handed to the threads at once */

#define INNER_DEG 70 /* the figures "within 70 degrees" (suffix _70) */

struct options {
	long long samples;  /* -n; 0: all */
	uint64_t seed;      /* -s */
	const char *errmap; /* -m */
	int no, ni;         /* -b */
	int truth_res;      /* -R, 0: TRUTH_RES of truth.mbs */
	int threads;        /* -j */
	int images;         /* -i */
	int no_oracle;      /* -O */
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
	double err70[MAX_RECON];      /* within INNER_DEG; NAN: truth 0 there */
	double graz[MAX_RECON];       /* grazing ratio; NAN: truth 0 beyond INNER_DEG */
	double oerr[MAX_RECON];       /* oracle, whole vector; NAN: not measured */
	double oerr70[MAX_RECON];     /* oracle fitted within INNER_DEG */
	int ofail[MAX_RECON];         /* the oracle's solver failed (parts) */
	struct mb_ggx fit[MAX_RECON]; /* a per-texel fit (FIT=ggx, mbfit(5)) */
};

struct eval {
	const struct options *o;
	struct mb_reps reps;
	struct mb_brdfvec vec;
	int nrecon, k[MAX_RECON], truth_res;
	struct mb_truth_lib *lib; /* the truth's measured tables, NULL if none */
	float **rep_vec;          /* BRDF vector of each representative, when needed */
	int framed[MAX_RECON];    /* slots carry frames (enlarged references) */
	int is_fit[MAX_RECON];    /* a per-texel analytic fit, not an SVBRDF */
	struct mb_brdf *base;     /* every representative prepared, when any is framed */
	size_t *perm;             /* packed element -> element: inner ones first */
	size_t n70;               /* elements within INNER_DEG */
	int oracle;               /* measure the oracle floor */
	double *gram, *gram70;    /* oracle: Gram matrices of all representatives
	                        * (plain slots), whole vector and inner part */
	/* the work of one parallel step */
	struct texel *block;
	size_t nblock;
	size_t *todo; /* representatives to compute */
	size_t ntodo;
};

/* A thread's buffers for the texel phase.  Vectors are packed (eval.perm)
 * except tmp. */
struct scratch {
	float *tmp, *truth, *recon, *slotvec;
	const float **vecs;
	/* the oracle: candidates, their Gram matrices (framed slots only),
	 * R^T t, the solutions, the solver's work and the residual */
	float *basevec; /* framed: every representative in the truth's frame */
	const float **cand;
	double *g, *g70, *c, *c70, *x, *nnls_work, *res;
};

/* candidates of the oracle at most: every representative, and for a framed
 * reconstruction its slots too */
static size_t
max_candidates(const struct eval *e, size_t kmax)
{
	return e->reps.n + (e->base ? kmax : 0);
}

static void *
scratch_new(void *arg)
{
	const struct eval *e = arg;
	size_t kmax = 0, size = e->vec.size;
	for (int r = 0; r < e->nrecon; r++)
		kmax = (size_t)e->k[r] > kmax ? (size_t)e->k[r] : kmax;
	/* framed slots: each (representative, frame) pair is its own vector */
	size_t nslot = e->base ? (kmax + 1) * size : 0;
	size_t nc = e->oracle ? max_candidates(e, kmax) : 0;
	size_t nbase = e->oracle && e->base ? e->reps.n * size : 0;
	size_t ng = e->oracle && e->base ? nc * nc : 0;
	struct scratch *x;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *x) +
		3 * mb_arena_size(size, sizeof(float)) + mb_arena_size(kmax + 1, sizeof(float *)) +
		mb_arena_size(nslot, sizeof(float)) + mb_arena_size(nbase, sizeof(float)) +
		mb_arena_size(nc, sizeof(float *)) + 2 * mb_arena_size(ng, sizeof(double)) +
		3 * mb_arena_size(nc, sizeof(double)) +
		mb_arena_size(mb_nnls_gram_work_size((int)nc), sizeof(double)) +
		mb_arena_size(e->oracle ? size : 0, sizeof(double)));
	x = mb_arena_take(&a, 1, sizeof *x);
	x->tmp = mb_arena_take(&a, size, sizeof(float));
	x->truth = mb_arena_take(&a, size, sizeof(float));
	x->recon = mb_arena_take(&a, size, sizeof(float));
	x->vecs = mb_arena_take(&a, kmax + 1, sizeof(float *));
	x->slotvec = e->base ? mb_arena_take(&a, nslot, sizeof(float)) : NULL;
	if (e->oracle) {
		x->basevec = nbase ? mb_arena_take(&a, nbase, sizeof(float)) : NULL;
		x->cand = mb_arena_take(&a, nc, sizeof(float *));
		x->g = ng ? mb_arena_take(&a, ng, sizeof(double)) : NULL;
		x->g70 = ng ? mb_arena_take(&a, ng, sizeof(double)) : NULL;
		x->c = mb_arena_take(&a, nc, sizeof(double));
		x->c70 = mb_arena_take(&a, nc, sizeof(double));
		x->x = mb_arena_take(&a, nc, sizeof(double));
		x->nnls_work = mb_arena_take(&a, mb_nnls_gram_work_size((int)nc), sizeof(double));
		x->res = mb_arena_take(&a, size, sizeof(double));
	}
	return x;
}

/* the representative phase: a BRDF and an unpacked vector */
struct rep_scratch {
	struct mb_brdf b;
	float *tmp;
};

static void *
rep_scratch_new(void *arg)
{
	const struct eval *e = arg;
	struct rep_scratch *x = mb_malloc(sizeof *x);
	mb_brdf_init(&x->b, e->reps.f.ndf_res);
	x->tmp = mb_mallocarray(e->vec.size, sizeof(float));
	return x;
}

static void
rep_scratch_free(void *p)
{
	struct rep_scratch *x = p;
	mb_brdf_free(&x->b);
	free(x->tmp);
	free(x);
}

/* packed[k] = v[perm[k]] */
static void
pack(const struct eval *e, const float *v, float *packed)
{
	for (size_t k = 0; k < e->vec.size; k++)
		packed[k] = v[e->perm[k]];
}

/* The BRDF vector of representative todo[q]. */
static void
rep_item(void *arg, int q, void *scratch)
{
	struct eval *e = arg;
	struct rep_scratch *x = scratch;
	size_t i = e->todo[q];
	mb_reps_get(&e->reps, i, &x->b);
	mb_brdfvec_fill(&e->vec, &x->b, NULL, x->tmp);
	pack(e, x->tmp, e->rep_vec[i]);
}

/*
 * The truth texel's BRDF vector (formats/mbrep.5, BRDF VECTOR), in element
 * order, evaluated in the texel's own frame: any kind of truth
 * (mb_truth_vec; formats/mbtruth.5), its measured tables from the stream's
 * MEASURED_k keys.  The one place the truth is turned into a vector.
 */
static void
truth_vector(const struct eval *e, const struct mb_truth *t, float *out)
{
	struct mb_truth_model m;
	mb_truth_prepare(&m, t, e->lib, e->truth_res);
	mb_truth_vec(&m, &e->vec, out);
	mb_truth_model_free(&m);
}

/* sum a[k] b[k] in double, in a fixed order (four partial sums, which
 * the clones keep as the four lanes of one vector: the same floats) */
MB_CLONES __attribute__((optimize("vect-cost-model=dynamic"))) static double
dot_f(const float *a, const float *b, size_t n)
{
	double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
	size_t k = 0;
	for (; k + 4 <= n; k += 4) {
		s0 += (double)a[k] * b[k];
		s1 += (double)a[k + 1] * b[k + 1];
		s2 += (double)a[k + 2] * b[k + 2];
		s3 += (double)a[k + 3] * b[k + 3];
	}
	for (; k < n; k++)
		s0 += (double)a[k] * b[k];
	return (s0 + s1) + (s2 + s3);
}

/* Gram entries (i, j >= i) of packed vectors: the whole vector and its inner
 * part; the caller mirrors them */
static void
gram_row(const struct eval *e, const float *const *v, int n, int i, double *g, double *g70)
{
	size_t n70 = e->n70, nout = e->vec.size - n70;
	for (int j = i; j < n; j++) {
		double in = dot_f(v[i], v[j], n70);
		g70[(size_t)i * n + j] = in;
		g[(size_t)i * n + j] = in + dot_f(v[i] + n70, v[j] + n70, nout);
	}
}

static void
gram_mirror(int n, double *g)
{
	for (int i = 0; i < n; i++)
		for (int j = 0; j < i; j++)
			g[(size_t)i * n + j] = g[(size_t)j * n + i];
}

static void
gram_item(void *arg, int i, void *scratch)
{
	struct eval *e = arg;
	(void)scratch;
	gram_row(e, (const float *const *)e->rep_vec, (int)e->reps.n, i, e->gram, e->gram70);
}

/* num / den, or NAN when the truth is 0 there (the texel is left out) */
static double
ratio(double num, double den)
{
	return den > 0 ? num / den : NAN;
}

/*
 * The oracle floor of one texel: the best non-negative combinations of the n
 * packed candidate vectors cand (Gram matrices g, g70) fitted to the packed
 * truth t, one over the whole vector and one over its inner part; their
 * relative squared errors, NAN where the truth is 0 or the solver fails.
 * Returns the number of failed solves.
 */
static int
oracle(const struct eval *e, struct scratch *sc, const float *t, int n, const double *g,
	const double *g70, double *err, double *err70)
{
	size_t n70 = e->n70, size = e->vec.size;
	double tt70 = dot_f(t, t, n70), tt = tt70 + dot_f(t + n70, t + n70, size - n70);
	int failed = 0;
	for (int j = 0; j < n; j++) {
		sc->c70[j] = dot_f(sc->cand[j], t, n70);
		sc->c[j] = sc->c70[j] + dot_f(sc->cand[j] + n70, t + n70, size - n70);
	}
	for (int part = 0; part < 2; part++) {
		size_t len = part ? n70 : size;
		double *out = part ? err70 : err, den = part ? tt70 : tt;
		*out = NAN;
		if (!(den > 0))
			continue;
		if (mb_nnls_gram(n, part ? g70 : g, part ? sc->c70 : sc->c, sc->x, sc->nnls_work)) {
			failed++;
			continue;
		}
		/* the residual from the vectors, not from the Gram matrix, which
		 * would cancel catastrophically near a perfect fit */
		for (size_t k = 0; k < len; k++)
			sc->res[k] = -(double)t[k];
		for (int j = 0; j < n; j++)
			if (sc->x[j] > 0)
				for (size_t k = 0; k < len; k++)
					sc->res[k] += sc->x[j] * sc->cand[j][k];
		double num = 0;
		for (size_t k = 0; k < len; k++)
			num += sc->res[k] * sc->res[k];
		*out = num / den;
	}
	return failed;
}

/* The frame the oracle puts the representatives in for a framed
 * reconstruction: the truth texel's normal and tangent, the representatives
 * taken as written in their local frame (lobe along x, normal +z). */
static void
oracle_frame(const struct mb_truth *t, double R[9])
{
	double n[3] = { t->normal[0], t->normal[1], t->normal[2] };
	mb_frame_make(R, n, t->ndf.angle);
}

/* The errors of texel q of the block.  Each item is computed the same way
 * whatever thread takes it, so the output does not depend on the thread
 * count. */
static void
texel_item(void *arg, int q, void *scratch)
{
	struct eval *e = arg;
	struct scratch *sc = scratch;
	float *truth = sc->truth, *recon = sc->recon, *slotvec = sc->slotvec;
	const float **vecs = sc->vecs;
	struct texel *x = &e->block[q];
	size_t size = e->vec.size, n70 = e->n70, M = e->reps.n;
	truth_vector(e, &x->truth, sc->tmp);
	pack(e, sc->tmp, truth);
	double tout = 0;
	for (size_t k = n70; k < size; k++)
		tout += truth[k];
	int plain_done = 0, base_done = 0, plain_failed = 0;
	double plain_err = NAN, plain_err70 = NAN;
	for (int r = 0; r < e->nrecon; r++) {
		int nc = 0;
		if (e->is_fit[r]) {
			mb_ggx_vec(&x->fit[r], &e->vec, e->reps.f.ndf_res, sc->tmp);
			pack(e, sc->tmp, recon);
		}
		for (int s = 0; s < e->k[r]; s++) {
			int rp = x->rep[r][s];
			if (rp < 0 || !e->framed[r] || x->w[r][s] == 0) {
				vecs[s] = rp >= 0 && !e->framed[r] ? e->rep_vec[rp] : NULL;
				continue;
			}
			float *v = slotvec + (size_t)s * size;
			mb_brdfvec_fill(&e->vec, &e->base[rp], x->frame[r] + 9 * s, sc->tmp);
			pack(e, sc->tmp, v);
			vecs[s] = v;
			if (e->oracle)
				sc->cand[M + nc++] = v;
		}
		if (!e->is_fit[r])
			mb_svbrdf_mix(e->k[r], vecs, x->w[r], size, recon);
		x->err[r] = mb_brdfvec_relerr(recon, truth, size);
		double num70 = 0, den70 = 0, rout = 0;
		for (size_t k = 0; k < n70; k++) {
			double d = (double)recon[k] - truth[k];
			num70 += d * d;
			den70 += (double)truth[k] * truth[k];
		}
		for (size_t k = n70; k < size; k++)
			rout += recon[k];
		x->err70[r] = ratio(num70, den70);
		x->graz[r] = ratio(rout, tout);
		x->oerr[r] = x->oerr70[r] = NAN;
		x->ofail[r] = 0;
		if (!e->oracle || e->is_fit[r])
			continue;
		if (!e->framed[r]) {
			/* the same for every plain reconstruction: once */
			if (!plain_done) {
				for (size_t i = 0; i < M; i++)
					sc->cand[i] = e->rep_vec[i];
				plain_failed = oracle(e, sc, truth, (int)M, e->gram, e->gram70,
					&plain_err, &plain_err70);
				plain_done = 1;
			}
			x->oerr[r] = plain_err;
			x->oerr70[r] = plain_err70;
			x->ofail[r] = plain_failed;
			continue;
		}
		if (!base_done) {
			double R[9];
			oracle_frame(&x->truth, R);
			for (size_t i = 0; i < M; i++) {
				mb_brdfvec_fill(&e->vec, &e->base[i], R, sc->tmp);
				pack(e, sc->tmp, sc->basevec + i * size);
			}
			base_done = 1;
		}
		for (size_t i = 0; i < M; i++)
			sc->cand[i] = sc->basevec + i * size;
		int n = (int)M + nc;
		for (int i = 0; i < n; i++)
			gram_row(e, sc->cand, n, i, sc->g, sc->g70);
		gram_mirror(n, sc->g);
		gram_mirror(n, sc->g70);
		x->ofail[r] = oracle(e, sc, truth, n, sc->g, sc->g70, &x->oerr[r], &x->oerr70[r]);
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

/* The oracle over plain slots: every representative's vector and the Gram
 * matrices, once. */
static void
oracle_prepare(struct eval *e)
{
	size_t M = e->reps.n;
	e->ntodo = 0;
	for (size_t i = 0; i < M; i++) {
		e->rep_vec[i] = mb_mallocarray(e->vec.size, sizeof(float));
		e->todo[e->ntodo++] = i;
	}
	mb_run_blocks(&(struct mb_blocks){ (int)M, rep_item, rep_scratch_new, rep_scratch_free, e },
		e->o->threads);
	e->gram = mb_mallocarray(M * M, sizeof(double));
	e->gram70 = mb_mallocarray(M * M, sizeof(double));
	mb_run_blocks(&(struct mb_blocks){ (int)M, gram_item, NULL, NULL, e }, e->o->threads);
	gram_mirror((int)M, e->gram);
	gram_mirror((int)M, e->gram70);
}

/* packed order: the elements whose view and light cell centres are both
 * within INNER_DEG of z first, each part in element order */
static void
inner_order(struct eval *e)
{
	const struct mb_brdfvec *v = &e->vec;
	double cmin = cos(INNER_DEG * MB_PI / 180);
	size_t nl = (size_t)v->ni * v->ni, nv = (size_t)v->no * v->no, k = 0;
	e->perm = mb_mallocarray(v->size, sizeof(size_t));
	for (int part = 0; part < 2; part++) {
		for (size_t a = 0; a < nv; a++)
			for (size_t b = 0; b < nl; b++) {
				int in = v->views[3 * a + 2] >= cmin &&
					v->lights[3 * b + 2] >= cmin;
				if (in != !part)
					continue;
				for (size_t c = 0; c < 3; c++)
					e->perm[k++] = 3 * (a * nl + b) + c;
			}
		if (part == 0)
			e->n70 = k;
	}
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

/* Prints the statistics of one figure `name` of one reconstruction; `suffix`
 * tells several apart.  Non-finite values are texels left out: for the main
 * figure (main = 1) a zero truth, warned about, and none left is an error;
 * the other figures print nan then. */
static void
print_stats(const char *name, const double *err, const int *mat, int64_t n, const char *suffix,
	const char *truth_name, int main)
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
	if (main && nzero && !*suffix)
		mb_warn("%s: %zu sampled texels have an all-zero truth BRDF; left out", truth_name,
			nzero);
	if (main && !nok)
		mb_die("%s: no texel with a non-zero BRDF to measure against", truth_name);
	if (!nok) {
		printf("%s%s nan\n%s_median%s nan\n%s_p95%s nan\n", name, suffix, name, suffix,
			name, suffix);
		free(sorted);
		return;
	}
	qsort(sorted, nok, sizeof *sorted, cmp_double);
	qsort(mats, nmats, sizeof *mats, cmp_material);
	double median = nok % 2 ? sorted[nok / 2] : (sorted[nok / 2 - 1] + sorted[nok / 2]) / 2;
	size_t rank = (size_t)ceil(0.95 * (double)nok);
	printf("%s%s %.9g\n", name, suffix, sum / (double)nok);
	printf("%s_median%s %.9g\n", name, suffix, median);
	printf("%s_p95%s %.9g\n", name, suffix, sorted[rank ? rank - 1 : 0]);
	for (size_t m = 0; m < nmats; m++)
		printf("%s_mat%d%s %.9g\n", name, mats[m].id, suffix,
			mats[m].sum / (double)mats[m].n);
	free(sorted);
	free(mats);
}

/* median and p95 (nearest rank) of n values (angles, ratios), sorted in
 * place */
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
 * for tangents.  A fit (wide) is compared by its wider axis with the
 * truth's.
 */
static void
texel_angles(const struct mb_truth *t, const float *n, const float *tg, int wide, double *nerr,
	double *terr)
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
	/* a fit's tangent is its wider axis (mbfit(5)); the truth's is its
	 * lobe's x axis, whose width is ax */
	if (wide && ay > ax)
		*terr = 90 - *terr;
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
	struct mb_svbrdf_fields sf[MAX_RECON] = { 0 };
	struct mb_ggx_fields gf[MAX_RECON];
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
		if ((e.is_fit[r] = mbs_get(&sr[r]->hdr, "FIT") != NULL)) {
			mb_ggx_find_fields(&gf[r], &sr[r]->hdr, sr[r]->name);
			sf[r].normal = gf[r].normal;
			sf[r].tangent = gf[r].tangent;
		} else {
			mb_svbrdf_find_fields(&sf[r], &sr[r]->hdr, sr[r]->name);
		}
		if (sr[r]->hdr.width != W || sr[r]->hdr.height != H)
			mb_die("%s: %ldx%ld texels, but %s has %ldx%ld", sr[r]->name,
				sr[r]->hdr.width, sr[r]->hdr.height, tr->name, W, H);
		if (sr[r]->hdr.count >= 0 && sr[r]->hdr.count != T)
			mb_die("%s: COUNT=%lld but WIDTH x HEIGHT = %lld", sr[r]->name,
				(long long)sr[r]->hdr.count, (long long)T);
		const char *nr = mbs_get(&sr[r]->hdr, "NREPS");
		long long nreps;
		if (nr && !e.is_fit[r] &&
			(mb_str_int(nr, 0, (long long)1 << 40, &nreps) ||
				(size_t)nreps != e.reps.n))
			mb_die("%s: NREPS=%s but %s has %zu representatives", sr[r]->name, nr,
				e.reps.table->name, e.reps.n);
		e.k[r] = sf[r].k;
	}
	if (o->errmap && (W > MB_IMAGE_MAX_DIM || H > MB_IMAGE_MAX_DIM))
		mb_die("%s: %ldx%ld texels is larger than an image may be", tr->name, W, H);
	e.truth_res = o->truth_res ? o->truth_res : mb_truth_res(&tr->hdr, tr->name);
	if (tf.nmeasured)
		e.lib = mb_truth_lib_open(&tr->hdr, tr->name);
	mb_brdfvec_init(&e.vec, o->no, o->ni);
	inner_order(&e);
	e.oracle = !o->no_oracle;
	e.rep_vec = mb_calloc(e.reps.n, sizeof(float *));
	size_t ksum = 0;
	for (int r = 0; r < nrecon; r++)
		ksum += (size_t)e.k[r];
	e.todo = mb_mallocarray((size_t)BLOCK * (ksum + 1) + e.reps.n, sizeof(size_t));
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
	int plain = 0;
	for (int r = 0; r < nrecon; r++)
		plain |= !e.framed[r] && !e.is_fit[r];
	if (e.oracle && plain)
		oracle_prepare(&e);

	/* which texels: selection sampling (Knuth's algorithm S), one uniform
	 * a texel, so the sample is a deterministic function of the seed */
	int64_t n = o->samples == 0 || o->samples >= T || o->errmap ? T : o->samples;
	struct mb_rng rng;
	mb_rng_seed(&rng, o->seed);
	double *err = mb_mallocarray((size_t)n * nrecon, sizeof(double));
	double *err70 = mb_mallocarray((size_t)n * nrecon, sizeof(double));
	double *graz = mb_mallocarray((size_t)n * nrecon, sizeof(double));
	double *oerr = mb_mallocarray((size_t)n * nrecon, sizeof(double));
	double *oerr70 = mb_mallocarray((size_t)n * nrecon, sizeof(double));
	int *mat = mb_mallocarray((size_t)n, sizeof(int));
	size_t ofailed[MAX_RECON] = { 0 };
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
				texel_angles(&gt, gn, gtan, e.is_fit[r], &a, &b);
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
			if (e.is_fit[r]) {
				if ((msg = mb_ggx_get(&gf[r], srec[r], &x->fit[r])))
					mbs_die_record(sr[r], "%s", msg);
				continue;
			}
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
				for (int r = 0; r < nrecon; r++) {
					size_t at = (size_t)r * n + base + q;
					err[at] = e.block[q].err[r];
					err70[at] = e.block[q].err70[r];
					graz[at] = e.block[q].graz[r];
					oerr[at] = e.block[q].oerr[r];
					oerr70[at] = e.block[q].oerr70[r];
					ofailed[r] += (size_t)e.block[q].ofail[r];
				}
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
		size_t at = (size_t)r * n;
		print_stats("brdf_rel_l2", err + at, mat, n, suffix, tr->name, 1);
		if (nerr[r]) {
			print_angles("normal_err_deg", nerr[r], nn[r], suffix);
			print_angles("tangent_err_deg", terr[r], nt[r], suffix);
			printf("tangent_samples%s %zu\n", suffix, nt[r]);
		}
		print_stats("brdf_rel_l2_70", err70 + at, mat, n, suffix, tr->name, 0);
		size_t ng = 0;
		for (int64_t q = 0; q < n; q++)
			if (isfinite(graz[at + q]))
				graz[at + ng++] = graz[at + q];
		print_angles("grazing_ratio", graz + at, ng, suffix);
		if (e.oracle && !e.is_fit[r]) {
			if (ofailed[r])
				mb_warn("%s: the oracle's solver failed %zu times; those texels "
					"are "
					"left out",
					svbrdf_paths[r], ofailed[r]);
			print_stats("oracle_brdf_rel_l2", oerr + at, mat, n, suffix, tr->name, 0);
			print_stats(
				"oracle_brdf_rel_l2_70", oerr70 + at, mat, n, suffix, tr->name, 0);
		}
		free(nerr[r]);
		free(terr[r]);
	}
	if (o->errmap)
		write_errmap(o->errmap, err, W, H);

	free(err);
	free(err70);
	free(graz);
	free(oerr);
	free(oerr70);
	free(e.perm);
	free(e.gram);
	free(e.gram70);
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
	mb_truth_lib_free(e.lib);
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
	while ((c = getopt(argc, argv, "On:s:m:b:R:j:i")) != -1) {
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
		case 'O': o->no_oracle = 1; break;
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
