/*
 * knn-pca.c - the principal components of the data and the projection of
 * vectors onto them (knn.c: the bound the projected forest ranks by), each
 * point from one four-vector kernel whatever its place, so that a query's
 * point does not depend on the block it came in.
 */
#include <math.h>
#include <stdlib.h>

#include "boot/knn-internal.h"
#include "la/mb-la.h"

#define PCA_SAMPLES 8192 /* data vectors whose covariance gives the components */

/* |x - centre|^2 in single precision, 16 partial sums (work: dim floats, the
 * centred vector). */
KERNEL static double
centre_vector(const float *x, const float *centre, int dim, float *work)
{
	lanes8 lo = { 0 }, hi = { 0 };
	int j = 0;
	for (; j + LANES <= dim; j += LANES) {
		lanes8 a, b, c, d;
		memcpy(&a, x + j, sizeof a);
		memcpy(&b, x + j + 8, sizeof b);
		memcpy(&c, centre + j, sizeof c);
		memcpy(&d, centre + j + 8, sizeof d);
		a -= c;
		b -= d;
		memcpy(work + j, &a, sizeof a);
		memcpy(work + j + 8, &b, sizeof b);
		lo += a * a;
		hi += b * b;
	}
	double s = sum16(lo, hi);
	for (; j < dim; j++) {
		work[j] = x[j] - centre[j];
		s += (double)work[j] * work[j];
	}
	return s;
}

/* out (4 x kernel_lanes) = four centred vectors (work, 4 x dim) times the
 * basis (dim x kernel_lanes), each basis chunk loaded once for the four.
 * Every vector has its own sums, taken in the order of j: its point does not
 * depend on the other three, nor on how many chunks are summed at once.
 * The wide kernel keeps 4 x 4 chunks of sums, the 16 of AVX-512's 32
 * registers; the narrow one 4 x 1, which fit AVX2's 16 registers of 8
 * floats, where the wide one's spilled at every j (AVX2 host, paper-scale
 * benchmark: 62% of mb-knn's time in it, against 4% with AVX-512). */
KERNEL static void
project_centred4_narrow(
	const float *work, const float *basis, int dim, int kernel_lanes, float *out)
{
	const float *w[4] = { work, work + dim, work + 2 * dim, work + 3 * dim };
	for (int c0 = 0; c0 < kernel_lanes; c0 += LANES) {
		/* in halves of 8 lanes: GCC lowers a 16-lane type through memory
		 * where the processor's registers are 8 */
		lanes8 lo0 = { 0 }, hi0 = { 0 }, lo1 = { 0 }, hi1 = { 0 }, lo2 = { 0 }, hi2 = { 0 },
		       lo3 = { 0 }, hi3 = { 0 };
		const float *b = basis + c0;
		for (int j = 0; j < dim; j++, b += kernel_lanes) {
			lanes8 vl, vh;
			memcpy(&vl, b, sizeof vl);
			memcpy(&vh, b + 8, sizeof vh);
			lanes8 s0 = w[0][j] - (lanes8){ 0 }, s1 = w[1][j] - (lanes8){ 0 },
			       s2 = w[2][j] - (lanes8){ 0 }, s3 = w[3][j] - (lanes8){ 0 };
			lo0 += s0 * vl;
			hi0 += s0 * vh;
			lo1 += s1 * vl;
			hi1 += s1 * vh;
			lo2 += s2 * vl;
			hi2 += s2 * vh;
			lo3 += s3 * vl;
			hi3 += s3 * vh;
		}
		lanes8 r[8] = { lo0, hi0, lo1, hi1, lo2, hi2, lo3, hi3 };
		for (int q = 0; q < 4; q++)
			memcpy(out + (size_t)q * (size_t)kernel_lanes + (size_t)c0, &r[2 * q],
				2 * sizeof r[0]);
	}
}

