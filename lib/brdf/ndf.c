/*
 * ndf.c - tabulated microfacet normal distributions on Shirley-Chiu tables:
 * analytic NDFs, their mass-conserving tabulation, normalisation to unit
 * projected area, bilinear lookup and the box-filtered pyramid.
 */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"


/* ---- analytic NDFs ---- */

/*
 * An analytic NDF with everything that does not depend on h worked out
 * once: the lobe frame's rotation, the inverse squared widths, the
 * normalisation and the satin's tilt.
 */
struct lobe {
	enum mb_ndf_kind kind;
	double c, s;       /* cos, sin of the lobe angle */
	double iax2, iay2; /* 1/ax^2, 1/ay^2 */
	double norm;       /* 1/(pi ax ay), or half of it for the satin */
	double ct, st;     /* satin: cos, sin of the tilt */
};

static void
lobe_prepare(struct lobe *l, const struct mb_ndf_param *p)
{
	l->kind = p->kind;
	l->c = cos(p->angle);
	l->s = sin(p->angle);
	l->iax2 = 1 / (p->ax * p->ax);
	l->iay2 = 1 / (p->ay * p->ay);
	l->norm = 1 / (MB_PI * p->ax * p->ay);
	l->ct = cos(p->tilt);
	l->st = sin(p->tilt);
	if (p->kind == MB_NDF_SATIN)
		l->norm *= 0.5;
}

static inline double
lobe_ggx(const struct lobe *l, double x, double y, double z)
{
	double q;

	if (z <= 0)
		return 0;
	q = x * x * l->iax2 + y * y * l->iay2 + z * z;
	return l->norm / (q * q);
}

static inline double
lobe_eval(const struct lobe *l, const double h[3])
{
	double x = l->c * h[0] + l->s * h[1], y = -l->s * h[0] + l->c * h[1], z = h[2], z2;

	if (z <= 0)
		return 0;
	switch (l->kind) {
	case MB_NDF_GGX: return lobe_ggx(l, x, y, z);
	case MB_NDF_BECKMANN:
		z2 = z * z;
		return l->norm * exp(-(x * x * l->iax2 + y * y * l->iay2) / z2) / (z2 * z2);
	case MB_NDF_SATIN:
		/* each lobe in its own frame, turned by -+tilt about the lobe y axis */
		return lobe_ggx(l, l->ct * x - l->st * z, y, l->st * x + l->ct * z) +
			lobe_ggx(l, l->ct * x + l->st * z, y, -l->st * x + l->ct * z);
	}
	return 0;
}

double
mb_ndf_analytic(const struct mb_ndf_param *p, const double h[3])
{
	struct lobe l;

	if (h[2] <= 0)
		return 0;
	lobe_prepare(&l, p);
	return lobe_eval(&l, h);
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
			return -1; /* a trailing comma promises another number */
	} else if (**s != '\0')
		return -1;
	*out = x;
	return 0;
}

