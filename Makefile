# morph: build, tests, sanitizers, fuzzing, benchmarks.
#
#   make                 libraries (build/libmorph.a, build/libmorph.so), the CLI and the C example
#   make test            doctest suite, C example, Python binding test (when python3 is present)
#   make test-sanitize   the same under AddressSanitizer + UndefinedBehaviorSanitizer (build/asan)
#   make test-tsan       the thread tests under ThreadSanitizer (build/tsan)
#   make fuzz            every tests/fuzz/*.cpp for FUZZ_SECONDS seconds each (clang, libFuzzer)
#   make bench           every bench/*.cpp at -O3
#   make demo            everything, then samples/demo.sh
#   make install PREFIX=/usr/local
#   make clean
#
# Output goes to $(BUILD) (default build/). Never run with -j on the shared 2-core machines
# unless you own them.

# GNU make predefines CC=cc and CXX=g++; honour only values the user gave.
ifeq ($(origin CXX),default)
CXX = g++
endif
ifeq ($(origin CC),default)
CC = gcc
endif
CXX ?= g++
CC ?= gcc
CXXFLAGS ?= -std=c++17 -O2 -g -Wall -Wextra -fPIC
CFLAGS ?= -O2 -g
LDFLAGS ?=
BUILD ?= build
PREFIX ?= /usr/local
FUZZ_SECONDS ?= 60
FUZZ_TIMEOUT ?= 25
# A fixed seed makes a fuzz run repeatable (FUZZ_SEED=0 lets libFuzzer pick one); .ci/run prints
# the one it uses (FUZZ_SEED=random there draws a fresh one).
FUZZ_SEED ?= 1

# Appended to every compile and link line; the sanitizer builds set it.
XFLAGS ?=
# The C example is linked by the C driver (that is the point of it); sanitizer builds use the
# C++ driver because clang's C driver omits the C++ half of the UBSan runtime.
EXAMPLE_LD ?= $(CC)

CSTRICT := -std=c99 -Wall -Wextra -pedantic -Werror
DOCTEST_H ?= /usr/include/doctest/doctest.h
STB_H ?= /usr/include/stb/stb_image.h
THIRD_PARTY_INC := -isystem /usr/include/doctest -isystem /usr/include/stb

SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
SAN_ENV := ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
TSAN_CXX ?= $(shell command -v clang++ >/dev/null 2>&1 && echo clang++ || echo g++)
TSAN_CC ?= $(if $(findstring clang,$(TSAN_CXX)),clang,gcc)
# Address-space randomisation of recent kernels can collide with TSan's fixed shadow layout.
TSAN_RUN = $(shell command -v setarch >/dev/null 2>&1 && setarch $$(uname -m) -R true 2>/dev/null && echo setarch $$(uname -m) -R)

FUZZ_CXX ?= clang++
FUZZ_FLAGS := -std=c++17 -g -O1 -fno-sanitize-recover=all
BENCH_FLAGS := -std=c++17 -O3 -DNDEBUG -g -Wall -Wextra

