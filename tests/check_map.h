// An independent checker of a built map, for every test that accepts a successful build. It
// trusts nothing the library says about the map: it reads the drawn features back from the input
// shapes (morph_shape_get), the two dense meshes and the coarse sample list, and checks with the
// tests' exact predicates (test_geometry.h) that
//   - every sample lies on the drawn features it belongs to, the same ones on both sides, each
//     feature's samples come in the same order along it on both sides, starting at its first point
//     (a stroke's both ends), a point feature has exactly one sample;
//   - each sample is a dense vertex on both sides, and morph_map_point and the dense
//     correspondence take it onto its counterpart within 1e-4 px both ways;
//   - both dense meshes wind one way with no flat triangle, and carried to the other side no
//     triangle turns over, is flat (exact zero) or is a sliver (area at most 1e-9 of its longest
//     edge squared: positive only by rounding, counted as folded), except that a map with a
//     pushed (travelling) point is "strongly distorted along that path" (morph.h), whose needles
//     may be slivers by this measure: there they are counted in the report, not failed;
//   - between consecutive samples of a feature (after every repair layer too) the dense vertices
//     on the chord form a chain of dense edges and are carried linearly onto the other side's
//     chord, on both sides;
//   - morph_map_point at points strictly inside dense triangles gives the piecewise-linear image,
//     and going back returns exactly (1e-7 px; 1e-5 px in a map with a pushed point, whose needles
//     round more) where the patch's target mesh is its source mesh carried over, within 0.5 px
//     elsewhere (README: "One map both ways");
//   - the info's counts, inverted_dense and max_feature_error agree with what was measured.
// No doctest here: check() returns a report whose `failures` is empty when everything held, so
// the fuzz targets use it as well as the tests. Everything is inline.
#pragma once

#include "morph.h"
#include "test_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

