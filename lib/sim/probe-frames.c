/*
 * probe-frames.c - what the condenser probe's camera sees at a surface point
 * of a known BRDF (paper eq. 18): radiance and reflectance per pixel, and a
 * frame stream record of an exposed frame.  The simulator's alone: the optics
 * it looks through are the real ones of lib/probe/device.c, but nothing that
 * measures renders.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-truth.h"
#include "probe/mb-device.h"
#include "probe/mb-hdr.h"
#include "sim/mb-sim.h"

double
mb_sim_mono(const struct mb_device *d, int l, const double rgb[3])
{
	const double *c = d->led[l].colour;
	return (c[0] * rgb[0] + c[1] * rgb[1] + c[2] * rgb[2]) / (c[0] + c[1] + c[2]);
}

double
mb_sim_filtered(const struct mb_device *d, int l, const double rgb[3], int channel)
{
	return d->led[l].colour[channel] * rgb[channel];
}

double
mb_sim_pixel_solid_angle(const struct mb_device *d, double x, double y)
{
	double a[3], b[3], c[3], e[3];
	/* the views through the midpoints of the pixel's four sides */
	if (mb_device_view(d, x - 0.5, y, a) || mb_device_view(d, x + 0.5, y, b) ||
		mb_device_view(d, x, y - 0.5, c) || mb_device_view(d, x, y + 0.5, e))
		return 0;
	double u[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] };
	double v[3] = { e[0] - c[0], e[1] - c[1], e[2] - c[2] };
	double w[3] = { u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
		u[0] * v[1] - u[1] * v[0] };
	return sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
}

void
mb_sim_probe_radiance(
	const struct mb_device *d, const struct mb_truth_model *m, int led, int colour, float *out)
{
	const struct mb_led *e = &d->led[led];
	double scale = e->intensity * e->dir[2];
	for (int j = 0; j < d->height; j++)
		for (int i = 0; i < d->width; i++) {
			double o[3], rgb[3];
			float *v = &out[(size_t)j * d->width + i];
			if (mb_device_view(d, i + 0.5, j + 0.5, o) || mb_device_in_hole(d, i, j)) {
				*v = 0;
				continue;
			}
			mb_truth_eval(
				m, o, e->dir, mb_sim_pixel_solid_angle(d, i + 0.5, j + 0.5), rgb);
			*v = (float)(scale *
				(colour ? mb_sim_filtered(d, led, rgb, mb_bayer_bggr(i, j))
					: mb_sim_mono(d, led, rgb)));
		}
}

void
mb_sim_probe_reflectance(
	const struct mb_device *d, const struct mb_truth_model *m, int led, int colour, float *out)
{
	int S = d->crop, x0, y0;
	mb_device_crop_origin(d, &x0, &y0);
	for (int j = 0; j < S; j++)
		for (int i = 0; i < S; i++) {
			double o[3], rgb[3] = { 0, 0, 0 };
			size_t p = (size_t)j * S + i;
			int in = mb_device_view(d, x0 + i + 0.5, y0 + j + 0.5, o) == 0;
			if (in)
				mb_truth_eval(m, o, d->led[led].dir,
					mb_sim_pixel_solid_angle(d, x0 + i + 0.5, y0 + j + 0.5),
					rgb);
			if (colour)
				for (int c = 0; c < 3; c++)
					out[3 * p + c] = (float)rgb[c];
			else
				out[p] = in ? (float)mb_sim_mono(d, led, rgb) : 0;
		}
}

void
mb_sim_frame_put(const struct mb_framestream *f, unsigned char *rec, int point, int led,
	double exposure, int64_t sequence, const uint16_t *pix)
{
	int64_t iv = point;
	double zero = 0;
	mbs_put_i64(f->point, rec, &iv);
	iv = led;
	mbs_put_i64(f->led, rec, &iv);
	mbs_put_f64(f->exposure, rec, &exposure);
	mbs_put_f64(f->timestamp, rec, &zero);
	mbs_put_i64(f->sequence, rec, &sequence);
	for (size_t q = 0; q < f->npix; q++) {
		/* u16 little-endian (formats/mbframe.5) */
		rec[f->pixels->offset + 2 * q] = (unsigned char)(pix[q] & 0xff);
		rec[f->pixels->offset + 2 * q + 1] = (unsigned char)(pix[q] >> 8);
	}
}
