/*
 * knn-sort.c - the radix sort of the projected forest: 64-bit keys by their
 * high 32 bits, stably, where a comparison sort of millions of (row, slot)
 * pairs a block would cost more than the search.
 */
#include "boot/knn-internal.h"

/* Stable LSD radix sort of a[0..n) by the high 32 bits (below 2^bits). */
void
knn_radix_sort_high(uint64_t *a, uint64_t *tmp, size_t n, int bits)
{
	for (int shift = 0; shift < bits; shift += 11) {
		size_t count[2049] = { 0 };
		for (size_t i = 0; i < n; i++)
			count[((a[i] >> 32 >> shift) & 2047) + 1]++;
		for (int b = 0; b < 2048; b++)
			count[b + 1] += count[b];
		for (size_t i = 0; i < n; i++)
			tmp[count[(a[i] >> 32 >> shift) & 2047]++] = a[i];
		memcpy(a, tmp, n * sizeof *a);
	}
}

int
knn_bits_for(size_t n)
{
	int bits = 1;
	while (bits < 63 && ((size_t)1 << bits) < n)
		bits++;
	return bits;
}
