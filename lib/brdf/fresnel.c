/*
 * fresnel.c - Fresnel reflectance (mb-brdf.h): the exact unpolarised term of
 * a dielectric and of a conductor (complex index n + ik), the map between a
 * complex index and the pair (normal reflectance, edge tint) that mb-ndf
 * fits, the representative's per-channel term, and Schlick's approximation,
 * which the mirror ball and the photo simulator share so that the two cannot
 * drift apart.
 */
#include <math.h>

#include "brdf/mb-brdf.h"

double
mb_fresnel(double eta, double c)
{
	double g2, g, a, q, den;

	if (eta <= 0)
		return 1;
	c = fabs(c);
	g2 = eta * eta - 1 + c * c;
	if (g2 <= 0)
		return 1; /* total internal reflection (eta < 1 only) */
	g = sqrt(g2);
	/* 0.5 a^2 (1 + q^2) with a = (g - c)/(g + c), q = num/den, in one
	 * division */
	a = (g - c) * (g - c);
	q = c * (g + c) - 1;
	den = c * (g - c) + 1;
	return 0.5 * a * (den * den + q * q) / ((g + c) * (g + c) * den * den);
}

/*
 * The conductor: with s^2 = 1 - c^2 and the complex cosine of refraction
 * written through a^2 + b^2 = |(n + ik)^2 - s^2| and
 * 2 a^2 = a^2 + b^2 + Re((n + ik)^2) - s^2,
 *   Rs = (t - 2ac + c^2) / (t + 2ac + c^2),   t = a^2 + b^2,
 *   Rp = Rs (t c^2 - 2 a c s^2 + s^4) / (t c^2 + 2 a c s^2 + s^4),
 * and F = (Rs + Rp) / 2.  For k = 0 and n > 1 this is the dielectric's
 * value, which is returned through mb_fresnel so that dielectrics keep their
 * exact numbers.
 */
double
mb_fresnel_conductor(double n, double k, double c)
{
	double s2, re, t, a, rs, rp, c2, num, den;

	if (n <= 0 && k <= 0)
		return 1;
	if (k <= 0)
		return mb_fresnel(n, c);
	c = fmin(1, fabs(c));
	c2 = c * c;
	s2 = 1 - c2;
	re = n * n - k * k - s2;
	t = sqrt(re * re + 4 * n * n * k * k);
	a = sqrt(fmax(0, 0.5 * (t + re)));
	rs = (t - 2 * a * c + c2) / (t + 2 * a * c + c2);
	num = t * c2 - 2 * a * c * s2 + s2 * s2;
	den = t * c2 + 2 * a * c * s2 + s2 * s2;
	rp = den > 0 ? rs * num / den : rs;
	return 0.5 * (rs + rp);
}

/*
 * Normal reflectance r and edge tint g <-> complex index (Gulbrandsen 2014,
 * "Artist friendly metallic Fresnel"): n interpolates between the two indices
 * that give r with k = 0 (g = 0: the dielectric, n = (1 + sqrt r)/(1 - sqrt
 * r)) and with the least n (g = 1: n = (1 - r)/(1 + r)), and k then makes the
 * normal reflectance ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2) equal r exactly.
 */
void
mb_fresnel_from_tint(double r, double g, double *n, double *k)
{
	double sr, nmin, nmax, k2;

	r = fmin(fmax(r, 1e-6), 0.9999);
	g = fmin(fmax(g, 0), 1);
	sr = sqrt(r);
	nmin = (1 - r) / (1 + r);
	nmax = (1 + sr) / (1 - sr);
	*n = g * nmin + (1 - g) * nmax;
	k2 = (r * (*n + 1) * (*n + 1) - (*n - 1) * (*n - 1)) / (1 - r);
	*k = k2 > 0 ? sqrt(k2) : 0;
}

void
mb_fresnel_tint(double n, double k, double *r, double *g)
{
	double sr, nmin, nmax;

	*r = ((n - 1) * (n - 1) + k * k) / ((n + 1) * (n + 1) + k * k);
	sr = sqrt(*r);
	nmin = (1 - *r) / (1 + *r);
	nmax = (1 + sr) / (1 - sr);
	*g = nmax > nmin ? (nmax - n) / (nmax - nmin) : 0;
}

int
mb_brdf_is_dielectric(const struct mb_brdf *b)
{
	return b->kappa[0] == 0 && b->kappa[1] == 0 && b->kappa[2] == 0 && b->ior[0] == b->ior[1] &&
		b->ior[1] == b->ior[2];
}

void
mb_ior_set_eta(float ior[3], float kappa[3], double eta)
{
	for (int c = 0; c < 3; c++) {
		ior[c] = (float)eta;
		kappa[c] = 0;
	}
}

void
mb_brdf_set_eta(struct mb_brdf *b, double eta)
{
	mb_ior_set_eta(b->ior, b->kappa, eta);
}

void
mb_brdf_fresnel(const struct mb_brdf *b, double c, double f[3])
{
	if (mb_brdf_is_dielectric(b)) {
		f[0] = f[1] = f[2] = mb_fresnel(b->ior[0], c);
		return;
	}
	for (int q = 0; q < 3; q++)
		f[q] = mb_fresnel_conductor(b->ior[q], b->kappa[q], c);
}

const char *
mb_fresnel_check(const float ior[3], const float kappa[3])
{
	for (int c = 0; c < 3; c++) {
		if (!isfinite(ior[c]) || !isfinite(kappa[c]))
			return "ior or kappa not finite";
		if (kappa[c] == 0) {
			if (!(ior[c] > 1 && ior[c] <= MB_IOR_MAX))
				return "dielectric ior (kappa 0) outside (1, 10]";
		} else if (!(kappa[c] > 0 && kappa[c] <= MB_KAPPA_MAX && ior[c] > 0 &&
				   ior[c] <= MB_IOR_MAX)) {
			return "conductor ior outside (0, 10] or kappa outside (0, 20]";
		}
	}
	return NULL;
}

double
mb_fresnel_schlick(double r0, double c)
{
	double m = 1 - c;
	return r0 + (1 - r0) * m * m * m * m * m;
}
