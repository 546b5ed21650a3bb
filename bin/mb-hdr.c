/*
 * mb-hdr - exposure brackets to radiance (Debevec & Malik 1997): the probe's
 * frame stream merged per point and LED, or TIFF brackets of a photo camera;
 * -c recovers the camera response instead (paper sec. 4.1, 4.2).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "probe/mb-hdr.h"

static const char usage[] = "mb-hdr [-ax] [-r response] [-l low] [-s high] "
			    "[-c response_out [-L lambda]] [-e times | -E list] [-o out.exr] "
			    "[-j threads] [frames.mbs | image.tif ...]";

#define MAX_BRACKET 32
#define MAX_SAMPLES 600

struct options {
	const char *response, *calibrate, *times, *list, *out;
	double low, high, lambda;
	int tiff;   /* TIFF brackets, not a frame stream */
	int shared; /* -a: one curve for every channel */
	int linear; /* -x: float brackets, taken as linear */
	int threads; /* -j */
	int nfiles;
	char **files;
};

/* Samples for the response recovery: nexp values per candidate pixel,
 * one set per curve. */
struct samples {
	int nexp;
	size_t n, cap;
	uint16_t *z;
	double *t;
};

/* Every stride-th sample value (interleaved, channels of them a pixel) goes
 * to the set of its channel, or to set 0 when the curve is shared. */
static void
add_samples(struct samples *sets, int channels, int nexp, const uint16_t *const *frames,
	const double *t, size_t npix, size_t stride)
{
	for (size_t p = stride / 2; p < npix; p += stride) {
		struct samples *s = &sets[channels > 1 ? p % channels : 0];
		if (s->nexp == 0)
			s->nexp = nexp;
		if (nexp != s->nexp)
			mb_die("calibration: brackets of %d and %d exposures cannot be mixed",
				s->nexp, nexp);
		if (s->n == s->cap) {
			s->cap = s->cap ? 2 * s->cap : 4096;
			s->z = mb_reallocarray(s->z, s->cap, nexp * sizeof *s->z);
			s->t = mb_reallocarray(s->t, s->cap, nexp * sizeof *s->t);
		}
		for (int j = 0; j < nexp; j++) {
			s->z[s->n * nexp + j] = frames[j][p];
			s->t[s->n * nexp + j] = t[j];
		}
		s->n++;
	}
}

static void
free_samples(struct samples *sets, int n)
{
	for (int c = 0; c < n; c++) {
		free(sets[c].z);
		free(sets[c].t);
	}
}

struct ranked {
	double key;
	size_t i;
};

static int
cmp_ranked(const void *a, const void *b)
{
	const struct ranked *x = a, *y = b;
	if (x->key != y->key)
		return x->key < y->key ? -1 : 1;
	return x->i < y->i ? -1 : x->i > y->i;
}

/* Picks up to MAX_SAMPLES candidates of one set spread evenly over the
 * range of their mean value (so that every part of the curve is seen, the
 * few bright pixels of a dark scene as much as the many dark ones), the
 * nearest unpicked candidate to each of MAX_SAMPLES evenly spaced values,
 * skipping those saturated or black in every exposure. */
static size_t
pick_samples(const struct samples *s, int bits, uint16_t **zo, double **to)
{
	double top = (double)((1L << bits) - 1);
	struct ranked *rk = mb_mallocarray(s->n ? s->n : 1, sizeof *rk);
	size_t m = 0;
	for (size_t i = 0; i < s->n; i++) {
		double sum = 0;
		int useful = 0;
		for (int j = 0; j < s->nexp; j++) {
			uint16_t z = s->z[i * s->nexp + j];
			sum += z;
			useful |= z > 0 && z < top;
		}
		if (useful)
			rk[m++] = (struct ranked){ sum, i };
	}
	qsort(rk, m, sizeof *rk, cmp_ranked);
	size_t ns = m < MAX_SAMPLES ? m : MAX_SAMPLES;
	uint16_t *z = mb_mallocarray(ns * s->nexp + 1, sizeof *z);
	double *t = mb_mallocarray(ns * s->nexp + 1, sizeof *t);
	unsigned char *taken = mb_calloc(m ? m : 1, 1);
	double lo = m ? rk[0].key : 0, hi = m ? rk[m - 1].key : 0;
	for (size_t k = 0; k < ns; k++) {
		double want = lo + (k + 0.5) * (hi - lo) / ns;
		size_t a = 0, b = m; /* the first key >= want */
		while (a < b) {
			size_t c = a + (b - a) / 2;
			if (rk[c].key < want)
				a = c + 1;
			else
				b = c;
		}
		/* the nearest unpicked on either side (ns <= m: one exists) */
		size_t up = a, dn = a;
		while (up < m && taken[up])
			up++;
		while (dn > 0 && (dn == m || taken[dn]))
			dn--;
		int dn_ok = dn < m && !taken[dn];
		size_t pick = up < m && (!dn_ok || rk[up].key - want <= want - rk[dn].key) ? up : dn;
		taken[pick] = 1;
		size_t i = rk[pick].i;
		memcpy(&z[k * s->nexp], &s->z[i * s->nexp], s->nexp * sizeof *z);
		memcpy(&t[k * s->nexp], &s->t[i * s->nexp], s->nexp * sizeof *t);
	}
	free(taken);
	free(rk);
	*zo = z;
	*to = t;
	return ns;
}

