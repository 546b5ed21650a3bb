/*
 * png.c - a PNG writer of our own over zlib (deflate and crc32 only),
 * row by row: 8 or 16 bits, grey, grey + alpha, RGB or RGBA, not
 * interlaced.  Colour textures carry an sRGB chunk (and the gAMA and cHRM
 * the PNG specification pairs with it for older decoders), data textures
 * a gAMA of 1 (linear).  No time or software chunk: the bytes depend only
 * on the pixels and on zlib's version.
 *
 * Each row takes the filter that gives the least sum of absolute values of
 * its bytes read as signed (the PNG specification's suggested heuristic).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "core/mb-core.h"
#include "export/mb-export.h"

#define IDAT_BYTES 65536

struct mb_png {
	FILE *fp;
	char *path, *tmp;
	int width, height, channels, bits, rows;
	size_t bpp, row_bytes; /* bytes per pixel and per row, unfiltered */
	unsigned char *prev, *cur, *filt[5], *out;
	z_stream z;
};

static void
put32(unsigned char *p, uint32_t v)
{
	p[0] = (unsigned char)(v >> 24);
	p[1] = (unsigned char)(v >> 16);
	p[2] = (unsigned char)(v >> 8);
	p[3] = (unsigned char)v;
}

static void
chunk(struct mb_png *p, const char *type, const unsigned char *data, size_t n)
{
	unsigned char head[8], tail[4];
	put32(head, (uint32_t)n);
	memcpy(head + 4, type, 4);
	uLong crc = crc32(0L, (const Bytef *)type, 4);
	if (n)
		crc = crc32(crc, data, (uInt)n);
	put32(tail, (uint32_t)crc);
	if (fwrite(head, 1, 8, p->fp) != 8 || (n && fwrite(data, 1, n, p->fp) != n) ||
		fwrite(tail, 1, 4, p->fp) != 4)
		mb_die("%s: write error:", p->path);
}

struct mb_png *
mb_png_open(const char *path, int width, int height, int channels, int bits, enum mb_png_kind kind)
{
	static const unsigned char signature[8] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n' };
	static const int colour_type[5] = { 0, 0, 4, 2, 6 };
	if (width < 1 || height < 1 || channels < 1 || channels > 4 || (bits != 8 && bits != 16))
		mb_die("%s: cannot write a %dx%d PNG of %d channels, %d bits", path, width, height,
			channels, bits);
	struct mb_png *p = mb_calloc(1, sizeof *p);
	p->path = mb_strdup(path);
	p->width = width;
	p->height = height;
	p->channels = channels;
	p->bits = bits;
	p->bpp = (size_t)channels * (size_t)(bits / 8);
	if (mb_mul_overflow(p->bpp, (size_t)width, &p->row_bytes))
		mb_die("%s: rows too long", path);
	p->prev = mb_calloc(p->row_bytes, 1);
	p->cur = mb_malloc(p->row_bytes);
	for (int f = 0; f < 5; f++)
		p->filt[f] = mb_malloc(p->row_bytes + 1);
	p->out = mb_malloc(IDAT_BYTES);
	p->fp = mb_atomic_open(path, &p->tmp);
	if (deflateInit(&p->z, 9) != Z_OK)
		mb_die("%s: zlib: deflateInit failed", path);
	p->z.next_out = p->out;
	p->z.avail_out = IDAT_BYTES;

	unsigned char ihdr[13];
	put32(ihdr, (uint32_t)width);
	put32(ihdr + 4, (uint32_t)height);
	ihdr[8] = (unsigned char)bits;
	ihdr[9] = (unsigned char)colour_type[channels];
	ihdr[10] = ihdr[11] = ihdr[12] = 0;
	if (fwrite(signature, 1, 8, p->fp) != 8)
		mb_die("%s: write error:", path);
	chunk(p, "IHDR", ihdr, sizeof ihdr);
	unsigned char gama[4];
	if (kind == MB_PNG_SRGB) {
		/* the values the PNG specification gives for an sRGB image:
		 * gamma 1/2.2 and the Rec. 709 primaries with D65, x 100000 */
		static const uint32_t chrm[8] = { 31270, 32900, 64000, 33000, 30000, 60000, 15000,
			6000 };
		unsigned char c[32], intent = 0; /* perceptual */
		put32(gama, 45455);
		for (int i = 0; i < 8; i++)
			put32(c + 4 * i, chrm[i]);
		chunk(p, "sRGB", &intent, 1);
		chunk(p, "gAMA", gama, 4);
		chunk(p, "cHRM", c, sizeof c);
	} else {
		put32(gama, 100000);
		chunk(p, "gAMA", gama, 4);
	}
	return p;
}

