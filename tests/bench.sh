#!/bin/sh
# tests/bench.sh - behind `make bench`: runs every tests/bench/*.sh,
# each printing speed figures (ours beside a baseline, same run) as "name value" lines, in a scratch
# directory under tests/out/bench/.
TOP=$(cd "$(dirname "$0")/.." && pwd)
export TOP
PATH="$TOP/bin:$TOP/tests/tools:$PATH"
export PATH LC_ALL=C
OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
export OPENBLAS_NUM_THREADS
kind=$(basename "$0" .sh)
status=0
for s in "$TOP"/tests/$kind/*.sh; do
	[ -f "$s" ] || continue
	dir="$TOP/tests/out/$kind/$(basename "$s" .sh)"
	rm -rf "$dir" && mkdir -p "$dir"
	(cd "$dir" && sh "$s") 2>"$dir/stderr" || {
		echo "$kind: $(basename "$s") failed:" >&2
		tail -5 "$dir/stderr" >&2
		status=1
	}
done
exit $status
