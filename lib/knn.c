/*
 * knn.c - the k nearest uniform matching vectors of uniform keys (§3.3,
 * "Neighborhood Selection").
 *
 * Three searches share one result convention.
 *
 * The approximate search the paper calls for (it used ANN, Mount and Arya
 * 1997) is a forest of randomised kd-trees searched best-bin-first, the
 * scheme of Silpa-Anan and Hartley (2008) that FLANN implements: each tree
 * splits at the mean of a dimension drawn at random among the five of highest
 * variance (estimated on a sample of the node's points), the trees are
 * descended together from one priority queue of unexplored branches ordered
 * by their distance bound, and the search stops after `checks` data vectors
 * have been examined.  We build it ourselves rather than take FLANN's because
 * FLANN 1.9 shuffles every tree's points from std::random_device: its trees,
 * and so its answers, change from run to run whatever seed it is given.  Ours
 * draw from mb_rng with a fixed seed.  FLANN stays available (MB_KNN_FLANN)
 * as the reference to compare against.
 *
 * The exact search is a brute-force scan organised as matrix products: for a
 * sub-block of queries and a chunk of data rows, |q - d|^2 = |q|^2 + |d|^2 -
 * 2 q.d with the dot products from one sgemm.  Both sides are first centred on
 * the data mean, which keeps the cancellation in that formula small, and the
 * scan keeps a few more candidates than asked for.
 *
 * Whatever the search, every candidate's distance is finally recomputed in
 * double from the data and the list re-sorted (ties to the lower index), so
 * the order is that of the true distances.  Work is split into sub-blocks of
 * SUB_QUERIES queries whose shapes depend on the query count only, and each
 * query's answer depends on nothing but itself and the index; so outputs are
 * identical for any thread count.
 */
#include <flann/flann.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "mb-knn.h"
#include "mb-la.h"
#include "mb-util.h"

#define SUB_QUERIES 64     /* queries in one sgemm */
#define CHUNK_ROWS 1024    /* data rows in one sgemm */
#define EXTRA_CANDIDATES 8 /* kept beyond 2k by the exact scan, see above */
#define LEAF_SIZE 1        /* data vectors in a kd-tree leaf */
#define SPLIT_SAMPLE 100   /* points whose variance chooses a split */
#define SPLIT_CHOICES 5    /* dimensions of highest variance drawn from */

struct kd_node {
	int dim;               /* split dimension, -1 for a leaf */
	float cut;
	int32_t a, b;          /* children; for a leaf the range [a, b) of ind */
};

struct kd_tree {
	struct kd_node *nodes;
	size_t nnodes, cap;
	int32_t *ind;          /* permutation of the data rows, leaves contiguous */
	int32_t root;
};

struct mb_knn {
	const float *data;
	size_t m;
	int dim;
	struct mb_knn_opts opts;
	flann_index_t flann;
	struct FLANNParameters params;
	struct kd_tree *trees;
	double *mean;      /* exact search: data mean */
	float *norm2;      /* exact search: squared norms of the centred rows */
};

/* ---- kd-forest construction ---- */

static int32_t new_node(struct kd_tree *t)
{
	if (t->nnodes == t->cap) {
		t->cap = t->cap ? 2 * t->cap : 256;
		t->nodes = mb_reallocarray(t->nodes, t->cap, sizeof *t->nodes);
	}
	return (int32_t)t->nnodes++;
}

