// Tracing outlines from an image channel and pairing two traced shapes: accuracy against
// analytic contours, simplicity and disjointness after simplification (exact crossing tests),
// bad input, the allocator hook, and the whole zero-input pipeline (trace both, pair, build,
// render) against an independent bilinear warp of the sprite.
#include "doctest.h"
#include "morph.h"
#include "test_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

using namespace test_geometry;

namespace {

struct Img {
    int w = 0, h = 0, ch = 4;
    std::vector<unsigned char> px;
    Img() = default;
    Img(int w_, int h_, int c) : w(w_), h(h_), ch(c), px((size_t)w_ * h_ * c, 0) {}
    morph_image view() { return morph_image{px.data(), w, h, w * ch, ch}; }
    unsigned char &at(int x, int y, int c) { return px[((size_t)y * w + x) * ch + c]; }
};

// Alpha from a signed distance (negative inside): a one-pixel linear ramp centred on the
// contour, so the 127.5 iso-line of the pixel centres is the contour itself up to the ramp's
// rounding and the interpolation across curvature.
unsigned char ramp_alpha(double sd) { return (unsigned char)std::lround(255 * std::min(1.0, std::max(0.0, 0.5 - sd))); }

Img alpha_image(int w, int h, const std::function<double(double, double)> &sd) {
    Img im(w, h, 1);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) im.at(x, y, 0) = ramp_alpha(sd(x + 0.5, y + 0.5));
    return im;
}

struct Outline {
    morph_kind kind;
    Poly p;
};

std::vector<Outline> outlines(const morph_shape *s) {
    std::vector<Outline> out;
    for (int i = 0; i < morph_shape_count(s); ++i) {
        Outline o;
        int n = 0;
        morph_shape_get(s, i, &o.kind, &n, nullptr, 0, nullptr, nullptr);
        std::vector<double> xy(2 * (size_t)n);
        morph_shape_get(s, i, nullptr, nullptr, xy.data(), n, nullptr, nullptr);
        for (int k = 0; k < n; ++k) o.p.push_back({xy[2 * k], xy[2 * k + 1]});
        out.push_back(o);
    }
    return out;
}

std::vector<Outline> trace(Img &im, const morph_trace_options *opt, morph_status *st = nullptr,
                           morph_trace_info *info = nullptr) {
    morph_shape *s = nullptr;
    morph_shape_create(nullptr, &s);
    morph_image v = im.view();
    morph_diagnostic d;
    morph_status r = morph_trace(&v, -1, opt, s, info, &d);
    if (st) *st = r;
    std::vector<Outline> o = outlines(s);
    morph_shape_destroy(s);
    return o;
}

double area(const Poly &p) {
    double a = 0;
    for (size_t i = 0; i < p.size(); ++i) a += cross(p[i], p[(i + 1) % p.size()]);
    return 0.5 * a;
}

// Exact: do closed segments ab and cd share a point?
bool segs_meet(V a, V b, V c, V d) {
    int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (o1 * o2 < 0 && o3 * o4 < 0) return true;
    auto on = [](V p, V q, V r) {
        return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) && std::min(p.y, q.y) <= r.y &&
               r.y <= std::max(p.y, q.y);
    };
    return (o1 == 0 && on(a, b, c)) || (o2 == 0 && on(a, b, d)) || (o3 == 0 && on(c, d, a)) || (o4 == 0 && on(c, d, b));
}

// Exact: the outline is simple (consecutive edges share only their common vertex, others
// nothing) and no two outlines share a point. Returns a description of the first failure.
std::string check_simple_and_disjoint(const std::vector<Outline> &O) {
    struct E {
        int o, k;
        V a, b;
    };
    std::vector<E> edges;
    for (size_t o = 0; o < O.size(); ++o) {
        const Poly &p = O[o].p;
        if (p.size() < 3) return "outline with fewer than 3 points";
        for (size_t k = 0; k < p.size(); ++k) edges.push_back({(int)o, (int)k, p[k], p[(k + 1) % p.size()]});
    }
    std::sort(edges.begin(), edges.end(), [](const E &x, const E &y) { return std::min(x.a.x, x.b.x) < std::min(y.a.x, y.b.x); });
    for (size_t i = 0; i < edges.size(); ++i) {
        const E &e = edges[i];
        double xmax = std::max(e.a.x, e.b.x);
        for (size_t j = i + 1; j < edges.size() && std::min(edges[j].a.x, edges[j].b.x) <= xmax; ++j) {
            const E &f = edges[j];
            if (e.o == f.o) {
                int n = (int)O[e.o].p.size();
                int d = std::abs(e.k - f.k);
                if (d == 1 || d == n - 1) {
                    // adjacent: only the shared vertex, no collinear fold back
                    V s = (e.b == f.a) ? e.b : e.a;
                    V x = (s == e.a) ? e.b : e.a, y = (s == f.a) ? f.b : f.a;
                    if (orient(s, x, y) == 0 && dot(x - s, y - s) > 0) return "an outline folds back on itself";
                    continue;
                }
            }
            if (segs_meet(e.a, e.b, f.a, f.b))
                return e.o == f.o ? "an outline touches itself" : "two outlines touch or cross";
        }
    }
    return "";
}

