// Shape pairs for the fold-over repair: a seeded generator of valid pairs whose copied
// connectivity tends to fold (large smooth displacements, swirls, bent bunny ears), an exact
// checker of what makes a pair valid, and helpers that build a map from a pair. Shared by the
// repair tests and the repair benchmark; include it in one translation unit of a program.
#pragma once

#include "morph.h"
#include "test_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

namespace fold_pairs {

using namespace test_geometry;

std::string fmt(V p) {
    char b[64];
    std::snprintf(b, sizeof b, "(%.9g, %.9g)", p.x, p.y);
    return b;
}

struct Con {
    morph_kind kind = MORPH_BOUNDARY;
    Poly src, dst;
    morph_constraint_options opt{};
};

struct Pair {
    std::vector<Con> c;
    Con &add(morph_kind k, const Poly &s, const Poly &d) {
        Con x;
        x.kind = k;
        x.src = s;
        x.dst = d;
        c.push_back(x);
        return c.back();
    }
};

Pair apply(Pair p, const std::function<V(V)> &f) {
    for (Con &c : p.c) {
        c.dst.clear();
        for (V v : c.src) c.dst.push_back(f(v));
    }
    return p;
}

morph_status add_con(morph_shape *sh, const Con &c, bool dst) {
    const Poly &p = dst ? c.dst : c.src;
    std::vector<double> xy;
    for (V v : p) xy.push_back(v.x), xy.push_back(v.y);
    return morph_shape_add(sh, c.kind, xy.data(), (int)p.size(), &c.opt, nullptr);
}

// Fills two shapes with the pair's sides; a failed add is returned.
morph_status make_shapes(const Pair &p, Shapes &sh) {
    if (!sh.s || !sh.d) return MORPH_ERR_OUT_OF_MEMORY;
    for (const Con &c : p.c) {
        morph_status st = add_con(sh.s, c, false);
        if (st == MORPH_OK) st = add_con(sh.d, c, true);
        if (st != MORPH_OK) return st;
    }
    return MORPH_OK;
}

// Builds; a failed add is reported as the build's status.
morph_status build(const Pair &p, const morph_map_options *o, MapH &out, morph_diagnostic *d) {
    std::memset(d, 0, sizeof *d);
    Shapes sh;
    if (!sh.s || !sh.d) return MORPH_ERR_OUT_OF_MEMORY;
    for (const Con &c : p.c) {
        morph_status st = add_con(sh.s, c, false);
        if (st == MORPH_OK) st = add_con(sh.d, c, true);
        if (st != MORPH_OK) return st;
    }
    morph_status st = morph_map_build(sh.s, sh.d, o, &out.m, d);
    if (st < 0 && out.m) {
        morph_map_destroy(out.m);
        out.m = nullptr;
        return MORPH_ERR_INTERNAL;  // a failed build must not hand back a map
    }
    return st;
}

// ------------------------------------------------------------------------------------------
// Exact validity of one side: what makes a pair valid input (issue 3) and L0-possible (issue 7)

bool on_box(V a, V b, V p) {
    return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
           p.y <= std::max(a.y, b.y);
}

// Closed segments ab and cd share at least one point.
bool seg_touch(V a, V b, V c, V d) {
    int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (o1 * o2 < 0 && o3 * o4 < 0) return true;
    if (o1 == 0 && on_box(a, b, c)) return true;
    if (o2 == 0 && on_box(a, b, d)) return true;
    if (o3 == 0 && on_box(c, d, a)) return true;
    if (o4 == 0 && on_box(c, d, b)) return true;
    return false;
}

struct Segs {
    std::vector<std::pair<V, V>> s;
    bool closed = false;
};

Segs segs_of(const Con &c, bool dst) {
    const Poly &p = dst ? c.dst : c.src;
    Segs r;
    r.closed = c.kind == MORPH_BOUNDARY || c.kind == MORPH_HOLE || c.kind == MORPH_LOOP;
    size_t n = p.size();
    if (c.kind == MORPH_POINT) return r;
    for (size_t i = 0; i + 1 < n; ++i) r.s.push_back({p[i], p[i + 1]});
    if (r.closed) r.s.push_back({p[n - 1], p[0]});
    return r;
}

double signed_area(const Poly &p) {
    double a = 0;
    for (size_t i = 0; i < p.size(); ++i) a += cross(p[i], p[(i + 1) % p.size()]);
    return 0.5 * a;
}

// Winding number of p about a closed polygon (exact side tests).
int winding(const Poly &poly, V p) {
    int w = 0;
    for (size_t i = 0; i < poly.size(); ++i) {
        V a = poly[i], b = poly[(i + 1) % poly.size()];
        if (a.y <= p.y) {
            if (b.y > p.y && orient(a, b, p) > 0) ++w;
        } else if (b.y <= p.y && orient(a, b, p) < 0)
            --w;
    }
    return w;
}

// Is direction q (from the boundary vertex b) strictly inside the shape at b, between the
// boundary's previous vertex a and next vertex c? The boundary winds with sign `s`.
bool into_wedge(V a, V b, V c, V q, int s) {
    int convex = orient(a, b, c) * s;
    bool l1 = orient(a, b, q) * s > 0, l2 = orient(b, c, q) * s > 0;
    return convex > 0 ? (l1 && l2) : (l1 || l2);
}

// One side of a pair: every constraint simple, no two constraints touching except at exactly
// shared end points (designed junctions), a margin between features, every feature inside the
// first (only) boundary, strokes ending on the boundary entering its inside.
bool valid_side(const Pair &p, bool dst, std::string *why, double margin = 1.0) {
    const size_t n = p.c.size();
    std::vector<Segs> S(n);
    for (size_t k = 0; k < n; ++k) S[k] = segs_of(p.c[k], dst);
    const Poly &bnd = dst ? p.c[0].dst : p.c[0].src;
    int bsign = signed_area(bnd) > 0 ? 1 : -1;
    for (size_t k = 0; k < n; ++k) {
        const Segs &A = S[k];
        size_t m = A.s.size();
        for (size_t i = 0; i < m; ++i)
            for (size_t j = i + 1; j < m; ++j) {
                bool adjacent = j == i + 1 || (A.closed && i == 0 && j == m - 1);
                V a = A.s[i].first, b = A.s[i].second, c = A.s[j].first, d = A.s[j].second;
                if (adjacent) {
                    // they share one vertex; collinear and turning back means overlap
                    V sh = (j == i + 1) ? b : a;
                    V u = (j == i + 1) ? a : b, w = (j == i + 1) ? d : c;
                    if (orient(u, sh, w) == 0 && dot(sh - u, w - sh) <= 0) {
                        *why = "constraint " + std::to_string(k) + " folds back at " + fmt(sh);
                        return false;
                    }
                    continue;
                }
                if (seg_touch(a, b, c, d)) {
                    *why = "constraint " + std::to_string(k) + " self-intersects near " + fmt(a);
                    return false;
                }
                if (seg_dist(c, a, b) < 0.5 * margin || seg_dist(d, a, b) < 0.5 * margin ||
                    seg_dist(a, c, d) < 0.5 * margin || seg_dist(b, c, d) < 0.5 * margin) {
                    *why = "constraint " + std::to_string(k) + " nearly touches itself near " + fmt(a);
                    return false;
                }
            }
        if (A.closed && std::fabs(signed_area(dst ? p.c[k].dst : p.c[k].src)) < 1) {
            *why = "closed constraint " + std::to_string(k) + " has no area";
            return false;
        }
    }
    auto pts_of = [&](size_t k) -> const Poly & { return dst ? p.c[k].dst : p.c[k].src; };
    for (size_t k = 0; k < n; ++k)
        for (size_t l = k + 1; l < n; ++l) {
            const Poly &pk = pts_of(k), &pl = pts_of(l);
            // vertices near the other constraint (shared vertices are junctions)
            for (int pass = 0; pass < 2; ++pass) {
                const Poly &verts = pass ? pl : pk;
                const Segs &other = pass ? S[k] : S[l];
                const Poly &other_pts = pass ? pk : pl;
                for (V v : verts) {
                    bool shared = std::find(other_pts.begin(), other_pts.end(), v) != other_pts.end();
                    if (shared) continue;
                    if (other.s.empty()) {
                        if (dist(v, other_pts[0]) < margin) {
                            *why = "points " + std::to_string(k) + " and " + std::to_string(l) + " too close";
                            return false;
                        }
                    }
                    for (auto &s : other.s)
                        if (seg_dist(v, s.first, s.second) < margin) {
                            *why = "constraint " + std::to_string(pass ? l : k) + " vertex " + fmt(v) + " too close to " +
                                   std::to_string(pass ? k : l);
                            return false;
                        }
                }
            }
            for (auto &a : S[k].s)
                for (auto &b : S[l].s) {
                    if (!seg_touch(a.first, a.second, b.first, b.second)) continue;
                    V sh{0, 0};
                    bool share = false;
                    for (V x : {a.first, a.second})
                        for (V y : {b.first, b.second})
                            if (x == y) share = true, sh = x;
                    if (!share) {
                        *why = "constraints " + std::to_string(k) + " and " + std::to_string(l) + " cross near " +
                               fmt(a.first);
                        return false;
                    }
                    V oa = a.first == sh ? a.second : a.first, ob = b.first == sh ? b.second : b.first;
                    if (orient(sh, oa, ob) == 0 && dot(oa - sh, ob - sh) > 0) {
                        *why = "constraints " + std::to_string(k) + " and " + std::to_string(l) + " overlap at " + fmt(sh);
                        return false;
                    }
                }
        }
    // region: every non-boundary vertex inside the boundary (or on it, as a junction)
    for (size_t k = 1; k < n; ++k)
        for (V v : pts_of(k)) {
            if (std::find(bnd.begin(), bnd.end(), v) != bnd.end()) continue;
            if (winding(bnd, v) == 0) {
                *why = "constraint " + std::to_string(k) + " vertex " + fmt(v) + " outside the boundary";
                return false;
            }
        }
    // strokes ending on a boundary vertex go inward there
    for (size_t k = 1; k < n; ++k) {
        if (p.c[k].kind != MORPH_STROKE) continue;
        const Poly &s = pts_of(k);
        for (int end = 0; end < 2; ++end) {
            V e = end ? s.back() : s.front(), nxt = end ? s[s.size() - 2] : s[1];
            auto it = std::find(bnd.begin(), bnd.end(), e);
            if (it == bnd.end()) continue;
            size_t j = it - bnd.begin(), nb = bnd.size();
            if (!into_wedge(bnd[(j + nb - 1) % nb], e, bnd[(j + 1) % nb], nxt, bsign)) {
                *why = "stroke " + std::to_string(k) + " leaves the boundary at " + fmt(e);
                return false;
            }
        }
    }
    return true;
}

bool valid_pair(const Pair &p, std::string *why) {
    if (!valid_side(p, false, why)) return false;
    if (!valid_side(p, true, why)) return false;
    for (size_t k = 0; k < p.c.size(); ++k)
        if (p.c[k].kind != MORPH_STROKE && p.c[k].kind != MORPH_POINT &&
            (signed_area(p.c[k].src) > 0) != (signed_area(p.c[k].dst) > 0)) {
            *why = "closed constraint " + std::to_string(k) + " changes orientation";
            return false;
        }
    return true;
}

// ------------------------------------------------------------------------------------------
// The generator (fixed seeds, platform-independent arithmetic)

struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed * 0x9E3779B97F4A7C15ull + 12345) {}
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uni() { return (next() >> 11) * (1.0 / 9007199254740992.0); }
    double range(double a, double b) { return a + (b - a) * uni(); }
    int irange(int a, int b) { return a + (int)(next() % (uint64_t)(b - a + 1)); }
};

