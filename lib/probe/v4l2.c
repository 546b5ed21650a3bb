/*
 * v4l2.c - a V4L2 capture device through plain ioctls and mmap streaming
 * (mb-capture.h).
 */
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <math.h>
#include <poll.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include "core/mb-core.h"
#include "probe/mb-capture.h"

double
mb_monotonic(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int
xioctl(int fd, unsigned long req, void *arg)
{
	int rc;
	do
		rc = ioctl(fd, req, arg);
	while (rc < 0 && errno == EINTR);
	return rc;
}

uint32_t
mb_v4l2_fourcc(const char *name)
{
	if (!strcmp(name, "GREY"))
		return V4L2_PIX_FMT_GREY;
	if (!strcmp(name, "Y16"))
		return V4L2_PIX_FMT_Y16;
	if (!strcmp(name, "YUYV"))
		return V4L2_PIX_FMT_YUYV;
	if (!strcmp(name, "SBGGR8"))
		return V4L2_PIX_FMT_SBGGR8;
	if (!strcmp(name, "SBGGR16"))
		return V4L2_PIX_FMT_SBGGR16;
	return 0;
}

void
mb_v4l2_open(struct mb_v4l2 *c, const char *path, uint32_t fourcc, int width, int height)
{
	memset(c, 0, sizeof *c);
	c->path = path;
	c->fd = open(path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
	if (c->fd < 0)
		mb_die("%s:", path);
	struct v4l2_capability cap;
	memset(&cap, 0, sizeof cap);
	if (xioctl(c->fd, VIDIOC_QUERYCAP, &cap))
		mb_die("%s: not a V4L2 device (VIDIOC_QUERYCAP):", path);
	uint32_t caps = cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps
								: cap.capabilities;
	if (!(caps & V4L2_CAP_VIDEO_CAPTURE))
		mb_die("%s: not a video capture device", path);
	if (!(caps & V4L2_CAP_STREAMING))
		mb_die("%s: does not support streaming I/O", path);
	snprintf(c->driver, sizeof c->driver, "%s", (const char *)cap.driver);
	snprintf(c->card, sizeof c->card, "%s", (const char *)cap.card);

	struct v4l2_format f;
	memset(&f, 0, sizeof f);
	f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (xioctl(c->fd, VIDIOC_G_FMT, &f))
		mb_die("%s: VIDIOC_G_FMT:", path);
	f.fmt.pix.pixelformat = fourcc;
	if (width > 0) {
		f.fmt.pix.width = (uint32_t)width;
		f.fmt.pix.height = (uint32_t)height;
	}
	f.fmt.pix.field = V4L2_FIELD_NONE;
	if (xioctl(c->fd, VIDIOC_S_FMT, &f))
		mb_die("%s: VIDIOC_S_FMT:", path);
	if (f.fmt.pix.pixelformat != fourcc)
		mb_die("%s: the device does not offer the pixel format %.4s", path,
			(const char *)&fourcc);
	if (width > 0 &&
		(f.fmt.pix.width != (uint32_t)width || f.fmt.pix.height != (uint32_t)height))
		mb_die("%s: the device gives %ux%u, not %dx%d", path, f.fmt.pix.width,
			f.fmt.pix.height, width, height);
	c->fourcc = fourcc;
	c->width = (int)f.fmt.pix.width;
	c->height = (int)f.fmt.pix.height;
	c->bytesperline = (int)f.fmt.pix.bytesperline;
	c->sizeimage = f.fmt.pix.sizeimage;
	int bpp = fourcc == V4L2_PIX_FMT_Y16 || fourcc == V4L2_PIX_FMT_YUYV ||
			fourcc == V4L2_PIX_FMT_SBGGR16
		? 2
		: 1;
	if (c->bytesperline < c->width * bpp || c->sizeimage < (size_t)c->bytesperline * c->height)
		mb_die("%s: inconsistent format (bytesperline %d, sizeimage %zu)", path,
			c->bytesperline, c->sizeimage);

	struct v4l2_streamparm p;
	memset(&p, 0, sizeof p);
	p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (!xioctl(c->fd, VIDIOC_G_PARM, &p) && p.parm.capture.timeperframe.denominator)
		c->period = (double)p.parm.capture.timeperframe.numerator /
			p.parm.capture.timeperframe.denominator;

	struct v4l2_queryctrl q;
	memset(&q, 0, sizeof q);
	q.id = V4L2_CID_EXPOSURE_ABSOLUTE;
	if (xioctl(c->fd, VIDIOC_QUERYCTRL, &q) || (q.flags & V4L2_CTRL_FLAG_DISABLED))
		mb_die("%s: no manual exposure control (V4L2_CID_EXPOSURE_ABSOLUTE)", path);
	c->exp_min = q.minimum;
	c->exp_max = q.maximum;
	struct v4l2_control ctl = { V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL };
	if (xioctl(c->fd, VIDIOC_S_CTRL, &ctl) && errno != EINVAL && errno != ENOTTY)
		mb_die("%s: cannot select manual exposure:", path);
}

double
mb_v4l2_set_exposure(struct mb_v4l2 *c, double seconds)
{
	long units = lround(seconds * 1e4);
	if (units < c->exp_min)
		units = c->exp_min;
	if (units > c->exp_max)
		units = c->exp_max;
	struct v4l2_control ctl = { V4L2_CID_EXPOSURE_ABSOLUTE, (int32_t)units };
	if (xioctl(c->fd, VIDIOC_S_CTRL, &ctl))
		mb_die("%s: cannot set the exposure:", c->path);
	return ctl.value * 1e-4;
}

void
mb_v4l2_set_gain(struct mb_v4l2 *c, int gain)
{
	struct v4l2_control ctl = { V4L2_CID_GAIN, gain };
	if (xioctl(c->fd, VIDIOC_S_CTRL, &ctl))
		mb_die("%s: cannot set the gain:", c->path);
}

int
mb_v4l2_get_gain(struct mb_v4l2 *c)
{
	struct v4l2_control ctl = { V4L2_CID_GAIN, 0 };
	return xioctl(c->fd, VIDIOC_G_CTRL, &ctl) ? -1 : ctl.value;
}

void
mb_v4l2_start(struct mb_v4l2 *c)
{
	struct v4l2_requestbuffers rb;
	memset(&rb, 0, sizeof rb);
	rb.count = MB_V4L2_BUFFERS;
	rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	rb.memory = V4L2_MEMORY_MMAP;
	if (xioctl(c->fd, VIDIOC_REQBUFS, &rb))
		mb_die("%s: VIDIOC_REQBUFS:", c->path);
	if (rb.count < 2)
		mb_die("%s: only %u buffers", c->path, rb.count);
	c->nbuf = rb.count > MB_V4L2_BUFFERS ? MB_V4L2_BUFFERS : (int)rb.count;
	for (int k = 0; k < c->nbuf; k++) {
		struct v4l2_buffer b;
		memset(&b, 0, sizeof b);
		b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		b.memory = V4L2_MEMORY_MMAP;
		b.index = (uint32_t)k;
		if (xioctl(c->fd, VIDIOC_QUERYBUF, &b))
			mb_die("%s: VIDIOC_QUERYBUF:", c->path);
		c->len[k] = b.length;
		c->mem[k] = mmap(
			NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, c->fd, b.m.offset);
		if (c->mem[k] == MAP_FAILED)
			mb_die("%s: mmap:", c->path);
		if (xioctl(c->fd, VIDIOC_QBUF, &b))
			mb_die("%s: VIDIOC_QBUF:", c->path);
	}
	int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (xioctl(c->fd, VIDIOC_STREAMON, &type))
		mb_die("%s: VIDIOC_STREAMON:", c->path);
	c->streaming = 1;
}

void
mb_v4l2_stop(struct mb_v4l2 *c)
{
	if (c->fd < 0)
		return;
	if (c->streaming) {
		int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		xioctl(c->fd, VIDIOC_STREAMOFF, &type); /* best effort: it may have vanished */
		c->streaming = 0;
	}
	for (int k = 0; k < c->nbuf; k++)
		if (c->mem[k] && c->mem[k] != MAP_FAILED)
			munmap(c->mem[k], c->len[k]);
	c->nbuf = 0;
	close(c->fd);
	c->fd = -1;
}

int
mb_v4l2_dequeue(struct mb_v4l2 *c, double timeout, int extra_fd, struct mb_v4l2_frame *f)
{
	double deadline = mb_monotonic() + timeout;
	for (;;) {
		struct v4l2_buffer b;
		memset(&b, 0, sizeof b);
		b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		b.memory = V4L2_MEMORY_MMAP;
		if (ioctl(c->fd, VIDIOC_DQBUF, &b) == 0) {
			if (b.index >= (uint32_t)c->nbuf) {
				errno = EINVAL;
				return -1;
			}
			f->index = (int)b.index;
			f->data = c->mem[b.index];
			f->bytes = b.bytesused;
			f->sequence = b.sequence;
			double ts = b.timestamp.tv_sec + b.timestamp.tv_usec * 1e-6;
			int mono = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) ==
				V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
			int soe = (b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) ==
				V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
			if (!mono) {
				/* no usable clock: assume the frame began one period
				 * before it was handed over (conservative) */
				ts = mb_monotonic() - 2 * (c->period > 0 ? c->period : 0.05);
			} else if (!soe) {
				/* end of frame: its exposure began about a period earlier */
				ts -= c->period > 0 ? c->period : 0.05;
			}
			f->timestamp = ts;
			f->ts_exact = mono && soe;
			return 1;
		}
		if (errno == EINTR)
			return -2;
		if (errno != EAGAIN)
			return -1;
		double left = deadline - mb_monotonic();
		if (left <= 0)
			return 0;
		struct pollfd pf[2] = { { c->fd, POLLIN, 0 }, { extra_fd, POLLIN, 0 } };
		int rc = poll(pf, extra_fd >= 0 ? 2 : 1, (int)ceil(left * 1000));
		if (rc < 0) {
			if (errno == EINTR)
				return -2;
			return -1;
		}
		if (extra_fd >= 0 && (pf[1].revents & (POLLIN | POLLHUP)))
			return 2;
		if (pf[0].revents & (POLLERR | POLLHUP | POLLNVAL)) {
			/* DQBUF tells what happened (ENODEV, EIO) */
			memset(&b, 0, sizeof b);
			b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
			b.memory = V4L2_MEMORY_MMAP;
			if (ioctl(c->fd, VIDIOC_DQBUF, &b) == 0) {
				/* a frame after all: give it back to the loop */
				xioctl(c->fd, VIDIOC_QBUF, &b);
				continue;
			}
			if (errno == EAGAIN)
				errno = ENODEV;
			return -1;
		}
	}
}

void
mb_v4l2_requeue(struct mb_v4l2 *c, const struct mb_v4l2_frame *f)
{
	struct v4l2_buffer b;
	memset(&b, 0, sizeof b);
	b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	b.memory = V4L2_MEMORY_MMAP;
	b.index = (uint32_t)f->index;
	if (xioctl(c->fd, VIDIOC_QBUF, &b))
		mb_die("%s: VIDIOC_QBUF:", c->path);
}
