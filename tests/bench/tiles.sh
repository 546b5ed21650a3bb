# mb.mk's tiles at the paper's scale (the configuration of paper_scale.sh:
# 2000 x 2000 texels, DIM 600, 864k references, k 10), untiled and in
# TILES_BENCH_TILES bands (4) in the same run, each as mb.mk runs it for
# keys from photos, whose tiles cut the uniform keys (mb.mk(7)):
#   untiled  mb-knn -k 10 match.mbs <ukeys.mbs >nbrs.mbs;
#            mb-lle -m soft match.mbs <nbrs.mbs >weights.mbs;
#            mb-maps -o svbrdf reps.mbs match.mbs <weights.mbs
#   tiled    each band i, two at a time as make -j2 starts them:
#              mb-tile -b i/4 ukeys.mbs | sh -c 'mb-knn -k 10 match.mbs |
#                  mb-lle -m soft match.mbs' >tiles/weights-i.mbs
#            then mb-tile -j tiles/weights-*.mbs | mb-maps -o svbrdf ...
# The svbrdf/ folders of the two are compared byte for byte.  Inputs as in
# paper_scale.sh, untimed (the uniform keys, 9.6 GB, stored first).
#
# This machine is shared: other jobs come and go during a run, and a run's
# wall time has varied by half from one try to the next.  So the two are
# timed in turn, TILES_BENCH_PAIRS times (2), each after the keys and the
# table are read once (as when mb.mk has just made them), and the fastest
# of each kind is taken; CPU time, less disturbed, is given beside.
#
# Figures:
#   tile_untiled_s, tile_tiled_s
#                        the fastest wall seconds of each (the tiled: tiles,
#                        join and mb-maps)
#   tile_overhead        tile_tiled_s / tile_untiled_s - 1 (the aim: <= 0.10)
#   tile_untiled_cpu_s, tile_tiled_cpu_s, tile_cpu_overhead
#                        CPU seconds (user + sys) of those two runs' tools
#   tile_N_cpu_s, tile_N_s
#                        CPU and wall seconds of tile N of the fastest tiled
#                        run (its mb-tile, mb-knn and mb-lle)
#   tile_load_s, tile_load_cpu_s
#                        what a tile's mb-knn and mb-lle take to read the
#                        matching table and build the search, on an empty
#                        band (wall, CPU): the fixed cost of a tile on a node
#   tile_join_s          wall seconds of mb-tile -j | mb-maps: the serial part
#   tile_texel_cpu_us    CPU microseconds a texel costs in a tile, the loads
#                        taken out
#   tile_scaling_nodes_P_s
#                        the wall P nodes like this one (tile_cores cores)
#                        should take for the tiled stages, one tile a node:
#                        tile_load_s + texels x texel cost / (P x cores) +
#                        tile_join_s.  P = 1 beside tile_tiled_s says how
#                        far the model is from this machine
#   tile_loadavg_start, tile_loadavg_end
#                        the machine's 1-minute load average around the runs
# Copying the 2 GB table to each node (GNU Parallel's --basefile, or a
# shared folder's first read) comes before the tiles and is not modelled.
#
# Environment: TILES_BENCH_W (texels a side, 2000), TILES_BENCH_NRM
# (mb-enlarge -n, 21,19), TILES_BENCH_TILES (4), TILES_BENCH_PAIRS (2).
set -e
W=${TILES_BENCH_W:-2000}
NRM=${TILES_BENCH_NRM:-21,19}
T=${TILES_BENCH_TILES:-4}
PAIRS=${TILES_BENCH_PAIRS:-2}
need_gb=$((W * W * 2480 * 2 / 1000000000 + 5))
free_gb=$(df -Pk . | awk 'NR == 2 { print int($4 / 1048576) }')
if [ "$free_gb" -lt "$need_gb" ]; then
	echo "tiles: needs about $need_gb GB of free disk here, $free_gb GB free" >&2
	exit 1
fi
now() { date +%s.%N; }
cpu() { awk '$1 == "cpu" { s += $2 + $3 } END { printf "%.3f\n", s }' "$@"; }
loadavg() { cut -d' ' -f1 /proc/loadavg; }
elapsed() { echo "$1 $2" | awk '{ printf "%.3f\n", $2 - $1 }'; }
t-proj lights 32 200 1 >lights.mbs
mb-svd lights.mbs >svd.mbs 2>/dev/null
t-proj reps 64 30 1 >reps.mbs
mb-enlarge -t 72 -n "$NRM" reps.mbs >refs.mbs
mb-proj -r svd.mbs reps.mbs refs.mbs >match.mbs
rm -f refs.mbs
t-proj ukeys "$W" "$W" match.mbs 5 >ukeys.mbs
mb-cat -r 0:0 ukeys.mbs >empty.mbs
i=0; while [ $i -lt "$T" ]; do echo $i; i=$((i + 1)); done >tile.ids
bands=$(sed 's|.*|tiles/weights-&.mbs|' tile.ids | tr '\n' ' ')
warm() { cat ukeys.mbs match.mbs >/dev/null; }
load_start=$(loadavg)

