// Tests of morph_triangulate: an independent checker applied to every output, the hard cases of
// ../shared/research/cdt-robustness.md section 2 (one test case per row), randomized property
// tests with fixed seeds, and the peer regression inputs of ../shared/peer-cases/cdt.
//
// The checker decides every geometric question with its own predicates (a floating-point filter
// with the big-integer fallback of test_predicates.cpp), so it does not trust the library's.
#include "doctest.h"
#include "morph.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cctype>
#include <cinttypes>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

namespace morph_exact { // test_predicates.cpp
int orient2d(const double a[2], const double b[2], const double c[2]);
int incircle(const double a[2], const double b[2], const double c[2], const double d[2]);
} // namespace morph_exact

namespace {

// ---------------------------------------------------------------------------------------------
// Own predicates: a cheap filter, exact big integers when it cannot decide.

int xorient(const double *a, const double *b, const double *c) {
    double l = (a[0] - c[0]) * (b[1] - c[1]), r = (a[1] - c[1]) * (b[0] - c[0]);
    double det = l - r, sum = std::fabs(l) + std::fabs(r);
    if (std::isfinite(det) && std::isfinite(sum) && sum > 1e-280 && std::fabs(det) > 1e-14 * sum)
        return det > 0 ? 1 : -1;
    return morph_exact::orient2d(a, b, c);
}

int xincircle(const double *a, const double *b, const double *c, const double *d) {
    double adx = a[0] - d[0], ady = a[1] - d[1], bdx = b[0] - d[0], bdy = b[1] - d[1];
    double cdx = c[0] - d[0], cdy = c[1] - d[1];
    double al = adx * adx + ady * ady, bl = bdx * bdx + bdy * bdy, cl = cdx * cdx + cdy * cdy;
    double det = al * (bdx * cdy - cdx * bdy) + bl * (cdx * ady - adx * cdy) + cl * (adx * bdy - bdx * ady);
    double perm = al * (std::fabs(bdx * cdy) + std::fabs(cdx * bdy)) + bl * (std::fabs(cdx * ady) + std::fabs(adx * cdy)) +
                  cl * (std::fabs(adx * bdy) + std::fabs(bdx * ady));
    if (std::isfinite(det) && std::isfinite(perm) && perm > 1e-270 && std::fabs(det) > 1e-13 * perm)
        return det > 0 ? 1 : -1;
    return morph_exact::incircle(a, b, c, d);
}

int sgn(int v) { return (v > 0) - (v < 0); }

// Number of inputs of a randomized test: n, halved under the sanitizers (whose job is memory
// and threading errors, which fewer inputs show as well), times $MORPH_TEST_SCALE if set.
int scaled(int n) {
    static const double f = [] {
        const char *e = getenv("MORPH_TEST_SCALE");
        double s = 1.0;
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
        s = 0.5;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
        s = 0.5;
#endif
#endif
        if (e && atof(e) > 0) s = atof(e);
        return s;
    }();
    return std::max(1, (int)(n * f));
}

struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed * 0x9E3779B97F4A7C15ull + 12345) {}
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uni() { return (double)(next() >> 11) * 0x1.0p-53; }
    double sym() { return 2.0 * uni() - 1.0; }
    int below(int n) { return (int)(next() % (uint64_t)n); }
    int range(int lo, int hi) { return lo + below(hi - lo + 1); }
    double gauss() {
        double u = uni() + 1e-300, v = uni();
        return std::sqrt(-2.0 * std::log(u)) * std::cos(6.283185307179586 * v);
    }
};

// ---------------------------------------------------------------------------------------------
// Inputs and results

struct Input {
    std::string name;
    std::vector<double> pts;
    std::vector<int> segs;
    std::vector<double> holes;
    int np() const { return (int)pts.size() / 2; }
    int ns() const { return (int)segs.size() / 2; }
    int add(double x, double y) {
        pts.push_back(x);
        pts.push_back(y);
        return np() - 1;
    }
    void seg(int a, int b) {
        segs.push_back(a);
        segs.push_back(b);
    }
    // Appends the points as a closed loop; returns the first index.
    int loop(const std::vector<double> &xy) {
        int first = np(), n = (int)xy.size() / 2;
        for (int i = 0; i < n; ++i) add(xy[2 * i], xy[2 * i + 1]);
        for (int i = 0; i < n; ++i) seg(first + i, first + (i + 1) % n);
        return first;
    }
    void hole(double x, double y) {
        holes.push_back(x);
        holes.push_back(y);
    }
    const double *P(int i) const { return &pts[2 * (size_t)i]; }
};

// Writes the input in the peer-case text format (holes as trailing "hole x y" lines) into
// $MORPH_TEST_DUMP/<name>.txt, so that a failing input of any size can be replayed.
void dump_file(const Input &in) {
    const char *dir = getenv("MORPH_TEST_DUMP");
    if (!dir) return;
    std::string name = in.name;
    for (char &c : name)
        if (!isalnum((unsigned char)c)) c = '_';
    FILE *f = fopen((std::string(dir) + "/" + name + ".txt").c_str(), "w");
    if (!f) return;
    fprintf(f, "%d %d\n", in.np(), in.ns());
    for (int i = 0; i < in.np(); ++i) fprintf(f, "%.17g %.17g\n", in.pts[2 * i], in.pts[2 * i + 1]);
    for (int i = 0; i < in.ns(); ++i) fprintf(f, "%d %d\n", in.segs[2 * i], in.segs[2 * i + 1]);
    for (size_t i = 0; i < in.holes.size() / 2; ++i) fprintf(f, "hole %.17g %.17g\n", in.holes[2 * i], in.holes[2 * i + 1]);
    fclose(f);
}

std::string dump(const Input &in) {
    // The peer-case text format, so a failing input can be replayed as it is.
    dump_file(in);
    std::ostringstream o;
    o << "\n--- input " << in.name << ": " << in.np() << " points, " << in.ns() << " segments, "
      << in.holes.size() / 2 << " holes\n";
    if (in.np() > 60 || in.ns() > 60) return o.str() + "(too large to print)\n";
    char buf[96];
    for (int i = 0; i < in.np(); ++i) {
        snprintf(buf, sizeof buf, "%.17g %.17g\n", in.pts[2 * i], in.pts[2 * i + 1]);
        o << buf;
    }
    for (int i = 0; i < in.ns(); ++i) o << in.segs[2 * i] << " " << in.segs[2 * i + 1] << "\n";
    for (size_t i = 0; i < in.holes.size() / 2; ++i) {
        snprintf(buf, sizeof buf, "hole %.17g %.17g\n", in.holes[2 * i], in.holes[2 * i + 1]);
        o << buf;
    }
    return o.str();
}

morph_cdt_options opts(int region = MORPH_REGION_HULL, int split = 0) {
    morph_cdt_options o;
    memset(&o, 0, sizeof o);
    o.region = (morph_region_mode)region;
    o.split_crossings = split;
    return o;
}

morph_cdt_options refine_opts(double angle, double area = 0, int region = MORPH_REGION_ENCLOSED, int split = 0) {
    morph_cdt_options o = opts(region, split);
    o.refine = 1;
    o.min_angle_deg = angle;
    o.max_area = area;
    return o;
}

struct Result {
    morph_status status = MORPH_OK;
    morph_diagnostic diag;
    morph_cdt_info info;
    bool handle_left = false; // a handle came back with an error status
    bool guards_ok = true;    // nothing written past the buffers the info sized
    std::vector<double> xy, t_of;
    std::vector<int> tri, nbr, seg_of, vop;
    std::vector<unsigned char> con;
    double ms = 0;
    Result() {
        memset(&diag, 0, sizeof diag);
        memset(&info, 0, sizeof info);
    }
    int nt() const { return info.num_triangles; }
    int nv() const { return info.num_vertices; }
};

constexpr int kGuard = 4;
template <class T> bool guard_intact(const std::vector<T> &v, size_t n, T pattern) {
    for (size_t i = n; i < v.size(); ++i)
        if (memcmp(&v[i], &pattern, sizeof(T)) != 0) return false;
    return true;
}

Result run(const Input &in, const morph_cdt_options &o) {
    Result r;
    morph_cdt_input ci;
    ci.points = in.pts.empty() ? nullptr : in.pts.data();
    ci.num_points = in.np();
    ci.segments = in.segs.empty() ? nullptr : in.segs.data();
    ci.num_segments = in.ns();
    ci.holes = in.holes.empty() ? nullptr : in.holes.data();
    ci.num_holes = (int)in.holes.size() / 2;
    morph_cdt *cdt = nullptr;
    auto t0 = std::chrono::steady_clock::now();
    r.status = morph_triangulate(&ci, &o, &cdt, &r.diag);
    r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (r.status < 0) {
        r.handle_left = cdt != nullptr;
        morph_cdt_destroy(cdt);
        return r;
    }
    if (!cdt) {
        r.status = MORPH_ERR_INTERNAL;
        snprintf(r.diag.message, sizeof r.diag.message, "test: success status but no handle");
        return r;
    }
    if (morph_cdt_get_info(cdt, &r.info) != MORPH_OK) {
        morph_cdt_destroy(cdt);
        r.status = MORPH_ERR_INTERNAL;
        snprintf(r.diag.message, sizeof r.diag.message, "test: morph_cdt_get_info failed");
        return r;
    }
    size_t nv = (size_t)std::max(0, r.info.num_vertices), nt = (size_t)std::max(0, r.info.num_triangles);
    size_t np = (size_t)in.np();
    const double dg = -12345.5;
    const int ig = -777777;
    const unsigned char cg = 0xA5;
    r.xy.assign(2 * nv + kGuard, dg);
    r.t_of.assign(nv + kGuard, dg);
    r.tri.assign(3 * nt + kGuard, ig);
    r.nbr.assign(3 * nt + kGuard, ig);
    r.seg_of.assign(nv + kGuard, ig);
    r.vop.assign(np + kGuard, ig);
    r.con.assign(3 * nt + kGuard, cg);
    morph_status s1 = morph_cdt_copy(cdt, r.xy.data(), r.tri.data(), r.nbr.data(), r.con.data());
    morph_status s2 = morph_cdt_copy_origins(cdt, r.seg_of.data(), r.t_of.data(), r.vop.data());
    morph_cdt_destroy(cdt);
    r.guards_ok = guard_intact(r.xy, 2 * nv, dg) && guard_intact(r.t_of, nv, dg) && guard_intact(r.tri, 3 * nt, ig) &&
                  guard_intact(r.nbr, 3 * nt, ig) && guard_intact(r.seg_of, nv, ig) && guard_intact(r.vop, np, ig) &&
                  guard_intact(r.con, 3 * nt, cg);
    r.xy.resize(2 * nv);
    r.t_of.resize(nv);
    r.tri.resize(3 * nt);
    r.nbr.resize(3 * nt);
    r.seg_of.resize(nv);
    r.vop.resize(np);
    r.con.resize(3 * nt);
    if (s1 != MORPH_OK || s2 != MORPH_OK) {
        r.status = MORPH_ERR_INTERNAL;
        snprintf(r.diag.message, sizeof r.diag.message, "test: morph_cdt_copy %d / copy_origins %d", (int)s1, (int)s2);
    }
    return r;
}

std::string status_text(const Result &r) {
    std::ostringstream o;
    o << "status " << (int)r.status << " (" << morph_status_string(r.status) << ")";
    if (r.status != MORPH_OK) o << " \"" << r.diag.message << "\"";
    return o.str();
}

// An error is reported completely: its status, a message, and no handle left behind.
std::string check_error(const Result &r, morph_status want) {
    std::ostringstream o;
    if (r.status != want)
        o << "expected status " << (int)want << " (" << morph_status_string(want) << "), got " << status_text(r);
    else if (r.handle_left)
        o << "an error status left a handle in *out";
    else if (r.diag.message[0] == 0)
        o << "error without a diagnostic message";
    else if (strnlen(r.diag.message, sizeof r.diag.message) == sizeof r.diag.message)
        o << "diagnostic message not terminated";
    else if (r.diag.status != want)
        o << "diag.status " << (int)r.diag.status << " differs from the returned status";
    return o.str();
}

// ---------------------------------------------------------------------------------------------
// Geometry helpers

long double tri_area(const double *p, const double *q, const double *r) {
    long double ax = (long double)q[0] - p[0], ay = (long double)q[1] - p[1];
    long double bx = (long double)r[0] - p[0], by = (long double)r[1] - p[1];
    return 0.5L * (ax * by - ay * bx);
}

double min_angle_deg(const double *p, const double *q, const double *r) {
    double v[3][2] = {{q[0] - p[0], q[1] - p[1]}, {r[0] - q[0], r[1] - q[1]}, {p[0] - r[0], p[1] - r[1]}};
    double s = 0;
    for (auto &e : v) s = std::max({s, std::fabs(e[0]), std::fabs(e[1])});
    if (!(s > 0) || !std::isfinite(s)) return 0;
    for (auto &e : v) {
        e[0] /= s;
        e[1] /= s;
    }
    double best = 180;
    for (int i = 0; i < 3; ++i) {
        const double *a = v[(i + 2) % 3], *b = v[i]; // angle at the start of edge i
        double cr = std::fabs(a[0] * b[1] - a[1] * b[0]), dt = -(a[0] * b[0] + a[1] * b[1]);
        best = std::min(best, std::atan2(cr, dt) * 57.29577951308232);
    }
    return best;
}

// Canonical index of every input point: its first exact duplicate.
std::vector<int> canonical_points(const Input &in) {
    int n = in.np();
    std::vector<int> ord(n), rep(n);
    std::iota(ord.begin(), ord.end(), 0);
    std::sort(ord.begin(), ord.end(), [&](int a, int b) {
        if (in.pts[2 * a] != in.pts[2 * b]) return in.pts[2 * a] < in.pts[2 * b];
        if (in.pts[2 * a + 1] != in.pts[2 * b + 1]) return in.pts[2 * a + 1] < in.pts[2 * b + 1];
        return a < b;
    });
    for (int i = 0; i < n;) {
        int j = i;
        while (j < n && in.pts[2 * ord[j]] == in.pts[2 * ord[i]] && in.pts[2 * ord[j] + 1] == in.pts[2 * ord[i] + 1]) ++j;
        for (int k = i; k < j; ++k) rep[ord[k]] = ord[i];
        i = j;
    }
    return rep;
}

// Strict convex hull (no collinear points) of the distinct input points, counter-clockwise.
std::vector<int> convex_hull(const Input &in) {
    std::vector<int> rep = canonical_points(in), idx;
    for (int i = 0; i < in.np(); ++i)
        if (rep[i] == i) idx.push_back(i);
    std::sort(idx.begin(), idx.end(), [&](int a, int b) {
        return in.pts[2 * a] != in.pts[2 * b] ? in.pts[2 * a] < in.pts[2 * b] : in.pts[2 * a + 1] < in.pts[2 * b + 1];
    });
    if (idx.size() < 3) return idx;
    std::vector<int> h(2 * idx.size());
    size_t k = 0;
    for (size_t i = 0; i < idx.size(); ++i) {
        while (k >= 2 && xorient(in.P(h[k - 2]), in.P(h[k - 1]), in.P(idx[i])) <= 0) --k;
        h[k++] = idx[i];
    }
    for (size_t i = idx.size() - 1, t = k + 1; i-- > 0;) {
        while (k >= t && xorient(in.P(h[k - 2]), in.P(h[k - 1]), in.P(idx[i])) <= 0) --k;
        h[k++] = idx[i];
    }
    h.resize(k - 1);
    return h;
}

bool all_collinear(const Input &in) {
    std::vector<int> h = convex_hull(in);
    return h.size() < 3;
}

// What the constraints of an input contain, decided exactly.
struct SegStats {
    int proper = 0;          // pairs crossing at a point interior to both and not an input vertex
    int overlaps = 0;        // collinear pairs sharing more than a point
    int self_loops = 0;      // segments whose ends are the same point (after merging duplicates)
    int duplicate_points = 0;
    int first = -1, second = -1; // one crossing pair
    std::set<std::pair<int, int>> crossing_pairs;
};

// Position of a point along the major axis of segment (a, b): monotone along the line.
double along(const double *a, const double *b, const double *p) {
    double dx = b[0] - a[0], dy = b[1] - a[1];
    if (std::fabs(dx) >= std::fabs(dy)) return dx > 0 ? p[0] - a[0] : a[0] - p[0];
    return dy > 0 ? p[1] - a[1] : a[1] - p[1];
}