/* deflate what is in the stream's input, emitting full IDAT chunks */
static void
pump(struct mb_png *p, int flush)
{
	for (;;) {
		int rc = deflate(&p->z, flush);
		if (rc == Z_STREAM_ERROR)
			mb_die("%s: zlib: deflate failed", p->path);
		if (p->z.avail_out == 0) {
			chunk(p, "IDAT", p->out, IDAT_BYTES);
			p->z.next_out = p->out;
			p->z.avail_out = IDAT_BYTES;
			continue;
		}
		if (flush == Z_FINISH && rc != Z_STREAM_END)
			continue;
		if (p->z.avail_in == 0)
			break;
	}
}

static int
paeth(int a, int b, int c)
{
	int q = a + b - c, pa = abs(q - a), pb = abs(q - b), pc = abs(q - c);
	return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

void
mb_png_row(struct mb_png *p, const float *row)
{
	size_t n = (size_t)p->width * (size_t)p->channels, bpp = p->bpp, rb = p->row_bytes;
	double top = p->bits == 16 ? 65535 : 255;
	if (p->rows >= p->height)
		mb_die("%s: more than %d rows", p->path, p->height);
	for (size_t i = 0; i < n; i++) {
		double v = row[i];
		v = v > 0 ? (v < 1 ? v : 1) : 0; /* NaN too becomes 0 */
		unsigned q = (unsigned)(v * top + 0.5);
		if (p->bits == 16) {
			p->cur[2 * i] = (unsigned char)(q >> 8);
			p->cur[2 * i + 1] = (unsigned char)q;
		} else {
			p->cur[i] = (unsigned char)q;
		}
	}
	const unsigned char *x = p->cur, *b = p->prev;
	unsigned long best_sum = ~0UL;
	int best = 0;
	for (int f = 0; f < 5; f++) {
		unsigned char *o = p->filt[f];
		unsigned long sum = 0;
		o[0] = (unsigned char)f;
		for (size_t i = 0; i < rb; i++) {
			int a = i >= bpp ? x[i - bpp] : 0, c = i >= bpp ? b[i - bpp] : 0, pred;
			switch (f) {
			case 0: pred = 0; break;
			case 1: pred = a; break;
			case 2: pred = b[i]; break;
			case 3: pred = (a + b[i]) / 2; break;
			default: pred = paeth(a, b[i], c); break;
			}
			unsigned char v = (unsigned char)(x[i] - pred);
			o[i + 1] = v;
			sum += v < 128 ? v : 256 - v;
		}
		if (sum < best_sum)
			best_sum = sum, best = f;
	}
	p->z.next_in = p->filt[best];
	p->z.avail_in = (uInt)(rb + 1);
	pump(p, Z_NO_FLUSH);
	unsigned char *t = p->prev;
	p->prev = p->cur;
	p->cur = t;
	p->rows++;
}

void
mb_png_close(struct mb_png *p)
{
	if (p->rows != p->height)
		mb_die("%s: %d of %d rows written", p->path, p->rows, p->height);
	p->z.next_in = NULL;
	p->z.avail_in = 0;
	pump(p, Z_FINISH);
	if (p->z.avail_out < IDAT_BYTES)
		chunk(p, "IDAT", p->out, IDAT_BYTES - p->z.avail_out);
	deflateEnd(&p->z);
	chunk(p, "IEND", NULL, 0);
	mb_atomic_commit(p->fp, p->tmp, p->path);
	for (int f = 0; f < 5; f++)
		free(p->filt[f]);
	mb_free_all(4, p->prev, p->cur, p->out, p->path);
	free(p);
}
