/*
 * mb-keys - the key stream from the key photographs (paper sec. 4.2): the
 * sample region of each HDR photo rectified to the W x H texel grid through
 * the homography of a camera calibration, each texel the area-weighted mean
 * of the pixels its footprint covers; one record per texel with its N RGB
 * responses (formats/mbkeys.5).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "photo/mb-camera.h"
#include "photo/mb-rectify.h"

static const char usage[] =
	"mb-keys -C camera [-W width] [-H height] [-L lights.mbs | -l light_res] "
	"[-m box | solve] [-o keys.mbs] photo.exr ... | -E list";

struct options {
	const char *camera, *lights, *out, *list; /* -C -L -o -E */
	int width, height, light_res, solve;      /* -W -H -l -m */
	char **photos;
	int n;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	while ((c = getopt(argc, argv, "C:W:H:L:l:m:o:E:")) != -1) {
		switch (c) {
		case 'C': o->camera = optarg; break;
		case 'W': o->width = (int)mb_opt_int(optarg, 1, MBS_MAX_DIM, "-W"); break;
		case 'H': o->height = (int)mb_opt_int(optarg, 1, MBS_MAX_DIM, "-H"); break;
		case 'L': o->lights = optarg; break;
		case 'l': o->light_res = (int)mb_opt_int(optarg, 1, MB_LIGHT_RES_MAX, "-l"); break;
		case 'm':
			if (strcmp(optarg, "box") == 0)
				o->solve = 0;
			else if (strcmp(optarg, "solve") == 0)
				o->solve = 1;
			else
				mb_usage_error("-m: '%s' is neither box nor solve", optarg);
			break;
		case 'o': o->out = optarg; break;
		case 'E': o->list = optarg; break;
		default: mb_usage();
		}
	}
	if (!o->camera)
		mb_usage_error("no camera calibration (-C)");
	if (o->lights && o->light_res)
		mb_usage_error("-L and -l conflict");
	if (o->list)
		mb_operands(argc, argv, 0, 0, "-E names the photos; no file arguments", NULL);
	o->photos = mb_photo_list(o->list, argc - optind, argv + optind, &o->n);
}

/* The lights' header (lh), checked against the photos and the camera. */
static void
read_lights(struct options *o, const struct mb_camera *cam, struct mbs_header *lh)
{
	mbs_header_init(lh);
	if (!o->lights)
		return;
	struct mbs_reader *rd = mbs_open(o->lights);
	mbs_header_copy(lh, mbs_reader_header(rd));
	mbs_close(rd);
	long long ln = mbs_need_int(lh, "N", 1, 1 << 20, o->lights);
	if (ln != o->n)
		mb_die("%s: N=%lld lights, but %d photos", o->lights, ln, o->n);
	o->light_res = (int)mbs_need_int(lh, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, o->lights);
	if (mbs_get(lh, "VIEW")) {
		double v[3];
		mbs_need_reals(lh, "VIEW", v, 3, o->lights);
		for (int k = 0; k < 3; k++)
			if (!(fabs(v[k] - cam->view[k]) <= 1e-6))
				mb_die("%s: VIEW=%s is not the view of %s", o->lights,
					mbs_get(lh, "VIEW"), o->camera);
	}
}

/* Every photo's three channels into column j of the keys. */
static float *
rectify_photos(const struct options *o, const struct mb_camera *cam)
{
	struct mb_rectify r;
	size_t ntex = (size_t)o->width * o->height, n3 = 3 * (size_t)o->n;
	float *keys = mb_mallocarray(ntex * n3, sizeof *keys);
	mb_rectify_init(&r, cam, o->width, o->height, o->solve, o->camera);
	for (int j = 0; j < o->n; j++) {
		struct mb_image img;
		int ch[3];
		mb_image_load(o->photos[j], &img);
		if (img.width != cam->width || img.height != cam->height)
			mb_die("%s: %dx%d, but the camera's images are %dx%d", o->photos[j],
				img.width, img.height, cam->width, cam->height);
		mb_photo_channels(&img, ch);
		mb_rectify_image(&r, &img, ch, o->photos[j], keys + 3 * (size_t)j, n3);
		mb_image_free(&img);
	}
	mb_rectify_free(&r);
	return keys;
}

static void
write_keys(const struct options *o, const struct mb_camera *cam, struct mbs_header *lh,
	const float *keys)
{
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	if (o->lights) {
		static const char *const copy[] = { "MATERIAL", "SEED", "TRUTH_RES", "DISK_RADIUS",
			"DISK_EDGE", "DISK_RADIANCE", "ENVMAP", "ENV_SCALE" };
		for (size_t k = 0; k < sizeof copy / sizeof *copy; k++)
			if (mbs_get(lh, copy[k]))
				mbs_set(&h, copy[k], "%s", mbs_get(lh, copy[k]));
		mbs_nest(&h, o->lights, lh);
	}
	mbs_set(&h, "N", "%d", o->n);
	mbs_set(&h, "VIEW", "%.9g,%.9g,%.9g", cam->view[0], cam->view[1], cam->view[2]);
	if (o->light_res)
		mbs_set(&h, "LIGHT_RES", "%d", o->light_res);
	mbs_set(&h, "CAMERA", "%s", o->camera);
	mbs_set(&h, "RECTIFY", "%s", o->solve ? "solve" : "box");
	mb_keys_write(o->out, &h, o->width, o->height, 3 * (size_t)o->n, keys);
	mbs_header_free(&h);
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	struct mb_camera cam;
	struct mbs_header lh;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_camera_load(o.camera, &cam);
	if (!o.width && !o.height)
		o.width = o.height = 64;
	else if (!o.width)
		o.width = (int)fmax(1, floor(o.height * cam.sample[0] / cam.sample[1] + 0.5));
	else if (!o.height)
		o.height = (int)fmax(1, floor(o.width * cam.sample[1] / cam.sample[0] + 0.5));
	read_lights(&o, &cam, &lh);
	float *keys = rectify_photos(&o, &cam);
	write_keys(&o, &cam, &lh, keys);
	free(keys);
	mbs_header_free(&lh);
	mb_photo_list_free(o.list, o.photos, o.n);
	return 0;
}
