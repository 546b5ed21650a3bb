/*
 * tiff.c - fuzz target: an image through mb_image_load (TIFF: strips and tiles, 8/16-bit and float, contiguous and separate planes);
 * fuzz_image leaves inputs of another format to that format's target.
 */
#include "fuzz.h"
#include "image/mb-image.h"

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	fuzz_image(data, size, "image.tif", MB_IMG_TIFF);
	return 0;
}
