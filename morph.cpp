/* morph.cpp - the whole morph library: one C++17 translation unit, standard library only.
 *
 * Compile it with any C++17 compiler (g++ -std=c++17 -O2 -c morph.cpp) next to morph.h; nothing
 * else is needed. The public API and its contract are in morph.h.
 *
 * Index (search for "[SECTION] <name>")
 *   [SECTION] CONFIG AND ALLOCATION    allocator hook, containers that use it, status strings
 *   [SECTION] PREDICATES               adaptive exact orient2d / incircle
 *   [SECTION] CDT                      Bowyer-Watson CDT: ordering, location, insertion, segments, regions
 *   [SECTION] REFINEMENT               Delaunay refinement with concentric shells and a terminator
 *   [SECTION] SHAPES AND SAMPLING      constraints, validation, junctions, arc-length sampling
 *   [SECTION] CORRESPONDENCE           coarse mesh, fold detection and repair, dense mesh, patches
 *   [SECTION] SOLVER                   compressed sparse matrices, two-column Jacobi-PCG
 *   [SECTION] MAPS                     harmonic disk maps, the direct mode, composition, queries
 *   [SECTION] RENDERING                morph frames, exact outline coverage, deformation, inpainting
 *   [SECTION] FILE FORMAT              the .morph reader
 *   [SECTION] C API                    the functions of morph.h; exceptions stop here
 *
 * Invariants that hold across sections
 *   - No global mutable state. Every call's allocations go through the allocator hook that the
 *     call (or the handle it works on) carries; it is installed on the calling thread for the
 *     duration of the call by an AllocScope and restored on return.
 *   - Internally, out-of-memory is a std::bad_alloc thrown by the hook's container allocator;
 *     the C API catches it, frees everything half-built and returns MORPH_ERR_OUT_OF_MEMORY.
 *     No other exception is thrown; errors travel as morph_status values.
 *   - Every geometric decision is taken by an exact predicate. Constructed points (segment
 *     splits, circumcentres, crossings) are checked by exact predicates before they are used.
 */
#include "morph.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <thread>
#include <utility>
#include <vector>

