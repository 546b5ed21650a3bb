/*
 * ndf.c - tabulated microfacet normal distributions on Shirley-Chiu tables:
 * analytic NDFs, their mass-conserving tabulation, normalisation to unit
 * projected area, bilinear lookup and the box-filtered pyramid.
 */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mb-util.h"
#include "mb-brdf.h"

#define PI 3.14159265358979323846

/* ---- analytic NDFs ---- */

/* Anisotropic GGX about z in lobe coordinates; unit projected area. */
static double
ggx(double ax, double ay, double x, double y, double z)
{
	double q;

	if (z <= 0)
		return 0;
	q = x * x / (ax * ax) + y * y / (ay * ay) + z * z;
	return 1 / (PI * ax * ay * q * q);
}

static double
beckmann(double ax, double ay, double x, double y, double z)
{
	double z2;

	if (z <= 0)
		return 0;
	z2 = z * z;
	return exp(-(x * x / (ax * ax) + y * y / (ay * ay)) / z2) / (PI * ax * ay * z2 * z2);
}

double
mb_ndf_analytic(const struct mb_ndf_param *p, const double h[3])
{
	double c = cos(p->angle), s = sin(p->angle);
	double x = c * h[0] + s * h[1], y = -s * h[0] + c * h[1], z = h[2];
	double ct, st;

	if (z <= 0)
		return 0;
	switch (p->kind) {
	case MB_NDF_GGX:
		return ggx(p->ax, p->ay, x, y, z);
	case MB_NDF_BECKMANN:
		return beckmann(p->ax, p->ay, x, y, z);
	case MB_NDF_SATIN:
		/* each lobe in its own frame, turned by -+tilt about the lobe y axis */
		ct = cos(p->tilt);
		st = sin(p->tilt);
		return 0.5 * (ggx(p->ax, p->ay, ct * x - st * z, y, st * x + ct * z) +
			ggx(p->ax, p->ay, ct * x + st * z, y, -st * x + ct * z));
	}
	return 0;
}

/* one number of a parameter list; advances *s past it and a following comma */
static int
param_number(const char **s, double min, double max, double *out)
{
	char *end;
	double x;

	if (!isdigit((unsigned char)**s) && **s != '.' && **s != '-' && **s != '+')
		return -1;
	x = strtod(*s, &end);
	if (end == *s || !isfinite(x) || x < min || x > max)
		return -1;
	*s = end;
	if (**s == ',') {
		(*s)++;
		if (**s == '\0')
			return -1;      /* a trailing comma promises another number */
	} else if (**s != '\0')
		return -1;
	*out = x;
	return 0;
}

const char *
mb_ndf_param_parse(const char *s, struct mb_ndf_param *p)
{
	static const struct { const char *name; enum mb_ndf_kind kind; } kinds[] = {
		{ "ggx:", MB_NDF_GGX }, { "beckmann:", MB_NDF_BECKMANN }, { "satin:", MB_NDF_SATIN },
	};
	size_t k;
	double deg;

	memset(p, 0, sizeof *p);
	for (k = 0; k < sizeof kinds / sizeof kinds[0]; k++)
		if (strncmp(s, kinds[k].name, strlen(kinds[k].name)) == 0)
			break;
	if (k == sizeof kinds / sizeof kinds[0])
		return "unknown NDF (expected ggx:, beckmann: or satin:)";
	p->kind = kinds[k].kind;
	s += strlen(kinds[k].name);
	if (param_number(&s, 1e-4, 2, &p->ax) < 0)
		return "bad roughness (expected a number in [1e-4, 2])";
	p->ay = p->ax;
	if (p->kind == MB_NDF_SATIN) {
		if (*s == '\0' || param_number(&s, 1e-4, 2, &p->ay) < 0)
			return "bad roughness (expected a number in [1e-4, 2])";
		if (*s == '\0' || param_number(&s, 0, 60, &deg) < 0)
			return "bad satin tilt (expected degrees in [0, 60])";
		p->tilt = deg * PI / 180;
	} else if (*s != '\0' && param_number(&s, 1e-4, 2, &p->ay) < 0)
		return "bad roughness (expected a number in [1e-4, 2])";
	if (*s != '\0') {
		if (param_number(&s, -360, 360, &deg) < 0)
			return "bad angle (expected degrees in [-360, 360])";
		p->angle = deg * PI / 180;
	}
	if (*s != '\0')
		return "too many NDF parameters";
	return NULL;
}

/* ---- tables ---- */

void
mb_ndf_init(struct mb_ndf *t, int res)
{
	if (res < 1 || res > MB_NDF_RES_MAX)
		mb_die("NDF resolution %d outside [1, %d]", res, MB_NDF_RES_MAX);
	memset(t, 0, sizeof *t);
	t->res = res;
	t->nlev = 1;
	t->lres[0] = res;
	t->lev[0] = mb_calloc((size_t)res * res, sizeof(float));
}

void
mb_ndf_free(struct mb_ndf *t)
{
	for (int l = 0; l < t->nlev; l++)
		free(t->lev[l]);
	memset(t, 0, sizeof *t);
}

/*
 * The mean of h.n = z = 1 - r^2 over cell (i,j) of an n x n table.  The
 * concentric map sends (a,b) in [-1,1]^2 to radius max(|a|,|b|), so z is a
 * quadratic in a or b within each wedge and needs no trigonometry; 2 x 2
 * Gauss-Legendre points are exact there, and nearly so in the cells cut by
 * the diagonals.
 */
