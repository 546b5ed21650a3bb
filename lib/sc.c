/*
 * sc.c - the Shirley-Chiu concentric map (Shirley & Chiu 1997) between the
 * unit square and the upper hemisphere, equal-area in both steps: the
 * concentric square -> disk map has constant Jacobian pi/4 on [-1,1]^2, and
 * the lift z = 1 - r^2, (x,y) *= sqrt(2 - r^2) has constant Jacobian 2.
 * The composite from [0,1]^2 therefore has Jacobian 2 pi everywhere.
 */
#include <math.h>

#include "mb-brdf.h"

#define QUARTER_PI 0.78539816339744830962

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
		phi += 8 * QUARTER_PI;        /* phi in [-pi/4, 7pi/4) */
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

void
mb_sc_from_dir(const double d[3], double *u, double *v)
{
	double z = fmin(1, fmax(0, d[2]));
	double rho = sqrt(d[0] * d[0] + d[1] * d[1]);
	double r = sqrt(1 - z);             /* r^2 = 1 - z */

	if (rho > 0)
		mb_sc_disk_to_square(d[0] / rho * r, d[1] / rho * r, u, v);
	else
		*u = *v = 0.5;
}
