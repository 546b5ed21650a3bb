# mb-ndf speed at 400x400 on one core (taskset -c 0 when present), beside
# the same fit without the eta search: the probe
# delivers about 10 points a second, so the fit must take under 100 ms a
# point.  CPU time (user + system, GNU time when installed) rather than wall
# time, since the machine is shared; per point = (T(22) - T(2)) / 20, which
# leaves out the per-stream set-up (view and half-vector tables).
#   ndf_ms_per_point            the fit, eta fitted (the default)
#   ndf_ms_per_point_fixed_eta  with -e 1.5 (no eta search)
#   ndf_points_per_s            1000 / ndf_ms_per_point
mb-synth -m default -W 64 -H 64 -M 1 -N 1 -w truth -o mat >/dev/null || exit 1
mb-synth probe -t mat/truth.mbs -n 22 -s 7 -c device.cal -o scene.mbs || exit 1
mb-hdr scene.mbs | mb-refl -t 1e9 -c device.cal >s22.mbs || exit 1
mb-cat -r 0:12 s22.mbs >s2.mbs || exit 1
pin=; command -v taskset >/dev/null 2>&1 && pin="taskset -c 0"
# cpu CMD...: CPU seconds of CMD (best of 3)
cpu() {
	best=
	for k in 1 2 3; do
		if [ -x /usr/bin/time ]; then
			/usr/bin/time -f '%U %S' -o t.txt $pin "$@" >/dev/null 2>/dev/null || exit 1
			t=$(awk '{ print $1 + $2 }' t.txt)
		else
			a=$(date +%s.%N); $pin "$@" >/dev/null 2>/dev/null || exit 1; b=$(date +%s.%N)
			t=$(awk -v a="$a" -v b="$b" 'BEGIN { print b - a }')
		fi
		best=$(awk -v b="$best" -v t="$t" 'BEGIN { print (b == "" || t < b) ? t : b }')
	done
	echo "$best"
}
per() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f\n", (b - a) / 20 * 1000 }'; }
fit=$(per "$(cpu mb-ndf s2.mbs)" "$(cpu mb-ndf s22.mbs)")
fixed=$(per "$(cpu mb-ndf -e 1.5 s2.mbs)" "$(cpu mb-ndf -e 1.5 s22.mbs)")
echo "ndf_ms_per_point $fit"
echo "ndf_ms_per_point_fixed_eta $fixed"
awk -v f="$fit" 'BEGIN { if (f > 0) printf "ndf_points_per_s %.1f\n", 1000 / f }'
# Live: the same 22 points served by the emulated camera (135 Hz) and LED
# controller, read by mb-grab with the whole chain behind it in one pipe.
# mb-grab reports its rate and the frames it lost; when the chain keeps up,
# both match mb-grab writing to a file.
so=$TOP/tests/preload/v4l2emu.so
export ASAN_OPTIONS=verify_asan_link_order=0
t-ledemu -s "$PWD/state" -p "$PWD/led" &
led=$!
trap 'kill $led 2>/dev/null || :' EXIT
i=0; while [ ! -e led ] && [ $i -lt 50 ]; do sleep 0.1; i=$((i + 1)); done
grab() { env LD_PRELOAD="$so" MB_V4L2EMU_SCENE="$PWD/scene.mbs" MB_V4L2EMU_LEDSTATE="$PWD/state" \
	mb-grab -l led -n 22 -f SBGGR16 -v; }
rate() { sed -n "s/.*(\([0-9.]*\) points\/s).*, \([0-9]*\) dropped.*/$1_points_per_s \1\n$1_dropped_frames \2/p" "$2"; }
grab 2>alone.log >frames.mbs || exit 1
rate ndf_grab_alone alone.log
grab 2>live.log | mb-hdr | mb-refl -c device.cal | mb-ndf >live.mbs || exit 1
rate ndf_live live.log
echo "ndf_live_points_written $(mb-cat -t live.mbs | sed '1,/^$/d' | wc -l)"
