/*
 * mb-synth - a virtual material and a virtual key-measurement rig: the
 * ground-truth SVBRDF, M representatives drawn from it, N disk-light (plus
 * environment) lighting configurations seen from o*, and the key images of
 * eq. 2 under them (paper sec. 3.1, 4.2, 5.1).  The simulation itself is
 * lib/sim's (mb-sim.h): here are the options, the output streams and the
 * table of the virtual devices' modes.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "sim/mb-sim.h"
#include "brdf/mb-truth.h"


static const char usage[] =
	"mb-synth [-V] [-m material] [-s seed] [-W width] [-H height] [-M reps] "
	"[-N lights] [-r ndf_res] [-T truth_res] [-l light_res] [-d radius] "
	"[-e envmap] [-E scale] [-v degrees] [-n sigma] [-j threads] "
	"[-w outputs] [-F measured.binary ...] -o dir | -m list\n"
	"       mb-synth photos [-VX] [options] -t truth.mbs -o dir  (mb-synth photos -h)\n"
	"       mb-synth probe [options] -t truth.mbs -c device.cal -o scene.mbs  "
	"(mb-synth probe -h)";

enum { OUT_TRUTH, OUT_REPS, OUT_LIGHTS, OUT_KEYS, NOUT };
static const char *const out_names[NOUT] = { "truth", "reps", "lights", "keys" };

struct options {
	const char *material, *dir, *envmap;
	uint64_t seed;
	int width, height, reps, nlights, ndf_res, truth_res, light_res, threads;
	double disk_radius, env_scale, view_deg, noise;
	int want[NOUT];
	int verbose;
	int nmeasured; /* -F */
	const char *measured[MB_TRUTH_MEASURED_MAX];
};

/* ---- output ---- */

static void
common_keys(struct mbs_header *h, const struct options *o)
{
	mbs_history(h, mb_cmdline());
	mbs_set(h, "MATERIAL", "%s", o->material);
	mbs_set(h, "SEED", "%llu", (unsigned long long)o->seed);
}

static void
light_keys(struct mbs_header *h, const struct mb_sim_lights *L, const struct options *o)
{
	mb_sim_light_header(h, L->n, L->res, L->view, L->radius, L->edge, L->disk_radiance);
	if (o->envmap) {
		mbs_set(h, "ENVMAP", "%s", o->envmap);
		mbs_set(h, "ENV_SCALE", "%.9g", L->env_scale);
		mbs_set(h, "ENV_MEAN", "%.9g", L->env_mean);
	}
}

/* output `which` as dir/NAME.mbs, or stdout for -o - */
static char *
out_path(const struct options *o, int which)
{
	char name[16];
	if (strcmp(o->dir, "-") == 0)
		return mb_strdup("-");
	snprintf(name, sizeof name, "%s.mbs", out_names[which]);
	return mb_path_join(o->dir, name);
}

/* output `which` with header h (its fields set, freed here) */
static void
write_records(
	const struct options *o, int which, struct mbs_header *h, mb_sim_fill_fn *fill, void *ctx)
{
	char *path = out_path(o, which);
	mb_sim_write_records(path, h, fill, ctx);
	free(path);
	mbs_header_free(h);
}

struct truth_fill {
	const struct mb_sim_sample *s;
	struct mb_truth_fields f;
};

static void
truth_fill(void *ctx, size_t k, unsigned char *rec)
{
	struct truth_fill *t = ctx;
	mb_truth_put(&t->s->texel[k], &t->f, rec);
}

static void
write_truth(const struct options *o, const struct mb_sim_sample *s)
{
	struct mbs_header h;
	struct truth_fill t = { s, { 0 } };

	mbs_header_init(&h);
	common_keys(&h, o);
	mbs_set(&h, "TRUTH_RES", "%d", o->truth_res);
	h.width = s->width;
	h.height = s->height;
	h.count = (int64_t)s->width * s->height;
	/* the measured tables, as absolute paths: the truth's readers resolve
	 * a relative one from the truth's own directory */
	for (int k = 0; k < mb_truth_lib_count(s->lib); k++) {
		char key[32], *abs = realpath(mb_truth_lib_path(s->lib, k), NULL);
		if (!abs)
			mb_die("%s:", mb_truth_lib_path(s->lib, k));
		snprintf(key, sizeof key, "MEASURED_%d", k);
		mbs_set(&h, key, "%s", abs);
		free(abs);
	}
	if (s->kinds) /* version 2 only where needed: microfacet truths keep their bytes */
		mb_truth_add_kind_fields(&h);
	else
		mb_truth_add_fields(&h);
	mb_truth_find_fields(&t.f, &h, "truth");
	write_records(o, OUT_TRUTH, &h, truth_fill, &t);
}

