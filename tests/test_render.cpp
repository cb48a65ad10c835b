// Tests of rendering (issue 4): morph frames, deformations, coverage, row splits and threads,
// mesh export against a reference rasterizer written here, and the checks of image views.
#include "doctest.h"

#include "morph.h"
#include "test_geometry.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

namespace {

using namespace test_geometry;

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

struct Con {
    morph_kind kind = MORPH_BOUNDARY;
    Poly src, dst;
    morph_constraint_options opt{};
};

struct Pair {
    std::vector<Con> c;
    Con &add(morph_kind k, const Poly &p) {
        Con x;
        x.kind = k;
        x.src = p;
        x.dst = p;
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

struct Sim {
    double a, b, tx, ty;
    static Sim make(V centre, double deg, double scale, V shift) {
        Sim s;
        double th = deg * kPi / 180;
        s.a = scale * std::cos(th);
        s.b = scale * std::sin(th);
        s.tx = centre.x - (s.a * centre.x - s.b * centre.y) + shift.x;
        s.ty = centre.y - (s.b * centre.x + s.a * centre.y) + shift.y;
        return s;
    }
    V operator()(V p) const { return {a * p.x - b * p.y + tx, b * p.x + a * p.y + ty}; }
    V inv(V q) const {
        double d = a * a + b * b;
        V r{q.x - tx, q.y - ty};
        return {(a * r.x + b * r.y) / d, (-b * r.x + a * r.y) / d};
    }
};

morph_status build(const Pair &p, const morph_map_options *o, MapH &out) {
    morph_shape *s = nullptr, *d = nullptr;
    REQUIRE(morph_shape_create(nullptr, &s) == MORPH_OK);
    REQUIRE(morph_shape_create(nullptr, &d) == MORPH_OK);
    for (const Con &c : p.c)
        for (int side = 0; side < 2; ++side) {
            const Poly &P = side ? c.dst : c.src;
            std::vector<double> xy;
            for (V v : P) xy.push_back(v.x), xy.push_back(v.y);
            REQUIRE(morph_shape_add(side ? d : s, c.kind, xy.data(), (int)P.size(), &c.opt, nullptr) == MORPH_OK);
        }
    morph_diagnostic diag;
    std::memset(&diag, 0, sizeof diag);
    morph_status st = morph_map_build(s, d, o, &out.m, &diag);
    morph_shape_destroy(s);
    morph_shape_destroy(d);
    INFO("build: " << std::string(morph_status_string(st)) << ": " << diag.message);
    CHECK(st == MORPH_OK);
    return st;
}

// Inside the shape of one side (boundaries and holes, even-odd), and at least `margin` from
// every outline.
struct Region {
    std::vector<Poly> outlines;  // boundaries and holes
    bool inside(V p) const {
        int cross_count = 0;
        for (const Poly &P : outlines)
            for (size_t i = 0; i < P.size(); ++i) {
                V a = P[i], b = P[(i + 1) % P.size()];
                if ((a.y > p.y) != (b.y > p.y)) {
                    double x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                    if (x > p.x) ++cross_count;
                }
            }
        return cross_count % 2 == 1;
    }
    double edge_dist(V p) const {
        double d = 1e300;
        for (const Poly &P : outlines)
            for (size_t i = 0; i < P.size(); ++i) d = std::min(d, seg_dist(p, P[i], P[(i + 1) % P.size()]));
        return d;
    }
    // 1 inside by margin, -1 outside by margin, 0 in the band
    int classify(V p, double margin) const {
        if (edge_dist(p) < margin) return 0;
        return inside(p) ? 1 : -1;
    }
};

// classify() at every pixel centre of a W x H image, computed once.
struct ClassGrid {
    int w, h;
    std::vector<signed char> c;
    ClassGrid(const Region &r, double margin, int W, int H) : w(W), h(H), c((size_t)W * H) {
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) c[(size_t)y * W + x] = (signed char)r.classify({x + 0.5, y + 0.5}, margin);
    }
    int operator()(int x, int y) const { return c[(size_t)y * w + x]; }
};

Region region_of(const Pair &p, bool dst) {
    Region r;
    for (const Con &c : p.c)
        if (c.kind == MORPH_BOUNDARY || c.kind == MORPH_HOLE) r.outlines.push_back(dst ? c.dst : c.src);
    return r;
}

// An image with guard bytes before and after it and in the padding of every row.
struct Img {
    static constexpr int G = 64;
    static constexpr unsigned char kGuard = 0xA5;
    int w = 0, h = 0, c = 0, stride = 0;
    std::vector<unsigned char> buf;
    Img() = default;
    Img(int w_, int h_, int c_, int pad = 0, unsigned char fill = 0) : w(w_), h(h_), c(c_), stride(w_ * c_ + pad) {
        buf.assign((size_t)G + (size_t)stride * h + G, kGuard);
        for (int y = 0; y < h; ++y) std::memset(row(y), fill, (size_t)w * c);
    }
    unsigned char *row(int y) { return buf.data() + G + (size_t)y * stride; }
    const unsigned char *row(int y) const { return buf.data() + G + (size_t)y * stride; }
    unsigned char *px(int x, int y) { return row(y) + (size_t)x * c; }
    const unsigned char *px(int x, int y) const { return row(y) + (size_t)x * c; }
    morph_image view() { return {buf.data() + G, w, h, stride, c}; }
    bool guards_ok() const {
        for (int i = 0; i < G; ++i)
            if (buf[i] != kGuard || buf[buf.size() - 1 - i] != kGuard) return false;
        for (int y = 0; y < h; ++y)
            for (int i = w * c; i < stride; ++i)
                if (row(y)[i] != kGuard) return false;
        return true;
    }
    bool same_pixels(const Img &o) const {
        for (int y = 0; y < h; ++y)
            if (std::memcmp(row(y), o.row(y), (size_t)w * c) != 0) return false;
        return true;
    }
};

// A smooth procedural texture: a few sinusoids per channel, kept inside [lo, hi].
Img texture(int w, int h, int c, int seed, double lo = 20, double hi = 235, int pad = 0) {
    Img im(w, h, c, pad);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int k = 0; k < c; ++k) {
                if (k == 3) {
                    im.px(x, y)[k] = 255;
                    continue;
                }
                double s = seed * 1.7 + k * 2.3;
                double v = 0.5 + 0.22 * std::sin((x * std::cos(s) + y * std::sin(s)) * 2 * kPi / 61 + s) +
                           0.15 * std::sin((x * std::cos(s + 2) + y * std::sin(s + 2)) * 2 * kPi / 43 + 2 * s) +
                           0.1 * std::sin((x * std::cos(s + 4) - y * std::sin(s + 1)) * 2 * kPi / 89 + 0.3);
                v = lo + (hi - lo) * std::max(0.0, std::min(1.0, v));
                im.px(x, y)[k] = (unsigned char)std::lround(v);
            }
    return im;
}

// Bilinear sample with clamped edges, pixel centres at +0.5.
double bilinear(const Img &im, double x, double y, int ch) {
    double u = x - 0.5, v = y - 0.5;
    int i0 = (int)std::floor(u), j0 = (int)std::floor(v);
    double fx = u - i0, fy = v - j0;
    auto at = [&](int i, int j) {
        i = std::max(0, std::min(im.w - 1, i));
        j = std::max(0, std::min(im.h - 1, j));
        return (double)im.px(i, j)[ch];
    };
    return (1 - fy) * ((1 - fx) * at(i0, j0) + fx * at(i0 + 1, j0)) + fy * ((1 - fx) * at(i0, j0 + 1) + fx * at(i0 + 1, j0 + 1));
}

V centre(int x, int y) { return {x + 0.5, y + 0.5}; }

// Area of the pixel square (x, y) inside a convex polygon: the square clipped by each edge.
double square_coverage(const Poly &convex, int x, int y) {
    Poly q = {{(double)x, (double)y}, {x + 1.0, (double)y}, {x + 1.0, y + 1.0}, {(double)x, y + 1.0}};
    double area = 0;
    for (size_t i = 0; i < convex.size(); ++i) area += cross(convex[i], convex[(i + 1) % convex.size()]);
    double s = area > 0 ? 1 : -1;
    for (size_t i = 0; i < convex.size() && !q.empty(); ++i) {
        V a = convex[i], b = convex[(i + 1) % convex.size()];
        auto side = [&](V p) { return s * cross(b - a, p - a); };
        Poly r;
        for (size_t j = 0; j < q.size(); ++j) {
            V p = q[j], n = q[(j + 1) % q.size()];
            double sp = side(p), sn = side(n);
            if (sp >= 0) r.push_back(p);
            if ((sp >= 0) != (sn >= 0)) r.push_back(p + (sp / (sp - sn)) * (n - p));
        }
        q = r;
    }
    double c = 0;
    for (size_t i = 0; i < q.size(); ++i) c += cross(q[i], q[(i + 1) % q.size()]);
    return std::fabs(c) / 2;
}

morph_render_options ropts(double t, double w, morph_background bg = MORPH_BG_TRANSPARENT) {
    morph_render_options o;
    std::memset(&o, 0, sizeof o);
    o.t = t;
    o.w = w;
    o.background = bg;
    return o;
}

// Pixels (x, y) with the given class that differ between a and b (channel-wise, first
// `channels` channels), with the first one described.
struct Diff {
    int n = 0, max = 0;
    std::string first;
};

Diff compare(const Img &a, const Img &b, int channels, const std::function<bool(int, int)> &where) {
    Diff d;
    for (int y = 0; y < a.h; ++y)
        for (int x = 0; x < a.w; ++x) {
            if (!where(x, y)) continue;
            int m = 0;
            for (int k = 0; k < channels; ++k) m = std::max(m, std::abs((int)a.px(x, y)[k] - (int)b.px(x, y)[k]));
            if (m) {
                if (!d.n) {
                    char s[160];
                    std::snprintf(s, sizeof s, "pixel (%d, %d): %d %d %d vs %d %d %d", x, y, a.px(x, y)[0],
                                  channels > 1 ? a.px(x, y)[1] : 0, channels > 2 ? a.px(x, y)[2] : 0, b.px(x, y)[0],
                                  channels > 1 ? b.px(x, y)[1] : 0, channels > 2 ? b.px(x, y)[2] : 0);
                    d.first = s;
                }
                d.n++;
                d.max = std::max(d.max, m);
            }
        }
    return d;
}

Pair blob_pair(const std::function<V(V)> &f, bool exact = false) {
    Pair p;
    Con &b = p.add(MORPH_BOUNDARY, blob({128, 128}, 70, 72));
    b.opt.exact = exact;
    p.add(MORPH_STROKE, {{100, 120}, {128, 110}, {150, 125}});
    p.add(MORPH_POINT, {{130, 150}});
    return apply(p, f);
}

// The whole image rectangle as the boundary, with features moving inside. With `crossing`,
// two points' straight paths meet at t = 0.5, so the intermediate mesh must fold there.
Pair frame_pair(int W, int H, bool crossing) {
    Pair p;
    p.add(MORPH_BOUNDARY, {{0, 0}, {(double)W, 0}, {(double)W, (double)H}, {0, (double)H}});
    p.add(MORPH_POINT, {{100, 100}});
    p.add(MORPH_POINT, {{100, 156}});
    p.add(MORPH_STROKE, {{60, 200}, {120, 215}, {190, 205}});
    if (crossing) {
        p.c[1].dst = {{156, 156}};
        p.c[2].dst = {{156, 100}};
    } else {
        p.c[1].dst = {{140, 90}};
        p.c[2].dst = {{110, 150}};
    }
    p.c[3].dst = {{70, 210}, {125, 200}, {195, 215}};
    return p;
}

bool is_one_of(morph_status s, std::initializer_list<morph_status> l) { return std::find(l.begin(), l.end(), s) != l.end(); }

double psnr(double mse) { return mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : 99; }

}  // namespace

