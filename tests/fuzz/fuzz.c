/*
 * fuzz.c - the wrappers that let one process run input after input through
 * readers that die on bad input.  Linked with
 *   -Wl,--wrap=mb_die,--wrap=mb_warn,--wrap=mb_malloc,... (GNUmakefile, FUZZ_WRAP)
 * the library's calls to those functions come here: mb_die checks its
 * message and jumps back to fuzz_try, mb_warn is kept quiet, and what the
 * library allocates or opens while a harness runs is recorded, so that a
 * death releases it (a process that leaked a reader per input would run out
 * of descriptors within a second).  Memory libtiff or OpenEXR allocate
 * themselves is not seen here: the image readers release it before they
 * die (lib/image/tiff.c, exr.c), and the fuzzers check for leaks.
 */
#include <fcntl.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fuzz.h"
#include "image/mb-image.h"

void *__real_mb_malloc(size_t n);
void *__real_mb_calloc(size_t count, size_t size);
void *__real_mb_mallocarray(size_t count, size_t size);
void *__real_mb_realloc(void *p, size_t n);
void *__real_mb_reallocarray(void *p, size_t count, size_t size);
void *__real_mb_bigarray(size_t count, size_t size);
char *__real_mb_strdup(const char *s);
void __real_free(void *p);
FILE *__real_fopen(const char *path, const char *mode);
int __real_fclose(FILE *fp);

/* ---- blocks allocated while a harness runs: an open-addressed set ---- */
#define SLOTS (1u << 16)
#define TOMB ((void *)1)
static void *slot[SLOTS];
static unsigned used[SLOTS / 4 * 3]; /* slots ever filled since the last reset */
static size_t nused;
static int tracking;

static unsigned
hash(const void *p)
{
	uint64_t x = (uint64_t)(uintptr_t)p;
	x ^= x >> 33;
	x *= 0xff51afd7ed558ccdULL;
	x ^= x >> 33;
	return (unsigned)x & (SLOTS - 1);
}

static void
track(void *p)
{
	if (!tracking || !p || nused == sizeof used / sizeof used[0])
		return; /* a full set forgets: a leak, never a double free */
	unsigned h = hash(p);
	while (slot[h] && slot[h] != TOMB)
		h = (h + 1) & (SLOTS - 1);
	slot[h] = p;
	used[nused++] = h;
}

static void
untrack(const void *p)
{
	if (!nused || !p)
		return;
	for (unsigned h = hash(p); slot[h]; h = (h + 1) & (SLOTS - 1))
		if (slot[h] == p) {
			slot[h] = TOMB;
			return;
		}
}

/* free_them: release the blocks still held (after a death), else forget them */
static void
reset_blocks(int free_them)
{
	for (size_t i = 0; i < nused; i++) {
		void *p = slot[used[i]];
		if (free_them && p && p != TOMB)
			__real_free(p);
		slot[used[i]] = NULL;
	}
	nused = 0;
}

/* ---- streams opened while a harness runs ---- */
#define MAX_FILES 64
static FILE *files[MAX_FILES];

/* ---- descriptors open before the first harness ran ---- */
#define MAX_FD 1024
static unsigned char fd_before[MAX_FD];
static int fds_known;

static void
note_fds(void)
{
	for (int fd = 0; fd < MAX_FD; fd++)
		fd_before[fd] = fcntl(fd, F_GETFD) != -1;
	fds_known = 1;
}

static void
close_new_fds(void)
{
	for (int fd = 3; fd < MAX_FD; fd++)
		if (!fd_before[fd] && fcntl(fd, F_GETFD) != -1)
			close(fd);
}

