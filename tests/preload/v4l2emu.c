/*
 * v4l2emu.so - an emulated V4L2 capture device for the tests, loaded with
 * LD_PRELOAD.  There is no camera and no V4L2 on the machines that run the
 * tests; this presents one at a chosen path to any client (mb-grab,
 * v4l2-ctl) through the calls such clients make: open and its variants,
 * ioctl, mmap/munmap, close, poll/ppoll/select/pselect.  Self-contained
 * (libc, -ldl -lm -pthread): it is loaded into programs without libmb.
 *
 * The camera: 320x240 (the scene's size), GREY, Y16, YUYV, SBGGR8 and
 * SBGGR16 (16-bit raw Bayer); a scene with BAYER=BGGR is a colour camera's
 * mosaic and is offered as SBGGR8 and SBGGR16 only, as a raw colour camera
 * would, so that no client takes the mosaic for grey samples;
 * controls GAIN (x value/16), EXPOSURE_AUTO (manual or aperture priority)
 * and EXPOSURE_ABSOLUTE (100 us units, at most one frame period), mmap
 * streaming paced at MB_V4L2EMU_FPS (135) frames per second.  Frame n starts
 * exposing at t0 + n T (t0: STREAMON, CLOCK_MONOTONIC), is complete at
 * t0 + (n+1) T, and carries that start of exposure as its timestamp
 * (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE) and n as
 * its sequence number.  A frame is filled when it completes, into the
 * oldest queued buffer; with none queued it is lost (sequence gap), as a
 * real camera's is when its reader falls behind.
 *
 * MB_V4L2EMU_PACE=client paces the camera by its reader instead, for tests
 * that must not depend on how the machine schedules them: the next frame
 * is exposed only while the reader has taken every finished one and has a
 * buffer queued, starting when that became so (at the earliest a period
 * after the previous start), and completes a period later.  One frame is
 * thus exposing while the reader works on the last, so a change made then
 * still spoils it (a transition frame, below); but no frame is lost for
 * want of a buffer, and none piles up while the reader is descheduled:
 * however loaded the machine, a change spoils the frame exposing when it
 * is made, and a settling time shorter than a period at most one more.
 * Faults (below) are by sequence number and the same in both modes.
 *
 * Content: the scene (MB_V4L2EMU_SCENE, a frame stream, formats/mbframe.5)
 * frame of the current point (the LED controller's last mark, modulo the
 * scene's points), of the LED on at the start of exposure and of the scene
 * exposure nearest the one set.  The LED controller (tests/tools/t-ledemu)
 * publishes its switch times in MB_V4L2EMU_LEDSTATE.  An exposure change
 * takes effect MB_V4L2EMU_LATENCY_MS (1) after the ioctl.  A frame during
 * whose exposure the LED or the exposure changed is a transition frame: the
 * mean of the frames before and after, which no client should keep.
 * Without a scene, a test pattern proportional to exposure and gain.
 *
 * Faults, by sequence number: MB_V4L2EMU_DROP=n,m,... frames never
 * delivered; MB_V4L2EMU_EIO=n: DQBUF fails with EIO from frame n;
 * MB_V4L2EMU_DISCONNECT=n: the device vanishes at frame n (ENODEV, POLLHUP);
 * MB_V4L2EMU_STALL=n: no frame after frame n.  MB_V4L2EMU_DEVICE is the
 * path (/dev/video0); MB_V4L2EMU_LOG a file that logs unknown ioctls.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/select.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define MAX_FDS 8
#define MAX_BUFS 16
#define MAX_EVENTS 64
#define MAX_DROPS 64
#define MAX_EXP 16
#define EXP_MAX_UNITS_DEFAULT 74 /* 7.4 ms: one period at 135 Hz */

/* ---- the real functions ---- */
static int (*real_open)(const char *, int, ...);
static int (*real_openat)(int, const char *, int, ...);
static int (*real_close)(int);
static int (*real_ioctl)(int, unsigned long, ...);
static void *(*real_mmap)(void *, size_t, int, int, int, off_t);
static int (*real_munmap)(void *, size_t);
static int (*real_ppoll)(struct pollfd *, nfds_t, const struct timespec *, const sigset_t *);

static pthread_once_t once = PTHREAD_ONCE_INIT;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

struct event {
	double t;
	int value;
};
struct history {
	struct event e[MAX_EVENTS];
	int n;
};

struct buffer {
	void *mem;
	size_t len;
	int queued, done;
	struct v4l2_buffer info;
};

static const uint32_t formats[] = { V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV,
	V4L2_PIX_FMT_SBGGR8, V4L2_PIX_FMT_SBGGR16 };
static const char *const format_names[] = { "8-bit Greyscale", "16-bit Greyscale", "YUYV 4:2:2",
	"8-bit Bayer BGBG/GRGR", "16-bit Bayer BGBG/GRGR" };
#define FIRST_BAYER 3 /* formats[FIRST_BAYER..] are the raw mosaics */
#define NFORMATS 5

static struct {
	int init_ok;
	const char *path;
	int fds[MAX_FDS], nfds;
	int width, height, format, exposure, exposure_auto, gain, exp_max;
	double period, latency;
	int paced;     /* MB_V4L2EMU_PACE=client */
	int held;      /* paced: waiting for the reader */
	double s_next; /* paced: start of exposure of frame `next` */
	struct history exph;
	struct buffer buf[MAX_BUFS];
	int nbuf, streaming, mapped;
	double t0;
	long long next;             /* next frame to complete */
	long long qorder[MAX_BUFS]; /* queue order, by a counter */
	long long qcount, dcount;
	long long drops[MAX_DROPS];
	int ndrops;
	long long eio_at, gone_at, stall_at;
	int gone, eio;
	const char *ledstate;
	/* the scene */
	int scene_ok, s_points, s_leds, s_bits, s_bayer;
	unsigned char *s_data;
	size_t s_size;
	const unsigned char **s_frame; /* [point][led][k] */
	double *s_exp;                 /* [point][led][k] exposure of each */
	int *s_nexp;                   /* [point][led] */
	FILE *log;
} E;

static double
now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void
logf_(const char *fmt, ...)
{
	if (!E.log)
		return;
	va_list ap;
	va_start(ap, fmt);
	vfprintf(E.log, fmt, ap);
	va_end(ap);
	fflush(E.log);
}

static long long
env_ll(const char *name, long long def)
{
	const char *s = getenv(name);
	if (!s || !*s)
		return def;
	return strtoll(s, NULL, 10);
}

/* ---- the scene: a frame stream, parsed just enough ---- */

