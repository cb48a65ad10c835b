// Shape pairs for the in-between paths: a seeded generator of pairs whose parts turn a lot
// between the ends (a blob swirled and turned by up to 120 degrees and moved by up to 100 px, a
// figure raising an arm by up to 120 degrees), and a bar turning about one end. Each pair has
// features (strokes and points) besides its outline. Shared by the path tests and the path
// benchmark; everything is inline.
#pragma once

#include "morph.h"
#include "test_geometry.h"

#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

namespace path_pairs {

using namespace test_geometry;

struct Con {
    morph_kind kind;
    Poly src, dst;
};

struct Pair {
    std::vector<Con> c;
    int kind = 0;          // 0 swirled blob, 1 arm, 2 bar
    double turn_deg = 0;   // the largest turn of a part, in degrees
};

struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed * 0x9E3779B97F4A7C15ull + 777) {}
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uni() { return (double)(next() >> 11) * (1.0 / 9007199254740992.0); }
    double range(double a, double b) { return a + (b - a) * uni(); }
    int irange(int a, int b) { return a + (int)(next() % (uint64_t)(b - a + 1)); }
};

inline V rot(V p, V c, double a) {
    V d = p - c;
    return {c.x + std::cos(a) * d.x - std::sin(a) * d.y, c.y + std::sin(a) * d.x + std::cos(a) * d.y};
}

inline void apply(Pair &p, const std::function<V(V)> &f) {
    for (Con &c : p.c) {
        c.dst.clear();
        for (V v : c.src) c.dst.push_back(f(v));
    }
}

// A closed polygon through the corners, with a vertex at most `step` apart along each side.
inline Poly densify(const Poly &corners, double step) {
    Poly o;
    for (size_t i = 0; i < corners.size(); ++i) {
        V a = corners[i], b = corners[(i + 1) % corners.size()];
        int n = std::max(1, (int)std::ceil(dist(a, b) / step));
        for (int k = 0; k < n; ++k) o.push_back(a + (double)k / n * (b - a));
    }
    return o;
}

// A blob with two strokes and three points, swirled about a point near its middle (the middle
// turns by up to 120 degrees against the rim), then turned by up to 120 degrees and moved by
// up to 100 px.
inline Pair swirled_blob(Rng &g) {
    Pair p;
    V c{256 + g.range(-10, 10), 256 + g.range(-10, 10)};
    double R = g.range(70, 100), a2 = g.range(0, 0.15), a3 = g.range(0, 0.08), ph = g.range(0, 6.28);
    int n = g.irange(48, 96);
    Poly o;
    for (int i = 0; i < n; ++i) {
        double t = 2 * kPi * i / n, r = R * (1 + a2 * std::cos(2 * t + ph) + a3 * std::cos(3 * t));
        o.push_back({c.x + r * std::cos(t), c.y + r * std::sin(t)});
    }
    p.c.push_back({MORPH_BOUNDARY, o, {}});
    p.c.push_back({MORPH_STROKE, {{c.x - 0.4 * R, c.y - 0.2 * R}, {c.x, c.y - 0.35 * R}, {c.x + 0.4 * R, c.y - 0.2 * R}}, {}});
    p.c.push_back({MORPH_STROKE, {{c.x - 0.3 * R, c.y + 0.4 * R}, {c.x + 0.3 * R, c.y + 0.35 * R}}, {}});
    for (int i = 0; i < 3; ++i) {
        double t = g.range(0, 2 * kPi), f = g.range(0.1, 0.6);
        V q{c.x + f * R * std::cos(t), c.y + f * R * std::sin(t)};
        p.c.push_back({MORPH_POINT, {q}, {}});
    }
    V sc{c.x + g.range(-0.2, 0.2) * R, c.y + g.range(-0.2, 0.2) * R};
    double swirl = g.range(0.6, 2.1) * (g.uni() < 0.5 ? -1 : 1), r0 = R * g.range(0.45, 0.7);
    double turn = g.range(0.3, 2.1) * (g.uni() < 0.7 ? (swirl > 0 ? 1 : -1) : (swirl > 0 ? -1 : 1));
    double dir = g.range(0, 2 * kPi), far = g.range(0, 100);
    V move{far * std::cos(dir), far * std::sin(dir) * 0.6};
    apply(p, [&](V q) {
        double rr = dist(q, sc), a = swirl * std::exp(-(rr / r0) * (rr / r0));
        return rot(rot(q, sc, a), c, turn) + move;
    });
    p.kind = 0;
    p.turn_deg = (std::fabs(swirl) + std::fabs(turn)) * 180 / kPi;
    return p;
}

