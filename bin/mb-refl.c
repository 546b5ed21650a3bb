/*
 * mb-refl - reflectance samples of the probe by eq. 18: the HDR images of a
 * point divided by the cosine and the intensity of each LED, cropped to the
 * condenser disc, the top LED's hole filled by harmonic interpolation, and a
 * point discarded when the pixels around its hole vary too much (paper
 * sec. 4.1).
 *
 * A colour camera's frames (BAYER=BGGR) are a raw mosaic: each sample is
 * first divided by (n.i_l) L_l colour_c of its own channel, which makes a
 * white-balanced mosaic of reflectance, then demosaiced within the usable
 * pixels (in the disc, out of the hole).  Two methods: bilinear (the
 * default) and edge-aware (-d edge: Hamilton-Adams green, colour-difference
 * red and blue; dividing first matters there, as the differences R - G and
 * B - G of a coloured diffuse term under a neutral lobe are then constant).
 * Noiseless, edge-aware halves the demosaicing error (relative L2 0.09%
 * to 0.05% on broad lobes, 0.83% to 0.46% with a sharp one); with the
 * sensor's shot and read noise the bilinear mean of 2-4 samples is the more
 * accurate (1.6% against 1.9%, 3.0% against 3.7%), since the Laplacian term
 * adds the noise of three more samples, and at the peaks the two tie.  So
 * bilinear is the default.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "probe/mb-device.h"
#include "probe/mb-demosaic.h"

static const char usage[] = "mb-refl -c device.cal [-t ratio] [-d edge|bilinear] [-v] [hdr.mbs]";

enum { V_OUTSIDE = 0, V_MEASURED = 1, V_FILLED = 2, V_UNRELIABLE = 3 };

enum { D_EDGE, D_BILINEAR };

struct options {
	const char *device;
	const char *input; /* "-": stdin */
	double ratio;
	int verbose, demosaic;
};

struct slice {
	unsigned char *in; /* the input record */
	int led;
};

struct refl {
	const struct options *o;
	struct mb_device dev;
	struct mbs_reader *rd;
	const struct mbs_field *point, *led, *radiance, *flags;
	struct mbs_header oh;
	struct mbs_writer *w;
	const struct mbs_field *olight, *orho, *ovalid;
	int *pass_in, *pass_out, npass;
	int x0, y0, S;
	size_t npix;
	float *rad, *rho;
	uint8_t *fl, *valid;
	/* colour (BAYER=BGGR): the frame's usable samples (in the disc, not in
	 * the hole), the white-balanced mosaic, the demosaiced frame (RGB
	 * innermost), which pixels used a flagged sample, which lack a channel
	 * (too far from any usable sample of it: filled like the hole), one
	 * channel of the crop for the fill */
	int colour;
	uint8_t *good, *tainted, *lacking;
	float *mosaic, *rgb, *plane;
	double luma[3];
	int *hole; /* crop indices of the hole pixels */
	size_t nhole;
	unsigned char *orec;
	long long points, discarded;
};

/* ---- colour: the BGGR mosaic ---- */

/* r->rad (and r->fl) of LED led into r->rgb: the white-balanced mosaic,
 * demosaiced */
static void
demosaic(struct refl *r, int led)
{
	const struct mb_device *d = &r->dev;
	const struct mb_led *e = &d->led[led];
	int W = d->width, H = d->height;
	double denom[3];
	for (int c = 0; c < 3; c++)
		denom[c] = e->dir[2] * e->intensity * e->colour[c];
	for (int j = 0; j < H; j++)
		for (int i = 0; i < W; i++) {
			size_t p = (size_t)j * W + i;
			r->mosaic[p] = r->good[p] ? (float)(r->rad[p] / denom[mb_bayer_bggr(i, j)])
						  : 0;
		}
	struct mb_demosaic dm = { W, H, r->o->demosaic == D_EDGE, r->good, r->mosaic, r->fl, r->rgb,
		r->tainted, r->lacking };
	mb_demosaic_bggr(&dm);
}

/* one slice's radiance and flags, demosaiced when a mosaic */
static void
prepare(struct refl *r, const unsigned char *in, int led)
{
	mbs_get_f32(r->radiance, in, r->rad);
	if (r->flags) {
		double *tmp = mb_mallocarray(r->npix, sizeof *tmp);
		mbs_get_f64(r->flags, in, tmp);
		for (size_t p = 0; p < r->npix; p++)
			r->fl[p] = (uint8_t)tmp[p];
		free(tmp);
	}
	if (r->colour)
		demosaic(r, led);
}

