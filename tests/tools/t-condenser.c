/*
 * t-condenser - test driver for lib/probe/device.c and lib/probe/hdr.c, and the
 * generator of the scenes the V4L2 emulator serves (rendered and exposed by
 * lib/sim/probe-frames.c and lib/sim/sensor.c).
 *
 *   t-condenser map                      optics and calibration file checks
 *   t-condenser response BITS GAMMA      Debevec-Malik recovery of x^GAMMA
 *   t-condenser scene [-p points] [-e times] [-s seed] [-b bits] [-x sharp]
 *                     [-n] -o scene.mbs -c device.cal -t truth.mbs
 *   t-condenser hdr-err truth.mbs hdr.mbs     prints hdr_rel_err
 *   t-condenser refl-err truth.mbs slices.mbs prints refl_rel_err, refl_rel_l2
 *                     (and per channel for CHANNELS=3 slices against an RGB truth)
 *
 * The scene is a frame stream (formats/mbframe.5) holding, for every point,
 * LED and exposure, the frame the probe sees; truth.mbs holds per point and
 * LED the noiseless radiance (field radiance f32[w*h]) and the true mono
 * reflectance over the crop (rho f32[crop^2]).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "probe/mb-device.h"
#include "probe/mb-hdr.h"
#include "sim/mb-sim.h"


static const char usage[] =
	"t-condenser map | response bits gamma | scene [-p points] "
	"[-e times] [-s seed] [-b bits] [-x sharp] [-n] -o scene -c device -t truth | "
	"hdr-err truth hdr | refl-err truth slices | brackets prefix n bits gamma[,g,b] | img-err[-scaled|-chscaled] a b";

static int failures;
static void
check(int ok, const char *what, double v)
{
	if (!ok) {
		printf("FAIL %s (%g)\n", what, v);
		failures++;
	}
}

static void
cmd_map(void)
{
	struct mb_device d;
	mb_device_default(&d);
	double o[3], x, y, worst = 0;
	/* the disc centre looks along the axis, its rim at the acceptance angle */
	mb_device_view(&d, d.cx, d.cy, o);
	check(fabs(o[2] - 1) < 1e-12, "centre looks along the axis", o[2]);
	mb_device_view(&d, d.cx + d.radius, d.cy, o);
	check(fabs(acos(o[2]) - 48 * MB_PI / 180) < 1e-9, "rim at 48 degrees",
		acos(o[2]) * 180 / MB_PI);
	check(o[0] > 0.7, "rim to the right looks toward +x", o[0]);
	mb_device_view(&d, d.cx, d.cy - 60, o);
	check(o[1] > 0.3 && fabs(o[0]) < 1e-12, "up in the image is +y", o[1]);
	check(mb_device_view(&d, d.cx + d.radius + 0.5, d.cy, o) == -1, "outside the disc", 0);
	/* round trips, with and without distortion */
	for (int pass = 0; pass < 2; pass++) {
		d.distortion = pass ? 0.3 : 0;
		for (int j = 0; j < d.height; j += 7)
			for (int i = 0; i < d.width; i += 5) {
				if (mb_device_view(&d, i + 0.5, j + 0.5, o))
					continue;
				check(fabs(o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - 1) < 1e-12,
					"unit view", 0);
				if (mb_device_pixel(&d, o, &x, &y)) {
					check(0, "view maps back", i);
					continue;
				}
				double e = hypot(x - i - 0.5, y - j - 0.5);
				if (e > worst)
					worst = e;
			}
	}
	check(worst < 1e-9, "pixel -> view -> pixel", worst);
	/* the sine condition: half the radius is sin(theta) = sin(48)/2 */
	d.distortion = 0;
	mb_device_view(&d, d.cx + d.radius / 2, d.cy, o);
	check(fabs(sqrt(1 - o[2] * o[2]) - sin(48 * MB_PI / 180) / 2) < 1e-12, "sine mapping",
		o[2]);
	/* the LEDs: top one 10 deg off the axis, side ones 20 deg above the
	 * horizon; the hole sits where the top LED images, 8 pixels wide */
	check(fabs(acos(d.led[0].dir[2]) * 180 / MB_PI - 10) < 1e-9, "top LED at 10 deg", 0);
	for (int l = 1; l < 6; l++)
		check(fabs(asin(d.led[l].dir[2]) * 180 / MB_PI - 20) < 1e-9,
			"side LED at 20 deg elevation", l);
	check(mb_device_in_hole(&d, (int)d.hole_x, (int)d.hole_y), "hole centre is in the hole", 0);
	check(!mb_device_in_hole(&d, (int)d.cx, (int)d.cy), "axis is not in the hole", 0);
	int x0, y0;
	mb_device_crop_origin(&d, &x0, &y0);
	check(x0 == 40 && y0 == 0, "crop origin", x0);
	/* the calibration file round trip is exact */
	mb_device_save("dev.cal", &d);
	struct mb_device e;
	mb_device_load("dev.cal", &e);
	check(e.nleds == 6 && e.width == 320 && e.crop == 240, "file: sizes", e.nleds);
	check(fabs(e.hole_x - d.hole_x) < 1e-12 && fabs(e.led[3].phi - d.led[3].phi) < 1e-12 &&
			e.led[0].intensity == d.led[0].intensity,
		"file: values", 0);
	printf("map_roundtrip_px %.3g\n", worst);
}

