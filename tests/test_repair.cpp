// Tests of the automatic fold-over repair (issue 7): a generated corpus of valid shape pairs
// whose copied connectivity folds must all map, fold-free, with exact feature correspondence;
// without repair they must fail with a fold-over diagnostic that lists triangles that really
// are inverted; pairs with no feature-preserving bijection get the topology (or validation)
// status.
#include "doctest.h"

#include "morph.h"

#include "fold_pairs.h"
#include "check_map.h"

using namespace fold_pairs;

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

namespace {


// ------------------------------------------------------------------------------------------
// Reading a map back and checking it

struct Coarse {
    morph_map_info info{};
    std::vector<V> s, d;
    std::vector<int> tri, patch;
};

Coarse get_coarse(const morph_map *m) {
    Coarse c;
    REQUIRE(morph_map_get_info(m, &c.info) == MORPH_OK);
    int ns = c.info.num_samples, nt = c.info.num_coarse_triangles;
    REQUIRE(ns > 0);
    REQUIRE(nt > 0);
    std::vector<double> s(2 * ns), d(2 * ns);
    c.tri.resize(3 * nt);
    c.patch.resize(nt);
    REQUIRE(morph_map_copy_coarse(m, s.data(), d.data(), c.tri.data(), c.patch.data()) == MORPH_OK);
    for (int i = 0; i < ns; ++i) c.s.push_back({s[2 * i], s[2 * i + 1]}), c.d.push_back({d[2 * i], d[2 * i + 1]});
    return c;
}

struct Verdict {
    int inverted[2] = {0, 0};    // dense triangles turning over when carried across
    int degenerate[2] = {0, 0};  // dense triangles with no area on their own side
    double feature_error = 0;    // largest, both ways, through morph_map_point
    int point_refused = 0;       // samples morph_map_point refused
    double area_mismatch = 0;    // relative: carried-over dense area vs the other side's region
    std::string first;
};

Verdict judge(const morph_map *m, const Coarse &C) {
    Verdict v;
    double region[2] = {0, 0};
    for (size_t t = 0; t < C.tri.size(); t += 3) {
        int a = C.tri[t], b = C.tri[t + 1], c = C.tri[t + 2];
        region[0] += 0.5 * cross(C.s[b] - C.s[a], C.s[c] - C.s[a]);
        region[1] += 0.5 * cross(C.d[b] - C.d[a], C.d[c] - C.d[a]);
    }
    for (int side = 0; side < 2; ++side) {
        int nv = C.info.num_dense_vertices[side], nt = C.info.num_dense_triangles[side];
        REQUIRE(nv > 0);
        REQUIRE(nt > 0);
        std::vector<double> xy(2 * nv), mp(2 * nv);
        std::vector<int> tri(3 * nt);
        REQUIRE(morph_map_copy_dense(m, (morph_side)side, xy.data(), tri.data(), mp.data(), nullptr) == MORPH_OK);
        auto P = [&](const std::vector<double> &a, int i) { return V{a[2 * i], a[2 * i + 1]}; };
        int pos = 0, neg = 0;
        for (int t = 0; t < nt; ++t) {
            int o = orient(P(xy, tri[3 * t]), P(xy, tri[3 * t + 1]), P(xy, tri[3 * t + 2]));
            pos += o > 0, neg += o < 0, v.degenerate[side] += o == 0;
        }
        int s = pos >= neg ? 1 : -1;
        double carried = 0;
        for (int t = 0; t < nt; ++t) {
            V a = P(mp, tri[3 * t]), b = P(mp, tri[3 * t + 1]), c = P(mp, tri[3 * t + 2]);
            if (orient(a, b, c) != s) {
                if (!v.inverted[0] && !v.inverted[1])
                    v.first = "side " + std::to_string(side) + " triangle " + std::to_string(t) + " carried to " +
                              fmt(a) + " " + fmt(b) + " " + fmt(c);
                v.inverted[side]++;
            }
            carried += 0.5 * cross(b - a, c - a);
        }
        double other = std::fabs(region[1 - side]);
        v.area_mismatch = std::max(v.area_mismatch, std::fabs(s * carried - other) / other);
    }
    for (int side = 0; side < 2; ++side) {
        const std::vector<V> &P = side ? C.d : C.s, &Q = side ? C.s : C.d;
        for (size_t i = 0; i < P.size(); ++i) {
            double x, y;
            if (morph_map_point(m, (morph_side)side, P[i].x, P[i].y, &x, &y) != MORPH_OK) {
                v.point_refused++;
                continue;
            }
            v.feature_error = std::max(v.feature_error, dist({x, y}, Q[i]));
        }
    }
    return v;
}

void check_verdict(const Verdict &v) {
    INFO(v.first);
    CHECK(v.inverted[0] == 0);
    CHECK(v.inverted[1] == 0);
    CHECK(v.degenerate[0] == 0);
    CHECK(v.degenerate[1] == 0);
    CHECK(v.point_refused == 0);
    CHECK(v.feature_error < 1e-4);
    CHECK(v.area_mismatch < 1e-7);
}

// The independent checker of tests/check_map.h on a map built from the pair (after any repair
// layer, L3 included: it needs no coarse mesh).
void check_independent(const morph_map *m, const Pair &p) {
    Shapes sh;
    REQUIRE(make_shapes(p, sh) == MORPH_OK);
    check_map::Report r = check_map::check(m, sh.s, sh.d);
    CHECK_MESSAGE(r.ok(), "independent check: " << r.failures);
}

std::string describe(const Pair &p) {
    std::string s;
    char b[96];
    for (const Con &c : p.c) {
        std::snprintf(b, sizeof b, "[kind %d, %zu points, first src %s dst %s] ", (int)c.kind, c.src.size(),
                      fmt(c.src[0]).c_str(), fmt(c.dst[0]).c_str());
        s += b;
    }
    return s;
}

// Builds a pair expected to be valid: it must map, fold-free, features exact.
void expect_maps(const Pair &p, const char *what) {
    INFO(std::string(what));
    std::string why;
    REQUIRE_MESSAGE(valid_pair(p, &why), "the test's own pair is invalid: " << why);
    MapH m;
    morph_diagnostic d;
    morph_status st = build(p, nullptr, m, &d);
    INFO("diag: " << d.message);
    CHECK(st == MORPH_OK);
    if (st != MORPH_OK) return;  // a check, not a requirement: the other pairs still run
    Coarse C = get_coarse(m.m);
    Verdict v = judge(m.m, C);
    check_verdict(v);
    check_independent(m.m, p);
    CHECK(C.info.inverted_dense == 0);
    // every feature point is a sample of the map, paired with its own target (a pushed point too)
    for (const Con &c : p.c) {
        if (c.kind != MORPH_POINT) continue;
        bool found = false;
        for (size_t i = 0; i < C.s.size() && !found; ++i)
            found = C.s[i].x == c.src[0].x && C.s[i].y == c.src[0].y && C.d[i].x == c.dst[0].x && C.d[i].y == c.dst[0].y;
        CHECK_MESSAGE(found, "point " << fmt(c.src[0]) << " -> " << fmt(c.dst[0]) << " is not a sample pair of the map");
    }
    MESSAGE(std::string(what) << ": inverted_coarse " << C.info.inverted_coarse << ", by layer " << C.info.repaired_by_layer[0]
                 << "/" << C.info.repaired_by_layer[1] << "/" << C.info.repaired_by_layer[2] << "/"
                 << C.info.repaired_by_layer[3] << "/" << C.info.repaired_by_layer[4]);
}

// Builds a pair with no feature-preserving bijection: one of the statuses, no map, a diagnostic.
void expect_refused(const Pair &p, std::initializer_list<morph_status> ok, int constraint, const char *what) {
    INFO(std::string(what));
    for (int no_repair = 0; no_repair < 2; ++no_repair) {
        morph_map_options o{};
        o.no_repair = no_repair;
        MapH m;
        morph_diagnostic d;
        morph_status st = build(p, &o, m, &d);
        INFO("no_repair " << no_repair << ", status " << std::string(morph_status_string(st)) << ", diag: " << d.message);
        // without repair the fold-over may be found before the topology (L0 is a repair layer)
        bool allowed = std::find(ok.begin(), ok.end(), st) != ok.end() || (no_repair && st == MORPH_ERR_FOLDOVER);
        CHECK(allowed);
        CHECK(m.m == nullptr);
        if (st < 0) {
            CHECK(d.status == st);
            CHECK(std::strlen(d.message) > 0);
            if (constraint >= 0 && st != MORPH_ERR_FOLDOVER)
                CHECK((d.constraint == constraint || d.other_constraint == constraint));
        }
    }
}


}  // namespace

