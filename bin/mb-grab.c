/*
 * mb-grab - capture BRDF points with the condenser probe: a V4L2 camera and
 * six LEDs; per point, every LED at every exposure of the bracket, one
 * clean frame each (paper sec. 4.1).  Writes a frame stream
 * (formats/mbframe.5), a whole point at a time.
 */
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <pthread.h>
#include <linux/videodev2.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mb.h"
#include "probe/mb-capture.h"
#include "probe/mb-hdr.h"

static const char usage[] =
	"mb-grab [-d device] (-l leddev | --led-cmd cmd) [-e ms,ms...] [-L leds] [-n points] "
	"[-f GREY|Y16|YUYV|SBGGR8|SBGGR16] [-g gain] [-s settle_ms] [-w timeout_s] [-a ack_s] "
	"[-t | -T fifo | -U] [-q | -S] [-v]";

#define MAX_EXP 8
#define MAX_CONF (MB_DEVICE_MAX_LEDS_GRAB * MAX_EXP)
#define MB_DEVICE_MAX_LEDS_GRAB 16
#define MAX_RETRIES 20

enum trigger { T_SUSTAINED, T_KEYS, T_FIFO, T_SIGNAL };
static const char *const trigger_names[] = { "sustained", "keys", "fifo", "signal" };

struct options {
	const char *device, *leddev, *ledcmd, *format, *fifo;
	double exposures[MAX_EXP];
	int nexp, nleds, gain, status, verbose;
	long npoints;
	double settle, timeout, ack;
	enum trigger trigger;
};

struct conf {
	int led, exp;
};

/*
 * Points go to standard output through a writer thread and a queue of
 * QUEUE_POINTS whole points, so that a consumer slower than the probe for a
 * moment (mb-ndf fitting behind mb-hdr and mb-refl in one pipe) holds up
 * neither the camera's buffers nor the LEDs: frames are dequeued on time
 * and none is lost.  The queue is bounded (32 points, about 60 MB at
 * 320x240); only a consumer slower on average than the probe makes mb-grab
 * wait, and then it says so.
 */
#define QUEUE_POINTS 32

struct queue {
	pthread_t thread;
	pthread_mutex_t mu;
	pthread_cond_t cv;
	unsigned char **slot; /* QUEUE_POINTS x nconf records */
	int head, count, done, error, errnum;
	long waits; /* times the queue was full */
};

struct grab {
	const struct options *o;
	struct mb_v4l2 cam;
	struct mb_leds *leds;
	int nleds, bits;
	double exposure[MAX_EXP]; /* as set on the device */
	int cur_led, cur_exp;     /* -1: unknown */
	struct mbs_header hdr;
	struct mbs_writer *w;
	struct mb_framestream f;
	size_t npix;
	unsigned char **recs; /* one record per configuration */
	int nconf;
	struct queue q;
	/* sequence bookkeeping */
	int have_seq;
	uint32_t last_seq;
	/* figures */
	long points, kept, discarded, dropped, recaptured, seen;
	double t_start, t_status;
	double saturated;
	/* triggers */
	int trig_fd;
	char line[256];
	size_t have;
	long pending;
	int trig_end;
};

static volatile sig_atomic_t stop_requested, usr1_count;

static void
on_stop(int sig)
{
	(void)sig;
	stop_requested = 1;
}
static void
on_usr1(int sig)
{
	(void)sig;
	usr1_count++;
}

/* Fatal errors after the stream began: complete points are written and
 * flushed already; switch the LEDs off if we can, then the one-line
 * message and exit 1. */
static _Noreturn void __attribute__((format(printf, 2, 3)))
fail(struct grab *g, const char *fmt, ...)
{
	char msg[512], err[256];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(msg, sizeof msg, fmt, ap);
	va_end(ap);
	if (g->leds)
		mb_leds_set(g->leds, -1, err, sizeof err);
	if (g->o->status == 1 || (g->o->status < 0 && isatty(2)))
		fputc('\n', stderr);
	mb_die("%s", msg);
}

static void
set_led(struct grab *g, int led)
{
	char err[256];
	if (mb_leds_set(g->leds, led, err, sizeof err))
		fail(g, "%s", err);
	g->cur_led = led;
}