namespace check_map {

using namespace test_geometry;

struct Options {
    double feature_tol = 1e-4;     // px: morph.h's bound on every sample, both ways
    double roundtrip_bound = 0.5;  // px: README's bound where the two sides are meshed apart
    double exact_tol = 1e-7;       // px: a round trip through a shared mesh, and seam linearity
    int max_points = 3000;         // interior points queried per side (spread over the triangles)
    bool roundtrips = true;        // morph_map_point round trips (they build the point grids)
};

struct Report {
    std::string failures;          // empty: every check held
    int num_samples = 0;
    int inverted[2] = {0, 0};      // carried-over dense triangles turned over, flat or slivers
    int slivers[2] = {0, 0};       // of those, positive but slivers
    int pushed = 0;                // samples that are the corner of no coarse triangle (travelling points)
    double feature_error = 0;      // px, measured, both ways
    double seam_error = 0;         // px, largest distance of a seam vertex from its linear place
    double roundtrip_shared = 0;   // px, worst round trip where the mesh is shared
    double roundtrip_other = 0;    // px, worst round trip elsewhere
    int shared_patches = 0, other_patches = 0;
    bool ok() const { return failures.empty(); }
};

inline std::string num(double d) {
    char b[40];
    std::snprintf(b, sizeof b, "%.3g", d);
    return b;
}

inline std::string fmtv(V p) {
    char b[80];
    std::snprintf(b, sizeof b, "(%.17g, %.17g)", p.x, p.y);
    return b;
}

// A drawn feature as the caller gave it.
struct Curve {
    morph_kind kind = MORPH_BOUNDARY;
    Poly pts;
    double circle[4] = {0, 0, 0, 0};
    bool closed() const { return kind != MORPH_STROKE && kind != MORPH_POINT; }
};

inline bool read_shape(const morph_shape *s, std::vector<Curve> &out) {
    int n = morph_shape_count(s);
    out.assign((size_t)n, Curve{});
    for (int i = 0; i < n; ++i) {
        Curve &c = out[(size_t)i];
        int np = 0;
        if (morph_shape_get(s, i, &c.kind, &np, nullptr, 0, c.circle, nullptr) != MORPH_OK) return false;
        std::vector<double> xy(2 * (size_t)np + 2);
        if (np > 0 && morph_shape_get(s, i, nullptr, nullptr, xy.data(), np, nullptr, nullptr) != MORPH_OK) return false;
        for (int k = 0; k < np; ++k) c.pts.push_back({xy[2 * (size_t)k], xy[2 * (size_t)k + 1]});
    }
    return true;
}

// Arc-length parameter of p on the curve when p lies within tol of it, else -1; total gets the
// curve's length. A closed curve's start (and a point within tol of its end) is 0.
inline double curve_param(const Curve &c, V p, double tol, double *total) {
    if (c.kind == MORPH_CIRCLE) {
        V ctr{c.circle[0], c.circle[1]};
        double r = c.circle[2];
        *total = 2 * kPi * r;
        if (std::fabs(dist(p, ctr) - r) > tol) return -1;
        double a = std::atan2(p.y - ctr.y, p.x - ctr.x) - c.circle[3] * kPi / 180;
        a = std::fmod(a, 2 * kPi);
        if (a < 0) a += 2 * kPi;
        double s = a * r;
        return s > *total - tol ? 0 : s;
    }
    if (c.pts.empty()) return *total = 0, -1;
    if (c.kind == MORPH_POINT) {
        *total = 0;
        return dist(p, c.pts[0]) <= tol ? 0 : -1;
    }
    size_t n = c.pts.size(), segs = c.closed() ? n : n - 1;
    double acc = 0, found = -1;
    for (size_t i = 0; i < segs; ++i) {
        V a = c.pts[i], b = c.pts[(i + 1) % n];
        double t;
        if (found < 0 && seg_dist(p, a, b, &t) <= tol) found = acc + t * dist(a, b);
        acc += dist(a, b);
    }
    *total = acc;
    if (c.closed() && found > acc - tol) found = 0;
    return found;
}

// Uniform bucket grid of points for near queries.
struct PointGrid {
    double x0 = 0, y0 = 0, cell = 1;
    int nx = 1, ny = 1;
    std::vector<int> start, ids;
    const std::vector<V> *pts = nullptr;
    explicit PointGrid(const std::vector<V> &p) : pts(&p) {
        double xa = 1e300, ya = 1e300, xb = -1e300, yb = -1e300;
        for (V v : p) xa = std::min(xa, v.x), ya = std::min(ya, v.y), xb = std::max(xb, v.x), yb = std::max(yb, v.y);
        if (p.empty()) xa = ya = 0, xb = yb = 1;
        double w = std::max(xb - xa, yb - ya) + 1e-300;
        int side = std::max(1, std::min(2048, (int)std::sqrt((double)p.size() / 2) + 1));
        cell = std::max(w / side, 1e-300);
        x0 = xa, y0 = ya;
        nx = std::max(1, std::min(4096, (int)((xb - xa) / cell) + 1));
        ny = std::max(1, std::min(4096, (int)((yb - ya) / cell) + 1));
        std::vector<int> cnt((size_t)nx * ny + 1, 0);
        for (V v : p) cnt[key(v.x, v.y) + 1]++;
        for (size_t k = 1; k < cnt.size(); ++k) cnt[k] += cnt[k - 1];
        start = cnt;
        ids.resize(p.size());
        for (int i = 0; i < (int)p.size(); ++i) ids[(size_t)cnt[key(p[i].x, p[i].y)]++] = i;
    }
    int cx(double x) const { return std::max(0, std::min(nx - 1, (int)std::floor((x - x0) / cell))); }
    int cy(double y) const { return std::max(0, std::min(ny - 1, (int)std::floor((y - y0) / cell))); }
    size_t key(double x, double y) const { return (size_t)cy(y) * nx + cx(x); }
    template <class F> void box(double xa, double ya, double xb, double yb, F f) const {
        for (int j = cy(ya); j <= cy(yb); ++j)
            for (int i = cx(xa); i <= cx(xb); ++i) {
                size_t k = (size_t)j * nx + i;
                for (int q = start[k]; q < start[k + 1]; ++q) f(ids[(size_t)q]);
            }
    }
    std::vector<int> near(V p, double tol) const {
        std::vector<int> r;
        box(p.x - tol, p.y - tol, p.x + tol, p.y + tol, [&](int i) {
            if (dist((*pts)[(size_t)i], p) <= tol) r.push_back(i);
        });
        return r;
    }
};

struct Mesh {
    std::vector<V> xy, mapped;
    std::vector<int> tri, patch;
    int nv = 0, nt = 0;
    double extent = 0;  // largest coordinate magnitude
};

inline uint64_t edge_key(int a, int b) {
    if (a > b) std::swap(a, b);
    return ((uint64_t)(uint32_t)a << 32) | (uint32_t)b;
}

struct Checker {
    const morph_map *m;
    Options o;
    Report r;
    morph_map_info info{};
    std::vector<Curve> curves[2];
    std::vector<V> samples[2];
    Mesh mesh[2];
    int fails = 0;
    double scale = 0;  // largest coordinate magnitude of the samples and dense meshes, both sides

