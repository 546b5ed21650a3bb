# Phase 2 from photographs (paper sec. 4.2): mb-synth photos renders a
# virtual session (the default material, 64 x 64 texels on a 0.2 m sample,
# a 1024 x 683 camera 2 m away at 45 degrees, a lamp of radius 0.5 m at N
# jittered positions in a plane 1.5 m away plus the Royal Esplanade map,
# 8-bit brackets of 3 exposures 2 stops apart); the whole path runs through
# mb-hdr, mb-pose, mb-probe and mb-keys, and the core reconstructs the
# material from the photo-derived keys and lights and from the BRDF-level
# ones, measured on the same texels by one mb-eval pass.
#
# Figures:
#   o_star_err_deg            recovered o* against the true one, corners
#                             clicked to 0.5 px (Gaussian, sigma per axis),
#                             mean of 10 draws; _pxS for sigma S px
#   light_rel_err             ||L_probe - L_true|| / ||L_true|| over all
#                             photos and the cells the ball sees
#   key_rel_err               rectified photo keys (mb-keys -m solve) against
#                             the BRDF-level keys at o* (what the core assumes)
#   key_rel_err_box           the same for the area mean (-m box)
#   key_rel_err_view          BRDF-level keys at each texel's own view
#                             against those at o*: the cost of a constant o*
#   key_rel_err_rectify       rectified photo keys against the keys at each
#                             texel's own view: the cost of the photos
#                             (_box for -m box)
#   brdf_rel_l2_direct        the core's error from the BRDF-level keys and
#                             lights (keys at the constant o*)
#   brdf_rel_l2_photo         ... from the photo path: keys by mb-keys -m
#                             solve, carried to o* by mb-proj -C (the
#                             texels' own views, from the calibration)
#   brdf_rel_l2_photo_over_direct
#   brdf_rel_l2_photo_paper   the paper's path: -m box, constant o*
#   brdf_rel_l2_photo_solve   -m solve, constant o*
#   brdf_rel_l2_photo_transport  -m box, mb-proj -C
#   brdf_rel_l2_view_only     true lights, keys at each texel's own view,
#                             constant o*: the cost of that assumption alone
#   brdf_rel_l2_view_transport  the same keys through mb-proj -C: what the
#                             view transport leaves of it
#   (each with _over_direct)
#
# MB_VALIDATE_PHOTO_N (default 40) and MB_VALIDATE_PHOTO_SIZE (64) scale it.
set -eu
N=${MB_VALIDATE_PHOTO_N:-40}
size=${MB_VALIDATE_PHOTO_SIZE:-64}
samples=${MB_VALIDATE_SAMPLES:-2048}
env=$TOP/tests/data/royal_esplanade_1k.hdr
M=300
K=10

