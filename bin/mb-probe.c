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

/* the steepest ball normal used, from the direction toward the camera */
#define MAX_NORMAL_DEG 80.0

static const char usage[] =
	"mb-probe [-C camera] [-b cx,cy,r] [-a r0] [-l light_res] [-S super] [-o lights.mbs] "
	"photo.exr ... | -E list | -e map [-s scale] [-v x,y,z]";

struct probe {
	const struct mb_camera *cam;
	double B[3]; /* ball centre, camera frame, in ball radii */
	double r0;
	double ball[3]; /* image circle */
};

/* bilinear read at continuous pixel position (pixel centres at i + 1/2) */
static void
bilinear(const struct mb_image *img, const int ch[3], double x, double y, double rgb[3])
{
	double fx = x - 0.5, fy = y - 0.5;
	int x0 = (int)floor(fx), y0 = (int)floor(fy);
	double ax = fx - x0, ay = fy - y0;
	int x1 = x0 + 1, y1 = y0 + 1;
	if (x0 < 0)
		x0 = 0;
	if (y0 < 0)
		y0 = 0;
	if (x1 > img->width - 1)
		x1 = img->width - 1;
	if (y1 > img->height - 1)
		y1 = img->height - 1;
	if (x0 > img->width - 1)
		x0 = img->width - 1;
	if (y0 > img->height - 1)
		y0 = img->height - 1;
	for (int c = 0; c < 3; c++) {
		const float *p = img->pixels;
		int nc = img->channels, k = ch[c];
		double v00 = p[((size_t)y0 * img->width + x0) * nc + k],
		       v10 = p[((size_t)y0 * img->width + x1) * nc + k];
		double v01 = p[((size_t)y1 * img->width + x0) * nc + k],
		       v11 = p[((size_t)y1 * img->width + x1) * nc + k];
		rgb[c] = (1 - ay) * ((1 - ax) * v00 + ax * v10) + ay * ((1 - ax) * v01 + ax * v11);
	}
}

/*
 * The pixel at which the ball mirrors the sample-frame direction d into the
 * camera, and the cosine between the ball normal there and the ray back to
 * the camera.  Returns 0, or -1 when the ball cannot show d.
 */
static int
ball_pixel(const struct probe *p, const double d[3], double px[2], double *cosine)
{
	double dc[3], e[3], n[3], P[3], len;
	mb_camera_to_cam(p->cam, d, dc);
	len = sqrt(p->B[0] * p->B[0] + p->B[1] * p->B[1] + p->B[2] * p->B[2]);
	for (int k = 0; k < 3; k++)
		e[k] = p->B[k] / len;
	/* the mirror normal bisects the reflected direction and the way back */
	for (int it = 0; it < 8; it++) {
		double nn = 0, pe = 0;
		for (int k = 0; k < 3; k++) {
			n[k] = dc[k] - e[k];
			nn += n[k] * n[k];
		}
		nn = sqrt(nn);
		if (!(nn > 1e-12))
			return -1;
		for (int k = 0; k < 3; k++) {
			n[k] /= nn;
			P[k] = p->B[k] + n[k];
			pe += P[k] * P[k];
		}
		pe = sqrt(pe);
		for (int k = 0; k < 3; k++)
			e[k] = P[k] / pe;
	}
	double c = -(e[0] * n[0] + e[1] * n[1] + e[2] * n[2]);
	if (!(c > cos(MAX_NORMAL_DEG * MB_PI / 180)))
		return -1;
	if (mb_camera_project_c(p->cam, P, px) != 0)
		return -1;
	/* inside the image, and a pixel clear of the ball's outline */
	double dx = px[0] - p->ball[0], dy = px[1] - p->ball[1];
	if (px[0] < 0.5 || px[1] < 0.5 || px[0] > p->cam->width - 0.5 ||
		px[1] > p->cam->height - 0.5 ||
		dx * dx + dy * dy > (p->ball[2] - 1) * (p->ball[2] - 1))
		return -1;
	*cosine = c;
	return 0;
}

static int
find_channels(const struct mb_image *img, int ch[3])
{
	static const char *const names[3] = { "R", "G", "B" };
	for (int c = 0; c < 3; c++) {
		ch[c] = -1;
		for (int k = 0; k < img->channels; k++)
			if (img->names && img->names[k] && strcmp(img->names[k], names[c]) == 0)
				ch[c] = k;
	}
	if (ch[0] >= 0 && ch[1] >= 0 && ch[2] >= 0)
		return 0;
	if (img->channels >= 3) {
		ch[0] = 0, ch[1] = 1, ch[2] = 2;
		return 0;
	}
	ch[0] = ch[1] = ch[2] = 0;
	return 0;
}


