# Synthetic enlargement (paper sec. 3.4, 5.2): normal and tangent maps and
# BRDF error with and without enlargement, on the same data.
#
#   brushed   the pan of Fig. 1a: anisotropic metal whose tangent swirls;
#             enlarged by tangent rotations only (-t 360: 360 over 360 deg)
#   bumpy     wrinkled glossy paper: isotropic gloss over a height field
#             (tilts to ~40 deg); enlarged by tilts only (-n 48,16,40: 48
#             azimuths x 16 polar angles over 40 deg, plus the untilted normal)
#
# 128 x 128 texels, M = 12 representatives taken at random texels and
# stored in their local frame (mb-synth), N = 50 key lights at LIGHT_RES 32,
# reps at NDF_RES 100, truth at TRUTH_RES 100, k = 10 (convex weights).
# Printed for each material (prefix brushed_ / bumpy_): normal_err_deg_median,
# normal_err_deg_p95, tangent_err_deg_median, tangent_err_deg_p95 (over the
# texels whose truth is anisotropic: none for bumpy, printed nan),
# brdf_rel_l2_enlarged and brdf_rel_l2_not_enlarged (mean relative squared
# L2 error of BRDF vectors at 8,8 over 400 sampled texels), refs (the
# enlarged set after mb-cull) and seconds.
set -e
run() {
	mat=$1 enl=$2
	t0=$(date +%s)
	mb-synth -m "$mat" -W 128 -H 128 -M 12 -N 50 -l 32 -r 100 -T 100 -o "$mat"
	mb-svd "$mat/lights.mbs" >"$mat.svd"
	mb-proj "$mat.svd" "$mat/keys.mbs" >"$mat.ukeys"
	# not enlarged: the representatives as they are
	mb-proj -r "$mat.svd" "$mat/reps.mbs" >"$mat.m0"
	mb-knn -k 10 "$mat.m0" <"$mat.ukeys" | mb-lle -m convex "$mat.m0" |
		mb-maps -o "$mat.sv0" "$mat/reps.mbs" "$mat.m0"
	# enlarged: references, their matching vectors, culled
	mb-enlarge $enl "$mat/reps.mbs" >"$mat.refs"
	mb-proj -r "$mat.svd" "$mat/reps.mbs" "$mat.refs" | mb-cull >"$mat.m1"
	mb-knn -k 10 "$mat.m1" <"$mat.ukeys" | mb-lle -m convex "$mat.m1" |
		mb-maps -o "$mat.sv1" "$mat/reps.mbs" "$mat.m1"
	mb-eval -n 400 -b 8,8 "$mat/truth.mbs" "$mat.sv1/svbrdf.mbs" "$mat.sv0/svbrdf.mbs" \
		"$mat/reps.mbs" >"$mat.eval"
	t1=$(date +%s)
	awk -v m="$mat" -v s=$((t1 - t0)) -v n="$(mb-info "$mat.m1" | awk '$1 == "records" { print $2 }')" '
		$1 == "normal_err_deg_median_1" { print m "_normal_err_deg_median", $2 }
		$1 == "normal_err_deg_p95_1" { print m "_normal_err_deg_p95", $2 }
		$1 == "tangent_err_deg_median_1" { print m "_tangent_err_deg_median", $2 }
		$1 == "tangent_err_deg_p95_1" { print m "_tangent_err_deg_p95", $2 }
		$1 == "brdf_rel_l2_1" { e = $2 }
		$1 == "brdf_rel_l2_2" { ne = $2 }
		END {
			print m "_brdf_rel_l2_enlarged", e
			print m "_brdf_rel_l2_not_enlarged", ne
			print m "_refs", n
			print m "_seconds", s
		}' "$mat.eval"
}
run brushed "-t 360 -n 0"
run bumpy "-t 1 -n 48,16,40"
