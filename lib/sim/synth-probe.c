/*
 * synth-probe.c - "mb-synth probe": what the condenser probe of phase 1
 * (paper sec. 4.1) sees at chosen surface points of a ground-truth SVBRDF.
 *
 * Each point is a texel of a truth.mbs, drawn at random (-n, -s) or listed
 * (-p x,y ...).  For every point, LED and exposure the probe's camera frame
 * is rendered through lib/probe/device.c's optics, LEDs and sensor (shot and
 * read noise, quantisation, saturation, the top LED's hole) and written as
 * one record of a frame stream (formats/mbframe.5): the scene that the V4L2
 * emulator (tests/preload/v4l2emu.c) serves.  Beside it: the matching device
 * calibration file (formats/mbdevice.5) and, on request, the truth of each
 * point and LED (noiseless radiance and reflectance over the crop).
 *
 * The camera is a colour one by default, as the paper's is: a raw BGGR
 * mosaic (BAYER=BGGR), each pixel seeing L_l colour_c (n.i_l) rho_c of its
 * filter's channel c, and the truth's reflectance is RGB (CHANNELS=3).  -m
 * makes it monochrome (the colour-weighted mean of mb_device_mono): the
 * representatives of phase 1 must be coloured or the SVBRDF comes out grey,
 * so mono is the exception.
 *
 * A texel's BRDF is evaluated in its own shading frame (mb_truth_frame), the
 * probe's axis being the sample normal: a tilted texel shows its tilt.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "la/mb-la.h"
#include "brdf/mb-brdf.h"
#include "probe/mb-device.h"
#include "probe/mb-hdr.h"
#include "sim/mb-sim.h"
#include "brdf/mb-truth.h"

static const char usage[] =
	"mb-synth probe -t truth.mbs [-n points] [-s seed] [-p x,y ...] [-e times] "
	"[-b bits] [-z] [-m] [-d device_in.cal] [-R truth_out.mbs] -c device.cal -o scene.mbs";

#define MAX_POINTS 100000
#define MAX_EXP 16

struct probe_opts {
	const char *truth, *scene, *device, *device_in, *truth_out;
	int npoints, bits, noiseless, nexp, nlisted, mono;
	uint64_t seed;
	double exposures[MAX_EXP];
	int *listed; /* 2 nlisted texel coordinates */
};

