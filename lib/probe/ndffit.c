/*
 * ndffit.c - the representative from the probe's slices (paper sec. 4.1,
 * eq. 19-21; mb-ndffit.h, man/mb-ndf.1).
 *
 * Every sample is one crop pixel u under one LED l: the view o(u), the light
 * i_l, the half vector h and, after eq. 19-20, the specular reflectance
 * rho_s.  Eq. 21 (in the form of mb-brdf.h) says
 *
 *   rho_s = c_s D(h) F(o.h) / (pi P(o) P(i)),   P(k) = max(A(k), k.n),
 *
 * so each sample is an estimate of c_s D(h) = rho_s pi P(o) P(i) / F(o.h).
 * The estimates are splatted bilinearly into the R x R Shirley-Chiu table
 * (each LED's dense views give a partial NDF; the table merges the six),
 * uncovered cells take a lobe fitted to the covered ones, the table is
 * normalised (its mass is c_s), A and so P follow from it, and the round is
 * repeated: the NDF and shadowing iteration of Ngan et al. 2005 and Wang et
 * al. 2008.  Then the Fresnel term is chosen with the NDF and shadowing
 * fixed (below, "Fresnel"), and a last round is made with it.
 *
 * Fresnel.  Per channel, F is the exact term of a complex index n + ik,
 * reached through the normal reflectance F0 and the edge tint g
 * (mb_fresnel_tint).  c_s and F0 are one product at the probe's
 * angles: what the data fix is each channel's specular level at normal
 * incidence, K_c = c_s,c F_c(1), and how F bends over the angles between o
 * and h the probe measured.  So the candidates are one family, indexed by a
 * single level s: F0_c = s chi_c with chi_c = K_c / mean K (the specular's
 * colour: a grey specular keeps one F0, a coloured one is a metal's), and
 * up to F0 = 0.1 a dielectric (k = 0, one index for all channels: a
 * dielectric's F hardly depends on the wavelength, so its colour stays in
 * c_s); from F0 = 0.5 a metal of n = 1 and the k that gives F0 (edge tint
 * 0.85 at F0 0.36 to 0.99 at 0.98, where the published metals have 0.72 to
 * 1); between, n ramps from the dielectric's index to 1.  s is searched on the
 * samples near the lobe; where the best s does not lower the residual there
 * by eta_gain, the data do not determine F and the prior is used.  A
 * single-scattering microfacet surface has c_s <= pi/4 (pi/4 when every
 * facet is a mirror, mb-brdf.h), so F0 >= 4 mean K / pi; the prior is that
 * least F0 or a dielectric of index 1.5 (F0 0.04, paints, plastics,
 * lacquers), whichever is larger: bright grey or coloured speculars become
 * metals of their own F0, dim ones the common dielectric.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"
#include "brdf/mb-brdf.h"
#include "probe/mb-device.h"
#include "probe/mb-ndffit.h"

#define F0_LO 0.002       /* the family's levels: a dielectric of index 1.09 */
#define F0_PRIOR 0.04     /* the prior's least: a dielectric of index 1.5 */
#define F0_HI 0.98        /* ... to silver's 0.98 */
#define F0_DIELECTRIC 0.1 /* below: g = 0, a dielectric (index 1.92) */
#define F0_METAL 0.5      /* above: a metal of n = METAL_N */
#define METAL_N 1.0       /* above: n = 1 and k gives F0 (edge tint 0.85-0.99) */
#define GREY 0.05         /* channels' levels within 5% of their mean: grey */
#define FTAB 1024         /* F tabulated at o.h = k / FTAB */
#define ETA_SIGNAL 0.01   /* ... in the cells above 1% of the peak */
#define DIFFUSE_ONLY 1e-6 /* specular energy below this share: diffuse */
#define COARSE 50         /* the fill lobe is fitted on about 50 x 50 cells */

void
mb_ndffit_defaults(struct mb_ndffit_opts *o)
{
	o->res = MB_NDF_RES_DEFAULT;
	o->iters = 3;
	o->eta = 0;
	o->eta0 = 1.5;
	o->eta_none = 0;
	o->box = 2;
	o->prior = 0.5;
	o->max_residual = 0.25;
	o->eta_gain = 0.005;
}

/* The samples of one LED direction: every pixel inside the disc, its table
 * cells and bilinear weights, and o.h.  They depend on the direction only,
 * so they are made once per LED of a stream. */
struct ledcache {
	double dir[3];
	int n;
	int *pix;
	int *idx; /* 4 per sample */
	float *w; /* 4 per sample */
	float *oh;
	int *fnode;    /* o.h's place in the F table (ftab_pos), */
	double *ffrac; /* worked out once */
};

/* a cell's splat: num = sum w y a, den2 = sum w a^2; side by side, since
 * each sample adds to both */
struct cellsum {
	double num, den2;
};

/* the cell's least-squares value c_s D = num / den2; 0 without data */
static inline double
cell_value(const struct cellsum *s)
{
	return s->den2 > 0 ? s->num / s->den2 : 0;
}

struct etasample {
	float y, q;   /* q = 1 / (pi P(o) P(i)) */
	int cell;     /* compact index */
	int fnode;    /* o.h's place in the F table */
	double ffrac;
};

struct etaset {
	struct etasample *s;
	size_t n, cap;
	int ncell;
	double *sya, *saa;
	double syy;
};

struct mb_ndffit {
	struct mb_ndffit_opts o;
	int S, R, nin;
	int *inside;   /* crop pixels inside the disc */
	double *view;  /* 3 per crop pixel */
	double *viewsc; /* 2 per crop pixel: the view's square coordinates */
	double *cellh; /* 3 per table cell: its centre direction */
	int ncache;
	struct ledcache cache[MB_DEVICE_MAX_LEDS];
	/* per point */
	struct cellsum *sum;  /* the splat's sums a cell */
	double *den, *fill;   /* sum w (the same every round of a point) */
	float *ohcell;                   /* per cell: the least o.h of the samples reaching it */
	float *po;                       /* P(o) per crop pixel */
	float *ys[MB_DEVICE_MAX_LEDS];   /* specular sum per sample; NAN unused */
	int cb, cg;                      /* coarse block size and grid */
	double *cd, *cw, *ch;            /* coarse data, weight, centre direction */
	/* the coarse cells with weight, in order: centre (x, y, z apart),
	 * data (>= 0), weight, and the lobe's value there (lobe_cost) */
	int nact;
	double *ahx, *ahy, *ahz, *ad, *aw, *am;
	double lobe[3];
	int lobe_kind;
	/* scratch, made once: the minimum filter's summed-area tables, a
	 * table, cell numbers, the eta search's samples and sums */
	double *sat;
	int *satc;
	float *tmp;
	int *cellid;
	struct etaset es;
	/* the Fresnel term of the current round: each channel's F and their
	 * mean at o.h = k / FTAB */
	double ft[4][FTAB + 1];
};

/* ---- the Fresnel term ---- */

static void
ftab_set(struct mb_ndffit *f, const struct mb_brdf *b)
{
	for (int k = 0; k <= FTAB; k++) {
		double v[3];
		mb_brdf_fresnel(b, (double)k / FTAB, v);
		for (int c = 0; c < 3; c++)
			f->ft[c][k] = v[c];
		f->ft[3][k] = (v[0] + v[1] + v[2]) / 3;
	}
}