/* the samples of one frame, as the stream stores them */
static void
convert(struct grab *g, const struct mb_v4l2_frame *fr, unsigned char *rec)
{
	const struct mb_v4l2 *c = &g->cam;
	unsigned char *out = rec + g->f.pixels->offset;
	size_t sat = 0;
	unsigned top = (1u << g->bits) - 1;
	for (int j = 0; j < c->height; j++) {
		const unsigned char *row = fr->data + (size_t)j * c->bytesperline;
		for (int i = 0; i < c->width; i++) {
			unsigned v;
			switch (c->fourcc) {
			case V4L2_PIX_FMT_Y16:
			case V4L2_PIX_FMT_SBGGR16:
				v = row[2 * i] | (unsigned)row[2 * i + 1] << 8;
				break;
			case V4L2_PIX_FMT_YUYV: v = row[2 * i]; break;
			default: v = row[i]; break;
			}
			sat += v >= top;
			size_t p = (size_t)j * c->width + i;
			out[2 * p] = (unsigned char)(v & 0xff);
			out[2 * p + 1] = (unsigned char)(v >> 8);
		}
	}
	g->saturated += (double)sat / g->npix;
}

static void
status_line(struct grab *g, int final)
{
	if (!(g->o->status == 1 || (g->o->status < 0 && isatty(2))))
		return;
	double t = mb_monotonic();
	if (!final && t - g->t_status < 0.25)
		return;
	g->t_status = t;
	double el = t - g->t_start;
	fprintf(stderr,
		"\rmb-grab: %ld points  %.1f frames/s  %.2f%% saturated  %ld dropped\033[K%s",
		g->points, el > 0 ? g->seen / el : 0, g->kept ? 100 * g->saturated / g->kept : 0,
		g->dropped, final ? "\n" : "");
	fflush(stderr);
}

/* one frame from the camera; dies on a stall or a device error */
static int
next_frame(struct grab *g, struct mb_v4l2_frame *fr, int extra_fd)
{
	for (;;) {
		int rc = mb_v4l2_dequeue(&g->cam, g->o->timeout, extra_fd, fr);
		if (rc == 1) {
			g->seen++;
			return 1;
		}
		if (rc == 2)
			return 2;
		if (rc == -2) {
			if (extra_fd == -2)
				return -2;
			if (g->o->trigger == T_SIGNAL && usr1_count)
				return -2;
			if (stop_requested && extra_fd != -1)
				return -2;
			continue;
		}
		if (rc == 0)
			fail(g, "%s: no frame within %g s (stalled camera)", g->o->device,
				g->o->timeout);
		if (errno == ENODEV || errno == ENXIO || errno == EBADF)
			fail(g, "%s: the device vanished", g->o->device);
		fail(g, "%s: VIDIOC_DQBUF: %s", g->o->device, strerror(errno));
	}
}

/* The point's configurations: LEDs in turn, the bracket snaking so that
 * consecutive configurations share the exposure; odd points run backwards,
 * so that a point starts where the last one ended. */
static void
plan(const struct grab *g, long p, struct conf *cf)
{
	int n = 0;
	for (int k = 0; k < g->nleds; k++) {
		int led = p % 2 ? g->nleds - 1 - k : k;
		for (int e = 0; e < g->o->nexp; e++) {
			int idx = (p * g->nleds + k) % 2 ? g->o->nexp - 1 - e : e;
			cf[n++] = (struct conf){ led, idx };
		}
	}
}

/*
 * One point.  A frame is kept for a configuration only when its exposure
 * began (its V4L2 start-of-exposure timestamp) at least `settle` after the
 * last change was complete: the LED controller's acknowledgement, the
 * exposure ioctl's return, the mark.  Frames exposed while something
 * changed are therefore never kept.  A gap in the sequence numbers means
 * frames were lost: the point is taken again.  Returns 0, or 1 to retry.
 */
