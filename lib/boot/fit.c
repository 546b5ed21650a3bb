/*
 * fit.c - the per-texel analytic fit (mb-fit.h, mb-fit(1)): a GGX lobe per
 * representative, fitted to its table, and the slots' lobes merged per
 * texel.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "core/mb-vec3.h"
#include "brdf/mb-brdf.h"
#include "boot/mb-svbrdf.h"
#include "boot/mb-fit.h"

#define ALPHA_MAX 1.0
/* the D-weighted mean of s^2 / alpha^2 over a GGX lobe's core, the cells
 * with D >= D(peak) / 4 (|s| <= alpha): (ln 2 - 1/2) / (1/2) */
#define CORE_MOMENT 0.386294361
#define NM_ITER 160

/* the frame (columns t, b, m) of axis m with the tangent turned phi from
 * mb_plane_basis's u1 */
static void
lobe_frame(const double m[3], double phi, double L[9])
{
	double u1[3], u2[3], c = cos(phi), s = sin(phi);
	mb_plane_basis(m, u1, u2);
	for (int r = 0; r < 3; r++) {
		L[3 * r] = c * u1[r] + s * u2[r];
		L[3 * r + 1] = -s * u1[r] + c * u2[r];
		L[3 * r + 2] = m[r];
	}
}

/* GGX D at direction h (the lobe's frame L, widths^2 fx2, fy2) */
static double
ggx_d(const double L[9], double fx2, double fy2, const double h[3])
{
	double x = L[0] * h[0] + L[3] * h[1] + L[6] * h[2];
	double y = L[1] * h[0] + L[4] * h[1] + L[7] * h[2];
	double z = L[2] * h[0] + L[5] * h[1] + L[8] * h[2];
	if (z <= 0)
		return 0;
	double q = x * x / fx2 + y * y / fy2 + z * z;
	return 1 / (MB_PI * sqrt(fx2 * fy2) * q * q);
}

/* ---- one representative ---- */

struct cells {
	size_t n;
	const double *dir; /* 3 n */
	const float *d;    /* n: the table's values */
	const size_t *idx; /* n indices into the level, NULL: all */
	double fh;         /* a cell's solid angle */
};

struct objective {
	struct cells c;
	double m[3];
};

/* x = (ln ax, ln ay, phi) -> widths^2 and frame */
static void
params(const struct objective *ob, const double x[3], double L[9], double *ax, double *ay)
{
	*ax = fmin(fmax(exp(x[0]), MB_GGX_ALPHA_MIN), 1.5);
	*ay = fmin(fmax(exp(x[1]), MB_GGX_ALPHA_MIN), 1.5);
	lobe_frame(ob->m, x[2], L);
}

static double
sse(const void *ctx, const double x[3])
{
	const struct objective *ob = ctx;
	double L[9], ax, ay, s = 0;
	params(ob, x, L, &ax, &ay);
	double fx2 = ax * ax + ob->c.fh / 6, fy2 = ay * ay + ob->c.fh / 6;
	for (size_t k = 0; k < ob->c.n; k++) {
		size_t j = ob->c.idx ? ob->c.idx[k] : k;
		double e = ob->c.d[j] - ggx_d(L, fx2, fy2, ob->c.dir + 3 * j);
		s += e * e;
	}
	return s;
}

/* Nelder-Mead on three parameters, a fixed number of steps (deterministic) */
typedef double (*objective_fn)(const void *ctx, const double x[3]);