# relerr A B FIELD: ||A - B|| / ||B|| over every element of FIELD
relerr() {
	mb-cat -t -f "$3" "$1" | awk 'p { print } /^$/ { p = 1 }' >relerr.a
	mb-cat -t -f "$3" "$2" | awk 'p { print } /^$/ { p = 1 }' >relerr.b
	[ "$(wc -l <relerr.a)" = "$(wc -l <relerr.b)" ] || { echo "relerr: $1 and $2 differ in length" >&2; exit 1; }
	paste -d' ' relerr.a relerr.b | awk '{ n = NF / 2; for (i = 1; i <= n; i++) {
		d = $i - $(i + n); s += d * d; t += $(i + n) * $(i + n) } }
		END { printf "%.6g\n", sqrt(s / t) }'
}
fig() { awk -v n="$1" '$1 == n { print $2 }' "$2"; }
# angle_deg "x,y,z" "x,y,z"
angle_deg() {
	awk -v a="$1" -v b="$2" 'BEGIN { split(a, p, ","); split(b, q, ",");
		x = p[2] * q[3] - p[3] * q[2]; y = p[3] * q[1] - p[1] * q[3]; z = p[1] * q[2] - p[2] * q[1];
		d = p[1] * q[1] + p[2] * q[2] + p[3] * q[3];
		printf "%.9g\n", atan2(sqrt(x * x + y * y + z * z), d) * 180 / 3.14159265358979 }'
}
# jitter CORNERS SIGMA SEED: the corners with Gaussian noise
jitter() {
	awk -v c="$1" -v s="$2" -v seed="$3" 'BEGIN { srand(seed); n = split(c, v, ",");
		for (i = 1; i <= n; i++) { u = rand(); w = rand(); if (u < 1e-12) u = 1e-12;
			v[i] += s * sqrt(-2 * log(u)) * cos(6.28318530717959 * w);
			printf "%s%.4f", (i > 1 ? "," : ""), v[i] } }'
}
# the core: svd, matching vectors, uniform keys, neighbours, weights, maps;
# core LIGHTS KEYS OUT [CAMERA]: with CAMERA each texel's key is carried
# from its own view to o* (mb-proj -C)
core() {
	lights=$1 keys=$2 out=$3
	mb-svd "$lights" >"$out.svd.mbs" 2>>warnings
	mb-proj -r "$out.svd.mbs" mat/reps.mbs >"$out.match.mbs"
	if [ $# -gt 3 ]; then
		mb-proj -C "$4" "$out.svd.mbs" mat/reps.mbs <"$keys" >"$out.ukeys.mbs"
	else
		mb-proj "$out.svd.mbs" <"$keys" >"$out.ukeys.mbs"
	fi
	mb-knn -k $K "$out.match.mbs" <"$out.ukeys.mbs" |
		mb-lle -m convex "$out.match.mbs" |
		mb-maps -o "$out" mat/reps.mbs "$out.match.mbs"
}

mb-synth -W "$size" -H "$size" -M $M -w truth,reps -o mat 2>>warnings
mb-synth photos -X -t mat/truth.mbs -N "$N" -e "$env" -o ph 2>>warnings

# brackets -> HDR through the camera's response curve (mb-hdr)
j=0
: >hdr.list
: >exr.list
while read -r brackets; do
	name=$(printf 'hdr-%03d.exr' $j)
	(cd ph && mb-hdr -r response.txt -o "../$name" $brackets) 2>>warnings
	echo "$name" >>hdr.list
	printf 'ph/photo-%03d.exr\n' $j >>exr.list
	j=$((j + 1))
done <ph/photos.txt

# pose from clicked corners; the true o* is VIEW of the true camera
true_view=$(sed -n 's/^VIEW=//p' ph/camera.txt)
corners=$(sed -n 's/^CORNERS=//p' ph/camera.txt)
ball=$(sed -n 's/^BALL=//p' ph/camera.txt)
intr="-f 100 -x 22.5 -i 1024,683 -s 0.2,0.2"
for s in 0 0.5 1 2 4; do
	seeds=1; [ "$s" = 0 ] || seeds="1 2 3 4 5 6 7 8 9 10"
	for seed in $seeds; do
		mb-pose $intr -c "$(jitter "$corners" $s $seed)" >pose.out
		angle_deg "$(fig o_star pose.out)" "$true_view"
	done | awk '{ s += $1; n++ } END { printf "%.6g\n", s / n }' >err.$s
	echo "o_star_err_deg_px$s $(cat err.$s)"
done
echo "o_star_err_deg $(cat err.0.5)"
mb-pose $intr -b "$ball" -c "$(jitter "$corners" 0.5 1)" -o camera.txt >/dev/null

# lights from the ball, keys from the rectified photos
mb-probe -C camera.txt -E hdr.list -o lights.mbs 2>>warnings
mb-keys -m solve -C camera.txt -W "$size" -H "$size" -L lights.mbs -E hdr.list -o keys.mbs
mb-keys -m box -C camera.txt -W "$size" -H "$size" -L lights.mbs -E hdr.list -o keys-box.mbs
echo "light_unseen_cells $(mb-info -k UNSEEN lights.mbs)"
echo "light_rel_err $(relerr lights.mbs ph/lights.mbs radiance)"
echo "key_rel_err $(relerr keys.mbs ph/keys.mbs key)"
echo "key_rel_err_box $(relerr keys-box.mbs ph/keys.mbs key)"
echo "key_rel_err_view $(relerr ph/keys-view.mbs ph/keys.mbs key)"
echo "key_rel_err_rectify $(relerr keys.mbs ph/keys-view.mbs key)"
echo "key_rel_err_rectify_box $(relerr keys-box.mbs ph/keys-view.mbs key)"
# the same from the HDR photos themselves: what the 8-bit brackets cost
mb-probe -C camera.txt -E exr.list -o lights-exr.mbs 2>>warnings
mb-keys -m solve -C camera.txt -W "$size" -H "$size" -E exr.list -o keys-exr.mbs
echo "light_rel_err_exr $(relerr lights-exr.mbs ph/lights.mbs radiance)"
echo "key_rel_err_exr $(relerr keys-exr.mbs ph/keys.mbs key)"

core ph/lights.mbs ph/keys.mbs direct
core lights.mbs keys.mbs photo camera.txt
core lights.mbs keys-box.mbs paper
core lights.mbs keys.mbs solve
core lights.mbs keys-box.mbs transport camera.txt
core ph/lights.mbs ph/keys-view.mbs view
core ph/lights.mbs ph/keys-view.mbs viewtr ph/camera.txt
mb-eval -n "$samples" mat/truth.mbs direct/svbrdf.mbs photo/svbrdf.mbs paper/svbrdf.mbs \
	solve/svbrdf.mbs transport/svbrdf.mbs view/svbrdf.mbs viewtr/svbrdf.mbs mat/reps.mbs >eval.txt
d=$(fig brdf_rel_l2_1 eval.txt)
echo "brdf_rel_l2_direct $d"
k=2
for name in photo photo_paper photo_solve photo_transport view_only view_transport; do
	e=$(fig brdf_rel_l2_$k eval.txt)
	echo "brdf_rel_l2_$name $e"
	echo "brdf_rel_l2_${name}_over_direct $(awk -v p="$e" -v d="$d" 'BEGIN { printf "%.4f\n", p / d }')"
	k=$((k + 1))
done
echo "view_spread_deg $(mb-info -k VIEW_SPREAD_DEG photo.ukeys.mbs)"
echo "view_fit_err $(mb-info -k VIEW_FIT_ERR photo.ukeys.mbs)"