# the fixed cost of a tile: the table read and the search built, no texel
warm
t0=$(now)
maxrss mb-knn -k 10 match.mbs <empty.mbs 2>rss.load-knn >empty-nbrs.mbs
maxrss mb-lle -m soft match.mbs <empty-nbrs.mbs 2>rss.load-lle >/dev/null
load_s=$(elapsed "$t0" "$(now)")
load_cpu=$(cpu rss.load-knn rss.load-lle)

untiled() { # RUN: prints "untiled RUN wall cpu"
	warm
	t0=$(now)
	maxrss mb-knn -k 10 match.mbs <ukeys.mbs >nbrs.mbs 2>rss.u-knn
	maxrss mb-lle -m soft match.mbs <nbrs.mbs >weights.mbs 2>rss.u-lle
	maxrss mb-maps -o svbrdf reps.mbs match.mbs <weights.mbs 2>rss.u-maps
	echo "untiled $1 $(elapsed "$t0" "$(now)") $(cpu rss.u-knn rss.u-lle rss.u-maps)"
	rm -rf nbrs.mbs weights.mbs sv-untiled
	mv svbrdf sv-untiled
}
tiled() { # RUN: prints "tiled RUN wall cpu join", the tiles' figures in tile.RUN
	warm
	rm -rf tiles && mkdir tiles
	t0=$(now)
	xargs -P 2 -I @ sh -c 's=$(date +%s.%N); maxrss sh -c "mb-tile -b @/'"$T"' ukeys.mbs |
		mb-knn -k 10 match.mbs | mb-lle -m soft match.mbs" >tiles/weights-@.mbs 2>rss.tile-@ &&
		echo "$s $(date +%s.%N)" >wall.tile-@' <tile.ids
	t1=$(now)
	maxrss sh -c "mb-tile -j $bands | mb-maps -o svbrdf reps.mbs match.mbs" 2>rss.join
	t2=$(now)
	for i in $(cat tile.ids); do
		echo "$i $(cpu rss.tile-$i) $(awk '{ print $2 - $1 }' wall.tile-$i)"
	done >tile.$1
	echo "tiled $1 $(elapsed "$t0" "$t2") $(cpu rss.tile-* rss.join) $(elapsed "$t1" "$t2")"
	for f in $(cd sv-untiled && ls); do
		cmp -s "sv-untiled/$f" "svbrdf/$f" || { echo "tiles: $f differs from the untiled build" >&2; exit 1; }
	done
	rm -rf tiles svbrdf
}
r=1
while [ $r -le "$PAIRS" ]; do
	untiled $r >>runs.txt
	tiled $r >>runs.txt
	r=$((r + 1))
done
rm -rf sv-untiled ukeys.mbs match.mbs

best=$(awk '$1 == "tiled" && (b == "" || $3 < w) { b = $2; w = $3 } END { print b }' runs.txt)
awk -v load="$load_s" -v loadc="$load_cpu" -v texels=$((W * W)) -v cores="$(nproc)" \
	-v l0="$load_start" -v l1="$(loadavg)" -v best="$best" '
	FILENAME == "runs.txt" && $1 == "untiled" && (u == "" || $3 < u) { u = $3; uc = $4 }
	FILENAME == "runs.txt" && $1 == "tiled" && $2 == best { t = $3; tc = $4; join = $5 }
	FILENAME != "runs.txt" { n++; c[$1] = $2; w[$1] = $3; sumc += $2 }
	END {
		printf "tile_untiled_s %.1f\ntile_tiled_s %.1f\ntile_overhead %.3f\n", u, t, t / u - 1
		printf "tile_untiled_cpu_s %.1f\ntile_tiled_cpu_s %.1f\ntile_cpu_overhead %.3f\n", uc, tc, tc / uc - 1
		for (i = 0; i < n; i++) printf "tile_%d_cpu_s %.1f\ntile_%d_s %.1f\n", i, c[i], i, w[i]
		printf "tile_load_s %.1f\ntile_load_cpu_s %.1f\ntile_join_s %.1f\n", load, loadc, join
		texel = (sumc - n * loadc) / texels
		printf "tile_texel_cpu_us %.2f\ntile_cores %d\n", texel * 1e6, cores
		split("1 2 4 8 16 32 64", P, " ")
		for (j = 1; j <= 7; j++)
			printf "tile_scaling_nodes_%d_s %.1f\n", P[j], load + texels * texel / (P[j] * cores) + join
		printf "tile_loadavg_start %s\ntile_loadavg_end %s\n", l0, l1
	}' runs.txt "tile.$best"
