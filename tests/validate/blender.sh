# mb-export's glTF in Blender (issue 16): the stock glTF importer of
# Blender (Debian package blender, in GNUmakefile's DEBS_VALIDATE) reads the
# export of a fit, Cycles renders it, and the image is compared with
# mb-render -f of the same fit and with mb-render of the full SVBRDF, under
# the same directional light and orthographic view.
#
# Material: mb-synth -m smooth at SIZE x SIZE, M = 100 representatives,
# N = 50 key lights (disk 0.4 pi plus the Royal Esplanade map), mb's default
# reconstruction (as tests/validate/fit.sh), then mb-fit.  smooth because
# its fit is isotropic to rounding (alpha's ax = ay to 1e-7 on every texel)
# with flat normals, a grey dielectric lobe (n = 1.5, spec 0.50 to 0.52) and
# roughness 0.03 to 0.6: Blender 3.4's importer drops
# KHR_materials_anisotropy, and here nothing depends on it.  The export is
# mb-export -f gltf -b 16 (16-bit PNGs: 8-bit normals alone would tilt a
# flat normal by 0.2 degrees).
#
# Light point:45,0 of irradiance 1 (a sun of strength 1 W/m^2, angle 0);
# views mirror 45,180 (the light's mirror direction: the highlights) and
# grazing 72,180.  Blender renders WIDTH pixels across the quad and
# ceil(WIDTH cos theta) along the foreshortened axis (x), the ortho scale
# fitted to the quad; mb-render's texture-space images are box-resampled
# onto the same pixels exactly (blender.py resample).  WIDTH defaults to
# SIZE, one pixel a texel across, mb-render's own resolution: finer pixels
# see the inside of texels, where Blender interpolates the textures (the
# export's sampler is bilinear) and mb-render has one value.  Cycles: CPU,
# SAMPLES samples a pixel, no adaptive sampling, no denoising, seed 0, box
# pixel filter of width 1, no bounces (a lone quad under a black world
# receives no indirect light), no clamping, view transform Standard, look
# None, exposure 0, gamma 1, 32-bit float EXR (linear).  A sun of angle 0
# is a delta light, so the samples only jitter the point in the pixel: 32
# instead of 128 moves the figures by under 0.004.  blender.py sets nothing
# in the imported material, except in the diagnostics below.
#
# Figures, per view (suffix _mirror, _grazing):
#   export_blender_rel_rmse          Blender against mb-render -f of the fit
#   export_blender_vs_svbrdf_rel_rmse  Blender against mb-render of the SVBRDF
#   export_fit_vs_svbrdf_rel_rmse    mb-render -f against the SVBRDF (what
#                                    the fit itself loses, for scale)
# and, as diagnostics, what each part of the way costs:
#   export_blender_diffuse_rel_rmse  the diffuse alone: the imported material
#                                    with its Specular input set to 0
#                                    against the fit with spec 0
#   export_blender_specular_rel_rmse the specular alone: the export of the
#                                    fit with base 0, against mb-render -f of
#                                    that fit
#   export_blender_specular_unit_rel_rmse  the same with spec 1
#   export_blender_diffuse_nearest_rel_rmse, _specular_unit_nearest_
#                                    the same two with the imported textures
#                                    sampled Closest (one value a texel)
# (mb-render(1)'s rel_rmse: sqrt(sum (a-b)^2 / sum b^2), mb-render the b).
#
# What they showed (SIZE 64, WIDTH 64, SAMPLES 128, Blender 3.4.1): the
# main figure is 0.88 at the mirror view and 0.19 at grazing, because
# Blender 3.4's importer (io_scene_gltf2, blender/imp/
# gltf2_blender_KHR_materials_specular.py) sets the Principled BSDF's
# Specular to lum(specularColor) F0(ior) / 0.08 and sends specularFactor
# and specularTexture's alpha (the fit's spec, 0.50 to 0.52 here) only to
# its inert "glTF Material Output" group: the highlight comes out 1/spec,
# twice, as bright (specular 0.93 and 0.96; specular_unit 0.035 and
# 0.011).  With spec 1 and Closest textures Blender's GGX (single
# scattering, as imported), Smith and Fresnel match mb-render -f's to
# 0.002: nothing else in the lobe differs; bilinear textures cost the rest
# of specular_unit.  The diffuse is Principled's (Disney's
# (1 - F_L/2)(1 - F_V/2) darkening plus its retro-reflection: 5% low at 72
# degrees, 0.051 with Closest textures too), not Lambert's.  Geometry:
# the diffuse diagnostic against mb-render's image mirrored in x, in y or
# both is 0.68 to 0.71 instead of 0.005 (mirror view), and a base colour
# black on texels x < 16, y < 8 alone comes out in Blender's image at the
# bottom left (texel row 0 down, column 0 left: the camera's right is +x,
# its up +y), as blender.py says.
#
# One PNG a view under tests/out/validate/blender/ (VIEW.png: Blender left,
# mb-render -f right, one exposure, both as the camera sees them: row 0 at
# the bottom).  MB_VALIDATE_BLENDER_SIZE (64), _WIDTH (SIZE) and _SAMPLES
# (128) change that.
set -eu
size=${MB_VALIDATE_BLENDER_SIZE:-64}
width=${MB_VALIDATE_BLENDER_WIDTH:-$size}
samples=${MB_VALIDATE_BLENDER_SAMPLES:-128}
light=45,0
views="mirror:45,180 grazing:72,180"
env=$TOP/tests/data/royal_esplanade_1k.hdr
py=$TOP/tests/validate/blender.py
fig() { awk -v n="$1" '$1 == n { print $2 }' "$2"; }

