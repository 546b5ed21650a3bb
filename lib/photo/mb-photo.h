/*
 * mb-photo.h - the public header of lib/photo: it includes each of the
 * layer's headers.
 *
 * Layer photo (lib/photo), above image, la and brdf: phase 2 of a capture
 * (paper sec. 4.2), the fixed camera over the sample: its intrinsics and
 * pose from the sample's corners and the sample's homography (camera.c),
 * the mirror ball that records each photo's lighting (ball.c), the photo
 * list and channels (photo-list.c, channels.c), and the rectified texel grid
 * of keys (polygon.c, rectify.c, keys.c).
 */
#ifndef MB_PHOTO_H
#define MB_PHOTO_H

#include "photo/mb-camera.h"
#include "photo/mb-rectify.h"
#include "photo/mb-ball.h"

#endif
