// Determinism and threads. The same input gives bit-identical triangulations, maps, frames,
// deformations and exports: across runs (with the input at another address and the heap in
// another state), across threads=1/2/4, across any split of a frame into row ranges, and while 8
// threads render different frames from one map at once (suite "threads", which `make test-tsan`
// runs under ThreadSanitizer). A reference hash of each output is printed so builds by different
// compilers can be compared (tests/compare_compilers.sh).
#include "doctest.h"

#include "morph.h"
#include "test_geometry.h"

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace determinism {

uint64_t fnv(const void *data, size_t n, uint64_t h = 1469598103934665603ULL) {
    const unsigned char *p = static_cast<const unsigned char *>(data);
    for (size_t i = 0; i < n; ++i) {
        h ^= p[i];
        h *= 1099511628211ULL;
    }
    return h;
}
template <class T>
uint64_t fnv(const std::vector<T> &v, uint64_t h = 1469598103934665603ULL) {
    return fnv(v.data(), v.size() * sizeof(T), h);
}

// A heap in another state between two runs: live blocks of odd sizes shift where the second
// run's allocations land, so any dependence on addresses (pointer-keyed hashing or ordering)
// shows up as a difference.
struct HeapNoise {
    std::vector<std::vector<char>> blocks;
    explicit HeapNoise(unsigned seed) {
        std::mt19937 g(seed);
        for (int i = 0; i < 200; ++i) blocks.emplace_back(16 + g() % 5000, (char)i);
    }
};

struct Cdt {
    std::vector<double> xy, t;
    std::vector<int> tri, nb, seg, vop;
    std::vector<unsigned char> con;
    morph_cdt_info info{};
    morph_status status = MORPH_ERR_INTERNAL;
};

Cdt triangulate(std::vector<double> pts, std::vector<int> segs, const morph_cdt_options &opt) {
    Cdt r;
    morph_cdt_input in{};
    in.points = pts.data();
    in.num_points = (int)(pts.size() / 2);
    in.segments = segs.empty() ? nullptr : segs.data();
    in.num_segments = (int)(segs.size() / 2);
    morph_cdt *c = nullptr;
    r.status = morph_triangulate(&in, &opt, &c, nullptr);
    if (r.status < 0) return r;
    morph_cdt_get_info(c, &r.info);
    size_t nv = (size_t)r.info.num_vertices, nt = (size_t)r.info.num_triangles;
    r.xy.resize(2 * nv);
    r.t.resize(nv);
    r.seg.resize(nv);
    r.vop.resize((size_t)in.num_points);
    r.tri.resize(3 * nt);
    r.nb.resize(3 * nt);
    r.con.resize(3 * nt);
    morph_cdt_copy(c, r.xy.data(), r.tri.data(), r.nb.data(), r.con.data());
    morph_cdt_copy_origins(c, r.seg.data(), r.t.data(), r.vop.data());
    morph_cdt_destroy(c);
    return r;
}

uint64_t hash(const Cdt &c) {
    uint64_t h = fnv(c.xy);
    h = fnv(c.tri, h);
    h = fnv(c.nb, h);
    h = fnv(c.con, h);
    h = fnv(c.seg, h);
    h = fnv(c.t, h);
    return fnv(c.vop, h);
}

// N uniform points in [0,1]^2 and a wavy closed polygon around them (as the bench uses).
void cdt_input(int n, std::vector<double> &pts, std::vector<int> &segs) {
    std::mt19937_64 g(12345);
    pts.clear();
    segs.clear();
    for (int i = 0; i < 2 * n; ++i) pts.push_back((double)(g() >> 11) * (1.0 / 9007199254740992.0));
    int m = (int)std::lround(std::sqrt((double)n)) * 4;
    for (int i = 0; i < m; ++i) {
        double t = 2 * M_PI * i / m, r = 0.35 * (1 + 0.1 * std::sin(7 * t));
        pts.push_back(0.5 + r * std::cos(t));
        pts.push_back(0.5 + r * std::sin(t));
        segs.push_back(n + i);
        segs.push_back(n + (i + 1) % m);
    }
}

// A blob with two strokes, a point and a loop, deformed on the target side.
void blob(morph_shape *s, bool target, double cx, double cy, double R) { test_geometry::add_feature_blob(s, target, cx, cy, R); }

struct Shapes {
    morph_shape *src = nullptr, *dst = nullptr;
    Shapes(double cx, double cy, double R) {
        morph_shape_create(nullptr, &src);
        morph_shape_create(nullptr, &dst);
        blob(src, false, cx, cy, R);
        blob(dst, true, cx, cy, R);
    }
    ~Shapes() {
        morph_shape_destroy(src);
        morph_shape_destroy(dst);
    }
};

morph_map *build(const Shapes &s, double spacing, morph_map_mode mode = MORPH_MAP_DIRECT,
                 const morph_allocator *a = nullptr) {
    morph_map_options o{};
    o.spacing = spacing;
    o.mode = mode;
    o.allocator = a;
    morph_map *m = nullptr;
    morph_diagnostic d{};
    morph_status st = morph_map_build(s.src, s.dst, &o, &m, &d);
    REQUIRE_MESSAGE(st == MORPH_OK, "map build: " << st << " " << d.message);
    return m;
}

struct MapDump {
    std::vector<double> cs, cd, xy[2], mapped[2];
    std::vector<int> ct, cp, tri[2], patch[2];
    morph_map_info info{};
};

// No doctest assertions inside: worker threads call it too.
bool dump_raw(const morph_map *m, MapDump &r) {
    if (morph_map_get_info(m, &r.info) != MORPH_OK) return false;
    r.cs.resize(2 * (size_t)r.info.num_samples);
    r.cd.resize(r.cs.size());
    r.ct.resize(3 * (size_t)r.info.num_coarse_triangles);
    r.cp.resize((size_t)r.info.num_coarse_triangles);
    if (morph_map_copy_coarse(m, r.cs.data(), r.cd.data(), r.ct.data(), r.cp.data()) != MORPH_OK) return false;
    for (int s = 0; s < 2; ++s) {
        r.xy[s].resize(2 * (size_t)r.info.num_dense_vertices[s]);
        r.mapped[s].resize(r.xy[s].size());
        r.tri[s].resize(3 * (size_t)r.info.num_dense_triangles[s]);
        r.patch[s].resize((size_t)r.info.num_dense_triangles[s]);
        if (morph_map_copy_dense(m, (morph_side)s, r.xy[s].data(), r.tri[s].data(), r.mapped[s].data(), r.patch[s].data()) !=
            MORPH_OK)
            return false;
    }
    return true;
}

MapDump dump(const morph_map *m) {
    MapDump r;
    REQUIRE(dump_raw(m, r));
    return r;
}

uint64_t hash(const MapDump &d) {
    uint64_t h = fnv(d.cs);
    h = fnv(d.cd, h);
    h = fnv(d.ct, h);
    h = fnv(d.cp, h);
    for (int s = 0; s < 2; ++s) {
        h = fnv(d.xy[s], h);
        h = fnv(d.mapped[s], h);
        h = fnv(d.tri[s], h);
        h = fnv(d.patch[s], h);
    }
    return h;
}

// Everything in the info but the timings, which legitimately vary.
void check_same_info(const morph_map_info &a, const morph_map_info &b) {
    CHECK(a.num_samples == b.num_samples);
    CHECK(a.num_coarse_triangles == b.num_coarse_triangles);
    CHECK(a.num_patches == b.num_patches);
    CHECK(a.num_polygon_patches == b.num_polygon_patches);
    CHECK(a.num_mean_value_patches == b.num_mean_value_patches);
    CHECK(a.inverted_coarse == b.inverted_coarse);
    for (int k = 0; k < 5; ++k) CHECK(a.repaired_by_layer[k] == b.repaired_by_layer[k]);
    for (int s = 0; s < 2; ++s) {
        CHECK(a.num_dense_vertices[s] == b.num_dense_vertices[s]);
        CHECK(a.num_dense_triangles[s] == b.num_dense_triangles[s]);
    }
    CHECK(a.inverted_dense == b.inverted_dense);
    CHECK(std::memcmp(&a.max_feature_error, &b.max_feature_error, sizeof(double)) == 0);
    CHECK(std::memcmp(&a.conformal_mean, &b.conformal_mean, sizeof(double)) == 0);
    CHECK(std::memcmp(&a.conformal_max, &b.conformal_max, sizeof(double)) == 0);
    CHECK(std::memcmp(&a.area_distortion_max, &b.area_distortion_max, sizeof(double)) == 0);
    CHECK(a.cg_iterations == b.cg_iterations);
    CHECK(std::memcmp(&a.cg_max_residual, &b.cg_max_residual, sizeof(double)) == 0);
    CHECK(a.bytes == b.bytes);
}

// Textured images: a smooth gradient under a checker and some noise, so any resampling
// difference shows in the bytes.
std::vector<unsigned char> texture(int w, int h, int c, unsigned seed) {
    std::vector<unsigned char> v((size_t)w * h * c);
    std::mt19937 g(seed);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int k = 0; k < c; ++k) {
                int check = ((x / 7 + y / 5) & 1) * 60;
                int val = (x * (k + 1) * 3 + y * (3 - k % 3) * 2 + check + (int)(g() % 23)) & 255;
                if (k == 3) val = 128 + (int)((x + y) % 128);  // translucent alpha varies
                v[((size_t)y * w + x) * c + k] = (unsigned char)val;
            }
    return v;
}