static int32_t divide(const struct mb_knn *idx, struct kd_tree *t, struct mb_rng *rng,
	double *mean, double *var, int32_t begin, int32_t end)
{
	int dim = idx->dim;
	int32_t self = new_node(t), count = end - begin;
	if (count <= LEAF_SIZE) {
		t->nodes[self] = (struct kd_node){ -1, 0, begin, end };
		return self;
	}
	int ns = count < SPLIT_SAMPLE ? count : SPLIT_SAMPLE;
	for (int j = 0; j < dim; j++)
		mean[j] = var[j] = 0;
	for (int i = 0; i < ns; i++) {
		const float *v = idx->data + (size_t)t->ind[begin + i] * (size_t)dim;
		for (int j = 0; j < dim; j++)
			mean[j] += v[j];
	}
	for (int j = 0; j < dim; j++)
		mean[j] /= ns;
	for (int i = 0; i < ns; i++) {
		const float *v = idx->data + (size_t)t->ind[begin + i] * (size_t)dim;
		for (int j = 0; j < dim; j++)
			var[j] += (v[j] - mean[j]) * (v[j] - mean[j]);
	}
	int top[SPLIT_CHOICES], ntop = 0;
	for (int j = 0; j < dim; j++) {
		if (ntop == SPLIT_CHOICES && !(var[j] > var[top[ntop - 1]]))
			continue;
		int p = ntop < SPLIT_CHOICES ? ntop++ : ntop - 1;
		while (p > 0 && var[top[p - 1]] < var[j]) {
			top[p] = top[p - 1];
			p--;
		}
		top[p] = j;
	}
	int d = top[mb_rng_below(rng, (uint64_t)ntop)];
	float cut = (float)mean[d];
	int32_t lo = begin, hi = end - 1;
	while (lo <= hi) {
		if (idx->data[(size_t)t->ind[lo] * (size_t)dim + (size_t)d] < cut) {
			lo++;
		} else {
			int32_t tmp = t->ind[lo];
			t->ind[lo] = t->ind[hi];
			t->ind[hi--] = tmp;
		}
	}
	int32_t mid = lo;
	if (mid == begin || mid == end)
		mid = begin + count / 2;   /* all sampled values equal: split anywhere */
	int32_t left = divide(idx, t, rng, mean, var, begin, mid);
	int32_t right = divide(idx, t, rng, mean, var, mid, end);
	t->nodes[self] = (struct kd_node){ d, cut, left, right };
	return self;
}

static void build_forest(struct mb_knn *idx)
{
	int nt = idx->opts.trees < 1 ? 1 : idx->opts.trees;
	idx->opts.trees = nt;
	idx->trees = mb_calloc((size_t)nt, sizeof *idx->trees);
	double *mean = mb_mallocarray((size_t)idx->dim, sizeof *mean);
	double *var = mb_mallocarray((size_t)idx->dim, sizeof *var);
	for (int k = 0; k < nt; k++) {
		struct kd_tree *t = &idx->trees[k];
		struct mb_rng rng;
		mb_rng_seed(&rng, idx->opts.seed + (uint64_t)k * 0x9e3779b97f4a7c15u);
		t->ind = mb_mallocarray(idx->m, sizeof *t->ind);
		for (size_t i = 0; i < idx->m; i++)
			t->ind[i] = (int32_t)i;
		/* a random order makes the first SPLIT_SAMPLE points of a node a sample */
		for (size_t i = idx->m - 1; i > 0; i--) {
			size_t j = (size_t)mb_rng_below(&rng, (uint64_t)i + 1);
			int32_t tmp = t->ind[i];
			t->ind[i] = t->ind[j];
			t->ind[j] = tmp;
		}
		t->root = divide(idx, t, &rng, mean, var, 0, (int32_t)idx->m);
	}
	free(mean);
	free(var);
}

struct mb_knn *mb_knn_build(const float *data, size_t m, int dim, const struct mb_knn_opts *o)
{
	if (m == 0)
		mb_die("mb_knn_build: no data vectors");
	if (dim < 1)
		mb_die("mb_knn_build: bad dimension %d", dim);
	if (m > 0x7fffffff)
		mb_die("mb_knn_build: %zu vectors are more than an index can hold", m);
	struct mb_knn *idx = mb_calloc(1, sizeof *idx);
	idx->data = data;
	idx->m = m;
	idx->dim = dim;
	idx->opts = *o;
	if (idx->opts.threads < 1)
		idx->opts.threads = 1;
	if (o->search == MB_KNN_EXACT) {
		idx->mean = mb_calloc((size_t)dim, sizeof *idx->mean);
		idx->norm2 = mb_mallocarray(m, sizeof *idx->norm2);
		for (size_t i = 0; i < m; i++)
			for (int j = 0; j < dim; j++)
				idx->mean[j] += data[i * (size_t)dim + (size_t)j];
		for (int j = 0; j < dim; j++)
			idx->mean[j] /= (double)m;
		for (size_t i = 0; i < m; i++) {
			double s = 0;
			for (int j = 0; j < dim; j++) {
				float c = (float)(data[i * (size_t)dim + (size_t)j] - idx->mean[j]);
				s += (double)c * c;
			}
			idx->norm2[i] = (float)s;
		}
		return idx;
	}
	if (o->search == MB_KNN_FOREST) {
		build_forest(idx);
		return idx;
	}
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
	idx->flann = flann_build_index_float((float *)data, (int)m, dim, &speedup, &idx->params);
	if (!idx->flann)
		mb_die("mb_knn_build: FLANN could not build its kd-trees");
	return idx;
}

