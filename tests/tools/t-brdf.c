/*
 * t-brdf - unit checks of the BRDF model library (lib/brdf/shirley-chiu.c, ndf.c, brdf.c,
 * brdfvec.c), driven by tests/brdf.test.  Each subcommand prints figures as
 * "name value" lines; the script holds the limits and their reasons.
 *
 *   t-brdf sc         Shirley-Chiu round trips, continuity, equal area
 *   t-brdf ndf        tabulated vs analytic NDFs, mass, narrow lobes
 *   t-brdf shadow     S(k) against Smith's G1, bounds, monotonicity
 *   t-brdf model      reciprocity, Fresnel, albedo bound
 *   t-brdf fresnel    the conductor's Fresnel against complex arithmetic,
 *                     its dielectric limit, the edge-tint map, per-channel F
 *   t-brdf frame      frames and rotated evaluation
 *   t-brdf vec        BRDF vector distances and near-mirror lobes
 *   t-brdf lightset   mb_lightset_eval against mb_brdf_eval_lights
 *   t-brdf speed      evaluation speed (reported, never asserted)
 *   t-brdf write FILE [bad]   a stream of two representatives (bad: broken
 *                     second record: negndf, eta, nanrho, mass)
 *   t-brdf read FILE  read representatives back; check vs. the originals
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mb.h"


static double
dot(const double a[3], const double b[3])
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void
sph(double theta, double phi, double d[3])
{
	d[0] = sin(theta) * cos(phi);
	d[1] = sin(theta) * sin(phi);
	d[2] = cos(theta);
}

/* solid angle of the triangle (a, b, c) on the unit sphere (Van Oosterom &
 * Strackee) */
static double
triangle_solid_angle(const double a[3], const double b[3], const double c[3])
{
	double bc[3] = { b[1] * c[2] - b[2] * c[1], b[2] * c[0] - b[0] * c[2],
		b[0] * c[1] - b[1] * c[0] };
	double num = dot(a, bc);
	double den = 1 + dot(a, b) + dot(b, c) + dot(c, a);
	return 2 * atan2(fabs(num), den);
}

static void
cmd_sc(void)
{
	double maxrt = 0, maxrt2 = 0, maxnorm = 0, maxjump = 0, maxarea = 0;
	int n = 400;

	/* square -> hemisphere -> square on a grid that includes the edges */
	for (int j = 0; j <= n; j++)
		for (int i = 0; i <= n; i++) {
			double u = (double)i / n, v = (double)j / n, d[3], u2, v2;
			mb_sc_to_dir(u, v, d);
			maxnorm = fmax(maxnorm, fabs(sqrt(dot(d, d)) - 1));
			mb_sc_from_dir(d, &u2, &v2);
			/* the map is injective on the closed square, border included */
			maxrt = fmax(maxrt, fmax(fabs(u - u2), fabs(v - v2)));
			/* continuity: a step of 1/n moves the direction by a bounded
			 * amount (no seams, no jumps across wedge boundaries) */
			if (i > 0) {
				double e[3];
				mb_sc_to_dir((double)(i - 1) / n, v, e);
				double dd[3] = { d[0] - e[0], d[1] - e[1], d[2] - e[2] };
				maxjump = fmax(maxjump, sqrt(dot(dd, dd)) * n);
			}
			if (j > 0) {
				double e[3];
				mb_sc_to_dir(u, (double)(j - 1) / n, e);
				double dd[3] = { d[0] - e[0], d[1] - e[1], d[2] - e[2] };
				maxjump = fmax(maxjump, sqrt(dot(dd, dd)) * n);
			}
		}
	/* hemisphere -> square -> hemisphere at random directions */
	struct mb_rng rng;
	mb_rng_seed(&rng, 1);
	for (int k = 0; k < 100000; k++) {
		double d[3], e[3], u, v;
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), d);
		mb_sc_from_dir(d, &u, &v);
		mb_sc_to_dir(u, v, e);
		double dd[3] = { d[0] - e[0], d[1] - e[1], d[2] - e[2] };
		maxrt2 = fmax(maxrt2, sqrt(dot(dd, dd)));
	}
	/* equal area: each cell of an 8 x 8 and a 5 x 5 table, as a spherical
	 * polygon (256 points an edge) fanned from its centre */
	for (int m = 5; m <= 8; m += 3)
		for (int j = 0; j < m; j++)
			for (int i = 0; i < m; i++) {
				int e = 256;
				double c[3], p[3], q[3], area = 0;
				mb_sc_to_dir((i + 0.5) / m, (j + 0.5) / m, c);
				for (int s = 0; s < 4 * e; s++) {
					double t0 = (double)s / e, t1 = (double)(s + 1) / e,
					       uv[2][2];
					for (int w = 0; w < 2; w++) {
						double t = w ? t1 : t0, uu, vv;
						int side = (int)t;
						double f = t - side;
						if (side == 4) {
							side = 3;
							f = 1;
						}
						switch (side) {
						case 0:
							uu = i + f;
							vv = j;
							break;
						case 1:
							uu = i + 1;
							vv = j + f;
							break;
						case 2:
							uu = i + 1 - f;
							vv = j + 1;
							break;
						default:
							uu = i;
							vv = j + 1 - f;
							break;
						}
						uv[w][0] = uu / m;
						uv[w][1] = vv / m;
					}
					mb_sc_to_dir(uv[0][0], uv[0][1], p);
					mb_sc_to_dir(uv[1][0], uv[1][1], q);
					area += triangle_solid_angle(c, p, q);
				}
				maxarea = fmax(maxarea, fabs(area / (2 * MB_PI / (m * m)) - 1));
			}
	printf("sc_norm_err %.3g\n", maxnorm);
	printf("sc_roundtrip_square %.3g\n", maxrt);
	printf("sc_roundtrip_dir %.3g\n", maxrt2);
	printf("sc_max_stretch %.4g\n", maxjump);
	printf("sc_area_relerr %.3g\n", maxarea);
}

/* mass of a table through its lookup: 4 x 4 midpoints per cell, times the
 * cosine, optionally only within theta < cap */
static double
lookup_mass(const struct mb_ndf *t, double cap)
{
	int n = t->res, s = 4;
	double sum = 0, cz = cos(cap);

	for (int j = 0; j < n * s; j++)
		for (int i = 0; i < n * s; i++) {
			double u = (i + 0.5) / (n * s), v = (j + 0.5) / (n * s), h[3];
			mb_sc_to_dir(u, v, h);
			if (h[2] < cz)
				continue;
			sum += mb_ndf_lookup(t, 0, u, v) * h[2];
		}
	return sum * 2 * MB_PI / ((double)n * s * n * s);
}

