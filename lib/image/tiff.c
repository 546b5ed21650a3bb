/* tiff.c - TIFF through libtiff: 8/16-bit unsigned and 32-bit float samples,
 * strips or tiles, contiguous or separate planes; the EXIF ExposureTime of
 * camera brackets read and written.
 *
 * libtiff reports through handlers: ours are installed per file (TIFFOpenExt),
 * an error becomes one "path: reason" line and the end of the program (a
 * half-written temporary file is removed first), warnings are dropped.
 * While reading, the handler only records the first error and libtiff's
 * call returns its failure: the reader then releases the TIFF and its
 * buffers and dies (read_fail).  Dying inside the handler would jump over
 * libtiff's own clean-up, and nothing would close the TIFF: in a process
 * that goes on after a death (the fuzz harness, tests/fuzz/fuzz.c) each bad
 * file leaked libtiff's state.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <tiffio.h>

#include "core/mb-core.h"
#include "image/mb-image.h"

struct handler_data {
	const char *path;
	const char *tmp; /* removed on error while writing */
	int fd;
	int io_errno; /* of the last failed read or write: libtiff's messages omit it */
	int reading;
	char msg[512]; /* reading: libtiff's first error, "" while none */
};

static int
on_error(TIFF *tif, void *user, const char *module, const char *fmt, va_list ap)
{
	(void)tif, (void)module;
	struct handler_data *h = user;
	char msg[512];
	int n = vsnprintf(msg, sizeof msg, fmt, ap);
	if (h->io_errno && n >= 0 && (size_t)n < sizeof msg)
		snprintf(msg + n, sizeof msg - (size_t)n, ": %s", strerror(h->io_errno));
	for (char *p = msg; *p; p++)
		if (*p == '\n' || *p == '\r')
			*p = ' ';
	if (h->reading) {
		if (!h->msg[0])
			snprintf(h->msg, sizeof h->msg, "%s", msg);
		return 1; /* handled: libtiff's own print is not wanted */
	}
	if (h->tmp)
		unlink(h->tmp);
	mb_die("%s: TIFF: %s", h->path, msg);
}

static int
on_warning(TIFF *tif, void *user, const char *module, const char *fmt, va_list ap)
{
	(void)tif, (void)user, (void)module, (void)fmt, (void)ap;
	return 1; /* handled: libtiff's warnings are noise for us */
}

/* libtiff's file access through our descriptor, so that the reason a read
 * or write failed (a full disk, a file size limit) reaches the message */
static tmsize_t
io_read(thandle_t user, void *buf, tmsize_t size)
{
	struct handler_data *h = user;
	tmsize_t done = 0;
	while (done < size) {
		ssize_t n = read(h->fd, (char *)buf + done, (size_t)(size - done));
		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0) {
			h->io_errno = errno;
			return -1;
		}
		if (n == 0)
			break;
		done += n;
	}
	return done;
}

static tmsize_t
io_write(thandle_t user, void *buf, tmsize_t size)
{
	struct handler_data *h = user;
	tmsize_t done = 0;
	while (done < size) {
		ssize_t n = write(h->fd, (const char *)buf + done, (size_t)(size - done));
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0) {
			h->io_errno = n < 0 ? errno : ENOSPC;
			return -1;
		}
		done += n;
	}
	return done;
}

static toff_t
io_seek(thandle_t user, toff_t offset, int whence)
{
	struct handler_data *h = user;
	off_t at = lseek(h->fd, (off_t)offset, whence);
	if (at < 0) {
		h->io_errno = errno;
		return (toff_t)-1;
	}
	return (toff_t)at;
}

static int
io_close(thandle_t user)
{
	struct handler_data *h = user;
	int rc = h->fd >= 0 ? close(h->fd) : 0;
	h->fd = -1;
	return rc;
}

static toff_t
io_size(thandle_t user)
{
	struct handler_data *h = user;
	struct stat st;
	return fstat(h->fd, &st) == 0 ? (toff_t)st.st_size : 0;
}

static int
io_map(thandle_t user, void **base, toff_t *size)
{
	(void)user, (void)base, (void)size;
	return 0; /* no mapping: libtiff reads */
}

static void
io_unmap(thandle_t user, void *base, toff_t size)
{
	(void)user, (void)base, (void)size;
}