static int
load_scene(const char *path)
{
	int fd = real_open(path, O_RDONLY | O_CLOEXEC);
	if (fd < 0)
		return -1;
	off_t size = lseek(fd, 0, SEEK_END);
	if (size < 16) {
		real_close(fd);
		return -1;
	}
	E.s_size = (size_t)size;
	E.s_data = real_mmap(NULL, E.s_size, PROT_READ, MAP_PRIVATE, fd, 0);
	real_close(fd);
	if (E.s_data == MAP_FAILED)
		return -1;
	const char *p = (const char *)E.s_data, *end = p + E.s_size;
	if (strncmp(p, "#?MBS 1\n", 8))
		return -1;
	long long count = -1;
	size_t off = 0, o_point = 0, o_led = 0, o_exp = 0, o_pix = 0, rsize;
	int have = 0;
	const char *line = p;
	for (;;) {
		const char *nl = memchr(line, '\n', (size_t)(end - line));
		if (!nl)
			return -1;
		if (nl == line)
			break;
		char buf[256];
		size_t len = (size_t)(nl - line) < sizeof buf - 1 ? (size_t)(nl - line)
								  : sizeof buf - 1;
		memcpy(buf, line, len);
		buf[len] = 0;
		if (!strncmp(buf, "FRAME_WIDTH=", 12))
			E.width = atoi(buf + 12);
		else if (!strncmp(buf, "FRAME_HEIGHT=", 13))
			E.height = atoi(buf + 13);
		else if (!strncmp(buf, "BITS=", 5))
			E.s_bits = atoi(buf + 5);
		else if (!strcmp(buf, "BAYER=BGGR"))
			E.s_bayer = 1;
		else if (!strncmp(buf, "COUNT=", 6))
			count = atoll(buf + 6);
		else if (!strncmp(buf, "FIELD=", 6)) {
			char name[64], type[16];
			size_t n = 1;
			if (sscanf(buf + 6, "%63s %15[a-z0-9]", name, type) != 2)
				return -1;
			char *br = strchr(buf + 6, '[');
			if (br)
				n = strtoull(br + 1, NULL, 10);
			size_t es = type[0] == 'u' && type[1] == '8' ? 1
				: !strcmp(type, "u16")               ? 2
				: !strcmp(type, "f64")               ? 8
								     : 4;
			if (!strcmp(name, "point"))
				o_point = off, have |= 1;
			if (!strcmp(name, "led"))
				o_led = off, have |= 2;
			if (!strcmp(name, "exposure"))
				o_exp = off, have |= 4;
			if (!strcmp(name, "pixels"))
				o_pix = off, have |= 8;
			off += n * es;
		}
		line = nl + 1;
	}
	rsize = off;
	const unsigned char *rec0 = (const unsigned char *)line + 1;
	if (have != 15 || count <= 0 || E.width <= 0 || E.height <= 0 || E.s_bits < 8 ||
		E.s_bits > 16 || rec0 + count * rsize > E.s_data + E.s_size)
		return -1;
	int np = 0, nl = 0;
	for (long long r = 0; r < count; r++) {
		const unsigned char *rec = rec0 + r * rsize;
		int32_t pt, led;
		memcpy(&pt, rec + o_point, 4);
		memcpy(&led, rec + o_led, 4);
		if (pt < 0 || led < 0 || pt > 100000 || led > 31)
			return -1;
		if (pt + 1 > np)
			np = pt + 1;
		if (led + 1 > nl)
			nl = led + 1;
	}
	E.s_points = np;
	E.s_leds = nl;
	size_t slots = (size_t)np * nl;
	E.s_frame = calloc(slots * MAX_EXP, sizeof *E.s_frame);
	E.s_exp = calloc(slots * MAX_EXP, sizeof *E.s_exp);
	E.s_nexp = calloc(slots, sizeof *E.s_nexp);
	if (!E.s_frame || !E.s_exp || !E.s_nexp)
		return -1;
	for (long long r = 0; r < count; r++) {
		const unsigned char *rec = rec0 + r * rsize;
		int32_t pt, led;
		double t;
		memcpy(&pt, rec + o_point, 4);
		memcpy(&led, rec + o_led, 4);
		memcpy(&t, rec + o_exp, 8);
		size_t slot = (size_t)pt * nl + led;
		int k = E.s_nexp[slot];
		if (k == MAX_EXP)
			continue;
		E.s_frame[slot * MAX_EXP + k] = rec + o_pix;
		E.s_exp[slot * MAX_EXP + k] = t;
		E.s_nexp[slot]++;
	}
	return 0;
}

static void
init(void)
{
	real_open = dlsym(RTLD_NEXT, "open");
	real_openat = dlsym(RTLD_NEXT, "openat");
	real_close = dlsym(RTLD_NEXT, "close");
	real_ioctl = dlsym(RTLD_NEXT, "ioctl");
	real_mmap = dlsym(RTLD_NEXT, "mmap");
	real_munmap = dlsym(RTLD_NEXT, "munmap");
	real_ppoll = dlsym(RTLD_NEXT, "ppoll");
}

/* The configuration comes from the environment, which a sanitizer's
 * runtime may call us before it exists: read it at the first open of a
 * path once the environment is there. */
static pthread_once_t conf_once = PTHREAD_ONCE_INIT;
extern char **environ;

