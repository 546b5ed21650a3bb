/*
 * lightset.c - one view, fixed lights, many frames (mb-brdf.h,
 * mb_lightset_*): mb_brdf_eval_lights split by what each piece of work
 * depends on, with the per-frame loop on SIMD lanes.  The inner loop of
 * mb-proj; its own file because its vector types, caches and CPU dispatch
 * concern nothing else in the model.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"
#include "brdf/brdf-internal.h"

/* ---- one view, fixed lights, many frames ---- */

/*
 * The per-frame loop runs on LANES lights at a time in GCC vector types (the
 * compiler maps them onto whatever SIMD registers the target has, or splits
 * them): the same IEEE operations lane by lane, so the values do not depend
 * on the instruction set.  The table reads are per lane.
 */
#define LANES 4
#define CHUNK 128 /* a multiple of LANES */
/* A 32-byte vector returned by value changes the ABI without AVX: these
 * helpers are static and inlined, there is no ABI to keep.  (They take
 * vectors by pointer or as macros: GCC's note on passing them by value
 * ignores the pragma.) */
#pragma GCC diagnostic ignored "-Wpsabi"
typedef double vd __attribute__((vector_size(8 * LANES)));
typedef long long vl __attribute__((vector_size(8 * LANES)));
typedef float vf __attribute__((vector_size(4 * LANES)));
typedef int vi __attribute__((vector_size(4 * LANES)));

#define SPLAT(x) ((vd){ (x), (x), (x), (x) })

#if defined(__x86_64__) && defined(__GNUC__)
#define LIGHTSET_AVX2 1
#else
#define LIGHTSET_AVX2 0
#endif

static inline __attribute__((always_inline)) vd
vload(const double *p)
{
	vd v;
	memcpy(&v, p, sizeof v);
	return v;
}

/* m ? a : b, lane by lane (m all ones or all zeros); the larger of a, b */
#define VSEL(m, a, b) ((vd)(((vl)(a) & (m)) | ((vl)(b) & ~(m))))
#define VMAX(a, b) VSEL((a) > (b), (a), (b))
#define VSTORE(p, v)                         \
	do {                                 \
		vd v_ = (v);                 \
		memcpy((p), &v_, sizeof v_); \
	} while (0)

static inline __attribute__((always_inline)) vi
isel(vi m, vi a, vi b)
{
	return (a & m) | (b & ~m);
}

void
mb_lightset_init(
	struct mb_lightset *s, const double o[3], size_t n, const double *dirs, double footprint)
{
	size_t np = (n + LANES - 1) / LANES * LANES + LANES;

	memset(s, 0, sizeof *s);
	s->n = n;
	memcpy(s->o, o, sizeof s->o);
	s->footprint = footprint;
	s->dirs = mb_mallocarray(3 * n + 1, sizeof(double));
	memcpy(s->dirs, dirs, 3 * n * sizeof(double));
	s->half = mb_mallocarray(3 * n + 1, sizeof(double));
	s->oh = mb_mallocarray(n + 1, sizeof(double));
	s->lev0 = mb_mallocarray(n + 1, sizeof(int));
	s->levf = mb_mallocarray(n + 1, sizeof(double));
	s->fresnel = mb_mallocarray(3 * n + 1, sizeof(double));
	s->act = mb_mallocarray(4 * np, sizeof(int));
	s->ql0 = s->act + np;
	s->ql1 = s->ql0 + np;
	s->idle = s->ql1 + np;
	s->np = np;
	s->zi = mb_mallocarray(9 * np, sizeof(double));
	s->ri = s->zi + np;
	s->si = s->ri + np;
	s->rh = s->si + np;
	s->sh = s->rh + np;
	s->qlf = s->sh + np;
	s->qfr = s->qlf + np;
#if LIGHTSET_AVX2
	s->simd = __builtin_cpu_supports("avx2");
#endif
	s->lane_off = mb_mallocarray(9 * CHUNK, sizeof(int));
	s->lane_w = mb_mallocarray(6 * CHUNK + np, sizeof(double));
	for (size_t k = 0; k < n; k++) {
		const double *i = dirs + 3 * k;
		double *h = s->half + 3 * k;
		double len, oh;
		for (int c = 0; c < 3; c++)
			h[c] = o[c] + i[c];
		len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
		oh = 0;
		if (len >= 1e-12) {
			h[0] /= len;
			h[1] /= len;
			h[2] /= len;
			oh = o[0] * h[0] + o[1] * h[1] + o[2] * h[2];
		}
		s->oh[k] = oh > 0 ? oh : 0;
	}
}