// ==========================================================================================

TEST_CASE("render: an identity map reproduces the images exactly inside the shape") {
    for (int exact = 0; exact < 2; ++exact) {
        CAPTURE(exact);
        Pair p = blob_pair([](V v) { return v; }, exact);
        MapH m;
        REQUIRE(build(p, nullptr, m) == MORPH_OK);
        double margin = exact ? 0.75 : 1.5;  // a pixel's whole square is inside past sqrt(2)/2
        ClassGrid R(region_of(p, false), margin, 256, 256);
        Img A = texture(256, 256, 3, 1), B = texture(256, 256, 3, 2);
        for (int oc : {3, 4}) {
            for (int q = 0; q < 2; ++q) {
                const double tw[][2] = {{0, 0}, {1, 1}, {0.5, 0}, {0.5, 1}};
                for (auto &v : tw) {
                    CAPTURE(oc);
                    CAPTURE(q);
                    CAPTURE(v[0]);
                    CAPTURE(v[1]);
                    Img out(256, 256, oc, 3, 7);
                    morph_image a = A.view(), b = B.view(), o = out.view();
                    morph_render_options ro = ropts(v[0], v[1]);
                    ro.quality = (morph_quality)q;
                    REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
                    CHECK(out.guards_ok());
                    const Img &ref = v[1] == 0 ? A : B;
                    Diff d = compare(out, ref, 3, [&](int x, int y) { return R(x, y) == 1; });
                    INFO(d.first);
                    CHECK_MESSAGE(d.n == 0, d.n << " pixels differ inside the shape, by up to " << d.max);
                    if (oc == 4) {
                        int not_opaque = 0, outside_not_clear = 0;
                        for (int y = 0; y < 256; ++y)
                            for (int x = 0; x < 256; ++x) {
                                int c = R(x, y);
                                if (c == 1 && out.px(x, y)[3] != 255) ++not_opaque;
                                if (c == -1 && (out.px(x, y)[0] | out.px(x, y)[1] | out.px(x, y)[2] | out.px(x, y)[3]))
                                    ++outside_not_clear;
                            }
                        CHECK(not_opaque == 0);
                        CHECK_MESSAGE(outside_not_clear == 0, "transparent background not zero outside the shape");
                    }
                }
            }
        }
    }
}

TEST_CASE("render: t = w = 0 gives the source in its shape, t = w = 1 the target in its shape") {
    Sim s = Sim::make({128, 128}, 25, 1.15, {20, 12});
    Pair p = blob_pair(s);
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A = texture(256, 256, 4, 3), B = texture(300, 280, 4, 4);
    Region RS = region_of(p, false), RD = region_of(p, true);
    {
        Img out(256, 256, 4, 0, 9);
        morph_image a = A.view(), b = B.view(), o = out.view();
        morph_render_options ro = ropts(0, 0);
        REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
        Diff d = compare(out, A, 4, [&](int x, int y) { return RS.classify(centre(x, y), 1.5) == 1; });
        INFO(d.first);
        CHECK_MESSAGE(d.n == 0, d.n << " pixels differ from the source inside it, by up to " << d.max);
        Img zero(256, 256, 4, 0, 0);
        Diff z = compare(out, zero, 4, [&](int x, int y) { return RS.classify(centre(x, y), 1.5) == -1; });
        CHECK_MESSAGE(z.n == 0, "outside the source shape not transparent zero: " << z.first);
    }
    {
        Img out(300, 280, 4, 0, 9);
        morph_image a = A.view(), b = B.view(), o = out.view();
        morph_render_options ro = ropts(1, 1);
        REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
        Diff d = compare(out, B, 4, [&](int x, int y) { return RD.classify(centre(x, y), 1.5) == 1; });
        INFO(d.first);
        CHECK_MESSAGE(d.n == 0, d.n << " pixels differ from the target inside it, by up to " << d.max);
    }
}

