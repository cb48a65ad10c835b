// The bad-input matrix: every public function of morph.h called with null handles and pointers,
// bad counts, non-finite and extreme coordinates, degenerate and crossing geometry, mismatched
// shapes, unusable image views and out-of-range parameters. Each row states the status morph.h
// documents (a set where the header leaves the choice open, empty where it promises nothing but
// "no crash, valid output"), and every output buffer sits between guard bytes that must survive.
// A failed call must leave *out NULL and, when given a diagnostic, a non-empty message.
#include "doctest.h"

#include "morph.h"
#include "isolate.h"
#include "check_map.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <csignal>

#include <sys/wait.h>
#include <unistd.h>

// The fuzz targets are compiled in as libraries so their stored inputs (seeds and every input
// that once crashed) replay here as regression tests. Each input runs in a forked child, so one
// that still crashes the library fails its check instead of ending the test run; invariant
// failures are collected as text and reported by the parent.
namespace fuzz_replay {
std::string failures;
}
#define FUZZ_NO_ENTRY 1
#define FUZZ_FAIL(msg) (fuzz_replay::failures += std::string(msg) + "; ")
#include "fuzz/fuzz_map.cpp"
#include "fuzz/fuzz_parse.cpp"
#include "fuzz/fuzz_render.cpp"
#include "fuzz/fuzz_triangulate.cpp"
#include "fuzz/fuzz_trace.cpp"

