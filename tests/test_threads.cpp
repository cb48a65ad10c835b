// Real concurrency (issue 32): frames tall enough that a render with 4 or 8 threads hands work
// to that many workers, and a check that they really were inside the call at the same time; one
// map rendered and queried for the first time from many threads at once. Every case here is in
// the "threads" test suite, which `make test-tsan` runs under ThreadSanitizer.
//
// How concurrency is observed without a library change: the workers of a render allocate their
// band scratch through the map's allocator hook (morph.h: calls that run on several threads at
// once use the hook from those threads). The hook below holds every thread other than the
// caller at its first allocation until the expected number of distinct threads has arrived (or
// a generous timeout passes): when all of them arrive, that many threads were inside the render
// together. Each held worker holds its first band chunk, so no worker can take the chunks of
// another while they wait.
#include "doctest.h"

#include "morph.h"
#include "check_map.h"
#include "test_geometry.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

namespace {

using namespace test_geometry;

struct Probe {
    std::mutex mu;
    std::condition_variable cv;
    std::set<std::thread::id> seen;  // distinct threads that allocated while armed
    std::thread::id caller;
    bool armed = false, released = true;
    int want = 0;       // non-caller threads to wait for
    int arrived = 0;    // non-caller threads held at the barrier
    int together = 0;   // non-caller threads inside the call at once (at the release)
    bool timed_out = false;

    static void *alloc(void *user, size_t n) {
        static_cast<Probe *>(user)->enter();
        return std::malloc(n);
    }
    static void release_fn(void *, void *p) { std::free(p); }
    morph_allocator hook() { return morph_allocator{alloc, release_fn, this}; }

    void arm(int workers) {
        std::lock_guard<std::mutex> l(mu);
        seen.clear();
        caller = std::this_thread::get_id();
        want = workers;
        arrived = together = 0;
        timed_out = false;
        released = workers <= 0;
        armed = true;
    }
    void disarm() {
        std::lock_guard<std::mutex> l(mu);
        armed = false;
        released = true;
        cv.notify_all();
    }
    void enter() {
        std::unique_lock<std::mutex> l(mu);
        if (!armed) return;
        std::thread::id me = std::this_thread::get_id();
        bool first = seen.insert(me).second;
        if (released) return;
        if (me == caller) {
            // the caller's own allocations before it starts workers pass; once a worker is held,
            // the caller waits too, so it cannot take the chunks the other workers would get
            if (arrived == 0) return;
        } else if (first) {
            ++arrived;
            if (arrived >= want) {
                together = arrived;
                released = true;
                cv.notify_all();
                return;
            }
        } else {
            return;
        }
        if (!cv.wait_for(l, std::chrono::seconds(60), [&] { return released; })) {
            timed_out = true;
            together = arrived;
            released = true;
            cv.notify_all();
        }
    }
};

std::vector<unsigned char> texture(int w, int h, int c, int seed) {
    std::vector<unsigned char> v((size_t)w * h * c);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int k = 0; k < c; ++k) {
                double s = seed * 1.7 + k * 2.3;
                double f = 0.5 + 0.3 * std::sin((x * std::cos(s) + y * std::sin(s)) * 2 * kPi / 61 + s) +
                           0.15 * std::sin((x * 0.37 - y * 0.71) * 2 * kPi / 43 + 2 * s);
                v[((size_t)y * w + x) * c + k] = (unsigned char)std::max(0.0, std::min(255.0, 255 * f));
            }
    return v;
}

