/*
 * measured.c - measured isotropic BRDFs in the tabulated half/difference
 * layout (mb-measured.h, formats/mbmeasured.5).
 *
 * Why trilinear in index space: the nodes are where the database's bins
 * begin, its own reader takes the bin below, and a light-cell average of a
 * step function converges to the same value only as fast as the steps are
 * resolved; linear pieces between the nodes make the metric's sub-sampling
 * converge at second order instead.  Why the sqrt index of theta_h: the
 * database samples the specular peak densely (node spacing 0.011 deg at
 * theta_h = 0, 2 deg at 88 deg), and interpolating in that index keeps the
 * spacing it chose.
 */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-measured.h"

#define NH MB_MEASURED_NH
#define ND MB_MEASURED_ND
#define NP MB_MEASURED_NP
#define HEADER_BYTES 12
#define CHUNK 8192 /* values read or written at a time */

static const double channel_scale[3] = { MB_MEASURED_SCALE_R, MB_MEASURED_SCALE_G,
	MB_MEASURED_SCALE_B };
static const char channel_name[3] = { 'R', 'G', 'B' };

static _Thread_local char message[200];

static const char *say(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

static const char *
say(const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(message, sizeof message, fmt, ap);
	va_end(ap);
	return message;
}

static int32_t
get_le32(const unsigned char *p)
{
	return (int32_t)((uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
		(uint32_t)p[3] << 24);
}

static void
put_le32(unsigned char *p, int32_t v)
{
	uint32_t u = (uint32_t)v;
	for (int k = 0; k < 4; k++)
		p[k] = (unsigned char)(u >> 8 * k);
}

static double
get_le64(const unsigned char *p)
{
	uint64_t u = 0;
	double d;
	for (int k = 7; k >= 0; k--)
		u = u << 8 | p[k];
	memcpy(&d, &u, sizeof d);
	return d;
}

static void
put_le64(unsigned char *p, double d)
{
	uint64_t u;
	memcpy(&u, &d, sizeof u);
	for (int k = 0; k < 8; k++)
		p[k] = (unsigned char)(u >> 8 * k);
}

/*
 * Unmeasured values (marked NaN while reading: finite input never is) of
 * one row of NP values along phi_d, stride 3: the nearest measured value
 * cyclically, the mean of the two when equally near; 0 for a row with none.
 */
static size_t
fill_row(float *row)
{
	int nk = 0;
	float orig[NP];
	size_t unfilled = 0;

	for (int p = 0; p < NP; p++) {
		orig[p] = row[3 * p];
		nk += !isnan(orig[p]);
	}
	if (nk == NP)
		return 0;
	for (int p = 0; p < NP; p++) {
		int lo = -1, hi = -1;
		if (!isnan(orig[p]))
			continue;
		if (nk == 0) {
			row[3 * p] = 0;
			unfilled++;
			continue;
		}
		/* the nearest measured bins below and above p, cyclically */
		for (int d = 1; d <= NP / 2 && lo < 0 && hi < 0; d++) {
			int a = (p - d + NP) % NP, b = (p + d) % NP;
			if (!isnan(orig[a]))
				lo = a;
			if (!isnan(orig[b]))
				hi = b;
		}
		if (lo >= 0 && hi >= 0 && lo != hi)
			row[3 * p] = (float)(0.5 * ((double)orig[lo] + orig[hi]));
		else
			row[3 * p] = orig[lo >= 0 ? lo : hi];
	}
	return unfilled;
}

static const char *
read_values(struct mb_measured *m, FILE *fp)
{
	unsigned char *buf = mb_mallocarray(CHUNK, 8);
	size_t n = MB_MEASURED_BINS, total = 3 * n, done = 0;
	const char *err = NULL;

	while (done < total && !err) {
		size_t want = total - done < CHUNK ? total - done : CHUNK;
		size_t got = fread(buf, 8, want, fp);
		for (size_t k = 0; k < got && !err; k++) {
			size_t idx = done + k, c = idx / n, bin = idx % n;
			double raw = get_le64(buf + 8 * k), val = raw * channel_scale[c];
			if (!isfinite(raw) || fabs(val) > FLT_MAX) {
				size_t jp = bin % NP, jd = bin / NP % ND, jh = bin / NP / ND;
				err = say("%c value of bin (theta_h %zu, theta_d %zu, phi_d %zu) "
					  "is %s",
					channel_name[c], jh, jd, jp,
					isfinite(raw) ? "beyond float range" : "not finite");
			} else if (raw < 0) {
				m->v[3 * bin + c] = NAN;
				m->unmeasured++;
			} else {
				m->v[3 * bin + c] = (float)val;
			}
		}
		done += got;
		if (got < want && !err) {
			if (ferror(fp))
				err = say("read error: %s", strerror(errno));
			else
				err = say("truncated: %zu of %zu values", done, total);
		}
	}
	free(buf);
	if (!err && fgetc(fp) != EOF)
		err = say("trailing bytes after %zu values", total);
	return err;
}

/* theta_h of node jh */
static double
node_theta_h(double jh)
{
	double x = jh / NH;
	return x * x * (MB_PI / 2);
}

/*
 * The lobe width of mb-measured.h: a sharp specular peak is where averages
 * need dense samples, and its half width at half height above the floor
 * is what sets their spacing (theta_d = 10 deg rather than 0, where o and i
 * coincide and measuring devices see least).
 */
static double
lobe_width(const struct mb_measured *m)
{
	const int jd = 10, jp = 90;
	double f[NH], fmax = 0, fmin = INFINITY, half;
	int peak = 0, last = 0;

	for (int jh = 0; jh < NH; jh++) {
		const float *p = m->v + 3 * (((size_t)jh * ND + jd) * NP + jp);
		f[jh] = (double)p[0] + p[1] + p[2];
		if (node_theta_h(jh) > MB_PI / 3)
			continue;
		last = jh;
		if (f[jh] > fmax) {
			fmax = f[jh];
			peak = jh;
		}
		fmin = fmin < f[jh] ? fmin : f[jh];
	}
	if (!(fmax > 0) || fmax - fmin < 0.05 * fmax)
		return MB_PI / 2;
	half = fmin + 0.5 * (fmax - fmin);
	for (int jh = peak + 1; jh <= last; jh++)
		if (f[jh] <= half) {
			/* linear between the nodes jh - 1 and jh, in theta_h */
			double t = (f[jh - 1] - half) / (f[jh - 1] - f[jh]);
			double th = node_theta_h(jh - 1) +
				t * (node_theta_h(jh) - node_theta_h(jh - 1));
			return th - node_theta_h(peak);
		}
	return MB_PI / 2;
}

int
mb_measured_sub(const struct mb_measured *m, int ni)
{
	double cell = sqrt(2 * MB_PI / ((double)ni * ni));
	double s = ceil(cell / (MB_MEASURED_LOBE_SPACING * m->lobe));

	return s < MB_MEASURED_SUB_MIN    ? MB_MEASURED_SUB_MIN
		: s > MB_MEASURED_SUB_MAX ? MB_MEASURED_SUB_MAX
					  : (int)s;
}

const char *
mb_measured_load(struct mb_measured *m, const char *path)
{
	const size_t n = MB_MEASURED_BINS, want = HEADER_BYTES + 3 * 8 * n;
	int use_stdin = strcmp(path, "-") == 0;
	FILE *fp = use_stdin ? stdin : fopen(path, "rb");
	unsigned char head[HEADER_BYTES];
	int32_t dims[3];
	struct stat st;
	const char *err = NULL;
	size_t got;

	memset(m, 0, sizeof *m);
	if (!fp)
		return say("%s", strerror(errno));
	got = fread(head, 1, HEADER_BYTES, fp);
	if (got < HEADER_BYTES) {
		err = ferror(fp) ? say("read error: %s", strerror(errno))
				 : say("truncated header: %zu of %d bytes", got, HEADER_BYTES);
		goto out;
	}
	for (int k = 0; k < 3; k++)
		dims[k] = get_le32(head + 4 * k);
	if (dims[0] != NH || dims[1] != ND || dims[2] != NP) {
		err = say("dimensions %ld x %ld x %ld, expected %d x %d x %d", (long)dims[0],
			(long)dims[1], (long)dims[2], NH, ND, NP);
		goto out;
	}
	/* a regular file's size is known before anything is read or allocated */
	if (fstat(fileno(fp), &st) == 0 && S_ISREG(st.st_mode) && (uintmax_t)st.st_size != want) {
		err = say("size %jd bytes, expected %zu (%s)", (intmax_t)st.st_size, want,
			(uintmax_t)st.st_size < want ? "truncated" : "trailing bytes");
		goto out;
	}
	m->v = mb_mallocarray(3 * n, sizeof(float));
	if ((err = read_values(m, fp)))
		goto out;
	for (size_t row = 0; row < (size_t)NH * ND; row++)
		for (int c = 0; c < 3; c++)
			m->unfilled += fill_row(m->v + 3 * row * NP + c);
	m->lobe = lobe_width(m);
out:
	if (!use_stdin)
		fclose(fp);
	if (err)
		mb_measured_free(m);
	return err;
}

void
mb_measured_free(struct mb_measured *m)
{
	free(m->v);
	memset(m, 0, sizeof *m);
}

/* ---- angles ---- */

void
mb_measured_angles(const double o[3], const double i[3], double *th, double *td, double *pd)
{
	double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] };
	double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]), s, ch, sh, cp = 1, sp = 0;
	double t[3], b[3], dx, dy, dz, p;

	if (!(len > 0)) {
		*th = *td = MB_PI / 2;
		*pd = 0;
		return;
	}
	for (int k = 0; k < 3; k++)
		h[k] /= len;
	s = hypot(h[0], h[1]);
	ch = h[2];
	sh = s;
	if (s > 0) {
		cp = h[0] / s;
		sp = h[1] / s;
	}
	/* the h frame: x and y turned by phi_h about z, then by theta_h about y */
	t[0] = ch * cp;
	t[1] = ch * sp;
	t[2] = -sh;
	b[0] = -sp;
	b[1] = cp;
	b[2] = 0;
	dx = i[0] * t[0] + i[1] * t[1] + i[2] * t[2];
	dy = i[0] * b[0] + i[1] * b[1];
	dz = i[0] * h[0] + i[1] * h[1] + i[2] * h[2];
	*th = atan2(s, ch);
	*td = atan2(hypot(dx, dy), dz);
	p = atan2(dy, dx);
	if (p < 0)
		p += MB_PI;
	if (p >= MB_PI)
		p -= MB_PI;
	*pd = p < 0 ? 0 : p;
}

