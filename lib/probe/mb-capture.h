/*
 * mb-capture.h - the probe's hardware: a V4L2 camera read with plain ioctls
 * and mmap streaming (lib/probe/v4l2.c), and its LED controller, over a serial
 * line (formats/mbled.5) or a command hook (lib/probe/led.c).
 *
 * Errors: these functions die with one line naming the device, except
 * mb_v4l2_dequeue, whose failures a capture loop must tell apart.
 */
#ifndef MB_CAPTURE_H
#define MB_CAPTURE_H

#include <stddef.h>
#include <stdint.h>

#define MB_V4L2_BUFFERS 16

struct mb_v4l2 {
	int fd;
	const char *path;
	char driver[32], card[64];
	uint32_t fourcc;
	int width, height, bytesperline;
	size_t sizeimage;
	double period;        /* frame period (s), 0 if unknown */
	int exp_min, exp_max; /* EXPOSURE_ABSOLUTE range, 100 us units */
	int nbuf;
	void *mem[MB_V4L2_BUFFERS];
	size_t len[MB_V4L2_BUFFERS];
	int streaming;
};

struct mb_v4l2_frame {
	int index; /* buffer to give back with mb_v4l2_requeue */
	const unsigned char *data;
	size_t bytes;
	uint32_t sequence;
	double timestamp; /* start of exposure, CLOCK_MONOTONIC, s */
	int ts_exact;     /* 1: the driver reports start of exposure
	                                * on CLOCK_MONOTONIC; 0: estimated */
};

/* "GREY", "Y16", "YUYV", "SBGGR8", "SBGGR16" <-> fourcc; 0 for an unknown name */
uint32_t mb_v4l2_fourcc(const char *name);
/* Opens, checks capture + streaming, sets the format (the device's size
 * when width is 0), reads the frame period and the exposure range. */
void mb_v4l2_open(struct mb_v4l2 *c, const char *path, uint32_t fourcc, int width, int height);
/* Manual exposure (seconds, rounded to the control's 100 us unit and
 * clamped; returns the value set) and gain (raw control value). */
double mb_v4l2_set_exposure(struct mb_v4l2 *c, double seconds);
void mb_v4l2_set_gain(struct mb_v4l2 *c, int gain);
int mb_v4l2_get_gain(struct mb_v4l2 *c); /* -1 if the device has none */
void mb_v4l2_start(struct mb_v4l2 *c);   /* REQBUFS, mmap, QBUF all, STREAMON */
void mb_v4l2_stop(struct mb_v4l2 *c);    /* STREAMOFF, unmap, close */
/*
 * Waits up to timeout seconds for a frame, also waking for fd extra_fd
 * (-1: none) becoming readable.  Returns 1 with f filled, 0 on timeout,
 * 2 when extra_fd is readable, -2 when interrupted by a signal, and -1 on a
 * device error with errno set (EIO, ENODEV: the device vanished).
 */
int mb_v4l2_dequeue(struct mb_v4l2 *c, double timeout, int extra_fd, struct mb_v4l2_frame *f);
void mb_v4l2_requeue(struct mb_v4l2 *c, const struct mb_v4l2_frame *f);

/* ---- LED controller ---- */
struct mb_leds;
/* A serial controller (termios raw 115200 8N1): identified with '?'; every
 * command waits for its acknowledgement up to timeout seconds. */
struct mb_leds *mb_leds_open_serial(const char *device, double timeout);
/* A command hook: `sh -c 'CMD "$@"' mb-grab on N` (also "off", "mark N");
 * exit status 0 acknowledges; one running longer than timeout fails. */
struct mb_leds *mb_leds_open_cmd(const char *cmd, double timeout);
int mb_leds_count(const struct mb_leds *l); /* LEDs reported, 0 unknown */
/* LED n on (and every other off); n = -1: all off.  0, or -1 with a message
 * in err (timeout, refusal, I/O error). */
int mb_leds_set(struct mb_leds *l, int n, char *err, size_t errlen);
/* marks the start of point n (formats/mbled.5) */
int mb_leds_mark(struct mb_leds *l, long n, char *err, size_t errlen);
void mb_leds_close(struct mb_leds *l);

/* CLOCK_MONOTONIC in seconds: the clock of the camera's timestamps */
double mb_monotonic(void);

#endif
