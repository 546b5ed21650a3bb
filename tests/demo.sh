#!/bin/sh
# tests/demo.sh - behind `make demo`: a virtual capture session
# (tests/demo/capture.sh: the probe through the emulated V4L2 camera, key
# photos as TIFF brackets), the demo material (tests/demo/Makefile) built
# from it in tests/out/demo/ with the tools of this tree, then its report, and
# every EXR it made checked with an independent reader (oiiotool) when one is
# installed, and its glTF export (make export) with the Khronos validator.
set -e
TOP=$(cd "$(dirname "$0")/.." && pwd)
dir=$TOP/tests/out/demo
mkdir -p "$dir"
cp "$TOP/tests/demo/Makefile" "$dir/Makefile"
export OPENBLAS_NUM_THREADS=1
PATH=$TOP/bin:$TOP/tests/tools:$PATH
export PATH
start=$(date +%s)
sh "$TOP/tests/demo/capture.sh" "$dir"
made=$(date +%s)
make -C "$dir" --no-print-directory MB_MK="$TOP/lib/mb.mk" MB_TOOLS="$TOP/bin" all report export
if command -v oiiotool >/dev/null 2>&1; then
	n=0
	for f in $(cd "$dir" && find . -name '*.exr' | LC_ALL=C sort); do
		oiiotool --info "$dir/$f" >/dev/null 2>&1 || { echo "demo: oiiotool cannot open $f" >&2; exit 1; }
		n=$((n + 1))
	done
	echo "exr_opened_by_oiiotool $n"
fi
# the export, read by the Khronos glTF Validator when it is installed
# (make demo installs it into tests/tools)
if command -v node >/dev/null 2>&1 && [ -d "$TOP/tests/tools/node_modules/gltf-validator" ]; then
	node "$TOP/tests/tools/gltf-validate.js" "$dir/export/material.gltf" >"$dir/export.validator" ||
		{ echo "demo: the glTF Validator could not read export/material.gltf" >&2; exit 1; }
	awk '$1 == "errors" || $1 == "warnings" { print "export_gltf_" $1, $2 }' "$dir/export.validator"
fi
echo "demo: $(( $(date +%s) - start )) s ($((made - start)) s capturing); the material is $dir (make -C $dir report)"