// ==========================================================================================

// Every folding pair of the corpus must map. Seed 283 is the hard one: a feature point has to pass
// round the free end of a stroke to reach its target, which no shared connectivity carries; the
// map is built without it and the point is pushed in (the travelling-point retry).
// A bound on the corpus' time, so that a repair that hangs fails the test instead of the run;
// a sanitizer build is about six times slower.
#if defined(__SANITIZE_ADDRESS__)
const double kCorpusSeconds = 120;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
const double kCorpusSeconds = 120;
#else
const double kCorpusSeconds = 30;
#endif
#else
const double kCorpusSeconds = 30;
#endif

TEST_CASE("repair: a generated corpus of folding pairs all maps") {
    const int want = 200, max_attempts = 3000;
    int kept = 0, invalid = 0, no_fold = 0, attempts = 0, unexpected = 0;
    int built = 0, fully_clean = 0, refused_after_repair = 0;
    long layer_total[5] = {0, 0, 0, 0, 0};
    int layer_pairs[5] = {0, 0, 0, 0, 0};
    long inverted_total = 0;
    int per_type[3] = {0, 0, 0};
    double ms_no_repair = 0, ms_repair = 0;
    auto t0 = std::chrono::steady_clock::now();
    bool out_of_time = false;
    for (uint64_t seed = 1; kept < want && attempts < max_attempts; ++seed) {
        if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > kCorpusSeconds) {
            out_of_time = true;
            break;
        }
        ++attempts;
        Pair p = generate(seed);
        std::string why;
        if (!valid_pair(p, &why)) {
            ++invalid;
            continue;
        }
        const double spacings[] = {4, 6, 8};
        morph_map_options o{};
        o.spacing = spacings[seed % 3 == 2 ? 1 : (seed / 3) % 3];
        o.no_repair = 1;
        MapH m0;
        morph_diagnostic d0;
        auto a0 = std::chrono::steady_clock::now();
        morph_status st0 = build(p, &o, m0, &d0);
        ms_no_repair += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a0).count();
        CAPTURE(seed);
        if (st0 == MORPH_OK) {
            // no fold reported: then the copied coarse mesh really has none
            ++no_fold;
            Coarse C = get_coarse(m0.m);
            int inv = 0;
            for (size_t t = 0; t < C.tri.size(); t += 3)
                if (orient(C.d[C.tri[t]], C.d[C.tri[t + 1]], C.d[C.tri[t + 2]]) <= 0) ++inv;
            CHECK_MESSAGE(inv == 0, "no_repair build succeeded with inverted coarse target triangles");
            CHECK(C.info.inverted_coarse == 0);
            continue;
        }
        if (st0 != MORPH_ERR_FOLDOVER || d0.inverted_count <= 0) {
            // a fold-over status must come with the inverted triangles; without any, the
            // copied mesh did not fold and a valid pair was refused
            ++unexpected;
            CHECK_MESSAGE(false, "valid pair refused without repair: " << std::string(morph_status_string(st0)) << ": " << d0.message
                                                                       << " | " << describe(p));
            continue;
        }
        ++kept;
        per_type[seed % 3]++;
        CHECK(m0.m == nullptr);
        CHECK(d0.status == MORPH_ERR_FOLDOVER);
        // with repair
        o.no_repair = 0;
        MapH m;
        morph_diagnostic d;
        auto a1 = std::chrono::steady_clock::now();
        morph_status st = build(p, &o, m, &d);
        ms_repair += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a1).count();
        if (st != MORPH_OK) {
            // not repaired: then L4's report, a fold-over naming inverted triangles
            ++refused_after_repair;
            WARN_MESSAGE(false, "folding pair not repaired: " << std::string(morph_status_string(st)) << ": " << d.message
                                                               << " | spacing " << o.spacing << " | " << describe(p));
            CHECK(st == MORPH_ERR_FOLDOVER);
            CHECK(d.inverted_count > 0);
            CHECK(m.m == nullptr);
        }
        if (st != MORPH_OK && std::getenv("MORPH_DUMP")) {
            // MORPH_DUMP=DIR keeps each pair that fails here as DIR/fail_SEED.morph, for `morph mesh`
            std::string fn = std::string(std::getenv("MORPH_DUMP")) + "/fail_" + std::to_string(seed) + ".morph";
            FILE *f = std::fopen(fn.c_str(), "w");
            if (!f) continue;
            const char *names[] = {"boundary", "hole", "loop", "circle", "stroke", "point"};
            std::fprintf(f, "morph 1\n# spacing %g\n", o.spacing);
            for (const Con &c : p.c) {
                std::fprintf(f, "%s%s%s\n", names[c.kind], c.opt.exact ? " exact" : "", c.opt.samples ? (" samples=" + std::to_string(c.opt.samples)).c_str() : "");
                for (int side = 0; side < 2; side++) {
                    std::fprintf(f, "  %s", side ? "dst" : "src");
                    for (V v : side ? c.dst : c.src) std::fprintf(f, " %.17g %.17g", v.x, v.y);
                    std::fprintf(f, "\n");
                }
            }
            std::fclose(f);
        }
        if (st != MORPH_OK) continue;
        ++built;
        Coarse C = get_coarse(m.m);
        // the fold-over list names triangles (source connectivity, same samples) that really are inverted
        CHECK(C.info.inverted_coarse == d0.inverted_count);
        int listed = std::min(d0.inverted_count, MORPH_DIAG_MAX_TRIANGLES), bad_list = 0;
        int ns = (int)C.s.size();
        for (int k = 0; k < listed; ++k) {
            const int *sm = d0.inverted[k].samples;
            if (sm[0] < 0 || sm[1] < 0 || sm[2] < 0 || sm[0] >= ns || sm[1] >= ns || sm[2] >= ns) {
                ++bad_list;
                continue;
            }
            V s0 = C.s[sm[0]], s1 = C.s[sm[1]], s2 = C.s[sm[2]];
            V q0 = C.d[sm[0]], q1 = C.d[sm[1]], q2 = C.d[sm[2]];
            // inverted or degenerate relative to the source, whatever order the samples are listed in
            int os = orient(s0, s1, s2), od = orient(q0, q1, q2);
            // flat counts as folded: area at most 1e-9 of the longest edge squared (morph.h)
            double lmax = std::max(dist(q0, q1), std::max(dist(q1, q2), dist(q2, q0)));
            bool flat = 0.5 * std::fabs(cross(q1 - q0, q2 - q0)) <= 1e-9 * lmax * lmax;
            bool ok = os != 0 && (os * od <= 0 || flat);
            const double *xy = d0.inverted[k].xy;
            ok = ok && dist({xy[0], xy[1]}, q0) < 1e-9 && dist({xy[2], xy[3]}, q1) < 1e-9 && dist({xy[4], xy[5]}, q2) < 1e-9;
            ok = ok && d0.inverted[k].triangle >= 0;
            if (!ok) ++bad_list;
        }
        CHECK_MESSAGE(bad_list == 0, bad_list << " of " << listed << " listed triangles are not inverted target triangles");
        Verdict v = judge(m.m, C);
        {
            INFO("spacing " << o.spacing << " | " << describe(p));
            check_independent(m.m, p);
        }
        if (v.inverted[0] || v.inverted[1] || v.degenerate[0] || v.degenerate[1] || v.point_refused ||
            v.feature_error >= 1e-4 || v.area_mismatch >= 1e-7) {
            INFO("spacing " << o.spacing << " | " << describe(p));
            check_verdict(v);
        } else {
            ++fully_clean;
        }
        CHECK(C.info.inverted_dense == 0);
        CHECK(C.info.max_feature_error < 1e-4);
        CHECK(C.info.inverted_coarse > 0);
        CHECK(C.info.repaired_by_layer[0] == 0);  // L0 only refuses
        CHECK(C.info.repaired_by_layer[4] == 0);  // L4 only reports: never on a success
        int fixed = C.info.repaired_by_layer[1] + C.info.repaired_by_layer[2] + C.info.repaired_by_layer[3];
        CHECK(fixed > 0);
        inverted_total += C.info.inverted_coarse;
        for (int k = 0; k < 5; ++k) {
            layer_total[k] += C.info.repaired_by_layer[k];
            layer_pairs[k] += C.info.repaired_by_layer[k] > 0;
        }
    }
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    MESSAGE("fold-over corpus: " << attempts << " generated, " << invalid << " rejected as invalid, " << no_fold
                                 << " did not fold, " << unexpected << " refused, " << kept << " folded (types "
                                 << per_type[0] << "/" << per_type[1] << "/" << per_type[2] << "), " << built
                                 << " repaired, " << fully_clean << " passed every check");
    MESSAGE("inverted coarse triangles before repair: " << inverted_total << "; fixed by layer L0..L4: " << layer_total[0]
                                                        << " / " << layer_total[1] << " / " << layer_total[2] << " / "
                                                        << layer_total[3] << " / " << layer_total[4]
                                                        << "; pairs using each layer: " << layer_pairs[0] << " / "
                                                        << layer_pairs[1] << " / " << layer_pairs[2] << " / "
                                                        << layer_pairs[3] << " / " << layer_pairs[4]);
    MESSAGE("time: " << secs << " s in all, builds without repair " << ms_no_repair << " ms, with repair " << ms_repair
                     << " ms");
    CHECK_FALSE(out_of_time);
    CHECK(kept >= want);
    CHECK(built + refused_after_repair == kept);
    CHECK(refused_after_repair == 0);
    CHECK(fully_clean == built);
    CHECK(unexpected == 0);
    // every layer that changes the mesh took part
    CHECK(layer_pairs[1] > 0);
    CHECK(layer_pairs[2] > 0);
    CHECK(layer_pairs[3] > 0);
}

