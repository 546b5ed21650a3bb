/*
 * knn-projected-search.c - the search of the forest over principal
 * components (knn.c): queries projected and put in the order of the leaves
 * they fall in, searched best-bin-first by the bound, in contiguous shares of
 * that order on the thread pool, and their candidates' full distances taken
 * in a sweep through the data rows.
 */
#include <math.h>
#include <stdlib.h>

#include "boot/knn-internal.h"

#define PREFETCH_AHEAD 4        /* data rows fetched ahead of the one being read */
#define KEY_DEPTH 12            /* tree levels that order a block of queries */
#define PAIRS_AT_ONCE (1 << 17) /* full distances sorted and swept at once */
#ifndef EXACT_GROUP
#define EXACT_GROUP 64 /* queries whose full distances are taken together */
#endif

/* The squared distance of two projected points of nchunks x LANES floats,
 * summed a chunk at a time and abandoned (returning a partial sum >= limit)
 * once it reaches limit.  Inlined into the kernel that scans a leaf. */
static inline float
bound_distance2(const float *a, const float *b, int nchunks, float limit)
{
	float s = 0;
	for (int c = 0; c < nchunks; c++) {
		lanes8 xl, xh, yl, yh;
		memcpy(&xl, a + c * LANES, sizeof xl);
		memcpy(&xh, a + c * LANES + 8, sizeof xh);
		memcpy(&yl, b + c * LANES, sizeof yl);
		memcpy(&yh, b + c * LANES + 8, sizeof yh);
		xl -= yl;
		xh -= yh;
		s += sum16(xl * xl, xh * xh);
		if (!(s < limit))
			break;
	}
	return s;
}

/* A search of one block of queries: their projections, the order they are
 * searched in, the candidates and their distances. */
struct pca_search {
	const struct mb_knn *idx;
	const float *queries;
	size_t nq;
	int k, ncand;
	float *points;   /* nq x lanes */
	uint64_t *order; /* leaf position << 32 | query, sorted */
	int32_t *nbr;
	float *dist;
	int nthreads;
};

static void
project_queries_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct pca_search *s = arg;
	const struct mb_knn *idx = s->idx;
	const struct pca *pc = idx->pca;
	const struct kd_tree *t = &idx->trees[0];
	size_t q0 = (size_t)block * SUB_QUERIES,
	       q1 = q0 + SUB_QUERIES < s->nq ? q0 + SUB_QUERIES : s->nq;
	size_t ul = (size_t)pc->lanes;
	knn_project_rows(pc, s->queries, idx->dim, NULL, q0, q1, s->points + q0 * ul);
	for (size_t q = q0; q < q1; q++) {
		const float *p = s->points + q * ul;
		/* the order: the subtree KEY_DEPTH levels down (nodes are numbered
		 * depth first, so a subtree's are consecutive) */
		int32_t node = t->root;
		for (int depth = 0; depth < KEY_DEPTH && t->nodes[node].dim >= 0; depth++) {
			const struct kd_node *nd = &t->nodes[node];
			node = p[nd->dim] < nd->cut ? nd->a : nd->b;
		}
		s->order[q] = (uint64_t)(uint32_t)node << 32 | (uint64_t)q;
	}
}

struct pca_state {
	const struct mb_knn *idx;
	const float *q; /* the query's projected point */
	struct branch_heap heap;
	float *cd;   /* candidates' bounds, ascending */
	int32_t *cp; /* their point numbers */
	int count, keep, checks, nchunks;
	uint32_t *stamp, query_id; /* several trees: points seen in this query */
};

static inline void
keep_candidate(struct pca_state *s, float d, int32_t point)
{
	int n = s->count;
	if (n == s->keep)
		n--;
	int p = n;
	while (p > 0 && s->cd[p - 1] > d) {
		s->cd[p] = s->cd[p - 1];
		s->cp[p] = s->cp[p - 1];
		p--;
	}
	s->cd[p] = d;
	s->cp[p] = point;
	s->count = n + 1;
}

/* Examines the points of a leaf of tree t: the one place where the time of a
 * search goes, so one call per leaf; the bounds of all its points after the
 * first chunk at once, the rest of a point's only while it stays below the
 * worst candidate kept. */
