# mb.mk - make rules for reconstructing a material with mb.
#
# A material is a folder with its captures and a Makefile of a few lines:
#
#	K = 64
#	include /usr/local/share/mb/mb.mk
#
# `make` turns the captures into an SVBRDF, `make report` adds the figures
# and pictures.  Every stage is a file, written under a temporary name and
# renamed when complete, so an interrupted build leaves nothing that looks
# finished and the next `make` resumes where it stopped.  Every stream keeps
# its header: `mb-info FILE` tells how it was made.
#
# Captures (in $(CAPTURES)/, default captures/):
#	reps.mbs     representatives (mbrep(5)), from the probe or mb-synth
#	lights.mbs   the key lighting (mblight(5))
#	keys.mbs     the key vectors of every texel (mbkeys(5))
#	truth.mbs    optional ground truth (virtual materials): adds errors
# or, for a virtual material, MB_SYNTH = the mb-synth options that make them.
#
# Variables a material may set:
#	K       neighbours per texel, or "auto" for mb-dim's choice (default 64)
#	LLE     weights: convex (default), nonneg, lle (eq. 11-12), nearest,
#	        global, nnls; see mb-lle(1) for why convex over 64 neighbours
#	KNN     further mb-knn options (e.g. -c 512)
#	VIEW    a novel view for the report's rendering, theta,phi (default 30,120)
#	LIGHT   its light, as mb-render -l (default disk:35,250,10)
#	PREVIEW width of the report's pictures (default 256)
#	MB_TOOLS directory of the mb tools (default: found on PATH)

CAPTURES ?= captures
K        ?= 64
LLE      ?= convex
KNN      ?=
VIEW     ?= 30,120
LIGHT    ?= disk:35,250,10
PREVIEW  ?= 256
MB_SYNTH ?=
MB_TOOLS ?=

mb_ := $(if $(MB_TOOLS),$(MB_TOOLS)/,)
C := $(CAPTURES)
HAVE_TRUTH := $(if $(or $(MB_SYNTH),$(wildcard $(C)/truth.mbs)),yes,)

.DELETE_ON_ERROR:
.PHONY: all report clean-mb

all: svbrdf/svbrdf.mbs

# A virtual material: mb-synth writes all four captures at once.
ifneq ($(MB_SYNTH),)
$(C)/truth.mbs $(C)/reps.mbs $(C)/lights.mbs $(C)/keys.mbs &:
	$(mb_)mb-synth $(MB_SYNTH) -o $(C)
endif

# R of the key lighting and its SVD (eq. 4, 8)
svd.mbs: $(C)/lights.mbs
	$(mb_)mb-svd $(C)/lights.mbs >$@.tmp && mv $@.tmp $@

# uniform matching vectors of the representatives (eq. 10)
match.mbs: svd.mbs $(C)/reps.mbs
	$(mb_)mb-proj -r svd.mbs $(C)/reps.mbs >$@.tmp && mv $@.tmp $@

# uniform keys (eq. 9)
ukeys.mbs: svd.mbs $(C)/keys.mbs
	$(mb_)mb-proj svd.mbs $(C)/keys.mbs >$@.tmp && mv $@.tmp $@

# local dimensionality and the k it suggests (sec. 3.3)
dim.txt: $(C)/reps.mbs
	$(mb_)mb-dim $(C)/reps.mbs >$@.tmp && mv $@.tmp $@

k.txt: $(if $(filter auto,$(K)),dim.txt)
	$(if $(filter auto,$(K)),awk '$$1 == "k_auto" { print $$2 }' dim.txt,echo $(K)) >$@.tmp && mv $@.tmp $@

# neighbours in the uniform key space, then weights (eq. 11-12 or convex)
nbrs.mbs: match.mbs ukeys.mbs k.txt
	$(mb_)mb-knn -k $$(cat k.txt) $(KNN) match.mbs <ukeys.mbs >$@.tmp && mv $@.tmp $@

weights.mbs: match.mbs nbrs.mbs
	$(mb_)mb-lle -m $(LLE) match.mbs <nbrs.mbs >$@.tmp && mv $@.tmp $@

# the SVBRDF: streams and EXRs (mbsvbrdf(5))
svbrdf/svbrdf.mbs: weights.mbs match.mbs $(C)/reps.mbs
	$(mb_)mb-maps -o svbrdf $(C)/reps.mbs match.mbs <weights.mbs

# ---- the report ----

# distance preservation of the key lighting (sec. 3.5, 4.2)
tau.txt: match.mbs $(C)/reps.mbs
	$(mb_)mb-tau match.mbs $(C)/reps.mbs >$@.tmp 2>tau-advice.txt && mv $@.tmp $@

# the reconstruction under a view and light that no key used
render/reconstruction.exr: svbrdf/svbrdf.mbs
	mkdir -p render
	$(mb_)mb-render -v $(VIEW) -l $(LIGHT) -W $(PREVIEW) -o $@ svbrdf/reps.mbs svbrdf/svbrdf.mbs

REPORT_PARTS := tau.txt dim.txt render/reconstruction.exr

ifneq ($(HAVE_TRUTH),)
render/truth.exr: $(C)/truth.mbs
	mkdir -p render
	$(mb_)mb-render -v $(VIEW) -l $(LIGHT) -W $(PREVIEW) -o $@ -t $(C)/truth.mbs

eval.txt: $(C)/truth.mbs svbrdf/svbrdf.mbs
	$(mb_)mb-eval -m error.exr $(C)/truth.mbs svbrdf/svbrdf.mbs svbrdf/reps.mbs >$@.tmp && mv $@.tmp $@

render.txt: render/reconstruction.exr render/truth.exr
	$(mb_)mb-eval -i render/reconstruction.exr render/truth.exr >$@.tmp && mv $@.tmp $@

REPORT_PARTS += eval.txt render.txt
endif

report.txt: $(REPORT_PARTS) k.txt
	{ awk '$$1 == "tau_g" || $$1 == "tau_l"' tau.txt; awk '$$1 == "dim_mean" || $$1 == "k_auto"' dim.txt; \
	  echo "k $$(cat k.txt)"; \
	  if [ -f eval.txt ]; then awk '$$1 ~ /^brdf_rel_l2(_median|_p95)?$$/' eval.txt; fi; \
	  if [ -f render.txt ]; then awk '$$1 == "render_rel_rmse"' render.txt; fi; } >$@.tmp && mv $@.tmp $@

report: report.txt
	@cat report.txt
	@if [ -s tau-advice.txt ]; then cat tau-advice.txt; fi
	@echo "pictures: $(CURDIR)/render/ and $(CURDIR)/svbrdf/*.exr$(if $(HAVE_TRUTH), and $(CURDIR)/error.exr)"

clean-mb:
	rm -rf svd.mbs match.mbs ukeys.mbs nbrs.mbs weights.mbs k.txt dim.txt tau.txt tau-advice.txt \
		svbrdf render eval.txt render.txt report.txt error.exr *.tmp
