/*
 * brdfvec.c - the BRDF vector: every BRDF sampled on one fixed set of
 * (view, light) pairs, the common ground for distances in BRDF space.
 *
 * Why cell centres of Shirley-Chiu grids: they are equal-area, so each
 * sample stands for the same solid angle and a plain L2 norm is a
 * solid-angle-weighted one.  Why light-cell averages: a near-mirror lobe is
 * far narrower than a light cell (16 x 16 cells: 0.025 sr, about 9 degrees),
 * so point samples would either miss it or hit its peak; averaging through
 * the NDF pyramid makes each sample the cell's share of the reflected energy.
 * Each light cell is sampled at its 2 x 2 sub-cell centres, each read through
 * the NDF pyramid at the footprint of the whole light cell: the pyramid's
 * bilinear tent then spans twice the sub-sample spacing, where the tents of
 * neighbouring samples sum to nearly one (exactly, in 1D), so a lobe of any
 * width contributes its energy, not an aliased fraction of it.
 * Why the cosines: b cos(i) cos(o) is what a measurement (eq. 2) sees, and it
 * keeps the 1/cos growth of the microfacet term at grazing angles from
 * dominating the distances.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mb-util.h"
#include "mb-brdf.h"

#define PI 3.14159265358979323846

size_t
mb_brdfvec_size(int no, int ni)
{
	return (size_t)3 * no * no * ni * ni;
}

/* centres of an n x n Shirley-Chiu grid, each cell split into sub x sub
 * sub-cells: element ((j n + i) sub^2 + sj sub + si) */
static double *
grid_centres(int n, int sub)
{
	double *d = mb_mallocarray((size_t)n * n * sub * sub * 3, sizeof(double));
	size_t k = 0;

	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++)
			for (int sj = 0; sj < sub; sj++)
				for (int si = 0; si < sub; si++, k++)
					mb_sc_to_dir((i + (si + 0.5) / sub) / n,
						(j + (sj + 0.5) / sub) / n, d + 3 * k);
	return d;
}

void
mb_brdfvec_init(struct mb_brdfvec *v, int no, int ni)
{
	if (no < 1 || no > 64 || ni < 1 || ni > 64)
		mb_die("BRDF vector resolution %dx%d outside [1, 64]", no, ni);
	v->no = no;
	v->ni = ni;
	v->size = mb_brdfvec_size(no, ni);
	v->views = grid_centres(no, 1);
	v->lights = grid_centres(ni, 1);
	v->sublights = grid_centres(ni, MB_BRDFVEC_SUB);
	v->footprint = 2 * PI / ((double)ni * ni);
}

void
mb_brdfvec_free(struct mb_brdfvec *v)
{
	free(v->views);
	free(v->lights);
	free(v->sublights);
	memset(v, 0, sizeof *v);
}

void
mb_brdfvec_fill(const struct mb_brdfvec *v, const struct mb_brdf *b, const double *R,
	float *out)
{
	const int ns = MB_BRDFVEC_SUB * MB_BRDFVEC_SUB;
	size_t nl = (size_t)v->ni * v->ni, nv = (size_t)v->no * v->no, nsl = nl * ns;
	/* the light side does not depend on the view: local directions and
	 * their projected areas once per representative */
	double *li = mb_mallocarray(nsl * 4, sizeof(double));

	for (size_t k = 0; k < nsl; k++) {
		mb_frame_to_local(R, v->sublights + 3 * k, li + 4 * k);
		li[4 * k + 3] = mb_brdf_projected(b, li + 4 * k);
	}
	for (size_t a = 0; a < nv; a++) {
		const double *o = v->views + 3 * a;
		float *dst = out + 3 * a * nl;
		double lo[3], ao;

		mb_frame_to_local(R, o, lo);
		ao = mb_brdf_projected(b, lo);
		for (size_t k = 0; k < nl; k++) {
			double s = 0, w = o[2] * v->lights[3 * k + 2];
			int below = 0;

			if (ao > 0)
				for (int q = 0; q < ns; q++) {
					const double *l = li + 4 * (k * ns + q);
					if (l[3] > 0)
						s += mb_brdf_specular(b, lo, l, ao, l[3], v->footprint);
					else
						below++;
				}
			else
				below = ns;
			/* the diffuse term over the part of the cell above the
			 * (framed) horizon */
			for (int c = 0; c < 3; c++)
				dst[3 * k + c] = (float)(w * (b->rho_d[c] * (ns - below) +
					b->c_s[c] * s) / ns);
		}
	}
	free(li);
}

double
mb_brdfvec_dist2(const float *a, const float *b, size_t n)
{
	double s = 0;

	for (size_t k = 0; k < n; k++) {
		double d = (double)a[k] - b[k];
		s += d * d;
	}
	return s;
}

double
mb_brdfvec_relerr(const float *a, const float *b, size_t n)
{
	double num = 0, den = 0;

	for (size_t k = 0; k < n; k++) {
		double d = (double)a[k] - b[k];
		num += d * d;
		den += (double)b[k] * b[k];
	}
	if (den == 0)
		return num == 0 ? 0 : INFINITY;
	return num / den;
}
