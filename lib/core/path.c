/*
 * path.c - file names made from a folder and a name: the tools that write or
 * read a folder of outputs (mb-synth's modes, mb-maps, the test drivers) all
 * spell "dir/name" the same way, and make their folder the same way; and
 * files opened or death, the one message every reader and writer gives.
 */
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "core/mb-core.h"

char *
mb_path_join(const char *dir, const char *name)
{
	size_t n = strlen(dir) + strlen(name) + 2;
	char *p = mb_malloc(n);
	snprintf(p, n, "%s/%s", dir, name);
	return p;
}

void
mb_path_mkdir(const char *dir)
{
	if (mkdir(dir, 0777) != 0) {
		struct stat st;
		if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
			mb_die("%s:", dir);
	}
}

FILE *
mb_fopen(const char *path, const char *mode, const char *name)
{
	FILE *fp = fopen(path, mode);
	if (!fp)
		mb_die("%s:", name ? name : path);
	return fp;
}
