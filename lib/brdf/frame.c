/*
 * frame.c - shading frames (mb-brdf.h, paper eq. 13): the rotation that
 * carries a representative to a normal and a tangent turn, and its
 * accessors.  Its own file because mb-enlarge, mb-proj, mb-maps and the light
 * sets all build or read frames without evaluating a BRDF.
 */
#include <math.h>
#include <string.h>

#include "brdf/mb-brdf.h"
#include "brdf/brdf-internal.h"

/* the smallest rotation taking z to n (Rodrigues about z x n) */
void
mb_frame_min_rotation(double m[9], const double n[3])
{
	double c = n[2], f;

	if (c < -1 + 1e-12) {
		static const double half[9] = { 1, 0, 0, 0, -1, 0, 0, 0, -1 };
		memcpy(m, half, sizeof half);
		return;
	}
	f = 1 / (1 + c);
	m[0] = 1 - n[0] * n[0] * f;
	m[1] = -n[0] * n[1] * f;
	m[2] = n[0];
	m[3] = -n[0] * n[1] * f;
	m[4] = 1 - n[1] * n[1] * f;
	m[5] = n[1];
	m[6] = -n[0];
	m[7] = -n[1];
	m[8] = c;
}

void
mb_frame_make(double R[9], const double n[3], double phi)
{
	double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
	double u[3] = { n[0] / len, n[1] / len, n[2] / len }, m[9];
	double c = cos(phi), s = sin(phi);

	mb_frame_min_rotation(m, u);
	/* R = M Rz(phi): columns (c m0 + s m1, -s m0 + c m1, m2) */
	for (int r = 0; r < 3; r++) {
		double m0 = m[3 * r], m1 = m[3 * r + 1];
		R[3 * r] = c * m0 + s * m1;
		R[3 * r + 1] = -s * m0 + c * m1;
		R[3 * r + 2] = m[3 * r + 2];
	}
}

void
mb_frame_normal(const double R[9], double n[3])
{
	for (int r = 0; r < 3; r++)
		n[r] = R[3 * r + 2];
}

void
mb_frame_tangent(const double R[9], double t[3])
{
	for (int r = 0; r < 3; r++)
		t[r] = R[3 * r];
}

double
mb_frame_phi(const double R[9])
{
	double n[3], m[9], x = 0, y = 0;

	mb_frame_normal(R, n);
	mb_frame_min_rotation(m, n);
	/* M^T t = Rz(phi) x = (cos phi, sin phi, 0) */
	for (int r = 0; r < 3; r++) {
		x += m[3 * r] * R[3 * r];
		y += m[3 * r + 1] * R[3 * r];
	}
	return atan2(y, x);
}

void
mb_frame_to_local(const double *R, const double w[3], double l[3])
{
	if (!R) {
		l[0] = w[0];
		l[1] = w[1];
		l[2] = w[2];
		return;
	}
	for (int c = 0; c < 3; c++)
		l[c] = R[c] * w[0] + R[3 + c] * w[1] + R[6 + c] * w[2];
}