/* A camera with response z = (E t)^(1/gamma), recovered from brackets. */
static void
cmd_response(int bits, double gamma)
{
	struct mb_rng rng;
	mb_rng_seed(&rng, 5);
	int nexp = 5;
	size_t ns = 400;
	double top = (double)((1L << bits) - 1);
	uint16_t *z = mb_mallocarray(ns * nexp, sizeof *z);
	double *t = mb_mallocarray(ns * nexp, sizeof *t);
	for (size_t i = 0; i < ns; i++) {
		double E = exp(log(1e-3) + mb_rng_uniform(&rng) * log(1e3)); /* 1e-3 .. 1 */
		for (int j = 0; j < nexp; j++) {
			double tj = pow(4, j - 2);
			double v = pow(fmin(E * tj, 1), 1 / gamma);
			z[i * nexp + j] = (uint16_t)lrint(v * top);
			t[i * nexp + j] = tj;
		}
	}
	struct mb_response r;
	if (mb_response_recover(&r, bits, ns, nexp, z, t, 20))
		check(0, "recovery", 0);
	/* compare with the true ln exposure of each level, between 5% and 95%
	 * of full scale where the data constrain it */
	/* g has an arbitrary offset (the unit of E): compare up to the mean
	 * difference */
	double worst = 0, s = (double)(1L << bits) / r.levels, off = 0;
	int pass, nk = 0;
	for (pass = 0; pass < 2; pass++)
		for (int k = 0; k < r.levels; k++) {
			double zc = ((k + 0.5) * s - 0.5) / top;
			if (zc < 0.05 || zc > 0.95)
				continue;
			double e = r.g[0][k] - gamma * log(zc);
			if (pass == 0) {
				off += e;
				nk++;
			} else if (fabs(e - off / nk) > worst) {
				worst = fabs(e - off / nk);
			}
		}
	printf("response_max_ln_err %.4f\n", worst);
	mb_response_save("resp.txt", &r);
	struct mb_response q;
	mb_response_load("resp.txt", &q);
	check(q.levels == r.levels && fabs(q.g[0][10] - r.g[0][10]) < 1e-6, "response file round trip",
		0);
	free(z);
	free(t);
}

struct scene_opts {
	int points, bits, sharp, noiseless, nexp;
	double exposures[16];
	uint64_t seed;
	const char *scene, *device, *truth;
};

/* The BRDF at scene point p: rough GGX lobes of varied colour and width,
 * or a sharp lobe on a dark base for the point -x names (to be discarded). */
static void
point_brdf(const struct scene_opts *o, int p, struct mb_truth_model *b)
{
	struct mb_rng rng;
	mb_rng_seed(&rng, o->seed * 1000003 + (uint64_t)p);
	struct mb_ndf_param np = { MB_NDF_GGX, 0, 0, 0, 0 };
	float rho_d[3], c_s[3];
	double base = 0.04 + 0.08 * mb_rng_uniform(&rng);
	np.ax = 0.25 + 0.2 * mb_rng_uniform(&rng);
	np.ay = np.ax * (0.7 + 0.3 * mb_rng_uniform(&rng));
	np.angle = MB_PI * mb_rng_uniform(&rng);
	double cs = 0.2 + 0.4 * mb_rng_uniform(&rng);
	if (p == o->sharp) {
		np.ax = np.ay = 0.1;
		base = 0.005;
		cs = 0.6;
	}
	for (int c = 0; c < 3; c++) {
		rho_d[c] = (float)(base * (0.8 + 0.4 * mb_rng_uniform(&rng)));
		c_s[c] = (float)cs;
	}
	struct mb_truth t = { .ndf = np, .normal = { 0, 0, 1 } };
	memcpy(t.rho_d, rho_d, sizeof t.rho_d);
	memcpy(t.c_s, c_s, sizeof t.c_s);
	mb_truth_set_eta(&t, 1.5);
	mb_truth_prepare(b, &t, NULL, 128);
}

