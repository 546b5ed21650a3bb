#!/bin/sh
# tests/fuzz.sh - behind `make fuzz`: each fuzz target named (tests/fuzz/NAME.c)
# for FUZZ_TIME seconds, one after the other, with FUZZER=libfuzzer (the
# default) or afl, then its figures as "name value" lines:
#   NAME.execs     inputs run
#   NAME.corpus    inputs kept (libFuzzer's corpus; AFL++'s paths)
#   NAME.coverage  coverage reached (libFuzzer's cov: points; AFL++'s edges)
#   NAME.crashes   crashes and sanitizer reports (libFuzzer also counts
#                  ooms: an allocation over -rss_limit_mb, 2048)
#   NAME.hangs     inputs that ran longer than 10 s
#   NAME.peak_rss_mb  libFuzzer's peak resident memory (a reader that
#                  leaks on bad input makes it grow with the run)
# libFuzzer also reports leaks (as crashes).
# Each target starts from the seeds tests/fuzz/corpus/NAME/ and the corpus
# of its earlier runs, obj/fuzz/work/FUZZER/NAME/corpus/.  Every reproducer
# is copied to tests/fuzz/crashes/NAME/, which tests/fuzz-replay.test
# replays: commit it with the fix.  The exit status is 1 when any target
# crashed or hung.
TOP=$(cd "$(dirname "$0")/.." && pwd)
cd "$TOP" || exit 2
fuzzer=${FUZZER:-libfuzzer}
secs=${FUZZ_TIME:-60}
bad=0
for t in "$@"; do
	work=obj/fuzz/work/$fuzzer/$t
	mkdir -p "$work/corpus" "$work/artifacts"
	case $fuzzer in
	libfuzzer)
		# leaks checked in every target: the image readers release
		# libtiff's and OpenEXR's state before they die (lib/image)
		obj/fuzz/libfuzzer/$t -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 \
			-detect_leaks=1 -print_final_stats=1 -artifact_prefix="$work/artifacts/" \
			"$work/corpus" "tests/fuzz/corpus/$t" >"$work/log" 2>&1
		execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/log" | tail -1)
		cov=$(sed -n 's/.* cov: \([0-9]*\) .*/\1/p' "$work/log" | tail -1)
		corpus=$(ls "$work/corpus" "tests/fuzz/corpus/$t" | grep -vc ':$\|^$')
		rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$work/log" | tail -1)
		crashes=$(ls "$work/artifacts" | grep -c '^crash-\|^leak-\|^oom-')
		hangs=$(ls "$work/artifacts" | grep -c '^timeout-\|^slow-unit-')
		;;
	afl)
		rss=
		rm -rf "$work/out"
		AFL_NO_UI=1 AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 \
		AFL_NO_AFFINITY=1 AFL_SKIP_CRASHES=1 \
			afl-fuzz -V "$secs" -t 10000 -m none -i "tests/fuzz/corpus/$t" -o "$work/out" \
			-- obj/fuzz/afl/$t >"$work/log" 2>&1
		st=$work/out/default/fuzzer_stats
		stat() { sed -n "s/^$1 *: *//p" "$st" 2>/dev/null; }
		execs=$(stat execs_done)
		corpus=$(stat corpus_count)
		cov=$(stat edges_found)
		crashes=$(stat saved_crashes)
		hangs=$(stat saved_hangs)
		for f in "$work"/out/default/crashes/id* "$work"/out/default/hangs/id*; do
			[ -f "$f" ] && cp "$f" "$work/artifacts/afl-$(basename "$(dirname "$f")")-$(cksum <"$f" | cut -d' ' -f1)"
		done
		;;
	*)	echo "fuzz.sh: FUZZER=$fuzzer: libfuzzer or afl" >&2; exit 2 ;;
	esac
	if [ -z "$execs" ]; then
		echo "fuzz.sh: $t did not run; see $work/log:" >&2
		tail -5 "$work/log" >&2
		bad=1
		continue
	fi
	if [ -n "$(ls "$work/artifacts")" ]; then
		mkdir -p "tests/fuzz/crashes/$t"
		cp "$work"/artifacts/* "tests/fuzz/crashes/$t/"
	fi
	[ "${crashes:-0}" = 0 ] && [ "${hangs:-0}" = 0 ] || bad=1
	printf '%s.execs %s\n%s.corpus %s\n%s.coverage %s\n%s.crashes %s\n%s.hangs %s\n' \
		"$t" "$execs" "$t" "${corpus:-0}" "$t" "${cov:-0}" "$t" "${crashes:-0}" "$t" "${hangs:-0}"
	[ -z "$rss" ] || printf '%s.peak_rss_mb %s\n' "$t" "$rss"
done
exit $bad
