/*
 * mb.h - the public header of libmb, the library every mb tool links: it
 * includes every public header of the library's layers, lowest first.  A
 * tool may include this one header or only the layers it uses; the library's
 * own files include only their layer and the layers below it
 * (tests/layers.test).
 *
 *   core    errors, memory, checked numbers, random numbers, lists, threads,
 *           the progress line
 *   stream  the mb stream format (formats/mbs.5): headers, readers, writers
 *   image   OpenEXR, TIFF and Radiance RGBE images
 *   la      dense algebra over LAPACKE and OpenBLAS, non-negative least squares
 *   brdf    the microfacet model with a tabulated NDF, the Shirley-Chiu map,
 *           BRDF vectors and their tables, ground-truth records
 *   probe   phase 1: the condenser probe's optics and calibration, V4L2, the
 *           LED controller, HDR merging, the NDF fit
 *   photo   phase 2: the key camera, its pose, the sample's homography
 *   boot    the bootstrap: key matrix and SVD, projections, matching tables,
 *           neighbour search, local weights, the reconstructed SVBRDF
 *   export  a per-texel analytic fit as glTF, MaterialX and PNG maps
 *
 * The virtual devices and materials (lib/sim, sim/mb-sim.h) are another
 * archive, linked only by mb-synth and the tests, and are not included here.
 */
#ifndef MB_H
#define MB_H

#include "core/mb-core.h"
#include "core/mb-progress.h"
#include "core/mb-vec3.h"
#include "stream/mbs.h"
#include "image/mb-image.h"
#include "la/mb-la.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-vector-table.h"
#include "brdf/mb-truth.h"
#include "probe/mb-probe.h"
#include "photo/mb-photo.h"
#include "boot/mb-boot.h"
#include "export/mb-export.h"

#endif
