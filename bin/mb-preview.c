/* mb-preview - 8-bit pictures for people: images and tables of a stream,
 * tone mapped and laid out side by side in one TIFF or PNG; false colour of
 * one value a pixel, differences, and the colour bars that read them. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "mb.h"

static const char usage[] =
	"mb-preview [-e stops | -a] [-t srgb|signed|log|heat|diverging] [-d decades] [-r lo,hi] "
	"[-D] [-w width] [-c columns] [-g gap] [-f field [-n count]] -o out.tif|out.png input ...\n"
	"       mb-preview -B -t heat|diverging [-r lo,hi] [-w width] -o bar.png";

enum tone { TONE_SRGB, TONE_SIGNED, TONE_LOG, TONE_HEAT, TONE_DIVERGING };

struct options {
	double stops; /* -e */
	int autoexp;  /* -a */
	int have_stops;
	enum tone tone;    /* -t */
	double decades;    /* -d */
	double lo, hi;     /* -r: the value range of heat and diverging */
	int have_range;
	int diff;          /* -D: one panel, (Y(a) - Y(b)) / mean Y(b) */
	int bar;           /* -B: the colour bar alone */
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
	FILE *f = mb_fopen(path, "rb", NULL);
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

/* The false-colour maps, stops equally spaced in [0, 1] and interpolated
 * linearly in display values.  heat: dark blue through purple, red and
 * orange to pale yellow, brighter as the value grows (so it reads in grey
 * too); diverging: blue below the middle, white at it, red above. */
static const float heat_stops[][3] = {
	{ 0.05f, 0.03f, 0.25f }, { 0.35f, 0.05f, 0.55f }, { 0.80f, 0.20f, 0.35f },
	{ 0.98f, 0.60f, 0.10f }, { 1.00f, 0.98f, 0.75f },
};
static const float diverging_stops[][3] = {
	{ 0.10f, 0.25f, 0.75f }, { 0.55f, 0.70f, 0.95f }, { 0.97f, 0.97f, 0.97f },
	{ 0.95f, 0.65f, 0.55f }, { 0.75f, 0.10f, 0.10f },
};

static void
false_colour(enum tone t, double x, float *c)
{
	const float(*stops)[3] = t == TONE_HEAT ? heat_stops : diverging_stops;
	int n = 5;
	x = x < 0 ? 0 : x > 1 ? 1 : x;
	double f = x * (n - 1);
	int i = (int)f;
	if (i >= n - 1)
		i = n - 2;
	f -= i;
	for (int k = 0; k < 3; k++)
		c[k] = (float)(stops[i][k] + f * (stops[i + 1][k] - stops[i][k]));
}

static double
luminance(const float *c)
{
	return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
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
		if (o->tone == TONE_HEAT || o->tone == TONE_DIVERGING) {
			/* a grey panel's luminance is its value */
			false_colour(o->tone, (luminance(c) - o->lo) / (o->hi - o->lo), c);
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
			default: break;
			}
		}
	}
}

static int
is_png(const char *path)
{
	size_t n = strlen(path);
	return n >= 4 && strcasecmp(path + n - 4, ".png") == 0;
}

/* 8-bit TIFF, 8-bit sRGB PNG (the values are display values already) or
 * float OpenEXR */
static void
save(const char *path, const struct mb_image *img)
{
	if (is_png(path)) {
		struct mb_png *png = mb_png_open(path, img->width, img->height, 3, 8, MB_PNG_SRGB);
		for (int y = 0; y < img->height; y++)
			mb_png_row(png, img->pixels + (size_t)3 * (size_t)img->width * (size_t)y);
		mb_png_close(png);
		return;
	}
	struct mb_image_opts io = { 0 };
	io.bits = mb_image_format_by_name(path) == MB_IMG_TIFF ? 8 : 32;
	mb_image_save(path, img, &io);
}

/* -D: the two panels become one, the difference of their luminances
 * relative to the second's mean luminance (a signed picture for
 * -t diverging). */
