/* rgbe.c - Radiance RGBE pictures (.hdr): header, flat and run-length
 * encoded scanlines, conversion to and from float.
 *
 * A pixel is three 8-bit mantissas sharing an exponent byte e; the value of a
 * mantissa m is (m + 0.5) * 2^(e - 136) when e > 0 and 0 when e = 0.  The
 * half is Radiance's choice (colr_color): it decodes a mantissa to the centre
 * of the interval that the truncating encoder (Radiance's, OpenImageIO's,
 * pfstools', ours) maps to it, so encoding and decoding are unbiased.
 * OpenImageIO and pfstools decode m * 2^(e - 136), half a step lower: 0.26%
 * darker on average over mantissas 128..255 (tests/image.test measures that
 * difference exactly).  MB_RGBE_MANTISSA=floor makes mb read as they do, and
 * write rounded mantissas, so that what they read of mb's pictures is
 * unbiased too; centre (the default) is Radiance's pair, truncate and
 * decode to the centre.
 */
#include <errno.h>
#include <pthread.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/mb-core.h"
#include "image/mb-image.h"

/* new-style run-length scanlines exist only for these widths */
#define RLE_MIN_WIDTH 8
#define RLE_MAX_WIDTH 0x7fff
#define HEADER_MAX (1 << 16)
/* the range of 1/EXPOSURE (the product of a header's EXPOSURE keys): a
 * picture darkened or brightened by more than 2^40 is a damaged header, and
 * beyond it float pixels lose their range */
#define SCALE_MIN 0x1p-40
#define SCALE_MAX 0x1p40

/* MB_RGBE_MANTISSA, read once: 0 centre (unset or empty), 1 floor */
static int mantissa_floor = -1;
static const char *mantissa_error;
static pthread_once_t mantissa_once = PTHREAD_ONCE_INIT;

static void
read_mantissa(void)
{
	const char *s = getenv("MB_RGBE_MANTISSA");
	if (!s || !*s || !strcmp(s, "centre"))
		mantissa_floor = 0;
	else if (!strcmp(s, "floor"))
		mantissa_floor = 1;
	else
		mantissa_error = s;
}

static int
floor_mantissas(void)
{
	pthread_once(&mantissa_once, read_mantissa);
	if (mantissa_error)
		mb_die("MB_RGBE_MANTISSA: '%s' is not centre or floor", mantissa_error);
	return mantissa_floor;
}

static void
rgbe_to_float(const unsigned char *p, float *out, double half)
{
	if (p[3] == 0) {
		out[0] = out[1] = out[2] = 0.0f;
		return;
	}
	double scale = ldexp(1.0, (int)p[3] - (128 + 8));
	for (int i = 0; i < 3; i++)
		out[i] = (float)((p[i] + half) * scale);
}

/* round: mantissas to the nearest (floor readers) rather than truncated */
static void
float_to_rgbe(const float *in, unsigned char *p, int round)
{
	double v[3];
	for (int i = 0; i < 3; i++)
		v[i] = in[i] > 0 ? in[i] : 0.0; /* negative and NaN become 0 */
	double max = v[0] > v[1] ? v[0] : v[1];
	if (v[2] > max)
		max = v[2];
	if (!(max > 1e-32)) {
		memset(p, 0, 4);
		return;
	}
	int e;
	double frac = frexp(max, &e); /* max = frac * 2^e, frac in [0.5, 1) */
	if (e > 127) {                /* beyond the largest value: clamp */
		p[0] = p[1] = p[2] = 255;
		p[3] = 255;
		return;
	}
	double d = frac * 256.0 / max;
	if (round && frac * 256.0 + 0.5 >= 256.0) {
		/* the largest would round to 256: one exponent up, 128 */
		if (++e > 127) {
			p[0] = p[1] = p[2] = 255;
			p[3] = 255;
			return;
		}
		d *= 0.5;
	}
	for (int i = 0; i < 3; i++) {
		double m = v[i] * d + (round ? 0.5 : 0);
		p[i] = (unsigned char)(m >= 255.0 ? 255 : m);
	}
	p[3] = (unsigned char)(e + 128);
}

/* reads one header line (without the newline) into buf; -1 at end of file */
static int
read_line(FILE *f, char *buf, size_t size, size_t *total, const char *path)
{
	size_t n = 0;
	int c;
	while ((c = getc(f)) != EOF && c != '\n') {
		if (++*total > HEADER_MAX)
			mb_die("%s: RGBE header longer than %d bytes", path, HEADER_MAX);
		if (n + 1 < size)
			buf[n++] = (char)c;
	}
	buf[n] = '\0';
	if (c == EOF && n == 0)
		return -1;
	return 0;
}