void
mb_lightset_free(struct mb_lightset *s)
{
	mb_free_all(10, s->dirs, s->half, s->oh, s->lev0, s->levf, s->fresnel, s->act, s->zi,
		s->lane_off, s->lane_w);
	memset(s, 0, sizeof *s);
}

/* mb_brdf_specular's pyramid level, footprint / (4 o.h) read as
 * mb_ndf_eval does, for every light */
static void
lightset_levels(struct mb_lightset *s, const struct mb_ndf *t)
{
	for (size_t k = 0; k < s->n; k++) {
		double fp = s->footprint > 0 && s->oh[k] > 0 ? s->footprint / (4 * s->oh[k]) : 0,
		       lev = 0;
		int l0 = 0;
		if (fp > 0 && t->nlev > 1)
			lev = log2(t->res * sqrt(fp / (2 * MB_PI)));
		if (!(lev > 0) || t->nlev == 1)
			lev = 0;
		else if (lev >= t->nlev - 1) {
			l0 = t->nlev - 1;
			lev = 0;
		} else {
			l0 = (int)lev;
			lev -= l0;
		}
		s->lev0[k] = l0;
		s->levf[k] = lev;
	}
	s->lev_res = t->res;
	s->lev_nlev = t->nlev;
}

/* azimuth of (x, y) in eighths of a turn, in [-1, 7) */
static inline double
eighths(double x, double y)
{
	double a = atan2(y, x) * (4 / MB_PI);
	return a < -1 ? a + 8 : a;
}

/*
 * The normal's part: n is R's third column as stored (so n.i is exactly
 * mb_frame_to_local's height); t0, b0 the basis the azimuths are measured
 * from.  The lanes past the last light are harmless fillers.
 */
static void
lightset_normal(struct mb_lightset *s, const double n[3], const double t0[3], const double b0[3])
{
	size_t m = 0;

	s->nidle = 0;
	for (size_t k = 0; k < s->n; k++) {
		const double *i = s->dirs + 3 * k, *h = s->half + 3 * k;
		double z = n[0] * i[0] + n[1] * i[1] + n[2] * i[2], zh;
		if (!(z > 0)) {
			s->idle[s->nidle++] = (int)k;
			continue;
		}
		s->act[m] = (int)k;
		s->zi[m] = z;
		s->ri[m] = sqrt(1 - (z > 1 ? 1 : z));
		s->si[m] = eighths(t0[0] * i[0] + t0[1] * i[1] + t0[2] * i[2],
			b0[0] * i[0] + b0[1] * i[1] + b0[2] * i[2]);
		/* h in the frame, normalised as mb_brdf_specular's is (a frame
		 * is a rotation only to mb_frame_check's tolerance) */
		double hx = t0[0] * h[0] + t0[1] * h[1] + t0[2] * h[2];
		double hy = b0[0] * h[0] + b0[1] * h[1] + b0[2] * h[2];
		zh = n[0] * h[0] + n[1] * h[1] + n[2] * h[2];
		zh /= sqrt(hx * hx + hy * hy + zh * zh);
		s->rh[m] = -1;
		s->sh[m] = 0;
		if (s->oh[k] > 0 && zh > 0) {
			s->rh[m] = sqrt(1 - (zh > 1 ? 1 : zh));
			s->sh[m] = eighths(hx, hy);
		}
		m++;
	}
	s->nact = m;
	for (; m % LANES; m++) {
		s->act[m] = -1;
		s->zi[m] = 1;
		s->ri[m] = s->si[m] = s->sh[m] = 0;
		s->rh[m] = -1;
	}
	memcpy(s->normal, n, sizeof s->normal);
	memcpy(s->t0, t0, sizeof s->t0);
	memcpy(s->b0, b0, sizeof s->b0);
	s->have_lanes = 0;
}

/* each active light's level and Fresnel term, next to its geometry */
static void
lightset_lanes(struct mb_lightset *s)
{
	size_t m;

	for (m = 0; m < s->nact; m++) {
		int k = s->act[m];
		s->ql0[m] = s->lev0[k];
		s->ql1[m] = s->levf[k] > 0 ? s->lev0[k] + 1 : s->lev0[k];
		s->qlf[m] = s->levf[k];
		for (int c = 0; c < 3; c++)
			s->qfr[c * s->np + m] = s->fresnel[c * s->n + k];
	}
	for (; m % LANES; m++) {
		s->ql0[m] = s->ql1[m] = 0;
		s->qlf[m] = 0;
		for (int c = 0; c < 3; c++)
			s->qfr[c * s->np + m] = 0;
	}
	s->have_lanes = 1;
}

