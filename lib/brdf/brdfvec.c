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

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"


size_t
mb_brdfvec_size(int no, int ni)
{
	return (size_t)3 * no * no * ni * ni;
}

double *
mb_sc_grid_centres(int n, int sub)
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

/*
 * The pairs' geometry does not depend on the representative: for every view
 * a and light sub-cell q, the half vector h (sample coordinates; a frame
 * turns it with o and i, R^T h = normalize(R^T o + R^T i)), o.h (which a
 * frame keeps), and the part of the pyramid level the footprint sets,
 * 0.5 log2(footprint / (8 pi o.h)), to which a table adds log2 R (level l
 * has cells of 2 pi 4^l / R^2 sr).  mb_brdfvec_init works them out once
 * into v->plan: PAIR doubles a pair, view-major, light cell, then sub-cell.
 */
#define PAIR 5

static double *
pair_plan(const struct mb_brdfvec *v)
{
	return v->plan;
}

void
mb_brdfvec_init(struct mb_brdfvec *v, int no, int ni)
{
	const int ns = MB_BRDFVEC_SUB * MB_BRDFVEC_SUB;
	size_t nv, nsl;
	double *sub, *plan;

	if (no < 1 || no > 64 || ni < 1 || ni > 64)
		mb_die("BRDF vector resolution %dx%d outside [1, 64]", no, ni);
	v->no = no;
	v->ni = ni;
	v->size = mb_brdfvec_size(no, ni);
	v->views = mb_sc_grid_centres(no, 1);
	v->lights = mb_sc_grid_centres(ni, 1);
	v->footprint = 2 * MB_PI / ((double)ni * ni);
	nv = (size_t)no * no;
	nsl = (size_t)ni * ni * ns;
	sub = mb_sc_grid_centres(ni, MB_BRDFVEC_SUB);
	v->sublights = sub;
	v->plan = mb_mallocarray(nv * nsl, PAIR * sizeof(double));
	plan = pair_plan(v);
	for (size_t a = 0; a < nv; a++) {
		const double *o = v->views + 3 * a;
		for (size_t q = 0; q < nsl; q++) {
			const double *i = v->sublights + 3 * q;
			double *p = plan + PAIR * (a * nsl + q);
			double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] };
			double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]), oh = 0;
			if (len >= 1e-12) {
				for (int c = 0; c < 3; c++)
					h[c] /= len;
				oh = o[0] * h[0] + o[1] * h[1] + o[2] * h[2];
			}
			p[0] = h[0];
			p[1] = h[1];
			p[2] = h[2];
			p[3] = oh > 0 ? oh : 0; /* 0: no specular term */
			p[4] = oh > 0 ? 0.5 * log2(v->footprint / (8 * MB_PI * oh)) : 0;
		}
	}
}

void
mb_brdfvec_free(struct mb_brdfvec *v)
{
	mb_free_all(4, v->views, v->lights, v->sublights, v->plan);
	memset(v, 0, sizeof *v);
}

/*
 * The specular factor of each pair is mb_brdf_specular's, D(h) F(o.h) /
 * (pi ao ai) with D read at the footprint's level, from the plan: a rotation
 * of h, an NDF lookup and a Fresnel term per pair.
 */
void
mb_brdfvec_fill(const struct mb_brdfvec *v, const struct mb_brdf *b, const double *R, float *out)
{
	const int ns = MB_BRDFVEC_SUB * MB_BRDFVEC_SUB;
	size_t nl = (size_t)v->ni * v->ni, nv = (size_t)v->no * v->no, nsl = nl * ns;
	const double *plan = pair_plan(v);
	double lres = log2(b->ndf.res), rho[3], cs[3], f[3];
	int diel = mb_brdf_is_dielectric(b);
	/* the light side does not depend on the view: local directions' heights
	 * and 1 / (pi ai) once per representative (0 below the framed horizon) */
	double *inv_ai = mb_mallocarray(nsl, sizeof(double));

	for (int c = 0; c < 3; c++) {
		rho[c] = b->rho_d[c];
		cs[c] = b->c_s[c];
	}
	for (size_t k = 0; k < nsl; k++) {
		double l[3], ai;
		mb_frame_to_local(R, v->sublights + 3 * k, l);
		ai = l[2] > 0 ? mb_brdf_projected(b, l) : 0;
		inv_ai[k] = ai > 0 ? 1 / (MB_PI * ai) : 0;
	}
	for (size_t a = 0; a < nv; a++) {
		const double *o = v->views + 3 * a, *pa = plan + PAIR * a * nsl;
		float *dst = out + 3 * a * nl;
		double lo[3], ao;

		mb_frame_to_local(R, o, lo);
		ao = lo[2] > 0 ? mb_brdf_projected(b, lo) : 0;
		for (size_t k = 0; k < nl; k++) {
			double s[3] = { 0, 0, 0 }, w = o[2] * v->lights[3 * k + 2];
			int above = 0;

			if (ao > 0)
				for (int q = 0; q < ns; q++) {
					size_t sq = k * ns + q;
					const double *p = pa + PAIR * sq;
					double hl[3], d;
					if (inv_ai[sq] == 0)
						continue;
					above++;
					if (p[3] == 0)
						continue;
					mb_frame_to_local(R, p, hl);
					d = mb_ndf_eval_level(&b->ndf, hl, lres + p[4]);
					if (d == 0)
						continue;
					if (diel) {
						s[0] += d * mb_fresnel(b->ior[0], p[3]) *
							inv_ai[sq];
						continue;
					}
					mb_brdf_fresnel(b, p[3], f);
					for (int c = 0; c < 3; c++)
						s[c] += d * f[c] * inv_ai[sq];
				}
			if (diel)
				s[1] = s[2] = s[0];
			if (ao > 0)
				for (int c = 0; c < 3; c++)
					s[c] /= ao;
			/* the diffuse term over the part of the cell above the
			 * (framed) horizon */
			for (int c = 0; c < 3; c++)
				dst[3 * k + c] = (float)(w * (rho[c] * above + cs[c] * s[c]) / ns);
		}
	}
	free(inv_ai);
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