    // Positions computed by interpolation are resolved to about 1e-15 of the coordinates'
    // magnitude: "on a curve" and "the same point" mean within 1e-9 of it.
    double near_tol() const { return 1e-9 * scale + 1e-300; }
    // Seam linearity and shared-mesh round trips: exact_tol px, or less for a shape smaller than a pixel.
    double exact_tol() const { return near_tol() + o.exact_tol * std::min(1.0, scale); }

    Checker(const morph_map *map, const Options &opt) : m(map), o(opt) {}
    void fail(const std::string &what) {
        if (++fails <= 12) r.failures += what + "\n";
    }

    bool read(const morph_shape *src, const morph_shape *dst) {
        if (morph_map_get_info(m, &info) != MORPH_OK) return fail("morph_map_get_info failed"), false;
        if (!read_shape(src, curves[0]) || !read_shape(dst, curves[1])) return fail("morph_shape_get failed"), false;
        if (curves[0].size() != curves[1].size()) return fail("the two shapes differ in constraint count"), false;
        int ns = info.num_samples, nct = info.num_coarse_triangles;
        if (ns <= 0 || nct <= 0) return fail("a built map without samples or coarse triangles"), false;
        std::vector<double> s(2 * (size_t)ns), d(2 * (size_t)ns);
        std::vector<int> ct(3 * (size_t)nct);
        if (morph_map_copy_coarse(m, s.data(), d.data(), ct.data(), nullptr) != MORPH_OK)
            return fail("morph_map_copy_coarse failed"), false;
        std::vector<char> corner((size_t)ns, 0);
        for (int v : ct) {
            if (v < 0 || v >= ns) return fail("a coarse index out of range"), false;
            corner[(size_t)v] = 1;
        }
        r.pushed = (int)std::count(corner.begin(), corner.end(), 0);
        for (int i = 0; i < ns; ++i) {
            samples[0].push_back({s[2 * (size_t)i], s[2 * (size_t)i + 1]});
            samples[1].push_back({d[2 * (size_t)i], d[2 * (size_t)i + 1]});
        }
        r.num_samples = ns;
        for (int side = 0; side < 2; ++side)
            for (V p : samples[side]) scale = std::max(scale, std::max(std::fabs(p.x), std::fabs(p.y)));
        for (int side = 0; side < 2; ++side) {
            Mesh &M = mesh[side];
            M.nv = info.num_dense_vertices[side];
            M.nt = info.num_dense_triangles[side];
            if (M.nv < 3 || M.nt < 1) return fail("an empty dense mesh on side " + std::to_string(side)), false;
            std::vector<double> xy(2 * (size_t)M.nv), mp(2 * (size_t)M.nv);
            M.tri.assign(3 * (size_t)M.nt, -1);
            M.patch.assign((size_t)M.nt, -1);
            if (morph_map_copy_dense(m, (morph_side)side, xy.data(), M.tri.data(), mp.data(), M.patch.data()) != MORPH_OK)
                return fail("morph_map_copy_dense failed"), false;
            for (int i = 0; i < M.nv; ++i) {
                V a{xy[2 * (size_t)i], xy[2 * (size_t)i + 1]}, b{mp[2 * (size_t)i], mp[2 * (size_t)i + 1]};
                if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(b.x) || !std::isfinite(b.y))
                    return fail("a non-finite dense position"), false;
                M.xy.push_back(a);
                M.mapped.push_back(b);
                M.extent = std::max(M.extent, std::max(std::fabs(a.x), std::fabs(a.y)));
                scale = std::max(scale, std::max(std::max(std::fabs(a.x), std::fabs(a.y)), std::max(std::fabs(b.x), std::fabs(b.y))));
            }
            std::vector<char> used((size_t)M.nv, 0);
            for (int v : M.tri) {
                if (v < 0 || v >= M.nv) return fail("a dense index out of range"), false;
                used[(size_t)v] = 1;
            }
            if (std::count(used.begin(), used.end(), 0))
                fail("side " + std::to_string(side) + ": dense vertices in no triangle");
            for (int p : M.patch)
                if (p < 0 || p >= info.num_patches) return fail("a dense patch id out of range"), false;
        }
        return true;
    }

