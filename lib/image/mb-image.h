/*
 * mb-image.h - images in and out: OpenEXR (the output format of record),
 * TIFF (camera input, previews) and Radiance RGBE .hdr (light probes).
 *
 * Layer image (lib/image), above core: photographs, maps and light probes in
 * and out.  image.c picks the format by magic or name and checks sizes before
 * allocating; exr.c, tiff.c and rgbe.c are the back ends.  It knows nothing
 * of streams (mb-cat converts between the two).
 *
 * In memory an image is float32 (or, through mb_image_load_codes, a camera's
 * integer samples), channels interleaved, rows top to bottom.
 * Readers load the whole image (photos and maps are inputs, not streams),
 * but only what the file can hold: each checks the claims of its header,
 * strips, tiles or chunks against the bytes present before it allocates,
 * and grows the pixels as rows arrive (mb(7), ENVIRONMENT);
 * writers take rows in order so that a spatial stream can be converted
 * without holding more than a block of rows.
 */
#ifndef MB_IMAGE_H
#define MB_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#define MB_IMAGE_MAX_CHANNELS 64
#define MB_IMAGE_MAX_DIM (1 << 18)
#define MB_IMAGE_MAX_PIXELS ((size_t)1 << 30)

enum mb_image_format { MB_IMG_UNKNOWN, MB_IMG_EXR, MB_IMG_TIFF, MB_IMG_RGBE };

struct mb_image {
	int width, height, channels;
	char **names;  /* channels names ("R", "G", "B", "key.0", ...) */
	float *pixels; /* width * height * channels */
	/* TIFF only, when present in the file: EXIF ExposureTime in seconds, else 0 */
	double exposure_time;
	int bits; /* bits per sample in the file read (8, 16, 32; 16 for EXR half) */
	/* mb_image_load_codes of an 8- or 16-bit integer TIFF: its samples as
	 * they are in the file, interleaved (pixels is then NULL); else NULL */
	uint16_t *codes;
	/* what the file says made it, NUL-terminated, NULL when it says
	 * nothing: history is EXR's mbHistory attribute, TIFF's
	 * ImageDescription, or an RGBE header's other lines (its history and
	 * variables but FORMAT, EXPOSURE and SOFTWARE, one a line, as they
	 * stand);
	 * software EXR's software, TIFF's Software, RGBE's SOFTWARE= */
	char *history, *software;
};

#define MB_IMAGE_NO_COMPRESSION (-1)

/* Options of a writer; zero-initialised means the defaults. */
struct mb_image_opts {
	int bits; /* TIFF: 8, 16 or 32 (float); EXR: 16 (half) or 32 (float); default 32 (8 for TIFF previews if set) */
	/* EXR: 1 zip, 2 piz; TIFF: 1 deflate; 0 (zeroed) is the default, zip or
	 * deflate; MB_IMAGE_NO_COMPRESSION stores raw. */
	int compression;
	int tiled;            /* EXR only: write tiles of 64x64 (for tests of the tiled reader) */
	int uint_channels;    /* EXR only: write as UINT channels (values rounded); for tests */
	double exposure_time; /* TIFF only: EXIF ExposureTime in seconds; 0 = none */
	/* EXR: the string attribute mbHistory (every file also gets
	 * chromaticities, Rec. 709 / D65, and software "mb VERSION"); TIFF:
	 * ImageDescription; RGBE: header lines after SOFTWARE=mb VERSION, one
	 * a line of the history, a line that looks like a variable (KEY=...)
	 * indented by a tab so that no reader takes it for the picture's own
	 * EXPOSURE= or FORMAT=.  NULL: none.  At most MB_IMAGE_HISTORY_MAX
	 * bytes (mbs_history_text makes one from a stream header). */
	const char *history;
	/* EXR: chunks compressed on up to this many threads (0: one); the
	 * file is the same for any count */
	int threads;
};
#define MB_IMAGE_HISTORY_MAX 65000

/* The format of a path: by its first bytes when it exists, else by extension
 * (.exr, .tif/.tiff, .hdr/.pic/.rgbe); by_magic: by the first bytes only
 * (MB_IMG_UNKNOWN for a file that is no image, or none). */
enum mb_image_format mb_image_format_of(const char *path);
enum mb_image_format mb_image_format_by_magic(const char *path);
enum mb_image_format mb_image_format_by_name(const char *path);

/* Loads an image, dying with "prog: path: reason" on any problem.  EXR: float,
 * half and uint channels, scanline and tiled, any channel count.  TIFF: 8/16-
 * bit unsigned integer and 32-bit float, strips and tiles, 1-4 channels,
 * contiguous or separate planes; integer samples scale to [0, 1].  RGBE: flat
 * and run-length encoded scanlines, -Y +X orientation; the EXPOSURE key is
 * divided out; a mantissa m of exponent e reads as (m + 1/2) 2^(e - 136),
 * Radiance's convention, or m 2^(e - 136) when MB_RGBE_MANTISSA=floor (see
 * lib/image/rgbe.c, mb(7)).  Channel names: EXR's own; TIFF and RGBE get Y, YA, R G B,
 * R G B A.  A file that claims more than its bytes can hold is refused before
 * its pixels are allocated, and so is an image over MB_MEM_LIMIT. */
