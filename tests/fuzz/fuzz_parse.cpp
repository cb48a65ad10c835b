// libFuzzer entry for the .morph reader: any byte string must give either two shapes with the
// same number of constraints, or an error with no shape left behind and a well-formed message.
// Built with FUZZ_NO_ENTRY, the file is a library whose run() the tests replay.
#include "morph.h"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#ifndef FUZZ_FAIL
static void fuzz_parse_fail(const char *msg) {
    std::fprintf(stderr, "invariant failed: %s\n", msg);
    std::abort();
}
#define FUZZ_FAIL(msg) fuzz_parse_fail(msg)
#endif

namespace fuzz_parse {

int run(const uint8_t *data, size_t size) {
    morph_shape *src = nullptr, *dst = nullptr;
    morph_file_info info;
    morph_diagnostic diag;
    // the first byte, when present, picks the caller's frame size so `frame` without `size` is reached
    int fw = size > 0 ? (data[0] & 3) * 64 : 0;
    morph_status st = morph_parse(reinterpret_cast<const char *>(data), size, fw, fw / 2 + 1, nullptr, &src, &dst,
                                  &info, &diag);
    if (st == MORPH_OK) {
        if (!src || !dst) FUZZ_FAIL("success without shapes");
        else if (morph_shape_count(src) != morph_shape_count(dst) || morph_shape_count(src) != info.num_constraints)
            FUZZ_FAIL("shapes differ in constraint count or from the info");
    } else {
        if (src || dst) FUZZ_FAIL("failed parse left a shape");
        if (st == MORPH_ERR_PARSE) {
            char prefix[32];
            std::snprintf(prefix, sizeof prefix, "%d:%d: ", diag.line, diag.column);
            if (diag.line < 1 || diag.column < 1 || std::strncmp(diag.message, prefix, std::strlen(prefix)) != 0)
                FUZZ_FAIL("parse error without its line:column prefix");
        } else if (st != MORPH_ERR_OUT_OF_MEMORY) {
            FUZZ_FAIL("a status other than parse error or out of memory");
        }
    }
    morph_shape_destroy(src);
    morph_shape_destroy(dst);
    return 0;
}

}  // namespace fuzz_parse

#ifndef FUZZ_NO_ENTRY
extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) { return fuzz_parse::run(data, size); }
#endif
