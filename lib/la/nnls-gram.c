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
 * Givens rotations when one leaves (active-set.c, shared with nnls.c).  Working on G squares the condition
 * number of A; one step of iterative refinement on G_PP z = c_P follows
 * every solve, and a column whose new diagonal element of R is below
 * DEPENDENT_REL of G_tt (numerically in the span of P) is not admitted.
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "la/mb-la.h"
#include "la/nnls-internal.h"
#include "core/mb-core.h"

/* a column whose part orthogonal to P has squared norm below this fraction
 * of its own (an angle of about 1e-5 rad to the span of P) stays out */
#define DEPENDENT_REL 1e-10

struct gram {
	const double *g, *c;
	double *t1;        /* by position in P; the duals by column */
	struct mb_pset ps; /* R n x n: P may hold every column */
};

#define GM(s, i, j) ((s)->g[(size_t)(i) * (size_t)(s)->ps.n + (size_t)(j)])

size_t
mb_nnls_gram_work_size(int n)
{
	if (n < 0)
		return 0;
	size_t nn = (size_t)n;
	return nn * nn + 2 * nn + (2 * nn * sizeof(int) + sizeof(double) - 1) / sizeof(double);
}

/* Admits column t; -1 (P unchanged, t rejected) if it is dependent on P. */
static int
add_column(struct gram *s, int t)
{
	struct mb_pset *ps = &s->ps;
	for (int i = 0; i < ps->p; i++)
		MB_PSET_R(ps, i, ps->p) = GM(s, ps->pidx[i], t);
	return mb_pset_admit(ps, t, GM(s, t, t), DEPENDENT_REL);
}

/* z = G_PP^-1 c_P, refined once with the residual c_P - G_PP z */
static void
solve_passive(struct gram *s)
{
	struct mb_pset *ps = &s->ps;
	int p = ps->p;
	for (int k = 0; k < p; k++)
		ps->z[k] = s->c[ps->pidx[k]];
	mb_pset_chol_solve(ps, ps->z, ps->z);
	for (int k = 0; k < p; k++) {
		double r = s->c[ps->pidx[k]];
		for (int l = 0; l < p; l++)
			r -= GM(s, ps->pidx[k], ps->pidx[l]) * ps->z[l];
		s->t1[k] = r;
	}
	mb_pset_chol_solve(ps, s->t1, s->t1);
	for (int k = 0; k < p; k++)
		ps->z[k] += s->t1[k];
}

static int
active_set(struct gram *s, double *x)
{
	struct mb_pset *ps = &s->ps;
	int n = ps->n, max_iter = 3 * n + 30;
	double gmax = 0, cmax = 0;
	for (int j = 0; j < n; j++) {
		gmax = fmax(gmax, GM(s, j, j));
		cmax = fmax(cmax, fabs(s->c[j]));
		ps->state[j] = MB_PSET_OUT;
	}
	memset(x, 0, (size_t)n * sizeof *x);
	for (int iter = 0;;) {
		/* dual w = c - G x over the held columns */
		double xsum = 0;
		for (int k = 0; k < ps->p; k++)
			xsum += x[ps->pidx[k]];
		/* w_j sums n + 1 terms of size up to cmax and gmax |x|_1: below
		 * this it is rounding, not a direction */
		double tol = 10.0 * (n + 1) * DBL_EPSILON * (cmax + gmax * xsum);
		for (int j = 0; j < n; j++) {
			if (ps->state[j] != MB_PSET_OUT)
				continue;
			double wj = s->c[j];
			for (int k = 0; k < ps->p; k++)
				wj -= GM(s, j, ps->pidx[k]) * x[ps->pidx[k]];
			s->t1[j] = wj; /* t1 is free until solve_passive */
		}
		int t = mb_pset_entering(ps, s->t1, tol);
		if (t < 0)
			break;
		if (add_column(s, t) != 0)
			continue;
		solve_passive(s);
		if (!mb_pset_keep_new(ps, t))
			continue;
		if (++iter > max_iter)
			return -1;
		while (mb_pset_step_back(ps, x))
			solve_passive(s);
		for (int k = 0; k < ps->p; k++)
			x[ps->pidx[k]] = ps->z[k];
	}
	return 0;
}

int
mb_nnls_gram(int n, const double *g, const double *c, double *x, double *work)
{
	if (n < 0)
		mb_die("mb_nnls_gram: bad size %d", n);
	if (!mb_all_finite((size_t)n * (size_t)n, g) || !mb_all_finite((size_t)n, c))
		return -1;
	if (n == 0)
		return 0;
	double *own = NULL;
	if (work == NULL)
		work = own = mb_mallocarray(mb_nnls_gram_work_size(n), sizeof *work);
	size_t nn = (size_t)n;
	struct gram s = { .g = g, .c = c, .ps = { .n = n, .ld = n, .p = 0 } };
	s.ps.r_fac = work;
	s.ps.z = s.ps.r_fac + nn * nn;
	s.t1 = s.ps.z + nn;
	s.ps.pidx = (int *)(s.t1 + nn);
	s.ps.state = s.ps.pidx + nn;
	int rc = active_set(&s, x);
	free(own);
	return rc;
}
