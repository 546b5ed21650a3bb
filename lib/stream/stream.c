/* stream.c - buffered readers and writers of mb streams, and tables.
 * A reader holds one record; a table holds a whole stream. */
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "core/mb-core.h"
#include "stream/mbs.h"

#define IOBUF (1 << 20)

/* Streams move in IOBUF pieces.  glibc's setvbuf ignores the size unless it
 * is given the buffer, and a pipe holds 64 kB by default: left alone, a
 * 2.4 kB record stream moves 4 kB per system call (strace: 12110 writes
 * for 20k records of mb-knn, 48 with these buffers), and a system call is
 * dear in a virtual machine.  A pipe is asked for IOBUF of capacity
 * (the default limit for a user, /proc/sys/fs/pipe-max-size); a refusal only
 * costs speed.  stdin's and stdout's buffers are set before their first use
 * and kept for the run; a file's are freed when it is closed. */
static char *
big_buffer(FILE *fp)
{
	char *buf = mb_malloc(IOBUF);
	setvbuf(fp, buf, _IOFBF, IOBUF);
	struct stat st;
	if (fstat(fileno(fp), &st) == 0 && S_ISFIFO(st.st_mode))
		(void)fcntl(fileno(fp), F_SETPIPE_SZ, IOBUF);
	return buf;
}

static char *stdin_buf, *stdout_buf;

static _Noreturn void die_short(const struct mbs_reader *r, int partial);

/* A stream in a regular file that declares more records than the rest of
 * the file can hold dies now, with the message reading up to the end would
 * give: a header cannot make a tool allocate, compute or write for records
 * that are not there (a 33-byte file once declared 10^12 of them). */
static void
check_file_size(struct mbs_reader *r)
{
	struct stat st;
	off_t at;
	uint64_t rs = r->hdr.record_size, left, whole;
	if (r->hdr.count < 0 || rs == 0 || fstat(fileno(r->fp), &st) != 0 ||
		!S_ISREG(st.st_mode) || (at = ftello(r->fp)) < 0 || st.st_size < at)
		return;
	left = (uint64_t)(st.st_size - at);
	whole = left / rs;
	if (whole >= (uint64_t)r->hdr.count)
		return;
	r->index = (int64_t)whole;
	die_short(r, left % rs != 0);
}

static void
read_header_or_die(struct mbs_reader *r, int first)
{
	char err[512];
	int rc = mbs_parse_header(r->fp, &r->hdr, err, sizeof err);
	if (rc == 1) {
		if (first)
			mb_die("%s: empty input (no mb stream)", r->name);
		r->at_end = 1;
		return;
	}
	if (rc < 0) {
		if (ferror(r->fp))
			mb_die("%s: read error:", r->name);
		if (first)
			mb_die("%s: %s", r->name, err);
		mb_die("%s: stream %d: %s", r->name, r->nstream + 1, err);
	}
	r->nstream++;
	r->index = 0;
	r->at_end = 0;
	r->pending = 0;
	if (!r->header_only)
		check_file_size(r);
	free(r->rec);
	r->rec = mb_malloc(r->hdr.record_size);
}

static struct mbs_reader *
open_reader(const char *path, int header_only)
{
	struct mbs_reader *r = mb_calloc(1, sizeof *r);
	r->header_only = header_only;
	if (!path || strcmp(path, "-") == 0) {
		r->fp = stdin;
		r->name = mb_strdup("stdin");
		if (!stdin_buf)
			stdin_buf = big_buffer(stdin);
	} else {
		r->fp = mb_fopen(path, "rb", NULL);
		r->name = mb_strdup(path);
		r->iobuf = big_buffer(r->fp);
	}
	read_header_or_die(r, 1);
	return r;
}

struct mbs_reader *
mbs_open(const char *path)
{
	return open_reader(path, 0);
}

struct mbs_reader *
mbs_open_header(const char *path)
{
	return open_reader(path, 1);
}