// A figure (a body with an arm reaching right) raising its arm by up to 120 degrees about the
// shoulder, the bend spread over the arm's first 80 px; a stroke along the arm and points on
// it; then the whole figure turned by up to 40 degrees (mostly the same way) and moved by up to 100 px.
inline Pair raised_arm(Rng &g) {
    Pair p;
    double bx0 = 200, bx1 = 260, by0 = 200, by1 = 390, hw = g.range(10, 14), len = g.range(120, 160);
    double ay = by0 + g.range(50, 65);
    Poly corners = {{bx0, by0}, {bx1, by0}, {bx1, ay - hw}, {bx1 + len, ay - hw}, {bx1 + len, ay + hw}, {bx1, ay + hw}, {bx1, by1}, {bx0, by1}};
    p.c.push_back({MORPH_BOUNDARY, densify(corners, 8), {}});
    Poly along;  // a stroke along the arm, with a point every 8 px so that it bends with it
    for (double x = bx1 + 20; x <= bx1 + len - 15; x += 8) along.push_back({x, ay});
    p.c.push_back({MORPH_STROKE, along, {}});
    p.c.push_back({MORPH_STROKE, {{bx0 + 15, by1 - 60}, {bx1 - 15, by1 - 40}}, {}});
    p.c.push_back({MORPH_POINT, {{bx1 + len - 8, ay + 0.3 * hw}}, {}});
    p.c.push_back({MORPH_POINT, {{0.5 * (bx0 + bx1), by0 + 60}}, {}});
    double raise = g.range(0.5, 2.1), ramp = 80;
    V pivot{bx1, ay};
    double turn = g.range(-0.7, 0.2), dir = g.range(0, 2 * kPi), far = g.range(0, 100);
    V move{far * std::cos(dir) * 0.5, far * std::sin(dir) * 0.5};
    V mid{0.5 * (bx0 + bx1), 0.5 * (by0 + by1)};
    apply(p, [&](V q) {
        double u = (q.x - bx1) / ramp;
        if (u > 0) {
            double s = u >= 1 ? 1 : u * u * (3 - 2 * u);  // smoothstep
            q = rot(q, pivot, -raise * s);                 // y down: a negative angle raises
        }
        return rot(q, mid, turn) + move;
    });
    p.kind = 1;
    p.turn_deg = (raise + std::fabs(turn)) * 180 / kPi;
    return p;
}

// A bar 200 x 30 px turning by `deg` degrees (counter-clockwise on screen) about the middle of
// its left end at (cx, cy).
inline Pair turning_bar(double deg, double cx = 256, double cy = 256) {
    Pair p;
    Poly corners = {{cx, cy - 15}, {cx + 200, cy - 15}, {cx + 200, cy + 15}, {cx, cy + 15}};
    p.c.push_back({MORPH_BOUNDARY, densify(corners, 10), {}});
    p.c.push_back({MORPH_STROKE, {{cx + 30, cy}, {cx + 170, cy}}, {}});
    double a = -deg * kPi / 180;
    apply(p, [&](V q) { return rot(q, {cx, cy}, a); });
    p.kind = 2;
    p.turn_deg = deg;
    return p;
}

inline Pair generate(uint64_t seed) {
    Rng g(seed);
    return seed % 2 == 0 ? swirled_blob(g) : raised_arm(g);
}

// Builds the map of a pair (spacing 0: the default); the status of the first failure.
inline morph_status build(const Pair &p, morph_map **out, double spacing = 0, const morph_allocator *a = nullptr) {
    *out = nullptr;
    Shapes sh;
    if (a) {
        morph_shape_destroy(sh.s);
        morph_shape_destroy(sh.d);
        sh.s = sh.d = nullptr;
        morph_status st = morph_shape_create(a, &sh.s);
        if (st != MORPH_OK) return st;
        st = morph_shape_create(a, &sh.d);
        if (st != MORPH_OK) return st;
    }
    for (const Con &c : p.c)
        for (int side = 0; side < 2; ++side) {
            std::vector<double> xy;
            for (V v : side ? c.dst : c.src) xy.push_back(v.x), xy.push_back(v.y);
            morph_status st = morph_shape_add(side ? sh.d : sh.s, c.kind, xy.data(), (int)xy.size() / 2, nullptr, nullptr);
            if (st != MORPH_OK) return st;
        }
    morph_map_options o{};
    o.spacing = spacing;
    o.allocator = a;
    return morph_map_build(sh.s, sh.d, &o, out, nullptr);
}

// The dense source triangles of a map.
inline std::vector<int> dense_triangles(const morph_map *m) {
    morph_map_info info;
    morph_map_get_info(m, &info);
    std::vector<int> tri(3 * (size_t)info.num_dense_triangles[MORPH_SRC]);
    morph_map_copy_dense(m, MORPH_SRC, nullptr, tri.data(), nullptr, nullptr);
    return tri;
}

// Triangles of `tri` inverted or flat at positions xy (the exact orientation test).
inline int inverted(const std::vector<int> &tri, const std::vector<double> &xy) {
    int n = 0;
    for (size_t k = 0; k + 2 < tri.size(); k += 3) {
        V a{xy[2 * tri[k]], xy[2 * tri[k] + 1]}, b{xy[2 * tri[k + 1]], xy[2 * tri[k + 1] + 1]},
            c{xy[2 * tri[k + 2]], xy[2 * tri[k + 2] + 1]};
        n += orient(a, b, c) <= 0;
    }
    return n;
}

}  // namespace path_pairs
