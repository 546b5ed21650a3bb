/*
 * mb-ndf - representatives from the probe's reflectance slices: the diffuse
 * term by the minimum filter (eq. 19), the specular residual (eq. 20) and
 * the general microfacet model with a tabulated NDF fitted to it (eq. 21),
 * one point at a time as the slices arrive (paper sec. 4.1,
 * "Reconstruction"; lib/probe/ndffit.c).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "probe/mb-device.h"
#include "probe/mb-ndffit.h"

static const char usage[] =
	"mb-ndf [-v] [-r res] [-i rounds] [-e eta | -E eta] [-b box] [-t residual] [slices.mbs]";

/* a peak clipped in at least this many samples is worth a warning */
#define MIN_SATURATED 16

struct options {
	struct mb_ndffit_opts fit; /* -r -i -e -E -b -t */
	int verbose;               /* -v */
	const char *input;
};

struct ndf {
	struct mb_ndffit_opts fo;
	int verbose;
	struct mbs_reader *rd;
	const struct mbs_field *point, *light, *rho, *valid;
	int C, S, leds;
	struct mbs_header oh;
	struct mb_brdf_fields bf;
	const struct mbs_field *ocov, *ores;
	int *pass_in, *pass_out, npass;
	struct mbs_writer *w;
	struct mb_ndffit *fit;
	struct mb_brdf b;
	uint8_t *cov;
	float *rhobuf; /* the rho of a point's slices */
	unsigned char *orec;
	long long points, failed;
};

static void
setup(struct ndf *n, const char *path)
{
	struct mb_device dev;
	double org[2];

	n->rd = mbs_open(path);
	const struct mbs_header *h = &n->rd->hdr;
	const char *src = n->rd->name;
	mb_device_from_header(&dev, h, src);
	mbs_need_reals(h, "CROP_ORIGIN", org, 2, src);
	n->C = mbs_get(h, "CHANNELS") ? (int)mbs_need_int(h, "CHANNELS", 1, 3, src) : 1;
	if (n->C == 2)
		mb_die("%s: CHANNELS=2: slices are mono (1) or RGB (3)", src);
	n->S = dev.crop;
	n->leds = mbs_get(h, "LEDS") ? (int)mbs_need_int(h, "LEDS", 1, MB_DEVICE_MAX_LEDS, src) : 0;
	size_t S2 = (size_t)n->S * n->S;
	n->point = mbs_need_field(h, "point", 1, src);
	n->light = mbs_need_field(h, "light", 3, src);
	n->rho = mbs_need_field(h, "rho", (size_t)n->C * S2, src);
	n->valid = mbs_need_field(h, "valid", S2, src);
	if (n->valid->type != MBS_U8)
		mb_die("%s: field valid is not u8", src);

	mbs_header_derive(&n->oh, h);
	n->oh.count = -1;
	const char *drop[] = { "light", "rho", "valid", "led", "exposure", "sequence" };
	for (size_t k = 0; k < sizeof drop / sizeof *drop; k++) {
		int i = mbs_find_field(&n->oh, drop[k]);
		if (i >= 0)
			mbs_remove_field(&n->oh, i);
	}
	mbs_unset(&n->oh, "CHANNELS");
	mbs_unset(&n->oh, "CROP_ORIGIN");
	if (n->fo.eta > 1)
		mbs_set(&n->oh, "NDF_FIT", "rounds=%d box=%d prior=%g max_residual=%g eta=%g",
			n->fo.iters, n->fo.box, n->fo.prior, n->fo.max_residual, n->fo.eta);
	else if (n->fo.eta_none > 1)
		mbs_set(&n->oh, "NDF_FIT",
			"rounds=%d box=%d prior=%g max_residual=%g "
			"fresnel=fitted-from-eta-%g-else-eta-%g",
			n->fo.iters, n->fo.box, n->fo.prior, n->fo.max_residual, n->fo.eta0,
			n->fo.eta_none);
	else
		mbs_set(&n->oh, "NDF_FIT",
			"rounds=%d box=%d prior=%g max_residual=%g "
			"fresnel=fitted-from-eta-%g-else-lossless-prior",
			n->fo.iters, n->fo.box, n->fo.prior, n->fo.max_residual, n->fo.eta0);
	mb_brdf_add_fields(&n->oh, n->fo.res);
	size_t R2 = (size_t)n->fo.res * n->fo.res;
	mbs_add_field(&n->oh, "coverage", MBS_U8, R2);
	mbs_add_field(&n->oh, "residual", MBS_F32, 1);
	mb_brdf_find_fields(&n->bf, &n->oh, "output");
	n->ocov = &n->oh.fields[mbs_find_field(&n->oh, "coverage")];
	n->ores = &n->oh.fields[mbs_find_field(&n->oh, "residual")];
	n->pass_in = mb_mallocarray(n->oh.nfields + 1, sizeof *n->pass_in);
	n->pass_out = mb_mallocarray(n->oh.nfields + 1, sizeof *n->pass_out);
	for (size_t k = 0; k < n->oh.nfields; k++) {
		int in = mbs_find_field(h, n->oh.fields[k].name);
		if (in >= 0) {
			n->pass_in[n->npass] = in;
			n->pass_out[n->npass++] = (int)k;
		}
	}
	n->fit = mb_ndffit_new(&dev, n->S, (int)org[0], (int)org[1], &n->fo);
	mb_brdf_init(&n->b, n->fo.res);
	n->cov = mb_malloc(R2);
	n->rhobuf = mb_mallocarray((size_t)MB_DEVICE_MAX_LEDS * n->C * S2, sizeof *n->rhobuf);
	n->orec = mb_calloc(1, n->oh.record_size);
	n->w = mbs_create(NULL, &n->oh);
}

