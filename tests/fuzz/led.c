/*
 * led.c - fuzz target: what an LED controller answers (formats/mbled.5),
 * through the library's serial client as mb-grab drives it: identify ('?'),
 * LED 0 on, mark point 1, all off.  The input is every byte the controller
 * sends, in order.  The serial line is simulated: this harness is linked
 * with -Wl,--wrap=open,--wrap=read,--wrap=write,--wrap=poll,... (GNUmakefile,
 * FUZZ_WRAP_LED), and the device DEVICE below reads the input, a few bytes
 * per read() so that lines arrive split as they do on a real line, and takes
 * any write.  Nothing waits: an input that runs out ends the line (EIO).
 */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "fuzz.h"
#include "probe/mb-capture.h"

#define DEVICE "/dev/mb-fuzz-led"

int __real_open(const char *path, int flags, ...);
ssize_t __real_read(int fd, void *buf, size_t n);
ssize_t __real_write(int fd, const void *buf, size_t n);
int __real_poll(struct pollfd *fds, nfds_t n, int timeout);
int __real_tcgetattr(int fd, struct termios *t);
int __real_tcsetattr(int fd, int how, const struct termios *t);
int __real_tcflush(int fd, int queue);

static int line_fd = -1; /* the simulated line: a descriptor of /dev/null */
static const uint8_t *input;
static size_t input_size, input_at;

int
__wrap_open(const char *path, int flags, ...)
{
	va_list ap;
	va_start(ap, flags);
	int mode = flags & O_CREAT ? va_arg(ap, int) : 0;
	va_end(ap);
	if (strcmp(path, DEVICE) == 0) {
		line_fd = __real_open("/dev/null", O_RDWR | O_CLOEXEC);
		return line_fd;
	}
	return __real_open(path, flags, mode);
}

ssize_t
__wrap_read(int fd, void *buf, size_t n)
{
	if (fd != line_fd || line_fd < 0)
		return __real_read(fd, buf, n);
	size_t piece = 1 + (input_at * 7 + 3) % 61; /* 1 to 61 bytes, varying */
	if (piece > n)
		piece = n;
	if (piece > input_size - input_at)
		piece = input_size - input_at;
	memcpy(buf, input + input_at, piece);
	input_at += piece;
	return (ssize_t)piece;
}

ssize_t
__wrap_write(int fd, const void *buf, size_t n)
{
	if (fd != line_fd || line_fd < 0)
		return __real_write(fd, buf, n);
	return (ssize_t)n;
}

int
__wrap_poll(struct pollfd *fds, nfds_t n, int timeout)
{
	if (n != 1 || fds[0].fd != line_fd || line_fd < 0)
		return __real_poll(fds, n, timeout);
	fds[0].revents = POLLIN; /* an exhausted input reads 0: the line is gone */
	return 1;
}

int
__wrap_tcgetattr(int fd, struct termios *t)
{
	if (fd != line_fd || line_fd < 0)
		return __real_tcgetattr(fd, t);
	memset(t, 0, sizeof *t);
	return 0;
}

int
__wrap_tcsetattr(int fd, int how, const struct termios *t)
{
	return fd == line_fd && line_fd >= 0 ? 0 : __real_tcsetattr(fd, how, t);
}

int
__wrap_tcflush(int fd, int queue)
{
	return fd == line_fd && line_fd >= 0 ? 0 : __real_tcflush(fd, queue);
}

static void
check(const char *err)
{
	if (!strstr(err, DEVICE) || strchr(err, '\n')) {
		fprintf(stderr, "fuzz: a message that does not name the device: '%s'\n", err);
		abort();
	}
}

static void
converse(void *arg)
{
	(void)arg;
	char err[256];
	struct mb_leds *l = mb_leds_open_serial(DEVICE, 60);
	int count = mb_leds_count(l);
	if (count < 1 || count > 64)
		abort();
	if (mb_leds_set(l, 0, err, sizeof err) == 0 && mb_leds_mark(l, 1, err, sizeof err) == 0 &&
		mb_leds_set(l, -1, err, sizeof err) == 0)
		err[0] = 0;
	else
		check(err);
	mb_leds_close(l);
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	input = data;
	input_size = size;
	input_at = 0;
	fuzz_try(converse, NULL, DEVICE);
	line_fd = -1;
	return 0;
}
