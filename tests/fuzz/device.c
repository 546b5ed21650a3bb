/*
 * device.c - fuzz target: a device calibration file (formats/mbdevice.5)
 * through mb_device_load, as mb-probe and mb-grab read one.
 */
#include "fuzz.h"
#include "probe/mb-device.h"

static const char *path;

static void
load(void *arg)
{
	(void)arg;
	struct mb_device d;
	mb_device_load(path, &d);
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	path = fuzz_file(data, size, "device.mbdevice");
	fuzz_try(load, NULL, path);
	return 0;
}
