/* mb-maps - turn per-texel neighbour weights into the SVBRDF as a user keeps
 * it: a spatial stream of representative indices and weights, the
 * representative table beside it, and EXR maps (paper eq. 5). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mb.h"
#include "mb-svbrdf.h"

static const char usage[] = "mb-maps -o dir reps.mbs match.mbs < weights.mbs";

/* weights.exr holds rep.s and w.s for this many slots at most */
#define MAX_MAP_SLOTS (MB_IMAGE_MAX_CHANNELS / 2)

struct options {
	const char *dir;
	const char *reps, *match;
};

/* What one texel becomes, and the tables that resolve it. */
struct maps {
	size_t nreps, nmatch;
	int *match_rep;           /* match record -> representative index */
	float *match_frame;       /* 9 per match record (references), NULL: none */
	float *rep_rho, *rep_cs;  /* 3 per representative */
	int k;
	const struct mbs_field *nbr, *w;
	/* output */
	struct mbs_header out;
	const struct mbs_field *o_rep, *o_rho, *o_cs, *o_frame, *o_normal, *o_tangent;
	int *pass_in, *pass_out;  /* field indices copied as they are */
	int npass;
};

static char *join(const char *dir, const char *name)
{
	size_t n = strlen(dir) + strlen(name) + 2;
	char *p = mb_malloc(n);
	snprintf(p, n, "%s/%s", dir, name);
	return p;
}

/* mkdir -p */
static void make_dir(const char *dir)
{
	char *p = mb_strdup(dir);
	struct stat st;
	for (char *s = p + 1; ; s++) {
		char c = *s;
		if (c != '/' && c != 0)
			continue;
		*s = 0;
		if (mkdir(p, 0777) != 0 && errno != EEXIST)
			mb_die("%s:", p);
		*s = c;
		if (!c)
			break;
	}
	if (stat(dir, &st) != 0)
		mb_die("%s:", dir);
	if (!S_ISDIR(st.st_mode))
		mb_die("%s: not a directory", dir);
	free(p);
}

/* A frame as stored (f32, row-major): a rotation within f32 rounding. */
static int bad_frame(const float *R)
{
	for (int a = 0; a < 3; a++)
		for (int b = 0; b < 3; b++) {
			double d = 0;
			for (int r = 0; r < 3; r++)
				d += (double)R[3 * r + a] * R[3 * r + b];
			if (!(fabs(d - (a == b)) <= 1e-4))
				return 1;
		}
	return 0;
}

/* Only rep (and frame) of each matching vector is needed: the table is read
 * as a stream and the vectors dropped, so 864k references cost 40 bytes each. */