double poly_dist(const Poly &p, V q) {
    double best = 1e300;
    for (size_t i = 0; i < p.size(); ++i) best = std::min(best, seg_dist(q, p[i], p[(i + 1) % p.size()]));
    return best;
}

// Largest distance from the outline (its vertices and points every 0.05 px along its edges)
// to the zero set of sd, measured as |sd| (sd is an exact distance for these shapes).
double max_contour_error(const Poly &p, const std::function<double(double, double)> &sd) {
    double worst = 0;
    for (size_t i = 0; i < p.size(); ++i) {
        V a = p[i], b = p[(i + 1) % p.size()];
        int steps = std::max(1, (int)std::ceil(dist(a, b) / 0.05));
        for (int k = 0; k < steps; ++k) {
            V q = a + ((double)k / steps) * (b - a);
            worst = std::max(worst, std::fabs(sd(q.x, q.y)));
        }
    }
    return worst;
}

}  // namespace

TEST_CASE("trace: disc, square and ring at sub-pixel offsets lie within 0.5 px of the true contour") {
    const double offs[][2] = {{0, 0}, {0.25, 0.5}, {0.5, 0.125}, {0.375, 0.875}, {0.9, 0.3}};
    for (auto &o : offs) {
        const double cx = 40 + o[0], cy = 38 + o[1];
        auto disc = [=](double x, double y) { return std::hypot(x - cx, y - cy) - 21.3; };
        auto square = [=](double x, double y) {
            double dx = std::fabs(x - cx) - 17.4, dy = std::fabs(y - cy) - 17.4;
            double out = std::hypot(std::max(dx, 0.0), std::max(dy, 0.0));
            return out > 0 ? out : std::max(dx, dy);
        };
        auto ring = [=](double x, double y) { return std::fabs(std::hypot(x - cx, y - cy) - 20.0) - 8.0; };
        struct Case {
            const char *name;
            std::function<double(double, double)> sd;
            int holes;
        } cases[] = {{"disc", disc, 0}, {"square", square, 0}, {"ring", ring, 1}};
        for (const Case &c : cases) {
            for (double tol : {-1.0, 0.0, 0.1}) {
                std::string name = c.name;
                CAPTURE(name);
                CAPTURE(o[0]);
                CAPTURE(o[1]);
                CAPTURE(tol);
                Img im = alpha_image(80, 80, c.sd);
                morph_trace_options opt;
                std::memset(&opt, 0, sizeof opt);
                opt.tolerance = tol;
                morph_status st;
                morph_trace_info info;
                std::vector<Outline> O = trace(im, &opt, &st, &info);
                REQUIRE(st == MORPH_OK);
                REQUIRE((int)O.size() == 1 + c.holes);
                CHECK(O[0].kind == MORPH_BOUNDARY);
                if (c.holes) CHECK(O[1].kind == MORPH_HOLE);
                CHECK(info.num_outlines == (int)O.size());
                CHECK(info.num_holes == c.holes);
                for (const Outline &ol : O) CHECK(max_contour_error(ol.p, c.sd) < 0.5);
                if (tol < 0) {
                    // unsimplified, the vertices themselves are closer (the ramp is not linear
                    // across a square's corner: the most there)
                    for (const Outline &ol : O)
                        for (V q : ol.p) CHECK(std::fabs(c.sd(q.x, q.y)) < (c.holes || name == "disc" ? 0.1 : 0.25));
                } else {
                    CHECK(info.num_points < info.num_traced_points);
                }
                CHECK(check_simple_and_disjoint(O) == "");
            }
        }
    }
}

