/*
 * hdr.c - frame streams and the weighted merge of exposure brackets
 * (Debevec & Malik 1997; mb-hdr.h).  Response curves are in response.c.
 */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "probe/mb-hdr.h"

/* ---- frame streams ---- */

void
mb_framestream_header(struct mbs_header *h, int width, int height, int bits)
{
	mbs_set(h, "FRAME_WIDTH", "%d", width);
	mbs_set(h, "FRAME_HEIGHT", "%d", height);
	mbs_set(h, "BITS", "%d", bits);
	mbs_add_field(h, "point", MBS_I32, 1);
	mbs_add_field(h, "led", MBS_I32, 1);
	mbs_add_field(h, "exposure", MBS_F64, 1);
	mbs_add_field(h, "timestamp", MBS_F64, 1);
	mbs_add_field(h, "sequence", MBS_U32, 1);
	mbs_add_field(h, "pixels", MBS_U16, (size_t)width * height);
}

void
mb_framestream_find(struct mb_framestream *f, const struct mbs_header *h, const char *src)
{
	f->width = (int)mbs_need_int(h, "FRAME_WIDTH", 1, 16384, src);
	f->height = (int)mbs_need_int(h, "FRAME_HEIGHT", 1, 16384, src);
	f->bits = (int)mbs_need_int(h, "BITS", 1, 16, src);
	f->npix = (size_t)f->width * f->height;
	f->point = mbs_need_field(h, "point", 1, src);
	f->led = mbs_need_field(h, "led", 1, src);
	f->exposure = mbs_need_field(h, "exposure", 1, src);
	f->timestamp = mbs_need_field(h, "timestamp", 1, src);
	f->sequence = mbs_need_field(h, "sequence", 1, src);
	f->pixels = mbs_need_field(h, "pixels", f->npix, src);
	if (f->pixels->type != MBS_U16 && f->pixels->type != MBS_U8)
		mb_die("%s: field 'pixels' must be u8 or u16", src);
}

/* ---- merging ---- */

void
mb_merger_init(
	struct mb_merger *m, const struct mb_response *r, int channels, double low, double high)
{
	size_t n = (size_t)1 << r->bits;
	double top = (double)(n - 1), s = (double)n / r->levels;
	if (!r->linear && r->channels != 1 && r->channels != channels)
		mb_die("mb_merger_init: %d curves for %d channels", r->channels, channels);
	m->bits = r->bits;
	m->channels = channels;
	m->x = mb_mallocarray(n * channels, sizeof *m->x);
	m->w = mb_mallocarray(n, sizeof *m->w);
	m->lo = (uint16_t)ceil(low * top);
	m->hi = (uint16_t)fmin(top, floor(high * top));
	if (m->hi <= m->lo)
		m->hi = m->lo + 1;
	double mid = 0.5 * (m->lo + m->hi);
	for (int c = 0; c < channels; c++) {
		const double *g = r->g[r->channels == 1 ? 0 : c];
		for (size_t z = 0; z < n; z++) {
			if (r->linear) {
				m->x[c * n + z] = (float)(z / top);
				continue;
			}
			double p = (z + 0.5) / s - 0.5;
			if (p < 0)
				p = 0;
			if (p > r->levels - 1)
				p = r->levels - 1;
			int k = (int)floor(p);
			double f = p - k;
			double gz = k + 1 < r->levels ? (1 - f) * g[k] + f * g[k + 1] : g[k];
			m->x[c * n + z] = (float)exp(gz);
		}
	}
	/* a hat between the noise floor and saturation, zero outside */
	for (size_t z = 0; z < n; z++) {
		if (z < m->lo || z >= m->hi)
			m->w[z] = 0;
		else
			m->w[z] = (float)(z <= mid ? z - m->lo + 1 : m->hi - z);
	}
}

void
mb_merger_free(struct mb_merger *m)
{
	free(m->x);
	free(m->w);
	m->x = m->w = NULL;
}

/* The merge in blocks of pixels (all their channels), each block on one
 * thread, through tables of w(z) x(z) per channel and w(z). */
#define MERGE_BLOCK_PIXELS 2048
#define MAX_MERGE_EXPOSURES 64 /* of the pairs' tables; more merge without */

struct merge_job {
	const struct mb_merger *m;
	int nexp, jshort, jlong;
	const uint16_t *const *frames;
	const double *t;
	size_t npix;
	float *radiance;
	uint8_t *flags;
	const double *wx; /* channels x 2^bits: w(z) x(z), exact in double */
	const double *w;  /* 2^bits: w(z) */
	/* small depths: per exposure j and channel c, the pairs w(z) x(z),
	 * w(z) t_j at [((j * channels + c) << bits | z) * 2]; else NULL */
	const double *pairs;
};

/* No exposure has weight: the shortest exposure's estimate if saturated,
 * else the longest's. */
