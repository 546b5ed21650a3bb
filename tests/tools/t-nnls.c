/*
 * t-nnls - unit tests of lib/la/nnls-gram.c (NNLS on the normal equations),
 * one subcommand a concern:
 *
 *   t-nnls known | agree | kkt
 *
 * known: hand-made cases with exact answers.  agree: random problems solved
 * both from A (mb_nnls, itself checked against brute force by t-la) and from
 * G = A^T A, c = A^T b (mb_nnls_gram).  kkt: optimality conditions at the
 * sizes mb-eval meets.  Each prints "name value" figures and exits 0 when
 * every check holds, or dies with the first failure.  Fixed seeds.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "la/mb-la.h"
#include "core/mb-core.h"

static const char usage[] = "t-nnls known | agree | kkt";

static struct mb_rng rng;

static double *
random_matrix(int m, int n)
{
	return mb_rng_normals(&rng, (size_t)m * n);
}

/* G = A^T A and c = A^T b */
static void
normal_equations(int m, int n, const double *a, const double *b, double *g, double *c)
{
	for (int j = 0; j < n; j++) {
		c[j] = 0;
		for (int i = 0; i < m; i++)
			c[j] += a[(size_t)i * n + j] * b[i];
		for (int l = 0; l < n; l++) {
			double s = 0;
			for (int i = 0; i < m; i++)
				s += a[(size_t)i * n + j] * a[(size_t)i * n + l];
			g[(size_t)j * n + l] = s;
		}
	}
}

static double
objective(int m, int n, const double *a, const double *b, const double *x)
{
	double f = 0;
	for (int i = 0; i < m; i++) {
		double r = b[i];
		for (int j = 0; j < n; j++)
			r -= a[(size_t)i * n + j] * x[j];
		f += r * r;
	}
	return f;
}

static void
test_known(void)
{
	double x[3];
	/* G = I, c = (1, -1): the unconstrained optimum (1, -1), NNLS (1, 0) */
	double i2[4] = { 1, 0, 0, 1 }, c1[2] = { 1, -1 };
	if (mb_nnls_gram(2, i2, c1, x, NULL) != 0 || x[0] != 1 || x[1] != 0)
		mb_die("I x = (1, -1) gave (%g, %g), expected (1, 0)", x[0], x[1]);
	/* an interior optimum: G = [[2, 1], [1, 2]], c = G (0.25, 0.5) */
	double g2[4] = { 2, 1, 1, 2 }, c2[2] = { 1, 1.25 };
	if (mb_nnls_gram(2, g2, c2, x, NULL) != 0 || fabs(x[0] - 0.25) > 1e-15 ||
		fabs(x[1] - 0.5) > 1e-15)
		mb_die("interior optimum: (%.17g, %.17g), expected (0.25, 0.5)", x[0], x[1]);
	/* the same with the first bound active: c = (-1, 1) -> (0, 0.5) */
	double c3[2] = { -1, 1 };
	if (mb_nnls_gram(2, g2, c3, x, NULL) != 0 || x[0] != 0 || fabs(x[1] - 0.5) > 1e-15)
		mb_die("one bound active: (%.17g, %.17g), expected (0, 0.5)", x[0], x[1]);
	/* duplicate columns (singular G): A = [1 1 2], b = 3; any x with
	 * x1 + x2 + 2 x3 = 3 is optimal, the objective must reach 0 */
	double a4[3] = { 1, 1, 2 }, b4[1] = { 3 }, g4[9], c4[3];
	normal_equations(1, 3, a4, b4, g4, c4);
	if (mb_nnls_gram(3, g4, c4, x, NULL) != 0 || objective(1, 3, a4, b4, x) > 1e-28 ||
		x[0] < 0 || x[1] < 0 || x[2] < 0)
		mb_die("dependent columns: objective %g", objective(1, 3, a4, b4, x));
	/* G = 0 (a zero representative): x = 0 */
	double z9[9] = { 0 }, c5[3] = { 0 };
	if (mb_nnls_gram(3, z9, c5, x, NULL) != 0 || x[0] || x[1] || x[2])
		mb_die("zero G did not give x = 0");
	/* c <= 0 everywhere: x = 0 */
	double c6[2] = { -1, -2 };
	if (mb_nnls_gram(2, g2, c6, x, NULL) != 0 || x[0] || x[1])
		mb_die("c <= 0 did not give x = 0");
	double nan_c[2] = { NAN, 1 };
	if (mb_nnls_gram(2, i2, nan_c, x, NULL) != -1)
		mb_die("NaN in c not reported");
	double inf_g[4] = { 1, INFINITY, INFINITY, 1 };
	if (mb_nnls_gram(2, inf_g, c1, x, NULL) != -1)
		mb_die("infinity in G not reported");
	if (mb_nnls_gram(0, NULL, NULL, NULL, NULL) != 0)
		mb_die("n = 0 is the empty problem");
	printf("nnls_gram_known_cases 9\n");
}

