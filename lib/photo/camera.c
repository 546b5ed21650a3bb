/* camera.c - pinhole camera, sample homography, pose from four corners and
 * the calibration file (formats/mbcamera.5). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "image/mb-image.h"
#include "la/mb-la.h"
#include "photo/mb-camera.h"

void
mb_camera_intrinsics(struct mb_camera *c, int width, int height, double focal_mm, double sensor_mm)
{
	c->width = width;
	c->height = height;
	c->fx = c->fy = focal_mm / sensor_mm * width;
	c->cx = 0.5 * width;
	c->cy = 0.5 * height;
}

static void
mat3_vec(const double M[9], const double v[3], double out[3])
{
	for (int r = 0; r < 3; r++)
		out[r] = M[3 * r] * v[0] + M[3 * r + 1] * v[1] + M[3 * r + 2] * v[2];
}

static void
mat3_mul(const double A[9], const double B[9], double C[9])
{
	for (int r = 0; r < 3; r++)
		for (int k = 0; k < 3; k++)
			C[3 * r + k] = A[3 * r] * B[k] + A[3 * r + 1] * B[3 + k] +
				A[3 * r + 2] * B[6 + k];
}

void
mb_camera_update(struct mb_camera *c)
{
	/* H = K [r1 r2 t] A, A: (u, v, 1) -> (x, y, 1) */
	double K[9] = { c->fx, 0, c->cx, 0, c->fy, c->cy, 0, 0, 1 };
	double P[9], KP[9];
	double A[9] = { c->sample[0], 0, -0.5 * c->sample[0], 0, c->sample[1], -0.5 * c->sample[1],
		0, 0, 1 };
	for (int r = 0; r < 3; r++) {
		P[3 * r] = c->R[3 * r];
		P[3 * r + 1] = c->R[3 * r + 1];
		P[3 * r + 2] = c->t[r];
	}
	mat3_mul(K, P, KP);
	mat3_mul(KP, A, c->H);
	for (int k = 0; k < 9; k++)
		c->H[k] /= c->H[8] != 0 ? c->H[8] : 1;
	/* centre = -R^T t */
	for (int k = 0; k < 3; k++)
		c->centre[k] = -(c->R[k] * c->t[0] + c->R[3 + k] * c->t[1] + c->R[6 + k] * c->t[2]);
	c->distance = sqrt(c->centre[0] * c->centre[0] + c->centre[1] * c->centre[1] +
		c->centre[2] * c->centre[2]);
	for (int k = 0; k < 3; k++)
		c->view[k] = c->distance > 0 ? c->centre[k] / c->distance : 0;
}

int
mb_camera_project_c(const struct mb_camera *c, const double xc[3], double px[2])
{
	if (!(xc[2] > 0))
		return -1;
	px[0] = c->fx * xc[0] / xc[2] + c->cx;
	px[1] = c->fy * xc[1] / xc[2] + c->cy;
	return 0;
}

int
mb_camera_project(const struct mb_camera *c, const double x[3], double px[2])
{
	double xc[3];
	mat3_vec(c->R, x, xc);
	for (int k = 0; k < 3; k++)
		xc[k] += c->t[k];
	return mb_camera_project_c(c, xc, px);
}

void
mb_camera_ray_c(const struct mb_camera *c, const double px[2], double d[3])
{
	d[0] = (px[0] - c->cx) / c->fx;
	d[1] = (px[1] - c->cy) / c->fy;
	d[2] = 1;
	double n = sqrt(d[0] * d[0] + d[1] * d[1] + 1);
	for (int k = 0; k < 3; k++)
		d[k] /= n;
}

void
mb_camera_to_cam(const struct mb_camera *c, const double d[3], double dc[3])
{
	mat3_vec(c->R, d, dc);
}

void
mb_camera_to_sample(const struct mb_camera *c, const double dc[3], double d[3])
{
	for (int k = 0; k < 3; k++)
		d[k] = c->R[k] * dc[0] + c->R[3 + k] * dc[1] + c->R[6 + k] * dc[2];
}

