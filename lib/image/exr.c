/* exr.c - OpenEXR through the OpenEXR Core C library (openexr.h).
 *
 * The file is read and written through our own pread/pwrite callbacks, so
 * that the library's error messages reach one place (struct stream) and end
 * in a single "path: reason" line instead of the library's own prints.
 *
 * EXR stores channels sorted by name; a reader returns them in that order,
 * and a writer keeps the caller's order in memory and maps each file channel
 * to its column by name.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <libdeflate.h>
#include <openexr.h>

#include "core/mb-core.h"
#include "image/mb-image.h"

struct stream {
	int fd;
	const char *path;
	char msg[256]; /* the first error the library reported */
};

static void
on_error(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
	void *user = NULL;
	if (exr_get_user_data(ctxt, &user) != EXR_ERR_SUCCESS || !user)
		return;
	struct stream *s = user;
	if (s->msg[0])
		return;
	snprintf(s->msg, sizeof s->msg, "%s", msg ? msg : exr_get_default_error_message(code));
	for (char *p = s->msg; *p; p++)
		if (*p == '\n' || *p == '\r')
			*p = ' ';
}

static int64_t
stream_read(exr_const_context_t ctxt, void *user, void *buf, uint64_t size, uint64_t offset,
	exr_stream_error_func_ptr_t error_cb)
{
	struct stream *s = user;
	uint64_t done = 0;
	while (done < size) {
		ssize_t n = pread(s->fd, (char *)buf + done, size - done, (off_t)(offset + done));
		if (n < 0 && errno == EINTR)
			continue;
		if (n < 0) {
			error_cb(ctxt, EXR_ERR_READ_IO, "read error: %s", strerror(errno));
			return -1;
		}
		if (n == 0)
			break;
		done += (uint64_t)n;
	}
	return (int64_t)done;
}

static int64_t
stream_size(exr_const_context_t ctxt, void *user)
{
	(void)ctxt;
	struct stream *s = user;
	struct stat st;
	if (fstat(s->fd, &st) != 0)
		return -1;
	return (int64_t)st.st_size;
}

static int64_t
stream_write(exr_const_context_t ctxt, void *user, const void *buf, uint64_t size, uint64_t offset,
	exr_stream_error_func_ptr_t error_cb)
{
	struct stream *s = user;
	uint64_t done = 0;
	while (done < size) {
		ssize_t n = pwrite(
			s->fd, (const char *)buf + done, size - done, (off_t)(offset + done));
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0) {
			error_cb(ctxt, EXR_ERR_WRITE_IO, "write error: %s",
				n < 0 ? strerror(errno) : "no space");
			return -1;
		}
		done += (uint64_t)n;
	}
	return (int64_t)done;
}

/* The library's own allocations (chunk table, packed and unpacked chunk
 * buffers) under mb's ceiling: over it the library is refused, reports
 * out of memory, and the file is named in the one error line. */
static void *
library_alloc(size_t n)
{
	size_t limit = mb_mem_limit();
	return limit && n > limit ? NULL : malloc(n);
}

static exr_context_initializer_t
initializer(struct stream *s, int writing)
{
	exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
	init.alloc_fn = library_alloc;
	init.free_fn = free;
	init.error_handler_fn = on_error;
	init.user_data = s;
	if (writing) {
		init.write_fn = stream_write;
	} else {
		init.read_fn = stream_read;
		init.size_fn = stream_size;
		/* a damaged file is an error, not something to patch up */
		init.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;
	}
	init.max_image_width = init.max_image_height = MB_IMAGE_MAX_DIM;
	init.max_tile_width = init.max_tile_height = MB_IMAGE_MAX_DIM;
	return init;
}

/* ---- reading ---- */

struct reader {
	struct stream s;
	exr_context_t ctx;
	exr_decode_pipeline_t decode;
	int have_decode;
	struct mb_image *img;
	int held;      /* rows of pixels allocated so far */
	uint64_t size; /* of the file */
};

/* what the load holds, released: in a process that goes on after a death
 * (the fuzz harness, tests/fuzz/fuzz.c) nothing else would */
static void
read_release(struct reader *r)
{
	if (r->have_decode)
		exr_decoding_destroy(r->ctx, &r->decode);
	r->have_decode = 0;
	if (r->ctx)
		exr_finish(&r->ctx);
	r->ctx = NULL;
	if (r->s.fd >= 0)
		close(r->s.fd);
	r->s.fd = -1;
	if (r->img)
		mb_image_free(r->img);
	r->img = NULL;
}

