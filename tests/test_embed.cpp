/* Embedding: whole-picture morphs cover every pixel (the frame rectangle's corners are samples on
 * any spacing), constraints sampled through their corners, and the pixels' byte order. */
#include "doctest.h"
#include "morph.h"

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct Pair {
    morph_shape *s = nullptr, *d = nullptr;
    ~Pair() {
        morph_shape_destroy(s);
        morph_shape_destroy(d);
    }
};

/* A whole-picture pair of W x H with a few moved points well inside. */
std::string frame_text(int W, int H) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "morph 1\nsize %d %d\nframe\npoint\n src %g %g\n dst %g %g\npoint\n src %g %g\n dst %g %g\n", W, H,
                  0.3 * W, 0.4 * H, 0.35 * W, 0.45 * H, 0.7 * W, 0.6 * H, 0.66 * W, 0.57 * H);
    return buf;
}

/* Every pixel of an RGBA frame at t over a transparent background is opaque: the map covers
 * the whole picture. Returns the count of pixels that are not. */
int uncovered(const morph_map *map, int W, int H, double t) {
    std::vector<unsigned char> a((size_t)W * H * 4, 200), b((size_t)W * H * 4, 100), o((size_t)W * H * 4, 7);
    for (size_t i = 0; i < (size_t)W * H; i++) a[4 * i + 3] = b[4 * i + 3] = 255; /* opaque pictures */
    morph_image A = {a.data(), W, H, W * 4, 4}, B = {b.data(), W, H, W * 4, 4}, O = {o.data(), W, H, W * 4, 4};
    morph_render_options ro;
    std::memset(&ro, 0, sizeof ro);
    ro.t = t;
    ro.w = t;
    REQUIRE(morph_render_frame(map, &A, &B, &O, &ro) == MORPH_OK);
    int n = 0;
    for (size_t i = 0; i < (size_t)W * H; i++) n += o[4 * i + 3] != 255;
    return n;
}

} /* namespace */

TEST_CASE("embed: a whole-picture morph covers every pixel, corners included, on any spacing") {
    const int sizes[][2] = {{64, 48}, {97, 61}, {160, 120}, {33, 250}};
    const double spacings[] = {3, 7, 8, 13, 50};
    int built = 0, checked = 0;
    for (auto &sz : sizes)
        for (double sp : spacings) {
            const int W = sz[0], H = sz[1];
            std::string text = frame_text(W, H);
            Pair p;
            morph_diagnostic diag;
            REQUIRE(morph_parse(text.data(), text.size(), 0, 0, nullptr, &p.s, &p.d, nullptr, &diag) == MORPH_OK);
            morph_map_options mo;
            std::memset(&mo, 0, sizeof mo);
            mo.spacing = sp;
            morph_map *map = nullptr;
            INFO("size " << W << "x" << H << ", spacing " << sp);
            REQUIRE(morph_map_build(p.s, p.d, &mo, &map, &diag) == MORPH_OK);
            built++;
            /* the four corners are samples of constraint 0 on both sides */
            const double corner[4][2] = {{0, 0}, {(double)W, 0}, {(double)W, (double)H}, {0, (double)H}};
            for (auto &c : corner)
                for (int side = 0; side < 2; side++) {
                    double r[2] = {-1, -1};
                    REQUIRE(morph_map_point(map, (morph_side)side, c[0], c[1], &r[0], &r[1]) == MORPH_OK);
                    CHECK(r[0] == c[0]);
                    CHECK(r[1] == c[1]);
                }
            for (double t : {0.0, 0.5, 1.0}) {
                CHECK(uncovered(map, W, H, t) == 0);
                checked++;
            }
            morph_map_destroy(map);
        }
    CHECK(built == 20);
    CHECK(checked == 60);
}

TEST_CASE("embed: corners makes every given point a sample, spacing between; both sides must agree") {
    const double sq[8] = {0, 0, 100, 0, 100, 100, 0, 100}, kite[8] = {0, 0, 120, 10, 110, 90, 5, 100};
    for (double sp : {7.0, 30.0, 45.0}) {
        Pair p;
        REQUIRE(morph_shape_create(nullptr, &p.s) == MORPH_OK);
        REQUIRE(morph_shape_create(nullptr, &p.d) == MORPH_OK);
        morph_constraint_options co;
        std::memset(&co, 0, sizeof co);
        co.corners = 1;
        REQUIRE(morph_shape_add(p.s, MORPH_BOUNDARY, sq, 4, &co, nullptr) == MORPH_OK);
        REQUIRE(morph_shape_add(p.d, MORPH_BOUNDARY, kite, 4, &co, nullptr) == MORPH_OK);
        morph_map_options mo;
        std::memset(&mo, 0, sizeof mo);
        mo.spacing = sp;
        morph_map *map = nullptr;
        morph_diagnostic diag;
        REQUIRE(morph_map_build(p.s, p.d, &mo, &map, &diag) == MORPH_OK);
        for (int k = 0; k < 4; k++) {
            double r[2];
            REQUIRE(morph_map_point(map, MORPH_SRC, sq[2 * k], sq[2 * k + 1], &r[0], &r[1]) == MORPH_OK);
            CHECK(r[0] == kite[2 * k]);
            CHECK(r[1] == kite[2 * k + 1]);
        }
        morph_map_destroy(map);
    }
    /* corners on one side only is a mismatch */
    Pair p;
    REQUIRE(morph_shape_create(nullptr, &p.s) == MORPH_OK);
    REQUIRE(morph_shape_create(nullptr, &p.d) == MORPH_OK);
    morph_constraint_options co;
    std::memset(&co, 0, sizeof co);
    co.corners = 1;
    REQUIRE(morph_shape_add(p.s, MORPH_BOUNDARY, sq, 4, &co, nullptr) == MORPH_OK);
    REQUIRE(morph_shape_add(p.d, MORPH_BOUNDARY, kite, 4, nullptr, nullptr) == MORPH_OK);
    morph_map *map = nullptr;
    morph_diagnostic diag;
    CHECK(morph_map_build(p.s, p.d, nullptr, &map, &diag) == MORPH_ERR_MISMATCH);
    CHECK(map == nullptr);
    CHECK(diag.constraint == 0);
}
