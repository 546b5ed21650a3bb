/*
 * t-la - unit tests of lib/la/la.c and lib/la/nnls.c, one subcommand a concern:
 *
 *   t-la svd | pinv | gemm | nnls | nnls-simplex | nnls-kkt | bench
 *
 * Each test subcommand prints "name value" figures and exits 0 when every
 * check holds, or dies with the first failure.  bench prints timings only
 * (never asserted).  All inputs come from fixed seeds.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lapacke.h>

#include "la/mb-la.h"
#include "core/mb-core.h"
#include "probe/mb-capture.h" /* mb_monotonic, for the timings */

static struct mb_rng rng;

static double *
random_matrix(int m, int n)
{
	return mb_rng_normals(&rng, (size_t)m * n);
}

/* m x n of rank r: (m x r)(r x n) */
static double *
low_rank_matrix(int m, int n, int r)
{
	double *l = random_matrix(m, r), *rt = random_matrix(r, n);
	double *a = mb_calloc((size_t)m * n + 1, sizeof *a);
	for (int i = 0; i < m; i++)
		for (int k = 0; k < r; k++)
			for (int j = 0; j < n; j++)
				a[i * n + j] += l[i * r + k] * rt[k * n + j];
	free(l);
	free(rt);
	return a;
}

static double
frob(size_t count, const double *a)
{
	double s = 0;
	for (size_t i = 0; i < count; i++)
		s += a[i] * a[i];
	return sqrt(s);
}

/* ||X X^T - I||_max for r vectors of len elements, element k of vector i at
 * x[i * vstride + k * estride] (rows of a row-major matrix: len, 1; its
 * columns: 1, r) */
static double
orthonormality(int r, int len, const double *x, int vstride, int estride)
{
	double worst = 0;
	for (int i = 0; i < r; i++)
		for (int j = 0; j < r; j++) {
			double d = 0;
			for (int k = 0; k < len; k++)
				d += x[i * vstride + k * estride] * x[j * vstride + k * estride];
			d -= i == j;
			if (fabs(d) > worst)
				worst = fabs(d);
		}
	return worst;
}

/*
 * SVD.  LAPACK's SVD is backward stable: the computed factors reconstruct A
 * to a few times max(m, n) * DBL_EPSILON * ||A|| (about 1e-14 here) and are
 * orthonormal to the same order, so 1e-10 leaves four orders of margin while
 * any real mistake (a transposed factor, swapped U and V, a wrong leading
 * dimension) gives errors of order 1.
 */
