/* maxrss - run a command and print, on stderr, its peak resident set size
 * in KiB as "maxrss KIB" and the CPU time it used as "cpu USER SYS"
 * (seconds, its own rusage: a stage of a pipeline counts only itself);
 * exits with the command's status.  Used by the tests that check bounded
 * memory (getrusage, not time) and by the benches. */
#include <stdio.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

static double
seconds(struct timeval t)
{
	return (double)t.tv_sec + 1e-6 * (double)t.tv_usec;
}

int
main(int argc, char **argv)
{
	if (argc < 2) {
		fprintf(stderr, "usage: maxrss command [arg ...]\n");
		return 2;
	}
	pid_t pid = fork();
	if (pid < 0) {
		perror("maxrss: fork");
		return 1;
	}
	if (pid == 0) {
		execvp(argv[1], argv + 1);
		perror(argv[1]);
		_exit(127);
	}
	int status;
	struct rusage ru;
	if (wait4(pid, &status, 0, &ru) < 0) {
		perror("maxrss: wait4");
		return 1;
	}
	fprintf(stderr, "maxrss %ld\n", ru.ru_maxrss);
	fprintf(stderr, "cpu %.3f %.3f\n", seconds(ru.ru_utime), seconds(ru.ru_stime));
	return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}
