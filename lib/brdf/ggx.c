/*
 * ggx.c - the analytic BRDF of a per-texel fit (mb-brdf.h, formats/mbfit.5):
 * mb's representative model with an anisotropic GGX NDF in closed form and
 * Smith's masking in place of the table and its shadowing, evaluated for
 * rendering and as a BRDF vector; and its records.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "core/mb-vec3.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"

void
mb_ggx_frame(const struct mb_ggx *g, double t[3], double b[3], double n[3])
{
	for (int c = 0; c < 3; c++) {
		n[c] = g->normal[c];
		t[c] = g->tangent[c];
	}
	mb_cross3(n, t, b);
}

/* Smith's G1 of a local direction k (k[2] > 0) for widths ax, ay */
static double
smith_g1(const double k[3], double ax2, double ay2)
{
	double z2 = k[2] * k[2];
	return 2 / (1 + sqrt(1 + (ax2 * k[0] * k[0] + ay2 * k[1] * k[1]) / z2));
}

/* local = (t.w, b.w, n.w) */
static void
to_local(const double t[3], const double b[3], const double n[3], const double w[3], double l[3])
{
	l[0] = mb_dot3(t, w);
	l[1] = mb_dot3(b, w);
	l[2] = mb_dot3(n, w);
}

/*
 * The specular factor per unit spec, per channel, of local directions
 * lo, li (both above the horizon): D G1 G1 F / (4 li.z lo.z).  fh > 0 widens
 * the lobe for a footprint of fh sr in h-space: a box of that area has a
 * slope variance of fh / 12 along each axis, and a GGX lobe seen through a
 * kernel of variance s^2 is close to one with alpha^2 + 2 s^2 (the usual
 * filtering rule), so alpha^2 + fh / 6; D stays normalised, so the lobe's
 * energy is kept and narrow lobes are averaged rather than aliased.
 */
static void
specular(const struct mb_ggx *g, const double lo[3], const double li[3], double fh, double s[3])
{
	double h[3] = { lo[0] + li[0], lo[1] + li[1], lo[2] + li[2] };
	double len = sqrt(mb_dot3(h, h));
	s[0] = s[1] = s[2] = 0;
	if (len < 1e-12)
		return;
	for (int c = 0; c < 3; c++)
		h[c] /= len;
	double oh = mb_dot3(lo, h);
	if (oh <= 0 || h[2] <= 0)
		return;
	double ax2 = (double)g->alpha[0] * g->alpha[0], ay2 = (double)g->alpha[1] * g->alpha[1];
	double fx2 = ax2 + fh / 6, fy2 = ay2 + fh / 6;
	double q = h[0] * h[0] / fx2 + h[1] * h[1] / fy2 + h[2] * h[2];
	double d = 1 / (MB_PI * sqrt(fx2 * fy2) * q * q);
	double v = d * smith_g1(lo, ax2, ay2) * smith_g1(li, ax2, ay2) / (4 * lo[2] * li[2]);
	for (int c = 0; c < 3; c++)
		s[c] = v * mb_fresnel_conductor(g->ior[c], g->kappa[c], oh);
}

void
mb_ggx_eval(const struct mb_ggx *g, const double o[3], const double i[3], double footprint,
	double rgb[3])
{
	double t[3], b[3], n[3], lo[3], li[3], s[3];
	mb_ggx_frame(g, t, b, n);
	to_local(t, b, n, o, lo);
	to_local(t, b, n, i, li);
	rgb[0] = rgb[1] = rgb[2] = 0;
	if (lo[2] <= 0 || li[2] <= 0)
		return;
	double fh = 0;
	if (footprint > 0) {
		double h[3] = { lo[0] + li[0], lo[1] + li[1], lo[2] + li[2] };
		double len = sqrt(mb_dot3(h, h)), oh = len > 1e-12 ? mb_dot3(lo, h) / len : 0;
		fh = oh > 0 ? footprint / (4 * oh) : 0;
	}
	specular(g, lo, li, fh, s);
	for (int c = 0; c < 3; c++)
		rgb[c] = g->base[c] / MB_PI + g->spec[c] * s[c];
}

