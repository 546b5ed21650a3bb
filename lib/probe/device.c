/*
 * device.c - the phase 1 probe: optics, LEDs, hole and calibration file
 * (mb-device.h, formats/mbdevice.5).  What its camera would see of a known
 * BRDF is the simulator's (lib/sim/probe-frames.c, lib/sim/sensor.c).
 */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "probe/mb-device.h"

#define DEG (MB_PI / 180)

static void
led_set(struct mb_led *l, double theta_deg, double phi_deg, double intensity, double r, double g,
	double b)
{
	l->theta = theta_deg * DEG;
	l->phi = phi_deg * DEG;
	l->intensity = intensity;
	l->colour[0] = r;
	l->colour[1] = g;
	l->colour[2] = b;
}

void
mb_device_default(struct mb_device *d)
{
	memset(d, 0, sizeof *d);
	d->width = 320;
	d->height = 240;
	d->cx = 160;
	d->cy = 120;
	d->radius = 120;
	d->theta_max = 48 * DEG;
	d->distortion = 0;
	d->crop = 240;
	d->ring = 2;
	d->nleds = 6;
	/* Intensities put a diffuse albedo of about 0.5 near a third of full
	 * scale in a 4 ms exposure: the top LED sees cos 10 deg, the side ones
	 * cos 70 deg.  The colours are those of slightly different white LEDs. */
	led_set(&d->led[0], 10, 0, 400, 1.05, 1.0, 0.95);
	for (int k = 1; k < 6; k++)
		led_set(&d->led[k], 70, 36 + 72 * (k - 1), 1200, 0.97, 1.0, 1.03);
	mb_device_check(d);
	double hx, hy;
	mb_device_pixel(d, d->led[0].dir, &hx, &hy);
	d->hole_x = hx;
	d->hole_y = hy;
	d->hole_r = 8;
}

const char *
mb_device_check(struct mb_device *d)
{
	if (d->width < 8 || d->width > 8192 || d->height < 8 || d->height > 8192)
		return "frame size outside [8, 8192]";
	if (!(d->radius >= 4) || !(d->radius <= 8192) || !isfinite(d->cx) || !isfinite(d->cy))
		return "bad disc";
	if (!(d->theta_max > 1 * DEG && d->theta_max <= 89 * DEG))
		return "acceptance outside (1, 89] degrees";
	if (!(d->distortion > -1.0 / 3 && d->distortion < 10))
		return "distortion outside (-1/3, 10)";
	if (d->crop < 8 || d->crop > d->width || d->crop > d->height)
		return "crop larger than the frame";
	if (!(d->hole_r >= 0 && d->hole_r < d->radius) || !isfinite(d->hole_x) ||
		!isfinite(d->hole_y))
		return "bad hole";
	if (!(d->ring > 0 && d->ring < d->radius))
		return "bad ring width";
	if (d->nleds < 1 || d->nleds > MB_DEVICE_MAX_LEDS)
		return "no LED, or too many";
	for (int l = 0; l < d->nleds; l++) {
		struct mb_led *e = &d->led[l];
		if (!(e->theta >= 0 && e->theta < MB_PI / 2) || !isfinite(e->phi))
			return "LED direction not in the upper hemisphere";
		if (!(e->intensity > 0) || !isfinite(e->intensity))
			return "LED intensity not positive";
		for (int c = 0; c < 3; c++)
			if (!(e->colour[c] >= 0) || !isfinite(e->colour[c]))
				return "LED colour negative";
		if (!(e->colour[0] + e->colour[1] + e->colour[2] > 0))
			return "LED colour is black";
		e->dir[0] = sin(e->theta) * cos(e->phi);
		e->dir[1] = sin(e->theta) * sin(e->phi);
		e->dir[2] = cos(e->theta);
	}
	return NULL;
}

/* ---- the calibration file ---- */

/* the keys of the file (formats/mbdevice.5): how many reals each holds and
 * what they are, as the message of a malformed line says it */
enum { K_FRAME, K_DISC, K_ACCEPTANCE, K_DISTORTION, K_CROP, K_HOLE, K_RING, K_LED, NKEYS };
static const struct {
	const char *key;
	int n;
	const char *form;
} keys[NKEYS] = {
	[K_FRAME] = { "FRAME", 2, "width,height" },
	[K_DISC] = { "DISC", 3, "cx,cy,radius" },
	[K_ACCEPTANCE] = { "ACCEPTANCE", 1, "degrees" },
	[K_DISTORTION] = { "DISTORTION", 1, "a number" },
	[K_CROP] = { "CROP", 1, "a pixel count" },
	[K_HOLE] = { "HOLE", 3, "x,y,radius" },
	[K_RING] = { "RING", 1, "pixels" },
	[K_LED] = { "LED", 7, "index,theta,phi,intensity,r,g,b" },
};

