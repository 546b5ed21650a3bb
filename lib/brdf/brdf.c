/*
 * brdf.c - the representative BRDF (mb-brdf.h): shadowing from the tabulated
 * NDF, Fresnel, frames, evaluation, and the representative record.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"


void
mb_brdf_init(struct mb_brdf *b, int ndf_res)
{
	memset(b, 0, sizeof *b);
	for (int c = 0; c < 3; c++)
		b->c_s[c] = 1;
	b->eta = 1.5f;
	mb_ndf_init(&b->ndf, ndf_res);
}

void
mb_brdf_free(struct mb_brdf *b)
{
	mb_ndf_free(&b->ndf);
	free(b->area);
	memset(b, 0, sizeof *b);
}

/*
 * A(k) = integral (k.h)+ D(h) dw_h at the (K+1)^2 nodes.  The cells of level
 * 0 are gathered into blocks of about R/32 cells a side, each keeping its
 * mass and first moment m_b = sum D_c h_c 2pi/R^2; then A(k) = sum (k.m_b)+,
 * exact wherever a block lies on one side of k's horizon (the clamp matters
 * only there), and at most 65^2 x 32^2 products instead of 65^2 x R^2.
 *
 * The blocks are grouped 4 x 4 into groups that each know a cone holding
 * the directions of all their cells with mass (axis: the direction at the
 * group's centre; cosine: the least axis.h).  A moment is a positive
 * combination of its cells' directions, so it lies in its group's cone, and
 * a group whose cone is entirely above k's horizon adds k.M (M the sum of its
 * moments) and one entirely below adds nothing: only the groups the horizon
 * cuts are summed block by block.  The result is the same sum, up to the
 * order of the additions.
 */
#define GROUP 4

struct group {
	double axis[3], mindot, sinr; /* the cone */
	double m[3];                  /* its blocks' total moment */
	int first, count;             /* its blocks with mass in the moment list */
};

/* adds D_c w h_c of cell (i,j) to its block's moment and widens its group's
 * cone; blk[i] = i / bs, grp[i] = i / (bs GROUP) */
static inline void
add_cell(double *mom, struct group *gr, int g, int gg, const int *blk, const int *grp, int i, int j,
	double dw, const double h[3])
{
	double *m = mom + 3 * ((size_t)blk[j] * g + blk[i]);
	struct group *q = gr + (size_t)grp[j] * gg + grp[i];
	double c = q->axis[0] * h[0] + q->axis[1] * h[1] + q->axis[2] * h[2];

	m[0] += dw * h[0];
	m[1] += dw * h[1];
	m[2] += dw * h[2];
	if (c < q->mindot)
		q->mindot = c;
}

