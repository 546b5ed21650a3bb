/*
 * keys.c - writing a key stream (formats/mbkeys.5, mb-rectify.h): one
 * record of N RGB key values a texel.  One writer for the keys rectified
 * from photos and those a simulator makes, so that their layout cannot
 * drift apart.
 */
#include <stdlib.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "photo/mb-rectify.h"

void
mb_keys_write(const char *path, struct mbs_header *h, long width, long height, size_t n3,
	const float *keys)
{
	size_t nt = (size_t)width * (size_t)height;
	h->width = width;
	h->height = height;
	h->count = (int64_t)nt;
	int fk = mbs_add_field(h, "key", MBS_F32, n3);
	const struct mbs_field *f = &h->fields[fk];
	unsigned char *rec = mb_calloc(1, h->record_size);
	struct mbs_writer *w = mbs_create(path, h);
	for (size_t t = 0; t < nt; t++) {
		mbs_put_f32(f, rec, keys + t * n3);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
}
