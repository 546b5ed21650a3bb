/* fit.c - a fit record (formats/mbfit.5) read and checked: the ranges and
 * the unit, perpendicular vectors the format promises, so that every
 * formula of maps.c meets only values it is defined for. */
#include <math.h>
#include <string.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"
#include "export/mb-export.h"

void
mb_fit_fields(struct mb_fit_fields *f, const struct mbs_header *h, const char *src)
{
	const char *fit = mbs_get(h, "FIT");
	if (!h->width || !h->height)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", src);
	if (!fit)
		mb_die("%s: no FIT key (not a fit, mbfit(5))", src);
	if (strcmp(fit, "ggx") != 0)
		mb_die("%s: FIT=%s: only ggx is known", src, fit);
	f->base = mbs_need_field(h, "base", 3, src);
	f->spec = mbs_need_field(h, "spec", 3, src);
	f->ior = mbs_need_field(h, "ior", 6, src);
	f->metallic = mbs_need_field(h, "metallic", 1, src);
	f->alpha = mbs_need_field(h, "alpha", 2, src);
	f->normal = mbs_need_field(h, "normal", 3, src);
	f->tangent = mbs_need_field(h, "tangent", 3, src);
}

static int
in01(const float *v, int n)
{
	for (int i = 0; i < n; i++)
		if (!(v[i] >= 0 && v[i] <= 1))
			return 0;
	return 1;
}

/* unit to 1e-4, as mbfit(5) says */
static int
unit(const float *v)
{
	double l = sqrt((double)v[0] * v[0] + (double)v[1] * v[1] + (double)v[2] * v[2]);
	return fabs(l - 1) <= 1e-4;
}

const char *
mb_fit_texel(const struct mb_fit_fields *f, const void *rec, struct mb_fit_texel *t)
{
	const struct mbs_field *all[] = { f->base, f->spec, f->ior, f->metallic, f->alpha,
		f->normal, f->tangent };
	float ior[6];
	for (size_t i = 0; i < sizeof all / sizeof *all; i++)
		if (mbs_nonfinite(all[i], rec))
			return all[i] == f->base        ? "base is not finite"
				: all[i] == f->spec     ? "spec is not finite"
				: all[i] == f->ior      ? "ior is not finite"
				: all[i] == f->metallic ? "metallic is not finite"
				: all[i] == f->alpha    ? "alpha is not finite"
				: all[i] == f->normal   ? "normal is not finite"
							: "tangent is not finite";
	mbs_get_f32(f->base, rec, t->base);
	mbs_get_f32(f->spec, rec, t->spec);
	mbs_get_f32(f->ior, rec, ior);
	mbs_get_f32(f->metallic, rec, &t->metallic);
	mbs_get_f32(f->alpha, rec, t->alpha);
	mbs_get_f32(f->normal, rec, t->normal);
	mbs_get_f32(f->tangent, rec, t->tangent);
	memcpy(t->n, ior, sizeof t->n);
	memcpy(t->k, ior + 3, sizeof t->k);
	if (!in01(t->base, 3))
		return "base outside [0, 1]";
	if (!in01(t->spec, 3))
		return "spec outside [0, 1]";
	if (!in01(&t->metallic, 1))
		return "metallic outside [0, 1]";
	const char *msg = mb_fresnel_check(t->n, t->k);
	if (msg)
		return msg;
	if (!(t->alpha[0] >= 1e-3f && t->alpha[0] <= 1 && t->alpha[1] >= 1e-3f && t->alpha[1] <= 1))
		return "alpha outside [1e-3, 1]";
	if (!(t->alpha[0] >= t->alpha[1]))
		return "alpha: ax < ay";
	if (!unit(t->normal) || !(t->normal[2] > 0))
		return "normal is not a unit vector with z > 0";
	if (!unit(t->tangent))
		return "tangent is not a unit vector";
	double d = (double)t->normal[0] * t->tangent[0] + (double)t->normal[1] * t->tangent[1] +
		(double)t->normal[2] * t->tangent[2];
	if (fabs(d) > 1e-4)
		return "tangent is not perpendicular to normal";
	return NULL;
}
