/*
 * t-ledemu - an emulated LED controller for the tests (formats/mbled.5).
 *
 *   t-ledemu -s state -p link [-n leds] [-r rise_ms] [-m mode] [-b]
 *       serves the protocol on a pseudo-terminal whose slave is symlinked at
 *       `link`, until SIGTERM.  mode: ok (default), silent (never answers),
 *       refuse (answers ERR to L), banner (prints a line first).  -b: once
 *       the link exists, go on in the background and print the server's
 *       process id, so that `pid=$(t-ledemu ... -b)` returns when the
 *       controller can be opened (a test then waits for nothing by the
 *       clock).
 *   t-ledemu -s state on N | off | mark N
 *       one event, for mb-grab's --led-cmd hook.
 *
 * Either way the events go to the state file that tests/preload/v4l2emu.so
 * reads: lines "L t n" (LED n on at CLOCK_MONOTONIC time t, -1 all off)
 * and "M t n" (point n marked), the last 48, replaced atomically.  An LED is
 * on `rise` ms (0.5) after its command arrives; the acknowledgement follows.
 */
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "mb.h"
#include "probe/mb-capture.h"

static const char usage[] =
	"t-ledemu -s state -p link [-n leds] [-r rise_ms] [-m ok|silent|refuse|banner] [-b] | "
	"t-ledemu -s state on N | off | mark N";

#define KEEP 48

static volatile sig_atomic_t stop;
static void
on_term(int sig)
{
	(void)sig;
	stop = 1;
}

static void
add_event(const char *state, char kind, double t, long v)
{
	char lines[KEEP][64];
	int n = 0;
	FILE *fp = fopen(state, "r");
	if (fp) {
		char buf[64];
		while (fgets(buf, sizeof buf, fp)) {
			if (n == KEEP) {
				memmove(lines[0], lines[1], sizeof lines[0] * (KEEP - 1));
				n--;
			}
			snprintf(lines[n++], sizeof lines[0], "%s", buf);
		}
		fclose(fp);
	}
	if (n == KEEP) {
		memmove(lines[0], lines[1], sizeof lines[0] * (KEEP - 1));
		n--;
	}
	snprintf(lines[n++], sizeof lines[0], "%c %.6f %ld\n", kind, t, v);
	char tmp[4096];
	snprintf(tmp, sizeof tmp, "%s.tmp", state);
	fp = fopen(tmp, "w");
	if (!fp)
		mb_die("%s:", tmp);
	for (int k = 0; k < n; k++)
		fputs(lines[k], fp);
	if (fclose(fp))
		mb_die("%s: write error:", tmp);
	if (rename(tmp, state))
		mb_die("%s:", state);
}

static void
sleep_s(double s)
{
	struct timespec ts = { (time_t)s, (long)((s - (time_t)s) * 1e9) };
	while (nanosleep(&ts, &ts) && errno == EINTR && !stop)
		;
}

static void
reply(int fd, const char *fmt, const char *arg)
{
	char out[128];
	int n = snprintf(out, sizeof out, fmt, arg);
	if (write(fd, out, (size_t)n) != n)
		mb_warn("reply lost");
}

/* -b: the parent prints the child's pid and exits; the child lets go of
 * standard output, so that a command substitution ends */
static void
background(void)
{
	fflush(stdout);
	pid_t pid = fork();
	if (pid < 0)
		mb_die("fork:");
	if (pid > 0) {
		printf("%ld\n", (long)pid);
		exit(fclose(stdout) ? 1 : 0);
	}
	int null = open("/dev/null", O_RDWR);
	if (null < 0 || dup2(null, 1) < 0)
		mb_die("/dev/null:");
	close(null);
}

