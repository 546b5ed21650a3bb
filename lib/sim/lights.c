/*
 * lights.c - the virtual lighting of mb-synth's key measurement (paper sec.
 * 4.2, 5.1): N disk lights, smooth-edged, placed so that their mirror
 * directions about o* spread evenly, plus an environment map; each as its
 * radiance averaged over the cells of the Shirley-Chiu light grid.  The disk
 * edge (mb_sim_disk_weight) is the one the photo simulator's lamp has too.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "image/mb-image.h"
#include "brdf/mb-brdf.h"
#include "boot/mb-proj.h"
#include "sim/mb-sim.h"

/* supersamples per light cell side: about 0.7 degrees apart at any LIGHT_RES */
int
mb_sim_light_super(int res)
{
	int s = (8 * 32 + res - 1) / res;
	return s < 4 ? 4 : s > 32 ? 32 : s;
}

void
mb_sim_cell_subdirs(int res, int s, int i, int j, double *d)
{
	for (int b = 0; b < s; b++)
		for (int a = 0; a < s; a++)
			mb_sc_to_dir((i + (a + 0.5) / s) / res, (j + (b + 0.5) / s) / res,
				d + 3 * (b * s + a));
}


/* the environment averaged over each light cell, scaled to a mean luminance
 * of env_scale over the hemisphere */
static double *
env_cells(const char *path, int res, double scale, double *mean_out)
{
	struct mb_image img;
	int s = mb_sim_light_super(res);
	size_t cells = (size_t)res * res;
	double *env = mb_calloc(3 * cells, sizeof *env),
	       *sub = mb_mallocarray(3 * (size_t)s * s, sizeof *sub);
	double lum = 0;

	mb_image_load(path, &img);
	for (size_t k = 0; k < (size_t)img.width * img.height * img.channels; k++)
		if (!isfinite(img.pixels[k]) || img.pixels[k] < 0)
			mb_die("%s: negative or non-finite radiance", path);
	for (int j = 0; j < res; j++)
		for (int i = 0; i < res; i++) {
			double *e = env + 3 * ((size_t)j * res + i);
			mb_sim_cell_subdirs(res, s, i, j, sub);
			for (int q = 0; q < s * s; q++) {
				double rgb[3];
				mb_image_equirect(&img, NULL, sub + 3 * q, rgb);
				for (int c = 0; c < 3; c++)
					e[c] += rgb[c];
			}
			for (int c = 0; c < 3; c++)
				e[c] /= (double)s * s;
			lum += 0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2];
		}
	lum /= (double)cells;
	if (!(lum > 0))
		mb_die("%s: no light in the upper hemisphere", path);
	for (size_t k = 0; k < 3 * cells; k++)
		env[k] *= scale / lum;
	*mean_out = lum;
	mb_image_free(&img);
	free(sub);
	return env;
}

/*
 * Disk centres, the way a person would wave a lamp so that highlights show
 * everywhere: half vectors h spread evenly (a jittered R2 low-discrepancy
 * sequence over the Shirley-Chiu square, i.e. even in solid angle), each
 * giving the light i = 2 (o.h) h - o that mirrors o* about h; lights lower
 * than 10 degrees above the horizon are skipped.
 */
static void
disk_centres(struct mb_sim_lights *L, uint64_t seed)
{
	struct mb_rng rng;
	const double g = 1.32471795724474602596, a1 = 1 / g, a2 = 1 / (g * g);
	double u0, v0, jit = 0.3 / sqrt((double)L->n);
	int got = 0;

	mb_rng_seed(&rng, seed);
	u0 = mb_rng_uniform(&rng);
	v0 = mb_rng_uniform(&rng);
	for (long k = 0; got < L->n; k++) {
		double u = u0 + k * a1, v = v0 + k * a2, h[3], oh, *c = L->centre + 3 * got;
		u = u - floor(u) + jit * (2 * mb_rng_uniform(&rng) - 1);
		v = v - floor(v) + jit * (2 * mb_rng_uniform(&rng) - 1);
		if (u < 0 || u > 1 || v < 0 || v > 1)
			continue;
		mb_sc_to_dir(u, v, h);
		oh = L->view[0] * h[0] + L->view[1] * h[1] + L->view[2] * h[2];
		for (int q = 0; q < 3; q++)
			c[q] = 2 * oh * h[q] - L->view[q];
		double len = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
		if (oh <= 0 || len == 0 || c[2] / len < sin(10 * MB_PI / 180))
			continue;
		for (int q = 0; q < 3; q++)
			c[q] /= len;
		got++;
	}
}