TEST_CASE("repair L3: a fold next to a stroke end that L2 cannot absorb is untangled") {
    // seed 257 of the corpus: a bent bunny ear brings a stroke's end against the outline; the
    // triangle between them cannot join a polygon patch (the stroke end would be inside it)
    Pair p = generate(257);
    std::string why;
    REQUIRE(valid_pair(p, &why));
    morph_map_options o{};
    o.spacing = 6;
    o.no_repair = 1;
    MapH m0;
    morph_diagnostic d0;
    REQUIRE(build(p, &o, m0, &d0) == MORPH_ERR_FOLDOVER);
    o.no_repair = 0;
    MapH m;
    morph_diagnostic d;
    morph_status st = build(p, &o, m, &d);
    INFO("diag: " << d.message);
    REQUIRE(st == MORPH_OK);
    Coarse C = get_coarse(m.m);
    CHECK(C.info.repaired_by_layer[3] > 0);
    CHECK(C.info.inverted_dense == 0);
    check_verdict(judge(m.m, C));
    check_independent(m.m, p);
}

TEST_CASE("repair L2: a region that reaches a loop sample from the outline is judged with the loop's angle") {
    // A blob turned by 0.1 rad with two strokes, a point and a loop that are not: sampled at 2 px,
    // three consecutive outline samples straddle a source corner but lie on one straight target
    // segment (a flat coarse ear). Its neighbour is a long coarse triangle up to a loop sample,
    // so every region grown from the ear has that sample on its rim; L2 used to refuse any rim
    // vertex that touches a loop patch, and the map failed with a fold-over.
    for (double spacing : {2.0, 4.0}) {
        morph_shape *a = nullptr, *b = nullptr;
        REQUIRE(morph_shape_create(nullptr, &a) == MORPH_OK);
        REQUIRE(morph_shape_create(nullptr, &b) == MORPH_OK);
        REQUIRE(add_feature_blob(a, false, 130, 130, 110));
        REQUIRE(add_feature_blob(b, true, 130, 130, 110));
        morph_map_options o{};
        o.spacing = spacing;
        morph_map *m = nullptr;
        morph_diagnostic d{};
        morph_status st = morph_map_build(a, b, &o, &m, &d);
        INFO("spacing " << spacing << " diag: " << d.message);
        REQUIRE(st == MORPH_OK);
        Coarse C = get_coarse(m);
        CHECK(C.info.inverted_coarse > 0);
        CHECK(C.info.repaired_by_layer[2] > 0);
        CHECK(C.info.inverted_dense == 0);
        CHECK(C.info.max_feature_error < 1e-4);
        check_verdict(judge(m, C));
        check_map::Report rep = check_map::check(m, a, b);
        CHECK_MESSAGE(rep.ok(), "independent check: " << rep.failures);
        morph_map_destroy(m);
        morph_shape_destroy(a);
        morph_shape_destroy(b);
    }
}