static _Noreturn void
read_fail(struct reader *r, exr_result_t rc, const char *what)
{
	char msg[320];
	if (rc != EXR_ERR_SUCCESS)
		snprintf(msg, sizeof msg, "%s%s%s", what, what[0] ? ": " : "",
			r->s.msg[0] ? r->s.msg : exr_get_default_error_message(rc));
	else
		snprintf(msg, sizeof msg, "%s", what);
	read_release(r);
	mb_die("%s: %s", r->s.path, msg);
}

/* Decodes one chunk into the image; x0, y0 its pixel origin in the image. */
static void
decode_chunk(struct reader *r, const exr_chunk_info_t *cinfo, int x0, int y0)
{
	exr_result_t rc;
	struct mb_image *img = r->img;
	rc = r->have_decode ? exr_decoding_update(r->ctx, 0, cinfo, &r->decode)
			    : exr_decoding_initialize(r->ctx, 0, cinfo, &r->decode);
	if (rc != EXR_ERR_SUCCESS)
		read_fail(r, rc, "cannot decode");
	r->have_decode = 1;
	if (r->decode.channel_count != img->channels)
		read_fail(r, EXR_ERR_SUCCESS, "chunk channel count differs from the header");
	if (x0 < 0 || y0 < 0 || cinfo->width < 0 || cinfo->height < 0 ||
		x0 + cinfo->width > img->width || y0 + cinfo->height > img->height)
		read_fail(r, EXR_ERR_SUCCESS, "chunk outside the data window");
	mb_image_hold_rows(img, &r->held, y0 + cinfo->height);
	size_t stride = (size_t)img->channels * sizeof(float);
	for (int c = 0; c < r->decode.channel_count; c++) {
		exr_coding_channel_info_t *ch = &r->decode.channels[c];
		/* chunk channels come in channel-list order, as do ours */
		if (strcmp(ch->channel_name, img->names[c]) != 0)
			read_fail(r, EXR_ERR_SUCCESS, "chunk channels differ from the header");
		float *dst = img->pixels +
			((size_t)y0 * (size_t)img->width + (size_t)x0) * (size_t)img->channels +
			(size_t)c;
		ch->decode_to_ptr = (uint8_t *)dst;
		ch->user_pixel_stride = (int32_t)stride;
		ch->user_line_stride = (int32_t)(stride * (size_t)img->width);
		ch->user_data_type = EXR_PIXEL_FLOAT;
		ch->user_bytes_per_element = 4;
	}
	rc = exr_decoding_choose_default_routines(r->ctx, 0, &r->decode);
	if (rc != EXR_ERR_SUCCESS)
		read_fail(r, rc, "cannot decode");
	rc = exr_decoding_run(r->ctx, 0, &r->decode);
	if (rc == EXR_ERR_FEATURE_NOT_IMPLEMENTED)
		read_fail(r, rc, "compression not supported by the OpenEXR Core library");
	if (rc != EXR_ERR_SUCCESS)
		read_fail(r, rc, "corrupt or truncated pixel data");
}

/* The most a chunk's packed bytes can decode to, by compression: RLE repeats
 * a byte 128 times from 2; ZIP is deflate (1032:1 at best), PXR24 deflate
 * over 3 bytes of every 4; B44A packs a flat 4 x 4 block of halves (32
 * bytes) into 3; PIZ's Huffman coder has a run code: 8 bits for up to 255
 * repeats of a 16-bit value, past 400:1; DWA and what a later library adds
 * are allowed 2^16, with the memory ceiling behind them. */
static double
max_ratio(exr_compression_t comp)
{
	switch (comp) {
	case EXR_COMPRESSION_NONE: return 1;
	case EXR_COMPRESSION_RLE: return 64;
	case EXR_COMPRESSION_ZIPS:
	case EXR_COMPRESSION_ZIP: return 1032;
	case EXR_COMPRESSION_PXR24: return 1032 * 4.0 / 3;
	case EXR_COMPRESSION_B44:
	case EXR_COMPRESSION_B44A: return 11;
	case EXR_COMPRESSION_PIZ: return 1024;
	default: return 65536;
	}
}

/* Pass 0 checks each chunk of level 0 against the file (in it, its claim
 * within what its bytes can decode to, all of them within what the file
 * can) and allocates nothing; pass 1 decodes them, rows allocated as they
 * arrive. */
