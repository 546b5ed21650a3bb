# Phase 1 on reflectance outside mb's model (issue 15): one texel each of
# six bare conductors with published complex indices (mb-synth's aluminium,
# gold, copper, silver, chromium, nickel: lib/sim/materials.c), a metallic
# paint and a phenolic (clearcoat kind), a plaster and a glossy rough
# diffuse (oren-nayar), a velvet (fabric), and a measured table that
# t-truth writes from another velvet (measured kind, formats/mbmeasured.5),
# through the noisy simulated probe as ndf.sh: mb-synth probe -> mb-hdr ->
# mb-refl -> mb-ndf, each representative against its truth by t-ndf err
# (the truth's BRDF vector by mb_truth_vec).  Bare metals are twenty times
# brighter than the dielectrics ndf.sh's two exposures are set for: there
# their lobes saturate and the fit reads a clipped, too wide peak (gold
# 0.21, silver 0.44 whole hemisphere), so the bracket is four exposures
# three stops apart, as a capture of metals needs (gold 0.00054, silver
# 0.00014).
#
# Figures (relative squared L2 over the BRDF vector, formats/mbrep.5):
#   ndf_oom_brdf_rel_l2_median, _max    over the whole hemisphere
#   ndf_oom_brdf_rel_l2_median_covered, _max_covered   over the directions
#                                       the device covers (as ndf.sh)
#   ndf_oom_brdf_rel_l2_NAME            per material, whole hemisphere
#   ndf_oom_brdf_rel_l2_covered_NAME    per material, covered directions
#   ndf_oom_hemi_over_probe_max         the largest ratio of a
#                                       representative's hemisphere error to
#                                       its covered-region error
#   ndf_oom_points_left_out             points whose fit failed
set -eu
. "$TOP/tests/validate/ndf-fit.subr"
t-truth measured velvet.bin
cs=0.785398
cat >truth.txt <<TRUTH
#?MBS-TEXT 1
MATERIAL=oom-validation
TRUTH_RES=400
MEASURED_0=velvet.bin
WIDTH=12
HEIGHT=1
COUNT=12
FIELD=rho_d f32[3]
FIELD=c_s f32[3]
FIELD=ior f32[6]
FIELD=ndf f32[5]
FIELD=material i32[1]
FIELD=normal f32[3]
FIELD=kind i32[1]
FIELD=param f32[8]

0 0 0 $cs $cs $cs 1.56 1.02 0.63 7.71 6.63 5.45 0 0.08 0.08 0 0 0 0 0 1 0 0 0 0 0 0 0 0 0
0 0 0 $cs $cs $cs 0.109 0.29 1.47 3.529 2.39 1.77 0 0.05 0.05 0 0 1 0 0 1 0 0 0 0 0 0 0 0 0
0 0 0 $cs $cs $cs 0.088 0.77 1.16 3.76 2.41 2.33 0 0.15 0.15 0 0 2 0 0 1 0 0 0 0 0 0 0 0 0
0 0 0 $cs $cs $cs 0.050 0.051 0.052 4.43 3.58 2.68 0 0.03 0.03 0 0 3 0 0 1 0 0 0 0 0 0 0 0 0
0 0 0 $cs $cs $cs 3.09 3.18 2.33 3.34 3.33 3.14 0 0.1 0.1 0 0 4 0 0 1 0 0 0 0 0 0 0 0 0
0 0 0 $cs $cs $cs 1.99 1.92 1.73 4.26 3.61 2.95 0 0.2 0.2 0 0 5 0 0 1 0 0 0 0 0 0 0 0 0
0.013 0.003 0.003 0.4 0.3 0.25 0.088 0.77 1.16 3.76 2.41 2.33 0 0.3 0.3 0 0 6 0 0 1 1 1 0.02 1.5 0 0 0 0 0
0.13 0.04 0.02 0 0 0 1.5 1.5 1.5 0 0 0 0 0.4 0.4 0 0 7 0 0 1 1 1 0.06 1.55 0 0 0 0 0
0.24 0.23 0.2 0 0 0 1.5 1.5 1.5 0 0 0 0 0.5 0.5 0 0 8 0 0 1 2 0.5 0 0 0 0 0 0 0
0.1 0.1 0.1 0.2 0.2 0.2 1.5 1.5 1.5 0 0 0 0 0.1 0.1 0 0 9 0 0 1 2 0.3 0 0 0 0 0 0 0
0.08 0.02 0.016 0 0 0 1.5 1.5 1.5 0 0 0 0 0.5 0.5 0 0 10 0 0 1 3 0.8 0.15 0.15 0.4 0.15 8 0 0
0 0 0 0 0 0 1.5 1.5 1.5 0 0 0 0 0.5 0.5 0 0 11 0 0 1 4 0 0 0 0 0 0 0 0
TRUTH
names="aluminium gold copper silver chromium nickel carpaint phenolic plaster glossy_rough velvet measured_velvet"
mb-cat -T truth.txt >truth.mbs
ndf_fit 12 -e 0.004,0.0005,0.0000625,0.0000078
med_max ndf_oom_brdf_rel_l2 "" full.txt
med_max ndf_oom_brdf_rel_l2 _covered cov.txt
awk -v names="$names" 'BEGIN { split(names, n, " ") } { print "ndf_oom_brdf_rel_l2_" n[$1 + 1], $3 }' err.txt
awk -v names="$names" 'BEGIN { split(names, n, " ") } { print "ndf_oom_brdf_rel_l2_covered_" n[$1 + 1], $2 }' err.txt
awk '{ r = $2 > 0 ? $3 / $2 : ($3 > 0 ? 1e30 : 1); if (r > m) m = r } END { printf "ndf_oom_hemi_over_probe_max %.4g\n", m }' err.txt
echo "ndf_oom_points_left_out $(grep -c 'left out:' ndf.log || true)"