void mb_knn_free(struct mb_knn *idx)
{
	if (!idx)
		return;
	if (idx->flann)
		flann_free_index_float(idx->flann, &idx->params);
	for (int t = 0; idx->trees && t < idx->opts.trees; t++) {
		free(idx->trees[t].nodes);
		free(idx->trees[t].ind);
	}
	free(idx->trees);
	free(idx->mean);
	free(idx->norm2);
	free(idx);
}

static double distance(const float *a, const float *b, int dim)
{
	double s = 0;
	for (int j = 0; j < dim; j++) {
		double d = (double)a[j] - (double)b[j];
		s += d * d;
	}
	return sqrt(s);
}

struct candidate {
	double dist;
	int32_t index;
};

static int by_distance(const void *pa, const void *pb)
{
	const struct candidate *a = pa, *b = pb;
	if (a->dist != b->dist)
		return a->dist < b->dist ? -1 : 1;
	return (a->index > b->index) - (a->index < b->index);
}

/* Recomputes the distances of n candidate indices, drops invalid and repeated
 * ones, sorts and writes the first k (padded with -1). */
static void finish_query(const struct mb_knn *idx, const float *q, const int32_t *ind, int n,
	int k, struct candidate *c, int32_t *nbr, float *dist)
{
	int nc = 0;
	for (int i = 0; i < n; i++) {
		if (ind[i] < 0 || (size_t)ind[i] >= idx->m)
			continue;
		c[nc].index = ind[i];
		c[nc].dist = distance(q, idx->data + (size_t)ind[i] * (size_t)idx->dim, idx->dim);
		nc++;
	}
	qsort(c, (size_t)nc, sizeof *c, by_distance);
	int out = 0;
	for (int i = 0; i < nc && out < k; i++) {
		if (out > 0 && c[i].index == nbr[out - 1])
			continue;
		nbr[out] = c[i].index;
		dist[out] = (float)c[i].dist;
		out++;
	}
	for (; out < k; out++) {
		nbr[out] = -1;
		dist[out] = -1;
	}
}

/* ---- exact search ---- */

struct exact_job {
	const struct mb_knn *idx;
	const float *queries;
	size_t nq;
	int k, keep;            /* asked for, kept while scanning */
	int32_t *nbr;
	float *dist;
	int nthreads, thread;
};

/* Inserts (d, i) into the ascending list of at most keep entries. */
static void keep_best(float *cd, int32_t *ci, int *count, int keep, float d, int32_t i)
{
	int n = *count;
	if (n == keep) {
		if (!(d < cd[n - 1]))
			return;
		n--;
	}
	int p = n;
	while (p > 0 && cd[p - 1] > d) {
		cd[p] = cd[p - 1];
		ci[p] = ci[p - 1];
		p--;
	}
	cd[p] = d;
	ci[p] = i;
	*count = n + 1;
}

