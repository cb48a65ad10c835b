// Tests of the in-between paths (issue 27): the rigid path folds nowhere on the generated
// corpus at any of 64 steps (exact orientation tests here), a turning bar keeps its rendered
// area with it and collapses with the linear path, both ends are exact, frames are the same
// for any thread count, the motion has no jumps, allocation failures are clean, and bad
// arguments are refused.
#include "doctest.h"

#include "morph.h"
#include "path_pairs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>
#include <string>
#include <unordered_map>
#include <vector>

namespace {

using namespace path_pairs;

std::vector<double> positions(const morph_map *m, double t, morph_path path, morph_path_info *info = nullptr) {
    morph_map_info mi;
    morph_map_get_info(m, &mi);
    std::vector<double> xy(2 * (size_t)mi.num_dense_vertices[MORPH_SRC]);
    morph_status st = morph_map_positions_at(m, t, path, xy.data(), mi.num_dense_vertices[MORPH_SRC], info);
    REQUIRE(st == MORPH_OK);
    return xy;
}

// An opaque RGBA image of a gradient (so that the pixels of a frame depend on the map).
std::vector<unsigned char> gradient(int W, int H) {
    std::vector<unsigned char> im((size_t)W * H * 4);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            unsigned char *p = &im[((size_t)y * W + x) * 4];
            p[0] = (unsigned char)(x * 255 / W);
            p[1] = (unsigned char)(y * 255 / H);
            p[2] = (unsigned char)((x + y) & 255);
            p[3] = 255;
        }
    return im;
}

// The area of a frame's alpha, in px^2.
double alpha_area(const std::vector<unsigned char> &rgba) {
    double a = 0;
    for (size_t i = 3; i < rgba.size(); i += 4) a += rgba[i] / 255.0;
    return a;
}

std::vector<unsigned char> render(const morph_map *m, double t, morph_path path, int W, int H, int threads = 1,
                                  morph_path_info *info = nullptr) {
    std::vector<unsigned char> src = gradient(W, H), out((size_t)W * H * 4, 0);
    morph_image is{src.data(), W, H, 0, 4}, io{out.data(), W, H, 0, 4};
    morph_render_options o{};
    o.t = t;
    o.w = t;
    o.path = path;
    o.threads = threads;
    o.path_info = info;
    REQUIRE(morph_render_frame(m, &is, &is, &io, &o) == MORPH_OK);
    return out;
}

// The corpus pairs the rigid path is held to: the map builds, and without the last repair layer
// (an L3-untangled map has near-flat dense triangles, conformal distortion up to 1e8 on this
// corpus, which no interpolation keeps unfolded by a bounded local correction).
bool corpus_map(uint64_t seed, MapH &m) {
    Pair p = generate(seed);
    if (build(p, &m.m) < 0) return false;
    morph_map_info mi;
    morph_map_get_info(m.m, &mi);
    return mi.repaired_by_layer[3] == 0;
}

}  // namespace

TEST_CASE("path: the rigid path inverts no triangle at any of 64 steps on the corpus") {
    int pairs = 0, linear_folding = 0, corrected_frames = 0, linear_worst = 0;
    for (uint64_t seed = 0; seed < 40; ++seed) {
        MapH m;
        if (!corpus_map(seed, m)) continue;
        ++pairs;
        std::vector<int> tri = dense_triangles(m.m);
        int lin = 0;
        for (int k = 0; k <= 64; ++k) {
            double t = k / 64.0;
            morph_path_info info;
            std::vector<double> xy = positions(m.m, t, MORPH_PATH_RIGID, &info);
            int inv = inverted(tri, xy);
            CHECK_MESSAGE(inv == 0, "seed " << seed << " t " << t << ": " << inv << " inverted");
            CHECK(info.inverted == inv);
            CHECK(morph_map_inverted_on_path(m.m, t, MORPH_PATH_RIGID) == inv);
            corrected_frames += info.inverted_before > 0;
            lin = std::max(lin, inverted(tri, positions(m.m, t, MORPH_PATH_LINEAR)));
        }
        linear_folding += lin > 0;
        linear_worst = std::max(linear_worst, lin);
    }
    std::printf("path: %d valid pairs, the linear path folds on %d (worst %d triangles), the rigid path on none "
                "(%d frames corrected)\n",
                pairs, linear_folding, linear_worst, corrected_frames);
    CHECK(pairs >= 25);
    // the corpus is one where the linear path does fold
    CHECK(linear_folding >= 3);
}

