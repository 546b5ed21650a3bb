/*
 * hdr.c - frame streams and the weighted merge of exposure brackets
 * (Debevec & Malik 1997; mb-hdr.h).  Response curves are in response.c.
 */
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

void
mb_merge(const struct mb_merger *m, int nexp, const uint16_t *const *frames, const double *t,
	size_t npix, float *radiance, uint8_t *flags)
{
	int jshort = 0, jlong = 0;
	for (int j = 1; j < nexp; j++) {
		if (t[j] < t[jshort])
			jshort = j;
		if (t[j] > t[jlong])
			jlong = j;
	}
	uint16_t zmax = (uint16_t)((1u << m->bits) - 1);
	size_t nz = (size_t)zmax + 1;
	for (size_t p = 0; p < npix; p++) {
		const float *x = m->x + (m->channels > 1 ? p % m->channels : 0) * nz;
		double num = 0, den = 0;
		for (int j = 0; j < nexp; j++) {
			uint16_t z = frames[j][p];
			if (z > zmax)
				z = zmax;
			double w = m->w[z];
			num += w * x[z];
			den += w * t[j];
		}
		uint8_t flag = MB_HDR_OK;
		double e;
		if (den > 0) {
			e = num / den;
		} else {
			uint16_t zs = frames[jshort][p];
			if (zs > zmax)
				zs = zmax;
			if (zs >= m->hi) {
				flag = MB_HDR_SATURATED;
				e = x[zs] / t[jshort];
			} else {
				uint16_t zl = frames[jlong][p];
				if (zl > zmax)
					zl = zmax;
				flag = MB_HDR_DARK;
				e = x[zl] / t[jlong];
			}
		}
		radiance[p] = (float)e;
		if (flags)
			flags[p] = flag;
	}
}