void mb_image_load(const char *path, struct mb_image *img);
/* The same, except that an 8- or 16-bit unsigned integer TIFF keeps its
 * samples as the integers they are, in img->codes, with no float copy (a
 * camera's bracket: mb-hdr); other images load as floats into pixels. */
void mb_image_load_codes(const char *path, struct mb_image *img);
void mb_image_free(struct mb_image *img);
/* Allocates pixels and names for a width x height x channels image.  Names
 * may be NULL (then Y / Y A / R G B / R G B A / c0 c1 ... by count). */
void
mb_image_alloc(struct mb_image *img, int width, int height, int channels, const char *const *names);
/* For readers that allocate as data arrives: the size and names only
 * (pixels NULL); then mb_image_hold_rows grows pixels to at least rows rows
 * (new rows zeroed), *held counting the rows held (0 at first).  A reader
 * that has read every row holds exactly the image. */
void mb_image_alloc_names(
	struct mb_image *img, int width, int height, int channels, const char *const *names);
void mb_image_hold_rows(struct mb_image *img, int *held, int rows);
/* The same for codes (mb_image_load_codes). */
void mb_image_hold_code_rows(struct mb_image *img, int *held, int rows);
/* The bytes of the image's pixels, for mb_mem_admit. */
size_t mb_image_bytes(const struct mb_image *img);

/* Bilinear lookup of an equirectangular (latitude-longitude) map in the
 * direction d: +z up (the top row is the zenith), azimuth from +x, wrapping
 * in azimuth and clamped at the poles.  ch names the map's channels for R, G,
 * B; NULL takes channels 0, 1, 2 (or 0 for all three in a one-channel map). */
void mb_image_equirect(const struct mb_image *img, const int *ch, const double d[3], double rgb[3]);

/* Row-ordered writer (fmt MB_IMG_UNKNOWN: by the path's extension).  Rows go
 * to path.tmpPID beside the target, one chunk of rows buffered at most; EXR
 * writes channels sorted by name as the format requires, the rows given keep
 * the caller's order.  TIFF takes 1 to 4 channels, RGBE 3 (or 1, as grey). */
struct mb_image_writer;
struct mb_image_writer *mb_image_writer_open(const char *path, enum mb_image_format fmt, int width,
	int height, int channels, const char *const *names, const struct mb_image_opts *opts);
/* Writes nrows rows (width * channels floats each), continuing where the
 * last call stopped. */
void mb_image_writer_rows(struct mb_image_writer *w, const float *rows, int nrows);
/* Checks that every row was written, closes and renames the file into place
 * (a failed run leaves no file that looks complete). */
void mb_image_writer_close(struct mb_image_writer *w);
/* The whole image at once, format from the path's extension. */
void mb_image_save(const char *path, const struct mb_image *img, const struct mb_image_opts *opts);

/*
 * The back ends behind the functions above, one file each (lib/image/exr.c,
 * lib/image/tiff.c, lib/image/rgbe.c).  Not for the tools: image.c checks sizes, picks the
 * format, writes to a temporary name and renames.  A back-end writer writes
 * tmp (path is for messages), takes rows in order, and on abort releases
 * everything without finishing the file (image.c then removes tmp).
 */
struct mb_image_backend;
void mb_exr_load(const char *path, struct mb_image *img);
void mb_tiff_load(const char *path, struct mb_image *img);
void mb_tiff_load_codes(const char *path, struct mb_image *img);
void mb_rgbe_load(const char *path, struct mb_image *img);
struct mb_image_backend *mb_exr_open(const char *tmp, const char *path, int width, int height,
	int channels, const char *const *names, const struct mb_image_opts *opts);
struct mb_image_backend *mb_tiff_open(const char *tmp, const char *path, int width, int height,
	int channels, const char *const *names, const struct mb_image_opts *opts);
struct mb_image_backend *mb_rgbe_open(const char *tmp, const char *path, int width, int height,
	int channels, const char *const *names, const struct mb_image_opts *opts);
void mb_exr_rows(struct mb_image_backend *b, const float *rows, int nrows);
void mb_tiff_rows(struct mb_image_backend *b, const float *rows, int nrows);
void mb_rgbe_rows(struct mb_image_backend *b, const float *rows, int nrows);
/* finish != 0: complete the file; 0: abandon it.  Frees b either way. */
void mb_exr_close(struct mb_image_backend *b, int finish);
void mb_tiff_close(struct mb_image_backend *b, int finish);
void mb_rgbe_close(struct mb_image_backend *b, int finish);
/* The tags that say what a TIFF pixel is: size, samples per pixel (2 and 4
 * with an unassociated alpha), bits (32: float), planar configuration (1
 * contiguous, 2 separate; the writer's is 1, the tests write 2 to read).
 * struct tiff is libtiff's TIFF. */
struct tiff;
void
mb_tiff_set_layout(struct tiff *tif, int width, int height, int channels, int bits, int planar);
/* The checks every reader makes before allocating: 0 when the size is
 * within the limits, else -1 with the reason in why ("image size ...");
 * mb_image_check_size dies "path: reason".  The first is for a reader that
 * must release a library's handle before it dies. */
int
mb_image_size_check(long long width, long long height, long long channels, char *why, size_t size);
void mb_image_check_size(const char *path, long long width, long long height, long long channels);

#endif
