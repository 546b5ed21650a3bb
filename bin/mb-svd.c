/* mb-svd - the key measurement matrix of a set of lights (paper eq. 4) and
 * its SVD per colour channel (eq. 8), for uniform measurement scaling
 * (sec. 3.3).  formats/mbsvd.5 describes the output. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-proj.h"

static const char usage[] = "mb-svd [-e eps] [lights.mbs]";

struct options {
	double eps;         /* -e: relative threshold on singular values */
	const char *lights; /* input, NULL: stdin */
};

static const char channel_name[3] = { 'R', 'G', 'B' };

/* All lights of the (single) input stream: n x 3 r^2 floats. */
static float *
read_lights(struct mbs_reader *rd, int r, size_t *count)
{
	const struct mbs_field *f = mbs_need_field(
		&rd->hdr, "radiance", 3 * (size_t)r * r, rd->name);
	size_t len = f->count, n = 0, cap = 0;
	float *all = NULL;
	const void *rec;

	while ((rec = mbs_read(rd))) {
		if (mbs_nonfinite(f, rec))
			mbs_die_record(
				rd, "radiance has %zu non-finite elements", mbs_nonfinite(f, rec));
		if (n == cap) {
			cap = cap ? 2 * cap : 64;
			all = mb_reallocarray(all, cap, len * sizeof *all);
		}
		mbs_get_f32(f, rec, all + n * len);
		n++;
	}
	if (n == 0)
		mb_die("%s: no lights", rd->name);
	if (mbs_next_stream(rd))
		mb_die("%s: more than one stream (join them with mb-cat -j)", rd->name);
	*count = n;
	return all;
}

/* The kept singular triples of one channel, padded with zeros to N. */
struct channel {
	int rank;
	double cond;
	double *sigma, *u, *vt; /* N, N x N, N x NI */
};

static void
decompose(struct channel *ch, int r, size_t n, const float *radiance, int c, double eps,
	const char *src)
{
	size_t ni = (size_t)r * r, k = n < ni ? n : ni;
	double *R = mb_mallocarray(n * ni, sizeof *R);
	double *s = mb_mallocarray(k, sizeof *s);
	double *u = mb_mallocarray(n * k, sizeof *u);
	double *vt = mb_mallocarray(k * ni, sizeof *vt);

	mb_key_matrix(r, n, radiance, c, R);
	if (mb_svd((int)n, (int)ni, R, u, s, vt))
		mb_die("%s: the SVD of the channel %c key matrix did not converge", src,
			channel_name[c]);
	/* sec. 3.3: Lambda must hold no zero or very small elements; those
	 * directions of key space are redundant lights and are dropped */
	ch->rank = 0;
	while ((size_t)ch->rank < k && s[ch->rank] > 0 && s[ch->rank] >= eps * s[0])
		ch->rank++;
	ch->cond = ch->rank ? s[0] / s[ch->rank - 1] : 0;
	ch->sigma = mb_calloc(n, sizeof(double));
	ch->u = mb_calloc(n * n, sizeof(double));
	ch->vt = mb_calloc(n * ni, sizeof(double));
	for (size_t m = 0; m < (size_t)ch->rank; m++) {
		ch->sigma[m] = s[m];
		for (size_t j = 0; j < n; j++)
			ch->u[j * n + m] = u[j * k + m];
		memcpy(ch->vt + m * ni, vt + m * ni, ni * sizeof(double));
	}
	free(R);
	free(s);
	free(u);
	free(vt);
}

static void
warn_redundant(const struct channel *ch, size_t n, double eps)
{
	int same = ch[0].rank == ch[1].rank && ch[1].rank == ch[2].rank;
	for (int c = 0; c < 3; c++) {
		size_t lost = n - (size_t)ch[c].rank;
		if (ch[c].rank == 0)
			mb_warn("the lights give no key in channel %c (all radiance zero)",
				channel_name[c]);
		else if (lost && same && c == 0)
			mb_warn("%zu of %zu lights are redundant (singular values below %g of the "
				"largest)",
				lost, n, eps);
		else if (lost && !same)
			mb_warn("%zu of %zu lights are redundant in channel %c (singular values "
				"below %g "
				"of the largest)",
				lost, n, channel_name[c], eps);
	}
}

static void
run(const struct options *o)
{
	struct mbs_reader *rd = mbs_open(o->lights);
	const char *src = rd->name;
	int r = (int)mbs_need_int(&rd->hdr, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, src);
	double view[3];
	size_t n, ni = (size_t)r * r;
	struct channel ch[3];
	struct mbs_header out;
	char key[8];
	int dim = 0;

	mbs_need_reals(&rd->hdr, "VIEW", view, 3, src);
	if (!(fabs(sqrt(view[0] * view[0] + view[1] * view[1] + view[2] * view[2]) - 1) < 1e-5) ||
		!(view[2] > 0))
		mb_die("%s: VIEW is not a unit vector above the horizon", src);
	/* before reading: the end of input frees the reader's header */
	mbs_header_derive(&out, &rd->hdr);
	float *radiance = read_lights(rd, r, &n);
	if (n > (1u << 20))
		mb_die("%s: %zu lights, at most %u", src, n, 1u << 20);
	for (int c = 0; c < 3; c++) {
		decompose(&ch[c], r, n, radiance, c, o->eps, src);
		dim += ch[c].rank;
	}
	free(radiance);
	warn_redundant(ch, n, o->eps);
	if (dim == 0)
		mb_die("%s: the lights give no key (all radiance zero)", src);

	while (out.nfields)
		mbs_remove_field(&out, (int)out.nfields - 1);
	out.width = out.height = 0;
	out.count = 3;
	mbs_set(&out, "N", "%zu", n);
	mbs_set(&out, "SVD_EPS", "%g", o->eps);
	for (int c = 0; c < 3; c++) {
		snprintf(key, sizeof key, "RANK_%c", channel_name[c]);
		mbs_set(&out, key, "%d", ch[c].rank);
	}
	mbs_set(&out, "DIM", "%d", dim);
	for (int c = 0; c < 3; c++) {
		snprintf(key, sizeof key, "COND_%c", channel_name[c]);
		mbs_set(&out, key, "%.6g", ch[c].cond);
	}
	int fs = mbs_add_field(&out, "sigma", MBS_F64, n);
	int fu = mbs_add_field(&out, "u", MBS_F64, n * n);
	int fv = mbs_add_field(&out, "vt", MBS_F64, n * ni);

	struct mbs_writer *w = mbs_create("-", &out);
	unsigned char *rec = mb_calloc(1, out.record_size);
	for (int c = 0; c < 3; c++) {
		mbs_put_f64(&out.fields[fs], rec, ch[c].sigma);
		mbs_put_f64(&out.fields[fu], rec, ch[c].u);
		mbs_put_f64(&out.fields[fv], rec, ch[c].vt);
		mbs_write(w, rec);
		free(ch[c].sigma);
		free(ch[c].u);
		free(ch[c].vt);
	}
	free(rec);
	mbs_finish(w);
	mbs_header_free(&out);
	mbs_close(rd);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int ch;

	o->eps = 1e-4;
	while ((ch = getopt(argc, argv, "e:")) != -1) {
		switch (ch) {
		case 'e': o->eps = mb_opt_real(optarg, 0, 1, "-e"); break;
		default: mb_usage();
		}
	}
	o->lights = mb_operand(argc, argv, NULL, "at most one lights file");
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_blas_threads(1);
	run(&o);
	return 0;
}