const char *
mb_ndf_param_parse(const char *s, struct mb_ndf_param *p)
{
	static const struct {
		const char *name;
		enum mb_ndf_kind kind;
	} kinds[] = {
		{ "ggx:", MB_NDF_GGX },
		{ "beckmann:", MB_NDF_BECKMANN },
		{ "satin:", MB_NDF_SATIN },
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
		p->tilt = deg * MB_PI / 180;
	} else if (*s != '\0' && param_number(&s, 1e-4, 2, &p->ay) < 0)
		return "bad roughness (expected a number in [1e-4, 2])";
	if (*s != '\0') {
		if (param_number(&s, -360, 360, &deg) < 0)
			return "bad angle (expected degrees in [-360, 360])";
		p->angle = deg * MB_PI / 180;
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
 * mb_ndf_mass weighs each cell by the mean of h.n = z = 1 - r^2 over it.  The
 * concentric map sends (a,b) in [-1,1]^2 to radius max(|a|,|b|), so z is a
 * quadratic in a or b within each wedge and needs no trigonometry; 2 x 2
 * Gauss-Legendre points are exact there, and nearly so in the cells cut by
 * the diagonals.
 */
double
mb_ndf_mass(const struct mb_ndf *t, int level)
{
	int n = t->lres[level];
	const float *d = t->lev[level];
	double sum = 0;
	/* cell_cosine with the squared Gauss abscissas of every row and column
	 * worked out once */
	double *g2 = mb_mallocarray((size_t)2 * n, sizeof(double));

	for (int i = 0; i < n; i++)
		for (int si = 0; si < 2; si++) {
			double a = 2 *
					((i +
						 (si ? 0.5 + 0.28867513459481288225
						     : 0.5 - 0.28867513459481288225)) /
						n) -
				1;
			g2[2 * i + si] = a * a;
		}
	for (int j = 0; j < n; j++) {
		const float *r = d + (size_t)j * n;
		double b0 = g2[2 * j], b1 = g2[2 * j + 1], rs = 0;
		for (int i = 0; i < n; i++) {
			double a0 = g2[2 * i], a1 = g2[2 * i + 1];
			double m = (a0 > b0 ? a0 : b0) + (a0 > b1 ? a0 : b1) + (a1 > b0 ? a1 : b0) +
				(a1 > b1 ? a1 : b1);
			rs += r[i] * (1 - m / 4);
		}
		sum += rs;
	}
	free(g2);
	return sum * 2 * MB_PI / ((double)n * n);
}

/* level divided by m, its mass */
static int
scale_level_by(struct mb_ndf *t, int level, double m)
{
	size_t n = (size_t)t->lres[level] * t->lres[level];
	float *d = t->lev[level];

	if (!(m > 0) || !isfinite(m))
		return -1;
	for (size_t k = 0; k < n; k++)
		d[k] = (float)(d[k] / m);
	return 0;
}

static int
scale_level(struct mb_ndf *t, int level)
{
	return scale_level_by(t, level, mb_ndf_mass(t, level));
}

int
mb_ndf_normalize(struct mb_ndf *t)
{
	return scale_level(t, 0);
}

int
mb_ndf_normalize_by(struct mb_ndf *t, double mass)
{
	return scale_level_by(t, 0, mass);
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
#define CELL_WIDTH 2.9
#define SUPER_MAX 32

static int
lobe_super(double w, int res)
{
	double s = ceil(2 * CELL_WIDTH / (res * w));

	return s < 1 ? 1 : s > SUPER_MAX ? SUPER_MAX : (int)s;
}

/* mean of D over cell (i,j) by s x s midpoints */
static double
cell_mean(const struct lobe *l, int i, int j, int n, int s)
{
	double sum = 0, h[3];
	const double *kept = mb_sc_cell_samples(n, s, i, j);

	for (int sj = 0; sj < s; sj++)
		for (int si = 0; si < s; si++) {
			if (kept)
				sum += lobe_eval(l, kept + 3 * ((size_t)sj * s + si));
			else {
				mb_sc_to_dir((i + (si + 0.5) / s) / n, (j + (sj + 0.5) / s) / n, h);
				sum += lobe_eval(l, h);
			}
		}
	return sum / ((double)s * s);
}

/* D at every cell centre, and the centre directions' cosines to the lobe
 * axes (for the near-lobe test) folded into near[]: 1 where a centre lies
 * within `cap` of an axis */
static void
centres(const struct lobe *l, int n, const double axes[][3], int naxes, double capcos, float *d,
	unsigned char *near)
{
	double *row = mb_mallocarray((size_t)3 * n, sizeof(double));

	for (int pass = 0; pass < 2; pass++)
		for (int j = 0; j < n; j++) {
			int i0, i1;
			const double *r = mb_sc_wedge_row_kept(n, j, &i0, &i1, row);
			for (int i = i0; i < i1; i++) {
				double h[3];
				const double *q = r + 3 * (i - i0);
				size_t cell;
				if (pass == 0) {
					h[0] = q[0];
					h[1] = q[1];
					cell = (size_t)j * n + i;
				} else {
					/* the transposed table: the side wedges, the
					 * diagonals being done already */
					if (i == i0 || i == i1 - 1)
						continue;
					h[0] = q[1];
					h[1] = q[0];
					cell = (size_t)i * n + j;
				}
				h[2] = q[2];
				d[cell] = (float)lobe_eval(l, h);
				near[cell] = 0;
				for (int k = 0; k < naxes; k++)
					if (h[0] * axes[k][0] + h[1] * axes[k][1] +
							h[2] * axes[k][2] >=
						capcos)
						near[cell] = 1;
			}
		}
	free(row);
}

/* second difference of the centre values along one table axis at index k
 * (stride st, n values), shifted inward at the border */
static inline double
second_diff(const float *d, int k, int n, size_t st)
{
	if (n < 3)
		return 0;
	if (k == 0)
		k = 1;
	else if (k == n - 1)
		k = n - 2;
	return fabs((double)d[(k - 1) * st] + d[(k + 1) * st] - 2.0 * d[k * st]);
}

/*
 * Adaptive tabulation.  The midpoint rule with s x s samples misses a cell's
 * mean by about (h/s)^2/24 (D_uu + D_vv) for a cell h wide, and the second
 * differences of the centre values estimate h^2 (D_uu + D_vv) wherever D
 * varies on scales of a few cells or more.  Each cell gets the s that brings
 * that estimate under TOL_REL of its value plus TOL_ABS (D is normalised to
 * unit projected area, so TOL_ABS bounds the mass moved by all cells together
 * by 2 pi TOL_ABS); the cells on the concentric map's diagonals, where D has
 * a kink, are caught by the same estimate.  What the second differences
 * cannot see is a lobe narrower than a cell, which may fall between the
 * centres: when the lobe-width rate of the fixed rule (samples <= roughness
 * / 2 apart) is 3 or more, every cell within 8 widths plus 3 cells of a lobe
 * axis gets at least that rate.  A lobe a cell wide or wider has a centre
 * within half its width of the axis, where its curvature is plain to see.
 */
#define TOL_REL 1e-3
#define TOL_ABS 1e-5

void
mb_ndf_tabulate(struct mb_ndf *t, const struct mb_ndf_param *p, int super)
{
	int n = t->res;
	float *d = t->lev[0];
	struct lobe l;

	lobe_prepare(&l, p);
	if (super > 0) {
		for (int j = 0; j < n; j++)
			for (int i = 0; i < n; i++)
				d[(size_t)j * n + i] = (float)cell_mean(&l, i, j, n, super);
	} else {
		double wmin = fmin(p->ax, p->ay), wmax = fmax(p->ax, p->ay);
		int sg = lobe_super(wmin, n), naxes = 1;
		double axes[2][3] = { { 0, 0, 1 }, { 0, 0, 1 } };
		double cap = 8 * wmax + 3 * CELL_WIDTH / n;
		unsigned char *near = mb_mallocarray((size_t)n * n, 1);
		float *c = mb_mallocarray((size_t)n * n, sizeof(float));

		if (p->kind == MB_NDF_SATIN) {
			/* the lobe axes: z turned by +-tilt toward the lobe x axis,
			 * which is the tangent turned by angle */
			double st = sin(p->tilt), ct = cos(p->tilt);
			for (int k = 0; k < 2; k++) {
				double sg2 = k ? -st : st;
				axes[k][0] = sg2 * cos(p->angle);
				axes[k][1] = sg2 * sin(p->angle);
				axes[k][2] = ct;
			}
			naxes = 2;
		}
		centres(&l, n, (const double(*)[3])axes, naxes, cap < MB_PI ? cos(cap) : -2, c,
			near);
		for (int j = 0; j < n; j++)
			for (int i = 0; i < n; i++) {
				size_t q = (size_t)j * n + i;
				double e = second_diff(c + j * (size_t)n, i, n, 1) +
					second_diff(c + i, j, n, (size_t)n);
				double tol = 24 * (TOL_REL * c[q] + TOL_ABS);
				int s = 1;
				if (e > tol)
					s = (int)fmin(SUPER_MAX, ceil(sqrt(e / tol)));
				if (sg > 2 && near[q] && s < sg)
					s = sg;
				d[q] = s == 1 ? c[q] : (float)cell_mean(&l, i, j, n, s);
			}
		free(c);
		free(near);
	}
	if (mb_ndf_normalize(t) < 0)
		mb_die("NDF tabulation: no mass above the horizon");
	mb_ndf_pyramid(t);
}

static inline double
lookup(const struct mb_ndf *t, int level, double u, double v)
{
	int n = t->lres[level];
	const float *d = t->lev[level], *r0, *r1;
	struct mb_ndf_cell c;

	mb_ndf_cell(n, u, v, &c);
	r0 = d + (size_t)c.j0 * n;
	r1 = d + (size_t)c.j1 * n;
	return (1 - c.fy) * ((1 - c.fx) * r0[c.i0] + c.fx * r0[c.i1]) +
		c.fy * ((1 - c.fx) * r1[c.i0] + c.fx * r1[c.i1]);
}

double
mb_ndf_lookup(const struct mb_ndf *t, int level, double u, double v)
{
	return lookup(t, level, u, v);
}

double
mb_ndf_eval_level(const struct mb_ndf *t, const double h[3], double lev)
{
	double u, v;
	int l0;

	if (h[2] <= 0)
		return 0;
	mb_sc_from_dir(h, &u, &v);
	if (!(lev > 0) || t->nlev == 1)
		return lookup(t, 0, u, v);
	if (lev >= t->nlev - 1)
		return lookup(t, t->nlev - 1, u, v);
	l0 = (int)lev;
	lev -= l0;
	return (1 - lev) * lookup(t, l0, u, v) + lev * lookup(t, l0 + 1, u, v);
}

double
mb_ndf_eval(const struct mb_ndf *t, const double h[3], double footprint)
{
	/* level l has cells of 2 pi 4^l / R^2 sr: l = log2(R sqrt(footprint / 2 pi)) */
	if (!(footprint > 0) || t->nlev == 1)
		return mb_ndf_eval_level(t, h, 0);
	return mb_ndf_eval_level(t, h, log2(t->res * sqrt(footprint / (2 * MB_PI))));
}