void
mb_measured_dirs(double th, double td, double pd, double o[3], double i[3])
{
	double sh = sin(th), ch = cos(th), sd = sin(td), cd = cos(td);
	double d[3] = { sd * cos(pd), sd * sin(pd), cd };
	/* t = (ch, 0, -sh), b = (0, 1, 0), h = (sh, 0, ch) */
	i[0] = d[0] * ch + d[2] * sh;
	i[1] = d[1];
	i[2] = -d[0] * sh + d[2] * ch;
	/* o: i mirrored about h */
	o[0] = 2 * cd * sh - i[0];
	o[1] = -i[1];
	o[2] = 2 * cd * ch - i[2];
}

/* ---- evaluation ---- */

/* continuous index x in [0, n-1] (clamped) -> lower node and fraction */
static void
split_clamped(double x, int n, int *j, double *f)
{
	if (!(x > 0)) {
		*j = 0;
		*f = 0;
		return;
	}
	if (x >= n - 1) {
		*j = n - 2;
		*f = 1;
		return;
	}
	*j = (int)x;
	*f = x - *j;
}

void
mb_measured_lookup(const struct mb_measured *m, double th, double td, double pd, double rgb[3])
{
	int jh, jd, jp0, jp1;
	double fh, fd, fp, xp = pd / MB_PI * NP;

	split_clamped(sqrt(fmax(th, 0) / (MB_PI / 2)) * NH, NH, &jh, &fh);
	split_clamped(td / (MB_PI / 2) * ND, ND, &jd, &fd);
	xp -= NP * floor(xp / NP);
	jp0 = (int)xp;
	if (jp0 >= NP) /* xp rounded up to NP */
		jp0 = NP - 1;
	fp = xp - jp0;
	jp1 = jp0 + 1 < NP ? jp0 + 1 : 0;
	rgb[0] = rgb[1] = rgb[2] = 0;
	for (int a = 0; a < 2; a++) {
		double wa = a ? fh : 1 - fh;
		if (wa == 0)
			continue;
		for (int b = 0; b < 2; b++) {
			double wb = wa * (b ? fd : 1 - fd);
			const float *row = m->v + 3 * (((size_t)(jh + a) * ND + jd + b) * NP);
			if (wb == 0)
				continue;
			for (int c = 0; c < 3; c++)
				rgb[c] += wb *
					((1 - fp) * row[3 * jp0 + c] + fp * row[3 * jp1 + c]);
		}
	}
}

