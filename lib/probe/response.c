/*
 * response.c - camera response curves (mb-hdr.h, formats/mbhdr.5): the
 * linear curve, the response file (versions 1 and 2), and Debevec & Malik's
 * recovery from brackets, per channel, solved in the curve's steps so that
 * it rises by construction.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "la/mb-la.h"
#include "probe/mb-hdr.h"

static int
levels_of(int bits)
{
	return bits >= 8 ? MB_RESPONSE_MAX_LEVELS : 1 << bits;
}

void
mb_response_linear(struct mb_response *r, int bits)
{
	memset(r, 0, sizeof *r);
	r->bits = bits;
	r->levels = levels_of(bits);
	r->linear = 1;
	r->channels = 1;
	double s = (double)(1L << bits) / r->levels, top = (double)((1L << bits) - 1);
	for (int k = 0; k < r->levels; k++)
		r->g[0][k] = log(fmax((k + 0.5) * s - 0.5, 0.25) / top);
}

/* CHANNELS=R G B, or * for one curve serving every channel */
static void
parse_channels(const char *path, int lineno, const char *v, struct mb_response *r)
{
	r->channels = 0;
	if (!strcmp(v, "*")) {
		r->channels = 1;
		return;
	}
	while (*v) {
		size_t n = strcspn(v, " \t");
		if (n) {
			if (r->channels == MB_RESPONSE_MAX_CHANNELS)
				mb_die("%s: line %d: more than %d channels", path, lineno,
					MB_RESPONSE_MAX_CHANNELS);
			if (n >= MB_RESPONSE_NAME_MAX || !strcmp(v, "*"))
				mb_die("%s: line %d: bad channel name", path, lineno);
			memcpy(r->names[r->channels], v, n);
			r->names[r->channels++][n] = 0;
		}
		v += n;
		v += strspn(v, " \t");
	}
	if (r->channels < 2)
		mb_die("%s: line %d: CHANNELS names two or more channels, or is *", path, lineno);
}

/* "k g_0 ... g_{n-1}" */
static void
parse_level(const char *path, int lineno, const char *line, int k, struct mb_response *r)
{
	char *end;
	long level = strtol(line, &end, 10);
	if (end == line)
		mb_die("%s: line %d: expected 'level ln_exposure ...'", path, lineno);
	if (level != k || k >= r->levels)
		mb_die("%s: line %d: level %ld out of order", path, lineno, level);
	for (int c = 0; c < r->channels; c++) {
		const char *p = end;
		double g = strtod(p, &end);
		if (end == p || !isfinite(g))
			mb_die("%s: line %d: expected %d ln exposures after the level", path, lineno,
				r->channels);
		if (k > 0 && g < r->g[c][k - 1])
			mb_die("%s: line %d: response decreases", path, lineno);
		r->g[c][k] = g;
	}
	while (*end == ' ' || *end == '\t')
		end++;
	if (*end)
		mb_die("%s: line %d: more than %d ln exposures after the level", path, lineno,
			r->channels);
}

void
mb_response_load(const char *path, struct mb_response *r)
{
	struct mb_lines f;
	char *line;
	int version = 0, k = 0;
	memset(r, 0, sizeof *r);
	r->channels = 1;
	mb_lines_open(&f, path, 1);
	while ((line = mb_lines_next(&f))) {
		int lineno = f.lineno;
		if (lineno == 1) {
			if (!strcmp(line, "#?MBRESPONSE 1"))
				version = 1;
			else if (!strcmp(line, "#?MBRESPONSE 2"))
				version = 2;
			else
				mb_die("%s: not a response file (no #?MBRESPONSE 1 or 2)", path);
			continue;
		}
		long long v;
		if (!strncmp(line, "BITS=", 5)) {
			if (mb_str_int(line + 5, 1, 16, &v))
				mb_die("%s: line %d: BITS must be in [1, 16]", path, lineno);
			r->bits = (int)v;
			continue;
		}
		if (!strncmp(line, "LEVELS=", 7)) {
			if (mb_str_int(line + 7, 2, MB_RESPONSE_MAX_LEVELS, &v))
				mb_die("%s: line %d: LEVELS must be in [2, %d]", path, lineno,
					MB_RESPONSE_MAX_LEVELS);
			r->levels = (int)v;
			continue;
		}
		if (version == 2 && !strncmp(line, "CHANNELS=", 9)) {
			if (k)
				mb_die("%s: line %d: CHANNELS after the levels", path, lineno);
			parse_channels(path, lineno, line + 9, r);
			continue;
		}
		if (!r->bits || !r->levels)
			mb_die("%s: line %d: BITS and LEVELS must come first", path, lineno);
		parse_level(path, lineno, line, k++, r);
	}
	mb_lines_close(&f);
	if (!r->bits || !r->levels)
		mb_die("%s: no BITS or LEVELS", path);
	if (r->levels != levels_of(r->bits))
		mb_die("%s: LEVELS=%d does not suit BITS=%d (expected %d)", path, r->levels, r->bits,
			levels_of(r->bits));
	if (k != r->levels)
		mb_die("%s: %d of %d levels", path, k, r->levels);
}