static void *exact_worker(void *arg)
{
	struct exact_job *job = arg;
	const struct mb_knn *idx = job->idx;
	int dim = idx->dim, keep = job->keep;
	size_t m = idx->m, ud = (size_t)dim;
	float *qc = mb_mallocarray((size_t)SUB_QUERIES * ud, sizeof *qc);
	float *qn = mb_mallocarray(SUB_QUERIES, sizeof *qn);
	float *chunk = mb_mallocarray((size_t)CHUNK_ROWS * ud, sizeof *chunk);
	float *prod = mb_mallocarray((size_t)SUB_QUERIES * CHUNK_ROWS, sizeof *prod);
	float *cd = mb_mallocarray((size_t)SUB_QUERIES * (size_t)keep, sizeof *cd);
	int32_t *ci = mb_mallocarray((size_t)SUB_QUERIES * (size_t)keep, sizeof *ci);
	int *count = mb_mallocarray(SUB_QUERIES, sizeof *count);
	struct candidate *cand = mb_mallocarray((size_t)keep, sizeof *cand);
	size_t nsub = (job->nq + SUB_QUERIES - 1) / SUB_QUERIES;
	for (size_t sb = (size_t)job->thread; sb < nsub; sb += (size_t)job->nthreads) {
		size_t q0 = sb * SUB_QUERIES;
		int nb = (int)(job->nq - q0 < SUB_QUERIES ? job->nq - q0 : SUB_QUERIES);
		for (int i = 0; i < nb; i++) {
			double s = 0;
			for (int j = 0; j < dim; j++) {
				float c = (float)(job->queries[(q0 + (size_t)i) * ud + (size_t)j] - idx->mean[j]);
				qc[(size_t)i * ud + (size_t)j] = c;
				s += (double)c * c;
			}
			qn[i] = (float)s;
			count[i] = 0;
		}
		for (size_t c0 = 0; c0 < m; c0 += CHUNK_ROWS) {
			int nr = (int)(m - c0 < CHUNK_ROWS ? m - c0 : CHUNK_ROWS);
			for (int r = 0; r < nr; r++)
				for (int j = 0; j < dim; j++)
					chunk[(size_t)r * ud + (size_t)j] =
						(float)(idx->data[(c0 + (size_t)r) * ud + (size_t)j] - idx->mean[j]);
			mb_sgemm(0, 1, nb, nr, dim, 1.0f, qc, dim, chunk, dim, 0.0f, prod, nr);
			for (int i = 0; i < nb; i++) {
				const float *pr = prod + (size_t)i * (size_t)nr;
				float *d = cd + (size_t)i * (size_t)keep;
				int32_t *ix = ci + (size_t)i * (size_t)keep;
				for (int r = 0; r < nr; r++) {
					float d2 = qn[i] + idx->norm2[c0 + (size_t)r] - 2 * pr[r];
					if (count[i] < keep || d2 < d[keep - 1])
						keep_best(d, ix, &count[i], keep, d2, (int32_t)(c0 + (size_t)r));
				}
			}
		}
		for (int i = 0; i < nb; i++) {
			size_t q = q0 + (size_t)i;
			finish_query(idx, job->queries + q * ud, ci + (size_t)i * (size_t)keep, count[i],
				job->k, cand, job->nbr + q * (size_t)job->k, job->dist + q * (size_t)job->k);
		}
	}
	free(qc);
	free(qn);
	free(chunk);
	free(prod);
	free(cd);
	free(ci);
	free(count);
	free(cand);
	return NULL;
}

/* Runs worker over the sub-blocks of the queries on the index's threads. */
static void run_threads(void *(*worker)(void *), const struct mb_knn *idx, const float *queries,
	size_t nq, int k, int32_t *nbr, float *dist)
{
	int nthreads = idx->opts.threads;
	size_t nsub = (nq + SUB_QUERIES - 1) / SUB_QUERIES;
	if ((size_t)nthreads > nsub)
		nthreads = (int)nsub;
	if (nthreads < 1)
		nthreads = 1;
	size_t keep = 2 * (size_t)k + EXTRA_CANDIDATES;
	if (keep > idx->m)
		keep = idx->m;
	struct exact_job *jobs = mb_calloc((size_t)nthreads, sizeof *jobs);
	pthread_t *tid = mb_calloc((size_t)nthreads, sizeof *tid);
	for (int t = 0; t < nthreads; t++) {
		jobs[t] = (struct exact_job){ idx, queries, nq, k, (int)keep, nbr, dist, nthreads, t };
		if (t > 0 && pthread_create(&tid[t], NULL, worker, &jobs[t]))
			mb_die("cannot start a search thread:");
	}
	worker(&jobs[0]);
	for (int t = 1; t < nthreads; t++)
		pthread_join(tid[t], NULL);
	free(jobs);
	free(tid);
}

/* ---- kd-forest search ---- */

static float distance2f(const float *a, const float *b, int dim)
{
	/* eight partial sums: independent chains the compiler can pipeline */
	float acc[8] = {0};
	int j = 0;
	for (; j + 8 <= dim; j += 8)
		for (int l = 0; l < 8; l++) {
			float d = a[j + l] - b[j + l];
			acc[l] += d * d;
		}
	float s = 0;
	for (; j < dim; j++)
		s += (a[j] - b[j]) * (a[j] - b[j]);
	for (int l = 0; l < 8; l++)
		s += acc[l];
	return s;
}

struct branch {
	float bound;
	int32_t tree, node;
};

struct forest_state {
	const struct mb_knn *idx;
	const float *q;
	uint32_t *stamp, query_id;
	struct branch *heap;
	size_t nheap, heap_cap;
	float *rd;
	int32_t *ri;
	int keep, count, checks;
};

