/*
 * mb-probe.h - the public header of lib/probe: it includes each of the
 * layer's headers.
 *
 * Layer probe (lib/probe), above brdf: phase 1 of a capture (paper sec. 4.1),
 * the hand-held condenser probe.  device.c is its optics, LEDs, hole and
 * calibration file (mb-device.h); v4l2.c and led.c are its camera and LED
 * controller (mb-capture.h); hdr.c merges exposure brackets, of the probe's
 * frames and of phase 2's photographs alike (mb-hdr.h); demosaic.c turns a
 * colour probe's Bayer mosaic into RGB (mb-demosaic.h); ndffit.c turns a
 * point's slices into a representative (mb-ndffit.h).  What the probe would
 * see of a virtual material is not here but in lib/sim.
 */
#ifndef MB_PROBE_H
#define MB_PROBE_H

#include "probe/mb-device.h"
#include "probe/mb-capture.h"
#include "probe/mb-hdr.h"
#include "probe/mb-ndffit.h"
#include "probe/mb-demosaic.h"

#endif