static void
configure(void)
{
	E.path = getenv("MB_V4L2EMU_DEVICE");
	if (!E.path || !*E.path)
		E.path = "/dev/video0";
	const char *lg = getenv("MB_V4L2EMU_LOG");
	if (lg && *lg) {
		int fd = real_open(lg, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
		if (fd >= 0)
			E.log = fdopen(fd, "a");
	}
	E.width = 320;
	E.height = 240;
	const char *sc = getenv("MB_V4L2EMU_SCENE");
	if (sc && *sc) {
		if (load_scene(sc)) {
			fprintf(stderr, "v4l2emu: %s: cannot load the scene\n", sc);
			E.width = 320, E.height = 240;
		} else {
			E.scene_ok = 1;
		}
	}
	double fps = (double)env_ll("MB_V4L2EMU_FPS", 135);
	if (fps < 1 || fps > 10000)
		fps = 135;
	E.period = 1 / fps;
	E.exp_max = (int)floor(E.period * 1e4);
	if (E.exp_max < 1)
		E.exp_max = 1;
	const char *pace = getenv("MB_V4L2EMU_PACE");
	E.paced = pace && !strcmp(pace, "client");
	const char *lat = getenv("MB_V4L2EMU_LATENCY_MS");
	E.latency = lat && *lat ? atof(lat) * 1e-3 : 1e-3;
	E.format = E.s_bayer ? FIRST_BAYER : 0;
	E.exposure = E.exp_max / 2;
	E.exposure_auto = V4L2_EXPOSURE_MANUAL;
	E.gain = 16;
	E.exph.e[0] = (struct event){ -1e30, E.exposure };
	E.exph.n = 1;
	const char *dr = getenv("MB_V4L2EMU_DROP");
	for (const char *s = dr; s && *s && E.ndrops < MAX_DROPS;) {
		char *endp;
		long long v = strtoll(s, &endp, 10);
		if (endp == s)
			break;
		E.drops[E.ndrops++] = v;
		s = *endp == ',' ? endp + 1 : endp;
	}
	E.eio_at = env_ll("MB_V4L2EMU_EIO", -1);
	E.gone_at = env_ll("MB_V4L2EMU_DISCONNECT", -1);
	E.stall_at = env_ll("MB_V4L2EMU_STALL", -1);
	E.ledstate = getenv("MB_V4L2EMU_LEDSTATE");
	E.init_ok = 1;
}

static void
ensure_init(void)
{
	pthread_once(&once, init);
}

static int
is_emu_fd(int fd)
{
	for (int k = 0; k < E.nfds; k++)
		if (E.fds[k] == fd)
			return 1;
	return 0;
}

/* ---- the LED controller's published state ---- */

struct ledstate {
	struct history led, mark;
};

static void
read_ledstate(struct ledstate *s)
{
	s->led.n = s->mark.n = 0;
	if (!E.ledstate)
		return;
	int fd = real_open(E.ledstate, O_RDONLY | O_CLOEXEC);
	if (fd < 0)
		return;
	char buf[8192];
	ssize_t n = read(fd, buf, sizeof buf - 1);
	real_close(fd);
	if (n <= 0)
		return;
	buf[n] = 0;
	for (char *line = buf, *nl; line && *line; line = nl) {
		nl = strchr(line, '\n');
		if (nl)
			*nl++ = 0;
		char kind;
		double t;
		int v;
		if (sscanf(line, "%c %lf %d", &kind, &t, &v) != 3)
			continue;
		struct history *h = kind == 'L' ? &s->led : kind == 'M' ? &s->mark : NULL;
		if (h && h->n < MAX_EVENTS)
			h->e[h->n++] = (struct event){ t, v };
	}
}

/* value of a history at time t (events in time order); def before any */
static int
value_at(const struct history *h, double t, int def)
{
	int v = def;
	for (int k = 0; k < h->n; k++)
		if (h->e[k].t <= t)
			v = h->e[k].value;
	return v;
}

static int
changes_in(const struct history *h, double a, double b)
{
	for (int k = 0; k < h->n; k++)
		if (h->e[k].t > a && h->e[k].t <= b)
			return 1;
	return 0;
}

/* ---- frames ---- */

static size_t
bytesperline(void)
{
	uint32_t f = formats[E.format];
	return (size_t)E.width *
		(f == V4L2_PIX_FMT_Y16 || f == V4L2_PIX_FMT_YUYV || f == V4L2_PIX_FMT_SBGGR16 ? 2
											      : 1);
}

static size_t
sizeimage(void)
{
	return bytesperline() * E.height;
}

/* the sample (in scene bits) of pixel p for a configuration */
static const unsigned char *
scene_frame(int point, int led, int exposure_units)
{
	if (!E.scene_ok || led < 0 || led >= E.s_leds)
		return NULL;
	size_t slot = (size_t)(point % E.s_points) * E.s_leds + led;
	int n = E.s_nexp[slot], best = -1;
	double t = exposure_units * 1e-4, bd = 1e30;
	for (int k = 0; k < n; k++) {
		double d = fabs(log(E.s_exp[slot * MAX_EXP + k] / t));
		if (d < bd)
			bd = d, best = k;
	}
	return best < 0 ? NULL : E.s_frame[slot * MAX_EXP + best];
}

/* one configuration's samples, normalised to 16 bits */
static void
render(uint16_t *out, int point, int led, int exposure_units)
{
	const unsigned char *f = scene_frame(point, led, exposure_units);
	size_t n = (size_t)E.width * E.height;
	double g = E.gain / 16.0;
	if (E.scene_ok) {
		for (size_t p = 0; p < n; p++) {
			double v = 0;
			if (f) {
				uint16_t s = (uint16_t)(f[2 * p] | f[2 * p + 1] << 8);
				v = (double)s / ((1 << E.s_bits) - 1);
			}
			v *= g;
			out[p] = (uint16_t)(v >= 1 ? 65535 : v * 65535 + 0.5);
		}
		return;
	}
	/* test pattern: a ramp, brighter with exposure, gain and the LED */
	for (int j = 0; j < E.height; j++)
		for (int i = 0; i < E.width; i++) {
			double v = (led < 0 ? 0.02 : 0.2 + 0.1 * led) * (i + j) /
				(E.width + E.height) * exposure_units / 10.0 * g;
			out[(size_t)j * E.width + i] = (uint16_t)(v >= 1 ? 65535 : v * 65535 + 0.5);
		}
}

/* frame n, whose exposure started at s, into b */
static void
fill(struct buffer *b, long long n, double s)
{
	struct ledstate ls;
	read_ledstate(&ls);
	int expo = value_at(&E.exph, s, E.exposure);
	int led = value_at(&ls.led, s, -1), point = value_at(&ls.mark, s, 0);
	double e = expo * 1e-4;
	int transition = changes_in(&E.exph, s, s + e) || changes_in(&ls.led, s, s + e);
	size_t n16 = (size_t)E.width * E.height;
	uint16_t *a = malloc(n16 * sizeof *a);
	if (!a)
		return;
	render(a, point, led, expo);
	if (transition) {
		uint16_t *c = malloc(n16 * sizeof *c);
		if (c) {
			render(c, value_at(&ls.mark, s + e, 0), value_at(&ls.led, s + e, -1),
				value_at(&E.exph, s + e, E.exposure));
			for (size_t p = 0; p < n16; p++)
				a[p] = (uint16_t)((a[p] + c[p]) / 2);
			free(c);
		}
	}
	unsigned char *m = b->mem;
	uint32_t f = formats[E.format];
	for (int j = 0; j < E.height; j++)
		for (int i = 0; i < E.width; i++) {
			size_t p = (size_t)j * E.width + i;
			uint16_t v = a[p];
			if (f == V4L2_PIX_FMT_Y16 || f == V4L2_PIX_FMT_SBGGR16) {
				m[2 * p] = (unsigned char)(v & 0xff);
				m[2 * p + 1] = (unsigned char)(v >> 8);
			} else if (f == V4L2_PIX_FMT_YUYV) {
				m[2 * p] = (unsigned char)(v >> 8);
				m[2 * p + 1] = 128;
			} else {
				m[p] = (unsigned char)(v >> 8);
			}
		}
	free(a);
	b->info.bytesused = (uint32_t)sizeimage();
	b->info.sequence = (uint32_t)n;
	b->info.field = V4L2_FIELD_NONE;
	b->info.timestamp.tv_sec = (time_t)floor(s);
	b->info.timestamp.tv_usec = (suseconds_t)((s - floor(s)) * 1e6);
	b->info.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE |
		V4L2_BUF_FLAG_DONE;
}

static int
dropped(long long n)
{
	for (int k = 0; k < E.ndrops; k++)
		if (E.drops[k] == n)
			return 1;
	return 0;
}

static int
have_done(void)
{
	for (int k = 0; k < E.nbuf; k++)
		if (E.buf[k].done)
			return 1;
	return 0;
}

/* the buffer queued first, -1 when none is */
static int
oldest_queued(void)
{
	int oldest = -1;
	for (int k = 0; k < E.nbuf; k++)
		if (E.buf[k].queued && (oldest < 0 || E.qorder[k] < E.qorder[oldest]))
			oldest = k;
	return oldest;
}

/* paced: after the reader took a frame or queued a buffer, a held camera
 * starts the next exposure now (not before a period after the last) */
static void
resume(void)
{
	if (!E.paced || !E.held || !E.streaming || have_done() || oldest_queued() < 0)
		return;
	E.held = 0;
	double t = now();
	if (E.s_next < t)
		E.s_next = t;
}

/* start of exposure of frame n, the next one */
static double
frame_start(long long n)
{
	return E.paced ? E.s_next : E.t0 + n * E.period;
}

/* time at which the next frame completes (infinity when none will) */
static double
next_ready(void)
{
	if (!E.streaming || E.gone || (E.stall_at >= 0 && E.next > E.stall_at) ||
		(E.paced && E.held))
		return HUGE_VAL;
	return frame_start(E.next) + E.period;
}

/* complete every frame due by now */
static void
advance(void)
{
	double t = now();
	while (next_ready() <= t) {
		long long n = E.next;
		if (E.gone_at >= 0 && n >= E.gone_at) {
			E.next++;
			E.gone = 1;
			break;
		}
		int oldest = oldest_queued();
		if (E.paced && oldest < 0 && !dropped(n)) {
			E.held = 1; /* exposed again once a buffer is queued */
			break;
		}
		double s = frame_start(n);
		E.next++;
		E.s_next = s + E.period;
		if (E.eio_at >= 0 && n >= E.eio_at)
			E.eio = 1;
		if (dropped(n))
			continue;
		if (oldest < 0)
			continue; /* no buffer: the frame is lost */
		fill(&E.buf[oldest], n, s);
		E.buf[oldest].queued = 0;
		E.buf[oldest].done = 1;
		E.qorder[oldest] = E.dcount++;
		E.held = E.paced;
	}
}

/* ---- controls ---- */

struct ctrl {
	uint32_t id;
	const char *name;
	int type, min, max, step, def;
};

static int
ctrl_list(struct ctrl *c)
{
	c[0] = (struct ctrl){ V4L2_CID_GAIN, "Gain", V4L2_CTRL_TYPE_INTEGER, 16, 64, 1, 16 };
	c[1] = (struct ctrl){ V4L2_CID_EXPOSURE_AUTO, "Auto Exposure", V4L2_CTRL_TYPE_MENU,
		V4L2_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY, 1, V4L2_EXPOSURE_MANUAL };
	c[2] = (struct ctrl){ V4L2_CID_EXPOSURE_ABSOLUTE, "Exposure Time, Absolute",
		V4L2_CTRL_TYPE_INTEGER, 1, E.exp_max, 1, E.exp_max / 2 };
	return 3;
}

static const struct ctrl *
find_ctrl(uint32_t id, int next)
{
	static struct ctrl c[3];
	int n = ctrl_list(c);
	for (int k = 0; k < n; k++)
		if (next ? c[k].id > id : c[k].id == id)
			return &c[k];
	return NULL;
}

/* The control a query's id asks for: its flags stripped, the one after it
 * when any of the next_flags (those the query honours) is set. */
static const struct ctrl *
queried_ctrl(uint32_t id, uint32_t next_flags)
{
	return find_ctrl(id & ~(V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND),
		(id & next_flags) != 0);
}

static int
get_ctrl(uint32_t id, int *v)
{
	switch (id) {
	case V4L2_CID_GAIN: *v = E.gain; return 0;
	case V4L2_CID_EXPOSURE_AUTO: *v = E.exposure_auto; return 0;
	case V4L2_CID_EXPOSURE_ABSOLUTE: *v = E.exposure; return 0;
	}
	return -1;
}

static int
set_ctrl(uint32_t id, int v, int apply)
{
	const struct ctrl *c = find_ctrl(id, 0);
	if (!c)
		return EINVAL;
	if (id == V4L2_CID_EXPOSURE_AUTO && v != V4L2_EXPOSURE_MANUAL &&
		v != V4L2_EXPOSURE_APERTURE_PRIORITY)
		return EINVAL;
	if (v < c->min)
		v = c->min;
	if (v > c->max)
		v = c->max;
	if (!apply)
		return 0;
	if (id == V4L2_CID_GAIN)
		E.gain = v;
	if (id == V4L2_CID_EXPOSURE_AUTO)
		E.exposure_auto = v;
	if (id == V4L2_CID_EXPOSURE_ABSOLUTE && v != E.exposure) {
		E.exposure = v;
		if (E.exph.n == MAX_EVENTS) {
			memmove(E.exph.e, E.exph.e + 1, (MAX_EVENTS - 1) * sizeof *E.exph.e);
			E.exph.n--;
		}
		E.exph.e[E.exph.n++] = (struct event){ now() + E.latency, v };
	}
	return 0;
}

/* ---- ioctl ---- */

/* the formats offered are formats[first_format()..]: a mosaic scene is
 * offered as a mosaic only */
static int
first_format(void)
{
	return E.s_bayer ? FIRST_BAYER : 0;
}

static void
fill_fmt(struct v4l2_format *f)
{
	memset(&f->fmt, 0, sizeof f->fmt);
	f->fmt.pix.width = (uint32_t)E.width;
	f->fmt.pix.height = (uint32_t)E.height;
	f->fmt.pix.pixelformat = formats[E.format];
	f->fmt.pix.field = V4L2_FIELD_NONE;
	f->fmt.pix.bytesperline = (uint32_t)bytesperline();
	f->fmt.pix.sizeimage = (uint32_t)sizeimage();
	f->fmt.pix.colorspace = V4L2_COLORSPACE_RAW;
}

static int
emu_ioctl(int fd, unsigned long req, void *arg)
{
	(void)fd;
	if (E.gone)
		return ENODEV;
	switch (req) {
	case VIDIOC_QUERYCAP: {
		struct v4l2_capability *c = arg;
		memset(c, 0, sizeof *c);
		snprintf((char *)c->driver, sizeof c->driver, "v4l2emu");
		snprintf((char *)c->card, sizeof c->card, "mb emulated condenser camera");
		snprintf((char *)c->bus_info, sizeof c->bus_info, "platform:v4l2emu");
		c->version = 0x00060100;
		c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
		c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
		return 0;
	}
	case VIDIOC_ENUM_FMT: {
		struct v4l2_fmtdesc *d = arg;
		if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE ||
			d->index >= (uint32_t)(NFORMATS - first_format()))
			return EINVAL;
		uint32_t idx = d->index, type = d->type;
		memset(d, 0, sizeof *d);
		d->index = idx;
		d->type = type;
		d->pixelformat = formats[first_format() + idx];
		snprintf((char *)d->description, sizeof d->description, "%s",
			format_names[first_format() + idx]);
		return 0;
	}
	case VIDIOC_ENUM_FRAMESIZES: {
		struct v4l2_frmsizeenum *s = arg;
		int ok = 0;
		for (int k = first_format(); k < NFORMATS; k++)
			ok |= s->pixel_format == formats[k];
		if (!ok || s->index > 0)
			return EINVAL;
		s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
		s->discrete.width = (uint32_t)E.width;
		s->discrete.height = (uint32_t)E.height;
		return 0;
	}
	case VIDIOC_ENUM_FRAMEINTERVALS: {
		struct v4l2_frmivalenum *v = arg;
		if (v->index > 0 || v->width != (uint32_t)E.width ||
			v->height != (uint32_t)E.height)
			return EINVAL;
		v->type = V4L2_FRMIVAL_TYPE_DISCRETE;
		v->discrete.numerator = 1000;
		v->discrete.denominator = (uint32_t)lround(1000 / E.period);
		return 0;
	}
	case VIDIOC_G_FMT:
	case VIDIOC_S_FMT:
	case VIDIOC_TRY_FMT: {
		struct v4l2_format *f = arg;
		if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE)
			return EINVAL;
		if (req == VIDIOC_G_FMT) {
			fill_fmt(f);
			return 0;
		}
		if (req == VIDIOC_S_FMT && E.nbuf)
			return EBUSY;
		int k, want = E.format;
		for (k = first_format(); k < NFORMATS; k++)
			if (f->fmt.pix.pixelformat == formats[k])
				want = k;
		int keep = E.format;
		E.format = want;
		fill_fmt(f);
		if (req == VIDIOC_TRY_FMT)
			E.format = keep;
		return 0;
	}
	case VIDIOC_G_PARM:
	case VIDIOC_S_PARM: {
		struct v4l2_streamparm *p = arg;
		if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE)
			return EINVAL;
		memset(&p->parm, 0, sizeof p->parm);
		p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
		p->parm.capture.timeperframe.numerator = 1000;
		p->parm.capture.timeperframe.denominator = (uint32_t)lround(1000 / E.period);
		p->parm.capture.readbuffers = 0;
		return 0;
	}
	case VIDIOC_ENUMINPUT: {
		struct v4l2_input *in = arg;
		if (in->index > 0)
			return EINVAL;
		memset(in, 0, sizeof *in);
		snprintf((char *)in->name, sizeof in->name, "Condenser");
		in->type = V4L2_INPUT_TYPE_CAMERA;
		return 0;
	}
	case VIDIOC_G_INPUT: *(int *)arg = 0; return 0;
	case VIDIOC_S_INPUT: return *(int *)arg == 0 ? 0 : EINVAL;
	case VIDIOC_QUERYCTRL: {
		struct v4l2_queryctrl *q = arg;
		const struct ctrl *c = queried_ctrl(q->id, V4L2_CTRL_FLAG_NEXT_CTRL);
		if (!c)
			return EINVAL;
		memset(q, 0, sizeof *q);
		q->id = c->id;
		q->type = (enum v4l2_ctrl_type)c->type;
		snprintf((char *)q->name, sizeof q->name, "%s", c->name);
		q->minimum = c->min;
		q->maximum = c->max;
		q->step = c->step;
		q->default_value = c->def;
		return 0;
	}
	case VIDIOC_QUERY_EXT_CTRL: {
		struct v4l2_query_ext_ctrl *q = arg;
		const struct ctrl *c = queried_ctrl(
			q->id, V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND);
		if (!c)
			return EINVAL;
		memset(q, 0, sizeof *q);
		q->id = c->id;
		q->type = c->type;
		snprintf(q->name, sizeof q->name, "%s", c->name);
		q->minimum = c->min;
		q->maximum = c->max;
		q->step = (uint64_t)c->step;
		q->default_value = c->def;
		q->elem_size = 4;
		q->elems = 1;
		q->nr_of_dims = 0;
		return 0;
	}
	case VIDIOC_QUERYMENU: {
		struct v4l2_querymenu *m = arg;
		if (m->id != V4L2_CID_EXPOSURE_AUTO)
			return EINVAL;
		const char *name = m->index == V4L2_EXPOSURE_MANUAL   ? "Manual Mode"
			: m->index == V4L2_EXPOSURE_APERTURE_PRIORITY ? "Aperture Priority Mode"
								      : NULL;
		if (!name)
			return EINVAL;
		snprintf((char *)m->name, sizeof m->name, "%s", name);
		return 0;
	}
	case VIDIOC_G_CTRL: {
		struct v4l2_control *c = arg;
		return get_ctrl(c->id, &c->value) ? EINVAL : 0;
	}
	case VIDIOC_S_CTRL: {
		struct v4l2_control *c = arg;
		int rc = set_ctrl(c->id, c->value, 1);
		if (!rc)
			get_ctrl(c->id, &c->value);
		return rc;
	}
	case VIDIOC_G_EXT_CTRLS:
	case VIDIOC_S_EXT_CTRLS:
	case VIDIOC_TRY_EXT_CTRLS: {
		struct v4l2_ext_controls *x = arg;
		for (uint32_t k = 0; k < x->count; k++) {
			struct v4l2_ext_control *c = &x->controls[k];
			int v;
			if (get_ctrl(c->id, &v)) {
				x->error_idx = k;
				return EINVAL;
			}
			if (req == VIDIOC_G_EXT_CTRLS) {
				c->value = v;
			} else if (set_ctrl(c->id, c->value, 0)) {
				x->error_idx = k;
				return EINVAL;
			}
		}
		if (req == VIDIOC_S_EXT_CTRLS)
			for (uint32_t k = 0; k < x->count; k++)
				set_ctrl(x->controls[k].id, x->controls[k].value, 1);
		return 0;
	}
	case VIDIOC_REQBUFS: {
		struct v4l2_requestbuffers *r = arg;
		if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP)
			return EINVAL;
		if (E.streaming)
			return EBUSY;
		uint32_t n = r->count;
		if (n > MAX_BUFS)
			n = MAX_BUFS;
		if (n > 0 && n < 2)
			n = 2;
		for (int k = 0; k < E.nbuf; k++)
			if (E.buf[k].mem)
				real_munmap(E.buf[k].mem, E.buf[k].len);
		memset(E.buf, 0, sizeof E.buf);
		E.nbuf = (int)n;
		size_t page = (size_t)sysconf(_SC_PAGESIZE),
		       len = (sizeimage() + page - 1) / page * page;
		for (int k = 0; k < E.nbuf; k++) {
			struct buffer *b = &E.buf[k];
			b->mem = real_mmap(NULL, len, PROT_READ | PROT_WRITE,
				MAP_SHARED | MAP_ANONYMOUS, -1, 0);
			if (b->mem == MAP_FAILED)
				return ENOMEM;
			b->len = len;
			b->info.index = (uint32_t)k;
			b->info.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
			b->info.memory = V4L2_MEMORY_MMAP;
			b->info.length = (uint32_t)len;
			b->info.m.offset = (uint32_t)(k * len);
		}
		r->count = n;
		r->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
		return 0;
	}
	case VIDIOC_QUERYBUF:
	case VIDIOC_QBUF:
	case VIDIOC_DQBUF: {
		struct v4l2_buffer *b = arg;
		if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP)
			return EINVAL;
		if (req == VIDIOC_DQBUF)
			return EAGAIN; /* handled by the caller, which may block */
		if (b->index >= (uint32_t)E.nbuf)
			return EINVAL;
		struct buffer *x = &E.buf[b->index];
		if (req == VIDIOC_QBUF) {
			if (x->queued)
				return EINVAL;
			x->queued = 1;
			x->done = 0;
			E.qorder[b->index] = E.qcount++;
			resume();
		}
		*b = x->info;
		b->flags = (x->queued ? V4L2_BUF_FLAG_QUEUED : 0) |
			(x->done ? V4L2_BUF_FLAG_DONE : 0) | V4L2_BUF_FLAG_MAPPED |
			V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
		return 0;
	}
	case VIDIOC_STREAMON:
		if (*(int *)arg != V4L2_BUF_TYPE_VIDEO_CAPTURE || E.nbuf == 0)
			return EINVAL;
		if (!E.streaming) {
			E.streaming = 1;
			E.t0 = E.s_next = now();
			E.next = 0;
			E.held = 0;
		}
		return 0;
	case VIDIOC_STREAMOFF:
		if (*(int *)arg != V4L2_BUF_TYPE_VIDEO_CAPTURE)
			return EINVAL;
		E.streaming = 0;
		for (int k = 0; k < E.nbuf; k++)
			E.buf[k].queued = E.buf[k].done = 0;
		return 0;
	}
	logf_("v4l2emu: unknown ioctl 0x%lx\n", req);
	return ENOTTY;
}

