/* match.c - loading the matching vector table straight into floats. */
#include <stdlib.h>
#include <string.h>

#include "mb.h"
#include "mb-match.h"

float *mb_match_load(const char *path, struct mbs_table **table, int *dim)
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
