# mb.mk - make rules for reconstructing a material with mb.
#
# A material is a folder with its captures and a Makefile of a few lines:
#
#	N = 50
#	include /usr/local/share/mb/mb.mk
#
# What a material provides, the variables it may set and the targets are
# described in mb.mk(7) (man/mb.mk.7); a change here changes that page.

# The variables a material may set (mb.mk(7)).  Any other that the
# material's Makefile or the command line sets before this file is read is
# most likely a misspelling: make would ignore it, so it is named here with
# the nearest of these (edit distance, awk below).
mb_known := CAPTURES K N ENLARGE CULL RESOLUTION RECTIFY VIEW_TRANSPORT ERRMAP_BV POSE NDF \
	LLE SUM_WEIGHT KNN VIEW LIGHT PREVIEW TAU_N MB_SYNTH EXPORT MB_TOOLS GRAB MB_OWN \
	EVAL_SAMPLES ERROR_RANGE DIFF_RANGE ENV TILES RUN
# (command-line variables only in a make that is not a sub-make: a parent
# make passes its own command line down)
mb_set := $(foreach v,$(.VARIABLES),$(if $(filter file $(if $(filter 0,$(MAKELEVEL)),command%),$(origin $(v))),$(v)))
mb_unknown := $(filter-out $(mb_known) $(MB_OWN) MAKEFILE_LIST MAKEFLAGS MFLAGS GNUMAKEFLAGS MAKEFILES CURDIR SHELL VPATH .% mb_known,$(mb_set))
ifneq ($(mb_unknown),)
$(foreach v,$(mb_unknown),$(warning $(v) is set, but mb.mk(7) has no such variable$(shell \
	echo '$(mb_known)' | tr ' ' '\n' | awk -v u='$(v)' ' \
	function d(a, b,   i, j, m, n, c, x, y, z, r) { m = length(a); n = length(b); \
		for (j = 0; j <= n; j++) r[0, j] = j; \
		for (i = 1; i <= m; i++) { r[i, 0] = i; for (j = 1; j <= n; j++) { \
			c = substr(a, i, 1) != substr(b, j, 1); x = r[i - 1, j] + 1; y = r[i, j - 1] + 1; \
			z = r[i - 1, j - 1] + c; r[i, j] = (x < y ? (x < z ? x : z) : (y < z ? y : z)) } } \
		return r[m, n] } \
	{ e = d(u, $$0); if (best == "" || e < be) { best = $$0; be = e } } \
	END { if (be <= 3 && be < length(u)) printf ": did you mean %s?", best }') \
	(list a material's own variables in MB_OWN)))
endif

CAPTURES   ?= captures
K          ?=
N          ?=
ENLARGE    ?=
CULL       ?=
RESOLUTION ?= 256
RECTIFY    ?= solve
VIEW_TRANSPORT ?= yes
ERRMAP_BV  ?= 4,8
POSE       ?=
NDF        ?=
LLE        ?= soft
SUM_WEIGHT ?= auto
KNN        ?=
VIEW       ?= 30,120
LIGHT      ?= disk:35,290,10
ENV        ?=
EVAL_SAMPLES ?= 1024
ERROR_RANGE ?= 0.2
DIFF_RANGE ?= 0.25
PREVIEW    ?= 256
TAU_N      ?=
MB_SYNTH   ?=
EXPORT     ?=
MB_TOOLS   ?=
TILES      ?=
RUN        ?=

# this file's folder, where mb-report.sh is (read before any include)
MB_MK_DIR := $(dir $(lastword $(MAKEFILE_LIST)))
mb_ := $(if $(MB_TOOLS),$(abspath $(MB_TOOLS))/,)
C := $(CAPTURES)

.DELETE_ON_ERROR:

# A stage that a tool writes on its standard output goes to $@.tmp, renamed
# to $@ once complete.  $(mb_tmp) before the command makes the recipe's
# shell remove $@.tmp however it ends: the tool failed, or make was stopped
# (SIGINT, SIGTERM, SIGHUP; make passes SIGTERM to the shell, which lets the
# running tool end first).  A tool that names its own output (-o) removes
# its temporary file itself on those signals, and is exec'd where a shell
# would stand between it and make.  Only SIGKILL leaves a $@.tmp: the rule's
# next run overwrites it.
mb_tmp = trap 'rm -f $@.tmp' EXIT; trap 'exit 129' HUP; trap 'exit 130' INT; trap 'exit 143' TERM;
.PHONY: all report pictures clean-mb probe fit export
# a plain `make` reconstructs; grabbing from the device is only ever the
# explicit `make probe` (probe comes first below, and was the default)
.DEFAULT_GOAL := all

# Capturing phase 1 from the device itself: `make probe GRAB='-d /dev/video0
# -l /dev/ttyACM0 -n 200'` runs mb-grab (sustained mode: move the probe
# slowly over the sample) into $(C)/frames.mbs, written under a temporary
# name and kept only when mb-grab ends well; the next `make` fits it.
probe:
	@mkdir -p $(C)
	trap 'rm -f $(C)/frames.mbs.tmp' EXIT; trap 'exit 143' TERM; trap 'exit 130' INT; trap 'exit 129' HUP; \
	$(mb_)mb-grab $(GRAB) >$(C)/frames.mbs.tmp && mv $(C)/frames.mbs.tmp $(C)/frames.mbs

all: svbrdf/svbrdf.mbs

# Options as prerequisites: .mb/NAME holds a variable's value and is
# rewritten (so made newer) only when the value changes.  It is done while
# the makefile is read, not by a rule, so an up-to-date material stays
# quiet under make -q and make -n.  Those two write nothing: a changed value
# makes its stamp depend on a phony target instead, so that they still show
# (or report) what the change would rebuild.
mb_dry := $(findstring n,$(firstword -$(MAKEFLAGS)))$(findstring q,$(firstword -$(MAKEFLAGS)))
mb_opt = $(shell v='$(subst ','\'',$(strip $(2)))'; \
	if [ -f .mb/$(1) ] && [ "$$(cat .mb/$(1))" = "$$v" ]; then :; \
	elif [ -n '$(mb_dry)' ]; then echo $(1); \
	else mkdir -p .mb && printf '%s\n' "$$v" >.mb/$(1); fi)
ifeq ($(filter clean-mb,$(MAKECMDGOALS)),)
mb_changed := $(call mb_opt,K,$(K)) $(call mb_opt,N,$(N)) $(call mb_opt,ENLARGE,$(ENLARGE) / $(CULL)) \
	$(call mb_opt,RESOLUTION,$(RESOLUTION)) $(call mb_opt,POSE,$(POSE)) $(call mb_opt,NDF,$(NDF)) \
	$(call mb_opt,LLE,$(LLE) $(SUM_WEIGHT)) $(call mb_opt,KNN,$(KNN)) $(call mb_opt,TAU_N,$(TAU_N)) \
	$(call mb_opt,RENDER,$(VIEW) $(LIGHT) $(PREVIEW)) $(call mb_opt,RECTIFY,$(RECTIFY)) \
	$(call mb_opt,VIEW_TRANSPORT,$(VIEW_TRANSPORT)) $(call mb_opt,ERRMAP_BV,$(ERRMAP_BV)) \
	$(call mb_opt,ENV,$(ENV)) $(call mb_opt,EVAL_SAMPLES,$(EVAL_SAMPLES)) $(call mb_opt,TILES,$(TILES))
$(foreach s,$(strip $(mb_changed)),$(eval .mb/$(s): mb-option-changed))
endif
.PHONY: mb-option-changed
mb-option-changed:
.mb/%: ;

# ---- the captures ----

# A virtual material: mb-synth writes all four captures at once.
ifneq ($(MB_SYNTH),)
$(C)/truth.mbs $(C)/reps.mbs $(C)/lights.mbs $(C)/keys.mbs &:
	$(mb_)mb-synth $(MB_SYNTH) -o $(C)
endif
HAVE_TRUTH := $(if $(or $(MB_SYNTH),$(wildcard $(C)/truth.mbs)),yes,)

# A capture that is missing and that no rule makes: say what needs it and
# what provides it (the rule is never used for a capture that exists).
$(C)/%:
	@f='$*'; case $$f in \
	reps.mbs) w='the representatives: provide $(C)/reps.mbs, or $(C)/frames.mbs and $(C)/device.cal (make probe), or set MB_SYNTH' ;; \
	lights.mbs | keys.mbs) w='the key lights and keys: provide $(C)/photos.txt (the key photos), or $(C)/lights.mbs and $(C)/keys.mbs, or set MB_SYNTH' ;; \
	camera.txt) w='the camera of the key photos: set POSE (mb-pose options) or provide $(C)/camera.txt' ;; \
	device.cal) w='the calibration of the probe that took $(C)/frames.mbs (mbdevice(5))' ;; \
	*) w='a file that $(C)/photos.txt names' ;; \
	esac; echo "mb.mk: $(C)/$$f is missing: $$w; see mb.mk(7)" >&2; exit 1