/*
 * Against mb_nnls on the same problems.  With m >= n + 2 Gaussian A has full
 * column rank and condition number below ~1e2, so the unique solution is
 * computed by both routes to ~cond^2 1e-16 (the normal equations square it):
 * 1e-9 on x catches a wrong active set (which moves x by order 1).  Wide
 * problems (m < n) have many solutions: the objectives must agree to 1e-9
 * relative.  Some right-hand sides are pushed into the cone so that bounds
 * are both active and inactive.
 */
static void
test_agree(void)
{
	int problems = 0, active = 0;
	double worst_x = 0, worst_f = 0;
	for (int n = 1; n <= 40; n += (n < 10 ? 1 : 5))
		for (int trial = 0; trial < 20; trial++) {
			int m = trial < 14 ? n + 2 + (int)mb_rng_below(&rng, 20)
					   : 1 + (int)mb_rng_below(&rng, (uint64_t)n);
			double *a = random_matrix(m, n), *b = random_matrix(m, 1);
			if (trial % 2)
				for (int i = 0; i < m; i++)
					for (int j = 0; j < n; j++)
						b[i] += 0.5 * fabs(a[(size_t)i * n + j]);
			double *g = mb_mallocarray((size_t)n * n, sizeof *g),
			       *c = mb_mallocarray((size_t)n, sizeof *c),
			       *x = mb_mallocarray((size_t)n, sizeof *x),
			       *xa = mb_mallocarray((size_t)n, sizeof *xa);
			double *work = trial % 3
				? mb_mallocarray(mb_nnls_gram_work_size(n), sizeof *work)
				: NULL;
			normal_equations(m, n, a, b, g, c);
			if (mb_nnls_gram(n, g, c, x, work) != 0)
				mb_die("gram %dx%d: did not converge", m, n);
			if (mb_nnls(m, n, a, b, xa, 0, NULL) != 0)
				mb_die("nnls %dx%d: did not converge", m, n);
			int zeros = 0;
			for (int j = 0; j < n; j++) {
				if (!(x[j] >= 0))
					mb_die("gram %dx%d: x[%d] = %g < 0", m, n, j, x[j]);
				zeros += x[j] == 0;
			}
			active += zeros > 0 && zeros < n;
			double f = objective(m, n, a, b, x), fa = objective(m, n, a, b, xa);
			double df = fabs(f - fa) / (1 + fa);
			if (!(df <= 1e-9))
				mb_die("gram %dx%d: objective %.17g, mb_nnls %.17g", m, n, f, fa);
			worst_f = fmax(worst_f, df);
			if (trial < 14)
				for (int j = 0; j < n; j++) {
					double d = fabs(x[j] - xa[j]);
					if (!(d <= 1e-9))
						mb_die("gram %dx%d: x[%d] = %.17g, mb_nnls %.17g",
							m, n, j, x[j], xa[j]);
					worst_x = fmax(worst_x, d);
				}
			problems++;
			free(a);
			free(b);
			free(g);
			free(c);
			free(x);
			free(xa);
			free(work);
		}
	if (active < problems / 4)
		mb_die("only %d of %d problems had some but not all bounds active", active,
			problems);
	printf("nnls_gram_problems %d\nnnls_gram_bounds_active %d\n", problems, active);
	printf("nnls_gram_x_error_max %.3g\nnnls_gram_objective_error_max %.3g\n", worst_x,
		worst_f);
}

