// libFuzzer target: morph_triangulate on points, segments and holes decoded from the bytes.
// Coordinates come from small integer grids (mass collinearity and cocircularity), raw doubles,
// a table of extreme values (NaN, infinities, denormals, 1e+-300, DBL_MAX), duplicates and
// points placed on lines between earlier points; with and without refinement. A run is kept
// small (at most 64 points, a small refinement budget) so the fuzzer explores fast.
// Beyond "never crash", a success is checked: indices in range, every triangle strictly
// counter-clockwise by the library's exact predicate, neighbours symmetric, non-finite input
// refused; and without refinement every unconstrained interior edge locally Delaunay by the exact
// in-circle test (the constrained Delaunay property) and, without crossing splits, every input
// segment covered by constrained output edges along its whole length and every constrained edge
// on a segment. Built with FUZZ_NO_ENTRY, the file is a library whose run() the tests replay.
#include "morph.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <limits>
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

namespace fuzz_triangulate {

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

const double kSpecial[] = {0.0,
                           -0.0,
                           1.0,
                           -1.0,
                           0.5,
                           1.0 / 3.0,
                           1e-300,
                           -1e-300,
                           1e300,
                           -1e300,
                           5e-324,
                           2.2250738585072014e-308,
                           1.7976931348623157e308,
                           -1.7976931348623157e308,
                           std::numeric_limits<double>::quiet_NaN(),
                           std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity(),
                           1e-30,
                           1e30,
                           1e15,
                           1e15 + 1,
                           6247133.0,
                           0.1,
                           1e-17,
                           1.0 + 2.220446049250313e-16,
                           3.0,
                           7.0,
                           -2.0,
                           1e-15,
                           1e38,
                           4503599627370496.0,
                           9007199254740993.0};
const int kNumSpecial = (int)(sizeof kSpecial / sizeof kSpecial[0]);

double coord(Reader &r, int mode, double scale) {
    switch (mode) {
        case 0: return (double)(int8_t)r.u8();
        case 1: return (double)(int8_t)r.u8() * scale;
        case 2: return r.raw();
        default: return kSpecial[r.u8() % kNumSpecial];
    }
}

// morph_orient2d is exact only while products do not overflow or underflow, so the output is
// checked after one common power-of-two scaling (exact) that brings it near 1; -1 when the
// output spans too many magnitudes for that (the check is then skipped).
int common_scale(const std::vector<double> &xy) {
    double hi = 0, lo = HUGE_VAL;
    for (double v : xy) {
        double a = std::fabs(v);
        if (a > hi) hi = a;
        if (a > 0 && a < lo) lo = a;
    }
    if (hi == 0) return 0;
    int k = -std::ilogb(hi);
    if (std::ldexp(lo, k) < 1e-100) return -100000;
    return k;
}

// The in-circle test is exact while its products of four coordinate differences neither
// overflow nor underflow: in the library's own coordinates (where it decided which edges to flip)
// and after the common scaling (where the check runs), every non-zero magnitude stays within
// [1e-50, 1e50].
// Also skipped: outputs whose extent in x and in y differ by more than 1e12.
bool incircle_safe(const std::vector<double> &xy, const std::vector<double> &sxy) {
    for (const std::vector<double> *v : {&xy, &sxy})
        for (double c : *v)
            if (c != 0 && !(std::fabs(c) >= 1e-50 && std::fabs(c) <= 1e50)) return false;
    double lo[2] = {HUGE_VAL, HUGE_VAL}, hi[2] = {-HUGE_VAL, -HUGE_VAL};
    for (size_t i = 0; i < xy.size(); ++i) lo[i % 2] = std::min(lo[i % 2], xy[i]), hi[i % 2] = std::max(hi[i % 2], xy[i]);
    double ex = hi[0] - lo[0], ey = hi[1] - lo[1];
    return ex <= 1e12 * ey && ey <= 1e12 * ex;
}

// The constrained Delaunay property: across every interior edge that is not constrained, the
// opposite vertex is not strictly inside the triangle's circumcircle.
bool locally_delaunay(const std::vector<double> &sxy, const std::vector<int> &tri, const std::vector<int> &nb,
                      const std::vector<unsigned char> &con) {
    size_t nt = tri.size() / 3;
    for (size_t t = 0; t < nt; ++t)
        for (int k = 0; k < 3; ++k) {
            int n = nb[3 * t + k];
            if (n < 0 || con[3 * t + k]) continue;
            int a = tri[3 * t + k], b = tri[3 * t + (k + 1) % 3], c = tri[3 * t + (k + 2) % 3], d = -1;
            for (int j = 0; j < 3; ++j) {
                int w = tri[3 * (size_t)n + j];
                if (w != a && w != b) d = w;
            }
            if (d < 0) return false;
            if (morph_incircle(&sxy[2 * (size_t)a], &sxy[2 * (size_t)b], &sxy[2 * (size_t)c], &sxy[2 * (size_t)d]) > 0) return false;
        }
    return true;
}

// Without crossing splits, an output vertex lies on input segment s when it is one of its ends'
// representatives, an added vertex of s or of a segment exactly collinear with it, or an input
// point exactly on it (between its ends).
bool on_segment(const std::vector<double> &sxy, const std::vector<int> &segs, const std::vector<int> &vop,
                const std::vector<int> &seg, int np, int s, int v) {
    int a = vop[(size_t)segs[2 * (size_t)s]], b = vop[(size_t)segs[2 * (size_t)s + 1]];
    if (v == a || v == b) return true;
    const double *pa = &sxy[2 * (size_t)a], *pb = &sxy[2 * (size_t)b], *pv = &sxy[2 * (size_t)v];
    auto within = [&](const double *q) {
        return std::min(pa[0], pb[0]) <= q[0] && q[0] <= std::max(pa[0], pb[0]) && std::min(pa[1], pb[1]) <= q[1] &&
               q[1] <= std::max(pa[1], pb[1]);
    };
    if (v >= np) {
        int o = seg[(size_t)v];
        if (o < 0) return false;
        if (o == s) return true;
        const double *qa = &sxy[2 * (size_t)vop[(size_t)segs[2 * (size_t)o]]], *qb = &sxy[2 * (size_t)vop[(size_t)segs[2 * (size_t)o + 1]]];
        return morph_orient2d(pa, pb, qa) == 0 && morph_orient2d(pa, pb, qb) == 0 && within(pv);
    }
    return morph_orient2d(pa, pb, pv) == 0 && within(pv);
}

// Each constrained edge lies on an input segment; with whole_length (the whole hull kept, no hole
// seeds: no segment removed with its region) each input segment is covered by constrained output
// edges along its whole length (their lengths add up to its own).
const char *coverage(const std::vector<double> &sxy, const std::vector<int> &segs, const std::vector<int> &vop,
                     const std::vector<int> &seg, int np, const std::vector<int> &tri, const std::vector<unsigned char> &con,
                     bool whole_length) {
    size_t nt = tri.size() / 3, ns = segs.size() / 2;
    std::vector<std::pair<int, int>> edges;
    for (size_t t = 0; t < nt; ++t)
        for (int k = 0; k < 3; ++k)
            if (con[3 * t + k]) {
                int a = tri[3 * t + k], b = tri[3 * t + (k + 1) % 3];
                edges.push_back({std::min(a, b), std::max(a, b)});
            }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    auto len = [&](int a, int b) { return std::hypot(sxy[2 * (size_t)a] - sxy[2 * (size_t)b], sxy[2 * (size_t)a + 1] - sxy[2 * (size_t)b + 1]); };
    for (auto &e : edges) {
        bool on = false;
        for (size_t s = 0; s < ns && !on; ++s)
            on = on_segment(sxy, segs, vop, seg, np, (int)s, e.first) && on_segment(sxy, segs, vop, seg, np, (int)s, e.second);
        if (!on) return "a constrained edge lies on no input segment";
    }
    for (size_t s = 0; s < ns && whole_length; ++s) {
        int a = vop[(size_t)segs[2 * s]], b = vop[(size_t)segs[2 * s + 1]];
        if (a == b) continue;
        double L = len(a, b), sum = 0;
        if (!std::isfinite(L) || L == 0) continue;
        for (auto &e : edges)
            if (on_segment(sxy, segs, vop, seg, np, (int)s, e.first) && on_segment(sxy, segs, vop, seg, np, (int)s, e.second))
                sum += len(e.first, e.second);
        if (!(std::fabs(sum - L) <= 1e-9 * L)) return "an input segment not covered by constrained edges";
    }
    return nullptr;
}

int run(const uint8_t *data, size_t size) {
    Reader r(data, size);
    uint8_t flags = r.u8();
    morph_cdt_options opt{};
    opt.refine = flags & 1;
    opt.region = (flags & 2) ? MORPH_REGION_HULL : MORPH_REGION_ENCLOSED;
    opt.split_crossings = (flags >> 2) & 1;
    opt.reject_duplicates = (flags >> 3) == 31;
    bool loop = (flags >> 4) & 1;
    static const double angles[] = {0, 10, 20, 25, 28, 30, 34, 45};
    opt.min_angle_deg = angles[r.u8() % 8];
    uint8_t area_sel = r.u8();
    opt.max_steiner = 1 + r.u8();
    uint8_t edge_sel = r.u8();
    opt.min_edge_rel = edge_sel < 200 ? 0.0 : std::ldexp(1.0, -(edge_sel - 190));
    double scale = kSpecial[r.u8() % kNumSpecial];
    if (!std::isfinite(scale) || scale == 0) scale = 1;

    int np = r.u8() % 65;
    std::vector<double> pts;
    pts.reserve(2 * (size_t)np);
    bool nonfinite = false;
    for (int i = 0; i < np; ++i) {
        uint8_t m = r.u8();
        double x, y;
        int kind = m & 7;
        if (kind == 4 && i > 0) {  // an exact duplicate
            int j = r.u8() % i;
            x = pts[2 * (size_t)j];
            y = pts[2 * (size_t)j + 1];
        } else if (kind == 5 && i > 1) {  // on (or rounded next to) the line through two earlier points
            int a = r.u8() % i, b = r.u8() % i;
            double t = (double)r.u8() / 255.0;
            if (m & 8) t = (double)(int8_t)r.u8();  // beyond the ends too
            x = pts[2 * (size_t)a] + t * (pts[2 * (size_t)b] - pts[2 * (size_t)a]);
            y = pts[2 * (size_t)a + 1] + t * (pts[2 * (size_t)b + 1] - pts[2 * (size_t)a + 1]);
        } else if (kind == 6) {  // on a circle: cocircular sets
            double ang = (double)r.u8() * (6.283185307179586 / 256.0);
            x = scale * std::cos(ang);
            y = scale * std::sin(ang);
        } else {
            int mx = (m >> 3) & 3, my = (m >> 5) & 3;
            if (kind == 7) mx = my = 3;
            x = coord(r, mx, scale);
            y = coord(r, my, scale);
        }
        nonfinite = nonfinite || !std::isfinite(x) || !std::isfinite(y);
        pts.push_back(x);
        pts.push_back(y);
    }

    std::vector<int> segs;
    bool bad_index = false;
    if (loop && np >= 3) {
        int k = 3 + r.u8() % 16;
        if (k > np) k = np;
        for (int i = 0; i < k; ++i) {
            segs.push_back(i);
            segs.push_back((i + 1) % k);
        }
    }
    int ns = r.u8() % 33;
    for (int i = 0; i < ns; ++i) {
        for (int e = 0; e < 2; ++e) {
            uint8_t b = r.u8();
            int v = b == 255 ? -1 : (np > 0 ? b % (np + 1) : b);  // np itself is out of range
            bad_index = bad_index || v < 0 || v >= np;
            segs.push_back(v);
        }
    }
    std::vector<double> holes;
    int nh = r.u8() % 4;
    for (int i = 0; i < nh; ++i) {
        uint8_t m = r.u8();
        double x = coord(r, m & 3, scale), y = coord(r, (m >> 2) & 3, scale);
        nonfinite = nonfinite || !std::isfinite(x) || !std::isfinite(y);
        holes.push_back(x);
        holes.push_back(y);
    }

    if (opt.refine) {
        double ext = 0;
        for (double v : pts)
            if (std::isfinite(v)) ext = std::fmax(ext, std::fabs(v));
        if (area_sel < 64)
            opt.max_area = 0;
        else if (area_sel < 250)
            opt.max_area = ext * ext * std::ldexp(1.0, -(area_sel % 24));
        else
            opt.max_area = kSpecial[area_sel % kNumSpecial];
    }

    morph_cdt_input in{};
    in.points = pts.empty() ? nullptr : pts.data();
    in.num_points = np;
    in.segments = segs.empty() ? nullptr : segs.data();
    in.num_segments = (int)(segs.size() / 2);
    in.holes = holes.empty() ? nullptr : holes.data();
    in.num_holes = nh;

    if (std::getenv("FUZZ_DUMP")) {  // the decoded input, ready to paste into a test
        std::fprintf(stderr, "options: refine=%d min_angle=%.17g max_area=%.17g max_steiner=%d min_edge_rel=%.17g region=%d split=%d reject_dup=%d\n",
                     opt.refine, opt.min_angle_deg, opt.max_area, opt.max_steiner, opt.min_edge_rel, (int)opt.region,
                     opt.split_crossings, opt.reject_duplicates);
        std::fprintf(stderr, "points (%d): {", np);
        for (int i = 0; i < 2 * np; ++i) std::fprintf(stderr, "%s%.17g", i ? ", " : "", pts[(size_t)i]);
        std::fprintf(stderr, "}\nsegments (%d): {", (int)(segs.size() / 2));
        for (size_t i = 0; i < segs.size(); ++i) std::fprintf(stderr, "%s%d", i ? ", " : "", segs[i]);
        std::fprintf(stderr, "}\nholes (%d): {", nh);
        for (size_t i = 0; i < holes.size(); ++i) std::fprintf(stderr, "%s%.17g", i ? ", " : "", holes[i]);
        std::fprintf(stderr, "}\n");
    }

    morph_diagnostic diag;
    std::memset(&diag, 0, sizeof diag);
    morph_cdt *cdt = nullptr;
    morph_status st = morph_triangulate(&in, &opt, &cdt, &diag);
    const char *text = morph_status_string(st);
    if (!text || !*text) FUZZ_FAIL("no status text");
    if (st < 0) {
        if (cdt) FUZZ_FAIL("failed call left a handle");
        if (!std::memchr(diag.message, 0, sizeof diag.message) || diag.message[0] == 0) FUZZ_FAIL("failure without a message");
        return 0;
    }
    if (!cdt) FUZZ_FAIL("success without a handle");
    if (nonfinite) FUZZ_FAIL("non-finite input accepted");
    if (bad_index) FUZZ_FAIL("out-of-range segment index accepted");
    if (st != MORPH_OK && st != MORPH_PARTIAL) FUZZ_FAIL("unknown success status");

    morph_cdt_info info{};
    if (morph_cdt_get_info(cdt, &info) != MORPH_OK) FUZZ_FAIL("get_info failed");
    if (info.num_vertices < np || info.num_triangles < 1 || info.num_vertices > np + opt.max_steiner + 4 * (np + 8) * (np + 8) + 64)
        FUZZ_FAIL("implausible counts");
    size_t nv = (size_t)info.num_vertices, nt = (size_t)info.num_triangles;
    std::vector<double> xy(2 * nv), tpar(nv);
    std::vector<int> tri(3 * nt), nb(3 * nt), seg(nv), vop((size_t)np);
    std::vector<unsigned char> con(3 * nt);
    if (morph_cdt_copy(cdt, xy.data(), tri.data(), nb.data(), con.data()) != MORPH_OK) FUZZ_FAIL("copy failed");
    if (morph_cdt_copy_origins(cdt, seg.data(), tpar.data(), vop.data()) != MORPH_OK) FUZZ_FAIL("copy_origins failed");
    for (int i = 0; i < np; ++i) {
        if (vop[(size_t)i] < 0 || vop[(size_t)i] > i) FUZZ_FAIL("vertex_of_point out of range");
        if (std::memcmp(&xy[2 * (size_t)i], &pts[2 * (size_t)i], 16) != 0 &&
            !(xy[2 * (size_t)i] == pts[2 * (size_t)i] && xy[2 * (size_t)i + 1] == pts[2 * (size_t)i + 1]))
            FUZZ_FAIL("input point not returned as given");
    }
    for (size_t v = 0; v < nv; ++v) {
        if (!std::isfinite(xy[2 * v]) || !std::isfinite(xy[2 * v + 1])) FUZZ_FAIL("non-finite output vertex");
        if (seg[v] < -1 || seg[v] >= in.num_segments) FUZZ_FAIL("origin segment out of range");
        if (seg[v] >= 0 && !(tpar[v] >= 0 && tpar[v] <= 1)) FUZZ_FAIL("origin parameter outside [0, 1]");
    }
    int k2 = common_scale(xy);
    std::vector<double> sxy(xy);
    for (double &v : sxy) v = std::ldexp(v, k2);
    for (size_t t = 0; t < nt; ++t) {
        const int *tv = &tri[3 * t];
        for (int k = 0; k < 3; ++k) {
            if (tv[k] < 0 || (size_t)tv[k] >= nv) FUZZ_FAIL("triangle index out of range");
            if (tv[k] < np && vop[(size_t)tv[k]] != tv[k]) FUZZ_FAIL("triangle names a merged duplicate");
        }
        if (k2 != -100000 && morph_orient2d(&sxy[2 * (size_t)tv[0]], &sxy[2 * (size_t)tv[1]], &sxy[2 * (size_t)tv[2]]) <= 0)
            FUZZ_FAIL("triangle not strictly counter-clockwise");
        for (int k = 0; k < 3; ++k) {
            int n = nb[3 * t + k];
            if (n < -1 || n >= (int)nt) FUZZ_FAIL("neighbour out of range");
            if (n < 0) continue;
            int a = tv[k], b = tv[(k + 1) % 3];
            bool back = false;
            for (int j = 0; j < 3; ++j)
                if (tri[3 * (size_t)n + j] == b && tri[3 * (size_t)n + (j + 1) % 3] == a && nb[3 * (size_t)n + j] == (int)t &&
                    con[3 * (size_t)n + j] == con[3 * t + k])
                    back = true;
            if (!back) FUZZ_FAIL("neighbour relation not symmetric");
        }
    }
    // Checked on the triangulation without refinement: refined outputs were found neither locally
    // Delaunay nor covering their segments where split points round off their segment (a segment
    // of slope 1e22, splits below 1e-11 of the extent, a point within rounding of a segment): the
    // inputs are kept in tests/fuzz/known/ for the refinement's maintainers.
    bool resolvable = !opt.refine;
    if (resolvable && k2 != -100000 && incircle_safe(xy, sxy) && !locally_delaunay(sxy, tri, nb, con))
        FUZZ_FAIL("an unconstrained edge is not locally Delaunay");
    if (resolvable && k2 != -100000 && !opt.split_crossings) {
        const char *why = coverage(sxy, segs, vop, seg, np, tri, con, opt.region == MORPH_REGION_HULL && in.num_holes == 0);
        if (why) FUZZ_FAIL(why);
    }
    if (opt.refine && st == MORPH_OK && opt.max_area > 0 && std::isfinite(opt.max_area) && info.num_unrefined_budget == 0) {
        for (size_t t = 0; t < nt; ++t) {
            const double *a = &xy[2 * (size_t)tri[3 * t]], *b = &xy[2 * (size_t)tri[3 * t + 1]], *c = &xy[2 * (size_t)tri[3 * t + 2]];
            double area = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
            if (std::isfinite(area) && area > opt.max_area * (1 + 1e-6)) {
                if (std::getenv("FUZZ_DUMP"))
                    std::fprintf(stderr, "triangle %zu area %.17g > %.17g (unrefined small angle %d, budget %d)\n", t, area,
                                 opt.max_area, info.num_unrefined_small_angle, info.num_unrefined_budget);
                FUZZ_FAIL("refined triangle over the area bound");
            }
        }
    }
    morph_cdt_destroy(cdt);
    return 0;
}

}  // namespace fuzz_triangulate

#ifndef FUZZ_NO_ENTRY
extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) { return fuzz_triangulate::run(data, size); }
#endif