void
mb_camera_uv_to_px(const struct mb_camera *c, double u, double v, double px[2])
{
	const double *H = c->H;
	double w = H[6] * u + H[7] * v + H[8];
	px[0] = (H[0] * u + H[1] * v + H[2]) / w;
	px[1] = (H[3] * u + H[4] * v + H[5]) / w;
}

/* twice the signed area of the triangle a b c */
static double
cross3(const double *a, const double *b, const double *c)
{
	return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}

/* 1 if three of the four points are collinear to within 1e-6 of the scale */
static int
collinear4(const double p[8])
{
	double s = 0;
	for (int k = 0; k < 4; k++)
		for (int q = 0; q < 4; q++) {
			double dx = p[2 * k] - p[2 * q], dy = p[2 * k + 1] - p[2 * q + 1];
			s = fmax(s, dx * dx + dy * dy);
		}
	if (!(s > 0) || !isfinite(s))
		return 1;
	for (int skip = 0; skip < 4; skip++) {
		const double *v[3];
		int n = 0;
		for (int k = 0; k < 4; k++)
			if (k != skip)
				v[n++] = p + 2 * k;
		if (fabs(cross3(v[0], v[1], v[2])) < 1e-6 * s)
			return 1;
	}
	return 0;
}

/* Hartley normalisation: centroid to 0, mean distance sqrt 2 */
static void
normalise4(const double p[8], double q[8], double T[9])
{
	double mx = 0, my = 0, d = 0;
	for (int k = 0; k < 4; k++) {
		mx += p[2 * k] / 4;
		my += p[2 * k + 1] / 4;
	}
	for (int k = 0; k < 4; k++)
		d += hypot(p[2 * k] - mx, p[2 * k + 1] - my) / 4;
	double s = d > 0 ? sqrt(2.0) / d : 1;
	for (int k = 0; k < 4; k++) {
		q[2 * k] = s * (p[2 * k] - mx);
		q[2 * k + 1] = s * (p[2 * k + 1] - my);
	}
	double t[9] = { s, 0, -s * mx, 0, s, -s * my, 0, 0, 1 };
	memcpy(T, t, sizeof t);
}

/* Gauss-Jordan elimination with partial pivoting of the n x (n + 1)
 * augmented system A (row-major), the solution left in its last column;
 * -1 when a pivot is not above min_pivot in magnitude */
static int
solve_augmented(int n, double *A, double min_pivot)
{
	int w = n + 1;
	for (int c = 0; c < n; c++) {
		int p = c;
		for (int r = c + 1; r < n; r++)
			if (fabs(A[r * w + c]) > fabs(A[p * w + c]))
				p = r;
		if (!(fabs(A[p * w + c]) > min_pivot))
			return -1;
		if (p != c)
			for (int k = 0; k < w; k++) {
				double tmp = A[c * w + k];
				A[c * w + k] = A[p * w + k];
				A[p * w + k] = tmp;
			}
		for (int r = 0; r < n; r++) {
			if (r == c)
				continue;
			double f = A[r * w + c] / A[c * w + c];
			for (int k = c; k < w; k++)
				A[r * w + k] -= f * A[c * w + k];
		}
	}
	for (int c = 0; c < n; c++)
		A[c * w + n] /= A[c * w + c];
	return 0;
}

static int
inv3(const double M[9], double out[9])
{
	double a = M[0], b = M[1], c = M[2], d = M[3], e = M[4], f = M[5], g = M[6], h = M[7],
	       i = M[8];
	double det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
	if (!(fabs(det) > 0) || !isfinite(det))
		return -1;
	double r[9] = { e * i - f * h, c * h - b * i, b * f - c * e, f * g - d * i, a * i - c * g,
		c * d - a * f, d * h - e * g, b * g - a * h, a * e - b * d };
	for (int k = 0; k < 9; k++)
		out[k] = r[k] / det;
	return 0;
}

