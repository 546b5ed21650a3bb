#!/bin/sh
# tests/demo.sh - behind `make demo`: a virtual capture session
# (tests/demo/capture.sh: the probe through the emulated V4L2 camera, key
# photos as TIFF brackets), the demo material (tests/demo/Makefile) built
# from it in tests/out/demo/ with the tools of this tree, then its report,
# every EXR it made checked with an independent reader (oiiotool) when one is
# installed, and its glTF export (make export) with the Khronos validator.
# On the terminal: one line a phase with its time, then the figures with
# what they mean and where the report is; every command and its output go
# to tests/out/demo/demo.log.
set -e
TOP=$(cd "$(dirname "$0")/.." && pwd)
dir=$TOP/tests/out/demo
mkdir -p "$dir"
cp "$TOP/tests/demo/Makefile" "$dir/Makefile"
export OPENBLAS_NUM_THREADS=1
PATH=$TOP/bin:$TOP/tests/tools:$PATH
export PATH
log=$dir/demo.log
: >"$log"
start=$(date +%s)
# phase WHAT CMD...: CMD with its output in the log, one line on the terminal
phase() {
	what=$1; shift
	printf 'demo: %s ... ' "$what"
	echo "==== $what: $*" >>"$log"
	t=$(date +%s)
	if "$@" >>"$log" 2>&1; then
		echo "$(( $(date +%s) - t )) s"
	else
		echo "failed; the end of $log:"
		tail -15 "$log"
		exit 1
	fi
}
mk() { make -C "$dir" --no-print-directory MB_MK="$TOP/lib/mb.mk" MB_TOOLS="$TOP/bin" "$@"; }
[ -f "$dir/captures/done" ] && echo "demo: the captures of an earlier run are reused (rm -r $dir/captures to redo them)"
phase "capture: the virtual sample, 200 probe points through the emulated camera, 50 key photos" \
	sh "$TOP/tests/demo/capture.sh" "$dir"
phase "reconstruct (make all)" mk all
phase "report (make report)" mk report
phase "export to glTF and MaterialX (make export)" mk export
checks() {
	if command -v oiiotool >/dev/null 2>&1; then
		n=0
		for f in $(cd "$dir" && find . -name '*.exr' | LC_ALL=C sort); do
			oiiotool --info "$dir/$f" || { echo "demo: oiiotool cannot open $f"; return 1; }
			n=$((n + 1))
		done
		echo "exr_opened_by_oiiotool $n" >"$dir/checks.txt"
	fi
	# the export, read by the Khronos glTF Validator when it is installed
	# (make demo installs it into tests/tools)
	if command -v node >/dev/null 2>&1 && [ -d "$TOP/tests/tools/node_modules/gltf-validator" ]; then
		node "$TOP/tests/tools/gltf-validate.js" "$dir/export/material.gltf" >"$dir/export.validator" ||
			{ echo "demo: the glTF Validator could not read export/material.gltf"; return 1; }
		awk '$1 == "errors" || $1 == "warnings" { print "export_gltf_" $1, $2 }' "$dir/export.validator" >>"$dir/checks.txt"
	fi
}
: >"$dir/checks.txt"
phase "check the EXRs (oiiotool) and the glTF (Khronos validator)" checks
echo
echo "figures (report.txt; the aims are rules of thumb):"
sh "$TOP/lib/mb-report.sh" --meanings >"$dir/meanings.txt"
awk -F'|' 'NR == FNR { m[$1] = $2; a[$1] = $3; next }
	$1 !~ /^tau_N_/ { split($0, f, " "); n = f[1]
	  s = m[n]; sub(/;.*/, "", s)
	  printf "  %-24s %-12s %s%s\n", n, f[2], s, (a[n] != "" ? " (aim " a[n] ")" : "") }' \
	"$dir/meanings.txt" FS=' ' "$dir/report.txt"
awk '{ printf "  %-24s %-12s %s\n", $1, $2, ($1 ~ /^exr/ ? "EXRs an independent reader opened" : "glTF Validator " substr($1, 13) " on the export (want 0)") }' "$dir/checks.txt"
if [ -s "$dir/tau-advice.txt" ]; then sed 's/^/  /' "$dir/tau-advice.txt"; fi
echo
echo "demo: $(( $(date +%s) - start )) s in all"
echo "demo: the report:   $dir/report/index.html"
echo "demo: the material: $dir (make -C $dir report); the command log: $log"
