# make report against make all on the demo material (tests/demo/: 96 x 96
# texels, 200 probe points, 50 key photos), both timed in this run on the
# same captures, made first and untimed (tests/demo/capture.sh):
#   all_s                   make all: probe frames to SVBRDF
#   report_s                make report after it: figures, pictures, the
#                           held-out reconstruction, the page
#   report_over_all_time    report_s / all_s (the aim: at most 1)
#   eval_texels_per_s       mb-eval's figures (EVAL_SAMPLES texels, the
#                           full BRDF vector, the oracle), beside
#   lle_texels_per_s        mb-lle's weights over every texel
# Wall time: a material is a make run, and make -j2 is what a user runs.
sh "$TOP/tests/demo/capture.sh" "$PWD" >capture.log 2>&1 || { tail -5 capture.log >&2; exit 1; }
cp "$TOP/tests/demo/Makefile" Makefile
now() { date +%s.%N; }
m() { make -s --no-print-directory -j2 MB_MK="$TOP/lib/mb.mk" MB_TOOLS="$TOP/bin" MB_DATA="$TOP/tests/data" "$@"; }
t0=$(now); m all >all.log 2>&1 || { tail -5 all.log >&2; exit 1; }
t1=$(now); m report >report.log 2>&1 || { tail -5 report.log >&2; exit 1; }
t2=$(now)
texels=$(mb-info -k COUNT weights.mbs)
samples=$(awk '$1 == "brdf_samples" { print $2 }' eval.txt)
t3=$(now); mb-eval -n "$samples" captures/truth.mbs svbrdf/svbrdf.mbs svbrdf/reps.mbs >/dev/null || exit 1
t4=$(now); mb-lle -m soft -s "$(mb-info -k LLE_SUM_WEIGHT weights.mbs)" match.mbs <nbrs.mbs >/dev/null || exit 1
t5=$(now)
awk -v t0="$t0" -v t1="$t1" -v t2="$t2" -v t3="$t3" -v t4="$t4" -v t5="$t5" -v n="$texels" -v s="$samples" 'BEGIN {
	printf "all_s %.1f\n", t1 - t0
	printf "report_s %.1f\n", t2 - t1
	printf "report_over_all_time %.2f\n", (t2 - t1) / (t1 - t0)
	printf "eval_texels_per_s %.1f\n", s / (t4 - t3)
	printf "lle_texels_per_s %.0f\n", n / (t5 - t4)
}'
