/*
 * resid.c - the key residual of a reconstructed texel and the probe-fit
 * residual of its representatives.  See mb-resid.h and mb-resid(1).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "boot/mb-proj.h"
#include "boot/mb-resid.h"

/* a key of the matching table that copies the svd's must equal it */
static void
same_key(const struct mbs_table *match, const char *key, long long want)
{
	if (!mbs_get(&match->hdr, key))
		return;
	long long v = mbs_need_int(&match->hdr, key, 0, 1LL << 40, match->name);
	if (v != want)
		mb_die("%s: %s=%lld, but the svd has %s=%lld", match->name, key, v, key, want);
}

void
mb_resid_table_load(
	struct mb_resid_table *t, const struct mbs_table *match, const struct mb_proj *p)
{
	static const char *const rank_key[3] = { "RANK_R", "RANK_G", "RANK_B" };
	const struct mbs_header *h = &match->hdr;
	const char *src = match->name;
	const struct mbs_field *mf = mbs_need_field(h, "match", 0, src);

	memset(t, 0, sizeof *t);
	same_key(match, "N", p->n);
	for (int c = 0; c < 3; c++)
		same_key(match, rank_key[c], p->rank[c]);
	if (mf->count != (size_t)p->dim)
		mb_die("%s: matching vectors of %zu elements, but the svd has DIM=%d", src,
			mf->count, p->dim);
	if (match->n == 0)
		mb_die("%s: no matching vectors", src);
	t->n = match->n;
	t->dim = mf->count;
	t->vec = mb_mallocarray(t->n, t->dim * sizeof *t->vec);
	t->sigma2 = mb_mallocarray(t->dim, sizeof *t->sigma2);
	for (int c = 0; c < 3; c++)
		for (int q = 0; q < p->rank[c]; q++)
			t->sigma2[p->off[c] + q] = p->sigma[c][q] * p->sigma[c][q];

	int fi = mbs_find_field(h, "residual");
	const struct mbs_field *ff = fi >= 0 ? mbs_need_field(h, "residual", 1, src) : NULL;
	int ri = mbs_find_field(h, "rep");
	const struct mbs_field *rf = ri >= 0 ? mbs_need_field(h, "rep", 1, src) : NULL;
	t->plain = mbs_find_field(h, "frame") < 0;
	if (ff)
		t->fit = mb_mallocarray(t->n, sizeof *t->fit);
	for (size_t i = 0; i < t->n; i++) {
		const void *rec = mbs_table_record(match, i);
		if (mbs_nonfinite(mf, rec))
			mb_die("%s: record %zu: NaN or infinity in a matching vector", src, i + 1);
		mbs_get_f32(mf, rec, t->vec + i * t->dim);
		if (ff) {
			mbs_get_f64(ff, rec, t->fit + i);
			if (!(t->fit[i] >= 0) || !isfinite(t->fit[i]))
				mb_die("%s: record %zu: residual is not a finite number >= 0", src,
					i + 1);
		}
		if (rf) {
			int64_t r;
			mbs_get_i64(rf, rec, &r);
			if (r != (int64_t)i)
				t->plain = 0;
		}
	}
}

void
mb_resid_table_free(struct mb_resid_table *t)
{
	free(t->vec);
	free(t->fit);
	free(t->sigma2);
	memset(t, 0, sizeof *t);
}

void
mb_resid_texel(const struct mb_resid_table *t, int k, const int *slot, const float *w,
	const float *ukey, double *work, struct mb_resid *out)
{
	size_t dim = t->dim;
	double kn = 0, kd = 0, sn = 0, sd = 0, fn = 0, fd = 0, *re = work;

	/* u^ = sum_s w_s m_s, slot by slot: each element sums in slot order */
	memset(re, 0, dim * sizeof *re);
	for (int s = 0; s < k; s++) {
		if (slot[s] < 0 || w[s] == 0)
			continue;
		const float *m = t->vec + (size_t)slot[s] * dim;
		double ws = w[s];
		for (size_t e = 0; e < dim; e++)
			re[e] += ws * m[e];
		if (t->fit) {
			fn += fabs(ws) * t->fit[slot[s]];
			fd += fabs(ws);
		}
	}
	for (size_t e = 0; e < dim; e++) {
		double u = ukey[e], d = u - re[e];
		re[e] = d * d;
		sn += d * d, sd += u * u;
		kn += t->sigma2[e] * d * d, kd += t->sigma2[e] * u * u;
	}
	for (size_t e = 0; e < dim; e++)
		re[e] = sd > 0 ? re[e] / sd : 0;
	out->key = kd > 0 ? kn / kd : NAN;
	out->slice = sd > 0 ? sn / sd : NAN;
	out->fit = fd > 0 ? fn / fd : NAN;
}

void
mb_resid_noise_fit(
	const struct mb_resid_table *t, const double *mean_sq, struct mb_resid_noise *out)
{
	/* weighted least squares of m = S + nu x, x = 1/sigma^2, weight 1/m^2 */
	double a11 = 0, a12 = 0, a22 = 0, b1 = 0, b2 = 0, sx = 0;
	for (size_t e = 0; e < t->dim; e++) {
		double x = 1 / t->sigma2[e], m = mean_sq[e];
		sx += x;
		if (!(m > 0))
			continue;
		double r = 1 / (m * m);
		a11 += r, a12 += r * x, a22 += r * x * x, b1 += r * m, b2 += r * x * m;
	}
	double det = a11 * a22 - a12 * a12, S = 0, nu = 0;
	if (a11 > 0) {
		if (det > 1e-12 * a11 * a22) {
			S = (b1 * a22 - b2 * a12) / det;
			nu = (a11 * b2 - a12 * b1) / det;
		}
		if (!(det > 1e-12 * a11 * a22) || nu < 0)
			nu = 0, S = b1 / a11;
		else if (S < 0)
			S = 0, nu = b2 / a22;
	}
	double total = (double)t->dim * S + nu * sx;
	*out = (struct mb_resid_noise){ S, nu, total > 0 ? nu * sx / total : 0 };
}

double
mb_resid_estimate(const struct mb_resid *r, int use_key)
{
	double base = use_key ? r->key : r->slice;
	return isnan(r->fit) ? base : base + r->fit;
}