struct Blob {
    V c;
    double R, a[3], ph[3];
    double r(double t) const {
        return R * (1 + a[0] * std::cos(2 * t + ph[0]) + a[1] * std::cos(3 * t + ph[1]) + a[2] * std::cos(5 * t + ph[2]));
    }
    V at(double t, double f) const { return {c.x + f * r(t) * std::cos(t), c.y + f * r(t) * std::sin(t)}; }
};

// Interior features of a blob: strokes (some ending on a boundary vertex) and points.
void blob_features(Rng &g, const Blob &b, const Poly &outline, Pair &p) {
    int nstrokes = g.irange(1, 3), npoints = g.irange(1, 4);
    for (int s = 0; s < nstrokes; ++s) {
        Poly st;
        double t = g.range(0, 2 * kPi), f = g.range(0.1, 0.6);
        V q = b.at(t, f);
        double dir = g.range(0, 2 * kPi);
        int n = g.irange(2, 4);
        st.push_back(q);
        for (int i = 1; i < n; ++i) {
            dir += g.range(-0.7, 0.7);
            q = q + g.range(12, 28) * V{std::cos(dir), std::sin(dir)};
            st.push_back(q);
        }
        if (g.uni() < 0.3) st.push_back(outline[g.irange(0, (int)outline.size() - 1)]);  // ends on the boundary
        p.add(MORPH_STROKE, st, {});
    }
    for (int i = 0; i < npoints; ++i) p.add(MORPH_POINT, {b.at(g.range(0, 2 * kPi), g.range(0.05, 0.85))}, {});
}