static void
area_table(struct mb_brdf *b)
{
	const struct mb_ndf *t = &b->ndf;
	int n = t->res, bs = (n + 31) / 32, g = (n + bs - 1) / bs, k = MB_AREA_RES;
	int gg = (g + GROUP - 1) / GROUP, ngr = gg * gg;
	double *mom = mb_calloc((size_t)g * g * 3, sizeof(double));
	double *list = mb_mallocarray((size_t)g * g * 3, sizeof(double));
	double *row = mb_mallocarray((size_t)3 * n, sizeof(double));
	int *blk = mb_mallocarray((size_t)2 * n, sizeof(int)), *grp = blk + n;
	struct group *gr = mb_calloc((size_t)ngr, sizeof *gr);
	const float *d = t->lev[0];
	double w = 2 * MB_PI / ((double)n * n);
	int used = 0;

	for (int i = 0; i < n; i++) {
		blk[i] = i / bs;
		grp[i] = i / (bs * GROUP);
	}
	for (int q = 0; q < ngr; q++) {
		/* the group's centre in the square; blocks past the table's edge
		 * hold no cells */
		double span = (double)GROUP * bs / n;
		mb_sc_to_dir(fmin(1, ((q % gg) + 0.5) * span), fmin(1, ((q / gg) + 0.5) * span),
			gr[q].axis);
		gr[q].mindot = 2;
	}
	/* moments from the cell centres, in the wedge-row order of
	 * mb_sc_wedge_row: rows for the top and bottom wedges, the transposed
	 * rows for the side wedges */
	for (int pass = 0; pass < 2; pass++)
		for (int j = 0; j < n; j++) {
			int i0, i1;
			mb_sc_wedge_row(n, j, &i0, &i1, row);
			for (int i = i0; i < i1; i++) {
				const double *p = row + 3 * (i - i0);
				if (pass == 0) {
					double dv = d[(size_t)j * n + i];
					if (dv != 0)
						add_cell(mom, gr, g, gg, blk, grp, i, j, dv * w, p);
				} else if (i != i0 && i != i1 - 1) {
					double dv = d[(size_t)i * n + j],
					       h[3] = { p[1], p[0], p[2] };
					if (dv != 0)
						add_cell(mom, gr, g, gg, blk, grp, j, i, dv * w, h);
				}
			}
		}
	/* keep only the blocks with mass (narrow lobes touch a handful), listed
	 * group by group */
	for (int q = 0; q < ngr; q++) {
		int gi = q % gg, gj = q / gg;
		gr[q].first = used;
		for (int bj = gj * GROUP; bj < g && bj < (gj + 1) * GROUP; bj++)
			for (int bi = gi * GROUP; bi < g && bi < (gi + 1) * GROUP; bi++) {
				const double *m = mom + 3 * ((size_t)bj * g + bi);
				if (m[0] == 0 && m[1] == 0 && m[2] == 0)
					continue;
				memcpy(list + 3 * used, m, 3 * sizeof(double));
				for (int c = 0; c < 3; c++)
					gr[q].m[c] += m[c];
				used++;
			}
		gr[q].count = used - gr[q].first;
		/* a cone of half-angle r with cos r = mindot: k.h > 0 for all of
		 * it iff k.axis > sin r (r < pi/2); a small margin for rounding */
		gr[q].sinr = gr[q].mindot > 0
			? sqrt(1 - fmin(1, gr[q].mindot * gr[q].mindot)) + 1e-9
			: 2;
	}
	free(b->area);
	b->area_res = k;
	b->area = mb_mallocarray((size_t)(k + 1) * (k + 1), sizeof(float));
	for (int j = 0; j <= k; j++)
		for (int i = 0; i <= k; i++) {
			double dir[3], a = 0, a2 = 0;
			mb_sc_to_dir((double)i / k, (double)j / k, dir);
			for (int q = 0; q < ngr; q++) {
				const struct group *p = gr + q;
				double c;
				if (p->count == 0)
					continue;
				c = dir[0] * p->axis[0] + dir[1] * p->axis[1] + dir[2] * p->axis[2];
				if (c >= p->sinr) {
					a += dir[0] * p->m[0] + dir[1] * p->m[1] + dir[2] * p->m[2];
				} else if (c > -p->sinr) {
					const double *m = list + 3 * p->first;
					/* 2 max(x, 0) = x + |x|, exactly and without a
					 * branch the horizon makes unpredictable */
					for (int e = 0; e < p->count; e++, m += 3) {
						double x = dir[0] * m[0] + dir[1] * m[1] +
							dir[2] * m[2];
						a2 += x + fabs(x);
					}
				}
			}
			b->area[(size_t)j * (k + 1) + i] = (float)(a + 0.5 * a2);
		}
	free(gr);
	free(blk);
	free(row);
	free(list);
	free(mom);
}

void
mb_brdf_prepare(struct mb_brdf *b)
{
	mb_ndf_pyramid(&b->ndf);
	area_table(b);
}

void
mb_brdf_analytic(struct mb_brdf *b, int ndf_res, const struct mb_ndf_param *p, const float rho_d[3],
	const float c_s[3], double eta)
{
	mb_brdf_init(b, ndf_res);
	for (int c = 0; c < 3; c++) {
		b->rho_d[c] = rho_d[c];
		b->c_s[c] = c_s[c];
	}
	b->eta = (float)eta;
	mb_ndf_tabulate(&b->ndf, p, 0);
	area_table(b);
}

