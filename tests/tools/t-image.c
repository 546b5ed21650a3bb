/* t-image.c - drives lib/image/image.c, exr.c, tiff.c and rgbe.c for tests/image.test.
 *
 *   t-image gen FILE W H C [-p pattern] [-b bits] [-z comp] [-t] [-u] [-e secs] [-n a,b,c] [-r rows]
 *   t-image verify FILE [-p pattern] [-rel R] [-abs A]  figures of FILE against the pattern
 *   t-image compare A B [-rel R] [-abs A]                figures of image A against image B
 *   t-image info FILE                                    size, channels, names, bits, exposure
 *   t-image dump FILE [a,b,...]                          "x y v0 v1 ..." a pixel a line
 *   t-image stats FILE                                   min, max, mean of each channel
 *   t-image tiff-tiled FILE W H C BITS                   TIFF in 16x16 tiles, written with libtiff
 *   t-image tiff-separate FILE W H C BITS                TIFF in separate planes, 5-row strips
 *   t-image early FILE                                   a writer closed after 3 of 10 rows
 *   t-image huge-exr FILE                                an EXR whose data window is 10^7 x 10^7
 *   t-image huge-tiff FILE [W H]                         a TIFF claiming 10^7 x 10^7 (W x H) pixels
 *
 * Patterns (deterministic in x, y, c): unit in [0, 1), hdr positive over four
 * decades, float signed over five decades, int whole numbers below 10^5.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <tiffio.h>

#include "mb.h"

static const char usage[] =
	"t-image "
	"gen|verify|compare|info|dump|stats|tiff-tiled|tiff-separate|early|huge-exr|huge-tiff ...";

static double
hash01(int x, int y, int c)
{
	uint64_t z = (uint64_t)x + ((uint64_t)y << 20) + ((uint64_t)c << 40) + 0x9e3779b97f4a7c15u;
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
	z ^= z >> 31;
	return (double)(z >> 40) / (double)(1 << 24);
}

static double
pattern(const char *name, int x, int y, int c)
{
	double u = hash01(x, y, c), v = hash01(x, y, c + 64);
	if (strcmp(name, "unit") == 0)
		return u;
	if (strcmp(name, "hdr") == 0)
		return exp(9.2 * (u - 0.5)); /* 0.01 to 100 */
	if (strcmp(name, "float") == 0)
		return (u - 0.25) * exp(11.5 * (v - 0.5));
	if (strcmp(name, "int") == 0)
		return floor(u * 100000);
	mb_die("unknown pattern '%s'", name);
}

static void
gen(int argc, char **argv)
{
	if (argc < 6)
		mb_usage();
	const char *path = argv[2];
	int w = (int)mb_opt_int(argv[3], 1, 100000, "W");
	int h = (int)mb_opt_int(argv[4], 1, 100000, "H");
	int c = (int)mb_opt_int(argv[5], 1, MB_IMAGE_MAX_CHANNELS, "C");
	const char *pat = "float";
	int rows_at_once = 7; /* not a divisor of the chunk sizes, on purpose */
	struct mb_image_opts o = { 0 };
	char *names[MB_IMAGE_MAX_CHANNELS];
	int have_names = 0;
	for (int i = 6; i < argc; i++) {
		const char *a = argv[i], *val = i + 1 < argc ? argv[i + 1] : NULL;
		if (strcmp(a, "-t") == 0) {
			o.tiled = 1;
			continue;
		}
		if (strcmp(a, "-u") == 0) {
			o.uint_channels = 1;
			continue;
		}
		if (!val)
			mb_usage();
		i++;
		if (strcmp(a, "-p") == 0)
			pat = val;
		else if (strcmp(a, "-b") == 0)
			o.bits = (int)mb_opt_int(val, 8, 32, "-b");
		else if (strcmp(a, "-z") == 0)
			o.compression = (int)mb_opt_int(val, -1, 9, "-z");
		else if (strcmp(a, "-e") == 0)
			o.exposure_time = mb_opt_real(val, 0, 1e6, "-e");
		else if (strcmp(a, "-r") == 0)
			rows_at_once = (int)mb_opt_int(val, 1, 100000, "-r");
		else if (strcmp(a, "-n") == 0) {
			char *copy = mb_strdup(val), *save = NULL;
			int n = 0;
			for (char *t = strtok_r(copy, ",", &save); t && n < MB_IMAGE_MAX_CHANNELS;
				t = strtok_r(NULL, ",", &save))
				names[n++] = mb_strdup(t);
			free(copy);
			if (n != c)
				mb_die("-n: %d names for %d channels", n, c);
			have_names = 1;
		} else
			mb_usage();
	}
	struct mb_image_writer *wr = mb_image_writer_open(
		path, MB_IMG_UNKNOWN, w, h, c, have_names ? (const char *const *)names : NULL, &o);
	float *block = mb_mallocarray((size_t)rows_at_once * (size_t)w, (size_t)c * sizeof(float));
	for (int y0 = 0; y0 < h; y0 += rows_at_once) {
		int n = h - y0 < rows_at_once ? h - y0 : rows_at_once;
		for (int y = 0; y < n; y++)
			for (int x = 0; x < w; x++)
				for (int k = 0; k < c; k++)
					block[((size_t)y * w + x) * c + k] = (float)pattern(
						pat, x, y0 + y, k);
		mb_image_writer_rows(wr, block, n);
	}
	mb_image_writer_close(wr);
	free(block);
	if (have_names)
		for (int k = 0; k < c; k++)
			free(names[k]);
}

