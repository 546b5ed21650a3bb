/*
 * signal.c - temporary outputs removed however the tool ends: at exit,
 * through mb_die, and on SIGINT, SIGTERM, SIGHUP or SIGPIPE, after which the
 * signal is raised again with its default action, so that the tool still
 * dies of it (the shell sees 130, 143, 129, 141 and no message).  SIGKILL
 * cannot be caught: what it leaves, NAME.tmp.PID, the next run writing NAME
 * removes (atomic.c), and mbs(5) says so.
 *
 * The handler may run at any point of the program, so the table it reads is
 * fixed storage (no malloc, no free) and it calls unlink and rmdir only, both
 * async-signal-safe.  A slot's path is written before the slot is marked in
 * use, and unmarked before it is reused.  A registered folder (mb-export's
 * dir.tmp.PID) goes once the files registered in it are gone: removal repeats
 * while it makes progress, so the order of registration does not matter.
 * Registration is the main thread's (no tool writes files from a worker).
 */
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/mb-core.h"

/* a tool writes a handful of files at most; mb-export's folder holds 20 */
#define MAX_TMPFILES 64
#define MAX_TMPPATH 4096

static char tmp_path[MAX_TMPFILES][MAX_TMPPATH];
static volatile sig_atomic_t tmp_used[MAX_TMPFILES];
static int tmp_hooks_done;

static const int fatal_signals[] = { SIGINT, SIGTERM, SIGHUP, SIGPIPE };

void
mb_tmpfile_remove_all(void)
{
	for (int progress = 1; progress;) {
		progress = 0;
		for (int i = 0; i < MAX_TMPFILES; i++)
			if (tmp_used[i] && (unlink(tmp_path[i]) == 0 || rmdir(tmp_path[i]) == 0)) {
				tmp_used[i] = 0;
				progress = 1;
			}
	}
	/* what could not be removed (gone already, or a folder holding files
	 * of someone else's) is no longer ours to try */
	for (int i = 0; i < MAX_TMPFILES; i++)
		tmp_used[i] = 0;
}

static void
on_fatal_signal(int sig)
{
	mb_tmpfile_remove_all();
	/* blocked while the handler runs: delivered, with the default action,
	 * as soon as it returns */
	signal(sig, SIG_DFL);
	raise(sig);
}

/* The handler goes only where the signal would have killed the tool: an
 * ignored signal (nohup, a shell's background job) stays ignored, and a tool
 * with a handler of its own (mb-grab stops after the point in progress)
 * keeps it. */
static void
install_hooks(void)
{
	struct sigaction sa, old;
	atexit(mb_tmpfile_remove_all);
	memset(&sa, 0, sizeof sa);
	sa.sa_handler = on_fatal_signal;
	sigemptyset(&sa.sa_mask);
	for (size_t k = 0; k < sizeof fatal_signals / sizeof *fatal_signals; k++)
		sigaddset(&sa.sa_mask, fatal_signals[k]);
	for (size_t k = 0; k < sizeof fatal_signals / sizeof *fatal_signals; k++)
		if (sigaction(fatal_signals[k], NULL, &old) == 0 && !(old.sa_flags & SA_SIGINFO) &&
			old.sa_handler == SIG_DFL)
			sigaction(fatal_signals[k], &sa, NULL);
}

void
mb_tmpfile_register(const char *path)
{
	if (!tmp_hooks_done) {
		install_hooks();
		tmp_hooks_done = 1;
	}
	size_t n = strlen(path);
	if (n >= MAX_TMPPATH)
		mb_die("%.64s...: file name longer than %d bytes", path, MAX_TMPPATH - 1);
	for (int i = 0; i < MAX_TMPFILES; i++)
		if (!tmp_used[i]) {
			memcpy(tmp_path[i], path, n + 1);
			atomic_signal_fence(memory_order_seq_cst);
			tmp_used[i] = 1;
			return;
		}
	mb_die("more than %d output files open", MAX_TMPFILES);
}

void
mb_tmpfile_release(const char *path)
{
	for (int i = 0; i < MAX_TMPFILES; i++)
		if (tmp_used[i] && strcmp(tmp_path[i], path) == 0)
			tmp_used[i] = 0;
}

void
mb_signals_hold(int hold)
{
	sigset_t set;
	sigemptyset(&set);
	for (size_t k = 0; k < sizeof fatal_signals / sizeof *fatal_signals; k++)
		sigaddset(&set, fatal_signals[k]);
	pthread_sigmask(hold ? SIG_BLOCK : SIG_UNBLOCK, &set, NULL);
}