TEST_CASE("trace: an opaque image traces as its rectangle; islands inside holes are boundaries") {
    Img full(20, 10, 1);
    std::fill(full.px.begin(), full.px.end(), 255);
    std::vector<Outline> O = trace(full, nullptr);
    REQUIRE(O.size() == 1);
    // the image's edges, corners cut by the interpolation (half a pixel along each side)
    CHECK(area(O[0].p) > 198.5);
    CHECK(area(O[0].p) <= 200.0);
    for (V q : O[0].p) CHECK((q.x >= 0 && q.x <= 20 && q.y >= 0 && q.y <= 10));
    // a disc inside a ring's hole: boundary, hole, boundary
    auto sd = [](double x, double y) {
        double r = std::hypot(x - 40, y - 40);
        return std::min(std::fabs(r - 30) - 6, r - 10);
    };
    Img im = alpha_image(80, 80, sd);
    O = trace(im, nullptr);
    REQUIRE(O.size() == 3);
    int kinds[2] = {0, 0};
    for (const Outline &o : O) kinds[o.kind == MORPH_HOLE]++;
    CHECK(kinds[0] == 2);
    CHECK(kinds[1] == 1);
    for (const Outline &o : O) CHECK((area(o.p) > 0) == (o.kind == MORPH_BOUNDARY));
}

TEST_CASE("trace: simplified outlines of 1,000 random blobs are simple, disjoint and keep their kinds") {
    std::mt19937_64 rng(20261224);
    int failures = 0;
    for (int it = 0; it < 1000 && failures < 5; ++it) {
        const int W = 48, H = 40;
        Img im(W, H, 1);
        // a sum of random bumps, thresholded by the tracer: blobs, holes, islands, saddles
        std::uniform_real_distribution<double> U(0, 1);
        int nb = 3 + (int)(U(rng) * 8);
        double bx[12], by[12], br[12], bw[12];
        for (int k = 0; k < nb; ++k) {
            bx[k] = U(rng) * W;
            by[k] = U(rng) * H;
            br[k] = 2 + U(rng) * 9;
            bw[k] = U(rng) < 0.3 ? -0.8 : 1;
        }
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                double v = 0;
                for (int k = 0; k < nb; ++k) {
                    double d2 = (x + 0.5 - bx[k]) * (x + 0.5 - bx[k]) + (y + 0.5 - by[k]) * (y + 0.5 - by[k]);
                    v += bw[k] * std::exp(-d2 / (br[k] * br[k]));
                }
                im.at(x, y, 0) = (unsigned char)std::lround(255 * std::min(1.0, std::max(0.0, v)));
            }
        morph_trace_options raw, simp;
        std::memset(&raw, 0, sizeof raw);
        raw.tolerance = -1;
        raw.min_area = 1e-9;
        simp = raw;
        simp.tolerance = 0.5 + 3 * U(rng);
        simp.threshold = 1 + (int)(U(rng) * 254);
        raw.threshold = simp.threshold;
        morph_status s1, s2;
        std::vector<Outline> A = trace(im, &raw, &s1), B = trace(im, &simp, &s2);
        CHECK(s1 == s2);
        if (s1 != MORPH_OK) continue;
        std::string why = check_simple_and_disjoint(B);
        if (!why.empty()) ++failures;
        CHECK_MESSAGE(why == "", "blob ", it, ": ", why);
        std::string why_raw = check_simple_and_disjoint(A);
        CHECK_MESSAGE(why_raw == "", "blob ", it, " unsimplified: ", why_raw);
        REQUIRE(A.size() == B.size());
        for (size_t k = 0; k < A.size(); ++k) {
            CHECK(A[k].kind == B[k].kind);
            CHECK(B[k].p[0] == A[k].p[0]);  // the start is kept
            CHECK(B[k].p.size() <= A[k].p.size());
            // every dropped vertex is within the tolerance of the simplified outline
            double worst = 0;
            for (V q : A[k].p) worst = std::max(worst, poly_dist(B[k].p, q));
            CHECK(worst <= simp.tolerance + 1e-9);
        }
    }
}

TEST_CASE("trace: random images give bounded, deterministic output and never fail but for no interior") {
    std::mt19937_64 rng(7);
    for (int it = 0; it < 60; ++it) {
        int w = 1 + (int)(rng() % 70), h = 1 + (int)(rng() % 50), ch = (int[]){1, 3, 4}[rng() % 3];
        Img im(w, h, ch);
        int mode = it % 3;
        for (auto &v : im.px) v = (unsigned char)(mode == 0 ? rng() : mode == 1 ? (rng() % 2) * 255 : rng() % 3 * 127);
        morph_trace_options opt;
        std::memset(&opt, 0, sizeof opt);
        opt.min_area = (rng() % 2) ? 1e-9 : 0;
        opt.tolerance = (double)(rng() % 4) - 1;
        morph_trace_info i1, i2;
        morph_status s1, s2;
        std::vector<Outline> A = trace(im, &opt, &s1, &i1), B = trace(im, &opt, &s2, &i2);
        CHECK((s1 == MORPH_OK || s1 == MORPH_ERR_NO_INTERIOR));
        CHECK(s1 == s2);
        REQUIRE(A.size() == B.size());
        for (size_t k = 0; k < A.size(); ++k) {
            REQUIRE(A[k].p.size() == B[k].p.size());
            CHECK(std::memcmp(A[k].p.data(), B[k].p.data(), A[k].p.size() * sizeof(V)) == 0);
        }
        // each crossing lies on its own cell edge: at most 2 (w + 1) (h + 1) + w + h + 2 of them
        CHECK(i1.num_traced_points <= 2 * (w + 1) * (h + 1) + w + h + 2);
        CHECK(check_simple_and_disjoint(A) == "");
    }
}