/* Figures of a against reference values ref(x, y, c):
 *   max_abs      largest |a - ref|
 *   max_rel      largest |a - ref| / |ref| over nonzero ref
 *   max_relpix   largest |a - ref| / (largest |ref| of the pixel), RGBE's measure
 *   mean_relpix  its mean over all pixels
 *   mean_signed_relpix  the mean over samples of (a - ref) / (largest |ref|
 *                of the pixel): a bias, as of an RGBE mantissa convention
 *   bad          samples outside |a - ref| <= rel |ref| + abs */
struct figures {
	double max_abs, max_rel, max_relpix, sum_relpix, min_signed;
	double sum_signed; /* of (a - ref) / the pixel's largest |ref|, every sample */
	long long bad, pixels, samples;
};

static void
account(struct figures *f, const float *a, const double *ref, int c, double rel, double abs_tol)
{
	double pixmax = 0, pixdiff = 0;
	for (int k = 0; k < c; k++) {
		double d = fabs(a[k] - ref[k]);
		if (!(d <= rel * fabs(ref[k]) + abs_tol)) /* NaN counts as bad */
			f->bad++;
		if (d > f->max_abs || isnan(d))
			f->max_abs = d;
		if (ref[k] != 0 && d / fabs(ref[k]) > f->max_rel)
			f->max_rel = d / fabs(ref[k]);
		if (fabs(ref[k]) > pixmax)
			pixmax = fabs(ref[k]);
		if (d > pixdiff)
			pixdiff = d;
		if (a[k] - ref[k] < f->min_signed)
			f->min_signed = a[k] - ref[k];
	}
	double r = pixmax > 0 ? pixdiff / pixmax : pixdiff > 0 ? 1 : 0;
	if (r > f->max_relpix)
		f->max_relpix = r;
	for (int k = 0; k < c && pixmax > 0; k++)
		f->sum_signed += (a[k] - ref[k]) / pixmax;
	f->samples += c;
	f->sum_relpix += r;
	f->pixels++;
}

static void
print_figures(const struct figures *f)
{
	printf("max_abs %.9g\nmax_rel %.9g\nmax_relpix %.9g\nmean_relpix %.9g\nmin_signed "
	       "%.9g\nmean_signed_relpix %.9g\nbad %lld\n",
		f->max_abs, f->max_rel, f->max_relpix,
		f->pixels ? f->sum_relpix / (double)f->pixels : 0, f->min_signed,
		f->samples ? f->sum_signed / (double)f->samples : 0, f->bad);
}

/* The writer's default names, as image.c gives them */
static const char *
default_name(int c, int k, char *buf, size_t size)
{
	static const char *const rgba = "RGBA";
	if (c == 1 || c == 2) {
		snprintf(buf, size, "%s", k == 0 ? "Y" : "A");
	} else if (c <= 4) {
		snprintf(buf, size, "%c", rgba[k]);
	} else {
		snprintf(buf, size, "c%d", k);
	}
	return buf;
}