TEST_CASE("path: a bar turning 90, 150 and 180 degrees keeps its rendered area with the rigid path") {
    const int W = 512, H = 512;
    for (double deg : {90.0, 150.0, 180.0}) {
        MapH m;
        REQUIRE(build(turning_bar(deg), &m.m) == MORPH_OK);
        double a0 = alpha_area(render(m.m, 0, MORPH_PATH_RIGID, W, H));
        REQUIRE(a0 > 5000);
        double worst = 0, linear_min = 1e300;
        for (int k = 0; k <= 10; ++k) {
            double t = k / 10.0;
            double ar = alpha_area(render(m.m, t, MORPH_PATH_RIGID, W, H));
            double al = alpha_area(render(m.m, t, MORPH_PATH_LINEAR, W, H));
            worst = std::max(worst, std::fabs(ar / a0 - 1));
            linear_min = std::min(linear_min, al / a0);
        }
        std::printf("path: bar turning %g degrees: rigid area within %.3f%%, linear down to %.1f%% of it\n", deg,
                    100 * worst, 100 * linear_min);
        CHECK_MESSAGE(worst <= 0.02, deg << " degrees: the rigid area strays by " << 100 * worst << "%");
        // the linear path collapses through the middle: (I + R) / 2 has determinant cos^2(turn / 2)
        double expect = std::cos(deg * kPi / 360) * std::cos(deg * kPi / 360);
        CHECK(linear_min < expect + 0.05);
        CHECK(linear_min < 0.6);
    }
}

TEST_CASE("path: both ends are exact, features on their counterparts") {
    for (uint64_t seed : {1ull, 2ull, 16ull}) {
        MapH m;
        REQUIRE(corpus_map(seed, m));
        morph_map_info mi;
        morph_map_get_info(m.m, &mi);
        int nv = mi.num_dense_vertices[MORPH_SRC], ns = mi.num_samples;
        std::vector<double> xs(2 * (size_t)nv), xd(2 * (size_t)nv), ss(2 * (size_t)ns), sd(2 * (size_t)ns);
        REQUIRE(morph_map_copy_dense(m.m, MORPH_SRC, xs.data(), nullptr, xd.data(), nullptr) == MORPH_OK);
        REQUIRE(morph_map_copy_coarse(m.m, ss.data(), sd.data(), nullptr, nullptr) == MORPH_OK);
        std::vector<double> p0 = positions(m.m, 0, MORPH_PATH_RIGID), p1 = positions(m.m, 1, MORPH_PATH_RIGID);
        CHECK(p0 == xs);
        CHECK(p1 == xd);
        // every feature sample: the dense vertex at its source position is at its counterpart at t = 1
        std::unordered_map<std::string, int> at;
        for (int v = 0; v < nv; ++v) at[std::to_string(xs[2 * v]) + "," + std::to_string(xs[2 * v + 1])] = v;
        int found = 0;
        double err = 0;
        for (int s = 0; s < ns; ++s) {
            auto it = at.find(std::to_string(ss[2 * s]) + "," + std::to_string(ss[2 * s + 1]));
            if (it == at.end()) continue;
            ++found;
            int v = it->second;
            err = std::max(err, std::hypot(p1[2 * v] - sd[2 * s], p1[2 * v + 1] - sd[2 * s + 1]));
            err = std::max(err, std::hypot(p0[2 * v] - ss[2 * s], p0[2 * v + 1] - ss[2 * s + 1]));
        }
        CHECK(found >= ns * 9 / 10);
        CHECK(err < 1e-4);
        // just inside the ends the path is continuous with them
        std::vector<double> q0 = positions(m.m, 1e-9, MORPH_PATH_RIGID), q1 = positions(m.m, 1 - 1e-9, MORPH_PATH_RIGID);
        double d0 = 0, d1 = 0;
        for (size_t i = 0; i < xs.size(); ++i) {
            d0 = std::max(d0, std::fabs(q0[i] - xs[i]));
            d1 = std::max(d1, std::fabs(q1[i] - xd[i]));
        }
        CHECK(d0 < 1e-4);
        CHECK(d1 < 1e-4);
    }
}