static _Noreturn void
die_record(const struct mbs_reader *r, int64_t index, const char *fmt, va_list ap)
{
	char msg[512];
	vsnprintf(msg, sizeof msg, fmt, ap);
	if (r->hdr.count >= 0)
		mb_die("%s: record %lld of %lld: %s", r->name, (long long)index,
			(long long)r->hdr.count, msg);
	mb_die("%s: record %lld: %s", r->name, (long long)index, msg);
}

void
mbs_die_record(const struct mbs_reader *r, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	die_record(r, r->index, fmt, ap);
}

void
mbs_die_record_at(const struct mbs_reader *r, int64_t index, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	die_record(r, index, fmt, ap);
}

const struct mbs_header *
mbs_reader_header(const struct mbs_reader *r)
{
	return &r->hdr;
}

const char *
mbs_reader_name(const struct mbs_reader *r)
{
	return r->name;
}

int64_t
mbs_reader_index(const struct mbs_reader *r)
{
	return r->index;
}

/* A read that stopped short after r->index complete records: inside a
 * record, or at a record boundary before the declared COUNT. */
static _Noreturn void
die_short(const struct mbs_reader *r, int partial)
{
	if (partial) {
		if (r->hdr.count >= 0)
			mb_die("%s: record %lld of %lld truncated", r->name,
				(long long)r->index + 1, (long long)r->hdr.count);
		mb_die("%s: record %lld truncated", r->name, (long long)r->index + 1);
	}
	mb_die("%s: stream ends after %lld of %lld records", r->name, (long long)r->index,
		(long long)r->hdr.count);
}

/* want, capped at the records the current stream still declares; 0, and
 * the stream ended, when it declares no more */
static size_t
records_left(struct mbs_reader *r, size_t want)
{
	if (r->hdr.count >= 0) {
		int64_t left = r->hdr.count - r->index;
		if (left <= 0) {
			r->at_end = 1;
			return 0;
		}
		if ((uint64_t)left < (uint64_t)want)
			want = (size_t)left;
	}
	return want;
}

const void *
mbs_read(struct mbs_reader *r)
{
	if (r->at_end || records_left(r, 1) == 0)
		return NULL;
	size_t got = fread(r->rec, 1, r->hdr.record_size, r->fp);
	if (got == r->hdr.record_size) {
		r->index++;
		return r->rec;
	}
	if (ferror(r->fp))
		mb_die("%s: read error:", r->name);
	if (got == 0 && r->hdr.count < 0) {
		r->at_end = 1;
		return NULL;
	}
	die_short(r, got != 0);
}

size_t
mbs_read_records(struct mbs_reader *r, void *buf, size_t max)
{
	size_t rs = r->hdr.record_size, want, got, bytes;
	if (r->at_end || max == 0 || (want = records_left(r, max)) == 0)
		return 0;
	if (rs == 0) {
		r->index += (int64_t)want;
		return want;
	}
	/* whole records only; a request this large bypasses stdio's buffer */
	bytes = fread(buf, 1, want * rs, r->fp);
	got = bytes / rs;
	if (got == want) {
		r->index += (int64_t)got;
		return got;
	}
	if (ferror(r->fp))
		mb_die("%s: read error:", r->name);
	r->index += (int64_t)got;
	if (bytes % rs || r->hdr.count >= 0)
		die_short(r, bytes % rs != 0);
	r->at_end = 1;
	return got;
}

