// Tests of the correspondence engine (issue 3): the guarantees of a built map, checked from the
// outside through the public API only, and the validation of shapes before anything is built.
#include "doctest.h"

#include "morph.h"
#include "test_geometry.h"
#include "check_map.h"
#include "pair_oracle.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

namespace {

using namespace test_geometry;

// A star-shaped outline r(a) = R (1 + small harmonics): simple for any phase.
Poly blob(V c, double r, int n, double ph = 0) {
    Poly p;
    for (int i = 0; i < n; ++i) {
        double a = 2 * kPi * i / n;
        double rr = r * (1 + 0.10 * std::cos(2 * a + 0.3 + ph) + 0.06 * std::cos(3 * a + 1.1 - ph) +
                         0.03 * std::cos(5 * a + 2.0 + 2 * ph));
        p.push_back({c.x + rr * std::cos(a), c.y + rr * std::sin(a)});
    }
    return p;
}

// A round body with two long thin ears on top (about 13 px wide, 110 px long).
Poly bunny(V c, double r) {
    Poly p;
    auto at = [&](double deg) {
        double a = deg * kPi / 180;
        return V{c.x + r * std::cos(a), c.y + r * std::sin(a)};
    };
    // body from the right ear's outer base (-70 deg) clockwise on screen round to the left ear's outer base (-110 = 250 deg)
    for (double d = -70; d <= 250 + 1e-9; d += 8) p.push_back(at(d));
    p.pop_back();
    p.push_back(at(250));
    auto ear = [&](double d0, double d1) {
        V b0 = at(d0), b1 = at(d1);
        double top = c.y - r - 110;
        for (double y = b0.y - 8; y > top + 4; y -= 8) p.push_back({b0.x, y});
        double mx = 0.5 * (b0.x + b1.x), hw = 0.5 * (b1.x - b0.x);
        for (int k = 0; k <= 6; ++k) {
            double a = kPi + kPi * k / 6.0;
            p.push_back({mx + hw * std::cos(a), top + hw * std::sin(a)});
        }
        for (double y = top + 8; y < b1.y - 4; y += 8) p.push_back({b1.x, y});
        p.push_back(b1);
    };
    ear(250, 265);
    for (double d = 268; d <= 272; d += 4) p.push_back(at(d));
    ear(275, 290);
    p.pop_back(); /* at(290) is at(-70), the first point, but for rounding: a 1e-14 px closing segment */
    return p;
}

struct Con {
    morph_kind kind = MORPH_BOUNDARY;
    Poly src, dst;
    double csrc[4] = {0, 0, 0, 0}, cdst[4] = {0, 0, 0, 0};  // circle: cx, cy, r, angle
    morph_constraint_options opt{};
    bool junction = false;  // touches another constraint: its sampling is split there
};

struct Pair {
    std::vector<Con> c;
    Con &add(morph_kind k, const Poly &p, bool junction = false) {
        Con x;
        x.kind = k;
        x.src = p;
        x.junction = junction;
        c.push_back(x);
        return c.back();
    }
    Con &circle(V ctr, double r, double a) {
        Con x;
        x.kind = MORPH_CIRCLE;
        x.csrc[0] = ctr.x, x.csrc[1] = ctr.y, x.csrc[2] = r, x.csrc[3] = a;
        c.push_back(x);
        return c.back();
    }
};

using Xf = std::function<V(V)>;

// The target of a pair: every source point sent through f (identical inputs give identical
// outputs, so junctions stay exact); a circle keeps its centre's image, and its radius and start
// angle come from the image of its first sample.
Pair apply(Pair p, const Xf &f) {
    for (Con &c : p.c) {
        if (c.kind == MORPH_CIRCLE) {
            V ctr{c.csrc[0], c.csrc[1]};
            double a = c.csrc[3] * kPi / 180;
            V first = ctr + c.csrc[2] * V{std::cos(a), std::sin(a)};
            V fc = f(ctr), ff = f(first);
            c.cdst[0] = fc.x, c.cdst[1] = fc.y, c.cdst[2] = dist(fc, ff);
            c.cdst[3] = std::atan2(ff.y - fc.y, ff.x - fc.x) * 180 / kPi;
        } else {
            c.dst.clear();
            for (V v : c.src) c.dst.push_back(f(v));
        }
    }
    return p;
}

struct Sim {
    double a, b, tx, ty;  // x' = a x - b y + tx, y' = b x + a y + ty
    static Sim make(V centre, double deg, double scale, V shift) {
        Sim s;
        double th = deg * kPi / 180;
        s.a = scale * std::cos(th);
        s.b = scale * std::sin(th);
        V c2{s.a * centre.x - s.b * centre.y, s.b * centre.x + s.a * centre.y};
        s.tx = centre.x - c2.x + shift.x;
        s.ty = centre.y - c2.y + shift.y;
        return s;
    }
    V operator()(V p) const { return {a * p.x - b * p.y + tx, b * p.x + a * p.y + ty}; }
    V inv(V q) const {
        double d = a * a + b * b;
        V r{q.x - tx, q.y - ty};
        return {(a * r.x + b * r.y) / d, (-b * r.x + a * r.y) / d};
    }
};

// A gentle target: a similarity plus a smooth displacement of a few pixels.
V gentle(V p) {
    static const Sim s = Sim::make({200, 200}, 12, 1.08, {6, -4});
    V q = s(p);
    return {q.x + 3.0 * std::sin(p.y / 37.0 + 0.4), q.y + 3.0 * std::cos(p.x / 41.0 + 1.3)};
}

morph_status add_con(morph_shape *sh, const Con &c, bool dst) {
    if (c.kind == MORPH_CIRCLE) {
        const double *q = dst ? c.cdst : c.csrc;
        return morph_shape_add_circle(sh, q[0], q[1], q[2], q[3], &c.opt, nullptr);
    }
    const Poly &p = dst ? c.dst : c.src;
    std::vector<double> xy;
    for (V v : p) xy.push_back(v.x), xy.push_back(v.y);
    return morph_shape_add(sh, c.kind, xy.data(), (int)p.size(), &c.opt, nullptr);
}

void fill(const Pair &p, Shapes &sh) {
    REQUIRE(sh.s != nullptr);
    REQUIRE(sh.d != nullptr);
    for (size_t i = 0; i < p.c.size(); ++i) {
        INFO("constraint " << i);
        REQUIRE(add_con(sh.s, p.c[i], false) == MORPH_OK);
        REQUIRE(add_con(sh.d, p.c[i], true) == MORPH_OK);
    }
}

morph_status build(const Pair &p, const morph_map_options *o, MapH &out, morph_diagnostic *diag = nullptr) {
    Shapes sh;
    fill(p, sh);
    morph_diagnostic local;
    morph_diagnostic *d = diag ? diag : &local;
    std::memset(d, 0, sizeof *d);
    morph_status st = morph_map_build(sh.s, sh.d, o, &out.m, d);
    if (st < 0) CHECK_MESSAGE(out.m == nullptr, "a failed build returned a map");
    return st;
}

// ------------------------------------------------------------------------------------------
// Reading a map back

struct Coarse {
    morph_map_info info{};
    std::vector<V> s, d;
    std::vector<int> tri, patch;
    int ns = 0, nt = 0;
};

Coarse get_coarse(const morph_map *m) {
    Coarse c;
    REQUIRE(morph_map_get_info(m, &c.info) == MORPH_OK);
    c.ns = c.info.num_samples;
    c.nt = c.info.num_coarse_triangles;
    REQUIRE(c.ns > 0);
    REQUIRE(c.nt > 0);
    std::vector<double> s(2 * c.ns), d(2 * c.ns);
    c.tri.resize(3 * c.nt);
    c.patch.resize(c.nt);
    REQUIRE(morph_map_copy_coarse(m, s.data(), d.data(), c.tri.data(), c.patch.data()) == MORPH_OK);
    for (int i = 0; i < c.ns; ++i) c.s.push_back({s[2 * i], s[2 * i + 1]}), c.d.push_back({d[2 * i], d[2 * i + 1]});
    return c;
}

struct Dense {
    std::vector<V> xy, mapped;
    std::vector<int> tri, patch;
    int nv = 0, nt = 0;
    V p(int t, int k) const { return xy[tri[3 * t + k]]; }
    V q(int t, int k) const { return mapped[tri[3 * t + k]]; }
};

Dense get_dense(const morph_map *m, morph_side side) {
    morph_map_info info;
    REQUIRE(morph_map_get_info(m, &info) == MORPH_OK);
    Dense D;
    D.nv = info.num_dense_vertices[side];
    D.nt = info.num_dense_triangles[side];
    REQUIRE(D.nv > 0);
    REQUIRE(D.nt > 0);
    std::vector<double> xy(2 * D.nv), mp(2 * D.nv);
    D.tri.resize(3 * D.nt);
    D.patch.resize(D.nt);
    REQUIRE(morph_map_copy_dense(m, side, xy.data(), D.tri.data(), mp.data(), D.patch.data()) == MORPH_OK);
    for (int i = 0; i < D.nv; ++i) {
        D.xy.push_back({xy[2 * i], xy[2 * i + 1]});
        D.mapped.push_back({mp[2 * i], mp[2 * i + 1]});
    }
    int bad = 0;
    for (int t = 0; t < 3 * D.nt; ++t) bad += D.tri[t] < 0 || D.tri[t] >= D.nv;
    REQUIRE(bad == 0);
    return D;
}

// A uniform bucket grid over boxes, for near queries.
struct Grid {
    double x0 = 0, y0 = 0, cell = 1;
    int nx = 1, ny = 1;
    std::vector<std::vector<int>> cells;
    Grid(double xmin, double ymin, double xmax, double ymax, double c) : x0(xmin - 1), y0(ymin - 1), cell(c) {
        nx = std::max(1, (int)((xmax - xmin + 2) / c) + 1);
        ny = std::max(1, (int)((ymax - ymin + 2) / c) + 1);
        cells.resize((size_t)nx * ny);
    }
    int cx(double x) const { return std::max(0, std::min(nx - 1, (int)std::floor((x - x0) / cell))); }
    int cy(double y) const { return std::max(0, std::min(ny - 1, (int)std::floor((y - y0) / cell))); }
    void insert(int id, double xa, double ya, double xb, double yb) {
        for (int j = cy(ya); j <= cy(yb); ++j)
            for (int i = cx(xa); i <= cx(xb); ++i) cells[(size_t)j * nx + i].push_back(id);
    }
    template <class F> void query(double x, double y, double r, F f) const {
        for (int j = cy(y - r); j <= cy(y + r); ++j)
            for (int i = cx(x - r); i <= cx(x + r); ++i)
                for (int id : cells[(size_t)j * nx + i]) f(id);
    }
};

void bbox(const std::vector<V> &pts, double &xa, double &ya, double &xb, double &yb) {
    xa = ya = std::numeric_limits<double>::infinity();
    xb = yb = -xa;
    for (V p : pts) xa = std::min(xa, p.x), ya = std::min(ya, p.y), xb = std::max(xb, p.x), yb = std::max(yb, p.y);
}

Grid point_grid(const std::vector<V> &pts, double cell) {
    double xa, ya, xb, yb;
    bbox(pts, xa, ya, xb, yb);
    Grid g(xa, ya, xb, yb, cell);
    for (int i = 0; i < (int)pts.size(); ++i) g.insert(i, pts[i].x, pts[i].y, pts[i].x, pts[i].y);
    return g;
}

std::vector<int> near_points(const Grid &g, const std::vector<V> &pts, V p, double tol) {
    std::vector<int> r;
    g.query(p.x, p.y, tol, [&](int i) {
        if (dist(pts[i], p) <= tol) r.push_back(i);
    });
    return r;
}

std::string fmt(V p) {
    char b[64];
    std::snprintf(b, sizeof b, "(%.9g, %.9g)", p.x, p.y);
    return b;
}

uint64_t ekey(int a, int b) {
    if (a > b) std::swap(a, b);
    return ((uint64_t)(uint32_t)a << 32) | (uint32_t)b;
}

// Edges of a triangle list: count of uses and the sum of directions (+1 for a<b).
struct Edges {
    std::unordered_map<uint64_t, std::pair<int, int>> m;
    explicit Edges(const std::vector<int> &tri) {
        for (size_t t = 0; t + 2 < tri.size(); t += 3)
            for (int k = 0; k < 3; ++k) {
                int a = tri[t + k], b = tri[t + (k + 1) % 3];
                auto &e = m[ekey(a, b)];
                e.first++;
                e.second += a < b ? 1 : -1;
            }
    }
    bool has(int a, int b) const { return m.count(ekey(a, b)) != 0; }
};

// The outline of the coarse mesh on one side: edges used by one coarse triangle.
std::vector<std::pair<V, V>> coarse_outline(const Coarse &C, bool dst) {
    Edges E(C.tri);
    std::vector<std::pair<V, V>> out;
    const std::vector<V> &P = dst ? C.d : C.s;
    for (auto &kv : E.m)
        if (kv.second.first == 1) out.push_back({P[kv.first >> 32], P[kv.first & 0xffffffffu]});
    return out;
}

// ------------------------------------------------------------------------------------------
// The checks

// Coarse mesh: indices valid, counter-clockwise (y up) in the source, samples distinct,
// single-triangle patches not inverted in the target (unless `untangled`: L3 mended the dense
// mesh, and the coarse one is where it started).
void check_coarse(const Coarse &C, bool untangled = false) {
    int bad_index = 0, not_ccw = 0, dup = 0, tri_patch_inverted = 0;
    for (int t = 0; t < C.nt; ++t) {
        int a = C.tri[3 * t], b = C.tri[3 * t + 1], c = C.tri[3 * t + 2];
        if (a < 0 || b < 0 || c < 0 || a >= C.ns || b >= C.ns || c >= C.ns) {
            ++bad_index;
            continue;
        }
        if (orient(C.s[a], C.s[b], C.s[c]) <= 0) ++not_ccw;
    }
    REQUIRE(bad_index == 0);
    CHECK_MESSAGE(not_ccw == 0, "coarse triangles not counter-clockwise in the source: " << not_ccw);
    std::vector<int> per_patch(C.info.num_patches > 0 ? C.info.num_patches : 1, 0);
    int bad_patch = 0;
    for (int t = 0; t < C.nt; ++t) {
        if (C.patch[t] < 0 || C.patch[t] >= C.info.num_patches) {
            ++bad_patch;
            continue;
        }
        per_patch[C.patch[t]]++;
    }
    CHECK_MESSAGE(bad_patch == 0, "coarse patch ids out of [0, num_patches): " << bad_patch);
    int empty = 0, multi = 0;
    for (int n : per_patch) empty += n == 0, multi += n > 1;
    CHECK_MESSAGE(empty == 0, "patches without a coarse triangle: " << empty);
    CHECK(multi <= C.info.num_polygon_patches);
    for (int t = 0; t < C.nt && bad_patch == 0; ++t) {
        if (per_patch[C.patch[t]] != 1) continue;
        int a = C.tri[3 * t], b = C.tri[3 * t + 1], c = C.tri[3 * t + 2];
        if (orient(C.d[a], C.d[b], C.d[c]) <= 0) ++tri_patch_inverted;
    }
    if (!untangled)
        CHECK_MESSAGE(tri_patch_inverted == 0,
                      "triangular patches inverted or degenerate in the target after repair: " << tri_patch_inverted);
    for (int side = 0; side < 2; ++side) {
        const std::vector<V> &P = side ? C.d : C.s;
        Grid g = point_grid(P, 4);
        for (int i = 0; i < C.ns; ++i)
            if (near_points(g, P, P[i], 1e-9).size() > 1) ++dup;
    }
    CHECK_MESSAGE(dup == 0, "coincident samples (a junction not shared): " << dup);
}

// Every sample maps onto its counterpart within 1e-4 both ways, through morph_map_point and
// through the dense correspondence at the one dense vertex that sits on it.
void check_features(const morph_map *m, const Coarse &C, const Dense D[2]) {
    double err_point = 0, err_dense = 0;
    int st_fail = 0, not_one_vertex = 0;
    std::string first;
    for (int side = 0; side < 2; ++side) {
        const std::vector<V> &P = side ? C.d : C.s, &Q = side ? C.s : C.d;
        Grid g = point_grid(D[side].xy, 4);
        for (int i = 0; i < C.ns; ++i) {
            double ox = 0, oy = 0;
            morph_status st = morph_map_point(m, (morph_side)side, P[i].x, P[i].y, &ox, &oy);
            if (st != MORPH_OK) {
                if (!st_fail++) first = "morph_map_point(side " + std::to_string(side) + ", sample " + fmt(P[i]) +
                                        ") returned " + morph_status_string(st);
            } else {
                double e = dist({ox, oy}, Q[i]);
                if (e > err_point) err_point = e;
            }
            std::vector<int> hits = near_points(g, D[side].xy, P[i], 1e-7);
            if (hits.size() != 1) {
                if (!not_one_vertex++)
                    first += " | sample " + fmt(P[i]) + " side " + std::to_string(side) + " has " +
                             std::to_string(hits.size()) + " dense vertices";
                continue;
            }
            double e = dist(D[side].mapped[hits[0]], Q[i]);
            if (e > err_dense) err_dense = e;
        }
    }
    INFO(first);
    CHECK(st_fail == 0);
    CHECK(not_one_vertex == 0);
    CHECK_MESSAGE(err_point < 1e-4, "feature error through morph_map_point: " << err_point);
    CHECK_MESSAGE(err_dense < 1e-4, "feature error at dense vertices: " << err_dense);
    CHECK(C.info.max_feature_error < 1e-4);
}

// Orientation: all dense triangles of a side wind the same way, none is degenerate, and carried
// to the other side none turns over or collapses. Returns the number inverted.
int check_orientation(const Dense &D, const char *what) {
    int pos = 0, neg = 0, zero = 0, inverted = 0;
    std::string first;
    for (int t = 0; t < D.nt; ++t) {
        int o = orient(D.p(t, 0), D.p(t, 1), D.p(t, 2));
        pos += o > 0, neg += o < 0, zero += o == 0;
    }
    int s = pos >= neg ? 1 : -1;
    for (int t = 0; t < D.nt; ++t) {
        int o = orient(D.q(t, 0), D.q(t, 1), D.q(t, 2));
        if (o != s) {
            if (!inverted++)
                first = "triangle " + std::to_string(t) + " at " + fmt(D.p(t, 0)) + " " + fmt(D.p(t, 1)) + " " +
                        fmt(D.p(t, 2)) + " maps to " + fmt(D.q(t, 0)) + " " + fmt(D.q(t, 1)) + " " + fmt(D.q(t, 2));
        }
    }
    INFO(std::string(what) << ": " << first);
    CHECK_MESSAGE(zero == 0, "degenerate dense triangles: " << zero);
    CHECK_MESSAGE(std::min(pos, neg) == 0, "mixed winding: " << pos << " vs " << neg);
    CHECK_MESSAGE(inverted == 0, "dense triangles inverted when carried over: " << inverted << " of " << D.nt);
    return inverted;
}

// Conformity of one dense mesh: an edge is used by at most two triangles, in opposite
// directions; an edge used once lies on the shape's outline; no vertex lies on (or within
// 1e-6 of) the inside of an edge it is not an end of; no two vertices coincide.
void check_conformity(const Dense &D, const Coarse &C, bool dst, const char *what) {
    INFO(std::string(what));
    Edges E(D.tri);
    int over = 0, same_dir = 0, open_inside = 0, tj_exact = 0, tj_near = 0, dup = 0, degenerate_idx = 0;
    std::string first;
    for (int t = 0; t < D.nt; ++t) {
        int a = D.tri[3 * t], b = D.tri[3 * t + 1], c = D.tri[3 * t + 2];
        if (a == b || b == c || a == c) ++degenerate_idx;
    }
    auto outline = coarse_outline(C, dst);
    double xa, ya, xb, yb;
    bbox(D.xy, xa, ya, xb, yb);
    Grid og(xa, ya, xb, yb, 8);
    for (int i = 0; i < (int)outline.size(); ++i) {
        V a = outline[i].first, b = outline[i].second;
        og.insert(i, std::min(a.x, b.x) - 1e-5, std::min(a.y, b.y) - 1e-5, std::max(a.x, b.x) + 1e-5,
                  std::max(a.y, b.y) + 1e-5);
    }
    auto on_outline = [&](V p) {
        bool on = false;
        og.query(p.x, p.y, 1e-5, [&](int i) {
            if (seg_dist(p, outline[i].first, outline[i].second) < 1e-6) on = true;
        });
        return on;
    };
    Grid eg(xa, ya, xb, yb, 6);
    std::vector<std::pair<int, int>> elist;
    for (auto &kv : E.m) {
        int a = (int)(kv.first >> 32), b = (int)(kv.first & 0xffffffffu);
        if (kv.second.first > 2) ++over;
        if (kv.second.first == 2 && kv.second.second != 0) ++same_dir;
        if (kv.second.first == 1) {
            V pa = D.xy[a], pb = D.xy[b];
            if (!on_outline(pa) || !on_outline(pb) || !on_outline(0.5 * (pa + pb))) {
                if (!open_inside++) first = "open edge inside the shape: " + fmt(pa) + " - " + fmt(pb);
            }
        }
        V pa = D.xy[a], pb = D.xy[b];
        eg.insert((int)elist.size(), std::min(pa.x, pb.x) - 1e-6, std::min(pa.y, pb.y) - 1e-6,
                  std::max(pa.x, pb.x) + 1e-6, std::max(pa.y, pb.y) + 1e-6);
        elist.push_back({a, b});
    }
    for (int v = 0; v < D.nv; ++v) {
        V p = D.xy[v];
        eg.query(p.x, p.y, 1e-6, [&](int e) {
            int a = elist[e].first, b = elist[e].second;
            if (a == v || b == v) return;
            V pa = D.xy[a], pb = D.xy[b];
            bool strictly_inside_box = std::min(pa.x, pb.x) <= p.x && p.x <= std::max(pa.x, pb.x) &&
                                       std::min(pa.y, pb.y) <= p.y && p.y <= std::max(pa.y, pb.y) &&
                                       !(p.x == pa.x && p.y == pa.y) && !(p.x == pb.x && p.y == pb.y);
            if (strictly_inside_box && orient(pa, pb, p) == 0) {
                if (!tj_exact++) first += " | vertex " + fmt(p) + " exactly on edge " + fmt(pa) + " - " + fmt(pb);
            }
            double tp;
            if (seg_dist(p, pa, pb, &tp) < 1e-6 && tp > 0 && tp < 1) {
                if (!tj_near++) first += " | vertex " + fmt(p) + " within 1e-6 of edge " + fmt(pa) + " - " + fmt(pb);
            }
        });
    }
    Grid pg = point_grid(D.xy, 4);
    for (int v = 0; v < D.nv; ++v)
        if (near_points(pg, D.xy, D.xy[v], 1e-9).size() > 1) ++dup;
    std::vector<char> used(D.nv, 0);
    for (int i : D.tri) used[i] = 1;
    int unused = (int)std::count(used.begin(), used.end(), 0);
    INFO(first);
    CHECK(degenerate_idx == 0);
    CHECK_MESSAGE(over == 0, "edges used by more than two triangles: " << over);
    CHECK_MESSAGE(same_dir == 0, "edges traversed twice in the same direction: " << same_dir);
    CHECK_MESSAGE(open_inside == 0, "open edges off the outline (cracks, T-junctions): " << open_inside);
    CHECK_MESSAGE(tj_exact == 0, "T-junctions (exact): " << tj_exact);
    CHECK_MESSAGE(tj_near == 0, "T-junctions (within 1e-6): " << tj_near);
    CHECK_MESSAGE(dup == 0, "coincident dense vertices: " << dup);
    CHECK_MESSAGE(unused == 0, "dense vertices in no triangle: " << unused);
}

double tri_area(V a, V b, V c) { return 0.5 * cross(b - a, c - a); }

// Coverage: the dense triangles of a side fill exactly the region of its coarse mesh, and
// carried over they fill the other side's region exactly once (with no inversions, a degree-one
// cover: a bijection).
void check_area(const Dense &D, const Coarse &C, bool dst, const char *what) {
    INFO(std::string(what));
    double coarse_own = 0, coarse_other = 0;
    for (int t = 0; t < C.nt; ++t) {
        int a = C.tri[3 * t], b = C.tri[3 * t + 1], c = C.tri[3 * t + 2];
        double as = tri_area(C.s[a], C.s[b], C.s[c]), ad = tri_area(C.d[a], C.d[b], C.d[c]);
        coarse_own += dst ? ad : as;
        coarse_other += dst ? as : ad;
    }
    double own = 0, own_signed = 0, mapped_signed = 0;
    for (int t = 0; t < D.nt; ++t) {
        double a = tri_area(D.p(t, 0), D.p(t, 1), D.p(t, 2));
        own += std::fabs(a);
        own_signed += a;
        mapped_signed += tri_area(D.q(t, 0), D.q(t, 1), D.q(t, 2));
    }
    double s = own_signed >= 0 ? 1 : -1;
    CHECK(coarse_own > 0);
    CHECK(coarse_other > 0);
    CHECK_MESSAGE(std::fabs(own - coarse_own) <= 1e-9 * coarse_own + 1e-6,
                  "dense area " << own << " vs region " << coarse_own);
    CHECK_MESSAGE(std::fabs(s * mapped_signed - coarse_other) <= 1e-7 * coarse_other + 1e-6,
                  "carried-over dense area " << s * mapped_signed << " vs other region " << coarse_other);
}

// Seams: along every coarse edge between two patches (or on the outline) the dense vertices of
// the source form a chain of dense edges, sit on the target edge at the same arc-length
// parameter once carried over, and the target mesh has exactly those vertices, chained, mapped
// back to the same source points.
void check_seams(const Coarse &C, const Dense D[2]) {
    Edges CE(C.tri);
    std::unordered_map<uint64_t, std::vector<int>> patches_of_edge;
    for (int t = 0; t < C.nt; ++t)
        for (int k = 0; k < 3; ++k) patches_of_edge[ekey(C.tri[3 * t + k], C.tri[3 * t + (k + 1) % 3])].push_back(C.patch[t]);
    Edges E0(D[0].tri), E1(D[1].tri);
    Grid g0 = point_grid(D[0].xy, 4), g1 = point_grid(D[1].xy, 4);
    int seams = 0, not_chained = 0, off_param = 0, count_mismatch = 0, pos_mismatch = 0, back_mismatch = 0;
    std::string first;
    auto collect = [](const Dense &Dn, const Grid &g, V a, V b) {
        std::vector<std::pair<double, int>> r;
        double xa = std::min(a.x, b.x), xb = std::max(a.x, b.x), ya = std::min(a.y, b.y), yb = std::max(a.y, b.y);
        double cx = 0.5 * (xa + xb), cy = 0.5 * (ya + yb), rad = 0.5 * std::max(xb - xa, yb - ya) + 1e-6;
        g.query(cx, cy, rad, [&](int i) {
            double t;
            if (seg_dist(Dn.xy[i], a, b, &t) < 1e-6) r.push_back({t, i});
        });
        std::sort(r.begin(), r.end());
        r.erase(std::unique(r.begin(), r.end(), [](const std::pair<double, int> &x, const std::pair<double, int> &y) {
                    return x.second == y.second;
                }),
                r.end());
        return r;
    };
    for (auto &kv : patches_of_edge) {
        const std::vector<int> &ps = kv.second;
        if (ps.size() == 2 && ps[0] == ps[1]) continue;  // inside one polygon patch: not a seam
        ++seams;
        int ia = (int)(kv.first >> 32), ib = (int)(kv.first & 0xffffffffu);
        V sa = C.s[ia], sb = C.s[ib], da = C.d[ia], db = C.d[ib];
        auto L0 = collect(D[0], g0, sa, sb);
        auto L1 = collect(D[1], g1, da, db);
        if (L0.size() < 2 || L1.size() != L0.size()) {
            if (!count_mismatch++)
                first += " | seam " + fmt(sa) + "-" + fmt(sb) + ": " + std::to_string(L0.size()) + " source vs " +
                         std::to_string(L1.size()) + " target vertices";
            continue;
        }
        for (size_t k = 0; k + 1 < L0.size(); ++k)
            if (!E0.has(L0[k].second, L0[k + 1].second)) ++not_chained;
        for (size_t k = 0; k + 1 < L1.size(); ++k)
            if (!E1.has(L1[k].second, L1[k + 1].second)) ++not_chained;
        for (size_t k = 0; k < L0.size(); ++k) {
            double u = dist(D[0].xy[L0[k].second], sa) / dist(sa, sb);
            V expect = da + u * (db - da);
            V got = D[0].mapped[L0[k].second];
            if (dist(got, expect) > 1e-6) {
                if (!off_param++)
                    first += " | seam vertex " + fmt(D[0].xy[L0[k].second]) + " maps to " + fmt(got) +
                             ", arc length says " + fmt(expect);
            }
            if (dist(D[1].xy[L1[k].second], got) > 1e-6) {
                if (!pos_mismatch++)
                    first += " | target seam vertex " + fmt(D[1].xy[L1[k].second]) + " vs carried source " + fmt(got);
            }
            if (dist(D[1].mapped[L1[k].second], D[0].xy[L0[k].second]) > 1e-6) ++back_mismatch;
        }
    }
    INFO(first);
    CHECK(seams > 0);
    CHECK_MESSAGE(count_mismatch == 0, "seams whose two sides have different vertex counts: " << count_mismatch);
    CHECK_MESSAGE(not_chained == 0, "seam vertex pairs not joined by a dense edge: " << not_chained);
    CHECK_MESSAGE(off_param == 0, "seam vertices not at their arc-length place on the target edge: " << off_param);
    CHECK_MESSAGE(pos_mismatch == 0, "target seam vertices not at the carried source seam points: " << pos_mismatch);
    CHECK_MESSAGE(back_mismatch == 0, "target seam vertices not mapped back to the source seam points: " << back_mismatch);
}

// Patches: every dense triangle lies inside the coarse region of the patch it names, on both
// sides, and every patch has dense triangles on both sides.
void check_patches(const Coarse &C, const Dense D[2]) {
    int np = C.info.num_patches;
    REQUIRE(np > 0);
    std::vector<std::vector<std::pair<int, int>>> bnd(np);  // oriented boundary edges of each patch
    {
        std::vector<std::vector<std::pair<int, int>>> all(np);
        for (int t = 0; t < C.nt; ++t) {
            int p = C.patch[t];
            if (p < 0 || p >= np) continue;
            for (int k = 0; k < 3; ++k) all[p].push_back({C.tri[3 * t + k], C.tri[3 * t + (k + 1) % 3]});
        }
        for (int p = 0; p < np; ++p) {
            std::unordered_map<uint64_t, int> uses;
            for (auto e : all[p]) uses[ekey(e.first, e.second)]++;
            for (auto e : all[p])
                if (uses[ekey(e.first, e.second)] == 1) bnd[p].push_back(e);
        }
    }
    for (int side = 0; side < 2; ++side) {
        const std::vector<V> &P = side ? C.d : C.s;
        std::vector<int> count(np, 0);
        int bad_id = 0, outside = 0;
        std::string first;
        for (int t = 0; t < D[side].nt; ++t) {
            int p = D[side].patch[t];
            if (p < 0 || p >= np) {
                ++bad_id;
                continue;
            }
            count[p]++;
            V c = (1.0 / 3) * (D[side].p(t, 0) + D[side].p(t, 1) + D[side].p(t, 2));
            int wind = 0;
            for (auto e : bnd[p]) {
                V a = P[e.first], b = P[e.second];
                if (a.y <= c.y) {
                    if (b.y > c.y && orient(a, b, c) > 0) ++wind;
                } else if (b.y <= c.y && orient(a, b, c) < 0)
                    --wind;
            }
            if (wind == 0 && !outside++) first = "dense triangle at " + fmt(c) + " outside its patch " + std::to_string(p);
        }
        int empty = (int)std::count(count.begin(), count.end(), 0);
        INFO("side " << side << ": " << first);
        CHECK(bad_id == 0);
        CHECK_MESSAGE(outside == 0, "dense triangles outside their patch: " << outside);
        CHECK_MESSAGE(empty == 0, "patches without dense triangles: " << empty);
    }
}

// map_point at every dense vertex agrees with the dense correspondence, and going there and
// back returns within 0.5 px.
void check_roundtrip(const morph_map *m, const Dense D[2], int stride) {
    for (int side = 0; side < 2; ++side) {
        int st_fail = 0, disagree = 0, far = 0;
        double worst = 0;
        std::string first;
        for (int v = 0; v < D[side].nv; v += stride) {
            V p = D[side].xy[v];
            double x, y;
            morph_status st = morph_map_point(m, (morph_side)side, p.x, p.y, &x, &y);
            if (st != MORPH_OK) {
                if (!st_fail++) first = "there: " + fmt(p) + " gives " + morph_status_string(st);
                continue;
            }
            if (dist({x, y}, D[side].mapped[v]) > 1e-6) {
                if (!disagree++)
                    first += " | map_point " + fmt(p) + " = " + fmt({x, y}) + " but dense says " + fmt(D[side].mapped[v]);
            }
            double bx, by;
            st = morph_map_point(m, (morph_side)(1 - side), x, y, &bx, &by);
            if (st != MORPH_OK) {
                if (!st_fail++) first += " | back: " + fmt({x, y}) + " gives " + morph_status_string(st);
                continue;
            }
            double e = dist({bx, by}, p);
            worst = std::max(worst, e);
            if (e > 0.5) ++far;
        }
        INFO("from side " << side << ": " << first);
        CHECK_MESSAGE(st_fail == 0, "map_point refused a point of the map's own mesh: " << st_fail);
        CHECK_MESSAGE(disagree == 0, "map_point disagrees with the dense correspondence: " << disagree);
        CHECK_MESSAGE(far == 0, "round trips farther than 0.5 px: " << far << " (worst " << worst << ")");
    }
}

void check_info(const morph_map_info &I, const Pair &p, const Dense D[2]) {
    CHECK(I.num_constraints == (int)p.c.size());
    CHECK(I.num_samples > 0);
    CHECK(I.num_coarse_triangles > 0);
    CHECK(I.num_patches > 0);
    CHECK(I.num_patches <= I.num_coarse_triangles);
    CHECK(I.num_polygon_patches >= 0);
    CHECK(I.num_mean_value_patches >= 0);
    CHECK(I.num_mean_value_patches <= I.num_patches);
    CHECK(I.inverted_coarse >= 0);
    for (int k = 0; k < 5; ++k) CHECK(I.repaired_by_layer[k] >= 0);
    CHECK(I.num_dense_vertices[0] == D[0].nv);
    CHECK(I.num_dense_vertices[1] == D[1].nv);
    CHECK(I.num_dense_vertices[0] >= I.num_samples);
    CHECK(I.num_dense_vertices[1] >= I.num_samples);
    CHECK(I.inverted_dense == 0);
    CHECK(I.max_feature_error >= 0);
    CHECK(I.max_feature_error < 1e-4);
    CHECK(I.conformal_mean >= 1.0 - 1e-12);
    CHECK(I.conformal_max >= I.conformal_mean - 1e-12);
    CHECK(std::isfinite(I.conformal_max));
    CHECK(I.area_distortion_max >= 1.0 - 1e-12);
    CHECK(std::isfinite(I.area_distortion_max));
    CHECK(I.cg_iterations >= 0);
    CHECK(I.cg_max_residual >= 0);
    CHECK(I.cg_max_residual <= 1e-10 * 1.01);
    const double ms[] = {I.ms_sampling, I.ms_coarse, I.ms_dense, I.ms_solve, I.ms_compose};
    for (double t : ms) {
        CHECK(t >= 0);
        CHECK(t <= I.ms_total + 1e-9);
    }
    CHECK(I.ms_assembly >= 0);
    CHECK(I.ms_assembly <= I.ms_solve + 1e-9); /* a part of the solve stage */
    CHECK(I.bytes > 0);
}

// Samples: each constraint gets the same samples on both sides (a sample is on constraint k in
// the source exactly when it is on k in the target), in the same order along the curve, evenly
// spaced by arc length where nothing splits the curve, closed curves starting at their first point.
double on_param(const Con &c, bool dst, V p, double tol, double *total) {
    if (c.kind == MORPH_CIRCLE) {
        const double *q = dst ? c.cdst : c.csrc;
        V ctr{q[0], q[1]};
        double r = q[2];
        *total = 2 * kPi * r;
        if (std::fabs(dist(p, ctr) - r) > tol) return -1;
        double a = std::atan2(p.y - ctr.y, p.x - ctr.x) - q[3] * kPi / 180;
        a = std::fmod(a, 2 * kPi);
        if (a < 0) a += 2 * kPi;
        if (a * r > *total - tol) a = 0;
        return a * r;
    }
    const Poly &P = dst ? c.dst : c.src;
    if (c.kind == MORPH_POINT) {
        *total = 0;
        return dist(p, P[0]) <= tol ? 0 : -1;
    }
    bool closed = c.kind != MORPH_STROKE;
    size_t n = P.size(), segs = closed ? n : n - 1;
    double acc = 0, found = -1;
    for (size_t i = 0; i < segs; ++i) {
        V a = P[i], b = P[(i + 1) % n];
        double t;
        if (found < 0 && seg_dist(p, a, b, &t) <= tol) found = acc + t * dist(a, b);
        acc += dist(a, b);
    }
    *total = acc;
    if (closed && found > acc - tol) found = 0;
    return found;
}

void check_samples(const Coarse &C, const Pair &p, double spacing) {
    for (size_t k = 0; k < p.c.size(); ++k) {
        const Con &c = p.c[k];
        INFO("constraint " << k << " kind " << c.kind);
        std::vector<std::pair<double, int>> on_s;
        std::vector<double> par_d(C.ns, -1);
        double Ls = 0, Ld = 0;
        int side_mismatch = 0;
        for (int i = 0; i < C.ns; ++i) {
            double ps = on_param(c, false, C.s[i], 1e-6, &Ls);
            double pd = on_param(c, true, C.d[i], 1e-6, &Ld);
            if ((ps >= 0) != (pd >= 0)) ++side_mismatch;
            if (ps >= 0 && pd >= 0) on_s.push_back({ps, i}), par_d[i] = pd;
        }
        CHECK_MESSAGE(side_mismatch == 0, "samples on the constraint on one side only: " << side_mismatch);
        REQUIRE(!on_s.empty());
        std::sort(on_s.begin(), on_s.end());
        bool closed = c.kind == MORPH_BOUNDARY || c.kind == MORPH_HOLE || c.kind == MORPH_LOOP || c.kind == MORPH_CIRCLE;
        if (c.kind == MORPH_POINT) {
            CHECK(on_s.size() == 1);
            continue;
        }
        // the first given point (a stroke's both ends) is a sample on both sides
        CHECK_MESSAGE(on_s.front().first <= 1e-6, "no sample at the first point on the source side");
        CHECK_MESSAGE(par_d[on_s.front().second] <= 1e-6, "the first point's sample is not the target's first point");
        if (!closed) {
            CHECK(std::fabs(on_s.back().first - Ls) <= 1e-6);
            CHECK(std::fabs(par_d[on_s.back().second] - Ld) <= 1e-6);
        }
        if (c.opt.samples > 0 && !c.junction) CHECK((int)on_s.size() == c.opt.samples);
        if (c.opt.exact) {
            const Poly &S = c.src, &D = c.dst;
            CHECK(on_s.size() == S.size());
            // each given point is a sample, paired with the given point of the same rank
            for (size_t j = 0; j < S.size(); ++j) {
                int found = -1;
                for (int i = 0; i < C.ns; ++i)
                    if (dist(C.s[i], S[j]) < 1e-9) found = i;
                CHECK_MESSAGE(found >= 0, "given point " << j << " is not a sample");
                if (found >= 0) CHECK_MESSAGE(dist(C.d[found], D[j]) < 1e-9, "given point " << j << " paired wrongly");
            }
            continue;
        }
        // order preserved and equal arc-length gaps on both sides
        std::vector<double> gs, gd;
        int order = 0;
        for (size_t j = 0; j + 1 < on_s.size(); ++j) {
            gs.push_back(on_s[j + 1].first - on_s[j].first);
            gd.push_back(par_d[on_s[j + 1].second] - par_d[on_s[j].second]);
            if (gd.back() <= 0) ++order;
        }
        if (closed) {
            gs.push_back(Ls - on_s.back().first + on_s.front().first);
            gd.push_back(Ld - par_d[on_s.back().second] + par_d[on_s.front().second]);
        }
        CHECK_MESSAGE(order == 0, "samples in another order on the target side: " << order);
        if (c.junction) continue;
        double ms = Ls / gs.size(), md = Ld / gd.size();
        double dev = 0;
        for (size_t j = 0; j < gs.size(); ++j)
            dev = std::max(dev, std::max(std::fabs(gs[j] - ms), std::fabs(gd[j] - md)));
        CHECK_MESSAGE(dev <= 1e-6, "arc-length gaps not even: deviation " << dev);
        double longest = std::max(Ls, Ld);
        if (c.opt.samples == 0 && longest >= 4 * spacing) {
            double gap = longest / gs.size();
            CHECK_MESSAGE(gap <= 1.5 * spacing, "gap " << gap << " for spacing " << spacing);
            CHECK_MESSAGE(gap >= 0.5 * spacing, "gap " << gap << " for spacing " << spacing);
        }
    }
}

struct Checked {
    Coarse C;
    Dense D[2];
};

// Every guarantee of issue 3 on one built map.
// `coarse_kept`: the dense meshes follow the coarse one (seams on its edges, patches inside its
// triangles); false for a map that L3 untangled, whose coarse mesh is only where it started.
void check_all(const morph_map *m, const Pair &p, Checked *keep = nullptr, double spacing = 8, int stride = 1,
               bool coarse_kept = true) {
    Coarse C = get_coarse(m);
    Dense D[2] = {get_dense(m, MORPH_SRC), get_dense(m, MORPH_DST)};
    check_info(C.info, p, D);
    check_coarse(C, !coarse_kept);
    check_samples(C, p, spacing);
    check_features(m, C, D);
    check_orientation(D[0], "source mesh carried to the target");
    check_orientation(D[1], "target mesh carried to the source");
    check_conformity(D[0], C, false, "source dense mesh");
    check_conformity(D[1], C, true, "target dense mesh");
    check_area(D[0], C, false, "source dense mesh");
    check_area(D[1], C, true, "target dense mesh");
    /* seams linear along the coarse edges and target patch meshes made per patch: the map as
     * the patches made it, before the untangler or the smoothing moved seam vertices */
    if (coarse_kept && C.info.smooth_iterations == 0) {
        check_seams(C, D);
        check_patches(C, D);
    }
    check_roundtrip(m, D, stride);
    Shapes sh;
    fill(p, sh);
    check_map::Report rep = check_map::check(m, sh.s, sh.d);
    CHECK_MESSAGE(rep.ok(), "independent check: " << rep.failures);
    if (keep) {
        keep->C = C;
        keep->D[0] = D[0];
        keep->D[1] = D[1];
    }
}

// ------------------------------------------------------------------------------------------
// Test shapes (source side only; targets come from apply())

Pair shape_blob() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({200, 200}, 120, 60));
    p.add(MORPH_STROKE, {{150, 180}, {200, 160}, {250, 190}});
    p.add(MORPH_POINT, {{200, 240}});
    p.add(MORPH_POINT, {{160, 230}});
    return p;
}