# Representatives from the probe (sec. 4.1): frames merged to HDR per point
# and LED, reflectance slices (eq. 18, the hole filled), then the microfacet
# fit with a tabulated NDF (eq. 19-21).
ifneq ($(and $(wildcard $(C)/frames.mbs),$(if $(MB_SYNTH),,yes)),)
REPS := reps.mbs
probe-hdr.mbs: $(C)/frames.mbs
	$(mb_tmp) $(mb_)mb-hdr $(C)/frames.mbs >$@.tmp && mv $@.tmp $@
slices.mbs: probe-hdr.mbs $(C)/device.cal
	$(mb_tmp) $(mb_)mb-refl -c $(C)/device.cal probe-hdr.mbs >$@.tmp && mv $@.tmp $@
reps.mbs: slices.mbs .mb/NDF
	$(mb_tmp) $(mb_)mb-ndf $(NDF) slices.mbs >$@.tmp && mv $@.tmp $@
else
REPS := $(C)/reps.mbs
endif

# Keys and lights from the key photos (sec. 4.2): each bracket to an HDR
# photo, the camera's pose from the clicked corners, the lights from the
# mirror ball, the keys from the rectified photos.  photos.mk names one
# target per photo, so that a changed bracket rebuilds only its own photo
# before the lights and keys.
ifneq ($(and $(wildcard $(C)/photos.txt),$(if $(MB_SYNTH),,yes)),)
LIGHTS_SRC := lights.mbs
KEYS_SRC := keys.mbs
RESPONSE := $(wildcard $(C)/response.txt)
# photos.mk: a target per photo whose recipe is $(call mb_hdr,bracket)
# (file names relative to $(C), a comma as $(comma)), so that how a photo
# is merged is read from this file at each run
photos.mk: $(C)/photos.txt
	$(mb_tmp) awk -v c='$(C)' \
	  'NF { n = sprintf("hdr/photo-%03d.exr", j++); all = all " " n; deps = ""; b = ""; \
	        for (i = 1; i <= NF; i++) { deps = deps " " c "/" $$i; f = $$i; \
	          gsub(/\$$/, "$$$$", f); gsub(/,/, "$$(comma)", f); b = b (i > 1 ? " " : "") f } \
	        print n ":" deps " $(RESPONSE)"; \
	        print "\t@mkdir -p hdr"; \
	        print "\t$$(call mb_hdr," b ")" } \
	   END { print "HDR_PHOTOS :=" all }' $(C)/photos.txt >$@.tmp && mv $@.tmp $@
