/* mb-render - render an SVBRDF (a reconstruction, or the ground truth of a
 * virtual material) under a point, disk or environment light, from any
 * view, to an EXR image (the renderings of paper Fig. 8, 11 and 12). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-svbrdf.h"
#include "brdf/mb-truth.h"

static const char usage[] =
	"mb-render [-v theta,phi] [-l point:theta,phi | disk:theta,phi,radius | "
	"env:file[,scale[,rotation]] | lights:file[,j]] [-E e | -E r,g,b] [-L light_res] [-W "
	"width] "
	"[-R truth_res] [-j threads] -o out.exr (reps.mbs svbrdf.mbs | -t truth.mbs | -f fit.mbs)";

#define DEG (MB_PI / 180)

enum light_kind { LIGHT_POINT, LIGHT_DISK, LIGHT_ENV, LIGHT_STREAM };

struct options {
	double view[2]; /* theta, phi in degrees */
	int have_view;  /* -v given */
	enum light_kind kind;
	double light[3]; /* theta, phi, radius in degrees */
	char *env;       /* env: or lights: file (owned) */
	long light_rec;  /* lights: the record */
	double env_scale, env_rot;
	double E[3]; /* -E: irradiance of a point or disk light */
	int have_E;
	int light_res;     /* -L */
	int width;         /* -W, 0: one pixel a texel */
	int truth_res;     /* -R, 0: TRUTH_RES of truth.mbs */
	int threads;       /* -j */
	const char *out;   /* -o */
	const char *truth; /* -t */
	const char *fit;   /* -f */
	const char *reps, *svbrdf;
};

/*
 * The light as the renderer sees it: n directions at infinity, each with an
 * RGB weight such that a texel's radiance toward o is
 *   sum_k b(o, i_k; footprint) wgt_k
 * Point: one direction, wgt = E (n.i), footprint 0.  Disk and environment:
 * the Shirley-Chiu cells of LIGHT_RES that receive light, wgt = the cell's
 * integral of L (n.i) dw, footprint the cell's solid angle.
 */
struct light_set {
	size_t n;
	double *dirs; /* 3n */
	double *wgt;  /* 3n */
	double footprint;
	int have_view; /* lights: the stream's o* */
	double view[3];
};

static void
sph_dir(double theta_deg, double phi_deg, double d[3])
{
	double t = theta_deg * DEG, p = phi_deg * DEG;
	d[0] = sin(t) * cos(p);
	d[1] = sin(t) * sin(p);
	d[2] = cos(t);
}

static void
light_add(struct light_set *L, size_t *cap, const double d[3], const double w[3])
{
	if (L->n == *cap) {
		*cap = *cap ? 2 * *cap : 64;
		L->dirs = mb_reallocarray(L->dirs, *cap, 3 * sizeof(double));
		L->wgt = mb_reallocarray(L->wgt, *cap, 3 * sizeof(double));
	}
	memcpy(L->dirs + 3 * L->n, d, 3 * sizeof(double));
	memcpy(L->wgt + 3 * L->n, w, 3 * sizeof(double));
	L->n++;
}

/* lights:FILE,J: record J of a light stream (mblight(5)), already cell
 * means on its own Shirley-Chiu grid (mb-proj.h's light cells): a key
 * photo's light as mb-probe recovered it, so that the reconstruction can be
 * rendered as the photo saw it, from the stream's VIEW unless -v says
 * otherwise */
static void
stream_light(struct light_set *L, const struct options *o)
{
	struct mbs_reader *rd = mbs_open(o->env);
	int r = (int)mbs_need_int(&rd->hdr, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, rd->name);
	size_t nc = (size_t)r * r;
	const struct mbs_field *f = mbs_need_field(&rd->hdr, "radiance", 3 * nc, rd->name);
	mbs_need_reals(&rd->hdr, "VIEW", L->view, 3, rd->name);
	L->have_view = 1;
	const void *rec = NULL;
	for (long k = 0; k <= o->light_rec; k++)
		if (!(rec = mbs_read(rd)))
			mb_die("%s: no light %ld (the stream has %ld)", rd->name, o->light_rec, k);
	float *rad = mb_mallocarray(3 * nc, sizeof *rad);
	double *dirs = mb_mallocarray(3 * nc, sizeof *dirs);
	mbs_get_f32(f, rec, rad);
	mb_light_cells(r, dirs);
	L->footprint = mb_light_footprint(r);
	size_t cap = 0;
	for (size_t k = 0; k < nc; k++) {
		const float *v = rad + 3 * k;
		const double *d = dirs + 3 * k;
		double w[3];
		if (!(v[0] > 0 || v[1] > 0 || v[2] > 0))
			continue;
		for (int c = 0; c < 3; c++)
			w[c] = v[c] * d[2] * L->footprint;
		light_add(L, &cap, d, w);
	}
	free(rad);
	free(dirs);
	mbs_close(rd);
}