static void
read_chunks(struct reader *r, exr_storage_t storage, const exr_attr_box2i_t *dw,
	exr_compression_t comp, int pass)
{
	exr_result_t rc;
	double ratio = max_ratio(comp), total = 0;
	long long width = (long long)dw->max.x - dw->min.x + 1,
		  height = (long long)dw->max.y - dw->min.y + 1, n = 0;
	int32_t lines = 0;
	uint32_t tw = 0, th = 0;
	if (storage == EXR_STORAGE_SCANLINE) {
		if ((rc = exr_get_scanlines_per_chunk(r->ctx, 0, &lines)) != EXR_ERR_SUCCESS)
			read_fail(r, rc, "");
		if (lines < 1)
			read_fail(r, EXR_ERR_SUCCESS, "bad scanlines per chunk");
	} else {
		exr_tile_level_mode_t level;
		exr_tile_round_mode_t round;
		if ((rc = exr_get_tile_descriptor(r->ctx, 0, &tw, &th, &level, &round)) !=
			EXR_ERR_SUCCESS)
			read_fail(r, rc, "");
		if (tw < 1 || th < 1)
			read_fail(r, EXR_ERR_SUCCESS, "bad tile size");
	}
	/* level 0 is the full image whatever the mipmap mode */
	long long ntx = tw ? (width + tw - 1) / tw : 1;
	long long nty = tw ? (height + th - 1) / th : (height + lines - 1) / lines;
	for (long long ty = 0; ty < nty; ty++)
		for (long long tx = 0; tx < ntx; tx++) {
			exr_chunk_info_t cinfo;
			if (storage == EXR_STORAGE_SCANLINE)
				rc = exr_read_scanline_chunk_info(
					r->ctx, 0, (int)(dw->min.y + ty * lines), &cinfo);
			else
				rc = exr_read_tile_chunk_info(
					r->ctx, 0, (int)tx, (int)ty, 0, 0, &cinfo);
			if (rc != EXR_ERR_SUCCESS)
				read_fail(r, rc, "corrupt or truncated file");
			if (pass == 1) {
				if (storage == EXR_STORAGE_SCANLINE)
					decode_chunk(
						r, &cinfo, 0, (int)(cinfo.start_y - dw->min.y));
				else
					decode_chunk(r, &cinfo, (int)(tx * tw), (int)(ty * th));
				continue;
			}
			char msg[200];
			if (cinfo.data_offset > r->size ||
				cinfo.packed_size > r->size - cinfo.data_offset) {
				snprintf(msg, sizeof msg,
					"chunk %lld lies beyond the end of the file", n);
				read_fail(r, EXR_ERR_SUCCESS, msg);
			}
			/* 256: a compressed stream's own header and end */
			if ((double)cinfo.unpacked_size > ratio * (double)cinfo.packed_size + 256) {
				snprintf(msg, sizeof msg,
					"chunk %lld claims %llu bytes from %llu (compression %d "
					"expands at most %g:1)",
					n, (unsigned long long)cinfo.unpacked_size,
					(unsigned long long)cinfo.packed_size, (int)comp, ratio);
				read_fail(r, EXR_ERR_SUCCESS, msg);
			}
			total += (double)cinfo.unpacked_size;
			n++;
		}
	if (pass == 0 && total > ratio * (double)r->size + 256.0 * (double)n) {
		char msg[200];
		snprintf(msg, sizeof msg,
			"%.0f bytes of pixels cannot come from a file of %llu bytes (compression "
			"%d "
			"expands at most %g:1)",
			total, (unsigned long long)r->size, (int)comp, ratio);
		read_fail(r, EXR_ERR_SUCCESS, msg);
	}
}

/* a string attribute of the first part, copied; NULL when absent (looked
 * up by index: a lookup by a name not there would report an error) */
static char *
string_attr(exr_const_context_t ctx, const char *name)
{
	int32_t n = 0;
	if (exr_get_attribute_count(ctx, 0, &n) != EXR_ERR_SUCCESS)
		return NULL;
	for (int32_t i = 0; i < n; i++) {
		const exr_attribute_t *a;
		if (exr_get_attribute_by_index(ctx, 0, EXR_ATTR_LIST_FILE_ORDER, i, &a) !=
				EXR_ERR_SUCCESS ||
			strcmp(a->name, name) || a->type != EXR_ATTR_STRING || !a->string ||
			a->string->length < 0)
			continue;
		char *s = mb_malloc((size_t)a->string->length + 1);
		memcpy(s, a->string->str, (size_t)a->string->length);
		s[a->string->length] = 0;
		return s;
	}
	return NULL;
}

