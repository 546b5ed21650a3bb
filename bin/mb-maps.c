/* mb-maps - turn per-texel neighbour weights into the SVBRDF as a user keeps
 * it: a spatial stream of representative indices and weights, the
 * representative table beside it, and EXR maps (paper eq. 5). */
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mb.h"
#include "boot/mb-svbrdf.h"

static const char usage[] = "mb-maps [-j threads] -o dir reps.mbs match.mbs < weights.mbs";

/* weights.exr holds rep.s and w.s for this many slots at most */
#define MAX_MAP_SLOTS (MB_IMAGE_MAX_CHANNELS / 2)

struct options {
	const char *dir;
	const char *reps, *match;
	int threads; /* -j */
};

/* A match record as mb-maps needs it.  Rep and frame side by side: a texel
 * looks up k records scattered over the table, one cache miss each. */
struct ref {
	int32_t rep;
	float frame[9]; /* identity when match.mbs has none */
};

/* What one texel becomes, and the tables that resolve it. */
struct maps {
	size_t nreps, nmatch;
	struct ref *ref;         /* per match record */
	int framed;              /* match.mbs has frames (references) */
	float *rep_rho, *rep_cs; /* 3 per representative */
	int k;
	const struct mbs_field *nbr, *w;
	/* output */
	struct mbs_header out;
	const struct mbs_field *o_rep, *o_rho, *o_cs, *o_frame, *o_normal, *o_tangent;
	int *pass_in, *pass_out; /* field indices copied as they are */
	int npass;
};

/* mkdir -p */
static void
make_dir(const char *dir)
{
	char *p = mb_strdup(dir);
	struct stat st;
	for (char *s = p + 1;; s++) {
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

static const float identity[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };

/* A frame as stored (f32, row-major): a rotation within f32 rounding. */
static int
bad_frame(const float *R)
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

/*
 * Reading many records at a time (mbs_read_chunk).  One fread of several
 * megabytes goes straight from the kernel into buf (glibc bypasses the
 * stream buffer for a request larger than it), so each byte is copied once,
 * not twice, and the per-record call overhead is gone: the 2.1 GB of a
 * paper-scale match.mbs cost a third of the CPU time of record-at-a-time
 * reading.
 */
#define BULK_BYTES (4 << 20)

/* Only rep (and frame) of each matching vector is needed: the table is read
 * as a stream, a chunk at a time, and the vectors dropped, so 864k
 * references cost 40 bytes each.  The arrays are sized by the records
 * actually present (mbs_count_present), never by a COUNT alone. */
static void
load_tables(struct maps *m, const struct mbs_table *reps, struct mbs_table *match)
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
				mb_die("%s: record %zu: rho_d or c_s not finite", reps->name,
					i + 1);
	}
	struct mbs_reader *rd = mbs_open(match->name);
	const struct mbs_header *mh = mbs_reader_header(rd);
	const char *mname = mbs_reader_name(rd);
	const struct mbs_field *rf = mbs_need_field(mh, "rep", 1, mname);
	const struct mbs_field *ff = mbs_find_field(mh, "frame") >= 0
		? mbs_need_field(mh, "frame", 9, mname)
		: NULL;
	int64_t present = mbs_count_present(rd);
	size_t cap = present > 0 ? (size_t)present : 0, rs = mh->record_size, n;
	size_t chunk = BULK_BYTES / rs;
	if (chunk < 1)
		chunk = 1;
	unsigned char *buf = mb_mallocarray(chunk, rs);
	m->ref = cap ? mb_bigarray(cap, sizeof *m->ref) : NULL;
	m->framed = ff != NULL;
	m->nmatch = 0;
	while ((n = mbs_read_chunk(rd, buf, chunk))) {
		int64_t first = mbs_reader_index(rd) - (int64_t)n;
		if (m->nmatch + n > cap) {
			cap = cap * 2 > m->nmatch + n ? cap * 2 : m->nmatch + n + 1024;
			m->ref = mb_reallocarray(m->ref, cap, sizeof *m->ref);
		}
		for (size_t j = 0; j < n; j++) {
			const unsigned char *rec = buf + j * rs;
			size_t i = m->nmatch++;
			int64_t r;
			mbs_get_i64(rf, rec, &r);
			if (r < 0 || (uint64_t)r >= m->nreps)
				mb_die("%s: record %zu: rep %lld is not a record of %s (%zu)",
					mname, i + 1, (long long)r, reps->name, m->nreps);
			m->ref[i].rep = (int32_t)r;
			if (ff) {
				mbs_get_f32(ff, rec, m->ref[i].frame);
				if (mbs_nonfinite(ff, rec) || bad_frame(m->ref[i].frame))
					mbs_die_record_at(rd, first + (int64_t)j + 1,
						"frame is not a rotation");
			} else {
				memcpy(m->ref[i].frame, identity, sizeof identity);
			}
		}
	}
	free(buf);
	if (!m->nmatch)
		mb_die("%s: no matching vectors", mname);
	/* the header is all the rest needs (it is nested in the output) */
	mbs_header_free(&match->hdr);
	mbs_header_copy(&match->hdr, mh);
	mbs_close(rd);
}