static void
cmd_scene(const struct scene_opts *o)
{
	struct mb_device d;
	mb_device_default(&d);
	mb_device_save(o->device, &d);
	struct mb_sim_sensor sens;
	mb_sim_sensor_default(&sens);
	sens.bits = o->bits;
	sens.read_noise = 1.0 / ((1 << o->bits) - 1);
	if (o->noiseless)
		sens.full_well = 0, sens.read_noise = 0;
	size_t npix = (size_t)d.width * d.height;
	int S = d.crop;

	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mb_framestream_header(&h, d.width, d.height, o->bits);
	mbs_set(&h, "PIXEL_FORMAT", "scene");
	mbs_set(&h, "LEDS", "%d", d.nleds);
	char buf[512] = "";
	for (int j = 0; j < o->nexp; j++)
		snprintf(buf + strlen(buf), sizeof buf - strlen(buf), "%s%.9g", j ? "," : "",
			o->exposures[j]);
	mbs_set(&h, "EXPOSURES", "%s", buf);
	mbs_set(&h, "POINTS", "%d", o->points);
	h.count = (int64_t)o->points * d.nleds * o->nexp;
	struct mbs_writer *w = mbs_create(o->scene, &h);
	struct mb_framestream f;
	mb_framestream_find(&f, &h, o->scene);

	struct mbs_header th;
	mbs_header_init(&th);
	mbs_history(&th, mb_cmdline());
	mbs_set(&th, "FRAME_WIDTH", "%d", d.width);
	mbs_set(&th, "FRAME_HEIGHT", "%d", d.height);
	mb_device_to_header(&d, &th);
	th.count = (int64_t)o->points * d.nleds;
	int tp = mbs_add_field(&th, "point", MBS_I32, 1);
	int tl = mbs_add_field(&th, "led", MBS_I32, 1);
	int tr = mbs_add_field(&th, "radiance", MBS_F32, npix);
	int tz = mbs_add_field(&th, "rho", MBS_F32, (size_t)S * S);
	struct mbs_writer *tw = mbs_create(o->truth, &th);

	unsigned char *rec = mb_calloc(1, h.record_size), *trec = mb_calloc(1, th.record_size);
	float *rad = mb_mallocarray(npix, sizeof *rad);
	float *rho = mb_mallocarray((size_t)S * S, sizeof *rho);
	uint16_t *pix = mb_mallocarray(npix, sizeof *pix);
	int64_t seq = 0;
	for (int p = 0; p < o->points; p++) {
		struct mb_truth_model b;
		point_brdf(o, p, &b);
		for (int l = 0; l < d.nleds; l++) {
			mb_sim_probe_radiance(&d, &b, l, 0, rad);
			mb_sim_probe_reflectance(&d, &b, l, 0, rho);
			int64_t v64 = p;
			mbs_put_i64(&th.fields[tp], trec, &v64);
			v64 = l;
			mbs_put_i64(&th.fields[tl], trec, &v64);
			mbs_put_f32(&th.fields[tr], trec, rad);
			mbs_put_f32(&th.fields[tz], trec, rho);
			mbs_write(tw, trec);
			for (int e = 0; e < o->nexp; e++) {
				struct mb_rng rng;
				mb_rng_seed(&rng, ((o->seed * 131 + p) * 17 + l) * 31 + e);
				mb_sim_sensor_expose(&sens, rad, npix, o->exposures[e], &rng, pix);
				mb_sim_frame_put(&f, rec, p, l, o->exposures[e], seq++, pix);
				mbs_write(w, rec);
			}
		}
		mb_truth_model_free(&b);
	}
	mbs_finish(w);
	mbs_finish(tw);
	mbs_header_free(&h);
	mbs_header_free(&th);
	free(rec);
	free(trec);
	free(rad);
	free(rho);
	free(pix);
}