/* A disk of angular radius alpha and uniform radiance E / (pi sin^2 alpha),
 * so that a surface facing it receives irradiance E, as a point light of
 * the same E does: the disk tends to the point light as alpha shrinks. */
static void
disk_light(struct light_set *L, const struct options *o)
{
	int r = o->light_res;
	double c[3], alpha = o->light[2] * DEG, cosa = cos(alpha), sa = sin(alpha);
	double cell = 2 * MB_PI / ((double)r * r), radiance = 1 / (MB_PI * sa * sa);
	/* sub-samples at most half the disk's radius apart, so a disk smaller
	 * than a cell still lands in the cells it covers */
	double cellw = sqrt(cell);
	int S = (int)ceil(2 * cellw / alpha);
	size_t cap = 0;
	double total = 0;
	S = S < 8 ? 8 : S > 64 ? 64 : S;
	sph_dir(o->light[0], o->light[1], c);
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++) {
			double sum = 0, d[3], w[3];
			for (int sj = 0; sj < S; sj++)
				for (int si = 0; si < S; si++) {
					double s[3];
					mb_sc_to_dir((i + (si + 0.5) / S) / r,
						(j + (sj + 0.5) / S) / r, s);
					if (s[0] * c[0] + s[1] * c[1] + s[2] * c[2] >= cosa)
						sum += s[2];
				}
			if (sum <= 0)
				continue;
			mb_sc_to_dir((i + 0.5) / r, (j + 0.5) / r, d);
			for (int ch = 0; ch < 3; ch++)
				w[ch] = radiance * sum * cell / ((double)S * S);
			total += w[0];
			light_add(L, &cap, d, w);
		}
	/* A cap wholly above the horizon has the projected solid angle
	 * pi sin^2(alpha) cos(theta): make the sum exact, so a Lambertian
	 * texel renders rho_d E cos(theta) to rounding. */
	if (o->light[0] * DEG + alpha <= MB_PI / 2 && total > 0) {
		double want = radiance * MB_PI * sa * sa * c[2];
		for (size_t k = 0; k < 3 * L->n; k++)
			L->wgt[k] *= want / total;
	}
	for (size_t k = 0; k < L->n; k++)
		for (int ch = 0; ch < 3; ch++)
			L->wgt[3 * k + ch] *= o->E[ch];
}

/* Radiance of a latitude-longitude map toward d: column u = phi / 2 pi (phi
 * from +x toward +y), row v = theta / pi (theta from the normal +z), the
 * convention of pbrt's infinite area light (and of mb-synth).  Pixels are
 * constant (nearest lookup): averaged over sub-samples finer than a pixel
 * this integrates the map as it is stored, and the half of the map below
 * the horizon never bleeds into the upper half. */
static void
env_lookup(
	const struct mb_image *img, const int ch[3], const double d[3], double rot, double rgb[3])
{
	double theta = acos(d[2] > 1 ? 1 : d[2] < -1 ? -1 : d[2]);
	double u = (atan2(d[1], d[0]) - rot) / (2 * MB_PI), v = theta / MB_PI;
	u -= floor(u);
	int x = (int)(u * img->width), y = (int)(v * img->height);
	x = x < 0 ? 0 : x >= img->width ? img->width - 1 : x;
	y = y < 0 ? 0 : y >= img->height ? img->height - 1 : y;
	const float *p = img->pixels + ((size_t)y * img->width + x) * img->channels;
	for (int c = 0; c < 3; c++)
		rgb[c] = p[ch[c]];
}