TEST_CASE("repair: the generator's targets are valid and its checker catches invalid ones") {
    // the checker itself: a crossing, a point outside, a reversed orientation, a stroke leaving
    Pair p;
    Poly sq = {{0, 0}, {100, 0}, {100, 100}, {0, 100}};
    p.add(MORPH_BOUNDARY, sq, sq);
    p.add(MORPH_STROKE, {{20, 50}, {80, 50}}, {{20, 50}, {80, 50}});
    p.add(MORPH_POINT, {{50, 20}}, {{50, 20}});
    std::string why;
    CHECK(valid_pair(p, &why));
    Pair q = p;
    q.c[1].dst = {{50, 10}, {50, 90}};
    CHECK_FALSE(valid_pair(q, &why));  // runs through the point
    q = p;
    q.c[2].dst = {{150, 20}};
    CHECK_FALSE(valid_pair(q, &why));
    q = p;
    q.c[0].dst = {{0, 0}, {0, 100}, {100, 100}, {100, 0}};
    CHECK_FALSE(valid_pair(q, &why));
    q = p;
    q.c[1].dst = {{20, 50}, {100, 100}};  // ends on a boundary vertex but from outside the wedge? (inside: valid)
    CHECK(valid_pair(q, &why));
    q.c[1].dst = {{-20, 150}, {0, 100}};
    CHECK_FALSE(valid_pair(q, &why));
    q = p;
    q.c[0].dst = {{0, 0}, {100, 0}, {0, 100}, {100, 100}};
    CHECK_FALSE(valid_pair(q, &why));
    // the generator produces mostly valid pairs of every type
    int valid[3] = {0, 0, 0};
    for (uint64_t seed = 1; seed <= 90; ++seed) valid[seed % 3] += valid_pair(generate(seed), &why);
    MESSAGE("valid generated pairs per type (of 30): " << valid[0] << " / " << valid[1] << " / " << valid[2]);
    for (int t = 0; t < 3; ++t) CHECK(valid[t] >= 10);
}