struct pick_job {
	const struct samples *sets;
	int bits;
	uint16_t *z[MB_RESPONSE_MAX_CHANNELS];
	double *t[MB_RESPONSE_MAX_CHANNELS];
	size_t ns[MB_RESPONSE_MAX_CHANNELS];
};

static void
pick_block(void *ctx, int c, void *scratch)
{
	struct pick_job *jb = ctx;
	(void)scratch;
	jb->ns[c] = pick_samples(&jb->sets[c], jb->bits, &jb->z[c], &jb->t[c]);
}

/* One curve per set (channels of them, named by names), solved and saved;
 * the channels' samples picked and their curves solved a thread each. */
static void
calibrate(const struct options *o, const struct samples *sets, int channels,
	const char *const *names, int bits, struct mb_response *r)
{
	for (int c = 0; c < channels; c++)
		if (sets[c].n == 0)
			mb_die("calibration: no pixels");
	struct pick_job jb = { .sets = sets, .bits = bits };
	mb_run_blocks(&(struct mb_blocks){ .nblocks = channels, .run = pick_block, .ctx = &jb },
		o->threads);
	if (mb_response_recover_channels(r, bits, channels, names, jb.ns, sets[0].nexp,
		    (const uint16_t *const *)jb.z, (const double *const *)jb.t, o->lambda,
		    o->threads))
		mb_die("calibration: the system is singular (%zu samples of %d exposures)",
			jb.ns[0], sets[0].nexp);
	mb_response_save(o->calibrate, r);
	for (int c = 0; c < channels; c++) {
		free(jb.z[c]);
		free(jb.t[c]);
	}
}

/* The response for channels named names (NULL: a mosaic, one curve). */
static void
load_response(const struct options *o, int bits, int channels, char *const *names,
	struct mb_response *r)
{
	if (!o->response) {
		mb_response_linear(r, bits);
		return;
	}
	mb_response_load(o->response, r);
	if (r->bits != bits)
		mb_die("%s: response for %d-bit samples, input has %d", o->response, r->bits, bits);
	if (r->channels == 1)
		return;
	if (!names || r->channels != channels)
		mb_die("%s: curves for %d channels, input has %d", o->response, r->channels,
			names ? channels : 1);
	for (int c = 0; c < channels; c++)
		if (strcmp(r->names[c], names[c]))
			mb_die("%s: curve %d is for channel %s, input's is %s", o->response, c + 1,
				r->names[c], names[c]);
}

/* ---- the probe's frame stream ---- */

struct group {
	int n, point, led;
	uint16_t *pix[MAX_BRACKET];
	double t[MAX_BRACKET];
	unsigned char *first; /* the first record (for the fields passed on) */
};

