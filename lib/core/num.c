/* num.c - checked number parsing: never atoi. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"

int
mb_str_int(const char *s, long long min, long long max, long long *out)
{
	if (!s || !*s)
		return -1;
	char *end;
	errno = 0;
	long long v = strtoll(s, &end, 10);
	if (errno || *end || end == s || v < min || v > max)
		return -1;
	*out = v;
	return 0;
}

int
mb_str_real(const char *s, double min, double max, double *out)
{
	if (!s || !*s)
		return -1;
	char *end;
	errno = 0;
	double v = strtod(s, &end);
	if (errno == ERANGE && fabs(v) > 1)
		return -1;
	if (*end || end == s || !isfinite(v) || v < min || v > max)
		return -1;
	*out = v;
	return 0;
}

int
mb_str_reals(const char *s, double *out, int n)
{
	for (int k = 0; k < n; k++) {
		char *end;
		errno = 0;
		out[k] = strtod(s, &end);
		if (end == s || errno || !isfinite(out[k]))
			return -1;
		s = end;
		while (*s == ' ' || *s == '\t')
			s++;
		if (k < n - 1) {
			if (*s != ',')
				return -1;
			s++;
		}
	}
	return *s ? -1 : 0;
}

long long
mb_opt_int(const char *s, long long min, long long max, const char *what)
{
	long long v;
	if (mb_str_int(s, min, max, &v))
		mb_usage_error(
			"%s: '%s' is not an integer in [%lld, %lld]", what, s ? s : "", min, max);
	return v;
}

double
mb_opt_real(const char *s, double min, double max, const char *what)
{
	double v;
	if (mb_str_real(s, min, max, &v))
		mb_usage_error("%s: '%s' is not a number in [%g, %g]", what, s ? s : "", min, max);
	return v;
}

int
mb_opt_reals(const char *s, double *out, int max_n, double min, double max, const char *what)
{
	char *copy = mb_strdup(s ? s : ""), *save = NULL;
	int n = 0;
	for (char *tok = strtok_r(copy, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
		if (n == max_n)
			mb_usage_error("%s: more than %d values in '%s'", what, max_n, s);
		out[n++] = mb_opt_real(tok, min, max, what);
	}
	free(copy);
	if (n == 0)
		mb_usage_error("%s: no values in '%s'", what, s ? s : "");
	return n;
}