    // Exact orientation of both meshes both ways; flat and sliver images count as folded.
    void orientation() {
        for (int side = 0; side < 2; ++side) {
            const Mesh &M = mesh[side];
            int pos = 0, neg = 0, flat = 0;
            for (int t = 0; t < M.nt; ++t) {
                const int *v = &M.tri[3 * (size_t)t];
                int s = orient(M.xy[(size_t)v[0]], M.xy[(size_t)v[1]], M.xy[(size_t)v[2]]);
                pos += s > 0, neg += s < 0, flat += s == 0;
            }
            if (flat) fail("side " + std::to_string(side) + ": " + std::to_string(flat) + " flat dense triangles");
            if (pos && neg) fail("side " + std::to_string(side) + ": dense triangles wind both ways");
            int sign = pos >= neg ? 1 : -1;
            std::string first;
            for (int t = 0; t < M.nt; ++t) {
                const int *v = &M.tri[3 * (size_t)t];
                V a = M.mapped[(size_t)v[0]], b = M.mapped[(size_t)v[1]], c = M.mapped[(size_t)v[2]];
                int s = orient(a, b, c);
                double l = std::max(dot(b - a, b - a), std::max(dot(c - b, c - b), dot(a - c, a - c)));
                bool sliver = s == sign && 0.5 * std::fabs(cross(b - a, c - a)) <= 1e-9 * l;
                if (s != sign || sliver) {
                    if (!r.inverted[side]++)
                        first = "triangle " + std::to_string(t) + " carried to " + fmtv(a) + " " + fmtv(b) + " " + fmtv(c);
                    r.slivers[side] += sliver;
                }
            }
            if (r.inverted[side] > (r.pushed ? r.slivers[side] : 0))
                fail("side " + std::to_string(side) + ": " + std::to_string(r.inverted[side]) + " of " +
                     std::to_string(M.nt) + " dense triangles fold when carried over (" + std::to_string(r.slivers[side]) +
                     " slivers); first: " + first);
        }
        if (info.inverted_dense != r.inverted[0] + r.inverted[1] - r.slivers[0] - r.slivers[1])
            fail("info.inverted_dense " + std::to_string(info.inverted_dense) + " but " +
                 std::to_string(r.inverted[0] + r.inverted[1] - r.slivers[0] - r.slivers[1]) + " measured");
    }

