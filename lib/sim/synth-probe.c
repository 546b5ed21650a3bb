/*
 * synth-probe.c - "mb-synth probe": what the condenser probe of phase 1
 * (paper sec. 4.1) sees at chosen surface points of a ground-truth SVBRDF.
 *
 * Each point is a texel of a truth.mbs, drawn at random (-n, -s) or listed
 * (-p x,y ...).  For every point, LED and exposure the probe's camera frame
 * is rendered through lib/probe/device.c's optics and LEDs (probe-frames.c)
 * and a sensor (sensor.c: shot and read noise, quantisation, saturation, the
 * top LED's hole) and written as
 * one record of a frame stream (formats/mbframe.5): the scene that the V4L2
 * emulator (tests/preload/v4l2emu.c) serves.  Beside it: the matching device
 * calibration file (formats/mbdevice.5) and, on request, the truth of each
 * point and LED (noiseless radiance and reflectance over the crop).
 *
 * The camera is a colour one by default, as the paper's is: a raw BGGR
 * mosaic (BAYER=BGGR), each pixel seeing L_l colour_c (n.i_l) rho_c of its
 * filter's channel c, and the truth's reflectance is RGB (CHANNELS=3).  -m
 * makes it monochrome (the colour-weighted mean of mb_sim_mono): the
 * representatives of phase 1 must be coloured or the SVBRDF comes out grey,
 * so mono is the exception.
 *
 * A texel's BRDF is its truth of any kind (mb_truth_eval), evaluated in its
 * own shading frame, the probe's axis being the sample normal: a tilted
 * texel shows its tilt.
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

struct options {
	const char *truth, *scene, *device, *device_in, *truth_out;
	int npoints, bits, noiseless, nexp, nlisted, mono;
	uint64_t seed;
	double exposures[MAX_EXP];
	int *listed; /* 2 nlisted texel coordinates */
};

/* -p x,y: one more listed texel */
static void
add_listed(struct options *o, const char *arg)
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

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;

	*o = (struct options){
		.npoints = 4, .bits = 12, .seed = 1, .nexp = 2, .exposures = { 0.004, 0.0005 }
	};
	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "t:n:s:p:e:b:zmd:R:c:o:")) != -1) {
		switch (c) {
		case 't': o->truth = optarg; break;
		case 'n': o->npoints = (int)mb_opt_int(optarg, 1, MAX_POINTS, "-n"); break;
		case 's': o->seed = (uint64_t)mb_opt_int(optarg, 0, INT64_MAX, "-s"); break;
		case 'p': add_listed(o, optarg); break;
		case 'e':
			o->nexp = mb_opt_reals(optarg, o->exposures, MAX_EXP, 1e-6, 1, "-e");
			break;
		case 'b': o->bits = (int)mb_opt_int(optarg, 8, 12, "-b"); break;
		case 'z': o->noiseless = 1; break;
		case 'm': o->mono = 1; break;
		case 'd': o->device_in = optarg; break;
		case 'R': o->truth_out = optarg; break;
		case 'c': o->device = optarg; break;
		case 'o': o->scene = optarg; break;
		default: mb_usage();
		}
	}
	mb_no_operands(argc, argv);
	if (!o->truth)
		mb_usage_error("no truth (-t truth.mbs)");
	if (!o->scene || !o->device)
		mb_usage_error("no scene (-o) or no device calibration (-c)");
	if (o->bits != 8 && o->bits != 12)
		mb_usage_error("-b: bits must be 8 or 12");
}

/* the points: listed, or drawn without regard to repeats (2 np texel coordinates) */
static int *
pick_points(const struct options *o, int np, int tw, int th)
{
	int *pt = mb_mallocarray(2 * (size_t)np, sizeof *pt);
	struct mb_rng rng;
	mb_rng_seed(&rng, mb_sim_splitmix(o->seed ^ 0x70726f6265ULL));
	for (int p = 0; p < np; p++) {
		if (o->nlisted) {
			pt[2 * p] = o->listed[2 * p];
			pt[2 * p + 1] = o->listed[2 * p + 1];
			if (pt[2 * p] >= tw || pt[2 * p + 1] >= th)
				mb_usage_error("-p: texel %d,%d outside the %dx%d truth", pt[2 * p],
					pt[2 * p + 1], tw, th);
		} else {
			uint64_t t = mb_rng_below(&rng, (size_t)tw * th);
			pt[2 * p] = (int)(t % (uint64_t)tw);
			pt[2 * p + 1] = (int)(t / (uint64_t)tw);
		}
	}
	return pt;
}

/* the sensor noise of point p, LED l, exposure e: its own stream */
static uint64_t
noise_seed(uint64_t seed, int p, int l, int e)
{
	uint64_t z = mb_sim_splitmix(seed + 0x6e6f697365ULL);
	z = mb_sim_splitmix(z + (uint64_t)p);
	return mb_sim_splitmix(z + (uint64_t)l) + (uint64_t)e;
}

/* the scene: a frame stream, one record per point, LED and exposure */
static struct mbs_writer *
create_scene(const struct options *o, const struct mb_device *d, int np, int colour,
	const struct mbs_header *truth_hdr, struct mbs_header *h, struct mb_framestream *f)
{
	char buf[MAX_EXP * 24] = "";
	mbs_header_init(h);
	mbs_history(h, mb_cmdline());
	mb_framestream_header(h, d->width, d->height, o->bits);
	mbs_set(h, "PIXEL_FORMAT", "scene");
	if (colour)
		mbs_set(h, "BAYER", "BGGR");
	mbs_set(h, "LEDS", "%d", d->nleds);
	for (int e = 0; e < o->nexp; e++)
		snprintf(buf + strlen(buf), sizeof buf - strlen(buf), "%s%.9g", e ? "," : "",
			o->exposures[e]);
	mbs_set(h, "EXPOSURES", "%s", buf);
	mbs_set(h, "POINTS", "%d", np);
	mbs_set(h, "SEED", "%llu", (unsigned long long)o->seed);
	mbs_nest(h, o->truth, truth_hdr);
	h->count = (int64_t)np * d->nleds * o->nexp;
	struct mbs_writer *w = mbs_create(o->scene, h);
	mb_framestream_find(f, h, o->scene);
	return w;
}