static void
test_svd(void)
{
	static const int shapes[][3] = {
		/* m, n, rank (0: full) */
		{ 1, 1, 0 },
		{ 1, 7, 0 },
		{ 7, 1, 0 },
		{ 5, 5, 0 },
		{ 30, 8, 0 },
		{ 8, 30, 0 },
		{ 60, 60, 0 },
		{ 123, 17, 0 },
		{ 17, 123, 0 },
		{ 40, 25, 7 },
		{ 12, 30, 3 },
		{ 50, 50, 1 },
		{ 33, 20, 19 },
	};
	double worst_rec = 0, worst_orth = 0;
	for (size_t c = 0; c < sizeof shapes / sizeof shapes[0]; c++) {
		int m = shapes[c][0], n = shapes[c][1], rank = shapes[c][2];
		int r = m < n ? m : n;
		double *a = rank ? low_rank_matrix(m, n, rank) : random_matrix(m, n);
		double *u = mb_mallocarray((size_t)m * r, sizeof *u);
		double *vt = mb_mallocarray((size_t)r * n, sizeof *vt);
		double *s = mb_mallocarray((size_t)r, sizeof *s);
		double *s2 = mb_mallocarray((size_t)r, sizeof *s2);
		double *u2 = mb_mallocarray((size_t)(m > n ? m : n) * r, sizeof *u2);
		double *a_copy = mb_mallocarray((size_t)m * n, sizeof *a_copy);
		memcpy(a_copy, a, (size_t)m * n * sizeof *a);
		if (mb_svd(m, n, a, u, s, vt) != 0)
			mb_die("svd %dx%d: did not converge", m, n);
		if (memcmp(a, a_copy, (size_t)m * n * sizeof *a) != 0)
			mb_die("svd %dx%d: input modified", m, n);
		double anorm = frob((size_t)m * n, a), err = 0;
		for (int i = 0; i < m; i++)
			for (int j = 0; j < n; j++) {
				double t = a[i * n + j];
				for (int k = 0; k < r; k++)
					t -= u[i * r + k] * s[k] * vt[k * n + j];
				err += t * t;
			}
		err = sqrt(err) / anorm;
		if (!(err <= 1e-10))
			mb_die("svd %dx%d: reconstruction error %g", m, n, err);
		if (err > worst_rec)
			worst_rec = err;
		for (int k = 0; k < r; k++) {
			if (!(s[k] >= 0) || (k > 0 && s[k] > s[k - 1]))
				mb_die("svd %dx%d: singular values not descending at %d", m, n, k);
		}
		/* only the first `rank` singular vectors are determined for a
		 * rank-deficient matrix, but LAPACK still returns orthonormal
		 * bases, and the callers (mb-svd) rely on that */
		double ou = orthonormality(r, m, u, 1, r), ov = orthonormality(r, n, vt, n, 1);
		if (!(ou <= 1e-10) || !(ov <= 1e-10))
			mb_die("svd %dx%d: U or V not orthonormal (%g, %g)", m, n, ou, ov);
		if (ou > worst_orth)
			worst_orth = ou;
		if (ov > worst_orth)
			worst_orth = ov;
		if (rank) {
			/* the exact zeros come out at rounding level, ~1e-15 s[0] */
			for (int k = rank; k < r; k++)
				if (!(s[k] <= 1e-12 * s[0]))
					mb_die("svd %dx%d rank %d: s[%d] = %g not ~0", m, n, rank,
						k, s[k]);
			if (!(s[rank - 1] > 1e-6 * s[0]))
				mb_die("svd %dx%d rank %d: s[%d] too small", m, n, rank, rank - 1);
		}
		/* the partial forms give the same values (to rounding: dgesdd
		 * takes a different path without vectors) and the same U */
		if (mb_svd(m, n, a, NULL, s2, NULL) != 0)
			mb_die("svd %dx%d values only: did not converge", m, n);
		for (int k = 0; k < r; k++)
			if (!(fabs(s2[k] - s[k]) <= 1e-12 * s[0]))
				mb_die("svd %dx%d: values-only s[%d] %g vs %g", m, n, k, s2[k],
					s[k]);
		if (mb_svd(m, n, a, u2, s2, NULL) != 0)
			mb_die("svd %dx%d U only: did not converge", m, n);
		for (size_t i = 0; i < (size_t)m * r; i++)
			if (u2[i] != u[i])
				mb_die("svd %dx%d: U-only call gives a different U", m, n);
		if (mb_svd(m, n, a, NULL, s2, u2 /* as vt */) != 0 ||
			memcmp(u2, vt, (size_t)r * n * sizeof *vt) != 0)
			mb_die("svd %dx%d: V-only call gives a different V", m, n);
		free(a);
		free(u);
		free(vt);
		free(s);
		free(s2);
		free(u2);
		free(a_copy);
	}
	double bad[4] = { 1, NAN, 2, 3 }, s[2];
	if (mb_svd(2, 2, bad, NULL, s, NULL) != -1)
		mb_die("svd: NaN input not reported");
	printf("svd_reconstruction_max %.3g\n", worst_rec);
	printf("svd_orthonormality_max %.3g\n", worst_orth);
}

/*
 * Symmetric pseudo-inverse.  A = B D B^T with B n x r Gaussian and D = +-1
 * (so some cases are indefinite) has rank r; its nonzero eigenvalues stay
 * above ~1e-4 of the largest for these sizes while the zero ones come out at
 * ~1e-15, so rel_eps = 1e-10 separates them with a wide gap on both sides.
 * The Penrose conditions then hold to about cond * DBL_EPSILON (< 1e-11);
 * 1e-9 relative is the bound.  Sizes straddle the Jacobi / LAPACK switch
 * (n <= 7 / n >= 8) and the stack / heap switch (64).
 */
static double
penrose_error(int n, const double *x, const double *y, const double *target)
{
	/* ||x y x - target||_F / ||target||_F */
	double *xy = mb_calloc((size_t)n * n, sizeof *xy), err = 0;
	for (int i = 0; i < n; i++)
		for (int k = 0; k < n; k++)
			for (int j = 0; j < n; j++)
				xy[i * n + j] += x[i * n + k] * y[k * n + j];
	for (int i = 0; i < n; i++)
		for (int j = 0; j < n; j++) {
			double t = -target[i * n + j];
			for (int k = 0; k < n; k++)
				t += xy[i * n + k] * x[k * n + j];
			err += t * t;
		}
	free(xy);
	return sqrt(err) / frob((size_t)n * n, target);
}

