/*
 * mb-match.h - the matching vector table (mbmatch(5)) as the searches and
 * the weights hold it: one row-major float array of M x DIM.
 */
#ifndef MB_MATCH_H
#define MB_MATCH_H

#include "stream/mbs.h"

/*
 * Reads every record of path's "match" field into one M x DIM float array
 * (freed with free()), checking that each element is finite ("path: record 12:
 * match has a NaN or infinite element").  The records themselves are not kept:
 * the returned table has the header and name (for nesting histories) and n = M,
 * but no data.  Dies on an empty table.
 */
float *mb_match_load(const char *path, struct mbs_table **table, int *dim);
/* The same table's header alone (n from its COUNT, no data; dies without
 * one), for a tool that needs its size but not its vectors (mb-lle -g). */
struct mbs_table *mb_match_header(const char *path, int *dim);

/*
 * The items of a matching table as the tools that measure representatives
 * need them (mb-tau, mb-loo): item i is table record i, its vector, the
 * representative its rep field names in reps and, for an enlarged table
 * (a 9-element frame field), its frame (frames NULL otherwise).  Checks
 * that DIM, when present, is the vector's length, and dies naming the
 * record on a rep outside reps or a NaN or infinity.
 */
struct mb_match_items {
	size_t n, dim;
	float *vec;     /* n x dim */
	size_t *rep;    /* n */
	double *frames; /* 9 n, or NULL */
};
void mb_match_items(
	struct mb_match_items *it, const struct mbs_table *match, const struct mbs_table *reps);
void mb_match_items_free(struct mb_match_items *it);

#endif
