/*
 * brdf.c - the representative BRDF's model (mb-brdf.h): its tabulated
 * shadowing A(k) from the NDF, and evaluation at one view and one or many
 * lights.  Fresnel, frames, light sets and records have files of their own.
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"

void
mb_brdf_init(struct mb_brdf *b, int ndf_res)
{
	memset(b, 0, sizeof *b);
	for (int c = 0; c < 3; c++)
		b->c_s[c] = 1;
	mb_brdf_set_eta(b, 1.5);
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

/*
 * The nodes' directions, the same for every table: worked out once per
 * process, node (i, j) at 3 (j (K+1) + i).
 */
#define NODES ((MB_AREA_RES + 1) * (MB_AREA_RES + 1))
static double node_dir[3 * NODES];
static pthread_once_t node_once = PTHREAD_ONCE_INIT;

static void
node_dirs(void)
{
	for (int j = 0; j <= MB_AREA_RES; j++)
		for (int i = 0; i <= MB_AREA_RES; i++)
			mb_sc_to_dir((double)i / MB_AREA_RES, (double)j / MB_AREA_RES,
				node_dir + 3 * ((size_t)j * (MB_AREA_RES + 1) + i));
}

/*
 * A(k) at LANES nodes at a time.  Each lane adds exactly the terms the
 * one-node loop would, in the same order (a group's moment to a, a cut
 * group's blocks' x + |x| to a2); a lane a term does not concern adds it
 * times 0, and 1 x v = v, 0 x v = +-0 and s + +-0 = s for every sum s but
 * -0 (neither sum is ever -0: both start at +0), so every node's value is
 * the same float as one node at a time.  (ISO C mode: no contraction into
 * fused multiply-adds.)
 */
#define LANES 8
typedef double vd __attribute__((vector_size(8 * LANES)));
typedef long long vl __attribute__((vector_size(8 * LANES)));
/* halves of a vd, and of a vl */
typedef double vh __attribute__((vector_size(4 * LANES)));
typedef long long vhl __attribute__((vector_size(4 * LANES)));
#define LOW(v) __builtin_shufflevector(v, v, 0, 1, 2, 3)
#define HIGH(v) __builtin_shufflevector(v, v, 4, 5, 6, 7)

/* the least and greatest lane, folded in the vector registers (a loop over
 * the lanes would take them out one by one) */
#define FOLD(v, a, b, c, d, e, f, g, h) __builtin_shufflevector(v, v, a, b, c, d, e, f, g, h)
#define LESS(x, y) ((vd)(((vl)(x) & ((x) < (y))) | ((vl)(y) & ~((x) < (y)))))
#define MORE(x, y) ((vd)(((vl)(x) & ((x) > (y))) | ((vl)(y) & ~((x) > (y)))))
static inline __attribute__((always_inline)) void
lanes_range(vd c, double *lo, double *hi)
{
	vd a = LESS(c, FOLD(c, 4, 5, 6, 7, 0, 1, 2, 3)), b = MORE(c, FOLD(c, 4, 5, 6, 7, 0, 1, 2, 3));
	a = LESS(a, FOLD(a, 2, 3, 0, 1, 6, 7, 4, 5));
	b = MORE(b, FOLD(b, 2, 3, 0, 1, 6, 7, 4, 5));
	a = LESS(a, FOLD(a, 1, 0, 3, 2, 5, 4, 7, 6));
	b = MORE(b, FOLD(b, 1, 0, 3, 2, 5, 4, 7, 6));
	*lo = a[0];
	*hi = b[0];
}

/* The loop over the nodes.  halves: a cut group's sums in two halves of
 * four lanes, not one vector of eight: GCC's AVX2 code kept an eight-lane
 * sum carried around the blocks' loop in memory (a store and reloads a
 * block, five times slower), while AVX-512 does best with the eight.
 * Each lane's additions are the same either way. */
static inline __attribute__((always_inline)) void
area_nodes_of(const struct group *gr, int ngr, const double *list, float *area, const int halves)
{
	const vd one = { 1, 1, 1, 1, 1, 1, 1, 1 };
	const vl sign = ~(vl){ 0 } << 63;
	const vhl signh = ~(vhl){ 0 } << 63;

	for (int n0 = 0; n0 < NODES; n0 += LANES) {
		vd x, y, z, a = { 0 }, a2 = { 0 };
		vh a2lo = { 0 }, a2hi = { 0 };
		int nl = NODES - n0 < LANES ? NODES - n0 : LANES;
		for (int l = 0; l < LANES; l++) {
			/* past the last node: lanes repeat it, and are not stored */
			const double *d = node_dir + 3 * (size_t)(n0 + (l < nl ? l : nl - 1));
			x[l] = d[0];
			y[l] = d[1];
			z[l] = d[2];
		}
		for (int q = 0; q < ngr; q++) {
			const struct group *p = gr + q;
			double cmin, cmax;
			vd c, hi, wf, wc;
			if (p->count == 0)
				continue;
			c = x * p->axis[0] + y * p->axis[1] + z * p->axis[2];
			lanes_range(c, &cmin, &cmax);
			if (cmax <= -p->sinr)
				continue; /* below every lane's horizon */
			hi = p->sinr - (vd){ 0 };
			wf = (vd)((vl)one & (c >= hi));
			if (cmax >= p->sinr)
				a += wf * (x * p->m[0] + y * p->m[1] + z * p->m[2]);
			if (cmin >= p->sinr)
				continue;
			const double *m = list + 3 * p->first;
			wc = (vd)((vl)one & (c > -hi)) - wf;
			if (halves) {
				vh xl = LOW(x), yl = LOW(y), zl = LOW(z), wl = LOW(wc);
				vh xh = HIGH(x), yh = HIGH(y), zh = HIGH(z), wh = HIGH(wc);
				for (int e = 0; e < p->count; e++, m += 3) {
					vh tl = xl * m[0] + yl * m[1] + zl * m[2];
					vh th = xh * m[0] + yh * m[1] + zh * m[2];
					a2lo += wl * (tl + (vh)((vhl)tl & ~signh));
					a2hi += wh * (th + (vh)((vhl)th & ~signh));
				}
			} else {
				for (int e = 0; e < p->count; e++, m += 3) {
					vd t = x * m[0] + y * m[1] + z * m[2];
					a2 += wc * (t + (vd)((vl)t & ~sign));
				}
			}
		}
		for (int l = 0; l < nl; l++) {
			double s2 = !halves ? a2[l] : l < LANES / 2 ? a2lo[l] : a2hi[l - LANES / 2];
			area[n0 + l] = (float)(a[l] + 0.5 * s2);
		}
	}
}