static void
test_pinv(void)
{
	static const int cases[][2] = {
		/* n, rank */
		{ 1, 1 },
		{ 2, 1 },
		{ 4, 2 },
		{ 4, 4 },
		{ 10, 6 },
		{ 20, 20 },
		{ 20, 13 },
		{ 32, 31 },
		{ 33, 30 },
		{ 50, 20 },
		{ 64, 64 },
		{ 64, 10 },
		{ 70, 40 },
	};
	double worst = 0;
	for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
		int n = cases[c][0], r = cases[c][1];
		double *b = random_matrix(n, r);
		double *a = mb_calloc((size_t)n * n, sizeof *a);
		for (int i = 0; i < n; i++)
			for (int j = 0; j < n; j++)
				for (int k = 0; k < r; k++)
					a[i * n + j] += b[i * r + k] * b[j * r + k] *
						(c % 2 && k % 3 == 1 ? -1 : 1);
		double *ainv = mb_mallocarray((size_t)n * n, sizeof *ainv);
		double *ainv2 = mb_mallocarray((size_t)n * n, sizeof *ainv2);
		double *work = mb_mallocarray(mb_pinv_sym_work_size(n), sizeof *work);
		int rank = mb_pinv_sym(n, a, ainv, 1e-10);
		if (rank != r)
			mb_die("pinv n=%d: rank %d, expected %d", n, rank, r);
		double e1 = penrose_error(n, a, ainv, a), e2 = penrose_error(n, ainv, a, ainv);
		if (!(e1 <= 1e-9) || !(e2 <= 1e-9))
			mb_die("pinv n=%d rank %d: A A+ A error %g, A+ A A+ error %g", n, r, e1,
				e2);
		if (e1 > worst)
			worst = e1;
		if (e2 > worst)
			worst = e2;
		for (int i = 0; i < n; i++)
			for (int j = 0; j < i; j++)
				if (ainv[i * n + j] != ainv[j * n + i])
					mb_die("pinv n=%d: result not symmetric", n);
		if (mb_pinv_sym_work(n, a, ainv2, 1e-10, work) != r ||
			memcmp(ainv, ainv2, (size_t)n * n * sizeof *ainv) != 0)
			mb_die("pinv n=%d: workspace variant differs", n);
		/* a huge rel_eps keeps only the largest eigenvalue (the rest are
		 * well below it for a Gaussian B) */
		if (r > 1 && mb_pinv_sym(n, a, ainv2, 0.999) != 1)
			mb_die("pinv n=%d: rel_eps 0.999 did not leave rank 1", n);
		free(a);
		free(b);
		free(ainv);
		free(ainv2);
		free(work);
	}
	double zero[9] = { 0 }, out[9], bad[4] = { 1, 0, 0, INFINITY };
	if (mb_pinv_sym(3, zero, out, 1e-10) != 0)
		mb_die("pinv: zero matrix has nonzero rank");
	for (int i = 0; i < 9; i++)
		if (out[i] != 0)
			mb_die("pinv: pseudo-inverse of 0 is not 0");
	if (mb_pinv_sym(2, bad, out, 1e-10) != 0 || !isnan(out[0]))
		mb_die("pinv: infinite input not turned into NaN");
	/* a known case: diag(4, 1e-14) with rel_eps 1e-10 -> diag(1/4, 0) */
	double d[4] = { 4, 0, 0, 1e-14 };
	if (mb_pinv_sym(2, d, out, 1e-10) != 1 || fabs(out[0] - 0.25) > 1e-15 || out[1] != 0 ||
		out[2] != 0 || out[3] != 0)
		mb_die("pinv: diag(4, 1e-14) gave rank-2 or wrong values");
	printf("pinv_penrose_max %.3g\n", worst);
}

/*
 * sgemm / dgemm against a naive loop in long double.  The standard bound for
 * a computed dot product of length k is |error| <= k u sum |a_i b_i| (u the
 * unit roundoff); with alpha, beta and the final addition we allow
 * (k + 3) u (|alpha| sum |a b| + |beta c|), entry by entry.  Blocked and FMA
 * kernels satisfy it; a wrong transpose or leading dimension misses it by
 * orders of magnitude.
 */