static void
tolerances(int argc, char **argv, int first, const char **pat, double *rel, double *abs_tol,
	const char **names)
{
	for (int i = first; i + 1 < argc; i += 2) {
		if (strcmp(argv[i], "-p") == 0)
			*pat = argv[i + 1];
		else if (strcmp(argv[i], "-rel") == 0)
			*rel = mb_opt_real(argv[i + 1], 0, 1e9, "-rel");
		else if (strcmp(argv[i], "-abs") == 0)
			*abs_tol = mb_opt_real(argv[i + 1], 0, 1e9, "-abs");
		else if (strcmp(argv[i], "-n") == 0 && names)
			*names = argv[i + 1];
		else
			mb_usage();
	}
	if ((argc - first) % 2)
		mb_usage();
}

/* The generator's index of each channel of img: the pattern follows the
 * order given to the writer (-n, else the default names), the file may have
 * reordered them (EXR sorts by name). */
static void
gen_index(const struct mb_image *img, const char *names, int *index)
{
	char *list[MB_IMAGE_MAX_CHANNELS];
	int n = 0;
	char *copy = names ? mb_strdup(names) : NULL, *save = NULL;
	if (copy) {
		for (char *t = strtok_r(copy, ",", &save); t && n < MB_IMAGE_MAX_CHANNELS;
			t = strtok_r(NULL, ",", &save))
			list[n++] = mb_strdup(t);
	} else {
		for (n = 0; n < img->channels; n++) {
			char buf[16];
			list[n] = mb_strdup(default_name(img->channels, n, buf, sizeof buf));
		}
	}
	for (int k = 0; k < img->channels; k++) {
		index[k] = -1;
		for (int j = 0; j < n; j++)
			if (strcmp(list[j], img->names[k]) == 0)
				index[k] = j;
		if (index[k] < 0)
			mb_die("channel %s was not written", img->names[k]);
	}
	for (int j = 0; j < n; j++)
		free(list[j]);
	free(copy);
}

static void
verify(int argc, char **argv)
{
	if (argc < 3)
		mb_usage();
	const char *pat = "float", *names = NULL;
	double rel = 0, abs_tol = 0;
	tolerances(argc, argv, 3, &pat, &rel, &abs_tol, &names);
	struct mb_image img;
	mb_image_load(argv[2], &img);
	int index[MB_IMAGE_MAX_CHANNELS];
	gen_index(&img, names, index);
	struct figures f = { 0 };
	double ref[MB_IMAGE_MAX_CHANNELS];
	for (int y = 0; y < img.height; y++)
		for (int x = 0; x < img.width; x++) {
			for (int k = 0; k < img.channels; k++)
				ref[k] = (float)pattern(pat, x, y, index[k]); /* as written */
			account(&f, img.pixels + ((size_t)y * img.width + x) * img.channels, ref,
				img.channels, rel, abs_tol);
		}
	print_figures(&f);
	mb_image_free(&img);
}