/* the pixel counts: whole and in [1, 8192] */
static int
key_in_range(int k, const double *v)
{
	if (k == K_FRAME)
		return v[0] == floor(v[0]) && v[1] == floor(v[1]) && v[0] >= 1 && v[1] >= 1 &&
			v[0] <= 8192 && v[1] <= 8192;
	if (k == K_CROP)
		return v[0] == floor(v[0]) && v[0] >= 1 && v[0] <= 8192;
	return 1;
}

void
mb_device_load(const char *path, struct mb_device *d)
{
	FILE *fp = mb_fopen(path, "r", NULL);
	char line[1024];
	int lineno = 0, nleds = 0, seen = 0;
	memset(d, 0, sizeof *d);
	d->ring = 2;
	enum { S_FRAME = 1, S_DISC = 2, S_ACC = 4, S_HOLE = 8 };
	while (fgets(line, sizeof line, fp)) {
		lineno++;
		size_t len = strlen(line);
		if (len == sizeof line - 1 && line[len - 1] != '\n')
			mb_die("%s: line %d: too long", path, lineno);
		while (len &&
			(line[len - 1] == '\n' || line[len - 1] == '\r' || line[len - 1] == ' '))
			line[--len] = 0;
		if (lineno == 1) {
			if (strcmp(line, "#?MBDEVICE 1") != 0)
				mb_die("%s: not a device calibration file (no #?MBDEVICE 1)", path);
			continue;
		}
		if (!len || line[0] == '#')
			continue;
		char *eq = strchr(line, '=');
		if (!eq)
			mb_die("%s: line %d: expected KEY=value", path, lineno);
		*eq = 0;
		const char *key = line;
		double v[7];
		int k = 0;
		while (k < NKEYS && strcmp(key, keys[k].key) != 0)
			k++;
		if (k == NKEYS)
			continue; /* unknown keys are a newer writer's; they are ignored */
		if (mb_str_reals(eq + 1, v, keys[k].n) || !key_in_range(k, v))
			mb_die("%s: line %d: %s must be %s", path, lineno, key, keys[k].form);
		switch (k) {
		case K_FRAME: d->width = (int)v[0], d->height = (int)v[1], seen |= S_FRAME; break;
		case K_DISC: d->cx = v[0], d->cy = v[1], d->radius = v[2], seen |= S_DISC; break;
		case K_ACCEPTANCE: d->theta_max = v[0] * DEG, seen |= S_ACC; break;
		case K_DISTORTION: d->distortion = v[0]; break;
		case K_CROP: d->crop = (int)v[0]; break;
		case K_HOLE:
			d->hole_x = v[0], d->hole_y = v[1], d->hole_r = v[2], seen |= S_HOLE;
			break;
		case K_RING: d->ring = v[0]; break;
		case K_LED:
			if (v[0] != nleds)
				mb_die("%s: line %d: LED %g out of order (expected %d)", path,
					lineno, v[0], nleds);
			if (nleds == MB_DEVICE_MAX_LEDS)
				mb_die("%s: line %d: more than %d LEDs", path, lineno,
					MB_DEVICE_MAX_LEDS);
			led_set(&d->led[nleds++], v[1], v[2], v[3], v[4], v[5], v[6]);
			break;
		}
	}
	if (ferror(fp))
		mb_die("%s: read error:", path);
	fclose(fp);
	if (lineno == 0)
		mb_die("%s: empty file", path);
	if (seen != (S_FRAME | S_DISC | S_ACC | S_HOLE))
		mb_die("%s: missing %s", path,
			!(seen & S_FRAME)          ? "FRAME"
				: !(seen & S_DISC) ? "DISC"
				: !(seen & S_ACC)  ? "ACCEPTANCE"
						   : "HOLE");
	if (!d->crop)
		d->crop = (int)fmin(fmin(d->width, d->height), 2 * floor(d->radius));
	d->nleds = nleds;
	const char *err = mb_device_check(d);
	if (err)
		mb_die("%s: %s", path, err);
}

void
mb_device_save(const char *path, const struct mb_device *d)
{
	char *tmp;
	FILE *fp = mb_atomic_open(path, &tmp);
	fprintf(fp, "#?MBDEVICE 1\n");
	fprintf(fp, "# condenser probe calibration (formats/mbdevice.5)\n");
	fprintf(fp, "FRAME=%d,%d\n", d->width, d->height);
	fprintf(fp, "DISC=%.17g,%.17g,%.17g\n", d->cx, d->cy, d->radius);
	fprintf(fp, "ACCEPTANCE=%.17g\n", d->theta_max / DEG);
	fprintf(fp, "DISTORTION=%.17g\n", d->distortion);
	fprintf(fp, "CROP=%d\n", d->crop);
	fprintf(fp, "HOLE=%.17g,%.17g,%.17g\n", d->hole_x, d->hole_y, d->hole_r);
	fprintf(fp, "RING=%.17g\n", d->ring);
	fprintf(fp, "# LED=index,theta,phi,intensity,r,g,b\n");
	for (int l = 0; l < d->nleds; l++) {
		const struct mb_led *e = &d->led[l];
		fprintf(fp, "LED=%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", l, e->theta / DEG,
			e->phi / DEG, e->intensity, e->colour[0], e->colour[1], e->colour[2]);
	}
	mb_atomic_commit(fp, tmp, path);
}