/* DQBUF: the oldest completed buffer, waiting for one unless O_NONBLOCK */
static int
emu_dqbuf(int fd, struct v4l2_buffer *b)
{
	for (;;) {
		pthread_mutex_lock(&lock);
		if (E.gone) {
			pthread_mutex_unlock(&lock);
			return ENODEV;
		}
		if (!E.streaming) {
			pthread_mutex_unlock(&lock);
			return EINVAL;
		}
		advance();
		if (E.gone) {
			pthread_mutex_unlock(&lock);
			return ENODEV;
		}
		if (E.eio) {
			pthread_mutex_unlock(&lock);
			return EIO;
		}
		int best = -1;
		for (int k = 0; k < E.nbuf; k++)
			if (E.buf[k].done && (best < 0 || E.qorder[k] < E.qorder[best]))
				best = k;
		if (best >= 0) {
			struct buffer *x = &E.buf[best];
			x->done = 0;
			resume();
			*b = x->info;
			b->flags = (x->info.flags & ~V4L2_BUF_FLAG_DONE) | V4L2_BUF_FLAG_MAPPED;
			pthread_mutex_unlock(&lock);
			return 0;
		}
		double wait = next_ready() - now();
		pthread_mutex_unlock(&lock);
		if (fcntl(fd, F_GETFL) & O_NONBLOCK)
			return EAGAIN;
		if (wait == HUGE_VAL)
			wait = 3600; /* a stalled camera: a blocking read hangs, as real ones do */
		if (wait > 0) {
			struct timespec ts = { (time_t)wait, (long)((wait - floor(wait)) * 1e9) };
			if (real_ppoll(NULL, 0, &ts, NULL) < 0 && errno == EINTR)
				return EINTR;
		}
	}
}

