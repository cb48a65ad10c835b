// The smoothing stage (morph_map_options.smooth set): on random smooth warps of
// blobs with strokes and points the crease falls below the unsmoothed map's on every pair and
// every guarantee holds (both dense meshes exactly positive, by the tests' own exact predicate,
// features within 1e-4 px, strokes linear between their samples, the target mesh the image of
// the source mesh); exact similarities and affine targets stay exact; budgets are honoured;
// builds are bit-identical and frames identical across thread counts; bad budget options are
// refused; and each allocation of a smoothed build failed in turn fails cleanly.
#include "doctest.h"

#include "morph.h"
#include "test_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

namespace smooth_test {

using namespace test_geometry;

struct Con {
    morph_kind kind;
    Poly src;
    bool exact = false;
};

// A blob outline with two strokes and two points inside (source side).
std::vector<Con> blob(std::mt19937 &g) {
    std::uniform_real_distribution<double> U(-1, 1);
    std::vector<Con> c;
    Poly o;
    double a1 = 0.1 * U(g), a2 = 0.08 * U(g), ph = 3 * U(g);
    for (int i = 0; i < 64; ++i) {
        double a = 2 * kPi * i / 64, r = 110 * (1 + a1 * std::cos(2 * a + ph) + a2 * std::cos(3 * a));
        o.push_back({200 + r * std::cos(a), 200 + r * std::sin(a)});
    }
    c.push_back({MORPH_BOUNDARY, o});
    c.push_back({MORPH_STROKE, {{150 + 10 * U(g), 170}, {185, 150 + 8 * U(g)}, {215, 165}}});
    c.push_back({MORPH_STROKE, {{170, 240 + 6 * U(g)}, {235 + 8 * U(g), 235}}});
    c.push_back({MORPH_POINT, {{200 + 15 * U(g), 200 + 10 * U(g)}}});
    c.push_back({MORPH_POINT, {{140 + 10 * U(g), 215}}});
    return c;
}

using Xf = std::function<V(V)>;

// A smooth warp: sine displacements up to `amp` px, a rotation up to `rot` rad about the centre.
Xf warp(std::mt19937 &g, double amp, double rot) {
    std::uniform_real_distribution<double> U(-1, 1);
    double k1 = amp * U(g), k2 = amp * U(g), w1 = 45 + 15 * U(g), w2 = 45 + 15 * U(g), th = rot * U(g), p1 = 3 * U(g);
    return [=](V q) {
        double x = q.x + k1 * std::sin(q.y / w1 + p1), y = q.y + k2 * std::cos(q.x / w2);
        return V{200 + std::cos(th) * (x - 200) - std::sin(th) * (y - 200), 200 + std::sin(th) * (x - 200) + std::cos(th) * (y - 200)};
    };
}

/* Map options with the smoothing stage on. */
morph_map_options smooth_options() {
    morph_map_options o{};
    o.smooth = 1;
    return o;
}

struct MapPair {
    std::vector<Con> c;
    Xf f;
};

morph_status build(const MapPair &p, const morph_map_options &o, MapH &m, morph_diagnostic *d) {
    Shapes sh;
    if (!sh.s || !sh.d) return MORPH_ERR_OUT_OF_MEMORY;
    for (const Con &c : p.c) {
        std::vector<double> s, t;
        for (V v : c.src) {
            V w = p.f(v);
            s.push_back(v.x), s.push_back(v.y), t.push_back(w.x), t.push_back(w.y);
        }
        morph_constraint_options co{};
        co.exact = c.exact;
        if (morph_shape_add(sh.s, c.kind, s.data(), (int)c.src.size(), &co, nullptr) != MORPH_OK) return MORPH_ERR_INTERNAL;
        if (morph_shape_add(sh.d, c.kind, t.data(), (int)c.src.size(), &co, nullptr) != MORPH_OK) return MORPH_ERR_INTERNAL;
    }
    return morph_map_build(sh.s, sh.d, &o, &m.m, d);
}

struct Dense {
    std::vector<double> xy, mapped;
    std::vector<int> tri;
};

Dense copy_dense(const morph_map *m, morph_side side) {
    morph_map_info I;
    morph_map_get_info(m, &I);
    Dense D;
    D.xy.resize(2 * (size_t)I.num_dense_vertices[side]);
    D.mapped.resize(D.xy.size());
    D.tri.resize(3 * (size_t)I.num_dense_triangles[side]);
    REQUIRE(morph_map_copy_dense(m, side, D.xy.data(), D.tri.data(), D.mapped.data(), nullptr) == MORPH_OK);
    return D;
}

// Every guarantee of a built map, checked from outside: both dense meshes positive in their
// own positions and in their images (exact orientation), each sample within 1e-4 px of its
// counterpart both ways (point queries), and each stroke linear between its exact samples.
void check_guarantees(const morph_map *m, const MapPair &p) {
    morph_map_info I;
    REQUIRE(morph_map_get_info(m, &I) == MORPH_OK);
    CHECK(I.inverted_dense == 0);
    CHECK(I.max_feature_error <= 1e-4);
    for (int side = 0; side < 2; ++side) {
        Dense D = copy_dense(m, (morph_side)side);
        int bad = 0;
        for (size_t t = 0; t < D.tri.size(); t += 3) {
            V a{D.xy[2 * D.tri[t]], D.xy[2 * D.tri[t] + 1]}, b{D.xy[2 * D.tri[t + 1]], D.xy[2 * D.tri[t + 1] + 1]},
                c{D.xy[2 * D.tri[t + 2]], D.xy[2 * D.tri[t + 2] + 1]};
            V A{D.mapped[2 * D.tri[t]], D.mapped[2 * D.tri[t] + 1]}, B{D.mapped[2 * D.tri[t + 1]], D.mapped[2 * D.tri[t + 1] + 1]},
                C{D.mapped[2 * D.tri[t + 2]], D.mapped[2 * D.tri[t + 2] + 1]};
            bad += orient(a, b, c) <= 0 || orient(A, B, C) <= 0;
        }
        CHECK_MESSAGE(bad == 0, "side " << side << ": " << bad << " triangles not positive");
    }
    std::vector<double> cs(2 * (size_t)I.num_samples), cd(cs.size());
    REQUIRE(morph_map_copy_coarse(m, cs.data(), cd.data(), nullptr, nullptr) == MORPH_OK);
    double fe = 0;
    for (int i = 0; i < I.num_samples; ++i) {
        double x, y;
        REQUIRE(morph_map_point(m, MORPH_SRC, cs[2 * i], cs[2 * i + 1], &x, &y) == MORPH_OK);
        fe = std::max(fe, dist({x, y}, {cd[2 * i], cd[2 * i + 1]}));
        REQUIRE(morph_map_point(m, MORPH_DST, cd[2 * i], cd[2 * i + 1], &x, &y) == MORPH_OK);
        fe = std::max(fe, dist({x, y}, {cs[2 * i], cs[2 * i + 1]}));
    }
    CHECK(fe <= 1e-4);
    double lin = 0;
    for (const Con &c : p.c)
        if (c.kind == MORPH_STROKE && c.exact)
            for (size_t k = 0; k + 1 < c.src.size(); ++k)
                for (double s : {0.25, 0.5, 0.75}) {
                    V q = c.src[k] + s * (c.src[k + 1] - c.src[k]), want = p.f(c.src[k]) + s * (p.f(c.src[k + 1]) - p.f(c.src[k]));
                    double x, y;
                    REQUIRE(morph_map_point(m, MORPH_SRC, q.x, q.y, &x, &y) == MORPH_OK);
                    lin = std::max(lin, dist({x, y}, want));
                }
    CHECK_MESSAGE(lin <= 1e-4, "a stroke is " << lin << " px off linear between its samples");
}

morph_map_info info_of(const morph_map *m) {
    morph_map_info I;
    morph_map_get_info(m, &I);
    return I;
}

}  // namespace smooth_test

