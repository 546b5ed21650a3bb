/*
 * lle.c - the weights that combine a texel's neighbouring uniform matching
 * vectors into its uniform key (§3.2 eq. 5-6, §3.3 eq. 11-12).
 *
 * With G the dim x n matrix of candidate vectors and x the key, eq. 6 asks
 * for G w = x with 1^T w = 1.  Eq. 11-12 are the closed form of
 * min ||x - G w||^2 subject to 1^T w = 1 when C = G^T G is invertible:
 * w = C^-1 (G^T x + lambda 1), lambda fixed by the constraint.  The paper
 * inverts C through its SVD with small singular values dropped and clamps
 * negative weights afterwards (MB_LLE_LLE).  Clamping after the fact leaves a
 * point that is neither the constrained optimum nor, in general, close to it;
 * MB_LLE_CONVEX solves the problem eq. 5 states - a convex combination - as
 * what it is, a least squares problem on the simplex (mb_nnls).  The two
 * global methods are the non-local baselines: the same solvers over every
 * representative at once.
 *
 * MB_LLE_SOFT (the default) relaxes the sum: non-negative least squares with
 * one extra row sqrt(s rho) (1^T w - 1), rho the mean squared candidate norm,
 * so a texel brighter or darker than its neighbours can be reached by scaling
 * them, but only at a price.  An optional locality penalty adds the rows
 * sqrt(l) d_p w_p (d_p the key's distance to candidate p), in the manner of
 * locality-constrained linear coding (Wang et al., CVPR 2010).  Both are
 * plain extra rows of the least squares problem, so mb_nnls solves them
 * unchanged.
 *
 * For these three the dim rows of G and x are first reduced to n + 1 when
 * dim is larger: with D the candidates less the key and R the upper Cholesky
 * factor of the (n+1) x (n+1) Gram matrix of [D x], G w - x = [D x] [w; s - 1]
 * (s = 1^T w), so ||G w - x|| = ||R [w; s - 1]|| for every w and the least
 * squares problem on the n + 1 rows R [I; 1^T] has the same solutions.  A key
 * of 600 elements (RGB, 200 keys) with 10 candidates then costs one Gram
 * matrix of differences (in double, see gram below) instead of 600-row
 * products at every step of the active set.  A
 * candidate the Gram matrix shows in the span of the earlier ones (pivot
 * below rounding) gets a zero row of R.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "boot/mb-knn.h"
#include "la/mb-la.h"
#include "core/mb-core.h"

static const char *const method_names[MB_LLE_NMETHODS] = {
	"lle",
	"convex",
	"nearest",
	"global",
	"nnls",
	"nonneg",
	"soft",
};

int
mb_lle_method_parse(const char *name)
{
	for (int i = 0; i < MB_LLE_NMETHODS; i++)
		if (strcmp(name, method_names[i]) == 0)
			return i;
	return -1;
}

const char *
mb_lle_method_name(enum mb_lle_method m)
{
	return (int)m >= 0 && m < MB_LLE_NMETHODS ? method_names[m] : "?";
}

/* the rows of reduce_rows' Gram matrix: n + 1 of them (candidates less the
 * key, then the key) rounded up to GRAM_TILE, each of dim doubles rounded up
 * to 8, zero-padded */
enum { GRAM_TILE = 4 };
static size_t
gram_stride(int dim)
{
	return ((size_t)dim + 7) / 8 * 8;
}
static size_t
gram_nrows(int n)
{
	return ((size_t)n + GRAM_TILE) / GRAM_TILE * GRAM_TILE;
}
static size_t
gram_rows_size(int dim, int n)
{
	return gram_nrows(n) * gram_stride(dim);
}

size_t
mb_lle_work_size(enum mb_lle_method m, int dim, int n)
{
	size_t d = (size_t)dim, nn = (size_t)n;
	switch (m) {
	case MB_LLE_LLE:
		/* G^T G, its pseudo-inverse, G^T x, C^-1 G^T x, row sums */
		return 2 * nn * nn + 3 * nn + mb_pinv_sym_work_size(n);
	case MB_LLE_CONVEX:
	case MB_LLE_NONNEG:
	case MB_LLE_SOFT:
		/* the data rows (dim, or n once reduced), n rows of the locality
		 * penalty and the soft row; then the reduction's copy and Gram */
		return (d + nn + 2) * nn + d + nn + 2 + mb_nnls_work_size(dim + n + 2, n) +
			gram_rows_size(dim, n) + nn + (nn + 1) * (nn + 1);
	case MB_LLE_GLOBAL:
	case MB_LLE_NNLS: return d + mb_nnls_work_size(dim, n);
	default: return 1;
	}
}

