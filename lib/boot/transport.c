/*
 * transport.c - view transport (mb-transport.h): the maps that carry a
 * texel's uniform key from its own view to o*, fitted on the
 * representatives, and their application.  Out of mb-proj so that the fit
 * can be tested and used by more than one tool.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "la/mb-la.h"
#include "brdf/mb-brdf.h"
#include "photo/mb-camera.h"
#include "boot/mb-proj.h"
#include "boot/mb-svbrdf.h"
#include "boot/mb-transport.h"

enum { REP_SUB = 16 };   /* representatives a sub-block: one sgemm a view */
enum { FIT_MAX = 1024 }; /* representatives the maps are fitted on */
#define FIT_EPS 1e-9     /* relative cut-off of the fit's pseudo-inverse */
/* the ridge, relative to the mean variance of the representatives' vectors:
 * on mb-synth's photo session 1e-6 let the photos' noise through the weakly
 * spanned directions (BRDF error 1.30 x that of BRDF-level keys), 1e-3 gave
 * 1.13 x, 1e-2 1.14 x */
#define FIT_RIDGE 1e-3

struct view_job {
	const struct mb_proj *p; /* one per view, differing in view only */
	int nviews, ndf_res;
	const struct mb_reps *reps;
	const size_t *pick; /* nfit representative indices */
	size_t nfit;
	float *match; /* nviews x nfit x DIM */
};

/* a thread's: the representatives of one sub-block, their slices, and a
 * lightset per view */
struct view_scratch {
	struct mb_brdf brdf[REP_SUB];
	float *slices;
	struct mb_lightset *ls;
	int nviews;
};

static void
view_task(void *v, int block, void *scratch)
{
	struct view_job *b = v;
	struct view_scratch *s = scratch;
	size_t first = (size_t)block * REP_SUB,
	       m = b->nfit - first < REP_SUB ? b->nfit - first : REP_SUB;
	size_t ni = (size_t)b->p[0].ni, dim = (size_t)b->p[0].dim;
	for (size_t i = 0; i < m; i++)
		mb_reps_get(b->reps, b->pick[first + i], &s->brdf[i]);
	for (int w = 0; w < b->nviews; w++) {
		for (size_t i = 0; i < m; i++)
			mb_lightset_eval(&s->ls[w], &s->brdf[i], NULL, s->slices + i * ni, m * ni);
		mb_proj_match(
			&b->p[w], m, s->slices, b->match + ((size_t)w * b->nfit + first) * dim);
	}
}

static void *
view_scratch_new(void *v)
{
	struct view_job *b = v;
	struct view_scratch *s = mb_calloc(1, sizeof *s);
	for (int i = 0; i < REP_SUB; i++)
		mb_brdf_init(&s->brdf[i], b->ndf_res);
	s->slices = mb_mallocarray((size_t)REP_SUB * 3, (size_t)b->p[0].ni * sizeof(float));
	s->nviews = b->nviews;
	s->ls = mb_calloc((size_t)b->nviews, sizeof *s->ls);
	for (int w = 0; w < b->nviews; w++)
		mb_proj_lightset(&b->p[w], &s->ls[w]);
	return s;
}

static void
view_scratch_free(void *v)
{
	struct view_scratch *s = v;
	for (int i = 0; i < REP_SUB; i++)
		mb_brdf_free(&s->brdf[i]);
	for (int w = 0; w < s->nviews; w++)
		mb_lightset_free(&s->ls[w]);
	free(s->ls);
	free(s->slices);
	free(s);
}

/* the unit view of sample position (u, v) in [0,1]^2 */
static void
texel_view(const struct mb_transport *t, double u, double v, double o[3])
{
	double x[3] = { (u - 0.5) * t->sample[0], (v - 0.5) * t->sample[1], 0 }, n = 0;
	for (int k = 0; k < 3; k++) {
		o[k] = t->centre[k] - x[k];
		n += o[k] * o[k];
	}
	for (int k = 0; k < 3; k++)
		o[k] /= sqrt(n);
}

