/* mb-cat - concatenate, select and rename fields, convert between mb
 * streams, text, and EXR/TIFF/RGBE images. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"

static const char usage[] = "mb-cat [-j] [-f field[[a:b]][=name],...] [-r from:to] [-k KEY=value] "
			    "[-t | -T] [-o image [-b bits]] [-i image] [file ...]";

struct options {
	int join;               /* -j: one output stream */
	const char *select;     /* -f */
	int to_text, from_text; /* -t, -T */
	const char *image_out;  /* -o */
	int bits;               /* -b */
	const char *image_in;   /* -i */
	int64_t from, to;       /* -r: records from..to-1 of each stream (to < 0: all) */
	char **keys;            /* -k KEY=value (empty value: remove KEY) */
	int nkeys;
	char **files; /* the inputs (none: stdin) */
	int nfiles;
};

/* -k: set or remove header keys of every output stream.  The structural keys
 * follow from the records and cannot be set. */
static void
apply_keys(struct mbs_header *h, const struct options *o)
{
	for (int i = 0; i < o->nkeys; i++) {
		char *eq = strchr(o->keys[i], '=');
		*eq = 0;
		if (eq[1])
			mbs_set(h, o->keys[i], "%s", eq + 1);
		else
			mbs_unset(h, o->keys[i]);
		*eq = '=';
	}
}

static void
check_key_option(const char *s)
{
	const char *eq = strchr(s, '=');
	size_t n = eq ? (size_t)(eq - s) : 0;
	static const char *const structural[] = { "WIDTH", "HEIGHT", "COUNT", "FIELD" };
	if (!eq || n == 0 || n > MBS_MAX_NAME || !(s[0] >= 'A' && s[0] <= 'Z'))
		mb_usage_error("-k: '%s' is not KEY=value", s);
	for (size_t i = 1; i < n; i++)
		if (!((s[i] >= 'A' && s[i] <= 'Z') || (s[i] >= '0' && s[i] <= '9') || s[i] == '_'))
			mb_usage_error("-k: '%s' is not KEY=value", s);
	for (size_t i = 0; i < 4; i++)
		if (strlen(structural[i]) == n && strncmp(s, structural[i], n) == 0)
			mb_usage_error(
				"-k: %s follows from the records and cannot be set", structural[i]);
	if (strchr(s, '\n'))
		mb_usage_error("-k: a value is one line");
}

/* The records a stream of `count` records (-1: open-ended) keeps under -r. */
static int64_t
range_count(const struct options *o, int64_t count)
{
	if (count < 0)
		return -1;
	int64_t end = o->to >= 0 && o->to < count ? o->to : count;
	return end > o->from ? end - o->from : 0;
}

/* ---- field selection: "a,b=c,d[0:3]" keeps a, b (renamed c) and elements
 * 0..2 of d, in that order ---- */

struct selection {
	int n;
	int *src;              /* index of each kept field in the input */
	size_t *first;         /* first element kept of it */
	struct mbs_header out; /* output header */
};

/* "name[a:b]" -> name, a, b (elements a..b-1); plain "name" is all of it. */
static void
parse_slice(char *tok, const struct mbs_header *in, const char *src, int *field, size_t *first,
	size_t *count)
{
	char *br = strchr(tok, '[');
	long long a = 0, b = -1;
	if (br) {
		char *colon = strchr(br, ':'), *end = strchr(br, ']');
		if (!colon || !end || end[1] || colon > end)
			mb_usage_error("-f: bad element range in '%s' (use name[first:end])", tok);
		*colon = *end = 0;
		*br = 0;
		if (mb_str_int(br + 1, 0, MBS_MAX_ELEMS, &a) ||
			mb_str_int(colon + 1, 1, MBS_MAX_ELEMS, &b))
			mb_usage_error("-f: bad element range for '%s'", tok);
	}
	*field = mbs_find_field(in, tok);
	if (*field < 0)
		mb_die("%s: no field '%s'", src, tok);
	size_t have = in->fields[*field].count;
	if (b < 0)
		b = (long long)have;
	if (a >= b || (size_t)b > have)
		mb_die("%s: field '%s' has %zu elements; [%lld:%lld] is outside it", src, tok, have,
			a, b);
	*first = (size_t)a;
	*count = (size_t)(b - a);
}