/* where o.h falls in the table: its node k and the fraction t of the way
 * to the next, x - k for x = o.h FTAB */
static inline double
ftab_pos(double oh, int *k)
{
	double x = (oh > 1 ? 1 : oh < 0 ? 0 : oh) * FTAB;
	*k = (int)x;
	return x - *k;
}

/* channel c's F (3: the mean) at node k and fraction t, linear between the
 * nodes */
static inline double
ftab_at(const struct mb_ndffit *f, int c, int k, double t)
{
	if (k >= FTAB)
		return f->ft[c][FTAB];
	return f->ft[c][k] + t * (f->ft[c][k + 1] - f->ft[c][k]);
}

/* the prior's level from the specular's mean level at normal incidence:
 * the common dielectric's, or the least a lossless microsurface allows */
static double
prior_level(double level)
{
	return fmin(F0_HI, fmax(F0_PRIOR, 4 * level / MB_PI));
}

/* the family member of level s and colour chi (header comment) into b */
static void
fresnel_family(struct mb_brdf *b, double s, const double chi[3])
{
	int grey = 1;
	double top = 0;
	for (int c = 0; c < 3; c++) {
		grey &= fabs(chi[c] - 1) <= GREY;
		top = fmax(top, chi[c]);
	}
	/* a dielectric's F hardly depends on the wavelength: below a metal's
	 * level the specular's colour stays in c_s */
	if (s * (grey ? 1 : top) <= F0_DIELECTRIC) {
		double r = sqrt(s);
		mb_brdf_set_eta(b, (1 + r) / (1 - r));
		return;
	}
	for (int c = 0; c < 3; c++) {
		double r = fmin(F0_HI, fmax(F0_LO, s * (grey ? 1 : chi[c])));
		double t = fmin(1, fmax(0, (r - F0_DIELECTRIC) / (F0_METAL - F0_DIELECTRIC)));
		/* n from the dielectric's (edge tint 0) toward METAL_N, whose
		 * edge tint is (nmax - METAL_N) / (nmax - nmin) */
		double sr = sqrt(r), nmax = (1 + sr) / (1 - sr), nmin = (1 - r) / (1 + r), n, k;
		mb_fresnel_from_tint(r, t * (nmax - METAL_N) / (nmax - nmin), &n, &k);
		b->ior[c] = (float)n;
		b->kappa[c] = t > 0 ? (float)k : 0;
		if (b->kappa[c] == 0 && !(b->ior[c] > 1))
			b->ior[c] = 1.0001f;
	}
}

/* ---- setup ---- */

static void
bilinear(int R, double u, double v, int idx[4], float w[4])
{
	struct mb_ndf_cell c;
	double fx, fy;

	mb_ndf_cell(R, u, v, &c);
	fx = c.fx;
	fy = c.fy;
	idx[0] = c.j0 * R + c.i0;
	w[0] = (float)((1 - fx) * (1 - fy));
	idx[1] = c.j0 * R + c.i1;
	w[1] = (float)(fx * (1 - fy));
	idx[2] = c.j1 * R + c.i0;
	w[2] = (float)((1 - fx) * fy);
	idx[3] = c.j1 * R + c.i1;
	w[3] = (float)(fx * fy);
}

static struct ledcache *
led_samples(struct mb_ndffit *f, const double dir[3])
{
	for (int k = 0; k < f->ncache; k++)
		if (f->cache[k].dir[0] == dir[0] && f->cache[k].dir[1] == dir[1] &&
			f->cache[k].dir[2] == dir[2])
			return &f->cache[k];
	if (f->ncache == MB_DEVICE_MAX_LEDS)
		return NULL;
	struct ledcache *c = &f->cache[f->ncache++];
	memcpy(c->dir, dir, sizeof c->dir);
	c->pix = mb_mallocarray((size_t)f->nin, sizeof *c->pix);
	c->idx = mb_mallocarray((size_t)f->nin * 4, sizeof *c->idx);
	c->w = mb_mallocarray((size_t)f->nin * 4, sizeof *c->w);
	c->oh = mb_mallocarray((size_t)f->nin, sizeof *c->oh);
	c->fnode = mb_mallocarray((size_t)f->nin, sizeof *c->fnode);
	c->ffrac = mb_mallocarray((size_t)f->nin, sizeof *c->ffrac);
	c->n = 0;
	for (int k = 0; k < f->nin; k++) {
		int p = f->inside[k];
		const double *o = f->view + 3 * p;
		double h[3] = { o[0] + dir[0], o[1] + dir[1], o[2] + dir[2] };
		double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]), u, v;
		if (!(len > 1e-9))
			continue;
		for (int q = 0; q < 3; q++)
			h[q] /= len;
		if (h[2] <= 0)
			continue;
		mb_sc_from_dir(h, &u, &v);
		bilinear(f->R, u, v, c->idx + 4 * c->n, c->w + 4 * c->n);
		c->oh[c->n] = (float)(o[0] * h[0] + o[1] * h[1] + o[2] * h[2]);
		c->ffrac[c->n] = ftab_pos(c->oh[c->n], c->fnode + c->n);
		c->pix[c->n++] = p;
	}
	return c;
}

struct mb_ndffit *
mb_ndffit_new(const struct mb_device *d, int S, int x0, int y0, const struct mb_ndffit_opts *o)
{
	struct mb_ndffit *f = mb_calloc(1, sizeof *f);
	f->o = *o;
	f->S = S;
	f->R = o->res;
	size_t S2 = (size_t)S * S, R2 = (size_t)f->R * f->R;
	f->view = mb_mallocarray(3 * S2, sizeof *f->view);
	f->viewsc = mb_mallocarray(2 * S2, sizeof *f->viewsc);
	f->inside = mb_mallocarray(S2, sizeof *f->inside);
	for (int j = 0; j < S; j++)
		for (int i = 0; i < S; i++) {
			double *v = f->view + 3 * ((size_t)j * S + i);
			if (mb_device_view(d, x0 + i + 0.5, y0 + j + 0.5, v) == 0 && v[2] > 0)
				f->inside[f->nin++] = j * S + i;
			else
				v[0] = v[1] = 0, v[2] = 1;
			mb_sc_from_dir(v, f->viewsc + 2 * ((size_t)j * S + i),
				f->viewsc + 2 * ((size_t)j * S + i) + 1);
		}
	f->cellh = mb_mallocarray(3 * R2, sizeof *f->cellh);
	for (int j = 0; j < f->R; j++)
		for (int i = 0; i < f->R; i++)
			mb_sc_to_dir((i + 0.5) / f->R, (j + 0.5) / f->R,
				f->cellh + 3 * ((size_t)j * f->R + i));
	f->sum = mb_mallocarray(R2, sizeof *f->sum);
	f->den = mb_mallocarray(R2, sizeof *f->den);
	f->ohcell = mb_mallocarray(R2, sizeof *f->ohcell);
	f->fill = mb_calloc(R2, sizeof *f->fill);
	f->po = mb_mallocarray(S2, sizeof *f->po);
	for (int l = 0; l < MB_DEVICE_MAX_LEDS; l++)
		f->ys[l] = mb_mallocarray((size_t)f->nin, sizeof(float));
	f->sat = mb_mallocarray(3 * (S2 + 2 * (size_t)S + 1), sizeof *f->sat);
	f->satc = mb_mallocarray(S2 + 2 * (size_t)S + 1, sizeof *f->satc);
	f->tmp = mb_mallocarray(R2, sizeof *f->tmp);
	f->cellid = mb_mallocarray(R2, sizeof *f->cellid);
	f->es.sya = mb_mallocarray(R2 + 1, sizeof *f->es.sya);
	f->es.saa = mb_mallocarray(R2 + 1, sizeof *f->es.saa);
	f->cb = f->R > COARSE ? f->R / COARSE : 1;
	f->cg = (f->R + f->cb - 1) / f->cb;
	size_t G2 = (size_t)f->cg * f->cg;
	f->cd = mb_mallocarray(G2, sizeof *f->cd);
	f->cw = mb_mallocarray(G2, sizeof *f->cw);
	f->ch = mb_mallocarray(3 * G2, sizeof *f->ch);
	f->ahx = mb_mallocarray(6 * G2, sizeof *f->ahx);
	f->ahy = f->ahx + G2;
	f->ahz = f->ahy + G2;
	f->ad = f->ahz + G2;
	f->aw = f->ad + G2;
	f->am = f->aw + G2;
	for (int j = 0; j < f->cg; j++)
		for (int i = 0; i < f->cg; i++) {
			double u = fmin(1, (i + 0.5) * f->cb / f->R),
			       v = fmin(1, (j + 0.5) * f->cb / f->R);
			mb_sc_to_dir(u, v, f->ch + 3 * ((size_t)j * f->cg + i));
		}
	return f;
}