// Pairs no feature-preserving bijection joins: each must be refused with the status that says why
TEST_CASE("repair: impossible pairs get the topology or the validation status") {
    Poly big = circle_poly({200, 200}, 150, 64);
    SUBCASE("a point moving from inside the shape into a hole") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly h = circle_poly({200, 200}, 40, 24);
        p.add(MORPH_HOLE, h, h);
        p.add(MORPH_POINT, {{200, 300}}, {{200, 210}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY, MORPH_ERR_OUTSIDE_SHAPE}, 2, "point into a hole");
    }
    SUBCASE("a point moving from one boundary to another") {
        Pair p;
        Poly a = circle_poly({100, 200}, 60, 32), b = circle_poly({300, 200}, 60, 32);
        p.add(MORPH_BOUNDARY, a, a);
        p.add(MORPH_BOUNDARY, b, b);
        p.add(MORPH_POINT, {{100, 200}}, {{300, 200}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, 2, "point to another boundary");
    }
    SUBCASE("a point moving from an island to the ring around its hole") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly h = circle_poly({200, 200}, 80, 40), isl = circle_poly({200, 200}, 40, 24);
        p.add(MORPH_HOLE, h, h);
        p.add(MORPH_BOUNDARY, isl, isl);
        p.add(MORPH_POINT, {{200, 200}}, {{200, 320}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, 3, "island to ring");
    }
    SUBCASE("a point moving out of a loop") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly l = circle_poly({200, 200}, 50, 24);
        p.add(MORPH_LOOP, l, l);
        p.add(MORPH_POINT, {{200, 200}}, {{200, 300}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, 2, "point out of a loop");
    }
    SUBCASE("a stroke moving into a loop") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly l = circle_poly({200, 200}, 50, 24);
        p.add(MORPH_LOOP, l, l);
        p.add(MORPH_STROKE, {{150, 300}, {250, 300}}, {{180, 200}, {220, 200}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, 2, "stroke into a loop");
    }
    SUBCASE("a stroke crossing another in the target") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        p.add(MORPH_STROKE, {{120, 180}, {280, 180}}, {{120, 180}, {280, 180}});
        p.add(MORPH_STROKE, {{120, 240}, {280, 240}}, {{120, 240}, {280, 120}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY, MORPH_ERR_INTERSECTING_CONSTRAINTS}, 2, "strokes crossing");
    }
    SUBCASE("a loop with reversed orientation, exact points") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly l = circle_poly({200, 200}, 50, 12), r = l;
        std::reverse(r.begin() + 1, r.end());  // same first point, the other way round
        Con &c = p.add(MORPH_LOOP, l, r);
        c.opt.exact = 1;
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, 1, "reversed exact loop");
    }
    SUBCASE("a loop with reversed orientation") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly l = circle_poly({200, 200}, 50, 12), r = l;
        std::reverse(r.begin() + 1, r.end());
        p.add(MORPH_LOOP, l, r);
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, 1, "reversed loop");
    }
    SUBCASE("three strokes meeting at a point, in the other cyclic order") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        V o{200, 200};
        auto arm = [&](double deg) {
            double a = deg * kPi / 180;
            return V{o.x + 60 * std::cos(a), o.y + 60 * std::sin(a)};
        };
        p.add(MORPH_STROKE, {o, arm(0)}, {o, arm(0)});
        p.add(MORPH_STROKE, {o, arm(120)}, {o, arm(240)});
        p.add(MORPH_STROKE, {o, arm(240)}, {o, arm(120)});
        expect_refused(p, {MORPH_ERR_TOPOLOGY}, -1, "cyclic order");
    }
    SUBCASE("a stroke ending on the boundary on one side only") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        p.add(MORPH_STROKE, {{200, 200}, big[0]}, {{200, 200}, {300, 200}});
        expect_refused(p, {MORPH_ERR_TOPOLOGY, MORPH_ERR_MISMATCH}, 1, "junction on one side");
    }
}