static void
select_fields(struct selection *s, const struct mbs_header *in, const char *spec, const char *name)
{
	mbs_header_derive(&s->out, in);
	s->n = (int)in->nfields;
	s->src = mb_mallocarray(in->nfields + 1, sizeof *s->src);
	s->first = mb_calloc(in->nfields + 1, sizeof *s->first);
	for (size_t i = 0; i < in->nfields; i++)
		s->src[i] = (int)i;
	if (!spec)
		return;
	while (s->out.nfields)
		mbs_remove_field(&s->out, (int)s->out.nfields - 1);
	s->n = 0;
	char *copy = mb_strdup(spec), *save = NULL;
	for (char *tok = strtok_r(copy, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
		char *eq = strchr(tok, '=');
		if (eq)
			*eq = 0;
		int f;
		size_t first, count;
		parse_slice(tok, in, name, &f, &first, &count);
		const char *newname = eq ? eq + 1 : tok;
		if (mbs_find_field(&s->out, newname) >= 0)
			mb_usage_error("-f: field '%s' selected twice", newname);
		s->src = mb_reallocarray(s->src, (size_t)s->n + 1, sizeof *s->src);
		s->first = mb_reallocarray(s->first, (size_t)s->n + 1, sizeof *s->first);
		s->src[s->n] = f;
		s->first[s->n++] = first;
		mbs_add_field(&s->out, newname, in->fields[f].type, count);
	}
	free(copy);
}

static void
apply_selection(const struct selection *s, const struct mbs_header *in, const unsigned char *rec,
	unsigned char *out)
{
	for (int i = 0; i < s->n; i++) {
		const struct mbs_field *f = &in->fields[s->src[i]];
		const struct mbs_field *o = &s->out.fields[i];
		memcpy(out + o->offset, rec + f->offset + s->first[i] * mbs_type_size(f->type),
			o->size);
	}
}

static void
free_selection(struct selection *s)
{
	mbs_header_free(&s->out);
	free(s->first);
	free(s->src);
}

/* ---- text form: the header with magic "#?MBS-TEXT 1", then a line a record ---- */

static void
write_text_record(const struct mbs_header *h, const void *rec, double *v)
{
	for (size_t f = 0; f < h->nfields; f++) {
		const struct mbs_field *fd = &h->fields[f];
		mbs_get_f64(fd, rec, v);
		for (size_t i = 0; i < fd->count; i++) {
			if (f || i)
				putchar(' ');
			if (fd->type == MBS_F32)
				printf("%.9g", v[i]);
			else if (fd->type == MBS_F64)
				printf("%.17g", v[i]);
			else
				printf("%.0f", v[i]);
		}
	}
	putchar('\n');
}

static void
text_header(struct mbs_header *h)
{
	/* The text header is the binary one under another magic: print it
	 * through the common writer and patch the first line. */
	char *buf = NULL;
	size_t len = 0;
	FILE *mem = open_memstream(&buf, &len);
	if (!mem || mbs_write_header(mem, h) || fclose(mem))
		mb_die("out of memory");
	printf("#?MBS-TEXT %d%s", MBS_VERSION, strchr(buf, '\n'));
	free(buf);
}

/* The range of an integer type */
static void
int_range(enum mbs_type t, long long *lo, long long *hi)
{
	*lo = t == MBS_I32 ? INT32_MIN : 0;
	*hi = t == MBS_U8 ? 255 : t == MBS_U16 ? 65535 : t == MBS_I32 ? INT32_MAX : UINT32_MAX;
}

static const char *
text_problem(const struct mbs_field *f)
{
	static char why[96];
	long long lo, hi;
	if (f->type == MBS_F32 || f->type == MBS_F64) {
		snprintf(why, sizeof why, "not a number within the range of %s",
			mbs_type_name(f->type));
		return why;
	}
	int_range(f->type, &lo, &hi);
	snprintf(why, sizeof why, "not an integer in [%lld, %lld]", lo, hi);
	return why;
}

/* One element of a text record at p (after blanks): the end of it, or NULL
 * when it is not a value of the field's type.  Integers are written as
 * decimal digits with an optional minus and must fit the type exactly; a
 * finite number too large for f32 or f64 is refused rather than made
 * infinite (inf and nan themselves are taken, as mb-cat -t prints them). */
static char *
text_element(const struct mbs_field *f, char *p, double *v)
{
	char *end;
	while (*p == ' ' || *p == '\t')
		p++;
	if (f->type == MBS_F32 || f->type == MBS_F64) {
		errno = 0;
		*v = strtod(p, &end);
		if (end == p || (errno == ERANGE && fabs(*v) > 1))
			return NULL;
		if (f->type == MBS_F32 && isfinite(*v) && isinf((float)*v))
			return NULL;
	} else {
		long long lo, hi, x;
		char *d = *p == '-' ? p + 1 : p;
		if (!isdigit((unsigned char)*d))
			return NULL;
		errno = 0;
		x = strtoll(p, &end, 10);
		int_range(f->type, &lo, &hi);
		if (errno || x < lo || x > hi)
			return NULL;
		*v = (double)x;
	}
	if (*end && !isspace((unsigned char)*end))
		return NULL;
	return end;
}

/* Reads text records into a binary stream.  The header is parsed by the
 * common parser after swapping the magic, so the same rules hold. */
static void
from_text(const char *path)
{
	FILE *fp = (!path || strcmp(path, "-") == 0) ? stdin : fopen(path, "r");
	const char *name = fp == stdin ? "stdin" : path;
	if (!fp)
		mb_die("%s:", path);
	char *line = NULL;
	size_t cap = 0;
	ssize_t len;
	char *hdrtext = NULL;
	size_t hlen = 0;
	FILE *mem = open_memstream(&hdrtext, &hlen);
	long lineno = 0;
	int ended = 0;
	while ((len = getline(&line, &cap, fp)) > 0) {
		lineno++;
		if (memchr(line, 0, (size_t)len))
			mb_die("%s: line %ld: NUL byte", name, lineno);
		if (lineno == 1) {
			char magic[32];
			snprintf(magic, sizeof magic, "#?MBS-TEXT %d", MBS_VERSION);
			if (strncmp(line, magic, strlen(magic)) != 0)
				mb_die("%s: bad magic (not an mb text stream)", name);
			fprintf(mem, "%s %d\n", MBS_MAGIC, MBS_VERSION);
			continue;
		}
		fputs(line, mem);
		if (strcmp(line, "\n") == 0) {
			ended = 1;
			break;
		}
	}
	fclose(mem);
	if (!ended)
		mb_die("%s: header ends before its blank line", name);
	FILE *hfp = fmemopen(hdrtext, hlen, "r");
	struct mbs_header in, out;
	char err[512];
	if (!hfp || mbs_parse_header(hfp, &in, err, sizeof err) != 0)
		mb_die("%s: %s", name, hfp ? err : "out of memory");
	fclose(hfp);
	free(hdrtext);
	mbs_header_derive(&out, &in);
	struct mbs_writer *w = mbs_create("-", &out);
	unsigned char *rec = mb_calloc(1, out.record_size);
	size_t maxcount = 0;
	for (size_t f = 0; f < out.nfields; f++)
		if (out.fields[f].count > maxcount)
			maxcount = out.fields[f].count;
	double *v = mb_mallocarray(maxcount, sizeof *v);
	long long nrec = 0;
	while ((len = getline(&line, &cap, fp)) > 0) {
		lineno++;
		char *p = line;
		while (isspace((unsigned char)*p))
			p++;
		if (!*p || *p == '#')
			continue; /* blank lines and comments between records */
		if (out.count >= 0 && nrec == out.count)
			mb_die("%s: line %ld: more records than COUNT=%lld", name, lineno,
				(long long)out.count);
		if (memchr(line, 0, (size_t)len))
			mb_die("%s: line %ld: NUL byte", name, lineno);
		for (size_t f = 0; f < out.nfields; f++) {
			const struct mbs_field *fd = &out.fields[f];
			for (size_t i = 0; i < fd->count; i++)
				if (!(p = text_element(fd, p, &v[i])))
					mb_die("%s: line %ld: field '%s' element %zu: %s", name,
						lineno, fd->name, i, text_problem(fd));
			mbs_put_f64(fd, rec, v);
		}
		while (isspace((unsigned char)*p))
			p++;
		if (*p)
			mb_die("%s: line %ld: more values than the record has", name, lineno);
		mbs_write(w, rec);
		nrec++;
	}
	if (ferror(fp))
		mb_die("%s: read error:", name);
	if (out.count >= 0 && nrec != out.count)
		mb_die("%s: %lld records, COUNT=%lld", name, nrec, (long long)out.count);
	mbs_finish(w);
	free(v);
	free(rec);
	free(line);
	mbs_header_free(&in);
	mbs_header_free(&out);
	if (fp != stdin)
		fclose(fp);
}

/* ---- images: channel names <-> fields ---- */

/* Channel names of a field: rgb -> R G B, rgba -> R G B A, y -> Y; a one-
 * element field is its own name; three or four elements are a layer
 * "name.R" ...; more are "name.0", "name.1", ... */
static char *
channel_name(const struct mbs_field *f, size_t i)
{
	static const char *rgba[] = { "R", "G", "B", "A" };
	char buf[MBS_MAX_NAME + 32];
	if ((strcmp(f->name, "rgb") == 0 && f->count == 3) ||
		(strcmp(f->name, "rgba") == 0 && f->count == 4))
		return mb_strdup(rgba[i]);
	if (strcmp(f->name, "y") == 0 && f->count == 1)
		return mb_strdup("Y");
	if (f->count == 1)
		return mb_strdup(f->name);
	if (f->count == 3 || f->count == 4)
		snprintf(buf, sizeof buf, "%s.%s", f->name, rgba[i]);
	else
		snprintf(buf, sizeof buf, "%s.%zu", f->name, i);
	return mb_strdup(buf);
}

static void
stream_to_image(const char *path, const struct options *o)
{
	struct mbs_reader *r = mbs_open(path);
	struct selection sel = { 0 };
	select_fields(&sel, &r->hdr, o->select, r->name);
	const struct mbs_header *h = &sel.out;
	if (!r->hdr.width)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", r->name);
	size_t nch = 0;
	for (size_t f = 0; f < h->nfields; f++)
		nch += h->fields[f].count;
	if (nch > MB_IMAGE_MAX_CHANNELS)
		mb_die("%s: %zu channels; an image holds at most %d (select fields with -f)",
			r->name, nch, MB_IMAGE_MAX_CHANNELS);
	char **names = mb_calloc(nch, sizeof *names);
	size_t c = 0;
	for (size_t f = 0; f < h->nfields; f++)
		for (size_t i = 0; i < h->fields[f].count; i++)
			names[c++] = channel_name(&h->fields[f], i);
	enum mb_image_format fmt = mb_image_format_by_name(o->image_out);
	if (fmt == MB_IMG_UNKNOWN)
		mb_usage_error("-o %s: unknown image type (use .exr, .tif or .hdr)", o->image_out);
	struct mb_image_opts io = { 0 };
	io.bits = o->bits;
	char *history = mbs_history_text(h, MB_IMAGE_HISTORY_MAX);
	io.history = history;
	struct mb_image_writer *w = mb_image_writer_open(o->image_out, fmt, (int)r->hdr.width,
		(int)r->hdr.height, (int)nch, (const char *const *)names, &io);
	free(history);
	float *row = mb_mallocarray((size_t)r->hdr.width * nch, sizeof *row);
	unsigned char *rec = mb_calloc(1, h->record_size);
	for (long y = 0; y < r->hdr.height; y++) {
		for (long x = 0; x < r->hdr.width; x++) {
			const void *in = mbs_read(r);
			if (!in)
				mb_die("%s: stream ends early", r->name);
			apply_selection(&sel, &r->hdr, in, rec);
			float *px = row + (size_t)x * nch;
			for (size_t f = 0; f < h->nfields; f++) {
				mbs_get_f32(&h->fields[f], rec, px);
				px += h->fields[f].count;
			}
		}
		mb_image_writer_rows(w, row, 1);
	}
	mb_image_writer_close(w);
	for (size_t i = 0; i < nch; i++)
		free(names[i]);
	free(names);
	free(row);
	free(rec);
	free_selection(&sel);
	mbs_close(r);
}

/* A field name from a channel (layer) name: lower case, [a-z0-9_] only. */
static void
field_name_of(const char *s, size_t n, char *out)
{
	size_t k = 0;
	if (n == 0 || isdigit((unsigned char)s[0]))
		out[k++] = '_';
	for (size_t i = 0; i < n && k < MBS_MAX_NAME; i++) {
		unsigned char ch = (unsigned char)s[i];
		out[k++] = isalnum(ch) ? (char)tolower(ch) : '_';
	}
	out[k] = 0;
}

static int
rgba_index(const char *s)
{
	static const char *order = "RGBA";
	if (!s[0] || s[1])
		return -1;
	const char *p = strchr(order, s[0]);
	return p ? (int)(p - order) : -1;
}

/* Groups channels into fields: "L.R L.G L.B" -> l f32[3] (order R G B A),
 * "L.0 .. L.n-1" -> l f32[n], plain R G B (A) -> rgb / rgba, Y -> y, any
 * other channel a field of its own.  perm[c] is the image channel that goes
 * to the c-th element of the record. */
static void
image_fields(const struct mb_image *img, struct mbs_header *h, int *perm)
{
	int nc = img->channels, *used = mb_calloc((size_t)nc, sizeof *used), np = 0;
	for (int c = 0; c < nc; c++) {
		if (used[c])
			continue;
		const char *nm = img->names[c], *dot = strrchr(nm, '.');
		size_t plen = dot ? (size_t)(dot - nm) : 0;
		int members[MB_IMAGE_MAX_CHANNELS], nm_count = 0, kind = 0; /* 1 rgba, 2 numeric */
		if (dot || rgba_index(nm) >= 0) {
			/* collect the layer's members */
			for (int d = c; d < nc; d++) {
				const char *o = img->names[d], *od = strrchr(o, '.');
				size_t ol = od ? (size_t)(od - o) : 0;
				if (used[d] || ol != plen || (plen && strncmp(o, nm, plen)))
					continue;
				const char *suf = od ? od + 1 : o;
				int ri = rgba_index(suf);
				long long num;
				int k = ri >= 0 ? 1
					: (plen &&
						  mb_str_int(suf, 0, MB_IMAGE_MAX_CHANNELS - 1,
							  &num) == 0)
					? 2
					: 0;
				if (!k || (kind && k != kind))
					continue;
				kind = k;
				members[nm_count++] = d;
			}
		}
		char fname[MBS_MAX_NAME + 1];
		int slots[MB_IMAGE_MAX_CHANNELS], ok = nm_count > 0;
		if (ok) {
			/* order the members: R G B A, or by number; require no gaps */
			for (int i = 0; i < nm_count; i++)
				slots[i] = -1;
			for (int i = 0; i < nm_count && ok; i++) {
				const char *o = img->names[members[i]], *od = strrchr(o, '.');
				const char *suf = od ? od + 1 : o;
				long long num = kind == 1 ? rgba_index(suf)
							  : strtoll(suf, NULL, 10);
				if (num >= nm_count || slots[num] >= 0)
					ok = 0;
				else
					slots[num] = members[i];
			}
			if (kind == 1 && nm_count < 3 && plen == 0)
				ok = 0; /* a lone plain "A" or "R" is its own field */
		}
		if (ok && nm_count > 1) {
			if (plen)
				field_name_of(nm, plen, fname);
			else
				strcpy(fname, nm_count == 4 ? "rgba" : "rgb");
			mbs_add_field(h, fname, MBS_F32, (size_t)nm_count);
			for (int i = 0; i < nm_count; i++) {
				perm[np++] = slots[i];
				used[slots[i]] = 1;
			}
			continue;
		}
		field_name_of(nm, strlen(nm), fname);
		if (strcmp(nm, "Y") == 0)
			strcpy(fname, "y");
		if (mbs_find_field(h, fname) >= 0)
			mb_die("%s: channel '%s' collides with another channel's field name",
				"image", nm);
		mbs_add_field(h, fname, MBS_F32, 1);
		perm[np++] = c;
		used[c] = 1;
	}
	free(used);
}

static void
image_to_stream(const char *path, const struct options *o)
{
	struct mb_image img;
	mb_image_load(path, &img);
	struct mbs_header in, out;
	mbs_header_init(&in);
	int *perm = mb_calloc((size_t)img.channels, sizeof *perm);
	image_fields(&img, &in, perm);
	char *q = mb_quote(path);
	size_t n = strlen(q) + 16;
	char *hist = mb_malloc(n);
	snprintf(hist, n, "image %s", q);
	mbs_history(&in, hist);
	in.width = img.width;
	in.height = img.height;
	in.count = (int64_t)img.width * img.height;
	struct selection sel = { 0 };
	select_fields(&sel, &in, o->select, path);
	out = sel.out;
	struct mbs_writer *w = mbs_create("-", &out);
	unsigned char *rec = mb_calloc(1, in.record_size), *orec = mb_calloc(1, out.record_size);
	float *px = mb_mallocarray((size_t)img.channels, sizeof *px);
	for (size_t p = 0; p < (size_t)img.width * img.height; p++) {
		const float *src = img.pixels + p * (size_t)img.channels;
		for (int c = 0; c < img.channels; c++)
			px[c] = src[perm[c]];
		const float *cur = px;
		for (size_t f = 0; f < in.nfields; f++) {
			mbs_put_f32(&in.fields[f], rec, cur);
			cur += in.fields[f].count;
		}
		apply_selection(&sel, &in, rec, orec);
		mbs_write(w, orec);
	}
	mbs_finish(w);
	free(px);
	free(rec);
	free(orec);
	free(perm);
	free(q);
	free(hist);
	free_selection(&sel);
	mbs_header_free(&in);
	mb_image_free(&img);
}

/* ---- streams ---- */

/* For -j: the records and streams in all inputs, read from their headers
 * alone (records are skipped with a seek).  -1 records when an input is
 * stdin or a stream is open-ended: the joined stream is then open-ended. */
static int64_t
prescan(int nfiles, char **files, int *nstreams, const struct options *o)
{
	int64_t total = 0;
	*nstreams = 0;
	for (int i = 0; i < nfiles; i++) {
		if (strcmp(files[i], "-") == 0)
			return -1;
		FILE *fp = mb_fopen(files[i], "rb", NULL);
		struct mbs_header h;
		char err[512];
		int rc;
		while ((rc = mbs_parse_header(fp, &h, err, sizeof err)) == 0) {
			(*nstreams)++;
			int64_t n = h.count;
			total += range_count(o, n);
			off_t skip = (off_t)(n * (int64_t)h.record_size);
			mbs_header_free(&h);
			if (n < 0 || fseeko(fp, skip, SEEK_CUR)) {
				fclose(fp);
				return -1;
			}
		}
		fclose(fp);
		if (rc < 0)
			return -1; /* the real pass reports the error */
	}
	return total;
}

static void
same_layout(const struct mbs_header *a, const struct mbs_header *b, const struct mbs_reader *r)
{
	if (a->nfields != b->nfields)
		mb_die("%s: stream %d: %zu fields, the first stream has %zu", r->name, r->nstream,
			a->nfields, b->nfields);
	for (size_t f = 0; f < a->nfields; f++)
		if (strcmp(a->fields[f].name, b->fields[f].name) ||
			a->fields[f].type != b->fields[f].type ||
			a->fields[f].count != b->fields[f].count)
			mb_die("%s: stream %d: field '%s' differs from the first stream's", r->name,
				r->nstream, a->fields[f].name);
}

/* Copies every stream of every input to stdout, each under its own header
 * (or, with -j, all into one stream under the first one's header). */
static void
cat_streams(int nfiles, char **files, const struct options *o)
{
	static char *stdin_only[] = { "-" };
	if (nfiles == 0) {
		nfiles = 1;
		files = stdin_only;
	}
	int nstreams = 0;
	int64_t joined_count = o->join ? prescan(nfiles, files, &nstreams, o) : -1;
	struct mbs_writer *w = NULL;
	struct mbs_header first;
	int started = 0;
	double *textbuf = NULL;
	unsigned char *orec = NULL;
	mbs_header_init(&first);
	for (int fi = 0; fi < nfiles; fi++) {
		struct mbs_reader *r = mbs_open(files[fi]);
		do {
			struct selection sel = { 0 };
			select_fields(&sel, &r->hdr, o->select, r->name);
			if (o->join && started) {
				same_layout(&sel.out, &first, r);
			} else {
				if (o->from > 0 || o->to >= 0) {
					sel.out.count = range_count(o, r->hdr.count);
					if (sel.out.count != r->hdr.count)
						sel.out.width = sel.out.height = 0;
				}
				if (o->join) {
					sel.out.count = joined_count;
					if (nstreams != 1)
						sel.out.width = sel.out.height = 0;
					mbs_header_copy(&first, &sel.out);
				}
				apply_keys(&sel.out, o);
				if (o->to_text)
					text_header(&sel.out);
				else
					w = mbs_create("-", &sel.out);
				started = 1;
				free(orec);
				orec = mb_calloc(1, sel.out.record_size);
				size_t maxc = 1;
				for (size_t f = 0; f < sel.out.nfields; f++)
					if (sel.out.fields[f].count > maxc)
						maxc = sel.out.fields[f].count;
				free(textbuf);
				textbuf = mb_mallocarray(maxc, sizeof *textbuf);
			}
			const void *rec;
			while ((rec = mbs_read(r))) {
				if (r->index <= o->from)
					continue;
				if (o->to >= 0 && r->index > o->to)
					break;
				apply_selection(&sel, &r->hdr, rec, orec);
				if (o->to_text)
					write_text_record(&sel.out, orec, textbuf);
				else
					mbs_write(w, orec);
			}
			if (!o->join) {
				if (w)
					mbs_end_stream(w);
				w = NULL;
				started = 0;
			}
			free_selection(&sel);
		} while (mbs_next_stream(r));
		mbs_close(r);
	}
	if (w)
		mbs_end_stream(w);
	free(textbuf);
	free(orec);
	mbs_header_free(&first);
	mb_close_stdout();
}

static void
parse_range(const char *s, struct options *o)
{
	const char *colon = strchr(s, ':');
	long long a = 0, b = -1;
	char head[32];
	if (!colon || (size_t)(colon - s) >= sizeof head)
		mb_usage_error("-r: '%s' is not a range from:to", s);
	memcpy(head, s, (size_t)(colon - s));
	head[colon - s] = 0;
	if ((head[0] && mb_str_int(head, 0, MBS_MAX_COUNT, &a)) ||
		(colon[1] && mb_str_int(colon + 1, 0, MBS_MAX_COUNT, &b)) || (b >= 0 && b < a))
		mb_usage_error("-r: '%s' is not a range from:to", s);
	o->from = a;
	o->to = b;
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	o->to = -1;
	while ((c = getopt(argc, argv, "jf:r:k:tTo:b:i:")) != -1) {
		switch (c) {
		case 'j': o->join = 1; break;
		case 'f': o->select = optarg; break;
		case 't': o->to_text = 1; break;
		case 'T': o->from_text = 1; break;
		case 'o': o->image_out = optarg; break;
		case 'b': o->bits = (int)mb_opt_int(optarg, 8, 32, "-b"); break;
		case 'i': o->image_in = optarg; break;
		case 'r': parse_range(optarg, o); break;
		case 'k':
			check_key_option(optarg);
			o->keys = mb_reallocarray(o->keys, (size_t)o->nkeys + 1, sizeof *o->keys);
			o->keys[o->nkeys++] = optarg;
			break;
		default: mb_usage();
		}
	}
	o->files = mb_operands(argc, argv, 0, -1, NULL, &o->nfiles);
	if (o->bits && o->bits != 8 && o->bits != 16 && o->bits != 32)
		mb_usage_error("-b: bits must be 8, 16 or 32");
	if (o->to_text + o->from_text + !!o->image_out + !!o->image_in > 1)
		mb_usage_error("-t, -T, -o and -i exclude each other");
	if ((o->image_out || o->image_in || o->from_text) && o->nfiles > 1)
		mb_usage_error("-T, -o and -i take one input");
	if (o->image_in && o->nfiles)
		mb_usage_error("-i reads the image it names, not files");
	if (o->bits && !o->image_out)
		mb_usage_error("-b applies to -o");
	if ((o->from > 0 || o->to >= 0) && (o->image_out || o->image_in || o->from_text))
		mb_usage_error(
			"-r selects records of streams; it does not combine with -T, -o or -i");
	if (o->nkeys && (o->image_out || o->image_in || o->from_text))
		mb_usage_error("-k sets keys of streams; it does not combine with -T, -o or -i");
	if (o->join && (o->image_out || o->image_in || o->from_text))
		mb_usage_error("-j concatenates streams; it does not combine with -T, -o or -i");
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	const char *input;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	input = o.nfiles ? o.files[0] : "-";
	if (o.from_text)
		from_text(input);
	else if (o.image_out)
		stream_to_image(input, &o);
	else if (o.image_in)
		image_to_stream(o.image_in, &o);
	else
		cat_streams(o.nfiles, o.files, &o);
	free(o.keys);
	return 0;
}