/* a fixed order of two directions: lexicographic on (z, x, y) */
static int
before(const double a[3], const double b[3])
{
	if (a[2] != b[2])
		return a[2] < b[2];
	if (a[0] != b[0])
		return a[0] < b[0];
	return a[1] < b[1];
}

void
mb_measured_eval(const struct mb_measured *m, const double o[3], const double i[3], double rgb[3])
{
	double th, td, pd;

	if (!(o[2] > 0) || !(i[2] > 0)) {
		rgb[0] = rgb[1] = rgb[2] = 0;
		return;
	}
	if (before(i, o))
		mb_measured_angles(o, i, &th, &td, &pd);
	else
		mb_measured_angles(i, o, &th, &td, &pd);
	mb_measured_lookup(m, th, td, pd, rgb);
}

void
mb_measured_vec(const struct mb_brdfvec *v, const struct mb_measured *m, const double *R, int sub,
	float *out)
{
	size_t nl = (size_t)v->ni * v->ni, nv = (size_t)v->no * v->no, ns, nsl;
	double *local;

	if (sub <= 0)
		sub = mb_measured_sub(m, v->ni);
	if (sub > MB_MEASURED_SUB_MAX)
		sub = MB_MEASURED_SUB_MAX;
	ns = (size_t)sub * sub;
	nsl = nl * ns;
	/* the light side does not depend on the view: local sub-cell centres */
	local = mb_sc_grid_centres(v->ni, sub);
	for (size_t q = 0; q < nsl; q++) {
		double w[3] = { local[3 * q], local[3 * q + 1], local[3 * q + 2] };
		mb_frame_to_local(R, w, local + 3 * q);
	}
	for (size_t a = 0; a < nv; a++) {
		const double *o = v->views + 3 * a;
		float *dst = out + 3 * a * nl;
		double lo[3];

		mb_frame_to_local(R, o, lo);
		for (size_t k = 0; k < nl; k++) {
			double s[3] = { 0, 0, 0 }, w = o[2] * v->lights[3 * k + 2] / (double)ns;
			if (lo[2] > 0)
				for (size_t q = 0; q < ns; q++) {
					double rgb[3];
					mb_measured_eval(m, lo, local + 3 * (k * ns + q), rgb);
					for (int c = 0; c < 3; c++)
						s[c] += rgb[c];
				}
			for (int c = 0; c < 3; c++)
				dst[3 * k + c] = (float)(w * s[c]);
		}
	}
	free(local);
}