/* bilinear between nodes; the table spans the square including its border */
static double
area_lookup(const struct mb_brdf *b, const double k[3])
{
	int n = b->area_res, i0, j0;
	double u, v, x, y;
	const float *a = b->area;

	mb_sc_from_dir(k, &u, &v);
	x = u * n;
	y = v * n;
	i0 = (int)x;
	j0 = (int)y;
	if (i0 > n - 1)
		i0 = n - 1;
	if (j0 > n - 1)
		j0 = n - 1;
	x -= i0;
	y -= j0;
	a += (size_t)j0 * (n + 1) + i0;
	return (1 - y) * ((1 - x) * a[0] + x * a[1]) + y * ((1 - x) * a[n + 1] + x * a[n + 2]);
}

double
mb_brdf_area(const struct mb_brdf *b, const double k[3])
{
	return k[2] > 0 ? area_lookup(b, k) : 0;
}

double
mb_brdf_shadow(const struct mb_brdf *b, const double k[3])
{
	if (k[2] <= 0)
		return 0;
	return k[2] / fmax(area_lookup(b, k), k[2]);
}

double
mb_fresnel(double eta, double c)
{
	double g2, g, a, q, den;

	if (eta <= 0)
		return 1;
	c = fabs(c);
	g2 = eta * eta - 1 + c * c;
	if (g2 <= 0)
		return 1; /* total internal reflection (eta < 1 only) */
	g = sqrt(g2);
	/* 0.5 a^2 (1 + q^2) with a = (g - c)/(g + c), q = num/den, in one
	 * division */
	a = (g - c) * (g - c);
	q = c * (g + c) - 1;
	den = c * (g - c) + 1;
	return 0.5 * a * (den * den + q * q) / ((g + c) * (g + c) * den * den);
}

double
mb_fresnel_schlick(double r0, double c)
{
	double m = 1 - c;
	return r0 + (1 - r0) * m * m * m * m * m;
}

/* ---- frames ---- */

/* the smallest rotation taking z to n (Rodrigues about z x n) */
static void
min_rotation(double m[9], const double n[3])
{
	double c = n[2], f;

	if (c < -1 + 1e-12) {
		static const double half[9] = { 1, 0, 0, 0, -1, 0, 0, 0, -1 };
		memcpy(m, half, sizeof half);
		return;
	}
	f = 1 / (1 + c);
	m[0] = 1 - n[0] * n[0] * f;
	m[1] = -n[0] * n[1] * f;
	m[2] = n[0];
	m[3] = -n[0] * n[1] * f;
	m[4] = 1 - n[1] * n[1] * f;
	m[5] = n[1];
	m[6] = -n[0];
	m[7] = -n[1];
	m[8] = c;
}

void
mb_frame_make(double R[9], const double n[3], double phi)
{
	double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
	double u[3] = { n[0] / len, n[1] / len, n[2] / len }, m[9];
	double c = cos(phi), s = sin(phi);

	min_rotation(m, u);
	/* R = M Rz(phi): columns (c m0 + s m1, -s m0 + c m1, m2) */
	for (int r = 0; r < 3; r++) {
		double m0 = m[3 * r], m1 = m[3 * r + 1];
		R[3 * r] = c * m0 + s * m1;
		R[3 * r + 1] = -s * m0 + c * m1;
		R[3 * r + 2] = m[3 * r + 2];
	}
}

void
mb_frame_normal(const double R[9], double n[3])
{
	for (int r = 0; r < 3; r++)
		n[r] = R[3 * r + 2];
}

void
mb_frame_tangent(const double R[9], double t[3])
{
	for (int r = 0; r < 3; r++)
		t[r] = R[3 * r];
}

double
mb_frame_phi(const double R[9])
{
	double n[3], m[9], x = 0, y = 0;

	mb_frame_normal(R, n);
	min_rotation(m, n);
	/* M^T t = Rz(phi) x = (cos phi, sin phi, 0) */
	for (int r = 0; r < 3; r++) {
		x += m[3 * r] * R[3 * r];
		y += m[3 * r + 1] * R[3 * r];
	}
	return atan2(y, x);
}