Pair shape_two_boundaries() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({120, 150}, 70, 40));
    p.add(MORPH_BOUNDARY, blob({330, 170}, 60, 36, 1.0));
    p.add(MORPH_POINT, {{110, 160}});
    p.add(MORPH_POINT, {{335, 165}});
    p.add(MORPH_STROKE, {{90, 130}, {150, 140}});
    return p;
}

Pair shape_hole() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({200, 200}, 140, 72));
    p.add(MORPH_HOLE, circle_poly({200, 200}, 45, 24));
    p.add(MORPH_STROKE, {{100, 190}, {120, 205}, {135, 215}});
    p.add(MORPH_POINT, {{200, 290}});
    return p;
}

Pair shape_island() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({200, 200}, 150, 72));
    p.add(MORPH_HOLE, circle_poly({200, 200}, 80, 40));
    p.add(MORPH_BOUNDARY, blob({200, 200}, 40, 24, 2.0));
    p.add(MORPH_POINT, {{200, 200}});
    p.add(MORPH_POINT, {{200, 305}});
    return p;
}

// Strokes ending on a boundary vertex, a chord from boundary to boundary, a stroke ending on
// another stroke's vertex, a point on a stroke's vertex.
Pair shape_junctions() {
    Pair p;
    Poly b = blob({200, 200}, 130, 64);
    p.add(MORPH_BOUNDARY, b, true);
    p.add(MORPH_STROKE, {{200, 200}, {230, 170}, b[56]}, true);        // ends on the boundary
    p.add(MORPH_STROKE, {b[20], {170, 260}, {150, 250}, b[28]}, true);  // chord
    p.add(MORPH_STROKE, {{140, 170}, {180, 150}, {215, 130}}, true);
    p.add(MORPH_STROKE, {{180, 150}, {170, 110}}, true);  // starts on the previous stroke's vertex
    p.add(MORPH_POINT, {{230, 170}}, true);               // on the first stroke's vertex
    p.add(MORPH_POINT, {{260, 240}});
    return p;
}

