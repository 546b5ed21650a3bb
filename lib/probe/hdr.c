/*
 * hdr.c - frame streams, camera response curves (Debevec & Malik 1997) and
 * the weighted merge of exposure brackets (mb-hdr.h).
 */
#include <lapacke.h>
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

/* ---- response curves ---- */

static int
levels_of(int bits)
{
	return bits >= 8 ? MB_RESPONSE_MAX_LEVELS : 1 << bits;
}

void
mb_response_linear(struct mb_response *r, int bits)
{
	memset(r, 0, sizeof *r);
	r->bits = bits;
	r->levels = levels_of(bits);
	r->linear = 1;
	double s = (double)(1L << bits) / r->levels, top = (double)((1L << bits) - 1);
	for (int k = 0; k < r->levels; k++)
		r->g[k] = log(fmax((k + 0.5) * s - 0.5, 0.25) / top);
}

void
mb_response_load(const char *path, struct mb_response *r)
{
	struct mb_lines f;
	char *line;
	int bits = 0, levels = 0, k = 0;
	memset(r, 0, sizeof *r);
	mb_lines_open(&f, path, 1);
	while ((line = mb_lines_next(&f))) {
		int lineno = f.lineno;
		if (lineno == 1) {
			if (strcmp(line, "#?MBRESPONSE 1"))
				mb_die("%s: not a response file (no #?MBRESPONSE 1)", path);
			continue;
		}
		long long v;
		if (!strncmp(line, "BITS=", 5)) {
			if (mb_str_int(line + 5, 1, 16, &v))
				mb_die("%s: line %d: BITS must be in [1, 16]", path, lineno);
			bits = (int)v;
			continue;
		}
		if (!strncmp(line, "LEVELS=", 7)) {
			if (mb_str_int(line + 7, 2, MB_RESPONSE_MAX_LEVELS, &v))
				mb_die("%s: line %d: LEVELS must be in [2, %d]", path, lineno,
					MB_RESPONSE_MAX_LEVELS);
			levels = (int)v;
			continue;
		}
		if (!bits || !levels)
			mb_die("%s: line %d: BITS and LEVELS must come first", path, lineno);
		int level, n = 0;
		double g;
		if (sscanf(line, "%d %lf %n", &level, &g, &n) != 2 || line[n] || !isfinite(g))
			mb_die("%s: line %d: expected 'level ln_exposure'", path, lineno);
		if (level != k || k >= levels)
			mb_die("%s: line %d: level %d out of order", path, lineno, level);
		if (k > 0 && g < r->g[k - 1])
			mb_die("%s: line %d: response decreases", path, lineno);
		r->g[k++] = g;
	}
	mb_lines_close(&f);
	if (!bits || !levels)
		mb_die("%s: no BITS or LEVELS", path);
	if (levels != levels_of(bits))
		mb_die("%s: LEVELS=%d does not suit BITS=%d (expected %d)", path, levels, bits,
			levels_of(bits));
	if (k != levels)
		mb_die("%s: %d of %d levels", path, k, levels);
	r->bits = bits;
	r->levels = levels;
}

void
mb_response_save(const char *path, const struct mb_response *r)
{
	char *tmp = mb_tmpfile_name(path);
	FILE *fp = fopen(tmp, "w");
	if (!fp)
		mb_die("%s:", path);
	fprintf(fp, "#?MBRESPONSE 1\n# camera response, formats/mbhdr.5\n# %s\n", mb_cmdline());
	fprintf(fp, "BITS=%d\nLEVELS=%d\n# level ln_relative_exposure\n", r->bits, r->levels);
	for (int k = 0; k < r->levels; k++)
		fprintf(fp, "%d %.9g\n", k, r->g[k]);
	mb_atomic_commit(fp, tmp, path);
}

/* Debevec & Malik's hat over the levels */
static double
hat(int k, int levels)
{
	double mid = 0.5 * (levels - 1);
	return k <= mid ? k + 1 : levels - k;
}

