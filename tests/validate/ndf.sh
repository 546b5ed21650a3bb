# Phase 1 reconstruction (paper sec. 4.1, eq. 19-21): mb-ndf fits the
# microfacet model with a tabulated NDF to the six slices of each point of a
# validation set rendered by mb-synth's condenser simulation with the
# sensor's noise on (12 bits, shot and read noise, two exposures merged by
# mb-hdr), through mb-hdr | mb-refl | mb-ndf.  The set: isotropic GGX and
# Beckmann from rough (0.5) to near-mirror (0.01), anisotropic lobes at
# several orientations, two two-lobe satins, coloured diffuse terms and
# some coloured (metal-like) specular ones; index of refraction 1.45-1.6.
# The probe's camera is a colour (BGGR mosaic) one, as mb-synth's default.
# The hole's discard test is off (-t 1e9): this measures the fit.
#
# Figures (relative squared L2 over the BRDF vector, formats/mbrep.5):
#   ndf_brdf_rel_l2_median, _max     over the directions the device covers:
#                                    half vector in a covered NDF cell and
#                                    angle(o, h) within what was measured
#   ndf_brdf_rel_l2_median_full, _max_full   over the whole hemisphere
#   ndf_brdf_rel_l2_NAME             per material, covered directions
#   ndf_brdf_rel_l2_median_70, _max_70       over the elements whose view and
#                                    light are both within 70 degrees of the
#                                    normal (mb-eval(1), brdf_rel_l2_70)
#   ndf_grazing_ratio_median, _p95   reconstructed over true reflectance
#                                    beyond 70 degrees, over the points
#                                    (mb-eval(1), grazing_ratio)
#   ndf_ior_err                      median |eta fitted - eta true|
#   ndf_ior_err_determined           the same over the points whose eta the
#                                    data determined
#   ndf_ior_determined               their fraction (the rest keep 1.33)
#   ndf_points_left_out              points whose fit failed
set -eu
. "$TOP/tests/validate/ndf-fit.subr"
cat >truth.txt <<'TRUTH'
#?MBS-TEXT 1
MATERIAL=ndf-validation
TRUTH_RES=400
WIDTH=14
HEIGHT=1
COUNT=14
FIELD=rho_d f32[3]
FIELD=c_s f32[3]
FIELD=eta f32[1]
FIELD=ndf f32[5]
FIELD=material i32[1]
FIELD=normal f32[3]

0.12 0.05 0.03 0.5 0.5 0.5 1.5 0 0.5 0.5 0 0 0 0 0 1
0.03 0.08 0.12 0.5 0.5 0.5 1.5 0 0.2 0.2 0 0 1 0 0 1
0.03 0.03 0.03 0.6 0.45 0.3 1.6 0 0.08 0.08 0 0 2 0 0 1
0.1 0.1 0.02 0.4 0.4 0.4 1.5 0 0.03 0.03 0 0 3 0 0 1
0.02 0.02 0.02 0.7 0.7 0.7 1.5 0 0.01 0.01 0 0 4 0 0 1
0.06 0.12 0.06 0.5 0.5 0.5 1.5 1 0.4 0.4 0 0 5 0 0 1
0.04 0.02 0.1 0.5 0.5 0.5 1.45 1 0.15 0.15 0 0 6 0 0 1
0.05 0.05 0.05 0.6 0.6 0.6 1.6 1 0.05 0.05 0 0 7 0 0 1
0.01 0.01 0.01 0.7 0.6 0.5 1.5 0 0.3 0.06 0 0 8 0 0 1
0.01 0.01 0.01 0.5 0.6 0.7 1.5 0 0.3 0.06 0.5236 0 9 0 0 1
0.08 0.03 0.03 0.5 0.5 0.5 1.55 0 0.05 0.25 1.309 0 10 0 0 1
0.04 0.04 0.04 0.5 0.5 0.5 1.5 1 0.08 0.3 2.0944 0 11 0 0 1
0.15 0.02 0.04 0.4 0.4 0.4 1.5 2 0.15 0.3 0 0.349 12 0 0 1
0.02 0.06 0.1 0.4 0.4 0.4 1.5 2 0.1 0.25 0.7854 0.5236 13 0 0 1
TRUTH
names="ggx0.5 ggx0.2 ggx0.08 ggx0.03 ggx0.01 beckmann0.4 beckmann0.15 beckmann0.05 aniso0 aniso30 aniso75 beckmann_aniso120 satin0 satin45"
mb-cat -T truth.txt >truth.mbs
ndf_fit 14
med_max ndf_brdf_rel_l2 "" cov.txt
med_max ndf_brdf_rel_l2 _full full.txt
# mb-eval on the fitted points: a truth of those texels in the order of
# reps.mbs, each weighting its own representative by 1 (no oracle: across
# materials it would mean nothing here)
mb-cat -t -f point reps.mbs | sed '1,/^$/d' >points.txt
awk 'NR == FNR { p[n++] = $1; next }
	!body { if ($0 == "") { body = 1; print "WIDTH=" n; print "COUNT=" n; print ""; next }
		if ($0 !~ /^(WIDTH|COUNT)=/) print; next }
	{ rec[k++] = $0 }
	END { for (i = 0; i < n; i++) print rec[p[i]] }' points.txt truth.txt | mb-cat -T >fit-truth.mbs
awk 'END { print "#?MBS-TEXT 1"; print "NREPS=" NR; print "WIDTH=" NR; print "HEIGHT=1"
	print "FIELD=rep i32[1]"; print "FIELD=w f32[1]"; print ""
	for (i = 0; i < NR; i++) print i, 1 }' points.txt | mb-cat -T >fit-svbrdf.mbs
mb-eval -O -n 0 fit-truth.mbs fit-svbrdf.mbs reps.mbs >eval.txt
awk '$1 ~ /^brdf_rel_l2_70_mat/ { print $2 }' eval.txt | sort -g >in70.txt
med_max ndf_brdf_rel_l2 _70 in70.txt
echo "ndf_grazing_ratio_median $(awk '$1 == "grazing_ratio_median" { print $2 }' eval.txt)"
echo "ndf_grazing_ratio_p95 $(awk '$1 == "grazing_ratio_p95" { print $2 }' eval.txt)"
awk -v names="$names" 'BEGIN { split(names, n, " ") } { print "ndf_brdf_rel_l2_" n[$1 + 1], $2 }' err.txt
awk '{ d = $4 - $5; print (d < 0 ? -d : d) }' err.txt | sort -g >ior.txt
echo "ndf_ior_err $(med ior.txt)"
# which points' eta the data determined: mb-ndf -v's "gain" at least 0.005
sed -n 's/.*point \([0-9]*\): .*(gain \([-0-9.e]*\)).*/\1 \2/p' ndf.log >gain.txt
awk 'NR == FNR { g[$1] = $2; next } g[$1] >= 0.005 { d = $4 - $5; print (d < 0 ? -d : d) }' gain.txt err.txt |
	sort -g >ior-det.txt
echo "ndf_ior_err_determined $(med ior-det.txt)"
awk '{ n++; if ($2 >= 0.005) k++ } END { printf "ndf_ior_determined %.3g\n", k / n }' gain.txt
echo "ndf_points_left_out $(grep -c 'left out:' ndf.log || true)"