/* ---- the intercepted calls ---- */

static int
emu_open(const char *path, int flags)
{
	pthread_mutex_lock(&lock);
	if (E.nfds == MAX_FDS) {
		pthread_mutex_unlock(&lock);
		errno = EMFILE;
		return -1;
	}
	if (E.gone) {
		pthread_mutex_unlock(&lock);
		errno = ENOENT;
		return -1;
	}
	int fd = real_open("/dev/null", O_RDWR | (flags & (O_NONBLOCK | O_CLOEXEC)));
	if (fd >= 0)
		E.fds[E.nfds++] = fd;
	pthread_mutex_unlock(&lock);
	(void)path;
	return fd;
}

static int
matches(const char *path)
{
	if (!path)
		return 0;
	if (!E.init_ok && environ)
		pthread_once(&conf_once, configure);
	return E.init_ok && strcmp(path, E.path) == 0;
}

static mode_t
mode_arg(int flags, va_list ap)
{
	return (flags & (O_CREAT | O_TMPFILE)) ? (mode_t)va_arg(ap, int) : 0;
}

/* every interposed open: the emulated device where path names it, else the
 * real open (at: openat with dirfd) */
static int
open_path(int at, int dirfd, const char *path, int flags, mode_t m)
{
	ensure_init();
	if (matches(path))
		return emu_open(path, flags);
	return at ? real_openat(dirfd, path, flags, m) : real_open(path, flags, m);
}

