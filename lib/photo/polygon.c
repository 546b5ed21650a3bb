/*
 * polygon.c - the area of a pixel square inside a convex quadrilateral (the
 * footprint of a texel in a photo): the square clipped by each edge's half
 * plane (Sutherland-Hodgman), then the shoelace area.  The weights of
 * mb-keys' rectification (mb-rectify.h).
 */
#include <math.h>
#include <string.h>

#include "photo/mb-rectify.h"

/* clips polygon p (n points) to the half plane left of a->b (s = +1) or
 * right of it (s = -1); returns the new count */
static int
clip(const double *p, int n, const double *a, const double *b, double s, double *q)
{
	int m = 0;
	for (int k = 0; k < n; k++) {
		const double *c = p + 2 * k, *d = p + 2 * ((k + 1) % n);
		double sc = s * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
		double sd = s * ((b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]));
		if (sc >= 0) {
			q[2 * m] = c[0];
			q[2 * m + 1] = c[1];
			m++;
		}
		if ((sc >= 0) != (sd >= 0)) {
			double t = sc / (sc - sd);
			q[2 * m] = c[0] + t * (d[0] - c[0]);
			q[2 * m + 1] = c[1] + t * (d[1] - c[1]);
			m++;
		}
	}
	return m;
}

static double
poly_area(const double *p, int n)
{
	double a = 0;
	for (int k = 0; k < n; k++) {
		const double *c = p + 2 * k, *d = p + 2 * ((k + 1) % n);
		a += c[0] * d[1] - d[0] * c[1];
	}
	return fabs(a) / 2;
}

double
mb_quad_pixel_overlap(const double quad[8], double s, int x, int y)
{
	double a[32], b[32];
	double sq[8] = { x, y, x + 1, y, x + 1, y + 1, x, y + 1 };
	int n = 4;
	memcpy(a, sq, sizeof sq);
	for (int e = 0; e < 4 && n > 0; e++) {
		n = clip(a, n, quad + 2 * e, quad + 2 * ((e + 1) % 4), s, b);
		memcpy(a, b, (size_t)n * 2 * sizeof *a);
	}
	return n >= 3 ? poly_area(a, n) : 0;
}