struct reps_fill {
	unsigned char *recs;
	size_t record_size;
};

static void
reps_fill(void *ctx, size_t k, unsigned char *rec)
{
	struct reps_fill *r = ctx;
	memcpy(rec, r->recs + k * r->record_size, r->record_size);
}

static void
write_reps(const struct options *o, const struct mb_sim_sample *s, uint64_t seed)
{
	struct mbs_header h;
	struct mb_brdf_fields f;
	size_t ntex = (size_t)s->width * s->height, m = (size_t)o->reps;
	double t0 = mb_monotonic();

	if (m > ntex)
		mb_die("-M %zu: more representatives than the %zu texels", m, ntex);
	mbs_header_init(&h);
	common_keys(&h, o);
	h.count = (int64_t)m;
	mb_brdf_add_fields(&h, o->ndf_res);
	mb_brdf_find_fields(&f, &h, "reps");
	struct reps_fill r = { mb_sim_reps(s, m, o->ndf_res,
				       mb_sim_material_find(o->material)->local, seed, &f,
				       h.record_size, o->threads),
		h.record_size };
	write_records(o, OUT_REPS, &h, reps_fill, &r);
	if (o->verbose)
		fprintf(stderr, "%s: reps: %zu at NDF_RES %d, %.1f ms each\n", mb_progname(), m,
			o->ndf_res, m ? (mb_monotonic() - t0) * 1e3 / m : 0.0);
	free(r.recs);
}

struct lights_fill {
	const struct mb_sim_lights *L;
	const struct mbs_field *radiance, *centre;
};

static void
lights_fill(void *ctx, size_t l, unsigned char *rec)
{
	struct lights_fill *f = ctx;
	mbs_put_f32(f->radiance, rec, f->L->radiance + 3 * f->L->cells * l);
	mbs_put_f64(f->centre, rec, f->L->centre + 3 * l);
}

static void
write_lights(const struct options *o, const struct mb_sim_lights *L)
{
	struct mbs_header h;
	struct lights_fill f = { L, NULL, NULL };

	mbs_header_init(&h);
	common_keys(&h, o);
	light_keys(&h, L, o);
	h.count = L->n;
	mbs_add_field(&h, "radiance", MBS_F32, 3 * L->cells);
	mbs_add_field(&h, "centre", MBS_F32, 3);
	f.radiance = mbs_need_field(&h, "radiance", 3 * L->cells, "lights");
	f.centre = mbs_need_field(&h, "centre", 3, "lights");
	write_records(o, OUT_LIGHTS, &h, lights_fill, &f);
}

/* keys come a batch at a time, computed when the writer reaches it */
struct keys_fill {
	struct mb_sim_keys k;
	const struct mbs_field *key;
	const float *batch;
	size_t ntex;
	int threads, progress;
};

static void
keys_fill(void *ctx, size_t t, unsigned char *rec)
{
	struct keys_fill *f = ctx;
	if (t % MB_SIM_KEYS_BATCH == 0) {
		if (f->progress && t)
			fprintf(stderr, "\r%s: keys %zu/%zu", mb_progname(), t, f->ntex);
		f->batch = mb_sim_keys_batch(&f->k, t, f->threads);
	}
	mbs_put_f32(f->key, rec, f->batch + (t % MB_SIM_KEYS_BATCH) * 3 * f->k.L->n);
}

