/* overlap.c - a stream worked through in blocks, each block computed on
 * another thread while the main thread writes the block before it and reads
 * the one after: the threads never wait for the disk or the pipe, and the
 * reads and writes stay in stream order on one thread.  Two slots are enough
 * because the block before is written before the one after is read into its
 * slot. */
#include <pthread.h>

#include "core/mb-core.h"

struct compute_arg {
	const struct mb_overlap *o;
	int slot;
};

static void *
compute_main(void *arg)
{
	const struct compute_arg *a = arg;
	a->o->compute(a->o->ctx, a->slot);
	return NULL;
}

void
mb_overlap_run(const struct mb_overlap *o)
{
	int cur = 0, written = 1; /* the other slot holds nothing to write */
	size_t n = o->read(o->ctx, cur);
	while (n) {
		struct compute_arg a = { o, cur };
		pthread_t tid;
		if (pthread_create(&tid, NULL, compute_main, &a) != 0)
			mb_die("cannot start a thread");
		if (!written)
			o->write(o->ctx, !cur);
		n = o->read(o->ctx, !cur);
		pthread_join(tid, NULL);
		written = 0;
		cur = !cur;
	}
	if (!written)
		o->write(o->ctx, !cur);
}