namespace bad_input {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();
using Pts = std::vector<double>;
using Segs = std::vector<int>;
using Statuses = std::vector<morph_status>;

// Invalid enum values are passed in range of the enum's C++ representation (0 .. 2^31-1): a
// negative one is undefined behaviour in C++ before the library can look at it.
const Statuses kAny = {};  // no status promised: only no crash, guards intact, valid output on success
const morph_status OK = MORPH_OK;
const morph_status INVALID = MORPH_ERR_INVALID_ARGUMENT;
const morph_status IMAGE = MORPH_ERR_IMAGE;

struct Row {
    std::string name;
    Statuses expect;
    bool diag;
    std::function<morph_status(morph_diagnostic *)> call;
};

std::vector<Row> g_rows;

void row(std::string name, Statuses expect, std::function<morph_status(morph_diagnostic *)> call) {
    g_rows.push_back(Row{std::move(name), std::move(expect), true, std::move(call)});
}
// For functions that take no diagnostic.
void row_nodiag(std::string name, Statuses expect, std::function<morph_status()> call) {
    g_rows.push_back(Row{std::move(name), std::move(expect), false, [call](morph_diagnostic *) { return call(); }});
}

std::string status_text(morph_status s) {
    return std::to_string((int)s) + " (" + morph_status_string(s) + ")";
}

std::string statuses_text(const Statuses &v) {
    std::string s;
    for (morph_status x : v) s += (s.empty() ? "" : " | ") + status_text(x);
    return s;
}

// A typed buffer with guard bytes on both sides; the body is pre-filled so untouched slots show.
template <class T>
struct Guarded {
    static constexpr size_t G = 64;
    std::vector<unsigned char> raw;
    size_t n;
    explicit Guarded(size_t count) : raw(2 * G + count * sizeof(T)), n(count) {
        for (size_t i = 0; i < raw.size(); ++i) raw[i] = (unsigned char)(0xC3 ^ (i * 131));
        snap = raw;
    }
    T *data() { return reinterpret_cast<T *>(raw.data() + G); }
    T &operator[](size_t i) { return data()[i]; }
    bool guards_intact() const {
        return std::equal(raw.begin(), raw.begin() + G, snap.begin()) &&
               std::equal(raw.end() - G, raw.end(), snap.end() - G);
    }
    bool unchanged() const { return raw == snap; }
    std::vector<unsigned char> snap;
};

// A guarded 8-bit image view. The body holds what a view of this geometry can legally address;
// bytes past each row (stride padding) and the guards must never be written.
struct Img {
    static constexpr size_t G = 256;
    std::vector<unsigned char> raw, snap;
    morph_image v{};
    size_t body = 0;
    Img(int w, int h, int c, int stride = 0, unsigned seed = 1, bool null_data = false, size_t body_bytes = 0) {
        v.width = w;
        v.height = h;
        v.channels = c;
        v.stride = stride;
        if (body_bytes) {
            body = body_bytes;
        } else {
            long long row = (long long)std::max(w, 0) * std::max(c, 0);
            long long eff = stride > 0 ? stride : row;
            body = (size_t)(std::max(eff, row) * std::max(h, 0));
            if (body == 0) body = 16;
        }
        raw.resize(body + 2 * G);
        for (size_t i = 0; i < raw.size(); ++i) {
            size_t k = i >= G ? i - G : 0;
            long long row_bytes = std::max(1LL, (long long)std::max(w, 1) * std::max(c, 1));
            long long eff = stride > 0 ? stride : row_bytes;
            size_t y = (size_t)(k / (size_t)eff), x = (size_t)(k % (size_t)eff);
            raw[i] = (unsigned char)((x * 7 + y * 13 + seed * 61 + ((x ^ y) & 8) * 9) & 255);
        }
        v.data = null_data ? nullptr : raw.data() + G;
        snap = raw;
    }
    Img(const Img &) = delete;
    Img &operator=(const Img &) = delete;
    size_t eff_stride() const { return (size_t)(v.stride > 0 ? v.stride : v.width * v.channels); }
    bool unchanged() const { return raw == snap; }
    // True when no byte outside rows [rb, re) x [0, width * channels) changed.
    bool changed_only_in_rows(int rb, int re) const {
        if (!std::equal(raw.begin(), raw.begin() + G, snap.begin())) return false;
        if (!std::equal(raw.end() - G, raw.end(), snap.end() - G)) return false;
        size_t es = eff_stride(), row = (size_t)v.width * v.channels;
        for (size_t k = 0; k < body; ++k) {
            size_t y = k / es, x = k % es;
            bool writable = (int)y >= rb && (int)y < re && x < row && (int)y < v.height;
            if (!writable && raw[G + k] != snap[G + k]) return false;
        }
        return true;
    }
    bool changed_only_inside() const { return changed_only_in_rows(0, v.height); }
    bool same_pixels(const Img &o) const {
        if (o.v.width != v.width || o.v.height != v.height || o.v.channels != v.channels) return false;
        size_t row = (size_t)v.width * v.channels;
        for (int y = 0; y < v.height; ++y)
            if (std::memcmp(raw.data() + G + y * eff_stride(), o.raw.data() + G + y * o.eff_stride(), row)) return false;
        return true;
    }
    bool any_pixel_changed() const {
        return raw != snap;
    }
};

// ---------------------------------------------------------------------------------------------
// Triangulation rows

struct TriCase {
    Pts pts;
    Segs segs;
    Pts holes;
    morph_cdt_options opt{};
    bool null_input = false, null_out = false, null_points = false, null_segments = false, null_holes = false;
    int num_points = -2, num_segments = -2, num_holes = -2;  // -2: from the vectors
};

// Runs morph_triangulate; on success checks the output through guarded copies (indices in range,
// every triangle counter-clockwise by the exact predicate, neighbours symmetric, input points
// returned as given). extra sees the status, diagnostic and info.
morph_status run_tri(const TriCase &c, morph_diagnostic *d,
                     std::function<void(morph_status, const morph_diagnostic *, const morph_cdt_info &)> extra = {}) {
    morph_cdt_input in{};
    int np = c.num_points != -2 ? c.num_points : (int)(c.pts.size() / 2);
    in.points = c.null_points ? nullptr : c.pts.data();
    in.num_points = np;
    in.segments = c.null_segments ? nullptr : (c.segs.empty() ? nullptr : c.segs.data());
    in.num_segments = c.num_segments != -2 ? c.num_segments : (int)(c.segs.size() / 2);
    in.holes = c.null_holes ? nullptr : (c.holes.empty() ? nullptr : c.holes.data());
    in.num_holes = c.num_holes != -2 ? c.num_holes : (int)(c.holes.size() / 2);
    static char sentinel;
    morph_cdt *out = reinterpret_cast<morph_cdt *>(&sentinel);
    morph_status st = morph_triangulate(c.null_input ? nullptr : &in, &c.opt, c.null_out ? nullptr : &out, d);
    morph_cdt_info info{};
    if (c.null_out) {
        // nothing to look at
    } else if (st < 0) {
        CHECK_MESSAGE(out == nullptr, "a failed morph_triangulate must set *out to NULL");
        if (out == reinterpret_cast<morph_cdt *>(&sentinel)) out = nullptr;
    } else {
        REQUIRE_MESSAGE(out != nullptr, "morph_triangulate succeeded without a handle");
        REQUIRE(out != reinterpret_cast<morph_cdt *>(&sentinel));
        CHECK(morph_cdt_get_info(out, &info) == MORPH_OK);
        CHECK(info.num_vertices >= np);
        CHECK(info.num_triangles >= 1);
        CHECK(info.num_duplicates >= 0);
        CHECK(info.num_steiner >= 0);
        int nv = info.num_vertices, nt = info.num_triangles;
        if (nv >= 0 && nt >= 0 && nv < 50000000 && nt < 100000000) {
            Guarded<double> xy(2 * (size_t)nv);
            Guarded<int> tri(3 * (size_t)nt), nb(3 * (size_t)nt);
            Guarded<unsigned char> con(3 * (size_t)nt);
            CHECK(morph_cdt_copy(out, xy.data(), tri.data(), nb.data(), con.data()) == MORPH_OK);
            CHECK_MESSAGE(xy.guards_intact(), "morph_cdt_copy wrote outside xy");
            CHECK_MESSAGE(tri.guards_intact(), "morph_cdt_copy wrote outside triangles");
            CHECK_MESSAGE(nb.guards_intact(), "morph_cdt_copy wrote outside neighbors");
            CHECK_MESSAGE(con.guards_intact(), "morph_cdt_copy wrote outside constrained");
            Guarded<int> seg((size_t)nv), vop((size_t)std::max(np, 0));
            Guarded<double> tt((size_t)nv);
            CHECK(morph_cdt_copy_origins(out, seg.data(), tt.data(), vop.data()) == MORPH_OK);
            CHECK(seg.guards_intact());
            CHECK(tt.guards_intact());
            CHECK(vop.guards_intact());
            // The exact predicate needs products that neither overflow nor underflow: check on
            // a copy scaled by one power of two (exact) when the output's magnitudes allow it.
            double hi = 0, lo = HUGE_VAL;
            for (size_t k = 0; k < 2 * (size_t)nv; ++k) {
                double a = std::fabs(xy[k]);
                hi = std::max(hi, a);
                if (a > 0) lo = std::min(lo, a);
            }
            int sk = hi > 0 ? -std::ilogb(hi) : 0;
            bool can_check = hi == 0 || std::ldexp(lo, sk) >= 1e-100;
            std::vector<double> sxy(2 * (size_t)nv);
            for (size_t k = 0; k < sxy.size(); ++k) sxy[k] = std::ldexp(xy[k], sk);
            int bad_index = 0, bad_orient = 0, bad_nb = 0, bad_pos = 0, bad_vop = 0;
            for (int i = 0; i < np; ++i) {
                int v = vop[(size_t)i];
                if (v < 0 || v > i) { ++bad_vop; continue; }
                if (std::memcmp(&xy[2 * (size_t)i], &c.pts[2 * (size_t)i], 2 * sizeof(double)) != 0) ++bad_pos;
            }
            for (int t = 0; t < nt; ++t) {
                const int *tv = &tri[3 * (size_t)t];
                bool in_range = true;
                for (int k = 0; k < 3; ++k) in_range = in_range && tv[k] >= 0 && tv[k] < nv;
                if (!in_range) { ++bad_index; continue; }
                if (can_check && morph_orient2d(&sxy[2 * (size_t)tv[0]], &sxy[2 * (size_t)tv[1]], &sxy[2 * (size_t)tv[2]]) <= 0)
                    ++bad_orient;
                for (int k = 0; k < 3; ++k) {
                    int n = nb[3 * (size_t)t + k];
                    if (n < 0) continue;
                    if (n >= nt) { ++bad_nb; continue; }
                    int a = tv[k], b = tv[(k + 1) % 3];
                    bool found = false;
                    for (int j = 0; j < 3; ++j)
                        if (tri[3 * (size_t)n + j] == b && tri[3 * (size_t)n + (j + 1) % 3] == a) {
                            found = nb[3 * (size_t)n + j] == t && con[3 * (size_t)n + j] == con[3 * (size_t)t + k];
                        }
                    if (!found) ++bad_nb;
                }
            }
            CHECK_MESSAGE(bad_vop == 0, "vertex_of_point out of range: " << bad_vop);
            CHECK_MESSAGE(bad_pos == 0, "input points not returned bit-exactly: " << bad_pos);
            CHECK_MESSAGE(bad_index == 0, "triangle indices out of range: " << bad_index);
            CHECK_MESSAGE(bad_orient == 0, "triangles not strictly counter-clockwise: " << bad_orient);
            CHECK_MESSAGE(bad_nb == 0, "neighbour/constraint flags not symmetric: " << bad_nb);
        }
    }
    if (extra) extra(st, d, info);
    if (out && out != reinterpret_cast<morph_cdt *>(&sentinel)) morph_cdt_destroy(out);
    return st;
}

TriCase hull(Pts p) {
    TriCase c;
    c.pts = std::move(p);
    c.opt.region = MORPH_REGION_HULL;
    return c;
}

TriCase square_with(Segs extra_segs = {}) {
    TriCase c;
    c.pts = {0, 0, 10, 0, 10, 10, 0, 10, 2, 7};
    c.segs = {0, 1, 1, 2, 2, 3, 3, 0};
    c.segs.insert(c.segs.end(), extra_segs.begin(), extra_segs.end());
    return c;
}

void tri_row(const std::string &name, Statuses expect, TriCase c,
             std::function<void(morph_status, const morph_diagnostic *, const morph_cdt_info &)> extra = {}) {
    auto cp = std::make_shared<TriCase>(std::move(c));
    row("triangulate: " + name, std::move(expect), [cp, extra](morph_diagnostic *d) { return run_tri(*cp, d, extra); });
}

// For inputs that once took the library down (out-of-bounds reads found by the fuzzer): the
// call runs in a forked child so a relapse fails this row instead of ending the test run
// (sanitizer builds abort on the first report). The output checks of run_tri are not repeated.
void tri_row_isolated(const std::string &name, Statuses expect, TriCase c) {
    auto cp = std::make_shared<TriCase>(std::move(c));
    row("triangulate: " + name, std::move(expect), [cp](morph_diagnostic *d) {
        Isolated r = run_isolated([&]() {
            morph_cdt_input in{};
            in.points = cp->pts.data();
            in.num_points = (int)(cp->pts.size() / 2);
            in.segments = cp->segs.data();
            in.num_segments = (int)(cp->segs.size() / 2);
            in.holes = cp->holes.empty() ? nullptr : cp->holes.data();
            in.num_holes = (int)(cp->holes.size() / 2);
            morph_cdt *out = nullptr;
            morph_diagnostic dd{};
            morph_status st = morph_triangulate(&in, &cp->opt, &out, &dd);
            morph_cdt_destroy(out);
            std::string bytes((const char *)&st, sizeof st);
            bytes.append((const char *)&dd, sizeof dd);
            return bytes;
        });
        morph_status st = (morph_status)-999;
        morph_diagnostic dd{};
        bool got = r.out.size() == sizeof st + sizeof dd;
        if (got) {
            std::memcpy(&st, r.out.data(), sizeof st);
            std::memcpy(&dd, r.out.data() + sizeof st, sizeof dd);
        }
        if (r.signal || !got || r.exit_code != 0) {
            if (r.signal)
                FAIL_CHECK("the call crashed (signal " << r.signal << ")");
            else
                FAIL_CHECK("the call ended the process (exit status " << r.exit_code << ", a sanitizer report?)");
            if (d) {
                std::snprintf(d->message, sizeof d->message, "crashed");
                d->status = st;
            }
            return st;
        }
        if (d) *d = dd;
        return st;
    });
}

void add_triangulate_rows() {
    {
        TriCase c = hull({0, 0, 1, 0, 0, 1});
        c.null_input = true;
        tri_row("input NULL", {INVALID}, c);
    }
    {
        TriCase c = hull({0, 0, 1, 0, 0, 1});
        c.null_out = true;
        tri_row("out NULL", {INVALID}, c);
    }
    {
        TriCase c = hull({0, 0, 1, 0, 0, 1});
        c.num_points = -1;
        tri_row("num_points -1", {INVALID}, c);
    }
    {
        TriCase c = hull({0, 0, 1, 0, 0, 1});
        c.num_points = INT_MIN;
        tri_row("num_points INT_MIN", {INVALID}, c);
    }
    {
        TriCase c = hull({});
        c.null_points = true;
        c.num_points = 0;
        tri_row("zero points", {INVALID, MORPH_ERR_DEGENERATE_INPUT}, c);
    }
    {
        TriCase c = hull({0, 0, 1, 0, 0, 1});
        c.null_points = true;
        tri_row("points NULL with 3 points", {INVALID}, c);
    }
    {
        TriCase c = square_with();
        c.num_segments = -1;
        tri_row("num_segments -1", {INVALID}, c);
    }
    {
        TriCase c = square_with();
        c.null_segments = true;
        tri_row("segments NULL with 4 segments", {INVALID}, c);
    }
    tri_row("segment index -1", {INVALID}, square_with({-1, 2}));
    tri_row("segment index == num_points", {INVALID}, square_with({0, 5}));
    tri_row("segment index INT_MAX", {INVALID}, square_with({INT_MAX, 0}));
    tri_row("segment index INT_MIN", {INVALID}, square_with({1, INT_MIN}));
    {
        TriCase c = square_with();
        c.holes = {5, 5};
        c.num_holes = -1;
        tri_row("num_holes -1", {INVALID}, c);
    }
    {
        TriCase c = square_with();
        c.holes = {5, 5};
        c.null_holes = true;
        tri_row("holes NULL with 1 hole", {INVALID}, c);
    }
    auto expect_index = [](int idx) {
        return [idx](morph_status st, const morph_diagnostic *d, const morph_cdt_info &) {
            if (st == MORPH_ERR_NON_FINITE && d) CHECK_MESSAGE(d->index == idx, "diag->index " << d->index << ", want " << idx);
        };
    };
    tri_row("NaN x at point 2", {MORPH_ERR_NON_FINITE}, hull({0, 0, 1, 0, kNaN, 1, 0, 1}), expect_index(2));
    tri_row("NaN y at point 0", {MORPH_ERR_NON_FINITE}, hull({0, kNaN, 1, 0, 1, 1, 0, 1}), expect_index(0));
    tri_row("+Inf at point 3", {MORPH_ERR_NON_FINITE}, hull({0, 0, 1, 0, 1, 1, kInf, 1}), expect_index(3));
    tri_row("-Inf at point 1", {MORPH_ERR_NON_FINITE}, hull({0, 0, 1, -kInf, 1, 1, 0, 1}), expect_index(1));
    tri_row("NaN in an unreferenced point beside a valid square", {MORPH_ERR_NON_FINITE},
            [] { TriCase c = square_with(); c.pts.push_back(kNaN); c.pts.push_back(kNaN); return c; }(), expect_index(5));
    {
        TriCase c = square_with();
        c.holes = {kNaN, 5};
        tri_row("NaN hole seed", {MORPH_ERR_NON_FINITE}, c);
        c.holes = {5, -kInf};
        tri_row("-Inf hole seed", {MORPH_ERR_NON_FINITE}, c);
    }
    {
        TriCase c = hull({0, 0, 1, 0, 0, 1});
        c.opt.region = (morph_region_mode)2;
        tri_row("region mode 2", {INVALID}, c);
        c.opt.region = (morph_region_mode)0x7FFFFFFE;
        tri_row("region mode 0x7FFFFFFE", {INVALID}, c);
    }
    {
        TriCase c = square_with();
        c.opt.refine = 1;
        c.opt.max_steiner = -1;
        tri_row("max_steiner -1", {INVALID}, c);
        c.opt.max_steiner = 0;
        c.opt.max_area = -1;
        tri_row("max_area -1", {INVALID}, c);
        c.opt.max_area = kNaN;
        tri_row("max_area NaN", {INVALID, MORPH_ERR_NON_FINITE}, c);
        c.opt.max_area = kInf;
        tri_row("max_area +Inf", {OK, INVALID, MORPH_ERR_NON_FINITE}, c);
        c.opt.max_area = 0;
        c.opt.min_angle_deg = kNaN;
        tri_row("min_angle NaN", {INVALID, MORPH_ERR_NON_FINITE}, c);
        c.opt.min_angle_deg = 60;
        tri_row("min_angle 60 (clamped to 34)", {OK, MORPH_PARTIAL}, c,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    // Only small input angles may stay below the clamped bound; the square has none.
                    if (st == OK && info.num_unrefined_small_angle == 0) CHECK(info.min_angle_deg >= 34.0 - 1e-6);
                });
        c.opt.min_angle_deg = -10;
        tri_row("min_angle -10 (clamped to 0)", {OK}, c);
        c.opt.min_angle_deg = 0;
        c.opt.min_edge_rel = -1;
        tri_row("min_edge_rel -1", {OK, INVALID}, c);
        c.opt.min_edge_rel = kNaN;
        tri_row("min_edge_rel NaN", {OK, INVALID, MORPH_ERR_NON_FINITE}, c);
    }
    tri_row("two points", {MORPH_ERR_DEGENERATE_INPUT}, hull({0, 0, 1, 1}));
    tri_row("one point", {MORPH_ERR_DEGENERATE_INPUT}, hull({3, 4}));
    tri_row("three collinear points", {MORPH_ERR_DEGENERATE_INPUT}, hull({0, 0, 1, 1, 2, 2}));
    {
        Pts p;
        for (int i = 0; i < 1000; ++i) { p.push_back(i * 0.1); p.push_back(i * 0.3); }
        tri_row("1000 collinear points (inexact steps)", {MORPH_ERR_DEGENERATE_INPUT, OK}, hull(p),
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    // i*0.1 and i*0.3 round independently, so a few points may be off the line:
                    // then a valid triangulation is the right answer.
                    if (st == OK) CHECK(info.num_triangles >= 1);
                });
        p.clear();
        for (int i = 0; i < 1000; ++i) { p.push_back(i); p.push_back(2.0 * i); }
        tri_row("1000 exactly collinear points", {MORPH_ERR_DEGENERATE_INPUT}, hull(p));
    }
    {
        Pts p(2000000, 0.0);
        for (size_t i = 0; i < p.size(); i += 2) { p[i] = 0.25; p[i + 1] = -7.5; }
        tri_row("a million identical points", {MORPH_ERR_DEGENERATE_INPUT}, hull(p));
        p.push_back(1); p.push_back(0); p.push_back(0); p.push_back(1);
        tri_row("a million identical points plus two", {OK}, hull(p),
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st != OK) return;
                    CHECK(info.num_triangles == 1);
                    CHECK(info.num_duplicates == 999999);
                });
    }
    tri_row("points only, default region (encloses nothing)", {MORPH_ERR_NO_INTERIOR},
            [] { TriCase c; c.pts = {0, 0, 1, 0, 0, 1, 1, 1}; return c; }());
    auto want_tris = [](int n) {
        return [n](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
            if (st == OK) CHECK_MESSAGE(info.num_triangles == n, "triangles " << info.num_triangles << ", want " << n);
        };
    };
    tri_row("triangle at 1e30", {OK}, hull({0, 0, 1e30, 0, 0, 1e30}), want_tris(1));
    tri_row("triangle at 1e-30", {OK}, hull({0, 0, 1e-30, 0, 0, 1e-30}), want_tris(1));
    tri_row("triangle at 1e200", {OK}, hull({0, 0, 1e200, 0, 0, 1e200}), want_tris(1));
    tri_row("triangle at 1e-200", {OK}, hull({0, 0, 1e-200, 0, 0, 1e-200}), want_tris(1));
    tri_row("denormal triangle", {OK}, hull({0, 0, 5e-324, 0, 0, 5e-324}), want_tris(1));
    tri_row("1e-30 triangle beside a 1e30 point", {OK}, hull({0, 0, 1e-30, 0, 0, 1e-30, 1e30, 1e30}), want_tris(2));
    tri_row("points near +-DBL_MAX (extent overflows)", kAny,
            hull({-1.7e308, -1.7e308, 1.7e308, -1.7e308, 0, 1.7e308}));
    tri_row("huge identical y (1e38), three collinear", {MORPH_ERR_DEGENERATE_INPUT}, hull({0, 1e38, 1, 1e38, 0.5, 1e38}));
    tri_row("huge identical y (1e38) plus one above", {OK}, hull({0, 1e38, 1, 1e38, 0.5, 1e38, 0.5, 2e38}), want_tris(2));
    tri_row("tiny box at a large offset", {OK},
            hull({6247133.0, 6247133.0, 6247133.0 + 1e-9, 6247133.0, 6247133.0, 6247133.0 + 1e-9,
                  6247133.0 + 1e-9, 6247133.0 + 1e-9}),
            want_tris(2));
    tri_row("point 1e-17 from an edge", {OK}, hull({0, 0, 1, 0, 1, 1, 0.5, 1e-17}), want_tris(3));
    // Found by fuzz_triangulate (inputs also in tests/fuzz/corpus/fuzz_triangulate/crash-*).
    tri_row("1e-300 and 5e-324 are distinct points beside 1e300", {OK, MORPH_ERR_LIMIT},
            hull({1e-300, 1e-300, 1e300, 1e-300, 1e-300, 1e300, 1e30, 1e-30, 5e-324, 5e-324}),
            [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                if (st >= 0) CHECK_MESSAGE(info.num_duplicates == 0, "distinct points merged: " << info.num_duplicates);
            });
    tri_row("2.7e-309 and 0 are distinct beside 9e15", {OK, MORPH_PARTIAL, MORPH_ERR_LIMIT},
            [] {
                TriCase c;
                c.pts = {-50, -50, 50, -50, 9007199254740992.0, 0, 1.0121482810810313e-307, -50, 2.6729083382156763e-309, 0, 0, 0};
                c.segs = {0, 1, 1, 2, 2, 0};
                c.opt.refine = 1;
                c.opt.max_area = 1.2676506002282294e+30;
                c.opt.max_steiner = 201;
                return c;
            }(),
            [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                if (st >= 0) CHECK_MESSAGE(info.num_duplicates == 0, "distinct points merged: " << info.num_duplicates);
            });
    {
        // A sliver 4e188 long and 2 wide cannot reach an area bound of 9e15 in 45 Steiner points:
        // the status must say so (PARTIAL), or every triangle must meet the bound.
        TriCase c;
        c.pts = {1, -4.3232083152920651e+188, 1, -4.3232083152920651e+188, 1, 9.6857131544433485e-308, 3, 3,
                 1, -4.3232083152920651e+188, 0, 0};
        c.segs = {0, 1, 1, 2, 2, 0};
        c.opt.refine = 1;
        c.opt.region = MORPH_REGION_HULL;
        c.opt.max_area = 9007199254740992.0;
        c.opt.max_steiner = 45;
        tri_row("area bound out of budget reach", {MORPH_PARTIAL, OK}, c,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st == OK) CHECK_MESSAGE(info.max_area <= 9007199254740992.0 * (1 + 1e-9),
                                                "OK with a triangle of area " << info.max_area << " over the bound");
                });
        TriCase c2;
        c2.pts = {4, 0, 0, 0, -41, 18, 1000000000000001, -1.0000000000000001e+300, -41, 18, 11, 0};
        c2.segs = {0, 1, 1, 2, 2, 0};
        c2.opt = c.opt;
        c2.opt.max_steiner = 100;
        tri_row("area bound beside an edge below the minimum length", {MORPH_PARTIAL, OK}, c2,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st == OK) CHECK_MESSAGE(info.max_area <= 9007199254740992.0 * (1 + 1e-9),
                                                "OK with a triangle of area " << info.max_area << " over the bound");
                    if (st == MORPH_PARTIAL) CHECK(info.num_unrefined_budget + info.num_unrefined_small_angle > 0);
                });
        TriCase e;
        e.pts = {-2.0557001962007187e-308, -8.5149890143936958e-309, -1.573364813991359e-308, -1.5733648139913585e-308,
                 5.0763800156025219e-299, 0, 0, 0, 1.2361848020566702e-308, -1.8500812984775114e-308};
        e.segs = {0, 1, 1, 2, 2, 0, 0, 0};
        e.holes = {0, 0, 0, 0, 0, 0};
        e.opt.refine = 1;
        e.opt.min_angle_deg = 34;
        e.opt.max_steiner = 249;
        e.opt.region = MORPH_REGION_HULL;
        tri_row("refinement near the denormal range keeps triangles counter-clockwise", {OK, MORPH_PARTIAL}, e);
        TriCase g;
        g.pts = {-2.0557001962007187e-308, -8.5149890143936958e-309, -1.573364813991359e-308, -1.5733648139913585e-308,
                 8.2283273079292979e-121, -1, 0, 0, 0, 0};
        g.segs = {0, 1, 1, 2, 2, 0};
        g.opt.refine = 1;
        g.opt.min_angle_deg = 34;
        g.opt.max_area = 0.0009765625;
        g.opt.max_steiner = 249;
        g.opt.region = MORPH_REGION_HULL;
        // Once read T[u].v[-2] in the encroachment test (an edge missing from its neighbour).
        tri_row_isolated("refinement of a sliver with denormal corners", {OK, MORPH_PARTIAL, MORPH_ERR_LIMIT}, g);
        TriCase h;
        h.pts = {1.0590251025212172e-311, 0, 0, 0, 0, 10, -128, 0, -1.8014398509481984e+17, 10, 1, 0, 10, -20};
        h.segs = {0, 1, 1, 2, 2, 0};
        // Once walked from a stale vertex triangle (index -2): a segment from a denormal point
        // to the origin, beside a point 1.8e17 away.
        // Known limitation: with a denormal beside 1e17 the normalisation cannot be exact and the
        // raw coordinates hit a walk's safety cap: a clean MORPH_ERR_INTERNAL, not a crash.
        tri_row_isolated("segment from a denormal point to the origin, wide extent",
                         {OK, MORPH_ERR_LIMIT, MORPH_ERR_NO_INTERIOR, MORPH_ERR_INTERNAL}, h);
        TriCase f;
        f.pts = {13, 13, 0, 0, 0, 0, -2, 0, 5, 107};
        f.segs = {0, 1, 1, 2, 2, 0};
        f.opt.refine = 1;
        f.opt.region = MORPH_REGION_HULL;
        tri_row("constraint loop through a point and its duplicate, refined", {OK, MORPH_PARTIAL}, f);
    }
    {
        TriCase c = square_with({0, 2, 1, 3});
        tri_row("crossing constraints (diagonals), default", {MORPH_ERR_INTERSECTING_CONSTRAINTS}, c,
                [](morph_status st, const morph_diagnostic *d, const morph_cdt_info &) {
                    if (st != MORPH_ERR_INTERSECTING_CONSTRAINTS || !d) return;
                    int a = std::min(d->segment, d->other_segment), b = std::max(d->segment, d->other_segment);
                    CHECK_MESSAGE((a == 4 && b == 5), "crossing segments named " << d->segment << ", " << d->other_segment
                                                                                  << "; want 4 and 5");
                });
        c.opt.split_crossings = 1;
        tri_row("crossing constraints (diagonals), split", {OK}, c,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st == OK) CHECK(info.num_steiner >= 1);
                });
        TriCase e = c;
        e.pts[8] = 5;
        e.pts[9] = 5;  // point 4 sits exactly at the crossing
        tri_row("crossing exactly at an input point, split", {OK}, e);
        e.opt.split_crossings = 0;
        tri_row("crossing exactly at an input point, default", {OK, MORPH_ERR_INTERSECTING_CONSTRAINTS}, e);
    }
    {
        TriCase c;
        c.pts = {0, 0, 10, 10, 10, 0, 0, 10};
        c.segs = {0, 1, 1, 2, 2, 3, 3, 0};
        tri_row("self-intersecting outline (bow tie)", {MORPH_ERR_INTERSECTING_CONSTRAINTS}, c);
        c.opt.split_crossings = 1;
        tri_row("self-intersecting outline (bow tie), split", {OK}, c);
    }
    {
        TriCase c;
        c.pts = {0, 0, 5, 0, 10, 0, 5, 5};
        c.segs = {0, 1, 1, 2, 2, 0};
        tri_row("zero-area outline", {MORPH_ERR_NO_INTERIOR, MORPH_ERR_DEGENERATE_INPUT}, c);
    }
    {
        TriCase c;
        c.pts = {0, 0, 10, 0, 10, 10, 0, 10};
        c.segs = {0, 1, 1, 2, 2, 3};
        tri_row("open polyline only (encloses nothing)", {MORPH_ERR_NO_INTERIOR}, c);
    }
    {
        TriCase c = square_with();
        c.pts.push_back(10);
        c.pts.push_back(10);  // point 5 duplicates point 2
        c.opt.reject_duplicates = 1;
        tri_row("duplicate with reject_duplicates", {INVALID, MORPH_ERR_DEGENERATE_INPUT}, c);
        c.opt.reject_duplicates = 0;
        tri_row("duplicate merged", {OK}, c, [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
            if (st == OK) CHECK(info.num_duplicates == 1);
        });
        c.segs.push_back(5);
        c.segs.push_back(0);  // a segment from the duplicate
        tri_row("segment from a merged duplicate", {OK}, c);
        c.segs.push_back(5);
        c.segs.push_back(2);  // zero length: both ends are one vertex
        tri_row("segment between a point and its duplicate", {OK, INVALID, MORPH_ERR_DEGENERATE_INPUT}, c);
    }
    tri_row("self-loop segment (i, i)", {OK, INVALID, MORPH_ERR_DEGENERATE_INPUT}, square_with({4, 4}));
    tri_row("duplicate segment", {OK}, square_with({0, 1}));
    tri_row("reversed duplicate segment", {OK}, square_with({1, 0}));
    {
        TriCase c;
        c.pts = {0, 0, 1, 0, 2, 0, 3, 0, 1.5, 2};
        c.segs = {0, 2, 1, 3, 3, 4, 4, 0};
        tri_row("overlapping collinear segments", {OK}, c);
    }
    {
        TriCase c;
        c.pts = {0, 1, 14, 1, 6, 1, 8, 1, 7, 5, 7, -3};
        c.segs = {0, 1, 0, 4, 4, 1, 1, 5, 5, 0};
        tri_row("segment running through two points", {OK}, c,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st == OK) CHECK(info.num_constrained_edges >= 7);
                });
    }
    {
        TriCase c = square_with();
        c.holes = {100, 100};
        tri_row("hole seed outside the hull", {OK}, c);
        c.holes = {0, 0};
        tri_row("hole seed on a vertex", kAny, c);
        c.holes = {5, 0};
        tri_row("hole seed on a constraint", kAny, c);
        c.holes = {5, 2};
        tri_row("hole seed removes everything", {MORPH_ERR_NO_INTERIOR}, c);
    }
    {
        TriCase c = square_with();
        c.opt.refine = 1;
        c.opt.max_area = 0.01;
        c.opt.max_steiner = 1;
        tri_row("refinement budget 1", {MORPH_PARTIAL}, c,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st == MORPH_PARTIAL) CHECK(info.num_unrefined_budget > 0);
                });
        c.opt.max_area = 1e-30;
        c.opt.max_steiner = 2000;
        tri_row("max_area 1e-30 with a budget", {MORPH_PARTIAL}, c);
    }
    {
        // A wedge of about 1e-4 degrees between two segments, refined at the maximum bound.
        TriCase c;
        c.pts = {0, 0, 10, 0, 10, 1.7e-5, -3, 5, -3, -5};
        c.segs = {0, 1, 1, 2, 2, 0, 0, 3, 3, 4, 4, 0};
        c.opt.refine = 1;
        c.opt.min_angle_deg = 34;
        c.opt.region = MORPH_REGION_HULL;
        tri_row("tiny input angle, refined at 34 degrees", {OK, MORPH_PARTIAL}, c);
    }
    {
        // Three nearly concurrent constraint lines, split and refined: must terminate.
        TriCase c;
        c.pts = {-1, -1e-12, 1, 1e-12, -1, 1, 1, -1, 1e-13, -1, -1e-13, 1, -2, -2, 2, -2, 2, 2, -2, 2};
        c.segs = {0, 1, 2, 3, 4, 5, 6, 7, 7, 8, 8, 9, 9, 6};
        c.opt.split_crossings = 1;
        c.opt.refine = 1;
        c.opt.max_steiner = 5000;
        tri_row("three nearly concurrent constraints, split and refined", {OK, MORPH_PARTIAL}, c);
    }
    {
        TriCase c;
        c.pts = {0, 0, 1e30, 0, 1e30, 1e30, 0, 1e30};
        c.segs = {0, 1, 1, 2, 2, 3, 3, 0};
        c.opt.refine = 1;
        c.opt.max_area = 1e58;
        tri_row("refinement at 1e30 scale", {OK}, c,
                [](morph_status st, const morph_diagnostic *, const morph_cdt_info &info) {
                    if (st == OK) CHECK(info.max_area <= 1e58 * (1 + 1e-9));
                });
    }
}