static void
finish_point(struct ndf *n, unsigned char **recs, int ns, long long point)
{
	struct mb_ndffit_slice sl[MB_DEVICE_MAX_LEDS];
	struct mb_ndffit_info info;
	size_t S2 = (size_t)n->S * n->S;

	if (!ns)
		return;
	float *rho = n->rhobuf;
	n->points++;
	for (int l = 0; l < ns; l++) {
		float light[3];
		mbs_get_f32(n->light, recs[l], light);
		for (int q = 0; q < 3; q++)
			sl[l].light[q] = light[q];
		mbs_get_f32(n->rho, recs[l], rho + (size_t)l * n->C * S2);
		sl[l].rho = rho + (size_t)l * n->C * S2;
		sl[l].valid = recs[l] + n->valid->offset;
	}
	const char *why = mb_ndffit_point(n->fit, ns, sl, n->C, &n->b, n->cov, &info);
	if (why) {
		n->failed++;
		mb_warn("point %lld left out: %s (residual %.3g)", point, why, info.residual);
		return;
	}
	if (info.saturated >= MIN_SATURATED)
		mb_warn("point %lld: %ld samples of the lobe's peak saturated in every exposure: "
			"its height and the Fresnel level are lower bounds (add a shorter "
			"exposure)",
			point, info.saturated);
	if (info.albedo_scale < 1)
		mb_warn("point %lld: directional albedo %.3g at %.0f degrees from the normal, "
			"specular scaled by %.3g to 1",
			point, info.albedo, info.albedo_theta, info.albedo_scale);
	if (n->verbose) {
		double f0[3], g;
		for (int c = 0; c < 3; c++)
			mb_fresnel_tint(n->b.ior[c], n->b.kappa[c], &f0[c], &g);
		fprintf(stderr,
			"%s: point %lld: residual %.4g, covered %.3f, F0 %.3g %.3g %.3g %s%s "
			"(gain %.3g), c_s %.4g %.4g %.4g, rho_d %.4g %.4g %.4g, fill %s "
			"%.3g,%.3g,%.1f\n",
			mb_progname(), point, info.residual, info.covered, f0[0], f0[1], f0[2],
			n->b.kappa[0] > 0 || n->b.kappa[1] > 0 || n->b.kappa[2] > 0 ? "conductor"
										    : "dielectric",
			info.fresnel_fitted
				? (info.fresnel_bound ? " fitted at a bound" : " fitted")
				: " prior",
			info.eta_gain, n->b.c_s[0], n->b.c_s[1], n->b.c_s[2], n->b.rho_d[0],
			n->b.rho_d[1], n->b.rho_d[2],
			info.lobe_kind == MB_NDF_GGX ? "ggx" : "beckmann", info.lobe[0],
			info.lobe[1], info.lobe[2] * 180 / MB_PI);
	}
	memset(n->orec, 0, n->oh.record_size);
	for (int k = 0; k < n->npass; k++)
		memcpy(n->orec + n->oh.fields[n->pass_out[k]].offset,
			recs[0] + n->rd->hdr.fields[n->pass_in[k]].offset,
			n->oh.fields[n->pass_out[k]].size);
	mb_brdf_put(&n->b, &n->bf, n->orec);
	memcpy(n->orec + n->ocov->offset, n->cov, (size_t)n->fo.res * n->fo.res);
	float r = (float)info.residual;
	mbs_put_f32(n->ores, n->orec, &r);
	mbs_write(n->w, n->orec);
	/* a live capture: each representative leaves as soon as it is made */
	mbs_flush(n->w);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;

	mb_ndffit_defaults(&o->fit);
	while ((c = getopt(argc, argv, "vr:i:e:E:b:t:")) != -1) {
		switch (c) {
		case 'v': o->verbose = 1; break;
		case 'r': o->fit.res = (int)mb_opt_int(optarg, 8, MB_NDF_RES_MAX, "-r"); break;
		case 'i': o->fit.iters = (int)mb_opt_int(optarg, 1, 20, "-i"); break;
		case 'e': o->fit.eta = mb_opt_real(optarg, 1.0001, 3, "-e"); break;
		case 'E': o->fit.eta_none = mb_opt_real(optarg, 1.0001, 3, "-E"); break;
		case 'b': o->fit.box = (int)mb_opt_int(optarg, 0, 10, "-b"); break;
		case 't': o->fit.max_residual = mb_opt_real(optarg, 0, 1e9, "-t"); break;
		default: mb_usage();
		}
	}
	if (argc - optind > 1)
		mb_usage_error("one slice stream at most");
	o->input = optind < argc ? argv[optind] : "-";
}

