#!/bin/sh
# mb-report.sh - the report page of a material folder, report/index.html,
# written to standard output by mb.mk's `make report` (mb.mk(7)) from what
# the rules made: report.txt, the PNGs under report/, heldout/heldout.txt.
# One file, no external asset: pictures are relative links into report/, the
# style and the check are inline.  The check, run on load, counts pictures
# that did not load or lack a caption and marks <body> with data-images,
# data-broken and data-uncaptioned (tests/report-html.test reads them in a
# headless browser); a reader sees a warning line when a picture is missing.
# Environment: VIEW LIGHT ENV ERROR_RANGE DIFF_RANGE ERRMAP_BV EVAL_SAMPLES
# (the make variables) and MB_TOOLS (the tools' folder with its slash, or
# empty).
# With --meanings it prints instead the table of what each figure of
# report.txt means, "name|meaning|aim" a line (make demo reads it).
set -e
# name|meaning|aim (<x or >x on the first value, or empty)
meanings() {
	cat <<'EOF'
tau_g|how well the key lighting preserves distances between the representatives' BRDFs, over all pairs (sec. 3.5, mb-tau(1)); low: the key photos cannot tell materials apart|>0.9
tau_l|the same between near neighbours, which the weights use|>0.85
dim_mean|mean local dimension of the representatives' manifold (mb-dim(1))|
k_auto|neighbours per texel that mb-dim suggests (used with K = auto)|
k|neighbours per texel actually used|
loo_brdf_rel_l2|each representative rebuilt from the others, left out in turn: relative squared BRDF error without ground truth (mb-loo(1))|<0.1
loo_sum_weight|the sum weight of soft weights that mb-loo chose|
brdf_rel_l2|relative squared L2 error of the BRDF against the truth, mean over sampled texels (paper Fig. 10, mb-eval(1))|<0.1
brdf_rel_l2_median|the same, median texel|<0.1
brdf_rel_l2_p95|the same, 95th percentile texel|<0.3
normal_err_deg_median|angle between reconstructed and true normals, median texel, degrees|<5
normal_err_deg_p95|the same, 95th percentile|<15
tangent_err_deg_median|angle between tangents (as lines) of anisotropic texels, median, degrees|<10
tangent_err_deg_p95|the same, 95th percentile|<30
render_rel_rmse|relative RMS difference of the rendering near the mirror direction from the truth's|<0.1
key0_render_rel_rmse|key photo 0 against its reconstruction; key 0 was used in the fit, so this is a training error|<0.1
heldout_key|index of the key photo left out of the fit|
heldout_refit|1: a second reconstruction without it was made for the report; 0: the fit never used it (N below the photos taken)|
heldout_render_rel_rmse|the held-out photo against its reconstruction: relative RMS difference, a test error|<0.15
resid_median|estimated error without truth: each texel's keys re-rendered from the SVBRDF against the keys measured, median (mb-resid(1))|<0.1
resid_p90|the same, 90th percentile|<0.3
fit_brdf_rel_l2_median|how much of the SVBRDF the per-texel GGX fit keeps: its relative squared BRDF error, median texel (mb-fit(1))|<0.05
fit_brdf_rel_l2_p95|the same, 95th percentile|<0.2
EOF
}
if [ "${1:-}" = --meanings ]; then
	meanings
	exit 0
fi
t=${MB_TOOLS:-}
html() { sed 's/&/\&amp;/g; s/</\&lt;/g; s/>/\&gt;/g'; }
fig() { awk -v n="$1" '$1 == n { print $2; f = 1; exit } END { if (!f) print "" }' report.txt; }
have() { [ -s "report/$1" ]; }
# img FILE ALT: a picture of the page
img() { printf '<img src="%s" alt="%s">' "$1" "$2"; }
# bar KIND LO HI UNIT: a colour bar with its ends labelled
bar() {
	printf '<span class="bar"><span>%s</span>%s<span>%s</span> <span class="unit">%s</span></span>' \
		"$2" "$(img "bar-$1.png" "colour bar, $2 to $3")" "$3" "$4"
}
name=$(basename "$(pwd)" | html)
W=$(${t}mb-info -k WIDTH svbrdf/svbrdf.mbs 2>/dev/null || echo '?')
H=$(${t}mb-info -k HEIGHT svbrdf/svbrdf.mbs 2>/dev/null || echo '?')
M=$(${t}mb-info svbrdf/reps.mbs 2>/dev/null | awk '$1 == "records" { print $2 }')
LLE=$(${t}mb-info -k LLE svbrdf/svbrdf.mbs 2>/dev/null || :)
N=$(cat .mb/N 2>/dev/null || :)
j=$(fig heldout_key)
refit=$(fig heldout_refit)
truth=; [ -f eval.txt ] && truth=yes

