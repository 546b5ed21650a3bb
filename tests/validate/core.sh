# Bootstrapping core (paper sec. 3, 5.1): mb-synth's materials reconstructed
# from BRDF-level keys and measured against their ground truth.
#
# Per material: one mb-synth run renders keys for SETS x NMAX lights (a disk
# light of radius 0.4 pi at positions of a jittered low-discrepancy sequence,
# plus the Royal Esplanade environment map, as in sec. 5.1).  Light set s is
# lights [s NMAX, (s+1) NMAX); "N lights of set s" are its first N, so each
# figure below is the mean over SETS light sets.  Every reconstruction of a
# material is measured in one mb-eval pass on the same sampled texels.
#
# The default material runs at 256x256 with 3 light sets, the others at
# 128x128 with 2 sets.  At these defaults, with the default reconstruction
# over the whole table of 300 (k = 300 at N = 200 is the slowest part), the
# script took 71 minutes (4240 s, 154% CPU) on this 2-core machine on
# 2026-12-17, about 33 of them the default material and 8 to 10 each of the
# others; a few minutes of tests ran beside it.
# Besides the errors over the whole hemisphere (mb-eval(1)): the error
# within 70 degrees (brdf_rel_l2_70_N*), the grazing ratio
# (grazing_ratio_median_N*, grazing_ratio_p95_N*) and the oracle floor
# (oracle_brdf_rel_l2_N50, oracle_brdf_rel_l2_70_N50).
# MB_VALIDATE_SIZE, MB_VALIDATE_OTHER_SIZE (texels a side), MB_VALIDATE_SETS,
# MB_VALIDATE_OTHER_SETS, MB_VALIDATE_MATERIALS and MB_VALIDATE_SAMPLES
# change that; MB_VALIDATE_METHOD, MB_VALIDATE_K and MB_VALIDATE_LLE_OPTS
# the reconstruction measured as mb's default (mb-lle -m, mb-knn -k or - for
# its default, further mb-lle options such as -s or -l, or auto for the sum
# weight mb-loo chooses, as lib/mb.mk does).
set -eu
main_size=${MB_VALIDATE_SIZE:-256}
other_size=${MB_VALIDATE_OTHER_SIZE:-128}
materials=${MB_VALIDATE_MATERIALS:-default swirl paper satin smooth}
main_sets=${MB_VALIDATE_SETS:-3}
other_sets=${MB_VALIDATE_OTHER_SETS:-2}
samples=${MB_VALIDATE_SAMPLES:-2048}
M=300
NMAX=200
# mb's default reconstruction, as lib/mb.mk makes it (mb-lle(1)):
# non-negative weights with a soft sum-to-one penalty (mb-lle -m soft) over
# mb-knn's default neighbourhood (all M = 300 representatives), the sum
# weight chosen by mb-loo on the representatives
METHOD=${MB_VALIDATE_METHOD:-soft}
K=${MB_VALIDATE_K:--}
LLE_OPTS=${MB_VALIDATE_LLE_OPTS:-auto}
env=$TOP/tests/data/royal_esplanade_1k.hdr
Ns="20 50 100 200"
# the other reconstructions at N = 50, name:method:k.  nearest, global and
# nnls are the baselines; lle is eq. 11-12 as the paper gives them (at k 10
# and 64, inside the paper's flat range 4-60); convex_k64 was the default
# before soft, soft_k64 (s = 0.1 over 64 neighbours) before the present one;
# soft_s0.1 is the default neighbourhood with mb-lle's fixed sum weight.
variants="nearest:nearest:1 global:global:64 nnls:nnls:64 lle:lle:10 lle_k64:lle:64
	convex_k10:convex:10 convex_k64:convex:64 nonneg:nonneg:64 soft_k64:soft:64 soft_s0.1:soft:-"
ksweep="1 2 4 8 16 32 64 128 300"
Kdef=$K; [ "$K" = - ] && Kdef=$M   # mb-knn's default k for M <= 512