void
mb_ggx_tabulate(const struct mb_ggx *g, int res, struct mb_brdf *b, double R[9])
{
	double t[3], bt[3], n[3];
	mb_ggx_frame(g, t, bt, n);
	/* the frame only tilts (the smallest rotation taking z to n); the
	 * lobe's turn is the table's own, as a representative's or a truth's
	 * is, so that the two line up with the Shirley-Chiu grid alike */
	mb_frame_make(R, n, 0);
	double tx = R[0] * t[0] + R[3] * t[1] + R[6] * t[2];
	double ty = R[1] * t[0] + R[4] * t[1] + R[7] * t[2];
	struct mb_ndf_param p = { MB_NDF_GGX, g->alpha[0], g->alpha[1], atan2(ty, tx), 0 };
	float rho[3], cs[3];
	for (int c = 0; c < 3; c++) {
		rho[c] = (float)(g->base[c] / MB_PI);
		cs[c] = (float)(MB_PI * g->spec[c] / 4);
	}
	mb_brdf_analytic(b, res, &p, rho, cs, 1.5);
	memcpy(b->ior, g->ior, sizeof b->ior);
	memcpy(b->kappa, g->kappa, sizeof b->kappa);
}

void
mb_ggx_vec(const struct mb_ggx *g, const struct mb_brdfvec *v, int res, float *out)
{
	if (res > 0) {
		struct mb_brdf b = { 0 };
		double R[9];
		mb_ggx_tabulate(g, res, &b, R);
		mb_brdfvec_fill(v, &b, R, out);
		mb_brdf_free(&b);
		return;
	}
	const int ns = MB_BRDFVEC_SUB * MB_BRDFVEC_SUB;
	size_t nl = (size_t)v->ni * v->ni, nv = (size_t)v->no * v->no;
	double t[3], b[3], n[3];
	mb_ggx_frame(g, t, b, n);
	for (size_t a = 0; a < nv; a++) {
		const double *o = v->views + 3 * a;
		double lo[3];
		to_local(t, b, n, o, lo);
		for (size_t k = 0; k < nl; k++) {
			double acc[3] = { 0, 0, 0 }, w = o[2] * v->lights[3 * k + 2];
			if (lo[2] > 0)
				for (int q = 0; q < ns; q++) {
					const double *i = v->sublights + 3 * (k * ns + q);
					double li[3], h[3], s[3];
					to_local(t, b, n, i, li);
					if (li[2] <= 0)
						continue;
					for (int c = 0; c < 3; c++)
						h[c] = lo[c] + li[c];
					double len = sqrt(mb_dot3(h, h));
					double oh = len > 1e-12 ? mb_dot3(lo, h) / len : 0;
					specular(
						g, lo, li, oh > 0 ? v->footprint / (4 * oh) : 0, s);
					for (int c = 0; c < 3; c++)
						acc[c] += g->base[c] / MB_PI + g->spec[c] * s[c];
				}
			for (int c = 0; c < 3; c++)
				out[3 * (a * nl + k) + c] = (float)(w * acc[c] / ns);
		}
	}
}

/* ---- records ---- */

void
mb_ggx_add_fields(struct mbs_header *h)
{
	mbs_set(h, "FIT", "ggx");
	mbs_add_field(h, "base", MBS_F32, 3);
	mbs_add_field(h, "spec", MBS_F32, 3);
	mbs_add_field(h, "ior", MBS_F32, 6);
	mbs_add_field(h, "metallic", MBS_F32, 1);
	mbs_add_field(h, "alpha", MBS_F32, 2);
	mbs_add_field(h, "normal", MBS_F32, 3);
	mbs_add_field(h, "tangent", MBS_F32, 3);
	mbs_add_field(h, "err", MBS_F32, 1);
}

void
mb_ggx_find_fields(struct mb_ggx_fields *f, const struct mbs_header *h, const char *src)
{
	const char *fit = mbs_get(h, "FIT");
	if (!fit)
		mb_die("%s: no FIT key: not a fit (mbfit(5))", src);
	if (strcmp(fit, "ggx") != 0)
		mb_die("%s: FIT=%s: only ggx is known", src, fit);
	f->base = mbs_need_field(h, "base", 3, src);
	f->spec = mbs_need_field(h, "spec", 3, src);
	f->ior = mbs_need_field(h, "ior", 6, src);
	f->metallic = mbs_need_field(h, "metallic", 1, src);
	f->alpha = mbs_need_field(h, "alpha", 2, src);
	f->normal = mbs_need_field(h, "normal", 3, src);
	f->tangent = mbs_need_field(h, "tangent", 3, src);
	f->err = mbs_need_field(h, "err", 1, src);
}

