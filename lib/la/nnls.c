/*
 * nnls.c - non-negative least squares, optionally on the simplex.
 *
 *   min ||A x - b||^2  subject to  x >= 0                (sum_to_one = 0)
 *   min ||A x - b||^2  subject to  x >= 0, sum(x) = 1    (sum_to_one = 1)
 *
 * The method is Lawson and Hanson's active set (Solving Least Squares
 * Problems, 1974, ch. 23): keep a passive set P of columns free to be
 * positive, all others held at 0; repeatedly free the held column whose dual
 * w_j = a_j . (b - A x) is largest, solve the least squares problem on P, and
 * if that leaves some weights non-positive step back along the segment to the
 * first boundary and hold those columns at 0 again.
 *
 * Least squares on P goes through the Cholesky factor R (R^T R = A_P^T A_P),
 * updated as columns come and go (a new column appends one row to R, a
 * removed one is restored to triangular by Givens rotations: active-set.c,
 * shared with nnls-gram.c), so an outer step costs O(m n + |P|^2) rather
 * than a factorisation.  Normal equations square the condition number, so
 * every solve is followed by one step of iterative refinement with the
 * residual taken from A itself (Bjorck's corrected semi-normal equations),
 * which recovers QR-level accuracy for the conditioning LLE weights meet.  A column whose new diagonal element of
 * R would be below DEPENDENT_REL of its norm is numerically in the span of P
 * and is not admitted.
 *
 * The simplex problem is solved exactly, not by penalty.  On P the equality
 * constrained least squares problem has the KKT system
 *     G z + lambda 1 = c,   1^T z = 1       (G = A_P^T A_P, c = A_P^T b),
 * so with u = G^-1 c and v = G^-1 1, lambda = (1^T u - 1) / (1^T v) and
 * z = u - lambda v: two solves with the same factor.  The dual becomes
 * w_j = a_j . r - lambda, and the iteration starts from the best single
 * column (a vertex of the simplex, so every iterate stays on it).  On its own
 * G may be singular where the constrained problem is not (more passive
 * columns than rows, which the constraint makes legitimate, or columns equal
 * up to a constant); so A is augmented with one row sqrt(rho) 1^T and b with
 * sqrt(rho).  On the simplex this adds rho (1^T x - 1)^2 = 0 to the objective
 * and changes no solution, but it makes G + rho 1 1^T definite whenever the
 * constrained problem has a unique solution.  rho is the mean squared column
 * norm of A, so the extra row is as heavy as a typical column and does not
 * spoil the conditioning (a penalty weight would have to be huge to enforce
 * the constraint, and that is what ruins the conditioning).  The result is
 * finally divided by its sum, which changes it by rounding only.
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <cblas.h>

#include "la/mb-la.h"
#include "la/nnls-internal.h"
#include "core/mb-core.h"

/* See above: columns closer than about 3e-6 rad to the span of P stay out. */
#define DEPENDENT_REL 1e-11

struct nnls {
	int m, n;
	int constrained;
	double rho; /* weight of the augmented row (0 when unconstrained) */
	const double *b;
	double *at;              /* A^T, n x m: column j of A contiguous */
	double *atb;             /* augmented A^T b */
	double *norm2;           /* augmented squared column norms */
	double *w;               /* dual */
	double *u, *v, *g, *res; /* by position in P; res has m entries */
	struct mb_pset ps;       /* R ld x ld, ld the most columns P may hold */
};

static int
min_int(int a, int b)
{
	return a < b ? a : b;
}

static int
max_passive(int m, int n)
{
	/* |P| <= rank of the augmented A, at most m + 1, and at least 1 */
	int k = min_int(n, m + 1);
	return k < 1 ? 1 : k;
}

size_t
mb_nnls_work_size(int m, int n)
{
	if (m < 0 || n < 0)
		return 0;
	size_t mm = (size_t)m, nn = (size_t)n, ld = (size_t)max_passive(m, n);
	size_t ints = ld + nn;
	return nn * mm + 3 * nn + ld * ld + 4 * ld + mm +
		(ints * sizeof(int) + sizeof(double) - 1) / sizeof(double);
}

