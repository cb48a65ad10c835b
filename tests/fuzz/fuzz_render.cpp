// libFuzzer target: rendering from one small fixed map with image views, strides, channel counts
// and options decoded from the bytes (sizes up to 64x64, negative and short strides, null data,
// t and w anywhere including NaN and infinities, every background, fill and quality value, row
// ranges inside and outside the image, 0-2 worker threads), through morph_render_frame,
// morph_render_deform and morph_mesh_export. Every image lives in its own heap block of exactly
// the bytes its view may address, so AddressSanitizer sees any access outside it; stride padding
// and rows outside the requested range must also stay untouched.
#include "morph.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#ifndef FUZZ_FAIL
#include <cstdlib>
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

namespace fuzz_render {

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

// The map every run renders from: built once, kept for the process.
const morph_map *the_map() {
    static morph_map *map = nullptr;
    static bool tried = false;
    if (tried) return map;
    tried = true;
    morph_shape *s = nullptr, *d = nullptr;
    morph_shape_create(nullptr, &s);
    morph_shape_create(nullptr, &d);
    const double bs[] = {8, 8, 56, 8, 56, 56, 8, 56}, bd[] = {10, 6, 58, 12, 54, 58, 6, 52};
    const double ss[] = {16, 30, 30, 34, 46, 28}, sd[] = {15, 28, 31, 35, 47, 29};
    const double ps[] = {30, 16}, pd[] = {33, 17};
    morph_shape_add(s, MORPH_BOUNDARY, bs, 4, nullptr, nullptr);
    morph_shape_add(d, MORPH_BOUNDARY, bd, 4, nullptr, nullptr);
    morph_shape_add(s, MORPH_STROKE, ss, 3, nullptr, nullptr);
    morph_shape_add(d, MORPH_STROKE, sd, 3, nullptr, nullptr);
    morph_shape_add(s, MORPH_POINT, ps, 1, nullptr, nullptr);
    morph_shape_add(d, MORPH_POINT, pd, 1, nullptr, nullptr);
    morph_shape_add_circle(s, 36, 46, 5, 0, nullptr, nullptr);
    morph_shape_add_circle(d, 34, 46, 5.5, 10, nullptr, nullptr);
    morph_map_options o{};
    o.spacing = 6;
    if (morph_map_build(s, d, &o, &map, nullptr) != MORPH_OK) map = nullptr;
    morph_shape_destroy(s);
    morph_shape_destroy(d);
    if (!map) FUZZ_FAIL("the fixed map does not build");
    return map;
}

// An image whose heap block holds exactly what its view may address (or one byte when the view
// is unusable), filled from a seed; `before` keeps a copy to detect writes.
struct Image {
    std::unique_ptr<unsigned char[]> block;
    size_t bytes = 0;
    morph_image v{};
    std::vector<unsigned char> before;
    bool valid_view = false;
};

void make_image(Reader &r, Image &im, bool allow_null) {
    uint8_t a = r.u8(), b = r.u8(), c = r.u8(), s = r.u8();
    int w = (int)(a % 66) - 1, h = (int)(b % 66) - 1;  // -1 .. 64
    int ch = c % 6;                                    // 0 .. 5
    if ((c >> 3) == 31) w = 0x7FFFFFF0;                // sizes that overflow int arithmetic
    long long row = (long long)w * ch;
    long long st;
    switch (s & 7) {
        case 0: case 1: case 2: st = 0; break;
        case 3: st = row + (s >> 3); break;        // padded
        case 4: st = row - 1 - (s >> 5); break;    // short
        case 5: st = -row; break;                  // negative
        case 6: st = (int)(int8_t)r.u8() * 4; break;
        default: st = row + 64 * (s >> 3); break;
    }
    int stride = (int)(st > 0x7FFFFFFF ? 0x7FFFFFFF : st < -0x7FFFFFFF ? -0x7FFFFFFF : st);
    im.v.width = w;
    im.v.height = h;
    im.v.channels = ch;
    im.v.stride = stride;
    long long eff = stride ? stride : row;
    im.valid_view = w > 0 && h > 0 && (ch == 1 || ch == 3 || ch == 4) && eff >= row && row < (1LL << 30);
    im.bytes = im.valid_view ? (size_t)((h - 1) * eff + row) : 1;
    im.block.reset(new unsigned char[im.bytes]);
    uint8_t seed = r.u8();
    for (size_t k = 0; k < im.bytes; ++k) im.block[k] = (unsigned char)(k * 29 + seed + (k >> 7) * 3);
    im.v.data = (allow_null && (a & 0x80) && (b & 0x80)) ? nullptr : im.block.get();
    im.before.assign(im.block.get(), im.block.get() + im.bytes);
}

// An output of the same geometry as `like` (deformations need one), with its own block.
void make_like(const Image &like, Image &im, uint8_t seed) {
    im.v = like.v;
    im.valid_view = like.valid_view;
    im.bytes = like.bytes;
    im.block.reset(new unsigned char[im.bytes]);
    for (size_t k = 0; k < im.bytes; ++k) im.block[k] = (unsigned char)(k * 13 + seed);
    im.v.data = like.v.data ? im.block.get() : nullptr;
    im.before.assign(im.block.get(), im.block.get() + im.bytes);
}

double param(Reader &r) {
    uint8_t m = r.u8();
    static const double special[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                                     -std::numeric_limits<double>::infinity(), -1.0, 2.0, 1e300, -0.0, 1.0, 0.0, 0.5};
    if (m < 200) return (double)r.u8() / 255.0;
    if (m < 250) return special[m % 10];
    return r.raw();
}

// Bytes that no call may touch: stride padding, and rows outside [rb, re).
void check_untouched(const Image &im, int rb, int re, bool whole) {
    if (!im.valid_view) {
        if (std::memcmp(im.block.get(), im.before.data(), im.bytes)) FUZZ_FAIL("an unusable view was written");
        return;
    }
    long long row = (long long)im.v.width * im.v.channels;
    long long eff = im.v.stride ? im.v.stride : row;
    for (size_t k = 0; k < im.bytes; ++k) {
        long long y = (long long)k / eff, x = (long long)k % eff;
        bool writable = !whole && x < row && y >= rb && y < re;
        if (!writable && im.block[k] != im.before[k]) FUZZ_FAIL("a byte outside the written rows changed");
    }
}

int run(const uint8_t *data, size_t size) {
    const morph_map *map = the_map();
    if (!map) return 0;
    Reader r(data, size);
    uint8_t op = r.u8();
    morph_render_options opt{};
    opt.t = param(r);
    opt.w = param(r);
    uint8_t bg = r.u8();
    opt.background = (morph_background)(bg % 6 == 5 ? (bg & 0x80 ? 0x7FFFFFFE : 5) : bg % 6);
    for (unsigned char &c : opt.color) c = r.u8();
    uint8_t q = r.u8();
    opt.quality = (morph_quality)(q % 3);
    opt.no_antialias = (q >> 2) & 1;
    opt.threads = (q >> 3) % 3;
    uint8_t rows = r.u8();
    if (rows & 1) {
        opt.row_begin = (int)(int8_t)r.u8();
        opt.row_end = (int)(int8_t)r.u8();
    }
    Image src, dst, out, back;
    make_image(r, src, true);
    make_image(r, dst, true);
    make_image(r, out, true);
    if (op % 3 == 1 && (rows & 4)) make_like(src, out, r.u8());
    bool with_bg = (rows >> 1) & 1;
    if (with_bg) {
        make_image(r, back, true);
        opt.background_image = &back.v;
    }

    morph_status st = MORPH_OK;
    switch (op % 3) {
        case 0:
            st = morph_render_frame(map, &src.v, &dst.v, &out.v, (op & 0x80) ? nullptr : &opt);
            break;
        case 1: {
            morph_fill fill = (morph_fill)((op >> 2) % 5);
            double ms = -1;
            bool alias = ((op >> 5) & 3) == 3;
            st = morph_render_deform(map, &src.v, alias ? &src.v : &out.v, fill, (op & 0x80) ? nullptr : &opt, &ms);
            if (st >= 0 && alias) FUZZ_FAIL("deform accepted an aliased output");
            break;
        }
        default: {
            int nv = 0, nt = 0;
            if (morph_mesh_export_size(map, &nv, &nt) != MORPH_OK) FUZZ_FAIL("export_size failed");
            int cv = nv + (int)(int8_t)r.u8() % 4, ct = nt + (int)(int8_t)r.u8() % 4;
            if (cv < 0) cv = 0;
            if (ct < 0) ct = 0;
            uint8_t which = r.u8();
            std::vector<float> pos(2 * (size_t)cv), us(2 * (size_t)cv), ud(2 * (size_t)cv);
            std::vector<uint32_t> idx(3 * (size_t)ct);
            int sw = (int)(int8_t)r.u8(), sh = (int)(int8_t)r.u8();
            st = morph_mesh_export(map, opt.t, sw, sh, src.v.width, src.v.height, (which & 1) ? pos.data() : nullptr,
                                   (which & 2) ? us.data() : nullptr, (which & 4) ? ud.data() : nullptr, cv,
                                   (which & 8) ? idx.data() : nullptr, ct);
            bool needs_v = (which & 7) != 0, needs_t = (which & 8) != 0;
            if (st == MORPH_OK && ((needs_v && cv < nv) || (needs_t && ct < nt))) FUZZ_FAIL("export accepted a short buffer");
            if (st == MORPH_OK && (which & 8))
                for (int k = 0; k < 3 * nt; ++k)
                    if (idx[(size_t)k] >= (uint32_t)nv) FUZZ_FAIL("export index out of range");
            break;
        }
    }
    if (!morph_status_string(st)) FUZZ_FAIL("no status text");
    // Inputs are never written; the output only inside its rows.
    check_untouched(src, 0, 0, !(op % 3 == 1 && ((op >> 5) & 3) == 3 && st >= 0));
    check_untouched(dst, 0, 0, true);
    if (with_bg) check_untouched(back, 0, 0, true);
    if (op % 3 != 2) {
        if (st < 0) {
            check_untouched(out, 0, 0, true);
        } else {
            int rb = 0, re = out.v.height;
            if (op % 3 == 0 && !(op & 0x80) && (opt.row_begin || opt.row_end)) {
                rb = opt.row_begin;
                re = opt.row_end;
            }
            check_untouched(out, rb, re, false);
        }
    }
    return 0;
}

}  // namespace fuzz_render

#ifndef FUZZ_NO_ENTRY
extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) { return fuzz_render::run(data, size); }
#endif