bool strictly_inside_box(const double *a, const double *b, const double *p) {
    // p is known collinear with a, b: it is strictly between them iff its major-axis coordinate is.
    double dx = b[0] - a[0], dy = b[1] - a[1];
    int k = std::fabs(dx) >= std::fabs(dy) ? 0 : 1;
    double lo = std::min(a[k], b[k]), hi = std::max(a[k], b[k]);
    return p[k] > lo && p[k] < hi;
}

SegStats analyse(const Input &in) {
    SegStats st;
    std::vector<int> rep = canonical_points(in);
    for (int i = 0; i < in.np(); ++i) st.duplicate_points += rep[i] != i;
    struct S {
        int id, a, b;
        double x0, x1, y0, y1;
    };
    std::vector<S> v;
    for (int s = 0; s < in.ns(); ++s) {
        int a = in.segs[2 * s], b = in.segs[2 * s + 1];
        if (a < 0 || b < 0 || a >= in.np() || b >= in.np()) continue;
        a = rep[a];
        b = rep[b];
        if (a == b) {
            ++st.self_loops;
            continue;
        }
        const double *p = in.P(a), *q = in.P(b);
        v.push_back({s, a, b, std::min(p[0], q[0]), std::max(p[0], q[0]), std::min(p[1], q[1]), std::max(p[1], q[1])});
    }
    std::sort(v.begin(), v.end(), [](const S &l, const S &r) { return l.x0 < r.x0; });
    for (size_t i = 0; i < v.size(); ++i)
        for (size_t j = i + 1; j < v.size() && v[j].x0 <= v[i].x1; ++j) {
            const S &s = v[i], &t = v[j];
            if (t.y0 > s.y1 || s.y0 > t.y1) continue;
            const double *a = in.P(s.a), *b = in.P(s.b), *c = in.P(t.a), *d = in.P(t.b);
            int o1 = xorient(a, b, c), o2 = xorient(a, b, d);
            if (o1 == 0 && o2 == 0) {
                // collinear: overlap if the open intervals along the line intersect
                double s0 = 0, s1 = along(a, b, b), t0 = along(a, b, c), t1 = along(a, b, d);
                if (t0 > t1) std::swap(t0, t1);
                if (std::min(s1, t1) > std::max(s0, t0)) ++st.overlaps;
                continue;
            }
            if (s.a == t.a || s.a == t.b || s.b == t.a || s.b == t.b) continue;
            int o3 = xorient(c, d, a), o4 = xorient(c, d, b);
            if (o1 * o2 < 0 && o3 * o4 < 0) {
                bool at_vertex = false; // both segments are split at an input vertex lying on both
                for (int p = 0; p < in.np() && !at_vertex; ++p) {
                    if (rep[p] != p) continue;
                    const double *q = in.P(p);
                    if (q[0] < std::max(s.x0, t.x0) || q[0] > std::min(s.x1, t.x1) || q[1] < std::max(s.y0, t.y0) ||
                        q[1] > std::min(s.y1, t.y1))
                        continue;
                    at_vertex = xorient(a, b, q) == 0 && xorient(c, d, q) == 0 && strictly_inside_box(a, b, q) &&
                                strictly_inside_box(c, d, q);
                }
                if (!at_vertex) {
                    ++st.proper;
                    st.crossing_pairs.insert({std::min(s.id, t.id), std::max(s.id, t.id)});
                    if (st.first < 0) {
                        st.first = std::min(s.id, t.id);
                        st.second = std::max(s.id, t.id);
                    }
                }
            }
        }
    return st;
}

// ---------------------------------------------------------------------------------------------
// The checker

struct Expect {
    bool hull = false;               // the kept region is the convex hull of the input (HULL, no holes)
    bool border_constrained = false; // every border edge is constrained (ENCLOSED)
    bool full_coverage = false;      // every input segment is a chain of output constrained edges
    bool split = false;              // crossings were split: the chains may bend by rounding
    long double area = NAN;          // expected kept area
    int euler = INT_MIN;             // expected V - E + T of the kept triangles
    double min_angle = 0;            // refinement bound to verify (0: not refined)
    double max_area = 0;             // refinement area bound to verify (0: none)
    int sample = 7;                  // every sample-th decision is also compared with morph's predicates
};

struct Checker {
    const Input &in;
    const Result &r;
    const Expect &e;
    std::vector<std::string> errs;
    int np, nv, nt;
    double extent = 0, tol = 0;
    std::vector<int> rep;
    std::vector<std::vector<int>> cadj;  // constrained neighbours of each vertex
    std::vector<std::vector<int>> incident; // input segments with the vertex as an end
    std::set<std::pair<int, int>> covered;
    long lib_compared = 0;
    int bad_found = 0;

    Checker(const Input &i, const Result &res, const Expect &ex) : in(i), r(res), e(ex) {}

    template <class... A> void fail(A &&...a) {
        if (errs.size() >= 6) return;
        std::ostringstream o;
        o.precision(17);
        (o << ... << a);
        errs.push_back(o.str());
    }
    const double *V(int v) const { return &r.xy[2 * (size_t)v]; }

    int orient(int a, int b, int c) {
        int s = xorient(V(a), V(b), V(c));
        if (e.sample > 0 && (++lib_compared % e.sample) == 0) {
            int l = sgn(morph_orient2d(V(a), V(b), V(c)));
            if (l != s && std::isfinite(extent) && extent < 1e100 && extent > 1e-100)
                fail("morph_orient2d disagrees with the exact sign on vertices ", a, " ", b, " ", c);
        }
        return s;
    }
    int incircle(int a, int b, int c, int d) {
        int s = xincircle(V(a), V(b), V(c), V(d));
        if (e.sample > 0 && (++lib_compared % e.sample) == 0) {
            int l = sgn(morph_incircle(V(a), V(b), V(c), V(d)));
            if (l != s && extent < 1e50 && extent > 1e-50)
                fail("morph_incircle disagrees with the exact sign on vertices ", a, " ", b, " ", c, " ", d);
        }
        return s;
    }

    int seg_a(int s) const { return rep[in.segs[2 * s]]; }
    int seg_b(int s) const { return rep[in.segs[2 * s + 1]]; }

    // Vertex v lies on input segment s (its ends included).
    bool on_seg(int s, int v) {
        int a = seg_a(s), b = seg_b(s);
        if (v == a || v == b) return true;
        const double *A = V(a), *B = V(b), *p = V(v);
        bool exact_only = v < np && !e.split;
        if (exact_only) return orient(a, b, v) == 0 && strictly_inside_box(A, B, p);
        // an added vertex (or a snapped one): within rounding of the line, inside the segment
        long double dx = (long double)B[0] - A[0], dy = (long double)B[1] - A[1];
        long double len = std::sqrt(dx * dx + dy * dy);
        long double dist = std::fabs(((long double)p[0] - A[0]) * dy - ((long double)p[1] - A[1]) * dx) / len;
        if (dist > tol) return false;
        long double t = (((long double)p[0] - A[0]) * dx + ((long double)p[1] - A[1]) * dy) / (len * len);
        return t > 0 && t < 1;
    }

    bool chain(int s) {
        int a = seg_a(s), b = seg_b(s);
        const double *A = V(a), *B = V(b);
        std::vector<int> path{a};
        std::set<int> dead;
        std::vector<size_t> next{0};
        while (!path.empty()) {
            int u = path.back();
            size_t &k = next.back();
            if (k >= cadj[u].size()) {
                dead.insert(u);
                path.pop_back();
                next.pop_back();
                continue;
            }
            int w = cadj[u][k++];
            if (w == b) {
                path.push_back(b);
                for (size_t i = 0; i + 1 < path.size(); ++i)
                    covered.insert({std::min(path[i], path[i + 1]), std::max(path[i], path[i + 1])});
                return true;
            }
            if (dead.count(w) || std::find(path.begin(), path.end(), w) != path.end()) continue;
            if (!(along(A, B, V(w)) > along(A, B, V(u)))) continue;
            if (!on_seg(s, w)) continue;
            path.push_back(w);
            next.push_back(0);
        }
        return false;
    }

    std::string run() {
        np = in.np();
        nv = r.nv();
        nt = r.nt();
        if (r.status != MORPH_OK && r.status != MORPH_PARTIAL) return "not a success: " + status_text(r);
        if (!r.guards_ok) fail("a copy wrote past the end of a buffer sized by morph_cdt_info");
        if (nv != np + r.info.num_steiner)
            fail("num_vertices ", nv, " != num_points ", np, " + num_steiner ", r.info.num_steiner);
        if (nt <= 0) return "no triangles";
        if ((int)r.xy.size() != 2 * nv) return "bad sizes";
        double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY}, mag = 0;
        for (int i = 0; i < np; ++i)
            for (int k = 0; k < 2; ++k) {
                lo[k] = std::min(lo[k], in.pts[2 * i + k]);
                hi[k] = std::max(hi[k], in.pts[2 * i + k]);
                mag = std::max(mag, std::fabs(in.pts[2 * i + k]));
            }
        extent = std::max(hi[0] - lo[0], hi[1] - lo[1]);
        tol = 64 * 2.220446049250313e-16 * mag;

        // vertices, duplicates
        for (int i = 0; i < 2 * nv; ++i)
            if (!std::isfinite(r.xy[i])) return "non-finite output coordinate";
        for (int i = 0; i < np; ++i)
            if (r.xy[2 * i] != in.pts[2 * i] || r.xy[2 * i + 1] != in.pts[2 * i + 1])
                fail("output vertex ", i, " is not input point ", i);
        rep = canonical_points(in);
        int groups = 0;
        for (int i = 0; i < np; ++i) {
            groups += rep[i] == i;
            int v = r.vop[i];
            if (v < 0 || v > i) {
                fail("vertex_of_point[", i, "] = ", v, " is not an earlier point");
                continue;
            }
            if (v != rep[i]) fail("vertex_of_point[", i, "] = ", v, ", first identical point is ", rep[i]);
        }
        rep.resize(nv);
        for (int i = np; i < nv; ++i) rep[i] = i;
        if (r.info.num_duplicates != np - groups)
            fail("num_duplicates ", r.info.num_duplicates, ", there are ", np - groups);

