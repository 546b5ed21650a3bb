/* image.c - image formats by magic or name, allocation, and the row writer
 * that hides the three back ends (exr.c, tiff.c, rgbe.c) behind one interface. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "core/mb-core.h"
#include "image/mb-image.h"

enum mb_image_format
mb_image_format_by_name(const char *path)
{
	const char *dot = strrchr(path, '.');
	if (!dot || strchr(dot, '/'))
		return MB_IMG_UNKNOWN;
	dot++;
	if (strcasecmp(dot, "exr") == 0)
		return MB_IMG_EXR;
	if (strcasecmp(dot, "tif") == 0 || strcasecmp(dot, "tiff") == 0)
		return MB_IMG_TIFF;
	if (strcasecmp(dot, "hdr") == 0 || strcasecmp(dot, "pic") == 0 ||
		strcasecmp(dot, "rgbe") == 0)
		return MB_IMG_RGBE;
	return MB_IMG_UNKNOWN;
}

enum mb_image_format
mb_image_format_by_magic(const char *path)
{
	unsigned char magic[10];
	size_t n = 0;
	FILE *f = fopen(path, "rb");
	if (f) {
		n = fread(magic, 1, sizeof magic, f);
		fclose(f);
	}
	if (n >= 4 && magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 && magic[3] == 0x01)
		return MB_IMG_EXR;
	if (n >= 4 && (memcmp(magic, "II*\0", 4) == 0 || memcmp(magic, "MM\0*", 4) == 0))
		return MB_IMG_TIFF;
	if ((n >= 10 && memcmp(magic, "#?RADIANCE", 10) == 0) ||
		(n >= 6 && memcmp(magic, "#?RGBE", 6) == 0))
		return MB_IMG_RGBE;
	return MB_IMG_UNKNOWN;
}

enum mb_image_format
mb_image_format_of(const char *path)
{
	enum mb_image_format f = mb_image_format_by_magic(path);
	return f != MB_IMG_UNKNOWN ? f : mb_image_format_by_name(path);
}

int
mb_image_size_check(long long width, long long height, long long channels, char *why, size_t size)
{
	if (width < 1 || height < 1)
		snprintf(why, size, "image size %lld x %lld is empty or negative", width, height);
	else if (width > MB_IMAGE_MAX_DIM || height > MB_IMAGE_MAX_DIM)
		snprintf(why, size, "image size %lld x %lld exceeds the limit of %d a side", width,
			height, MB_IMAGE_MAX_DIM);
	/* both sides are below 2^18 here, so the product cannot overflow */
	else if ((size_t)width * (size_t)height > MB_IMAGE_MAX_PIXELS)
		snprintf(why, size, "image size %lld x %lld exceeds the limit of %zu pixels", width,
			height, MB_IMAGE_MAX_PIXELS);
	else if (channels < 1 || channels > MB_IMAGE_MAX_CHANNELS)
		snprintf(why, size, "%lld channels (1 to %d are supported)", channels,
			MB_IMAGE_MAX_CHANNELS);
	else
		return 0;
	return -1;
}

void
mb_image_check_size(const char *path, long long width, long long height, long long channels)
{
	char why[128];
	if (mb_image_size_check(width, height, channels, why, sizeof why))
		mb_die("%s: %s", path, why);
}

static const char *
default_name(int channels, int i, char *buf, size_t size)
{
	static const char *const y[] = { "Y" }, *const ya[] = { "Y", "A" };
	static const char *const rgb[] = { "R", "G", "B" }, *const rgba[] = { "R", "G", "B", "A" };
	switch (channels) {
	case 1: return y[i];
	case 2: return ya[i];
	case 3: return rgb[i];
	case 4: return rgba[i];
	}
	snprintf(buf, size, "c%d", i);
	return buf;
}

void
mb_image_alloc_names(
	struct mb_image *img, int width, int height, int channels, const char *const *names)
{
	mb_image_check_size("image", width, height, channels);
	memset(img, 0, sizeof *img);
	img->width = width;
	img->height = height;
	img->channels = channels;
	img->bits = 32;
	img->names = mb_calloc((size_t)channels, sizeof *img->names);
	for (int i = 0; i < channels; i++) {
		char buf[16];
		img->names[i] = mb_strdup(
			names ? names[i] : default_name(channels, i, buf, sizeof buf));
	}
}

void
mb_image_alloc(struct mb_image *img, int width, int height, int channels, const char *const *names)
{
	mb_image_alloc_names(img, width, height, channels, names);
	size_t n = (size_t)width * (size_t)height;
	img->pixels = mb_mallocarray(n, (size_t)channels * sizeof *img->pixels);
}