static void
cmd_ndf(void)
{
	static const struct mb_ndf_param rough[] = {
		{ MB_NDF_GGX, 0.3, 0.3, 0, 0 },
		{ MB_NDF_GGX, 0.2, 0.45, 0.5, 0 },
		{ MB_NDF_BECKMANN, 0.3, 0.3, 0, 0 },
		{ MB_NDF_BECKMANN, 0.25, 0.4, -1.0, 0 },
	};
	static const double alphas[] = { 0.3, 0.05, 0.01, 0.005, 0.002 };
	struct mb_ndf t;
	double maxrel = 0, maxrel_off = 0, maxmass = 0, maxmass_pyr = 0, maxcap = 0;

	mb_ndf_init(&t, MB_NDF_RES_DEFAULT);
	/* rough lobes: cell averages vs analytic values at cell centres */
	for (size_t k = 0; k < sizeof rough / sizeof rough[0]; k++) {
		mb_ndf_tabulate(&t, &rough[k], 0);
		int n = t.res;
		for (int j = 0; j < n; j++)
			for (int i = 0; i < n; i++) {
				double h[3];
				mb_sc_to_dir((i + 0.5) / n, (j + 0.5) / n, h);
				double a = mb_ndf_analytic(&rough[k], h);
				/* Beckmann's far tail underflows float: compare where
				 * D > 1e-3 (the peaks are about 3.5) */
				if (a < 1e-3)
					continue;
				double e = fabs(t.lev[0][(size_t)j * n + i] - a) / a;
				maxrel = fmax(maxrel, e);
				if (abs(i - j) > 1 && abs(i + j - (n - 1)) > 1)
					maxrel_off = fmax(maxrel_off, e);
			}
	}
	/* mass conservation and cap mass, down to near-mirror lobes */
	for (int kind = 0; kind < 2; kind++)
		for (size_t k = 0; k < sizeof alphas / sizeof alphas[0]; k++) {
			struct mb_ndf_param p = { kind ? MB_NDF_BECKMANN : MB_NDF_GGX, alphas[k],
				alphas[k], 0, 0 };
			mb_ndf_tabulate(&t, &p, 0);
			maxmass = fmax(maxmass, fabs(lookup_mass(&t, MB_PI) - 1));
			for (int l = 1; l < t.nlev; l++)
				maxmass_pyr = fmax(maxmass_pyr, fabs(mb_ndf_mass(&t, l) - 1));
			if (kind == 0) {
				/* GGX: the mass within theta0 is tan^2 / (alpha^2 + tan^2);
				 * a cap of 20 alpha or 0.1 rad, whichever is larger */
				double cap = fmax(20 * alphas[k], 0.1), t2 = tan(cap) * tan(cap);
				double want = t2 / (alphas[k] * alphas[k] + t2);
				maxcap = fmax(maxcap, fabs(lookup_mass(&t, cap) - want));
			}
		}
	/* a tilted anisotropic narrow lobe: the satin's two peaks sit at +-tilt
	 * along the lobe x axis (here turned by 30 degrees) */
	struct mb_ndf_param sat = { MB_NDF_SATIN, 0.02, 0.08, 30 * MB_PI / 180, 25 * MB_PI / 180 };
	mb_ndf_tabulate(&t, &sat, 0);
	double best = 0, bestth = 0, sym = 0;
	for (int s = -900; s <= 900; s++) {
		double th = s * MB_PI / 1800, h[3], g[3];
		sph(fabs(th), th < 0 ? sat.angle + MB_PI : sat.angle, h);
		sph(fabs(th), th < 0 ? sat.angle : sat.angle + MB_PI, g);
		double d = mb_ndf_eval(&t, h, 0), e = mb_ndf_eval(&t, g, 0);
		if (d > best) {
			best = d;
			bestth = fabs(th);
		}
		sym = fmax(sym, fabs(d - e) / fmax(d, 1e-12) * (d > 1e-3 * best));
	}
	/* the text form mb-synth uses for base materials */
	struct mb_ndf_param q;
	int parse_ok = !mb_ndf_param_parse("ggx:0.1", &q) && q.ay == 0.1 && q.kind == MB_NDF_GGX &&
		!mb_ndf_param_parse("beckmann:0.1,0.3,90", &q) && q.ay == 0.3 &&
		fabs(q.angle - MB_PI / 2) < 1e-12 && !mb_ndf_param_parse("satin:0.05,0.2,25", &q) &&
		fabs(q.tilt - 25 * MB_PI / 180) < 1e-12 && mb_ndf_param_parse("ggx:0", &q) &&
		mb_ndf_param_parse("ggx:0.1,", &q) && mb_ndf_param_parse("satin:0.1", &q) &&
		mb_ndf_param_parse("phong:1", &q) && mb_ndf_param_parse("ggx:0.1,0.1,0,4", &q);
	printf("ndf_param_parse_ok %d\n", parse_ok);
	printf("ndf_rough_relerr %.3g\n", maxrel);
	printf("ndf_rough_relerr_offdiag %.3g\n", maxrel_off);
	printf("ndf_mass_err %.3g\n", maxmass);
	printf("ndf_pyramid_mass_err %.3g\n", maxmass_pyr);
	printf("ndf_cap_mass_err %.3g\n", maxcap);
	printf("ndf_levels %d\n", t.nlev);
	printf("satin_peak_err_deg %.3g\n", fabs(bestth - sat.tilt) * 180 / MB_PI);
	printf("satin_asym %.3g\n", sym);
	mb_ndf_free(&t);
}

static double
smith_ggx(double a, double th)
{
	double t = tan(th);
	return 2 / (1 + sqrt(1 + a * a * t * t));
}

static double
smith_beckmann(double a, double th)
{
	double c = 1 / (a * tan(th));
	double lambda = (erf(c) - 1) / 2 + exp(-c * c) / (2 * c * sqrt(MB_PI));
	return 1 / (1 + lambda);
}

static void
cmd_shadow(void)
{
	static const float zero[3] = { 0, 0, 0 }, one[3] = { 1, 1, 1 };
	struct mb_brdf b;
	double maxsmith = 0, maxs = 0, s_n = 0, incr = 0, grazing = 0;

	for (int kind = 0; kind < 2; kind++)
		for (int r = 0; r < 2; r++) {
			double a = r ? 0.5 : 0.2;
			struct mb_ndf_param p = { kind ? MB_NDF_BECKMANN : MB_NDF_GGX, a, a, 0, 0 };
			mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &p, zero, one, 1.5);
			double n[3] = { 0, 0, 1 };
			s_n = fmax(s_n, fabs(mb_brdf_shadow(&b, n) - 1));
			for (int deg = 1; deg <= 80; deg++)
				for (int az = 0; az < 8; az++) {
					double k[3];
					sph(deg * MB_PI / 180, az * MB_PI / 4 + 0.1, k);
					double want = kind ? smith_beckmann(a, deg * MB_PI / 180)
							   : smith_ggx(a, deg * MB_PI / 180);
					maxsmith = fmax(maxsmith,
						fabs(mb_brdf_shadow(&b, k) - want) / want);
				}
			mb_brdf_free(&b);
		}
	/* anisotropic and narrow lobes: S <= 1, non-increasing toward grazing */
	struct mb_ndf_param ps[] = {
		{ MB_NDF_GGX, 0.1, 0.5, 0.3, 0 },
		{ MB_NDF_GGX, 0.003, 0.003, 0, 0 },
		{ MB_NDF_SATIN, 0.1, 0.3, 0, 0.4 },
	};
	for (size_t q = 0; q < sizeof ps / sizeof ps[0]; q++) {
		mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &ps[q], zero, one, 1.5);
		for (int az = 0; az < 16; az++) {
			double prev = 2;
			for (int s = 0; s <= 900; s++) {
				double k[3];
				sph(s * MB_PI / 1800 * 0.9999, az * MB_PI / 8, k);
				double v = mb_brdf_shadow(&b, k);
				maxs = fmax(maxs, v);
				incr = fmax(incr, v - prev);
				prev = v;
			}
			if (q == 0)
				grazing = fmax(grazing, prev);
		}
		mb_brdf_free(&b);
	}
	printf("shadow_smith_relerr %.3g\n", maxsmith);
	printf("shadow_normal_err %.3g\n", s_n);
	printf("shadow_max %.6g\n", maxs);
	printf("shadow_max_increase %.3g\n", incr);
	printf("shadow_grazing %.3g\n", grazing);
}