# figure of a "name value" file
fig() { awk -v n="$1" '$1 == n { print $2 }' "$2"; }
# mean of numbers on stdin
mean() { awk '{ s += $1; n++ } END { printf "%.6g\n", s / n }'; }

# reconstruct DIR SET N METHOD K [MB-LLE OPTIONS]: svd, matching vectors, keys, neighbours,
# weights, maps for the first N lights of set SET; K - is mb-knn's default,
# OPTIONS auto mb-loo's sum weight for soft
reconstruct() {
	out=$1 set=$2 n=$3 method=$4 k=$5 opts=${6:-}
	kopt=; [ "$k" = - ] || kopt="-k $k"
	lo=$((set * NMAX))
	mkdir -p "$out"
	if [ ! -f "$mat/svd_${set}_$n.mbs" ]; then
		mb-cat -r $lo:$((lo + n)) -k N=$n "$mat/lights.mbs" >"$mat/lights_${set}_$n.mbs"
		mb-svd "$mat/lights_${set}_$n.mbs" >"$mat/svd_${set}_$n.mbs" 2>>warnings
		mb-proj -r "$mat/svd_${set}_$n.mbs" "$mat/reps.mbs" >"$mat/match_${set}_$n.mbs"
		mb-cat -f "key[$((3 * lo)):$((3 * (lo + n)))]=key" -k N=$n "$mat/keys.mbs" |
			mb-proj "$mat/svd_${set}_$n.mbs" >"$mat/ukeys_${set}_$n.mbs"
	fi
	if [ "$opts" = auto ]; then
		loo=$mat/loo_${set}_${n}_$k.txt
		[ -f "$loo" ] || mb-loo $kopt "$mat/match_${set}_$n.mbs" "$mat/reps.mbs" >"$loo"
		opts="-s $(fig loo_sum_weight "$loo")"
	fi
	mb-knn $kopt "$mat/match_${set}_$n.mbs" <"$mat/ukeys_${set}_$n.mbs" |
		mb-lle -m "$method" $opts "$mat/match_${set}_$n.mbs" |
		mb-maps -o "$out" "$mat/reps.mbs" "$mat/match_${set}_$n.mbs"
	# only svbrdf.mbs is measured: the copy of the representatives (200 MB at
	# M = 300) and the pictures would fill the disk over ~50 reconstructions
	rm -f "$out/reps.mbs" "$out"/*.exr
}

for m in $materials; do
	sfx=; [ "$m" = default ] || sfx=_$m
	if [ "$m" = default ]; then size=$main_size sets=$main_sets; else size=$other_size sets=$other_sets; fi
	mat=$m
	mb-synth -m "$m" -W "$size" -H "$size" -M $M -N $((sets * NMAX)) -e "$env" -o "$mat" 2>>warnings
	list=
	names=
	add() { list="$list $1/svbrdf.mbs"; names="$names $2"; }
	s=0
	while [ $s -lt $sets ]; do
		for n in $Ns; do
			reconstruct "$mat/rec_${s}_$n" $s $n $METHOD $K "$LLE_OPTS"
			add "$mat/rec_${s}_$n" "N${n}_s$s"
		done
		for v in $variants; do
			set -- $(echo "$v" | tr : ' ')
			reconstruct "$mat/${1}_$s" $s 50 $2 $3
			add "$mat/${1}_$s" "${1}_s$s"
		done
		s=$((s + 1))
	done
	for k in $ksweep; do
		if [ "$k" = "$Kdef" ]; then
			# the default itself: set 0's N = 50 reconstruction
			add "$mat/rec_0_50" "k$k"
		else
			reconstruct "$mat/k_$k" 0 50 $METHOD $k "$LLE_OPTS"
			add "$mat/k_$k" "k$k"
		fi
	done
	mb-eval -n "$samples" "$mat/truth.mbs" $list "$mat/reps.mbs" >"$mat/eval.txt"

	# collect: eval suffix _i belongs to the i-th name; columns: name, then
	# the figures of $cols (mb-eval(1))
	cols="brdf_rel_l2 brdf_rel_l2_70 grazing_ratio_median grazing_ratio_p95 oracle_brdf_rel_l2 oracle_brdf_rel_l2_70"
	i=1
	for name in $names; do
		line=$name
		for c in $cols; do line="$line $(fig ${c}_$i "$mat/eval.txt")"; done
		echo "$line"
		i=$((i + 1))
	done >"$mat/errors.txt"
	for n in $Ns; do
		echo "brdf_rel_l2_N$n$sfx $(grep "^N${n}_s" "$mat/errors.txt" | awk '{ print $2 }' | mean)"
	done
	# the same within 70 degrees, the grazing ratio (reconstructed over true
	# reflectance beyond 70 degrees; its median and p95 over texels, each the
	# mean over the light sets), and the oracle floor: the best non-negative
	# combination of the representatives fitted to the truth, the same for
	# every N (the representatives do not change)
	for n in $Ns; do
		grep "^N${n}_s" "$mat/errors.txt" >"$mat/def_N$n.txt"
		echo "brdf_rel_l2_70_N$n$sfx $(awk '{ print $3 }' "$mat/def_N$n.txt" | mean)"
		echo "grazing_ratio_median_N$n$sfx $(awk '{ print $4 }' "$mat/def_N$n.txt" | mean)"
		echo "grazing_ratio_p95_N$n$sfx $(awk '{ print $5 }' "$mat/def_N$n.txt" | mean)"
	done
	echo "oracle_brdf_rel_l2_N50$sfx $(awk '{ print $6 }' "$mat/def_N50.txt" | mean)"
	echo "oracle_brdf_rel_l2_70_N50$sfx $(awk '{ print $7 }' "$mat/def_N50.txt" | mean)"
	for v in $variants; do
		name=${v%%:*}
		grep "^${name}_s" "$mat/errors.txt" | awk '{ print $2 }' | mean >"$mat/$name.mean"
	done
	# the global baseline at its strongest: with the sum-to-one constraint
	# or without it (Lawrence et al.'s plain non-negative fit), whichever wins
	echo "brdf_rel_l2_nearest_N50$sfx $(cat "$mat/nearest.mean")"
	echo "brdf_rel_l2_global_N50$sfx $(sort -g "$mat/global.mean" "$mat/nnls.mean" | head -1)"
	echo "brdf_rel_l2_global_sum1_N50$sfx $(cat "$mat/global.mean")"
	echo "brdf_rel_l2_global_nnls_N50$sfx $(cat "$mat/nnls.mean")"
	echo "brdf_rel_l2_lle_eq11_N50$sfx $(cat "$mat/lle.mean")"
	echo "brdf_rel_l2_lle_eq11_k64_N50$sfx $(cat "$mat/lle_k64.mean")"
	echo "brdf_rel_l2_convex_k10_N50$sfx $(cat "$mat/convex_k10.mean")"
	echo "brdf_rel_l2_convex_k64_N50$sfx $(cat "$mat/convex_k64.mean")"
	echo "brdf_rel_l2_soft_k64_N50$sfx $(cat "$mat/soft_k64.mean")"
	echo "brdf_rel_l2_soft_s0.1_N50$sfx $(cat "$mat/soft_s0.1.mean")"
	# mb-loo's estimate (no ground truth) and its choice, at N = 50
	if [ "$LLE_OPTS" = auto ]; then
		echo "loo_brdf_rel_l2_N50$sfx $(cat "$mat"/loo_*_50_"$K".txt | awk '$1 == "loo_brdf_rel_l2" { print $2 }' | mean)"
		echo "loo_sum_weight_N50$sfx $(fig loo_sum_weight "$mat/loo_0_50_$K.txt")"
	fi
	echo "brdf_rel_l2_nonneg_k64_N50$sfx $(cat "$mat/nonneg.mean")"
	# the default against the best baseline (< 1: the default wins)
	def50=$(grep "^N50_s" "$mat/errors.txt" | awk '{ print $2 }' | mean)
	best=$(sort -g "$mat/nearest.mean" "$mat/global.mean" "$mat/nnls.mean" | head -1)
	echo "default_over_best_baseline_N50$sfx $(awk -v a="$def50" -v b="$best" 'BEGIN { printf "%.4f\n", a / b }')"
	for k in $ksweep; do
		echo "brdf_rel_l2_k$k$sfx $(awk -v n="k$k" '$1 == n { print $2 }' "$mat/errors.txt")"
	done

	# distance preservation and local dimensionality at N = 50
	s=0
	while [ $s -lt $sets ]; do
		mb-tau "$mat/match_${s}_50.mbs" "$mat/reps.mbs" 2>>warnings
		s=$((s + 1))
	done >"$mat/tau.txt"
	echo "tau_g_N50$sfx $(awk '$1 == "tau_g" { print $2 }' "$mat/tau.txt" | mean)"
	echo "tau_l_N50$sfx $(awk '$1 == "tau_l" { print $2 }' "$mat/tau.txt" | mean)"
	# why tau falls short (sec. 4.2, Fig. 7): against N and against the size
	# of the light, on the default material; lights alone are cheap to make
	if [ "$m" = default ]; then
		for n in 20 100 200; do
			mb-tau "$mat/match_0_$n.mbs" "$mat/reps.mbs" 2>/dev/null >"$mat/tau_N$n.txt"
			echo "tau_g_N$n $(fig tau_g "$mat/tau_N$n.txt")"
			echo "tau_l_N$n $(fig tau_l "$mat/tau_N$n.txt")"
		done
		for r in 0.05 0.1 0.2 0.3 0.4 0.6; do
			d=$(awk -v r=$r 'BEGIN { printf "%.9g", r * 3.14159265358979 }')
			mb-synth -m "$m" -W "$size" -H "$size" -M $M -N 50 -d "$d" -e "$env" -w lights -o "$mat/r$r" 2>>warnings
			mb-svd "$mat/r$r/lights.mbs" >"$mat/r$r/svd.mbs" 2>>warnings
			mb-proj -r "$mat/r$r/svd.mbs" "$mat/reps.mbs" >"$mat/r$r/match.mbs"
			mb-tau "$mat/r$r/match.mbs" "$mat/reps.mbs" 2>/dev/null >"$mat/r$r/tau.txt"
			echo "tau_g_N50_r${r}pi $(fig tau_g "$mat/r$r/tau.txt")"
			echo "tau_l_N50_r${r}pi $(fig tau_l "$mat/r$r/tau.txt")"
		done
	fi
	mb-dim "$mat/reps.mbs" >"$mat/dim.txt"
	echo "k_auto$sfx $(fig k_auto "$mat/dim.txt")"

	# a rendering under a view and a light no key used (sec. 5.1, Fig. 8b/c)
	view=30,120
	light=disk:35,250,10
	mb-render -v $view -l $light -W 128 -o "$mat/truth.exr" -t "$mat/truth.mbs"
	s=0
	while [ $s -lt $sets ]; do
		mb-render -v $view -l $light -W 128 -o "$mat/rec_$s.exr" "$mat/reps.mbs" "$mat/rec_${s}_50/svbrdf.mbs"
		mb-eval -i "$mat/rec_$s.exr" "$mat/truth.exr" | awk '$1 == "render_rel_rmse" { print $2 }'
		s=$((s + 1))
	done >"$mat/render.txt"
	echo "render_rel_rmse_N50$sfx $(mean <"$mat/render.txt")"
done