TEST_CASE("path: rigid frames are bit-identical whatever the thread count") {
    MapH m;
    REQUIRE(corpus_map(2, m));
    const int W = 400, H = 400;
    for (double t : {0.37, 0.81}) {
        std::vector<unsigned char> one = render(m.m, t, MORPH_PATH_RIGID, W, H, 1);
        CHECK(render(m.m, t, MORPH_PATH_RIGID, W, H, 2) == one);
        CHECK(render(m.m, t, MORPH_PATH_RIGID, W, H, 4) == one);
        CHECK(render(m.m, t, MORPH_PATH_RIGID, W, H, 1) == one);
        CHECK(render(m.m, t, MORPH_PATH_LINEAR, W, H, 1) != one);
    }
}

TEST_CASE("path: the rigid set-up built by several threads at once is the same") {
    MapH a, b;
    REQUIRE(corpus_map(16, a));
    REQUIRE(corpus_map(16, b));
    std::vector<double> ref = positions(a.m, 0.6, MORPH_PATH_RIGID);
    std::vector<std::vector<double>> got(4);
    std::vector<std::thread> th;
    for (int i = 0; i < 4; ++i)
        th.emplace_back([&, i] {
            morph_map_info mi;
            morph_map_get_info(b.m, &mi);
            got[i].resize(2 * (size_t)mi.num_dense_vertices[MORPH_SRC]);
            morph_map_positions_at(b.m, 0.6, MORPH_PATH_RIGID, got[i].data(), mi.num_dense_vertices[MORPH_SRC], nullptr);
        });
    for (auto &x : th) x.join();
    for (int i = 0; i < 4; ++i) CHECK(got[i] == ref);
}

TEST_CASE("path: the rigid motion is smooth, the largest step at most twice the median") {
    std::vector<MapH> maps(4);
    REQUIRE(build(turning_bar(150), &maps[0].m) == MORPH_OK);
    REQUIRE(corpus_map(2, maps[1]));
    REQUIRE(corpus_map(16, maps[2]));
    REQUIRE(corpus_map(39, maps[3]));
    for (size_t i = 0; i < maps.size(); ++i) {
        std::vector<double> steps, prev = positions(maps[i].m, 0, MORPH_PATH_RIGID);
        for (int k = 1; k < 60; ++k) {
            std::vector<double> cur = positions(maps[i].m, k / 59.0, MORPH_PATH_RIGID);
            double s = 0;
            for (size_t v = 0; v + 1 < cur.size(); v += 2) s = std::max(s, std::hypot(cur[v] - prev[v], cur[v + 1] - prev[v + 1]));
            steps.push_back(s);
            prev.swap(cur);
        }
        std::vector<double> sorted = steps;
        std::sort(sorted.begin(), sorted.end());
        double median = sorted[sorted.size() / 2], most = sorted.back();
        std::printf("path: map %zu: largest step %.3f px, median %.3f px\n", i, most, median);
        CHECK(median > 0);
        CHECK_MESSAGE(most <= 2 * median, "map " << i << ": largest step " << most << ", median " << median);
    }
}

