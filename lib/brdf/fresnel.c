/*
 * fresnel.c - Fresnel reflectance (mb-brdf.h): the exact unpolarised
 * dielectric term of the model, and Schlick's approximation, which the mirror
 * ball and the photo simulator share so that the two cannot drift apart.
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

double
mb_fresnel_schlick(double r0, double c)
{
	double m = 1 - c;
	return r0 + (1 - r0) * m * m * m * m * m;
}