void
mb_ndffit_free(struct mb_ndffit *f)
{
	if (!f)
		return;
	for (int k = 0; k < f->ncache; k++) {
		free(f->cache[k].pix);
		free(f->cache[k].idx);
		free(f->cache[k].w);
		free(f->cache[k].oh);
		free(f->cache[k].fnode);
		free(f->cache[k].ffrac);
	}
	for (int l = 0; l < MB_DEVICE_MAX_LEDS; l++)
		free(f->ys[l]);
	free(f->view);
	free(f->viewsc);
	free(f->inside);
	free(f->cellh);
	free(f->sum);
	free(f->den);
	free(f->ohcell);
	free(f->fill);
	free(f->po);
	free(f->cd);
	free(f->cw);
	free(f->ch);
	free(f->ahx);
	free(f->sat);
	free(f->satc);
	free(f->tmp);
	free(f->cellid);
	free(f->es.s);
	free(f->es.sya);
	free(f->es.saa);
	free(f);
}

/* ---- eq. 19: the diffuse term by a minimum filter ---- */

/* min over the crop of the mean of each channel c < C over a (2b+1)^2 box
 * of usable pixels (boxes at least half usable) into best[c]; HUGE_VAL if
 * there is none.  The channels share the boxes' counts, so they are made
 * in one pass: sum holds C summed-area tables side by side. */
static void
box_min(const struct mb_ndffit *f, const struct mb_ndffit_slice *s, int C, double *sum, int *cnt,
	double best[3])
{
	int S = f->S, b = f->o.box, S1 = S + 1;
	/* summed-area tables of value and count */
	for (int i = 0; i <= S; i++) {
		cnt[i] = 0;
		for (int c = 0; c < C; c++)
			sum[(size_t)C * i + c] = 0;
	}
	for (int j = 0; j < S; j++) {
		double rs[3] = { 0, 0, 0 };
		int rc = 0;
		size_t row = (size_t)(j + 1) * S1, above = (size_t)j * S1;
		cnt[row] = 0;
		for (int c = 0; c < C; c++)
			sum[C * row + c] = 0;
		for (int i = 0; i < S; i++) {
			size_t p = (size_t)j * S + i;
			int ok = s->valid[p] == 1 || s->valid[p] == 2;
			rc += ok;
			cnt[row + i + 1] = cnt[above + i + 1] + rc;
			for (int c = 0; c < C; c++) {
				rs[c] += ok ? s->rho[C * p + c] : 0;
				sum[C * (row + i + 1) + c] = sum[C * (above + i + 1) + c] + rs[c];
			}
		}
	}
	int need = ((2 * b + 1) * (2 * b + 1) + 1) / 2;
	for (int c = 0; c < 3; c++)
		best[c] = HUGE_VAL;
	for (int j = 0; j < S; j++)
		for (int i = 0; i < S; i++) {
			size_t p = (size_t)j * S + i;
			if (s->valid[p] != 1 && s->valid[p] != 2)
				continue;
			int i0 = i - b < 0 ? 0 : i - b, i1 = i + b + 1 > S ? S : i + b + 1;
			int j0 = j - b < 0 ? 0 : j - b, j1 = j + b + 1 > S ? S : j + b + 1;
			size_t c11 = (size_t)j1 * S1 + i1, c01 = (size_t)j0 * S1 + i1,
			       c10 = (size_t)j1 * S1 + i0, c00 = (size_t)j0 * S1 + i0;
			int n = cnt[c11] - cnt[c01] - cnt[c10] + cnt[c00];
			if (n < need)
				continue;
			for (int c = 0; c < C; c++) {
				double v = (sum[C * c11 + c] - sum[C * c01 + c] - sum[C * c10 + c] +
						   sum[C * c00 + c]) /
					n;
				if (v < best[c])
					best[c] = v;
			}
		}
}

/* ---- the fill lobe ---- */

/* An anisotropic GGX or Beckmann lobe about the normal, unit projected
 * area, its x axis turned by angle (ca, sa = its cosine and sine) about n;
 * evaluated here rather than through mb_ndf_analytic, which sets up its
 * lobe (trigonometry included) at every call. */
struct lobe {
	int kind;
	double ax, ay, ca, sa, norm;
};

static void
lobe_set(struct lobe *l, int kind, const double p[3])
{
	l->kind = kind;
	l->ax = exp(p[0]);
	l->ay = exp(p[1]);
	l->ca = cos(p[2]);
	l->sa = sin(p[2]);
	l->norm = 1 / (MB_PI * l->ax * l->ay);
}

static double
lobe_d(const struct lobe *l, const double h[3])
{
	if (h[2] <= 0)
		return 0;
	double x = (l->ca * h[0] + l->sa * h[1]) / l->ax, y = (l->ca * h[1] - l->sa * h[0]) / l->ay;
	double z2 = h[2] * h[2], q = x * x + y * y;
	if (l->kind == MB_NDF_GGX) {
		double t = z2 + q;
		return l->norm / (t * t);
	}
	return l->norm * exp(-q / z2) / (z2 * z2);
}

/* lobe_d of a GGX lobe l at the n cells of centres (hx, hy, hz) into m:
 * the same operations cell by cell, in lanes (the three divisions a cell
 * were most of the lobe search).  v is worked out in every lane, and
 * no-trapping-math lets the compiler do so (AVX-512 alone would otherwise
 * get lanes, by its masks); it changes no value, only which floating-point
 * flags a lane may raise. */