double *
mb_lle_global_matrix(int dim, int n, const float *const *cand)
{
	double *a = mb_mallocarray((size_t)dim * (size_t)n, sizeof *a);
	for (int p = 0; p < n; p++)
		for (int i = 0; i < dim; i++)
			a[(size_t)i * (size_t)n + (size_t)p] = cand[p][i];
	return a;
}

static double
dist2(const float *a, const float *b, int dim)
{
	double s = 0;
	for (int i = 0; i < dim; i++) {
		double d = (double)a[i] - (double)b[i];
		s += d * d;
	}
	return s;
}

double
mb_lle_dist2(const float *a, const float *b, int dim)
{
	return dist2(a, b, dim);
}

static void
nearest(int dim, int n, const float *key, const float *const *cand, double *w)
{
	int best = 0;
	double bd = INFINITY;
	for (int p = 0; p < n; p++) {
		double d = dist2(key, cand[p], dim);
		w[p] = 0;
		if (d < bd) { /* the first of equals: the nearer slot from mb-knn */
			bd = d;
			best = p;
		}
	}
	w[best] = 1;
}

/*
 * The Gram matrix of the rows a (nr of them, stride doubles each, multiples
 * of 4 and 8, zero-padded): c(i, j) = c[j * n1 + i] for i <= j < n1.  Tiles
 * of 4 x 4 rows keep 16 sums of 8 lanes in registers, so each element is
 * loaded once per tile rather than once per pair; with AVX-512 that is the
 * 16 of the 32 registers, and products and sums are fused where the
 * processor can.  So the sums' last bits depend on the processor (as mb-knn's
 * do), not on anything else.  The differences are exact in double (two
 * floats); the Gram matrix is factored, which squares its condition: float
 * sums (1e-6) were measured to spoil 64-neighbour weights, double ones agree
 * with the unreduced solve to 5e-6.
 */
typedef double v8d __attribute__((vector_size(64)));

/* the sum of one pair's 8 lanes, in the same order everywhere; _halves:
 * the lanes held as two halves of 4 */
static inline double
lanes_sum(v8d t)
{
	return ((t[0] + t[4]) + (t[1] + t[5])) + ((t[2] + t[6]) + (t[3] + t[7]));
}
typedef double v4d __attribute__((vector_size(32)));
static inline double
lanes_sum_halves(v4d lo, v4d hi)
{
	return ((lo[0] + hi[0]) + (lo[1] + hi[1])) + ((lo[2] + hi[2]) + (lo[3] + hi[3]));
}

/* gram_wide's sums in tiles of 2 x 2 rows, each pair's 8 lanes as two
 * halves of 4: eight registers of 4 doubles, which AVX2 has (GCC lowers an
 * 8-double type through memory there, and the 4 x 4 tile spilled at every
 * step: mb-lle 3.5x slower than with AVX-512 on the same texels).  Each
 * pair's lanes are summed as gram_wide sums them. */
MB_CLONES_FMA static void
gram_narrow(const double *a, size_t nr, size_t stride, size_t n1, double *c)
{
	for (size_t j0 = 0; j0 < nr; j0 += 2)
		for (size_t i0 = 0; i0 <= j0; i0 += 2) {
			const double *x0 = a + i0 * stride, *x1 = x0 + stride;
			const double *y0 = a + j0 * stride, *y1 = y0 + stride;
			/* sQR: row j0 + Q with row i0 + R, lanes 0-3 (l) and 4-7 (h) */
			v4d l00 = { 0 }, h00 = { 0 }, l01 = { 0 }, h01 = { 0 }, l10 = { 0 },
			    h10 = { 0 }, l11 = { 0 }, h11 = { 0 };
			for (size_t e = 0; e < stride; e += 8) {
				v4d a0l, a0h, a1l, a1h, b0l, b0h, b1l, b1h;
				memcpy(&a0l, x0 + e, sizeof a0l);
				memcpy(&a0h, x0 + e + 4, sizeof a0h);
				memcpy(&a1l, x1 + e, sizeof a1l);
				memcpy(&a1h, x1 + e + 4, sizeof a1h);
				memcpy(&b0l, y0 + e, sizeof b0l);
				memcpy(&b0h, y0 + e + 4, sizeof b0h);
				memcpy(&b1l, y1 + e, sizeof b1l);
				memcpy(&b1h, y1 + e + 4, sizeof b1h);
				l00 += a0l * b0l;
				h00 += a0h * b0h;
				l01 += a1l * b0l;
				h01 += a1h * b0h;
				l10 += a0l * b1l;
				h10 += a0h * b1h;
				l11 += a1l * b1l;
				h11 += a1h * b1h;
			}
			double sum[2][2] = { { lanes_sum_halves(l00, h00), lanes_sum_halves(l01, h01) },
				{ lanes_sum_halves(l10, h10), lanes_sum_halves(l11, h11) } };
			for (size_t q = 0; q < 2; q++)
				for (size_t r = 0; r < 2; r++) {
					size_t i = i0 + r, jj = j0 + q;
					if (i <= jj && jj < n1)
						c[jj * n1 + i] = sum[q][r];
				}
		}
}

