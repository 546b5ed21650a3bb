/*
 * gltf.c - the glTF 2.0 document of an export: one quad at the sample's
 * size in glTF's XZ plane (normal +Y), its mesh in material.bin, and one
 * metallic-roughness material with KHR_materials_specular,
 * KHR_materials_ior and (for an anisotropic fit) KHR_materials_anisotropy
 * over the textures export.c wrote.
 *
 * The sample frame of mbcamera(5) (x along the columns, y along the rows,
 * z the normal) is right-handed, so the texel image seen from the normal's
 * side runs with its rows upward: mapped to glTF as (X, Y, Z) = (x, z, -y),
 * row 0 (v = 0) lies at +Z.  TEXCOORD_0 is the texel coordinates (u, v)
 * themselves (glTF's v = 0 is the image's first row too).  The tangent is
 * +X (increasing u) and the bitangent, cross(N, T) w, must point toward
 * v = 0 (the normal map's green "up"): +Z, so w = -1.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "export/mb-export.h"

/* a JSON string: quotes, backslashes and control characters escaped;
 * bytes above ASCII become '?' (JSON must be UTF-8; a history line need
 * not be) */
static void
json_string(FILE *fp, const char *s)
{
	fputc('"', fp);
	for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
		if (*p == '"' || *p == '\\')
			fprintf(fp, "\\%c", *p);
		else if (*p < 0x20)
			fprintf(fp, "\\u%04x", *p);
		else if (*p >= 0x80)
			fputc('?', fp);
		else
			fputc(*p, fp);
	}
	fputc('"', fp);
}

static void
put_f32(unsigned char *p, float v)
{
	uint32_t u;
	memcpy(&u, &v, 4);
	for (int i = 0; i < 4; i++)
		p[i] = (unsigned char)(u >> (8 * i));
}

/* byte offsets in material.bin */
enum {
	BIN_POS = 0,
	BIN_NORMAL = 48,
	BIN_TANGENT = 96,
	BIN_UV = 160,
	BIN_INDEX = 192,
	BIN_BYTES = 204
};

static void
write_bin(const char *dir, double sw, double sh)
{
	static const float uv[4][2] = { { 0, 0 }, { 1, 0 }, { 1, 1 }, { 0, 1 } };
	static const uint16_t index[6] = { 0, 1, 2, 0, 2, 3 }; /* counter-clockwise from +Y */
	unsigned char b[BIN_BYTES];
	for (int v = 0; v < 4; v++) {
		float pos[3] = { (float)((uv[v][0] - 0.5) * sw), 0,
			(float)(-(uv[v][1] - 0.5) * sh) };
		float nrm[3] = { 0, 1, 0 }, tan[4] = { 1, 0, 0, -1 };
		for (int c = 0; c < 3; c++) {
			put_f32(b + BIN_POS + 12 * v + 4 * c, pos[c]);
			put_f32(b + BIN_NORMAL + 12 * v + 4 * c, nrm[c]);
		}
		for (int c = 0; c < 4; c++)
			put_f32(b + BIN_TANGENT + 16 * v + 4 * c, tan[c]);
		for (int c = 0; c < 2; c++)
			put_f32(b + BIN_UV + 8 * v + 4 * c, uv[v][c]);
	}
	for (int i = 0; i < 6; i++) {
		b[BIN_INDEX + 2 * i] = (unsigned char)index[i];
		b[BIN_INDEX + 2 * i + 1] = (unsigned char)(index[i] >> 8);
	}
	char *tmp, *path = mb_path_join(dir, "material.bin");
	FILE *fp = mb_atomic_open(path, &tmp);
	if (fwrite(b, 1, sizeof b, fp) != sizeof b)
		mb_die("%s: write error:", path);
	mb_atomic_commit(fp, tmp, path);
	free(path);
}

/* The textures, in the order of the document's images and textures. */
enum { T_BASE, T_MR, T_NORMAL, T_SPEC, T_ANISO };
static const char *const texture_file[] = { "basecolor.png", "metallic_roughness.png",
	"normal_gl.png", "specular_color.png", "anisotropy.png" };

