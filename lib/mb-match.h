/*
 * mb-match.h - the matching vector table (mbmatch(5)) as the searches and
 * the weights hold it: one row-major float array of M x DIM.
 */
#ifndef MB_MATCH_H
#define MB_MATCH_H

#include "mbs.h"

/*
 * Reads every record of path's "match" field into one M x DIM float array
 * (freed with free()), checking that each element is finite ("path: record 12:
 * match has a NaN or infinite element").  The records themselves are not kept:
 * the returned table has the header and name (for nesting histories) and n = M,
 * but no data.  Dies on an empty table.
 */
float *mb_match_load(const char *path, struct mbs_table **table, int *dim);

#endif