static uint64_t
mix(uint64_t z)
{
	z += 0x9e3779b97f4a7c15ULL;
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

/* G = L_l (n.i_l) rho(o(u), i_l) per pixel, the texel's frame applied (the
 * radiance of mb_condenser_radiance, which assumes a flat BRDF); colour: the
 * channel of the pixel's filter */
static void
radiance(const struct mb_device *d, const struct mb_brdf *b, const double *frame, int led,
	int colour, float *out)
{
	const struct mb_led *e = &d->led[led];
	double scale = e->intensity * e->dir[2];
	for (int j = 0; j < d->height; j++)
		for (int i = 0; i < d->width; i++) {
			double o[3], rgb[3];
			float *v = &out[(size_t)j * d->width + i];
			if (mb_device_view(d, i + 0.5, j + 0.5, o) || mb_device_in_hole(d, i, j)) {
				*v = 0;
				continue;
			}
			mb_brdf_eval(b, frame, o, e->dir,
				mb_device_pixel_solid_angle(d, i + 0.5, j + 0.5), rgb);
			*v = (float)(scale *
				(colour ? mb_device_filtered(d, led, rgb, mb_bayer_bggr(i, j))
					: mb_device_mono(d, led, rgb)));
		}
}

/* the true reflectance over the crop (0 outside the disc): mono, or RGB
 * with the channels innermost */
static void
reflectance(const struct mb_device *d, const struct mb_brdf *b, const double *frame, int led,
	int colour, float *out)
{
	int S = d->crop, x0, y0;
	mb_device_crop_origin(d, &x0, &y0);
	for (int j = 0; j < S; j++)
		for (int i = 0; i < S; i++) {
			double o[3], rgb[3] = { 0, 0, 0 };
			size_t p = (size_t)j * S + i;
			int in = mb_device_view(d, x0 + i + 0.5, y0 + j + 0.5, o) == 0;
			if (in)
				mb_brdf_eval(b, frame, o, d->led[led].dir,
					mb_device_pixel_solid_angle(d, x0 + i + 0.5, y0 + j + 0.5),
					rgb);
			if (colour)
				for (int c = 0; c < 3; c++)
					out[3 * p + c] = (float)rgb[c];
			else
				out[p] = in ? (float)mb_device_mono(d, led, rgb) : 0;
		}
}

/* -p x,y: one more listed texel */
static void
add_listed(struct probe_opts *o, const char *arg)
{
	double v[2];
	if (mb_opt_reals(arg, v, 2, 0, 1e9, "-p") != 2 || v[0] != floor(v[0]) ||
		v[1] != floor(v[1]))
		mb_usage_error("-p: expected a texel x,y, got '%s'", arg);
	if (o->nlisted == MAX_POINTS)
		mb_usage_error("-p: more than %d points", MAX_POINTS);
	o->listed = realloc(o->listed, sizeof *o->listed * 2 * (size_t)(o->nlisted + 1));
	if (!o->listed)
		mb_die("out of memory");
	o->listed[2 * o->nlisted] = (int)v[0];
	o->listed[2 * o->nlisted + 1] = (int)v[1];
	o->nlisted++;
}

int
mb_synth_probe(int argc, char **argv)
{
	struct probe_opts o = {
		.npoints = 4, .bits = 12, .seed = 1, .nexp = 2, .exposures = { 0.004, 0.0005 }
	};
	int c;

	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "t:n:s:p:e:b:zmd:R:c:o:")) != -1) {
		switch (c) {
		case 't': o.truth = optarg; break;
		case 'n': o.npoints = (int)mb_opt_int(optarg, 1, MAX_POINTS, "-n"); break;
		case 's': o.seed = (uint64_t)mb_opt_int(optarg, 0, INT64_MAX, "-s"); break;
		case 'p': add_listed(&o, optarg); break;
		case 'e': o.nexp = mb_opt_reals(optarg, o.exposures, MAX_EXP, 1e-6, 1, "-e"); break;
		case 'b': o.bits = (int)mb_opt_int(optarg, 8, 12, "-b"); break;
		case 'z': o.noiseless = 1; break;
		case 'm': o.mono = 1; break;
		case 'd': o.device_in = optarg; break;
		case 'R': o.truth_out = optarg; break;
		case 'c': o.device = optarg; break;
		case 'o': o.scene = optarg; break;
		default: mb_usage();
		}
	}
	if (optind != argc)
		mb_usage_error("unexpected argument '%s'", argv[optind]);
	if (!o.truth)
		mb_usage_error("no truth (-t truth.mbs)");
	if (!o.scene || !o.device)
		mb_usage_error("no scene (-o) or no device calibration (-c)");
	if (o.bits != 8 && o.bits != 12)
		mb_usage_error("-b: bits must be 8 or 12");
	mb_blas_threads(1);

	/* the truth's texels */
	struct mbs_reader *rd = mbs_open(o.truth);
	if (rd->hdr.width <= 0 || rd->hdr.height <= 0)
		mb_die("%s: not a spatial stream", o.truth);
	struct mb_truth_fields tf;
	mb_truth_find_fields(&tf, &rd->hdr, o.truth);
	int res = mb_truth_res(&rd->hdr, o.truth);
	int tw = (int)rd->hdr.width, th = (int)rd->hdr.height;
	size_t ntex = (size_t)tw * th, k = 0;
	struct mb_truth *tex = mb_mallocarray(ntex, sizeof *tex);
	const void *trec;
	while ((trec = mbs_read(rd))) {
		const char *err;
		if (k >= ntex)
			mbs_die_record(rd, "more records than WIDTH x HEIGHT");
		if ((err = mb_truth_get(&tex[k], &tf, trec)))
			mbs_die_record(rd, "%s", err);
		k++;
	}
	if (k != ntex)
		mb_die("%s: %zu records, expected %d x %d", o.truth, k, tw, th);
	struct mbs_header truth_hdr;
	mbs_header_init(&truth_hdr);
	mbs_header_copy(&truth_hdr, &rd->hdr);
	mbs_close(rd);

	/* the points: listed, or drawn without regard to repeats */
	int np = o.nlisted ? o.nlisted : o.npoints;
	int *pt = mb_mallocarray(2 * (size_t)np, sizeof *pt);
	struct mb_rng rng;
	mb_rng_seed(&rng, mix(o.seed ^ 0x70726f6265ULL));
	for (int p = 0; p < np; p++) {
		if (o.nlisted) {
			pt[2 * p] = o.listed[2 * p];
			pt[2 * p + 1] = o.listed[2 * p + 1];
			if (pt[2 * p] >= tw || pt[2 * p + 1] >= th)
				mb_usage_error("-p: texel %d,%d outside the %dx%d truth", pt[2 * p],
					pt[2 * p + 1], tw, th);
		} else {
			uint64_t t = mb_rng_below(&rng, ntex);
			pt[2 * p] = (int)(t % (uint64_t)tw);
			pt[2 * p + 1] = (int)(t / (uint64_t)tw);
		}
	}

	struct mb_device d;
	if (o.device_in)
		mb_device_load(o.device_in, &d);
	else
		mb_device_default(&d);
	struct mb_sensor sens;
	mb_sensor_default(&sens);
	sens.bits = o.bits;
	sens.read_noise = 1.0 / ((1 << o.bits) - 1); /* 1 DN */
	if (o.noiseless)
		sens.full_well = 0, sens.read_noise = 0;
	size_t npix = (size_t)d.width * d.height, S2 = (size_t)d.crop * d.crop;
	int colour = !o.mono, nch = colour ? 3 : 1;

	/* the scene: a frame stream, one record per point, LED and exposure */
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mb_framestream_header(&h, d.width, d.height, o.bits);
	mbs_set(&h, "PIXEL_FORMAT", "scene");
	if (colour)
		mbs_set(&h, "BAYER", "BGGR");
	mbs_set(&h, "LEDS", "%d", d.nleds);
	char buf[MAX_EXP * 24] = "";
	for (int e = 0; e < o.nexp; e++)
		snprintf(buf + strlen(buf), sizeof buf - strlen(buf), "%s%.9g", e ? "," : "",
			o.exposures[e]);
	mbs_set(&h, "EXPOSURES", "%s", buf);
	mbs_set(&h, "POINTS", "%d", np);
	mbs_set(&h, "SEED", "%llu", (unsigned long long)o.seed);
	mbs_nest(&h, o.truth, &truth_hdr);
	h.count = (int64_t)np * d.nleds * o.nexp;
	struct mbs_writer *w = mbs_create(o.scene, &h);
	struct mb_framestream f;
	mb_framestream_find(&f, &h, o.scene);

	/* the truth of each point and LED, on request */
	struct mbs_header rh;
	struct mbs_writer *rw = NULL;
	int rp = 0, rl = 0, rt = 0, rr = 0, rz = 0;
	mbs_header_init(&rh);
	if (o.truth_out) {
		mbs_history(&rh, mb_cmdline());
		mbs_set(&rh, "FRAME_WIDTH", "%d", d.width);
		mbs_set(&rh, "FRAME_HEIGHT", "%d", d.height);
		mb_device_to_header(&d, &rh);
		if (colour)
			mbs_set(&rh, "CHANNELS", "3");
		rh.count = (int64_t)np * d.nleds;
		rp = mbs_add_field(&rh, "point", MBS_I32, 1);
		rl = mbs_add_field(&rh, "led", MBS_I32, 1);
		rt = mbs_add_field(&rh, "texel", MBS_I32, 2);
		rr = mbs_add_field(&rh, "radiance", MBS_F32, npix);
		rz = mbs_add_field(&rh, "rho", MBS_F32, nch * S2);
		rw = mbs_create(o.truth_out, &rh);
	}

	unsigned char *rec = mb_calloc(1, h.record_size);
	unsigned char *rrec = o.truth_out ? mb_calloc(1, rh.record_size) : NULL;
	float *rad = mb_mallocarray(npix, sizeof *rad);
	float *rho = mb_mallocarray(nch * S2, sizeof *rho);
	uint16_t *pix = mb_mallocarray(npix, sizeof *pix);
	int64_t seq = 0;
	for (int p = 0; p < np; p++) {
		const struct mb_truth *t = &tex[(size_t)pt[2 * p + 1] * tw + pt[2 * p]];
		struct mb_brdf b;
		mb_truth_brdf(t, res, &b);
		const double *frame = mb_truth_frame(t);
		for (int l = 0; l < d.nleds; l++) {
			radiance(&d, &b, frame, l, colour, rad);
			if (rw) {
				int64_t v = p, tx[2] = { pt[2 * p], pt[2 * p + 1] };
				mbs_put_i64(&rh.fields[rp], rrec, &v);
				v = l;
				mbs_put_i64(&rh.fields[rl], rrec, &v);
				mbs_put_i64(&rh.fields[rt], rrec, tx);
				mbs_put_f32(&rh.fields[rr], rrec, rad);
				reflectance(&d, &b, frame, l, colour, rho);
				mbs_put_f32(&rh.fields[rz], rrec, rho);
				mbs_write(rw, rrec);
			}
			for (int e = 0; e < o.nexp; e++) {
				struct mb_rng nr;
				mb_rng_seed(&nr,
					mix(mix(mix(o.seed + 0x6e6f697365ULL) + (uint64_t)p) +
						(uint64_t)l) +
						(uint64_t)e);
				mb_sensor_expose(&sens, rad, npix, o.exposures[e], &nr, pix);
				int64_t iv = p;
				mbs_put_i64(f.point, rec, &iv);
				iv = l;
				mbs_put_i64(f.led, rec, &iv);
				double te = o.exposures[e], zero = 0;
				mbs_put_f64(f.exposure, rec, &te);
				mbs_put_f64(f.timestamp, rec, &zero);
				mbs_put_i64(f.sequence, rec, &seq);
				seq++;
				for (size_t q = 0; q < npix; q++) {
					/* u16 little-endian (formats/mbframe.5) */
					rec[f.pixels->offset + 2 * q] = (unsigned char)(pix[q] &
						0xff);
					rec[f.pixels->offset + 2 * q + 1] =
						(unsigned char)(pix[q] >> 8);
				}
				mbs_write(w, rec);
			}
		}
		mb_brdf_free(&b);
	}
	mbs_finish(w);
	if (rw)
		mbs_finish(rw);
	mb_device_save(o.device, &d);
	mbs_header_free(&h);
	mbs_header_free(&rh);
	mbs_header_free(&truth_hdr);
	free(rec);
	free(rrec);
	free(rad);
	free(rho);
	free(pix);
	free(pt);
	free(tex);
	free(o.listed);
	mb_close_stdout();
	return 0;
}