TEST_CASE("render: backgrounds outside the shape") {
    Pair p = blob_pair(Sim::make({128, 128}, 10, 0.9, {5, 0}));
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A = texture(256, 256, 3, 5), B = texture(256, 256, 3, 6), bg = texture(256, 256, 4, 7);
    Region R0 = region_of(p, false), R1 = region_of(p, true);
    auto far_outside = [&](int x, int y) {
        return R0.classify(centre(x, y), 3) == -1 && R1.classify(centre(x, y), 3) == -1;
    };
    morph_image a = A.view(), b = B.view(), g = bg.view();
    {
        Img out(256, 256, 4, 0, 1);
        morph_image o = out.view();
        morph_render_options ro = ropts(0.5, 0.5, MORPH_BG_COLOR);
        ro.color[0] = 11, ro.color[1] = 22, ro.color[2] = 33, ro.color[3] = 44;
        REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (far_outside(x, y)) {
                    const unsigned char *q = out.px(x, y);
                    bad += q[0] != 11 || q[1] != 22 || q[2] != 33 || q[3] != 44;
                }
        CHECK_MESSAGE(bad == 0, "colour background wrong at " << bad << " pixels");
    }
    {
        Img out(256, 256, 4, 0, 1);
        morph_image o = out.view();
        morph_render_options ro = ropts(0.5, 0.5, MORPH_BG_IMAGE);
        ro.background_image = &g;
        REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
        Diff d = compare(out, bg, 4, far_outside);
        CHECK_MESSAGE(d.n == 0, "image background wrong: " << d.first);
    }
    {
        Img out(256, 256, 3, 0, 1);
        morph_image o = out.view();
        morph_render_options ro = ropts(0.3, 0.25, MORPH_BG_DISSOLVE);
        REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (far_outside(x, y))
                    for (int k = 0; k < 3; ++k) {
                        double e = 0.25 * B.px(x, y)[k] + 0.75 * A.px(x, y)[k];
                        bad += std::fabs(out.px(x, y)[k] - e) > 1.0;
                    }
        CHECK_MESSAGE(bad == 0, "dissolve background wrong at " << bad << " samples");
    }
    {
        Img out(256, 256, 4, 0, 77);
        morph_image o = out.view();
        morph_render_options ro = ropts(0.5, 0.5, MORPH_BG_KEEP);
        REQUIRE(morph_render_frame(m.m, &a, &b, &o, &ro) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (far_outside(x, y))
                    for (int k = 0; k < 4; ++k) bad += out.px(x, y)[k] != 77;
        CHECK_MESSAGE(bad == 0, "kept background changed at " << bad << " samples");
    }
}

namespace {

// The library's frame against a reference drawn from the exported (dense) mesh: barycentric uv
// on each exported triangle, bilinear samples of both images, mixed at w. Pixels within 2 px of
// the export's outline are left out; over2 counts channels more than 2 levels off.
struct ExportCompare {
    int compared = 0, over2 = 0, max_diff = 0;
    std::string first;
};

ExportCompare frame_against_export(const morph_map *map, double t, double w, Img &A, Img &B, int OW, int OH) {
    const int SW = A.w, SH = A.h, DW = B.w, DH = B.h;
    ExportCompare r;
    int nv = -1, nt = -1;
    REQUIRE(morph_mesh_export_size(map, &nv, &nt) == MORPH_OK);
    std::vector<float> pos(2 * nv), us(2 * nv), ud(2 * nv);
    std::vector<uint32_t> idx(3 * nt);
    REQUIRE(morph_mesh_export(map, t, SW, SH, DW, DH, pos.data(), us.data(), ud.data(), nv, idx.data(), nt) == MORPH_OK);
    int bad_idx = 0;
    for (uint32_t i : idx) bad_idx += i >= (uint32_t)nv;
    REQUIRE(bad_idx == 0);
    // reference: barycentric interpolation of both uv sets, bilinear samples, mix at w
    std::vector<double> ref((size_t)OW * OH * 3, -1);
    std::vector<int> hits((size_t)OW * OH, 0);
    auto P = [&](uint32_t i) { return V{pos[2 * i], pos[2 * i + 1]}; };
    for (int k = 0; k < nt; ++k) {
        uint32_t i0 = idx[3 * k], i1 = idx[3 * k + 1], i2 = idx[3 * k + 2];
        V a0 = P(i0), a1 = P(i1), a2 = P(i2);
        double area = cross(a1 - a0, a2 - a0);
        if (area == 0) continue;
        int x0 = std::max(0, (int)std::floor(std::min({a0.x, a1.x, a2.x}))),
            x1 = std::min(OW - 1, (int)std::ceil(std::max({a0.x, a1.x, a2.x})));
        int y0 = std::max(0, (int)std::floor(std::min({a0.y, a1.y, a2.y}))),
            y1 = std::min(OH - 1, (int)std::ceil(std::max({a0.y, a1.y, a2.y})));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                V c = centre(x, y);
                double l0 = cross(a1 - c, a2 - c) / area, l1 = cross(a2 - c, a0 - c) / area, l2 = 1 - l0 - l1;
                if (l0 < -1e-9 || l1 < -1e-9 || l2 < -1e-9) continue;
                V ps{(l0 * us[2 * i0] + l1 * us[2 * i1] + l2 * us[2 * i2]) * SW,
                     (l0 * us[2 * i0 + 1] + l1 * us[2 * i1 + 1] + l2 * us[2 * i2 + 1]) * SH};
                V pd{(l0 * ud[2 * i0] + l1 * ud[2 * i1] + l2 * ud[2 * i2]) * DW,
                     (l0 * ud[2 * i0 + 1] + l1 * ud[2 * i1 + 1] + l2 * ud[2 * i2 + 1]) * DH};
                size_t o = (size_t)y * OW + x;
                hits[o]++;
                for (int ch = 0; ch < 3; ++ch)
                    ref[3 * o + ch] = w * bilinear(B, pd.x, pd.y, ch) + (1 - w) * bilinear(A, ps.x, ps.y, ch);
            }
    }
    // the outline of the exported mesh: edges of one triangle
    std::vector<std::pair<uint64_t, int>> edges;
    for (int k = 0; k < nt; ++k)
        for (int j = 0; j < 3; ++j) {
            uint64_t u = idx[3 * k + j], v = idx[3 * k + (j + 1) % 3];
            edges.push_back({std::min(u, v) << 32 | std::max(u, v), 1});
        }
    std::sort(edges.begin(), edges.end());
    std::vector<std::pair<V, V>> outline;
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].first == edges[i].first) ++j;
        if (j - i == 1) outline.push_back({P((uint32_t)(edges[i].first >> 32)), P((uint32_t)(edges[i].first & 0xffffffffu))});
        i = j;
    }
    Img out(OW, OH, 3, 0, 0);
    morph_image o = out.view();
    morph_image a = A.view(), b = B.view();
    morph_render_options ro = ropts(t, w);
    REQUIRE(morph_render_frame(map, &a, &b, &o, &ro) == MORPH_OK);
    for (int y = 0; y < OH; ++y)
        for (int x = 0; x < OW; ++x) {
            size_t i = (size_t)y * OW + x;
            if (!hits[i]) continue;
            V c = centre(x, y);
            bool near_outline = false;
            for (auto &e : outline)
                if (seg_dist(c, e.first, e.second) < 2) {
                    near_outline = true;
                    break;
                }
            if (near_outline) continue;
            ++r.compared;
            for (int ch = 0; ch < 3; ++ch) {
                int d = (int)std::ceil(std::fabs(out.px(x, y)[ch] - ref[3 * i + ch]) - 0.5);
                r.max_diff = std::max(r.max_diff, d);
                if (d > 2 && !r.over2++)
                    r.first = "pixel " + std::to_string(x) + "," + std::to_string(y) + " channel " + std::to_string(ch) +
                              ": library " + std::to_string(out.px(x, y)[ch]) + ", reference " + std::to_string(ref[3 * i + ch]);
            }
        }
    return r;
}

}  // namespace

namespace {

// Renders a whole-image map at several t with the output's alpha at 0 beforehand and
// MORPH_BG_KEEP: a pixel missed (a crack) stays transparent, one blended twice at a shared edge
// or covered partly gets an alpha below 255.
void check_every_pixel_once(const morph_map *map, int W, int H) {
    Img A = texture(W, H, 4, 8), B = texture(W, H, 4, 9);
    morph_image a = A.view(), b = B.view();
    const double ts[] = {0, 0.25, 0.5, 0.75, 1};
    for (double t : ts) {
        for (int aa = 0; aa < 2; ++aa) {
            CAPTURE(t);
            CAPTURE(aa);
            Img out(W, H, 4, 4, 0);  // alpha 0 everywhere: a pixel left alone stays transparent
            morph_image o = out.view();
            morph_render_options ro = ropts(t, t, MORPH_BG_KEEP);
            ro.no_antialias = aa;
            REQUIRE(morph_render_frame(map, &a, &b, &o, &ro) == MORPH_OK);
            CHECK(out.guards_ok());
            int not_opaque = 0;
            std::string first;
            for (int y = 0; y < H; ++y)
                for (int x = 0; x < W; ++x)
                    if (out.px(x, y)[3] != 255) {
                        if (!not_opaque++) first = std::to_string(x) + "," + std::to_string(y) + " alpha " +
                                                   std::to_string(out.px(x, y)[3]);
                    }
            CHECK_MESSAGE(not_opaque == 0, not_opaque << " pixels not written exactly once with full coverage, first " << first);
            if (t == 0 || t == 1) {
                Diff d = compare(out, t == 0 ? A : B, 4, [](int, int) { return true; });
                CHECK_MESSAGE(d.n == 0, "whole-image morph at t = w = " << t << " differs from the image: " << d.first);
            }
        }
    }
}

}  // namespace

TEST_CASE("render: a map covering the whole image writes every pixel") {
    Pair p = frame_pair(256, 256, false);
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    check_every_pixel_once(m.m, 256, 256);
}

// The crossing points fold the copied connectivity; the untangler (repair L3) makes the map.
TEST_CASE("render: a folded intermediate frame still writes every pixel") {
    Pair p = frame_pair(256, 256, true);
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    int inverted_mid = morph_map_inverted_at(m.m, 0.5);
    MESSAGE("crossing points: inverted intermediate triangles at t = 0.5: " << inverted_mid);
    // the two points meet at t = 0.5, so the intermediate mesh cannot be an embedding there
    CHECK(inverted_mid > 0);
    check_every_pixel_once(m.m, 256, 256);
}

// A frame draws a triangular patch that is one affine map as its coarse triangle, and a seam it
// shares with a patch drawn dense (a loop's interior, a patch that L3 reshaped) by that seam's
// dense vertices. The frame must still write every pixel once (a whole-image map, so no pixel is
// outside) and sample what the dense mesh gives.
TEST_CASE("render: affine patches drawn as coarse triangles tile the frame and sample what the dense mesh does") {
    const int W = 256, H = 256;
    auto ring = [](V c, double r, int n, double ph) {
        Poly p;
        for (int i = 0; i < n; ++i) p.push_back({c.x + r * std::cos(2 * kPi * i / n + ph), c.y + r * std::sin(2 * kPi * i / n + ph)});
        return p;
    };
    auto warp = [](V v) { return V{v.x + 6 * std::sin(v.y / 40), v.y + 5 * std::cos(v.x / 35)}; };
    for (int crossing = 0; crossing < 2; ++crossing)
        for (int mode = 0; mode < 2; ++mode) {
            CAPTURE(crossing);
            CAPTURE(mode);
            Pair p;
            p.add(MORPH_BOUNDARY, {{0, 0}, {(double)W, 0}, {(double)W, (double)H}, {0, (double)H}});
            p.add(MORPH_LOOP, ring({70, 80}, 30, 9, 0.1));
            p.add(MORPH_LOOP, ring({180, 170}, 22, 24, 0.0));
            p.add(MORPH_STROKE, {{40, 200}, {100, 215}, {140, 200}});
            p.add(MORPH_POINT, {{120, 120}});
            p.add(MORPH_POINT, {{120, 160}});
            for (size_t i = 1; i < p.c.size(); ++i) {
                p.c[i].dst.clear();
                for (V v : p.c[i].src) p.c[i].dst.push_back(warp(v));
            }
            if (crossing) std::swap(p.c[4].dst, p.c[5].dst); // two points trade places: L3 reshapes patches
            morph_map_options o{};
            o.mode = mode ? MORPH_MAP_DISK : MORPH_MAP_DIRECT;
            o.spacing = 16; /* a whole number of steps along each side: the image corners are samples */
            o.max_area = 20;
            MapH m;
            REQUIRE(build(p, &o, m) == MORPH_OK);
            morph_map_info info{};
            REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
            MESSAGE("frame triangles " << info.num_frame_triangles << " of " << info.num_dense_triangles[0] << " dense, L3 "
                                       << info.repaired_by_layer[3] << ", disk " << mode);
            CHECK(info.num_frame_triangles > 0);
            CHECK(info.num_frame_triangles <= info.num_dense_triangles[0]);
            if (!mode && !crossing) CHECK(info.num_frame_triangles * 3 < info.num_dense_triangles[0]); // most patches: one triangle
            if (crossing) CHECK(info.repaired_by_layer[3] > 0);
            check_every_pixel_once(m.m, W, H);
            Img A = texture(W, H, 3, 30), B = texture(W, H, 3, 31);
            for (double t : {0.0, 0.4, 1.0}) {
                CAPTURE(t);
                // where the intermediate mesh folds (the points meet), which triangle keeps a pixel
                // is a choice, and the reference's differs
                if (morph_map_inverted_at(m.m, t) > 0) continue;
                ExportCompare c = frame_against_export(m.m, t, 0.6, A, B, W, H);
                INFO(c.first);
                CHECK(c.compared > 20000);
                CHECK(c.over2 == 0);
            }
        }
}

