/*
 * knn-tree.c - the kd-tree pieces both forests (knn-forest.c on all
 * coordinates, knn-projected.c on principal components) are made of: a tree's
 * shuffled start, its nodes, the choice and making of a split, and the
 * best-bin-first queue of unexplored branches.
 */
#include "boot/knn-internal.h"

#define SPLIT_CHOICES 5 /* dimensions of highest variance drawn from */

/* Tree number `tree` over points 0..n-1 in a random order from its own seed
 * (a random order makes the first SPLIT_SAMPLE points of a node a sample);
 * rng goes on to draw the splits. */
void
knn_start_tree(struct kd_tree *t, size_t n, uint64_t seed, int tree, struct mb_rng *rng)
{
	mb_rng_seed(rng, seed + (uint64_t)tree * 0x9e3779b97f4a7c15u);
	t->ind = mb_mallocarray(n, sizeof *t->ind);
	for (size_t i = 0; i < n; i++)
		t->ind[i] = (int32_t)i;
	for (size_t i = n - 1; i > 0; i--) {
		size_t j = (size_t)mb_rng_below(rng, (uint64_t)i + 1);
		int32_t tmp = t->ind[i];
		t->ind[i] = t->ind[j];
		t->ind[j] = tmp;
	}
}

int32_t
knn_new_node(struct kd_tree *t)
{
	if (t->nnodes == t->cap) {
		t->cap = t->cap ? 2 * t->cap : 256;
		t->nodes = mb_reallocarray(t->nodes, t->cap, sizeof *t->nodes);
	}
	return (int32_t)t->nnodes++;
}

/* One of the SPLIT_CHOICES coordinates of highest variance among n, drawn
 * from rng. */
int
knn_pick_split(const double *var, int n, struct mb_rng *rng)
{
	int top[SPLIT_CHOICES], ntop = 0;
	for (int j = 0; j < n; j++) {
		if (ntop == SPLIT_CHOICES && !(var[j] > var[top[ntop - 1]]))
			continue;
		int p = ntop < SPLIT_CHOICES ? ntop++ : ntop - 1;
		while (p > 0 && var[top[p - 1]] < var[j]) {
			top[p] = top[p - 1];
			p--;
		}
		top[p] = j;
	}
	return top[mb_rng_below(rng, (uint64_t)ntop)];
}

/* Partitions ind[begin, end) into the rows whose element col (rows of
 * stride floats) is below cut, then the others; the boundary, or the middle
 * when one side is empty (all sampled values equal: split anywhere). */
int32_t
knn_split_at(int32_t *ind, int32_t begin, int32_t end, const float *rows, size_t stride, size_t col,
	float cut)
{
	int32_t lo = begin, hi = end - 1;
	while (lo <= hi) {
		if (rows[(size_t)ind[lo] * stride + col] < cut) {
			lo++;
		} else {
			int32_t tmp = ind[lo];
			ind[lo] = ind[hi];
			ind[hi--] = tmp;
		}
	}
	return lo == begin || lo == end ? begin + (end - begin) / 2 : lo;
}

void
knn_heap_push(struct branch_heap *h, float bound, int32_t tree, int32_t node)
{
	if (h->n == h->cap) {
		h->cap = h->cap ? 2 * h->cap : 256;
		h->b = mb_reallocarray(h->b, h->cap, sizeof *h->b);
	}
	size_t i = h->n++;
	while (i > 0 && h->b[(i - 1) / 2].bound > bound) {
		h->b[i] = h->b[(i - 1) / 2];
		i = (i - 1) / 2;
	}
	h->b[i] = (struct branch){ bound, tree, node };
}

struct branch
knn_heap_pop(struct branch_heap *h)
{
	struct branch top = h->b[0], last = h->b[--h->n];
	size_t i = 0, n = h->n;
	for (;;) {
		size_t c = 2 * i + 1;
		if (c >= n)
			break;
		if (c + 1 < n && h->b[c + 1].bound < h->b[c].bound)
			c++;
		if (!(h->b[c].bound < last.bound))
			break;
		h->b[i] = h->b[c];
		i = c;
	}
	if (n)
		h->b[i] = last;
	return top;
}

/* Descends tree t from node to the leaf of q, queueing the far side of every
 * split whose bound is below worst (the worst candidate kept, which no
 * descent changes: candidates are only taken at the leaf). */
const struct kd_node *
knn_to_leaf(const struct kd_tree *t, struct branch_heap *h, const float *q, int32_t tree,
	int32_t node, float bound, float worst)
{
	const struct kd_node *nd = &t->nodes[node];
	while (nd->dim >= 0) {
		float diff = q[nd->dim] - nd->cut;
		int32_t near = diff < 0 ? nd->a : nd->b, far = diff < 0 ? nd->b : nd->a;
		float fb = bound + diff * diff;
		if (fb < worst)
			knn_heap_push(h, fb, tree, far);
		nd = &t->nodes[near];
	}
	return nd;
}
