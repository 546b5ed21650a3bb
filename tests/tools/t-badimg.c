/* t-badimg.c - writes the malformed images of tests/image-bounds.test, each
 * small on disk and claiming far more than its bytes can hold (issue 18):
 *
 *   t-badimg NAME FILE
 *
 *   tiff-tiles    a 4 x 4 TIFF declaring tiles of 2^20 x 2^20 pixels (174 bytes)
 *   tiff-strip    32772 x 29955 RGB, one uncompressed strip of 187 bytes (327 bytes)
 *   tiff-deflate  16384 x 16384 RGB float in 256 deflate strips of zeros, 64
 *                 stored and the others pointing at the first (~780 kB)
 *   exr-header    16384 x 16384 RGB float, ZIP, the header alone
 *   exr-32k       32768 x 32768 RGB float, uncompressed, the header alone
 *   exr-chunks    16384 x 16384 RGB float, ZIP: a whole offset table, each
 *                 chunk 16 bytes claiming 3 MiB
 *   rgbe-rle      32767 x 32767 declared, 8192 valid run-length rows (17 MB)
 *   rgbe-header   32767 x 32767 declared, no rows
 *   rgbe-dark     2 x 2 with EXPOSURE=1e-45 (1/EXPOSURE overflows float)
 *   rgbe-bright   2 x 2 with EXPOSURE=1e300 (every pixel would be 0)
 *
 * Written byte by byte (little-endian TIFF, scanline EXR), so that no
 * library's writer tidies the claims away.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <zlib.h>

static FILE *out;

static void
bytes(const void *p, size_t n)
{
	if (fwrite(p, 1, n, out) != n) {
		perror("t-badimg: write");
		exit(1);
	}
}

static void
u8(unsigned v)
{
	unsigned char b = (unsigned char)v;
	bytes(&b, 1);
}

static void
u16(unsigned v)
{
	u8(v & 0xff);
	u8(v >> 8 & 0xff);
}

static void
u32(uint32_t v)
{
	u16(v & 0xffff);
	u16(v >> 16);
}

static void
u64(uint64_t v)
{
	u32((uint32_t)v);
	u32((uint32_t)(v >> 32));
}

static void
f32(float f)
{
	uint32_t v;
	memcpy(&v, &f, 4);
	u32(v);
}

/* ---- TIFF: header, one IFD of entries sorted by tag, then its data ---- */

enum { SHORT = 3, LONG = 4 };
struct entry {
	unsigned tag, type;
	uint32_t count, value; /* value: inline, or the offset of the data */
};

static void
tiff_ifd(const struct entry *e, int n)
{
	bytes("II*\0", 4);
	u32(8);
	u16((unsigned)n);
	for (int i = 0; i < n; i++) {
		u16(e[i].tag);
		u16(e[i].type);
		u32(e[i].count);
		if (e[i].type == SHORT && e[i].count == 1)
			u16(e[i].value), u16(0);
		else
			u32(e[i].value);
	}
	u32(0);
}

/* where the data after an IFD of n entries starts */
static uint32_t
tiff_data(int n)
{
	return 8 + 2 + 12 * (uint32_t)n + 4;
}

static void
tiff_tiles(void)
{
	uint32_t data = tiff_data(12);
	struct entry e[] = { { 256, SHORT, 1, 4 }, { 257, SHORT, 1, 4 }, { 258, SHORT, 1, 8 },
		{ 259, SHORT, 1, 1 }, { 262, SHORT, 1, 1 }, { 277, SHORT, 1, 1 },
		{ 284, SHORT, 1, 1 }, { 322, LONG, 1, 1u << 20 }, { 323, LONG, 1, 1u << 20 },
		{ 324, LONG, 1, data }, { 325, LONG, 1, 16 }, { 339, SHORT, 1, 1 } };
	tiff_ifd(e, 12);
	for (int i = 0; i < 16; i++)
		u8(0x80);
}

static void
tiff_strip(void)
{
	uint32_t data = tiff_data(10);
	struct entry e[] = { { 256, LONG, 1, 32772 }, { 257, LONG, 1, 29955 },
		{ 258, SHORT, 3, data }, { 259, SHORT, 1, 1 }, { 262, SHORT, 1, 2 },
		{ 273, LONG, 1, data + 6 }, { 277, SHORT, 1, 3 }, { 278, LONG, 1, 29955 },
		{ 279, LONG, 1, 187 }, { 284, SHORT, 1, 1 } };
	tiff_ifd(e, 10);
	u16(8), u16(8), u16(8);
	for (int i = 0; i < 187; i++)
		u8((unsigned)i);
}