TEST_CASE("path: the mesh export on a path gives the path's positions") {
    MapH m;
    REQUIRE(corpus_map(2, m));
    int nv = 0, nt = 0;
    REQUIRE(morph_mesh_export_size(m.m, &nv, &nt) == MORPH_OK);
    std::vector<float> p(2 * (size_t)nv), u(2 * (size_t)nv), w(2 * (size_t)nv), pl(p.size()), ul(p.size()), wl(p.size());
    std::vector<uint32_t> ix(3 * (size_t)nt), ixl(ix.size());
    morph_path_info info;
    REQUIRE(morph_mesh_export_path(m.m, 0.5, MORPH_PATH_RIGID, 400, 400, 400, 400, p.data(), u.data(), w.data(), nv,
                                   ix.data(), nt, &info) == MORPH_OK);
    std::vector<double> xy = positions(m.m, 0.5, MORPH_PATH_RIGID);
    bool same = true;
    for (size_t i = 0; i < xy.size(); ++i) same = same && p[i] == (float)xy[i];
    CHECK(same);
    CHECK(info.inverted == 0);
    REQUIRE(morph_mesh_export(m.m, 0.5, 400, 400, 400, 400, pl.data(), ul.data(), wl.data(), nv, ixl.data(), nt) == MORPH_OK);
    CHECK(u == ul);
    CHECK(w == wl);
    CHECK(ix == ixl);
    CHECK(p != pl);
    REQUIRE(morph_mesh_export_path(m.m, 0.5, MORPH_PATH_LINEAR, 400, 400, 400, 400, p.data(), u.data(), w.data(), nv,
                                   ix.data(), nt, nullptr) == MORPH_OK);
    CHECK(p == pl);
}

TEST_CASE("path: bad arguments are refused") {
    MapH m;
    REQUIRE(build(turning_bar(90), &m.m) == MORPH_OK);
    morph_map_info mi;
    morph_map_get_info(m.m, &mi);
    int nv = mi.num_dense_vertices[MORPH_SRC];
    std::vector<double> xy(2 * (size_t)nv);
    morph_path_info info;
    CHECK(morph_map_positions_at(nullptr, 0.5, MORPH_PATH_RIGID, xy.data(), nv, &info) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_positions_at(m.m, 0.5, (morph_path)2, xy.data(), nv, &info) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_positions_at(m.m, 0.5, (morph_path)-1, xy.data(), nv, &info) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_positions_at(m.m, 0.5, MORPH_PATH_RIGID, xy.data(), nv - 1, &info) == MORPH_ERR_BUFFER_TOO_SMALL);
    CHECK(morph_map_positions_at(m.m, 0.5, MORPH_PATH_RIGID, nullptr, 0, &info) == MORPH_OK);
    CHECK(morph_map_inverted_on_path(nullptr, 0.5, MORPH_PATH_RIGID) == -1);
    CHECK(morph_map_inverted_on_path(m.m, 0.5, (morph_path)7) == -1);
    // t is clamped; NaN is 0
    CHECK(positions(m.m, -3, MORPH_PATH_RIGID) == positions(m.m, 0, MORPH_PATH_RIGID));
    CHECK(positions(m.m, 9, MORPH_PATH_RIGID) == positions(m.m, 1, MORPH_PATH_RIGID));
    CHECK(positions(m.m, std::nan(""), MORPH_PATH_RIGID) == positions(m.m, 0, MORPH_PATH_RIGID));
    std::vector<unsigned char> px(64 * 64 * 4, 0);
    morph_image im{px.data(), 64, 64, 0, 4};
    morph_render_options o{};
    o.path = (morph_path)3;
    CHECK(morph_render_frame(m.m, &im, &im, &im, &o) == MORPH_ERR_INVALID_ARGUMENT);
    std::vector<float> p(2 * (size_t)nv);
    CHECK(morph_mesh_export_path(m.m, 0.5, (morph_path)5, 1, 1, 1, 1, p.data(), nullptr, nullptr, nv, nullptr, 0, nullptr) ==
          MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_mesh_export_path(m.m, 0.5, MORPH_PATH_RIGID, 1, 1, 1, 1, p.data(), nullptr, nullptr, nv - 1, nullptr, 0,
                                 nullptr) == MORPH_ERR_BUFFER_TOO_SMALL);
}