/* the mode argument of a variadic open, read as the real one reads it */
#define MODE_ARG(m)                      \
	mode_t m;                        \
	do {                             \
		va_list ap;              \
		va_start(ap, flags);     \
		m = mode_arg(flags, ap); \
		va_end(ap);              \
	} while (0)

int
open(const char *path, int flags, ...)
{
	MODE_ARG(m);
	return open_path(0, AT_FDCWD, path, flags, m);
}

int open64(const char *path, int flags, ...) __attribute__((alias("open")));

int
openat(int dirfd, const char *path, int flags, ...)
{
	MODE_ARG(m);
	return open_path(1, dirfd, path, flags, m);
}

int openat64(int dirfd, const char *path, int flags, ...) __attribute__((alias("openat")));

/* the fortified opens take no mode: they are never asked to create */
int
__open_2(const char *path, int flags)
{
	return open_path(0, AT_FDCWD, path, flags, 0);
}

int __open64_2(const char *path, int flags) __attribute__((alias("__open_2")));

int
__openat_2(int dirfd, const char *path, int flags)
{
	return open_path(1, dirfd, path, flags, 0);
}

int __openat64_2(int dirfd, const char *path, int flags) __attribute__((alias("__openat_2")));

/* stat: v4l2-ctl looks before it opens; the device is a character
 * device, major 81 like V4L2's */
