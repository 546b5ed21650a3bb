/*
 * killat.so - a signal at a chosen point of a tool's output, for the tests
 * of what a killed tool leaves behind (tests/signals.test), loaded with
 * LD_PRELOAD: deterministic where sleeping and killing would be a race.
 *
 * A temporary output is any file whose name holds MB_KILLAT_NAME, by default
 * ".tmp." (mb's NAME.tmp.PID and the files in a dir.tmp.PID; ".mbs.tmp" for
 * the $@.tmp of a make rule).  MB_KILLAT says when:
 *
 *   bytes:B   at the first output call (write, pwrite, fwrite, fputs,
 *             fputc, putc, fprintf, fflush, fclose) on a temporary output
 *             that holds B bytes or more on disk: with B half the finished
 *             size, the file is half-written; with 0, it was just opened
 *   rename:N  at the Nth rename of a temporary output, before it is done:
 *             the file is whole, under its temporary name
 *
 * The signal is MB_KILLAT_SIGNAL (a number, 15 by default), sent to the
 * process itself or to MB_KILLAT_PID (a make above the tool, say).  When it
 * fires, a line "MODE N FILE BYTES" goes to MB_KILLAT_LOG, if set, so that a
 * test can check that the kill happened where it meant it to.  Unset
 * MB_KILLAT: nothing changes.  Self-contained (libc, -ldl).
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

enum mode { M_UNSET, M_OFF, M_BYTES, M_RENAME };
static enum mode mode = M_UNSET;
static long long target = 1;
static atomic_long seen;
static atomic_int fired;

static ssize_t (*real_write)(int, const void *, size_t);

static void
configure(void)
{
	const char *s = getenv("MB_KILLAT");
	real_write = (ssize_t (*)(int, const void *, size_t))dlsym(RTLD_NEXT, "write");
	mode = M_OFF;
	if (!s)
		return;
	if (strncmp(s, "bytes", 5) == 0)
		mode = M_BYTES;
	else if (strncmp(s, "rename", 6) == 0)
		mode = M_RENAME;
	const char *colon = strchr(s, ':');
	if (colon)
		target = atoll(colon + 1);
	if (target < (mode == M_RENAME))
		target = mode == M_RENAME;
}

static int
is_tmp_name(const char *name)
{
	static const char *pattern;
	if (!pattern && !(pattern = getenv("MB_KILLAT_NAME")))
		pattern = ".tmp.";
	return name && strstr(name, pattern) != NULL;
}

/* the fd's file name, when it is a temporary output; its size in *bytes */
static int
is_tmp_fd(int fd, char *name, size_t n, long long *bytes)
{
	char link[64];
	struct stat st;
	if (fd < 0 || fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
		return 0;
	snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
	ssize_t k = readlink(link, name, n - 1);
	if (k < 0)
		return 0;
	name[k] = 0;
	*bytes = (long long)st.st_size;
	return is_tmp_name(name);
}

static void
fire(const char *what, const char *name, long long bytes)
{
	if (atomic_exchange(&fired, 1))
		return;
	const char *log = getenv("MB_KILLAT_LOG");
	if (log) {
		char line[4400];
		int n = snprintf(line, sizeof line, "%s %lld %s %lld\n", what, target, name, bytes);
		int fd = open(log, O_WRONLY | O_APPEND | O_CREAT, 0666);
		if (fd >= 0) {
			real_write(fd, line, (size_t)n);
			close(fd);
		}
	}
	const char *sig = getenv("MB_KILLAT_SIGNAL"), *pid = getenv("MB_KILLAT_PID");
	int s = sig ? atoi(sig) : SIGTERM;
	if (pid)
		kill((pid_t)atol(pid), s);
	else
		raise(s);
}

static void
output_call(int fd)
{
	char name[4096];
	long long bytes;
	if (mode == M_UNSET)
		configure();
	if (mode == M_BYTES && !atomic_load(&fired) && is_tmp_fd(fd, name, sizeof name, &bytes) &&
		bytes >= target)
		fire("bytes", name, bytes);
}

ssize_t
write(int fd, const void *buf, size_t n)
{
	output_call(fd);
	return real_write(fd, buf, n);
}

/* name(params), an output function: output_call(fd) then the real one
 * (types: its parameter types), looked up once */
#define OUTPUT_FN(ret, name, params, types, fd, args)                 \
	ret name params                                               \
	{                                                             \
		static ret(*real) types;                              \
		if (!real)                                            \
			real = (ret(*) types)dlsym(RTLD_NEXT, #name); \
		output_call(fd);                                      \
		return real args;                                     \
	}

OUTPUT_FN(ssize_t, pwrite, (int fd, const void *buf, size_t n, off_t off),
	(int, const void *, size_t, off_t), fd, (fd, buf, n, off))
OUTPUT_FN(ssize_t, pwrite64, (int fd, const void *buf, size_t n, off_t off),
	(int, const void *, size_t, off_t), fd, (fd, buf, n, off))
OUTPUT_FN(size_t, fwrite, (const void *p, size_t size, size_t n, FILE *fp),
	(const void *, size_t, size_t, FILE *), fileno(fp), (p, size, n, fp))
OUTPUT_FN(int, fputs, (const char *s, FILE *fp), (const char *, FILE *), fileno(fp), (s, fp))
OUTPUT_FN(int, fputc, (int c, FILE *fp), (int, FILE *), fileno(fp), (c, fp))
OUTPUT_FN(int, putc, (int c, FILE *fp), (int, FILE *), fileno(fp), (c, fp))

int
fprintf(FILE *fp, const char *fmt, ...)
{
	va_list ap;
	output_call(fileno(fp));
	va_start(ap, fmt);
	int n = vfprintf(fp, fmt, ap);
	va_end(ap);
	return n;
}

int
fflush(FILE *fp)
{
	static int (*real)(FILE *);
	if (!real)
		real = (int (*)(FILE *))dlsym(RTLD_NEXT, "fflush");
	if (fp)
		output_call(fileno(fp));
	return real(fp);
}

OUTPUT_FN(int, fclose, (FILE *fp), (FILE *), fileno(fp), (fp))

int
rename(const char *from, const char *to)
{
	static int (*real)(const char *, const char *);
	if (!real)
		real = (int (*)(const char *, const char *))dlsym(RTLD_NEXT, "rename");
	if (mode == M_UNSET)
		configure();
	if (mode == M_RENAME && !atomic_load(&fired) && is_tmp_name(from)) {
		struct stat st;
		long long bytes = stat(from, &st) == 0 ? (long long)st.st_size : -1;
		if (atomic_fetch_add(&seen, 1) + 1 == target)
			fire("rename", from, bytes);
	}
	return real(from, to);
}