static void
serve(const char *state, const char *link, int leds, double rise, const char *mode, int bg)
{
	int m = posix_openpt(O_RDWR | O_NOCTTY);
	if (m < 0 || grantpt(m) || unlockpt(m))
		mb_die("posix_openpt:");
	const char *slave = ptsname(m);
	if (!slave)
		mb_die("ptsname:");
	/* hold the slave open so that clients may come and go without the
	 * master seeing a hangup; raw, so nothing is echoed */
	int s = open(slave, O_RDWR | O_NOCTTY);
	if (s < 0)
		mb_die("%s:", slave);
	struct termios t;
	tcgetattr(s, &t);
	cfmakeraw(&t);
	tcsetattr(s, TCSANOW, &t);
	unlink(link);
	if (symlink(slave, link))
		mb_die("%s:", link);
	add_event(state, 'L', mb_monotonic(), -1);
	if (bg)
		background();
	struct sigaction sa;
	memset(&sa, 0, sizeof sa);
	sa.sa_handler = on_term;
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);
	if (!strcmp(mode, "banner"))
		reply(m, "mb LED controller booting%s\n", "");
	char buf[256];
	size_t have = 0;
	while (!stop) {
		ssize_t got = read(m, buf + have, sizeof buf - 1 - have);
		if (got < 0 && errno == EINTR)
			continue;
		if (got <= 0)
			break;
		have += (size_t)got;
		buf[have] = 0;
		char *nl;
		while ((nl = strchr(buf, '\n'))) {
			*nl = 0;
			char line[256];
			snprintf(line, sizeof line, "%s", buf);
			size_t len = strlen(line);
			if (len && line[len - 1] == '\r')
				line[--len] = 0;
			memmove(buf, nl + 1, have - (size_t)(nl + 1 - buf) + 1);
			have = strlen(buf);
			if (!strcmp(mode, "silent"))
				continue;
			long n;
			char extra;
			if (!strcmp(line, "?")) {
				char id[64];
				snprintf(id, sizeof id, "MBLED 1 %d", leds);
				reply(m, "OK %s\n", id);
			} else if (sscanf(line, "L %ld%c", &n, &extra) == 1) {
				if (!strcmp(mode, "refuse") || n < 0 || n >= leds) {
					reply(m, "ERR %s\n", line);
					continue;
				}
				add_event(state, 'L', mb_monotonic() + rise, n);
				sleep_s(rise);
				reply(m, "OK %s\n", line);
			} else if (!strcmp(line, "O")) {
				add_event(state, 'L', mb_monotonic() + rise, -1);
				sleep_s(rise);
				reply(m, "OK %s\n", line);
			} else if (sscanf(line, "M %ld%c", &n, &extra) == 1) {
				add_event(state, 'M', mb_monotonic(), n);
				reply(m, "OK %s\n", line);
			} else {
				reply(m, "ERR unknown command %s\n", line);
			}
		}
		if (have >= sizeof buf - 1)
			have = 0;
	}
	unlink(link);
	close(s);
	close(m);
}

int
main(int argc, char **argv)
{
	const char *state = NULL, *link = NULL, *mode = "ok";
	int leds = 6, bg = 0, c;
	double rise = 0.5e-3;
	mb_init(argc, argv, usage);
	while ((c = getopt(argc, argv, "s:p:n:r:m:b")) != -1) {
		switch (c) {
		case 's': state = optarg; break;
		case 'p': link = optarg; break;
		case 'n': leds = (int)mb_opt_int(optarg, 1, 64, "-n"); break;
		case 'r': rise = mb_opt_real(optarg, 0, 1000, "-r") * 1e-3; break;
		case 'm': mode = optarg; break;
		case 'b': bg = 1; break;
		default: mb_usage();
		}
	}
	if (!state)
		mb_usage();
	if (link) {
		serve(state, link, leds, rise, mode, bg);
		return 0;
	}
	int n = argc - optind;
	if (n == 1 && !strcmp(argv[optind], "off")) {
		add_event(state, 'L', mb_monotonic() + rise, -1);
	} else if (n == 2 && (!strcmp(argv[optind], "on") || !strcmp(argv[optind], "mark"))) {
		long v = (long)mb_opt_int(argv[optind + 1], 0, 1L << 40, "N");
		add_event(state, argv[optind][0] == 'o' ? 'L' : 'M',
			mb_monotonic() + (argv[optind][0] == 'o' ? rise : 0), v);
	} else {
		mb_usage();
	}
	sleep_s(rise);
	return 0;
}
