# mb — manifold bootstrapping for SVBRDF capture.  One non-recursive makefile.
#
#   make            build lib/libmb.a and every tool in bin/
#   make check      run the test suite (SAN=1: under ASan + UBSan)
#   make validate   accuracy figures, one "name value" a line
#   make bench      speed figures, ours against a baseline in the same run
#   make demo       the whole chain on the built-in virtual material
#   make install    PREFIX (/usr/local) and DESTDIR honoured
#   make clean

# The Debian packages mb needs: this is the one list.  The first line builds and
# runs the tools; the second is only for the tests (independent readers of our
# outputs, the man-page linter).  `make deps` installs what is missing when run
# as root, and otherwise says exactly what to install.
DEBS_BUILD := gcc make pkg-config libopenexr-dev libtiff-dev libflann-dev liblapacke-dev libopenblas-dev
DEBS_TEST  := mandoc openimageio-tools pfstools v4l-utils tmux
DEBS       := $(DEBS_BUILD) $(DEBS_TEST)

PREFIX  ?= /usr/local
DESTDIR ?=
VERSION := 0.1

CC      ?= cc
OPT     ?= -O2
CFLAGS  ?= $(OPT) -g
WARN    := -Wall -Wextra -Wno-unused-parameter
CPPFLAGS_MB := -std=c11 -D_GNU_SOURCE -DMB_VERSION='"$(VERSION)"' -Ilib -I/usr/include/OpenEXR -I/usr/include/x86_64-linux-gnu
LDLIBS_MB := -lOpenEXRCore-3_1 -ltiff -lflann -llapacke -lopenblas -lpthread -lm

ifeq ($(SAN),1)
SANFLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
CONF := san
else
SANFLAGS :=
CONF := plain
endif

ALL_CFLAGS  = $(CPPFLAGS_MB) $(CPPFLAGS) $(WARN) $(CFLAGS) $(SANFLAGS) -pthread
ALL_LDFLAGS = $(LDFLAGS) $(SANFLAGS) -pthread

LIB_SRC   := $(sort $(wildcard lib/*.c))
LIB_OBJ   := $(LIB_SRC:lib/%.c=obj/%.o)
TOOL_SRC  := $(sort $(wildcard bin/mb-*.c))
TOOLS     := $(TOOL_SRC:.c=)
TEST_SRC  := $(sort $(wildcard tests/tools/*.c))
TEST_BIN  := $(TEST_SRC:.c=)
TEST_SO_SRC := $(sort $(wildcard tests/preload/*.c))
TEST_SO   := $(TEST_SO_SRC:.c=.so)
MAN1      := $(sort $(wildcard man/*.1))
MAN5      := $(sort $(wildcard formats/*.5))
HEADERS   := $(wildcard lib/*.h)

.PHONY: all deps check validate bench demo install uninstall clean lint
.DELETE_ON_ERROR:

all: deps $(TOOLS) $(TEST_BIN) $(TEST_SO)

# A build configuration (plain or sanitized) is remembered in obj/conf; when it
# changes every object is rebuilt, so SAN=1 never links with plain objects.
# It waits for deps, so that under make -j nothing compiles before the headers
# of a fresh machine's packages are there.
obj/conf: FORCE deps
	@mkdir -p obj
	@echo '$(CONF) $(CC) $(ALL_CFLAGS)' | cmp -s - $@ || echo '$(CONF) $(CC) $(ALL_CFLAGS)' > $@
FORCE:

obj/%.o: lib/%.c $(HEADERS) obj/conf
	@mkdir -p obj
	$(CC) $(ALL_CFLAGS) -c -o $@ $<

lib/libmb.a: $(LIB_OBJ)
	rm -f $@
	ar rcs $@ $(LIB_OBJ)

bin/mb-%: bin/mb-%.c lib/libmb.a $(HEADERS) obj/conf
	$(CC) $(ALL_CFLAGS) $(ALL_LDFLAGS) -o $@ $< lib/libmb.a $(LDLIBS_MB)

tests/tools/%: tests/tools/%.c lib/libmb.a $(HEADERS) obj/conf
	$(CC) $(ALL_CFLAGS) $(ALL_LDFLAGS) -o $@ $< lib/libmb.a $(LDLIBS_MB)

# Preloaded test doubles are built without sanitizers: they are loaded into
# programs that may not carry the sanitizer runtime (v4l2-ctl, for one).
tests/preload/%.so: tests/preload/%.c $(HEADERS) obj/conf
	$(CC) $(CPPFLAGS_MB) $(WARN) $(CFLAGS) -fPIC -shared -pthread -o $@ $< -ldl -lm

# Missing packages: installed when we are root, otherwise named exactly.
deps:
	@missing=; for p in $(DEBS); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "mb: installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null || exit 1; \
	  else \
	    echo "mb: missing Debian packages; run as root: apt-get install$$missing" >&2; exit 1; \
	  fi; \
	fi

check: all
	@MB_SAN=$(SAN) sh tests/run.sh

validate: all
	@sh tests/validate.sh

bench: all
	@sh tests/bench.sh

demo: all
	@sh tests/demo.sh

lint:
	mandoc -Tlint -Wwarning $(MAN1) $(MAN5)

install: all
	mkdir -p $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/share/man/man1 $(DESTDIR)$(PREFIX)/share/man/man5 $(DESTDIR)$(PREFIX)/share/mb
	cp $(TOOLS) $(DESTDIR)$(PREFIX)/bin/
	cp $(MAN1) $(DESTDIR)$(PREFIX)/share/man/man1/
	cp $(MAN5) $(DESTDIR)$(PREFIX)/share/man/man5/
	if [ -f lib/mb.mk ]; then cp lib/mb.mk $(DESTDIR)$(PREFIX)/share/mb/; fi

uninstall:
	for t in $(notdir $(TOOLS)); do rm -f $(DESTDIR)$(PREFIX)/bin/$$t; done
	for m in $(notdir $(MAN1)); do rm -f $(DESTDIR)$(PREFIX)/share/man/man1/$$m; done
	for m in $(notdir $(MAN5)); do rm -f $(DESTDIR)$(PREFIX)/share/man/man5/$$m; done
	rm -rf $(DESTDIR)$(PREFIX)/share/mb

clean:
	rm -rf obj lib/libmb.a $(TOOLS) $(TEST_BIN) $(TEST_SO) tests/out
