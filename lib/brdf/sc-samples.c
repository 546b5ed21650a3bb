/*
 * sc-samples.c - the supersample directions of Shirley-Chiu cells, kept once
 * they are made.  Tabulating an NDF (ndf.c) averages the lobe over s x s
 * midpoints of the cells where it varies fast; every table of the same
 * resolution asks for the same cells' midpoints, and each costs a sine and
 * a cosine.  A truth texel is one table, and mb-render and mb-eval tabulate
 * thousands: kept, each cell's midpoints are made once per process.  The
 * same holds for the cell centres of the wedge rows (mb_sc_wedge_row),
 * which every tabulation and every shadowing table walks.
 */
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>

#include "core/mb-core.h"
#include "brdf/mb-brdf.h"

/* what is kept: tables up to SC_RES_MAX a side, rates up to SC_S_MAX, and
 * SC_BYTES_MAX of directions in all (past it, the caller makes its own) */
#define SC_RES_MAX 512
#define SC_S_MAX 8
#define SC_SLOTS 4
#define SC_BYTES_MAX ((size_t)256 << 20)

struct table {
	int n, s;
	_Atomic(double *) *cell; /* n^2: NULL until made */
};

static struct table kept[SC_SLOTS * (SC_S_MAX + 1)];
static int nkept;
static size_t bytes;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

/* the table for (n, s), made under the lock; NULL when there is no room */
static struct table *
table_of(int n, int s)
{
	struct table *t = NULL;
	for (int k = 0; k < nkept; k++)
		if (kept[k].n == n && kept[k].s == s)
			t = &kept[k];
	if (!t && nkept < (int)(sizeof kept / sizeof kept[0]) &&
		bytes + (size_t)n * n * sizeof(double *) <= SC_BYTES_MAX) {
		t = &kept[nkept++];
		t->n = n;
		t->s = s;
		t->cell = mb_calloc((size_t)n * n, sizeof *t->cell);
		bytes += (size_t)n * n * sizeof *t->cell;
	}
	return t;
}

const double *
mb_sc_cell_samples(int n, int s, int i, int j)
{
	static _Atomic(struct table *) last; /* the table asked for last */
	struct table *t = atomic_load_explicit(&last, memory_order_acquire);
	double *d;

	if (n > SC_RES_MAX || s < 1 || s > SC_S_MAX)
		return NULL;
	if (!t || t->n != n || t->s != s) {
		pthread_mutex_lock(&lock);
		t = table_of(n, s);
		pthread_mutex_unlock(&lock);
		if (!t)
			return NULL;
		atomic_store_explicit(&last, t, memory_order_release);
	}
	d = atomic_load_explicit(&t->cell[(size_t)j * n + i], memory_order_acquire);
	if (d)
		return d;
	pthread_mutex_lock(&lock);
	d = atomic_load_explicit(&t->cell[(size_t)j * n + i], memory_order_relaxed);
	if (!d && bytes + (size_t)3 * s * s * sizeof *d <= SC_BYTES_MAX) {
		d = mb_mallocarray((size_t)3 * s * s, sizeof *d);
		for (int sj = 0; sj < s; sj++)
			for (int si = 0; si < s; si++)
				mb_sc_to_dir((i + (si + 0.5) / s) / n, (j + (sj + 0.5) / s) / n,
					d + 3 * ((size_t)sj * s + si));
		bytes += (size_t)3 * s * s * sizeof *d;
		atomic_store_explicit(&t->cell[(size_t)j * n + i], d, memory_order_release);
	}
	pthread_mutex_unlock(&lock);
	return d;
}

/* the wedge rows of up to ROWS_SLOTS resolutions */
#define ROWS_SLOTS 4

static const double *
mb_sc_wedge_table(int n)
{
	static struct {
		int n;
		_Atomic(double *) d;
	} rows[ROWS_SLOTS];
	static _Atomic int nrows;
	int k, have = atomic_load_explicit(&nrows, memory_order_acquire);
	double *d = NULL;

	if (n < 1 || n > SC_RES_MAX)
		return NULL;
	for (k = 0; k < have; k++)
		if (rows[k].n == n)
			return atomic_load_explicit(&rows[k].d, memory_order_acquire);
	pthread_mutex_lock(&lock);
	have = atomic_load_explicit(&nrows, memory_order_relaxed);
	for (k = 0; k < have; k++)
		if (rows[k].n == n)
			d = atomic_load_explicit(&rows[k].d, memory_order_relaxed);
	if (k == have && have < ROWS_SLOTS &&
		bytes + (size_t)3 * n * n * sizeof *d <= SC_BYTES_MAX) {
		int i0, i1;
		d = mb_mallocarray((size_t)3 * n * n, sizeof *d);
		for (int j = 0; j < n; j++)
			mb_sc_wedge_row(n, j, &i0, &i1, d + (size_t)3 * n * j);
		bytes += (size_t)3 * n * n * sizeof *d;
		rows[have].n = n;
		atomic_store_explicit(&rows[have].d, d, memory_order_release);
		atomic_store_explicit(&nrows, have + 1, memory_order_release);
	}
	pthread_mutex_unlock(&lock);
	return d;
}

const double *
mb_sc_wedge_row_kept(int n, int j, int *i0, int *i1, double *row)
{
	const double *t = mb_sc_wedge_table(n);
	int lo = j < n - 1 - j ? j : n - 1 - j;

	if (!t) {
		mb_sc_wedge_row(n, j, i0, i1, row);
		return row;
	}
	*i0 = lo;
	*i1 = n - lo;
	return t + (size_t)3 * n * j;
}