/* ---- the wrappers ---- */
void *
__wrap_mb_malloc(size_t n)
{
	void *p = __real_mb_malloc(n);
	track(p);
	return p;
}
void *
__wrap_mb_calloc(size_t count, size_t size)
{
	void *p = __real_mb_calloc(count, size);
	track(p);
	return p;
}
void *
__wrap_mb_mallocarray(size_t count, size_t size)
{
	void *p = __real_mb_mallocarray(count, size);
	track(p);
	return p;
}
void *
__wrap_mb_realloc(void *p, size_t n)
{
	void *q = __real_mb_realloc(p, n);
	untrack(p);
	track(q);
	return q;
}
void *
__wrap_mb_reallocarray(void *p, size_t count, size_t size)
{
	void *q = __real_mb_reallocarray(p, count, size);
	untrack(p);
	track(q);
	return q;
}
void *
__wrap_mb_bigarray(size_t count, size_t size)
{
	void *p = __real_mb_bigarray(count, size);
	track(p);
	return p;
}
char *
__wrap_mb_strdup(const char *s)
{
	char *p = __real_mb_strdup(s);
	track(p);
	return p;
}
void
__wrap_free(void *p)
{
	untrack(p);
	__real_free(p);
}
FILE *
__wrap_fopen(const char *path, const char *mode)
{
	FILE *fp = __real_fopen(path, mode);
	for (int i = 0; fp && tracking && i < MAX_FILES; i++)
		if (!files[i]) {
			files[i] = fp;
			break;
		}
	return fp;
}
int
__wrap_fclose(FILE *fp)
{
	for (int i = 0; fp && i < MAX_FILES; i++)
		if (files[i] == fp)
			files[i] = NULL;
	return __real_fclose(fp);
}

static jmp_buf *active;
static const char *active_name;
static int verbose = -1;

static void
check_message(const char *msg)
{
	const char *why = NULL;
	if (strchr(msg, '\n'))
		why = "a message of more than one line";
	else if (!strncmp(msg, "internal error", 14))
		why = "an internal error";
	else if (active_name && !strstr(msg, active_name))
		why = "a message that does not name the input";
	if (why) {
		fprintf(stderr, "fuzz: %s: '%s'\n", why, msg);
		abort();
	}
}

_Noreturn void
__wrap_mb_die(const char *fmt, ...)
{
	char msg[4096];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(msg, sizeof msg, fmt, ap);
	va_end(ap);
	if (!active) {
		fprintf(stderr, "fuzz: death outside a harness: %s\n", msg);
		abort();
	}
	if (verbose)
		fprintf(stderr, "fuzz: died: %s\n", msg);
	check_message(msg);
	longjmp(*active, 1);
}

void
__wrap_mb_warn(const char *fmt, ...)
{
	char msg[4096];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(msg, sizeof msg, fmt, ap);
	va_end(ap);
	if (verbose)
		fprintf(stderr, "fuzz: warning: %s\n", msg);
}

int
fuzz_try(void (*fn)(void *), void *arg, const char *name)
{
	jmp_buf here;
	if (verbose < 0) {
		const char *v = getenv("MB_FUZZ_VERBOSE");
		verbose = v && *v && strcmp(v, "0") != 0;
	}
	if (!fds_known)
		note_fds();
	active = &here;
	active_name = name;
	tracking = 1;
	int died = setjmp(here);
	if (!died)
		fn(arg);
	tracking = 0;
	active = NULL;
	if (died) {
		for (int i = 0; i < MAX_FILES; i++)
			if (files[i]) {
				__real_fclose(files[i]);
				files[i] = NULL;
			}
		close_new_fds();
	}
	reset_blocks(died);
	return died;
}

const char *
fuzz_file(const uint8_t *data, size_t size, const char *stem_ext)
{
	static char path[4096];
	if (!path[0]) {
		const char *dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : getenv("TMPDIR");
		snprintf(path, sizeof path, "%s/mb-fuzz-%ld-%s", dir && *dir ? dir : "/tmp",
			(long)getpid(), stem_ext);
	}
	int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
	if (fd < 0) {
		perror(path);
		abort();
	}
	for (size_t off = 0; off < size;) {
		ssize_t w = write(fd, data + off, size - off);
		if (w <= 0) {
			perror(path);
			abort();
		}
		off += (size_t)w;
	}
	close(fd);
	return path;
}

struct file_load {
	void (*load)(const char *path);
	const char *path;
};

static void
run_file_load(void *arg)
{
	const struct file_load *f = arg;
	f->load(f->path);
}

void
fuzz_load(const uint8_t *data, size_t size, const char *stem_ext, void (*load)(const char *path))
{
	struct file_load f = { load, fuzz_file(data, size, stem_ext) };
	fuzz_try(run_file_load, &f, f.path);
}

static void
image_load(void *path)
{
	struct mb_image img;
	mb_image_load(path, &img);
	mb_image_free(&img);
}

void
fuzz_image(const uint8_t *data, size_t size, const char *stem_ext, int format)
{
	const char *path = fuzz_file(data, size, stem_ext);
	if ((int)mb_image_format_of(path) == format)
		fuzz_try(image_load, (void *)path, path);
}
