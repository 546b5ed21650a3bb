/*
 * mb-hdr.h - frame streams (formats/mbframe.5), camera response curves and
 * the merging of exposure brackets into radiance (Debevec & Malik 1997;
 * formats/mbhdr.5).  Code in lib/probe/hdr.c.
 */
#ifndef MB_HDR_H
#define MB_HDR_H

#include <stddef.h>
#include <stdint.h>

struct mbs_header;
struct mbs_field;

/* ---- frame streams: one record per kept camera frame ---- */
struct mb_framestream {
	int width, height, bits;
	size_t npix;
	const struct mbs_field *point, *led, *exposure, *timestamp, *sequence, *pixels;
};
/* FRAME_WIDTH, FRAME_HEIGHT, BITS and the fields point i32, led i32,
 * exposure f64, timestamp f64, sequence u32, pixels u16[w*h]. */
void mb_framestream_header(struct mbs_header *h, int width, int height, int bits);
/* Finds them in a parsed header; dies "src: ..." when absent or malformed. */
void mb_framestream_find(struct mb_framestream *f, const struct mbs_header *h, const char *src);

/* ---- response curves ---- */
#define MB_RESPONSE_MAX_LEVELS 256
/*
 * g(k) = ln of the relative exposure that gives sample level k; level k
 * covers the sample values [k s, (k+1) s), s = 2^bits / levels.  A linear
 * camera has g(k) = ln(((k + 0.5) s - 0.5) / (2^bits - 1)).
 */
struct mb_response {
	int bits, levels;
	int linear; /* 1: the identity; g unused */
	double g[MB_RESPONSE_MAX_LEVELS];
};
void mb_response_linear(struct mb_response *r, int bits);
/* formats/mbhdr.5, RESPONSE FILE; load dies "path: ..." */
void mb_response_load(const char *path, struct mb_response *r);
void mb_response_save(const char *path, const struct mb_response *r);

/*
 * Debevec-Malik recovery: nsamp pixel samples seen at nexp exposures, the
 * sample value of sample i at exposure j in z[i * nexp + j] (0..2^bits-1),
 * exposure times t[i * nexp + j] (s).  lambda weighs the smoothness of g.
 * Levels min(2^bits, 256).  The curve is anchored so that the top level
 * has the g of a linear camera (full scale = relative exposure 1).  Returns 0 or -1 (the
 * system was singular: too few samples or one exposure only).
 */
int mb_response_recover(struct mb_response *r, int bits, size_t nsamp, int nexp, const uint16_t *z,
	const double *t, double lambda);

/* ---- merging ---- */
enum { MB_HDR_OK = 0, MB_HDR_SATURATED = 1, MB_HDR_DARK = 2 };
struct mb_merger {
	int bits;
	float *x;        /* 2^bits: relative exposure of each sample value */
	float *w;        /* 2^bits: weight of each sample value */
	uint16_t lo, hi; /* below lo: noise floor; at or above hi: saturated */
};
/* low and high are fractions of full scale (noise floor, saturation). */
void mb_merger_init(struct mb_merger *m, const struct mb_response *r, double low, double high);
void mb_merger_free(struct mb_merger *m);
/*
 * E = sum_j w(z_j) x(z_j) / sum_j w(z_j) t_j over the nexp frames (the
 * weighted mean of x/t_j with weights w t_j, which favours the longer,
 * less noisy exposures).  Where no exposure has weight: the shortest
 * exposure's estimate, flagged MB_HDR_SATURATED if it is saturated, else the
 * longest's, flagged MB_HDR_DARK.  flags may be NULL.
 */
void mb_merge(const struct mb_merger *m, int nexp, const uint16_t *const *frames, const double *t,
	size_t npix, float *radiance, uint8_t *flags);

#endif