MB_CLONES __attribute__((optimize("vect-cost-model=dynamic", "no-trapping-math"))) static void
ggx_values(const struct lobe *l, const double *restrict hx, const double *restrict hy,
	const double *restrict hz, int n, double *restrict m)
{
	double ca = l->ca, sa = l->sa, ax = l->ax, ay = l->ay, norm = l->norm;
	for (int k = 0; k < n; k++) {
		double x = (ca * hx[k] + sa * hy[k]) / ax, y = (ca * hy[k] - sa * hx[k]) / ay;
		double z2 = hz[k] * hz[k], q = x * x + y * y, t = z2 + q, v = norm / (t * t);
		m[k] = hz[k] > 0 ? v : 0;
	}
}

static double
lobe_cost(const struct mb_ndffit *f, int kind, const double p[3], double *scale)
{
	struct lobe q;
	double sdm = 0, sm = 0, sd = 0;
	int n = f->nact;
	lobe_set(&q, kind, p);
	if (!(q.ax >= 1e-3 && q.ax <= 2 && q.ay >= 1e-3 && q.ay <= 2))
		return HUGE_VAL;
	if (kind == MB_NDF_GGX)
		ggx_values(&q, f->ahx, f->ahy, f->ahz, n, f->am);
	else
		for (int k = 0; k < n; k++) {
			double h[3] = { f->ahx[k], f->ahy[k], f->ahz[k] };
			f->am[k] = lobe_d(&q, h);
		}
	/* Hellinger-like: sqrt(D) against t sqrt(M), t in closed form, so that
	 * the peak does not drown the tails the fill is for */
	for (int k = 0; k < n; k++) {
		double m = f->am[k], d = f->ad[k], w = f->aw[k];
		sdm += w * sqrt(d * m);
		sm += w * m;
		sd += w * d;
	}
	if (!(sm > 0))
		return HUGE_VAL;
	double t = sdm / sm;
	*scale = t * t;
	return sd - 2 * t * sdm + t * t * sm;
}

/* Nelder-Mead over (log ax, log ay, angle) */
static double
lobe_search(const struct mb_ndffit *f, int kind, double p[3], int maxeval)
{
	double x[4][3], fx[4], sc;
	for (int v = 0; v < 4; v++) {
		memcpy(x[v], p, sizeof x[v]);
		if (v)
			x[v][v - 1] += v == 3 ? 0.4 : 0.35;
		fx[v] = lobe_cost(f, kind, x[v], &sc);
	}
	for (int ev = 4; ev < maxeval;) {
		/* order: best first */
		for (int a = 1; a < 4; a++)
			for (int b = a; b > 0 && fx[b] < fx[b - 1]; b--) {
				double t = fx[b];
				fx[b] = fx[b - 1];
				fx[b - 1] = t;
				for (int q = 0; q < 3; q++) {
					t = x[b][q];
					x[b][q] = x[b - 1][q];
					x[b - 1][q] = t;
				}
			}
		if (fx[3] - fx[0] <= 1e-9 * fabs(fx[0]))
			break;
		double c[3] = { 0, 0, 0 }, r[3], e[3], k[3];
		for (int v = 0; v < 3; v++)
			for (int q = 0; q < 3; q++)
				c[q] += x[v][q] / 3;
		for (int q = 0; q < 3; q++)
			r[q] = c[q] + (c[q] - x[3][q]);
		double fr = lobe_cost(f, kind, r, &sc);
		ev++;
		if (fr < fx[0]) {
			for (int q = 0; q < 3; q++)
				e[q] = c[q] + 2 * (c[q] - x[3][q]);
			double fe = lobe_cost(f, kind, e, &sc);
			ev++;
			if (fe < fr) {
				memcpy(x[3], e, sizeof e);
				fx[3] = fe;
			} else {
				memcpy(x[3], r, sizeof r);
				fx[3] = fr;
			}
		} else if (fr < fx[2]) {
			memcpy(x[3], r, sizeof r);
			fx[3] = fr;
		} else {
			for (int q = 0; q < 3; q++)
				k[q] = c[q] + 0.5 * (x[3][q] - c[q]);
			double fk = lobe_cost(f, kind, k, &sc);
			ev++;
			if (fk < fx[3]) {
				memcpy(x[3], k, sizeof k);
				fx[3] = fk;
			} else {
				for (int v = 1; v < 4; v++) {
					for (int q = 0; q < 3; q++)
						x[v][q] = x[0][q] + 0.5 * (x[v][q] - x[0][q]);
					fx[v] = lobe_cost(f, kind, x[v], &sc);
					ev++;
				}
			}
		}
	}
	int best = 0;
	for (int v = 1; v < 4; v++)
		if (fx[v] < fx[best])
			best = v;
	memcpy(p, x[best], 3 * sizeof *p);
	return fx[best];
}

/* Coarse data from the splat, a lobe fitted to it (GGX or Beckmann,
 * whichever fits better), and fill[] := the lobe at the centre of every
 * cell where blend reads it. */