void
mb_exr_load(const char *path, struct mb_image *img)
{
	struct reader r;
	memset(&r, 0, sizeof r);
	r.s.path = path;
	r.s.fd = open(path, O_RDONLY);
	if (r.s.fd < 0)
		mb_die("%s:", path);
	exr_context_initializer_t init = initializer(&r.s, 0);
	exr_result_t rc = exr_start_read(&r.ctx, path, &init);
	if (rc != EXR_ERR_SUCCESS) {
		r.ctx = NULL;
		read_fail(&r, rc, "not a readable OpenEXR file");
	}
	exr_storage_t storage;
	if ((rc = exr_get_storage(r.ctx, 0, &storage)) != EXR_ERR_SUCCESS)
		read_fail(&r, rc, "");
	if (storage != EXR_STORAGE_SCANLINE && storage != EXR_STORAGE_TILED)
		read_fail(&r, EXR_ERR_SUCCESS, "deep OpenEXR images are not supported");
	exr_attr_box2i_t dw;
	if ((rc = exr_get_data_window(r.ctx, 0, &dw)) != EXR_ERR_SUCCESS)
		read_fail(&r, rc, "");
	long long width = (long long)dw.max.x - dw.min.x + 1,
		  height = (long long)dw.max.y - dw.min.y + 1;
	const exr_attr_chlist_t *chlist;
	if ((rc = exr_get_channels(r.ctx, 0, &chlist)) != EXR_ERR_SUCCESS)
		read_fail(&r, rc, "");
	int nch = chlist->num_channels;
	char why[128];
	if (mb_image_size_check(width, height, nch, why, sizeof why))
		read_fail(&r, EXR_ERR_SUCCESS, why);
	int all_half = 1;
	for (int c = 0; c < nch; c++) {
		const exr_attr_chlist_entry_t *e = &chlist->entries[c];
		if (e->x_sampling != 1 || e->y_sampling != 1) {
			char msg[128];
			snprintf(msg, sizeof msg,
				"channel %.40s is subsampled (%d x %d), not supported", e->name.str,
				e->x_sampling, e->y_sampling);
			read_fail(&r, EXR_ERR_SUCCESS, msg);
		}
		if (e->pixel_type != EXR_PIXEL_HALF)
			all_half = 0;
	}
	/* Core 3.1 loses all but the first float or uint channel of a B44 file
	 * (measured against OpenImageIO in tests/image.test): refuse such files
	 * rather than return wrong pixels */
	exr_compression_t comp;
	if ((rc = exr_get_compression(r.ctx, 0, &comp)) != EXR_ERR_SUCCESS)
		read_fail(&r, rc, "");
	int major = 0, minor = 0, patch = 0;
	const char *extra;
	exr_get_library_version(&major, &minor, &patch, &extra);
	if ((comp == EXR_COMPRESSION_B44 || comp == EXR_COMPRESSION_B44A) && !all_half &&
		major * 100 + minor <= 301)
		read_fail(&r, EXR_ERR_SUCCESS,
			"B44 compression with float or uint channels is "
			"misread by this OpenEXR Core library; convert the file to another "
			"compression");
	/* names from the channel list, which the library keeps sorted */
	const char **names = mb_calloc((size_t)nch, sizeof *names);
	for (int c = 0; c < nch; c++)
		names[c] = chlist->entries[c].name.str;
	mb_image_alloc_names(img, (int)width, (int)height, nch, names);
	free(names);
	r.img = img;
	img->bits = all_half ? 16 : 32;
	img->history = string_attr(r.ctx, "mbHistory");
	img->software = string_attr(r.ctx, "software");
	struct stat st;
	if (fstat(r.s.fd, &st) != 0)
		read_fail(&r, EXR_ERR_SUCCESS, strerror(errno));
	r.size = (uint64_t)st.st_size;
	/* the offset table, 8 bytes a chunk, comes before any pixel: a header
	 * whose table cannot be in the file is refused before the library
	 * allocates the table */
	int32_t chunks;
	if ((rc = exr_get_chunk_count(r.ctx, 0, &chunks)) != EXR_ERR_SUCCESS)
		read_fail(&r, rc, "");
	if (chunks < 1 || (uint64_t)chunks > r.size / 8) {
		char msg[160];
		snprintf(msg, sizeof msg, "a table of %d chunks cannot fit in a file of %llu bytes",
			chunks, (unsigned long long)r.size);
		read_fail(&r, EXR_ERR_SUCCESS, msg);
	}
	/* every chunk's claim checked against its bytes, then the pixels,
	 * allocated as the chunks are decoded */
	read_chunks(&r, storage, &dw, comp, 0);
	/* over the ceiling: released first, then mb_mem_admit's message */
	size_t limit = mb_mem_limit();
	if (limit && mb_image_bytes(img) > limit) {
		size_t bytes = mb_image_bytes(img);
		read_release(&r);
		mb_mem_admit(bytes);
	}
	read_chunks(&r, storage, &dw, comp, 1);
	if (r.have_decode)
		exr_decoding_destroy(r.ctx, &r.decode);
	exr_finish(&r.ctx);
	close(r.s.fd);
}

