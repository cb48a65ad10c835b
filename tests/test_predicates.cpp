// Exactness of morph_orient2d / morph_incircle, checked against an independent exact evaluation.
//
// Every finite double is m * 2^e with an integer m of at most 53 bits. Scaling all the
// coordinates of one predicate by the same power of two turns them into integers without
// changing any sign, and the determinant of integers is evaluated with the small
// arbitrary-precision integer below. The same exact predicates are used by test_cdt.cpp.
#include "doctest.h"
#include "morph.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace morph_exact {

// Sign-magnitude integer, 32-bit limbs, least significant first, no leading zero limbs.
struct Big {
    int sign = 0;
    std::vector<uint32_t> mag;
};

static int cmp_mag(const std::vector<uint32_t> &a, const std::vector<uint32_t> &b) {
    if (a.size() != b.size()) return a.size() < b.size() ? -1 : 1;
    for (size_t i = a.size(); i-- > 0;)
        if (a[i] != b[i]) return a[i] < b[i] ? -1 : 1;
    return 0;
}

static void trim(std::vector<uint32_t> &v) {
    while (!v.empty() && v.back() == 0) v.pop_back();
}

static std::vector<uint32_t> add_mag(const std::vector<uint32_t> &a, const std::vector<uint32_t> &b) {
    std::vector<uint32_t> r(std::max(a.size(), b.size()) + 1, 0);
    uint64_t carry = 0;
    for (size_t i = 0; i < r.size(); ++i) {
        uint64_t s = carry;
        if (i < a.size()) s += a[i];
        if (i < b.size()) s += b[i];
        r[i] = (uint32_t)s;
        carry = s >> 32;
    }
    trim(r);
    return r;
}

// a - b for |a| >= |b|
static std::vector<uint32_t> sub_mag(const std::vector<uint32_t> &a, const std::vector<uint32_t> &b) {
    std::vector<uint32_t> r(a.size(), 0);
    int64_t borrow = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        int64_t s = (int64_t)a[i] - borrow - (i < b.size() ? (int64_t)b[i] : 0);
        borrow = 0;
        if (s < 0) {
            s += (int64_t)1 << 32;
            borrow = 1;
        }
        r[i] = (uint32_t)s;
    }
    trim(r);
    return r;
}

static Big add(const Big &a, const Big &b) {
    if (a.sign == 0) return b;
    if (b.sign == 0) return a;
    Big r;
    if (a.sign == b.sign) {
        r.mag = add_mag(a.mag, b.mag);
        r.sign = a.sign;
        return r;
    }
    int c = cmp_mag(a.mag, b.mag);
    if (c == 0) return r;
    if (c > 0) {
        r.mag = sub_mag(a.mag, b.mag);
        r.sign = a.sign;
    } else {
        r.mag = sub_mag(b.mag, a.mag);
        r.sign = b.sign;
    }
    return r;
}

static Big neg(Big a) {
    a.sign = -a.sign;
    return a;
}

static Big sub(const Big &a, const Big &b) { return add(a, neg(b)); }

static Big mul(const Big &a, const Big &b) {
    Big r;
    if (a.sign == 0 || b.sign == 0) return r;
    std::vector<uint64_t> acc(a.mag.size() + b.mag.size() + 1, 0);
    for (size_t i = 0; i < a.mag.size(); ++i) {
        uint64_t carry = 0;
        for (size_t j = 0; j < b.mag.size(); ++j) {
            uint64_t cur = acc[i + j] + (uint64_t)a.mag[i] * b.mag[j] + carry;
            acc[i + j] = cur & 0xffffffffu;
            carry = cur >> 32;
        }
        size_t k = i + b.mag.size();
        while (carry) {
            uint64_t cur = acc[k] + carry;
            acc[k] = cur & 0xffffffffu;
            carry = cur >> 32;
            ++k;
        }
    }
    r.mag.resize(acc.size());
    for (size_t i = 0; i < acc.size(); ++i) r.mag[i] = (uint32_t)acc[i];
    trim(r.mag);
    r.sign = a.sign * b.sign;
    return r;
}

// x = m * 2^e with m odd (or x = 0). Exact: frexp and the scaling by 2^53 lose nothing.
static void split(double x, int64_t &m, int &e) {
    if (x == 0) {
        m = 0;
        e = INT_MAX;
        return;
    }
    int ex;
    double f = std::frexp(x, &ex);
    m = (int64_t)std::ldexp(f, 53);
    e = ex - 53;
    while ((m & 1) == 0) {
        m /= 2;
        ++e;
    }
}

