/*
 * mb-camera.h - the pinhole camera of the key photographs (paper sec. 4.2):
 * intrinsics, pose relative to the sample, the plane homography of the
 * sample, pose from the four corner marks, and the camera calibration file
 * (formats/mbcamera.5).  Code in lib/photo/camera.c.
 *
 * Frames.  The sample frame has its origin at the sample centre, z the
 * sample normal, x along the texel columns (u), y along the rows (v); the
 * sample covers x in [-SW/2, SW/2], y in [-SH/2, SH/2] metres.  Texel
 * coordinates (u, v) in [0, 1]^2 are x = (u - 1/2) SW, y = (v - 1/2) SH;
 * texel (i, j) of a W x H grid covers u in [i/W, (i+1)/W], v in [j/H, (j+1)/H].
 * The camera frame has x right, y down, z forward; a sample-frame point X is
 * X_c = R X + t in it.  Pixels: pixel (i, j) covers [i, i+1) x [j, j+1), its
 * centre is (i + 1/2, j + 1/2); a camera-frame point projects to
 * (fx X_c.x / X_c.z + cx, fy X_c.y / X_c.z + cy).
 */
#ifndef MB_CAMERA_H
#define MB_CAMERA_H

struct mb_camera {
	int width, height;     /* image size, pixels */
	double fx, fy, cx, cy; /* intrinsics, pixels */
	double R[9];           /* sample -> camera rotation, row-major */
	double t[3];           /* sample origin in the camera frame, metres */
	double sample[2];      /* SW, SH: the sample's size, metres */
	/* derived by mb_camera_update: */
	double H[9];      /* (u, v, 1) -> pixel, homogeneous, H[8] = 1 */
	double centre[3]; /* camera centre in the sample frame */
	double view[3];   /* o*: unit, sample centre -> camera */
	double distance;  /* |centre| */
	/* optional: the mirror ball's image circle (centre, radius, pixels) */
	int has_ball;
	double ball[3];
	/* optional: the four corner marks as measured, pixels */
	int has_corners;
	double corners[8];
};

/* Intrinsics from a focal length and a sensor width (mm), square pixels,
 * principal point at the image centre. */
void
mb_camera_intrinsics(struct mb_camera *c, int width, int height, double focal_mm, double sensor_mm);
/* Derives H, centre, view and distance from the pose. */
void mb_camera_update(struct mb_camera *c);

/* A camera-frame point to pixels; returns 0, or -1 behind the camera. */
int mb_camera_project_c(const struct mb_camera *c, const double xc[3], double px[2]);
/* A sample-frame point to pixels; returns 0, or -1 behind the camera. */
int mb_camera_project(const struct mb_camera *c, const double x[3], double px[2]);
/* The unit ray through pixel position px, in the camera frame. */
void mb_camera_ray_c(const struct mb_camera *c, const double px[2], double d[3]);
/* Sample-frame direction d to the camera frame (R d), and back (R^T d). */
void mb_camera_to_cam(const struct mb_camera *c, const double d[3], double dc[3]);
void mb_camera_to_sample(const struct mb_camera *c, const double dc[3], double d[3]);
/* Texel coordinates (u, v) to pixels through H. */
void mb_camera_uv_to_px(const struct mb_camera *c, double u, double v, double px[2]);

/*
 * The homography taking four points src (x, y pairs) to dst: H (row-major,
 * H[8] = 1).  Returns NULL, or a static message: "degenerate" when three of
 * either set are (nearly) collinear or the system is singular.
 */
const char *mb_homography4(const double src[8], const double dst[8], double H[9]);

/*
 * The pose from the image positions of the sample's corners (u, v) = (0, 0),
 * (1, 0), (1, 1), (0, 1), in that order, given intrinsics and c->sample:
 * fills R, t, sets has_corners and corners and updates.  Returns NULL, or a
 * static message: a corner outside the image, a degenerate quadrilateral
 * (collinear or crossed corners), corners in mirrored order (the sample
 * would face away from the camera), or the plane behind the camera.
 */
const char *mb_camera_pose(struct mb_camera *c, const double corners[8]);

/* The calibration file (formats/mbcamera.5).  load dies "path: ..." on any
 * problem; save writes path.tmp and renames it into place. */
void mb_camera_load(const char *path, struct mb_camera *c);
void mb_camera_save(const char *path, const struct mb_camera *c, const char *comment);

#endif