CLI_SRC := $(wildcard samples/morph_cli.cpp)
EXAMPLE_SRC := $(wildcard samples/example.c)
SAMPLE_HDRS := $(wildcard samples/*.h)
TEST_CXX_SRCS := $(wildcard tests/*.cpp)
TEST_C_SRCS := $(wildcard tests/*.c)
TEST_OBJS := $(TEST_CXX_SRCS:tests/%.cpp=$(BUILD)/obj/tests/%.o) $(TEST_C_SRCS:tests/%.c=$(BUILD)/obj/tests/%.c.o)
FUZZ_SRCS := $(wildcard tests/fuzz/*.cpp)
FUZZ_NAMES := $(notdir $(basename $(FUZZ_SRCS)))
BENCH_SRCS := $(wildcard bench/*.cpp)
BENCH_BINS := $(BENCH_SRCS:bench/%.cpp=$(BUILD)/bench/%)

CLI_BIN := $(if $(CLI_SRC),$(BUILD)/morph)
EXAMPLE_BIN := $(if $(EXAMPLE_SRC),$(BUILD)/example)

.SUFFIXES:
.DELETE_ON_ERROR:
.PHONY: all lib deps check-symbols test test-sanitize test-tsan fuzz fuzz-deps bench bench-peers demo install clean

all: lib $(CLI_BIN) $(EXAMPLE_BIN)

lib: $(BUILD)/libmorph.a $(BUILD)/libmorph.so

# ---------------------------------------------------------------------------------------------
# Third-party headers (doctest for the tests, stb for the samples)

deps:
	@if [ ! -f $(DOCTEST_H) ] || [ ! -f $(STB_H) ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "apt-get update && apt-get install -y doctest-dev libstb-dev"; \
	    apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y doctest-dev libstb-dev || exit 1; \
	  else \
	    echo "morph: missing packages: install doctest-dev libstb-dev (apt-get install doctest-dev libstb-dev)" >&2; \
	    exit 1; \
	  fi; \
	fi

# ---------------------------------------------------------------------------------------------
# Library

# The library's own symbols stay inside it: compiled with hidden visibility (morph.cpp marks the
# morph_ functions for export), the shared library exports morph_* alone (a version script also
# hides the standard library's weak instances) under the SONAME libmorph.so.MAJOR. In the static
# library every internal of morph.cpp has internal linkage; the only other global symbols are
# the weak instances of standard templates (std::mutex, std::thread), which a C++ link merges
# with the application's identical ones by design (`make check-symbols` checks both).
VERSION_OF = $(shell sed -n 's/^\#define MORPH_VERSION_$(1) \([0-9]*\).*/\1/p' morph.h)
MORPH_MAJOR := $(call VERSION_OF,MAJOR)
MORPH_VERSION := $(MORPH_MAJOR).$(call VERSION_OF,MINOR).$(call VERSION_OF,PATCH)
LIB_VISIBILITY := -fvisibility=hidden -fvisibility-inlines-hidden -Wshadow

$(BUILD)/obj/morph.o: morph.cpp morph.h
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(LIB_VISIBILITY) $(XFLAGS) -c morph.cpp -o $@

$(BUILD)/libmorph.a: $(BUILD)/obj/morph.o
	@rm -f $@
	$(AR) rcs $@ $^

$(BUILD)/morph.ver:
	@mkdir -p $(@D)
	printf '{\n  global: morph_*;\n  local: *;\n};\n' > $@

$(BUILD)/libmorph.so: $(BUILD)/obj/morph.o $(BUILD)/morph.ver
	$(CXX) $(CXXFLAGS) $(XFLAGS) -shared -Wl,-soname,libmorph.so.$(MORPH_MAJOR) -Wl,--version-script=$(BUILD)/morph.ver \
	  -o $@ $(BUILD)/obj/morph.o $(LDFLAGS) -lpthread

$(BUILD)/morph.pc: morph.h
	@mkdir -p $(@D)
	printf 'prefix=%s\nlibdir=$${prefix}/lib\nincludedir=$${prefix}/include\n\nName: morph\nDescription: %s\nVersion: %s\nLibs: -L$${libdir} -lmorph\nLibs.private: -lstdc++ -lm -lpthread\nCflags: -I$${includedir}\n' \
	  '$(PREFIX)' 'Sketch-based image morphing and deformation with guaranteed feature correspondence' '$(MORPH_VERSION)' > $@

# ---------------------------------------------------------------------------------------------
# Samples

$(BUILD)/morph: samples/morph_cli.cpp $(SAMPLE_HDRS) morph.h $(BUILD)/libmorph.a | deps
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(XFLAGS) -isystem /usr/include/stb -I. samples/morph_cli.cpp -o $@ \
	  $(BUILD)/libmorph.a $(LDFLAGS) -lpthread -lm

$(BUILD)/obj/samples/example.o: samples/example.c morph.h
	@mkdir -p $(@D)
	$(CC) $(CSTRICT) $(CFLAGS) $(XFLAGS) -I. -c samples/example.c -o $@

$(BUILD)/example: $(BUILD)/obj/samples/example.o $(BUILD)/libmorph.a
	$(EXAMPLE_LD) $(CFLAGS) $(XFLAGS) $< -o $@ $(BUILD)/libmorph.a $(LDFLAGS) -lstdc++ -lm -lpthread

# The shared library exports morph_* alone and has its SONAME; the static library's global
# symbols are morph_* and weak standard-library instances (W/V), nothing of morph's own.
check-symbols: $(BUILD)/libmorph.so $(BUILD)/libmorph.a
	@bad=$$(nm -D --defined-only $(BUILD)/libmorph.so | awk '$$3 !~ /^morph_/' ); \
	if [ -n "$$bad" ]; then echo "morph: libmorph.so exports more than morph_*:"; echo "$$bad"; exit 1; fi; \
	readelf -d $(BUILD)/libmorph.so | grep -q 'SONAME.*libmorph.so.$(MORPH_MAJOR)]' || { echo "morph: libmorph.so has no SONAME libmorph.so.$(MORPH_MAJOR)"; exit 1; }; \
	bad=$$(nm -g -C --defined-only $(BUILD)/libmorph.a | awk 'NF >= 3 && $$2 !~ /^[WVwv]$$/ && $$3 !~ /^morph_/'); \
	if [ -n "$$bad" ]; then echo "morph: libmorph.a has global symbols of its own besides morph_*:"; echo "$$bad"; exit 1; fi; \
	echo "check-symbols: libmorph.so exports $$(nm -D --defined-only $(BUILD)/libmorph.so | grep -c ' morph_') morph_* symbols and nothing else, SONAME libmorph.so.$(MORPH_MAJOR)"

# ---------------------------------------------------------------------------------------------
# Tests

$(BUILD)/obj/tests/%.o: tests/%.cpp morph.h | deps
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(XFLAGS) -MMD -MP -I. $(THIRD_PARTY_INC) -c $< -o $@

$(BUILD)/obj/tests/%.c.o: tests/%.c morph.h
	@mkdir -p $(@D)
	$(CC) $(CSTRICT) $(CFLAGS) $(XFLAGS) -MMD -MP -I. -c $< -o $@

$(BUILD)/tests: $(TEST_OBJS) $(BUILD)/libmorph.a
	$(CXX) $(CXXFLAGS) $(XFLAGS) $(TEST_OBJS) -o $@ $(BUILD)/libmorph.a $(LDFLAGS) -lpthread -lm

-include $(wildcard $(BUILD)/obj/tests/*.d)

test: deps all $(BUILD)/tests check-symbols
	$(BUILD)/tests
ifneq ($(EXAMPLE_BIN),)
	$(EXAMPLE_BIN)
endif
	@if command -v python3 >/dev/null 2>&1 && [ -f samples/python/test_morph.py ]; then \
	  echo "MORPH_LIB=$(BUILD)/libmorph.so python3 samples/python/test_morph.py"; \
	  MORPH_LIB=$(BUILD)/libmorph.so python3 samples/python/test_morph.py; \
	fi

test-sanitize: deps
	$(MAKE) --no-print-directory BUILD=$(BUILD)/asan CXXFLAGS="-std=c++17 -O1 -g -Wall -Wextra -fPIC" \
	  CFLAGS="-O1 -g" XFLAGS="$(SAN)" EXAMPLE_LD="$(CXX)" $(BUILD)/asan/tests $(EXAMPLE_BIN:$(BUILD)/%=$(BUILD)/asan/%)
	$(SAN_ENV) $(BUILD)/asan/tests
ifneq ($(EXAMPLE_BIN),)
	$(SAN_ENV) $(BUILD)/asan/example
endif

# Only the tests that start threads: every such test case is in a test suite named "threads"
# (a TEST_SUITE("threads") block, or `* doctest::test_suite("threads")` on the case); cases whose
# name says "threads" outside such a suite run too.
test-tsan: deps
	$(MAKE) --no-print-directory BUILD=$(BUILD)/tsan CXX=$(TSAN_CXX) CC=$(TSAN_CC) \
	  CXXFLAGS="-std=c++17 -O1 -g -Wall -Wextra -fPIC" CFLAGS="-O1 -g" XFLAGS="-fsanitize=thread" \
	  EXAMPLE_LD="$(TSAN_CXX)" $(BUILD)/tsan/tests
	TSAN_OPTIONS=halt_on_error=1 $(TSAN_RUN) $(BUILD)/tsan/tests -ts='*threads*'
	TSAN_OPTIONS=halt_on_error=1 $(TSAN_RUN) $(BUILD)/tsan/tests -tc='*threads*' -tse='*threads*'

# ---------------------------------------------------------------------------------------------
# Fuzzing (libFuzzer)

fuzz-deps:
	@mkdir -p $(BUILD)/fuzz
	@probe='extern "C" int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n) { (void)d; (void)n; return 0; }'; \
	have() { echo "$$probe" | $(FUZZ_CXX) -x c++ -fsanitize=fuzzer,address,undefined - -o $(BUILD)/fuzz/.probe >/dev/null 2>&1; }; \
	root_apt() { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; }; \
	if ! command -v $(FUZZ_CXX) >/dev/null 2>&1; then \
	  if root_apt; then echo "apt-get install -y clang libclang-rt-14-dev"; \
	    apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y clang libclang-rt-14-dev || exit 1; \
	  else echo "morph: missing packages: install clang libclang-rt-14-dev (apt-get install clang libclang-rt-14-dev)" >&2; exit 1; fi; \
	fi; \
	if ! have; then \
	  if root_apt; then \
	    echo "apt-get install -y libclang-rt-14-dev"; \
	    apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y libclang-rt-14-dev || exit 1; \
	    if ! have; then echo "apt-get install -y libfuzzer-14-dev"; \
	      DEBIAN_FRONTEND=noninteractive apt-get install -y libfuzzer-14-dev || exit 1; fi; \
	    have || { echo "morph: $(FUZZ_CXX) cannot link -fsanitize=fuzzer even after installing libclang-rt-14-dev libfuzzer-14-dev" >&2; exit 1; }; \
	  else echo "morph: missing packages: install libclang-rt-14-dev libfuzzer-14-dev (apt-get install libclang-rt-14-dev libfuzzer-14-dev)" >&2; exit 1; fi; \
	fi; \
	rm -f $(BUILD)/fuzz/.probe

$(BUILD)/obj/fuzz/morph.o: morph.cpp morph.h
	@mkdir -p $(@D)
	$(FUZZ_CXX) $(FUZZ_FLAGS) -fsanitize=fuzzer-no-link,address,undefined -c morph.cpp -o $@

$(BUILD)/fuzz/%: tests/fuzz/%.cpp $(BUILD)/obj/fuzz/morph.o morph.h $(wildcard tests/*.h)
	@mkdir -p $(@D)
	$(FUZZ_CXX) $(FUZZ_FLAGS) -fsanitize=fuzzer,address,undefined -I. -isystem /usr/include/stb $< \
	  $(BUILD)/obj/fuzz/morph.o -o $@ -lpthread

ifeq ($(FUZZ_SRCS),)
fuzz:
	@echo "morph: no fuzz targets in tests/fuzz/, nothing to fuzz"
else
fuzz: fuzz-deps
	@$(MAKE) --no-print-directory $(FUZZ_NAMES:%=$(BUILD)/fuzz/%)
	@for n in $(FUZZ_NAMES); do \
	  corpus=$(BUILD)/fuzz/corpus/$$n; mkdir -p $$corpus $(BUILD)/fuzz/artifacts; \
	  if [ -d tests/fuzz/corpus/$$n ]; then cp -R tests/fuzz/corpus/$$n/. $$corpus/; \
	  else echo "morph: $$n has no corpus (tests/fuzz/corpus/$$n): every target keeps its seeds there" >&2; exit 1; fi; \
	  dict=; if [ -f tests/fuzz/$$n.dict ]; then dict=-dict=tests/fuzz/$$n.dict; fi; \
	  echo "$(BUILD)/fuzz/$$n -max_total_time=$(FUZZ_SECONDS) -timeout=$(FUZZ_TIMEOUT) -seed=$(FUZZ_SEED) $$dict $$corpus"; \
	  $(BUILD)/fuzz/$$n -max_total_time=$(FUZZ_SECONDS) -timeout=$(FUZZ_TIMEOUT) -seed=$(FUZZ_SEED) -print_final_stats=1 \
	    -artifact_prefix=$(BUILD)/fuzz/artifacts/$$n- $$dict $$corpus || exit 1; \
	done
endif

# ---------------------------------------------------------------------------------------------
# Benchmarks

$(BUILD)/obj/bench/morph.o: morph.cpp morph.h
	@mkdir -p $(@D)
	$(CXX) $(BENCH_FLAGS) -fPIC -c morph.cpp -o $@

$(BUILD)/bench/%: bench/%.cpp $(BUILD)/obj/bench/morph.o morph.h tests/fold_pairs.h tests/path_pairs.h
	@mkdir -p $(@D)
	$(CXX) $(BENCH_FLAGS) -I. -isystem /usr/include/stb $< $(BUILD)/obj/bench/morph.o -o $@ -lpthread -lm

ifeq ($(BENCH_SRCS),)
bench:
	@echo "morph: no benchmarks in bench/"
else
bench: $(BENCH_BINS)
	@for b in $(BENCH_BINS); do echo "$$b"; $$b || exit 1; done
endif

# morph's and CGAL's triangulation benchmarks in one go (needs libcgal-dev and ../shared/peers)
bench-peers:
	sh bench/peers.sh

# ---------------------------------------------------------------------------------------------

demo: all
	@[ -f samples/demo.sh ] || { echo "morph: samples/demo.sh not found" >&2; exit 1; }
	BUILD=$(BUILD) sh samples/demo.sh

install: lib $(BUILD)/morph.pc
	install -d $(DESTDIR)$(PREFIX)/include $(DESTDIR)$(PREFIX)/lib $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 644 morph.h $(DESTDIR)$(PREFIX)/include/morph.h
	install -m 644 $(BUILD)/libmorph.a $(DESTDIR)$(PREFIX)/lib/libmorph.a
	install -m 755 $(BUILD)/libmorph.so $(DESTDIR)$(PREFIX)/lib/libmorph.so.$(MORPH_VERSION)
	ln -sf libmorph.so.$(MORPH_VERSION) $(DESTDIR)$(PREFIX)/lib/libmorph.so.$(MORPH_MAJOR)
	ln -sf libmorph.so.$(MORPH_MAJOR) $(DESTDIR)$(PREFIX)/lib/libmorph.so
	install -m 644 $(BUILD)/morph.pc $(DESTDIR)$(PREFIX)/lib/pkgconfig/morph.pc

clean:
	rm -rf $(BUILD)
