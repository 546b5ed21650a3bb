# mb-hdr's response recovery and merge (issue 19) against the true response
# and against OpenCV's Robertson (Debian python3-opencv, in GNUmakefile's
# DEBS_VALIDATE; an independent reference only), on brackets mb makes
# itself: mb-synth photos of a 16 x 16 texel sample under the Royal
# Esplanade map and its lamp, 640 x 427, 8 bits, no noise (quantisation
# only), through a camera of gamma 1.8, 2.2, 2.6 in R, G, B (-g).
#   ph/  the calibration bracket: 8 exposures 1.5 stops apart.  mb-hdr -c
#        recovers a curve per channel at its default -L 20; OpenCV's
#        CalibrateRobertson (its defaults) the same brackets.
#   ho/  a held-out bracket of the same camera the curves never see: another
#        view (-v 30), lamp (-s 2) and exposure times (11, 1 stop apart),
#        with its true irradiance (-X).  The spread and merge figures are
#        taken on it.
# Figures (C = r, g, b; computed by tests/validate/hdr.py):
#   hdr_curve_rel_err_C        mb's curve against the true one: max over
#                              codes 20..235 of |X / X_true - 1|, both taken
#                              relative to code 128 (brackets fix a curve
#                              only up to a factor; mb pins its curves there)
#   hdr_curve_rel_err_C_opencv the same for OpenCV's curve
#   hdr_spread_C, _opencv, _true  on ho/: mean over pixels of the standard
#                              deviation of ln(X(z_j) / t_j) over the
#                              exposures with codes 20..235, through mb's,
#                              OpenCV's and the true curve
#   hdr_spread_ratio_vs_opencv the largest over channels of mb's spread over
#                              OpenCV's; _true_vs_opencv the same for the
#                              true curve (what an exact curve scores)
#   hdr_spread_ratio_insample_vs_opencv, _insample_true_vs_opencv  the same
#                              on ph/, the brackets the curves were fitted
#                              to.  Not a test of a curve: three quarters of
#                              ph/'s pixels are one flat background, one
#                              irradiance at one code per exposure, and
#                              Robertson's curve, which minimises this very
#                              spread on its own data, bends its levels to
#                              those codes (its curve is 7-14% off); the
#                              true curve scores 4.8 here
#   hdr_merge_rms_C, _opencv   the merge of ho/ against its true irradiance:
#                              RMS of ln(E / E_true) less its median, mb-hdr
#                              -r mb.txt, and OpenCV's MergeRobertson through
#                              its own curve; _true mb-hdr through the true
#                              curve, _opencv_true MergeRobertson through it
#   hdr_merge_rms_ratio_vs_opencv  the largest over channels of mb's over
#                              OpenCV's
#   hdr_spread_C_shared, hdr_curve_rel_err_max_shared  one curve (-a)
#   hdr_curve_rel_err_max_LX   the largest over channels at -L X
set -eu
py=/usr/bin/python3
[ -x $py ] || py=python3
gammas=1.8,2.2,2.6
mb-synth -W 16 -H 16 -M 4 -r 32 -T 32 -w truth -o m >/dev/null
# photos DIR STOPS BRACKETS OPTIONS: a bracket and its list file DIR/list
photos() {
	d=$1 k=$2 nb=$3
	shift 3
	mb-synth photos -V -t m/truth.mbs -N 1 -W 640 -H 427 -A 2 -l 16 -B $nb -k $k -g $gammas \
		-e "$TOP/tests/data/royal_esplanade_1k.hdr" -o $d "$@" 2>$d.log
	t0=$(sed -n 's/.* brackets from \([^ ]*\) s,.*/\1/p' $d.log)
	e=0
	for f in $(cat $d/photos.txt); do
		echo "$f $(awk -v t="$t0" -v e=$e -v k=$k 'BEGIN { printf "%.17g", t * 2 ^ (k * e) }')"
		e=$((e + 1))
	done >$d/list
}
photos ph 1.5 8
photos ho 1 11 -X -v 30 -s 2
cd ph
mb-hdr -c mb.txt -E list
mb-hdr -a -c shared.txt -E list
for L in 2 100 500; do mb-hdr -L $L -c L$L.txt -E list; done
cd ../ho
mb-hdr -r ../ph/mb.txt -E list -o merge-mb.tif
mb-hdr -r response.txt -E list -o merge-true.tif
cd ..
$py "$TOP/tests/validate/hdr.py" $gammas ph/list ho/list ho/photo-000.exr \
	mb=ph/mb.txt true=ph/response.txt shared=ph/shared.txt \
	L2=ph/L2.txt L20=ph/mb.txt L100=ph/L100.txt L500=ph/L500.txt \
	merge:mb=ho/merge-mb.tif merge:true=ho/merge-true.tif >figs
fig() { awk -v n="$1" '$1 == n { print $2 }' figs; }
# per_channel FIGURE WHO...: FIGURE_C_WHO of each WHO and channel, printed as
# FIGURE_C for mb's own
per_channel() {
	f=$1
	shift
	for w; do
		for c in r g b; do
			case $w in mb) n=${f}_$c ;; *) n=${f}_${c}_$w ;; esac
			echo "$n $(fig ${f}_${c}_$w)"
		done
	done
}
per_channel hdr_curve_rel_err mb opencv
per_channel hdr_spread mb opencv true shared
# ratio FIGURE NAME: the largest over channels of FIGURE_C_NAME over FIGURE_C_opencv
ratio() {
	awk -v f="$1" -v w="$2" '{ v[$1] = $2 } END {
		for (i = 1; i <= 3; i++) {
			c = substr("rgb", i, 1)
			r = v[f "_" c "_" w] / v[f "_" c "_opencv"]
			if (i == 1 || r > m)
				m = r
		}
		printf "%.4f\n", m }' figs
}
echo "hdr_spread_ratio_vs_opencv $(ratio hdr_spread mb)"
echo "hdr_spread_ratio_true_vs_opencv $(ratio hdr_spread true)"
echo "hdr_spread_ratio_insample_vs_opencv $(ratio hdr_spread_insample mb)"
echo "hdr_spread_ratio_insample_true_vs_opencv $(ratio hdr_spread_insample true)"
per_channel hdr_merge_rms mb opencv true opencv_true
echo "hdr_merge_rms_ratio_vs_opencv $(ratio hdr_merge_rms mb)"
for w in shared L2 L20 L100 L500; do
	echo "hdr_curve_rel_err_max_$w $(awk -v w=$w '$1 ~ "^hdr_curve_rel_err_._" w "$" && $2 > m { m = $2 } END { print m }' figs)"
done
