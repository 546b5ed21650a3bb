/*
 * mb-demosaic.h - the colour probe camera's raw BGGR mosaic (mb-device.h,
 * mb_bayer_bggr) demosaiced within a mask of usable samples (in the
 * condenser's disc, out of its hole).  Code in lib/probe/demosaic.c.
 *
 * The mosaic is white-balanced reflectance (each sample already divided by
 * the cosine and colour of its LED, so that colour differences are smooth).
 * Two methods: bilinear, the mean of the usable neighbours of a channel,
 * and edge-aware, Hamilton-Adams green (of the horizontal and vertical
 * pairs, the one along which the mosaic varies less, corrected by a
 * quarter of the Laplacian) and red and blue from the mean colour
 * difference c - G.  Each demosaiced pixel carries the flags of the
 * samples it used (tainted); a pixel with no usable sample of a channel
 * near enough is marked lacking, and which pixels lack depends on the mask
 * alone.
 */
#ifndef MB_DEMOSAIC_H
#define MB_DEMOSAIC_H

#include <stdint.h>

struct mb_demosaic {
	int width, height;
	int edge;             /* edge-aware, else bilinear */
	const uint8_t *good;  /* width x height: usable samples */
	const float *mosaic;  /* width x height, 0 where not usable */
	const uint8_t *flags; /* width x height: a sample's flags */
	float *rgb;           /* out: 3 width x height, RGB innermost */
	uint8_t *tainted;     /* out: the flags of the samples a pixel used */
	uint8_t *lacking;     /* out: a channel could not be made */
};
void mb_demosaic_bggr(const struct mb_demosaic *d);

#endif