static void
carve(struct nnls *s, double *work)
{
	struct mb_pset *ps = &s->ps;
	size_t mm = (size_t)s->m, nn = (size_t)s->n, ld = (size_t)ps->ld;
	s->at = work;
	s->atb = s->at + nn * mm;
	s->norm2 = s->atb + nn;
	s->w = s->norm2 + nn;
	ps->r_fac = s->w + nn;
	ps->z = ps->r_fac + ld * ld;
	s->u = ps->z + ld;
	s->v = s->u + ld;
	s->g = s->v + ld;
	s->res = s->g + ld;
	ps->pidx = (int *)(s->res + mm);
	ps->state = ps->pidx + ld;
}

static double
dot(int len, const double *x, const double *y)
{
	double sum = 0;
	for (int i = 0; i < len; i++)
		sum += x[i] * y[i];
	return sum;
}

/* Admits column t to P, extending R; returns -1 (P unchanged, t rejected)
 * if P is full or t is numerically dependent on P. */
static int
add_column(struct nnls *s, int t)
{
	struct mb_pset *ps = &s->ps;
	int m = s->m;
	if (ps->p >= ps->ld) {
		ps->state[t] = MB_PSET_REJECTED;
		return -1;
	}
	const double *at_t = s->at + (size_t)t * m;
	for (int i = 0; i < ps->p; i++)
		MB_PSET_R(ps, i, ps->p) = dot(m, s->at + (size_t)ps->pidx[i] * m, at_t) + s->rho;
	return mb_pset_admit(ps, t, s->norm2[t], DEPENDENT_REL);
}

/* res = b - A_P z; returns the augmented row's 1 - sum(z) */
static double
residual(const struct nnls *s, const double *z)
{
	int m = s->m;
	memcpy(s->res, s->b, (size_t)m * sizeof *s->res);
	double sum = 0;
	for (int k = 0; k < s->ps.p; k++) {
		const double *col = s->at + (size_t)s->ps.pidx[k] * m;
		double zk = z[k];
		sum += zk;
		for (int i = 0; i < m; i++)
			s->res[i] -= zk * col[i];
	}
	return 1 - sum;
}

/* Least squares on P (with sum(z) = 1 when constrained) into s->ps.z, one
 * refinement step included; returns lambda (0 when unconstrained). */
static double
solve_passive(struct nnls *s)
{
	int p = s->ps.p;
	double *z = s->ps.z, *u = s->u, *v = s->v, *g = s->g;
	double lambda = 0, sum_v = 0;
	for (int k = 0; k < p; k++)
		u[k] = s->atb[s->ps.pidx[k]];
	mb_pset_chol_solve(&s->ps, u, u);
	if (s->constrained) {
		double sum_u = 0;
		for (int k = 0; k < p; k++) {
			v[k] = 1;
			sum_u += u[k];
		}
		mb_pset_chol_solve(&s->ps, v, v);
		for (int k = 0; k < p; k++)
			sum_v += v[k];
		lambda = (sum_u - 1) / sum_v;
	}
	for (int k = 0; k < p; k++)
		z[k] = s->constrained ? u[k] - lambda * v[k] : u[k];

	/* refinement: KKT residuals g = A~_P^T (b~ - A~_P z) - lambda 1 and
	 * h = 1 - 1^T z, then the same solve for the correction */
	double extra = residual(s, z);
	for (int k = 0; k < p; k++)
		g[k] = dot(s->m, s->at + (size_t)s->ps.pidx[k] * s->m, s->res) + s->rho * extra -
			lambda;
	mb_pset_chol_solve(&s->ps, g, g);
	if (s->constrained) {
		double sum_g = 0;
		for (int k = 0; k < p; k++)
			sum_g += g[k];
		double dlambda = (sum_g - extra) / sum_v;
		for (int k = 0; k < p; k++)
			z[k] += g[k] - dlambda * v[k];
		lambda += dlambda;
	} else {
		for (int k = 0; k < p; k++)
			z[k] += g[k];
	}
	return lambda;
}

