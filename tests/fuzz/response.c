/*
 * response.c - fuzz target: a camera response curve (formats/mbhdr.5,
 * RESPONSE FILE) through mb_response_load, as mb-hdr -r reads one, then
 * into a merger, which turns the curve into per-value tables.
 */
#include "fuzz.h"
#include "probe/mb-hdr.h"

static void
load(const char *path)
{
	struct mb_response r;
	struct mb_merger m;
	mb_response_load(path, &r);
	mb_merger_init(&m, &r, r.channels > 1 ? r.channels : 3, 0.02, 0.95);
	mb_merger_free(&m);
}

FUZZ_FILE_TARGET("response.mbhdr", load)
