/* mb-preview - 8-bit pictures for people: images and tables of a stream,
 * tone mapped and laid out side by side in one TIFF. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"

static const char usage[] =
	"mb-preview [-e stops | -a] [-t srgb|signed|log] [-d decades] [-w width] [-c columns] "
	"[-g gap] [-f field [-n count]] -o out.tif input ...";

enum tone { TONE_SRGB, TONE_SIGNED, TONE_LOG };

struct options {
	double stops; /* -e */
	int autoexp;  /* -a */
	int have_stops;
	enum tone tone;    /* -t */
	double decades;    /* -d */
	int width;         /* -w: every panel resampled to this width; 0 keeps its own */
	int columns;       /* -c: 0 = all panels in one row, at most 8 */
	int gap;           /* -g */
	const char *field; /* -f */
	int count;         /* -n */
	const char *out;   /* -o */
	char **inputs;
	int ninputs;
};

/* One picture of the layout: linear RGB, rows top to bottom. */
struct panel {
	int width, height;
	float *rgb;
};

struct panels {
	struct panel *p;
	size_t n, cap;
};

static struct panel *
new_panel(struct panels *ps, int width, int height)
{
	if (ps->n == ps->cap) {
		ps->cap = ps->cap ? 2 * ps->cap : 8;
		ps->p = mb_reallocarray(ps->p, ps->cap, sizeof *ps->p);
	}
	struct panel *p = &ps->p[ps->n++];
	p->width = width;
	p->height = height;
	p->rgb = mb_mallocarray((size_t)width * (size_t)height, 3 * sizeof(float));
	return p;
}

static int
channel(const struct mb_image *img, const char *name)
{
	for (int c = 0; c < img->channels; c++)
		if (strcmp(img->names[c], name) == 0)
			return c;
	return -1;
}

/* R, G, B when the image has them, else Y, else its first channel as grey. */
static void
add_image(struct panels *ps, const char *path)
{
	struct mb_image img;
	mb_image_load(path, &img);
	int ch[3] = { channel(&img, "R"), channel(&img, "G"), channel(&img, "B") };
	if (ch[0] < 0 || ch[1] < 0 || ch[2] < 0) {
		int y = channel(&img, "Y");
		ch[0] = ch[1] = ch[2] = y >= 0 ? y : 0;
	}
	struct panel *p = new_panel(ps, img.width, img.height);
	size_t npx = (size_t)img.width * (size_t)img.height;
	for (size_t i = 0; i < npx; i++)
		for (int c = 0; c < 3; c++)
			p->rgb[3 * i + c] = img.pixels[i * (size_t)img.channels + (size_t)ch[c]];
	mb_image_free(&img);
}

/* A stream: a field of one or three elements of a spatial stream is one
 * panel; a field of R x R elements makes each of the first `count` records
 * a grey R x R panel (an NDF table, for one). */
static void
add_stream(struct panels *ps, const char *path, const struct options *o)
{
	if (!o->field)
		mb_usage_error("%s: a stream needs -f field", path);
	struct mbs_reader *r = mbs_open(path);
	const struct mbs_header *h = mbs_reader_header(r);
	const char *name = mbs_reader_name(r);
	const struct mbs_field *f = mbs_need_field(h, o->field, 0, name);
	size_t n = f->count;
	float *v = mb_mallocarray(n, sizeof(float));
	const void *rec;
	if ((n == 1 || n == 3) && h->width > 0 && h->height > 0) {
		long W = h->width, H = h->height;
		mb_image_check_size(name, W, H, 3);
		struct panel *p = new_panel(ps, (int)W, (int)H);
		for (long i = 0; i < W * H; i++) {
			if (!(rec = mbs_read(r)))
				mb_die("%s: stream ends after %ld of %ld texels", name, i, W * H);
			mbs_get_f32(f, rec, v);
			for (int c = 0; c < 3; c++)
				p->rgb[3 * i + c] = v[n == 3 ? c : 0];
		}
	} else {
		long side = lround(sqrt((double)n));
		if ((size_t)(side * side) != n)
			mb_die("%s: field '%s' has %zu elements: neither a square table nor one or "
			       "three "
			       "elements of a spatial stream",
				name, o->field, n);
		int taken = 0;
		while (taken < o->count && (rec = mbs_read(r))) {
			struct panel *p = new_panel(ps, (int)side, (int)side);
			mbs_get_f32(f, rec, v);
			for (size_t i = 0; i < n; i++)
				p->rgb[3 * i] = p->rgb[3 * i + 1] = p->rgb[3 * i + 2] = v[i];
			taken++;
		}
		if (taken == 0)
			mb_die("%s: no records", name);
	}
	free(v);
	mbs_close(r);
}