static TIFF *
open_tiff(const char *name, const char *mode, struct handler_data *h)
{
	TIFFOpenOptions *o = TIFFOpenOptionsAlloc();
	if (!o)
		mb_die("%s: out of memory", h->path);
	TIFFOpenOptionsSetErrorHandlerExtR(o, on_error, h);
	TIFFOpenOptionsSetWarningHandlerExtR(o, on_warning, h);
	/* libtiff's own buffers (a strip's compressed bytes, its directory)
	 * under the same ceiling as ours */
	size_t limit = mb_mem_limit();
	if (limit)
		TIFFOpenOptionsSetMaxSingleMemAlloc(
			o, limit > (size_t)INT64_MAX ? INT64_MAX : (tmsize_t)limit);
	h->fd = mode[0] == 'r' ? open(name, O_RDONLY)
			       : open(name, O_RDWR | O_CREAT | O_TRUNC, 0666);
	if (h->fd < 0) {
		TIFFOpenOptionsFree(o);
		mb_die("%s:", name);
	}
	TIFF *tif = TIFFClientOpenExt(
		name, mode, h, io_read, io_write, io_seek, io_close, io_size, io_map, io_unmap, o);
	TIFFOpenOptionsFree(o);
	if (!tif) {
		io_close(h);
		if (h->msg[0])
			mb_die("%s: TIFF: %s", h->path, h->msg);
		mb_die("%s: cannot open as TIFF", h->path);
	}
	return tif;
}

/* ---- reading ---- */

struct reader {
	struct handler_data h;
	TIFF *tif;
	unsigned char *buf;   /* a strip's or tile's samples */
	struct mb_image *img; /* once its names are allocated */
};

/* what the load holds, released (libtiff's descriptor is closed with it) */
static void
release(struct reader *r)
{
	if (r->tif)
		TIFFClose(r->tif);
	r->tif = NULL;
	free(r->buf);
	r->buf = NULL;
	if (r->img)
		mb_image_free(r->img);
	r->img = NULL;
}

/* A failed load: libtiff's first error if it reported one, else the
 * message fmt makes (with strerror when it ends in ':', as mb_die's),
 * after everything is released. */
static _Noreturn void __attribute__((format(printf, 2, 3)))
read_fail(struct reader *r, const char *fmt, ...)
{
	int saved = errno;
	char msg[1024];
	if (r->h.msg[0]) {
		snprintf(msg, sizeof msg, "%s: TIFF: %s", r->h.path, r->h.msg);
	} else {
		va_list ap;
		va_start(ap, fmt);
		int n = vsnprintf(msg, sizeof msg, fmt, ap);
		va_end(ap);
		size_t len = strlen(fmt);
		if (n >= 0 && (size_t)n < sizeof msg && len && fmt[len - 1] == ':')
			snprintf(msg + n, sizeof msg - (size_t)n, " %s", strerror(saved));
	}
	release(r);
	mb_die("%s", msg);
}

/* dies (released) when libtiff reported an error since the last look:
 * after the calls whose failure libtiff says only through its handler */
static void
read_check(struct reader *r)
{
	if (r->h.msg[0])
		read_fail(r, "%s", r->h.msg);
}

/* mb_mem_admit after the release, when n is over the ceiling */
static void
read_admit(struct reader *r, size_t n)
{
	size_t limit = mb_mem_limit();
	if (limit && n > limit) {
		release(r);
		mb_mem_admit(n);
	}
}

static float
sample_value(const unsigned char *buf, size_t i, int bits)
{
	switch (bits) {
	case 8: return buf[i] * (1.0f / 255.0f);
	case 16: {
		uint16_t v;
		memcpy(&v, buf + 2 * i, 2);
		return v * (1.0f / 65535.0f);
	}
	default: {
		float v;
		memcpy(&v, buf + 4 * i, 4);
		return v;
	}
	}
}

/* n samples from sample src of a decoded row, tile row or plane to the
 * image's sample at, then every step-th: as they are (codes) or as floats
 * scaled to [0, 1] */
static void
put_samples(struct mb_image *img, int codes, size_t at, size_t step, const unsigned char *buf,
	size_t src, size_t n, int bits)
{
	if (codes && bits == 8 && step == 1) {
		uint16_t *d = img->codes + at;
		for (size_t i = 0; i < n; i++)
			d[i] = buf[src + i];
	} else if (codes && bits == 8) {
		uint16_t *d = img->codes + at;
		for (size_t i = 0; i < n; i++)
			d[i * step] = buf[src + i];
	} else if (codes) {
		uint16_t *d = img->codes + at;
		for (size_t i = 0; i < n; i++)
			memcpy(&d[i * step], buf + 2 * (src + i), 2);
	} else {
		float *d = img->pixels + at;
		for (size_t i = 0; i < n; i++)
			d[i * step] = sample_value(buf, src + i, bits);
	}
}