static _Noreturn void
truncated(FILE *f, const char *path, int row, int height)
{
	int err = ferror(f);
	fclose(f);
	if (err)
		mb_die("%s: read error in row %d:", path, row);
	mb_die("%s: truncated in row %d of %d", path, row, height);
}

/* Flat scanline whose first pixel was already read, with Radiance's old
 * run-length scheme: a pixel 1 1 1 n repeats the previous one n << shift
 * times, successive such pixels making a longer count. */
static void
read_flat(FILE *f, unsigned char *line, int width, int have_first, const char *path, int row,
	int height)
{
	int x = have_first ? 1 : 0, shift = 0;
	while (x < width) {
		unsigned char *p = line + 4 * x;
		if (fread(p, 1, 4, f) != 4)
			truncated(f, path, row, height);
		if (p[0] == 1 && p[1] == 1 && p[2] == 1) {
			if (x == 0 || shift > 24) {
				fclose(f);
				mb_die("%s: bad run in row %d", path, row);
			}
			long count = (long)p[3] << shift;
			if (count > width - x) {
				fclose(f);
				mb_die("%s: run overflows row %d", path, row);
			}
			for (long i = 0; i < count; i++, x++)
				memcpy(line + 4 * x, line + 4 * (x - 1), 4);
			shift += 8;
		} else {
			x++;
			shift = 0;
		}
	}
}

static void
read_rle(FILE *f, unsigned char *line, int width, const char *path, int row, int height)
{
	for (int comp = 0; comp < 4; comp++) {
		int x = 0;
		while (x < width) {
			int count = getc(f);
			if (count == EOF)
				truncated(f, path, row, height);
			if (count > 128) {
				count -= 128;
				int value = getc(f);
				if (value == EOF)
					truncated(f, path, row, height);
				if (count > width - x) {
					fclose(f);
					mb_die("%s: run overflows row %d", path, row);
				}
				for (int i = 0; i < count; i++)
					line[4 * x++ + comp] = (unsigned char)value;
			} else {
				if (count == 0 || count > width - x) {
					fclose(f);
					mb_die("%s: bad run length in row %d", path, row);
				}
				for (int i = 0; i < count; i++) {
					int value = getc(f);
					if (value == EOF)
						truncated(f, path, row, height);
					line[4 * x++ + comp] = (unsigned char)value;
				}
			}
		}
	}
}

/* One scanline into line: run-length encoded where the width allows and the
 * row says so, flat otherwise. */
static void
read_row(FILE *f, unsigned char *line, int width, const char *path, int y, int height)
{
	if (width < RLE_MIN_WIDTH || width > RLE_MAX_WIDTH) {
		read_flat(f, line, width, 0, path, y, height);
		return;
	}
	if (fread(line, 1, 4, f) != 4)
		truncated(f, path, y, height);
	if (line[0] == 2 && line[1] == 2 && !(line[2] & 0x80)) {
		if ((line[2] << 8 | line[3]) != width) {
			fclose(f);
			mb_die("%s: row %d has length %d, not %d", path, y, line[2] << 8 | line[3],
				width);
		}
		read_rle(f, line, width, path, y, height);
	} else {
		read_flat(f, line, width, 1, path, y, height);
	}
}

