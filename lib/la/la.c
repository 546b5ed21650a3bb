/*
 * la.c - SVD, symmetric pseudo-inverse and matrix products over LAPACKE and
 * OpenBLAS (the non-negative least squares solver is in nnls.c).
 *
 * Our matrices are row-major, LAPACK's are column-major.  Rather than let
 * LAPACKE's row-major wrappers transpose every input and output through
 * temporary copies, we hand LAPACK the row-major m x n matrix A as what it is
 * in column-major terms, the n x m matrix A^T, and swap the roles of the
 * factors: A^T = V S U^T, so LAPACK's "U" (n x r, leading dimension n) is
 * exactly our row-major r x n V^T, and LAPACK's "V^T" (r x m, leading
 * dimension r) is exactly our row-major m x r U.
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <cblas.h>
#include <lapacke.h>

#include "la/mb-la.h"
#include "core/mb-core.h"

int
mb_all_finite(size_t count, const double *v)
{
	for (size_t i = 0; i < count; i++)
		if (!isfinite(v[i]))
			return 0;
	return 1;
}

int
mb_svd(int m, int n, const double *a, double *u, double *s, double *vt)
{
	if (m < 0 || n < 0)
		mb_die("mb_svd: bad matrix shape %d x %d", m, n);
	int r = m < n ? m : n;
	if (r == 0)
		return 0;
	size_t count = (size_t)m * (size_t)n;
	/* LAPACKE's own NaN check would report it as a bad argument; to the
	 * caller a non-finite input is a factorisation that cannot be had. */
	if (!mb_all_finite(count, a))
		return -1;

	int want_vectors = u != NULL || vt != NULL;
	double *copy = mb_mallocarray(count, sizeof *copy);
	/* dgesdd computes both factors or neither; a missing one goes to a
	 * temporary. */
	double *lap_u = vt, *lap_vt = u, *spare = NULL;
	if (want_vectors && (vt == NULL || u == NULL)) {
		size_t need = (size_t)r * (size_t)(vt == NULL ? n : m);
		spare = mb_mallocarray(need, sizeof *spare);
		if (lap_u == NULL)
			lap_u = spare;
		else
			lap_vt = spare;
	}
	double dummy[1];
	memcpy(copy, a, count * sizeof *copy);
	lapack_int info = LAPACKE_dgesdd(LAPACK_COL_MAJOR, want_vectors ? 'S' : 'N', n, m, copy, n,
		s, want_vectors ? lap_u : dummy, n, want_vectors ? lap_vt : dummy, r);
	if (info > 0) {
		/* Divide and conquer failed to converge (rare); the QR-iteration
		 * driver is slower but succeeds on some matrices that defeat it. */
		double *superb = mb_mallocarray((size_t)r, sizeof *superb);
		memcpy(copy, a, count * sizeof *copy);
		info = LAPACKE_dgesvd(LAPACK_COL_MAJOR, vt ? 'S' : 'N', u ? 'S' : 'N', n, m, copy,
			n, s, vt ? vt : dummy, n, u ? u : dummy, r, superb);
		free(superb);
	}
	free(spare);
	free(copy);
	if (info < 0)
		mb_die("mb_svd: LAPACK rejected argument %d", (int)-info);
	return info == 0 ? 0 : -1;
}

/*
 * Pseudo-inverse of a symmetric matrix.  For symmetric A = Q diag(l) Q^T the
 * singular values are |l_i| and the SVD pseudo-inverse is
 * sum over kept i of q_i q_i^T / l_i, so an eigen-decomposition serves.  The
 * LLE weights (paper eq. 11-12) need one of a k x k local Gram matrix per
 * texel, k = 4..50, millions of times, so no size up to 64 touches the heap
 * (the workspace for n = 64 is about 140 KB of stack).  Cyclic Jacobi costs
 * several times the flops of LAPACK's tridiagonal reduction but none of its
 * setup, and wins below n = 8.  Measured with `t-la bench` (one thread,
 * ns a call, Jacobi / dsyevd with preallocated workspace):
 *     n = 4: 650 / 1550,  6: 2500 / 3300,  8: 6200 / 5200,
 *     n = 10: 10700 / 9900,  20: 75000 / 41000,  50: 1490000 / 344000.
 */

/* Jacobi is used up to this order, LAPACK's dsyevd above it. */
#ifndef PINV_JACOBI_MAX
#define PINV_JACOBI_MAX 7
#endif
enum { PINV_STACK_MAX = 64 };

