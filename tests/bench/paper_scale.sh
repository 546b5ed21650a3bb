# The enlarged pipeline at the paper's scale (sec. 5.2, wrinkled satin):
# 2000 x 2000 texels, N = 200 RGB keys (DIM = 600), 30 bases x 72 tangent
# x 400 normal variants = 864k references, and a small configuration
# (250 x 250 texels, 30 x 72 x 40 = 86.4k references) for the growth.
#
# Inputs generated here, untimed: random RGB lights at LIGHT_RES 32
# (t-proj lights) and their SVD; 30 analytic GGX/Beckmann bases at NDF_RES
# 64 (t-proj reps); the references by mb-enlarge (-t 72 -n 21,19 = 72 x
# (1 + 399)); synthetic spatial uniform keys, each 0.7/0.3 of two matching
# vectors chosen smoothly over the map plus 1% noise (t-proj ukeys, stored
# before the timed pipeline starts: 9.6 GB at the paper's scale).
#
# Timed, as a user runs it: mb-proj -r alone (2 threads), then
#   mb-knn -g -k 10 match.mbs <ukeys.mbs | mb-lle -g match.mbs |
#       mb-maps -o sv reps.mbs match.mbs
# (mb-lle's default weights; k = 10 as in the paper's Fig. 7, inside the
# flat range of its Fig. 10, since 64 neighbours of 864k references cost
# 40x the Gram matrices) with every stage under maxrss, which reports the
# stage's own rusage.  The three stages run at once on the 2 cores, so a
# stage's wall time is the pipeline's; what each costs is its CPU time.
#
# Figures, prefix paper_scale_ and small_:
#   proj_s          wall seconds of mb-proj -r (matching vectors of all
#                   references), the only process running
#   knn_s, lle_s, maps_s
#                   CPU seconds (user + sys) of that stage in the pipeline
#   pipeline_s      wall seconds of the knn | lle | maps pipeline
#   total_s         proj_s + pipeline_s: the wall time a user waits, key
#                   generation excluded
#   cpu_s           CPU seconds of all four stages
#   peak_rss_mb     the largest peak RSS of any one tool, MiB
#   pipeline_rss_mb the sum of the three pipeline stages' peaks (they are
#                   resident together: mb-knn holds the 2 GB of matching
#                   vectors, and makes the Gram matrices mb-lle -g
#                   weighs from (mb-knn -g), so mb-lle reads the
#                   table's header only; the sum bounds their joint
#                   peak from above), MiB
#   fit_s, fit_cpu_s, fit_rss_mb
#                   mb-fit of the result (wall and CPU seconds, peak RSS),
#                   alone, and fit_over_total its wall time over total_s
#   knn_recall      recall of mb-knn's search on a sample of SAMPLE
#                   consecutive texels from the middle of the map (mb-knn -k
#                   10 -o 0 with its default search, against mb-knn -x -o 0:
#                   outliers kept, so the search alone is measured; t-knn
#                   recall), untimed
#   knn_recall_dist the same counted by distance (t-knn recall_dist: a
#                   neighbour as near as the exact one of its rank counts)
# The baseline, FLANN's randomised kd-forest (mb-knn -F, 4 trees on all
# coordinates) on the same table and keys at equal recall by distance:
#   flann_checks, flann_recall_dist
#                   the checks (64, doubled until its recall by distance
#                   reaches ours, at most 65536) and the recall they give
#   knn_search_us, flann_search_us
#                   CPU microseconds per key of either search, its one-key
#                   run subtracted: ours on 10 x TSAMPLE keys (at most the
#                   second half of the map), FLANN's on
#                   TSAMPLE (ours on as few took less time than the noise
#                   of the subtraction: 10 to 46 us a key in two runs)
#   knn_build_s, flann_build_s
#                   CPU seconds of that one-key run (table read, build)
#   knn_speedup_vs_flann_equal_recall
#                   flann_search_us / knn_search_us
# (FLANN shuffles its trees from the system's random device: its figures
# move a little from run to run.)
#
# Measured on this 2-core machine on 2026-12-17, two runs: proj 11.7 s,
# knn 46.3-47.7, lle 23.8-25.5, maps 13.7-14.0 CPU s, pipeline 45.8-46.8,
# total 57.5-58.5 s, peak 2301 MiB, recall 0.9343; the code of 8848762
# (4 kB system calls on every stream) in the same session: total 83.1 s.
# 2026-12-22, `make ISA=avx2` (the kernels an AVX2-only host runs), load
# average 10 (so wall times say nothing): before the AVX2 kernel fixes knn
# 124.2, lle 67.1, maps 9.8 CPU s; after them, with 3k candidates and
# mb-knn -g | mb-lle -g, knn 100.8, lle 9.2, maps 7.6, proj 21.4 CPU s,
# recall 0.9635 (by distance 0.9556), pipeline RSS summed 2441 MiB (4399
# before), FLANN at equal recall 1024 checks, 6.9x slower per key (20000
# keys each, too few for ours: see knn_search_us).  Then near quiet (only
# fuzzers at the lowest priority beside it): total 102.5 s (proj 15.5,
# pipeline 87.0), knn 93.7, lle 8.7, maps 8.6 CPU s; FLANN's 1024 checks
# fell just short of our recall by distance (0.9556), 2048 gave 0.9708 at
# 594 us a key against our 15.7 (37.8x; at 1024 checks about half that).
#
# The paper-scale run needs about 15 GB of scratch disk under tests/out
# (ukeys 9.6 GB, match.mbs 2.1 GB, svbrdf.mbs 2.3 GB).  Environment:
# PAPER_SCALE_RUNS (default "small paper_scale") picks the configurations,
# PAPER_SCALE_SAMPLE (default 2000) the recall sample.
set -e
runs=${PAPER_SCALE_RUNS:-small paper_scale}
SAMPLE=${PAPER_SCALE_SAMPLE:-2000}
TSAMPLE=${PAPER_SCALE_TSAMPLE:-20000}
now() { date +%s.%N; }
cpu() { awk '$1 == "cpu" { print $2 + $3 }' "$1"; }
rss() { awk '$1 == "maxrss" { print $2 }' "$1"; }
t-proj lights 32 200 1 >lights.mbs
mb-svd lights.mbs >svd.mbs 2>/dev/null
t-proj reps 64 30 1 >reps.mbs
# search_us KEYS N OPTS...: "US BUILD": CPU microseconds per key of mb-knn
# OPTS on the N keys of KEYS less its run on one key, and that one-key run's
# CPU seconds (the table's read, the build, KNN_MEAN_DIST)
search_us() {
	keys=$1 n=$2
	shift 2
	maxrss mb-knn -k 10 -o 0 "$@" match.mbs <one.mbs 2>rss.one >/dev/null || exit 1
	maxrss mb-knn -k 10 -o 0 "$@" match.mbs <"$keys" 2>rss.all >/dev/null || exit 1
	awk -v a="$(cpu rss.all)" -v b="$(cpu rss.one)" -v n="$n" \
		'BEGIN { printf "%.1f %.1f\n", (a - b) / n * 1e6, b }'
}
# flann P RECALL: FLANN's forest (-F) on the same table and keys, its
# checks doubled from 64 until its recall by distance reaches RECALL
# (ours): FLANN returns any of equally near vectors, so recall by index
# would count ties against it), then both searches' CPU time per key
flann() {
	c=64
	while :; do
		mb-knn -F -c $c -k 10 -o 0 match.mbs <sample.mbs 2>/dev/null >flann.mbs || exit 1
		fr=$(t-knn recall exact.mbs <flann.mbs | awk '$1 == "recall_dist" { print $2 }')
		awk -v a="$fr" -v b="$2" 'BEGIN { exit !(a >= b) }' && break
		[ $c -ge 65536 ] && break
		c=$((c * 2))
	done
	ours=$(search_us tsample10.mbs "$n10") &&
		theirs=$(search_us tsample.mbs "$TSAMPLE" -F -c $c) || exit 1
	rm -f flann.mbs rss.one rss.all
	printf '%s_knn_recall_dist %s\n%s_flann_checks %s\n%s_flann_recall_dist %s\n' "$1" "$2" "$1" $c "$1" "$fr"
	printf '%s_knn_search_us %s\n%s_flann_search_us %s\n' "$1" "${ours% *}" "$1" "${theirs% *}"
	printf '%s_knn_build_s %s\n%s_flann_build_s %s\n' "$1" "${ours#* }" "$1" "${theirs#* }"
	awk -v p="$1" -v a="${ours% *}" -v b="${theirs% *}" \
		'BEGIN { if (a > 0) printf "%s_knn_speedup_vs_flann_equal_recall %.1f\n", p, b / a }'
}
run() {
	p=$1 W=$2 nrm=$3 need_gb=$4
	free_gb=$(df -Pk . | awk 'NR == 2 { print int($4 / 1048576) }')
	if [ "$free_gb" -lt "$need_gb" ]; then
		echo "$p: needs about $need_gb GB of free disk here, $free_gb GB free" >&2
		exit 1
	fi
	mb-enlarge -t 72 -n "$nrm" reps.mbs >refs.mbs
	t0=$(now)
	maxrss mb-proj -r svd.mbs reps.mbs refs.mbs >match.mbs 2>rss.proj
	t1=$(now)
	t-proj ukeys "$W" "$W" match.mbs 5 >ukeys.mbs
	mid=$((W * W / 2))
	mb-cat -r "$mid:$((mid + SAMPLE))" ukeys.mbs >sample.mbs
	mb-cat -r "$mid:$((mid + TSAMPLE))" ukeys.mbs >tsample.mbs
	n10=$((10 * TSAMPLE))
	[ $n10 -le $((W * W - mid)) ] || n10=$((W * W - mid))
	mb-cat -r "$mid:$((mid + n10))" ukeys.mbs >tsample10.mbs
	mb-cat -r "$mid:$((mid + 1))" ukeys.mbs >one.mbs
	t2=$(now)
	rm -f st.knn st.lle st.maps
	# each stage's exit status kept in st.NAME (a pipeline's is its last's)
	{ s=0; maxrss mb-knn -g -k 10 match.mbs <ukeys.mbs 2>rss.knn || s=$?; echo $s >st.knn; } |
		{ s=0; maxrss mb-lle -g match.mbs 2>rss.lle || s=$?; echo $s >st.lle; } |
		{ s=0; maxrss mb-maps -o sv reps.mbs match.mbs 2>rss.maps || s=$?; echo $s >st.maps; }
	t3=$(now)
	for s in knn lle maps; do
		[ "$(cat st.$s 2>/dev/null)" = 0 ] ||
			{ echo "$p: mb-$s failed: $(grep -v '^maxrss\|^cpu' rss.$s | tail -3)" >&2; exit 1; }
	done
	# the per-texel analytic fit of the result (mb-fit(1)), the only process
	t4=$(now)
	maxrss mb-fit sv/reps.mbs sv/svbrdf.mbs 2>rss.fit >/dev/null ||
		{ echo "$p: mb-fit failed: $(grep -v '^maxrss\|^cpu' rss.fit | tail -3)" >&2; exit 1; }
	t5=$(now)
	rm -rf ukeys.mbs sv
	mb-knn -k 10 -o 0 match.mbs <sample.mbs >approx.mbs 2>/dev/null
	mb-knn -x -k 10 -o 0 match.mbs <sample.mbs >exact.mbs 2>/dev/null
	t-knn recall exact.mbs <approx.mbs >recall.txt
	recall=$(awk '$1 == "recall" { print $2 }' recall.txt)
	rdist=$(awk '$1 == "recall_dist" { print $2 }' recall.txt)
	flann "$p" "$rdist"
	rm -f match.mbs refs.mbs sample.mbs tsample.mbs tsample10.mbs one.mbs approx.mbs exact.mbs \
		recall.txt
	awk -v p="$p" -v t0="$t0" -v t1="$t1" -v t2="$t2" -v t3="$t3" -v recall="$recall" \
		-v knn="$(cpu rss.knn)" -v lle="$(cpu rss.lle)" -v maps="$(cpu rss.maps)" \
		-v projcpu="$(cpu rss.proj)" -v rproj="$(rss rss.proj)" -v rknn="$(rss rss.knn)" \
		-v rlle="$(rss rss.lle)" -v rmaps="$(rss rss.maps)" -v t4="$t4" -v t5="$t5" \
		-v fitcpu="$(cpu rss.fit)" -v rfit="$(rss rss.fit)" 'BEGIN {
		proj = t1 - t0; pipe = t3 - t2; sum = rknn + rlle + rmaps
		r = rproj; if (rknn > r) r = rknn; if (rlle > r) r = rlle; if (rmaps > r) r = rmaps
		printf "%s_proj_s %.1f\n%s_knn_s %.1f\n%s_lle_s %.1f\n%s_maps_s %.1f\n", p, proj, p, knn, p, lle, p, maps
		printf "%s_pipeline_s %.1f\n%s_total_s %.1f\n%s_cpu_s %.1f\n", p, pipe, p, proj + pipe, p, projcpu + knn + lle + maps
		printf "%s_peak_rss_mb %.0f\n%s_pipeline_rss_mb %.0f\n", p, r / 1024, p, sum / 1024
		printf "%s_knn_recall %s\n", p, recall
		printf "%s_fit_s %.1f\n%s_fit_cpu_s %.1f\n%s_fit_rss_mb %.0f\n", p, t5 - t4, p, fitcpu, p, rfit / 1024
		printf "%s_fit_over_total %.3f\n", p, (t5 - t4) / (proj + pipe)
	}'
}
for c in $runs; do
	case $c in
	small) run small 250 13,3 1 ;;
	paper_scale) run paper_scale 2000 21,19 16 ;;
	*) echo "PAPER_SCALE_RUNS: unknown configuration '$c'" >&2; exit 1 ;;
	esac
done
