// morph benchmarks: one machine-readable line per figure,
//   bench name=<name> size=<n> median_ms=<x> min_ms=<y> reps=<k> ns_per_item=<z> [key=value ...]
// Figures: Delaunay and boundary-constrained CDT of uniform random points (the inputs of
// ../shared/peers: mt19937_64 seed 12345), Delaunay refinement of the 5-pointed star, map builds
// from ~500 to ~1M dense vertices with per-stage times, a 1024x1024 RGBA morph frame on 1 and 2
// threads, a 1024x1024 deformation with inpainting, the fold-over repair on the test corpus, and
// tracing a 1024x1024 alpha channel and the traced zero-input pipeline against its build alone.
// Memory figures come from a counting allocator passed through the library's hook (peak and held
// live bytes). peer_* keys quote the
// CGAL/OpenCV figures measured on this machine (../shared/peers/RESULTS.md, default allocator).
//
// Environment: MORPH_BENCH_QUICK=1 runs a fast subset; MORPH_BENCH_ONLY=dt,cdt,refine,map,harmonic,render,deform,repair,trace
// selects figures. A figure repeats while it has fewer than 5 reps (3 at 1M) or less than 0.3 s in
// total, and stops at 6 s once it has 3 reps. cpu_ms is the median process CPU time of the timed
// call (all threads): for single-threaded figures on a loaded machine it is the steadier number.
#include "morph.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <sys/resource.h>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "../tests/fold_pairs.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif
#if defined(__linux__)
#include <unistd.h>
#endif

