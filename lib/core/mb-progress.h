/*
 * mb-progress.h - a progress line for the long loops of a tool.
 *
 * On a terminal, and not under `make -s`, a tool that walks texels or
 * representatives rewrites one line of standard error at most four times a
 * second: "mb-proj: 12000/65536 texels, 8.1k/s, 8 s left".  The line
 * appears only once the work has run for a second, and is erased when the
 * work ends, so short runs and finished runs leave nothing behind.  In a pipe
 * or a log (standard error not a terminal) it is silent.  MB_PROGRESS=1
 * forces it on (drawing from the first step, for tests), MB_PROGRESS=0 off.
 *
 * A tool adds three lines, all safe with a NULL handle (silent progress is
 * NULL, so nothing is allocated or timed):
 *
 *	struct mb_progress *pr = mb_progress_new("texels", total);
 *	    ... mb_progress_step(pr, 1);   (in the loop, from any thread)
 *	mb_progress_end(pr);
 *
 * total <= 0 means unknown: the line then shows the count and rate only.
 */
#ifndef MB_PROGRESS_H
#define MB_PROGRESS_H

#include <stdint.h>

struct mb_progress;

/* NULL when progress is not shown. */
struct mb_progress *mb_progress_new(const char *what, int64_t total);
/* n more items done; thread-safe, cheap between redraws. */
void mb_progress_step(struct mb_progress *p, int64_t n);
/* Erases the line and frees p. */
void mb_progress_end(struct mb_progress *p);
/* Whether progress would be shown (the rules above), for tools that print
 * their own kind of progress. */
int mb_progress_wanted(void);

#endif