/* The svbrdf.mbs layout: the input's fields minus the key vectors (and any
 * field we rewrite), then rep, rho_d, c_s. */
static void
output_header(struct maps *m, const struct mbs_header *in, const char *src, const struct options *o,
	const struct mbs_table *reps, const struct mbs_table *match)
{
	static const char *const dropped[] = { "key", "ukey", "rep", "rho_d", "c_s", "frame",
		"normal", "tangent" };
	m->k = mb_slot_fields(in, "nbr", "neighbours", src, &m->nbr, &m->w);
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
	/* field pointers only once every field is added: adding may move them */
	int fr = mbs_add_field(&m->out, "rep", MBS_I32, (size_t)m->k);
	int fd = mbs_add_field(&m->out, "rho_d", MBS_F32, 3);
	int fc = mbs_add_field(&m->out, "c_s", MBS_F32, 3);
	int ff = -1, fn = -1, ft = -1;
	if (m->framed) {
		ff = mbs_add_field(&m->out, "frame", MBS_F32, 9 * (size_t)m->k);
		fn = mbs_add_field(&m->out, "normal", MBS_F32, 3);
		ft = mbs_add_field(&m->out, "tangent", MBS_F32, 3);
		m->o_frame = &m->out.fields[ff];
		m->o_normal = &m->out.fields[fn];
		m->o_tangent = &m->out.fields[ft];
	}
	m->o_rep = &m->out.fields[fr];
	m->o_rho = &m->out.fields[fd];
	m->o_cs = &m->out.fields[fc];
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
static void
texel_frame(int k, const int *slot, const float *w, const float *frames, float nout[3],
	float tout[3]) /* frames: 9 per slot */
{
	double n[3] = { 0 }, t[3] = { 0 }, ref[3] = { 1, 0, 0 }, refn[3] = { 0, 0, 1 },
	       best = -HUGE_VAL;
	for (int s = 0; s < k; s++)
		if (slot[s] >= 0 && w[s] > best) {
			const float *R = frames + 9 * (size_t)s;
			best = w[s];
			for (int e = 0; e < 3; e++) {
				ref[e] = R[3 * e];
				refn[e] = R[3 * e + 2];
			}
		}
	for (int s = 0; s < k; s++) {
		if (slot[s] < 0)
			continue;
		const float *R = frames + 9 * (size_t)s;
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
		if (!(len > 1e-6)) /* the tangent was the normal: any perpendicular */
			t[0] = n[2], t[1] = 0, t[2] = -n[0], len = sqrt(n[0] * n[0] + n[2] * n[2]);
	}
	for (int e = 0; e < 3; e++) {
		nout[e] = (float)n[e];
		tout[e] = (float)(t[e] / len);
	}
}

/* The copy of the table: its own header, our command line as history. */
static void
copy_reps(const struct mbs_table *reps, const char *path)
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

static struct mb_image_writer *
open_map(const char *dir, const char *name, int width, int height, int channels,
	const char *const *names, const char *history)
{
	char *path = mb_path_join(dir, name);
	struct mb_image_opts io = { 0 };
	io.bits = 32;
	io.history = history;
	struct mb_image_writer *w = mb_image_writer_open(
		path, MB_IMG_EXR, width, height, channels, names, &io);
	free(path);
	return w;
}

/* The outputs written row by row: the EXR maps, in the order they are
 * opened and closed, and svbrdf.mbs. */
enum {
	MAP_WEIGHTS,
	MAP_DIFFUSE,
	MAP_SPECULAR,
	MAP_NORMAL,
	MAP_TANGENT,
	NMAPS,
	OUT_SVBRDF = NMAPS,
	NOUT
};

#define MAX_THREADS 16
#define RING_ROWS 4 /* rows the reading thread may run ahead of a writer */

/*
 * The outputs written on threads.  ZIP-compressing the EXR maps is most of
 * what mb-maps costs (weights.exr alone, 2k floats a texel, about half),
 * and a file can only be written in row order, so each output is written
 * whole by one thread: its bytes are those of a single-threaded run,
 * whatever -j is.  The reading thread (thread 0) reads and computes into a
 * ring of RING_ROWS rows, and writes the outputs given to it; the other
 * threads follow it row by row with theirs.
 */
struct output {
	struct mb_image_writer *w; /* a map, or NULL: not written (no frames; k = 0) */
	struct mbs_writer *mbs;    /* svbrdf.mbs */
	size_t row_bytes;          /* one row of it */
	double cost;               /* per texel, for start_writers */
	int thread;
};

struct writers {
	struct output out[NOUT];
	void *row[RING_ROWS][NOUT];
	long width;
	int nslots, nthreads;
	long height;
	pthread_mutex_t lock;
	pthread_cond_t changed;
	long produced;              /* rows complete in the ring */
	long consumed[MAX_THREADS]; /* rows thread t has written */
	struct writer_arg {
		struct writers *wr;
		int t;
	} arg[MAX_THREADS];
	pthread_t tid[MAX_THREADS];
};

static void
write_rows_of(struct writers *wr, int t, long y)
{
	for (int i = 0; i < NOUT; i++) {
		struct output *o = &wr->out[i];
		const void *row = wr->row[y % wr->nslots][i];
		if (o->thread != t)
			continue;
		if (o->w)
			mb_image_writer_rows(o->w, row, 1);
		if (o->mbs) {
			size_t rs = o->row_bytes / (size_t)wr->width;
			for (long x = 0; x < wr->width; x++)
				mbs_write(o->mbs, (const unsigned char *)row + (size_t)x * rs);
		}
	}
}

static void *
map_writer(void *p)
{
	struct writer_arg *a = p;
	struct writers *wr = a->wr;
	for (long y = 0; y < wr->height; y++) {
		pthread_mutex_lock(&wr->lock);
		while (wr->produced <= y)
			pthread_cond_wait(&wr->changed, &wr->lock);
		pthread_mutex_unlock(&wr->lock);
		write_rows_of(wr, a->t, y);
		pthread_mutex_lock(&wr->lock);
		wr->consumed[a->t] = y + 1;
		pthread_cond_broadcast(&wr->changed);
		pthread_mutex_unlock(&wr->lock);
	}
	return NULL;
}

/*
 * Outputs to threads, costliest first, each to the least loaded thread; the
 * reading thread starts with read_cost, its own work.  Threads left without
 * an output are not started.
 */
static void
start_writers(struct writers *wr, int threads, double read_cost)
{
	double load[MAX_THREADS] = { read_cost };
	int used[MAX_THREADS] = { 1 }, order[NOUT], n = 0;
	if (threads > MAX_THREADS)
		threads = MAX_THREADS;
	for (int i = 0; i < NOUT; i++)
		if (wr->out[i].row_bytes)
			order[n++] = i;
	for (int a = 1; a < n; a++) /* stable: by cost, decreasing */
		for (int b = a; b > 0 && wr->out[order[b]].cost > wr->out[order[b - 1]].cost; b--) {
			int t = order[b];
			order[b] = order[b - 1];
			order[b - 1] = t;
		}
	for (int a = 0; a < n; a++) {
		int best = 0;
		for (int t = 1; t < threads; t++)
			if (load[t] < load[best])
				best = t;
		wr->out[order[a]].thread = best;
		load[best] += wr->out[order[a]].cost;
		used[best] = 1;
	}
	/* renumber the threads in use 0, 1, ...; outputs not written: -1 */
	int id[MAX_THREADS];
	wr->nthreads = 0;
	for (int t = 0; t < threads; t++)
		id[t] = used[t] ? wr->nthreads++ : -1;
	for (int i = 0; i < NOUT; i++)
		wr->out[i].thread = wr->out[i].row_bytes ? id[wr->out[i].thread] : -1;
	wr->nslots = wr->nthreads > 1 ? RING_ROWS : 1;
	for (int s = 0; s < wr->nslots; s++)
		for (int i = 0; i < NOUT; i++)
			wr->row[s][i] = wr->out[i].row_bytes ? mb_malloc(wr->out[i].row_bytes)
							     : NULL;
	pthread_mutex_init(&wr->lock, NULL);
	pthread_cond_init(&wr->changed, NULL);
	for (int t = 1; t < wr->nthreads; t++) {
		wr->arg[t] = (struct writer_arg){ wr, t };
		if (pthread_create(&wr->tid[t], NULL, map_writer, &wr->arg[t]) != 0)
			mb_die("cannot start a thread");
	}
}

/* The ring slot for row y, once every thread has written row y - nslots. */
static void *const *
row_slot(struct writers *wr, long y)
{
	if (wr->nthreads > 1 && y >= wr->nslots) {
		pthread_mutex_lock(&wr->lock);
		for (;;) {
			long done = y;
			for (int t = 1; t < wr->nthreads; t++)
				if (wr->consumed[t] < done)
					done = wr->consumed[t];
			if (done > y - wr->nslots)
				break;
			pthread_cond_wait(&wr->changed, &wr->lock);
		}
		pthread_mutex_unlock(&wr->lock);
	}
	return wr->row[y % wr->nslots];
}

static void
row_done(struct writers *wr, long y)
{
	write_rows_of(wr, 0, y);
	if (wr->nthreads > 1) {
		pthread_mutex_lock(&wr->lock);
		wr->produced = y + 1;
		pthread_cond_broadcast(&wr->changed);
		pthread_mutex_unlock(&wr->lock);
	}
}

static void
stop_writers(struct writers *wr)
{
	for (int t = 1; t < wr->nthreads; t++)
		pthread_join(wr->tid[t], NULL);
	pthread_mutex_destroy(&wr->lock);
	pthread_cond_destroy(&wr->changed);
	for (int s = 0; s < wr->nslots; s++)
		for (int i = 0; i < NOUT; i++)
			free(wr->row[s][i]);
}

/* Per-texel scratch of the reading thread. */
struct texel_scratch {
	int64_t *nbr64, *rep64;
	int *nbr;
	float *w, *fslots;
};

/*
 * The match records a texel will look up, fetched into the cache a few
 * texels ahead: neighbouring texels share few of them (864k references
 * are a 35 MB table), and the lookups, one cache miss each, were the
 * larger part of the per-texel computing.  Only a hint: the indices are
 * taken raw (i32 on a little-endian host) and checked before use.
 */
#define PREFETCH_AHEAD 4

#if defined(__GNUC__) && defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
/* always_inline: GCC otherwise finds the call free of effects and drops it */
static inline __attribute__((always_inline)) void
prefetch_refs(const struct maps *m, const unsigned char *rec)
{
	if (m->nbr->type != MBS_I32)
		return;
	for (int s = 0; s < m->k; s++) {
		int32_t i;
		memcpy(&i, rec + m->nbr->offset + 4 * (size_t)s, 4);
		if (i >= 0 && (size_t)i < m->nmatch)
			__builtin_prefetch(&m->ref[i]);
	}
}
#else
static void
prefetch_refs(const struct maps *m, const unsigned char *rec)
{
	(void)m, (void)rec;
}
#endif

/* One texel: its svbrdf.mbs record and pixels, at x in the rows. */
static void
texel(const struct maps *m, const struct mbs_reader *r, int64_t index, const char *match_name,
	int free_sum, const unsigned char *rec, struct texel_scratch *sc, void *const *rows, long x)
{
	float *const *row = (float *const *)rows;
	unsigned char *orec = (unsigned char *)rows[OUT_SVBRDF] + (size_t)x * m->out.record_size;
	int k = m->k, mk = k < MAX_MAP_SLOTS ? k : MAX_MAP_SLOTS;
	mbs_get_i64(m->nbr, rec, sc->nbr64);
	mbs_get_f32(m->w, rec, sc->w);
	for (int s = 0; s < k; s++)
		sc->nbr[s] = sc->nbr64[s] < -2            ? -2
			: sc->nbr64[s] > (int64_t)1 << 30 ? 1 << 30
							  : (int)sc->nbr64[s];
	const char *msg = mb_weights_check(k, sc->nbr, sc->w, m->nmatch, free_sum);
	if (msg)
		mbs_die_record_at(
			r, index, "%s (nbr against %s's %zu records)", msg, match_name, m->nmatch);
	double rho[3] = { 0 }, cs[3] = { 0 };
	float *wp = row[MAP_WEIGHTS] ? row[MAP_WEIGHTS] + (size_t)x * 2 * mk : NULL;
	for (int s = 0; s < k; s++) {
		int rep = sc->nbr[s] >= 0 ? m->ref[sc->nbr[s]].rep : -1;
		sc->rep64[s] = rep;
		if (rep >= 0)
			for (int c = 0; c < 3; c++) {
				rho[c] += (double)sc->w[s] * m->rep_rho[3 * rep + c];
				cs[c] += (double)sc->w[s] * m->rep_cs[3 * rep + c];
			}
		if (s < mk) {
			wp[s] = (float)rep;
			wp[mk + s] = sc->w[s];
		}
	}
	float *rhof = row[MAP_DIFFUSE] + 3 * x, *csf = row[MAP_SPECULAR] + 3 * x;
	for (int c = 0; c < 3; c++) {
		rhof[c] = (float)rho[c];
		csf[c] = (float)cs[c];
	}
	for (int i = 0; i < m->npass; i++) {
		const struct mbs_field *fi = &mbs_reader_header(r)->fields[m->pass_in[i]];
		memcpy(orec + m->out.fields[m->pass_out[i]].offset, rec + fi->offset, fi->size);
	}
	if (m->framed) {
		float *n = row[MAP_NORMAL] + 3 * x, *t = row[MAP_TANGENT] + 3 * x;
		for (int s = 0; s < k; s++)
			memcpy(sc->fslots + 9 * s,
				sc->nbr[s] >= 0 ? m->ref[sc->nbr[s]].frame : identity,
				sizeof identity);
		texel_frame(k, sc->nbr, sc->w, sc->fslots, n, t);
		mbs_put_f32(m->o_frame, orec, sc->fslots);
		mbs_put_f32(m->o_normal, orec, n);
		mbs_put_f32(m->o_tangent, orec, t);
	}
	mbs_put_i64(m->o_rep, orec, sc->rep64);
	mbs_put_f32(m->o_rho, orec, rhof);
	mbs_put_f32(m->o_cs, orec, csf);
}

/*
 * Costs per texel for start_writers, in ZIP-compressing one float channel
 * of weights.exr (measured per thread at 250k and 1M texels, k = 10: that
 * unit is 60 to 100 ns; the normal and tangent maps compress more slowly, a
 * byte of svbrdf.mbs written takes a 70th of it, reading and computing a
 * texel about 2 + k of it).  Only the balance between threads depends on
 * them, never the output.
 */
#define COST_READ(k) (2.0 + (k))
#define COST_MAP(channels, framed) ((framed) ? 1.7 * (channels) : (double)(channels))
#define COST_MBS(record_bytes) ((double)(record_bytes) / 70.0)

static void
run(const struct options *o)
{
	struct maps m = { 0 };
	struct mbs_table *reps = mbs_load_table(o->reps);
	/* match.mbs: its header and rep/frame fields only (load_tables) */
	struct mbs_table *match = mb_calloc(1, sizeof *match);
	match->name = mb_strdup(o->match);
	mbs_header_init(&match->hdr);
	load_tables(&m, reps, match);
	struct mbs_reader *r = mbs_open("-");
	const struct mbs_header *in = mbs_reader_header(r);
	const char *name = mbs_reader_name(r);
	output_header(&m, in, name, o, reps, match);
	long width = in->width, height = in->height;
	int free_sum = mb_weights_free_sum(in);
	if (in->count >= 0 && in->count != (int64_t)width * height)
		mb_die("%s: COUNT=%lld but WIDTH x HEIGHT = %ld", name, (long long)in->count,
			width * height);
	m.out.count = (int64_t)width * height;
	if (width > MB_IMAGE_MAX_DIM || height > MB_IMAGE_MAX_DIM)
		mb_die("%s: %ldx%ld texels is larger than an image may be", name, width, height);

	make_dir(o->dir);
	char *svbrdf_path = mb_path_join(o->dir, "svbrdf.mbs"),
	     *reps_path = mb_path_join(o->dir, "reps.mbs");
	int k = m.k, mk = k < MAX_MAP_SLOTS ? k : MAX_MAP_SLOTS;
	if (mk < k)
		mb_warn("weights.exr holds the first %d of %d slots a texel (svbrdf.mbs has all)",
			mk, k);
	char **wnames = mb_calloc((size_t)(2 * mk + 1), sizeof(char *));
	for (int s = 0; s < mk; s++) {
		char buf[32];
		snprintf(buf, sizeof buf, "rep.%d", s);
		wnames[s] = mb_strdup(buf);
		snprintf(buf, sizeof buf, "w.%d", s);
		wnames[mk + s] = mb_strdup(buf);
	}
	static const char *const rgb[] = { "R", "G", "B" };
	static const char *const map_name[NMAPS] = { "weights.exr", "diffuse.exr", "specular.exr",
		"normal.exr", "tangent.exr" };
	struct writers wr = { .height = height, .width = width };
	char *history = mbs_history_text(&m.out, MB_IMAGE_HISTORY_MAX);
	for (int i = 0; i < NMAPS; i++) {
		int ch = i == MAP_WEIGHTS ? 2 * mk : 3;
		if (ch == 0 || (i >= MAP_NORMAL && !m.framed))
			continue;
		wr.out[i].row_bytes = (size_t)width * (size_t)ch * sizeof(float);
		wr.out[i].cost = COST_MAP(ch, i >= MAP_NORMAL);
		wr.out[i].w = open_map(o->dir, map_name[i], (int)width, (int)height, ch,
			i == MAP_WEIGHTS ? (const char *const *)wnames : rgb, history);
	}
	free(history);
	struct mbs_writer *out = mbs_create(svbrdf_path, &m.out);
	wr.out[OUT_SVBRDF].mbs = out;
	wr.out[OUT_SVBRDF].row_bytes = (size_t)width * m.out.record_size;
	wr.out[OUT_SVBRDF].cost = COST_MBS(m.out.record_size);
	start_writers(&wr, o->threads, COST_READ(k));
	/* fields written by no one stay zero (the record buffers are reused) */
	for (int s = 0; s < wr.nslots; s++)
		memset(wr.row[s][OUT_SVBRDF], 0, wr.out[OUT_SVBRDF].row_bytes);
	struct texel_scratch sc = {
		.nbr64 = mb_mallocarray((size_t)k + 1, sizeof(int64_t)),
		.nbr = mb_mallocarray((size_t)k + 1, sizeof(int)),
		.rep64 = mb_mallocarray((size_t)k + 1, sizeof(int64_t)),
		.w = mb_mallocarray((size_t)k + 1, sizeof(float)),
		.fslots = m.framed ? mb_mallocarray(9 * (size_t)k + 1, sizeof(float)) : NULL,
	};
	size_t rs = in->record_size, chunk = BULK_BYTES / rs;
	if (chunk < 1)
		chunk = 1;
	unsigned char *buf = mb_mallocarray(chunk, rs);
	int64_t total = (int64_t)width * height, done = 0;
	void *const *row = NULL;
	struct mb_progress *pr = mb_progress_new("texels", total);
	while (done < total) {
		size_t want = (uint64_t)(total - done) < chunk ? (size_t)(total - done) : chunk;
		size_t n = mbs_read_chunk(r, buf, want);
		if (!n)
			mb_die("%s: stream ends after %lld of %ld texels", name,
				(long long)mbs_reader_index(r), width * height);
		int64_t first = mbs_reader_index(r) - (int64_t)n;
		for (size_t j = 0; j < n; j++, done++) {
			long y = (long)(done / width), x = (long)(done % width);
			if (j + PREFETCH_AHEAD < n)
				prefetch_refs(&m, buf + (j + PREFETCH_AHEAD) * rs);
			if (x == 0)
				row = row_slot(&wr, y);
			texel(&m, r, first + (int64_t)j + 1, o->match, free_sum, buf + j * rs, &sc,
				row, x);
			if (x == width - 1) {
				row_done(&wr, y);
				mb_progress_step(pr, width);
			}
		}
	}
	mb_progress_end(pr);
	free(buf);
	if (mbs_read(r))
		mb_die("%s: more records than WIDTH x HEIGHT = %ld", name, width * height);
	stop_writers(&wr);
	/* the table last: a failed run leaves no complete-looking directory */
	copy_reps(reps, reps_path);
	mbs_finish(out);
	for (int i = 0; i < NMAPS; i++)
		if (wr.out[i].w)
			mb_image_writer_close(wr.out[i].w);

	for (int s = 0; s < 2 * mk; s++)
		free(wnames[s]);
	free(wnames);
	free(sc.nbr64);
	free(sc.nbr);
	free(sc.rep64);
	free(sc.w);
	free(sc.fslots);
	free(svbrdf_path);
	free(reps_path);
	free(m.ref);
	free(m.rep_rho);
	free(m.rep_cs);
	free(m.pass_in);
	free(m.pass_out);
	mbs_header_free(&m.out);
	mbs_close(r);
	mbs_free_table(reps);
	mbs_free_table(match);
}

int
main(int argc, char **argv)
{
	struct options o = { .threads = 2 };
	int c;
	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "o:j:")) != -1) {
		switch (c) {
		case 'o': o.dir = optarg; break;
		case 'j': o.threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	}
	if (!o.dir)
		mb_usage_error("-o dir is required");
	char **files = mb_operands(argc, argv, 2, 2, "expected reps.mbs and match.mbs", NULL);
	o.reps = files[0];
	o.match = files[1];
	run(&o);
	mb_close_stdout();
	return 0;
}