// ---------------------------------------------------------------------------------------------
// CDT accessors and predicates

void add_cdt_accessor_rows() {
    row_nodiag("cdt_destroy(NULL)", {OK}, [] { morph_cdt_destroy(nullptr); return OK; });
    row_nodiag("cdt_get_info(NULL)", {INVALID}, [] { morph_cdt_info i; return morph_cdt_get_info(nullptr, &i); });
    row_nodiag("cdt_copy(NULL)", {INVALID}, [] {
        Guarded<double> xy(8);
        morph_status st = morph_cdt_copy(nullptr, xy.data(), nullptr, nullptr, nullptr);
        CHECK(xy.unchanged());
        return st;
    });
    row_nodiag("cdt_copy_origins(NULL)", {INVALID}, [] {
        Guarded<int> s(8);
        morph_status st = morph_cdt_copy_origins(nullptr, s.data(), nullptr, nullptr);
        CHECK(s.unchanged());
        return st;
    });
    auto with_cdt = [](std::function<morph_status(morph_cdt *)> f) {
        return [f]() {
            double p[] = {0, 0, 4, 0, 4, 3, 0, 3, 2, 1};
            morph_cdt_input in{};
            in.points = p;
            in.num_points = 5;
            morph_cdt_options o{};
            o.region = MORPH_REGION_HULL;
            morph_cdt *c = nullptr;
            REQUIRE(morph_triangulate(&in, &o, &c, nullptr) == OK);
            morph_status st = f(c);
            morph_cdt_destroy(c);
            return st;
        };
    };
    row_nodiag("cdt_get_info(cdt, NULL)", {INVALID}, with_cdt([](morph_cdt *c) { return morph_cdt_get_info(c, nullptr); }));
    row_nodiag("cdt_copy(cdt, all NULL)", {OK}, with_cdt([](morph_cdt *c) { return morph_cdt_copy(c, nullptr, nullptr, nullptr, nullptr); }));
    row_nodiag("cdt_copy_origins(cdt, all NULL)", {OK},
               with_cdt([](morph_cdt *c) { return morph_cdt_copy_origins(c, nullptr, nullptr, nullptr); }));
    row_nodiag("orient2d/incircle with NaN, Inf and overflowing values stay in {-1,0,1}", {OK}, [] {
        const double vals[] = {0, 1, -1, kNaN, kInf, -kInf, 1e300, -1e300, 1e-300, 5e-324, 1.7976931348623157e308};
        int bad = 0;
        for (double a : vals)
            for (double b : vals) {
                double p[2] = {a, b}, q[2] = {1, 0}, r[2] = {0, 1}, s[2] = {b, a};
                int o = morph_orient2d(p, q, r);
                int i = morph_incircle(q, r, p, s);
                if (o < -1 || o > 1 || i < -1 || i > 1) ++bad;
            }
        CHECK(bad == 0);
        // Exact far beyond the filter: these three points are collinear in exact arithmetic.
        double a[2] = {1e15, 1e15}, b[2] = {1e15 + 2, 1e15 + 2}, c[2] = {1e15 + 8, 1e15 + 8};
        CHECK(morph_orient2d(a, b, c) == 0);
        return OK;
    });
    row_nodiag("status_string for every code and unknown codes", {OK}, [] {
        std::vector<int> codes = {0, 1, -1, -2, -3, -4, -5, -6, -7, -8, -9, -10, -11, -12, -13, -14, -15, -16, -17, -18, -19, -100};
        std::vector<std::string> texts;
        for (int c : codes) {
            const char *s = morph_status_string((morph_status)c);
            REQUIRE(s != nullptr);
            CHECK(s[0] != 0);
            texts.push_back(s);
        }
        std::vector<std::string> sorted = texts;
        std::sort(sorted.begin(), sorted.end());
        CHECK_MESSAGE(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end(), "two statuses share a text");
        for (int c : {2, 7, -20, -99, -101, 12345, INT_MIN, INT_MAX}) {
            const char *s = morph_status_string((morph_status)c);
            REQUIRE(s != nullptr);
            CHECK(s[0] != 0);
        }
        CHECK(morph_version() == MORPH_VERSION);
        return OK;
    });
}

// ---------------------------------------------------------------------------------------------
// Shapes

struct Con {
    morph_kind kind;
    Pts xy;
    morph_constraint_options opt{};
    bool circle = false;
    double c[4] = {0, 0, 0, 0};
};

Con con(morph_kind k, Pts xy, int samples = 0, int exact = 0) {
    Con c;
    c.kind = k;
    c.xy = std::move(xy);
    c.opt.samples = samples;
    c.opt.exact = exact;
    return c;
}
Con circ(double cx, double cy, double r, double a = 0) {
    Con c;
    c.kind = MORPH_CIRCLE;
    c.circle = true;
    c.c[0] = cx;
    c.c[1] = cy;
    c.c[2] = r;
    c.c[3] = a;
    return c;
}

// Builds a shape; *refused gets the status of the first constraint the shape refused (the
// checks of morph_shape_add may catch what would otherwise fail at build time).
morph_shape *make_shape(const std::vector<Con> &cs, morph_status *refused = nullptr) {
    morph_shape *s = nullptr;
    REQUIRE(morph_shape_create(nullptr, &s) == OK);
    REQUIRE(s != nullptr);
    for (const Con &c : cs) {
        morph_status st = c.circle ? morph_shape_add_circle(s, c.c[0], c.c[1], c.c[2], c.c[3], &c.opt, nullptr)
                                   : morph_shape_add(s, c.kind, c.xy.data(), (int)(c.xy.size() / 2), &c.opt, nullptr);
        if (st != OK && refused && *refused == OK) *refused = st;
    }
    return s;
}

const Pts kSquareSrc = {8, 8, 56, 8, 56, 56, 8, 56};
const Pts kSquareDst = {10, 6, 58, 12, 54, 58, 6, 52};

void shape_add_row(const std::string &name, Statuses expect, morph_kind kind, Pts xy, int n = -2,
                   morph_constraint_options opt = {}, bool null_xy = false) {
    row_nodiag("shape_add: " + name, std::move(expect), [=]() {
        morph_shape *s = make_shape({con(MORPH_BOUNDARY, kSquareSrc)});
        int before = morph_shape_count(s);
        int index = -77;
        int np = n != -2 ? n : (int)(xy.size() / 2);
        morph_status st = morph_shape_add(s, kind, null_xy ? nullptr : xy.data(), np, &opt, &index);
        if (st == OK) {
            CHECK(morph_shape_count(s) == before + 1);
            CHECK(index == before);
        } else {
            CHECK_MESSAGE(morph_shape_count(s) == before, "a refused constraint changed the shape's count");
        }
        morph_shape_destroy(s);
        return st;
    });
}

void circle_row(const std::string &name, Statuses expect, double cx, double cy, double r, double a) {
    row_nodiag("shape_add_circle: " + name, std::move(expect), [=]() {
        morph_shape *s = make_shape({con(MORPH_BOUNDARY, kSquareSrc)});
        int before = morph_shape_count(s);
        morph_status st = morph_shape_add_circle(s, cx, cy, r, a, nullptr, nullptr);
        CHECK(morph_shape_count(s) == before + (st == OK ? 1 : 0));
        morph_shape_destroy(s);
        return st;
    });
}

