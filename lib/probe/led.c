/*
 * led.c - the probe's LED controller: the line protocol of formats/mbled.5
 * over a serial device (termios), or a command hook (mb-capture.h).
 */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "core/mb-core.h"
#include "probe/mb-capture.h"

struct mb_leds {
	int fd;    /* serial, or -1 */
	char *cmd; /* hook, or NULL */
	char *name;
	double timeout;
	int count;
	char buf[512];
	size_t have;
};

/* one line (without its end) within the deadline: 1, 0 on timeout, -1 */
static int
read_line(struct mb_leds *l, double deadline, char *line, size_t n)
{
	for (;;) {
		char *nl = memchr(l->buf, '\n', l->have);
		if (nl) {
			size_t len = (size_t)(nl - l->buf);
			size_t keep = len < n - 1 ? len : n - 1;
			memcpy(line, l->buf, keep);
			line[keep] = 0;
			if (keep && line[keep - 1] == '\r')
				line[keep - 1] = 0;
			memmove(l->buf, nl + 1, l->have - len - 1);
			l->have -= len + 1;
			return 1;
		}
		if (l->have == sizeof l->buf)
			l->have = 0; /* a line too long to be ours: drop it */
		double left = deadline - mb_monotonic();
		if (left <= 0)
			return 0;
		struct pollfd pf = { l->fd, POLLIN, 0 };
		int rc = poll(&pf, 1, (int)(left * 1000) + 1);
		if (rc < 0 && errno == EINTR)
			continue;
		if (rc < 0)
			return -1;
		if (rc == 0)
			continue;
		ssize_t got = read(l->fd, l->buf + l->have, sizeof l->buf - l->have);
		if (got < 0 && (errno == EAGAIN || errno == EINTR))
			continue;
		if (got <= 0) {
			if (got == 0)
				errno = EIO;
			return -1;
		}
		l->have += (size_t)got;
	}
}

/* sends "cmd\n" and waits for "OK cmd" (or "OK ..." for '?'); lines that
 * are neither OK nor ERR (a banner, a debug print) are skipped */
static int
transact(struct mb_leds *l, const char *cmd, char *reply, size_t rn, char *err, size_t errlen)
{
	char out[64];
	int len = snprintf(out, sizeof out, "%s\n", cmd);
	for (int off = 0; off < len;) {
		ssize_t w = write(l->fd, out + off, (size_t)(len - off));
		if (w < 0 && (errno == EINTR || errno == EAGAIN))
			continue;
		if (w < 0) {
			snprintf(err, errlen, "%s: write: %s", l->name, strerror(errno));
			return -1;
		}
		off += (int)w;
	}
	double deadline = mb_monotonic() + l->timeout;
	char line[100];
	for (;;) {
		int rc = read_line(l, deadline, line, sizeof line);
		if (rc == 0) {
			snprintf(err, errlen, "%s: no acknowledgement of '%s' within %g s", l->name,
				cmd, l->timeout);
			return -1;
		}
		if (rc < 0) {
			snprintf(err, errlen, "%s: read: %s", l->name, strerror(errno));
			return -1;
		}
		if (!strncmp(line, "ERR", 3)) {
			snprintf(err, errlen, "%s: '%s' refused: %s", l->name, cmd, line);
			return -1;
		}
		if (!strncmp(line, "OK ", 3)) {
			if (cmd[0] == '?' || !strcmp(line + 3, cmd)) {
				if (reply)
					snprintf(reply, rn, "%s", line + 3);
				return 0;
			}
			/* a late acknowledgement of an earlier command: skip */
		}
	}
}