static int
is_stream(const char *path)
{
	char magic[5];
	FILE *f = fopen(path, "rb");
	if (!f)
		mb_die("%s:", path);
	size_t n = fread(magic, 1, sizeof magic, f);
	fclose(f);
	return n == 5 && memcmp(magic, MBS_MAGIC, 5) == 0;
}

/* Box filter down, nearest neighbour up: target pixel X covers source
 * columns [X W / w, (X + 1) W / w), at least one of them. */
static void
span(long X, long to, long from, long *a, long *b)
{
	*a = X * from / to;
	*b = (X + 1) * from / to;
	if (*b <= *a)
		*b = *a + 1;
}

static void
resample(struct panel *p, int width)
{
	if (width <= 0 || width == p->width)
		return;
	long W = p->width, H = p->height, w = width;
	long h = (H * w + W / 2) / W;
	if (h < 1)
		h = 1;
	float *out = mb_mallocarray((size_t)w * (size_t)h, 3 * sizeof(float));
	for (long Y = 0; Y < h; Y++) {
		long y0, y1;
		span(Y, h, H, &y0, &y1);
		for (long X = 0; X < w; X++) {
			long x0, x1;
			span(X, w, W, &x0, &x1);
			double s[3] = { 0 };
			for (long y = y0; y < y1; y++)
				for (long x = x0; x < x1; x++)
					for (int c = 0; c < 3; c++)
						s[c] += p->rgb[3 * (y * W + x) + c];
			for (int c = 0; c < 3; c++)
				out[3 * (Y * w + X) + c] = (float)(s[c] /
					((double)(x1 - x0) * (y1 - y0)));
		}
	}
	free(p->rgb);
	p->rgb = out;
	p->width = (int)w;
	p->height = (int)h;
}

static int
cmp_float(const void *a, const void *b)
{
	float x = *(const float *)a, y = *(const float *)b;
	return (x > y) - (x < y);
}

/* The exposure, in stops, that puts the 99th percentile of the luminance of
 * all panels at 1; 0 when that is not positive. */
static double
auto_stops(const struct panels *ps)
{
	size_t total = 0, k = 0;
	for (size_t i = 0; i < ps->n; i++)
		total += (size_t)ps->p[i].width * (size_t)ps->p[i].height;
	float *lum = mb_mallocarray(total, sizeof(float));
	for (size_t i = 0; i < ps->n; i++) {
		const struct panel *p = &ps->p[i];
		for (size_t j = 0; j < (size_t)p->width * (size_t)p->height; j++) {
			const float *c = p->rgb + 3 * j;
			float y = 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2];
			if (isfinite(y))
				lum[k++] = y;
		}
	}
	double stops = 0;
	if (k > 0) {
		qsort(lum, k, sizeof *lum, cmp_float);
		double q = lum[(size_t)(0.99 * (double)(k - 1))];
		if (q > 0)
			stops = -log2(q);
	}
	free(lum);
	return stops;
}

static float
srgb(double v)
{
	if (!(v > 0))
		return 0;
	if (v >= 1)
		return 1;
	return (float)(v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1 / 2.4) - 0.055);
}

/* Tone maps a panel in place to display values in [0, 1]; NaN and infinite
 * pixels become magenta, so that holes show. */
static void
tone_map(struct panel *p, const struct options *o, double stops)
{
	size_t n = (size_t)p->width * (size_t)p->height;
	double max = 0;
	if (o->tone == TONE_LOG)
		for (size_t i = 0; i < 3 * n; i++)
			if (isfinite(p->rgb[i]) && p->rgb[i] > max)
				max = p->rgb[i];
	double scale = exp2(stops);
	for (size_t i = 0; i < n; i++) {
		float *c = p->rgb + 3 * i;
		if (!isfinite(c[0]) || !isfinite(c[1]) || !isfinite(c[2])) {
			c[0] = c[2] = 1;
			c[1] = 0;
			continue;
		}
		for (int k = 0; k < 3; k++) {
			double v = c[k];
			switch (o->tone) {
			case TONE_SRGB: c[k] = srgb(v * scale); break;
			case TONE_SIGNED:
				v = (v + 1) / 2;
				c[k] = (float)(v < 0 ? 0 : v > 1 ? 1 : v);
				break;
			case TONE_LOG:
				v = max > 0 && v > 0 ? 1 + log10(v / max) / o->decades : 0;
				c[k] = (float)(v < 0 ? 0 : v > 1 ? 1 : v);
				break;
			}
		}
	}
}

/* Panels left to right in rows of `columns`, top-aligned, `gap` pixels of
 * grey between them and around. */
