# Neighbour search and weights at the paper's scale: N = 200 RGB key
# measurements give uniform vectors of DIM = 3 x 200 = 600 (core-spec: one
# SVD per channel, ranks summed), against M = 100000 matching vectors.  The
# vectors are synthetic but structured as real ones are: smooth functions of
# 3 parameters (a low-dimensional manifold) embedded in 600 dimensions, plus
# noise; the keys lie near the manifold (t-knn table/keys ... manifold).
#
# Figures, the kd-forest (default search for a table this size) beside the
# exact blocked scan (-x) as the baseline, all at the default k (64) and -j 2:
#   knn_build_s              index build plus KNN_MEAN_DIST (one-key run)
#   knn_texels_per_s         kd-forest search, setup excluded
#   knn_exact_texels_per_s   exact scan, setup excluded
#   knn_lle_texels_per_s     mb-knn | mb-lle (their defaults: k 64, soft), setup excluded
#   knn_recall               forest against exact, on NX keys
#   knn_c128_texels_per_s, knn_c128_recall   the forest at -c 128, which
#                            structured tables like this one need
#   peak_rss_mb              mb-knn with the forest
M=100000 DIM=600 N=20000 NX=500
now() { date +%s.%N; }
t-knn table $M $DIM 1 manifold >match.mbs || exit 1
t-knn keys $N $DIM 2 manifold >keys.mbs || exit 1
t-knn keys 1 $DIM 3 manifold >one.mbs || exit 1
# a subset for the exact scan: the first NX keys (same seed, same keys)
t-knn keys $NX $DIM 2 manifold >sub.mbs || exit 1

t0=$(now); mb-knn match.mbs <one.mbs >/dev/null || exit 1
t1=$(now); maxrss mb-knn match.mbs <keys.mbs >nbrs.mbs 2>rss || exit 1
t2=$(now); mb-knn match.mbs <keys.mbs | mb-lle match.mbs >/dev/null || exit 1
t3=$(now); mb-knn -x match.mbs <one.mbs >/dev/null || exit 1
t4=$(now); mb-knn -x match.mbs <sub.mbs >exact.mbs || exit 1
t5=$(now)
mb-knn match.mbs <sub.mbs >approx.mbs || exit 1
recall=$(t-knn recall exact.mbs <approx.mbs | awk '$1 == "recall" { print $2 }')
t6=$(now); mb-knn -c 128 match.mbs <one.mbs >/dev/null || exit 1
t7=$(now); mb-knn -c 128 match.mbs <keys.mbs >/dev/null || exit 1
t8=$(now)
mb-knn -c 128 match.mbs <sub.mbs >approx128.mbs || exit 1
recall128=$(t-knn recall exact.mbs <approx128.mbs | awk '$1 == "recall" { print $2 }')
rss=$(awk '$1 == "maxrss" { print $2 }' rss)
awk -v t0="$t0" -v t1="$t1" -v t2="$t2" -v t3="$t3" -v t4="$t4" -v t5="$t5" \
	-v t6="$t6" -v t7="$t7" -v t8="$t8" -v recall128="$recall128" \
	-v n=$N -v nx=$NX -v recall="$recall" -v rss="$rss" 'BEGIN {
	setup = t1 - t0; xsetup = t4 - t3
	printf "knn_build_s %.2f\n", setup
	printf "knn_texels_per_s %.0f\n", n / (t2 - t1 - setup)
	printf "knn_exact_texels_per_s %.0f\n", nx / (t5 - t4 - xsetup)
	printf "knn_lle_texels_per_s %.0f\n", n / (t3 - t2 - setup)
	printf "knn_recall %.4f\n", recall
	printf "peak_rss_mb %.0f\n", rss / 1024
	printf "knn_c128_texels_per_s %.0f\n", n / (t8 - t7 - (t7 - t6))
	printf "knn_c128_recall %.4f\n", recall128
}'