void
mb_transport_make(struct mb_transport *t, const struct mb_proj *p, const char *camera,
	const char *repsname, int tiles, int width, int height, int threads)
{
	struct mb_camera cam;
	struct mb_reps reps;
	int g = tiles, nviews = g * g + 1;
	size_t dim = (size_t)p->dim;

	mb_camera_load(camera, &cam);
	for (int k = 0; k < 3; k++)
		if (!(fabs(cam.view[k] - p->view[k]) <= 1e-6))
			mb_die("%s: its view %.9g,%.9g,%.9g is not o* of the svd", camera,
				cam.view[0], cam.view[1], cam.view[2]);
	memset(t, 0, sizeof *t);
	t->tiles = g;
	t->width = width;
	t->height = height;
	memcpy(t->centre, cam.centre, sizeof t->centre);
	memcpy(t->sample, cam.sample, sizeof t->sample);
	for (int c = 0; c < 3; c++)
		t->block += (size_t)p->rank[c] * p->rank[c];

	mb_reps_load(&reps, repsname);
	size_t nfit = reps.n < FIT_MAX ? reps.n : FIT_MAX;
	size_t *pick = mb_mallocarray(nfit, sizeof *pick);
	for (size_t i = 0; i < nfit; i++) /* evenly spaced through the table */
		pick[i] = i * reps.n / nfit;

	/* view 0 is o*, view 1 + a + g b the centre of tile (a, b) */
	struct mb_proj *pv = mb_mallocarray((size_t)nviews, sizeof *pv);
	for (int w = 0; w < nviews; w++) {
		pv[w] = *p;
		if (w > 0)
			texel_view(t, ((w - 1) % g + 0.5) / g, ((w - 1) / g + 0.5) / g, pv[w].view);
	}
	struct view_job b = { pv, nviews, reps.f.ndf_res, &reps, pick, nfit, NULL };
	b.match = mb_mallocarray((size_t)nviews * nfit, dim * sizeof(float));
	size_t nsub = (nfit + REP_SUB - 1) / REP_SUB;
	struct mb_blocks blocks = { (int)nsub, view_task, view_scratch_new, view_scratch_free, &b };
	mb_run_blocks(&blocks, threads < (int)nsub ? threads : (int)nsub);

	/* the maps: per grid view and channel A = (Y X^T) (X X^T)^+ */
	t->map = mb_calloc((size_t)g * g, t->block * sizeof *t->map);
	int rmax = 0;
	for (int c = 0; c < 3; c++)
		rmax = p->rank[c] > rmax ? p->rank[c] : rmax;
	size_t rm = (size_t)rmax;
	double *x = mb_mallocarray(nfit * rm, sizeof *x), *y = mb_mallocarray(nfit * rm, sizeof *y);
	double *xx = mb_mallocarray(rm * rm, sizeof *xx), *yx = mb_mallocarray(rm * rm, sizeof *yx);
	double *inv = mb_mallocarray(rm * rm, sizeof *inv),
	       *ax = mb_mallocarray(nfit * rm, sizeof *ax);
	for (int w = 1; w < nviews; w++) {
		double *a = t->map + (size_t)(w - 1) * t->block;
		for (int c = 0; c < 3; c++) {
			int r = p->rank[c];
			double res = 0, tot = 0;
			if (r == 0)
				continue;
			for (size_t i = 0; i < nfit; i++)
				for (int e = 0; e < r; e++) {
					x[i * r + e] = b.match[((size_t)w * nfit + i) * dim +
						p->off[c] + e];
					y[i * r + e] = b.match[i * dim + p->off[c] + e];
				}
			/* A = I + D, D = (Y - X) X^T (X X^T + lambda I)^-1: a ridge
			 * toward no change, so that directions the representatives
			 * hardly span are left alone rather than amplified */
			for (size_t k = 0; k < nfit * (size_t)r; k++)
				ax[k] = y[k] - x[k];
			mb_dgemm(1, 0, r, r, (int)nfit, 1, x, r, x, r, 0, xx, r);
			mb_dgemm(1, 0, r, r, (int)nfit, 1, ax, r, x, r, 0, yx, r);
			double tr = 0;
			for (int e = 0; e < r; e++)
				tr += xx[e * r + e];
			for (int e = 0; e < r; e++)
				xx[e * r + e] += FIT_RIDGE * tr / r;
			if (mb_pinv_sym(r, xx, inv, FIT_EPS) <= 0)
				mb_die("%s: the view transport's fit failed", repsname);
			mb_dgemm(0, 0, r, r, r, 1, yx, r, inv, r, 0, a, r);
			for (int e = 0; e < r; e++)
				a[e * r + e] += 1;
			/* residual of the fit: rows of X A^T against Y */
			mb_dgemm(0, 1, (int)nfit, r, r, 1, x, r, a, r, 0, ax, r);
			for (size_t k = 0; k < nfit * (size_t)r; k++) {
				res += (ax[k] - y[k]) * (ax[k] - y[k]);
				tot += y[k] * y[k];
			}
			if (tot > 0 && sqrt(res / tot) > t->fit_err)
				t->fit_err = sqrt(res / tot);
			a += (size_t)r * r;
		}
	}
	for (int k = 0; k < 4; k++) {
		double ov[3];
		texel_view(t, k & 1, k >> 1, ov);
		double d = ov[0] * p->view[0] + ov[1] * p->view[1] + ov[2] * p->view[2];
		double ang = acos(fmax(-1, fmin(1, d))) * 180 / MB_PI;
		if (ang > t->spread_deg)
			t->spread_deg = ang;
	}
	free(x);
	free(y);
	free(xx);
	free(yx);
	free(inv);
	free(ax);
	free(b.match);
	free(pv);
	free(pick);
	mb_reps_free(&reps);
}

