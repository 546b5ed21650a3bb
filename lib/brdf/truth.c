/*
 * truth.c - ground-truth texel records (mb-truth.h, formats/mbtruth.5).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-truth.h"


void
mb_truth_add_fields(struct mbs_header *h)
{
	mbs_add_field(h, "rho_d", MBS_F32, 3);
	mbs_add_field(h, "c_s", MBS_F32, 3);
	mbs_add_field(h, "ior", MBS_F32, 6);
	mbs_add_field(h, "ndf", MBS_F32, 5);
	mbs_add_field(h, "material", MBS_I32, 1);
	mbs_add_field(h, "normal", MBS_F32, 3);
}

void
mb_truth_add_kind_fields(struct mbs_header *h)
{
	mb_truth_add_fields(h);
	mbs_add_field(h, "kind", MBS_I32, 1);
	mbs_add_field(h, "param", MBS_F32, MB_TRUTH_NPARAM);
}

static const char *const kind_names[MB_TRUTH_NKINDS] = { "microfacet", "clearcoat", "oren-nayar",
	"fabric", "measured" };

const char *
mb_truth_kind_name(int kind)
{
	return kind >= 0 && kind < MB_TRUTH_NKINDS ? kind_names[kind] : NULL;
}

void
mb_truth_find_fields(struct mb_truth_fields *f, const struct mbs_header *h, const char *src)
{
	f->rho_d = mbs_need_field(h, "rho_d", 3, src);
	f->c_s = mbs_need_field(h, "c_s", 3, src);
	mb_ior_find(&f->ior, h, src);
	f->ndf = mbs_need_field(h, "ndf", 5, src);
	f->material = mbs_need_field(h, "material", 1, src);
	f->normal = mbs_find_field(h, "normal") >= 0 ? mbs_need_field(h, "normal", 3, src) : NULL;
	f->kind = f->param = NULL;
	if (mbs_find_field(h, "kind") >= 0 || mbs_find_field(h, "param") >= 0) {
		f->kind = mbs_need_field(h, "kind", 1, src);
		f->param = mbs_need_field(h, "param", MB_TRUTH_NPARAM, src);
	}
	f->nmeasured = 0;
	for (;;) {
		char key[32];
		const char *v;
		snprintf(key, sizeof key, "MEASURED_%d", f->nmeasured);
		if (!(v = mbs_get(h, key)))
			break;
		if (!*v)
			mb_die("%s: %s is empty", src, key);
		if (f->nmeasured == MB_TRUTH_MEASURED_MAX)
			mb_die("%s: more than %d measured tables", src, MB_TRUTH_MEASURED_MAX);
		f->nmeasured++;
	}
}

/* what each kind's parameter is and where it may lie */
struct kind_param {
	const char *name;
	double lo, hi;
};
static const struct kind_param kind_params[MB_TRUTH_NKINDS][MB_TRUTH_NPARAM] = {
	[MB_TRUTH_CLEARCOAT] = { { "coat weight", 0, 1 }, { "coat roughness", 1e-3, 1 },
		{ "coat index", 1.05, 3 } },
	[MB_TRUTH_OREN_NAYAR] = { { "sigma", 0, MB_PI / 2 } },
	[MB_TRUTH_FABRIC] = { { "sheen red", 0, 1 }, { "sheen green", 0, 1 },
		{ "sheen blue", 0, 1 }, { "sheen roughness", 0.05, 1 },
		{ "retro-reflection weight", 0, 1 }, { "retro-reflection exponent", 1, 200 } },
	[MB_TRUTH_MEASURED] = { { "measured table", 0, MB_TRUTH_MEASURED_MAX - 1 } },
};