/* max/min of the radiance on the ring around the hole (within the disc):
 * the paper's test for high-frequency content under the hole.  Colour: of
 * the luminance of the demosaiced reflectance, which a highlight raises as
 * much as it raises mono radiance, where a single dim channel (the blue of a
 * red paint) would be all noise. */
static double
ring_ratio(const struct refl *r, const float *rad)
{
	const struct mb_device *d = &r->dev;
	double lo = HUGE_VAL, hi = -HUGE_VAL, r0 = d->hole_r, r1 = d->hole_r + d->ring;
	int i0 = (int)floor(d->hole_x - r1), i1 = (int)ceil(d->hole_x + r1);
	int j0 = (int)floor(d->hole_y - r1), j1 = (int)ceil(d->hole_y + r1);
	double o[3];
	for (int j = j0; j <= j1; j++)
		for (int i = i0; i <= i1; i++) {
			if (i < 0 || j < 0 || i >= d->width || j >= d->height)
				continue;
			double dist = hypot(i + 0.5 - d->hole_x, j + 0.5 - d->hole_y);
			if (dist <= r0 || dist > r1 || mb_device_view(d, i + 0.5, j + 0.5, o))
				continue;
			size_t p = (size_t)j * d->width + i;
			double v = rad[p];
			if (r->colour) {
				if (r->lacking[p])
					continue;
				v = r->luma[0] * r->rgb[3 * p] + r->luma[1] * r->rgb[3 * p + 1] +
					r->luma[2] * r->rgb[3 * p + 2];
			}
			if (v < lo)
				lo = v;
			if (v > hi)
				hi = v;
		}
	if (hi < lo)
		return 1; /* no ring (a device without a hole) */
	return lo > 0 ? hi / lo : HUGE_VAL;
}

/* Harmonic interpolation over the hole: Laplace's equation with the
 * surrounding measured pixels as boundary, by successive over-relaxation. */
static void
fill_hole(const struct refl *r, float *rho)
{
	if (!r->nhole)
		return;
	int S = r->S;
	double mean = 0, scale = 0;
	size_t nb = 0;
	for (int j = 0; j < S; j++)
		for (int i = 0; i < S; i++)
			if (r->valid[j * S + i] == V_MEASURED ||
				r->valid[j * S + i] == V_UNRELIABLE) {
				double v = rho[j * S + i];
				if (v > scale)
					scale = v;
			}
	for (size_t k = 0; k < r->nhole; k++) {
		int p = r->hole[k], i = p % S, j = p / S;
		const int nbr[4] = { p - 1, p + 1, p - S, p + S };
		const int ok[4] = { i > 0, i<S - 1, j> 0, j < S - 1 };
		for (int q = 0; q < 4; q++)
			if (ok[q] && r->valid[nbr[q]] != V_FILLED && r->valid[nbr[q]] != V_OUTSIDE)
				mean += rho[nbr[q]], nb++;
	}
	mean = nb ? mean / nb : 0;
	for (size_t k = 0; k < r->nhole; k++)
		rho[r->hole[k]] = (float)mean;
	double tol = 1e-7 * (scale > 0 ? scale : 1);
	for (int it = 0; it < 20000; it++) {
		double change = 0;
		for (size_t k = 0; k < r->nhole; k++) {
			int p = r->hole[k], i = p % S, j = p / S;
			const int nbr[4] = { p - 1, p + 1, p - S, p + S };
			const int ok[4] = { i > 0, i<S - 1, j> 0, j < S - 1 };
			double sum = 0;
			int n = 0;
			for (int q = 0; q < 4; q++)
				if (ok[q] && r->valid[nbr[q]] != V_OUTSIDE)
					sum += rho[nbr[q]], n++;
			if (!n)
				continue;
			double nv = rho[p] + 1.8 * (sum / n - rho[p]);
			if (fabs(nv - rho[p]) > change)
				change = fabs(nv - rho[p]);
			rho[p] = (float)nv;
		}
		if (change < tol)
			break;
	}
}

/* the demosaiced crop, RGB innermost; hole and lacking pixels filled per
 * channel */