static void
test_gemm(void)
{
	static const int shapes[][3] = {
		{ 1, 1, 1 },
		{ 3, 5, 7 },
		{ 17, 13, 31 },
		{ 64, 1, 9 },
		{ 1, 40, 3 },
		{ 33, 65, 129 },
	};
	double worst = 0;
	for (size_t c = 0; c < sizeof shapes / sizeof shapes[0]; c++)
		for (int ta = 0; ta < 2; ta++)
			for (int tb = 0; tb < 2; tb++)
				for (int prec = 0; prec < 2; prec++) {
					int m = shapes[c][0], n = shapes[c][1], k = shapes[c][2];
					/* stored shapes of op(A) = m x k, op(B) = k x n, padded rows */
					int ar = ta ? k : m, ac = ta ? m : k, br = tb ? n : k,
					    bc = tb ? k : n;
					int lda = ac + 3, ldb = bc + 1, ldc = n + 2;
					double alpha = 0.7, beta = -1.3;
					double *a = random_matrix(ar, lda),
					       *b = random_matrix(br, ldb);
					double *c0 = random_matrix(m, ldc);
					double *cd = mb_mallocarray((size_t)m * ldc, sizeof *cd);
					float *af = mb_mallocarray((size_t)ar * lda, sizeof *af);
					float *bf = mb_mallocarray((size_t)br * ldb, sizeof *bf);
					float *cf = mb_mallocarray((size_t)m * ldc, sizeof *cf);
					/* round inputs to float so both precisions see the same numbers */
					for (int i = 0; i < ar * lda; i++)
						a[i] = af[i] = (float)a[i];
					for (int i = 0; i < br * ldb; i++)
						b[i] = bf[i] = (float)b[i];
					for (int i = 0; i < m * ldc; i++)
						cd[i] = c0[i] = cf[i] = (float)c0[i];
					double u = prec ? DBL_EPSILON / 2 : FLT_EPSILON / 2;
					if (prec)
						mb_dgemm(ta, tb, m, n, k, alpha, a, lda, b, ldb,
							beta, cd, ldc);
					else
						mb_sgemm(ta, tb, m, n, k, (float)alpha, af, lda, bf,
							ldb, (float)beta, cf, ldc);
					for (int i = 0; i < m; i++) {
						for (int j = 0; j < ldc; j++) {
							double got = prec ? cd[i * ldc + j]
									  : cf[i * ldc + j];
							if (j >=
								n) { /* padding must be untouched */
								if (got != c0[i * ldc + j])
									mb_die("gemm: wrote into "
									       "the padding of C");
								continue;
							}
							long double sum = 0, mag = 0;
							for (int l = 0; l < k; l++) {
								double x = ta ? a[l * lda + i]
									      : a[i * lda + l];
								double y = tb ? b[j * ldb + l]
									      : b[l * ldb + j];
								sum += (long double)x * y;
								mag += fabsl((long double)x * y);
							}
							long double want =
								(long double)(prec ? alpha
										   : (float)alpha) *
									sum +
								(long double)(prec ? beta
										   : (float)beta) *
									c0[i * ldc + j];
							double bound = (k + 3) * u *
								(double)(fabs(alpha) * mag +
									fabs(beta *
										c0[i * ldc + j]));
							double err = fabs((double)(got - want));
							if (!(err <= bound))
								mb_die("%cgemm %dx%dx%d ta=%d "
								       "tb=%d: C[%d][%d] off by %g "
								       "(bound %g)",
									prec ? 'd' : 's', m, n, k,
									ta, tb, i, j, err, bound);
							if (bound > 0 && err / bound > worst)
								worst = err / bound;
						}
					}
					free(a);
					free(b);
					free(c0);
					free(cd);
					free(af);
					free(bf);
					free(cf);
				}
	printf("gemm_error_over_bound_max %.3g\n", worst);
}

/* ---- NNLS ---- */

static double
objective(int m, int n, const double *a, const double *b, const double *x)
{
	double s = 0;
	for (int i = 0; i < m; i++) {
		double r = -b[i];
		for (int j = 0; j < n; j++)
			r += a[i * n + j] * x[j];
		s += r * r;
	}
	return s;
}

/*
 * Least squares restricted to the columns in mask (and sum(z) = 1 when
 * constrained) by Gaussian elimination with partial pivoting on the KKT
 * system, in long double: an independent and more precise route than the
 * library's.  Returns -1 if that system is singular (dependent columns).
 */