// The integer x * 2^-e0, for e0 at most x's exponent.
static Big scaled(double x, int e0) {
    int64_t m;
    int e;
    split(x, m, e);
    Big r;
    if (m == 0) return r;
    r.sign = m < 0 ? -1 : 1;
    uint64_t u = (uint64_t)(m < 0 ? -m : m);
    int shift = e - e0;
    size_t limbs = (size_t)(shift / 32) + 3;
    r.mag.assign(limbs, 0);
    int bit = shift % 32;
    unsigned __int128 v = (unsigned __int128)u << bit;
    size_t base = (size_t)(shift / 32);
    for (int k = 0; k < 3; ++k) r.mag[base + k] = (uint32_t)(v >> (32 * k));
    trim(r.mag);
    return r;
}

static int min_exponent(const double *v, int n) {
    int e0 = INT_MAX;
    for (int i = 0; i < n; ++i) {
        int64_t m;
        int e;
        split(v[i], m, e);
        e0 = std::min(e0, e);
    }
    return e0 == INT_MAX ? 0 : e0;
}

int orient2d(const double a[2], const double b[2], const double c[2]) {
    double v[6] = {a[0], a[1], b[0], b[1], c[0], c[1]};
    int e0 = min_exponent(v, 6);
    Big ax = scaled(a[0], e0), ay = scaled(a[1], e0), bx = scaled(b[0], e0), by = scaled(b[1], e0),
        cx = scaled(c[0], e0), cy = scaled(c[1], e0);
    Big det = sub(mul(sub(ax, cx), sub(by, cy)), mul(sub(ay, cy), sub(bx, cx)));
    return det.sign;
}

int incircle(const double a[2], const double b[2], const double c[2], const double d[2]) {
    double v[8] = {a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]};
    int e0 = min_exponent(v, 8);
    Big dx = scaled(d[0], e0), dy = scaled(d[1], e0);
    Big adx = sub(scaled(a[0], e0), dx), ady = sub(scaled(a[1], e0), dy);
    Big bdx = sub(scaled(b[0], e0), dx), bdy = sub(scaled(b[1], e0), dy);
    Big cdx = sub(scaled(c[0], e0), dx), cdy = sub(scaled(c[1], e0), dy);
    Big alift = add(mul(adx, adx), mul(ady, ady));
    Big blift = add(mul(bdx, bdx), mul(bdy, bdy));
    Big clift = add(mul(cdx, cdx), mul(cdy, cdy));
    Big det = add(add(mul(alift, sub(mul(bdx, cdy), mul(cdx, bdy))), mul(blift, sub(mul(cdx, ady), mul(adx, cdy)))),
                  mul(clift, sub(mul(adx, bdy), mul(bdx, ady))));
    return det.sign;
}

} // namespace morph_exact

namespace {

// Deterministic generator independent of the standard library's distributions.
struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed * 0x9E3779B97F4A7C15ull + 1) {}
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uni() { return (double)(next() >> 11) * 0x1.0p-53; }         // [0, 1)
    double sym() { return 2.0 * uni() - 1.0; }                            // [-1, 1)
    int below(int n) { return (int)(next() % (uint64_t)n); }
};

std::string show(const double *p, int n) {
    std::string s = "(";
    char buf[64];
    for (int i = 0; i < n; ++i) {
        snprintf(buf, sizeof buf, "%s%.17g", (i % 2 == 0 && i > 0) ? "), (" : (i ? ", " : ""), p[i]);
        s += buf;
    }
    return s + ")";
}

struct Tally {
    long orient = 0, incircle = 0, zeros = 0, mismatches = 0;
};

void check_orient(Tally &t, const double a[2], const double b[2], const double c[2]) {
    int want = morph_exact::orient2d(a, b, c);
    int got = morph_orient2d(a, b, c);
    got = (got > 0) - (got < 0);
    ++t.orient;
    t.zeros += want == 0;
    if (got != want) {
        ++t.mismatches;
        if (t.mismatches <= 10) {
            double v[6] = {a[0], a[1], b[0], b[1], c[0], c[1]};
            FAIL_CHECK("morph_orient2d" << show(v, 6) << " = " << got << ", exact sign " << want);
        }
    }
}

