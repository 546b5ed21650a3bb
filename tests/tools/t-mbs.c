/* t-mbs - unit tests of the stream library that the tools cannot reach:
 * typed conversions, quoting, key handling, nesting, temporary files. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"

static int failures;
#define CHECK(c)                                                                       \
	do {                                                                           \
		if (!(c)) {                                                            \
			fprintf(stderr, "t-mbs: %s:%d: %s\n", __FILE__, __LINE__, #c); \
			failures++;                                                    \
		}                                                                      \
	} while (0)

static void
conversions(void)
{
	struct mbs_header h;
	mbs_header_init(&h);
	int a = mbs_add_field(&h, "a", MBS_U8, 3);
	int b = mbs_add_field(&h, "b", MBS_I32, 2);
	int c = mbs_add_field(&h, "c", MBS_F64, 2);
	int d = mbs_add_field(&h, "d", MBS_U16, 1);
	CHECK(h.record_size == 3 + 8 + 16 + 2);
	CHECK(h.fields[c].offset == 11);
	unsigned char *rec = mb_calloc(1, h.record_size);
	/* integers round to nearest and saturate; NaN becomes 0 */
	float in[3] = { -5.0f, 127.6f, 300.0f }, out[3];
	mbs_put_f32(&h.fields[a], rec, in);
	CHECK(rec[0] == 0 && rec[1] == 128 && rec[2] == 255);
	mbs_get_f32(&h.fields[a], rec, out);
	CHECK(out[0] == 0 && out[1] == 128 && out[2] == 255);
	int64_t iv[2] = { -2147483649LL, 7 }, io[2];
	mbs_put_i64(&h.fields[b], rec, iv);
	mbs_get_i64(&h.fields[b], rec, io);
	CHECK(io[0] == INT32_MIN && io[1] == 7);
	/* little-endian on the wire, whatever the host */
	CHECK(rec[7] == 7 && rec[8] == 0 && rec[10] == 0);
	double dv[2] = { 1e300, -0.1 }, dout[2];
	mbs_put_f64(&h.fields[c], rec, dv);
	mbs_get_f64(&h.fields[c], rec, dout);
	CHECK(dout[0] == 1e300 && dout[1] == -0.1);
	double nanv = NAN;
	mbs_put_f64(&h.fields[d], rec, &nanv);
	mbs_get_i64(&h.fields[d], rec, io);
	CHECK(io[0] == 0);
	dv[0] = INFINITY;
	mbs_put_f64(&h.fields[c], rec, dv);
	CHECK(mbs_nonfinite(&h.fields[c], rec) == 1);
	CHECK(mbs_nonfinite(&h.fields[a], rec) == 0);
	free(rec);
	mbs_header_free(&h);
}