/* ---- writing ---- */

/* Chunks are compressed on up to threads threads, a block of them at a
 * time, and written in order by the caller's thread: each chunk's bytes do
 * not depend on the others', so the file is the same for any count. */
struct mb_image_backend {
	struct stream s;
	char *tmp, *path;
	exr_context_t ctx;
	exr_encode_pipeline_t *encode; /* one per chunk of a block */
	exr_result_t *rc;              /* of each chunk's encoding */
	int zip;                       /* ZIP chunks compressed here (zip_chunk) */
	unsigned char **zbuf;          /* each chunk's compressed bytes (zip) */
	size_t *zcap, *zbytes;
	int slots;       /* chunks a block (a row of tiles when tiled) */
	int have_encode; /* pipelines initialised */
	int threads;
	int width, height, channels;
	int tiled, tile, uint_out;
	int lines;      /* rows per chunk (scanline) or tile height */
	int block_lines; /* rows a block holds: slots chunks, or a row of tiles */
	int *column;    /* file channel i is column column[i] of the caller's rows */
	float *block;   /* block_lines rows, caller's layout */
	int block_rows; /* rows held in block */
	int y;          /* first row of block */
};

static _Noreturn void
write_fail(struct mb_image_backend *b, exr_result_t rc, const char *what)
{
	char msg[320];
	snprintf(msg, sizeof msg, "%s: %s", what,
		b->s.msg[0] ? b->s.msg : exr_get_default_error_message(rc));
	char path[4096];
	snprintf(path, sizeof path, "%s", b->path);
	mb_exr_close(b, 0);
	mb_die("%s: %s", path, msg);
}

static int
valid_name(const char *name)
{
	size_t n = strlen(name);
	return n > 0 && n < 256;
}

/* What every file says of itself: Rec. 709 primaries and D65 white (linear
 * sRGB, the colour space of every RGB mb computes), the software, and the
 * caller's history (the stream's command lines) when given. */
static void
write_metadata(struct mb_image_backend *b, int part, const struct mb_image_opts *opts)
{
	static const exr_attr_chromaticities_t rec709 = { 0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f,
		0.3127f, 0.3290f };
	exr_result_t rc = exr_attr_set_chromaticities(b->ctx, part, "chromaticities", &rec709);
	if (rc == EXR_ERR_SUCCESS)
		rc = exr_attr_set_string(b->ctx, part, "software", "mb " MB_VERSION);
	if (rc == EXR_ERR_SUCCESS && opts->history && *opts->history)
		rc = exr_attr_set_string(b->ctx, part, "mbHistory", opts->history);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot set the header's attributes");
}

