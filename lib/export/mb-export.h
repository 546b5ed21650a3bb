/*
 * mb-export.h - a per-texel analytic fit (formats/mbfit.5) in the forms
 * renderers load: glTF 2.0 with its PBR extensions, a MaterialX OpenPBR
 * Surface, a Substance-style folder of PNG maps.
 *
 * Layer export (lib/export), above boot: it reads nothing but a fit's
 * records and writes files.  fit.c reads and checks a fit record, maps.c
 * turns one texel into every exported quantity (the formulas of
 * mb-export(1), one place), png.c is a PNG writer over zlib, export.c
 * writes the texture planes row by row, gltf.c and mtlx.c the documents
 * that name them.  Its functions die on failure (mb_die), naming the file.
 */
#ifndef MB_EXPORT_H
#define MB_EXPORT_H

#include <stdint.h>

#include "stream/mbs.h"

/* A fit record is read by mb_ggx_find_fields and mb_ggx_get (lib/brdf/mb-brdf.h),
 * which check what mbfit(5) promises. */
struct mb_ggx;

/* ---- maps.c: one texel in the terms of each format ---- */
struct mb_export_texel {
	/* glTF metallic-roughness and its extensions (linear values) */
	double base_color[3]; /* baseColor */
	double roughness;     /* sqrt(ay) */
	double metallic;
	double normal_ts[3];   /* tangent space, +x along u, +y toward v = 0 */
	double aniso_dir[2];   /* the fit's tangent in the same space, unit */
	double aniso_strength; /* KHR_materials_anisotropy strength */
	double spec_strength;  /* KHR_materials_specular strength: max spec */
	double spec_ratio[3];  /* F0 / strength, per channel */
	int dielectric;        /* k = 0 in every channel */
	double n_mean;         /* mean n over the channels */
	double f0[3];          /* the exact Fresnel reflectance at normal incidence */
	/* OpenPBR Surface */
	double opbr_base_color[3], opbr_specular_color[3];
	double opbr_roughness, opbr_anisotropy, opbr_ior;
	/* the Substance-style specular level: F0 = 0.08 level */
	double level;
};
void mb_export_texel(const struct mb_ggx *t, struct mb_export_texel *e);
/* the sRGB transfer function, linear -> encoded, clamped to [0, 1] */
double mb_srgb_encode(double v);

/* ---- png.c: PNG files written row by row ---- */
enum mb_png_kind { MB_PNG_DATA, MB_PNG_SRGB };
struct mb_png;
/* channels 1 (grey), 2 (grey + alpha), 3 (RGB) or 4 (RGBA); bits 8 or 16.
 * SRGB: an sRGB chunk (with the gAMA and cHRM it implies); DATA: gAMA 1.
 * The file is written under a temporary name until mb_png_close. */
struct mb_png *
mb_png_open(const char *path, int width, int height, int channels, int bits, enum mb_png_kind kind);
/* one row of width x channels values, already encoded, in [0, 1]: each is
 * clamped and rounded to the nearest code */
void mb_png_row(struct mb_png *p, const float *row);
void mb_png_close(struct mb_png *p);

/* ---- export.c: the texture planes ---- */
enum { MB_EXPORT_GLTF = 1, MB_EXPORT_MTLX = 2, MB_EXPORT_MAPS = 4 };
struct mb_export_opts {
	int formats;         /* MB_EXPORT_* */
	int bits;            /* PNG bits, 8 or 16 */
	double size[2];      /* the quad's width and height, metres */
	const char *history; /* the EXR maps' mbHistory (mb_image_opts), or NULL */
};
/* What the whole fit gives the documents: the factors glTF can hold only
 * once, found while the planes are written. */
struct mb_export_summary {
	double ior;              /* spec-weighted mean n of the dielectric texels */
	double spec_color_scale; /* specularColorFactor (>= 1) */
	double max_strength;     /* anisotropy strength, largest */
	double max_ratio;        /* F0 / strength, largest over non-metal texels */
	double weight;           /* the weight behind ior */
	int anisotropic;         /* some texel has a strength > 0 */
};
struct mb_export;
/* Opens every plane the formats need in dir (which exists). */
struct mb_export *
mb_export_open(const char *dir, int width, int height, const struct mb_export_opts *o);
/* The next texel, row by row, top first. */
void mb_export_put(struct mb_export *x, const struct mb_ggx *t);
/* After the last texel: writes the planes that wait for the whole fit, the
 * documents (their provenance from h), closes everything and frees x. */
void mb_export_finish(struct mb_export *x, const struct mbs_header *h);

/* ---- gltf.c, mtlx.c: the documents ---- */
struct mb_export_doc {
	const char *dir;
	int width, height;
	const struct mb_export_opts *opts;
	const struct mb_export_summary *sum;
	const struct mbs_header *hdr; /* the fit's header: its history */
};
void mb_gltf_write(const struct mb_export_doc *d);
void mb_mtlx_write(const struct mb_export_doc *d);

/* The file names an export writes, for the tool's replacing of an old
 * export (NULL-terminated). */
extern const char *const mb_export_files[];

#endif