TEST_CASE("render: exact coverage of the outline, premultiplied alpha, no fringes") {
    // an axis-aligned rectangle with fractional corners: the coverage of each pixel is a product
    Pair p;
    Con &b = p.add(MORPH_BOUNDARY, {{50.25, 60.5}, {150.75, 60.5}, {150.75, 170.25}, {50.25, 170.25}});
    b.opt.exact = 1;
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A(256, 256, 3, 0, 0);
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) A.px(x, y)[0] = 200, A.px(x, y)[1] = 100, A.px(x, y)[2] = 50;
    morph_image a = A.view();
    auto cover = [](double lo, double hi, int i) { return std::max(0.0, std::min(hi, i + 1.0) - std::max(lo, (double)i)); };
    {
        Img out(256, 256, 4, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(0, 0);
        REQUIRE(morph_render_frame(m.m, &a, &a, &o, &ro) == MORPH_OK);
        int bad_alpha = 0, fringe = 0;
        std::string first;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                double c = cover(50.25, 150.75, x) * cover(60.5, 170.25, y);
                const unsigned char *q = out.px(x, y);
                if (std::fabs(q[3] - 255 * c) > 1.0) {
                    if (!bad_alpha++) first = "pixel " + std::to_string(x) + "," + std::to_string(y) + " alpha " +
                                              std::to_string(q[3]) + " for coverage " + std::to_string(c);
                }
                if (q[3] >= 32 && (std::abs(q[0] - 200) > 3 || std::abs(q[1] - 100) > 3 || std::abs(q[2] - 50) > 3)) ++fringe;
            }
        INFO(first);
        CHECK_MESSAGE(bad_alpha == 0, bad_alpha << " pixels whose alpha is not their exact coverage");
        CHECK_MESSAGE(fringe == 0, fringe << " outline pixels whose colour is darkened or tinted");
    }
    {
        // over a colour: blended by coverage, opaque
        Img out(256, 256, 3, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(0, 0, MORPH_BG_COLOR);
        ro.color[0] = 0, ro.color[1] = 0, ro.color[2] = 255, ro.color[3] = 255;
        REQUIRE(morph_render_frame(m.m, &a, &a, &o, &ro) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                double c = cover(50.25, 150.75, x) * cover(60.5, 170.25, y);
                const unsigned char *q = out.px(x, y);
                double e0 = 200 * c, e1 = 100 * c, e2 = 50 * c + 255 * (1 - c);
                bad += std::fabs(q[0] - e0) > 2 || std::fabs(q[1] - e1) > 2 || std::fabs(q[2] - e2) > 2;
            }
        CHECK_MESSAGE(bad == 0, bad << " pixels not blended over the colour by their coverage");
    }
    {
        // hard outline: exactly the pixels whose centres are inside
        Img out(256, 256, 4, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(0, 0);
        ro.no_antialias = 1;
        REQUIRE(morph_render_frame(m.m, &a, &a, &o, &ro) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                if (y == 60) continue;  // centres on the top edge: the tie rule decides
                bool in = x + 0.5 > 50.25 && x + 0.5 < 150.75 && y + 0.5 > 60.5 && y + 0.5 < 170.25;
                bad += out.px(x, y)[3] != (in ? 255 : 0);
            }
        CHECK_MESSAGE(bad == 0, bad << " pixels wrong with a hard outline");
    }
    {
        // a rotated hexagon: coverage by clipping the pixel square against it
        Poly hex = circle_poly({128.3, 127.7}, 60, 6, 0.3);
        Pair h;
        h.add(MORPH_BOUNDARY, hex).opt.exact = 1;
        MapH mh;
        REQUIRE(build(h, nullptr, mh) == MORPH_OK);
        Img out(256, 256, 4, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(0, 0);
        REQUIRE(morph_render_frame(mh.m, &a, &a, &o, &ro) == MORPH_OK);
        int bad = 0, partial = 0;
        std::string first;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                double c = square_coverage(hex, x, y);
                partial += c > 0 && c < 1;
                if (std::fabs(out.px(x, y)[3] - 255 * c) > 1.0 && !bad++)
                    first = "pixel " + std::to_string(x) + "," + std::to_string(y) + " alpha " +
                            std::to_string(out.px(x, y)[3]) + " for coverage " + std::to_string(c);
            }
        INFO(first);
        CHECK(partial > 300);
        CHECK_MESSAGE(bad == 0, bad << " of " << partial << " outline pixels of a hexagon off their exact coverage");
    }
    {
        // premultiplied resampling: transparent red pixels must not tint their opaque blue neighbours
        Pair s = apply(p, [](V v) { return V{v.x + 0.5, v.y}; });
        MapH ms;
        REQUIRE(build(s, nullptr, ms) == MORPH_OK);
        Img C(256, 256, 4, 0, 0);
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                unsigned char *q = C.px(x, y);
                bool clear = (x / 4) % 2 == 0;
                q[0] = clear ? 255 : 0, q[1] = 0, q[2] = clear ? 0 : 255, q[3] = clear ? 0 : 255;
            }
        morph_image c = C.view();
        Img out(256, 256, 4, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(1, 0);
        REQUIRE(morph_render_frame(ms.m, &c, &c, &o, &ro) == MORPH_OK);
        int tinted = 0, half = 0;
        for (int y = 70; y < 160; ++y)
            for (int x = 60; x < 140; ++x) {
                const unsigned char *q = out.px(x, y);
                if (q[3] >= 16 && q[0] > 8) ++tinted;
                if (q[3] > 100 && q[3] < 155) ++half;
            }
        CHECK_MESSAGE(tinted == 0, tinted << " pixels tinted by the colour of transparent neighbours");
        CHECK(half > 0);  // the half-pixel shift does mix transparent and opaque columns
    }
}

TEST_CASE("render: the high-quality mode averages where the map shrinks") {
    Pair p;
    p.add(MORPH_BOUNDARY, circle_poly({128, 128}, 100, 64));
    const double k = 1 / 3.7;  // not a whole number of source pixels per output pixel, so single samples alias
    p = apply(p, [&](V v) { return V{128 + k * (v.x - 128), 128 + k * (v.y - 128)}; });
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A(256, 256, 1, 0, 0);
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) A.px(x, y)[0] = (x + y) % 2 ? 255 : 0;
    morph_image a = A.view();
    double spread[2];
    for (int q = 0; q < 2; ++q) {
        Img out(256, 256, 1, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(1, 0);
        ro.quality = (morph_quality)q;
        REQUIRE(morph_render_frame(m.m, &a, &a, &o, &ro) == MORPH_OK);
        double worst = 0;
        for (int y = 108; y < 148; ++y)
            for (int x = 108; x < 148; ++x)
                if (dist(centre(x, y), {128, 128}) < 22) worst = std::max(worst, std::fabs(out.px(x, y)[0] - 127.5));
        spread[q] = worst;
    }
    MESSAGE("checkerboard shrunk 3.7x: largest deviation from grey, fast " << spread[0] << ", high " << spread[1]);
    CHECK(spread[1] <= 16);
    CHECK(spread[1] < spread[0]);  // the test itself: single samples do alias here
}

TEST_CASE("render: grey sources expand into RGB and RGBA") {
    Pair p = blob_pair([](V v) { return v; }, true);
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A = texture(256, 256, 1, 10);
    morph_image a = A.view();
    Region R = region_of(p, false);
    for (int oc : {3, 4}) {
        Img out(256, 256, oc, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(0, 0);
        REQUIRE(morph_render_frame(m.m, &a, &a, &o, &ro) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (R.classify(centre(x, y), 0.75) == 1) {
                    const unsigned char *q = out.px(x, y);
                    unsigned char g = A.px(x, y)[0];
                    bad += q[0] != g || q[1] != g || q[2] != g || (oc == 4 && q[3] != 255);
                }
        CHECK_MESSAGE(bad == 0, bad << " pixels not the grey value expanded (out channels " << oc << ")");
    }
}

TEST_CASE("render: sources one pixel wide or high give the same colours as RGB sources") {
    // An opaque RGBA source takes the wide colour paths, an RGB one the generic path: the two
    // must agree pixel for pixel. A source one pixel wide (or high) has no inner neighbourhood
    // at all, which a wide path must notice (fuzzing found one that read past the row).
    Pair p = blob_pair([](V v) { return v; }, true);
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    const int W = 256, H = 256;
    for (int shape = 0; shape < 3; ++shape) {
        int sw = shape == 0 ? 1 : (shape == 1 ? 97 : 2), sh = shape == 1 ? 1 : (shape == 0 ? 113 : 2);
        Img a4 = texture(sw, sh, 4, 3), b4 = texture(sw, sh, 4, 4), a3(sw, sh, 3), b3(sw, sh, 3);
        for (int y = 0; y < sh; ++y)
            for (int x = 0; x < sw; ++x)
                for (int k = 0; k < 3; ++k) {
                    a3.px(x, y)[k] = a4.px(x, y)[k];
                    b3.px(x, y)[k] = b4.px(x, y)[k];
                }
        for (double w : {0.0, 0.5, 1.0}) {
            Img o4(W, H, 4), o3(W, H, 4);
            morph_image ia4 = a4.view(), ib4 = b4.view(), ia3 = a3.view(), ib3 = b3.view(), v4 = o4.view(), v3 = o3.view();
            morph_render_options ro = ropts(0.5, w);
            REQUIRE(morph_render_frame(m.m, &ia4, &ib4, &v4, &ro) == MORPH_OK);
            REQUIRE(morph_render_frame(m.m, &ia3, &ib3, &v3, &ro) == MORPH_OK);
            int differ = 0;
            for (int y = 0; y < H; ++y)
                for (int x = 0; x < W; ++x) differ += std::memcmp(o4.px(x, y), o3.px(x, y), 4) != 0;
            CHECK_MESSAGE(differ == 0, differ << " pixels differ, source " << sw << "x" << sh << ", w = " << w);
        }
    }
}

TEST_SUITE("threads") {
    TEST_CASE("render threads: row splits and thread counts give bit-identical frames") {
        Pair p = blob_pair(Sim::make({128, 128}, 35, 1.2, {8, -6}));
        MapH m;
        REQUIRE(build(p, nullptr, m) == MORPH_OK);
        Img A = texture(256, 256, 4, 11), B = texture(256, 256, 4, 12);
        morph_image a = A.view(), b = B.view();
        for (int q = 0; q < 2; ++q)
            for (int bgi = 0; bgi < 2; ++bgi) {
                CAPTURE(q);
                CAPTURE(bgi);
                morph_render_options ro = ropts(0.37, 0.61, bgi ? MORPH_BG_COLOR : MORPH_BG_TRANSPARENT);
                ro.quality = (morph_quality)q;
                ro.color[0] = 1, ro.color[1] = 2, ro.color[2] = 3, ro.color[3] = 200;
                Img full(256, 256, 4, 4, 99);
                morph_image f = full.view();
                REQUIRE(morph_render_frame(m.m, &a, &b, &f, &ro) == MORPH_OK);
                for (int k : {1, 77, 128, 255}) {
                    CAPTURE(k);
                    Img part(256, 256, 4, 4, 99);
                    morph_image pv = part.view();
                    morph_render_options r1 = ro;
                    r1.row_begin = 0, r1.row_end = k;
                    REQUIRE(morph_render_frame(m.m, &a, &b, &pv, &r1) == MORPH_OK);
                    int touched = 0;
                    for (int y = k; y < 256; ++y)
                        for (int x = 0; x < 256 * 4; ++x) touched += part.row(y)[x] != 99;
                    CHECK_MESSAGE(touched == 0, "rows outside [0, " << k << ") were written");
                    morph_render_options r2 = ro;
                    r2.row_begin = k, r2.row_end = 256;
                    REQUIRE(morph_render_frame(m.m, &a, &b, &pv, &r2) == MORPH_OK);
                    CHECK(part.same_pixels(full));
                    CHECK(part.guards_ok());
                }
                for (int th : {2, 3, 4, 8}) {
                    CAPTURE(th);
                    Img tv(256, 256, 4, 4, 99);
                    morph_image o = tv.view();
                    morph_render_options rt = ro;
                    rt.threads = th;
                    REQUIRE(morph_render_frame(m.m, &a, &b, &o, &rt) == MORPH_OK);
                    CHECK(tv.same_pixels(full));
                    CHECK(tv.guards_ok());
                    // threads inside a row range
                    Img tr(256, 256, 4, 4, 99);
                    morph_image orr = tr.view();
                    rt.row_begin = 0, rt.row_end = 100;
                    REQUIRE(morph_render_frame(m.m, &a, &b, &orr, &rt) == MORPH_OK);
                    rt.row_begin = 100, rt.row_end = 256;
                    REQUIRE(morph_render_frame(m.m, &a, &b, &orr, &rt) == MORPH_OK);
                    CHECK(tr.same_pixels(full));
                }
            }
    }

    TEST_CASE("render threads: deformation with inpainting is the same with threads") {
        Pair p = apply([] {
            Pair q;
            q.add(MORPH_BOUNDARY, blob({100, 128}, 40, 48));
            return q;
        }(), [](V v) { return V{v.x + 50, v.y + 5}; });
        MapH m;
        REQUIRE(build(p, nullptr, m) == MORPH_OK);
        Img A = texture(256, 256, 3, 13);
        morph_image a = A.view();
        Img o1(256, 256, 3, 0, 0), o4(256, 256, 3, 0, 0);
        morph_image v1 = o1.view(), v4 = o4.view();
        morph_render_options ro = ropts(1, 0);
        REQUIRE(morph_render_deform(m.m, &a, &v1, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
        ro.threads = 4;
        REQUIRE(morph_render_deform(m.m, &a, &v4, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
        CHECK(o1.same_pixels(o4));
    }
}

// The SIMD paths (SSE2, and AVX2 and AVX-512 where the CPU has them: the small-triangle raster,
// the colour pass, the rows to the output), each level in turn, must give the plain path's
// integers exactly, for every colour mode, channel count, triangle size, quality and background,
// folded frames and deformations included. On a CPU without a wide path its level is the next
// narrower one.
TEST_CASE("render: every SIMD level gives the plain path's pixels") {
    struct Case {
        const char *name;
        Pair p;
        double spacing;
        int iw, ih; /* the images' size */
    };
    std::vector<Case> cases;
    cases.push_back({"blob, small triangles", blob_pair(Sim::make({128, 128}, 25, 1.1, {6, -4})), 0, 256, 256});
    cases.push_back({"blob, big triangles", blob_pair(Sim::make({128, 128}, -20, 0.9, {-5, 3})), 40, 256, 256});
    cases.push_back({"folding frame", frame_pair(256, 256, true), 0, 256, 256});
    // images smaller than the shape on both sides: taps past every edge, clamped
    cases.push_back({"past the images' edges", blob_pair(Sim::make({128, 128}, 15, 1.3, {12, 8})), 0, 150, 140});
    for (Case &c : cases) {
        CAPTURE(c.name);
        morph_map_options mo{};
        mo.spacing = c.spacing;
        if (c.spacing > 0) mo.max_area = 4 * c.spacing * c.spacing;
        MapH m;
        REQUIRE(build(c.p, &mo, m) == MORPH_OK);
        for (int ch : {4, 3, 1}) {
            Img A = texture(c.iw, c.ih, ch, 21), B = texture(c.iw, c.ih, ch, 22);
            if (ch == 4) // some translucent texels, which the wide path hands to the premultiplying one
                for (int y = 40; y < 90; ++y)
                    for (int x = 60; x < std::min(200, c.iw); ++x) A.px(x, y)[3] = (unsigned char)(120 + (x * 7 + y * 3) % 130);
            morph_image a = A.view(), b = B.view();
            for (double w : {0.0, 0.45, 1.0})
                for (double t : {0.3, 0.5, 1.0})
                    for (int q = 0; q < 2; ++q) {
                        CAPTURE(ch);
                        CAPTURE(w);
                        CAPTURE(t);
                        CAPTURE(q);
                        morph_render_options ro = ropts(t, w, q ? MORPH_BG_COLOR : MORPH_BG_TRANSPARENT);
                        ro.quality = (morph_quality)q;
                        ro.color[0] = 9, ro.color[1] = 80, ro.color[2] = 200, ro.color[3] = 255;
                        Img plain(256, 256, 4, 4, 7);
                        morph_image pl = plain.view();
                        ro.simd = MORPH_SIMD_NONE;
                        REQUIRE(morph_render_frame(m.m, &a, &b, &pl, &ro) == MORPH_OK);
                        for (morph_simd level : {MORPH_SIMD_BEST, MORPH_SIMD_AVX2, MORPH_SIMD_SSE2}) {
                            CAPTURE(level);
                            Img fast(256, 256, 4, 4, 7);
                            morph_image f = fast.view();
                            ro.simd = level;
                            REQUIRE(morph_render_frame(m.m, &a, &b, &f, &ro) == MORPH_OK);
                            Diff d = compare(fast, plain, 4, [](int, int) { return true; });
                            CHECK_MESSAGE(d.n == 0, d.n << " pixels differ, " << d.first);
                            CHECK(fast.guards_ok());
                        }
                    }
            Img e2(c.iw, c.ih, ch, 0, 0);
            morph_image v2 = e2.view();
            morph_render_options ro = ropts(0.8, 0);
            ro.simd = MORPH_SIMD_NONE;
            REQUIRE(morph_render_deform(m.m, &a, &v2, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
            for (morph_simd level : {MORPH_SIMD_BEST, MORPH_SIMD_AVX2, MORPH_SIMD_SSE2}) {
                CAPTURE(level);
                Img e1(c.iw, c.ih, ch, 0, 0);
                morph_image v1 = e1.view();
                ro.simd = level;
                REQUIRE(morph_render_deform(m.m, &a, &v1, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
                Diff d = compare(e1, e2, ch, [](int, int) { return true; });
                CHECK_MESSAGE(d.n == 0, d.n << " pixels of the deformation differ, " << d.first);
            }
        }
    }
}

// Counts the bytes handed out in blocks a workspace keeps (64 KiB and more); called from the
// render's worker threads too.
struct BigCounter {
    std::atomic<size_t> big{0};
    std::atomic<long> live{0};
    static void *alloc(void *u, size_t n) {
        BigCounter *c = static_cast<BigCounter *>(u);
        if (n >= (64u << 10)) c->big += n;
        c->live++;
        return std::malloc(n);
    }
    static void free(void *u, void *p) {
        static_cast<BigCounter *>(u)->live--;
        std::free(p);
    }
    morph_allocator hook() { return {&alloc, &free, this}; }
};

TEST_CASE("render: a workspace gives the same pixels and serves the calls after the first" * doctest::test_suite("threads")) {
    BigCounter counter;
    morph_allocator a = counter.hook();
    morph_map_options mo{};
    mo.spacing = 6;
    mo.max_area = 12;
    mo.allocator = &a;
    MapH m;
    REQUIRE(build(frame_pair(512, 512, false), &mo, m) == MORPH_OK);
    morph_map_info info{};
    REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
    REQUIRE(info.num_dense_vertices[0] > 8000); // the intermediate mesh's arrays are big blocks
    Img A = texture(512, 512, 4, 31), B = texture(512, 512, 4, 32);
    morph_image va = A.view(), vb = B.view();
    // the references, without a workspace
    morph_render_options ro = ropts(0.4, 0.6);
    Img ref1(512, 512, 4, 4, 7), ref2(512, 512, 4, 4, 7), refd(512, 512, 4, 4, 7);
    morph_image r1 = ref1.view(), r2 = ref2.view(), rd = refd.view();
    REQUIRE(morph_render_frame(m.m, &va, &vb, &r1, &ro) == MORPH_OK);
    ro.threads = 2;
    REQUIRE(morph_render_frame(m.m, &va, &vb, &r2, &ro) == MORPH_OK);
    ro.threads = 1;
    REQUIRE(morph_render_deform(m.m, &va, &rd, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);

    morph_workspace *ws = nullptr;
    REQUIRE(morph_workspace_create(&a, &ws) == MORPH_OK);
    ro.workspace = ws;
    auto call = [&](int kind, Img &out) {
        morph_image vo = out.view();
        size_t before = counter.big;
        ro.threads = kind == 1 ? 2 : 1;
        morph_status st = kind == 2 ? morph_render_deform(m.m, &va, &vo, MORPH_FILL_INPAINT, &ro, nullptr)
                                    : morph_render_frame(m.m, &va, &vb, &vo, &ro);
        REQUIRE(st == MORPH_OK);
        CHECK(out.guards_ok());
        return counter.big - before;
    };
    for (int kind = 0; kind < 3; ++kind) {
        CAPTURE(kind);
        size_t big[3];
        for (int round = 0; round < 3; ++round) {
            CAPTURE(round);
            Img out(512, 512, 4, 4, 7);
            big[round] = call(kind, out);
            Diff d = compare(out, kind == 0 ? ref1 : kind == 1 ? ref2 : refd, 4, [](int, int) { return true; });
            CHECK_MESSAGE(d.n == 0, d.n << " pixels differ, " << d.first);
        }
        // what the first call of a kind left in the workspace serves the next ones
        if (kind == 0) CHECK(big[0] > 0);
        CHECK(big[1] == 0);
        CHECK(big[2] == 0);
    }
    // a workspace of another allocator is refused, and nothing is written
    morph_workspace *other = nullptr;
    REQUIRE(morph_workspace_create(nullptr, &other) == MORPH_OK);
    ro.workspace = other;
    Img out(512, 512, 4, 4, 7);
    morph_image vo = out.view();
    CHECK(morph_render_frame(m.m, &va, &vb, &vo, &ro) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_render_deform(m.m, &va, &vo, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_ERR_INVALID_ARGUMENT);
    Img untouched(512, 512, 4, 4, 7);
    CHECK(compare(out, untouched, 4, [](int, int) { return true; }).n == 0);
    morph_workspace_destroy(other);
    morph_workspace_destroy(ws);
    morph_map_destroy(m.m);
    m.m = nullptr;
    CHECK(counter.live == 0);
}

TEST_CASE("render: one workspace shared by builds and renders of maps and images of different sizes" * doctest::test_suite("threads")) {
    // blocks move between builds, frames and deformations of other sizes; a block must never be
    // handed out as bigger than it is (AddressSanitizer watches the tests)
    morph_workspace *ws = nullptr;
    REQUIRE(morph_workspace_create(nullptr, &ws) == MORPH_OK);
    struct Job {
        int size;
        double spacing;
    };
    const Job jobs[] = {{512, 6}, {256, 4}, {384, 9}, {512, 5}};
    for (int round = 0; round < 2; ++round)
        for (const Job &j : jobs) {
            CAPTURE(round);
            CAPTURE(j.size);
            morph_map_options mo{};
            mo.spacing = j.spacing;
            mo.workspace = ws;
            MapH m;
            REQUIRE(build(frame_pair(j.size, j.size, false), &mo, m) == MORPH_OK);
            Img A = texture(j.size, j.size, 4, 41 + j.size), B = texture(j.size, j.size, 3, 42 + j.size);
            morph_image va = A.view(), vb = B.view();
            for (int threads : {1, 3}) {
                CAPTURE(threads);
                morph_render_options ro = ropts(0.3 + 0.1 * round, 0.5);
                ro.threads = threads;
                Img ref(j.size, j.size, 4, 4, 7), got(j.size, j.size, 4, 4, 7);
                morph_image r = ref.view(), g = got.view();
                REQUIRE(morph_render_frame(m.m, &va, &vb, &r, &ro) == MORPH_OK);
                ro.workspace = ws;
                REQUIRE(morph_render_frame(m.m, &va, &vb, &g, &ro) == MORPH_OK);
                CHECK(compare(got, ref, 4, [](int, int) { return true; }).n == 0);
                CHECK(got.guards_ok());
                Img dref(j.size, j.size, 4, 4, 7), dgot(j.size, j.size, 4, 4, 7);
                morph_image dr = dref.view(), dg = dgot.view();
                ro.workspace = nullptr;
                REQUIRE(morph_render_deform(m.m, &va, &dr, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
                ro.workspace = ws;
                REQUIRE(morph_render_deform(m.m, &va, &dg, MORPH_FILL_INPAINT, &ro, nullptr) == MORPH_OK);
                CHECK(compare(dgot, dref, 4, [](int, int) { return true; }).n == 0);
                CHECK(dgot.guards_ok());
            }
            REQUIRE(morph_workspace_recycle(ws, m.m) == MORPH_OK);
            m.m = nullptr;
        }
    morph_workspace_destroy(ws);
}

TEST_CASE("render: the exported mesh drawn by a reference rasterizer matches the library's frame") {
    Sim s = Sim::make({128, 128}, 40, 1.2, {10, 5});
    Pair p = blob_pair([&](V v) { return V{s(v).x + 4 * std::sin(v.y / 30), s(v).y}; });
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    const int SW = 256, SH = 256, DW = 300, DH = 260;
    Img A = texture(SW, SH, 3, 14), B = texture(DW, DH, 3, 15);
    morph_image a = A.view(), b = B.view();
    int nv = -1, nt = -1;
    REQUIRE(morph_mesh_export_size(m.m, &nv, &nt) == MORPH_OK);
    REQUIRE(nv > 0);
    REQUIRE(nt > 0);
    std::vector<float> pos(2 * nv), us(2 * nv), ud(2 * nv);
    std::vector<uint32_t> idx(3 * nt);
    // capacities checked first
    CHECK(morph_mesh_export(m.m, 0.5, SW, SH, DW, DH, pos.data(), us.data(), ud.data(), nv - 1, idx.data(), nt) ==
          MORPH_ERR_BUFFER_TOO_SMALL);
    CHECK(morph_mesh_export(m.m, 0.5, SW, SH, DW, DH, pos.data(), us.data(), ud.data(), nv, idx.data(), nt - 1) ==
          MORPH_ERR_BUFFER_TOO_SMALL);
    CHECK(morph_mesh_export(m.m, 0.5, SW, SH, DW, DH, nullptr, nullptr, nullptr, 0, idx.data(), nt) == MORPH_OK);
    CHECK(morph_mesh_export(nullptr, 0.5, SW, SH, DW, DH, pos.data(), us.data(), ud.data(), nv, idx.data(), nt) ==
          MORPH_ERR_INVALID_ARGUMENT);
    // at t = 0 the positions are the source positions, at t = 1 the target positions
    for (double t : {0.0, 1.0}) {
        REQUIRE(morph_mesh_export(m.m, t, SW, SH, DW, DH, pos.data(), us.data(), ud.data(), nv, idx.data(), nt) == MORPH_OK);
        double worst = 0;
        for (int i = 0; i < nv; ++i) {
            double ex = t == 0 ? us[2 * i] * SW : ud[2 * i] * DW, ey = t == 0 ? us[2 * i + 1] * SH : ud[2 * i + 1] * DH;
            worst = std::max(worst, dist({pos[2 * i], pos[2 * i + 1]}, {ex, ey}));
        }
        CHECK_MESSAGE(worst < 1e-3, "positions at t = " << t << " are not the uv positions: off by " << worst);
    }
    for (double t : {0.3, 0.7}) {
        CAPTURE(t);
        ExportCompare c = frame_against_export(m.m, t, 1 - t, A, B, 300, 280);
        MESSAGE("mesh export at t = " << t << ": " << nv << " vertices, " << nt << " triangles, " << c.compared
                                      << " pixels compared, max difference " << c.max_diff);
        INFO(c.first);
        CHECK(c.compared > 10000);
        CHECK(c.over2 == 0);
    }
}

TEST_CASE("render: inverted intermediate triangles are counted") {
    const int W = 256, H = 256;
    const Pair pairs[3] = {frame_pair(W, H, true), blob_pair(Sim::make({128, 128}, 60, 1.1, {0, 0})),
                           frame_pair(W, H, false)};
    for (int k = 0; k < 3; ++k) {
        CAPTURE(k);
        MapH m;
        REQUIRE(build(pairs[k], nullptr, m) == MORPH_OK);
        CHECK(morph_map_inverted_at(m.m, 0) == 0);
        CHECK(morph_map_inverted_at(m.m, 1) == 0);
        CHECK(morph_map_inverted_at(m.m, -3) == 0);
        CHECK(morph_map_inverted_at(m.m, 7) == 0);
        // an independent count on the source dense mesh moved linearly
        morph_map_info info;
        REQUIRE(morph_map_get_info(m.m, &info) == MORPH_OK);
        int nv = info.num_dense_vertices[0], nt = info.num_dense_triangles[0];
        std::vector<double> xy(2 * nv), mp(2 * nv);
        std::vector<int> tri(3 * nt);
        REQUIRE(morph_map_copy_dense(m.m, MORPH_SRC, xy.data(), tri.data(), mp.data(), nullptr) == MORPH_OK);
        int s0 = 0;
        for (int t = 0; t < nt; ++t)
            s0 += orient({xy[2 * tri[3 * t]], xy[2 * tri[3 * t] + 1]}, {xy[2 * tri[3 * t + 1]], xy[2 * tri[3 * t + 1] + 1]},
                         {xy[2 * tri[3 * t + 2]], xy[2 * tri[3 * t + 2] + 1]});
        int sign = s0 >= 0 ? 1 : -1;
        int disagree = 0, any = 0;
        for (int j = 0; j <= 32; ++j) {
            double t = j / 32.0;
            int lib = morph_map_inverted_at(m.m, t);
            CHECK(lib >= 0);
            int mine = 0;
            for (int q = 0; q < nt; ++q) {
                V c[3];
                for (int e = 0; e < 3; ++e) {
                    int v = tri[3 * q + e];
                    c[e] = {(1 - t) * xy[2 * v] + t * mp[2 * v], (1 - t) * xy[2 * v + 1] + t * mp[2 * v + 1]};
                }
                mine += orient(c[0], c[1], c[2]) != sign;
            }
            any += mine;
            if ((mine > 0) != (lib > 0)) ++disagree;
        }
        if (k == 0) CHECK(any > 0);  // the crossing points meet
        if (k == 1) CHECK(any == 0);  // a similarity path never inverts
        CHECK_MESSAGE(disagree == 0, "morph_map_inverted_at and the dense mesh disagree on whether anything inverts at "
                                         << disagree << " of 33 values of t");
    }
}

TEST_CASE("deform: a similarity edit matches an independent inverse similarity") {
    const V c{128, 128};
    Sim s = Sim::make(c, 30, 1.25, {0, 0});
    Pair p;
    p.add(MORPH_BOUNDARY, blob(c, 50, 64, 0.7));
    p.add(MORPH_STROKE, {{110, 120}, {130, 112}, {145, 125}});
    p.add(MORPH_POINT, {{125, 145}});
    p = apply(p, s);
    Img A = texture(256, 256, 3, 16, 30, 225);
    morph_image a = A.view();
    Region RS = region_of(p, false), RD = region_of(p, true);
    for (int mode = 0; mode < 2; ++mode) {
        CAPTURE(mode);
        morph_map_options mo{};
        mo.mode = (morph_map_mode)mode;
        MapH m;
        REQUIRE(build(p, &mo, m) == MORPH_OK);
        Img out(256, 256, 3, 5, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(1, 0);
        double ms = -1;
        REQUIRE(morph_render_deform(m.m, &a, &o, MORPH_FILL_INPAINT, &ro, &ms) == MORPH_OK);
        CHECK(out.guards_ok());
        CHECK(ms >= 0);
        double se = 0;
        long n = 0;
        int outside_diff = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                V q = centre(x, y);
                int cd = RD.classify(q, 2);
                if (cd == 1) {
                    V src = s.inv(q);
                    for (int ch = 0; ch < 3; ++ch) {
                        double e = out.px(x, y)[ch] - bilinear(A, src.x, src.y, ch);
                        se += e * e;
                        ++n;
                    }
                } else if (cd == -1 && RS.classify(q, 2) == -1) {
                    for (int ch = 0; ch < 3; ++ch) outside_diff += out.px(x, y)[ch] != A.px(x, y)[ch];
                }
            }
        double db = psnr(se / n);
        MESSAGE("similarity deformation (30 deg, x1.25), mode " << mode << ": PSNR " << db << " dB over " << n / 3
                                                                  << " pixels; fill " << ms << " ms");
        CHECK(db >= 40);
        CHECK_MESSAGE(outside_diff == 0, "pixels outside both regions changed: " << outside_diff);
    }
}

// The deformation's t: 0 (the all-zero default) means the whole edit, as 1 does; a t just
// above 0 renders the edit barely started, which leaves the image as it is.
TEST_CASE("deform: t = 0 is the whole edit, a tiny t leaves the image as it is") {
    Pair p;
    p.add(MORPH_BOUNDARY, blob({120, 128}, 45, 48));
    p = apply(p, [](V v) { return V{v.x + 30, v.y - 10}; });
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A = texture(256, 256, 4, 17);
    morph_image a = A.view();
    Img out0(256, 256, 4, 0, 0), out1(256, 256, 4, 0, 0), outs(256, 256, 4, 0, 0);
    morph_image o0 = out0.view(), o1 = out1.view(), os = outs.view();
    morph_render_options r0 = ropts(0, 0), r1 = ropts(1, 0), rs = ropts(1e-9, 0);
    REQUIRE(morph_render_deform(m.m, &a, &o0, MORPH_FILL_INPAINT, &r0, nullptr) == MORPH_OK);
    REQUIRE(morph_render_deform(m.m, &a, &o1, MORPH_FILL_INPAINT, &r1, nullptr) == MORPH_OK);
    REQUIRE(morph_render_deform(m.m, &a, &os, MORPH_FILL_INPAINT, &rs, nullptr) == MORPH_OK);
    Diff same = compare(out0, out1, 4, [](int, int) { return true; });
    CHECK_MESSAGE(same.n == 0, "t = 0 and t = 1 differ: " << same.first);
    Diff moved = compare(out1, A, 4, [](int, int) { return true; });
    CHECK_MESSAGE(moved.n > 1000, "the whole edit changed only " << moved.n << " pixels");
    Region R = region_of(p, false);
    Diff inner = compare(outs, A, 4, [&](int x, int y) { return R.classify(centre(x, y), 1.5) != 0; });
    Diff all = compare(outs, A, 4, [](int, int) { return true; });
    CHECK_MESSAGE(inner.n == 0, "a barely started edit changed the image away from the outline: " << inner.first);
    CHECK_MESSAGE(all.max <= 1, "a barely started edit changed outline pixels by " << all.max);
}

TEST_CASE("deform: the vacated area is filled as asked") {
    // a blob moved 60 px right: its left part is vacated; a bright spot in the vacated part
    // lets the tests see whether the old content was left there
    Pair p;
    p.add(MORPH_BOUNDARY, blob({95, 128}, 38, 48));
    p = apply(p, [](V v) { return V{v.x + 60, v.y}; });
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    ClassGrid RS(region_of(p, false), 2, 256, 256), RD(region_of(p, true), 2, 256, 256);
    ClassGrid RS0(region_of(p, false), 0, 256, 256), RD0(region_of(p, true), 0, 256, 256);
    Img A = texture(256, 256, 3, 18, 60, 190);
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x)
            if (dist(centre(x, y), {80, 128}) < 7)
                for (int k = 0; k < 3; ++k) A.px(x, y)[k] = 255;
    morph_image a = A.view();
    auto vacated = [&](int x, int y) {
        return RS(x, y) == 1 && RD(x, y) == -1;
    };
    int nvac = 0;
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) nvac += vacated(x, y);
    REQUIRE(nvac > 1000);
    SUBCASE("colour") {
        Img out(256, 256, 3, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(1, 0);
        ro.color[0] = 10, ro.color[1] = 200, ro.color[2] = 30, ro.color[3] = 255;
        REQUIRE(morph_render_deform(m.m, &a, &o, MORPH_FILL_COLOR, &ro, nullptr) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (vacated(x, y)) bad += out.px(x, y)[0] != 10 || out.px(x, y)[1] != 200 || out.px(x, y)[2] != 30;
        CHECK_MESSAGE(bad == 0, bad << " of " << nvac << " vacated pixels not the fill colour");
        // the moved content: a whole-pixel translation copies pixels
        int off = 0, worst = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (RD(x, y) == 1)
                    for (int k = 0; k < 3; ++k) {
                        int d = std::abs(out.px(x, y)[k] - A.px(x - 60, y)[k]);
                        worst = std::max(worst, d);
                        off += d > 1;
                    }
        CHECK_MESSAGE(off == 0, "translated content differs from the shifted image by up to " << worst);
    }
    SUBCASE("transparent and background") {
        Img A4 = texture(256, 256, 4, 18);
        morph_image a4 = A4.view();
        Img out(256, 256, 4, 0, 9);
        morph_image o = out.view();
        morph_render_options ro = ropts(1, 0);
        REQUIRE(morph_render_deform(m.m, &a4, &o, MORPH_FILL_TRANSPARENT, &ro, nullptr) == MORPH_OK);
        int bad = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                if (vacated(x, y)) bad += out.px(x, y)[3] != 0;
        CHECK_MESSAGE(bad == 0, bad << " vacated pixels not transparent");
        Img bg = texture(256, 256, 4, 19);
        morph_image g = bg.view();
        ro.background_image = &g;
        REQUIRE(morph_render_deform(m.m, &a4, &o, MORPH_FILL_BACKGROUND, &ro, nullptr) == MORPH_OK);
        Diff d = compare(out, bg, 4, vacated);
        CHECK_MESSAGE(d.n == 0, "vacated pixels not the background: " << d.first);
    }
    SUBCASE("inpainting: within the range of the surrounding pixels, and smooth") {
        Img out(256, 256, 3, 0, 0);
        morph_image o = out.view();
        morph_render_options ro = ropts(1, 0);
        double ms = -1;
        REQUIRE(morph_render_deform(m.m, &a, &o, MORPH_FILL_INPAINT, &ro, &ms) == MORPH_OK);
        CHECK(ms >= 0);
        // the surrounding pixels: not vacated, within 6 px of a vacated one
        std::vector<char> vac(256 * 256, 0);
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) vac[y * 256 + x] = vacated(x, y) || (RS0(x, y) == 1 && RD0(x, y) == -1);
        int lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                if (vac[y * 256 + x]) continue;
                bool near = false;
                for (int dy = -6; dy <= 6 && !near; ++dy)
                    for (int dx = -6; dx <= 6 && !near; ++dx) {
                        int u = x + dx, v = y + dy;
                        if (u >= 0 && v >= 0 && u < 256 && v < 256 && vacated(u, v)) near = true;
                    }
                if (!near) continue;
                for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], (int)out.px(x, y)[k]), hi[k] = std::max(hi[k], (int)out.px(x, y)[k]);
            }
        int outside_range = 0;
        double lap_sum = 0;
        int lap_n = 0, lap_max = 0;
        for (int y = 1; y < 255; ++y)
            for (int x = 1; x < 255; ++x) {
                if (!vacated(x, y)) continue;
                for (int k = 0; k < 3; ++k) {
                    int v = out.px(x, y)[k];
                    outside_range += v < lo[k] - 1 || v > hi[k] + 1;
                    if (vacated(x - 1, y) && vacated(x + 1, y) && vacated(x, y - 1) && vacated(x, y + 1)) {
                        int l = out.px(x - 1, y)[k] + out.px(x + 1, y)[k] + out.px(x, y - 1)[k] + out.px(x, y + 1)[k] - 4 * v;
                        lap_sum += std::abs(l);
                        lap_max = std::max(lap_max, std::abs(l));
                        ++lap_n;
                    }
                }
            }
        MESSAGE("inpainting: surrounding range R " << lo[0] << ".." << hi[0] << ", mean |laplacian| "
                                                   << (lap_n ? lap_sum / lap_n : 0) << ", max " << lap_max << ", " << ms << " ms");
        CHECK_MESSAGE(outside_range == 0, outside_range << " vacated samples outside the range of the surrounding pixels");
        CHECK(lap_n > 1000);
        CHECK(lap_sum / lap_n <= 1.5);
        CHECK(lap_max <= 6);
    }
}

TEST_CASE("render: unusable images and arguments get their status and write nothing") {
    Pair p = blob_pair(Sim::make({128, 128}, 10, 1.0, {3, 3}));
    MapH m;
    REQUIRE(build(p, nullptr, m) == MORPH_OK);
    Img A = texture(256, 256, 3, 20), B = texture(256, 256, 3, 21);
    const morph_status IMG = MORPH_ERR_IMAGE, ARG = MORPH_ERR_INVALID_ARGUMENT;
    struct Case {
        const char *what;
        std::function<void(morph_image &, morph_image &, morph_image &, morph_render_options &)> edit;
        std::vector<morph_status> ok;
    };
    std::vector<Case> cases = {
        {"null src data", [](morph_image &s, morph_image &, morph_image &, morph_render_options &) { s.data = nullptr; }, {IMG}},
        {"null out data", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.data = nullptr; }, {IMG}},
        {"zero width src", [](morph_image &s, morph_image &, morph_image &, morph_render_options &) { s.width = 0; }, {IMG}},
        {"zero height dst", [](morph_image &, morph_image &d, morph_image &, morph_render_options &) { d.height = 0; }, {IMG}},
        {"zero width out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.width = 0; }, {IMG}},
        {"negative height out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.height = -4; }, {IMG}},
        {"short stride src", [](morph_image &s, morph_image &, morph_image &, morph_render_options &) { s.stride = 256 * 3 - 1; }, {IMG}},
        {"short stride out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.stride = 256 * 4 - 2; }, {IMG}},
        {"negative stride out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.stride = -1024; }, {IMG}},
        {"2 channels src", [](morph_image &s, morph_image &, morph_image &, morph_render_options &) { s.channels = 2; }, {IMG}},
        {"5 channels dst", [](morph_image &, morph_image &d, morph_image &, morph_render_options &) { d.channels = 5; }, {IMG}},
        {"0 channels out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.channels = 0; }, {IMG}},
        {"2 channels out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.channels = 2; }, {IMG}},
        {"5 channels out", [](morph_image &, morph_image &, morph_image &o, morph_render_options &) { o.channels = 5; }, {IMG}},
        {"bad background", [](morph_image &, morph_image &, morph_image &, morph_render_options &r) { r.background = (morph_background)99; }, {ARG}},
        {"bad quality", [](morph_image &, morph_image &, morph_image &, morph_render_options &r) { r.quality = (morph_quality)7; }, {ARG}},
        {"bad simd level", [](morph_image &, morph_image &, morph_image &, morph_render_options &r) { r.simd = (morph_simd)9; }, {ARG}},
        {"image background missing", [](morph_image &, morph_image &, morph_image &, morph_render_options &r) { r.background = MORPH_BG_IMAGE; }, {ARG, IMG}},
        {"rows reversed", [](morph_image &, morph_image &, morph_image &, morph_render_options &r) { r.row_begin = 100, r.row_end = 50; }, {ARG, MORPH_OK}},
        {"rows negative", [](morph_image &, morph_image &, morph_image &, morph_render_options &r) { r.row_begin = -5, r.row_end = 50; }, {ARG}},
    };
    for (const Case &c : cases) {
        std::string case_name = c.what;
        CAPTURE(case_name);
        Img out(256, 256, 4, 8, 42);
        Img before = out;
        morph_image s = A.view(), d = B.view(), o = out.view();
        morph_render_options ro = ropts(0.5, 0.5);
        c.edit(s, d, o, ro);
        morph_status st = morph_render_frame(m.m, &s, &d, &o, &ro);
        INFO("status " << std::string(morph_status_string(st)));
        CHECK(std::find(c.ok.begin(), c.ok.end(), st) != c.ok.end());
        CHECK(out.buf == before.buf);
    }
    {
        // a background image of the wrong size
        Img out(256, 256, 4, 0, 42), small(100, 100, 4, 0, 1);
        Img before = out;
        morph_image s = A.view(), d = B.view(), o = out.view(), g = small.view();
        morph_render_options ro = ropts(0.5, 0.5, MORPH_BG_IMAGE);
        ro.background_image = &g;
        CHECK(morph_render_frame(m.m, &s, &d, &o, &ro) == IMG);
        CHECK(out.buf == before.buf);
    }
    {
        // rows past the end, NaN parameters, negative thread counts: refused or clamped, never a stray write
        Img out(256, 256, 4, 8, 42);
        morph_image s = A.view(), d = B.view(), o = out.view();
        morph_render_options ro = ropts(0.5, 0.5);
        ro.row_begin = 200, ro.row_end = 100000;
        morph_status st = morph_render_frame(m.m, &s, &d, &o, &ro);
        CHECK((st == MORPH_OK || st == ARG));
        CHECK(out.guards_ok());
        ro = ropts(std::nan(""), std::nan(""));
        st = morph_render_frame(m.m, &s, &d, &o, &ro);
        CHECK((st == MORPH_OK || st == ARG));
        CHECK(out.guards_ok());
        ro = ropts(0.5, 0.5);
        ro.threads = -3;
        st = morph_render_frame(m.m, &s, &d, &o, &ro);
        CHECK((st == MORPH_OK || st == ARG));
        CHECK(out.guards_ok());
    }
    {
        morph_image s = A.view(), d = B.view();
        Img out(256, 256, 4, 0, 42);
        morph_image o = out.view();
        CHECK(morph_render_frame(nullptr, &s, &d, &o, nullptr) == ARG);
        // a null view pointer: a null pointer argument or an unusable view (the header allows both)
        CHECK(is_one_of(morph_render_frame(m.m, nullptr, &d, &o, nullptr), {ARG, IMG}));
        CHECK(is_one_of(morph_render_frame(m.m, &s, nullptr, &o, nullptr), {ARG, IMG}));
        CHECK(is_one_of(morph_render_frame(m.m, &s, &d, nullptr, nullptr), {ARG, IMG}));
        CHECK(morph_render_frame(m.m, &s, &d, &o, nullptr) == MORPH_OK);  // NULL options: defaults
    }
    {
        // deformation: out must match the image's size and must not alias it
        Img out(256, 256, 3, 0, 42), small(200, 256, 3, 0, 42);
        Img before = out, before_small = small;
        morph_image s = A.view(), o = out.view(), sm = small.view();
        morph_render_options ro = ropts(1, 0);
        Img A_before = A;
        CHECK(morph_render_deform(m.m, &s, &s, MORPH_FILL_INPAINT, &ro, nullptr) == ARG);
        CHECK(A.buf == A_before.buf);
        morph_status st = morph_render_deform(m.m, &s, &sm, MORPH_FILL_INPAINT, &ro, nullptr);
        CHECK((st == IMG || st == ARG));
        CHECK(small.buf == before_small.buf);
        CHECK(morph_render_deform(m.m, &s, &o, (morph_fill)17, &ro, nullptr) == ARG);
        st = morph_render_deform(m.m, &s, &o, MORPH_FILL_BACKGROUND, &ro, nullptr);
        CHECK((st == IMG || st == ARG));
        CHECK(morph_render_deform(nullptr, &s, &o, MORPH_FILL_INPAINT, &ro, nullptr) == ARG);
        CHECK(is_one_of(morph_render_deform(m.m, nullptr, &o, MORPH_FILL_INPAINT, &ro, nullptr), {ARG, IMG}));
        CHECK(is_one_of(morph_render_deform(m.m, &s, nullptr, MORPH_FILL_INPAINT, &ro, nullptr), {ARG, IMG}));
        morph_image bad = s;
        bad.channels = 2;
        st = morph_render_deform(m.m, &bad, &o, MORPH_FILL_INPAINT, &ro, nullptr);
        CHECK(st == IMG);
        CHECK(out.buf == before.buf);
    }
    {
        int nv = 0, nt = 0;
        CHECK(morph_mesh_export_size(nullptr, &nv, &nt) == ARG);
        CHECK(is_one_of(morph_mesh_export_size(m.m, nullptr, &nt), {ARG, MORPH_OK}));  // the header leaves NULL counts open
        REQUIRE(morph_mesh_export_size(m.m, &nv, &nt) == MORPH_OK);
        std::vector<float> pos(2 * nv), us(2 * nv), ud(2 * nv);
        std::vector<uint32_t> idx(3 * nt);
        morph_status st = morph_mesh_export(m.m, 0.5, 0, 256, 256, 256, pos.data(), us.data(), ud.data(), nv, idx.data(), nt);
        CHECK((st == ARG || st == IMG));
    }
}
