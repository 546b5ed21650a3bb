/*
 * t-svbrdf - test input generator for mb-maps, mb-render and mb-eval:
 * writes a representative table whose records are the analytic truth
 * parameters given on the command line, tabulated at NDF_RES, so tests can
 * build truths (mb-cat -T) and reconstructions that name the same BRDFs.
 *
 *   t-svbrdf ndf_res 'rho_r rho_g rho_b cs_r cs_g cs_b eta kind ax ay angle tilt' ... > reps.mbs
 *
 * (angle and tilt in radians, kind 0 GGX, 1 Beckmann, 2 satin: the fields
 * of a truth.mbs record, formats/mbtruth.5).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"
#include "brdf/mb-truth.h"

int
main(int argc, char **argv)
{
	mb_init(argc, argv, "t-svbrdf ndf_res 'rho[3] c_s[3] eta kind ax ay angle tilt' ...");
	if (argc < 3)
		mb_usage();
	int res = (int)mb_opt_int(argv[1], 1, MB_NDF_RES_MAX, "ndf_res");
	struct mbs_header h;
	mbs_header_init(&h);
	mbs_history(&h, mb_cmdline());
	mb_brdf_add_fields(&h, res);
	h.count = argc - 2;
	struct mb_brdf_fields f;
	mb_brdf_find_fields(&f, &h, "reps");
	struct mbs_writer *w = mbs_create("-", &h);
	unsigned char *rec = mb_calloc(1, h.record_size);
	for (int a = 2; a < argc; a++) {
		double v[12];
		char *p = argv[a], *end;
		for (int k = 0; k < 12; k++, p = end) {
			v[k] = strtod(p, &end);
			if (end == p)
				mb_usage_error("'%s': expected 12 numbers", argv[a]);
		}
		struct mb_truth t = { .rho_d = { (float)v[0], (float)v[1], (float)v[2] },
			.c_s = { (float)v[3], (float)v[4], (float)v[5] },
			.ndf = { (enum mb_ndf_kind)(int)v[7], v[8], v[9], v[10], v[11] },
			.normal = { 0, 0, 1 } };
		mb_truth_set_eta(&t, (float)v[6]);
		struct mb_brdf b;
		mb_truth_brdf(&t, res, &b);
		mb_brdf_put(&b, &f, rec);
		mb_brdf_free(&b);
		mbs_write(w, rec);
	}
	mbs_finish(w);
	free(rec);
	mbs_header_free(&h);
	return 0;
}
