# spearman.awk - Spearman's rank correlation of the first two columns:
# the Pearson correlation of their ranks, tied values given the mean of
# the ranks they span.  Lines where either column is not a finite number
# (nan, inf) are left out.  Prints the correlation and the pairs used;
# "nan 0" for fewer than two pairs or a column without spread.  POSIX awk
# (a heap sort, no asort).  Used by resid.sh; tests/mb-resid.test checks it.
#
#	awk -f spearman.awk pairs.txt
function finite(s) { return s ~ /^[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?$/ }
# heap sort of idx[1..n] by val[idx[]]
function sift(idx, val, lo, hi,    root, child, t) {
	root = lo
	while (2 * root <= hi) {
		child = 2 * root
		if (child < hi && val[idx[child]] < val[idx[child + 1]]) child++
		if (val[idx[root]] >= val[idx[child]]) return
		t = idx[root]; idx[root] = idx[child]; idx[child] = t
		root = child
	}
}
function hsort(idx, val, n,    i, t) {
	for (i = int(n / 2); i >= 1; i--) sift(idx, val, i, n)
	for (i = n; i > 1; i--) {
		t = idx[1]; idx[1] = idx[i]; idx[i] = t
		sift(idx, val, 1, i - 1)
	}
}
# rank[] of val[1..n], ties averaged
function ranks(val, rank, n,    idx, i, j, k, r) {
	for (i = 1; i <= n; i++) idx[i] = i
	hsort(idx, val, n)
	for (i = 1; i <= n; i = j + 1) {
		j = i
		while (j < n && val[idx[j + 1]] == val[idx[i]]) j++
		r = (i + j) / 2
		for (k = i; k <= j; k++) rank[idx[k]] = r
	}
}
finite($1) && finite($2) { n++; x[n] = $1 + 0; y[n] = $2 + 0 }
END {
	if (n < 2) { print "nan", n + 0; exit }
	ranks(x, rx, n); ranks(y, ry, n)
	m = (n + 1) / 2
	for (i = 1; i <= n; i++) {
		a = rx[i] - m; b = ry[i] - m
		sab += a * b; saa += a * a; sbb += b * b
	}
	if (saa == 0 || sbb == 0) { print "nan", n; exit }
	printf "%.4f %d\n", sab / sqrt(saa * sbb), n
}