const char *
mb_truth_check_kind(const struct mb_truth *t, int nmeasured)
{
	static _Thread_local char msg[96];

	if (!mb_truth_kind_name(t->kind))
		return "unknown truth kind (expected 0 to 4: microfacet, clearcoat, oren-nayar, "
		       "fabric, measured)";
	for (int k = 0; k < MB_TRUTH_NPARAM; k++) {
		const struct kind_param *p = &kind_params[t->kind][k];
		double v = t->param[k];
		if (!isfinite(v)) {
			snprintf(msg, sizeof msg, "param[%d] is not finite", k);
			return msg;
		}
		if (!p->name) {
			if (v != 0) {
				snprintf(msg, sizeof msg, "param[%d] is not 0 (unused by kind %s)",
					k, kind_names[t->kind]);
				return msg;
			}
			continue;
		}
		if (!(v >= p->lo && v <= p->hi + 1e-6 * p->hi)) {
			snprintf(msg, sizeof msg, "%s %.6g outside [%.6g, %.6g]", p->name, v, p->lo,
				p->hi);
			return msg;
		}
	}
	if (t->kind == MB_TRUTH_MEASURED) {
		double v = t->param[0];
		if (v != floor(v))
			return "measured table index is not an integer";
		if (v >= nmeasured) {
			snprintf(msg, sizeof msg,
				"measured table %d but the stream names %d "
				"(MEASURED_k keys)",
				(int)v, nmeasured);
			return msg;
		}
	}
	return NULL;
}

void
mb_truth_set_eta(struct mb_truth *t, double eta)
{
	mb_ior_set_eta(t->ior, t->kappa, eta);
}

void
mb_truth_set_normal(struct mb_truth *t, const double n[3])
{
	double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), u[3] = { 0, 0, 1 };

	if (len > 0)
		for (int k = 0; k < 3; k++)
			u[k] = n[k] / len;
	for (int k = 0; k < 3; k++)
		t->normal[k] = (float)u[k];
	/* exactly +z after rounding: flat, no frame at all */
	t->tilted = !(t->normal[0] == 0 && t->normal[1] == 0 && t->normal[2] == 1);
	for (int k = 0; k < 3; k++)
		u[k] = t->normal[k];
	mb_frame_make(t->frame, u, 0);
}

const double *
mb_truth_frame(const struct mb_truth *t)
{
	return t->tilted ? t->frame : NULL;
}

void
mb_truth_tangent(const struct mb_truth *t, double tan[3])
{
	double R[9], n[3] = { t->normal[0], t->normal[1], t->normal[2] };
	mb_frame_make(R, n, t->ndf.angle);
	mb_frame_tangent(R, tan);
}