size_t
mb_transport_work_size(const struct mb_transport *t, const struct mb_proj *p)
{
	return t->block + 2 * (size_t)p->dim;
}

/* the bilinear blend of the corners' maps, then the blend applied */
void
mb_transport_apply(const struct mb_transport *t, const struct mb_proj *p, size_t texel, float *ukey,
	double *work)
{
	int g = t->tiles;
	double u = ((double)(texel % (size_t)t->width) + 0.5) / t->width * g - 0.5;
	double v = ((double)(texel / (size_t)t->width) + 0.5) / t->height * g - 0.5;
	int a0 = g > 1 ? (int)fmin(fmax(floor(u), 0), g - 2) : 0;
	int b0 = g > 1 ? (int)fmin(fmax(floor(v), 0), g - 2) : 0;
	double fu = g > 1 ? u - a0 : 0, fv = g > 1 ? v - b0 : 0;
	double *m = work;
	const double *corner[4];
	double wt[4] = { (1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv };
	int nc = g > 1 ? 4 : 1;
	for (int k = 0; k < nc; k++)
		corner[k] = t->map + (size_t)((b0 + (k >> 1)) * g + a0 + (k & 1)) * t->block;
	if (nc == 1)
		wt[0] = 1;
	for (size_t e = 0; e < t->block; e++) {
		double s = 0;
		for (int k = 0; k < nc; k++)
			s += wt[k] * corner[k][e];
		m[e] = s;
	}
	double *in = m + t->block;
	for (int e = 0; e < p->dim; e++)
		in[e] = ukey[e];
	const double *a = m;
	for (int c = 0; c < 3; c++) {
		int r = p->rank[c];
		for (int i = 0; i < r; i++) {
			double s = 0;
			for (int j = 0; j < r; j++)
				s += a[(size_t)i * r + j] * in[p->off[c] + j];
			ukey[p->off[c] + i] = (float)s;
		}
		a += (size_t)r * r;
	}
}

void
mb_transport_free(struct mb_transport *t)
{
	free(t->map);
	t->map = NULL;
}