static int
capture_point(struct grab *g, long p)
{
	struct conf cf[MAX_CONF];
	char err[256];
	plan(g, p, cf);
	if (mb_leds_mark(g->leds, p, err, sizeof err))
		fail(g, "%s", err);
	double t_change = mb_monotonic();
	g->have_seq = 0;
	for (int k = 0; k < g->nconf; k++) {
		if (cf[k].led != g->cur_led) {
			set_led(g, cf[k].led);
			t_change = mb_monotonic();
		}
		if (cf[k].exp != g->cur_exp) {
			mb_v4l2_set_exposure(&g->cam, g->exposure[cf[k].exp]);
			g->cur_exp = cf[k].exp;
			t_change = mb_monotonic();
		}
		for (;;) {
			struct mb_v4l2_frame fr;
			next_frame(g, &fr, -1);
			if (g->have_seq && fr.sequence != (uint32_t)(g->last_seq + 1)) {
				g->dropped += (long)(uint32_t)(fr.sequence - g->last_seq - 1);
				g->last_seq = fr.sequence;
				mb_v4l2_requeue(&g->cam, &fr);
				g->recaptured++;
				return 1;
			}
			g->have_seq = 1;
			g->last_seq = fr.sequence;
			if (fr.timestamp >= t_change + g->o->settle) {
				unsigned char *rec = g->recs[k];
				int64_t v = p;
				mbs_put_i64(g->f.point, rec, &v);
				v = cf[k].led;
				mbs_put_i64(g->f.led, rec, &v);
				mbs_put_f64(g->f.exposure, rec, &g->exposure[cf[k].exp]);
				mbs_put_f64(g->f.timestamp, rec, &fr.timestamp);
				v = fr.sequence;
				mbs_put_i64(g->f.sequence, rec, &v);
				convert(g, &fr, rec);
				mb_v4l2_requeue(&g->cam, &fr);
				g->kept++;
				break;
			}
			g->discarded++;
			mb_v4l2_requeue(&g->cam, &fr);
		}
	}
	return 0;
}

static void *
writer(void *arg)
{
	struct grab *g = arg;
	struct queue *q = &g->q;
	size_t rs = g->hdr.record_size;
	pthread_mutex_lock(&q->mu);
	for (;;) {
		while (!q->count && !q->done)
			pthread_cond_wait(&q->cv, &q->mu);
		if (!q->count)
			break;
		unsigned char *pt = q->slot[q->head];
		pthread_mutex_unlock(&q->mu);
		int bad = 0;
		for (int k = 0; k < g->nconf && !bad; k++)
			bad = fwrite(pt + k * rs, 1, rs, g->w->fp) != rs;
		if (!bad)
			bad = fflush(g->w->fp) != 0;
		pthread_mutex_lock(&q->mu);
		if (bad) {
			q->error = 1;
			q->errnum = errno;
			q->count = 0;
			pthread_cond_broadcast(&q->cv);
			break;
		}
		q->head = (q->head + 1) % QUEUE_POINTS;
		q->count--;
		pthread_cond_broadcast(&q->cv);
	}
	pthread_mutex_unlock(&q->mu);
	return NULL;
}

static void
queue_start(struct grab *g)
{
	struct queue *q = &g->q;
	q->slot = mb_mallocarray(QUEUE_POINTS, sizeof *q->slot);
	for (int i = 0; i < QUEUE_POINTS; i++)
		q->slot[i] = mb_mallocarray((size_t)g->nconf, g->hdr.record_size);
	pthread_mutex_init(&q->mu, NULL);
	pthread_cond_init(&q->cv, NULL);
	if (pthread_create(&q->thread, NULL, writer, g))
		fail(g, "cannot start the writer thread");
}

/* waits for the queue to drain and the thread to end */
static void
queue_stop(struct grab *g)
{
	struct queue *q = &g->q;
	pthread_mutex_lock(&q->mu);
	q->done = 1;
	pthread_cond_broadcast(&q->cv);
	pthread_mutex_unlock(&q->mu);
	pthread_join(q->thread, NULL);
	if (q->error)
		fail(g, "stdout: write error: %s", strerror(q->errnum));
	for (int i = 0; i < QUEUE_POINTS; i++)
		free(q->slot[i]);
	free(q->slot);
	if (q->waits)
		mb_warn("the consumer was slower than the probe: %ld times the %d points "
			"queued had to be written first",
			q->waits, QUEUE_POINTS);
}

