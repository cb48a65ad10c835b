// morph smoothing benchmark: one machine-readable line per figure,
//   bench name=smooth_<set> pairs=<n> crease_p95_off=<median> crease_p95_on=<median> ...
// over a generated corpus (seeded, the same every run) of valid pairs: blobs with strokes and
// points under strong warps (a similarity plus a smooth displacement whose largest move is
// 35-70 px, rotations up to 40 degrees), gentle warps (largest move 4-15 px, up to 10 degrees),
// and exact similarities and affine targets (every given point a sample). Each pair is built with smoothing off (the paper's
// map) and on (the default); the figures are medians over the pairs, plus the worst inverted
// count and feature error. Then build times off/on (medians of repeated builds) at about 500
// and about 10k dense vertices: name=smooth_time.
//
// Environment: MORPH_BENCH_QUICK=1 takes fewer pairs.
#include "morph.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <vector>

#include "../tests/fold_pairs.h"

namespace {

using namespace fold_pairs;

int g_iterations = 0; // MORPH_BENCH_SMOOTH_ITERATIONS: the smoothing budget (0 = the library's default)

double now_ms() {
    using namespace std::chrono;
    return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// A blob with features, its target given by f; empty when the pair is not valid.
Pair blob_pair(Rng &g, const std::function<V(V)> &f) {
    Blob b = random_blob(g);
    Poly o = blob_outline(g, b);
    Pair p;
    p.add(MORPH_BOUNDARY, o, {});
    blob_features(g, b, o, p);
    p = apply(p, f);
    std::string why;
    if (!valid_pair(p, &why)) return Pair();
    return p;
}

double largest_move(const Pair &p) {
    double m = 0;
    for (const Con &c : p.c)
        for (size_t i = 0; i < c.src.size(); ++i) m = std::max(m, dist(c.src[i], c.dst[i]));
    return m;
}

// Set `kind`: 0 strong, 1 gentle, 2 similarity, 3 affine.
Pair make_pair(uint64_t seed, int kind) {
    for (int attempt = 0; attempt < 200; ++attempt) {
        Rng g(seed * 1000 + attempt);
        Rng h(seed * 7777 + attempt);
        V c{256, 256};
        Pair p;
        if (kind == 0 || kind == 1) {
            std::vector<Wave> w = random_waves(h, kind == 0 ? h.range(0.35, 0.8) : h.range(0.05, 0.15));
            double th = kind == 0 ? h.range(-0.7, 0.7) : h.range(-0.17, 0.17), s = h.range(0.9, 1.1);
            // the rotation's move is not the warp's: the displacement is measured without it
            Pair q = blob_pair(g, [&](V x) { return displace(x, w); });
            if (q.c.empty()) continue;
            double mv = largest_move(q);
            if (kind == 0 && (mv < 35 || mv > 70)) continue;
            if (kind == 1 && (mv < 4 || mv > 15)) continue;
            p = blob_pair(g = Rng(seed * 1000 + attempt), [&](V x) { return sim(displace(x, w), c, th, s, {0, 0}); });
        } else if (kind == 2) {
            double th = h.range(-1, 1), s = h.range(0.7, 1.4), dx = h.range(-5, 5);
            p = blob_pair(g, [&](V x) { return sim(x, c, th, s, {dx, 3}); });
        } else {
            double a = 1 + 0.4 * h.range(-1, 1), b = 0.5 * h.range(-1, 1), cc = 0.5 * h.range(-1, 1), d = 1 + 0.4 * h.range(-1, 1);
            if (a * d - b * cc < 0.3) continue;
            p = blob_pair(g, [&](V x) { return V{256 + a * (x.x - 256) + b * (x.y - 256), 256 + cc * (x.x - 256) + d * (x.y - 256)}; });
        }
        if (p.c.empty()) continue;
        // exact targets: the given points are the samples, so the patches' map is the target's
        if (kind >= 2)
            for (Con &k : p.c) k.opt.exact = 1;
        return p;
    }
    return Pair();
}

struct Row {
    double crease_off, crease_on, conf_off, conf_on, ms_off, ms_on, sd_off, sd_on;
    int iterations, inverted;
    double feature_error;
};

bool run_pair(const Pair &p, double spacing, Row &r) {
    for (int on = 0; on < 2; ++on) {
        morph_map_options o{};
        o.spacing = spacing;
        o.smooth = on;
        o.smooth_iterations = g_iterations;
        MapH m;
        morph_diagnostic d;
        double t0 = now_ms();
        morph_status st = build(p, &o, m, &d);
        double ms = now_ms() - t0;
        if (st != MORPH_OK) return false;
        morph_map_info I;
        morph_map_get_info(m.m, &I);
        (on ? r.crease_on : r.crease_off) = I.crease_p95;
        (on ? r.conf_on : r.conf_off) = I.conformal_max;
        (on ? r.ms_on : r.ms_off) = ms;
        (on ? r.sd_on : r.sd_off) = I.symmetric_dirichlet;
        if (on) {
            r.iterations = I.smooth_iterations;
            r.inverted = I.inverted_dense;
            r.feature_error = I.max_feature_error;
        }
    }
    return true;
}

void corpus(const char *name, int kind, int pairs) {
    std::vector<double> co, cn, fo, fn, so, sn, its, ratio;
    int inverted = 0, failed = 0;
    double fe = 0, cmax_on = 0;
    for (int i = 0; i < pairs; ++i) {
        Pair p = make_pair(1 + i + 100 * kind, kind);
        Row r{};
        if (p.c.empty() || !run_pair(p, 8, r)) {
            failed++;
            continue;
        }
        co.push_back(r.crease_off), cn.push_back(r.crease_on), fo.push_back(r.conf_off), fn.push_back(r.conf_on);
        so.push_back(r.sd_off), sn.push_back(r.sd_on), its.push_back(r.iterations), ratio.push_back(r.ms_on / r.ms_off);
        inverted += r.inverted;
        fe = std::max(fe, r.feature_error);
        cmax_on = std::max(cmax_on, r.crease_on);
    }
    std::printf("bench name=smooth_%s pairs=%zu failed=%d crease_p95_off=%.4g crease_p95_on=%.4g crease_p95_on_worst=%.4g "
                "conformal_max_off=%.4g conformal_max_on=%.4g symmetric_dirichlet_off=%.5g symmetric_dirichlet_on=%.5g "
                "iterations=%.0f build_ratio=%.3g inverted=%d max_feature_error=%.3g\n",
                name, co.size(), failed, median(co), median(cn), cmax_on, median(fo), median(fn), median(so), median(sn),
                median(its), median(ratio), inverted, fe);
    std::fflush(stdout);
}

// Peak live bytes of a build, through the allocator hook.
struct Peak {
    size_t live = 0, peak = 0;
    static void *alloc_fn(void *u, size_t n) {
        Peak *p = static_cast<Peak *>(u);
        size_t *b = static_cast<size_t *>(std::malloc(n + 16));
        if (!b) return nullptr;
        b[0] = n;
        p->live += n;
        p->peak = std::max(p->peak, p->live);
        return b + 2;
    }
    static void free_fn(void *u, void *q) {
        if (!q) return;
        size_t *b = static_cast<size_t *>(q) - 2;
        static_cast<Peak *>(u)->live -= b[0];
        std::free(b);
    }
};

// Build times off and on for one strong pair at a spacing that gives about `target` dense vertices.
void timing(double spacing, int reps) {
    Pair p = make_pair(3, 0);
    std::vector<double> off, on;
    int nv = 0, its = 0;
    double sm = 0;
    for (int k = 0; k < reps; ++k)
        for (int s = 0; s < 2; ++s) {
            morph_map_options o{};
            o.spacing = spacing;
            o.smooth = s;
            o.smooth_iterations = g_iterations;
            MapH m;
            morph_diagnostic d;
            double t0 = now_ms();
            if (build(p, &o, m, &d) != MORPH_OK) {
                std::printf("bench name=smooth_time error=\"%s\"\n", d.message);
                return;
            }
            (s ? on : off).push_back(now_ms() - t0);
            morph_map_info I;
            morph_map_get_info(m.m, &I);
            nv = I.num_dense_vertices[0];
            if (s) its = I.smooth_iterations, sm = I.smooth_ms;
        }
    size_t peak[2];
    for (int s = 0; s < 2; ++s) {
        Peak pk;
        morph_allocator al{&Peak::alloc_fn, &Peak::free_fn, &pk};
        morph_map_options o{};
        o.spacing = spacing;
        o.smooth = s;
        o.smooth_iterations = g_iterations;
        o.allocator = &al;
        MapH m;
        morph_diagnostic d;
        build(p, &o, m, &d);
        peak[s] = pk.peak;
    }
    std::printf("bench name=smooth_time size=%d off_median_ms=%.4g on_median_ms=%.4g ratio=%.3g smooth_ms=%.4g iterations=%d reps=%d "
                "peak_mb_off=%.3g peak_mb_on=%.3g peak_ratio=%.3g\n",
                nv, median(off), median(on), median(on) / median(off), sm, its, reps, peak[0] / 1048576.0, peak[1] / 1048576.0,
                (double)peak[1] / (double)peak[0]);
    std::fflush(stdout);
}

}  // namespace

int main() {
    bool quick = std::getenv("MORPH_BENCH_QUICK") != nullptr;
    int n = quick ? 8 : 32;
    if (const char *e = std::getenv("MORPH_BENCH_SMOOTH_ITERATIONS")) g_iterations = std::atoi(e);
    std::printf("# morph %d smoothing bench: medians over generated pairs, smoothing off (the paper's map) and on\n", morph_version());
    corpus("strong", 0, n);
    corpus("gentle", 1, n);
    corpus("similarity", 2, quick ? 4 : 8);
    corpus("affine", 3, quick ? 4 : 8);
    timing(14, quick ? 5 : 11);
    timing(2.4, quick ? 3 : 7);
    return 0;
}