const char *
mb_homography4(const double src[8], const double dst[8], double H[9])
{
	double s[8], d[8], Ts[9], Td[9], Tdi[9], Hn[9], tmp[9], A[8][9];

	if (collinear4(src) || collinear4(dst))
		return "degenerate: three of the four points are collinear";
	normalise4(src, s, Ts);
	normalise4(dst, d, Td);
	for (int k = 0; k < 4; k++) {
		double x = s[2 * k], y = s[2 * k + 1], X = d[2 * k], Y = d[2 * k + 1];
		double r0[9] = { x, y, 1, 0, 0, 0, -X * x, -X * y, X };
		double r1[9] = { 0, 0, 0, x, y, 1, -Y * x, -Y * y, Y };
		memcpy(A[2 * k], r0, sizeof r0);
		memcpy(A[2 * k + 1], r1, sizeof r1);
	}
	if (solve_augmented(8, &A[0][0], 1e-12) != 0)
		return "degenerate: the homography is singular";
	for (int k = 0; k < 8; k++)
		Hn[k] = A[k][8];
	Hn[8] = 1;
	if (inv3(Td, Tdi) != 0)
		return "degenerate: the homography is singular";
	mat3_mul(Tdi, Hn, tmp);
	mat3_mul(tmp, Ts, H);
	if (!(fabs(H[8]) > 1e-300) || !isfinite(H[8]))
		return "degenerate: the homography is singular";
	for (int k = 0; k < 9; k++)
		H[k] /= H[8];
	double Hi[9];
	if (inv3(H, Hi) != 0)
		return "degenerate: the homography is singular";
	return NULL;
}

/* R := exp([w]x) R (Rodrigues) */
static void
rotate_by(double R[9], const double w[3])
{
	double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), E[9], out[9];
	double k[3] = { 0, 0, 0 }, s = sin(th), c = cos(th);
	if (th > 0)
		for (int q = 0; q < 3; q++)
			k[q] = w[q] / th;
	double K[9] = { 0, -k[2], k[1], k[2], 0, -k[0], -k[1], k[0], 0 }, K2[9];
	mat3_mul(K, K, K2);
	for (int q = 0; q < 9; q++)
		E[q] = (q % 4 == 0) + s * K[q] + (1 - c) * K2[q];
	mat3_mul(E, R, out);
	memcpy(R, out, sizeof out);
}

/* reprojection residuals of the four corners (8), pixels */
static void
corner_residuals(const struct mb_camera *c, const double R[9], const double t[3],
	const double corners[8], double res[8])
{
	for (int k = 0; k < 4; k++) {
		double u = k == 1 || k == 2, v = k >= 2, xc[3], px[2] = { 0, 0 };
		double X[3] = { (u - 0.5) * c->sample[0], (v - 0.5) * c->sample[1], 0 };
		mat3_vec(R, X, xc);
		for (int q = 0; q < 3; q++)
			xc[q] += t[q];
		if (mb_camera_project_c(c, xc, px) != 0)
			px[0] = px[1] = 1e9;
		res[2 * k] = px[0] - corners[2 * k];
		res[2 * k + 1] = px[1] - corners[2 * k + 1];
	}
}

/*
 * Levenberg-Marquardt on the pose (a rotation increment and t) minimising
 * the corners' reprojection error: the homography's decomposition alone
 * leans on its projective terms, which a long lens barely measures.
 */
