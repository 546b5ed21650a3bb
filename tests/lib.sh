# tests/lib.sh - helpers sourced by every tests/*.test script.
#
# run.sh starts each test in a fresh empty directory (the cwd) with bin/ and
# tests/tools/ first on PATH and TOP set to the source tree.  A test exits 0
# when it passes, 77 when it is skipped, anything else when it fails.

set -u
: "${TOP:?run through tests/run.sh}"

fail() { echo "FAIL: $*" >&2; exit 1; }
skip() { echo "SKIP: $*" >&2; exit 77; }

# expect_exit CODE CMD ARGS... : runs CMD with stderr in ./err, stdout in ./out;
# fails unless it exits with CODE.
expect_exit() {
	_want=$1; shift
	"$@" >out 2>err
	_got=$?
	[ "$_got" = "$_want" ] || fail "$* exited $_got, expected $_want; stderr: $(head -c 300 err)"
}

# expect_msg ERE : stderr (./err) is exactly one line and matches ERE.
expect_msg() {
	_nl=$(wc -l <err)
	[ "$_nl" = 1 ] || fail "expected one line on stderr, got $_nl: $(head -c 300 err)"
	grep -Eq -- "$1" err || fail "stderr '$(cat err)' does not match '$1'"
}

# expect_fail CODE ERE CMD ARGS... : exit CODE with one stderr line matching ERE
expect_fail() {
	_code=$1; _re=$2; shift 2
	expect_exit "$_code" "$@"
	expect_msg "$_re"
}

# near A B TOL : |A - B| <= TOL, for numbers printed by the tools
near() {
	awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d <= t) }' ||
		fail "$1 and $2 differ by more than $3"
}

# le A B : A <= B
le() {
	awk -v a="$1" -v b="$2" 'BEGIN { exit !(a + 0 <= b + 0) }' || fail "$1 > $2"
}

# figure NAME FILE : the value of the "NAME value" line in FILE
figure() { awk -v n="$1" '$1 == n { print $2; f = 1 } END { exit !f }' "$2" || fail "no figure $1 in $2"; }

# have PROGRAM : true if PROGRAM is on PATH
have() { command -v "$1" >/dev/null 2>&1; }

# expect_usage ERE CMD ARGS... : a usage error: exit 2, the reason on the
# first line of stderr matching ERE, the usage line after it.
expect_usage() {
	_re=$1; shift
	expect_exit 2 "$@"
	head -1 err | grep -Eq -- "$_re" || fail "first stderr line '$(head -1 err)' does not match '$_re'"
	sed -n 2p err | grep -q '^usage: ' || fail "no usage line after the reason"
}

# Two images with the same channels and pixel values: mb's EXRs and TIFFs
# carry their stream's history, whose command lines may differ (-j, a pipe's
# name) while the data may not.
same_pixels() {
	mb-cat -i "$1" | mb-cat -t | sed '1,/^$/d' >"$1.px" || fail "cannot read $1"
	mb-cat -i "$2" | mb-cat -t | sed '1,/^$/d' >"$2.px" || fail "cannot read $2"
	cmp -s "$1.px" "$2.px"
}

# oiiotool, OpenImageIO's, the independent reader of many tests, links some
# 260 libraries: it takes 0.4 s to start on a quiet machine and more than a
# second on a loaded one, so the tests read many files with one of it.
#
# oiio_dumps FILE...: the pixels of each FILE as oiiotool reads them, its
# --dumpdata lines ("Pixel (x, y): v ..."), in the file oiio_path FILE
# names (in the current folder: FILE's slashes made underscores, .oiio
# appended); alpha is read unassociated, as PNG and our TIFFs store it
# (oiiotool would premultiply it).
oiio_path() { printf '%s.oiio' "$1" | tr / _; }
oiio_dumps() {
	_files=$*
	# --iconfig holds for the next input only
	for _f in $_files; do
		rm -f "$(oiio_path "$_f")"
		shift
		set -- "$@" --iconfig oiio:UnassociatedAlpha 1 "$_f"
	done
	oiiotool --dumpdata "$@" >oiio-dump.txt 2>oiio-dump.err ||
		fail "oiiotool cannot read one of $_files: $(tail -3 oiio-dump.err)"
	# each file's pixels follow a line that names it: "NAME : W x H, ..."
	awk '$1 != "Pixel" { if (out != "") close(out); out = $1 ".oiio"; gsub("/", "_", out)
			printf "" > out; next }
		{ print > out }' oiio-dump.txt
	for _f in $_files; do
		[ -s "$(oiio_path "$_f")" ] || fail "oiiotool dumped no pixels of $_f"
	done
}

# oiio_opens FILE...: oiiotool opens every FILE (one oiiotool; the one it
# cannot open named after a second look, one at a time)
oiio_opens() {
	oiiotool --info "$@" >/dev/null 2>&1 && return
	for _f in "$@"; do
		oiiotool --info "$_f" >/dev/null 2>&1 || fail "oiiotool cannot open $_f"
	done
	fail "oiiotool cannot open all of $* at once"
}