Blob random_blob(Rng &g) {
    Blob b;
    b.c = {256 + g.range(-10, 10), 256 + g.range(-10, 10)};
    b.R = g.range(80, 130);
    b.a[0] = g.range(0, 0.2), b.a[1] = g.range(0, 0.1), b.a[2] = g.range(0, 0.05);
    for (double &x : b.ph) x = g.range(0, 2 * kPi);
    return b;
}

Poly blob_outline(Rng &g, const Blob &b) {
    int n = g.irange(48, 120);
    Poly o;
    for (int i = 0; i < n; ++i) o.push_back(b.at(2 * kPi * i / n, 1.0));
    return o;
}

V sim(V p, V c, double th, double s, V sh) {
    V d = p - c;
    double cs = std::cos(th) * s, sn = std::sin(th) * s;
    return {c.x + cs * d.x - sn * d.y + sh.x, c.y + sn * d.x + cs * d.y + sh.y};
}

struct Wave {
    double A, wx, wy, ph, A2, vx, vy, ph2;
};

std::vector<Wave> random_waves(Rng &g, double grad) {
    std::vector<Wave> w(3);
    for (Wave &x : w) {
        double lam = g.range(150, 500), k = 2 * kPi / lam, dir = g.range(0, 2 * kPi), dir2 = g.range(0, 2 * kPi);
        double amp = grad / 3 / k;
        x = {amp * g.range(0.5, 1), k * std::cos(dir), k * std::sin(dir), g.range(0, 6.3),
             amp * g.range(0.5, 1), k * std::cos(dir2), k * std::sin(dir2), g.range(0, 6.3)};
    }
    return w;
}

