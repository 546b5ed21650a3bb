/*
 * truth-lib.c - the measured tables a truth stream names (mb-truth.h,
 * formats/mbtruth.5, MEASURED_k): loaded once per stream, shared by every
 * texel and thread, with their BRDF vectors computed once per grid (a sharp
 * table's vector costs up to 64^2 sub-samples a light cell: per table, not
 * per texel).
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"
#include "brdf/mb-measured.h"
#include "brdf/mb-truth.h"
#include "brdf/brdf-internal.h"

#define VEC_GRIDS 4 /* grids a table keeps vectors for */

struct table_vec {
	int no, ni;
	float *v;
};

struct mb_truth_lib {
	int n;
	char **path;
	struct mb_measured *table;
	pthread_mutex_t lock;
	struct table_vec (*vec)[VEC_GRIDS];
};

static struct mb_truth_lib *
lib_alloc(int n)
{
	struct mb_truth_lib *lib = mb_calloc(1, sizeof *lib);
	lib->n = n;
	lib->path = mb_calloc(n ? n : 1, sizeof *lib->path);
	lib->table = mb_calloc(n ? n : 1, sizeof *lib->table);
	lib->vec = mb_calloc(n ? n : 1, sizeof *lib->vec);
	pthread_mutex_init(&lib->lock, NULL);
	return lib;
}

/* a relative path from the directory of src (src "-": as it is) */
static char *
resolve(const char *src, const char *path)
{
	const char *slash = strrchr(src, '/');
	if (path[0] == '/' || strcmp(src, "-") == 0 || !slash)
		return mb_strdup(path);
	size_t d = (size_t)(slash - src), n = d + 1 + strlen(path) + 1;
	char *p = mb_malloc(n);
	snprintf(p, n, "%.*s/%s", (int)d, src, path);
	return p;
}

struct mb_truth_lib *
mb_truth_lib_open(const struct mbs_header *h, const char *src)
{
	int n = 0;
	char key[32];
	while (n < MB_TRUTH_MEASURED_MAX) {
		snprintf(key, sizeof key, "MEASURED_%d", n);
		if (!mbs_get(h, key))
			break;
		n++;
	}
	struct mb_truth_lib *lib = lib_alloc(n);
	for (int k = 0; k < n; k++) {
		snprintf(key, sizeof key, "MEASURED_%d", k);
		const char *why;
		lib->path[k] = resolve(src, mbs_get(h, key));
		if ((why = mb_measured_load(&lib->table[k], lib->path[k])))
			mb_die("%s: %s: %s: %s", src, key, lib->path[k], why);
	}
	return lib;
}

struct mb_truth_lib *
mb_truth_lib_new(int n, const char *const *paths)
{
	if (n < 0 || n > MB_TRUTH_MEASURED_MAX)
		mb_die("%d measured tables: at most %d", n, MB_TRUTH_MEASURED_MAX);
	struct mb_truth_lib *lib = lib_alloc(n);
	for (int k = 0; k < n; k++) {
		const char *why;
		lib->path[k] = mb_strdup(paths[k]);
		if ((why = mb_measured_load(&lib->table[k], lib->path[k])))
			mb_die("%s: %s", lib->path[k], why);
	}
	return lib;
}

const char *
mb_truth_lib_path(const struct mb_truth_lib *lib, int k)
{
	return lib && k >= 0 && k < lib->n ? lib->path[k] : NULL;
}

int
mb_truth_lib_count(const struct mb_truth_lib *lib)
{
	return lib ? lib->n : 0;
}

const struct mb_measured *
mb_truth_lib_table(const struct mb_truth_lib *lib, int k)
{
	return lib && k >= 0 && k < lib->n ? &lib->table[k] : NULL;
}

const float *
mb_truth_lib_vec(struct mb_truth_lib *lib, int k, const struct mb_brdfvec *v)
{
	const float *out = NULL;
	pthread_mutex_lock(&lib->lock);
	for (int g = 0; g < VEC_GRIDS && !out; g++) {
		struct table_vec *tv = &lib->vec[k][g];
		if (!tv->v) {
			/* computed under the lock: threads asking for the same
			 * table wait for it rather than each paying for it */
			tv->no = v->no;
			tv->ni = v->ni;
			tv->v = mb_mallocarray(v->size, sizeof(float));
			mb_measured_vec(v, &lib->table[k], NULL, 0, tv->v);
		}
		if (tv->no == v->no && tv->ni == v->ni)
			out = tv->v;
	}
	pthread_mutex_unlock(&lib->lock);
	return out; /* NULL: more grids than kept; the caller computes it */
}

void
mb_truth_lib_free(struct mb_truth_lib *lib)
{
	if (!lib)
		return;
	for (int k = 0; k < lib->n; k++) {
		free(lib->path[k]);
		mb_measured_free(&lib->table[k]);
		for (int g = 0; g < VEC_GRIDS; g++)
			free(lib->vec[k][g].v);
	}
	pthread_mutex_destroy(&lib->lock);
	mb_free_all(3, lib->path, lib->table, lib->vec);
	free(lib);
}
