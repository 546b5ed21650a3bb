/*
 * write.c - the one loop by which the simulators write a whole stream of
 * records they hold (truth, representatives, lights, keys): each record
 * filled in turn by its writer's callback, so that no stream repeats the
 * open, write, finish sequence.
 */
#include <stdlib.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "sim/mb-sim.h"

void
mb_sim_write_records(const char *path, const struct mbs_header *h, mb_sim_fill_fn *fill, void *ctx)
{
	unsigned char *rec = mb_calloc(1, h->record_size);
	struct mbs_writer *w = mbs_create(path, h);
	for (size_t k = 0; k < (size_t)h->count; k++) {
		fill(ctx, k, rec);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
}