static void
nelder_mead(objective_fn sse, const void *ob, double x[3], const double step[3], int iters)
{
	double p[4][3], f[4];
	for (int v = 0; v < 4; v++) {
		memcpy(p[v], x, sizeof p[v]);
		if (v > 0)
			p[v][v - 1] += step[v - 1];
		f[v] = sse(ob, p[v]);
	}
	for (int it = 0; it < iters; it++) {
		/* order: best first */
		for (int a = 1; a < 4; a++)
			for (int b = a; b > 0 && f[b] < f[b - 1]; b--) {
				double t = f[b];
				f[b] = f[b - 1], f[b - 1] = t;
				for (int c = 0; c < 3; c++) {
					t = p[b][c];
					p[b][c] = p[b - 1][c], p[b - 1][c] = t;
				}
			}
		if (f[3] - f[0] <= 1e-12 * (f[0] + 1e-300))
			break;
		double cen[3] = { 0, 0, 0 }, r[3], e[3], k[3];
		for (int v = 0; v < 3; v++)
			for (int c = 0; c < 3; c++)
				cen[c] += p[v][c] / 3;
		for (int c = 0; c < 3; c++)
			r[c] = cen[c] + (cen[c] - p[3][c]);
		double fr = sse(ob, r);
		if (fr < f[0]) {
			for (int c = 0; c < 3; c++)
				e[c] = cen[c] + 2 * (cen[c] - p[3][c]);
			double fe = sse(ob, e);
			memcpy(p[3], fe < fr ? e : r, sizeof p[3]);
			f[3] = fe < fr ? fe : fr;
		} else if (fr < f[2]) {
			memcpy(p[3], r, sizeof p[3]);
			f[3] = fr;
		} else {
			for (int c = 0; c < 3; c++)
				k[c] = cen[c] + 0.5 * ((fr < f[3] ? r[c] : p[3][c]) - cen[c]);
			double fk = sse(ob, k);
			if (fk < fmin(fr, f[3])) {
				memcpy(p[3], k, sizeof p[3]);
				f[3] = fk;
			} else {
				for (int v = 1; v < 4; v++) {
					for (int c = 0; c < 3; c++)
						p[v][c] = p[0][c] + 0.5 * (p[v][c] - p[0][c]);
					f[v] = sse(ob, p[v]);
				}
			}
		}
	}
	int best = 0;
	for (int v = 1; v < 4; v++)
		if (f[v] < f[best])
			best = v;
	memcpy(x, p[best], sizeof p[best]);
}

/* The lobe's axis and a first guess of its widths and turn from the core of
 * level 0 (the cells within a factor 4 of the peak). */
static void
core_guess(const struct mb_ndf *t, const double *dir, double m[3], double x[3])
{
	size_t n = (size_t)t->res * t->res, peak = 0;
	const float *d = t->lev[0];
	for (size_t j = 1; j < n; j++)
		if (d[j] > d[peak])
			peak = j;
	double thr = d[peak] / 4;
	m[0] = m[1] = m[2] = 0;
	for (size_t j = 0; j < n; j++)
		if (d[j] >= thr)
			for (int c = 0; c < 3; c++)
				m[c] += d[j] * dir[3 * j + c];
	mb_normalize3(m);
	if (!(m[2] > 0.05))
		m[0] = m[1] = 0, m[2] = 1;
	double u1[3], u2[3], sxx = 0, sxy = 0, syy = 0, sw = 0;
	mb_plane_basis(m, u1, u2);
	for (size_t j = 0; j < n; j++) {
		if (d[j] < thr)
			continue;
		const double *h = dir + 3 * j;
		double z = mb_dot3(h, m);
		if (z <= 0.05)
			continue;
		double sx = mb_dot3(h, u1) / z, sy = mb_dot3(h, u2) / z;
		sxx += d[j] * sx * sx, sxy += d[j] * sx * sy, syy += d[j] * sy * sy;
		sw += d[j];
	}
	/* the cell's own width: a lobe within one cell still has one */
	double cell = 2 * MB_PI / ((double)t->res * t->res) / 12;
	sxx = sxx / sw + cell, syy = syy / sw + cell, sxy /= sw;
	double tr = sxx + syy, det = sxx * syy - sxy * sxy;
	double disc = sqrt(fmax(tr * tr / 4 - det, 0));
	double l1 = tr / 2 + disc, l2 = fmax(tr / 2 - disc, 0);
	x[2] = 0.5 * atan2(2 * sxy, sxx - syy);
	x[0] = 0.5 * log(fmax(l1 / CORE_MOMENT, 1e-6));
	x[1] = 0.5 * log(fmax(l2 / CORE_MOMENT, 1e-6));
}