    // Samples on the drawn features, in order; then the chords between consecutive samples.
    void features() {
        const int nc = (int)curves[0].size(), ns = r.num_samples;
        std::vector<int> on_any(2 * (size_t)ns, 0);
        int bad_kind = 0;
        for (int k = 0; k < nc; ++k) {
            const Curve &cs = curves[0][(size_t)k], &cd = curves[1][(size_t)k];
            if (cs.kind != cd.kind) {
                ++bad_kind;
                continue;
            }
            std::vector<std::pair<double, int>> on;  // source parameter, sample
            std::vector<double> pd((size_t)ns, -1);
            double Ls = 0, Ld = 0;
            int one_side = 0;
            for (int i = 0; i < ns; ++i) {
                double a = curve_param(cs, samples[0][(size_t)i], near_tol(), &Ls);
                double b = curve_param(cd, samples[1][(size_t)i], near_tol(), &Ld);
                if ((a >= 0) != (b >= 0)) ++one_side;
                if (a >= 0) on_any[2 * (size_t)i] = 1;
                if (b >= 0) on_any[2 * (size_t)i + 1] = 1;
                if (a >= 0 && b >= 0) on.push_back({a, i}), pd[(size_t)i] = b;
            }
            std::string K = "constraint " + std::to_string(k) + " (kind " + std::to_string((int)cs.kind) + "): ";
            if (one_side) fail(K + std::to_string(one_side) + " samples lie on it on one side only");
            if (on.empty()) {
                fail(K + "no sample on it");
                continue;
            }
            std::sort(on.begin(), on.end());
            if (cs.kind == MORPH_POINT) {
                if (on.size() != 1) fail(K + std::to_string(on.size()) + " samples at a point feature");
                continue;
            }
            const double ts = near_tol(), td = near_tol();
            if (on.front().first > ts || pd[(size_t)on.front().second] > td) fail(K + "no sample at its first point on both sides");
            if (!cs.closed() && (std::fabs(on.back().first - Ls) > ts || std::fabs(pd[(size_t)on.back().second] - Ld) > td))
                fail(K + "no sample at its last point on both sides");
            int order = 0;
            for (size_t j = 0; j + 1 < on.size(); ++j) order += !(pd[(size_t)on[j + 1].second] > pd[(size_t)on[j].second]);
            if (order) fail(K + "samples in another order on the target side (" + std::to_string(order) + ")");
            if (on.size() < (cs.closed() ? 3u : 2u)) fail(K + "too few samples");
            for (size_t j = 0; j + 1 < on.size(); ++j) chord(on[j].second, on[j + 1].second, K);
            if (cs.closed() && on.size() >= 3) chord(on.back().second, on.front().second, K);
        }
        if (bad_kind) fail(std::to_string(bad_kind) + " constraints differ in kind between the shapes");
        int stray = 0;
        for (int v : on_any) stray += !v;
        if (stray) fail(std::to_string(stray) + " samples lie on no drawn feature");
    }

    // The dense vertices on the chord from sample i to sample j on each side, as a chain of edges
    // carried linearly onto the other side's chord.
    std::unordered_map<uint64_t, char> edges[2];
    PointGrid *grid[2] = {nullptr, nullptr};
    void chord(int i, int j, const std::string &K) {
        for (int side = 0; side < 2; ++side) {
            const Mesh &M = mesh[side];
            V a = samples[side][(size_t)i], b = samples[side][(size_t)j];
            V qa = samples[1 - side][(size_t)i], qb = samples[1 - side][(size_t)j];
            double L = dist(a, b), tol = near_tol();
            if (!(L > 0)) {
                fail(K + "two consecutive samples coincide at " + fmtv(a));
                return;
            }
            std::vector<std::pair<double, int>> on;
            grid[side]->box(std::min(a.x, b.x) - tol, std::min(a.y, b.y) - tol, std::max(a.x, b.x) + tol,
                            std::max(a.y, b.y) + tol, [&](int v) {
                                double t;
                                if (seg_dist(M.xy[(size_t)v], a, b, &t) <= tol) on.push_back({dist(M.xy[(size_t)v], a) / L, v});
                            });
            std::sort(on.begin(), on.end());
            if (on.size() < 2 || dist(M.xy[(size_t)on.front().second], a) > tol || dist(M.xy[(size_t)on.back().second], b) > tol) {
                fail(K + "side " + std::to_string(side) + ": the chord " + fmtv(a) + " - " + fmtv(b) +
                     " does not run between dense vertices");
                continue;
            }
            int broken = 0;
            for (size_t k = 0; k + 1 < on.size(); ++k) broken += !edges[side].count(edge_key(on[k].second, on[k + 1].second));
            if (broken)
                fail(K + "side " + std::to_string(side) + ": the chord " + fmtv(a) + " - " + fmtv(b) + " is not a chain of dense edges (" +
                     std::to_string(broken) + " gaps)");
            for (auto &e : on) {
                V want = qa + e.first * (qb - qa), got = M.mapped[(size_t)e.second];
                double err = dist(want, got);
                r.seam_error = std::max(r.seam_error, err);
                if (err > exact_tol()) {
                    fail(K + "side " + std::to_string(side) + ": seam vertex " + fmtv(M.xy[(size_t)e.second]) + " is carried to " +
                         fmtv(got) + ", off its linear place " + fmtv(want));
                    break;
                }
            }
        }
    }