static void
refine_pose(struct mb_camera *c, const double corners[8])
{
	double R[9], t[3], res[8], cost, mu = 1e-3;
	memcpy(R, c->R, sizeof R);
	memcpy(t, c->t, sizeof t);
	corner_residuals(c, R, t, corners, res);
	cost = 0;
	for (int k = 0; k < 8; k++)
		cost += res[k] * res[k];
	for (int it = 0; it < 100 && cost > 1e-24; it++) {
		double J[8][6], A[6][7], dist = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
		for (int p = 0; p < 6; p++) {
			double R2[9], t2[3], r2[8], h = p < 3 ? 1e-7 : 1e-7 * dist,
						    w[3] = { 0, 0, 0 };
			memcpy(R2, R, sizeof R2);
			memcpy(t2, t, sizeof t2);
			if (p < 3) {
				w[p] = h;
				rotate_by(R2, w);
			} else {
				t2[p - 3] += h;
			}
			corner_residuals(c, R2, t2, corners, r2);
			for (int k = 0; k < 8; k++)
				J[k][p] = (r2[k] - res[k]) / h;
		}
		for (int a = 0; a < 6; a++) {
			for (int b = 0; b < 6; b++) {
				double v = 0;
				for (int k = 0; k < 8; k++)
					v += J[k][a] * J[k][b];
				A[a][b] = v;
			}
			double g = 0;
			for (int k = 0; k < 8; k++)
				g -= J[k][a] * res[k];
			A[a][6] = g;
		}
		for (int a = 0; a < 6; a++)
			A[a][a] *= 1 + mu;
		if (solve_augmented(6, &A[0][0], 0) != 0)
			break;
		double d[6], R2[9], t2[3], r2[8], c2 = 0;
		for (int a = 0; a < 6; a++)
			d[a] = A[a][6];
		memcpy(R2, R, sizeof R2);
		rotate_by(R2, d);
		for (int q = 0; q < 3; q++)
			t2[q] = t[q] + d[3 + q];
		corner_residuals(c, R2, t2, corners, r2);
		for (int k = 0; k < 8; k++)
			c2 += r2[k] * r2[k];
		if (c2 < cost) {
			memcpy(R, R2, sizeof R);
			memcpy(t, t2, sizeof t);
			memcpy(res, r2, sizeof res);
			double gain = cost - c2;
			cost = c2;
			mu *= 0.3;
			if (gain < 1e-14 * (1 + cost))
				break;
		} else {
			mu *= 10;
			if (mu > 1e12)
				break;
		}
	}
	memcpy(c->R, R, sizeof R);
	memcpy(c->t, t, sizeof t);
}

const char *
mb_camera_pose(struct mb_camera *c, const double corners[8])
{
	static const double unit[8] = { 0, 0, 1, 0, 1, 1, 0, 1 };
	double H[9], Ki[9], Ai[9], M[9], tmp[9], R0[9], U[9], S[3], Vt[9];
	double K[9] = { c->fx, 0, c->cx, 0, c->fy, c->cy, 0, 0, 1 };
	double A[9] = { c->sample[0], 0, -0.5 * c->sample[0], 0, c->sample[1], -0.5 * c->sample[1],
		0, 0, 1 };
	const char *err;
	int sign = 0;

	for (int k = 0; k < 4; k++) {
		double x = corners[2 * k], y = corners[2 * k + 1];
		if (!isfinite(x) || !isfinite(y) || x < 0 || y < 0 || x > c->width || y > c->height)
			return "a corner is outside the image";
	}
	if (collinear4(corners))
		return "degenerate: three of the four corners are collinear";
	/* a convex quadrilateral: the turn at every corner has the same sign */
	for (int k = 0; k < 4; k++) {
		double t = cross3(
			corners + 2 * k, corners + 2 * ((k + 1) % 4), corners + 2 * ((k + 2) % 4));
		int sg = t > 0 ? 1 : t < 0 ? -1 : 0;
		if (sg == 0 || (sign && sg != sign))
			return "degenerate: the corners do not form a convex quadrilateral";
		sign = sg;
	}
	if ((err = mb_homography4(unit, corners, H)))
		return err;
	if (inv3(K, Ki) != 0 || inv3(A, Ai) != 0)
		return "degenerate: bad intrinsics or sample size";
	mat3_mul(Ki, H, tmp);
	mat3_mul(tmp, Ai, M);
	double n1 = sqrt(M[0] * M[0] + M[3] * M[3] + M[6] * M[6]);
	double n2 = sqrt(M[1] * M[1] + M[4] * M[4] + M[7] * M[7]);
	if (!(n1 > 0 && n2 > 0))
		return "degenerate: the homography is singular";
	double lambda = 2 / (n1 + n2);
	if (M[8] < 0)
		lambda = -lambda;
	double r1[3] = { lambda * M[0], lambda * M[3], lambda * M[6] };
	double r2[3] = { lambda * M[1], lambda * M[4], lambda * M[7] };
	double r3[3] = { r1[1] * r2[2] - r1[2] * r2[1], r1[2] * r2[0] - r1[0] * r2[2],
		r1[0] * r2[1] - r1[1] * r2[0] };
	for (int r = 0; r < 3; r++) {
		R0[3 * r] = r1[r];
		R0[3 * r + 1] = r2[r];
		R0[3 * r + 2] = r3[r];
		c->t[r] = lambda * M[3 * r + 2];
	}
	/* the rotation nearest R0: U V^T */
	if (mb_svd(3, 3, R0, U, S, Vt) != 0)
		return "degenerate: the homography is singular";
	mat3_mul(U, Vt, c->R);
	double det = c->R[0] * (c->R[4] * c->R[8] - c->R[5] * c->R[7]) -
		c->R[1] * (c->R[3] * c->R[8] - c->R[5] * c->R[6]) +
		c->R[2] * (c->R[3] * c->R[7] - c->R[4] * c->R[6]);
	if (!(det > 0))
		return "degenerate: no rotation fits the corners";
	if (!(c->t[2] > 0))
		return "the sample would be behind the camera";
	refine_pose(c, corners);
	mb_camera_update(c);
	if (!(c->t[2] > 0))
		return "the sample would be behind the camera";
	if (!(c->centre[2] > 0))
		return "corners in mirrored order: the sample would face away from the camera";
	memcpy(c->corners, corners, sizeof c->corners);
	c->has_corners = 1;
	return NULL;
}