struct mb_leds *
mb_leds_open_serial(const char *device, double timeout)
{
	struct mb_leds *l = mb_calloc(1, sizeof *l);
	l->name = mb_strdup(device);
	l->timeout = timeout;
	l->fd = open(device, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
	if (l->fd < 0)
		mb_die("%s:", device);
	struct termios t;
	if (tcgetattr(l->fd, &t))
		mb_die("%s: not a serial line:", device);
	cfmakeraw(&t);
	cfsetispeed(&t, B115200);
	cfsetospeed(&t, B115200);
	t.c_cflag |= CLOCAL | CREAD;
	t.c_cc[VMIN] = 0;
	t.c_cc[VTIME] = 0;
	if (tcsetattr(l->fd, TCSANOW, &t))
		mb_die("%s: cannot set the line:", device);
	tcflush(l->fd, TCIOFLUSH);
	char reply[128], err[256];
	if (transact(l, "?", reply, sizeof reply, err, sizeof err))
		mb_die("%s", err);
	int version = 0, count = 0;
	if (sscanf(reply, "MBLED %d %d", &version, &count) != 2 || version != 1 || count < 1 ||
		count > 64)
		mb_die("%s: not an mb LED controller (it answers '%s')", device, reply);
	l->count = count;
	return l;
}

struct mb_leds *
mb_leds_open_cmd(const char *cmd, double timeout)
{
	struct mb_leds *l = mb_calloc(1, sizeof *l);
	l->fd = -1;
	l->cmd = mb_strdup(cmd);
	l->name = mb_strdup("--led-cmd");
	l->timeout = timeout;
	return l;
}

int
mb_leds_count(const struct mb_leds *l)
{
	return l->count;
}

static int
run_hook(struct mb_leds *l, const char *a1, const char *a2, char *err, size_t errlen)
{
	char *script = mb_malloc(strlen(l->cmd) + 8);
	sprintf(script, "%s \"$@\"", l->cmd);
	pid_t pid = fork();
	if (pid < 0) {
		free(script);
		snprintf(err, errlen, "--led-cmd: fork: %s", strerror(errno));
		return -1;
	}
	if (pid == 0) {
		/* stdout is the frame stream: the hook must not write into it */
		int devnull = open("/dev/null", O_WRONLY);
		if (devnull >= 0)
			dup2(devnull, 1);
		execl("/bin/sh", "sh", "-c", script, "mb-grab", a1, a2, (char *)NULL);
		_exit(127);
	}
	free(script);
	double deadline = mb_monotonic() + l->timeout;
	int status;
	for (;;) {
		pid_t w = waitpid(pid, &status, WNOHANG);
		if (w == pid)
			break;
		if (w < 0 && errno != EINTR) {
			snprintf(err, errlen, "--led-cmd: waitpid: %s", strerror(errno));
			return -1;
		}
		if (mb_monotonic() > deadline) {
			kill(pid, SIGKILL);
			waitpid(pid, &status, 0);
			snprintf(err, errlen, "--led-cmd: '%s %s' did not finish within %g s", a1,
				a2 ? a2 : "", l->timeout);
			return -1;
		}
		struct timespec ts = { 0, 200000 };
		nanosleep(&ts, NULL);
	}
	if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
		snprintf(err, errlen, "--led-cmd: '%s %s' failed (status %d)", a1, a2 ? a2 : "",
			WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status));
		return -1;
	}
	return 0;
}

int
mb_leds_set(struct mb_leds *l, int n, char *err, size_t errlen)
{
	char cmd[32], num[16];
	if (l->cmd) {
		snprintf(num, sizeof num, "%d", n);
		return run_hook(l, n < 0 ? "off" : "on", n < 0 ? NULL : num, err, errlen);
	}
	if (n < 0)
		snprintf(cmd, sizeof cmd, "O");
	else
		snprintf(cmd, sizeof cmd, "L %d", n);
	return transact(l, cmd, NULL, 0, err, errlen);
}

int
mb_leds_mark(struct mb_leds *l, long n, char *err, size_t errlen)
{
	char cmd[32], num[24];
	if (l->cmd) {
		snprintf(num, sizeof num, "%ld", n);
		return run_hook(l, "mark", num, err, errlen);
	}
	snprintf(cmd, sizeof cmd, "M %ld", n);
	return transact(l, cmd, NULL, 0, err, errlen);
}

void
mb_leds_close(struct mb_leds *l)
{
	if (!l)
		return;
	if (l->fd >= 0)
		close(l->fd);
	free(l->cmd);
	free(l->name);
	free(l);
}