static void
fake_stat(struct stat *st)
{
	memset(st, 0, sizeof *st);
	st->st_mode = S_IFCHR | 0660;
	st->st_rdev = (dev_t)((81u << 8) | 0);
	st->st_nlink = 1;
	st->st_blksize = 4096;
}

static int (*real_stat)(const char *, struct stat *);
static int (*real_lstat)(const char *, struct stat *);
static int (*real_fstatat)(int, const char *, struct stat *, int);
static int (*real_fstat)(int, struct stat *);

/* the real function of an interposed one, looked up at its first use (not
 * at init: the lookup itself may stat or open) */
#define LOOKUP(fn)                                         \
	do {                                               \
		if (!real_##fn)                            \
			real_##fn = dlsym(RTLD_NEXT, #fn); \
	} while (0)

/* stat of the emulated device where path names it (and it is not gone): 1 */
static int
emu_stat(const char *path, struct stat *st)
{
	ensure_init();
	if (!matches(path) || E.gone)
		return 0;
	fake_stat(st);
	return 1;
}

/* stat, lstat, fstatat: the emulated device's where path names it, else
 * the real call */
#define STAT_BY_PATH(fn, params, args)  \
	int fn params                   \
	{                               \
		if (emu_stat(path, st)) \
			return 0;       \
		LOOKUP(fn);             \
		return real_##fn args;  \
	}

STAT_BY_PATH(stat, (const char *path, struct stat *st), (path, st))

/* the 64 variants are the same functions: struct stat64 is struct stat on
 * the 64-bit targets the tests run on (the casts before said as much) */
int stat64(const char *path, struct stat64 *st) __attribute__((alias("stat")));

STAT_BY_PATH(lstat, (const char *path, struct stat *st), (path, st))

int lstat64(const char *path, struct stat64 *st) __attribute__((alias("lstat")));

STAT_BY_PATH(fstatat, (int dirfd, const char *path, struct stat *st, int flags),
	(dirfd, path, st, flags))

int fstatat64(int dirfd, const char *path, struct stat64 *st, int flags)
	__attribute__((alias("fstatat")));

int
fstat(int fd, struct stat *st)
{
	ensure_init();
	pthread_mutex_lock(&lock);
	int mine = is_emu_fd(fd);
	pthread_mutex_unlock(&lock);
	if (mine) {
		fake_stat(st);
		return 0;
	}
	LOOKUP(fstat);
	return real_fstat(fd, st);
}

int fstat64(int fd, struct stat64 *st) __attribute__((alias("fstat")));

/* v4l2-ctl learns the device's kind from sysfs (through an ifstream, so
 * fopen); the emulated device is a video node */
static const char uevent_path[] = "/sys/dev/char/81:0/uevent";
static const char uevent_text[] = "MAJOR=81\nMINOR=0\nDEVNAME=video0\n";
static FILE *(*real_fopen)(const char *, const char *);

/* a real descriptor (libstdc++ reads the FILE's fd directly) */
static FILE *
uevent_file(void)
{
	int fd = memfd_create("v4l2emu-uevent", MFD_CLOEXEC);
	if (fd < 0)
		return NULL;
	if (write(fd, uevent_text, sizeof uevent_text - 1) != (ssize_t)(sizeof uevent_text - 1) ||
		lseek(fd, 0, SEEK_SET) != 0) {
		real_close(fd);
		return NULL;
	}
	return fdopen(fd, "r");
}

static int
is_uevent(const char *path)
{
	ensure_init();
	return path && !strcmp(path, uevent_path);
}

FILE *
fopen(const char *path, const char *mode)
{
	if (is_uevent(path))
		return uevent_file();
	LOOKUP(fopen);
	return real_fopen(path, mode);
}

/* fopen64 is fopen on the 64-bit hosts mb runs on, as open64 is open */
FILE *fopen64(const char *path, const char *mode) __attribute__((alias("fopen")));

int
close(int fd)
{
	ensure_init();
	pthread_mutex_lock(&lock);
	for (int k = 0; k < E.nfds; k++)
		if (E.fds[k] == fd) {
			E.fds[k] = E.fds[--E.nfds];
			if (E.nfds == 0)
				E.streaming = 0;
			break;
		}
	pthread_mutex_unlock(&lock);
	return real_close(fd);
}

int
ioctl(int fd, unsigned long req, ...)
{
	ensure_init();
	va_list ap;
	va_start(ap, req);
	void *arg = va_arg(ap, void *);
	va_end(ap);
	pthread_mutex_lock(&lock);
	int mine = is_emu_fd(fd);
	pthread_mutex_unlock(&lock);
	if (!mine)
		return real_ioctl(fd, req, arg);
	int rc;
	if (req == VIDIOC_DQBUF) {
		struct v4l2_buffer *b = arg;
		if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP)
			rc = EINVAL;
		else
			rc = emu_dqbuf(fd, b);
	} else {
		pthread_mutex_lock(&lock);
		rc = emu_ioctl(fd, req, arg);
		pthread_mutex_unlock(&lock);
	}
	if (rc) {
		errno = rc;
		return -1;
	}
	return 0;
}

