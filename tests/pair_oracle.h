// An exact validity oracle for a source/target pair of feature sets, independent of the library:
// it says whether morph_map_build must build the pair, or which statuses a refusal may carry.
// Geometry is decided with the tests' exact orientation predicate (test_geometry.h). A circle is
// judged as a fine polygon, so a pair whose circle comes within that polygon's error of another
// feature is "unsure" (as is any pair whose features come within 1e-9 of the coordinates'
// magnitude of touching, where the library's resolution decides): the caller then accepts a
// success that passes the independent checker or a refusal in the union of the statuses found.
//
// What makes a pair valid (morph.h): on each side every constraint is simple, no two constraints
// touch except at a shared vertex (a designed junction), every feature lies inside the shape
// (inside a boundary, outside its holes), and the two sides agree in topology: every closed
// constraint winds the same way, every feature has the same closed constraints round it, and
// lies on the same side of every chord (a stroke from boundary to boundary). Chains of strokes
// meeting at junctions that could cut the shape are beyond the oracle: reported as unsure.
#pragma once

#include "morph.h"
#include "test_geometry.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

namespace pair_oracle {

using namespace test_geometry;

struct Feature {
    morph_kind kind = MORPH_BOUNDARY;  // MORPH_CIRCLE given as its polygon, with circle = true
    Poly src, dst;
    bool circle = false;
    double circle_error = 0;  // how far the polygon may be from the circle (sagitta), px
};

enum Outcome { VALID, INVALID, UNSURE };

struct Verdict {
    Outcome outcome = VALID;
    std::set<int> statuses;  // for INVALID and UNSURE: the statuses a refusal may carry
    std::string why;
    void bad(morph_status s, const std::string &w) {
        if (outcome == VALID) outcome = INVALID;
        statuses.insert((int)s);
        if (why.empty()) why = w;
    }
    // Too close to call: a refusal may say so with `s` (a success must pass the checker).
    void unsure(const std::string &w, morph_status s) {
        if (outcome == VALID) outcome = UNSURE;
        statuses.insert((int)s);
        if (why.empty()) why = w;
    }
    bool allows(morph_status s) const { return statuses.count((int)s) != 0; }
};

inline Poly circle_polygon(V c, double r, double angle_deg, int n, double *err) {
    Poly p;
    for (int i = 0; i < n; ++i) {
        double a = angle_deg * kPi / 180 + 2 * kPi * i / n;
        p.push_back({c.x + r * std::cos(a), c.y + r * std::sin(a)});
    }
    // the library samples the circle by its spacing: a feature within a pixel of it is a near call
    *err = std::max(1.0, r * (1 - std::cos(kPi / n))) + 1e-9 * (std::fabs(c.x) + std::fabs(c.y) + r);
    return p;
}

inline bool closed_kind(morph_kind k) { return k == MORPH_BOUNDARY || k == MORPH_HOLE || k == MORPH_LOOP || k == MORPH_CIRCLE; }

inline bool in_box(V a, V b, V p) {
    return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y && p.y <= std::max(a.y, b.y);
}

// Closed segments ab and cd share a point (exact).
inline bool touch(V a, V b, V c, V d) {
    int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (o1 * o2 < 0 && o3 * o4 < 0) return true;
    return (o1 == 0 && in_box(a, b, c)) || (o2 == 0 && in_box(a, b, d)) || (o3 == 0 && in_box(c, d, a)) ||
           (o4 == 0 && in_box(c, d, b));
}

inline double seg_seg_dist(V a, V b, V c, V d) {
    if (touch(a, b, c, d)) return 0;
    return std::min(std::min(seg_dist(a, c, d), seg_dist(b, c, d)), std::min(seg_dist(c, a, b), seg_dist(d, a, b)));
}

inline int winding_of(const Poly &poly, V p) {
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

inline double area_of(const Poly &p) {
    double a = 0;
    for (size_t i = 0; i < p.size(); ++i) a += cross(p[i], p[(i + 1) % p.size()]);
    return 0.5 * a;
}

struct Side {
    const std::vector<Feature> *f;
    bool dst;
    double tol;  // the library's resolution: 1e-9 of the coordinates' magnitude
    const Poly &pts(size_t k) const { return dst ? (*f)[k].dst : (*f)[k].src; }
    std::vector<std::pair<V, V>> segs(size_t k) const {
        const Poly &p = pts(k);
        std::vector<std::pair<V, V>> s;
        if ((*f)[k].kind == MORPH_POINT) return s;
        for (size_t i = 0; i + 1 < p.size(); ++i) s.push_back({p[i], p[i + 1]});
        if (closed_kind((*f)[k].kind)) s.push_back({p.back(), p[0]});
        return s;
    }
    double err(size_t k) const { return (*f)[k].circle ? (*f)[k].circle_error : 0; }
};

// A representative point of feature k strictly inside it or on it away from junctions: a point
// feature itself, the midpoint of a stroke's first segment, a closed curve's first vertex.
inline V rep_point(const Side &S, size_t k) {
    const Poly &p = S.pts(k);
    if ((*S.f)[k].kind == MORPH_STROKE) return 0.5 * (p[0] + p[1]);
    return p[0];
}

// The checks of one side.
inline void judge_side(const Side &S, Verdict &v) {
    const size_t n = S.f->size();
    const std::string side = S.dst ? "target" : "source";
    for (size_t k = 0; k < n; ++k) {
        const Poly &p = S.pts(k);
        morph_kind kind = (*S.f)[k].kind;
        for (size_t i = 0; i + 1 < p.size(); ++i)
            if (dist(p[i], p[i + 1]) <= S.tol) v.bad(MORPH_ERR_DEGENERATE_INPUT, side + ": zero-length segment");
        // a closed curve's closing segment, last point back to the first, counts too
        if (closed_kind(kind) && !(*S.f)[k].circle && p.size() >= 2 && dist(p.back(), p[0]) <= S.tol)
            v.bad(MORPH_ERR_DEGENERATE_INPUT, side + ": zero-length closing segment");
        if (closed_kind(kind) && std::fabs(area_of(p)) <= S.tol * S.tol) v.bad(MORPH_ERR_DEGENERATE_INPUT, side + ": no area");
        if ((*S.f)[k].circle) continue;  // a circle of positive radius is simple
        auto sg = S.segs(k);
        size_t m = sg.size();
        bool closed = closed_kind(kind);
        for (size_t i = 0; i < m; ++i)
            for (size_t j = i + 1; j < m; ++j) {
                bool adjacent = j == i + 1 || (closed && i == 0 && j == m - 1);
                if (adjacent) {
                    V u = j == i + 1 ? sg[i].first : sg[i].second, sh = j == i + 1 ? sg[i].second : sg[i].first;
                    V w = j == i + 1 ? sg[j].second : sg[j].first;
                    if (orient(u, sh, w) == 0 && dot(sh - u, w - sh) <= 0)
                        v.bad(MORPH_ERR_SELF_INTERSECTION, side + ": constraint " + std::to_string(k) + " folds back");
                    continue;
                }
                double d = seg_seg_dist(sg[i].first, sg[i].second, sg[j].first, sg[j].second);
                if (d == 0) v.bad(MORPH_ERR_SELF_INTERSECTION, side + ": constraint " + std::to_string(k) + " crosses itself");
                else if (d <= S.tol + 2 * S.err(k)) v.unsure(side + ": constraint " + std::to_string(k) + " nearly touches itself", MORPH_ERR_SELF_INTERSECTION);
            }
    }
    for (size_t k = 0; k < n; ++k)
        for (size_t l = k + 1; l < n; ++l) {
            const Poly &pk = S.pts(k), &pl = S.pts(l);
            auto sk = S.segs(k), sl = S.segs(l);
            double near = S.tol + S.err(k) + S.err(l);
            std::string what = side + ": constraints " + std::to_string(k) + " and " + std::to_string(l);
            auto shared = [&](V x) { return std::find(pk.begin(), pk.end(), x) != pk.end() && std::find(pl.begin(), pl.end(), x) != pl.end(); };
            // point features against everything
            for (int pass = 0; pass < 2; ++pass) {
                size_t a = pass ? l : k, b = pass ? k : l;
                if ((*S.f)[a].kind != MORPH_POINT) continue;
                V q = S.pts(a)[0];
                if ((*S.f)[b].kind == MORPH_POINT) {
                    if (dist(q, S.pts(b)[0]) <= S.tol) v.bad(MORPH_ERR_INTERSECTING_CONSTRAINTS, what + ": two points coincide");
                    continue;
                }
                if (shared(q)) continue;  // a point on another feature's vertex: a junction
                for (auto &s : (pass ? sk : sl)) {
                    double d = seg_dist(q, s.first, s.second);
                    bool on = orient(s.first, s.second, q) == 0 && in_box(s.first, s.second, q);
                    if (on) v.bad(MORPH_ERR_INTERSECTING_CONSTRAINTS, what + ": a point on a segment");
                    else if (d <= near) v.unsure(what + ": a point nearly on a segment", MORPH_ERR_INTERSECTING_CONSTRAINTS);
                }
            }
            for (auto &a : sk)
                for (auto &b : sl) {
                    double d = seg_seg_dist(a.first, a.second, b.first, b.second);
                    if (d > near) continue;
                    // touching only at one shared end point, not overlapping: a junction
                    V sh{0, 0};
                    int nshared = 0;
                    for (V x : {a.first, a.second})
                        for (V y : {b.first, b.second})
                            if (x == y) sh = x, ++nshared;
                    if (nshared == 1) {
                        V oa = a.first == sh ? a.second : a.first, ob = b.first == sh ? b.second : b.first;
                        bool overlap = orient(sh, oa, ob) == 0 && dot(oa - sh, ob - sh) > 0;
                        // the rest of the two segments must keep apart
                        bool other_touch = seg_dist(oa, b.first, b.second) <= near || seg_dist(ob, a.first, a.second) <= near;
                        if (overlap) v.bad(MORPH_ERR_INTERSECTING_CONSTRAINTS, what + " overlap");
                        else if (other_touch) v.unsure(what + " nearly overlap at a junction", MORPH_ERR_INTERSECTING_CONSTRAINTS);
                        continue;
                    }
                    // a stroke's end exactly on another feature's segment may be a junction (a
                    // shared sample there): the library decides
                    bool end_on = false;
                    for (int pass = 0; pass < 2; ++pass) {
                        size_t a_k = pass ? l : k;
                        const std::pair<V, V> &s1 = pass ? b : a, &s2 = pass ? a : b;
                        if ((*S.f)[a_k].kind != MORPH_STROKE) continue;
                        const Poly &pp = S.pts(a_k);
                        for (V e : {pp.front(), pp.back()})
                            if ((e == s1.first || e == s1.second) && orient(s2.first, s2.second, e) == 0 && in_box(s2.first, s2.second, e))
                                end_on = true;
                    }
                    if (d == 0 && !end_on) v.bad(MORPH_ERR_INTERSECTING_CONSTRAINTS, what + " cross");
                    else v.unsure(what + (end_on ? " meet where a stroke ends on a segment" : " nearly touch"), MORPH_ERR_INTERSECTING_CONSTRAINTS);
                }
        }
}

// Which closed constraints enclose feature k's representative point (winding, exact), and whether
// that point is inside the shape: enclosed by boundaries and holes an odd number of times.
inline std::vector<int> containers(const Side &S, size_t k, bool *inside) {
    V q = rep_point(S, k);
    std::vector<int> c;
    int depth = 0;
    for (size_t j = 0; j < S.f->size(); ++j) {
        if (j == k || !closed_kind((*S.f)[j].kind)) continue;
        const Poly &pj = S.pts(j);
        if (std::find(pj.begin(), pj.end(), q) != pj.end()) continue;  // on it (a junction vertex)
        if (winding_of(pj, q) != 0) {
            c.push_back((int)j);
            morph_kind kj = (*S.f)[j].kind;
            if (kj == MORPH_BOUNDARY || kj == MORPH_HOLE) ++depth;
        }
    }
    *inside = depth % 2 == 1;
    return c;
}

// Chords: strokes whose two ends are vertices of one boundary. The side of point q: inside the
// polygon of the chord and the boundary's arc from its last end round to its first.
inline int chord_side(const Side &S, size_t chord, size_t boundary, V q) {
    const Poly &c = S.pts(chord), &b = S.pts(boundary);
    size_t i0 = std::find(b.begin(), b.end(), c.front()) - b.begin(), i1 = std::find(b.begin(), b.end(), c.back()) - b.begin();
    Poly loop = c;
    for (size_t i = (i1 + 1) % b.size(); i != i0; i = (i + 1) % b.size()) loop.push_back(b[i]);
    for (V x : c)
        if (x == q) return -1;
    return winding_of(loop, q) != 0 ? 1 : 0;
}

inline Verdict judge(const std::vector<Feature> &f, double scale_src, double scale_dst) {
    Verdict v;
    Side S{&f, false, 1e-9 * scale_src}, D{&f, true, 1e-9 * scale_dst};
    for (const Feature &x : f)
        if (x.src.empty() || x.dst.empty() || (x.kind == MORPH_STROKE && (x.src.size() < 2 || x.dst.size() < 2)) ||
            (closed_kind(x.kind) && (x.src.size() < 3 || x.dst.size() < 3))) {
            v.bad(MORPH_ERR_TOO_FEW_POINTS, "too few points");
            return v;
        }
    judge_side(S, v);
    judge_side(D, v);
    bool any_boundary = false;
    for (const Feature &x : f) any_boundary = any_boundary || x.kind == MORPH_BOUNDARY;
    if (!any_boundary) {
        v.bad(MORPH_ERR_NO_INTERIOR, "no boundary");
        v.statuses.insert((int)MORPH_ERR_OUTSIDE_SHAPE);
        v.statuses.insert((int)MORPH_ERR_HOLE_OUTSIDE);
    }
    // (invalid geometry does not end the judgement: the library may find another of the
    // reasons first, so every reason found adds its status)
    const size_t n = f.size();
    for (size_t k = 0; k < n; ++k) {
        if (closed_kind(f[k].kind) && (area_of(f[k].src) > 0) != (area_of(f[k].dst) > 0))
            v.bad(MORPH_ERR_TOPOLOGY, "closed constraint " + std::to_string(k) + " changes orientation");
        bool in_s = false, in_d = false;
        std::vector<int> cs = containers(S, k, &in_s), cd = containers(D, k, &in_d);
        // boundaries and holes inside loops, and a boundary inside the shape (not in a hole):
        // nesting the oracle leaves to the library
        bool odd_nesting = (f[k].kind == MORPH_BOUNDARY && (in_s || in_d));
        for (const std::vector<int> *c : {&cs, &cd})
            for (int j : *c)
                odd_nesting = odd_nesting || (f[(size_t)j].kind != MORPH_BOUNDARY && f[(size_t)j].kind != MORPH_HOLE &&
                                              (f[k].kind == MORPH_BOUNDARY || f[k].kind == MORPH_HOLE));
        if (odd_nesting) {
            v.unsure("constraint " + std::to_string(k) + " is nested in a way the oracle does not judge", MORPH_ERR_TOPOLOGY);
            for (morph_status x : {MORPH_ERR_OUTSIDE_SHAPE, MORPH_ERR_HOLE_OUTSIDE, MORPH_ERR_INTERSECTING_CONSTRAINTS, MORPH_ERR_NO_INTERIOR})
                v.statuses.insert((int)x);
        }
        if (f[k].kind == MORPH_BOUNDARY) {
            if (cs != cd) v.bad(MORPH_ERR_TOPOLOGY, "boundary " + std::to_string(k) + " has other closed constraints round it");
            continue;
        }
        morph_status out = f[k].kind == MORPH_HOLE ? MORPH_ERR_HOLE_OUTSIDE : MORPH_ERR_OUTSIDE_SHAPE;
        bool inside_s = in_s, inside_d = in_d;
        if (!inside_s || !inside_d) {
            v.bad(out, "constraint " + std::to_string(k) + " outside the shape");
            v.statuses.insert((int)MORPH_ERR_OUTSIDE_SHAPE);
            v.statuses.insert((int)MORPH_ERR_HOLE_OUTSIDE);
            v.statuses.insert((int)MORPH_ERR_TOPOLOGY);
        } else if (cs != cd) {
            v.bad(MORPH_ERR_TOPOLOGY, "constraint " + std::to_string(k) + " has other closed constraints round it");
            v.statuses.insert((int)MORPH_ERR_OUTSIDE_SHAPE);
        }
    }
    // junctions: the same constraints must meet at the same points on both sides, and go round
    // each junction in the same order (README: "Topology must agree")
    {
        struct End {
            size_t k, i;
        };
        auto junctions = [&](const Side &X) {
            std::vector<std::pair<V, std::vector<End>>> J;
            for (size_t k = 0; k < n; ++k)
                for (size_t i = 0; i < X.pts(k).size(); ++i) {
                    V p = X.pts(k)[i];
                    size_t j = 0;
                    while (j < J.size() && !(J[j].first == p)) ++j;
                    if (j == J.size()) J.push_back({p, {}});
                    J[j].second.push_back({k, i});
                }
            std::vector<std::pair<V, std::vector<End>>> out;
            for (auto &x : J) {
                std::set<size_t> ks;
                for (End e : x.second) ks.insert(e.k);
                if (ks.size() > 1) out.push_back(x);
            }
            return out;
        };
        auto js = junctions(S), jd = junctions(D);
        auto key = [](const std::vector<End> &e) {
            std::vector<std::pair<size_t, size_t>> r;
            for (End x : e) r.push_back({x.k, x.i});
            std::sort(r.begin(), r.end());
            return r;
        };
        std::set<std::vector<std::pair<size_t, size_t>>> ks, kd;
        for (auto &x : js) ks.insert(key(x.second));
        for (auto &x : jd) kd.insert(key(x.second));
        if (ks != kd) {
            v.unsure("constraints meet at junctions on one side only", MORPH_ERR_TOPOLOGY);
            v.statuses.insert((int)MORPH_ERR_INTERSECTING_CONSTRAINTS);
            v.statuses.insert((int)MORPH_ERR_MISMATCH);
        } else {
            // the cyclic order of the feature edges round each junction
            auto order = [&](const Side &X, const std::vector<End> &ends) {
                std::vector<std::pair<double, std::pair<size_t, size_t>>> dirs;
                for (End e : ends) {
                    const Poly &p = X.pts(e.k);
                    bool closed = closed_kind((*S.f)[e.k].kind);
                    for (int step : {-1, 1}) {
                        long j = (long)e.i + step;
                        if (closed) j = (j + (long)p.size()) % (long)p.size();
                        else if (j < 0 || j >= (long)p.size()) continue;
                        V d = p[(size_t)j] - p[e.i];
                        dirs.push_back({std::atan2(d.y, d.x), {e.k, (size_t)j}});
                    }
                }
                std::sort(dirs.begin(), dirs.end());
                std::vector<std::pair<size_t, size_t>> r;
                for (auto &d : dirs) r.push_back(d.second);
                return r;
            };
            for (auto &x : js) {
                std::vector<End> ends = x.second;
                std::vector<std::pair<size_t, size_t>> a = order(S, ends), b = order(D, ends);
                bool same = a.size() == b.size();
                if (same && !a.empty()) {
                    same = false;
                    for (size_t r = 0; r < a.size() && !same; ++r) {
                        std::rotate(b.begin(), b.begin() + 1, b.end());
                        same = a == b;
                    }
                }
                if (!same) {
                    v.bad(MORPH_ERR_TOPOLOGY, "features go round a junction in another order");
                    v.statuses.insert((int)MORPH_ERR_INTERSECTING_CONSTRAINTS);
                }
            }
        }
    }
    // chords and the sides features lie on
    for (size_t c = 0; c < n; ++c) {
        if (f[c].kind != MORPH_STROKE) continue;
        for (size_t b = 0; b < n; ++b) {
            if (f[b].kind != MORPH_BOUNDARY) continue;
            auto on_b = [&](const Side &X, V p) { const Poly &bb = X.pts(b); return std::find(bb.begin(), bb.end(), p) != bb.end(); };
            bool cs = on_b(S, f[c].src.front()) && on_b(S, f[c].src.back()), cd = on_b(D, f[c].dst.front()) && on_b(D, f[c].dst.back());
            if (!cs && !cd) continue;
            if (cs != cd) {
                v.unsure("a stroke is a chord on one side only", MORPH_ERR_TOPOLOGY);
                continue;
            }
            for (size_t k = 0; k < n; ++k) {
                if (k == c || k == b) continue;
                int a = chord_side(S, c, b, rep_point(S, k)), d = chord_side(D, c, b, rep_point(D, k));
                if (a < 0 || d < 0) continue;
                if (a != d) v.bad(MORPH_ERR_TOPOLOGY, "constraint " + std::to_string(k) + " changes sides of chord " + std::to_string(c));
            }
        }
    }
    // strokes meeting other strokes at junctions may chain into cuts the oracle does not follow
    for (size_t k = 0; k < n; ++k)
        for (size_t l = k + 1; l < n; ++l) {
            if (f[k].kind != MORPH_STROKE || f[l].kind != MORPH_STROKE) continue;
            for (V x : f[k].src)
                if (std::find(f[l].src.begin(), f[l].src.end(), x) != f[l].src.end()) {
                    bool ends_on_boundary = false;
                    for (size_t b = 0; b < n; ++b)
                        if (f[b].kind == MORPH_BOUNDARY)
                            for (size_t s : {k, l})
                                for (V e : {f[s].src.front(), f[s].src.back()})
                                    ends_on_boundary = ends_on_boundary || std::find(f[b].src.begin(), f[b].src.end(), e) != f[b].src.end();
                    if (ends_on_boundary) v.unsure("strokes joined at a junction reach the boundary", MORPH_ERR_TOPOLOGY);
                }
        }
    return v;
}

}  // namespace pair_oracle