MB_CLONES_FMA static void
gram_wide(const double *a, size_t nr, size_t stride, size_t n1, double *c)
{
	for (size_t j0 = 0; j0 < nr; j0 += 4)
		for (size_t i0 = 0; i0 <= j0; i0 += 4) {
			const double *a0 = a + i0 * stride, *b0 = a + j0 * stride;
			const double *a1 = a0 + stride, *a2 = a1 + stride, *a3 = a2 + stride;
			const double *b1 = b0 + stride, *b2 = b1 + stride, *b3 = b2 + stride;
			v8d s00 = { 0 }, s01 = { 0 }, s02 = { 0 }, s03 = { 0 }, s10 = { 0 },
			    s11 = { 0 }, s12 = { 0 }, s13 = { 0 }, s20 = { 0 }, s21 = { 0 },
			    s22 = { 0 }, s23 = { 0 }, s30 = { 0 }, s31 = { 0 }, s32 = { 0 },
			    s33 = { 0 };
			for (size_t e = 0; e < stride; e += 8) {
				v8d x0, x1, x2, x3, y0, y1, y2, y3;
				memcpy(&x0, a0 + e, sizeof x0);
				memcpy(&x1, a1 + e, sizeof x1);
				memcpy(&x2, a2 + e, sizeof x2);
				memcpy(&x3, a3 + e, sizeof x3);
				memcpy(&y0, b0 + e, sizeof y0);
				memcpy(&y1, b1 + e, sizeof y1);
				memcpy(&y2, b2 + e, sizeof y2);
				memcpy(&y3, b3 + e, sizeof y3);
				s00 += x0 * y0;
				s01 += x1 * y0;
				s02 += x2 * y0;
				s03 += x3 * y0;
				s10 += x0 * y1;
				s11 += x1 * y1;
				s12 += x2 * y1;
				s13 += x3 * y1;
				s20 += x0 * y2;
				s21 += x1 * y2;
				s22 += x2 * y2;
				s23 += x3 * y2;
				s30 += x0 * y3;
				s31 += x1 * y3;
				s32 += x2 * y3;
				s33 += x3 * y3;
			}
			/* sum q of row j0 + q with row i0 + r */
			v8d sum[4][4] = { { s00, s01, s02, s03 }, { s10, s11, s12, s13 },
				{ s20, s21, s22, s23 }, { s30, s31, s32, s33 } };
			for (size_t q = 0; q < 4; q++)
				for (size_t r = 0; r < 4; r++) {
					size_t i = i0 + r, jj = j0 + q;
					if (i <= jj && jj < n1)
						c[jj * n1 + i] = lanes_sum(sum[q][r]);
				}
		}
}

static void
gram(const double *a, size_t nr, size_t stride, size_t n1, double *c)
{
	if (mb_isa_wide())
		gram_wide(a, nr, stride, n1, c);
	else
		gram_narrow(a, nr, stride, n1, c);
}

typedef float v4f __attribute__((vector_size(16)));

/* row = c - key in double, 4 at a time (the same values as one at a time:
 * each is one exact conversion and one rounded subtraction). */
MB_CLONES static void
diff_row(double *row, const float *c, const float *key, size_t d)
{
	size_t i = 0;
	for (; i + 4 <= d; i += 4) {
		v4f a, b;
		memcpy(&a, c + i, sizeof a);
		memcpy(&b, key + i, sizeof b);
		v4d x = __builtin_convertvector(a, v4d) - __builtin_convertvector(b, v4d);
		memcpy(row + i, &x, sizeof x);
	}
	for (; i < d; i++)
		row[i] = (double)c[i] - (double)key[i];
}