void add_shape_rows() {
    row_nodiag("shape_create(alloc, NULL)", {INVALID}, [] { return morph_shape_create(nullptr, nullptr); });
    row_nodiag("shape_create with only alloc set (means malloc/free)", {OK}, [] {
        morph_allocator a{};
        a.alloc = [](void *, size_t) -> void * { return nullptr; };  // must be ignored: free is NULL
        morph_shape *s = nullptr;
        morph_status st = morph_shape_create(&a, &s);
        if (st == OK) {
            CHECK(morph_shape_add(s, MORPH_BOUNDARY, kSquareSrc.data(), 4, nullptr, nullptr) == OK);
            morph_shape_destroy(s);
        }
        return st;
    });
    row_nodiag("shape_destroy(NULL)", {OK}, [] { morph_shape_destroy(nullptr); return OK; });
    row_nodiag("shape_count(NULL) is 0", {OK}, [] { CHECK(morph_shape_count(nullptr) == 0); return OK; });
    row_nodiag("shape_add(NULL shape)", {INVALID},
               [] { return morph_shape_add(nullptr, MORPH_BOUNDARY, kSquareSrc.data(), 4, nullptr, nullptr); });
    shape_add_row("xy NULL with 3 points", {INVALID}, MORPH_BOUNDARY, {0, 0, 1, 0, 0, 1}, 3, {}, true);
    shape_add_row("num_points -1", {INVALID}, MORPH_STROKE, {0, 0, 1, 0}, -1);
    shape_add_row("num_points INT_MIN", {INVALID}, MORPH_STROKE, {0, 0, 1, 0}, INT_MIN);
    shape_add_row("boundary with 0 points", {MORPH_ERR_TOO_FEW_POINTS, INVALID}, MORPH_BOUNDARY, {0, 0}, 0);
    shape_add_row("boundary with 2 points", {MORPH_ERR_TOO_FEW_POINTS}, MORPH_BOUNDARY, {0, 0, 5, 5});
    shape_add_row("boundary with 3 points, last = first", {MORPH_ERR_TOO_FEW_POINTS}, MORPH_BOUNDARY, {0, 0, 5, 5, 0, 0});
    shape_add_row("boundary with 4 points, last = first", {OK}, MORPH_BOUNDARY, {20, 20, 30, 20, 25, 30, 20, 20});
    shape_add_row("hole with 2 points", {MORPH_ERR_TOO_FEW_POINTS}, MORPH_HOLE, {20, 20, 30, 30});
    shape_add_row("loop with 2 points", {MORPH_ERR_TOO_FEW_POINTS}, MORPH_LOOP, {20, 20, 30, 30});
    shape_add_row("stroke with 1 point", {MORPH_ERR_TOO_FEW_POINTS}, MORPH_STROKE, {20, 20});
    shape_add_row("point with 0 points", {MORPH_ERR_TOO_FEW_POINTS, INVALID}, MORPH_POINT, {20, 20}, 0);
    shape_add_row("point with 2 points", {INVALID, MORPH_ERR_TOO_FEW_POINTS, MORPH_ERR_MISMATCH}, MORPH_POINT, {20, 20, 30, 30});
    shape_add_row("kind MORPH_CIRCLE", {INVALID}, MORPH_CIRCLE, {20, 20, 30, 30, 20, 30});
    shape_add_row("kind 6", {INVALID}, (morph_kind)6, {20, 20, 30, 30, 20, 30});
    shape_add_row("kind 1000", {INVALID}, (morph_kind)1000, {20, 20, 30, 30, 20, 30});
    shape_add_row("kind INT_MAX", {INVALID}, (morph_kind)0x7FFFFFFE, {20, 20, 30, 30, 20, 30});
    shape_add_row("NaN x", {MORPH_ERR_NON_FINITE}, MORPH_STROKE, {20, 20, kNaN, 30});
    shape_add_row("+Inf y", {MORPH_ERR_NON_FINITE}, MORPH_STROKE, {20, kInf, 30, 30});
    shape_add_row("-Inf in the last coordinate", {MORPH_ERR_NON_FINITE}, MORPH_LOOP, {20, 20, 30, 20, 25, -kInf});
    shape_add_row("NaN point", {MORPH_ERR_NON_FINITE}, MORPH_POINT, {kNaN, kNaN});
    shape_add_row("coordinates of 1e30 (finite: accepted)", {OK}, MORPH_STROKE, {1e30, 1e30, -1e30, 2e30});
    shape_add_row("coordinates of 1e-30 (finite: accepted)", {OK}, MORPH_STROKE, {1e-30, 0, 0, 1e-30});
    {
        morph_constraint_options o{};
        o.samples = 1;
        shape_add_row("stroke with samples=1", {INVALID, MORPH_ERR_TOO_FEW_POINTS}, MORPH_STROKE, {20, 20, 30, 30}, -2, o);
        o.samples = 2;
        shape_add_row("loop with samples=2", {INVALID, MORPH_ERR_TOO_FEW_POINTS}, MORPH_LOOP, {20, 20, 30, 20, 25, 30}, -2, o);
        o.samples = -5;
        shape_add_row("samples=-5", {INVALID}, MORPH_STROKE, {20, 20, 30, 30}, -2, o);
        o.samples = INT_MAX;
        shape_add_row("samples=INT_MAX", {OK, INVALID, MORPH_ERR_LIMIT}, MORPH_STROKE, {20, 20, 30, 30}, -2, o);
    }
    {
        Pts p(2000000, 3.0);
        shape_add_row("boundary of a million identical points (accepted, checked at build)",
                      {OK, MORPH_ERR_TOO_FEW_POINTS, MORPH_ERR_DEGENERATE_INPUT}, MORPH_BOUNDARY, p);
    }
    row_nodiag("shape_add_circle(NULL)", {INVALID}, [] { return morph_shape_add_circle(nullptr, 1, 1, 1, 0, nullptr, nullptr); });
    circle_row("NaN centre", {MORPH_ERR_NON_FINITE}, kNaN, 30, 5, 0);
    circle_row("+Inf centre", {MORPH_ERR_NON_FINITE}, 30, kInf, 5, 0);
    circle_row("NaN radius", {MORPH_ERR_NON_FINITE}, 30, 30, kNaN, 0);
    circle_row("Inf radius", {MORPH_ERR_NON_FINITE, INVALID}, 30, 30, kInf, 0);
    circle_row("NaN angle", {MORPH_ERR_NON_FINITE}, 30, 30, 5, kNaN);
    circle_row("-Inf angle", {MORPH_ERR_NON_FINITE}, 30, 30, 5, -kInf);
    circle_row("angle 1e30 (finite)", {OK, INVALID}, 30, 30, 5, 1e30);
    circle_row("radius 0", {OK, INVALID, MORPH_ERR_DEGENERATE_INPUT}, 30, 30, 0, 0);
    circle_row("radius -3", {OK, INVALID, MORPH_ERR_DEGENERATE_INPUT}, 30, 30, -3, 0);

    auto with_shape = [](std::function<morph_status(morph_shape *)> f) {
        return [f]() {
            morph_shape *s = make_shape({con(MORPH_BOUNDARY, kSquareSrc), circ(30, 30, 5, 45)});
            morph_status st = f(s);
            morph_shape_destroy(s);
            return st;
        };
    };
    row_nodiag("shape_get(NULL)", {INVALID}, [] {
        morph_kind k;
        return morph_shape_get(nullptr, 0, &k, nullptr, nullptr, 0, nullptr, nullptr);
    });
    row_nodiag("shape_get index -1", {INVALID}, with_shape([](morph_shape *s) {
        morph_kind k;
        return morph_shape_get(s, -1, &k, nullptr, nullptr, 0, nullptr, nullptr);
    }));
    row_nodiag("shape_get index == count", {INVALID}, with_shape([](morph_shape *s) {
        morph_kind k;
        return morph_shape_get(s, 2, &k, nullptr, nullptr, 0, nullptr, nullptr);
    }));
    row_nodiag("shape_get all outputs NULL", {OK},
               with_shape([](morph_shape *s) { return morph_shape_get(s, 0, nullptr, nullptr, nullptr, 0, nullptr, nullptr); }));
    row_nodiag("shape_get capacity 3 for 4 points", {MORPH_ERR_BUFFER_TOO_SMALL}, with_shape([](morph_shape *s) {
        Guarded<double> xy(6);
        int n = -1;
        morph_status st = morph_shape_get(s, 0, nullptr, &n, xy.data(), 3, nullptr, nullptr);
        CHECK_MESSAGE(xy.unchanged(), "a too-small xy buffer was written");
        return st;
    }));
    row_nodiag("shape_get capacity -1", {INVALID, MORPH_ERR_BUFFER_TOO_SMALL}, with_shape([](morph_shape *s) {
        Guarded<double> xy(8);
        morph_status st = morph_shape_get(s, 0, nullptr, nullptr, xy.data(), -1, nullptr, nullptr);
        CHECK(xy.unchanged());
        return st;
    }));
    row_nodiag("shape_get exact capacity", {OK}, with_shape([](morph_shape *s) {
        Guarded<double> xy(8);
        Guarded<double> circle(4);
        morph_kind k = (morph_kind)77;
        int n = -1;
        morph_status st = morph_shape_get(s, 0, &k, &n, xy.data(), 4, circle.data(), nullptr);
        CHECK(xy.guards_intact());
        CHECK(circle.guards_intact());
        CHECK(k == MORPH_BOUNDARY);
        CHECK(n == 4);
        if (st == OK) CHECK(std::memcmp(xy.data(), kSquareSrc.data(), 8 * sizeof(double)) == 0);
        return st;
    }));
    row_nodiag("shape_get a circle", {OK}, with_shape([](morph_shape *s) {
        Guarded<double> circle(4);
        Guarded<double> xy(2);
        morph_kind k = (morph_kind)77;
        int n = -1;
        morph_status st = morph_shape_get(s, 1, &k, &n, xy.data(), 1, circle.data(), nullptr);
        CHECK(k == MORPH_CIRCLE);
        CHECK(n == 0);
        CHECK(circle.guards_intact());
        CHECK(xy.unchanged());
        if (st == OK) {
            CHECK(circle[0] == 30);
            CHECK(circle[1] == 30);
            CHECK(circle[2] == 5);
            CHECK(circle[3] == 45);
        }
        return st;
    }));
}

// ---------------------------------------------------------------------------------------------
// Map building

struct MapCase {
    std::vector<Con> src, dst;
    morph_map_options opt{};
    bool same_handle = false, null_src = false, null_dst = false, null_out = false;
};

// Builds the map; a success must give a fold-free map whose features land within 1e-4 px.
morph_status run_map(const MapCase &c, morph_diagnostic *d,
                     std::function<void(morph_status, const morph_diagnostic *)> extra = {}) {
    morph_status refused = OK;
    morph_shape *s = make_shape(c.src, &refused);
    morph_shape *t = c.same_handle ? s : make_shape(c.dst, &refused);
    if (refused != OK) {
        // Caught when the constraint was added, which has no diagnostic of its own.
        if (d) {
            std::snprintf(d->message, sizeof d->message, "refused by morph_shape_add: %s", morph_status_string(refused));
            d->status = refused;
            d->constraint = -1;
        }
        morph_shape_destroy(s);
        if (!c.same_handle) morph_shape_destroy(t);
        return refused;
    }
    static char sentinel;
    morph_map *out = reinterpret_cast<morph_map *>(&sentinel);
    morph_status st = morph_map_build(c.null_src ? nullptr : s, c.null_dst ? nullptr : t, &c.opt,
                                      c.null_out ? nullptr : &out, d);
    if (!c.null_out) {
        if (st < 0) {
            CHECK_MESSAGE(out == nullptr, "a failed morph_map_build must set *out to NULL");
        } else {
            REQUIRE(out != nullptr);
            REQUIRE(out != reinterpret_cast<morph_map *>(&sentinel));
            morph_map_info info{};
            CHECK(morph_map_get_info(out, &info) == OK);
            CHECK(info.inverted_dense == 0);
            CHECK(info.max_feature_error <= 1e-4);
            check_map::Report rep = check_map::check(out, s, t);
            CHECK_MESSAGE(rep.ok(), "independent check: " << rep.failures);
            morph_map_destroy(out);
        }
    }
    if (extra) extra(st, d);
    morph_shape_destroy(s);
    if (!c.same_handle) morph_shape_destroy(t);
    return st;
}

void map_row(const std::string &name, Statuses expect, MapCase c,
             std::function<void(morph_status, const morph_diagnostic *)> extra = {}) {
    auto cp = std::make_shared<MapCase>(std::move(c));
    row("map_build: " + name, std::move(expect), [cp, extra](morph_diagnostic *d) { return run_map(*cp, d, extra); });
}

MapCase square_pair(std::vector<Con> src_extra = {}, std::vector<Con> dst_extra = {}) {
    MapCase c;
    c.src.push_back(con(MORPH_BOUNDARY, kSquareSrc));
    c.dst.push_back(con(MORPH_BOUNDARY, kSquareDst));
    c.src.insert(c.src.end(), src_extra.begin(), src_extra.end());
    c.dst.insert(c.dst.end(), dst_extra.begin(), dst_extra.end());
    c.opt.spacing = 6;
    return c;
}

std::function<void(morph_status, const morph_diagnostic *)> names(int constraint, int side = -2, int other = -2) {
    return [=](morph_status st, const morph_diagnostic *d) {
        if (st >= 0 || !d || std::strncmp(d->message, "refused by morph_shape_add", 26) == 0) return;
        if (other == -2) {
            CHECK_MESSAGE(d->constraint == constraint, "diag->constraint " << d->constraint << ", want " << constraint);
        } else {
            int a = std::min(d->constraint, d->other_constraint), b = std::max(d->constraint, d->other_constraint);
            CHECK_MESSAGE((a == std::min(constraint, other) && b == std::max(constraint, other)),
                          "diag names constraints " << d->constraint << " and " << d->other_constraint << ", want "
                                                    << constraint << " and " << other);
        }
        if (side != -2) CHECK_MESSAGE(d->side == side, "diag->side " << d->side << ", want " << side);
    };
}

