/*
 * mb-proj.h - key lighting as a matrix (paper eq. 4), its per-channel SVD
 * (eq. 8) as stored in svd.mbs (formats/mbsvd.5), and the projections onto
 * uniform space (eq. 9 for keys, eq. 10 for representatives).
 *
 * Light cells: a LIGHT_RES x LIGHT_RES Shirley-Chiu grid over the upper
 * hemisphere, cell (i,j) = element j r + i, direction at the cell centre,
 * solid angle 2 pi / r^2 each.  The key matrix of channel c is
 *     R_jk = (n.i_k) L_jc(i_k) 2 pi / r^2,
 * N x NI, so that a key is r_c = R_c b_c with b_c the BRDF slice at o* over
 * the cell centres (each value footprint-averaged over its cell).
 */
#ifndef MB_PROJ_H
#define MB_PROJ_H

#include <stddef.h>

struct mbs_table;
struct mb_brdf;
struct mb_lightset;

#define MB_LIGHT_RES_MAX 256 /* NI = 65536 cells at most */

/* 3 r^2 unit directions, the cell centres in storage order. */
void mb_light_cells(int r, double *dirs);
/* 2 pi / r^2, the solid angle of one cell (and the footprint of its BRDF
 * values). */
double mb_light_footprint(int r);
/*
 * The key matrix of channel c (0..2) from n lights: radiance holds n records
 * of 3 r^2 floats (element 3 cell + c), R receives n x r^2 doubles row-major.
 */
void mb_key_matrix(int r, size_t n, const float *radiance, int c, double *R);

/*
 * svd.mbs in memory, validated.  For channel c, rows m < rank[c] of the
 * uniform space: sigma[c][m], column m of u[c] (N x N row-major), row m of
 * vt[c] (N x NI row-major).  The channel's uniform coordinates occupy
 * elements off[c] .. off[c] + rank[c] - 1 of a DIM-vector.
 */
struct mb_proj {
	int n, light_res, ni, dim;
	int rank[3], off[3];
	double view[3]; /* o*, unit */
	double *sigma[3], *u[3], *vt[3];
	/* derived: */
	double *keymap[3]; /* rank x N: Lambda^-1 U^T (eq. 9), row-major */
	float *vt32[3];    /* rank x NI: V (eq. 10), single precision */
};
/* Reads a loaded svd.mbs table; dies "name: ..." on any inconsistency. */
void mb_proj_load(struct mb_proj *p, const struct mbs_table *t);
void mb_proj_free(struct mb_proj *p);

/*
 * Uniform keys (eq. 9) of m key vectors: keys holds m x 3N floats (element
 * 3j + c), ukeys receives m x DIM floats.  Accumulates in double.
 * work: scratch of mb_proj_ukey_work_size(p, m) doubles.
 */
size_t mb_proj_ukey_work_size(const struct mb_proj *p, size_t m);
void
mb_proj_ukeys(const struct mb_proj *p, size_t m, const float *keys, float *ukeys, double *work);

/*
 * The lights of the BRDF slice at p->view (o*) over the cells, each value
 * footprint-averaged over its cell (mb_light_cells, mb_light_footprint):
 * mb_lightset_eval(ls, b, R, out, stride) then puts b_c(o*, i_k) of a
 * representative b under frame R (NULL: none) into out[c stride + k].  One
 * lightset per thread; free with mb_lightset_free.
 */
void mb_proj_lightset(const struct mb_proj *p, struct mb_lightset *ls);

/*
 * Uniform matching vectors (eq. 10) of m BRDF slices: slices holds, for
 * each channel c, an m x NI block at slices + c m NI (row k of it is b_c of
 * one representative over the cells); match receives m x DIM floats.  One
 * mb_sgemm a channel.
 */
void mb_proj_match(const struct mb_proj *p, size_t m, const float *slices, float *match);

#endif