        // triangles
        std::vector<char> used(nv, 0);
        std::unordered_map<uint64_t, int> dir; // directed edge -> 3 * triangle + k
        dir.reserve((size_t)nt * 4);
        long double area = 0;
        for (int t = 0; t < nt; ++t) {
            int v[3] = {r.tri[3 * t], r.tri[3 * t + 1], r.tri[3 * t + 2]};
            bool ok = true;
            for (int k = 0; k < 3; ++k)
                if (v[k] < 0 || v[k] >= nv) ok = false;
            if (!ok) {
                fail("triangle ", t, " has a vertex index out of range");
                continue;
            }
            if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) fail("triangle ", t, " repeats a vertex");
            for (int k = 0; k < 3; ++k) {
                used[v[k]] = 1;
                if (v[k] < np && rep[v[k]] != v[k]) fail("triangle ", t, " uses merged duplicate ", v[k]);
                uint64_t key = (uint64_t)v[k] * (uint64_t)nv + (uint64_t)v[(k + 1) % 3];
                if (!dir.emplace(key, 3 * t + k).second)
                    fail("directed edge ", v[k], "->", v[(k + 1) % 3], " in two triangles (overlap or fold)");
            }
            if (orient(v[0], v[1], v[2]) <= 0) fail("triangle ", t, " (", v[0], " ", v[1], " ", v[2], ") is not CCW");
            if (t % 5 == 0 && morph_exact::orient2d(V(v[0]), V(v[1]), V(v[2])) <= 0)
                fail("triangle ", t, " not CCW by the big-integer orientation");
            area += tri_area(V(v[0]), V(v[1]), V(v[2]));
        }
        if (!errs.empty()) return join();

        // positions of used vertices are distinct
        {
            std::vector<int> u;
            for (int i = 0; i < nv; ++i)
                if (used[i]) u.push_back(i);
            std::sort(u.begin(), u.end(), [&](int a, int b) {
                return r.xy[2 * a] != r.xy[2 * b] ? r.xy[2 * a] < r.xy[2 * b] : r.xy[2 * a + 1] < r.xy[2 * b + 1];
            });
            for (size_t i = 1; i < u.size(); ++i)
                if (r.xy[2 * u[i]] == r.xy[2 * u[i - 1]] && r.xy[2 * u[i] + 1] == r.xy[2 * u[i - 1] + 1])
                    fail("vertices ", u[i - 1], " and ", u[i], " used at the same position");
        }

        // neighbours, constrained flags, Delaunay
        cadj.assign(nv, {});
        long con_half_interior = 0, con_border = 0, border = 0, half = 0;
        std::vector<int> parent(nt);
        std::iota(parent.begin(), parent.end(), 0);
        auto find = [&](int x) {
            while (parent[x] != x) x = parent[x] = parent[parent[x]];
            return x;
        };
        std::vector<int> out_border(nv, -1), out_border_count(nv, 0);
        for (int t = 0; t < nt; ++t)
            for (int k = 0; k < 3; ++k) {
                ++half;
                int a = r.tri[3 * t + k], b = r.tri[3 * t + (k + 1) % 3], c = r.tri[3 * t + (k + 2) % 3];
                int n = r.nbr[3 * t + k];
                unsigned char cf = r.con[3 * t + k];
                if (cf > 1) fail("constrained flag ", (int)cf, " is not 0 or 1");
                auto rev = dir.find((uint64_t)b * (uint64_t)nv + (uint64_t)a);
                if (n < 0) {
                    if (n != -1) fail("neighbour ", n, " of triangle ", t);
                    if (rev != dir.end()) fail("triangle ", t, " edge ", a, "-", b, " has a twin but neighbour -1");
                    ++border;
                    out_border[a] = b;
                    ++out_border_count[a];
                    if (cf) ++con_border;
                    if (e.border_constrained && !cf) fail("border edge ", a, "-", b, " is not constrained");
                } else {
                    if (n >= nt || n == t) {
                        fail("neighbour ", n, " of triangle ", t, " out of range");
                        continue;
                    }
                    if (rev == dir.end() || rev->second / 3 != n) {
                        fail("triangle ", t, " edge ", a, "-", b, ": neighbour ", n, " does not hold the reverse edge");
                        continue;
                    }
                    int j = rev->second % 3;
                    if (r.nbr[3 * n + j] != t) fail("neighbours not symmetric: ", t, " -> ", n);
                    if (r.con[3 * n + j] != cf) fail("constrained flag differs on the two sides of ", a, "-", b);
                    parent[find(t)] = find(n);
                    if (cf) ++con_half_interior;
                    if (!cf && t < n) {
                        int d = r.tri[3 * n + (j + 2) % 3];
                        if (incircle(a, b, c, d) > 0)
                            fail("edge ", a, "-", b, " is not locally Delaunay (", d, " inside the circle of ", a, " ",
                                 b, " ", c, ")");
                        if ((t + k) % 11 == 0 && morph_exact::incircle(V(a), V(b), V(c), V(d)) > 0)
                            fail("edge ", a, "-", b, " not Delaunay by the big-integer incircle");
                    }
                }
                if (cf && a < b) {
                    cadj[a].push_back(b);
                    cadj[b].push_back(a);
                } else if (cf && n < 0) {
                    cadj[a].push_back(b);
                    cadj[b].push_back(a);
                }
            }
        long con_edges = con_border + con_half_interior / 2;
        if (con_edges != r.info.num_constrained_edges)
            fail("num_constrained_edges ", r.info.num_constrained_edges, ", output has ", con_edges);
        for (auto &l : cadj) {
            std::sort(l.begin(), l.end());
            l.erase(std::unique(l.begin(), l.end()), l.end());
        }

        // Euler characteristic against components and boundary loops
        long V_used = std::count(used.begin(), used.end(), 1);
        long E = (half + border) / 2;
        long chi = V_used - E + nt;
        long comps = 0;
        for (int t = 0; t < nt; ++t) comps += find(t) == t;
        bool pinched = false;
        for (int v = 0; v < nv; ++v) pinched |= out_border_count[v] > 1;
        if (!pinched) {
            long loops = 0;
            std::vector<char> seen(nv, 0);
            for (int v = 0; v < nv; ++v) {
                if (out_border[v] < 0 || seen[v]) continue;
                ++loops;
                int u = v, steps = 0;
                while (!seen[u] && out_border[u] >= 0 && steps++ <= nv) {
                    seen[u] = 1;
                    u = out_border[u];
                }
                if (u != v) fail("border does not close into loops at vertex ", v);
            }
            if (chi != 2 * comps - loops)
                fail("Euler: V - E + T = ", chi, " but components ", comps, " and border loops ", loops, " give ",
                     2 * comps - loops);
        }
        if (e.euler != INT_MIN && chi != e.euler) fail("V - E + T = ", chi, ", expected ", e.euler);
        if (r.info.num_triangles != nt) fail("info triangle count");

        // Rounding of the long double triangle areas: they cancel badly on slivers of a wide input.
        long double area_noise = 1e-18L * (long double)extent * extent * (nt + 1);
        if (!std::isnan(e.area)) {
            // added boundary vertices are rounded to doubles: allow that much area change
            long double want = e.area, slack = 1e-9L * fabsl(want) + area_noise;
            if (r.info.num_steiner > 0) slack += (long double)tol * extent * (r.info.num_constrained_edges + 1);
            if (fabsl(area - want) > slack)
                fail("kept area ", (double)area, ", expected ", (double)want);
        }

        // convex hull region
        if (e.hull) {
            std::vector<int> h = convex_hull(in);
            long double ha = 0;
            for (size_t i = 1; i + 1 < h.size(); ++i) ha += tri_area(in.P(h[0]), in.P(h[i]), in.P(h[i + 1]));
            if (fabsl(area - ha) > 1e-9L * fabsl(ha) + area_noise)
                fail("triangles cover area ", (double)area, ", the convex hull has ", (double)ha);
            for (int i = 0; i < np; ++i)
                if (!used[rep[i]]) fail("input point ", i, " is in no triangle");
            for (int t = 0; t < nt; ++t)
                for (int k = 0; k < 3; ++k) {
                    if (r.nbr[3 * t + k] >= 0) continue;
                    int a = r.tri[3 * t + k], b = r.tri[3 * t + (k + 1) % 3];
                    bool on = false;
                    for (size_t i = 0; i < h.size() && !on; ++i) {
                        int p = h[i], q = h[(i + 1) % h.size()];
                        auto onl = [&](int v) {
                            if (v < np) return xorient(in.P(p), in.P(q), V(v)) == 0;
                            long double dx = in.P(q)[0] - in.P(p)[0], dy = in.P(q)[1] - in.P(p)[1];
                            long double d = std::fabs((V(v)[0] - in.P(p)[0]) * dy - (V(v)[1] - in.P(p)[1]) * dx) /
                                            std::sqrt(dx * dx + dy * dy);
                            return d <= tol;
                        };
                        on = onl(a) && onl(b);
                    }
                    if (!on) fail("border edge ", a, "-", b, " is not on the convex hull");
                }
        }

        // origins of vertices
        int ns = in.ns();
        for (int v = 0; v < nv; ++v) {
            int s = r.seg_of[v];
            if (v < np) {
                if (s != -1) fail("input point ", v, " reports segment ", s);
                continue;
            }
            if (s < -1 || s >= ns) {
                fail("added vertex ", v, " reports segment ", s, " of ", ns);
                continue;
            }
            if (s == -1) {
                if (!cadj[v].empty()) fail("added vertex ", v, " is on a constrained edge but reports no segment");
                continue;
            }
            double t = r.t_of[v];
            if (!(t > 0 && t < 1)) fail("added vertex ", v, " on segment ", s, " has parameter ", t);
            const double *A = in.P(in.segs[2 * s]), *B = in.P(in.segs[2 * s + 1]);
            double x = A[0] + t * (B[0] - A[0]), y = A[1] + t * (B[1] - A[1]);
            double err = std::max(std::fabs(x - V(v)[0]), std::fabs(y - V(v)[1]));
            if (!(err <= tol + 1e-12 * extent)) fail("added vertex ", v, " is ", err, " away from segment ", s, " at t = ", t);
            if (seg_a(s) != seg_b(s) && !on_seg(s, v)) fail("added vertex ", v, " is not on its segment ", s);
        }

        // segments against constrained edges
        incident.assign(nv, {});
        for (int s = 0; s < ns; ++s) {
            int a = in.segs[2 * s], b = in.segs[2 * s + 1];
            if (a < 0 || b < 0 || a >= np || b >= np || rep[a] == rep[b]) continue;
            incident[rep[a]].push_back(s);
            incident[rep[b]].push_back(s);
        }
        if (e.full_coverage)
            for (int s = 0; s < ns; ++s) {
                if (seg_a(s) == seg_b(s)) continue;
                if (!chain(s))
                    fail("input segment ", s, " (", in.segs[2 * s], "-", in.segs[2 * s + 1],
                         ") is not a chain of constrained output edges");
            }
        for (int u = 0; u < nv; ++u)
            for (int w : cadj[u]) {
                if (w < u) continue;
                if (e.full_coverage && covered.count({u, w})) continue;
                // Not on the path the chain search took: where crossings lie a few hundred ulps
                // apart, a crossing vertex can be within rounding of a third segment, and the
                // search runs through it instead of along the direct edge. Then the edge must
                // still lie on a segment.
                bool ok = false;
                std::vector<int> cand = incident[u];
                cand.insert(cand.end(), incident[w].begin(), incident[w].end());
                if (r.seg_of[u] >= 0) cand.push_back(r.seg_of[u]);
                if (r.seg_of[w] >= 0) cand.push_back(r.seg_of[w]);
                for (int s : cand) ok = ok || (seg_a(s) != seg_b(s) && on_seg(s, u) && on_seg(s, w));
                for (int s = 0; s < ns && !ok; ++s) ok = seg_a(s) != seg_b(s) && on_seg(s, u) && on_seg(s, w);
                if (!ok) fail("constrained edge ", u, "-", w, " lies on no input segment");
            }

        // quality
        double amin = 180, amax = 0;
        int bad = 0;
        for (int t = 0; t < nt; ++t) {
            const double *p = V(r.tri[3 * t]), *q = V(r.tri[3 * t + 1]), *s = V(r.tri[3 * t + 2]);
            double ang = min_angle_deg(p, q, s), ar = (double)tri_area(p, q, s);
            amin = std::min(amin, ang);
            amax = std::max(amax, ar);
            if (e.min_angle > 0 && ang < e.min_angle - 1e-6) ++bad;
            else if (e.max_area > 0 && ar > e.max_area * (1 + 1e-9)) ++bad;
        }
        if (std::fabs(r.info.min_angle_deg - amin) > 1e-6)
            fail("info.min_angle_deg ", r.info.min_angle_deg, ", measured ", amin);
        // morph computes areas in double: on slivers of a wide input that is all it can do
        // (a double cannot be closer than its spacing: 2^-1074 in the subnormal range)
        if (std::isfinite(amax) &&
            std::fabs(r.info.max_area - amax) > 1e-9 * amax + 1e-15 * extent * extent + 2 * 4.9406564584124654e-324)
            fail("info.max_area ", r.info.max_area, ", measured ", amax);
        if (e.min_angle > 0 || e.max_area > 0) {
            int excused = r.info.num_unrefined_small_angle + r.info.num_unrefined_budget;
            if (bad > excused)
                fail(bad, " triangles miss the bound (", e.min_angle, " deg, area ", e.max_area, "), only ", excused,
                     " reported (small angle ", r.info.num_unrefined_small_angle, ", budget ",
                     r.info.num_unrefined_budget, ")");
            // MORPH_PARTIAL means a budget stopped refinement, so something must have stayed
            // unrefined; the converse is not required (the minimum edge length is no budget).
            if (r.status == MORPH_PARTIAL && r.info.num_unrefined_budget + r.info.num_unrefined_small_angle == 0)
                fail("MORPH_PARTIAL with nothing reported unrefined");
            bad_found = bad;
        } else if (r.status != MORPH_OK) {
            fail("status ", (int)r.status, " without refinement");
        }
        return join();
    }

    std::string join() const {
        std::string s;
        for (auto &x : errs) s += (s.empty() ? "" : "; ") + x;
        return s;
    }
};

std::string check(const Input &in, const Result &r, const Expect &e) {
    Checker c(in, r, e);
    return c.run();
}

// Counts failures of one test case and shows the first few in full.
struct Report {
    int runs = 0, failures = 0;
    void operator()(const Input &in, const std::string &what, const std::string &err) {
        ++runs;
        if (err.empty()) return;
        ++failures;
        if (failures <= 4) FAIL_CHECK(in.name << " [" << what << "]: " << err << dump(in));
    }
};

std::set<std::vector<int>> triangle_set(const Result &r) {
    std::set<std::vector<int>> s;
    for (int t = 0; t < r.nt(); ++t) {
        int a = r.tri[3 * t], b = r.tri[3 * t + 1], c = r.tri[3 * t + 2];
        // rotate the smallest index first; winding kept
        if (b < a && b < c) std::tie(a, b, c) = std::make_tuple(b, c, a);
        else if (c < a && c < b) std::tie(a, b, c) = std::make_tuple(c, a, b);
        s.insert({a, b, c});
    }
    return s;
}

bool same_output(const Result &a, const Result &b) {
    return a.status == b.status && a.xy == b.xy && a.tri == b.tri && a.nbr == b.nbr && a.con == b.con &&
           a.seg_of == b.seg_of && a.vop == b.vop && a.t_of.size() == b.t_of.size() &&
           (a.t_of.empty() || memcmp(a.t_of.data(), b.t_of.data(), a.t_of.size() * sizeof(double)) == 0) &&
           memcmp(&a.info, &b.info, sizeof a.info) == 0;
}

// Hull-mode triangulation of an input whose expectations follow from the input alone: the
// crossing status, the whole hull, all segments present. Returns the hull result.
Result hull_run(Report &rep, const Input &in, const SegStats &st, int split = 0) {
    Result r = run(in, opts(MORPH_REGION_HULL, split));
    if (all_collinear(in)) {
        rep(in, "hull, degenerate", check_error(r, MORPH_ERR_DEGENERATE_INPUT));
        return r;
    }
    if (st.proper > 0 && !split) {
        std::string err = check_error(r, MORPH_ERR_INTERSECTING_CONSTRAINTS);
        if (err.empty()) {
            // the named pair must really cross (either diagnostic field pair may carry them)
            std::pair<int, int> p1{std::min(r.diag.segment, r.diag.other_segment), std::max(r.diag.segment, r.diag.other_segment)};
            std::pair<int, int> p2{std::min(r.diag.constraint, r.diag.other_constraint),
                                   std::max(r.diag.constraint, r.diag.other_constraint)};
            if (!st.crossing_pairs.count(p1) && !st.crossing_pairs.count(p2))
                err = "diagnostic names segments " + std::to_string(r.diag.segment) + "/" +
                      std::to_string(r.diag.other_segment) + " (constraint fields " + std::to_string(r.diag.constraint) +
                      "/" + std::to_string(r.diag.other_constraint) + "), which do not cross; e.g. " +
                      std::to_string(st.first) + " and " + std::to_string(st.second) + " do";
        }
        rep(in, "hull, crossing must be rejected", err);
        return r;
    }
    Expect e;
    e.hull = in.holes.empty();
    e.full_coverage = in.holes.empty();
    e.split = split != 0;
    e.euler = in.holes.empty() ? 1 : INT_MIN;
    std::string err = check(in, r, e);
    if (err.empty() && split && st.proper > 0 && r.info.num_steiner < 1) err = "crossings split without a new vertex";
    rep(in, split ? "hull, split crossings" : "hull", err);
    return r;
}

// Enclosed-mode run checked against the hull run of the same input: the kept triangles are a
// subset of the hull's, the area is the expected one.
void enclosed_run(Report &rep, const Input &in, const Result &hull, long double want_area, int want_euler = INT_MIN,
                  int split = 0) {
    Result r = run(in, opts(MORPH_REGION_ENCLOSED, split));
    Expect e;
    e.border_constrained = true;
    e.area = want_area;
    e.euler = want_euler;
    e.split = split != 0;
    std::string err = check(in, r, e);
    if (err.empty() && hull.status == MORPH_OK && r.info.num_steiner == 0 && hull.info.num_steiner == 0) {
        auto hs = triangle_set(hull), es = triangle_set(r);
        for (auto &t : es)
            if (!hs.count(t)) {
                err = "enclosed triangle " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " +
                      std::to_string(t[2]) + " is not a triangle of the hull-mode CDT";
                break;
            }
        if (hull.info.num_constrained_edges < r.info.num_constrained_edges) err = "more constrained edges than the hull run";
    }
    rep(in, "enclosed", err);
}

void refined_run(Report &rep, const Input &in, double angle, double max_area, long double want_area, int region, int split = 0,
                 bool expect_complete = false, int max_steiner = 0) {
    morph_cdt_options o = refine_opts(angle, max_area, region, split);
    o.max_steiner = max_steiner;
    Result r = run(in, o);
    if (getenv("MORPH_TEST_SLOW") && r.ms > atof(getenv("MORPH_TEST_SLOW")))
        MESSAGE(in.name << ": refinement at " << angle << " deg took " << r.ms << " ms, " << r.info.num_steiner
                        << " vertices added, " << status_text(r));
    Expect e;
    e.border_constrained = region == MORPH_REGION_ENCLOSED;
    e.hull = region == MORPH_REGION_HULL && in.holes.empty();
    e.full_coverage = e.hull;
    e.split = true; // refinement vertices on segments are rounded
    e.area = want_area;
    e.min_angle = std::min(angle, 34.0);
    e.max_area = max_area;
    std::string err = check(in, r, e);
    if (err.empty() && expect_complete && (r.status != MORPH_OK || r.info.num_unrefined_small_angle ||
                                           r.info.num_unrefined_budget))
        err = "refinement incomplete on an input without small angles: " + status_text(r) + ", small " +
              std::to_string(r.info.num_unrefined_small_angle) + ", budget " + std::to_string(r.info.num_unrefined_budget);
    char what[96];
    snprintf(what, sizeof what, "refined %.1f deg, area %g", angle, max_area);
    rep(in, what, err);
}

// Star-shaped polygon around (cx, cy), radii in [r0, r1], n vertices at jittered angles.
std::vector<double> star(Rng &g, double cx, double cy, double r0, double r1, int n, double phase = 0) {
    std::vector<double> xy;
    for (int i = 0; i < n; ++i) {
        double a = phase + 6.283185307179586 * (i + 0.8 * g.uni()) / n;
        double rad = r0 + (r1 - r0) * g.uni();
        xy.push_back(cx + rad * std::cos(a));
        xy.push_back(cy + rad * std::sin(a));
    }
    return xy;
}

// Shoelace sums as fans from the first vertex: no cancellation of large absolute coordinates.
long double poly_area(const std::vector<double> &xy) {
    long double a = 0;
    size_t n = xy.size() / 2;
    for (size_t i = 1; i + 1 < n; ++i) a += tri_area(&xy[0], &xy[2 * i], &xy[2 * i + 2]);
    return fabsl(a);
}

long double hull_area(const Input &in) {
    std::vector<int> h = convex_hull(in);
    long double a = 0;
    for (size_t i = 1; i + 1 < h.size(); ++i) a += tri_area(in.P(h[0]), in.P(h[i]), in.P(h[i + 1]));
    return a;
}

Input square_input(double x0, double y0, double x1, double y1) {
    Input in;
    in.loop({x0, y0, x1, y0, x1, y1, x0, y1});
    return in;
}

// ---------------------------------------------------------------------------------------------
// Peer cases

struct PeerFile {
    Input in;
    bool ok = false;
};

PeerFile read_peer(const std::filesystem::path &p) {
    PeerFile f;
    std::ifstream s(p);
    long n = -1, m = -1;
    if (!(s >> n >> m) || n < 0 || m < 0) return f;
    f.in.name = p.filename().string();
    for (long i = 0; i < n; ++i) {
        std::string x, y;
        if (!(s >> x >> y)) return f;
        f.in.add(strtod(x.c_str(), nullptr), strtod(y.c_str(), nullptr));
    }
    for (long i = 0; i < m; ++i) {
        long a, b;
        if (!(s >> a >> b)) return f;
        f.in.seg((int)a, (int)b);
    }
    f.ok = true;
    return f;
}

// The first section of an expected file: triangle count and the number of vertices they use.
bool read_expected(const std::filesystem::path &p, long &triangles, long &vertices) {
    std::ifstream s(p);
    if (!(s >> triangles)) return false;
    long mx = -1;
    for (long i = 0; i < triangles; ++i) {
        long v[6];
        for (long &x : v)
            if (!(s >> x)) return false;
        mx = std::max({mx, v[0], v[1], v[2]});
    }
    vertices = mx + 1;
    return true;
}