void
mb_frame_to_local(const double *R, const double w[3], double l[3])
{
	if (!R) {
		l[0] = w[0];
		l[1] = w[1];
		l[2] = w[2];
		return;
	}
	for (int c = 0; c < 3; c++)
		l[c] = R[c] * w[0] + R[3 + c] * w[1] + R[6 + c] * w[2];
}

/* ---- evaluation ---- */

double
mb_brdf_projected(const struct mb_brdf *b, const double k[3])
{
	return k[2] > 0 ? fmax(area_lookup(b, k), k[2]) : 0;
}

double
mb_brdf_specular(const struct mb_brdf *b, const double o[3], const double i[3], double ao,
	double ai, double footprint)
{
	double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] };
	double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]), oh, d;

	if (!(ao > 0) || !(ai > 0) || len < 1e-12)
		return 0;
	h[0] /= len;
	h[1] /= len;
	h[2] /= len;
	oh = o[0] * h[0] + o[1] * h[1] + o[2] * h[2];
	if (oh <= 0)
		return 0;
	d = mb_ndf_eval(&b->ndf, h, footprint > 0 ? footprint / (4 * oh) : 0);
	if (d == 0)
		return 0;
	return d * mb_fresnel(b->eta, oh) / (MB_PI * ao * ai);
}

void
mb_brdf_eval(const struct mb_brdf *b, const double *R, const double o[3], const double i[3],
	double footprint, double rgb[3])
{
	double lo[3], li[3], s;

	mb_frame_to_local(R, o, lo);
	mb_frame_to_local(R, i, li);
	if (lo[2] <= 0 || li[2] <= 0) {
		rgb[0] = rgb[1] = rgb[2] = 0;
		return;
	}
	s = mb_brdf_specular(
		b, lo, li, mb_brdf_projected(b, lo), mb_brdf_projected(b, li), footprint);
	for (int c = 0; c < 3; c++)
		rgb[c] = b->rho_d[c] + b->c_s[c] * s;
}