MB_CLONES static void
area_nodes_halves(const struct group *gr, int ngr, const double *list, float *area)
{
	area_nodes_of(gr, ngr, list, area, 1);
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(MB_ISA_AVX2)
#define AREA_WIDE
__attribute__((target("avx512f"))) static void
area_nodes_wide(const struct group *gr, int ngr, const double *list, float *area)
{
	area_nodes_of(gr, ngr, list, area, 0);
}
#endif

/* the kernel for this processor: the eight lanes where the wide kernels
 * run (mb_isa_wide, as mb-knn's and mb-lle's), the halves elsewhere; the
 * same floats either way (MB_CLONES: nothing fused) */
static void
area_nodes(const struct group *gr, int ngr, const double *list, float *area)
{
	pthread_once(&node_once, node_dirs);
#ifdef AREA_WIDE
	if (mb_isa_wide()) {
		area_nodes_wide(gr, ngr, list, area);
		return;
	}
#endif
	area_nodes_halves(gr, ngr, list, area);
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
			const double *r = mb_sc_wedge_row_kept(n, j, &i0, &i1, row);
			for (int i = i0; i < i1; i++) {
				const double *p = r + 3 * (i - i0);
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
	area_nodes(gr, ngr, list, b->area);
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
	mb_brdf_set_eta(b, eta);
	mb_ndf_tabulate(&b->ndf, p, 0);
	area_table(b);
}

/* bilinear between nodes at k's square coordinates (u, v); the table spans
 * the square including its border */
static double
area_at(const struct mb_brdf *b, double u, double v)
{
	int n = b->area_res, i0, j0;
	double x, y;
	const float *a = b->area;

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

static double
area_lookup(const struct mb_brdf *b, const double k[3])
{
	double u, v;

	mb_sc_from_dir(k, &u, &v);
	return area_at(b, u, v);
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

/* ---- evaluation ---- */

double
mb_brdf_projected(const struct mb_brdf *b, const double k[3])
{
	return k[2] > 0 ? fmax(area_lookup(b, k), k[2]) : 0;
}

double
mb_brdf_projected_sc(const struct mb_brdf *b, const double k[3], double u, double v)
{
	return k[2] > 0 ? fmax(area_at(b, u, v), k[2]) : 0;
}

void
mb_brdf_specular(const struct mb_brdf *b, const double o[3], const double i[3], double ao,
	double ai, double footprint, double s[3])
{
	double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] };
	double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]), oh, d, f[3];

	s[0] = s[1] = s[2] = 0;
	if (!(ao > 0) || !(ai > 0) || len < 1e-12)
		return;
	h[0] /= len;
	h[1] /= len;
	h[2] /= len;
	oh = o[0] * h[0] + o[1] * h[1] + o[2] * h[2];
	if (oh <= 0)
		return;
	d = mb_ndf_eval(&b->ndf, h, footprint > 0 ? footprint / (4 * oh) : 0);
	if (d == 0)
		return;
	/* in mb_lightset_eval's order, so that the two agree to the bit */
	d /= MB_PI * ao * ai;
	mb_brdf_fresnel(b, oh, f);
	for (int c = 0; c < 3; c++)
		s[c] = d * f[c];
}

void
mb_brdf_eval(const struct mb_brdf *b, const double *R, const double o[3], const double i[3],
	double footprint, double rgb[3])
{
	double lo[3], li[3], s[3];

	mb_frame_to_local(R, o, lo);
	mb_frame_to_local(R, i, li);
	if (lo[2] <= 0 || li[2] <= 0) {
		rgb[0] = rgb[1] = rgb[2] = 0;
		return;
	}
	mb_brdf_specular(
		b, lo, li, mb_brdf_projected(b, lo), mb_brdf_projected(b, li), footprint, s);
	for (int c = 0; c < 3; c++)
		rgb[c] = b->rho_d[c] + b->c_s[c] * s[c];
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
		double li[3], s[3];
		mb_frame_to_local(R, dirs + 3 * k, li);
		if (li[2] <= 0) {
			rgb[3 * k] = rgb[3 * k + 1] = rgb[3 * k + 2] = 0;
			continue;
		}
		mb_brdf_specular(b, lo, li, ao, mb_brdf_projected(b, li), footprint, s);
		for (int c = 0; c < 3; c++)
			rgb[3 * k + c] = (float)(b->rho_d[c] + b->c_s[c] * s[c]);
	}
}