static void heap_push(struct forest_state *s, float bound, int32_t tree, int32_t node)
{
	if (s->nheap == s->heap_cap) {
		s->heap_cap = s->heap_cap ? 2 * s->heap_cap : 256;
		s->heap = mb_reallocarray(s->heap, s->heap_cap, sizeof *s->heap);
	}
	size_t i = s->nheap++;
	while (i > 0 && s->heap[(i - 1) / 2].bound > bound) {
		s->heap[i] = s->heap[(i - 1) / 2];
		i = (i - 1) / 2;
	}
	s->heap[i] = (struct branch){ bound, tree, node };
}

static struct branch heap_pop(struct forest_state *s)
{
	struct branch top = s->heap[0], last = s->heap[--s->nheap];
	size_t i = 0, n = s->nheap;
	for (;;) {
		size_t c = 2 * i + 1;
		if (c >= n)
			break;
		if (c + 1 < n && s->heap[c + 1].bound < s->heap[c].bound)
			c++;
		if (!(s->heap[c].bound < last.bound))
			break;
		s->heap[i] = s->heap[c];
		i = c;
	}
	if (n)
		s->heap[i] = last;
	return top;
}

/* Descends from node to a leaf, queueing the far side of every split, and
 * examines the leaf's vectors not seen before in this query. */
static void descend(struct forest_state *s, int32_t tree, int32_t node, float bound)
{
	const struct kd_tree *t = &s->idx->trees[tree];
	const struct kd_node *nd = &t->nodes[node];
	while (nd->dim >= 0) {
		float diff = s->q[nd->dim] - nd->cut;
		int32_t near = diff < 0 ? nd->a : nd->b, far = diff < 0 ? nd->b : nd->a;
		float fb = bound + diff * diff;
		if (s->count < s->keep || fb < s->rd[s->keep - 1])
			heap_push(s, fb, tree, far);
		nd = &t->nodes[near];
	}
	int dim = s->idx->dim;
	for (int32_t i = nd->a; i < nd->b; i++) {
		int32_t p = t->ind[i];
		if (s->stamp[p] == s->query_id)
			continue;
		s->stamp[p] = s->query_id;
		s->checks++;
		float d2 = distance2f(s->q, s->idx->data + (size_t)p * (size_t)dim, dim);
		if (s->count < s->keep || d2 < s->rd[s->keep - 1])
			keep_best(s->rd, s->ri, &s->count, s->keep, d2, p);
	}
}

static void *forest_worker(void *arg)
{
	struct exact_job *job = arg;
	const struct mb_knn *idx = job->idx;
	struct forest_state s = { .idx = idx, .keep = job->k < (int)idx->m ? job->k : (int)idx->m };
	s.stamp = mb_calloc(idx->m, sizeof *s.stamp);
	s.rd = mb_mallocarray((size_t)s.keep, sizeof *s.rd);
	s.ri = mb_mallocarray((size_t)s.keep, sizeof *s.ri);
	struct candidate *cand = mb_mallocarray((size_t)s.keep, sizeof *cand);
	size_t nsub = (job->nq + SUB_QUERIES - 1) / SUB_QUERIES, ud = (size_t)idx->dim;
	int max_checks = idx->opts.checks;
	for (size_t sb = (size_t)job->thread; sb < nsub; sb += (size_t)job->nthreads) {
		size_t q0 = sb * SUB_QUERIES, q1 = q0 + SUB_QUERIES < job->nq ? q0 + SUB_QUERIES : job->nq;
		for (size_t q = q0; q < q1; q++) {
			if (++s.query_id == 0) {   /* wrapped: forget every stamp */
				memset(s.stamp, 0, idx->m * sizeof *s.stamp);
				s.query_id = 1;
			}
			s.q = job->queries + q * ud;
			s.nheap = 0;
			s.count = s.checks = 0;
			for (int t = 0; t < idx->opts.trees; t++)
				descend(&s, t, idx->trees[t].root, 0);
			while (s.nheap && s.checks < max_checks) {
				struct branch b = heap_pop(&s);
				if (s.count == s.keep && !(b.bound < s.rd[s.keep - 1]))
					break;   /* the queue is ordered: nothing nearer remains */
				descend(&s, b.tree, b.node, b.bound);
			}
			finish_query(idx, s.q, s.ri, s.count, job->k, cand,
				job->nbr + q * (size_t)job->k, job->dist + q * (size_t)job->k);
		}
	}
	free(s.stamp);
	free(s.rd);
	free(s.ri);
	free(s.heap);
	free(cand);
	return NULL;
}

