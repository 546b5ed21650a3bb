/*
 * mb-tau - how well the key measurement preserves distances between
 * representatives: global and local distance preservation tau_g, tau_l
 * (paper sec. 3.5, eq. 14-17; sec. 4.2 for what to do when they are low).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "brdf/mb-vector-table.h"
#include "boot/mb-match.h"
#include "boot/mb-proj.h"

#define TAU_G_GOOD 0.9  /* sec. 4.2: "convincing results ... tau_g > 0.9 */
#define TAU_L_GOOD 0.85 /* ... and tau_l > 0.85" */

static const char usage[] = "mb-tau [-k k] [-b no,ni] [-j threads] match.mbs reps.mbs";

struct options {
	long k;      /* -k: neighbours defining the local radius */
	int no, ni;  /* -b */
	int threads; /* -j */
	const char *match, *reps;
};

/* what eval_item needs: the BRDF vector grid, the view o*, the light cells */
struct slice_ctx {
	struct mb_brdfvec bv;
	double view[3];
	size_t ncells;
	double *dirs;
	double footprint;
};

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const struct options defaults = {
		.k = 10, .no = MB_BRDFVEC_NO, .ni = MB_BRDFVEC_NI, .threads = 2
	};
	int c;

	*o = defaults;
	while ((c = getopt(argc, argv, "k:b:j:")) != -1)
		switch (c) {
		case 'k': o->k = (long)mb_opt_int(optarg, 1, 1L << 30, "-k"); break;
		case 'b': mb_bvtable_parse_res(optarg, &o->no, &o->ni); break;
		case 'j': o->threads = mb_opt_threads(optarg); break;
		default: mb_usage();
		}
	char **files = mb_operands(argc, argv, 2, 2, "need match.mbs and reps.mbs", NULL);
	o->match = files[0];
	o->reps = files[1];
}

/* An item's BRDF vector followed by its RGB slice at o* over the light
 * cells, evaluated as mb-proj does for eq. 10 (cell centres, footprint of
 * one cell): one pass, so each representative is loaded once. */
static void
eval_item(const void *ctx, const struct mb_brdf *b, const double *R, float *out)
{
	const struct slice_ctx *s = ctx;
	mb_brdfvec_fill(&s->bv, b, R, out);
	mb_brdf_eval_lights(b, R, s->view, s->ncells, s->dirs, s->footprint, out + s->bv.size);
}

/* A key of the match header, or failing that of a table nested in it (the
 * lights behind svd.mbs record DISK_RADIUS); NULL when absent. */
static const char *
header_value(const struct mbs_header *h, const char *key)
{
	const char *v = mbs_get(h, key);
	size_t kl = strlen(key);

	if (v)
		return v;
	for (size_t i = 0; i < h->nlines; i++) {
		/* nested lines are "\tname: LINE", possibly nested again */
		const char *p = h->lines[i], *q;
		if (*p != '\t')
			continue;
		while (*p == '\t' && (q = strstr(p, ": ")))
			p = q + 2;
		if (strncmp(p, key, kl) == 0 && p[kl] == '=')
			return p + kl + 1;
	}
	return NULL;
}

/* n x n Euclidean distances between rows of a (n x dim floats) */
static double *
row_distances(const float *a, size_t n, size_t dim)
{
	double *d = mb_mallocarray(n * n, sizeof(double));

	for (size_t i = 0; i < n; i++) {
		d[i * n + i] = 0;
		for (size_t j = i + 1; j < n; j++)
			d[i * n + j] = d[j * n + i] = sqrt(
				mb_brdfvec_dist2(a + i * dim, a + j * dim, dim));
	}
	return d;
}

static int
cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

/*
 * r-bar of eq. 16: the mean over items of the distance to their k-th nearest
 * other item, where "other" means at a non-zero distance.  A set with
 * duplicates (a representative captured twice, enlarged variants that
 * coincide) would otherwise make r-bar 0 or nearly so: every neighbourhood
 * would hold only copies of its centre, eq. 14 would be 0/0 everywhere and
 * tau_l NaN.  Duplicates carry no distance information, so they are skipped
 * as neighbours (an item with no distinct other is left out of the mean);
 * *dups counts the items that have at least one exact copy.
 */
