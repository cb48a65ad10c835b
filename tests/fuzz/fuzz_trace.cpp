// libFuzzer target: tracing an image decoded from the bytes (sizes up to 64x64, 1, 3 or 4
// channels, a channel index that may be out of range, stride padding, any threshold, invert,
// tolerance and area floor), then pairing the traced shape with itself. The image lives in its
// own heap block of exactly the bytes its view may address, so AddressSanitizer sees any read
// outside it. Invariants: the status is OK, NO_INTERIOR or (for a bad channel) INVALID_ARGUMENT;
// on success every outline has at least 3 points within half a pixel of the image (beyond it
// is outside), the counts are bounded by the cell edges, no two outline edges meet but
// consecutive ones at their shared vertex (exact orientation tests), and pairing the shape
// with itself succeeds with the target a copy of the source.
#include "morph.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#ifndef FUZZ_FAIL
#include <cstdlib>
static void fuzz_fail(const char *msg) {
    std::fprintf(stderr, "invariant failed: %s\n", msg);
    __builtin_trap();
}
#define FUZZ_FAIL(msg) fuzz_fail(msg)
#endif

namespace fuzz_trace {

struct Reader {
    const uint8_t *p;
    size_t n, i = 0;
    Reader(const uint8_t *data, size_t size) : p(data), n(size) {}
    uint8_t u8() { return i < n ? p[i++] : 0; }
};

struct Pt {
    double x, y;
};

int orient(Pt a, Pt b, Pt c) {
    const double pa[2] = {a.x, a.y}, pb[2] = {b.x, b.y}, pc[2] = {c.x, c.y};
    return morph_orient2d(pa, pb, pc);
}

bool on_seg(Pt p, Pt q, Pt r) {
    return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) && std::min(p.y, q.y) <= r.y && r.y <= std::max(p.y, q.y);
}

bool meet(Pt a, Pt b, Pt c, Pt d) {
    int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (o1 * o2 < 0 && o3 * o4 < 0) return true;
    return (o1 == 0 && on_seg(a, b, c)) || (o2 == 0 && on_seg(a, b, d)) || (o3 == 0 && on_seg(c, d, a)) ||
           (o4 == 0 && on_seg(c, d, b));
}

typedef std::vector<std::vector<Pt>> Outlines;

Outlines read(const morph_shape *s) {
    Outlines O;
    for (int i = 0; i < morph_shape_count(s); ++i) {
        int n = 0;
        morph_shape_get(s, i, nullptr, &n, nullptr, 0, nullptr, nullptr);
        std::vector<double> xy(2 * (size_t)n + 2);
        morph_shape_get(s, i, nullptr, nullptr, xy.data(), n, nullptr, nullptr);
        std::vector<Pt> p;
        for (int k = 0; k < n; ++k) p.push_back({xy[2 * k], xy[2 * k + 1]});
        O.push_back(p);
    }
    return O;
}

// Quadratic over all edges: inputs are at most 64x64.
bool simple_and_disjoint(const Outlines &O) {
    struct E {
        size_t o, k;
        Pt a, b;
    };
    std::vector<E> e;
    for (size_t o = 0; o < O.size(); ++o)
        for (size_t k = 0; k < O[o].size(); ++k) e.push_back({o, k, O[o][k], O[o][(k + 1) % O[o].size()]});
    for (size_t i = 0; i < e.size(); ++i)
        for (size_t j = i + 1; j < e.size(); ++j) {
            if (e[i].o == e[j].o) {
                size_t n = O[e[i].o].size(), d = e[j].k - e[i].k;
                if (d == 1 || d == n - 1) continue;
            }
            if (meet(e[i].a, e[i].b, e[j].a, e[j].b)) return false;
        }
    return true;
}