void
mb_brdf_eval_lights(const struct mb_brdf *b, const double *R, const double o[3], size_t n,
	const double *dirs, double footprint, float *rgb)
{
	double lo[3], ao;

	mb_frame_to_local(R, o, lo);
	if (lo[2] <= 0) {
		memset(rgb, 0, n * 3 * sizeof(float));
		return;
	}
	ao = mb_brdf_projected(b, lo);
	for (size_t k = 0; k < n; k++) {
		double li[3], s;
		mb_frame_to_local(R, dirs + 3 * k, li);
		if (li[2] <= 0) {
			rgb[3 * k] = rgb[3 * k + 1] = rgb[3 * k + 2] = 0;
			continue;
		}
		s = mb_brdf_specular(b, lo, li, ao, mb_brdf_projected(b, li), footprint);
		for (int c = 0; c < 3; c++)
			rgb[3 * k + c] = (float)(b->rho_d[c] + b->c_s[c] * s);
	}
}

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
	s->fresnel = mb_mallocarray(n + 1, sizeof(double));
	s->act = mb_mallocarray(4 * np, sizeof(int));
	s->ql0 = s->act + np;
	s->ql1 = s->ql0 + np;
	s->idle = s->ql1 + np;
	s->zi = mb_mallocarray(7 * np, sizeof(double));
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
	free(s->dirs);
	free(s->half);
	free(s->oh);
	free(s->lev0);
	free(s->levf);
	free(s->fresnel);
	free(s->act);
	free(s->zi);
	free(s->lane_off);
	free(s->lane_w);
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
		s->qfr[m] = s->fresnel[k];
	}
	for (; m % LANES; m++) {
		s->ql0[m] = s->ql1[m] = 0;
		s->qlf[m] = s->qfr[m] = 0;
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
			VSTORE(sp + q,
				VSEL(vload(s->rh + q) >= 0, d * vload(s->qfr + q) / (pao * ai),
					SPLAT(0)));
		}
	}
	for (int c = 0; c < 3; c++) {
		float *oc = out + (size_t)c * stride;
		double rho = b->rho_d[c], cs = b->c_s[c];
		for (size_t q = 0; q < s->nact; q++)
			oc[s->act[q]] = (float)(rho + cs * sp[q]);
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
		min_rotation(m, u);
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
	if (!s->have_fresnel || s->fresnel_eta != b->eta) {
		for (size_t k = 0; k < s->n; k++)
			s->fresnel[k] = mb_fresnel(b->eta, s->oh[k]);
		s->fresnel_eta = b->eta;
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

/* ---- records ---- */

void
mb_brdf_add_fields(struct mbs_header *h, int ndf_res)
{
	if (ndf_res < 1 || ndf_res > MB_NDF_RES_MAX)
		mb_die("NDF resolution %d outside [1, %d]", ndf_res, MB_NDF_RES_MAX);
	mbs_set(h, "NDF_RES", "%d", ndf_res);
	mbs_add_field(h, "rho_d", MBS_F32, 3);
	mbs_add_field(h, "c_s", MBS_F32, 3);
	mbs_add_field(h, "eta", MBS_F32, 1);
	mbs_add_field(h, "ndf", MBS_F32, (size_t)ndf_res * ndf_res);
}

void
mb_brdf_find_fields(struct mb_brdf_fields *f, const struct mbs_header *h, const char *src)
{
	f->ndf_res = (int)mbs_need_int(h, "NDF_RES", 1, MB_NDF_RES_MAX, src);
	f->rho_d = mbs_need_field(h, "rho_d", 3, src);
	f->c_s = mbs_need_field(h, "c_s", 3, src);
	f->eta = mbs_need_field(h, "eta", 1, src);
	f->ndf = mbs_need_field(h, "ndf", (size_t)f->ndf_res * f->ndf_res, src);
}

const char *
mb_brdf_get(struct mb_brdf *b, const struct mb_brdf_fields *f, const void *rec)
{
	float rho_d[3], c_s[3], eta;
	size_t n = (size_t)f->ndf_res * f->ndf_res;
	float *d;
	double mass;

	mbs_get_f32(f->rho_d, rec, rho_d);
	mbs_get_f32(f->c_s, rec, c_s);
	mbs_get_f32(f->eta, rec, &eta);
	for (int c = 0; c < 3; c++) {
		if (!isfinite(rho_d[c]) || rho_d[c] < 0)
			return "rho_d is negative or not finite";
		if (!isfinite(c_s[c]) || c_s[c] < 0)
			return "c_s is negative or not finite";
	}
	if (!(eta > 1 && eta <= 3))
		return "eta is outside (1, 3]";
	if (b->ndf.res != f->ndf_res || !b->ndf.lev[0]) {
		mb_brdf_free(b);
		mb_brdf_init(b, f->ndf_res);
	}
	d = b->ndf.lev[0];
	mbs_get_f32(f->ndf, rec, d);
	for (size_t k = 0; k < n; k++)
		if (!isfinite(d[k]) || d[k] < 0)
			return "ndf has a negative or non-finite element";
	mass = mb_ndf_mass(&b->ndf, 0);
	if (!(fabs(mass - 1) <= 0.01))
		return "ndf is not normalised (projected area off by more than 1%)";
	mb_ndf_normalize(&b->ndf);
	memcpy(b->rho_d, rho_d, sizeof rho_d);
	memcpy(b->c_s, c_s, sizeof c_s);
	b->eta = eta;
	mb_brdf_prepare(b);
	return NULL;
}

void
mb_brdf_put(const struct mb_brdf *b, const struct mb_brdf_fields *f, void *rec)
{
	if (b->ndf.res != f->ndf_res)
		mb_die("representative with %dx%d NDF in a stream of NDF_RES=%d", b->ndf.res,
			b->ndf.res, f->ndf_res);
	mbs_put_f32(f->rho_d, rec, b->rho_d);
	mbs_put_f32(f->c_s, rec, b->c_s);
	mbs_put_f32(f->eta, rec, &b->eta);
	mbs_put_f32(f->ndf, rec, b->ndf.lev[0]);
}
