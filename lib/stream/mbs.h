/*
 * mbs.h - the mb stream format (formats/mbs.5): a text header of KEY=value
 * and history lines ending in a blank line, then fixed-size little-endian
 * binary records whose layout the header declares.
 *
 * Layer stream (lib/stream), above core: the one format that flows through
 * every pipe of mb.  header.c parses and writes headers (magic, KEY=value,
 * history, FIELD declarations), stream.c reads and writes records through
 * buffered readers and writers and loads whole streams as tables, conv.c
 * converts typed fields.  Readers are strict: a short read, a bad magic or a
 * NaN where none may be dies naming the file and the record.
 */
#ifndef MBS_H
#define MBS_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define MBS_MAGIC "#?MBS"
#define MBS_VERSION 1
/* Limits every reader enforces (formats/mbs.5, LIMITS). */
#define MBS_MAX_LINE 65536        /* bytes in one header line, newline included */
#define MBS_MAX_LINES 16384       /* lines in one header */
#define MBS_MAX_FIELDS 256        /* fields in one record */
#define MBS_MAX_NAME 63           /* bytes in a field or key name */
#define MBS_MAX_ELEMS (1L << 26)  /* elements in one field */
#define MBS_MAX_RECORD (1L << 28) /* bytes in one record (256 MiB) */
#define MBS_MAX_COUNT (1LL << 40) /* declared records in one stream */
#define MBS_MAX_DIM (1L << 20)    /* WIDTH or HEIGHT */

enum mbs_type { MBS_U8, MBS_U16, MBS_I32, MBS_U32, MBS_F32, MBS_F64, MBS_NTYPES };

struct mbs_field {
	char name[MBS_MAX_NAME + 1];
	enum mbs_type type;
	size_t count;  /* elements */
	size_t offset; /* bytes from the start of the record */
	size_t size;   /* bytes: count * mbs_type_size(type) */
};

/*
 * A parsed header.  `lines` holds, in order, every line that is neither the
 * magic nor a structural key: history lines and KEY=value lines alike.  The
 * structural keys (WIDTH, HEIGHT, COUNT, FIELD) live in the members below and
 * are written last, in that order, by mbs_write_header.
 */
struct mbs_header {
	char **lines;
	size_t nlines, lines_cap;
	struct mbs_field *fields;
	size_t nfields, fields_cap;
	size_t record_size;
	int64_t count;      /* records; -1: open-ended, runs to end of input */
	long width, height; /* 0 unless a spatial stream */
};

size_t mbs_type_size(enum mbs_type t);
const char *mbs_type_name(enum mbs_type t);
int mbs_type_parse(const char *s, enum mbs_type *t); /* 0 ok, -1 unknown */

void mbs_header_init(struct mbs_header *h);
void mbs_header_free(struct mbs_header *h);
/* dst becomes a deep copy of src (dst must be initialised or freed) */
void mbs_header_copy(struct mbs_header *dst, const struct mbs_header *src);
/* The usual start of a tool's output header: a copy of the input header with
 * the tool's quoted command line appended as history. */
void mbs_header_derive(struct mbs_header *dst, const struct mbs_header *src);

/* KEY=value lines.  Keys are [A-Z][A-Z0-9_]*; the structural keys cannot be
 * set this way (use the members).  mbs_set replaces an existing key in place. */
