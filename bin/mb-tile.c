/* mb-tile - cut a spatial stream into row bands, and join the bands, after
 * each went through the same tools, into the stream the whole would have
 * given: byte for byte, header included.  This is what lets mb.mk(7) run
 * the texels of a material as independent tiles (TILES, RUN). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"

static const char usage[] = "mb-tile -b i/n [file]\n       mb-tile -j band ...";

/* records copied at a time */
#define CHUNK 256

struct options {
	long band, bands; /* -b i/n; bands 0: -j */
	char **files;
	int nfiles;
};

static void
parse_band(const char *s, struct options *o)
{
	const char *slash = strchr(s, '/');
	if (!slash)
		mb_usage_error("-b: expected i/n, got '%s'", s);
	char *first = mb_strdup(s);
	first[slash - s] = '\0';
	o->bands = (long)mb_opt_int(slash + 1, 1, MBS_MAX_DIM, "-b n");
	o->band = (long)mb_opt_int(first, 0, o->bands - 1, "-b i");
	free(first);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	*o = (struct options){ 0, 0, NULL, 0 };
	int c, join = 0;
	while ((c = getopt(argc, argv, "b:j")) != -1) {
		switch (c) {
		case 'b': parse_band(optarg, o); break;
		case 'j': join = 1; break;
		default: mb_usage();
		}
	}
	if (join == !!o->bands)
		mb_usage_error(join ? "-b and -j exclude each other" : "one of -b and -j is needed");
	if (join)
		o->files = mb_operands(argc, argv, 1, -1, "no band to join", &o->nfiles);
	else {
		static char *one[1];
		one[0] = (char *)mb_operand(argc, argv, "-", "one stream at most");
		o->files = one;
		o->nfiles = 1;
	}
}

/* The rows of band i of n: the first (i x height) / n rounded down up to
 * the first of band i + 1, so that the bands cover the rows exactly. */
static long
band_row(long i, long n, long height)
{
	return (long)((long long)i * height / n);
}

/* Band mode: the input's header with HEIGHT, COUNT and BAND=from:to/height,
 * then its records of those rows.  No history line: the band is the whole's
 * header cut, and BAND (which mb-tile -j removes) says so. */
static void
cut_band(const struct options *o)
{
	const char *path = o->files[0];
	int is_stdin = !strcmp(path, "-");
	const char *name = is_stdin ? "stdin" : path;
	FILE *fp = is_stdin ? stdin : fopen(path, "rb");
	if (!fp)
		mb_die("%s:", name);
	struct mbs_header h;
	char err[256];
	int rc = mbs_parse_header(fp, &h, err, sizeof err);
	if (rc)
		mb_die("%s: %s", name, rc > 0 ? "empty input" : err);
	if (h.width <= 0)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT to cut in rows)", name);
	if (mbs_get(&h, "BAND"))
		mb_die("%s: already a band (BAND=%s)", name, mbs_get(&h, "BAND"));
	if (o->bands > h.height)
		mb_die("%s: %ld bands of %ld rows", name, o->bands, h.height);
	long from = band_row(o->band, o->bands, h.height);
	long to = band_row(o->band + 1, o->bands, h.height);
	size_t size = h.record_size, per_row = (size_t)h.width;
	long height = h.height;
	h.height = to - from;
	h.count = (int64_t)h.width * h.height;
	mbs_set(&h, "BAND", "%ld:%ld/%ld", from, to, height);
	if (mbs_write_header(stdout, &h))
		mb_die("stdout:");

	/* the rows before the band: skipped by a seek in a file, read in a pipe */
	off_t skip = (off_t)from * (off_t)(per_row * size);
	unsigned char *buf = mb_mallocarray(CHUNK, size);
	if (skip && fseeko(fp, skip, SEEK_CUR)) {
		for (off_t left = skip; left > 0;) {
			size_t want = left < (off_t)(CHUNK * size) ? (size_t)left : CHUNK * size;
			if (fread(buf, 1, want, fp) != want)
				mb_die("%s: %s before row %ld", name,
					ferror(fp) ? strerror(errno) : "end of input", from);
			left -= (off_t)want;
		}
	}
	int64_t n = h.count, done = 0;
	while (done < n) {
		size_t want = n - done < CHUNK ? (size_t)(n - done) : CHUNK;
		size_t got = fread(buf, size, want, fp);
		if (got != want)
			mb_die("%s: record %lld of %lld truncated", name,
				(long long)((int64_t)from * h.width + done + (int64_t)got + 1),
				(long long)((int64_t)height * h.width));
		if (fwrite(buf, size, got, stdout) != got)
			mb_die("stdout:");
		done += (int64_t)got;
	}
	free(buf);
	if (!is_stdin)
		fclose(fp);
	mbs_header_free(&h);
}