struct Scene {
    int W, H;
    std::vector<unsigned char> a, b;
    morph_image ia{}, ib{};
    Scene(int w, int h) : W(w), H(h), a(texture(w, h, 4, 1)), b(texture(w, h, 4, 2)) {
        ia = morph_image{a.data(), W, H, 0, 4};
        ib = morph_image{b.data(), W, H, 0, 4};
    }
    std::vector<unsigned char> frame(const morph_map *m, morph_render_options o, int rb = 0, int re = 0,
                                     std::vector<unsigned char> *into = nullptr) {
        std::vector<unsigned char> local((size_t)W * H * 4, 0);
        std::vector<unsigned char> &out = into ? *into : local;
        morph_image io{out.data(), W, H, 0, 4};
        o.row_begin = rb;
        o.row_end = re;
        morph_status st = morph_render_frame(m, &ia, &ib, &io, &o);
        CHECK(st == MORPH_OK);
        return out;
    }
};

morph_render_options ropt(double t, double w, int threads = 0, morph_quality q = MORPH_QUALITY_FAST,
                          morph_background bg = MORPH_BG_TRANSPARENT) {
    morph_render_options o{};
    o.t = t;
    o.w = w;
    o.threads = threads;
    o.quality = q;
    o.background = bg;
    o.color[0] = 20;
    o.color[1] = 40;
    o.color[2] = 60;
    o.color[3] = 255;
    return o;
}

}  // namespace determinism

