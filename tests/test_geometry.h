// Small helpers the test programs share: a 2D point with its arithmetic, the exact orientation
// through the library, distance to a segment, circle polygons, and owning handles for shapes and
// maps, a test shape with every kind of feature. Everything is inline: any test file may include it.
#pragma once

#include "morph.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace test_geometry {

const double kPi = 3.14159265358979323846;

struct V {
    double x, y;
};
inline V operator+(V a, V b) { return {a.x + b.x, a.y + b.y}; }
inline V operator-(V a, V b) { return {a.x - b.x, a.y - b.y}; }
inline V operator*(double s, V a) { return {s * a.x, s * a.y}; }
inline bool operator==(V a, V b) { return a.x == b.x && a.y == b.y; }
inline double dot(V a, V b) { return a.x * b.x + a.y * b.y; }
inline double cross(V a, V b) { return a.x * b.y - a.y * b.x; }
inline double len(V a) { return std::sqrt(dot(a, a)); }
inline double dist(V a, V b) { return len(a - b); }

inline int orient(V a, V b, V c) {
    const double pa[2] = {a.x, a.y}, pb[2] = {b.x, b.y}, pc[2] = {c.x, c.y};
    return morph_orient2d(pa, pb, pc);
}

// Distance from p to segment ab and the parameter of the closest point.
inline double seg_dist(V p, V a, V b, double *tpar = nullptr) {
    V d = b - a;
    double l2 = dot(d, d);
    double t = l2 > 0 ? dot(p - a, d) / l2 : 0.0;
    t = std::max(0.0, std::min(1.0, t));
    if (tpar) *tpar = t;
    return dist(p, a + t * d);
}

using Poly = std::vector<V>;

inline Poly circle_poly(V c, double r, int n, double phase = 0) {
    Poly p;
    for (int i = 0; i < n; ++i) {
        double a = phase + 2 * kPi * i / n;
        p.push_back({c.x + r * std::cos(a), c.y + r * std::sin(a)});
    }
    return p;
}

// A blob with two strokes, a point and a loop; the target side turned by 0.1 rad and deformed,
// its strokes, point and loop not turned. True when every constraint was added.
inline bool add_feature_blob(morph_shape *s, bool target, double cx, double cy, double R) {
    std::vector<double> b;
    for (int i = 0; i < 48; ++i) {
        double a = 2 * kPi * i / 48;
        double r = R * (1 + 0.12 * std::sin(3 * a) + (target ? 0.08 * std::cos(5 * a) : 0.05 * std::cos(2 * a)));
        b.push_back(cx + r * std::cos(a + (target ? 0.1 : 0)));
        b.push_back(cy + r * std::sin(a + (target ? 0.1 : 0)));
    }
    double k = R / 100;
    double st1[] = {cx - 50 * k, cy - 20 * k, cx, cy - (target ? 35 : 30) * k, cx + 50 * k, cy - 20 * k};
    double st2[] = {cx - 30 * k, cy + 40 * k, cx + (target ? 35 : 30) * k, cy + (target ? 30 : 40) * k};
    double pt[] = {cx + (target ? 12 : 10) * k, cy + (target ? 8 : 10) * k};
    std::vector<double> loop;
    for (int i = 0; i < 6; ++i) {
        double a = 2 * kPi * i / 6;
        loop.push_back(cx - 40 * k + 12 * k * std::cos(a) * (target ? 1.2 : 1));
        loop.push_back(cy + 8 * k + 12 * k * std::sin(a));
    }
    return morph_shape_add(s, MORPH_BOUNDARY, b.data(), 48, nullptr, nullptr) == MORPH_OK &&
           morph_shape_add(s, MORPH_STROKE, st1, 3, nullptr, nullptr) == MORPH_OK &&
           morph_shape_add(s, MORPH_STROKE, st2, 2, nullptr, nullptr) == MORPH_OK &&
           morph_shape_add(s, MORPH_POINT, pt, 1, nullptr, nullptr) == MORPH_OK &&
           morph_shape_add(s, MORPH_LOOP, loop.data(), 6, nullptr, nullptr) == MORPH_OK;
}

struct Shapes {
    morph_shape *s = nullptr, *d = nullptr;
    Shapes() {
        morph_shape_create(nullptr, &s);
        morph_shape_create(nullptr, &d);
    }
    ~Shapes() {
        morph_shape_destroy(s);
        morph_shape_destroy(d);
    }
    Shapes(const Shapes &) = delete;
    Shapes &operator=(const Shapes &) = delete;
};

struct MapH {
    morph_map *m = nullptr;
    MapH() = default;
    ~MapH() { morph_map_destroy(m); }
    MapH(const MapH &) = delete;
    MapH &operator=(const MapH &) = delete;
};

}  // namespace test_geometry
