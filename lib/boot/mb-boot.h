/*
 * mb-boot.h - the public header of lib/boot: it includes each of the
 * layer's headers.
 *
 * Layer boot (lib/boot), the top of libmb: manifold bootstrapping itself
 * (paper sec. 3).  proj.c builds the key matrix and its SVD and projects keys
 * and representatives to uniform space; transport.c carries rectified keys
 * to the common view o* (mb-proj -C); match.c loads matching tables;
 * the knn files find each key's neighbours; lle.c weighs them; svbrdf.c
 * reads the reconstructed SVBRDF back; resid.c measures it against its
 * keys.  Records flow through these, tables are held whole: memory is
 * bounded by the tables, never by the texels.
 */
#ifndef MB_BOOT_H
#define MB_BOOT_H

#include "boot/mb-proj.h"
#include "boot/mb-transport.h"
#include "boot/mb-match.h"
#include "boot/mb-svbrdf.h"
#include "boot/mb-knn.h"
#include "boot/mb-resid.h"

#endif
