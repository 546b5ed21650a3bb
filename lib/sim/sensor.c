/*
 * sensor.c - the virtual camera sensor of the probe simulator: a radiance
 * frame exposed, with shot and read noise, quantised and clipped as a real
 * sensor's raw output would be (mb-sim.h).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "core/mb-core.h"
#include "sim/mb-sim.h"

void
mb_sim_sensor_default(struct mb_sim_sensor *s)
{
	s->bits = 12;
	s->full_well = 10000;
	s->read_noise = 1.0 / 4095;
	s->gain = 1;
}

void
mb_sim_sensor_expose(const struct mb_sim_sensor *s, const float *radiance, size_t n,
	double exposure, struct mb_rng *rng, uint16_t *out)
{
	double top = (double)((1 << s->bits) - 1);
	for (size_t p = 0; p < n; p++) {
		double v = radiance[p] * exposure * s->gain;
		if (s->full_well > 0 && v > 0) {
			/* shot noise of the electrons collected (Gaussian limit of the
			 * Poisson law), amplified with the signal */
			double e = v / s->gain * s->full_well;
			v += sqrt(e) / s->full_well * s->gain * mb_rng_normal(rng);
		}
		if (s->read_noise > 0)
			v += s->read_noise * mb_rng_normal(rng);
		double q = floor(v * top + 0.5);
		out[p] = (uint16_t)(q < 0 ? 0 : q > top ? top : q);
	}
}
