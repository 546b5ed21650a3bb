/* header.c - mb stream headers: keys, history, fields; parsing and writing.
 * The format is specified in formats/mbs.5. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"

static const struct {
	const char *name;
	size_t size;
} types[MBS_NTYPES] = {
	[MBS_U8] = { "u8", 1 },
	[MBS_U16] = { "u16", 2 },
	[MBS_I32] = { "i32", 4 },
	[MBS_U32] = { "u32", 4 },
	[MBS_F32] = { "f32", 4 },
	[MBS_F64] = { "f64", 8 },
};

size_t
mbs_type_size(enum mbs_type t)
{
	return types[t].size;
}
const char *
mbs_type_name(enum mbs_type t)
{
	return types[t].name;
}

int
mbs_type_parse(const char *s, enum mbs_type *t)
{
	for (int i = 0; i < MBS_NTYPES; i++)
		if (strcmp(s, types[i].name) == 0) {
			*t = (enum mbs_type)i;
			return 0;
		}
	return -1;
}

void
mbs_header_init(struct mbs_header *h)
{
	memset(h, 0, sizeof *h);
	h->count = -1;
}

void
mbs_header_free(struct mbs_header *h)
{
	for (size_t i = 0; i < h->nlines; i++)
		free(h->lines[i]);
	free(h->lines);
	free(h->fields);
	mbs_header_init(h);
}

void
mbs_header_copy(struct mbs_header *dst, const struct mbs_header *src)
{
	mbs_header_init(dst);
	dst->nlines = dst->lines_cap = src->nlines;
	dst->lines = mb_mallocarray(src->nlines + 1, sizeof *dst->lines);
	for (size_t i = 0; i < src->nlines; i++)
		dst->lines[i] = mb_strdup(src->lines[i]);
	dst->nfields = dst->fields_cap = src->nfields;
	dst->fields = mb_mallocarray(src->nfields + 1, sizeof *dst->fields);
	memcpy(dst->fields, src->fields, src->nfields * sizeof *dst->fields);
	dst->record_size = src->record_size;
	dst->count = src->count;
	dst->width = src->width;
	dst->height = src->height;
}

void
mbs_header_derive(struct mbs_header *dst, const struct mbs_header *src)
{
	mbs_header_copy(dst, src);
	mbs_history(dst, mb_cmdline());
}

/* Length of the key at the start of a line ([A-Z][A-Z0-9_]* followed by
 * '='), or 0 when the line is history. */
static size_t
key_length(const char *line)
{
	if (!isupper((unsigned char)line[0]))
		return 0;
	size_t n = 1;
	while (isupper((unsigned char)line[n]) || isdigit((unsigned char)line[n]) || line[n] == '_')
		n++;
	return line[n] == '=' ? n : 0;
}

static int
is_structural(const char *key, size_t n)
{
	static const char *const names[] = { "WIDTH", "HEIGHT", "COUNT", "FIELD" };
	for (size_t i = 0; i < sizeof names / sizeof *names; i++)
		if (strlen(names[i]) == n && memcmp(names[i], key, n) == 0)
			return 1;
	return 0;
}

static long
find_key(const struct mbs_header *h, const char *key)
{
	size_t n = strlen(key);
	for (size_t i = 0; i < h->nlines; i++)
		if (key_length(h->lines[i]) == n && memcmp(h->lines[i], key, n) == 0)
			return (long)i;
	return -1;
}

static void
push_line(struct mbs_header *h, char *line)
{
	if (h->nlines == h->lines_cap) {
		h->lines_cap = h->lines_cap ? 2 * h->lines_cap : 16;
		h->lines = mb_reallocarray(h->lines, h->lines_cap, sizeof *h->lines);
	}
	h->lines[h->nlines++] = line;
}

const char *
mbs_get(const struct mbs_header *h, const char *key)
{
	long i = find_key(h, key);
	return i < 0 ? NULL : h->lines[i] + strlen(key) + 1;
}

static void
check_key_name(const char *key)
{
	size_t n = strlen(key);
	char probe[MBS_MAX_NAME + 2];
	if (n == 0 || n > MBS_MAX_NAME)
		mb_die("internal error: bad header key '%s'", key);
	memcpy(probe, key, n);
	probe[n] = '=';
	probe[n + 1] = 0;
	if (key_length(probe) != n || is_structural(key, n))
		mb_die("internal error: '%s' cannot be set as a header key", key);
}