KERNEL static void
scan_leaf(struct pca_state *s, const struct kd_tree *t, const struct kd_node *leaf)
{
	const float *h = t->heads + (size_t)(-1 - leaf->dim) * LANES * LANES;
	lanes8 lo = { 0 }, hi = { 0 };
	for (int j = 0; j < LANES; j++) {
		lanes8 vl, vh;
		memcpy(&vl, h + j * LANES, sizeof vl);
		memcpy(&vh, h + j * LANES + 8, sizeof vh);
		vl -= s->q[j];
		vh -= s->q[j];
		lo += vl * vl;
		hi += vh * vh;
	}
	float acc[LANES];
	memcpy(acc, &lo, sizeof lo);
	memcpy(acc + 8, &hi, sizeof hi);
	size_t ut = (size_t)s->idx->pca->lanes - LANES;
	for (int32_t i = leaf->a; i < leaf->b; i++) {
		int32_t point = t->ind[i];
		if (s->stamp) {
			if (s->stamp[point] == s->query_id)
				continue;
			s->stamp[point] = s->query_id;
		}
		s->checks++;
		float limit = s->count < s->keep ? INFINITY : s->cd[s->keep - 1];
		float d = acc[i - leaf->a];
		if (d < limit && t->tail)
			d += bound_distance2(
				s->q + LANES, t->tail + (size_t)i * ut, s->nchunks - 1, limit - d);
		if (d < limit)
			keep_candidate(s, d, point);
	}
}

static void
pca_descend(struct pca_state *s, int32_t tree, int32_t node, float bound)
{
	const struct kd_tree *t = &s->idx->trees[tree];
	scan_leaf(s, t,
		knn_to_leaf(t, &s->heap, s->q, tree, node, bound,
			s->count < s->keep ? INFINITY : s->cd[s->keep - 1]));
}

/* One query's best-bin-first search: its candidates in st->cd, st->cp. */
static void
pca_search_one(struct pca_state *st, const float *point)
{
	const struct mb_knn *idx = st->idx;
	st->q = point;
	st->heap.n = 0;
	st->count = st->checks = 0;
	st->query_id++;
	for (int t = 0; t < idx->opts.trees; t++)
		pca_descend(st, t, idx->trees[t].root, 0);
	while (st->heap.n && st->checks < idx->opts.checks) {
		struct branch b = knn_heap_pop(&st->heap);
		if (st->count == st->keep && !(b.bound < st->cd[st->keep - 1]))
			break; /* the queue is ordered: nothing nearer remains */
		pca_descend(st, b.tree, b.node, b.bound);
	}
}

/* A query's answer from its candidates' rows and squared distances: with
 * their duplicates (the same distance), sorted, the first k. */
static void
assemble(const struct pca *pc, const int32_t *rows, const double *d2, int n, int k,
	struct candidate **c, size_t *cap, int32_t *nbr, float *dist)
{
	size_t total = 0;
	for (int i = 0; i < n; i++)
		for (int32_t row = rows[i], copies = 0; row >= 0 && copies < k; copies++) {
			if (total == *cap) {
				*cap = 2 * *cap + 64;
				*c = mb_reallocarray(*c, *cap, sizeof **c);
			}
			(*c)[total++] = (struct candidate){ d2[i], row };
			row = pc->dup_next ? pc->dup_next[row] : -1;
		}
	struct candidate *a = *c;
	if (total > 64) {
		qsort(a, total, sizeof *a, knn_by_distance);
	} else {
		for (size_t i = 1; i < total; i++) { /* in bound order: nearly sorted */
			struct candidate x = a[i];
			size_t j = i;
			while (j > 0 && knn_by_distance(&a[j - 1], &x) > 0) {
				a[j] = a[j - 1];
				j--;
			}
			a[j] = x;
		}
	}
	for (int i = 0; i < k; i++) {
		nbr[i] = (size_t)i < total ? a[i].index : -1;
		dist[i] = (size_t)i < total ? (float)sqrt(a[i].dist) : -1;
	}
}

/* Searches the queries order[o0..o1) and writes their answers, a chunk of
 * queries at a time: the searches, then all the chunk's full distances in
 * increasing order of data row (a sweep through the data, prefetched, rather
 * than reads from anywhere), then the answers. */
