/*
 * t-fit - unit checks of the per-texel analytic fit (lib/brdf/ggx.c,
 * lib/boot/fit.c), driven by tests/mb-fit.test.  Prints "name value" lines;
 * the script holds the limits.
 *
 *   t-fit model   the closed-form GGX against mb's tabulated representative
 *                 of the same lobe (BRDF vectors), a representative's fit
 *                 recovering its lobe, a one-slot texel, a two-slot merge
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"
#include "boot/mb-fit.h"

static double
deg(double r)
{
	return r * 180 / MB_PI;
}

/* angle between two axes modulo a half turn, degrees */
static double
axis_angle(double a, double b)
{
	double d = fmod(fabs(a - b), MB_PI);
	return deg(fmin(d, MB_PI - d));
}

static void
ggx_of(const struct mb_ndf_param *p, const float rho[3], const float cs[3], double eta,
	struct mb_ggx *g)
{
	memset(g, 0, sizeof *g);
	for (int c = 0; c < 3; c++) {
		g->base[c] = (float)(MB_PI * rho[c]);
		g->spec[c] = (float)(4 * cs[c] / MB_PI);
		g->ior[c] = (float)eta;
	}
	g->alpha[0] = (float)p->ax;
	g->alpha[1] = (float)p->ay;
	g->normal[2] = 1;
	g->tangent[0] = (float)cos(p->angle);
	g->tangent[1] = (float)sin(p->angle);
}

static void
cmd_model(void)
{
	static const struct mb_ndf_param lobes[] = { { MB_NDF_GGX, 0.3, 0.3, 0, 0 },
		{ MB_NDF_GGX, 0.25, 0.08, 0.5, 0 }, { MB_NDF_GGX, 0.05, 0.05, 0, 0 },
		{ MB_NDF_GGX, 0.6, 0.2, -1.0, 0 } };
	static const float rho[3] = { 0.05f, 0.1f, 0.15f }, cs[3] = { 0.5f, 0.5f, 0.5f };
	struct mb_brdfvec v;
	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	float *a = mb_mallocarray(v.size, sizeof *a), *b = mb_mallocarray(v.size, sizeof *b);
	double evmax = 0, fitmax = 0, amax = 0, angmax = 0;
	for (size_t l = 0; l < sizeof lobes / sizeof *lobes; l++) {
		const struct mb_ndf_param *p = &lobes[l];
		struct mb_brdf rep = { 0 };
		mb_brdf_analytic(&rep, 400, p, rho, cs, 1.5);
		mb_brdfvec_fill(&v, &rep, NULL, a);
		/* the closed form of the same lobe */
		struct mb_ggx g;
		ggx_of(p, rho, cs, 1.5, &g);
		mb_ggx_vec(&g, &v, 0, b);
		double ev = mb_brdfvec_relerr(b, a, v.size);
		evmax = fmax(evmax, ev);
		printf("lobe%zu ggx_vs_table %.3g\n", l, ev);
		/* the fit of the table, as a one-slot texel */
		struct mb_fit_table t = { 1, mb_calloc(1, sizeof(struct mb_fit_rep)) };
		mb_fit_rep(&rep, &t.rep[0]);
		int r0 = 0;
		float w0 = 1;
		mb_fit_texel(&t, 1, &r0, &w0, NULL, NULL, &g);
		mb_ggx_vec(&g, &v, 400, b);
		double fe = mb_brdfvec_relerr(b, a, v.size);
		fitmax = fmax(fitmax, fe);
		printf("lobe%zu one_slot %.3g normal %.6f %.6f %.6f\n", l, fe, g.normal[0], g.normal[1],
			g.normal[2]);
		amax = fmax(amax, fabs(g.alpha[0] / p->ax - 1));
		amax = fmax(amax, fabs(g.alpha[1] / p->ay - 1));
		if (p->ax > 1.2 * p->ay)
			angmax = fmax(
				angmax, axis_angle(atan2(g.tangent[1], g.tangent[0]), p->angle));
		printf("lobe%zu alpha %.4g %.4g angle %.2f err %.3g\n", l, g.alpha[0], g.alpha[1],
			deg(atan2(g.tangent[1], g.tangent[0])), g.err);
		free(t.rep);
		mb_brdf_free(&rep);
	}
	printf("ggx_vs_table_rel_l2_max %.3g\n", evmax);
	printf("fit_one_slot_rel_l2_max %.3g\n", fitmax);
	printf("fit_alpha_rel_err_max %.3g\n", amax);
	printf("fit_angle_err_deg_max %.3g\n", angmax);

	/* two slots of one isotropic lobe whose frames tilt +-t about y: the
	 * merged normal is z, the spread is roughness along x */
	struct mb_ndf_param p = { MB_NDF_GGX, 0.1, 0.1, 0, 0 };
	struct mb_brdf rep = { 0 };
	mb_brdf_analytic(&rep, 200, &p, rho, cs, 1.5);
	struct mb_fit_table t = { 1, mb_calloc(1, sizeof(struct mb_fit_rep)) };
	mb_fit_rep(&rep, &t.rep[0]);
	double fr[18], n1[3] = { sin(0.1), 0, cos(0.1) }, n2[3] = { -sin(0.1), 0, cos(0.1) };
	mb_frame_make(fr, n1, 0);
	mb_frame_make(fr + 9, n2, 0);
	int rr[2] = { 0, 0 };
	float ww[2] = { 0.5f, 0.5f };
	struct mb_ggx g;
	mb_fit_texel(&t, 2, rr, ww, fr, NULL, &g);
	printf("merge_normal_z %.6f\n", g.normal[2]);
	printf("merge_tangent_x %.6f\n", fabs(g.tangent[0]));
	/* slope spread tan(0.1): alpha_x^2 = 0.1^2 + 2 tan^2(0.1) */
	printf("merge_ax_rel_err %.3g\n",
		fabs(g.alpha[0] / sqrt(t.rep[0].ax * t.rep[0].ax + 2 * tan(0.1) * tan(0.1)) - 1));
	printf("merge_ay_rel_err %.3g\n", fabs(g.alpha[1] / t.rep[0].ay - 1));
	printf("merge_err %.3g\n", g.err);
	free(t.rep);
	mb_brdf_free(&rep);
	mb_brdfvec_free(&v);
	free(a);
	free(b);
}

int
main(int argc, char **argv)
{
	mb_init(argc, argv, "t-fit model");
	if (argc != 2)
		mb_usage();
	if (strcmp(argv[1], "model") == 0)
		cmd_model();
	else
		mb_usage();
	mb_close_stdout();
	return 0;
}
