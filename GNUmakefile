# mb — manifold bootstrapping for SVBRDF capture.  One non-recursive makefile.
#
#   make            build obj/libmb.a, obj/libmbsim.a and every tool in bin/
#   make check      run the test suite (SAN=1: under ASan + UBSan; -j2 two at a time)
#   make validate   accuracy figures, one "name value" a line
#   make bench      speed figures, ours against a baseline in the same run
#   make fuzz       each fuzz target of tests/fuzz/ for FUZZ_TIME seconds (60),
#                   libFuzzer (clang) or FUZZER=afl (AFL++); figures "name value"
#   make demo       the whole chain on the built-in virtual material
#   make install    PREFIX (/usr/local) and DESTDIR honoured
#   make ISA=avx2   any of these with the vector kernels an AVX2-only host runs
#   make clean

# The Debian packages mb needs: this is the one list.  The first line builds and
# runs the tools; the second is only for the tests (independent readers of our
# outputs, the man-page linter, the glTF validator, the index apropos reads,
# the plot of mb.mk's report, the browser that opens its page, the sshd,
# rsync and GNU Parallel of the tiles over ssh, the Slurm and munge daemons
# of the tiles under Slurm); the third only for `make
# validate` (Blender renders mb-export's glTF; its glTF importer needs
# numpy, which Debian's blender does not pull in; OpenCV's Robertson is the
# reference of tests/validate/hdr.sh); the fourth only for `make fuzz` (the
# compilers of the two fuzzers).  `make deps` installs what is missing when run
# as root, and otherwise says exactly what to install; a|b is either package,
# a by default.  A package counts as there when an installed one provides it
# (a nodejs built with its own npm provides npm and conflicts with Debian's).
DEBS_BUILD := gcc make pkg-config zlib1g-dev libopenexr-dev libtiff-dev libdeflate-dev libflann-dev liblapacke-dev libopenblas-dev
DEBS_TEST  := mandoc openimageio-tools pfstools v4l-utils tmux libxml2-utils nodejs npm man-db gnuplot-nox|gnuplot-qt chromium \
	openssh-server openssh-client rsync parallel slurm-wlm munge
DEBS_VALIDATE := blender python3-numpy python3-opencv
DEBS_FUZZ  := clang afl++
DEBS       := $(DEBS_BUILD) $(DEBS_TEST) $(if $(filter validate,$(MAKECMDGOALS)),$(DEBS_VALIDATE)) \
	$(if $(filter fuzz fuzz-build,$(MAKECMDGOALS)),$(DEBS_FUZZ))

PREFIX  ?= /usr/local
DESTDIR ?=
VERSION := 0.1

CC      ?= cc
OPT     ?= -O2
CFLAGS  ?= $(OPT) -g
WARN    := -Wall -Wextra
CPPFLAGS_MB := -std=c11 -D_GNU_SOURCE -DMB_VERSION='"$(VERSION)"' -Ilib -I/usr/include/OpenEXR
LDLIBS_MB := -lOpenEXRCore-3_1 -ltiff -ldeflate -lflann -llapacke -lopenblas -lz -lpthread -lm

# ISA=avx2: the vector kernels without their AVX-512 clones, to measure on a
# machine with AVX-512 what an AVX2-only host runs (lib/core/mb-core.h).
ifeq ($(ISA),avx2)
CPPFLAGS_MB += -DMB_ISA_AVX2
else ifneq ($(ISA),)
$(error ISA=$(ISA): the only choice is ISA=avx2 (or none: every clone))
endif

ifeq ($(SAN),1)
SANFLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
CONF := san
else
SANFLAGS :=
CONF := plain
endif

ALL_CFLAGS  = $(CPPFLAGS_MB) $(CPPFLAGS) $(WARN) $(CFLAGS) $(SANFLAGS) -pthread
ALL_LDFLAGS = $(LDFLAGS) $(SANFLAGS) -pthread

