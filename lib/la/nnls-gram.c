/*
 * nnls-gram.c - non-negative least squares given the normal equations.
 *
 *   min x^T G x - 2 c^T x  subject to  x >= 0,
 *
 * which for G = A^T A and c = A^T b is min ||A x - b||^2 without A.  When
 * many right-hand sides share one A with many rows (a texel's BRDF vector
 * fitted on the same representatives), G is formed once and each problem
 * costs only A^T b and a solve of the size of x.
 *
 * The method is Lawson and Hanson's active set (Solving Least Squares
 * Problems, 1974, ch. 23), as in nnls.c: free the held column with the
 * largest dual w_j = c_j - (G x)_j, solve the unconstrained problem on the
 * passive set P, and step back to the boundary while that leaves weights
 * non-positive.  G_PP is kept as its Cholesky factor R (R^T R = G_PP),
 * appended a row when a column comes in and restored to triangular by
 * Givens rotations when one leaves.  Working on G squares the condition
 * number of A; one step of iterative refinement on G_PP z = c_P follows
 * every solve, and a column whose new diagonal element of R is below
 * DEPENDENT_REL of G_tt (numerically in the span of P) is not admitted.
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "la/mb-la.h"
#include "core/mb-core.h"

/* a column whose part orthogonal to P has squared norm below this fraction
 * of its own (an angle of about 1e-5 rad to the span of P) stays out */
#define DEPENDENT_REL 1e-10

struct gram {
	int n;
	const double *g, *c;
	double *r_fac;     /* R, n x n row-major, upper triangle used */
	double *z, *t1;    /* by position in P */
	int *pidx, *state; /* position -> column; column -> OUT, IN_P, REJECTED */
	int p;
};

enum { OUT, IN_P, REJECTED };

#define RF(s, i, j) ((s)->r_fac[(size_t)(i) * (size_t)(s)->n + (size_t)(j)])
#define GM(s, i, j) ((s)->g[(size_t)(i) * (size_t)(s)->n + (size_t)(j)])

size_t
mb_nnls_gram_work_size(int n)
{
	if (n < 0)
		return 0;
	size_t nn = (size_t)n;
	return nn * nn + 2 * nn + (2 * nn * sizeof(int) + sizeof(double) - 1) / sizeof(double);
}

/* out = G_PP^-1 in through R (out may be in) */
static void
chol_solve(const struct gram *s, const double *in, double *out)
{
	for (int i = 0; i < s->p; i++) {
		double t = in[i];
		for (int l = 0; l < i; l++)
			t -= RF(s, l, i) * out[l];
		out[i] = t / RF(s, i, i);
	}
	for (int i = s->p - 1; i >= 0; i--) {
		double t = out[i];
		for (int l = i + 1; l < s->p; l++)
			t -= RF(s, i, l) * out[l];
		out[i] = t / RF(s, i, i);
	}
}

/* Admits column t, extending R; -1 (P unchanged) if it is dependent on P. */
static int
add_column(struct gram *s, int t)
{
	int p = s->p;
	double gtt = GM(s, t, t), d = gtt;
	for (int i = 0; i < p; i++) {
		double y = GM(s, s->pidx[i], t);
		for (int l = 0; l < i; l++)
			y -= RF(s, l, i) * RF(s, l, p);
		y /= RF(s, i, i);
		RF(s, i, p) = y;
		d -= y * y;
	}
	if (!(d > DEPENDENT_REL * gtt))
		return -1;
	RF(s, p, p) = sqrt(d);
	s->pidx[p] = t;
	s->state[t] = IN_P;
	s->p = p + 1;
	return 0;
}

/* Removes position k from P; Givens rotations make R triangular again. */
static void
remove_position(struct gram *s, int k)
{
	int p = s->p;
	s->state[s->pidx[k]] = OUT;
	for (int j = k; j < p - 1; j++) {
		s->pidx[j] = s->pidx[j + 1];
		for (int i = 0; i <= j + 1; i++)
			RF(s, i, j) = RF(s, i, j + 1);
	}
	for (int j = k; j < p - 1; j++) {
		double a = RF(s, j, j), b = RF(s, j + 1, j), h = hypot(a, b);
		if (h == 0)
			continue;
		double cs = a / h, sn = b / h;
		RF(s, j, j) = h;
		RF(s, j + 1, j) = 0;
		for (int l = j + 1; l < p - 1; l++) {
			double u = RF(s, j, l), v = RF(s, j + 1, l);
			RF(s, j, l) = cs * u + sn * v;
			RF(s, j + 1, l) = cs * v - sn * u;
		}
	}
	s->p = p - 1;
}

