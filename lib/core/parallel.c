/* parallel.c - blocks of work on threads, results independent of the thread
 * count: each block writes only its own part of the output, so the order in
 * which the threads take blocks does not matter. */
#include <pthread.h>

#include "core/mb-core.h"

struct pool {
	const struct mb_blocks *b;
	int next;
	pthread_mutex_t lock;
};

static void *
worker(void *arg)
{
	struct pool *p = arg;
	const struct mb_blocks *b = p->b;
	void *scratch = b->scratch_new ? b->scratch_new(b->ctx) : NULL;
	for (;;) {
		pthread_mutex_lock(&p->lock);
		int k = p->next++;
		pthread_mutex_unlock(&p->lock);
		if (k >= b->nblocks)
			break;
		b->run(b->ctx, k, scratch);
	}
	if (b->scratch_free)
		b->scratch_free(scratch);
	return NULL;
}

void
mb_run_blocks(const struct mb_blocks *b, int threads)
{
	pthread_t tid[MB_MAX_THREADS];
	struct pool p = { b, 0, PTHREAD_MUTEX_INITIALIZER };
	int n = threads < MB_MAX_THREADS ? threads : MB_MAX_THREADS;
	if (n > b->nblocks) /* a thread without a block would only make scratch */
		n = b->nblocks;
	if (n <= 1) {
		worker(&p);
		return;
	}
	for (int t = 0; t < n; t++)
		if (pthread_create(&tid[t], NULL, worker, &p) != 0)
			mb_die("cannot start a thread");
	for (int t = 0; t < n; t++)
		pthread_join(tid[t], NULL);
	pthread_mutex_destroy(&p.lock);
}

int
mb_opt_threads(const char *s)
{
	return (int)mb_opt_int(s, 1, MB_MAX_THREADS, "-j");
}