namespace {

// A counting allocator that fails its n-th call (thread-safe: renders allocate from workers).
struct FailAlloc {
    std::mutex mu;
    std::unordered_map<void *, size_t> live;
    long calls = 0, fail_at = 0;
    static void *alloc(void *u, size_t n) {
        FailAlloc *f = static_cast<FailAlloc *>(u);
        std::lock_guard<std::mutex> g(f->mu);
        if (++f->calls == f->fail_at) return nullptr;
        void *p = std::malloc(n ? n : 1);
        if (p) f->live[p] = n;
        return p;
    }
    static void release(void *u, void *p) {
        if (!p) return;
        FailAlloc *f = static_cast<FailAlloc *>(u);
        std::lock_guard<std::mutex> g(f->mu);
        if (f->live.erase(p)) std::free(p);
    }
    morph_allocator hook() { return {&FailAlloc::alloc, &FailAlloc::release, this}; }
    void arm(long n) {
        std::lock_guard<std::mutex> g(mu);
        calls = 0;
        fail_at = n;
    }
    size_t count() {
        std::lock_guard<std::mutex> g(mu);
        return live.size();
    }
    ~FailAlloc() {
        for (auto &kv : live) std::free(kv.first);
    }
};

}  // namespace

TEST_CASE("path: the rigid path fails cleanly at every allocation") {
    FailAlloc fa;
    morph_allocator a = fa.hook();
    // the reference, on a map without the hook
    MapH ref;
    REQUIRE(build(turning_bar(120), &ref.m, 12) == MORPH_OK);
    std::vector<double> want = positions(ref.m, 0.4, MORPH_PATH_RIGID);
    std::vector<unsigned char> want_px = render(ref.m, 0.4, MORPH_PATH_RIGID, 160, 160);
    // the first rigid query builds the set-up: each of its allocations fails in turn, on a
    // fresh map made with the hook; the call reports it, a later call on the map succeeds with
    // the same positions, and destroying the map leaves nothing behind
    fa.arm(0);
    const size_t base = fa.count();
    std::vector<double> xy(want.size());
    long total = 0;
    {
        MapH probe;
        REQUIRE(build(turning_bar(120), &probe.m, 12, &a) == MORPH_OK);
        fa.arm(0);
        REQUIRE(morph_map_positions_at(probe.m, 0.4, MORPH_PATH_RIGID, xy.data(), (int)xy.size() / 2, nullptr) == MORPH_OK);
        total = fa.calls;
    }
    REQUIRE(total > 5);
    for (long n = 1; n <= total; ++n) {
        fa.arm(0);
        MapH f;
        REQUIRE(build(turning_bar(120), &f.m, 12, &a) == MORPH_OK);
        fa.arm(n);
        morph_status st = morph_map_positions_at(f.m, 0.4, MORPH_PATH_RIGID, xy.data(), (int)xy.size() / 2, nullptr);
        fa.arm(0);
        morph_status again = morph_map_positions_at(f.m, 0.4, MORPH_PATH_RIGID, xy.data(), (int)xy.size() / 2, nullptr);
        bool same = xy == want;
        morph_map_destroy(f.m);
        f.m = nullptr;
        bool clean = fa.count() == base;
        if (st != MORPH_ERR_OUT_OF_MEMORY || again != MORPH_OK || !same || !clean) {
            FAIL_CHECK("failing allocation " << n << " of " << total << ": status " << (int)st << ", then " << (int)again
                                             << (same ? "" : ", other positions") << (clean ? "" : ", a leak"));
            break;
        }
    }
    std::printf("path: the first rigid query makes %ld allocations\n", total);
    MapH m;
    REQUIRE(build(turning_bar(120), &m.m, 12, &a) == MORPH_OK);
    REQUIRE(morph_map_positions_at(m.m, 0.4, MORPH_PATH_RIGID, xy.data(), (int)xy.size() / 2, nullptr) == MORPH_OK);
    CHECK(xy == want);
    size_t before;
    // with the set-up built: a frame's own allocations, each failed in turn, then the render
    before = fa.count();
    fa.arm(0);
    REQUIRE(morph_map_positions_at(m.m, 0.4, MORPH_PATH_RIGID, xy.data(), (int)xy.size() / 2, nullptr) == MORPH_OK);
    total = fa.calls;
    for (long n = 1; n <= total; ++n) {
        fa.arm(n);
        morph_status st = morph_map_positions_at(m.m, 0.4, MORPH_PATH_RIGID, xy.data(), (int)xy.size() / 2, nullptr);
        fa.arm(0);
        CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
        CHECK(fa.count() == before);
    }
    std::vector<unsigned char> src = gradient(160, 160), out(160 * 160 * 4);
    morph_image is{src.data(), 160, 160, 0, 4}, io{out.data(), 160, 160, 0, 4};
    morph_render_options o{};
    o.t = 0.4;
    o.w = 0.4;
    o.path = MORPH_PATH_RIGID;
    fa.arm(0);
    REQUIRE(morph_render_frame(m.m, &is, &is, &io, &o) == MORPH_OK);
    CHECK(out == want_px);
    total = fa.calls;
    for (long n = 1; n <= total; ++n) {
        fa.arm(n);
        std::fill(out.begin(), out.end(), 0);
        morph_status st = morph_render_frame(m.m, &is, &is, &io, &o);
        fa.arm(0);
        CHECK((st == MORPH_ERR_OUT_OF_MEMORY || (st == MORPH_OK && out == want_px)));
        CHECK(fa.count() == before);
    }
    fa.arm(0);
}

