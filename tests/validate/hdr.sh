# mb-hdr's response recovery (issue 19) against the true response and
# against OpenCV's Robertson (Debian python3-opencv, in GNUmakefile's
# DEBS_VALIDATE; an independent reference only), on brackets mb makes
# itself: mb-synth photos of a 16 x 16 texel sample under the Royal
# Esplanade map and its lamp, one photo of 640 x 427, 8 exposures 1.5 stops
# apart, 8 bits, no noise (quantisation only), through a camera of gamma
# 1.8, 2.2, 2.6 in R, G, B (-g).  mb-hdr -c recovers a curve per channel at
# its default -L 20; OpenCV's CalibrateRobertson (its defaults) the same
# brackets (tests/validate/hdr.py).
#
# Figures (C = r, g, b):
#   hdr_curve_rel_err_C        mb's curve against the true one: max over
#                              codes 20..235 of |X / X_true - 1|, both taken
#                              relative to code 128 (brackets fix a curve
#                              only up to a factor; mb pins its curves there)
#   hdr_curve_rel_err_C_opencv the same for OpenCV's curve
#   hdr_spread_C, _opencv, _true  mean over pixels of the standard deviation
#                              of ln(X(z_j) / t_j) over the exposures with
#                              codes 20..235, through mb's, OpenCV's and the
#                              true curve
#   hdr_spread_ratio_vs_opencv the largest over channels of mb's spread over
#                              OpenCV's; _true_vs_opencv the same for the
#                              true curve (what an exact curve scores)
#   hdr_spread_C_shared, hdr_curve_rel_err_max_shared  one curve (-a)
#   hdr_curve_rel_err_max_LX   the largest over channels at -L X
set -eu
py=/usr/bin/python3
[ -x $py ] || py=python3
gammas=1.8,2.2,2.6
stops=1.5
mb-synth -W 16 -H 16 -M 4 -r 32 -T 32 -w truth -o m >/dev/null
mb-synth photos -V -t m/truth.mbs -N 1 -W 640 -H 427 -A 2 -l 16 -B 8 -k $stops -g $gammas \
	-e "$TOP/tests/data/royal_esplanade_1k.hdr" -o ph 2>synth.log
t0=$(sed -n 's/.* brackets from \([^ ]*\) s,.*/\1/p' synth.log)
cd ph
e=0
for f in $(cat photos.txt); do
	echo "$f $(awk -v t="$t0" -v e=$e -v k=$stops 'BEGIN { printf "%.17g", t * 2 ^ (k * e) }')"
	e=$((e + 1))
done >list
mb-hdr -c mb.txt -E list
mb-hdr -a -c shared.txt -E list
for L in 2 100 500; do mb-hdr -L $L -c L$L.txt -E list; done
$py "$TOP/tests/validate/hdr.py" $gammas list mb=mb.txt true=response.txt shared=shared.txt \
	L2=L2.txt L20=mb.txt L100=L100.txt L500=L500.txt >figs
fig() { awk -v n="$1" '$1 == n { print $2 }' figs; }
for c in r g b; do
	echo "hdr_curve_rel_err_$c $(fig hdr_curve_rel_err_${c}_mb)"
done
for c in r g b; do
	echo "hdr_curve_rel_err_${c}_opencv $(fig hdr_curve_rel_err_${c}_opencv)"
done
for w in mb opencv true shared; do
	for c in r g b; do
		case $w in mb) n=hdr_spread_$c ;; *) n=hdr_spread_${c}_$w ;; esac
		echo "$n $(fig hdr_spread_${c}_$w)"
	done
done
ratio() {
	awk -v a="$(fig hdr_spread_r_$1)" -v b="$(fig hdr_spread_g_$1)" -v c="$(fig hdr_spread_b_$1)" \
		-v x="$(fig hdr_spread_r_opencv)" -v y="$(fig hdr_spread_g_opencv)" -v z="$(fig hdr_spread_b_opencv)" \
		'BEGIN { m = a / x; if (b / y > m) m = b / y; if (c / z > m) m = c / z; printf "%.4f\n", m }'
}
echo "hdr_spread_ratio_vs_opencv $(ratio mb)"
echo "hdr_spread_ratio_true_vs_opencv $(ratio true)"
for w in shared L2 L20 L100 L500; do
	echo "hdr_curve_rel_err_max_$w $(awk -v w=$w '$1 ~ "^hdr_curve_rel_err_._" w "$" && $2 > m { m = $2 } END { print m }' figs)"
done