static double
distinct_knn_radius(const struct mb_bvtable *bv, size_t k, size_t *dups)
{
	size_t n = bv->n, used = 0;
	double sum = 0, *row = mb_mallocarray(n, sizeof(double));

	*dups = 0;
	for (size_t i = 0; i < n; i++) {
		size_t m = 0, copies = 0;
		for (size_t j = 0; j < n; j++) {
			if (j == i)
				continue;
			double d2 = mb_bvtable_d2(bv, i, j);
			if (d2 > 0)
				row[m++] = d2;
			else
				copies++;
		}
		if (copies)
			++*dups;
		if (m == 0)
			continue;
		qsort(row, m, sizeof *row, cmp_double);
		sum += sqrt(row[(k < m ? k : m) - 1]);
		used++;
	}
	free(row);
	return used ? sum / used : 0;
}

/*
 * tau-bar(r) of eq. 15: the mean over items p of eq. 14 over the pairs of
 * delta(p, r), the items within r of p in BRDF-vector distance (a closed
 * ball, p itself included).  Items whose neighbourhood has no pair of
 * distinct slices (eq. 14 is 0/0) are left out; *used counts the others.
 * r = INFINITY is tau_g: every neighbourhood is the whole set.
 */
static double
tau_bar(const struct mb_bvtable *bv, const double *match_d, const double *slice_d, double r,
	size_t *used)
{
	size_t n = bv->n, *members = mb_mallocarray(n, sizeof(size_t));
	double sum = 0;

	*used = 0;
	if (isinf(r)) {
		/* one neighbourhood for all: eq. 14 over all pairs */
		double num = 0, den = 0;
		for (size_t i = 0; i < n; i++)
			for (size_t j = i + 1; j < n; j++)
				num += match_d[i * n + j], den += slice_d[i * n + j];
		free(members);
		if (!(den > 0))
			return NAN;
		*used = n;
		return num / den;
	}
	for (size_t p = 0; p < n; p++) {
		size_t m = 0;
		double num = 0, den = 0;
		for (size_t q = 0; q < n; q++)
			if (mb_bvtable_d2(bv, p, q) <= r * r)
				members[m++] = q;
		for (size_t a = 0; a < m; a++)
			for (size_t b = a + 1; b < m; b++) {
				num += match_d[members[a] * n + members[b]];
				den += slice_d[members[a] * n + members[b]];
			}
		if (den > 0) {
			sum += num / den;
			++*used;
		}
	}
	free(members);
	return *used ? sum / *used : NAN;
}

/* Sec. 4.2: more key photos when N is small, a larger light when the
 * lights are small (0.4 pi is the paper's best radius). */
static void
advise(double tau_g, double tau_l, const struct mbs_header *h)
{
	const char *ns = header_value(h, "N"), *rs = header_value(h, "DISK_RADIUS");
	long long n = -1;
	double radius = -1;
	int said = 0;

	if (!(tau_g < TAU_G_GOOD) && !(tau_l < TAU_L_GOOD))
		return;
	mb_warn("tau_g %.3g, tau_l %.3g: the keys do not preserve BRDF distances well "
		"(want tau_g > %.2g and tau_l > %.2g, sec. 4.2)",
		tau_g, tau_l, TAU_G_GOOD, TAU_L_GOOD);
	if (ns)
		mb_str_int(ns, 1, 1LL << 40, &n);
	if (rs)
		mb_str_real(rs, 0, 2 * MB_PI, &radius);
	if (n > 0 && n < 50) {
		mb_warn("take more key photos: N = %lld lighting conditions (the paper "
			"uses 50 to 200)",
			n);
		said++;
	}
	if (radius > 0 && radius < 0.2 * MB_PI) { /* 0: no disk */
		mb_warn("use a larger light: DISK_RADIUS = %.3g rad is small; about 0.4 pi "
			"(%.3g rad) preserves distance best (fig. 7b)",
			radius, 0.4 * MB_PI);
		said++;
	} else if (radius > 0.6 * MB_PI) {
		mb_warn("use a smaller light: DISK_RADIUS = %.3g rad is wide; about 0.4 pi "
			"(%.3g rad) preserves distance best (fig. 7b)",
			radius, 0.4 * MB_PI);
		said++;
	}
	if (!said)
		mb_warn("take more key photos%s, or light with a medium-sized source "
			"(about 0.4 pi, fig. 7b)",
			n > 0 ? "" : " (N is not recorded)");
}

