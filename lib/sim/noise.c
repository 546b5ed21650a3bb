/*
 * noise.c - the simulators' randomness that is a pure function of its
 * inputs: seed mixing (splitmix64's finaliser) and coordinate noise (lattice
 * value noise, octaves of it, Voronoi regions), so that a virtual material or
 * a noisy key is the same for any thread count and any order of evaluation.
 */
#include <math.h>
#include <stdint.h>

#include "sim/mb-sim.h"

uint64_t
mb_sim_mix64(uint64_t z)
{
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

uint64_t
mb_sim_splitmix(uint64_t z)
{
	return mb_sim_mix64(z + 0x9e3779b97f4a7c15ULL);
}

uint64_t
mb_sim_hash3(uint64_t seed, int64_t a, int64_t b)
{
	uint64_t h = mb_sim_mix64(seed + 0x9e3779b97f4a7c15ULL);
	h = mb_sim_mix64(h ^ ((uint64_t)a * 0xd6e8feb86659fd93ULL));
	return mb_sim_mix64(h ^ ((uint64_t)b * 0xa0761d6478bd642fULL));
}

double
mb_sim_hash01(uint64_t seed, int64_t a, int64_t b)
{
	return (double)(mb_sim_hash3(seed, a, b) >> 11) * 0x1.0p-53;
}

static double
fade(double t)
{
	return t * t * t * (t * (6 * t - 15) + 10);
}

double
mb_sim_value_noise(uint64_t seed, double x, double y)
{
	double fx = floor(x), fy = floor(y), tx = fade(x - fx), ty = fade(y - fy);
	int64_t ix = (int64_t)fx, iy = (int64_t)fy;
	double a = mb_sim_hash01(seed, ix, iy), b = mb_sim_hash01(seed, ix + 1, iy);
	double c = mb_sim_hash01(seed, ix, iy + 1), d = mb_sim_hash01(seed, ix + 1, iy + 1);
	return (1 - ty) * ((1 - tx) * a + tx * b) + ty * ((1 - tx) * c + tx * d);
}

double
mb_sim_fbm(uint64_t seed, double x, double y, int octaves)
{
	double sum = 0, amp = 1, norm = 0;
	for (int o = 0; o < octaves; o++) {
		sum += amp * mb_sim_value_noise(seed + (uint64_t)o * 7919, x, y);
		norm += amp;
		amp *= 0.5;
		x *= 2.03;
		y *= 2.03;
	}
	double v = (sum / norm - 0.5) * 2.2 + 0.5;
	return v < 0 ? 0 : v > 1 ? 1 : v;
}

uint64_t
mb_sim_voronoi(uint64_t seed, double x, double y)
{
	int64_t ix = (int64_t)floor(x), iy = (int64_t)floor(y);
	double best = HUGE_VAL;
	uint64_t id = 0;
	for (int dy = -1; dy <= 1; dy++)
		for (int dx = -1; dx <= 1; dx++) {
			int64_t cx = ix + dx, cy = iy + dy;
			double px = cx + 0.1 + 0.8 * mb_sim_hash01(seed, cx, cy);
			double py = cy + 0.1 + 0.8 * mb_sim_hash01(seed + 1, cx, cy);
			double d = (px - x) * (px - x) + (py - y) * (py - y);
			if (d < best) {
				best = d;
				id = mb_sim_hash3(seed + 2, cx, cy);
			}
		}
	return id;
}