include photos.mk

# One photo's bracket $(1) merged into $@, started through $(RUN) as a tile
# is (or sh -c without it): the bracket (and response.txt) goes to the node
# on standard input as a tar stream, unpacked into a temporary folder there,
# and the EXR comes back on standard output, so no shared folder is assumed.
# The same command runs in the same kind of folder either way, so the EXR's
# history (its command line) and every byte are the same with RUN or
# without.
mb_hdr = $(mb_tmp) tar cf - $(if $(RESPONSE),-C $(dir $(abspath $(RESPONSE))) $(notdir $(RESPONSE))) \
	  -C $(abspath $(C)) $(1) | \
	$(or $(RUN),sh -c) 'set -e; d=$$(mktemp -d); trap "rm -rf $$d" EXIT; trap "exit 129" HUP; trap "exit 130" INT; \
	  trap "exit 143" TERM; tar xf - -C $$d; cd $$d; \
	  $(mb_)mb-hdr $(if $(RESPONSE),-r $(notdir $(RESPONSE))) -o photo.exr $(1); cat photo.exr' \
	>$@.tmp && mv $@.tmp $@

hdr.list: photos.mk
	$(mb_tmp) printf '%s\n' $(HDR_PHOTOS) >$@.tmp && mv $@.tmp $@

ifneq ($(strip $(POSE)),)
camera.txt: .mb/POSE
	trap 'rm -f pose.txt.tmp' EXIT; trap 'exit 129' HUP; trap 'exit 130' INT; trap 'exit 143' TERM; \
	$(mb_)mb-pose $(POSE) -o $@ >pose.txt.tmp && mv pose.txt.tmp pose.txt
CAMERA := camera.txt
else
CAMERA := $(C)/camera.txt
endif

lights.mbs: $(CAMERA) hdr.list $(HDR_PHOTOS)
	$(mb_)mb-probe -C $(CAMERA) -E hdr.list -o $@

keys.mbs: $(CAMERA) hdr.list $(HDR_PHOTOS) lights.mbs .mb/RESOLUTION .mb/RECTIFY
	$(mb_)mb-keys -m $(RECTIFY) -C $(CAMERA) -W $(word 1,$(subst $(comma), ,$(RESOLUTION))) \
	  -H $(lastword $(subst $(comma), ,$(RESOLUTION))) -L lights.mbs -E hdr.list -o $@
# each texel's key was seen from its own view: carried to o*, where the
# matching vectors are made, by mb-proj -C (VIEW_TRANSPORT = no: the
# paper's constant o*)
UKEYS_VIEW := $(if $(filter no,$(VIEW_TRANSPORT)),,-C $(CAMERA))
else
LIGHTS_SRC := $(C)/lights.mbs
KEYS_SRC := $(C)/keys.mbs
UKEYS_VIEW :=
endif
comma := ,

# The first N keys only: the first N lights, and the first 3N key values
# (RGB per light) of every texel.
ifneq ($(strip $(N)),)
LIGHTS := lights-$(N).mbs
KEYS := keys-$(N).mbs
$(LIGHTS): $(LIGHTS_SRC)
	$(mb_tmp) $(mb_)mb-cat -r 0:$(N) -k N=$(N) $(LIGHTS_SRC) >$@.tmp && mv $@.tmp $@
$(KEYS): $(KEYS_SRC)
	$(mb_tmp) $(mb_)mb-cat -f 'key[0:$(shell echo $$((3 * $(N))))]=key' -k N=$(N) $(KEYS_SRC) >$@.tmp && mv $@.tmp $@
else
LIGHTS := $(LIGHTS_SRC)
KEYS := $(KEYS_SRC)
endif

# ---- bootstrapping (sec. 3) ----

# R of the key lighting and its SVD (eq. 4, 8)
svd.mbs: $(LIGHTS)
	$(mb_tmp) $(mb_)mb-svd $(LIGHTS) >$@.tmp && mv $@.tmp $@

# uniform matching vectors of the representatives (eq. 10); enlarged, of
# their references (sec. 3.4), culled in the same pipe: the references of a
# large enlargement are never worth keeping unculled on disk
ifneq ($(strip $(ENLARGE)),)
refs.mbs: $(REPS) .mb/ENLARGE
	$(mb_tmp) $(mb_)mb-enlarge $(ENLARGE) $(REPS) >$@.tmp && mv $@.tmp $@
match.mbs: svd.mbs $(REPS) refs.mbs
	$(mb_tmp) $(mb_)mb-proj -r svd.mbs $(REPS) refs.mbs | $(mb_)mb-cull $(CULL) >$@.tmp && mv $@.tmp $@
else
match.mbs: svd.mbs $(REPS)
	$(mb_tmp) $(mb_)mb-proj -r svd.mbs $(REPS) >$@.tmp && mv $@.tmp $@
