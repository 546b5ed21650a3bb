/* list.c - list files: one name a line, the way tools take many photos. */
#include <stdio.h>
#include <string.h>

#include "core/mb-core.h"

char **
mb_read_list(const char *path, int *n, const char *what)
{
	FILE *fp = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
	char line[4096], **v = NULL;
	int cap = 0;
	*n = 0;
	if (!fp)
		mb_die("%s:", path);
	while (fgets(line, sizeof line, fp)) {
		char *s = line, *e;
		while (*s == ' ' || *s == '\t')
			s++;
		e = s + strlen(s);
		while (e > s && (e[-1] == '\n' || e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r'))
			*--e = '\0';
		if (*s == '\0' || *s == '#')
			continue;
		if (*n == cap) {
			cap = cap ? 2 * cap : 64;
			v = mb_reallocarray(v, (size_t)cap, sizeof *v);
		}
		v[(*n)++] = mb_strdup(s);
	}
	if (ferror(fp))
		mb_die("%s: read error:", path);
	if (fp != stdin)
		fclose(fp);
	if (*n == 0)
		mb_die("%s: no %s listed", path, what);
	return v;
}
