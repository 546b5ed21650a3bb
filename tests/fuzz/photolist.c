/*
 * photolist.c - fuzz target: a list of photos (mb-keys -l, mb-probe -l)
 * through mb_photo_list, the one reader of list files.
 */
#include "fuzz.h"
#include "photo/mb-rectify.h"

static const char *path;

static void
load(void *arg)
{
	(void)arg;
	int n;
	char **photos = mb_photo_list(path, 0, NULL, &n);
	mb_photo_list_free(path, photos, n);
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	path = fuzz_file(data, size, "photos.list");
	fuzz_try(load, NULL, path);
	return 0;
}
