/*
 * mb-match.h - the matching vector table (mbmatch(5)) as the searches and
 * the weights hold it: M rows of DIM floats.
 */
#ifndef MB_MATCH_H
#define MB_MATCH_H

#include <stddef.h>

#include "mbs.h"

/*
 * Row i of the table is v + i * stride.  When path is a regular file that
 * declares its COUNT and holds it, with f32 vectors at 4-byte aligned places
 * on a little-endian host, the rows are the file's own bytes, mapped
 * read-only: no copy, and tools that read one table at once (mb-knn and
 * mb-lle in a pipeline) share the page cache instead of holding a copy each.
 * Otherwise (a pipe, another element type) they are copied into one M x DIM
 * array.  Either way every element is checked finite ("path: record 12:
 * match has a NaN or infinite element"); the table (header and name, for
 * nesting histories; n = M, no data) is kept in `table`.  Dies on an empty
 * table.  The file must not be truncated while it is open.
 */
struct mb_match {
	const float *v;
	size_t stride;              /* floats from one row to the next, >= dim */
	size_t n;                   /* rows, M */
	int dim;
	int mapped;                 /* 1: the file's bytes, 0: a copy */
	struct mbs_table *table;
	void *map;                  /* private: the mapping, or the copy */
	size_t map_len;
};
void mb_match_open(struct mb_match *m, const char *path);
void mb_match_close(struct mb_match *m);

#endif