static void
compare(int argc, char **argv)
{
	if (argc < 4)
		mb_usage();
	const char *pat = NULL;
	double rel = 0, abs_tol = 0;
	tolerances(argc, argv, 4, &pat, &rel, &abs_tol, NULL);
	struct mb_image a, b;
	mb_image_load(argv[2], &a);
	mb_image_load(argv[3], &b);
	if (a.width != b.width || a.height != b.height || a.channels != b.channels)
		mb_die("%s is %dx%dx%d, %s is %dx%dx%d", argv[2], a.width, a.height, a.channels,
			argv[3], b.width, b.height, b.channels);
	/* channels matched by name when b has them all (EXR sorts them, TIFF
	 * and RGBE do not), else by position */
	int col[MB_IMAGE_MAX_CHANNELS];
	for (int k = 0; k < a.channels; k++) {
		col[k] = -1;
		for (int j = 0; j < b.channels; j++)
			if (strcmp(a.names[k], b.names[j]) == 0)
				col[k] = j;
	}
	for (int k = 0; k < a.channels; k++)
		if (col[k] < 0) {
			for (int j = 0; j < a.channels; j++)
				col[j] = j;
			break;
		}
	struct figures f = { 0 };
	double ref[MB_IMAGE_MAX_CHANNELS];
	/* RGBE's exact signature: a - b is the same power of two in the three
	 * channels of a pixel (half a mantissa step), or 0 where b is black */
	long long not_half_step = 0;
	size_t n = (size_t)a.width * a.height;
	for (size_t i = 0; i < n; i++) {
		const float *pa = a.pixels + i * a.channels, *pb = b.pixels + i * b.channels;
		for (int k = 0; k < a.channels; k++)
			ref[k] = pb[col[k]];
		account(&f, pa, ref, a.channels, rel, abs_tol);
		double d0 = (double)pa[0] - ref[0];
		int e;
		int ok = d0 == 0 || frexp(d0, &e) == 0.5;
		for (int k = 1; k < a.channels; k++)
			if ((double)pa[k] - ref[k] != d0)
				ok = 0;
		if (!ok)
			not_half_step++;
	}
	print_figures(&f);
	printf("not_half_step %lld\n", not_half_step);
	mb_image_free(&a);
	mb_image_free(&b);
}

static void
info(const char *path)
{
	static const char *const fmt[] = { "unknown", "exr", "tiff", "rgbe" };
	printf("format %s\n", fmt[mb_image_format_of(path)]);
	struct mb_image img;
	mb_image_load(path, &img);
	printf("width %d\nheight %d\nchannels %d\nnames ", img.width, img.height, img.channels);
	for (int k = 0; k < img.channels; k++)
		printf("%s%s", k ? "," : "", img.names[k]);
	printf("\nbits %d\nexposure_time %.9g\n", img.bits, img.exposure_time);
	mb_image_free(&img);
}

/* order: the channels to print, by name, comma-separated (NULL: all, in
 * the image's order) */
static void
dump(const char *path, const char *order)
{
	struct mb_image img;
	mb_image_load(path, &img);
	int col[MB_IMAGE_MAX_CHANNELS], n = 0;
	if (order) {
		char *copy = mb_strdup(order), *save = NULL;
		for (char *t = strtok_r(copy, ",", &save); t && n < MB_IMAGE_MAX_CHANNELS;
			t = strtok_r(NULL, ",", &save)) {
			col[n] = -1;
			for (int k = 0; k < img.channels; k++)
				if (strcmp(img.names[k], t) == 0)
					col[n] = k;
			if (col[n++] < 0)
				mb_die("%s: no channel %s", path, t);
		}
		free(copy);
	} else {
		for (n = 0; n < img.channels; n++)
			col[n] = n;
	}
	for (int y = 0; y < img.height; y++)
		for (int x = 0; x < img.width; x++) {
			printf("%d %d", x, y);
			for (int k = 0; k < n; k++)
				printf(" %.9g",
					img.pixels[((size_t)y * img.width + x) * img.channels +
						col[k]]);
			putchar('\n');
		}
	mb_image_free(&img);
}

static void
stats(const char *path)
{
	struct mb_image img;
	mb_image_load(path, &img);
	size_t n = (size_t)img.width * img.height;
	for (int k = 0; k < img.channels; k++) {
		double lo = INFINITY, hi = -INFINITY, sum = 0;
		for (size_t i = 0; i < n; i++) {
			double v = img.pixels[i * img.channels + k];
			lo = v < lo ? v : lo;
			hi = v > hi ? v : hi;
			sum += v;
		}
		printf("min%d %.9g\nmax%d %.9g\nmean%d %.9g\n", k, lo, k, hi, k, sum / (double)n);
	}
	mb_image_free(&img);
}

/* The reference pattern for TIFFs written here: unit, quantised as our
 * writer does for integers; float for 32 bits. */
