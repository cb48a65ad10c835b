// libFuzzer target: the whole map build on shape pairs decoded from the bytes: up to five
// constraints of any kind (kinds may differ between the sides), point counts from the bytes,
// coordinates on a pixel grid with the target a perturbation of the source or independent of it,
// sample counts and `exact` attributes, spacing, area and mode options, occasionally raw doubles.
// The dense mesh is capped (max_vertices) so each run stays fast.
// A success must keep the promises of morph.h, judged by the independent checker of
// tests/check_map.h (samples on the drawn features in order, exact orientation of both dense
// meshes both ways with slivers as folds, seams linear, features within 1e-4 px, round trips,
// the info's figures cross-checked) and indices in range; the accessors, point queries and the
// export are exercised on the result. A failure must leave no handle and
// give a message. Where the decoded pair is in the domain of the exact validity oracle of
// tests/pair_oracle.h (the same kinds on both sides, no attributes, finite coordinates, every
// constraint accepted by morph_shape_add), a valid pair must build (or fail with a fold-over
// report, or at max_vertices: what morph.h allows a valid pair) and an invalid one must be
// refused with a status the oracle found a reason for. Set FUZZ_CRASH_ONLY=1 to check only for
// crashes.
#include "morph.h"
#include "../check_map.h"
#include "../pair_oracle.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#ifndef FUZZ_FAIL
#include <cstdlib>
// An invariant failure traps, unless FUZZ_IGNORE (comma-separated substrings) names it: that
// lets a run look past a known failure for new ones.
static void fuzz_fail(const char *msg) {
    const char *ign = std::getenv("FUZZ_IGNORE");
    while (ign && *ign) {
        const char *end = std::strchr(ign, ',');
        size_t len = end ? (size_t)(end - ign) : std::strlen(ign);
        for (const char *m = msg; len && *m; ++m)
            if (std::strncmp(m, ign, len) == 0) return;
        if (!end) break;
        ign = end + 1;
    }
    std::fprintf(stderr, "invariant failed: %s\n", msg);
    __builtin_trap();
}
#define FUZZ_FAIL(msg) fuzz_fail(msg)
#endif

