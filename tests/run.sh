#!/bin/sh
# tests/run.sh - the test runner behind `make check`.
#
# Runs every tests/*.test (or those named as arguments) in its own empty
# directory under tests/out/, the built tree first on PATH, and prints one line
# a test and a closing "N passed, N failed, N skipped".  A test's line and
# tests/out/NAME/time give its wall-clock and processor seconds (the
# processor's is what a test costs: the wall clock's depends on the load).
#
# `make check` runs each test as a target of its own (so that `make -j2 check`
# runs them side by side) through the two forms
#   run.sh --one NAME        run NAME, print its line, record its outcome in
#                            tests/out/NAME/status; exit 0 whatever it did
#   run.sh --summary NAME... the closing line over the recorded outcomes,
#                            exit 1 when any failed or none was recorded
#
# A test paced by the wall clock (the emulated camera runs at 135 Hz) says so
# with a line "# mb-test: paced"; every other test runs under nice 10, so
# that under `make -j2 check` a paced test gets the processor whenever it
# wakes while the others still run beside it (an exclusive lock instead
# made the paced tests' 30 s of mostly sleep a serial part of the run).
TOP=$(cd "$(dirname "$0")/.." && pwd)
export TOP
PATH="$TOP/bin:$TOP/tests/tools:$PATH"
export PATH
# OpenBLAS would otherwise start a thread per core in every tool.
OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
export OPENBLAS_NUM_THREADS
export LC_ALL=C

out="$TOP/tests/out"
mkdir -p "$out"

# one NAME: runs the test, prints its line (and a failure's log tail) in one
# write, so that lines of tests running side by side do not interleave
one() {
	t=$TOP/tests/$1.test
	dir="$out/$1"
	rm -rf "$dir" && mkdir -p "$dir"
	if [ ! -f "$t" ]; then
		echo fail >"$dir/status"
		echo "FAIL $1 (no such test: $t)"
		return
	fi
	nice=10
	grep -q '^# mb-test: paced' "$t" && nice=0
	start=$(date +%s)
	# the test's processor time (user + system of all it waited for), from
	# the shell's times: the second line is the children's
	(cd "$dir" && nice -n $nice sh "$t"; rc=$?; times >"$dir/times"; exit $rc) >"$dir/log" 2>&1
	rc=$?
	secs=$(( $(date +%s) - start ))
	cpu=$(awk 'NR == 2 { t = 0; for (i = 1; i <= 2; i++) { split($i, p, "m"); t += p[1] * 60 + p[2] }
		printf "%.0f", t }' "$dir/times" 2>/dev/null)
	echo "$secs ${cpu:-?}" >"$dir/time"
	case $rc in
	0)  echo pass >"$dir/status"; echo "pass $1 (${secs}s, cpu ${cpu:-?}s)" ;;
	77) echo skip >"$dir/status"; echo "skip $1: $(grep SKIP "$dir/log" | head -1)" ;;
	*)  echo fail >"$dir/status"
	    printf 'FAIL %s (exit %s)\n%s\n' "$1" "$rc" "$(sed 's/^/    /' "$dir/log" | tail -15)" ;;
	esac
}

summary() {
	pass=0 failn=0 skipn=0
	for name in "$@"; do
		case $(cat "$out/$name/status" 2>/dev/null) in
		pass) pass=$((pass + 1)) ;;
		skip) skipn=$((skipn + 1)) ;;
		*)    failn=$((failn + 1)) ;;
		esac
	done
	echo "$pass passed, $failn failed, $skipn skipped"
	[ "$failn" = 0 ] && [ $# -gt 0 ]
}

case ${1:-} in
--one) one "$2"; exit 0 ;;
--summary) shift; summary "$@"; exit ;;
esac

if [ $# -gt 0 ]; then list="$*"; else list=$(ls "$TOP"/tests/*.test); fi
names=
for t in $list; do
	name=$(basename "$t" .test)
	one "$name"
	names="$names $name"
done
summary $names
