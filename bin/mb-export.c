/* mb-export - a per-texel analytic fit (mbfit(5)) as files renderers load:
 * glTF 2.0, MaterialX OpenPBR, a Substance-style map folder.  The folder
 * is built as dir.tmp.PID and renamed into place whole. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mb.h"
#include "export/mb-export.h"

/* The fields of a fit stream: dies "src: ..." unless it is spatial, with
 * FIT=ggx and every field of mbfit(5) */
static void
fit_fields(struct mb_ggx_fields *f, const struct mbs_header *h, const char *src)
{
	if (!h->width || !h->height)
		mb_die("%s: not a spatial stream (no WIDTH and HEIGHT)", src);
	mb_ggx_find_fields(f, h, src);
}

static const char usage[] = "mb-export [-f gltf|mtlx|maps|all[,...]] [-s width_m[,height_m]] [-b "
			    "8|16] -o dir [fit.mbs]";

struct options {
	const char *dir, *input;
	int formats, bits;
	double size[2]; /* -s; 0: not given */
	int nsize;
};

static int
parse_formats(const char *arg)
{
	static const struct {
		const char *name;
		int bits;
	} known[] = { { "gltf", MB_EXPORT_GLTF }, { "mtlx", MB_EXPORT_MTLX },
		{ "maps", MB_EXPORT_MAPS },
		{ "all", MB_EXPORT_GLTF | MB_EXPORT_MTLX | MB_EXPORT_MAPS } };
	int formats = 0;
	char *list = mb_strdup(arg), *save = NULL;
	for (char *w = strtok_r(list, ",", &save); w; w = strtok_r(NULL, ",", &save)) {
		size_t i = 0;
		while (i < sizeof known / sizeof *known && strcmp(w, known[i].name) != 0)
			i++;
		if (i == sizeof known / sizeof *known)
			mb_usage_error("-f: unknown format '%s'", w);
		formats |= known[i].bits;
	}
	free(list);
	if (!formats)
		mb_usage_error("-f: no format given");
	return formats;
}

/* The quad's size: -s, else the fit's SAMPLE, else 0.1 m wide; a missing
 * height follows the texel grid's aspect. */
static void
quad_size(const struct options *o, const struct mbs_header *h, const char *src, double size[2])
{
	double aspect = (double)h->height / (double)h->width;
	if (o->nsize) {
		size[0] = o->size[0];
		size[1] = o->nsize > 1 ? o->size[1] : o->size[0] * aspect;
	} else if (mbs_get(h, "SAMPLE")) {
		mbs_need_reals(h, "SAMPLE", size, 2, src);
		if (!(size[0] > 0 && size[1] > 0 && size[0] <= 1e3 && size[1] <= 1e3))
			mb_die("%s: SAMPLE=%g,%g: not a size in metres", src, size[0], size[1]);
	} else {
		size[0] = 0.1;
		size[1] = 0.1 * aspect;
	}
}

/* the texels, checked, into the planes; chunks of rows at a time */
static void
read_texels(struct mbs_reader *r, struct mb_export *x)
{
	const struct mbs_header *h = mbs_reader_header(r);
	struct mb_ggx_fields f;
	struct mb_ggx t;
	size_t rs = h->record_size, chunk = (size_t)h->width, n;
	int64_t total = 0, want = (int64_t)h->width * h->height;
	fit_fields(&f, h, mbs_reader_name(r));
	unsigned char *buf = mb_mallocarray(chunk, rs);
	while ((n = mbs_read_chunk(r, buf, chunk))) {
		int64_t first = mbs_reader_index(r) - (int64_t)n;
		for (size_t i = 0; i < n; i++) {
			const char *msg = mb_ggx_get(&f, buf + i * rs, &t);
			if (msg)
				mbs_die_record_at(r, first + (int64_t)i + 1, "%s", msg);
			if (total++ < want)
				mb_export_put(x, &t);
		}
	}
	if (total != want)
		mb_die("%s: %lld records for %ldx%ld texels", mbs_reader_name(r), (long long)total,
			h->width, h->height);
	free(buf);
}