static void
env_light(struct light_set *L, const struct options *o)
{
	struct mb_image img;
	int ch[3] = { 0, 0, 0 }, r = o->light_res;
	mb_image_load(o->env, &img);
	if (img.channels >= 3) {
		static const char *const want[] = { "R", "G", "B" };
		for (int c = 0; c < 3; c++) {
			ch[c] = c;
			for (int k = 0; k < img.channels; k++)
				if (strcmp(img.names[k], want[c]) == 0)
					ch[c] = k;
		}
	}
	for (size_t k = 0; k < (size_t)img.width * img.height * img.channels; k++)
		if (!isfinite(img.pixels[k]) || img.pixels[k] < 0)
			mb_die("%s: negative or non-finite radiance", o->env);
	double cell = 2 * MB_PI / ((double)r * r);
	/* sub-samples about half a map pixel apart (pixels are pi / height
	 * radians tall), 4 to 16 a cell side */
	int S = (int)ceil(2 * sqrt(cell) / (MB_PI / img.height));
	S = S < 4 ? 4 : S > 16 ? 16 : S;
	size_t cap = 0;
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++) {
			double sum[3] = { 0, 0, 0 }, d[3];
			for (int sj = 0; sj < S; sj++)
				for (int si = 0; si < S; si++) {
					double s[3], rgb[3];
					mb_sc_to_dir((i + (si + 0.5) / S) / r,
						(j + (sj + 0.5) / S) / r, s);
					env_lookup(&img, ch, s, o->env_rot * DEG, rgb);
					for (int c = 0; c < 3; c++)
						sum[c] += rgb[c] * s[2];
				}
			if (sum[0] <= 0 && sum[1] <= 0 && sum[2] <= 0)
				continue;
			for (int c = 0; c < 3; c++)
				sum[c] *= o->env_scale * cell / ((double)S * S);
			mb_sc_to_dir((i + 0.5) / r, (j + 0.5) / r, d);
			light_add(L, &cap, d, sum);
		}
	mb_image_free(&img);
}

static void
make_light(struct light_set *L, const struct options *o)
{
	memset(L, 0, sizeof *L);
	if (o->kind == LIGHT_POINT) {
		size_t cap = 0;
		double d[3], w[3];
		sph_dir(o->light[0], o->light[1], d);
		for (int c = 0; c < 3; c++)
			w[c] = o->E[c] * (d[2] > 0 ? d[2] : 0);
		light_add(L, &cap, d, w);
		L->footprint = 0;
		return;
	}
	if (o->kind == LIGHT_STREAM) {
		stream_light(L, o);
		return;
	}
	L->footprint = 2 * MB_PI / ((double)o->light_res * o->light_res);
	if (o->kind == LIGHT_DISK)
		disk_light(L, o);
	else
		env_light(L, o);
}

/* Radiance toward o of the BRDF values in scratch (3 n floats). */
static void
shade_values(const struct light_set *L, const float *scratch, float rgb[3])
{
	double s[3] = { 0, 0, 0 };
	for (size_t k = 0; k < L->n; k++)
		for (int c = 0; c < 3; c++)
			s[c] += (double)scratch[3 * k + c] * L->wgt[3 * k + c];
	for (int c = 0; c < 3; c++)
		rgb[c] = (float)s[c];
}

/* Radiance of one BRDF toward o; scratch holds 3 n floats. */
static void
shade(const struct light_set *L, const struct mb_brdf *b, const double *R, const double o[3],
	float *scratch, float rgb[3])
{
	mb_brdf_eval_lights(b, R, o, L->n, L->dirs, L->footprint, scratch);
	shade_values(L, scratch, rgb);
}

/* ---- texel sources: one row of radiance at a time ---- */

struct source {
	struct mbs_reader *r;
	long width, height;
	const struct light_set *L;
	double o[3];
	int threads;
	/* reconstruction */
	struct mb_svbrdf_fields sf;
	size_t nreps;
	float *rep_rgb; /* 3 per representative */
	int *rep;
	float *w;
	const float **vec;
	/* truth */
	struct mb_truth_fields tf;
	int truth_res;
	struct mb_truth *row_truth;
	struct mb_truth_lib *lib; /* its measured tables */
	/* a per-texel analytic fit (mbfit(5)) */
	struct mb_ggx_fields gf;
	struct mb_ggx *row_fit;
	/* framed slots (enlarged references): each texel shades its own
	 * (representative, frame) pairs, from bases prepared once */
	struct mb_brdf *base;
	int *row_rep;
	float *row_w;
	double *row_frame; /* width x k */
};