static void
difference(struct panels *ps)
{
	if (ps->n != 2)
		mb_usage_error("-D takes two pictures, not %zu", ps->n);
	struct panel *a = &ps->p[0], *b = &ps->p[1];
	if (a->width != b->width || a->height != b->height)
		mb_die("-D: the pictures are %dx%d and %dx%d", a->width, a->height, b->width,
			b->height);
	size_t n = (size_t)a->width * (size_t)a->height, m = 0;
	double mean = 0;
	for (size_t i = 0; i < n; i++) {
		double y = luminance(b->rgb + 3 * i);
		if (isfinite(y)) {
			mean += y;
			m++;
		}
	}
	mean = m ? mean / (double)m : 0;
	for (size_t i = 0; i < n; i++) {
		double d = mean > 0 ? (luminance(a->rgb + 3 * i) - luminance(b->rgb + 3 * i)) / mean
				    : NAN;
		for (int c = 0; c < 3; c++)
			a->rgb[3 * i + c] = (float)d;
	}
	free(b->rgb);
	ps->n = 1;
}

/* -B: the colour bar, low values left, width x width/16 pixels */
static void
colour_bar(const struct options *o)
{
	int w = o->width > 0 ? o->width : 256, h = w / 16 > 4 ? w / 16 : 4;
	struct mb_image img;
	mb_image_alloc(&img, w, h, 3, NULL);
	for (int y = 0; y < h; y++)
		for (int x = 0; x < w; x++)
			false_colour(o->tone, (x + 0.5) / w,
				img.pixels + 3 * ((size_t)y * (size_t)w + (size_t)x));
	save(o->out, &img);
	mb_image_free(&img);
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
	save(o->out, &img);
	mb_image_free(&img);
	free(row_h);
	free(col_w);
}

/* -t: the tone of the name */
static enum tone
parse_tone(const char *name)
{
	static const char *const names[] = {
		[TONE_SRGB] = "srgb", [TONE_SIGNED] = "signed", [TONE_LOG] = "log",
		[TONE_HEAT] = "heat", [TONE_DIVERGING] = "diverging"
	};
	for (int t = 0; t < 5; t++)
		if (strcmp(name, names[t]) == 0)
			return (enum tone)t;
	mb_usage_error("-t: '%s' is not srgb, signed, log, heat or diverging", name);
}

/* -r lo,hi */
static void
parse_range(const char *arg, struct options *o)
{
	char *comma = strchr(arg, ',');
	if (!comma)
		mb_usage_error("-r: '%s' is not lo,hi", arg);
	char lo[64];
	size_t n = (size_t)(comma - arg);
	if (n >= sizeof lo)
		mb_usage_error("-r: '%s' is not lo,hi", arg);
	memcpy(lo, arg, n);
	lo[n] = 0;
	o->lo = mb_opt_real(lo, -1e30, 1e30, "-r");
	o->hi = mb_opt_real(comma + 1, -1e30, 1e30, "-r");
	if (!(o->hi > o->lo))
		mb_usage_error("-r: '%s': hi must exceed lo", arg);
	o->have_range = 1;
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	o->tone = TONE_SRGB;
	o->decades = 4;
	o->gap = 4;
	o->count = 8;
	o->lo = 0;
	o->hi = 1;
	while ((c = getopt(argc, argv, "e:at:d:r:DBw:c:g:f:n:o:")) != -1) {
		switch (c) {
		case 'e':
			o->stops = mb_opt_real(optarg, -64, 64, "-e");
			o->have_stops = 1;
			break;
		case 'a': o->autoexp = 1; break;
		case 't': o->tone = parse_tone(optarg); break;
		case 'd': o->decades = mb_opt_real(optarg, 0.1, 30, "-d"); break;
		case 'r': parse_range(optarg, o); break;
		case 'D': o->diff = 1; break;
		case 'B': o->bar = 1; break;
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
	if (fmt != MB_IMG_TIFF && fmt != MB_IMG_EXR && !is_png(o->out))
		mb_usage_error("-o %s: the output is a TIFF (.tif, .tiff), a PNG (.png) or an "
			       "OpenEXR file (.exr)",
			o->out);
	int false_col = o->tone == TONE_HEAT || o->tone == TONE_DIVERGING;
	if (o->have_range && !false_col)
		mb_usage_error("-r applies to -t heat and diverging only");
	if (o->bar) {
		if (!false_col)
			mb_usage_error("-B needs -t heat or diverging");
		o->inputs = mb_operands(argc, argv, 0, 0, "-B takes no input", &o->ninputs);
		return;
	}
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
	if (o.bar) {
		colour_bar(&o);
		mb_close_stdout();
		return 0;
	}

	struct panels ps = { 0 };
	for (int i = 0; i < o.ninputs; i++) {
		if (is_stream(o.inputs[i]))
			add_stream(&ps, o.inputs[i], &o);
		else
			add_image(&ps, o.inputs[i]);
	}
	if (o.diff)
		difference(&ps);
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
