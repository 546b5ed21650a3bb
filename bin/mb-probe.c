/*
 * mb-probe - the light field of each key photo from the mirror ball in it
 * (paper sec. 4.2): each light cell of the sample's hemisphere is traced back
 * to the ball point that mirrors it into the camera, the photo read there and
 * divided by the ball's reflectance; cells the ball cannot show are marked.
 * Equirectangular environment maps are accepted too (-e).  Output: an
 * mblight.5 stream on the light discretisation of mb-proj.h.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "photo/mb-camera.h"
#include "photo/mb-ball.h"
#include "photo/mb-rectify.h"

static const char usage[] =
	"mb-probe [-C camera] [-b cx,cy,r] [-a r0] [-l light_res] [-S super] [-o lights.mbs] "
	"photo.exr ... | -E list | -e map [-s scale] [-v x,y,z]";

struct options {
	const char *camera, *out, *list, *envmap; /* -C -o -E -e */
	double ball[3], view[3], r0, scale;       /* -b -v -a -s */
	int have_ball, have_view, res, super;     /* -l -S */
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const struct options defaults = { .r0 = 0.6, .scale = 1, .res = 32 };
	int c;
	*o = defaults;
	while ((c = getopt(argc, argv, "C:b:a:l:S:o:E:e:s:v:")) != -1) {
		switch (c) {
		case 'C': o->camera = optarg; break;
		case 'b':
			if (mb_opt_reals(optarg, o->ball, 3, -1e7, 1e7, "-b") != 3 ||
				!(o->ball[2] > 1))
				mb_usage_error("-b: expected cx,cy,r (pixels, r > 1)");
			o->have_ball = 1;
			break;
		case 'a': o->r0 = mb_opt_real(optarg, 0.01, 1, "-a"); break;
		case 'l': o->res = (int)mb_opt_int(optarg, 1, MB_LIGHT_RES_MAX, "-l"); break;
		case 'S': o->super = (int)mb_opt_int(optarg, 1, 64, "-S"); break;
		case 'o': o->out = optarg; break;
		case 'E': o->list = optarg; break;
		case 'e': o->envmap = optarg; break;
		case 's': o->scale = mb_opt_real(optarg, 0, 1e9, "-s"); break;
		case 'v':
			if (mb_opt_reals(optarg, o->view, 3, -1, 1, "-v") != 3)
				mb_usage_error("-v: expected x,y,z");
			o->have_view = 1;
			break;
		default: mb_usage();
		}
	}
	/* about 8 sub-directions across a cell of the default 32 x 32 grid */
	int per = (8 * 32 + o->res - 1) / o->res;
	if (!o->super)
		o->super = per < 4 ? 4 : per > 32 ? 32 : per;
	if (o->envmap) {
		if (o->list || optind != argc || o->have_ball)
			mb_usage_error("-e takes a map, not photos or a ball");
		if (!o->have_view && !o->camera)
			mb_usage_error("-e: no view (-v or -C)");
	} else {
		if (!o->camera)
			mb_usage_error("no camera calibration (-C)");
		if (o->list)
			mb_operands(
				argc, argv, 0, 0, "-E names the photos; no file arguments", NULL);
	}
}

/* The camera (if any) and the view; the view normalised. */
static void
load_camera(struct options *o, struct mb_camera *cam)
{
	memset(cam, 0, sizeof *cam);
	if (o->camera)
		mb_camera_load(o->camera, cam);
	if (o->camera && !o->have_view)
		memcpy(o->view, cam->view, sizeof o->view);
	double vn = sqrt(
		o->view[0] * o->view[0] + o->view[1] * o->view[1] + o->view[2] * o->view[2]);
	if (!(vn > 0) || !(o->view[2] > 0)) {
		if (o->have_view)
			mb_usage_error("-v: not a direction above the horizon");
		/* the view is the camera file's, from its pose */
		mb_die("%s: T: the pose gives no view from above the sample (T too large?)",
			o->camera);
	}
	for (int k = 0; k < 3; k++)
		o->view[k] /= vn;
}

