// libFuzzer entry for the .morph reader: any byte string must give either two shapes with the
// same number of constraints, or an error with no shape left behind and a well-formed message.
#include "morph.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    morph_shape *src = nullptr, *dst = nullptr;
    morph_file_info info;
    morph_diagnostic diag;
    // the first byte, when present, picks the caller's frame size so `frame` without `size` is reached
    int fw = size > 0 ? (data[0] & 3) * 64 : 0;
    morph_status st = morph_parse(reinterpret_cast<const char *>(data), size, fw, fw / 2 + 1, nullptr, &src, &dst,
                                  &info, &diag);
    if (st == MORPH_OK) {
        if (!src || !dst || morph_shape_count(src) != morph_shape_count(dst) ||
            morph_shape_count(src) != info.num_constraints)
            std::abort();
    } else {
        if (src || dst) std::abort();
        if (st == MORPH_ERR_PARSE) {
            char prefix[32];
            std::snprintf(prefix, sizeof prefix, "%d:%d: ", diag.line, diag.column);
            if (diag.line < 1 || diag.column < 1 || std::strncmp(diag.message, prefix, std::strlen(prefix)) != 0)
                std::abort();
        } else if (st != MORPH_ERR_OUT_OF_MEMORY) {
            std::abort();
        }
    }
    morph_shape_destroy(src);
    morph_shape_destroy(dst);
    return 0;
}