void
mb_gltf_write(const struct mb_export_doc *d)
{
	const struct mb_export_summary *s = d->sum;
	double sw = d->opts->size[0], sh = d->opts->size[1];
	int ntex = s->anisotropic ? 5 : 4;
	write_bin(d->dir, sw, sh);
	char *tmp, *path = mb_path_join(d->dir, "material.gltf");
	FILE *fp = mb_atomic_open(path, &tmp);

	fprintf(fp, "{\n  \"asset\": {\n    \"version\": \"2.0\",\n");
	fprintf(fp, "    \"generator\": \"mb-export %s\",\n", MB_VERSION);
	fprintf(fp, "    \"extras\": {\n      \"mbHeader\": [");
	for (size_t i = 0; i < d->hdr->nlines; i++) {
		fprintf(fp, "%s\n        ", i ? "," : "");
		json_string(fp, d->hdr->lines[i]);
	}
	fprintf(fp, "\n      ],\n      \"mbCommand\": ");
	json_string(fp, mb_cmdline());
	fprintf(fp, "\n    }\n  },\n");
	fprintf(fp,
		"  \"extensionsUsed\": [\n    \"KHR_materials_specular\",\n"
		"    \"KHR_materials_ior\"%s\n  ],\n",
		s->anisotropic ? ",\n    \"KHR_materials_anisotropy\"" : "");
	fprintf(fp, "  \"scene\": 0,\n  \"scenes\": [ { \"nodes\": [ 0 ] } ],\n");
	fprintf(fp, "  \"nodes\": [ { \"name\": \"sample\", \"mesh\": 0 } ],\n");
	fprintf(fp,
		"  \"meshes\": [\n    {\n      \"name\": \"sample\",\n"
		"      \"primitives\": [\n        {\n"
		"          \"attributes\": { \"POSITION\": 0, \"NORMAL\": 1, \"TANGENT\": 2, "
		"\"TEXCOORD_0\": 3 },\n"
		"          \"indices\": 4,\n          \"material\": 0\n        }\n      ]\n"
		"    }\n  ],\n");
	fprintf(fp, "  \"buffers\": [ { \"uri\": \"material.bin\", \"byteLength\": %d } ],\n",
		BIN_BYTES);
	fprintf(fp,
		"  \"bufferViews\": [\n"
		"    { \"buffer\": 0, \"byteOffset\": %d, \"byteLength\": 48, \"target\": 34962 "
		"},\n"
		"    { \"buffer\": 0, \"byteOffset\": %d, \"byteLength\": 48, \"target\": 34962 "
		"},\n"
		"    { \"buffer\": 0, \"byteOffset\": %d, \"byteLength\": 64, \"target\": 34962 "
		"},\n"
		"    { \"buffer\": 0, \"byteOffset\": %d, \"byteLength\": 32, \"target\": 34962 "
		"},\n"
		"    { \"buffer\": 0, \"byteOffset\": %d, \"byteLength\": 12, \"target\": 34963 }\n"
		"  ],\n",
		BIN_POS, BIN_NORMAL, BIN_TANGENT, BIN_UV, BIN_INDEX);
	/* POSITION's bounds as the floats in material.bin are */
	float hx = (float)(0.5 * sw), hz = (float)(0.5 * sh);
	fprintf(fp,
		"  \"accessors\": [\n"
		"    { \"bufferView\": 0, \"componentType\": 5126, \"count\": 4, \"type\": "
		"\"VEC3\",\n"
		"      \"min\": [ %.9g, 0, %.9g ], \"max\": [ %.9g, 0, %.9g ] },\n"
		"    { \"bufferView\": 1, \"componentType\": 5126, \"count\": 4, \"type\": "
		"\"VEC3\" },\n"
		"    { \"bufferView\": 2, \"componentType\": 5126, \"count\": 4, \"type\": "
		"\"VEC4\" },\n"
		"    { \"bufferView\": 3, \"componentType\": 5126, \"count\": 4, \"type\": "
		"\"VEC2\" },\n"
		"    { \"bufferView\": 4, \"componentType\": 5123, \"count\": 6, \"type\": "
		"\"SCALAR\" }\n"
		"  ],\n",
		-(double)hx, -(double)hz, (double)hx, (double)hz);
	fprintf(fp,
		"  \"samplers\": [ { \"magFilter\": 9729, \"minFilter\": 9987, "
		"\"wrapS\": 33071, \"wrapT\": 33071 } ],\n");
	fprintf(fp, "  \"images\": [\n");
	for (int i = 0; i < ntex; i++)
		fprintf(fp, "    { \"uri\": \"%s\", \"mimeType\": \"image/png\" }%s\n",
			texture_file[i], i + 1 < ntex ? "," : "");
	fprintf(fp, "  ],\n  \"textures\": [\n");
	for (int i = 0; i < ntex; i++)
		fprintf(fp, "    { \"sampler\": 0, \"source\": %d }%s\n", i,
			i + 1 < ntex ? "," : "");
	fprintf(fp, "  ],\n");
	fprintf(fp,
		"  \"materials\": [\n    {\n      \"name\": \"mb-fit\",\n"
		"      \"pbrMetallicRoughness\": {\n"
		"        \"baseColorTexture\": { \"index\": %d },\n"
		"        \"metallicFactor\": 1,\n        \"roughnessFactor\": 1,\n"
		"        \"metallicRoughnessTexture\": { \"index\": %d }\n      },\n"
		"      \"normalTexture\": { \"index\": %d },\n"
		"      \"extensions\": {\n",
		T_BASE, T_MR, T_NORMAL);
	fprintf(fp,
		"        \"KHR_materials_specular\": {\n"
		"          \"specularFactor\": 1,\n"
		"          \"specularTexture\": { \"index\": %d },\n"
		"          \"specularColorFactor\": [ %.9g, %.9g, %.9g ],\n"
		"          \"specularColorTexture\": { \"index\": %d }\n        },\n",
		T_SPEC, s->spec_color_scale, s->spec_color_scale, s->spec_color_scale, T_SPEC);
	fprintf(fp, "        \"KHR_materials_ior\": { \"ior\": %.9g }%s\n", s->ior,
		s->anisotropic ? "," : "");
	if (s->anisotropic)
		fprintf(fp,
			"        \"KHR_materials_anisotropy\": {\n"
			"          \"anisotropyStrength\": 1,\n"
			"          \"anisotropyRotation\": 0,\n"
			"          \"anisotropyTexture\": { \"index\": %d }\n        }\n",
			T_ANISO);
	fprintf(fp, "      }\n    }\n  ]\n}\n");
	mb_atomic_commit(fp, tmp, path);
	free(path);
}