endif

# uniform keys (eq. 9), carried to o* when they come from photos
ifneq ($(UKEYS_VIEW),)
ukeys.mbs: svd.mbs $(KEYS) $(REPS) $(CAMERA) .mb/VIEW_TRANSPORT
	$(mb_tmp) $(mb_)mb-proj $(UKEYS_VIEW) svd.mbs $(REPS) <$(KEYS) >$@.tmp && mv $@.tmp $@
else
ukeys.mbs: svd.mbs $(KEYS)
	$(mb_tmp) $(mb_)mb-proj svd.mbs <$(KEYS) >$@.tmp && mv $@.tmp $@
endif

# local dimensionality and the k it suggests (sec. 3.3)
dim.txt: $(REPS)
	$(mb_tmp) $(mb_)mb-dim $(REPS) >$@.tmp && mv $@.tmp $@

# neighbours in the uniform key space (k: K, mb-dim's for auto, else
# mb-knn's default), then weights (eq. 11-12, soft, convex ...)
KNN_ARGS = $(if $(filter auto,$(K)),-k $$(awk '$$1 == "k_auto" { print $$2 }' dim.txt),$(if $(K),-k $(K))) $(KNN)
KNN_NEEDS = match.mbs .mb/K .mb/KNN $(if $(filter auto,$(K)),dim.txt)
ifeq ($(strip $(TILES)),)
nbrs.mbs: ukeys.mbs $(KNN_NEEDS)
	$(mb_tmp) $(mb_)mb-knn $(KNN_ARGS) match.mbs <ukeys.mbs >$@.tmp && mv $@.tmp $@

k.txt: nbrs.mbs
	$(mb_tmp) $(mb_)mb-info -k K nbrs.mbs >$@.tmp && mv $@.tmp $@
else
# tiles find no neighbours before their weights: k from the table's size
k.txt: $(KNN_NEEDS)
	$(mb_tmp) $(mb_)mb-knn -n $(KNN_ARGS) match.mbs >$@.tmp && mv $@.tmp $@
endif

# the reconstruction tried on the representatives themselves, each left out
# in turn (mb-loo(1)): an error estimate without ground truth, and the sum
# weight of soft
loo.txt: match.mbs $(REPS) k.txt
	$(mb_tmp) $(mb_)mb-loo -k $$(cat k.txt) match.mbs $(REPS) >$@.tmp && mv $@.tmp $@

LOO_SUM := $(and $(filter soft,$(LLE)),$(filter auto,$(SUM_WEIGHT)),$(if $(strip $(ENLARGE)),,yes))
LLE_ARGS = -m $(LLE) $(if $(LOO_SUM),-s $$(awk '$$1 == "loo_sum_weight" { print $$2 }' loo.txt),$(if $(filter-out auto,$(SUM_WEIGHT)),$(if $(filter soft,$(LLE)),-s $(SUM_WEIGHT))))
LLE_NEEDS = match.mbs .mb/LLE $(if $(LOO_SUM),loo.txt)
ifeq ($(strip $(TILES)),)
weights.mbs: nbrs.mbs $(LLE_NEEDS)
	$(mb_tmp) $(mb_)mb-lle $(LLE_ARGS) match.mbs <nbrs.mbs >$@.tmp && mv $@.tmp $@

# the SVBRDF: streams and EXRs (mbsvbrdf(5)); with ENLARGE also the normal
# and tangent maps
svbrdf/svbrdf.mbs: weights.mbs match.mbs $(REPS)
	$(mb_)mb-maps -o svbrdf $(REPS) match.mbs <weights.mbs
else
# Tiles (mb.mk(7), TILES and RUN): band i of the keys' rows (mb-tile(1))
# goes through the same tools, with the same arguments, as the whole would,
# each band a target of its own started through $(RUN): its band on
# standard input, its weights on standard output, written here under
# $@.tmp and renamed once whole (a band left by an earlier run under
# another TILES is removed first, so a failed tile leaves nothing).  The
# keys are cut before mb-proj, which works texel by texel, unless it
# carries each texel's view (-C), which needs the whole grid: then after
# it.  mb-tile -j puts the bands back into the stream the untiled build's
# weights.mbs holds, byte for byte, for mb-maps; so every output is the
# untiled build's.
ifeq ($(shell echo '$(strip $(TILES))' | grep -Ex '[1-9][0-9]{0,5}'),)
$(error TILES = $(TILES): expected a number of tiles, 1 or more)
endif
TILE_SRC := $(if $(UKEYS_VIEW),ukeys.mbs,$(KEYS))
TILE_PROJ := $(if $(UKEYS_VIEW),,$(mb_)mb-proj svd.mbs |)
TILE_IDS := $(shell i=0; while [ $$i -lt $(TILES) ]; do echo $$i; i=$$((i + 1)); done)
TILE_OUT := $(TILE_IDS:%=tiles/weights-%.mbs)
$(TILE_OUT): tiles/weights-%.mbs: $(TILE_SRC) svd.mbs $(KNN_NEEDS) $(LLE_NEEDS) .mb/TILES
	@mkdir -p tiles
	$(mb_tmp) rm -f $@; k="$(KNN_ARGS)"; l="$(LLE_ARGS)"; $(mb_)mb-tile -b $*/$(TILES) $(TILE_SRC) | \
	  MB_TILE=$* MB_TILES=$(TILES) $(or $(RUN),sh -c) \
	  "$(TILE_PROJ) $(mb_)mb-knn $$k match.mbs | $(mb_)mb-lle $$l match.mbs" >$@.tmp && mv $@.tmp $@