void add_map_rows() {
    {
        MapCase c = square_pair();
        c.null_src = true;
        map_row("src NULL", {INVALID}, c);
        c.null_src = false;
        c.null_dst = true;
        map_row("dst NULL", {INVALID}, c);
        c.null_dst = false;
        c.null_out = true;
        map_row("out NULL", {INVALID}, c);
    }
    map_row("two empty shapes", {MORPH_ERR_NO_INTERIOR, INVALID, MORPH_ERR_TOO_FEW_POINTS}, MapCase{});
    {
        // fuzzing found it: three corners 1e-139 apart or less make a dense region that no
        // coarse edge names a patch for (it indexed an array at -1)
        MapCase c;
        c.src.push_back(con(MORPH_BOUNDARY, {1.8832093821262503e-183, 8.2889195776527596e-317, 164, 252, 2.0087766792235489e-139,
                                             3.7543434664154232e-308, 0, 0}, 4));
        c.dst.push_back(con(MORPH_BOUNDARY, {6, 13.125, 162.5, 252, 2.0087766792235489e-139, 3.7543434664154232e-308, 0, 0}, 4));
        c.opt.spacing = 9;
        c.opt.max_vertices = 1500;
        map_row("corners 1e-139 apart", {MORPH_ERR_DEGENERATE_INPUT, MORPH_ERR_FOLDOVER, MORPH_ERR_SELF_INTERSECTION}, c);
        // and with its far corner moved (fuzzing again): the build succeeded, but a sample of
        // the sliver mapped nowhere (feature error 1e300)
        c.src[0].xy[2] = 92, c.src[0].xy[3] = 8;
        c.dst[0].xy[2] = 90.5, c.dst[0].xy[3] = 8;
        map_row("corners 1e-139 apart, a sliver", {MORPH_ERR_DEGENERATE_INPUT}, c, names(0, MORPH_SRC));
    }
    // the resolution of a map: 1e-10 of the coordinates' largest magnitude on that side
    {
        MapCase c = square_pair();
        c.dst[0].xy.push_back(10 + 1e-13);
        c.dst[0].xy.push_back(6);
        map_row("a closing point 1e-13 px from the first", {MORPH_ERR_DEGENERATE_INPUT}, c, names(0, MORPH_DST));
        c = square_pair();
        c.src[0].xy = {8, 8, 56, 8, 32, 8 + 1e-9};
        c.dst[0].xy = {8, 8, 56, 8, 32, 20};
        map_row("a boundary 1e-9 px thin", {MORPH_ERR_DEGENERATE_INPUT}, c, names(0, MORPH_SRC));
        c = square_pair({con(MORPH_STROKE, {20, 30, 20 + 1e-12, 30, 40, 30})}, {con(MORPH_STROKE, {20, 30, 30, 32, 40, 30})});
        map_row("stroke points 1e-12 px apart", {MORPH_ERR_DEGENERATE_INPUT}, c, names(1, MORPH_SRC));
        // well above the resolution: what the rest of the build makes of it, not refused here
        c = square_pair({con(MORPH_STROKE, {20, 30, 20 + 1e-6, 30, 40, 30})}, {con(MORPH_STROKE, {20, 30, 20 + 1e-6, 32, 40, 30})});
        map_row("stroke points 1e-6 px apart", {OK, MORPH_ERR_LIMIT}, c);
        c = square_pair();
        c.src[0].xy = {8, 8, 56, 8, 32, 8 + 1e-5};
        c.dst[0].xy = {8, 8, 56, 8, 32, 8 + 2e-5};
        map_row("a boundary 1e-5 px thin", {OK, MORPH_ERR_LIMIT}, c);
    }
    {
        MapCase c;
        c.src.push_back(con(MORPH_STROKE, {10, 10, 20, 20}));
        c.dst.push_back(con(MORPH_STROKE, {10, 10, 20, 25}));
        map_row("a stroke and no boundary", {MORPH_ERR_NO_INTERIOR, MORPH_ERR_OUTSIDE_SHAPE}, c);
    }
    map_row("constraint count mismatch", {MORPH_ERR_MISMATCH}, square_pair({con(MORPH_POINT, {30, 30})}, {}));
    map_row("kind mismatch (stroke vs loop)", {MORPH_ERR_MISMATCH},
            square_pair({con(MORPH_STROKE, {20, 20, 40, 20, 40, 40})}, {con(MORPH_LOOP, {20, 20, 40, 20, 40, 40})}),
            names(1));
    map_row("kind mismatch (boundary vs hole)", {MORPH_ERR_MISMATCH},
            [] { MapCase c = square_pair(); c.dst[0].kind = MORPH_HOLE; return c; }(), names(0));
    map_row("exact with unequal point counts", {MORPH_ERR_MISMATCH},
            square_pair({con(MORPH_STROKE, {20, 30, 40, 30}, 0, 1)}, {con(MORPH_STROKE, {20, 30, 30, 32, 40, 30}, 0, 1)}),
            names(1));
    map_row("samples attribute differs", {MORPH_ERR_MISMATCH},
            square_pair({con(MORPH_STROKE, {20, 30, 40, 30}, 5)}, {con(MORPH_STROKE, {20, 30, 40, 30}, 7)}), names(1));
    map_row("exact attribute on one side only", {MORPH_ERR_MISMATCH},
            square_pair({con(MORPH_STROKE, {20, 30, 40, 30}, 0, 1)}, {con(MORPH_STROKE, {20, 30, 40, 30}, 0, 0)}), names(1));
    map_row("circle vs loop", {MORPH_ERR_MISMATCH, OK},
            square_pair({circ(32, 32, 8)}, {con(MORPH_LOOP, {26, 26, 38, 26, 38, 38, 26, 38})}));
    {
        MapCase c = square_pair();
        c.src[0].xy = {8, 8, 56, 56, 56, 8, 8, 56};
        map_row("self-intersecting boundary (bow tie) on src", {MORPH_ERR_SELF_INTERSECTION}, c, names(0, MORPH_SRC));
        c = square_pair();
        c.dst[0].xy = {10, 6, 54, 58, 58, 12, 6, 52};
        map_row("self-intersecting boundary (bow tie) on dst", {MORPH_ERR_SELF_INTERSECTION}, c, names(0, MORPH_DST));
    }
    map_row("self-intersecting stroke", {MORPH_ERR_SELF_INTERSECTION},
            square_pair({con(MORPH_STROKE, {20, 20, 40, 40, 40, 20, 20, 40})}, {con(MORPH_STROKE, {20, 20, 40, 40, 40, 20, 20, 40})}),
            names(1, MORPH_SRC));
    map_row("stroke doubling back on itself", {MORPH_ERR_SELF_INTERSECTION, MORPH_ERR_DEGENERATE_INPUT},
            square_pair({con(MORPH_STROKE, {20, 30, 40, 30, 30, 30})}, {con(MORPH_STROKE, {20, 30, 40, 30, 30, 30})}), names(1));
    map_row("self-intersecting loop on dst", {MORPH_ERR_SELF_INTERSECTION},
            square_pair({con(MORPH_LOOP, {20, 20, 40, 20, 40, 40, 20, 40})}, {con(MORPH_LOOP, {20, 20, 40, 40, 40, 20, 20, 40})}),
            names(1, MORPH_DST));
    {
        MapCase c = square_pair();
        c.src[0].xy = {8, 8, 56, 8, 32, 8};
        c.dst[0].xy = {8, 8, 56, 8, 32, 8};
        map_row("zero-area boundary (collinear)", {MORPH_ERR_DEGENERATE_INPUT, MORPH_ERR_SELF_INTERSECTION}, c, names(0));
        c.src[0].xy = {8, 8, 8, 8, 8, 8};
        c.dst[0].xy = {8, 8, 8, 8, 8, 8};
        map_row("boundary of three identical points", {MORPH_ERR_DEGENERATE_INPUT, MORPH_ERR_TOO_FEW_POINTS}, c, names(0));
        c.src[0].xy = Pts(2000000, 3.0);
        c.dst[0].xy = Pts(2000000, 3.0);
        map_row("boundary of a million identical points",
                {MORPH_ERR_DEGENERATE_INPUT, MORPH_ERR_TOO_FEW_POINTS, MORPH_ERR_SELF_INTERSECTION}, c);
    }
    map_row("zero-length stroke", {MORPH_ERR_DEGENERATE_INPUT},
            square_pair({con(MORPH_STROKE, {30, 30, 30, 30})}, {con(MORPH_STROKE, {30, 30, 30, 30})}), names(1));
    map_row("zero-length stroke on dst only", {MORPH_ERR_DEGENERATE_INPUT},
            square_pair({con(MORPH_STROKE, {20, 30, 40, 30})}, {con(MORPH_STROKE, {30, 30, 30, 30})}), names(1, MORPH_DST));
    map_row("zero-area loop", {MORPH_ERR_DEGENERATE_INPUT, MORPH_ERR_SELF_INTERSECTION},
            square_pair({con(MORPH_LOOP, {20, 30, 30, 30, 40, 30})}, {con(MORPH_LOOP, {20, 30, 30, 30, 40, 30})}), names(1));
    map_row("two crossing strokes", {MORPH_ERR_INTERSECTING_CONSTRAINTS},
            square_pair({con(MORPH_STROKE, {20, 20, 40, 40}), con(MORPH_STROKE, {20, 40, 40, 20})},
                        {con(MORPH_STROKE, {20, 20, 40, 40}), con(MORPH_STROKE, {20, 40, 40, 20})}),
            names(1, -2, 2));
    map_row("strokes crossing on dst only", {MORPH_ERR_INTERSECTING_CONSTRAINTS},
            square_pair({con(MORPH_STROKE, {20, 20, 30, 40}), con(MORPH_STROKE, {35, 20, 45, 40})},
                        {con(MORPH_STROKE, {20, 20, 45, 40}), con(MORPH_STROKE, {45, 20, 20, 40})}),
            [](morph_status st, const morph_diagnostic *d) {
                if (st < 0 && d) CHECK(d->side == MORPH_DST);
            });
    map_row("stroke crossing the boundary", {MORPH_ERR_INTERSECTING_CONSTRAINTS},
            square_pair({con(MORPH_STROKE, {30, 30, 70, 30})}, {con(MORPH_STROKE, {30, 30, 70, 30})}), names(0, -2, 1));
    map_row("collinear overlapping strokes", {MORPH_ERR_INTERSECTING_CONSTRAINTS},
            square_pair({con(MORPH_STROKE, {20, 30, 35, 30}), con(MORPH_STROKE, {30, 30, 45, 30})},
                        {con(MORPH_STROKE, {20, 30, 35, 30}), con(MORPH_STROKE, {30, 30, 45, 30})}),
            names(1, -2, 2));
    map_row("two boundaries overlapping along an edge", {MORPH_ERR_INTERSECTING_CONSTRAINTS},
            square_pair({con(MORPH_BOUNDARY, {56, 20, 80, 20, 80, 40, 56, 40})}, {con(MORPH_BOUNDARY, {58, 20, 80, 20, 80, 40, 56, 40})}));
    map_row("point outside the boundary", {MORPH_ERR_OUTSIDE_SHAPE},
            square_pair({con(MORPH_POINT, {100, 30})}, {con(MORPH_POINT, {100, 30})}), names(1));
    map_row("point outside on dst only", {MORPH_ERR_OUTSIDE_SHAPE},
            square_pair({con(MORPH_POINT, {30, 30})}, {con(MORPH_POINT, {-5, 30})}), names(1, MORPH_DST));
    map_row("stroke entirely outside", {MORPH_ERR_OUTSIDE_SHAPE},
            square_pair({con(MORPH_STROKE, {70, 70, 90, 90})}, {con(MORPH_STROKE, {70, 70, 90, 90})}), names(1));
    map_row("point inside a hole", {MORPH_ERR_OUTSIDE_SHAPE},
            square_pair({con(MORPH_HOLE, {20, 20, 40, 20, 40, 40, 20, 40}), con(MORPH_POINT, {30, 30})},
                        {con(MORPH_HOLE, {20, 20, 40, 20, 40, 40, 20, 40}), con(MORPH_POINT, {30, 30})}),
            names(2));
    map_row("hole outside the boundary", {MORPH_ERR_HOLE_OUTSIDE},
            square_pair({con(MORPH_HOLE, {70, 70, 90, 70, 90, 90})}, {con(MORPH_HOLE, {70, 70, 90, 70, 90, 90})}), names(1));
    map_row("hole crossing the boundary", {MORPH_ERR_INTERSECTING_CONSTRAINTS, MORPH_ERR_HOLE_OUTSIDE},
            square_pair({con(MORPH_HOLE, {40, 20, 70, 20, 70, 40, 40, 40})}, {con(MORPH_HOLE, {40, 20, 70, 20, 70, 40, 40, 40})}));
    map_row("circle crossing the boundary", {MORPH_ERR_INTERSECTING_CONSTRAINTS},
            square_pair({circ(50, 30, 10)}, {circ(50, 30, 10)}), names(0, -2, 1));
    map_row("stroke touching the boundary on src only", {MORPH_ERR_TOPOLOGY},
            square_pair({con(MORPH_STROKE, {8, 32, 30, 32})}, {con(MORPH_STROKE, {16, 32, 30, 32})}));
    map_row("point on a stroke on src only", {MORPH_ERR_TOPOLOGY},
            square_pair({con(MORPH_STROKE, {20, 32, 44, 32}), con(MORPH_POINT, {32, 32})},
                        {con(MORPH_STROKE, {20, 32, 44, 32}), con(MORPH_POINT, {32, 40})}));
    {
        MapCase c = square_pair({con(MORPH_STROKE, {32, 16, 32, 48}), con(MORPH_POINT, {20, 32})},
                                {con(MORPH_STROKE, {32, 16, 32, 48}), con(MORPH_POINT, {44, 32})});
        c.opt.no_repair = 1;
        map_row("point moved across a stroke, no_repair", {MORPH_ERR_FOLDOVER}, c,
                [](morph_status st, const morph_diagnostic *d) {
                    if (st != MORPH_ERR_FOLDOVER || !d) return;
                    CHECK(d->inverted_count >= 1);
                    int listed = std::min(d->inverted_count, MORPH_DIAG_MAX_TRIANGLES);
                    for (int i = 0; i < listed; ++i) {
                        CHECK(d->inverted[i].triangle >= 0);
                        for (int k = 0; k < 3; ++k) CHECK(d->inverted[i].samples[k] >= 0);
                        for (int k = 0; k < 6; ++k) CHECK(std::isfinite(d->inverted[i].xy[k]));
                    }
                });
        c.opt.no_repair = 0;
        map_row("point moved across a stroke, repaired", {OK, MORPH_ERR_FOLDOVER}, c);
    }
    {
        MapCase c = square_pair({con(MORPH_STROKE, {20, 30, 40, 30})}, {con(MORPH_STROKE, {20, 32, 42, 30})});
        c.opt.spacing = -1;
        map_row("spacing -1", {INVALID}, c);
        c.opt.spacing = kNaN;
        map_row("spacing NaN", {INVALID, MORPH_ERR_NON_FINITE}, c);
        c.opt.spacing = kInf;
        map_row("spacing +Inf", {OK, INVALID, MORPH_ERR_NON_FINITE}, c);
        c.opt.spacing = 1e-300;
        map_row("spacing 1e-300 (sample count overflows)", {MORPH_ERR_LIMIT}, c);
        c.opt.spacing = 1e-3;
        // 200k samples over a lowered vertex limit (at the default 4,000,000 the library first
        // builds the coarse mesh, which once took 45 s before failing).
        c.opt.max_vertices = 50000;
        // refused while sampling, before the samples are made, naming the constraint that
        // brings the count past the limit
        map_row("spacing 1e-3 (too many samples)", {MORPH_ERR_LIMIT}, c, [](morph_status, const morph_diagnostic *d) {
            CHECK_MESSAGE(d->constraint >= 0, "names the constraint: " << d->message);
            CHECK_MESSAGE(std::strstr(d->message, "past the limit") != nullptr, d->message);
        });
        c.opt.max_vertices = 0;
        // At the default limit the area bound (spacing^2) says at once that refinement would
        // need billions of vertices.
        map_row("spacing 1e-3 at the default vertex limit", {MORPH_ERR_LIMIT}, c, [](morph_status, const morph_diagnostic *d) {
            CHECK_MESSAGE(std::strstr(d->message, "at least") != nullptr, "answered by the up-front estimate: " << d->message);
        });
        c.opt.spacing = 6;
        c.opt.max_vertices = 10;
        map_row("max_vertices 10", {MORPH_ERR_LIMIT}, c);
        c.opt.max_vertices = -1;
        map_row("max_vertices -1", {INVALID}, c);
        c.opt.max_vertices = 0;
        c.opt.mode = (morph_map_mode)2;
        map_row("mode 2", {INVALID}, c);
        c.opt.mode = (morph_map_mode)0x7FFFFFFE;
        map_row("mode 0x7FFFFFFE", {INVALID}, c);
        c.opt.mode = MORPH_MAP_DISK;
        map_row("disk mode (valid)", {OK}, c);
        c.opt.weights = (morph_weights)2;
        map_row("weights 2", {INVALID}, c);
        c.opt.weights = MORPH_WEIGHTS_MEAN_VALUE;
        map_row("mean-value weights (valid)", {OK}, c);
        c.opt.weights = MORPH_WEIGHTS_AUTO;
        c.opt.mode = MORPH_MAP_DIRECT;
        c.opt.max_area = -1;
        map_row("max_area -1", {INVALID}, c);
        c.opt.max_area = kNaN;
        map_row("max_area NaN", {INVALID, MORPH_ERR_NON_FINITE}, c);
        // The vertex limits of these rows are lowered so the suite stays fast however late the
        // library notices (at the default 4,000,000 the cost is the library's to keep small).
        c.opt.max_area = 1e-12;
        c.opt.max_vertices = 50000;
        map_row("max_area 1e-12 (too many vertices)", {MORPH_ERR_LIMIT}, c);
        c.opt.max_vertices = 0;
        c.opt.max_area = 0;
        c.opt.tolerance = -1;
        map_row("tolerance -1", {INVALID}, c);
        c.opt.tolerance = kNaN;
        map_row("tolerance NaN", {INVALID, MORPH_ERR_NON_FINITE}, c);
        c.opt.tolerance = 0;
        c.opt.min_angle_deg = 90;
        c.opt.max_vertices = 50000;
        map_row("min_angle 90 (unreachable: clamped or refused, not refined to the limit)", {OK, INVALID}, c);
        c.opt.max_vertices = 0;
        c.opt.min_angle_deg = kNaN;
        map_row("min_angle NaN", {INVALID, MORPH_ERR_NON_FINITE}, c);
    }
    {
        MapCase c;
        c.src.push_back(con(MORPH_BOUNDARY, {0, 0, 1e30, 0, 1e30, 1e30, 0, 1e30}));
        c.dst.push_back(con(MORPH_BOUNDARY, {0, 0, 1e30, 0, 1e30, 2e30, 0, 1e30}));
        c.opt.max_vertices = 50000;
        map_row("boundary of 1e30 pixels", {MORPH_ERR_LIMIT}, c);
        c.opt.max_vertices = 0;
        c.src[0].xy = {0, 0, 1e-30, 0, 1e-30, 1e-30, 0, 1e-30};
        c.dst[0].xy = {0, 0, 1e-30, 0, 1e-30, 2e-30, 0, 1e-30};
        map_row("boundary of 1e-30 pixels", {OK, MORPH_ERR_DEGENERATE_INPUT}, c);
        c.src[0].xy = {1e15, 1e15, 1e15 + 64, 1e15, 1e15 + 64, 1e15 + 64, 1e15, 1e15 + 64};
        c.dst[0].xy = {1e15, 1e15, 1e15 + 64, 1e15, 1e15 + 64, 1e15 + 80, 1e15, 1e15 + 64};
        map_row("64 px square at 1e15 offset", kAny, c);
    }
    {
        MapCase c = square_pair({con(MORPH_STROKE, {20, 30, 40, 30}), circ(32, 44, 5)});
        c.same_handle = true;
        map_row("identity (src and dst one handle)", {OK}, c);
    }
    map_row("point exactly on the boundary", kAny, square_pair({con(MORPH_POINT, {8, 30})}, {con(MORPH_POINT, {8, 30})}));
    // A zero radius is refused either when the circle is added or when the map is built.
    row("map_build: circle of radius 0", {INVALID, MORPH_ERR_DEGENERATE_INPUT, MORPH_ERR_TOO_FEW_POINTS},
        [](morph_diagnostic *d) {
            morph_shape *s = make_shape({con(MORPH_BOUNDARY, kSquareSrc)});
            morph_shape *t = make_shape({con(MORPH_BOUNDARY, kSquareDst)});
            morph_status st = morph_shape_add_circle(s, 32, 32, 0, 0, nullptr, nullptr);
            morph_status st2 = morph_shape_add_circle(t, 32, 32, 0, 0, nullptr, nullptr);
            if (st == OK && st2 == OK) {
                morph_map *m = nullptr;
                st = morph_map_build(s, t, nullptr, &m, d);
                if (st >= 0) morph_map_destroy(m);
            } else if (d) {
                std::snprintf(d->message, sizeof d->message, "refused by morph_shape_add_circle");
                d->status = st != OK ? st : st2;
            }
            morph_shape_destroy(s);
            morph_shape_destroy(t);
            return st != OK ? st : st2;
        });
    map_row("stroke ending on the boundary on both sides (a junction)", {OK},
            // (8, 29) is the midpoint of the dst edge (6,52)-(10,6), as (8, 32) is of the src edge.
            square_pair({con(MORPH_STROKE, {8, 32, 30, 32})}, {con(MORPH_STROKE, {8, 29, 30, 33})}));
    // Two features on one spot on src but apart on dst: no bijection can keep both.
    for (double spacing : {5.0, 6.0, 8.0}) {
        // Once refined without end (MORPH_ERR_LIMIT at any vertex limit) though spacing 4 built.
        MapCase c;
        c.src.push_back(con(MORPH_BOUNDARY, {6, 6, 58, 10, 54, 58, 4, 50}));
        c.dst = c.src;
        c.opt.spacing = spacing;
        c.opt.max_vertices = 100000;
        map_row("identity map of a skewed quad, spacing " + std::to_string((int)spacing), {OK}, c);
    }
    {
        // A blob outline morphing into a rotated, reshaped blob, alone or with one stroke: valid
        // input that once failed (fold-overs left unrepaired at spacing 8.4; refinement past
        // 4,000,000 vertices at spacing 5 where ~20,000 are expected).
        auto blob = [](bool target) {
            Pts b;
            for (int i = 0; i < 96; ++i) {
                double a = 2 * M_PI * i / 96;
                double r = 380 * (1 + 0.12 * std::sin(3 * a) + (target ? 0.08 * std::cos(5 * a) : 0.05 * std::cos(2 * a)));
                b.push_back(512 + r * std::cos(a + (target ? 0.08 : 0)));
                b.push_back(512 + r * std::sin(a + (target ? 0.08 : 0)));
            }
            return b;
        };
        MapCase c;
        c.src.push_back(con(MORPH_BOUNDARY, blob(false)));
        c.dst.push_back(con(MORPH_BOUNDARY, blob(true)));
        c.opt.spacing = 8.4;
        c.opt.max_vertices = 200000;
        map_row("blob outline morph, spacing 8.4", {OK}, c);
        c.src.push_back(con(MORPH_STROKE, {512 - 114, 512 + 160, 512 + 114, 512 + 152}));
        c.dst.push_back(con(MORPH_STROKE, {512 - 114, 512 + 160, 512 + 137, 512 + 114}));
        c.opt.spacing = 5;
        // Known limitation: a polygon patch whose composite map still folds after untangling is
        // reported as a fold-over (L3 is not built yet), never returned as a map.
        map_row("blob outline with a stroke, spacing 5", {OK, MORPH_ERR_FOLDOVER}, c);
    }
    {
        // The same kind of blob with an octagonal loop inside, the target an affine image of the
        // source (x stretched 8%, sheared): valid, yet fold-overs were left unrepaired at
        // spacings of 12 px and below.
        auto affine = [](Pts p, bool target) {
            if (target)
                for (size_t i = 0; i < p.size(); i += 2) {
                    double dx = p[i] - 512, dy = p[i + 1] - 512;
                    p[i] = 512 + 12 + 1.08 * dx + 0.10 * dy;
                    p[i + 1] = 512 - 8 + 0.05 * dx + 0.93 * dy;
                }
            return p;
        };
        Pts b, loop;
        for (int i = 0; i < 96; ++i) {
            double a = 2 * M_PI * i / 96, r = 380 * (1 + 0.12 * std::sin(3 * a) + 0.05 * std::cos(2 * a));
            b.push_back(512 + r * std::cos(a));
            b.push_back(512 + r * std::sin(a));
        }
        for (int i = 0; i < 8; ++i) {
            double a = 2 * M_PI * i / 8;
            loop.push_back(512 - 159.6 + 45.6 * std::cos(a));
            loop.push_back(512 + 30.4 + 45.6 * std::sin(a));
        }
        MapCase c;
        c.src = {con(MORPH_BOUNDARY, affine(b, false)), con(MORPH_LOOP, affine(loop, false))};
        c.dst = {con(MORPH_BOUNDARY, affine(b, true)), con(MORPH_LOOP, affine(loop, true))};
        c.opt.max_vertices = 200000;
        for (double spacing : {12.0, 8.0}) {
            c.opt.spacing = spacing;
            // Known limitation: the arc-length samples of an affinely mapped outline fold a few
            // coarse triangles beside the loop, and repair (L1, L2) cannot grow across the loop;
            // the fold must then be reported, never returned as a map.
            map_row("blob with a loop under an affine target, spacing " + std::to_string((int)spacing),
                    {OK, MORPH_ERR_FOLDOVER}, c);
        }
    }
    map_row("two point features on one spot on src only",
            {MORPH_ERR_INTERSECTING_CONSTRAINTS, MORPH_ERR_TOPOLOGY, MORPH_ERR_DEGENERATE_INPUT},
            square_pair({con(MORPH_POINT, {30, 30}), con(MORPH_POINT, {30, 30})},
                        {con(MORPH_POINT, {30, 30}), con(MORPH_POINT, {31, 30})}));
}