/* ---- FLANN search ---- */

static void flann_search(const struct mb_knn *idx, const float *queries, size_t nq, int k,
	int32_t *nbr, float *dist)
{
	int nn = (size_t)k < idx->m ? k : (int)idx->m;
	size_t nres = nq * (size_t)nn;
	int *ind = mb_mallocarray(nres, sizeof *ind);
	float *d2 = mb_mallocarray(nres, sizeof *d2);
	for (size_t i = 0; i < nres; i++)
		ind[i] = -1;
	struct FLANNParameters p = idx->params;
	if (flann_find_nearest_neighbors_index_float(idx->flann, (float *)queries, (int)nq, ind, d2,
		nn, &p) < 0)
		mb_die("mb_knn_search: FLANN search failed");
	struct candidate *cand = mb_mallocarray((size_t)nn, sizeof *cand);
	int32_t *ind32 = mb_mallocarray((size_t)nn, sizeof *ind32);
	for (size_t q = 0; q < nq; q++) {
		for (int i = 0; i < nn; i++)
			ind32[i] = ind[q * (size_t)nn + (size_t)i];
		finish_query(idx, queries + q * (size_t)idx->dim, ind32, nn, k, cand,
			nbr + q * (size_t)k, dist + q * (size_t)k);
	}
	free(cand);
	free(ind32);
	free(ind);
	free(d2);
}

void mb_knn_search(const struct mb_knn *idx, const float *queries, size_t nq, int k,
	int32_t *nbr, float *dist)
{
	if (k < 1)
		mb_die("mb_knn_search: k = %d", k);
	if (nq == 0)
		return;
	if (nq > 0x7fffffff / (size_t)k)
		mb_die("mb_knn_search: %zu queries in one call are too many", nq);
	if (idx->flann)
		flann_search(idx, queries, nq, k, nbr, dist);
	else
		run_threads(idx->trees ? forest_worker : exact_worker, idx, queries, nq, k, nbr, dist);
}

double mb_knn_self_mean(const struct mb_knn *idx, int k, size_t max_samples)
{
	size_t m = idx->m, ns = m < max_samples ? m : max_samples;
	if (m < 2 || ns == 0 || k < 1)
		return 0;
	int kk = (size_t)k + 1 < m ? k + 1 : (int)m;
	size_t ud = (size_t)idx->dim;
	float *q = mb_mallocarray(ns * ud, sizeof *q);
	size_t *who = mb_mallocarray(ns, sizeof *who);
	for (size_t s = 0; s < ns; s++) {
		/* evenly spaced, the same rows whatever the thread count */
		who[s] = (size_t)((double)s * (double)m / (double)ns);
		memcpy(q + s * ud, idx->data + who[s] * ud, ud * sizeof *q);
	}
	int32_t *nbr = mb_mallocarray(ns * (size_t)kk, sizeof *nbr);
	float *dist = mb_mallocarray(ns * (size_t)kk, sizeof *dist);
	mb_knn_search(idx, q, ns, kk, nbr, dist);
	double sum = 0;
	size_t n = 0;
	for (size_t s = 0; s < ns; s++) {
		const int32_t *nb = nbr + s * (size_t)kk;
		const float *di = dist + s * (size_t)kk;
		int self = -1;
		for (int i = 0; i < kk && self < 0; i++)
			if (nb[i] >= 0 && (size_t)nb[i] == who[s])
				self = i;
		int want = kk - 1, taken = 0;  /* drop self, or the farthest if self was missed */
		for (int i = 0; i < kk && taken < want; i++) {
			if (i == self || nb[i] < 0)
				continue;
			sum += di[i];
			n++;
			taken++;
		}
	}
	free(q);
	free(who);
	free(nbr);
	free(dist);
	return n ? sum / (double)n : 0;
}

int mb_knn_remove_outliers(int k, int32_t *nbr, float *dist, double limit)
{
	if (!(limit > 0))
		return 0;
	int removed = 0;
	for (int i = 1; i < k; i++)
		if (nbr[i] >= 0 && dist[i] > limit) {
			nbr[i] = -1;
			dist[i] = -1;
			removed++;
		}
	return removed;
}
