/*
 * mb-device.h - the hand-held condenser-lens probe of phase 1 (paper
 * sec. 4.1): its optics (pixel <-> view direction), its LEDs, the occluding
 * hole and the device calibration file (formats/mbdevice.5).  A renderer of
 * what its camera sees at a surface point of a known BRDF is the simulator's
 * (lib/sim/mb-sim.h): the tools that measure link none of it.
 *
 * Coordinates.  The probe's axis is the surface normal n = z.  A frame is
 * width x height pixels; pixel (i, j) covers [i, i+1] x [j, j+1], row j = 0
 * on top.  The condenser images the hemisphere of view directions within the
 * acceptance angle theta_max of the axis onto a disc of `radius` pixels
 * around (cx, cy).  A point at offset (dx, dy) = (x - cx, cy - y) (image y
 * turned upward) at radial distance r sees the direction of azimuth
 * phi = atan2(dy, dx) and polar angle theta given by the radial mapping
 *
 *   r / radius = (s + k s^3) / (1 + k),   s = sin(theta) / sin(theta_max),
 *
 * the Abbe sine condition of an aplanatic condenser (k = 0) with a cubic
 * distortion term k (> -1/3, so that the mapping stays monotonic).
 */
#ifndef MB_DEVICE_H
#define MB_DEVICE_H

struct mbs_header;

#define MB_DEVICE_MAX_LEDS 16

struct mb_led {
	double theta, phi; /* direction toward the LED, radians (sample frame) */
	double dir[3];     /* the same as a unit vector (derived) */
	double intensity;  /* L_l of eq. 18, radiance units per BRDF unit */
	double colour[3];  /* relative RGB power, as the colour checker saw it */
};

struct mb_device {
	int width, height;             /* frame size, pixels */
	double cx, cy, radius;         /* the condenser disc, pixels */
	double theta_max;              /* acceptance angle, radians */
	double distortion;             /* k of the radial mapping */
	int crop;                      /* side of the square crop around the disc */
	double hole_x, hole_y, hole_r; /* occlusion mask: a disc, pixels */
	double ring;                   /* width of the ring around the hole that the
	                               * discard test looks at, pixels */
	int nleds;
	struct mb_led led[MB_DEVICE_MAX_LEDS];
};

/* The paper's probe: 320 x 240, a disc of radius 120 at the centre, 48 deg
 * acceptance, no distortion, a 240 crop; LED 0 on top 10 deg off the axis,
 * LEDs 1-5 at 20 deg above the horizon every 72 deg; the top LED's hole (3 mm
 * of a 47 mm lens: radius 8 pixels) where LED 0's direction images. */
void mb_device_default(struct mb_device *d);
/* Derived values (LED unit vectors); checks ranges: returns NULL or a static
 * message. */
const char *mb_device_check(struct mb_device *d);
/* The calibration file (formats/mbdevice.5): load dies "path: line N: ..."
 * on any problem; save writes under a temporary name and renames. */
void mb_device_load(const char *path, struct mb_device *d);
void mb_device_save(const char *path, const struct mb_device *d);
/* The geometry keys (DEVICE_*) into a stream header and back, so that a
 * slice stream tells the view direction of each of its pixels. */
void mb_device_to_header(const struct mb_device *d, struct mbs_header *h);
void mb_device_from_header(struct mb_device *d, const struct mbs_header *h, const char *src);

/* View direction through the image point (x, y) (pixel units, pixel centres
 * at i + 0.5).  Returns 0, or -1 outside the disc (o untouched). */
int mb_device_view(const struct mb_device *d, double x, double y, double o[3]);
/* The image point of direction o; -1 if o is outside the acceptance cone. */
int mb_device_pixel(const struct mb_device *d, const double o[3], double *x, double *y);
/* 1 if the centre of pixel (i, j) is occluded by the hole */
int mb_device_in_hole(const struct mb_device *d, int i, int j);
/* Top-left pixel of the crop (the disc's bounding square). */
void mb_device_crop_origin(const struct mb_device *d, int *x0, int *y0);

/* The colour sensor: a raw Bayer mosaic in BGGR order, as the paper's
 * Firefly MV colour model delivers it.  Row 0 reads B G B G ..., row 1
 * G R G R ...; frame pixel (i, j) sees the channel mb_bayer_bggr(i, j)
 * (0 red, 1 green, 2 blue) only.  The phase is that of the whole frame,
 * whatever the crop. */
int mb_bayer_bggr(int i, int j);

#endif