/* Eigen-decomposition of the symmetric n x n matrix in a (destroyed) by
 * cyclic Jacobi rotations: on return a's diagonal holds the eigenvalues and
 * row i of qt the i-th eigenvector.  Returns 0, or -1 if it did not converge
 * (never seen; the caller then falls back to LAPACK). */
static int
jacobi_eigen(int n, double *a, double *qt)
{
	double norm2 = 0;
	for (int i = 0; i < n * n; i++)
		norm2 += a[i] * a[i];
	memset(qt, 0, (size_t)n * (size_t)n * sizeof *qt);
	for (int i = 0; i < n; i++)
		qt[i * n + i] = 1;
	if (norm2 == 0)
		return 0;
	/* Stop once the off-diagonal mass is at rounding level: eigenvalues are
	 * then accurate to about DBL_EPSILON * ||A||_F, which is all the
	 * relative clamp of the pseudo-inverse can use. */
	double stop2 = norm2 * (DBL_EPSILON * DBL_EPSILON);
	for (int sweep = 0; sweep < 60; sweep++) {
		double off2 = 0;
		for (int p = 0; p < n; p++)
			for (int q = p + 1; q < n; q++)
				off2 += a[p * n + q] * a[p * n + q];
		if (off2 <= stop2)
			return 0;
		for (int p = 0; p < n - 1; p++) {
			for (int q = p + 1; q < n; q++) {
				double apq = a[p * n + q];
				if (apq == 0)
					continue;
				double app = a[p * n + p], aqq = a[q * n + q];
				/* a tiny apq makes theta overflow to inf and t 0:
				 * a harmless identity rotation */
				double theta = (aqq - app) / (2 * apq);
				double t = 1 / (fabs(theta) + sqrt(theta * theta + 1));
				if (theta < 0)
					t = -t;
				double c = 1 / sqrt(t * t + 1), s = t * c;
				a[p * n + p] = app - t * apq;
				a[q * n + q] = aqq + t * apq;
				a[p * n + q] = 0;
				/* only the upper triangle is kept up to date */
				for (int k = 0; k < p; k++) {
					double *kp = a + k * n + p, *kq = a + k * n + q;
					double x = *kp, y = *kq;
					*kp = c * x - s * y;
					*kq = s * x + c * y;
				}
				for (int k = p + 1; k < q; k++) {
					double *pk = a + p * n + k, *kq = a + k * n + q;
					double x = *pk, y = *kq;
					*pk = c * x - s * y;
					*kq = s * x + c * y;
				}
				double *rp = a + p * n, *rq = a + q * n;
				for (int k = q + 1; k < n; k++) {
					double x = rp[k], y = rq[k];
					rp[k] = c * x - s * y;
					rq[k] = s * x + c * y;
				}
				double *vp = qt + (size_t)p * n, *vq = qt + (size_t)q * n;
				for (int k = 0; k < n; k++) {
					double x = vp[k], y = vq[k];
					vp[k] = c * x - s * y;
					vq[k] = s * x + c * y;
				}
			}
		}
	}
	return -1;
}

/* The same through LAPACK's dsyevd (column-major, which for a symmetric
 * matrix is the same storage): on return eig holds the eigenvalues and row i
 * of a the i-th eigenvector.  work is lwork doubles, iwork liwork ints. */
static int
lapack_eigen(int n, double *a, double *eig, double *work, int lwork, lapack_int *iwork, int liwork)
{
	lapack_int info = LAPACKE_dsyevd_work(
		LAPACK_COL_MAJOR, 'V', 'U', n, a, n, eig, work, lwork, iwork, liwork);
	if (info < 0)
		mb_die("mb_pinv_sym: LAPACK rejected argument %d", (int)-info);
	return info == 0 ? 0 : -1;
}

static int
lapack_lwork(int n)
{
	return 1 + 6 * n + 2 * n * n;
}
static int
lapack_liwork(int n)
{
	return 3 + 5 * n;
}

size_t
mb_pinv_sym_work_size(int n)
{
	size_t nn = (size_t)n * (size_t)n;
	/* matrix copy, eigenvectors or eigenvalues, and LAPACK's workspace
	 * (its integer workspace rounded up to doubles) */
	return 2 * nn + (size_t)n + (size_t)lapack_lwork(n) +
		((size_t)lapack_liwork(n) * sizeof(lapack_int) + sizeof(double) - 1) /
		sizeof(double);
}

