/*
 * photolist.c - fuzz target: a list of photos (mb-keys -l, mb-probe -l)
 * through mb_photo_list, the one reader of list files.
 */
#include "fuzz.h"
#include "photo/mb-rectify.h"

static void
load(const char *path)
{
	int n;
	char **photos = mb_photo_list(path, 0, NULL, &n);
	mb_photo_list_free(path, photos, n);
}

FUZZ_FILE_TARGET("photos.list", load)
