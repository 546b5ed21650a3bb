/*
 * sample.c - the virtual sample the simulators look at: the truth of every
 * texel, made from a procedural material (mb-synth) or read back from a
 * truth.mbs (its photo and probe modes).  Either way the texels are exactly
 * what truth.mbs holds, so that what a simulator renders is the truth that
 * the reconstruction is measured against.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-truth.h"
#include "sim/mb-sim.h"

void
mb_sim_sample_make(struct mb_sim_sample *s, const struct mb_sim_material *m,
	struct mb_truth_lib *lib, uint64_t seed, int width, int height)
{
	struct mbs_header h;
	struct mb_truth_fields f;
	unsigned char *rec;
	double scale = 1.0 / (width > height ? width : height);

	/* round every texel through its record, so that what the keys see is
	 * exactly what truth.mbs holds */
	mbs_header_init(&h);
	mb_truth_add_kind_fields(&h);
	mb_truth_find_fields(&f, &h, "truth");
	f.nmeasured = mb_truth_lib_count(lib);
	rec = mb_calloc(1, h.record_size);
	s->width = width;
	s->height = height;
	s->kinds = 0;
	s->lib = lib;
	s->texel = mb_mallocarray((size_t)width * height, sizeof *s->texel);
	for (int y = 0; y < height; y++)
		for (int x = 0; x < width; x++) {
			struct mb_truth t;
			const char *err;
			memset(&t, 0, sizeof t);
			m->fn(seed, (x + 0.5) * scale, (y + 0.5) * scale, &t);
			mb_truth_put(&t, &f, rec);
			if ((err = mb_truth_get(&s->texel[(size_t)y * width + x], &f, rec)))
				mb_die("material %s: texel %d,%d: %s", m->name, x, y, err);
			s->kinds |= t.kind != MB_TRUTH_MICROFACET;
		}
	free(rec);
	mbs_header_free(&h);
}

int
mb_sim_sample_load(struct mb_sim_sample *s, const char *path, struct mbs_header *hdr)
{
	struct mbs_reader *rd = mbs_open(path);
	struct mb_truth_fields f;
	const void *rec;
	size_t k = 0, ntex;
	int res;

	if (rd->hdr.width <= 0 || rd->hdr.height <= 0)
		mb_die("%s: not a spatial stream", path);
	mb_truth_find_fields(&f, &rd->hdr, path);
	res = mb_truth_res(&rd->hdr, path);
	s->width = (int)rd->hdr.width;
	s->height = (int)rd->hdr.height;
	ntex = (size_t)s->width * s->height;
	s->texel = mb_mallocarray(ntex, sizeof *s->texel);
	s->kinds = 0;
	while ((rec = mbs_read(rd))) {
		const char *err;
		if (k >= ntex)
			mbs_die_record(rd, "more records than WIDTH x HEIGHT");
		if ((err = mb_truth_get(&s->texel[k], &f, rec)))
			mbs_die_record(rd, "%s", err);
		s->kinds |= s->texel[k].kind != MB_TRUTH_MICROFACET;
		k++;
	}
	if (k != ntex)
		mb_die("%s: %zu records, expected %d x %d", path, k, s->width, s->height);
	s->lib = f.nmeasured ? mb_truth_lib_open(&rd->hdr, path) : NULL;
	mbs_header_init(hdr);
	mbs_header_copy(hdr, &rd->hdr);
	mbs_close(rd);
	return res;
}

void
mb_sim_sample_free(struct mb_sim_sample *s)
{
	free(s->texel);
	mb_truth_lib_free(s->lib);
	s->texel = NULL;
	s->lib = NULL;
}