// ---------------------------------------------------------------------------------------------
// Built-map accessors, rendering, deformation and export

struct Fixture {
    morph_shape *src = nullptr, *dst = nullptr;
    morph_map *map = nullptr;
    morph_map_info info{};
    Fixture() {
        src = make_shape({con(MORPH_BOUNDARY, kSquareSrc), con(MORPH_STROKE, {20, 32, 44, 32}), con(MORPH_POINT, {32, 20})});
        dst = make_shape({con(MORPH_BOUNDARY, kSquareDst), con(MORPH_STROKE, {18, 30, 46, 36}), con(MORPH_POINT, {34, 22})});
        morph_map_options o{};
        o.spacing = 6;
        morph_diagnostic d{};
        morph_status st = morph_map_build(src, dst, &o, &map, &d);
        REQUIRE_MESSAGE(st == OK, "fixture map: " << status_text(st) << " " << d.message);
        REQUIRE(morph_map_get_info(map, &info) == OK);
    }
    ~Fixture() {
        morph_map_destroy(map);
        morph_shape_destroy(src);
        morph_shape_destroy(dst);
    }
};

Fixture *g_fx = nullptr;

// Renders a frame with fresh guarded images; the inputs must stay untouched, and on failure
// the output too.
struct RenderSpec {
    int sw = 64, sh = 64, sc = 4, ss = 0;
    int dw = 64, dh = 64, dc = 4, ds = 0;
    int ow = 64, oh = 64, oc = 4, os = 0;
    bool null_src = false, null_dst = false, null_out = false;  // the view pointer
    bool null_sdata = false, null_ddata = false, null_odata = false;
    bool null_map = false;
    size_t obody = 0, sbody = 0;
    morph_render_options opt{};
    bool use_opt = true;
    int bg_w = -1, bg_h = -1, bg_c = 4;  // background image when bg_w >= 0
    bool bg_null_data = false;
};

morph_status run_render(const RenderSpec &r, std::unique_ptr<Img> *keep_out = nullptr) {
    Img s(r.sw, r.sh, r.sc, r.ss, 3, r.null_sdata, r.sbody), t(r.dw, r.dh, r.dc, r.ds, 5, r.null_ddata);
    auto o = std::make_unique<Img>(r.ow, r.oh, r.oc, r.os, 9, r.null_odata, r.obody);
    std::unique_ptr<Img> bg;
    morph_render_options opt = r.opt;
    if (r.bg_w >= 0) {
        bg = std::make_unique<Img>(r.bg_w, r.bg_h, r.bg_c, 0, 11, r.bg_null_data);
        opt.background_image = &bg->v;
    }
    morph_status st = morph_render_frame(r.null_map ? nullptr : g_fx->map, r.null_src ? nullptr : &s.v,
                                         r.null_dst ? nullptr : &t.v, r.null_out ? nullptr : &o->v,
                                         r.use_opt ? &opt : nullptr);
    CHECK_MESSAGE(s.unchanged(), "render_frame wrote into the source image");
    CHECK_MESSAGE(t.unchanged(), "render_frame wrote into the target image");
    if (bg) CHECK_MESSAGE(bg->unchanged(), "render_frame wrote into the background image");
    if (st < 0) {
        CHECK_MESSAGE(o->unchanged(), "a failed render_frame changed the output");
    } else {
        int rb = 0, re = r.oh;
        if (opt.row_begin != 0 || opt.row_end != 0) {
            rb = std::max(0, opt.row_begin);
            re = std::min(r.oh, opt.row_end);
        }
        CHECK_MESSAGE(o->changed_only_in_rows(rb, re), "render_frame wrote outside rows [" << rb << ", " << re
                                                                                          << ") or the row bytes");
    }
    if (keep_out) *keep_out = std::move(o);
    return st;
}

void render_row(const std::string &name, Statuses expect, RenderSpec r) {
    row_nodiag("render_frame: " + name, std::move(expect), [r]() { return run_render(r); });
}

// Two renders that differ only in options must give the same pixels (clamping).
void render_same_row(const std::string &name, morph_render_options a, morph_render_options b) {
    row_nodiag("render_frame: " + name, {OK}, [a, b]() {
        RenderSpec ra, rb;
        ra.opt = a;
        rb.opt = b;
        std::unique_ptr<Img> oa, ob;
        morph_status sa = run_render(ra, &oa);
        morph_status sb = run_render(rb, &ob);
        CHECK(sb == OK);
        if (sa == OK && sb == OK) CHECK_MESSAGE(oa->same_pixels(*ob), "clamped parameter renders differently");
        return sa;
    });
}

void add_map_accessor_rows() {
    row_nodiag("map_destroy(NULL)", {OK}, [] { morph_map_destroy(nullptr); return OK; });
    row_nodiag("map_get_info(NULL)", {INVALID}, [] { morph_map_info i; return morph_map_get_info(nullptr, &i); });
    row_nodiag("map_get_info(map, NULL)", {INVALID}, [] { return morph_map_get_info(g_fx->map, nullptr); });
    row_nodiag("map_copy_coarse(NULL)", {INVALID}, [] {
        Guarded<double> xy(16);
        morph_status st = morph_map_copy_coarse(nullptr, xy.data(), nullptr, nullptr, nullptr);
        CHECK(xy.unchanged());
        return st;
    });
    row_nodiag("map_copy_coarse all NULL", {OK}, [] { return morph_map_copy_coarse(g_fx->map, nullptr, nullptr, nullptr, nullptr); });
    row_nodiag("map_copy_coarse guarded", {OK}, [] {
        const morph_map_info &i = g_fx->info;
        Guarded<double> s(2 * (size_t)i.num_samples), d(2 * (size_t)i.num_samples);
        Guarded<int> tri(3 * (size_t)i.num_coarse_triangles), patch((size_t)i.num_coarse_triangles);
        morph_status st = morph_map_copy_coarse(g_fx->map, s.data(), d.data(), tri.data(), patch.data());
        CHECK(s.guards_intact());
        CHECK(d.guards_intact());
        CHECK(tri.guards_intact());
        CHECK(patch.guards_intact());
        int bad = 0;
        for (int k = 0; k < 3 * i.num_coarse_triangles; ++k) bad += tri[(size_t)k] < 0 || tri[(size_t)k] >= i.num_samples;
        for (int k = 0; k < i.num_coarse_triangles; ++k) bad += patch[(size_t)k] < 0 || patch[(size_t)k] >= i.num_patches;
        CHECK(bad == 0);
        return st;
    });
    row_nodiag("map_copy_dense(NULL)", {INVALID}, [] {
        Guarded<double> xy(16);
        morph_status st = morph_map_copy_dense(nullptr, MORPH_SRC, xy.data(), nullptr, nullptr, nullptr);
        CHECK(xy.unchanged());
        return st;
    });
    for (int side : {2, 1000, 0x7FFFFFFE}) {
        row_nodiag("map_copy_dense side " + std::to_string(side), {INVALID}, [side] {
            Guarded<double> xy(16);
            morph_status st = morph_map_copy_dense(g_fx->map, (morph_side)side, xy.data(), nullptr, nullptr, nullptr);
            CHECK(xy.unchanged());
            return st;
        });
    }
    for (int side : {0, 1}) {
        row_nodiag("map_copy_dense guarded side " + std::to_string(side), {OK}, [side] {
            const morph_map_info &i = g_fx->info;
            size_t nv = (size_t)i.num_dense_vertices[side], nt = (size_t)i.num_dense_triangles[side];
            Guarded<double> xy(2 * nv), mapped(2 * nv);
            Guarded<int> tri(3 * nt), patch(nt);
            morph_status st = morph_map_copy_dense(g_fx->map, (morph_side)side, xy.data(), tri.data(), mapped.data(), patch.data());
            CHECK(xy.guards_intact());
            CHECK(mapped.guards_intact());
            CHECK(tri.guards_intact());
            CHECK(patch.guards_intact());
            int bad = 0;
            for (size_t k = 0; k < 3 * nt; ++k) bad += tri[k] < 0 || tri[k] >= (int)nv;
            for (size_t k = 0; k < 2 * nv; ++k) bad += !std::isfinite(xy[k]) || !std::isfinite(mapped[k]);
            CHECK(bad == 0);
            return st;
        });
    }
    row_nodiag("map_point(NULL map)", {INVALID}, [] {
        double x = 7, y = 7;
        morph_status st = morph_map_point(nullptr, MORPH_SRC, 30, 30, &x, &y);
        return st;
    });
    row_nodiag("map_point out_x NULL", {INVALID}, [] {
        double y = 7;
        return morph_map_point(g_fx->map, MORPH_SRC, 30, 30, nullptr, &y);
    });
    row_nodiag("map_point out_y NULL", {INVALID}, [] {
        double x = 7;
        return morph_map_point(g_fx->map, MORPH_SRC, 30, 30, &x, nullptr);
    });
    row_nodiag("map_point side 2", {INVALID}, [] {
        double x, y;
        return morph_map_point(g_fx->map, (morph_side)2, 30, 30, &x, &y);
    });
    struct P { const char *name; double x, y; Statuses e; };
    for (const P &p : {P{"NaN x", kNaN, 30, {MORPH_ERR_NON_FINITE}}, P{"+Inf y", 30, kInf, {MORPH_ERR_NON_FINITE}},
                       P{"-Inf x", -kInf, 30, {MORPH_ERR_NON_FINITE}}, P{"far outside", 1000, 30, {MORPH_ERR_OUTSIDE_SHAPE}},
                       P{"at 1e30", 1e30, 1e30, {MORPH_ERR_OUTSIDE_SHAPE}}, P{"at -1e-30", -1e-30, 30, {MORPH_ERR_OUTSIDE_SHAPE}},
                       P{"at 1e308", 1.7e308, -1.7e308, {MORPH_ERR_OUTSIDE_SHAPE}}}) {
        for (int side : {0, 1}) {
            row_nodiag(std::string("map_point ") + p.name + (side ? " from dst" : " from src"), p.e, [p, side] {
                double x = 7, y = 7;
                return morph_map_point(g_fx->map, (morph_side)side, p.x, p.y, &x, &y);
            });
        }
    }
    row_nodiag("map_point round trip inside", {OK}, [] {
        double x = 0, y = 0, bx = 0, by = 0;
        morph_status st = morph_map_point(g_fx->map, MORPH_SRC, 27.25, 40.5, &x, &y);
        if (st != OK) return st;
        CHECK(std::isfinite(x));
        CHECK(std::isfinite(y));
        st = morph_map_point(g_fx->map, MORPH_DST, x, y, &bx, &by);
        CHECK(std::fabs(bx - 27.25) < 0.5);
        CHECK(std::fabs(by - 40.5) < 0.5);
        return st;
    });
    row_nodiag("map_point of a feature point lands on its counterpart", {OK}, [] {
        double x = 0, y = 0;
        morph_status st = morph_map_point(g_fx->map, MORPH_SRC, 32, 20, &x, &y);
        CHECK(std::fabs(x - 34) <= 1e-4);
        CHECK(std::fabs(y - 22) <= 1e-4);
        return st;
    });
    row_nodiag("map_inverted_at(NULL) is -1", {OK}, [] { CHECK(morph_map_inverted_at(nullptr, 0.5) == -1); return OK; });
    row_nodiag("map_inverted_at clamps t", {OK}, [] {
        int a0 = morph_map_inverted_at(g_fx->map, 0), a1 = morph_map_inverted_at(g_fx->map, 1);
        CHECK(a0 == 0);
        CHECK(a1 == 0);
        CHECK(morph_map_inverted_at(g_fx->map, -5) == a0);
        CHECK(morph_map_inverted_at(g_fx->map, 7) == a1);
        CHECK(morph_map_inverted_at(g_fx->map, -kInf) == a0);
        CHECK(morph_map_inverted_at(g_fx->map, kInf) == a1);
        CHECK(morph_map_inverted_at(g_fx->map, 1e300) == a1);
        int n = morph_map_inverted_at(g_fx->map, kNaN);
        CHECK(n >= -1);
        return OK;
    });
}