int
main(int argc, char **argv)
{
	const char *campath = NULL, *out = NULL, *list = NULL, *envmap = NULL;
	double ball[3], view[3], r0 = 0.6, scale = 1;
	int have_ball = 0, have_view = 0, res = 32, super = 0, c, n;
	char **photos;
	struct mb_camera cam;
	struct probe pr = { 0 };

	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "C:b:a:l:S:o:E:e:s:v:")) != -1) {
		switch (c) {
		case 'C': campath = optarg; break;
		case 'b':
			if (mb_opt_reals(optarg, ball, 3, -1e7, 1e7, "-b") != 3 || !(ball[2] > 1))
				mb_usage_error("-b: expected cx,cy,r (pixels, r > 1)");
			have_ball = 1;
			break;
		case 'a': r0 = mb_opt_real(optarg, 0.01, 1, "-a"); break;
		case 'l': res = (int)mb_opt_int(optarg, 1, MB_LIGHT_RES_MAX, "-l"); break;
		case 'S': super = (int)mb_opt_int(optarg, 1, 64, "-S"); break;
		case 'o': out = optarg; break;
		case 'E': list = optarg; break;
		case 'e': envmap = optarg; break;
		case 's': scale = mb_opt_real(optarg, 0, 1e9, "-s"); break;
		case 'v':
			if (mb_opt_reals(optarg, view, 3, -1, 1, "-v") != 3)
				mb_usage_error("-v: expected x,y,z");
			have_view = 1;
			break;
		default: mb_usage();
		}
	}
	if (!super)
		super = (8 * 32 + res - 1) / res < 4    ? 4
			: (8 * 32 + res - 1) / res > 32 ? 32
							: (8 * 32 + res - 1) / res;
	if (envmap) {
		if (list || optind != argc || have_ball)
			mb_usage_error("-e takes a map, not photos or a ball");
		if (!have_view && !campath)
			mb_usage_error("-e: no view (-v or -C)");
	} else {
		if (!campath)
			mb_usage_error("no camera calibration (-C)");
		if (list && optind != argc)
			mb_usage_error("-E names the photos; no file arguments");
	}
	memset(&cam, 0, sizeof cam);
	if (campath) {
		mb_camera_load(campath, &cam);
		if (!have_view)
			memcpy(view, cam.view, sizeof view);
	}
	double vn = sqrt(view[0] * view[0] + view[1] * view[1] + view[2] * view[2]);
	if (!(vn > 0) || !(view[2] > 0))
		mb_usage_error("-v: not a direction above the horizon");
	for (int k = 0; k < 3; k++)
		view[k] /= vn;
	if (envmap) {
		n = 1;
		photos = (char **)&envmap;
	} else if (list) {
		photos = mb_read_list(list, &n, "photos");
	} else {
		n = argc - optind;
		photos = argv + optind;
		if (n == 0)
			mb_usage_error("no photos");
	}
	if (!envmap) {
		if (!have_ball && !cam.has_ball)
			mb_usage_error("no ball (-b, or BALL in %s)", campath);
		if (!have_ball)
			memcpy(ball, cam.ball, sizeof ball);
		if (ball[0] < 0 || ball[1] < 0 || ball[0] > cam.width || ball[1] > cam.height ||
			ball[2] > cam.width + cam.height)
			mb_die("-b %g,%g,%g: the ball is not in the %dx%d image", ball[0], ball[1],
				ball[2], cam.width, cam.height);
		pr.cam = &cam;
		pr.r0 = r0;
		memcpy(pr.ball, ball, sizeof ball);
		double px[2] = { ball[0], ball[1] }, u[3], sb = sin(atan(ball[2] / cam.fx));
		mb_camera_ray_c(&cam, px, u);
		for (int k = 0; k < 3; k++)
			pr.B[k] = u[k] / sb;
	}

	size_t cells = (size_t)res * res;
	double *sub = mb_mallocarray(3 * (size_t)super * super * cells, sizeof *sub);
	double *spx = mb_mallocarray(2 * (size_t)super * super * cells, sizeof *spx);
	double *sfr = mb_mallocarray((size_t)super * super * cells, sizeof *sfr);
	float *rad = mb_mallocarray(3 * cells * n, sizeof *rad),
	      *seen = mb_mallocarray(cells, sizeof *seen);
	size_t ns = (size_t)super * super, unseen = 0;
	/* the sub-directions of every cell and, for the ball, where it shows them */
	for (int j = 0; j < res; j++)
		for (int i = 0; i < res; i++) {
			size_t k = (size_t)j * res + i, got = 0;
			for (int b = 0; b < super; b++)
				for (int a = 0; a < super; a++) {
					size_t q = k * ns + (size_t)b * super + a;
					double *d = sub + 3 * q;
					mb_sc_to_dir((i + (a + 0.5) / super) / res,
						(j + (b + 0.5) / super) / res, d);
					sfr[q] = 0;
					if (!envmap &&
						ball_pixel(&pr, d, spx + 2 * q, &sfr[q]) == 0) {
						sfr[q] = mb_fresnel_schlick(r0, sfr[q]);
						got++;
					}
				}
			seen[k] = envmap ? 1.0f : (float)((double)got / ns);
			if (seen[k] < 1)
				unseen++;
		}
	if (!envmap && unseen == cells)
		mb_die("-b %g,%g,%g: the ball shows none of the sample's hemisphere", ball[0],
			ball[1], ball[2]);
	if (!envmap && unseen)
		mb_warn("the ball cannot show %zu of %zu light cells (marked in the field 'seen')",
			unseen, cells);
	for (int j = 0; j < n; j++) {
		struct mb_image img;
		int ch[3];
		mb_image_load(photos[j], &img);
		find_channels(&img, ch);
		if (!envmap && (img.width != cam.width || img.height != cam.height))
			mb_die("%s: %dx%d, but the camera's images are %dx%d", photos[j], img.width,
				img.height, cam.width, cam.height);
		for (size_t k = 0; k < cells; k++) {
			double acc[3] = { 0, 0, 0 }, cnt = 0;
			for (size_t q = k * ns; q < (k + 1) * ns; q++) {
				double rgb[3];
				if (envmap) {
					mb_image_equirect(&img, ch, sub + 3 * q, rgb);
					for (int c2 = 0; c2 < 3; c2++)
						rgb[c2] *= scale;
				} else {
					if (sfr[q] <= 0)
						continue;
					bilinear(&img, ch, spx[2 * q], spx[2 * q + 1], rgb);
					for (int c2 = 0; c2 < 3; c2++)
						rgb[c2] /= sfr[q];
				}
				for (int c2 = 0; c2 < 3; c2++)
					acc[c2] += rgb[c2];
				cnt++;
			}
			for (int c2 = 0; c2 < 3; c2++) {
				double v = cnt > 0 ? acc[c2] / cnt : 0;
				if (!isfinite(v) || v < 0)
					mb_die("%s: light cell %zu: negative or non-finite "
					       "radiance",
						photos[j], k);
				rad[3 * cells * j + 3 * k + c2] = (float)v;
			}
		}
		mb_image_free(&img);
	}

	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mbs_set(&h, "N", "%d", n);
	mbs_set(&h, "LIGHT_RES", "%d", res);
	mbs_set(&h, "VIEW", "%.9g,%.9g,%.9g", view[0], view[1], view[2]);
	if (campath)
		mbs_set(&h, "CAMERA", "%s", campath);
	if (envmap) {
		mbs_set(&h, "ENVMAP", "%s", envmap);
		mbs_set(&h, "ENV_SCALE", "%.9g", scale);
	} else {
		mbs_set(&h, "BALL", "%.9g,%.9g,%.9g", ball[0], ball[1], ball[2]);
		mbs_set(&h, "BALL_R0", "%.9g", r0);
		mbs_set(&h, "UNSEEN", "%zu", unseen);
	}
	h.count = n;
	mbs_add_field(&h, "radiance", MBS_F32, 3 * cells);
	mbs_add_field(&h, "seen", MBS_F32, cells);
	const struct mbs_field *fr = mbs_need_field(&h, "radiance", 0, "lights");
	const struct mbs_field *fs = mbs_need_field(&h, "seen", 0, "lights");
	unsigned char *rec = mb_calloc(1, h.record_size);
	struct mbs_writer *w = mbs_create(out, &h);
	for (int j = 0; j < n; j++) {
		mbs_put_f32(fr, rec, rad + 3 * cells * j);
		mbs_put_f32(fs, rec, seen);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	mbs_header_free(&h);
	free(sub);
	free(spx);
	free(sfr);
	free(rad);
	free(seen);
	if (list && !envmap) {
		for (int j = 0; j < n; j++)
			free(photos[j]);
		free(photos);
	}
	return 0;
}