const char *mbs_get(const struct mbs_header *h, const char *key);
void mbs_set(struct mbs_header *h, const char *key, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
void mbs_unset(struct mbs_header *h, const char *key);
/* A key that must be present and a number in range; dies naming `src`. */
long long mbs_need_int(
	const struct mbs_header *h, const char *key, long long min, long long max, const char *src);
double
mbs_need_real(const struct mbs_header *h, const char *key, double min, double max, const char *src);
/* A comma-separated list of exactly n reals. */
void
mbs_need_reals(const struct mbs_header *h, const char *key, double *out, int n, const char *src);

/* History.  mbs_history appends one line (must not look like KEY=value and
 * must not be empty).  mbs_nest appends every line of a table's header (its
 * history and keys, structural ones included) prefixed by "\t<name>: ", the
 * way a multi-input tool records where its tables came from. */
void mbs_history(struct mbs_header *h, const char *line);
/* The header's lines (keys and history, in order) joined by newlines, in a
 * new string of at most max bytes with its NUL: lines that do not fit are
 * left out whole and counted in a last line "[N more lines]". */
char *mbs_history_text(const struct mbs_header *h, size_t max);
void mbs_nest(struct mbs_header *h, const char *name, const struct mbs_header *table);

/* Fields.  mbs_add_field appends a field at the end of the record and
 * returns its index; it dies on a duplicate name or a broken limit. */
int mbs_add_field(struct mbs_header *h, const char *name, enum mbs_type t, size_t count);
int mbs_find_field(const struct mbs_header *h, const char *name); /* -1 absent */
/* The named field, which must exist with `count` elements (0: any); dies
 * "src: no field 'name'" or "src: field 'name' has 3 elements, expected 150". */
const struct mbs_field *
mbs_need_field(const struct mbs_header *h, const char *name, size_t count, const char *src);
void mbs_remove_field(struct mbs_header *h, int index);
void mbs_rename_field(struct mbs_header *h, int index, const char *name);

/* Header text.  mbs_parse_header reads a header from fp (the magic line
 * included), validates it and fills h; on error it returns -1 with a message
 * in err (no program name, no file name) and h freed.  Returns 1 when fp is
 * at end of file before any byte (no further stream), 0 on success. */
int mbs_parse_header(FILE *fp, struct mbs_header *h, char *err, size_t errlen);
/* Writes the header so that every reader accepts it (formats/mbs.5,
 * LIMITS): a history line over the line limit is cut with a marker
 * "[cut: N more bytes]", and when the header would have too many lines its
 * oldest history lines give way to one "[N earlier history lines dropped]".
 * Returns 0, or -1 with errno set (EOVERFLOW: the keys alone break a limit). */
int mbs_write_header(FILE *fp, const struct mbs_header *h);

/* A set of key names: mbs_parse_header finds duplicate keys through one, in
 * time linear in the header.  mbs_keyset_add returns 1 when name (its first
 * n bytes) is already in the set, else adds it and returns 0.  probes counts
 * the slots examined, so a test can check the work without a clock. */
struct mbs_keyset {
	char **slot;
	size_t cap, n;
	size_t probes;
};
void mbs_keyset_init(struct mbs_keyset *s);
int mbs_keyset_add(struct mbs_keyset *s, const char *name, size_t n);
void mbs_keyset_free(struct mbs_keyset *s);

/* Typed access to one field of a record, converting between element types.
 * Conversion to an integer type rounds to nearest and saturates; NaN becomes 0. */
void mbs_get_f32(const struct mbs_field *f, const void *rec, float *dst);
void mbs_get_f64(const struct mbs_field *f, const void *rec, double *dst);
void mbs_get_i64(const struct mbs_field *f, const void *rec, int64_t *dst);
void mbs_put_f32(const struct mbs_field *f, void *rec, const float *src);
void mbs_put_f64(const struct mbs_field *f, void *rec, const double *src);
void mbs_put_i64(const struct mbs_field *f, void *rec, const int64_t *src);
/* Elements of a float field that are NaN or infinite (0 for integer fields). */
size_t mbs_nonfinite(const struct mbs_field *f, const void *rec);

/* ---- reading ----
 * A tool reads a reader only through the functions below (the struct is
 * here for them and for the library's tables, not for tools to write). */
struct mbs_reader {
	FILE *fp;
	char *name;            /* for messages: the path, or "stdin" */
	struct mbs_header hdr; /* header of the current stream */
	unsigned char *rec;    /* the current record (hdr.record_size bytes) */
	int64_t index;         /* records read from the current stream */
	int nstream;           /* streams opened so far, 1 for the first */
	int at_end;            /* the current stream has ended */
	char *iobuf;           /* a file's stdio buffer, NULL for stdin */
	int pending;           /* mbs_read_chunk: a short read to report next */
	int pending_partial;   /* ... it stopped inside a record */
	int pending_errno;     /* ... on a read error (errno then), else 0 */
	int header_only;       /* mbs_open_header: COUNT not held against the file */
};

/* Opens path ("-" or NULL: stdin) and reads the first header; dies on error.
 * Where the input is a regular file, a stream declaring more records than
 * the file holds dies here, before anything is read or allocated for them,
 * with the message reading would give ("record 3 of 3 truncated"). */
struct mbs_reader *mbs_open(const char *path);
/* The same for a look at the first header alone (mb-info -H): a file that
 * holds fewer records than it declares still opens.  Read no records. */
struct mbs_reader *mbs_open_header(const char *path);
/* The next record of the current stream, or NULL when it has ended (its
 * declared count reached, or end of input for an open-ended stream).  A short
 * record dies: "name: record 12 of 40000 truncated". */
const void *mbs_read(struct mbs_reader *r);
/* After the current stream ended: 1 if another stream follows (its header
 * replaces r->hdr), 0 at end of input.  Dies on a malformed next header. */
int mbs_next_stream(struct mbs_reader *r);
/* Up to max records of the current stream into buf (max x record_size
 * bytes), in one read: the count read, 0 when the stream has ended.  Dies
 * like mbs_read on a short record or a stream shorter than its COUNT. */
size_t mbs_read_records(struct mbs_reader *r, void *buf, size_t max);
/*
 * Like mbs_read_records, but an input that ends or fails inside the chunk
 * is reported (with the same messages) on the next call, after the caller
 * has seen, and checked, the complete records before it.  max records of
 * the current stream at most; 0 when it has ended.
 */
size_t mbs_read_chunk(struct mbs_reader *r, void *buf, size_t max);
void mbs_close(struct mbs_reader *r);
/* The header of the current stream, the name for messages (the path, or
 * "stdin"), and the records read from the current stream so far. */
const struct mbs_header *mbs_reader_header(const struct mbs_reader *r);
const char *mbs_reader_name(const struct mbs_reader *r);
int64_t mbs_reader_index(const struct mbs_reader *r);
/* The declared COUNT when the input is a regular file that holds at least
 * that many records after the current position, else -1: a count one may
 * allocate for before reading. */
int64_t mbs_count_present(const struct mbs_reader *r);
/* Dies with "name: record I: message" (I counted from 1). */
_Noreturn void mbs_die_record(const struct mbs_reader *r, const char *fmt, ...)
	__attribute__((format(printf, 2, 3)));
/* The same for record `index` (counted from 1) of the current stream, one
 * read earlier than the last (in a block or a chunk). */
_Noreturn void mbs_die_record_at(const struct mbs_reader *r, int64_t index, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));