/* mean relative error of field `name` of `test` against field `tname` of
 * the truth record with the same point and LED, over the elements where
 * keep() holds. */
static void
cmd_err(const char *truth, const char *test, int refl)
{
	struct mbs_table *t = mbs_load_table(truth);
	const struct mbs_field *tp = mbs_need_field(&t->hdr, "point", 1, truth);
	const struct mbs_field *tl = mbs_need_field(&t->hdr, "led", 1, truth);
	const struct mbs_field *tv = mbs_need_field(&t->hdr, refl ? "rho" : "radiance", 0, truth);
	struct mbs_reader *r = mbs_open(test);
	const struct mbs_field *p = mbs_need_field(&r->hdr, "point", 1, r->name);
	const struct mbs_field *l = mbs_need_field(&r->hdr, "led", 1, r->name);
	const struct mbs_field *v = mbs_need_field(
		&r->hdr, refl ? "rho" : "radiance", tv->count, r->name);
	/* CHANNELS=3 slices: rho RGB innermost, one valid per pixel */
	int nch = refl && mbs_get(&r->hdr, "CHANNELS")
		? (int)mbs_need_int(&r->hdr, "CHANNELS", 1, 3, r->name)
		: 1;
	const struct mbs_field *fl = mbs_need_field(
		&r->hdr, refl ? "valid" : "flags", tv->count / nch, r->name);
	size_t n = tv->count;
	float *a = mb_mallocarray(n, sizeof *a), *b = mb_mallocarray(n, sizeof *b);
	double *g = mb_mallocarray(n / nch, sizeof *g);
	double se[3] = { 0, 0, 0 }, st[3] = { 0, 0, 0 }, pe = 0, pt = 0;
	/* the emulator serves scene point p mod (points in the scene) */
	int64_t npts = 1;
	for (size_t k = 0; k < t->n; k++) {
		int64_t a1;
		mbs_get_i64(tp, mbs_table_record(t, k), &a1);
		if (a1 + 1 > npts)
			npts = a1 + 1;
	}
	double sum = 0, fsum = 0;
	size_t cnt = 0, recs = 0, fcnt = 0;
	const void *rec;
	while ((rec = mbs_read(r))) {
		int64_t pi, li;
		mbs_get_i64(p, rec, &pi);
		mbs_get_i64(l, rec, &li);
		pi %= npts;
		const void *trec = NULL;
		for (size_t k = 0; k < t->n; k++) {
			int64_t a1, a2;
			mbs_get_i64(tp, mbs_table_record(t, k), &a1);
			mbs_get_i64(tl, mbs_table_record(t, k), &a2);
			if (a1 == pi && a2 == li) {
				trec = mbs_table_record(t, k);
				break;
			}
		}
		if (!trec)
			mb_die("%s: point %lld LED %lld not in the truth", test, (long long)pi,
				(long long)li);
		mbs_get_f32(v, rec, a);
		mbs_get_f32(tv, trec, b);
		mbs_get_f64(fl, rec, g);
		/* the highlight: elements above half the record's largest true value */
		double top = 0;
		for (size_t k = 0; k < n; k++)
			if (b[k] > top)
				top = b[k];
		for (size_t k = 0; k < n; k++) {
			/* hdr: flags 0 (neither saturated nor in the noise floor);
			 * refl: valid 1 (measured, not filled, not unreliable) */
			double gk = g[k / nch];
			if (refl && gk == 2 && b[k] > 0) {
				fsum += fabs(a[k] - b[k]) / b[k];
				fcnt++;
			}
			if ((refl ? gk != 1 : gk != 0) || !(b[k] > 0))
				continue;
			sum += fabs(a[k] - b[k]) / b[k];
			se[k % nch] += (double)(a[k] - b[k]) * (a[k] - b[k]);
			st[k % nch] += (double)b[k] * b[k];
			if (b[k] > top / 2) {
				pe += (double)(a[k] - b[k]) * (a[k] - b[k]);
				pt += (double)b[k] * b[k];
			}
			cnt++;
		}
		recs++;
	}
	if (!cnt)
		mb_die("%s: no pixel to compare", test);
	printf("%s %.5f\n", refl ? "refl_rel_err" : "hdr_rel_err", sum / cnt);
	printf("%s_pixels %zu\n", refl ? "refl" : "hdr", cnt);
	printf("%s_records %zu\n", refl ? "refl" : "hdr", recs);
	if (refl && fcnt)
		printf("refl_fill_rel_err %.5f\n", fsum / fcnt);
	if (refl) {
		/* relative L2 over the measured pixels, all channels, then each */
		double e = 0, t2 = 0;
		for (int c = 0; c < nch; c++)
			e += se[c], t2 += st[c];
		printf("refl_rel_l2 %.5f\n", t2 > 0 ? sqrt(e / t2) : 0);
		printf("refl_peak_rel_l2 %.5f\n", pt > 0 ? sqrt(pe / pt) : 0);
		for (int c = 0; c < nch && nch == 3; c++)
			printf("refl_rel_l2_%c %.5f\n", "rgb"[c],
				st[c] > 0 ? sqrt(se[c] / st[c]) : 0);
	}
	mbs_close(r);
	mbs_free_table(t);
	free(a);
	free(b);
	free(g);
}

