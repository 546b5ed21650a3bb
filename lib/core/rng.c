/* rng.c - deterministic random numbers: xoshiro256** seeded through splitmix64,
 * so that every tool's output depends only on its seed option. */
#include <math.h>

#include "core/mb-core.h"

static uint64_t
splitmix64(uint64_t *x)
{
	uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

void
mb_rng_seed(struct mb_rng *r, uint64_t seed)
{
	for (int i = 0; i < 4; i++)
		r->s[i] = splitmix64(&seed);
}

static uint64_t
rotl(uint64_t x, int k)
{
	return (x << k) | (x >> (64 - k));
}

uint64_t
mb_rng_u64(struct mb_rng *r)
{
	uint64_t *s = r->s;
	uint64_t result = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
	s[2] ^= s[0];
	s[3] ^= s[1];
	s[1] ^= s[2];
	s[0] ^= s[3];
	s[2] ^= t;
	s[3] = rotl(s[3], 45);
	return result;
}

double
mb_rng_uniform(struct mb_rng *r)
{
	return (double)(mb_rng_u64(r) >> 11) * 0x1.0p-53;
}

double
mb_rng_normal(struct mb_rng *r)
{
	/* Box-Muller, one value per call: simple and deterministic. */
	double u = 1.0 - mb_rng_uniform(r), v = mb_rng_uniform(r);
	return sqrt(-2.0 * log(u)) * cos(2.0 * MB_PI * v);
}

double *
mb_rng_normals(struct mb_rng *r, size_t count)
{
	double *a = mb_mallocarray(count + 1, sizeof *a);
	for (size_t i = 0; i < count; i++)
		a[i] = mb_rng_normal(r);
	return a;
}

uint64_t
mb_rng_below(struct mb_rng *r, uint64_t n)
{
	if (n <= 1)
		return 0;
	uint64_t limit = UINT64_MAX - UINT64_MAX % n, x;
	do
		x = mb_rng_u64(r);
	while (x >= limit);
	return x % n;
}
