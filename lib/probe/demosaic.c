/*
 * demosaic.c - the BGGR mosaic of the colour probe camera demosaiced
 * within its usable samples (mb-demosaic.h).  Out of mb-refl so that it can
 * be tested on its own.
 */
#include <math.h>
#include <stddef.h>

#include "probe/mb-device.h"
#include "probe/mb-demosaic.h"

static int
usable(const struct mb_demosaic *r, int i, int j)
{
	return i >= 0 && j >= 0 && i < r->width && j < r->height &&
		r->good[(size_t)j * r->width + i];
}

/* Green where the filter is red or blue.  Edge-aware (Hamilton-Adams): of
 * the horizontal and the vertical pair of green neighbours, the one along
 * which the mosaic varies less (green difference plus the Laplacian of the
 * pixel's own channel), corrected by a quarter of that Laplacian; where
 * the 5-pixel cross is not all usable, and bilinear, the mean of
 * the usable green neighbours. */
static void
green_at(const struct mb_demosaic *r, int i, int j)
{
	int W = r->width;
	size_t p = (size_t)j * W + i;
	const float *m = r->mosaic;
	const uint8_t *fl = r->flags;
	if (r->edge && usable(r, i - 2, j) && usable(r, i - 1, j) && usable(r, i + 1, j) &&
		usable(r, i + 2, j) && usable(r, i, j - 2) && usable(r, i, j - 1) &&
		usable(r, i, j + 1) && usable(r, i, j + 2)) {
		double x = m[p];
		double lh = 2 * x - m[p - 2] - m[p + 2], lv = 2 * x - m[p - 2 * W] - m[p + 2 * W];
		double dh = fabs(m[p - 1] - m[p + 1]) + fabs(lh);
		double dv = fabs(m[p - W] - m[p + W]) + fabs(lv);
		double gh = (m[p - 1] + m[p + 1]) / 2 + lh / 4;
		double gv = (m[p - W] + m[p + W]) / 2 + lv / 4;
		double g = dh < dv ? gh : dv < dh ? gv : (gh + gv) / 2;
		r->rgb[3 * p + 1] = (float)(g > 0 ? g : 0);
		r->tainted[p] |= fl[p - 2] | fl[p - 1] | fl[p + 1] | fl[p + 2] | fl[p - 2 * W] |
			fl[p - W] | fl[p + W] | fl[p + 2 * W];
		return;
	}
	const int di[4] = { -1, 1, 0, 0 }, dj[4] = { 0, 0, -1, 1 };
	double sum = 0;
	int n = 0;
	for (int k = 0; k < 4; k++)
		if (usable(r, i + di[k], j + dj[k])) {
			size_t q = (size_t)(j + dj[k]) * W + i + di[k];
			sum += m[q];
			r->tainted[p] |= fl[q];
			n++;
		}
	if (n)
		r->rgb[3 * p + 1] = (float)(sum / n);
	else
		r->lacking[p] = 1;
}

/* Red or blue (channel c) where the filter is another: from the usable
 * samples of c in the 3x3 window (two or four of them), else in the 5x5;
 * edge-aware, the pixel's green plus their mean colour difference c - G
 * (constant for a coloured diffuse term under a neutral lobe), bilinear,
 * their mean. */
static void
chroma_at(const struct mb_demosaic *r, int i, int j, int c)
{
	int W = r->width, edge = r->edge;
	size_t p = (size_t)j * W + i;
	for (int w = 1; w <= 2; w++) {
		double sum = 0;
		int n = 0;
		uint8_t t = 0;
		for (int dj = -w; dj <= w; dj++)
			for (int di = -w; di <= w; di++) {
				int qi = i + di, qj = j + dj;
				if (!usable(r, qi, qj) || mb_bayer_bggr(qi, qj) != c)
					continue;
				size_t q = (size_t)qj * W + qi;
				if (edge && r->lacking[q])
					continue;
				sum += edge ? r->mosaic[q] - r->rgb[3 * q + 1] : r->mosaic[q];
				t |= r->flags[q] | (edge ? r->tainted[q] : 0);
				n++;
			}
		if (n) {
			double v = (edge ? r->rgb[3 * p + 1] : 0) + sum / n;
			r->rgb[3 * p + c] = (float)(v > 0 ? v : 0);
			r->tainted[p] |= t;
			return;
		}
	}
	r->lacking[p] = 1;
}

void
mb_demosaic_bggr(const struct mb_demosaic *d)
{
	int W = d->width, H = d->height;
	for (int j = 0; j < H; j++)
		for (int i = 0; i < W; i++) {
			size_t p = (size_t)j * W + i;
			int c = mb_bayer_bggr(i, j);
			d->rgb[3 * p] = d->rgb[3 * p + 1] = d->rgb[3 * p + 2] = 0;
			d->rgb[3 * p + c] = d->mosaic[p];
			d->tainted[p] = d->flags[p];
			d->lacking[p] = 0;
		}
	for (int j = 0; j < H; j++)
		for (int i = 0; i < W; i++)
			if (d->good[(size_t)j * W + i] && mb_bayer_bggr(i, j) != 1)
				green_at(d, i, j);
	for (int j = 0; j < H; j++)
		for (int i = 0; i < W; i++) {
			size_t p = (size_t)j * W + i;
			if (!d->good[p] || d->lacking[p])
				continue;
			int own = mb_bayer_bggr(i, j);
			for (int c = 0; c <= 2; c += 2)
				if (c != own)
					chroma_at(d, i, j, c);
		}
}
