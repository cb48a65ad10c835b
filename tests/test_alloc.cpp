// Allocation failure through the morph_allocator hook. A counting allocator learns how many
// allocations a call makes, then each of them is failed in turn: the call must report
// MORPH_ERR_OUT_OF_MEMORY (or succeed, with the same result, when that allocation was optional),
// leave no handle in *out and leave no allocation alive (every pointer it got back, freed once).
// Covered: morph_triangulate, shape filling, morph_map_build, morph_render_frame (one and two
// threads), morph_render_deform with inpainting, the map queries and export, morph_parse and
// morph_parse_file. Inputs are small so every n can be tried.
#include "doctest.h"

#include "morph.h"
#include "isolate.h"
#include "check_map.h"

#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

namespace alloc_test {

// Thread-safe: the render calls may allocate from their worker threads.
struct Counter {
    std::mutex m;
    std::unordered_map<void *, size_t> live;
    long calls = 0;      // alloc calls since reset
    long fail_at = 0;    // the call number that fails (1-based); 0 = none
    bool injected = false;
    long foreign_frees = 0;  // free() of a pointer this allocator does not own (or owns no longer)
    size_t live_bytes = 0, peak_bytes = 0;

    static void *alloc_fn(void *user, size_t size) {
        Counter *c = static_cast<Counter *>(user);
        std::lock_guard<std::mutex> lock(c->m);
        ++c->calls;
        if (c->fail_at && c->calls == c->fail_at) {
            c->injected = true;
            return nullptr;
        }
        void *p = std::malloc(size ? size : 1);
        if (!p) return nullptr;
        c->live[p] = size;
        c->live_bytes += size;
        if (c->live_bytes > c->peak_bytes) c->peak_bytes = c->live_bytes;
        return p;
    }
    static void free_fn(void *user, void *p) {
        if (!p) return;
        Counter *c = static_cast<Counter *>(user);
        std::lock_guard<std::mutex> lock(c->m);
        auto it = c->live.find(p);
        if (it == c->live.end()) {
            ++c->foreign_frees;
            return;  // never hand a pointer we do not own to free()
        }
        c->live_bytes -= it->second;
        c->live.erase(it);
        std::free(p);
    }
    morph_allocator hook() {
        morph_allocator a;
        a.alloc = &Counter::alloc_fn;
        a.free = &Counter::free_fn;
        a.user = this;
        return a;
    }
    void arm(long n) {
        std::lock_guard<std::mutex> lock(m);
        calls = 0;
        fail_at = n;
        injected = false;
    }
    size_t live_count() {
        std::lock_guard<std::mutex> lock(m);
        return live.size();
    }
    ~Counter() {
        for (auto &kv : live) std::free(kv.first);
    }
};

bool message_ok(const morph_diagnostic &d) {
    return std::memchr(d.message, 0, sizeof d.message) != nullptr && d.message[0] != 0;
}

// The small CDT: a square with a hole and scattered points, refined.
struct TriInput {
    std::vector<double> pts;
    std::vector<int> segs;
    std::vector<double> holes;
    morph_cdt_input in{};
    TriInput() {
        pts = {0, 0, 10, 0, 10, 10, 0, 10, 4, 4, 6, 4, 6, 6, 4, 6};
        for (int i = 0; i < 12; ++i) {
            pts.push_back(0.5 + std::fmod(i * 3.7, 9.0));
            pts.push_back(0.5 + std::fmod(i * 5.3, 9.0));
        }
        // keep the scattered points out of the hole
        for (size_t k = 16; k < pts.size(); k += 2)
            if (pts[k] > 3.5 && pts[k] < 6.5 && pts[k + 1] > 3.5 && pts[k + 1] < 6.5) pts[k] = 2;
        segs = {0, 1, 1, 2, 2, 3, 3, 0, 4, 5, 5, 6, 6, 7, 7, 4};
        holes = {5, 5};
        in.points = pts.data();
        in.num_points = (int)(pts.size() / 2);
        in.segments = segs.data();
        in.num_segments = (int)(segs.size() / 2);
        in.holes = holes.data();
        in.num_holes = 1;
    }
};

morph_shape *small_shape(const morph_allocator *a, bool target, morph_status *st_out = nullptr) {
    morph_shape *s = nullptr;
    morph_status st = morph_shape_create(a, &s);
    if (st != MORPH_OK) {
        if (st_out) *st_out = st;
        return nullptr;
    }
    const double bs[] = {8, 8, 72, 8, 72, 72, 8, 72}, bd[] = {10, 6, 74, 12, 70, 74, 6, 70};
    const double ss[] = {20, 40, 40, 44, 60, 40}, sd[] = {18, 38, 42, 46, 62, 40};
    const double ps[] = {40, 20}, pd[] = {42, 22};
    morph_status e = MORPH_OK, x;
    if ((x = morph_shape_add(s, MORPH_BOUNDARY, target ? bd : bs, 4, nullptr, nullptr)) != MORPH_OK && e == MORPH_OK) e = x;
    if ((x = morph_shape_add(s, MORPH_STROKE, target ? sd : ss, 3, nullptr, nullptr)) != MORPH_OK && e == MORPH_OK) e = x;
    if ((x = morph_shape_add(s, MORPH_POINT, target ? pd : ps, 1, nullptr, nullptr)) != MORPH_OK && e == MORPH_OK) e = x;
    if ((x = morph_shape_add_circle(s, 45, 58, 6, target ? 15 : 0, nullptr, nullptr)) != MORPH_OK && e == MORPH_OK) e = x;
    if (st_out) *st_out = e;
    return s;
}

morph_map_options small_options(const morph_allocator *a) {
    morph_map_options o{};
    o.spacing = 8;
    o.allocator = a;
    return o;
}

// The small source and target shapes (made with the C allocator) and a counting allocator for
// the maps built from them; the shapes go when it does.
struct SmallPair {
    morph_shape *src = small_shape(nullptr, false), *dst = small_shape(nullptr, true);
    Counter c;
    morph_allocator a = c.hook();
    morph_map_options o = small_options(&a);
    SmallPair() {
        REQUIRE(src);
        REQUIRE(dst);
    }
    SmallPair(const SmallPair &) = delete;
    SmallPair &operator=(const SmallPair &) = delete;
    ~SmallPair() {
        morph_shape_destroy(src);
        morph_shape_destroy(dst);
    }
};

std::vector<unsigned char> pattern(int w, int h, int c, unsigned seed) {
    std::vector<unsigned char> v((size_t)w * h * c);
    for (size_t i = 0; i < v.size(); ++i) v[i] = (unsigned char)(i * 7 + (i / 97) * seed);
    return v;
}

}  // namespace alloc_test