TEST_CASE("path: where the fit folds, the correction reports what it did and never adds folds") {
    // an L3-untangled map of the corpus (near-flat dense triangles): the rigid fit folds there,
    // and the correction is held to its report
    MapH m;
    REQUIRE(build(generate(0), &m.m) == MORPH_OK);
    morph_map_info mi;
    morph_map_get_info(m.m, &mi);
    REQUIRE(mi.repaired_by_layer[3] > 0);
    std::vector<int> tri = dense_triangles(m.m);
    int corrected = 0;
    for (double t : {0.25, 0.5}) {
        morph_path_info info;
        std::vector<double> xy = positions(m.m, t, MORPH_PATH_RIGID, &info);
        CHECK(info.inverted == inverted(tri, xy));
        CHECK(info.inverted <= info.inverted_before);
        CHECK(morph_map_inverted_on_path(m.m, t, MORPH_PATH_RIGID) == info.inverted);
        if (info.inverted_before > 0) {
            ++corrected;
            CHECK(info.corrected_vertices > 0);
        }
        // the frame draws what the positions say, the same on any thread count
        CHECK(render(m.m, t, MORPH_PATH_RIGID, 512, 512, 1) == render(m.m, t, MORPH_PATH_RIGID, 512, 512, 2));
    }
    CHECK(corrected > 0);
}

TEST_CASE("path: a deformation renders on the rigid path") {
    MapH m;
    REQUIRE(build(turning_bar(150), &m.m) == MORPH_OK);
    const int W = 512, H = 512;
    std::vector<unsigned char> img = gradient(W, H), a((size_t)W * H * 4), b(a.size());
    morph_image ii{img.data(), W, H, 0, 4}, ia{a.data(), W, H, 0, 4}, ib{b.data(), W, H, 0, 4};
    morph_render_options o{};
    o.t = 0.5;
    o.path = MORPH_PATH_RIGID;
    REQUIRE(morph_render_deform(m.m, &ii, &ia, MORPH_FILL_TRANSPARENT, &o, nullptr) == MORPH_OK);
    o.path = MORPH_PATH_LINEAR;
    REQUIRE(morph_render_deform(m.m, &ii, &ib, MORPH_FILL_TRANSPARENT, &o, nullptr) == MORPH_OK);
    CHECK(a != b);
    // an image opaque only on the bar: the edited frame's alpha is the bar at t (the vacated
    // area and the rest are transparent), its area kept on the rigid path, not on the linear one
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) img[((size_t)y * W + x) * 4 + 3] = x >= 256 && x < 456 && y >= 241 && y < 271 ? 255 : 0;
    o.path = MORPH_PATH_RIGID;
    REQUIRE(morph_render_deform(m.m, &ii, &ia, MORPH_FILL_TRANSPARENT, &o, nullptr) == MORPH_OK);
    o.path = MORPH_PATH_LINEAR;
    REQUIRE(morph_render_deform(m.m, &ii, &ib, MORPH_FILL_TRANSPARENT, &o, nullptr) == MORPH_OK);
    CHECK(std::fabs(alpha_area(a) / 6000 - 1) < 0.05);
    CHECK(alpha_area(b) / 6000 < 0.2);
}