void check_incircle(Tally &t, const double a[2], const double b[2], const double c[2], const double d[2]) {
    int want = morph_exact::incircle(a, b, c, d);
    int got = morph_incircle(a, b, c, d);
    got = (got > 0) - (got < 0);
    ++t.incircle;
    t.zeros += want == 0;
    if (got != want) {
        ++t.mismatches;
        if (t.mismatches <= 10) {
            double v[8] = {a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]};
            FAIL_CHECK("morph_incircle" << show(v, 8) << " = " << got << ", exact sign " << want);
        }
    }
}

} // namespace

TEST_SUITE("predicates") {

TEST_CASE("exact reference: the big-integer evaluation itself on hand-checked values") {
    // Sanity of the reference, so that agreement with the library means something.
    double o[2] = {0, 0}, x[2] = {1, 0}, y[2] = {0, 1}, xy[2] = {1, 1}, far[2] = {3, 3}, mid[2] = {0.5, 0.5};
    CHECK(morph_exact::orient2d(o, x, y) == 1);
    CHECK(morph_exact::orient2d(o, y, x) == -1);
    CHECK(morph_exact::orient2d(o, xy, far) == 0);
    CHECK(morph_exact::orient2d(o, mid, xy) == 0);
    CHECK(morph_exact::incircle(o, x, y, xy) == 0);
    CHECK(morph_exact::incircle(o, x, y, mid) == 1);
    CHECK(morph_exact::incircle(o, x, y, far) == -1);
    CHECK(morph_exact::incircle(o, y, x, mid) == -1);
    // (0,0), (0.1,0.2), (0.3,0.6) are collinear as stored doubles, although 0.1 * 3 != 0.3:
    double p[2] = {0.1, 0.2}, q[2] = {0.3, 0.6};
    int s = morph_exact::orient2d(o, p, q);
    // 0.1 = 3602879701896397/2^55, 0.2 = 3602879701896397/2^54, 0.3 = 5404319552844595/2^54,
    // 0.6 = 5404319552844595/2^53: det = 0.1*0.6 - 0.2*0.3 = 3602879701896397*5404319552844595*(2^-108 - 2^-108) = 0.
    CHECK(s == 0);
    // Tiny and huge magnitudes mixed: 1e-300 against 1e300.
    double t1[2] = {1e-300, 0}, t2[2] = {0, 1e300};
    CHECK(morph_exact::orient2d(o, t1, t2) == 1);
    double t3[2] = {1e300, 1e300 * (1 + 0x1p-52)};
    CHECK(morph_exact::orient2d(o, xy, t3) == 1);
    double sub1[2] = {0x1p-1074, 0x1p-1074}, sub2[2] = {0x1p-1073, 0x1.8p-1073};
    CHECK(morph_exact::orient2d(o, sub1, sub2) == 1);
}

TEST_CASE("orient2d: points on a line with 1e-17 offsets") {
    Tally t;
    Rng r(17);
    double a[2] = {0, 0}, b[2] = {1, 1};
    for (int i = 0; i < 2000; ++i) {
        double base = r.uni() * 1e-2; // ulp(1e-2) < 2e-18, so a 1e-17 offset is representable
        int k = r.below(11) - 5;
        double c[2] = {base, base + k * 1e-17};
        check_orient(t, a, b, c);
        check_orient(t, b, c, a);
        check_orient(t, c, b, a);
    }
    // A line that is not axis-symmetric; the third point computed on it in floating point, then
    // nudged by 1e-17 (often rounding straight back: the exact sign is whatever results).
    for (int i = 0; i < 2000; ++i) {
        double p[2] = {r.sym() * 1e-2, r.sym() * 1e-2}, q[2] = {r.sym() * 1e-2, r.sym() * 1e-2};
        double s = r.uni();
        double c[2] = {p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]) + (r.below(3) - 1) * 1e-17};
        check_orient(t, p, q, c);
    }
    CHECK(t.mismatches == 0);
    CHECK(t.zeros > 100); // the case really exercises exact collinearity
    MESSAGE(t.orient << " orient2d comparisons, " << t.zeros << " exactly collinear");
}