svbrdf/svbrdf.mbs: $(TILE_OUT) match.mbs $(REPS)
	$(mb_)mb-tile -j $(TILE_OUT) | $(mb_)mb-maps -o svbrdf $(REPS) match.mbs
endif

# ---- in the terms renderers take (mb-fit(1), mb-export(1)) ----

# one GGX lobe, base and index a texel, and its maps; and from the same run
# (the representatives fitted once, not twice) fit.txt, how much of the
# SVBRDF the fit keeps on 256 texels
fit/fit.mbs fit.txt &: svbrdf/svbrdf.mbs
	$(mb_)mb-fit -m fit -E fit.txt -n 256 -o fit/fit.mbs svbrdf/reps.mbs svbrdf/svbrdf.mbs
fit: fit/fit.mbs

# glTF and MaterialX, built whole in a temporary folder by mb-export and
# renamed into place; the quad at the camera's SAMPLE size when known
EXPORT_SIZE = $(if $(CAMERA),$(shell awk -F= '$$1 == "SAMPLE" { print "-s " $$2 }' $(CAMERA) 2>/dev/null))
export/material.gltf: fit/fit.mbs $(CAMERA)
	$(mb_)mb-export $(EXPORT_SIZE) $(EXPORT) -o export fit/fit.mbs
export: export/material.gltf

# ---- the report ----

# distance preservation of the key lighting (sec. 3.5, 4.2); its advice
# ("take more key photos", "use a larger light") goes to tau-advice.txt
tau.txt: match.mbs $(REPS)
	$(mb_tmp) $(mb_)mb-tau match.mbs $(REPS) >$@.tmp 2>tau-advice.txt && mv $@.tmp $@

# tau for the first n keys, for a few n: how many photos are enough.  On
# the representatives as captured (not enlarged): the question is about the
# lighting, and this keeps it cheap.  For all the keys, unenlarged, the
# projection is the pipeline's own match.mbs, so it is not made again.
TAU_N_ALL := $(if $(strip $(ENLARGE)),,match.mbs)
tau-N.txt: $(LIGHTS) $(REPS) .mb/TAU_N $(TAU_N_ALL)
	@trap 'rm -f $@.tmp tau-N.lights tau-N.svd tau-N.match' EXIT; trap 'exit 143' TERM; trap 'exit 130' INT; trap 'exit 129' HUP; \
	n=$$($(mb_)mb-info $(LIGHTS) | awk '$$1 == "records" { print $$2 }'); \
	list='$(TAU_N)'; [ -n "$$list" ] || list="$$(( (n + 3) / 4 )) $$(( (n + 1) / 2 )) $$(( (3 * n + 3) / 4 )) $$n"; \
	echo "# N tau_g tau_l" >$@.tmp; \
	for m in $$list; do \
	  [ "$$m" -le "$$n" ] || continue; \
	  match=tau-N.match; \
	  if [ "$$m" -eq "$$n" ] && [ -n "$(TAU_N_ALL)" ]; then match=match.mbs; else \
	  $(mb_)mb-cat -r 0:$$m -k N=$$m $(LIGHTS) >tau-N.lights && \
	  $(mb_)mb-svd tau-N.lights >tau-N.svd 2>/dev/null && \
	  $(mb_)mb-proj -r tau-N.svd $(REPS) >tau-N.match || exit 1; fi; \
	  $(mb_)mb-tau $$match $(REPS) 2>/dev/null | \
	    awk -v m=$$m '$$1 == "tau_g" { g = $$2 } $$1 == "tau_l" { l = $$2 } END { print m, g, l }' >>$@.tmp || exit 1; \
	done; rm -f tau-N.lights tau-N.svd tau-N.match; mv $@.tmp $@

# the plot, when gnuplot is installed (otherwise tau-N.txt is the table)
HAVE_GNUPLOT := $(shell command -v gnuplot 2>/dev/null)
ifneq ($(HAVE_GNUPLOT),)
report/tau-N.png: tau-N.txt
	@mkdir -p report
	$(mb_tmp) gnuplot -e "set terminal pngcairo size 480,320; set output '$@.tmp'; \
	  set xlabel 'key photos N'; set ylabel 'tau'; set yrange [0:1]; set key bottom right; \
	  set arrow from graph 0, first 0.9 to graph 1, first 0.9 nohead dt 2; \
	  set arrow from graph 0, first 0.85 to graph 1, first 0.85 nohead dt 3; \
	  plot 'tau-N.txt' using 1:2 with linespoints title 'tau_g (want > 0.9)', \
	       '' using 1:3 with linespoints title 'tau_l (want > 0.85)'" && mv $@.tmp $@
TAU_PLOT := report/tau-N.png
endif

# the reconstruction under a view and light that no key used, the light
# near the view's mirror direction (where an SVBRDF's highlights are)
render/reconstruction.exr: svbrdf/svbrdf.mbs .mb/RENDER
	@mkdir -p render
	$(mb_)mb-render -v $(VIEW) -l $(LIGHT) -W $(PREVIEW) -o $@ svbrdf/reps.mbs svbrdf/svbrdf.mbs