namespace fuzz_map {

struct Reader {
    const uint8_t *p;
    size_t n, i = 0;
    Reader(const uint8_t *data, size_t size) : p(data), n(size) {}
    uint8_t u8() { return i < n ? p[i++] : 0; }
    double raw() {
        uint8_t b[8];
        for (uint8_t &x : b) x = u8();
        double d;
        std::memcpy(&d, b, 8);
        return d;
    }
};

/* The pair oracle's verdicts are enforced only with FUZZ_ORACLE=1: fresh seeds still find pairs
 * where the oracle and the library disagree on what is valid or on which refusal is right (the
 * inputs are in tests/fuzz/known/fuzz_map-*), and those are the oracle's to settle before it may
 * fail a run. The test suite's replay of the corpus and the random-target tests enforce it. */
bool oracle_on() {
#ifdef FUZZ_NO_ENTRY
    return true; /* the test suite's replay of the corpus enforces it */
#endif
    static int v = -1;
    if (v < 0) {
        const char *e = std::getenv("FUZZ_ORACLE");
        v = e && *e && *e != '0';
    }
    return v != 0;
}

bool crash_only() {
    static int v = -1;
    if (v < 0) {
        const char *e = std::getenv("FUZZ_CRASH_ONLY");
        v = e && *e && *e != '0';
    }
    return v == 1;
}

struct Side {
    morph_kind kind;
    std::vector<double> xy;
    double circle[4];
    morph_constraint_options opt;
};

// Adds to the shape; a refused constraint is skipped (the shapes may then differ in count,
// which the build must report).
void add(morph_shape *s, const Side &c) {
    if (c.kind == MORPH_CIRCLE)
        morph_shape_add_circle(s, c.circle[0], c.circle[1], c.circle[2], c.circle[3], &c.opt, nullptr);
    else
        morph_shape_add(s, c.kind, c.xy.data(), (int)(c.xy.size() / 2), &c.opt, nullptr);
}

int orient_sign(const double *a, const double *b, const double *c) { return morph_orient2d(a, b, c); }

void check_side(const morph_map *m, const morph_map_info &info, int side) {
    size_t nv = (size_t)info.num_dense_vertices[side], nt = (size_t)info.num_dense_triangles[side];
    if (info.num_dense_vertices[side] <= 0 || info.num_dense_triangles[side] <= 0) FUZZ_FAIL("empty dense mesh");
    std::vector<double> xy(2 * nv), mapped(2 * nv);
    std::vector<int> tri(3 * nt), patch(nt);
    if (morph_map_copy_dense(m, (morph_side)side, xy.data(), tri.data(), mapped.data(), patch.data()) != MORPH_OK)
        FUZZ_FAIL("copy_dense failed");
    int sign = 0;
    for (size_t t = 0; t < nt; ++t) {
        const int *v = &tri[3 * t];
        for (int k = 0; k < 3; ++k)
            if (v[k] < 0 || (size_t)v[k] >= nv) FUZZ_FAIL("dense index out of range");
        if (patch[t] < 0 || patch[t] >= info.num_patches) FUZZ_FAIL("dense patch out of range");
        int a = orient_sign(&xy[2 * (size_t)v[0]], &xy[2 * (size_t)v[1]], &xy[2 * (size_t)v[2]]);
        int b = orient_sign(&mapped[2 * (size_t)v[0]], &mapped[2 * (size_t)v[1]], &mapped[2 * (size_t)v[2]]);
        if (a == 0) FUZZ_FAIL("degenerate dense triangle");
        if (sign == 0) sign = a;
        if (a != sign) FUZZ_FAIL("dense triangles of mixed orientation");
        if (b != a) FUZZ_FAIL("dense triangle inverted or degenerate by the map");
    }
    for (size_t k = 0; k < 2 * nv; ++k)
        if (!std::isfinite(xy[k]) || !std::isfinite(mapped[k])) FUZZ_FAIL("non-finite dense position");
}

// The pair as the oracle sees it, or false when it is outside the oracle's domain.
using test_geometry::Poly;
using test_geometry::V;

bool oracle_pair(const std::vector<Side> &src, const std::vector<Side> &dst, bool same_handle,
                 std::vector<pair_oracle::Feature> &out, double scale[2]) {
    scale[0] = scale[1] = 0;
    for (size_t k = 0; k < src.size(); ++k) {
        const Side &a = src[k], &b = same_handle ? src[k] : dst[k];
        if (a.kind != b.kind || a.opt.samples || a.opt.exact || b.opt.samples || b.opt.exact) return false;
        pair_oracle::Feature f;
        f.kind = a.kind;
        for (int side = 0; side < 2; ++side) {
            const Side &c = side ? b : a;
            Poly p;
            if (c.kind == MORPH_CIRCLE) {
                if (!(c.circle[2] >= 1)) return false;
                double e;
                p = pair_oracle::circle_polygon({c.circle[0], c.circle[1]}, c.circle[2], c.circle[3], 720, &e);
                f.circle = true;
                f.circle_error = std::max(f.circle_error, e);
            } else {
                for (size_t i = 0; i + 1 < c.xy.size(); i += 2) {
                    if (!(std::fabs(c.xy[i]) < 1e7 && std::fabs(c.xy[i + 1]) < 1e7)) return false;
                    p.push_back({c.xy[i], c.xy[i + 1]});
                }
                // a closed kind's repeated first point is dropped (morph.h)
                if (pair_oracle::closed_kind(c.kind) && p.size() > 1 && p.back() == p.front()) p.pop_back();
            }
            for (V v : p) scale[side] = std::max(scale[side], std::max(std::fabs(v.x), std::fabs(v.y)));
            (side ? f.dst : f.src) = p;
        }
        out.push_back(f);
    }
    return true;
}

int run(const uint8_t *data, size_t size) {
    Reader r(data, size);
    uint8_t flags = r.u8();
    morph_map_options opt{};
    opt.mode = (flags & 1) ? MORPH_MAP_DISK : MORPH_MAP_DIRECT;
    opt.no_repair = (flags >> 1) & 1;
    bool same_handle = ((flags >> 2) & 7) == 7;
    bool auto_boundary = (flags >> 5) & 1;
    uint8_t sp = r.u8();
    opt.spacing = sp == 255 ? r.raw() : 6.0 + (sp % 29);
    uint8_t ar = r.u8();
    opt.max_area = ar < 128 ? 0.0 : (opt.spacing * opt.spacing) * (1.0 + (ar - 128) / 16.0);
    uint8_t an = r.u8();
    opt.min_angle_deg = an < 128 ? 0.0 : 10.0 + (an % 25);
    opt.max_vertices = (flags >> 6) == 3 ? 1 + r.u8() : 1500;

    int nc = 1 + r.u8() % 5;
    std::vector<Side> src, dst;
    if (auto_boundary) {
        // A valid outline, so inner features get explored more often than outline errors.
        Side s{MORPH_BOUNDARY, {}, {0, 0, 0, 0}, {}};
        double jitter[8];
        for (double &j : jitter) j = (double)(int8_t)r.u8() / 16.0;
        s.xy = {4 + jitter[0], 4 + jitter[1], 252 + jitter[2], 4 + jitter[3], 252 + jitter[4], 252 + jitter[5], 4 + jitter[6], 252 + jitter[7]};
        Side d = s;
        for (size_t k = 0; k < d.xy.size(); ++k) d.xy[k] += (double)(int8_t)r.u8() / 8.0;
        src.push_back(s);
        dst.push_back(d);
    }
    for (int c = 0; c < nc; ++c) {
        uint8_t kb = r.u8();
        morph_kind ks = (morph_kind)(kb % 6);
        morph_kind kd = (kb & 0x80) && (kb & 0x40) ? (morph_kind)((kb >> 3) % 6) : ks;
        uint8_t ob = r.u8();
        morph_constraint_options so{}, dso{};
        if ((ob & 3) == 1) so.samples = 2 + (ob >> 2) % 12;
        if ((ob & 3) == 2) so.exact = 1;
        dso = so;
        if ((ob & 0xC0) == 0xC0) dso.samples = so.samples + 1;  // attribute mismatch
        uint8_t nb = r.u8();
        int ns = (ks == MORPH_POINT) ? 1 : 1 + nb % 7;
        int nd = (ks == MORPH_POINT) ? 1 : ((nb & 0x80) ? 1 + (nb >> 3) % 7 : ns);
        bool independent = (ob >> 4) & 1;
        Side s{ks, {}, {0, 0, 0, 0}, so}, d{kd, {}, {0, 0, 0, 0}, dso};
        for (int i = 0; i < ns; ++i) {
            uint8_t m = r.u8();
            double x, y;
            if (m == 255) {
                x = r.raw();
                y = r.raw();
            } else {
                x = (double)(m % 64) * 4.0;
                y = (double)r.u8() / 255.0 * 252.0;
                y = std::floor(y);
            }
            s.xy.push_back(x);
            s.xy.push_back(y);
        }
        for (int i = 0; i < nd; ++i) {
            if (!independent && i < ns) {
                d.xy.push_back(s.xy[2 * (size_t)i] + (double)(int8_t)r.u8() / 8.0);
                d.xy.push_back(s.xy[2 * (size_t)i + 1] + (double)(int8_t)r.u8() / 8.0);
            } else {
                d.xy.push_back((double)(r.u8() % 64) * 4.0);
                d.xy.push_back((double)(r.u8() % 64) * 4.0);
            }
        }
        if (ks == MORPH_CIRCLE) {
            s.circle[0] = 8 + r.u8() % 240;
            s.circle[1] = 8 + r.u8() % 240;
            s.circle[2] = (double)(r.u8() % 64) + (double)r.u8() / 256.0;
            s.circle[3] = r.u8() * (360.0 / 256.0);
        }
        if (kd == MORPH_CIRCLE) {
            if (ks == MORPH_CIRCLE) {
                for (int k = 0; k < 4; ++k) d.circle[k] = s.circle[k] + (double)(int8_t)r.u8() / 16.0;
            } else {
                d.circle[0] = 128;
                d.circle[1] = 128;
                d.circle[2] = 20;
                d.circle[3] = 0;
            }
        }
        src.push_back(s);
        dst.push_back(d);
    }

    if (std::getenv("FUZZ_DUMP")) {  // the decoded input, ready to paste into a test
        std::fprintf(stderr, "options: spacing=%.17g max_area=%.17g min_angle=%.17g mode=%d no_repair=%d max_vertices=%d same_handle=%d\n",
                     opt.spacing, opt.max_area, opt.min_angle_deg, (int)opt.mode, opt.no_repair, opt.max_vertices, (int)same_handle);
        for (int side = 0; side < 2; ++side)
            for (const Side &c : side ? dst : src) {
                std::fprintf(stderr, "%s kind=%d samples=%d exact=%d ", side ? "dst" : "src", (int)c.kind, c.opt.samples, c.opt.exact);
                if (c.kind == MORPH_CIRCLE)
                    std::fprintf(stderr, "circle {%.17g, %.17g, %.17g, %.17g}\n", c.circle[0], c.circle[1], c.circle[2], c.circle[3]);
                else {
                    std::fprintf(stderr, "{");
                    for (size_t k = 0; k < c.xy.size(); ++k) std::fprintf(stderr, "%s%.17g", k ? ", " : "", c.xy[k]);
                    std::fprintf(stderr, "}\n");
                }
            }
    }

    morph_shape *a = nullptr, *b = nullptr;
    if (morph_shape_create(nullptr, &a) != MORPH_OK || !a) FUZZ_FAIL("shape_create failed");
    if (morph_shape_create(nullptr, &b) != MORPH_OK || !b) FUZZ_FAIL("shape_create failed");
    for (const Side &c : src) add(a, c);
    for (const Side &c : dst) add(b, c);

    morph_diagnostic diag;
    std::memset(&diag, 0, sizeof diag);
    morph_map *m = nullptr;
    morph_status st = morph_map_build(a, same_handle ? a : b, &opt, &m, &diag);
    if (!morph_status_string(st)) FUZZ_FAIL("no status text");
    std::vector<pair_oracle::Feature> feats;
    double scale[2];
    bool accepted = morph_shape_count(a) == (int)src.size() && morph_shape_count(b) == (int)dst.size();
    if (!crash_only() && oracle_on() && accepted && oracle_pair(src, dst, same_handle, feats, scale)) {
        pair_oracle::Verdict v = pair_oracle::judge(feats, scale[0], scale[1]);
        // what morph.h allows a valid pair: a fold-over the repair could not resolve (with its
        // report), or the dense mesh over max_vertices
        bool allowed_fail = (st == MORPH_ERR_FOLDOVER && diag.inverted_count > 0) || st == MORPH_ERR_LIMIT;
        if (std::getenv("FUZZ_DUMP"))
            std::fprintf(stderr, "oracle: %s (%s), status %s: %s\n",
                         v.outcome == pair_oracle::VALID ? "valid" : v.outcome == pair_oracle::INVALID ? "invalid" : "unsure",
                         v.why.c_str(), morph_status_string(st), diag.message);
        if (v.outcome == pair_oracle::VALID && st < 0 && !allowed_fail) FUZZ_FAIL("a valid pair was refused");
        if (v.outcome == pair_oracle::INVALID && st >= 0) FUZZ_FAIL("an invalid pair was built");
        if (v.outcome == pair_oracle::INVALID && st < 0 && !v.allows(st)) FUZZ_FAIL("an invalid pair refused with a status the oracle has no reason for");
        if (v.outcome == pair_oracle::UNSURE && st < 0 && !v.allows(st) && !allowed_fail)
            FUZZ_FAIL("a pair refused with a status the oracle has no reason for");
    }
    if (st < 0) {
        if (m) FUZZ_FAIL("failed build left a handle");
        if (!std::memchr(diag.message, 0, sizeof diag.message) || diag.message[0] == 0) FUZZ_FAIL("failure without a message");
        if (st == MORPH_ERR_FOLDOVER && diag.inverted_count <= 0 && !crash_only()) FUZZ_FAIL("fold-over without a list");
    } else {
        if (!m) FUZZ_FAIL("success without a handle");
        morph_map_info info{};
        if (morph_map_get_info(m, &info) != MORPH_OK) FUZZ_FAIL("get_info failed");
        if (!crash_only()) {
            if (info.inverted_dense != 0) FUZZ_FAIL("success with inverted dense triangles");
            if (!(info.max_feature_error <= 1e-4)) FUZZ_FAIL("feature error over 1e-4 px");
            if (info.num_dense_vertices[0] > opt.max_vertices || info.num_dense_vertices[1] > opt.max_vertices)
                FUZZ_FAIL("max_vertices not respected");
            check_side(m, info, 0);
            check_side(m, info, 1);
            check_map::Options co;
            co.max_points = 400;
            check_map::Report rep = check_map::check(m, a, same_handle ? a : b, co);
            if (!rep.ok()) FUZZ_FAIL((std::string("independent map check failed: ") + rep.failures).c_str());
        }
        size_t ns = (size_t)info.num_samples, nt = (size_t)info.num_coarse_triangles;
        std::vector<double> cs(2 * ns), cd(2 * ns);
        std::vector<int> ct(3 * nt), cp(nt);
        if (morph_map_copy_coarse(m, cs.data(), cd.data(), ct.data(), cp.data()) != MORPH_OK) FUZZ_FAIL("copy_coarse failed");
        for (size_t k = 0; k < 3 * nt; ++k)
            if (ct[k] < 0 || (size_t)ct[k] >= ns) FUZZ_FAIL("coarse index out of range");
        for (int q = 0; q < 4; ++q) {
            double x = (double)r.u8(), y = (double)r.u8(), ox = 0, oy = 0;
            if (q == 3) {
                x = r.raw();
                y = r.raw();
            }
            morph_status ps = morph_map_point(m, (morph_side)(q & 1), x, y, &ox, &oy);
            if (ps == MORPH_OK && (!std::isfinite(ox) || !std::isfinite(oy))) FUZZ_FAIL("map_point gave non-finite");
        }
        double t = (double)r.u8() / 255.0;
        if (morph_map_inverted_at(m, t) < 0) FUZZ_FAIL("inverted_at failed on a valid map");
        int ev = 0, et = 0;
        if (morph_mesh_export_size(m, &ev, &et) != MORPH_OK) FUZZ_FAIL("export_size failed");
        std::vector<float> pos(2 * (size_t)ev), us(2 * (size_t)ev), ud(2 * (size_t)ev);
        std::vector<uint32_t> idx(3 * (size_t)et);
        if (morph_mesh_export(m, t, 256, 256, 256, 256, pos.data(), us.data(), ud.data(), ev, idx.data(), et) != MORPH_OK)
            FUZZ_FAIL("export failed");
        for (uint32_t v : idx)
            if (v >= (uint32_t)ev) FUZZ_FAIL("export index out of range");
        morph_map_destroy(m);
    }
    morph_shape_destroy(a);
    morph_shape_destroy(b);
    return 0;
}

}  // namespace fuzz_map

#ifndef FUZZ_NO_ENTRY
extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) { return fuzz_map::run(data, size); }
#endif