struct mb_image_backend *
mb_exr_open(const char *tmp, const char *path, int width, int height, int channels,
	const char *const *names, const struct mb_image_opts *opts)
{
	for (int c = 0; c < channels; c++) {
		if (!valid_name(names[c]))
			mb_die("%s: channel name '%.40s' must have 1 to 255 characters", path,
				names[c]);
		for (int d = 0; d < c; d++)
			if (strcmp(names[c], names[d]) == 0)
				mb_die("%s: channel name '%s' given twice", path, names[c]);
	}
	exr_compression_t comp;
	switch (opts->compression) {
	case 0:
	case 1: comp = EXR_COMPRESSION_ZIP; break;
	case 2: comp = EXR_COMPRESSION_PIZ; break;
	case MB_IMAGE_NO_COMPRESSION: comp = EXR_COMPRESSION_NONE; break;
	default: mb_die("%s: unknown EXR compression %d", path, opts->compression);
	}
	exr_pixel_type_t type = EXR_PIXEL_FLOAT;
	if (opts->uint_channels)
		type = EXR_PIXEL_UINT;
	else if (opts->bits == 16)
		type = EXR_PIXEL_HALF;
	else if (opts->bits != 0 && opts->bits != 32)
		mb_die("%s: EXR samples are 16 (half) or 32 (float) bits, not %d", path,
			opts->bits);

	struct mb_image_backend *b = mb_calloc(1, sizeof *b);
	b->tmp = mb_strdup(tmp);
	b->path = mb_strdup(path);
	b->s.path = b->path;
	b->width = width;
	b->height = height;
	b->channels = channels;
	b->tiled = opts->tiled != 0;
	b->tile = 64;
	b->uint_out = type == EXR_PIXEL_UINT;
	b->s.fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC, 0666);
	if (b->s.fd < 0) {
		int saved = errno;
		free(b->tmp);
		free(b->path);
		free(b);
		errno = saved;
		mb_die("%s:", tmp);
	}
	exr_context_initializer_t init = initializer(&b->s, 1);
	exr_result_t rc = exr_start_write(&b->ctx, tmp, EXR_WRITE_FILE_DIRECTLY, &init);
	if (rc != EXR_ERR_SUCCESS) {
		b->ctx = NULL;
		write_fail(b, rc, "cannot start the file");
	}
	int part;
	rc = exr_add_part(b->ctx, NULL, b->tiled ? EXR_STORAGE_TILED : EXR_STORAGE_SCANLINE, &part);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot add a part");
	rc = exr_initialize_required_attr_simple(b->ctx, part, width, height, comp);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot set the header");
	/* zlib level 4, not the library's 6: mb-maps's maps of 1M texels took
	 * 3.0 s of processor time instead of 4.2 (4.1% larger; level 1 was no
	 * faster and 8.5% larger) */
	if (comp == EXR_COMPRESSION_ZIP &&
		(rc = exr_set_zip_compression_level(b->ctx, part, 4)) != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot set the ZIP level");
	b->zip = comp == EXR_COMPRESSION_ZIP;
	int long_names = 0;
	for (int c = 0; c < channels; c++)
		if (strlen(names[c]) > 31)
			long_names = 1;
	if (long_names && (rc = exr_set_longname_support(b->ctx, 1)) != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot use long channel names");
	for (int c = 0; c < channels; c++) {
		/* pLinear 0: the values are linear light (the flag marks data that
		 * is already perceptually uniform, log-like, for lossy codecs) */
		rc = exr_add_channel(
			b->ctx, part, names[c], type, EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1);
		if (rc != EXR_ERR_SUCCESS)
			write_fail(b, rc, "cannot add a channel");
	}
	write_metadata(b, part, opts);
	if (b->tiled) {
		rc = exr_set_tile_descriptor(b->ctx, part, (uint32_t)b->tile, (uint32_t)b->tile,
			EXR_TILE_ONE_LEVEL, EXR_TILE_ROUND_DOWN);
		if (rc != EXR_ERR_SUCCESS)
			write_fail(b, rc, "cannot set the tiling");
	}
	rc = exr_write_header(b->ctx);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot write the header");
	if (b->tiled) {
		b->lines = b->tile;
	} else {
		int32_t lines;
		rc = exr_get_scanlines_per_chunk(b->ctx, part, &lines);
		if (rc != EXR_ERR_SUCCESS)
			write_fail(b, rc, "cannot size the chunks");
		b->lines = lines;
	}
	/* the file's channel list is sorted: find each one's column by name */
	const exr_attr_chlist_t *chlist;
	rc = exr_get_channels(b->ctx, part, &chlist);
	if (rc != EXR_ERR_SUCCESS || chlist->num_channels != channels)
		write_fail(b, rc, "channel list");
	b->column = mb_calloc((size_t)channels, sizeof *b->column);
	for (int i = 0; i < channels; i++) {
		b->column[i] = -1;
		for (int c = 0; c < channels; c++)
			if (strcmp(chlist->entries[i].name.str, names[c]) == 0)
				b->column[i] = c;
		if (b->column[i] < 0)
			write_fail(b, EXR_ERR_UNKNOWN, "channel list");
	}
	b->threads = opts->threads > 1 ? opts->threads : 1;
	if (b->tiled) {
		b->slots = (width + b->tile - 1) / b->tile;
		b->block_lines = b->tile;
	} else {
		/* four chunks a thread: enough work a block for each thread */
		b->slots = b->threads > 1 ? 4 * b->threads : 1;
		b->block_lines = b->slots * b->lines;
	}
	b->encode = mb_calloc((size_t)b->slots, sizeof *b->encode);
	b->rc = mb_calloc((size_t)b->slots, sizeof *b->rc);
	b->zbuf = mb_calloc((size_t)b->slots, sizeof *b->zbuf);
	b->zcap = mb_calloc((size_t)b->slots, sizeof *b->zcap);
	b->zbytes = mb_calloc((size_t)b->slots, sizeof *b->zbytes);
	b->block = mb_mallocarray(
		(size_t)b->block_lines * (size_t)width, (size_t)channels * sizeof(float));
	return b;
}

/* Prepares pipeline k for one chunk whose pixels start at data, rows of
 * the block's full width: packing and compression only, the writing left
 * to write_chunk (so no ordering wait either). */
static void
prepare_chunk(struct mb_image_backend *b, int k, const exr_chunk_info_t *cinfo, const void *data)
{
	exr_encode_pipeline_t *e = &b->encode[k];
	exr_result_t rc = b->have_encode > k ? exr_encoding_update(b->ctx, 0, cinfo, e)
					     : exr_encoding_initialize(b->ctx, 0, cinfo, e);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot encode");
	if (b->have_encode <= k)
		b->have_encode = k + 1;
	size_t stride = (size_t)b->channels * 4;
	for (int i = 0; i < e->channel_count; i++) {
		exr_coding_channel_info_t *ch = &e->channels[i];
		ch->encode_from_ptr = (const uint8_t *)data + (size_t)b->column[i] * 4;
		ch->user_pixel_stride = (int32_t)stride;
		ch->user_line_stride = (int32_t)(stride * (size_t)b->width);
		ch->user_data_type = b->uint_out ? EXR_PIXEL_UINT : EXR_PIXEL_FLOAT;
		ch->user_bytes_per_element = 4;
	}
	rc = exr_encoding_choose_default_routines(b->ctx, 0, e);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot encode");
	e->yield_until_ready_fn = NULL;
	e->write_fn = NULL;
	if (b->zip)
		e->compress_fn = NULL; /* packed only: zip_chunk compresses */
}

/*
 * EXR's ZIP compression of a packed chunk (OpenEXR's file layout: the
 * bytes split into those at even and those at odd offsets, one half after
 * the other, then each byte replaced by its difference from the one before
 * plus 128, modulo 256, then one zlib stream), by libdeflate rather than
 * the OpenEXR library's zlib: the same format, level 4 as before (callgrind
 * on mb-hdr's 1600 x 1200 RGB float merge, the whole EXR writing: 0.90 G
 * instructions instead of 1.65 G, the file 13% smaller).
 * A chunk that does not shrink is stored as it is, as the format says.
 */
struct zip_scratch {
	struct libdeflate_compressor *z;
	unsigned char *tmp;
	size_t cap;
};

static void *
zip_scratch_new(void *ctx)
{
	(void)ctx;
	struct zip_scratch *zs = mb_calloc(1, sizeof *zs);
	zs->z = libdeflate_alloc_compressor(4);
	if (!zs->z)
		mb_die("cannot make a deflate compressor: out of memory");
	return zs;
}

static void
zip_scratch_free(void *p)
{
	struct zip_scratch *zs = p;
	libdeflate_free_compressor(zs->z);
	free(zs->tmp);
	free(zs);
}

static void
zip_chunk(struct mb_image_backend *b, int k, struct zip_scratch *zs)
{
	const exr_encode_pipeline_t *e = &b->encode[k];
	const unsigned char *in = e->packed_buffer;
	size_t n = (size_t)e->packed_bytes, half = (n + 1) / 2;
	if (zs->cap < n) {
		free(zs->tmp);
		zs->tmp = mb_malloc(n);
		zs->cap = n;
	}
	/* the halves and the differences in one pass, each byte from the
	 * packed ones (no dependence from one byte to the next) */
	unsigned char *t = zs->tmp;
	if (n)
		t[0] = in[0];
	for (size_t i = 1; i < half; i++)
		t[i] = (unsigned char)(in[2 * i] - in[2 * i - 2] + 128);
	if (n > 1)
		t[half] = (unsigned char)(in[1] - in[2 * half - 2] + 128);
	for (size_t i = 1; i < n / 2; i++)
		t[half + i] = (unsigned char)(in[2 * i + 1] - in[2 * i - 1] + 128);
	size_t bound = libdeflate_zlib_compress_bound(zs->z, n);
	if (b->zcap[k] < bound) {
		free(b->zbuf[k]);
		b->zbuf[k] = mb_malloc(bound);
		b->zcap[k] = bound;
	}
	size_t got = libdeflate_zlib_compress(zs->z, t, n, b->zbuf[k], bound);
	if (got == 0 || got >= n) {
		memcpy(b->zbuf[k], in, n);
		got = n;
	}
	b->zbytes[k] = got;
}

static void
encode_block(void *ctx, int k, void *scratch)
{
	struct mb_image_backend *b = ctx;
	b->rc[k] = exr_encoding_run(b->ctx, 0, &b->encode[k]);
	if (b->zip && b->rc[k] == EXR_ERR_SUCCESS && b->encode[k].packed_bytes > 0)
		zip_chunk(b, k, scratch);
}

/* The compressed chunk of pipeline k to the file, in the file's order. */
static void
write_chunk(struct mb_image_backend *b, int k)
{
	exr_encode_pipeline_t *e = &b->encode[k];
	if (b->rc[k] != EXR_ERR_SUCCESS)
		write_fail(b, b->rc[k], "cannot write pixels");
	const void *data = b->zip ? b->zbuf[k] : e->compressed_buffer;
	uint64_t bytes = b->zip ? b->zbytes[k] : e->compressed_bytes;
	exr_result_t rc = b->tiled
		? exr_write_tile_chunk(b->ctx, 0, e->chunk.start_x, e->chunk.start_y,
			  e->chunk.level_x, e->chunk.level_y, data, bytes)
		: exr_write_scanline_chunk(b->ctx, 0, e->chunk.start_y, data, bytes);
	if (rc != EXR_ERR_SUCCESS)
		write_fail(b, rc, "cannot write pixels");
}

static void
flush_block(struct mb_image_backend *b)
{
	exr_result_t rc;
	exr_chunk_info_t cinfo;
	if (b->block_rows == 0)
		return;
	int n = 0;
	if (!b->tiled) {
		for (int r = 0; r < b->block_rows; r += b->lines, n++) {
			rc = exr_write_scanline_chunk_info(b->ctx, 0, b->y + r, &cinfo);
			if (rc != EXR_ERR_SUCCESS)
				write_fail(b, rc, "cannot write pixels");
			prepare_chunk(b, n, &cinfo,
				b->block + (size_t)r * (size_t)b->width * (size_t)b->channels);
		}
	} else {
		int ty = b->y / b->tile;
		for (int tx = 0; tx * b->tile < b->width; tx++, n++) {
			rc = exr_write_tile_chunk_info(b->ctx, 0, tx, ty, 0, 0, &cinfo);
			if (rc != EXR_ERR_SUCCESS)
				write_fail(b, rc, "cannot write tiles");
			const float *origin = b->block +
				(size_t)tx * (size_t)b->tile * (size_t)b->channels;
			prepare_chunk(b, n, &cinfo, origin);
		}
	}
	mb_run_blocks(&(struct mb_blocks){ .nblocks = n,
			      .run = encode_block,
			      .scratch_new = b->zip ? zip_scratch_new : NULL,
			      .scratch_free = b->zip ? zip_scratch_free : NULL,
			      .ctx = b },
		b->threads);
	for (int k = 0; k < n; k++)
		write_chunk(b, k);
	b->y += b->block_rows;
	b->block_rows = 0;
}

void
mb_exr_rows(struct mb_image_backend *b, const float *rows, int nrows)
{
	size_t row_floats = (size_t)b->width * (size_t)b->channels;
	for (int r = 0; r < nrows; r++) {
		float *dst = b->block + (size_t)b->block_rows * row_floats;
		const float *src = rows + (size_t)r * row_floats;
		if (b->uint_out) {
			/* UINT channels: round and clamp into the 32-bit range */
			uint32_t *u = (uint32_t *)(void *)dst;
			for (size_t i = 0; i < row_floats; i++) {
				double v = src[i];
				u[i] = !(v > 0)             ? 0
					: v >= 4294967295.0 ? UINT32_MAX
							    : (uint32_t)lround(v);
			}
		} else {
			memcpy(dst, src, row_floats * sizeof *dst);
		}
		b->block_rows++;
		if (b->block_rows == b->block_lines || b->y + b->block_rows == b->height)
			flush_block(b);
	}
}

void
mb_exr_close(struct mb_image_backend *b, int finish)
{
	for (int k = 0; k < b->have_encode; k++)
		exr_encoding_destroy(b->ctx, &b->encode[k]);
	b->have_encode = 0;
	exr_result_t rc = EXR_ERR_SUCCESS;
	if (b->ctx)
		rc = exr_finish(&b->ctx);
	int closed = b->s.fd >= 0 ? close(b->s.fd) : 0;
	b->s.fd = -1;
	if (finish && (rc != EXR_ERR_SUCCESS || closed != 0)) {
		unlink(b->tmp);
		mb_die("%s: cannot finish the file: %s", b->path,
			b->s.msg[0]                     ? b->s.msg
				: rc != EXR_ERR_SUCCESS ? exr_get_default_error_message(rc)
							: strerror(errno));
	}
	free(b->column);
	free(b->block);
	free(b->encode);
	free(b->rc);
	for (int k = 0; b->zbuf && k < b->slots; k++)
		free(b->zbuf[k]);
	free(b->zbuf);
	free(b->zcap);
	free(b->zbytes);
	free(b->tmp);
	free(b->path);
	free(b);
}
