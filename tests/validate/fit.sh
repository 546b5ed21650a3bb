# The per-texel analytic fit (mb-fit(1), issue 16): what a renderer's
# one-lobe GGX keeps of a reconstructed SVBRDF, and what the manifold
# reconstruction buys over it against the truth.
#
# default and swirl: mb-synth at SIZE x SIZE, M = 100 representatives,
# N = 50 key lights (disk 0.4 pi plus the Royal Esplanade map), mb's default
# reconstruction (soft weights over every representative).  brushed and
# bumpy: at SIZE x SIZE with M = 12 bases in their local frame, enlarged as
# tests/validate/enlarge.sh does (brushed -t 360 -n 0, bumpy -t 1
# -n 48,16,40), k = 10 convex weights.  Each SVBRDF is fitted with mb-fit.
#
# Figures, per material (prefix MATERIAL_):
#   param_fit_brdf_rel_l2_median, _p95
#                   the fit against the SVBRDF it was fitted to (mb-fit -E,
#                   BRDF vector 8,16, SAMPLES texels)
#   brdf_rel_l2_N50, brdf_rel_l2_param_N50
#                   mean relative squared L2 error against the truth of the
#                   SVBRDF and of its fit (mb-eval, same SAMPLES texels)
#   brdf_rel_l2_median_N50, brdf_rel_l2_param_median_N50
#   param_tangent_err_deg_median (brushed)
#                   the fit's anisotropy direction (its wider axis) against
#                   the truth's, modulo 180 degrees, over anisotropic texels
#   param_normal_err_deg_median (bumpy)
#   fit_s           mb-fit's wall seconds (-E included)
# MB_VALIDATE_FIT_SIZE (default 64), MB_VALIDATE_FIT_SAMPLES (256) and
# MB_VALIDATE_FIT_MATERIALS change that.
set -eu
size=${MB_VALIDATE_FIT_SIZE:-64}
samples=${MB_VALIDATE_FIT_SAMPLES:-256}
materials=${MB_VALIDATE_FIT_MATERIALS:-default swirl brushed bumpy}
env=$TOP/tests/data/royal_esplanade_1k.hdr
fig() { awk -v n="$1" '$1 == n { print $2 }' "$2"; }
now() { date +%s.%N; }

for m in $materials; do
	case $m in
	brushed | bumpy)
		enl="-t 360 -n 0"
		[ "$m" = bumpy ] && enl="-t 1 -n 48,16,40"
		mb-synth -m "$m" -W "$size" -H "$size" -M 12 -N 50 -l 32 -r 100 -T 100 \
			-o "$m" 2>>warnings
		mb-svd "$m/lights.mbs" >"$m.svd" 2>>warnings
		mb-proj "$m.svd" "$m/keys.mbs" >"$m.ukeys"
		mb-enlarge $enl "$m/reps.mbs" >"$m.refs"
		mb-proj -r "$m.svd" "$m/reps.mbs" "$m.refs" | mb-cull >"$m.match"
		mb-knn -k 10 "$m.match" <"$m.ukeys" | mb-lle -m convex "$m.match" |
			mb-maps -o "$m.sv" "$m/reps.mbs" "$m.match" 2>>warnings
		;;
	*)
		mb-synth -m "$m" -W "$size" -H "$size" -M 100 -N 50 -e "$env" -o "$m" 2>>warnings
		mb-svd "$m/lights.mbs" >"$m.svd" 2>>warnings
		mb-proj -r "$m.svd" "$m/reps.mbs" >"$m.match"
		mb-loo "$m.match" "$m/reps.mbs" >"$m.loo"
		mb-proj "$m.svd" "$m/keys.mbs" | mb-knn "$m.match" |
			mb-lle -m soft -s "$(fig loo_sum_weight "$m.loo")" "$m.match" |
			mb-maps -o "$m.sv" "$m/reps.mbs" "$m.match" 2>>warnings
		;;
	esac
	t0=$(now)
	mb-fit -E "$m.fitfig" -n "$samples" -o "$m.fit" "$m.sv/reps.mbs" "$m.sv/svbrdf.mbs"
	t1=$(now)
	mb-eval -O -n "$samples" "$m/truth.mbs" "$m.sv/svbrdf.mbs" "$m.fit" "$m.sv/reps.mbs" \
		>"$m.eval"
	awk -v m="$m" -v s="$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')" '
		FNR == NR { f[$1] = $2; next }
		{ e[$1] = $2 }
		END {
			printf "%s_param_fit_brdf_rel_l2_median %s\n", m, f["fit_brdf_rel_l2_median"]
			printf "%s_param_fit_brdf_rel_l2_p95 %s\n", m, f["fit_brdf_rel_l2_p95"]
			printf "%s_brdf_rel_l2_N50 %s\n", m, e["brdf_rel_l2_1"]
			printf "%s_brdf_rel_l2_param_N50 %s\n", m, e["brdf_rel_l2_2"]
			printf "%s_brdf_rel_l2_median_N50 %s\n", m, e["brdf_rel_l2_median_1"]
			printf "%s_brdf_rel_l2_param_median_N50 %s\n", m, e["brdf_rel_l2_median_2"]
			if (m == "brushed")
				printf "%s_param_tangent_err_deg_median %s\n", m, e["tangent_err_deg_median_2"]
			if (m == "bumpy")
				printf "%s_param_normal_err_deg_median %s\n", m, e["normal_err_deg_median_2"]
			printf "%s_fit_s %.1f\n", m, s
		}' "$m.fitfig" "$m.eval"
done
