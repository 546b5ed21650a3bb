/*
 * knn-streams.c - the loop of the tools that answer texel streams on stdin
 * with one table (mb-knn, mb-lle): the streams are independent, and each is
 * written whole before the next header is read, so a pipe of several streams
 * flows through without holding any.
 */
#include "boot/mb-knn.h"
#include "core/mb-core.h"
#include "stream/mbs.h"

void
mb_knn_each_stream(void (*fn)(struct mbs_reader *r, void *ctx), void *ctx)
{
	struct mbs_reader *r = mbs_open("-");
	do
		fn(r, ctx);
	while (mbs_next_stream(r));
	mb_close_stdout();
	mbs_close(r);
}