static void
write_point(struct grab *g)
{
	struct queue *q = &g->q;
	size_t rs = g->hdr.record_size;
	pthread_mutex_lock(&q->mu);
	if (q->count == QUEUE_POINTS)
		q->waits++;
	while (q->count == QUEUE_POINTS && !q->error)
		pthread_cond_wait(&q->cv, &q->mu);
	if (q->error) {
		int e = q->errnum;
		pthread_mutex_unlock(&q->mu);
		fail(g, "stdout: write error: %s", strerror(e));
	}
	unsigned char *pt = q->slot[(q->head + q->count) % QUEUE_POINTS];
	pthread_mutex_unlock(&q->mu);
	for (int k = 0; k < g->nconf; k++)
		memcpy(pt + k * rs, g->recs[k], rs);
	pthread_mutex_lock(&q->mu);
	q->count++;
	g->w->written += g->nconf;
	pthread_cond_broadcast(&q->cv);
	pthread_mutex_unlock(&q->mu);
	g->points++;
}

/* triggered modes: lines on stdin or the FIFO, or SIGUSR1; frames keep
 * flowing (and are given back) while we wait.  1: capture, 0: end.  Lines
 * before a q are points however the reads split them ("\n\nq\n" in one
 * read is two points, as it is in three). */
static int
wait_trigger(struct grab *g)
{
	for (;;) {
		if (stop_requested)
			return 0;
		if (g->o->trigger == T_SIGNAL && usr1_count > 0) {
			usr1_count--;
			return 1;
		}
		if (g->pending > 0) {
			g->pending--;
			return 1;
		}
		if (g->trig_end)
			return 0;
		struct mb_v4l2_frame fr;
		int rc = next_frame(g, &fr, g->o->trigger == T_SIGNAL ? -2 : g->trig_fd);
		if (rc == 1) {
			mb_v4l2_requeue(&g->cam, &fr);
			continue;
		}
		if (rc != 2)
			continue;
		ssize_t got = read(g->trig_fd, g->line + g->have, sizeof g->line - 1 - g->have);
		if (got < 0 && (errno == EAGAIN || errno == EINTR))
			continue;
		if (got <= 0) {
			g->trig_end = 1; /* EOF on stdin */
			continue;
		}
		g->have += (size_t)got;
		g->line[g->have] = 0;
		char *nl;
		while ((nl = strchr(g->line, '\n'))) {
			*nl = 0;
			if (!strcmp(g->line, "q") || !strcmp(g->line, "quit"))
				g->trig_end = 1;
			else if (!g->trig_end)
				g->pending++;
			memmove(g->line, nl + 1, strlen(nl + 1) + 1);
			g->have = strlen(g->line);
		}
		if (g->have == sizeof g->line - 1)
			g->have = 0;
	}
}