if ! command -v blender >/dev/null 2>&1; then
	echo "blender.sh: blender not found: install the Debian package blender" \
		"(make validate installs DEBS_VALIDATE)" >&2
	exit 1
fi
bl() {
	blender -b --factory-startup --python-exit-code 1 -P "$py" -- "$@" >bl.log 2>&1 || {
		cat bl.log >>blender.log
		# blender.py's own message when it has one, else Blender's last lines
		grep '^blender.py: ' bl.log >&2 || tail -5 bl.log >&2
		echo "blender.sh: blender.py $1 failed (blender.log)" >&2
		exit 1
	}
	cat bl.log >>blender.log
}

m=smooth
mb-synth -m $m -W "$size" -H "$size" -M 100 -N 50 -e "$env" -o $m 2>>warnings
mb-svd $m/lights.mbs >$m.svd 2>>warnings
mb-proj -r $m.svd $m/reps.mbs >$m.match
mb-loo $m.match $m/reps.mbs >$m.loo
mb-proj $m.svd $m/keys.mbs | mb-knn $m.match |
	mb-lle -m soft -s "$(fig loo_sum_weight $m.loo)" $m.match |
	mb-maps -o sv $m/reps.mbs $m.match 2>>warnings
mb-fit -o fit.mbs sv/reps.mbs sv/svbrdf.mbs

# the variants of the fit: base 0 (specular alone), base 0 with spec 1, and
# spec 0 (mb-render's diffuse alone) (fields of mbfit(5): base 1-3, spec 4-6)
variant() { # awk-program out.mbs
	mb-cat -t fit.mbs | awk "d { $1 } /^\$/ { d = 1 } 1" | mb-cat -T >"$2"
}
variant '$1 = $2 = $3 = 0' fit_spec.mbs
variant '$1 = $2 = $3 = 0; $4 = $5 = $6 = 1' fit_unit.mbs
variant '$4 = $5 = $6 = 0' fit_diffuse.mbs
for f in fit fit_spec fit_unit; do
	mb-export -f gltf -b 16 -o $f.gltf $f.mbs
done

rel() { mb-eval -i "$1" "$2" | awk '$1 == "render_rel_rmse" { print $2 }'; }
for v in $views; do
	name=${v%%:*} view=${v#*:}
	for f in fit fit_spec fit_unit fit_diffuse; do
		mb-render -v "$view" -l point:$light -E 1 -o $f.$name.tex.exr -f $f.mbs
		bl resample $f.$name.tex.exr $f.$name.exr "$view" "$width"
	done
	mb-render -v "$view" -l point:$light -E 1 -o sv.$name.tex.exr sv/reps.mbs sv/svbrdf.mbs
	bl resample sv.$name.tex.exr sv.$name.exr "$view" "$width"
	for f in fit fit_spec fit_unit; do
		bl render $f.gltf/material.gltf blender.$f.$name.exr "$view" "$light" 1 \
			"$width" "$samples"
	done
	bl render fit.gltf/material.gltf blender.fit_diffuse.$name.exr "$view" "$light" 1 \
		"$width" "$samples" nospecular
	bl render fit.gltf/material.gltf blender.fit_diffuse_nearest.$name.exr "$view" "$light" 1 \
		"$width" "$samples" nospecular nearest
	bl render fit_unit.gltf/material.gltf blender.fit_unit_nearest.$name.exr "$view" \
		"$light" 1 "$width" "$samples" nearest
	echo "export_blender_rel_rmse_$name $(rel blender.fit.$name.exr fit.$name.exr)"
	echo "export_blender_vs_svbrdf_rel_rmse_$name $(rel blender.fit.$name.exr sv.$name.exr)"
	echo "export_fit_vs_svbrdf_rel_rmse_$name $(rel fit.$name.exr sv.$name.exr)"
	echo "export_blender_diffuse_rel_rmse_$name" \
		"$(rel blender.fit_diffuse.$name.exr fit_diffuse.$name.exr)"
	echo "export_blender_specular_rel_rmse_$name" \
		"$(rel blender.fit_spec.$name.exr fit_spec.$name.exr)"
	echo "export_blender_specular_unit_rel_rmse_$name" \
		"$(rel blender.fit_unit.$name.exr fit_unit.$name.exr)"
	echo "export_blender_diffuse_nearest_rel_rmse_$name" \
		"$(rel blender.fit_diffuse_nearest.$name.exr fit_diffuse.$name.exr)"
	echo "export_blender_specular_unit_nearest_rel_rmse_$name" \
		"$(rel blender.fit_unit_nearest.$name.exr fit_unit.$name.exr)"
	bl png $name.png blender.fit.$name.exr fit.$name.exr
done