static int
subset_ls(int m, int n, const double *a, const double *b, unsigned mask, int constrained, double *x)
{
	int idx[32], p = 0;
	for (int j = 0; j < n; j++)
		if (mask >> j & 1)
			idx[p++] = j;
	int q = p + (constrained != 0);
	long double k[33][34];
	for (int i = 0; i < p; i++) {
		for (int j = 0; j < p; j++) {
			long double g = 0;
			for (int r = 0; r < m; r++)
				g += (long double)a[r * n + idx[i]] * a[r * n + idx[j]];
			k[i][j] = g;
		}
		long double c = 0;
		for (int r = 0; r < m; r++)
			c += (long double)a[r * n + idx[i]] * b[r];
		k[i][q] = c;
		if (constrained)
			k[i][p] = k[p][i] = 1;
	}
	if (constrained) {
		k[p][p] = 0;
		k[p][q] = 1;
	}
	long double scale = 0;
	for (int i = 0; i < q; i++)
		for (int j = 0; j < q; j++)
			if (fabsl(k[i][j]) > scale)
				scale = fabsl(k[i][j]);
	for (int col = 0; col < q; col++) {
		int piv = col;
		for (int i = col + 1; i < q; i++)
			if (fabsl(k[i][col]) > fabsl(k[piv][col]))
				piv = i;
		if (fabsl(k[piv][col]) <= 1e-13L * scale)
			return -1;
		for (int j = 0; j <= q; j++) {
			long double t = k[col][j];
			k[col][j] = k[piv][j];
			k[piv][j] = t;
		}
		for (int i = col + 1; i < q; i++) {
			long double f = k[i][col] / k[col][col];
			for (int j = col; j <= q; j++)
				k[i][j] -= f * k[col][j];
		}
	}
	long double sol[33];
	for (int i = q - 1; i >= 0; i--) {
		long double t = k[i][q];
		for (int j = i + 1; j < q; j++)
			t -= k[i][j] * sol[j];
		sol[i] = t / k[i][i];
	}
	memset(x, 0, (size_t)n * sizeof *x);
	for (int i = 0; i < p; i++)
		x[idx[i]] = (double)sol[i];
	return 0;
}

/* Brute force: the optimum has some support S on which it is the
 * (constrained) least squares solution with all weights positive, so the
 * best such candidate over all 2^n supports is the answer. */
static double
brute_force(int m, int n, const double *a, const double *b, int constrained, double *best_x)
{
	double best = INFINITY, *z = mb_mallocarray((size_t)n, sizeof *z);
	for (unsigned mask = constrained ? 1 : 0; mask < 1u << n; mask++) {
		if (subset_ls(m, n, a, b, mask, constrained, z) != 0)
			continue;
		int ok = 1;
		for (int j = 0; j < n; j++)
			if (mask >> j & 1 && !(z[j] > 0))
				ok = 0;
		if (!ok)
			continue;
		double f = objective(m, n, a, b, z);
		if (f < best) {
			best = f;
			memcpy(best_x, z, (size_t)n * sizeof *z);
		}
	}
	free(z);
	return best;
}

/* Does the unconstrained (or only sum-constrained) least squares solution
 * have a negative weight?  Then the bound constraint matters. */
static int
bounds_matter(int m, int n, const double *a, const double *b, int constrained)
{
	double z[32];
	if (subset_ls(m, n, a, b, (1u << n) - 1, constrained, z) != 0)
		return 1;
	for (int j = 0; j < n; j++)
		if (z[j] < 0)
			return 1;
	return 0;
}

/*
 * NNLS against brute force on small random problems.  With m >= n (m >= n - 1
 * under the sum constraint) Gaussian A has full column rank, the solution is
 * unique, and both routes compute it to ~cond^2 * 1e-16 < 1e-12 (condition
 * numbers here are below ~1e2), so 1e-8 on x is safe yet tight enough to
 * catch a wrong active set (which moves x by order 1).  Wider problems
 * (m < n) may have many solutions; there we compare the objective only, to
 * 1e-9 relative.  Objectives must never beat brute force by more than
 * rounding either, which would mean an infeasible x.
 */
