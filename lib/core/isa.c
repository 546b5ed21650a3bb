/*
 * isa.c - which of the kernels' clones (mb-core.h, MB_CLONES) this
 * processor runs, for the figures of `make bench`.
 */
#include "core/mb-core.h"

const char *
mb_isa(void)
{
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#ifndef MB_ISA_AVX2
	if (__builtin_cpu_supports("avx512f"))
		return "avx512f";
#endif
	if (__builtin_cpu_supports("x86-64-v3"))
		return "x86-64-v3";
#endif
	return "default";
}
