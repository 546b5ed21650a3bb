# HDR merging and calibration speed: mb-hdr against pfstools
# (pfsinhdrgen | pfshdrcalibrate | pfsout) on the same five 8-bit brackets
# (1600 x 1200 RGB, a linear camera, 2 stops apart), both writing an EXR,
# whole processes, in ROUNDS rounds that alternate the four commands so that
# a change of the machine's load falls on both; each figure is the median
# over the rounds.
#   fixed curve: mb-hdr -o (linear response) beside pfshdrcalibrate -f with
#     the linear response as a file, so that it does not self-calibrate
#   calibration: mb-hdr -c resp.txt -o (recovers a curve per channel, saves
#     it and merges through it, one reading of the brackets) beside
#     pfshdrcalibrate self-calibrating (Robertson, its default) and merging
# Figures:
#   hdr_s, hdr_pfs_s, hdr_speedup_vs_pfs                        fixed curve, wall
#   hdr_calibrate_s, hdr_calibrate_pfs_s, hdr_calibrate_speedup_vs_pfs  the same
#   hdr_mpix_per_s, hdr_pfs_mpix_per_s   bracket pixels (5 x 1.92 M) a second
#   hdr_cpu_s, hdr_pfs_cpu_s, hdr_calibrate_cpu_s, hdr_calibrate_pfs_cpu_s
#                             processor time (user + system, all threads and
#                             stages), median
#   hdr_peak_rss_mb, hdr_calibrate_peak_rss_mb   mb-hdr's peak resident set
#   hdr_pfs_peak_rss_mb, hdr_calibrate_pfs_peak_rss_mb  the largest stage of
#                             pfstools' pipeline (each stage holds its own)
#   hdr_threads               mb-hdr's -j (its default, 2)
#   hdr_pfs_rel_diff, hdr_rel_err_ours_brackets, hdr_rel_err_pfs_brackets
#                             agreement of the two merges, and each against
#                             the true radiance
ROUNDS=${MB_BENCH_HDR_ROUNDS:-5}
t-condenser brackets big 5 8 1 1600 >list || exit 1
if ! command -v pfshdrcalibrate >/dev/null 2>&1; then
	echo "hdr_speedup_vs_pfs skipped (pfstools not installed)" >&2
	exit 0
fi
B="big-0.tif big-1.tif big-2.tif big-3.tif big-4.tif"
awk '{ printf "%s %.17g 1 100 0\n", $1, 1 / $2 }' list >big.hdrgen
# the linear response in pfstools' matlab text format, with its hat weights
{
	for c in IR IG IB; do
		printf '# name: %s\n# type: matrix\n# rows: 256\n# columns: 3\n' $c
		awk 'BEGIN { for (z = 0; z < 256; z++) printf " %e %d %e\n", z ? log(z) / log(10) : -6, z, z }'
		printf '\n\n'
	done
	printf '# name: W\n# type: matrix\n# rows: 256\n# columns: 2\n'
	awk 'BEGIN { for (z = 0; z < 256; z++) { w = z < 128 ? z / 127.5 : (255 - z) / 127.5; printf " %e %d\n", w, z } }'
} >linear.m
now() { date +%s.%N; }
# run NAME COMMAND...: one timed run under maxrss, "NAME wall cpu rss_kib" to times
run() {
	name=$1
	shift
	a=$(now)
	maxrss "$@" 2>rss.$name || { cat rss.$name >&2; exit 1; }
	b=$(now)
	awk -v n=$name -v a="$a" -v b="$b" '$1 == "maxrss" { r = $2 } $1 == "cpu" { c = $2 + $3 }
		END { printf "%s %.4f %.4f %d\n", n, b - a, c, r }' rss.$name >>times
}
: >times
k=0
while [ $k -lt "$ROUNDS" ]; do
	run mb mb-hdr -o ours.exr $B
	run pfs sh -c 'pfsinhdrgen big.hdrgen | pfshdrcalibrate -f linear.m 2>/dev/null | pfsout pfs.exr'
	run mbc mb-hdr -c resp.txt -o oursc.exr $B
	run pfsc sh -c 'pfsinhdrgen big.hdrgen | pfshdrcalibrate 2>/dev/null | pfsout pfsc.exr'
	k=$((k + 1))
done
# med NAME COLUMN: the median of a column (2 wall, 3 cpu, 4 rss) over the rounds
med() {
	awk -v n=$1 -v c=$2 '$1 == n { print $c }' times | sort -g |
		awk '{ v[NR] = $1 } END { print NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}
awk -v mb="$(med mb 2)" -v pfs="$(med pfs 2)" -v mbc="$(med mbc 2)" -v pfsc="$(med pfsc 2)" \
	-v cmb="$(med mb 3)" -v cpfs="$(med pfs 3)" -v cmbc="$(med mbc 3)" -v cpfsc="$(med pfsc 3)" \
	-v rmb="$(med mb 4)" -v rpfs="$(med pfs 4)" -v rmbc="$(med mbc 4)" -v rpfsc="$(med pfsc 4)" 'BEGIN {
	mpix = 5 * 1600 * 1200 / 1e6
	printf "hdr_s %.3f\nhdr_pfs_s %.3f\nhdr_speedup_vs_pfs %.2f\n", mb, pfs, pfs / mb
	printf "hdr_calibrate_s %.3f\nhdr_calibrate_pfs_s %.3f\nhdr_calibrate_speedup_vs_pfs %.2f\n", mbc, pfsc, pfsc / mbc
	printf "hdr_mpix_per_s %.1f\nhdr_pfs_mpix_per_s %.1f\n", mpix / mb, mpix / pfs
	printf "hdr_cpu_s %.3f\nhdr_pfs_cpu_s %.3f\n", cmb, cpfs
	printf "hdr_calibrate_cpu_s %.3f\nhdr_calibrate_pfs_cpu_s %.3f\n", cmbc, cpfsc
	printf "hdr_peak_rss_mb %.1f\nhdr_calibrate_peak_rss_mb %.1f\n", rmb / 1024, rmbc / 1024
	printf "hdr_pfs_peak_rss_mb %.1f\nhdr_calibrate_pfs_peak_rss_mb %.1f\n", rpfs / 1024, rpfsc / 1024
	print "hdr_threads 2" }'
# compared where the brackets expose well (E t of 0.1 to 1 at some exposure)
export T_CONDENSER_RANGE=0.4,250
t-condenser img-err-scaled ours.exr pfs.exr | awk '$1 == "img_rel_err" { print "hdr_pfs_rel_diff", $2 }'
t-condenser img-err big-true.exr ours.exr | awk '$1 == "img_rel_err" { print "hdr_rel_err_ours_brackets", $2 }'
t-condenser img-err-scaled big-true.exr pfs.exr | awk '$1 == "img_rel_err" { print "hdr_rel_err_pfs_brackets", $2 }'