static void
colour_slice(struct refl *r)
{
	const struct mb_device *d = &r->dev;
	int S = r->S;
	size_t S2 = (size_t)S * S;
	for (int j = 0; j < S; j++)
		for (int i = 0; i < S; i++) {
			int fx = r->x0 + i, fy = r->y0 + j;
			size_t fp = (size_t)fy * d->width + fx, cp = (size_t)j * S + i;
			double o[3];
			for (int c = 0; c < 3; c++)
				r->rho[3 * cp + c] = 0;
			if (mb_device_view(d, fx + 0.5, fy + 0.5, o)) {
				r->valid[cp] = V_OUTSIDE;
			} else if (!r->good[fp] || r->lacking[fp]) {
				r->valid[cp] = V_FILLED;
			} else {
				for (int c = 0; c < 3; c++)
					r->rho[3 * cp + c] = r->rgb[3 * fp + c];
				r->valid[cp] = r->tainted[fp] ? V_UNRELIABLE : V_MEASURED;
			}
		}
	for (int c = 0; c < 3; c++) {
		for (size_t p = 0; p < S2; p++)
			r->plane[p] = r->rho[3 * p + c];
		fill_hole(r, r->plane);
		for (size_t k = 0; k < r->nhole; k++)
			r->rho[3 * (size_t)r->hole[k] + c] = r->plane[r->hole[k]];
	}
}

static void
write_slice(struct refl *r, const unsigned char *in, int led)
{
	const struct mb_device *d = &r->dev;
	const struct mb_led *e = &d->led[led];
	int S = r->S;
	double denom = e->dir[2] * e->intensity;
	for (int j = 0; j < S && !r->colour; j++)
		for (int i = 0; i < S; i++) {
			int fx = r->x0 + i, fy = r->y0 + j;
			size_t fp = (size_t)fy * d->width + fx, cp = (size_t)j * S + i;
			double o[3];
			if (mb_device_view(d, fx + 0.5, fy + 0.5, o)) {
				r->rho[cp] = 0;
				r->valid[cp] = V_OUTSIDE;
			} else if (mb_device_in_hole(d, fx, fy)) {
				r->rho[cp] = 0;
				r->valid[cp] = V_FILLED;
			} else {
				r->rho[cp] = (float)(r->rad[fp] / denom);
				r->valid[cp] = r->fl && r->fl[fp] ? V_UNRELIABLE : V_MEASURED;
			}
		}
	if (r->colour)
		colour_slice(r);
	else
		fill_hole(r, r->rho);
	memset(r->orec, 0, r->oh.record_size);
	for (int k = 0; k < r->npass; k++)
		memcpy(r->orec + r->oh.fields[r->pass_out[k]].offset,
			in + mbs_reader_header(r->rd)->fields[r->pass_in[k]].offset,
			r->oh.fields[r->pass_out[k]].size);
	float light[3] = { (float)e->dir[0], (float)e->dir[1], (float)e->dir[2] };
	mbs_put_f32(r->olight, r->orec, light);
	mbs_put_f32(r->orho, r->orec, r->rho);
	memcpy(r->orec + r->ovalid->offset, r->valid, (size_t)S * S);
	mbs_write(r->w, r->orec);
}

static void
finish_point(struct refl *r, struct slice *sl, int n, long long point)
{
	if (!n)
		return;
	r->points++;
	for (int k = 0; k < n; k++) {
		prepare(r, sl[k].in, sl[k].led);
		double q = ring_ratio(r, r->rad);
		if (q > r->o->ratio) {
			r->discarded++;
			if (r->o->verbose)
				mb_warn("point %lld discarded: max/min %.3g around the hole under "
					"LED %d",
					point, q, sl[k].led);
			return;
		}
	}
	for (int k = 0; k < n; k++) {
		prepare(r, sl[k].in, sl[k].led);
		write_slice(r, sl[k].in, sl[k].led);
	}
	mbs_flush(r->w);
}