/*
 * mb-eval's sizes: up to hundreds of positive, strongly correlated columns
 * (representatives' BRDF vectors), right-hand sides in and out of the cone.
 * At the solution w = c - G x is 0 on the support and <= 0 off it.  The
 * solver stops at ~1e-13 of |c| + |G| |x|_1; 1e-8 of it tests the stopping
 * logic rather than rounding.
 */
static void
test_kkt(void)
{
	static const int sizes[][2] = { { 400, 50 }, { 2000, 300 }, { 100, 300 }, { 30, 80 } };
	double worst = 0;
	for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++)
		for (int kind = 0; kind < 3; kind++) {
			int m = sizes[s][0], n = sizes[s][1];
			double *a = random_matrix(m, n), *b = random_matrix(m, 1);
			if (kind >= 1)
				for (size_t i = 0; i < (size_t)m * n; i++)
					a[i] = fabs(a[i]) + 1;
			if (kind == 2) /* b in the cone: a positive mix of every 7th column */
				for (int i = 0; i < m; i++) {
					b[i] = 0;
					for (int j = 0; j < n; j += 7)
						b[i] += 0.1 * a[(size_t)i * n + j];
				}
			double *g = mb_mallocarray((size_t)n * n, sizeof *g),
			       *c = mb_mallocarray((size_t)n, sizeof *c),
			       *x = mb_mallocarray((size_t)n, sizeof *x);
			normal_equations(m, n, a, b, g, c);
			if (mb_nnls_gram(n, g, c, x, NULL) != 0)
				mb_die("gram %dx%d kind %d: did not converge", m, n, kind);
			double gmax = 0, cmax = 0, xsum = 0, viol = 0;
			for (int j = 0; j < n; j++) {
				if (!(x[j] >= 0))
					mb_die("gram %dx%d: negative x", m, n);
				gmax = fmax(gmax, g[(size_t)j * n + j]);
				cmax = fmax(cmax, fabs(c[j]));
				xsum += x[j];
			}
			for (int j = 0; j < n; j++) {
				double w = c[j];
				for (int l = 0; l < n; l++)
					w -= g[(size_t)j * n + l] * x[l];
				viol = fmax(viol, x[j] > 0 ? fabs(w) : w);
			}
			double scale = cmax + gmax * xsum;
			if (!(viol <= 1e-8 * scale))
				mb_die("gram %dx%d kind %d: KKT violated by %g (scale %g)", m, n,
					kind, viol, scale);
			if (kind == 2 && !(objective(m, n, a, b, x) <= 1e-16 * (1 + cmax)))
				mb_die("gram %dx%d: b in the cone left %g", m, n,
					objective(m, n, a, b, x));
			worst = fmax(worst, viol / scale);
			free(a);
			free(b);
			free(g);
			free(c);
			free(x);
		}
	printf("nnls_gram_kkt_violation_max %.3g\n", worst);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	if (argc != 2)
		mb_usage();
	mb_rng_seed(&rng, 20101215);
	if (!strcmp(argv[1], "known"))
		test_known();
	else if (!strcmp(argv[1], "agree"))
		test_agree();
	else if (!strcmp(argv[1], "kkt"))
		test_kkt();
	else
		mb_usage();
	mb_close_stdout();
	return 0;
}
