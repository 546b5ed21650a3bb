/*
 * mb-core.h - the public header of lib/core.
 *
 * Layer core (lib/core), the lowest of libmb: what every tool and every other
 * layer needs and nothing of mb's own — the program name and the one error
 * function (mb_die: "prog: message", exit 1; usage errors exit 2), files that
 * appear whole or not at all, allocation that never returns NULL, checked
 * number parsing (never atoi), deterministic random numbers, list files,
 * blocks of work on threads whose results do not depend on the thread count,
 * and the progress line (core/mb-progress.h).  It depends on nothing else of
 * mb.  Its functions die on failure, naming what failed, unless they say
 * they return an error.
 */
#ifndef MB_CORE_H
#define MB_CORE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* the one pi of mb */
#define MB_PI 3.14159265358979323846

/* err.c.  mb_init records the program name (basename of argv[0]) and the
 * quoted command line that every tool appends to its output header.  It also
 * answers -h and --help (the usage, the options one a line and the tool's
 * man page, on stdout, exit 0) and --version when they are argv[1]; no tool
 * uses -h for anything else. */
void mb_init(int argc, char **argv, const char *usage);
/* The options --help lists: pairs of a mode ("" for the tool itself, "photos"
 * for "mb-synth photos") and its lines, NULL-ended.  The GNUmakefile makes
 * them from the OPTIONS (or the mode's) section of the tool's man page
 * (man/options.awk) into obj/help/mb-NAME.o and links that into the tool;
 * a program without one, as a test driver, gets libmb's empty list
 * (help-none.c), so a tool has nothing to do but call mb_init. */