void
mb_rgbe_load(const char *path, struct mb_image *img)
{
	FILE *f = mb_fopen(path, "rb", NULL);
	char line[4096];
	size_t total = 0;
	double half = floor_mantissas() ? 0 : 0.5;
	/* the other lines, as they stand, for img->history (within the
	 * header's HEADER_MAX bytes) */
	char *hist = NULL, *software = NULL;
	size_t hlen = 0;
	if (read_line(f, line, sizeof line, &total, path) < 0 ||
		(strcmp(line, "#?RADIANCE") != 0 && strcmp(line, "#?RGBE") != 0)) {
		fclose(f);
		mb_die("%s: not a Radiance RGBE picture (no #?RADIANCE line)", path);
	}
	double exposure = 1.0;
	for (;;) {
		if (read_line(f, line, sizeof line, &total, path) < 0) {
			fclose(f);
			mb_die("%s: truncated RGBE header", path);
		}
		if (line[0] == '\0')
			break;
		if (strncmp(line, "FORMAT=", 7) == 0) {
			const char *fmt = line + 7;
			size_t n = strcspn(fmt, " \t\r");
			if (strncmp(fmt, "32-bit_rle_xyze", 15) == 0 && n == 15) {
				fclose(f);
				mb_die("%s: XYZE pictures are not supported (only "
				       "FORMAT=32-bit_rle_rgbe)",
					path);
			}
			if (!(n == 15 && strncmp(fmt, "32-bit_rle_rgbe", 15) == 0)) {
				fclose(f);
				mb_die("%s: unknown picture format '%.*s'", path, (int)n, fmt);
			}
		} else if (strncmp(line, "EXPOSURE=", 9) == 0) {
			char *end;
			errno = 0;
			double e = strtod(line + 9, &end);
			while (*end == ' ' || *end == '\t' || *end == '\r')
				end++;
			if (end == line + 9 || *end || errno || !(e > 0) || !isfinite(e)) {
				fclose(f);
				mb_die("%s: bad EXPOSURE '%s'", path, line + 9);
			}
			exposure *= e; /* successive EXPOSURE keys multiply */
		} else if (strncmp(line, "SOFTWARE=", 9) == 0) {
			free(software);
			software = mb_strdup(line + 9 + strspn(line + 9, " \t"));
		} else {
			size_t n = strlen(line);
			hist = mb_realloc(hist, hlen + n + 2);
			if (hlen)
				hist[hlen++] = '\n';
			memcpy(hist + hlen, line, n + 1);
			hlen += n;
		}
	}
	if (read_line(f, line, sizeof line, &total, path) < 0) {
		fclose(f);
		mb_die("%s: no resolution line", path);
	}
	long long height, width;
	char tail;
	if (sscanf(line, "-Y %lld +X %lld %c", &height, &width, &tail) != 2) {
		fclose(f);
		mb_die("%s: resolution line '%.60s' not supported (only -Y height +X width)", path,
			line);
	}
	mb_image_check_size(path, width, height, 3);
	/* 1/EXPOSURE scales every pixel: out of this range it makes the
	 * picture's values overflow to infinity or vanish into zero in float */
	double scale = 1.0 / exposure;
	if (!(scale >= SCALE_MIN && scale <= SCALE_MAX)) {
		fclose(f);
		mb_die("%s: EXPOSURE %g is out of range (1/EXPOSURE must lie within 2^-40 and "
		       "2^40)",
			path, exposure);
	}
	unsigned char *scan = mb_mallocarray((size_t)width, 4);
	/* A run-length row of 2076 bytes stands for 32767 pixels, an old-style
	 * one of 12 bytes for any width: what a file's size allows is no bound.
	 * So the rows are first read through and checked, holding one row, and
	 * only a picture found whole gets its pixels. */
	off_t data = ftello(f);
	if (data < 0) {
		fclose(f);
		mb_die("%s: cannot seek in the picture:", path);
	}
	for (int y = 0; y < height; y++)
		read_row(f, scan, (int)width, path, y, (int)height);
	if (fseeko(f, data, SEEK_SET) != 0) {
		fclose(f);
		mb_die("%s: cannot seek in the picture:", path);
	}
	mb_image_alloc_names(img, (int)width, (int)height, 3, NULL);
	img->history = hist;
	img->software = software;
	mb_mem_admit(mb_image_bytes(img));
	img->pixels = mb_mallocarray((size_t)width * (size_t)height, 3 * sizeof *img->pixels);
	img->bits = 8;
	for (int y = 0; y < height; y++) {
		read_row(f, scan, (int)width, path, y, (int)height);
		float *out = img->pixels + (size_t)y * (size_t)width * 3;
		for (int x = 0; x < width; x++) {
			rgbe_to_float(scan + 4 * x, out + 3 * x, half);
			for (int c = 0; c < 3; c++) {
				double v = out[3 * x + c] * scale;
				if (!(v <= FLT_MAX)) {
					fclose(f);
					mb_die("%s: pixel %d, %d overflows float after dividing "
					       "out "
					       "EXPOSURE %g",
						path, x, y, exposure);
				}
				out[3 * x + c] = (float)v;
			}
		}
	}
	free(scan);
	fclose(f);
}


struct mb_image_backend {
	FILE *f;
	char *tmp, *path;
	int width, channels;
	int round; /* MB_RGBE_MANTISSA=floor: rounded mantissas */
	unsigned char *scan, *packed;
};

static _Noreturn void
write_failed(struct mb_image_backend *b)
{
	int saved = errno;
	fclose(b->f);
	unlink(b->tmp);
	errno = saved;
	mb_die("%s: write error:", b->path);
}

/* The history as header lines (mb-image.h, struct mb_image_opts): blank
 * lines left out (one would end the header), a line that looks like a
 * variable indented by a tab, and lines beyond what the reader takes of a
 * header (HEADER_MAX) counted in a last line instead. */