static void
frames_mode(const struct options *o, const char *path)
{
	struct mbs_reader *rd = mbs_open(path);
	const struct mbs_header *in = mbs_reader_header(rd);
	struct mb_framestream f;
	mb_framestream_find(&f, in, mbs_reader_name(rd));
	struct mb_response resp;
	load_response(o, f.bits, 1, NULL, &resp);
	struct mb_merger mg;
	mb_merger_init(&mg, &resp, 1, o->low, o->high);

	struct mbs_header oh;
	struct mbs_writer *w = NULL;
	int *pass_in = NULL, *pass_out = NULL, npass = 0;
	const struct mbs_field *orad = NULL, *oflags = NULL;
	if (!o->calibrate) {
		mbs_header_derive(&oh, in);
		for (const char *k = "exposure"; k; k = !strcmp(k, "exposure") ? "sequence"
				: !strcmp(k, "sequence")                       ? "pixels"
									       : NULL)
			mbs_remove_field(&oh, mbs_find_field(&oh, k));
		mbs_set(&oh, "RESPONSE", "%s", o->response ? o->response : "linear");
		oh.count = -1; /* groups, not frames: known only at the end */
		mbs_set(&oh, "HDR_LOW", "%g", o->low);
		mbs_set(&oh, "HDR_HIGH", "%g", o->high);
		mbs_add_field(&oh, "radiance", MBS_F32, f.npix);
		mbs_add_field(&oh, "flags", MBS_U8, f.npix);
		orad = &oh.fields[mbs_find_field(&oh, "radiance")];
		oflags = &oh.fields[mbs_find_field(&oh, "flags")];
		pass_in = mb_mallocarray(oh.nfields, sizeof *pass_in);
		pass_out = mb_mallocarray(oh.nfields, sizeof *pass_out);
		for (size_t k = 0; k < oh.nfields; k++) {
			int fi = mbs_find_field(in, oh.fields[k].name);
			if (fi >= 0) {
				pass_in[npass] = fi;
				pass_out[npass++] = (int)k;
			}
		}
		w = mbs_create(NULL, &oh);
	}

	struct group g = { 0 };
	for (int j = 0; j < MAX_BRACKET; j++)
		g.pix[j] = mb_mallocarray(f.npix, sizeof(uint16_t));
	g.first = mb_malloc(in->record_size);
	unsigned char *orec = w ? mb_calloc(1, oh.record_size) : NULL;
	float *rad = mb_mallocarray(f.npix, sizeof *rad);
	uint8_t *flags = mb_malloc(f.npix);
	struct samples smp = { 0 };
	long long groups = 0;
	double *tmp = mb_mallocarray(f.npix, sizeof *tmp);

	for (;;) {
		const unsigned char *rec = mbs_read(rd);
		int64_t pt = 0, led = 0;
		if (rec) {
			mbs_get_i64(f.point, rec, &pt);
			mbs_get_i64(f.led, rec, &led);
		}
		if (g.n && (!rec || pt != g.point || led != g.led)) {
			const uint16_t *const *fr = (const uint16_t *const *)g.pix;
			if (o->calibrate) {
				add_samples(&smp, 1, g.n, fr, g.t, f.npix, 61);
			} else {
				mb_merge(&mg, g.n, fr, g.t, f.npix, rad, flags, o->threads);
				memset(orec, 0, oh.record_size);
				for (int k = 0; k < npass; k++)
					memcpy(orec + oh.fields[pass_out[k]].offset,
						g.first + in->fields[pass_in[k]].offset,
						oh.fields[pass_out[k]].size);
				mbs_put_f32(orad, orec, rad);
				memcpy(orec + oflags->offset, flags, f.npix);
				mbs_write(w, orec);
			}
			groups++;
			g.n = 0;
		}
		if (!rec)
			break;
		if (g.n == MAX_BRACKET)
			mbs_die_record(rd, "more than %d exposures for point %lld LED %lld",
				MAX_BRACKET, (long long)pt, (long long)led);
		double t;
		mbs_get_f64(f.exposure, rec, &t);
		if (!(t > 0) || !isfinite(t))
			mbs_die_record(rd, "exposure %g is not positive", t);
		if (g.n == 0) {
			g.point = (int)pt;
			g.led = (int)led;
			memcpy(g.first, rec, in->record_size);
		}
		g.t[g.n] = t;
		mbs_get_f64(f.pixels, rec, tmp);
		double zmax = (double)((1L << f.bits) - 1);
		for (size_t p = 0; p < f.npix; p++) {
			if (tmp[p] > zmax)
				mbs_die_record(rd, "pixel value %g above %d bits", tmp[p], f.bits);
			g.pix[g.n][p] = (uint16_t)tmp[p];
		}
		g.n++;
	}
	if (o->calibrate)
		calibrate(o, &smp, 1, NULL, f.bits, &resp);
	else
		mbs_finish(w);
	mbs_close(rd);
	if (w)
		mbs_header_free(&oh);
	for (int j = 0; j < MAX_BRACKET; j++)
		free(g.pix[j]);
	free(g.first);
	free(orec);
	free(rad);
	free(flags);
	free(tmp);
	free(pass_in);
	free(pass_out);
	free_samples(&smp, 1);
	mb_merger_free(&mg);
}