/* The finished folder into place.  An existing one (an earlier export) is
 * moved aside first and its files removed after; anything else found in
 * it is kept there, with a warning.  Signals wait until it is done: cut
 * between the renames, the old export would be left aside as dir.old.PID. */
static void
commit_dir(const char *tmp, const char *dir)
{
	struct stat st;
	char *old = NULL;
	mb_signals_hold(1);
	if (stat(dir, &st) == 0) {
		size_t len = strlen(dir) + 32;
		old = mb_malloc(len);
		snprintf(old, len, "%s.old.%ld", dir, (long)getpid());
		if (rename(dir, old) != 0)
			mb_die("%s: cannot move the old export aside:", dir);
	}
	if (rename(tmp, dir) != 0)
		mb_die("%s: cannot rename %s into place:", dir, tmp);
	for (int i = 0; mb_export_files[i]; i++) {
		char *p = mb_path_join(tmp, mb_export_files[i]);
		mb_tmpfile_release(p);
		free(p);
		if (old) {
			p = mb_path_join(old, mb_export_files[i]);
			if (remove(p) != 0 && errno != ENOENT)
				mb_warn("%s: cannot remove:", p);
			free(p);
		}
	}
	mb_tmpfile_release(tmp);
	if (old && rmdir(old) != 0)
		mb_warn("the old %s is kept as %s: it holds files mb-export did not write", dir,
			old);
	free(old);
	mb_signals_hold(0);
}

static void
run(const struct options *o)
{
	struct stat st;
	if (stat(o->dir, &st) == 0 && !S_ISDIR(st.st_mode))
		mb_die("%s: exists and is not a folder", o->dir);
	struct mbs_reader *r = mbs_open(o->input);
	const struct mbs_header *h = mbs_reader_header(r);
	struct mb_ggx_fields f;
	fit_fields(&f, h, mbs_reader_name(r)); /* before anything is made */
	/* the maps' history: the fit's, and this command */
	struct mbs_header hh;
	mbs_header_derive(&hh, h);
	char *history = mbs_history_text(&hh, MB_IMAGE_HISTORY_MAX);
	mbs_header_free(&hh);
	struct mb_export_opts eo = { .formats = o->formats, .bits = o->bits, .history = history };
	quad_size(o, h, mbs_reader_name(r), eo.size);
	char *tmp = mb_tmpfile_name(o->dir);
	if (mkdir(tmp, 0777) != 0)
		mb_die("%s:", tmp);
	struct mb_export *x = mb_export_open(tmp, (int)h->width, (int)h->height, &eo);
	read_texels(r, x);
	mb_export_finish(x, h);
	commit_dir(tmp, o->dir);
	free(tmp);
	free(history);
	mbs_close(r);
}

int
main(int argc, char **argv)
{
	struct options o = { .formats = MB_EXPORT_GLTF | MB_EXPORT_MTLX | MB_EXPORT_MAPS,
		.bits = 8 };
	int c;
	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "f:s:b:o:")) != -1) {
		switch (c) {
		case 'f': o.formats = parse_formats(optarg); break;
		case 's': o.nsize = mb_opt_reals(optarg, o.size, 2, 1e-6, 1e3, "-s"); break;
		case 'b': o.bits = (int)mb_opt_int(optarg, 8, 16, "-b"); break;
		case 'o': o.dir = optarg; break;
		default: mb_usage();
		}
	}
	if (o.bits != 8 && o.bits != 16)
		mb_usage_error("-b: %d: 8 or 16 bits", o.bits);
	if (!o.dir || !*o.dir)
		mb_usage_error("-o dir is required");
	o.input = mb_operand(argc, argv, "-", "one fit stream at most");
	run(&o);
	mb_close_stdout();
	return 0;
}