/* A table: a whole stream held in memory, for tools that need random access
 * (matching vectors, representatives).  Only the first stream of the file. */
struct mbs_table {
	char *name;
	struct mbs_header hdr;
	size_t n;            /* records */
	unsigned char *data; /* n * hdr.record_size bytes */
};
struct mbs_table *mbs_load_table(const char *path);
void mbs_free_table(struct mbs_table *t);
static inline const void *
mbs_table_record(const struct mbs_table *t, size_t i)
{
	return t->data + i * t->hdr.record_size;
}

/* ---- writing ---- */
struct mbs_writer {
	FILE *fp;
	char *path; /* final path, NULL for stdout */
	char *tmp;  /* the file written until mbs_finish renames it */
	struct mbs_header hdr;
	int64_t written;
	char *iobuf; /* a file's stdio buffer, NULL for stdout */
	/* Records wait here and leave whole (fwrite, then fflush), so that a
	 * tool that dies mid-stream never leaves half a record in the pipe. */
	unsigned char *pend;
	size_t npend, pend_cap; /* records held, records it holds */
};
/* Writes the header to path ("-" or NULL: stdout).  A named file is written
 * under a temporary name and renamed into place by mbs_finish, so a failed
 * run never leaves a file that looks complete. */
struct mbs_writer *mbs_create(const char *path, const struct mbs_header *h);
void mbs_write(struct mbs_writer *w, const void *rec);
/* Sends the records written so far down the output now (a live stream). */
void mbs_flush(struct mbs_writer *w);
/* Checks that the declared count was written, then closes (stdout too). */
void mbs_finish(struct mbs_writer *w);
/* For a multi-stream output on stdout: ends this stream without closing. */
void mbs_end_stream(struct mbs_writer *w);

#endif