/* ---- TIFF brackets ---- */

/* "0.004", "1/250" */
static int
parse_time(const char *s, double *t)
{
	const char *slash = strchr(s, '/');
	double num, den = 1;
	if (slash) {
		char buf[64];
		size_t n = (size_t)(slash - s);
		if (n >= sizeof buf)
			return -1;
		memcpy(buf, s, n);
		buf[n] = 0;
		if (mb_str_real(buf, 1e-12, 1e6, &num) || mb_str_real(slash + 1, 1e-12, 1e12, &den))
			return -1;
	} else if (mb_str_real(s, 1e-12, 1e6, &num)) {
		return -1;
	}
	*t = num / den;
	return *t > 0 && isfinite(*t) ? 0 : -1;
}

static int
read_list(const char *path, char ***names, double *t)
{
	struct mb_lines in;
	char *line;
	int n = 0;
	*names = NULL;
	mb_lines_open(&in, path, 0);
	while ((line = mb_lines_next(&in))) {
		char *sp = strrchr(line, ' ');
		if (!sp)
			mb_die("%s: line %d: expected 'file time'", path, in.lineno);
		*sp = 0;
		if (n == MAX_BRACKET)
			mb_die("%s: more than %d images", path, MAX_BRACKET);
		if (parse_time(sp + 1, &t[n]))
			mb_die("%s: line %d: bad exposure time '%s'", path, in.lineno, sp + 1);
		*names = mb_reallocarray(*names, n + 1, sizeof **names);
		(*names)[n++] = mb_strdup(line);
	}
	mb_lines_close(&in);
	if (n == 0)
		mb_die("%s: no images", path);
	return n;
}

static size_t
gcd(size_t a, size_t b)
{
	while (b) {
		size_t r = a % b;
		a = b;
		b = r;
	}
	return a;
}

/* Brackets are camera images: integer codes through the camera's response.
 * EXR (float or half) and RGBE hold linear values already; merged as
 * brackets they would be clamped to full scale and requantised, so they
 * are refused unless -x says to take them as linear. */
static void
check_bracket(const struct options *o, const char *path)
{
	enum mb_image_format f = mb_image_format_of(path);
	if (o->linear || (f != MB_IMG_EXR && f != MB_IMG_RGBE))
		return;
	mb_die("%s: %s holds linear floats, not a camera bracket (-x takes it as linear)", path,
		f == MB_IMG_EXR ? "an EXR" : "a Radiance RGBE picture");
}

/* the depth of the codes: the file's, or 16 for floats taken as linear (-x) */
static int
bracket_bits(const struct mb_image *img)
{
	return img->bits == 8 || img->bits == 16 ? img->bits : 16;
}

/* The bracket's exposure times: from -e, or the list of -E (which names
 * the images too), or none yet (EXIF); the image count. */
static int
bracket_times(const struct options *o, int n, char ***names, double *t, char ***list)
{
	*list = NULL;
	if (o->list) {
		n = read_list(o->list, list, t);
		*names = *list;
	} else if (o->times) {
		char *copy = mb_strdup(o->times), *save = NULL;
		int k = 0;
		for (char *tok = strtok_r(copy, ",", &save); tok;
			tok = strtok_r(NULL, ",", &save)) {
			if (k == MAX_BRACKET || parse_time(tok, &t[k]))
				mb_usage_error("-e: bad exposure time '%s'", tok);
			k++;
		}
		free(copy);
		if (k != n)
			mb_usage_error("-e: %d times for %d images", k, n);
	}
	if (n > MAX_BRACKET)
		mb_usage_error("more than %d images", MAX_BRACKET);
	return n;
}

/* Each bracket read once, its integer samples kept as they are (no float
 * copy: mb_image_load_codes); only floats taken as linear (-x) are
 * converted.  img keeps each image's size, names and depth; returns the
 * samples an image. */