/* mb_sc_from_polar on lanes: radii r (negative: 0), azimuths s[] turned
 * back by p eighths (s in [-1, 7), p in [-4, 4]) */
static inline __attribute__((always_inline)) void
vpolar(const double *rr, const double *ss, double p, vd *u, vd *v)
{
	vd r = vload(rr), s = vload(ss) - p, a, b;
	vl m1, m3, m5;

	r = VMAX(r, SPLAT(0));
	s = VSEL(s < -1, s + 8, VSEL(s >= 7, s - 8, s));
	m1 = s >= 1;
	m3 = s >= 3;
	m5 = s >= 5;
	a = VSEL(m5, r * (s - 6), VSEL(m3, -r, VSEL(m1, r * (2 - s), r)));
	b = VSEL(m5, -r, VSEL(m3, r * (4 - s), VSEL(m1, r, r * s)));
	a = (a + 1) * 0.5;
	b = (b + 1) * 0.5;
	*u = VSEL(a < 0, SPLAT(0), VSEL(a > 1, SPLAT(1), a));
	*v = VSEL(b < 0, SPLAT(0), VSEL(b > 1, SPLAT(1), b));
}

static inline __attribute__((always_inline)) void
istore(int *p, vi v)
{
	memcpy(p, &v, sizeof v);
}

/* the lanes' cell of area_lookup: offset of the lower corner, fractions */
static inline __attribute__((always_inline)) void
varea_cell(int n, const vd *u, const vd *v, int *off, double *wx, double *wy)
{
	vd x = *u * n, y = *v * n;
	vi i0 = __builtin_convertvector(x, vi), j0 = __builtin_convertvector(y, vi);

	i0 = isel(i0 > n - 1, i0 - i0 + (n - 1), i0);
	j0 = isel(j0 > n - 1, j0 - j0 + (n - 1), j0);
	VSTORE(wx, x - __builtin_convertvector(i0, vd));
	VSTORE(wy, y - __builtin_convertvector(j0, vd));
	istore(off, j0 * (n + 1) + i0);
}

/* the lanes' cells of mb_ndf_lookup, each at a level of resolution n:
 * the offsets of the four corners and the fractions (u, v in [0,1]) */
static inline __attribute__((always_inline)) void
vndf_cell(vi n, const vd *u, const vd *v, int *o00, int *o01, int *o10, int *o11, double *wx,
	double *wy)
{
	vd nd = __builtin_convertvector(n, vd), x = *u * nd - 0.5, y = *v * nd - 0.5, fx, fy;
	vi i0 = __builtin_convertvector(x + 1, vi) - 1, j0 = __builtin_convertvector(y + 1, vi) - 1;
	vi i1, j1;

	fx = x - __builtin_convertvector(i0, vd);
	fy = y - __builtin_convertvector(j0, vd);
	/* the outer half cell repeats the border */
	fx = VSEL(__builtin_convertvector(i0 < 0, vl), SPLAT(0), fx);
	fy = VSEL(__builtin_convertvector(j0 < 0, vl), SPLAT(0), fy);
	i0 &= ~(i0 < 0);
	j0 &= ~(j0 < 0);
	i1 = isel(i0 + 1 < n, i0 + 1, i0);
	j1 = isel(j0 + 1 < n, j0 + 1, j0);
	VSTORE(wx, fx);
	VSTORE(wy, fy);
	istore(o00, j0 * n + i0);
	istore(o01, j0 * n + i1);
	istore(o10, j1 * n + i0);
	istore(o11, j1 * n + i1);
}

/* bilinear from four corners' floats, fractions at wx[], wy[] */
static inline __attribute__((always_inline)) vd
vlerp(vf f00, vf f01, vf f10, vf f11, const double *wx, const double *wy)
{
	vd fx = vload(wx), fy = vload(wy);

	return (1 - fy) *
		((1 - fx) * __builtin_convertvector(f00, vd) +
			fx * __builtin_convertvector(f01, vd)) +
		fy *
		((1 - fx) * __builtin_convertvector(f10, vd) +
			fx * __builtin_convertvector(f11, vd));
}

/*
 * The frame's values, in passes over the lights, each with a short chain of
 * dependent operations per lane, so that consecutive lanes overlap: for a
 * chunk of lights, the cells and fractions of every lookup (kept in the L1
 * cache until) the lookups and the specular term; then the values.
 * p: the frame's turn (eighths), pao: pi ao.
 */