static void
pca_search_range(struct pca_search *s, size_t o0, size_t o1)
{
	const struct mb_knn *idx = s->idx;
	const struct pca *pc = idx->pca;
	size_t nc = (size_t)s->ncand, ud = (size_t)idx->dim, uk = (size_t)s->k;
	size_t chunk = PAIRS_AT_ONCE / nc > 0 ? PAIRS_AT_ONCE / nc : 1;
	if (chunk > o1 - o0)
		chunk = o1 - o0;
	struct pca_state st = { .idx = idx, .keep = s->ncand, .nchunks = pc->lanes / LANES };
	st.cd = mb_mallocarray(nc, sizeof *st.cd);
	st.cp = mb_mallocarray(nc, sizeof *st.cp);
	if (idx->opts.trees > 1)
		st.stamp = mb_calloc(pc->npoints, sizeof *st.stamp);
	int32_t *rows = mb_mallocarray(chunk * nc, sizeof *rows);
	int *ncands = mb_mallocarray(chunk, sizeof *ncands);
	uint64_t *pairs = mb_mallocarray(chunk * nc, sizeof *pairs);
	uint64_t *tmp = mb_mallocarray(chunk * nc, sizeof *tmp);
	double *d2 = mb_mallocarray(chunk * nc, sizeof *d2);
	struct candidate *c = NULL;
	size_t ccap = 0;
	int bits = knn_bits_for(idx->m);
	for (size_t c0 = o0; c0 < o1; c0 += chunk) {
		size_t c1 = c0 + chunk < o1 ? c0 + chunk : o1, npairs = 0;
		for (size_t o = c0; o < c1; o++) {
			size_t q = (size_t)(uint32_t)s->order[o], slot = o - c0;
			pca_search_one(&st, s->points + q * (size_t)pc->lanes);
			ncands[slot] = st.count;
			for (int i = 0; i < st.count; i++) {
				size_t at = slot * nc + (size_t)i;
				rows[at] = pc->row[st.cp[i]];
				pairs[npairs++] = (uint64_t)(uint32_t)rows[at] << 32 | (uint64_t)at;
			}
		}
		/* a group of queries at a time, whose rows stay in cache */
		for (size_t g0 = 0; g0 < npairs;) {
			size_t g1 = g0, group = (size_t)(uint32_t)pairs[g0] / nc / EXACT_GROUP;
			while (g1 < npairs &&
				(size_t)(uint32_t)pairs[g1] / nc / EXACT_GROUP == group)
				g1++;
			knn_radix_sort_high(pairs + g0, tmp, g1 - g0, bits);
			for (size_t i = g0; i < g1; i++) {
				if (i + PREFETCH_AHEAD < g1) {
					const char *ahead = (const char *)(idx->data +
						(pairs[i + PREFETCH_AHEAD] >> 32) * ud);
					for (size_t b = 0; b < ud * sizeof(float); b += 64)
						__builtin_prefetch(ahead + b);
				}
				size_t at = (size_t)(uint32_t)pairs[i],
				       q = (size_t)(uint32_t)s->order[c0 + at / nc];
				d2[at] = knn_exact_distance2(s->queries + q * ud,
					idx->data + (pairs[i] >> 32) * ud, idx->dim);
			}
			g0 = g1;
		}
		for (size_t o = c0; o < c1; o++) {
			size_t q = (size_t)(uint32_t)s->order[o], slot = o - c0;
			assemble(pc, rows + slot * nc, d2 + slot * nc, ncands[slot], s->k, &c,
				&ccap, s->nbr + q * uk, s->dist + q * uk);
		}
	}
	free(c);
	free(st.cd);
	free(st.cp);
	free(st.stamp);
	free(st.heap.b);
	free(rows);
	free(ncands);
	free(pairs);
	free(tmp);
	free(d2);
}

static void
pca_search_block(void *arg, int block, void *scratch)
{
	(void)scratch;
	struct pca_search *s = arg;
	/* contiguous shares of the sorted order: neighbouring searches together */
	size_t per = (s->nq + (size_t)s->nthreads - 1) / (size_t)s->nthreads;
	size_t o0 = (size_t)block * per, o1 = o0 + per < s->nq ? o0 + per : s->nq;
	if (o0 < o1)
		pca_search_range(s, o0, o1);
}

void
knn_projected_search(
	const struct mb_knn *idx, const float *queries, size_t nq, int k, int32_t *nbr, float *dist)
{
	const struct pca *pc = idx->pca;
	int ncand = pc->candidates > 0 ? pc->candidates : mb_knn_default_candidates(k);
	if (ncand < k)
		ncand = k;
	if ((size_t)ncand > pc->npoints)
		ncand = (int)pc->npoints;
	struct pca_search s = { idx, queries, nq, k, ncand, NULL, NULL, nbr, dist,
		idx->opts.threads };
	s.points = mb_mallocarray(nq, (size_t)pc->lanes * sizeof *s.points);
	s.order = mb_mallocarray(nq, sizeof *s.order);
	mb_run_blocks(&(struct mb_blocks){ (int)((nq + SUB_QUERIES - 1) / SUB_QUERIES),
			      project_queries_block, NULL, NULL, &s },
		idx->opts.threads);
	uint64_t *tmp = mb_mallocarray(nq, sizeof *tmp);
	knn_radix_sort_high(s.order, tmp, nq, knn_bits_for(idx->trees[0].nnodes));
	free(tmp);
	if ((size_t)s.nthreads > nq)
		s.nthreads = (int)nq;
	mb_run_blocks(
		&(struct mb_blocks){ s.nthreads, pca_search_block, NULL, NULL, &s }, s.nthreads);
	free(s.points);
	free(s.order);
}