using namespace determinism;

TEST_CASE("determinism: triangulations are bit-identical across runs") {
    std::vector<double> pts;
    std::vector<int> segs;
    cdt_input(3000, pts, segs);
    for (int refine = 0; refine < 2; ++refine) {
        morph_cdt_options o{};
        o.refine = refine;
        o.max_area = refine ? 2e-4 : 0;
        o.min_angle_deg = refine ? 28 : 0;
        o.region = refine ? MORPH_REGION_ENCLOSED : MORPH_REGION_HULL;
        Cdt a = triangulate(pts, segs, o);
        REQUIRE(a.status >= 0);
        HeapNoise noise(7);
        Cdt b = triangulate(std::vector<double>(pts), std::vector<int>(segs), o);
        REQUIRE(b.status == a.status);
        CHECK(a.info.num_vertices == b.info.num_vertices);
        CHECK(a.info.num_triangles == b.info.num_triangles);
        CHECK(a.xy == b.xy);
        CHECK(a.tri == b.tri);
        CHECK(a.nb == b.nb);
        CHECK(a.con == b.con);
        CHECK(a.seg == b.seg);
        CHECK(std::memcmp(a.t.data(), b.t.data(), a.t.size() * sizeof(double)) == 0);
        CHECK(a.vop == b.vop);
    }
}

TEST_CASE("determinism: maps are bit-identical across runs, allocators and heap states") {
    Shapes s(160, 140, 110);
    for (morph_map_mode mode : {MORPH_MAP_DIRECT, MORPH_MAP_DISK}) {
        morph_map *m1 = build(s, 7, mode);
        MapDump d1 = dump(m1);
        morph_map_destroy(m1);
        HeapNoise noise(11);
        // The same input through a hook that hands out blocks at other addresses.
        struct Shift {
            static void *alloc(void *, size_t n) {
                char *p = static_cast<char *>(std::malloc(n + 48));
                return p ? p + 48 : nullptr;
            }
            static void free(void *, void *p) {
                if (p) std::free(static_cast<char *>(p) - 48);
            }
        };
        morph_allocator a{&Shift::alloc, &Shift::free, nullptr};
        morph_map *m2 = build(s, 7, mode, &a);
        MapDump d2 = dump(m2);
        morph_map_destroy(m2);
        INFO("mode ", (int)mode);
        check_same_info(d1.info, d2.info);
        CHECK(d1.cs == d2.cs);
        CHECK(d1.cd == d2.cd);
        CHECK(d1.ct == d2.ct);
        CHECK(d1.cp == d2.cp);
        for (int k = 0; k < 2; ++k) {
            CHECK(d1.xy[k] == d2.xy[k]);
            CHECK(d1.mapped[k] == d2.mapped[k]);
            CHECK(d1.tri[k] == d2.tri[k]);
            CHECK(d1.patch[k] == d2.patch[k]);
        }
    }
}

