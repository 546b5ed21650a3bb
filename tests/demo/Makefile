# The demo material: a virtual capture of mb-synth's default material (near-
# mirror lacquer, swirling brushed metal, a continuous roughness/albedo family)
# under a moving disk light and the Royal Esplanade environment map, 50 keys,
# 200 representatives.  `make demo` at the top of the source tree runs it.
MB_DATA  ?= ../../data
MB_SYNTH  = -m default -W 128 -H 128 -M 200 -N 50 -e $(MB_DATA)/royal_esplanade_1k.hdr
include $(MB_MK)