V displace(V p, const std::vector<Wave> &w) {
    V d{0, 0};
    for (const Wave &x : w) {
        d.x += x.A * std::sin(x.wx * p.x + x.wy * p.y + x.ph);
        d.y += x.A2 * std::sin(x.vx * p.x + x.vy * p.y + x.ph2);
    }
    return p + d;
}

// Type 0: a blob under a similarity plus a large smooth displacement.
Pair gen_displaced(Rng &g) {
    Blob b = random_blob(g);
    Poly o = blob_outline(g, b);
    Pair p;
    p.add(MORPH_BOUNDARY, o, {});
    blob_features(g, b, o, p);
    std::vector<Wave> w = random_waves(g, g.range(0.4, 1.2));
    double th = g.range(-0.8, 0.8), s = g.range(0.8, 1.25);
    V sh{g.range(-20, 20), g.range(-20, 20)};
    return apply(p, [&](V q) { return sim(displace(q, w), b.c, th, s, sh); });
}

// Type 1: a blob whose middle turns against its rim (a swirl), then a similarity.
Pair gen_swirl(Rng &g) {
    Blob b = random_blob(g);
    Poly o = blob_outline(g, b);
    Pair p;
    p.add(MORPH_BOUNDARY, o, {});
    blob_features(g, b, o, p);
    V c = b.at(g.range(0, 2 * kPi), g.range(0, 0.3));
    double a0 = g.range(0.7, 2.2) * (g.uni() < 0.5 ? -1 : 1), r0 = b.R * g.range(0.3, 0.65);
    double th = g.range(-0.6, 0.6), s = g.range(0.85, 1.2);
    std::vector<Wave> w = random_waves(g, 0.2);
    return apply(p, [&](V q) {
        V d = q - c;
        double rr = std::sqrt(dot(d, d)), a = a0 * std::exp(-(rr / r0) * (rr / r0));
        V turned{c.x + std::cos(a) * d.x - std::sin(a) * d.y, c.y + std::sin(a) * d.x + std::cos(a) * d.y};
        return sim(displace(turned, w), b.c, th, s, {0, 0});
    });
}

