/*
 * shirley-chiu.c - the Shirley-Chiu concentric map (Shirley & Chiu 1997) between the
 * unit square and the upper hemisphere, equal-area in both steps: the
 * concentric square -> disk map has constant Jacobian pi/4 on [-1,1]^2, and
 * the lift z = 1 - r^2, (x,y) *= sqrt(2 - r^2) has constant Jacobian 2.
 * The composite from [0,1]^2 therefore has Jacobian 2 pi everywhere.
 */
#include <math.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"

#define QUARTER_PI (MB_PI / 4) /* exact: a power-of-two scale of the double nearest pi */

void
mb_sc_square_to_disk(double u, double v, double *x, double *y)
{
	double a = 2 * u - 1, b = 2 * v - 1, r, phi;

	/* four triangular wedges, each a radius and an angle linear in the
	 * other coordinate */
	if (a > -b) {
		if (a > b) {
			r = a;
			phi = QUARTER_PI * (b / a);
		} else {
			r = b;
			phi = QUARTER_PI * (2 - a / b);
		}
	} else {
		if (a < b) {
			r = -a;
			phi = QUARTER_PI * (4 + b / a);
		} else {
			r = -b;
			phi = b != 0 ? QUARTER_PI * (6 - a / b) : 0;
		}
	}
	*x = r * cos(phi);
	*y = r * sin(phi);
}

void
mb_sc_disk_to_square(double x, double y, double *u, double *v)
{
	double r = sqrt(x * x + y * y), phi = atan2(y, x), a, b;

	if (phi < -QUARTER_PI)
		phi += 8 * QUARTER_PI; /* phi in [-pi/4, 7pi/4) */
	if (phi < QUARTER_PI) {
		a = r;
		b = phi * a / QUARTER_PI;
	} else if (phi < 3 * QUARTER_PI) {
		b = r;
		a = -(phi - 2 * QUARTER_PI) * b / QUARTER_PI;
	} else if (phi < 5 * QUARTER_PI) {
		a = -r;
		b = (phi - 4 * QUARTER_PI) * a / QUARTER_PI;
	} else {
		b = -r;
		a = -(phi - 6 * QUARTER_PI) * b / QUARTER_PI;
	}
	*u = fmin(1, fmax(0, (a + 1) / 2));
	*v = fmin(1, fmax(0, (b + 1) / 2));
}

void
mb_sc_to_dir(double u, double v, double d[3])
{
	double x, y, r2, s;

	mb_sc_square_to_disk(u, v, &x, &y);
	r2 = fmin(1, x * x + y * y);
	s = sqrt(2 - r2);
	d[0] = x * s;
	d[1] = y * s;
	d[2] = 1 - r2;
}

/* A direction in the wedge of the axis it is closest to, major its
 * coordinate along that axis and minor across it: the square coordinates
 * along the axis (+-r) and across it (the arctangent's share of r), signed
 * by the side of the axis it is on. */
static void
wedge(double major, double minor, double r, double *along, double *across)
{
	double t = atan(minor / major) / QUARTER_PI * r;

	*along = major > 0 ? r : -r;
	*across = major > 0 ? t : -t;
}

/*
 * The disk radius is r = sqrt(1 - z) and the disk angle is the direction's
 * azimuth, so mb_sc_disk_to_square's wedges can be read off the direction
 * itself: |x| >= |y| is the right or left wedge (a = +-r, b from atan(y/x)),
 * otherwise the top or bottom one (b = +-r, a from atan(x/y)).  The same
 * values as going through the disk, with one square root and one arctangent.
 */
void
mb_sc_from_dir(const double d[3], double *u, double *v)
{
	double z = d[2] < 0 ? 0 : d[2] > 1 ? 1 : d[2], r = sqrt(1 - z), a, b;
	double x = d[0], y = d[1];

	if (x == 0 && y == 0) {
		*u = *v = 0.5;
		return;
	}
	if (fabs(x) > fabs(y) || (fabs(x) == fabs(y) && y < 0))
		wedge(x, y, r, &a, &b); /* right (phi in [-pi/4, pi/4)) or left */
	else
		wedge(y, x, r, &b, &a); /* top or bottom */
	a = (a + 1) / 2;
	b = (b + 1) / 2;
	*u = a < 0 ? 0 : a > 1 ? 1 : a;
	*v = b < 0 ? 0 : b > 1 ? 1 : b;
}

/*
 * In the wedge of s, one of a, b is +-r and the other r times a linear
 * function of s: right a = r, b = r s; top a = r (2 - s), b = r; left
 * a = -r, b = r (4 - s); bottom a = r (s - 6), b = -r (s = 0 is +x, 2 is +y;
 * each wedge spans two eighths).  brdf.c has the same on lanes.
 */
void
mb_sc_from_polar(double r, double s, double *u, double *v)
{
	double a, b;

	if (s >= 5) {
		a = r * (s - 6);
		b = -r;
	} else if (s >= 3) {
		a = -r;
		b = r * (4 - s);
	} else if (s >= 1) {
		a = r * (2 - s);
		b = r;
	} else {
		a = r;
		b = r * s;
	}
	a = (a + 1) * 0.5;
	b = (b + 1) * 0.5;
	*u = a < 0 ? 0 : a > 1 ? 1 : a;
	*v = b < 0 ? 0 : b > 1 ? 1 : b;
}

/*
 * Cell centres without trigonometry per cell.  In the top and bottom wedges
 * (|a| <= |b|) the disk radius is r = |b| along the whole row and the angle
 * is linear in a (phi = pi/4 (2 - a/b), or pi/4 (6 - a/b) for b < 0), so
 * consecutive centres differ by one fixed rotation: cos and sin follow by
 * the angle-addition recurrence, restarted from exact values every 32 cells
 * to keep the rounding drift at the 1e-15 level.
 */
void
mb_sc_wedge_row(int n, int j, int *i0, int *i1, double *d)
{
	int lo = j < n - 1 - j ? j : n - 1 - j, hi = n - lo;
	double b = 2 * ((j + 0.5) / n) - 1, r = fabs(b);
	double r2 = fmin(1, r * r), s = sqrt(2 - r2) * r, z = 1 - r2;
	double base = b > 0 ? 2 : 6, step = -QUARTER_PI * (2.0 / n) / b;
	double cs = cos(step), sn = sin(step), c = 0, si = 0;

	*i0 = lo;
	*i1 = hi;
	if (b == 0) { /* the middle row of an odd table: the pole */
		d[0] = d[1] = 0;
		d[2] = 1;
		return;
	}
	for (int i = lo; i < hi; i++) {
		double *p = d + 3 * (i - lo);
		if ((i - lo) % 32 == 0) {
			double phi = QUARTER_PI * (base - (2 * ((i + 0.5) / n) - 1) / b);
			c = cos(phi);
			si = sin(phi);
		} else {
			double c2 = c * cs - si * sn;
			si = si * cs + c * sn;
			c = c2;
		}
		p[0] = s * c;
		p[1] = s * si;
		p[2] = z;
	}
}