static void
put_sample(unsigned char *buf, size_t i, int bits, int x, int y, int c)
{
	if (bits == 32) {
		float v = (float)pattern("float", x, y, c);
		memcpy(buf + 4 * i, &v, 4);
	} else if (bits == 16) {
		uint16_t v = (uint16_t)floor(pattern("unit", x, y, c) * 65535 + 0.5);
		memcpy(buf + 2 * i, &v, 2);
	} else {
		buf[i] = (unsigned char)floor(pattern("unit", x, y, c) * 255 + 0.5);
	}
}

static TIFF *
tiff_start(const char *path, int w, int h, int c, int bits, int planar)
{
	TIFF *tif = TIFFOpen(path, "w");
	if (!tif)
		mb_die("%s: cannot create", path);
	mb_tiff_set_layout(tif, w, h, c, bits, planar);
	TIFFSetField(tif, TIFFTAG_COMPRESSION, (uint16_t)COMPRESSION_ADOBE_DEFLATE);
	return tif;
}

static void
tiff_tiled(const char *path, int w, int h, int c, int bits)
{
	TIFF *tif = tiff_start(path, w, h, c, bits, PLANARCONFIG_CONTIG);
	const int t = 16;
	TIFFSetField(tif, TIFFTAG_TILEWIDTH, (uint32_t)t);
	TIFFSetField(tif, TIFFTAG_TILELENGTH, (uint32_t)t);
	unsigned char *buf = mb_calloc((size_t)t * t * c, (size_t)bits / 8);
	for (int ty = 0; ty < h; ty += t)
		for (int tx = 0; tx < w; tx += t) {
			for (int y = 0; y < t; y++)
				for (int x = 0; x < t; x++)
					for (int k = 0; k < c; k++)
						put_sample(buf, ((size_t)y * t + x) * c + k, bits,
							tx + x, ty + y, k);
			if (TIFFWriteTile(tif, buf, (uint32_t)tx, (uint32_t)ty, 0, 0) < 0)
				mb_die("%s: TIFFWriteTile failed", path);
		}
	free(buf);
	TIFFClose(tif);
}

static void
tiff_separate(const char *path, int w, int h, int c, int bits)
{
	TIFF *tif = tiff_start(path, w, h, c, bits, PLANARCONFIG_SEPARATE);
	TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, (uint32_t)5);
	unsigned char *buf = mb_calloc((size_t)w, (size_t)bits / 8);
	for (int k = 0; k < c; k++)
		for (int y = 0; y < h; y++) {
			for (int x = 0; x < w; x++)
				put_sample(buf, (size_t)x, bits, x, y, k);
			if (TIFFWriteScanline(tif, buf, (uint32_t)y, (uint16_t)k) < 0)
				mb_die("%s: TIFFWriteScanline failed", path);
		}
	free(buf);
	TIFFClose(tif);
}

static void
early(const char *path)
{
	float row[10 * 3] = { 0 };
	struct mb_image_writer *w = mb_image_writer_open(
		path, MB_IMG_UNKNOWN, 10, 10, 3, NULL, NULL);
	for (int y = 0; y < 3; y++)
		mb_image_writer_rows(w, row, 1);
	mb_image_writer_close(w); /* dies */
}

static unsigned char *
slurp(const char *path, size_t *n)
{
	FILE *f = fopen(path, "rb");
	if (!f)
		mb_die("%s:", path);
	size_t cap = 1 << 16;
	unsigned char *buf = mb_malloc(cap);
	*n = fread(buf, 1, cap, f);
	fclose(f);
	return buf;
}

static void
spit(const char *path, const unsigned char *buf, size_t n)
{
	FILE *f = fopen(path, "wb");
	if (!f || fwrite(buf, 1, n, f) != n || fclose(f) != 0)
		mb_die("%s:", path);
}

/* A small valid EXR, then its dataWindow attribute (name, type "box2i", size
 * 16, then xmin ymin xmax ymax) made 10^7 pixels a side. */
static void
huge_exr(const char *path)
{
	float row[4 * 3] = { 0 };
	struct mb_image_writer *w = mb_image_writer_open(path, MB_IMG_EXR, 4, 1, 3, NULL, NULL);
	mb_image_writer_rows(w, row, 1);
	mb_image_writer_close(w);
	size_t n;
	unsigned char *buf = slurp(path, &n);
	static const char key[] = "dataWindow\0box2i";
	unsigned char *p = memmem(buf, n, key, sizeof key);
	if (!p || p + sizeof key + 4 + 16 > buf + n)
		mb_die("%s: no dataWindow", path);
	p += sizeof key + 4; /* past the name, type and size */
	int32_t box[4] = { 0, 0, 9999999, 9999999 };
	memcpy(p, box, sizeof box); /* little-endian host, as EXR */
	spit(path, buf, n);
	free(buf);
}

