/*
 * device.c - fuzz target: a device calibration file (formats/mbdevice.5)
 * through mb_device_load, as mb-probe and mb-grab read one.
 */
#include "fuzz.h"
#include "probe/mb-device.h"

static void
load(const char *path)
{
	struct mb_device d;
	mb_device_load(path, &d);
}

FUZZ_FILE_TARGET("device.mbdevice", load)