static void
layout(const struct panels *ps, const struct options *o)
{
	size_t cols = o->columns > 0 ? (size_t)o->columns : ps->n < 8 ? ps->n : 8;
	size_t rows = (ps->n + cols - 1) / cols;
	long g = o->gap, W = g;
	long *row_h = mb_calloc(rows, sizeof *row_h), *col_w = mb_calloc(cols, sizeof *col_w);
	for (size_t i = 0; i < ps->n; i++) {
		if (ps->p[i].height > row_h[i / cols])
			row_h[i / cols] = ps->p[i].height;
		if (ps->p[i].width > col_w[i % cols])
			col_w[i % cols] = ps->p[i].width;
	}
	long H = g;
	for (size_t c = 0; c < cols; c++)
		W += col_w[c] + g;
	for (size_t r = 0; r < rows; r++)
		H += row_h[r] + g;
	mb_image_check_size(o->out, W, H, 3);
	struct mb_image img;
	mb_image_alloc(&img, (int)W, (int)H, 3, NULL);
	for (size_t i = 0; i < (size_t)W * (size_t)H * 3; i++)
		img.pixels[i] = 0.25f; /* 64 of 255 */
	long y0 = g;
	for (size_t r = 0; r < rows; r++) {
		long x0 = g;
		for (size_t c = 0; c < cols && r * cols + c < ps->n; c++) {
			const struct panel *p = &ps->p[r * cols + c];
			for (long y = 0; y < p->height; y++)
				memcpy(img.pixels + 3 * ((y0 + y) * W + x0),
					p->rgb + 3 * y * (long)p->width,
					3 * sizeof(float) * (size_t)p->width);
			x0 += col_w[c] + g;
		}
		y0 += row_h[r] + g;
	}
	struct mb_image_opts io = { 0 };
	io.bits = mb_image_format_by_name(o->out) == MB_IMG_TIFF ? 8 : 32;
	mb_image_save(o->out, &img, &io);
	mb_image_free(&img);
	free(row_h);
	free(col_w);
}

/* -t: the tone of the name */
static enum tone
parse_tone(const char *name)
{
	static const char *const names[] = {
		[TONE_SRGB] = "srgb", [TONE_SIGNED] = "signed", [TONE_LOG] = "log"
	};
	for (int t = 0; t < 3; t++)
		if (strcmp(name, names[t]) == 0)
			return (enum tone)t;
	mb_usage_error("-t: '%s' is not srgb, signed or log", name);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	o->tone = TONE_SRGB;
	o->decades = 4;
	o->gap = 4;
	o->count = 8;
	while ((c = getopt(argc, argv, "e:at:d:w:c:g:f:n:o:")) != -1) {
		switch (c) {
		case 'e':
			o->stops = mb_opt_real(optarg, -64, 64, "-e");
			o->have_stops = 1;
			break;
		case 'a': o->autoexp = 1; break;
		case 't': o->tone = parse_tone(optarg); break;
		case 'd': o->decades = mb_opt_real(optarg, 0.1, 30, "-d"); break;
		case 'w': o->width = (int)mb_opt_int(optarg, 1, 16384, "-w"); break;
		case 'c': o->columns = (int)mb_opt_int(optarg, 1, 1024, "-c"); break;
		case 'g': o->gap = (int)mb_opt_int(optarg, 0, 256, "-g"); break;
		case 'f': o->field = optarg; break;
		case 'n': o->count = (int)mb_opt_int(optarg, 1, 4096, "-n"); break;
		case 'o': o->out = optarg; break;
		default: mb_usage();
		}
	}
	if (!o->out)
		mb_usage_error("-o out.tif is required");
	enum mb_image_format fmt = mb_image_format_by_name(o->out);
	if (fmt != MB_IMG_TIFF && fmt != MB_IMG_EXR)
		mb_usage_error(
			"-o %s: the output is a TIFF (.tif, .tiff) or an OpenEXR file (.exr)",
			o->out);
	o->inputs = mb_operands(argc, argv, 1, -1, "no input", &o->ninputs);
	if (o->autoexp && o->have_stops)
		mb_usage_error("-a and -e exclude each other");
	if ((o->autoexp || o->have_stops) && o->tone != TONE_SRGB)
		mb_usage_error("-a and -e apply to -t srgb only");
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);

	struct panels ps = { 0 };
	for (int i = 0; i < o.ninputs; i++) {
		if (is_stream(o.inputs[i]))
			add_stream(&ps, o.inputs[i], &o);
		else
			add_image(&ps, o.inputs[i]);
	}
	for (size_t i = 0; i < ps.n; i++)
		resample(&ps.p[i], o.width);
	double stops = o.autoexp ? auto_stops(&ps) : o.stops;
	for (size_t i = 0; i < ps.n; i++)
		tone_map(&ps.p[i], &o, stops);
	layout(&ps, &o);
	for (size_t i = 0; i < ps.n; i++)
		free(ps.p[i].rgb);
	free(ps.p);
	mb_close_stdout();
	return 0;
}
