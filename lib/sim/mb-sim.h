/*
 * mb-sim.h - the simulators (lib/sim, the archive libmbsim.a): a virtual
 * material and the virtual devices that look at it.  Only mb-synth and the
 * test drivers link it; no capture or reconstruction tool carries any of it
 * (tests/layers.test), so what is simulated cannot leak into what measures.
 *
 * lib/sim, the simulators' archive (obj/libmbsim.a), above every layer of
 * libmb and linked only by mb-synth and the test drivers, never by a capture
 * or reconstruction tool (tests/layers.test): virtual materials, lights and
 * devices — what the probe's camera and the key camera would record of a
 * ground-truth SVBRDF, noise and quantisation included.
 *
 *	noise.c         seed mixing and coordinate noise (pure functions)
 *	materials.c     the procedural materials of mb-synth -m
 *	sample.c        the virtual sample: every texel's truth
 *	lights.c        disk lights and an environment on the light grid
 *	keys.c          the key images of eq. 2 under those lights
 *	reps.c          representatives drawn from the sample
 *	probe-frames.c  what the condenser probe's camera sees (sec. 4.1)
 *	sensor.c        exposure, noise and quantisation of a camera sensor
 *	write.c         the one loop that writes a stream of records
 *	synth-probe.c   mb-synth probe: frame streams of the probe
 *	synth-photos.c  mb-synth photos: the key photographs of phase 2
 *
 * mb-synth's devices are modes named by its first argument, each implemented
 * in its own lib/sim/synth-MODE.c and listed in bin/mb-synth.c's table of
 * modes:
 *
 *	mb-synth probe ...    what the condenser probe's camera sees (sec. 4.1)
 *	mb-synth photos ...   the key photographs of phase 2 (sec. 4.2)
 *
 * A mode's function takes the arguments after the mode word (argv[0] is the
 * mode word itself, so getopt works as usual) and returns the exit status.
 */
#ifndef MB_SIM_H
#define MB_SIM_H

#include <stddef.h>
#include <stdint.h>

struct mb_brdf;
struct mb_brdf_fields;
struct mb_truth_lib;
struct mb_truth_model;
struct mb_device;
struct mb_framestream;
struct mb_rng;
struct mb_truth;
struct mbs_header;

typedef int mb_synth_mode_fn(int argc, char **argv);

struct mb_synth_mode {
	const char *name;
	mb_synth_mode_fn *fn;
	const char *what;
};

/* synth-photos.c: the key photographs of phase 2 (man/mb-synth.1, PHOTOS) */
mb_synth_mode_fn mb_synth_photos;
/* synth-probe.c: the condenser probe's frames at truth texels (man/mb-synth.1, PROBE) */
mb_synth_mode_fn mb_synth_probe;

/* ---- write.c ---- */

/* fills record k (zeroed before the first record only) */
typedef void mb_sim_fill_fn(void *ctx, size_t k, unsigned char *rec);
/* Writes the h->count records of stream path (header h) as fill makes them. */
void
mb_sim_write_records(const char *path, const struct mbs_header *h, mb_sim_fill_fn *fill, void *ctx);

/* ---- noise.c: pure functions of (seed, inputs) ---- */

/* splitmix64's finaliser, and the whole splitmix64 step (the golden-ratio
 * increment, then the finaliser) */
uint64_t mb_sim_mix64(uint64_t z);
uint64_t mb_sim_splitmix(uint64_t z);
/* a hash of (seed, a, b), and the same as a uniform double in [0, 1) */
uint64_t mb_sim_hash3(uint64_t seed, int64_t a, int64_t b);
double mb_sim_hash01(uint64_t seed, int64_t a, int64_t b);
/* lattice value noise in [0, 1], C2 between lattice points */
double mb_sim_value_noise(uint64_t seed, double x, double y);
/* a few octaves of it, rescaled so that the result spreads over most of [0, 1] */
double mb_sim_fbm(uint64_t seed, double x, double y, int octaves);
/* Voronoi regions of jittered lattice points: the id of the nearest one */
uint64_t mb_sim_voronoi(uint64_t seed, double x, double y);

/* ---- materials.c ---- */

/* the truth of the texel at (x, y), in [0, 1] along the sample's longer side */
typedef void mb_sim_material_fn(uint64_t seed, double x, double y, struct mb_truth *t);

