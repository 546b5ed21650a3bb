#!/bin/sh
# tests/demo/capture.sh DIR - a virtual capture session of mb-synth's default
# material into DIR/captures, made the way a user would shoot a real one:
#   phase 1  the condenser probe at POINTS random surface points: mb-synth
#            probe renders what its camera would see (a BGGR mosaic, 12-bit,
#            noisy), the emulated V4L2 camera (tests/preload/v4l2emu.so) and
#            LED controller (t-ledemu) serve it, mb-grab reads it live
#            -> frames.mbs, device.cal
#   phase 2  N key photos: mb-synth photos renders 8-bit TIFF brackets of the
#            sample and a mirror ball under a hand-moved lamp and the Royal
#            Esplanade map -> photo-*.tif, photos.txt, response.txt, and the
#            four corner marks as a user would click them (corners.txt)
#   truth.mbs  the ground truth, for the report's errors
# Nothing is redone when DIR/captures/done exists.
set -e
TOP=$(cd "$(dirname "$0")/../.." && pwd)
dir=$1
W=${MB_DEMO_SIZE:-96}
POINTS=${MB_DEMO_POINTS:-200}
N=${MB_DEMO_N:-50}
c=$dir/captures
[ -f "$c/done" ] && exit 0
rm -rf "$c" "$dir/session"
mkdir -p "$c" "$dir/session"
s=$dir/session
echo "demo: phase 0: the virtual sample (${W}x$W texels)"
mb-synth -m default -W "$W" -H "$W" -w truth -o "$c"
t0=$(date +%s)
echo "demo: phase 1: $POINTS probe points through the emulated V4L2 camera"
mb-synth probe -t "$c/truth.mbs" -n "$POINTS" -s 2 -c "$c/device.cal" -o "$s/scene.mbs"
t-ledemu -s "$s/state" -p "$s/led" &
led=$!
trap 'kill $led 2>/dev/null || :' EXIT
i=0; while [ ! -e "$s/led" ] && [ $i -lt 50 ]; do sleep 0.1; i=$((i + 1)); done
# through the material's own rule (make probe), as with a real device
cp "$TOP/tests/demo/Makefile" "$dir/Makefile"
env LD_PRELOAD="$TOP/tests/preload/v4l2emu.so" MB_V4L2EMU_SCENE="$s/scene.mbs" \
	MB_V4L2EMU_LEDSTATE="$s/state" ASAN_OPTIONS=verify_asan_link_order=0 \
	make -s -C "$dir" --no-print-directory MB_MK="$TOP/lib/mb.mk" MB_TOOLS="$TOP/bin" probe \
	GRAB="-l $s/led -n $POINTS -f SBGGR16"
kill $led 2>/dev/null || true
t1=$(date +%s)
echo "demo: phase 2: $N key photos ($((t1 - t0)) s for phase 1)"
mb-synth photos -t "$c/truth.mbs" -N "$N" -e "$TOP/tests/data/royal_esplanade_1k.hdr" -o "$s/photos"
cp "$s"/photos/photo-*.tif "$s/photos/photos.txt" "$s/photos/response.txt" "$c/"
# the corner marks and the ball, as a user reads them off the first photo
sed -n 's/^CORNERS=//p' "$s/photos/camera.txt" >"$c/corners.txt"
sed -n 's/^BALL=//p' "$s/photos/camera.txt" >"$c/ball.txt"
touch "$c/done"
echo "demo: captures made ($(($(date +%s) - t1)) s for phase 2)"