void
mbs_set(struct mbs_header *h, const char *key, const char *fmt, ...)
{
	check_key_name(key);
	char value[4096];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(value, sizeof value, fmt, ap);
	va_end(ap);
	if (strchr(value, '\n'))
		mb_die("internal error: newline in the value of %s", key);
	size_t n = strlen(key) + strlen(value) + 2;
	char *line = mb_malloc(n);
	snprintf(line, n, "%s=%s", key, value);
	long i = find_key(h, key);
	if (i >= 0) {
		free(h->lines[i]);
		h->lines[i] = line;
	} else {
		push_line(h, line);
	}
}

void
mbs_unset(struct mbs_header *h, const char *key)
{
	long i = find_key(h, key);
	if (i < 0)
		return;
	free(h->lines[i]);
	memmove(h->lines + i, h->lines + i + 1, (h->nlines - (size_t)i - 1) * sizeof *h->lines);
	h->nlines--;
}

/* Integers as the writers print them: an optional minus, then decimal
 * digits and nothing else (strtoll alone takes " 1" and "+1" as well). */
static int
strict_int(const char *s, long long min, long long max, long long *out)
{
	const char *d = s[0] == '-' ? s + 1 : s;
	if (!isdigit((unsigned char)d[0]))
		return -1;
	for (const char *p = d; *p; p++)
		if (!isdigit((unsigned char)*p))
			return -1;
	return mb_str_int(s, min, max, out);
}

/* a key's value; dies "src: header has no KEY" without one */
static const char *
need_value(const struct mbs_header *h, const char *key, const char *src)
{
	const char *v = mbs_get(h, key);
	if (!v)
		mb_die("%s: header has no %s", src, key);
	return v;
}

long long
mbs_need_int(
	const struct mbs_header *h, const char *key, long long min, long long max, const char *src)
{
	const char *v = need_value(h, key, src);
	long long x;
	if (strict_int(v, min, max, &x))
		mb_die("%s: %s=%s is not an integer in [%lld, %lld]", src, key, v, min, max);
	return x;
}

double
mbs_need_real(const struct mbs_header *h, const char *key, double min, double max, const char *src)
{
	const char *v = need_value(h, key, src);
	double x;
	if (isspace((unsigned char)v[0]) || mb_str_real(v, min, max, &x))
		mb_die("%s: %s=%s is not a number in [%g, %g]", src, key, v, min, max);
	return x;
}

void
mbs_need_reals(const struct mbs_header *h, const char *key, double *out, int n, const char *src)
{
	const char *v = need_value(h, key, src);
	char *copy = mb_strdup(v), *save = NULL, *tok = strtok_r(copy, ",", &save);
	int i = 0;
	for (; tok && i < n; i++, tok = strtok_r(NULL, ",", &save))
		if (mb_str_real(tok, -HUGE_VAL, HUGE_VAL, &out[i]))
			break;
	if (i != n || tok)
		mb_die("%s: %s=%s is not a list of %d numbers", src, key, v, n);
	free(copy);
}

void
mbs_history(struct mbs_header *h, const char *line)
{
	if (!line[0] || key_length(line) || strchr(line, '\n'))
		mb_die("internal error: bad history line '%s'", line);
	push_line(h, mb_strdup(line));
}

char *
mbs_history_text(const struct mbs_header *h, size_t max)
{
	char tail[48];
	char *out = mb_malloc(max > 0 ? max : 1);
	size_t len = 0, i = 0;
	for (; i < h->nlines; i++) {
		size_t n = strlen(h->lines[i]);
		/* room for this line, its newline, and a marker after it */
		if (len + n + 1 + sizeof tail > max)
			break;
		memcpy(out + len, h->lines[i], n);
		len += n;
		out[len++] = '\n';
	}
	if (i < h->nlines) {
		int t = snprintf(tail, sizeof tail, "[%zu more lines]\n", h->nlines - i);
		if (len + (size_t)t < max) {
			memcpy(out + len, tail, (size_t)t);
			len += (size_t)t;
		}
	}
	if (len > 0 && len >= max)
		len = max - 1;
	out[len] = 0;
	return out;
}

static void
push_nested(struct mbs_header *h, const char *name, const char *text)
{
	size_t n = strlen(name) + strlen(text) + 4;
	char *line = mb_malloc(n);
	snprintf(line, n, "\t%s: %s", name, text);
	push_line(h, line);
}

