/*
 * photo-list.c - the key photos a tool is given (mb-rectify.h): from a list
 * file or the command line, one rule for mb-keys and mb-probe, which read
 * the same photos.
 */
#include <stdlib.h>

#include "core/mb-core.h"
#include "photo/mb-rectify.h"

char **
mb_photo_list(const char *list, int nargs, char **args, int *n)
{
	if (list)
		return mb_read_list(list, n, "photos");
	if (nargs == 0)
		mb_usage_error("no photos");
	*n = nargs;
	return args;
}

void
mb_photo_list_free(const char *list, char **photos, int n)
{
	if (!list)
		return;
	for (int j = 0; j < n; j++)
		free(photos[j]);
	free(photos);
}