/* ainv = sum over kept i of q_i q_i^T / eig_i, q_i row i of qt. */
static int
assemble_pinv(
	int n, const double *eig, size_t eig_stride, const double *qt, double *ainv, double rel_eps)
{
	double largest = 0;
	for (int i = 0; i < n; i++)
		if (fabs(eig[i * eig_stride]) > largest)
			largest = fabs(eig[i * eig_stride]);
	double cut = rel_eps * largest;
	int rank = 0;
	memset(ainv, 0, (size_t)n * (size_t)n * sizeof *ainv);
	for (int i = 0; i < n; i++) {
		double l = eig[i * eig_stride];
		if (l == 0 || fabs(l) < cut)
			continue;
		rank++;
		double inv = 1 / l;
		const double *q = qt + (size_t)i * n;
		for (int j = 0; j < n; j++) {
			double f = q[j] * inv;
			double *row = ainv + (size_t)j * n;
			for (int k = j; k < n; k++)
				row[k] += f * q[k];
		}
	}
	/* mirror the upper triangle so the result is exactly symmetric */
	for (int j = 0; j < n; j++)
		for (int k = 0; k < j; k++)
			ainv[j * n + k] = ainv[k * n + j];
	return rank;
}

int
mb_pinv_sym_work(int n, const double *a, double *ainv, double rel_eps, double *work)
{
	if (n < 0)
		mb_die("mb_pinv_sym: bad matrix order %d", n);
	if (n == 0)
		return 0;
	size_t nn = (size_t)n * (size_t)n;
	if (!mb_all_finite(nn, a)) {
		for (size_t i = 0; i < nn; i++)
			ainv[i] = NAN;
		return 0;
	}
	double *sym = work, *second = work + nn;
	/* average a with its transpose: callers' Gram matrices summed in
	 * floating point may differ from symmetric in the last bit */
	for (int i = 0; i < n; i++) {
		sym[i * n + i] = a[i * n + i];
		for (int j = i + 1; j < n; j++)
			sym[i * n + j] = sym[j * n + i] = 0.5 * (a[i * n + j] + a[j * n + i]);
	}
	if (n <= PINV_JACOBI_MAX) {
		if (jacobi_eigen(n, sym, second) == 0)
			return assemble_pinv(n, sym, (size_t)n + 1, second, ainv, rel_eps);
		for (int i = 0; i < n; i++) /* restore for LAPACK */
			for (int j = i; j < n; j++)
				sym[i * n + j] = sym[j * n + i] = 0.5 *
					(a[i * n + j] + a[j * n + i]);
	}
	double *eig = second, *lwork = second + nn;
	lapack_int *iwork = (lapack_int *)(lwork + lapack_lwork(n));
	if (lapack_eigen(n, sym, eig, lwork, lapack_lwork(n), iwork, lapack_liwork(n)) != 0)
		mb_die("mb_pinv_sym: eigen-decomposition did not converge");
	return assemble_pinv(n, eig, 1, sym, ainv, rel_eps);
}

int
mb_pinv_sym(int n, const double *a, double *ainv, double rel_eps)
{
	/* stack workspace for the per-texel sizes; sized for PINV_STACK_MAX */
	enum {
		STACK_DOUBLES = 2 * PINV_STACK_MAX * PINV_STACK_MAX + PINV_STACK_MAX + 1 +
			6 * PINV_STACK_MAX + 2 * PINV_STACK_MAX * PINV_STACK_MAX + 3 +
			5 * PINV_STACK_MAX + 1
	};
	if (n >= 0 && n <= PINV_STACK_MAX && mb_pinv_sym_work_size(n) <= STACK_DOUBLES) {
		double stack[STACK_DOUBLES];
		return mb_pinv_sym_work(n, a, ainv, rel_eps, stack);
	}
	if (n < 0)
		mb_die("mb_pinv_sym: bad matrix order %d", n);
	double *work = mb_mallocarray(mb_pinv_sym_work_size(n), sizeof *work);
	int rank = mb_pinv_sym_work(n, a, ainv, rel_eps, work);
	free(work);
	return rank;
}

void
mb_sgemm(int trans_a, int trans_b, int m, int n, int k, float alpha, const float *a, int lda,
	const float *b, int ldb, float beta, float *c, int ldc)
{
	cblas_sgemm(CblasRowMajor, trans_a ? CblasTrans : CblasNoTrans,
		trans_b ? CblasTrans : CblasNoTrans, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
}

void
mb_dgemm(int trans_a, int trans_b, int m, int n, int k, double alpha, const double *a, int lda,
	const double *b, int ldb, double beta, double *c, int ldc)
{
	cblas_dgemm(CblasRowMajor, trans_a ? CblasTrans : CblasNoTrans,
		trans_b ? CblasTrans : CblasNoTrans, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
}

void
mb_blas_threads(int n)
{
	openblas_set_num_threads(n < 1 ? 1 : n);
}