void
mb_response_save(const char *path, const struct mb_response *r)
{
	char *tmp = mb_tmpfile_name(path);
	FILE *fp = mb_fopen(tmp, "w", path);
	fprintf(fp, "#?MBRESPONSE 2\n# camera response, formats/mbhdr.5\n# %s\n", mb_cmdline());
	fprintf(fp, "BITS=%d\nLEVELS=%d\nCHANNELS=", r->bits, r->levels);
	if (r->channels == 1)
		fputc('*', fp);
	for (int c = 0; r->channels > 1 && c < r->channels; c++)
		fprintf(fp, "%s%s", c ? " " : "", r->names[c]);
	fprintf(fp, "\n# level ln_relative_exposure%s\n", r->channels > 1 ? " (per channel)" : "");
	for (int k = 0; k < r->levels; k++) {
		fprintf(fp, "%d", k);
		for (int c = 0; c < r->channels; c++)
			fprintf(fp, " %.9g", r->g[c][k]);
		fputc('\n', fp);
	}
	mb_atomic_commit(fp, tmp, path);
}

/* ---- recovery ---- */

/* Debevec & Malik's hat over the levels */
static double
hat(int k, int levels)
{
	double mid = 0.5 * (levels - 1);
	return k <= mid ? k + 1 : levels - k;
}

/*
 * One curve.  Debevec and Malik solve for g(k) and each sample's ln E_i
 * together: min sum_ij w_ij^2 (g(z_ij) - ln E_i - ln t_ij)^2 + lambda
 * sum_k h(k)^2 (g''(k))^2.  Here the unknowns are the steps d_m = g(m+1) -
 * g(m) >= MB_RESPONSE_MIN_STEP (non-negative least squares in d - min step),
 * and ln E_i is eliminated: for given g it is the w^2-weighted mean of g(z_ij)
 * - ln t_ij over the sample's exposures, so each residual is centred on that
 * mean, and the offset of g drops out.  The levels 0 and L - 1 hold clipped
 * samples (black, saturated) whose exposure they do not tell: they weigh 0
 * in the data and the curve there follows its smoothness.  g[0] = 0 on return.
 */
