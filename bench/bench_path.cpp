// The in-between paths: one machine-readable line per figure,
//   bench name=<name> size=<n> median_ms=<x> min_ms=<y> reps=<k> [key=value ...]
// Figures: the folds of the linear and the rigid path at 64 steps over the generated corpus of
// tests/path_pairs.h (a line per pair, then the totals); bars turning 90, 150 and 180 degrees
// about one end (rendered alpha area over 11 frames, both paths); and at about 10,000 dense
// vertices the map build, the rigid path's one-off set-up, the positions of a frame on each
// path, and a 1024x1024 frame on each path (medians).
//
// Environment: MORPH_BENCH_QUICK=1 runs a smaller corpus and fewer repetitions.
#include "morph.h"

#include "../tests/path_pairs.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {

using namespace path_pairs;

double now_ms() {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0 : v[v.size() / 2];
}

double minimum(const std::vector<double> &v) { return v.empty() ? 0 : *std::min_element(v.begin(), v.end()); }

int dense_vertices(const morph_map *m) {
    morph_map_info mi;
    morph_map_get_info(m, &mi);
    return mi.num_dense_vertices[MORPH_SRC];
}

// The folds of both paths over 64 steps, and the rigid motion's largest step over its median
// step (60 frames), for one map.
struct PathFolds {
    int linear_max = 0, rigid_max = 0, before_max = 0, corrected_steps = 0;
    double step_ratio = 0;
};

PathFolds path_folds(const morph_map *m) {
    PathFolds f;
    std::vector<int> tri = dense_triangles(m);
    int nv = dense_vertices(m);
    std::vector<double> xy(2 * (size_t)nv), prev;
    for (int k = 0; k <= 64; ++k) {
        morph_path_info info;
        morph_map_positions_at(m, k / 64.0, MORPH_PATH_LINEAR, xy.data(), nv, nullptr);
        f.linear_max = std::max(f.linear_max, inverted(tri, xy));
        morph_map_positions_at(m, k / 64.0, MORPH_PATH_RIGID, xy.data(), nv, &info);
        f.rigid_max = std::max(f.rigid_max, inverted(tri, xy));
        f.before_max = std::max(f.before_max, info.inverted_before);
        f.corrected_steps += info.inverted_before > 0;
    }
    std::vector<double> steps;
    for (int k = 0; k < 60; ++k) {
        morph_map_positions_at(m, k / 59.0, MORPH_PATH_RIGID, xy.data(), nv, nullptr);
        if (k > 0) {
            double s = 0;
            for (size_t i = 0; i + 1 < xy.size(); i += 2) s = std::max(s, std::hypot(xy[i] - prev[i], xy[i + 1] - prev[i + 1]));
            steps.push_back(s);
        }
        prev = xy;
    }
    double md = median(steps);
    f.step_ratio = md > 0 ? *std::max_element(steps.begin(), steps.end()) / md : 0;
    return f;
}

void corpus(int n) {
    int valid = 0, held = 0, linear_folding = 0, rigid_folding = 0, corrected_pairs = 0, linear_worst = 0;
    double worst_ratio = 0;
    for (int seed = 0; seed < n; ++seed) {
        Pair p = generate((uint64_t)seed);
        morph_map *m = nullptr;
        morph_status st = build(p, &m);
        if (st < 0) {
            std::printf("bench name=path_pair seed=%d kind=%d turn_deg=%.0f valid=0 status=%d\n", seed, p.kind, p.turn_deg, (int)st);
            continue;
        }
        ++valid;
        morph_map_info mi;
        morph_map_get_info(m, &mi);
        bool l3 = mi.repaired_by_layer[3] > 0;
        PathFolds f = path_folds(m);
        std::printf("bench name=path_pair seed=%d kind=%d turn_deg=%.0f valid=1 l3_untangled=%d dense_vertices=%d "
                    "linear_inverted_max=%d rigid_inverted_max=%d rigid_before_correction_max=%d corrected_steps=%d "
                    "step_max_over_median=%.3f\n",
                    seed, p.kind, p.turn_deg, (int)l3, mi.num_dense_vertices[0], f.linear_max, f.rigid_max, f.before_max,
                    f.corrected_steps, f.step_ratio);
        std::fflush(stdout);
        if (!l3) {
            ++held;
            linear_folding += f.linear_max > 0;
            rigid_folding += f.rigid_max > 0;
            corrected_pairs += f.corrected_steps > 0;
            linear_worst = std::max(linear_worst, f.linear_max);
            worst_ratio = std::max(worst_ratio, f.step_ratio);
        }
        morph_map_destroy(m);
    }
    std::printf("bench name=path_corpus size=%d valid=%d held=%d linear_folding_pairs=%d linear_inverted_worst=%d "
                "rigid_folding_pairs=%d rigid_corrected_pairs=%d step_max_over_median_worst=%.3f\n",
                n, valid, held, linear_folding, linear_worst, rigid_folding, corrected_pairs, worst_ratio);
}