void
mbs_nest(struct mbs_header *h, const char *name, const struct mbs_header *t)
{
	char buf[256];
	for (size_t i = 0; i < t->nlines; i++)
		push_nested(h, name, t->lines[i]);
	if (t->width) {
		snprintf(buf, sizeof buf, "WIDTH=%ld", t->width);
		push_nested(h, name, buf);
		snprintf(buf, sizeof buf, "HEIGHT=%ld", t->height);
		push_nested(h, name, buf);
	}
	if (t->count >= 0) {
		snprintf(buf, sizeof buf, "COUNT=%lld", (long long)t->count);
		push_nested(h, name, buf);
	}
	for (size_t i = 0; i < t->nfields; i++) {
		snprintf(buf, sizeof buf, "FIELD=%s %s[%zu]", t->fields[i].name,
			mbs_type_name(t->fields[i].type), t->fields[i].count);
		push_nested(h, name, buf);
	}
}

static int
valid_field_name(const char *s)
{
	size_t n = strlen(s);
	if (n == 0 || n > MBS_MAX_NAME || !(islower((unsigned char)s[0]) || s[0] == '_'))
		return 0;
	for (size_t i = 1; i < n; i++)
		if (!islower((unsigned char)s[i]) && !isdigit((unsigned char)s[i]) && s[i] != '_')
			return 0;
	return 1;
}

static void
relayout(struct mbs_header *h)
{
	size_t off = 0;
	for (size_t i = 0; i < h->nfields; i++) {
		h->fields[i].offset = off;
		off += h->fields[i].size;
	}
	h->record_size = off;
}

/* The checks shared by parsing and building: returns a message or NULL. */
static const char *
field_problem(const struct mbs_header *h, const char *name, enum mbs_type t, size_t count)
{
	if (!valid_field_name(name))
		return "bad field name";
	if (count < 1 || count > (size_t)MBS_MAX_ELEMS)
		return "field element count out of range";
	if (h->nfields >= MBS_MAX_FIELDS)
		return "too many fields";
	if (mbs_find_field(h, name) >= 0)
		return "duplicate field";
	if (h->record_size + count * types[t].size > (size_t)MBS_MAX_RECORD)
		return "record too large";
	return NULL;
}

static int
add_field_unchecked(struct mbs_header *h, const char *name, enum mbs_type t, size_t count)
{
	if (h->nfields == h->fields_cap) {
		h->fields_cap = h->fields_cap ? 2 * h->fields_cap : 8;
		h->fields = mb_reallocarray(h->fields, h->fields_cap, sizeof *h->fields);
	}
	struct mbs_field *f = &h->fields[h->nfields];
	memset(f, 0, sizeof *f);
	strcpy(f->name, name);
	f->type = t;
	f->count = count;
	f->size = count * types[t].size;
	f->offset = h->record_size;
	h->record_size += f->size;
	return (int)h->nfields++;
}

int
mbs_add_field(struct mbs_header *h, const char *name, enum mbs_type t, size_t count)
{
	const char *why = field_problem(h, name, t, count);
	if (why)
		mb_die("cannot add field '%s' %s[%zu]: %s", name, types[t].name, count, why);
	return add_field_unchecked(h, name, t, count);
}

int
mbs_find_field(const struct mbs_header *h, const char *name)
{
	for (size_t i = 0; i < h->nfields; i++)
		if (strcmp(h->fields[i].name, name) == 0)
			return (int)i;
	return -1;
}

const struct mbs_field *
mbs_need_field(const struct mbs_header *h, const char *name, size_t count, const char *src)
{
	int i = mbs_find_field(h, name);
	if (i < 0)
		mb_die("%s: no field '%s'", src, name);
	if (count && h->fields[i].count != count)
		mb_die("%s: field '%s' has %zu elements, expected %zu", src, name,
			h->fields[i].count, count);
	return &h->fields[i];
}

void
mbs_remove_field(struct mbs_header *h, int index)
{
	memmove(h->fields + index, h->fields + index + 1,
		(h->nfields - (size_t)index - 1) * sizeof *h->fields);
	h->nfields--;
	relayout(h);
}

void
mbs_rename_field(struct mbs_header *h, int index, const char *name)
{
	int other = mbs_find_field(h, name);
	if (!valid_field_name(name))
		mb_die("bad field name '%s'", name);
	if (other >= 0 && other != index)
		mb_die("field '%s' already exists", name);
	strcpy(h->fields[index].name, name);
}

/* ---- parsing ---- */

/* Reads one line into buf (newline stripped).  Returns its length, -1 at end
 * of file before any byte, -2 for a line too long, -3 for a NUL byte or end
 * of file inside the line. */
static long
read_line(FILE *fp, char *buf, size_t cap)
{
	size_t n = 0;
	int c;
	while ((c = getc(fp)) != EOF) {
		if (c == '\n') {
			buf[n] = 0;
			return (long)n;
		}
		if (c == 0)
			return -3;
		if (n + 2 >= cap)
			return -2;
		buf[n++] = (char)c;
	}
	return n == 0 ? -1 : -3;
}