Pair shape_free_stroke() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({200, 200}, 130, 64));
    Poly s;
    for (int i = 0; i <= 12; ++i) s.push_back({120.0 + 13 * i, 200 + 25 * std::sin(i * 0.7)});
    p.add(MORPH_STROKE, s);
    return p;
}

// Points 0.75 px and 1 px inside the outline.
Pair shape_near_boundary() {
    Pair p;
    Poly sq;
    for (int i = 0; i < 20; ++i) sq.push_back({100.0 + 10 * i, 100});
    for (int i = 0; i < 20; ++i) sq.push_back({300, 100.0 + 10 * i});
    for (int i = 0; i < 20; ++i) sq.push_back({300.0 - 10 * i, 300});
    for (int i = 0; i < 20; ++i) sq.push_back({100, 300.0 - 10 * i});
    p.add(MORPH_BOUNDARY, sq);
    p.add(MORPH_POINT, {{205, 100.75}});
    p.add(MORPH_POINT, {{299.25, 203}});
    p.add(MORPH_POINT, {{101, 101}});
    p.add(MORPH_STROKE, {{150, 298.5}, {250, 298.5}});
    return p;
}

Pair shape_circles() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({200, 200}, 140, 72));
    p.circle({160, 180}, 30, 0);
    p.circle({250, 230}, 22, 45);
    p.add(MORPH_POINT, {{200, 280}});
    return p;
}

