// The doctest runner for build/tests. Test cases live in the other tests/*.cpp files; run
// `build/tests --help` for filters (-tc=, -ts=, -sf=) and `-d` for per-case timings.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include "doctest.h"

#include "morph.h"

#include <cstddef>

extern "C" int morph_c_api_smoke(void);
extern "C" void morph_c_api_sizes(size_t out[8]);

TEST_CASE("C API: the header used from C99 works (tests/c_api.c)") {
    CHECK(morph_c_api_smoke() == 0);
}

TEST_CASE("C API: struct layouts agree between the C and the C++ compiler") {
    size_t c[8];
    morph_c_api_sizes(c);
    CHECK(c[0] == sizeof(morph_diagnostic));
    CHECK(c[1] == sizeof(morph_cdt_input));
    CHECK(c[2] == sizeof(morph_cdt_options));
    CHECK(c[3] == sizeof(morph_cdt_info));
    CHECK(c[4] == sizeof(morph_map_options));
    CHECK(c[5] == sizeof(morph_map_info));
    CHECK(c[6] == sizeof(morph_render_options));
    CHECK(c[7] == sizeof(morph_status));
}

TEST_CASE("version: header macro and library agree") {
    CHECK(morph_version() == MORPH_VERSION);
    CHECK(MORPH_VERSION == MORPH_VERSION_MAJOR * 10000 + MORPH_VERSION_MINOR * 100 + MORPH_VERSION_PATCH);
}