static int parse_fail(struct mbs_header *h, char *err, size_t errlen, const char *fmt, ...)
	__attribute__((format(printf, 4, 5)));
static int
parse_fail(struct mbs_header *h, char *err, size_t errlen, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(err, errlen, fmt, ap);
	va_end(ap);
	mbs_header_free(h);
	return -1;
}

/* FIELD=name type[count] */
static const char *
parse_field(struct mbs_header *h, const char *v)
{
	char name[MBS_MAX_NAME + 2], type[8];
	const char *sp = strchr(v, ' ');
	if (!sp || (size_t)(sp - v) > MBS_MAX_NAME)
		return "bad FIELD line";
	memcpy(name, v, (size_t)(sp - v));
	name[sp - v] = 0;
	const char *t = sp + 1, *br = strchr(t, '[');
	size_t tl = br ? (size_t)(br - t) : strlen(t);
	if (tl == 0 || tl >= sizeof type)
		return "bad FIELD type";
	memcpy(type, t, tl);
	type[tl] = 0;
	enum mbs_type ty;
	if (mbs_type_parse(type, &ty))
		return "unknown FIELD type";
	long long count = 1;
	if (br) {
		size_t cl = strlen(br);
		char num[32];
		if (cl < 3 || br[cl - 1] != ']' || cl - 2 >= sizeof num)
			return "bad FIELD element count";
		memcpy(num, br + 1, cl - 2);
		num[cl - 2] = 0;
		if (strict_int(num, 1, MBS_MAX_ELEMS, &count) || num[0] == '-')
			return "FIELD element count out of range";
	}
	const char *why = field_problem(h, name, ty, (size_t)count);
	if (why)
		return why;
	add_field_unchecked(h, name, ty, (size_t)count);
	return NULL;
}

static int
parse_header(FILE *fp, struct mbs_header *h, char *err, size_t errlen, struct mbs_keyset *keys)
{
	char *buf = mb_malloc(MBS_MAX_LINE);
	long len;
	int have_w = 0, have_h = 0;
	long long count = -1, v;

	mbs_header_init(h);
	len = read_line(fp, buf, MBS_MAX_LINE);
	if (len == -1) {
		free(buf);
		return 1;
	}
	if (len < 0 || strncmp(buf, MBS_MAGIC " ", 6) != 0) {
		free(buf);
		return parse_fail(h, err, errlen, "bad magic (not an mb stream)");
	}
	if (strict_int(buf + 6, 1, 1000000, &v) || buf[6] == '-') {
		free(buf);
		return parse_fail(h, err, errlen, "bad version in magic line");
	}
	if (v > MBS_VERSION) {
		free(buf);
		return parse_fail(h, err, errlen,
			"stream version %lld is newer than this reader (%d)", v, MBS_VERSION);
	}
	for (size_t lineno = 2;; lineno++) {
		len = read_line(fp, buf, MBS_MAX_LINE);
		if (len == -1 || len == -3) {
			free(buf);
			return parse_fail(h, err, errlen,
				len == -1 ? "header ends before its blank line"
					  : "header line %zu: truncated or contains a NUL byte",
				lineno);
		}
		if (len == -2) {
			free(buf);
			return parse_fail(h, err, errlen, "header line %zu longer than %d bytes",
				lineno, MBS_MAX_LINE - 2);
		}
		if (len == 0)
			break;
		if (lineno > MBS_MAX_LINES) {
			free(buf);
			return parse_fail(
				h, err, errlen, "header has more than %d lines", MBS_MAX_LINES);
		}
		size_t kl = key_length(buf);
		const char *val = buf + kl + 1, *why = NULL;
		if (kl && is_structural(buf, kl)) {
			if (strncmp(buf, "FIELD", kl) == 0) {
				why = parse_field(h, val);
			} else if (strncmp(buf, "COUNT", kl) == 0) {
				if (count >= 0)
					why = "duplicate COUNT";
				else if (strict_int(val, 0, MBS_MAX_COUNT, &count) || val[0] == '-')
					why = "COUNT out of range";
			} else {
				int is_w = strncmp(buf, "WIDTH", kl) == 0;
				if (is_w ? have_w : have_h)
					why = is_w ? "duplicate WIDTH" : "duplicate HEIGHT";
				else if (strict_int(val, 1, MBS_MAX_DIM, &v) || val[0] == '-')
					why = is_w ? "WIDTH out of range" : "HEIGHT out of range";
				else if (is_w)
					h->width = (long)v, have_w = 1;
				else
					h->height = (long)v, have_h = 1;
			}
		} else if (kl) {
			if (kl > MBS_MAX_NAME)
				why = "key name too long";
			else if (mbs_keyset_add(keys, buf, kl))
				why = "duplicate key";
			if (!why)
				push_line(h, mb_strdup(buf));
		} else {
			push_line(h, mb_strdup(buf));
		}
		if (why) {
			char head[48];
			snprintf(head, sizeof head, "%.40s%s", buf, strlen(buf) > 40 ? "..." : "");
			free(buf);
			return parse_fail(
				h, err, errlen, "header line %zu (%s): %s", lineno, head, why);
		}
	}
	free(buf);
	if (h->nfields == 0)
		return parse_fail(h, err, errlen, "header declares no FIELD");
	if (have_w != have_h)
		return parse_fail(h, err, errlen, "WIDTH and HEIGHT must come together");
	if (have_w) {
		long long wh = (long long)h->width * h->height;
		if (count >= 0 && count != wh)
			return parse_fail(
				h, err, errlen, "COUNT=%lld but WIDTH x HEIGHT = %lld", count, wh);
		count = wh;
	}
	h->count = count;
	return 0;
}

