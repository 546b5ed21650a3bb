#!/bin/sh
# tests/demo.sh - behind `make demo`: the demo material (tests/demo/Makefile)
# built in tests/out/demo/ with the tools of this tree, then its report.
set -e
TOP=$(cd "$(dirname "$0")/.." && pwd)
dir=$TOP/tests/out/demo
mkdir -p "$dir"
cp "$TOP/tests/demo/Makefile" "$dir/Makefile"
export OPENBLAS_NUM_THREADS=1
start=$(date +%s)
make -C "$dir" --no-print-directory MB_MK="$TOP/lib/mb.mk" MB_TOOLS="$TOP/bin" MB_DATA="$TOP/tests/data" all report
echo "demo: $(( $(date +%s) - start )) s; the material is $dir (make -C $dir report)"
