#!/bin/sh
# tests/fuzz/seed.sh - writes the seed corpus tests/fuzz/corpus/TARGET/ from
# the built tree: small valid inputs made by the tools, the same cut short,
# and a few hand-made invalid ones.  Run from the top of the tree after
# `make`; the result is committed, so the corpus does not change when the
# tools do unless this is run again.
set -eu
TOP=$(pwd)
PATH=$TOP/bin:$TOP/tests/tools:$PATH
c=$TOP/tests/fuzz/corpus
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
rm -rf "$c" && mkdir -p "$c"
for t in stream exr tiff rgbe device camera photolist response led; do mkdir -p "$c/$t"; done

# cut FILE DIR: FILE, its first half and its first 3/4 into DIR
cut() {
	n=$(wc -c <"$1")
	b=$(basename "$1")
	cp "$1" "$2/$b"
	head -c $((n / 2)) "$1" >"$2/half-$b"
	head -c $((n * 3 / 4)) "$1" >"$2/3q-$b"
}

# streams: the shipped vectors, a frame stream and a typed one
cp "$TOP"/formats/vectors/*.mbs "$c/stream/"
mb-synth -W 4 -H 4 -M 4 -r 32 -T 32 -w truth -o m >/dev/null
head -c 20000 m/truth.mbs >"$c/stream/cut-truth.mbs"
printf '#?MBS 1\nCOUNT=2\nFIELD=a u8[3]\nFIELD=b f64\nFIELD=c i32[2]\n\n' >s.mbs
head -c 34 /dev/zero >>s.mbs
cut s.mbs "$c/stream"

# images, each format in its variants, and cut short
t-image gen a.exr 7 5 3 >/dev/null
t-image gen raw.exr 6 4 2 -z -1 >/dev/null
t-image gen piz.exr 9 6 4 -z 2 -n R,G,B,A >/dev/null
t-image gen half.exr 5 5 3 -b 16 >/dev/null
t-image gen tiled.exr 70 9 1 -t >/dev/null
t-image gen uint.exr 4 3 3 -u -p int >/dev/null
for f in a raw piz half tiled uint; do cut $f.exr "$c/exr"; done
t-image huge-exr huge.exr >/dev/null 2>&1 && cp huge.exr "$c/exr/"
t-image gen g8.tif 5 4 1 -b 8 -p unit >/dev/null
t-image gen rgb16.tif 6 5 3 -b 16 -p unit >/dev/null
t-image gen rgba32.tif 4 4 4 -b 32 >/dev/null
t-image gen raw.tif 4 3 2 -b 8 -z -1 -p unit >/dev/null
t-image tiff-tiled tiles.tif 20 18 3 16 >/dev/null
t-image tiff-separate planes.tif 7 11 3 8 >/dev/null
for f in g8 rgb16 rgba32 raw tiles planes; do cut $f.tif "$c/tiff"; done
t-image huge-tiff huge.tif >/dev/null 2>&1 && cp huge.tif "$c/tiff/"
t-image gen a.hdr 8 3 3 -p hdr >/dev/null
t-image gen rle.hdr 40 4 3 -p hdr >/dev/null
t-image gen grey.hdr 9 2 1 -p hdr >/dev/null
for f in a rle grey; do cut $f.hdr "$c/rgbe"; done
printf '#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1e-45\n\n-Y 1 +X 2\n\200\200\200\200\1\1\1\1' >"$c/rgbe/exposure.hdr"

# text formats
mb-synth probe -t m/truth.mbs -p 0,0 -c d.cal -o s.mbs >/dev/null
cut d.cal "$c/device"
printf '#?MBDEVICE 1\nFRAME=320,240\nLEDS=99\n' >"$c/device/short.cal"
mb-synth photos -t m/truth.mbs -N 1 -W 64 -H 48 -A 1 -l 4 -B 1 -o p >/dev/null
cut p/camera.txt "$c/camera"
corners=$(sed -n 's/^CORNERS=//p' p/camera.txt)
mb-pose -f 10 -x 22.5 -i 64,48 -s 0.2,0.2 -c "$corners" -o cam.txt >/dev/null && cut cam.txt "$c/camera"
t-condenser response 12 2.2 >/dev/null 2>&1 && cut resp.txt "$c/response"
printf '#?MBRESPONSE 1\nBITS=8\nLEVELS=2\nLINEAR=1\n' >"$c/response/linear.txt"
printf 'a.tif\n# a comment\n\n  b.exr  \n' >"$c/photolist/two.list"
printf '\n#\n' >"$c/photolist/empty.list"
printf 'x\r\ny\t\n' >"$c/photolist/crlf.list"
printf 'OK MBLED 1 6\r\nOK L 0\r\nOK M 1\r\nOK O\r\n' >"$c/led/ok"
printf 'hello\nOK MBLED 1 6\nOK L 1\nOK L 0\nERR busy\n' >"$c/led/refused"
printf 'OK MBLED 2 6\n' >"$c/led/version"
printf 'OK MBLED 1 99\n' >"$c/led/count"
printf 'OK MBLED 1 6\nOK L 0' >"$c/led/cut"