using namespace alloc_test;

TEST_CASE("alloc: morph_triangulate fails cleanly at every allocation") {
    Counter c;
    morph_allocator a = c.hook();
    TriInput ti;
    morph_cdt_options opt{};
    opt.refine = 1;
    opt.max_area = 2;
    opt.allocator = &a;
    morph_cdt *ref = nullptr;
    c.arm(0);
    REQUIRE(morph_triangulate(&ti.in, &opt, &ref, nullptr) == MORPH_OK);
    long total = c.calls;
    CHECK_MESSAGE(total > 0, "morph_triangulate made no allocation through the hook");
    CHECK_MESSAGE(c.live_count() > 0, "the triangulation holds no memory from the hook");
    morph_cdt_info ri{};
    REQUIRE(morph_cdt_get_info(ref, &ri) == MORPH_OK);
    morph_cdt_destroy(ref);
    CHECK(c.live_count() == 0);
    int oom = 0, ok = 0;
    for (long n = 1; n <= total; ++n) {
        c.arm(n);
        static char sentinel;
        morph_cdt *out = reinterpret_cast<morph_cdt *>(&sentinel);
        morph_diagnostic d{};
        morph_status st = morph_triangulate(&ti.in, &opt, &out, &d);
        INFO("failing allocation ", n, " of ", total, ": status ", (int)st);
        if (st < 0) {
            ++oom;
            CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
            CHECK(out == nullptr);
            CHECK(message_ok(d));
        } else {
            ++ok;
            REQUIRE(out != nullptr);
            REQUIRE(out != reinterpret_cast<morph_cdt *>(&sentinel));
            morph_cdt_info i{};
            CHECK(morph_cdt_get_info(out, &i) == MORPH_OK);
            bool same = i.num_vertices == ri.num_vertices && i.num_triangles == ri.num_triangles;
            CHECK_MESSAGE(same, "an optional allocation's failure changed the result");
            morph_cdt_destroy(out);
        }
        CHECK_MESSAGE(c.live_count() == 0, "allocations left alive: " << c.live_count());
    }
    CHECK(c.foreign_frees == 0);
    std::printf("alloc: morph_triangulate makes %ld allocations; failing each: %d out of memory, %d still succeeded\n", total,
                oom, ok);
}