using namespace smooth_test;

TEST_CASE("smooth: random smooth warps of blobs, creases fall and every guarantee holds, both modes") {
    std::mt19937 g(2026);
    int built = 0, smoothed = 0;
    double sum_off = 0, sum_on = 0;
    for (int rep = 0; rep < 12; ++rep) {
        MapPair p{blob(g), nullptr};
        bool strong = rep % 2 == 0;
        p.f = warp(g, strong ? 25 : 8, strong ? 0.6 : 0.15);
        for (Con &c : p.c) c.exact = c.kind == MORPH_STROKE;
        for (int mode = 0; mode < 2; ++mode) {
            CAPTURE(rep);
            CAPTURE(mode);
            morph_map_options o = smooth_options();
            o.mode = (morph_map_mode)mode;
            morph_map_options off = o;
            off.smooth = 0;
            MapH mo, mn;
            morph_diagnostic d{};
            morph_status st = build(p, off, mo, &d);
            if (st == MORPH_ERR_INTERSECTING_CONSTRAINTS || st == MORPH_ERR_SELF_INTERSECTION || st == MORPH_ERR_TOPOLOGY) continue;
            REQUIRE_MESSAGE(st == MORPH_OK, d.message);
            REQUIRE_MESSAGE(build(p, o, mn, &d) == MORPH_OK, d.message);
            built++;
            morph_map_info a = info_of(mo.m), b = info_of(mn.m);
            CHECK(a.smooth_iterations == 0);
            CHECK(b.smooth_iterations > 0);
            CHECK(b.smooth_iterations <= 30);
            smoothed += b.smooth_iterations > 0;
            MESSAGE("crease p95 " << a.crease_p95 << " -> " << b.crease_p95 << ", conformal max " << a.conformal_max << " -> "
                                  << b.conformal_max << ", symmetric Dirichlet " << a.symmetric_dirichlet << " -> "
                                  << b.symmetric_dirichlet << " in " << b.smooth_iterations << " iterations");
            CHECK(b.crease_p95 < a.crease_p95);
            CHECK(b.symmetric_dirichlet < a.symmetric_dirichlet);
            CHECK(b.symmetric_dirichlet >= 4 - 1e-9);
            // one map both ways: the target mesh is the source mesh carried by the map
            CHECK(b.num_dense_vertices[1] == b.num_dense_vertices[0]);
            CHECK(b.num_dense_triangles[1] == b.num_dense_triangles[0]);
            check_guarantees(mn.m, p);
            sum_off += a.crease_p95;
            sum_on += b.crease_p95;
        }
    }
    CHECK(built >= 16);
    CHECK(smoothed == built);
    MESSAGE("mean crease p95 over " << built << " maps: " << sum_off / built << " unsmoothed, " << sum_on / built << " smoothed");
}

