/*
 * export.c - the texture planes of an export, written row by row as the
 * fit's texels arrive, and the one plane that must wait for the whole fit:
 * glTF's specular colour is relative to the single ior and colour factor
 * the material can hold, known only at the end, so its values are kept
 * (16 bytes a texel) and written last.  Every other plane holds one row.
 *
 * Each file is written under a temporary name and renamed when complete;
 * once complete it stays registered for removal (mb_tmpfile_register), so
 * that a run that dies later leaves none of it: the whole folder is the
 * unit that appears or not (mb-export(1)).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "image/mb-image.h"
#include "brdf/mb-brdf.h"
#include "export/mb-export.h"

/* the largest fit whose specular plane is held (1 GiB of it) */
#define MAX_HELD_TEXELS ((size_t)1 << 26)

const char *const mb_export_files[] = { "material.gltf", "material.bin", "material.mtlx",
	"basecolor.png", "normal_gl.png", "metallic_roughness.png", "specular_color.png",
	"anisotropy.png", "roughness.png", "metallic.png", "specular.png", "normal_dx.png",
	"base_color.exr", "base_metalness.exr", "specular_color.exr", "specular_roughness.exr",
	"specular_roughness_anisotropy.exr", "specular_ior.exr", "normal.exr", "tangent.exr",
	NULL };

/* The planes written as texels arrive, in the order of this table. */
enum plane {
	P_BASECOLOR,
	P_NORMAL_GL,
	P_METAL_ROUGH,
	P_ANISOTROPY,
	P_ROUGHNESS,
	P_METALLIC,
	P_LEVEL,
	P_NORMAL_DX,
	X_BASE_COLOR,
	X_METALNESS,
	X_SPEC_COLOR,
	X_ROUGHNESS,
	X_ANISOTROPY,
	X_IOR,
	X_NORMAL,
	X_TANGENT,
	NPLANES
};

static const struct plane_def {
	const char *file;
	int formats, channels;
	enum mb_png_kind kind; /* PNG planes */
	const char *names[3];  /* EXR planes */
} planes[NPLANES] = {
	[P_BASECOLOR] = { "basecolor.png", MB_EXPORT_GLTF | MB_EXPORT_MAPS, 3, MB_PNG_SRGB },
	[P_NORMAL_GL] = { "normal_gl.png", MB_EXPORT_GLTF | MB_EXPORT_MAPS, 3, MB_PNG_DATA },
	[P_METAL_ROUGH] = { "metallic_roughness.png", MB_EXPORT_GLTF, 3, MB_PNG_DATA },
	[P_ANISOTROPY] = { "anisotropy.png", MB_EXPORT_GLTF, 3, MB_PNG_DATA },
	[P_ROUGHNESS] = { "roughness.png", MB_EXPORT_MAPS, 1, MB_PNG_DATA },
	[P_METALLIC] = { "metallic.png", MB_EXPORT_MAPS, 1, MB_PNG_DATA },
	[P_LEVEL] = { "specular.png", MB_EXPORT_MAPS, 1, MB_PNG_DATA },
	[P_NORMAL_DX] = { "normal_dx.png", MB_EXPORT_MAPS, 3, MB_PNG_DATA },
	[X_BASE_COLOR] = { "base_color.exr", MB_EXPORT_MTLX, 3, 0, { "R", "G", "B" } },
	[X_METALNESS] = { "base_metalness.exr", MB_EXPORT_MTLX, 1, 0, { "Y" } },
	[X_SPEC_COLOR] = { "specular_color.exr", MB_EXPORT_MTLX, 3, 0, { "R", "G", "B" } },
	[X_ROUGHNESS] = { "specular_roughness.exr", MB_EXPORT_MTLX, 1, 0, { "Y" } },
	[X_ANISOTROPY] = { "specular_roughness_anisotropy.exr", MB_EXPORT_MTLX, 1, 0, { "Y" } },
	[X_IOR] = { "specular_ior.exr", MB_EXPORT_MTLX, 1, 0, { "Y" } },
	[X_NORMAL] = { "normal.exr", MB_EXPORT_MTLX, 3, 0, { "X", "Y", "Z" } },
	[X_TANGENT] = { "tangent.exr", MB_EXPORT_MTLX, 3, 0, { "X", "Y", "Z" } },
};