/* z = G_PP^-1 c_P, refined once with the residual c_P - G_PP z */
static void
solve_passive(struct gram *s)
{
	int p = s->p;
	for (int k = 0; k < p; k++)
		s->z[k] = s->c[s->pidx[k]];
	chol_solve(s, s->z, s->z);
	for (int k = 0; k < p; k++) {
		double r = s->c[s->pidx[k]];
		for (int l = 0; l < p; l++)
			r -= GM(s, s->pidx[k], s->pidx[l]) * s->z[l];
		s->t1[k] = r;
	}
	chol_solve(s, s->t1, s->t1);
	for (int k = 0; k < p; k++)
		s->z[k] += s->t1[k];
}

static int
active_set(struct gram *s, double *x)
{
	int n = s->n, max_iter = 3 * n + 30;
	double gmax = 0, cmax = 0;
	for (int j = 0; j < n; j++) {
		gmax = fmax(gmax, GM(s, j, j));
		cmax = fmax(cmax, fabs(s->c[j]));
		s->state[j] = OUT;
	}
	memset(x, 0, (size_t)n * sizeof *x);
	for (int iter = 0;;) {
		/* dual w = c - G x over the held columns */
		double xsum = 0;
		for (int k = 0; k < s->p; k++)
			xsum += x[s->pidx[k]];
		/* w_j sums n + 1 terms of size up to cmax and gmax |x|_1: below
		 * this it is rounding, not a direction */
		double tol = 10.0 * (n + 1) * DBL_EPSILON * (cmax + gmax * xsum);
		int t = -1;
		double wmax = tol;
		for (int j = 0; j < n; j++) {
			if (s->state[j] != OUT)
				continue;
			double wj = s->c[j];
			for (int k = 0; k < s->p; k++)
				wj -= GM(s, j, s->pidx[k]) * x[s->pidx[k]];
			if (wj > wmax) {
				wmax = wj;
				t = j;
			}
		}
		if (t < 0)
			break;
		if (add_column(s, t) != 0) {
			s->state[t] = REJECTED;
			continue;
		}
		solve_passive(s);
		if (!(s->z[s->p - 1] > 0)) {
			/* rounding made a barely ascending column useless */
			remove_position(s, s->p - 1);
			s->state[t] = REJECTED;
			continue;
		}
		for (int j = 0; j < n; j++)
			if (s->state[j] == REJECTED)
				s->state[j] = OUT;
		if (++iter > max_iter)
			return -1;
		/* step back to the boundary until z is feasible */
		for (;;) {
			int kmin = -1;
			double alpha = 2;
			for (int k = 0; k < s->p; k++) {
				if (s->z[k] > 0)
					continue;
				double xk = x[s->pidx[k]], ak = xk / (xk - s->z[k]);
				if (ak < alpha) {
					alpha = ak;
					kmin = k;
				}
			}
			if (kmin < 0)
				break;
			for (int k = 0; k < s->p; k++) {
				double *xk = &x[s->pidx[k]];
				*xk += alpha * (s->z[k] - *xk);
			}
			x[s->pidx[kmin]] = 0;
			for (int k = s->p - 1; k >= 0; k--)
				if (!(x[s->pidx[k]] > 0)) {
					x[s->pidx[k]] = 0;
					remove_position(s, k);
				}
			if (s->p == 0)
				break;
			solve_passive(s);
		}
		for (int k = 0; k < s->p; k++)
			x[s->pidx[k]] = s->z[k];
	}
	return 0;
}

int
mb_nnls_gram(int n, const double *g, const double *c, double *x, double *work)
{
	if (n < 0)
		mb_die("mb_nnls_gram: bad size %d", n);
	for (size_t i = 0; i < (size_t)n * (size_t)n; i++)
		if (!isfinite(g[i]))
			return -1;
	for (int j = 0; j < n; j++)
		if (!isfinite(c[j]))
			return -1;
	if (n == 0)
		return 0;
	double *own = NULL;
	if (work == NULL)
		work = own = mb_mallocarray(mb_nnls_gram_work_size(n), sizeof *work);
	size_t nn = (size_t)n;
	struct gram s = { .n = n, .g = g, .c = c, .p = 0 };
	s.r_fac = work;
	s.z = s.r_fac + nn * nn;
	s.t1 = s.z + nn;
	s.pidx = (int *)(s.t1 + nn);
	s.state = s.pidx + nn;
	int rc = active_set(&s, x);
	free(own);
	return rc;
}