int run(const uint8_t *data, size_t size) {
    Reader r(data, size);
    int w = 1 + r.u8() % 64, h = 1 + r.u8() % 64;
    int ch = (int[]){1, 3, 4}[r.u8() % 3];
    int channel = (int)(r.u8() % 6) - 1; /* -1 .. 4: 4 is always out of range */
    morph_trace_options o;
    std::memset(&o, 0, sizeof o);
    o.threshold = r.u8();
    uint8_t flags = r.u8();
    o.invert = flags & 1;
    static const double tols[] = {0, -1, 0.1, 0.5, 2, 7};
    o.tolerance = tols[(flags >> 1) % 6];
    o.min_area = (flags >> 4) < 8 ? 0.0 : (flags >> 4) * 0.25 - 1.9;
    int pad = r.u8() % 5;
    int stride = w * ch + pad;
    size_t bytes = (size_t)stride * (h - 1) + (size_t)w * ch;
    std::unique_ptr<unsigned char[]> px(new unsigned char[bytes]);
    uint8_t mode = r.u8();
    for (size_t i = 0; i < bytes; ++i) {
        uint8_t b = r.u8();
        px[i] = mode & 1 ? (b & 1 ? 255 : 0) : b; /* binary images make saddles and thin parts */
    }
    morph_image v{px.get(), w, h, stride, ch};
    morph_shape *s = nullptr, *ps = nullptr, *pd = nullptr;
    if (morph_shape_create(nullptr, &s) != MORPH_OK) return 0;
    morph_trace_info info;
    morph_diagnostic d;
    morph_status st = morph_trace(&v, channel, &o, s, &info, &d);
    bool bad_channel = channel >= ch;
    if (bad_channel && st != MORPH_ERR_INVALID_ARGUMENT) FUZZ_FAIL("a channel out of range was not refused");
    if (!bad_channel && st != MORPH_OK && st != MORPH_ERR_NO_INTERIOR) FUZZ_FAIL("unexpected trace status");
    if (st != MORPH_OK && morph_shape_count(s) != 0) FUZZ_FAIL("a failed trace appended outlines");
    if (st == MORPH_OK) {
        Outlines O = read(s);
        if ((int)O.size() != info.num_outlines) FUZZ_FAIL("info counts differ from the shape");
        int points = 0;
        for (const std::vector<Pt> &p : O) {
            if (p.size() < 3) FUZZ_FAIL("an outline with fewer than 3 points");
            for (Pt q : p)
                if (!(q.x >= -0.5 && q.x <= w + 0.5 && q.y >= -0.5 && q.y <= h + 0.5)) FUZZ_FAIL("a point outside the image");
            points += (int)p.size();
        }
        if (points != info.num_points || points > info.num_traced_points) FUZZ_FAIL("point counts");
        if (info.num_traced_points > 2 * (w + 1) * (h + 1) + w + h + 2) FUZZ_FAIL("more crossings than cell edges");
        if (!simple_and_disjoint(O)) FUZZ_FAIL("traced outlines touch or cross");
        morph_shape_create(nullptr, &ps);
        morph_shape_create(nullptr, &pd);
        morph_status sp = morph_pair_outlines(s, s, nullptr, ps, pd, &d);
        if (sp != MORPH_OK) FUZZ_FAIL("a traced shape does not pair with itself");
        if (sp == MORPH_OK) {
            Outlines A = read(ps), B = read(pd);
            if (A.size() != O.size() || B.size() != O.size()) FUZZ_FAIL("pairing lost outlines");
            for (size_t k = 0; k < A.size() && k < B.size(); ++k) {
                if (A[k].size() != B[k].size()) FUZZ_FAIL("paired counts differ");
                for (size_t i = 0; i < A[k].size() && i < B[k].size(); ++i)
                    if (std::fabs(A[k][i].x - B[k][i].x) > 1e-3 || std::fabs(A[k][i].y - B[k][i].y) > 1e-3)
                        FUZZ_FAIL("a shape paired with itself is not mapped onto itself");
            }
        }
    }
    morph_shape_destroy(s);
    morph_shape_destroy(ps);
    morph_shape_destroy(pd);
    return 0;
}

}  // namespace fuzz_trace

#ifndef FUZZ_NO_ENTRY
extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) { return fuzz_trace::run(data, size); }
#endif