TEST_CASE("orient2d: the 256x256 ulp grid around (0.5, 0.5) against the line (12,12)-(24,24)") {
    Tally t;
    const double u = std::ldexp(1.0, -53); // ulp of 0.5
    double q[2] = {12, 12}, r[2] = {24, 24};
    long pos = 0, neg = 0;
    for (int i = 0; i < 256; ++i)
        for (int j = 0; j < 256; ++j) {
            double p[2] = {0.5 + i * u, 0.5 + j * u};
            check_orient(t, p, q, r);
            int s = morph_exact::orient2d(p, q, r);
            pos += s > 0;
            neg += s < 0;
        }
    CHECK(t.mismatches == 0);
    CHECK(t.zeros == 256); // exactly the diagonal i == j
    CHECK(pos == neg);
}

TEST_CASE("incircle: the 256x256 ulp grid around a point of the circle through (0,0), (1,0), (0,1)") {
    Tally t;
    const double u = std::ldexp(1.0, -52); // ulp of 1
    double a[2] = {0, 0}, b[2] = {1, 0}, c[2] = {0, 1};
    for (int i = 0; i < 256; ++i)
        for (int j = 0; j < 256; ++j) {
            double d[2] = {1 + (i - 128) * u, 1 + (j - 128) * u};
            check_incircle(t, a, b, c, d);
        }
    CHECK(t.mismatches == 0);
    CHECK(t.zeros >= 1); // (1, 1) itself is on the circle
}

TEST_CASE("orient2d and incircle: cocircular and collinear integer grids") {
    Tally t;
    const double scales[] = {1.0, std::ldexp(1.0, -30), std::ldexp(1.0, 40), 0.1, 3.0};
    for (double sc : scales) {
        std::vector<double> g;
        for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 4; ++x) {
                g.push_back(x * sc);
                g.push_back(y * sc);
            }
        int n = 16;
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j)
                for (int k = 0; k < n; ++k) {
                    check_orient(t, &g[2 * i], &g[2 * j], &g[2 * k]);
                    if (sc == 1.0 || sc == 0.1)
                        for (int l = 0; l < n; l += 3) check_incircle(t, &g[2 * i], &g[2 * j], &g[2 * k], &g[2 * l]);
                }
    }
    // Lattice points of the circle x^2 + y^2 = 65^2 (exactly cocircular, 12 of them per octant group).
    std::vector<double> circ;
    for (int x = -65; x <= 65; ++x)
        for (int y = -65; y <= 65; ++y)
            if (x * x + y * y == 65 * 65) {
                circ.push_back(x + 1000.0);
                circ.push_back(y - 1000.0);
            }
    int m = (int)circ.size() / 2;
    CHECK(m == 36);
    Rng r(65);
    long cocirc_zero = 0;
    for (int it = 0; it < 5000; ++it) {
        int i = r.below(m), j = r.below(m), k = r.below(m), l = r.below(m);
        check_incircle(t, &circ[2 * i], &circ[2 * j], &circ[2 * k], &circ[2 * l]);
        cocirc_zero += morph_incircle(&circ[2 * i], &circ[2 * j], &circ[2 * k], &circ[2 * l]) == 0;
    }
    CHECK(cocirc_zero == 5000); // every quadruple of points on one circle is exactly cocircular
    CHECK(t.mismatches == 0);
    MESSAGE(t.orient << " orient2d and " << t.incircle << " incircle grid comparisons, " << t.zeros << " zeros");
}

TEST_CASE("orient2d and incircle: coordinates near 1e15 and near 1e-15") {
    Tally t;
    Rng r(15);
    for (int it = 0; it < 4000; ++it) {
        // Near 1e15 the spacing of doubles is 0.125: small integer and eighth offsets are exact.
        double p[8];
        for (double &v : p) v = 1e15 + (r.below(64) - 32) * 0.125;
        check_orient(t, p, p + 2, p + 4);
        check_incircle(t, p, p + 2, p + 4, p + 6);
        // Near 1e-15: a few ulps apart.
        double u = std::ldexp(1.0, -102); // about ulp(1e-15)
        double s[8];
        for (double &v : s) v = 1e-15 + (r.below(64) - 32) * u;
        check_orient(t, s, s + 2, s + 4);
        check_incircle(t, s, s + 2, s + 4, s + 6);
        // Mixed: a large offset with a tiny spread that rounds.
        double m[8];
        for (double &v : m) v = 1e15 * (1 + r.sym() * 1e-15);
        check_orient(t, m, m + 2, m + 4);
        check_incircle(t, m, m + 2, m + 4, m + 6);
    }
    CHECK(t.mismatches == 0);
    CHECK(t.zeros > 100);
    MESSAGE((t.orient + t.incircle) << " comparisons near 1e15 / 1e-15, " << t.zeros << " zeros");
}

