/*
 * list.c - text files of lines: the one reader of mb's small text files
 * (calibrations, responses, lists), so that every one of them treats blanks,
 * comments, line ends and long lines alike; and list files, one name a line,
 * the way tools take many photos.
 */
#include <stdio.h>
#include <string.h>

#include "core/mb-core.h"

void
mb_lines_open(struct mb_lines *r, const char *path, int magic)
{
	memset(r, 0, sizeof *r);
	r->path = path;
	r->magic = magic;
	r->fp = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
	if (!r->fp)
		mb_die("%s:", path);
}

char *
mb_lines_next(struct mb_lines *r)
{
	while (fgets(r->line, sizeof r->line, r->fp)) {
		char *s = r->line, *e;
		size_t len = strlen(s);
		r->lineno++;
		if (len == sizeof r->line - 1 && s[len - 1] != '\n' && !feof(r->fp))
			mb_die("%s: line %d: too long", r->path, r->lineno);
		while (*s == ' ' || *s == '\t')
			s++;
		e = s + strlen(s);
		while (e > s && (e[-1] == '\n' || e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r'))
			*--e = '\0';
		if (r->magic && r->lineno == 1)
			return s;
		if (*s != '\0' && *s != '#')
			return s;
	}
	if (ferror(r->fp))
		mb_die("%s: read error:", r->path);
	return NULL;
}

void
mb_lines_close(struct mb_lines *r)
{
	if (r->fp && r->fp != stdin)
		fclose(r->fp);
	r->fp = NULL;
}

char **
mb_read_list(const char *path, int *n, const char *what)
{
	struct mb_lines r;
	char **v = NULL, *s;
	int cap = 0;

	*n = 0;
	mb_lines_open(&r, path, 0);
	while ((s = mb_lines_next(&r))) {
		if (*n == cap) {
			cap = cap ? 2 * cap : 64;
			v = mb_reallocarray(v, (size_t)cap, sizeof *v);
		}
		v[(*n)++] = mb_strdup(s);
	}
	mb_lines_close(&r);
	if (*n == 0)
		mb_die("%s: no %s listed", path, what);
	return v;
}
