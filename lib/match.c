/* match.c - the matching vector table, mapped where the file allows, else
 * copied straight into floats. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mb.h"
#include "mb-match.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
#define HOST_LE 0
#else
#define HOST_LE 1
#endif

/* The mapping of the records of r's first stream when its floats can be
 * used in place, else NULL. */
static const unsigned char *map_records(struct mbs_reader *r, const struct mbs_field *f,
	struct mb_match *m, size_t *rows)
{
	int64_t present = mbs_count_present(r);
	size_t rs = r->hdr.record_size;
	off_t at = ftello(r->fp);
	if (!HOST_LE || f->type != MBS_F32 || present <= 0 || at < 0 || rs % 4 ||
		((size_t)at + f->offset) % 4)
		return NULL;
	/* from the page holding the first record to the end of the last */
	size_t page = (size_t)sysconf(_SC_PAGESIZE), start = (size_t)at / page * page;
	size_t len = (size_t)at - start + (size_t)present * rs;
	void *p = mmap(NULL, len, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fileno(r->fp), (off_t)start);
	if (p == MAP_FAILED)
		return NULL;
	m->map = p;
	m->map_len = len;
	m->mapped = 1;
	*rows = (size_t)present;
	return (const unsigned char *)p + ((size_t)at - start);
}

void mb_match_open(struct mb_match *m, const char *path)
{
	struct mbs_reader *r = mbs_open(path);
	const struct mbs_field *f = mbs_need_field(&r->hdr, "match", 0, r->name);
	size_t d = f->count, n = 0;
	const unsigned char *recs;

	memset(m, 0, sizeof *m);
	m->dim = (int)d;
	if ((recs = map_records(r, f, m, &n))) {
		size_t rs = r->hdr.record_size;
		for (size_t i = 0; i < n; i++)
			if (mbs_nonfinite(f, recs + i * rs)) {
				r->index = (int64_t)i + 1;
				mbs_die_record(r, "match has a NaN or infinite element");
			}
		m->v = (const float *)(const void *)(recs + f->offset);
		m->stride = rs / sizeof(float);
	} else {
		/* one pass, one copy: a table of 864k references is 2 GB of floats */
		int64_t present = mbs_count_present(r);
		size_t cap = 0;
		float *v = NULL;
		const void *rec;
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
		m->map = v;
		m->v = v;
		m->stride = d;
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
	m->table = t;
	m->n = n;
}

void mb_match_close(struct mb_match *m)
{
	if (m->mapped)
		munmap(m->map, m->map_len);
	else
		free(m->map);
	mbs_free_table(m->table);
	memset(m, 0, sizeof *m);
}
