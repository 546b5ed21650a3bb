/* mem.c - allocation that never returns NULL. */
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#include "core/mb-core.h"

int
mb_mul_overflow(size_t x, size_t y, size_t *out)
{
	if (y != 0 && x > (size_t)-1 / y)
		return -1;
	*out = x * y;
	return 0;
}

void *
mb_malloc(size_t n)
{
	void *p = malloc(n ? n : 1);
	if (!p)
		mb_die("out of memory (%zu bytes)", n);
	return p;
}

void *
mb_calloc(size_t count, size_t size)
{
	void *p = calloc(count ? count : 1, size ? size : 1);
	if (!p)
		mb_die("out of memory (%zu x %zu bytes)", count, size);
	return p;
}

void *
mb_mallocarray(size_t count, size_t size)
{
	size_t n;
	if (mb_mul_overflow(count, size, &n))
		mb_die("allocation of %zu x %zu bytes overflows", count, size);
	return mb_malloc(n);
}

void *
mb_realloc(void *p, size_t n)
{
	void *q = realloc(p, n ? n : 1);
	if (!q)
		mb_die("out of memory (%zu bytes)", n);
	return q;
}

void *
mb_reallocarray(void *p, size_t count, size_t size)
{
	size_t n;
	if (mb_mul_overflow(count, size, &n))
		mb_die("allocation of %zu x %zu bytes overflows", count, size);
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
	size_t n;
	void *p;
	if (mb_mul_overflow(count, size, &n))
		mb_die("allocation of %zu x %zu bytes overflows", count, size);
	if (n < 4 * HUGE_PAGE)
		return mb_malloc(n);
	if (posix_memalign(&p, HUGE_PAGE, n) != 0)
		mb_die("out of memory (%zu bytes)", n);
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
