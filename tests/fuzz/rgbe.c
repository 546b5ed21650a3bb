/*
 * rgbe.c - fuzz target: an image through mb_image_load (Radiance RGBE: flat and run-length scanlines, EXPOSURE);
 * fuzz_image leaves inputs of another format to that format's target.
 */
#include "fuzz.h"
#include "image/mb-image.h"

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	fuzz_image(data, size, "image.hdr", MB_IMG_RGBE);
	return 0;
}
