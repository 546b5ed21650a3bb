/*
 * fuzz.h - what the harnesses of tests/fuzz/ share (fuzz.c).  A harness is
 * LLVMFuzzerTestOneInput: it writes the input where the reader expects a
 * file and calls the library as the tools do.  The library dies on bad
 * input (mb_die); linked with the wrappers of fuzz.c (-Wl,--wrap=...) a
 * death inside fuzz_try checks its message, releases what the reader held
 * and returns to the harness, so that one process runs input after input.
 */
#ifndef MB_FUZZ_H
#define MB_FUZZ_H

#include <stddef.h>
#include <stdint.h>

/* The input in a file of its own under /dev/shm (else TMPDIR, /tmp), named
 * mb-fuzz-PID-stem.ext; the same path on every call in a process. */
const char *fuzz_file(const uint8_t *data, size_t size, const char *stem_ext);

/* Runs fn(arg); returns 0 when it returned, 1 when it died.  A death's
 * message must name `name` (the file or device the harness gave the
 * library), be one line and not be an internal error: otherwise abort(),
 * which the fuzzers report as a crash. */
int fuzz_try(void (*fn)(void *), void *arg, const char *name);

/* The input in the file fuzz_file names by stem_ext, given to load(path)
 * under fuzz_try: the whole of a harness of one file reader. */
void
fuzz_load(const uint8_t *data, size_t size, const char *stem_ext, void (*load)(const char *path));

/* Defines LLVMFuzzerTestOneInput as fuzz_load of stem_ext and load. */
#define FUZZ_FILE_TARGET(stem_ext, load)                             \
	int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) \
	{                                                            \
		fuzz_load(data, size, stem_ext, load);               \
		return 0;                                            \
	}

/* The image targets: the input as a file named stem_ext loaded by
 * mb_image_load, the loader every tool calls, when its first bytes make
 * `format` (an MB_IMG_* of image/mb-image.h); other inputs are left to
 * the target of their own format. */
void fuzz_image(const uint8_t *data, size_t size, const char *stem_ext, int format);

#endif