static void load_tables(struct maps *m, const struct mbs_table *reps,
	struct mbs_table *match)
{
	struct mb_brdf_fields bf;
	mb_brdf_find_fields(&bf, &reps->hdr, reps->name);
	m->nreps = reps->n;
	if (!m->nreps)
		mb_die("%s: no representatives", reps->name);
	m->rep_rho = mb_mallocarray(3 * m->nreps, sizeof(float));
	m->rep_cs = mb_mallocarray(3 * m->nreps, sizeof(float));
	for (size_t i = 0; i < m->nreps; i++) {
		const void *rec = mbs_table_record(reps, i);
		mbs_get_f32(bf.rho_d, rec, m->rep_rho + 3 * i);
		mbs_get_f32(bf.c_s, rec, m->rep_cs + 3 * i);
		for (int c = 0; c < 3; c++)
			if (!isfinite(m->rep_rho[3 * i + c]) || !isfinite(m->rep_cs[3 * i + c]))
				mb_die("%s: record %zu: rho_d or c_s not finite", reps->name, i + 1);
	}
	struct mbs_reader *rd = mbs_open(match->name);
	const struct mbs_field *rf = mbs_need_field(&rd->hdr, "rep", 1, rd->name);
	const struct mbs_field *ff = mbs_find_field(&rd->hdr, "frame") >= 0 ?
		mbs_need_field(&rd->hdr, "frame", 9, rd->name) : NULL;
	size_t cap = rd->hdr.count > 0 ? (size_t)rd->hdr.count : 1024;
	const void *rec;
	m->match_rep = mb_mallocarray(cap, sizeof(int));
	m->match_frame = ff ? mb_mallocarray(cap, 9 * sizeof(float)) : NULL;
	m->nmatch = 0;
	while ((rec = mbs_read(rd))) {
		int64_t r;
		size_t i = m->nmatch++;
		if (i == cap) {
			cap *= 2;
			m->match_rep = mb_reallocarray(m->match_rep, cap, sizeof(int));
			if (ff)
				m->match_frame = mb_reallocarray(m->match_frame, cap, 9 * sizeof(float));
		}
		mbs_get_i64(rf, rec, &r);
		if (r < 0 || (uint64_t)r >= m->nreps)
			mb_die("%s: record %zu: rep %lld is not a record of %s (%zu)", rd->name,
				i + 1, (long long)r, reps->name, m->nreps);
		m->match_rep[i] = (int)r;
		if (ff) {
			mbs_get_f32(ff, rec, m->match_frame + 9 * i);
			if (mbs_nonfinite(ff, rec) || bad_frame(m->match_frame + 9 * i))
				mbs_die_record(rd, "frame is not a rotation");
		}
	}
	if (!m->nmatch)
		mb_die("%s: no matching vectors", rd->name);
	/* the header is all the rest needs (it is nested in the output) */
	mbs_header_free(&match->hdr);
	mbs_header_copy(&match->hdr, &rd->hdr);
	mbs_close(rd);
}

/* The svbrdf.mbs layout: the input's fields minus the key vectors (and any
 * field we rewrite), then rep, rho_d, c_s. */
static void output_header(struct maps *m, const struct mbs_header *in, const char *src,
	const struct options *o, const struct mbs_table *reps, const struct mbs_table *match)
{
	static const char *const dropped[] = { "key", "ukey", "rep", "rho_d", "c_s", "frame",
		"normal", "tangent" };
	if (!in->width || !in->height)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", src);
	m->nbr = mbs_need_field(in, "nbr", 0, src);
	m->w = mbs_need_field(in, "w", m->nbr->count, src);
	if (m->nbr->count > 1024)
		mb_die("%s: %zu neighbours a texel; at most 1024", src, m->nbr->count);
	m->k = (int)m->nbr->count;
	mbs_header_derive(&m->out, in);
	for (size_t d = 0; d < sizeof dropped / sizeof *dropped; d++) {
		int f = mbs_find_field(&m->out, dropped[d]);
		if (f >= 0)
			mbs_remove_field(&m->out, f);
	}
	m->npass = (int)m->out.nfields;
	m->pass_in = mb_mallocarray(m->out.nfields + 1, sizeof(int));
	m->pass_out = mb_mallocarray(m->out.nfields + 1, sizeof(int));
	for (int i = 0; i < m->npass; i++) {
		m->pass_out[i] = i;
		m->pass_in[i] = mbs_find_field(in, m->out.fields[i].name);
	}
	int fr = mbs_add_field(&m->out, "rep", MBS_I32, (size_t)m->k);
	int fd = mbs_add_field(&m->out, "rho_d", MBS_F32, 3);
	int fc = mbs_add_field(&m->out, "c_s", MBS_F32, 3);
	m->o_rep = &m->out.fields[fr];
	m->o_rho = &m->out.fields[fd];
	m->o_cs = &m->out.fields[fc];
	if (m->match_frame) {
		int ff = mbs_add_field(&m->out, "frame", MBS_F32, 9 * (size_t)m->k);
		int fn = mbs_add_field(&m->out, "normal", MBS_F32, 3);
		int ft = mbs_add_field(&m->out, "tangent", MBS_F32, 3);
		m->o_frame = &m->out.fields[ff];
		m->o_normal = &m->out.fields[fn];
		m->o_tangent = &m->out.fields[ft];
	}
	mbs_nest(&m->out, o->reps, &reps->hdr);
	mbs_nest(&m->out, o->match, &match->hdr);
	mbs_set(&m->out, "REPS", "reps.mbs");
	mbs_set(&m->out, "NREPS", "%zu", m->nreps);
	(void)match;
}