TEST_CASE("alloc: shapes fail cleanly at every allocation") {
    Counter c;
    morph_allocator a = c.hook();
    c.arm(0);
    morph_shape *ref = small_shape(&a, false);
    REQUIRE(ref != nullptr);
    long total = c.calls;
    CHECK(total > 0);
    int count = morph_shape_count(ref);
    morph_shape_destroy(ref);
    CHECK(c.live_count() == 0);
    for (long n = 1; n <= total; ++n) {
        c.arm(n);
        morph_status st = MORPH_OK;
        morph_shape *s = small_shape(&a, false, &st);
        INFO("failing allocation ", n, " of ", total);
        CHECK((st == MORPH_OK || st == MORPH_ERR_OUT_OF_MEMORY));
        if (s) {
            // A refused constraint leaves the shape as it was: one fewer constraint, usable.
            CHECK(morph_shape_count(s) == count - (st != MORPH_OK ? 1 : 0));
            double xy[8];
            morph_kind k;
            int np = 0;
            CHECK(morph_shape_get(s, 0, &k, &np, xy, 4, nullptr, nullptr) == MORPH_OK);
            morph_shape_destroy(s);
        } else {
            CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
        }
        CHECK(c.live_count() == 0);
    }
    CHECK(c.foreign_frees == 0);
    std::printf("alloc: filling a 4-constraint shape makes %ld allocations\n", total);
}

TEST_CASE("alloc: morph_map_build fails cleanly at every allocation") {
    SmallPair pair;
    morph_shape *src = pair.src, *dst = pair.dst;
    Counter &c = pair.c;
    morph_map_options o = pair.o;
    morph_map *ref = nullptr;
    morph_diagnostic rd{};
    c.arm(0);
    REQUIRE_MESSAGE(morph_map_build(src, dst, &o, &ref, &rd) == MORPH_OK, rd.message);
    long total = c.calls;
    CHECK_MESSAGE(total > 0, "morph_map_build made no allocation through the hook");
    morph_map_info ri{};
    REQUIRE(morph_map_get_info(ref, &ri) == MORPH_OK);
    size_t held = c.live_bytes;
    CHECK_MESSAGE(held > 0, "the map holds no memory from the hook");
    std::printf("alloc: map build (%d+%d dense vertices) makes %ld allocations, peak %zu bytes, holds %zu bytes (info.bytes %zu)\n",
                ri.num_dense_vertices[0], ri.num_dense_vertices[1], total, c.peak_bytes, held, ri.bytes);
    {
        check_map::Report rep = check_map::check(ref, src, dst);
        CHECK_MESSAGE(rep.ok(), "independent check: " << rep.failures);
    }
    morph_map_destroy(ref);
    CHECK(c.live_count() == 0);
    int oom = 0, ok = 0;
    for (long n = 1; n <= total; ++n) {
        c.arm(n);
        static char sentinel;
        morph_map *out = reinterpret_cast<morph_map *>(&sentinel);
        morph_diagnostic d{};
        morph_status st = morph_map_build(src, dst, &o, &out, &d);
        INFO("failing allocation ", n, " of ", total, ": status ", (int)st, " ", d.message);
        if (st < 0) {
            ++oom;
            CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
            CHECK(out == nullptr);
            CHECK(message_ok(d));
        } else {
            ++ok;
            REQUIRE(out != nullptr);
            REQUIRE(out != reinterpret_cast<morph_map *>(&sentinel));
            morph_map_info i{};
            CHECK(morph_map_get_info(out, &i) == MORPH_OK);
            CHECK(i.num_dense_vertices[0] == ri.num_dense_vertices[0]);
            CHECK(i.num_dense_vertices[1] == ri.num_dense_vertices[1]);
            c.arm(0);  // the checker's point queries allocate through the hook too
            check_map::Report rep = check_map::check(out, src, dst);
            CHECK_MESSAGE(rep.ok(), "independent check: " << rep.failures);
            CHECK(i.inverted_dense == 0);
            morph_map_destroy(out);
        }
        CHECK_MESSAGE(c.live_count() == 0, "allocations left alive: " << c.live_count());
    }
    CHECK(c.foreign_frees == 0);
    std::printf("alloc: failing each map-build allocation: %d out of memory, %d still succeeded\n", oom, ok);
}