TEST_CASE("repair L4: a fold-over names a target sample to move, and moving it unfolds triangles") {
    // Every constraint keeps its given points (exact) and no two share one, so sample k is the
    // k-th given point in the order added: the suggestion can be applied to the input itself.
    int tried = 0, applied = 0;
    for (uint64_t seed = 1; seed <= 40; ++seed) {
        Rng g(seed * 7919);
        Pair p;
        Poly oct;
        for (int i = 0; i < 8; ++i) oct.push_back({200 + 150 * std::cos(i * kPi / 4), 200 + 150 * std::sin(i * kPi / 4)});
        Con &b = p.add(MORPH_BOUNDARY, oct, oct);
        b.opt.exact = 1;
        for (int i = 0; i < 4; ++i) {
            V a{120 + 160 * g.uni(), 120 + 160 * g.uni()}, z{120 + 160 * g.uni(), 120 + 160 * g.uni()};
            p.add(MORPH_POINT, {a}, {z});
        }
        morph_map_options o{};
        o.no_repair = 1;
        MapH m;
        morph_diagnostic d;
        morph_status st = build(p, &o, m, &d);
        if (st != MORPH_ERR_FOLDOVER || d.inverted_count == 0) continue;
        if (std::strstr(d.message, "dense")) continue;  // a dense fold-over carries no suggestion
        ++tried;
        CAPTURE(seed);
        INFO("diag: " << d.message);
        if (d.suggest_sample < 0) continue;
        int k = d.suggest_sample;
        REQUIRE(k < 12);
        CHECK(std::strstr(d.message, "try moving target sample") != nullptr);
        Pair q = p;
        if (k < 8) q.c[0].dst[(size_t)k] = {d.suggest_x, d.suggest_y};
        else q.c[(size_t)(k - 7)].dst[0] = {d.suggest_x, d.suggest_y};
        MapH m2;
        morph_diagnostic d2;
        morph_status st2 = build(q, &o, m2, &d2);
        INFO("after the move: " << d2.message);
        // the move either leaves fewer coarse fold-overs or none at all (other statuses mean the
        // moved sample left its region, which the count does not cover)
        if (st2 == MORPH_ERR_FOLDOVER && !std::strstr(d2.message, "dense")) CHECK(d2.inverted_count < d.inverted_count);
        else if (st2 != MORPH_OK) continue;
        ++applied;
    }
    MESSAGE(tried << " coarse fold-overs, " << applied << " suggestions applied");
    CHECK(tried >= 10);
    CHECK(applied * 2 >= tried);
}