/* The ball from -b or the camera file, checked against the image. */
static void
find_ball(struct options *o, const struct mb_camera *cam, struct mb_ball *ball)
{
	if (!o->have_ball && !cam->has_ball)
		mb_usage_error("no ball (-b, or BALL in %s)", o->camera);
	if (!o->have_ball)
		memcpy(o->ball, cam->ball, sizeof o->ball);
	const double *b = o->ball;
	if (b[0] < 0 || b[1] < 0 || b[0] > cam->width || b[1] > cam->height ||
		b[2] > cam->width + cam->height)
		mb_die("-b %g,%g,%g: the ball is not in the %dx%d image", b[0], b[1], b[2],
			cam->width, cam->height);
	mb_ball_init(ball, cam, o->ball, o->r0);
}

static void
write_lights(const struct options *o, const struct mb_ball_sampling *s, int n, const float *rad)
{
	struct mbs_header h;
	size_t cells = s->cells;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "N", "%d", n);
	mbs_set(&h, "LIGHT_RES", "%d", o->res);
	mbs_set(&h, "VIEW", "%.9g,%.9g,%.9g", o->view[0], o->view[1], o->view[2]);
	if (o->camera)
		mbs_set(&h, "CAMERA", "%s", o->camera);
	if (o->envmap) {
		mbs_set(&h, "ENVMAP", "%s", o->envmap);
		mbs_set(&h, "ENV_SCALE", "%.9g", o->scale);
	} else {
		mbs_set(&h, "BALL", "%.9g,%.9g,%.9g", o->ball[0], o->ball[1], o->ball[2]);
		mbs_set(&h, "BALL_R0", "%.9g", o->r0);
		mbs_set(&h, "UNSEEN", "%zu", s->unseen);
	}
	h.count = n;
	int fr = mbs_add_field(&h, "radiance", MBS_F32, 3 * cells);
	int fs = mbs_add_field(&h, "seen", MBS_F32, cells);
	unsigned char *rec = mb_calloc(1, h.record_size);
	struct mbs_writer *w = mbs_create(o->out, &h);
	for (int j = 0; j < n; j++) {
		mbs_put_f32(&h.fields[fr], rec, rad + 3 * cells * j);
		mbs_put_f32(&h.fields[fs], rec, s->seen);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	mbs_header_free(&h);
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	struct mb_camera cam;
	struct mb_ball ball;
	struct mb_ball_sampling s;
	char **photos;
	int n;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	load_camera(&o, &cam);
	if (o.envmap) {
		n = 1;
		photos = (char **)&o.envmap;
	} else {
		photos = mb_photo_list(o.list, argc - optind, argv + optind, &n);
	}
	if (!o.envmap)
		find_ball(&o, &cam, &ball);
	mb_ball_sampling_init(&s, o.envmap ? NULL : &ball, o.scale, o.res, o.super);
	if (!o.envmap && s.unseen == s.cells)
		mb_die("-b %g,%g,%g: the ball shows none of the sample's hemisphere", o.ball[0],
			o.ball[1], o.ball[2]);
	if (!o.envmap && s.unseen)
		mb_warn("the ball cannot show %zu of %zu light cells (marked in the field 'seen')",
			s.unseen, s.cells);
	float *rad = mb_mallocarray(3 * s.cells * n, sizeof *rad);
	for (int j = 0; j < n; j++) {
		struct mb_image img;
		int ch[3];
		mb_image_load(photos[j], &img);
		mb_photo_channels(&img, ch);
		if (!o.envmap && (img.width != cam.width || img.height != cam.height))
			mb_die("%s: %dx%d, but the camera's images are %dx%d", photos[j], img.width,
				img.height, cam.width, cam.height);
		mb_ball_lights(&s, &img, ch, photos[j], rad + 3 * s.cells * j);
		mb_image_free(&img);
	}
	write_lights(&o, &s, n, rad);
	free(rad);
	mb_ball_sampling_free(&s);
	if (!o.envmap)
		mb_photo_list_free(o.list, photos, n);
	return 0;
}