/*
 * The unit cap of solid angle f about z, s x s equal-area points: the
 * centres of an s x s grid taken onto the disk by the concentric map, then
 * lifted with z = 1 - r^2 (1 - cos a) (uniform in z, so equal-area).
 */
static void
cap_points(int s, double f, double *pts)
{
	double one_minus_cos = fmin(f, 2 * MB_PI) / (2 * MB_PI);

	for (int j = 0, k = 0; j < s; j++)
		for (int i = 0; i < s; i++, k++) {
			double x, y, r2, z, sz;
			mb_sc_square_to_disk((i + 0.5) / s, (j + 0.5) / s, &x, &y);
			r2 = x * x + y * y;
			z = 1 - r2 * one_minus_cos;
			sz = r2 > 0 ? sqrt(fmax(0, 1 - z * z) / r2) : 0;
			pts[3 * k] = x * sz;
			pts[3 * k + 1] = y * sz;
			pts[3 * k + 2] = z;
		}
}

/* an orthonormal basis (e1, e2) of the plane normal to the unit n (Duff et
 * al. 2017: continuous but for n.z's sign) */
static void
basis(const double n[3], double e1[3], double e2[3])
{
	double sign = n[2] >= 0 ? 1 : -1, a = -1 / (sign + n[2]), b = n[0] * n[1] * a;

	e1[0] = 1 + sign * n[0] * n[0] * a;
	e1[1] = sign * b;
	e1[2] = -sign * n[0];
	e2[0] = b;
	e2[1] = sign + n[1] * n[1] * a;
	e2[2] = -n[1];
}