const char *
mb_truth_get(struct mb_truth *t, const struct mb_truth_fields *f, const void *rec)
{
	float p[5], nf[3] = { 0, 0, 1 }, nk[6] = { 0, 0, 0, 0, 0, 0 };
	const char *bad;
	int64_t m;

	mbs_get_f32(f->rho_d, rec, t->rho_d);
	mbs_get_f32(f->c_s, rec, t->c_s);
	if ((bad = mb_ior_get(&f->ior, rec, 1, nk)))
		return bad;
	memcpy(t->ior, nk, sizeof t->ior);
	memcpy(t->kappa, nk + 3, sizeof t->kappa);
	mbs_get_f32(f->ndf, rec, p);
	mbs_get_i64(f->material, rec, &m);
	for (int c = 0; c < 3; c++) {
		if (!isfinite(t->rho_d[c]) || t->rho_d[c] < 0)
			return "rho_d is negative or not finite";
		if (!isfinite(t->c_s[c]) || t->c_s[c] < 0)
			return "c_s is negative or not finite";
	}
	for (int k = 0; k < 5; k++)
		if (!isfinite(p[k]))
			return "ndf parameter not finite";
	if (p[0] != MB_NDF_GGX && p[0] != MB_NDF_BECKMANN && p[0] != MB_NDF_SATIN)
		return "unknown NDF kind (expected 0, 1 or 2)";
	if (!(p[1] >= 1e-4f && p[1] <= 2 && p[2] >= 1e-4f && p[2] <= 2))
		return "NDF roughness outside [1e-4, 2]";
	if (!(p[4] >= 0 && p[4] <= MB_PI / 3 + 1e-6))
		return "satin tilt outside [0, pi/3]";
	if (m < 0 || m > INT32_MAX)
		return "material is negative";
	if (f->normal) {
		mbs_get_f32(f->normal, rec, nf);
		double len = sqrt(
			(double)nf[0] * nf[0] + (double)nf[1] * nf[1] + (double)nf[2] * nf[2]);
		if (!isfinite(len) || !(fabs(len - 1) <= 1e-3))
			return "normal is not a finite unit vector";
		if (!(nf[2] > 0))
			return "normal is not above the horizon";
	}
	double nd[3] = { nf[0], nf[1], nf[2] };
	mb_truth_set_normal(t, nd);
	memset(&t->ndf, 0, sizeof t->ndf);
	t->ndf.kind = (enum mb_ndf_kind)(int)p[0];
	t->ndf.ax = p[1];
	t->ndf.ay = p[2];
	t->ndf.angle = p[3];
	t->ndf.tilt = p[4];
	t->material = (int)m;
	t->kind = MB_TRUTH_MICROFACET;
	memset(t->param, 0, sizeof t->param);
	if (f->kind) {
		int64_t kind;
		mbs_get_i64(f->kind, rec, &kind);
		mbs_get_f32(f->param, rec, t->param);
		t->kind = kind >= 0 && kind < MB_TRUTH_NKINDS ? (int)kind : -1;
		if ((bad = mb_truth_check_kind(t, f->nmeasured)))
			return bad;
	}
	return NULL;
}

void
mb_truth_put(const struct mb_truth *t, const struct mb_truth_fields *f, void *rec)
{
	float p[5] = { (float)t->ndf.kind, (float)t->ndf.ax, (float)t->ndf.ay, (float)t->ndf.angle,
		(float)t->ndf.tilt };
	int64_t m = t->material;

	mbs_put_f32(f->rho_d, rec, t->rho_d);
	mbs_put_f32(f->c_s, rec, t->c_s);
	mb_ior_put(&f->ior, rec, t->ior, t->kappa);
	mbs_put_f32(f->ndf, rec, p);
	mbs_put_i64(f->material, rec, &m);
	if (f->kind) {
		int64_t kind = t->kind;
		mbs_put_i64(f->kind, rec, &kind);
		mbs_put_f32(f->param, rec, t->param);
	} else if (t->kind != MB_TRUTH_MICROFACET)
		mb_die("a truth of kind %s in a stream without the kind field",
			mb_truth_kind_name(t->kind) ? mb_truth_kind_name(t->kind) : "?");
	if (f->normal) {
		float n[3] = { t->normal[0], t->normal[1], t->normal[2] };
		if (n[0] == 0 && n[1] == 0 && n[2] == 0)
			n[2] = 1;
		mbs_put_f32(f->normal, rec, n);
	}
}

int
mb_truth_res(const struct mbs_header *h, const char *src)
{
	if (!mbs_get(h, "TRUTH_RES"))
		return MB_TRUTH_RES_DEFAULT;
	return (int)mbs_need_int(h, "TRUTH_RES", 1, MB_NDF_RES_MAX, src);
}

void
mb_truth_brdf(const struct mb_truth *t, int ndf_res, struct mb_brdf *b)
{
	if (t->kind != MB_TRUTH_MICROFACET)
		mb_die("truth kind %s is not mb's model: it has no mb_brdf (mb_truth_prepare "
		       "evaluates it)",
			mb_truth_kind_name(t->kind) ? mb_truth_kind_name(t->kind) : "?");
	mb_brdf_analytic(b, ndf_res, &t->ndf, t->rho_d, t->c_s, 0);
	memcpy(b->ior, t->ior, sizeof b->ior);
	memcpy(b->kappa, t->kappa, sizeof b->kappa);
}