Pair shape_loops() {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({200, 200}, 140, 72));
    Poly star;
    for (int i = 0; i < 14; ++i) {
        double a = 2 * kPi * i / 14, r = i % 2 ? 25 : 50;
        star.push_back({180 + r * std::cos(a), 190 + r * std::sin(a)});
    }
    p.add(MORPH_LOOP, star);
    p.add(MORPH_STROKE, {{150, 280}, {260, 270}});
    return p;
}

Pair shape_bunny() {
    Pair p;
    p.add(MORPH_BOUNDARY, bunny({200, 260}, 60));
    p.add(MORPH_STROKE, {{170, 270}, {200, 290}, {230, 270}});
    double xl = 200 + 60 * std::cos(250 * kPi / 180), xl2 = 200 + 60 * std::cos(265 * kPi / 180);
    double xr = 200 + 60 * std::cos(275 * kPi / 180), xr2 = 200 + 60 * std::cos(290 * kPi / 180);
    p.add(MORPH_POINT, {{0.5 * (xl + xl2), 140}});
    p.add(MORPH_POINT, {{0.5 * (xr + xr2), 120}});
    return p;
}

Pair shape_attributes() {
    Pair p;
    Con &b = p.add(MORPH_BOUNDARY, circle_poly({200, 200}, 120, 40, 0.1));
    b.opt.exact = 1;
    Con &s = p.add(MORPH_STROKE, {{150, 150}, {250, 170}});
    s.opt.samples = 9;
    Con &c = p.circle({170, 240}, 25, 10);
    c.opt.samples = 12;
    Con &l = p.add(MORPH_LOOP, {{230, 220}, {270, 215}, {285, 240}, {275, 270}, {245, 275}, {225, 250}, {250, 245}, {240, 232}});
    l.opt.exact = 1;
    p.add(MORPH_POINT, {{200, 120}});
    return p;
}

struct NamedShape {
    const char *name;
    Pair (*make)();
};

const NamedShape kShapes[] = {
    {"blob", shape_blob},           {"two boundaries", shape_two_boundaries},
    {"hole", shape_hole},           {"island in a hole", shape_island},
    {"junctions", shape_junctions}, {"stroke crossing nothing", shape_free_stroke},
    {"near boundary", shape_near_boundary}, {"circles", shape_circles},
    {"loops", shape_loops},         {"bunny ears", shape_bunny},
    {"attributes", shape_attributes},
};

}  // namespace

// ==========================================================================================

// The oracle's view of a pair: circles as fine polygons.
pair_oracle::Verdict judge_pair(const Pair &p) {
    std::vector<pair_oracle::Feature> f;
    double sc[2] = {0, 0};
    for (const Con &c : p.c) {
        pair_oracle::Feature x;
        x.kind = c.kind;
        if (c.kind == MORPH_CIRCLE) {
            double e0, e1;
            x.src = pair_oracle::circle_polygon({c.csrc[0], c.csrc[1]}, c.csrc[2], c.csrc[3], 720, &e0);
            x.dst = pair_oracle::circle_polygon({c.cdst[0], c.cdst[1]}, c.cdst[2], c.cdst[3], 720, &e1);
            x.circle = true;
            x.circle_error = std::max(e0, e1);
        } else {
            x.src = c.src;
            x.dst = c.dst;
        }
        for (int side = 0; side < 2; ++side)
            for (V v : side ? x.dst : x.src) sc[side] = std::max(sc[side], std::max(std::fabs(v.x), std::fabs(v.y)));
        f.push_back(x);
    }
    return pair_oracle::judge(f, sc[0], sc[1]);
}

// What the runs of check_shapes_under found.
struct Tally {
    int built = 0;       // maps built (each passed every check)
    int valid = 0;       // pairs the oracle calls valid: every one must build
    int invalid = 0;     // pairs the oracle calls invalid: every one refused with a status it names
    int unsure = 0;      // too close to call: a success passing every check, or a status the oracle names
    int affine[2] = {0, 0};  // patches that took the affine map, per mode
    int untangled = 0;   // maps L3 untangled
};

