/* progress.c - the progress line of mb-progress.h.  One atomic counter is
 * shared by the threads; whichever thread passes the next redraw time first
 * claims it by compare-and-swap and draws, so the others never wait. */
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "core/mb-progress.h"
#include "core/mb-core.h"

#define REDRAW_NS 250000000LL /* at most four lines a second */
#define DELAY_NS 1000000000LL /* nothing for runs shorter than a second */

struct mb_progress {
	const char *what;
	int64_t total;
	int64_t start_ns;
	atomic_llong done;
	atomic_llong next_ns; /* earliest time of the next redraw */
	atomic_int drawn;     /* a line is on the terminal */
};

static int64_t
now_ns(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* make passes its one-letter flags as the first word of MAKEFLAGS ("s",
 * "ks", or "-s" when a user sets it by hand); a first word starting with a
 * blank or "--" holds none. */
static int
make_silent(void)
{
	const char *f = getenv("MAKEFLAGS");
	if (!f || !*f || *f == ' ')
		return 0;
	if (f[0] == '-') {
		if (f[1] == '-')
			return 0;
		f++;
	}
	for (; *f && *f != ' '; f++)
		if (*f == 's')
			return 1;
	return 0;
}

int
mb_progress_wanted(void)
{
	const char *force = getenv("MB_PROGRESS");
	if (force && *force)
		return strcmp(force, "0") != 0;
	return isatty(2) && !make_silent();
}

struct mb_progress *
mb_progress_new(const char *what, int64_t total)
{
	if (!mb_progress_wanted())
		return NULL;
	struct mb_progress *p = mb_calloc(1, sizeof *p);
	p->what = what;
	p->total = total > 0 ? total : 0;
	p->start_ns = now_ns();
	atomic_init(&p->done, 0);
	/* forced on (MB_PROGRESS=1, as in the tests): from the first step */
	const char *force = getenv("MB_PROGRESS");
	atomic_init(&p->next_ns, p->start_ns + (force && *force ? 0 : DELAY_NS));
	atomic_init(&p->drawn, 0);
	return p;
}

/* 8100 -> "8.1k", 2500000 -> "2.5M" */
static void
human(char *buf, size_t n, double v)
{
	if (v >= 1e6)
		snprintf(buf, n, "%.1fM", v / 1e6);
	else if (v >= 1e4)
		snprintf(buf, n, "%.0fk", v / 1e3);
	else if (v >= 1e3)
		snprintf(buf, n, "%.1fk", v / 1e3);
	else
		snprintf(buf, n, "%.0f", v);
}

static void
draw(struct mb_progress *p, int64_t done, int64_t t)
{
	double secs = (double)(t - p->start_ns) * 1e-9;
	double rate = secs > 0 ? (double)done / secs : 0;
	char r[32], line[160];
	human(r, sizeof r, rate);
	if (p->total > 0) {
		char left[32] = "?";
		if (rate > 0) {
			double s = (double)(p->total - done) / rate;
			if (s < 0)
				s = 0;
			if (s < 120)
				snprintf(left, sizeof left, "%.0f s", s);
			else if (s < 7200)
				snprintf(left, sizeof left, "%.0f min", s / 60);
			else
				snprintf(left, sizeof left, "%.1f h", s / 3600);
		}
		snprintf(line, sizeof line, "%s: %lld/%lld %s, %s/s, %s left", mb_progname(),
			(long long)done, (long long)p->total, p->what, r, left);
	} else {
		snprintf(line, sizeof line, "%s: %lld %s, %s/s", mb_progname(), (long long)done,
			p->what, r);
	}
	/* one write, so that the line is not torn by another thread's output */
	char out[200];
	int len = snprintf(out, sizeof out, "\r%s\033[K", line);
	if (len > 0 && write(2, out, (size_t)len) < 0)
		return;
	atomic_store(&p->drawn, 1);
}

void
mb_progress_step(struct mb_progress *p, int64_t n)
{
	if (!p)
		return;
	int64_t done = atomic_fetch_add(&p->done, n) + n;
	long long next = atomic_load_explicit(&p->next_ns, memory_order_relaxed);
	int64_t t = now_ns();
	if (t < next)
		return;
	if (!atomic_compare_exchange_strong(&p->next_ns, &next, t + REDRAW_NS))
		return; /* another thread draws this time */
	draw(p, done, t);
}

void
mb_progress_end(struct mb_progress *p)
{
	if (!p)
		return;
	if (atomic_load(&p->drawn)) {
		static const char erase[] = "\r\033[K";
		if (write(2, erase, sizeof erase - 1) < 0) {
			/* nothing to do: the terminal is gone */
		}
	}
	free(p);
}