struct mb_sim_material {
	const char *name;
	mb_sim_material_fn *fn;
	const char *what;
	/* 1: a spatially varying frame (sec. 3.4); representatives are written
	 * in the texel's local frame (lobe angle 0, normal +z) */
	int local;
	int measured; /* measured tables it uses (mb-synth -F), table k at param 0 = k */
};
extern const struct mb_sim_material mb_sim_materials[];
extern const int mb_sim_nmaterials;
/* NULL for an unknown name */
const struct mb_sim_material *mb_sim_material_find(const char *name);

/* ---- sample.c ---- */

struct mb_sim_sample {
	int width, height;
	struct mb_truth *texel;   /* width * height, values as stored (f32) */
	int kinds;                /* 1: some texel is not microfacet (mbtruth.5 version 2) */
	struct mb_truth_lib *lib; /* the measured tables texels name (NULL: none) */
};
/* The material at every texel centre, each rounded through a truth record;
 * lib: the measured tables the material may use (NULL: none), kept by s. */
void mb_sim_sample_make(struct mb_sim_sample *s, const struct mb_sim_material *m,
	struct mb_truth_lib *lib, uint64_t seed, int width, int height);
/* The texels of a truth.mbs (formats/mbtruth.5) and its measured tables,
 * and a copy of its header in *hdr (initialised here); returns its
 * TRUTH_RES.  Dies "path: ..." on a stream that is not a whole spatial
 * truth. */
int mb_sim_sample_load(struct mb_sim_sample *s, const char *path, struct mbs_header *hdr);
void mb_sim_sample_free(struct mb_sim_sample *s);

/* ---- lights.c ---- */

struct mb_sim_light_opts {
	int res, n;         /* LIGHT_RES, lights */
	double view_deg;    /* o* this far from the normal, toward +x */
	double disk_radius; /* radians; 0: no disk */
	const char *envmap; /* NULL: none */
	double env_scale;   /* its mean luminance over the hemisphere */
};

struct mb_sim_lights {
	int res, n;      /* LIGHT_RES, N */
	size_t cells;    /* res^2 */
	double view[3];  /* o* */
	double *dirs;    /* 3 cells: cell centres */
	double *centre;  /* 3 n: disk centres */
	float *radiance; /* n x 3 cells */
	double radius, edge, disk_radiance, env_scale, env_mean;
};
/* Disk centres the way a person waves a lamp so that highlights show
 * everywhere (lights.c), each disk and the environment averaged over every
 * light cell. */
void mb_sim_lights_make(struct mb_sim_lights *L, const struct mb_sim_light_opts *o, uint64_t seed);
void mb_sim_lights_free(struct mb_sim_lights *L);
/* The keys of a light set (formats/mblight.5) that both the key simulator
 * and the photo simulator write: N, LIGHT_RES, VIEW and the disk's
 * DISK_RADIUS, DISK_EDGE, DISK_RADIANCE. */
void mb_sim_light_header(struct mbs_header *h, int n, int res, const double view[3], double radius,
	double edge, double radiance);
/* The disk light's edge: 1 inside the disk of angular `radius`, 0 outside, a
 * smoothstep of full width `edge` between (angles in radians). */
double mb_sim_disk_weight(double angle, double radius, double edge);
/* supersamples per light cell side: about 0.7 degrees apart at any LIGHT_RES */
int mb_sim_light_super(int res);
/* the s x s sub-directions of light cell (i, j), row by row, into d[3 s^2] */
void mb_sim_cell_subdirs(int res, int s, int i, int j, double *d);

/* ---- keys.c ---- */

#define MB_SIM_KEYS_BATCH 4096 /* texels of one batch */

struct mb_sim_keys {
	const struct mb_sim_sample *s;
	const struct mb_sim_lights *L;
	int truth_res;
	double noise;
	uint64_t noise_seed;
	float *light_matrix; /* 3 channels x N x cells: cos * L * 2pi/r^2 */
	size_t first, count; /* the batch: its first texel and size */
	float *out;          /* count x 3N */
};
/* Keys at o* (L->view), multiplicative noise of rms `noise` drawn from seed. */
void mb_sim_keys_init(struct mb_sim_keys *k, const struct mb_sim_sample *s,
	const struct mb_sim_lights *L, int truth_res, double noise, uint64_t seed);