std::filesystem::path peer_dir() {
    std::vector<std::string> c;
    if (const char *env = getenv("MORPH_PEER_CASES")) c.push_back(env);
    c.push_back("../shared/peer-cases/cdt");
    c.push_back("/work/shared/peer-cases/cdt");
    for (auto &d : c) {
        std::error_code ec;
        if (std::filesystem::is_directory(std::filesystem::path(d) / "inputs", ec)) return d;
    }
    return {};
}

std::string stem_of(const std::filesystem::path &p) {
    std::string s = p.filename().string();
    return s.substr(0, s.size() - 4);
}

// ---------------------------------------------------------------------------------------------
// Allocator hooks

struct CountingHeap {
    std::atomic<long> live{0}, calls{0};
    long fail_at = -1; // 0-based index of the allocation to refuse
    static void *alloc(void *u, size_t n) {
        auto *h = (CountingHeap *)u;
        long k = h->calls++;
        if (h->fail_at >= 0 && k == h->fail_at) return nullptr;
        size_t *p = (size_t *)malloc(n + 16);
        if (!p) return nullptr;
        p[0] = n;
        ++h->live;
        return (char *)p + 16;
    }
    static void release(void *u, void *ptr) {
        if (!ptr) return;
        auto *h = (CountingHeap *)u;
        --h->live;
        free((char *)ptr - 16);
    }
};

} // namespace

// =============================================================================================
// The hard cases of ../shared/research/cdt-robustness.md, section 2: one test case per row.
// =============================================================================================