int
main(int argc, char **argv)
{
	struct options o;
	struct mbs_table *mt, *rt;
	struct mb_bvtable bv;
	struct slice_ctx ctx;
	struct mb_match_items items;
	size_t n, dim, *rep, used_g, used_l, violations = 0, slice_size;
	float *mv, *slices;
	double *match_d, *slice_d, *frames, rbar, tau_g, tau_l, worst = 1;
	long long lr;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	mb_blas_threads(1);
	mt = mbs_load_table(o.match);
	rt = mbs_load_table(o.reps);
	n = mt->n;
	if (mt->hdr.count >= 0 && (size_t)mt->hdr.count != n)
		mb_die("%s: %zu records, header says %lld", mt->name, n, (long long)mt->hdr.count);
	if (rt->hdr.count >= 0 && (size_t)rt->hdr.count != rt->n)
		mb_die("%s: %zu records, header says %lld", rt->name, rt->n,
			(long long)rt->hdr.count);
	lr = mbs_need_int(&mt->hdr, "LIGHT_RES", 1, MB_LIGHT_RES_MAX, mt->name);
	mbs_need_reals(&mt->hdr, "VIEW", ctx.view, 3, mt->name);
	/* enlarged references (issue 8) carry a frame; plain matching vectors
	 * stand for the representatives themselves, one each, in order */
	if (mbs_find_field(&mt->hdr, "frame") < 0 && n != rt->n)
		mb_die("%s: %zu matching vectors for the %zu representatives of %s", mt->name, n,
			rt->n, rt->name);
	if (n < 2)
		mb_die("%s: %zu matching vectors; distances need at least 2", mt->name, n);
	mb_match_items(&items, mt, rt);
	dim = items.dim;
	rep = items.rep;
	mv = items.vec;
	frames = items.frames;

	/* the manifold's own metric for neighbourhoods: BRDF vectors; the
	 * denominator of eq. 14: slices at o* over the light cells, the vectors
	 * V_R acts on (eq. 10), so that tau <= 1 */
	mb_brdfvec_init(&ctx.bv, o.no, o.ni);
	ctx.ncells = (size_t)(lr * lr);
	ctx.dirs = mb_mallocarray(3 * ctx.ncells, sizeof(double));
	mb_light_cells((int)lr, ctx.dirs);
	ctx.footprint = mb_light_footprint((int)lr);
	slice_size = 3 * ctx.ncells;
	mb_bvtable_compute(&bv, rt, n, rep, frames, eval_item, &ctx, ctx.bv.size + slice_size, 0, 0,
		o.threads);
	/* split: slices out, BRDF vectors compacted in place */
	slices = mb_mallocarray(n, slice_size * sizeof(float));
	for (size_t i = 0; i < n; i++) {
		float *item = bv.vec + i * bv.size;
		memcpy(slices + i * slice_size, item + ctx.bv.size, slice_size * sizeof(float));
		memmove(bv.vec + i * ctx.bv.size, item, ctx.bv.size * sizeof(float));
	}
	bv.size = ctx.bv.size;
	mb_bvtable_distances(&bv, o.threads);
	mb_bvtable_drop_vectors(&bv);
	slice_d = row_distances(slices, n, slice_size);
	match_d = row_distances(mv, n, dim);

	/* eq. 10 with orthonormal rows of V cannot lengthen a difference: a
	 * pair that grows says the two tables do not belong together */
	for (size_t i = 0; i < n; i++)
		for (size_t j = i + 1; j < n; j++) {
			double a = match_d[i * n + j], b = slice_d[i * n + j];
			if (a > b * (1 + 1e-3) + 1e-6 * (b + 1e-30)) {
				violations++;
				if (b > 0 && a / b > worst)
					worst = a / b;
			}
		}
	if (violations)
		mb_warn("%zu pairs are farther apart as matching vectors than as slices "
			"(up to %.3g x): %s was not made from %s at its VIEW",
			violations, worst, mt->name, rt->name);

	size_t dups;
	rbar = distinct_knn_radius(&bv, (size_t)o.k, &dups);
	if (dups)
		mb_warn("%zu representatives have an exact duplicate in BRDF space; "
			"the local radius skips zero distances (mb-cull removes them)",
			dups);
	tau_g = tau_bar(&bv, match_d, slice_d, INFINITY, &used_g);
	tau_l = tau_bar(&bv, match_d, slice_d, rbar, &used_l);
	if (!used_g)
		mb_die("%s: every representative has the same slice at VIEW: tau is 0/0", rt->name);
	printf("tau_g %.6f\n", tau_g);
	printf("tau_l %.6f\n", tau_l);
	printf("rbar %.6g\n", rbar);
	printf("k %ld\n", o.k < (long)n - 1 ? o.k : (long)n - 1);
	printf("local_used %zu\n", used_l);
	printf("dim %zu\n", dim);
	mb_close_stdout();
	advise(tau_g, tau_l, &mt->hdr);
	mb_match_items_free(&items);
	free(ctx.dirs), free(slice_d), free(match_d);
	mb_bvtable_free(&bv);
	mb_brdfvec_free(&ctx.bv);
	free(slices);
	mbs_free_table(mt);
	mbs_free_table(rt);
	return 0;
}