void
mb_device_to_header(const struct mb_device *d, struct mbs_header *h)
{
	mbs_set(h, "DEVICE_FRAME", "%d,%d", d->width, d->height);
	mbs_set(h, "DEVICE_DISC", "%.17g,%.17g,%.17g", d->cx, d->cy, d->radius);
	mbs_set(h, "DEVICE_ACCEPTANCE", "%.17g", d->theta_max / DEG);
	mbs_set(h, "DEVICE_DISTORTION", "%.17g", d->distortion);
	mbs_set(h, "DEVICE_CROP", "%d", d->crop);
	mbs_set(h, "DEVICE_HOLE", "%.17g,%.17g,%.17g", d->hole_x, d->hole_y, d->hole_r);
}

void
mb_device_from_header(struct mb_device *d, const struct mbs_header *h, const char *src)
{
	double v[3];
	memset(d, 0, sizeof *d);
	mbs_need_reals(h, "DEVICE_FRAME", v, 2, src);
	d->width = (int)v[0];
	d->height = (int)v[1];
	if (v[0] != d->width || v[1] != d->height)
		mb_die("%s: DEVICE_FRAME is not two pixel counts", src);
	mbs_need_reals(h, "DEVICE_DISC", v, 3, src);
	d->cx = v[0], d->cy = v[1], d->radius = v[2];
	d->theta_max = mbs_need_real(h, "DEVICE_ACCEPTANCE", 1, 89, src) * DEG;
	d->distortion = mbs_need_real(h, "DEVICE_DISTORTION", -1.0 / 3, 10, src);
	d->crop = (int)mbs_need_int(h, "DEVICE_CROP", 8, 8192, src);
	mbs_need_reals(h, "DEVICE_HOLE", v, 3, src);
	d->hole_x = v[0], d->hole_y = v[1], d->hole_r = v[2];
	d->ring = 2;
	d->nleds = 1;
	led_set(&d->led[0], 0, 0, 1, 1, 1, 1);
	const char *err = mb_device_check(d);
	if (err)
		mb_die("%s: DEVICE_* keys: %s", src, err);
}

/* ---- optics ---- */

int
mb_device_view(const struct mb_device *d, double x, double y, double o[3])
{
	double dx = x - d->cx, dy = d->cy - y;
	double rn = sqrt(dx * dx + dy * dy) / d->radius;
	if (rn > 1)
		return -1;
	/* invert rn = (s + k s^3) / (1 + k) by Newton: monotonic and convex
	 * enough that a start at s = rn converges in a few steps */
	double k = d->distortion, s = rn;
	for (int it = 0; it < 30 && k != 0; it++) {
		double f = (s + k * s * s * s) / (1 + k) - rn;
		double fp = (1 + 3 * k * s * s) / (1 + k);
		double step = f / fp;
		s -= step;
		if (fabs(step) < 1e-15)
			break;
	}
	double st = s * sin(d->theta_max);
	if (st > 1)
		st = 1;
	double ct = sqrt(1 - st * st);
	double phi = atan2(dy, dx);
	o[0] = st * cos(phi);
	o[1] = st * sin(phi);
	o[2] = ct;
	return 0;
}

int
mb_device_pixel(const struct mb_device *d, const double o[3], double *x, double *y)
{
	double len = sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
	if (!(len > 0) || o[2] <= 0)
		return -1;
	double st = sqrt(o[0] * o[0] + o[1] * o[1]) / len;
	if (st > sin(d->theta_max) * (1 + 1e-12))
		return -1;
	double s = st / sin(d->theta_max), k = d->distortion;
	double r = d->radius * (s + k * s * s * s) / (1 + k);
	double phi = atan2(o[1], o[0]);
	*x = d->cx + r * cos(phi);
	*y = d->cy - r * sin(phi);
	return 0;
}

int
mb_device_in_hole(const struct mb_device *d, int i, int j)
{
	double dx = i + 0.5 - d->hole_x, dy = j + 0.5 - d->hole_y;
	return dx * dx + dy * dy <= d->hole_r * d->hole_r;
}

void
mb_device_crop_origin(const struct mb_device *d, int *x0, int *y0)
{
	int x = (int)lround(d->cx - d->crop / 2.0), y = (int)lround(d->cy - d->crop / 2.0);
	if (x < 0)
		x = 0;
	if (y < 0)
		y = 0;
	if (x + d->crop > d->width)
		x = d->width - d->crop;
	if (y + d->crop > d->height)
		y = d->height - d->crop;
	*x0 = x;
	*y0 = y;
}

int
mb_bayer_bggr(int i, int j)
{
	if (j & 1)
		return i & 1 ? 0 : 1;
	return i & 1 ? 1 : 2;
}