TEST_CASE("determinism: frames are identical across runs, threads=1/2/4 and row splits" * doctest::test_suite("threads")) {
    Shapes s(110, 90, 75);
    morph_map *m = build(s, 7);
    Scene sc(220, 180);
    std::mt19937 g(5);
    struct Case {
        double t, w;
        morph_quality q;
        morph_background bg;
    };
    const Case cases[] = {{0, 0, MORPH_QUALITY_FAST, MORPH_BG_TRANSPARENT},
                          {0.5, 0.5, MORPH_QUALITY_FAST, MORPH_BG_TRANSPARENT},
                          {0.37, 0.81, MORPH_QUALITY_HIGH, MORPH_BG_COLOR},
                          {1, 1, MORPH_QUALITY_FAST, MORPH_BG_DISSOLVE},
                          {0.73, 0.2, MORPH_QUALITY_HIGH, MORPH_BG_TRANSPARENT}};
    for (const Case &c : cases) {
        INFO("t=", c.t, " w=", c.w, " quality ", (int)c.q, " background ", (int)c.bg);
        std::vector<unsigned char> ref = sc.frame(m, ropt(c.t, c.w, 1, c.q, c.bg));
        std::vector<unsigned char> again = sc.frame(m, ropt(c.t, c.w, 0, c.q, c.bg));
        CHECK(again == ref);
        for (int th : {2, 4}) CHECK_MESSAGE(sc.frame(m, ropt(c.t, c.w, th, c.q, c.bg)) == ref, "threads=" << th << " differs");
        // Row splits into one buffer: 1-row strips at the top, odd boundaries, random cuts.
        for (int trial = 0; trial < 4; ++trial) {
            std::vector<int> cuts = {0};
            if (trial == 0)
                for (int r = 1; r <= 9; ++r) cuts.push_back(r);
            while (cuts.back() < sc.H) cuts.push_back(std::min(sc.H, cuts.back() + 1 + (int)(g() % (trial == 3 ? 7 : 61))));
            std::vector<unsigned char> out((size_t)sc.W * sc.H * 4, 0);
            for (size_t k = 0; k + 1 < cuts.size(); ++k)
                sc.frame(m, ropt(c.t, c.w, (int)(k % 3), c.q, c.bg), cuts[k], cuts[k + 1], &out);
            CHECK_MESSAGE(out == ref, "a split into " << (cuts.size() - 1) << " row ranges differs");
        }
    }
    morph_map_destroy(m);
}

TEST_CASE("determinism: deformations and exports are identical across runs and threads=1/2/4" * doctest::test_suite("threads")) {
    Shapes s(110, 90, 70);
    morph_map *m = build(s, 7);
    Scene sc(220, 180);
    for (morph_fill fill : {MORPH_FILL_INPAINT, MORPH_FILL_COLOR}) {
        std::vector<unsigned char> ref;
        for (int th : {1, 0, 2, 4}) {
            std::vector<unsigned char> out((size_t)sc.W * sc.H * 4, 0);
            morph_image io{out.data(), sc.W, sc.H, 0, 4};
            morph_render_options o = ropt(1, 0, th);
            double ms = 0;
            REQUIRE(morph_render_deform(m, &sc.ia, &io, fill, &o, &ms) == MORPH_OK);
            if (ref.empty())
                ref = out;
            else
                CHECK_MESSAGE(out == ref, "fill " << (int)fill << " threads=" << th << " differs");
        }
    }
    int nv = 0, nt = 0;
    REQUIRE(morph_mesh_export_size(m, &nv, &nt) == MORPH_OK);
    std::vector<float> p1(2 * (size_t)nv), u1(p1.size()), v1(p1.size()), p2(p1.size()), u2(p1.size()), v2(p1.size());
    std::vector<uint32_t> i1(3 * (size_t)nt), i2(i1.size());
    REQUIRE(morph_mesh_export(m, 0.4, sc.W, sc.H, sc.W, sc.H, p1.data(), u1.data(), v1.data(), nv, i1.data(), nt) == MORPH_OK);
    REQUIRE(morph_mesh_export(m, 0.4, sc.W, sc.H, sc.W, sc.H, p2.data(), u2.data(), v2.data(), nv, i2.data(), nt) == MORPH_OK);
    CHECK(std::memcmp(p1.data(), p2.data(), p1.size() * 4) == 0);
    CHECK(std::memcmp(u1.data(), u2.data(), u1.size() * 4) == 0);
    CHECK(std::memcmp(v1.data(), v2.data(), v1.size() * 4) == 0);
    CHECK(i1 == i2);
    morph_map_destroy(m);
}

// An allocator that counts what it hands out and what is still live.
struct CountingAllocator {
    size_t allocated = 0, live = 0, big = 0; // big: bytes in blocks of 64 KiB and more (what a workspace keeps)

    long foreign = 0;
    std::vector<std::pair<void *, size_t>> blocks;
    static void *alloc(void *u, size_t n) {
        CountingAllocator *c = static_cast<CountingAllocator *>(u);
        void *p = std::malloc(n);
        if (!p) return nullptr;
        c->allocated += n;
        c->live += n;
        if (n >= (64u << 10)) c->big += n;
        c->blocks.push_back({p, n});
        return p;
    }
    static void free(void *u, void *p) {
        CountingAllocator *c = static_cast<CountingAllocator *>(u);
        for (size_t i = 0; i < c->blocks.size(); ++i)
            if (c->blocks[i].first == p) {
                c->live -= c->blocks[i].second;
                c->blocks[i] = c->blocks.back();
                c->blocks.pop_back();
                std::free(p);
                return;
            }
        c->foreign++;
    }
    morph_allocator hook() { return {&alloc, &free, this}; }
};

