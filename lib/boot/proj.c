/*
 * proj.c - the key matrix (eq. 4), svd.mbs (eq. 8) and the projections onto
 * uniform space (eq. 9, 10).  See mb-proj.h and formats/mbsvd.5.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "la/mb-la.h"
#include "brdf/mb-brdf.h"
#include "boot/mb-proj.h"


static const char channel_name[3] = { 'R', 'G', 'B' };

void
mb_light_cells(int r, double *dirs)
{
	for (int j = 0; j < r; j++)
		for (int i = 0; i < r; i++)
			mb_sc_to_dir((i + 0.5) / r, (j + 0.5) / r, dirs + 3 * ((size_t)j * r + i));
}

double
mb_light_footprint(int r)
{
	return 2 * MB_PI / ((double)r * r);
}

void
mb_key_matrix(int r, size_t n, const float *radiance, int c, double *R)
{
	size_t ni = (size_t)r * r;
	double *dirs = mb_mallocarray(3 * ni, sizeof *dirs), w = mb_light_footprint(r);

	mb_light_cells(r, dirs);
	for (size_t j = 0; j < n; j++)
		for (size_t k = 0; k < ni; k++)
			R[j * ni + k] = dirs[3 * k + 2] * radiance[j * 3 * ni + 3 * k + c] * w;
	free(dirs);
}

/* ---- svd.mbs ---- */

static int
rank_key(const struct mbs_header *h, int c, int max, const char *src)
{
	char key[8] = "RANK_";
	key[5] = channel_name[c];
	return (int)mbs_need_int(h, key, 0, max, src);
}

void
mb_proj_load(struct mb_proj *p, const struct mbs_table *t)
{
	const struct mbs_header *h = &t->hdr;
	const char *src = t->name;
	const struct mbs_field *fs, *fu, *fv;
	size_t n, ni;
	double norm;
	int maxrank, sum = 0;

	memset(p, 0, sizeof *p);
	p->n = (int)mbs_need_int(h, "N", 1, 1 << 20, src);
	p->light_res = (int)mbs_need_int(h, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, src);
	p->ni = p->light_res * p->light_res;
	n = (size_t)p->n;
	ni = (size_t)p->ni;
	mbs_need_reals(h, "VIEW", p->view, 3, src);
	norm = sqrt(p->view[0] * p->view[0] + p->view[1] * p->view[1] + p->view[2] * p->view[2]);
	if (!(fabs(norm - 1) < 1e-5) || !(p->view[2] > 0))
		mb_die("%s: VIEW is not a unit vector above the horizon", src);
	for (int k = 0; k < 3; k++)
		p->view[k] /= norm;
	maxrank = p->n < p->ni ? p->n : p->ni;
	for (int c = 0; c < 3; c++) {
		p->rank[c] = rank_key(h, c, maxrank, src);
		p->off[c] = sum;
		sum += p->rank[c];
	}
	p->dim = (int)mbs_need_int(h, "DIM", 1, 3 * (long long)maxrank, src);
	if (p->dim != sum)
		mb_die("%s: DIM=%d is not RANK_R + RANK_G + RANK_B = %d", src, p->dim, sum);
	fs = mbs_need_field(h, "sigma", n, src);
	fu = mbs_need_field(h, "u", n * n, src);
	fv = mbs_need_field(h, "vt", n * ni, src);
	if (t->n != 3)
		mb_die("%s: %zu records, expected 3 (one per colour channel)", src, t->n);

	for (int c = 0; c < 3; c++) {
		const void *rec = mbs_table_record(t, (size_t)c);
		int rank = p->rank[c];
		p->sigma[c] = mb_mallocarray(n, sizeof(double));
		p->u[c] = mb_mallocarray(n * n, sizeof(double));
		p->vt[c] = mb_mallocarray(n * ni, sizeof(double));
		mbs_get_f64(fs, rec, p->sigma[c]);
		mbs_get_f64(fu, rec, p->u[c]);
		mbs_get_f64(fv, rec, p->vt[c]);
		if (mbs_nonfinite(fs, rec) || mbs_nonfinite(fu, rec) || mbs_nonfinite(fv, rec))
			mb_die("%s: record %d (channel %c): non-finite value", src, c + 1,
				channel_name[c]);
		for (int m = 0; m < rank; m++)
			if (!(p->sigma[c][m] > 0) || (m > 0 && p->sigma[c][m] > p->sigma[c][m - 1]))
				mb_die("%s: record %d (channel %c): singular value %d is not "
				       "positive "
				       "and descending",
					src, c + 1, channel_name[c], m + 1);
		/* eq. 9 as one matrix: row m of Lambda^-1 U^T is column m of U over
		 * sigma_m */
		p->keymap[c] = mb_mallocarray((size_t)rank * n + 1, sizeof(double));
		for (int m = 0; m < rank; m++)
			for (size_t j = 0; j < n; j++)
				p->keymap[c][(size_t)m * n + j] = p->u[c][j * n + (size_t)m] /
					p->sigma[c][m];
		p->vt32[c] = mb_mallocarray((size_t)rank * ni + 1, sizeof(float));
		for (size_t q = 0; q < (size_t)rank * ni; q++)
			p->vt32[c][q] = (float)p->vt[c][q];
	}
}

void
mb_proj_free(struct mb_proj *p)
{
	for (int c = 0; c < 3; c++) {
		free(p->sigma[c]);
		free(p->u[c]);
		free(p->vt[c]);
		free(p->keymap[c]);
		free(p->vt32[c]);
	}
	memset(p, 0, sizeof *p);
}

/* ---- projections ---- */

size_t
mb_proj_ukey_work_size(const struct mb_proj *p, size_t m)
{
	return m * ((size_t)p->n + (size_t)p->dim) + 1;
}

void
mb_proj_ukeys(const struct mb_proj *p, size_t m, const float *keys, float *ukeys, double *work)
{
	size_t n = (size_t)p->n, dim = (size_t)p->dim;
	double *kc = work, *uc = work + m * n;

	if (m == 0)
		return;
	for (int c = 0; c < 3; c++) {
		size_t rank = (size_t)p->rank[c];
		if (rank == 0)
			continue;
		for (size_t i = 0; i < m; i++)
			for (size_t j = 0; j < n; j++)
				kc[i * n + j] = keys[i * 3 * n + 3 * j + (size_t)c];
		mb_dgemm(0, 1, (int)m, (int)rank, (int)n, 1.0, kc, (int)n, p->keymap[c], (int)n,
			0.0, uc, (int)rank);
		for (size_t i = 0; i < m; i++)
			for (size_t q = 0; q < rank; q++)
				ukeys[i * dim + (size_t)p->off[c] + q] = (float)uc[i * rank + q];
	}
}

void
mb_proj_lightset(const struct mb_proj *p, struct mb_lightset *ls)
{
	size_t ni = (size_t)p->ni;
	double *dirs = mb_mallocarray(3 * ni, sizeof *dirs);

	mb_light_cells(p->light_res, dirs);
	mb_lightset_init(ls, p->view, ni, dirs, mb_light_footprint(p->light_res));
	free(dirs);
}

void
mb_proj_match(const struct mb_proj *p, size_t m, const float *slices, float *match)
{
	size_t ni = (size_t)p->ni;

	if (m == 0)
		return;
	for (int c = 0; c < 3; c++) {
		if (p->rank[c] == 0)
			continue;
		mb_sgemm(0, 1, (int)m, p->rank[c], p->ni, 1.0f, slices + (size_t)c * m * ni, p->ni,
			p->vt32[c], p->ni, 0.0f, match + p->off[c], p->dim);
	}
}