void *
mmap(void *addr, size_t len, int prot, int flags, int fd, off_t off)
{
	ensure_init();
	pthread_mutex_lock(&lock);
	if (is_emu_fd(fd)) {
		for (int k = 0; k < E.nbuf; k++)
			if ((off_t)E.buf[k].info.m.offset == off && len <= E.buf[k].len) {
				void *p = E.buf[k].mem;
				pthread_mutex_unlock(&lock);
				return p;
			}
		pthread_mutex_unlock(&lock);
		errno = EINVAL;
		return MAP_FAILED;
	}
	pthread_mutex_unlock(&lock);
	return real_mmap(addr, len, prot, flags, fd, off);
}

void *mmap64(void *addr, size_t len, int prot, int flags, int fd, off_t off)
	__attribute__((alias("mmap")));

int
munmap(void *addr, size_t len)
{
	ensure_init();
	pthread_mutex_lock(&lock);
	for (int k = 0; k < E.nbuf; k++)
		if (E.buf[k].mem == addr) {
			/* the buffer stays ours until the next REQBUFS */
			pthread_mutex_unlock(&lock);
			return 0;
		}
	pthread_mutex_unlock(&lock);
	return real_munmap(addr, len);
}

/* poll with emulated descriptors: the others go to the real ppoll, in
 * slices no longer than the time to the emulated camera's next frame */
static int
emu_poll(struct pollfd *fds, nfds_t n, const struct timespec *timeout, const sigset_t *mask)
{
	double deadline = timeout ? now() + timeout->tv_sec + timeout->tv_nsec * 1e-9 : HUGE_VAL;
	short *saved = malloc(n * sizeof *saved);
	int *ours = calloc(n, sizeof *ours);
	if ((n && !saved) || (n && !ours)) {
		free(saved);
		free(ours);
		errno = ENOMEM;
		return -1;
	}
	int any = 0;
	pthread_mutex_lock(&lock);
	for (nfds_t k = 0; k < n; k++)
		if (fds[k].fd >= 0 && is_emu_fd(fds[k].fd))
			ours[k] = 1, any = 1;
	pthread_mutex_unlock(&lock);
	if (!any) {
		free(saved);
		free(ours);
		return real_ppoll(fds, n, timeout, mask);
	}
	int *fdsave = malloc(n * sizeof *fdsave);
	int result;
	for (;;) {
		int ready = 0;
		pthread_mutex_lock(&lock);
		advance();
		short rev = 0;
		if (E.gone)
			rev = POLLERR | POLLHUP;
		else if (!E.streaming)
			rev = POLLERR;
		else if (have_done() || E.eio)
			rev = POLLIN | POLLRDNORM;
		double next = next_ready();
		pthread_mutex_unlock(&lock);
		for (nfds_t k = 0; k < n; k++)
			if (ours[k]) {
				fds[k].revents = (short)(rev & (fds[k].events | POLLERR | POLLHUP));
				if (fds[k].revents)
					ready++;
			}
		/* the real descriptors: wait at most until our next frame */
		double t = now(), until = ready ? t : fmin(deadline, next);
		if (until < t)
			until = t;
		double w = until - t;
		struct timespec ts = { (time_t)w, (long)((w - floor(w)) * 1e9) };
		for (nfds_t k = 0; k < n; k++) {
			fdsave[k] = fds[k].fd;
			if (ours[k])
				fds[k].fd = -1;
		}
		int rc = real_ppoll(fds, n, until == HUGE_VAL ? NULL : &ts, mask);
		int e = errno;
		for (nfds_t k = 0; k < n; k++) {
			fds[k].fd = fdsave[k];
		}
		if (rc < 0) {
			errno = e;
			result = -1;
			break;
		}
		for (nfds_t k = 0; k < n; k++)
			if (ours[k]) {
				/* real_ppoll cleared them (fd -1) */
				fds[k].revents = (short)(rev & (fds[k].events | POLLERR | POLLHUP));
			}
		if (rc + ready > 0) {
			result = rc + ready;
			break;
		}
		if (now() >= deadline) {
			result = 0;
			break;
		}
	}
	free(fdsave);
	free(saved);
	free(ours);
	return result;
}

int
poll(struct pollfd *fds, nfds_t n, int timeout)
{
	ensure_init();
	struct timespec ts = { timeout / 1000, (long)(timeout % 1000) * 1000000L };
	return emu_poll(fds, n, timeout < 0 ? NULL : &ts, NULL);
}

int
ppoll(struct pollfd *fds, nfds_t n, const struct timespec *ts, const sigset_t *mask)
{
	ensure_init();
	return emu_poll(fds, n, ts, mask);
}

static int
emu_select(
	int nfds, fd_set *r, fd_set *w, fd_set *x, const struct timespec *ts, const sigset_t *mask)
{
	struct pollfd pf[FD_SETSIZE];
	nfds_t n = 0;
	if (nfds > FD_SETSIZE)
		nfds = FD_SETSIZE;
	for (int fd = 0; fd < nfds; fd++) {
		short ev = 0;
		if (r && FD_ISSET(fd, r))
			ev |= POLLIN;
		if (w && FD_ISSET(fd, w))
			ev |= POLLOUT;
		if (x && FD_ISSET(fd, x))
			ev |= POLLPRI;
		if (ev)
			pf[n++] = (struct pollfd){ fd, ev, 0 };
	}
	int rc = emu_poll(pf, n, ts, mask);
	if (rc < 0)
		return rc;
	if (r)
		FD_ZERO(r);
	if (w)
		FD_ZERO(w);
	if (x)
		FD_ZERO(x);
	int count = 0;
	for (nfds_t k = 0; k < n; k++) {
		short re = pf[k].revents;
		if (re & POLLNVAL) {
			errno = EBADF;
			return -1;
		}
		if (r && (pf[k].events & POLLIN) && (re & (POLLIN | POLLHUP | POLLERR)))
			FD_SET(pf[k].fd, r), count++;
		if (w && (pf[k].events & POLLOUT) && (re & (POLLOUT | POLLERR)))
			FD_SET(pf[k].fd, w), count++;
		if (x && (pf[k].events & POLLPRI) && (re & POLLPRI))
			FD_SET(pf[k].fd, x), count++;
	}
	return count;
}

int
select(int nfds, fd_set *r, fd_set *w, fd_set *x, struct timeval *tv)
{
	ensure_init();
	struct timespec ts;
	if (tv)
		ts = (struct timespec){ tv->tv_sec, tv->tv_usec * 1000L };
	return emu_select(nfds, r, w, x, tv ? &ts : NULL, NULL);
}

int
pselect(int nfds, fd_set *r, fd_set *w, fd_set *x, const struct timespec *ts, const sigset_t *mask)
{
	ensure_init();
	return emu_select(nfds, r, w, x, ts, mask);
}