namespace alloc_test {

// Fails each allocation of `call` (which uses the map built with c's hook) in turn; the map's
// own allocations must be exactly the ones alive before and after.
template <class Call, class Same>
void fail_each(Counter &c, const char *what, Call call, Same same_as_reference) {
    size_t before = c.live_count();
    c.arm(0);
    morph_status rs = call();
    REQUIRE_MESSAGE(rs == MORPH_OK, what << ": reference call failed with " << (int)rs);
    long total = c.calls;
    CHECK_MESSAGE(c.live_count() == before, what << " left allocations alive after success");
    int oom = 0, ok = 0;
    for (long n = 1; n <= total; ++n) {
        c.arm(n);
        morph_status st = call();
        INFO(what, ": failing allocation ", n, " of ", total, ": status ", (int)st);
        if (st < 0) {
            ++oom;
            CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
        } else {
            ++ok;
            CHECK_MESSAGE(same_as_reference(), "an optional allocation's failure changed the output");
        }
        CHECK_MESSAGE(c.live_count() == before, "allocations left alive: " << (c.live_count() - before));
    }
    std::printf("alloc: %s makes %ld allocations; failing each: %d out of memory, %d still succeeded\n", what, total, oom, ok);
}

// Runs body in a forked child, so a call that takes the process down (std::terminate from a
// worker thread, say) fails this check instead of ending the whole test run. body returns ""
// when everything held, else what did not.
void isolated(const std::string &what, const std::function<std::string()> &body) {
    Isolated r = run_isolated(body);
    if (r.signal) {
        FAIL_CHECK(what << ": the process died with signal " << r.signal);
    } else {
        CHECK_MESSAGE(r.exit_code == 0, what << ": child exit status " << r.exit_code);
        CHECK_MESSAGE(r.out.empty(), what << ": " << r.out);
    }
}

}  // namespace alloc_test

// A side's point-location grid is built by its first point query. Each allocation of that
// failed in turn: MORPH_ERR_OUT_OF_MEMORY, nothing of the half-built grid kept, and the next
// query builds it and answers as a map that never failed.
TEST_CASE("alloc: a map's first point query on each side fails cleanly at every allocation") {
    SmallPair pair;
    morph_shape *src = pair.src, *dst = pair.dst;
    Counter &c = pair.c;
    morph_map_options o = pair.o;
    const double q[2][2] = {{33.3, 51.2}, {35.1, 49.7}};
    for (int side = 0; side < 2; ++side) {
        const morph_side from = side == 0 ? MORPH_SRC : MORPH_DST;
        morph_map *map = nullptr;
        c.arm(0);
        REQUIRE(morph_map_build(src, dst, &o, &map, nullptr) == MORPH_OK);
        const size_t held = c.live_count();
        double rx = 0, ry = 0, x = 0, y = 0;
        c.arm(0);
        REQUIRE(morph_map_point(map, from, q[side][0], q[side][1], &rx, &ry) == MORPH_OK);
        const long total = c.calls;
        CHECK_MESSAGE(total > 0, "the first query of a side builds its grid");
        c.arm(0);
        REQUIRE(morph_map_point(map, from, q[side][0] + 1, q[side][1], &x, &y) == MORPH_OK);
        CHECK_MESSAGE(c.calls == 0, "a later query allocated " << c.calls << " times");
        morph_map_destroy(map);
        for (long n = 1; n <= total; ++n) {
            c.arm(0);
            REQUIRE(morph_map_build(src, dst, &o, &map, nullptr) == MORPH_OK);
            c.arm(n);
            CHECK(morph_map_point(map, from, q[side][0], q[side][1], &x, &y) == MORPH_ERR_OUT_OF_MEMORY);
            CHECK(c.live_count() == held);
            c.arm(0);
            x = y = 0;
            CHECK(morph_map_point(map, from, q[side][0], q[side][1], &x, &y) == MORPH_OK);
            CHECK(x == rx);
            CHECK(y == ry);
            morph_map_destroy(map);
        }
        std::printf("alloc: the first morph_map_point of side %d makes %ld allocations\n", side, total);
    }
    c.arm(0);
    CHECK(c.live_count() == 0);
    CHECK(c.foreign_frees == 0);
}