void
mb_fit_rep(const struct mb_brdf *b, struct mb_fit_rep *f)
{
	memset(f, 0, sizeof *f);
	int diel = mb_brdf_is_dielectric(b);
	for (int c = 0; c < 3; c++) {
		double r, g;
		f->rho[c] = b->rho_d[c];
		f->spec[c] = 4 * b->c_s[c] / MB_PI;
		f->f0[c] = mb_fresnel_conductor(b->ior[c], b->kappa[c], 1);
		mb_fresnel_tint(b->ior[c], b->kappa[c], &r, &g);
		f->tint[c] = diel ? 0 : g;
		f->energy += f->spec[c] * f->f0[c] / 3;
	}
	f->n_diel = diel ? b->ior[0] : 0;

	const struct mb_ndf *t = &b->ndf;
	double *dir0 = mb_sc_grid_centres(t->res, 1), m[3], x[3];
	core_guess(t, dir0, m, x);
	/* the coarsest level with cells a third of the narrower width or less
	 * (a cell is about sqrt(2 pi) / res wide) */
	double ay0 = exp(x[1]);
	int lev = 0;
	while (lev + 1 < t->nlev && t->lres[lev + 1] * ay0 >= 7.5)
		lev++;
	int res = t->lres[lev];
	double *dir = lev ? mb_sc_grid_centres(res, 1) : dir0;
	size_t n = (size_t)res * res, *idx = mb_mallocarray(n, sizeof *idx), nidx = 0;
	/* the cells near the lobe: within atan(10 ax) of its axis */
	double th = atan(10 * fmax(exp(x[0]), 0.02));
	double cmin = th >= 1.4 ? -1 : cos(th);
	for (size_t j = 0; j < n; j++)
		if (mb_dot3(dir + 3 * j, m) >= cmin)
			idx[nidx++] = j;
	struct objective ob = { .c = { .n = nidx,
					.dir = dir,
					.d = t->lev[lev],
					.idx = idx,
					.fh = 2 * MB_PI / (double)n } };
	memcpy(ob.m, m, sizeof m);
	static const double step[3] = { 0.3, 0.3, 0.4 };
	nelder_mead(sse, &ob, x, step, NM_ITER);
	double ax, ay;
	params(&ob, x, f->lobe, &ax, &ay);
	if (ay > ax) {
		/* the wider axis first: turn the frame a quarter */
		double t2 = ax;
		ax = ay, ay = t2;
		lobe_frame(m, x[2] + MB_PI / 2, f->lobe);
	}
	f->ax = fmin(ax, ALPHA_MAX);
	f->ay = fmin(ay, f->ax);
	/* the representative's own error, over every cell of the level */
	double fx2 = f->ax * f->ax + ob.c.fh / 6, fy2 = f->ay * f->ay + ob.c.fh / 6, num = 0,
	       den = 0;
	for (size_t j = 0; j < n; j++) {
		double d = t->lev[lev][j], e = d - ggx_d(f->lobe, fx2, fy2, dir + 3 * j);
		num += e * e, den += d * d;
	}
	f->err = den > 0 ? num / den : 0;
	free(idx);
	if (dir != dir0)
		free(dir);
	free(dir0);
}

struct build {
	const struct mb_reps *reps;
	struct mb_fit_table *t;
};

static void *
build_scratch(void *ctx)
{
	(void)ctx;
	return mb_calloc(1, sizeof(struct mb_brdf));
}

static void
build_free(void *s)
{
	mb_brdf_free(s);
	free(s);
}

static void
build_one(void *ctx, int i, void *scratch)
{
	struct build *bd = ctx;
	struct mb_brdf *b = scratch;
	mb_reps_get(bd->reps, (size_t)i, b);
	mb_fit_rep(b, &bd->t->rep[i]);
}

void
mb_fit_table_build(struct mb_fit_table *t, const struct mb_reps *reps, int threads)
{
	t->n = reps->n;
	t->rep = mb_calloc(t->n, sizeof *t->rep);
	struct build bd = { reps, t };
	struct mb_blocks blk = { .nblocks = (int)t->n,
		.run = build_one,
		.scratch_new = build_scratch,
		.scratch_free = build_free,
		.ctx = &bd };
	mb_run_blocks(&blk, threads);
}

