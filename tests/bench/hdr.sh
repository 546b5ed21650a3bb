# HDR merging speed: mb-hdr against pfstools' pfshdrcalibrate merging the
# same five 8-bit brackets (1600x1200 RGB, a linear camera) with the same
# response (linear, given to pfshdrcalibrate as a response file so that it
# does not self-calibrate), side by side; agreement of the two results
# (after their unit scale, which pfstools sets differently) as hdr_pfs_rel_diff.
t-condenser brackets big 5 8 1 1600 >list || exit 1
now() { date +%s.%N; }
t0=$(now)
for k in 1 2 3; do mb-hdr -o ours.exr big-0.tif big-1.tif big-2.tif big-3.tif big-4.tif || exit 1; done
t1=$(now)
awk -v t0="$t0" -v t1="$t1" 'BEGIN { printf "hdr_mpix_per_s %.1f\n", 5 * 1600 * 1200 / 1e6 / ((t1 - t0) / 3) }'
if ! command -v pfshdrcalibrate >/dev/null 2>&1; then
	echo "hdr_speedup_vs_pfs skipped (pfstools not installed)" >&2
	exit 0
fi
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
t2=$(now)
for k in 1 2 3; do
	pfsinhdrgen big.hdrgen | pfshdrcalibrate -f linear.m 2>/dev/null | pfsout pfs.exr || exit 1
done
t3=$(now)
awk -v a="$t0" -v b="$t1" -v c="$t2" -v d="$t3" 'BEGIN {
	printf "hdr_pfs_mpix_per_s %.1f\n", 5 * 1600 * 1200 / 1e6 / ((d - c) / 3)
	printf "hdr_speedup_vs_pfs %.2f\n", (d - c) / (b - a) }'
# compared where the brackets expose well (E t of 0.1 to 1 at some exposure)
export T_CONDENSER_RANGE=0.4,250
t-condenser img-err-scaled ours.exr pfs.exr | awk '$1 == "img_rel_err" { print "hdr_pfs_rel_diff", $2 }'
t-condenser img-err big-true.exr ours.exr | awk '$1 == "img_rel_err" { print "hdr_rel_err_ours_brackets", $2 }'
t-condenser img-err-scaled big-true.exr pfs.exr | awk '$1 == "img_rel_err" { print "hdr_rel_err_pfs_brackets", $2 }'
