/* mb-info - show what an mb stream or image is and how it was made. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"

static const char usage[] = "mb-info [-H] [-k key] [file ...]";

struct options {
	int header_only; /* -H: no pass over the records */
	const char *key; /* -k: print only this key's value */
	char **files;    /* the inputs (none: stdin) */
	int nfiles;
};

struct field_stats {
	double min, max, sum;
	size_t n, nan, inf;
};

static void
print_header(const struct mbs_header *h)
{
	/* The header exactly as a reader sees it, so it can be pasted into a
	 * text stream (mb-cat -T). */
	mbs_write_header(stdout, h);
}

static void
scan_records(struct mbs_reader *r)
{
	const struct mbs_header *h = &r->hdr;
	struct field_stats *st = mb_calloc(h->nfields, sizeof *st);
	size_t maxcount = 0;
	for (size_t f = 0; f < h->nfields; f++) {
		st[f].min = HUGE_VAL;
		st[f].max = -HUGE_VAL;
		if (h->fields[f].count > maxcount)
			maxcount = h->fields[f].count;
	}
	double *v = mb_mallocarray(maxcount, sizeof *v);
	const void *rec;
	while ((rec = mbs_read(r))) {
		for (size_t f = 0; f < h->nfields; f++) {
			const struct mbs_field *fd = &h->fields[f];
			mbs_get_f64(fd, rec, v);
			for (size_t i = 0; i < fd->count; i++) {
				if (isnan(v[i])) {
					st[f].nan++;
					continue;
				}
				if (isinf(v[i])) {
					st[f].inf++;
					continue;
				}
				if (v[i] < st[f].min)
					st[f].min = v[i];
				if (v[i] > st[f].max)
					st[f].max = v[i];
				st[f].sum += v[i];
				st[f].n++;
			}
		}
	}
	printf("records %lld\n", (long long)r->index);
	for (size_t f = 0; f < h->nfields; f++) {
		const struct mbs_field *fd = &h->fields[f];
		printf("field %s %s[%zu] offset %zu", fd->name, mbs_type_name(fd->type), fd->count,
			fd->offset);
		if (st[f].n)
			printf(" min %.9g max %.9g mean %.9g", st[f].min, st[f].max,
				st[f].sum / (double)st[f].n);
		else
			printf(" min - max - mean -");
		printf(" nan %zu inf %zu\n", st[f].nan, st[f].inf);
	}
	free(v);
	free(st);
}

/* An image (EXR, TIFF, RGBE): its size, what it says made it, and (not
 * with -H) each channel's figures as for a stream's fields. */
static void
info_image(const char *path, enum mb_image_format fmt, const struct options *o)
{
	static const char *const fmt_name[] = { "unknown", "exr", "tiff", "rgbe" };
	struct mb_image img;
	mb_image_load(path, &img);
	if (o->key) {
		char buf[32] = "";
		const char *v = NULL;
		if (!strcmp(o->key, "WIDTH") || !strcmp(o->key, "HEIGHT") ||
			!strcmp(o->key, "CHANNELS")) {
			snprintf(buf, sizeof buf, "%d",
				o->key[0] == 'W'           ? img.width
					: o->key[0] == 'H' ? img.height
							   : img.channels);
			v = buf;
		} else if (!strcmp(o->key, "SOFTWARE")) {
			v = img.software;
		} else if (!strcmp(o->key, "HISTORY")) {
			v = img.history;
		}
		if (!v)
			mb_die("%s: image has no %s", path, o->key);
		printf("%s\n", v);
		mb_image_free(&img);
		return;
	}
	printf("file %s image %s\nwidth %d\nheight %d\nchannels %d", path, fmt_name[fmt], img.width,
		img.height, img.channels);
	for (int c = 0; c < img.channels; c++)
		printf(" %s", img.names[c]);
	printf("\nbits %d\n", img.bits);
	if (img.software)
		printf("software %s\n", img.software);
	for (const char *p = img.history; p && *p;) {
		size_t n = strcspn(p, "\n");
		printf("history %.*s\n", (int)n, p);
		p += n + (p[n] == '\n');
	}
	for (int c = 0; !o->header_only && c < img.channels; c++) {
		struct field_stats st = { HUGE_VAL, -HUGE_VAL, 0, 0, 0, 0 };
		size_t n = (size_t)img.width * img.height;
		for (size_t i = 0; i < n; i++) {
			double v = img.pixels[i * img.channels + c];
			if (isnan(v)) {
				st.nan++;
			} else if (isinf(v)) {
				st.inf++;
			} else {
				st.min = v < st.min ? v : st.min;
				st.max = v > st.max ? v : st.max;
				st.sum += v;
				st.n++;
			}
		}
		printf("channel %s", img.names[c]);
		if (st.n)
			printf(" min %.9g max %.9g mean %.9g", st.min, st.max,
				st.sum / (double)st.n);
		else
			printf(" min - max - mean -");
		printf(" nan %zu inf %zu\n", st.nan, st.inf);
	}
	mb_image_free(&img);
}

static int
info_file(const char *path, const struct options *o)
{
	/* an image by its first bytes, unless named as a stream: a file
	 * called .mbs that is not one is a bad stream, whatever it holds */
	size_t n = strlen(path);
	int named_stream = n >= 4 && !strcmp(path + n - 4, ".mbs");
	enum mb_image_format fmt = strcmp(path, "-") && !named_stream
		? mb_image_format_by_magic(path)
		: MB_IMG_UNKNOWN;
	if (fmt != MB_IMG_UNKNOWN) {
		info_image(path, fmt, o);
		return 0;
	}
	struct mbs_reader *r = o->header_only || o->key ? mbs_open_header(path) : mbs_open(path);
	int status = 0;
	do {
		const struct mbs_header *h = &r->hdr;
		if (o->key) {
			const char *v = mbs_get(h, o->key);
			char buf[32];
			if (!v && strcmp(o->key, "COUNT") == 0 && h->count >= 0)
				snprintf(buf, sizeof buf, "%lld", (long long)h->count), v = buf;
			else if (!v && strcmp(o->key, "WIDTH") == 0 && h->width)
				snprintf(buf, sizeof buf, "%ld", h->width), v = buf;
			else if (!v && strcmp(o->key, "HEIGHT") == 0 && h->height)
				snprintf(buf, sizeof buf, "%ld", h->height), v = buf;
			if (!v)
				mb_die("%s: header has no %s", r->name, o->key);
			printf("%s\n", v);
		} else {
			if (r->nstream > 1)
				printf("\n");
			printf("file %s stream %d\n", r->name, r->nstream);
			print_header(h);
			printf("record_size %zu\n", h->record_size);
			if (!o->header_only)
				scan_records(r);
		}
		if (o->header_only || o->key)
			break; /* the header of the first stream is what was asked */
	} while (mbs_next_stream(r));
	mbs_close(r);
	return status;
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	while ((c = getopt(argc, argv, "Hk:")) != -1) {
		switch (c) {
		case 'H': o->header_only = 1; break;
		case 'k': o->key = optarg; break;
		default: mb_usage();
		}
	}
	o->files = mb_operands(argc, argv, 0, -1, NULL, &o->nfiles);
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	if (o.nfiles == 0)
		info_file("-", &o);
	for (int i = 0; i < o.nfiles; i++)
		info_file(o.files[i], &o);
	mb_close_stdout();
	return 0;
}