/* The most decoding can make of a byte, by compression: none copies it;
 * PackBits repeats one byte 128 times from 2; an LZW code of 9 to 12 bits
 * stands for at most 4096 bytes; deflate's longest match, 258 bytes, costs 2
 * bits at best (1032:1).  Whatever else libtiff decodes (JPEG, LZMA, ZSTD,
 * ...) is allowed 2^16, with the memory ceiling behind it. */
static double
max_ratio(uint16_t compression)
{
	switch (compression) {
	case COMPRESSION_NONE: return 1;
	case COMPRESSION_PACKBITS: return 64;
	case COMPRESSION_LZW: return 4096 * 8.0 / 9;
	case COMPRESSION_ADOBE_DEFLATE:
	case COMPRESSION_DEFLATE: return 1032;
	default: return 65536;
	}
}

/* A strip or tile may claim no more than its bytes in the file can decode
 * to, nor all of them together more than the whole file can (strips may
 * share their data); a tile no larger than the image, rounded up to the
 * 16 pixels tiles come in, or than the 256 x 256 writers use by default.
 * Checked before any pixel is allocated: a 174-byte file declared tiles of
 * 2^20 x 2^20 pixels, one of 327 bytes 32772 x 29955 RGB samples. */
static void
check_claims(struct reader *r, uint32_t width, uint32_t height)
{
	TIFF *tif = r->tif;
	const char *path = r->h.path;
	uint16_t compression = COMPRESSION_NONE;
	TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
	double ratio = max_ratio(compression);
	struct stat st;
	if (fstat(r->h.fd, &st) != 0)
		read_fail(r, "%s:", path);
	uint64_t file = (uint64_t)st.st_size;
	int tiled = TIFFIsTiled(tif);
	uint32_t tw = width, th = height;
	if (tiled) {
		if (!TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) ||
			!TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) || tw == 0 || th == 0)
			read_fail(r, "%s: tiled TIFF without tile size", path);
		uint64_t wmax = ((uint64_t)width + 15) / 16 * 16,
			 hmax = ((uint64_t)height + 15) / 16 * 16;
		if ((tw > wmax && tw > 256) || (th > hmax && th > 256))
			read_fail(r, "%s: tiles of %u x %u pixels for an image of %u x %u", path,
				tw, th, width, height);
	} else {
		uint32_t rps = height;
		TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rps);
		th = rps == 0 || rps > height ? height : rps;
	}
	uint32_t n = tiled ? TIFFNumberOfTiles(tif) : TIFFNumberOfStrips(tif);
	read_check(r);
	uint64_t *offsets = NULL, *counts = NULL;
	if (!TIFFGetField(tif, tiled ? TIFFTAG_TILEOFFSETS : TIFFTAG_STRIPOFFSETS, &offsets) ||
		!TIFFGetField(
			tif, tiled ? TIFFTAG_TILEBYTECOUNTS : TIFFTAG_STRIPBYTECOUNTS, &counts) ||
		!offsets || !counts || n == 0)
		read_fail(r, "%s: TIFF without %s offsets or byte counts", path,
			tiled ? "tile" : "strip");
	const char *what = tiled ? "tile" : "strip";
	uint32_t per_plane = (height + th - 1) / th;
	double total = 0;
	for (uint32_t i = 0; i < n; i++) {
		uint64_t decoded;
		if (tiled) {
			decoded = TIFFTileSize64(tif);
		} else {
			uint32_t first = i % per_plane * th;
			uint32_t rows = height - first < th ? height - first : th;
			decoded = TIFFVStripSize64(tif, rows);
		}
		read_check(r);
		if (decoded == 0)
			read_fail(r, "%s: bad %s size", path, what);
		uint64_t present = offsets[i] < file ? file - offsets[i] : 0;
		if (counts[i] < present)
			present = counts[i];
		/* 256: a compressed stream's own header and end */
		if ((double)decoded > ratio * (double)present + 256)
			read_fail(r,
				"%s: %s %u claims %llu bytes of samples from %llu in the file "
				"(compression %u expands at most %g:1)",
				path, what, i, (unsigned long long)decoded,
				(unsigned long long)present, compression, ratio);
		total += (double)decoded;
	}
	if (total > ratio * (double)file + 256.0 * n)
		read_fail(r,
			"%s: %.0f bytes of samples cannot come from a file of %llu bytes "
			"(compression %u expands at most %g:1)",
			path, total, (unsigned long long)file, compression, ratio);
}

