# Phase 1 capture on the emulated probe: sustained mb-grab at 135 Hz
# (grab_points_per_s; the paper's device reaches about 10), frames lost
# (grab_dropped_frames), then mb-grab | mb-hdr | mb-refl against the truth:
# hdr_rel_err (merged radiance against the true radiance, on pixels neither
# saturated nor in the noise floor) and refl_rel_err (reflectance samples
# against the true BRDF, measured pixels).  Y16 keeps the sensor's 12 bits.
#
# Then the colour probe (BGGR mosaic, mb-synth probe's default) on 4 texels
# of an mb-synth material, noise on, served as SBGGR16 and demosaiced by
# mb-refl: refl_rel_err_colour is the relative L2 error over the measured
# pixels, all three channels (refl_rel_err above is a mean relative error);
# refl_rel_l2_mono is the mono probe (-m) on the same texels through the
# same chain, the same metric, for comparison.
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

mb-synth -o mat -W 16 -H 16 -M 4 -N 4 -r 32 -T 32 -l 8 >/dev/null || exit 1
for kind in colour mono; do
	[ $kind = mono ] && m=-m f=Y16 || m= f=SBGGR16
	mb-synth probe $m -t mat/truth.mbs -n 4 -s 5 -c $kind.cal -R $kind-truth.mbs -o $kind.mbs || exit 1
	env LD_PRELOAD="$so" MB_V4L2EMU_SCENE="$PWD/$kind.mbs" MB_V4L2EMU_LEDSTATE="$PWD/state" \
		mb-grab -l led -n 4 -f $f >$kind-frames.mbs 2>$kind-grab.log || { cat $kind-grab.log >&2; exit 1; }
	mb-hdr $kind-frames.mbs | mb-refl -t 1e9 -c $kind.cal 2>$kind-refl.log |
		t-condenser refl-err $kind-truth.mbs - >$kind-err.txt || exit 1
done
sed -n 's/^refl_rel_l2 /refl_rel_err_colour /p' colour-err.txt
sed -n 's/^refl_rel_l2 /refl_rel_l2_mono /p' mono-err.txt