static void
fit_fill(struct mb_ndffit *f, int first)
{
	int R = f->R, G = f->cg, B = f->cb;
	size_t G2 = (size_t)G * G;
	for (size_t g = 0; g < G2; g++)
		f->cd[g] = f->cw[g] = 0;
	for (int j = 0; j < R; j++)
		for (int i = 0; i < R; i++) {
			size_t c = (size_t)j * R + i, g = (size_t)(j / B) * G + i / B;
			if (f->sum[c].den2 > 0)
				f->cd[g] += f->den[c] * f->sum[c].num / f->sum[c].den2;
			f->cw[g] += f->den[c];
		}
	double m0 = 0, mxx = 0, myy = 0, mxy = 0;
	for (size_t g = 0; g < G2; g++) {
		if (f->cw[g] < f->o.prior * B * B * 0.25) {
			f->cw[g] = 0;
			continue;
		}
		f->cd[g] /= f->cw[g];
		const double *h = f->ch + 3 * g;
		double d = f->cd[g] > 0 ? f->cd[g] * h[2] : 0, sx = h[0] / h[2], sy = h[1] / h[2];
		m0 += d;
		mxx += d * sx * sx;
		myy += d * sy * sy;
		mxy += d * sx * sy;
	}
	f->nact = 0;
	for (size_t g = 0; g < G2; g++) {
		if (f->cw[g] <= 0)
			continue;
		const double *h = f->ch + 3 * g;
		f->ahx[f->nact] = h[0];
		f->ahy[f->nact] = h[1];
		f->ahz[f->nact] = h[2];
		f->ad[f->nact] = f->cd[g] > 0 ? f->cd[g] : 0;
		f->aw[f->nact++] = f->cw[g];
	}
	if (first) {
		/* start from the slope moments (a Beckmann lobe has slope variance
		 * alpha^2 / 2 along each axis) */
		double p[3] = { log(0.2), log(0.2), 0 };
		if (m0 > 0) {
			mxx /= m0;
			myy /= m0;
			mxy /= m0;
			double tr = mxx + myy,
			       dt = sqrt(fmax(0, (mxx - myy) * (mxx - myy) / 4 + mxy * mxy));
			double l1 = tr / 2 + dt, l2 = fmax(tr / 2 - dt, 0);
			p[0] = log(fmin(1.5, fmax(0.005, sqrt(2 * l1))));
			p[1] = log(fmin(1.5, fmax(0.005, sqrt(2 * l2))));
			p[2] = 0.5 * atan2(2 * mxy, mxx - myy);
		}
		double pg[3], pb[3];
		memcpy(pg, p, sizeof p);
		memcpy(pb, p, sizeof p);
		double eg = lobe_search(f, MB_NDF_GGX, pg, 80);
		double eb = lobe_search(f, MB_NDF_BECKMANN, pb, 80);
		f->lobe_kind = eb < eg ? MB_NDF_BECKMANN : MB_NDF_GGX;
		memcpy(f->lobe, eb < eg ? pb : pg, sizeof f->lobe);
	} else {
		lobe_search(f, f->lobe_kind, f->lobe, 30);
	}
	double scale = 0;
	if (lobe_cost(f, f->lobe_kind, f->lobe, &scale) == HUGE_VAL)
		scale = 0;
	struct lobe q;
	lobe_set(&q, f->lobe_kind, f->lobe);
	size_t R2 = (size_t)R * R;
	/* where blend takes the data alone (about half the cells at the
	 * default resolution), the fill is never read; a GGX lobe is
	 * evaluated in lanes over the others, FILL_CHUNK at a time */
	enum { FILL_CHUNK = 256 };
	double hx[FILL_CHUNK], hy[FILL_CHUNK], hz[FILL_CHUNK], v[FILL_CHUNK];
	size_t at[FILL_CHUNK];
	int n = 0;
	for (size_t c = 0; c < R2; c++) {
		if (f->den[c] >= f->o.prior && cell_value(&f->sum[c]) > 0)
			continue;
		if (f->lobe_kind != MB_NDF_GGX) {
			f->fill[c] = scale * lobe_d(&q, f->cellh + 3 * c);
			continue;
		}
		hx[n] = f->cellh[3 * c];
		hy[n] = f->cellh[3 * c + 1];
		hz[n] = f->cellh[3 * c + 2];
		at[n++] = c;
		if (n == FILL_CHUNK) {
			ggx_values(&q, hx, hy, hz, n, v);
			for (int k = 0; k < n; k++)
				f->fill[at[k]] = scale * v[k];
			n = 0;
		}
	}
	if (n > 0) {
		ggx_values(&q, hx, hy, hz, n, v);
		for (int k = 0; k < n; k++)
			f->fill[at[k]] = scale * v[k];
	}
}

/* ---- the splat ---- */

struct point {
	int n;
	struct ledcache *led[MB_DEVICE_MAX_LEDS];
	double pi[MB_DEVICE_MAX_LEDS]; /* P(i_l) */
};

/* pi P(o) P(i_l) of sample s of LED l: what divides D F in the model */
static inline double
projected_pair(const struct mb_ndffit *f, const struct point *pt, int l, int s)
{
	return MB_PI * f->po[pt->led[l]->pix[s]] * pt->pi[l];
}

/* the samples of a point the fit uses, LED l's samples c, their values y,
 * sample s (the fit marks the ones it leaves out NaN in ys); a plain loop
 * nest, so continue goes to the next sample */
#define FOR_USED_SAMPLES(f, pt, l, c, y, s)                                \
	for (int l = 0; l < (pt)->n; l++)                                  \
		for (const struct ledcache *c = (pt)->led[l]; c; c = NULL) \
			for (const float *y = (f)->ys[l]; y; y = NULL)     \
				for (int s = 0; s < c->n; s++)             \
					if (!isnan(y[s]))

/* num, den2 := the bilinear sums of the samples for the least-squares
 * cell values c_s D = num / den2: each sample says y = c_s D(h) a with
 * a = F(o.h) / (pi P(o) P(i)).  (den, the sum of the weights, is the same
 * every round: mb_ndffit_point makes it with the samples.) */
static void
splat(struct mb_ndffit *f, const struct point *pt)
{
	size_t R2 = (size_t)f->R * f->R;
	struct cellsum *sum = f->sum;
	memset(sum, 0, R2 * sizeof *sum);
	FOR_USED_SAMPLES(f, pt, l, c, y, s)
	{
		double a = ftab_at(f, 3, c->fnode[s], c->ffrac[s]) / projected_pair(f, pt, l, s);
		double ya = y[s] * a, aa = a * a;
		const int *id = c->idx + 4 * s;
		const float *w = c->w + 4 * s;
		for (int k = 0; k < 4; k++) {
			sum[id[k]].num += w[k] * ya;
			sum[id[k]].den2 += w[k] * aa;
		}
	}
}

/* the table c_s D from num, den and fill (into t): the data where their
 * weight reaches the prior k, the fill making up the weight they lack below
 * it (continuous at den = k).  A cell whose data say D <= 0 (the noise of a
 * lobe's far tail about zero, or a diffuse term read a little high) takes
 * the lobe's value instead of 0: the tails stay continuous with the fill
 * beyond the covered cells, where zeros left holes with sharp edges. */
static void
blend(const struct mb_ndffit *f, float *t)
{
	size_t R2 = (size_t)f->R * f->R;
	double k = f->o.prior;
	for (size_t c = 0; c < R2; c++) {
		double d = f->den[c], x = cell_value(&f->sum[c]);
		if (!(x > 0))
			x = f->fill[c];
		double v = d >= k ? x : (d * x + (k - d) * f->fill[c]) / k;
		t[c] = v > 0 ? (float)v : 0;
	}
}

/* P(o) for every pixel and P(i_l) for every LED from b's shadowing table;
 * b NULL: the cosines (S = 1, the first round).  The views' square
 * coordinates are the same every round: they are made with the views. */
static void
projected(struct mb_ndffit *f, struct point *pt, const struct mb_brdf *b)
{
	for (int k = 0; k < f->nin; k++) {
		int p = f->inside[k];
		const double *o = f->view + 3 * p, *sc = f->viewsc + 2 * p;
		f->po[p] = (float)(b ? mb_brdf_projected_sc(b, o, sc[0], sc[1]) : o[2]);
	}
	for (int l = 0; l < pt->n; l++)
		pt->pi[l] = b ? mb_brdf_projected(b, pt->led[l]->dir) : pt->led[l]->dir[2];
}

/* one round: splat, fill, blend into b's table, normalise, prepare;
 * returns the mass (c_s of the summed channels), 0 if there is none */
static double
round_(struct mb_ndffit *f, struct point *pt, struct mb_brdf *b, int first)
{
	splat(f, pt);
	fit_fill(f, first);
	blend(f, b->ndf.lev[0]);
	double m = mb_ndf_mass(&b->ndf, 0);
	if (!(m > 0) || !isfinite(m) || mb_ndf_normalize_by(&b->ndf, m))
		return 0;
	mb_brdf_prepare(b);
	projected(f, pt, b);
	return m;
}

