/*
 * albedo.c - directional albedo of a representative (mb-brdf.h): the share
 * of the light arriving from direction o that the BRDF sends back anywhere,
 *   a(o) = integral b(o, i) (i.n) dw_i,
 * which energy conservation keeps at most 1.  The specular part is
 * integrated over half vectors, dw_i = 4 (o.h) dw_h, on the cells of one
 * level of the NDF's own pyramid: each cell holds D's average, so a lobe
 * narrower than a cell keeps its mass instead of being missed.
 */
#include <math.h>
#include <stdlib.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"

#define ALBEDO_RES 128 /* the finest pyramid level used at most this wide */

/* the pyramid level albedo integrates over */
static int
albedo_level(const struct mb_ndf *t)
{
	int lev = 0;
	while (lev + 1 < t->nlev && t->lres[lev] > ALBEDO_RES)
		lev++;
	return lev;
}

/* mb_brdf_albedo, with the level's cell centres h in hdir (3 a cell) or,
 * hdir NULL, made cell by cell */
static void
albedo_of(const struct mb_brdf *b, const double *R, const double o[3], const double *hdir,
	double a[3])
{
	const struct mb_ndf *t = &b->ndf;
	int lev = albedo_level(t);
	double lo[3], po, spec[3] = { 0, 0, 0 };

	mb_frame_to_local(R, o, lo);
	a[0] = a[1] = a[2] = 0;
	if (lo[2] <= 0)
		return;
	int n = t->lres[lev];
	const float *d = t->lev[lev];
	double dw = 2 * MB_PI / ((double)n * n);
	po = mb_brdf_projected(b, lo);
	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++) {
			double dv = d[(size_t)j * n + i], hc[3], li[3], oh, f[3], pi;
			const double *h = hc;
			if (dv == 0)
				continue;
			if (hdir)
				h = hdir + 3 * ((size_t)j * n + i);
			else
				mb_sc_to_dir((i + 0.5) / n, (j + 0.5) / n, hc);
			oh = lo[0] * h[0] + lo[1] * h[1] + lo[2] * h[2];
			if (oh <= 0)
				continue;
			for (int c = 0; c < 3; c++)
				li[c] = 2 * oh * h[c] - lo[c];
			if (li[2] <= 0)
				continue;
			pi = mb_brdf_projected(b, li);
			mb_brdf_fresnel(b, oh, f);
			double w = dv * 4 * oh * li[2] * dw / (MB_PI * po * pi);
			for (int c = 0; c < 3; c++)
				spec[c] += w * f[c];
		}
	for (int c = 0; c < 3; c++)
		a[c] = MB_PI * b->rho_d[c] + b->c_s[c] * spec[c];
}

void
mb_brdf_albedo(const struct mb_brdf *b, const double *R, const double o[3], double a[3])
{
	albedo_of(b, R, o, NULL, a);
}

double
mb_brdf_albedo_max(const struct mb_brdf *b, double a[3], double *theta)
{
	static const double th[] = { 0, 30, 50, 65, 75, 82, 87 };
	double worst = 0;
	/* the cells' centres once for the 25 views, not once a view */
	int n = b->ndf.lres[albedo_level(&b->ndf)];
	double *hdir = mb_mallocarray((size_t)n * n * 3, sizeof *hdir);

	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++)
			mb_sc_to_dir((i + 0.5) / n, (j + 0.5) / n, hdir + 3 * ((size_t)j * n + i));
	a[0] = a[1] = a[2] = 0;
	*theta = 0;
	for (size_t q = 0; q < sizeof th / sizeof *th; q++)
		for (int p = 0; p < (q ? 4 : 1); p++) {
			double t = th[q] * MB_PI / 180, ph = p * MB_PI / 4, v[3], x[3];
			double o[3] = { sin(t) * cos(ph), sin(t) * sin(ph), cos(t) };
			albedo_of(b, NULL, o, hdir, x);
			for (int c = 0; c < 3; c++)
				if (x[c] > worst) {
					worst = x[c];
					*theta = th[q];
				}
			for (int c = 0; c < 3; c++)
				v[c] = fmax(a[c], x[c]);
			for (int c = 0; c < 3; c++)
				a[c] = v[c];
		}
	free(hdir);
	return worst;
}