/* the truth of each point and LED (-R): noiseless radiance and reflectance */
struct truth_out {
	struct mbs_header h;
	struct mbs_writer *w;
	int point, led, texel, radiance, rho; /* field indices */
	unsigned char *rec;
};

static void
create_truth_out(
	struct truth_out *r, const char *path, const struct mb_device *d, int np, int colour)
{
	size_t npix = (size_t)d->width * d->height, S2 = (size_t)d->crop * d->crop;
	mbs_header_init(&r->h);
	mbs_history(&r->h, mb_cmdline());
	mbs_set(&r->h, "FRAME_WIDTH", "%d", d->width);
	mbs_set(&r->h, "FRAME_HEIGHT", "%d", d->height);
	mb_device_to_header(d, &r->h);
	if (colour)
		mbs_set(&r->h, "CHANNELS", "3");
	r->h.count = (int64_t)np * d->nleds;
	r->point = mbs_add_field(&r->h, "point", MBS_I32, 1);
	r->led = mbs_add_field(&r->h, "led", MBS_I32, 1);
	r->texel = mbs_add_field(&r->h, "texel", MBS_I32, 2);
	r->radiance = mbs_add_field(&r->h, "radiance", MBS_F32, npix);
	r->rho = mbs_add_field(&r->h, "rho", MBS_F32, (colour ? 3 : 1) * S2);
	r->w = mbs_create(path, &r->h);
	r->rec = mb_calloc(1, r->h.record_size);
}

static void
put_truth_out(
	struct truth_out *r, int p, int l, const int *texel, const float *rad, const float *rho)
{
	int64_t v = p, tx[2] = { texel[0], texel[1] };
	mbs_put_i64(&r->h.fields[r->point], r->rec, &v);
	v = l;
	mbs_put_i64(&r->h.fields[r->led], r->rec, &v);
	mbs_put_i64(&r->h.fields[r->texel], r->rec, tx);
	mbs_put_f32(&r->h.fields[r->radiance], r->rec, rad);
	mbs_put_f32(&r->h.fields[r->rho], r->rec, rho);
	mbs_write(r->w, r->rec);
}

int
mb_synth_probe(int argc, char **argv)
{
	struct options o;
	struct mb_sim_sample smp;
	struct mbs_header truth_hdr, h;
	struct mb_framestream f;
	struct mb_device d;
	struct mb_sim_sensor sens;
	struct truth_out rt;

	parse_options(argc, argv, &o);
	mb_blas_threads(1);
	int res = mb_sim_sample_load(&smp, o.truth, &truth_hdr);
	int np = o.nlisted ? o.nlisted : o.npoints;
	int *pt = pick_points(&o, np, smp.width, smp.height);
	if (o.device_in)
		mb_device_load(o.device_in, &d);
	else
		mb_device_default(&d);
	mb_sim_sensor_default(&sens);
	sens.bits = o.bits;
	sens.read_noise = 1.0 / ((1 << o.bits) - 1); /* 1 DN */
	if (o.noiseless)
		sens.full_well = 0, sens.read_noise = 0;
	size_t npix = (size_t)d.width * d.height, S2 = (size_t)d.crop * d.crop;
	int colour = !o.mono, nch = colour ? 3 : 1;
	struct mbs_writer *w = create_scene(&o, &d, np, colour, &truth_hdr, &h, &f);
	if (o.truth_out)
		create_truth_out(&rt, o.truth_out, &d, np, colour);

	unsigned char *rec = mb_calloc(1, h.record_size);
	float *rad = mb_mallocarray(npix, sizeof *rad);
	float *rho = mb_mallocarray(nch * S2, sizeof *rho);
	uint16_t *pix = mb_mallocarray(npix, sizeof *pix);
	int64_t seq = 0;
	for (int p = 0; p < np; p++) {
		const struct mb_truth *t =
			&smp.texel[(size_t)pt[2 * p + 1] * smp.width + pt[2 * p]];
		struct mb_truth_model b;
		mb_truth_prepare(&b, t, smp.lib, res);
		for (int l = 0; l < d.nleds; l++) {
			mb_sim_probe_radiance(&d, &b, l, colour, rad);
			if (o.truth_out) {
				mb_sim_probe_reflectance(&d, &b, l, colour, rho);
				put_truth_out(&rt, p, l, pt + 2 * p, rad, rho);
			}
			for (int e = 0; e < o.nexp; e++) {
				struct mb_rng nr;
				mb_rng_seed(&nr, noise_seed(o.seed, p, l, e));
				mb_sim_sensor_expose(&sens, rad, npix, o.exposures[e], &nr, pix);
				mb_sim_frame_put(&f, rec, p, l, o.exposures[e], seq++, pix);
				mbs_write(w, rec);
			}
		}
		mb_truth_model_free(&b);
	}
	mbs_finish(w);
	if (o.truth_out) {
		mbs_finish(rt.w);
		mbs_header_free(&rt.h);
		free(rt.rec);
	}
	mb_device_save(o.device, &d);
	mbs_header_free(&h);
	mbs_header_free(&truth_hdr);
	free(rec);
	free(rad);
	free(rho);
	free(pix);
	free(pt);
	mb_sim_sample_free(&smp);
	free(o.listed);
	mb_close_stdout();
	return 0;
}