// Builds each test shape against its target f(shape, rep) in both modes. The exact oracle of
// pair_oracle.h judges each pair first: a valid pair must build, and then every guarantee is
// checked (where L3 untangled, the coarse mesh is only where it started); an invalid one must be
// refused with a status the oracle found a reason for, leaving no map.
Tally check_shapes_under(int reps, const std::function<Xf(const NamedShape &, int)> &target) {
    Tally n;
    for (int rep = 0; rep < reps; ++rep)
        for (const NamedShape &ns : kShapes) {
            const Xf f = target(ns, rep);
            if (!f) continue;
            for (int mode = 0; mode < 2; ++mode) {
                std::string shape_name = ns.name;
                CAPTURE(shape_name);
                CAPTURE(mode);
                CAPTURE(rep);
                Pair p = apply(ns.make(), f);
                pair_oracle::Verdict v = judge_pair(p);
                std::string oracle = v.outcome == pair_oracle::VALID ? "valid" : (v.outcome == pair_oracle::INVALID ? "invalid: " : "unsure: ") + v.why;
                CAPTURE(oracle);
                morph_map_options o{};
                o.mode = (morph_map_mode)mode;
                MapH m;
                morph_diagnostic d;
                morph_status st = build(p, &o, m, &d);
                INFO("status " << morph_status_string(st) << ", diag: " << d.message);
                if (v.outcome == pair_oracle::VALID) {
                    ++n.valid;
                    REQUIRE(st == MORPH_OK);
                } else if (v.outcome == pair_oracle::INVALID) {
                    ++n.invalid;
                    CHECK_MESSAGE(st < 0, "an invalid pair was built");
                    if (st < 0) CHECK_MESSAGE(v.allows(st), "refused with a status the oracle has no reason for");
                    continue;
                } else {
                    ++n.unsure;
                    if (st != MORPH_OK) {
                        CHECK_MESSAGE(v.allows(st), "refused with a status the oracle has no reason for");
                        continue;
                    }
                }
                n.built++;
                morph_map_info info;
                REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
                n.affine[mode] += info.num_affine_patches;
                n.untangled += info.repaired_by_layer[3] > 0;
                check_all(m.m, p, nullptr, 8, 1, info.repaired_by_layer[3] == 0);
            }
        }
    MESSAGE("oracle: " << n.valid << " valid, " << n.invalid << " invalid, " << n.unsure << " too close to call; " << n.built << " built");
    return n;
}

TEST_CASE("map guarantees on the test shapes, gentle target, both modes") {
    Tally n = check_shapes_under(1, [](const NamedShape &, int) -> Xf { return gentle; });
    CHECK(n.valid == 2 * (int)(sizeof kShapes / sizeof kShapes[0]));  // the oracle agrees the pairs are valid
    CHECK(n.untangled == 0); /* so every check of check_all ran, the coarse mesh's included */
}

// A strong shear changes every angle: the disk maps bend sharply at the patch corners, and with
// each side's own patch meshes kept the two directions' piecewise-linear maps disagreed there
// by up to a pixel (round trips of 1.05 px on a blob with a hole and a point). Arc-length
// sampling moves the target samples off the affine images, so some coarse triangles fold and
// are repaired; a flip to a sliver of three samples of a straight stroke (area 4e-14 in the
// source, 11 px^2 in the target) once passed as valid in the source.
TEST_CASE("map guarantees on the test shapes, sheared target, both modes") {
    Tally n = check_shapes_under(1, [](const NamedShape &, int) -> Xf {
        return [](V q) { return V{q.x + 0.5 * q.y - 60, 0.95 * q.y + 0.1 * q.x}; };
    });
    CHECK(n.valid == 2 * (int)(sizeof kShapes / sizeof kShapes[0]));
}

// Random affine targets (determinant 0.2 and up, shears to 0.8). Arc-length sampling moves the
// target samples along the outline away from the affine images, so points near the outline end
// up across coarse edges (up to 40 folded coarse triangles here) and every repair layer works.
// Found here: a polygon patch whose source triangle has three rim vertices that the target has
// on one straight line was mapped onto that line (32 px^2 of source onto 5e-15 px^2: positive,
// so it passed the exact orientation test); and disk-mode builds of valid pairs failed with
// folded dense triangles where a patch's composite folded its mesh (the affine map now takes
// over there). A circle's target is a circle through the image of its first point, not an
// affine image, so it may cross the outline: the oracle says when.
TEST_CASE("map guarantees on the test shapes under random affine targets, both modes") {
    std::mt19937 g(42);
    std::uniform_real_distribution<double> U(-1, 1);
    Tally n = check_shapes_under(5, [&](const NamedShape &, int) -> Xf {
        double a = 1 + 0.6 * U(g), b = 0.8 * U(g), c = 0.8 * U(g), d = 1 + 0.6 * U(g);
        if (a * d - b * c < 0.2) return nullptr;
        return [=](V q) { return V{a * q.x + b * q.y, c * q.x + d * q.y}; };
    });
    MESSAGE("patches that took the affine map: direct " << n.affine[0] << ", disk " << n.affine[1]);
    CHECK(n.valid >= 80);  // the generator's pairs are mostly valid: the test exercises builds
    CHECK(n.affine[0] == 0); /* the direct mode's triangular patches are affine anyway: not counted */
    CHECK(n.affine[1] > 0);  /* the fallback was needed here */
}

// Random smooth warps (sine displacements up to 20 px, a rotation up to 29 degrees, a scale of
// 0.7-1.3): every pair the oracle calls valid must build with every guarantee, in both modes,
// and every pair it calls invalid (features crossing or leaving their region under the warp)
// must be refused with a status it found a reason for.
TEST_CASE("map guarantees on the test shapes under random smooth warps, both modes") {
    std::mt19937 g(7);
    std::uniform_real_distribution<double> U(-1, 1);
    Tally n = check_shapes_under(8, [&](const NamedShape &, int) -> Xf {
        double k1 = 20 * U(g), k2 = 20 * U(g), w1 = 30 + 20 * U(g), w2 = 30 + 20 * U(g), rot = 0.5 * U(g), sc = 1 + 0.3 * U(g);
        return [=](V q) {
            double x = q.x + k1 * std::sin(q.y / w1), y = q.y + k2 * std::cos(q.x / w2);
            return V{200 + sc * (std::cos(rot) * (x - 200) - std::sin(rot) * (y - 200)),
                     200 + sc * (std::sin(rot) * (x - 200) + std::cos(rot) * (y - 200))};
        };
    });
    CHECK(n.valid >= 100);  // the test exercises builds ...
    CHECK(n.invalid > 0);   // ... and refusals
}

// The independent checker can fail: a map checked against features it was not built from (a
// stroke moved half a pixel on the target side, or the two sides swapped) is refused.
TEST_CASE("check_map: the independent checker refuses a map checked against other features") {
    Pair p = apply(shape_blob(), gentle);
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Shapes right;
    fill(p, right);
    check_map::Report ok = check_map::check(m.m, right.s, right.d);
    CHECK_MESSAGE(ok.ok(), ok.failures);
    CHECK(ok.num_samples > 0);
    CHECK(ok.shared_patches > 0);
    Pair moved = p;
    for (V &v : moved.c[1].dst) v.y += 0.5;
    Shapes off;
    fill(moved, off);
    check_map::Report a = check_map::check(m.m, off.s, off.d);
    CHECK_FALSE(a.ok());
    CHECK(a.failures.find("one side only") != std::string::npos);
    check_map::Report b = check_map::check(m.m, right.d, right.s);
    CHECK_FALSE(b.ok());
    CHECK(b.failures.find("no drawn feature") != std::string::npos);
}

// The same random smooth warps, each shape built unsmoothed and smoothed (smooth) (the
// default): the smoothed map's crease p95 is below the unsmoothed one's on every pair that
// builds and was smoothed, and the smoothed map keeps every guarantee (check_all).
TEST_CASE("smoothing lowers the crease on the test shapes under random smooth warps") {
    std::mt19937 g(8);
    std::uniform_real_distribution<double> U(-1, 1);
    int compared = 0;
    for (int rep = 0; rep < 3; ++rep)
        for (const NamedShape &ns : kShapes) {
            double k1 = 20 * U(g), k2 = 20 * U(g), w1 = 30 + 20 * U(g), w2 = 30 + 20 * U(g), rot = 0.5 * U(g), sc = 1 + 0.3 * U(g);
            const Xf f = [=](V q) {
                double x = q.x + k1 * std::sin(q.y / w1), y = q.y + k2 * std::cos(q.x / w2);
                return V{200 + sc * (std::cos(rot) * (x - 200) - std::sin(rot) * (y - 200)),
                         200 + sc * (std::sin(rot) * (x - 200) + std::cos(rot) * (y - 200))};
            };
            std::string shape_name = ns.name;
            CAPTURE(shape_name);
            CAPTURE(rep);
            Pair p = apply(ns.make(), f);
            morph_map_options on{}, off{};
            on.smooth = 1;
            MapH a, b;
            morph_diagnostic d;
            morph_status st = build(p, &off, a, &d);
            /* the warp may make the pair invalid (a point 0.75 px inside the outline pushed out of
             * it: a fold no repair can undo); such pairs are not compared */
            if (st == MORPH_ERR_INTERSECTING_CONSTRAINTS || st == MORPH_ERR_SELF_INTERSECTION || st == MORPH_ERR_TOPOLOGY ||
                st == MORPH_ERR_FOLDOVER)
                continue;
            REQUIRE_MESSAGE(st == MORPH_OK, d.message);
            REQUIRE_MESSAGE(build(p, &on, b, &d) == MORPH_OK, d.message);
            morph_map_info ia, ib;
            REQUIRE(morph_map_get_info(a.m, &ia) == MORPH_OK);
            REQUIRE(morph_map_get_info(b.m, &ib) == MORPH_OK);
            CHECK(ia.smooth_iterations == 0);
            if (ib.smooth_iterations == 0) continue; /* nothing to smooth: an affine map */
            compared++;
            CHECK_MESSAGE(ib.crease_p95 < ia.crease_p95, "crease p95 " << ia.crease_p95 << " -> " << ib.crease_p95);
            check_all(b.m, p, nullptr, 8, 1, ib.repaired_by_layer[3] == 0);
        }
    CHECK(compared >= 20);
}

TEST_CASE("map guarantees at a fine spacing and a coarse one") {
    const double spacings[] = {3, 14};
    for (double sp : spacings) {
        for (const char *which : {"hole", "bunny ears", "junctions"}) {
            CAPTURE(sp);
            std::string shape_name = which;
            CAPTURE(shape_name);
            Pair p;
            for (const NamedShape &ns : kShapes)
                if (std::strcmp(ns.name, which) == 0) p = ns.make();
            p = apply(p, gentle);
            morph_map_options o{};
            o.spacing = sp;
            MapH m;
            morph_diagnostic d;
            morph_status st = build(p, &o, m, &d);
            CHECK_MESSAGE(st == MORPH_OK, d.message);
            if (st != MORPH_OK) continue;
            check_all(m.m, p, nullptr, sp);
        }
    }
}

TEST_CASE("similarity targets are reproduced") {
    const Sim sim = Sim::make({200, 200}, 33, 1.3, {17.5, -9.25});
    for (const NamedShape &ns : kShapes) {
        Pair p = apply(ns.make(), sim);
        for (int mode = 0; mode < 2; ++mode) {
            std::string shape_name = ns.name;
            CAPTURE(shape_name);
            CAPTURE(mode);
            morph_map_options o{};
            o.mode = (morph_map_mode)mode;
            MapH m;
            morph_diagnostic d;
            REQUIRE_MESSAGE(build(p, &o, m, &d) == MORPH_OK, d.message);
            Checked k;
            check_all(m.m, p, &k);
            // vertices strictly inside a polygon patch go through the disk even in direct mode
            std::vector<int> ntri(k.C.info.num_patches, 0);
            for (int t = 0; t < k.C.nt; ++t) ntri[k.C.patch[t]]++;
            for (int side = 0; side < 2; ++side) {
                const Dense &D = k.D[side];
                std::vector<char> in_poly(D.nv, 0);
                for (int t = 0; t < D.nt; ++t)
                    if (ntri[D.patch[t]] > 1)
                        for (int j = 0; j < 3; ++j) in_poly[D.tri[3 * t + j]] = 1;
                double mx = 0, sum = 0, mx_tri = 0, mx_poly = 0, sum_poly = 0;
                int npoly = 0, worst = 0;
                for (int v = 0; v < D.nv; ++v) {
                    V expect = side == 0 ? sim(D.xy[v]) : sim.inv(D.xy[v]);
                    double e = dist(D.mapped[v], expect);
                    if (e > mx) worst = v;
                    mx = std::max(mx, e);
                    sum += e;
                    if (in_poly[v]) {
                        mx_poly = std::max(mx_poly, e);
                        sum_poly += e;
                        ++npoly;
                    } else
                        mx_tri = std::max(mx_tri, e);
                }
                double mean = sum / D.nv;
                const std::vector<V> &smp = side ? k.C.d : k.C.s;
                double to_sample = 1e300;
                for (V q : smp) to_sample = std::min(to_sample, dist(q, D.xy[worst]));
                MESSAGE(std::string(ns.name) << " mode " << mode << " side " << side << ": max " << mx << " mean " << mean
                                << " (triangular patches max " << mx_tri << ", polygon patches max " << mx_poly
                                << "); worst at " << fmt(D.xy[worst]) << ", " << to_sample << " px from the nearest sample");
                CHECK(mx <= 0.5);
                CHECK(mean <= 0.1);
                if (mode == MORPH_MAP_DIRECT) {
                    CHECK_MESSAGE(mx_tri <= 0.01, "direct mode, triangular patches: max " << mx_tri);
                    if (npoly) CHECK(sum_poly / npoly <= 0.1);
                }
            }
            MESSAGE("conformal distortion mean " << k.C.info.conformal_mean << " max " << k.C.info.conformal_max);
            if (mode == MORPH_MAP_DIRECT) CHECK(k.C.info.conformal_mean < 1.05);
        }
    }
}