void
mb_fit_table_free(struct mb_fit_table *t)
{
	free(t->rep);
	memset(t, 0, sizeof *t);
}

/* ---- one texel ---- */

/* slot s's lobe frame in sample coordinates: R L */
static void
slot_lobe(const double *R, const double L[9], double W[9])
{
	if (!R) {
		memcpy(W, L, 9 * sizeof *W);
		return;
	}
	for (int r = 0; r < 3; r++)
		for (int c = 0; c < 3; c++)
			W[3 * r + c] = R[3 * r] * L[c] + R[3 * r + 1] * L[3 + c] +
				R[3 * r + 2] * L[6 + c];
}

/*
 * The merged lobe against the mixture of the slots' lobes, in h-space: both
 * read at NPTS slopes, 0 to 3 of the merged widths in eight directions of the
 * merged frame, each weighted by its share of slope area, and each lobe
 * widened by the light cells of mb-eval's BRDF vector (BLUR sr in h-space,
 * as mb_ggx_vec does), so that a lobe sharper than the metric can see is
 * not fitted to a peak the metric never sees.
 */
#define NRHO 7
#define NANG 8
#define NPTS (1 + (NRHO - 1) * NANG)
#define BLUR (2 * MB_PI / (MB_BRDFVEC_NI * MB_BRDFVEC_NI) / 4)

struct mixture {
	double h[3 * NPTS], area[NPTS], d[NPTS], dd; /* dd: sum area d^2 */
	double N[3], u1[3], u2[3];
};

static void
mixture_sample(struct mixture *mx, const struct mb_fit_table *t, int k, const int *rep,
	const float *w, const double *frames, double esum, const double T[3], const double B[3],
	const double N[3], double ax, double ay)
{
	static const double rho[NRHO] = { 0.0, 0.4, 0.8, 1.2, 1.7, 2.3, 3.0 };
	int q = 0;
	for (int ir = 0; ir < NRHO; ir++) {
		double dr = ir == 0 ? rho[1] / 2
				    : (rho[ir < NRHO - 1 ? ir + 1 : ir] - rho[ir - 1]) / 2;
		double area = ir == 0 ? MB_PI * dr * dr : rho[ir] * dr * 2 * MB_PI / NANG;
		for (int ia = 0; ia < (ir == 0 ? 1 : NANG); ia++, q++) {
			double a = 2 * MB_PI * ia / NANG + (ir % 2) * MB_PI / NANG;
			double sx = ax * rho[ir] * cos(a), sy = ay * rho[ir] * sin(a),
			       *h = mx->h + 3 * q;
			for (int c = 0; c < 3; c++)
				h[c] = sx * T[c] + sy * B[c] + N[c];
			mb_normalize3(h);
			mx->area[q] = area * ax * ay;
		}
	}
	mx->dd = 0;
	for (q = 0; q < NPTS; q++) {
		double dm = 0;
		for (int s = 0; s < k; s++) {
			if (rep[s] < 0 || !(w[s] > 0))
				continue;
			const struct mb_fit_rep *f = &t->rep[rep[s]];
			if (f->energy <= 0)
				continue;
			double W[9];
			slot_lobe(frames ? frames + 9 * s : NULL, f->lobe, W);
			dm += w[s] * f->energy *
				ggx_d(W, f->ax * f->ax + BLUR / 6, f->ay * f->ay + BLUR / 6,
					mx->h + 3 * q);
		}
		mx->d[q] = dm / esum;
		mx->dd += mx->area[q] * mx->d[q] * mx->d[q];
	}
	memcpy(mx->N, N, sizeof mx->N);
	mb_plane_basis(N, mx->u1, mx->u2);
}