/*
 * The Fresnel search.  With the shadowing of the last round fixed, each
 * sample says y = x_c a(F), a = F(o.h) / (pi P(o) P(i)) (F the channels'
 * mean), for the value x_c of its heaviest cell c.  For each candidate the
 * cells' least-squares values leave
 *   cost(F) = sum_c [ sum y^2 - (sum y a)^2 / sum a^2 ],
 * which compares residuals of different F fairly.  Only the cells where
 * the lobe is (above ETA_SIGNAL of the peak) count: the samples that are
 * noise about zero would otherwise prefer a flat F (a large F0).
 */
static void
eta_collect(struct mb_ndffit *f, const struct point *pt)
{
	size_t R2 = (size_t)f->R * f->R, cap = 0;
	double top = 0;
	int *id = f->cellid;
	float *t = f->tmp;
	struct etaset *e = &f->es;
	blend(f, t);
	for (size_t c = 0; c < R2; c++)
		if (f->den[c] >= f->o.prior && t[c] > top)
			top = t[c];
	e->n = 0;
	e->ncell = 0;
	e->syy = 0;
	for (size_t c = 0; c < R2; c++)
		id[c] = f->den[c] >= f->o.prior && t[c] >= ETA_SIGNAL * top ? e->ncell++ : -1;
	for (int l = 0; l < pt->n; l++)
		cap += (size_t)pt->led[l]->n;
	if (cap > e->cap) {
		e->s = mb_reallocarray(e->s, cap, sizeof *e->s);
		e->cap = cap;
	}
	FOR_USED_SAMPLES(f, pt, l, c, y, s)
	{
		const float *w = c->w + 4 * s;
		int k = 0;
		for (int q = 1; q < 4; q++)
			if (w[q] > w[k])
				k = q;
		int cell = id[c->idx[4 * s + k]];
		if (cell < 0)
			continue;
		struct etasample *x = &e->s[e->n++];
		x->y = y[s];
		x->fnode = c->fnode[s];
		x->ffrac = c->ffrac[s];
		x->q = (float)(1 / projected_pair(f, pt, l, s));
		x->cell = cell;
		e->syy += (double)y[s] * y[s];
	}
}

static double
eta_cost(struct mb_ndffit *f, struct mb_brdf *b, double s, const double chi[3])
{
	const struct etaset *e = &f->es;
	fresnel_family(b, s, chi);
	ftab_set(f, b);
	memset(e->sya, 0, (size_t)e->ncell * sizeof *e->sya);
	memset(e->saa, 0, (size_t)e->ncell * sizeof *e->saa);
	for (size_t k = 0; k < e->n; k++) {
		const struct etasample *x = &e->s[k];
		double a = ftab_at(f, 3, x->fnode, x->ffrac) * x->q;
		e->sya[x->cell] += x->y * a;
		e->saa[x->cell] += a * a;
	}
	double cost = e->syy;
	for (int c = 0; c < e->ncell; c++)
		if (e->saa[c] > 0)
			cost -= e->sya[c] * e->sya[c] / e->saa[c];
	return cost;
}

/* golden section over log s in [F0_LO, F0_HI]; the best level */
static double
eta_search(struct mb_ndffit *f, struct mb_brdf *t, const double chi[3])
{
	const double g = 0.618033988749895;
	double a = log(F0_LO), d = log(F0_HI);
	double b = d - g * (d - a), c = a + g * (d - a);
	double fb = eta_cost(f, t, exp(b), chi), fc = eta_cost(f, t, exp(c), chi);
	while (d - a > 0.01) {
		if (fb <= fc) {
			d = c;
			c = b;
			fc = fb;
			b = d - g * (d - a);
			fb = eta_cost(f, t, exp(b), chi);
		} else {
			a = b;
			b = c;
			fb = fc;
			c = a + g * (d - a);
			fc = eta_cost(f, t, exp(c), chi);
		}
	}
	return exp(fb <= fc ? b : c);
}

/* ---- a point ---- */

/* the specular model per unit c_s at sample k of LED l, table t, in each
 * of the C channels (a mono point: the mean F).  The table's value and
 * pi P(o) P(i) are the channels' own, so they are read once a sample. */
static inline void
model(const struct mb_ndffit *f, const struct point *pt, int l, int k, const float *t, int C,
	double m[3])
{
	const struct ledcache *c = pt->led[l];
	const int *id = c->idx + 4 * k;
	const float *w = c->w + 4 * k;
	double d = w[0] * t[id[0]] + w[1] * t[id[1]] + w[2] * t[id[2]] + w[3] * t[id[3]];
	double pp = projected_pair(f, pt, l, k);
	int node = c->fnode[k];
	double frac = c->ffrac[k];
#pragma GCC unroll 3
	for (int ch = 0; ch < C; ch++)
		m[ch] = d * ftab_at(f, C == 3 ? ch : 3, node, frac) / pp;
}

/* What a pass over the used samples sums, with m_c channel c's model of
 * the table (a mono point: the mean F) and r_c = rho_c - rho_d,c:
 *   SUMS_FIT       mm[c] = sum m_c^2, sy[c] = sum r_c m_c (c_s, least squares)
 *   SUMS_DIFFUSE   mm[c] too, n[c] the samples, sm[c] = sum m_c,
 *                  sr[c] = sum rho_c, srm[c] = sum rho_c m_c (refit_diffuse)
 *   SUMS_RESIDUAL  e2 = sum over channels of (r_c - c_s,c m_c)^2
 * FIT and DIFFUSE of one table are one pass: the model is the costly part. */
enum { SUMS_FIT = 1, SUMS_DIFFUSE = 2, SUMS_RESIDUAL = 4 };

struct modelsums {
	double mm[3], sy[3], n[3], sm[3], sr[3], srm[3], e2;
};

/* the pass for a constant C and what, so that the sums stay in registers
 * (through pointers, each sample's additions went to memory and back) */
static inline __attribute__((always_inline)) void
model_sums_of(const struct mb_ndffit *f, const struct point *pt, const struct mb_ndffit_slice *s,
	const int C, const float *t, const double *rho_d, const float *cs, const int what,
	struct modelsums *out)
{
	double mm[3] = { 0 }, sy[3] = { 0 }, n[3] = { 0 }, sm[3] = { 0 }, sr[3] = { 0 },
	       srm[3] = { 0 }, e2 = 0;
	FOR_USED_SAMPLES(f, pt, l, lc, y, k)
	{
		const float *rho = s[l].rho + (size_t)C * lc->pix[k];
		double mc[3];
		model(f, pt, l, k, t, C, mc);
#pragma GCC unroll 3
		for (int c = 0; c < C; c++) {
			double m = mc[c];
			double r = rho[c] - rho_d[c];
			if (what & SUMS_RESIDUAL) {
				double e = r - cs[C == 3 ? c : 0] * m;
				e2 += e * e;
			}
			if (what & (SUMS_FIT | SUMS_DIFFUSE))
				mm[c] += m * m;
			if (what & SUMS_FIT)
				sy[c] += r * m;
			if (what & SUMS_DIFFUSE) {
				n[c]++;
				sm[c] += m;
				sr[c] += rho[c];
				srm[c] += rho[c] * m;
			}
		}
	}
	for (int c = 0; c < 3; c++) {
		out->mm[c] = mm[c];
		out->sy[c] = sy[c];
		out->n[c] = n[c];
		out->sm[c] = sm[c];
		out->sr[c] = sr[c];
		out->srm[c] = srm[c];
	}
	out->e2 = e2;
}