static void
setup(struct refl *r, const char *path)
{
	mb_device_load(r->o->device, &r->dev);
	r->rd = mbs_open(path);
	const struct mbs_header *h = mbs_reader_header(r->rd);
	const char *name = mbs_reader_name(r->rd);
	long fw = (long)mbs_need_int(h, "FRAME_WIDTH", 1, 16384, name);
	long fh = (long)mbs_need_int(h, "FRAME_HEIGHT", 1, 16384, name);
	if (fw != r->dev.width || fh != r->dev.height)
		mb_die("%s: frames of %ldx%ld, the device has %dx%d", name, fw, fh, r->dev.width,
			r->dev.height);
	r->npix = (size_t)fw * fh;
	r->point = mbs_need_field(h, "point", 1, name);
	r->led = mbs_need_field(h, "led", 1, name);
	r->radiance = mbs_need_field(h, "radiance", r->npix, name);
	r->flags = mbs_find_field(h, "flags") >= 0 ? mbs_need_field(h, "flags", r->npix, name)
						   : NULL;
	r->S = r->dev.crop;
	mb_device_crop_origin(&r->dev, &r->x0, &r->y0);
	const char *bayer = mbs_get(h, "BAYER");
	if (bayer) {
		if (strcmp(bayer, "BGGR"))
			mb_die("%s: BAYER=%s: only BGGR mosaics are known", name, bayer);
		r->colour = 1;
		for (int l = 0; l < r->dev.nleds; l++)
			for (int c = 0; c < 3; c++)
				if (!(r->dev.led[l].colour[c] > 0))
					mb_die("%s: LED %d has no %s: a mosaic's %s reflectance is "
					       "unknown under it",
						r->o->device, l,
						c == 0           ? "red"
							: c == 1 ? "green"
								 : "blue",
						c == 0           ? "red"
							: c == 1 ? "green"
								 : "blue");
		/* Rec. 709 luminance, for the discard test */
		r->luma[0] = 0.2126, r->luma[1] = 0.7152, r->luma[2] = 0.0722;
	}
	int nch = r->colour ? 3 : 1;

	mbs_header_derive(&r->oh, h);
	r->oh.count = -1;
	mbs_remove_field(&r->oh, mbs_find_field(&r->oh, "radiance"));
	if (r->flags)
		mbs_remove_field(&r->oh, mbs_find_field(&r->oh, "flags"));
	mb_device_to_header(&r->dev, &r->oh);
	mbs_set(&r->oh, "DEVICE_FILE", "%s", r->o->device);
	mbs_set(&r->oh, "CROP_ORIGIN", "%d,%d", r->x0, r->y0);
	mbs_set(&r->oh, "DISCARD_RATIO", "%g", r->o->ratio);
	if (r->colour) {
		/* the slices are no longer a mosaic */
		mbs_unset(&r->oh, "BAYER");
		mbs_set(&r->oh, "CHANNELS", "3");
		mbs_set(&r->oh, "DEMOSAIC", "%s", r->o->demosaic == D_EDGE ? "edge" : "bilinear");
	}
	size_t S2 = (size_t)r->S * r->S;
	mbs_add_field(&r->oh, "light", MBS_F32, 3);
	mbs_add_field(&r->oh, "rho", MBS_F32, nch * S2);
	mbs_add_field(&r->oh, "valid", MBS_U8, S2);
	r->olight = &r->oh.fields[mbs_find_field(&r->oh, "light")];
	r->orho = &r->oh.fields[mbs_find_field(&r->oh, "rho")];
	r->ovalid = &r->oh.fields[mbs_find_field(&r->oh, "valid")];
	r->pass_in = mb_mallocarray(r->oh.nfields, sizeof *r->pass_in);
	r->pass_out = mb_mallocarray(r->oh.nfields, sizeof *r->pass_out);
	for (size_t k = 0; k < r->oh.nfields; k++) {
		int in = mbs_find_field(h, r->oh.fields[k].name);
		if (in >= 0) {
			r->pass_in[r->npass] = in;
			r->pass_out[r->npass++] = (int)k;
		}
	}
	r->rad = mb_mallocarray(r->npix, sizeof *r->rad);
	r->fl = mb_calloc(r->npix, 1);
	r->rho = mb_mallocarray(nch * S2, sizeof *r->rho);
	r->valid = mb_malloc(S2);
	r->hole = mb_mallocarray(S2, sizeof *r->hole);
	if (r->colour) {
		int W = r->dev.width;
		r->good = mb_calloc(r->npix, 1);
		r->tainted = mb_calloc(r->npix, 1);
		r->lacking = mb_calloc(r->npix, 1);
		r->mosaic = mb_mallocarray(r->npix, sizeof *r->mosaic);
		r->rgb = mb_mallocarray(3 * r->npix, sizeof *r->rgb);
		r->plane = mb_mallocarray(S2, sizeof *r->plane);
		for (int j = 0; j < r->dev.height; j++)
			for (int i = 0; i < W; i++) {
				double o[3];
				r->good[(size_t)j * W + i] = !mb_device_view(&r->dev, i + 0.5,
								     j + 0.5, o) &&
					!mb_device_in_hole(&r->dev, i, j);
			}
		/* a dry run on a dark frame finds the pixels that lack a channel:
		 * they join the hole */
		memset(r->rad, 0, r->npix * sizeof *r->rad);
		demosaic(r, 0);
	}
	for (int j = 0; j < r->S; j++)
		for (int i = 0; i < r->S; i++) {
			double o[3];
			int fx = r->x0 + i, fy = r->y0 + j;
			if (!mb_device_view(&r->dev, fx + 0.5, fy + 0.5, o) &&
				(mb_device_in_hole(&r->dev, fx, fy) ||
					(r->colour && r->lacking[(size_t)fy * r->dev.width + fx])))
				r->hole[r->nhole++] = j * r->S + i;
		}
	r->orec = mb_calloc(1, r->oh.record_size);
	r->w = mbs_create(NULL, &r->oh);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	o->ratio = 2;
	o->demosaic = D_BILINEAR;
	while ((c = getopt(argc, argv, "c:t:d:v")) != -1) {
		switch (c) {
		case 'c': o->device = optarg; break;
		case 't': o->ratio = mb_opt_real(optarg, 1, 1e9, "-t"); break;
		case 'd':
			if (!strcmp(optarg, "edge"))
				o->demosaic = D_EDGE;
			else if (!strcmp(optarg, "bilinear"))
				o->demosaic = D_BILINEAR;
			else
				mb_usage_error(
					"-d: unknown demosaicing '%s' (edge, bilinear)", optarg);
			break;
		case 'v': o->verbose = 1; break;
		default: mb_usage();
		}
	}
	if (!o->device)
		mb_usage_error("-c device.cal is required");
	o->input = mb_operand(argc, argv, "-", NULL);
}

