/*
 * mb-la.h - the dense algebra mb needs, over LAPACKE and OpenBLAS.
 * Matrices are row-major.  Functions that can fail return 0 on success.
 *
 * Layer la (lib/la), above core: the dense algebra the bootstrap needs, over
 * LAPACKE and OpenBLAS (la.c: SVD, symmetric pseudo-inverse, products) and a
 * non-negative least-squares solver of our own (nnls.c).
 */
#ifndef MB_LA_H
#define MB_LA_H

#include <stddef.h>

/* 1 when every one of the count values of v is finite, else 0 (the
 * functions here take a NaN or infinity for a failure, not a value). */
int mb_all_finite(size_t count, const double *v);

/* Thin SVD of the m x n matrix a (not modified): a = u diag(s) vt, with
 * r = min(m, n), u m x r, s r (descending), vt r x n.  Any of u, vt may be
 * NULL when not wanted.  Returns 0, or -1 if LAPACK did not converge or a
 * holds a NaN or infinity. */
int mb_svd(int m, int n, const double *a, double *u, double *s, double *vt);

/* Pseudo-inverse of a symmetric n x n matrix through its SVD: reciprocals of
 * singular values below rel_eps * largest are set to 0.  Returns the rank. */
int mb_pinv_sym(int n, const double *a, double *ainv, double rel_eps);
/* The same with caller scratch of mb_pinv_sym_work_size(n) doubles (for
 * n > 64, where mb_pinv_sym itself would allocate).  a is symmetrised as
 * (a + a^T) / 2 first.  A non-finite entry in a gives an all-NaN ainv and rank
 * 0. */
size_t mb_pinv_sym_work_size(int n);
int mb_pinv_sym_work(int n, const double *a, double *ainv, double rel_eps, double *work);

/* C = alpha op(A) op(B) + beta C in single precision (cblas_sgemm,
 * row-major); trans_a / trans_b are 0 or 1. */
void mb_sgemm(int trans_a, int trans_b, int m, int n, int k, float alpha, const float *a, int lda,
	const float *b, int ldb, float beta, float *c, int ldc);
void mb_dgemm(int trans_a, int trans_b, int m, int n, int k, double alpha, const double *a, int lda,
	const double *b, int ldb, double beta, double *c, int ldc);

/* Solves min ||A x - b||^2 subject to x >= 0 (Lawson-Hanson active set), A
 * m x n row-major.  If sum_to_one, also sum(x) = 1, solved exactly as an
 * equality-constrained active set (an extra row of ones of moderate weight
 * only keeps the subproblems definite; see the source).  Returns 0, or -1 if
 * it did not converge within 3n + 30 outer iterations, if A or b holds a NaN
 * or infinity, or if n = 0 with sum_to_one.  work: NULL, or scratch of
 * mb_nnls_work_size(m, n) doubles. */
size_t mb_nnls_work_size(int m, int n);
int
mb_nnls(int m, int n, const double *a, const double *b, double *x, int sum_to_one, double *work);

/* Solves min x^T G x - 2 c^T x subject to x >= 0 (Lawson-Hanson active set
 * on the normal equations: G = A^T A, c = A^T b give min ||A x - b||^2), G
 * n x n symmetric positive semi-definite, row-major (nnls-gram.c).  Returns
 * 0, or -1 if it did not converge within 3n + 30 outer iterations or G or c
 * holds a NaN or infinity.  work: NULL, or scratch of
 * mb_nnls_gram_work_size(n) doubles. */
size_t mb_nnls_gram_work_size(int n);
int mb_nnls_gram(int n, const double *g, const double *c, double *x, double *work);

/* Sets the number of threads OpenBLAS may use (1 keeps results independent of
 * the machine's core count where a tool needs that). */
void mb_blas_threads(int n);

#endif
