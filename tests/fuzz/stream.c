/*
 * stream.c - fuzz target: an mb stream (formats/mbs.5), header and records,
 * read the three ways the tools read one: record by record over every
 * stream of the input (mb-cat, mb-info), in chunks (mb-export, mb-maps), and
 * as a table (mb-knn's representatives, mb-loo).  Every field of every
 * record goes through the typed accessors.
 */
#include <stdlib.h>

#include "core/mb-core.h"
#include "fuzz.h"
#include "stream/mbs.h"

static const char *path;

static void
touch_fields(const struct mbs_header *h, const unsigned char *rec)
{
	for (size_t f = 0; f < h->nfields; f++) {
		const struct mbs_field *fd = &h->fields[f];
		double v[4];
		int64_t iv[4];
		if (fd->count <= 4) {
			mbs_get_f64(fd, rec, v);
			mbs_get_i64(fd, rec, iv);
		}
		(void)mbs_nonfinite(fd, rec);
	}
}

static void
by_record(void *arg)
{
	(void)arg;
	struct mbs_reader *r = mbs_open(path);
	do {
		const void *rec;
		const struct mbs_header *h = mbs_reader_header(r);
		(void)mbs_get(h, "WIDTH");
		while ((rec = mbs_read(r)))
			touch_fields(h, rec);
	} while (mbs_next_stream(r));
	mbs_close(r);
}

static void
by_chunk(void *arg)
{
	(void)arg;
	struct mbs_reader *r = mbs_open(path);
	const struct mbs_header *h = mbs_reader_header(r);
	size_t rs = h->record_size, max = rs > (1 << 16) ? 1 : 4, n;
	/* the library's allocator, so that a death releases it (fuzz.c) */
	unsigned char *buf = mb_mallocarray(max, rs ? rs : 1);
	while ((n = mbs_read_chunk(r, buf, max)))
		for (size_t i = 0; i < n; i++)
			touch_fields(h, buf + i * rs);
	free(buf);
	mbs_close(r);
}

static void
as_table(void *arg)
{
	(void)arg;
	struct mbs_table *t = mbs_load_table(path);
	for (size_t i = 0; i < t->n; i++)
		touch_fields(&t->hdr, mbs_table_record(t, i));
	mbs_free_table(t);
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	path = fuzz_file(data, size, "stream.mbs");
	fuzz_try(by_record, NULL, path);
	fuzz_try(by_chunk, NULL, path);
	fuzz_try(as_table, NULL, path);
	return 0;
}