static void
write_keys(const struct options *o, const struct mb_sim_sample *s, const struct mb_sim_lights *L,
	uint64_t seed)
{
	struct mbs_header h;
	struct keys_fill f;
	size_t ntex = (size_t)s->width * s->height;
	double t0 = mb_monotonic();

	mbs_header_init(&h);
	common_keys(&h, o);
	light_keys(&h, L, o);
	mbs_set(&h, "TRUTH_RES", "%d", o->truth_res);
	mbs_set(&h, "NOISE", "%.9g", o->noise);
	h.width = s->width;
	h.height = s->height;
	h.count = (int64_t)ntex;
	mbs_add_field(&h, "key", MBS_F32, 3 * (size_t)L->n);
	memset(&f, 0, sizeof f);
	f.key = mbs_need_field(&h, "key", 3 * (size_t)L->n, "keys");
	f.ntex = ntex;
	f.threads = o->threads;
	f.progress = isatty(2);
	mb_sim_keys_init(&f.k, s, L, o->truth_res, o->noise, seed);
	write_records(o, OUT_KEYS, &h, keys_fill, &f);
	if (f.progress)
		fprintf(stderr, "\r%s: keys %zu/%zu\n", mb_progname(), ntex, ntex);
	if (o->verbose)
		fprintf(stderr,
			"%s: keys: %zu texels, TRUTH_RES %d, LIGHT_RES %d, N %d, "
			"%d threads: %.3f ms per texel\n",
			mb_progname(), ntex, o->truth_res, L->res, L->n, o->threads,
			(mb_monotonic() - t0) * 1e3 / (double)ntex);
	mb_sim_keys_free(&f.k);
}

/* ---- main ---- */

