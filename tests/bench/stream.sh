# Stream throughput: mb-cat (parse the header, read and write every record)
# against cat(1) moving the same bytes through the same pipe, side by side.
records=1024   # x 1 MiB
gen() {
	printf '#?MBS 1\nCOUNT=%d\nFIELD=v f32[262144]\n\n' $records
	head -c $((records * 1048576)) /dev/zero
}
now() { date +%s.%N; }
t0=$(now); gen | cat | cat >/dev/null; t1=$(now)
gen | mb-cat >/dev/null; t2=$(now)
awk -v a="$t0" -v b="$t1" -v c="$t2" -v mb="$records" 'BEGIN {
	printf "stream_cat_mb_per_s %.0f\n", mb / (b - a)
	printf "stream_mbcat_mb_per_s %.0f\n", mb / (c - b)
	printf "stream_mbcat_over_cat %.2f\n", (c - b) / (b - a)
}'
