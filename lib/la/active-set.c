/*
 * active-set.c - the passive set of Lawson and Hanson's active set method
 * (Solving Least Squares Problems, 1974, ch. 23) and the Cholesky factor of
 * its Gram matrix, which nnls.c and nnls-gram.c both keep the same way
 * (nnls-internal.h).  A new column appends one row to R; a removed one leaves
 * R upper Hessenberg from its position on, and Givens rotations restore it.
 */
#include <math.h>

#include "la/nnls-internal.h"

#define R(s, i, j) MB_PSET_R(s, i, j)

void
mb_pset_chol_solve(const struct mb_pset *s, const double *in, double *out)
{
	int p = s->p;
	for (int i = 0; i < p; i++) {
		double t = in[i];
		for (int l = 0; l < i; l++)
			t -= R(s, l, i) * out[l];
		out[i] = t / R(s, i, i);
	}
	for (int i = p - 1; i >= 0; i--) {
		double t = out[i];
		for (int l = i + 1; l < p; l++)
			t -= R(s, i, l) * out[l];
		out[i] = t / R(s, i, i);
	}
}

int
mb_pset_entering(const struct mb_pset *s, const double *w, double tol)
{
	int t = -1;
	double wmax = tol;
	for (int j = 0; j < s->n; j++)
		if (s->state[j] == MB_PSET_OUT && w[j] > wmax) {
			wmax = w[j];
			t = j;
		}
	return t;
}

int
mb_pset_admit(struct mb_pset *s, int t, double gtt, double dependent_rel)
{
	int p = s->p;
	double d = gtt;
	for (int i = 0; i < p; i++) {
		double y = R(s, i, p);
		for (int l = 0; l < i; l++)
			y -= R(s, l, i) * R(s, l, p);
		y /= R(s, i, i);
		R(s, i, p) = y;
		d -= y * y;
	}
	if (!(d > dependent_rel * gtt)) {
		s->state[t] = MB_PSET_REJECTED;
		return -1;
	}
	R(s, p, p) = sqrt(d);
	s->pidx[p] = t;
	s->state[t] = MB_PSET_IN;
	s->p = p + 1;
	return 0;
}

void
mb_pset_remove(struct mb_pset *s, int k)
{
	int p = s->p;
	s->state[s->pidx[k]] = MB_PSET_OUT;
	for (int j = k; j < p - 1; j++) {
		s->pidx[j] = s->pidx[j + 1];
		for (int i = 0; i <= j + 1; i++)
			R(s, i, j) = R(s, i, j + 1);
	}
	/* columns k..p-2 now have one subdiagonal entry each */
	for (int j = k; j < p - 1; j++) {
		double a = R(s, j, j), b = R(s, j + 1, j), h = hypot(a, b);
		if (h == 0)
			continue;
		double c = a / h, sn = b / h;
		R(s, j, j) = h;
		R(s, j + 1, j) = 0;
		for (int l = j + 1; l < p - 1; l++) {
			double t1 = R(s, j, l), t2 = R(s, j + 1, l);
			R(s, j, l) = c * t1 + sn * t2;
			R(s, j + 1, l) = c * t2 - sn * t1;
		}
	}
	s->p = p - 1;
}

int
mb_pset_keep_new(struct mb_pset *s, int t)
{
	if (!(s->z[s->p - 1] > 0)) {
		mb_pset_remove(s, s->p - 1);
		s->state[t] = MB_PSET_REJECTED;
		return 0;
	}
	for (int j = 0; j < s->n; j++)
		if (s->state[j] == MB_PSET_REJECTED)
			s->state[j] = MB_PSET_OUT;
	return 1;
}

int
mb_pset_step_back(struct mb_pset *s, double *x)
{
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
		return 0;
	for (int k = 0; k < s->p; k++) {
		double *xk = &x[s->pidx[k]];
		*xk += alpha * (s->z[k] - *xk);
	}
	x[s->pidx[kmin]] = 0;
	for (int k = s->p - 1; k >= 0; k--)
		if (!(x[s->pidx[k]] > 0)) {
			x[s->pidx[k]] = 0;
			mb_pset_remove(s, k);
		}
	return s->p != 0;
}