void add_render_rows() {
    RenderSpec base;
    render_row("valid, default options", {OK}, base);
    {
        RenderSpec r = base;
        r.use_opt = false;
        render_row("options NULL", {OK}, r);
    }
    { RenderSpec r = base; r.null_map = true; render_row("map NULL", {INVALID}, r); }
    { RenderSpec r = base; r.null_src = true; render_row("src NULL", {INVALID, IMAGE}, r); }
    { RenderSpec r = base; r.null_dst = true; render_row("dst NULL", {INVALID, IMAGE}, r); }
    { RenderSpec r = base; r.null_out = true; render_row("out NULL", {INVALID, IMAGE}, r); }
    { RenderSpec r = base; r.null_sdata = true; render_row("src data NULL", {IMAGE}, r); }
    { RenderSpec r = base; r.null_ddata = true; render_row("dst data NULL", {IMAGE}, r); }
    { RenderSpec r = base; r.null_odata = true; render_row("out data NULL", {IMAGE}, r); }
    { RenderSpec r = base; r.ow = 0; render_row("out width 0", {IMAGE}, r); }
    { RenderSpec r = base; r.oh = 0; render_row("out height 0", {IMAGE}, r); }
    { RenderSpec r = base; r.ow = -64; render_row("out width -64", {IMAGE}, r); }
    { RenderSpec r = base; r.oh = -1; r.obody = 64 * 64 * 4; render_row("out height -1", {IMAGE}, r); }
    { RenderSpec r = base; r.sw = 0; r.sh = 0; render_row("src 0x0", {IMAGE}, r); }
    { RenderSpec r = base; r.dh = 0; render_row("dst height 0", {IMAGE}, r); }
    { RenderSpec r = base; r.os = 64 * 4 - 1; render_row("out stride one byte short", {IMAGE}, r); }
    { RenderSpec r = base; r.os = 4; render_row("out stride of one pixel", {IMAGE}, r); }
    { RenderSpec r = base; r.ss = 64 * 4 - 4; render_row("src stride short", {IMAGE}, r); }
    { RenderSpec r = base; r.ds = 3 * 64; render_row("dst stride short", {IMAGE}, r); }
    { RenderSpec r = base; r.os = -256; r.obody = 64 * 256; render_row("out stride negative", {IMAGE}, r); }
    { RenderSpec r = base; r.ss = -256; r.sbody = 64 * 256; render_row("src stride negative", {IMAGE}, r); }
    for (int c : {0, 2, 5, -1, 255}) {
        RenderSpec r = base;
        r.oc = c;
        if (c <= 0 || c > 4) r.obody = 64 * 64 * 4;
        render_row("out channels " + std::to_string(c), {IMAGE}, r);
        RenderSpec q = base;
        q.sc = c;
        if (c <= 0 || c > 4) q.sbody = 64 * 64 * 4;
        render_row("src channels " + std::to_string(c), {IMAGE}, q);
    }
    {
        RenderSpec r = base;
        r.ow = INT_MAX;
        r.oh = INT_MAX;
        r.obody = 4096;
        render_row("out INT_MAX x INT_MAX", {MORPH_ERR_LIMIT, IMAGE}, r);
        r = base;
        r.ow = INT_MAX / 2;
        r.oh = 1;
        r.obody = 4096;
        render_row("out width INT_MAX/2 (row bytes overflow int)", {MORPH_ERR_LIMIT, IMAGE}, r);
        r = base;
        r.sw = INT_MAX / 3;
        r.sh = 3;
        r.sc = 3;
        r.sbody = 4096;
        render_row("src width INT_MAX/3 RGB (row bytes overflow int)", {MORPH_ERR_LIMIT, IMAGE}, r);
    }
    // Channel mismatches are allowed for frames: grey expands, alpha is added.
    for (int sc : {1, 3, 4})
        for (int dc : {1, 3, 4})
            for (int oc : {1, 3, 4}) {
                if (sc == dc && dc == oc) continue;
                RenderSpec r = base;
                r.sc = sc;
                r.dc = dc;
                r.oc = oc;
                r.opt.t = 0.5;
                r.opt.w = 0.5;
                render_row("channels src " + std::to_string(sc) + " dst " + std::to_string(dc) + " out " + std::to_string(oc), {OK}, r);
            }
    {
        RenderSpec r = base;
        r.sw = 1;
        r.sh = 1;
        r.dw = 3;
        r.dh = 200;
        r.ow = 7;
        r.oh = 5;
        r.os = 7 * 4 + 13;
        render_row("tiny and odd image sizes with padded stride", {OK}, r);
    }
    { RenderSpec r = base; r.opt.background = (morph_background)5; render_row("background 5", {INVALID}, r); }
    { RenderSpec r = base; r.opt.background = (morph_background)0x7FFFFFFE; render_row("background 0x7FFFFFFE", {INVALID}, r); }
    { RenderSpec r = base; r.opt.quality = (morph_quality)2; render_row("quality 2", {INVALID}, r); }
    { RenderSpec r = base; r.opt.simd = (morph_simd)4; render_row("simd 4", {INVALID}, r); }
    { RenderSpec r = base; r.opt.simd = (morph_simd)-1; render_row("simd -1", {INVALID}, r); }
    { RenderSpec r = base; r.opt.background = MORPH_BG_IMAGE; render_row("BG_IMAGE without an image", {INVALID, IMAGE}, r); }
    {
        RenderSpec r = base;
        r.opt.background = MORPH_BG_IMAGE;
        r.bg_w = 32;
        r.bg_h = 64;
        render_row("BG_IMAGE of another size", {IMAGE}, r);
        r.bg_w = 64;
        r.bg_null_data = true;
        render_row("BG_IMAGE with NULL data", {IMAGE}, r);
        r.bg_null_data = false;
        render_row("BG_IMAGE valid", {OK}, r);
        r.bg_c = 3;
        render_row("BG_IMAGE with other channels", {OK, IMAGE}, r);
        r.bg_c = 2;
        render_row("BG_IMAGE with 2 channels", {IMAGE}, r);
    }
    for (int bg : {1, 3, 4}) {
        RenderSpec r = base;
        r.opt.background = (morph_background)bg;
        r.opt.color[0] = 1;
        r.opt.color[3] = 200;
        r.opt.quality = MORPH_QUALITY_HIGH;
        render_row("background " + std::to_string(bg) + ", high quality", {OK}, r);
    }
    {
        RenderSpec r = base;
        r.opt.row_begin = 10;
        r.opt.row_end = 20;
        render_row("rows [10, 20)", {OK}, r);
        r.opt.row_begin = 63;
        r.opt.row_end = 64;
        render_row("rows [63, 64)", {OK}, r);
        r.opt.row_begin = -5;
        r.opt.row_end = 10;
        render_row("rows [-5, 10)", {OK, INVALID}, r);
        r.opt.row_begin = 10;
        r.opt.row_end = 5;
        render_row("rows [10, 5)", {OK, INVALID}, r);
        r.opt.row_begin = 0;
        r.opt.row_end = 1000;
        render_row("rows [0, 1000)", {OK, INVALID}, r);
        r.opt.row_begin = 30;
        r.opt.row_end = 30;
        render_row("rows [30, 30)", {OK, INVALID}, r);
        r.opt.row_begin = INT_MIN;
        r.opt.row_end = INT_MAX;
        render_row("rows [INT_MIN, INT_MAX)", {OK, INVALID}, r);
    }
    {
        RenderSpec r = base;
        r.opt.threads = -1;
        render_row("threads -1", {OK, INVALID}, r);
        r.opt.threads = 1000;
        render_row("threads 1000", {OK}, r);
        r.opt.threads = 3;
        r.opt.row_begin = 5;
        r.opt.row_end = 9;
        render_row("threads 3 on 4 rows", {OK}, r);
    }
    {
        RenderSpec r = base;
        r.opt.t = kNaN;
        render_row("t NaN", kAny, r);
        r.opt.t = 0.5;
        r.opt.w = kNaN;
        render_row("w NaN", kAny, r);
    }
    auto opts = [](double t, double w) {
        morph_render_options o{};
        o.t = t;
        o.w = w;
        return o;
    };
    render_same_row("t -1 same as t 0", opts(-1, 0.3), opts(0, 0.3));
    render_same_row("t 2 same as t 1", opts(2, 0.3), opts(1, 0.3));
    render_same_row("t +Inf same as t 1", opts(kInf, 0.3), opts(1, 0.3));
    render_same_row("t -Inf same as t 0", opts(-kInf, 0.3), opts(0, 0.3));
    render_same_row("t 1e300 same as t 1", opts(1e300, 0.3), opts(1, 0.3));
    render_same_row("w -0.5 same as w 0", opts(0.4, -0.5), opts(0.4, 0));
    render_same_row("w 3 same as w 1", opts(0.4, 3), opts(0.4, 1));
    render_same_row("w +Inf same as w 1", opts(0.4, kInf), opts(0.4, 1));
    render_same_row("w -Inf same as w 0", opts(0.4, -kInf), opts(0.4, 0));
}

struct DeformSpec {
    int iw = 64, ih = 64, ic = 4, is = 0;
    int ow = 64, oh = 64, oc = 4, os = 0;
    bool null_map = false, null_image = false, null_out = false, alias = false, null_idata = false;
    morph_fill fill = MORPH_FILL_INPAINT;
    morph_render_options opt{};
    bool use_opt = true;
    int bg_w = -1, bg_h = -1;
};

morph_status run_deform(const DeformSpec &r, std::unique_ptr<Img> *keep = nullptr) {
    Img im(r.iw, r.ih, r.ic, r.is, 4, r.null_idata);
    auto o = std::make_unique<Img>(r.ow, r.oh, r.oc, r.os, 8);
    std::unique_ptr<Img> bg;
    morph_render_options opt = r.opt;
    if (r.bg_w >= 0) {
        bg = std::make_unique<Img>(r.bg_w, r.bg_h, 4, 0, 12);
        opt.background_image = &bg->v;
    }
    double ms = -1;
    morph_image *out = r.alias ? &im.v : &o->v;
    morph_status st = morph_render_deform(r.null_map ? nullptr : g_fx->map, r.null_image ? nullptr : &im.v,
                                          r.null_out ? nullptr : out, r.fill, r.use_opt ? &opt : nullptr, &ms);
    if (!r.alias) CHECK_MESSAGE(im.unchanged(), "render_deform wrote into its input image");
    if (st < 0) {
        CHECK(o->unchanged());
        if (r.alias) CHECK(im.unchanged());
    } else {
        CHECK(o->changed_only_inside());
        CHECK(ms >= 0);
    }
    if (keep) *keep = std::move(o);
    return st;
}

void deform_row(const std::string &name, Statuses expect, DeformSpec r) {
    row_nodiag("render_deform: " + name, std::move(expect), [r]() { return run_deform(r); });
}

void add_deform_rows() {
    DeformSpec base;
    base.opt.t = 1;
    deform_row("valid inpainting", {OK}, base);
    { DeformSpec r = base; r.use_opt = false; deform_row("options NULL", {OK}, r); }
    { DeformSpec r = base; r.null_map = true; deform_row("map NULL", {INVALID}, r); }
    { DeformSpec r = base; r.null_image = true; deform_row("image NULL", {INVALID, IMAGE}, r); }
    { DeformSpec r = base; r.null_out = true; deform_row("out NULL", {INVALID, IMAGE}, r); }
    { DeformSpec r = base; r.null_idata = true; deform_row("image data NULL", {IMAGE}, r); }
    { DeformSpec r = base; r.alias = true; deform_row("out aliases image", {INVALID, IMAGE}, r); }
    { DeformSpec r = base; r.ow = 63; deform_row("out narrower than image", {IMAGE, INVALID}, r); }
    { DeformSpec r = base; r.oh = 65; deform_row("out taller than image", {IMAGE, INVALID}, r); }
    { DeformSpec r = base; r.oc = 3; deform_row("out RGB, image RGBA (channel counts must match)", {IMAGE}, r); }
    { DeformSpec r = base; r.ic = 1; r.oc = 1; deform_row("grey image", {OK}, r); }
    { DeformSpec r = base; r.is = 100; deform_row("image stride short", {IMAGE}, r); }
    { DeformSpec r = base; r.os = 255; deform_row("out stride short", {IMAGE}, r); }
    { DeformSpec r = base; r.os = 64 * 4 + 3; deform_row("out stride padded", {OK}, r); }
    { DeformSpec r = base; r.ic = 2; r.oc = 2; deform_row("2 channels", {IMAGE}, r); }
    { DeformSpec r = base; r.iw = 0; r.ow = 0; deform_row("zero width", {IMAGE}, r); }
    { DeformSpec r = base; r.fill = (morph_fill)4; deform_row("fill 4", {INVALID}, r); }
    { DeformSpec r = base; r.fill = (morph_fill)0x7FFFFFFE; deform_row("fill 0x7FFFFFFE", {INVALID}, r); }
    { DeformSpec r = base; r.fill = MORPH_FILL_BACKGROUND; deform_row("fill background without one", {INVALID, IMAGE}, r); }
    {
        DeformSpec r = base;
        r.fill = MORPH_FILL_BACKGROUND;
        r.bg_w = 64;
        r.bg_h = 32;
        deform_row("fill background of another size", {IMAGE}, r);
        r.bg_h = 64;
        deform_row("fill background valid", {OK}, r);
    }
    for (int f : {1, 2}) {
        DeformSpec r = base;
        r.fill = (morph_fill)f;
        deform_row("fill " + std::to_string(f), {OK}, r);
    }
    { DeformSpec r = base; r.opt.t = kNaN; deform_row("t NaN", kAny, r); }
    { DeformSpec r = base; r.opt.row_begin = 10; r.opt.row_end = 12; deform_row("rows [10, 12)", {OK, INVALID}, r); }
    auto same = [](const std::string &name, double ta, double tb) {
        row_nodiag("render_deform: " + name, {OK}, [ta, tb]() {
            DeformSpec a, b;
            a.opt.t = ta;
            b.opt.t = tb;
            std::unique_ptr<Img> oa, ob;
            morph_status sa = run_deform(a, &oa), sb = run_deform(b, &ob);
            CHECK(sb == OK);
            if (sa == OK && sb == OK) CHECK_MESSAGE(oa->same_pixels(*ob), "clamped t deforms differently");
            return sa;
        });
    };
    same("t 5 same as t 1", 5, 1);
    same("t -5 same as t 0", -5, 0);
    same("t +Inf same as t 1", kInf, 1);
}

void add_export_rows() {
    row_nodiag("mesh_export_size(NULL)", {INVALID}, [] {
        int v = -7, t = -7;
        return morph_mesh_export_size(nullptr, &v, &t);
    });
    row_nodiag("mesh_export_size(map, NULL, NULL)", {INVALID, OK}, [] { return morph_mesh_export_size(g_fx->map, nullptr, nullptr); });
    row_nodiag("mesh_export(NULL)", {INVALID}, [] {
        Guarded<float> p(16);
        morph_status st = morph_mesh_export(nullptr, 0, 64, 64, 64, 64, p.data(), nullptr, nullptr, 8, nullptr, 0);
        CHECK(p.unchanged());
        return st;
    });
    struct ExportCase {
        std::string name;
        Statuses e;
        int dv, dt;      // capacity offsets from the exact counts
        int sw, sh, dw, dh;
        double t;
        bool pos, uvs, uvd, idx;
    };
    std::vector<ExportCase> cases = {
        {"exact capacities", {OK}, 0, 0, 64, 64, 64, 64, 0.5, true, true, true, true},
        {"all outputs NULL", {OK}, -1000000, -1000000, 64, 64, 64, 64, 0.5, false, false, false, false},
        {"vertex capacity one short", {MORPH_ERR_BUFFER_TOO_SMALL}, -1, 0, 64, 64, 64, 64, 0.5, true, true, true, true},
        {"vertex capacity one short, only uv_dst", {MORPH_ERR_BUFFER_TOO_SMALL}, -1, 0, 64, 64, 64, 64, 0.5, false, false, true, false},
        {"triangle capacity one short", {MORPH_ERR_BUFFER_TOO_SMALL}, 0, -1, 64, 64, 64, 64, 0.5, true, true, true, true},
        {"capacities 0 with buffers", {MORPH_ERR_BUFFER_TOO_SMALL}, -1000000, -1000000, 64, 64, 64, 64, 0.5, true, false, false, true},
        {"indices only, vertex capacity 0", {OK}, -1000000, 0, 64, 64, 64, 64, 0.5, false, false, false, true},
        {"src_w 0", {INVALID, IMAGE}, 0, 0, 0, 64, 64, 64, 0.5, true, true, true, true},
        {"dst_h -3", {INVALID, IMAGE}, 0, 0, 64, 64, 64, -3, 0.5, true, true, true, true},
        {"t NaN", kAny, 0, 0, 64, 64, 64, 64, std::numeric_limits<double>::quiet_NaN(), true, true, true, true},
        {"capacity larger than needed", {OK}, 100, 100, 64, 64, 64, 64, 0.25, true, true, true, true},
    };
    for (const ExportCase &c : cases) {
        row_nodiag("mesh_export: " + c.name, c.e, [c] {
            int nv = -1, nt = -1;
            REQUIRE(morph_mesh_export_size(g_fx->map, &nv, &nt) == OK);
            REQUIRE(nv > 0);
            REQUIRE(nt > 0);
            int cv = std::max(0, nv + c.dv), ct = std::max(0, nt + c.dt);
            Guarded<float> p(2 * (size_t)cv), us(2 * (size_t)cv), ud(2 * (size_t)cv);
            Guarded<uint32_t> ix(3 * (size_t)ct);
            morph_status st = morph_mesh_export(g_fx->map, c.t, c.sw, c.sh, c.dw, c.dh, c.pos ? p.data() : nullptr,
                                                c.uvs ? us.data() : nullptr, c.uvd ? ud.data() : nullptr, cv,
                                                c.idx ? ix.data() : nullptr, ct);
            CHECK(p.guards_intact());
            CHECK(us.guards_intact());
            CHECK(ud.guards_intact());
            CHECK(ix.guards_intact());
            if (st < 0) {
                CHECK_MESSAGE((p.unchanged() && us.unchanged() && ud.unchanged() && ix.unchanged()),
                              "a failed mesh_export wrote into a buffer");
            } else if (c.idx) {
                int bad = 0;
                for (size_t k = 0; k < 3 * (size_t)nt; ++k) bad += ix[k] >= (uint32_t)nv;
                CHECK(bad == 0);
            }
            if (st == OK && c.uvs) {
                // Only the first nv vertices are meaningful; past them must be untouched.
                bool tail_untouched = std::equal(us.raw.begin() + Guarded<float>::G + 2 * (size_t)nv * sizeof(float), us.raw.end(),
                                                 us.snap.begin() + Guarded<float>::G + 2 * (size_t)nv * sizeof(float));
                CHECK_MESSAGE(tail_untouched, "mesh_export wrote past num_vertices");
            }
            return st;
        });
    }
    auto same_t = [](const std::string &name, double ta, double tb) {
        row_nodiag("mesh_export: " + name, {OK}, [ta, tb] {
            int nv = 0, nt = 0;
            REQUIRE(morph_mesh_export_size(g_fx->map, &nv, &nt) == OK);
            std::vector<float> a(2 * (size_t)nv), b(2 * (size_t)nv);
            morph_status sa = morph_mesh_export(g_fx->map, ta, 64, 64, 64, 64, a.data(), nullptr, nullptr, nv, nullptr, 0);
            morph_status sb = morph_mesh_export(g_fx->map, tb, 64, 64, 64, 64, b.data(), nullptr, nullptr, nv, nullptr, 0);
            CHECK(sb == OK);
            CHECK_MESSAGE(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0, "clamped t exports differently");
            return sa;
        });
    };
    same_t("t -2 same as t 0", -2, 0);
    same_t("t 9 same as t 1", 9, 1);
    same_t("t -Inf same as t 0", -kInf, 0);
}