static size_t
load_brackets(const struct options *o, int n, char **names, double *t, struct mb_image *img,
	uint16_t **codes)
{
	size_t nval = 0;
	for (int j = 0; j < n; j++) {
		check_bracket(o, names[j]);
		mb_image_load_codes(names[j], &img[j]);
		int integer = mb_image_format_of(names[j]) == MB_IMG_TIFF && img[j].codes;
		if (!integer && !o->linear)
			mb_die("%s: a bracket needs 8- or 16-bit integer samples, not %d-bit float "
			       "(-x takes float brackets as linear)",
				names[j], img[j].bits);
		if (j &&
			(img[j].width != img[0].width || img[j].height != img[0].height ||
				img[j].channels != img[0].channels || img[j].bits != img[0].bits))
			mb_die("%s: size, channels or depth differ from %s", names[j], names[0]);
		if (!o->list && !o->times) {
			if (!(img[j].exposure_time > 0))
				mb_die("%s: no EXIF ExposureTime (give -e or -E)", names[j]);
			t[j] = img[j].exposure_time;
		}
		nval = (size_t)img[j].width * img[j].height * img[j].channels;
		if (img[j].codes) {
			codes[j] = img[j].codes;
			img[j].codes = NULL;
			continue;
		}
		double top = (double)((1L << bracket_bits(&img[j])) - 1);
		codes[j] = mb_mallocarray(nval, sizeof **codes);
		for (size_t p = 0; p < nval; p++)
			codes[j][p] = (uint16_t)lrint(fmin(fmax(img[j].pixels[p], 0), 1) * top);
		free(img[j].pixels);
		img[j].pixels = NULL;
	}
	return nval;
}

/* -c on TIFF brackets: the curves, saved, into r */
static void
calibrate_brackets(const struct options *o, int n, const char *name0, const struct mb_image *img0,
	const uint16_t *const *codes, const double *t, size_t nval, struct mb_response *r)
{
	struct samples smp[MB_RESPONSE_MAX_CHANNELS] = { 0 };
	int nch = img0->channels, curves = o->shared ? 1 : nch;
	if (curves > MB_RESPONSE_MAX_CHANNELS)
		mb_die("%s: %d channels (at most %d curves; -a shares one)", name0, nch,
			MB_RESPONSE_MAX_CHANNELS);
	/* about 20000 candidates a curve; a stride prime to the channel count
	 * visits every channel */
	size_t stride = nval / (20000 * (size_t)curves);
	stride = stride > 1 ? stride : 1;
	while (stride > 1 && gcd(stride, (size_t)nch) != 1)
		stride++;
	add_samples(smp, curves, n, codes, t, nval, stride);
	calibrate(o, smp, curves, (const char *const *)img0->names, bracket_bits(img0), r);
	free_samples(smp, curves);
}

/* The merge through resp to -o, or a spatial stream on stdout, in bands
 * of rows (about 2^20 samples each) merged and written in turn: no image of
 * the whole result is held. */
static void
merge_brackets(const struct options *o, int n, const struct mb_image *img0,
	const uint16_t *const *frames, const double *t, const struct mb_response *resp)
{
	struct mb_merger mg;
	mb_merger_init(&mg, resp, img0->channels, o->low, o->high);
	int width = img0->width, height = img0->height;
	size_t nch = (size_t)img0->channels, row = (size_t)width * nch;
	int band = (int)(((size_t)1 << 20) / row);
	band = band < 1 ? 1 : band > height ? height : band;
	float *rad = mb_mallocarray((size_t)band * row, sizeof *rad);
	uint8_t *flags = o->out ? NULL : mb_malloc((size_t)band * row);
	struct mb_image_writer *iw = NULL;
	struct mbs_writer *sw = NULL;
	struct mbs_header h;
	unsigned char *rec = NULL;
	if (o->out) {
		iw = mb_image_writer_open(o->out, MB_IMG_UNKNOWN, width, height, (int)nch,
			(const char *const *)img0->names,
			&(struct mb_image_opts){ .history = mb_cmdline(), .threads = o->threads });
	} else {
		mbs_header_init(&h);
		mbs_history(&h, mb_cmdline());
		h.width = width;
		h.height = height;
		h.count = (int64_t)width * height;
		mbs_set(&h, "RESPONSE", "%s", o->response ? o->response : "linear");
		mbs_add_field(&h, "radiance", MBS_F32, nch);
		mbs_add_field(&h, "flags", MBS_U8, nch);
		sw = mbs_create(NULL, &h);
		rec = mb_malloc(h.record_size);
	}
	for (int y = 0; y < height; y += band) {
		int rows = height - y < band ? height - y : band;
		const uint16_t *fr[MAX_BRACKET];
		for (int j = 0; j < n; j++)
			fr[j] = frames[j] + (size_t)y * row;
		mb_merge(&mg, n, fr, t, (size_t)rows * row, rad, flags, o->threads);
		if (iw) {
			mb_image_writer_rows(iw, rad, rows);
			continue;
		}
		for (size_t p = 0; p < (size_t)rows * width; p++) {
			mbs_put_f32(&h.fields[0], rec, &rad[p * nch]);
			memcpy(rec + h.fields[1].offset, &flags[p * nch], nch);
			mbs_write(sw, rec);
		}
	}
	if (iw) {
		mb_image_writer_close(iw);
	} else {
		mbs_finish(sw);
		mbs_header_free(&h);
	}
	free(rec);
	free(rad);
	free(flags);
	mb_merger_free(&mg);
}

