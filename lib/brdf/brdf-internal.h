/*
 * brdf-internal.h - what the files of lib/brdf share and no one else uses.
 */
#ifndef MB_BRDF_INTERNAL_H
#define MB_BRDF_INTERNAL_H

/* m := the smallest rotation taking z to the unit vector n (Rodrigues about
 * z x n; for n = -z a half turn about x): mb_frame_make's M(n), which the
 * light sets also take as the fixed basis of a normal (frame.c) */
void mb_frame_min_rotation(double m[9], const double n[3]);

/* truth-lib.c, for truth-model.c: table k of a set, and its BRDF vector on
 * v's grid for a flat texel (computed on first use, then shared; the set
 * keeps it) */
struct mb_truth_lib;
struct mb_brdfvec;
const struct mb_measured *mb_truth_lib_table(const struct mb_truth_lib *lib, int k);
const float *mb_truth_lib_vec(struct mb_truth_lib *lib, int k, const struct mb_brdfvec *v);

#endif