TEST_CASE("alloc: rendering, deformation, queries and export fail cleanly at every allocation" * doctest::test_suite("threads")) {
    SmallPair pair;
    morph_shape *src = pair.src, *dst = pair.dst;
    Counter &c = pair.c;
    morph_map_options o = pair.o;
    morph_map *map = nullptr;
    c.arm(0);
    REQUIRE(morph_map_build(src, dst, &o, &map, nullptr) == MORPH_OK);
    const int W = 80, H = 80;
    std::vector<unsigned char> si = pattern(W, H, 4, 3), di = pattern(W, H, 4, 5), out((size_t)W * H * 4), ref;
    morph_image is{si.data(), W, H, 0, 4}, id{di.data(), W, H, 0, 4}, io{out.data(), W, H, 0, 4};
    morph_render_options ro{};
    ro.t = 0.5;
    ro.w = 0.5;
    ro.quality = MORPH_QUALITY_HIGH;
    std::fill(out.begin(), out.end(), 0);
    REQUIRE(morph_render_frame(map, &is, &id, &io, &ro) == MORPH_OK);
    ref = out;
    fail_each(
        c, "morph_render_frame, 1 thread",
        [&] {
            std::fill(out.begin(), out.end(), 0);
            return morph_render_frame(map, &is, &id, &io, &ro);
        },
        [&] { return out == ref; });
    // With worker threads an allocation may fail on any of them; the error must come back as a
    // status, whichever thread it hit.
    isolated("morph_render_frame, 2 threads, each allocation failed in turn", [&]() -> std::string {
        morph_render_options r2 = ro;
        r2.threads = 2;
        size_t before = c.live_count();
        c.arm(0);
        std::fill(out.begin(), out.end(), 0);
        if (morph_render_frame(map, &is, &id, &io, &r2) != MORPH_OK) return "reference render failed";
        if (out != ref) return "2 threads render differently from 1";
        long total = c.calls;
        std::string bad;
        for (long n = 1; n <= total; ++n) {
            c.arm(n);
            std::fill(out.begin(), out.end(), 0);
            morph_status st = morph_render_frame(map, &is, &id, &io, &r2);
            if (st < 0 && st != MORPH_ERR_OUT_OF_MEMORY) bad += "failing allocation " + std::to_string(n) + " gave status " + std::to_string((int)st) + "; ";
            if (st >= 0 && out != ref) bad += "failing allocation " + std::to_string(n) + " changed the output; ";
            if (c.live_count() != before) bad += "failing allocation " + std::to_string(n) + " leaked; ";
        }
        std::printf("alloc: morph_render_frame, 2 threads makes %ld allocations\n", total);
        return bad;
    });
    {
        morph_render_options ro{};
        ro.t = 1;
        std::vector<unsigned char> dref;
        double ms = 0;
        REQUIRE(morph_render_deform(map, &is, &io, MORPH_FILL_INPAINT, &ro, &ms) == MORPH_OK);
        dref = out;
        fail_each(
            c, "morph_render_deform (inpainting)",
            [&] {
                std::fill(out.begin(), out.end(), 0);
                return morph_render_deform(map, &is, &io, MORPH_FILL_INPAINT, &ro, &ms);
            },
            [&] { return out == dref; });
    }
    {
        int nv = 0, nt = 0;
        REQUIRE(morph_mesh_export_size(map, &nv, &nt) == MORPH_OK);
        std::vector<float> p(2 * (size_t)nv), u(2 * (size_t)nv), v(2 * (size_t)nv), pr;
        std::vector<uint32_t> ix(3 * (size_t)nt);
        REQUIRE(morph_mesh_export(map, 0.3, W, H, W, H, p.data(), u.data(), v.data(), nv, ix.data(), nt) == MORPH_OK);
        pr = p;
        fail_each(
            c, "morph_mesh_export",
            [&] { return morph_mesh_export(map, 0.3, W, H, W, H, p.data(), u.data(), v.data(), nv, ix.data(), nt); },
            [&] { return p == pr; });
    }
    {
        double rx = 0, ry = 0, x = 0, y = 0;
        REQUIRE(morph_map_point(map, MORPH_DST, 33.3, 51.2, &rx, &ry) == MORPH_OK);
        fail_each(
            c, "morph_map_point", [&] { return morph_map_point(map, MORPH_DST, 33.3, 51.2, &x, &y); },
            [&] { return x == rx && y == ry; });
    }
    {
        int ref_inv = morph_map_inverted_at(map, 0.5);
        REQUIRE(ref_inv >= 0);
        size_t before = c.live_count();
        c.arm(0);
        morph_map_inverted_at(map, 0.5);
        long total = c.calls;
        for (long n = 1; n <= total; ++n) {
            c.arm(n);
            int r = morph_map_inverted_at(map, 0.5);
            CHECK((r == ref_inv || r == -1));
            CHECK(c.live_count() == before);
        }
        std::printf("alloc: morph_map_inverted_at makes %ld allocations\n", total);
    }
    {
        morph_map_info info{};
        REQUIRE(morph_map_get_info(map, &info) == MORPH_OK);
        std::vector<double> xy(2 * (size_t)info.num_dense_vertices[0]), mp(xy.size());
        std::vector<int> tri(3 * (size_t)info.num_dense_triangles[0]);
        c.arm(0);
        CHECK(morph_map_copy_dense(map, MORPH_SRC, xy.data(), tri.data(), mp.data(), nullptr) == MORPH_OK);
        CHECK_MESSAGE(c.calls == 0, "copying out a dense mesh allocated " << c.calls << " times");
    }
    c.arm(0);
    morph_map_destroy(map);
    CHECK(c.live_count() == 0);
    CHECK(c.foreign_frees == 0);
}

