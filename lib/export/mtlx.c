/*
 * mtlx.c - the MaterialX 1.39 document of an export: an OpenPBR Surface
 * whose inputs come from a node graph of image nodes over the EXR maps
 * export.c wrote.  The normal map goes through a tangent-space normalmap
 * node; the anisotropy direction, kept per texel in tangent space, becomes
 * a world tangent as T u + B v (tangent and bitangent geometric nodes).
 * MaterialX addresses images with v up, the file's first row at v = 1,
 * which is the orientation the tangent-space maps assume (+y toward
 * row 0).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "export/mb-export.h"

/* text for an XML comment: no "--" inside, none at the end, ASCII */
static void
comment_text(FILE *fp, const char *s)
{
	for (const char *p = s; *p; p++) {
		if (*p == '-' && (p[1] == '-' || p[1] == 0))
			fputs("- ", fp);
		else if ((unsigned char)*p < 0x20 || (unsigned char)*p >= 0x80)
			fputc((unsigned char)*p < 0x20 ? ' ' : '?',
				fp); /* ASCII only: no encoding to get wrong */
		else
			fputc(*p, fp);
	}
}

static const struct map {
	const char *name, *type, *file, *input;
} maps[] = {
	{ "base_color", "color3", "base_color.exr", "base_color" },
	{ "base_metalness", "float", "base_metalness.exr", "base_metalness" },
	{ "specular_color", "color3", "specular_color.exr", "specular_color" },
	{ "specular_roughness", "float", "specular_roughness.exr", "specular_roughness" },
	{ "specular_roughness_anisotropy", "float", "specular_roughness_anisotropy.exr",
		"specular_roughness_anisotropy" },
	{ "specular_ior", "float", "specular_ior.exr", "specular_ior" },
	{ "normal", "vector3", "normal.exr", NULL },
	{ "tangent", "vector3", "tangent.exr", NULL },
};

static void
image(FILE *fp, const struct map *m)
{
	fprintf(fp,
		"    <image name=\"%s_image\" type=\"%s\">\n"
		"      <input name=\"file\" type=\"filename\" value=\"%s\" />\n"
		"      <input name=\"uaddressmode\" type=\"string\" value=\"clamp\" />\n"
		"      <input name=\"vaddressmode\" type=\"string\" value=\"clamp\" />\n"
		"    </image>\n",
		m->name, m->type, m->file);
}

void
mb_mtlx_write(const struct mb_export_doc *d)
{
	char *tmp, *path = mb_path_join(d->dir, "material.mtlx");
	FILE *fp = mb_atomic_open(path, &tmp);
	size_t nmaps = sizeof maps / sizeof *maps;

	fprintf(fp,
		"<?xml version=\"1.0\"?>\n<materialx version=\"1.39\" "
		"colorspace=\"lin_rec709\">\n");
	fprintf(fp,
		"  <!-- made by mb-export %s from a per-texel GGX fit (mbfit(5)), %dx%d texels:\n",
		MB_VERSION, d->width, d->height);
	for (size_t i = 0; i < d->hdr->nlines; i++) {
		fputs("       ", fp);
		comment_text(fp, d->hdr->lines[i]);
		fputc('\n', fp);
	}
	fputs("       ", fp);
	comment_text(fp, mb_cmdline());
	fputs(" -->\n", fp);
	fprintf(fp, "  <nodegraph name=\"NG_mb_fit\">\n");
	for (size_t i = 0; i < nmaps; i++)
		image(fp, &maps[i]);
	fprintf(fp,
		"    <normalmap name=\"normal_map\" type=\"vector3\">\n"
		"      <input name=\"in\" type=\"vector3\" nodename=\"normal_image\" />\n"
		"    </normalmap>\n");
	fprintf(fp,
		"    <tangent name=\"tangent_world\" type=\"vector3\">\n"
		"      <input name=\"space\" type=\"string\" value=\"world\" />\n"
		"    </tangent>\n"
		"    <bitangent name=\"bitangent_world\" type=\"vector3\">\n"
		"      <input name=\"space\" type=\"string\" value=\"world\" />\n"
		"    </bitangent>\n");
	for (int a = 0; a < 2; a++)
		fprintf(fp,
			"    <extract name=\"tangent_%c\" type=\"float\">\n"
			"      <input name=\"in\" type=\"vector3\" nodename=\"tangent_image\" />\n"
			"      <input name=\"index\" type=\"integer\" value=\"%d\" />\n"
			"    </extract>\n"
			"    <multiply name=\"tangent_along_%c\" type=\"vector3\">\n"
			"      <input name=\"in1\" type=\"vector3\" nodename=\"%s\" />\n"
			"      <input name=\"in2\" type=\"float\" nodename=\"tangent_%c\" />\n"
			"    </multiply>\n",
			"uv"[a], a, "uv"[a], a ? "bitangent_world" : "tangent_world", "uv"[a]);
	fprintf(fp,
		"    <add name=\"tangent_sum\" type=\"vector3\">\n"
		"      <input name=\"in1\" type=\"vector3\" nodename=\"tangent_along_u\" />\n"
		"      <input name=\"in2\" type=\"vector3\" nodename=\"tangent_along_v\" />\n"
		"    </add>\n"
		"    <normalize name=\"tangent_direction\" type=\"vector3\">\n"
		"      <input name=\"in\" type=\"vector3\" nodename=\"tangent_sum\" />\n"
		"    </normalize>\n");
	for (size_t i = 0; i < nmaps; i++)
		if (maps[i].input)
			fprintf(fp,
				"    <output name=\"%s_out\" type=\"%s\" nodename=\"%s_image\" "
				"/>\n",
				maps[i].name, maps[i].type, maps[i].name);
	fprintf(fp,
		"    <output name=\"normal_out\" type=\"vector3\" nodename=\"normal_map\" />\n"
		"    <output name=\"tangent_out\" type=\"vector3\" nodename=\"tangent_direction\" "
		"/>\n"
		"  </nodegraph>\n");
	fprintf(fp,
		"  <open_pbr_surface name=\"mb_fit_surface\" type=\"surfaceshader\">\n"
		"    <input name=\"base_weight\" type=\"float\" value=\"1\" />\n"
		"    <input name=\"specular_weight\" type=\"float\" value=\"1\" />\n");
	for (size_t i = 0; i < nmaps; i++)
		if (maps[i].input)
			fprintf(fp,
				"    <input name=\"%s\" type=\"%s\" nodegraph=\"NG_mb_fit\" "
				"output=\"%s_out\" />\n",
				maps[i].input, maps[i].type, maps[i].name);
	fprintf(fp,
		"    <input name=\"geometry_normal\" type=\"vector3\" nodegraph=\"NG_mb_fit\" "
		"output=\"normal_out\" />\n"
		"    <input name=\"geometry_tangent\" type=\"vector3\" nodegraph=\"NG_mb_fit\" "
		"output=\"tangent_out\" />\n"
		"  </open_pbr_surface>\n");
	fprintf(fp,
		"  <surfacematerial name=\"mb_fit\" type=\"material\">\n"
		"    <input name=\"surfaceshader\" type=\"surfaceshader\" "
		"nodename=\"mb_fit_surface\" />\n"
		"  </surfacematerial>\n</materialx>\n");
	mb_atomic_commit(fp, tmp, path);
	free(path);
}
