/*
 * camera.c - fuzz target: a camera calibration file (formats/mbcamera.5)
 * through mb_camera_load, as mb-keys, mb-probe and mb-refl read one.
 */
#include "fuzz.h"
#include "photo/mb-camera.h"

static const char *path;

static void
load(void *arg)
{
	(void)arg;
	struct mb_camera c;
	mb_camera_load(path, &c);
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	path = fuzz_file(data, size, "camera.mbcamera");
	fuzz_try(load, NULL, path);
	return 0;
}