static void
setup(struct grab *g)
{
	const struct options *o = g->o;
	uint32_t fourcc = mb_v4l2_fourcc(o->format);
	if (o->leddev)
		g->leds = mb_leds_open_serial(o->leddev, o->ack);
	else
		g->leds = mb_leds_open_cmd(o->ledcmd, o->ack);
	g->nleds = o->nleds ? o->nleds : mb_leds_count(g->leds) ? mb_leds_count(g->leds) : 6;
	if (mb_leds_count(g->leds) && g->nleds > mb_leds_count(g->leds))
		mb_die("%s: the controller has %d LEDs, not %d", o->leddev, mb_leds_count(g->leds),
			g->nleds);
	if (g->nleds > MB_DEVICE_MAX_LEDS_GRAB)
		mb_die("at most %d LEDs", MB_DEVICE_MAX_LEDS_GRAB);
	mb_v4l2_open(&g->cam, o->device, fourcc, 0, 0);
	g->bits = fourcc == V4L2_PIX_FMT_Y16 || fourcc == V4L2_PIX_FMT_SBGGR16 ? 16 : 8;
	if (o->gain >= 0)
		mb_v4l2_set_gain(&g->cam, o->gain);
	for (int e = 0; e < o->nexp; e++) {
		g->exposure[e] = mb_v4l2_set_exposure(&g->cam, o->exposures[e]);
		for (int k = 0; k < e; k++)
			if (g->exposure[k] == g->exposure[e])
				mb_die("%s: exposures %g and %g ms are the same on this device (%g "
				       "ms)",
					o->device, o->exposures[k] * 1e3, o->exposures[e] * 1e3,
					g->exposure[e] * 1e3);
	}
	g->cur_exp = o->nexp - 1;
	g->cur_led = -2;
	g->nconf = g->nleds * o->nexp;

	mbs_header_init(&g->hdr);
	mbs_history(&g->hdr, mb_cmdline());
	mbs_set(&g->hdr, "DEVICE", "%s", o->device);
	mbs_set(&g->hdr, "CARD", "%s", g->cam.card[0] ? g->cam.card : "unknown");
	mbs_set(&g->hdr, "PIXEL_FORMAT", "%s", o->format);
	if (fourcc == V4L2_PIX_FMT_SBGGR8 || fourcc == V4L2_PIX_FMT_SBGGR16)
		mbs_set(&g->hdr, "BAYER", "BGGR");
	mbs_set(&g->hdr, "LEDS", "%d", g->nleds);
	char buf[256] = "";
	for (int e = 0; e < o->nexp; e++)
		snprintf(buf + strlen(buf), sizeof buf - strlen(buf), "%s%.9g", e ? "," : "",
			g->exposure[e]);
	mbs_set(&g->hdr, "EXPOSURES", "%s", buf);
	int gain = mb_v4l2_get_gain(&g->cam);
	if (gain >= 0)
		mbs_set(&g->hdr, "GAIN", "%d", gain);
	if (g->cam.period > 0)
		mbs_set(&g->hdr, "FRAME_PERIOD", "%.9g", g->cam.period);
	mbs_set(&g->hdr, "SETTLE", "%.9g", o->settle);
	mbs_set(&g->hdr, "TRIGGER", "%s", trigger_names[o->trigger]);
	mb_framestream_header(&g->hdr, g->cam.width, g->cam.height, g->bits);
	g->hdr.count = -1;
	mb_framestream_find(&g->f, &g->hdr, "mb-grab");
	g->npix = g->f.npix;
	g->recs = mb_mallocarray((size_t)g->nconf, sizeof *g->recs);
	for (int k = 0; k < g->nconf; k++)
		g->recs[k] = mb_calloc(1, g->hdr.record_size);
	g->w = mbs_create(NULL, &g->hdr);
	if (fflush(stdout))
		mb_die("stdout: write error:");

	g->trig_fd = -1;
	if (o->trigger == T_KEYS) {
		g->trig_fd = 0;
		if (isatty(0))
			fprintf(stderr,
				"mb-grab: Enter captures a point, q or end of file stops\n");
	} else if (o->trigger == T_FIFO) {
		/* read-write, so that writers may come and go without an EOF */
		g->trig_fd = open(o->fifo, O_RDWR | O_NONBLOCK | O_CLOEXEC);
		if (g->trig_fd < 0)
			mb_die("%s:", o->fifo);
	}
	if (g->trig_fd >= 0)
		fcntl(g->trig_fd, F_SETFL, fcntl(g->trig_fd, F_GETFL) | O_NONBLOCK);
}