TEST_SUITE("cdt") {

TEST_CASE("cdt row 01: fewer than 3 points, or all identical") {
    Report rep;
    std::vector<std::vector<double>> cases = {{}, {0, 0}, {0, 0, 1, 1}, {0, 0, 0, 0}, {0, 0, 0, 0, 0, 0},
                                              {3, 4, 3, 4, 3, 4, 3, 4, 3, 4}, {0, 0, 1, 0, 0, 0}};
    for (auto &c : cases) {
        Input in;
        in.name = "row01 " + std::to_string(c.size() / 2) + " points";
        for (size_t i = 0; i < c.size(); i += 2) in.add(c[i], c[i + 1]);
        rep(in, "hull", check_error(run(in, opts()), MORPH_ERR_DEGENERATE_INPUT));
        rep(in, "enclosed", check_error(run(in, opts(MORPH_REGION_ENCLOSED)), MORPH_ERR_DEGENERATE_INPUT));
    }
    Input many;
    many.name = "row01 100000 identical points";
    for (int i = 0; i < 100000; ++i) many.add(0.25, -7.5);
    rep(many, "hull", check_error(run(many, opts()), MORPH_ERR_DEGENERATE_INPUT));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 02: all points collinear") {
    Report rep;
    Input a;
    a.name = "row02 x axis";
    for (int i = 0; i < 4; ++i) a.add(i, 0);
    rep(a, "hull", check_error(run(a, opts()), MORPH_ERR_DEGENERATE_INPUT));
    a.seg(0, 3);
    rep(a, "hull with segment", check_error(run(a, opts()), MORPH_ERR_DEGENERATE_INPUT));
    Input b;
    b.name = "row02 1000 points on y = 2x + 1 with duplicates";
    for (int i = 0; i < 1000; ++i) b.add(i % 700, 2.0 * (i % 700) + 1);
    rep(b, "hull", check_error(run(b, opts()), MORPH_ERR_DEGENERATE_INPUT));
    // Nearly collinear is not collinear: one triangle of exact positive area.
    Input c;
    c.name = "row02 third point 1e-300 off the line";
    c.add(0, 0);
    c.add(1, 0);
    c.add(2, 1e-300);
    Result r = run(c, opts());
    Expect e;
    e.hull = true;
    rep(c, "hull", check(c, r, e));
    CHECK(r.nt() == 1);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 03: non-finite coordinates are refused with the first bad index") {
    Report rep;
    const double nan = std::nan(""), inf = INFINITY;
    struct C {
        std::vector<double> xy;
        int first;
    } cases[] = {
        {{0, 0, 1, 0, nan, 1, 0, 1}, 2},
        {{inf, 0, 1, 0, 0, 1}, 0},
        {{0, 0, 1, 0, 0, 1, 1, 1, 2, 2, 3, -inf}, 5},
        {{0, 0, 1, nan, 0, 1, nan, 1}, 1},
        {{0, 0, 1, 0, 0, 1, 1, 1, 1e308, -inf}, 4},
    };
    for (auto &c : cases) {
        Input in;
        in.name = "row03 first bad point " + std::to_string(c.first);
        for (size_t i = 0; i < c.xy.size(); i += 2) in.add(c.xy[i], c.xy[i + 1]);
        Result r = run(in, opts());
        std::string err = check_error(r, MORPH_ERR_NON_FINITE);
        if (err.empty() && r.diag.index != c.first)
            err = "diag.index " + std::to_string(r.diag.index) + ", first non-finite point is " + std::to_string(c.first);
        rep(in, "hull", err);
    }
    Input h = square_input(0, 0, 1, 1);
    h.name = "row03 non-finite hole seed";
    h.hole(nan, 0.5);
    rep(h, "enclosed", check_error(run(h, opts(MORPH_REGION_ENCLOSED)), MORPH_ERR_NON_FINITE));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 04: coordinates far outside the usual exponent range") {
    Report rep;
    Rng g(4);
    Input base;
    base.name = "row04 base";
    for (int i = 0; i < 200; ++i) base.add(g.sym(), g.sym());
    Result rb = run(base, opts());
    Expect e;
    e.hull = true;
    rep(base, "hull", check(base, rb, e));
    auto tb = triangle_set(rb);
    // Power-of-two scalings are exact: the Delaunay triangulation of generic points is unique,
    // so the same triangles must come out.
    for (int p : {530, -530, 664, -664, 1000, -1000}) {
        Input s = base;
        s.name = "row04 scaled by 2^" + std::to_string(p);
        for (double &v : s.pts) v = std::ldexp(v, p);
        Result r = run(s, opts());
        std::string err = check(s, r, e);
        if (err.empty() && triangle_set(r) != tb) err = "triangles differ from the unscaled input's";
        rep(s, "hull", err);
    }
    // Decimal scalings round; the output must still be valid, with the same triangle count.
    for (double f : {1e160, 1e-160, 1e200, 1e-200, 1e300, 1e-300}) {
        Input s = base;
        char nm[64];
        snprintf(nm, sizeof nm, "row04 scaled by %g", f);
        s.name = nm;
        for (double &v : s.pts) v *= f;
        Result r = run(s, opts());
        std::string err = check(s, r, e);
        if (err.empty() && r.nt() != rb.nt()) err = "triangle count " + std::to_string(r.nt()) + " vs " + std::to_string(rb.nt());
        rep(s, "hull", err);
    }
    // Refinement of a tiny and of a huge domain behaves like that of a unit one.
    for (int p : {-600, 0, 600}) {
        Input s = square_input(0, 0, std::ldexp(1.0, p), std::ldexp(1.0, p));
        s.add(std::ldexp(0.3, p), std::ldexp(0.6, p));
        s.name = "row04 refined square 2^" + std::to_string(p);
        refined_run(rep, s, 30, 0, std::ldexp((long double)1, 2 * p), MORPH_REGION_ENCLOSED, 0, true);
    }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 05: huge offset, tiny extent") {
    Report rep;
    Input in;
    in.name = "row05 20x20 grid at (6247133, 7e6), spacing 1e-6";
    const double x0 = 6247133, y0 = 7e6, h = 1e-6;
    for (int j = 0; j < 20; ++j)
        for (int i = 0; i < 20; ++i) in.add(x0 + i * h, y0 + j * h);
    // the outer ring of the grid as a closed boundary
    std::vector<int> ring;
    for (int i = 0; i < 19; ++i) ring.push_back(i);
    for (int j = 0; j < 19; ++j) ring.push_back(19 + 20 * j);
    for (int i = 19; i > 0; --i) ring.push_back(19 * 20 + i);
    for (int j = 19; j > 0; --j) ring.push_back(20 * j);
    for (size_t k = 0; k < ring.size(); ++k) in.seg(ring[k], ring[(k + 1) % ring.size()]);
    SegStats st = analyse(in);
    Result hr = hull_run(rep, in, st);
    long double A = hull_area(in);
    enclosed_run(rep, in, hr, A, 1);
    refined_run(rep, in, 25, 0, A, MORPH_REGION_ENCLOSED, 0, true);
    double cell = (in.P(1)[0] - in.P(0)[0]) * (in.P(20)[1] - in.P(0)[1]);
    refined_run(rep, in, 25, cell / 8, A, MORPH_REGION_ENCLOSED, 0, true);
    Rng g(5);
    Input cloud;
    cloud.name = "row05 300 random points in a 1e-6 box at 6247133";
    for (int i = 0; i < 300; ++i) cloud.add(x0 + g.uni() * h, -y0 + g.uni() * h);
    hull_run(rep, cloud, analyse(cloud));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 06: exact duplicate points") {
    Report rep;
    Input in;
    in.name = "row06 duplicates with segments through them";
    in.add(0, 0);  // 0
    in.add(1, 0);  // 1
    in.add(0, 1);  // 2
    in.add(0, 0);  // 3 = 0
    in.add(1, 1);  // 4
    in.add(1, 0);  // 5 = 1
    in.add(1, 0);  // 6 = 1
    in.seg(3, 5);  // the edge 0-1 named through duplicates
    in.seg(2, 6);
    Result r = run(in, opts());
    Expect e;
    e.hull = e.full_coverage = true;
    std::string err = check(in, r, e);
    if (err.empty() && (r.info.num_duplicates != 3 || r.nt() != 2 || r.info.num_constrained_edges != 2))
        err = "duplicates " + std::to_string(r.info.num_duplicates) + ", triangles " + std::to_string(r.nt()) +
              ", constrained " + std::to_string(r.info.num_constrained_edges);
    rep(in, "hull, merged", err);
    morph_cdt_options o = opts();
    o.reject_duplicates = 1;
    Result rj = run(in, o);
    if (rj.status >= 0) rep(in, "reject_duplicates", "duplicates accepted: " + status_text(rj));
    else rep(in, "reject_duplicates", check_error(rj, rj.status));
    Input big = square_input(0, 0, 1, 1);
    big.name = "row06 square plus 100000 copies of its centre";
    for (int i = 0; i < 100000; ++i) big.add(0.5, 0.5);
    Result rb = run(big, opts(MORPH_REGION_ENCLOSED));
    Expect eb;
    eb.border_constrained = true;
    eb.area = 1;
    err = check(big, rb, eb);
    if (err.empty() && (rb.nt() != 4 || rb.info.num_duplicates != 99999)) err = "expected 4 triangles, 99999 duplicates";
    rep(big, "enclosed", err);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 07: near-duplicates 1e-17 apart stay distinct") {
    Report rep;
    Input in = square_input(0, 0, 1, 1);
    in.name = "row07";
    in.add(1e-3, 1e-3);
    in.add(1e-3 + 1e-17, 1e-3);
    in.add(1e-3, 1e-3 + 1e-17);
    in.add(1e-3 + 1e-17, 1e-3 + 1e-17);
    in.add(0.5, 0.5);
    in.add(std::nextafter(0.5, 1.0), 0.5);
    Result r = run(in, opts(MORPH_REGION_ENCLOSED));
    Expect e;
    e.border_constrained = true;
    e.area = 1;
    std::string err = check(in, r, e);
    if (err.empty() && (r.info.num_duplicates != 0 || r.nt() != 2 * in.np() - 4 - 2))
        err = "points were merged or dropped: " + std::to_string(r.nt()) + " triangles";
    if (err.empty() && !(r.info.min_angle_deg > 0))
        err = "info.min_angle_deg " + std::to_string(r.info.min_angle_deg) + " for triangles of positive area";
    rep(in, "enclosed", err);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 08: a point extremely close to an edge") {
    Report rep;
    struct C {
        double y;
        int triangles;
    } cases[] = {{1e-17, 3}, {-1e-17, 2}, {0.0, 2}, {1e-300, 3}, {-4.9e-324, 2}};
    for (auto &c : cases) {
        Input in;
        char nm[64];
        snprintf(nm, sizeof nm, "row08 (0.5, %g)", c.y);
        in.name = nm;
        in.add(0, 0);
        in.add(1, 0);
        in.add(1, 1);
        in.add(0.5, c.y);
        Result r = run(in, opts());
        Expect e;
        e.hull = true;
        std::string err = check(in, r, e);
        if (err.empty() && r.nt() != c.triangles)
            err = std::to_string(r.nt()) + " triangles, expected " + std::to_string(c.triangles);
        rep(in, "hull", err);
        // with the nearby edge as a constraint: not split at the point unless exactly on it
        in.seg(0, 1);
        SegStats st = analyse(in);
        hull_run(rep, in, st);
    }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 09: vertices exactly on a constraint split it") {
    Report rep;
    Input in;
    in.name = "row09";
    in.add(0, 1);
    in.add(14, 1);
    in.add(6, 1);
    in.add(8, 1);
    in.add(7, 3);
    in.add(7, -2);
    in.add(3, 1 + 1e-15); // close, not on it
    in.seg(0, 1);
    Result r = hull_run(rep, in, analyse(in));
    if (r.status == MORPH_OK && (r.info.num_constrained_edges != 3 || r.info.num_steiner != 0))
        rep(in, "pieces", "constrained edges " + std::to_string(r.info.num_constrained_edges) + ", steiner " +
                              std::to_string(r.info.num_steiner) + "; expected 3 and 0");
    // a long segment through many collinear points, in a shuffled order
    Input l;
    l.name = "row09 segment through 99 collinear points";
    l.add(0, 0);
    l.add(300, 100);
    Rng g(9);
    std::vector<int> k(99);
    std::iota(k.begin(), k.end(), 1);
    for (int i = 98; i > 0; --i) std::swap(k[i], k[g.below(i + 1)]);
    for (int i : k) l.add(3.0 * i, 1.0 * i);
    l.add(150, 80);
    l.add(150, -80);
    l.seg(0, 1);
    Result rl = hull_run(rep, l, analyse(l));
    if (rl.status == MORPH_OK && rl.info.num_constrained_edges != 100) rep(l, "pieces", "expected 100 constrained edges");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 10: a point that lies on a constraint inserted in the same call") {
    Report rep;
    Input in;
    in.name = "row10 (#204 as one batch)";
    in.add(0, 0);
    in.add(2, 0);
    in.add(1, 0);
    in.add(1, 2);
    in.seg(0, 1);
    in.seg(2, 3);
    Result r = hull_run(rep, in, analyse(in));
    if (r.status == MORPH_OK && (r.nt() != 2 || r.info.num_constrained_edges != 3))
        rep(in, "counts", "expected 2 triangles, 3 constrained edges (0-2, 2-1, 2-3)");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 11: collinear overlapping constraints") {
    Report rep;
    Input in;
    in.name = "row11 partial, nested and repeated overlaps";
    in.add(0, 0);
    in.add(2, 0);
    in.add(1, 0);
    in.add(3, 0);
    in.add(1.5, 1);
    in.add(1.5, -1);
    in.add(0.5, 0);
    in.seg(0, 1);
    in.seg(2, 3);
    in.seg(0, 3); // contains both
    in.seg(6, 2); // inside the first
    in.seg(1, 0); // the first again, reversed
    Result r = hull_run(rep, in, analyse(in));
    if (r.status == MORPH_OK && r.info.num_constrained_edges != 4)
        rep(in, "pieces", "expected 4 constrained pieces on the axis, got " + std::to_string(r.info.num_constrained_edges));
    // Two squares sharing an edge, each its own loop: each is enclosed once, both kept.
    Input two;
    two.name = "row11 two loops sharing an edge";
    two.add(0, 0);
    two.add(1, 0);
    two.add(1, 1);
    two.add(0, 1);
    two.add(2, 0);
    two.add(2, 1);
    for (int k = 0; k < 4; ++k) two.seg(k, (k + 1) % 4);
    two.seg(1, 4);
    two.seg(4, 5);
    two.seg(5, 2);
    two.seg(2, 1);
    Result h2 = hull_run(rep, two, analyse(two));
    enclosed_run(rep, two, h2, 2.0, 1);
    // A hole loop lying partly on the boundary (a notch): the notch is enclosed twice, removed.
    Input notch = square_input(0, 0, 4, 4);
    notch.name = "row11 notch loop sharing part of the boundary";
    notch.loop({1, 0, 3, 0, 3, 1, 1, 1});
    Result hn = hull_run(rep, notch, analyse(notch));
    enclosed_run(rep, notch, hn, 14.0, 1);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 12: duplicate constraint edges and self-loops") {
    Report rep;
    Input in = square_input(0, 0, 1, 1);
    in.name = "row12";
    in.add(0.5, 0.5);
    in.add(0.5, 0.5); // duplicate of 4
    in.seg(2, 2);     // self-loop
    in.seg(4, 5);     // self-loop through a merged duplicate
    in.seg(0, 1);     // repeated boundary edge (hull mode: one constrained edge)
    in.seg(4, 4);
    Result r = hull_run(rep, in, analyse(in));
    if (r.status == MORPH_OK && r.info.num_constrained_edges != 4)
        rep(in, "counts", "expected the 4 boundary edges constrained, got " + std::to_string(r.info.num_constrained_edges));
    Input l = square_input(0, 0, 1, 1);
    l.name = "row12 self-loops in an enclosed square";
    l.add(0.25, 0.75);
    l.seg(4, 4);
    l.seg(1, 1);
    Result hl = hull_run(rep, l, analyse(l));
    enclosed_run(rep, l, hl, 1.0, 1);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 13: out-of-range and malformed arguments") {
    Report rep;
    Input in = square_input(0, 0, 1, 1);
    in.name = "row13 segment (0, 7) of 4 points";
    in.seg(0, 7);
    Result r = run(in, opts());
    std::string err = check_error(r, MORPH_ERR_INVALID_ARGUMENT);
    if (err.empty() && r.diag.segment != 4 && r.diag.index != 4)
        err = "diagnostic does not name segment 4 (segment " + std::to_string(r.diag.segment) + ", index " +
              std::to_string(r.diag.index) + ")";
    rep(in, "hull", err);
    Input n = square_input(0, 0, 1, 1);
    n.name = "row13 segment (-1, 2)";
    n.seg(-1, 2);
    rep(n, "hull", check_error(run(n, opts()), MORPH_ERR_INVALID_ARGUMENT));

    // null and negative arguments
    double pts[] = {0, 0, 1, 0, 0, 1};
    int segs[] = {0, 1, 1, 2, 2, 0};
    morph_cdt_input ci;
    memset(&ci, 0, sizeof ci);
    ci.points = pts;
    ci.num_points = 3;
    morph_cdt *cdt = nullptr;
    morph_diagnostic d;
    CHECK(morph_triangulate(nullptr, nullptr, &cdt, &d) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(cdt == nullptr);
    CHECK(morph_triangulate(&ci, nullptr, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    morph_cdt_input bad = ci;
    bad.num_points = -3;
    CHECK(morph_triangulate(&bad, nullptr, &cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    bad = ci;
    bad.points = nullptr;
    CHECK(morph_triangulate(&bad, nullptr, &cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    bad = ci;
    bad.num_segments = 1;
    CHECK(morph_triangulate(&bad, nullptr, &cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    bad.segments = segs;
    bad.num_segments = -1;
    CHECK(morph_triangulate(&bad, nullptr, &cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    bad = ci;
    bad.num_holes = 2;
    CHECK(morph_triangulate(&bad, nullptr, &cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    morph_cdt_options o = opts();
    o.region = (morph_region_mode)7;
    CHECK(morph_triangulate(&ci, &o, &cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(cdt == nullptr);
    // NULL options (enclosed region) and NULL diag are allowed
    ci.segments = segs;
    ci.num_segments = 3;
    REQUIRE(morph_triangulate(&ci, nullptr, &cdt, nullptr) == MORPH_OK);
    morph_cdt_info info;
    CHECK(morph_cdt_get_info(cdt, &info) == MORPH_OK);
    CHECK(morph_cdt_get_info(cdt, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_cdt_get_info(nullptr, &info) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_cdt_copy(cdt, nullptr, nullptr, nullptr, nullptr) == MORPH_OK);
    CHECK(morph_cdt_copy(nullptr, nullptr, nullptr, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_cdt_copy_origins(cdt, nullptr, nullptr, nullptr) == MORPH_OK);
    CHECK(morph_cdt_copy_origins(nullptr, nullptr, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    morph_cdt_destroy(cdt);
    morph_cdt_destroy(nullptr);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 14: two constraints crossing properly") {
    Report rep;
    Input in;
    in.name = "row14 square diagonals";
    in.add(0, 0);
    in.add(2, 2);
    in.add(0, 2);
    in.add(2, 0);
    in.seg(0, 1);
    in.seg(2, 3);
    Result r = run(in, opts());
    std::string err = check_error(r, MORPH_ERR_INTERSECTING_CONSTRAINTS);
    if (err.empty()) {
        bool named = (std::min(r.diag.segment, r.diag.other_segment) == 0 && std::max(r.diag.segment, r.diag.other_segment) == 1) ||
                     (std::min(r.diag.constraint, r.diag.other_constraint) == 0 &&
                      std::max(r.diag.constraint, r.diag.other_constraint) == 1);
        if (!named) err = "diagnostic does not name segments 0 and 1";
        else if (std::fabs(r.diag.x - 1) > 1e-12 || std::fabs(r.diag.y - 1) > 1e-12)
            err = "diagnostic location (" + std::to_string(r.diag.x) + ", " + std::to_string(r.diag.y) +
                  ") is not the crossing (1, 1)";
    }
    rep(in, "default", err);
    Result s = hull_run(rep, in, analyse(in), 1);
    if (s.status == MORPH_OK) {
        std::string e2;
        if (s.info.num_steiner != 1 || s.nv() != 5) e2 = "expected one new vertex";
        else if (s.xy[8] != 1 || s.xy[9] != 1) e2 = "the new vertex is not at (1, 1)";
        else if (s.nt() != 4 || s.info.num_constrained_edges != 4) e2 = "expected 4 triangles and 4 constrained edges";
        else if ((s.seg_of[4] != 0 && s.seg_of[4] != 1) || std::fabs(s.t_of[4] - 0.5) > 1e-15)
            e2 = "origin of the crossing vertex: segment " + std::to_string(s.seg_of[4]) + ", t " + std::to_string(s.t_of[4]);
        rep(in, "split counts", e2);
    }
    // One constraint crossed by another that is given twice (once reversed), at a point that is
    // not a double: one crossing, so one new vertex.
    for (int variant = 0; variant < 3; ++variant) {
        Input d;
        const char *names[] = {"row14 crossing segment repeated", "row14 crossing segment repeated reversed",
                               "row14 first segment repeated after the crossing one"};
        d.name = names[variant];
        d.add(0, 0);
        d.add(1, 3);
        d.add(0, 1);
        d.add(3, 0);
        d.seg(0, 1);
        d.seg(2, 3);
        if (variant == 0) d.seg(2, 3);
        else if (variant == 1) d.seg(3, 2);
        else d.seg(0, 1);
        Result r2 = hull_run(rep, d, analyse(d), 1);
        if (r2.status == MORPH_OK && r2.info.num_steiner != 1)
            rep(d, "counts", "one crossing point (0.3, 0.9), but " + std::to_string(r2.info.num_steiner) + " new vertices");
    }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 15: crossings of nearly parallel constraints") {
    Report rep;
    Rng g(15);
    for (int it = 0; it < scaled(300); ++it) {
        Input in;
        in.name = "row15 #" + std::to_string(it);
        double eps = std::ldexp(1.0, -g.range(20, 52));
        // two long segments crossing at a tiny angle, points scattered in and around the band
        double ya = g.sym() * eps, yc = g.sym() * eps, yb = g.sym() * eps, yd = g.sym() * eps;
        if (ya == yc || yb == yd) continue;
        if ((ya < yc) == (yb < yd)) std::swap(yb, yd); // opposite order at the two ends: they cross
        in.add(0, ya);
        in.add(1, yb);
        in.add(0, yc);
        in.add(1, yd);
        in.seg(0, 1);
        in.seg(2, 3);
        int extra = g.range(0, 12);
        for (int k = 0; k < extra; ++k) in.add(g.uni(), g.sym() * 3 * eps);
        in.add(0.5, 1);
        in.add(0.5, -1);
        SegStats st = analyse(in);
        hull_run(rep, in, st, 0);
        hull_run(rep, in, st, 1);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 16: a crossing on an existing vertex or next to a constraint end") {
    Report rep;
    Input x;
    x.name = "row16 diagonals through an input vertex";
    x.add(0, 0);
    x.add(2, 2);
    x.add(0, 2);
    x.add(2, 0);
    x.add(1, 1);
    x.seg(0, 1);
    x.seg(2, 3);
    SegStats st = analyse(x);
    CHECK(st.proper == 0);
    for (int split = 0; split < 2; ++split) {
        Result r = hull_run(rep, x, st, split);
        if (r.status == MORPH_OK && (r.info.num_steiner != 0 || r.info.num_constrained_edges != 4))
            rep(x, "counts", "expected no new vertex and 4 constrained edges");
    }
    Input n;
    n.name = "row16 crossing 1e-17 from a constraint end";
    n.add(0, 0);
    n.add(2, 0);
    n.add(1, -1);
    n.add(1, 1e-17);
    n.add(1, 3);
    n.seg(0, 1);
    n.seg(2, 3);
    SegStats sn = analyse(n);
    CHECK(sn.proper == 1);
    hull_run(rep, n, sn, 0);
    Result rn = hull_run(rep, n, sn, 1);
    if (rn.status == MORPH_OK && rn.info.num_steiner != 1) rep(n, "counts", "expected one new vertex");
    Input t;
    t.name = "row16 T-junction: a constraint ending on another";
    t.add(0, 0);
    t.add(2, 0);
    t.add(1, -1);
    t.add(1, 0);
    t.add(1, 2);
    t.seg(0, 1);
    t.seg(2, 3);
    Result rt = hull_run(rep, t, analyse(t), 0);
    if (rt.status == MORPH_OK && (rt.info.num_steiner != 0 || rt.info.num_constrained_edges != 3))
        rep(t, "counts", "expected the T split at the vertex: 3 constrained edges, no new vertex");
    CHECK(rep.failures == 0);
}

// A crossing within rounding of an earlier crossing vertex is routed through it
TEST_CASE("cdt row 17: three nearly concurrent constraints") {
    Report rep;
    for (int variant = 0; variant < 3; ++variant) {
        Input in = square_input(-2, -2, 2, 2);
        in.name = "row17 variant " + std::to_string(variant);
        int a = in.add(-1, -1), b = in.add(1, 1), c = in.add(-1, 1), d = in.add(1, -1);
        double off = variant == 0 ? 0 : variant == 1 ? 3e-16 : 1e-9;
        int e = in.add(-1, 1e-15 + off), f = in.add(1, -1e-15);
        in.seg(a, b);
        in.seg(c, d);
        in.seg(e, f);
        SegStats st = analyse(in);
        Result h = hull_run(rep, in, st, 1);
        if (variant == 0 && h.status == MORPH_OK && h.info.num_steiner != 1)
            rep(in, "concurrent", "three segments through one point need one new vertex, got " +
                                      std::to_string(h.info.num_steiner));
        auto t0 = std::chrono::steady_clock::now();
        refined_run(rep, in, 25, 0, 16, MORPH_REGION_ENCLOSED, 1);
        double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        CHECK_MESSAGE(s < 60, "refinement near a near-concurrent crossing took " << s << " s");
    }
    // Exactly concurrent at a point that is not a double: (0,0)-(2.5,0.5) crosses the
    // overlapping pair (1.5,0)-(2,1) and (1.5,0)-(2.5,2) at (5/3, 1/3).
    Input c;
    c.name = "row17 overlapping pair crossed at (5/3, 1/3)";
    c.add(0, 0);
    c.add(2.5, 0.5);
    c.add(1.5, 0);
    c.add(2, 1);
    c.add(2.5, 2);
    c.add(0, 2);
    c.seg(0, 1);
    c.seg(2, 3);
    c.seg(2, 4);
    Result rc = hull_run(rep, c, analyse(c), 1);
    if (rc.status == MORPH_OK && rc.info.num_steiner != 1)
        rep(c, "counts", "one crossing point, but " + std::to_string(rc.info.num_steiner) + " new vertices");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 18: hanging edges and loops in the pseudo-polygons") {
    Report rep;
    // #154 (2) and (3), transcribed in the peer-case README
    Input a;
    a.name = "row18 #154(2)";
    double p2[] = {2.0, -2.18933983E-5, -0.0896810815, -2.18407786E-5, -2.19008489E-5, -7.64692231E-6,
                   8.73939061E-5, 0.00568488613, -0.00142463227, -0.00142461748, -7.67273832E-6, 8.7602064E-5,
                   0.00569847599, -0.00142463227, -2.18156383E-5, -7.6295637E-6};
    for (int i = 0; i < 8; ++i) a.add(p2[2 * i], p2[2 * i + 1]);
    a.seg(0, 1);
    Input b;
    b.name = "row18 #154(3)";
    double p3[] = {-2.0, 1.47656155, -6.40527344, -40.4999084, 0.0, -7.96960115, -2.00152564, 1.46877956,
                   -2.70361328, -7.99999619, -2.70465064, -7.99901962, -7.97778273, -19.3754253, 7.96885204,
                   -5.37488127, -7.97180128, -39.7499695};
    for (int i = 0; i < 9; ++i) b.add(p3[2 * i], p3[2 * i + 1]);
    b.seg(0, 8);
    std::filesystem::path dir = peer_dir();
    for (Input *in : {&a, &b}) {
        for (int as_float = 0; as_float < 2; ++as_float) {
            Input v = *in;
            if (as_float) {
                v.name += " (float coordinates)";
                for (double &x : v.pts) x = (double)(float)x;
            }
            // (expected/154_*.txt keep CDT's super-triangle, so their counts say nothing here)
            hull_run(rep, v, analyse(v));
        }
    }
    // the peer files of this row, when present
    if (!dir.empty())
        for (const char *nm : {"Hanging.txt", "Hanging2.txt", "hanging3.txt", "double-hanging.txt", "triple-hanging.txt",
                               "triple-hanging-flipped.txt", "issue-142-double-hanging-edge.txt", "ProblematicCase1.txt",
                               "HangingIntersection.txt"}) {
            PeerFile f = read_peer(dir / "inputs" / nm);
            if (!f.ok) continue;
            SegStats st = analyse(f.in);
            hull_run(rep, f.in, st, 0);
            if (st.proper) hull_run(rep, f.in, st, 1);
        }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 19: holes, islands in holes, touching boundaries, hole seeds") {
    Report rep;
    // square 10x10, hole 6x6, island 2x2 in the hole
    Input in = square_input(0, 0, 10, 10);
    in.name = "row19 island in a lake";
    in.loop({2, 2, 8, 2, 8, 8, 2, 8});
    in.loop({4, 4, 6, 4, 6, 6, 4, 6});
    Result h = hull_run(rep, in, analyse(in));
    enclosed_run(rep, in, h, 100 - 36 + 4, 0 + 1);
    refined_run(rep, in, 28, 0, 68, MORPH_REGION_ENCLOSED, 0, true);
    refined_run(rep, in, 20, 0.5, 68, MORPH_REGION_ENCLOSED, 0, true);
    // the same with a hole seed in the lake: hull mode keeps everything but the lake
    Input s = in;
    s.name = "row19 island in a lake, lake removed by a seed, hull mode";
    s.hole(3, 3);
    Result rs = run(s, opts(MORPH_REGION_HULL));
    Expect es;
    es.area = 100 - 32;
    rep(s, "hull with seed", check(s, rs, es));
    // seed inside the island: enclosed mode minus the island
    Input si = in;
    si.name = "row19 seed in the island";
    si.hole(5, 5);
    Result ri = run(si, opts(MORPH_REGION_ENCLOSED));
    Expect ei;
    ei.border_constrained = true;
    ei.area = 64;
    rep(si, "enclosed with seed", check(si, ri, ei));
    // a hole touching the boundary at a vertex, another touching it along an edge's interior
    Input t = square_input(0, 0, 10, 10);
    t.name = "row19 holes touching the boundary";
    t.loop({0, 0, 3, 1, 1, 3});        // shares the corner (0,0)
    t.loop({5, 10, 6, 8, 7, 10});      // two vertices on the top edge's interior
    t.loop({10, 4, 8, 5, 10, 6});      // on the right edge
    t.loop({3, 1, 5, 1, 4, 2});        // touches the first hole at (3,1)
    Result ht = hull_run(rep, t, analyse(t));
    double holes = 4 + 2 + 2 + 1;
    enclosed_run(rep, t, ht, 100 - holes);
    refined_run(rep, t, 25, 0, 100 - holes, MORPH_REGION_ENCLOSED);
    // the same holes removed by seeds instead of by parity
    Input ts = t;
    ts.name = "row19 touching holes by seeds";
    ts.hole(1, 1);
    ts.hole(6, 9.5);
    ts.hole(9.5, 5);
    ts.hole(4, 1.5);
    Result rts = run(ts, opts(MORPH_REGION_HULL));
    Expect ets;
    ets.area = 100 - holes;
    rep(ts, "hull with seeds", check(ts, rts, ets));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 19b: a plate with a grid of holes, some sharing edges") {
    Report rep;
    Input in = square_input(0, 0, 20, 20);
    in.name = "row19b plate with 8x8 holes";
    double removed = 0;
    std::vector<std::pair<double, double>> centres;
    for (int j = 0; j < 8; ++j) {
        double y0 = 1.5 + 2.2 * j, right = 0;
        for (int i = 0; i < 8; ++i) {
            // column 3 starts where column 2 ends: the two loops share an edge
            double x0 = i == 3 ? right : 1.5 + 2.2 * i, w = i == 2 ? 1.2 : 1.0;
            right = x0 + w;
            in.loop({x0, y0, right, y0, right, y0 + 1, x0, y0 + 1});
            removed += w;
            centres.push_back({x0 + w / 2, y0 + 0.5});
        }
    }
    SegStats st = analyse(in);
    CHECK(st.proper == 0);
    CHECK(st.overlaps == 8);
    Result h = hull_run(rep, in, st);
    enclosed_run(rep, in, h, 400 - removed);
    refined_run(rep, in, 30, 0, 400 - removed, MORPH_REGION_ENCLOSED, 0, true);
    refined_run(rep, in, 25, 0.05, 400 - removed, MORPH_REGION_ENCLOSED, 0, true);
    // the same holes removed by seeds, in hull mode
    Input s = in;
    s.name += ", seeds";
    for (auto &c : centres) s.hole(c.first, c.second);
    Result rs = run(s, opts(MORPH_REGION_HULL));
    Expect es;
    es.area = 400 - removed;
    rep(s, "hull with 64 seeds", check(s, rs, es));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 20: constraints that enclose nothing") {
    Report rep;
    Input in;
    in.name = "row20 open polyline";
    in.add(0, 0);
    in.add(1, 0);
    in.add(1, 1);
    in.add(0, 1);
    in.seg(0, 1);
    in.seg(1, 2);
    in.seg(2, 3);
    rep(in, "enclosed", check_error(run(in, opts(MORPH_REGION_ENCLOSED)), MORPH_ERR_NO_INTERIOR));
    hull_run(rep, in, analyse(in));
    Input p;
    p.name = "row20 points only";
    p.add(0, 0);
    p.add(1, 0);
    p.add(0, 1);
    rep(p, "enclosed", check_error(run(p, opts(MORPH_REGION_ENCLOSED)), MORPH_ERR_NO_INTERIOR));
    Input all = square_input(0, 0, 1, 1);
    all.name = "row20 the only region removed by a seed";
    all.hole(0.5, 0.5);
    rep(all, "enclosed", check_error(run(all, opts(MORPH_REGION_ENCLOSED)), MORPH_ERR_NO_INTERIOR));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 21: a thin slit") {
    Report rep;
    // The slit is cut out of the square: the kept region has no small angle (the tip is a
    // reflex corner), only a small local feature size near the slit; refinement must finish.
    Input in;
    in.name = "row21 square with a 2e-4 wide V slit";
    in.loop({0, 0, 1, 0, 1, 1, 0.5001, 1, 0.5, 0.5, 0.4999, 1, 0, 1});
    long double A = 1 - (long double)tri_area(in.P(5), in.P(4), in.P(3));
    Result h = hull_run(rep, in, analyse(in));
    enclosed_run(rep, in, h, A, 1);
    for (double ang : {20.0, 25.0, 28.0}) refined_run(rep, in, ang, 0, A, MORPH_REGION_ENCLOSED, 0, true);
    refined_run(rep, in, 20, 0.001, A, MORPH_REGION_ENCLOSED, 0, true);
    // The slit itself as the region (a 0.023 degree needle), and as an island inside the slit
    // square: its tip angle cannot be improved and must be reported.
    Input needle;
    needle.name = "row21 the slit as a needle";
    needle.loop({0.4999, 1, 0.5, 0.5, 0.5001, 1});
    Input both = in;
    both.name = "row21 square with a slit, the slit filled by a second loop on the same edges";
    both.loop({0.4999, 1, 0.5, 0.5, 0.5001, 1});
    for (Input *x : {&needle, &both}) {
        // (in `both` the slit is enclosed once, by its own loop: kept, so the whole square is)
        long double want = x == &needle ? fabsl(tri_area(needle.P(0), needle.P(1), needle.P(2))) : 1.0L;
        for (double ang : {20.0, 30.0}) {
            Result r = run(*x, refine_opts(ang));
            Expect e;
            e.border_constrained = true;
            e.split = true;
            e.area = want;
            e.min_angle = ang;
            std::string err = check(*x, r, e);
            if (err.empty() && x == &needle && r.info.num_unrefined_small_angle == 0)
                err = "the needle's 0.023 degree tip must be reported as a small input angle (small " +
                      std::to_string(r.info.num_unrefined_small_angle) + ", budget " +
                      std::to_string(r.info.num_unrefined_budget) + ")";
            if (err.empty() && x == &needle && r.info.min_angle_deg > 0.0230)
                err = "a triangle at the tip keeps the input angle, yet the smallest angle is " +
                      std::to_string(r.info.min_angle_deg);
            rep(*x, "refined " + std::to_string((int)ang), err);
        }
    }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 22: a bounding box of 1e-11 (#174)") {
    Report rep;
    Input in;
    in.name = "row22 #174";
    in.add(45802.2779561576462583616375923, 169208.540894783218391239643097);
    in.add(45802.2779561576317064464092255, 169208.540894783218391239643097);
    in.add(45802.2779561576462583616375923, 169208.540894783247495070099831);
    Result r = hull_run(rep, in, analyse(in));
    if (r.status == MORPH_OK && r.nt() != 1) rep(in, "count", "expected exactly 1 triangle");
    rep(in, "enclosed", check_error(run(in, opts(MORPH_REGION_ENCLOSED)), MORPH_ERR_NO_INTERIOR));
    in.seg(0, 1);
    in.seg(1, 2);
    in.seg(2, 0);
    refined_run(rep, in, 20, 0, (double)std::fabs(tri_area(in.P(0), in.P(1), in.P(2))), MORPH_REGION_ENCLOSED);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 23: huge identical coordinates (#154 1)") {
    Report rep;
    Input two;
    two.name = "row23 (0,1e38) (1,1e38)";
    two.add(0, 1e38);
    two.add(1, 1e38);
    rep(two, "hull", check_error(run(two, opts()), MORPH_ERR_DEGENERATE_INPUT));
    Input line = two;
    line.name = "row23 three on y = 1e38";
    line.add(2, 1e38);
    rep(line, "hull", check_error(run(line, opts()), MORPH_ERR_DEGENERATE_INPUT));
    Input tri = two;
    tri.name = "row23 third point one ulp above 1e38";
    tri.add(0.5, std::nextafter(1e38, INFINITY));
    Result r = hull_run(rep, tri, analyse(tri));
    if (r.status == MORPH_OK && r.nt() != 1) rep(tri, "count", "expected 1 triangle");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 24: cocircular points and integer grids") {
    Report rep;
    Input g;
    g.name = "row24 200x200 integer grid";
    for (int j = 0; j < 200; ++j)
        for (int i = 0; i < 200; ++i) g.add(i, j);
    Result r = hull_run(rep, g, analyse(g));
    if (r.status == MORPH_OK && r.nt() != 2 * 40000 - 796 - 2) rep(g, "count", "expected 2n - h - 2 = 79202 triangles");
    // all lattice points of x^2 + y^2 = 5525^2: 180 exactly cocircular points
    Input c;
    c.name = "row24 lattice points of a circle of radius 5525";
    const long R = 5525;
    for (long x = -R; x <= R; ++x) {
        long y2 = R * R - x * x;
        long y = (long)std::llround(std::sqrt((double)y2));
        if (y * y == y2) {
            c.add((double)x, (double)y);
            if (y) c.add((double)x, (double)-y);
        }
    }
    CHECK(c.np() == 180);
    Result rc = hull_run(rep, c, analyse(c));
    if (rc.status == MORPH_OK && rc.nt() != c.np() - 2) rep(c, "count", "expected n - 2 triangles");
    c.add(0, 0);
    c.name += " plus centre";
    Result rc2 = hull_run(rep, c, analyse(c));
    if (rc2.status == MORPH_OK && rc2.nt() != c.np() - 1) rep(c, "count", "expected n - 1 triangles");
    // determinism on the degenerate grid
    Result r2 = run(g, opts());
    CHECK_MESSAGE(same_output(r, r2), "two runs on the grid differ");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 25: small input angles under quality refinement") {
    Report rep;
    Input w;
    w.name = "row25 1 degree wedge";
    const double a = 1.0 * 3.141592653589793 / 180;
    w.loop({0, 0, 10, 0, 10 * std::cos(a), 10 * std::sin(a)});
    double A = (double)tri_area(w.P(0), w.P(1), w.P(2));
    for (double ang : {20.0, 28.0, 30.0, 34.0, 45.0, 60.0}) {
        auto t0 = std::chrono::steady_clock::now();
        Result r = run(w, refine_opts(ang));
        double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        Expect e;
        e.border_constrained = true;
        e.split = true;
        e.area = A;
        e.min_angle = std::min(ang, 34.0);
        std::string err = check(w, r, e);
        if (err.empty() && r.info.num_unrefined_small_angle == 0) err = "the 1 degree apex must be reported";
        if (err.empty() && r.info.min_angle_deg > 1.0 + 1e-9) err = "a triangle at the apex must keep its <= 1 degree angle";
        if (err.empty() && s > 30) err = "took " + std::to_string(s) + " s";
        rep(w, "refined " + std::to_string((int)ang), err);
    }
    // budgets: a Steiner cap and a large minimum edge length both stop early with a status
    morph_cdt_options o = refine_opts(30);
    o.max_steiner = 10;
    Input sq = square_input(0, 0, 1, 1);
    sq.name = "row25 budget of 10 vertices on a fine area bound";
    o.max_area = 1e-4;
    Result rb = run(sq, o);
    Expect eb;
    eb.border_constrained = true;
    eb.split = true;
    eb.area = 1;
    eb.min_angle = 30;
    eb.max_area = 1e-4;
    std::string err = check(sq, rb, eb);
    if (err.empty() && (rb.status != MORPH_PARTIAL || rb.info.num_steiner > 10 || rb.info.num_unrefined_budget == 0))
        err = "expected MORPH_PARTIAL with at most 10 added vertices: " + status_text(rb) + ", steiner " +
              std::to_string(rb.info.num_steiner);
    rep(sq, "max_steiner", err);
    morph_cdt_options m = refine_opts(30);
    m.min_edge_rel = 0.05;
    Result rm = run(w, m);
    Expect em;
    em.border_constrained = true;
    em.split = true;
    em.area = A;
    em.min_angle = 30;
    rep(w, "min_edge_rel 0.05", check(w, rm, em));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 26: circumcentres outside the domain or encroaching a segment") {
    Report rep;
    // a flat pentagon: the circumcentres of its obtuse triangles lie far outside
    Input in;
    in.name = "row26 flat pentagon";
    in.loop({0, 0, 10, 0, 10, 0.3, 5, 0.29, 0, 0.3});
    long double A = poly_area({0, 0, 10, 0, 10, 0.3, 5, 0.29, 0, 0.3});
    Result h = hull_run(rep, in, analyse(in));
    enclosed_run(rep, in, h, A, 1);
    for (double ang : {20.0, 28.0, 33.0}) refined_run(rep, in, ang, 0, A, MORPH_REGION_ENCLOSED, 0, true);
    // an L-shape with a reflex corner and an area bound
    Input l;
    l.name = "row26 L shape";
    std::vector<double> L = {0, 0, 4, 0, 4, 1, 1, 1, 1, 4, 0, 4};
    l.loop(L);
    refined_run(rep, l, 30, 0.05, poly_area(L), MORPH_REGION_ENCLOSED, 0, true);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 27: refinement at the limit of double precision") {
    Report rep;
    // a square 8 ulps wide at 1e6: nothing can be split, but the call must end cleanly
    const double u = std::ldexp(1.0, -33); // ulp(1e6)
    Input in = square_input(1e6, 1e6, 1e6 + 8 * u, 1e6 + 8 * u);
    in.name = "row27 square 8 ulps wide";
    in.add(1e6 + 3 * u, 1e6 + 5 * u);
    for (double ang : {20.0, 30.0}) {
        morph_cdt_options o = refine_opts(ang, 64 * u * u / 1000);
        auto t0 = std::chrono::steady_clock::now();
        Result r = run(in, o);
        double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        Expect e;
        e.border_constrained = true;
        e.split = true;
        e.area = 64 * u * u;
        e.min_angle = ang;
        e.max_area = 64 * u * u / 1000;
        std::string err = check(in, r, e);
        if (err.empty() && s > 30) err = "took " + std::to_string(s) + " s";
        rep(in, "refined", err);
    }
    // a polygon with 1e-12 relative features
    Input f;
    f.name = "row27 comb with 1e-12 teeth";
    std::vector<double> c = {0, 0, 1, 0, 1, 1};
    for (int k = 0; k < 8; ++k) {
        double x = 1 - (k + 0.5) / 8;
        c.push_back(x + 1e-12);
        c.push_back(1);
        c.push_back(x);
        c.push_back(1 - 1e-12);
        c.push_back(x - 1e-12);
        c.push_back(1);
    }
    c.push_back(0);
    c.push_back(1);
    f.loop(c);
    refined_run(rep, f, 25, 0, poly_area(c), MORPH_REGION_ENCLOSED);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 28: float-rounded input is handled in double") {
    Report rep;
    Rng g(28);
    Input d;
    d.name = "row28 polygon";
    std::vector<double> s = star(g, 0.1, 0.2, 0.5, 1.0, 40);
    d.loop(s);
    Input f = d;
    f.name = "row28 polygon rounded to float";
    for (double &x : f.pts) x = (double)(float)x;
    for (Input *in : {&d, &f}) {
        Result h = hull_run(rep, *in, analyse(*in));
        std::vector<double> xy(in->pts.begin(), in->pts.end());
        enclosed_run(rep, *in, h, poly_area(xy), 1);
    }
    std::filesystem::path dir = peer_dir();
    if (!dir.empty()) {
        // guitar no box: CDT expects 259 hull triangles from float input and 257 from double
        PeerFile p = read_peer(dir / "inputs" / "guitar no box.txt");
        long t32 = 0, t64 = 0, v32 = 0, v64 = 0;
        if (p.ok && read_expected(dir / "expected" / "guitar no box__f32_auto_ignore_super.txt", t32, v32) &&
            read_expected(dir / "expected" / "guitar no box__f64_auto_ignore_super.txt", t64, v64)) {
            Input pf = p.in;
            pf.name += " (float)";
            std::ifstream s2(dir / "inputs" / "guitar no box.txt");
            long n, m;
            s2 >> n >> m;
            for (long i = 0; i < 2 * n; ++i) {
                std::string tok;
                s2 >> tok;
                pf.pts[i] = (double)strtof(tok.c_str(), nullptr);
            }
            Result r64 = hull_run(rep, p.in, analyse(p.in));
            Result r32 = hull_run(rep, pf, analyse(pf));
            CHECK(r64.nt() == t64);
            CHECK(r32.nt() == t32);
        }
    }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 29: determinism") {
    Report rep;
    Rng g(29);
    Input in;
    in.name = "row29";
    std::vector<double> outer = star(g, 0, 0, 8, 10, 60);
    in.loop(outer);
    in.loop(star(g, 0, 0, 3, 4, 25));
    for (int i = 0; i < 2000; ++i) {
        double a = g.uni() * 6.283185307179586, rr = 4.5 + 3 * g.uni();
        in.add(rr * std::cos(a), rr * std::sin(a));
    }
    morph_cdt_options o = refine_opts(28, 0.05);
    Result a = run(in, o);
    Result b = run(in, o);
    CountingHeap heap;
    morph_allocator al = {&CountingHeap::alloc, &CountingHeap::release, &heap};
    o.allocator = &al;
    Result c = run(in, o);
    CHECK(a.status >= 0);
    CHECK_MESSAGE(same_output(a, b), "two runs differ");
    CHECK_MESSAGE(same_output(a, c), "a run with a custom allocator differs");
    CHECK(heap.calls.load() > 0);
    CHECK(heap.live.load() == 0);
    Expect e;
    e.border_constrained = true;
    e.split = true;
    e.min_angle = 28;
    e.max_area = 0.05;
    rep(in, "refined", check(in, a, e));
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt row 30: re-entrancy, threads triangulating at once" * doctest::test_suite("threads")) {
    // Each thread triangulates its own inputs and one shared input; all must match the
    // single-threaded results bit for bit.
    std::vector<Input> inputs;
    Rng g(30);
    for (int k = 0; k < 6; ++k) {
        Input in;
        in.name = "row30 #" + std::to_string(k);
        in.loop(star(g, 0, 0, 5, 10, 30 + 10 * k));
        for (int i = 0; i < 300; ++i) in.add(g.sym() * 4, g.sym() * 4);
        inputs.push_back(in);
    }
    morph_cdt_options o = refine_opts(25, 0.5);
    std::vector<Result> want;
    for (auto &in : inputs) want.push_back(run(in, o));
    std::atomic<int> mismatches{0};
    std::vector<std::thread> th;
    for (int t = 0; t < 4; ++t)
        th.emplace_back([&, t] {
            for (int rep = 0; rep < 3; ++rep)
                for (size_t k = 0; k < inputs.size(); ++k) {
                    size_t i = (k + (size_t)t) % inputs.size();
                    Result r = run(inputs[i], o);
                    if (!same_output(r, want[i])) ++mismatches;
                }
        });
    for (auto &x : th) x.join();
    CHECK(mismatches == 0);
    for (auto &w : want) CHECK(w.status >= 0);
}

// =============================================================================================
// Allocation through the hook, and every allocation failure
// =============================================================================================

TEST_CASE("cdt allocator: all memory through the hook, every failure reported and leak-free") {
    Input in = square_input(0, 0, 4, 4);
    in.name = "allocator";
    in.loop({1, 1, 3, 1, 3, 3, 1, 3});
    in.add(0.5, 0.5);
    in.add(0.5, 0.5);
    in.add(3.5, 2);
    for (int refine = 0; refine < 2; ++refine) {
        CountingHeap heap;
        morph_allocator al = {&CountingHeap::alloc, &CountingHeap::release, &heap};
        morph_cdt_options o = refine ? refine_opts(28, 0.3) : opts(MORPH_REGION_ENCLOSED);
        o.allocator = &al;
        Result full = run(in, o);
        REQUIRE(full.status >= 0);
        long total = heap.calls.load();
        CHECK(total > 0);
        CHECK(heap.live.load() == 0);
        int oom = 0, other = 0;
        for (long n = 0; n < total; ++n) {
            CountingHeap h;
            h.fail_at = n;
            morph_allocator a2 = {&CountingHeap::alloc, &CountingHeap::release, &h};
            o.allocator = &a2;
            Result r = run(in, o);
            if (r.status == MORPH_ERR_OUT_OF_MEMORY) {
                ++oom;
                if (r.handle_left) FAIL_CHECK("allocation " << n << " failed but a handle was returned");
            } else if (!same_output(r, full)) {
                ++other;
                if (other <= 3)
                    FAIL_CHECK("refusing allocation " << n << " of " << total << " gave " << status_text(r)
                                                      << " and not MORPH_ERR_OUT_OF_MEMORY");
            }
            if (h.live != 0) FAIL_CHECK("refusing allocation " << n << " leaked " << h.live.load() << " blocks");
        }
        CHECK(oom > 0);
        MESSAGE("refine " << refine << ": " << total << " allocations, " << oom << " failures reported");
    }
}

// =============================================================================================
// Randomized property tests (fixed seeds)
// =============================================================================================

// Mass collinearity and cocircularity; with crossings split, crossings that round onto each other
// (grids near 1e6 with spacing 2^-20) share one vertex. A crossing vertex reports one of its two
// segments; the chain test accepts any vertex within rounding of the segment.
TEST_CASE("cdt random: integer grids with random constraints") {
    Report rep;
    Rng g(101);
    int rejected = 0, split_runs = 0;
    for (int it = 0; it < scaled(2000); ++it) {
        Input in;
        in.name = "grid #" + std::to_string(it);
        int k = g.range(2, 18);
        double p = 0.2 + 0.8 * g.uni();
        const double spacing[] = {1.0, 0.5, std::ldexp(1.0, -20), 3.0, 1e6};
        double hgt = spacing[g.below(5)], off = g.below(3) == 0 ? 1e6 : 0;
        for (int j = 0; j < k; ++j)
            for (int i = 0; i < k; ++i)
                if (g.uni() < p) in.add(off + i * hgt, off + j * hgt);
        if (in.np() < 1) continue;
        int m = g.range(0, 8);
        for (int s = 0; s < m; ++s) in.seg(g.below(in.np()), g.below(in.np()));
        if (g.below(4) == 0 && in.np() > 0) in.add(in.pts[0], in.pts[1]); // a duplicate
        SegStats st = analyse(in);
        if (in.np() - st.duplicate_points < 3 || all_collinear(in)) {
            rep(in, "degenerate", check_error(run(in, opts()), MORPH_ERR_DEGENERATE_INPUT));
            continue;
        }
        hull_run(rep, in, st, 0);
        rejected += st.proper > 0;
        if (st.proper > 0 || g.below(4) == 0) {
            hull_run(rep, in, st, 1);
            ++split_runs;
        }
    }
    MESSAGE(rep.runs << " runs, " << rejected << " inputs with crossings, " << split_runs << " split runs");
    CHECK(rejected > scaled(2000) / 20);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: points on circles") {
    Report rep;
    Rng g(102);
    // exact lattice points of x^2 + y^2 = R^2 for radii with many representations
    const long radii[] = {25, 65, 325, 1105, 5525};
    for (int it = 0; it < scaled(400); ++it) {
        Input in;
        in.name = "circle #" + std::to_string(it);
        bool exact = it % 2 == 0;
        std::vector<std::pair<double, double>> pts;
        if (exact) {
            long R = radii[g.below(5)];
            for (long x = -R; x <= R; ++x) {
                long y2 = R * R - x * x, y = (long)std::llround(std::sqrt((double)y2));
                if (y * y == y2) {
                    pts.push_back({(double)x, (double)y});
                    if (y) pts.push_back({(double)x, (double)-y});
                }
            }
        } else {
            int n = g.range(3, 200);
            double cx = g.sym() * 100, cy = g.sym() * 100, R = std::ldexp(1.0 + g.uni(), g.range(-30, 30));
            for (int i = 0; i < n; ++i) {
                double a = 6.283185307179586 * i / n;
                pts.push_back({cx + R * std::cos(a), cy + R * std::sin(a)});
            }
        }
        // keep a random subset in angular order as a polygon
        std::vector<std::pair<double, double>> keep;
        double cxm = 0, cym = 0;
        for (auto &q : pts) {
            cxm += q.first;
            cym += q.second;
        }
        cxm /= (double)pts.size();
        cym /= (double)pts.size();
        std::sort(pts.begin(), pts.end(), [&](auto &a, auto &b) {
            return std::atan2(a.second - cym, a.first - cxm) < std::atan2(b.second - cym, b.first - cxm);
        });
        double p = 0.3 + 0.7 * g.uni();
        for (auto &q : pts)
            if (g.uni() < p) keep.push_back(q);
        if (keep.size() < 3) continue;
        std::vector<double> xy;
        for (auto &q : keep) {
            xy.push_back(q.first);
            xy.push_back(q.second);
        }
        in.loop(xy);
        if (g.below(2)) in.add(cxm, cym);
        SegStats st = analyse(in);
        if (all_collinear(in)) continue;
        Result h = hull_run(rep, in, st);
        if (st.proper == 0 && st.overlaps == 0) enclosed_run(rep, in, h, poly_area(xy), 1);
        if (it % 5 == 0 && st.proper == 0) refined_run(rep, in, 25, 0, poly_area(xy), MORPH_REGION_ENCLOSED);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: clustered points") {
    Report rep;
    Rng g(103);
    for (int it = 0; it < scaled(200); ++it) {
        Input in;
        in.name = "clusters #" + std::to_string(it);
        int c = g.range(1, 5);
        const double sig[] = {1e-3, 1e-8, 1e-12, 1e-15};
        for (int k = 0; k < c; ++k) {
            double cx = g.sym(), cy = g.sym(), s = sig[g.below(4)];
            int m = g.range(3, 80);
            for (int i = 0; i < m; ++i) in.add(cx + s * g.gauss(), cy + s * g.gauss());
        }
        for (int i = g.range(0, 4); i > 0; --i) in.add(g.sym() * 10, g.sym() * 10);
        SegStats st = analyse(in);
        if (all_collinear(in)) continue;
        hull_run(rep, in, st);
        if (it % 4 == 0) {
            Input b = in;
            b.name += " in a box";
            b.loop({-20, -20, 20, -20, 20, 20, -20, 20});
            Result hb = hull_run(rep, b, analyse(b));
            enclosed_run(rep, b, hb, 1600, 1);
        }
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: long thin constraints with points hugging them") {
    Report rep;
    Rng g(104);
    for (int it = 0; it < scaled(200); ++it) {
        Input in;
        in.name = "thin #" + std::to_string(it);
        int m = g.range(1, 6);
        // non-crossing segments across the unit square: sorted left and right heights
        std::vector<double> l(m), r(m);
        for (int i = 0; i < m; ++i) {
            l[i] = g.uni();
            r[i] = g.uni();
        }
        std::sort(l.begin(), l.end());
        std::sort(r.begin(), r.end());
        for (int i = 0; i < m; ++i) {
            int a = in.add(0, l[i]), b = in.add(1, r[i]);
            in.seg(a, b);
            int hug = g.range(0, 15);
            for (int k = 0; k < hug; ++k) {
                double t = g.uni();
                double off = (g.below(2) ? 1 : -1) * std::ldexp(1.0, -g.range(30, 60));
                in.add(t, l[i] + t * (r[i] - l[i]) + off);
            }
        }
        in.add(0.5, -1);
        in.add(0.5, 2);
        SegStats st = analyse(in);
        hull_run(rep, in, st, 0);
        if (st.proper) hull_run(rep, in, st, 1);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: constraints touching at vertices") {
    Report rep;
    Rng g(105);
    for (int it = 0; it < scaled(200); ++it) {
        Input in;
        in.name = "wheel #" + std::to_string(it);
        int n = g.range(3, 40);
        std::vector<double> rim = star(g, 0, 0, 1, 2, n);
        int first = in.loop(rim);
        int hub = in.add(g.sym() * 0.2, g.sym() * 0.2);
        for (int i = 0; i < n; ++i)
            if (g.below(3)) in.seg(hub, first + i);
        // a second fan sharing rim vertices
        int hub2 = in.add(3 * std::cos(0.1), 3 * std::sin(0.1));
        for (int i = 0; i < 3; ++i) in.seg(hub2, first + g.below(n));
        SegStats st = analyse(in);
        Result h = hull_run(rep, in, st, 0);
        if (st.proper) hull_run(rep, in, st, 1);
        else enclosed_run(rep, in, h, NAN); // the outer fan may enclose more than the rim: area not known
        if (it % 5 == 0 && !st.proper) refined_run(rep, in, 22, 0, NAN, MORPH_REGION_ENCLOSED);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: holes touching the boundary") {
    Report rep;
    Rng g(106);
    for (int it = 0; it < scaled(400); ++it) {
        Input in = square_input(0, 0, 10, 10);
        in.name = "touching holes #" + std::to_string(it);
        double removed = 0;
        // a triangular hole with one vertex on the boundary: a corner, or the interior of an edge
        int kind = g.below(3);
        double bx, by;
        if (kind == 0) {
            bx = 0;
            by = 0;
        } else if (kind == 1) {
            bx = g.range(1, 9);
            by = 0;
        } else {
            bx = 10;
            by = 1 + 8 * g.uni();
        }
        double cx = 5 + g.sym() * 2, cy = 5 + g.sym() * 2;
        std::vector<double> h1 = {bx, by, cx + g.uni(), cy - 1 - g.uni(), cx, cy};
        // orient the triangle consistently and check it is not degenerate
        double ar = (h1[2] - h1[0]) * (h1[5] - h1[1]) - (h1[3] - h1[1]) * (h1[4] - h1[0]);
        if (std::fabs(ar) < 1e-3) continue;
        in.loop(h1);
        removed += poly_area(h1);
        // sometimes a hole sharing a whole piece of the boundary edge (a notch)
        bool notch = g.below(2);
        if (notch) {
            double x0 = 1 + g.below(3), w = 1 + g.below(3);
            std::vector<double> h2 = {x0, 10, x0 + w, 10, x0 + w, 9, x0, 9};
            // avoid touching the first hole
            in.loop(h2);
            removed += w;
        }
        SegStats st = analyse(in);
        if (st.proper) continue; // the random triangle crossed the notch: not this test's topic
        Result h = hull_run(rep, in, st);
        enclosed_run(rep, in, h, 100 - removed);
        if (it % 3 == 0) refined_run(rep, in, 20 + 10 * g.uni(), g.below(2) ? 0 : 1.0, 100 - removed, MORPH_REGION_ENCLOSED);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: polygons with holes and islands in holes") {
    Report rep;
    Rng g(107);
    for (int it = 0; it < scaled(400); ++it) {
        Input in;
        in.name = "nested #" + std::to_string(it);
        std::vector<double> outer = star(g, 0, 0, 8, 10, g.range(3, 50), g.uni());
        std::vector<double> lake = star(g, 0, 0, 4, 5, g.range(3, 30), g.uni());
        std::vector<double> island = star(g, 0, 0, 1, 2, g.range(3, 20), g.uni());
        in.loop(outer);
        in.loop(lake);
        in.loop(island);
        for (int i = g.range(0, 30); i > 0; --i) in.add(g.sym() * 6, g.sym() * 6);
        // star polygons with radius ranges [8,10] etc. and at least 3 vertices can still cut into
        // each other when the vertex count is tiny; skip those inputs
        SegStats st = analyse(in);
        if (st.proper || st.overlaps) continue;
        long double want = poly_area(outer) - poly_area(lake) + poly_area(island);
        Result h = hull_run(rep, in, st);
        enclosed_run(rep, in, h, want, INT_MIN);
        // the lake removed by a seed instead, in hull mode
        Input s = in;
        s.name += " with a seed in the lake";
        s.hole(3, 0);
        bool seed_in_lake = true;
        {
            // the seed (3, 0) must lie between the island and the lake outlines
            auto inside = [&](const std::vector<double> &poly, double x, double y) {
                bool c = false;
                size_t n = poly.size() / 2;
                for (size_t i = 0, j = n - 1; i < n; j = i++) {
                    double xi = poly[2 * i], yi = poly[2 * i + 1], xj = poly[2 * j], yj = poly[2 * j + 1];
                    if ((yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi) c = !c;
                }
                return c;
            };
            seed_in_lake = inside(lake, 3, 0) && !inside(island, 3, 0);
        }
        if (seed_in_lake) {
            Result rs = run(s, opts(MORPH_REGION_HULL));
            Expect es;
            es.area = hull_area(in) - (poly_area(lake) - poly_area(island));
            rep(s, "hull with lake seed", check(s, rs, es));
        }
        if (it % 3 == 0) refined_run(rep, in, 20 + 8 * g.uni(), g.below(2) ? 0 : 0.2, want, MORPH_REGION_ENCLOSED);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: crossing segments split at their crossings") {
    Report rep;
    Rng g(108);
    for (int it = 0; it < scaled(500); ++it) {
        Input in;
        in.name = "crossings #" + std::to_string(it);
        int m = g.range(2, 14);
        for (int s = 0; s < m; ++s) {
            int a = in.add(g.sym(), g.sym()), b = in.add(g.sym(), g.sym());
            in.seg(a, b);
        }
        for (int i = g.range(0, 20); i > 0; --i) in.add(g.sym(), g.sym());
        SegStats st = analyse(in);
        hull_run(rep, in, st, 0);
        Result r = hull_run(rep, in, st, 1);
        // generic random segments: each crossing pair meets at its own point
        if (r.status == MORPH_OK && r.info.num_steiner != st.proper)
            rep(in, "count", std::to_string(st.proper) + " crossings but " + std::to_string(r.info.num_steiner) +
                                 " new vertices");
        if (it % 6 == 0) refined_run(rep, in, 25, 0, NAN, MORPH_REGION_HULL, 1);
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

// One input of the quality test: a star polygon with points round its centre (the outside ones
// are cut away), a bound and maybe an area bound, drawn from the generator in order.
struct QualityCase {
    Input in;
    double bound = 0, area = 0, min_in = 360;
    long double sa = 0;
    bool proper = false, must_finish = false;
};

QualityCase quality_case(Rng &g, int it) {
    static const double bounds[] = {20, 25, 28, 28.6, 30, 33, 34};
    QualityCase q;
    Input &in = q.in;
    in.name = "quality #" + std::to_string(it);
    int n = g.range(3, 40);
    double cx = g.sym() * 50, cy = g.sym() * 50;
    std::vector<double> poly = star(g, cx, cy, 3 + 5 * g.uni(), 10, n, g.uni());
    in.loop(poly);
    // smallest interior angle of the outline (reflex corners are never small)
    long double sa = 0;
    for (int i = 1; i + 1 < n; ++i) sa += tri_area(&poly[0], &poly[2 * i], &poly[2 * i + 2]);
    for (int i = 0; i < n; ++i) {
        const double *pv = &poly[2 * ((i + n - 1) % n)], *v = &poly[2 * i], *nx = &poly[2 * ((i + 1) % n)];
        double ax = pv[0] - v[0], ay = pv[1] - v[1], bx = nx[0] - v[0], by = nx[1] - v[1];
        double ang = std::atan2(std::fabs(ax * by - ay * bx), ax * bx + ay * by) * 57.29577951308232;
        double turn = (v[0] - pv[0]) * (nx[1] - v[1]) - (v[1] - pv[1]) * (nx[0] - v[0]);
        if ((turn > 0) == (sa > 0)) q.min_in = std::min(q.min_in, ang);
    }
    int extra = g.range(0, 40);
    for (int k = 0; k < extra; ++k) in.add(cx + g.sym() * 2, cy + g.sym() * 2); // outside ones are cut away
    q.bound = bounds[g.below(7)];
    q.area = g.below(3) == 0 ? (double)fabsl(sa) / g.range(10, 400) : 0;
    q.sa = sa;
    q.proper = analyse(in).proper != 0;
    // Input angles of at least 60 degrees and a bound of at most 28 degrees: refinement must
    // finish without exceptions (points close to each other only grade the mesh).
    q.must_finish = q.min_in >= 60 && q.bound <= 28;
    return q;
}

// Runs one quality case (above about 30 degrees refinement need not end: a budget keeps the
// test quick).
void quality_run(Report &rep, const QualityCase &q) {
    refined_run(rep, q.in, q.bound, q.area, fabsl(q.sa), MORPH_REGION_ENCLOSED, 0, q.must_finish, 20000);
}

// #219 needs the split beside an outside sliver (three points of one boundary segment, one
// rounded a hair inward).
TEST_CASE("cdt random: quality refinement of polygons up to 34 degrees") {
    Report rep;
    Rng g(110);
    int complete_required = 0;
    for (int it = 0; it < scaled(250); ++it) {
        QualityCase q = quality_case(g, it);
        if (q.proper) continue;
        complete_required += q.must_finish;
        quality_run(rep, q);
    }
    MESSAGE(rep.runs << " runs, " << complete_required << " had to finish completely");
    CHECK(complete_required > scaled(250) / 12);
    CHECK(rep.failures == 0);
}

// Found at MORPH_TEST_SCALE=8 (1 of 2000 runs): input #1180 of the quality test, bound 28
// degrees, all input angles above 60. Two points equally far from a corner where two boundary
// segments meet at a wide angle were taken for the concentric shells of a small input angle, and
// the triangle with its shortest edge between them was left unrefined as beside a small angle
// ("refinement incomplete": small 1). The shells exemption now holds only where the segments
// meet below 60 degrees (the refinement's small-angle test). Regenerated from the same stream.
TEST_CASE("cdt regression: the quality test's input #1180 refines completely at 28 degrees") {
    Rng g(110);
    QualityCase q;
    for (int it = 0; it <= 1180; ++it) q = quality_case(g, it);
    REQUIRE(q.in.name == "quality #1180");
    REQUIRE_FALSE(q.proper);
    CHECK(q.must_finish);  // angles of at least 60 degrees, a bound of at most 28
    CHECK(q.bound == 28);
    Report rep;
    quality_run(rep, q);
    CHECK(rep.runs == 1);
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt random: uniform point sets, Delaunay only") {
    Report rep;
    Rng g(109);
    for (int n : {3, 4, 5, 10, 100, 1000, 10000, 50000}) {
        for (int rep_i = 0; rep_i < (n < 1000 ? 40 : 1); ++rep_i) {
            Input in;
            in.name = "uniform " + std::to_string(n) + " #" + std::to_string(rep_i);
            for (int i = 0; i < n; ++i) in.add(g.uni(), g.uni());
            if (all_collinear(in)) continue;
            Result r = hull_run(rep, in, analyse(in));
            size_t h = convex_hull(in).size();
            if (r.status == MORPH_OK && r.nt() != 2 * n - (int)h - 2)
                rep(in, "count", "expected 2n - h - 2 triangles");
        }
    }
    MESSAGE(rep.runs << " runs");
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt large inputs: every index survives the spatial renumbering") {
    // From 256 points on, the triangulation numbers vertices along a Hilbert curve and maps
    // every output index back; an input with loops, a hole, duplicates and refinement checks
    // that triangles, segment chains, origins and duplicates all come back in input numbering.
    Report rep;
    Rng g(311);
    Input in;
    in.name = "3000 points, outer square, hole, duplicates";
    std::vector<double> outer, hole;
    for (int i = 0; i < 40; ++i) {
        double t = i / 10.0;
        int side = i / 10;
        double u = t - side;
        double xy[4][2] = {{u, 0}, {1, u}, {1 - u, 1}, {0, 1 - u}};
        outer.push_back(xy[side][0]);
        outer.push_back(xy[side][1]);
        hole.push_back(0.4 + 0.2 * xy[side][0]);
        hole.push_back(0.4 + 0.2 * xy[side][1]);
    }
    std::vector<int> originals;
    for (int i = 0; i < 2600; ++i) {
        double x = 0.01 + 0.98 * g.uni(), y = 0.01 + 0.98 * g.uni();
        if (x > 0.39 && x < 0.61 && y > 0.39 && y < 0.61) continue;
        originals.push_back(in.add(x, y));
    }
    in.loop(outer);
    in.loop(hole);
    in.hole(0.5, 0.5);
    std::vector<std::pair<int, int>> dups;
    for (int i = 0; i < 300; ++i) {
        int o = originals[(size_t)(g.next() % originals.size())];
        dups.push_back({in.add(in.pts[2 * (size_t)o], in.pts[2 * (size_t)o + 1]), o});
    }
    REQUIRE(in.np() >= 256);
    SegStats st = analyse(in);
    Result h = hull_run(rep, in, st);
    enclosed_run(rep, in, h, 1.0L - 0.04L);
    refined_run(rep, in, 25, 0.0005, 1.0L - 0.04L, MORPH_REGION_ENCLOSED, 0, true);
    REQUIRE(h.status == MORPH_OK);
    for (auto &d : dups) {
        // a duplicate merges into the first point at its place, which may itself be a duplicate
        int want = d.second;
        while (h.vop[(size_t)want] != want) want = h.vop[(size_t)want];
        CHECK_MESSAGE(h.vop[(size_t)d.first] == want, "duplicate " << d.first << " of " << d.second);
    }
    for (int i = 0; i < in.np(); ++i)
        if (h.vop[(size_t)i] == i) {
            CHECK(h.xy[2 * (size_t)i] == in.pts[2 * (size_t)i]);
            CHECK(h.xy[2 * (size_t)i + 1] == in.pts[2 * (size_t)i + 1]);
        }
    CHECK(rep.failures == 0);
}

// =============================================================================================
// Peer regression inputs (../shared/peer-cases/cdt)
// =============================================================================================

TEST_CASE("cdt peer cases: every input of ../shared/peer-cases/cdt") {
    std::filesystem::path dir = peer_dir();
    if (dir.empty()) {
        // CI has ../shared beside the clone and sets MORPH_REQUIRE_PEER_CASES: there, not finding
        // the cases is a failure, not a skip
        const char *req = getenv("MORPH_REQUIRE_PEER_CASES");
        if (req && *req && std::strcmp(req, "0") != 0)
            FAIL("peer cases not found ($MORPH_PEER_CASES, ../shared/peer-cases/cdt, /work/shared/peer-cases/cdt) "
                 "and MORPH_REQUIRE_PEER_CASES is set");
        MESSAGE("peer cases not found ($MORPH_PEER_CASES, ../shared/peer-cases/cdt, /work/shared/peer-cases/cdt): skipped");
        return;
    }
    Report rep;
    std::vector<std::filesystem::path> files;
    for (const char *sub : {"inputs", "visualizer-data"}) {
        std::error_code ec;
        for (auto &e : std::filesystem::directory_iterator(dir / sub, ec))
            if (e.path().extension() == ".txt") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    CHECK(files.size() >= 40);
    int compared_hull = 0, compared_auto = 0, refined = 0;
    for (auto &path : files) {
        PeerFile f = read_peer(path);
        if (!f.ok) {
            FAIL_CHECK("cannot read " << path);
            continue;
        }
        Input &in = f.in;
        SegStats st = analyse(in);
        bool clean = st.proper == 0 && st.overlaps == 0 && st.duplicate_points == 0;
        int split = st.proper > 0;
        // hull stage: the default run rejects crossings; the split run (or the default one) is checked
        if (st.proper) hull_run(rep, in, st, 0);
        Result h = hull_run(rep, in, st, split);
        // against CDT's hull-stage triangle count, where the vertex sets agree
        std::string stem = stem_of(path);
        for (const char *v : {"__auto_ignore_super.txt", "__f64_auto_ignore_super.txt", "__as-provided_ignore_super.txt",
                              "__auto_resolve_super.txt", "__f64_auto_resolve_super.txt"}) {
            if (split != (strstr(v, "resolve") != nullptr)) continue;
            long t, vx;
            if (h.status != MORPH_OK || !read_expected(dir / "expected" / (stem + v), t, vx)) continue;
            if (vx != h.nv() - h.info.num_duplicates) break;
            ++compared_hull;
            if (t != h.nt())
                rep(in, "hull count", "CDT's " + stem + v + " has " + std::to_string(t) + " triangles, we have " +
                                          std::to_string(h.nt()));
            break;
        }
        // enclosed stage
        Result e = run(in, opts(MORPH_REGION_ENCLOSED, split));
        if (e.status == MORPH_OK) {
            Expect ex;
            ex.border_constrained = true;
            ex.split = split;
            std::string err = check(in, e, ex);
            if (err.empty() && !split && h.status == MORPH_OK) {
                auto hs = triangle_set(h);
                for (auto &tt : triangle_set(e))
                    if (!hs.count(tt)) {
                        err = "enclosed triangle not in the hull-mode CDT";
                        break;
                    }
            }
            rep(in, "enclosed", err);
        } else if (e.status != MORPH_ERR_NO_INTERIOR) {
            rep(in, "enclosed", "unexpected " + status_text(e));
        }
        long t, vx;
        if (clean && read_expected(dir / "expected" / (stem + "__auto_ignore_auto.txt"), t, vx)) {
            ++compared_auto;
            long ours = e.status == MORPH_OK ? e.nt() : e.status == MORPH_ERR_NO_INTERIOR ? 0 : -1;
            if (ours != t)
                rep(in, "enclosed count", "CDT keeps " + std::to_string(t) + " triangles, we keep " + std::to_string(ours) +
                                              " (" + status_text(e) + ")");
        }
        // refined
        if (e.status == MORPH_OK) {
            ++refined;
            long double area = 0;
            for (int k = 0; k < e.nt(); ++k)
                area += tri_area(&e.xy[2 * e.tri[3 * k]], &e.xy[2 * e.tri[3 * k + 1]], &e.xy[2 * e.tri[3 * k + 2]]);
            refined_run(rep, in, 25, 0, (double)area, MORPH_REGION_ENCLOSED, split);
        }
    }
    MESSAGE(files.size() << " peer inputs, " << rep.runs << " runs, hull counts compared " << compared_hull
                         << ", enclosed counts compared " << compared_auto << ", refined " << refined);
    CHECK(compared_hull >= 15);
    CHECK(compared_auto >= 15);
    CHECK(rep.failures == 0);
}

// Replays input files written by MORPH_TEST_DUMP (or any peer-format file): hull, enclosed and,
// with MORPH_TEST_REPLAY_ANGLE, refined runs, all checked. Skipped unless MORPH_TEST_REPLAY lists
// files (separated by ':').
TEST_CASE("cdt replay: files named by $MORPH_TEST_REPLAY") {
    const char *list = getenv("MORPH_TEST_REPLAY");
    if (!list) return;
    const char *ang = getenv("MORPH_TEST_REPLAY_ANGLE");
    Report rep;
    std::stringstream ss(list);
    std::string path;
    while (std::getline(ss, path, ':')) {
        PeerFile f = read_peer(path);
        if (!f.ok) {
            FAIL_CHECK("cannot read " << path);
            continue;
        }
        std::ifstream rest(path);
        std::string line;
        while (std::getline(rest, line))
            if (line.rfind("hole ", 0) == 0) {
                double x, y;
                if (sscanf(line.c_str() + 5, "%lf %lf", &x, &y) == 2) f.in.hole(x, y);
            }
        SegStats st = analyse(f.in);
        Result h = hull_run(rep, f.in, st, st.proper > 0);
        if (f.in.ns() > 0 && run(f.in, opts(MORPH_REGION_ENCLOSED)).status != MORPH_ERR_NO_INTERIOR)
            enclosed_run(rep, f.in, h, NAN, INT_MIN, st.proper > 0);
        if (ang) refined_run(rep, f.in, atof(ang), 0, NAN, MORPH_REGION_ENCLOSED, st.proper > 0);
        MESSAGE(path << ": " << f.in.np() << " points, " << f.in.ns() << " segments, " << st.proper << " crossings");
    }
    CHECK(rep.failures == 0);
}

TEST_CASE("cdt status strings") {
    std::set<std::string> seen;
    const morph_status all[] = {MORPH_OK,
                                MORPH_PARTIAL,
                                MORPH_ERR_INVALID_ARGUMENT,
                                MORPH_ERR_OUT_OF_MEMORY,
                                MORPH_ERR_NON_FINITE,
                                MORPH_ERR_DEGENERATE_INPUT,
                                MORPH_ERR_TOO_FEW_POINTS,
                                MORPH_ERR_INTERSECTING_CONSTRAINTS,
                                MORPH_ERR_SELF_INTERSECTION,
                                MORPH_ERR_NO_INTERIOR,
                                MORPH_ERR_OUTSIDE_SHAPE,
                                MORPH_ERR_HOLE_OUTSIDE,
                                MORPH_ERR_MISMATCH,
                                MORPH_ERR_TOPOLOGY,
                                MORPH_ERR_FOLDOVER,
                                MORPH_ERR_SOLVER,
                                MORPH_ERR_LIMIT,
                                MORPH_ERR_PARSE,
                                MORPH_ERR_IO,
                                MORPH_ERR_BUFFER_TOO_SMALL,
                                MORPH_ERR_IMAGE,
                                MORPH_ERR_INTERNAL};
    for (morph_status s : all) {
        const char *t = morph_status_string(s);
        REQUIRE(t != nullptr);
        CHECK(strlen(t) > 0);
        seen.insert(t);
    }
    CHECK(seen.size() == sizeof all / sizeof all[0]);
    CHECK(morph_status_string((morph_status)12345) != nullptr);
    CHECK(morph_status_string((morph_status)-999) != nullptr);
}

} // TEST_SUITE
