/*
 * mb.h - the public header of libmb, the library every mb tool links.
 *
 * One include for the tools; each concern keeps its declarations in its own
 * header beside this one, and its code in small files of the same stem.
 */
#ifndef MB_H
#define MB_H

#include "mb-util.h"   /* errors, checked numbers, memory, RNG */
#include "mb-progress.h" /* a progress line on a terminal */
#include "mbs.h"       /* the mb stream format: headers, readers, writers */
#include "mb-image.h"  /* OpenEXR, TIFF and Radiance RGBE images */
#include "mb-la.h"     /* thin layer over LAPACKE and OpenBLAS */
#include "mb-brdf.h"   /* microfacet BRDF model with tabulated NDF */
#include "mb-proj.h"   /* key matrix, its SVD, uniform keys and matching vectors */
#include "mb-svbrdf.h" /* reconstructed SVBRDFs: representatives and weights */
#include "mb-bvtable.h" /* BRDF vectors of a table of representatives */
#include "mb-truth.h"  /* ground-truth SVBRDF records of virtual materials */
#include "mb-knn.h"    /* neighbour search and local linear weights */

#endif