static void
parse_options(int argc, char **argv, struct options *o)
{
	static const struct option longopts[] = { { "led-cmd", required_argument, NULL, 'C' },
		{ NULL, 0, NULL, 0 } };
	int c;

	*o = (struct options){ .device = "/dev/video0",
		.format = "GREY",
		.nexp = 2,
		.exposures = { 0.004, 0.0005 },
		.gain = -1,
		.status = -1,
		.settle = 1.5e-3,
		.timeout = 1,
		.ack = 0.5 };
	while ((c = getopt_long(argc, argv, "d:l:C:e:L:n:f:g:s:w:a:tT:UqSv", longopts, NULL)) !=
		-1) {
		switch (c) {
		case 'd': o->device = optarg; break;
		case 'l': o->leddev = optarg; break;
		case 'C': o->ledcmd = optarg; break;
		case 'e':
			o->nexp = mb_opt_reals(optarg, o->exposures, MAX_EXP, 0.001, 10000, "-e");
			for (int e = 0; e < o->nexp; e++)
				o->exposures[e] *= 1e-3;
			break;
		case 'L':
			o->nleds = (int)mb_opt_int(optarg, 1, MB_DEVICE_MAX_LEDS_GRAB, "-L");
			break;
		case 'n': o->npoints = (long)mb_opt_int(optarg, 0, 1L << 40, "-n"); break;
		case 'f': o->format = optarg; break;
		case 'g': o->gain = (int)mb_opt_int(optarg, 0, 1 << 20, "-g"); break;
		case 's': o->settle = mb_opt_real(optarg, 0, 1000, "-s") * 1e-3; break;
		case 'w': o->timeout = mb_opt_real(optarg, 0.01, 3600, "-w"); break;
		case 'a': o->ack = mb_opt_real(optarg, 0.001, 60, "-a"); break;
		case 't': o->trigger = T_KEYS; break;
		case 'T':
			o->trigger = T_FIFO;
			o->fifo = optarg;
			break;
		case 'U': o->trigger = T_SIGNAL; break;
		case 'q': o->status = 0; break;
		case 'S': o->status = 1; break;
		case 'v': o->verbose = 1; break;
		default: mb_usage();
		}
	}
	mb_operands(argc, argv, 0, 0, NULL, NULL);
	if (!o->leddev == !o->ledcmd)
		mb_usage_error("give one of -l leddev and --led-cmd cmd");
	if (!mb_v4l2_fourcc(o->format))
		mb_usage_error("-f: unknown pixel format '%s' (GREY, Y16, YUYV, SBGGR8, SBGGR16)",
			o->format);
	int ntrig = 0;
	for (int k = 1; k < argc; k++)
		ntrig += !strcmp(argv[k], "-t") || !strcmp(argv[k], "-T") || !strcmp(argv[k], "-U");
	if (ntrig > 1)
		mb_usage_error("-t, -T and -U conflict");
}

/* SIGINT and SIGTERM stop after the point in progress, SIGUSR1 is the -U
 * trigger, and a closed pipe is a write error rather than a death */
static void
catch_signals(void)
{
	struct sigaction sa;
	memset(&sa, 0, sizeof sa);
	sa.sa_handler = on_stop; /* no SA_RESTART: a wait returns EINTR */
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	sa.sa_handler = on_usr1;
	sigaction(SIGUSR1, &sa, NULL);
	signal(SIGPIPE, SIG_IGN);
}

/* points until -n, a stop or the end of the triggers */
static void
capture(struct grab *g)
{
	setup(g);
	/* the header is out (mbs_create); records go through the queue */
	if (fflush(stdout))
		fail(g, "stdout: write error: %s", strerror(errno));
	queue_start(g);
	mb_v4l2_start(&g->cam);
	g->t_start = g->t_status = mb_monotonic();
	for (long p = 0; !g->o->npoints || p < g->o->npoints; p++) {
		if (stop_requested)
			break;
		if (g->o->trigger != T_SUSTAINED && !wait_trigger(g))
			break;
		int tries = 0;
		while (capture_point(g, p))
			if (++tries == MAX_RETRIES)
				fail(g, "%s: point %ld: frames lost %d times in a row",
					g->o->device, p, tries);
		write_point(g);
		status_line(g, 0);
	}
	status_line(g, 1);
	double el = mb_monotonic() - g->t_start;
	char err[256];
	if (mb_leds_set(g->leds, -1, err, sizeof err))
		mb_warn("%s", err);
	mb_v4l2_stop(&g->cam);
	queue_stop(g);
	mbs_finish(g->w);
	if (g->o->verbose)
		fprintf(stderr,
			"mb-grab: %ld points in %.3f s (%.2f points/s), %ld frames kept, "
			"%ld discarded, %ld dropped, %ld points re-captured\n",
			g->points, el, el > 0 ? g->points / el : 0, g->kept, g->discarded,
			g->dropped, g->recaptured);
}

static void
grab_free(struct grab *g)
{
	for (int k = 0; k < g->nconf; k++)
		free(g->recs[k]);
	free(g->recs);
	mb_leds_close(g->leds);
	mbs_header_free(&g->hdr);
}

int
main(int argc, char **argv)
{
	struct options o;

	mb_init(argc, argv, usage);
	parse_options(argc, argv, &o);
	catch_signals();
	struct grab g = { .o = &o };
	capture(&g);
	grab_free(&g);
	return 0;
}