/* x = (ln ax, ln ay, phi from u1): widths and frame */
static void
merged_params(const struct mixture *mx, const double x[3], double F[9], double *ax, double *ay)
{
	*ax = fmin(fmax(exp(x[0]), MB_GGX_ALPHA_MIN), ALPHA_MAX);
	*ay = fmin(fmax(exp(x[1]), MB_GGX_ALPHA_MIN), ALPHA_MAX);
	double c = cos(x[2]), s = sin(x[2]);
	for (int r = 0; r < 3; r++) {
		F[3 * r] = c * mx->u1[r] + s * mx->u2[r];
		F[3 * r + 1] = -s * mx->u1[r] + c * mx->u2[r];
		F[3 * r + 2] = mx->N[r];
	}
}

static double
mixture_sse(const void *ctx, const double x[3])
{
	const struct mixture *mx = ctx;
	double F[9], ax, ay, s = 0;
	merged_params(mx, x, F, &ax, &ay);
	for (int q = 0; q < NPTS; q++) {
		double e = mx->d[q] -
			ggx_d(F, ax * ax + BLUR / 6, ay * ay + BLUR / 6, mx->h + 3 * q);
		s += mx->area[q] * e * e;
	}
	return s;
}

void
mb_fit_texel(const struct mb_fit_table *t, int k, const int *rep, const float *w,
	const double *frames, const double *normal0, struct mb_ggx *g)
{
	double base[3] = { 0, 0, 0 }, spec[3] = { 0, 0, 0 }, f0[3] = { 0, 0, 0 },
	       tint[3] = { 0, 0, 0 }, m[3] = { 0, 0, 0 }, esum = 0, emetal = 0, ndiel = 0,
	       errsum = 0;
	for (int s = 0; s < k; s++) {
		if (rep[s] < 0 || !(w[s] > 0))
			continue;
		const struct mb_fit_rep *f = &t->rep[rep[s]];
		double W[9], e = w[s] * f->energy;
		for (int c = 0; c < 3; c++) {
			double sc = w[s] * f->spec[c];
			base[c] += w[s] * MB_PI * f->rho[c];
			spec[c] += sc;
			f0[c] += sc * f->f0[c];
			tint[c] += sc * f->tint[c];
		}
		if (e <= 0)
			continue;
		slot_lobe(frames ? frames + 9 * s : NULL, f->lobe, W);
		for (int c = 0; c < 3; c++)
			m[c] += e * W[3 * c + 2];
		esum += e;
		errsum += e * f->err;
		if (f->n_diel > 0)
			ndiel += e * f->n_diel;
		else
			emetal += e;
	}
	memset(g, 0, sizeof *g);
	for (int c = 0; c < 3; c++) {
		g->base[c] = (float)fmin(base[c], 1);
		g->spec[c] = (float)fmin(spec[c], 1);
	}
	double N[3], T[3], B[3];
	if (esum > 0 && mb_dot3(m, m) > 0) {
		memcpy(N, m, sizeof N);
	} else if (normal0) {
		memcpy(N, normal0, sizeof N);
	} else {
		N[0] = N[1] = 0, N[2] = 1;
	}
	mb_normalize3(N);
	if (!(N[2] > 1e-3)) {
		/* a lobe axis at the horizon: keep the sample's normal */
		N[0] = N[1] = 0, N[2] = 1;
	}
	double u1[3], u2[3];
	mb_plane_basis(N, u1, u2);
	double a11 = 0, a12 = 0, a22 = 0;
	for (int s = 0; s < k && esum > 0; s++) {
		if (rep[s] < 0 || !(w[s] > 0))
			continue;
		const struct mb_fit_rep *f = &t->rep[rep[s]];
		double e = w[s] * f->energy, W[9];
		if (e <= 0)
			continue;
		slot_lobe(frames ? frames + 9 * s : NULL, f->lobe, W);
		double ts[3] = { W[0], W[3], W[6] }, bs[3] = { W[1], W[4], W[7] },
		       ms[3] = { W[2], W[5], W[8] };
		double t1 = mb_dot3(ts, u1), t2 = mb_dot3(ts, u2), b1 = mb_dot3(bs, u1),
		       b2 = mb_dot3(bs, u2);
		double x2 = f->ax * f->ax, y2 = f->ay * f->ay;
		double z = fmax(mb_dot3(ms, N), 0.05), d1 = mb_dot3(ms, u1) / z,
		       d2 = mb_dot3(ms, u2) / z;
		a11 += e * (x2 * t1 * t1 + y2 * b1 * b1 + 2 * d1 * d1);
		a12 += e * (x2 * t1 * t2 + y2 * b1 * b2 + 2 * d1 * d2);
		a22 += e * (x2 * t2 * t2 + y2 * b2 * b2 + 2 * d2 * d2);
	}
	double ax = 1, ay = 1, phi = 0;
	if (esum > 0) {
		a11 /= esum, a12 /= esum, a22 /= esum;
		double tr = a11 + a22, det = a11 * a22 - a12 * a12;
		double disc = sqrt(fmax(tr * tr / 4 - det, 0));
		ax = sqrt(fmax(tr / 2 + disc, 0));
		ay = sqrt(fmax(tr / 2 - disc, 0));
		phi = 0.5 * atan2(2 * a12, a11 - a22);
		ax = fmin(fmax(ax, MB_GGX_ALPHA_MIN), ALPHA_MAX);
		ay = fmin(fmax(ay, MB_GGX_ALPHA_MIN), ax);
	}
	double errmix = 0;
	if (esum > 0) {
		/* the merged lobe's error against the mixture (a least-squares
		 * lobe on these samples instead of the moments' was tried: the BRDF
		 * vector's error against the truth grew, 0.0088 to 0.0149 within
		 * 70 degrees on the default material) */
		struct mixture mx;
		double T0[3], B0[3];
		for (int c = 0; c < 3; c++) {
			T0[c] = cos(phi) * u1[c] + sin(phi) * u2[c];
			B0[c] = -sin(phi) * u1[c] + cos(phi) * u2[c];
		}
		mixture_sample(&mx, t, k, rep, w, frames, esum, T0, B0, N, ax, ay);
		errmix = mx.dd > 0 ? mixture_sse(&mx, (double[3]){ log(ax), log(ay), phi }) / mx.dd
				   : 0;
	}
	/* an isotropic lobe has no direction: the plane's first axis, so that
	 * a table of it lines up with the Shirley-Chiu grid as its source did
	 * (a narrow lobe's BRDF vector changes by 1% when turned: mb-brdf.h) */
	if (ax - ay <= 1e-3 * ax)
		phi = 0;
	for (int c = 0; c < 3; c++)
		T[c] = cos(phi) * u1[c] + sin(phi) * u2[c];
	if (T[0] < 0 || (T[0] == 0 && T[1] < 0))
		for (int c = 0; c < 3; c++)
			T[c] = -T[c];
	mb_cross3(N, T, B);
	for (int c = 0; c < 3; c++) {
		g->normal[c] = (float)N[c];
		g->tangent[c] = (float)T[c];
	}
	g->alpha[0] = (float)ax;
	g->alpha[1] = (float)ay;
	g->metallic = esum > 0 ? (float)(emetal / esum) : 0;
	/* the Fresnel: a dielectric's mean index, or per channel the complex
	 * index of the mean normal reflectance and edge tint */
	if (esum > 0 && emetal == 0) {
		for (int c = 0; c < 3; c++)
			g->ior[c] = (float)(ndiel / esum);
	} else if (esum > 0) {
		for (int c = 0; c < 3; c++) {
			double r = spec[c] > 0 ? f0[c] / spec[c] : 0.04,
			       e = spec[c] > 0 ? tint[c] / spec[c] : 0, n, kk;
			mb_fresnel_from_tint(
				fmin(fmax(r, 1e-4), 0.9999), fmin(fmax(e, 0), 0.9999), &n, &kk);
			g->ior[c] = (float)fmin(fmax(n, 1e-3), MB_IOR_MAX);
			g->kappa[c] = (float)fmin(kk, MB_KAPPA_MAX);
		}
	} else {
		for (int c = 0; c < 3; c++)
			g->ior[c] = 1.5f;
	}
	g->err = esum > 0 ? (float)(errsum / esum + errmix) : 0;
}
