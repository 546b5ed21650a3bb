/*
 * tiff.c - fuzz target: an image through mb_image_load, the loader every
 * tool calls (TIFF: strips and tiles, 8/16-bit and float, contiguous and separate planes).  Inputs whose first bytes make another format are left
 * to that format's target.
 */
#include "fuzz.h"
#include "image/mb-image.h"

static const char *path;

static void
load(void *arg)
{
	(void)arg;
	struct mb_image img;
	mb_image_load(path, &img);
	mb_image_free(&img);
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	path = fuzz_file(data, size, "image.tif");
	if (mb_image_format_of(path) == MB_IMG_TIFF)
		fuzz_try(load, NULL, path);
	return 0;
}