KERNEL static void
project_centred4_wide(const float *work, const float *basis, int dim, int kernel_lanes, float *out)
{
	const float *w0 = work, *w1 = w0 + dim, *w2 = w1 + dim, *w3 = w2 + dim;
	for (int c0 = 0; c0 < kernel_lanes; c0 += 4 * LANES) {
		lanes16 a[4][4] = { { { 0 } } };
		const float *b = basis + c0;
		for (int j = 0; j < dim; j++, b += kernel_lanes) {
			lanes16 v0, v1, v2, v3;
			memcpy(&v0, b, sizeof v0);
			memcpy(&v1, b + LANES, sizeof v1);
			memcpy(&v2, b + 2 * LANES, sizeof v2);
			memcpy(&v3, b + 3 * LANES, sizeof v3);
			lanes16 s0 = w0[j] - (lanes16){ 0 }, s1 = w1[j] - (lanes16){ 0 },
				s2 = w2[j] - (lanes16){ 0 }, s3 = w3[j] - (lanes16){ 0 };
			a[0][0] += s0 * v0;
			a[0][1] += s0 * v1;
			a[0][2] += s0 * v2;
			a[0][3] += s0 * v3;
			a[1][0] += s1 * v0;
			a[1][1] += s1 * v1;
			a[1][2] += s1 * v2;
			a[1][3] += s1 * v3;
			a[2][0] += s2 * v0;
			a[2][1] += s2 * v1;
			a[2][2] += s2 * v2;
			a[2][3] += s2 * v3;
			a[3][0] += s3 * v0;
			a[3][1] += s3 * v1;
			a[3][2] += s3 * v2;
			a[3][3] += s3 * v3;
		}
		for (int q = 0; q < 4; q++)
			for (int c = 0; c < 4; c++)
				memcpy(out + (size_t)q * (size_t)kernel_lanes +
						(size_t)(c0 + c * LANES),
					&a[q][c], sizeof a[q][c]);
	}
}

/* The components: eigenvectors of the covariance of an evenly spaced sample,
 * as many as keep `energy` of its variance. */
void
knn_principal_components(struct mb_knn *idx, double energy)
{
	struct pca *pc = idx->pca;
	int dim = idx->dim;
	size_t ud = (size_t)dim, m = idx->m, ns = m < PCA_SAMPLES ? m : PCA_SAMPLES;
	double *mean = mb_calloc(ud, sizeof *mean);
	for (size_t s = 0; s < ns; s++) {
		const float *v = idx->data + (size_t)((double)s * (double)m / (double)ns) * ud;
		for (size_t j = 0; j < ud; j++)
			mean[j] += v[j];
	}
	pc->centre = mb_mallocarray(ud, sizeof *pc->centre);
	for (size_t j = 0; j < ud; j++)
		pc->centre[j] = (float)(mean[j] / (double)ns);
	float *centred = mb_mallocarray(ns, ud * sizeof *centred);
	for (size_t s = 0; s < ns; s++) {
		const float *v = idx->data + (size_t)((double)s * (double)m / (double)ns) * ud;
		for (size_t j = 0; j < ud; j++)
			centred[s * ud + j] = v[j] - pc->centre[j];
	}
	float *cov = mb_mallocarray(ud, ud * sizeof *cov);
	mb_sgemm(1, 0, dim, dim, (int)ns, 1.0f / (float)ns, centred, dim, centred, dim, 0.0f, cov,
		dim);
	free(centred);
	double *covd = mb_mallocarray(ud, ud * sizeof *covd);
	for (size_t i = 0; i < ud; i++)
		for (size_t j = 0; j < ud; j++) /* symmetric up to rounding: make it so */
			covd[i * ud + j] = 0.5 *
				((double)cov[i * ud + j] + (double)cov[j * ud + i]);
	free(cov);
	double *u = mb_mallocarray(ud, ud * sizeof *u), *sv = mb_mallocarray(ud, sizeof *sv);
	if (mb_svd(dim, dim, covd, u, sv, NULL))
		mb_die("mb_knn_build: the covariance of the data has no eigen-decomposition");
	double total = 0, kept = 0;
	for (int j = 0; j < dim; j++)
		total += sv[j];
	int max_dims = dim < MB_KNN_PCA_MAX_DIMS ? dim : MB_KNN_PCA_MAX_DIMS, d = 0;
	while (d < max_dims && (d == 0 || kept < energy * total))
		kept += sv[d++];
	pc->dims = d;
	pc->energy = total > 0 ? kept / total : 1;
	int used = knn_component_lane(d - 1) + 1 > RESIDUAL_LANE + 1 ? knn_component_lane(d - 1) + 1
								     : RESIDUAL_LANE + 1;
	pc->lanes = (used + LANES - 1) / LANES * LANES;
	pc->kernel_lanes = (pc->lanes + 4 * LANES - 1) / (4 * LANES) * (4 * LANES);
	pc->basis = mb_calloc(ud, (size_t)pc->kernel_lanes * sizeof *pc->basis);
	for (size_t j = 0; j < ud; j++)
		for (int p = 0; p < d; p++) /* u's column p is component p */
			pc->basis[j * (size_t)pc->kernel_lanes + (size_t)knn_component_lane(p)] =
				(float)u[j * ud + (size_t)p];
	free(mean);
	free(covd);
	free(u);
	free(sv);
}