size_t
mbs_read_chunk(struct mbs_reader *r, void *buf, size_t max)
{
	size_t rs = r->hdr.record_size, want;
	if (r->at_end || max == 0)
		return 0;
	if (r->pending) {
		if (r->pending_errno) {
			errno = r->pending_errno;
			mb_die("%s: read error:", r->name);
		}
		if (r->pending_partial || r->hdr.count >= 0)
			die_short(r, r->pending_partial);
		r->at_end = 1;
		return 0;
	}
	if ((want = records_left(r, max)) == 0)
		return 0;
	if (rs == 0) {
		r->index += (int64_t)want;
		return want;
	}
	size_t bytes = fread(buf, 1, want * rs, r->fp), got = bytes / rs;
	r->index += (int64_t)got;
	if (bytes < want * rs) {
		r->pending = 1;
		r->pending_partial = bytes % rs != 0;
		r->pending_errno = ferror(r->fp) ? (errno ? errno : EIO) : 0;
		if (got == 0)
			return mbs_read_chunk(r, buf, max);
	}
	return got;
}

int
mbs_next_stream(struct mbs_reader *r)
{
	while (mbs_read(r))
		;
	/* An open-ended stream runs to end of input: nothing can follow it. */
	if (r->hdr.count < 0)
		return 0;
	mbs_header_free(&r->hdr);
	read_header_or_die(r, 0);
	return !r->at_end;
}

void
mbs_close(struct mbs_reader *r)
{
	if (!r)
		return;
	if (r->fp != stdin)
		fclose(r->fp);
	free(r->iobuf);
	mbs_header_free(&r->hdr);
	free(r->rec);
	free(r->name);
	free(r);
}

int64_t
mbs_count_present(const struct mbs_reader *r)
{
	struct stat st;
	off_t at;
	int64_t c = r->hdr.count;
	if (c < 0 || fstat(fileno(r->fp), &st) != 0 || !S_ISREG(st.st_mode))
		return -1;
	at = ftello(r->fp);
	if (at < 0 || st.st_size < at)
		return -1;
	if (r->hdr.record_size && (uint64_t)(st.st_size - at) / r->hdr.record_size < (uint64_t)c)
		return -1;
	return c;
}

struct mbs_table *
mbs_load_table(const char *path)
{
	struct mbs_reader *r = mbs_open(path);
	struct mbs_table *t = mb_calloc(1, sizeof *t);
	size_t rs = r->hdr.record_size, cap = 0;
	const void *rec;
	int64_t present = mbs_count_present(r);
	/* Allocate the declared COUNT at once only when the file holds that many
	 * records; otherwise grow with the data actually read, so a lying header
	 * cannot make us allocate. */
	if (present > 0) {
		cap = (size_t)present;
		t->data = mb_bigarray(cap, rs);
	}
	while ((rec = mbs_read(r))) {
		if (t->n == cap) {
			cap = cap ? 2 * cap : 64;
			if (r->hdr.count >= 0 && cap > (size_t)r->hdr.count)
				cap = (size_t)r->hdr.count;
			t->data = mb_reallocarray(t->data, cap, rs);
		}
		memcpy(t->data + t->n * rs, rec, rs);
		t->n++;
	}
	t->hdr = r->hdr;
	mbs_header_init(&r->hdr);
	/* A table is one stream: what follows its records is the end of the
	 * file, or a header whose faults are reported like any other. */
	if (t->hdr.count >= 0) {
		read_header_or_die(r, 0);
		if (!r->at_end)
			mb_die("%s: more than one stream (join them with mb-cat -j)", r->name);
	}
	mbs_header_free(&r->hdr);
	t->name = r->name;
	r->name = NULL;
	if (r->fp != stdin)
		fclose(r->fp);
	free(r->iobuf);
	free(r->rec);
	free(r);
	return t;
}

void
mbs_free_table(struct mbs_table *t)
{
	if (!t)
		return;
	mbs_header_free(&t->hdr);
	free(t->data);
	free(t->name);
	free(t);
}

/* What the tool declares must be what a reader accepts (formats/mbs.5,
 * LIMITS): a tool that would write more is stopped before its header. */