static double
cell_cosine(int i, int j, int n)
{
	static const double g[2] = { 0.5 - 0.28867513459481288225, 0.5 + 0.28867513459481288225 };
	double sum = 0;

	for (int sj = 0; sj < 2; sj++) {
		double b = 2 * ((j + g[sj]) / n) - 1;
		for (int si = 0; si < 2; si++) {
			double a = 2 * ((i + g[si]) / n) - 1;
			sum += 1 - fmax(a * a, b * b);
		}
	}
	return sum / 4;
}

double
mb_ndf_mass(const struct mb_ndf *t, int level)
{
	int n = t->lres[level];
	const float *d = t->lev[level];
	double sum = 0;

	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++)
			if (d[(size_t)j * n + i] != 0)
				sum += d[(size_t)j * n + i] * cell_cosine(i, j, n);
	return sum * 2 * PI / ((double)n * n);
}

static int
scale_level(struct mb_ndf *t, int level)
{
	double m = mb_ndf_mass(t, level);
	size_t n = (size_t)t->lres[level] * t->lres[level];
	float *d = t->lev[level];

	if (!(m > 0) || !isfinite(m))
		return -1;
	for (size_t k = 0; k < n; k++)
		d[k] = (float)(d[k] / m);
	return 0;
}

int
mb_ndf_normalize(struct mb_ndf *t)
{
	return scale_level(t, 0);
}

void
mb_ndf_pyramid(struct mb_ndf *t)
{
	for (int l = 1; l < t->nlev; l++) {
		free(t->lev[l]);
		t->lev[l] = NULL;
	}
	t->nlev = 1;
	while (t->nlev < MB_NDF_MAXLEV && t->lres[t->nlev - 1] % 2 == 0) {
		int l = t->nlev, n = t->lres[l - 1] / 2, m = t->lres[l - 1];
		const float *src = t->lev[l - 1];
		float *dst = mb_mallocarray((size_t)n * n, sizeof(float));

		for (int j = 0; j < n; j++)
			for (int i = 0; i < n; i++) {
				const float *p = src + (size_t)2 * j * m + 2 * i;
				dst[(size_t)j * n + i] = 0.25f * (p[0] + p[1] + p[m] + p[m + 1]);
			}
		t->lev[l] = dst;
		t->lres[l] = n;
		t->nlev++;
		/* the box keeps the solid-angle mass; the cosine moves slightly,
		 * so every level gets its own unit projected area */
		scale_level(t, l);
	}
}

/* supersamples per cell side so that samples are <= roughness / 2 apart:
 * a cell is at most about 2.9 / R radians wide (near the pole, where the
 * concentric map stretches by 2 sqrt 2) */
static int
auto_super(const struct mb_ndf_param *p, int res)
{
	double w = fmin(p->ax, p->ay);
	double s = ceil(2 * 2.9 / (res * w));

	return s < 2 ? 2 : s > 32 ? 32 : (int)s;
}

void
mb_ndf_tabulate(struct mb_ndf *t, const struct mb_ndf_param *p, int super)
{
	int n = t->res;
	int s = super > 0 ? super : auto_super(p, n);
	float *d = t->lev[0];

	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++) {
			double sum = 0, h[3];
			for (int sj = 0; sj < s; sj++)
				for (int si = 0; si < s; si++) {
					mb_sc_to_dir((i + (si + 0.5) / s) / n, (j + (sj + 0.5) / s) / n, h);
					sum += mb_ndf_analytic(p, h);
				}
			d[(size_t)j * n + i] = (float)(sum / ((double)s * s));
		}
	if (mb_ndf_normalize(t) < 0)
		mb_die("NDF tabulation: no mass above the horizon");
	mb_ndf_pyramid(t);
}

double
mb_ndf_lookup(const struct mb_ndf *t, int level, double u, double v)
{
	int n = t->lres[level];
	const float *d = t->lev[level];
	double x = u * n - 0.5, y = v * n - 0.5;
	int i0 = (int)floor(x), j0 = (int)floor(y), i1, j1;
	double fx = x - i0, fy = y - j0;

	/* the outer half cell repeats the border: beyond it lies the lower
	 * hemisphere, not the opposite edge */
	if (i0 < 0) { i0 = 0; fx = 0; }
	if (j0 < 0) { j0 = 0; fy = 0; }
	if (i0 > n - 1) { i0 = n - 1; fx = 0; }
	if (j0 > n - 1) { j0 = n - 1; fy = 0; }
	i1 = i0 + 1 < n ? i0 + 1 : i0;
	j1 = j0 + 1 < n ? j0 + 1 : j0;
	return (1 - fy) * ((1 - fx) * d[(size_t)j0 * n + i0] + fx * d[(size_t)j0 * n + i1]) +
		fy * ((1 - fx) * d[(size_t)j1 * n + i0] + fx * d[(size_t)j1 * n + i1]);
}

double
mb_ndf_eval(const struct mb_ndf *t, const double h[3], double footprint)
{
	double u, v, lev;
	int l0;

	if (h[2] <= 0)
		return 0;
	mb_sc_from_dir(h, &u, &v);
	if (!(footprint > 0) || t->nlev == 1)
		return mb_ndf_lookup(t, 0, u, v);
	/* level l has cells of 2 pi 4^l / R^2 sr: l = log2(R sqrt(footprint / 2 pi)) */
	lev = log2(t->res * sqrt(footprint / (2 * PI)));
	if (lev <= 0)
		return mb_ndf_lookup(t, 0, u, v);
	if (lev >= t->nlev - 1)
		return mb_ndf_lookup(t, t->nlev - 1, u, v);
	l0 = (int)lev;
	lev -= l0;
	return (1 - lev) * mb_ndf_lookup(t, l0, u, v) + lev * mb_ndf_lookup(t, l0 + 1, u, v);
}