static inline __attribute__((always_inline)) void
lanes(struct mb_lightset *s, const struct mb_brdf *b, double p, double pao, float *out,
	size_t stride)
{
	const struct mb_ndf *t = &b->ndf;
	const float *a = b->area;
	int ka = b->area_res + 1;
	/* per chunk: area cell; the four corners at both NDF levels */
	int *oa = s->lane_off, *o0 = oa + CHUNK, *o1 = o0 + 4 * CHUNK;
	/* fractions x, y of the area and both levels; the specular terms */
	double *wa = s->lane_w, *w0 = wa + 2 * CHUNK, *w1 = w0 + 2 * CHUNK, *sp = w1 + 2 * CHUNK;

	for (size_t q0 = 0; q0 < s->nact; q0 += CHUNK) {
		size_t m = s->nact - q0 < CHUNK ? s->nact - q0 : CHUNK;
		for (size_t e = 0; e < m; e += LANES) {
			size_t q = q0 + e;
			const int *l0 = s->ql0 + q, *l1 = s->ql1 + q;
			vi n0 = { t->lres[l0[0]], t->lres[l0[1]], t->lres[l0[2]], t->lres[l0[3]] };
			vi n1 = { t->lres[l1[0]], t->lres[l1[1]], t->lres[l1[2]], t->lres[l1[3]] };
			vd u, v;
			vpolar(s->ri + q, s->si + q, p, &u, &v);
			varea_cell(b->area_res, &u, &v, oa + e, wa + e, wa + CHUNK + e);
			vpolar(s->rh + q, s->sh + q, p, &u, &v);
			vndf_cell(n0, &u, &v, o0 + e, o0 + CHUNK + e, o0 + 2 * CHUNK + e,
				o0 + 3 * CHUNK + e, w0 + e, w0 + CHUNK + e);
			vndf_cell(n1, &u, &v, o1 + e, o1 + CHUNK + e, o1 + 2 * CHUNK + e,
				o1 + 3 * CHUNK + e, w1 + e, w1 + CHUNK + e);
		}
		for (size_t e = 0; e < m; e += LANES) {
			size_t q = q0 + e;
			const int *c = oa + e, *c00 = o0 + e, *c01 = c00 + CHUNK,
				  *c10 = c01 + CHUNK;
			const int *c11 = c10 + CHUNK, *e00 = o1 + e, *e01 = e00 + CHUNK,
				  *e10 = e01 + CHUNK;
			const int *e11 = e10 + CHUNK;
			const float *d0[LANES], *d1[LANES];
			vd ai, d, f = vload(s->qlf + q);
			for (int l = 0; l < LANES; l++) {
				d0[l] = t->lev[s->ql0[q + l]];
				d1[l] = t->lev[s->ql1[q + l]];
			}
			ai = vlerp((vf){ a[c[0]], a[c[1]], a[c[2]], a[c[3]] },
				(vf){ a[c[0] + 1], a[c[1] + 1], a[c[2] + 1], a[c[3] + 1] },
				(vf){ a[c[0] + ka], a[c[1] + ka], a[c[2] + ka], a[c[3] + ka] },
				(vf){ a[c[0] + ka + 1], a[c[1] + ka + 1], a[c[2] + ka + 1],
					a[c[3] + ka + 1] },
				wa + e, wa + CHUNK + e);
			ai = VMAX(ai, vload(s->zi + q));
			d = vlerp(
				(vf){ d0[0][c00[0]], d0[1][c00[1]], d0[2][c00[2]], d0[3][c00[3]] },
				(vf){ d0[0][c01[0]], d0[1][c01[1]], d0[2][c01[2]], d0[3][c01[3]] },
				(vf){ d0[0][c10[0]], d0[1][c10[1]], d0[2][c10[2]], d0[3][c10[3]] },
				(vf){ d0[0][c11[0]], d0[1][c11[1]], d0[2][c11[2]], d0[3][c11[3]] },
				w0 + e, w0 + CHUNK + e);
			d = (1 - f) * d +
				f *
					vlerp((vf){ d1[0][e00[0]], d1[1][e00[1]], d1[2][e00[2]],
						      d1[3][e00[3]] },
						(vf){ d1[0][e01[0]], d1[1][e01[1]], d1[2][e01[2]],
							d1[3][e01[3]] },
						(vf){ d1[0][e10[0]], d1[1][e10[1]], d1[2][e10[2]],
							d1[3][e10[3]] },
						(vf){ d1[0][e11[0]], d1[1][e11[1]], d1[2][e11[2]],
							d1[3][e11[3]] },
						w1 + e, w1 + CHUNK + e);
			VSTORE(sp + q, VSEL(vload(s->rh + q) >= 0, d / (pao * ai), SPLAT(0)));
		}
	}
	for (int c = 0; c < 3; c++) {
		float *oc = out + (size_t)c * stride;
		double rho = b->rho_d[c], cs = b->c_s[c];
		const double *fr = s->qfr + c * s->np;
		for (size_t q = 0; q < s->nact; q++)
			oc[s->act[q]] = (float)(rho + cs * (sp[q] * fr[q]));
		for (size_t q = 0; q < s->nidle; q++)
			oc[s->idle[q]] = 0;
	}
}