static void
tiff_mode(const struct options *o, int n, char **names)
{
	double t[MAX_BRACKET];
	char **list;
	n = bracket_times(o, n, &names, t, &list);
	struct mb_image img[MAX_BRACKET];
	uint16_t *codes[MAX_BRACKET];
	size_t nval = load_brackets(o, n, names, t, img, codes);
	const uint16_t *const *frames = (const uint16_t *const *)codes;
	struct mb_response resp;
	if (o->calibrate)
		calibrate_brackets(o, n, names[0], &img[0], frames, t, nval, &resp);
	else
		load_response(o, bracket_bits(&img[0]), img[0].channels, img[0].names, &resp);
	if (!o->calibrate || o->out)
		merge_brackets(o, n, &img[0], frames, t, &resp);
	for (int j = 0; j < n; j++) {
		free(codes[j]);
		mb_image_free(&img[j]);
	}
	if (list) {
		for (int j = 0; j < n; j++)
			free(list[j]);
		free(list);
	}
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const struct options defaults = {
		.low = 0.005, .high = 0.98, .lambda = 20, .threads = 2
	};
	int c;
	*o = defaults;
	while ((c = getopt(argc, argv, "axr:l:s:c:L:e:E:o:j:")) != -1) {
		switch (c) {
		case 'a': o->shared = 1; break;
		case 'x': o->linear = 1; break;
		case 'r': o->response = optarg; break;
		case 'l': o->low = mb_opt_real(optarg, 0, 0.5, "-l"); break;
		case 's': o->high = mb_opt_real(optarg, 0.5, 1, "-s"); break;
		case 'c': o->calibrate = optarg; break;
		case 'L': o->lambda = mb_opt_real(optarg, 0, 1e6, "-L"); break;
		case 'e': o->times = optarg; break;
		case 'E': o->list = optarg; break;
		case 'o': o->out = optarg; break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	}
	o->files = mb_operands(argc, argv, 0, -1, NULL, &o->nfiles);
	if (o->calibrate && o->response)
		mb_usage_error("-c and -r conflict");
	if (o->times && o->list)
		mb_usage_error("-e and -E conflict");
	if (o->linear && (o->response || o->calibrate))
		mb_usage_error("-x (linear brackets) conflicts with -r and -c");
	if (o->shared && !o->calibrate)
		mb_usage_error("-a is for -c");
	/* TIFF brackets, or a frame stream */
	o->tiff = o->list || o->times || o->nfiles > 1 ||
		(o->nfiles == 1 && strcmp(o->files[0], "-") &&
			mb_image_format_of(o->files[0]) != MB_IMG_UNKNOWN);
	if (o->tiff) {
		if (o->list && o->nfiles)
			mb_usage_error("-E names the images; no file arguments");
		if (!o->list && o->nfiles == 0)
			mb_usage_error("no images");
	} else if (o->out) {
		mb_usage_error("-o is for TIFF brackets; frame streams go to stdout");
	}
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_blas_threads(1); /* the threads are -j's: curves the same for any count */
	if (o.tiff)
		tiff_mode(&o, o.nfiles, o.files);
	else
		frames_mode(&o, o.nfiles ? o.files[0] : "-");
	if (o.calibrate || o.out)
		mb_close_stdout(); /* else mbs_finish closed it */
	return 0;
}
