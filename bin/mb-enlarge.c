/* mb-enlarge - synthetic enlargement of the representatives (paper sec. 3.4):
 * every base representative seen under a set of tangent rotations and
 * normal tilts, each written as a reference (base index and frame, eq. 13),
 * never as a copied BRDF (formats/mbref.5). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"


static const char usage[] =
	"mb-enlarge [-t count[,degrees]] [-n azimuths,polars[,degrees]] [reps.mbs]";

struct options {
	int tangents;         /* -t: rotations about the normal (1: none) */
	double tangent_range; /* degrees they cover, evenly, from 0 */
	int azimuths, polars; /* -n: tilted normals (polars 0: none) */
	double tilt;          /* degrees of the largest tilt */
	const char *reps;
};

static void
parse_tangents(const char *s, struct options *o)
{
	double v[2];
	int n = mb_opt_reals(s, v, 2, 1, 1e6, "-t");
	if (v[0] != floor(v[0]) || v[0] > 100000)
		mb_usage_error("-t: '%s': the count must be an integer in [1, 100000]", s);
	o->tangents = (int)v[0];
	o->tangent_range = n > 1 ? v[1] : 360;
	if (o->tangent_range > 360)
		mb_usage_error("-t: '%s': the range must be at most 360 degrees", s);
}

static void
parse_normals(const char *s, struct options *o)
{
	double v[3];
	int n = mb_opt_reals(s, v, 3, 0, 1e6, "-n");
	if (n == 1 && v[0] == 0) {
		o->azimuths = o->polars = 0;
		return;
	}
	if (n < 2 || v[0] != floor(v[0]) || v[1] != floor(v[1]) || v[0] < 1 || v[1] < 1 ||
		v[0] > 100000 || v[1] > 100000)
		mb_usage_error("-n: '%s': expected azimuths,polars[,degrees], counts in [1, "
			       "100000] (or 0)",
			s);
	o->azimuths = (int)v[0];
	o->polars = (int)v[1];
	o->tilt = n > 2 ? v[2] : 75;
	if (!(o->tilt > 0 && o->tilt < 90))
		mb_usage_error("-n: '%s': the tilt must be in (0, 90) degrees", s);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int ch;

	*o = (struct options){ 360, 360, 120, 30, 75, NULL };
	while ((ch = getopt(argc, argv, "t:n:")) != -1) {
		switch (ch) {
		case 't': parse_tangents(optarg, o); break;
		case 'n': parse_normals(optarg, o); break;
		default: mb_usage();
		}
	}
	o->reps = mb_operand(argc, argv, NULL, "too many files");
}

/* the representatives of a stream, counted by reading every one of them:
 * the BRDFs stay where they are, but a header alone proves nothing (a short,
 * cut or garbage-tailed input dies here, before any output) */
static int64_t
count_reps(struct mbs_reader *rd)
{
	int64_t m = 0;
	while (mbs_read(rd))
		if (++m > INT32_MAX)
			mb_die("%s: more than %d representatives", rd->name, INT32_MAX);
	if (m == 0)
		mb_die("%s: no representatives", rd->name);
	return m;
}

/* the frames of one base, computed once: the untilted normal first, then
 * rings of polar angle j tilt / polars (j = 1..polars), each at azimuths
 * k 360 / azimuths; within a normal the tangent turns k range / tangents */
static float *
make_frames(const struct options *o, size_t nnorm, size_t nt)
{
	float *frames = mb_mallocarray(nnorm * nt, 9 * sizeof(float));
	for (size_t q = 0; q < nnorm; q++) {
		double n[3] = { 0, 0, 1 };
		if (q > 0) {
			size_t j = (q - 1) / (size_t)o->azimuths + 1,
			       k = (q - 1) % (size_t)o->azimuths;
			double th = (double)j * o->tilt / o->polars * MB_PI / 180,
			       az = 2 * MB_PI * (double)k / o->azimuths;
			n[0] = sin(th) * cos(az);
			n[1] = sin(th) * sin(az);
			n[2] = cos(th);
		}
		for (size_t t = 0; t < nt; t++) {
			double R[9], phi = (double)t * o->tangent_range / o->tangents * MB_PI / 180;
			mb_frame_make(R, n, phi);
			for (int e = 0; e < 9; e++)
				frames[9 * (q * nt + t) + e] = (float)R[e];
		}
	}
	return frames;
}

/* the reference stream's header: the input's keys, no fields of its own but
 * rep and frame */
static void
make_header(struct mbs_header *out, const struct mbs_header *in, const struct options *o, int64_t m,
	size_t per)
{
	mbs_header_derive(out, in);
	while (out->nfields)
		mbs_remove_field(out, (int)out->nfields - 1);
	out->width = out->height = 0;
	out->count = m * (int64_t)per;
	if (o->reps)
		mbs_set(out, "REPS", "%s", o->reps);
	mbs_set(out, "NREPS", "%lld", (long long)m);
	mbs_set(out, "ENLARGE_TANGENTS", "%d,%.9g", o->tangents, o->tangent_range);
	if (o->polars)
		mbs_set(out, "ENLARGE_NORMALS", "%d,%d,%.9g", o->azimuths, o->polars, o->tilt);
	else
		mbs_set(out, "ENLARGE_NORMALS", "0");
	mbs_set(out, "ENLARGE_FACTOR", "%zu", per);
	mbs_add_field(out, "rep", MBS_I32, 1);
	mbs_add_field(out, "frame", MBS_F32, 9);
}

static void
write_refs(const struct mbs_header *out, int64_t m, size_t per, const float *frames)
{
	const struct mbs_field *repf = &out->fields[mbs_find_field(out, "rep")],
			       *framef = &out->fields[mbs_find_field(out, "frame")];
	unsigned char *rec = mb_calloc(1, out->record_size);
	struct mbs_writer *w = mbs_create("-", out);
	struct mb_progress *pr = mb_progress_new("references", out->count);
	for (int64_t b = 0; b < m; b++) {
		for (size_t f = 0; f < per; f++) {
			int64_t r = b;
			mbs_put_i64(repf, rec, &r);
			mbs_put_f32(framef, rec, frames + 9 * f);
			mbs_write(w, rec);
		}
		mb_progress_step(pr, (int64_t)per);
	}
	mb_progress_end(pr);
	mbs_finish(w);
	free(rec);
}

int
main(int argc, char **argv)
{
	struct options o;
	struct mbs_header out;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	struct mbs_reader *rd = mbs_open(o.reps);
	int64_t m = count_reps(rd);
	size_t nnorm = 1 + (size_t)o.azimuths * (size_t)o.polars, nt = (size_t)o.tangents;
	size_t per = nnorm * nt;
	if (per > (size_t)1 << 31 || (size_t)m > ((size_t)1 << 40) / per)
		mb_die("%lld x %zu references are too many", (long long)m, per);
	make_header(&out, &rd->hdr, &o, m, per);
	if (mbs_next_stream(rd))
		mb_die("%s: more than one stream (join them with mb-cat -j)", rd->name);
	float *frames = make_frames(&o, nnorm, nt);
	write_refs(&out, m, per, frames);
	free(frames);
	mbs_header_free(&out);
	mbs_close(rd);
	return 0;
}