struct mb_export {
	char *dir;
	int width, height, x, y;
	struct mb_export_opts opts;
	struct mb_png *png[NPLANES];
	struct mb_image_writer *exr[NPLANES];
	float *row[NPLANES];
	float *held; /* specular ratio RGB and strength, per texel (glTF) */
	/* the sums behind the summary */
	double ior_wsum, ior_sum, max_ratio, max_strength;
};

static int
is_exr(int p)
{
	return p >= X_BASE_COLOR;
}

struct mb_export *
mb_export_open(const char *dir, int width, int height, const struct mb_export_opts *o)
{
	struct mb_export *x = mb_calloc(1, sizeof *x);
	x->dir = mb_strdup(dir);
	x->width = width;
	x->height = height;
	x->opts = *o;
	for (int p = 0; p < NPLANES; p++) {
		const struct plane_def *d = &planes[p];
		if (!(d->formats & o->formats))
			continue;
		char *path = mb_path_join(dir, d->file);
		if (is_exr(p)) {
			struct mb_image_opts io = { .bits = 32, .history = o->history };
			x->exr[p] = mb_image_writer_open(
				path, MB_IMG_EXR, width, height, d->channels, d->names, &io);
		} else {
			x->png[p] = mb_png_open(path, width, height, d->channels, o->bits, d->kind);
		}
		x->row[p] = mb_mallocarray((size_t)width * (size_t)d->channels, sizeof(float));
		free(path);
	}
	if (o->formats & MB_EXPORT_GLTF) {
		if ((size_t)width * (size_t)height > MAX_HELD_TEXELS)
			mb_die("%s: %dx%d texels: glTF export holds %zu at most", dir, width,
				height, MAX_HELD_TEXELS);
		x->held = mb_mallocarray((size_t)width * (size_t)height * 4, sizeof(float));
	}
	return x;
}

static void
set(struct mb_export *x, int p, int c, double v)
{
	if (x->row[p])
		x->row[p][(size_t)x->x * (size_t)planes[p].channels + (size_t)c] = (float)v;
}

static void
end_row(struct mb_export *x)
{
	for (int p = 0; p < NPLANES; p++) {
		if (x->png[p])
			mb_png_row(x->png[p], x->row[p]);
		if (x->exr[p])
			mb_image_writer_rows(x->exr[p], x->row[p], 1);
	}
	x->x = 0;
	x->y++;
}

void
mb_export_put(struct mb_export *x, const struct mb_ggx *t)
{
	struct mb_export_texel e;
	mb_export_texel(t, &e);
	for (int c = 0; c < 3; c++) {
		set(x, P_BASECOLOR, c, mb_srgb_encode(e.base_color[c]));
		set(x, P_NORMAL_GL, c, 0.5 * (e.normal_ts[c] + 1));
		set(x, P_NORMAL_DX, c, 0.5 * ((c == 1 ? -e.normal_ts[c] : e.normal_ts[c]) + 1));
		set(x, X_BASE_COLOR, c, e.opbr_base_color[c]);
		set(x, X_SPEC_COLOR, c, e.opbr_specular_color[c]);
		set(x, X_NORMAL, c, 0.5 * (e.normal_ts[c] + 1));
		set(x, X_TANGENT, c, c < 2 ? e.aniso_dir[c] : 0);
	}
	/* glTF's R of metallic-roughness is occlusion, unused here: 1 */
	set(x, P_METAL_ROUGH, 0, 1);
	set(x, P_METAL_ROUGH, 1, e.roughness);
	set(x, P_METAL_ROUGH, 2, e.metallic);
	set(x, P_ANISOTROPY, 0, 0.5 * (e.aniso_dir[0] + 1));
	set(x, P_ANISOTROPY, 1, 0.5 * (e.aniso_dir[1] + 1));
	set(x, P_ANISOTROPY, 2, e.aniso_strength);
	set(x, P_ROUGHNESS, 0, e.roughness);
	set(x, P_METALLIC, 0, e.metallic);
	set(x, P_LEVEL, 0, e.level);
	set(x, X_METALNESS, 0, e.metallic);
	set(x, X_ROUGHNESS, 0, e.opbr_roughness);
	set(x, X_ANISOTROPY, 0, e.opbr_anisotropy);
	set(x, X_IOR, 0, e.opbr_ior);
	if (x->held) {
		float *h = x->held + 4 * ((size_t)x->y * (size_t)x->width + (size_t)x->x);
		for (int c = 0; c < 3; c++)
			h[c] = (float)e.spec_ratio[c];
		h[3] = (float)e.spec_strength;
	}
	/* the single ior: spec-weighted over the dielectric texels */
	double w = (1 - t->metallic) * (t->spec[0] + t->spec[1] + t->spec[2]) / 3;
	if (e.dielectric && w > 0) {
		x->ior_wsum += w;
		x->ior_sum += w * e.n_mean;
	}
	if (t->metallic < 1)
		for (int c = 0; c < 3; c++)
			x->max_ratio = fmax(x->max_ratio, e.spec_ratio[c]);
	x->max_strength = fmax(x->max_strength, e.aniso_strength);
	if (++x->x == x->width)
		end_row(x);
}