static void
quoting(void)
{
	static const struct {
		const char *in, *out;
	} cases[] = {
		{ "plain", "plain" },
		{ "a b", "'a b'" },
		{ "", "''" },
		{ "it's", "'it'\\''s'" },
		{ "k=10,a.mbs", "k=10,a.mbs" },
		{ "two\nlines", "$'two\\012lines'" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
		char *q = mb_quote(cases[i].in);
		if (strcmp(q, cases[i].out)) {
			fprintf(stderr, "t-mbs: quote(%s) = %s, expected %s\n", cases[i].in, q,
				cases[i].out);
			failures++;
		}
		free(q);
	}
}

static void
keys_and_nesting(void)
{
	struct mbs_header h, t, d;
	mbs_header_init(&h);
	mbs_header_init(&t);
	mbs_set(&h, "N", "%d", 50);
	mbs_history(&h, "mb-synth -s 3");
	mbs_set(&h, "N", "%d", 60); /* replaced in place, not appended */
	CHECK(h.nlines == 2 && strcmp(mbs_get(&h, "N"), "60") == 0);
	CHECK(strcmp(h.lines[0], "N=60") == 0);
	mbs_unset(&h, "N");
	CHECK(mbs_get(&h, "N") == NULL && h.nlines == 1);
	mbs_history(&t, "mb-proj -u svd.mbs");
	t.count = 5;
	mbs_add_field(&t, "match", MBS_F32, 50);
	mbs_add_field(&h, "key", MBS_F32, 50);
	mbs_nest(&h, "match.mbs", &t);
	CHECK(h.nlines == 4);
	CHECK(strcmp(h.lines[1], "\tmatch.mbs: mb-proj -u svd.mbs") == 0);
	CHECK(strcmp(h.lines[2], "\tmatch.mbs: COUNT=5") == 0);
	CHECK(strcmp(h.lines[3], "\tmatch.mbs: FIELD=match f32[50]") == 0);
	mbs_header_derive(&d, &h);
	CHECK(d.nlines == 5 && d.nfields == 1 && d.record_size == 200);
	/* what was written parses back the same */
	char *buf = NULL;
	size_t len = 0;
	FILE *mem = open_memstream(&buf, &len);
	mbs_write_header(mem, &d);
	fclose(mem);
	FILE *in = fmemopen(buf, len, "r");
	struct mbs_header p;
	char err[256];
	CHECK(mbs_parse_header(in, &p, err, sizeof err) == 0);
	CHECK(p.nlines == d.nlines && p.nfields == 1 && strcmp(p.lines[2], d.lines[2]) == 0);
	fclose(in);
	free(buf);
	mbs_header_free(&p);
	mbs_header_free(&d);
	mbs_header_free(&h);
	mbs_header_free(&t);
}

/* A writer that dies before mbs_finish leaves no file under the target name
 * (and its temporary file is removed at exit). */
static void
unfinished_writer(const char *path)
{
	struct mbs_header h;
	mbs_header_init(&h);
	h.count = 2;
	mbs_add_field(&h, "x", MBS_F32, 1);
	struct mbs_writer *w = mbs_create(path, &h);
	float x = 1;
	mbs_write(w, &x);
	mbs_finish(w); /* dies: 1 of 2 records */
}

/* Slots the key set examines for n distinct keys "K00000=" ... */
static size_t
keyset_probes(size_t n)
{
	struct mbs_keyset s;
	char key[32];
	mbs_keyset_init(&s);
	for (size_t i = 0; i < n; i++) {
		int len = snprintf(key, sizeof key, "K%05zu", i);
		CHECK(mbs_keyset_add(&s, key, (size_t)len) == 0);
	}
	CHECK(mbs_keyset_add(&s, "K00000", 6) == 1);
	CHECK(mbs_keyset_add(&s, "K0000", 5) == 0);
	size_t probes = s.probes;
	mbs_keyset_free(&s);
	return probes;
}

/* Header parsing is linear in the keys, counted without a clock: the slots
 * examined per key stay bounded (a scan of every earlier key, as before,
 * makes them grow with n: 8,000 per key at n = 16,000), and a header of
 * 16,000 keys parses. */
static void
linear_keys(void)
{
	size_t small = keyset_probes(1000), big = keyset_probes(16000);
	CHECK(small <= 4 * 1000);
	CHECK(big <= 4 * 16000);
	CHECK((double)big / 16000 <= 1.5 * (double)small / 1000);
	char *text = NULL;
	size_t len = 0;
	FILE *mem = open_memstream(&text, &len);
	fprintf(mem, "#?MBS 1\n");
	for (int i = 0; i < 16000; i++)
		fprintf(mem, "K%05d=%d\n", i, i);
	fprintf(mem, "FIELD=a u8\n\n");
	fclose(mem);
	FILE *in = fmemopen(text, len, "r");
	struct mbs_header h;
	char err[256];
	CHECK(mbs_parse_header(in, &h, err, sizeof err) == 0);
	CHECK(h.nlines == 16000);
	const char *v = mbs_get(&h, "K15999");
	CHECK(v && strcmp(v, "15999") == 0);
	fclose(in);
	mbs_header_free(&h);
	free(text);
}

/* "records N rest R" for the streams on stdin: whole records after their
 * headers, and the bytes of a last record cut short (0: none).  Reads any
 * stream, even one that ends before its COUNT, as a tool's failed output. */
static int
count_records(void)
{
	long long records = 0, rest = 0;
	char err[256];
	struct mbs_header h;
	int rc;
	while ((rc = mbs_parse_header(stdin, &h, err, sizeof err)) == 0) {
		unsigned char *rec = mb_malloc(h.record_size);
		size_t got = 0;
		int64_t n = 0;
		while ((h.count < 0 || n < h.count) &&
			(got = fread(rec, 1, h.record_size, stdin)) == h.record_size)
			n++;
		records += n;
		free(rec);
		size_t rs = h.record_size;
		mbs_header_free(&h);
		if (got && got < rs) {
			rest = (long long)got;
			break;
		}
	}
	if (rc < 0 && !feof(stdin)) {
		fprintf(stderr, "t-mbs: stdin: %s\n", err);
		return 1;
	}
	printf("records %lld rest %lld\n", records, rest);
	return 0;
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, "t-mbs [unfinished path | records]");
	if (argc == 3 && strcmp(argv[1], "unfinished") == 0) {
		unfinished_writer(argv[2]);
		return 0;
	}
	if (argc == 2 && strcmp(argv[1], "records") == 0)
		return count_records();
	conversions();
	quoting();
	keys_and_nesting();
	linear_keys();
	if (failures)
		return 1;
	printf("t-mbs: all checks passed\n");
	return 0;
}
