/*
 * nnls-internal.h - what the two NNLS solvers (nnls.c from A, nnls-gram.c
 * from G = A^T A) share and nothing else sees: the passive set P of
 * Lawson and Hanson's active set method with the Cholesky factor R of its
 * Gram matrix (R^T R = G_PP), kept up to date as columns come and go
 * (active-set.c).  How a cross product or a dual is computed stays with each
 * solver.  None of these fail or exit.
 */
#ifndef MB_NNLS_INTERNAL_H
#define MB_NNLS_INTERNAL_H

#include <stddef.h>

enum { MB_PSET_OUT, MB_PSET_IN, MB_PSET_REJECTED }; /* a column's state */

struct mb_pset {
	int n;         /* columns */
	int ld;        /* leading dimension of r_fac, the most columns P may hold */
	int p;         /* columns in P */
	double *r_fac; /* R, upper triangular, ld x ld row-major */
	double *z;     /* the least squares solution on P, by position */
	int *pidx;     /* position in P -> column */
	int *state;    /* column -> MB_PSET_* */
};

#define MB_PSET_R(s, i, j) ((s)->r_fac[(size_t)(i) * (size_t)(s)->ld + (size_t)(j)])

/* out = G_PP^-1 in through R^T R = G_PP (out may be in) */
void mb_pset_chol_solve(const struct mb_pset *s, const double *in, double *out);

/* The column to free next: of those out of P (and not rejected), the first
 * whose dual w[j] is largest and above tol (below it is rounding, not a
 * direction); -1 when there is none.  w is read only there. */
int mb_pset_entering(const struct mb_pset *s, const double *w, double tol);

/* Admits column t to P, its cross products G_{P_i t} already in R's column p
 * (rows 0 to p - 1) and its own G_tt given: extends R, or returns -1 with P
 * unchanged and t rejected when what is left of G_tt is not above
 * dependent_rel of it (t is numerically in the span of P).  The caller makes
 * sure p < ld. */
int mb_pset_admit(struct mb_pset *s, int t, double gtt, double dependent_rel);

/* Removes position k from P; Givens rotations make R triangular again. */
void mb_pset_remove(struct mb_pset *s, int k);

/* After t was admitted and z solved: keeps t when its weight is positive
 * (every rejected column may then be tried again) and returns 1; otherwise
 * rounding made a barely ascending column useless, and t leaves P, rejected
 * until P next grows, and it returns 0. */
int mb_pset_keep_new(struct mb_pset *s, int t);

/* One step back to the boundary, while z has weights that are not positive:
 * moves x towards z as far as it stays feasible and drops from P (at 0 in x)
 * the weights that reach 0.  Returns 1 when z must be solved again on the P
 * that is left, 0 when z was feasible or P is now empty. */
int mb_pset_step_back(struct mb_pset *s, double *x);

#endif