/* directional albedo of the specular term at view o: an 800 x 800
 * Shirley-Chiu midpoint rule over i (equal-area: every sample 2pi/n^2) */
static double
albedo(const struct mb_brdf *b, const double o[3])
{
	int n = 800;
	double sum = 0;

	for (int j = 0; j < n; j++)
		for (int i = 0; i < n; i++) {
			double d[3], rgb[3];
			mb_sc_to_dir((i + 0.5) / n, (j + 0.5) / n, d);
			mb_brdf_eval(b, NULL, o, d, 0, rgb);
			sum += rgb[1] * d[2];
		}
	return sum * 2 * MB_PI / ((double)n * n);
}

static void
cmd_model(void)
{
	static const float zero[3] = { 0, 0, 0 }, cs[3] = { 0.5f, 1, 2 },
			   rd[3] = { 0.1f, 0.2f, 0.05f };
	struct mb_ndf_param p = { MB_NDF_GGX, 0.15, 0.4, 0.7, 0 };
	struct mb_brdf b;
	struct mb_rng rng;
	double recip = 0, chan = 0, below = 0, diffuse = 0;

	mb_rng_seed(&rng, 7);
	mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &p, rd, cs, 1.5);
	for (int k = 0; k < 20000; k++) {
		double o[3], i[3], a[3], c[3];
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), o);
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), i);
		double fp = k % 2 ? 0.01 : 0;
		mb_brdf_eval(&b, NULL, o, i, fp, a);
		mb_brdf_eval(&b, NULL, i, o, fp, c);
		for (int ch = 0; ch < 3; ch++)
			recip = fmax(recip, fabs(a[ch] - c[ch]) / a[ch]);
		/* the channels differ only by rho_d and c_s */
		chan = fmax(chan,
			fabs((a[2] - rd[2]) / cs[2] - (a[0] - rd[0]) / cs[0]) /
				fmax((a[0] - rd[0]) / cs[0], 1e-30));
		i[2] = -i[2];
		mb_brdf_eval(&b, NULL, o, i, 0, c);
		below = fmax(below, fabs(c[0]) + fabs(c[1]) + fabs(c[2]));
	}
	/* far from any lobe only the diffuse term is left */
	{
		double o[3], i[3], c[3];
		sph(0.2, 0, o);
		sph(1.4, 0, i);
		struct mb_brdf m;
		struct mb_ndf_param sharp = { MB_NDF_GGX, 0.01, 0.01, 0, 0 };
		mb_brdf_analytic(&m, 100, &sharp, rd, cs, 1.5);
		mb_brdf_eval(&m, NULL, o, i, 0, c);
		diffuse = fabs(c[1] - rd[1]);
		mb_brdf_free(&m);
	}
	mb_brdf_free(&b);
	printf("reciprocity_relerr %.3g\n", recip);
	printf("channel_relerr %.3g\n", chan);
	printf("below_horizon %.3g\n", below);
	printf("diffuse_only_err %.3g\n", diffuse);

	/* Fresnel: eta = 1.5 at normal incidence is ((eta-1)/(eta+1))^2 = 0.04,
	 * 1 at grazing; the mean of the s and p formulas at 45 degrees */
	double c45 = cos(MB_PI / 4), s45 = sin(MB_PI / 4), ct = sqrt(1 - s45 * s45 / 2.25);
	double rs = (c45 - 1.5 * ct) / (c45 + 1.5 * ct), rp = (ct - 1.5 * c45) / (ct + 1.5 * c45);
	printf("fresnel_normal_err %.3g\n", fabs(mb_fresnel(1.5, 1) - 0.04));
	printf("fresnel_45_err %.3g\n", fabs(mb_fresnel(1.5, c45) - 0.5 * (rs * rs + rp * rp)));
	printf("fresnel_grazing %.6g\n", mb_fresnel(1.5, 0));

	/* albedo: with F = 1 and c_s = 1 it is at most 4/pi (see brdf.test) */
	static const float one[3] = { 1, 1, 1 };
	double worst = 0, normal_ratio = 0, worst_f = 0;
	static const double alphas[] = { 0.05, 0.3, 0.8 };
	for (size_t q = 0; q < 3; q++) {
		struct mb_ndf_param g = { MB_NDF_GGX, alphas[q], alphas[q], 0, 0 };
		mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &g, zero, one, 0);
		for (int deg = 0; deg <= 75; deg += 15) {
			double o[3];
			sph(deg * MB_PI / 180, 0.3, o);
			double a = albedo(&b, o) / (4 / MB_PI);
			worst = fmax(worst, a);
			if (deg == 0 && q == 1)
				normal_ratio = a;
		}
		mb_brdf_set_eta(&b, 1.5);
		for (int deg = 0; deg <= 75; deg += 25) {
			double o[3];
			sph(deg * MB_PI / 180, 0.3, o);
			worst_f = fmax(worst_f, albedo(&b, o) / (4 / MB_PI));
		}
		mb_brdf_free(&b);
	}
	printf("albedo_max_over_bound %.4g\n", worst);
	/* the same from 1D quadrature: o = n sees h at theta reflect to
	 * i at 2 theta, so albedo / (4/pi) = 2 pi int_0^{pi/4} D G1(2 theta)
	 * cos sin dtheta with Smith's G1 (which S equals for GGX) */
	double ref = 0, a = 0.3;
	int steps = 20000;
	for (int s = 0; s < steps; s++) {
		double th = (s + 0.5) / steps * MB_PI / 4, c = cos(th), t2 = tan(th) * tan(th);
		double d = 1 /
			(MB_PI * a * a * c * c * c * c * (1 + t2 / (a * a)) * (1 + t2 / (a * a)));
		ref += d * smith_ggx(a, 2 * th) * c * sin(th) * 2 * MB_PI * (MB_PI / 4 / steps);
	}
	printf("albedo_normal_a03 %.4g\n", normal_ratio);
	printf("albedo_normal_a03_relerr %.3g\n", fabs(normal_ratio - ref) / ref);
	printf("albedo_fresnel_max_over_bound %.4g\n", worst_f);
	/* mb_brdf_albedo (half-vector cells of a pyramid level) against the
	 * 800^2 light quadrature, a conductor and a dielectric, rough and
	 * sharp, normal to grazing views; and a Lambertian's albedo */
	{
		static const double al[] = { 0.05, 0.4 };
		static const float au_n[3] = { 0.109f, 0.292f, 1.473f },
				   au_k[3] = { 3.529f, 2.391f, 1.770f };
		double err = 0, lam[3], th;
		for (size_t q = 0; q < 2; q++)
			for (int cond = 0; cond < 2; cond++) {
				struct mb_ndf_param g = { MB_NDF_GGX, al[q], al[q] * 0.5, 0.3, 0 };
				mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &g, zero, one, 1.5);
				if (cond) {
					memcpy(b.ior, au_n, sizeof au_n);
					memcpy(b.kappa, au_k, sizeof au_k);
				}
				for (int deg = 0; deg <= 80; deg += 40) {
					double o[3], a[3];
					sph(deg * MB_PI / 180, 0.7, o);
					mb_brdf_albedo(&b, NULL, o, a);
					double ref = albedo(&b, o);
					err = fmax(err, fabs(a[1] - ref) / ref);
				}
				mb_brdf_free(&b);
			}
		printf("albedo_cells_vs_quadrature_relerr %.3g\n", err);
		static const float grey[3] = { 0.2f, 0.25f, 0.3f };
		struct mb_ndf_param g = { MB_NDF_GGX, 0.3, 0.3, 0, 0 };
		mb_brdf_analytic(&b, 64, &g, grey, zero, 1.5);
		mb_brdf_albedo_max(&b, lam, &th);
		printf("albedo_lambert_err %.3g\n", fabs(lam[2] - MB_PI * 0.3f));
		mb_brdf_free(&b);
	}
}