int
mbs_parse_header(FILE *fp, struct mbs_header *h, char *err, size_t errlen)
{
	struct mbs_keyset keys;
	mbs_keyset_init(&keys);
	int rc = parse_header(fp, h, err, errlen, &keys);
	mbs_keyset_free(&keys);
	return rc;
}

/* "[N earlier history lines dropped]": N, or 0 for any other line */
static long long
dropped_marker(const char *line)
{
	long long n;
	int end = 0;
	if (sscanf(line, "[%lld earlier history lines dropped]%n", &n, &end) == 1 &&
		end > 0 && line[end] == 0 && n > 0)
		return n;
	return 0;
}

/* One line, cut where it would break the line limit: the first bytes that
 * leave room for the marker, backed off to the start of a UTF-8 character. */
static void
write_line(FILE *fp, const char *line)
{
	size_t n = strlen(line), max = MBS_MAX_LINE - 2;
	if (n <= max) {
		fprintf(fp, "%s\n", line);
		return;
	}
	size_t keep = max - 40;
	while (keep > 0 && ((unsigned char)line[keep] & 0xc0) == 0x80)
		keep--;
	fprintf(fp, "%.*s[cut: %zu more bytes]\n", (int)keep, line, n - keep);
}

int
mbs_write_header(FILE *fp, const struct mbs_header *h)
{
	/* lines after the magic that a reader takes: MBS_MAX_LINES - 1 */
	size_t room = MBS_MAX_LINES - 1, structural = (h->width ? 2 : 0) + (h->count >= 0) +
						      h->nfields,
	       nkeys = 0;
	for (size_t i = 0; i < h->nlines; i++)
		if (key_length(h->lines[i])) {
			nkeys++;
			if (strlen(h->lines[i]) > MBS_MAX_LINE - 2) {
				errno = EOVERFLOW;
				return -1;
			}
		}
	if (nkeys + structural > room) {
		errno = EOVERFLOW;
		return -1;
	}
	/* history lines to drop, oldest first, to make room for the rest and
	 * for the one marker that counts them */
	size_t drop = 0;
	if (h->nlines + structural > room)
		drop = h->nlines + structural - room + 1;
	fprintf(fp, "%s %d\n", MBS_MAGIC, MBS_VERSION);
	long long dropped = 0;
	size_t i = 0;
	for (; i < h->nlines && drop > 0; i++) {
		if (key_length(h->lines[i]))
			continue;
		long long m = dropped_marker(h->lines[i]);
		dropped += m ? m : 1;
		drop--;
	}
	if (dropped)
		fprintf(fp, "[%lld earlier history lines dropped]\n", dropped);
	/* the keys among the dropped lines stay, in their order */
	for (size_t k = 0; k < i; k++)
		if (key_length(h->lines[k]))
			write_line(fp, h->lines[k]);
	for (; i < h->nlines; i++)
		write_line(fp, h->lines[i]);
	if (h->width)
		fprintf(fp, "WIDTH=%ld\nHEIGHT=%ld\n", h->width, h->height);
	if (h->count >= 0)
		fprintf(fp, "COUNT=%lld\n", (long long)h->count);
	for (size_t f = 0; f < h->nfields; f++)
		fprintf(fp, "FIELD=%s %s[%zu]\n", h->fields[f].name,
			mbs_type_name(h->fields[f].type), h->fields[f].count);
	fputc('\n', fp);
	return ferror(fp) ? -1 : 0;
}