/* The keys of texels first .. first + k->count - 1 (at most MB_SIM_KEYS_BATCH),
 * 3N floats a texel; valid until the next call.  Dies on a key not finite. */
const float *mb_sim_keys_batch(struct mb_sim_keys *k, size_t first, int threads);
void mb_sim_keys_free(struct mb_sim_keys *k);

/* ---- reps.c ---- */

/* m representative records (malloc'd, m x record_size, layout f) of m
 * distinct texels drawn with seed (m <= texels), tabulated at ndf_res;
 * local: in the texel's own frame.  Only microfacet texels have exact
 * representatives: dies "texel x,y: truth kind K has no representative" on
 * a drawn texel of another kind. */
unsigned char *mb_sim_reps(const struct mb_sim_sample *s, size_t m, int ndf_res, int local,
	uint64_t seed, const struct mb_brdf_fields *f, size_t record_size, int threads);

/* ---- probe-frames.c: the condenser probe's camera (lib/probe/mb-device.h) ---- */

/* The mono sensor's view of an RGB BRDF value under LED l: the colour-
 * weighted mean sum_c colour_c rho_c / sum_c colour_c.  This is what eq. 18
 * recovers from a monochrome camera. */
double mb_sim_mono(const struct mb_device *d, int l, const double rgb[3]);
/* What a pixel behind the filter of `channel` sees of an RGB BRDF value
 * under LED l: colour_channel rho_channel.  The colour checker calibrates
 * each LED through the camera, so colour[] holds the LED's spectrum and
 * the filters' response together, and eq. 18 per channel divides by
 * (n.i_l) L_l colour_c. */
double mb_sim_filtered(const struct mb_device *d, int l, const double rgb[3], int channel);
/* The solid angle of view directions that the pixel centred at (x, y) sees
 * (sr; 0 outside the disc): what a renderer of the camera passes to
 * mb_brdf_eval as footprint, so that a lobe narrower than a pixel is
 * integrated over it rather than hit or missed at its centre. */
double mb_sim_pixel_solid_angle(const struct mb_device *d, double x, double y);
/*
 * The radiance G_l(u) of eq. 18, G = L_l (n.i_l) rho(o(u), i_l), for every
 * pixel of the frame: 0 outside the disc and in the hole (the LED housing is
 * dark).  rho is the truth model m (mb_truth_eval, in the texel's shading
 * frame), seen through mb_sim_mono, or (colour) through the filter of the
 * pixel's Bayer channel (mb_bayer_bggr, mb_sim_filtered).  The unit is the
 * sensor's: full scale per second of exposure at gain 1.
 */
void mb_sim_probe_radiance(const struct mb_device *d, const struct mb_truth_model *m, int led,
	int colour, float *out);
/* The true reflectance under LED led over the crop, 0 outside the disc:
 * mono (crop^2), or (colour) RGB with the channels innermost (3 crop^2). */
void mb_sim_probe_reflectance(const struct mb_device *d, const struct mb_truth_model *m, int led,
	int colour, float *out);
/* One record of a frame stream (formats/mbframe.5) in rec: the frame pix of
 * f->npix samples, at timestamp 0. */
void mb_sim_frame_put(const struct mb_framestream *f, unsigned char *rec, int point, int led,
	double exposure, int64_t sequence, const uint16_t *pix);

/* ---- sensor.c ---- */

struct mb_sim_sensor {
	int bits;          /* 8 or 12: quantisation of the output */
	double full_well;  /* electrons at full scale (shot noise); 0: none */
	double read_noise; /* rms, in units of full scale; 0: none */
	double gain;       /* linear gain */
};
/* Sensor defaults: 12 bits, 10000 e-, read noise 1 DN of 12 bits, gain 1. */
void mb_sim_sensor_default(struct mb_sim_sensor *s);
/* A frame exposed for `exposure` seconds: value = G t gain, shot and read
 * noise drawn from rng, quantised to 2^bits - 1 levels and clipped (the
 * saturation).  n pixels. */
void mb_sim_sensor_expose(const struct mb_sim_sensor *s, const float *radiance, size_t n,
	double exposure, struct mb_rng *rng, uint16_t *out);

#endif