TEST_CASE("orient2d and incircle: random, random-exponent and nearly degenerate inputs") {
    Tally t;
    Rng r(2026);
    for (int it = 0; it < 20000; ++it) {
        double p[8];
        for (double &v : p) v = r.sym();
        check_orient(t, p, p + 2, p + 4);
        check_incircle(t, p, p + 2, p + 4, p + 6);
    }
    for (int it = 0; it < 20000; ++it) {
        double p[8];
        int e = r.below(81) - 40; // one magnitude per quadruple, each coordinate its own mantissa
        for (double &v : p) v = std::ldexp(r.sym(), e + r.below(3));
        check_orient(t, p, p + 2, p + 4);
        check_incircle(t, p, p + 2, p + 4, p + 6);
    }
    for (int it = 0; it < 20000; ++it) {
        // c on segment ab up to rounding; d on the circumcircle of abc up to rounding.
        double a[2] = {r.sym(), r.sym()}, b[2] = {r.sym(), r.sym()};
        double s = r.sym() * 3;
        double c[2] = {a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])};
        check_orient(t, a, b, c);
        double cx = r.sym(), cy = r.sym(), rad = 0.1 + r.uni();
        double pts[8];
        for (int k = 0; k < 4; ++k) {
            double th = r.uni() * 6.283185307179586;
            pts[2 * k] = cx + rad * std::cos(th);
            pts[2 * k + 1] = cy + rad * std::sin(th);
        }
        check_incircle(t, pts, pts + 2, pts + 4, pts + 6);
    }
    CHECK(t.mismatches == 0);
    MESSAGE(t.orient << " orient2d and " << t.incircle << " incircle random comparisons");
}

TEST_CASE("orient2d and incircle: large and small magnitudes whose products stay finite") {
    // morph.h: exact for all finite doubles whose products do not overflow. 1e150 squared is
    // 1e300 (finite); 1e-150 squared underflows gracefully only with care.
    Tally t;
    Rng r(150);
    for (int it = 0; it < 3000; ++it) {
        double big[6], small[6];
        for (int k = 0; k < 6; ++k) {
            big[k] = 1e150 * (1 + (r.below(17) - 8) * 0x1p-52);
            small[k] = 1e-150 * (1 + (r.below(17) - 8) * 0x1p-52);
        }
        check_orient(t, big, big + 2, big + 4);
        check_orient(t, small, small + 2, small + 4);
        double b2[8], s2[8];
        for (int k = 0; k < 8; ++k) {
            b2[k] = 1e70 * (1 + (r.below(17) - 8) * 0x1p-52);
            s2[k] = 1e-70 * (1 + (r.below(17) - 8) * 0x1p-52);
        }
        check_incircle(t, b2, b2 + 2, b2 + 4, b2 + 6);
        check_incircle(t, s2, s2 + 2, s2 + 4, s2 + 6);
    }
    CHECK(t.mismatches == 0);
}

TEST_CASE("orient2d and incircle: permutation symmetries") {
    Rng r(7);
    int bad = 0;
    for (int it = 0; it < 5000; ++it) {
        double p[8];
        const double u = 0x1p-50;
        for (double &v : p) v = 0.5 + (r.below(9) - 4) * u; // heavily degenerate cluster
        const double *a = p, *b = p + 2, *c = p + 4, *d = p + 6;
        int o = morph_orient2d(a, b, c);
        o = (o > 0) - (o < 0);
        int o2 = morph_orient2d(b, c, a), o3 = morph_orient2d(b, a, c);
        o2 = (o2 > 0) - (o2 < 0);
        o3 = (o3 > 0) - (o3 < 0);
        int ic = morph_incircle(a, b, c, d), ic2 = morph_incircle(b, a, c, d), ic3 = morph_incircle(b, c, a, d);
        ic = (ic > 0) - (ic < 0);
        ic2 = (ic2 > 0) - (ic2 < 0);
        ic3 = (ic3 > 0) - (ic3 < 0);
        if (o2 != o || o3 != -o || ic2 != -ic || ic3 != ic) ++bad;
    }
    CHECK(bad == 0);
}

} // TEST_SUITE