/* The slices of each point (one record an LED, consecutive), checked, each
 * point's made into its output record. */
static void
read_points(struct refl *r)
{
	struct slice sl[MB_DEVICE_MAX_LEDS];
	size_t rs = mbs_reader_header(r->rd)->record_size;
	for (int k = 0; k < MB_DEVICE_MAX_LEDS; k++)
		sl[k].in = mb_malloc(rs);
	int n = 0;
	long long cur = 0;
	const unsigned char *rec;
	while ((rec = mbs_read(r->rd))) {
		int64_t pt, led;
		mbs_get_i64(r->point, rec, &pt);
		mbs_get_i64(r->led, rec, &led);
		if (led < 0 || led >= r->dev.nleds)
			mbs_die_record(
				r->rd, "LED %lld, the device has %d", (long long)led, r->dev.nleds);
		if (mbs_nonfinite(r->radiance, rec))
			mbs_die_record(r->rd, "radiance not finite");
		if (n && pt != cur) {
			finish_point(r, sl, n, cur);
			n = 0;
		}
		for (int k = 0; k < n; k++)
			if (sl[k].led == led)
				mbs_die_record(r->rd, "LED %lld twice for point %lld",
					(long long)led, (long long)pt);
		cur = pt;
		memcpy(sl[n].in, rec, rs);
		sl[n++].led = (int)led;
	}
	finish_point(r, sl, n, cur);
	for (int k = 0; k < MB_DEVICE_MAX_LEDS; k++)
		free(sl[k].in);
}

static void
free_refl(struct refl *r)
{
	void *owned[] = { r->pass_in, r->pass_out, r->rad, r->fl, r->rho, r->valid, r->hole,
		r->orec, r->good, r->tainted, r->lacking, r->mosaic, r->rgb, r->plane };
	mbs_header_free(&r->oh);
	for (size_t k = 0; k < sizeof owned / sizeof *owned; k++)
		free(owned[k]);
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	struct refl r = { .o = &o };
	setup(&r, o.input);
	read_points(&r);
	mbs_finish(r.w);
	if (r.discarded)
		mb_warn("%lld of %lld points discarded (max/min above %g around the hole)",
			r.discarded, r.points, o.ratio);
	mbs_close(r.rd);
	free_refl(&r);
	return 0;
}