extern const char *const mb_help_options[];
const char *mb_progname(void);
const char *mb_cmdline(void);
/* "prog: message"; a format ending in ':' appends strerror(errno).  Exit 1. */
_Noreturn void mb_die(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* "prog: warning: message" */
void mb_warn(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* "usage: ..." (the string given to mb_init) on stderr, exit 2. */
_Noreturn void mb_usage(void);
/* a usage error with a reason: "prog: reason" then the usage line, exit 2. */
_Noreturn void mb_usage_error(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* The operands getopt left (argv + optind), *n of them (n may be NULL):
 * fewer than min or more than max (max < 0: no limit) is the usage error why,
 * or the usage line alone when why is NULL.  One check for every tool, so
 * that each says the same thing the same way. */
char **mb_operands(int argc, char **argv, int min, int max, const char *why, int *n);
/* no operand left after the options, else "unexpected argument 'arg'" */
void mb_no_operands(int argc, char **argv);
/* one operand at most, dflt when there is none (mb_operands' why) */
const char *mb_operand(int argc, char **argv, const char *dflt, const char *why);
/* flush and close stdout, dying on any write error (full disk, broken pipe) */
void mb_close_stdout(void);
/* Shell-style quoting of one word, as history lines need it (malloc'd). */
char *mb_quote(const char *word);

/* signal.c: files being written under a temporary name (and a folder of
 * them), removed at exit (mb_die included) and on SIGINT, SIGTERM, SIGHUP and
 * SIGPIPE, which then kill the tool as they would have, unless released
 * first: nothing half-written remains.  The first registration installs
 * the handler, where the signal's action is the default. */
void mb_tmpfile_register(const char *path);
void mb_tmpfile_release(const char *path);
/* atomic.c: "path.tmp.PID" (malloc'd), registered for removal; the
 * path.tmp.PID of a process that no longer exists (SIGKILL, a crash) is
 * removed first, a folder with the files in it. */
char *mb_tmpfile_name(const char *path);
/* every registered file removed now (async-signal-safe) and released */
void mb_tmpfile_remove_all(void);
/* Those signals held back (1) until let through again (0), on the calling
 * thread: for a commit of several renames (mb-export's folder moved aside
 * and replaced) that a signal must not cut in the middle. */
void mb_signals_hold(int hold);
/* atomic.c: the temporary file tmp renamed to path and released (tmp freed);
 * dies naming path when it cannot be. */
void mb_tmpfile_commit(char *tmp, const char *path);
/* A text file written whole or not at all: mb_atomic_open opens path's
 * temporary file (*tmp, malloc'd) for writing; mb_atomic_commit checks every
 * write, closes and renames it into place, dying naming path on failure. */
FILE *mb_atomic_open(const char *path, char **tmp);
void mb_atomic_commit(FILE *fp, char *tmp, const char *path);

/* mem.c: allocation that dies on failure, on size overflow, or over the
 * ceiling MB_MEM_LIMIT (mb(7), ENVIRONMENT: bytes, or K, M, G, T; 0 none;
 * default three quarters of physical memory).  Messages name the current
 * file when one is set. */
/* Sets the calling thread's current file (NULL: none) and returns the one
 * before, to be restored when the caller is done with path. */
const char *mb_mem_file(const char *path);
/* The ceiling in bytes (0: none); dies on a bad MB_MEM_LIMIT. */
size_t mb_mem_limit(void);
/* Dies "file: N bytes needed, over the memory limit ..." when n exceeds it:
 * for readers that know what an image will need before they allocate. */
void mb_mem_admit(size_t n);
void *mb_malloc(size_t n);
void *mb_calloc(size_t count, size_t size);
void *mb_mallocarray(size_t count, size_t size);
void *mb_realloc(void *p, size_t n);
void *mb_reallocarray(void *p, size_t count, size_t size);
/* count x size bytes for a large table, huge-page aligned where that helps;
 * freed with free(). */
void *mb_bigarray(size_t count, size_t size);
char *mb_strdup(const char *s);
/* free() of each of the n pointers that follow: a struct's arrays released
 * in one call, so that a new array is one more argument, not one more line */
void mb_free_all(int n, ...);
/* path.c: "dir/name" (malloc'd) */
char *mb_path_join(const char *dir, const char *name);
/* a folder that may be there already; dies "dir: reason" if it cannot be */
void mb_path_mkdir(const char *dir);
/* fopen(path, mode), or death "name: reason" (name NULL: path; a temporary
 * file is named by the final one) */
FILE *mb_fopen(const char *path, const char *mode, const char *name);
/* x*y with overflow detection: returns 0 and sets *out, or -1 on overflow */
int mb_mul_overflow(size_t x, size_t y, size_t *out);

/* num.c: checked parsing.  The mb_str_* forms return 0 on success and -1 when
 * s is not a whole number in [min, max]; the mb_opt_* forms are for option
 * arguments and exit 2 with "prog: -k: 'x' is not an integer in [1, 100]". */
int mb_str_int(const char *s, long long min, long long max, long long *out);
int mb_str_real(const char *s, double min, double max, double *out);
long long mb_opt_int(const char *s, long long min, long long max, const char *what);
double mb_opt_real(const char *s, double min, double max, const char *what);
/* exactly n comma-separated finite reals ("0.1, 0.2"), blanks allowed
 * before and after each; 0 or -1 (for values in text files) */
int mb_str_reals(const char *s, double *out, int n);
/* a comma-separated list of reals ("0.1,0.2"), at most max_n; returns n */
int mb_opt_reals(const char *s, double *out, int max_n, double min, double max, const char *what);

/* parallel.c: runs run(ctx, block, scratch) for blocks 0..nblocks-1 on up to
 * `threads` threads (MB_MAX_THREADS and nblocks at most), blocks handed out in
 * increasing order; each thread makes its scratch with
 * scratch_new(ctx) and frees it with scratch_free (either may be NULL).  A
 * block must write only its own part of the output, so that the result does
 * not depend on the thread count. */
struct mb_blocks {
	int nblocks;
	void (*run)(void *ctx, int block, void *scratch);
	void *(*scratch_new)(void *ctx);
	void (*scratch_free)(void *scratch);
	void *ctx;
};
void mb_run_blocks(const struct mb_blocks *b, int threads);
/* The -j of every tool: threads from 1 to MB_MAX_THREADS; more than the work
 * can use is never an error (each tool uses what it can). */
#define MB_MAX_THREADS 256
int mb_opt_threads(const char *s);

/*
 * isa.c: kernels compiled for the vector widths of x86-64, the widest the
 * processor has taken at run time by its features (never by its model: a
 * clone "arch=haswell" is taken by Intel processors of that family only,
 * never by an AMD one with the same instructions).  MB_CLONES keeps every
 * operation as written, so each clone gives the same floats (ISO C: no
 * contraction); MB_CLONES_FMA lets the compiler fuse multiply-adds, whose
 * last bits could depend on the processor: the AVX-512 clone is x86-64-v4
 * (AVX-512 with its 8-lane forms and FMA), not plain "avx512f", whose
 * 8-lane operations cannot fuse, so that a kernel written in 8 lanes fuses
 * in both clones alike.  `make ISA=avx2` (MB_ISA_AVX2) leaves the AVX-512
 * clones out, so that a machine with AVX-512 runs what an AVX2-only host
 * runs.  Other compilers and processors: one version.
 */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#ifdef MB_ISA_AVX2
#define MB_CLONE_LIST "arch=x86-64-v3", "default"
#else
#define MB_CLONE_LIST "arch=x86-64-v4", "arch=x86-64-v3", "default"
#endif
#define MB_CLONES __attribute__((target_clones(MB_CLONE_LIST)))
#define MB_CLONES_FMA __attribute__((target_clones(MB_CLONE_LIST), optimize("fp-contract=fast")))
#else
#define MB_CLONES
#define MB_CLONES_FMA
#endif
/* the clone MB_CLONES kernels run here: "x86-64-v4" (AVX-512), "x86-64-v3"
 * (AVX2 and FMA) or "default" */
const char *mb_isa(void);
/* 1 when that is "x86-64-v4": 32 vector registers of 16 floats.  A kernel
 * whose tile of sums fits those registers but not AVX2's 16 of 8 floats
 * (which then spill to memory at every step) has a narrower twin for the
 * others, with the same sums lane by lane (so the same floats). */
int mb_isa_wide(void);

/* arena.c: a thread's scratch for mb_run_blocks in one allocation, so that
 * scratch_free can be free().  bytes is the sum of mb_arena_size(count, size)
 * over the pieces; mb_arena_take then gives them in turn, zeroed and each
 * MB_ARENA_ALIGN-aligned (dies when more is taken than was added up).  The
 * first piece taken is the pointer to free. */
#define MB_ARENA_ALIGN 64
struct mb_arena {
	unsigned char *next, *end;
};
size_t mb_arena_size(size_t count, size_t size);
struct mb_arena mb_arena_new(size_t bytes);
void *mb_arena_take(struct mb_arena *a, size_t count, size_t size);

/* list.c: a text file of lines ("-": stdin).  mb_lines_next gives the next
 * line with the blanks at both ends cut, skipping blank lines and lines
 * starting with '#' (but not line 1 when magic is set: it is the file's
 * magic, for the caller to check); NULL at the end.  Dies "path:" when the
 * file cannot be opened, "path: line N: too long", "path: read error:".
 * lineno is the returned line's number, for the caller's messages. */
struct mb_lines {
	FILE *fp;
	const char *path;
	int lineno, magic;
	char line[4096];
};
void mb_lines_open(struct mb_lines *r, const char *path, int magic);
char *mb_lines_next(struct mb_lines *r);
void mb_lines_close(struct mb_lines *r);

/* overlap.c: a stream in blocks, computed beside its reading and writing.
 * read(ctx, slot) reads the next block into slot 0 or 1 and returns its size
 * (0: the end; read is not called again); compute(ctx, slot) then runs on
 * another thread (it may run blocks of its own with mb_run_blocks) while the
 * caller's thread writes the block computed before, write(ctx, other slot),
 * and reads the next into that slot.  read and write are always called on
 * the caller's thread in the order read 0, read 1, write 0, read 2, write 1,
 * ..., so messages and output do not depend on the timing. */
struct mb_overlap {
	size_t (*read)(void *ctx, int slot);
	void (*compute)(void *ctx, int slot);
	void (*write)(void *ctx, int slot);
	void *ctx;
};
void mb_overlap_run(const struct mb_overlap *o);

/* list.c: the lines of a list file ("-": stdin), blank lines and lines
 * starting with '#' skipped, surrounding blanks trimmed; dies naming the file
 * when it cannot be read or lists nothing ("path: no photos listed" with
 * what = "photos").  A malloc'd array of *n malloc'd strings. */
char **mb_read_list(const char *path, int *n, const char *what);

/* rng.c: deterministic random numbers (xoshiro256**, seeded by splitmix64). */
struct mb_rng {
	uint64_t s[4];
};
void mb_rng_seed(struct mb_rng *r, uint64_t seed);
uint64_t mb_rng_u64(struct mb_rng *r);
double mb_rng_uniform(struct mb_rng *r); /* [0, 1) */
double mb_rng_normal(struct mb_rng *r);  /* N(0, 1) */
/* count N(0, 1) draws in order, in a malloc'd array of at least one element
 * (so that count 0 still gives a pointer to free); dies when out of memory */
double *mb_rng_normals(struct mb_rng *r, size_t count);
uint64_t mb_rng_below(struct mb_rng *r, uint64_t n); /* [0, n), unbiased */

#endif