static void
put16(unsigned char *p, unsigned v)
{
	p[0] = v & 0xff;
	p[1] = v >> 8;
}
static void
put32(unsigned char *p, uint32_t v)
{
	put16(p, v & 0xffff);
	put16(p + 2, v >> 16);
}

/* A hand-made little-endian TIFF: one IFD claiming w x h 8-bit grey pixels
 * in one strip of 16 bytes (10^7 x 10^7 by default; small sizes make a file
 * whose pixel data is cut short). */
static void
huge_tiff(const char *path, uint32_t w, uint32_t h)
{
	unsigned char buf[256] = { 0 };
	memcpy(buf, "II*\0", 4);
	put32(buf + 4, 8);
	static const struct {
		unsigned tag, type;
		uint32_t value;
	} e[] = {
		/* 0: from w, h */
		{ 256, 4, 0 },
		{ 257, 4, 0 },
		{ 258, 3, 8 },
		{ 259, 3, 1 },
		{ 262, 3, 1 },
		{ 273, 4, 200 },
		{ 277, 3, 1 },
		{ 278, 4, 0 },
		{ 279, 4, 16 },
	};
	int n = (int)(sizeof e / sizeof e[0]);
	put16(buf + 8, (unsigned)n);
	for (int i = 0; i < n; i++) {
		unsigned char *p = buf + 10 + 12 * i;
		put16(p, e[i].tag);
		put16(p + 2, e[i].type);
		put32(p + 4, 1);
		if (e[i].tag == 256)
			put32(p + 8, w);
		else if (e[i].tag == 257 || e[i].tag == 278)
			put32(p + 8, h);
		else if (e[i].type == 3)
			put16(p + 8, e[i].value);
		else
			put32(p + 8, e[i].value);
	}
	put32(buf + 10 + 12 * n, 0);
	spit(path, buf, 216);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	if (argc < 3)
		mb_usage();
	const char *cmd = argv[1], *path = argv[2];
	if (strcmp(cmd, "gen") == 0)
		gen(argc, argv);
	else if (strcmp(cmd, "verify") == 0)
		verify(argc, argv);
	else if (strcmp(cmd, "compare") == 0)
		compare(argc, argv);
	else if (strcmp(cmd, "info") == 0)
		info(path);
	else if (strcmp(cmd, "dump") == 0)
		dump(path, argc > 3 ? argv[3] : NULL);
	else if (strcmp(cmd, "stats") == 0)
		stats(path);
	else if ((strcmp(cmd, "tiff-tiled") == 0 || strcmp(cmd, "tiff-separate") == 0) &&
		argc == 7) {
		int w = (int)mb_opt_int(argv[3], 1, 10000, "W"),
		    h = (int)mb_opt_int(argv[4], 1, 10000, "H");
		int c = (int)mb_opt_int(argv[5], 1, 4, "C"),
		    bits = (int)mb_opt_int(argv[6], 8, 32, "BITS");
		if (bits != 8 && bits != 16 && bits != 32)
			mb_usage();
		if (cmd[5] == 't')
			tiff_tiled(path, w, h, c, bits);
		else
			tiff_separate(path, w, h, c, bits);
	} else if (strcmp(cmd, "early") == 0)
		early(path);
	else if (strcmp(cmd, "huge-exr") == 0)
		huge_exr(path);
	else if (strcmp(cmd, "huge-tiff") == 0)
		huge_tiff(path,
			argc > 4 ? (uint32_t)mb_opt_int(argv[3], 1, 10000000, "W") : 10000000,
			argc > 4 ? (uint32_t)mb_opt_int(argv[4], 1, 10000000, "H") : 10000000);
	else
		mb_usage();
	mb_close_stdout();
	return 0;
}