size_t
mb_image_bytes(const struct mb_image *img)
{
	/* below 2^30 pixels of at most 64 channels: no overflow in 64 bits */
	return (size_t)img->width * (size_t)img->height * (size_t)img->channels * sizeof(float);
}

/* grows *p, rows of width x channels samples of size bytes, to at least
 * rows rows of the height, zeroing the new ones */
static void
hold(void **p, size_t size, const struct mb_image *img, int *held, int rows)
{
	if (rows > img->height)
		rows = img->height;
	if (rows <= *held)
		return;
	/* doubling: a reader that asks row by row copies each row at most
	 * twice when realloc cannot grow the block in place */
	int want = *held > img->height / 2 ? img->height : 2 * *held;
	if (want < rows)
		want = rows;
	size_t row = (size_t)img->width * (size_t)img->channels * size;
	*p = mb_reallocarray(*p, (size_t)want, row);
	memset((unsigned char *)*p + (size_t)*held * row, 0, (size_t)(want - *held) * row);
	*held = want;
}

void
mb_image_hold_rows(struct mb_image *img, int *held, int rows)
{
	void *p = img->pixels;
	hold(&p, sizeof *img->pixels, img, held, rows);
	img->pixels = p;
}

void
mb_image_hold_code_rows(struct mb_image *img, int *held, int rows)
{
	void *p = img->codes;
	hold(&p, sizeof *img->codes, img, held, rows);
	img->codes = p;
}

void
mb_image_free(struct mb_image *img)
{
	if (img->names)
		for (int i = 0; i < img->channels; i++)
			free(img->names[i]);
	free(img->names);
	free(img->pixels);
	free(img->codes);
	free(img->history);
	free(img->software);
	memset(img, 0, sizeof *img);
}

static void
load(const char *path, struct mb_image *img, int codes)
{
	memset(img, 0, sizeof *img);
	fclose(mb_fopen(path, "rb", NULL)); /* one message for a file that cannot be read */
	const char *outer = mb_mem_file(path);
	switch (mb_image_format_of(path)) {
	case MB_IMG_EXR: mb_exr_load(path, img); break;
	case MB_IMG_TIFF: (codes ? mb_tiff_load_codes : mb_tiff_load)(path, img); break;
	case MB_IMG_RGBE: mb_rgbe_load(path, img); break;
	default: mb_die("%s: not an OpenEXR, TIFF or Radiance RGBE image", path);
	}
	mb_mem_file(outer);
}

void
mb_image_load(const char *path, struct mb_image *img)
{
	load(path, img, 0);
}

void
mb_image_load_codes(const char *path, struct mb_image *img)
{
	load(path, img, 1);
}

struct mb_image_writer {
	char *path, *tmp;
	enum mb_image_format fmt;
	int width, height, channels;
	int rows_done;
	struct mb_image_backend *backend;
};

struct mb_image_writer *
mb_image_writer_open(const char *path, enum mb_image_format fmt, int width, int height,
	int channels, const char *const *names, const struct mb_image_opts *opts)
{
	static const struct mb_image_opts defaults;
	if (fmt == MB_IMG_UNKNOWN)
		fmt = mb_image_format_by_name(path);
	if (fmt == MB_IMG_UNKNOWN)
		mb_die("%s: unknown image format (the name should end in .exr, .tif or .hdr)",
			path);
	mb_image_check_size(path, width, height, channels);
	if (!opts)
		opts = &defaults;
	const char *const *use_names = names;
	char **made = NULL;
	if (!names) {
		made = mb_calloc((size_t)channels, sizeof *made);
		for (int i = 0; i < channels; i++) {
			char buf[16];
			made[i] = mb_strdup(default_name(channels, i, buf, sizeof buf));
		}
		use_names = (const char *const *)made;
	}
	const char *outer = mb_mem_file(path);
	struct mb_image_writer *w = mb_calloc(1, sizeof *w);
	w->path = mb_strdup(path);
	/* registered: removed at exit if the tool dies before the rename */
	w->tmp = mb_tmpfile_name(path);
	w->fmt = fmt;
	w->width = width;
	w->height = height;
	w->channels = channels;
	switch (fmt) {
	case MB_IMG_EXR:
		w->backend = mb_exr_open(w->tmp, path, width, height, channels, use_names, opts);
		break;
	case MB_IMG_TIFF:
		w->backend = mb_tiff_open(w->tmp, path, width, height, channels, use_names, opts);
		break;
	default:
		w->backend = mb_rgbe_open(w->tmp, path, width, height, channels, use_names, opts);
		break;
	}
	if (made) {
		for (int i = 0; i < channels; i++)
			free(made[i]);
		free(made);
	}
	mb_mem_file(outer);
	return w;
}