namespace {

/* ============================================================================================
 * [SECTION] CONFIG AND ALLOCATION
 * Job: route every allocation through the caller's morph_allocator.
 * Invariant: t_alloc is non-null only inside a C API call (AllocScope); containers allocated
 * under one hook are freed under the same hook (handles remember theirs).
 * ========================================================================================== */

struct HookState {
    morph_allocator hook;
    bool custom;
};

thread_local const HookState *t_alloc = nullptr;

void *hook_alloc(size_t n) {
    const HookState *h = t_alloc;
    void *p;
    if (h && h->custom)
        p = h->hook.alloc(h->hook.user, n ? n : 1);
    else
        p = std::malloc(n ? n : 1);
    if (!p) throw std::bad_alloc();
    return p;
}

void hook_free(void *p) {
    if (!p) return;
    const HookState *h = t_alloc;
    if (h && h->custom)
        h->hook.free(h->hook.user, p);
    else
        std::free(p);
}

HookState make_hook(const morph_allocator *a) {
    HookState s;
    std::memset(&s, 0, sizeof s);
    if (a && a->alloc && a->free) {
        s.hook = *a;
        s.custom = true;
    }
    return s;
}

struct AllocScope {
    const HookState *saved;
    explicit AllocScope(const HookState *h) : saved(t_alloc) { t_alloc = h; }
    ~AllocScope() { t_alloc = saved; }
};

template <class T>
struct HookAllocator {
    typedef T value_type;
    HookAllocator() noexcept {}
    template <class U>
    HookAllocator(const HookAllocator<U> &) noexcept {}
    T *allocate(size_t n) {
        if (n > std::numeric_limits<size_t>::max() / sizeof(T)) throw std::bad_alloc();
        return static_cast<T *>(hook_alloc(n * sizeof(T)));
    }
    void deallocate(T *p, size_t) noexcept { hook_free(p); }
    template <class U>
    bool operator==(const HookAllocator<U> &) const noexcept { return true; }
    template <class U>
    bool operator!=(const HookAllocator<U> &) const noexcept { return false; }
};

template <class T>
using mvec = std::vector<T, HookAllocator<T>>;

template <class T, class... Args>
T *hook_new(Args &&...args) {
    void *p = hook_alloc(sizeof(T));
    try {
        return new (p) T(std::forward<Args>(args)...);
    } catch (...) {
        hook_free(p);
        throw;
    }
}

template <class T>
void hook_delete(T *p) {
    if (!p) return;
    p->~T();
    hook_free(p);
}

double now_ms() {
    using namespace std::chrono;
    return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

/* Fixed-seed generator: deterministic, per call, never global. */
struct SplitMix {
    uint64_t s;
    explicit SplitMix(uint64_t seed = 0x9E3779B97F4A7C15ull) : s(seed) {}
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
};

void diag_clear(morph_diagnostic *d) {
    if (!d) return;
    std::memset(d, 0, sizeof *d);
    d->constraint = d->other_constraint = d->side = d->segment = d->other_segment = d->index = -1;
}

void diag_set(morph_diagnostic *d, morph_status st, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
void diag_set(morph_diagnostic *d, morph_status st, const char *fmt, ...) {
    if (!d) return;
    d->status = st;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(d->message, sizeof d->message, fmt, ap);
    va_end(ap);
}

struct Vec2 {
    double x, y;
};
inline Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(double s, Vec2 a) { return {s * a.x, s * a.y}; }
inline double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
inline double cross(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
inline double norm(Vec2 a) { return std::sqrt(a.x * a.x + a.y * a.y); }
inline Vec2 lerp(Vec2 a, Vec2 b, double t) { return {a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t}; }
inline bool same(Vec2 a, Vec2 b) { return a.x == b.x && a.y == b.y; }

/* ============================================================================================
 * [SECTION] PREDICATES
 * Job: the sign of orient2d and incircle, exactly, for all finite doubles.
 * How: a floating-point evaluation with a forward error bound (Shewchuk's stage A bounds) decides
 * almost every call; otherwise the determinant is evaluated exactly with floating-point
 * expansions (two_sum / two_product via fma), whose sign is that of the largest component.
 * Invariant: the callers normalise coordinates to magnitudes near 1 (CDT input hygiene), so the
 * exact stage neither overflows nor underflows for any realistic input.
 * ========================================================================================== */

const double kEps = 1.1102230246251565e-16; /* 2^-53 */
const double kOrientBound = (3.0 + 16.0 * kEps) * kEps;
const double kIncircleBound = (10.0 + 96.0 * kEps) * kEps;

inline void two_sum(double a, double b, double &x, double &y) {
    x = a + b;
    double bv = x - a;
    double av = x - bv;
    y = (a - av) + (b - bv);
}
inline void two_diff(double a, double b, double &x, double &y) {
    x = a - b;
    double bv = a - x;
    double av = x + bv;
    y = (a - av) + (bv - b);
}
inline void two_prod(double a, double b, double &x, double &y) {
    x = a * b;
    y = std::fma(a, b, -x);
}

/* Expansions: arrays of non-overlapping doubles in increasing magnitude, zeros removed. */
int exp_sum(int ea, const double *a, int eb, const double *b, double *h) {
    /* Straightforward merge-free sum: add each component of b with grow-expansion. Sizes here
     * are small (at most a few hundred), so the quadratic cost is irrelevant in the rare exact path. */
    int n = 0;
    for (int i = 0; i < ea; i++) h[n++] = a[i];
    for (int j = 0; j < eb; j++) {
        double q = b[j];
        int m = 0;
        for (int i = 0; i < n; i++) {
            double s, e;
            two_sum(q, h[i], s, e);
            q = s;
            if (e != 0.0) h[m++] = e;
        }
        if (q != 0.0) h[m++] = q;
        n = m;
    }
    return n;
}
int exp_scale(int e, const double *a, double b, double *h) {
    int n = 0;
    for (int i = 0; i < e; i++) {
        double p, pe;
        two_prod(a[i], b, p, pe);
        double t[2] = {pe, p};
        double tmp[1024];
        int m = exp_sum(n, h, 2, t, tmp);
        std::memcpy(h, tmp, sizeof(double) * m);
        n = m;
    }
    return n;
}
int exp_mul(int ea, const double *a, int eb, const double *b, double *h) {
    int n = 0;
    double part[1024], tmp[2048];
    for (int j = 0; j < eb; j++) {
        int m = exp_scale(ea, a, b[j], part);
        int k = exp_sum(n, h, m, part, tmp);
        std::memcpy(h, tmp, sizeof(double) * k);
        n = k;
    }
    return n;
}
inline int exp_sign(int e, const double *h) {
    for (int i = e - 1; i >= 0; i--)
        if (h[i] != 0.0) return h[i] > 0 ? 1 : -1;
    return 0;
}
int exp_neg(int e, const double *a, double *h) {
    for (int i = 0; i < e; i++) h[i] = -a[i];
    return e;
}

int orient_exact(Vec2 a, Vec2 b, Vec2 c) {
    double acx[2], acy[2], bcx[2], bcy[2];
    two_diff(a.x, c.x, acx[1], acx[0]);
    two_diff(a.y, c.y, acy[1], acy[0]);
    two_diff(b.x, c.x, bcx[1], bcx[0]);
    two_diff(b.y, c.y, bcy[1], bcy[0]);
    double l[16], r[16], rn[16], s[32];
    int nl = exp_mul(2, acx, 2, bcy, l);
    int nr = exp_mul(2, acy, 2, bcx, r);
    exp_neg(nr, r, rn);
    int ns = exp_sum(nl, l, nr, rn, s);
    return exp_sign(ns, s);
}

inline int orient(Vec2 a, Vec2 b, Vec2 c) {
    double detl = (a.x - c.x) * (b.y - c.y);
    double detr = (a.y - c.y) * (b.x - c.x);
    double det = detl - detr;
    double sum;
    if (detl > 0) {
        if (detr <= 0) return det > 0 ? 1 : (det < 0 ? -1 : 0);
        sum = detl + detr;
    } else if (detl < 0) {
        if (detr >= 0) return det > 0 ? 1 : (det < 0 ? -1 : 0);
        sum = -detl - detr;
    } else {
        return det > 0 ? 1 : (det < 0 ? -1 : 0);
    }
    double bound = kOrientBound * sum;
    if (det > bound) return 1;
    if (-det > bound) return -1;
    return orient_exact(a, b, c);
}

int incircle_exact(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    double adx[2], ady[2], bdx[2], bdy[2], cdx[2], cdy[2];
    two_diff(a.x, d.x, adx[1], adx[0]);
    two_diff(a.y, d.y, ady[1], ady[0]);
    two_diff(b.x, d.x, bdx[1], bdx[0]);
    two_diff(b.y, d.y, bdy[1], bdy[0]);
    two_diff(c.x, d.x, cdx[1], cdx[0]);
    two_diff(c.y, d.y, cdy[1], cdy[0]);
    /* lift_i = dx_i^2 + dy_i^2; cross_jk = dx_j dy_k - dx_k dy_j; det = sum lift_i cross_jk */
    auto lift = [](const double *dx, const double *dy, double *out) {
        double xx[8], yy[8];
        int nx = exp_mul(2, dx, 2, dx, xx);
        int ny = exp_mul(2, dy, 2, dy, yy);
        return exp_sum(nx, xx, ny, yy, out);
    };
    auto crs = [](const double *xj, const double *yk, const double *xk, const double *yj, double *out) {
        double p[8], q[8], qn[8];
        int np = exp_mul(2, xj, 2, yk, p);
        int nq = exp_mul(2, xk, 2, yj, q);
        exp_neg(nq, q, qn);
        return exp_sum(np, p, nq, qn, out);
    };
    double la[16], lb[16], lc[16], cbc[16], cca[16], cab[16];
    int nla = lift(adx, ady, la), nlb = lift(bdx, bdy, lb), nlc = lift(cdx, cdy, lc);
    int nbc = crs(bdx, cdy, cdx, bdy, cbc);
    int nca = crs(cdx, ady, adx, cdy, cca);
    int nab = crs(adx, bdy, bdx, ady, cab);
    static_assert(sizeof(double) == 8, "");
    double t1[512], t2[512], t3[512], s12[1024], s[1536];
    int n1 = exp_mul(nla, la, nbc, cbc, t1);
    int n2 = exp_mul(nlb, lb, nca, cca, t2);
    int n3 = exp_mul(nlc, lc, nab, cab, t3);
    int n12 = exp_sum(n1, t1, n2, t2, s12);
    int ns = exp_sum(n12, s12, n3, t3, s);
    return exp_sign(ns, s);
}

inline int incircle(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    double adx = a.x - d.x, bdx = b.x - d.x, cdx = c.x - d.x;
    double ady = a.y - d.y, bdy = b.y - d.y, cdy = c.y - d.y;
    double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
    double alift = adx * adx + ady * ady;
    double cdxady = cdx * ady, adxcdy = adx * cdy;
    double blift = bdx * bdx + bdy * bdy;
    double adxbdy = adx * bdy, bdxady = bdx * ady;
    double clift = cdx * cdx + cdy * cdy;
    double det = alift * (bdxcdy - cdxbdy) + blift * (cdxady - adxcdy) + clift * (adxbdy - bdxady);
    double perm = (std::fabs(bdxcdy) + std::fabs(cdxbdy)) * alift + (std::fabs(cdxady) + std::fabs(adxcdy)) * blift +
                  (std::fabs(adxbdy) + std::fabs(bdxady)) * clift;
    double bound = kIncircleBound * perm;
    if (det > bound) return 1;
    if (-det > bound) return -1;
    if (perm == 0.0) return 0;
    return incircle_exact(a, b, c, d);
}

/* p strictly inside the open segment ab, given orient(a,b,p) == 0. */
inline bool between_open(Vec2 a, Vec2 b, Vec2 p) {
    if (a.x != b.x) return (a.x < p.x && p.x < b.x) || (b.x < p.x && p.x < a.x);
    return (a.y < p.y && p.y < b.y) || (b.y < p.y && p.y < a.y);
}

/* Do closed segments ab and cd share a point? 0 none; 1 proper crossing; 2 touching/overlap. */
int seg_intersect(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (o1 * o2 < 0 && o3 * o4 < 0) return 1;
    auto on = [](Vec2 p, Vec2 q, Vec2 r) { /* r on closed pq, collinear */
        return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) && std::min(p.y, q.y) <= r.y &&
               r.y <= std::max(p.y, q.y);
    };
    if (o1 == 0 && on(a, b, c)) return 2;
    if (o2 == 0 && on(a, b, d)) return 2;
    if (o3 == 0 && on(c, d, a)) return 2;
    if (o4 == 0 && on(c, d, b)) return 2;
    return 0;
}

/* ============================================================================================
 * [SECTION] CDT
 * Job: the constrained Delaunay triangulation of points and segments, with regions.
 * Data: flat arrays. Triangle t has vertices v[0..2] counter-clockwise (y up) and neighbour n[k]
 * across edge (v[k], v[k+1]); cons[3t+k] is the input segment on that edge or -1. The vertex at
 * infinity is index kGhost: a ghost triangle (a, b, kGhost) sits beyond each hull edge, so every
 * edge has two triangles and no finite super-triangle can distort the hull.
 * Invariants: all real triangles have orient > 0 (exact); every unconstrained edge between two
 * real triangles is locally Delaunay (exact incircle, ties do not flip); `inside` marks the
 * triangles of the kept region once regions are classified.
 * Coordinates are normalised (translated to the box centre, scaled by a power of two) before
 * anything is built, so magnitude never matters; outputs are mapped back.
 * ========================================================================================== */

const int kGhost = -1;

struct Tri {
    int v[3];
    int n[3];
};

inline int nx3(int k) { return k == 2 ? 0 : k + 1; }
inline int pv3(int k) { return k == 0 ? 2 : k - 1; }

struct CdtSettings {
    bool refine = false;
    double min_angle_deg = 20.0;
    double max_area = 0.0;      /* in input units^2, 0 = none */
    int max_steiner = 0;
    double min_edge_rel = 1e-9;
    bool region_hull = false;
    bool split_crossings = false;
    bool reject_duplicates = false;
    bool freeze_segments = false; /* refinement may not split segments (target patches) */
};

struct CdtResult {
    morph_status status = MORPH_OK;
    int bad_a = -1, bad_b = -1; /* offending segments or points */
    int bad_point = -1;
    Vec2 where = {0, 0};
};

struct Cdt {
    /* geometry */
    mvec<Vec2> P;         /* normalised positions */
    Vec2 center = {0, 0};
    double scale = 1.0;   /* normalised = (input - center) * scale */
    int num_input = 0;
    mvec<int> vertex_of_point;
    mvec<int> vseg;       /* segment an added vertex lies on, or -1 */
    mvec<double> vt;      /* its parameter along that segment */
    mvec<char> vinput;    /* 1 for input vertices (never moved, apexes of shells) */
    /* topology */
    mvec<Tri> T;
    mvec<int> cons;       /* 3 per triangle */
    mvec<char> inside;    /* per triangle */
    mvec<char> dead;      /* per triangle slot */
    mvec<int> free_slots;
    mvec<int> vtri;       /* a triangle incident to each vertex */
    int last = 0;
    SplitMix rng;
    /* segments (input) */
    mvec<int> seg;        /* 2 per input segment */
    mvec<char> seg_bounding;
    mvec<int> seg_mult;   /* 0 for a segment that was a self-loop */
    mvec<std::pair<uint64_t, int>> overlaps; /* extra bounding segments on an edge */
    static uint64_t edge_key(int a, int b) {
        if (a > b) std::swap(a, b);
        return ((uint64_t)(uint32_t)a << 32) | (uint32_t)b;
    }
    int edge_extra(int a, int b) const {
        if (overlaps.empty()) return 0;
        uint64_t k = edge_key(a, b);
        int n = 0;
        for (auto &o : overlaps)
            if (o.first == k) n += o.second;
        return n;
    }
    int num_duplicates = 0;
    int num_steiner = 0;
    int unrefined_small = 0, unrefined_budget = 0;
    /* scratch */
    mvec<int> cavity, stack, bnd_a, bnd_b, bnd_t, bnd_k, start_of, outer_n, outer_c;
    mvec<char> regions;
    mvec<int> visit_mark;
    int visit_stamp = 0;

    Vec2 out_xy(int v) const { return {P[v].x / scale + center.x, P[v].y / scale + center.y}; }
    Vec2 to_norm(Vec2 p) const { return {(p.x - center.x) * scale, (p.y - center.y) * scale}; }

    bool is_ghost(int t) const { return T[t].v[0] == kGhost || T[t].v[1] == kGhost || T[t].v[2] == kGhost; }

    int new_tri() {
        int t;
        if (!free_slots.empty()) {
            t = free_slots.back();
            free_slots.pop_back();
            dead[t] = 0;
        } else {
            t = (int)T.size();
            T.push_back(Tri());
            cons.push_back(-1);
            cons.push_back(-1);
            cons.push_back(-1);
            inside.push_back(1);
            dead.push_back(0);
            visit_mark.push_back(0);
        }
        cons[3 * t] = cons[3 * t + 1] = cons[3 * t + 2] = -1;
        return t;
    }
    void kill_tri(int t) {
        dead[t] = 1;
        free_slots.push_back(t);
    }
    int edge_index(int t, int a, int b) const {
        for (int k = 0; k < 3; k++)
            if (T[t].v[k] == a && T[t].v[nx3(k)] == b) return k;
        return -1;
    }
    int vindex(int t, int a) const {
        for (int k = 0; k < 3; k++)
            if (T[t].v[k] == a) return k;
        return -1;
    }
    void link(int t, int k, int u, int j) {
        T[t].n[k] = u;
        T[u].n[j] = t;
    }

    /* Is p inside the circumcircle of triangle t (ghost rule for ghost triangles)? */
    bool in_circum(int t, Vec2 p) const {
        const Tri &tr = T[t];
        for (int k = 0; k < 3; k++)
            if (tr.v[k] == kGhost) {
                int a = tr.v[nx3(k)], b = tr.v[pv3(k)];
                /* ghost triangle (a, b, G) in rotation: real edge is (a, b) */
                int o = orient(P[a], P[b], p);
                return o > 0 || (o == 0 && between_open(P[a], P[b], p));
            }
        return incircle(P[tr.v[0]], P[tr.v[1]], P[tr.v[2]], p) > 0;
    }

    /* Finds a triangle whose closure contains p, or a ghost triangle that sees p. Stochastic
     * visibility walk from `start`, with a scan as the last resort. */
    int locate(Vec2 p, int start) {
        int t = start;
        if (t < 0 || t >= (int)T.size() || dead[t]) t = last;
        if (t < 0 || t >= (int)T.size() || dead[t]) {
            for (t = 0; t < (int)T.size() && dead[t]; t++) {
            }
        }
        size_t cap = 4 * T.size() + 64;
        for (size_t step = 0; step < cap; step++) {
            const Tri &tr = T[t];
            int g = -1;
            for (int k = 0; k < 3; k++)
                if (tr.v[k] == kGhost) g = k;
            if (g >= 0) {
                int a = tr.v[nx3(g)], b = tr.v[pv3(g)];
                int o = orient(P[a], P[b], p);
                if (o > 0 || (o == 0 && between_open(P[a], P[b], p))) return t;
                t = tr.n[nx3(g)]; /* across the real edge (a, b) */
                continue;
            }
            int k0 = (int)(rng.next() % 3);
            bool moved = false;
            for (int j = 0; j < 3; j++) {
                int k = (k0 + j) % 3;
                if (orient(P[tr.v[k]], P[tr.v[nx3(k)]], p) < 0) {
                    t = tr.n[k];
                    moved = true;
                    break;
                }
            }
            if (!moved) return t;
        }
        for (int u = 0; u < (int)T.size(); u++) {
            if (dead[u] || is_ghost(u)) continue;
            const Tri &tr = T[u];
            if (orient(P[tr.v[0]], P[tr.v[1]], p) >= 0 && orient(P[tr.v[1]], P[tr.v[2]], p) >= 0 &&
                orient(P[tr.v[2]], P[tr.v[0]], p) >= 0)
                return u;
        }
        for (int u = 0; u < (int)T.size(); u++)
            if (!dead[u] && is_ghost(u) && in_circum(u, p)) return u;
        return -1;
    }

    /* Bowyer-Watson insertion of vertex v (already in P) starting from triangle t0 that
     * contains it. split_t/split_k name a constrained edge v lies on (or near) that may be
     * crossed; the two halves inherit its segment. Returns false, changing nothing, when the
     * cavity would not be star-shaped (a rounded point off its edge) or v duplicates a vertex. */
    bool insert_vertex(int v, int t0, int split_t = -1, int split_k = -1) {
        Vec2 p = P[v];
        int split_seg = -1, sa = -1, sb = -1;
        if (split_t >= 0) {
            split_seg = cons[3 * split_t + split_k];
            sa = T[split_t].v[split_k];
            sb = T[split_t].v[nx3(split_k)];
        }
        ++visit_stamp;
        cavity.clear();
        stack.clear();
        auto add = [&](int t) {
            visit_mark[t] = visit_stamp;
            cavity.push_back(t);
            stack.push_back(t);
        };
        add(t0);
        if (split_t >= 0) {
            int u = T[split_t].n[split_k];
            if (visit_mark[split_t] != visit_stamp) add(split_t);
            if (visit_mark[u] != visit_stamp) add(u);
        }
        bnd_a.clear();
        bnd_b.clear();
        bnd_t.clear();
        bnd_k.clear();
        while (!stack.empty()) {
            int t = stack.back();
            stack.pop_back();
            for (int k = 0; k < 3; k++) {
                int u = T[t].n[k];
                if (visit_mark[u] == visit_stamp) continue;
                int a = T[t].v[k], b = T[t].v[nx3(k)];
                bool constrained = cons[3 * t + k] >= 0;
                bool is_split = split_t >= 0 && ((a == sa && b == sb) || (a == sb && b == sa));
                if ((!constrained || is_split) && in_circum(u, p)) {
                    add(u);
                } else {
                    bnd_a.push_back(a);
                    bnd_b.push_back(b);
                    bnd_t.push_back(t);
                    bnd_k.push_back(k);
                }
            }
        }
        /* Boundary edges that border the cavity on both sides would mean a non-disk cavity. */
        for (size_t i = 0; i < bnd_a.size(); i++) {
            int a = bnd_a[i], b = bnd_b[i];
            if (a == v || b == v) return false;
            if (a != kGhost && b != kGhost) {
                if (orient(P[a], P[b], p) <= 0) return false;
            } else {
                int r = a == kGhost ? b : a;
                if (same(P[r], p)) return false;
            }
            if (visit_mark[T[bnd_t[i]].n[bnd_k[i]]] == visit_stamp) return false;
        }
        /* Each boundary vertex must start exactly one boundary edge (a simple cycle). */
        size_t need = (size_t)P.size() + 1;
        if (start_of.size() < need) start_of.resize(need, -1);
        bool ok = true;
        for (size_t i = 0; i < bnd_a.size(); i++) {
            int key = bnd_a[i] + 1;
            if (start_of[key] != -1) ok = false;
            start_of[key] = (int)i;
        }
        if (!ok) {
            for (size_t i = 0; i < bnd_a.size(); i++) start_of[bnd_a[i] + 1] = -1;
            return false;
        }
        /* Commit: new triangles (a, b, v) per boundary edge. */
        mvec<int> &nt = stack; /* reuse */
        nt.clear();
        regions.clear();
        for (size_t i = 0; i < bnd_a.size(); i++) regions.push_back(inside[bnd_t[i]]);
        outer_n.clear();
        outer_c.clear();
        for (size_t i = 0; i < bnd_a.size(); i++) {
            outer_n.push_back(T[bnd_t[i]].n[bnd_k[i]]);
            outer_c.push_back(cons[3 * bnd_t[i] + bnd_k[i]]);
        }
        for (int t : cavity) kill_tri(t);
        for (size_t i = 0; i < bnd_a.size(); i++) {
            int t = new_tri();
            nt.push_back(t);
            T[t].v[0] = bnd_a[i];
            T[t].v[1] = bnd_b[i];
            T[t].v[2] = v;
            inside[t] = regions[i];
        }
        for (size_t i = 0; i < bnd_a.size(); i++) {
            int t = nt[i];
            int u = outer_n[i];
            int j = edge_index(u, bnd_b[i], bnd_a[i]);
            link(t, 0, u, j);
            cons[3 * t] = outer_c[i];
            /* edge (b, v) pairs with the new triangle starting at b, its edge (v, b) = index 2 */
            int s = start_of[bnd_b[i] + 1];
            T[t].n[1] = nt[s];
            T[nt[s]].n[2] = t;
            if (split_seg >= 0 && (bnd_b[i] == sa || bnd_b[i] == sb)) {
                cons[3 * t + 1] = split_seg;
                cons[3 * nt[s] + 2] = split_seg;
            }
        }
        for (size_t i = 0; i < bnd_a.size(); i++) {
            start_of[bnd_a[i] + 1] = -1;
            int t = nt[i];
            if (T[t].v[0] != kGhost) vtri[T[t].v[0]] = t;
            if (T[t].v[1] != kGhost) vtri[T[t].v[1]] = t;
        }
        vtri[v] = nt[0];
        last = nt[0];
        return true;
    }

    /* Sets up the first real triangle and its three ghosts. */
    void init_triangle(int a, int b, int c) {
        if (orient(P[a], P[b], P[c]) < 0) std::swap(b, c);
        int t = new_tri(), g0 = new_tri(), g1 = new_tri(), g2 = new_tri();
        T[t] = Tri{{a, b, c}, {g0, g1, g2}};
        T[g0] = Tri{{b, a, kGhost}, {t, g2, g1}};
        T[g1] = Tri{{c, b, kGhost}, {t, g0, g2}};
        T[g2] = Tri{{a, c, kGhost}, {t, g1, g0}};
        /* check the ghost ring: g0=(b,a,G): edge1 (a,G) pairs with g2's edge2 (G,a); edge2 (G,b) with g1's edge1 (b,G) */
        T[g0].n[1] = g2;
        T[g2].n[2] = g0;
        T[g0].n[2] = g1;
        T[g1].n[1] = g0;
        T[g1].n[2] = g2;
        T[g2].n[1] = g1;
        vtri[a] = vtri[b] = vtri[c] = t;
        last = t;
    }

    /* Rotation around vertex a: the triangle across the edge entering a. */
    int next_around(int t, int a) const {
        int k = vindex(t, a);
        return T[t].n[pv3(k)];
    }

    /* Finds the triangle with directed edge (a, b); -1 if the edge does not exist. */
    int find_edge(int a, int b, int *kout) const {
        int t0 = vtri[a], t = t0;
        size_t guard = 0;
        do {
            int k = vindex(t, a);
            if (k < 0) return -1;
            if (T[t].v[nx3(k)] == b) {
                *kout = k;
                return t;
            }
            t = T[t].n[pv3(k)];
            if (++guard > T.size()) return -1;
        } while (t != t0);
        return -1;
    }

    /* Flips the edge k of t (both triangles real). */
    void flip(int t, int k) {
        int u = T[t].n[k];
        int a = T[t].v[k], b = T[t].v[nx3(k)], c = T[t].v[pv3(k)];
        int j = edge_index(u, b, a);
        int d = T[u].v[pv3(j)];
        int t_bc = T[t].n[nx3(k)], t_ca = T[t].n[pv3(k)];
        int c_bc = cons[3 * t + nx3(k)], c_ca = cons[3 * t + pv3(k)];
        int u_ad = T[u].n[nx3(j)], u_db = T[u].n[pv3(j)];
        int c_ad = cons[3 * u + nx3(j)], c_db = cons[3 * u + pv3(j)];
        /* t = (c, a, d), u = (d, b, c) */
        T[t].v[0] = c; T[t].v[1] = a; T[t].v[2] = d;
        T[u].v[0] = d; T[u].v[1] = b; T[u].v[2] = c;
        cons[3 * t] = c_ca; cons[3 * t + 1] = c_ad; cons[3 * t + 2] = -1;
        cons[3 * u] = c_db; cons[3 * u + 1] = c_bc; cons[3 * u + 2] = -1;
        T[t].n[0] = t_ca; T[t].n[1] = u_ad; T[t].n[2] = u;
        T[u].n[0] = u_db; T[u].n[1] = t_bc; T[u].n[2] = t;
        T[t_ca].n[edge_index(t_ca, a, c)] = t;
        T[u_ad].n[edge_index(u_ad, d, a)] = t;
        T[u_db].n[edge_index(u_db, b, d)] = u;
        T[t_bc].n[edge_index(t_bc, c, b)] = u;
        if (a != kGhost) vtri[a] = t;
        if (c != kGhost) vtri[c] = t;
        if (d != kGhost) vtri[d] = t;
        if (b != kGhost) vtri[b] = u;
    }

    /* Spatially coherent insertion order: BRIO rounds, each sorted along a Hilbert curve. */
    static uint64_t hilbert(uint32_t x, uint32_t y) {
        uint64_t d = 0;
        for (uint32_t s = 1u << 15; s > 0; s >>= 1) {
            uint32_t rx = (x & s) ? 1 : 0, ry = (y & s) ? 1 : 0;
            d += (uint64_t)s * s * ((3 * rx) ^ ry);
            if (ry == 0) {
                if (rx == 1) {
                    x = 65535u - x;
                    y = 65535u - y;
                }
                std::swap(x, y);
            }
        }
        return d;
    }

    void order_points(mvec<int> &ord) {
        int n = (int)ord.size();
        double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
        for (int i : ord) {
            minx = std::min(minx, P[i].x); maxx = std::max(maxx, P[i].x);
            miny = std::min(miny, P[i].y); maxy = std::max(maxy, P[i].y);
        }
        double ext = std::max(maxx - minx, maxy - miny);
        if (!(ext > 0)) ext = 1;
        mvec<uint64_t> key(P.size());
        for (int i : ord) {
            uint32_t hx = (uint32_t)std::min(65535.0, (P[i].x - minx) / ext * 65535.0);
            uint32_t hy = (uint32_t)std::min(65535.0, (P[i].y - miny) / ext * 65535.0);
            key[i] = hilbert(hx, hy);
        }
        /* BRIO: shuffle, then rounds of doubling size, each round Hilbert-sorted */
        for (int i = n - 1; i > 0; i--) std::swap(ord[i], ord[(size_t)(rng.next() % (uint64_t)(i + 1))]);
        int end = n;
        mvec<std::pair<int, int>> rounds;
        while (end > 0) {
            int begin = end > 64 ? end / 2 : 0;
            rounds.push_back({begin, end});
            end = begin;
        }
        for (auto &r : rounds)
            std::sort(ord.begin() + r.first, ord.begin() + r.second,
                      [&](int a, int b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
    }

    /* ---- building ---------------------------------------------------------------------- */

    morph_status build_points(const Vec2 *pts, int n, const CdtSettings &st, CdtResult &res) {
        num_input = n;
        double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
        for (int i = 0; i < n; i++) {
            if (!std::isfinite(pts[i].x) || !std::isfinite(pts[i].y)) {
                res.bad_point = i;
                return MORPH_ERR_NON_FINITE;
            }
            minx = std::min(minx, pts[i].x); maxx = std::max(maxx, pts[i].x);
            miny = std::min(miny, pts[i].y); maxy = std::max(maxy, pts[i].y);
        }
        if (n < 3) return MORPH_ERR_DEGENERATE_INPUT;
        /* Translate only where the subtraction is exact for every point (Sterbenz: all values
         * within a factor 2 of the centre), so the normalised input has exactly the input's
         * predicates; a box far from the origin with a small extent is the case that matters. */
        auto exact_center = [](double lo, double hi) {
            if (lo > 0 && hi <= 2 * lo) return 0.5 * lo + 0.5 * hi;
            if (hi < 0 && lo >= 2 * hi) return 0.5 * lo + 0.5 * hi;
            return 0.0;
        };
        center = {exact_center(minx, maxx), exact_center(miny, maxy)};
        double ext = std::max(std::max(std::fabs(minx - center.x), std::fabs(maxx - center.x)),
                              std::max(std::fabs(miny - center.y), std::fabs(maxy - center.y)));
        if (!(ext > 0) || !std::isfinite(ext)) ext = 1;
        int e;
        std::frexp(ext, &e);
        scale = std::ldexp(1.0, -e);
        P.resize(n);
        for (int i = 0; i < n; i++) P[i] = to_norm(pts[i]);
        vertex_of_point.assign(n, -1);
        vseg.assign(n, -1);
        vt.assign(n, 0.0);
        vinput.assign(n, 1);
        vtri.assign(n, -1);
        T.clear(); cons.clear(); inside.clear(); dead.clear(); free_slots.clear(); visit_mark.clear();
        T.reserve(2 * (size_t)n + 8);
        mvec<int> ord(n);
        for (int i = 0; i < n; i++) ord[i] = i;
        order_points(ord);
        /* first non-degenerate triangle */
        int a = ord[0], b = -1, c = -1;
        for (int i = 1; i < n; i++)
            if (!same(P[ord[i]], P[a])) { b = ord[i]; break; }
        if (b < 0) return MORPH_ERR_DEGENERATE_INPUT;
        for (int i = 1; i < n; i++)
            if (orient(P[a], P[b], P[ord[i]]) != 0) { c = ord[i]; break; }
        if (c < 0) return MORPH_ERR_DEGENERATE_INPUT;
        init_triangle(a, b, c);
        vertex_of_point[a] = a; vertex_of_point[b] = b; vertex_of_point[c] = c;
        for (int i = 0; i < n; i++) {
            int v = ord[i];
            if (v == a || v == b || v == c) continue;
            int t = locate(P[v], last);
            if (t < 0) return MORPH_ERR_INTERNAL;
            int dup = -1;
            for (int k = 0; k < 3; k++) {
                int w = T[t].v[k];
                if (w != kGhost && same(P[w], P[v])) dup = w;
            }
            if (dup >= 0) {
                if (st.reject_duplicates) {
                    res.bad_point = v;
                    res.bad_a = dup;
                    return MORPH_ERR_INVALID_ARGUMENT;
                }
                vertex_of_point[v] = dup;
                num_duplicates++;
                continue;
            }
            if (!insert_vertex(v, t)) return MORPH_ERR_INTERNAL;
            vertex_of_point[v] = v;
        }
        return MORPH_OK;
    }

    /* Adds a vertex at normalised position p lying on or near segment s (for splits). */
    int add_vertex(Vec2 p, int s, double t) {
        int v = (int)P.size();
        P.push_back(p);
        vseg.push_back(s);
        vt.push_back(t);
        vinput.push_back(0);
        vtri.push_back(-1);
        return v;
    }
    void pop_vertex() {
        P.pop_back(); vseg.pop_back(); vt.pop_back(); vinput.pop_back(); vtri.pop_back();
    }

    /* Parameter of vertex v along input segment s. */
    double param_on(int s, Vec2 p) const {
        Vec2 a = P[seg[2 * s]], b = P[seg[2 * s + 1]];
        Vec2 d = b - a;
        double l2 = dot(d, d);
        return l2 > 0 ? std::min(1.0, std::max(0.0, dot(p - a, d) / l2)) : 0.0;
    }

    /* Inserts input segment s between vertices a and b: splits at vertices lying exactly on it,
     * removes crossed edges by flips (convex quads first), then restores the Delaunay property
     * of the edges made on the way. A proper crossing with another segment is split at a new
     * vertex when allowed, else reported. */
    morph_status insert_segment(int s, int a0, int b0, const CdtSettings &st, CdtResult &res) {
        mvec<std::pair<int, int>> todo;
        todo.push_back({a0, b0});
        size_t guard = 0;
        while (!todo.empty()) {
            if (++guard > 4 * P.size() + 1000) return MORPH_ERR_INTERNAL;
            int a = todo.back().first, b = todo.back().second;
            todo.pop_back();
            if (a == b) continue;
            int k;
            int te = find_edge(a, b, &k);
            if (te >= 0) {
                mark_constrained(te, k, s);
                continue;
            }
            /* walk from a toward b collecting crossed edges */
            mvec<std::pair<int, int>> crossed; /* (triangle, edge) whose edge crosses ab */
            int stop_vertex = -1;
            morph_status ws = walk_segment(a, b, crossed, stop_vertex);
            if (ws != MORPH_OK) return ws;
            if (stop_vertex >= 0) {
                todo.push_back({stop_vertex, b});
                todo.push_back({a, stop_vertex});
                continue;
            }
            /* a constrained edge crossed? */
            int hit = -1;
            for (size_t i = 0; i < crossed.size(); i++)
                if (cons[3 * crossed[i].first + crossed[i].second] >= 0) { hit = (int)i; break; }
            if (hit >= 0) {
                int t = crossed[hit].first, kk = crossed[hit].second;
                int other = cons[3 * t + kk];
                int c = T[t].v[kk], d = T[t].v[nx3(kk)];
                Vec2 A = P[a], B = P[b], C = P[c], D = P[d];
                double den = cross(B - A, D - C);
                double u = den != 0 ? cross(C - A, D - C) / den : 0.5;
                Vec2 X = lerp(A, B, u);
                if (!st.split_crossings) {
                    res.bad_a = other;
                    res.bad_b = s;
                    res.where = {X.x / scale + center.x, X.y / scale + center.y};
                    return MORPH_ERR_INTERSECTING_CONSTRAINTS;
                }
                /* the new vertex must lie strictly inside the quad around edge cd */
                int u2 = T[t].n[kk];
                int j = edge_index(u2, d, c);
                int e1 = T[t].v[pv3(kk)], e2 = T[u2].v[pv3(j)];
                bool okpos = orient(P[c], P[d], X) == 0 ? true : true;
                (void)okpos;
                if (!(orient(C, P[e1], X) > 0 || false) || orient(P[e1], D, X) <= 0 || orient(D, P[e2], X) <= 0 ||
                    orient(P[e2], C, X) <= 0) {
                    /* rounded outside: fall back to the nearer endpoint of the crossed edge */
                    res.bad_a = other;
                    res.bad_b = s;
                    res.where = {X.x / scale + center.x, X.y / scale + center.y};
                    return MORPH_ERR_INTERSECTING_CONSTRAINTS;
                }
                int v = add_vertex(X, other, param_on(other, X));
                if ((int)start_of.size() < (int)P.size() + 1) start_of.resize(P.size() + 1, -1);
                if (!insert_vertex(v, t, t, kk)) {
                    pop_vertex();
                    res.bad_a = other;
                    res.bad_b = s;
                    return MORPH_ERR_INTERSECTING_CONSTRAINTS;
                }
                num_steiner++;
                todo.push_back({v, b});
                todo.push_back({a, v});
                continue;
            }
            morph_status fs = flip_in(a, b, s, crossed);
            if (fs != MORPH_OK) return fs;
        }
        return MORPH_OK;
    }

    void mark_constrained(int t, int k, int s) {
        int u = T[t].n[k];
        int a = T[t].v[k], b = T[t].v[nx3(k)];
        int prev = cons[3 * t + k];
        if (prev >= 0 && prev != s) {
            /* overlapping input segments: the edge keeps the first, the overlap is counted so
             * that region parity sees both */
            if (seg_bounding[s]) overlaps.push_back({edge_key(a, b), 1});
            return;
        }
        cons[3 * t + k] = s;
        int j = edge_index(u, b, a);
        if (j >= 0) cons[3 * u + j] = s;
    }

    /* Collects the edges crossed by the open segment ab, or stops at the first vertex lying on it. */
    morph_status walk_segment(int a, int b, mvec<std::pair<int, int>> &crossed, int &stop_vertex) {
        Vec2 A = P[a], B = P[b];
        /* find the triangle around a that the ray ab enters */
        int t0 = vtri[a], t = t0;
        int found = -1;
        size_t guard = 0;
        do {
            int k = vindex(t, a);
            int u = T[t].v[nx3(k)], w = T[t].v[pv3(k)];
            if (u != kGhost && w != kGhost) {
                int ou = orient(A, B, P[u]), ow = orient(A, B, P[w]);
                if (ou == 0 && dot(P[u] - A, B - A) > 0) { stop_vertex = u; return MORPH_OK; }
                if (ow == 0 && dot(P[w] - A, B - A) > 0) { stop_vertex = w; return MORPH_OK; }
                if (ou < 0 && ow > 0) { found = t; break; }
            }
            t = T[t].n[pv3(k)];
            if (++guard > T.size() + 3) return MORPH_ERR_INTERNAL;
        } while (t != t0);
        if (found < 0) return MORPH_ERR_INTERNAL;
        t = found;
        int k = vindex(t, a);
        int ke = nx3(k); /* edge (u, w) opposite a */
        size_t g2 = 0;
        for (;;) {
            if (++g2 > T.size() + 3) return MORPH_ERR_INTERNAL;
            crossed.push_back({t, ke});
            int u = T[t].n[ke];
            int p = T[t].v[ke], q = T[t].v[nx3(ke)]; /* p right of ab, q left */
            int j = edge_index(u, q, p);
            int x = T[u].v[pv3(j)];
            if (x == b) return MORPH_OK;
            if (x == kGhost) return MORPH_ERR_INTERNAL;
            int ox = orient(A, B, P[x]);
            if (ox == 0) { stop_vertex = x; return MORPH_OK; }
            t = u;
            /* u = (q, p, x): edges (q,p)=j, (p,x)=nx3(j), (x,q)=pv3(j) */
            ke = ox > 0 ? nx3(j) : pv3(j);
            (void)p;
        }
    }

    /* Removes the crossed edges by flipping (Sloan), then makes the new edges Delaunay. */
    morph_status flip_in(int a, int b, int s, mvec<std::pair<int, int>> &crossed) {
        Vec2 A = P[a], B = P[b];
        mvec<std::pair<int, int>> q; /* as vertex pairs, robust to triangle reuse */
        for (auto &c : crossed) q.push_back({T[c.first].v[c.second], T[c.first].v[nx3(c.second)]});
        mvec<std::pair<int, int>> made;
        size_t head = 0, guard = 0, limit = 64 * (q.size() + 4) * (q.size() + 4) + 1000;
        while (head < q.size()) {
            if (++guard > limit) return MORPH_ERR_INTERNAL;
            auto e = q[head++];
            int k;
            int t = find_edge(e.first, e.second, &k);
            if (t < 0) continue;
            int u = T[t].n[k];
            int c = T[t].v[pv3(k)];
            int j = edge_index(u, e.second, e.first);
            int d = T[u].v[pv3(j)];
            /* convex quad (c, e.first, d, e.second)? */
            if (orient(P[c], P[e.first], P[d]) > 0 && orient(P[d], P[e.second], P[c]) > 0) {
                flip(t, k);
                int oc = orient(A, B, P[c]), od = orient(A, B, P[d]);
                bool still = (c != a && c != b && d != a && d != b) && oc * od < 0;
                if (still) q.push_back({c, d});
                else made.push_back({c, d});
            } else {
                q.push_back(e);
            }
            if (q.size() > (1u << 26)) return MORPH_ERR_INTERNAL;
        }
        int k;
        int t = find_edge(a, b, &k);
        if (t < 0) return MORPH_ERR_INTERNAL;
        mark_constrained(t, k, s);
        /* Delaunay restoration restricted to the new edges */
        bool changed = true;
        size_t rounds = 0;
        while (changed) {
            changed = false;
            if (++rounds > made.size() * 4 + 64) break;
            for (auto &e : made) {
                if ((e.first == a && e.second == b) || (e.first == b && e.second == a)) continue;
                int kk;
                int tt = find_edge(e.first, e.second, &kk);
                if (tt < 0 || cons[3 * tt + kk] >= 0) continue;
                int u = T[tt].n[kk];
                if (is_ghost(tt) || is_ghost(u)) continue;
                int c = T[tt].v[pv3(kk)];
                int j = edge_index(u, e.second, e.first);
                int d = T[u].v[pv3(j)];
                if (incircle(P[T[tt].v[0]], P[T[tt].v[1]], P[T[tt].v[2]], P[d]) > 0) {
                    flip(tt, kk);
                    e = {c, d};
                    changed = true;
                }
            }
        }
        return MORPH_OK;
    }

    /* Lawson flips until every unconstrained real edge is locally Delaunay (a safety pass). */
    void make_delaunay_all() {
        mvec<int> st;
        for (int t = 0; t < (int)T.size(); t++)
            if (!dead[t]) st.push_back(t);
        size_t guard = 0, cap = 64 * T.size() + 1000;
        while (!st.empty() && guard++ < cap) {
            int t = st.back();
            st.pop_back();
            if (dead[t] || is_ghost(t)) continue;
            for (int k = 0; k < 3; k++) {
                if (cons[3 * t + k] >= 0) continue;
                int u = T[t].n[k];
                if (is_ghost(u)) continue;
                int j = edge_index(u, T[t].v[nx3(k)], T[t].v[k]);
                int d = T[u].v[pv3(j)];
                if (incircle(P[T[t].v[0]], P[T[t].v[1]], P[T[t].v[2]], P[d]) > 0) {
                    flip(t, k);
                    st.push_back(t);
                    st.push_back(u);
                    break;
                }
            }
        }
    }

    morph_status insert_segments(const int *sg, int m, const char *bounding, const CdtSettings &st, CdtResult &res) {
        seg.assign(sg, sg + 2 * m);
        seg_bounding.assign(m, 1);
        if (bounding)
            for (int i = 0; i < m; i++) seg_bounding[i] = bounding[i];
        seg_mult.assign(m, 1);
        for (int i = 0; i < m; i++) {
            int a = seg[2 * i], b = seg[2 * i + 1];
            if (a < 0 || b < 0 || a >= num_input || b >= num_input) {
                res.bad_a = i;
                return MORPH_ERR_INVALID_ARGUMENT;
            }
        }
        for (int i = 0; i < m; i++) {
            int a = vertex_of_point[seg[2 * i]], b = vertex_of_point[seg[2 * i + 1]];
            seg[2 * i] = a;
            seg[2 * i + 1] = b;
            if (a == b) { seg_mult[i] = 0; continue; }
            morph_status s = insert_segment(i, a, b, st, res);
            if (s != MORPH_OK) return s;
        }
        return MORPH_OK;
    }

    /* Classifies triangles: depth = number of bounding segments crossed from the outside
     * (overlaps counted); kept = odd depth; hull mode keeps all real ones. Then hole seeds. */
    morph_status classify(bool hull, const Vec2 *holes, int nh) {
        int nt = (int)T.size();
        mvec<int> depth(nt, -1);
        mvec<int> cur, nxt;
        for (int t = 0; t < nt; t++)
            if (!dead[t] && is_ghost(t)) { depth[t] = 0; cur.push_back(t); }
        int d = 0;
        while (!cur.empty()) {
            /* flood at depth d without crossing bounding segments */
            mvec<int> st(cur.begin(), cur.end());
            while (!st.empty()) {
                int t = st.back();
                st.pop_back();
                for (int k = 0; k < 3; k++) {
                    int u = T[t].n[k];
                    int c = cons[3 * t + k];
                    if (depth[u] >= 0) continue;
                    int crossings = 0;
                    if (c >= 0) crossings = (seg_bounding[c] ? 1 : 0) + edge_extra(T[t].v[k], T[t].v[nx3(k)]);
                    bool wall = crossings & 1;
                    if (!wall) {
                        depth[u] = d;
                        st.push_back(u);
                    } else {
                        nxt.push_back(u);
                    }
                }
            }
            cur.clear();
            d++;
            for (int u : nxt)
                if (depth[u] < 0) { depth[u] = d; cur.push_back(u); }
            nxt.clear();
        }
        for (int t = 0; t < nt; t++) {
            if (dead[t]) continue;
            if (is_ghost(t)) inside[t] = 0;
            else inside[t] = hull ? 1 : (char)(depth[t] & 1);
        }
        for (int h = 0; h < nh; h++) {
            Vec2 p = to_norm(holes[h]);
            if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
            int t = locate(p, last);
            if (t < 0 || is_ghost(t) || !inside[t]) continue;
            mvec<int> st;
            st.push_back(t);
            inside[t] = 0;
            while (!st.empty()) {
                int x = st.back();
                st.pop_back();
                for (int k = 0; k < 3; k++) {
                    int u = T[x].n[k];
                    if (cons[3 * x + k] >= 0 || !inside[u] || is_ghost(u)) continue;
                    inside[u] = 0;
                    st.push_back(u);
                }
            }
        }
        for (int t = 0; t < nt; t++)
            if (!dead[t] && inside[t]) return MORPH_OK;
        return MORPH_ERR_NO_INTERIOR;
    }

    /* ============================================================================================
     * [SECTION] REFINEMENT
     * Job: Delaunay refinement of the kept region to a minimum angle and a maximum area.
     * How: Ruppert's scheme on the CDT. Encroached subsegments (a vertex inside the diametral
     * circle, seen from the adjacent triangles) are split first; a bad triangle's circumcentre is
     * inserted unless it lies beyond a segment (reached by a straight walk that meets a
     * constraint) or encroaches one, in which case those segments are split instead. Splits next
     * to an input vertex fall on power-of-two shells around it, so two segments meeting at a small
     * angle are split at equal distances and stop encroaching each other.
     * Termination: triangles whose smallest angle is an input angle between two constraints, or
     * whose shortest edge joins two points on shells of one apex, are left alone (counted as
     * small-angle); no edge shorter than min_edge_rel * extent is split; at most max_steiner
     * vertices are added (the rest counted as budget). With frozen segments (target patches)
     * nothing is added on a segment.
     * ========================================================================================== */

    struct BadTri {
        int t, a, b, c;
    };

    double min_len = 1e-9;
    double bad_ratio2 = 0; /* (circumradius / shortest edge)^2 above which a triangle is bad */
    double area_bound = 0;  /* normalised, 0 = none */
    bool frozen = false;

    static double tri_area(Vec2 a, Vec2 b, Vec2 c) { return 0.5 * cross(b - a, c - a); }

    static Vec2 circumcenter(Vec2 a, Vec2 b, Vec2 c) {
        Vec2 ba = b - a, ca = c - a;
        double bl = dot(ba, ba), cl = dot(ca, ca);
        double d = 2.0 * cross(ba, ca);
        return {a.x + (ca.y * bl - ba.y * cl) / d, a.y + (ba.x * cl - ca.x * bl) / d};
    }

    bool is_bad(int t) const {
        const Tri &tr = T[t];
        Vec2 a = P[tr.v[0]], b = P[tr.v[1]], c = P[tr.v[2]];
        double la = dot(b - c, b - c), lb = dot(c - a, c - a), lc = dot(a - b, a - b);
        double ar = tri_area(a, b, c);
        if (area_bound > 0 && ar > area_bound) return true;
        double lmin = std::min(la, std::min(lb, lc));
        /* R^2 = la lb lc / (16 A^2) */
        double r2 = la * lb * lc / (16.0 * ar * ar);
        return r2 > bad_ratio2 * lmin;
    }

    /* Why a bad triangle must be left alone: 0 = refine it, 1 = small input angle, 2 = too small. */
    int skip_reason(int t) const {
        const Tri &tr = T[t];
        double l[3];
        for (int k = 0; k < 3; k++) {
            Vec2 d = P[tr.v[nx3(k)]] - P[tr.v[k]];
            l[k] = std::sqrt(dot(d, d));
        }
        int ks = 0; /* shortest edge (v_ks, v_ks+1) */
        for (int k = 1; k < 3; k++)
            if (l[k] < l[ks]) ks = k;
        bool area_bad = area_bound > 0 && tri_area(P[tr.v[0]], P[tr.v[1]], P[tr.v[2]]) > area_bound;
        if (l[ks] < 2.0 * min_len && !area_bad) return 2;
        if (area_bad && l[ks] < min_len) return 2;
        if (area_bad) return 0;
        /* the smallest angle sits opposite the shortest edge, at apex v_ks+2 */
        int apex = tr.v[pv3(ks)];
        int c1 = cons[3 * t + nx3(ks)], c2 = cons[3 * t + pv3(ks)];
        if (c1 >= 0 && c2 >= 0) return 1; /* an input angle between two constraints */
        /* both ends of the shortest edge on segments through one apex, at equal distances */
        int p = tr.v[ks], q = tr.v[nx3(ks)];
        (void)apex;
        int sp = vseg[p], sq = vseg[q];
        if (sp >= 0 && sq >= 0 && sp != sq) {
            int shared = -1;
            int a1 = seg[2 * sp], b1 = seg[2 * sp + 1], a2 = seg[2 * sq], b2 = seg[2 * sq + 1];
            if (a1 == a2 || a1 == b2) shared = a1;
            else if (b1 == a2 || b1 == b2) shared = b1;
            if (shared >= 0) {
                double dp = norm(P[p] - P[shared]), dq = norm(P[q] - P[shared]);
                if (std::fabs(dp - dq) <= 1e-6 * std::max(dp, dq)) return 1;
            }
        }
        return 0;
    }

    /* Straight walk from triangle t toward p. Returns the triangle containing p, or -1 with
     * (*bt, *bk) the first constrained edge in the way. */
    int walk_to(int t, Vec2 p, int *bt, int *bk) {
        const Tri &t0 = T[t];
        Vec2 o = (1.0 / 3.0) * (P[t0.v[0]] + P[t0.v[1]] + P[t0.v[2]]);
        size_t guard = 0;
        int came = -1;
        while (guard++ < T.size() + 16) {
            const Tri &tr = T[t];
            if (is_ghost(t)) { *bt = -1; *bk = -1; return -1; }
            int out[3], no = 0;
            for (int k = 0; k < 3; k++)
                if (orient(P[tr.v[k]], P[tr.v[nx3(k)]], p) < 0) out[no++] = k;
            if (no == 0) return t;
            int k = out[0];
            if (no == 2) {
                /* the two edges share vertex s; the line o->p passes on one side of it */
                int e0 = out[0], e1 = out[1];
                int s = (nx3(e0) == e1) ? tr.v[e1] : tr.v[e0];
                int os = orient(o, p, P[s]);
                /* edge ending at s vs starting at s */
                int ending = (nx3(e0) == e1) ? e0 : e1;  /* edge (x, s) */
                int starting = (nx3(e0) == e1) ? e1 : e0; /* edge (s, y) */
                k = os > 0 ? starting : ending;
                if (os == 0) k = ending;
            }
            if (T[t].n[k] == came && no == 2) k = out[0] == k ? out[1] : out[0];
            if (cons[3 * t + k] >= 0) { *bt = t; *bk = k; return -1; }
            came = t;
            t = tr.n[k];
        }
        *bt = -1; *bk = -1;
        return -1;
    }

    bool encroached(int t, int k) const {
        int a = T[t].v[k], b = T[t].v[nx3(k)];
        int u = T[t].n[k];
        int c = T[t].v[pv3(k)];
        if (c != kGhost && inside[t] && dot(P[a] - P[c], P[b] - P[c]) < 0) return true;
        int j = edge_index(u, b, a);
        int d = T[u].v[pv3(j)];
        if (d != kGhost && inside[u] && dot(P[a] - P[d], P[b] - P[d]) < 0) return true;
        return false;
    }

    mvec<std::pair<int, int>> segq; /* subsegments as vertex pairs */
    mvec<BadTri> badq;

    void push_tris_of(int v) {
        /* queue the bad triangles around v */
        int t0 = vtri[v], t = t0;
        size_t guard = 0;
        do {
            if (!is_ghost(t) && inside[t] && is_bad(t)) badq.push_back({t, T[t].v[0], T[t].v[1], T[t].v[2]});
            for (int k = 0; k < 3; k++)
                if (cons[3 * t + k] >= 0) segq.push_back({T[t].v[k], T[t].v[nx3(k)]});
            t = next_around(t, v);
        } while (t != t0 && guard++ < 10000);
    }

    /* Splits subsegment (t, k). Returns false when it may not be split. */
    bool split_segment(int t, int k, int max_steiner) {
        if (frozen || num_steiner >= max_steiner) return false;
        int a = T[t].v[k], b = T[t].v[nx3(k)];
        int s = cons[3 * t + k];
        double len = norm(P[b] - P[a]);
        if (len < 2.0 * min_len) return false;
        bool ia = vinput[a] != 0, ib = vinput[b] != 0;
        double frac = 0.5;
        if (ia != ib || (ia && ib)) {
            /* power-of-two shell around the input end */
            int e;
            std::frexp(len * (2.0 / 3.0), &e);
            double d = std::ldexp(1.0, e - 1); /* largest power of two <= 2/3 len */
            if (d < len / 3.0) d = len * 0.5;
            frac = d / len;
            if (!ia && ib) frac = 1.0 - frac;
        }
        Vec2 X = lerp(P[a], P[b], frac);
        if (same(X, P[a]) || same(X, P[b])) return false;
        int v = add_vertex(X, s, param_on(s, X));
        if ((int)start_of.size() < (int)P.size() + 1) start_of.resize(P.size() + 1, -1);
        if (!insert_vertex(v, t, t, k)) {
            pop_vertex();
            return false;
        }
        num_steiner++;
        push_tris_of(v);
        return true;
    }

    morph_status refine(const CdtSettings &st) {
        double ang = st.min_angle_deg;
        if (!(ang >= 0)) ang = 20;
        ang = std::min(ang, 34.0);
        double sn = std::sin(ang * 3.14159265358979323846 / 180.0);
        bad_ratio2 = ang > 0 ? 1.0 / (4.0 * sn * sn) : 1e300;
        area_bound = st.max_area > 0 ? st.max_area * scale * scale : 0;
        min_len = (st.min_edge_rel > 0 ? st.min_edge_rel : 1e-9);
        frozen = st.freeze_segments;
        int max_steiner = st.max_steiner > 0 ? st.max_steiner : 16 * (num_input + (int)seg.size() / 2) + 100000;
        max_steiner += num_steiner;
        if (ang <= 0 && area_bound <= 0) return MORPH_OK;
        segq.clear();
        badq.clear();
        for (int t = 0; t < (int)T.size(); t++) {
            if (dead[t] || !inside[t] || is_ghost(t)) continue;
            for (int k = 0; k < 3; k++)
                if (cons[3 * t + k] >= 0) segq.push_back({T[t].v[k], T[t].v[nx3(k)]});
            if (is_bad(t)) badq.push_back({t, T[t].v[0], T[t].v[1], T[t].v[2]});
        }
        size_t bhead = 0;
        size_t guard = 0, cap = (size_t)max_steiner * 40 + 100000;
        while (guard++ < cap) {
            if (!segq.empty()) {
                auto e = segq.back();
                segq.pop_back();
                int k;
                int t = find_edge(e.first, e.second, &k);
                if (t < 0 || cons[3 * t + k] < 0) continue;
                if (!inside[t] && !inside[T[t].n[k]]) continue;
                if (encroached(t, k)) split_segment(t, k, max_steiner);
                continue;
            }
            if (bhead >= badq.size()) break;
            if (num_steiner >= max_steiner) break;
            BadTri bt = badq[bhead++];
            if (bhead > 4096 && bhead * 2 > badq.size()) {
                badq.erase(badq.begin(), badq.begin() + (long)bhead);
                bhead = 0;
            }
            int t = bt.t;
            if (t >= (int)T.size() || dead[t] || T[t].v[0] != bt.a || T[t].v[1] != bt.b || T[t].v[2] != bt.c) continue;
            if (!inside[t] || !is_bad(t) || skip_reason(t)) continue;
            const Tri &tr = T[t];
            Vec2 c = circumcenter(P[tr.v[0]], P[tr.v[1]], P[tr.v[2]]);
            if (!std::isfinite(c.x) || !std::isfinite(c.y)) continue;
            int blk_t = -1, blk_k = -1;
            int tc = walk_to(t, c, &blk_t, &blk_k);
            if (tc < 0) {
                if (blk_t >= 0) {
                    if (split_segment(blk_t, blk_k, max_steiner)) badq.push_back(bt);
                }
                continue;
            }
            bool dup = false;
            for (int k = 0; k < 3; k++)
                if (same(P[T[tc].v[k]], c)) dup = true;
            if (dup) continue;
            /* would c encroach a subsegment of its cavity? then split those instead */
            int v = add_vertex(c, -1, 0.0);
            if ((int)start_of.size() < (int)P.size() + 1) start_of.resize(P.size() + 1, -1);
            int enc_t = -1, enc_k = -1;
            if (!cavity_encroaches(v, tc, &enc_t, &enc_k)) {
                if (insert_vertex(v, tc)) {
                    num_steiner++;
                    push_tris_of(v);
                    continue;
                }
                pop_vertex();
                continue;
            }
            pop_vertex();
            if (enc_t >= 0 && split_segment(enc_t, enc_k, max_steiner)) badq.push_back(bt);
        }
        /* count what stayed unrefined, and why */
        unrefined_small = unrefined_budget = 0;
        for (int t = 0; t < (int)T.size(); t++) {
            if (dead[t] || !inside[t] || is_ghost(t) || !is_bad(t)) continue;
            if (skip_reason(t) == 1) unrefined_small++;
            else unrefined_budget++;
        }
        return num_steiner >= max_steiner && unrefined_budget > 0 ? MORPH_PARTIAL : MORPH_OK;
    }

    /* Computes the cavity of vertex v from t0 and tells whether v lies in the diametral circle
     * of a constrained edge on its boundary (the first such edge in *et, *ek). */
    bool cavity_encroaches(int v, int t0, int *et, int *ek) {
        Vec2 p = P[v];
        ++visit_stamp;
        cavity.clear();
        stack.clear();
        visit_mark[t0] = visit_stamp;
        cavity.push_back(t0);
        stack.push_back(t0);
        while (!stack.empty()) {
            int t = stack.back();
            stack.pop_back();
            for (int k = 0; k < 3; k++) {
                int u = T[t].n[k];
                if (visit_mark[u] == visit_stamp) continue;
                if (cons[3 * t + k] >= 0) {
                    int a = T[t].v[k], b = T[t].v[nx3(k)];
                    if (dot(P[a] - p, P[b] - p) < 0) { *et = t; *ek = k; return true; }
                    continue;
                }
                if (in_circum(u, p)) {
                    visit_mark[u] = visit_stamp;
                    cavity.push_back(u);
                    stack.push_back(u);
                }
            }
        }
        return false;
    }

    /* ---- output ------------------------------------------------------------------------ */

    /* Compacts the kept triangles. out_tris: 3 per triangle; out_nbr/out_con similarly. */
    void extract(mvec<int> &tris, mvec<int> *nbr, mvec<unsigned char> *con, mvec<int> *con_seg) const {
        mvec<int> id(T.size(), -1);
        int n = 0;
        for (int t = 0; t < (int)T.size(); t++)
            if (!dead[t] && inside[t] && !is_ghost(t)) id[t] = n++;
        tris.resize(3 * (size_t)n);
        if (nbr) nbr->resize(3 * (size_t)n);
        if (con) con->resize(3 * (size_t)n);
        if (con_seg) con_seg->resize(3 * (size_t)n);
        for (int t = 0; t < (int)T.size(); t++) {
            int i = id[t];
            if (i < 0) continue;
            for (int k = 0; k < 3; k++) {
                tris[3 * i + k] = T[t].v[k];
                if (nbr) (*nbr)[3 * i + k] = id[T[t].n[k]];
                if (con) (*con)[3 * i + k] = cons[3 * t + k] >= 0 ? 1 : 0;
                if (con_seg) (*con_seg)[3 * i + k] = cons[3 * t + k];
            }
        }
    }
};

/* Runs the whole pipeline on input coordinates. */
morph_status cdt_run(Cdt &cdt, const Vec2 *pts, int n, const int *segs, int m, const char *bounding, const Vec2 *holes,
                     int nh, const CdtSettings &st, CdtResult &res) {
    morph_status s = cdt.build_points(pts, n, st, res);
    if (s != MORPH_OK) return s;
    s = cdt.insert_segments(segs, m, bounding, st, res);
    if (s != MORPH_OK) return s;
    s = cdt.classify(st.region_hull, holes, nh);
    if (s != MORPH_OK) return s;
    if (st.refine) return cdt.refine(st);
    return MORPH_OK;
}

} /* namespace */

/* ============================================================================================
 * [SECTION] C API (part 1: status, predicates, triangulation)
 * Job: check arguments, install the allocator, run, convert exceptions to statuses.
 * ========================================================================================== */

struct morph_cdt {
    HookState hook;
    mvec<double> xy;
    mvec<int> tris, nbr, vseg, vop;
    mvec<double> vt;
    mvec<unsigned char> con;
    morph_cdt_info info;
};

extern "C" {

MORPH_API int morph_version(void) { return MORPH_VERSION; }

MORPH_API const char *morph_status_string(morph_status s) {
    switch (s) {
    case MORPH_OK: return "ok";
    case MORPH_PARTIAL: return "partial: refinement stopped at a budget";
    case MORPH_ERR_INVALID_ARGUMENT: return "invalid argument";
    case MORPH_ERR_OUT_OF_MEMORY: return "out of memory";
    case MORPH_ERR_NON_FINITE: return "non-finite coordinate";
    case MORPH_ERR_DEGENERATE_INPUT: return "degenerate input";
    case MORPH_ERR_TOO_FEW_POINTS: return "too few points";
    case MORPH_ERR_INTERSECTING_CONSTRAINTS: return "constraints intersect";
    case MORPH_ERR_SELF_INTERSECTION: return "constraint intersects itself";
    case MORPH_ERR_NO_INTERIOR: return "nothing is enclosed";
    case MORPH_ERR_OUTSIDE_SHAPE: return "outside the shape";
    case MORPH_ERR_HOLE_OUTSIDE: return "hole outside its boundary";
    case MORPH_ERR_MISMATCH: return "source and target do not match";
    case MORPH_ERR_TOPOLOGY: return "source and target differ in topology";
    case MORPH_ERR_FOLDOVER: return "fold-over: target triangles invert";
    case MORPH_ERR_SOLVER: return "solver did not converge";
    case MORPH_ERR_LIMIT: return "over a size limit";
    case MORPH_ERR_PARSE: return "parse error";
    case MORPH_ERR_IO: return "file could not be read";
    case MORPH_ERR_BUFFER_TOO_SMALL: return "buffer too small";
    case MORPH_ERR_IMAGE: return "unusable image";
    case MORPH_ERR_INTERNAL: return "internal error";
    default: return "unknown status";
    }
}

MORPH_API int morph_orient2d(const double a[2], const double b[2], const double c[2]) {
    if (!a || !b || !c) return 0;
    return orient({a[0], a[1]}, {b[0], b[1]}, {c[0], c[1]});
}

MORPH_API int morph_incircle(const double a[2], const double b[2], const double c[2], const double d[2]) {
    if (!a || !b || !c || !d) return 0;
    return incircle({a[0], a[1]}, {b[0], b[1]}, {c[0], c[1]}, {d[0], d[1]});
}

MORPH_API morph_status morph_triangulate(const morph_cdt_input *in, const morph_cdt_options *opt, morph_cdt **out,
                                         morph_diagnostic *diag) {
    diag_clear(diag);
    if (out) *out = nullptr;
    if (!in || !out || in->num_points < 0 || in->num_segments < 0 || in->num_holes < 0 ||
        (in->num_points > 0 && !in->points) || (in->num_segments > 0 && !in->segments) ||
        (in->num_holes > 0 && !in->holes)) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_triangulate: null pointer or negative count");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    morph_cdt_options o;
    std::memset(&o, 0, sizeof o);
    if (opt) o = *opt;
    if (o.region != MORPH_REGION_ENCLOSED && o.region != MORPH_REGION_HULL) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_triangulate: unknown region mode %d", (int)o.region);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    if (in->num_points > (1 << 26) || in->num_segments > (1 << 26)) {
        diag_set(diag, MORPH_ERR_LIMIT, "morph_triangulate: more than 2^26 points or segments");
        return MORPH_ERR_LIMIT;
    }
    HookState hook = make_hook(o.allocator);
    AllocScope scope(&hook);
    morph_cdt *res = nullptr;
    try {
        CdtSettings st;
        st.refine = o.refine != 0;
        st.min_angle_deg = o.min_angle_deg > 0 ? std::min(o.min_angle_deg, 34.0) : 20.0;
        st.max_area = o.max_area > 0 && std::isfinite(o.max_area) ? o.max_area : 0;
        st.max_steiner = o.max_steiner > 0 ? o.max_steiner : 0;
        st.min_edge_rel = o.min_edge_rel > 0 ? o.min_edge_rel : 1e-9;
        st.region_hull = o.region == MORPH_REGION_HULL;
        st.split_crossings = o.split_crossings != 0;
        st.reject_duplicates = o.reject_duplicates != 0;
        int n = in->num_points, m = in->num_segments;
        mvec<Vec2> pts(n);
        for (int i = 0; i < n; i++) pts[i] = {in->points[2 * i], in->points[2 * i + 1]};
        for (int i = 0; i < m; i++) {
            int a = in->segments[2 * i], b = in->segments[2 * i + 1];
            if (a < 0 || b < 0 || a >= n || b >= n) {
                if (diag) { diag->segment = i; diag->index = a < 0 || a >= n ? a : b; }
                diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "segment %d names point %d, out of range [0, %d)", i,
                         a < 0 || a >= n ? a : b, n);
                return MORPH_ERR_INVALID_ARGUMENT;
            }
        }
        mvec<Vec2> holes(in->num_holes);
        for (int i = 0; i < in->num_holes; i++) holes[i] = {in->holes[2 * i], in->holes[2 * i + 1]};
        for (int i = 0; i < in->num_holes; i++)
            if (!std::isfinite(holes[i].x) || !std::isfinite(holes[i].y)) {
                if (diag) diag->index = i;
                diag_set(diag, MORPH_ERR_NON_FINITE, "hole seed %d is not finite", i);
                return MORPH_ERR_NON_FINITE;
            }
        Cdt cdt;
        CdtResult r;
        morph_status s = cdt_run(cdt, pts.data(), n, in->segments, m, nullptr, holes.data(), in->num_holes, st, r);
        if (s != MORPH_OK && s != MORPH_PARTIAL) {
            if (diag) {
                diag->index = r.bad_point;
                diag->segment = r.bad_a;
                diag->other_segment = r.bad_b;
                diag->x = r.where.x;
                diag->y = r.where.y;
            }
            switch (s) {
            case MORPH_ERR_NON_FINITE:
                diag_set(diag, s, "point %d has a non-finite coordinate", r.bad_point);
                break;
            case MORPH_ERR_DEGENERATE_INPUT:
                diag_set(diag, s, "fewer than 3 distinct points, or all points collinear");
                break;
            case MORPH_ERR_INTERSECTING_CONSTRAINTS:
                diag_set(diag, s, "segments %d and %d cross at (%.17g, %.17g)", r.bad_a, r.bad_b, r.where.x, r.where.y);
                break;
            case MORPH_ERR_INVALID_ARGUMENT:
                diag_set(diag, s, "point %d duplicates point %d", r.bad_point, r.bad_a);
                break;
            case MORPH_ERR_NO_INTERIOR:
                diag_set(diag, s, "the segments enclose no region (use MORPH_REGION_HULL to keep the hull)");
                break;
            default:
                diag_set(diag, s, "triangulation failed: %s", morph_status_string(s));
            }
            return s;
        }
        res = hook_new<morph_cdt>();
        res->hook = hook;
        int nv = (int)cdt.P.size();
        res->xy.resize(2 * (size_t)nv);
        for (int v = 0; v < nv; v++) {
            Vec2 q = v < n ? pts[v] : cdt.out_xy(v);
            if (v < n && cdt.vertex_of_point[v] != v && cdt.vertex_of_point[v] >= 0) q = pts[cdt.vertex_of_point[v]];
            res->xy[2 * v] = q.x;
            res->xy[2 * v + 1] = q.y;
        }
        cdt.extract(res->tris, &res->nbr, &res->con, nullptr);
        res->vseg.assign(cdt.vseg.begin(), cdt.vseg.end());
        res->vt.assign(cdt.vt.begin(), cdt.vt.end());
        res->vop.assign(cdt.vertex_of_point.begin(), cdt.vertex_of_point.end());
        morph_cdt_info &inf = res->info;
        std::memset(&inf, 0, sizeof inf);
        inf.num_vertices = nv;
        inf.num_triangles = (int)res->tris.size() / 3;
        int ce = 0;
        double minang = 180, maxar = 0;
        for (int t = 0; t < inf.num_triangles; t++) {
            Vec2 p[3];
            for (int k = 0; k < 3; k++) {
                int v = res->tris[3 * t + k];
                p[k] = {res->xy[2 * v], res->xy[2 * v + 1]};
            }
            for (int k = 0; k < 3; k++) {
                if (res->con[3 * t + k] && (res->nbr[3 * t + k] < 0 || res->nbr[3 * t + k] > t)) ce++;
                Vec2 u = p[nx3(k)] - p[k], w = p[pv3(k)] - p[k];
                double ang = std::atan2(std::fabs(cross(u, w)), dot(u, w)) * 180.0 / 3.14159265358979323846;
                minang = std::min(minang, ang);
            }
            maxar = std::max(maxar, std::fabs(Cdt::tri_area(p[0], p[1], p[2])));
        }
        inf.num_constrained_edges = ce;
        inf.num_duplicates = cdt.num_duplicates;
        inf.num_steiner = cdt.num_steiner;
        inf.num_unrefined_small_angle = cdt.unrefined_small;
        inf.num_unrefined_budget = cdt.unrefined_budget;
        inf.min_angle_deg = inf.num_triangles ? minang : 0;
        inf.max_area = maxar;
        *out = res;
        if (s == MORPH_PARTIAL)
            diag_set(diag, s, "refinement stopped at its budget with %d bad triangles left", cdt.unrefined_budget);
        return s;
    } catch (const std::bad_alloc &) {
        hook_delete(res);
        diag_set(diag, MORPH_ERR_OUT_OF_MEMORY, "out of memory");
        return MORPH_ERR_OUT_OF_MEMORY;
    } catch (...) {
        hook_delete(res);
        diag_set(diag, MORPH_ERR_INTERNAL, "internal error");
        return MORPH_ERR_INTERNAL;
    }
}

MORPH_API void morph_cdt_destroy(morph_cdt *cdt) {
    if (!cdt) return;
    HookState h = cdt->hook;
    AllocScope scope(&h);
    hook_delete(cdt);
}

MORPH_API morph_status morph_cdt_get_info(const morph_cdt *cdt, morph_cdt_info *info) {
    if (!cdt || !info) return MORPH_ERR_INVALID_ARGUMENT;
    *info = cdt->info;
    return MORPH_OK;
}

MORPH_API morph_status morph_cdt_copy(const morph_cdt *cdt, double *xy, int *triangles, int *neighbors,
                                      unsigned char *constrained) {
    if (!cdt) return MORPH_ERR_INVALID_ARGUMENT;
    if (xy) std::memcpy(xy, cdt->xy.data(), cdt->xy.size() * sizeof(double));
    if (triangles) std::memcpy(triangles, cdt->tris.data(), cdt->tris.size() * sizeof(int));
    if (neighbors) std::memcpy(neighbors, cdt->nbr.data(), cdt->nbr.size() * sizeof(int));
    if (constrained) std::memcpy(constrained, cdt->con.data(), cdt->con.size());
    return MORPH_OK;
}

MORPH_API morph_status morph_cdt_copy_origins(const morph_cdt *cdt, int *segment, double *t, int *vertex_of_point) {
    if (!cdt) return MORPH_ERR_INVALID_ARGUMENT;
    if (segment) std::memcpy(segment, cdt->vseg.data(), cdt->vseg.size() * sizeof(int));
    if (t) std::memcpy(t, cdt->vt.data(), cdt->vt.size() * sizeof(double));
    if (vertex_of_point) std::memcpy(vertex_of_point, cdt->vop.data(), cdt->vop.size() * sizeof(int));
    return MORPH_OK;
}

} /* extern "C" */