// The same figures and the same dense meshes, bit for bit.
static void check_same_map(const MapDump &a, const MapDump &b) {
    check_same_info(a.info, b.info);
    for (int k = 0; k < 2; ++k) {
        CHECK(a.xy[k] == b.xy[k]);
        CHECK(a.mapped[k] == b.mapped[k]);
        CHECK(a.tri[k] == b.tri[k]);
        CHECK(a.patch[k] == b.patch[k]);
    }
}

TEST_CASE("determinism: a workspace gives the same maps and reuses its blocks") {
    Shapes s(320, 320, 300); // some 19k dense vertices a side: arrays of several hundred KiB
    morph_map *plain = build(s, 6);
    MapDump d0 = dump(plain);
    morph_map_destroy(plain);
    REQUIRE(d0.info.num_dense_vertices[0] > 15000);

    CountingAllocator counter;
    morph_allocator a = counter.hook();
    morph_workspace *ws = nullptr;
    REQUIRE(morph_workspace_create(&a, &ws) == MORPH_OK);
    morph_map_options o{};
    o.spacing = 6;
    o.allocator = &a;
    o.workspace = ws;
    size_t bytes[3];
    for (int round = 0; round < 3; ++round) {
        size_t before = counter.big;
        morph_map *m = nullptr;
        morph_diagnostic d{};
        REQUIRE(morph_map_build(s.src, s.dst, &o, &m, &d) == MORPH_OK);
        bytes[round] = counter.big - before;
        MapDump dm = dump(m);
        INFO("round ", round);
        check_same_map(d0, dm);
        CHECK(morph_workspace_recycle(ws, m) == MORPH_OK);
    }
    // after the first build, the big blocks come from the workspace
    REQUIRE(bytes[0] > 0);
    CHECK(bytes[1] < bytes[0] / 4);
    CHECK(bytes[2] < bytes[0] / 4);

    // a build or a recycle with another allocator is refused; the recycled map is freed anyway
    morph_map_options other = o;
    other.allocator = nullptr;
    morph_map *m = nullptr;
    CHECK(morph_map_build(s.src, s.dst, &other, &m, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(m == nullptr);
    other.workspace = nullptr;
    REQUIRE(morph_map_build(s.src, s.dst, &other, &m, nullptr) == MORPH_OK);
    CHECK(morph_workspace_recycle(ws, m) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_workspace_recycle(nullptr, nullptr) == MORPH_OK);
    CHECK(morph_workspace_create(nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);

    // a build without a workspace reuses its own freed blocks for the call only: destroying
    // its map leaves nothing with the allocator, and the map is the same
    {
        CountingAllocator alone;
        morph_allocator aa = alone.hook();
        morph_map_options oa{};
        oa.spacing = 6;
        oa.allocator = &aa;
        morph_map *ma = nullptr;
        REQUIRE(morph_map_build(s.src, s.dst, &oa, &ma, nullptr) == MORPH_OK);
        MapDump da = dump(ma);
        check_same_map(d0, da);
        CHECK(alone.live > 0);
        morph_map_destroy(ma);
        CHECK(alone.live == 0);
        CHECK(alone.foreign == 0);
    }

    // destroying the workspace gives every kept block back to its allocator
    CHECK(counter.live > 0);
    morph_workspace_destroy(ws);
    CHECK(counter.live == 0);
    CHECK(counter.foreign == 0);
    morph_workspace_destroy(nullptr);
}

// The committed reference hashes (tests/reference_hashes.txt): one line as the test prints it.
std::string reference_hash_path() {
    std::string here = __FILE__;
    size_t slash = here.find_last_of('/');
    return (slash == std::string::npos ? std::string("tests/") : here.substr(0, slash + 1)) + "reference_hashes.txt";
}

TEST_CASE("determinism: reference hash") {
    // Compared against the committed line of tests/reference_hashes.txt, which every build checks:
    // `make test` (g++ -O2), `make test-sanitize` (-O1 with the sanitizers), and .ci/run with the
    // ThreadSanitizer build (clang -O1), so two compilers at two -O levels must agree with it.
    // Also printed, so that tests/compare_compilers.sh can compare builds by more compilers and
    // builds without AVX2 or without SIMD (every path must compute the same integers). A change
    // that alters the output on purpose rewrites the file with MORPH_UPDATE_HASHES=1.
    std::vector<double> pts;
    std::vector<int> segs;
    cdt_input(2000, pts, segs);
    morph_cdt_options o{};
    o.refine = 1;
    o.max_area = 3e-4;
    Cdt c = triangulate(pts, segs, o);
    REQUIRE(c.status >= 0);
    Shapes s(110, 90, 75);
    morph_map *m = build(s, 6);
    MapDump d = dump(m);
    Scene sc(220, 180);
    uint64_t hr = 1469598103934665603ULL;
    for (double t : {0.0, 0.3, 0.5, 1.0}) {
        std::vector<unsigned char> f = sc.frame(m, ropt(t, t, 1, MORPH_QUALITY_HIGH));
        hr = fnv(f, hr);
    }
    std::vector<unsigned char> out((size_t)sc.W * sc.H * 4, 0);
    morph_image io{out.data(), sc.W, sc.H, 0, 4};
    morph_render_options ro = ropt(1, 0);
    REQUIRE(morph_render_deform(m, &sc.ia, &io, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
    uint64_t hd = fnv(out);
    // Fast frames over opaque images, which take the wide colour paths, with a translucent
    // stripe that takes their fallback; and RGB and grey sources, which take the generic one.
    uint64_t hf = 1469598103934665603ULL;
    for (int ch : {4, 3, 1}) {
        std::vector<unsigned char> a = texture(sc.W, sc.H, ch, 3), b = texture(sc.W, sc.H, ch, 4);
        if (ch == 4)
            for (size_t i = 3; i < a.size(); i += 4)
                if ((int)(i / 4 % sc.W) > 30) a[i] = b[i] = 255;
        morph_image ia{a.data(), sc.W, sc.H, 0, ch}, ib{b.data(), sc.W, sc.H, 0, ch};
        for (double t : {0.0, 0.4, 1.0})
            for (double w : {0.0, 0.35, 1.0}) {
                morph_render_options fo = ropt(t, w, 1);
                REQUIRE(morph_render_frame(m, &ia, &ib, &io, &fo) == MORPH_OK);
                hf = fnv(out, hf);
            }
    }
    // A loop interior of some 10k unknowns: solved by the multigrid-preconditioned CG, whose
    // sweeps and start have their own floating-point paths.
    uint64_t hb = 0;
    {
        morph_shape *bs = nullptr, *bd = nullptr;
        morph_shape_create(nullptr, &bs);
        morph_shape_create(nullptr, &bd);
        std::vector<double> os, od, ls, ld;
        for (int i = 0; i < 96; ++i) {
            double a = 2 * M_PI * i / 96;
            os.push_back(150 + 130 * std::cos(a));
            os.push_back(150 + 130 * std::sin(a));
            od.push_back(150 + 150 * std::cos(a));
            od.push_back(150 + 115 * std::sin(a));
            ls.push_back(150 + 120 * std::cos(a));
            ls.push_back(150 + 120 * std::sin(a) + 10 * std::sin(3 * a));
            ld.push_back(150 + 140 * std::cos(a));
            ld.push_back(150 + 100 * std::sin(a));
        }
        morph_shape_add(bs, MORPH_BOUNDARY, os.data(), 96, nullptr, nullptr);
        morph_shape_add(bd, MORPH_BOUNDARY, od.data(), 96, nullptr, nullptr);
        morph_shape_add(bs, MORPH_LOOP, ls.data(), 96, nullptr, nullptr);
        morph_shape_add(bd, MORPH_LOOP, ld.data(), 96, nullptr, nullptr);
        morph_map_options bo{};
        bo.spacing = 4;
        bo.max_area = 3.6;
        morph_map *bm = nullptr;
        morph_diagnostic bdg{};
        REQUIRE_MESSAGE(morph_map_build(bs, bd, &bo, &bm, &bdg) == MORPH_OK, bdg.message);
        morph_map_info bi{};
        REQUIRE(morph_map_get_info(bm, &bi) == MORPH_OK);
        CHECK(bi.num_dense_vertices[0] > 10000);
        MESSAGE("big loop: " << bi.num_dense_vertices[0] << " dense vertices, " << bi.cg_iterations << " CG iterations");
        hb = hash(dump(bm));
        morph_map_destroy(bm);
        morph_shape_destroy(bs);
        morph_shape_destroy(bd);
    }
    char line[256];
    std::snprintf(line, sizeof line, "determinism-hash cdt=%016llx map=%016llx render=%016llx deform=%016llx fast=%016llx big=%016llx",
                  (unsigned long long)hash(c), (unsigned long long)hash(d), (unsigned long long)hr, (unsigned long long)hd,
                  (unsigned long long)hf, (unsigned long long)hb);
    std::printf("%s\n", line);
    std::fflush(stdout);
    const std::string path = reference_hash_path();
    const char *update = std::getenv("MORPH_UPDATE_HASHES");
    if (update && *update && std::strcmp(update, "0") != 0) {
        FILE *f = std::fopen(path.c_str(), "w");
        REQUIRE_MESSAGE(f != nullptr, "cannot write " << path);
        std::fprintf(f, "%s\n", line);
        std::fclose(f);
        MESSAGE("wrote " << path);
    } else {
        std::string committed;
        if (FILE *f = std::fopen(path.c_str(), "r")) {
            char buf[512];
            if (std::fgets(buf, sizeof buf, f)) committed = buf;
            std::fclose(f);
        }
        while (!committed.empty() && (committed.back() == '\n' || committed.back() == '\r')) committed.pop_back();
        REQUIRE_MESSAGE(!committed.empty(), "no committed reference hashes in " << path);
        CHECK_MESSAGE(committed == std::string(line), "the output differs from the committed reference hashes\n  committed: "
                                                          << committed << "\n  this build: " << line
                                                          << "\n(MORPH_UPDATE_HASHES=1 rewrites " << path << " for a change on purpose)");
    }
    morph_map_destroy(m);
}

TEST_SUITE("threads") {
    TEST_CASE("threads: 8 threads rendering different frames from one map match one thread") {
        Shapes s(64, 56, 45);
        morph_map *m = build(s, 6);
        Scene sc(128, 112);
        const int kThreads = 8;
        std::vector<std::vector<unsigned char>> ref(kThreads);
        for (int k = 0; k < kThreads; ++k) ref[k] = sc.frame(m, ropt(k / 7.0, 1 - k / 7.0, 1, k % 2 ? MORPH_QUALITY_HIGH : MORPH_QUALITY_FAST));
        std::atomic<int> mismatches(0), failures(0);
        std::vector<std::thread> pool;
        for (int k = 0; k < kThreads; ++k) {
            pool.emplace_back([&, k]() {
                // Each thread renders its own frame, then its neighbour's, twice over, with its
                // own output buffer; odd threads also let the library spawn workers.
                for (int round = 0; round < 2; ++round)
                    for (int j : {k, (k + 1) % kThreads}) {
                        std::vector<unsigned char> out((size_t)sc.W * sc.H * 4, 0);
                        morph_image io{out.data(), sc.W, sc.H, 0, 4};
                        morph_render_options o = ropt(j / 7.0, 1 - j / 7.0, k % 2 ? 2 : 1, j % 2 ? MORPH_QUALITY_HIGH : MORPH_QUALITY_FAST);
                        if (morph_render_frame(m, &sc.ia, &sc.ib, &io, &o) != MORPH_OK) ++failures;
                        if (out != ref[j]) ++mismatches;
                    }
            });
        }
        for (auto &t : pool) t.join();
        CHECK(failures.load() == 0);
        CHECK_MESSAGE(mismatches.load() == 0, mismatches.load() << " concurrent frames differ from the single-thread ones");
        morph_map_destroy(m);
    }

    TEST_CASE("threads: concurrent queries, exports and deformations on one map") {
        Shapes s(64, 56, 45);
        morph_map *m = build(s, 6);
        Scene sc(128, 112);
        int nv = 0, nt = 0;
        REQUIRE(morph_mesh_export_size(m, &nv, &nt) == MORPH_OK);
        std::vector<float> pref(2 * (size_t)nv);
        REQUIRE(morph_mesh_export(m, 0.5, sc.W, sc.H, sc.W, sc.H, pref.data(), nullptr, nullptr, nv, nullptr, 0) == MORPH_OK);
        std::vector<unsigned char> dref((size_t)sc.W * sc.H * 4, 0);
        {
            morph_image io{dref.data(), sc.W, sc.H, 0, 4};
            morph_render_options o = ropt(1, 0);
            REQUIRE(morph_render_deform(m, &sc.ia, &io, MORPH_FILL_INPAINT, &o, nullptr) == MORPH_OK);
        }
        std::vector<double> qx, qy, rx, ry;
        for (int i = 0; i < 64; ++i) {
            qx.push_back(40 + (i % 8) * 6.1);
            qy.push_back(34 + (i / 8) * 5.3);
            double x = NAN, y = NAN;
            morph_map_point(m, MORPH_SRC, qx.back(), qy.back(), &x, &y);
            rx.push_back(x);
            ry.push_back(y);
        }
        int inv_ref = morph_map_inverted_at(m, 0.5);
        std::atomic<int> bad(0);
        std::vector<std::thread> pool;
        for (int k = 0; k < 6; ++k) {
            pool.emplace_back([&, k]() {
                if (k % 3 == 0) {
                    std::vector<float> p(2 * (size_t)nv);
                    for (int r = 0; r < 3; ++r) {
                        if (morph_mesh_export(m, 0.5, sc.W, sc.H, sc.W, sc.H, p.data(), nullptr, nullptr, nv, nullptr, 0) != MORPH_OK ||
                            std::memcmp(p.data(), pref.data(), p.size() * 4) != 0)
                            ++bad;
                        if (morph_map_inverted_at(m, 0.5) != inv_ref) ++bad;
                    }
                } else if (k % 3 == 1) {
                    for (int r = 0; r < 3; ++r)
                        for (size_t i = 0; i < qx.size(); ++i) {
                            double x = NAN, y = NAN;
                            morph_map_point(m, MORPH_SRC, qx[i], qy[i], &x, &y);
                            if (std::memcmp(&x, &rx[i], sizeof x) || std::memcmp(&y, &ry[i], sizeof y)) ++bad;
                        }
                } else {
                    std::vector<unsigned char> out((size_t)sc.W * sc.H * 4, 0);
                    morph_image io{out.data(), sc.W, sc.H, 0, 4};
                    morph_render_options o = ropt(1, 0, k == 5 ? 2 : 1);
                    if (morph_render_deform(m, &sc.ia, &io, MORPH_FILL_INPAINT, &o, nullptr) != MORPH_OK || out != dref) ++bad;
                }
            });
        }
        for (auto &t : pool) t.join();
        CHECK(bad.load() == 0);
        morph_map_destroy(m);
    }

    // A side's point-location grid is built by the first query of that side: threads that all
    // query a fresh map at once must see one grid, built once, and the answers of a map queried
    // on one thread (ThreadSanitizer is clean over this).
    TEST_CASE("threads: 8 threads making the first queries of a fresh map match one thread") {
        Shapes s(64, 56, 45);
        morph_map *serial = build(s, 6), *fresh = build(s, 6);
        std::vector<double> qx, qy, ref;
        for (int i = 0; i < 96; ++i) {
            qx.push_back(38 + (i % 12) * 4.3);
            qy.push_back(32 + (i / 12) * 5.9);
        }
        for (size_t i = 0; i < qx.size(); ++i)
            for (morph_side from : {MORPH_SRC, MORPH_DST}) {
                double x = NAN, y = NAN;
                morph_status st = morph_map_point(serial, from, qx[i], qy[i], &x, &y);
                ref.push_back(st == MORPH_OK ? x : -1e9 - (double)st);
                ref.push_back(st == MORPH_OK ? y : -1e9 - (double)st);
            }
        int inside = 0;
        for (size_t i = 0; i < ref.size(); i += 2) inside += ref[i] > -1e8;
        REQUIRE(inside > (int)ref.size() / 4); // most of the points lie in the shape
        const int kThreads = 8;
        std::atomic<int> bad(0), ready(0);
        std::vector<std::thread> pool;
        for (int k = 0; k < kThreads; ++k) {
            pool.emplace_back([&, k]() {
                ++ready;
                while (ready.load() < kThreads) std::this_thread::yield(); /* all start together */
                for (size_t n = 0; n < qx.size(); ++n) {
                    size_t i = (n + 13 * (size_t)k) % qx.size(); /* each thread its own order */
                    for (int side = 0; side < 2; ++side) {
                        morph_side from = (side + k) % 2 ? MORPH_DST : MORPH_SRC;
                        double x = NAN, y = NAN;
                        morph_status st = morph_map_point(fresh, from, qx[i], qy[i], &x, &y);
                        double ex = st == MORPH_OK ? x : -1e9 - (double)st, ey = st == MORPH_OK ? y : -1e9 - (double)st;
                        size_t at = 4 * i + 2 * (from == MORPH_DST ? 1 : 0);
                        if (std::memcmp(&ex, &ref[at], sizeof ex) || std::memcmp(&ey, &ref[at + 1], sizeof ey)) ++bad;
                    }
                }
            });
        }
        for (auto &t : pool) t.join();
        CHECK_MESSAGE(bad.load() == 0, bad.load() << " answers of the concurrent first queries differ from one thread's");
        morph_map_destroy(serial);
        morph_map_destroy(fresh);
    }

    TEST_CASE("threads: maps and triangulations built on 4 threads at once match serial builds") {
        std::vector<double> pts;
        std::vector<int> segs;
        cdt_input(800, pts, segs);
        morph_cdt_options co{};
        co.refine = 1;
        co.max_area = 1e-3;
        Cdt cref = triangulate(pts, segs, co);
        REQUIRE(cref.status >= 0);
        Shapes s(64, 56, 45);
        morph_map *m0 = build(s, 6);
        uint64_t mref = hash(dump(m0));
        morph_map_destroy(m0);
        std::atomic<int> bad(0);
        std::vector<std::thread> pool;
        for (int k = 0; k < 4; ++k) {
            pool.emplace_back([&, k]() {
                if (k % 2) {
                    Cdt c = triangulate(pts, segs, co);
                    if (c.status != cref.status || hash(c) != hash(cref)) ++bad;
                } else {
                    morph_map_options o{};
                    o.spacing = 6;
                    morph_map *m = nullptr;
                    if (morph_map_build(s.src, s.dst, &o, &m, nullptr) != MORPH_OK) {
                        ++bad;
                        return;
                    }
                    MapDump d;
                    if (!dump_raw(m, d) || hash(d) != mref) ++bad;
                    morph_map_destroy(m);
                }
            });
        }
        for (auto &t : pool) t.join();
        CHECK(bad.load() == 0);
    }
}