std::vector<unsigned char> gradient(int W, int H) {
    std::vector<unsigned char> im((size_t)W * H * 4);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            unsigned char *q = &im[((size_t)y * W + x) * 4];
            q[0] = (unsigned char)(x * 255 / W), q[1] = (unsigned char)(y * 255 / H), q[2] = 128, q[3] = 255;
        }
    return im;
}

void bars() {
    const int W = 512, H = 512;
    std::vector<unsigned char> src = gradient(W, H), out((size_t)W * H * 4);
    morph_image is{src.data(), W, H, 0, 4}, io{out.data(), W, H, 0, 4};
    for (double deg : {90.0, 150.0, 180.0}) {
        morph_map *m = nullptr;
        if (build(turning_bar(deg), &m) < 0) {
            std::printf("bench name=path_bar turn_deg=%.0f error=1\n", deg);
            continue;
        }
        double lo[2] = {1e300, 1e300}, hi[2] = {0, 0}, a0 = 0;
        for (int k = 0; k <= 10; ++k)
            for (int path = 0; path < 2; ++path) {
                morph_render_options o{};
                o.t = o.w = k / 10.0;
                o.path = (morph_path)path;
                std::fill(out.begin(), out.end(), 0);
                morph_render_frame(m, &is, &is, &io, &o);
                double a = 0;
                for (size_t i = 3; i < out.size(); i += 4) a += out[i] / 255.0;
                if (k == 0 && path == 0) a0 = a;
                lo[path] = std::min(lo[path], a / a0);
                hi[path] = std::max(hi[path], a / a0);
            }
        std::printf("bench name=path_bar turn_deg=%.0f frames=11 area_px=%.0f rigid_area_min=%.4f rigid_area_max=%.4f "
                    "linear_area_min=%.4f linear_area_max=%.4f\n",
                    deg, a0, lo[1], hi[1], lo[0], hi[0]);
        morph_map_destroy(m);
    }
}

void line(const char *name, int size, const std::vector<double> &v, const char *extra = "") {
    std::printf("bench name=%s size=%d median_ms=%.4g min_ms=%.4g reps=%zu%s%s\n", name, size, median(v), minimum(v), v.size(),
                *extra ? " " : "", extra);
    std::fflush(stdout);
}

// Live bytes through the library's hook (the bench is single-threaded).
struct Bytes {
    long long live = 0;
    static void *alloc(void *u, size_t n) {
        size_t *p = static_cast<size_t *>(std::malloc(n + 16));
        if (!p) return nullptr;
        *p = n;
        static_cast<Bytes *>(u)->live += (long long)n;
        return p + 2;
    }
    static void release(void *u, void *q) {
        if (!q) return;
        size_t *p = static_cast<size_t *>(q) - 2;
        static_cast<Bytes *>(u)->live -= (long long)*p;
        std::free(p);
    }
};