cat <<EOF
<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>mb report: $name</title>
<style>
body { font: 15px/1.4 sans-serif; max-width: 72em; margin: 1em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; margin-top: 2em; }
figure { display: inline-block; vertical-align: top; margin: 0.5em 1em 1em 0; max-width: 100%; }
figure img { display: block; max-width: 100%; image-rendering: pixelated; }
figcaption { font-size: 0.9em; max-width: 40em; margin-top: 0.3em; }
.ndf figure { margin: 0.2em; } .ndf figcaption { text-align: center; }
.bar { display: inline-flex; align-items: center; gap: 0.4em; margin: 0.3em 0; }
.bar img { display: inline; height: 12px; width: 192px; }
.unit { color: #555; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
td.v { font-family: monospace; white-space: nowrap; }
.look { color: #a00; font-weight: bold; } .ok { color: #070; }
.warn { background: #fdd; padding: 0.5em; font-weight: bold; }
</style>
</head>
<body>
<h1>Reconstruction report: $name</h1>
<p>$W x $H texels, $M representatives, ${N:-all} key photos${LLE:+, weights $LLE}.
Figures are in <code>report.txt</code>, the images they come from (OpenEXR, linear)
in <code>svbrdf/</code>, <code>fit/</code> and <code>render/</code>.
Every picture is 8-bit sRGB, shown at its texels (texel rows left to right, the
first row at the top); pictures side by side share one exposure, set so that the
99th percentile of their luminance is white.</p>
<p>Contents: <a href="#figures">figures</a>, <a href="#heldout">held-out key photo</a>,
<a href="#renders">renderings</a>, <a href="#errors">error maps</a>,
<a href="#maps">maps</a>, <a href="#ndf">NDFs</a>, <a href="#tau">tau against N</a>.</p>

<h2 id="figures">Figures</h2>
<p>From <code>report.txt</code>. The aims are rules of thumb for a usable
reconstruction, not limits the tools enforce; a figure past its aim is marked.</p>
<table>
<tr><th>name</th><th>value</th><th>what it measures</th><th>aim</th></tr>
EOF

meanings >report/.meanings.tmp
awk -F'|' 'NR == FNR { m[$1] = $2; a[$1] = $3; next }
	{ n = $1; v = $2; rest = ""; for (i = 3; i <= NF; i++) rest = rest " " $i
	  mean = m[n]; aim = a[n]
	  if (n ~ /^tau_N_/) { mean = "tau_g and tau_l with the first " substr(n, 7) " key photos only"; aim = ">0.9" }
	  if (mean == "") mean = "(see the tool that wrote it)"
	  cls = ""; shown = aim
	  if (aim != "" && v ~ /^-?[0-9.e+-]+$/) {
		lim = substr(aim, 2) + 0; ok = substr(aim, 1, 1) == "<" ? v + 0 < lim : v + 0 > lim
		cls = ok ? "ok" : "look"; shown = (substr(aim, 1, 1) == "<" ? "below " : "above ") lim
	  }
	  printf "<tr><td><code>%s</code></td><td class=\"v %s\">%s%s</td><td>%s</td><td>%s</td></tr>\n", n, cls, v, rest, mean, shown
	}' FS='|' report/.meanings.tmp FS=' ' report.txt
rm -f report/.meanings.tmp
echo '</table>'
if [ -s tau-advice.txt ]; then
	printf '<p>Advice of mb-tau: %s</p>\n' "$(html <tau-advice.txt)"
fi

cat <<EOF

<h2 id="heldout">Held-out key photo</h2>
<figure>$(img heldout.png "held-out key photo $j and its reconstruction")
<figcaption>Key photo $j, which the fit did not use
($(if [ "$refit" = 1 ]; then echo "a second reconstruction from the other photos was made for this report"; else echo "the reconstruction used the first ${N:-} photos only"; fi)).
<b>Left:</b> the photo, rectified to texels (linear radiance, as the keys hold it).
<b>Right:</b> the reconstruction rendered from the photos' view o* under that photo's own light
(as recovered from the mirror ball, or the virtual key light).
One exposure for both. Relative RMS difference $(fig heldout_render_rel_rmse).</figcaption></figure>
<figure>$(img heldout-diff.png "difference of reconstruction and held-out photo")
<figcaption>Reconstruction minus photo, per texel, in luminance, as a fraction of the photo's
mean luminance: red where the reconstruction is brighter, blue where it is darker, white where
they agree.<br>$(bar diverging "-$DIFF_RANGE" "+$DIFF_RANGE" "of the mean luminance")</figcaption></figure>

<h2 id="renders">Renderings</h2>
<figure>$(img render.png "rendering near the mirror direction")
<figcaption>Near the mirror direction: view $VIEW (theta, phi in degrees; theta from the normal,
phi from the texel rows toward the columns), light $LIGHT (mb-render(1) -l; a disk of uniform
radiance, its centre near the view's mirror direction, where the highlights are).
<b>Left:</b> the reconstruction$(if [ -n "$truth" ]; then echo "; <b>right:</b> the ground truth, same light and exposure (relative RMS difference $(fig render_rel_rmse))"; fi).
Radiance in texture space (no foreshortening).</figcaption></figure>
EOF
if have env.png; then
	cat <<EOF
<figure>$(img env.png "rendering under the environment map")
<figcaption>Under the environment map <code>$(printf '%s' "$ENV" | html)</code>, view $VIEW.
<b>Left:</b> the reconstruction; <b>right:</b> its per-texel GGX fit (mb-fit(1)), what a
renderer given <code>make export</code> would show. One exposure for both.</figcaption></figure>
EOF
else
	echo '<p>No environment rendering: set ENV to a latitude-longitude map (mb.mk(7)).</p>'
fi

echo '<h2 id="errors">Error maps</h2>'
if have error.png; then
	cat <<EOF
<figure>$(img error.png "map of the BRDF error against the truth")
<figcaption>Relative squared BRDF error against the ground truth at every texel, on the coarser
BRDF vector $ERRMAP_BV (views, lights per side); the figures above use $EVAL_SAMPLES sampled texels
at the full vector. Dark: small error; bright: large.<br>$(bar heat 0 "$ERROR_RANGE+" "relative squared error")</figcaption></figure>
EOF
fi
cat <<EOF
<figure>$(img resid.png "key residual map")
<figcaption>Key residual (mb-resid(1)): the error estimated without ground truth, each texel's
keys re-rendered from the SVBRDF against the keys measured, on the scale of the error map.
<br>$(bar heat 0 "$ERROR_RANGE+" "relative squared error")</figcaption></figure>

<h2 id="maps">Maps</h2>
<figure>$(img diffuse.png "diffuse albedo map")
<figcaption>Diffuse albedo rho_d of the reconstruction (svbrdf/diffuse.exr), exposed to its 99th percentile.</figcaption></figure>
<figure>$(img specular.png "specular map")
<figcaption>Specular colour c_s of the reconstruction (svbrdf/specular.exr), exposed to its 99th percentile.</figcaption></figure>
<figure>$(img alpha.png "GGX roughness map")
<figcaption>Roughness of the per-texel GGX fit, alpha along the fit's tangent
(fit/alpha.exr, channel ax).<br>$(bar heat 0 1 "GGX alpha")</figcaption></figure>
<figure>$(img fit-normal.png "normal map")
<figcaption>Normal of the fit (fit/normal.exr): x, y, z in [-1, 1] as R, G, B at (v + 1) / 2;
an untilted normal is (128, 128, 255), light blue.</figcaption></figure>
<figure>$(img fit-tangent.png "tangent map")
<figcaption>Tangent of the fit (fit/tangent.exr), the direction of alpha x, coded as the normal.</figcaption></figure>
EOF
if have normal-tangent.png; then
	cat <<EOF
<figure>$(img normal-tangent.png "normal and tangent maps of the enlarged reconstruction")
<figcaption><b>Left:</b> normal, <b>right:</b> tangent of the enlarged reconstruction
(svbrdf/normal.exr, tangent.exr), coded as the fit's.</figcaption></figure>
EOF
fi

cat <<EOF

<h2 id="ndf">NDFs of the representatives</h2>
<p>Sixteen representatives spread over the table (index in svbrdf/reps.mbs under each).
Each square is the NDF over the hemisphere of half vectors, Shirley-Chiu mapped (mbrep(5)):
u (toward the texel rows' x) left to right, v (y) top to bottom, the centre the normal, the
border the horizon. Grey log scale over 4 decades below each table's own peak (white).</p>
<div class="ndf">
EOF
while read -r k f; do
	printf '<figure>%s<figcaption>rep %s</figcaption></figure>\n' "$(img "${f#report/}" "NDF of representative $k")" "$k"
done <report/ndf.txt
echo '</div>'

echo '<h2 id="tau">tau against N</h2>'
if have tau-N.png; then
	cat <<EOF
<figure>$(img tau-N.png "tau against the number of key photos")
<figcaption>Distance preservation tau_g (all pairs) and tau_l (near neighbours) of the key
lighting with the first N key photos only: where the curves flatten, more photos add little.
Dashed lines: the aims, 0.9 and 0.85.</figcaption></figure>
EOF
else
	echo '<table><tr><th>N</th><th>tau_g</th><th>tau_l</th></tr>'
	awk '!/^#/ { printf "<tr><td>%s</td><td>%s</td><td>%s</td></tr>\n", $1, $2, $3 }' tau-N.txt
	echo '</table>'
fi

cat <<'EOF'

<script>
/* marks the page with its pictures: how many, how many did not load, how
 * many lack a caption; and says so when one is missing */
window.addEventListener('load', function () {
	var imgs = document.images, broken = 0, bare = 0;
	for (var i = 0; i < imgs.length; i++) {
		var im = imgs[i], f = im.closest('figure'), c = f && f.querySelector('figcaption');
		if (!im.complete || im.naturalWidth === 0) { broken++; im.setAttribute('data-broken', '1'); }
		if (!c || !c.textContent.trim()) bare++;
	}
	var b = document.body;
	b.setAttribute('data-images', imgs.length);
	b.setAttribute('data-broken', broken);
	b.setAttribute('data-uncaptioned', bare);
	if (broken) {
		var p = document.createElement('p');
		p.className = 'warn';
		p.textContent = broken + ' picture(s) did not load: run make report again.';
		b.insertBefore(p, b.firstChild);
	}
});
</script>
</body>
</html>
EOF
