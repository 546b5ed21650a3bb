/*
 * svbrdf.c - reading a reconstructed SVBRDF: the representative table, a
 * texel's representative slots and their checks, and the per-texel mix of
 * per-representative quantities (eq. 5 applied to anything linear in b).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "boot/mb-svbrdf.h"

void
mb_reps_load(struct mb_reps *r, const char *path)
{
	r->table = mbs_load_table(path);
	mb_brdf_find_fields(&r->f, &r->table->hdr, r->table->name);
	r->n = r->table->n;
	if (r->n == 0)
		mb_die("%s: no representatives", r->table->name);
}

void
mb_reps_free(struct mb_reps *r)
{
	mbs_free_table(r->table);
	memset(r, 0, sizeof *r);
}

void
mb_reps_get(const struct mb_reps *r, size_t i, struct mb_brdf *b)
{
	const char *msg;

	if (i >= r->n)
		mb_die("%s: no representative %zu (the table has %zu)", r->table->name, i, r->n);
	msg = mb_brdf_get(b, &r->f, mbs_table_record(r->table, i));
	if (msg)
		mb_die("%s: record %zu: %s", r->table->name, i + 1, msg);
}

int
mb_slot_fields(const struct mbs_header *h, const char *index, const char *what, const char *src,
	const struct mbs_field **fi, const struct mbs_field **fw)
{
	if (!h->width || !h->height)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", src);
	*fi = mbs_need_field(h, index, 0, src);
	*fw = mbs_need_field(h, "w", (*fi)->count, src);
	if ((*fi)->count > 1024)
		mb_die("%s: %zu %s a texel; at most 1024", src, (*fi)->count, what);
	return (int)(*fi)->count;
}

void
mb_svbrdf_find_fields(struct mb_svbrdf_fields *f, const struct mbs_header *h, const char *src)
{
	f->k = mb_slot_fields(h, "rep", "representative slots", src, &f->rep, &f->w);
	f->free_sum = mb_weights_free_sum(h);
	f->frame = mbs_find_field(h, "frame") >= 0
		? mbs_need_field(h, "frame", 9 * (size_t)f->k, src)
		: NULL;
	f->normal = mbs_find_field(h, "normal") >= 0 ? mbs_need_field(h, "normal", 3, src) : NULL;
	f->tangent = mbs_find_field(h, "tangent") >= 0 ? mbs_need_field(h, "tangent", 3, src)
						       : NULL;
}

const char *
mb_frame_check(const double R[9])
{
	for (int e = 0; e < 9; e++)
		if (!isfinite(R[e]))
			return "frame is not finite";
	for (int a = 0; a < 3; a++)
		for (int b = 0; b < 3; b++) {
			double d = 0;
			for (int r = 0; r < 3; r++)
				d += R[3 * r + a] * R[3 * r + b];
			if (!(fabs(d - (a == b)) <= 1e-4))
				return "frame is not a rotation (R^T R != I)";
		}
	double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
		R[2] * (R[3] * R[7] - R[4] * R[6]);
	if (!(det > 0))
		return "frame is a reflection (det R < 0)";
	return NULL;
}

const char *
mb_svbrdf_frames(const struct mb_svbrdf_fields *f, const void *rec, double *frames)
{
	static const double id[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	const char *msg;

	if (!f->frame) {
		for (int s = 0; s < f->k; s++)
			memcpy(frames + 9 * s, id, sizeof id);
		return NULL;
	}
	mbs_get_f64(f->frame, rec, frames);
	for (int s = 0; s < f->k; s++)
		if ((msg = mb_frame_check(frames + 9 * s)))
			return msg;
	return NULL;
}

int
mb_weights_free_sum(const struct mbs_header *h)
{
	const char *m = mbs_get(h, "LLE");
	return m && (strcmp(m, "nnls") == 0 || strcmp(m, "nonneg") == 0 || strcmp(m, "soft") == 0);
}

const char *
mb_weights_check(int k, const int *idx, const float *w, size_t n, int free_sum)
{
	double sum = 0;

	for (int s = 0; s < k; s++) {
		if (!isfinite(w[s]))
			return "weight is not finite";
		if (idx[s] < -1 || (idx[s] >= 0 && (size_t)idx[s] >= n))
			return "index points past the table";
		if (idx[s] == -1 && w[s] != 0)
			return "non-zero weight on an empty slot (-1)";
		if (free_sum && w[s] < 0)
			return "negative weight";
		sum += w[s];
	}
	if (!free_sum && !(fabs(sum - 1) <= MB_SVBRDF_WSUM_TOL))
		return "weights do not sum to 1";
	return NULL;
}

const char *
mb_svbrdf_get(const struct mb_svbrdf_fields *f, const void *rec, size_t n, int *rep, float *w)
{
	int64_t idx[1024];

	mbs_get_i64(f->rep, rec, idx);
	for (int s = 0; s < f->k; s++)
		rep[s] = idx[s] < -2 ? -2 : idx[s] > (int64_t)1 << 30 ? 1 << 30 : (int)idx[s];
	mbs_get_f32(f->w, rec, w);
	return mb_weights_check(f->k, rep, w, n, f->free_sum);
}

/* Slot by slot over blocks of elements, each slot's block read once and in
 * order (the loop vectorises, as wide as the machine has: each lane is one
 * element's own multiply and add, so the clones give the same floats);
 * every element still sums its slots in slot order, in double, so the
 * values are those of the element-by-element sum. */
MB_CLONES __attribute__((optimize("vect-cost-model=dynamic"))) void
mb_svbrdf_mix(int k, const float *const *vec, const float *w, size_t dim, float *out)
{
	enum { BLOCK = 512 };
	double acc[BLOCK];
	for (size_t e0 = 0; e0 < dim; e0 += BLOCK) {
		size_t n = dim - e0 < BLOCK ? dim - e0 : BLOCK;
		for (size_t e = 0; e < n; e++)
			acc[e] = 0;
		for (int q = 0; q < k; q++) {
			if (!vec[q])
				continue;
			const float *v = vec[q] + e0;
			double wq = w[q];
			for (size_t e = 0; e < n; e++)
				acc[e] += wq * v[e];
		}
		for (size_t e = 0; e < n; e++)
			out[e0 + e] = (float)acc[e];
	}
}