TEST_CASE("mean-value weights: every solved patch takes them, the guarantees hold, similarities are reproduced") {
    const Sim sim = Sim::make({200, 200}, 33, 1.3, {17.5, -9.25});
    for (const NamedShape &ns : kShapes) {
        for (int mode = 0; mode < 2; ++mode) {
            for (int which = 0; which < 2; ++which) {
                std::string shape_name = ns.name;
                CAPTURE(shape_name);
                CAPTURE(mode);
                CAPTURE(which);
                Pair p = which ? apply(ns.make(), sim) : apply(ns.make(), gentle);
                morph_map_options o{};
                o.mode = (morph_map_mode)mode;
                o.weights = MORPH_WEIGHTS_MEAN_VALUE;
                MapH m;
                morph_diagnostic d;
                REQUIRE_MESSAGE(build(p, &o, m, &d) == MORPH_OK, d.message);
                Checked k;
                check_all(m.m, p, &k);
                const morph_map_info &I = k.C.info;
                // the direct mode solves the polygon patches only; the disk mode every patch with a
                // vertex inside it
                if (mode == MORPH_MAP_DIRECT) CHECK(I.num_mean_value_patches == I.num_polygon_patches);
                else CHECK((I.num_mean_value_patches > I.num_polygon_patches && I.num_mean_value_patches <= I.num_patches));
                CHECK(I.cg_max_residual <= 1e-8);
                if (!which) continue;
                for (int side = 0; side < 2; ++side) {
                    const Dense &D = k.D[side];
                    double mx = 0, sum = 0;
                    for (int v = 0; v < D.nv; ++v) {
                        double e = dist(D.mapped[v], side == 0 ? sim(D.xy[v]) : sim.inv(D.xy[v]));
                        mx = std::max(mx, e);
                        sum += e;
                    }
                    MESSAGE(shape_name << " mean-value, mode " << mode << " side " << side << ": max " << mx << " mean "
                                       << sum / D.nv);
                    // linear precision makes the direct mode exact; the disk composite is not
                    // conformal with these weights, so it strays further than with cotangents
                    CHECK(mx <= (mode == MORPH_MAP_DIRECT ? 0.01 : 1.0));
                    CHECK(sum / D.nv <= 0.1);
                }
            }
        }
    }
}

TEST_CASE("automatic weights: Delaunay patch meshes keep cotangent weights") {
    // The source patch meshes come from one constrained Delaunay mesh, the target triangular
    // patches from their own CDTs; only a polygon patch's target mesh, the harmonic image of its
    // source mesh, may be non-Delaunay and take mean-value weights (in the disk mode).
    for (const NamedShape &ns : kShapes)
        for (int mode = 0; mode < 2; ++mode) {
            std::string shape_name = ns.name;
            CAPTURE(shape_name);
            CAPTURE(mode);
            Pair p = apply(ns.make(), gentle);
            morph_map_options o{};
            o.mode = (morph_map_mode)mode;
            MapH m;
            morph_diagnostic d;
            REQUIRE_MESSAGE(build(p, &o, m, &d) == MORPH_OK, d.message);
            morph_map_info I{};
            REQUIRE(morph_map_get_info(m.m, &I) == MORPH_OK);
            if (mode == MORPH_MAP_DIRECT) CHECK(I.num_mean_value_patches == 0);
            else CHECK(I.num_mean_value_patches <= I.num_polygon_patches);
        }
}

TEST_CASE("direct mode reproduces an affine target") {
    // every constraint keeps its given points (exact) or is one straight segment, so sampling
    // commutes with the affine map
    Pair p;
    Con &b = p.add(MORPH_BOUNDARY, blob({200, 200}, 130, 48));
    b.opt.exact = 1;
    Con &h = p.add(MORPH_HOLE, circle_poly({230, 200}, 30, 12));
    h.opt.exact = 1;
    Con &s = p.add(MORPH_STROKE, {{120, 160}, {170, 130}});
    s.opt.samples = 7;
    Con &s2 = p.add(MORPH_STROKE, {{140, 260}, {180, 250}, {230, 270}});
    s2.opt.exact = 1;
    p.add(MORPH_POINT, {{150, 220}});
    auto aff = [](V q) { return V{1.2 * q.x + 0.35 * q.y - 40, -0.15 * q.x + 0.85 * q.y + 25}; };
    auto inv = [](V q) {
        double a = 1.2, b = 0.35, c = -0.15, d = 0.85, det = a * d - b * c;
        double x = q.x + 40, y = q.y - 25;
        return V{(d * x - b * y) / det, (-c * x + a * y) / det};
    };
    p = apply(p, aff);
    morph_map_options o{};
    o.mode = MORPH_MAP_DIRECT;
    MapH m;
    morph_diagnostic d;
    REQUIRE_MESSAGE(build(p, &o, m, &d) == MORPH_OK, d.message);
    Checked k;
    check_all(m.m, p, &k);
    for (int side = 0; side < 2; ++side) {
        double mx = 0;
        for (int v = 0; v < k.D[side].nv; ++v) {
            V e = side == 0 ? aff(k.D[side].xy[v]) : inv(k.D[side].xy[v]);
            mx = std::max(mx, dist(e, k.D[side].mapped[v]));
        }
        MESSAGE("affine, side " << side << ": max error " << mx);
        CHECK(mx <= 0.01);
    }
    // also between vertices, through map_point
    double mx = 0;
    for (double y = 100; y < 300; y += 7.3)
        for (double x = 100; x < 300; x += 6.1) {
            double ox, oy;
            if (morph_map_point(m.m, MORPH_SRC, x, y, &ox, &oy) != MORPH_OK) continue;
            mx = std::max(mx, dist({ox, oy}, aff({x, y})));
        }
    CHECK(mx <= 0.01);
}

// When every patch maps straight onto its target (an affine target has no other kind), the target
// mesh is the source mesh carried by the map: the same triangles, each vertex at its source
// vertex's image, and the map stores it once. The disk mode meshes each target patch on its own
// for its disk map, but where the composite carries the source patch mesh to a valid mesh (here
// everywhere) that image is the target side too: both directions are then one piecewise-linear
// map, and a round trip returns every vertex where it started. With the target patches' own
// meshes kept, this sheared target's round trips strayed by 0.79-0.90 px (issue #3's bound:
// 0.5 px), and the disk mode's map took 1.67 times the direct mode's bytes.
TEST_CASE("direct and disk mode: a target mesh that is the source mesh carried by the map is stored once") {
    Pair p;
    Con &b = p.add(MORPH_BOUNDARY, blob({200, 200}, 130, 48));
    b.opt.exact = 1;
    Con &h = p.add(MORPH_HOLE, circle_poly({230, 200}, 30, 12));
    h.opt.exact = 1;
    p.add(MORPH_POINT, {{150, 220}});
    p = apply(p, [](V q) { return V{1.1 * q.x + 0.3 * q.y - 30, -0.2 * q.x + 0.9 * q.y + 35}; });
    size_t bytes[2] = {0, 0};
    for (int mode = 0; mode < 2; ++mode) {
        CAPTURE(mode);
        morph_map_options o{};
        o.mode = mode == 0 ? MORPH_MAP_DIRECT : MORPH_MAP_DISK;
        o.max_area = 20;
        MapH m;
        morph_diagnostic d;
        REQUIRE_MESSAGE(build(p, &o, m, &d) == MORPH_OK, d.message);
        morph_map_info info;
        REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
        bytes[mode] = info.bytes;
        Checked k;
        check_all(m.m, p, &k);
        const Dense &S = k.D[0], &T = k.D[1];
        REQUIRE(T.nv == S.nv);
        REQUIRE(T.nt == S.nt);
        CHECK(T.tri == S.tri);
        CHECK(T.patch == S.patch);
        int off = 0;
        for (int v = 0; v < S.nv; ++v)
            if (!(T.xy[v].x == S.mapped[v].x && T.xy[v].y == S.mapped[v].y && T.mapped[v].x == S.xy[v].x &&
                  T.mapped[v].y == S.xy[v].y))
                ++off;
        CHECK_MESSAGE(off == 0, off << " target vertices are not their source vertex's image");
        for (int side = 0; side < 2; ++side) {
            double worst = 0;
            for (int v = 0; v < k.D[side].nv; ++v) {
                V q = k.D[side].xy[v];
                double x, y, bx, by;
                REQUIRE(morph_map_point(m.m, (morph_side)side, q.x, q.y, &x, &y) == MORPH_OK);
                REQUIRE(morph_map_point(m.m, (morph_side)(1 - side), x, y, &bx, &by) == MORPH_OK);
                worst = std::max(worst, dist({bx, by}, q));
            }
            CAPTURE(side);
            CHECK(worst < 1e-9);
        }
    }
    MESSAGE("map bytes, direct " << bytes[0] << ", disk " << bytes[1]);
    CHECK(bytes[1] * 10 < bytes[0] * 11);
}

TEST_CASE("sample counts follow exact and samples=N") {
    Pair p = apply(shape_attributes(), Sim::make({200, 200}, -20, 0.9, {3, 4}));
    MapH m;
    morph_diagnostic d;
    REQUIRE_MESSAGE(build(p, nullptr, m, &d) == MORPH_OK, d.message);
    morph_map_info info;
    REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
    // 40 exact boundary points, 9 stroke samples, 12 circle samples, 8 exact loop points, 1 point
    CHECK(info.num_samples == 40 + 9 + 12 + 8 + 1);
    CHECK(info.num_constraints == 5);
    CHECK(info.num_polygon_patches >= 2);  // the circle's and the loop's interiors
}

TEST_CASE("a stroke may end inside another stroke's segment; the junction is a shared sample") {
    Pair p;
    Poly sq = {{100, 100}, {300, 100}, {300, 300}, {100, 300}};
    p.add(MORPH_BOUNDARY, sq);
    p.add(MORPH_STROKE, {{130, 200}, {270, 200}}, true);
    p.add(MORPH_STROKE, {{200, 130}, {200, 200}}, true);  // ends on the middle of the first
    p.add(MORPH_STROKE, {{170, 300}, {185, 250}}, true);  // ends on the middle of a boundary edge
    // scaling by 1.25 and shifting by whole numbers keeps every junction exact
    p = apply(p, [](V q) { return V{1.25 * q.x + 10, 1.25 * q.y - 6}; });
    p.c[0].junction = true;
    MapH m;
    morph_diagnostic d;
    REQUIRE_MESSAGE(build(p, nullptr, m, &d) == MORPH_OK, d.message);
    check_all(m.m, p);
    Coarse C = get_coarse(m.m);
    auto find = [&](V s) {
        for (int i = 0; i < C.ns; ++i)
            if (dist(C.s[i], s) < 1e-9) return i;
        return -1;
    };
    int j1 = find({200, 200}), j2 = find({170, 300});
    REQUIRE(j1 >= 0);
    REQUIRE(j2 >= 0);
    CHECK(dist(C.d[j1], {260, 244}) < 1e-9);
    CHECK(dist(C.d[j2], {222.5, 369}) < 1e-9);
}