TEST_CASE("alloc: morph_parse and morph_parse_file fail cleanly at every allocation") {
    const char *text =
        "morph 1\n"
        "size 80 80\n"
        "boundary\n  src 8 8 72 8 72 72 8 72\n  dst 10 6 74 12 70 74 6 70\n"
        "stroke samples=6\n  src 20 40 40 44 60 40\n  dst 18 38 42 46 62 40\n"
        "point\n  src 40 20\n  dst 42 22\n"
        "circle\n  src 45 58 6\n  dst 45 58 6 15\n";
    Counter c;
    morph_allocator a = c.hook();
    char path[] = "/tmp/morph_alloc_test_XXXXXX";
    int fd = mkstemp(path);
    REQUIRE(fd >= 0);
    FILE *f = fdopen(fd, "w");
    REQUIRE(f);
    std::fputs(text, f);
    std::fclose(f);
    for (int from_file = 0; from_file < 2; ++from_file) {
        auto parse = [&](morph_shape **s, morph_shape **d, morph_diagnostic *diag) {
            return from_file ? morph_parse_file(path, 0, 0, &a, s, d, nullptr, diag)
                             : morph_parse(text, std::strlen(text), 0, 0, &a, s, d, nullptr, diag);
        };
        morph_shape *s = nullptr, *d = nullptr;
        c.arm(0);
        REQUIRE(parse(&s, &d, nullptr) == MORPH_OK);
        long total = c.calls;
        CHECK(total > 0);
        int count = morph_shape_count(s);
        CHECK(count == 4);
        morph_shape_destroy(s);
        morph_shape_destroy(d);
        CHECK(c.live_count() == 0);
        int oom = 0, ok = 0;
        for (long n = 1; n <= total; ++n) {
            c.arm(n);
            static char sentinel;
            s = d = reinterpret_cast<morph_shape *>(&sentinel);
            morph_diagnostic diag{};
            morph_status st = parse(&s, &d, &diag);
            INFO((from_file ? "morph_parse_file" : "morph_parse"), ": failing allocation ", n, " of ", total, ": status ", (int)st);
            if (st < 0) {
                ++oom;
                CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
                CHECK(s == nullptr);
                CHECK(d == nullptr);
                CHECK(message_ok(diag));
            } else {
                ++ok;
                REQUIRE(s != reinterpret_cast<morph_shape *>(&sentinel));
                REQUIRE(d != reinterpret_cast<morph_shape *>(&sentinel));
                CHECK(morph_shape_count(s) == count);
                CHECK(morph_shape_count(d) == count);
                morph_shape_destroy(s);
                morph_shape_destroy(d);
            }
            CHECK_MESSAGE(c.live_count() == 0, "allocations left alive: " << c.live_count());
        }
        std::printf("alloc: %s makes %ld allocations; failing each: %d out of memory, %d still succeeded\n",
                    from_file ? "morph_parse_file" : "morph_parse", total, oom, ok);
    }
    std::remove(path);
    CHECK(c.foreign_frees == 0);
}