TEST_CASE("trace: bad images, channels and options get a status and a message; the shape is left alone") {
    Shapes sh;
    Img im(8, 8, 4);
    morph_image v = im.view();
    morph_diagnostic d;
    CHECK(morph_trace(nullptr, -1, nullptr, sh.s, nullptr, &d) == MORPH_ERR_IMAGE);
    CHECK(std::string(d.message).find("null") != std::string::npos);
    morph_image bad = v;
    bad.width = 0;
    CHECK(morph_trace(&bad, -1, nullptr, sh.s, nullptr, &d) == MORPH_ERR_IMAGE);
    CHECK(std::string(d.message).find("size") != std::string::npos);
    bad = v;
    bad.channels = 2;
    CHECK(morph_trace(&bad, -1, nullptr, sh.s, nullptr, &d) == MORPH_ERR_IMAGE);
    CHECK(std::string(d.message).find("channels") != std::string::npos);
    bad = v;
    bad.stride = 5;
    CHECK(morph_trace(&bad, -1, nullptr, sh.s, nullptr, &d) == MORPH_ERR_IMAGE);
    CHECK(std::string(d.message).find("stride") != std::string::npos);
    CHECK(morph_trace(&v, 4, nullptr, sh.s, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_trace(&v, -2, nullptr, sh.s, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_trace(&v, 0, nullptr, nullptr, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    morph_trace_options o;
    std::memset(&o, 0, sizeof o);
    o.threshold = 256;
    CHECK(morph_trace(&v, -1, &o, sh.s, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    o.threshold = 0;
    o.tolerance = NAN;
    CHECK(morph_trace(&v, -1, &o, sh.s, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    o.tolerance = 0;
    o.min_area = -1;
    CHECK(morph_trace(&v, -1, &o, sh.s, nullptr, &d) == MORPH_ERR_INVALID_ARGUMENT);
    // no opaque pixel
    CHECK(morph_trace(&v, -1, nullptr, sh.s, nullptr, &d) == MORPH_ERR_NO_INTERIOR);
    CHECK(std::string(d.message).find("no pixel") != std::string::npos);
    // one opaque pixel is under the default floor
    im.at(3, 3, 3) = 255;
    CHECK(morph_trace(&v, -1, nullptr, sh.s, nullptr, &d) == MORPH_ERR_NO_INTERIOR);
    CHECK(std::string(d.message).find("less than") != std::string::npos);
    CHECK(morph_shape_count(sh.s) == 0);
    // inverted: the dark pixels are inside
    o.min_area = 1e-9;
    o.invert = 1;
    morph_trace_info info;
    CHECK(morph_trace(&v, 0, &o, sh.s, &info, &d) == MORPH_OK);
    CHECK(info.num_outlines == 1);  // the whole (black) red channel
}

namespace {

// A counting allocator that can fail its n-th allocation.
struct Counting {
    long allocs = 0, live = 0, fail_at = -1;
    static void *alloc(void *u, size_t n) {
        Counting *c = (Counting *)u;
        if (c->fail_at >= 0 && c->allocs == c->fail_at) {
            c->allocs++;
            return nullptr;
        }
        c->allocs++;
        void *p = std::malloc(n + 16);
        if (!p) return nullptr;
        std::memcpy(p, &n, sizeof n);
        c->live++;
        return (char *)p + 16;
    }
    static void free(void *u, void *p) {
        if (!p) return;
        ((Counting *)u)->live--;
        std::free((char *)p - 16);
    }
    morph_allocator hook() { return morph_allocator{&Counting::alloc, &Counting::free, this}; }
};

// A sprite: an asymmetric blob (body, a bump, a tail) with a smooth colour pattern; with
// `hole`, a round hole off centre. Straight alpha, RGBA, drawn from signed distances.
double sprite_sd(double x, double y, double cx, double cy, bool hole) {
    double dx = x - cx, dy = y - cy;
    double body = std::hypot(dx / 1.25, dy) - 40;
    double bump = std::hypot(dx - 30, dy + 30) - 16;
    double tail = std::hypot(dx + 50, dy - 12) - 10;
    double d = std::min(body, std::min(bump, tail));
    if (hole) d = std::max(d, 9 - std::hypot(dx - 12, dy + 6));
    return d;
}

Img sprite(int W, int H, bool hole) {
    Img im(W, H, 4);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double px = x + 0.5, py = y + 0.5;
            im.at(x, y, 0) = (unsigned char)std::lround(128 + 70 * std::sin(px / 11.0) * std::cos(py / 17.0));
            im.at(x, y, 1) = (unsigned char)std::lround(120 + 60 * std::cos((px + 2 * py) / 19.0));
            im.at(x, y, 2) = (unsigned char)std::lround(110 + 50 * std::sin((px - py) / 15.0));
            im.at(x, y, 3) = ramp_alpha(sprite_sd(px, py, W / 2.0, H / 2.0, hole));
        }
    return im;
}

// Bilinear sample of channel c at (x, y) in pixel coordinates (centres at +0.5), clamped edges.
double bilinear(Img &im, double x, double y, int c) {
    double fx = x - 0.5, fy = y - 0.5;
    int x0 = (int)std::floor(fx), y0 = (int)std::floor(fy);
    double ax = fx - x0, ay = fy - y0;
    auto px = [&](int i, int j) {
        i = std::min(std::max(i, 0), im.w - 1);
        j = std::min(std::max(j, 0), im.h - 1);
        return (double)im.at(i, j, c);
    };
    return (1 - ay) * ((1 - ax) * px(x0, y0) + ax * px(x0 + 1, y0)) + ay * ((1 - ax) * px(x0, y0 + 1) + ax * px(x0 + 1, y0 + 1));
}

// The reference warp (what warpAffine with bilinear interpolation computes): out(p) =
// in(S^-1 p) for the similarity S turning by `deg` and scaling by `scale` about the centre.
Img warp_similarity(Img &in, double deg, double scale) {
    Img out(in.w, in.h, 4);
    double c = std::cos(deg * kPi / 180), s = std::sin(deg * kPi / 180), cx = in.w / 2.0, cy = in.h / 2.0;
    for (int y = 0; y < in.h; ++y)
        for (int x = 0; x < in.w; ++x) {
            double dx = (x + 0.5 - cx) / scale, dy = (y + 0.5 - cy) / scale;
            double sx = cx + c * dx + s * dy, sy = cy - s * dx + c * dy;
            bool outside = sx < 0 || sy < 0 || sx > in.w || sy > in.h;
            for (int k = 0; k < 4; ++k)
                out.at(x, y, k) = outside ? 0 : (unsigned char)std::lround(bilinear(in, sx, sy, k));
        }
    return out;
}

V similarity(V p, double deg, double scale, V c) {
    double co = std::cos(deg * kPi / 180), si = std::sin(deg * kPi / 180);
    V d = p - c;
    return {c.x + scale * (co * d.x - si * d.y), c.y + scale * (si * d.x + co * d.y)};
}

struct Pipeline {
    morph_status trace_status = MORPH_OK, pair_status = MORPH_OK, build_status = MORPH_OK;
    morph_diagnostic diag;
    std::vector<Outline> src, dst;
    double psnr = 0;
    int compared = 0;
};

// What `--auto` does: trace both alpha channels, pair and align, build, render the source's
// colours in the target shape (t = 1, w = 0); PSNR against `ref` over pixels whose 5x5
// neighbourhood is opaque in ref (inside the shape, away from the anti-aliased rim).
Pipeline auto_pipeline(Img &a, Img &b, Img *ref) {
    Pipeline P;
    Shapes traced, paired;
    morph_image va = a.view(), vb = b.view();
    P.trace_status = morph_trace(&va, -1, nullptr, traced.s, nullptr, &P.diag);
    if (P.trace_status == MORPH_OK) P.trace_status = morph_trace(&vb, -1, nullptr, traced.d, nullptr, &P.diag);
    if (P.trace_status != MORPH_OK) return P;
    P.pair_status = morph_pair_outlines(traced.s, traced.d, nullptr, paired.s, paired.d, &P.diag);
    if (P.pair_status != MORPH_OK) return P;
    P.src = outlines(paired.s);
    P.dst = outlines(paired.d);
    MapH m;
    P.build_status = morph_map_build(paired.s, paired.d, nullptr, &m.m, &P.diag);
    if (P.build_status < 0 || !ref) return P;
    Img out(b.w, b.h, 4);
    morph_image vo = out.view();
    morph_render_options ro;
    std::memset(&ro, 0, sizeof ro);
    ro.t = 1;
    ro.w = 0;
    if (morph_render_frame(m.m, &va, &vb, &vo, &ro) != MORPH_OK) return P;
    double se = 0;
    for (int y = 2; y + 2 < b.h; ++y)
        for (int x = 2; x + 2 < b.w; ++x) {
            bool in = true;
            for (int j = -2; j <= 2 && in; ++j)
                for (int i = -2; i <= 2 && in; ++i) in = ref->at(x + i, y + j, 3) == 255;
            if (!in) continue;
            for (int k = 0; k < 3; ++k) {
                double d = (double)out.at(x, y, k) - ref->at(x, y, k);
                se += d * d;
            }
            P.compared++;
        }
    P.psnr = P.compared ? 10 * std::log10(255.0 * 255.0 / (se / (3.0 * P.compared) + 1e-12)) : 0;
    return P;
}

}  // namespace

TEST_CASE("trace: a sprite rotated by 37, 90, 180 degrees and scaled by 1.3 maps onto itself rotated (PSNR >= 40 dB)") {
    struct T {
        double deg, scale;
        bool hole;
    } cases[] = {{37, 1, false}, {90, 1, false}, {180, 1, false}, {0, 1.3, false}, {37, 1.3, false}, {-120, 1.15, true}};
    for (const T &t : cases) {
        CAPTURE(t.deg);
        CAPTURE(t.scale);
        CAPTURE(t.hole);
        Img a = sprite(240, 240, t.hole);
        Img b = warp_similarity(a, t.deg, t.scale);
        Pipeline P = auto_pipeline(a, b, &b);
        REQUIRE(P.trace_status == MORPH_OK);
        REQUIRE_MESSAGE(P.pair_status == MORPH_OK, P.diag.message);
        REQUIRE_MESSAGE(P.build_status >= 0, P.diag.message);
        REQUIRE(P.src.size() == (t.hole ? 2u : 1u));
        // the start-point shift is the rotation's: the target's first point is the source's,
        // carried by the similarity (and so for the hole, aligned by the component's similarity)
        V c = {120, 120};
        for (size_t k = 0; k < P.src.size(); ++k) {
            REQUIRE(P.src[k].p.size() == P.dst[k].p.size());
            CHECK(P.src[k].kind == P.dst[k].kind);
            V want = similarity(P.src[k].p[0], t.deg, t.scale, c);
            CHECK(dist(want, P.dst[k].p[0]) < 1.0);
            // and so is every other point's
            double worst = 0;
            for (size_t i = 0; i < P.src[k].p.size(); ++i)
                worst = std::max(worst, dist(similarity(P.src[k].p[i], t.deg, t.scale, c), P.dst[k].p[i]));
            CHECK(worst < 1.5);
        }
        CHECK(P.compared > 5000);
        INFO("PSNR ", P.psnr, " dB over ", P.compared, " pixels");
        CHECK(P.psnr >= 40.0);
    }
}

TEST_CASE("trace: a hole into a hole, two components into two") {
    // a ring into an off-centre, wider ring
    auto ring_a = [](double x, double y) { return std::fabs(std::hypot(x - 60, y - 60) - 28) - 12; };
    auto ring_b = [](double x, double y) {
        double d = std::hypot((x - 66) / 1.2, y - 58) - 30;
        return std::max(d, 14 - std::hypot(x - 70, y - 60));
    };
    Img a = alpha_image(120, 120, ring_a), b = alpha_image(130, 120, ring_b);
    Pipeline P = auto_pipeline(a, b, nullptr);
    REQUIRE_MESSAGE(P.pair_status == MORPH_OK, P.diag.message);
    CHECK_MESSAGE(P.build_status == MORPH_OK, P.diag.message);
    REQUIRE(P.src.size() == 2);
    CHECK(P.src[0].kind == MORPH_BOUNDARY);
    CHECK(P.src[1].kind == MORPH_HOLE);
    CHECK(P.dst[1].kind == MORPH_HOLE);
    // the hole pair is ring_a's hole and ring_b's hole
    for (V q : P.dst[1].p) CHECK(std::fabs(std::hypot(q.x - 70, q.y - 60) - 14) < 0.6);
    for (V q : P.src[1].p) CHECK(std::fabs(std::hypot(q.x - 60, q.y - 60) - 16) < 0.6);

    // two components: a big disc and a small square, moved and scaled in the target
    auto two = [](double dx, double s) {
        return [=](double x, double y) {
            double disc = std::hypot(x - (40 * s + dx), y - 50 * s) - 25 * s;
            double qx = std::fabs(x - (110 * s + dx)) - 12 * s, qy = std::fabs(y - 50 * s) - 12 * s;
            double sq = std::max(qx, qy);
            return std::min(disc, sq);
        };
    };
    Img c = alpha_image(160, 110, two(0, 1)), d = alpha_image(180, 120, two(8, 1.1));
    Pipeline Q = auto_pipeline(c, d, nullptr);
    REQUIRE_MESSAGE(Q.pair_status == MORPH_OK, Q.diag.message);
    CHECK_MESSAGE(Q.build_status == MORPH_OK, Q.diag.message);
    REQUIRE(Q.src.size() == 2);
    for (size_t k = 0; k < 2; ++k) {
        // each pair joins the same component: centroids on the same side of x = 75 (src), 90 (dst)
        V cs = {0, 0}, cd = {0, 0};
        for (V q : Q.src[k].p) cs = cs + (1.0 / Q.src[k].p.size()) * q;
        for (V q : Q.dst[k].p) cd = cd + (1.0 / Q.dst[k].p.size()) * q;
        CHECK((cs.x < 75) == (cd.x < 90));
    }
}

TEST_CASE("trace: pairs whose topology differs are refused with MORPH_ERR_TOPOLOGY naming the outline") {
    auto ring = [](double x, double y) { return std::fabs(std::hypot(x - 50, y - 50) - 25) - 10; };
    auto disc = [](double x, double y) { return std::hypot(x - 52, y - 48) - 33; };
    Img a = alpha_image(100, 100, ring), b = alpha_image(100, 100, disc);
    Pipeline P = auto_pipeline(a, b, nullptr);
    CHECK(P.pair_status == MORPH_ERR_TOPOLOGY);
    CHECK(P.diag.status == MORPH_ERR_TOPOLOGY);
    CHECK(P.diag.side == MORPH_SRC);
    CHECK(P.diag.constraint == 1);  // the hole
    CHECK(std::string(P.diag.message).find("src outline 1") != std::string::npos);
    CHECK(std::string(P.diag.message).find("hole") != std::string::npos);
    // the other way round: the target's hole is named
    Pipeline Q = auto_pipeline(b, a, nullptr);
    CHECK(Q.pair_status == MORPH_ERR_TOPOLOGY);
    CHECK(Q.diag.side == MORPH_DST);
    CHECK(Q.diag.constraint == 1);
    // one component against two
    auto two = [](double x, double y) { return std::min(std::hypot(x - 30, y - 50) - 15, std::hypot(x - 75, y - 50) - 15); };
    Img c = alpha_image(100, 100, two);
    Pipeline R = auto_pipeline(b, c, nullptr);
    CHECK(R.pair_status == MORPH_ERR_TOPOLOGY);
    CHECK(R.diag.side == MORPH_DST);
    CHECK(R.diag.constraint >= 0);
    CHECK(std::string(R.diag.message).find("no partner") != std::string::npos);
}

TEST_CASE("trace: pairing refuses other kinds and degenerate outlines; nothing is appended on failure") {
    Shapes in, out;
    double sq[] = {0, 0, 10, 0, 10, 10, 0, 10};
    double st[] = {2, 2, 8, 8};
    morph_shape_add(in.s, MORPH_BOUNDARY, sq, 4, nullptr, nullptr);
    morph_shape_add(in.d, MORPH_BOUNDARY, sq, 4, nullptr, nullptr);
    morph_shape_add(in.d, MORPH_STROKE, st, 2, nullptr, nullptr);
    morph_diagnostic d;
    CHECK(morph_pair_outlines(in.s, in.d, nullptr, out.s, out.d, &d) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(d.constraint == 1);
    CHECK(d.side == MORPH_DST);
    CHECK(morph_pair_outlines(in.s, in.s, nullptr, out.s, out.s, &d) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(morph_pair_outlines(in.s, nullptr, nullptr, out.s, out.d, &d) == MORPH_ERR_INVALID_ARGUMENT);
    morph_pair_options po = {-1};
    CHECK(morph_pair_outlines(in.s, in.s, &po, out.s, out.d, &d) == MORPH_ERR_INVALID_ARGUMENT);
    double flat[] = {0, 0, 5, 0, 10, 0};
    Shapes deg;
    morph_shape_add(deg.s, MORPH_BOUNDARY, flat, 3, nullptr, nullptr);
    CHECK(morph_pair_outlines(deg.s, in.s, nullptr, out.s, out.d, &d) == MORPH_ERR_DEGENERATE_INPUT);
    // a hole in no boundary
    Shapes h;
    morph_shape_add(h.s, MORPH_HOLE, sq, 4, nullptr, nullptr);
    CHECK(morph_pair_outlines(h.s, in.s, nullptr, out.s, out.d, &d) == MORPH_ERR_HOLE_OUTSIDE);
    CHECK(morph_shape_count(out.s) == 0);
    CHECK(morph_shape_count(out.d) == 0);
    // a square onto itself: exact constraints with equal counts
    CHECK(morph_pair_outlines(in.s, in.s, nullptr, out.s, out.d, &d) == MORPH_OK);
    REQUIRE(morph_shape_count(out.s) == 1);
    morph_constraint_options co;
    int ns = 0, nd = 0;
    morph_shape_get(out.s, 0, nullptr, &ns, nullptr, 0, nullptr, &co);
    morph_shape_get(out.d, 0, nullptr, &nd, nullptr, 0, nullptr, nullptr);
    CHECK(co.exact == 1);
    CHECK(ns == nd);
    CHECK(ns == 10);  // 40 px of perimeter at 4 px
    std::vector<Outline> A = outlines(out.s), B = outlines(out.d);
    for (int i = 0; i < ns; ++i) CHECK(dist(A[0].p[i], B[0].p[i]) < 1e-9);
}

TEST_CASE("trace: pairs resampled near a thin wall get more samples instead of touching") {
    // a square with a square hole, walls 0.9 px thick; started 2 px from a corner, even 4 px
    // samples would cut every outer corner by 1.41 px, past the hole's corner (1.27 px in)
    Shapes in, out;
    double outer[] = {2, 0, 40, 0, 40, 40, 0, 40, 0, 0};
    double inner[] = {0.9, 0.9, 39.1, 0.9, 39.1, 39.1, 0.9, 39.1};
    morph_shape_add(in.s, MORPH_BOUNDARY, outer, 5, nullptr, nullptr);
    morph_shape_add(in.s, MORPH_HOLE, inner, 4, nullptr, nullptr);
    morph_diagnostic d;
    REQUIRE(morph_pair_outlines(in.s, in.s, nullptr, out.s, out.d, &d) == MORPH_OK);
    std::vector<Outline> A = outlines(out.s), B = outlines(out.d);
    REQUIRE(A.size() == 2);
    CHECK(A[0].p.size() > 40);
    CHECK(check_simple_and_disjoint(A) == "");
    CHECK(check_simple_and_disjoint(B) == "");
    MapH m;
    CHECK_MESSAGE(morph_map_build(out.s, out.d, nullptr, &m.m, &d) == MORPH_OK, d.message);
}

TEST_CASE("trace: every allocation goes through the shape's hook; a failing one leaves no trace") {
    Img a = sprite(160, 160, true);
    Img b = warp_similarity(a, 30, 1.1);
    morph_image va = a.view(), vb = b.view();
    // count the allocations of a whole run, then fail each of a spread of them in turn
    long total = 0;
    for (long fail = -1; fail < total || fail == -1; fail += (fail < 0 ? 1 : std::max(1L, total / 40))) {
        Counting c;
        morph_allocator h = c.hook();
        morph_shape *ts = nullptr, *td = nullptr, *ps = nullptr, *pd = nullptr;
        REQUIRE(morph_shape_create(&h, &ts) == MORPH_OK);
        REQUIRE(morph_shape_create(&h, &td) == MORPH_OK);
        REQUIRE(morph_shape_create(&h, &ps) == MORPH_OK);
        REQUIRE(morph_shape_create(&h, &pd) == MORPH_OK);
        const long made = c.allocs;
        c.fail_at = fail < 0 ? -1 : made + fail;
        morph_diagnostic d;
        morph_status s = morph_trace(&va, -1, nullptr, ts, nullptr, &d);
        if (s == MORPH_OK) s = morph_trace(&vb, -1, nullptr, td, nullptr, &d);
        if (s == MORPH_OK) s = morph_pair_outlines(ts, td, nullptr, ps, pd, &d);
        if (fail < 0) {
            CHECK(s == MORPH_OK);
            total = c.allocs - made;
            CHECK(morph_shape_count(ps) == 2);
        } else {
            CHECK((s == MORPH_OK || s == MORPH_ERR_OUT_OF_MEMORY));
            if (s == MORPH_ERR_OUT_OF_MEMORY) CHECK((morph_shape_count(ps) == 0 && morph_shape_count(pd) == 0));
        }
        morph_shape_destroy(ts);
        morph_shape_destroy(td);
        morph_shape_destroy(ps);
        morph_shape_destroy(pd);
        CHECK(c.live == 0);
    }
    CHECK(total > 10);
}