static void
write_history(struct mb_image_backend *b, const char *history)
{
	size_t used = 64, left_out = 0; /* the magic, SOFTWARE=, FORMAT=, resolution */
	for (const char *p = history; p && *p;) {
		size_t n = strcspn(p, "\n");
		const char *line = p;
		p += n + (p[n] == '\n');
		while (n && line[n - 1] == '\r')
			n--;
		if (n == 0)
			continue;
		if (used + n + 2 + 32 > HEADER_MAX) {
			left_out++;
			continue;
		}
		size_t key = strspn(
			line, "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_0123456789");
		int variable = key > 0 && key < n && line[key] == '=';
		if (fprintf(b->f, "%s%.*s\n", variable ? "\t" : "", (int)n, line) < 0)
			write_failed(b);
		used += n + 2;
	}
	if (left_out && fprintf(b->f, "[%zu more lines]\n", left_out) < 0)
		write_failed(b);
}

struct mb_image_backend *
mb_rgbe_open(const char *tmp, const char *path, int width, int height, int channels,
	const char *const *names, const struct mb_image_opts *opts)
{
	(void)names; /* RGBE has no channel names */
	if (channels != 1 && channels != 3)
		mb_die("%s: RGBE pictures hold 3 channels (or 1, written as grey), not %d", path,
			channels);
	struct mb_image_backend *b = mb_calloc(1, sizeof *b);
	b->tmp = mb_strdup(tmp);
	b->path = mb_strdup(path);
	b->width = width;
	b->channels = channels;
	b->scan = mb_mallocarray((size_t)width, 4);
	/* worst case of the encoding: a count byte for every 128 literals */
	b->packed = mb_mallocarray((size_t)width + width / 128 + 2, 4);
	b->f = mb_fopen(tmp, "wb", NULL);
	b->round = floor_mantissas();
	if (fprintf(b->f, "#?RADIANCE\nSOFTWARE=mb %s\n", MB_VERSION) < 0)
		write_failed(b);
	write_history(b, opts->history);
	if (fprintf(b->f, "FORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n", height, width) < 0)
		write_failed(b);
	return b;
}

/* One component of a scanline in new-style run-length encoding: runs of at
 * least MINRUN equal bytes become (128 + n, byte), the rest literal blocks of
 * at most 128 bytes. */
#define MINRUN 4
static size_t
encode_component(const unsigned char *scan, int width, int comp, unsigned char *out)
{
	size_t n = 0;
	int x = 0;
	while (x < width) {
		/* find the next run of MINRUN or more */
		int run_start = x, run_len = 0;
		while (run_start < width) {
			run_len = 1;
			while (run_start + run_len < width && run_len < 127 &&
				scan[4 * (run_start + run_len) + comp] ==
					scan[4 * run_start + comp])
				run_len++;
			if (run_len >= MINRUN)
				break;
			run_start += run_len;
		}
		if (run_start >= width)
			run_len = 0;
		/* literals before it */
		while (x < run_start) {
			int count = run_start - x > 128 ? 128 : run_start - x;
			out[n++] = (unsigned char)count;
			for (int i = 0; i < count; i++)
				out[n++] = scan[4 * x++ + comp];
		}
		if (run_len >= MINRUN) {
			out[n++] = (unsigned char)(128 + run_len);
			out[n++] = scan[4 * run_start + comp];
			x += run_len;
		}
	}
	return n;
}

void
mb_rgbe_rows(struct mb_image_backend *b, const float *rows, int nrows)
{
	int w = b->width;
	for (int y = 0; y < nrows; y++) {
		const float *row = rows + (size_t)y * (size_t)w * (size_t)b->channels;
		for (int x = 0; x < w; x++) {
			float rgb[3];
			const float *p = row + (size_t)x * (size_t)b->channels;
			rgb[0] = p[0];
			rgb[1] = b->channels == 3 ? p[1] : p[0];
			rgb[2] = b->channels == 3 ? p[2] : p[0];
			float_to_rgbe(rgb, b->scan + 4 * x, b->round);
		}
		if (w < RLE_MIN_WIDTH || w > RLE_MAX_WIDTH) {
			if (fwrite(b->scan, 4, (size_t)w, b->f) != (size_t)w)
				write_failed(b);
			continue;
		}
		unsigned char lead[4] = { 2, 2, (unsigned char)(w >> 8),
			(unsigned char)(w & 0xff) };
		if (fwrite(lead, 1, 4, b->f) != 4)
			write_failed(b);
		for (int comp = 0; comp < 4; comp++) {
			size_t n = encode_component(b->scan, w, comp, b->packed);
			if (fwrite(b->packed, 1, n, b->f) != n)
				write_failed(b);
		}
	}
}

void
mb_rgbe_close(struct mb_image_backend *b, int finish)
{
	if (finish) {
		if (fflush(b->f) != 0 || ferror(b->f))
			write_failed(b);
		if (fclose(b->f) != 0) {
			unlink(b->tmp);
			mb_die("%s: write error:", b->path);
		}
	} else {
		fclose(b->f);
	}
	free(b->scan);
	free(b->packed);
	free(b->tmp);
	free(b->path);
	free(b);
}
