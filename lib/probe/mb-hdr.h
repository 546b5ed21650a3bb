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

/* ---- response curves (lib/probe/response.c) ---- */
#define MB_RESPONSE_MAX_LEVELS 256
#define MB_RESPONSE_MAX_CHANNELS 4
#define MB_RESPONSE_NAME_MAX 16
/* The smallest step of a recovered curve from one level to the next, in ln
 * relative exposure: a camera's response rises strictly (a linear 8-bit
 * camera's smallest step is ln(255/254) = 0.0039). */
#define MB_RESPONSE_MIN_STEP 1e-4
/*
 * g[c][k] = ln of the relative exposure that gives sample level k in
 * channel c; level k covers the sample values [k s, (k+1) s), s = 2^bits /
 * levels.  A linear camera has g(k) = ln(((k + 0.5) s - 0.5) / (2^bits - 1)).
 * channels 1: one curve for every channel (names unused); else one curve
 * per channel, named.
 */
struct mb_response {
	int bits, levels;
	int linear; /* 1: the identity; g unused */
	int channels;
	char names[MB_RESPONSE_MAX_CHANNELS][MB_RESPONSE_NAME_MAX];
	double g[MB_RESPONSE_MAX_CHANNELS][MB_RESPONSE_MAX_LEVELS];
};
void mb_response_linear(struct mb_response *r, int bits);
/* formats/mbhdr.5, RESPONSE FILE, versions 1 and 2; load dies "path: ..." */
void mb_response_load(const char *path, struct mb_response *r);
void mb_response_save(const char *path, const struct mb_response *r);

/*
 * Debevec-Malik recovery, per channel: channel c has nsamp[c] pixel samples
 * seen at nexp exposures, the sample value of sample i at exposure j in
 * z[c][i * nexp + j] (0..2^bits-1), exposure times t[c][i * nexp + j] (s).
 * lambda weighs the smoothness of g.  Levels min(2^bits, 256).  Each curve is
 * solved in its steps g(k+1) - g(k) >= MB_RESPONSE_MIN_STEP (non-negative
 * least squares), so it rises by construction.  The curves are pinned to
 * one another at the middle level (the same g there: the same irradiance
 * gives the same value in every channel at mid-grey), and together so that
 * the largest g of the top level is 0 (full scale is relative exposure 1).
 * names: channels names (NULL for one curve).  The channels are solved on
 * up to threads threads, one each (call mb_blas_threads(1) first: the
 * result is then the same for any count).  Returns 0 or -1 (too few
 * samples, one exposure only, or the solver failed).
 */
int mb_response_recover_channels(struct mb_response *r, int bits, int channels,
	const char *const *names, const size_t *nsamp, int nexp, const uint16_t *const *z,
	const double *const *t, double lambda, int threads);
/* The same for one curve. */
int mb_response_recover(struct mb_response *r, int bits, size_t nsamp, int nexp, const uint16_t *z,
	const double *t, double lambda);

/* ---- merging ---- */
enum { MB_HDR_OK = 0, MB_HDR_SATURATED = 1, MB_HDR_DARK = 2 };
struct mb_merger {
	int bits, channels;
	float *x;        /* channels x 2^bits: relative exposure of each sample value */
	float *w;        /* 2^bits: weight of each sample value */
	uint16_t lo, hi; /* below lo: noise floor; at or above hi: saturated */
};
/* low and high are fractions of full scale (noise floor, saturation).
 * channels: of the pixels merged (interleaved); r has one curve or that many. */
void mb_merger_init(
	struct mb_merger *m, const struct mb_response *r, int channels, double low, double high);
void mb_merger_free(struct mb_merger *m);
/*
 * E = sum_j w(z_j) x(z_j) / sum_j w(z_j) t_j over the nexp frames (the
 * weighted mean of x/t_j with weights w t_j, which favours the longer,
 * less noisy exposures).  Where no exposure has weight: the shortest
 * exposure's estimate, flagged MB_HDR_SATURATED if it is saturated, else the
 * longest's, flagged MB_HDR_DARK.  flags may be NULL.  npix counts samples:
 * sample p is of channel p % channels.  On up to threads threads, blocks of
 * samples each; the result is the same for any count.
 */
void mb_merge(const struct mb_merger *m, int nexp, const uint16_t *const *frames, const double *t,
	size_t npix, float *radiance, uint8_t *flags, int threads);

#endif