int
mb_response_recover(struct mb_response *r, int bits, size_t nsamp, int nexp, const uint16_t *z,
	const double *t, double lambda)
{
	int L = levels_of(bits), shift = bits > 8 ? bits - 8 : 0;
	if (nexp < 2 || nsamp < 2)
		return -1;
	size_t ncols = (size_t)L + nsamp, nrows = nsamp * nexp + 1 + (size_t)(L - 2);
	double *a = mb_calloc(nrows * ncols, sizeof *a);
	double *b = mb_calloc(nrows > ncols ? nrows : ncols, sizeof *b);
	size_t row = 0;
	for (size_t i = 0; i < nsamp; i++)
		for (int j = 0; j < nexp; j++, row++) {
			int k = z[i * nexp + j] >> shift;
			double w = hat(k, L);
			a[row * ncols + k] = w;
			a[row * ncols + L + i] = -w;
			b[row] = w * log(t[i * nexp + j]);
		}
	/* the curve's offset: g(mid) = 0 for now */
	a[row * ncols + L / 2] = 1;
	row++;
	double sw = sqrt(lambda);
	for (int k = 1; k < L - 1; k++, row++) {
		double w = sw * hat(k, L);
		a[row * ncols + k - 1] = w;
		a[row * ncols + k] = -2 * w;
		a[row * ncols + k + 1] = w;
	}
	double *sv = mb_mallocarray(ncols, sizeof *sv);
	lapack_int rank = 0;
	lapack_int info = LAPACKE_dgelsd(LAPACK_ROW_MAJOR, (lapack_int)nrows, (lapack_int)ncols, 1,
		a, (lapack_int)ncols, b, 1, sv, -1.0, &rank);
	free(sv);
	int rc = -1;
	if (info == 0) {
		memset(r, 0, sizeof *r);
		r->bits = bits;
		r->levels = L;
		for (int k = 0; k < L; k++)
			r->g[k] = b[k];
		/* anchor: the brackets fix g only up to a constant (the unit of
		 * E); full scale is taken as relative exposure 1, as for a linear
		 * camera, so that a power-law camera's radiance needs no factor */
		double s = (double)(1L << bits) / L, top = (double)((1L << bits) - 1);
		double off = log(((L - 0.5) * s - 0.5) / top) - r->g[L - 1];
		for (int k = 0; k < L; k++)
			r->g[k] += off;
		for (int k = 1; k < L; k++)
			if (r->g[k] < r->g[k - 1])
				r->g[k] = r->g[k - 1];
		rc = 0;
		for (int k = 0; k < L; k++)
			if (!isfinite(r->g[k]))
				rc = -1;
	}
	free(a);
	free(b);
	return rc;
}

/* ---- merging ---- */

void
mb_merger_init(struct mb_merger *m, const struct mb_response *r, double low, double high)
{
	size_t n = (size_t)1 << r->bits;
	double top = (double)(n - 1), s = (double)n / r->levels;
	m->bits = r->bits;
	m->x = mb_mallocarray(n, sizeof *m->x);
	m->w = mb_mallocarray(n, sizeof *m->w);
	m->lo = (uint16_t)ceil(low * top);
	m->hi = (uint16_t)fmin(top, floor(high * top));
	if (m->hi <= m->lo)
		m->hi = m->lo + 1;
	double mid = 0.5 * (m->lo + m->hi);
	for (size_t z = 0; z < n; z++) {
		if (r->linear) {
			m->x[z] = (float)(z / top);
		} else {
			double p = (z + 0.5) / s - 0.5;
			if (p < 0)
				p = 0;
			if (p > r->levels - 1)
				p = r->levels - 1;
			int k = (int)floor(p);
			double f = p - k;
			double g = k + 1 < r->levels ? (1 - f) * r->g[k] + f * r->g[k + 1]
						     : r->g[k];
			m->x[z] = (float)exp(g);
		}
		/* a hat between the noise floor and saturation, zero outside */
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
	for (size_t p = 0; p < npix; p++) {
		double num = 0, den = 0;
		for (int j = 0; j < nexp; j++) {
			uint16_t z = frames[j][p];
			if (z > zmax)
				z = zmax;
			double w = m->w[z];
			num += w * m->x[z];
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
				e = m->x[zs] / t[jshort];
			} else {
				uint16_t zl = frames[jlong][p];
				if (zl > zmax)
					zl = zmax;
				flag = MB_HDR_DARK;
				e = m->x[zl] / t[jlong];
			}
		}
		radiance[p] = (float)e;
		if (flags)
			flags[p] = flag;
	}
}
