/*
 * knn-flann.c - FLANN's kd-forest (MB_KNN_FLANN), kept as the reference the
 * forest of knn-forest.c is compared with (knn.c says why it is not the
 * default).  FLANN runs its own threads.
 */
#include <stdlib.h>

#include "boot/knn-internal.h"

void
knn_flann_build(struct mb_knn *idx)
{
	const struct mb_knn_opts *o = &idx->opts;
	idx->params = DEFAULT_FLANN_PARAMETERS;
	idx->params.algorithm = FLANN_INDEX_KDTREE;
	idx->params.trees = o->trees;
	idx->params.checks = o->checks;
	idx->params.cores = idx->opts.threads;
	idx->params.eps = 0;
	idx->params.sorted = 1;
	idx->params.log_level = FLANN_LOG_NONE;
	idx->params.random_seed = o->seed > 0 ? o->seed : 1;
	flann_set_distance_type(FLANN_DIST_EUCLIDEAN, 0);
	float speedup;
	/* FLANN keeps a pointer to the rows and never writes them */
	idx->flann = flann_build_index_float(
		(float *)idx->data, (int)idx->m, idx->dim, &speedup, &idx->params);
	if (!idx->flann)
		mb_die("mb_knn_build: FLANN could not build its kd-trees");
}

void
knn_flann_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	int nn = (size_t)k < idx->m ? k : (int)idx->m;
	size_t nres = nq * (size_t)nn;
	int *ind = mb_mallocarray(nres, sizeof *ind);
	float *d2 = mb_mallocarray(nres, sizeof *d2);
	for (size_t i = 0; i < nres; i++)
		ind[i] = -1;
	struct FLANNParameters p = idx->params;
	if (flann_find_nearest_neighbors_index_float(
		    idx->flann, (float *)queries, (int)nq, ind, d2, nn, &p) < 0)
		mb_die("mb_knn_search: FLANN search failed");
	struct candidate *cand = mb_mallocarray((size_t)nn, sizeof *cand);
	int32_t *ind32 = mb_mallocarray((size_t)nn, sizeof *ind32);
	for (size_t q = 0; q < nq; q++) {
		for (int i = 0; i < nn; i++)
			ind32[i] = ind[q * (size_t)nn + (size_t)i];
		knn_finish_query(idx, queries + q * (size_t)idx->dim, ind32, nn, k, cand,
			nbr + q * (size_t)k, dist + q * (size_t)k);
	}
	free(cand);
	free(ind32);
	free(ind);
	free(d2);
}