static int
recover_one(double *g, int bits, size_t nsamp, int nexp, const uint16_t *z, const double *t,
	double lambda)
{
	int L = levels_of(bits), shift = bits > 8 ? bits - 8 : 0, n = L - 1;
	if (nexp < 2 || nsamp < 1)
		return -1;
	size_t nrows = nsamp * nexp + (size_t)(L - 2);
	double *a = mb_calloc(nrows * n, sizeof *a);
	double *b = mb_calloc(nrows, sizeof *b);
	double *w = mb_mallocarray(nexp, sizeof *w);
	int *k = mb_mallocarray(nexp, sizeof *k);
	double *mean = mb_mallocarray(n, sizeof *mean);
	size_t row = 0, used = 0;
	for (size_t i = 0; i < nsamp; i++) {
		double W = 0, lt = 0;
		int nu = 0;
		for (int j = 0; j < nexp; j++) {
			k[j] = z[i * nexp + j] >> shift;
			if (k[j] >= L)
				k[j] = L - 1;
			w[j] = k[j] == 0 || k[j] == L - 1 ? 0 : hat(k[j], L);
			W += w[j] * w[j];
			lt += w[j] * w[j] * log(t[i * nexp + j]);
			nu += w[j] > 0;
		}
		if (nu < 2)
			continue; /* one exposure tells nothing of the curve's shape */
		lt /= W;
		/* the weighted mean of the cumulative indicator 1(m < k_j) */
		memset(mean, 0, n * sizeof *mean);
		for (int j = 0; j < nexp; j++)
			for (int m = 0; m < k[j]; m++)
				mean[m] += w[j] * w[j] / W;
		for (int j = 0; j < nexp; j++) {
			if (w[j] == 0)
				continue;
			double *ar = a + row * n;
			for (int m = 0; m < n; m++)
				ar[m] = w[j] * ((m < k[j]) - mean[m]);
			b[row++] = w[j] * (log(t[i * nexp + j]) - lt);
		}
		used++;
	}
	int rc = -1;
	if (used == 0)
		goto out;
	/* lambda is relative to the data's mean weight per level, so that its
	 * effect does not depend on the number of samples */
	double sw = sqrt(lambda * (double)row / (L - 2));
	for (int kk = 1; kk < L - 1; kk++, row++) {
		a[row * n + kk] = sw * hat(kk, L);
		a[row * n + kk - 1] = -sw * hat(kk, L);
	}
	/* normal equations, and d = MIN_STEP + y with y >= 0 */
	double *gram = mb_calloc((size_t)n * n, sizeof *gram);
	double *c = mb_calloc(n, sizeof *c), *y = mb_calloc(n, sizeof *y);
	mb_dgemm(1, 0, n, n, (int)row, 1, a, n, a, n, 0, gram, n);
	for (size_t r = 0; r < row; r++) {
		double rr = b[r];
		for (int m = 0; m < n; m++)
			rr -= a[r * n + m] * MB_RESPONSE_MIN_STEP;
		for (int m = 0; m < n; m++)
			c[m] += a[r * n + m] * rr;
	}
	if (mb_nnls_gram(n, gram, c, y, NULL) == 0) {
		rc = 0;
		g[0] = 0;
		for (int m = 0; m < n; m++) {
			g[m + 1] = g[m] + MB_RESPONSE_MIN_STEP + y[m];
			if (!isfinite(g[m + 1]))
				rc = -1;
		}
	}
	free(gram);
	free(c);
	free(y);
out:
	free(a);
	free(b);
	free(w);
	free(k);
	free(mean);
	return rc;
}

struct recover_job {
	struct mb_response *r;
	int bits, nexp;
	const size_t *nsamp;
	const uint16_t *const *z;
	const double *const *t;
	double lambda;
	int rc[MB_RESPONSE_MAX_CHANNELS];
};

static void
recover_block(void *ctx, int c, void *scratch)
{
	struct recover_job *jb = ctx;
	(void)scratch;
	jb->rc[c] = recover_one(
		jb->r->g[c], jb->bits, jb->nsamp[c], jb->nexp, jb->z[c], jb->t[c], jb->lambda);
}

int
mb_response_recover_channels(struct mb_response *r, int bits, int channels,
	const char *const *names, const size_t *nsamp, int nexp, const uint16_t *const *z,
	const double *const *t, double lambda, int threads)
{
	if (channels < 1 || channels > MB_RESPONSE_MAX_CHANNELS)
		return -1;
	memset(r, 0, sizeof *r);
	r->bits = bits;
	r->levels = levels_of(bits);
	r->channels = channels;
	int L = r->levels;
	for (int c = 0; c < channels; c++)
		if (channels > 1)
			snprintf(r->names[c], MB_RESPONSE_NAME_MAX, "%s", names[c]);
	/* the channels' curves are independent: one thread each */
	struct recover_job jb = { r, bits, nexp, nsamp, z, t, lambda, { 0 } };
	mb_run_blocks(&(struct mb_blocks){ .nblocks = channels, .run = recover_block, .ctx = &jb },
		threads);
	for (int c = 0; c < channels; c++)
		if (jb.rc[c])
			return -1;
	/* brackets fix each curve only up to a constant (the unit of E in that
	 * channel): the same g at the middle level in every channel (mid-grey
	 * stays grey: the camera's own white balance is kept), then one offset
	 * for all so that the top level's largest g is 0 (full scale is
	 * relative exposure 1) */
	double top = -HUGE_VAL;
	for (int c = 0; c < channels; c++) {
		double mid = r->g[c][L / 2];
		for (int k = 0; k < L; k++)
			r->g[c][k] -= mid;
		top = fmax(top, r->g[c][L - 1]);
	}
	for (int c = 0; c < channels; c++)
		for (int k = 0; k < L; k++)
			r->g[c][k] -= top;
	return 0;
}

int
mb_response_recover(struct mb_response *r, int bits, size_t nsamp, int nexp, const uint16_t *z,
	const double *t, double lambda)
{
	return mb_response_recover_channels(r, bits, 1, NULL, &nsamp, nexp, &z, &t, lambda, 1);
}