static double
unweighted(const struct merge_job *jb, const float *x, size_t p, uint8_t *flag)
{
	uint16_t zmax = (uint16_t)((1u << jb->m->bits) - 1);
	uint16_t zs = jb->frames[jb->jshort][p];
	if (zs > zmax)
		zs = zmax;
	if (zs >= jb->m->hi) {
		*flag = MB_HDR_SATURATED;
		return x[zs] / jb->t[jb->jshort];
	}
	uint16_t zl = jb->frames[jb->jlong][p];
	if (zl > zmax)
		zl = zmax;
	*flag = MB_HDR_DARK;
	return x[zl] / jb->t[jb->jlong];
}

static void
merge_block(void *ctx, int block, void *scratch)
{
	const struct merge_job *jb = ctx;
	const struct mb_merger *m = jb->m;
	(void)scratch;
	size_t nch = (size_t)m->channels, p0 = (size_t)block * MERGE_BLOCK_PIXELS * nch;
	size_t p1 = p0 + MERGE_BLOCK_PIXELS * nch < jb->npix ? p0 + MERGE_BLOCK_PIXELS * nch
							     : jb->npix;
	uint16_t zmax = (uint16_t)((1u << m->bits) - 1);
	size_t nz = (size_t)zmax + 1;
	int nexp = jb->nexp;
	const uint16_t *const *fr = jb->frames;
	const double *t = jb->t, *w = jb->w;
	/* channel by channel, the sums in the order of j: sum_j w(z_j) x(z_j)
	 * over sum_j w(z_j) t_j */
	for (size_t c = 0; c < nch && p0 + c < p1; c++) {
		const double *wx = jb->wx + c * nz, *x2[MAX_MERGE_EXPOSURES];
		for (int j = 0; jb->pairs && j < nexp; j++)
			x2[j] = jb->pairs + ((size_t)j * nch + c) * nz * 2;
		for (size_t p = p0 + c; p < p1; p += nch) {
			double num = 0, den = 0;
			if (jb->pairs) {
				for (int j = 0; j < nexp; j++) {
					uint16_t z = fr[j][p];
					z = z < zmax ? z : zmax;
					num += x2[j][2 * z];
					den += x2[j][2 * z + 1];
				}
			} else {
				for (int j = 0; j < nexp; j++) {
					uint16_t z = fr[j][p];
					z = z < zmax ? z : zmax;
					num += wx[z];
					den += w[z] * t[j];
				}
			}
			uint8_t flag = MB_HDR_OK;
			double e = den > 0 ? num / den : unweighted(jb, m->x + c * nz, p, &flag);
			jb->radiance[p] = (float)e;
			if (jb->flags)
				jb->flags[p] = flag;
		}
	}
}

void
mb_merge(const struct mb_merger *m, int nexp, const uint16_t *const *frames, const double *t,
	size_t npix, float *radiance, uint8_t *flags, int threads)
{
	int jshort = 0, jlong = 0;
	for (int j = 1; j < nexp; j++) {
		if (t[j] < t[jshort])
			jshort = j;
		if (t[j] > t[jlong])
			jlong = j;
	}
	size_t nz = (size_t)1 << m->bits;
	double *wx = mb_mallocarray(nz * (size_t)m->channels, sizeof *wx);
	double *w = mb_mallocarray(nz, sizeof *w);
	for (size_t z = 0; z < nz; z++)
		w[z] = m->w[z];
	for (size_t k = 0; k < nz * (size_t)m->channels; k++)
		wx[k] = (double)m->w[k % nz] * m->x[k];
	/* the pairs while they fit in a processor's cache (8-bit codes: 256 x
	 * 16 bytes an exposure and channel): the same products, fetched
	 * together */
	double *pairs = NULL;
	size_t npairs = (size_t)nexp * (size_t)m->channels * nz;
	if (npairs <= ((size_t)1 << 14) && nexp <= MAX_MERGE_EXPOSURES) {
		pairs = mb_mallocarray(2 * npairs, sizeof *pairs);
		for (int j = 0; j < nexp; j++)
			for (size_t c = 0; c < (size_t)m->channels; c++)
				for (size_t z = 0; z < nz; z++) {
					double *q = pairs +
						(((size_t)j * m->channels + c) * nz + z) * 2;
					q[0] = wx[c * nz + z];
					q[1] = w[z] * t[j];
				}
	}
	struct merge_job jb = { m, nexp, jshort, jlong, frames, t, npix, radiance, flags, wx, w,
		pairs };
	size_t per_block = MERGE_BLOCK_PIXELS * (size_t)m->channels;
	size_t nblocks = (npix + per_block - 1) / per_block;
	if (nblocks > INT_MAX)
		mb_die("mb_merge: %zu samples", npix);
	mb_run_blocks(
		&(struct mb_blocks){ .nblocks = (int)nblocks, .run = merge_block, .ctx = &jb },
		threads);
	free(wx);
	free(w);
	free(pairs);
}