static void
summarise(const struct mb_export *x, struct mb_export_summary *s)
{
	s->weight = x->ior_wsum;
	s->ior = x->ior_wsum > 0 ? x->ior_sum / x->ior_wsum : 1.5;
	double f0 = (s->ior - 1) / (s->ior + 1);
	f0 *= f0;
	s->max_ratio = x->max_ratio;
	s->spec_color_scale = fmax(1, x->max_ratio / f0);
	s->max_strength = x->max_strength;
	s->anisotropic = x->max_strength > 0;
}

/* the complete file's path, kept for removal until the folder is committed;
 * registered before the file is renamed to it, so that no signal between the
 * two finds the file unregistered (and the folder left holding it) */
static void
keep(const char *dir, const char *file)
{
	char *path = mb_path_join(dir, file);
	mb_tmpfile_register(path);
	free(path);
}

/* glTF's specular texture: RGB the colour relative to the material's
 * F0(ior) x specularColorFactor, in sRGB; A the strength (linear) */
static void
write_specular(struct mb_export *x, const struct mb_export_summary *s)
{
	double f0 = (s->ior - 1) / (s->ior + 1), scale;
	f0 *= f0;
	scale = 1 / (f0 * s->spec_color_scale);
	char *path = mb_path_join(x->dir, "specular_color.png");
	struct mb_png *p = mb_png_open(path, x->width, x->height, 4, x->opts.bits, MB_PNG_SRGB);
	float *row = mb_mallocarray((size_t)x->width * 4, sizeof(float));
	for (int y = 0; y < x->height; y++) {
		const float *h = x->held + 4 * (size_t)y * (size_t)x->width;
		for (int i = 0; i < x->width; i++) {
			for (int c = 0; c < 3; c++)
				row[4 * i + c] = (float)mb_srgb_encode(h[4 * i + c] * scale);
			row[4 * i + 3] = h[4 * i + 3];
		}
		mb_png_row(p, row);
	}
	keep(x->dir, "specular_color.png");
	mb_png_close(p);
	free(row);
	free(path);
}

void
mb_export_finish(struct mb_export *x, const struct mbs_header *h)
{
	struct mb_export_summary s;
	if (x->y != x->height)
		mb_die("%s: %d of %d rows of texels", x->dir, x->y, x->height);
	summarise(x, &s);
	for (int p = 0; p < NPLANES; p++) {
		if (x->row[p])
			keep(x->dir, planes[p].file);
		if (x->png[p])
			mb_png_close(x->png[p]);
		if (x->exr[p])
			mb_image_writer_close(x->exr[p]);
		free(x->row[p]);
	}
	/* an isotropic fit: no anisotropy extension, no texture for it */
	if ((x->opts.formats & MB_EXPORT_GLTF) && !s.anisotropic) {
		char *path = mb_path_join(x->dir, planes[P_ANISOTROPY].file);
		if (remove(path) != 0)
			mb_die("%s:", path);
		free(path);
	}
	struct mb_export_doc d = { x->dir, x->width, x->height, &x->opts, &s, h };
	if (x->opts.formats & MB_EXPORT_GLTF) {
		write_specular(x, &s);
		keep(x->dir, "material.gltf");
		keep(x->dir, "material.bin");
		mb_gltf_write(&d);
	}
	if (x->opts.formats & MB_EXPORT_MTLX) {
		keep(x->dir, "material.mtlx");
		mb_mtlx_write(&d);
	}
	free(x->held);
	free(x->dir);
	free(x);
}