/* Brackets of a photo camera with response z = (E t)^(1/gamma): an RGB
 * radiance field over four decades, n TIFFs of the given depth with their
 * EXIF ExposureTime, and the true radiance as prefix-true.exr.  gamma is
 * one value or three, per channel (R,G,B). */
static void
cmd_brackets(const char *prefix, int n, int bits, const char *gammas, int W)
{
	double gam[3];
	int ng = mb_opt_reals(gammas, gam, 3, 0.3, 4, "gamma");
	if (ng != 1 && ng != 3)
		mb_die("gamma: one value or three");
	if (ng == 1)
		gam[1] = gam[2] = gam[0];
	int H = W * 3 / 4;
	struct mb_image truth;
	mb_image_alloc(&truth, W, H, 3, NULL);
	for (int j = 0; j < H; j++)
		for (int i = 0; i < W; i++)
			for (int c = 0; c < 3; c++)
				truth.pixels[(j * W + i) * 3 + c] = (float)(1e-3 *
					pow(1e4, (double)i / (W - 1)) *
					(0.6 + 0.4 * (j + c) / (H + 2)));
	char path[4096];
	snprintf(path, sizeof path, "%s-true.exr", prefix);
	mb_image_save(path, &truth, NULL);
	double top = (double)((1L << bits) - 1);
	for (int k = 0; k < n; k++) {
		double t = pow(4, k - n / 2) / 64;
		struct mb_image im;
		mb_image_alloc(&im, W, H, 3, NULL);
		for (size_t p = 0; p < (size_t)W * H * 3; p++) {
			double v = pow(fmin(truth.pixels[p] * t, 1), 1 / gam[p % 3]);
			im.pixels[p] = (float)(lrint(v * top) / top);
		}
		struct mb_image_opts op = { .bits = bits, .exposure_time = t };
		snprintf(path, sizeof path, "%s-%d.tif", prefix, k);
		mb_image_save(path, &im, &op);
		printf("%s %.17g\n", path, t);
		mb_image_free(&im);
	}
	mb_image_free(&truth);
}

/* mean relative error of b against a over elements where a > 0 and b > 0
 * is finite, skipping the darkest and brightest decade of a */
static int
cmp_double(const void *x, const void *y)
{
	double a = *(const double *)x, b = *(const double *)y;
	return a < b ? -1 : a > b;
}

/* scaled: b is first divided by the median of b/a, for radiance from a
 * recovered response, which brackets fix only up to a factor */
