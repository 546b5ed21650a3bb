#!/bin/sh
# tests/run.sh - the test runner behind `make check`.
#
# Runs every tests/*.test (or those named as arguments) in its own empty
# directory under tests/out/, the built tree first on PATH, and prints one line
# a test and a closing "N passed, N failed, N skipped".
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
pass=0 failn=0 skipn=0 failed=
if [ $# -gt 0 ]; then list="$*"; else list=$(ls "$TOP"/tests/*.test); fi
for t in $list; do
	[ -f "$t" ] || t="$TOP/tests/$t.test"
	name=$(basename "$t" .test)
	dir="$out/$name"
	rm -rf "$dir" && mkdir -p "$dir"
	start=$(date +%s)
	(cd "$dir" && sh "$t") >"$dir/log" 2>&1
	rc=$?
	secs=$(( $(date +%s) - start ))
	case $rc in
	0)  pass=$((pass + 1)); echo "pass $name (${secs}s)" ;;
	77) skipn=$((skipn + 1)); echo "skip $name: $(grep SKIP "$dir/log" | head -1)" ;;
	*)  failn=$((failn + 1)); failed="$failed $name"
	    echo "FAIL $name (exit $rc)"; sed 's/^/    /' "$dir/log" | tail -15 ;;
	esac
done
echo "$pass passed, $failn failed, $skipn skipped"
[ "$failn" = 0 ]