# under the environment map ENV: the reconstruction and its analytic fit
# (a truth under a map would cost as much as the rest of the report)
ifneq ($(strip $(ENV)),)
render/env.exr: svbrdf/svbrdf.mbs .mb/ENV .mb/RENDER
	@mkdir -p render
	$(mb_)mb-render -v $(VIEW) -l env:$(ENV) -W $(PREVIEW) -o $@ svbrdf/reps.mbs svbrdf/svbrdf.mbs
render/env-fit.exr: fit/fit.mbs .mb/ENV .mb/RENDER
	@mkdir -p render
	$(mb_)mb-render -v $(VIEW) -l env:$(ENV) -W $(PREVIEW) -o $@ -f fit/fit.mbs
report/env.png: render/env.exr render/env-fit.exr
	@mkdir -p report
	$(mb_)mb-preview -a -w $(PREVIEW) -o $@ $^
PAGE_PICTURES += report/env.png
endif

REPORT_PARTS := tau.txt tau-N.txt dim.txt render/reconstruction.exr fit.txt heldout.txt resid.txt
ifeq ($(strip $(ENLARGE)),)
REPORT_PARTS += loo.txt
endif

ifneq ($(HAVE_TRUTH),)
render/truth.exr: $(C)/truth.mbs .mb/RENDER
	@mkdir -p render
	$(mb_)mb-render -v $(VIEW) -l $(LIGHT) -W $(PREVIEW) -o $@ -t $(C)/truth.mbs

# the figures on EVAL_SAMPLES sampled texels; the map of every texel's
# error on the coarser BRDF vector ERRMAP_BV (views, lights per side), a
# quarter of the cost of the full one per texel, without the oracle floor
# (eval.txt has it)
eval.txt: $(C)/truth.mbs svbrdf/svbrdf.mbs .mb/EVAL_SAMPLES
	$(mb_tmp) $(mb_)mb-eval -n $(EVAL_SAMPLES) $(C)/truth.mbs svbrdf/svbrdf.mbs svbrdf/reps.mbs >$@.tmp && mv $@.tmp $@
error.exr: $(C)/truth.mbs svbrdf/svbrdf.mbs .mb/ERRMAP_BV
	exec $(mb_)mb-eval -O -b $(ERRMAP_BV) -m $@ $(C)/truth.mbs svbrdf/svbrdf.mbs svbrdf/reps.mbs >/dev/null

render.txt: render/reconstruction.exr render/truth.exr
	$(mb_tmp) $(mb_)mb-eval -i render/reconstruction.exr render/truth.exr >$@.tmp && mv $@.tmp $@

REPORT_PARTS += eval.txt render.txt
endif

# ---- the held-out key photo ----

# One key photo the fit never saw.  When the source has more keys than the
# fit used (N), it is the first unused one, key N; otherwise the last, and
# a second reconstruction from the others is made here (heldout/: svd,
# matching vectors, keys, neighbours at the same k, weights at the same sum
# weight, maps), about a tenth of `make all` since the representatives are
# not redone.  heldout.txt: heldout_key j and heldout_refit 0 or 1.
HELDOUT_SUM = $(if $(LOO_SUM),-s $$(awk '$$1 == "loo_sum_weight" { print $$2 }' loo.txt),$(if $(filter-out auto,$(SUM_WEIGHT)),$(if $(filter soft,$(LLE)),-s $(SUM_WEIGHT))))
heldout/heldout.txt: $(LIGHTS_SRC) $(LIGHTS) $(KEYS) $(REPS) k.txt svbrdf/svbrdf.mbs $(if $(LOO_SUM),loo.txt) \
		$(if $(strip $(ENLARGE)),refs.mbs) $(if $(UKEYS_VIEW),$(CAMERA))
	@mkdir -p heldout
	@$(mb_tmp) set -e; total=$$($(mb_)mb-info $(LIGHTS_SRC) | awk '$$1 == "records" { print $$2 }'); \
	used=$$($(mb_)mb-info $(LIGHTS) | awk '$$1 == "records" { print $$2 }'); \
	if [ "$$total" -gt "$$used" ]; then \
	  rm -f heldout/svbrdf.mbs heldout/reps.mbs; \
	  printf 'heldout_key %s\nheldout_refit 0\nheldout_dir svbrdf\n' "$$used" >$@.tmp; mv $@.tmp $@; exit 0; fi; \
	m=$$((used - 1)); echo "heldout: a reconstruction from keys 0 to $$((m - 1)), key $$m held out"; \
	$(mb_)mb-cat -r 0:$$m -k N=$$m $(LIGHTS) >heldout/lights.mbs; \
	$(mb_)mb-cat -f "key[0:$$((3 * m))]=key" -k N=$$m $(KEYS) >heldout/keys.mbs; \
	$(mb_)mb-svd heldout/lights.mbs >heldout/svd.mbs; \
	$(if $(strip $(ENLARGE)),$(mb_)mb-proj -r heldout/svd.mbs $(REPS) refs.mbs | $(mb_)mb-cull $(CULL),$(mb_)mb-proj -r heldout/svd.mbs $(REPS)) >heldout/match.mbs; \
	$(if $(UKEYS_VIEW),$(mb_)mb-proj $(UKEYS_VIEW) heldout/svd.mbs $(REPS) <heldout/keys.mbs,$(mb_)mb-proj heldout/svd.mbs heldout/keys.mbs) >heldout/ukeys.mbs; \
	$(mb_)mb-knn -k $$(cat k.txt) $(KNN) heldout/match.mbs <heldout/ukeys.mbs | \
	  $(mb_)mb-lle -m $(LLE) $(HELDOUT_SUM) heldout/match.mbs >heldout/weights.mbs; \
	rm -rf heldout/sv; $(mb_)mb-maps -o heldout/sv $(REPS) heldout/match.mbs <heldout/weights.mbs; \
	mv heldout/sv/reps.mbs heldout/reps.mbs; mv heldout/sv/svbrdf.mbs heldout/svbrdf.mbs; \
	rm -rf heldout/sv heldout/lights.mbs heldout/keys.mbs heldout/ukeys.mbs heldout/match.mbs heldout/weights.mbs heldout/svd.mbs; \
	printf 'heldout_key %s\nheldout_refit 1\nheldout_dir heldout\n' "$$m" >$@.tmp; mv $@.tmp $@
