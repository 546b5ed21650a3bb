# tests/hdr-curve.awk - used by tests/mb-hdr.test and tests/validate/hdr.sh
# curve.awk -v gammas=a,b,c resp.txt: a recovered response against z^gamma
# per channel, each up to its value at the middle level
BEGIN { n = split(gammas, gam, ",") }
/^#/ || /=/ { if ($0 ~ /^LEVELS=/) L = substr($0, 8) + 0; next }
{ for (c = 1; c < NF; c++) g[c, $1] = $(c + 1); nc = NF - 1 }
END {
	mid = int(L / 2); worst = 0; minstep = 1e9; flat = 0
	for (c = 1; c <= nc; c++) {
		gm = gam[c <= n ? c : 1]
		for (k = 1; k < L; k++) {
			s = g[c, k] - g[c, k - 1]; if (s < minstep) minstep = s
			z = k / (L - 1)
			if (z < 0.05 || z > 0.95) continue
			e = (g[c, k] - g[c, mid]) - gm * (log(z) - log(mid / (L - 1)))
			if (e < 0) e = -e; if (e > worst) worst = e
			if (s < 0.25 * gm * log(k / (k - 1))) flat++
		}
		if (c == 1 || g[c, mid] > mx) mx = g[c, mid]; if (c == 1 || g[c, mid] < mn) mn = g[c, mid]
		if (c == 1 || g[c, L - 1] > top) top = g[c, L - 1]
	}
	printf "curve_max_ln_err %.4f\ncurve_mid_spread %.3g\ncurve_top %.3g\ncurve_min_step %.3g\ncurve_flat_steps %d\n", worst, mx - mn, top, minstep, flat
}
