/* arena.c - a thread's scratch buffers as pieces of one allocation: the
 * scratch makers of mb_run_blocks add up the pieces' sizes, take them in the
 * same order and free the whole with one free().  Each piece starts on a
 * 64-byte boundary, more than malloc's alignment, so code that picks its
 * path by a buffer's alignment takes the same path as with malloc. */
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"

size_t
mb_arena_size(size_t count, size_t size)
{
	size_t n;
	if (mb_mul_overflow(count, size, &n) || n > (size_t)-1 - MB_ARENA_ALIGN)
		mb_die("allocation of %zu x %zu bytes overflows", count, size);
	return (n + MB_ARENA_ALIGN - 1) / MB_ARENA_ALIGN * MB_ARENA_ALIGN;
}

struct mb_arena
mb_arena_new(size_t bytes)
{
	size_t n = bytes ? mb_arena_size(bytes, 1) : MB_ARENA_ALIGN;
	unsigned char *p = aligned_alloc(MB_ARENA_ALIGN, n);
	if (!p)
		mb_die("out of memory (%zu bytes)", n);
	memset(p, 0, n); /* pieces start zeroed, as from calloc */
	return (struct mb_arena){ p, p + n };
}

void *
mb_arena_take(struct mb_arena *a, size_t count, size_t size)
{
	size_t n = mb_arena_size(count, size);
	if (n > (size_t)(a->end - a->next))
		mb_die("arena: %zu bytes taken beyond its size", n);
	void *p = a->next;
	a->next += n;
	return p;
}