void timing(bool quick) {
    // a swirled blob, sampled finely enough for about 10,000 dense vertices
    Rng g(2);
    Pair p = swirled_blob(g);
    const double spacing = 2.3;
    std::vector<double> build_ms, setup_ms;
    morph_map *m = nullptr;
    for (int r = 0; r < (quick ? 2 : 5); ++r) {
        morph_map_destroy(m);
        double t0 = now_ms();
        if (build(p, &m, spacing) < 0) {
            std::printf("bench name=path_timing error=1\n");
            return;
        }
        build_ms.push_back(now_ms() - t0);
        t0 = now_ms();
        morph_map_positions_at(m, 0.5, MORPH_PATH_RIGID, nullptr, 0, nullptr);
        setup_ms.push_back(now_ms() - t0);
    }
    int nv = dense_vertices(m);
    std::vector<double> xy(2 * (size_t)nv), lin, rig;
    for (int rep = 0; rep < (quick ? 1 : 3); ++rep)
        for (int k = 1; k < 64; ++k) {
            double t = k / 64.0, t0 = now_ms();
            morph_map_positions_at(m, t, MORPH_PATH_LINEAR, xy.data(), nv, nullptr);
            lin.push_back(now_ms() - t0);
            t0 = now_ms();
            morph_map_positions_at(m, t, MORPH_PATH_RIGID, xy.data(), nv, nullptr);
            rig.push_back(now_ms() - t0);
        }
    // the set-up is the first rigid query less an ordinary one
    for (double &s : setup_ms) s -= median(rig);
    // what the set-up holds, against what the map holds
    Bytes bytes;
    morph_allocator hook = {&Bytes::alloc, &Bytes::release, &bytes};
    morph_map *counted = nullptr;
    long long map_bytes = 0, setup_bytes = 0;
    if (build(p, &counted, spacing, &hook) >= 0) {
        map_bytes = bytes.live;
        morph_map_positions_at(counted, 0.5, MORPH_PATH_RIGID, nullptr, 0, nullptr);
        setup_bytes = bytes.live - map_bytes;
        morph_map_destroy(counted);
    }
    line("path_map_build", nv, build_ms);
    char mem[128];
    std::snprintf(mem, sizeof mem, "setup_bytes=%lld map_bytes=%lld bytes_per_vertex=%.0f", setup_bytes, map_bytes,
                  nv ? (double)setup_bytes / nv : 0.0);
    line("path_rigid_setup", nv, setup_ms, mem);
    line("path_positions_linear", nv, lin);
    char extra[96];
    std::snprintf(extra, sizeof extra, "more_than_linear_ms=%.4g", median(rig) - median(lin));
    line("path_positions_rigid", nv, rig, extra);
    const int W = 1024, H = 1024;
    std::vector<unsigned char> src = gradient(W, H), out((size_t)W * H * 4);
    morph_image is{src.data(), W, H, 0, 4}, io{out.data(), W, H, 0, 4};
    morph_workspace *ws = nullptr;
    morph_workspace_create(nullptr, &ws);
    for (int path = 0; path < 2; ++path) {
        std::vector<double> f;
        for (int k = 0; k < (quick ? 5 : 15); ++k) {
            morph_render_options o{};
            o.t = o.w = (k + 0.5) / (quick ? 5 : 15);
            o.path = (morph_path)path;
            o.workspace = ws;
            double t0 = now_ms();
            morph_render_frame(m, &is, &is, &io, &o);
            f.push_back(now_ms() - t0);
        }
        line(path ? "path_frame_rigid_1024" : "path_frame_linear_1024", nv, f);
    }
    morph_workspace_destroy(ws);
    morph_map_destroy(m);
}

}  // namespace

int main() {
    bool quick = std::getenv("MORPH_BENCH_QUICK") != nullptr;
    double t0 = now_ms();
    std::printf("# morph %d path bench\n", morph_version());
    timing(quick);
    bars();
    corpus(quick ? 20 : 60);
    std::printf("bench name=path_total size=0 median_ms=%.0f min_ms=0 reps=1\n", now_ms() - t0);
    return 0;
}