static void
tiff_deflate(void)
{
	const uint32_t width = 16384, height = 16384, rps = 64, strips = height / rps, stored = 64;
	uLong raw = (uLong)rps * width * 3 * 4;
	unsigned char *zero = calloc(raw, 1);
	uLongf packed = compressBound(raw);
	unsigned char *z = malloc(packed);
	if (!zero || !z || compress2(z, &packed, zero, raw, 9) != Z_OK) {
		fprintf(stderr, "t-badimg: zlib failed\n");
		exit(1);
	}
	uint32_t data = tiff_data(12);
	uint32_t offsets = data + 6, counts = offsets + 4 * strips, first = counts + 4 * strips;
	struct entry e[] = { { 256, LONG, 1, width }, { 257, LONG, 1, height },
		{ 258, SHORT, 3, data }, { 259, SHORT, 1, 8 }, { 262, SHORT, 1, 2 },
		{ 273, LONG, strips, offsets }, { 277, SHORT, 1, 3 }, { 278, LONG, 1, rps },
		{ 279, LONG, strips, counts }, { 284, SHORT, 1, 1 }, { 317, SHORT, 1, 1 },
		{ 339, SHORT, 1, 3 } };
	tiff_ifd(e, 12);
	u16(32), u16(32), u16(32);
	for (uint32_t s = 0; s < strips; s++)
		u32(first + (uint32_t)packed * (s < stored ? s : 0));
	for (uint32_t s = 0; s < strips; s++)
		u32((uint32_t)packed);
	for (uint32_t s = 0; s < stored; s++)
		bytes(z, packed);
	free(zero);
	free(z);
}

/* ---- EXR: a scanline header of three float channels ---- */

static void
attr(const char *name, const char *type, uint32_t size)
{
	bytes(name, strlen(name) + 1);
	bytes(type, strlen(type) + 1);
	u32(size);
}

static void
exr_header(int32_t width, int32_t height, unsigned compression)
{
	bytes("\x76\x2f\x31\x01", 4);
	u32(2);
	attr("channels", "chlist", 3 * 18 + 1);
	for (const char *c = "BGR"; *c; c++) {
		bytes(c, 1), u8(0);
		u32(2);         /* float */
		u32(0);         /* pLinear and reserved */
		u32(1), u32(1); /* sampling */
	}
	u8(0);
	attr("compression", "compression", 1);
	u8(compression);
	attr("dataWindow", "box2i", 16);
	u32(0), u32(0), u32((uint32_t)width - 1), u32((uint32_t)height - 1);
	attr("displayWindow", "box2i", 16);
	u32(0), u32(0), u32((uint32_t)width - 1), u32((uint32_t)height - 1);
	attr("lineOrder", "lineOrder", 1);
	u8(0);
	attr("pixelAspectRatio", "float", 4);
	f32(1);
	attr("screenWindowCenter", "v2f", 8);
	f32(0), f32(0);
	attr("screenWindowWidth", "float", 4);
	f32(1);
	u8(0);
}

static void
exr_chunks(void)
{
	const int32_t size = 16384, lines = 16, chunks = size / lines;
	exr_header(size, size, 3);
	long header = ftell(out);
	for (int32_t i = 0; i < chunks; i++)
		u64((uint64_t)header + 8u * (uint64_t)chunks + (uint64_t)i * 24);
	for (int32_t i = 0; i < chunks; i++) {
		u32((uint32_t)(i * lines));
		u32(16);
		for (int b = 0; b < 16; b++)
			u8(0x78 + (unsigned)b);
	}
}

/* ---- RGBE ---- */

static void
rgbe_rle(void)
{
	const int width = 32767, rows = 8192;
	fprintf(out, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n", width, width);
	/* each component: 258 runs of 127 and one of 1, the densest encoding */
	unsigned char row[4 + 4 * 259 * 2], *p = row;
	*p++ = 2, *p++ = 2, *p++ = width >> 8, *p++ = width & 0xff;
	for (int c = 0; c < 4; c++) {
		for (int r = 0; r < 258; r++)
			*p++ = 128 + 127, *p++ = c == 3 ? 128 : 64;
		*p++ = 128 + 1, *p++ = c == 3 ? 128 : 64;
	}
	for (int y = 0; y < rows; y++)
		bytes(row, sizeof row);
}

static void
rgbe_small(const char *exposure)
{
	fprintf(out, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=%s\n\n-Y 2 +X 2\n", exposure);
	for (int i = 0; i < 4; i++)
		bytes("\x80\x80\x80\x81", 4);
}

int
main(int argc, char **argv)
{
	if (argc != 3) {
		fprintf(stderr, "usage: t-badimg name file\n");
		return 2;
	}
	const char *name = argv[1];
	out = fopen(argv[2], "wb");
	if (!out) {
		perror(argv[2]);
		return 1;
	}
	if (strcmp(name, "tiff-tiles") == 0)
		tiff_tiles();
	else if (strcmp(name, "tiff-strip") == 0)
		tiff_strip();
	else if (strcmp(name, "tiff-deflate") == 0)
		tiff_deflate();
	else if (strcmp(name, "exr-header") == 0)
		exr_header(16384, 16384, 3);
	else if (strcmp(name, "exr-32k") == 0)
		exr_header(32768, 32768, 0);
	else if (strcmp(name, "exr-chunks") == 0)
		exr_chunks();
	else if (strcmp(name, "rgbe-rle") == 0)
		rgbe_rle();
	else if (strcmp(name, "rgbe-header") == 0)
		fprintf(out, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 32767 +X 32767\n");
	else if (strcmp(name, "rgbe-dark") == 0)
		rgbe_small("1e-45");
	else if (strcmp(name, "rgbe-bright") == 0)
		rgbe_small("1e300");
	else {
		fprintf(stderr, "t-badimg: unknown image '%s'\n", name);
		return 2;
	}
	if (fclose(out) != 0) {
		perror(argv[2]);
		return 1;
	}
	return 0;
}