/* the slices, a point's at a time: each point's representative as soon as
 * its last slice is in */
static void
read_points(struct ndf *n)
{
	unsigned char *recs[MB_DEVICE_MAX_LEDS];
	for (int k = 0; k < MB_DEVICE_MAX_LEDS; k++)
		recs[k] = mb_malloc(n->rd->hdr.record_size);
	int ns = 0, want = n->leds;
	long long cur = 0;
	const unsigned char *rec;
	while ((rec = mbs_read(n->rd))) {
		int64_t pt;
		mbs_get_i64(n->point, rec, &pt);
		if (mbs_nonfinite(n->light, rec) || mbs_nonfinite(n->rho, rec))
			mbs_die_record(n->rd, "light or rho not finite");
		if (ns && pt != cur) {
			if (want && ns != want)
				mbs_die_record(n->rd, "point %lld has %d slices, expected %d", cur,
					ns, want);
			want = ns;
			finish_point(n, recs, ns, cur);
			ns = 0;
		}
		if (ns == MB_DEVICE_MAX_LEDS)
			mbs_die_record(n->rd, "point %lld has more than %d slices", (long long)pt,
				MB_DEVICE_MAX_LEDS);
		cur = pt;
		memcpy(recs[ns++], rec, n->rd->hdr.record_size);
	}
	if (ns && want && ns != want)
		mb_die("%s: last point %lld has %d slices, expected %d", n->rd->name, cur, ns,
			want);
	finish_point(n, recs, ns, cur);
	for (int k = 0; k < MB_DEVICE_MAX_LEDS; k++)
		free(recs[k]);
}

static void
ndf_free(struct ndf *n)
{
	mb_ndffit_free(n->fit);
	mb_brdf_free(&n->b);
	mbs_header_free(&n->oh);
	free(n->pass_in);
	free(n->pass_out);
	free(n->cov);
	free(n->rhobuf);
	free(n->orec);
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	struct ndf n = { 0 };

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	n.fo = o.fit;
	n.verbose = o.verbose;
	setup(&n, o.input);
	read_points(&n);
	mbs_finish(n.w);
	if (n.failed)
		mb_warn("%lld of %lld points left out", n.failed, n.points);
	mbs_close(n.rd);
	ndf_free(&n);
	return 0;
}
