/* match.c - loading the matching vector table straight into floats. */
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "boot/mb-match.h"

float *
mb_match_load(const char *path, struct mbs_table **table, int *dim)
{
	struct mbs_reader *r = mbs_open(path);
	const struct mbs_field *f = mbs_need_field(&r->hdr, "match", 0, r->name);
	size_t d = f->count, n = 0, cap = 0;
	int64_t present = mbs_count_present(r);
	float *v = NULL;
	const void *rec;

	/* one pass, one copy: a table of 864k references is 2 GB of floats */
	if (present > 0) {
		cap = (size_t)present;
		v = mb_bigarray(cap, d * sizeof *v);
	}
	while ((rec = mbs_read(r))) {
		if (n == cap) {
			cap = cap ? 2 * cap : 1024;
			v = mb_reallocarray(v, cap, d * sizeof *v);
		}
		if (mbs_nonfinite(f, rec))
			mbs_die_record(r, "match has a NaN or infinite element");
		mbs_get_f32(f, rec, v + n++ * d);
	}
	if (n == 0)
		mb_die("%s: no matching vectors", r->name);
	struct mbs_table *t = mb_calloc(1, sizeof *t);
	t->name = r->name;
	r->name = NULL;
	t->hdr = r->hdr;
	t->n = n;
	mbs_header_init(&r->hdr);
	mbs_close(r);
	*table = t;
	*dim = (int)d;
	return v;
}

struct mbs_table *
mb_match_header(const char *path, int *dim)
{
	struct mbs_reader *r = mbs_open(path);
	const struct mbs_field *f = mbs_need_field(&r->hdr, "match", 0, r->name);
	if (r->hdr.count < 1)
		mb_die("%s: no COUNT of matching vectors in the header", r->name);
	struct mbs_table *t = mb_calloc(1, sizeof *t);
	t->name = r->name;
	r->name = NULL;
	*dim = (int)f->count;
	t->n = (size_t)r->hdr.count;
	t->hdr = r->hdr;
	mbs_header_init(&r->hdr);
	mbs_close(r);
	return t;
}

void
mb_match_items(struct mb_match_items *it, const struct mbs_table *mt, const struct mbs_table *rt)
{
	const struct mbs_field *repf = mbs_need_field(&mt->hdr, "rep", 1, mt->name);
	const struct mbs_field *matchf = mbs_need_field(&mt->hdr, "match", 0, mt->name);
	size_t n = mt->n, dim = matchf->count;
	if (mbs_get(&mt->hdr, "DIM")) {
		long long dimkey = mbs_need_int(&mt->hdr, "DIM", 1, MBS_MAX_ELEMS, mt->name);
		if ((size_t)dimkey != dim)
			mb_die("%s: DIM=%lld but field 'match' has %zu elements", mt->name, dimkey,
				dim);
	}
	int framef = mbs_find_field(&mt->hdr, "frame");
	const struct mbs_field *ff = framef >= 0 ? &mt->hdr.fields[framef] : NULL;
	if (ff && ff->count != 9)
		mb_die("%s: field 'frame' has %zu elements, expected 9", mt->name, ff->count);
	*it = (struct mb_match_items){ .n = n, .dim = dim };
	it->vec = mb_mallocarray(n, dim * sizeof *it->vec);
	it->rep = mb_mallocarray(n, sizeof *it->rep);
	if (ff)
		it->frames = mb_mallocarray(n, 9 * sizeof *it->frames);
	for (size_t i = 0; i < n; i++) {
		const void *rec = mbs_table_record(mt, i);
		int64_t r;
		mbs_get_i64(repf, rec, &r);
		if (r < 0 || (uint64_t)r >= rt->n)
			mb_die("%s: record %zu: rep %lld is not one of the %zu representatives of "
			       "%s",
				mt->name, i + 1, (long long)r, rt->n, rt->name);
		it->rep[i] = (size_t)r;
		if (mbs_nonfinite(matchf, rec) || (ff && mbs_nonfinite(ff, rec)))
			mb_die("%s: record %zu: NaN or infinity in a matching vector", mt->name,
				i + 1);
		mbs_get_f32(matchf, rec, it->vec + i * dim);
		if (ff)
			mbs_get_f64(ff, rec, it->frames + 9 * i);
	}
}

void
mb_match_items_free(struct mb_match_items *it)
{
	free(it->vec);
	free(it->rep);
	free(it->frames);
	*it = (struct mb_match_items){ 0 };
}