static void
cmd_frame(void)
{
	static const float rd[3] = { 0.02f, 0.03f, 0.04f }, cs[3] = { 1, 1, 1 };
	struct mb_ndf_param p = { MB_NDF_GGX, 0.12, 0.35, 0, 0 };
	struct mb_brdf b, b2;
	struct mb_rng rng;
	double R[9], ident = 0, rot = 0, zeroed = 0, nonzero = 1e30, aniso = 0, acc = 0;
	double n0[3] = { 0, 0, 1 };

	mb_rng_seed(&rng, 11);
	mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &p, rd, cs, 1.5);
	/* identity */
	mb_frame_make(R, n0, 0);
	for (int k = 0; k < 5000; k++) {
		double o[3], i[3], a[3], c[3];
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), o);
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), i);
		mb_brdf_eval(&b, NULL, o, i, 0, a);
		mb_brdf_eval(&b, R, o, i, 0, c);
		for (int ch = 0; ch < 3; ch++)
			ident = fmax(ident, fabs(a[ch] - c[ch]));
	}
	/* b_R(R i, R o) = b(i, o) */
	double n1[3];
	sph(35 * MB_PI / 180, 2.0, n1);
	mb_frame_make(R, n1, 0.8);
	for (int k = 0; k < 5000; k++) {
		double o[3], i[3], ro[3] = { 0 }, ri[3] = { 0 }, a[3], c[3];
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), o);
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), i);
		for (int r = 0; r < 3; r++)
			for (int c2 = 0; c2 < 3; c2++) {
				ro[r] += R[3 * r + c2] * o[c2];
				ri[r] += R[3 * r + c2] * i[c2];
			}
		mb_brdf_eval(&b, NULL, o, i, 0, a);
		mb_brdf_eval(&b, R, ro, ri, 0, c);
		for (int ch = 0; ch < 3; ch++)
			rot = fmax(rot, fabs(a[ch] - c[ch]) / a[ch]);
	}
	/* accessors */
	double nn[3], tt[3];
	mb_frame_normal(R, nn);
	mb_frame_tangent(R, tt);
	acc = fmax(acc, fabs(dot(nn, n1) - 1));
	acc = fmax(acc, fabs(dot(tt, nn)));
	acc = fmax(acc, fabs(mb_frame_phi(R) - 0.8));
	/* a tilted normal (60 degrees toward +x): world directions above the
	 * sample but below the tilted normal's horizon give exactly 0 */
	double n2[3];
	sph(MB_PI / 3, 0, n2);
	mb_frame_make(R, n2, 0);
	for (int k = 0; k < 5000; k++) {
		double o[3], i[3], c[3];
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), i);
		sph(0.4, 0.5, o); /* above both horizons */
		mb_brdf_eval(&b, R, o, i, 0, c);
		if (dot(i, n2) <= 0)
			zeroed = fmax(zeroed, c[0] + c[1] + c[2]);
		else if (dot(i, n2) > 0.05)
			nonzero = fmin(nonzero, c[0]);
	}
	/* the tangent angle turns the anisotropic lobe: frame (z, phi) on an
	 * NDF at angle 0 is the NDF at angle phi */
	struct mb_ndf_param p2 = p;
	p2.angle = 1.1;
	mb_brdf_analytic(&b2, MB_NDF_RES_DEFAULT, &p2, rd, cs, 1.5);
	mb_frame_make(R, n0, 1.1);
	for (int k = 0; k < 5000; k++) {
		double o[3], i[3], a[3], c[3];
		sph(acos(mb_rng_uniform(&rng)) * 0.95, 2 * MB_PI * mb_rng_uniform(&rng), o);
		sph(acos(mb_rng_uniform(&rng)) * 0.95, 2 * MB_PI * mb_rng_uniform(&rng), i);
		mb_brdf_eval(&b, R, o, i, 0, a);
		mb_brdf_eval(&b2, NULL, o, i, 0, c);
		aniso = fmax(aniso, fabs(a[1] - c[1]) / c[1]);
	}
	mb_brdf_free(&b);
	mb_brdf_free(&b2);
	printf("frame_identity_diff %.3g\n", ident);
	printf("frame_rotation_relerr %.3g\n", rot);
	printf("frame_accessor_err %.3g\n", acc);
	printf("frame_below_max %.3g\n", zeroed);
	printf("frame_above_min %.3g\n", nonzero);
	printf("frame_tangent_relerr %.3g\n", aniso);
}

static double
norm2(const float *a, size_t n)
{
	double s = 0;
	for (size_t k = 0; k < n; k++)
		s += (double)a[k] * a[k];
	return s;
}

/* a and b isotropic GGX of roughness alpha_a and alpha_b (diffuse rd,
 * specular colour 1, index eta) and their vectors va and vb, unframed */
static void
ggx_pair(const struct mb_brdfvec *v, double alpha_a, double alpha_b, const float rd[3], double eta,
	struct mb_brdf *a, struct mb_brdf *b, float *va, float *vb)
{
	static const float one[3] = { 1, 1, 1 };
	struct mb_ndf_param pa = { MB_NDF_GGX, alpha_a, alpha_a, 0, 0 },
			    pb = { MB_NDF_GGX, alpha_b, alpha_b, 0, 0 };
	mb_brdf_analytic(a, MB_NDF_RES_DEFAULT, &pa, rd, one, eta);
	mb_brdf_analytic(b, MB_NDF_RES_DEFAULT, &pb, rd, one, eta);
	mb_brdfvec_fill(v, a, NULL, va);
	mb_brdfvec_fill(v, b, NULL, vb);
}