/* the sums of what (one of the three, or FIT | DIFFUSE) over the used
 * samples, table t, c_s cs (RESIDUAL only) */
static void
model_sums(const struct mb_ndffit *f, const struct point *pt, const struct mb_ndffit_slice *s,
	int C, const float *t, const double *rho_d, const float *cs, int what, struct modelsums *out)
{
#define MODEL_SUMS(C_, W_) model_sums_of(f, pt, s, C_, t, rho_d, cs, W_, out)
	if (C == 3)
		what == SUMS_FIT  ? MODEL_SUMS(3, SUMS_FIT)
		: what == SUMS_RESIDUAL ? MODEL_SUMS(3, SUMS_RESIDUAL)
					: MODEL_SUMS(3, SUMS_FIT | SUMS_DIFFUSE);
	else
		what == SUMS_FIT  ? MODEL_SUMS(1, SUMS_FIT)
		: what == SUMS_RESIDUAL ? MODEL_SUMS(1, SUMS_RESIDUAL)
					: MODEL_SUMS(1, SUMS_FIT | SUMS_DIFFUSE);
#undef MODEL_SUMS
}

/*
 * rho_d and c_s per channel at once: eq. 19's minimum filter reads a wide
 * lobe's tails as diffuse (gold GGX 0.2: rho_d 0.03 of nothing), which the
 * specular's subtraction then turns into negative tails.  With the NDF and
 * F fixed each channel is rho_c = a + b m_c, least squares in (a, b), a >= 0.
 * From the DIFFUSE sums of ms; returns 1 when a channel's diffuse moved by
 * more than 2% of its specular level or 1e-4 (the caller refits with it),
 * 0 when not.
 */
static int
refit_diffuse(const struct modelsums *ms, int C, double *rho_d)
{
	const double *n = ms->n, *sm = ms->sm, *smm = ms->mm, *sr = ms->sr, *srm = ms->srm;
	int moved = 0;
	for (int c = 0; c < C; c++) {
		double det = n[c] * smm[c] - sm[c] * sm[c], a, bb;
		if (!(det > 0))
			continue;
		a = (smm[c] * sr[c] - sm[c] * srm[c]) / det;
		bb = (n[c] * srm[c] - sm[c] * sr[c]) / det;
		if (a < 0 || !(bb > 0)) {
			a = 0;
			bb = smm[c] > 0 ? srm[c] / smm[c] : 0;
		}
		if (!isfinite(a))
			continue;
		if (fabs(a - rho_d[c]) > fmax(1e-4, 0.02 * bb * sm[c] / n[c]))
			moved = 1;
		rho_d[c] = a;
	}
	return moved;
}

/* the specular samples' values: each used sample's channel sum less rho_d */
static void
specular_values(struct mb_ndffit *f, const struct point *pt, const struct mb_ndffit_slice *s, int C,
	const double *rho_d)
{
	double rd = 0;
	for (int c = 0; c < C; c++)
		rd += rho_d[c];
	for (int l = 0; l < pt->n; l++) {
		const struct ledcache *lc = pt->led[l];
		float *y = f->ys[l];
		for (int k = 0; k < lc->n; k++) {
			double v = 0;
			if (isnan(y[k]))
				continue;
			for (int c = 0; c < C; c++)
				v += s[l].rho[(size_t)C * lc->pix[k] + c];
			y[k] = (float)(v - rd);
		}
	}
}

/* c_s per channel from ms's FIT sums: least squares of each channel's
 * specular samples against the unit-c_s model of the shared NDF; -1 if
 * there is no model */
static int
cs_from_sums(const struct modelsums *ms, int C, struct mb_brdf *b)
{
	for (int c = 0; c < 3; c++) {
		int q = C == 3 ? c : 0;
		if (!(ms->mm[q] > 0))
			return -1;
		double v = ms->sy[q] / ms->mm[q];
		b->c_s[c] = (float)(v > 0 ? v : 0);
	}
	return 0;
}

/* c_s per channel (cs_from_sums) for b's table */
static int
fit_cs(const struct mb_ndffit *f, const struct point *pt, const struct mb_ndffit_slice *s, int C,
	const double *rho_d, struct mb_brdf *b)
{
	struct modelsums ms;
	model_sums(f, pt, s, C, b->ndf.lev[0], rho_d, NULL, SUMS_FIT, &ms);
	return cs_from_sums(&ms, C, b);
}

const char *
mb_ndffit_point(struct mb_ndffit *f, int n, const struct mb_ndffit_slice *s, int channels,
	struct mb_brdf *b, uint8_t *cov, struct mb_ndffit_info *info)
{
	int C = channels;
	size_t R2 = (size_t)f->R * f->R;
	struct point pt = { .n = n };
	double rho_d[3] = { 0, 0, 0 };

	memset(info, 0, sizeof *info);
	info->albedo_scale = 1;
	if (n < 1 || n > MB_DEVICE_MAX_LEDS || (C != 1 && C != 3))
		return "bad slice count or channels";
	for (int l = 0; l < n; l++)
		if (!(pt.led[l] = led_samples(f, s[l].light)))
			return "more LED directions than the device has";

	/* eq. 19: rho_d per channel, the mean over LEDs of the minimum */
	{
		int used[3] = { 0, 0, 0 };
		for (int l = 0; l < n; l++) {
			double m[3];
			box_min(f, &s[l], C, f->sat, f->satc, m);
			for (int c = 0; c < C; c++)
				if (m[c] != HUGE_VAL) {
					rho_d[c] += m[c];
					used[c]++;
				}
		}
		for (int c = 0; c < C; c++)
			rho_d[c] = used[c] && rho_d[c] > 0 ? rho_d[c] / used[c] : 0;
	}

	/* eq. 20: the specular samples, summed over channels (one shared NDF) */
	double total2 = 0, spec2 = 0;
	long used = 0;
	double rd = 0;
	for (int c = 0; c < C; c++)
		rd += rho_d[c];
	for (size_t c = 0; c < R2; c++) {
		f->ohcell[c] = 2;
		f->den[c] = 0;
	}
	for (int l = 0; l < n; l++) {
		const struct ledcache *lc = pt.led[l];
		float *y = f->ys[l];
		for (int k = 0; k < lc->n; k++) {
			int p = lc->pix[k];
			/* saturated pixels (3) enter with their value, a lower
			 * bound: they are a lobe's peak, which the fill would
			 * otherwise guess */
			if (s[l].valid[p] == 0) {
				y[k] = NAN;
				continue;
			}
			double v = 0;
			for (int c = 0; c < C; c++) {
				double r = s[l].rho[(size_t)C * p + c];
				v += r;
				total2 += r * r;
			}
			if (!isfinite(v))
				return "reflectance not finite";
			y[k] = (float)(v - rd);
			for (int q = 0; q < 4; q++) {
				int c = lc->idx[4 * k + q];
				f->den[c] += lc->w[4 * k + q];
				if (lc->w[4 * k + q] > 0 && lc->oh[k] < f->ohcell[c])
					f->ohcell[c] = lc->oh[k];
			}
			used++;
			if (y[k] > 0)
				spec2 += (double)y[k] * y[k];
		}
	}
	info->samples = used;
	/* unreliable samples (valid 3: saturated or dark in every exposure)
	 * at least as bright as the brightest measured one are a clipped peak */
	{
		double top = 0;
		for (int l = 0; l < n; l++)
			for (int k = 0; k < pt.led[l]->n; k++) {
				int p = pt.led[l]->pix[k];
				if ((s[l].valid[p] == 1 || s[l].valid[p] == 2) && f->ys[l][k] > top)
					top = f->ys[l][k];
			}
		for (int l = 0; l < n; l++)
			for (int k = 0; k < pt.led[l]->n; k++)
				if (s[l].valid[pt.led[l]->pix[k]] == 3 && top > 0 &&
					f->ys[l][k] >= top)
					info->saturated++;
	}
	if (used < 16)
		return "too few measured samples";

