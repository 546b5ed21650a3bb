/*
 * rep-record.c - representatives in mb streams (mb-brdf.h,
 * formats/mbrep.5): the record's fields, and reading a record into a
 * prepared mb_brdf with the checks every reader of representatives needs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"

void
mb_brdf_add_fields(struct mbs_header *h, int ndf_res)
{
	if (ndf_res < 1 || ndf_res > MB_NDF_RES_MAX)
		mb_die("NDF resolution %d outside [1, %d]", ndf_res, MB_NDF_RES_MAX);
	mbs_set(h, "NDF_RES", "%d", ndf_res);
	mbs_add_field(h, "rho_d", MBS_F32, 3);
	mbs_add_field(h, "c_s", MBS_F32, 3);
	mbs_add_field(h, "ior", MBS_F32, 6);
	mbs_add_field(h, "ndf", MBS_F32, (size_t)ndf_res * ndf_res);
}

void
mb_ior_find(struct mb_ior_field *f, const struct mbs_header *h, const char *src)
{
	f->ior = f->eta = NULL;
	if (mbs_find_field(h, "ior") >= 0 || mbs_find_field(h, "eta") < 0)
		f->ior = mbs_need_field(h, "ior", 6, src);
	else
		f->eta = mbs_need_field(h, "eta", 1, src);
}

const char *
mb_ior_get(const struct mb_ior_field *f, const void *rec, int white, float nk[6])
{
	int zero = 1;

	if (f->ior) {
		mbs_get_f32(f->ior, rec, nk);
	} else {
		mbs_get_f32(f->eta, rec, nk);
		if (!((white && nk[0] == 0) || (nk[0] > 1 && nk[0] <= 3)))
			return white ? "eta is outside (1, 3] and not 0" : "eta is outside (1, 3]";
		nk[1] = nk[2] = nk[0];
		nk[3] = nk[4] = nk[5] = 0;
	}
	for (int k = 0; k < 6; k++)
		zero &= nk[k] == 0;
	return white && zero ? NULL : mb_fresnel_check(nk, nk + 3);
}

void
mb_ior_put(const struct mb_ior_field *f, void *rec, const float n[3], const float k[3])
{
	float nk[6];

	memcpy(nk, n, 3 * sizeof *n);
	memcpy(nk + 3, k, 3 * sizeof *k);
	if (f->ior) {
		mbs_put_f32(f->ior, rec, nk);
		return;
	}
	if (k[0] != 0 || k[1] != 0 || k[2] != 0 || n[0] != n[1] || n[1] != n[2])
		mb_die("a conductor's index in a stream of the old eta field");
	mbs_put_f32(f->eta, rec, nk);
}

void
mb_brdf_find_fields(struct mb_brdf_fields *f, const struct mbs_header *h, const char *src)
{
	f->ndf_res = (int)mbs_need_int(h, "NDF_RES", 1, MB_NDF_RES_MAX, src);
	f->rho_d = mbs_need_field(h, "rho_d", 3, src);
	f->c_s = mbs_need_field(h, "c_s", 3, src);
	mb_ior_find(&f->ior, h, src);
	f->ndf = mbs_need_field(h, "ndf", (size_t)f->ndf_res * f->ndf_res, src);
}

const char *
mb_brdf_get(struct mb_brdf *b, const struct mb_brdf_fields *f, const void *rec)
{
	float rho_d[3], c_s[3], nk[6];
	const char *bad;
	size_t n = (size_t)f->ndf_res * f->ndf_res;
	float *d;
	double mass;

	mbs_get_f32(f->rho_d, rec, rho_d);
	mbs_get_f32(f->c_s, rec, c_s);
	if ((bad = mb_ior_get(&f->ior, rec, 0, nk)))
		return bad;
	for (int c = 0; c < 3; c++) {
		if (!isfinite(rho_d[c]) || rho_d[c] < 0)
			return "rho_d is negative or not finite";
		if (!isfinite(c_s[c]) || c_s[c] < 0)
			return "c_s is negative or not finite";
	}
	if (b->ndf.res != f->ndf_res || !b->ndf.lev[0]) {
		mb_brdf_free(b);
		mb_brdf_init(b, f->ndf_res);
	}
	d = b->ndf.lev[0];
	mbs_get_f32(f->ndf, rec, d);
	for (size_t k = 0; k < n; k++)
		if (!isfinite(d[k]) || d[k] < 0)
			return "ndf has a negative or non-finite element";
	mass = mb_ndf_mass(&b->ndf, 0);
	if (!(fabs(mass - 1) <= 0.01))
		return "ndf is not normalised (projected area off by more than 1%)";
	mb_ndf_normalize(&b->ndf);
	memcpy(b->rho_d, rho_d, sizeof rho_d);
	memcpy(b->c_s, c_s, sizeof c_s);
	memcpy(b->ior, nk, sizeof b->ior);
	memcpy(b->kappa, nk + 3, sizeof b->kappa);
	mb_brdf_prepare(b);
	return NULL;
}

void
mb_brdf_put(const struct mb_brdf *b, const struct mb_brdf_fields *f, void *rec)
{
	if (b->ndf.res != f->ndf_res)
		mb_die("representative with %dx%d NDF in a stream of NDF_RES=%d", b->ndf.res,
			b->ndf.res, f->ndf_res);
	mbs_put_f32(f->rho_d, rec, b->rho_d);
	mbs_put_f32(f->c_s, rec, b->c_s);
	mb_ior_put(&f->ior, rec, b->ior, b->kappa);
	mbs_put_f32(f->ndf, rec, b->ndf.lev[0]);
}