void
mb_measured_eval_lights(const struct mb_measured *m, const double *R, const double o[3], size_t n,
	const double *dirs, double footprint, float *rgb)
{
	int s = 1;
	double lo[3], *cap = NULL;

	mb_frame_to_local(R, o, lo);
	if (!(lo[2] > 0)) {
		memset(rgb, 0, n * 3 * sizeof(float));
		return;
	}
	if (footprint > 0) {
		double q = ceil(sqrt(footprint) / (MB_MEASURED_LOBE_SPACING * m->lobe));
		s = q < 1 ? 1 : q > MB_MEASURED_CAP_MAX ? MB_MEASURED_CAP_MAX : (int)q;
	}
	if (s > 1) {
		cap = mb_mallocarray((size_t)s * s * 3, sizeof(double));
		cap_points(s, footprint, cap);
	}
	for (size_t k = 0; k < n; k++) {
		double li[3], sum[3] = { 0, 0, 0 }, e1[3], e2[3];

		mb_frame_to_local(R, dirs + 3 * k, li);
		if (!cap) {
			mb_measured_eval(m, lo, li, sum);
		} else {
			basis(li, e1, e2);
			for (int q = 0; q < s * s; q++) {
				const double *p = cap + 3 * q;
				double d[3], val[3];
				for (int c = 0; c < 3; c++)
					d[c] = p[0] * e1[c] + p[1] * e2[c] + p[2] * li[c];
				mb_measured_eval(m, lo, d, val);
				for (int c = 0; c < 3; c++)
					sum[c] += val[c];
			}
			for (int c = 0; c < 3; c++)
				sum[c] /= (double)s * s;
		}
		for (int c = 0; c < 3; c++)
			rgb[3 * k + c] = (float)sum[c];
	}
	free(cap);
}

/* ---- writing ---- */

static const char *
write_table(FILE *fp, const double *raw)
{
	unsigned char head[HEADER_BYTES], *buf = mb_mallocarray(CHUNK, 8);
	size_t total = 3 * MB_MEASURED_BINS;
	const char *err = NULL;

	put_le32(head, NH);
	put_le32(head + 4, ND);
	put_le32(head + 8, NP);
	if (fwrite(head, 1, HEADER_BYTES, fp) != HEADER_BYTES)
		err = say("write error: %s", strerror(errno));
	for (size_t done = 0; done < total && !err;) {
		size_t k, want = total - done < CHUNK ? total - done : CHUNK;
		for (k = 0; k < want; k++)
			put_le64(buf + 8 * k, raw[done + k]);
		if (fwrite(buf, 8, want, fp) != want)
			err = say("write error: %s", strerror(errno));
		done += want;
	}
	free(buf);
	return err;
}

const char *
mb_measured_write(const char *path, mb_measured_fn *f, void *ctx)
{
	const size_t n = MB_MEASURED_BINS;
	double *raw = mb_mallocarray(3 * n, sizeof(double));
	const char *err = NULL;
	char *tmp;
	FILE *fp;

	for (int jh = 0; jh < NH && !err; jh++) {
		double xh = (double)jh / NH, th = xh * xh * (MB_PI / 2);
		for (int jd = 0; jd < ND && !err; jd++) {
			double td = (double)jd / ND * (MB_PI / 2);
			for (int jp = 0; jp < NP && !err; jp++) {
				double pd = (double)jp / NP * MB_PI, rgb[3];
				size_t bin = ((size_t)jh * ND + jd) * NP + jp;
				f(ctx, th, td, pd, rgb);
				for (int c = 0; c < 3 && !err; c++) {
					if (!isfinite(rgb[c]))
						err = say("value at bin (theta_h %d, theta_d %d, "
							  "phi_d %d) is not finite",
							jh, jd, jp);
					raw[c * n + bin] = rgb[c] / channel_scale[c];
				}
			}
		}
	}
	if (err) {
		free(raw);
		return err;
	}
	tmp = mb_tmpfile_name(path);
	if (!(fp = fopen(tmp, "wb"))) {
		err = say("%s", strerror(errno));
	} else {
		err = write_table(fp, raw);
		if (fclose(fp) && !err)
			err = say("write error: %s", strerror(errno));
	}
	if (!err && rename(tmp, path))
		err = say("cannot rename into place: %s", strerror(errno));
	if (err)
		remove(tmp);
	mb_tmpfile_release(tmp);
	free(tmp);
	free(raw);
	return err;
}
