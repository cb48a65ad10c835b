// What the fuzz targets share: the invariant trap (replaced by FUZZ_FAIL when the tests replay
// stored inputs) and the reader that turns the fuzzer's bytes into values.
#ifndef MORPH_FUZZ_COMMON_H
#define MORPH_FUZZ_COMMON_H

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#ifndef FUZZ_FAIL
// An invariant failure traps, unless FUZZ_IGNORE (comma-separated substrings) names it: that
// lets a run look past a known failure for new ones.
static void fuzz_fail(const char *msg) {
    const char *ign = std::getenv("FUZZ_IGNORE");
    while (ign && *ign) {
        const char *end = std::strchr(ign, ',');
        size_t len = end ? (size_t)(end - ign) : std::strlen(ign);
        for (const char *m = msg; len && *m; ++m)
            if (std::strncmp(m, ign, len) == 0) return;
        if (!end) break;
        ign = end + 1;
    }
    std::fprintf(stderr, "invariant failed: %s\n", msg);
    __builtin_trap();
}
#define FUZZ_FAIL(msg) fuzz_fail(msg)
#endif

namespace fuzz_common {

// Bytes in order; zeros once they run out, so every input decodes to something.
struct Reader {
    const uint8_t *p;
    size_t n, i = 0;
    Reader(const uint8_t *data, size_t size) : p(data), n(size) {}
    uint8_t u8() { return i < n ? p[i++] : 0; }
    double raw() {
        uint8_t b[8];
        for (uint8_t &x : b) x = u8();
        double d;
        std::memcpy(&d, b, 8);
        return d;
    }
};

} // namespace fuzz_common

#endif