/* ---- the calibration file ---- */

void
mb_camera_load(const char *path, struct mb_camera *c)
{
	FILE *fp = fopen(path, "r");
	char line[4096];
	int lineno = 0, have = 0;
	enum { IMAGE = 1, KK = 2, RR = 4, TT = 8, SAMPLE = 16, ALL = 31 };

	if (!fp)
		mb_die("%s:", path);
	memset(c, 0, sizeof *c);
	while (fgets(line, sizeof line, fp)) {
		size_t len = strlen(line);
		char *eq;
		double v[9];
		lineno++;
		if (len && line[len - 1] == '\n')
			line[--len] = '\0';
		else if (!feof(fp))
			mb_die("%s: line %d: too long", path, lineno);
		if (lineno == 1) {
			if (strcmp(line, "#?MBCAMERA 1") != 0)
				mb_die("%s: not a camera calibration file (no #?MBCAMERA 1 line)",
					path);
			continue;
		}
		if (line[0] == '#' || line[0] == '\0')
			continue;
		if (!(eq = strchr(line, '=')))
			mb_die("%s: line %d: not KEY=value", path, lineno);
		*eq++ = '\0';
#define NEED(n)                                                                                   \
	do {                                                                                      \
		if (mb_str_reals(eq, v, n) != 0)                                                   \
			mb_die("%s: line %d: %s needs %d finite numbers", path, lineno, line, n); \
	} while (0)
		if (strcmp(line, "IMAGE") == 0) {
			NEED(2);
			if (!(v[0] >= 1 && v[0] <= MB_IMAGE_MAX_DIM && v[1] >= 1 &&
				    v[1] <= MB_IMAGE_MAX_DIM) ||
				v[0] != floor(v[0]) || v[1] != floor(v[1]))
				mb_die("%s: line %d: bad image size", path, lineno);
			c->width = (int)v[0];
			c->height = (int)v[1];
			have |= IMAGE;
		} else if (strcmp(line, "K") == 0) {
			NEED(4);
			if (!(v[0] > 0 && v[1] > 0))
				mb_die("%s: line %d: focal lengths must be positive", path, lineno);
			c->fx = v[0];
			c->fy = v[1];
			c->cx = v[2];
			c->cy = v[3];
			have |= KK;
		} else if (strcmp(line, "R") == 0) {
			NEED(9);
			memcpy(c->R, v, sizeof c->R);
			have |= RR;
		} else if (strcmp(line, "T") == 0) {
			NEED(3);
			memcpy(c->t, v, sizeof c->t);
			have |= TT;
		} else if (strcmp(line, "SAMPLE") == 0) {
			NEED(2);
			if (!(v[0] > 0 && v[1] > 0))
				mb_die("%s: line %d: sample size must be positive", path, lineno);
			c->sample[0] = v[0];
			c->sample[1] = v[1];
			have |= SAMPLE;
		} else if (strcmp(line, "BALL") == 0) {
			NEED(3);
			if (!(v[2] > 0))
				mb_die("%s: line %d: ball radius must be positive", path, lineno);
			memcpy(c->ball, v, sizeof c->ball);
			c->has_ball = 1;
		} else if (strcmp(line, "CORNERS") == 0) {
			NEED(8);
			memcpy(c->corners, v, sizeof c->corners);
			c->has_corners = 1;
		}
		/* VIEW, DISTANCE, HOMOGRAPHY and unknown keys: derived or ignored */
#undef NEED
	}
	if (ferror(fp))
		mb_die("%s: read error:", path);
	fclose(fp);
	if (lineno == 0)
		mb_die("%s: empty file", path);
	if (have != ALL)
		mb_die("%s: missing %s", path,
			!(have & IMAGE)        ? "IMAGE"
				: !(have & KK) ? "K"
				: !(have & RR) ? "R"
				: !(have & TT) ? "T"
					       : "SAMPLE");
	/* R must be a rotation */
	for (int a = 0; a < 3; a++)
		for (int b = 0; b < 3; b++) {
			double d = 0;
			for (int k = 0; k < 3; k++)
				d += c->R[3 * k + a] * c->R[3 * k + b];
			if (!(fabs(d - (a == b)) < 1e-6))
				mb_die("%s: R is not a rotation", path);
		}
	mb_camera_update(c);
	if (!(c->t[2] > 0) || !(c->centre[2] > 0))
		mb_die("%s: the sample is not in front of the camera, facing it", path);
}

