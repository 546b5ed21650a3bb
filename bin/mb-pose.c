/*
 * mb-pose - the camera's pose relative to the sample from the image
 * positions of its four corner marks and the camera's intrinsics, through
 * the plane homography (paper sec. 4.2); prints o* at the sample centre and
 * writes the camera calibration file (formats/mbcamera.5).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "photo/mb-camera.h"


static const char usage[] =
	"mb-pose [-f focal_mm] [-x sensor_mm] [-F focal_px] [-i width,height | -I image] "
	"[-p cx,cy] [-s width,height] [-K camera] [-b cx,cy,r] -c x0,y0,x1,y1,x2,y2,x3,y3 "
	"[-o camera]";

/* the largest angle between o* and a corner's own view of the camera: how
 * far the constant-o* assumption of the paper is off on this sample */
static double
view_spread(const struct mb_camera *c)
{
	double worst = 0;
	for (int k = 0; k < 4; k++) {
		double x[3] = { ((k & 1) - 0.5) * c->sample[0], ((k >> 1) - 0.5) * c->sample[1],
			0 };
		double o[3], n = 0, d = 0;
		for (int a = 0; a < 3; a++) {
			o[a] = c->centre[a] - x[a];
			n += o[a] * o[a];
		}
		for (int a = 0; a < 3; a++)
			d += o[a] / sqrt(n) * c->view[a];
		worst = fmax(worst, acos(fmax(-1, fmin(1, d))));
	}
	return worst;
}

struct options {
	const char *out, *image, *known;             /* -o -I -K */
	double focal, sensor, fpx, size[2], dims[2]; /* -f -x -F -s -i */
	double pp[2], corners[8], ball[3];           /* -p -c -b */
	int have_pp, have_corners, have_ball;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	int c;
	o->sensor = 22.5;
	while ((c = getopt(argc, argv, "f:x:F:i:I:p:s:K:b:c:o:")) != -1) {
		switch (c) {
		case 'f': o->focal = mb_opt_real(optarg, 0.1, 1e5, "-f"); break;
		case 'x': o->sensor = mb_opt_real(optarg, 0.1, 1e4, "-x"); break;
		case 'F': o->fpx = mb_opt_real(optarg, 1, 1e7, "-F"); break;
		case 'i':
			if (mb_opt_reals(optarg, o->dims, 2, 1, MB_IMAGE_MAX_DIM, "-i") != 2 ||
				o->dims[0] != floor(o->dims[0]) || o->dims[1] != floor(o->dims[1]))
				mb_usage_error("-i: expected width,height in pixels");
			break;
		case 'I': o->image = optarg; break;
		case 'p':
			if (mb_opt_reals(optarg, o->pp, 2, -1e7, 1e7, "-p") != 2)
				mb_usage_error("-p: expected cx,cy");
			o->have_pp = 1;
			break;
		case 's':
			if (mb_opt_reals(optarg, o->size, 2, 1e-6, 1e6, "-s") != 2)
				mb_usage_error("-s: expected width,height in metres");
			break;
		case 'K': o->known = optarg; break;
		case 'b':
			if (mb_opt_reals(optarg, o->ball, 3, -1e7, 1e7, "-b") != 3 ||
				!(o->ball[2] > 0))
				mb_usage_error("-b: expected cx,cy,r with r > 0");
			o->have_ball = 1;
			break;
		case 'c':
			if (mb_opt_reals(optarg, o->corners, 8, -1e9, 1e9, "-c") != 8)
				mb_usage_error(
					"-c: expected 8 numbers, the four corners x,y in order");
			o->have_corners = 1;
			break;
		case 'o': o->out = optarg; break;
		default: mb_usage();
		}
	}
	mb_no_operands(argc, argv);
	if (!o->have_corners)
		mb_usage_error("no corners (-c)");
}

/* Intrinsics and sample size: of an earlier calibration (-K), else from
 * the options. */
static void
intrinsics(struct options *o, struct mb_camera *cam)
{
	memset(cam, 0, sizeof *cam);
	if (o->known) {
		mb_camera_load(o->known, cam);
		if (o->size[0] > 0) {
			cam->sample[0] = o->size[0];
			cam->sample[1] = o->size[1];
		}
		if (!o->have_ball && cam->has_ball) {
			memcpy(o->ball, cam->ball, sizeof o->ball);
			o->have_ball = 1;
		}
		cam->has_ball = cam->has_corners = 0;
		return;
	}
	if (o->image) {
		struct mb_image img;
		mb_image_load(o->image, &img);
		o->dims[0] = img.width;
		o->dims[1] = img.height;
		mb_image_free(&img);
	}
	if (!(o->dims[0] > 0))
		mb_usage_error("no image size (-i or -I)");
	if (!(o->focal > 0) && !(o->fpx > 0))
		mb_usage_error("no focal length (-f or -F)");
	mb_camera_intrinsics(cam, (int)o->dims[0], (int)o->dims[1], o->focal > 0 ? o->focal : 1,
		o->focal > 0 ? o->sensor : 1);
	if (o->fpx > 0)
		cam->fx = cam->fy = o->fpx;
	cam->sample[0] = o->size[0] > 0 ? o->size[0] : 1;
	cam->sample[1] = o->size[1] > 0 ? o->size[1] : 1;
}

int
main(int argc, char **argv)
{
	struct options o = { 0 };
	struct mb_camera cam;
	const char *err;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	intrinsics(&o, &cam);
	if (o.have_pp) {
		cam.cx = o.pp[0];
		cam.cy = o.pp[1];
	}
	if ((err = mb_camera_pose(&cam, o.corners)))
		mb_die("-c: %s", err);
	if (o.have_ball) {
		const double *b = o.ball;
		if (b[0] + b[2] < 0 || b[1] + b[2] < 0 || b[0] - b[2] > cam.width ||
			b[1] - b[2] > cam.height)
			mb_die("-b: the ball is not in the image");
		memcpy(cam.ball, o.ball, sizeof o.ball);
		cam.has_ball = 1;
	}
	if (o.out)
		mb_camera_save(o.out, &cam, mb_cmdline());
	printf("o_star %.9g,%.9g,%.9g\n", cam.view[0], cam.view[1], cam.view[2]);
	printf("view_deg %.6f\n", acos(fmax(-1, fmin(1, cam.view[2]))) * 180 / MB_PI);
	printf("azimuth_deg %.6f\n", atan2(cam.view[1], cam.view[0]) * 180 / MB_PI);
	printf("distance %.9g\n", cam.distance);
	printf("view_spread_deg %.6f\n", view_spread(&cam) * 180 / MB_PI);
	mb_close_stdout();
	return 0;
}
