/* atomic.c - files that appear whole or not at all: written under a
 * temporary name beside the final one, renamed into place once complete. */
#include <stdio.h>
#include <stdlib.h>

#include "core/mb-core.h"

FILE *
mb_atomic_open(const char *path, char **tmp)
{
	*tmp = mb_tmpfile_name(path);
	FILE *fp = fopen(*tmp, "w");
	if (!fp)
		mb_die("%s:", path);
	return fp;
}

void
mb_tmpfile_commit(char *tmp, const char *path)
{
	if (rename(tmp, path))
		mb_die("%s: cannot rename into place:", path);
	mb_tmpfile_release(tmp);
	free(tmp);
}

void
mb_atomic_commit(FILE *fp, char *tmp, const char *path)
{
	if (fflush(fp) || ferror(fp) || fclose(fp))
		mb_die("%s: write error:", path);
	mb_tmpfile_commit(tmp, path);
}