/* The point of a projection (kernel_out) whose centred vector had squared
 * norm n2: the components, and the residual norm in its lane. */
static void
finish_point(const struct pca *pc, double n2, float *kernel_out, float *point)
{
	double p2 = 0;
	for (int l = 0; l < pc->lanes; l++)
		p2 += (double)kernel_out[l] * kernel_out[l];
	kernel_out[RESIDUAL_LANE] = (float)(n2 > p2 ? sqrt(n2 - p2) : 0);
	memcpy(point, kernel_out, (size_t)pc->lanes * sizeof *point);
}

/* The points of the vectors x[0..4) (the projection, and the residual norm
 * in its lane) into point[0..4) (rows of pc->lanes); work holds 4 x dim
 * floats and kernel_out 4 x kernel_lanes. */
static void
project_points4(const struct pca *pc, const float *const x[4], int dim, float *work,
	float *kernel_out, float *point)
{
	double n2[4];
	for (int q = 0; q < 4; q++)
		n2[q] = centre_vector(x[q], pc->centre, dim, work + (size_t)q * (size_t)dim);
	if (mb_isa_wide())
		project_centred4_wide(work, pc->basis, dim, pc->kernel_lanes, kernel_out);
	else
		project_centred4_narrow(work, pc->basis, dim, pc->kernel_lanes, kernel_out);
	for (int q = 0; q < 4; q++)
		finish_point(pc, n2[q], kernel_out + (size_t)q * (size_t)pc->kernel_lanes,
			point + (size_t)q * (size_t)pc->lanes);
}

/* Points [p0, p1) of the rows of data (row[p] of them, or p itself when row
 * is NULL), into points (pc->lanes each, from p0's), four at a time: a short
 * last group repeats its last vector and keeps only its own points, so every
 * point comes from the one kernel whatever its place. */
void
knn_project_rows(const struct pca *pc, const float *data, int dim, const int32_t *row, size_t p0,
	size_t p1, float *points)
{
	size_t ud = (size_t)dim, ul = (size_t)pc->lanes;
	float *work = mb_mallocarray(4 * ud, sizeof *work);
	float *out = mb_mallocarray(4 * (size_t)pc->kernel_lanes, sizeof *out);
	float *spare = mb_mallocarray(4 * ul, sizeof *spare);
	const float *x[4];
	for (size_t p = p0; p < p1; p += 4) {
		size_t n = p1 - p < 4 ? p1 - p : 4;
		for (size_t i = 0; i < 4; i++) {
			size_t q = p + (i < n ? i : n - 1);
			x[i] = data + (row ? (size_t)row[q] : q) * ud;
		}
		float *dst = points + (p - p0) * ul;
		project_points4(pc, x, dim, work, out, n == 4 ? dst : spare);
		if (n < 4)
			memcpy(dst, spare, n * ul * sizeof *spare);
	}
	free(work);
	free(out);
	free(spare);
}
