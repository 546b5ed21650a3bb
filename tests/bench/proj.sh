# Projection of representatives (mb-proj -r, paper eq. 10) at the paper's
# key resolution: N = 200 lights over 32 x 32 light cells (NI = 1024),
# M = 1024 representatives of NDF_RES 64 (16 distinct ones repeated), one
# thread, against a bare mb_sgemm of the same M x NI x DIM shape timed in
# the same run.
#
#   proj_gflops             2 M NI DIM / wall time of the whole mb-proj -r run
#                           (reading, mb_brdf_get, slice evaluation, the
#                           sgemm, writing): the flops counted are those of
#                           the product alone, the time is everything
#   proj_sgemm_gflops       the same flops over the bare sgemm's time
#   proj_sgemm_ratio        mb-proj -r time / bare sgemm time
#   proj_prepare_ms_per_rep mb_brdf_get (normalise, NDF pyramid, shadowing
#                           table) of one representative
#   proj_slice_ms_per_rep   the slice at o* over the 1024 cells
#   proj_j2_speedup         mb-proj -r -j 1 time / -j 2 time
#   proj_refs_us_per_ref    mb-proj -r svd.mbs bases.mbs refs.mbs, one thread,
#                           wall time per reference: 12 bases of NDF_RES 64
#                           enlarged as at paper scale (-t 72 turns of each
#                           of 1 + 7 x 4 normals tilted up to 75 degrees,
#                           25056 references)
#   proj_refs_sgemm_ratio   that time over the bare sgemm's per row: the
#                           slices' cost in units of the product's (1 would
#                           be slices for free)
m=1024
t-proj lights 32 200 1 >lights.mbs
mb-svd lights.mbs >svd.mbs
dim=$(mb-info -H svd.mbs | sed -n 's/^DIM=//p')
t-proj reps 64 $m 1 16 >reps.mbs
t-proj reps 64 128 1 16 >reps128.mbs
now() { date +%s.%N; }
t0=$(now); mb-proj -j 1 -r svd.mbs reps.mbs >/dev/null || exit 1; t1=$(now)
mb-proj -j 2 -r svd.mbs reps.mbs >/dev/null || exit 1; t2=$(now)
t-proj reps 64 12 2 >bases.mbs
mb-enlarge -t 72 -n 7,4,75 bases.mbs >refs.mbs
t3=$(now); mb-proj -j 1 -r svd.mbs bases.mbs refs.mbs >/dev/null || exit 1; t4=$(now)
nrefs=$(mb-info refs.mbs | awk '$1 == "records" { print $2 }')
sg=$(t-proj bench-sgemm $m 1024 "$dim" | awk '{ print $2 }')
t-proj bench-slice svd.mbs reps128.mbs >slice
awk -v a="$t0" -v b="$t1" -v c="$t2" -v sg="$sg" -v m=$m -v dim="$dim" \
	-v r0="$t3" -v r1="$t4" -v nr="$nrefs" '
	$1 == "get_ms_per_rep" { get = $2 }
	$1 == "slice_ms_per_rep" { slice = $2 }
	END {
		flops = 2 * m * 1024 * dim
		printf "proj_gflops %.3f\n", flops / (b - a) / 1e9
		printf "proj_sgemm_gflops %.1f\n", flops / sg / 1e9
		printf "proj_sgemm_ratio %.0f\n", (b - a) / sg
		printf "proj_prepare_ms_per_rep %.3f\n", get
		printf "proj_slice_ms_per_rep %.3f\n", slice
		printf "proj_j2_speedup %.2f\n", (b - a) / (c - b)
		printf "proj_refs_us_per_ref %.1f\n", (r1 - r0) / nr * 1e6
		printf "proj_refs_sgemm_ratio %.2f\n", (r1 - r0) / nr / (sg / m)
	}' slice