// A point that travels round another feature: the map is built without it, then it is pushed
// along a path that crosses no feature (the retry after a fold no connectivity repairs).
TEST_CASE("repair: travelling points and other pairs that need more than another connectivity") {
    Poly big = circle_poly({200, 200}, 150, 64);
    SUBCASE("a point crossing a stroke it was near") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        p.add(MORPH_STROKE, {{140, 200}, {260, 200}}, {{140, 200}, {260, 200}});
        p.add(MORPH_POINT, {{200, 197}}, {{200, 203}});
        expect_maps(p, "point across a stroke");
    }
    SUBCASE("two points swapping places") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        p.add(MORPH_POINT, {{150, 200}}, {{250, 200}});
        p.add(MORPH_POINT, {{250, 200}}, {{150, 200}});
        expect_maps(p, "swap");
    }
    SUBCASE("a feature point inside a loop moves across it") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly l = circle_poly({200, 200}, 60, 32);
        p.add(MORPH_LOOP, l, l);
        p.add(MORPH_POINT, {{170, 200}}, {{235, 205}});
        expect_maps(p, "point inside a loop");
    }
    SUBCASE("an ear folded flat against the head") {
        Pair p;
        Poly o, d;
        // a body with one ear of width 12 and length 120, folded by 170 degrees over the body
        for (int i = 0; i <= 40; ++i) {
            double a = kPi * (-0.45 + 1.9 * i / 40.0);  // all round but a gap at the top
            o.push_back({200 + 60 * std::cos(a), 260 + 60 * std::sin(a)});
        }
        V bl = o.back(), br = o.front();  // ear base: x from bl.x to br.x
        for (double y = bl.y - 10; y > 80; y -= 10) o.push_back({bl.x, y});
        for (double y = 80; y < br.y - 5; y += 10) o.push_back({br.x, y});
        std::string why;
        double xp = 0.5 * (bl.x + br.x), yp = std::min(bl.y, br.y);
        double kap = 2.9 / (yp - 80);
        auto bend = [&](V q) {
            if (q.y >= yp) return q;
            double sl = q.x - xp, h = yp - q.y, rho = 1 / kap, phi = kap * h;
            return V{xp + rho - (rho - sl) * std::cos(phi), yp - (rho - sl) * std::sin(phi)};
        };
        for (V v : o) d.push_back(bend(v));
        p.add(MORPH_BOUNDARY, o, d);
        p.add(MORPH_POINT, {{xp, 120}}, {bend({xp, 120})});
        if (valid_pair(p, &why))
            expect_maps(p, "folded ear");
        else
            MESSAGE("folded ear: the test's own target is invalid (" << why << "), skipped");
    }
}