static void
cmd_vec(void)
{
	static const float zero[3] = { 0, 0, 0 }, one[3] = { 1, 1, 1 },
			   rd[3] = { 0.1f, 0.1f, 0.1f };
	struct mb_brdfvec v;
	struct mb_brdf a, b, c;
	double R[9], n0[3] = { 0, 0, 1 };

	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	float *va = mb_mallocarray(v.size, sizeof(float));
	float *vb = mb_mallocarray(v.size, sizeof(float));
	float *vc = mb_mallocarray(v.size, sizeof(float));
	ggx_pair(&v, 0.1, 0.2, rd, 1.5, &a, &b, va, vb);
	mb_frame_make(R, n0, 0);
	mb_brdfvec_fill(&v, &a, R, vc);
	printf("vec_size %zu\n", v.size);
	printf("vec_self %.3g\n", mb_brdfvec_relerr(va, va, v.size));
	printf("vec_identity_frame %.3g\n", mb_brdfvec_relerr(vc, va, v.size));
	printf("vec_rough_0.1_0.2 %.4g\n", mb_brdfvec_relerr(va, vb, v.size));
	/* the fill (from per-pair geometry worked out at init) against the
	 * definition evaluated directly, under a frame tilted 60 degrees so
	 * that views and lights fall below its horizon too */
	{
		double nt[3], worst = 0;
		int bad = 0;
		sph(MB_PI / 3, 0.7, nt);
		mb_frame_make(R, nt, 0.4);
		mb_brdfvec_fill(&v, &a, R, vc);
		for (size_t q = 0; q < v.size; q++)
			if (!isfinite(vc[q]))
				bad++;
		int ns = MB_BRDFVEC_SUB * MB_BRDFVEC_SUB;
		size_t nl = (size_t)v.ni * v.ni;
		for (int q = 0; q < v.no * v.no; q++)
			for (size_t k = 0; k < nl; k++) {
				double lo[3], ref[3] = { 0, 0, 0 };
				mb_frame_to_local(R, v.views + 3 * q, lo);
				for (int e = 0; e < ns; e++) {
					double li[3], rgb[3];
					mb_frame_to_local(R, v.sublights + 3 * (k * ns + e), li);
					if (lo[2] <= 0 || li[2] <= 0)
						continue;
					mb_brdf_eval(&a, R, v.views + 3 * q,
						v.sublights + 3 * (k * ns + e), v.footprint, rgb);
					for (int c = 0; c < 3; c++)
						ref[c] += rgb[c] / ns;
				}
				for (int c = 0; c < 3; c++) {
					double want = ref[c] * v.views[3 * q + 2] *
						v.lights[3 * k + 2];
					double got = vc[3 * (q * nl + k) + c];
					worst = fmax(
						worst, fabs(got - want) / fmax(fabs(want), 1e-6));
				}
			}
		printf("vec_frame_nonfinite %d\n", bad);
		printf("vec_fill_vs_eval_relerr %.3g\n", worst);
	}
	mb_brdf_free(&a);
	mb_brdf_free(&b);

	/* near-mirror lobes, specular only, F = 1: alpha 0.002 against 0.01 */
	ggx_pair(&v, 0.002, 0.01, zero, 0, &a, &b, va, vb);
	printf("mirror_norm_ratio %.4g\n", sqrt(norm2(va, v.size) / norm2(vb, v.size)));
	printf("mirror_relerr %.4g\n", mb_brdfvec_relerr(va, vb, v.size));
	/* energy seen by the vector: for every view, sum over light cells of
	 * sample * cell solid angle / cos(o) is the directional albedo; for a
	 * mirror with F = 1 and S ~ 1 it is 4/pi wherever the mirror
	 * direction stays well above the horizon (views within 60 degrees) */
	double worst = 0;
	size_t nl = (size_t)v.ni * v.ni;
	for (int q = 0; q < v.no * v.no; q++) {
		const double *o = v.views + 3 * q;
		if (o[2] < 0.5)
			continue;
		double s = 0;
		for (size_t k = 0; k < nl; k++)
			s += va[3 * (q * nl + k) + 1];
		s *= v.footprint / o[2] / (4 / MB_PI);
		worst = fmax(worst, fabs(s - 1));
	}
	printf("mirror_energy_err %.4g\n", worst);
	/* a near-mirror satin (tilted, anisotropic) is seen too */
	struct mb_ndf_param ms = { MB_NDF_SATIN, 0.003, 0.006, 0.4, 0.3 };
	mb_brdf_analytic(&c, MB_NDF_RES_DEFAULT, &ms, zero, one, 0);
	mb_brdfvec_fill(&v, &c, NULL, vc);
	printf("mirror_satin_norm_ratio %.4g\n", sqrt(norm2(vc, v.size) / norm2(vb, v.size)));
	mb_brdf_free(&a);
	mb_brdf_free(&b);
	mb_brdf_free(&c);
	free(va);
	free(vb);
	free(vc);
	mb_brdfvec_free(&v);
}

/* the fastest of reps runs of a representative's build (tabulate and
 * prepare, as mb_brdf_analytic does), in ms; the minimum, because the
 * machine may be shared */
static double
time_analytic(int res, const struct mb_ndf_param *p, int reps, double *prep_ms)
{
	static const float rd[3] = { 0.1f, 0.1f, 0.1f }, one[3] = { 1, 1, 1 };
	double best = 1e30, bestp = 1e30;

	for (int r = 0; r < reps; r++) {
		struct mb_brdf b;
		double t0 = mb_monotonic();
		mb_brdf_analytic(&b, res, p, rd, one, 1.5);
		best = fmin(best, mb_monotonic() - t0);
		t0 = mb_monotonic();
		mb_brdf_prepare(&b);
		bestp = fmin(bestp, mb_monotonic() - t0);
		mb_brdf_free(&b);
	}
	if (prep_ms)
		*prep_ms = bestp * 1e3;
	return best * 1e3;
}

static void
cmd_speed(void)
{
	static const float rd[3] = { 0.1f, 0.1f, 0.1f }, one[3] = { 1, 1, 1 };
	struct mb_ndf_param p = { MB_NDF_GGX, 0.1, 0.3, 0.2, 0 };
	struct mb_ndf_param rough = { MB_NDF_GGX, 0.3, 0.3, 0, 0 };
	struct mb_ndf_param sharp = { MB_NDF_GGX, 0.01, 0.01, 0, 0 };
	struct mb_ndf_param mirror = { MB_NDF_GGX, 0.002, 0.002, 0, 0 };
	struct mb_ndf_param satin = { MB_NDF_SATIN, 0.05, 0.2, 0.3, 0.3 };
	struct mb_brdf b;
	struct mb_brdfvec v;
	struct mb_rng rng;
	size_t n = 100000;
	double *dirs = mb_mallocarray(3 * n, sizeof(double));
	float *out = mb_mallocarray(3 * n, sizeof(float));
	double o[3], R[9], nn[3], t0, best, prep;
	int reps = 20;

	/* tabulate + prepare (mb_brdf_analytic), and prepare alone */
	printf("speed_analytic_r100_ggx0.3_ms %.3g\n", time_analytic(100, &rough, 20, &prep));
	printf("speed_prepare_r100_ggx0.3_ms %.3g\n", prep);
	printf("speed_analytic_r100_ggx0.1x0.3_ms %.3g\n", time_analytic(100, &p, 20, NULL));
	printf("speed_analytic_r100_satin_ms %.3g\n", time_analytic(100, &satin, 20, NULL));
	printf("speed_analytic_r100_ggx0.01_ms %.3g\n", time_analytic(100, &sharp, 20, NULL));
	printf("speed_analytic_r100_ggx0.002_ms %.3g\n", time_analytic(100, &mirror, 20, NULL));
	printf("speed_analytic_r400_ggx0.3_ms %.3g\n", time_analytic(400, &rough, 5, &prep));
	printf("speed_prepare_r400_ggx0.3_ms %.3g\n", prep);
	printf("speed_analytic_r400_ggx0.1x0.3_ms %.3g\n", time_analytic(400, &p, 5, NULL));
	printf("speed_analytic_r400_satin_ms %.3g\n", time_analytic(400, &satin, 5, NULL));
	printf("speed_analytic_r400_ggx0.01_ms %.3g\n", time_analytic(400, &sharp, 5, &prep));
	printf("speed_prepare_r400_ggx0.01_ms %.3g\n", prep);
	printf("speed_analytic_r400_ggx0.002_ms %.3g\n", time_analytic(400, &mirror, 5, NULL));

	mb_brdf_analytic(&b, MB_NDF_RES_DEFAULT, &p, rd, one, 1.5);
	mb_rng_seed(&rng, 3);
	for (size_t k = 0; k < n; k++)
		sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), dirs + 3 * k);
	sph(MB_PI / 4, 0, o);
	sph(0.3, 1, nn);
	mb_frame_make(R, nn, 0.5);
	best = 1e30;
	for (int r = 0; r < 5; r++) {
		t0 = mb_monotonic();
		mb_brdf_eval_lights(&b, R, o, n, dirs, 0.001, out);
		best = fmin(best, mb_monotonic() - t0);
	}
	printf("speed_eval_lights_per_s %.3g\n", n / best);

	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	float *vec = mb_mallocarray(v.size, sizeof(float));
	best = 1e30;
	for (int r = 0; r < reps; r++) {
		t0 = mb_monotonic();
		mb_brdfvec_fill(&v, &b, r % 2 ? R : NULL, vec);
		best = fmin(best, mb_monotonic() - t0);
	}
	printf("speed_brdfvec_ms %.3g\n", best * 1e3);
	free(vec);
	free(dirs);
	free(out);
	mb_brdfvec_free(&v);
	mb_brdf_free(&b);
}