static int
active_set(struct nnls *s, double *x)
{
	int m = s->m, n = s->n;
	int max_iter = 3 * n + 30;
	double lambda = 0, colmax = 0, bnorm = sqrt(dot(m, s->b, s->b) + s->rho);
	for (int j = 0; j < n; j++)
		if (s->norm2[j] > colmax)
			colmax = s->norm2[j];
	colmax = sqrt(colmax);
	memset(x, 0, (size_t)n * sizeof *x);

	if (s->constrained) {
		/* start at the vertex e_j nearest b: ||a~_j - b~||^2 up to a constant */
		int best = 0;
		for (int j = 1; j < n; j++)
			if (s->norm2[j] - 2 * s->atb[j] < s->norm2[best] - 2 * s->atb[best])
				best = j;
		if (add_column(s, best) != 0)
			return -1; /* cannot happen: norm2 >= rho > 0 */
		lambda = solve_passive(s);
		x[best] = 1;
	}

	for (int iter = 0;;) {
		/* dual w = A~^T (b~ - A~ x) - lambda over the held columns */
		double xsum = 0;
		for (int k = 0; k < s->ps.p; k++) {
			s->ps.z[k] = x[s->ps.pidx[k]];
			xsum += s->ps.z[k];
		}
		double extra = residual(s, s->ps.z);
		if (m > 0)
			cblas_dgemv(CblasRowMajor, CblasNoTrans, n, m, 1.0, s->at, m, s->res, 1,
				0.0, s->w, 1);
		else
			memset(s->w, 0, (size_t)n * sizeof *s->w);
		/* w is a sum of m + |P| products of size ~ colmax * (|b| +
		 * colmax |x|_1); below this it is rounding, not a direction */
		double tol = 10.0 * (m + n + 1) * DBL_EPSILON * colmax * (bnorm + colmax * xsum);
		for (int j = 0; j < n; j++)
			s->w[j] = s->w[j] + s->rho * extra - lambda;
		int t = mb_pset_entering(&s->ps, s->w, tol);
		if (t < 0)
			break;
		if (add_column(s, t) != 0)
			continue;
		double new_lambda = solve_passive(s);
		if (!mb_pset_keep_new(&s->ps, t))
			continue;
		if (++iter > max_iter)
			return -1;
		/* inner loop: step back to the boundary until z is feasible */
		while (mb_pset_step_back(&s->ps, x))
			new_lambda = solve_passive(s);
		for (int k = 0; k < s->ps.p; k++)
			x[s->ps.pidx[k]] = s->ps.z[k];
		lambda = new_lambda;
		if (s->ps.p == 0) /* only unconstrained: back at x = 0 */
			lambda = 0;
	}
	if (s->constrained) {
		double sum = 0;
		for (int j = 0; j < n; j++)
			sum += x[j];
		if (!(sum > 0))
			return -1;
		for (int j = 0; j < n; j++)
			x[j] /= sum;
	}
	return 0;
}

int
mb_nnls(int m, int n, const double *a, const double *b, double *x, int sum_to_one, double *work)
{
	if (m < 0 || n < 0)
		mb_die("mb_nnls: bad matrix shape %d x %d", m, n);
	if (n == 0)
		return sum_to_one ? -1 : 0; /* nothing sums to 1 */
	if (!mb_all_finite((size_t)m * (size_t)n, a) || !mb_all_finite((size_t)m, b))
		return -1;

	double *own = NULL;
	if (work == NULL)
		work = own = mb_mallocarray(mb_nnls_work_size(m, n), sizeof *work);
	struct nnls s = { .m = m,
		.n = n,
		.constrained = sum_to_one != 0,
		.b = b,
		.ps = { .n = n, .ld = max_passive(m, n), .p = 0 } };
	carve(&s, work);
	double total2 = 0;
	for (int i = 0; i < m; i++)
		for (int j = 0; j < n; j++)
			s.at[(size_t)j * m + i] = a[(size_t)i * n + j];
	for (int j = 0; j < n; j++) {
		const double *col = s.at + (size_t)j * m;
		s.norm2[j] = dot(m, col, col);
		s.atb[j] = dot(m, col, b);
		total2 += s.norm2[j];
		s.ps.state[j] = MB_PSET_OUT;
	}
	if (s.constrained) {
		s.rho = total2 > 0 ? total2 / n : 1;
		for (int j = 0; j < n; j++) {
			s.norm2[j] += s.rho;
			s.atb[j] += s.rho;
		}
	}
	int rc = active_set(&s, x);
	free(own);
	return rc;
}