/*
 * The texel's normal and tangent (paper sec. 5.2, Fig. 12): the weights
 * applied to the slots' frame normals and tangents.  n = sum w_s n_s,
 * normalised.  Tangents first take the sign that agrees with the tangent of
 * the heaviest slot (an anisotropic lobe symmetric under a half turn gives
 * references at phi and phi + 180 degrees that are the same BRDF: summing
 * them as they are would cancel), then t = sum w_s t_s is made
 * perpendicular to n and normalised.  Degenerate sums fall back to the
 * heaviest slot's vectors.
 */
static void texel_frame(int k, const int *slot, const float *w, const float *frames,
	float nout[3], float tout[3])
{
	double n[3] = {0}, t[3] = {0}, ref[3] = {1, 0, 0}, refn[3] = {0, 0, 1}, best = -HUGE_VAL;
	for (int s = 0; s < k; s++)
		if (slot[s] >= 0 && w[s] > best) {
			const float *R = frames + 9 * (size_t)slot[s];
			best = w[s];
			for (int e = 0; e < 3; e++) {
				ref[e] = R[3 * e];
				refn[e] = R[3 * e + 2];
			}
		}
	for (int s = 0; s < k; s++) {
		if (slot[s] < 0)
			continue;
		const float *R = frames + 9 * (size_t)slot[s];
		double dot = R[0] * ref[0] + R[3] * ref[1] + R[6] * ref[2], sg = dot < 0 ? -1 : 1;
		for (int e = 0; e < 3; e++) {
			n[e] += (double)w[s] * R[3 * e + 2];
			t[e] += sg * w[s] * R[3 * e];
		}
	}
	double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
	if (!(len > 1e-6))
		memcpy(n, refn, sizeof n), len = 1;
	for (int e = 0; e < 3; e++)
		n[e] /= len;
	double tn = t[0] * n[0] + t[1] * n[1] + t[2] * n[2];
	for (int e = 0; e < 3; e++)
		t[e] -= tn * n[e];
	len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
	if (!(len > 1e-6)) {
		tn = ref[0] * n[0] + ref[1] * n[1] + ref[2] * n[2];
		for (int e = 0; e < 3; e++)
			t[e] = ref[e] - tn * n[e];
		len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
		if (!(len > 1e-6))   /* the tangent was the normal: any perpendicular */
			t[0] = n[2], t[1] = 0, t[2] = -n[0], len = sqrt(n[0] * n[0] + n[2] * n[2]);
	}
	for (int e = 0; e < 3; e++) {
		nout[e] = (float)n[e];
		tout[e] = (float)(t[e] / len);
	}
}

/* The copy of the table: its own header, our command line as history. */
static void copy_reps(const struct mbs_table *reps, const char *path)
{
	struct mbs_header h;
	mbs_header_derive(&h, &reps->hdr);
	h.count = (int64_t)reps->n;
	struct mbs_writer *w = mbs_create(path, &h);
	for (size_t i = 0; i < reps->n; i++)
		mbs_write(w, mbs_table_record(reps, i));
	mbs_finish(w);
	mbs_header_free(&h);
}

static struct mb_image_writer *open_map(const char *dir, const char *name, int width,
	int height, int channels, const char *const *names)
{
	char *path = join(dir, name);
	struct mb_image_opts io = {0};
	io.bits = 32;
	struct mb_image_writer *w = mb_image_writer_open(path, MB_IMG_EXR, width, height,
		channels, names, &io);
	free(path);
	return w;
}