// A tall blob filling most of a W x H frame, with a stroke and a point; the target is turned a
// little and stretched. Built with the probe's hook.
struct TallMap {
    int W, H;
    morph_shape *s = nullptr, *d = nullptr;
    morph_map *m = nullptr;
    TallMap(int w, int h, const morph_allocator *a) : W(w), H(h) {
        REQUIRE(morph_shape_create(a, &s) == MORPH_OK);
        REQUIRE(morph_shape_create(a, &d) == MORPH_OK);
        std::vector<double> bs, bd;
        const int n = 96;
        for (int i = 0; i < n; ++i) {
            double t = 2 * kPi * i / n, r = 1 + 0.06 * std::cos(3 * t);
            bs.push_back(W / 2.0 + 0.45 * W * r * std::cos(t));
            bs.push_back(H / 2.0 + 0.45 * H * r * std::sin(t));
            bd.push_back(W / 2.0 + 0.43 * W * r * std::cos(t + 0.08));
            bd.push_back(H / 2.0 + 0.46 * H * r * std::sin(t + 0.08));
        }
        double ss[] = {0.3 * W, 0.4 * H, 0.5 * W, 0.45 * H, 0.7 * W, 0.4 * H};
        double sd[] = {0.32 * W, 0.42 * H, 0.5 * W, 0.5 * H, 0.68 * W, 0.43 * H};
        double ps[] = {0.5 * W, 0.65 * H}, pd[] = {0.55 * W, 0.62 * H};
        REQUIRE(morph_shape_add(s, MORPH_BOUNDARY, bs.data(), n, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(d, MORPH_BOUNDARY, bd.data(), n, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(s, MORPH_STROKE, ss, 3, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(d, MORPH_STROKE, sd, 3, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(s, MORPH_POINT, ps, 1, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(d, MORPH_POINT, pd, 1, nullptr, nullptr) == MORPH_OK);
        morph_map_options o{};
        o.spacing = 24;
        o.allocator = a;
        morph_diagnostic dg{};
        REQUIRE_MESSAGE(morph_map_build(s, d, &o, &m, &dg) == MORPH_OK, dg.message);
    }
    ~TallMap() {
        morph_map_destroy(m);
        morph_shape_destroy(s);
        morph_shape_destroy(d);
    }
};

}  // namespace

TEST_SUITE("threads") {
    // 1024 x 2048: 64 bands of 32 rows, 16 chunks of four bands, so 8 workers all get work.
    TEST_CASE("threads: 2, 4 and 8 workers render one tall frame together and give the one-thread pixels") {
        Probe probe;
        morph_allocator a = probe.hook();
        TallMap tm(1024, 2048, &a);
        check_map::Report rep = check_map::check(tm.m, tm.s, tm.d);
        CHECK_MESSAGE(rep.ok(), rep.failures);
        std::vector<unsigned char> A = texture(tm.W, tm.H, 4, 1), B = texture(tm.W, tm.H, 4, 2);
        morph_image ia{A.data(), tm.W, tm.H, 0, 4}, ib{B.data(), tm.W, tm.H, 0, 4};
        for (int q = 0; q < 2; ++q) {
            CAPTURE(q);
            morph_render_options ro{};
            ro.t = 0.4;
            ro.w = 0.55;
            ro.quality = (morph_quality)q;
            ro.background = MORPH_BG_DISSOLVE;
            std::vector<unsigned char> ref((size_t)tm.W * tm.H * 4, 7);
            morph_image io{ref.data(), tm.W, tm.H, 0, 4};
            REQUIRE(morph_render_frame(tm.m, &ia, &ib, &io, &ro) == MORPH_OK);
            for (int th : {2, 4, 8}) {
                CAPTURE(th);
                std::vector<unsigned char> out((size_t)tm.W * tm.H * 4, 9);
                morph_image oo{out.data(), tm.W, tm.H, 0, 4};
                morph_render_options rt = ro;
                rt.threads = th;
                probe.arm(th - 1);
                morph_status st = morph_render_frame(tm.m, &ia, &ib, &oo, &rt);
                probe.disarm();
                REQUIRE(st == MORPH_OK);
                CHECK_MESSAGE(!probe.timed_out, "only " << probe.together << " of " << th - 1 << " workers came into the render");
                CHECK(probe.together == th - 1);
                CHECK(probe.seen.size() == (size_t)th);  // the caller renders too
                CHECK_MESSAGE(out == ref, "threads=" << th << " differs from one thread");
            }
        }
        // the deformation (its frame and its inpainting) on 4 and 8 threads
        morph_render_options ro{};
        ro.t = 1;
        std::vector<unsigned char> ref((size_t)tm.W * tm.H * 4, 0);
        morph_image io{ref.data(), tm.W, tm.H, 0, 4};
        REQUIRE(morph_render_deform(tm.m, &ia, &io, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
        for (int th : {4, 8}) {
            CAPTURE(th);
            std::vector<unsigned char> out((size_t)tm.W * tm.H * 4, 0);
            morph_image oo{out.data(), tm.W, tm.H, 0, 4};
            morph_render_options rt = ro;
            rt.threads = th;
            probe.arm(th - 1);
            morph_status st = morph_render_deform(tm.m, &ia, &oo, MORPH_FILL_INPAINT, &rt, nullptr);
            probe.disarm();
            REQUIRE(st == MORPH_OK);
            CHECK_MESSAGE(!probe.timed_out, "only " << probe.together << " of " << th - 1 << " workers came into the deformation");
            CHECK(probe.together == th - 1);
            CHECK_MESSAGE(out == ref, "deformation with threads=" << th << " differs from one thread");
        }
    }

    // One fresh map: 8 threads start together, each making its first point queries on both sides
    // (the point-location grids are built by whichever comes first) and rendering 512-row frames,
    // some with workers of their own. Every answer and pixel must be the serial one.
    TEST_CASE("threads: first point queries and renders of one fresh map from 8 threads at once") {
        Probe probe;  // only as a thread-safe hook here: never armed
        morph_allocator a = probe.hook();
        TallMap serial(512, 512, &a), fresh(512, 512, &a);
        std::vector<unsigned char> A = texture(512, 512, 4, 3), B = texture(512, 512, 4, 4);
        morph_image ia{A.data(), 512, 512, 0, 4}, ib{B.data(), 512, 512, 0, 4};
        const int kThreads = 8;
        std::vector<std::vector<unsigned char>> frames(kThreads);
        auto opts = [](int k) {
            morph_render_options o{};
            o.t = k / 7.0;
            o.w = 1 - k / 7.0;
            o.quality = k % 2 ? MORPH_QUALITY_HIGH : MORPH_QUALITY_FAST;
            o.threads = k % 3 == 0 ? 4 : 1;
            return o;
        };
        for (int k = 0; k < kThreads; ++k) {
            frames[(size_t)k].assign(512 * 512 * 4, 0);
            morph_image io{frames[(size_t)k].data(), 512, 512, 0, 4};
            morph_render_options o = opts(k);
            o.threads = 1;
            REQUIRE(morph_render_frame(serial.m, &ia, &ib, &io, &o) == MORPH_OK);
        }
        std::vector<V> q;
        for (int i = 0; i < 200; ++i) q.push_back({40 + (i % 20) * 22.1, 30 + (i / 20) * 45.3});
        std::vector<double> ref;
        for (V p : q)
            for (int side = 0; side < 2; ++side) {
                double x = NAN, y = NAN;
                morph_status st = morph_map_point(serial.m, (morph_side)side, p.x, p.y, &x, &y);
                ref.push_back(st == MORPH_OK ? x : -1e9 - (double)st);
                ref.push_back(st == MORPH_OK ? y : -1e9 - (double)st);
            }
        int inside = 0;
        for (size_t i = 0; i < ref.size(); i += 2) inside += ref[i] > -1e8;
        REQUIRE(inside > (int)ref.size() / 4);
        std::atomic<int> ready(0), bad_points(0), bad_frames(0), failures(0);
        std::vector<std::thread> pool;
        for (int k = 0; k < kThreads; ++k)
            pool.emplace_back([&, k]() {
                ++ready;
                while (ready.load() < kThreads) std::this_thread::yield();
                for (int round = 0; round < 2; ++round) {
                    if ((k + round) % 2 == 0) {
                        for (size_t n = 0; n < q.size(); ++n) {
                            size_t i = (n + 17 * (size_t)k) % q.size();
                            for (int s = 0; s < 2; ++s) {
                                int side = (s + k) % 2;
                                double x = NAN, y = NAN;
                                morph_status st = morph_map_point(fresh.m, (morph_side)side, q[i].x, q[i].y, &x, &y);
                                double ex = st == MORPH_OK ? x : -1e9 - (double)st, ey = st == MORPH_OK ? y : -1e9 - (double)st;
                                size_t at = 4 * i + 2 * (size_t)side;
                                if (std::memcmp(&ex, &ref[at], 8) || std::memcmp(&ey, &ref[at + 1], 8)) ++bad_points;
                            }
                        }
                    } else {
                        std::vector<unsigned char> out(512 * 512 * 4, 0);
                        morph_image io{out.data(), 512, 512, 0, 4};
                        morph_render_options o = opts(k);
                        if (morph_render_frame(fresh.m, &ia, &ib, &io, &o) != MORPH_OK) ++failures;
                        else if (out != frames[(size_t)k]) ++bad_frames;
                    }
                }
            });
        for (auto &t : pool) t.join();
        CHECK(failures.load() == 0);
        CHECK_MESSAGE(bad_points.load() == 0, bad_points.load() << " concurrent first-query answers differ from one thread's");
        CHECK_MESSAGE(bad_frames.load() == 0, bad_frames.load() << " concurrent frames differ from one thread's");
    }
}
