/*
 * replay.c - the plain driver of a fuzz target (tests/fuzz-replay.test):
 *   NAME-replay file...
 * runs each file through LLVMFuzzerTestOneInput in a child process of its
 * own, so that one input's crash names that input and the others still run.
 * Prints "FAIL file: how" for each input that did not return normally, and
 * exits 1 if any did.  Built with the library as `make` builds it, and under
 * SAN=1 with its sanitizers, whose reports end the child with a failure.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int
run_one(const char *path)
{
	FILE *fp = fopen(path, "rb");
	if (!fp) {
		perror(path);
		return 1;
	}
	size_t cap = 1 << 16, n = 0, got;
	uint8_t *data = malloc(cap);
	while (data && (got = fread(data + n, 1, cap - n, fp)) > 0)
		if ((n += got) == cap)
			data = realloc(data, cap *= 2);
	if (!data || ferror(fp)) {
		perror(path);
		return 1;
	}
	fclose(fp);
	LLVMFuzzerTestOneInput(data, n);
	free(data);
	return 0;
}

int
main(int argc, char **argv)
{
	int failed = 0;
	for (int i = 1; i < argc; i++) {
		fflush(stdout);
		pid_t pid = fork();
		if (pid < 0) {
			perror("fork");
			return 2;
		}
		if (pid == 0)
			_exit(run_one(argv[i]));
		int status;
		if (waitpid(pid, &status, 0) < 0) {
			perror("waitpid");
			return 2;
		}
		if (WIFEXITED(status) && WEXITSTATUS(status) == 0)
			continue;
		failed = 1;
		if (WIFSIGNALED(status))
			printf("FAIL %s: signal %d\n", argv[i], WTERMSIG(status));
		else
			printf("FAIL %s: exit %d\n", argv[i], WEXITSTATUS(status));
	}
	return failed;
}
