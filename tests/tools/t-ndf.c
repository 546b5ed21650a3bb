/*
 * t-ndf - measures mb-ndf's representatives against the truth they were
 * rendered from (tests of mb-ndf, tests/validate/ndf.sh).
 *
 *   t-ndf err truth.mbs reps.mbs
 *
 * Representative record r with point p is compared with truth texel p (the
 * validation lists its texels in order).  One line a representative:
 *
 *   point rel_l2_covered rel_l2_full eta_fit eta_true min max
 *
 * rel_l2 is |a - b|^2 / |b|^2 over the BRDF vector (formats/mbrep.5):
 * "full" over all of it, "covered" over the elements whose half vector (of
 * the view and the light cell's centre) lies in a cell the record's
 * coverage mask marks, at an angle between view and half vector no larger
 * (within 2 degrees) than the largest the mask says was measured there:
 * beyond it the BRDF rests on the Fresnel term's extrapolation; min and max
 * are the NDF table's extremes.  The truth is any kind (mb_truth_vec, its
 * measured tables from the truth's MEASURED_k keys).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mb.h"

static const char usage[] = "t-ndf err truth.mbs reps.mbs";

int
main(int argc, char **argv)
{
	mb_init(argc, argv, usage);
	if (argc != 4 || strcmp(argv[1], "err"))
		mb_usage();
	struct mbs_table *tt = mbs_load_table(argv[2]);
	struct mb_truth_fields tf;
	mb_truth_find_fields(&tf, &tt->hdr, argv[2]);
	int tres = mb_truth_res(&tt->hdr, argv[2]);
	struct mb_truth_lib *lib = tf.nmeasured ? mb_truth_lib_open(&tt->hdr, argv[2]) : NULL;
	struct mbs_reader *rd = mbs_open(argv[3]);
	struct mb_brdf_fields bf;
	mb_brdf_find_fields(&bf, &rd->hdr, argv[3]);
	const struct mbs_field *pf = mbs_need_field(&rd->hdr, "point", 1, argv[3]);
	int R = bf.ndf_res;
	const struct mbs_field *cf = mbs_need_field(&rd->hdr, "coverage", (size_t)R * R, argv[3]);

	struct mb_brdfvec v;
	mb_brdfvec_init(&v, MB_BRDFVEC_NO, MB_BRDFVEC_NI);
	float *a = mb_mallocarray(v.size, sizeof *a), *b = mb_mallocarray(v.size, sizeof *b);
	struct mb_brdf rep = { 0 };
	struct mb_truth_model tb;
	const unsigned char *rec;
	while ((rec = mbs_read(rd))) {
		int64_t p;
		mbs_get_i64(pf, rec, &p);
		if (p < 0 || (size_t)p >= tt->n)
			mbs_die_record(rd, "point %lld has no truth texel", (long long)p);
		const char *why = mb_brdf_get(&rep, &bf, rec);
		if (why)
			mbs_die_record(rd, "%s", why);
		struct mb_truth t;
		if ((why = mb_truth_get(&t, &tf, mbs_table_record(tt, (size_t)p))))
			mb_die("%s: texel %lld: %s", argv[2], (long long)p, why);
		mb_truth_prepare(&tb, &t, lib, tres);
		mb_brdfvec_fill(&v, &rep, NULL, a);
		mb_truth_vec(&tb, &v, b);
		const uint8_t *cov = (const uint8_t *)rec + cf->offset;

		double dc = 0, sc = 0, df = 0, sf = 0;
		int ni2 = v.ni * v.ni;
		for (int va = 0; va < v.no * v.no; va++)
			for (int lb = 0; lb < ni2; lb++) {
				const double *o = v.views + 3 * va, *i = v.lights + 3 * lb;
				double h[3] = { o[0] + i[0], o[1] + i[1], o[2] + i[2] }, u, w;
				double len = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
				int in = 0;
				if (len > 1e-9 && h[2] > 0) {
					for (int q = 0; q < 3; q++)
						h[q] /= len;
					mb_sc_from_dir(h, &u, &w);
					int ci = (int)(u * R), cj = (int)(w * R);
					if (ci > R - 1)
						ci = R - 1;
					if (cj > R - 1)
						cj = R - 1;
					int m = cov[(size_t)cj * R + ci];
					double td =
						acos(fmin(1,
							o[0] * h[0] + o[1] * h[1] + o[2] * h[2])) *
						180 / MB_PI;
					in = m && td <= m - 1 + 2;
				}
				for (int c = 0; c < 3; c++) {
					size_t k = 3 * ((size_t)va * ni2 + lb) + c;
					double d = (double)a[k] - b[k];
					df += d * d;
					sf += (double)b[k] * b[k];
					if (in) {
						dc += d * d;
						sc += (double)b[k] * b[k];
					}
				}
			}
		double mn = HUGE_VAL, mx = -HUGE_VAL;
		for (size_t c = 0; c < (size_t)R * R; c++) {
			double x = rep.ndf.lev[0][c];
			if (x < mn)
				mn = x;
			if (x > mx)
				mx = x;
		}
		printf("%lld %.6g %.6g %.4f %.4f %.6g %.6g\n", (long long)p, sc > 0 ? dc / sc : 0,
			sf > 0 ? df / sf : 0, rep.ior[1], t.ior[1], mn, mx);
		mb_truth_model_free(&tb);
	}
	mb_truth_lib_free(lib);
	mbs_close(rd);
	mbs_free_table(tt);
	mb_brdf_free(&rep);
	mb_brdfvec_free(&v);
	free(a);
	free(b);
	mb_close_stdout();
	return 0;
}
