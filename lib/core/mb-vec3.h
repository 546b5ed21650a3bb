/*
 * mb-vec3.h - the three-vector products every layer needs (a fit's frame, a
 * scene's camera, a cap's basis), inline so that hot loops keep them in
 * registers.  Sums run in index order, so a result is the same wherever it
 * is computed.
 */
#ifndef MB_VEC3_H
#define MB_VEC3_H

#include <math.h>

static inline double
mb_dot3(const double a[3], const double b[3])
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* c = a x b (c not a or b) */
static inline void
mb_cross3(const double a[3], const double b[3], double c[3])
{
	c[0] = a[1] * b[2] - a[2] * b[1];
	c[1] = a[2] * b[0] - a[0] * b[2];
	c[2] = a[0] * b[1] - a[1] * b[0];
}

/* v divided by its length; a zero vector is left as it is */
static inline void
mb_normalize3(double v[3])
{
	double l = sqrt(mb_dot3(v, v));
	if (l > 0)
		for (int c = 0; c < 3; c++)
			v[c] /= l;
}

/* u1, u2: a right-handed basis of the plane perpendicular to the unit n
 * (u1 x u2 = n), u1 the x axis made perpendicular (y when n is near x) */
static inline void
mb_plane_basis(const double n[3], double u1[3], double u2[3])
{
	double x[3] = { 1, 0, 0 };
	if (fabs(n[0]) > 0.9)
		x[0] = 0, x[1] = 1;
	double d = mb_dot3(x, n);
	for (int c = 0; c < 3; c++)
		u1[c] = x[c] - d * n[c];
	mb_normalize3(u1);
	mb_cross3(n, u1, u2);
}

#endif
