# The error estimate without ground truth (mb-resid(1)) against the true
# per-texel error (mb-eval -m): Spearman's rank correlation over the texels
# of each case, and over the cases of their means.
#
# Cases, each a SIZE x SIZE material of mb-synth under N = 50 disk lights
# plus the Royal Esplanade map (as tests/validate/core.sh), reconstructed
# the way lib/mb.mk does (mb-loo's sum weight for mb-lle -m soft):
#   default swirl smooth   M = 100 true representatives, noiseless keys
#   default_M30            30 representatives: larger matching errors
#   default_noise          keys with mb-synth -n 0.01 (1% noise)
#   default_probe          representatives fitted by mb-ndf to PROBE points
#                          of the noisy simulated probe (mb-synth probe |
#                          mb-hdr | mb-refl | mb-ndf): model error, and the
#                          fit residual in the estimate
# The true error is measured on a BRDF vector of 4,8 (as lib/mb.mk's error
# map): on default at 64x64 its per-texel ranks agreed with those of the
# default 8,16 at 0.97.
#
# Figures: key_residual_rank_corr_CASE, resid_mean_CASE and
# brdf_rel_l2_CASE (the estimate's mean and the true mean), and
# key_residual_rank_corr_cases over the cases' means.
# MB_VALIDATE_RESID_SIZE (32), MB_VALIDATE_RESID_CASES and
# MB_VALIDATE_RESID_PROBE (40 points) change the cost: at the defaults the
# script took 114 s (71 s of CPU) on this 2-core machine, shared.
set -eu
size=${MB_VALIDATE_RESID_SIZE:-32}
cases=${MB_VALIDATE_RESID_CASES:-default swirl smooth default_M30 default_noise default_probe}
probe=${MB_VALIDATE_RESID_PROBE:-40}
env=$TOP/tests/data/royal_esplanade_1k.hdr
rank_corr() { awk -f "$TOP/tests/validate/spearman.awk" "$@" | cut -d' ' -f1; }
fig() { awk -v n="$1" '$1 == n { print $2 }' "$2"; }
# the records of a spatial stream as text, one texel a line
records() { mb-cat -t "$1" | awk 'd; /^$/ { d = 1 }'; }

for c in $cases; do
	m=${c%%_*} M=100 opts= reps=$c/reps.mbs
	case $c in
	*_M30) M=30 ;;
	*_noise) opts="-n 0.01" ;;
	esac
	mb-synth -m "$m" -W "$size" -H "$size" -M $M -N 50 $opts -e "$env" -o "$c" 2>>warnings
	if [ "${c#*_}" = probe ]; then
		mb-synth probe -t "$c/truth.mbs" -n "$probe" -c "$c/device.cal" -o "$c/scene.mbs"
		mb-hdr "$c/scene.mbs" | mb-refl -c "$c/device.cal" 2>>warnings >"$c/slices.mbs"
		mb-ndf "$c/slices.mbs" >"$c/fitted.mbs" 2>>warnings
		reps=$c/fitted.mbs
	fi
	mb-svd "$c/lights.mbs" >"$c/svd.mbs" 2>>warnings
	mb-proj -r "$c/svd.mbs" "$reps" >"$c/match.mbs"
	mb-loo "$c/match.mbs" "$reps" >"$c/loo.txt" 2>>warnings
	mb-proj "$c/svd.mbs" "$c/keys.mbs" >"$c/ukeys.mbs"
	mb-knn "$c/match.mbs" <"$c/ukeys.mbs" |
		mb-lle -s "$(fig loo_sum_weight "$c/loo.txt")" "$c/match.mbs" |
		mb-maps -o "$c/sv" "$reps" "$c/match.mbs" 2>>warnings
	mb-resid -o "$c/resid.mbs" "$c/svd.mbs" "$c/match.mbs" "$c/sv/svbrdf.mbs" "$c/ukeys.mbs" \
		>"$c/resid.txt"
	mb-eval -b 4,8 -m "$c/err.exr" "$c/truth.mbs" "$c/sv/svbrdf.mbs" "$reps" >"$c/eval.txt" \
		2>>warnings
	mb-cat -i "$c/err.exr" >"$c/err.mbs"
	records "$c/resid.mbs" | awk '{ print $1 }' >"$c/est.txt"
	records "$c/err.mbs" >"$c/true.txt"
	echo "key_residual_rank_corr_$c $(paste "$c/est.txt" "$c/true.txt" | rank_corr)"
	echo "resid_mean_$c $(fig resid_mean "$c/resid.txt")"
	echo "brdf_rel_l2_$c $(fig brdf_rel_l2 "$c/eval.txt")"
	echo "resid_base_key_$c $(fig resid_base_key "$c/resid.txt")"
	echo "$(fig resid_mean "$c/resid.txt") $(fig brdf_rel_l2 "$c/eval.txt")" >>means.txt
	rm -f "$c/sv/reps.mbs" "$c/scene.mbs"
done
echo "key_residual_rank_corr_cases $(rank_corr means.txt)"