namespace {

bool g_quick = false;
std::string g_only;
const char *g_suffix = ""; /* "_warmheap" or "_thp" for the other allocator modes */

bool wanted(const char *name) {
    if (g_only.empty()) return true;
    std::string list = "," + g_only + ",";
    return list.find("," + std::string(name) + ",") != std::string::npos;
}

double now_ms() {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Process CPU time: on this shared 2-core machine the wall time of a single-threaded call
// includes waiting for the core, the CPU time does not.
double cpu_now_ms() {
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}
double g_last_cpu_ms = 0;  // CPU time of the last timed region

struct Stats {
    double median = 0, min = 0, cpu_median = 0;
    int reps = 0;
};

// run() returns its own time in ms (so untimed setup can live inside it); between() runs
// untimed after each rep.
Stats measure(const std::function<double()> &run, const std::function<void()> &between, int min_reps) {
    std::vector<double> t, cpu;
    double total = 0;
    for (;;) {
        g_last_cpu_ms = 0;
        double ms = run();
        cpu.push_back(g_last_cpu_ms);
        between();
        t.push_back(ms);
        total += ms;
        int n = (int)t.size();
        if (n >= min_reps && total >= 300) break;
        if (n >= 3 && total >= 6000) break;
        if (total >= 15000) break;
        if (g_quick && n >= 3 && total >= 100) break;
    }
    std::vector<double> s = t;
    std::sort(s.begin(), s.end());
    Stats r;
    r.reps = (int)s.size();
    r.min = s.front();
    r.median = s.size() % 2 ? s[s.size() / 2] : 0.5 * (s[s.size() / 2 - 1] + s[s.size() / 2]);
    std::sort(cpu.begin(), cpu.end());
    r.cpu_median = cpu.size() % 2 ? cpu[cpu.size() / 2] : 0.5 * (cpu[cpu.size() / 2 - 1] + cpu[cpu.size() / 2]);
    return r;
}

double median_of(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Live and peak bytes of everything the library allocates through the hook.
struct PeakHook {
    size_t live = 0, peak = 0, calls = 0;
    static void *alloc(void *u, size_t n) {
        PeakHook *h = static_cast<PeakHook *>(u);
        size_t *p = static_cast<size_t *>(std::malloc(n + 16));
        if (!p) return nullptr;
        p[0] = n;
        h->live += n;
        h->calls++;
        if (h->live > h->peak) h->peak = h->live;
        return p + 2;
    }
    static void free(void *u, void *q) {
        if (!q) return;
        PeakHook *h = static_cast<PeakHook *>(u);
        size_t *p = static_cast<size_t *>(q) - 2;
        h->live -= p[0];
        std::free(p);
    }
    morph_allocator hook() { return morph_allocator{&PeakHook::alloc, &PeakHook::free, this}; }
    void reset() {
        peak = live;
        calls = 0;
    }
};

long minor_faults() {
    rusage u;
    getrusage(RUSAGE_SELF, &u);
    return u.ru_minflt;
}

long vm_hwm_kb() {
    FILE *f = std::fopen("/proc/self/status", "r");
    if (!f) return -1;
    char line[256];
    long kb = -1;
    while (std::fgets(line, sizeof line, f))
        if (std::strncmp(line, "VmHWM:", 6) == 0) kb = std::atol(line + 6);
    std::fclose(f);
    return kb;
}

void line(const char *name, long long size, const Stats &s, double ns_per_item, const std::string &extra) {
    std::printf("bench name=%s%s size=%lld median_ms=%.4g min_ms=%.4g reps=%d ns_per_item=%.4g cpu_ms=%.4g%s%s\n", name, g_suffix, size,
                s.median, s.min, s.reps, ns_per_item, s.cpu_median, extra.empty() ? "" : " ", extra.c_str());
    std::fflush(stdout);
}

std::string kv(const char *k, double v) {
    char b[96];
    std::snprintf(b, sizeof b, "%s=%.4g", k, v);
    return b;
}
std::string kvi(const char *k, long long v) {
    char b[96];
    std::snprintf(b, sizeof b, "%s=%lld", k, v);
    return b;
}
std::string join(std::initializer_list<std::string> parts) {
    std::string s;
    for (const std::string &p : parts)
        if (!p.empty()) s += (s.empty() ? "" : " ") + p;
    return s;
}

void fail(const char *what, morph_status st, const morph_diagnostic *d) {
    std::printf("bench name=%s error=%d message=\"%s\"\n", what, (int)st, d ? d->message : morph_status_string(st));
    std::fflush(stdout);
}

// ---------------------------------------------------------------------------------------------
// Triangulation inputs, as ../shared/peers/cdt_bench.cpp makes them.

double u01(std::mt19937_64 &g) { return (double)(g() >> 11) * (1.0 / 9007199254740992.0); }

std::vector<double> random_points(long long n) {
    std::mt19937_64 g(12345);
    std::vector<double> p((size_t)(2 * n));
    for (long long i = 0; i < n; ++i) {
        p[2 * (size_t)i] = u01(g);
        p[2 * (size_t)i + 1] = u01(g);
    }
    return p;
}

void append_polygon(std::vector<double> &p, std::vector<int> &segs, long long n) {
    long long m = std::llround(std::sqrt((double)n)) * 4;
    for (long long i = 0; i < m; ++i) {
        double t = 2 * M_PI * (double)i / (double)m, r = 0.35 * (1.0 + 0.1 * std::sin(7 * t));
        p.push_back(0.5 + r * std::cos(t));
        p.push_back(0.5 + r * std::sin(t));
        segs.push_back((int)(n + i));
        segs.push_back((int)(n + (i + 1) % m));
    }
}

struct TriResult {
    morph_status st = MORPH_ERR_INTERNAL;
    morph_cdt_info info{};
};

TriResult triangulate_once(const std::vector<double> &pts, const std::vector<int> &segs, const morph_cdt_options &o,
                           double *ms) {
    morph_cdt_input in{};
    in.points = pts.data();
    in.num_points = (int)(pts.size() / 2);
    in.segments = segs.empty() ? nullptr : segs.data();
    in.num_segments = (int)(segs.size() / 2);
    morph_cdt *c = nullptr;
    morph_diagnostic d{};
    double t0 = now_ms(), c0 = cpu_now_ms();
    TriResult r;
    r.st = morph_triangulate(&in, &o, &c, &d);
    if (ms) *ms = now_ms() - t0;
    g_last_cpu_ms = cpu_now_ms() - c0;
    if (r.st >= 0) morph_cdt_get_info(c, &r.info);
    else
        fail("triangulate", r.st, &d);
    morph_cdt_destroy(c);
    return r;
}

// Peak and held hook bytes of one (untimed) run, per output vertex.
void cdt_memory(const std::vector<double> &pts, const std::vector<int> &segs, morph_cdt_options o, double *peak_bpv,
                double *held_bpv) {
    PeakHook h;
    morph_allocator a = h.hook();
    o.allocator = &a;
    morph_cdt_input in{};
    in.points = pts.data();
    in.num_points = (int)(pts.size() / 2);
    in.segments = segs.empty() ? nullptr : segs.data();
    in.num_segments = (int)(segs.size() / 2);
    morph_cdt *c = nullptr;
    *peak_bpv = *held_bpv = -1;
    if (morph_triangulate(&in, &o, &c, nullptr) < 0) return;
    morph_cdt_info i{};
    morph_cdt_get_info(c, &i);
    *peak_bpv = (double)h.peak / i.num_vertices;
    *held_bpv = (double)h.live / i.num_vertices;
    morph_cdt_destroy(c);
}

void bench_triangulation(bool constrained) {
    const long long sizes[] = {1000, 10000, 100000, 1000000};
    const double peer_dt[] = {0.227, 7.45, 85.7, 950}, peer_cdt[] = {0.471, 9.10, 99.8, 1116};
    for (int k = 0; k < 4; ++k) {
        long long n = sizes[k];
        if (g_quick && n > 10000) break;
        std::vector<double> pts = random_points(n);
        std::vector<int> segs;
        if (constrained) append_polygon(pts, segs, n);
        morph_cdt_options o{};
        o.region = MORPH_REGION_HULL;  // as CGAL keeps it: the whole hull
        TriResult last;
        Stats s = measure(
            [&] {
                double ms = 0;
                last = triangulate_once(pts, segs, o, &ms);
                return ms;
            },
            [] {}, n >= 1000000 ? 3 : 5);
        if (last.st < 0) return;
        double peak = 0, held = 0;
        cdt_memory(pts, segs, o, &peak, &held);
        line(constrained ? "cdt" : "dt", n, s, s.median * 1e6 / (double)n,
             join({kvi("vertices", last.info.num_vertices), kvi("triangles", last.info.num_triangles),
                   constrained ? kvi("constraint_vertices", (long long)segs.size() / 2) : "",
                   kv("peak_bytes_per_vertex", peak), kv("held_bytes_per_vertex", held),
                   kv("peer_cgal_ms", constrained ? peer_cdt[k] : peer_dt[k]),
                   constrained ? kv("peer_cgal_bytes_per_vertex", 165.0 * 1048576 / 1004000) : ""}));
    }
}

// ---------------------------------------------------------------------------------------------
// Refinement of the star of ../shared/peers/mesh_bench.cpp.

std::vector<double> star() {
    const int corners = 10, per_side = 20;
    std::vector<double> c, p;
    for (int i = 0; i < corners; ++i) {
        double t = M_PI / 2 + 2 * M_PI * i / corners, r = (i % 2 == 0) ? 1.0 : 0.45;
        c.push_back(r * std::cos(t));
        c.push_back(r * std::sin(t));
    }
    for (int i = 0; i < corners; ++i) {
        int j = (i + 1) % corners;
        for (int k = 0; k < per_side; ++k) {
            double s = (double)k / per_side;
            p.push_back(c[2 * i] + s * (c[2 * j] - c[2 * i]));
            p.push_back(c[2 * i + 1] + s * (c[2 * j + 1] - c[2 * i + 1]));
        }
    }
    return p;
}

void bench_refine() {
    std::vector<double> pts = star();
    std::vector<int> segs;
    int nb = (int)(pts.size() / 2);
    for (int i = 0; i < nb; ++i) {
        segs.push_back(i);
        segs.push_back((i + 1) % nb);
    }
    morph_cdt_options o{};
    o.refine = 1;
    o.min_angle_deg = 20.7;  // CGAL's B = 0.125
    // vertices ~ c / max_area: c from one calibration run at ~10k.
    o.max_area = 1.3225 / 10000 * 1.0;
    double ms = 0;
    TriResult cal = triangulate_once(pts, segs, o, &ms);
    if (cal.st < 0) return;
    double c = cal.info.num_vertices * o.max_area;
    const long long targets[] = {1000, 10000, 100000, 1000000};
    const double peer_us[] = {2.10, 2.68, 4.31, 11.9};
    for (int k = 0; k < 4; ++k) {
        long long target = targets[k];
        if (g_quick && target > 10000) break;
        o.max_area = c / (double)target;
        o.max_steiner = (int)std::min<long long>(4 * target + 100000, 100000000);
        TriResult last;
        Stats s = measure(
            [&] {
                double t = 0;
                last = triangulate_once(pts, segs, o, &t);
                return t;
            },
            [] {}, target >= 1000000 ? 3 : 5);
        if (last.st < 0) return;
        double peak = 0, held = 0;
        if (target <= 100000 || !g_quick) cdt_memory(pts, segs, o, &peak, &held);
        double us_per_vertex = s.median * 1e3 / last.info.num_vertices;
        line("refine", target, s, us_per_vertex * 1e3,
             join({kvi("vertices", last.info.num_vertices), kvi("triangles", last.info.num_triangles),
                   kv("us_per_vertex", us_per_vertex), kv("min_angle_deg", last.info.min_angle_deg),
                   kv("max_area", o.max_area), kvi("status", last.st), kvi("unrefined_small_angle", last.info.num_unrefined_small_angle),
                   kv("peak_bytes_per_vertex", peak), kv("peer_cgal_us_per_vertex", peer_us[k])}));
    }
}

// ---------------------------------------------------------------------------------------------
// Maps: a blob outline with strokes, a point and a loop, in a 1024x1024 frame. The target is an
// affine image of the source (stretched, sheared, moved): every coarse triangle keeps its
// orientation, so the figures time the pipeline, not the fold-over repair.

void blob_shape(morph_shape *s, bool target, double cx, double cy, double R) {
    auto map = [&](double x, double y, double *o) {
        if (!target) {
            o[0] = x;
            o[1] = y;
            return;
        }
        double dx = x - cx, dy = y - cy;
        o[0] = cx + 12 + 1.08 * dx + 0.10 * dy;
        o[1] = cy - 8 + 0.05 * dx + 0.93 * dy;
    };
    auto add = [&](morph_kind kind, std::vector<double> p) {
        for (size_t i = 0; i < p.size(); i += 2) map(p[i], p[i + 1], &p[i]);
        morph_shape_add(s, kind, p.data(), (int)(p.size() / 2), nullptr, nullptr);
    };
    const int n = 96;
    std::vector<double> b;
    for (int i = 0; i < n; ++i) {
        double a = 2 * M_PI * i / n, r = R * (1 + 0.12 * std::sin(3 * a) + 0.05 * std::cos(2 * a));
        b.push_back(cx + r * std::cos(a));
        b.push_back(cy + r * std::sin(a));
    }
    add(MORPH_BOUNDARY, b);
    double k = R / 100;
    add(MORPH_STROKE, {cx - 50 * k, cy - 22 * k, cx, cy - 30 * k, cx + 50 * k, cy - 22 * k});
    add(MORPH_STROKE, {cx - 30 * k, cy + 42 * k, cx + 30 * k, cy + 40 * k});
    add(MORPH_STROKE, {cx + 55 * k, cy + 5 * k, cx + 66 * k, cy + 25 * k});
    add(MORPH_POINT, {cx + 10 * k, cy + 10 * k});
    std::vector<double> loop;
    for (int i = 0; i < 8; ++i) {
        double a = 2 * M_PI * i / 8;
        loop.push_back(cx - 42 * k + 12 * k * std::cos(a));
        loop.push_back(cy + 8 * k + 12 * k * std::sin(a));
    }
    add(MORPH_LOOP, loop);
}

struct Pair {
    morph_shape *src = nullptr, *dst = nullptr;
    Pair(double cx, double cy, double R) {
        morph_shape_create(nullptr, &src);
        morph_shape_create(nullptr, &dst);
        blob_shape(src, false, cx, cy, R);
        blob_shape(dst, true, cx, cy, R);
    }
    ~Pair() {
        morph_shape_destroy(src);
        morph_shape_destroy(dst);
    }
};

// A map's resolution: the sample spacing along the constraints and the dense area bound (0 =
// the library's default, spacing^2).
struct Res {
    double spacing, max_area;
};

morph_map *build_map(const Pair &p, Res r, morph_map_info *info, double *ms, const morph_allocator *a = nullptr,
                     morph_workspace *ws = nullptr) {
    morph_map_options o{};
    o.spacing = r.spacing;
    o.max_area = r.max_area;
    o.allocator = a;
    o.workspace = ws;
    morph_map *m = nullptr;
    morph_diagnostic d{};
    double t0 = now_ms(), c0 = cpu_now_ms();
    morph_status st = morph_map_build(p.src, p.dst, &o, &m, &d);
    if (ms) *ms = now_ms() - t0;
    g_last_cpu_ms = cpu_now_ms() - c0;
    if (st != MORPH_OK) {
        char what[96];
        std::snprintf(what, sizeof what, "map_build spacing_px=%.4g max_area=%.4g", r.spacing, r.max_area);
        fail(what, st, &d);
        return nullptr;
    }
    if (info) morph_map_get_info(m, info);
    return m;
}

// The resolution that gives about `target` dense source vertices. Small maps come from the
// spacing alone (vertices ~ 1/spacing^2); larger ones keep a 20 px spacing (fine sampling of
// long outlines makes sliver coarse triangles, which is not what these figures time) and
// lower the area bound (vertices ~ 1/max_area).
Res resolution_for(const Pair &p, long long target) {
    Res r = target <= 2000 ? Res{12, 0} : Res{20, 100};
    for (int it = 0; it < 4; ++it) {
        morph_map_info i{};
        morph_map *m = build_map(p, r, &i, nullptr);
        if (!m) return r;
        morph_map_destroy(m);
        double ratio = (double)i.num_dense_vertices[0] / (double)target;
        if (std::fabs(ratio - 1) < 0.1) break;
        if (target <= 2000)
            r.spacing *= std::sqrt(ratio);
        else
            r.max_area *= ratio;
        if (target >= 1000000 && it == 0) {
            // One cheap probe at 1/10 of the size, then extrapolate: a 1M probe costs a rep.
            break;
        }
    }
    return r;
}

void bench_map() {
    Pair p(512, 512, 380);
    // The paper's Table I sizes: "triangulation" is sampling, the coarse and the dense mesh;
    // "mapping" the patch maps, their solves and the composition.
    struct PaperRow {
        long long n;
        double tri_ms, map_ms;
    };
    for (PaperRow row : {PaperRow{208, 62, 70}, PaperRow{381, 73, 82}, PaperRow{486, 81, 98}}) {
        Res r = resolution_for(p, row.n);
        std::vector<double> tri, map;
        morph_map_info last{};
        Stats st = measure(
            [&] {
                morph_map_info i{};
                double ms = 0;
                morph_map *mm = build_map(p, r, &i, &ms);
                if (mm) {
                    tri.push_back(i.ms_sampling + i.ms_coarse + i.ms_dense);
                    map.push_back(i.ms_solve + i.ms_compose);
                    last = i;
                    morph_map_destroy(mm);
                }
                return ms;
            },
            [] {}, 31);
        if (tri.empty()) continue;
        line("table_i", row.n, st, st.median * 1e6 / (double)last.num_dense_vertices[0],
             join({kvi("dense_vertices_src", last.num_dense_vertices[0]), kv("ms_triangulation", median_of(tri)),
                   kv("ms_mapping", median_of(map)), kv("paper_triangulation_ms", row.tri_ms), kv("paper_mapping_ms", row.map_ms)}));
    }
    const long long targets[] = {500, 10000, 100000, 1000000};
    double ms_100k = 0, ms_10k = 0;
    Res r100k{20, 0}, r10k{20, 0};
    // The growth also from 10k builds made just before each 1M one: the machine's speed drifts
    // between the minutes of the two lines, and a ratio of the same minutes is steadier.
    std::vector<double> same_minutes;
    for (long long target : targets) {
        if (g_quick && target > 10000) break;
        if (target == 1000000 && ms_100k * 12 > 10000) {
            std::printf("bench name=map_build size=1000000 skipped=1 reason=\"100k took %.0f ms, 1M would exceed 10 s\"\n", ms_100k);
            continue;
        }
        Res r = target == 1000000 ? Res{20, r100k.max_area / 10} : resolution_for(p, target);
        if (target == 100000) r100k = r;
        if (target == 10000) r10k = r;
        std::vector<morph_map_info> infos;
        Stats st = measure(
            [&] {
                double before = 0;
                if (target == 1000000 && r10k.max_area > 0) {
                    std::vector<double> t10;
                    for (int k = 0; k < 5; ++k) {
                        double ms10 = 0;
                        morph_map *m10 = build_map(p, r10k, nullptr, &ms10);
                        if (m10) {
                            t10.push_back(ms10);
                            morph_map_destroy(m10);
                        }
                    }
                    if (!t10.empty()) before = median_of(t10);
                }
                morph_map_info i{};
                double ms = 0;
                morph_map *mm = build_map(p, r, &i, &ms);
                if (mm && before > 0) same_minutes.push_back(ms / before);
                if (mm) {
                    infos.push_back(i);
                    morph_map_destroy(mm);
                }
                return ms;
            },
            [] {}, target >= 1000000 ? 3 : 5);
        if (infos.empty()) continue;
        if (target == 100000) ms_100k = st.median;
        if (target == 10000) ms_10k = st.median;
        std::vector<double> samp, coarse, dense, solve, comp;
        for (const morph_map_info &i : infos) {
            samp.push_back(i.ms_sampling);
            coarse.push_back(i.ms_coarse);
            dense.push_back(i.ms_dense);
            solve.push_back(i.ms_solve);
            comp.push_back(i.ms_compose);
        }
        const morph_map_info &i = infos.back();
        PeakHook h;
        double peak_bpv = -1;
        if (target <= 100000) {
            morph_allocator a = h.hook();
            morph_map *mm = build_map(p, r, nullptr, nullptr, &a);
            if (mm) {
                peak_bpv = (double)h.peak / (i.num_dense_vertices[0] + i.num_dense_vertices[1]);
                morph_map_destroy(mm);
            }
        }
        long long nv = i.num_dense_vertices[0];
        const char *goal = target <= 500 ? "1" : target <= 10000 ? "20" : target >= 1000000 ? "3000" : "";
        line("map_build", target, st, st.median * 1e6 / (double)nv,
             join({kvi("dense_vertices_src", nv), kvi("dense_vertices_dst", i.num_dense_vertices[1]), kv("spacing_px", r.spacing),
                   kv("max_area_px2", r.max_area), kvi("samples", i.num_samples), kvi("patches", i.num_patches),
                   kv("ms_sampling", median_of(samp)), kv("ms_coarse", median_of(coarse)), kv("ms_dense", median_of(dense)),
                   kv("ms_solve", median_of(solve)), kv("ms_compose", median_of(comp)), kvi("cg_iterations", i.cg_iterations),
                   kv("bytes_per_dense_vertex", (double)i.bytes / (double)(i.num_dense_vertices[0] + i.num_dense_vertices[1])),
                   peak_bpv >= 0 ? kv("peak_bytes_per_dense_vertex", peak_bpv) : "", kv("conformal_mean", i.conformal_mean),
                   kv("max_feature_error_px", i.max_feature_error),
                   target == 1000000 && ms_10k > 0 ? kv("growth_from_10k", st.median / ms_10k) : "",
                   target == 1000000 && !same_minutes.empty() ? kv("growth_same_minutes", median_of(same_minutes)) : "",
                   *goal ? std::string("goal_ms=") + goal : ""}));
    }
}

// The same builds with a workspace (glibc's defaults): each map is recycled into it and the next
// build takes its blocks, as a tool that rebuilds on every drag of a stroke does. One untimed
// build first warms the workspace.
void bench_map_workspace() {
    Pair p(512, 512, 420);
    const Res r100k = resolution_for(p, 100000);
    double ms_10k = 0;
    for (long long target : {500LL, 10000LL, 1000000LL}) {
        if (g_quick && target > 10000) break;
        Res r = target == 1000000 ? Res{20, r100k.max_area / 10} : resolution_for(p, target);
        morph_workspace *ws = nullptr;
        if (morph_workspace_create(nullptr, &ws) != MORPH_OK) return;
        morph_workspace_recycle(ws, build_map(p, r, nullptr, nullptr, nullptr, ws));
        morph_map_info info{};
        Stats st = measure(
            [&] {
                double ms = 0;
                morph_map *mm = build_map(p, r, &info, &ms, nullptr, ws);
                if (mm) morph_workspace_recycle(ws, mm);
                return ms;
            },
            [] {}, target >= 1000000 ? 3 : 5);
        morph_workspace_destroy(ws);
        if (target == 10000) ms_10k = st.median;
        const char *goal = target <= 500 ? "1" : target <= 10000 ? "20" : "3000";
        line("map_build_workspace", target, st, st.median * 1e6 / (double)info.num_dense_vertices[0],
             join({kvi("dense_vertices_src", info.num_dense_vertices[0]), kv("ms_dense", info.ms_dense), kv("ms_compose", info.ms_compose),
                   target == 1000000 && ms_10k > 0 ? kv("growth_from_10k", st.median / ms_10k) : "", std::string("goal_ms=") + goal}));
    }
}

// ---------------------------------------------------------------------------------------------
// Rendering and deformation at 1024x1024.

std::vector<unsigned char> photo_like(int w, int h, unsigned seed) {
    // Smooth shading, edges and fine texture, so sampling does real work on every channel.
    std::vector<unsigned char> v((size_t)w * h * 4);
    std::mt19937 g(seed);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            unsigned char *p = &v[((size_t)y * w + x) * 4];
            int edge = ((x / 64 + y / 48) & 1) * 40;
            p[0] = (unsigned char)((x * 255 / w + edge + (g() & 15)) & 255);
            p[1] = (unsigned char)((y * 255 / h + (g() & 15)) & 255);
            p[2] = (unsigned char)(((x + y) * 200 / (w + h) + edge) & 255);
            p[3] = 255;
        }
    return v;
}

void bench_render() {
    const int W = 1024, H = 1024;
    Pair p(512, 512, 420);
    morph_map_info info{};
    morph_map *m = build_map(p, resolution_for(p, 10000), &info, nullptr);
    if (!m) return;
    // the same pair in the disk mode, whose patches are harmonic: its frames draw the dense mesh
    // (the direct mode's triangular patches are one affine map each, drawn as one triangle)
    morph_map *md = nullptr;
    morph_map_info info_disk{};
    {
        Res res = resolution_for(p, 10000);
        morph_map_options o{};
        o.spacing = res.spacing;
        o.max_area = res.max_area;
        o.mode = MORPH_MAP_DISK;
        morph_diagnostic d{};
        morph_status st = morph_map_build(p.src, p.dst, &o, &md, &d);
        if (st != MORPH_OK) fail("render_disk map", st, &d);
        else morph_map_get_info(md, &info_disk);
    }
    std::vector<unsigned char> a = photo_like(W, H, 1), b = photo_like(W, H, 2), out((size_t)W * H * 4, 1);
    morph_image ia{a.data(), W, H, 0, 4}, ib{b.data(), W, H, 0, 4}, io{out.data(), W, H, 0, 4};
    double mpix = (double)W * H / 1e6;
    double single = 0;
    struct Variant {
        const char *name;
        int threads;
        morph_quality q;
        bool workspace;
        bool disk;
    };
    morph_workspace *ws = nullptr;
    morph_workspace_create(nullptr, &ws);
    for (Variant v : {Variant{"render", 1, MORPH_QUALITY_FAST, false, false}, Variant{"render", 2, MORPH_QUALITY_FAST, false, false},
                      Variant{"render_workspace", 1, MORPH_QUALITY_FAST, true, false}, Variant{"render_high", 1, MORPH_QUALITY_HIGH, false, false},
                      Variant{"render_disk", 1, MORPH_QUALITY_FAST, false, true}, Variant{"render_disk", 2, MORPH_QUALITY_FAST, false, true}}) {
        const morph_map *map = v.disk ? md : m;
        const morph_map_info &mi = v.disk ? info_disk : info;
        if (!map) continue;
        morph_render_options o{};
        o.t = 0.5;
        o.w = 0.5;
        o.threads = v.threads;
        o.quality = v.q;
        o.workspace = v.workspace ? ws : nullptr;
        long faults0 = minor_faults(), calls = 0;
        morph_status st = MORPH_OK;
        // The output buffer is allocated and touched once, outside the timing: a fresh 4 MiB
        // buffer per frame costs ~9 ms of page faults on this machine.
        Stats r = measure(
            [&] {
                double t0 = now_ms(), c0 = cpu_now_ms();
                st = morph_render_frame(map, &ia, &ib, &io, &o);
                g_last_cpu_ms = cpu_now_ms() - c0;
                calls++;
                return now_ms() - t0;
            },
            [] {}, g_quick ? 5 : 20);
        double faults = calls > 0 ? (double)(minor_faults() - faults0) / (double)calls : 0;
        if (st != MORPH_OK) {
            fail(v.name, st, nullptr);
            break;
        }
        if (v.threads == 1 && v.q == MORPH_QUALITY_FAST) single = r.median;
        line(v.name, (long long)W * H, r, r.median * 1e6 / ((double)W * H),
             join({kvi("threads", v.threads), kv("mpixel_per_s", mpix / (r.median / 1000)), kvi("map_dense_vertices", mi.num_dense_vertices[0]),
                   kvi("frame_triangles", mi.num_frame_triangles),
                   v.threads == 2 && single > 0 ? kv("speedup", single / r.median) : "", kv("peer_opencv_remap_ms", 3.47),
                   kv("peer_opencv_warpaffine_morph_ms", 22.2), kv("inverted_at_t", morph_map_inverted_at(map, 0.5)),
                   kv("page_faults_per_frame", faults)}));
    }
    morph_workspace_destroy(ws);
    morph_map_destroy(md);
    morph_map_destroy(m);
}

void bench_deform() {
    const int W = 1024, H = 1024;
    // The edit: the blob moves right and shrinks, leaving a vacated crescent to inpaint.
    morph_shape *src = nullptr, *dst = nullptr;
    morph_shape_create(nullptr, &src);
    morph_shape_create(nullptr, &dst);
    std::vector<double> bs, bd;
    for (int i = 0; i < 64; ++i) {
        double a = 2 * M_PI * i / 64, r = 260 * (1 + 0.1 * std::sin(3 * a));
        bs.push_back(480 + r * std::cos(a));
        bs.push_back(512 + r * std::sin(a));
        bd.push_back(560 + 0.85 * r * std::cos(a));
        bd.push_back(500 + 0.85 * r * std::sin(a));
    }
    morph_shape_add(src, MORPH_BOUNDARY, bs.data(), 64, nullptr, nullptr);
    morph_shape_add(dst, MORPH_BOUNDARY, bd.data(), 64, nullptr, nullptr);
    double ss[] = {400, 500, 560, 520}, sd[] = {500, 490, 630, 505};
    morph_shape_add(src, MORPH_STROKE, ss, 2, nullptr, nullptr);
    morph_shape_add(dst, MORPH_STROKE, sd, 2, nullptr, nullptr);
    morph_map_options mo{};
    mo.spacing = 10;
    morph_map *m = nullptr;
    morph_diagnostic d{};
    morph_status st = morph_map_build(src, dst, &mo, &m, &d);
    if (st != MORPH_OK) {
        fail("deform", st, &d);
        morph_shape_destroy(src);
        morph_shape_destroy(dst);
        return;
    }
    morph_map_info info{};
    morph_map_get_info(m, &info);
    std::vector<unsigned char> img = photo_like(W, H, 3), out((size_t)W * H * 4, 1);
    morph_image ii{img.data(), W, H, 0, 4}, io{out.data(), W, H, 0, 4};
    morph_workspace *ws = nullptr;
    morph_workspace_create(nullptr, &ws);
    for (int variant = 0; variant < 3; variant++) {
        const int threads = variant == 1 ? 2 : 1;
        morph_render_options o{};
        o.t = 1;
        o.threads = threads;
        o.workspace = variant == 2 ? ws : nullptr; // the scratch (an image-sized layer among it) kept between calls
        std::vector<double> inpaint;
        long faults0 = minor_faults(), calls = 0;
        Stats r = measure(
            [&] {
                double ms_in = 0, t0 = now_ms(), c0 = cpu_now_ms();
                st = morph_render_deform(m, &ii, &io, MORPH_FILL_INPAINT, &o, &ms_in);
                double t = now_ms() - t0;
                g_last_cpu_ms = cpu_now_ms() - c0;
                inpaint.push_back(ms_in);
                calls++;
                return t;
            },
            [] {}, 5);
        if (st != MORPH_OK) {
            fail("deform", st, nullptr);
            break;
        }
        line(variant == 2 ? "deform_workspace" : "deform", (long long)W * H, r, r.median * 1e6 / ((double)W * H),
             join({kvi("threads", threads), kv("ms_inpaint", median_of(inpaint)), kvi("map_dense_vertices", info.num_dense_vertices[0]),
                   kv("page_faults_per_call", calls > 0 ? (double)(minor_faults() - faults0) / (double)calls : 0)}));
    }
    morph_workspace_destroy(ws);
    morph_map_destroy(m);
    morph_shape_destroy(src);
    morph_shape_destroy(dst);
}

// ---------------------------------------------------------------------------------------------
// Fold-over repair: the first folding pairs of the test corpus (tests/fold_pairs.h, seeds and
// spacings as in tests/test_repair.cpp). Per pair, the median of 3 builds with repair against
// the median of 3 builds of a map of the same size that needs none (the source shape mapped to
// itself); overhead_ratio = median(repair - plain) / median(plain), the bound being 1.

void bench_repair() {
    const int want = g_quick ? 20 : 60;
    std::vector<double> with, plain, over;
    int refused = 0, pairs = 0;
    double worst = 0;
    for (uint64_t seed = 1; pairs < want && seed < 2000; ++seed) {
        fold_pairs::Pair p = fold_pairs::generate(seed);
        std::string why;
        if (!fold_pairs::valid_pair(p, &why)) continue;
        const double spacings[] = {4, 6, 8};
        morph_map_options o{};
        o.spacing = spacings[seed % 3 == 2 ? 1 : (seed / 3) % 3];
        o.no_repair = 1;
        morph_diagnostic d;
        {
            fold_pairs::MapH m0;
            if (fold_pairs::build(p, &o, m0, &d) != MORPH_ERR_FOLDOVER) continue;
        }
        ++pairs;
        o.no_repair = 0;
        fold_pairs::Pair same = p;
        for (fold_pairs::Con &c : same.c) c.dst = c.src;
        std::vector<double> a, b;
        bool ok = true;
        for (int r = 0; r < 3; ++r) {
            fold_pairs::MapH m1, m2;
            double t0 = now_ms();
            ok = fold_pairs::build(p, &o, m1, &d) == MORPH_OK && ok;
            double t1 = now_ms();
            fold_pairs::build(same, &o, m2, &d);
            double t2 = now_ms();
            a.push_back(t1 - t0);
            b.push_back(t2 - t1);
        }
        if (!ok) ++refused;
        double ma = median_of(a), mb = median_of(b);
        with.push_back(ma);
        plain.push_back(mb);
        over.push_back(ma - mb);
        worst = std::max(worst, ma);
    }
    Stats st;
    st.median = median_of(with);
    st.min = *std::min_element(with.begin(), with.end());
    st.reps = 3;
    st.cpu_median = st.median;
    double mp = median_of(plain), mo = median_of(over);
    line("repair", pairs, st, st.median * 1e6, join({kv("plain_median_ms", mp), kv("overhead_median_ms", mo),
                                                   kv("overhead_ratio", mp > 0 ? mo / mp : 0), kv("worst_ms", worst),
                                                   kvi("not_repaired", refused)}));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// A single large patch: the inside of a circle loop, mapped onto an ellipse (a real solve: the
// arc-length rim of the ellipse is not the affine image of the circle's). The loop sits just
// inside the outline, so the thin ring around it adds few unknowns and the solve stage is this
// one patch's harmonic map (2 right-hand sides), the problem Eigen's SimplicialLDLT solved in
// ../shared/peers (factor + solve: about 9.5 ms at 10k unknowns, 350 ms at 100k).

void bench_harmonic() {
    const double cx = 512, cy = 512, R = 430, r = 420;
    auto outline = [&](double sx, double sy) {
        std::vector<double> xy;
        for (int i = 0; i < 256; ++i) {
            double a = 2 * M_PI * i / 256;
            xy.push_back(cx + sx * R * std::cos(a));
            xy.push_back(cy + sy * R * std::sin(a));
        }
        return xy;
    };
    morph_shape *src = nullptr, *dst = nullptr;
    morph_shape_create(nullptr, &src);
    morph_shape_create(nullptr, &dst);
    std::vector<double> bs = outline(1, 1), bd = outline(1.2, 0.85);
    morph_shape_add(src, MORPH_BOUNDARY, bs.data(), (int)bs.size() / 2, nullptr, nullptr);
    morph_shape_add(dst, MORPH_BOUNDARY, bd.data(), (int)bd.size() / 2, nullptr, nullptr);
    // the target loop: an ellipse given as points (a circle constraint stays a circle)
    std::vector<double> ls, ld;
    for (int i = 0; i < 512; ++i) {
        double a = 2 * M_PI * i / 512;
        ls.push_back(cx + r * std::cos(a));
        ls.push_back(cy + r * std::sin(a));
        ld.push_back(cx + 1.2 * r * std::cos(a));
        ld.push_back(cy + 0.85 * r * std::sin(a));
    }
    morph_shape_add(src, MORPH_LOOP, ls.data(), (int)ls.size() / 2, nullptr, nullptr);
    morph_shape_add(dst, MORPH_LOOP, ld.data(), (int)ld.size() / 2, nullptr, nullptr);
    const long long targets[] = {10000, 100000};
    // Eigen's SimplicialLDLT analyse + factorisation, and its whole harmonic map (assembly,
    // factorisation, two solves), in the allocator mode of the line (../shared/peers/RESULTS.md C)
    const bool warm = std::strcmp(g_suffix, "") != 0;
    const double peer_ldlt[] = {warm ? 9.02 : 9.46, warm ? 196.0 : 391.0};
    const double peer_whole[] = {warm ? 1.43 + 9.02 + 0.523 : 19.1 + 9.46 + 0.549, warm ? 28.1 + 196 + 14.7 : 252 + 391 + 16.2};
    for (int k = 0; k < 2; ++k) {
        if (g_quick && k > 0) break;
        // refinement leaves about 1.2 vertices per area bound: aim at `target` inside the loop
        double max_area = 0.83 * M_PI * r * r / (double)targets[k];
        morph_map_options o{};
        o.spacing = 8;
        o.max_area = max_area;
        morph_map_info info{};
        std::vector<double> solve, assembly; // the systems' solves alone, and their assembly
        Stats s = measure(
            [&] {
                morph_map *m = nullptr;
                morph_diagnostic d{};
                morph_status st = morph_map_build(src, dst, &o, &m, &d);
                if (st != MORPH_OK) {
                    fail("harmonic_solve", st, &d);
                    return 0.0;
                }
                morph_map_get_info(m, &info);
                morph_map_destroy(m);
                solve.push_back(info.ms_solve - info.ms_assembly);
                assembly.push_back(info.ms_assembly);
                return info.ms_solve;
            },
            [] {}, 5);
        if (info.num_dense_vertices[0] == 0) break;
        long long nv = info.num_dense_vertices[0];
        line("harmonic_solve", nv, s, s.median * 1e6 / (double)nv,
             join({kvi("dense_vertices", nv), kvi("patches", info.num_patches), kvi("polygon_patches", info.num_polygon_patches),
                   kvi("cg_iterations", info.cg_iterations), kv("cg_max_residual", info.cg_max_residual),
                   kv("assembly_ms", median_of(assembly)), kv("solve_only_ms", median_of(solve)),
                   kv("peer_eigen_ldlt_ms", peer_ldlt[k]), kv("peer_eigen_whole_ms", peer_whole[k])}));
    }
    morph_shape_destroy(src);
    morph_shape_destroy(dst);
}

// ---------------------------------------------------------------------------------------------
// Tracing: the outlines of a 1024x1024 alpha channel (a sprite-like blob with a hole, drawn with
// a one-pixel ramp), and the zero-input pipeline (trace both images, pair and align, build)
// against the build alone of the pair it makes: a 512x512 sprite and the same sprite turned by
// 37 degrees. auto_over_build is the ratio (goal <= 3).

// RGBA with the sprite's alpha (colour constant): centre (cx, cy), size s, turned by deg.
std::vector<unsigned char> sprite_alpha(int W, int H, double cx, double cy, double s, double deg) {
    std::vector<unsigned char> px((size_t)W * H * 4, 200);
    double c = std::cos(deg * M_PI / 180), sn = std::sin(deg * M_PI / 180);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double dx0 = x + 0.5 - cx, dy0 = y + 0.5 - cy;
            double dx = (c * dx0 + sn * dy0) / s, dy = (-sn * dx0 + c * dy0) / s;
            double body = std::hypot(dx / 1.25, dy) - 40, bump = std::hypot(dx - 30, dy + 30) - 16;
            double tail = std::hypot(dx + 50, dy - 12) - 10;
            double d = std::min(body, std::min(bump, tail));
            d = std::max(d, 9 - std::hypot(dx - 12, dy + 6));
            d *= s;
            px[((size_t)y * W + x) * 4 + 3] = (unsigned char)std::lround(255 * std::min(1.0, std::max(0.0, 0.5 - d)));
        }
    return px;
}

void bench_trace() {
    {
        const int W = 1024, H = 1024;
        std::vector<unsigned char> img = sprite_alpha(W, H, 512, 512, 6.0, 20);
        morph_image v{img.data(), W, H, 0, 4};
        morph_trace_info info{};
        morph_status st = MORPH_OK;
        morph_diagnostic d{};
        Stats r = measure(
            [&] {
                morph_shape *s = nullptr;
                morph_shape_create(nullptr, &s);
                double t0 = now_ms(), c0 = cpu_now_ms();
                st = morph_trace(&v, -1, nullptr, s, &info, &d);
                double t = now_ms() - t0;
                g_last_cpu_ms = cpu_now_ms() - c0;
                morph_shape_destroy(s);
                return t;
            },
            [] {}, 9);
        if (st != MORPH_OK) return fail("trace", st, &d);
        line("trace", (long long)W * H, r, r.median * 1e6 / ((double)W * H),
             join({kvi("outlines", info.num_outlines), kvi("traced_points", info.num_traced_points),
                   kvi("points", info.num_points), kv("goal_ms", 5)}));
    }
    {
        const int W = 512, H = 512;
        std::vector<unsigned char> a = sprite_alpha(W, H, 256, 256, 2.5, 0), b = sprite_alpha(W, H, 256, 256, 2.5, 37);
        morph_image va{a.data(), W, H, 0, 4}, vb{b.data(), W, H, 0, 4};
        morph_status st = MORPH_OK;
        morph_diagnostic d{};
        morph_shape *ps = nullptr, *pd = nullptr; // the pair of the last run, for the build alone
        int dense = 0;
        Stats full = measure(
            [&] {
                morph_shape_destroy(ps);
                morph_shape_destroy(pd);
                morph_shape *ts = nullptr, *td = nullptr;
                morph_shape_create(nullptr, &ts);
                morph_shape_create(nullptr, &td);
                morph_shape_create(nullptr, &ps);
                morph_shape_create(nullptr, &pd);
                morph_map *m = nullptr;
                double t0 = now_ms(), c0 = cpu_now_ms();
                st = morph_trace(&va, -1, nullptr, ts, nullptr, &d);
                if (st == MORPH_OK) st = morph_trace(&vb, -1, nullptr, td, nullptr, &d);
                if (st == MORPH_OK) st = morph_pair_outlines(ts, td, nullptr, ps, pd, &d);
                if (st == MORPH_OK) st = morph_map_build(ps, pd, nullptr, &m, &d);
                double t = now_ms() - t0;
                g_last_cpu_ms = cpu_now_ms() - c0;
                morph_map_info mi{};
                if (m) morph_map_get_info(m, &mi);
                dense = mi.num_dense_vertices[0];
                morph_map_destroy(m);
                morph_shape_destroy(ts);
                morph_shape_destroy(td);
                return t;
            },
            [] {}, 5);
        if (st != MORPH_OK) {
            morph_shape_destroy(ps);
            morph_shape_destroy(pd);
            return fail("trace_auto", st, &d);
        }
        Stats build = measure(
            [&] {
                morph_map *m = nullptr;
                double t0 = now_ms(), c0 = cpu_now_ms();
                st = morph_map_build(ps, pd, nullptr, &m, &d);
                double t = now_ms() - t0;
                g_last_cpu_ms = cpu_now_ms() - c0;
                morph_map_destroy(m);
                return t;
            },
            [] {}, 5);
        line("trace_auto", (long long)W * H * 2, full, full.median * 1e6 / ((double)W * H * 2),
             join({kv("build_ms", build.median), kv("auto_over_build", full.median / build.median),
                   kv("cpu_auto_over_build", full.cpu_median / build.cpu_median), kvi("dense_vertices", dense),
                   kvi("outlines", morph_shape_count(ps)), kv("goal_ratio", 3)}));
        morph_shape_destroy(ps);
        morph_shape_destroy(pd);
    }
}

int main() {
    const char *q = std::getenv("MORPH_BENCH_QUICK");
    g_quick = q && *q && *q != '0';
    const char *only = std::getenv("MORPH_BENCH_ONLY");
    if (only) g_only = only;
    // A child run for another allocator mode (below): its lines only, with the mode's suffix.
    if (const char *mode = std::getenv("MORPH_BENCH_SUFFIX")) {
        g_suffix = mode;
        if (wanted("map")) bench_map();
        if (wanted("harmonic")) bench_harmonic();
        return 0;
    }
    std::printf("# morph %d bench%s; peer_* figures from ../shared/peers/RESULTS.md (default allocator, 1 thread)\n",
                morph_version(), g_quick ? " (quick)" : "");
    std::fflush(stdout);
    double t0 = now_ms();
    if (wanted("dt")) bench_triangulation(false);
    if (wanted("cdt")) bench_triangulation(true);
    if (wanted("refine")) bench_refine();
    if (wanted("map")) bench_map();
    if (wanted("map")) bench_map_workspace();
    if (wanted("harmonic")) bench_harmonic();
    if (wanted("render")) bench_render();
    if (wanted("deform")) bench_deform();
    if (wanted("repair")) bench_repair();
    if (wanted("trace")) bench_trace();
#if defined(__GLIBC__)
    // The peers' second allocator mode (../shared/peers/RESULTS.md, "warmheap"): freed memory
    // stays mapped and is reused, so a build's temporaries cost no first-touch page faults
    // (about 9 us per 4 KiB page here). The same as GLIBC_TUNABLES=glibc.malloc.mmap_max=0:
    // glibc.malloc.trim_threshold=4294967295, set from here for the lines that follow.
    if (wanted("harmonic") || wanted("map")) {
        mallopt(M_MMAP_MAX, 0);
        mallopt(M_TRIM_THRESHOLD, 2147483647);
        g_suffix = "_warmheap";
        if (wanted("harmonic")) bench_harmonic();
        if (wanted("map")) bench_map();
    }
#endif
#if defined(__linux__) && defined(__GLIBC__)
    // A third mode, in a fresh process since glibc reads it at start-up: glibc's malloc asks
    // for transparent huge pages (GLIBC_TUNABLES=glibc.malloc.hugetlb=1; a no-op unless
    // /sys/kernel/mm/transparent_hugepage/enabled allows madvise). A 2 MiB page is one fault
    // where 4 KiB pages are 512, so fresh memory costs a fraction of the default mode's.
    if ((wanted("harmonic") || wanted("map")) && !g_quick) {
        std::fflush(stdout);
        std::string which = wanted("map") && wanted("harmonic") ? "map,harmonic" : wanted("map") ? "map" : "harmonic";
        char self[4096];
        ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
        if (n > 0) self[n] = 0;
        std::string cmd = "GLIBC_TUNABLES=glibc.malloc.hugetlb=1 MORPH_BENCH_SUFFIX=_thp MORPH_BENCH_ONLY=" + which + " '" + self + "'";
        if (n <= 0 || std::system(cmd.c_str()) != 0)
            std::printf("bench name=thp_mode size=0 skipped=1 reason=\"the child run failed\"\n");
    }
#endif
    std::printf("bench name=total size=0 median_ms=%.0f min_ms=0 reps=1 ns_per_item=0 vm_hwm_mb=%.1f\n", now_ms() - t0,
                vm_hwm_kb() / 1024.0);
    return 0;
}