static void
hold_rows(struct mb_image *img, int codes, int *held, int rows)
{
	if (codes)
		mb_image_hold_code_rows(img, held, rows);
	else
		mb_image_hold_rows(img, held, rows);
}

/* codes: 8- and 16-bit unsigned samples into img->codes, as they are */
static void
load(const char *path, struct mb_image *img, int codes)
{
	struct reader r = { .h = { .path = path, .fd = -1, .reading = 1 } };
	TIFF *tif = r.tif = open_tiff(path, "r", &r.h);
	uint32_t width = 0, height = 0;
	uint16_t spp = 1, bits = 1, format = SAMPLEFORMAT_UINT, planar = PLANARCONFIG_CONTIG,
		 photo = 0;
	if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width) ||
		!TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height))
		read_fail(&r, "%s: TIFF without image size", path);
	TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
	TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits);
	TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &format);
	TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &planar);
	if (!TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photo))
		photo = spp >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK;
	read_check(&r);
	char why[128];
	if (mb_image_size_check(width, height, spp, why, sizeof why))
		read_fail(&r, "%s: %s", path, why);
	if (spp > 4)
		read_fail(&r, "%s: %u samples per pixel (1 to 4 are supported)", path, spp);
	if (!((format == SAMPLEFORMAT_UINT && (bits == 8 || bits == 16)) ||
		    (format == SAMPLEFORMAT_IEEEFP && bits == 32)))
		read_fail(&r,
			"%s: %u-bit %s samples are not supported (8/16-bit unsigned, 32-bit float)",
			path, bits,
			format == SAMPLEFORMAT_IEEEFP        ? "float"
				: format == SAMPLEFORMAT_INT ? "signed"
							     : "unsigned");
	if (photo != PHOTOMETRIC_MINISBLACK && photo != PHOTOMETRIC_RGB)
		read_fail(&r, "%s: photometric interpretation %u is not supported (grey or RGB)",
			path, photo);
	if (planar != PLANARCONFIG_CONTIG && planar != PLANARCONFIG_SEPARATE)
		read_fail(&r, "%s: bad planar configuration %u", path, planar);

	check_claims(&r, width, height);
	mb_image_alloc_names(img, (int)width, (int)height, spp, NULL);
	r.img = img;
	codes = codes && format == SAMPLEFORMAT_UINT;
	read_admit(&r, codes ? mb_image_bytes(img) / sizeof(float) * sizeof(uint16_t)
			     : mb_image_bytes(img));
	int held = 0; /* rows of pixels allocated: they grow as the data comes */
	img->bits = bits;
	size_t nch = spp, bps = bits / 8;
	int planes = planar == PLANARCONFIG_SEPARATE ? spp : 1;
	size_t per_pixel = planar == PLANARCONFIG_SEPARATE ? 1 : nch;

	if (TIFFIsTiled(tif)) {
		uint32_t tw = 0, th = 0;
		if (!TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) ||
			!TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) || tw == 0 || th == 0)
			read_fail(&r, "%s: tiled TIFF without tile size", path);
		tmsize_t size = TIFFTileSize(tif);
		if (size <= 0 || (size_t)size < (size_t)tw * th * per_pixel * bps)
			read_fail(&r, "%s: bad tile size", path);
		read_admit(&r, (size_t)size);
		unsigned char *buf = r.buf = mb_malloc((size_t)size);
		for (int plane = 0; plane < planes; plane++)
			for (uint32_t ty = 0; ty < height; ty += th)
				for (uint32_t tx = 0; tx < width; tx += tw) {
					hold_rows(img, codes, &held,
						(int)(height - ty < th ? height : ty + th));
					if (TIFFReadTile(tif, buf, tx, ty, 0, (uint16_t)plane) <
							0 ||
						r.h.msg[0])
						read_fail(&r, "%s: cannot read the tile at %u, %u",
							path, tx, ty);
					uint32_t w = width - tx < tw ? width - tx : tw;
					uint32_t hgt = height - ty < th ? height - ty : th;
					for (uint32_t y = 0; y < hgt; y++) {
						size_t at = ((size_t)(ty + y) * width + tx) * nch;
						size_t src = (size_t)y * tw * per_pixel;
						if (planes > 1)
							put_samples(img, codes, at + (size_t)plane,
								nch, buf, src, w, bits);
						else
							put_samples(img, codes, at, 1, buf, src,
								(size_t)w * nch, bits);
					}
				}
	} else {
		tmsize_t size = TIFFScanlineSize(tif);
		if (size <= 0 || (size_t)size < (size_t)width * per_pixel * bps)
			read_fail(&r, "%s: bad scanline size", path);
		read_admit(&r, (size_t)size);
		unsigned char *buf = r.buf = mb_malloc((size_t)size);
		/* planes outer, rows inner: the order TIFFReadScanline can follow */
		for (int plane = 0; plane < planes; plane++)
			for (uint32_t y = 0; y < height; y++) {
				if (TIFFReadScanline(tif, buf, y, (uint16_t)plane) < 0 ||
					r.h.msg[0])
					read_fail(&r, "%s: cannot read row %u", path, y);
				hold_rows(img, codes, &held, (int)y + 1);
				size_t at = (size_t)y * width * nch;
				if (planes > 1)
					put_samples(img, codes, at + (size_t)plane, nch, buf, 0,
						width, bits);
				else
					put_samples(img, codes, at, 1, buf, 0, (size_t)width * nch,
						bits);
			}
	}
	free(r.buf);
	r.buf = NULL;

	/* what made it, before the EXIF directory replaces the image's */
	char *text = NULL;
	if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &text) && text)
		img->history = mb_strdup(text);
	text = NULL;
	if (TIFFGetField(tif, TIFFTAG_SOFTWARE, &text) && text)
		img->software = mb_strdup(text);
	/* EXIF last: reading its directory replaces the image's */
	toff_t exif;
	if (TIFFGetField(tif, TIFFTAG_EXIFIFD, &exif) && TIFFReadEXIFDirectory(tif, exif)) {
		/* rationals come back as float or double depending on the
		 * libtiff version: ask the field its size */
		const TIFFField *fld = TIFFFieldWithTag(tif, EXIFTAG_EXPOSURETIME);
		double t = 0;
		if (fld && TIFFFieldSetGetSize(fld) == 4) {
			float tf = 0;
			if (TIFFGetField(tif, EXIFTAG_EXPOSURETIME, &tf))
				t = tf;
		} else if (fld && TIFFFieldSetGetSize(fld) == 8) {
			if (!TIFFGetField(tif, EXIFTAG_EXPOSURETIME, &t))
				t = 0;
		}
		if (t > 0 && isfinite(t))
			img->exposure_time = t;
	}
	read_check(&r);
	TIFFClose(tif);
}