/* BAND=from:to/height of a band, which must start at row `next`. */
static void
band_rows(const struct mbs_header *h, const char *name, long next, long *to, long *height)
{
	const char *v = mbs_get(h, "BAND");
	long from;
	char tail;
	if (!v)
		mb_die("%s: not a band (no BAND key; mb-tile -b makes them)", name);
	if (sscanf(v, "%ld:%ld/%ld%c", &from, to, height, &tail) != 3 || from < 0 ||
		*to <= from || *height < *to)
		mb_die("%s: bad BAND=%s", name, v);
	if (from != next)
		mb_die("%s: band of rows %ld:%ld, expected one from row %ld", name, from, *to, next);
}

/* The header of a band with its band taken away, to compare with another. */
static int
same_but_rows(const struct mbs_header *a, const struct mbs_header *b)
{
	if (a->nlines != b->nlines || a->nfields != b->nfields || a->width != b->width)
		return 0;
	for (size_t i = 0; i < a->nlines; i++)
		if (strncmp(a->lines[i], "BAND=", 5) && strcmp(a->lines[i], b->lines[i]))
			return 0;
	for (size_t f = 0; f < a->nfields; f++)
		if (strcmp(a->fields[f].name, b->fields[f].name) ||
			a->fields[f].type != b->fields[f].type ||
			a->fields[f].count != b->fields[f].count)
			return 0;
	return 1;
}

/* Join mode: every band's header must be the first's but for its rows, and
 * the bands must follow one another from row 0 to the last; the output is
 * the first's header without BAND, of all the rows, then every record. */
static void
join_bands(const struct options *o)
{
	struct mbs_reader **r = mb_mallocarray((size_t)o->nfiles, sizeof *r);
	long next = 0, height = 0;
	for (int i = 0; i < o->nfiles; i++) {
		r[i] = mbs_open(o->files[i]);
		const struct mbs_header *h = mbs_reader_header(r[i]);
		const char *name = mbs_reader_name(r[i]);
		long to, total;
		if (h->width <= 0)
			mb_die("%s: not a spatial stream", name);
		band_rows(h, name, next, &to, &total);
		if (to - next != h->height)
			mb_die("%s: BAND=%s but HEIGHT=%ld", name, mbs_get(h, "BAND"), h->height);
		if (i && total != height)
			mb_die("%s: a band of %ld rows, %s of %ld", name, total,
				mbs_reader_name(r[0]), height);
		if (i && !same_but_rows(h, mbs_reader_header(r[0])))
			mb_die("%s: not made as %s was (the headers differ beyond the rows)", name,
				mbs_reader_name(r[0]));
		height = total;
		next = to;
	}
	if (next != height)
		mb_die("%s: the bands end at row %ld of %ld", mbs_reader_name(r[o->nfiles - 1]),
			next, height);

	struct mbs_header out;
	mbs_header_init(&out);
	mbs_header_copy(&out, mbs_reader_header(r[0]));
	mbs_unset(&out, "BAND");
	out.height = height;
	out.count = (int64_t)out.width * height;
	struct mbs_writer *w = mbs_create("-", &out);
	size_t size = out.record_size;
	unsigned char *buf = mb_mallocarray(CHUNK, size);
	for (int i = 0; i < o->nfiles; i++) {
		size_t got;
		while ((got = mbs_read_records(r[i], buf, CHUNK)) > 0)
			for (size_t k = 0; k < got; k++)
				mbs_write(w, buf + k * size);
		if (mbs_next_stream(r[i]))
			mb_die("%s: more than one stream", mbs_reader_name(r[i]));
		mbs_close(r[i]);
	}
	mbs_finish(w);
	free(buf);
	free(r);
	mbs_header_free(&out);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	struct options o;
	parse_options(argc, argv, &o);
	if (o.bands) {
		cut_band(&o);
		mb_close_stdout();
	} else
		join_bands(&o); /* mbs_finish closes stdout */
	return 0;
}