    // Every sample is one dense vertex on each side, carried onto its counterpart; and so is
    // morph_map_point's answer.
    void feature_error() {
        int refused = 0, not_vertex = 0;
        double dense_err = 0;
        for (int side = 0; side < 2; ++side) {
            const Mesh &M = mesh[side];
            for (int i = 0; i < r.num_samples; ++i) {
                V p = samples[side][(size_t)i], q = samples[1 - side][(size_t)i];
                std::vector<int> hit = grid[side]->near(p, near_tol());
                if (hit.size() != 1) ++not_vertex;
                else dense_err = std::max(dense_err, dist(M.mapped[(size_t)hit[0]], q));
                if (!o.roundtrips) continue;
                double x, y;
                if (morph_map_point(m, (morph_side)side, p.x, p.y, &x, &y) != MORPH_OK) ++refused;
                else r.feature_error = std::max(r.feature_error, dist({x, y}, q));
            }
        }
        r.feature_error = std::max(r.feature_error, dense_err);
        if (not_vertex) fail(std::to_string(not_vertex) + " samples are not exactly one dense vertex");
        if (refused) fail("morph_map_point refused " + std::to_string(refused) + " samples");
        if (!(r.feature_error < o.feature_tol))
            fail("feature error " + num(r.feature_error) + " px (dense " + num(dense_err) + ")");
        if (!(info.max_feature_error >= 0 && info.max_feature_error < o.feature_tol))
            fail("info.max_feature_error " + num(info.max_feature_error));
        if (!(std::fabs(info.max_feature_error - dense_err) <= 1e-6))
            fail("info.max_feature_error " + num(info.max_feature_error) + " but " + num(dense_err) +
                 " measured at the dense vertices");
    }

    // Patches whose target mesh is the source mesh carried over: the same triangles, as position
    // triples, on both sides.
    std::vector<char> shared_patches() {
        int np = info.num_patches;
        std::vector<std::map<std::vector<uint64_t>, int>> tris((size_t)np);
        auto bits = [](double d) {
            uint64_t u;
            std::memcpy(&u, &d, 8);
            return u;
        };
        for (int side = 0; side < 2; ++side) {
            const Mesh &M = mesh[side];
            const std::vector<V> &P = side ? M.xy : M.mapped;  // target positions of either mesh
            for (int t = 0; t < M.nt; ++t) {
                std::vector<uint64_t> k;
                for (int c = 0; c < 3; ++c) {
                    V p = P[(size_t)M.tri[3 * (size_t)t + c]];
                    k.push_back(bits(p.x) ^ (bits(p.y) * 0x9E3779B97F4A7C15ull));
                }
                std::sort(k.begin(), k.end());
                tris[(size_t)M.patch[(size_t)t]][k] += side ? -1 : 1;
            }
        }
        std::vector<char> shared((size_t)np, 1);
        for (int p = 0; p < np; ++p)
            for (auto &kv : tris[(size_t)p])
                if (kv.second != 0) shared[(size_t)p] = 0;
        return shared;
    }