/* One row's shading on the threads: texel x is one block (neighbours often
 * share a material and its cost); each pixel is computed the same way
 * whatever thread takes it. */
struct row_job {
	const struct source *s;
	float *row;
};

static void *
scratch_new(void *arg)
{
	const struct row_job *j = arg;
	return mb_mallocarray(3 * j->s->L->n + 3, sizeof(float));
}

static void
truth_texel(void *arg, int x, void *scratch)
{
	const struct row_job *j = arg;
	const struct source *s = j->s;
	struct mb_truth_model b;
	mb_truth_prepare(&b, &s->row_truth[x], s->lib, s->truth_res);
	mb_truth_eval_lights(&b, s->o, s->L->n, s->L->dirs, s->L->footprint, scratch);
	shade_values(s->L, scratch, j->row + 3 * x);
	mb_truth_model_free(&b);
}

static void
fit_texel(void *arg, int x, void *scratch)
{
	const struct row_job *j = arg;
	const struct source *s = j->s;
	float *v = scratch;
	for (size_t k = 0; k < s->L->n; k++) {
		double rgb[3];
		mb_ggx_eval(&s->row_fit[x], s->o, s->L->dirs + 3 * k, s->L->footprint, rgb);
		for (int c = 0; c < 3; c++)
			v[3 * k + c] = (float)rgb[c];
	}
	shade_values(s->L, v, j->row + 3 * x);
}

/* b_x = sum_s w[s] b_rep[s] seen through frame s: shaded slot by slot and
 * mixed in slot order (in double), like mb_svbrdf_mix */
static void
framed_texel(void *arg, int x, void *scratch)
{
	const struct row_job *j = arg;
	const struct source *s = j->s;
	int k = s->sf.k;
	double acc[3] = { 0, 0, 0 };
	for (int q = 0; q < k; q++) {
		size_t slot = (size_t)x * k + q;
		float rgb[3];
		if (s->row_rep[slot] < 0 || s->row_w[slot] == 0)
			continue;
		shade(s->L, &s->base[s->row_rep[slot]], s->row_frame + 9 * slot, s->o, scratch,
			rgb);
		for (int c = 0; c < 3; c++)
			acc[c] += (double)s->row_w[slot] * rgb[c];
	}
	for (int c = 0; c < 3; c++)
		j->row[3 * x + c] = (float)acc[c];
}

static void
render_row(struct source *s, float *row)
{
	for (long x = 0; x < s->width; x++) {
		const void *rec = mbs_read(s->r);
		const char *msg;
		if (!rec)
			mb_die("%s: stream ends after %lld of %ld texels", s->r->name,
				(long long)s->r->index, s->width * s->height);
		if (s->row_fit) {
			if ((msg = mb_ggx_get(&s->gf, rec, &s->row_fit[x])))
				mbs_die_record(s->r, "%s", msg);
		} else if (s->base) {
			size_t k = (size_t)s->sf.k;
			msg = mb_svbrdf_get(
				&s->sf, rec, s->nreps, s->row_rep + x * k, s->row_w + x * k);
			if (!msg)
				msg = mb_svbrdf_frames(&s->sf, rec, s->row_frame + 9 * x * k);
			if (msg)
				mbs_die_record(s->r, "%s", msg);
		} else if (s->rep_rgb) {
			msg = mb_svbrdf_get(&s->sf, rec, s->nreps, s->rep, s->w);
			if (msg)
				mbs_die_record(s->r, "%s", msg);
			for (int q = 0; q < s->sf.k; q++)
				s->vec[q] = s->rep[q] >= 0 ? s->rep_rgb + 3 * (size_t)s->rep[q]
							   : NULL;
			mb_svbrdf_mix(s->sf.k, s->vec, s->w, 3, row + 3 * x);
		} else {
			msg = mb_truth_get(&s->row_truth[x], &s->tf, rec);
			if (msg)
				mbs_die_record(s->r, "%s", msg);
		}
	}
	if (s->rep_rgb && !s->base)
		return;
	/* the truth: tabulating a texel's BRDF is the cost */
	struct row_job j = { s, row };
	mb_run_blocks(&(struct mb_blocks){ (int)s->width,
			      s->row_fit        ? fit_texel
				      : s->base ? framed_texel
						: truth_texel,
			      scratch_new, free, &j },
		s->threads);
}