HELDOUT_KEY = $$(awk '$$1 == "heldout_key" { print $$2 }' heldout/heldout.txt)
HELDOUT_DIR = $$(awk '$$1 == "heldout_dir" { print $$2 }' heldout/heldout.txt)

# the photo (its keys, rectified to texels) and the reconstruction from o*
# under its own light, and how far apart they are
report/heldout-photo.exr: heldout/heldout.txt $(KEYS_SRC)
	@mkdir -p report
	j=$(HELDOUT_KEY); $(mb_)mb-cat -f "key[$$((3 * j)):$$((3 * j + 3))]=rgb" -o $@ $(KEYS_SRC)
render/heldout.exr: heldout/heldout.txt $(LIGHTS_SRC)
	@mkdir -p render
	d=$(HELDOUT_DIR); $(mb_)mb-render -l lights:$(LIGHTS_SRC),$(HELDOUT_KEY) -o $@ $$d/reps.mbs $$d/svbrdf.mbs
heldout.txt: render/heldout.exr report/heldout-photo.exr
	$(mb_tmp) { awk '$$1 != "heldout_dir"' heldout/heldout.txt; $(mb_)mb-eval -i render/heldout.exr report/heldout-photo.exr | \
	  sed 's/^render_/heldout_render_/'; } >$@.tmp && mv $@.tmp $@
report/heldout.png: report/heldout-photo.exr render/heldout.exr
	$(mb_)mb-preview -a -w $(PREVIEW) -o $@ report/heldout-photo.exr render/heldout.exr
report/heldout-diff.png: report/heldout-photo.exr render/heldout.exr
	$(mb_)mb-preview -D -t diverging -r -$(DIFF_RANGE),$(DIFF_RANGE) -w $(PREVIEW) -o $@ render/heldout.exr report/heldout-photo.exr

# the first key photo, which the fit used: its error is a training error
report/key-0.exr: $(KEYS)
	@mkdir -p report
	$(mb_)mb-cat -f 'key[0:3]=rgb' -o $@ $(KEYS)
render/key-light-0.exr: svbrdf/svbrdf.mbs $(LIGHTS)
	@mkdir -p render
	$(mb_)mb-render -l lights:$(LIGHTS),0 -o $@ svbrdf/reps.mbs svbrdf/svbrdf.mbs
key.txt: render/key-light-0.exr report/key-0.exr
	$(mb_tmp) $(mb_)mb-eval -i render/key-light-0.exr report/key-0.exr | sed 's/^render_/key0_render_/' >$@.tmp && mv $@.tmp $@

# the error estimate without truth (mb-resid(1)): every texel's key
# re-rendered from the SVBRDF against the key measured
resid.txt resid.exr &: svd.mbs match.mbs svbrdf/svbrdf.mbs ukeys.mbs
	trap 'rm -f resid.txt.tmp' EXIT; trap 'exit 129' HUP; trap 'exit 130' INT; trap 'exit 143' TERM; \
	$(mb_)mb-resid -m resid.exr svd.mbs match.mbs svbrdf/svbrdf.mbs ukeys.mbs >resid.txt.tmp && mv resid.txt.tmp resid.txt

# ---- the pictures (mb-preview(1)) ----

# 8-bit sRGB PNGs for the page, each exposed so that the 99th percentile of
# its luminance is white, pictures side by side at one exposure; errors and
# differences in false colour over fixed ranges, with their colour bars;
# NDFs log-scaled over 4 decades per table.
PAGE_PICTURES += report/render.png report/heldout.png report/heldout-diff.png report/diffuse.png \
	report/specular.png report/alpha.png report/fit-normal.png report/fit-tangent.png report/resid.png \
	report/bar-heat.png report/bar-diverging.png report/ndf.txt

report/render.png: render/reconstruction.exr $(if $(HAVE_TRUTH),render/truth.exr)
	@mkdir -p report
	$(mb_)mb-preview -a -w $(PREVIEW) -o $@ $^

report/diffuse.png report/specular.png: report/%.png: svbrdf/svbrdf.mbs
	@mkdir -p report
	$(mb_)mb-preview -a -w $(PREVIEW) -o $@ svbrdf/$*.exr

# the fit's GGX alpha along its tangent (ax), on 0 to 1
report/alpha.png: fit/fit.mbs
	@mkdir -p report
	$(mb_)mb-preview -t heat -r 0,1 -w $(PREVIEW) -o $@ fit/alpha.exr
report/fit-normal.png report/fit-tangent.png: report/fit-%.png: fit/fit.mbs
	@mkdir -p report
	$(mb_)mb-preview -t signed -w $(PREVIEW) -o $@ fit/$*.exr

