# The demo material: a virtual capture session of mb-synth's default material
# (near-mirror lacquer, swirling brushed metal, a continuous roughness/albedo
# family), made by tests/demo/capture.sh: 200 probe points read through the
# emulated V4L2 camera, 50 key photos as 8-bit TIFF brackets under a hand-
# moved lamp and the Royal Esplanade map, the corner marks as clicked.  This
# Makefile is what a user writes for a real capture: the camera's intrinsics
# (focal length and sensor width from EXIF, the sample's size) and the
# corners and ball read off a photo, the texel grid the truth has.  `make demo` at the top of the source
# tree runs it.
# the Makefile's own variables (mb.mk warns of any other it does not know)
MB_OWN     = CORNERS BALL MB_MK MB_DATA
CORNERS    != cat captures/corners.txt 2>/dev/null
BALL       != cat captures/ball.txt 2>/dev/null
POSE        = -f 100 -x 22.5 -i 1024,683 -s 0.2,0.2 -b $(BALL) -c $(CORNERS)
RESOLUTION != $(MB_TOOLS)/mb-info -k WIDTH captures/truth.mbs
# the report's rendering under the map the key photos were lit by
ENV         = $(if $(MB_DATA),$(MB_DATA)/royal_esplanade_1k.hdr)
include $(MB_MK)