double
mb_sim_disk_weight(double angle, double radius, double edge)
{
	double t = (angle - (radius - edge / 2)) / edge;
	if (t <= 0)
		return 1;
	if (t >= 1)
		return 0;
	return 1 - t * t * (3 - 2 * t);
}

void
mb_sim_lights_make(struct mb_sim_lights *L, const struct mb_sim_light_opts *o, uint64_t seed)
{
	int r = o->res, s = mb_sim_light_super(r);
	double *env = NULL, *sub = mb_mallocarray(3 * (size_t)s * s, sizeof *sub);
	double th = o->view_deg * MB_PI / 180;
	double cell_size = 2.9 / r; /* a cell's widest extent, radians */

	memset(L, 0, sizeof *L);
	L->res = r;
	L->n = o->n;
	L->cells = (size_t)r * r;
	L->view[0] = sin(th);
	L->view[1] = 0;
	L->view[2] = cos(th);
	L->radius = o->disk_radius;
	L->edge = 1.5 * MB_PI / 180;
	/* a white Lambertian texel under the whole disk at the zenith reads 1 */
	L->disk_radiance = L->radius > 0
		? 1 / (sin(fmin(L->radius, MB_PI / 2)) * sin(fmin(L->radius, MB_PI / 2)))
		: 0;
	L->env_scale = o->envmap ? o->env_scale : 0;
	L->dirs = mb_mallocarray(3 * L->cells, sizeof *L->dirs);
	mb_light_cells(r, L->dirs);
	if (o->envmap)
		env = env_cells(o->envmap, r, o->env_scale, &L->env_mean);
	L->centre = mb_mallocarray(3 * (size_t)L->n, sizeof *L->centre);
	disk_centres(L, seed);
	L->radiance = mb_calloc(3 * L->cells * L->n, sizeof *L->radiance);
	for (int l = 0; l < L->n; l++) {
		const double *c = L->centre + 3 * l;
		float *rad = L->radiance + 3 * L->cells * l;
		for (int j = 0; j < r; j++)
			for (int i = 0; i < r; i++) {
				size_t k = (size_t)j * r + i;
				const double *d = L->dirs + 3 * k;
				double w = 0,
				       ang = acos(fmax(-1,
					       fmin(1, c[0] * d[0] + c[1] * d[1] + c[2] * d[2])));
				if (L->radius > 0) {
					if (ang + cell_size < L->radius - L->edge / 2)
						w = 1;
					else if (ang - cell_size < L->radius + L->edge / 2) {
						mb_sim_cell_subdirs(r, s, i, j, sub);
						for (int q = 0; q < s * s; q++) {
							const double *e = sub + 3 * q;
							double a = acos(fmax(-1,
								fmin(1,
									c[0] * e[0] + c[1] * e[1] +
										c[2] * e[2])));
							w += mb_sim_disk_weight(
								a, L->radius, L->edge);
						}
						w /= (double)s * s;
					}
				}
				for (int ch = 0; ch < 3; ch++)
					rad[3 * k + ch] = (float)(w * L->disk_radiance +
						(env ? env[3 * k + ch] : 0));
			}
	}
	free(env);
	free(sub);
}

void
mb_sim_lights_free(struct mb_sim_lights *L)
{
	free(L->dirs);
	free(L->centre);
	free(L->radiance);
}

void
mb_sim_light_header(struct mbs_header *h, int n, int res, const double view[3], double radius,
	double edge, double radiance)
{
	mbs_set(h, "N", "%d", n);
	mbs_set(h, "LIGHT_RES", "%d", res);
	mbs_set(h, "VIEW", "%.9g,%.9g,%.9g", view[0], view[1], view[2]);
	mbs_set(h, "DISK_RADIUS", "%.9g", radius);
	mbs_set(h, "DISK_EDGE", "%.9g", edge);
	mbs_set(h, "DISK_RADIANCE", "%.9g", radiance);
}