static void
check_structure(const struct mbs_header *h, const char *name)
{
	if (h->width < 0 || h->width > MBS_MAX_DIM || h->height < 0 || h->height > MBS_MAX_DIM ||
		!h->width != !h->height)
		mb_die("%s: WIDTH %ld x HEIGHT %ld breaks the limits of mbs(5)", name, h->width,
			h->height);
	if (h->count > MBS_MAX_COUNT)
		mb_die("%s: %lld records are more than mbs(5) allows (%lld)", name,
			(long long)h->count, (long long)MBS_MAX_COUNT);
	if (h->width && h->count >= 0 && h->count != (int64_t)h->width * h->height)
		mb_die("internal error: COUNT=%lld but WIDTH x HEIGHT = %lld",
			(long long)h->count, (long long)h->width * h->height);
}

struct mbs_writer *
mbs_create(const char *path, const struct mbs_header *h)
{
	struct mbs_writer *w = mb_calloc(1, sizeof *w);
	if (!path || strcmp(path, "-") == 0) {
		w->fp = stdout;
		if (!stdout_buf)
			stdout_buf = big_buffer(stdout);
	} else {
		w->path = mb_strdup(path);
		w->tmp = mb_tmpfile_name(path);
		w->fp = mb_fopen(w->tmp, "wb", path);
		w->iobuf = big_buffer(w->fp);
	}
	if (h->nfields == 0)
		mb_die("internal error: writing a stream with no fields");
	mbs_header_copy(&w->hdr, h);
	check_structure(&w->hdr, path ? path : "stdout");
	if (mbs_write_header(w->fp, &w->hdr))
		mb_die(errno == EOVERFLOW ? "%s: header keys break the limits of mbs(5)"
					  : "%s: write error:",
			path ? path : "stdout");
	/* whole records, IOBUF of them at least one */
	w->pend_cap = IOBUF / w->hdr.record_size ? IOBUF / w->hdr.record_size : 1;
	w->pend = mb_mallocarray(w->pend_cap, w->hdr.record_size);
	return w;
}

/* The held records, whole, down the output, and stdio's buffer after them:
 * between two calls the output ends at a record boundary. */
static void
send_pending(struct mbs_writer *w)
{
	size_t rs = w->hdr.record_size;
	if (w->npend && fwrite(w->pend, rs, w->npend, w->fp) != w->npend)
		mb_die("%s: write error:", w->path ? w->path : "stdout");
	w->npend = 0;
	if (fflush(w->fp))
		mb_die("%s: write error:", w->path ? w->path : "stdout");
}

void
mbs_write(struct mbs_writer *w, const void *rec)
{
	if (w->hdr.count >= 0 && w->written >= w->hdr.count)
		mb_die("internal error: more records than the declared COUNT=%lld",
			(long long)w->hdr.count);
	if (w->npend == w->pend_cap)
		send_pending(w);
	memcpy(w->pend + w->npend * w->hdr.record_size, rec, w->hdr.record_size);
	w->npend++;
	w->written++;
}

void
mbs_flush(struct mbs_writer *w)
{
	send_pending(w);
}

static void
check_complete(struct mbs_writer *w)
{
	if (w->hdr.count >= 0 && w->written != w->hdr.count)
		mb_die("%s: wrote %lld of %lld records", w->path ? w->path : "stdout",
			(long long)w->written, (long long)w->hdr.count);
}

void
mbs_end_stream(struct mbs_writer *w)
{
	check_complete(w);
	send_pending(w);
	mbs_header_free(&w->hdr);
	free(w->pend);
	free(w->path);
	free(w->tmp);
	free(w);
}

void
mbs_finish(struct mbs_writer *w)
{
	check_complete(w);
	send_pending(w);
	if (w->fp == stdout) {
		mb_close_stdout();
	} else {
		if (fflush(w->fp) || ferror(w->fp) || fclose(w->fp))
			mb_die("%s: write error:", w->path);
		free(w->iobuf);
		mb_tmpfile_commit(w->tmp, w->path);
	}
	mbs_header_free(&w->hdr);
	free(w->pend);
	free(w->path);
	free(w);
}