TEST_CASE("map_point outside the shape, and argument checks") {
    Pair p = apply(shape_hole(), gentle);
    MapH m;
    morph_diagnostic d;
    REQUIRE_MESSAGE(build(p, nullptr, m, &d) == MORPH_OK, d.message);
    double x = 7, y = 7;
    CHECK(morph_map_point(m.m, MORPH_SRC, 200, 200, &x, &y) == MORPH_ERR_OUTSIDE_SHAPE);  // in the hole
    CHECK(morph_map_point(m.m, MORPH_SRC, -50, 200, &x, &y) == MORPH_ERR_OUTSIDE_SHAPE);
    CHECK(morph_map_point(m.m, MORPH_SRC, 1e9, -1e9, &x, &y) == MORPH_ERR_OUTSIDE_SHAPE);
    V hc = gentle({200, 200});
    CHECK(morph_map_point(m.m, MORPH_DST, hc.x, hc.y, &x, &y) == MORPH_ERR_OUTSIDE_SHAPE);
    CHECK(morph_map_point(m.m, MORPH_SRC, std::nan(""), 200, &x, &y) != MORPH_OK);
    CHECK(morph_map_point(m.m, MORPH_SRC, INFINITY, 200, &x, &y) != MORPH_OK);
    CHECK(morph_map_point(nullptr, MORPH_SRC, 200, 290, &x, &y) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_point(m.m, (morph_side)2, 200, 290, &x, &y) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_point(m.m, MORPH_SRC, 200, 290, nullptr, &y) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_point(m.m, MORPH_SRC, 200, 290, &x, &y) == MORPH_OK);
    morph_map_info info;
    CHECK(morph_map_get_info(nullptr, &info) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_get_info(m.m, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_copy_coarse(nullptr, nullptr, nullptr, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_copy_coarse(m.m, nullptr, nullptr, nullptr, nullptr) == MORPH_OK);
    CHECK(morph_map_copy_dense(m.m, (morph_side)5, nullptr, nullptr, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_copy_dense(m.m, MORPH_DST, nullptr, nullptr, nullptr, nullptr) == MORPH_OK);
    CHECK(morph_map_inverted_at(nullptr, 0.5) == -1);
    morph_map_destroy(nullptr);
    morph_map *out = nullptr;
    CHECK(morph_map_build(nullptr, nullptr, nullptr, &out, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(out == nullptr);
    Shapes sh;
    fill(p, sh);
    CHECK(morph_map_build(sh.s, sh.d, nullptr, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_map_build(sh.s, nullptr, nullptr, &out, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(out == nullptr);
}

TEST_CASE("builds are deterministic") {
    Pair p = apply(shape_circles(), gentle);
    MapH a, b;
    REQUIRE(build(p, nullptr, a) == MORPH_OK);
    REQUIRE(build(p, nullptr, b) == MORPH_OK);
    for (int side = 0; side < 2; ++side) {
        Dense da = get_dense(a.m, (morph_side)side), db = get_dense(b.m, (morph_side)side);
        REQUIRE(da.nv == db.nv);
        REQUIRE(da.nt == db.nt);
        CHECK(std::memcmp(da.xy.data(), db.xy.data(), da.xy.size() * sizeof(V)) == 0);
        CHECK(std::memcmp(da.mapped.data(), db.mapped.data(), da.mapped.size() * sizeof(V)) == 0);
        CHECK(da.tri == db.tri);
        CHECK(da.patch == db.patch);
    }
}

TEST_CASE("a polygon patch with many vertices: a big loop interior solves to the tolerance") {
    Pair p;
    p.add(MORPH_BOUNDARY, circle_poly({300, 300}, 260, 200));
    p.circle({300, 300}, 220, 0);
    p = apply(p, [](V q) { return V{q.x + 0.1 * (q.y - 300), q.y + 5 * std::sin(q.x / 60)}; });
    morph_map_options o{};
    o.spacing = 4;
    o.max_area = 4;
    MapH m;
    morph_diagnostic d;
    REQUIRE_MESSAGE(build(p, &o, m, &d) == MORPH_OK, d.message);
    morph_map_info info;
    REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
    MESSAGE("big loop: " << info.num_dense_vertices[0] << " dense vertices, " << info.cg_iterations
                         << " CG iterations, residual " << info.cg_max_residual << ", " << info.ms_total << " ms");
    CHECK(info.num_dense_vertices[0] > 20000);
    CHECK(info.cg_max_residual <= 1e-10);
    // a patch this big is solved by multigrid-preconditioned CG from the coarse mesh's map: a
    // few iterations (IC(0) from a flat start needs about 190 here, Jacobi 552); more would
    // mean the cycle fell back
    CHECK(info.cg_iterations < 60);
    check_all(m.m, p, nullptr, 4, 37);
}

// ------------------------------------------------------------------------------------------
// Validation

namespace {

// Builds a pair given as explicit source and target constraint lists and returns the status
// and the diagnostic.
struct Attempt {
    morph_status add_status = MORPH_OK;  // first failing add, if any
    morph_status status = MORPH_OK;
    morph_diagnostic diag;
};

Attempt attempt(const Pair &p) {
    Attempt a;
    std::memset(&a.diag, 0x55, sizeof a.diag);
    Shapes sh;
    for (const Con &c : p.c) {
        morph_status s1 = add_con(sh.s, c, false), s2 = add_con(sh.d, c, true);
        if (s1 != MORPH_OK && a.add_status == MORPH_OK) a.add_status = s1;
        if (s2 != MORPH_OK && a.add_status == MORPH_OK) a.add_status = s2;
    }
    if (a.add_status != MORPH_OK) return a;
    morph_map *m = nullptr;
    a.status = morph_map_build(sh.s, sh.d, nullptr, &m, &a.diag);
    if (a.status == MORPH_OK || a.status == MORPH_PARTIAL) {
        morph_map_destroy(m);
    } else {
        CHECK_MESSAGE(m == nullptr, "a failed build returned a map");
        CHECK(a.diag.status == a.status);
        CHECK(std::strlen(a.diag.message) > 0);
        CHECK(std::strlen(a.diag.message) < sizeof a.diag.message);
    }
    return a;
}

Pair same(Pair p) {
    for (Con &c : p.c) {
        c.dst = c.src;
        std::memcpy(c.cdst, c.csrc, sizeof c.cdst);
    }
    return p;
}

Poly square(double x0, double y0, double x1, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

void expect_fail(const Attempt &a, morph_status st, int constraint, int side) {
    INFO("message: " << a.diag.message);
    REQUIRE(a.add_status == MORPH_OK);
    CHECK_MESSAGE(a.status == st, "got " << std::string(morph_status_string(a.status)) << ", expected " << std::string(morph_status_string(st)));
    if (constraint >= 0) CHECK(a.diag.constraint == constraint);
    if (side >= 0) CHECK(a.diag.side == side);
}

}  // namespace

TEST_CASE("validation: non-finite coordinates are refused when added") {
    morph_shape *s = nullptr;
    REQUIRE(morph_shape_create(nullptr, &s) == MORPH_OK);
    double nanpts[] = {0, 0, 10, 0, std::nan(""), 10};
    double infpts[] = {0, 0, 10, 0, 5, INFINITY};
    CHECK(morph_shape_add(s, MORPH_BOUNDARY, nanpts, 3, nullptr, nullptr) == MORPH_ERR_NON_FINITE);
    CHECK(morph_shape_add(s, MORPH_STROKE, infpts, 3, nullptr, nullptr) == MORPH_ERR_NON_FINITE);
    double nanpt[] = {-INFINITY, 3};
    CHECK(morph_shape_add(s, MORPH_POINT, nanpt, 1, nullptr, nullptr) == MORPH_ERR_NON_FINITE);
    CHECK(morph_shape_add_circle(s, 10, 10, std::nan(""), 0, nullptr, nullptr) == MORPH_ERR_NON_FINITE);
    CHECK(morph_shape_add_circle(s, INFINITY, 10, 5, 0, nullptr, nullptr) == MORPH_ERR_NON_FINITE);
    CHECK(morph_shape_add_circle(s, 10, 10, 5, std::nan(""), nullptr, nullptr) == MORPH_ERR_NON_FINITE);
    CHECK(morph_shape_count(s) == 0);
    morph_shape_destroy(s);
}

TEST_CASE("validation: too few points") {
    morph_shape *s = nullptr;
    REQUIRE(morph_shape_create(nullptr, &s) == MORPH_OK);
    double pts[] = {0, 0, 10, 0, 0, 0};
    CHECK(morph_shape_add(s, MORPH_BOUNDARY, pts, 2, nullptr, nullptr) == MORPH_ERR_TOO_FEW_POINTS);
    CHECK(morph_shape_add(s, MORPH_HOLE, pts, 2, nullptr, nullptr) == MORPH_ERR_TOO_FEW_POINTS);
    CHECK(morph_shape_add(s, MORPH_LOOP, pts, 2, nullptr, nullptr) == MORPH_ERR_TOO_FEW_POINTS);
    CHECK(morph_shape_add(s, MORPH_STROKE, pts, 1, nullptr, nullptr) == MORPH_ERR_TOO_FEW_POINTS);
    morph_status st0 = morph_shape_add(s, MORPH_POINT, pts, 0, nullptr, nullptr);
    CHECK((st0 == MORPH_ERR_TOO_FEW_POINTS || st0 == MORPH_ERR_INVALID_ARGUMENT));
    // a closed kind repeating its first point: two distinct points are left
    CHECK(morph_shape_add(s, MORPH_BOUNDARY, pts, 3, nullptr, nullptr) == MORPH_ERR_TOO_FEW_POINTS);
    CHECK(morph_shape_add(s, MORPH_CIRCLE, pts, 3, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_shape_add(s, (morph_kind)17, pts, 3, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_shape_add(s, MORPH_STROKE, nullptr, 2, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_shape_add(s, MORPH_STROKE, pts, -1, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_shape_add(nullptr, MORPH_STROKE, pts, 2, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_shape_count(s) == 0);
    // a boundary whose repeated first point is dropped, read back
    double tri[] = {0, 0, 10, 0, 0, 10, 0, 0};
    int idx = -1;
    CHECK(morph_shape_add(s, MORPH_BOUNDARY, tri, 4, nullptr, &idx) == MORPH_OK);
    CHECK(idx == 0);
    morph_kind k;
    int n = -1;
    double back[8];
    CHECK(morph_shape_get(s, 0, &k, &n, back, 4, nullptr, nullptr) == MORPH_OK);
    CHECK(k == MORPH_BOUNDARY);
    CHECK(n == 3);
    morph_shape_destroy(s);
}

TEST_CASE("validation: sample counts below the kind's minimum") {
    // samples=1 on a stroke, samples=2 on a closed curve: refused when added or when built
    Pair p;
    p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
    p.add(MORPH_STROKE, {{20, 20}, {80, 30}}).opt.samples = 1;
    Attempt a = attempt(same(p));
    bool refused = a.add_status == MORPH_ERR_INVALID_ARGUMENT || a.add_status == MORPH_ERR_TOO_FEW_POINTS ||
                   a.status == MORPH_ERR_INVALID_ARGUMENT || a.status == MORPH_ERR_TOO_FEW_POINTS;
    CHECK(refused);
    Pair q;
    q.add(MORPH_BOUNDARY, square(0, 0, 100, 100)).opt.samples = 2;
    a = attempt(same(q));
    refused = a.add_status == MORPH_ERR_INVALID_ARGUMENT || a.add_status == MORPH_ERR_TOO_FEW_POINTS ||
              a.status == MORPH_ERR_INVALID_ARGUMENT || a.status == MORPH_ERR_TOO_FEW_POINTS;
    CHECK(refused);
}

TEST_CASE("validation: zero length and zero area") {
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.add(MORPH_STROKE, {{40, 40}, {40, 40}});
        Pair q = same(p);
        expect_fail(attempt(q), MORPH_ERR_DEGENERATE_INPUT, 1, -1);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        Pair q = same(p);
        q.c[0].dst = {{0, 0}, {50, 0}, {100, 0}};  // collinear: no area
        expect_fail(attempt(q), MORPH_ERR_DEGENERATE_INPUT, 0, MORPH_DST);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.add(MORPH_LOOP, {{20, 20}, {40, 20}, {60, 20}});
        expect_fail(attempt(same(p)), MORPH_ERR_DEGENERATE_INPUT, 1, MORPH_SRC);
    }
    {
        // a zero radius: refused when added or when built
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.circle({50, 50}, 0, 0);
        Attempt a = attempt(same(p));
        bool refused = a.add_status == MORPH_ERR_DEGENERATE_INPUT || a.add_status == MORPH_ERR_INVALID_ARGUMENT ||
                       a.status == MORPH_ERR_DEGENERATE_INPUT;
        CHECK(refused);
    }
}

TEST_CASE("validation: self-intersecting outline and stroke") {
    Pair p;
    p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
    Pair q = same(p);
    q.c[0].dst = {{0, 0}, {100, 0}, {0, 100}, {100, 100}};  // a bow tie: segments 1 and 3 cross at (50, 50)
    Attempt a = attempt(q);
    expect_fail(a, MORPH_ERR_SELF_INTERSECTION, 0, MORPH_DST);
    bool segs = (a.diag.segment == 1 && a.diag.other_segment == 3) || (a.diag.segment == 3 && a.diag.other_segment == 1);
    CHECK_MESSAGE(segs, "segments " << a.diag.segment << ", " << a.diag.other_segment);
    CHECK(std::fabs(a.diag.x - 50) < 1e-6);
    CHECK(std::fabs(a.diag.y - 50) < 1e-6);

    Pair s;
    s.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    s.add(MORPH_POINT, {{150, 150}});
    s.add(MORPH_STROKE, {{20, 20}, {60, 60}, {60, 20}, {20, 60}});  // segments 0 and 2 cross at (40, 40)
    a = attempt(same(s));
    expect_fail(a, MORPH_ERR_SELF_INTERSECTION, 2, MORPH_SRC);
    segs = (a.diag.segment == 0 && a.diag.other_segment == 2) || (a.diag.segment == 2 && a.diag.other_segment == 0);
    CHECK_MESSAGE(segs, "segments " << a.diag.segment << ", " << a.diag.other_segment);
    CHECK(std::fabs(a.diag.x - 40) < 1e-6);
    CHECK(std::fabs(a.diag.y - 40) < 1e-6);

    // a stroke folding back on itself overlaps itself
    Pair f;
    f.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    f.add(MORPH_STROKE, {{20, 20}, {120, 20}, {60, 20}});
    a = attempt(same(f));
    CHECK(a.status == MORPH_ERR_SELF_INTERSECTION);
    CHECK(a.diag.constraint == 1);
}

TEST_CASE("validation: two constraints crossing or overlapping") {
    Pair p;
    p.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    p.add(MORPH_STROKE, {{20, 100}, {180, 100}});
    p.add(MORPH_STROKE, {{100, 180}, {100, 150}, {100, 20}});
    Attempt a = attempt(same(p));
    expect_fail(a, MORPH_ERR_INTERSECTING_CONSTRAINTS, -1, MORPH_SRC);
    bool pair = (a.diag.constraint == 1 && a.diag.other_constraint == 2) ||
                (a.diag.constraint == 2 && a.diag.other_constraint == 1);
    CHECK_MESSAGE(pair, "constraints " << a.diag.constraint << ", " << a.diag.other_constraint);
    int seg1 = a.diag.constraint == 1 ? a.diag.segment : a.diag.other_segment;
    int seg2 = a.diag.constraint == 2 ? a.diag.segment : a.diag.other_segment;
    CHECK(seg1 == 0);
    CHECK(seg2 == 1);
    CHECK(std::fabs(a.diag.x - 100) < 1e-6);
    CHECK(std::fabs(a.diag.y - 100) < 1e-6);

    // only the target's strokes cross
    Pair q;
    q.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    q.add(MORPH_STROKE, {{20, 50}, {180, 50}});
    q.add(MORPH_STROKE, {{20, 150}, {180, 150}});
    q = same(q);
    q.c[2].dst = {{20, 150}, {180, 30}};
    a = attempt(q);
    expect_fail(a, MORPH_ERR_INTERSECTING_CONSTRAINTS, -1, MORPH_DST);
    CHECK(std::fabs(a.diag.y - 50) < 1e-6);

    // a stroke leaving the boundary
    Pair r;
    r.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    r.add(MORPH_STROKE, {{100, 100}, {250, 120}});
    a = attempt(same(r));
    expect_fail(a, MORPH_ERR_INTERSECTING_CONSTRAINTS, -1, MORPH_SRC);
    CHECK(std::fabs(a.diag.x - 200) < 1e-6);

    // collinear overlap
    Pair o;
    o.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    o.add(MORPH_STROKE, {{20, 100}, {120, 100}});
    o.add(MORPH_STROKE, {{80, 100}, {180, 100}});
    expect_fail(attempt(same(o)), MORPH_ERR_INTERSECTING_CONSTRAINTS, -1, MORPH_SRC);

    // a loop crossing a hole
    Pair h;
    h.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
    h.add(MORPH_HOLE, square(80, 80, 120, 120));
    h.add(MORPH_LOOP, square(90, 70, 110, 130));  // crosses the hole with no vertex inside it
    a = attempt(same(h));
    expect_fail(a, MORPH_ERR_INTERSECTING_CONSTRAINTS, -1, MORPH_SRC);
    pair = (a.diag.constraint == 1 && a.diag.other_constraint == 2) ||
           (a.diag.constraint == 2 && a.diag.other_constraint == 1);
    CHECK(pair);

    // two boundaries overlapping
    Pair b;
    b.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
    b.add(MORPH_BOUNDARY, square(50, 50, 150, 150));
    expect_fail(attempt(same(b)), MORPH_ERR_INTERSECTING_CONSTRAINTS, -1, MORPH_SRC);
}

TEST_CASE("validation: features outside the shape") {
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.add(MORPH_POINT, {{50, 50}});
        Pair q = same(p);
        q.c[1].dst = {{150, 50}};
        Attempt a = attempt(q);
        expect_fail(a, MORPH_ERR_OUTSIDE_SHAPE, 1, MORPH_DST);
        CHECK(a.diag.x == 150);
        CHECK(a.diag.y == 50);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.add(MORPH_HOLE, square(40, 40, 60, 60));
        p.add(MORPH_POINT, {{50, 52}});  // inside the hole
        Attempt a = attempt(same(p));
        expect_fail(a, MORPH_ERR_OUTSIDE_SHAPE, 2, MORPH_SRC);
        CHECK(a.diag.x == 50);
        CHECK(a.diag.y == 52);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.add(MORPH_BOUNDARY, square(200, 0, 300, 100));
        p.add(MORPH_STROKE, {{130, 20}, {170, 80}});  // between the two boundaries
        expect_fail(attempt(same(p)), MORPH_ERR_OUTSIDE_SHAPE, 2, MORPH_SRC);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        p.add(MORPH_LOOP, square(120, 20, 150, 50));
        expect_fail(attempt(same(p)), MORPH_ERR_OUTSIDE_SHAPE, 1, MORPH_SRC);
    }
    {
        // a circle inside a hole
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
        p.add(MORPH_HOLE, square(50, 50, 150, 150));
        p.circle({100, 100}, 10, 0);
        expect_fail(attempt(same(p)), MORPH_ERR_OUTSIDE_SHAPE, 2, MORPH_SRC);
    }
    {
        // a point on an island inside a hole is inside the shape
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 200, 200));
        p.add(MORPH_HOLE, square(50, 50, 150, 150));
        p.add(MORPH_BOUNDARY, square(80, 80, 120, 120));
        p.add(MORPH_POINT, {{100, 100}});
        Attempt a = attempt(same(p));
        CHECK_MESSAGE(a.status == MORPH_OK, a.diag.message);
    }
}

TEST_CASE("validation: a hole outside its boundary") {
    Pair p;
    p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
    p.add(MORPH_HOLE, square(20, 20, 40, 40));
    Pair q = same(p);
    q.c[1].dst = {{120, 20}, {140, 20}, {140, 40}, {120, 40}};
    expect_fail(attempt(q), MORPH_ERR_HOLE_OUTSIDE, 1, MORPH_DST);
    // a hole with nothing around it at all
    Pair r;
    r.add(MORPH_HOLE, square(20, 20, 40, 40));
    r.add(MORPH_BOUNDARY, square(100, 0, 200, 100));
    expect_fail(attempt(same(r)), MORPH_ERR_HOLE_OUTSIDE, 0, MORPH_SRC);
}

TEST_CASE("validation: kind, count and attribute mismatches") {
    {
        morph_shape *s = nullptr, *d = nullptr;
        morph_shape_create(nullptr, &s);
        morph_shape_create(nullptr, &d);
        double sq[] = {0, 0, 100, 0, 100, 100, 0, 100};
        double st[] = {20, 20, 60, 40};
        REQUIRE(morph_shape_add(s, MORPH_BOUNDARY, sq, 4, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(d, MORPH_BOUNDARY, sq, 4, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(s, MORPH_STROKE, st, 2, nullptr, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(d, MORPH_POINT, st, 1, nullptr, nullptr) == MORPH_OK);
        morph_map *m = nullptr;
        morph_diagnostic diag;
        std::memset(&diag, 0, sizeof diag);
        CHECK(morph_map_build(s, d, nullptr, &m, &diag) == MORPH_ERR_MISMATCH);
        CHECK(diag.constraint == 1);
        CHECK(m == nullptr);
        // and one constraint more on the source side
        morph_shape_destroy(d);
        morph_shape_create(nullptr, &d);
        REQUIRE(morph_shape_add(d, MORPH_BOUNDARY, sq, 4, nullptr, nullptr) == MORPH_OK);
        CHECK(morph_map_build(s, d, nullptr, &m, &diag) == MORPH_ERR_MISMATCH);
        CHECK(diag.status == MORPH_ERR_MISMATCH);
        CHECK(m == nullptr);
        morph_shape_destroy(s);
        morph_shape_destroy(d);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        Con &c = p.add(MORPH_STROKE, {{20, 20}, {50, 30}, {80, 20}});
        c.opt.exact = 1;
        Pair q = same(p);
        q.c[1].dst = {{20, 20}, {50, 30}, {70, 25}, {80, 20}};
        expect_fail(attempt(q), MORPH_ERR_MISMATCH, 1, -1);
    }
    {
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        Pair q = same(p);
        q.c[0].opt.samples = 12;
        Shapes sh;
        REQUIRE(add_con(sh.s, q.c[0], false) == MORPH_OK);
        Con other = q.c[0];
        other.opt.samples = 16;
        REQUIRE(add_con(sh.d, other, true) == MORPH_OK);
        morph_map *m = nullptr;
        morph_diagnostic diag;
        std::memset(&diag, 0, sizeof diag);
        CHECK(morph_map_build(sh.s, sh.d, nullptr, &m, &diag) == MORPH_ERR_MISMATCH);
        CHECK(diag.constraint == 0);
        CHECK(m == nullptr);
    }
    {
        // exact on one side only
        Pair p;
        p.add(MORPH_BOUNDARY, square(0, 0, 100, 100));
        Shapes sh;
        REQUIRE(add_con(sh.s, same(p).c[0], false) == MORPH_OK);
        Con other = same(p).c[0];
        other.opt.exact = 1;
        REQUIRE(add_con(sh.d, other, true) == MORPH_OK);
        morph_map *m = nullptr;
        morph_diagnostic diag;
        CHECK(morph_map_build(sh.s, sh.d, nullptr, &m, &diag) == MORPH_ERR_MISMATCH);
        CHECK(m == nullptr);
    }
}

TEST_CASE("validation: nothing enclosed") {
    Pair p;
    p.add(MORPH_STROKE, {{20, 20}, {80, 30}});
    Attempt a = attempt(same(p));
    CHECK(a.status < 0);
    CHECK((a.status == MORPH_ERR_NO_INTERIOR || a.status == MORPH_ERR_OUTSIDE_SHAPE));
    Shapes sh;
    morph_map *m = nullptr;
    morph_status st = morph_map_build(sh.s, sh.d, nullptr, &m, nullptr);
    CHECK((st == MORPH_ERR_NO_INTERIOR || st == MORPH_ERR_DEGENERATE_INPUT));
    CHECK(m == nullptr);
}

TEST_SUITE("threads") {
    TEST_CASE("a built map answers map_point from several threads at once") {
        Pair p = apply(shape_island(), gentle);
        MapH m;
        REQUIRE(build(p, nullptr, m) == MORPH_OK);
        std::vector<V> pts;
        for (double y = 40; y < 360; y += 3.7)
            for (double x = 40; x < 360; x += 4.1) pts.push_back({x, y});
        std::vector<V> ref(pts.size());
        std::vector<int> ok(pts.size());
        for (size_t i = 0; i < pts.size(); ++i)
            ok[i] = morph_map_point(m.m, MORPH_SRC, pts[i].x, pts[i].y, &ref[i].x, &ref[i].y) == MORPH_OK;
        std::atomic<int> diff{0};
        std::vector<std::thread> th;
        for (int k = 0; k < 4; ++k)
            th.emplace_back([&, k] {
                for (size_t j = 0; j < pts.size(); ++j) {
                    size_t i = (j * 7 + k * 13) % pts.size();
                    V r{0, 0};
                    int o = morph_map_point(m.m, MORPH_SRC, pts[i].x, pts[i].y, &r.x, &r.y) == MORPH_OK;
                    if (o != ok[i] || (o && (r.x != ref[i].x || r.y != ref[i].y))) diff++;
                }
            });
        for (auto &t : th) t.join();
        CHECK(diff.load() == 0);
        CHECK(std::count(ok.begin(), ok.end(), 1) > 100);
    }
}