static void
test_nnls_brute(int constrained)
{
	int problems = 0, narrow = 0, mattered = 0, wide = 0;
	double worst_x = 0, worst_f = 0;
	for (int n = 1; n <= 8; n++)
		for (int trial = 0; trial < 40; trial++) {
			int m_min = constrained ? (n > 1 ? n - 1 : 1) : n;
			int m = trial < 30 ? m_min + (int)mb_rng_below(&rng, 7)
					   : 1 + (int)mb_rng_below(&rng, (uint64_t)n); /* wide */
			double *a = random_matrix(m, n), *b = random_matrix(m, 1);
			/* shift some problems so b lies partly inside the cone */
			if (trial % 3 == 0)
				for (int i = 0; i < m; i++)
					for (int j = 0; j < n; j++)
						b[i] += 0.3 * a[i * n + j];
			double x[8], xb[8];
			double *work = trial % 2
				? mb_mallocarray(mb_nnls_work_size(m, n), sizeof *work)
				: NULL;
			if (mb_nnls(m, n, a, b, x, constrained, work) != 0)
				mb_die("nnls %dx%d: did not converge", m, n);
			double fb = brute_force(m, n, a, b, constrained, xb);
			double f = objective(m, n, a, b, x), sum = 0;
			for (int j = 0; j < n; j++) {
				if (!(x[j] >= 0))
					mb_die("nnls %dx%d: x[%d] = %g < 0", m, n, j, x[j]);
				sum += x[j];
			}
			/* the library divides by the sum, so only rounding is left */
			if (constrained && !(fabs(sum - 1) <= 1e-9))
				mb_die("nnls %dx%d: sum(x) = %.17g", m, n, sum);
			double df = (f - fb) / (1 + fb);
			if (!(df <= 1e-9) || !(df >= -1e-9))
				mb_die("nnls %dx%d: objective %.17g, brute force %.17g", m, n, f,
					fb);
			if (fabs(df) > worst_f)
				worst_f = fabs(df);
			int unique = constrained ? m >= n - 1 : m >= n;
			if (trial < 30 && unique) {
				for (int j = 0; j < n; j++) {
					double d = fabs(x[j] - xb[j]);
					if (!(d <= 1e-8))
						mb_die("nnls %dx%d: x[%d] = %.17g, brute force "
						       "%.17g",
							m, n, j, x[j], xb[j]);
					if (d > worst_x)
						worst_x = d;
				}
			} else {
				wide++;
			}
			problems++;
			if (trial < 30) {
				narrow++;
				mattered += bounds_matter(m, n, a, b, constrained);
			}
			free(a);
			free(b);
			free(work);
		}
	/* the test means something only if the bounds were often active */
	if (mattered < narrow / 4)
		mb_die("nnls: only %d of %d problems had active bounds", mattered, narrow);
	const char *tag = constrained ? "nnls_simplex" : "nnls";
	printf("%s_problems %d\n%s_bounds_active %d\n%s_wide %d\n", tag, problems, tag, mattered,
		tag, wide);
	printf("%s_x_error_max %.3g\n%s_objective_error_max %.3g\n", tag, worst_x, tag, worst_f);
}