static void
cmd_img_err(const char *pa, const char *pb, int scaled)
{
	struct mb_image a, b;
	mb_image_load(pa, &a);
	mb_image_load(pb, &b);
	if (a.width != b.width || a.height != b.height || a.channels != b.channels)
		mb_die("%s, %s: sizes differ", pa, pb);
	double sum = 0, scale = 1, lo = 1e-2, hi = 1;
	size_t n = 0, np = (size_t)a.width * a.height * a.channels;
	/* T_CONDENSER_RANGE=lo,hi: the true values compared (default 0.01,1) */
	const char *rg = getenv("T_CONDENSER_RANGE");
	if (rg && sscanf(rg, "%lf,%lf", &lo, &hi) != 2)
		mb_die("T_CONDENSER_RANGE: expected lo,hi");
	/* scaled 2: a factor per channel (curves pinned at mid-grey keep the
	 * camera's own colour, which the true radiance does not have) */
	int nsc = scaled == 2 ? a.channels : 1;
	double scales[MB_IMAGE_MAX_CHANNELS];
	for (int c = 0; c < nsc; c++) {
		scales[c] = 1;
		if (!scaled)
			continue;
		double *q = mb_mallocarray(np, sizeof *q);
		for (size_t p = 0; p < np; p++) {
			double x = a.pixels[p], y = b.pixels[p];
			if ((nsc == 1 || (int)(p % a.channels) == c) && x > lo && x < hi && y > 0 &&
				isfinite(y))
				q[n++] = y / x;
		}
		if (!n)
			mb_die("no pixel to compare");
		qsort(q, n, sizeof *q, cmp_double);
		scales[c] = q[n / 2];
		free(q);
		n = 0;
	}
	scale = scales[0];
	for (size_t p = 0; p < np; p++) {
		double x = a.pixels[p], y = b.pixels[p] / scales[nsc > 1 ? p % a.channels : 0];
		if (!(x > lo && x < hi) || !isfinite(y))
			continue;
		sum += fabs(y - x) / x;
		n++;
	}
	if (!n)
		mb_die("no pixel to compare");
	printf("img_rel_err %.5f\n", sum / n);
	printf("img_scale %.5f\n", scale);
	mb_image_free(&a);
	mb_image_free(&b);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	if (argc < 2)
		mb_usage();
	const char *cmd = argv[1];
	if (!strcmp(cmd, "map")) {
		cmd_map();
	} else if (!strcmp(cmd, "response") && argc == 4) {
		cmd_response((int)mb_opt_int(argv[2], 4, 16, "bits"),
			mb_opt_real(argv[3], 0.3, 4, "gamma"));
	} else if (!strcmp(cmd, "scene")) {
		struct scene_opts o = { .points = 4,
			.bits = 12,
			.sharp = -1,
			.seed = 1,
			.nexp = 2,
			.exposures = { 0.004, 0.0005 } };
		int c;
		optind = 2;
		while ((c = getopt(argc, argv, "p:e:s:b:x:no:c:t:")) != -1) {
			switch (c) {
			case 'p': o.points = (int)mb_opt_int(optarg, 1, 10000, "-p"); break;
			case 'e':
				o.nexp = mb_opt_reals(optarg, o.exposures, 16, 1e-6, 1, "-e");
				break;
			case 's': o.seed = (uint64_t)mb_opt_int(optarg, 0, 1LL << 40, "-s"); break;
			case 'b': o.bits = (int)mb_opt_int(optarg, 8, 12, "-b"); break;
			case 'x': o.sharp = (int)mb_opt_int(optarg, 0, 10000, "-x"); break;
			case 'n': o.noiseless = 1; break;
			case 'o': o.scene = optarg; break;
			case 'c': o.device = optarg; break;
			case 't': o.truth = optarg; break;
			default: mb_usage();
			}
		}
		if (!o.scene || !o.device || !o.truth || o.bits % 4)
			mb_usage();
		cmd_scene(&o);
	} else if (!strcmp(cmd, "brackets") && (argc == 6 || argc == 7)) {
		cmd_brackets(argv[2], (int)mb_opt_int(argv[3], 2, 16, "n"),
			(int)mb_opt_int(argv[4], 8, 16, "bits"), argv[5],
			argc == 7 ? (int)mb_opt_int(argv[6], 8, 8192, "width") : 64);
	} else if (!strcmp(cmd, "img-err") && argc == 4) {
		cmd_img_err(argv[2], argv[3], 0);
	} else if (!strcmp(cmd, "img-err-scaled") && argc == 4) {
		cmd_img_err(argv[2], argv[3], 1);
	} else if (!strcmp(cmd, "img-err-chscaled") && argc == 4) {
		cmd_img_err(argv[2], argv[3], 2);
	} else if (!strcmp(cmd, "hdr-err") && argc == 4) {
		cmd_err(argv[2], argv[3], 0);
	} else if (!strcmp(cmd, "refl-err") && argc == 4) {
		cmd_err(argv[2], argv[3], 1);
	} else {
		mb_usage();
	}
	mb_close_stdout();
	return failures ? 1 : 0;
}
