/* mem.c - allocation that never returns NULL, under a ceiling (MB_MEM_LIMIT),
 * and whose failures name the file being read or written. */
#include <ctype.h>
#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "core/mb-core.h"

/* The file the calling thread is reading or writing.  Allocation fails deep
 * below the code that knows the file's name (a reader's row buffer, a
 * library's scratch); rather than pass a name through every call, the reader
 * says once which file it is in.  Thread-local: threads that load images
 * side by side each name their own. */
static _Thread_local const char *current_file;

const char *
mb_mem_file(const char *path)
{
	const char *previous = current_file;
	current_file = path;
	return previous;
}

/* MB_MEM_LIMIT, read once: bytes, or a number with K, M, G or T (powers of
 * 1024); 0 lifts the ceiling.  Unset: three quarters of physical memory, a
 * single block beyond which a tool would only thrash or be killed. */
static size_t mem_limit;
static const char *limit_error;
static pthread_once_t limit_once = PTHREAD_ONCE_INIT;

static void
read_limit(void)
{
	const char *s = getenv("MB_MEM_LIMIT");
	if (!s || !*s) {
		long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
		mem_limit = pages > 0 && page > 0 ? (size_t)pages / 4 * 3 * (size_t)page : 0;
		return;
	}
	char *end;
	errno = 0;
	if (!isdigit((unsigned char)s[0])) {
		limit_error = s;
		return;
	}
	unsigned long long v = strtoull(s, &end, 10);
	static const char units[] = "KMGT";
	int shift = 0;
	const char *unit = *end ? strchr(units, toupper((unsigned char)*end)) : NULL;
	if (unit) {
		shift = 10 * (int)(unit - units + 1);
		end++;
	}
	if (errno || *end || (shift && v > ((unsigned long long)(size_t)-1 >> shift))) {
		limit_error = s;
		return;
	}
	mem_limit = (size_t)(v << shift);
}

size_t
mb_mem_limit(void)
{
	pthread_once(&limit_once, read_limit);
	if (limit_error)
		mb_die("MB_MEM_LIMIT: '%s' is not a size (bytes, or a number with K, M, G or T)",
			limit_error);
	return mem_limit;
}

/* "prog: file: message" when a file is current, else "prog: message" */
static _Noreturn void
mem_die(const char *fmt, size_t a, size_t b)
{
	char msg[160];
	snprintf(msg, sizeof msg, fmt, a, b);
	if (current_file)
		mb_die("%s: %s", current_file, msg);
	mb_die("%s", msg);
}

void
mb_mem_admit(size_t n)
{
	size_t limit = mb_mem_limit();
	if (limit && n > limit)
		mem_die("%zu bytes needed, over the memory limit of %zu (MB_MEM_LIMIT)", n, limit);
}

int
mb_mul_overflow(size_t x, size_t y, size_t *out)
{
	if (y != 0 && x > (size_t)-1 / y)
		return -1;
	*out = x * y;
	return 0;
}

/* count x size in bytes, or death when that overflows a size_t */
static size_t
array_bytes(size_t count, size_t size)
{
	size_t n;
	if (mb_mul_overflow(count, size, &n))
		mem_die("allocation of %zu x %zu bytes overflows", count, size);
	return n;
}

void *
mb_malloc(size_t n)
{
	mb_mem_admit(n);
	void *p = malloc(n ? n : 1);
	if (!p)
		mem_die("out of memory (%zu bytes)", n, 0);
	return p;
}

void *
mb_calloc(size_t count, size_t size)
{
	size_t n = array_bytes(count, size);
	mb_mem_admit(n);
	void *p = calloc(count ? count : 1, size ? size : 1);
	if (!p)
		mem_die("out of memory (%zu x %zu bytes)", count, size);
	return p;
}

void *
mb_mallocarray(size_t count, size_t size)
{
	size_t n = array_bytes(count, size);
	return mb_malloc(n);
}

void *
mb_realloc(void *p, size_t n)
{
	mb_mem_admit(n);
	void *q = realloc(p, n ? n : 1);
	if (!q)
		mem_die("out of memory (%zu bytes)", n, 0);
	return q;
}

void *
mb_reallocarray(void *p, size_t count, size_t size)
{
	size_t n = array_bytes(count, size);
	return mb_realloc(p, n);
}

char *
mb_strdup(const char *s)
{
	size_t n = strlen(s) + 1;
	return memcpy(mb_malloc(n), s, n);
}

/* Tables of gigabytes (matching vectors of an enlarged set) are touched page
 * by page as they are filled; in a virtual machine each 4 KiB fault is dear.
 * Aligning such blocks to 2 MiB and asking for transparent huge pages cuts the
 * faults 512-fold where the kernel allows it (a hint: ignored elsewhere).  The
 * block is freed with free(). */
#define HUGE_PAGE ((size_t)2 << 20)

void *
mb_bigarray(size_t count, size_t size)
{
	size_t n = array_bytes(count, size);
	void *p;
	if (n < 4 * HUGE_PAGE)
		return mb_malloc(n);
	mb_mem_admit(n);
	if (posix_memalign(&p, HUGE_PAGE, n) != 0)
		mem_die("out of memory (%zu bytes)", n, 0);
#ifdef MADV_HUGEPAGE
	madvise(p, n, MADV_HUGEPAGE);
#endif
	return p;
}

void
mb_free_all(int n, ...)
{
	va_list ap;
	va_start(ap, n);
	for (int i = 0; i < n; i++)
		free(va_arg(ap, void *));
	va_end(ap);
}