void
mb_tiff_load(const char *path, struct mb_image *img)
{
	load(path, img, 0);
}

void
mb_tiff_load_codes(const char *path, struct mb_image *img)
{
	load(path, img, 1);
}

/* ---- writing ---- */

struct mb_image_backend {
	struct handler_data h;
	char *tmp, *path;
	TIFF *tif;
	int width, channels, bits;
	int y;
	double exposure_time;
	unsigned char *row;
};

void
mb_tiff_set_layout(TIFF *tif, int width, int height, int channels, int bits, int planar)
{
	TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, (uint32_t)width);
	TIFFSetField(tif, TIFFTAG_IMAGELENGTH, (uint32_t)height);
	TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, (uint16_t)channels);
	TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, (uint16_t)bits);
	TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT,
		(uint16_t)(bits == 32 ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT));
	TIFFSetField(tif, TIFFTAG_PLANARCONFIG, (uint16_t)planar);
	TIFFSetField(tif, TIFFTAG_PHOTOMETRIC,
		(uint16_t)(channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK));
	if (channels == 2 || channels == 4) {
		uint16_t extra = EXTRASAMPLE_UNASSALPHA;
		TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, (uint16_t)1, &extra);
	}
}

struct mb_image_backend *
mb_tiff_open(const char *tmp, const char *path, int width, int height, int channels,
	const char *const *names, const struct mb_image_opts *opts)
{
	(void)names; /* TIFF samples are unnamed */
	if (channels > 4)
		mb_die("%s: TIFF images are written with 1 to 4 channels, not %d", path, channels);
	int bits = opts->bits ? opts->bits : 32;
	if (bits != 8 && bits != 16 && bits != 32)
		mb_die("%s: TIFF samples are 8, 16 or 32 (float) bits, not %d", path, bits);
	if (opts->compression != 0 && opts->compression != 1 &&
		opts->compression != MB_IMAGE_NO_COMPRESSION)
		mb_die("%s: unknown TIFF compression %d", path, opts->compression);
	struct mb_image_backend *b = mb_calloc(1, sizeof *b);
	b->tmp = mb_strdup(tmp);
	b->path = mb_strdup(path);
	b->h.path = b->path;
	b->h.tmp = b->tmp;
	b->width = width;
	b->channels = channels;
	b->bits = bits;
	b->exposure_time = opts->exposure_time > 0 ? opts->exposure_time : 0;
	b->row = mb_mallocarray((size_t)width * (size_t)channels, (size_t)bits / 8);
	TIFF *tif = b->tif = open_tiff(tmp, "w", &b->h);
	mb_tiff_set_layout(tif, width, height, channels, bits, PLANARCONFIG_CONTIG);
	TIFFSetField(tif, TIFFTAG_ORIENTATION, (uint16_t)ORIENTATION_TOPLEFT);
	if (opts->compression != MB_IMAGE_NO_COMPRESSION) {
		TIFFSetField(tif, TIFFTAG_COMPRESSION, (uint16_t)COMPRESSION_ADOBE_DEFLATE);
		/* differencing makes smooth images compress: bytewise for floats */
		TIFFSetField(tif, TIFFTAG_PREDICTOR,
			(uint16_t)(bits == 32 ? PREDICTOR_FLOATINGPOINT : PREDICTOR_HORIZONTAL));
	} else {
		TIFFSetField(tif, TIFFTAG_COMPRESSION, (uint16_t)COMPRESSION_NONE);
	}
	TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, TIFFDefaultStripSize(tif, 0));
	TIFFSetField(tif, TIFFTAG_SOFTWARE, "mb " MB_VERSION);
	if (opts->history && *opts->history)
		TIFFSetField(tif, TIFFTAG_IMAGEDESCRIPTION, opts->history);
	if (b->exposure_time > 0)
		TIFFSetField(tif, TIFFTAG_EXIFIFD, (toff_t)0); /* placed now, filled in at close */
	return b;
}