    // morph_map_point at points strictly inside dense triangles, and back.
    void roundtrips() {
        std::vector<char> shared = shared_patches();
        for (char s : shared) (s ? r.shared_patches : r.other_patches)++;
        for (int side = 0; side < 2; ++side) {
            const Mesh &M = mesh[side];
            int stride = std::max(1, M.nt / std::max(1, o.max_points));
            int refused = 0, off = 0;
            std::string first;
            for (int t = 0; t < M.nt; t += stride) {
                const int *v = &M.tri[3 * (size_t)t];
                double w0 = 0.2 + 0.13 * ((t * 7) % 5) / 4.0, w1 = 0.2 + 0.1 * ((t * 3) % 4) / 3.0, w2 = 1 - w0 - w1;
                V a = M.xy[(size_t)v[0]], b = M.xy[(size_t)v[1]], c = M.xy[(size_t)v[2]];
                V p = w0 * a + w1 * b + w2 * c;
                V want = w0 * M.mapped[(size_t)v[0]] + w1 * M.mapped[(size_t)v[1]] + w2 * M.mapped[(size_t)v[2]];
                double x, y, bx, by;
                if (morph_map_point(m, (morph_side)side, p.x, p.y, &x, &y) != MORPH_OK) {
                    ++refused;
                    continue;
                }
                double lim = exact_tol() + 1e-6 * dist(M.mapped[(size_t)v[0]], M.mapped[(size_t)v[1]]);
                if (dist({x, y}, want) > lim) {
                    if (!off++) first = "point " + fmtv(p) + " maps to " + fmtv({x, y}) + ", its triangle says " + fmtv(want);
                }
                if (morph_map_point(m, (morph_side)(1 - side), x, y, &bx, &by) != MORPH_OK) {
                    ++refused;
                    continue;
                }
                double e = dist({bx, by}, p);
                // the way back locates the point in the triangle's image, whose rounding grows
                // with how thin that image is (its longest edge squared over its area)
                V ma = M.mapped[(size_t)v[0]], mb = M.mapped[(size_t)v[1]], mc = M.mapped[(size_t)v[2]];
                double l2 = std::max(dot(mb - ma, mb - ma), std::max(dot(mc - mb, mc - mb), dot(ma - mc, ma - mc)));
                double thin = l2 / std::max(0.5 * std::fabs(cross(mb - ma, mc - ma)), 1e-300);
                e = std::max(0.0, e - 8 * 2.2e-16 * scale * thin);
                if (shared[(size_t)M.patch[(size_t)t]]) r.roundtrip_shared = std::max(r.roundtrip_shared, e);
                else r.roundtrip_other = std::max(r.roundtrip_other, e);
            }
            if (refused) fail("side " + std::to_string(side) + ": morph_map_point refused " + std::to_string(refused) + " points inside the mesh");
            if (off) fail("side " + std::to_string(side) + ": " + std::to_string(off) + " points off their triangle's image; " + first);
        }
        // a pushed point's path leaves needles (edges of 1e-7 px beside ones of tens of pixels),
        // whose point location rounds far more than a well-shaped triangle's: 1e-5 px there
        double shared_tol = r.pushed ? std::max(exact_tol(), 1e-5 * std::min(1.0, scale)) : exact_tol();
        if (r.roundtrip_shared > shared_tol)
            fail("round trip through a shared patch mesh returns " + num(r.roundtrip_shared) + " px away");
        if (!(r.roundtrip_other <= o.roundtrip_bound))
            fail("round trip returns " + num(r.roundtrip_other) + " px away (bound " + num(o.roundtrip_bound) + ")");
    }

    void run(const morph_shape *src, const morph_shape *dst) {
        if (!read(src, dst)) return;
        for (int side = 0; side < 2; ++side) {
            const Mesh &M = mesh[side];
            for (int t = 0; t < M.nt; ++t)
                for (int k = 0; k < 3; ++k) edges[side][edge_key(M.tri[3 * (size_t)t + k], M.tri[3 * (size_t)t + (k + 1) % 3])] = 1;
        }
        PointGrid g0(mesh[0].xy), g1(mesh[1].xy);
        grid[0] = &g0, grid[1] = &g1;
        orientation();
        features();
        feature_error();
        if (o.roundtrips) roundtrips();
        grid[0] = grid[1] = nullptr;
    }
};

// Checks a map built from src and dst (the shapes given to morph_map_build).
inline Report check(const morph_map *m, const morph_shape *src, const morph_shape *dst, const Options &o = Options()) {
    Checker c(m, o);
    if (!m) {
        c.r.failures = "no map";
        return c.r;
    }
    c.run(src, dst);
    if (c.fails > 12) c.r.failures += "... " + std::to_string(c.fails - 12) + " more\n";
    return c.r;
}

}  // namespace check_map
