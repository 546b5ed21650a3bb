/*
 * maps.c - one fitted texel (mbfit(5)) in the parameters of glTF 2.0, of
 * OpenPBR Surface and of a Substance-style map folder.  Every formula of
 * mb-export(1)'s MAPPING is here and only here.
 *
 * The texel's tangent space, shared by the formats: +x along the texel
 * columns (u), +y toward row 0 (v = 0, the top of the image: glTF's and
 * OpenGL's "green up", MaterialX's +v), +z the sample's normal.  In the
 * sample frame of mbcamera(5) (y along the rows) that is (x, -y, z).
 */
#include <math.h>

#include "brdf/mb-brdf.h"
#include "export/mb-export.h"

double
mb_srgb_encode(double v)
{
	if (!(v > 0))
		return 0;
	if (v >= 1)
		return 1;
	return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1 / 2.4) - 0.055;
}

static double
clamp01(double v)
{
	return v < 0 ? 0 : v > 1 ? 1 : v;
}

/* Schlick's curve through f0 at cosine c (OpenPBR's metal is a Schlick
 * curve with an edge tint at cos 82 deg, mu = 1/7) */
static double
schlick(double f0, double c)
{
	return mb_fresnel_schlick(f0, c);
}

void
mb_export_texel(const struct mb_ggx *t, struct mb_export_texel *e)
{
	double ax = t->alpha[0], ay = t->alpha[1], m = t->metallic, smax = 0;
	double f82[3], f0_mean = 0, fe;
	e->dielectric = t->kappa[0] == 0 && t->kappa[1] == 0 && t->kappa[2] == 0;
	e->n_mean = (t->ior[0] + t->ior[1] + t->ior[2]) / 3.0;
	for (int c = 0; c < 3; c++) {
		e->f0[c] = mb_fresnel_conductor(t->ior[c], t->kappa[c], 1);
		f82[c] = mb_fresnel_conductor(t->ior[c], t->kappa[c], 1.0 / 7);
		f0_mean += e->f0[c] / 3;
		if (t->spec[c] > smax)
			smax = t->spec[c];
	}
	/* glTF: one base colour is the diffuse albedo of the dielectric part
	 * and the F0 of the metal part */
	for (int c = 0; c < 3; c++)
		e->base_color[c] = clamp01((1 - m) * t->base[c] + m * e->f0[c] * t->spec[c]);
	e->metallic = m;
	e->roughness = sqrt(ay);
	/* at = mix(ab, 1, s^2) with ab = ay, at = ax */
	e->aniso_strength = ay < 1 ? sqrt(clamp01((ax - ay) / (1 - ay))) : 0;
	e->normal_ts[0] = t->normal[0];
	e->normal_ts[1] = -t->normal[1];
	e->normal_ts[2] = t->normal[2];
	/* the tangent projected on the quad's tangent plane */
	double dx = t->tangent[0], dy = -t->tangent[1], len = sqrt(dx * dx + dy * dy);
	if (len > 1e-6) {
		e->aniso_dir[0] = dx / len;
		e->aniso_dir[1] = dy / len;
	} else {
		e->aniso_dir[0] = 1;
		e->aniso_dir[1] = 0;
	}
	/* KHR_materials_specular: F90 = strength, F0 = strength x ratio */
	e->spec_strength = smax;
	for (int c = 0; c < 3; c++)
		e->spec_ratio[c] = smax > 0 ? e->f0[c] * t->spec[c] / smax : 0;

	/* OpenPBR: the dielectric of the same mean F0, its tint the spec with
	 * the channels' F0 spread folded in; the metal's F0 and edge tint */
	double sf = sqrt(fmin(f0_mean, 0.999));
	e->opbr_ior = (1 + sf) / (1 - sf);
	fe = mb_fresnel(e->opbr_ior, 1);
	for (int c = 0; c < 3; c++) {
		double tint_d = fe > 0 ? clamp01(t->spec[c] * e->f0[c] / fe) : 0;
		double metal_f0 = e->f0[c] * t->spec[c];
		double s82 = schlick(metal_f0, 1.0 / 7);
		double tint_m = s82 > 0 ? clamp01(t->spec[c] * f82[c] / s82) : 0;
		e->opbr_base_color[c] = clamp01((1 - m) * t->base[c] + m * metal_f0);
		e->opbr_specular_color[c] = (1 - m) * tint_d + m * tint_m;
	}
	/* at = r^2 sqrt(2 / (1 + (1 - a)^2)), ab = (1 - a) at, inverted */
	e->opbr_roughness = pow(0.5 * (ax * ax + ay * ay), 0.25);
	e->opbr_anisotropy = clamp01(1 - ay / ax);
	/* Substance's specular level: F0 = 0.08 level (metals take F0 from
	 * the base colour and ignore it) */
	e->level = clamp01(
		(e->f0[0] * t->spec[0] + e->f0[1] * t->spec[1] + e->f0[2] * t->spec[2]) / 3 / 0.08);
}