static void
parse_outputs(const char *s, int want[NOUT])
{
	char *copy = mb_strdup(s), *save = NULL;
	for (int k = 0; k < NOUT; k++)
		want[k] = 0;
	for (char *w = strtok_r(copy, ",", &save); w; w = strtok_r(NULL, ",", &save)) {
		int k;
		for (k = 0; k < NOUT; k++)
			if (strcmp(w, out_names[k]) == 0)
				break;
		if (k == NOUT)
			mb_usage_error("-w: unknown output '%s' (truth, reps, lights, keys)", w);
		want[k] = 1;
	}
	free(copy);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c, nwant = 0;

	*o = (struct options){ .material = "default",
		.seed = 1,
		.width = 256,
		.height = 256,
		.reps = 300,
		.nlights = 50,
		.ndf_res = MB_NDF_RES_DEFAULT,
		.truth_res = MB_TRUTH_RES_DEFAULT,
		.light_res = 32,
		.threads = 2,
		.disk_radius = 0.4 * MB_PI,
		.env_scale = 0.25,
		.view_deg = 45 };
	for (int k = 0; k < NOUT; k++)
		o->want[k] = 1;
	while ((c = getopt(argc, argv, "Vm:s:W:H:M:N:r:T:l:d:e:E:v:n:j:w:o:F:")) != -1) {
		switch (c) {
		case 'F':
			if (o->nmeasured == MB_TRUTH_MEASURED_MAX)
				mb_usage_error("-F: more than %d tables", MB_TRUTH_MEASURED_MAX);
			o->measured[o->nmeasured++] = optarg;
			break;
		case 'V': o->verbose = 1; break;
		case 'm': o->material = optarg; break;
		case 's': o->seed = (uint64_t)mb_opt_int(optarg, 0, INT64_MAX, "-s"); break;
		case 'W': o->width = (int)mb_opt_int(optarg, 1, 65536, "-W"); break;
		case 'H': o->height = (int)mb_opt_int(optarg, 1, 65536, "-H"); break;
		case 'M': o->reps = (int)mb_opt_int(optarg, 0, 1000000, "-M"); break;
		case 'N': o->nlights = (int)mb_opt_int(optarg, 1, 10000, "-N"); break;
		case 'r': o->ndf_res = (int)mb_opt_int(optarg, 2, MB_NDF_RES_MAX, "-r"); break;
		case 'T': o->truth_res = (int)mb_opt_int(optarg, 2, MB_NDF_RES_MAX, "-T"); break;
		case 'l': o->light_res = (int)mb_opt_int(optarg, 1, 256, "-l"); break;
		case 'd': o->disk_radius = mb_opt_real(optarg, 0, MB_PI, "-d"); break;
		case 'e': o->envmap = optarg; break;
		case 'E': o->env_scale = mb_opt_real(optarg, 0, 1e6, "-E"); break;
		case 'v': o->view_deg = mb_opt_real(optarg, 0, 89, "-v"); break;
		case 'n': o->noise = mb_opt_real(optarg, 0, 10, "-n"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'w': parse_outputs(optarg, o->want); break;
		case 'o': o->dir = optarg; break;
		default: mb_usage();
		}
	}
	mb_no_operands(argc, argv);
	if (strcmp(o->material, "list") == 0)
		return;
	const struct mb_sim_material *m = mb_sim_material_find(o->material);
	if (!m)
		mb_usage_error("-m: unknown material '%s' (-m list shows them)", o->material);
	if (o->nmeasured < m->measured)
		mb_usage_error("-m %s: needs %d measured table%s (-F file)", o->material,
			m->measured, m->measured == 1 ? "" : "s");
	if (!o->dir)
		mb_usage_error("no output directory (-o)");
	for (int k = 0; k < NOUT; k++)
		nwant += o->want[k];
	if (nwant == 0)
		mb_usage_error("-w: no output selected");
	if (strcmp(o->dir, "-") == 0 && nwant != 1)
		mb_usage_error("-o -: select exactly one output with -w");
}

/*
 * The virtual devices, each a mode implemented in lib/sim/synth-MODE.c.  To add
 * one: declare its function in lib/sim/mb-sim.h and list it here.
 */
static const struct mb_synth_mode modes[] = {
	{ "", NULL, "" }, /* (placeholder: the table is never empty) */
	{ "photos", mb_synth_photos, "the key photographs of phase 2 (sec. 4.2)" },
	{ "probe", mb_synth_probe, "the condenser probe's frames at truth texels (sec. 4.1)" },
};

/* the material, its truth, representatives, lights and keys (-w) */
static void
synth(const struct options *o)
{
	struct mb_sim_sample s;
	struct mb_sim_lights L;
	uint64_t seed = mb_sim_mix64(o->seed ^ 0x6d622d73796e7468ULL);
	int lights = o->want[OUT_LIGHTS] || o->want[OUT_KEYS];

	mb_blas_threads(1);
	if (strcmp(o->dir, "-") != 0)
		mb_path_mkdir(o->dir);
	if (lights)
		mb_sim_lights_make(&L,
			&(struct mb_sim_light_opts){ o->light_res, o->nlights, o->view_deg,
				o->disk_radius, o->envmap, o->env_scale },
			mb_sim_hash3(seed, 3, 0));
	mb_sim_sample_make(&s, mb_sim_material_find(o->material),
		o->nmeasured ? mb_truth_lib_new(o->nmeasured, o->measured) : NULL,
		mb_sim_hash3(seed, 1, 0), o->width, o->height);
	if (o->want[OUT_REPS] && s.kinds)
		mb_die("-m %s: texels outside mb's model have no exact representative; "
		       "leave reps out of -w (take them from mb-synth probe)",
			o->material);
	if (o->want[OUT_TRUTH])
		write_truth(o, &s);
	if (o->want[OUT_REPS])
		write_reps(o, &s, mb_sim_hash3(seed, 2, 0));
	if (o->want[OUT_LIGHTS])
		write_lights(o, &L);
	if (o->want[OUT_KEYS])
		write_keys(o, &s, &L, mb_sim_hash3(seed, 4, 0));
	if (lights)
		mb_sim_lights_free(&L);
	mb_sim_sample_free(&s);
}

int
main(int argc, char **argv)
{
	struct options o;

	/* a virtual device: "mb-synth MODE ..." (lib/sim/mb-sim.h) */
	for (size_t m = 0; argc > 1 && m < sizeof modes / sizeof *modes; m++)
		if (modes[m].fn && strcmp(argv[1], modes[m].name) == 0) {
			/* the mode's messages and history say "mb-synth MODE" */
			static char name[64];
			snprintf(name, sizeof name, "mb-synth %s", modes[m].name);
			argv[1] = name;
			return modes[m].fn(argc - 1, argv + 1);
		}
	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	if (strcmp(o.material, "list") == 0) {
		for (int k = 0; k < mb_sim_nmaterials; k++)
			printf("%-8s %s\n", mb_sim_materials[k].name, mb_sim_materials[k].what);
	} else {
		synth(&o);
		if (strcmp(o.dir, "-") == 0)
			return 0;
	}
	mb_close_stdout();
	return 0;
}
