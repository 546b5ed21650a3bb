# The enlarged pipeline at the paper's scale (sec. 5.2, wrinkled satin):
# 2000 x 2000 texels, N = 200 RGB keys (DIM = 600), 30 bases x 72 tangent
# x 400 normal variants = 864k references, and a small configuration
# (250 x 250 texels, 30 x 72 x 40 = 86.4k references) for the growth.
#
# Inputs generated here: random RGB lights at LIGHT_RES 32 (t-proj lights)
# and their SVD; 30 analytic GGX/Beckmann bases at NDF_RES 64 (t-proj reps);
# the references by mb-enlarge (-t 72 -n 21,19 = 72 x (1 + 399)); real
# matching vectors of them by mb-proj; synthetic spatial uniform keys, each
# 0.7/0.3 of two matching vectors chosen smoothly over the map plus 1% noise
# (t-proj ukeys; generation is not timed: its output is stored first).
#
# Figures (prefix paper_scale_ and small_), wall seconds, -j 2:
#   proj_s   mb-proj -r (matching vectors of all references)
#   knn_s    mb-knn -k 10 (kd-forest: the default at this size)
#   lle_s    mb-lle -m convex
#   maps_s   mb-maps (svbrdf.mbs with frames, normal/tangent maps)
#   total_s  the sum;  peak_rss_mb  the largest of the four
# The paper-scale run needs about 25 GB of scratch disk under tests/out.
set -e
now() { date +%s.%N; }
t-proj lights 32 200 1 >lights.mbs
mb-svd lights.mbs >svd.mbs 2>/dev/null
t-proj reps 64 30 1 >reps.mbs
stage() {   # stage NAME OUT CMD...: time and peak RSS of one command
	name=$1 out=$2; shift 2
	t0=$(now)
	maxrss "$@" >"$out" 2>rss.$name
	t1=$(now)
	echo "$name $(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }') $(awk '$1 == "maxrss" { print $2 }' rss.$name)"
}
run() {
	p=$1 W=$2 nrm=$3
	mb-enlarge -t 72 -n "$nrm" reps.mbs >refs.mbs
	{
	stage proj match.mbs mb-proj -r svd.mbs reps.mbs refs.mbs
	t-proj ukeys "$W" "$W" match.mbs 5 >ukeys.mbs
	stage knn nbrs.mbs sh -c 'mb-knn -k 10 match.mbs <ukeys.mbs'
	rm -f ukeys.mbs
	stage lle weights.mbs sh -c 'mb-lle -m convex match.mbs <nbrs.mbs'
	rm -f nbrs.mbs
	stage maps maps.out sh -c 'mb-maps -o sv reps.mbs match.mbs <weights.mbs'
	rm -rf weights.mbs sv match.mbs
	} >times.$p
	awk -v p="$p" '{ t[$1] = $2; tot += $2; if ($3 > rss) rss = $3 }
		END {
			printf "%s_proj_s %.1f\n%s_knn_s %.1f\n%s_lle_s %.1f\n%s_maps_s %.1f\n", p, t["proj"], p, t["knn"], p, t["lle"], p, t["maps"]
			printf "%s_total_s %.1f\n%s_peak_rss_mb %.0f\n", p, tot, p, rss / 1024
		}' times.$p
}
run small 250 13,3
run paper_scale 2000 21,19