# The library in layers, lowest first (README, "Where things are"): a file of
# one layer includes only the headers of its own layer and of those before it
# (tests/layers.test checks it).  lib/sim is the virtual devices and
# materials, an archive of its own that only mb-synth and the tests link.
LAYERS    := core stream image la brdf probe photo boot export
LIB_SRC   := $(sort $(foreach l,$(LAYERS),$(wildcard lib/$(l)/*.c)))
LIB_OBJ   := $(LIB_SRC:lib/%.c=obj/%.o)
SIM_SRC   := $(sort $(wildcard lib/sim/*.c))
SIM_OBJ   := $(SIM_SRC:lib/%.c=obj/%.o)
LIB       := obj/libmb.a
SIMLIB    := obj/libmbsim.a
TOOL_SRC  := $(sort $(wildcard bin/mb-*.c))
TOOLS     := $(TOOL_SRC:.c=)
SIM_TOOLS := bin/mb-synth
TEST_SRC  := $(sort $(wildcard tests/tools/*.c))
TEST_BIN  := $(TEST_SRC:.c=)
TEST_SO_SRC := $(sort $(wildcard tests/preload/*.c))
TEST_SO   := $(TEST_SO_SRC:.c=.so)
TESTS     := $(sort $(basename $(notdir $(wildcard tests/*.test))))
MAN1      := $(sort $(wildcard man/*.1))
MAN5      := $(sort $(wildcard formats/*.5))
MAN7      := $(sort $(wildcard man/*.7))
# Fuzz targets: tests/fuzz/NAME.c each, beside the shared fuzz.c and the
# plain driver replay.c (tests/fuzz/fuzz.h says how they fit together).
FUZZ_NAMES  := $(sort $(basename $(notdir $(filter-out tests/fuzz/fuzz.c tests/fuzz/replay.c,$(wildcard tests/fuzz/*.c)))))
FUZZ_REPLAY := $(FUZZ_NAMES:%=obj/fuzz/replay/%)
FUZZ_LF     := $(FUZZ_NAMES:%=obj/fuzz/libfuzzer/%)
FUZZ_AFL    := $(FUZZ_NAMES:%=obj/fuzz/afl/%)

.PHONY: all deps check validate bench demo install uninstall clean lint fuzz fuzz-build FORCE
.DELETE_ON_ERROR:

all: $(TOOLS) $(TEST_BIN) $(TEST_SO) $(FUZZ_REPLAY)

# Only the goals behind the README's commands install packages (`make deps`
# alone does too); a plain build does not ask dpkg on every run.  Everything
# compiled waits for them, so that under make -j nothing compiles before the
# headers of a fresh machine's packages are there.
ifneq ($(filter check demo validate bench install fuzz fuzz-build,$(MAKECMDGOALS)),)
NEED_DEPS := deps
endif

# A build configuration (plain or sanitized) is remembered in obj/conf; when it
# changes every object is rebuilt, so SAN=1 never links with plain objects.
obj/conf: FORCE $(NEED_DEPS)
	@mkdir -p obj
	@echo '$(CONF) $(CC) $(ALL_CFLAGS)' | cmp -s - $@ || echo '$(CONF) $(CC) $(ALL_CFLAGS)' > $@
FORCE:

# Each object and program also writes the headers it included (-MMD) to a .d
# file beside it, so a header edit rebuilds only what includes it.
DEPFLAGS = -MMD -MP -MF $@.d

obj/%.o: lib/%.c obj/conf
	@mkdir -p $(@D)
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) -c -o $@ $<

$(LIB): $(LIB_OBJ)
	rm -f $@
	ar rcs $@ $(LIB_OBJ)

$(SIMLIB): $(SIM_OBJ)
	rm -f $@
	ar rcs $@ $(SIM_OBJ)

# The capture and reconstruction tools link libmb alone; the simulators and
# the test drivers link libmbsim before it.
$(SIM_TOOLS) $(TEST_BIN): LINK_SIM = $(SIMLIB)
$(SIM_TOOLS) $(TEST_BIN): $(SIMLIB)

# A tool's --help lists its options, one a line: the items of the OPTIONS
# section of its man page with their first sentences (man/options.awk), made
# into obj/help/mb-NAME.o and linked before libmb, whose empty list then goes
# unused (lib/core/mb-core.h, mb_init).  A tool has nothing to do for it but
# have its page; one without a page yet builds, its help without options.
HELP_TOOLS := $(filter $(MAN1:man/%.1=bin/%),$(TOOLS))
$(HELP_TOOLS): bin/%: obj/help/%.o
$(HELP_TOOLS): HELP = obj/help/$(notdir $@).o
.SECONDARY: $(HELP_TOOLS:bin/%=obj/help/%.c)

obj/help/%.c: man/%.1 man/options.awk
	@mkdir -p $(@D)
	awk -f man/options.awk $< > $@

obj/help/%.o: obj/help/%.c obj/conf
	$(CC) $(ALL_CFLAGS) -c -o $@ $<

bin/mb-%: bin/mb-%.c $(LIB) obj/conf
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) $(ALL_LDFLAGS) -o $@ $< $(HELP) $(LINK_SIM) $(LIB) $(LDLIBS_MB)

tests/tools/%: tests/tools/%.c $(LIB) obj/conf
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) $(ALL_LDFLAGS) -o $@ $< $(LINK_SIM) $(LIB) $(LDLIBS_MB)

# Preloaded test doubles are built without sanitizers: they are loaded into
# programs that may not carry the sanitizer runtime (v4l2-ctl, for one).
tests/preload/%.so: tests/preload/%.c obj/conf
	$(CC) $(CPPFLAGS_MB) $(WARN) $(CFLAGS) $(DEPFLAGS) -fPIC -shared -pthread -o $@ $< -ldl -lm

# The fuzz targets, three builds of the same harnesses, each linked with
# the wrappers of tests/fuzz/fuzz.c (FUZZ_WRAP; the LED target also
# simulates its serial line, FUZZ_WRAP_LED): the replay driver with the
# library as built above (`make check`: plain, or SAN=1), libFuzzer with
# clang's ASan and UBSan, and AFL++'s afl-clang-fast with its libFuzzer
# driver (persistent mode).  The fuzzers' builds of the library are objects
# of their own under obj/fuzz/.
FUZZ_WRAP := -Wl,--wrap=mb_die,--wrap=mb_warn,--wrap=mb_malloc,--wrap=mb_calloc,--wrap=mb_mallocarray,--wrap=mb_realloc,--wrap=mb_reallocarray,--wrap=mb_bigarray,--wrap=mb_strdup,--wrap=free,--wrap=fopen,--wrap=fclose
FUZZ_WRAP_LED := -Wl,--wrap=open,--wrap=read,--wrap=write,--wrap=poll,--wrap=tcgetattr,--wrap=tcsetattr,--wrap=tcflush
fuzz_wrap = $(FUZZ_WRAP) $(if $(filter led,$(notdir $@)),$(FUZZ_WRAP_LED))
FUZZ_CC_LF  := clang
FUZZ_CC_AFL := afl-clang-fast
FUZZ_SAN_LF := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
FUZZ_CFLAGS := $(CPPFLAGS_MB) $(WARN) -O1 -g -pthread
# Only the layers the readers are in (AFL++ 4.04c's pass also crashes on
# lib/boot/lle.c).
FUZZ_LIB_SRC := $(filter $(foreach l,core stream image la brdf probe photo,lib/$(l)/%),$(LIB_SRC))
FUZZ_LIB_LF  := $(FUZZ_LIB_SRC:lib/%.c=obj/fuzz/lib-libfuzzer/%.o)
FUZZ_LIB_AFL := $(FUZZ_LIB_SRC:lib/%.c=obj/fuzz/lib-afl/%.o)
obj/fuzz/libmb-libfuzzer.a: $(FUZZ_LIB_LF)
	rm -f $@
	ar rcs $@ $^
obj/fuzz/libmb-afl.a: $(FUZZ_LIB_AFL)
	rm -f $@
	ar rcs $@ $^

obj/fuzz/replay/%: tests/fuzz/%.c tests/fuzz/fuzz.c tests/fuzz/replay.c tests/fuzz/fuzz.h $(LIB) obj/conf
	@mkdir -p $(@D)
	$(CC) $(ALL_CFLAGS) -Itests/fuzz $(ALL_LDFLAGS) $(fuzz_wrap) -o $@ $< tests/fuzz/fuzz.c tests/fuzz/replay.c $(LIB) $(LDLIBS_MB)

obj/fuzz/lib-libfuzzer/%.o: lib/%.c | $(NEED_DEPS)
	@mkdir -p $(@D)
	$(FUZZ_CC_LF) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link $(FUZZ_SAN_LF) $(DEPFLAGS) -c -o $@ $<
obj/fuzz/lib-afl/%.o: lib/%.c | $(NEED_DEPS)
	@mkdir -p $(@D)
	$(FUZZ_CC_AFL) $(FUZZ_CFLAGS) $(DEPFLAGS) -c -o $@ $<
obj/fuzz/libfuzzer/%: tests/fuzz/%.c tests/fuzz/fuzz.c tests/fuzz/fuzz.h obj/fuzz/libmb-libfuzzer.a
	@mkdir -p $(@D)
	$(FUZZ_CC_LF) $(FUZZ_CFLAGS) -Itests/fuzz -fsanitize=fuzzer $(FUZZ_SAN_LF) $(fuzz_wrap) -o $@ $< tests/fuzz/fuzz.c obj/fuzz/libmb-libfuzzer.a $(LDLIBS_MB)
obj/fuzz/afl/%: tests/fuzz/%.c tests/fuzz/fuzz.c tests/fuzz/fuzz.h obj/fuzz/libmb-afl.a
	@mkdir -p $(@D)
	$(FUZZ_CC_AFL) $(FUZZ_CFLAGS) -Itests/fuzz $(fuzz_wrap) -o $@ $< tests/fuzz/fuzz.c obj/fuzz/libmb-afl.a /usr/lib/afl/libAFLDriver.a $(LDLIBS_MB)

# FUZZER=libfuzzer (the default) or afl; FUZZ_TIME seconds a target (60);
# FUZZ_TARGETS a subset of $(FUZZ_NAMES).  tests/fuzz.sh runs them one after
# the other and prints the figures.
FUZZER       ?= libfuzzer
FUZZ_TIME    ?= 60
FUZZ_TARGETS ?= $(FUZZ_NAMES)
fuzz-build: $(if $(filter afl,$(FUZZER)),$(FUZZ_AFL),$(FUZZ_LF))
fuzz: fuzz-build $(NEED_DEPS)
	@FUZZER=$(FUZZER) FUZZ_TIME=$(FUZZ_TIME) sh tests/fuzz.sh $(FUZZ_TARGETS)

-include $(LIB_OBJ:=.d) $(SIM_OBJ:=.d) $(TOOLS:=.d) $(TEST_BIN:=.d) $(TEST_SO:=.d) $(FUZZ_LIB_LF:=.d) $(FUZZ_LIB_AFL:=.d)

# Missing packages: installed when we are root, otherwise named exactly.
deps:
	@provided=$$(dpkg-query -W -f='$${Status}|$${Provides}\n' 2>/dev/null | sed -n 's/^[^|]*ok installed|//p' | tr ',' '\n' | sed 's/ *(.*//; s/^ *//'); \
	missing=; for p in $(foreach d,$(DEBS),'$(d)'); do ok=; for a in $$(echo "$$p" | tr '|' ' '); do \
	  { dpkg-query -W -f='$${Status}' $$a 2>/dev/null | grep -q 'ok installed' || \
	    printf '%s\n' "$$provided" | grep -qx "$$a"; } && ok=1; done; \
	  [ -n "$$ok" ] || missing="$$missing $${p%%|*}"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "mb: installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null || exit 1; \
	  else \
	    echo "mb: missing Debian packages; run as root: apt-get install$$missing" >&2; exit 1; \
	  fi; \
	fi

# One target a test, so that `make -j2 check` runs them side by side; each
# records its outcome under tests/out/NAME/ and never fails the make itself,
# so one failure does not stop the others.  The summary line comes last.
# make starts them in the order of check's prerequisites: the longest
# first (processor seconds under SAN=1, tests/out/NAME/time; the paced
# mb-grab by its wall clock), so that none of them starts late and then
# runs alone at the end while the other slot has nothing left to do.
TESTS_LONG  := man-examples mb-mk stream-bad signals mb-grab install mb-render report-html \
	mb-fit mb-refl mb-eval mb-export truth-kinds mb-loo tiles-ssh image
TESTS_ORDER := $(filter $(TESTS),$(TESTS_LONG)) $(filter-out $(TESTS_LONG),$(TESTS))
check: $(TESTS_ORDER:%=check-%)
	@sh tests/run.sh --summary $(TESTS)

check-%: all
	@MB_SAN=$(SAN) sh tests/run.sh --one $*

# The Khronos glTF Validator that mb-export's test runs (npm package
# gltf-validator, the version pinned in tests/tools/package-lock.json),
# installed from the npm registry on first use.  A failed install does not
# stop make: the test then fails, saying what is missing.  The packages
# come first (order only: deps is phony, and as a plain prerequisite it
# made npm ci run again at every make check).  Under `make check` every
# test waits for the validator: a test whose prerequisite is still being
# made is started last by make, whatever its place in check's list.
VALIDATOR := tests/tools/node_modules/gltf-validator/package.json
check-mb-export check-man-examples: $(VALIDATOR)
ifneq ($(filter check,$(MAKECMDGOALS)),)
$(TESTS:%=check-%): $(VALIDATOR)
endif
$(VALIDATOR): tests/tools/package.json tests/tools/package-lock.json | $(NEED_DEPS)
	@cd tests/tools && npm ci --no-audit --no-fund --loglevel=error >/dev/null || \
	  echo "mb: npm ci in tests/tools failed: the glTF Validator is missing" >&2

validate: all
	@sh tests/validate.sh

bench: all
	@sh tests/bench.sh

demo: all $(VALIDATOR)
	@sh tests/demo.sh

lint:
	mandoc -Tlint -Wwarning $(MAN1) $(MAN5) $(MAN7)

# The pages are indexed for apropos/whatis (man-db's mandb, else mandoc's
# makewhatis) when either is installed: index.db or mandoc.db in share/man.
MANDIR = $(DESTDIR)$(PREFIX)/share/man
install: all
	mkdir -p $(DESTDIR)$(PREFIX)/bin $(MANDIR)/man1 $(MANDIR)/man5 $(MANDIR)/man7 $(DESTDIR)$(PREFIX)/share/mb
	cp $(TOOLS) $(DESTDIR)$(PREFIX)/bin/
	cp $(MAN1) $(MANDIR)/man1/
	cp $(MAN5) $(MANDIR)/man5/
	cp $(MAN7) $(MANDIR)/man7/
	cp lib/mb.mk lib/mb-report.sh $(DESTDIR)$(PREFIX)/share/mb/
	if command -v mandb >/dev/null 2>&1; then mandb -q $(MANDIR); \
	elif command -v makewhatis >/dev/null 2>&1; then makewhatis $(MANDIR); fi

uninstall:
	for t in $(notdir $(TOOLS)); do rm -f $(DESTDIR)$(PREFIX)/bin/$$t; done
	for m in $(notdir $(MAN1)); do rm -f $(DESTDIR)$(PREFIX)/share/man/man1/$$m; done
	for m in $(notdir $(MAN5)); do rm -f $(DESTDIR)$(PREFIX)/share/man/man5/$$m; done
	for m in $(notdir $(MAN7)); do rm -f $(DESTDIR)$(PREFIX)/share/man/man7/$$m; done
	if command -v mandb >/dev/null 2>&1; then mandb -q $(MANDIR); \
	elif command -v makewhatis >/dev/null 2>&1; then makewhatis $(MANDIR); fi
	rm -rf $(DESTDIR)$(PREFIX)/share/mb

clean:
	rm -rf obj $(TOOLS) $(TOOLS:=.d) $(TEST_BIN) $(TEST_BIN:=.d) $(TEST_SO) $(TEST_SO:=.d) tests/out