static void
open_source(struct source *s, const struct options *o, struct mb_reps *reps)
{
	const char *path = o->truth ? o->truth : o->fit ? o->fit : o->svbrdf;
	s->r = mbs_open(path);
	s->width = s->r->hdr.width;
	s->height = s->r->hdr.height;
	if (!s->width || !s->height)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", s->r->name);
	if (s->width > MB_IMAGE_MAX_DIM || s->height > MB_IMAGE_MAX_DIM)
		mb_die("%s: %ldx%ld texels is larger than an image may be", s->r->name, s->width,
			s->height);
	if (s->r->hdr.count >= 0 && s->r->hdr.count != (int64_t)s->width * s->height)
		mb_die("%s: COUNT=%lld but WIDTH x HEIGHT = %ld", s->r->name,
			(long long)s->r->hdr.count, s->width * s->height);
	s->threads = o->threads;
	if (o->fit) {
		mb_ggx_find_fields(&s->gf, &s->r->hdr, s->r->name);
		s->row_fit = mb_mallocarray((size_t)s->width, sizeof *s->row_fit);
		return;
	}
	if (o->truth) {
		mb_truth_find_fields(&s->tf, &s->r->hdr, s->r->name);
		s->truth_res = o->truth_res ? o->truth_res : mb_truth_res(&s->r->hdr, s->r->name);
		s->row_truth = mb_mallocarray((size_t)s->width, sizeof *s->row_truth);
		if (s->tf.nmeasured)
			s->lib = mb_truth_lib_open(&s->r->hdr, s->r->name);
		return;
	}
	mb_svbrdf_find_fields(&s->sf, &s->r->hdr, s->r->name);
	mb_reps_load(reps, o->reps);
	const char *nr = mbs_get(&s->r->hdr, "NREPS");
	long long nreps;
	if (nr && (mb_str_int(nr, 0, (long long)1 << 40, &nreps) || (size_t)nreps != reps->n))
		mb_die("%s: NREPS=%s but %s has %zu representatives", s->r->name, nr,
			reps->table->name, reps->n);
	s->nreps = reps->n;
	if (s->sf.frame) {
		size_t k = (size_t)s->sf.k, wk = (size_t)s->width * k + 1;
		s->base = mb_calloc(reps->n, sizeof *s->base);
		for (size_t i = 0; i < reps->n; i++)
			mb_reps_get(reps, i, &s->base[i]);
		s->row_rep = mb_mallocarray(wk, sizeof(int));
		s->row_w = mb_mallocarray(wk, sizeof(float));
		s->row_frame = mb_mallocarray(wk, 9 * sizeof(double));
	}
	/* linearity: each representative is shaded once, texels mix the results */
	s->rep_rgb = mb_mallocarray(3 * reps->n, sizeof(float));
	float *scratch = mb_mallocarray(3 * s->L->n + 3, sizeof(float));
	struct mb_brdf b = { 0 };
	mb_brdf_init(&b, reps->f.ndf_res);
	for (size_t i = 0; i < reps->n; i++) {
		mb_reps_get(reps, i, &b);
		shade(s->L, &b, NULL, s->o, scratch, s->rep_rgb + 3 * i);
	}
	mb_brdf_free(&b);
	free(scratch);
	s->rep = mb_mallocarray((size_t)s->sf.k + 1, sizeof(int));
	s->w = mb_mallocarray((size_t)s->sf.k + 1, sizeof(float));
	s->vec = mb_mallocarray((size_t)s->sf.k + 1, sizeof(float *));
}

/* Output pixel X covers texels [X W / w, (X + 1) W / w), at least one:
 * a box average when reducing, replication when enlarging. */
static void
span(long X, long out, long in, long *a, long *b)
{
	*a = (long)((long long)X * in / out);
	*b = (long)((long long)(X + 1) * in / out);
	if (*b <= *a)
		*b = *a + 1;
}

