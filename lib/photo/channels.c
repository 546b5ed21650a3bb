/*
 * channels.c - which channels of a photo are its R, G and B
 * (mb-rectify.h): one rule for the keys and for the mirror ball's lights,
 * so that both read the same colours of the same photo.
 */
#include <string.h>

#include "image/mb-image.h"
#include "photo/mb-rectify.h"

static int
named(const struct mb_image *img, const char *name)
{
	for (int c = 0; c < img->channels; c++)
		if (img->names && img->names[c] && strcmp(img->names[c], name) == 0)
			return c;
	return -1;
}

void
mb_photo_channels(const struct mb_image *img, int ch[3])
{
	ch[0] = named(img, "R");
	ch[1] = named(img, "G");
	ch[2] = named(img, "B");
	if (ch[0] >= 0 && ch[1] >= 0 && ch[2] >= 0)
		return;
	if (img->channels >= 3) {
		ch[0] = 0, ch[1] = 1, ch[2] = 2;
		return;
	}
	ch[0] = ch[1] = ch[2] = 0;
}