TEST_CASE("smooth: exact similarities and affine targets stay exact") {
    std::mt19937 g(5);
    std::uniform_real_distribution<double> U(-1, 1);
    for (int rep = 0; rep < 6; ++rep) {
        MapPair p{blob(g), nullptr};
        for (Con &c : p.c) c.exact = true; /* the given points are the samples: the coarse map is the target's */
        double a, b, c, d;
        if (rep % 2 == 0) {
            double th = U(g), s = 1 + 0.3 * U(g);
            a = s * std::cos(th), b = -s * std::sin(th), c = s * std::sin(th), d = s * std::cos(th);
        } else {
            a = 1 + 0.4 * U(g), b = 0.4 * U(g), c = 0.4 * U(g), d = 1 + 0.4 * U(g);
        }
        p.f = [=](V q) { return V{210 + a * (q.x - 200) + b * (q.y - 200), 190 + c * (q.x - 200) + d * (q.y - 200)}; };
        CAPTURE(rep);
        MapH m;
        morph_diagnostic dg{};
        REQUIRE_MESSAGE(build(p, smooth_options(), m, &dg) == MORPH_OK, dg.message);
        morph_map_info I = info_of(m.m);
        CHECK(I.smooth_iterations == 0);
        CHECK(I.crease_p95 <= 1e-9);
        CHECK(I.crease_max <= 1e-9);
        Dense D = copy_dense(m.m, MORPH_SRC);
        double err = 0;
        for (size_t v = 0; v < D.xy.size(); v += 2) {
            V want = p.f({D.xy[v], D.xy[v + 1]});
            err = std::max(err, dist(want, {D.mapped[v], D.mapped[v + 1]}));
        }
        CHECK_MESSAGE(err <= 1e-9, "a dense vertex is " << err << " px from the affine target");
        check_guarantees(m.m, p);
    }
}

TEST_CASE("smooth: budgets, the unsmoothed option and bad options") {
    std::mt19937 g(11);
    MapPair p{blob(g), nullptr};
    p.f = warp(g, 25, 0.5);
    morph_map_options o = smooth_options();
    o.smooth_iterations = 3;
    MapH m3, mt;
    morph_diagnostic d{};
    REQUIRE_MESSAGE(build(p, o, m3, &d) == MORPH_OK, d.message);
    morph_map_info I = info_of(m3.m);
    CHECK(I.smooth_iterations >= 1);
    CHECK(I.smooth_iterations <= 3);
    check_guarantees(m3.m, p);
    // a time budget too small for one iteration still gives a valid map
    o.smooth_iterations = 0;
    o.smooth_ms = 1e-6;
    REQUIRE_MESSAGE(build(p, o, mt, &d) == MORPH_OK, d.message);
    check_guarantees(mt.m, p);
    CHECK(info_of(mt.m).smooth_iterations <= 1);
    for (int k = 0; k < 3; ++k) {
        morph_map_options b = smooth_options();
        if (k == 0) b.smooth_iterations = -1;
        if (k == 1) b.smooth_ms = -1;
        if (k == 2) b.smooth_ms = std::nan("");
        MapH mb;
        morph_diagnostic db{};
        CHECK(build(p, b, mb, &db) == MORPH_ERR_INVALID_ARGUMENT);
        CHECK(mb.m == nullptr);
        CHECK(std::strlen(db.message) > 0);
    }
}

