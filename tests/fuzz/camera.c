/*
 * camera.c - fuzz target: a camera calibration file (formats/mbcamera.5)
 * through mb_camera_load, as mb-keys, mb-probe and mb-refl read one.
 */
#include "fuzz.h"
#include "photo/mb-camera.h"

static void
load(const char *path)
{
	struct mb_camera c;
	mb_camera_load(path, &c);
}

FUZZ_FILE_TARGET("camera.mbcamera", load)