static void
writer_free(struct mb_image_writer *w)
{
	free(w->path);
	free(w->tmp);
	free(w);
}

/* Abandons the file and dies with "path: message". */
static _Noreturn void
writer_fail(struct mb_image_writer *w, const char *what, int a, int b)
{
	char msg[256];
	snprintf(msg, sizeof msg, what, a, b);
	switch (w->fmt) {
	case MB_IMG_EXR: mb_exr_close(w->backend, 0); break;
	case MB_IMG_TIFF: mb_tiff_close(w->backend, 0); break;
	default: mb_rgbe_close(w->backend, 0); break;
	}
	unlink(w->tmp);
	char path[4096];
	snprintf(path, sizeof path, "%s", w->path);
	writer_free(w);
	mb_die("%s: %s", path, msg);
}

void
mb_image_writer_rows(struct mb_image_writer *w, const float *rows, int nrows)
{
	if (nrows < 0 || nrows > w->height - w->rows_done)
		writer_fail(w, "%d rows given when %d remain to be written", nrows,
			w->height - w->rows_done);
	if (nrows == 0)
		return;
	const char *outer = mb_mem_file(w->path);
	switch (w->fmt) {
	case MB_IMG_EXR: mb_exr_rows(w->backend, rows, nrows); break;
	case MB_IMG_TIFF: mb_tiff_rows(w->backend, rows, nrows); break;
	default: mb_rgbe_rows(w->backend, rows, nrows); break;
	}
	mb_mem_file(outer);
	w->rows_done += nrows;
}

void
mb_image_writer_close(struct mb_image_writer *w)
{
	if (w->rows_done != w->height)
		writer_fail(w, "image closed after %d of its %d rows; nothing written",
			w->rows_done, w->height);
	switch (w->fmt) {
	case MB_IMG_EXR: mb_exr_close(w->backend, 1); break;
	case MB_IMG_TIFF: mb_tiff_close(w->backend, 1); break;
	default: mb_rgbe_close(w->backend, 1); break;
	}
	if (rename(w->tmp, w->path) != 0)
		mb_die("%s: cannot rename %s into place:", w->path, w->tmp);
	mb_tmpfile_release(w->tmp);
	writer_free(w);
}

void
mb_image_save(const char *path, const struct mb_image *img, const struct mb_image_opts *opts)
{
	struct mb_image_writer *w = mb_image_writer_open(path, MB_IMG_UNKNOWN, img->width,
		img->height, img->channels, (const char *const *)img->names, opts);
	mb_image_writer_rows(w, img->pixels, img->height);
	mb_image_writer_close(w);
}

void
mb_image_equirect(const struct mb_image *img, const int *ch, const double d[3], double rgb[3])
{
	const double pi = MB_PI;
	double phi = atan2(d[1], d[0]), th = acos(fmax(-1, fmin(1, d[2])));
	int w = img->width, h = img->height, nc = img->channels;
	if (phi < 0)
		phi += 2 * pi;
	double x = phi / (2 * pi) * w - 0.5, y = th / pi * h - 0.5;
	double fx = x - floor(x), fy = y - floor(y);
	int x0 = (int)floor(x), y0 = (int)floor(y), x1 = x0 + 1, y1 = y0 + 1;
	x0 = ((x0 % w) + w) % w;
	x1 = ((x1 % w) + w) % w;
	y0 = y0 < 0 ? 0 : y0 > h - 1 ? h - 1 : y0;
	y1 = y1 < 0 ? 0 : y1 > h - 1 ? h - 1 : y1;
	for (int c = 0; c < 3; c++) {
		int k = ch ? ch[c] : nc >= 3 ? c : 0;
		const float *p = img->pixels;
		double v00 = p[((size_t)y0 * w + x0) * nc + k],
		       v10 = p[((size_t)y0 * w + x1) * nc + k];
		double v01 = p[((size_t)y1 * w + x0) * nc + k],
		       v11 = p[((size_t)y1 * w + x1) * nc + k];
		rgb[c] = (1 - fy) * ((1 - fx) * v00 + fx * v10) + fy * ((1 - fx) * v01 + fx * v11);
	}
}