TEST_CASE("repair: a travelling point's push keeps to max_vertices") {
    Poly big = circle_poly({200, 200}, 150, 64);
    Pair with, without;
    for (Pair *p : {&with, &without}) {
        p->add(MORPH_BOUNDARY, big, big);
        p->add(MORPH_STROKE, {{140, 200}, {260, 200}}, {{140, 200}, {260, 200}});
    }
    with.add(MORPH_POINT, {{200, 197}}, {{200, 203}});
    MapH base, full;
    morph_diagnostic d;
    REQUIRE(build(without, nullptr, base, &d) == MORPH_OK);
    REQUIRE(build(with, nullptr, full, &d) == MORPH_OK);
    morph_map_info bi{}, fi{};
    morph_map_get_info(base.m, &bi);
    morph_map_get_info(full.m, &fi);
    REQUIRE(fi.num_dense_vertices[0] > bi.num_dense_vertices[0] + 100);  // the push adds vertices
    // a limit the first attempt and the map without the point meet, but the pushed map does not:
    // no success over the limit, the first attempt's fold-over report instead
    morph_map_options o{};
    o.max_vertices = fi.num_dense_vertices[0] - 1;
    MapH m;
    morph_status st = build(with, &o, m, &d);
    CHECK(st == MORPH_ERR_FOLDOVER);
    CHECK(d.inverted_count > 0);
    CHECK(m.m == nullptr);
}

// Known limitation: a point whose path round a hole is long (the pushed pieces' cuts pile up into
// slivers that fail the exact check), and a stroke that turns half round (no point to push: the
// stroke itself would have to travel). The documented outcome either way: a success that passes
// the independent checker, or MORPH_ERR_FOLDOVER with the L4 report (inverted target triangles
// listed, a suggested move that is a sample inside the shape, or -1).
void expect_maps_or_reports(const Pair &p, const char *what) {
    INFO(std::string(what));
    std::string why;
    REQUIRE_MESSAGE(valid_pair(p, &why), "the test's own pair is invalid: " << why);
    MapH m;
    morph_diagnostic d;
    morph_status st = build(p, nullptr, m, &d);
    INFO("status " << morph_status_string(st) << ", diag: " << d.message);
    REQUIRE((st == MORPH_OK || st == MORPH_ERR_FOLDOVER));
    if (st == MORPH_OK) {
        check_independent(m.m, p);
        return;
    }
    CHECK(m.m == nullptr);
    CHECK(d.status == MORPH_ERR_FOLDOVER);
    REQUIRE(d.inverted_count > 0);
    int listed = std::min(d.inverted_count, MORPH_DIAG_MAX_TRIANGLES);
    for (int k = 0; k < listed; ++k) {
        const double *xy = d.inverted[k].xy;
        V a{xy[0], xy[1]}, b{xy[2], xy[3]}, c{xy[4], xy[5]};
        double l = std::max(dot(b - a, b - a), std::max(dot(c - b, c - b), dot(a - c, a - c)));
        // inverted or flat (morph.h: an area of at most 1e-9 of the longest edge squared)
        bool folded = orient(a, b, c) <= 0 || 0.5 * cross(b - a, c - a) <= 1e-9 * l;
        CHECK_MESSAGE(folded, "listed triangle " << k << " is not folded in the target: " << fmt(a) << fmt(b) << fmt(c));
        CHECK(d.inverted[k].triangle >= 0);
    }
    CHECK(d.suggest_sample >= -1);
    if (d.suggest_sample >= 0) {
        CHECK(std::isfinite(d.suggest_x));
        CHECK(std::isfinite(d.suggest_y));
        CHECK(winding(p.c[0].dst, {d.suggest_x, d.suggest_y}) != 0);
    }
}

TEST_CASE("repair: a long travel round a hole and a stroke turned round") {
    Poly big = circle_poly({200, 200}, 150, 64);
    SUBCASE("a point moving round a hole to its far side") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        Poly h = circle_poly({200, 200}, 50, 24);
        p.add(MORPH_HOLE, h, h);
        p.add(MORPH_POINT, {{200, 290}}, {{200, 110}});
        expect_maps_or_reports(p, "point round a hole");
    }
    SUBCASE("a stroke turned half round inside a fixed outline") {
        Pair p;
        p.add(MORPH_BOUNDARY, big, big);
        p.add(MORPH_STROKE, {{150, 200}, {200, 190}, {250, 200}}, {{250, 200}, {200, 210}, {150, 200}});
        expect_maps_or_reports(p, "stroke turned");
    }
}
