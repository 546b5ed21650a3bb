/*
 * isa.c - which of the kernels' clones (mb-core.h, MB_CLONES) this
 * processor runs, for the figures of `make bench`.
 */
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"

const char *
mb_isa(void)
{
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#ifndef MB_ISA_AVX2
	if (__builtin_cpu_supports("x86-64-v4"))
		return "x86-64-v4";
#endif
	if (__builtin_cpu_supports("x86-64-v3"))
		return "x86-64-v3";
#endif
	return "default";
}

static int wide;
static pthread_once_t wide_once = PTHREAD_ONCE_INIT;

static void
decide_wide(void)
{
	/* MB_KERNELS=narrow: the narrow twins on any processor (mb(7)), so
	 * that a test can hold the two to the same floats */
	const char *k = getenv("MB_KERNELS");
	wide = strcmp(mb_isa(), "x86-64-v4") == 0 && !(k && strcmp(k, "narrow") == 0);
}

int
mb_isa_wide(void)
{
	pthread_once(&wide_once, decide_wide); /* asked once a texel */
	return wide;
}