// Type 2: a bunny whose long thin ears bend, then a similarity and a gentle displacement.
Pair gen_bunny(Rng &g) {
    V c{256, 300};
    double r = g.range(45, 65), L = g.range(80, 130);
    double e1a = g.range(232, 242), e1b = e1a + g.range(12, 17), e2b = g.range(298, 308), e2a = e2b - g.range(12, 17);
    auto at = [&](double deg) {
        double a = deg * kPi / 180;
        return V{c.x + r * std::cos(a), c.y + r * std::sin(a)};
    };
    double top = c.y - r - L, pivot_y = c.y - r;
    Poly o;
    for (double d = e2b; d < e1a + 360 - 4; d += 8) o.push_back(at(d));
    o.push_back(at(e1a + 360));
    struct Ear {
        double x0, x1;
    } ears[2];
    auto ear = [&](double d0, double d1, Ear &e) {
        V b0 = at(d0), b1 = at(d1);
        e = {b0.x, b1.x};
        for (double y = b0.y - 8; y > top + 4; y -= 8) o.push_back({b0.x, y});
        double mx = 0.5 * (b0.x + b1.x), hw = 0.5 * (b1.x - b0.x);
        for (int k = 0; k <= 6; ++k) {
            double a = kPi + kPi * k / 6.0;
            o.push_back({mx + hw * std::cos(a), top + hw * std::sin(a)});
        }
        for (double y = top + 8; y < b1.y - 4; y += 8) o.push_back({b1.x, y});
        o.push_back(b1);
    };
    ear(e1a, e1b, ears[0]);
    for (double d = e1b + 4; d < e2a - 2; d += 4) o.push_back(at(d));
    o.push_back(at(e2a));
    ear(e2a, e2b, ears[1]);
    o.pop_back();  // the right ear's outer base is where the body started
    Pair p;
    p.add(MORPH_BOUNDARY, o, {});
    // features: a stroke in the body, a point in the body, a point and a midline stroke in the ears
    p.add(MORPH_STROKE, {{c.x - 0.5 * r, c.y + 0.1 * r}, {c.x, c.y + 0.4 * r}, {c.x + 0.5 * r, c.y + 0.1 * r}}, {});
    p.add(MORPH_POINT, {{c.x + g.range(-0.4, 0.4) * r, c.y + g.range(-0.5, 0.0) * r}}, {});
    for (int e = 0; e < 2; ++e) {
        double mx = 0.5 * (ears[e].x0 + ears[e].x1);
        if (g.uni() < 0.6) p.add(MORPH_POINT, {{mx + g.range(-2, 2), pivot_y - g.range(0.78, 0.9) * L}}, {});
        if (g.uni() < 0.5)
            p.add(MORPH_STROKE, {{mx, pivot_y - 0.2 * L}, {mx, pivot_y - 0.45 * L}, {mx, pivot_y - 0.7 * L}}, {});
    }
    double kap[2];
    // mostly outwards (left ear to the left), sometimes towards the other ear
    for (int e = 0; e < 2; ++e) kap[e] = g.range(0.4, 2.6) / L * ((g.uni() < 0.75) == (e == 1) ? 1 : -1);
    double th = g.range(-0.5, 0.5), s = g.range(0.85, 1.2);
    std::vector<Wave> w = random_waves(g, 0.25);
    return apply(p, [&](V q) {
        for (int e = 0; e < 2; ++e) {
            if (q.x < ears[e].x0 - 1e-9 || q.x > ears[e].x1 + 1e-9 || q.y >= pivot_y) continue;
            double xp = 0.5 * (ears[e].x0 + ears[e].x1), sl = q.x - xp, h = pivot_y - q.y;
            double rho = 1 / kap[e], phi = kap[e] * h;
            // bend about a centre at lateral distance rho: arc length along the ear is kept
            V O{xp + rho, pivot_y};
            q = {O.x - (rho - sl) * std::cos(phi), O.y - (rho - sl) * std::sin(phi)};
            break;
        }
        return sim(displace(q, w), c, th, s, {0, 0});
    });
}

Pair generate(uint64_t seed) {
    Rng g(seed);
    switch (seed % 3) {
    case 0: return gen_displaced(g);
    case 1: return gen_swirl(g);
    default: return gen_bunny(g);
    }
}

}  // namespace fold_pairs