void
mb_camera_save(const char *path, const struct mb_camera *c, const char *comment)
{
	char *tmp;
	FILE *fp = mb_atomic_open(path, &tmp);
	const double *R = c->R, *H = c->H;

	fprintf(fp, "#?MBCAMERA 1\n# camera calibration, formats/mbcamera.5\n");
	if (comment)
		fprintf(fp, "# %s\n", comment);
	fprintf(fp, "IMAGE=%d,%d\n", c->width, c->height);
	fprintf(fp, "K=%.17g,%.17g,%.17g,%.17g\n", c->fx, c->fy, c->cx, c->cy);
	fprintf(fp, "R=%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", R[0], R[1], R[2],
		R[3], R[4], R[5], R[6], R[7], R[8]);
	fprintf(fp, "T=%.17g,%.17g,%.17g\n", c->t[0], c->t[1], c->t[2]);
	fprintf(fp, "SAMPLE=%.17g,%.17g\n", c->sample[0], c->sample[1]);
	fprintf(fp, "VIEW=%.9g,%.9g,%.9g\n", c->view[0], c->view[1], c->view[2]);
	fprintf(fp, "DISTANCE=%.9g\n", c->distance);
	fprintf(fp, "HOMOGRAPHY=%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", H[0],
		H[1], H[2], H[3], H[4], H[5], H[6], H[7], H[8]);
	if (c->has_corners)
		fprintf(fp, "CORNERS=%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", c->corners[0],
			c->corners[1], c->corners[2], c->corners[3], c->corners[4], c->corners[5],
			c->corners[6], c->corners[7]);
	if (c->has_ball)
		fprintf(fp, "BALL=%.9g,%.9g,%.9g\n", c->ball[0], c->ball[1], c->ball[2]);
	mb_atomic_commit(fp, tmp, path);
}
