#!/bin/sh
# tests/scripts.sh KIND - runs every tests/KIND/*.sh in a scratch directory
# under tests/out/KIND/, the built tree first on PATH; each prints its
# figures as "name value" lines.  Behind `make bench` (tests/bench.sh) and
# `make validate` (tests/validate.sh), which differ only in their folder.
TOP=$(cd "$(dirname "$0")/.." && pwd)
export TOP
PATH="$TOP/bin:$TOP/tests/tools:$PATH"
export PATH LC_ALL=C
OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
export OPENBLAS_NUM_THREADS
kind=$1
status=0
# what the figures were measured on: the kernels' clone (mb-core.h) and the
# processor, so that figures of two hosts can be told apart
if [ "$kind" = bench ]; then
	echo "bench_vector_kernels $(mb-info --version | sed 's/.*vector kernels //')"
	echo "bench_cpu $(awk -F': *' '$1 ~ /^model name/ { gsub(/ +/, "_", $2); print $2; exit }' /proc/cpuinfo 2>/dev/null)"
fi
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