	if (b->ndf.res != f->R)
		return "representative of the wrong resolution";
	for (int c = 0; c < 3; c++)
		b->rho_d[c] = (float)rho_d[C == 3 ? c : 0];
	mb_brdf_set_eta(b, f->o.eta > 1 ? f->o.eta : f->o.eta_none > 1 ? f->o.eta_none : 1.5);
	if (!(spec2 > DIFFUSE_ONLY * total2)) {
		/* no specular to speak of: a diffuse (or black) BRDF, c_s = 0 and
		 * the cosine NDF so that the record stays valid */
		for (size_t c = 0; c < R2; c++)
			b->ndf.lev[0][c] = (float)(1 / MB_PI);
		mb_ndf_normalize(&b->ndf);
		mb_brdf_prepare(b);
		for (int c = 0; c < 3; c++)
			b->c_s[c] = 0;
		memset(cov, 0, R2);
		return NULL;
	}

	projected(f, &pt, NULL);
	mb_brdf_set_eta(b, f->o.eta > 1 ? f->o.eta : f->o.eta0);
	ftab_set(f, b);
	for (int it = 0; it < f->o.iters; it++)
		if (!round_(f, &pt, b, it == 0))
			return "no specular mass";
	if (!(f->o.eta > 1)) {
		/* each channel's level at normal incidence from the rounds' F,
		 * its colour, the prior's level; then the search */
		double chi[3], level = 0, s_prior, s_best, c0, c1;
		if (fit_cs(f, &pt, s, C, rho_d, b))
			return "no specular mass";
		for (int c = 0; c < 3; c++) {
			chi[c] = b->c_s[c] * f->ft[c][FTAB];
			level += chi[c] / 3;
		}
		for (int c = 0; c < 3; c++)
			chi[c] = level > 0 ? chi[c] / level : 1;
		s_prior = prior_level(level);
		eta_collect(f, &pt);
		s_best = eta_search(f, b, chi);
		c0 = eta_cost(f, b, s_prior, chi);
		c1 = eta_cost(f, b, s_best, chi);
		info->eta_gain = c0 > 0 ? (c0 - c1) / c0 : 0;
		info->fresnel_fitted = info->eta_gain >= f->o.eta_gain;
		info->fresnel_bound = info->fresnel_fitted &&
			(s_best <= F0_LO * 1.02 || s_best >= F0_HI * 0.98);
		if (info->fresnel_fitted)
			fresnel_family(b, s_best, chi);
		else if (f->o.eta_none > 1)
			mb_brdf_set_eta(b, f->o.eta_none);
		else
			fresnel_family(b, s_prior, chi);
		ftab_set(f, b);
		if (!round_(f, &pt, b, 0))
			return "no specular mass";
		if (!info->fresnel_fitted && !(f->o.eta_none > 1)) {
			/* the level was read through the rounds' dielectric F, which
			 * rises over the measured angles where a metal's does not:
			 * read it again through the prior's own F, once */
			if (fit_cs(f, &pt, s, C, rho_d, b))
				return "no specular mass";
			level = 0;
			for (int c = 0; c < 3; c++)
				level += b->c_s[c] * f->ft[c][FTAB] / 3;
			fresnel_family(b, prior_level(level), chi);
			ftab_set(f, b);
			if (!round_(f, &pt, b, 0))
				return "no specular mass";
		}
	}

	/* c_s per channel, then the residual of the whole model, per channel,
	 * relative to the data */
	struct modelsums ms;
	model_sums(f, &pt, s, C, b->ndf.lev[0], rho_d, NULL, SUMS_FIT | SUMS_DIFFUSE, &ms);
	if (cs_from_sums(&ms, C, b))
		return "no specular mass";
	if (refit_diffuse(&ms, C, rho_d)) {
		specular_values(f, &pt, s, C, rho_d);
		if (!round_(f, &pt, b, 0) || fit_cs(f, &pt, s, C, rho_d, b))
			return "no specular mass";
		for (int c = 0; c < 3; c++)
			b->rho_d[c] = (float)rho_d[C == 3 ? c : 0];
	}
	/* energy: a directional albedo above 1 at some view (a fit's c_s, or
	 * the fill's tails toward grazing, beyond what the surface can send
	 * back) is scaled down to 1 in the channels that break it */
	{
		double a[3];
		info->albedo = mb_brdf_albedo_max(b, a, &info->albedo_theta);
		info->albedo_scale = 1;
		for (int c = 0; c < 3; c++) {
			double diffuse = MB_PI * b->rho_d[c], spec = a[c] - diffuse;
			if (!(a[c] > 1))
				continue;
			if (diffuse >= 1) {
				b->rho_d[c] = (float)(0.999 / MB_PI);
				diffuse = 0.999;
			}
			double k = spec > 0 ? fmax(0, (1 - diffuse) / spec) : 0;
			b->c_s[c] = (float)(b->c_s[c] * k);
			info->albedo_scale = fmin(info->albedo_scale, k);
		}
	}
	model_sums(f, &pt, s, C, b->ndf.lev[0], rho_d, b->c_s, SUMS_RESIDUAL, &ms);
	info->residual = ms.e2 / total2;
	long ncov = 0;
	for (size_t c = 0; c < R2; c++) {
		/* 0, or 1 + the largest angle between o and h measured in
		 * the cell, degrees */
		cov[c] = 0;
		if (f->den[c] >= f->o.prior && f->ohcell[c] <= 1) {
			double td = acos(fmax(0, f->ohcell[c])) * 180 / MB_PI;
			cov[c] = (uint8_t)(1 + fmin(89, floor(td + 0.5)));
			ncov++;
		}
	}
	info->covered = (double)ncov / (double)R2;
	info->lobe_kind = f->lobe_kind;
	info->lobe[0] = exp(f->lobe[0]);
	info->lobe[1] = exp(f->lobe[1]);
	info->lobe[2] = f->lobe[2];
	for (size_t c = 0; c < R2; c++)
		if (!isfinite(b->ndf.lev[0][c]))
			return "fit not finite";
	for (int c = 0; c < 3; c++)
		if (!isfinite(b->c_s[c]) || !isfinite(b->rho_d[c]))
			return "fit not finite";
	if (!(info->residual <= f->o.max_residual))
		return "fit residual too large";
	return NULL;
}
