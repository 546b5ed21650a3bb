# Phase 1 capture on the emulated probe: sustained mb-grab at 135 Hz
# (grab_points_per_s; the paper's device reaches about 10), frames lost
# (grab_dropped_frames), then mb-grab | mb-hdr | mb-refl against the truth:
# hdr_rel_err (merged radiance against the true radiance, on pixels neither
# saturated nor in the noise floor) and refl_rel_err (reflectance samples
# against the true BRDF, measured pixels).  Y16 keeps the sensor's 12 bits.
so=$TOP/tests/preload/v4l2emu.so
export ASAN_OPTIONS=verify_asan_link_order=0
t-condenser scene -p 4 -o scene.mbs -c device.cal -t truth.mbs || exit 1
t-ledemu -s "$PWD/state" -p "$PWD/led" &
led=$!
trap 'kill $led 2>/dev/null' EXIT
i=0; while [ ! -e led ] && [ $i -lt 50 ]; do sleep 0.1; i=$((i + 1)); done
env LD_PRELOAD="$so" MB_V4L2EMU_SCENE="$PWD/scene.mbs" MB_V4L2EMU_LEDSTATE="$PWD/state" \
	mb-grab -l led -n 20 -f Y16 -v >frames.mbs 2>grab.log || { cat grab.log >&2; exit 1; }
sed -n 's/.*(\([0-9.]*\) points\/s).*, \([0-9]*\) dropped.*/grab_points_per_s \1\ngrab_dropped_frames \2/p' grab.log
mb-hdr frames.mbs >hdr.mbs || exit 1
t-condenser hdr-err truth.mbs hdr.mbs | grep '^hdr_rel_err'
mb-refl -c device.cal hdr.mbs 2>refl.log | t-condenser refl-err truth.mbs - | grep -E '^refl_(rel|fill_rel)_err'