// ---------------------------------------------------------------------------------------------
// The .morph reader

const char *kValidMorph =
    "morph 1\n"
    "size 64 64\n"
    "boundary\n"
    "  src 8 8  56 8  56 56  8 56\n"
    "  dst 10 6 58 12 54 58 6 52\n"
    "stroke samples=6\n"
    "  src 20 32 44 32\n"
    "  dst 18 30 46 36\n";

struct ParseCase {
    std::string text;
    bool null_text = false, null_src = false, null_dst = false;
    size_t len_override = (size_t)-1;
    int fw = 0, fh = 0;
};

morph_status run_parse(const ParseCase &c, morph_diagnostic *d,
                       std::function<void(morph_status, const morph_diagnostic *, const morph_file_info &)> extra = {}) {
    // The text lives in an exact-size heap block with no terminator, so reading past len shows
    // up under AddressSanitizer.
    std::unique_ptr<char[]> buf(new char[c.text.size() ? c.text.size() : 1]);
    std::memcpy(buf.get(), c.text.data(), c.text.size());
    size_t len = c.len_override != (size_t)-1 ? c.len_override : c.text.size();
    static char sentinel;
    morph_shape *s = reinterpret_cast<morph_shape *>(&sentinel), *t = reinterpret_cast<morph_shape *>(&sentinel);
    morph_file_info info{};
    morph_status st = morph_parse(c.null_text ? nullptr : buf.get(), len, c.fw, c.fh, nullptr, c.null_src ? nullptr : &s,
                                  c.null_dst ? nullptr : &t, &info, d);
    if (st < 0) {
        if (!c.null_src) CHECK_MESSAGE(s == nullptr, "a failed morph_parse must set *src to NULL");
        if (!c.null_dst) CHECK_MESSAGE(t == nullptr, "a failed morph_parse must set *dst to NULL");
    } else {
        CHECK(s != nullptr);
        CHECK(t != nullptr);
        CHECK(morph_shape_count(s) == morph_shape_count(t));
        CHECK(morph_shape_count(s) == info.num_constraints);
    }
    if (extra) extra(st, d, info);
    if (s != reinterpret_cast<morph_shape *>(&sentinel)) morph_shape_destroy(s);
    if (t != reinterpret_cast<morph_shape *>(&sentinel)) morph_shape_destroy(t);
    return st;
}

void parse_row(const std::string &name, Statuses e, ParseCase c,
               std::function<void(morph_status, const morph_diagnostic *, const morph_file_info &)> extra = {}) {
    auto cp = std::make_shared<ParseCase>(std::move(c));
    row("parse: " + name, std::move(e), [cp, extra](morph_diagnostic *d) { return run_parse(*cp, d, extra); });
}

std::function<void(morph_status, const morph_diagnostic *, const morph_file_info &)> at_line(int line,
                                                                                          const char *word = nullptr) {
    return [line, word](morph_status st, const morph_diagnostic *d, const morph_file_info &) {
        if (st != MORPH_ERR_PARSE || !d) return;
        CHECK_MESSAGE(d->line == line, "diag->line " << d->line << ", want " << line << " (" << d->message << ")");
        CHECK(d->column >= 1);
        if (word) CHECK_MESSAGE(std::strstr(d->message, word) != nullptr, "message lacks '" << word << "': " << d->message);
    };
}

void add_parse_rows() {
    parse_row("valid", {OK}, ParseCase{kValidMorph}, [](morph_status st, const morph_diagnostic *, const morph_file_info &i) {
        if (st != OK) return;
        CHECK(i.version == 1);
        CHECK(i.has_size == 1);
        CHECK(i.width == 64);
        CHECK(i.height == 64);
        CHECK(i.num_constraints == 2);
    });
    { ParseCase c{kValidMorph}; c.null_text = true; parse_row("text NULL", {INVALID}, c); }
    { ParseCase c{""}; c.null_text = true; parse_row("text NULL, len 0", {INVALID, MORPH_ERR_PARSE}, c); }
    { ParseCase c{kValidMorph}; c.null_src = true; parse_row("src NULL", {INVALID}, c); }
    { ParseCase c{kValidMorph}; c.null_dst = true; parse_row("dst NULL", {INVALID}, c); }
    parse_row("empty text", {MORPH_ERR_PARSE}, ParseCase{""});
    parse_row("only comments", {MORPH_ERR_PARSE}, ParseCase{"# nothing\n\n   # here\n"});
    parse_row("version 2", {MORPH_ERR_PARSE}, ParseCase{"morph 2\n"}, at_line(1, "2"));
    parse_row("not a morph file", {MORPH_ERR_PARSE}, ParseCase{"\x89PNG\r\n\x1a\n"}, at_line(1));
    parse_row("dst line missing", {MORPH_ERR_PARSE}, ParseCase{"morph 1\nboundary\n  src 0 0 10 0 10 10\n"});
    parse_row("stroke with one dst point", {MORPH_ERR_PARSE},
              ParseCase{"morph 1\nboundary\n src 0 0 64 0 64 64\n dst 0 0 64 0 64 64\nstroke\n src 10 10 20 20\n dst 10 10\n"},
              at_line(7, "stroke"));
    parse_row("odd number count", {MORPH_ERR_PARSE}, ParseCase{"morph 1\nboundary\n src 0 0 64 0 64\n dst 0 0 64 0 64 64\n"}, at_line(3));
    parse_row("nan literal", {MORPH_ERR_PARSE, MORPH_ERR_NON_FINITE},
              ParseCase{"morph 1\nboundary\n src 0 0 64 0 nan 64\n dst 0 0 64 0 64 64\n"});
    parse_row("inf literal", {MORPH_ERR_PARSE, MORPH_ERR_NON_FINITE},
              ParseCase{"morph 1\nboundary\n src 0 0 64 0 inf 64\n dst 0 0 64 0 64 64\n"});
    parse_row("1e999 overflows", {MORPH_ERR_PARSE, MORPH_ERR_NON_FINITE},
              ParseCase{"morph 1\nboundary\n src 0 0 64 0 1e999 64\n dst 0 0 64 0 64 64\n"});
    parse_row("1e-999 underflows to 0 (finite)", {OK, MORPH_ERR_PARSE},
              ParseCase{"morph 1\nboundary\n src 0 0 64 1e-999 64 64\n dst 0 0 64 0 64 64\n"});
    parse_row("circle with negative radius", {MORPH_ERR_PARSE},
              ParseCase{"morph 1\nboundary\n src 0 0 64 0 64 64\n dst 0 0 64 0 64 64\ncircle\n src 30 30 -5\n dst 30 30 5\n"}, at_line(6));
    parse_row("unknown kind", {MORPH_ERR_PARSE}, ParseCase{"morph 1\nblob\n src 0 0\n dst 0 0\n"}, at_line(2));
    parse_row("samples=abc", {MORPH_ERR_PARSE},
              ParseCase{"morph 1\nstroke samples=abc\n src 0 0 10 10\n dst 0 0 10 10\n"}, at_line(2));
    parse_row("samples=99999999999999999999", {MORPH_ERR_PARSE, MORPH_ERR_LIMIT},
              ParseCase{"morph 1\nstroke samples=99999999999999999999\n src 0 0 10 10\n dst 0 0 10 10\n"});
    parse_row("size -5 7", {MORPH_ERR_PARSE}, ParseCase{"morph 1\nsize -5 7\n"}, at_line(2));
    parse_row("size 1e10 1e10", {MORPH_ERR_PARSE, MORPH_ERR_LIMIT}, ParseCase{"morph 1\nsize 10000000000 10000000000\n"});
    parse_row("frame without a size", {MORPH_ERR_PARSE}, ParseCase{"morph 1\nframe\n"});
    {
        ParseCase c{"morph 1\nframe\n"};
        c.fw = 64;
        c.fh = 48;
        parse_row("frame with a size from the caller", {OK}, c, [](morph_status st, const morph_diagnostic *, const morph_file_info &i) {
            if (st == OK) CHECK(i.frame == 1);
        });
        c.fw = -64;
        parse_row("frame with a negative caller size", {MORPH_ERR_PARSE, INVALID}, c);
    }
    {
        static const char kNul[] = "morph 1\nbound\0ary\n src 0 0 1 0 1 1\n dst 0 0 1 0 1 1\n";
        parse_row("embedded NUL", {MORPH_ERR_PARSE}, ParseCase{std::string(kNul, sizeof kNul - 1)});
    }
    {
        ParseCase c{kValidMorph};
        c.len_override = std::strlen(kValidMorph) - 12;  // cuts the last dst line short
        parse_row("len shorter than the text", {MORPH_ERR_PARSE}, c);
        c.len_override = 0;
        parse_row("len 0", {MORPH_ERR_PARSE}, c);
    }
    {
        std::string s = "morph 1\n";
        s.append(100000, '#');
        parse_row("a 100 kB comment line", {OK, MORPH_ERR_PARSE}, ParseCase{s});
        std::string deep = "morph 1\nboundary\n src";
        for (int i = 0; i < 20000; ++i) deep += " 1e308 -1e308";
        deep += "\n dst 0 0 1 0 1 1\n";
        parse_row("20000 huge finite points", {OK, MORPH_ERR_PARSE}, ParseCase{deep});
    }
    row("parse: text over MORPH_FILE_MAX_BYTES", {MORPH_ERR_LIMIT}, [](morph_diagnostic *d) {
        std::vector<char> big((size_t)MORPH_FILE_MAX_BYTES + 1, ' ');
        std::memcpy(big.data(), "morph 1\n", 8);
        morph_shape *s = nullptr, *t = nullptr;
        morph_status st = morph_parse(big.data(), big.size(), 0, 0, nullptr, &s, &t, nullptr, d);
        CHECK(s == nullptr);
        CHECK(t == nullptr);
        morph_shape_destroy(s);
        morph_shape_destroy(t);
        return st;
    });
    row("parse_file: path NULL", {INVALID}, [](morph_diagnostic *d) {
        morph_shape *s = nullptr, *t = nullptr;
        return morph_parse_file(nullptr, 0, 0, nullptr, &s, &t, nullptr, d);
    });
    row("parse_file: missing file", {MORPH_ERR_IO}, [](morph_diagnostic *d) {
        static char sentinel;
        morph_shape *s = reinterpret_cast<morph_shape *>(&sentinel), *t = s;
        morph_status st = morph_parse_file("/nonexistent/dir/x.morph", 0, 0, nullptr, &s, &t, nullptr, d);
        CHECK(s == nullptr);
        CHECK(t == nullptr);
        return st;
    });
    row("parse_file: a directory", {MORPH_ERR_IO}, [](morph_diagnostic *d) {
        morph_shape *s = nullptr, *t = nullptr;
        return morph_parse_file("/", 0, 0, nullptr, &s, &t, nullptr, d);
    });
    row("parse_file: src NULL", {INVALID}, [](morph_diagnostic *d) {
        morph_shape *t = nullptr;
        return morph_parse_file("/nonexistent", 0, 0, nullptr, nullptr, &t, nullptr, d);
    });
}

}  // namespace bad_input

TEST_CASE("bad input: the matrix" * doctest::test_suite("threads")) {
    using namespace bad_input;
    g_rows.clear();
    Fixture fx;
    g_fx = &fx;
    add_triangulate_rows();
    add_cdt_accessor_rows();
    add_shape_rows();
    add_map_rows();
    add_map_accessor_rows();
    add_render_rows();
    add_deform_rows();
    add_export_rows();
    add_parse_rows();
    int failed_rows = 0;
    for (const Row &r : g_rows) {
        INFO("row: ", r.name);
        morph_diagnostic d;
        std::memset(&d, 0, sizeof d);
        d.status = (morph_status)12345;
        std::memset(d.message, 'X', sizeof d.message);
        morph_status st = r.call(r.diag ? &d : nullptr);
        bool ok = true;
        if (!r.expect.empty()) {
            ok = std::find(r.expect.begin(), r.expect.end(), st) != r.expect.end();
            CHECK_MESSAGE(ok, r.name << ": got " << status_text(st) << ", documented " << statuses_text(r.expect)
                                     << (r.diag && st < 0 && std::memchr(d.message, 0, sizeof d.message) ? std::string(" [") + d.message + "]" : ""));
        }
        if (r.diag && st < 0) {
            const void *nul = std::memchr(d.message, 0, sizeof d.message);
            CHECK_MESSAGE(nul != nullptr, r.name << ": diagnostic message not terminated");
            if (nul) CHECK_MESSAGE(d.message[0] != 0, r.name << ": empty diagnostic message");
            CHECK_MESSAGE(d.status == st, r.name << ": diag->status " << (int)d.status << " differs from the returned " << (int)st);
        }
        failed_rows += !ok;
    }
    std::printf("bad-input matrix: %zu rows, %d with an unexpected status\n", g_rows.size(), failed_rows);
    std::fflush(stdout);
    g_fx = nullptr;
    g_rows.clear();
}

// Every stored fuzz input (seeds and saved crashes) replays without a failure.
namespace bad_input {
template <class F>
int replay_dir(const std::string &name, F run) {
    std::string here = __FILE__;
    size_t slash = here.find_last_of('/');
    std::string dir = (slash == std::string::npos ? std::string("tests/") : here.substr(0, slash + 1)) + "fuzz/corpus/" + name;
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) {
        FAIL_CHECK("no corpus at " << dir << ": every fuzz target's corpus must be replayed");
        return 0;
    }
    std::vector<std::string> files;
    for (const auto &e : std::filesystem::directory_iterator(dir, ec))
        if (e.is_regular_file()) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    for (const std::string &f : files) {
        std::ifstream in(f, std::ios::binary);
        std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        Isolated r = run_isolated([&]() {
            fuzz_replay::failures.clear();
            run(bytes.data(), bytes.size());
            return fuzz_replay::failures;
        });
        if (r.signal)
            FAIL_CHECK("fuzz input " << f << " crashed the library (signal " << r.signal << ")");
        else if (r.exit_code != 0)
            FAIL_CHECK("fuzz input " << f << " ended the process (exit status " << r.exit_code << ", a sanitizer report?)");
        else
            CHECK_MESSAGE(r.out.empty(), "fuzz input " << f << ": " << r.out);
    }
    return (int)files.size();
}
}  // namespace bad_input

TEST_CASE("bad input: stored fuzz inputs replay cleanly") {
    using namespace bad_input;
    // every target in tests/fuzz/ has its corpus folder, and each one holds inputs
    struct Target {
        const char *name;
        int (*run)(const uint8_t *, size_t);
    } targets[] = {{"fuzz_map", fuzz_map::run},
                   {"fuzz_parse", fuzz_parse::run},
                   {"fuzz_render", fuzz_render::run},
                   {"fuzz_trace", fuzz_trace::run},
                   {"fuzz_triangulate", fuzz_triangulate::run}};
    std::string here = __FILE__;
    size_t slash = here.find_last_of('/');
    std::string fuzz_dir = (slash == std::string::npos ? std::string("tests/") : here.substr(0, slash + 1)) + "fuzz";
    std::error_code ec;
    int sources = 0;
    for (const auto &e : std::filesystem::directory_iterator(fuzz_dir, ec)) {
        if (e.path().extension() != ".cpp") continue;
        ++sources;
        std::string stem = e.path().stem().string();
        bool known = false;
        for (const Target &t : targets) known = known || stem == t.name;
        CHECK_MESSAGE(known, "fuzz target " << stem << " has no replay here");
    }
    CHECK(sources == (int)(sizeof targets / sizeof targets[0]));
    for (const Target &t : targets) {
        int n = replay_dir(t.name, t.run);
        std::printf("fuzz replay: %s, %d inputs\n", t.name, n);
        CHECK_MESSAGE(n > 0, "no stored inputs replayed for " << t.name);
    }
}