/* the same code twice: for the target's baseline and, where the processor
 * has them, for 256-bit registers (same operations, same values) */
static void
lanes_generic(struct mb_lightset *s, const struct mb_brdf *b, double p, double pao, float *out,
	size_t stride)
{
	lanes(s, b, p, pao, out, stride);
}

#if LIGHTSET_AVX2
__attribute__((target("avx2"))) static void
lanes_simd(struct mb_lightset *s, const struct mb_brdf *b, double p, double pao, float *out,
	size_t stride)
{
	lanes(s, b, p, pao, out, stride);
}
#else
#define lanes_simd lanes_generic
#endif

void
mb_lightset_eval(
	struct mb_lightset *s, const struct mb_brdf *b, const double *R, float *out, size_t stride)
{
	static const double id[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	const struct mb_ndf *t = &b->ndf;
	double lo[3], ao, n[3], tg[3], bt[3], p = 0;
	int own = 0;

	mb_frame_to_local(R, s->o, lo);
	if (lo[2] <= 0) {
		for (int c = 0; c < 3; c++)
			memset(out + (size_t)c * stride, 0, s->n * sizeof(float));
		return;
	}
	ao = mb_brdf_projected(b, lo);
	if (!R)
		R = id;
	for (int r = 0; r < 3; r++) {
		tg[r] = R[3 * r];
		bt[r] = R[3 * r + 1];
		n[r] = R[3 * r + 2];
	}

	/* the frame as a turn by phi of the normal's basis, if it is one */
	if (!s->have_normal || memcmp(n, s->normal, sizeof n) != 0) {
		double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
		double u[3] = { n[0] / len, n[1] / len, n[2] / len }, m[9], t0[3], b0[3];
		mb_frame_min_rotation(m, u);
		for (int r = 0; r < 3; r++) {
			t0[r] = m[3 * r];
			b0[r] = m[3 * r + 1];
		}
		lightset_normal(s, n, t0, b0);
		s->have_normal = 1;
	}
	{
		double x = 0, y = 0, phi, c, sn, dev = 0;
		for (int r = 0; r < 3; r++) {
			x += tg[r] * s->t0[r];
			y += tg[r] * s->b0[r];
		}
		phi = atan2(y, x);
		c = cos(phi);
		sn = sin(phi);
		for (int r = 0; r < 3; r++) {
			dev = fmax(dev, fabs(tg[r] - (c * s->t0[r] + sn * s->b0[r])));
			dev = fmax(dev, fabs(bt[r] - (-sn * s->t0[r] + c * s->b0[r])));
		}
		if (dev <= MB_LIGHTSET_RIGID)
			p = phi * (4 / MB_PI);
		else
			own = 1;
	}
	if (own) {
		/* not a rigid turn: this frame's own axes, and the normal's
		 * cache is gone */
		lightset_normal(s, n, tg, bt);
		s->have_normal = 0;
	}

	if (s->lev_res != t->res || s->lev_nlev != t->nlev) {
		lightset_levels(s, t);
		s->have_lanes = 0;
	}
	if (!s->have_fresnel || memcmp(s->fresnel_ior, b->ior, sizeof b->ior) != 0 ||
		memcmp(s->fresnel_kappa, b->kappa, sizeof b->kappa) != 0) {
		for (size_t k = 0; k < s->n; k++) {
			double f[3];
			mb_brdf_fresnel(b, s->oh[k], f);
			for (int c = 0; c < 3; c++)
				s->fresnel[c * s->n + k] = f[c];
		}
		memcpy(s->fresnel_ior, b->ior, sizeof b->ior);
		memcpy(s->fresnel_kappa, b->kappa, sizeof b->kappa);
		s->have_fresnel = 1;
		s->have_lanes = 0;
	}
	if (!s->have_lanes)
		lightset_lanes(s);

	if (s->simd)
		lanes_simd(s, b, p, MB_PI * ao, out, stride);
	else
		lanes_generic(s, b, p, MB_PI * ao, out, stride);
}