static void
render(const struct options *o)
{
	struct light_set L;
	struct source s = { 0 };
	struct mb_reps reps = { 0 };
	make_light(&L, o);
	s.L = &L;
	if (L.have_view && !o->have_view)
		memcpy(s.o, L.view, sizeof s.o);
	else
		sph_dir(o->view[0], o->view[1], s.o);
	open_source(&s, o, &reps);

	long W = s.width, H = s.height;
	long ow = o->width ? o->width : W;
	long oh = o->width ? (long)llround((double)H * ow / W) : H;
	if (oh < 1)
		oh = 1;
	if (ow > MB_IMAGE_MAX_DIM || oh > MB_IMAGE_MAX_DIM)
		mb_usage_error("-W %d: the image would be %ldx%ld", o->width, ow, oh);
	static const char *const rgb[] = { "R", "G", "B" };
	struct mb_image_opts io = { 0 };
	io.bits = 32;
	struct mb_image_writer *w = mb_image_writer_open(
		o->out, MB_IMG_EXR, (int)ow, (int)oh, 3, rgb, &io);
	float *trow = mb_mallocarray((size_t)W * 3, sizeof(float));
	double *acc = mb_mallocarray((size_t)W * 3, sizeof(double));
	float *orow = mb_mallocarray((size_t)ow * 3, sizeof(float));
	long have = -1; /* the texel row in trow */
	struct mb_progress *pr = mb_progress_new("texels", (int64_t)W * H);
	for (long Y = 0; Y < oh; Y++) {
		long y0, y1;
		span(Y, oh, H, &y0, &y1);
		memset(acc, 0, (size_t)W * 3 * sizeof(double));
		for (long y = y0; y < y1; y++) {
			while (have < y) {
				render_row(&s, trow);
				have++;
				mb_progress_step(pr, W);
			}
			for (long k = 0; k < 3 * W; k++)
				acc[k] += trow[k];
		}
		for (long X = 0; X < ow; X++) {
			long x0, x1;
			span(X, ow, W, &x0, &x1);
			for (int c = 0; c < 3; c++) {
				double t = 0;
				for (long x = x0; x < x1; x++)
					t += acc[3 * x + c];
				orow[3 * X + c] = (float)(t / ((double)(x1 - x0) * (y1 - y0)));
			}
		}
		mb_image_writer_rows(w, orow, 1);
	}
	while (have < H - 1) {
		render_row(&s, trow); /* read (and check) the rest */
		have++;
	}
	mb_progress_end(pr);
	if (mbs_read(s.r))
		mb_die("%s: more records than WIDTH x HEIGHT = %ld", s.r->name, W * H);
	mb_image_writer_close(w);
	free(trow);
	free(acc);
	free(orow);
	free(s.rep_rgb);
	free(s.rep);
	free(s.w);
	free(s.vec);
	free(s.row_truth);
	free(s.row_fit);
	mb_truth_lib_free(s.lib);
	if (s.base) {
		for (size_t i = 0; i < s.nreps; i++)
			mb_brdf_free(&s.base[i]);
		free(s.base);
	}
	free(s.row_rep);
	free(s.row_w);
	free(s.row_frame);
	free(L.dirs);
	free(L.wgt);
	mbs_close(s.r);
	if (reps.table)
		mb_reps_free(&reps);
}