TEST_CASE("smooth: builds are bit-identical and frames identical across thread counts") {
    std::mt19937 g(99);
    MapPair p{blob(g), nullptr};
    p.f = warp(g, 25, 0.5);
    MapH a, b;
    morph_diagnostic d{};
    REQUIRE_MESSAGE(build(p, smooth_options(), a, &d) == MORPH_OK, d.message);
    REQUIRE_MESSAGE(build(p, smooth_options(), b, &d) == MORPH_OK, d.message);
    REQUIRE(info_of(a.m).smooth_iterations > 0);
    for (int side = 0; side < 2; ++side) {
        Dense x = copy_dense(a.m, (morph_side)side), y = copy_dense(b.m, (morph_side)side);
        CHECK(x.tri == y.tri);
        CHECK(std::memcmp(x.xy.data(), y.xy.data(), x.xy.size() * sizeof(double)) == 0);
        CHECK(std::memcmp(x.mapped.data(), y.mapped.data(), x.mapped.size() * sizeof(double)) == 0);
    }
    const int W = 400, H = 400;
    std::vector<unsigned char> src((size_t)W * H * 4), dst(src.size());
    for (size_t i = 0; i < src.size(); ++i) {
        src[i] = (unsigned char)((i * 13) ^ (i / 1600));
        dst[i] = (unsigned char)((i * 7) + (i / 400));
    }
    morph_image is{src.data(), W, H, 0, 4}, id{dst.data(), W, H, 0, 4};
    std::vector<unsigned char> ref;
    for (int threads : {1, 2, 4}) {
        std::vector<unsigned char> out((size_t)W * H * 4, 0);
        morph_image io{out.data(), W, H, 0, 4};
        morph_render_options ro{};
        ro.t = ro.w = 0.4;
        ro.threads = threads;
        REQUIRE(morph_render_frame(a.m, &is, &id, &io, &ro) == MORPH_OK);
        if (ref.empty()) ref = out;
        CHECK_MESSAGE(out == ref, "threads " << threads);
    }
}

namespace smooth_test {

struct Counter {
    std::unordered_map<void *, size_t> live;
    long calls = 0, fail_at = 0;
    static void *alloc_fn(void *user, size_t n) {
        Counter *c = static_cast<Counter *>(user);
        if (++c->calls == c->fail_at) return nullptr;
        void *p = std::malloc(n ? n : 1);
        if (p) c->live[p] = n;
        return p;
    }
    static void free_fn(void *user, void *p) {
        if (!p) return;
        Counter *c = static_cast<Counter *>(user);
        if (c->live.erase(p)) std::free(p);
    }
};

}  // namespace smooth_test

// The whole build is failed at each allocation in turn (the smoothing's are the last ones
// before the figures): out of memory and no handle, or the same map; nothing left alive.
TEST_CASE("smooth: each allocation of a smoothed build failed in turn fails cleanly") {
    std::mt19937 g(3);
    MapPair p{blob(g), nullptr};
    p.f = warp(g, 20, 0.4);
    Counter c;
    morph_allocator al{&Counter::alloc_fn, &Counter::free_fn, &c};
    morph_map_options o = smooth_options();
    o.spacing = 16;
    o.allocator = &al;
    MapH ref;
    morph_diagnostic d{};
    REQUIRE_MESSAGE(build(p, o, ref, &d) == MORPH_OK, d.message);
    morph_map_info ri = info_of(ref.m);
    REQUIRE(ri.smooth_iterations > 0);
    long total = c.calls;
    Dense rd = copy_dense(ref.m, MORPH_SRC);
    int oom = 0;
    for (long n = 1; n <= total; ++n) {
        size_t before = c.live.size();
        c.calls = 0;
        c.fail_at = n;
        INFO("failing allocation " << n << " of " << total);
        {
            MapH m;
            morph_status st = build(p, o, m, &d);
            c.fail_at = 0;
            if (st < 0) {
                ++oom;
                CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
                CHECK(m.m == nullptr);
            } else {
                REQUIRE(m.m != nullptr);
                Dense x = copy_dense(m.m, MORPH_SRC);
                CHECK(x.mapped.size() == rd.mapped.size());
                CHECK(std::memcmp(x.mapped.data(), rd.mapped.data(), std::min(x.mapped.size(), rd.mapped.size()) * sizeof(double)) == 0);
            }
        }
        CHECK(c.live.size() == before);
    }
    c.fail_at = 0;
    CHECK(oom > 0);
    MESSAGE("a smoothed build of " << ri.num_dense_vertices[0] << " vertices makes " << total << " allocations");
}