/* Hand-made cases where the answer is known exactly. */
static void
test_nnls_known(void)
{
	double x[3];
	/* A = I, b = (1, -1): least squares says (1, -1), NNLS (1, 0). */
	double i2[4] = { 1, 0, 0, 1 }, b1[2] = { 1, -1 };
	if (mb_nnls(2, 2, i2, b1, x, 0, NULL) != 0 || fabs(x[0] - 1) > 1e-15 || x[1] != 0)
		mb_die("nnls: I x = (1, -1) gave (%g, %g), expected (1, 0)", x[0], x[1]);
	/* A = I, b = (2, -1): (2, -1) already sums to 1, so only the bound
	 * separates it from the simplex answer (1, 0). */
	double b2[2] = { 2, -1 };
	if (mb_nnls(2, 2, i2, b2, x, 1, NULL) != 0 || fabs(x[0] - 1) > 1e-15 || x[1] != 0)
		mb_die("nnls simplex: I x = (2, -1) gave (%g, %g), expected (1, 0)", x[0], x[1]);
	/* b = (0.2, 0.3, 0.5) = I x exactly: the simplex answer is b itself. */
	double i3[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, b3[3] = { 0.2, 0.3, 0.5 };
	if (mb_nnls(3, 3, i3, b3, x, 1, NULL) != 0 || fabs(x[0] - 0.2) > 1e-15 ||
		fabs(x[1] - 0.3) > 1e-15 || fabs(x[2] - 0.5) > 1e-15)
		mb_die("nnls simplex: interior point not recovered");
	/* duplicate columns and more columns than rows: the simplex problem
	 * min |x1 + x2 + 2 x3 - 1.5| over the simplex has optimum 0 */
	double dup[3] = { 1, 1, 2 }, b4[1] = { 1.5 };
	if (mb_nnls(1, 3, dup, b4, x, 1, NULL) != 0 || fabs(objective(1, 3, dup, b4, x)) > 1e-28)
		mb_die("nnls simplex: dependent columns");
	/* an all-zero A: unconstrained x = 0, simplex any point of it */
	double zero[6] = { 0 }, b5[2] = { 1, 2 };
	if (mb_nnls(2, 3, zero, b5, x, 0, NULL) != 0 || x[0] || x[1] || x[2])
		mb_die("nnls: zero A did not give x = 0");
	if (mb_nnls(2, 3, zero, b5, x, 1, NULL) != 0 || fabs(x[0] + x[1] + x[2] - 1) > 1e-15)
		mb_die("nnls simplex: zero A did not give a point of the simplex");
	double nan_b[2] = { NAN, 1 };
	if (mb_nnls(2, 2, i2, nan_b, x, 0, NULL) != -1)
		mb_die("nnls: NaN in b not reported");
	printf("nnls_known_cases 7\n");
}

/*
 * The sizes the tools use, too big for brute force: check the optimality
 * (KKT) conditions directly.  At the solution x >= 0 and, with
 * w = A^T (b - A x) - lambda (lambda the multiplier of sum(x) = 1, 0 without
 * it), w_j = 0 where x_j > 0 and w_j <= 0 where x_j = 0.  lambda is
 * recovered as the mean of a_j . r over the support.  The library stops when
 * max w_j is below ~1e-12 of |A| |b|; the check allows 1e-8 of it, so it
 * tests the stopping logic rather than rounding.
 */
static void
test_nnls_kkt(void)
{
	static const int sizes[][2] = {
		{ 50, 10 },
		{ 200, 20 },
		{ 50, 300 },
		{ 20, 50 },
		{ 200, 50 },
		{ 3, 40 },
	};
	double worst = 0;
	for (size_t c = 0; c < sizeof sizes / sizeof sizes[0]; c++)
		for (int constrained = 0; constrained < 2; constrained++)
			for (int kind = 0; kind < 3; kind++) {
				int m = sizes[c][0], n = sizes[c][1];
				double *a = random_matrix(m, n), *b = random_matrix(m, 1);
				if (kind ==
					1) /* positive data like BRDF samples: correlated columns */
					for (int i = 0; i < m * n; i++)
						a[i] = fabs(a[i]) + 2;
				if (kind == 2) { /* b inside the cone (or the simplex's image) */
					double *xt = random_matrix(n, 1), s = 0;
					for (int j = 0; j < n; j++) {
						xt[j] = j % 3 ? 0 : fabs(xt[j]);
						s += xt[j];
					}
					for (int i = 0; i < m; i++) {
						b[i] = 0;
						for (int j = 0; j < n; j++)
							b[i] += a[i * n + j] * xt[j] / s;
					}
					free(xt);
				}
				double *x = mb_mallocarray((size_t)n, sizeof *x),
				       *r = mb_mallocarray((size_t)m, sizeof *r);
				if (mb_nnls(m, n, a, b, x, constrained, NULL) != 0)
					mb_die("nnls %dx%d: did not converge", m, n);
				double sum = 0;
				for (int j = 0; j < n; j++) {
					if (!(x[j] >= 0))
						mb_die("nnls %dx%d: negative x", m, n);
					sum += x[j];
				}
				if (constrained && !(fabs(sum - 1) <= 1e-9))
					mb_die("nnls %dx%d: sum %.17g", m, n, sum);
				for (int i = 0; i < m; i++) {
					r[i] = b[i];
					for (int j = 0; j < n; j++)
						r[i] -= a[i * n + j] * x[j];
				}
				double lambda = 0;
				int support = 0;
				if (constrained) {
					for (int j = 0; j < n; j++)
						if (x[j] > 0) {
							for (int i = 0; i < m; i++)
								lambda += a[i * n + j] * r[i];
							support++;
						}
					lambda /= support;
				}
				double scale = frob((size_t)m * n, a) * (frob((size_t)m, b) + 1),
				       viol = 0;
				for (int j = 0; j < n; j++) {
					double w = -lambda;
					for (int i = 0; i < m; i++)
						w += a[i * n + j] * r[i];
					double v = x[j] > 0 ? fabs(w) : w;
					if (v > viol)
						viol = v;
				}
				if (!(viol <= 1e-8 * scale))
					mb_die("nnls %dx%d %s kind %d: KKT violated by %g (scale "
					       "%g)",
						m, n, constrained ? "simplex" : "plain", kind, viol,
						scale);
				if (viol / scale > worst)
					worst = viol / scale;
				free(a);
				free(b);
				free(x);
				free(r);
			}
	printf("nnls_kkt_violation_max %.3g\n", worst);
}

/* ---- timings ---- */

/* baseline: the pseudo-inverse through LAPACK's dsyevd with preallocated
 * workspace, as mb_pinv_sym does above its Jacobi range */
static int
pinv_dsyevd(int n, const double *a, double *ainv, double rel_eps, double *work, lapack_int *iwork)
{
	double *q = work, *eig = work + n * n, *lw = eig + n;
	memcpy(q, a, (size_t)n * n * sizeof *q);
	if (LAPACKE_dsyevd_work(LAPACK_COL_MAJOR, 'V', 'U', n, q, n, eig, lw, 1 + 6 * n + 2 * n * n,
		    iwork, 3 + 5 * n) != 0)
		return -1;
	double big = fabs(eig[n - 1]) > fabs(eig[0]) ? fabs(eig[n - 1]) : fabs(eig[0]);
	int rank = 0;
	memset(ainv, 0, (size_t)n * n * sizeof *ainv);
	for (int i = 0; i < n; i++) {
		if (fabs(eig[i]) < rel_eps * big || eig[i] == 0)
			continue;
		rank++;
		for (int j = 0; j < n; j++)
			for (int k = 0; k < n; k++)
				ainv[j * n + k] += q[i * n + j] * q[i * n + k] / eig[i];
	}
	return rank;
}

static void
bench(void)
{
	static const int ns[] = { 4, 6, 8, 10, 12, 20, 32, 50 };
	for (size_t c = 0; c < sizeof ns / sizeof ns[0]; c++) {
		int n = ns[c], reps = 2000000 / (n * n * n / 8 + 50);
		double *b = random_matrix(n, n + 3), *a = mb_calloc((size_t)n * n, sizeof *a);
		for (int i = 0; i < n; i++)
			for (int j = 0; j < n; j++)
				for (int k = 0; k < n + 3; k++)
					a[i * n + j] += b[i * (n + 3) + k] * b[j * (n + 3) + k];
		double *ainv = mb_mallocarray((size_t)n * n, sizeof *ainv);
		double *work = mb_mallocarray((size_t)(3 * n * n + 8 * n + 8), sizeof *work);
		lapack_int *iwork = mb_mallocarray((size_t)(5 * n + 3), sizeof *iwork);
		double sink = 0, t0 = mb_monotonic();
		for (int r = 0; r < reps; r++) {
			a[0] += 1e-12;
			sink += mb_pinv_sym(n, a, ainv, 1e-10) + ainv[0];
		}
		double t1 = mb_monotonic();
		for (int r = 0; r < reps; r++) {
			a[0] += 1e-12;
			sink += pinv_dsyevd(n, a, ainv, 1e-10, work, iwork) + ainv[0];
		}
		double t2 = mb_monotonic();
		printf("pinv_ns_n%d %.0f\npinv_dsyevd_ns_n%d %.0f\n", n, 1e9 * (t1 - t0) / reps, n,
			1e9 * (t2 - t1) / reps);
		if (sink == 42.4242)
			printf("!\n");
		free(a);
		free(b);
		free(ainv);
		free(work);
		free(iwork);
	}
	static const int sizes[][2] = { { 50, 10 }, { 200, 20 }, { 50, 300 } };
	for (size_t c = 0; c < sizeof sizes / sizeof sizes[0]; c++)
		for (int constrained = 0; constrained < 2; constrained++) {
			int m = sizes[c][0], n = sizes[c][1], reps = 20000000 / (m * n * 10);
			double *a = random_matrix(m, n), *b = random_matrix(m, 1);
			for (int i = 0; i < m * n; i++) /* BRDF-like: positive, correlated */
				a[i] = fabs(a[i]) + 1;
			for (int i = 0; i < m; i++)
				b[i] = fabs(b[i]) + 1.5 * n;
			double *x = mb_mallocarray((size_t)n, sizeof *x);
			double *work = mb_mallocarray(mb_nnls_work_size(m, n), sizeof *work);
			double t0 = mb_monotonic();
			for (int r = 0; r < reps; r++)
				if (mb_nnls(m, n, a, b, x, constrained, work) != 0)
					mb_die("bench nnls: did not converge");
			double t1 = mb_monotonic();
			int support = 0;
			for (int j = 0; j < n; j++)
				support += x[j] > 0;
			printf("nnls%s_us_m%d_n%d %.2f (support %d)\n",
				constrained ? "_simplex" : "", m, n, 1e6 * (t1 - t0) / reps,
				support);
			free(a);
			free(b);
			free(x);
			free(work);
		}
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, "t-la svd|pinv|gemm|nnls|nnls-simplex|nnls-kkt|bench");
	if (argc != 2)
		mb_usage();
	mb_rng_seed(&rng, 20100725);
	mb_blas_threads(1);
	const char *what = argv[1];
	if (strcmp(what, "svd") == 0)
		test_svd();
	else if (strcmp(what, "pinv") == 0)
		test_pinv();
	else if (strcmp(what, "gemm") == 0)
		test_gemm();
	else if (strcmp(what, "nnls") == 0) {
		test_nnls_known();
		test_nnls_brute(0);
	} else if (strcmp(what, "nnls-simplex") == 0)
		test_nnls_brute(1);
	else if (strcmp(what, "nnls-kkt") == 0)
		test_nnls_kkt();
	else if (strcmp(what, "bench") == 0)
		bench();
	else
		mb_usage();
	mb_close_stdout();
	return 0;
}