/* "point:theta,phi", "disk:theta,phi,radius", "env:file[,scale[,rotation]]" */
static void
parse_light(const char *spec, struct options *o)
{
	const char *bad = "-l: '%s' is not point:theta,phi, disk:theta,phi,radius, "
			  "env:file[,scale[,rotation]] or lights:file[,j]";
	if (strncmp(spec, "point:", 6) == 0) {
		o->kind = LIGHT_POINT;
		if (mb_opt_reals(spec + 6, o->light, 2, -360, 360, "-l point") != 2)
			mb_usage_error(bad, spec);
		if (o->light[0] < 0 || o->light[0] > 90)
			mb_usage_error("-l: light theta %g outside [0, 90] degrees", o->light[0]);
	} else if (strncmp(spec, "disk:", 5) == 0) {
		o->kind = LIGHT_DISK;
		if (mb_opt_reals(spec + 5, o->light, 3, -360, 360, "-l disk") != 3)
			mb_usage_error(bad, spec);
		if (o->light[0] < 0 || o->light[0] > 180)
			mb_usage_error("-l: light theta %g outside [0, 180] degrees", o->light[0]);
		if (!(o->light[2] >= 0.01 && o->light[2] <= 90))
			mb_usage_error(
				"-l: disk radius %g outside [0.01, 90] degrees", o->light[2]);
	} else if (strncmp(spec, "lights:", 7) == 0) {
		char *file = mb_strdup(spec + 7), *comma = strrchr(file, ',');
		long long j = 0;
		if (comma && mb_str_int(comma + 1, 0, 1LL << 40, &j) == 0)
			*comma = 0;
		if (!*file)
			mb_usage_error(bad, spec);
		o->kind = LIGHT_STREAM;
		free(o->env);
		o->env = file;
		o->light_rec = (long)j;
	} else if (strncmp(spec, "env:", 4) == 0) {
		/* trailing ",number" parts are the scale and rotation */
		char *file = mb_strdup(spec + 4), *comma;
		double v[2];
		int nv = 0;
		while (nv < 2 && (comma = strrchr(file, ',')) &&
			mb_str_real(comma + 1, -1e30, 1e30, &v[nv]) == 0) {
			*comma = 0;
			nv++;
		}
		o->kind = LIGHT_ENV;
		free(o->env);
		o->env = file;
		o->env_scale = 1;
		o->env_rot = 0;
		if (nv == 1)
			o->env_scale = v[0];
		if (nv == 2) {
			o->env_scale = v[1];
			o->env_rot = v[0];
		}
		if (!*file)
			mb_usage_error(bad, spec);
		if (!(o->env_scale >= 0))
			mb_usage_error("-l: environment scale %g is negative", o->env_scale);
	} else
		mb_usage_error(bad, spec);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	*o = (struct options){ 0 };
	int c, n;
	o->kind = LIGHT_POINT;
	o->light[0] = 30;
	o->E[0] = o->E[1] = o->E[2] = 1;
	o->light_res = 32;
	o->threads = 2;
	while ((c = getopt(argc, argv, "v:l:E:L:W:R:j:o:t:f:")) != -1) {
		switch (c) {
		case 'v':
			if (mb_opt_reals(optarg, o->view, 2, -360, 360, "-v") != 2)
				mb_usage_error("-v: '%s' is not theta,phi (degrees)", optarg);
			if (o->view[0] < 0 || o->view[0] >= 90)
				mb_usage_error(
					"-v: view theta %g outside [0, 90) degrees", o->view[0]);
			o->have_view = 1;
			break;
		case 'l': parse_light(optarg, o); break;
		case 'E':
			n = mb_opt_reals(optarg, o->E, 3, 0, 1e30, "-E");
			if (n == 1)
				o->E[1] = o->E[2] = o->E[0];
			else if (n != 3)
				mb_usage_error("-E: '%s' is not e or r,g,b", optarg);
			o->have_E = 1;
			break;
		case 'L': o->light_res = (int)mb_opt_int(optarg, 1, 256, "-L"); break;
		case 'W': o->width = (int)mb_opt_int(optarg, 1, MB_IMAGE_MAX_DIM, "-W"); break;
		case 'R': o->truth_res = (int)mb_opt_int(optarg, 1, MB_NDF_RES_MAX, "-R"); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		case 'o': o->out = optarg; break;
		case 't': o->truth = optarg; break;
		case 'f': o->fit = optarg; break;
		default: mb_usage();
		}
	}
	if (!o->out)
		mb_usage_error("-o out.exr is required");
	if (mb_image_format_by_name(o->out) != MB_IMG_EXR)
		mb_usage_error("-o %s: the output is an OpenEXR file (.exr)", o->out);
	if (o->have_E && o->kind == LIGHT_ENV)
		mb_usage_error("-E applies to point and disk lights (scale an environment with "
			       "env:file,scale)");
	if (o->truth && o->fit)
		mb_usage_error("-t and -f: one source at a time");
	if (o->fit) {
		mb_operands(argc, argv, 0, 0, "-f fit.mbs takes no other input", NULL);
		if (o->truth_res)
			mb_usage_error("-R applies to -t truth.mbs only");
	} else if (o->truth) {
		mb_operands(argc, argv, 0, 0, "-t truth.mbs takes no other input", NULL);
	} else {
		char **files = mb_operands(argc, argv, 2, 2,
			"expected reps.mbs and svbrdf.mbs, or -t truth.mbs", NULL);
		if (o->truth_res)
			mb_usage_error("-R applies to -t truth.mbs only");
		o->reps = files[0];
		o->svbrdf = files[1];
	}
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	render(&o);
	free(o.env);
	mb_close_stdout();
	return 0;
}