static int
in01(const float *v, int n)
{
	for (int c = 0; c < n; c++)
		if (!(v[c] >= 0 && v[c] <= 1))
			return 0;
	return 1;
}

const char *
mb_ggx_check(const struct mb_ggx *g)
{
	if (!in01(g->base, 3))
		return "base outside [0, 1]";
	if (!in01(g->spec, 3))
		return "spec outside [0, 1]";
	const char *m = mb_fresnel_check(g->ior, g->kappa);
	if (m)
		return m;
	if (!in01(&g->metallic, 1))
		return "metallic outside [0, 1]";
	if (!(g->alpha[0] >= MB_GGX_ALPHA_MIN && g->alpha[0] <= 1 &&
		    g->alpha[1] >= MB_GGX_ALPHA_MIN && g->alpha[1] <= g->alpha[0]))
		return "alpha outside 1e-3 <= ay <= ax <= 1";
	double n2 = 0, t2 = 0, nt = 0;
	for (int c = 0; c < 3; c++) {
		n2 += (double)g->normal[c] * g->normal[c];
		t2 += (double)g->tangent[c] * g->tangent[c];
		nt += (double)g->normal[c] * g->tangent[c];
	}
	if (!(fabs(n2 - 1) <= 2e-4 && fabs(t2 - 1) <= 2e-4 && fabs(nt) <= 1e-4))
		return "normal and tangent are not unit and perpendicular";
	if (!(g->normal[2] > 0))
		return "normal below the sample's plane";
	if (!(g->err >= 0))
		return "err negative or not a number";
	return NULL;
}

const char *
mb_ggx_get(const struct mb_ggx_fields *f, const void *rec, struct mb_ggx *g)
{
	const struct {
		const struct mbs_field *f;
		const char *msg;
	} all[] = { { f->base, "base is not finite" }, { f->spec, "spec is not finite" },
		{ f->ior, "ior is not finite" }, { f->metallic, "metallic is not finite" },
		{ f->alpha, "alpha is not finite" }, { f->normal, "normal is not finite" },
		{ f->tangent, "tangent is not finite" }, { f->err, "err is not finite" } };
	for (size_t i = 0; i < sizeof all / sizeof *all; i++)
		if (mbs_nonfinite(all[i].f, rec))
			return all[i].msg;
	float nk[6];
	mbs_get_f32(f->base, rec, g->base);
	mbs_get_f32(f->spec, rec, g->spec);
	mbs_get_f32(f->ior, rec, nk);
	memcpy(g->ior, nk, sizeof g->ior);
	memcpy(g->kappa, nk + 3, sizeof g->kappa);
	mbs_get_f32(f->metallic, rec, &g->metallic);
	mbs_get_f32(f->alpha, rec, g->alpha);
	mbs_get_f32(f->normal, rec, g->normal);
	mbs_get_f32(f->tangent, rec, g->tangent);
	mbs_get_f32(f->err, rec, &g->err);
	return mb_ggx_check(g);
}

void
mb_ggx_put(const struct mb_ggx_fields *f, void *rec, const struct mb_ggx *g)
{
	float nk[6];
	memcpy(nk, g->ior, sizeof g->ior);
	memcpy(nk + 3, g->kappa, sizeof g->kappa);
	mbs_put_f32(f->base, rec, g->base);
	mbs_put_f32(f->spec, rec, g->spec);
	mbs_put_f32(f->ior, rec, nk);
	mbs_put_f32(f->metallic, rec, &g->metallic);
	mbs_put_f32(f->alpha, rec, g->alpha);
	mbs_put_f32(f->normal, rec, g->normal);
	mbs_put_f32(f->tangent, rec, g->tangent);
	mbs_put_f32(f->err, rec, &g->err);
}