report/resid.png: resid.exr
	@mkdir -p report
	$(mb_)mb-preview -t heat -r 0,$(ERROR_RANGE) -w $(PREVIEW) -o $@ resid.exr

report/bar-heat.png report/bar-diverging.png: report/bar-%.png:
	@mkdir -p report
	$(mb_)mb-preview -B -t $* -w $(PREVIEW) -o $@

# the NDF sheet: 16 representatives spread over the table, one picture
# each, their indices in report/ndf.txt
report/ndf.txt: $(REPS)
	@mkdir -p report
	@$(mb_tmp) set -e; n=$$($(mb_)mb-info $(REPS) | awk '$$1 == "records" { print $$2 }'); \
	rm -f report/ndf-*.png; : >$@.tmp; i=0; while [ $$i -lt 16 ] && [ $$i -lt $$n ]; do \
	  j=$$(( n <= 16 ? i : i * n / 16 )); \
	  $(mb_)mb-cat -r $$j:$$((j + 1)) $(REPS) >report/ndf.tmp.mbs; \
	  $(mb_)mb-preview -t log -w 96 -g 0 -f ndf -n 1 -o report/ndf-$$j.png report/ndf.tmp.mbs; \
	  echo "$$j report/ndf-$$j.png" >>$@.tmp; i=$$((i + 1)); done; \
	rm -f report/ndf.tmp.mbs; mv $@.tmp $@

ifneq ($(strip $(ENLARGE)),)
report/normal-tangent.png: svbrdf/svbrdf.mbs
	@mkdir -p report
	$(mb_)mb-preview -t signed -w $(PREVIEW) -o $@ svbrdf/normal.exr svbrdf/tangent.exr
PAGE_PICTURES += report/normal-tangent.png
endif
ifneq ($(HAVE_TRUTH),)
report/error.png: error.exr
	@mkdir -p report
	$(mb_)mb-preview -t heat -r 0,$(ERROR_RANGE) -w $(PREVIEW) -o $@ error.exr
PAGE_PICTURES += report/error.png
endif
PAGE_PICTURES += $(TAU_PLOT)

pictures: $(PAGE_PICTURES)

report.txt: $(REPORT_PARTS) k.txt key.txt
	$(mb_tmp) { awk '$$1 == "tau_g" || $$1 == "tau_l"' tau.txt; awk '$$1 == "dim_mean" || $$1 == "k_auto"' dim.txt; \
	  echo "k $$(cat k.txt)"; \
	  if [ -f loo.txt ]; then awk '$$1 == "loo_brdf_rel_l2" || $$1 == "loo_sum_weight"' loo.txt; fi; \
	  if [ -f eval.txt ]; then awk '$$1 ~ /^brdf_rel_l2(_median|_p95)?$$/ || $$1 ~ /^(normal|tangent)_err_deg/' eval.txt; fi; \
	  if [ -f render.txt ]; then awk '$$1 == "render_rel_rmse"' render.txt; fi; \
	  awk '$$1 == "key0_render_rel_rmse"' key.txt; \
	  awk '$$1 ~ /^heldout_(key|refit|render_rel_rmse)$$/' heldout.txt; \
	  awk '$$1 == "resid_median" || $$1 == "resid_p90"' resid.txt; \
	  awk '$$1 == "fit_brdf_rel_l2_median" || $$1 == "fit_brdf_rel_l2_p95"' fit.txt; \
	  awk '!/^#/ { printf "tau_N_%s %s %s\n", $$1, $$2, $$3 }' tau-N.txt; } >$@.tmp && mv $@.tmp $@

# the page: every picture with its caption, the figures with their meaning
# and aim (mb-report.sh beside this file); opens offline from the folder
report/index.html: report.txt $(PAGE_PICTURES) $(MB_MK_DIR)mb-report.sh
	@mkdir -p report
	$(mb_tmp) VIEW='$(VIEW)' LIGHT='$(LIGHT)' ENV='$(ENV)' ERROR_RANGE='$(ERROR_RANGE)' DIFF_RANGE='$(DIFF_RANGE)' \
	  ERRMAP_BV='$(ERRMAP_BV)' EVAL_SAMPLES='$(EVAL_SAMPLES)' MB_TOOLS='$(mb_)' \
	  sh $(MB_MK_DIR)mb-report.sh >$@.tmp && mv $@.tmp $@

report: report/index.html
	@cat report.txt
	@if [ -s tau-advice.txt ]; then cat tau-advice.txt; fi
	@echo "report: $(CURDIR)/report/index.html (figures: report.txt; EXRs: svbrdf/ fit/ render/$(if $(HAVE_TRUTH), error.exr) resid.exr)"

clean-mb:
	rm -rf .mb svd.mbs match.mbs refs.mbs ukeys.mbs nbrs.mbs weights.mbs k.txt loo.txt dim.txt tau.txt tau-advice.txt \
		tau-N.txt tau-N.lights tau-N.svd tau-N.match lights-*.mbs keys-*.mbs \
		svbrdf render report eval.txt render.txt key.txt report.txt error.exr *.tmp \
		heldout heldout.txt resid.txt resid.exr \
		fit fit.txt export tiles \
		$(if $(filter lights.mbs,$(LIGHTS_SRC)),photos.mk hdr.list hdr camera.txt pose.txt lights.mbs keys.mbs) \
		$(if $(filter reps.mbs,$(REPS)),probe-hdr.mbs slices.mbs reps.mbs)
