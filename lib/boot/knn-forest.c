/*
 * knn-forest.c - the randomised kd-forest on all coordinates, searched
 * best-bin-first (knn.c: Silpa-Anan and Hartley's scheme, FLANN's, with our
 * own seeded randomness), a block of SUB_QUERIES queries at a time on the
 * thread pool.
 */
#include <math.h>
#include <stdlib.h>

#include "boot/knn-internal.h"

#define LEAF_SIZE 1 /* data vectors in a kd-tree leaf */

static int32_t
divide(const struct mb_knn *idx, struct kd_tree *t, struct mb_rng *rng, double *mean, double *var,
	int32_t begin, int32_t end)
{
	int dim = idx->dim;
	int32_t self = knn_new_node(t), count = end - begin;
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
	int d = knn_pick_split(var, dim, rng);
	float cut = (float)mean[d];
	int32_t mid = knn_split_at(t->ind, begin, end, idx->data, (size_t)dim, (size_t)d, cut);
	int32_t left = divide(idx, t, rng, mean, var, begin, mid);
	int32_t right = divide(idx, t, rng, mean, var, mid, end);
	t->nodes[self] = (struct kd_node){ d, cut, left, right };
	return self;
}

void
knn_forest_build(struct mb_knn *idx)
{
	int nt = idx->opts.trees < 1 ? 1 : idx->opts.trees;
	idx->opts.trees = nt;
	idx->trees = mb_calloc((size_t)nt, sizeof *idx->trees);
	double *mean = mb_mallocarray((size_t)idx->dim, sizeof *mean);
	double *var = mb_mallocarray((size_t)idx->dim, sizeof *var);
	for (int k = 0; k < nt; k++) {
		struct kd_tree *t = &idx->trees[k];
		struct mb_rng rng;
		knn_start_tree(t, idx->m, idx->opts.seed, k, &rng);
		t->root = divide(idx, t, &rng, mean, var, 0, (int32_t)idx->m);
	}
	free(mean);
	free(var);
}

static float
distance2f(const float *a, const float *b, int dim)
{
	/* eight partial sums: independent chains the compiler can pipeline */
	float acc[8] = { 0 };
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

/* a thread's search state, kept from block to block */
struct forest_state {
	const struct mb_knn *idx;
	const float *q;
	uint32_t *stamp, query_id;
	struct branch_heap heap;
	float *rd;
	int32_t *ri;
	int keep, count, checks;
};

/* Descends from node to a leaf and examines the leaf's vectors not seen
 * before in this query. */
static void
descend(struct forest_state *s, int32_t tree, int32_t node, float bound)
{
	const struct kd_tree *t = &s->idx->trees[tree];
	const struct kd_node *nd = knn_to_leaf(t, &s->heap, s->q, tree, node, bound,
		s->count < s->keep ? INFINITY : s->rd[s->keep - 1]);
	int dim = s->idx->dim;
	for (int32_t i = nd->a; i < nd->b; i++) {
		int32_t p = t->ind[i];
		if (s->stamp[p] == s->query_id)
			continue;
		s->stamp[p] = s->query_id;
		s->checks++;
		float d2 = distance2f(s->q, s->idx->data + (size_t)p * (size_t)dim, dim);
		if (s->count < s->keep || d2 < s->rd[s->keep - 1])
			mb_knn_keep_best(s->rd, s->ri, &s->count, s->keep, d2, p);
	}
}

struct forest_search {
	const struct mb_knn *idx;
	const float *queries;
	size_t nq;
	int k;
	int32_t *nbr;
	float *dist;
};

struct forest_scratch {
	struct forest_state s;
	struct candidate *cand;
};

static void *
forest_scratch_new(void *ctx)
{
	const struct forest_search *job = ctx;
	const struct mb_knn *idx = job->idx;
	size_t keep = (size_t)(job->k < (int)idx->m ? job->k : (int)idx->m);
	struct forest_scratch *x;
	struct mb_arena a = mb_arena_new(mb_arena_size(1, sizeof *x) +
		mb_arena_size(idx->m, sizeof *x->s.stamp) + mb_arena_size(keep, sizeof *x->s.rd) +
		mb_arena_size(keep, sizeof *x->s.ri) + mb_arena_size(keep, sizeof *x->cand));
	x = mb_arena_take(&a, 1, sizeof *x);
	x->s = (struct forest_state){ .idx = idx, .keep = (int)keep };
	x->s.stamp = mb_arena_take(&a, idx->m, sizeof *x->s.stamp); /* zeroed */
	x->s.rd = mb_arena_take(&a, keep, sizeof *x->s.rd);
	x->s.ri = mb_arena_take(&a, keep, sizeof *x->s.ri);
	x->cand = mb_arena_take(&a, keep, sizeof *x->cand);
	return x;
}

/* the heap grows while searching, outside the arena */
static void
forest_scratch_free(void *p)
{
	struct forest_scratch *x = p;
	free(x->s.heap.b);
	free(x);
}

static void
forest_block(void *ctx, int sb, void *scratch)
{
	const struct forest_search *job = ctx;
	struct forest_scratch *x = scratch;
	struct forest_state s = x->s;
	struct candidate *cand = x->cand;
	const struct mb_knn *idx = job->idx;
	size_t ud = (size_t)idx->dim;
	int max_checks = idx->opts.checks;
	size_t q0 = (size_t)sb * SUB_QUERIES,
	       q1 = q0 + SUB_QUERIES < job->nq ? q0 + SUB_QUERIES : job->nq;
	for (size_t q = q0; q < q1; q++) {
		if (++s.query_id == 0) { /* wrapped: forget every stamp */
			memset(s.stamp, 0, idx->m * sizeof *s.stamp);
			s.query_id = 1;
		}
		s.q = job->queries + q * ud;
		s.heap.n = 0;
		s.count = s.checks = 0;
		for (int t = 0; t < idx->opts.trees; t++)
			descend(&s, t, idx->trees[t].root, 0);
		while (s.heap.n && s.checks < max_checks) {
			struct branch b = knn_heap_pop(&s.heap);
			if (s.count == s.keep && !(b.bound < s.rd[s.keep - 1]))
				break; /* the queue is ordered: nothing nearer remains */
			descend(&s, b.tree, b.node, b.bound);
		}
		knn_finish_query(idx, s.q, s.ri, s.count, job->k, cand,
			job->nbr + q * (size_t)job->k, job->dist + q * (size_t)job->k);
	}
	x->s = s;
}

void
knn_forest_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	struct forest_search job = { idx, queries, nq, k, nbr, dist };
	mb_run_blocks(&(struct mb_blocks){ (int)((nq + SUB_QUERIES - 1) / SUB_QUERIES),
			      forest_block, forest_scratch_new, forest_scratch_free, &job },
		idx->opts.threads);
}