size_t
mb_lle_gram_scratch(int dim, int n)
{
	return gram_rows_size(dim, n);
}

size_t
mb_lle_gram_elems(int k)
{
	return (size_t)(k + 1) * (size_t)(k + 2) / 2;
}

int
mb_lle_reduces(enum mb_lle_method m, int dim, int n)
{
	return (m == MB_LLE_CONVEX || m == MB_LLE_NONNEG || m == MB_LLE_SOFT) && dim > n + 1;
}

void
mb_lle_gram(int dim, int n, const float *key, const float *const *cand, double *dm, double *c)
{
	size_t d = (size_t)dim, n1 = (size_t)n + 1, st = gram_stride(dim), nr = gram_nrows(n);
	/* every element written once: the rows, their padding, the pad rows */
	for (size_t p = 0; p < (size_t)n; p++) {
		double *row = dm + p * st;
		diff_row(row, cand[p], key, d);
		memset(row + d, 0, (st - d) * sizeof *row);
	}
	for (size_t i = 0; i < d; i++)
		dm[(size_t)n * st + i] = key[i];
	memset(dm + (size_t)n * st + d, 0, (st - d + (nr - n1) * st) * sizeof *dm);
	gram(dm, nr, st, n1, c);
}

/* The first n + 1 rows of g (row-major, n columns) and x such that
 * ||g w - x|| = ||G w - key|| for every w, G the dim x n candidates (see the
 * top of the file): with D the candidates less the key and R the Cholesky
 * factor of the Gram matrix of [D key], G w - key = [D key] [w; 1^T w - 1], so
 * g = R [I; 1^T] and x = R's last column.  Differences first keep the
 * products small where neighbours are close.  dm (gram_rows_size doubles)
 * and c ((n+1)^2) are scratch; *rho gets the candidates' mean squared norm
 * and dist[p] the key's distance to candidate p.
 * given: the Gram matrix of mb_lle_gram, or NULL to make it here. */
static void
reduce_rows(int dim, int n, const float *key, const float *const *cand, const double *given,
	double *g, double *x, double *dm, double *c, double *rho, double *dist)
{
	size_t n1 = (size_t)n + 1;
	if (given)
		memcpy(c, given, n1 * n1 * sizeof *c);
	else
		mb_lle_gram(dim, n, key, cand, dm, c);
	double kk = c[n1 * n1 - 1], r2 = 0;
	for (size_t p = 0; p < (size_t)n; p++) {
		double dd = c[p * n1 + p], dk = c[(size_t)n * n1 + p];
		dist[p] = sqrt(dd);
		r2 += dd + 2 * dk + kk;
	}
	*rho = r2 / n;
	/* upper Cholesky factor in place; a pivot below rounding marks a column
	 * in the span of the earlier ones: its row of R is zero */
	for (size_t j = 0; j < n1; j++) {
		double *cj = c + j * n1, diag = cj[j], full = cj[j];
		for (size_t k = 0; k < j; k++)
			diag -= cj[k] * cj[k];
		int dependent = !(diag > 1e-13 * full);
		double r = dependent ? 0 : sqrt(diag);
		cj[j] = r;
		for (size_t l = j + 1; l < n1; l++) {
			double *cl = c + l * n1, t = cl[j];
			for (size_t k = 0; k < j; k++)
				t -= cj[k] * cl[k];
			cl[j] = dependent ? 0 : t / r;
		}
	}
	for (size_t i = 0; i < n1; i++) {
		double last = c[(size_t)n * n1 + i];
		for (size_t p = 0; p < (size_t)n; p++)
			g[i * (size_t)n + p] = (p >= i ? c[p * n1 + i] : 0) + last;
		x[i] = last;
	}
}

