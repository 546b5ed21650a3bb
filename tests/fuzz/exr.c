/*
 * exr.c - fuzz target: an image through mb_image_load (OpenEXR: scanline and tiled, half, float and uint channels);
 * fuzz_image leaves inputs of another format to that format's target.
 */
#include "fuzz.h"
#include "image/mb-image.h"

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	fuzz_image(data, size, "image.exr", MB_IMG_EXR);
	return 0;
}
