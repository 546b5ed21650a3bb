# The whole bootstrap on a material outside mb's model (mb-synth -m oom:
# metallic paint under a clear coat that fades, phenolic, velvet, Oren-Nayar
# plaster, a gold band; sharp edges), issue 15's test of the real world:
# representatives fitted by mb-ndf to PROBE points of the noisy simulated
# probe (mb-synth probe | mb-hdr | mb-refl | mb-ndf; four exposures three
# stops apart, as a capture of metals needs), keys of N = 20, 50, 100 disk
# lights and the environment map, the chain of lib/mb.mk (mb-proj, mb-knn,
# mb-lle with mb-loo's sum weight, mb-maps), measured by mb-eval against
# the truth, with its oracle floor (the best non-negative combination of the
# same representatives fitted to the true BRDF: the model's share of the
# error), and mb-resid's estimate ranked against the true per-texel error.
#
# Figures (N the light count):
#   core_oom_brdf_rel_l2_N            whole hemisphere
#   core_oom_brdf_rel_l2_70_N         view and light within 70 degrees
#   core_oom_oracle_brdf_rel_l2_N50, core_oom_oracle_brdf_rel_l2_70_N50
#   core_oom_grazing_ratio_median_N50, _p95_N50
#   core_oom_over_oracle_N50          the first over the oracle
#   key_residual_rank_corr_oom_N50    Spearman, mb-resid vs mb-eval -m
# Then the same for mb-synth's single-kind out-of-model materials carpaint
# (clear coat over a metallic base), velvet (sheen and retro-reflection) and
# plaster (Oren-Nayar), named core_oom_MATERIAL_* and
# key_residual_rank_corr_MATERIAL_N50.
# MB_VALIDATE_OOM_SIZE (32), MB_VALIDATE_OOM_PROBE (100 points),
# MB_VALIDATE_OOM_MATERIALS (oom carpaint velvet plaster).
set -eu
size=${MB_VALIDATE_OOM_SIZE:-32}
materials=${MB_VALIDATE_OOM_MATERIALS:-oom carpaint velvet plaster}
probe=${MB_VALIDATE_OOM_PROBE:-100}
env="$TOP/tests/data/royal_esplanade_1k.hdr"
fig() { awk -v n="$1" '$1 == n { print $2 }' "$2"; }
records() { mb-cat -t "$1" | awk 'd; /^$/ { d = 1 }'; }
run() {
	mat=$1 p=$2 r=$3
	rm -rf t N20 N50 N100
	mb-synth -m "$mat" -W "$size" -H "$size" -N 20 -w truth -o t 2>>warnings
	mb-synth probe -t t/truth.mbs -n "$probe" -e 0.004,0.0005,0.0000625,0.0000078 -c device.cal \
		-o scene.mbs
	mb-hdr scene.mbs | mb-refl -c device.cal 2>>warnings >slices.mbs
	rm -f scene.mbs
	mb-ndf slices.mbs >reps.mbs 2>ndf.log
	echo "${p}_reps $(records reps.mbs | wc -l)"
	for N in 20 50 100; do
		c=N$N
		mb-synth -m "$mat" -W "$size" -H "$size" -N $N -e "$env" -w lights,keys -o "$c" 2>>warnings
		mb-svd "$c/lights.mbs" >"$c/svd.mbs" 2>>warnings
		mb-proj -r "$c/svd.mbs" reps.mbs >"$c/match.mbs"
		mb-loo "$c/match.mbs" reps.mbs >"$c/loo.txt" 2>>warnings
		mb-proj "$c/svd.mbs" "$c/keys.mbs" >"$c/ukeys.mbs"
		mb-knn "$c/match.mbs" <"$c/ukeys.mbs" |
			mb-lle -s "$(fig loo_sum_weight "$c/loo.txt")" "$c/match.mbs" |
			mb-maps -o "$c/sv" reps.mbs "$c/match.mbs" 2>>warnings
		opt=-O
		[ $N = 50 ] && opt=
		mb-eval $opt t/truth.mbs "$c/sv/svbrdf.mbs" reps.mbs >"$c/eval.txt" 2>>warnings
		echo "${p}_brdf_rel_l2_$c $(fig brdf_rel_l2 "$c/eval.txt")"
		echo "${p}_brdf_rel_l2_70_$c $(fig brdf_rel_l2_70 "$c/eval.txt")"
		[ $N = 50 ] || continue
		o=$(fig oracle_brdf_rel_l2 "$c/eval.txt")
		echo "${p}_oracle_brdf_rel_l2_$c $o"
		echo "${p}_oracle_brdf_rel_l2_70_$c $(fig oracle_brdf_rel_l2_70 "$c/eval.txt")"
		echo "${p}_grazing_ratio_median_$c $(fig grazing_ratio_median "$c/eval.txt")"
		echo "${p}_grazing_ratio_p95_$c $(fig grazing_ratio_p95 "$c/eval.txt")"
		awk -v a="$(fig brdf_rel_l2 "$c/eval.txt")" -v b="$o" -v p="$p" \
			'BEGIN { printf "%s_over_oracle_N50 %.4g\n", p, (b > 0 ? a / b : 0) }'
		mb-resid -o "$c/resid.mbs" "$c/svd.mbs" "$c/match.mbs" "$c/sv/svbrdf.mbs" "$c/ukeys.mbs" \
			>"$c/resid.txt"
		mb-eval -O -b 4,8 -m "$c/err.exr" t/truth.mbs "$c/sv/svbrdf.mbs" reps.mbs >/dev/null \
			2>>warnings
		mb-cat -i "$c/err.exr" >"$c/err.mbs"
		records "$c/resid.mbs" | awk '{ print $1 }' >"$c/est.txt"
		records "$c/err.mbs" >"$c/true.txt"
		echo "key_residual_rank_corr_${r}_$c $(paste "$c/est.txt" "$c/true.txt" |
			awk -f "$TOP/tests/validate/spearman.awk" | cut -d' ' -f1)"
	done
}
for m in $materials; do
	if [ "$m" = oom ]; then run oom core_oom oom; else run "$m" "core_oom_$m" "$m"; fi
done