/* Eq. 11-12, then negative weights clamped and the rest renormalised. */
static int
lle_weights(int dim, int n, const float *key, const float *const *cand, double eps, double *w,
	double *work)
{
	size_t nn = (size_t)n;
	double *c = work, *cinv = c + nn * nn, *gx = cinv + nn * nn, *u = gx + nn, *rs = u + nn;
	double *pw = rs + nn;
	for (int p = 0; p < n; p++) {
		double s = 0;
		for (int i = 0; i < dim; i++)
			s += (double)cand[p][i] * (double)key[i];
		gx[p] = s;
		for (int q = 0; q <= p; q++) {
			double t = 0;
			for (int i = 0; i < dim; i++)
				t += (double)cand[p][i] * (double)cand[q][i];
			c[p * n + q] = c[q * n + p] = t;
		}
	}
	mb_pinv_sym_work(n, c, cinv, eps, pw);
	double sum_u = 0, sum_c = 0;
	for (int p = 0; p < n; p++) {
		double su = 0, sr = 0;
		for (int q = 0; q < n; q++) {
			su += cinv[p * n + q] * gx[q];
			sr += cinv[p * n + q];
		}
		u[p] = su;
		rs[p] = sr;
		sum_u += su;
		sum_c += sr;
	}
	if (!isfinite(sum_u) || !isfinite(sum_c))
		return -1;
	double lambda = sum_c != 0 ? (1 - sum_u) / sum_c : 0;
	double total = 0;
	for (int p = 0; p < n; p++) {
		w[p] = u[p] + lambda * rs[p];
		if (!(w[p] > 0))
			w[p] = 0;
		total += w[p];
	}
	if (!(total > 0)) {
		nearest(dim, n, key, cand, w);
		return 0;
	}
	for (int p = 0; p < n; p++)
		w[p] /= total;
	return 0;
}

int
mb_lle_weights(enum mb_lle_method m, int dim, int n, const float *key, const float *const *cand,
	const double *a, const struct mb_lle_params *par, double *w, double *work)
{
	double eps = par->eps, locality = par->locality;
	if (n < 1)
		return -1;
	size_t d = (size_t)dim, nn = (size_t)n;
	/* the penalty row of a weight this large would only spoil the
	 * conditioning: solve the constraint it stands for */
	if (m == MB_LLE_SOFT && par->sum_weight >= MB_LLE_SUM_HARD)
		m = MB_LLE_CONVEX;
	switch (m) {
	case MB_LLE_NEAREST: nearest(dim, n, key, cand, w); return 0;
	case MB_LLE_LLE: return lle_weights(dim, n, key, cand, eps, w, work);
	case MB_LLE_CONVEX:
	case MB_LLE_NONNEG:
	case MB_LLE_SOFT: {
		int soft = m == MB_LLE_SOFT && par->sum_weight > 0;
		int reduce = mb_lle_reduces(m, dim, n);
		int data = reduce ? n + 1 : dim;
		int rows = data + (locality > 0 ? n : 0) + soft;
		double *g = work, *x = g + (size_t)rows * nn, rho = 0;
		double *scratch = x + rows + mb_nnls_work_size(rows, n);
		double *dist = scratch + gram_rows_size(dim, n), *c = dist + nn;
		size_t dr = (size_t)data;
		if (reduce) {
			reduce_rows(dim, n, key, cand, par->gram, g, x, scratch, c, &rho, dist);
		} else {
			for (int i = 0; i < dim; i++) {
				x[i] = key[i];
				for (int p = 0; p < n; p++)
					g[(size_t)i * nn + (size_t)p] = cand[p][i];
			}
			for (size_t q = 0; q < d * nn; q++)
				rho += g[q] * g[q];
			rho /= (double)nn;
		}
		if (locality > 0) {
			/* row data + p: sqrt(locality) d_p w_p, so the objective gains
			 * locality * sum (w_p d_p)^2 */
			double sl = sqrt(locality);
			memset(g + dr * nn, 0, nn * nn * sizeof *g);
			for (int p = 0; p < n; p++) {
				x[data + p] = 0;
				g[(dr + (size_t)p) * nn + (size_t)p] = sl *
					(reduce ? dist[p] : sqrt(dist2(key, cand[p], dim)));
			}
		}
		if (soft) {
			/* a last row sqrt(mu rho) (1^T w - 1): the sum held near 1 with
			 * weight sum_weight relative to a typical candidate */
			double sr = sqrt(par->sum_weight * (rho > 0 ? rho : 1));
			size_t last = (size_t)rows - 1;
			for (int p = 0; p < n; p++)
				g[last * nn + (size_t)p] = sr;
			x[last] = sr;
		}
		return mb_nnls(rows, n, g, x, w, m == MB_LLE_CONVEX, x + rows);
	}
	case MB_LLE_GLOBAL:
	case MB_LLE_NNLS: {
		double *x = work;
		for (int i = 0; i < dim; i++)
			x[i] = key[i];
		double *own = NULL;
		if (!a)
			a = own = mb_lle_global_matrix(dim, n, cand);
		int rc = mb_nnls(dim, n, a, x, w, m == MB_LLE_GLOBAL, x + d);
		free(own);
		return rc;
	}
	default: return -1;
	}
}