void
mb_tiff_rows(struct mb_image_backend *b, const float *rows, int nrows)
{
	size_t n = (size_t)b->width * (size_t)b->channels;
	for (int r = 0; r < nrows; r++) {
		const float *src = rows + (size_t)r * n;
		if (b->bits == 32) {
			memcpy(b->row, src, n * sizeof(float));
		} else {
			double max = b->bits == 8 ? 255.0 : 65535.0;
			for (size_t i = 0; i < n; i++) {
				double v = src[i] > 0 ? src[i] : 0.0; /* NaN too */
				v = v >= 1.0 ? max : floor(v * max + 0.5);
				if (b->bits == 8) {
					b->row[i] = (unsigned char)v;
				} else {
					uint16_t u = (uint16_t)v;
					memcpy(b->row + 2 * i, &u, 2);
				}
			}
		}
		if (TIFFWriteScanline(b->tif, b->row, (uint32_t)b->y, 0) < 0) {
			unlink(b->tmp);
			mb_die("%s: cannot write row %d", b->path, b->y);
		}
		b->y++;
	}
}

static void
write_exif(struct mb_image_backend *b)
{
	TIFF *tif = b->tif;
	uint64_t offset = 0;
	/* libtiff's way: finish the image directory, write the EXIF one as a
	 * custom directory, then go back and point the image's EXIFIFD at it */
	if (!TIFFWriteDirectory(tif) || TIFFCreateEXIFDirectory(tif) != 0 ||
		!TIFFSetField(tif, EXIFTAG_EXPOSURETIME, b->exposure_time) ||
		!TIFFWriteCustomDirectory(tif, &offset) || !TIFFSetDirectory(tif, 0) ||
		!TIFFSetField(tif, TIFFTAG_EXIFIFD, (toff_t)offset) || !TIFFWriteDirectory(tif)) {
		unlink(b->tmp);
		mb_die("%s: cannot write the EXIF directory", b->path);
	}
}

void
mb_tiff_close(struct mb_image_backend *b, int finish)
{
	if (finish && b->exposure_time > 0)
		write_exif(b);
	/* when abandoning, the flush of TIFFClose is wasted work on a file that
	 * image.c then removes */
	TIFFClose(b->tif);
	free(b->row);
	free(b->tmp);
	free(b->path);
	free(b);
}