static void run(const struct options *o)
{
	struct maps m = {0};
	struct mbs_table *reps = mbs_load_table(o->reps);
	/* match.mbs: its header and rep/frame fields only (load_tables) */
	struct mbs_table *match = mb_calloc(1, sizeof *match);
	match->name = mb_strdup(o->match);
	mbs_header_init(&match->hdr);
	load_tables(&m, reps, match);
	struct mbs_reader *r = mbs_open("-");
	output_header(&m, &r->hdr, r->name, o, reps, match);
	long width = r->hdr.width, height = r->hdr.height;
	int free_sum = mb_weights_free_sum(&r->hdr);
	if (r->hdr.count >= 0 && r->hdr.count != (int64_t)width * height)
		mb_die("%s: COUNT=%lld but WIDTH x HEIGHT = %ld", r->name,
			(long long)r->hdr.count, width * height);
	m.out.count = (int64_t)width * height;
	if (width > MB_IMAGE_MAX_DIM || height > MB_IMAGE_MAX_DIM)
		mb_die("%s: %ldx%ld texels is larger than an image may be", r->name, width, height);

	make_dir(o->dir);
	char *svbrdf_path = join(o->dir, "svbrdf.mbs"), *reps_path = join(o->dir, "reps.mbs");
	int k = m.k, mk = k < MAX_MAP_SLOTS ? k : MAX_MAP_SLOTS;
	if (mk < k)
		mb_warn("weights.exr holds the first %d of %d slots a texel (svbrdf.mbs has all)", mk, k);
	char **wnames = mb_calloc((size_t)(2 * mk + 1), sizeof(char *));
	for (int s = 0; s < mk; s++) {
		char buf[32];
		snprintf(buf, sizeof buf, "rep.%d", s);
		wnames[s] = mb_strdup(buf);
		snprintf(buf, sizeof buf, "w.%d", s);
		wnames[mk + s] = mb_strdup(buf);
	}
	static const char *const rgb[] = { "R", "G", "B" };
	struct mb_image_writer *wmap = mk ? open_map(o->dir, "weights.exr", (int)width,
		(int)height, 2 * mk, (const char *const *)wnames) : NULL;
	struct mb_image_writer *dmap = open_map(o->dir, "diffuse.exr", (int)width, (int)height, 3, rgb);
	struct mb_image_writer *smap = open_map(o->dir, "specular.exr", (int)width, (int)height, 3, rgb);
	float *wrow = mb_mallocarray((size_t)width * (2 * mk + 1), sizeof(float));
	float *drow = mb_mallocarray((size_t)width * 3, sizeof(float));
	float *srow = mb_mallocarray((size_t)width * 3, sizeof(float));
	struct mb_image_writer *nmap = NULL, *tmap = NULL;
	float *nrow = NULL, *trow = NULL, *fslots = NULL;
	if (m.match_frame) {
		nmap = open_map(o->dir, "normal.exr", (int)width, (int)height, 3, rgb);
		tmap = open_map(o->dir, "tangent.exr", (int)width, (int)height, 3, rgb);
		nrow = mb_mallocarray((size_t)width * 3, sizeof(float));
		trow = mb_mallocarray((size_t)width * 3, sizeof(float));
		fslots = mb_mallocarray(9 * (size_t)k + 1, sizeof(float));
	}

	struct mbs_writer *out = mbs_create(svbrdf_path, &m.out);
	unsigned char *orec = mb_calloc(1, m.out.record_size);
	int64_t *nbr64 = mb_mallocarray((size_t)k + 1, sizeof(int64_t));
	int *nbr = mb_mallocarray((size_t)k + 1, sizeof(int));
	int64_t *rep64 = mb_mallocarray((size_t)k + 1, sizeof(int64_t));
	float *w = mb_mallocarray((size_t)k + 1, sizeof(float));
	struct mb_progress *pr = mb_progress_new("texels", (int64_t)width * height);
	for (long y = 0; y < height; y++) {
		for (long x = 0; x < width; x++) {
			const unsigned char *rec = mbs_read(r);
			if (!rec)
				mb_die("%s: stream ends after %lld of %ld texels", r->name,
					(long long)r->index, width * height);
			mbs_get_i64(m.nbr, rec, nbr64);
			mbs_get_f32(m.w, rec, w);
			for (int s = 0; s < k; s++)
				nbr[s] = nbr64[s] < -2 ? -2 : nbr64[s] > (int64_t)1 << 30 ? 1 << 30 : (int)nbr64[s];
			const char *msg = mb_weights_check(k, nbr, w, m.nmatch, free_sum);
			if (msg)
				mbs_die_record(r, "%s (nbr against %s's %zu records)", msg, o->match, m.nmatch);
			double rho[3] = {0}, cs[3] = {0};
			float *wp = wrow + (size_t)x * 2 * mk;
			for (int s = 0; s < k; s++) {
				int rep = nbr[s] >= 0 ? m.match_rep[nbr[s]] : -1;
				rep64[s] = rep;
				if (rep >= 0)
					for (int c = 0; c < 3; c++) {
						rho[c] += (double)w[s] * m.rep_rho[3 * rep + c];
						cs[c] += (double)w[s] * m.rep_cs[3 * rep + c];
					}
				if (s < mk) {
					wp[s] = (float)rep;
					wp[mk + s] = w[s];
				}
			}
			float rhof[3], csf[3];
			for (int c = 0; c < 3; c++) {
				rhof[c] = (float)rho[c];
				csf[c] = (float)cs[c];
			}
			memcpy(drow + 3 * x, rhof, sizeof rhof);
			memcpy(srow + 3 * x, csf, sizeof csf);
			for (int i = 0; i < m.npass; i++) {
				const struct mbs_field *fi = &r->hdr.fields[m.pass_in[i]];
				memcpy(orec + m.out.fields[m.pass_out[i]].offset, rec + fi->offset, fi->size);
			}
			if (m.match_frame) {
				static const float id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
				for (int s = 0; s < k; s++)
					memcpy(fslots + 9 * s, nbr[s] >= 0 ? m.match_frame + 9 * (size_t)nbr[s] : id,
						sizeof id);
				texel_frame(k, nbr, w, m.match_frame, nrow + 3 * x, trow + 3 * x);
				mbs_put_f32(m.o_frame, orec, fslots);
				mbs_put_f32(m.o_normal, orec, nrow + 3 * x);
				mbs_put_f32(m.o_tangent, orec, trow + 3 * x);
			}
			mbs_put_i64(m.o_rep, orec, rep64);
			mbs_put_f32(m.o_rho, orec, rhof);
			mbs_put_f32(m.o_cs, orec, csf);
			mbs_write(out, orec);
		}
		if (wmap)
			mb_image_writer_rows(wmap, wrow, 1);
		mb_image_writer_rows(dmap, drow, 1);
		mb_image_writer_rows(smap, srow, 1);
		if (nmap) {
			mb_image_writer_rows(nmap, nrow, 1);
			mb_image_writer_rows(tmap, trow, 1);
		}
		mb_progress_step(pr, width);
	}
	mb_progress_end(pr);
	if (mbs_read(r))
		mb_die("%s: more records than WIDTH x HEIGHT = %ld", r->name, width * height);
	/* the table last: a failed run leaves no complete-looking directory */
	copy_reps(reps, reps_path);
	mbs_finish(out);
	if (wmap)
		mb_image_writer_close(wmap);
	mb_image_writer_close(dmap);
	mb_image_writer_close(smap);
	if (nmap) {
		mb_image_writer_close(nmap);
		mb_image_writer_close(tmap);
	}
	free(nrow); free(trow); free(fslots); free(m.match_frame);

	for (int s = 0; s < 2 * mk; s++)
		free(wnames[s]);
	free(wnames);
	free(wrow); free(drow); free(srow);
	free(orec); free(nbr64); free(nbr); free(rep64); free(w);
	free(svbrdf_path); free(reps_path);
	free(m.match_rep); free(m.rep_rho); free(m.rep_cs);
	free(m.pass_in); free(m.pass_out);
	mbs_header_free(&m.out);
	mbs_close(r);
	mbs_free_table(reps);
	mbs_free_table(match);
}

int main(int argc, char **argv)
{
	struct options o = {0};
	int c;
	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "o:")) != -1) {
		switch (c) {
		case 'o': o.dir = optarg; break;
		default: mb_usage();
		}
	}
	if (!o.dir)
		mb_usage_error("-o dir is required");
	if (argc - optind != 2)
		mb_usage_error("expected reps.mbs and match.mbs");
	o.reps = argv[optind];
	o.match = argv[optind + 1];
	run(&o);
	mb_close_stdout();
	return 0;
}