/* the two representatives of the stream tests */
static void
stream_reps(struct mb_brdf b[2])
{
	static const float rd0[3] = { 0.1f, 0.05f, 0.02f }, cs0[3] = { 0.8f, 0.8f, 0.9f };
	static const float rd1[3] = { 0, 0.01f, 0.2f }, cs1[3] = { 2, 1, 0.5f };
	struct mb_ndf_param p0 = { MB_NDF_GGX, 0.1, 0.25, 0.3, 0 };
	struct mb_ndf_param p1 = { MB_NDF_SATIN, 0.05, 0.2, 0, 0.3 };

	mb_brdf_analytic(&b[0], 64, &p0, rd0, cs0, 1.4);
	mb_brdf_analytic(&b[1], 64, &p1, rd1, cs1, 1.7);
}

static void
cmd_write(const char *path, const char *bad)
{
	struct mb_brdf b[2];
	struct mbs_header h;
	struct mb_brdf_fields f;

	stream_reps(b);
	mbs_header_init(&h);
	mbs_history(&h, "t-brdf write");
	mbs_set(&h, "UNRELATED", "kept");
	mbs_add_field(&h, "id", MBS_I32, 1);
	mb_brdf_add_fields(&h, 64);
	h.count = 2;
	mb_brdf_find_fields(&f, &h, path);
	unsigned char *rec = mb_calloc(1, h.record_size);
	struct mbs_writer *w = mbs_create(path, &h);
	for (int k = 0; k < 2; k++) {
		int64_t id = k + 1;
		mbs_put_i64(&h.fields[0], rec, &id);
		mb_brdf_put(&b[k], &f, rec);
		if (k == 1 && bad) {
			float x;
			if (strcmp(bad, "negndf") == 0) {
				x = -1;
				memcpy(rec + f.ndf->offset + 4 * 100, &x, 4);
			} else if (strcmp(bad, "eta") == 0) {
				float nk[6] = { 1, 1, 1, 0, 0, 0 };
				mbs_put_f32(f.ior.ior, rec, nk);
			} else if (strcmp(bad, "nanrho") == 0) {
				x = NAN;
				memcpy(rec + f.rho_d->offset + 4, &x, 4);
			} else if (strcmp(bad, "mass") == 0) {
				float *d = mb_mallocarray(64 * 64, sizeof(float));
				for (int q = 0; q < 64 * 64; q++)
					d[q] = 1.1f * b[k].ndf.lev[0][q];
				mbs_put_f32(f.ndf, rec, d);
				free(d);
			} else
				mb_die("unknown fault %s", bad);
		}
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	mbs_header_free(&h);
	mb_brdf_free(&b[0]);
	mb_brdf_free(&b[1]);
}

static void
cmd_read(const char *path)
{
	struct mb_brdf orig[2], b;
	struct mb_brdf_fields f;
	struct mb_brdfvec v;
	struct mbs_reader *r = mbs_open(path);
	const void *rec;
	double worst = 0;
	int k = 0;

	stream_reps(orig);
	mb_brdfvec_init(&v, 4, 8);
	float *va = mb_mallocarray(v.size, sizeof(float)),
	      *vb = mb_mallocarray(v.size, sizeof(float));
	mb_brdf_find_fields(&f, &r->hdr, r->name);
	mb_brdf_init(&b, 1);
	while ((rec = mbs_read(r))) {
		const char *err = mb_brdf_get(&b, &f, rec);
		if (err)
			mbs_die_record(r, "%s", err);
		if (k < 2) {
			mb_brdfvec_fill(&v, &b, NULL, va);
			mb_brdfvec_fill(&v, &orig[k], NULL, vb);
			worst = fmax(worst, mb_brdfvec_relerr(va, vb, v.size));
		}
		k++;
	}
	printf("read_records %d\n", k);
	printf("read_relerr %.3g\n", worst);
	printf("read_key %s\n",
		mbs_get(&r->hdr, "UNRELATED") ? mbs_get(&r->hdr, "UNRELATED") : "missing");
	mbs_close(r);
	free(va);
	free(vb);
	mb_brdfvec_free(&v);
	mb_brdf_free(&b);
	mb_brdf_free(&orig[0]);
	mb_brdf_free(&orig[1]);
}

/* ---- one view, fixed lights, many frames (mb_lightset) ---- */

/* the slice of mb_brdf_eval_lights, channel-planar like mb_lightset_eval */
static void
slice_ref(const struct mb_brdf *b, const double *R, const double o[3], size_t n, const double *dirs,
	double fp, float *rgb, float *out)
{
	mb_brdf_eval_lights(b, R, o, n, dirs, fp, rgb);
	for (int c = 0; c < 3; c++)
		for (size_t k = 0; k < n; k++)
			out[c * n + k] = rgb[3 * k + c];
}

/* max over lights of |a - b|, relative to the slice's largest |b| (values
 * far below a slice's peak are noise to everything downstream: keys and
 * matching vectors are sums over the slice) and relative per value where
 * the value is at least 1e-3 of that peak */
static void
slice_diff(const float *a, const float *b, size_t n, double *rel_peak, double *rel_value)
{
	double peak = 0;

	for (size_t k = 0; k < n; k++)
		peak = fmax(peak, fabs(b[k]));
	for (size_t k = 0; k < n; k++) {
		double d = fabs((double)a[k] - b[k]);
		if (peak > 0)
			*rel_peak = fmax(*rel_peak, d / peak);
		if (fabs(b[k]) >= 1e-3 * peak && b[k] != 0)
			*rel_value = fmax(*rel_value, d / fabs(b[k]));
		else if (b[k] == 0 && a[k] != 0)
			*rel_value = INFINITY;
	}
}

static void
cmd_lightset(void)
{
	static const float rd[3] = { 0.03f, 0.02f, 0.05f }, cs[3] = { 0.9f, 0.7f, 1.2f };
	struct mb_ndf_param aniso = { MB_NDF_GGX, 0.08, 0.3, 0.4, 0 };
	struct mb_ndf_param satin = { MB_NDF_SATIN, 0.05, 0.2, 0.3, 0.3 };
	struct mb_ndf_param beck = { MB_NDF_BECKMANN, 0.25, 0.15, -0.7, 0 };
	struct mb_ndf_param rough = { MB_NDF_GGX, 0.4, 0.4, 0, 0 };
	struct mb_brdf b[4];
	struct mb_rng rng;
	int res = 32;
	size_t n = (size_t)res * res;
	double *dirs = mb_mallocarray(3 * n, sizeof(double));
	float *rgb = mb_mallocarray(3 * n, sizeof(float));
	float *ref = mb_mallocarray(3 * n, sizeof(float)),
	      *got = mb_mallocarray(3 * n, sizeof(float));
	float *gen = mb_mallocarray(3 * n, sizeof(float));
	double polar = 0, rigid_peak = 0, rigid_value = 0, exact_peak = 0, exact_value = 0;
	double loose_peak = 0, loose_value = 0, below = 0, simd_diff = 0, order_diff = 0;
	double round_peak = 0, round_value = 0, lround_peak = 0, lround_value = 0;
	long frames = 0;

	/* the square point from disk radius and azimuth, against
	 * mb_sc_from_dir: random directions, the wedges' borders (the
	 * diagonals and axes) and the pole */
	mb_rng_seed(&rng, 21);
	for (int k = 0; k < 200000; k++) {
		double d[3], u, v, u2, v2, a, s;
		if (k < 1000)
			sph(acos(mb_rng_uniform(&rng)), (k % 8) * MB_PI / 4, d);
		else if (k == 1000)
			sph(0, 0, d);
		else
			sph(acos(mb_rng_uniform(&rng)), 2 * MB_PI * mb_rng_uniform(&rng), d);
		mb_sc_from_dir(d, &u, &v);
		a = atan2(d[1], d[0]) * 4 / MB_PI;
		s = a < -1 ? a + 8 : a;
		mb_sc_from_polar(sqrt(1 - d[2]), s, &u2, &v2);
		polar = fmax(polar, fmax(fabs(u - u2), fabs(v - v2)));
	}
	printf("lightset_polar_vs_dir %.3g\n", polar);

	for (int j = 0; j < res; j++)
		for (int i = 0; i < res; i++)
			mb_sc_to_dir(
				(i + 0.5) / res, (j + 0.5) / res, dirs + 3 * ((size_t)j * res + i));
	mb_brdf_analytic(&b[0], 64, &aniso, rd, cs, 1.5);
	mb_brdf_analytic(&b[1], 100, &satin, rd, cs, 1.8);
	mb_brdf_analytic(&b[2], 63, &beck, rd, cs, 1.3); /* odd: no pyramid */
	mb_brdf_analytic(&b[3], 400, &rough, rd, cs, 2.5);
	/* a conductor (gold's index): F differs per channel */
	static const float au_n[3] = { 0.109f, 0.292f, 1.473f },
			   au_k[3] = { 3.529f, 2.391f, 1.770f };
	memcpy(b[3].ior, au_n, sizeof au_n);
	memcpy(b[3].kappa, au_k, sizeof au_k);
	for (int view = 0; view < 3; view++)
		for (int fpi = 0; fpi < 2; fpi++) {
			static const double theta[3] = { 0, 45, 70 };
			double o[3], fp = fpi ? 2 * MB_PI / n : 0;
			struct mb_lightset ls;
			sph(theta[view] * MB_PI / 180, 0.3 * view, o);
			mb_lightset_init(&ls, o, n, dirs, fp);
			for (int bi = 0; bi < 4; bi++)
				/* normals up to 80 degrees, each with a few tangent
				 * turns (as mb-enlarge makes them) */
				for (int q = 0; q < 12; q++) {
					double nn[3],
						th = q
						? acos(1 -
							  mb_rng_uniform(&rng) *
								  (1 - cos(80 * MB_PI / 180)))
						: 0;
					sph(th, 2 * MB_PI * mb_rng_uniform(&rng), nn);
					for (int t = 0; t < 6; t++) {
						double R[9], Rf[9], Rl[9];
						double phi = 2 * MB_PI * mb_rng_uniform(&rng) -
							MB_PI;
						mb_frame_make(R, nn, phi);
						/* stored as float, as references are */
						for (int e = 0; e < 9; e++)
							Rf[e] = (float)R[e];
						slice_ref(&b[bi], Rf, o, n, dirs, fp, rgb, ref);
						mb_lightset_eval(&ls, &b[bi], Rf, got, n);
						slice_diff(
							got, ref, 3 * n, &rigid_peak, &rigid_value);
						/* the yardstick: what rounding the frame to
						 * float does to mb_brdf_eval_lights itself */
						slice_ref(&b[bi], R, o, n, dirs, fp, rgb, gen);
						slice_diff(
							ref, gen, 3 * n, &round_peak, &round_value);
						for (size_t k = 0; k < n; k++)
							if (dot(dirs + 3 * k, nn) <= 0 ||
								(o[0] * R[2] + o[1] * R[5] +
									o[2] * R[8]) <= 0)
								for (int c = 0; c < 3; c++)
									below = fmax(below,
										fabs(got[c * n +
											k]));
						/* the same frame in full precision */
						slice_ref(&b[bi], R, o, n, dirs, fp, rgb, ref);
						mb_lightset_eval(&ls, &b[bi], R, got, n);
						slice_diff(
							got, ref, 3 * n, &exact_peak, &exact_value);
						/* the generic lanes give the same values */
						if (ls.simd) {
							ls.simd = 0;
							mb_lightset_eval(&ls, &b[bi], R, gen, n);
							ls.simd = 1;
							for (size_t k = 0; k < 3 * n; k++)
								simd_diff = fmax(simd_diff,
									fabs((double)gen[k] -
										got[k]));
						}
						/* a frame 5e-5 off a rotation (mb_frame_check
						 * allows 1e-4): its own basis */
						for (int e = 0; e < 9; e++)
							Rl[e] = R[e] +
								5e-5 *
									(2 * mb_rng_uniform(&rng) -
										1);
						slice_ref(&b[bi], Rl, o, n, dirs, fp, rgb, ref);
						mb_lightset_eval(&ls, &b[bi], Rl, got, n);
						slice_diff(
							got, ref, 3 * n, &loose_peak, &loose_value);
						slice_ref(&b[bi], R, o, n, dirs, fp, rgb, gen);
						slice_diff(ref, gen, 3 * n, &lround_peak,
							&lround_value);
						frames++;
					}
				}
			/* the caches give values that depend on the inputs only:
			 * a fresh lightset, frames and representatives in another
			 * order */
			{
				struct mb_lightset l2;
				double nn[3], R[9];
				mb_lightset_init(&l2, o, n, dirs, fp);
				for (int k = 0; k < 8; k++) {
					sph(0.3 * (k % 3), 1.0 * (k / 2), nn);
					mb_frame_make(R, nn, 0.1 * k);
					mb_lightset_eval(&ls, &b[k % 4], R, got, n);
					mb_lightset_eval(&l2, &b[(k + 1) % 4], NULL, gen, n);
					mb_lightset_eval(&l2, &b[k % 4], R, gen, n);
					for (size_t e = 0; e < 3 * n; e++)
						order_diff = fmax(
							order_diff, fabs((double)gen[e] - got[e]));
				}
				mb_lightset_free(&l2);
			}
			mb_lightset_free(&ls);
		}
	printf("lightset_frames %ld\n", frames);
	printf("lightset_float_frames_relerr_peak %.3g\n", rigid_peak);
	printf("lightset_float_frames_relerr_value %.3g\n", rigid_value);
	printf("lightset_float_rounding_relerr_peak %.3g\n", round_peak);
	printf("lightset_float_rounding_relerr_value %.3g\n", round_value);
	printf("lightset_exact_frames_relerr_peak %.3g\n", exact_peak);
	printf("lightset_exact_frames_relerr_value %.3g\n", exact_value);
	printf("lightset_loose_frames_relerr_peak %.3g\n", loose_peak);
	printf("lightset_loose_frames_relerr_value %.3g\n", loose_value);
	printf("lightset_loose_rounding_relerr_peak %.3g\n", lround_peak);
	printf("lightset_loose_rounding_relerr_value %.3g\n", lround_value);
	printf("lightset_below_horizon_max %.3g\n", below);
	printf("lightset_simd_vs_generic %.3g\n", simd_diff);
	printf("lightset_order_diff %.3g\n", order_diff);
	for (int bi = 0; bi < 4; bi++)
		mb_brdf_free(&b[bi]);
	free(dirs);
	free(rgb);
	free(ref);
	free(got);
	free(gen);
}

/* the unpolarised reflectance of index m = n + ik by the textbook
 * amplitudes, in complex arithmetic: an independent form of the same
 * physics as mb_fresnel_conductor's real one */
static double
fresnel_complex(double n, double k, double c)
{
	double complex m = n + k * I, s2 = 1 - c * c;
	double complex ct = csqrt(1 - s2 / (m * m));
	double complex rs = (c - m * ct) / (c + m * ct), rp = (m * c - ct) / (m * c + ct);
	return 0.5 * (creal(rs * conj(rs)) + creal(rp * conj(rp)));
}

static void
cmd_fresnel(void)
{
	/* gold, copper, aluminium, silver (formats/mbtruth.5's sources) and a
	 * dielectric */
	static const double nk[][2] = { { 0.109, 3.529 }, { 0.292, 2.391 }, { 1.473, 1.770 },
		{ 0.769, 2.412 }, { 0.96, 6.69 }, { 0.051, 3.577 }, { 1.5, 0 } };
	double worst = 0, diel = 0, tint = 0, normal = 0;
	for (size_t q = 0; q < sizeof nk / sizeof *nk; q++) {
		double n = nk[q][0], k = nk[q][1], r, g, n2, k2;
		for (int j = 0; j <= 1000; j++) {
			double c = j / 1000.0;
			worst = fmax(worst,
				fabs(mb_fresnel_conductor(n, k, c) - fresnel_complex(n, k, c)));
		}
		normal = fmax(normal,
			fabs(mb_fresnel_conductor(n, k, 1) -
				((n - 1) * (n - 1) + k * k) / ((n + 1) * (n + 1) + k * k)));
		mb_fresnel_tint(n, k, &r, &g);
		mb_fresnel_from_tint(r, g, &n2, &k2);
		tint = fmax(tint, fmax(fabs(n2 - n), fabs(k2 - k)));
	}
	for (int j = 0; j <= 1000; j++) {
		double c = j / 1000.0;
		diel = fmax(diel, fabs(mb_fresnel_conductor(1.5, 0, c) - mb_fresnel(1.5, c)));
	}
	printf("fresnel_conductor_vs_complex %.3g\n", worst);
	printf("fresnel_conductor_normal_err %.3g\n", normal);
	printf("fresnel_conductor_grazing %.6g\n", mb_fresnel_conductor(0.292, 2.391, 0));
	printf("fresnel_dielectric_limit_diff %.3g\n", diel);
	printf("fresnel_tint_roundtrip_err %.3g\n", tint);
	/* g = 0 is the dielectric of the same normal reflectance */
	double n0, k0;
	mb_fresnel_from_tint(0.04, 0, &n0, &k0);
	printf("fresnel_tint0_eta %.6g\n", n0);
	printf("fresnel_tint0_kappa %.3g\n", k0);
	/* a conductor's representative: each channel's F in its own value,
	 * the same NDF and shadowing */
	struct mb_brdf b;
	struct mb_ndf_param p = { MB_NDF_GGX, 0.3, 0.3, 0, 0 };
	static const float zero[3] = { 0, 0, 0 }, one[3] = { 1, 1, 1 };
	mb_brdf_analytic(&b, 64, &p, zero, one, 1.5);
	for (int c = 0; c < 3; c++) {
		b.ior[c] = (float)nk[c][0];
		b.kappa[c] = (float)nk[c][1];
	}
	double o[3], i[3], rgb[3], ratio = 0;
	sph(0.5, 0.2, o);
	sph(0.7, 2.9, i);
	mb_brdf_eval(&b, NULL, o, i, 0, rgb);
	double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] }, len = sqrt(dot(h, h));
	for (int c = 0; c < 3; c++)
		h[c] /= len;
	for (int c = 0; c < 3; c++)
		ratio = fmax(ratio,
			fabs(rgb[c] / rgb[0] -
				mb_fresnel_conductor(b.ior[c], b.kappa[c], dot(o, h)) /
					mb_fresnel_conductor(b.ior[0], b.kappa[0], dot(o, h))));
	printf("fresnel_channel_ratio_err %.3g\n", ratio);
	printf("fresnel_is_dielectric %d\n", mb_brdf_is_dielectric(&b));
	mb_brdf_free(&b);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv,
		"t-brdf sc|ndf|shadow|model|fresnel|frame|vec|lightset|speed|write FILE "
		"[fault]|read "
		"FILE");
	if (argc < 2)
		mb_usage();
	static const struct {
		const char *name;
		void (*run)(void);
	} plain[] = { { "sc", cmd_sc }, { "ndf", cmd_ndf }, { "shadow", cmd_shadow },
		{ "model", cmd_model }, { "frame", cmd_frame }, { "vec", cmd_vec },
		{ "lightset", cmd_lightset }, { "speed", cmd_speed }, { "fresnel", cmd_fresnel } };
	size_t k = 0;
	while (k < sizeof plain / sizeof *plain && strcmp(argv[1], plain[k].name) != 0)
		k++;
	if (k < sizeof plain / sizeof *plain)
		plain[k].run();
	else if (strcmp(argv[1], "write") == 0 && argc >= 3)
		cmd_write(argv[2], argc > 3 ? argv[3] : NULL);
	else if (strcmp(argv[1], "read") == 0 && argc == 3)
		cmd_read(argv[2]);
	else
		mb_usage();
	mb_close_stdout();
	return 0;
}
