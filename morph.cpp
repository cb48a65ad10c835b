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
 *   [SECTION] SOLVER                   sparse matrices, two-column PCG (IC(0) / Jacobi / multigrid), BiCGSTAB
 *   [SECTION] CORRESPONDENCE           coarse mesh, fold detection and repair, dense mesh, patches
 *   [SECTION] SMOOTHING                the last stage: symmetric Dirichlet over the dense mesh, features pinned, never folding
 *   [SECTION] MAPS                     harmonic disk maps, the direct mode, composition, L3, travelling points,
 *                                      and the build: build_map, a driver over the stages of one Build
 *   [SECTION] PATHS                    intermediate positions at t: linear, as-rigid-as-possible, fold correction
 *   [SECTION] RENDERING                morph frames (frame_setup, run_rows, render_band), exact outline
 *                                      coverage, deformation (four steps), inpainting, mesh export
 *   [SECTION] TRACING                  marching squares, topology-keeping simplification, outline pairing
 *   [SECTION] FILE FORMAT              the .morph reader
 *   [SECTION] C API                    the functions of morph.h in three parts (status, predicates and
 *                                      triangulation; shapes and maps; rendering and export); exceptions stop here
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
/* The morph_ functions are the library's only exported symbols, also where it is compiled with
 * -fvisibility=hidden (the Makefile does). */
#if !defined(MORPH_API) && (defined(__GNUC__) || defined(__clang__))
#define MORPH_API __attribute__((visibility("default")))
#endif
#include "morph.h"

/* No floating-point contraction (a * b + c into one fused multiply-add), whatever the flags:
 * with -march=native or -mfma a compiler may fuse where it likes, and then the same formula
 * rounds differently in two places that must agree (a query's location walk and the mesh it
 * walks, a SIMD path and the plain one). The predicates' exact parts use std::fma by name. */
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>
#include <new>
#include <thread>
#include <utility>
#include <vector>

/* SSE2 (every x86-64 CPU has it) for the render inner loop; other targets use the scalar path,
 * which computes the same integers. MORPH_NO_SIMD turns it off. */
#if !defined(MORPH_NO_SIMD) && (defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2))
#include <emmintrin.h>
#define MORPH_SSE2 1
#else
#define MORPH_SSE2 0
#endif
/* AVX2 for the same loop where the compiler can build it beside the baseline (GCC and Clang on
 * x86-64) and the CPU reports it at run time. MORPH_NO_AVX2 turns it off. */
#if MORPH_SSE2 && !defined(MORPH_NO_AVX2) && defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define MORPH_AVX2 1
#else
#define MORPH_AVX2 0
#endif
/* AVX-512 (F, BW, VL) for the same loops on CPUs that have it, likewise. MORPH_NO_AVX512 turns it
 * off. */
#if MORPH_AVX2 && !defined(MORPH_NO_AVX512)
#define MORPH_AVX512 1
#else
#define MORPH_AVX512 0
#endif

/* The SIMD loops over a row's three edges and four coordinates keep their vectors in registers
 * only when unrolled, which -O2 does not do by itself (it was 40% of a frame). */
#if defined(__clang__)
#define MORPH_UNROLL _Pragma("unroll")
#elif defined(__GNUC__)
#define MORPH_UNROLL _Pragma("GCC unroll 16")
#else
#define MORPH_UNROLL
#endif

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
    morph_workspace *ws; /* a map build's workspace, else null */
    bool recycling;      /* what is freed may be taken at once: a map recycled into ws between
                          * builds, or a render call's scratch */
};

thread_local const HookState *t_alloc = nullptr;

void *base_alloc(const HookState *h, size_t n) {
    void *p = h && h->custom ? h->hook.alloc(h->hook.user, n ? n : 1) : std::malloc(n ? n : 1);
    if (!p) throw std::bad_alloc();
    return p;
}

void base_free(const HookState *h, void *p) {
    if (h && h->custom) h->hook.free(h->hook.user, p);
    else std::free(p);
}

} /* namespace */

/* A workspace: blocks of kWorkspaceBlock bytes or more that a build (or a recycled map) freed,
 * kept for the next build. Fixed slots, so keeping a block allocates nothing. Its blocks come
 * from, and go back to, the allocator it was created with; a build may only use it with that
 * allocator, so a block may leave in a map and be freed there. */
struct morph_workspace {
    static const int kSlots = 64;
    struct Block {
        void *p;
        size_t bytes;
        bool ready; /* may be taken: a caller's workspace hands out what a build freed only to the next build */
    };
    Block slot[kSlots];
    int n;
    bool own; /* a build's own for the call: what it frees serves its later arrays at once, a
               * block a request of at least four fifths of it (it may stay in the map) */
    HookState base;
    std::mutex lock; /* a render call's worker threads share the call's workspace */
    /* Blocks handed out during the current call that are bigger than their request, with their
     * size: given back, a block keeps it (else a block would shrink to each request it served
     * and soon fit none of its old size). Forgotten when a call ends, so an entry never
     * outlives its block; a block missing here is kept at its request's size, which is safe. */
    static const int kLent = 128;
    Block lent[kLent];
    int nlent;
};

namespace {

/* Blocks from 64 KiB: glibc maps blocks of 128 KiB and up afresh (or trims its heap below them)
 * until its thresholds adapt, so a build that freed and asked again for such blocks paid for
 * fresh pages each time (a 500-vertex build in a new process: 1.25 -> 0.8 ms; 10k: 22 -> 17). */
const size_t kWorkspaceBlock = (size_t)64 << 10;

/* The smallest kept block of n bytes or more, if it is at most twice that (a fourth more in a
 * build's own workspace over a caller's allocator, whose blocks may stay in the map): a small
 * array does not take a block a big one will want. A build's own workspace over the C allocator
 * takes any bigger block and gives the rest back. */
void *workspace_take(morph_workspace *w, size_t n) {
    int best = -1;
    /* a build's own workspace over the C allocator gives a block back to its size (below) */
    const bool trim = w->own && !w->base.custom;
    size_t most = trim ? std::numeric_limits<size_t>::max() : w->own ? n + n / 4 : 2 * n;
    for (int i = 0; i < w->n; i++)
        if (w->slot[i].ready && w->slot[i].bytes >= n && w->slot[i].bytes <= most && (best < 0 || w->slot[i].bytes < w->slot[best].bytes))
            best = i;
    if (best < 0) return nullptr;
    void *p = w->slot[best].p;
    size_t bytes = w->slot[best].bytes;
    w->slot[best] = w->slot[--w->n];
    if (trim && bytes > n + n / 4) {
        /* shrinking keeps the block's first pages, already touched, where they are */
        if (void *q = std::realloc(p, n)) return q;
    }
    if (bytes > n && w->nlent < morph_workspace::kLent) w->lent[w->nlent++] = {p, bytes, true};
    return p;
}

/* The end (or start) of a call that used the workspace. */
void workspace_forget_lent(morph_workspace *w) { w->nlent = 0; }

/* Keeps block p of n usable bytes; with every slot taken, the smallest block goes back to the
 * allocator (p itself, if it is the smallest). In a caller's workspace a block a build frees
 * waits for the next build: a build that reused its own blocks would leave a set the next
 * one fits less well. */
void workspace_keep(morph_workspace *w, void *p, size_t n, bool ready) {
    for (int i = 0; i < w->nlent; i++)
        if (w->lent[i].p == p) {
            n = std::max(n, w->lent[i].bytes);
            w->lent[i] = w->lent[--w->nlent];
            break;
        }
    if (w->n < morph_workspace::kSlots) {
        w->slot[w->n++] = {p, n, ready};
        return;
    }
    int small = 0;
    for (int i = 1; i < w->n; i++)
        if (w->slot[i].bytes < w->slot[small].bytes) small = i;
    if (w->slot[small].bytes >= n) {
        base_free(&w->base, p);
        return;
    }
    base_free(&w->base, w->slot[small].p);
    w->slot[small] = {p, n, ready};
}

/* Between builds: every kept block may be taken. */
void workspace_ready(morph_workspace *w) {
    for (int i = 0; i < w->n; i++) w->slot[i].ready = true;
}

void *hook_alloc(size_t n) {
    const HookState *h = t_alloc;
    if (h && h->ws && n >= kWorkspaceBlock) {
        std::lock_guard<std::mutex> guard(h->ws->lock);
        if (void *p = workspace_take(h->ws, n)) return p;
    }
    return base_alloc(h, n);
}

/* Frees p, of n bytes as allocated (a block from a workspace may be larger: the rest is not
 * used again until the allocator has it back). */
void hook_free(void *p, size_t n) {
    if (!p) return;
    const HookState *h = t_alloc;
    if (h && h->ws && n >= kWorkspaceBlock) {
        std::lock_guard<std::mutex> guard(h->ws->lock);
        workspace_keep(h->ws, p, n, h->ws->own || h->recycling);
    } else {
        base_free(h, p);
    }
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

/* The two hooks allocate from the same place (what one allocates, the other may free). */
bool same_allocator(const HookState &a, const HookState &b) {
    if (a.custom != b.custom) return false;
    return !a.custom || (a.hook.alloc == b.hook.alloc && a.hook.free == b.hook.free && a.hook.user == b.hook.user);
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
    void deallocate(T *p, size_t n) noexcept { hook_free(p, n * sizeof(T)); }
    template <class U>
    bool operator==(const HookAllocator<U> &) const noexcept { return true; }
    template <class U>
    bool operator!=(const HookAllocator<U> &) const noexcept { return false; }
};

template <class T>
using mvec = std::vector<T, HookAllocator<T>>;

/* Gives v's block back now, not when v goes. */
template <class V>
void release(V &v) {
    V().swap(v);
}

template <class T, class... Args>
T *hook_new(Args &&...args) {
    void *p = hook_alloc(sizeof(T));
    try {
        return new (p) T(std::forward<Args>(args)...);
    } catch (...) {
        hook_free(p, sizeof(T));
        throw;
    }
}

template <class T>
void hook_delete(T *p) {
    if (!p) return;
    p->~T();
    hook_free(p, sizeof(T));
}

/* A C caller may store any int in an enum field; read it as an int before comparing (an out
 * of range value in a C++ enum is undefined behaviour, and so is loading one: hence the field
 * by reference, its bytes copied). */
template <class E>
int enum_int(const E &e) {
    static_assert(sizeof(E) == sizeof(int), "enums are int-sized");
    int v;
    std::memcpy(&v, &e, sizeof v);
    return v;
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

/* Stable sort of (key << 32 | index) words by their upper 32 bits: three passes of 11 bits
 * (LSD radix). Words that come in ascending index order leave equal keys in index order, which
 * is what sorting the (key, index) pairs gives. */
template <class Vec>
void radix_sort_by_key32(Vec &a, Vec &tmp) {
    const size_t n = a.size();
    if (n < 2) return;
    tmp.resize(n);
    uint32_t count[2048];
    for (int pass = 0; pass < 3; pass++) {
        const int shift = 32 + 11 * pass;
        std::memset(count, 0, sizeof count);
        for (size_t i = 0; i < n; i++) count[(a[i] >> shift) & 2047u]++;
        if (count[(a[0] >> shift) & 2047u] == n) continue; /* one bucket: this digit sorts nothing */
        uint32_t sum = 0;
        for (uint32_t &c : count) {
            uint32_t k = c;
            c = sum;
            sum += k;
        }
        for (size_t i = 0; i < n; i++) tmp[count[(a[i] >> shift) & 2047u]++] = a[i];
        a.swap(tmp);
    }
}

inline int popcount64(uint64_t x) {
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0Full;
    return (int)((x * 0x0101010101010101ull) >> 56);
}

void diag_clear(morph_diagnostic *d) {
    if (!d) return;
    std::memset(d, 0, sizeof *d);
    d->constraint = d->other_constraint = d->side = d->segment = d->other_segment = d->index = -1;
    d->suggest_sample = -1;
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

/* px: how far a feature sample may map from its counterpart, either way, in a built map */
const double kFeatureTolerance = 1e-4;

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
const double kTiny = 1e-280; /* below this the floating-point filters may have underflowed */

/* Scales the components of expansions by one power of two so the largest is near 1: exact, and
 * it keeps the products of the exact stage away from underflow and overflow. */
void exp_normalize(double *const *e, const int *n, int count) {
    double m = 0;
    for (int i = 0; i < count; i++)
        for (int k = 0; k < n[i]; k++) m = std::max(m, std::fabs(e[i][k]));
    if (m == 0) return;
    int ex;
    std::frexp(m, &ex);
    if (ex > -30 && ex < 30) return;
    for (int i = 0; i < count; i++)
        for (int k = 0; k < n[i]; k++) e[i][k] = std::ldexp(e[i][k], -ex);
}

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

inline void fast_two_sum(double a, double b, double &x, double &y) {
    x = a + b;
    double bv = x - a;
    y = b - bv;
}

/* Expansions: arrays of non-overlapping doubles in increasing magnitude, zeros removed
 * (Shewchuk's fast_expansion_sum_zeroelim and scale_expansion_zeroelim, linear time). */
int exp_sum(int ea, const double *e, int eb, const double *f, double *h) {
    if (ea == 0) { std::memcpy(h, f, sizeof(double) * eb); return eb; }
    if (eb == 0) { std::memcpy(h, e, sizeof(double) * ea); return ea; }
    int i = 0, j = 0, n = 0;
    double Q, Qn, hh;
    double en = e[0], fn = f[0];
    if ((fn > en) == (fn > -en)) { Q = en; i++; en = i < ea ? e[i] : 0; }
    else { Q = fn; j++; fn = j < eb ? f[j] : 0; }
    if (i < ea && j < eb) {
        if ((fn > en) == (fn > -en)) { fast_two_sum(en, Q, Qn, hh); i++; en = i < ea ? e[i] : 0; }
        else { fast_two_sum(fn, Q, Qn, hh); j++; fn = j < eb ? f[j] : 0; }
        Q = Qn;
        if (hh != 0.0) h[n++] = hh;
        while (i < ea && j < eb) {
            if ((fn > en) == (fn > -en)) { two_sum(Q, en, Qn, hh); i++; en = i < ea ? e[i] : 0; }
            else { two_sum(Q, fn, Qn, hh); j++; fn = j < eb ? f[j] : 0; }
            Q = Qn;
            if (hh != 0.0) h[n++] = hh;
        }
    }
    while (i < ea) { two_sum(Q, en, Qn, hh); i++; en = i < ea ? e[i] : 0; Q = Qn; if (hh != 0.0) h[n++] = hh; }
    while (j < eb) { two_sum(Q, fn, Qn, hh); j++; fn = j < eb ? f[j] : 0; Q = Qn; if (hh != 0.0) h[n++] = hh; }
    if (Q != 0.0 || n == 0) h[n++] = Q;
    return n;
}
int exp_scale(int e, const double *a, double b, double *h) {
    if (e == 0) return 0;
    double Q, hh, p1, p0, sum;
    two_prod(a[0], b, Q, hh);
    int n = 0;
    if (hh != 0.0) h[n++] = hh;
    for (int i = 1; i < e; i++) {
        two_prod(a[i], b, p1, p0);
        two_sum(Q, p0, sum, hh);
        if (hh != 0.0) h[n++] = hh;
        fast_two_sum(p1, sum, Q, hh);
        if (hh != 0.0) h[n++] = hh;
    }
    if (Q != 0.0 || n == 0) h[n++] = Q;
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

/* a - b as an expansion of one or two components */
inline int diff_exp(double a, double b, double *e) {
    double x, y;
    two_diff(a, b, x, y);
    if (y == 0.0) { e[0] = x; return x != 0.0 ? 1 : 0; }
    e[0] = y;
    e[1] = x;
    return 2;
}

int orient_exact(Vec2 a, Vec2 b, Vec2 c) {
    double acx[2], acy[2], bcx[2], bcy[2];
    int nacx = diff_exp(a.x, c.x, acx), nacy = diff_exp(a.y, c.y, acy);
    int nbcx = diff_exp(b.x, c.x, bcx), nbcy = diff_exp(b.y, c.y, bcy);
    {
        /* x and y scale separately: the determinant is bilinear in the two axes */
        double *ex[2] = {acx, bcx}, *ey[2] = {acy, bcy};
        int nx[2] = {nacx, nbcx}, ny[2] = {nacy, nbcy};
        exp_normalize(ex, nx, 2);
        exp_normalize(ey, ny, 2);
    }
    double l[16], r[16], s[32];
    int nl = exp_mul(nacx, acx, nbcy, bcy, l);
    int nr = exp_mul(nacy, acy, nbcx, bcx, r);
    for (int i = 0; i < nr; i++) r[i] = -r[i];
    int ns = exp_sum(nl, l, nr, r, s);
    return exp_sign(ns, s);
}

/* The orientation determinant itself, from its exact expansion (for figures, not decisions):
 * accurate even where a, b and c are far closer to each other than to the origin. */
double orient_value(Vec2 a, Vec2 b, Vec2 c) {
    double acx[2], acy[2], bcx[2], bcy[2];
    int nacx = diff_exp(a.x, c.x, acx), nacy = diff_exp(a.y, c.y, acy);
    int nbcx = diff_exp(b.x, c.x, bcx), nbcy = diff_exp(b.y, c.y, bcy);
    double l[16], r[16], s[32];
    int nl = exp_mul(nacx, acx, nbcy, bcy, l);
    int nr = exp_mul(nacy, acy, nbcx, bcx, r);
    for (int i = 0; i < nr; i++) r[i] = -r[i];
    int ns = exp_sum(nl, l, nr, r, s);
    double v = 0;
    for (int i = 0; i < ns; i++) v += s[i];
    return v;
}

inline int orient(Vec2 a, Vec2 b, Vec2 c) {
    double detl = (a.x - c.x) * (b.y - c.y);
    double detr = (a.y - c.y) * (b.x - c.x);
    double det = detl - detr;
    /* products of opposite signs give |det| = sum > bound, so they need no case of their own */
    double sum = std::fabs(detl) + std::fabs(detr);
    if (sum >= kTiny) { /* below it, products near underflow: the bound is void */
        double bound = kOrientBound * sum;
        if (det > bound) return 1;
        if (det < -bound) return -1;
    }
    /* a repeated corner (a segment's own end, in the crossing tests) needs no exact sum */
    if ((a.x == c.x && a.y == c.y) || (b.x == c.x && b.y == c.y) || (a.x == b.x && a.y == b.y)) return 0;
    return orient_exact(a, b, c);
}

/* Whether triangle a, b, c has more area than `bound` (> 0): decided by the filtered
 * floating-point cross product where it is clear of the bound, else exactly (the check after a
 * refinement runs over every triangle: the exact value alone cost a tenth of a big build). */
bool area_over(Vec2 a, Vec2 b, Vec2 c, double bound) {
    double detl = (a.x - c.x) * (b.y - c.y), detr = (a.y - c.y) * (b.x - c.x);
    double det = std::fabs(detl - detr), sum = std::fabs(detl) + std::fabs(detr), twice = 2 * bound;
    if (sum >= kTiny && bound < 1e300) {
        double err = kOrientBound * sum;
        if (det - err > twice * (1 + 1e-12)) return true;
        if (det + err < twice * (1 - 1e-12)) return false;
    }
    return !(0.5 * std::fabs(orient_value(a, b, c)) <= bound);
}

int incircle_exact(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    double adx[2], ady[2], bdx[2], bdy[2], cdx[2], cdy[2];
    int nadx = diff_exp(a.x, d.x, adx), nady = diff_exp(a.y, d.y, ady);
    int nbdx = diff_exp(b.x, d.x, bdx), nbdy = diff_exp(b.y, d.y, bdy);
    int ncdx = diff_exp(c.x, d.x, cdx), ncdy = diff_exp(c.y, d.y, cdy);
    {
        double *e[6] = {adx, ady, bdx, bdy, cdx, cdy};
        int n[6] = {nadx, nady, nbdx, nbdy, ncdx, ncdy};
        exp_normalize(e, n, 6);
    }
    /* lift_i = dx_i^2 + dy_i^2; cross_jk = dx_j dy_k - dx_k dy_j; det = sum lift_i cross_jk */
    auto lift = [](int nx, const double *dx, int ny, const double *dy, double *out) {
        double xx[8], yy[8];
        int na = exp_mul(nx, dx, nx, dx, xx);
        int nb = exp_mul(ny, dy, ny, dy, yy);
        return exp_sum(na, xx, nb, yy, out);
    };
    auto crs = [](int n1, const double *xj, int n2, const double *yk, int n3, const double *xk, int n4, const double *yj,
                  double *out) {
        double p[8], q[8];
        int np = exp_mul(n1, xj, n2, yk, p);
        int nq = exp_mul(n3, xk, n4, yj, q);
        for (int i = 0; i < nq; i++) q[i] = -q[i];
        return exp_sum(np, p, nq, q, out);
    };
    double la[16], lb[16], lc[16], cbc[16], cca[16], cab[16];
    int nla = lift(nadx, adx, nady, ady, la), nlb = lift(nbdx, bdx, nbdy, bdy, lb), nlc = lift(ncdx, cdx, ncdy, cdy, lc);
    int nbc = crs(nbdx, bdx, ncdy, cdy, ncdx, cdx, nbdy, bdy, cbc);
    int nca = crs(ncdx, cdx, nady, ady, nadx, adx, ncdy, cdy, cca);
    int nab = crs(nadx, adx, nbdy, bdy, nbdx, bdx, nady, ady, cab);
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
    if (perm < kTiny) {
        if (adx == 0 && ady == 0) return 0;
        return incircle_exact(a, b, c, d);
    }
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
 * Speed: points come in BRIO rounds along a Hilbert curve (morph_triangulate numbers them along
 * it first), each found by a walk from the last; until the first segment the insertion takes a
 * lean path that skips the checks exact arithmetic makes needless. The public result takes the
 * triangulation's own arrays, compacted in place.
 * ========================================================================================== */

const int kGhost = -1;

/* The Hilbert curve a level at a time: at each level the quadrant bits (rx, ry) of the point,
 * read in the curve's current orientation (x and y swapped or not, both mirrored or not), give
 * the key digit (3 rx) ^ ry; ry = 0 swaps the orientation, and rx = 1 with it also mirrors it.
 * The table does four levels at once: entry (orientation, 4 bits of x, 4 bits of y) holds the 8
 * key bits and the orientation after them. Built at compile time; immutable. */
constexpr std::array<uint16_t, 1024> hilbert_table() {
    std::array<uint16_t, 1024> tab{};
    for (int s = 0; s < 4; s++)
        for (int xi = 0; xi < 16; xi++)
            for (int yi = 0; yi < 16; yi++) {
                int swapped = s & 1, mirrored = s >> 1, d = 0;
                for (int b = 3; b >= 0; b--) {
                    int xb = (xi >> b) & 1, yb = (yi >> b) & 1;
                    int rx = (swapped ? yb : xb) ^ mirrored, ry = (swapped ? xb : yb) ^ mirrored;
                    d = (d << 2) | ((3 * rx) ^ ry);
                    if (ry == 0) {
                        if (rx == 1) mirrored ^= 1;
                        swapped ^= 1;
                    }
                }
                tab[(size_t)(s << 8 | xi << 4 | yi)] = (uint16_t)((swapped | mirrored << 1) << 8 | d);
            }
    return tab;
}
constexpr std::array<uint16_t, 1024> kHilbertTable = hilbert_table();

/* Where a triangulation's input points are read: an array of points, or interleaved x, y
 * doubles, optionally through a permutation (point i is input point perm[i]). */
struct PointSource {
    const Vec2 *pts = nullptr;
    const double *xy = nullptr;
    const int *perm = nullptr;
    Vec2 operator()(int i) const {
        int j = perm ? perm[i] : i;
        return pts ? pts[j] : Vec2{xy[2 * (size_t)j], xy[2 * (size_t)j + 1]};
    }
};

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
    const uint32_t *sorted_keys = nullptr; /* the points come in Hilbert order (spatial_order), with these
                                              keys: the order is checked, not sorted again */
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
    bool normalised = false; /* the normalisation was exact (else P holds the raw input) */
    bool trusted_cavities = false; /* see build_points */
    int num_input = 0;
    mvec<int> vertex_of_point;
    mvec<int> vseg;       /* segment an added vertex lies on, or -1 */
    /* (vertex, parameter along its segment) for the added vertices that lie on a segment, in
     * vertex order: a few percent of a refined mesh's vertices, so no array per vertex (at a
     * million vertices that was 8 MB of fresh pages); dense_vt gives one */
    mvec<std::pair<int, double>> seg_param;
    void dense_vt(mvec<double> &out) const {
        out.assign(P.size(), 0.0);
        for (const auto &e : seg_param) out[(size_t)e.first] = e.second;
    }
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
    mvec<int> cavity, stack, start_of;
    struct RimEdge {     /* an edge (a, b) of a cavity's rim */
        int a, b, outer; /* the triangle beyond it */
        int j;           /* the rim edge that follows it */
    };
    mvec<RimEdge> rim;
    mvec<int> rim_seg;     /* insert_vertex: the segment on each rim edge, or -1 */
    mvec<char> rim_region; /* and `inside` of the cavity triangle it bounded */
    mvec<unsigned char> mark; /* per triangle: in the cavity being grown; cleared after each use */
    struct UnmarkCavity {     /* clears the marks of `cavity` on every way out of a search */
        Cdt &c;
        ~UnmarkCavity() {
            for (int t : c.cavity) c.mark[t] = 0;
        }
    };

    Vec2 out_xy(int v) const { return out_xy_of(P[v]); }
    Vec2 out_xy_of(Vec2 p) const { return {p.x / scale + center.x, p.y / scale + center.y}; }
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
            mark.push_back(0);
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
            int k = (int)(rng.next() % 3);
            bool moved = false;
            for (int j = 0; j < 3; j++, k = nx3(k)) {
                int u = tr.n[k];
                if (orient(P[tr.v[k]], P[tr.v[nx3(k)]], p) < 0) {
                    t = u;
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
     * cavity would not be star-shaped (a rounded point off its edge) or v duplicates a vertex.
     * (insert_point_trusted is the case where no check can fail.) */
    bool insert_vertex(int v, int t0, int split_t = -1, int split_k = -1) {
        Vec2 p = P[v];
        int split_seg = -1, sa = -1, sb = -1;
        if (split_t >= 0) {
            split_seg = cons[3 * split_t + split_k];
            sa = T[split_t].v[split_k];
            sb = T[split_t].v[nx3(split_k)];
        }
        cavity.clear();
        UnmarkCavity unmark{*this};
        stack.clear();
        rim.clear();
        rim_seg.clear();
        rim_region.clear();
        auto add = [&](int t) {
            mark[t] = 1;
            cavity.push_back(t);
            stack.push_back(t);
        };
        add(t0);
        if (split_t >= 0) {
            int u = T[split_t].n[split_k];
            if (!mark[split_t]) add(split_t);
            if (!mark[u]) add(u);
        }
        while (!stack.empty()) {
            int t = stack.back();
            stack.pop_back();
            for (int k = 0; k < 3; k++) {
                int u = T[t].n[k];
                if (mark[u]) continue;
                int a = T[t].v[k], b = T[t].v[nx3(k)];
                bool constrained = cons[3 * t + k] >= 0;
                bool is_split = split_t >= 0 && ((a == sa && b == sb) || (a == sb && b == sa));
                if ((!constrained || is_split) && in_circum(u, p)) {
                    add(u);
                } else {
                    rim.push_back({a, b, u, -1});
                    rim_seg.push_back(cons[3 * t + k]);
                    rim_region.push_back(inside[t]);
                }
            }
        }
        /* Boundary edges that border the cavity on both sides would mean a non-disk cavity. */
        for (size_t i = 0; i < rim.size(); i++) {
            int a = rim[i].a, b = rim[i].b;
            if (a == v || b == v) return false;
            if (a != kGhost && b != kGhost) {
                if (orient(P[a], P[b], p) <= 0) return false;
            } else {
                int r = a == kGhost ? b : a;
                if (same(P[r], p)) return false;
            }
            if (mark[rim[i].outer]) return false;
        }
        if (!rim_successors(true)) return false;
        mvec<int> &nt = stack; /* reuse */
        fan_rim(v, nt);
        for (size_t i = 0; i < rim.size(); i++) {
            int t = nt[i];
            inside[t] = rim_region[i];
            cons[3 * t] = rim_seg[i];
            cons[3 * t + 1] = cons[3 * t + 2] = -1;
        }
        /* edge (b, v) of the triangle on rim edge (a, b) pairs with edge (v, b) of its successor */
        if (split_seg >= 0)
            for (size_t i = 0; i < rim.size(); i++)
                if (rim[i].b == sa || rim[i].b == sb) {
                    cons[3 * nt[i] + 1] = split_seg;
                    cons[3 * nt[rim[i].j] + 2] = split_seg;
                }
        return true;
    }

    /* Each rim edge's successor, the one that starts where it ends, into rim[i].j. With
     * `check`, false unless the rim is one simple cycle (each vertex starts exactly one edge). A
     * small cavity (the usual case) finds them by a scan that stays in cache; a big one uses a
     * table indexed by vertex. */
    bool rim_successors(bool check) {
        const size_t m = rim.size();
        if (m <= 24) {
            for (size_t i = 0; i < m; i++) {
                int found = -1, count = 0;
                for (size_t j = 0; j < m; j++)
                    if (rim[j].a == rim[i].b) { found = (int)j; count++; }
                if (check && count != 1) return false;
                rim[i].j = found;
            }
            if (check)
                for (size_t i = 0; i < m; i++)
                    for (size_t j = i + 1; j < m; j++)
                        if (rim[i].a == rim[j].a) return false;
            return true;
        }
        size_t need = (size_t)P.size() + 1;
        if (start_of.size() < need) start_of.resize(need, -1);
        bool ok = true;
        for (size_t i = 0; i < m; i++) {
            int key = rim[i].a + 1;
            if (start_of[key] != -1) ok = false;
            start_of[key] = (int)i;
        }
        for (size_t i = 0; ok && i < m; i++) {
            rim[i].j = start_of[rim[i].b + 1];
            if (rim[i].j < 0) ok = false;
        }
        for (size_t i = 0; i < m; i++) start_of[rim[i].a + 1] = -1;
        return ok;
    }

    /* Replaces the cavity by the fan of triangles (a, b, v) on the rim edges, linked to the
     * rim's outer triangles and to each other through the successors. The cavity's slots are
     * reused last first, then new_tri's, in the order kill_tri then new_tri would give them;
     * cavity slots left over are freed (a rim shorter than the cavity's two more triangles: a
     * vertex inside the cavity, which rounded predicates on raw subnormal input can give).
     * nt gets the new triangles in rim order; their segments and regions are the caller's. */
    void fan_rim(int v, mvec<int> &nt) {
        const size_t m = rim.size(), q = cavity.size();
        nt.clear();
        for (size_t i = 0; i + m < q; i++) kill_tri(cavity[i]);
        for (size_t i = 0; i < m; i++) nt.push_back(i < q ? cavity[q - 1 - i] : new_tri());
        for (size_t i = 0; i < m; i++) {
            const RimEdge &e = rim[i];
            Tri &tr = T[nt[i]];
            tr.v[0] = e.a;
            tr.v[1] = e.b;
            tr.v[2] = v;
            tr.n[0] = e.outer;
            T[e.outer].n[edge_index(e.outer, e.b, e.a)] = nt[i];
            tr.n[1] = nt[e.j];
            T[nt[e.j]].n[2] = nt[i];
        }
        for (size_t i = 0; i < m; i++) {
            const Tri &tr = T[nt[i]];
            if (tr.v[0] != kGhost) vtri[tr.v[0]] = nt[i];
            if (tr.v[1] != kGhost) vtri[tr.v[1]] = nt[i];
        }
        vtri[v] = nt[0];
        last = nt[0];
    }

    /* Bowyer-Watson insertion of a new input point v into the Delaunay triangulation before any
     * segment exists, from t0 that contains it, where insert_vertex's checks cannot fail: the
     * exact cavity is star-shaped from a new point (one on an edge is strictly inside both its
     * triangles' circles). No edge is constrained and every triangle is inside, so the new
     * triangles keep their slots' (unconstrained, inside). It visits, numbers and links exactly
     * as insert_vertex does: the same triangulation with the same triangle numbers. */
    void insert_point_trusted(int v, int t0) {
        const Vec2 p = P[v];
        cavity.clear();
        UnmarkCavity unmark{*this};
        stack.clear();
        rim.clear();
        mark[t0] = 1;
        cavity.push_back(t0);
        stack.push_back(t0);
        while (!stack.empty()) {
            const int t = stack.back();
            stack.pop_back();
            for (int k = 0; k < 3; k++) {
                const int u = T[t].n[k];
                if (mark[u]) continue;
                if (in_circum(u, p)) {
                    mark[u] = 1;
                    cavity.push_back(u);
                    stack.push_back(u);
                } else {
                    rim.push_back({T[t].v[k], T[t].v[nx3(k)], u, -1});
                }
            }
        }
        rim_successors(false);
        fan_rim(v, stack);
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

    /* A live triangle incident to vertex a: vtri[a] when it is still one (it always should be;
     * the scan is a guard against a stale entry ever being followed). */
    int tri_of(int a) const {
        int t = a >= 0 && a < (int)vtri.size() ? vtri[a] : -1;
        if (t >= 0 && t < (int)T.size() && !dead[t] && vindex(t, a) >= 0) return t;
        for (int u = 0; u < (int)T.size(); u++)
            if (!dead[u] && vindex(u, a) >= 0) return u;
        return -1;
    }

    /* Rotation around vertex a: the triangle across the edge entering a. */
    int next_around(int t, int a) const {
        int k = vindex(t, a);
        if (k < 0) return t;
        return T[t].n[pv3(k)];
    }

    /* Finds the triangle with directed edge (a, b); -1 if the edge does not exist. */
    int find_edge(int a, int b, int *kout) const {
        int t0 = tri_of(a), t = t0;
        if (t0 < 0) return -1;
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
    /* Position of (x, y), 16 bits each, along the Hilbert curve: four bits of each at a time
     * through a table of the curve's four orientations (hilbert_table). */
    static uint32_t hilbert(uint32_t x, uint32_t y) {
        uint32_t d = 0, state = 0;
        for (int nib = 3; nib >= 0; nib--) {
            uint32_t e = kHilbertTable[state << 8 | ((x >> (4 * nib)) & 15u) << 4 | ((y >> (4 * nib)) & 15u)];
            d = d << 8 | (e & 255u);
            state = e >> 8;
        }
        return d;
    }

    /* Hilbert keys of all points (over their bounding box), indexed by point. */
    void hilbert_keys(mvec<uint32_t> &key) const {
        double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
        for (const Vec2 &p : P) {
            minx = std::min(minx, p.x); maxx = std::max(maxx, p.x);
            miny = std::min(miny, p.y); maxy = std::max(maxy, p.y);
        }
        double ext = std::max(maxx - minx, maxy - miny);
        if (!(ext > 0)) ext = 1;
        key.resize(P.size());
        for (size_t i = 0; i < P.size(); i++) {
            uint32_t hx = (uint32_t)std::min(65535.0, (P[i].x - minx) / ext * 65535.0);
            uint32_t hy = (uint32_t)std::min(65535.0, (P[i].y - miny) / ext * 65535.0);
            key[i] = hilbert(hx, hy);
        }
    }

    /* BRIO: shuffle, then rounds of doubling size, each round Hilbert-sorted. `ord` comes in
     * ascending index order; `in_order` says the keys already ascend with the index (points
     * numbered along the same curve), so each round is put in index order by one counting pass
     * instead of a sort: the same order. */
    void order_points(mvec<int> &ord, const uint32_t *key, bool in_order) {
        int n = (int)ord.size();
        mvec<int> ascending;
        if (in_order) ascending.assign(ord.begin(), ord.end());
        for (int i = n - 1; i > 0; i--) std::swap(ord[i], ord[(size_t)(rng.next() % (uint64_t)(i + 1))]);
        int end = n;
        mvec<std::pair<int, int>> rounds;
        while (end > 0) {
            int begin = end > 64 ? end / 2 : 0;
            rounds.push_back({begin, end});
            end = begin;
        }
        if (in_order && n > 0) {
            mvec<unsigned char> round_of(P.size(), 0);
            for (size_t r = 0; r < rounds.size(); r++)
                for (int i = rounds[r].first; i < rounds[r].second; i++) round_of[ord[i]] = (unsigned char)r;
            mvec<int> fill(rounds.size());
            for (size_t r = 0; r < rounds.size(); r++) fill[r] = rounds[r].first;
            for (int v : ascending) ord[fill[round_of[v]]++] = v;
            return;
        }
        for (auto &r : rounds)
            std::sort(ord.begin() + r.first, ord.begin() + r.second,
                      [&](int a, int b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
    }

    /* ---- building ---------------------------------------------------------------------- */

    morph_status build_points(const PointSource &pts, int n, const CdtSettings &st, CdtResult &res) {
        /* a Cdt may be reused (the target patches): start clean but keep the capacity */
        num_input = n;
        num_duplicates = num_steiner = unrefined_small = unrefined_budget = 0;
        overlaps.clear();
        rng = SplitMix();
        last = 0;
        double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
        P.resize(n);
        for (int i = 0; i < n; i++) {
            Vec2 p = pts(i);
            if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
                res.bad_point = i;
                return MORPH_ERR_NON_FINITE;
            }
            P[i] = p;
            minx = std::min(minx, p.x); maxx = std::max(maxx, p.x);
            miny = std::min(miny, p.y); maxy = std::max(maxy, p.y);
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
        /* the normalisation must be exact (a subnormal scaled down loses bits): else work raw */
        normalised = true;
        for (int i = 0; i < n; i++) {
            Vec2 q = to_norm(P[i]);
            if (!same(out_xy_of(q), P[i])) {
                center = {0, 0};
                scale = 1.0;
                for (int j = 0; j < i; j++) P[j] = pts(j);
                normalised = false;
                break;
            }
            P[i] = q;
        }
        /* The cavity checks can be skipped only where no predicate's products can overflow or
         * underflow: coordinates normalised into [-1, 1] whose nonzero magnitudes are at least
         * 2^-200 (so every nonzero difference is above 2^-253 and degree-4 terms stay normal).
         * Raw coordinates near either end of the double range keep the checks. */
        trusted_cavities = normalised;
        for (int i = 0; i < n && trusted_cavities; i++)
            for (double c : {P[i].x, P[i].y})
                if (c != 0 && !(std::fabs(c) >= 0x1p-200)) trusted_cavities = false;
        vertex_of_point.assign(n, -1);
        vseg.assign(n, -1);
        seg_param.clear();
        vtri.assign(n, -1);
        T.clear(); cons.clear(); inside.clear(); dead.clear(); free_slots.clear(); mark.clear();
        /* about 2n triangles with their ghosts; reserving them all avoids the copies and the
         * doubled peak of growing */
        size_t cap = 2 * (size_t)n + 16;
        T.reserve(cap);
        cons.reserve(3 * cap);
        inside.reserve(cap);
        dead.reserve(cap);
        mark.reserve(cap);
        /* Hilbert keys (given with points that come sorted along the curve); keys that do not
         * ascend mean the order is not trusted and the rounds are sorted */
        mvec<int> ord(n);
        for (int i = 0; i < n; i++) ord[i] = i;
        mvec<uint32_t> own_key;
        const uint32_t *key = st.sorted_keys;
        if (!key) {
            hilbert_keys(own_key); /* duplicates do not change the box: the same keys as without them */
            key = own_key.data();
        }
        bool in_order = st.sorted_keys != nullptr;
        for (int i = 1; i < n && in_order; i++) in_order = key[i - 1] <= key[i];
        /* exact duplicates first: sorted by position, each merged into its lowest index. Equal
         * points have equal keys, so points in key order need only each run of equal keys sorted. */
        {
            mvec<int> byp(n);
            for (int i = 0; i < n; i++) byp[i] = i;
            auto by_position = [&](int x, int y) {
                if (P[x].x != P[y].x) return P[x].x < P[y].x;
                if (P[x].y != P[y].y) return P[x].y < P[y].y;
                return x < y;
            };
            if (!in_order) std::sort(byp.begin(), byp.end(), by_position);
            for (int r0 = 0; r0 < n;) {
                int r1 = in_order ? r0 + 1 : n;
                if (in_order) {
                    while (r1 < n && key[r1] == key[r0]) r1++;
                    if (r1 - r0 > 1) std::sort(byp.begin() + r0, byp.begin() + r1, by_position);
                }
                for (int i = r0; i < r1;) {
                    int j = i + 1;
                    while (j < r1 && same(P[byp[j]], P[byp[i]])) j++;
                    for (int k = i + 1; k < j; k++) {
                        if (st.reject_duplicates) {
                            res.bad_point = std::max(byp[i], byp[k]);
                            res.bad_a = std::min(byp[i], byp[k]);
                            return MORPH_ERR_INVALID_ARGUMENT;
                        }
                        vertex_of_point[byp[k]] = byp[i];
                        num_duplicates++;
                    }
                    i = j;
                }
                r0 = r1;
            }
        }
        ord.clear();
        for (int i = 0; i < n; i++)
            if (vertex_of_point[i] < 0) ord.push_back(i);
        n = (int)ord.size();
        if (n < 3) return MORPH_ERR_DEGENERATE_INPUT;
        order_points(ord, key, in_order);
        /* first non-degenerate triangle */
        int a = ord[0], b = ord[1], c = -1;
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
            if (dup >= 0) return MORPH_ERR_INTERNAL; /* duplicates were merged above */
            if (trusted_cavities)
                insert_point_trusted(v, t);
            else if (!insert_vertex(v, t))
                return MORPH_ERR_INTERNAL;
            vertex_of_point[v] = v;
        }
        return MORPH_OK;
    }

    /* Adds a vertex at normalised position p lying on or near segment s (for splits). */
    int add_vertex(Vec2 p, int s, double t) {
        /* snap to a position the output can represent, so that the mesh is valid in output
         * coordinates too (they differ from the normalised ones by rounding otherwise) */
        p = to_norm(out_xy_of(p));
        int v = (int)P.size();
        P.push_back(p);
        vseg.push_back(s);
        if (s >= 0) seg_param.push_back({v, t});
        vtri.push_back(-1);
        return v;
    }
    void pop_vertex() {
        if (!seg_param.empty() && seg_param.back().first == (int)P.size() - 1) seg_param.pop_back();
        P.pop_back(); vseg.pop_back(); vtri.pop_back();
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
                /* candidates: the crossing computed along either segment, and their midpoint;
                 * the first that lies strictly inside the quad around the crossed edge is used */
                Vec2 cand[3];
                {
                    double den2 = cross(D - C, B - A);
                    double v2 = den2 != 0 ? cross(A - C, B - A) / den2 : 0.5;
                    cand[0] = to_norm(out_xy_of(X));
                    cand[1] = to_norm(out_xy_of(lerp(C, D, v2)));
                    cand[2] = to_norm(out_xy_of(0.5 * (X + lerp(C, D, v2))));
                }
                int u2q = T[t].n[kk];
                int jq = edge_index(u2q, d, c);
                int q1 = T[t].v[pv3(kk)], q2 = T[u2q].v[pv3(jq)];
                X = cand[0];
                if (q1 != kGhost && q2 != kGhost)
                    for (int ci = 0; ci < 3; ci++) {
                        Vec2 Y = cand[ci];
                        if (orient(C, P[q2], Y) > 0 && orient(P[q2], D, Y) > 0 && orient(D, P[q1], Y) > 0 &&
                            orient(P[q1], C, Y) > 0) {
                            X = Y;
                            break;
                        }
                    }
                /* a crossing that rounds onto an end of either segment, or that lies within
                 * rounding of a crossing vertex made before (three or more segments nearly
                 * concurrent): route through that vertex rather than make a minuscule triangle */
                /* rounding happens in output coordinates (see cand), so the tolerance is theirs */
                double mag = 0;
                for (Vec2 q : {A, B, C, D}) {
                    Vec2 o = out_xy_of(q);
                    mag = std::max(mag, std::max(std::fabs(o.x), std::fabs(o.y)));
                }
                double tol = 32 * std::numeric_limits<double>::epsilon() * mag * scale;
                auto added_near = [&](int w) {
                    return w >= num_input && std::fabs(X.x - P[w].x) <= tol && std::fabs(X.y - P[w].y) <= tol;
                };
                int snap = same(X, C) || added_near(c) ? c : same(X, D) || added_near(d) ? d : -1;
                if (snap >= 0) {
                    todo.push_back({snap, b});
                    todo.push_back({a, snap});
                    continue;
                }
                /* the new vertex must lie strictly inside the quad (c, e2, d, e1) around edge cd */
                int u2 = T[t].n[kk];
                int j = edge_index(u2, d, c);
                int e1 = T[t].v[pv3(kk)], e2 = T[u2].v[pv3(j)];
                if (e1 == kGhost || e2 == kGhost || orient(C, P[e2], X) <= 0 || orient(P[e2], D, X) <= 0 ||
                    orient(D, P[e1], X) <= 0 || orient(P[e1], C, X) <= 0) {
                    /* rounded outside: fall back to the nearer endpoint of the crossed edge */
                    res.bad_a = other;
                    res.bad_b = s;
                    res.where = {X.x / scale + center.x, X.y / scale + center.y};
                    return MORPH_ERR_INTERSECTING_CONSTRAINTS;
                }
                int v = add_vertex(X, other, param_on(other, X));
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
        int t0 = tri_of(a), t = t0;
        if (t0 < 0) return MORPH_ERR_INTERNAL;
        int found = -1;
        size_t guard = 0;
        do {
            int k = vindex(t, a);
            if (k < 0) return MORPH_ERR_INTERNAL;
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
        if (k < 0) return MORPH_ERR_INTERNAL;
        int ke = nx3(k); /* edge (u, w) opposite a */
        size_t g2 = 0;
        for (;;) {
            if (++g2 > T.size() + 3) return MORPH_ERR_INTERNAL;
            crossed.push_back({t, ke});
            int u = T[t].n[ke];
            int p = T[t].v[ke], q = T[t].v[nx3(ke)]; /* p right of ab, q left */
            int j = edge_index(u, q, p);
            if (j < 0) return MORPH_ERR_INTERNAL;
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
        /* A segment given twice is inserted once: walked again after a crossing split the first
         * copy, it would meet that copy's bent pieces and split them anew. The repeat takes the
         * first copy's edges (counted again on a bounding one, for the region parity). */
        mvec<std::pair<uint64_t, int>> keys;
        keys.reserve(m);
        for (int i = 0; i < m; i++) {
            int a = vertex_of_point[seg[2 * i]], b = vertex_of_point[seg[2 * i + 1]];
            seg[2 * i] = a;
            seg[2 * i + 1] = b;
            if (a != b) keys.push_back({edge_key(a, b), i});
        }
        std::sort(keys.begin(), keys.end());
        mvec<int> repeat_of(m, -1);
        for (size_t k = 1; k < keys.size(); k++)
            if (keys[k].first == keys[k - 1].first)
                repeat_of[keys[k].second] = repeat_of[keys[k - 1].second] >= 0 ? repeat_of[keys[k - 1].second] : keys[k - 1].second;
        for (int i = 0; i < m; i++) {
            int a = seg[2 * i], b = seg[2 * i + 1];
            if (a == b) { seg_mult[i] = 0; continue; }
            if (repeat_of[i] >= 0) continue;
            morph_status s = insert_segment(i, a, b, st, res);
            if (s != MORPH_OK) return s;
        }
        for (int i = 0; i < m; i++) {
            int j = repeat_of[i];
            if (j < 0 || !seg_bounding[i]) continue;
            for (int t = 0; t < (int)T.size(); t++) {
                if (dead[t] || is_ghost(t)) continue;
                for (int k = 0; k < 3; k++) {
                    int a = T[t].v[k], b = T[t].v[nx3(k)];
                    /* each edge once: from the side where a < b, or its only real side */
                    if (cons[3 * t + k] == j && (a < b || is_ghost(T[t].n[k]))) overlaps.push_back({edge_key(a, b), 1});
                }
            }
        }
        return MORPH_OK;
    }

    /* Classifies triangles: depth = number of bounding segments crossed from the outside
     * (overlaps counted); kept = odd depth; hull mode keeps all real ones. Then hole seeds. */
    morph_status classify(bool hull, const Vec2 *holes, int nh) {
        int nt = (int)T.size();
        /* depth = fewest bounding segments crossed from the outside, an edge shared by k
         * bounding segments counting k (overlapping outlines); kept = odd depth */
        mvec<int> depth(hull ? 0 : nt, -1); /* the hull keeps every real triangle: no depths needed */
        mvec<mvec<int>> bucket(1);
        for (int t = 0; t < nt && !hull; t++)
            if (!dead[t] && is_ghost(t)) { depth[t] = 0; bucket[0].push_back(t); }
        mvec<int> st;
        for (size_t d = 0; d < bucket.size(); d++) {
            st.assign(bucket[d].begin(), bucket[d].end());
            while (!st.empty()) {
                int t = st.back();
                st.pop_back();
                if (depth[t] != (int)d) continue;
                for (int k = 0; k < 3; k++) {
                    int u = T[t].n[k];
                    int c = cons[3 * t + k];
                    int w = 0;
                    if (c >= 0) w = (seg_bounding[c] ? 1 : 0) + edge_extra(T[t].v[k], T[t].v[nx3(k)]);
                    int nd = (int)d + w;
                    if (depth[u] >= 0 && depth[u] <= nd) continue;
                    depth[u] = nd;
                    if (w == 0) st.push_back(u);
                    else {
                        if ((int)bucket.size() <= nd) bucket.resize(nd + 1);
                        bucket[nd].push_back(u);
                    }
                }
            }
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
            mvec<int> flood;
            flood.push_back(t);
            inside[t] = 0;
            while (!flood.empty()) {
                int x = flood.back();
                flood.pop_back();
                for (int k = 0; k < 3; k++) {
                    int u = T[x].n[k];
                    if (cons[3 * x + k] >= 0 || !inside[u] || is_ghost(u)) continue;
                    inside[u] = 0;
                    flood.push_back(u);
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
                /* only where the two segments meet at a small angle (below 60 degrees): at a
                 * wider one refinement ends without this exemption, and a triangle that merely
                 * has its shortest edge between two equidistant points must be refined */
                Vec2 u = P[p] - P[shared], w = P[q] - P[shared];
                double dp = norm(u), dq = norm(w);
                if (std::fabs(dp - dq) <= 1e-6 * std::max(dp, dq) && dot(u, w) > 0.5 * dp * dq) return 1;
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
    /* A queued bad triangle: its slot and a 32-bit hash of its corners, enough to tell (up to
     * a 1 in 2^32 chance, which at worst lets another triangle that is bad be refined first)
     * whether the slot still holds it; half the size of the corners themselves, for a queue
     * whose peak is about a million entries at a million vertices. */
    struct BadTri {
        int t;
        uint32_t tag;
    };
    static uint32_t corner_tag(const Tri &tr) {
        uint64_t h = (uint64_t)(uint32_t)tr.v[0] * 0x9E3779B97F4A7C15ull;
        h = (h ^ (uint32_t)tr.v[1]) * 0xBF58476D1CE4E5B9ull;
        h = (h ^ (uint32_t)tr.v[2]) * 0x94D049BB133111EBull;
        return (uint32_t)(h >> 32);
    }
    mvec<BadTri> badq;

    void push_tris_of(int v) {
        /* queue the bad triangles around v */
        int t0 = tri_of(v), t = t0;
        if (t0 < 0) return;
        size_t guard = 0;
        do {
            if (!is_ghost(t) && inside[t] && is_bad(t)) badq.push_back({t, corner_tag(T[t])});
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
        bool ia = a < num_input, ib = b < num_input; /* input vertices: apexes of shells */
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
        /* A split point rounds a hair off its segment; next to a sliver (two nearly collinear
         * subsegments) that can leave it outside, so a few nearby positions are tried. */
        static const double nudge[6] = {0, 0.03, -0.03, 0.07, -0.07, 0.11};
        for (int tries = 0; tries < 6; tries++) {
            double f = std::min(0.9, std::max(0.1, frac + nudge[tries]));
            Vec2 X = lerp(P[a], P[b], f);
            if (same(X, P[a]) || same(X, P[b])) return false;
            int v = add_vertex(X, s, 0.0);
            seg_param.back().second = param_on(s, P[v]);
            if (insert_vertex(v, t, t, k)) {
                num_steiner++;
                push_tris_of(v);
                return true;
            }
            pop_vertex();
        }
        return split_beside_outside_sliver(t, k, s, frac);
    }

    /* The last resort of a split: beyond a boundary subsegment a-b, outside the kept region,
     * lies a sliver of three points of one segment (one of them rounded a hair inward), so
     * narrow that no double falls strictly inside it and no split point can see it from inside.
     * The split point is then placed strictly inside the inner triangle, an ulp or a few off the
     * segment, and inserted there; the triangle (a, b, X) it makes with the old subsegment
     * becomes part of the outside, and a-X, X-b the segment's new pieces. */
    bool split_beside_outside_sliver(int t, int k, int s, double frac) {
        int u = T[t].n[k];
        if (!inside[t] || u < 0 || (!is_ghost(u) && inside[u])) return false;
        int a = T[t].v[k], b = T[t].v[nx3(k)], c = T[t].v[pv3(k)];
        Vec2 X = lerp(P[a], P[b], frac), e = P[b] - P[a];
        auto strictly_in = [&](Vec2 q) { return orient(P[a], P[b], q) > 0 && orient(P[b], P[c], q) > 0 && orient(P[c], P[a], q) > 0; };
        for (int step = 0; step < 64 && !strictly_in(X); step++) {
            if (e.y != 0) X.x = std::nextafter(X.x, -e.y > 0 ? HUGE_VAL : -HUGE_VAL);
            if (e.x != 0) X.y = std::nextafter(X.y, e.x > 0 ? HUGE_VAL : -HUGE_VAL);
        }
        if (!strictly_in(X)) return false;
        int v = add_vertex(X, s, 0.0);
        seg_param.back().second = param_on(s, P[v]);
        if (!insert_vertex(v, t)) {
            pop_vertex();
            return false;
        }
        int kk;
        int w = find_edge(a, b, &kk);
        if (w < 0 || T[w].v[pv3(kk)] != v) return false; /* cannot happen: a-b bounded the cavity */
        inside[w] = 0;
        int wo = T[w].n[kk];
        cons[3 * w + kk] = -1;
        if (wo >= 0) {
            int j = edge_index(wo, b, a);
            if (j >= 0) cons[3 * wo + j] = -1;
        }
        mark_constrained(w, nx3(kk), s);
        mark_constrained(w, pv3(kk), s);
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
        if (st.max_area > 0 && !(area_bound > 0)) area_bound = std::numeric_limits<double>::denorm_min(); /* underflowed */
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
            if (is_bad(t)) badq.push_back({t, corner_tag(T[t])});
        }
        /* A large refinement grows its arrays by doubling, copying and touching each size on
         * the way; from the area bound the final size is known within a small factor, so a
         * big one reserves it once (below ~250k vertices the reuse of freed memory wins). */
        if (area_bound > 0) {
            double area = 0;
            for (int t = 0; t < (int)T.size(); t++) {
                if (dead[t] || !inside[t] || is_ghost(t)) continue;
                area += 0.5 * std::fabs(cross(P[T[t].v[1]] - P[T[t].v[0]], P[T[t].v[2]] - P[T[t].v[0]]));
            }
            double est = std::min(area / area_bound, (double)max_steiner);
            if (est > 250000 && est < 1e8) {
                size_t nv = P.size() + (size_t)(1.1 * est), ntri = (size_t)(2.2 * est) + T.size();
                P.reserve(nv); vseg.reserve(nv); vtri.reserve(nv);
                T.reserve(ntri); cons.reserve(3 * ntri); inside.reserve(ntri); dead.reserve(ntri); mark.reserve(ntri);
                badq.reserve(std::max(badq.size(), (size_t)est)); /* its peak at 1M: 0.5-1 est */
            }
        }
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
            /* last in, first out: the triangles a new vertex made are refined next, so the
             * work stays in one neighbourhood (and in cache) instead of sweeping the region in
             * waves */
            if (badq.empty()) break;
            if (num_steiner >= max_steiner) break;
            const BadTri bt = badq.back();
            badq.pop_back();
            const int t = bt.t;
            if (t >= (int)T.size() || dead[t] || corner_tag(T[t]) != bt.tag) continue;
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
        /* count what stayed unrefined, and why; the area bound is checked again in output units,
         * where a normalised area may have underflowed (an input spanning 1e300 with small parts) */
        unrefined_small = unrefined_budget = 0;
        for (int t = 0; t < (int)T.size(); t++) {
            if (dead[t] || !inside[t] || is_ghost(t)) continue;
            bool bad = is_bad(t);
            if (!bad && st.max_area > 0) {
                Vec2 a = out_xy(T[t].v[0]), b = out_xy(T[t].v[1]), c = out_xy(T[t].v[2]);
                if (area_over(a, b, c, st.max_area)) bad = true;
            }
            if (!bad) continue;
            if (skip_reason(t) == 1) unrefined_small++;
            else unrefined_budget++;
        }
        return unrefined_budget > 0 ? MORPH_PARTIAL : MORPH_OK;
    }

    /* Computes the cavity of vertex v from t0 and tells whether v lies in the diametral circle
     * of a constrained edge on its boundary (the first such edge in *et, *ek). */
    bool cavity_encroaches(int v, int t0, int *et, int *ek) {
        Vec2 p = P[v];
        cavity.clear();
        UnmarkCavity unmark{*this};
        stack.clear();
        mark[t0] = 1;
        cavity.push_back(t0);
        stack.push_back(t0);
        while (!stack.empty()) {
            int t = stack.back();
            stack.pop_back();
            for (int k = 0; k < 3; k++) {
                int u = T[t].n[k];
                if (mark[u]) continue;
                if (cons[3 * t + k] >= 0) {
                    int a = T[t].v[k], b = T[t].v[nx3(k)];
                    if (dot(P[a] - p, P[b] - p) < 0) { *et = t; *ek = k; return true; }
                    continue;
                }
                if (in_circum(u, p)) {
                    mark[u] = 1;
                    cavity.push_back(u);
                    stack.push_back(u);
                }
            }
        }
        return false;
    }

    /* ---- output ------------------------------------------------------------------------ */

    bool kept(int t) const { return t >= 0 && !dead[t] && inside[t] && !is_ghost(t); }

    /* Once nothing more is inserted: the insertion's and refinement's scratch goes back (at a
     * million vertices the refinement queue alone is some 24 MB), so that the arrays built from
     * the triangulation can take its blocks. */
    void release_scratch() {
        release(segq); release(badq); release(cavity); release(stack); release(start_of);
        release(rim); release(rim_seg); release(rim_region); release(mark); release(free_slots); release(vtri);
    }

    /* Rewrites T in place as the kept triangles only, in slot order: vertex v < n becomes
     * perm[v] (when perm is given), a neighbour outside the kept set becomes -1. con gets 1 per
     * constrained edge. A slot's new number is its rank among the kept slots, found from a bit
     * set with a count per word, so no table per slot is needed. The Cdt is unusable after. */
    void compact_kept(const int *perm, int n, mvec<unsigned char> &con) {
        const size_t ns = T.size(), words = (ns + 63) / 64;
        mvec<uint64_t> bits(words, 0);
        mvec<int> before(words + 1, 0);
        for (size_t t = 0; t < ns; t++)
            if (kept((int)t)) bits[t >> 6] |= 1ull << (t & 63);
        for (size_t i = 0; i < words; i++) before[i + 1] = before[i] + popcount64(bits[i]);
        auto rank = [&](int t) -> int {
            if (t < 0) return -1;
            uint64_t w = bits[(size_t)t >> 6], below = w & ((1ull << (t & 63)) - 1);
            if (!((w >> (t & 63)) & 1)) return -1;
            return before[(size_t)t >> 6] + popcount64(below);
        };
        con.resize(3 * (size_t)before[words]);
        size_t out = 0;
        for (size_t t = 0; t < ns; t++) {
            if (!((bits[t >> 6] >> (t & 63)) & 1)) continue;
            Tri r;
            for (int k = 0; k < 3; k++) {
                int v = T[t].v[k];
                r.v[k] = perm && v < n ? perm[v] : v;
                r.n[k] = rank(T[t].n[k]);
                con[3 * out + k] = cons[3 * t + k] >= 0 ? 1 : 0;
            }
            T[out++] = r; /* out <= t: slots not yet read are never written */
        }
        T.resize(out);
    }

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
morph_status cdt_run(Cdt &cdt, const PointSource &pts, int n, const int *segs, int m, const char *bounding,
                     const Vec2 *holes, int nh, const CdtSettings &st, CdtResult &res) {
    morph_status s = cdt.build_points(pts, n, st, res);
    if (s != MORPH_OK) return s;
    s = cdt.insert_segments(segs, m, bounding, st, res);
    if (s != MORPH_OK) return s;
    s = cdt.classify(st.region_hull, holes, nh);
    if (s != MORPH_OK) return s;
    if (st.refine) {
        s = cdt.refine(st);
        /* a region that refinement leaves empty (a sliver of near-collinear points whose split
         * point rounded outside it) is a failure to report, not an empty success */
        bool any = false;
        for (int t = 0; t < (int)cdt.T.size() && !any; t++)
            if (!cdt.dead[t] && cdt.inside[t] && !cdt.is_ghost(t)) any = true;
        if (!any && (s == MORPH_OK || s == MORPH_PARTIAL)) return MORPH_ERR_INTERNAL;
        return s;
    }
    return MORPH_OK;
}

morph_status cdt_run(Cdt &cdt, const Vec2 *pts, int n, const int *segs, int m, const char *bounding, const Vec2 *holes,
                     int nh, const CdtSettings &st, CdtResult &res) {
    PointSource src;
    src.pts = pts;
    return cdt_run(cdt, src, n, segs, m, bounding, holes, nh, st, res);
}

} /* namespace */


/* ============================================================================================
 * [SECTION] SHAPES AND SAMPLING
 * Job: hold one side's constraints; validate a pair of shapes; sample every constraint with the
 * same number of points on both sides.
 * Invariants after sampling: sample k of the source corresponds to sample k of the target; a
 * junction (a stroke end or a point on another constraint) is one shared sample; every
 * constraint is a chain (closed: a cycle) of sample indices; chords of different constraints
 * meet only at shared samples.
 * ========================================================================================== */

struct ShapeConstraint {
    morph_kind kind;
    mvec<Vec2> pts;   /* for a circle: empty */
    double circle[4]; /* cx, cy, r, angle in degrees */
    morph_constraint_options opt;
};

struct morph_shape {
    HookState hook;
    mvec<ShapeConstraint> items;
};

namespace {

const double kPi = 3.14159265358979323846;

inline bool kind_closed(morph_kind k) {
    return k == MORPH_BOUNDARY || k == MORPH_HOLE || k == MORPH_LOOP || k == MORPH_CIRCLE;
}
inline bool kind_bounding(morph_kind k) { return k == MORPH_BOUNDARY || k == MORPH_HOLE; }

const char *kind_name(morph_kind k) {
    switch (k) {
    case MORPH_BOUNDARY: return "boundary";
    case MORPH_HOLE: return "hole";
    case MORPH_LOOP: return "loop";
    case MORPH_CIRCLE: return "circle";
    case MORPH_STROKE: return "stroke";
    case MORPH_POINT: return "point";
    default: return "constraint";
    }
}

/* A constraint as a polyline on one side: the given points, or a circle's polygon. */
struct Poly {
    mvec<Vec2> p;
    bool closed = false;
};

double signed_area(const mvec<Vec2> &p) {
    double a = 0;
    for (size_t i = 0, n = p.size(); i < n; i++) a += cross(p[i], p[(i + 1) % n]);
    return 0.5 * a;
}

/* Exact even-odd point-in-polygon; returns 1 inside, 0 outside, 2 on the boundary. */
int point_in_poly(const mvec<Vec2> &poly, Vec2 q) {
    bool in = false;
    size_t n = poly.size();
    for (size_t i = 0; i < n; i++) {
        Vec2 a = poly[i], b = poly[(i + 1) % n];
        int o = orient(a, b, q);
        if (o == 0 && std::min(a.x, b.x) <= q.x && q.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= q.y &&
            q.y <= std::max(a.y, b.y))
            return 2;
        if ((a.y > q.y) != (b.y > q.y)) {
            /* crossing of the horizontal ray to +x: q left of the upward edge */
            if (b.y > a.y) {
                if (o > 0) in = !in;
            } else {
                if (o < 0) in = !in;
            }
        }
    }
    return in ? 1 : 0;
}

/* A segment of a polyline in a flat list, for crossing tests. */
struct SegRef {
    int c, k;     /* constraint, segment index */
    Vec2 a, b;
    int ia, ib;   /* sample ids when known (-1 otherwise), to allow shared endpoints */
};

/* Finds the first pair of segments that meet other than at an allowed shared endpoint.
 * Allowed: consecutive segments of one polyline at their common point, and any two segments
 * meeting at a point both list as the same sample id (a junction). Sweep over x. */
bool find_crossing(mvec<SegRef> &segs, const mvec<char> &closed_of, const mvec<int> &count_of, int *i1, int *i2,
                   Vec2 *where) {
    mvec<int> ord(segs.size());
    for (size_t i = 0; i < segs.size(); i++) ord[i] = (int)i;
    auto minx = [&](int i) { return std::min(segs[i].a.x, segs[i].b.x); };
    auto maxx = [&](int i) { return std::max(segs[i].a.x, segs[i].b.x); };
    std::sort(ord.begin(), ord.end(), [&](int x, int y) { return minx(x) < minx(y) || (minx(x) == minx(y) && x < y); });
    for (size_t ii = 0; ii < ord.size(); ii++) {
        const SegRef &s = segs[ord[ii]];
        double sx = maxx(ord[ii]);
        double sy0 = std::min(s.a.y, s.b.y), sy1 = std::max(s.a.y, s.b.y);
        for (size_t jj = ii + 1; jj < ord.size(); jj++) {
            const SegRef &t = segs[ord[jj]];
            if (minx(ord[jj]) > sx) break;
            if (std::max(t.a.y, t.b.y) < sy0 || std::min(t.a.y, t.b.y) > sy1) continue;
            int r = seg_intersect(s.a, s.b, t.a, t.b);
            if (!r) continue;
            if (r == 2) {
                /* touching: allowed only at a shared endpoint that is the only common point */
                bool adjacent = false;
                if (s.c == t.c) {
                    int n = count_of[s.c];
                    int d = std::abs(s.k - t.k);
                    if (d == 1 || (closed_of[s.c] && d == n - 1)) adjacent = true;
                }
                int shared = -1;
                Vec2 sp = {0, 0};
                if (same(s.a, t.a) || same(s.a, t.b)) { shared = 0; sp = s.a; }
                if (same(s.b, t.a) || same(s.b, t.b)) { shared = shared == 0 ? 2 : 1; sp = s.b; }
                if (shared == 0 || shared == 1) {
                    bool junction = adjacent;
                    if (!junction) {
                        int sid = shared == 0 ? s.ia : s.ib;
                        int tid = same(sp, t.a) ? t.ia : t.ib;
                        junction = sid >= 0 && sid == tid;
                    }
                    if (junction) {
                        /* collinear overlap beyond the shared point is still a crossing */
                        Vec2 so = shared == 0 ? s.b : s.a, to = same(sp, t.a) ? t.b : t.a;
                        if (orient(sp, so, to) == 0 && dot(so - sp, to - sp) > 0) {
                        } else {
                            continue;
                        }
                    }
                }
            }
            *i1 = ord[ii];
            *i2 = ord[jj];
            if (r == 1) {
                double den = cross(s.b - s.a, t.b - t.a);
                double u = den != 0 ? cross(t.a - s.a, t.b - t.a) / den : 0;
                *where = lerp(s.a, s.b, u);
            } else {
                *where = (orient(s.a, s.b, t.a) == 0 && point_in_poly(mvec<Vec2>{s.a, s.b}, t.a) == 2) ? t.a
                       : (orient(s.a, s.b, t.b) == 0 && point_in_poly(mvec<Vec2>{s.a, s.b}, t.b) == 2) ? t.b
                       : s.a;
            }
            if (*i1 > *i2) std::swap(*i1, *i2);
            return true;
        }
    }
    return false;
}

/* Everything a map build needs from the two shapes, after validation and sampling. */
struct Sampled {
    int nc = 0;
    mvec<morph_kind> kind;
    mvec<int> tag;
    mvec<Vec2> s, d;           /* samples, both sides */
    mvec<int> chain_start;     /* per constraint, into chain (nc + 1 entries) */
    mvec<int> chain;           /* sample ids; closed chains do not repeat the first */
    mvec<char> closed;
};

struct BuildError {
    morph_status st = MORPH_OK;
    int c1 = -1, c2 = -1, side = -1, seg1 = -1, seg2 = -1, index = -1;
    Vec2 where = {0, 0};
    char msg[300] = {0};
};

void fail(BuildError &e, morph_status st, int c1, int side, const char *fmt, ...) __attribute__((format(printf, 5, 6)));
void fail(BuildError &e, morph_status st, int c1, int side, const char *fmt, ...) {
    e.st = st;
    e.c1 = c1;
    e.side = side;
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(e.msg, sizeof e.msg, fmt, ap);
    va_end(ap);
}

const char *side_name(int s) { return s == 0 ? "src" : "dst"; }

/* Polyline of a constraint on one side (circles as dense polygons, for validation only). */
void constraint_poly(const ShapeConstraint &c, Poly &out) {
    out.p.clear();
    out.closed = kind_closed(c.kind);
    if (c.kind == MORPH_CIRCLE) {
        int n = 256;
        for (int i = 0; i < n; i++) {
            double a = c.circle[3] * kPi / 180.0 + 2 * kPi * i / n;
            out.p.push_back({c.circle[0] + c.circle[2] * std::cos(a), c.circle[1] + c.circle[2] * std::sin(a)});
        }
    } else {
        out.p.assign(c.pts.begin(), c.pts.end());
    }
}



/* A junction: constraint `c` (a stroke end or a point) sits on constraint `host`. */
struct Junction {
    int c, end;      /* end: 0 = first point, 1 = last point (points: 0) */
    int host, seg;   /* host segment index (on the source side) */
    double t[2];     /* parameter along the host segment, per side */
    int sample = -1;       /* the shared sample, once the host is sampled */
    int guest_sample = -1; /* the guest's own end sample, if the guest was sampled first */
};

/* Locates q on polyline poly: segment index and parameter when q is a vertex or lies exactly on
 * a segment; -1 otherwise. */
int on_polyline(const Poly &poly, Vec2 q, double *t) {
    size_t n = poly.p.size();
    size_t m = poly.closed ? n : n - 1;
    for (size_t i = 0; i < m; i++) {
        Vec2 a = poly.p[i], b = poly.p[(i + 1) % n];
        if (same(a, q)) { *t = 0; return (int)i; }
        if (same(b, q)) { *t = 1; return (int)i; }
        if (orient(a, b, q) == 0 && between_open(a, b, q)) {
            Vec2 d = b - a;
            *t = dot(q - a, d) / dot(d, d);
            return (int)i;
        }
    }
    return -1;
}

/* The validation and sampling of a pair of shapes, step by step over one Sampler (sample_shapes
 * runs the steps in order; each returns false with E filled on the first thing wrong): the pair's
 * attributes, each side's polylines, the topology both sides must share, the junctions, the
 * order of sampling, each constraint's samples, and the chains. */
struct Sampler {
    Sampler(const morph_shape *src_, const morph_shape *dst_, double spacing, long long max_samples_, Sampled &S_, BuildError &E_)
        : src(src_), dst(dst_), sh{src_, dst_}, h(spacing), max_samples(max_samples_), S(S_), E(E_) {}
    const morph_shape *src, *dst;
    const morph_shape *sh[2];
    double h;               /* the spacing */
    long long max_samples;  /* the vertex limit the samples must stay within */
    Sampled &S;
    BuildError &E;
    int nc = 0;             /* constraints (the same on both sides) */
    mvec<Poly> poly[2];     /* each constraint's polyline per side (circles as fine polygons) */
    mvec<Junction> junc;    /* stroke ends and points lying on another constraint */
    mvec<int> order;        /* the order the constraints are sampled in: hosts first */
    mvec<mvec<int>> chains; /* each constraint's sample ids */

    bool check_pair();
    bool validate_side(int side);
    bool same_orientation();
    bool same_regions();
    bool find_junctions();
    void sampling_order();
    bool sample_constraint(int i);
    void sample_point(int i);
    bool sample_circle(int i);
    bool sample_polyline(int i);
    void join_chains();
    int emit(Vec2 a, Vec2 b) {
        S.s.push_back(a);
        S.d.push_back(b);
        return (int)S.s.size() - 1;
    }
};

/* Validates both shapes and samples them. spacing in pixels. */
bool sample_shapes(const morph_shape *src, const morph_shape *dst, double spacing, Sampled &S, BuildError &E,
                   long long max_samples = 1 << 26) {
    Sampler Z(src, dst, spacing, max_samples, S, E);
    if (!Z.check_pair()) return false;
    for (int side = 0; side < 2; side++)
        if (!Z.validate_side(side)) return false;
    if (!Z.same_orientation() || !Z.same_regions() || !Z.find_junctions()) return false;
    Z.sampling_order();
    for (int i : Z.order)
        if (!Z.sample_constraint(i)) return false;
    Z.join_chains();
    return true;
}

/* Both sides have the same constraints, kind for kind, with the same attributes, and at least one
 * boundary; a point has one position. */
bool Sampler::check_pair() {
    nc = (int)src->items.size();
    if ((int)dst->items.size() != nc) {
        fail(E, MORPH_ERR_MISMATCH, -1, -1, "source has %d constraints, target has %d", nc, (int)dst->items.size());
        return false;
    }
    if (nc == 0) {
        fail(E, MORPH_ERR_NO_INTERIOR, -1, -1, "the shapes have no constraints; a boundary is required");
        return false;
    }
    S.nc = nc;
    bool any_boundary = false;
    for (int i = 0; i < nc; i++) {
        const ShapeConstraint &a = src->items[i], &b = dst->items[i];
        if (a.kind != b.kind) {
            fail(E, MORPH_ERR_MISMATCH, i, -1, "constraint %d is a %s in the source and a %s in the target", i,
                 kind_name(a.kind), kind_name(b.kind));
            return false;
        }
        if (a.opt.samples != b.opt.samples || (a.opt.exact != 0) != (b.opt.exact != 0) || (a.opt.corners != 0) != (b.opt.corners != 0)) {
            fail(E, MORPH_ERR_MISMATCH, i, -1, "%s %d: samples/exact/corners attributes differ between source and target",
                 kind_name(a.kind), i);
            return false;
        }
        if ((a.opt.exact || a.opt.corners) && a.kind != MORPH_CIRCLE && a.pts.size() != b.pts.size()) {
            fail(E, MORPH_ERR_MISMATCH, i, -1, "%s %d is %s but has %d source and %d target points", kind_name(a.kind),
                 i, a.opt.exact ? "exact" : "sampled through its corners", (int)a.pts.size(), (int)b.pts.size());
            return false;
        }
        if (a.kind == MORPH_POINT && (a.pts.size() != 1 || b.pts.size() != 1)) {
            fail(E, MORPH_ERR_TOO_FEW_POINTS, i, a.pts.size() != 1 ? 0 : 1, "point %d needs exactly one position", i);
            return false;
        }
        if (a.kind == MORPH_BOUNDARY) any_boundary = true;
        S.kind.push_back(a.kind);
        S.tag.push_back(a.opt.tag);
    }
    if (!any_boundary) {
        fail(E, MORPH_ERR_NO_INTERIOR, -1, -1, "no boundary: the shape needs at least one closed outer outline");
        return false;
    }
    return true;
}

/* One side's checks: its polylines, zero length or area, self-intersections, crossings,
 * containment. */
bool Sampler::validate_side(int side) {
    poly[side].resize(nc);
    /* the smallest feature a map resolves: samples and dense vertices are constructed in
     * doubles, rounded to about 1e-16 of the coordinates' magnitude, so two points much
     * closer than that magnitude (or a closed outline much thinner) stop being what the
     * input says once sampled */
    double magnitude = 0;
    for (int i = 0; i < nc; i++) {
        constraint_poly(sh[side]->items[i], poly[side][i]);
        for (Vec2 q : poly[side][i].p) magnitude = std::max(magnitude, std::max(std::fabs(q.x), std::fabs(q.y)));
    }
    const double resolution = 1e-10 * magnitude;
    for (int i = 0; i < nc; i++) {
        const ShapeConstraint &c = sh[side]->items[i];
        Poly &p = poly[side][i];
        if (c.kind == MORPH_POINT) continue;
        if (c.kind == MORPH_CIRCLE) {
            if (!(c.circle[2] > 0)) {
                fail(E, MORPH_ERR_DEGENERATE_INPUT, i, side, "circle %d (%s) has radius %g", i, side_name(side), c.circle[2]);
                return false;
            }
            continue;
        }
        double perimeter = 0;
        for (size_t k = 0; k + 1 < p.p.size() + (p.closed ? 1 : 0); k++) {
            const Vec2 a = p.p[k], b = p.p[(k + 1) % p.p.size()];
            const double len = norm(b - a);
            perimeter += len;
            if (same(a, b)) {
                fail(E, MORPH_ERR_DEGENERATE_INPUT, i, side, "%s %d (%s): points %d and %d coincide (zero-length segment)",
                     kind_name(c.kind), i, side_name(side), (int)k, (int)((k + 1) % p.p.size()));
                E.seg1 = (int)k;
                E.where = a;
                return false;
            }
            if (len <= resolution) {
                fail(E, MORPH_ERR_DEGENERATE_INPUT, i, side,
                     "%s %d (%s): points %d and %d are %g px apart, closer than the %g px a map resolves at these coordinates",
                     kind_name(c.kind), i, side_name(side), (int)k, (int)((k + 1) % p.p.size()), len, resolution);
                E.seg1 = (int)k;
                E.where = a;
                return false;
            }
        }
        if (p.closed) {
            bool all_collinear = signed_area(p.p) == 0;
            for (size_t k = 2; k < p.p.size() && all_collinear; k++)
                if (orient(p.p[0], p.p[1], p.p[k]) != 0) all_collinear = false;
            /* thinner than the resolution everywhere: the fan's triangles, taken unsigned
             * (an outline that crosses itself is not thin, and is reported below) */
            double fan = 0;
            for (size_t k = 1; k + 1 < p.p.size(); k++) fan += std::fabs(cross(p.p[k] - p.p[0], p.p[k + 1] - p.p[0]));
            const bool thin = std::isfinite(fan) && std::isfinite(perimeter) && 0.5 * fan <= resolution * perimeter;
            if (all_collinear || thin) {
                fail(E, MORPH_ERR_DEGENERATE_INPUT, i, side, "%s %d (%s) encloses no area%s", kind_name(c.kind), i,
                     side_name(side), all_collinear ? "" : " (it is thinner than the resolution a map has at these coordinates)");
                return false;
            }
        }
    }
    /* crossings among all input segments (self-intersections included) */
    mvec<SegRef> segs;
    mvec<char> closed_of(nc);
    mvec<int> count_of(nc);
    for (int i = 0; i < nc; i++) {
        Poly &p = poly[side][i];
        closed_of[i] = p.closed;
        int m = (int)p.p.size() - (p.closed ? 0 : 1);
        count_of[i] = m;
        if (sh[side]->items[i].kind == MORPH_POINT) continue;
        for (int k = 0; k < m; k++) segs.push_back({i, k, p.p[k], p.p[(k + 1) % p.p.size()], -1, -1});
    }
    /* junction vertices are allowed: give stroke ends / hosts matching ids where they coincide */
    int i1, i2;
    Vec2 w;
    mvec<SegRef> segs2 = segs;
    for (int pass = 0; pass < 1; pass++) {
        /* ids: a touching point is allowed when it is a stroke end lying on another constraint */
        for (auto &sg : segs2) { sg.ia = -1; sg.ib = -1; }
        for (int i = 0; i < nc; i++) {
            if (sh[side]->items[i].kind != MORPH_STROKE) continue;
            Poly &p = poly[side][i];
            Vec2 ends[2] = {p.p.front(), p.p.back()};
            for (int e = 0; e < 2; e++) {
                int id = 1 + 2 * i + e;
                for (auto &sg : segs2) {
                    if (sg.c == i) {
                        if (e == 0 && sg.k == 0) sg.ia = id;
                        if (e == 1 && sg.k == count_of[i] - 1) sg.ib = id;
                        continue;
                    }
                    if (same(sg.a, ends[e])) sg.ia = id;
                    if (same(sg.b, ends[e])) sg.ib = id;
                }
            }
        }
    }
    /* a stroke end in the interior of another segment: split that segment there for the test */
    mvec<SegRef> segs3;
    for (auto &sg : segs2) {
        mvec<std::pair<double, std::pair<Vec2, int>>> cuts;
        for (int i = 0; i < nc; i++) {
            if (sh[side]->items[i].kind != MORPH_STROKE || i == sg.c) continue;
            Poly &p = poly[side][i];
            Vec2 ends[2] = {p.p.front(), p.p.back()};
            for (int e = 0; e < 2; e++)
                if (orient(sg.a, sg.b, ends[e]) == 0 && between_open(sg.a, sg.b, ends[e])) {
                    Vec2 dd = sg.b - sg.a;
                    cuts.push_back({dot(ends[e] - sg.a, dd) / dot(dd, dd), {ends[e], 1 + 2 * i + e}});
                }
        }
        if (cuts.empty()) { segs3.push_back(sg); continue; }
        std::sort(cuts.begin(), cuts.end(), [](const std::pair<double, std::pair<Vec2, int>> &x,
                                               const std::pair<double, std::pair<Vec2, int>> &y) { return x.first < y.first; });
        Vec2 a = sg.a;
        int ia = sg.ia;
        for (auto &cu : cuts) {
            segs3.push_back({sg.c, sg.k, a, cu.second.first, ia, cu.second.second});
            a = cu.second.first;
            ia = cu.second.second;
        }
        segs3.push_back({sg.c, sg.k, a, sg.b, ia, sg.ib});
    }
    if (find_crossing(segs3, closed_of, count_of, &i1, &i2, &w)) {
        const SegRef &x = segs3[i1], &y = segs3[i2];
        if (x.c == y.c) {
            fail(E, MORPH_ERR_SELF_INTERSECTION, x.c, side, "%s %d (%s) intersects itself: segments %d and %d meet at (%g, %g)",
                 kind_name(S.kind[x.c]), x.c, side_name(side), x.k, y.k, w.x, w.y);
        } else {
            fail(E, MORPH_ERR_INTERSECTING_CONSTRAINTS, x.c, side,
                 "%s %d and %s %d (%s) cross or overlap: segments %d and %d meet at (%g, %g)", kind_name(S.kind[x.c]), x.c,
                 kind_name(S.kind[y.c]), y.c, side_name(side), x.k, y.k, w.x, w.y);
        }
        E.c2 = y.c;
        E.seg1 = x.k;
        E.seg2 = y.k;
        E.where = w;
        return false;
    }
    /* points lying on other constraints are junctions; otherwise distinct from everything */
    /* containment: depth of each constraint's probe point among bounding outlines */
    for (int i = 0; i < nc; i++) {
        Poly &p = poly[side][i];
        Vec2 probe = p.p[0];
        if (S.kind[i] == MORPH_STROKE) probe = 0.5 * (p.p[0] + p.p[1]);
        if (S.kind[i] == MORPH_POINT) {
            /* a point on a stroke or outline is a junction, probed as such */
            probe = p.p[0];
        }
        int depth = 0;
        bool on_outline = false;
        for (int j = 0; j < nc; j++) {
            if (j == i || !kind_bounding(S.kind[j])) continue;
            int r = point_in_poly(poly[side][j].p, probe);
            if (r == 2) on_outline = true;
            if (r == 1) depth++;
        }
        morph_kind k = S.kind[i];
        if (k == MORPH_BOUNDARY) {
            if (depth & 1) {
                fail(E, MORPH_ERR_OUTSIDE_SHAPE, i, side,
                     "boundary %d (%s) lies inside the shape; a boundary may only be nested inside a hole", i, side_name(side));
                E.where = probe;
                return false;
            }
        } else if (k == MORPH_HOLE) {
            if (!(depth & 1)) {
                fail(E, MORPH_ERR_HOLE_OUTSIDE, i, side, "hole %d (%s) is not inside a boundary", i, side_name(side));
                E.where = probe;
                return false;
            }
        } else if (!(depth & 1) && !(on_outline && k == MORPH_POINT)) {
            fail(E, MORPH_ERR_OUTSIDE_SHAPE, i, side, "%s %d (%s) at (%g, %g) is outside every boundary or inside a hole",
                 kind_name(k), i, side_name(side), probe.x, probe.y);
            E.where = probe;
            return false;
        }
    }
    return true;
}

/* L0: the same orientation of closed curves on both sides. */
bool Sampler::same_orientation() {
    for (int i = 0; i < nc; i++) {
        if (!kind_closed(S.kind[i]) || S.kind[i] == MORPH_CIRCLE) continue;
        double a0 = signed_area(poly[0][i].p), a1 = signed_area(poly[1][i].p);
        if ((a0 > 0) != (a1 > 0)) {
            fail(E, MORPH_ERR_TOPOLOGY, i, 1,
                 "%s %d runs the other way round in the target: no feature-preserving map turns a shape inside out",
                 kind_name(S.kind[i]), i);
            return false;
        }
    }
    return true;
}

/* L0: every feature in the same region (the innermost bounding outline that contains it). */
bool Sampler::same_regions() {
    for (int i = 0; i < nc; i++) {
        int inner[2] = {-2, -2};
        for (int side = 0; side < 2; side++) {
            Poly &p = poly[side][i];
            Vec2 probe = S.kind[i] == MORPH_STROKE ? 0.5 * (p.p[0] + p.p[1]) : p.p[0];
            double best = 1e300;
            int who = -1;
            for (int j = 0; j < nc; j++) {
                if (j == i || !kind_closed(S.kind[j])) continue; /* outlines, holes and loops bound regions */
                if (point_in_poly(poly[side][j].p, probe) == 1) {
                    double a = std::fabs(signed_area(poly[side][j].p));
                    if (a < best) { best = a; who = j; }
                }
            }
            inner[side] = who;
        }
        if (inner[0] != inner[1]) {
            fail(E, MORPH_ERR_TOPOLOGY, i, 1, "%s %d lies in a different region in the target (innermost enclosing constraint %d, not %d)",
                 kind_name(S.kind[i]), i, inner[1], inner[0]);
            E.c2 = inner[1];
            return false;
        }
    }
    return true;
}

/* Junctions: stroke ends and points lying on another constraint, on both sides alike. */
bool Sampler::find_junctions() {
    for (int i = 0; i < nc; i++) {
        morph_kind k = S.kind[i];
        if (k != MORPH_STROKE && k != MORPH_POINT) continue;
        int ends = k == MORPH_STROKE ? 2 : 1;
        for (int e = 0; e < ends; e++) {
            int host[2] = {-1, -1}, hseg[2] = {-1, -1};
            double ht[2] = {0, 0};
            for (int side = 0; side < 2; side++) {
                Vec2 q = e == 0 ? poly[side][i].p.front() : poly[side][i].p.back();
                for (int j = 0; j < nc && host[side] < 0; j++) {
                    if (j == i || S.kind[j] == MORPH_POINT) continue;
                    if (S.kind[j] == MORPH_CIRCLE) continue; /* circles take no junctions */
                    double t;
                    int sgi = on_polyline(poly[side][j], q, &t);
                    if (sgi >= 0) { host[side] = j; hseg[side] = sgi; ht[side] = t; }
                }
            }
            if (host[0] != host[1]) {
                fail(E, MORPH_ERR_TOPOLOGY, i, host[0] < 0 ? 1 : 0,
                     "%s %d: its %s touches constraint %d in the %s but not at the corresponding place in the %s",
                     kind_name(k), i, k == MORPH_POINT ? "position" : (e == 0 ? "first point" : "last point"),
                     host[0] >= 0 ? host[0] : host[1], host[0] >= 0 ? "source" : "target", host[0] >= 0 ? "target" : "source");
                E.c2 = host[0] >= 0 ? host[0] : host[1];
                return false;
            }
            if (host[0] < 0) continue;
            if (hseg[0] != hseg[1] && (src->items[host[0]].opt.exact != 0 || src->items[host[0]].opt.corners != 0)) {
                /* with exact samples the junction must sit on the same segment */
                fail(E, MORPH_ERR_TOPOLOGY, i, 1, "%s %d touches constraint %d on segment %d in the source but %d in the target",
                     kind_name(k), i, host[0], hseg[0], hseg[1]);
                return false;
            }
            Junction J;
            J.c = i;
            J.end = e;
            J.host = host[0];
            J.seg = hseg[0];
            J.t[0] = ht[0];
            J.t[1] = ht[1];
            junc.push_back(J);
        }
    }
    return true;
}

/* Sampling: each curve is cut at its junctions (and, with `exact`, at its given points) into
 * pieces; each piece gets the same number of samples on both sides, evenly spaced by arc
 * length; the count comes from the longer side and the spacing, or from `samples=N`. The order: hosts first (closed curves, then strokes after the strokes they
 * end on), so points and stroke ends can reuse samples. */
void Sampler::sampling_order() {
    S.chain_start.assign(nc + 1, 0);
    S.closed.assign(nc, 0);
    chains.resize(nc);
    /* hosts first (closed curves, then strokes), so points and stroke ends can reuse samples */
    for (int i = 0; i < nc; i++)
        if (kind_closed(S.kind[i])) order.push_back(i);
    {
        /* strokes after the strokes they end on, where that order exists */
        mvec<char> done(nc, 0);
        int left = 0;
        for (int i = 0; i < nc; i++) left += S.kind[i] == MORPH_STROKE;
        while (left > 0) {
            int pick = -1;
            for (int i = 0; i < nc && pick < 0; i++) {
                if (S.kind[i] != MORPH_STROKE || done[i]) continue;
                bool ready = true;
                for (auto &J : junc)
                    if (J.c == i && S.kind[J.host] == MORPH_STROKE && !done[J.host]) ready = false;
                if (ready) pick = i;
            }
            if (pick < 0)
                for (int i = 0; i < nc && pick < 0; i++)
                    if (S.kind[i] == MORPH_STROKE && !done[i]) pick = i;
            done[pick] = 1;
            order.push_back(pick);
            left--;
        }
    }
    for (int i = 0; i < nc; i++)
        if (S.kind[i] == MORPH_POINT) order.push_back(i);
}

/* One constraint's samples, by its kind. */
bool Sampler::sample_constraint(int i) {
    S.closed[i] = kind_closed(S.kind[i]);
    if (S.kind[i] == MORPH_POINT) {
        sample_point(i);
        return true;
    }
    return S.kind[i] == MORPH_CIRCLE ? sample_circle(i) : sample_polyline(i);
}

/* A point: the sample of the host it sits on, else its own. */
void Sampler::sample_point(int i) {
    const ShapeConstraint &cs = src->items[i], &cd = dst->items[i];
    int id = -1;
    for (auto &J : junc)
        if (J.c == i && J.sample >= 0) id = J.sample;
    if (id < 0) id = emit(cs.pts[0], cd.pts[0]);
    chains[i].push_back(id);
}

/* A circle: n samples at equal angles from its start angle on both sides. */
bool Sampler::sample_circle(int i) {
    const ShapeConstraint &cs = src->items[i], &cd = dst->items[i];
    mvec<int> &ch = chains[i];
    double Ls = 2 * kPi * cs.circle[2], Ld = 2 * kPi * cd.circle[2];
    double want_n = std::ceil(std::max(Ls, Ld) / h);
    if (!(want_n < (1 << 26))) {
        fail(E, MORPH_ERR_LIMIT, i, -1, "circle %d would need %g samples at spacing %g", i, want_n, h);
        return false;
    }
    int n = cs.opt.samples >= 3 ? cs.opt.samples : std::max(8, (int)want_n);
    for (int m = 0; m < n; m++) {
        double as = cs.circle[3] * kPi / 180 + 2 * kPi * m / n, ad = cd.circle[3] * kPi / 180 + 2 * kPi * m / n;
        ch.push_back(emit({cs.circle[0] + cs.circle[2] * std::cos(as), cs.circle[1] + cs.circle[2] * std::sin(as)},
                          {cd.circle[0] + cd.circle[2] * std::cos(ad), cd.circle[1] + cd.circle[2] * std::sin(ad)}));
    }
    return true;
}

/* A polyline (outline, hole, loop, stroke): cut at its junctions (and at every given point with
 * exact or corners) into pieces, each sampled evenly by arc length on both sides. */
bool Sampler::sample_polyline(int i) {
    const morph_kind k = S.kind[i];
    const ShapeConstraint &cs = src->items[i];
    mvec<int> &ch = chains[i];
    const bool closed = kind_closed(k);
    /* rings repeat their first point at the end, so arc length runs 0..L on both kinds */
    mvec<Vec2> q[2];
    mvec<double> cum[2];
    for (int side = 0; side < 2; side++) {
        const Poly &pp = poly[side][i];
        q[side].assign(pp.p.begin(), pp.p.end());
        if (closed) q[side].push_back(pp.p[0]);
        cum[side].assign(q[side].size(), 0.0);
        for (size_t v = 1; v < q[side].size(); v++) cum[side][v] = cum[side][v - 1] + norm(q[side][v] - q[side][v - 1]);
    }
    /* breakpoints: (position on each side, exact point on each side, junction or -1) */
    struct Brk {
        double pos[2];
        Vec2 at[2];
        int junction;
    };
    mvec<Brk> brk;
    brk.push_back({{0, 0}, {q[0][0], q[1][0]}, -1});
    if (cs.opt.exact || cs.opt.corners)
        for (size_t v = 1; v + 1 < q[0].size(); v++)
            brk.push_back({{cum[0][v], cum[1][v]}, {q[0][v], q[1][v]}, -1});
    for (size_t jn = 0; jn < junc.size(); jn++) {
        Junction &J = junc[jn];
        if (J.host != i) continue;
        Brk b;
        for (int side = 0; side < 2; side++) {
            int sg = side == 0 ? J.seg : J.seg;
            (void)sg;
        }
        /* the junction's own point (stroke end / point), exactly, on each side */
        for (int side = 0; side < 2; side++) {
            const Poly &pj = poly[side][J.c];
            b.at[side] = J.end == 0 ? pj.p.front() : pj.p.back();
            double t;
            int sgi = on_polyline(poly[side][i], b.at[side], &t);
            double seglen = cum[side][sgi + 1] - cum[side][sgi];
            b.pos[side] = cum[side][sgi] + t * seglen;
            if (t >= 1) b.pos[side] = cum[side][sgi + 1];
            if (t <= 0) b.pos[side] = cum[side][sgi];
        }
        b.junction = (int)jn;
        brk.push_back(b);
    }
    double L0 = cum[0].back(), L1 = cum[1].back();
    if (!closed) brk.push_back({{L0, L1}, {q[0].back(), q[1].back()}, -1});
    std::stable_sort(brk.begin() + 1, brk.end(), [](const Brk &a, const Brk &b) { return a.pos[0] < b.pos[0]; });
    /* merge breakpoints at the same place; the order must agree on both sides */
    mvec<Brk> mb;
    for (auto &b : brk) {
        if (closed && &b != &brk[0] && (b.pos[0] >= L0 || same(b.at[0], q[0][0]))) {
            if (b.junction >= 0) mb[0].junction = b.junction, junc[b.junction].sample = -2; /* joins the start */
            continue;
        }
        if (!mb.empty() && same(mb.back().at[0], b.at[0])) {
            if (b.junction >= 0) {
                if (mb.back().junction >= 0) junc[b.junction].sample = -3 - mb.back().junction; /* shares */
                else mb.back().junction = b.junction;
            }
            continue;
        }
        if (!mb.empty() && !(b.pos[1] > mb.back().pos[1])) {
            fail(E, MORPH_ERR_TOPOLOGY, i, 1,
                 "%s %d: the features touching it come in a different order along it in the target", kind_name(k), i);
            return false;
        }
        mb.push_back(b);
    }
    if (closed) mb.push_back({{L0, L1}, {q[0][0], q[1][0]}, -1});
    int pieces = (int)mb.size() - 1;
    mvec<int> count(pieces, 1);
    mvec<double> len(pieces);
    double total = 0;
    for (int pc = 0; pc < pieces; pc++) {
        len[pc] = std::max(mb[pc + 1].pos[0] - mb[pc].pos[0], mb[pc + 1].pos[1] - mb[pc].pos[1]);
        total += len[pc];
    }
    if (!cs.opt.exact) {
        int want = cs.opt.samples > 0 ? (closed ? cs.opt.samples : cs.opt.samples - 1) : 0;
        if (!std::isfinite(total)) { /* coordinates near the double range: the length overflows */
            fail(E, MORPH_ERR_LIMIT, i, -1, "%s %d is too long to sample: its length overflows", kind_name(k), i);
            return false;
        }
        int sum = 0;
        for (int pc = 0; pc < pieces; pc++) {
            if (want > 0) count[pc] = std::max(1, (int)std::floor(want * len[pc] / (total > 0 ? total : 1)));
            else {
                double c = std::ceil(len[pc] / h - 1e-9);
                if (!(c < (1 << 26))) {
                    fail(E, MORPH_ERR_LIMIT, i, -1, "%s %d would need %g samples at spacing %g", kind_name(k), i, c, h);
                    return false;
                }
                count[pc] = std::max(1, (int)c);
            }
            sum += count[pc];
            if (sum > (1 << 26)) {
                fail(E, MORPH_ERR_LIMIT, i, -1, "%s %d needs more than 2^26 samples", kind_name(k), i);
                return false;
            }
            /* stop before making them: the vertex limit would refuse the samples anyway */
            if ((long long)sum + (long long)S.s.size() > max_samples) {
                fail(E, MORPH_ERR_LIMIT, i, -1, "%s %d brings the samples past the limit of %lld vertices", kind_name(k), i,
                     max_samples);
                return false;
            }
        }
        mvec<double> rest(len);
        while (want > 0 && sum < want) {
            int big = 0;
            for (int pc = 1; pc < pieces; pc++)
                if (rest[pc] / (count[pc] + 1) > rest[big] / (count[big] + 1)) big = pc;
            count[big]++, sum++;
        }
        if (closed && sum < 3) count[0] += 3 - sum;
    }
    auto at = [&](int side, double s) {
        const mvec<double> &c = cum[side];
        size_t j = (size_t)(std::upper_bound(c.begin(), c.end(), s) - c.begin());
        if (j == 0) j = 1;
        if (j >= c.size()) j = c.size() - 1;
        double sl = c[j] - c[j - 1];
        double t = sl > 0 ? (s - c[j - 1]) / sl : 0;
        return lerp(q[side][j - 1], q[side][j], std::min(1.0, std::max(0.0, t)));
    };
    mvec<int> brk_sample(mb.size(), -1);
    for (int pc = 0; pc <= pieces; pc++) {
        if (closed && pc == pieces) { brk_sample[pc] = brk_sample[0]; break; }
        const Brk &b = mb[pc];
        int id = -1;
        if (!closed && k == MORPH_STROKE && (pc == 0 || pc == pieces)) {
            /* a stroke end that lies on a host reuses the host's sample */
            for (auto &J : junc)
                if (J.c == i && J.end == (pc == 0 ? 0 : 1) && J.sample >= 0) id = J.sample;
        }
        if (id < 0 && b.junction >= 0 && junc[b.junction].guest_sample >= 0) id = junc[b.junction].guest_sample;
        if (id < 0) id = emit(b.at[0], b.at[1]);
        brk_sample[pc] = id;
        if (!closed && k == MORPH_STROKE && (pc == 0 || pc == pieces))
            for (auto &J : junc)
                if (J.c == i && J.end == (pc == 0 ? 0 : 1) && J.sample < 0) J.guest_sample = id;
        if (b.junction >= 0) junc[b.junction].sample = id;
        if (pc == pieces) break;
        ch.push_back(id);
        for (int m = 1; m < count[pc]; m++) {
            double f = (double)m / count[pc];
            ch.push_back(emit(at(0, mb[pc].pos[0] + f * (mb[pc + 1].pos[0] - mb[pc].pos[0])),
                              at(1, mb[pc].pos[1] + f * (mb[pc + 1].pos[1] - mb[pc].pos[1]))));
        }
    }
    if (!closed) ch.push_back(brk_sample[pieces]);
    /* junctions that merged into another breakpoint take its sample */
    for (auto &J : junc) {
        if (J.host != i) continue;
        if (J.sample == -2) J.sample = brk_sample[0];
        else if (J.sample <= -3) J.sample = junc[-3 - J.sample].sample;
    }
    return true;
}

/* The chains of every constraint, in constraint order, into S. */
void Sampler::join_chains() {
    S.chain.clear();
    for (int i = 0; i < nc; i++) {
        S.chain_start[i] = (int)S.chain.size();
        for (int id : chains[i]) S.chain.push_back(id);
    }
    S.chain_start[nc] = (int)S.chain.size();
}

} /* namespace */

/* ============================================================================================
 * [SECTION] SOLVER
 * Job: solve the Laplace systems of the harmonic maps.
 * How: compressed sparse rows, two right-hand sides (x and y) advanced in lockstep so the
 * matrix is read once per iteration; conjugate gradients preconditioned by incomplete Cholesky
 * (Jacobi for small systems) for the symmetric cotangent systems, Jacobi-preconditioned
 * BiCGSTAB for the non-symmetric mean-value ones; each stops at a relative residual, and
 * iterations and residual are reported to the map's figures. A big patch (8192 unknowns or
 * more) is solved by CG preconditioned with a geometric multigrid cycle over coarser meshes of
 * itself (Multigrid); failing that, by IC(0)-CG from its map on a coarser mesh (coarse_start).
 * ========================================================================================== */

namespace {

/* A vertex's two coordinates, added and multiplied lane by lane: one SSE2 register where the
 * target has it (a matrix entry is then applied to both right-hand sides by one load and one
 * multiply), else two scalars. Each lane sees the same IEEE operations in the same order either
 * way, so both give the same bits (where scalar double arithmetic is IEEE double, as on
 * x86-64, and no multiply-add is fused). */
#if MORPH_SSE2
struct D2 {
    __m128d v;
};
inline D2 d2_load(const double *p) { return {_mm_loadu_pd(p)}; }
inline void d2_store(double *p, D2 a) { _mm_storeu_pd(p, a.v); }
inline D2 d2_set(double a) { return {_mm_set1_pd(a)}; }
inline D2 d2_set2(const double a[2]) { return {_mm_loadu_pd(a)}; }
inline D2 operator+(D2 a, D2 b) { return {_mm_add_pd(a.v, b.v)}; }
inline D2 operator-(D2 a, D2 b) { return {_mm_sub_pd(a.v, b.v)}; }
inline D2 operator*(D2 a, D2 b) { return {_mm_mul_pd(a.v, b.v)}; }
#else
struct D2 {
    double x, y;
};
inline D2 d2_load(const double *p) { return {p[0], p[1]}; }
inline void d2_store(double *p, D2 a) { p[0] = a.x; p[1] = a.y; }
inline D2 d2_set(double a) { return {a, a}; }
inline D2 d2_set2(const double a[2]) { return {a[0], a[1]}; }
inline D2 operator+(D2 a, D2 b) { return {a.x + b.x, a.y + b.y}; }
inline D2 operator-(D2 a, D2 b) { return {a.x - b.x, a.y - b.y}; }
inline D2 operator*(D2 a, D2 b) { return {a.x * b.x, a.y * b.y}; }
#endif
inline D2 d2_zero() { return d2_set(0.0); }

struct Csr {
    int n = 0;
    mvec<int> row, col;
    mvec<double> val, diag;
};

struct SolveStats {
    int iterations = 0;
    double residual = 0;
    int mean_value_solves = 0;
    double ms_assembly = 0; /* building the systems: edge weights, matrices, right-hand sides */
};

/* Incomplete Cholesky factor IC(0): L on the pattern of A's strict lower part, A ~ L L^T. */
struct Ic0 {
    mvec<int> row, col;
    mvec<double> val, diag;
};

/* Factors A (symmetric, off-diagonals in row and col, diagonal apart); false on a pivot that is
 * not positive. */
bool ic0_factor(const Csr &A, Ic0 &L) {
    int n = A.n;
    L.row.assign(n + 1, 0);
    for (int i = 0; i < n; i++)
        for (int k = A.row[i]; k < A.row[i + 1]; k++)
            if (A.col[k] < i) L.row[i + 1]++;
    for (int i = 0; i < n; i++) L.row[i + 1] += L.row[i];
    L.col.assign(L.row[n], 0);
    L.val.assign(L.row[n], 0.0);
    L.diag.assign(n, 0.0);
    mvec<std::pair<int, double>> tmp;
    for (int i = 0; i < n; i++) {
        tmp.clear();
        for (int k = A.row[i]; k < A.row[i + 1]; k++)
            if (A.col[k] < i) tmp.push_back({A.col[k], A.val[k]});
        std::sort(tmp.begin(), tmp.end());
        for (size_t q = 0; q < tmp.size(); q++) {
            L.col[L.row[i] + (int)q] = tmp[q].first;
            L.val[L.row[i] + (int)q] = tmp[q].second;
        }
    }
    mvec<int> where(n, -1); /* position in row i of each column, while row i is factored */
    for (int i = 0; i < n; i++) {
        for (int q = L.row[i]; q < L.row[i + 1]; q++) where[L.col[q]] = q;
        for (int q = L.row[i]; q < L.row[i + 1]; q++) {
            int k = L.col[q];
            double s = L.val[q];
            for (int r = L.row[k]; r < L.row[k + 1]; r++) {
                int j = L.col[r];
                if (where[j] >= 0 && where[j] < q) s -= L.val[where[j]] * L.val[r];
            }
            L.val[q] = s / L.diag[k];
        }
        double d = A.diag[i];
        for (int q = L.row[i]; q < L.row[i + 1]; q++) d -= L.val[q] * L.val[q];
        for (int q = L.row[i]; q < L.row[i + 1]; q++) where[L.col[q]] = -1;
        if (!(d > 0)) return false;
        L.diag[i] = std::sqrt(d);
    }
    return true;
}

/* z = (L L^T)^-1 r for two interleaved columns. */
void ic0_apply(const Ic0 &L, const mvec<double> &r, mvec<double> &z) {
    int n = (int)L.diag.size();
    for (int i = 0; i < n; i++) {
        double sx = r[2 * i], sy = r[2 * i + 1];
        for (int q = L.row[i]; q < L.row[i + 1]; q++) {
            int k = L.col[q];
            sx -= L.val[q] * z[2 * k];
            sy -= L.val[q] * z[2 * k + 1];
        }
        z[2 * i] = sx / L.diag[i];
        z[2 * i + 1] = sy / L.diag[i];
    }
    for (int i = n - 1; i >= 0; i--) {
        z[2 * i] /= L.diag[i];
        z[2 * i + 1] /= L.diag[i];
        for (int q = L.row[i]; q < L.row[i + 1]; q++) {
            int k = L.col[q];
            z[2 * k] -= L.val[q] * z[2 * i];
            z[2 * k + 1] -= L.val[q] * z[2 * i + 1];
        }
    }
}

/* Solves A X = B for two columns stored interleaved (x0 y0 x1 y1 ...) by preconditioned CG
 * (incomplete Cholesky, or Jacobi for small systems). X holds the start. */
/* An outside preconditioner for cg2: z = M^-1 r on two interleaved columns (symmetric, positive). */
struct Preconditioner {
    virtual void apply(const mvec<double> &r, mvec<double> &z) const = 0;
    virtual ~Preconditioner() {}
};

/* out = A v for two interleaved columns. */
/* out = A v for interleaved pairs; b, where given, makes it the residual b - A v */
void csr_mul2(const Csr &A, const double *v, double *out, const double *b = nullptr) {
    const int *row = A.row.data(), *col = A.col.data();
    const double *val = A.val.data(), *diag = A.diag.data();
    for (int i = 0; i < A.n; i++) {
        D2 s = d2_set(diag[i]) * d2_load(v + 2 * (size_t)i);
        for (int k = row[i]; k < row[i + 1]; k++) s = s + d2_set(val[k]) * d2_load(v + 2 * (size_t)col[k]);
        d2_store(out + 2 * (size_t)i, b ? d2_load(b + 2 * (size_t)i) - s : s);
    }
}

void csr_mul2(const Csr &A, const mvec<double> &v, mvec<double> &out) { csr_mul2(A, v.data(), out.data()); }

bool cg2(const Csr &A, const mvec<double> &B, mvec<double> &X, double tol, int max_it, SolveStats &st,
         const Preconditioner *outside = nullptr) {
    int n = A.n;
    if (n == 0) return true;
    /* A p (q) is dead once r is updated, and M r (z) once p is: one array holds both (a fresh
     * process pays for every page of these) */
    mvec<double> r(2 * n), z(2 * n), p(2 * n);
    mvec<double> &q = z;
    auto spmv = [&](const mvec<double> &v, mvec<double> &out) { csr_mul2(A, v, out); };
    spmv(X, q);
    double bn[2] = {0, 0}, rz[2] = {0, 0};
    for (int i = 0; i < 2 * n; i++) {
        r[i] = B[i] - q[i];
        bn[i & 1] += B[i] * B[i];
    }
    for (int c = 0; c < 2; c++) bn[c] = std::sqrt(bn[c]) > 0 ? std::sqrt(bn[c]) : 1.0;
    /* IC(0) cuts the iterations about threefold on big patches and pays for its factorisation
     * there (a 29k-unknown loop interior: 552 -> 186 iterations, the whole build 25% faster);
     * small systems converge in a few Jacobi steps. A failed factorisation falls back to Jacobi. */
    Ic0 L;
    bool use_ic = !outside && n >= 128 && ic0_factor(A, L);
    auto precondition = [&]() {
        if (outside) outside->apply(r, z);
        else if (use_ic) ic0_apply(L, r, z);
        else
            for (int i = 0; i < n; i++) {
                z[2 * i] = r[2 * i] / A.diag[i];
                z[2 * i + 1] = r[2 * i + 1] / A.diag[i];
            }
    };
    /* dot products of the two interleaved columns, with four partial sums per column so the
     * additions do not wait on each other (a single running sum is latency-bound) */
    auto dot2 = [n](const mvec<double> &a, const mvec<double> &b, double out[2]) {
        double s[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        int i = 0;
        for (; i + 4 <= n; i += 4) {
            const double *x = &a[2 * (size_t)i], *y = &b[2 * (size_t)i];
            for (int k = 0; k < 8; k++) s[k] += x[k] * y[k];
        }
        for (; i < n; i++) { s[0] += a[2 * i] * b[2 * i]; s[1] += a[2 * i + 1] * b[2 * i + 1]; }
        out[0] = (s[0] + s[2]) + (s[4] + s[6]);
        out[1] = (s[1] + s[3]) + (s[5] + s[7]);
    };
    precondition();
    p = z;
    dot2(r, z, rz);
    bool done[2] = {false, false};
    int it = 0;
    double res[2] = {0, 0};
    for (; it < max_it; it++) {
        double rr[2];
        dot2(r, r, rr);
        for (int c = 0; c < 2; c++) {
            res[c] = std::sqrt(rr[c]) / bn[c];
            if (res[c] <= tol) done[c] = true;
        }
        if (done[0] && done[1]) break;
        spmv(p, q);
        double pq[2];
        dot2(p, q, pq);
        double alpha[2];
        for (int c = 0; c < 2; c++) alpha[c] = (done[c] || pq[c] == 0) ? 0.0 : rz[c] / pq[c];
        const D2 a2 = d2_set2(alpha);
        for (size_t i = 0; i < 2 * (size_t)n; i += 2) {
            d2_store(&X[i], d2_load(&X[i]) + a2 * d2_load(&p[i]));
            d2_store(&r[i], d2_load(&r[i]) - a2 * d2_load(&q[i]));
        }
        double rz2[2];
        precondition();
        dot2(r, z, rz2);
        double beta[2];
        for (int c = 0; c < 2; c++) beta[c] = rz[c] != 0 ? rz2[c] / rz[c] : 0.0;
        const D2 b2 = d2_set2(beta);
        for (size_t i = 0; i < 2 * (size_t)n; i += 2) d2_store(&p[i], d2_load(&z[i]) + b2 * d2_load(&p[i]));
        rz[0] = rz2[0];
        rz[1] = rz2[1];
    }
    st.iterations += it;
    st.residual = std::max(st.residual, std::max(res[0], res[1]));
    return done[0] && done[1];
}

/* An undirected edge's key: low index << 32 | high index. */
uint64_t ukey(int a, int b) {
    if (a > b) std::swap(a, b);
    return ((uint64_t)(uint32_t)a << 32) | (uint32_t)b;
}

/* The half-edge after h in its triangle (h = 3 t + k runs from v_k to v_k+1). */
inline size_t next_half_edge(size_t h) { return h - h % 3 + (h % 3 == 2 ? 0 : h % 3 + 1); }

/* The half-edges 3 t + k (from v_k to v_k+1) of a triangle list in the order of their edge key
 * (ukey of the two vertices), ties by half-edge: the order a sort of (key, 3 t + k) pairs
 * gives, made in linear time. Half-edges are counted into groups by their lower vertex, and
 * each group (the few edges of one vertex) is sorted by its higher vertex in place. */
void half_edges_by_key(const mvec<int> &tri, mvec<int> &list) {
    const size_t nh = tri.size();
    int nv = 0;
    for (int v : tri) nv = std::max(nv, v + 1);
    /* end[v]: first counts, then where v's group ends (it begins at end[v - 1]) */
    mvec<int> end((size_t)nv + 1, 0), hi_of(nh);
    for (size_t h = 0; h + 2 < nh; h += 3) {
        const int a = tri[h], b = tri[h + 1], c = tri[h + 2];
        end[(size_t)std::min(a, b) + 1]++;
        end[(size_t)std::min(b, c) + 1]++;
        end[(size_t)std::min(c, a) + 1]++;
    }
    for (int v = 0; v < nv; v++) end[(size_t)v + 1] += end[(size_t)v];
    list.resize(nh);
    for (size_t h = 0; h + 2 < nh; h += 3)
        for (size_t k = 0; k < 3; k++) {
            const int a = tri[h + k], b = tri[h + (k == 2 ? 0 : k + 1)];
            const int at = end[(size_t)std::min(a, b)]++;
            list[(size_t)at] = (int)(h + k);
            hi_of[(size_t)at] = std::max(a, b);
        }
    /* each group by its higher vertex, in place: an insertion sort, stable (ties stay in
     * half-edge order), on the higher vertices kept beside the list */
    for (int v = 0; v < nv; v++) {
        const int first = v == 0 ? 0 : end[(size_t)v - 1], last = end[(size_t)v];
        for (int i = first + 1; i < last; i++) {
            const int h = list[(size_t)i], key = hi_of[(size_t)i];
            int j = i;
            for (; j > first && hi_of[(size_t)j - 1] > key; j--) {
                list[(size_t)j] = list[(size_t)j - 1];
                hi_of[(size_t)j] = hi_of[(size_t)j - 1];
            }
            list[(size_t)j] = h;
            hi_of[(size_t)j] = key;
        }
    }
}

/* The triangle across each edge (v_k, v_k+1) of a triangle list, -1 at the border: the
 * half-edges in key order (half_edges_by_key), equal keys paired in turn; the (key, 3 t + k)
 * pairs are handed back in `sorted` when asked. */
mvec<int> edge_neighbours(const mvec<int> &tri, mvec<std::pair<uint64_t, int>> *sorted = nullptr) {
    int nt = (int)tri.size() / 3;
    mvec<int> nbr(3 * (size_t)nt, -1);
    mvec<int> list;
    half_edges_by_key(tri, list);
    auto key = [&](int h) { return ukey(tri[(size_t)h], tri[next_half_edge((size_t)h)]); };
    if (sorted) {
        sorted->clear();
        sorted->reserve(list.size());
        for (int h : list) sorted->push_back({key(h), h});
    }
    for (size_t i = 0; i + 1 < list.size(); i++)
        if (key(list[i]) == key(list[i + 1])) {
            nbr[(size_t)list[i]] = list[i + 1] / 3;
            nbr[(size_t)list[i + 1]] = list[i] / 3;
            i++;
        }
    return nbr;
}

/* The triangles around each vertex: those of v are vl[vs[v] .. vs[v + 1]). */
void vertex_triangles(const mvec<int> &tri, int nv, mvec<int> &vs, mvec<int> &vl) {
    vs.assign(nv + 1, 0);
    vl.resize(tri.size());
    for (int v : tri) vs[v + 1]++;
    for (int v = 0; v < nv; v++) vs[v + 1] += vs[v];
    mvec<int> fill(vs.begin(), vs.end() - 1);
    for (size_t i = 0; i < tri.size(); i++) vl[fill[tri[i]]++] = (int)(i / 3);
}

/* Triangles of `tri` that are inverted or degenerate at positions `pos` (exact). */
int count_folds(const mvec<int> &tri, const mvec<Vec2> &pos) {
    int n = 0;
    for (size_t k = 0; k + 2 < tri.size(); k += 3) n += orient(pos[tri[k]], pos[tri[k + 1]], pos[tri[k + 2]]) <= 0;
    return n;
}

/* A small triangle mesh in local numbering: the patch meshes and their disk images. */
struct LocalMesh {
    mvec<Vec2> p;
    mvec<int> tri;
    mvec<int> nbr;
    void build_adjacency() { nbr = edge_neighbours(tri); }
    /* Finds the triangle containing z (walk from `start`, then a scan); returns barycentrics.
     * A point just outside every triangle (rounding at the rim) gets the nearest triangle. */
    int locate(Vec2 z, int start, double bary[3]) const {
        int nt = (int)tri.size() / 3;
        if (nt == 0) return -1;
        int t = (start >= 0 && start < nt) ? start : 0;
        for (int step = 0; step < nt + 8; step++) {
            int out = -1;
            for (int k = 0; k < 3; k++)
                if (orient(p[tri[3 * t + k]], p[tri[3 * t + nx3(k)]], z) < 0) { out = k; break; }
            if (out < 0) {
                barycentric(t, z, bary);
                return t;
            }
            int u = nbr[3 * t + out];
            if (u < 0) break;
            t = u;
        }
        int best = -1;
        double best_min = -1e300;
        for (int u = 0; u < nt; u++) {
            double b[3];
            barycentric(u, z, b);
            double m = std::min(b[0], std::min(b[1], b[2]));
            if (m > best_min) { best_min = m; best = u; }
            if (m >= 0) break;
        }
        barycentric(best, z, bary);
        if (best_min < 0) {
            for (int k = 0; k < 3; k++) bary[k] = std::max(0.0, bary[k]);
            double s = bary[0] + bary[1] + bary[2];
            for (int k = 0; k < 3; k++) bary[k] /= s;
        }
        return best;
    }
    void barycentric(int t, Vec2 z, double b[3]) const {
        Vec2 a = p[tri[3 * t]], bb = p[tri[3 * t + 1]], c = p[tri[3 * t + 2]];
        double d = cross(bb - a, c - a);
        b[1] = cross(z - a, c - a) / d;
        b[2] = cross(bb - a, z - a) / d;
        b[0] = 1.0 - b[1] - b[2];
    }
};

/* Solves the non-symmetric A X = B (two interleaved columns) by Jacobi-preconditioned BiCGSTAB,
 * each column with its own scalars; a column stops at its tolerance or on a breakdown. */
bool bicgstab2(const Csr &A, const mvec<double> &B, mvec<double> &X, double tol, int max_it, SolveStats &st) {
    int n = A.n;
    if (n == 0) return true;
    size_t N = 2 * (size_t)n;
    mvec<double> r(N), r0(N), p(N, 0.0), v(N, 0.0), s(N), t(N), y(N), z(N);
    auto spmv = [&](const mvec<double> &in, mvec<double> &out) {
        for (int i = 0; i < n; i++) {
            double sx = A.diag[i] * in[2 * i], sy = A.diag[i] * in[2 * i + 1];
            for (int k = A.row[i]; k < A.row[i + 1]; k++) {
                sx += A.val[k] * in[2 * A.col[k]];
                sy += A.val[k] * in[2 * A.col[k] + 1];
            }
            out[2 * i] = sx;
            out[2 * i + 1] = sy;
        }
    };
    auto dot2 = [&](const mvec<double> &a, const mvec<double> &b, double out[2]) {
        out[0] = out[1] = 0;
        for (size_t i = 0; i < N; i++) out[i & 1] += a[i] * b[i];
    };
    spmv(X, t);
    double bn[2];
    for (size_t i = 0; i < N; i++) r[i] = B[i] - t[i];
    dot2(B, B, bn);
    for (double &b : bn) b = b > 0 ? std::sqrt(b) : 1.0;
    r0 = r;
    double rho[2] = {1, 1}, alpha[2] = {1, 1}, omega[2] = {1, 1}, res[2] = {0, 0};
    bool done[2] = {false, false};
    int it = 0;
    for (; it < max_it; it++) {
        double rr[2];
        dot2(r, r, rr);
        for (int c = 0; c < 2; c++) {
            res[c] = std::sqrt(rr[c]) / bn[c];
            if (res[c] <= tol) done[c] = true;
        }
        if (done[0] && done[1]) break;
        double rn[2], beta[2];
        dot2(r0, r, rn);
        for (int c = 0; c < 2; c++) {
            if (!done[c] && (rn[c] == 0 || omega[c] == 0 || !std::isfinite(rn[c]))) done[c] = true; /* breakdown */
            beta[c] = done[c] ? 0.0 : (rn[c] / rho[c]) * (alpha[c] / omega[c]);
            rho[c] = rn[c];
        }
        for (size_t i = 0; i < N; i++)
            if (!done[i & 1]) p[i] = r[i] + beta[i & 1] * (p[i] - omega[i & 1] * v[i]);
        for (int i = 0; i < n; i++) { y[2 * i] = p[2 * i] / A.diag[i]; y[2 * i + 1] = p[2 * i + 1] / A.diag[i]; }
        spmv(y, v);
        double rv[2];
        dot2(r0, v, rv);
        for (int c = 0; c < 2; c++) alpha[c] = done[c] || rv[c] == 0 ? 0.0 : rho[c] / rv[c];
        for (size_t i = 0; i < N; i++) s[i] = r[i] - alpha[i & 1] * v[i];
        for (int i = 0; i < n; i++) { z[2 * i] = s[2 * i] / A.diag[i]; z[2 * i + 1] = s[2 * i + 1] / A.diag[i]; }
        spmv(z, t);
        double ts[2], tt[2];
        dot2(t, s, ts);
        dot2(t, t, tt);
        for (int c = 0; c < 2; c++) omega[c] = done[c] || tt[c] == 0 ? 0.0 : ts[c] / tt[c];
        for (size_t i = 0; i < N; i++) {
            if (done[i & 1]) continue;
            X[i] += alpha[i & 1] * y[i] + omega[i & 1] * z[i];
            r[i] = s[i] - omega[i & 1] * t[i];
        }
    }
    /* the true residual, not the recurrence's */
    spmv(X, t);
    double rr[2] = {0, 0};
    for (size_t i = 0; i < N; i++) rr[i & 1] += (B[i] - t[i]) * (B[i] - t[i]);
    for (int c = 0; c < 2; c++) res[c] = std::sqrt(rr[c]) / bn[c];
    st.iterations += it;
    st.residual = std::max(st.residual, std::max(res[0], res[1]));
    return res[0] <= 100 * tol && res[1] <= 100 * tol;
}

/* The harmonic map's system with Floater's mean-value weights: row i holds
 * w_ij = (tan(a/2) + tan(b/2)) / |x_j - x_i| for the angles a, b at x_i beside edge ij. The rows
 * are not symmetric, so BiCGSTAB solves them. idx: unknown number of each free vertex. */
bool harmonic_mean_value(const LocalMesh &m, const mvec<int> &idx, int n, mvec<Vec2> &pos, double tol, SolveStats &st) {
    int nt = (int)m.tri.size() / 3;
    st.mean_value_solves++;
    const double t_assembly = now_ms();
    mvec<std::pair<uint64_t, double>> w; /* (row vertex, column vertex) -> weight */
    w.reserve(6 * (size_t)nt);
    for (int t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) {
            int a = m.tri[3 * t + k], b = m.tri[3 * t + nx3(k)], c = m.tri[3 * t + pv3(k)];
            if (idx[a] < 0) continue;
            Vec2 u = m.p[b] - m.p[a], v = m.p[c] - m.p[a];
            double lu = norm(u), lv = norm(v);
            if (!(lu > 0) || !(lv > 0)) continue;
            double den = lu * lv + dot(u, v);
            double half_tan = den > 0 ? std::fabs(cross(u, v)) / den : 1e8; /* tan of half the angle at a */
            half_tan = std::min(half_tan, 1e8);
            w.push_back({(uint64_t)(uint32_t)a << 32 | (uint32_t)b, half_tan / lu});
            w.push_back({(uint64_t)(uint32_t)a << 32 | (uint32_t)c, half_tan / lv});
        }
    std::sort(w.begin(), w.end(), [](const std::pair<uint64_t, double> &x, const std::pair<uint64_t, double> &y) {
        return x.first < y.first;
    });
    mvec<std::pair<uint64_t, double>> we;
    for (auto &e : w) {
        if (!we.empty() && we.back().first == e.first) we.back().second += e.second;
        else we.push_back(e);
    }
    release(w);
    Csr A;
    A.n = n;
    A.row.assign(n + 1, 0);
    A.diag.assign(n, 0.0);
    for (auto &e : we) {
        int a = (int)(e.first >> 32), b = (int)(e.first & 0xffffffffu);
        if (idx[b] >= 0) A.row[idx[a] + 1]++;
    }
    for (int i = 0; i < n; i++) A.row[i + 1] += A.row[i];
    A.col.assign(A.row[n], 0);
    A.val.assign(A.row[n], 0.0);
    mvec<int> fill(A.row.begin(), A.row.end() - 1);
    mvec<double> B(2 * (size_t)n, 0.0), X(2 * (size_t)n, 0.0);
    for (auto &e : we) {
        int a = (int)(e.first >> 32), b = (int)(e.first & 0xffffffffu);
        int ia = idx[a], ib = idx[b];
        A.diag[ia] += e.second;
        if (ib >= 0) {
            A.col[fill[ia]] = ib;
            A.val[fill[ia]++] = -e.second;
        } else {
            B[2 * ia] += e.second * pos[b].x;
            B[2 * ia + 1] += e.second * pos[b].y;
        }
    }
    for (int i = 0; i < n; i++)
        if (!(A.diag[i] > 0)) A.diag[i] = 1.0; /* an isolated unknown (no triangle): keep it where it is */
    release(we);
    release(fill);
    st.ms_assembly += now_ms() - t_assembly;
    Vec2 avg = {0, 0};
    int nb = 0;
    for (size_t v = 0; v < m.p.size(); v++)
        if (idx[v] < 0) { avg = avg + pos[v]; nb++; }
    if (nb) avg = (1.0 / nb) * avg;
    for (int i = 0; i < n; i++) { X[2 * i] = avg.x; X[2 * i + 1] = avg.y; }
    bool ok = bicgstab2(A, B, X, tol, 20 * n + 200, st);
    for (size_t v = 0; v < m.p.size(); v++)
        if (idx[v] >= 0) pos[v] = {X[2 * idx[v]], X[2 * idx[v] + 1]};
    return ok;
}

/* Harmonic map of a patch mesh with its boundary vertices fixed: cotangent weights (clamped
 * to a small positive floor so Tutte's theorem applies), interior solved by cg2. fixed[v] >= 0
 * marks boundary vertex v (its target position is in pos[v] already). */
constexpr int kBigPatchUnknowns = 8192;

bool harmonic(const LocalMesh &m, const mvec<char> &fixed, mvec<Vec2> &pos, double tol, SolveStats &st,
              bool mean_value = false);

/* The half-edges of a triangle list that have no twin, in ascending order, from the key-ordered
 * list of half_edges_by_key: of each run of equal keys the last one when the run is odd (the
 * pairs edge_neighbours makes). */
void border_half_edges(const mvec<int> &tri, const mvec<int> &list, mvec<int> &border) {
    border.clear();
    auto key = [&](int h) { return ukey(tri[(size_t)h], tri[next_half_edge((size_t)h)]); };
    for (size_t i = 0; i < list.size();) {
        size_t j = i + 1;
        const uint64_t k = key(list[i]);
        while (j < list.size() && key(list[j]) == k) j++;
        if ((j - i) % 2 == 1) border.push_back(list[j - 1]);
        i = j;
    }
    std::sort(border.begin(), border.end());
}

/* A coarser mesh of a patch: every fixed vertex and about one free vertex in `ratio` (one per
 * cell of a grid), their CDT inside the patch's rim (its border half-edges, border_half_edges).
 * cv maps its vertices to the patch's. */
bool coarsen(const LocalMesh &m, const mvec<int> &border, const mvec<char> &fixed, int n, double ratio, LocalMesh &C,
             mvec<char> &cfixed, mvec<int> &cv) {
    int nv = (int)m.p.size(), nt = (int)m.tri.size() / 3;
    double area = 0, x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (int t = 0; t < nt; t++)
        area += 0.5 * std::fabs(cross(m.p[m.tri[3 * t + 1]] - m.p[m.tri[3 * t]], m.p[m.tri[3 * t + 2]] - m.p[m.tri[3 * t]]));
    for (const Vec2 &q : m.p) { x0 = std::min(x0, q.x); x1 = std::max(x1, q.x); y0 = std::min(y0, q.y); y1 = std::max(y1, q.y); }
    double h = std::sqrt(ratio * area / n);
    if (!(h > 0) || !std::isfinite(h)) return false;
    long long gx = (long long)((x1 - x0) / h) + 1, gy = (long long)((y1 - y0) / h) + 1;
    if (gx * gy > 4LL * nv + 16) return false; /* a very thin patch: no useful grid */
    mvec<int> cell((size_t)(gx * gy), -1), local(nv, -1);
    cv.clear();
    C.p.clear();
    for (int v = 0; v < nv; v++)
        if (fixed[v]) { local[v] = (int)C.p.size(); C.p.push_back(m.p[v]); cv.push_back(v); }
    for (int v = 0; v < nv; v++) {
        if (fixed[v]) continue;
        long long cx = (long long)((m.p[v].x - x0) / h), cy = (long long)((m.p[v].y - y0) / h);
        int &c = cell[(size_t)(std::min(cy, gy - 1) * gx + std::min(cx, gx - 1))];
        if (c >= 0) continue;
        c = v;
        local[v] = (int)C.p.size();
        C.p.push_back(m.p[v]);
        cv.push_back(v);
    }
    mvec<int> segs;
    segs.reserve(2 * border.size());
    for (int he : border) {
        int a = m.tri[(size_t)he], b = m.tri[next_half_edge((size_t)he)];
        if (local[a] < 0 || local[b] < 0) return false;
        segs.push_back(local[a]);
        segs.push_back(local[b]);
    }
    mvec<char> bounding(segs.size() / 2, 1);
    Cdt cdt;
    CdtSettings cs;
    CdtResult r;
    int nc = (int)C.p.size();
    if (cdt_run(cdt, C.p.data(), nc, segs.data(), (int)segs.size() / 2, bounding.data(), nullptr, 0, cs, r) != MORPH_OK ||
        cdt.num_duplicates > 0 || (int)cdt.P.size() != nc)
        return false;
    cdt.extract(C.tri, nullptr, nullptr, nullptr);
    if (C.tri.empty()) return false;
    C.build_adjacency();
    cfixed.assign(nc, 0);
    for (int i = 0; i < nc; i++) cfixed[i] = fixed[cv[i]];
    return true;
}

/* For each free vertex of m (unknown idx[v] >= 0 of n), the triangle of C containing it and
 * its barycentric weights there, by unknown (tri_of -1 when it is in none). The walk goes from
 * the last triangle found, across the edge facing the most negative weight, and stops where no
 * weight is below -1e-12: floating point is enough for an interpolation (a vertex on an edge
 * may take either side, with the same weights), and a walk that meets the rim or runs long is
 * done again with the exact orientation test. */
void locate_in(const LocalMesh &m, const mvec<int> &idx, int n, const LocalMesh &C, mvec<int> &tri_of, mvec<double> &bary) {
    int nv = (int)m.p.size(), ct = (int)C.tri.size() / 3, t = 0;
    tri_of.assign((size_t)n, -1);
    bary.assign(3 * (size_t)n, 0.0);
    if (ct == 0) return;
    /* The vertices are visited cell by cell of a grid about as fine as C's triangles, along
     * rows that turn at each end, so that each walk starts a triangle or two away (a patch's
     * vertices come in the order refinement made them, which is all over the patch). */
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (const Vec2 &q : C.p) { x0 = std::min(x0, q.x); x1 = std::max(x1, q.x); y0 = std::min(y0, q.y); y1 = std::max(y1, q.y); }
    const int G = std::max(1, std::min(1024, (int)std::sqrt(0.5 * ct)));
    const double sx = G / std::max(x1 - x0, 1e-300), sy = G / std::max(y1 - y0, 1e-300);
    auto cell_of = [&](Vec2 q) {
        double fx = (q.x - x0) * sx, fy = (q.y - y0) * sy;
        int cx = fx >= 0 ? (int)std::min<double>(G - 1, fx) : 0, cy = fy >= 0 ? (int)std::min<double>(G - 1, fy) : 0;
        return cy * G + (cy % 2 ? G - 1 - cx : cx);
    };
    mvec<int> first((size_t)G * G + 1, 0), order;
    for (int v = 0; v < nv; v++)
        if (idx[v] >= 0) first[(size_t)cell_of(m.p[v]) + 1]++;
    for (size_t c = 0; c + 1 < first.size(); c++) first[c + 1] += first[c];
    order.resize((size_t)first.back());
    for (int v = 0; v < nv; v++)
        if (idx[v] >= 0) order[(size_t)first[(size_t)cell_of(m.p[v])]++] = v;
    for (int v : order) {
        Vec2 z = m.p[v];
        double *b = &bary[3 * (size_t)idx[v]];
        bool found = false, exact = false;
        for (int step = 0; step < 64 && !found; step++) {
            C.barycentric(t, z, b);
            int k = b[0] <= b[1] ? (b[0] <= b[2] ? 0 : 2) : (b[1] <= b[2] ? 1 : 2);
            if (b[k] >= -1e-12) found = true;
            else if (C.nbr[3 * (size_t)t + (size_t)nx3(k)] < 0) break;
            else t = C.nbr[3 * (size_t)t + (size_t)nx3(k)];
        }
        for (int step = 0; step < ct + 8 && !found; step++) {
            exact = true;
            int out = -1;
            for (int k = 0; k < 3 && out < 0; k++)
                if (orient(C.p[C.tri[3 * t + k]], C.p[C.tri[3 * t + nx3(k)]], z) < 0) out = k;
            if (out < 0) found = true;
            else if (C.nbr[3 * t + out] < 0) break;
            else t = C.nbr[3 * t + out];
        }
        if (!found) {
            t = 0;
            b[0] = b[1] = b[2] = 0;
            continue;
        }
        tri_of[(size_t)idx[v]] = t;
        if (exact) C.barycentric(t, z, b); /* the fast walk has them already */
    }
}

/* Cotangent weights of m's edges, one per undirected edge (key: low index << 32 | high index,
 * value: half the sum of the cotangents of the opposite angles), sorted by key; *mean_abs is
 * the mean magnitude of the per-triangle terms (the scale for the thresholds below). With
 * `border`, also the mesh's border half-edges (border_half_edges), which coarsen needs: the
 * edges are matched once for both. */
void cot_weights(const LocalMesh &m, mvec<std::pair<uint64_t, double>> &we, double *mean_abs, mvec<int> *border = nullptr) {
    /* half the cotangent of the angle facing half-edge h = 3 t + k */
    auto half_cot = [&](size_t h) {
        size_t t = h / 3;
        int k = (int)(h % 3);
        int a = m.tri[3 * t + k], b = m.tri[3 * t + nx3(k)], c = m.tri[3 * t + pv3(k)];
        Vec2 u = m.p[a] - m.p[c], v = m.p[b] - m.p[c];
        double cr = std::fabs(cross(u, v));
        return 0.5 * (cr > 0 ? dot(u, v) / cr : 0.0);
    };
    mvec<int> list;
    half_edges_by_key(m.tri, list);
    we.clear();
    we.reserve(list.size() / 2 + 64); /* interior edges have two half-edges: growing would touch twice the memory */
    double wsum = 0;
    for (int h : list) {
        uint64_t key = ukey(m.tri[(size_t)h], m.tri[next_half_edge((size_t)h)]);
        double w = half_cot((size_t)h);
        wsum += std::fabs(w);
        if (!we.empty() && we.back().first == key) we.back().second += w;
        else we.push_back({key, w});
    }
    *mean_abs = wsum / std::max<size_t>(1, m.tri.size());
    if (border) border_half_edges(m.tri, list, *border);
}

/* The Laplace system of m's free vertices (idx >= 0, n of them) from edge weights clamped to
 * floor_w: A, and, when B is given, the right-hand sides the fixed neighbours at `pos` make. */
void cot_system(const mvec<std::pair<uint64_t, double>> &we, double floor_w, const mvec<int> &idx, int n, Csr &A,
                mvec<double> *B, const mvec<Vec2> *pos) {
    mvec<int> cnt(n + 1, 0);
    for (auto &e : we) {
        int ia = idx[(int)(e.first >> 32)], ib = idx[(int)(e.first & 0xffffffffu)];
        if (ia >= 0 && ib >= 0) { cnt[ia]++; cnt[ib]++; }
    }
    A.n = n;
    A.row.assign(n + 1, 0);
    for (int i = 0; i < n; i++) A.row[i + 1] = A.row[i] + cnt[i];
    A.col.assign(A.row[n], 0);
    A.val.assign(A.row[n], 0.0);
    A.diag.assign(n, 0.0);
    if (B) B->assign(2 * (size_t)n, 0.0);
    mvec<int> fill(A.row.begin(), A.row.end() - 1);
    for (auto &e : we) {
        int a = (int)(e.first >> 32), b = (int)(e.first & 0xffffffffu);
        double wt = std::max(e.second, floor_w);
        int ia = idx[a], ib = idx[b];
        if (ia >= 0) A.diag[ia] += wt;
        if (ib >= 0) A.diag[ib] += wt;
        if (ia >= 0 && ib >= 0) {
            A.col[fill[ia]] = ib; A.val[fill[ia]++] = -wt;
            A.col[fill[ib]] = ia; A.val[fill[ib]++] = -wt;
        } else if (B && ia >= 0) {
            (*B)[2 * ia] += wt * (*pos)[b].x; (*B)[2 * ia + 1] += wt * (*pos)[b].y;
        } else if (B && ib >= 0) {
            (*B)[2 * ib] += wt * (*pos)[a].x; (*B)[2 * ib + 1] += wt * (*pos)[a].y;
        }
    }
}

/* X at the unknowns of a patch: a coarser mesh's vertex positions cpos, interpolated linearly in
 * the coarse triangles tri_of / bary that locate_in found (an unknown it found in none keeps
 * its X). */
void interpolate_coarse(const mvec<int> &ctri, const mvec<Vec2> &cpos, const mvec<int> &tri_of, const mvec<double> &bary,
                        mvec<double> &X) {
    for (size_t i = 0; i < tri_of.size(); i++) {
        if (tri_of[i] < 0) continue;
        const int *c = &ctri[3 * (size_t)tri_of[i]];
        const double *b = &bary[3 * i];
        Vec2 q = b[0] * cpos[(size_t)c[0]] + b[1] * cpos[(size_t)c[1]] + b[2] * cpos[(size_t)c[2]];
        X[2 * i] = q.x;
        X[2 * i + 1] = q.y;
    }
}

/* The coarse-to-fine start of a big patch's solve (CG from a flat start needs hundreds of
 * iterations at tens of thousands of unknowns, most of them spent on the smoothest error): the
 * same map is solved on a coarser mesh of the patch (coarsen, one free vertex in sixteen) and
 * interpolated linearly at the free vertices; a vertex the walk misses keeps the flat start.
 * The coarse solve starts the same way when it is big itself. */
void coarse_start(const LocalMesh &m, const mvec<char> &fixed, const mvec<Vec2> &pos, const mvec<int> &idx, int n,
                  double tol, SolveStats &st, mvec<double> &X) {
    LocalMesh C;
    mvec<char> cfixed;
    mvec<int> cv, list, border;
    half_edges_by_key(m.tri, list);
    border_half_edges(m.tri, list, border);
    if (!coarsen(m, border, fixed, n, 16.0, C, cfixed, cv)) return;
    int nc = (int)C.p.size();
    mvec<Vec2> cpos(nc, {0, 0});
    for (int i = 0; i < nc; i++)
        if (cfixed[i]) cpos[i] = pos[cv[i]];
    SolveStats cst; /* its residual is a start's, not the answer's: only the work is counted */
    harmonic(C, cfixed, cpos, std::max(tol, 1e-6), cst);
    st.iterations += cst.iterations;
    mvec<int> tri_of;
    mvec<double> bary;
    locate_in(m, idx, n, C, tri_of, bary);
    interpolate_coarse(C.tri, cpos, tri_of, bary, X);
}

/* A geometric multigrid V-cycle as CG's preconditioner for a big patch: levels made by coarsen
 * (one free vertex in sixteen each) down to a few hundred unknowns, each with its rediscretised
 * cotangent matrix; linear interpolation from the next level (its transpose restricts);
 * symmetric over-relaxed Gauss-Seidel smoothing (forward going down, backward coming up, so the
 * cycle is a symmetric operator); the coarsest level solved by a dense Cholesky factor. CG
 * starts from the map solved on the first coarse mesh (start). */
struct Multigrid : Preconditioner {
    struct Level {
        Csr own;
        const Csr *A = nullptr; /* the patch's own matrix at level 0, `own` below */
        /* Interpolation from the next level: unknown i lies in triangle at[i] of the next
         * level's mesh (ctri; -1: in none, no correction) at barycentric weights w[3 i ..];
         * a corner's unknown there is cidx of it (-1 where fixed: its correction is zero).
         * Restriction is the transpose, a scatter. Nothing else is stored per unknown: at a
         * fresh process's pages, every byte here costs more than the cycle's indirection. */
        mvec<int> at;
        mvec<double> w;
        mvec<int> ctri, cidx;
    };
    mvec<Level> lv;
    mvec<double> chol; /* coarsest: dense lower factor, row-major */
    int nc = 0;
    mutable mvec<mvec<double>> b, x, r;
    /* the start: the first coarse mesh's own right-hand side (its fixed vertices at their
     * places, start_fixed); where each unknown of the patch lies in that mesh is level 0's */
    mvec<double> start_b;
    mvec<Vec2> start_fixed;

    bool build(const LocalMesh &m0, const mvec<int> &border0, const mvec<char> &fixed0, const mvec<int> &idx0, int n0,
               const Csr &A0, const mvec<Vec2> &pos0) {
        lv.clear();
        lv.push_back(Level());
        lv[0].A = &A0;
        /* the level being coarsened: the patch itself first (read in place), then the last
         * coarse mesh made */
        const LocalMesh *cur = &m0;
        const mvec<char> *cfix = &fixed0;
        const mvec<int> *cidx = &idx0;
        mvec<int> border = border0;
        LocalMesh held;
        mvec<char> held_fixed;
        mvec<int> held_idx;
        int n = n0;
        while (n > 400 && lv.size() < 10) {
            LocalMesh C;
            mvec<char> f2;
            mvec<int> cv;
            if (!coarsen(*cur, border, *cfix, n, 16.0, C, f2, cv)) return false;
            mvec<int> idx2(C.p.size(), -1);
            int n2 = 0;
            for (size_t i = 0; i < C.p.size(); i++)
                if (!f2[i]) idx2[i] = n2++;
            if (n2 == 0 || n2 > n / 2) return false;
            {
                Level &L = lv.back();
                locate_in(*cur, *cidx, n, C, L.at, L.w);
                L.ctri = C.tri;
                L.cidx = idx2;
            }
            lv.push_back(Level());
            mvec<std::pair<uint64_t, double>> we;
            double mean_abs;
            cot_weights(C, we, &mean_abs, &border);
            if (lv.size() == 2) {
                start_fixed.assign(C.p.size(), {0, 0});
                for (size_t i = 0; i < C.p.size(); i++)
                    if (f2[i]) start_fixed[i] = pos0[cv[i]];
                cot_system(we, 1e-8 * mean_abs, idx2, n2, lv.back().own, &start_b, &start_fixed);
            } else {
                cot_system(we, 1e-8 * mean_abs, idx2, n2, lv.back().own, nullptr, nullptr);
            }
            held = std::move(C);
            held_fixed = std::move(f2);
            held_idx = std::move(idx2);
            cur = &held;
            cfix = &held_fixed;
            cidx = &held_idx;
            n = n2;
        }
        if (lv.size() < 2 || n > 400) return false;
        for (size_t l = 1; l < lv.size(); l++) lv[l].A = &lv[l].own;
        /* dense Cholesky of the coarsest matrix */
        const Csr &A = *lv.back().A;
        nc = n;
        chol.assign((size_t)n * n, 0.0);
        for (int i = 0; i < n; i++) {
            chol[(size_t)i * n + i] = A.diag[i];
            for (int q = A.row[i]; q < A.row[i + 1]; q++) chol[(size_t)i * n + A.col[q]] += A.val[q];
        }
        for (int j = 0; j < n; j++) {
            double d = chol[(size_t)j * n + j];
            for (int k = 0; k < j; k++) d -= chol[(size_t)j * n + k] * chol[(size_t)j * n + k];
            if (!(d > 0)) return false;
            d = std::sqrt(d);
            chol[(size_t)j * n + j] = d;
            for (int i = j + 1; i < n; i++) {
                double s = chol[(size_t)i * n + j];
                for (int k = 0; k < j; k++) s -= chol[(size_t)i * n + k] * chol[(size_t)j * n + k];
                chol[(size_t)i * n + j] = s / d;
            }
        }
        size_t nl = lv.size();
        b.assign(nl, mvec<double>());
        x.assign(nl, mvec<double>());
        r.assign(nl, mvec<double>());
        for (size_t l = 0; l < nl; l++) {
            if (l > 0) { /* level 0 works in CG's own vectors */
                b[l].assign(2 * (size_t)lv[l].A->n, 0.0);
                x[l].assign(2 * (size_t)lv[l].A->n, 0.0);
            }
            r[l].assign(2 * (size_t)lv[l].A->n, 0.0);
        }
        return true;
    }

    /* The smoother's over-relaxation and its sweeps before and after the coarse correction,
     * measured on the bench's 10k- and 100k-unknown loop interiors: plain Gauss-Seidel (1.0)
     * with two sweeps took 15 iterations, 1.4 took 12 (1.7: 15 again); with the coarse start,
     * three sweeps take 6 and 5 iterations (two: 9 and 8; four: 5 and 5, slower), and 1.4 stays
     * the fastest factor (1.2: 7 and 6). The same factor forward going down and backward coming
     * up keeps the cycle symmetric, as CG needs. */
    static constexpr double kSmootherOmega = 1.4;
    static constexpr int kSweeps = 3;

    /* One over-relaxed Gauss-Seidel sweep. A sweep is a chain: each row reads the rows just
     * solved. So the neighbour sum runs in two accumulators (half the additions in a row), and
     * the row ends in a multiply by the reciprocal diagonal, whose division does not wait for
     * the chain. */
    static void gauss_seidel(const Csr &A, const double *b, double *x, bool forward) {
        const int n = A.n;
        const int *row = A.row.data(), *col = A.col.data();
        const double *val = A.val.data(), *diag = A.diag.data();
        const D2 omega = d2_set(kSmootherOmega);
        for (int s = 0; s < n; s++) {
            const int i = forward ? s : n - 1 - s;
            const double inv = 1.0 / diag[i];
            D2 a0 = d2_zero(), a1 = d2_zero(); /* two sums, so the additions do not wait on each other */
            int q = row[i];
            const int e = row[i + 1];
            for (; q + 1 < e; q += 2) {
                a0 = a0 + d2_set(val[q]) * d2_load(x + 2 * (size_t)col[q]);
                a1 = a1 + d2_set(val[q + 1]) * d2_load(x + 2 * (size_t)col[q + 1]);
            }
            if (q < e) a0 = a0 + d2_set(val[q]) * d2_load(x + 2 * (size_t)col[q]);
            const D2 xi = d2_load(x + 2 * (size_t)i);
            d2_store(x + 2 * (size_t)i, xi + omega * ((d2_load(b + 2 * (size_t)i) - (a0 + a1)) * d2_set(inv) - xi));
        }
    }

    /* xx = the cycle's approximation of A_l^-1 bb (2 n_l values each) */
    void cycle(size_t l, const double *bb, double *xx) const {
        std::fill(xx, xx + 2 * (size_t)lv[l].A->n, 0.0);
        if (l + 1 == lv.size()) {
            int n = nc;
            for (int c = 0; c < 2; c++) {
                for (int i = 0; i < n; i++) {
                    double s = bb[2 * i + c];
                    for (int k = 0; k < i; k++) s -= chol[(size_t)i * n + k] * xx[2 * k + c];
                    xx[2 * i + c] = s / chol[(size_t)i * n + i];
                }
                for (int i = n - 1; i >= 0; i--) {
                    double s = xx[2 * i + c];
                    for (int k = i + 1; k < n; k++) s -= chol[(size_t)k * n + i] * xx[2 * k + c];
                    xx[2 * i + c] = s / chol[(size_t)i * n + i];
                }
            }
            return;
        }
        const Level &L = lv[l];
        const Csr &A = *L.A;
        int n = A.n;
        for (int q = 0; q < kSweeps; q++) gauss_seidel(A, bb, xx, true);
        /* the residual, restricted */
        double *rr = r[l].data(), *bc = b[l + 1].data();
        csr_mul2(A, xx, rr, bb);
        const int *at = L.at.data(), *ctri = L.ctri.data(), *cidx = L.cidx.data();
        const double *w = L.w.data();
        std::fill(bc, bc + 2 * (size_t)lv[l + 1].A->n, 0.0);
        for (int i = 0; i < n; i++) {
            if (at[i] < 0) continue;
            const int *c = ctri + 3 * (size_t)at[i];
            const D2 ri = d2_load(rr + 2 * (size_t)i);
            for (int k = 0; k < 3; k++) {
                const int u = cidx[c[k]];
                if (u >= 0) d2_store(bc + 2 * (size_t)u, d2_load(bc + 2 * (size_t)u) + d2_set(w[3 * (size_t)i + k]) * ri);
            }
        }
        const double *xc = x[l + 1].data();
        cycle(l + 1, bc, x[l + 1].data());
        for (int i = 0; i < n; i++) {
            if (at[i] < 0) continue;
            const int *c = ctri + 3 * (size_t)at[i];
            D2 add = d2_zero();
            for (int k = 0; k < 3; k++) {
                const int u = cidx[c[k]];
                if (u >= 0) add = add + d2_set(w[3 * (size_t)i + k]) * d2_load(xc + 2 * (size_t)u);
            }
            d2_store(xx + 2 * (size_t)i, d2_load(xx + 2 * (size_t)i) + add);
        }
        for (int q = 0; q < kSweeps; q++) gauss_seidel(A, bb, xx, false);
    }

    void apply(const mvec<double> &rin, mvec<double> &zout) const override {
        zout.resize(rin.size());
        cycle(0, rin.data(), zout.data());
    }

    /* CG's start for the patch's unknowns: the map solved on the first coarse mesh,
     * by eight cycles from there, and interpolated linearly (an unknown outside that mesh keeps
     * X). It takes the smooth part of the error away before the first iteration: with two
     * sweeps a side, 12 -> 9 iterations on the bench's 10k loop interior and 12 -> 8 at 100k
     * (two cycles here: 11 and 10; sixteen: no faster). */
    void start(mvec<double> &X) {
        if (lv.size() < 2 || start_b.empty()) return;
        const Csr &A1 = *lv[1].A;
        size_t n1 = 2 * (size_t)A1.n;
        mvec<double> x1(n1), z(n1), res(n1);
        cycle(1, start_b.data(), x1.data());
        for (int k = 1; k < 8; k++) {
            csr_mul2(A1, x1, res);
            for (size_t i = 0; i < n1; i++) res[i] = start_b[i] - res[i];
            cycle(1, res.data(), z.data());
            for (size_t i = 0; i < n1; i++) x1[i] += z[i];
        }
        mvec<Vec2> cpos(start_fixed);
        const Level &L0 = lv[0];
        for (size_t c = 0; c < cpos.size(); c++)
            if (L0.cidx[c] >= 0) cpos[c] = {x1[2 * (size_t)L0.cidx[c]], x1[2 * (size_t)L0.cidx[c] + 1]};
        interpolate_coarse(L0.ctri, cpos, L0.at, L0.w, X);
    }
};

bool harmonic(const LocalMesh &m, const mvec<char> &fixed, mvec<Vec2> &pos, double tol, SolveStats &st,
              bool mean_value) {
    int nv = (int)m.p.size();
    mvec<int> idx(nv, -1);
    int n = 0;
    for (int v = 0; v < nv; v++)
        if (!fixed[v]) idx[v] = n++;
    if (n == 0) return true;
    const double t_assembly = now_ms();
    mvec<std::pair<uint64_t, double>> we;
    double scale;
    mvec<int> border;
    cot_weights(m, we, &scale, n >= kBigPatchUnknowns ? &border : nullptr);
    /* a negative cotangent weight on an edge that moves means the mesh is not Delaunay there:
     * the patch then takes mean-value weights, positive on any mesh (a cocircular pair of
     * triangles sums to zero, which rounding may leave a hair below) */
    for (const auto &e : we) {
        int a = (int)(e.first >> 32), b = (int)(e.first & 0xffffffffu);
        if (e.second < -1e-9 * scale && (idx[a] >= 0 || idx[b] >= 0)) mean_value = true;
    }
    if (mean_value) {
        st.ms_assembly += now_ms() - t_assembly;
        return harmonic_mean_value(m, idx, n, pos, tol, st);
    }
    Csr A;
    mvec<double> B;
    cot_system(we, 1e-8 * scale, idx, n, A, &B, &pos);
    release(we); /* its pages serve the solve's arrays (fresh pages are most of a fresh process's solve) */
    mvec<double> X(2 * (size_t)n, 0.0);
    st.ms_assembly += now_ms() - t_assembly;
    /* start from the boundary average: cheap and inside the convex target */
    Vec2 avg = {0, 0};
    int nb = 0;
    for (int v = 0; v < nv; v++)
        if (fixed[v]) { avg = avg + pos[v]; nb++; }
    if (nb) avg = (1.0 / nb) * avg;
    auto flat_start = [&] {
        for (int i = 0; i < n; i++) { X[2 * i] = avg.x; X[2 * i + 1] = avg.y; }
    };
    flat_start();
    /* a big patch: CG preconditioned by a multigrid cycle, from the cycle's coarse start (5 or
     * 6 iterations where IC(0) needs hundreds); when the hierarchy cannot be built or CG does
     * not converge with it, IC(0) from the coarse start */
    bool ok = false, solved = false;
    if (n >= kBigPatchUnknowns) {
        Multigrid mg;
        if (mg.build(m, border, fixed, idx, n, A, pos)) {
            mg.start(X);
            SolveStats ms;
            ok = cg2(A, B, X, tol, 200, ms, &mg);
            st.iterations += ms.iterations;
            if (ok) {
                st.residual = std::max(st.residual, ms.residual);
                solved = true;
            } else {
                flat_start();
            }
        }
        if (!solved) coarse_start(m, fixed, pos, idx, n, tol, st, X);
    }
    if (!solved) ok = cg2(A, B, X, tol, 20 * n + 200, st);
    for (int v = 0; v < nv; v++)
        if (idx[v] >= 0) pos[v] = {X[2 * idx[v]], X[2 * idx[v] + 1]};
    return ok;
}

} /* namespace */

/* ============================================================================================
 * [SECTION] CORRESPONDENCE
 * Job: from sampled constraints to the coarse mesh (CDT of the source samples, connectivity
 * copied to the target, fold-overs found exactly and repaired), then to the dense source mesh
 * (one global refined CDT with every coarse edge as a constraint, so seams are split once and
 * shared) and its patches, and to the target patch meshes built on the mapped seam points.
 * Invariants: after L1 and L2 every coarse triangle outside polygon patches has orient > 0 on
 * both sides, or the build goes on only to hand it to L3's untangler (which must leave no fold,
 * or the build fails); a dense seam vertex has exactly one target position (linear along its
 * coarse edge) until the untangler, which never moves one on a feature; a target patch's
 * boundary is exactly its source patch's seam vertices, mapped.
 * ========================================================================================== */

/* Point location over a triangle mesh: a uniform grid of triangle buckets. Immutable once built. */
struct TriGrid {
    double x0 = 0, y0 = 0, inv = 1;
    int nx = 0, ny = 0;
    mvec<int> start, items;
};

namespace {
struct RigidSetup; /* [SECTION] PATHS */
}

struct morph_map {
    HookState hook;
    morph_map_info info;
    /* coarse */
    mvec<Vec2> cs, cd;
    mvec<int> ctri, cpatch;
    /* dense, per side: positions, triangles, image on the other side, patch. When the target
     * mesh is the source mesh carried by the map, vertex for vertex and triangle for triangle
     * (every patch mapped straight onto its target, the usual case in the direct mode), the
     * target side's arrays stay empty and the side_* accessors give the source's instead:
     * its positions are the source's images and its images the source positions. */
    mvec<Vec2> xy[2], mapped[2];
    mvec<int> tri[2], patch[2];
    bool target_is_image = false;
    const mvec<Vec2> &side_xy(int s) const { return s == 1 && target_is_image ? mapped[0] : xy[s]; }
    const mvec<Vec2> &side_mapped(int s) const { return s == 1 && target_is_image ? xy[0] : mapped[s]; }
    const mvec<int> &side_tri(int s) const { return s == 1 && target_is_image ? tri[0] : tri[s]; }
    const mvec<int> &side_patch(int s) const { return s == 1 && target_is_image ? patch[0] : patch[s]; }
    mvec<int> outline;           /* source dense boundary edges: (a, b, triangle) triples, interior on the left */
    /* what a frame rasterises (make_render_triangles), over the source side's dense vertices:
     * empty when that is the dense mesh itself; render_owner gives, per outline edge, the frame
     * triangle beside it */
    mvec<int> render_tri, render_owner;
    /* point location per side, built by the first point query of the side (map_grid): a build
     * does not need it, and it is a quarter of a queried map's memory */
    mutable TriGrid grid[2];
    mutable std::atomic<bool> grid_built[2] = {{false}, {false}};
    mutable std::mutex grid_lock; /* one grid built at a time, through the map's allocator */
    double spacing;
    /* the rigid path's set-up ([SECTION] PATHS), built by the first rigid query (rigid_setup) */
    mutable RigidSetup *rigid = nullptr;
    mutable std::atomic<bool> rigid_built{false};
    mutable std::mutex rigid_lock;
    ~morph_map();
};

namespace {

void grid_build(TriGrid &g, const mvec<Vec2> &p, const mvec<int> &tri) {
    int nt = (int)tri.size() / 3;
    double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
    for (auto &q : p) {
        minx = std::min(minx, q.x); maxx = std::max(maxx, q.x);
        miny = std::min(miny, q.y); maxy = std::max(maxy, q.y);
    }
    if (nt == 0) { g.nx = g.ny = 0; return; }
    double w = std::max(maxx - minx, 1e-12), h = std::max(maxy - miny, 1e-12);
    /* a cell per four triangles: against a cell per two, a map holds 10 bytes less per dense
     * vertex (108 against 118) and a point query takes 1.2x as long (measured at 10k) */
    double cells = std::max(1.0, nt / 4.0);
    double cell = std::sqrt(w * h / cells);
    if (!(cell > 0)) cell = std::max(w, h);
    g.nx = std::max(1, std::min(4096, (int)(w / cell) + 1));
    g.ny = std::max(1, std::min(4096, (int)(h / cell) + 1));
    g.inv = 1.0 / std::max(w / g.nx, h / g.ny);
    g.inv = std::min(g.nx / w, g.ny / h);
    g.x0 = minx;
    g.y0 = miny;
    mvec<int> cnt((size_t)g.nx * g.ny + 1, 0);
    /* each vertex's cell once, packed i | j << 16 (both below 4096): a triangle's cells are then
     * the box of its corners' cells, since the cell of a coordinate is monotone in it */
    mvec<uint32_t> vcell(p.size());
    for (size_t v = 0; v < p.size(); v++) {
        uint32_t i = (uint32_t)std::max(0, std::min(g.nx - 1, (int)((p[v].x - g.x0) * g.inv)));
        uint32_t j = (uint32_t)std::max(0, std::min(g.ny - 1, (int)((p[v].y - g.y0) * g.inv)));
        vcell[v] = i | j << 16;
    }
    auto range = [&](int t, int &i0, int &i1, int &j0, int &j1) {
        uint32_t a = vcell[(size_t)tri[3 * (size_t)t]], b = vcell[(size_t)tri[3 * (size_t)t + 1]], c = vcell[(size_t)tri[3 * (size_t)t + 2]];
        i0 = (int)std::min(a & 0xFFFFu, std::min(b & 0xFFFFu, c & 0xFFFFu));
        i1 = (int)std::max(a & 0xFFFFu, std::max(b & 0xFFFFu, c & 0xFFFFu));
        j0 = (int)std::min(a >> 16, std::min(b >> 16, c >> 16));
        j1 = (int)std::max(a >> 16, std::max(b >> 16, c >> 16));
    };
    for (int t = 0; t < nt; t++) {
        int i0, i1, j0, j1;
        range(t, i0, i1, j0, j1);
        for (int j = j0; j <= j1; j++)
            for (int i = i0; i <= i1; i++) cnt[(size_t)j * g.nx + i + 1]++;
    }
    for (size_t c = 1; c < cnt.size(); c++) cnt[c] += cnt[c - 1];
    g.start = cnt;
    g.items.assign(cnt.back(), 0);
    mvec<int> fill(cnt.begin(), cnt.end() - 1);
    for (int t = 0; t < nt; t++) {
        int i0, i1, j0, j1;
        range(t, i0, i1, j0, j1);
        for (int j = j0; j <= j1; j++)
            for (int i = i0; i <= i1; i++) g.items[fill[(size_t)j * g.nx + i]++] = t;
    }
}

/* Triangle of the mesh containing q (exact), with barycentrics; -1 outside. */
int grid_locate(const TriGrid &g, const mvec<Vec2> &p, const mvec<int> &tri, Vec2 q, double bary[3]) {
    if (g.nx == 0) return -1;
    double fi = (q.x - g.x0) * g.inv, fj = (q.y - g.y0) * g.inv;
    if (!(fi >= -1e-9 && fj >= -1e-9 && fi <= g.nx + 1e-9 && fj <= g.ny + 1e-9)) return -1;
    int i = std::max(0, std::min(g.nx - 1, (int)fi)), j = std::max(0, std::min(g.ny - 1, (int)fj));
    size_t c = (size_t)j * g.nx + i;
    for (int k = g.start[c]; k < g.start[c + 1]; k++) {
        int t = g.items[k];
        Vec2 a = p[tri[3 * t]], b = p[tri[3 * t + 1]], cc = p[tri[3 * t + 2]];
        if (orient(a, b, q) >= 0 && orient(b, cc, q) >= 0 && orient(cc, a, q) >= 0) {
            double d = cross(b - a, cc - a);
            bary[1] = cross(q - a, cc - a) / d;
            bary[2] = cross(b - a, q - a) / d;
            bary[0] = 1 - bary[1] - bary[2];
            return t;
        }
    }
    return -1;
}

/* Side s's point-location grid, built once (whatever the number of threads asking) under the
 * map's allocator; null when that ran out of memory (a later call tries again). A lock and a
 * flag rather than std::call_once: an exception out of call_once hangs or aborts the next
 * call on some platforms' C++ libraries. */
const TriGrid *map_grid(const morph_map *M, int s) {
    if (M->grid_built[s].load(std::memory_order_acquire)) return &M->grid[s];
    std::lock_guard<std::mutex> guard(M->grid_lock);
    if (!M->grid_built[s].load(std::memory_order_relaxed)) {
        AllocScope scope(&M->hook);
        try {
            grid_build(M->grid[s], M->side_xy(s), M->side_tri(s));
        } catch (const std::bad_alloc &) {
            M->grid[s] = TriGrid(); /* nothing half-built stays */
            return nullptr;
        }
        M->grid_built[s].store(true, std::memory_order_release);
    }
    return &M->grid[s];
}

struct BuildOptions {
    double spacing, max_area, min_angle, tol;
    morph_map_mode mode;
    bool no_repair;
    bool mean_value = false; /* every patch with mean-value weights */
    int max_vertices;
    bool smooth = true;       /* the SMOOTHING stage at the end */
    int smooth_iterations = 30;
    double smooth_ms = 0;     /* 0 = no time budget */
};

/* A coarse patch: a triangle, or a polygon (loop interior, repaired region) mapped as one. */
struct CoarsePatch {
    bool polygon = false;
    mvec<int> corners; /* sample ids, counter-clockwise in the source (y up) */
};

struct CoarseEdge {
    int p, q;
    int left = -1, right = -1; /* patches on each side of p->q */
    bool bounding = false;
    bool constrained = false; /* lies on a feature (or outline) */
};

/* The coarse mesh and its patches. */
struct Coarse {
    mvec<int> tri;        /* 3 per coarse triangle, sample ids */
    mvec<int> tri_patch;
    mvec<CoarsePatch> patches;
    mvec<CoarseEdge> edges;
    int inverted_before = 0;
    int fixed_by[5] = {0, 0, 0, 0, 0};
};


/* A coarse target triangle the dense meshes can use: positive, and not so flat that the
 * rounding of its seam points could fold it (area above 1e-9 of its longest edge squared). */
/* Positive (exactly) and not a sliver: its area over its longest edge squared above 1e-9. Three
 * samples of a straight feature are collinear but for rounding, and a triangle of them has an
 * area of 1e-14: mapped onto a real target triangle, its whole area would come from a line. */
bool sound_triangle(Vec2 a, Vec2 b, Vec2 c) {
    if (orient(a, b, c) <= 0) return false;
    double l = std::max(dot(b - a, b - a), std::max(dot(c - b, c - b), dot(a - c, a - c)));
    return 0.5 * cross(b - a, c - a) > 1e-9 * l;
}

/* Triangles of a mesh at positions pos that are folded, flat or slivers (not sound_triangle). */
int count_unsound(const mvec<int> &tri, const mvec<Vec2> &pos) {
    int n = 0;
    for (size_t k = 0; k + 2 < tri.size(); k += 3) n += !sound_triangle(pos[tri[k]], pos[tri[k + 1]], pos[tri[k + 2]]);
    return n;
}

bool target_fine(const Sampled &S, const mvec<int> &tris, int t) {
    return sound_triangle(S.d[tris[3 * t]], S.d[tris[3 * t + 1]], S.d[tris[3 * t + 2]]);
}

/* Inverted or degenerate coarse target triangles (outside polygon patches). */
/* L4: the single move of a target sample that unfolds the most coarse triangles around it.
 * Candidates are the corners of the listed inverted triangles; each is tried mirrored across the
 * line of its opposite edge in an inverted triangle and at the centroid of its neighbours. The
 * count is taken over the triangles at the sample (outside polygon patches), exactly. */
bool suggest_move(const Coarse &C, const Sampled &S, const mvec<int> &inverted, int *sample, Vec2 *where) {
    int nt = (int)C.tri.size() / 3;
    mvec<mvec<int>> around(S.s.size());
    for (int t = 0; t < nt; t++)
        if (!C.patches[C.tri_patch[t]].polygon)
            for (int k = 0; k < 3; k++) around[C.tri[3 * t + k]].push_back(t);
    auto folded_at = [&](int v, Vec2 q) {
        int n = 0;
        for (int t : around[v]) {
            Vec2 p[3];
            for (int k = 0; k < 3; k++) p[k] = C.tri[3 * t + k] == v ? q : S.d[C.tri[3 * t + k]];
            if (orient(p[0], p[1], p[2]) <= 0) n++;
        }
        return n;
    };
    int best_gain = 0;
    double best_move = 0;
    for (size_t i = 0; i < inverted.size() && i < 64; i++)
        for (int k = 0; k < 3; k++) {
            int t = inverted[i], v = C.tri[3 * t + k];
            Vec2 a = S.d[C.tri[3 * t + nx3(k)]], b = S.d[C.tri[3 * t + pv3(k)]], p = S.d[v];
            mvec<Vec2> cand;
            Vec2 e = b - a;
            double l2 = dot(e, e);
            if (l2 > 0) {
                Vec2 foot = a + (dot(p - a, e) / l2) * e;
                cand.push_back(foot + 1.1 * (foot - p)); /* just past the mirror image */
            }
            Vec2 sum = {0, 0};
            int cnt = 0;
            for (int u : around[v])
                for (int j = 0; j < 3; j++)
                    if (C.tri[3 * u + j] != v) { sum = sum + S.d[C.tri[3 * u + j]]; cnt++; }
            if (cnt) cand.push_back((1.0 / cnt) * sum);
            int before = folded_at(v, p);
            for (Vec2 q : cand) {
                if (!std::isfinite(q.x) || !std::isfinite(q.y)) continue;
                int gain = before - folded_at(v, q);
                double move = norm(q - p);
                if (gain > best_gain || (gain == best_gain && gain > 0 && move < best_move)) {
                    best_gain = gain;
                    best_move = move;
                    *sample = v;
                    *where = q;
                }
            }
        }
    return best_gain > 0;
}

/* Entry n of the diagnostic's triangle list (kept only while it has room): coarse triangle t,
 * its samples and their target positions. */
void list_triangle(morph_diagnostic *d, int n, const Coarse &C, const Sampled &S, int t) {
    if (!d || n < 0 || n >= MORPH_DIAG_MAX_TRIANGLES) return;
    d->inverted[n].triangle = t;
    for (int k = 0; k < 3; k++) {
        int v = C.tri[3 * t + k];
        d->inverted[n].samples[k] = v;
        d->inverted[n].xy[2 * k] = S.d[v].x;
        d->inverted[n].xy[2 * k + 1] = S.d[v].y;
    }
}

int count_inverted(const Coarse &C, const Sampled &S, mvec<int> *list) {
    int n = 0;
    for (int t = 0; t < (int)C.tri.size() / 3; t++) {
        if (C.patches[C.tri_patch[t]].polygon) continue;
        if (!target_fine(S, C.tri, t)) {
            n++;
            if (list) list->push_back(t);
        }
    }
    return n;
}

/* Builds the coarse CDT of one side's samples (side 0 source, 1 target, 2 their average). */
morph_status coarse_cdt(const Sampled &S, int side, Cdt &cdt, mvec<int> &segs, mvec<char> &bounding, mvec<int> &seg_owner,
                        CdtResult &r) {
    int ns = (int)S.s.size();
    mvec<Vec2> pts(ns);
    for (int i = 0; i < ns; i++)
        pts[i] = side == 0 ? S.s[i] : (side == 1 ? S.d[i] : 0.5 * (S.s[i] + S.d[i]));
    segs.clear();
    bounding.clear();
    seg_owner.clear();
    for (int c = 0; c < S.nc; c++) {
        int a0 = S.chain_start[c], a1 = S.chain_start[c + 1];
        int m = a1 - a0;
        if (S.kind[c] == MORPH_POINT) continue;
        int nseg = S.closed[c] ? m : m - 1;
        for (int k = 0; k < nseg; k++) {
            segs.push_back(S.chain[a0 + k]);
            segs.push_back(S.chain[a0 + (k + 1) % m]);
            bounding.push_back(kind_bounding(S.kind[c]) ? 1 : 0);
            seg_owner.push_back(c);
        }
    }
    CdtSettings st;
    return cdt_run(cdt, pts.data(), ns, segs.data(), (int)segs.size() / 2, bounding.data(), nullptr, 0, st, r);
}

/* Groups the coarse triangles into patches: each loop's inside (when it holds nothing else) is
 * one polygon patch; every other triangle is its own patch. Then lists the coarse edges. */
/* The boundary cycle of a set of coarse triangles forming a disk with every vertex on its
 * boundary (counter-clockwise in the source); empty if it is not one simple cycle. */
mvec<int> region_cycle(const mvec<int> &tris, const mvec<int> &region) {
    mvec<std::pair<uint64_t, int>> de;
    for (int t : region)
        for (int k = 0; k < 3; k++) de.push_back({ukey(tris[3 * t + k], tris[3 * t + nx3(k)]), 3 * t + k});
    std::sort(de.begin(), de.end());
    mvec<std::pair<int, int>> out; /* boundary edges a -> b */
    for (size_t i = 0; i < de.size();) {
        size_t j = i;
        while (j < de.size() && de[j].first == de[i].first) j++;
        if (j - i == 1) {
            int t = de[i].second / 3, k = de[i].second % 3;
            out.push_back({tris[3 * t + k], tris[3 * t + nx3(k)]});
        }
        i = j;
    }
    std::sort(out.begin(), out.end());
    mvec<int> cyc;
    if (out.empty()) return cyc;
    for (size_t i = 1; i < out.size(); i++)
        if (out[i].first == out[i - 1].first) return cyc; /* a pinch */
    int start = out[0].first, v = start;
    for (size_t n = 0; n <= out.size(); n++) {
        cyc.push_back(v);
        auto it = std::lower_bound(out.begin(), out.end(), std::make_pair(v, -1));
        if (it == out.end() || it->first != v) { cyc.clear(); return cyc; }
        v = it->second;
        if (v == start) break;
    }
    if (cyc.size() != out.size()) cyc.clear();
    return cyc;
}

/* Is the polygon simple (exact tests, O(n^2); regions are small)? */
bool polygon_simple(const mvec<Vec2> &p) {
    size_t n = p.size();
    for (size_t i = 0; i < n; i++)
        for (size_t j = i + 1; j < n; j++) {
            Vec2 a = p[i], b = p[(i + 1) % n], c = p[j], d = p[(j + 1) % n];
            bool adjacent = j == i + 1 || (i == 0 && j == n - 1);
            int r = seg_intersect(a, b, c, d);
            if (!r) continue;
            if (adjacent) {
                /* consecutive edges meet only at their shared vertex (no fold back) */
                Vec2 shared = j == i + 1 ? b : a, x = j == i + 1 ? a : b, y = j == i + 1 ? d : c;
                if (orient(shared, x, y) == 0 && dot(x - shared, y - shared) > 0) return false;
                continue;
            }
            return false;
        }
    return true;
}

void make_patches(const Sampled &S, const mvec<int> &tris, const mvec<int> &con_seg, const mvec<int> &seg_owner,
                  const mvec<char> &bounding, Coarse &C, const mvec<int> *forced = nullptr) {
    int nt = (int)tris.size() / 3;
    C.tri = tris;
    C.tri_patch.assign(nt, -1);
    C.patches.clear();
    if (forced) {
        /* repaired regions become polygon patches */
        int nr = 0;
        for (int t = 0; t < nt; t++) nr = std::max(nr, (*forced)[t] + 1);
        for (int r = 0; r < nr; r++) {
            mvec<int> region;
            for (int t = 0; t < nt; t++)
                if ((*forced)[t] == r) region.push_back(t);
            mvec<int> cyc = region_cycle(tris, region);
            if (cyc.empty()) continue;
            int pid = (int)C.patches.size();
            CoarsePatch P;
            P.polygon = true;
            P.corners = cyc;
            C.patches.push_back(P);
            for (int t : region) C.tri_patch[t] = pid;
        }
    }
    /* adjacency by edge keys */
    mvec<std::pair<uint64_t, int>> ek;
    mvec<int> nb = edge_neighbours(tris, &ek);
    auto find_dir = [&](int a, int b) -> int { /* triangle with directed edge a->b */
        uint64_t key = ukey(a, b);
        auto it = std::lower_bound(ek.begin(), ek.end(), std::make_pair(key, -1));
        for (; it != ek.end() && it->first == key; ++it) {
            int t = it->second / 3, k = it->second % 3;
            if (tris[3 * t + k] == a) return t;
        }
        return -1;
    };
    for (int c = 0; c < S.nc; c++) {
        if (S.kind[c] != MORPH_LOOP && S.kind[c] != MORPH_CIRCLE) continue;
        int a0 = S.chain_start[c], m = S.chain_start[c + 1] - a0;
        mvec<int> ring(S.chain.begin() + a0, S.chain.begin() + a0 + m);
        mvec<Vec2> rp;
        for (int id : ring) rp.push_back(S.s[id]);
        if (signed_area(rp) < 0) std::reverse(ring.begin(), ring.end());
        int t0 = find_dir(ring[0], ring[1]);
        if (t0 < 0 || C.tri_patch[t0] >= 0) continue;
        bool taken = false;
        /* flood inside without crossing constraints; reject if it meets another constraint or vertex */
        mvec<char> on_ring(S.s.size(), 0);
        for (int id : ring) on_ring[id] = 1;
        mvec<int> region, st;
        mvec<char> seen(nt, 0);
        st.push_back(t0);
        seen[t0] = 1;
        bool ok = true;
        while (!st.empty() && ok) {
            int t = st.back();
            st.pop_back();
            region.push_back(t);
            for (int k = 0; k < 3; k++) {
                if (!on_ring[tris[3 * t + k]]) ok = false;
                int sg = con_seg[3 * t + k];
                if (sg >= 0) {
                    if (seg_owner[sg] != c) ok = false;
                    continue;
                }
                int u = nb[3 * t + k];
                if (u < 0) { ok = false; continue; }
                if (!seen[u]) { seen[u] = 1; st.push_back(u); }
            }
        }
        for (int t : region)
            if (C.tri_patch[t] >= 0) taken = true;
        if (!ok || taken || (int)region.size() != m - 2) continue;
        int pid = (int)C.patches.size();
        CoarsePatch P;
        P.polygon = true;
        P.corners = ring;
        C.patches.push_back(P);
        for (int t : region) C.tri_patch[t] = pid;
    }
    for (int t = 0; t < nt; t++)
        if (C.tri_patch[t] < 0) {
            C.tri_patch[t] = (int)C.patches.size();
            CoarsePatch P;
            P.corners = {tris[3 * t], tris[3 * t + 1], tris[3 * t + 2]};
            C.patches.push_back(P);
        }
    /* coarse edges: patch borders */
    C.edges.clear();
    for (size_t i = 0; i < ek.size();) {
        size_t j = i;
        while (j < ek.size() && ek[j].first == ek[i].first) j++;
        int t = ek[i].second / 3, k = ek[i].second % 3;
        int a = tris[3 * t + k], b = tris[3 * t + nx3(k)];
        int pl = C.tri_patch[t], pr = -1;
        if (j - i > 1) pr = C.tri_patch[ek[i + 1].second / 3];
        if (pl != pr) {
            CoarseEdge E;
            E.p = a;
            E.q = b;
            E.left = pl;
            E.right = pr;
            int sg = con_seg[3 * t + k];
            E.bounding = sg >= 0 && bounding[sg];
            E.constrained = sg >= 0;
            C.edges.push_back(E);
        }
        i = j;
    }
}

/* L2: grows a region from each inverted target triangle across unconstrained edges, adding
 * only triangles that share exactly one edge with it and bring a new vertex (so it stays a disk
 * with every vertex on its rim, no feature inside), until its target rim is a simple polygon
 * with the source's orientation and no rim vertex is a branch point (the target angles around
 * it sum to 2 pi). The region is then mapped as one polygon patch, a bijection by the disk maps.
 * Returns the number of inverted triangles absorbed; region ids in `region_of`. */
int grow_polygon_patches(const Sampled &S, const mvec<int> &tris, const mvec<int> &con_seg, const mvec<int> &existing_patch,
                         const mvec<CoarsePatch> &patches, const mvec<char> &in_polygon, mvec<int> &region_of, int max_region) {
    int nt = (int)tris.size() / 3;
    region_of.assign(nt, -1);
    mvec<std::pair<uint64_t, int>> ek;
    mvec<int> nb = edge_neighbours(tris, &ek);
    /* triangles around each vertex, for the branch-point test */
    int nsmp = (int)S.s.size();
    mvec<int> vstart, vlist;
    vertex_triangles(tris, nsmp, vstart, vlist);
    mvec<char> on_outline(nsmp, 0);
    for (int t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++)
            if (nb[3 * t + k] < 0) on_outline[tris[3 * t + k]] = on_outline[tris[3 * t + nx3(k)]] = 1;
    auto inverted = [&](int t) { return !target_fine(S, tris, t); };
    auto angle_at = [&](Vec2 o, Vec2 a, Vec2 b) { /* counter-clockwise angle from a to b around o */
        double x = std::atan2(cross(a - o, b - o), dot(a - o, b - o));
        return x < 0 ? x + 2 * kPi : x;
    };
    int absorbed = 0, nreg = 0;
    mvec<mvec<int>> rims; /* each accepted region's rim, counter-clockwise */
    /* The target angles around v outside the triangles marked in `skip`: a triangle of an
     * accepted region counts as that region's interior angle at v (once), a triangle of a
     * polygon patch (a loop's inside) as that polygon's angle at v (once), a fine triangle as
     * its own angle; an inverted one in no region yet sets `pending` (a gap some later region
     * must fill). False when v is not a corner of the polygon patch it touches. */
    mvec<int> seen_region, seen_patch;
    auto angles_around = [&](int v, const char *skip, double &sum, bool &pending) -> bool {
        Vec2 o = S.d[v];
        seen_region.clear();
        seen_patch.clear();
        for (int q = vstart[v]; q < vstart[v + 1]; q++) {
            int t = vlist[q];
            if (skip && skip[t]) continue;
            if (in_polygon[t]) {
                /* a region that reaches a loop from outside (a long coarse triangle from the
                 * outline to a loop sample, say) is judged with the loop's target angle there */
                int pp = existing_patch[t];
                if (std::find(seen_patch.begin(), seen_patch.end(), pp) != seen_patch.end()) continue;
                seen_patch.push_back(pp);
                const mvec<int> &cyc = patches[pp].corners;
                size_t n = cyc.size(), i = std::find(cyc.begin(), cyc.end(), v) - cyc.begin();
                if (i == n) return false;
                sum += angle_at(o, S.d[cyc[(i + 1) % n]], S.d[cyc[(i + n - 1) % n]]);
                continue;
            }
            int r = region_of[t];
            if (r >= 0) {
                if (std::find(seen_region.begin(), seen_region.end(), r) != seen_region.end()) continue;
                seen_region.push_back(r);
                const mvec<int> &cyc = rims[r];
                size_t n = cyc.size(), i = std::find(cyc.begin(), cyc.end(), v) - cyc.begin();
                if (i == n) return false;
                sum += angle_at(o, S.d[cyc[(i + 1) % n]], S.d[cyc[(i + n - 1) % n]]);
                continue;
            }
            if (inverted(t)) { pending = true; continue; }
            int k = tris[3 * t] == v ? 0 : (tris[3 * t + 1] == v ? 1 : 2);
            sum += angle_at(o, S.d[tris[3 * t + nx3(k)]], S.d[tris[3 * t + pv3(k)]]);
        }
        return true;
    };
    /* a seed refused while a neighbouring fold was pending is tried again once that fold has
     * a region of its own */
    for (int pass = 0, grown = 1; pass < 4 && grown > 0; pass++) {
    grown = 0;
    for (int seed = 0; seed < nt; seed++) {
        if (region_of[seed] >= 0 || in_polygon[seed] || !inverted(seed)) continue;
        mvec<int> R;
        R.push_back(seed);
        mvec<char> inR(nt, 0), vonR(nsmp, 0);
        inR[seed] = 1;
        for (int k = 0; k < 3; k++) vonR[tris[3 * seed + k]] = 1;
        bool accepted = false;
        for (int iter = 0; iter < max_region && !accepted; iter++) {
            mvec<int> cyc = region_cycle(tris, R);
            bool ok = !cyc.empty();
            mvec<Vec2> tp;
            if (ok) {
                for (int v : cyc) tp.push_back(S.d[v]);
                ok = signed_area(tp) > 0 && polygon_simple(tp);
                /* no spikes: the rounding of seam points along an edge could cross the next one */
                for (size_t i = 0; i < cyc.size() && ok; i++) {
                    size_t n = cyc.size();
                    double a = angle_at(tp[i], tp[(i + 1) % n], tp[(i + n - 1) % n]);
                    if (a < 1e-3 || a > 2 * kPi - 1e-3) ok = false;
                }
            }
            if (ok) {
                /* branch points: at an inner rim vertex the target angles must close up to 2 pi */
                for (size_t i = 0; i < cyc.size() && ok; i++) {
                    int v = cyc[i];
                    if (on_outline[v]) continue;
                    Vec2 o = S.d[v], prev = S.d[cyc[(i + cyc.size() - 1) % cyc.size()]], next = S.d[cyc[(i + 1) % cyc.size()]];
                    double sum = angle_at(o, next, prev); /* the polygon's interior angle */
                    bool pending = false;
                    ok = angles_around(v, inR.data(), sum, pending) &&
                         (pending ? sum <= 2 * kPi + 1e-6 : std::fabs(sum - 2 * kPi) <= 1e-6);
                }
            }
            if (ok) { accepted = true; rims.push_back(cyc); break; }
            /* grow: an inverted candidate first, else the first valid one */
            int pick = -1;
            bool pick_inv = false;
            for (int t : R)
                for (int k = 0; k < 3; k++) {
                    int u = nb[3 * t + k];
                    if (u < 0 || inR[u] || in_polygon[u] || region_of[u] >= 0 || con_seg[3 * t + k] >= 0) continue;
                    int shared = 0;
                    for (int j = 0; j < 3; j++) {
                        int w = nb[3 * u + j];
                        if (w >= 0 && inR[w]) shared++;
                    }
                    if (shared != 1) continue;
                    int third = -1;
                    for (int j = 0; j < 3; j++) {
                        int w = nb[3 * u + j];
                        if (w >= 0 && inR[w]) third = tris[3 * u + pv3(j)];
                    }
                    if (third < 0 || vonR[third]) continue;
                    bool inv = inverted(u);
                    if (pick < 0 || (inv && !pick_inv)) { pick = u; pick_inv = inv; }
                }
            if (pick < 0) break;
            R.push_back(pick);
            inR[pick] = 1;
            for (int k = 0; k < 3; k++) vonR[tris[3 * pick + k]] = 1;
        }
        if (!accepted) continue;
        for (int t : R) region_of[t] = nreg;
        nreg++;
        grown++;
    }
    }
    /* A region accepted beside a still-inverted triangle (two folds on either side of a
     * stroke, say) was checked with a gap there; now every region is known, so each inner rim
     * vertex is checked again with all of them, and a region that fails is given up, until
     * none does. */
    for (bool changed = true; changed;) {
        changed = false;
        for (int r = 0; r < nreg; r++) {
            const mvec<int> &cyc = rims[r];
            if (cyc.empty()) continue;
            bool ok = true;
            for (size_t i = 0; i < cyc.size() && ok; i++) {
                int v = cyc[i];
                if (on_outline[v]) continue;
                bool pending = false;
                double sum = 0;
                ok = angles_around(v, nullptr, sum, pending) && (pending || std::fabs(sum - 2 * kPi) <= 1e-6);
            }
            if (ok) continue;
            for (int t = 0; t < nt; t++)
                if (region_of[t] == r) region_of[t] = -1;
            rims[r].clear();
            changed = true;
        }
    }
    /* renumber the surviving regions densely */
    mvec<int> new_id(nreg, -1);
    int kept = 0;
    for (int r = 0; r < nreg; r++)
        if (!rims[r].empty()) new_id[r] = kept++;
    for (int t = 0; t < nt; t++)
        if (region_of[t] >= 0) {
            region_of[t] = new_id[region_of[t]];
            if (inverted(t)) absorbed++;
        }
    return absorbed;
}

/* L1: greedy flips of unconstrained coarse edges that stay valid in the source and reduce
 * the inverted target area. */
int greedy_flips(const Sampled &S, mvec<int> &tris, mvec<int> &con_seg) {
    int nt = (int)tris.size() / 3;
    auto bad_area = [&](int t) {
        double a = cross(S.d[tris[3 * t + 1]] - S.d[tris[3 * t]], S.d[tris[3 * t + 2]] - S.d[tris[3 * t]]);
        int o = orient(S.d[tris[3 * t]], S.d[tris[3 * t + 1]], S.d[tris[3 * t + 2]]);
        return o > 0 ? 0.0 : (std::fabs(a) + 1e-300) + (o == 0 ? 1e-12 : 0.0);
    };
    int flips = 0;
    mvec<char> touched(nt);
    for (int round = 0; round < 8; round++) {
        bool any = false;
        /* the edge list is taken once per round; a triangle flipped in this round waits for
         * the next, so every pair below still shares the edge it was listed with */
        std::fill(touched.begin(), touched.end(), 0);
        mvec<std::pair<uint64_t, int>> ek;
        for (int t = 0; t < nt; t++)
            for (int k = 0; k < 3; k++) ek.push_back({ukey(tris[3 * t + k], tris[3 * t + nx3(k)]), 3 * t + k});
        std::sort(ek.begin(), ek.end());
        for (size_t i = 0; i + 1 < ek.size(); i++) {
            if (ek[i].first != ek[i + 1].first) continue;
            int t = ek[i].second / 3, k = ek[i].second % 3;
            int u = ek[i + 1].second / 3, j = ek[i + 1].second % 3;
            i++;
            if (touched[t] || touched[u]) continue;
            if (con_seg[3 * t + k] >= 0 || con_seg[3 * u + j] >= 0) continue;
            if (bad_area(t) == 0 && bad_area(u) == 0) continue;
            int a = tris[3 * t + k], b = tris[3 * t + nx3(k)], c = tris[3 * t + pv3(k)];
            if (tris[3 * u + j] != b || tris[3 * u + nx3(j)] != a) continue;
            int d = tris[3 * u + pv3(j)];
            /* new triangles (c, a, d), (d, b, c) valid in the source (and no slivers)? */
            if (!sound_triangle(S.s[c], S.s[a], S.s[d]) || !sound_triangle(S.s[d], S.s[b], S.s[c])) continue;
            double before = bad_area(t) + bad_area(u);
            int ot[3] = {tris[3 * t], tris[3 * t + 1], tris[3 * t + 2]}, ou[3] = {tris[3 * u], tris[3 * u + 1], tris[3 * u + 2]};
            tris[3 * t] = c; tris[3 * t + 1] = a; tris[3 * t + 2] = d;
            tris[3 * u] = d; tris[3 * u + 1] = b; tris[3 * u + 2] = c;
            double after = bad_area(t) + bad_area(u);
            if (after < before) {
                flips++;
                any = true;
                touched[t] = touched[u] = 1;
                /* the quad's outer edges keep their constraint marks: c->a and b->c were t's,
                 * a->d and d->b were u's; the new diagonal is free */
                int ca = con_seg[3 * t + pv3(k)], bc = con_seg[3 * t + nx3(k)];
                int ad = con_seg[3 * u + nx3(j)], db = con_seg[3 * u + pv3(j)];
                con_seg[3 * t] = ca; con_seg[3 * t + 1] = ad; con_seg[3 * t + 2] = -1;
                con_seg[3 * u] = db; con_seg[3 * u + 1] = bc; con_seg[3 * u + 2] = -1;
            } else {
                for (int q = 0; q < 3; q++) { tris[3 * t + q] = ot[q]; tris[3 * u + q] = ou[q]; }
            }
        }
        if (!any) break;
    }
    return flips;
}

} /* namespace */

/* ============================================================================================
 * [SECTION] SMOOTHING
 * Job: the build's last stage. The patches' map is fold-free and exact on the features, but
 * it is one map per coarse triangle, creased along the coarse edges. This stage lowers a
 * distortion energy over the whole source dense mesh, the target positions of every vertex
 * that is not locked (locked: the samples and the dense vertices on features) being the
 * unknowns, and never inverts a triangle; and it gives the map's crease and distortion figures.
 * How: the energy is symmetric Dirichlet, sum A_t (|J|^2 + |J^-1|^2) with J scaled by the
 * global area ratio (area weighted, so an affine map is its minimum), plus a guard that makes
 * a triangle count for the mean area, not its own, where its distortion passes twice the
 * start's mean. Each step is a SLIM-like Newton proxy (Rabinovich et al. 2017, its weights made
 * isotropic): the source mesh's stiffness matrix weighted per triangle by the energy's local
 * stiffness, and by the mean area over the triangle's own where it is smaller (so a small
 * triangle is as stiff in the step as a big one: area weighting alone lets a step squeeze a
 * tiny triangle hard), solved by PCG warm-started from the last step and preconditioned by
 * the matrix's IC(0) factor. The step is cut at 0.9 of the largest t before any
 * triangle's det J(t), a quadratic in t, reaches zero (Smith and Schaefer 2015), then
 * backtracked to an Armijo decrease; a trial point is accepted only when every moving
 * triangle is positive by the exact orientation predicate.
 * Invariants: locked vertices never move (features stay exact and linear); every iterate is
 * exactly fold-free, so with the rim locked the map stays a bijection; an affine map (one
 * Jacobian at every free vertex) is the energy's minimum and is left untouched.
 * ========================================================================================== */

namespace {

/* The stage's input: the source dense mesh and the target positions it works on in place. */
struct SmoothInput {
    const mvec<int> &tri;     /* source dense triangles, counter-clockwise (y up) */
    const mvec<Vec2> &src;    /* source positions */
    mvec<Vec2> &dst;          /* target positions of the source vertices: moved in place */
    const mvec<char> &locked; /* per vertex: must not move */
    int max_iterations;
    double max_ms;            /* 0 = no time budget */
};

struct SmoothStats {
    int iterations = 0;
    double ms = 0;
    bool applied = false; /* the target positions were moved */
    int cg_iterations = 0;
};

/* The Jacobian of triangle (p0, p1, p2) -> (q0, q1, q2) as [[a, b], [c, d]], and the source
 * gradients of its barycentric coordinates (g[2k], g[2k+1] for corner k): J = sum q_k g_k^T.
 * With e_k = p_{k+2} - p_{k+1} (the edge opposite corner k), g_k = rot90(e_k) / (2 A). */
struct TriJacobian {
    double g[6];
    double area; /* source area */
    double a, b, c, d;
    void source(Vec2 p0, Vec2 p1, Vec2 p2) {
        double d2 = cross(p1 - p0, p2 - p0), inv = 1.0 / d2;
        area = 0.5 * d2;
        Vec2 e[3] = {p2 - p1, p0 - p2, p1 - p0};
        for (int k = 0; k < 3; k++) {
            g[2 * k] = -e[k].y * inv;
            g[2 * k + 1] = e[k].x * inv;
        }
    }
    void target(Vec2 q0, Vec2 q1, Vec2 q2) {
        a = q0.x * g[0] + q1.x * g[2] + q2.x * g[4];
        b = q0.x * g[1] + q1.x * g[3] + q2.x * g[5];
        c = q0.y * g[0] + q1.y * g[2] + q2.y * g[4];
        d = q0.y * g[1] + q1.y * g[3] + q2.y * g[5];
    }
};

/* Symmetric Dirichlet of a 2x2 Jacobian already scaled by the global area ratio:
 * f = |J|^2 + |J^-1|^2 = F (1 + 1 / D^2), F = |J|_F^2, D = det J; +infinity when D <= 0.
 * With df, its derivative by (a, b, c, d): 2 J (1 + 1/D^2) - 2 F / D^3 cof(J). */
double sym_dirichlet(double a, double b, double c, double d, double *df) {
    double D = a * d - b * c;
    if (!(D > 0)) return std::numeric_limits<double>::infinity();
    double F = a * a + b * b + c * c + d * d;
    double iD2 = 1.0 / (D * D);
    if (df) {
        double s = 2 * (1 + iD2), r = 2 * F * iD2 / D;
        df[0] = s * a - r * d;
        df[1] = s * b + r * c;
        df[2] = s * c + r * b;
        df[3] = s * d - r * a;
    }
    return F * (1 + iD2);
}

/* SLIM's proxy weight for symmetric Dirichlet (Rabinovich et al. 2017), made isotropic: per
 * singular value s of J, w^2 = f'(s) / (2 (s - 1)) = (s + 1)(s^2 + 1) / s^3 (4 at a rotation,
 * large where a triangle is squeezed), averaged over the two. The stage's step solves the
 * Laplacian weighted by it, a Newton-like step that stiffens where the energy is stiff. */
double slim_weight(double a, double b, double c, double d) {
    double E = 0.5 * (a + d), F = 0.5 * (a - d), G = 0.5 * (c + b), H = 0.5 * (c - b);
    double Q = std::sqrt(E * E + H * H), R = std::sqrt(F * F + G * G);
    double s[2] = {Q + R, std::fabs(Q - R)}, w = 0;
    for (double x : s) {
        x = std::max(x, 1e-8);
        w += 0.5 * (x + 1) * (x * x + 1) / (x * x * x);
    }
    return w;
}

/* The optimisation: free vertices numbered 0..n-1 (unknowns 2i, 2i+1 interleaved), the
 * triangles with a free corner (the only ones whose energy varies), the energy's constants. */
struct SmoothProblem {
    const SmoothInput &in;
    mvec<int> free_of;   /* vertex -> unknown, or -1 when locked */
    mvec<int> free_vertex;
    mvec<int> active;    /* triangles with a free corner */
    double inv_scale = 1; /* 1 / sqrt(target area / source area) */
    double mean_area = 0; /* of the active triangles */
    double tau = 1e300;   /* the guard's threshold on a triangle's energy density */
    static constexpr double kGuard = 1.0;

    explicit SmoothProblem(const SmoothInput &s) : in(s) {
        int nv = (int)s.src.size(), nt = (int)s.tri.size() / 3;
        free_of.assign(nv, -1);
        for (int v = 0; v < nv; v++)
            if (!s.locked[v]) { free_of[v] = (int)free_vertex.size(); free_vertex.push_back(v); }
        double as = 0, at = 0, aa = 0;
        for (int t = 0; t < nt; t++) {
            const int *q = &s.tri[3 * (size_t)t];
            double a = 0.5 * cross(s.src[q[1]] - s.src[q[0]], s.src[q[2]] - s.src[q[0]]);
            as += a;
            at += 0.5 * cross(s.dst[q[1]] - s.dst[q[0]], s.dst[q[2]] - s.dst[q[0]]);
            if (free_of[q[0]] >= 0 || free_of[q[1]] >= 0 || free_of[q[2]] >= 0) {
                active.push_back(t);
                aa += a;
            }
        }
        inv_scale = as > 0 && at > 0 ? std::sqrt(as / at) : 1.0;
        mean_area = active.empty() ? 0 : aa / (double)active.size();
    }
    int n() const { return (int)free_vertex.size(); }

    /* The energy at positions pos (+infinity when a moving triangle is not positive, exactly),
     * and its gradient on the unknowns when grad is given (2 n doubles). The guard adds
     * kGuard * mean_area * (f - tau)^2 / tau where a triangle's density f passes tau: zero,
     * with a zero gradient, wherever the map is no worse than tau. */
    double energy(const mvec<Vec2> &pos, double *grad, double *weight = nullptr) const {
        if (grad) std::fill(grad, grad + 2 * (size_t)n(), 0.0);
        double E = 0;
        const double guard_w = kGuard * mean_area;
        for (int t : active) {
            const int *q = &in.tri[3 * (size_t)t];
            Vec2 p0 = pos[q[0]], p1 = pos[q[1]], p2 = pos[q[2]];
            if (orient(p0, p1, p2) <= 0) return std::numeric_limits<double>::infinity();
            TriJacobian T;
            T.source(in.src[q[0]], in.src[q[1]], in.src[q[2]]);
            T.target(p0, p1, p2);
            double df[4];
            double f = sym_dirichlet(T.a * inv_scale, T.b * inv_scale, T.c * inv_scale, T.d * inv_scale, grad ? df : nullptr);
            if (!(f < 1e300)) return std::numeric_limits<double>::infinity();
            double w = T.area;
            E += T.area * f;
            if (f > tau) {
                double over = f - tau;
                E += guard_w * over * over / tau;
                w += guard_w * 2 * over / tau;
            }
            if (weight) weight[t] = w * std::max(1.0, mean_area / T.area) * slim_weight(T.a * inv_scale, T.b * inv_scale, T.c * inv_scale, T.d * inv_scale);
            if (!grad) continue;
            double G[4];
            for (int k = 0; k < 4; k++) G[k] = w * inv_scale * df[k];
            for (int k = 0; k < 3; k++) {
                int i = free_of[q[k]];
                if (i < 0) continue;
                grad[2 * (size_t)i] += G[0] * T.g[2 * k] + G[1] * T.g[2 * k + 1];
                grad[2 * (size_t)i + 1] += G[2] * T.g[2 * k] + G[3] * T.g[2 * k + 1];
            }
        }
        return E;
    }

    /* The largest step t along direction dir (on the unknowns) before a moving triangle's
     * signed area, a quadratic in t, first reaches zero (Smith and Schaefer 2015); +infinity
     * when none ever does. */
    double max_step(const mvec<Vec2> &pos, const mvec<double> &dir) const {
        double tmax = std::numeric_limits<double>::infinity();
        for (int t : active) {
            const int *q = &in.tri[3 * (size_t)t];
            Vec2 d[3];
            for (int k = 0; k < 3; k++) {
                int i = free_of[q[k]];
                d[k] = i < 0 ? Vec2{0, 0} : Vec2{dir[2 * (size_t)i], dir[2 * (size_t)i + 1]};
            }
            Vec2 e1 = pos[q[1]] - pos[q[0]], e2 = pos[q[2]] - pos[q[0]];
            Vec2 f1 = d[1] - d[0], f2 = d[2] - d[0];
            double a = cross(f1, f2), b = cross(e1, f2) + cross(f1, e2), c = cross(e1, e2);
            tmax = std::min(tmax, first_root(a, b, c));
        }
        return tmax;
    }

    /* The smallest positive root of a t^2 + b t + c with c > 0 (+infinity when none), by the
     * cancellation-free pair q / a, c / q. */
    static double first_root(double a, double b, double c) {
        const double inf = std::numeric_limits<double>::infinity();
        double r = inf;
        if (a == 0) return b < 0 ? -c / b : inf;
        double disc = b * b - 4 * a * c;
        if (disc < 0) return inf;
        double qq = -0.5 * (b + (b >= 0 ? std::sqrt(disc) : -std::sqrt(disc)));
        double r1 = qq / a, r2 = qq != 0 ? c / qq : inf;
        if (r1 > 0) r = std::min(r, r1);
        if (r2 > 0) r = std::min(r, r2);
        return r;
    }

    /* Whether the map is affine around every free vertex (one Jacobian on all its triangles,
     * to 1e-12 relative): then every free vertex is at the energy's minimum already. */
    bool already_affine() const {
        mvec<double> J0(4 * (size_t)n(), 0.0);
        mvec<char> seen(n(), 0);
        for (int t : active) {
            const int *q = &in.tri[3 * (size_t)t];
            TriJacobian T;
            T.source(in.src[q[0]], in.src[q[1]], in.src[q[2]]);
            T.target(in.dst[q[0]], in.dst[q[1]], in.dst[q[2]]);
            double J[4] = {T.a, T.b, T.c, T.d};
            double scale = std::fabs(T.a) + std::fabs(T.b) + std::fabs(T.c) + std::fabs(T.d);
            for (int k = 0; k < 3; k++) {
                int i = free_of[q[k]];
                if (i < 0) continue;
                double *R = &J0[4 * (size_t)i];
                if (!seen[i]) { seen[i] = 1; std::copy(J, J + 4, R); continue; }
                for (int m = 0; m < 4; m++)
                    if (!(std::fabs(J[m] - R[m]) <= 1e-12 * scale)) return false;
            }
        }
        return true;
    }
};

/* The stiffness matrix of the source mesh on the free vertices (rows and columns of the
 * unknowns; locked neighbours are fixed, so they only add to the diagonal), weighted per
 * triangle: entry (i, j) is sum over the triangles holding both of w_t A_t g_i . g_j =
 * w_t e_i . e_j / (4 A_t), the Hessian of sum w_t A_t |J|^2 / 2 in each coordinate. Positive
 * definite: every free vertex is joined to the locked rim. The pattern is built once
 * (smooth_pattern, with each active triangle's six off-diagonal slots, -1 where a corner is
 * locked); smooth_fill refills the values for new weights in one pass over the triangles. */
inline int pair_slot(int k, int l) { return 2 * k + (l > k ? l - 1 : l); } /* (k, l), k != l: 0..5 */

void smooth_pattern(const SmoothProblem &P, Csr &K, mvec<int> &slot) {
    const SmoothInput &in = P.in;
    int n = P.n();
    mvec<int> vs, vl;
    vertex_triangles(in.tri, (int)in.src.size(), vs, vl);
    K.n = n;
    K.row.assign((size_t)n + 1, 0);
    K.col.clear();
    mvec<int> cols;
    for (int i = 0; i < n; i++) {
        int v = P.free_vertex[i];
        cols.clear();
        for (int h = vs[v]; h < vs[v + 1]; h++)
            for (int k = 0; k < 3; k++) {
                int j = P.free_of[in.tri[3 * (size_t)vl[h] + k]];
                if (j >= 0 && j != i) cols.push_back(j);
            }
        std::sort(cols.begin(), cols.end());
        cols.erase(std::unique(cols.begin(), cols.end()), cols.end());
        K.col.insert(K.col.end(), cols.begin(), cols.end());
        K.row[(size_t)i + 1] = (int)K.col.size();
    }
    K.val.assign(K.col.size(), 0.0);
    K.diag.assign(n, 0.0);
    slot.assign(6 * P.active.size(), -1);
    for (size_t a = 0; a < P.active.size(); a++) {
        const int *q = &in.tri[3 * (size_t)P.active[a]];
        for (int k = 0; k < 3; k++) {
            int i = P.free_of[q[k]];
            if (i < 0) continue;
            for (int l = 0; l < 3; l++) {
                int j = P.free_of[q[l]];
                if (j < 0 || l == k) continue;
                const int *b = K.col.data() + K.row[i], *e = K.col.data() + K.row[(size_t)i + 1];
                slot[6 * a + pair_slot(k, l)] = (int)(std::lower_bound(b, e, j) - K.col.data());
            }
        }
    }
}

void smooth_fill(const SmoothProblem &P, const mvec<int> &slot, const mvec<double> &weight, Csr &K) {
    const SmoothInput &in = P.in;
    std::fill(K.val.begin(), K.val.end(), 0.0);
    std::fill(K.diag.begin(), K.diag.end(), 0.0);
    for (size_t a = 0; a < P.active.size(); a++) {
        int t = P.active[a];
        const int *q = &in.tri[3 * (size_t)t];
        Vec2 p[3] = {in.src[q[0]], in.src[q[1]], in.src[q[2]]};
        double c = weight[(size_t)t] / (2 * cross(p[1] - p[0], p[2] - p[0]));
        Vec2 e[3] = {p[2] - p[1], p[0] - p[2], p[1] - p[0]};
        for (int k = 0; k < 3; k++) {
            int i = P.free_of[q[k]];
            if (i < 0) continue;
            K.diag[i] += c * dot(e[k], e[k]);
            for (int l = 0; l < 3; l++) {
                int s = l == k ? -1 : slot[6 * a + pair_slot(k, l)];
                if (s >= 0) K.val[s] += c * dot(e[k], e[l]);
            }
        }
    }
}

/* z = M^-1 r by the stiffness matrix's IC(0) factor, or by its diagonal (Jacobi) when the
 * factorisation meets a pivot that is not positive. */
struct SmoothPreconditioner : Preconditioner {
    Ic0 L;
    mvec<double> diag;
    bool ic = false;
    void factor(const Csr &K) {
        ic = ic0_factor(K, L);
        diag = K.diag;
    }
    void apply(const mvec<double> &r, mvec<double> &z) const override {
        if (ic) { ic0_apply(L, r, z); return; }
        for (size_t i = 0; i < diag.size(); i++) {
            z[2 * i] = r[2 * i] / diag[i];
            z[2 * i + 1] = r[2 * i + 1] / diag[i];
        }
    }
};

double dotv(const mvec<double> &a, const mvec<double> &b) {
    double s = 0;
    for (size_t i = 0; i < a.size(); i++) s += a[i] * b[i];
    return s;
}

/* Preconditioned CG on K X = B for two interleaved columns, as cg2 but with its vectors kept
 * from call to call (a build's workspace hands a block freed during the build only to the
 * next build, so arrays allocated per iteration would all be fresh memory); X holds the start. */
struct SmoothPcg {
    mvec<double> r, z, p, q;
    int solve(const Csr &K, const Preconditioner &M, const mvec<double> &B, mvec<double> &X, double tol, int max_it) {
        size_t m = 2 * (size_t)K.n;
        r.resize(m), z.resize(m), p.resize(m), q.resize(m);
        csr_mul2(K, X.data(), r.data(), B.data());
        double bn[2] = {0, 0}, rz[2] = {0, 0}, rr[2];
        for (size_t i = 0; i < m; i++) bn[i & 1] += B[i] * B[i];
        for (double &b : bn) b = b > 0 ? std::sqrt(b) : 1.0;
        M.apply(r, z);
        p = z;
        for (size_t i = 0; i < m; i++) rz[i & 1] += r[i] * z[i];
        int it = 0;
        for (; it < max_it; it++) {
            rr[0] = rr[1] = 0;
            for (size_t i = 0; i < m; i++) rr[i & 1] += r[i] * r[i];
            if (std::sqrt(rr[0]) <= tol * bn[0] && std::sqrt(rr[1]) <= tol * bn[1]) break;
            csr_mul2(K, p.data(), q.data());
            double pq[2] = {0, 0}, alpha[2], rz2[2] = {0, 0};
            for (size_t i = 0; i < m; i++) pq[i & 1] += p[i] * q[i];
            for (int c = 0; c < 2; c++) alpha[c] = pq[c] > 0 ? rz[c] / pq[c] : 0.0;
            for (size_t i = 0; i < m; i++) {
                X[i] += alpha[i & 1] * p[i];
                r[i] -= alpha[i & 1] * q[i];
            }
            M.apply(r, z);
            for (size_t i = 0; i < m; i++) rz2[i & 1] += r[i] * z[i];
            for (size_t i = 0; i < m; i++) p[i] = z[i] + (rz[i & 1] != 0 ? rz2[i & 1] / rz[i & 1] : 0.0) * p[i];
            rz[0] = rz2[0], rz[1] = rz2[1];
        }
        return it;
    }
};

/* pos = base + t dir on the free vertices. */
void smooth_move(const SmoothProblem &P, const mvec<Vec2> &base, const mvec<double> &dir, double t, mvec<Vec2> &pos) {
    for (int i = 0; i < P.n(); i++) {
        int v = P.free_vertex[i];
        pos[v] = Vec2{base[v].x + t * dir[2 * (size_t)i], base[v].y + t * dir[2 * (size_t)i + 1]};
    }
}

/* The smoothing itself (see the section's head): in.dst is moved in place when the map is
 * not affine already and has a free vertex; it stays exactly fold-free throughout. Each
 * iteration solves K_w d = -g / (2 / scale^2), K_w the stiffness matrix weighted per triangle by
 * the energy's local stiffness (slim_weight, times the guard's slope), by PCG warm-started from
 * the last direction; cuts the step at 0.9 of the first inversion and backtracks to a
 * decrease (Armijo). Stops at the iteration or time budget, or when an iteration lowers the
 * energy by less than 1e-6 of it. MORPH_OK always (allocation failure is a bad_alloc). */
morph_status smooth_dense_map(const SmoothInput &in, SmoothStats &out) {
    double t0 = now_ms();
    out = SmoothStats();
    if (in.locked.size() != in.src.size() || in.dst.size() != in.src.size()) return MORPH_OK; /* not a mesh to smooth */
    SmoothProblem P(in);
    int n = P.n();
    if (n == 0 || count_folds(in.tri, in.dst) > 0 || P.already_affine()) {
        out.ms = now_ms() - t0;
        return MORPH_OK;
    }
    size_t nt = in.tri.size() / 3;
    mvec<double> g(2 * (size_t)n), g_new(2 * (size_t)n), dir(2 * (size_t)n, 0.0), rhs(2 * (size_t)n);
    mvec<double> weight(nt, 1.0), weight_new(nt, 1.0);
    mvec<Vec2> trial(in.dst);
    /* the guard's threshold: twice the mean energy density of the start (4 for a similarity) */
    double area = 0;
    for (int t : P.active) {
        const int *q = &in.tri[3 * (size_t)t];
        area += 0.5 * cross(in.src[q[1]] - in.src[q[0]], in.src[q[2]] - in.src[q[0]]);
    }
    P.tau = std::max(8.0, 2 * P.energy(in.dst, nullptr) / area);
    double E = P.energy(in.dst, g.data(), weight.data());
    const double hess_scale = 0.5 / (P.inv_scale * P.inv_scale);
    Csr K;
    mvec<int> slot;
    smooth_pattern(P, K, slot);
    SmoothPreconditioner pre;
    SmoothPcg pcg;
    SolveStats st;
    int it = 0;
    for (; it < in.max_iterations; it++) {
        if (in.max_ms > 0 && now_ms() - t0 >= in.max_ms) break;
        smooth_fill(P, slot, weight, K);
        pre.factor(K);
        for (size_t i = 0; i < rhs.size(); i++) rhs[i] = -hess_scale * g[i];
        st.iterations += pcg.solve(K, pre, rhs, dir, 1e-2, 50);
        double slope = dotv(g, dir);
        if (!(slope < 0)) break;
        double t = std::min(1.0, 0.9 * P.max_step(in.dst, dir));
        double E_new = std::numeric_limits<double>::infinity();
        bool accepted = false;
        for (int k = 0; k < 40 && !accepted; k++) {
            if (k > 0) t *= 0.5;
            smooth_move(P, in.dst, dir, t, trial);
            E_new = P.energy(trial, g_new.data(), weight_new.data());
            accepted = E_new <= E + 1e-4 * t * slope;
        }
        if (!accepted) break;
        for (int i = 0; i < n; i++) in.dst[P.free_vertex[i]] = trial[P.free_vertex[i]];
        g.swap(g_new);
        weight.swap(weight_new);
        out.applied = true;
        bool flat = E - E_new <= 1e-6 * E;
        E = E_new;
        if (flat) { it++; break; }
    }
    out.iterations = it;
    out.cg_iterations = st.iterations;
    out.ms = now_ms() - t0;
    return MORPH_OK;
}

/* The crease figures of a map (see morph_map_info): over the interior edges of the source mesh
 * that are not on a feature (feature(a, b)), |J1 - J2|_F / ((|J1|_F + |J2|_F) / 2); the 95th
 * percentile (nearest rank) and the largest. Both 0 when there is no such edge. */
template <class IsFeature>
void crease_figures(const mvec<int> &tri, const mvec<Vec2> &src, const mvec<Vec2> &dst, const IsFeature &feature,
                    double &p95, double &max) {
    p95 = max = 0;
    int nt = (int)tri.size() / 3;
    mvec<int> nbr = edge_neighbours(tri);
    auto jacobian = [&](int t, double J[4]) {
        const int *q = &tri[3 * (size_t)t];
        TriJacobian T;
        T.source(src[q[0]], src[q[1]], src[q[2]]);
        T.target(dst[q[0]], dst[q[1]], dst[q[2]]);
        J[0] = T.a, J[1] = T.b, J[2] = T.c, J[3] = T.d;
    };
    mvec<double> value;
    for (int t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) {
            int u = nbr[3 * (size_t)t + k];
            if (u <= t || feature(tri[3 * (size_t)t + k], tri[3 * (size_t)t + nx3(k)])) continue;
            double A[4], B[4], dd = 0, na = 0, nb = 0;
            jacobian(t, A);
            jacobian(u, B);
            for (int m = 0; m < 4; m++) {
                dd += (A[m] - B[m]) * (A[m] - B[m]);
                na += A[m] * A[m];
                nb += B[m] * B[m];
            }
            double mean = 0.5 * (std::sqrt(na) + std::sqrt(nb));
            value.push_back(mean > 0 ? std::sqrt(dd) / mean : 0.0);
        }
    if (value.empty()) return;
    size_t rank = (size_t)std::ceil(0.95 * (double)value.size()) - 1;
    std::nth_element(value.begin(), value.begin() + (std::ptrdiff_t)rank, value.end());
    p95 = value[rank];
    max = *std::max_element(value.begin(), value.end());
}

/* The area-weighted mean of |J|^2 + |J^-1|^2 over the source mesh, J scaled by the global area
 * ratio (4 for a similarity); a triangle that is not positive counts as 1e300. */
double symmetric_dirichlet_mean(const mvec<int> &tri, const mvec<Vec2> &src, const mvec<Vec2> &dst) {
    double as = 0, at = 0;
    for (size_t k = 0; k + 2 < tri.size(); k += 3) {
        as += 0.5 * cross(src[tri[k + 1]] - src[tri[k]], src[tri[k + 2]] - src[tri[k]]);
        at += 0.5 * cross(dst[tri[k + 1]] - dst[tri[k]], dst[tri[k + 2]] - dst[tri[k]]);
    }
    if (!(as > 0) || !(at > 0)) return 1e300;
    double is = std::sqrt(as / at), sum = 0;
    for (size_t k = 0; k + 2 < tri.size(); k += 3) {
        TriJacobian T;
        T.source(src[tri[k]], src[tri[k + 1]], src[tri[k + 2]]);
        T.target(dst[tri[k]], dst[tri[k + 1]], dst[tri[k + 2]]);
        double f = sym_dirichlet(T.a * is, T.b * is, T.c * is, T.d * is, nullptr);
        sum += T.area * std::min(f, 1e300);
    }
    return sum / as;
}

} /* namespace */

/* ============================================================================================
 * [SECTION] MAPS
 * Job: the per-patch maps and their composite. Direct mode: a triangular patch goes to its
 * target triangle by the affine map (the harmonic map with linear sides, by the cotangent
 * Laplacian's linear precision). Disk mode and polygon patches: the target patch mesh is mapped
 * to the unit disk by a harmonic map g (boundary by arc length, starting at the first corner);
 * the source patch by a harmonic map whose boundary takes the same disk angles (that is the
 * paper's h o f in one solve, with the source mesh's own weights); a source vertex's target is
 * g^-1 of its disk image (exact point location in g's disk mesh), and a target vertex's
 * source is found the same way the other direction.
 * The last repairs live here too, since they edit the composite: the L3 overlay and untangler,
 * and travelling points (a point pushed into a finished map along a path free of features).
 * Invariants: seam vertices never go through a solve (their target is linear along the
 * coarse edge, once), so neighbouring patches agree exactly; every solved triangle's
 * orientation is checked exactly in the figures; a push changes the map only inside hexagons
 * that hold no feature, by maps that fix their rims.
 * The build itself ends the section: build_map is a driver over the stages of one Build
 * (validate and sample, coarse mesh, repair L1 and L2, dense mesh, patch maps, L3, pushes,
 * store, figures, guarantees), each a member function that fills its own group of Build's
 * fields; the travelling-point retry runs the same pipeline on the shapes without those points.
 * No map leaves the build unless check_guarantees found every dense triangle positive on both
 * sides and every feature sample within kFeatureTolerance.
 * ========================================================================================== */

namespace {

/* Affine map sending triangle (a0, a1, a2) to (b0, b1, b2). */
struct Affine {
    double m[6];
    Vec2 apply(Vec2 p) const { return {m[0] * p.x + m[1] * p.y + m[2], m[3] * p.x + m[4] * p.y + m[5]}; }
};
Affine affine_from(Vec2 a0, Vec2 a1, Vec2 a2, Vec2 b0, Vec2 b1, Vec2 b2) {
    Vec2 u = a1 - a0, v = a2 - a0, U = b1 - b0, V = b2 - b0;
    double d = cross(u, v);
    /* J * [u v] = [U V]  ->  J = [U V] [u v]^-1 */
    double i00 = v.y / d, i01 = -v.x / d, i10 = -u.y / d, i11 = u.x / d;
    Affine A;
    A.m[0] = U.x * i00 + V.x * i10;
    A.m[1] = U.x * i01 + V.x * i11;
    A.m[3] = U.y * i00 + V.y * i10;
    A.m[4] = U.y * i01 + V.y * i11;
    A.m[2] = b0.x - (A.m[0] * a0.x + A.m[1] * a0.y);
    A.m[5] = b0.y - (A.m[3] * a0.x + A.m[4] * a0.y);
    return A;
}

void singular_values(double a, double b, double c, double d, double &s1, double &s2) {
    double E = 0.5 * (a + d), F = 0.5 * (a - d), G = 0.5 * (c + b), H = 0.5 * (c - b);
    double Q = std::sqrt(E * E + H * H), R = std::sqrt(F * F + G * G);
    s1 = Q + R;
    s2 = std::fabs(Q - R);
}

/* The centroid of the kernel of a vertex's star: the points from which every opposite edge
 * (a, b) is seen counter-clockwise. Half-plane clipping of a box; false when it is empty. */
bool star_kernel_point(const mvec<std::pair<Vec2, Vec2>> &opp, Vec2 &out) {
    double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
    for (auto &e : opp) {
        minx = std::min(minx, std::min(e.first.x, e.second.x)); maxx = std::max(maxx, std::max(e.first.x, e.second.x));
        miny = std::min(miny, std::min(e.first.y, e.second.y)); maxy = std::max(maxy, std::max(e.first.y, e.second.y));
    }
    mvec<Vec2> poly = {{minx, miny}, {maxx, miny}, {maxx, maxy}, {minx, maxy}}, next;
    for (auto &e : opp) {
        Vec2 a = e.first, b = e.second;
        next.clear();
        for (size_t i = 0; i < poly.size(); i++) {
            Vec2 p = poly[i], q = poly[(i + 1) % poly.size()];
            double sp = cross(b - a, p - a), sq = cross(b - a, q - a);
            if (sp > 0) next.push_back(p);
            if ((sp > 0) != (sq > 0) && sp != sq) next.push_back(lerp(p, q, sp / (sp - sq)));
        }
        poly.swap(next);
        if (poly.size() < 3) return false;
    }
    double A = 0;
    Vec2 c = {0, 0};
    for (size_t i = 0; i < poly.size(); i++) {
        Vec2 p = poly[i], q = poly[(i + 1) % poly.size()];
        double w = cross(p, q);
        A += w;
        c = c + w * (p + q);
    }
    if (!(std::fabs(A) > 0)) return false;
    out = (1.0 / (3.0 * A)) * c;
    return std::isfinite(out.x) && std::isfinite(out.y);
}

/* Local untangling of a patch's vertex map (see its use): a free vertex of a folded triangle
 * moves to the kernel of its star, where all its triangles are positive; when that kernel is
 * empty its free neighbours move first. Only moves that lower the fold count are kept. */
void untangle(const LocalMesh &m, int nfixed, mvec<Vec2> &pos) {
    int nv = (int)m.p.size(), nt = (int)m.tri.size() / 3;
    auto folded = [&](int t) { return orient(pos[m.tri[3 * t]], pos[m.tri[3 * t + 1]], pos[m.tri[3 * t + 2]]) <= 0; };
    int bad = 0;
    for (int t = 0; t < nt; t++) bad += folded(t);
    if (bad == 0) return;
    mvec<int> vs, vl;
    vertex_triangles(m.tri, nv, vs, vl);
    mvec<std::pair<Vec2, Vec2>> opp;
    auto try_move = [&](int v) -> bool {
        if (v < nfixed) return false;
        opp.clear();
        int before = 0;
        for (int q = vs[v]; q < vs[v + 1]; q++) {
            int u = vl[q];
            before += folded(u);
            int k = m.tri[3 * u] == v ? 0 : (m.tri[3 * u + 1] == v ? 1 : 2);
            opp.push_back({pos[m.tri[3 * u + nx3(k)]], pos[m.tri[3 * u + pv3(k)]]});
        }
        Vec2 c;
        if (!star_kernel_point(opp, c)) return false;
        Vec2 old = pos[v];
        pos[v] = c;
        int after = 0;
        for (int q = vs[v]; q < vs[v + 1]; q++) after += folded(vl[q]);
        if (after < before) { bad -= before - after; return true; }
        pos[v] = old;
        return false;
    };
    for (int round = 0; round < 100 && bad > 0; round++) {
        bool moved = false;
        for (int t = 0; t < nt; t++) {
            if (!folded(t)) continue;
            for (int k = 0; k < 3 && folded(t); k++) {
                int v = m.tri[3 * t + k];
                if (try_move(v)) { moved = true; continue; }
                /* its neighbours first */
                for (int q = vs[v]; q < vs[v + 1]; q++) {
                    int u = vl[q];
                    for (int j = 0; j < 3; j++)
                        if (m.tri[3 * u + j] != v && try_move(m.tri[3 * u + j])) moved = true;
                }
                if (try_move(v)) moved = true;
            }
        }
        if (!moved) break;
    }
}

/* The common refinement of a polygon patch's two disk meshes (L3). Gs and Gt triangulate the
 * same convex polygon in the disk (rim vertices 0..nring-1 at the same angles); the CDT of all
 * their vertices and edges, crossings split, is their overlay, and the map is affine on each
 * of its triangles from either side. Each overlay vertex is carried to the source by Gs and to
 * the target by Gt (exactly for the meshes' own vertices). Output: the overlay mesh with its
 * target positions in `out` and source positions in `src`, rim first; false when the overlay
 * would add a rim vertex or cannot be built. Both position sets still need the exact check. */
bool disk_overlay(const LocalMesh &Ls, const LocalMesh &Gs, const LocalMesh &Lt, const LocalMesh &Gt, int nring, Cdt &T,
                  LocalMesh &out, mvec<Vec2> &src) {
    int ns = (int)Gs.p.size(), nt = (int)Gt.p.size();
    int n = ns + nt - nring;
    mvec<Vec2> pts(Gs.p.begin(), Gs.p.end());
    for (int j = nring; j < nt; j++) pts.push_back(Gt.p[j]);
    auto merged_t = [&](int j) { return j < nring ? j : ns + j - nring; };
    mvec<uint64_t> keys;
    keys.reserve(Gs.tri.size() + Gt.tri.size());
    for (int side = 0; side < 2; side++) {
        const mvec<int> &tri = side ? Gt.tri : Gs.tri;
        for (size_t k = 0; k < tri.size(); k += 3)
            for (int e = 0; e < 3; e++) {
                int a = tri[k + e], b = tri[k + (e + 1) % 3];
                if (side) { a = merged_t(a); b = merged_t(b); }
                keys.push_back(ukey(a, b));
            }
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    mvec<int> segs;
    mvec<char> bounding;
    segs.reserve(2 * keys.size());
    for (uint64_t k : keys) {
        int a = (int)(k >> 32), b = (int)(k & 0xffffffffu);
        segs.push_back(a);
        segs.push_back(b);
        bool rim = a < nring && b < nring && (b == a + 1 || (a == 0 && b == nring - 1));
        bounding.push_back(rim ? 1 : 0);
    }
    CdtSettings st;
    st.split_crossings = true;
    CdtResult r;
    morph_status s = cdt_run(T, pts.data(), n, segs.data(), (int)keys.size(), bounding.data(), nullptr, 0, st, r);
    if (s != MORPH_OK) return false;
    /* a crossing on a rim chord would put a vertex on the seam */
    for (size_t v = n; v < T.P.size(); v++)
        if (T.vseg[v] >= 0 && bounding[T.vseg[v]]) return false;
    mvec<int> tri;
    T.extract(tri, nullptr, nullptr, nullptr);
    int nv = (int)T.P.size();
    mvec<int> id(nv, -1);
    for (int v = 0; v < nring; v++) id[v] = v;
    for (int v : tri) id[v] = 0;
    for (int v = 0; v < nring; v++)
        if (id[v] != 0) return false; /* a rim vertex lost (merged or cut off) */
    out.p.clear();
    src.clear();
    out.tri.clear();
    LocalMesh const *mesh[2] = {&Gs, &Gt};
    int hint[2] = {0, 0};
    for (int v = 0; v < nv; v++) {
        if (id[v] < 0) continue;
        id[v] = (int)out.p.size();
        Vec2 at[2];
        for (int side = 0; side < 2; side++) {
            const LocalMesh &L = side ? Lt : Ls;
            int own = -1; /* the vertex's index in this side's mesh, if it is one of its vertices */
            if (v < nring) own = v;
            else if (side == 0 && v < ns) own = v;
            else if (side == 1 && v >= ns && v < n) own = v - ns + nring;
            if (own >= 0) { at[side] = L.p[own]; continue; }
            Vec2 z = v < n ? pts[v] : T.out_xy(v);
            double b[3];
            int t = mesh[side]->locate(z, hint[side], b);
            if (t < 0) return false;
            hint[side] = t;
            const int *c = &mesh[side]->tri[3 * t];
            at[side] = b[0] * L.p[c[0]] + b[1] * L.p[c[1]] + b[2] * L.p[c[2]];
        }
        src.push_back(at[0]);
        out.p.push_back(at[1]);
    }
    for (int v : tri) out.tri.push_back(id[v]);
    return true;
}

/* Steiner points for the untangler: a folded triangle whose three vertices are all locked
 * cannot unfold, so each of its edges that joins two locked vertices without lying on a feature
 * is split at its midpoint (a new free vertex; the two triangles on the edge become four, all
 * checked positive in the source). Returns the number of vertices added. */
/* Whether the dense edge (a, b) lies on a feature: samples are the ids below ns, vedge gives
 * the coarse edge a dense vertex lies on (or -1). */
template <class EdgeOf>
bool feature_edge(int a, int b, int ns, const Coarse &C, const mvec<int> &vedge, const EdgeOf &edge_of) {
    if (a < ns && b < ns) {
        int e = edge_of(a, b);
        return e >= 0 && C.edges[e].constrained;
    }
    if (b < ns) std::swap(a, b);
    int e = vedge[b];
    if (e < 0 || !C.edges[e].constrained) return false;
    if (a < ns) return C.edges[e].p == a || C.edges[e].q == a;
    return vedge[a] == e;
}

template <class EdgeOf>
int split_locked_edges(mvec<int> &tri, mvec<int> &tpatch, mvec<Vec2> &src, mvec<Vec2> &dst, mvec<char> &locked,
                       mvec<int> &vedge, int ns, const Coarse &C, const EdgeOf &edge_of) {
    auto on_feature = [&](int a, int b) { return feature_edge(a, b, ns, C, vedge, edge_of); };
    int added = 0;
    for (int pass = 0; pass < 3; pass++) {
        mvec<int> nb = edge_neighbours(tri);
        int nt = (int)tri.size() / 3;
        mvec<char> touched(nt, 0);
        int before = added;
        for (int t = 0; t < nt; t++) {
            if (touched[t]) continue;
            const int *c = &tri[3 * t];
            if (!locked[c[0]] || !locked[c[1]] || !locked[c[2]]) continue;
            if (orient(dst[c[0]], dst[c[1]], dst[c[2]]) > 0) continue;
            /* the longest splittable edge */
            int best = -1;
            double best_len = -1;
            for (int k = 0; k < 3; k++) {
                int a = c[k], b = c[nx3(k)], u = nb[3 * t + k];
                if (u < 0 || touched[u] || on_feature(a, b)) continue;
                double l = norm(src[b] - src[a]);
                if (l > best_len) { best_len = l; best = k; }
            }
            if (best < 0) continue;
            int a = c[best], b = c[nx3(best)], apex = c[pv3(best)], u = nb[3 * t + best];
            int j = tri[3 * u] == b ? 0 : (tri[3 * u + 1] == b ? 1 : 2);
            if (tri[3 * u + nx3(j)] != a) continue;
            int far = tri[3 * u + pv3(j)];
            Vec2 m = 0.5 * (src[a] + src[b]);
            if (orient(src[a], m, src[apex]) <= 0 || orient(m, src[b], src[apex]) <= 0 || orient(src[b], m, src[far]) <= 0 ||
                orient(m, src[a], src[far]) <= 0)
                continue;
            int v = (int)src.size();
            src.push_back(m);
            dst.push_back(0.5 * (dst[a] + dst[b]));
            locked.push_back(0);
            vedge.push_back(-1);
            /* t = (a, b, apex) -> (a, v, apex) + (v, b, apex); u = (b, a, far) -> (b, v, far) + (v, a, far) */
            tri[3 * t] = a; tri[3 * t + 1] = v; tri[3 * t + 2] = apex;
            tri.push_back(v); tri.push_back(b); tri.push_back(apex);
            tpatch.push_back(tpatch[t]);
            tri[3 * u] = b; tri[3 * u + 1] = v; tri[3 * u + 2] = far;
            tri.push_back(v); tri.push_back(a); tri.push_back(far);
            tpatch.push_back(tpatch[u]);
            touched[t] = touched[u] = 1;
            added++;
        }
        if (added == before) break;
    }
    return added;
}

/* The foldover-free untangler of Garanzha et al. 2021 ("Foldover-free maps in 50 lines of
 * code"): the positions `pos` of the unlocked vertices of a triangle mesh minimise
 *   sum_t area_t [(1 - theta) |J_t|^2 + theta (det J_t^2 + 1)] / chi(det J_t, eps),
 *   chi(D, eps) = (D + sqrt(eps^2 + D^2)) / 2,
 * J_t the Jacobian from the reference triangle (the source, scaled to the target's total area;
 * an equilateral one where the source is a sliver), by L-BFGS, with eps lowered round after
 * round as det_min rises. The energy is finite for inverted triangles and a barrier for
 * positive ones once eps is small, so the map untangles and then stays untangled.
 * Returns true when every triangle is positive (exact test); pos is the best state found. */
struct Untangler {
    const mvec<int> &tri;
    mvec<Vec2> &pos;
    mvec<int> free_of;            /* vertex -> index of its unknowns, or -1 when locked */
    mvec<int> free_vertex;
    mvec<int> active;             /* triangles with a free vertex: the only ones that vary */
    mvec<double> grad_phi, area;  /* per active triangle: 3 reference gradients (x, y), area */
    static constexpr double theta = 1.0 / 128;
    mutable double budget = 0;    /* triangle evaluations left; the run stops when it is spent */

    Untangler(const mvec<int> &t, const mvec<Vec2> &ref, mvec<Vec2> &p, const mvec<char> &locked)
        : tri(t), pos(p) {
        int nv = (int)p.size(), nt = (int)t.size() / 3;
        free_of.assign(nv, -1);
        for (int v = 0; v < nv; v++)
            if (!locked[v]) { free_of[v] = (int)free_vertex.size(); free_vertex.push_back(v); }
        double as = 0, at = 0;
        for (int k = 0; k < nt; k++) {
            const int *c = &t[3 * k];
            as += 0.5 * cross(ref[c[1]] - ref[c[0]], ref[c[2]] - ref[c[0]]);
            at += 0.5 * cross(p[c[1]] - p[c[0]], p[c[2]] - p[c[0]]);
        }
        double scale = as > 0 && at > 0 ? std::sqrt(at / as) : 1.0;
        for (int k = 0; k < nt; k++)
            if (free_of[t[3 * k]] >= 0 || free_of[t[3 * k + 1]] >= 0 || free_of[t[3 * k + 2]] >= 0) active.push_back(k);
        int na = (int)active.size();
        grad_phi.resize(6 * (size_t)na);
        area.resize(na);
        for (int k = 0; k < na; k++) {
            const int *c = &t[3 * active[k]];
            Vec2 q[3] = {scale * ref[c[0]], scale * ref[c[1]], scale * ref[c[2]]};
            double a = 0.5 * cross(q[1] - q[0], q[2] - q[0]);
            double l0 = norm(q[1] - q[0]), l1 = norm(q[2] - q[1]), l2 = norm(q[0] - q[2]);
            double lmax = std::max(l0, std::max(l1, l2));
            double aspect = a > 0 ? lmax * (l0 + l1 + l2) / (4 * std::sqrt(3.0) * a) : 1e300;
            if (!(aspect <= 10)) { /* a sliver: an equilateral triangle of the same area */
                double A = a > 0 ? a : (at > 0 ? at / nt : 1.0);
                double side = std::sqrt(4 * A / std::sqrt(3.0));
                q[0] = {0, 0};
                q[1] = {side, 0};
                q[2] = {0.5 * side, 0.5 * std::sqrt(3.0) * side};
                a = A;
            }
            area[k] = a;
            /* gradient of the barycentric function of vertex i: perpendicular of the opposite edge */
            for (int i = 0; i < 3; i++) {
                Vec2 e = q[(i + 2) % 3] - q[(i + 1) % 3];
                grad_phi[6 * k + 2 * i] = -e.y / (2 * a);
                grad_phi[6 * k + 2 * i + 1] = e.x / (2 * a);
            }
        }
    }

    static double chi(double D, double eps) {
        double r = std::sqrt(eps * eps + D * D);
        return D >= 0 ? 0.5 * (D + r) : 0.5 * eps * eps / (r - D);
    }

    Vec2 at(const mvec<double> &X, int v) const {
        int f = free_of[v];
        return f >= 0 ? Vec2{X[2 * f], X[2 * f + 1]} : pos[v];
    }

    double eval(const mvec<double> &X, double eps, mvec<double> *G, double *det_min) const {
        int na = (int)active.size();
        budget -= na;
        if (G) std::fill(G->begin(), G->end(), 0.0);
        double E = 0, dmin = 1e300;
        for (int k = 0; k < na; k++) {
            const int *c = &tri[3 * active[k]];
            const double *g = &grad_phi[6 * k];
            Vec2 p[3] = {at(X, c[0]), at(X, c[1]), at(X, c[2])};
            double J00 = 0, J01 = 0, J10 = 0, J11 = 0;
            for (int i = 0; i < 3; i++) {
                J00 += p[i].x * g[2 * i]; J01 += p[i].x * g[2 * i + 1];
                J10 += p[i].y * g[2 * i]; J11 += p[i].y * g[2 * i + 1];
            }
            double D = J00 * J11 - J01 * J10, F = J00 * J00 + J01 * J01 + J10 * J10 + J11 * J11;
            dmin = std::min(dmin, D);
            double r = std::sqrt(eps * eps + D * D);
            double ch = D >= 0 ? 0.5 * (D + r) : 0.5 * eps * eps / (r - D);
            double num = (1 - theta) * F + theta * (D * D + 1);
            E += area[k] * num / ch;
            if (!G) continue;
            double dch = ch / r; /* d chi / dD */
            double a = area[k] / ch, b = area[k] * num * dch / (ch * ch);
            /* dE/dJ = a (2 (1 - theta) J + 2 theta D cof J) - b cof J, cof J = dD/dJ */
            double cD = 2 * theta * D * a - b;
            double G00 = 2 * (1 - theta) * a * J00 + cD * J11, G01 = 2 * (1 - theta) * a * J01 - cD * J10;
            double G10 = 2 * (1 - theta) * a * J10 - cD * J01, G11 = 2 * (1 - theta) * a * J11 + cD * J00;
            for (int i = 0; i < 3; i++) {
                int f = free_of[c[i]];
                if (f < 0) continue;
                (*G)[2 * f] += G00 * g[2 * i] + G01 * g[2 * i + 1];
                (*G)[2 * f + 1] += G10 * g[2 * i] + G11 * g[2 * i + 1];
            }
        }
        if (det_min) *det_min = dmin;
        return E;
    }

    /* L-BFGS on a fixed eps; Armijo backtracking. */
    void minimise(mvec<double> &X, double eps, int max_iter) const {
        const int m = 8;
        size_t n = X.size();
        mvec<double> G(n), Gn(n), Xn(n), dir(n), alpha(m);
        mvec<mvec<double>> Sk(m, mvec<double>(n)), Yk(m, mvec<double>(n));
        mvec<double> rho(m);
        int stored = 0, head = 0;
        double E = eval(X, eps, &G, nullptr);
        for (int it = 0; it < max_iter && budget > 0; it++) {
            /* two-loop recursion */
            for (size_t i = 0; i < n; i++) dir[i] = -G[i];
            for (int j = 0; j < stored; j++) {
                int k = (head - 1 - j + m) % m;
                double a = 0;
                for (size_t i = 0; i < n; i++) a += Sk[k][i] * dir[i];
                a *= rho[k];
                alpha[k] = a;
                for (size_t i = 0; i < n; i++) dir[i] -= a * Yk[k][i];
            }
            if (stored > 0) {
                int k = (head - 1 + m) % m;
                double yy = 0, sy = 0;
                for (size_t i = 0; i < n; i++) { yy += Yk[k][i] * Yk[k][i]; sy += Sk[k][i] * Yk[k][i]; }
                double gam = yy > 0 ? sy / yy : 1.0;
                for (size_t i = 0; i < n; i++) dir[i] *= gam;
            } else {
                double gn = 0;
                for (size_t i = 0; i < n; i++) gn += G[i] * G[i];
                double s = gn > 0 ? 1.0 / std::sqrt(gn) : 1.0;
                for (size_t i = 0; i < n; i++) dir[i] *= s;
            }
            for (int j = stored - 1; j >= 0; j--) {
                int k = (head - 1 - j + m) % m;
                double b = 0;
                for (size_t i = 0; i < n; i++) b += Yk[k][i] * dir[i];
                b *= rho[k];
                for (size_t i = 0; i < n; i++) dir[i] += (alpha[k] - b) * Sk[k][i];
            }
            double slope = 0;
            for (size_t i = 0; i < n; i++) slope += G[i] * dir[i];
            if (!(slope < 0)) { /* not a descent direction: restart from the gradient */
                stored = 0;
                double gn = 0;
                for (size_t i = 0; i < n; i++) gn += G[i] * G[i];
                if (!(gn > 0)) return;
                double s = 1.0 / std::sqrt(gn);
                for (size_t i = 0; i < n; i++) dir[i] = -G[i] * s;
                slope = -std::sqrt(gn);
            }
            double step = 1, En = E;
            bool ok = false;
            for (int ls = 0; ls < 40; ls++) {
                for (size_t i = 0; i < n; i++) Xn[i] = X[i] + step * dir[i];
                En = eval(Xn, eps, &Gn, nullptr);
                if (std::isfinite(En) && En <= E + 1e-4 * step * slope) { ok = true; break; }
                step *= 0.5;
            }
            if (!ok) return;
            double sy = 0;
            for (size_t i = 0; i < n; i++) {
                Sk[head][i] = Xn[i] - X[i];
                Yk[head][i] = Gn[i] - G[i];
                sy += Sk[head][i] * Yk[head][i];
            }
            if (sy > 1e-300) {
                rho[head] = 1.0 / sy;
                head = (head + 1) % m;
                stored = std::min(stored + 1, m);
            }
            bool small = std::fabs(E - En) <= 1e-9 * std::fabs(E);
            X.swap(Xn);
            G.swap(Gn);
            E = En;
            if (small) return;
        }
    }

    bool run(int max_rounds, int iter_per_round) {
        size_t n = 2 * free_vertex.size();
        if (n == 0) return count_folds(tri, pos) == 0;
        mvec<double> X(n);
        for (size_t f = 0; f < free_vertex.size(); f++) {
            X[2 * f] = pos[free_vertex[f]].x;
            X[2 * f + 1] = pos[free_vertex[f]].y;
        }
        double det_min;
        double E_prev = eval(X, 1.0, nullptr, &det_min);
        double eps = det_min > 0 ? 1e-9 : std::max(1e-9, std::fabs(det_min));
        int clean_rounds = 0, fewest = 1 << 30, since_fewer = 0;
        double best_det = -1e300;
        bool any_clean = false;
        mvec<Vec2> best, trial;
        for (int round = 0; round < max_rounds && budget > 0; round++) {
            minimise(X, eps, iter_per_round);
            double E = eval(X, eps, nullptr, &det_min);
            /* a run that stops gaining ground is given up: the connectivity may allow no
             * untangled state at all */
            if (det_min <= 0) {
                trial.assign(pos.begin(), pos.end());
                for (size_t f = 0; f < free_vertex.size(); f++) trial[free_vertex[f]] = {X[2 * f], X[2 * f + 1]};
                int folds = count_folds(tri, trial);
                /* progress: fewer folds, or the worst triangle a percent less inverted */
                bool progress = folds < fewest || det_min > best_det + 0.01 * std::fabs(best_det);
                fewest = std::min(fewest, folds);
                best_det = std::max(best_det, det_min);
                if (progress) since_fewer = 0;
                else if (++since_fewer >= 12) break;
            }
            if (det_min > 0) {
                /* the exact test decides; a clean state is kept, and a few more rounds smooth it */
                trial.assign(pos.begin(), pos.end());
                for (size_t f = 0; f < free_vertex.size(); f++) trial[free_vertex[f]] = {X[2 * f], X[2 * f + 1]};
                if (count_folds(tri, trial) == 0) {
                    best.swap(trial);
                    any_clean = true;
                    if (++clean_rounds >= 3 || std::fabs(E_prev - E) <= 1e-5 * std::fabs(E)) break;
                }
            }
            double sigma = std::max(E_prev > 0 ? 1 - E / E_prev : 0.0, 0.1);
            double mu = (1 - sigma) * chi(det_min, eps);
            eps = det_min < mu ? 2 * std::sqrt(mu * (mu - det_min)) : 1e-9;
            E_prev = E;
        }
        if (any_clean) {
            pos.swap(best);
            return true;
        }
        for (size_t f = 0; f < free_vertex.size(); f++) pos[free_vertex[f]] = {X[2 * f], X[2 * f + 1]};
        return false;
    }
};

/* Hilbert key of p in the box (lo, inv = 65535 / extent). */
inline uint32_t hilbert_key(Vec2 p, Vec2 lo, double inv) {
    uint32_t hx = (uint32_t)std::max(0.0, std::min(65535.0, (p.x - lo.x) * inv));
    uint32_t hy = (uint32_t)std::max(0.0, std::min(65535.0, (p.y - lo.y) * inv));
    return Cdt::hilbert(hx, hy);
}

/* A dense triangle edge's neighbour with whether the edge is constrained (a coarse edge), in one
 * int: a constraint array beside the neighbours would be another 12 bytes a triangle, touched
 * once (28 MB at a million vertices). Unconstrained: the neighbour, or -1 at the border;
 * constrained: the neighbour | kConstrainedEdge, or -2 at the border. Negative is no
 * neighbour either way. The coarse edge of a constrained edge follows from its ends
 * (coarse_edge_of below). */
const int kConstrainedEdge = 1 << 30;
inline int pack_link(int nbr, bool constrained) { return !constrained ? nbr : nbr >= 0 ? nbr | kConstrainedEdge : -2; }
inline bool link_constrained(int l) { return l == -2 || (l >= 0 && (l & kConstrainedEdge)); }

/* The kept triangles of a triangulation being extracted, by slot, while D still has its
 * adjacency: kept(s), nbr(s, k) (the neighbour's slot as a pack_link; -1 or -2 where it is not
 * kept), corner(s, k) (a renumbered vertex), slot(u) of renumbered triangle u, and border(u, k)
 * for its edge k on the border of the mesh. */
struct SlotView {
    const Cdt &D;
    const mvec<int> &nid, &slot_of;
    int nslots() const { return (int)D.T.size(); }
    int nt() const { return (int)slot_of.size(); }
    bool kept(int s) const { return s >= 0 && !D.dead[(size_t)s]; } /* dead is !kept by now */
    int nbr(int s, int k) const {
        const int n = D.T[(size_t)s].n[k];
        return pack_link(kept(n) ? n : -1, D.cons[3 * (size_t)s + k] >= 0);
    }
    int corner(int s, int k) const { return nid[D.T[(size_t)s].v[k]]; }
    int slot(int u) const { return slot_of[(size_t)u]; }
    bool border(int u, int k) const {
        const size_t s = (size_t)slot_of[(size_t)u];
        return (D.inside[s] & 2) && !kept(D.T[s].n[k]); /* bit 1 of inside: a border edge somewhere */
    }
};

/* The kept part of triangulation D as a mesh renumbered for locality: vertices below `first`
 * keep their numbers, the other vertices follow a Hilbert curve through their positions, and
 * the triangles follow their lowest-numbered corner (ties by their order in D), so both walk
 * the region the same way. Vertex v's position is pts[v] below `first`, D's output position
 * above. Written with no copy of the mesh in D's order in between, and with as few fresh pages
 * as the gathers allow: each of D's arrays goes back once it has been read, for the arrays
 * that follow to take, and the triangles' corners are written into the block of D's per-edge
 * constraint table (read first, by visit below), the one of D's arrays that is
 * exactly their size and type. D is left without a mesh. (Permuting D's vertex arrays in place
 * as well would touch fewer pages still, but its cycles are chains of dependent cache misses:
 * 250 ms more at a million vertices; a gather's misses overlap.) The renumbered mesh's
 * adjacency is never stored: visit(view) gets D's, by slot, while D still has it. */
template <class Visit>
void extract_renumbered(Cdt &D, int first, const mvec<Vec2> &pts, mvec<Vec2> &xy, mvec<int> &vseg,
                        mvec<double> &vt, mvec<int> &tri, Visit visit) {
    const int nv = (int)D.P.size();
    const size_t nslots = D.T.size();
    auto pos = [&](int v) { return v < first ? pts[v] : D.out_xy(v); };
    Vec2 lo = pos(0), hi = lo;
    for (int v = 0; v < nv; v++) {
        Vec2 p = pos(v);
        lo.x = std::min(lo.x, p.x); lo.y = std::min(lo.y, p.y);
        hi.x = std::max(hi.x, p.x); hi.y = std::max(hi.y, p.y);
    }
    double ext = std::max(hi.x - lo.x, hi.y - lo.y);
    double inv = ext > 0 && std::isfinite(ext) ? 65535.0 / ext : 0.0;
    /* vertices */
    mvec<int> nid(nv);
    {
        mvec<uint64_t> key, tmp; /* key << 32 | old index, sorted */
        key.reserve((size_t)std::max(0, nv - first));
        for (int v = first; v < nv; v++) key.push_back((uint64_t)hilbert_key(pos(v), lo, inv) << 32 | (uint32_t)v);
        if (!key.empty()) radix_sort_by_key32(key, tmp);
        release(tmp);
        xy.resize(nv);
        vseg.resize(nv);
        for (int i = 0; i < nv; i++) {
            int v = i < first ? i : (int)(uint32_t)key[(size_t)(i - first)];
            nid[v] = i;
            xy[i] = pos(v);
            vseg[i] = D.vseg[v];
        }
    }
    release(D.vseg);
    vt.assign(nv, 0.0);
    for (const auto &e : D.seg_param) vt[(size_t)nid[e.first]] = e.second;
    release(D.seg_param);
    release(D.P);
    /* one flag a slot for what is kept (the visit tests it for every neighbour: three flags in
     * three arrays were three cache misses), and one for a kept triangle with a border edge */
    for (size_t t = 0; t < nslots; t++) D.dead[t] = !D.kept((int)t);
    for (size_t t = 0; t < nslots; t++)
        if (!D.dead[t])
            for (int k = 0; k < 3; k++)
                if (D.dead[(size_t)D.T[t].n[k]]) D.inside[t] |= 2; /* still nonzero: kept() holds */
    /* triangles: a counting sort by lowest corner, which keeps slot order within a corner */
    mvec<int> slot_of; /* new number -> slot */
    {
        mvec<int> start((size_t)nv + 1, 0);
        auto lowest = [&](size_t t) { return std::min(nid[D.T[t].v[0]], std::min(nid[D.T[t].v[1]], nid[D.T[t].v[2]])); };
        for (size_t t = 0; t < nslots; t++)
            if (D.kept((int)t)) start[(size_t)lowest(t) + 1]++;
        for (int v = 0; v < nv; v++) start[(size_t)v + 1] += start[(size_t)v];
        slot_of.resize((size_t)start[(size_t)nv]);
        for (size_t t = 0; t < nslots; t++)
            if (D.kept((int)t)) slot_of[(size_t)start[(size_t)lowest(t)]++] = (int)t;
    }
    const size_t nt = slot_of.size();
    visit(SlotView{D, nid, slot_of});
    /* the constraint table has been read: its block becomes the corners */
    tri.swap(D.cons);
    tri.resize(3 * nt);
    for (size_t u = 0; u < nt; u++) {
        const Tri &T = D.T[(size_t)slot_of[u]];
        for (int k = 0; k < 3; k++) tri[3 * u + k] = nid[T.v[k]];
    }
    release(D.T);
    /* the constraint table was sized for the triangles D might have made (by doubling, or by
     * the refinement's estimate): the map keeps the corners in a block of their own size, which
     * the triangles' block, given back just now, can serve without fresh pages */
    if (tri.capacity() > tri.size() + tri.size() / 8) {
        mvec<int> exact(tri.begin(), tri.end());
        tri.swap(exact);
    }
}

/* Arc-length angles of a closed ring of points, starting at index 0. */
void ring_angles(const mvec<Vec2> &ring, mvec<double> &ang) {
    size_t n = ring.size();
    ang.assign(n, 0.0);
    double L = 0;
    for (size_t i = 0; i < n; i++) L += norm(ring[(i + 1) % n] - ring[i]);
    double s = 0;
    for (size_t i = 0; i < n; i++) {
        ang[i] = 2 * kPi * s / L;
        s += norm(ring[(i + 1) % n] - ring[i]);
    }
}

struct BuildCtx {
    const BuildOptions *opt;
    SolveStats solve;
    int mean_value_patches = 0;
    int affine_patches = 0; /* the disk mode's patches that took the affine map (their composite folded) */
    int l3_unfolded = 0; /* folded triangles removed by L3 (re-meshed polygon patches, the untangler) */
    double t_untangle = 0;
    double t_sampling = 0, t_coarse = 0, t_dense = 0, t_solve = 0, t_compose = 0;
};

void fill_error(morph_diagnostic *diag, const BuildError &E, const Sampled *S) {
    if (!diag) return;
    diag->status = E.st;
    std::snprintf(diag->message, sizeof diag->message, "%s", E.msg);
    diag->constraint = E.c1;
    diag->other_constraint = E.c2;
    diag->side = E.side;
    diag->segment = E.seg1;
    diag->other_segment = E.seg2;
    diag->index = E.index;
    diag->x = E.where.x;
    diag->y = E.where.y;
    if (S && E.c1 >= 0 && E.c1 < (int)S->tag.size()) diag->line = S->tag[E.c1];
}


/* ---- travelling points --------------------------------------------------------------------
 * A point feature may have to travel round another feature between the two sides (across a
 * stroke, round its free end): no connectivity shared by both sides carries it, and it is a
 * valid pair all the same. Such a map is built without the point, then the point is pushed:
 * its source position is inserted into the source mesh (its image is where the map sends it),
 * and its image is moved to the target position along a path through the image mesh that
 * crosses no feature. Each piece of the path lies in one triangle; around it a small convex
 * hexagon R that holds no feature is cut into the mesh with the spokes from the point to R's
 * corners (the local CDT of the triangles R meets, crossings split), and the fan from the old
 * position is mapped onto the fan from the new one. That is a homeomorphism fixing R's
 * rim, affine on every new triangle, so the mesh stays a bijection; every new triangle is
 * checked with exact orientation on both sides, and a piece that fails is retried smaller. */

struct PushedPoint {
    Vec2 s, d;  /* the point on either side */
    int sample; /* its index among all the samples */
};

/* The dense source mesh with its image, as the push edits it. */
struct PushMesh {
    mvec<int> &tri, &patch;
    mvec<Vec2> &src, &img;
    mvec<char> &locked;
    mvec<int> &vedge;
};

/* The point x of triangle (p0, p1, p2) carried to triangle (q0, q1, q2): same barycentrics. */
inline Vec2 carry(Vec2 p0, Vec2 p1, Vec2 p2, Vec2 x, Vec2 q0, Vec2 q1, Vec2 q2) {
    double A = cross(p1 - p0, p2 - p0);
    double l0 = cross(p2 - p1, x - p1) / A, l1 = cross(p0 - p2, x - p2) / A, l2 = 1 - l0 - l1;
    return l0 * q0 + l1 * q1 + l2 * q2;
}

/* Closed segment pq against convex CCW polygon R: whether they share a point. */
bool segment_meets_convex(Vec2 p, Vec2 q, const Vec2 *R, int n) {
    auto inside = [&](Vec2 z) {
        for (int i = 0; i < n; i++)
            if (orient(R[i], R[(i + 1) % n], z) < 0) return false;
        return true;
    };
    if (inside(p) || inside(q)) return true;
    for (int i = 0; i < n; i++) {
        Vec2 a = R[i], b = R[(i + 1) % n];
        int o1 = orient(p, q, a), o2 = orient(p, q, b), o3 = orient(a, b, p), o4 = orient(a, b, q);
        if (o1 * o2 <= 0 && o3 * o4 <= 0 && !(o1 == 0 && o2 == 0)) return true;
    }
    return false;
}

/* Inserts the source point ps as a vertex (splitting the triangle or edge it lies in); its
 * image is where the mesh sends it, moved inward if rounding leaves a new image triangle flat.
 * Returns the vertex, or -1 (on a locked vertex, or outside the mesh). */
int push_insert(PushMesh &m, Vec2 ps) {
    int nt = (int)m.tri.size() / 3;
    for (int t = 0; t < nt; t++) {
        int a = m.tri[3 * t], b = m.tri[3 * t + 1], c = m.tri[3 * t + 2];
        int oa = orient(m.src[b], m.src[c], ps), ob = orient(m.src[c], m.src[a], ps), oc = orient(m.src[a], m.src[b], ps);
        if (oa < 0 || ob < 0 || oc < 0) continue;
        int zeros = (oa == 0) + (ob == 0) + (oc == 0);
        if (zeros >= 2) {
            int w = oa != 0 ? a : (ob != 0 ? b : c);
            return m.locked[w] ? -1 : w;
        }
        int v = (int)m.src.size();
        Vec2 q = carry(m.src[a], m.src[b], m.src[c], ps, m.img[a], m.img[b], m.img[c]);
        m.src.push_back(ps);
        m.img.push_back(q);
        m.locked.push_back(0);
        m.vedge.push_back(-1);
        if (zeros == 0) {
            Vec2 mid = (1.0 / 3) * (m.img[a] + m.img[b] + m.img[c]);
            for (int k = 0; k < 60; k++) {
                if (orient(m.img[a], m.img[b], m.img[v]) > 0 && orient(m.img[b], m.img[c], m.img[v]) > 0 &&
                    orient(m.img[c], m.img[a], m.img[v]) > 0)
                    break;
                m.img[v] = 0.5 * (m.img[v] + mid);
            }
            m.tri[3 * t + 2] = v;
            int p = m.patch[t];
            for (int x : {b, c, v}) m.tri.push_back(x);
            for (int x : {c, a, v}) m.tri.push_back(x);
            m.patch.push_back(p);
            m.patch.push_back(p);
            return v;
        }
        /* on the edge opposite the corner whose orientation is zero: split both triangles */
        int k = oa == 0 ? 1 : (ob == 0 ? 2 : 0); /* edge k of t runs tri[k] -> tri[k+1] */
        int e0 = m.tri[3 * t + k], e1 = m.tri[3 * t + nx3(k)], apex = m.tri[3 * t + pv3(k)];
        int u = -1, uk = -1;
        for (int w = 0; w < nt && u < 0; w++)
            for (int j = 0; j < 3; j++)
                if (m.tri[3 * w + j] == e1 && m.tri[3 * w + nx3(j)] == e0) { u = w; uk = j; break; }
        double s = norm(ps - m.src[e0]) / norm(m.src[e1] - m.src[e0]);
        for (int it = 0; it < 60; it++) {
            m.img[v] = lerp(m.img[e0], m.img[e1], s);
            bool ok = orient(m.img[apex], m.img[e0], m.img[v]) > 0 && orient(m.img[apex], m.img[v], m.img[e1]) > 0;
            if (u >= 0) {
                int far = m.tri[3 * u + pv3(uk)];
                ok = ok && orient(m.img[far], m.img[e1], m.img[v]) > 0 && orient(m.img[far], m.img[v], m.img[e0]) > 0;
            }
            if (ok) break;
            s = 0.5 * (s + 0.5);
        }
        m.tri[3 * t] = apex, m.tri[3 * t + 1] = e0, m.tri[3 * t + 2] = v;
        for (int x : {apex, v, e1}) m.tri.push_back(x);
        m.patch.push_back(m.patch[t]);
        if (u >= 0) {
            int far = m.tri[3 * u + pv3(uk)];
            m.tri[3 * u] = far, m.tri[3 * u + 1] = e1, m.tri[3 * u + 2] = v;
            for (int x : {far, v, e0}) m.tri.push_back(x);
            m.patch.push_back(m.patch[u]);
        }
        return v;
    }
    return -1;
}

/* Whether the convex CCW polygon R (n corners) holds no feature of the mesh: no locked vertex
 * but v inside or on it, no feature edge meeting it. G is a grid of the mesh's image; seen is
 * per-triangle scratch (stamp). */
template <class FeatureEdge>
bool region_free(const PushMesh &m, int v, const Vec2 *R, int n, const FeatureEdge &feature, const TriGrid &G, mvec<int> &seen,
                 int stamp) {
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (int i = 0; i < n; i++) {
        x0 = std::min(x0, R[i].x); x1 = std::max(x1, R[i].x);
        y0 = std::min(y0, R[i].y); y1 = std::max(y1, R[i].y);
    }
    if (G.nx == 0) return false;
    auto cell = [](double z, double o, double inv, int nc) { return std::max(0, std::min(nc - 1, (int)std::floor((z - o) * inv))); };
    int i0 = cell(x0, G.x0, G.inv, G.nx), i1 = cell(x1, G.x0, G.inv, G.nx);
    int j0 = cell(y0, G.y0, G.inv, G.ny), j1 = cell(y1, G.y0, G.inv, G.ny);
    for (int cj = j0; cj <= j1; cj++)
        for (int ci = i0; ci <= i1; ci++) {
            size_t c = (size_t)cj * G.nx + ci;
            for (int q = G.start[c]; q < G.start[c + 1]; q++) {
                int t = G.items[q];
                if (seen[t] == stamp) continue;
                seen[t] = stamp;
                const int *tv = &m.tri[3 * t];
                for (int k = 0; k < 3; k++) {
                    int g = tv[k], h = tv[nx3(k)];
                    if (g != v && m.locked[g]) {
                        bool in = true;
                        for (int e = 0; e < n && in; e++) in = orient(R[e], R[(e + 1) % n], m.img[g]) >= 0;
                        if (in) return false;
                    }
                    if (feature(g, h) && segment_meets_convex(m.img[g], m.img[h], R, n)) return false;
                }
            }
        }
    return true;
}

/* Cuts the mesh's image by a cutter (points cp, index pairs cseg; the point -1 is vertex v) and
 * moves every image point x to move(x, c), c the cutter point x is (-2 for v, -1 for none).
 * The cut is the local CDT of the triangles whose box meets the cutter's box, crossings split;
 * a vertex made on an old edge gets its source position along that edge, any other one by the
 * old triangle's affine map. False (the mesh untouched) when an exact orientation check fails
 * on either side or the new triangles do not tile the old ones. */
template <class Move>
bool cut_and_map(PushMesh &m, int v, const mvec<Vec2> &cp, const mvec<int> &cseg, const Move &move) {
    int nt = (int)m.tri.size() / 3;
    double x0 = m.img[v].x, y0 = m.img[v].y, x1 = x0, y1 = y0;
    for (Vec2 p : cp) {
        x0 = std::min(x0, p.x); x1 = std::max(x1, p.x);
        y0 = std::min(y0, p.y); y1 = std::max(y1, p.y);
    }
    mvec<int> K, local, lid(m.src.size(), -1);
    for (int t = 0; t < nt; t++) {
        double bx0 = 1e300, by0 = 1e300, bx1 = -1e300, by1 = -1e300;
        for (int k = 0; k < 3; k++) {
            Vec2 p = m.img[m.tri[3 * t + k]];
            bx0 = std::min(bx0, p.x); bx1 = std::max(bx1, p.x);
            by0 = std::min(by0, p.y); by1 = std::max(by1, p.y);
        }
        if (bx1 < x0 || bx0 > x1 || by1 < y0 || by0 > y1) continue;
        K.push_back(t);
        for (int k = 0; k < 3; k++) {
            int g = m.tri[3 * t + k];
            if (lid[g] < 0) { lid[g] = (int)local.size(); local.push_back(g); }
        }
    }
    if (lid[v] < 0) return false;
    int nk = (int)local.size();
    mvec<Vec2> pts(nk);
    for (int i = 0; i < nk; i++) pts[i] = m.img[local[i]];
    /* cutter points, merged with mesh vertices at the same place */
    mvec<int> cid(cp.size());
    mvec<int> cutter_of; /* local point -> cutter point, -1 */
    cutter_of.assign(nk, -1);
    for (size_t c = 0; c < cp.size(); c++) {
        int hit = -1;
        for (int i = 0; i < nk && hit < 0; i++)
            if (same(pts[i], cp[c])) hit = i;
        if (hit < 0) {
            hit = (int)pts.size();
            pts.push_back(cp[c]);
            cutter_of.push_back((int)c);
        } else if (cutter_of[hit] < 0) {
            cutter_of[hit] = (int)c;
        }
        cid[c] = hit;
    }
    int np = (int)pts.size();
    mvec<uint64_t> keys;
    for (int t : K)
        for (int k = 0; k < 3; k++) keys.push_back(ukey(lid[m.tri[3 * t + k]], lid[m.tri[3 * t + nx3(k)]]));
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    int nke = (int)keys.size();
    mvec<int> segs;
    for (uint64_t k : keys) {
        segs.push_back((int)(k >> 32));
        segs.push_back((int)(k & 0xffffffffu));
    }
    int lv = lid[v];
    for (size_t i = 0; i < cseg.size(); i++) segs.push_back(cseg[i] < 0 ? lv : cid[cseg[i]]);
    Cdt T;
    CdtSettings st;
    st.split_crossings = true;
    st.region_hull = true;
    CdtResult r;
    if (cdt_run(T, pts.data(), np, segs.data(), (int)segs.size() / 2, nullptr, nullptr, 0, st, r) != MORPH_OK) return false;
    mvec<int> otri, onbr, oseg;
    T.extract(otri, &onbr, nullptr, &oseg);
    int no = (int)otri.size() / 3, nvo = (int)T.P.size();
    auto at = [&](int i) { return i < np ? pts[i] : T.out_xy(i); };
    /* faces of the old triangles: flood across edges that are not old edges */
    mvec<int> comp(no, -1), face_of, stack;
    for (int s0 = 0; s0 < no; s0++) {
        if (comp[s0] >= 0) continue;
        int c = (int)face_of.size();
        face_of.push_back(-1);
        stack.assign(1, s0);
        comp[s0] = c;
        int big = s0;
        double big_area = -1;
        while (!stack.empty()) {
            int t = stack.back();
            stack.pop_back();
            double ar = cross(at(otri[3 * t + 1]) - at(otri[3 * t]), at(otri[3 * t + 2]) - at(otri[3 * t]));
            if (ar > big_area) { big_area = ar; big = t; }
            for (int k = 0; k < 3; k++) {
                int u = onbr[3 * t + k];
                if (u < 0 || comp[u] >= 0 || (oseg[3 * t + k] >= 0 && oseg[3 * t + k] < nke)) continue;
                comp[u] = c;
                stack.push_back(u);
            }
        }
        Vec2 z = (1.0 / 3) * (at(otri[3 * big]) + at(otri[3 * big + 1]) + at(otri[3 * big + 2]));
        for (int t : K) {
            const int *q = &m.tri[3 * t];
            if (orient(m.img[q[0]], m.img[q[1]], z) > 0 && orient(m.img[q[1]], m.img[q[2]], z) > 0 &&
                orient(m.img[q[2]], m.img[q[0]], z) > 0) {
                face_of[c] = t;
                break;
            }
        }
    }
    /* each old triangle is exactly one face (the cuts inside it leave its interior connected):
     * a face lost to rounding, or two faces found in one triangle, and the cut is refused */
    {
        mvec<int> hits(nt, 0);
        for (int f : face_of)
            if (f >= 0) hits[f]++;
        for (int t : K)
            if (hits[t] != 1) return false;
    }
    mvec<int> face_at(nvo, -1);
    for (int t = 0; t < no; t++)
        if (face_of[comp[t]] >= 0)
            for (int k = 0; k < 3; k++) face_at[otri[3 * t + k]] = face_of[comp[t]];
    for (int i = 0; i < nk; i++)
        if (face_at[i] < 0) return false;
    mvec<Vec2> osrc(nvo), oimg(nvo);
    for (int i = 0; i < nvo; i++) {
        if (face_at[i] < 0) continue;
        Vec2 x = at(i);
        int sg = i >= np ? T.vseg[i] : -1;
        if (i < nk) {
            osrc[i] = m.src[local[i]];
        } else if (sg >= 0 && sg < nke) {
            int ga = local[segs[2 * sg]], gb = local[segs[2 * sg + 1]];
            Vec2 d = m.img[gb] - m.img[ga];
            double tpar = dot(x - m.img[ga], d) / dot(d, d);
            osrc[i] = lerp(m.src[ga], m.src[gb], std::max(0.0, std::min(1.0, tpar)));
        } else {
            const int *q = &m.tri[3 * face_at[i]];
            osrc[i] = carry(m.img[q[0]], m.img[q[1]], m.img[q[2]], x, m.src[q[0]], m.src[q[1]], m.src[q[2]]);
        }
        oimg[i] = move(x, i == lv ? -2 : (i < np ? cutter_of[i] : -1));
    }
    /* exact checks, then the splice; the kept faces must tile K exactly (none lost) */
    mvec<int> keep;
    double area_k = 0, area_kept = 0;
    for (int t : K) area_k += cross(m.img[m.tri[3 * t + 1]] - m.img[m.tri[3 * t]], m.img[m.tri[3 * t + 2]] - m.img[m.tri[3 * t]]);
    for (int t = 0; t < no; t++) {
        if (face_of[comp[t]] < 0) continue;
        const int *q = &otri[3 * t];
        if (orient(osrc[q[0]], osrc[q[1]], osrc[q[2]]) <= 0 || orient(oimg[q[0]], oimg[q[1]], oimg[q[2]]) <= 0) return false;
        area_kept += cross(at(q[1]) - at(q[0]), at(q[2]) - at(q[0]));
        keep.push_back(t);
    }
    if (!(std::fabs(area_kept - area_k) <= 1e-9 * area_k)) return false;
    mvec<int> gid(nvo, -1);
    for (int i = 0; i < nk; i++) gid[i] = local[i];
    for (int t : keep)
        for (int k = 0; k < 3; k++) {
            int i = otri[3 * t + k];
            if (gid[i] >= 0) continue;
            gid[i] = (int)m.src.size();
            m.src.push_back(osrc[i]);
            m.img.push_back(oimg[i]);
            m.locked.push_back(0);
            m.vedge.push_back(-1);
        }
    for (int i = 0; i < nk; i++) m.img[local[i]] = oimg[i];
    mvec<char> gone(nt, 0);
    for (int t : K) gone[t] = 1;
    mvec<int> tri2, patch2;
    for (int t = 0; t < nt; t++) {
        if (gone[t]) continue;
        for (int k = 0; k < 3; k++) tri2.push_back(m.tri[3 * t + k]);
        patch2.push_back(m.patch[t]);
    }
    for (int t : keep) {
        for (int k = 0; k < 3; k++) tri2.push_back(gid[otri[3 * t + k]]);
        patch2.push_back(m.patch[face_of[comp[t]]]);
    }
    m.tri.swap(tri2);
    m.patch.swap(patch2);
    return true;
}

/* The fan map of one piece: v goes from a to b inside the convex CCW hexagon R; the fan of R
 * from a onto the fan from b, the identity outside R. */
struct FanMove {
    Vec2 a, b;
    const Vec2 *R;
    Vec2 operator()(Vec2 x, int c) const {
        if (c == -2) return b;
        if (c >= 0) return x; /* R's corners stay */
        for (int k = 0; k < 6; k++)
            if (orient(R[k], R[(k + 1) % 6], x) <= 0) return x;
        for (int k = 0; k < 6; k++) {
            Vec2 r0 = R[k], r1 = R[(k + 1) % 6];
            if (orient(a, r0, x) < 0 || orient(a, r1, x) > 0) continue;
            return carry(a, r0, r1, x, b, r0, r1);
        }
        return x;
    }
};

/* Pushes the point (ps in the source, pd in the target) into the mesh. The pieces are first
 * composed on a small mesh of their own (the tube: the union of their hexagons), and the
 * image mesh is cut by the tube's final triangulation once, so the cuts of one piece are not
 * cut again by the next. False when no path or no piece works; the mesh may then be half
 * pushed, and the caller gives the map up. */
template <class FeatureEdge>
bool push_point(PushMesh &m, Vec2 ps, Vec2 pd, const FeatureEdge &feature) {
    int v = push_insert(m, ps);
    if (v < 0) return false;
    /* a path of triangles from v's star to the one holding pd, across edges on no feature */
    mvec<int> nb = edge_neighbours(m.tri);
    int nt = (int)m.tri.size() / 3;
    for (int t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++)
            if (same(m.img[m.tri[3 * t + k]], pd) && m.tri[3 * t + k] != v) return false;
    mvec<int> from(nt, -2), queue;
    for (int t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++)
            if (m.tri[3 * t + k] == v) { from[t] = -1; queue.push_back(t); }
    auto holds = [&](int t) {
        const int *q = &m.tri[3 * t];
        return orient(m.img[q[0]], m.img[q[1]], pd) >= 0 && orient(m.img[q[1]], m.img[q[2]], pd) >= 0 &&
               orient(m.img[q[2]], m.img[q[0]], pd) >= 0;
    };
    int goal = -1;
    for (size_t h = 0; h < queue.size() && goal < 0; h++) {
        int t = queue[h];
        if (holds(t)) { goal = t; break; }
        for (int k = 0; k < 3; k++) {
            int a = m.tri[3 * t + k], c = m.tri[3 * t + nx3(k)], u = nb[3 * t + k];
            if (u < 0 || from[u] != -2 || a == v || c == v || feature(a, c)) continue;
            from[u] = t;
            queue.push_back(u);
        }
    }
    if (goal < 0) return false;
    mvec<int> path;
    for (int t = goal; t >= 0; t = from[t]) path.push_back(t);
    std::reverse(path.begin(), path.end());
    /* the way: v -> midpoints of the shared edges -> pd, each step inside one path triangle */
    mvec<Vec2> way = {m.img[v]};
    mvec<double> room;
    for (size_t i = 0; i < path.size(); i++) {
        const int *q = &m.tri[3 * path[i]];
        room.push_back(std::min(norm(m.img[q[1]] - m.img[q[0]]), std::min(norm(m.img[q[2]] - m.img[q[1]]), norm(m.img[q[0]] - m.img[q[2]]))));
        if (i + 1 < path.size())
            for (int k = 0; k < 3; k++)
                if (nb[3 * path[i] + k] == path[i + 1]) way.push_back(0.5 * (m.img[q[k]] + m.img[q[nx3(k)]]));
    }
    way.push_back(pd);
    /* the pieces, greedy: the farthest way point a straight piece reaches with a hexagon free of
     * features, as wide as they let it be (a thin one would leave slivers) */
    struct Piece {
        Vec2 a, b, R[6];
    };
    if (way.size() > 4096) return false; /* bounded effort: a push crosses a few thousand triangles at most */
    mvec<Piece> pieces;
    Vec2 at = m.img[v];
    TriGrid G;
    grid_build(G, m.img, m.tri);
    mvec<int> seen(nt, 0);
    int stamp = 0;
    for (size_t i = 0; i + 1 < way.size();) {
        bool done = false;
        for (size_t j = std::min(way.size() - 1, i + 48); j > i && !done; j--) {
            Vec2 a = at, b = way[j];
            double len = norm(b - a);
            if (!(len > 0)) { i = j; done = true; break; }
            Vec2 u = (1.0 / len) * (b - a), n = {-u.y, u.x};
            double floor_s = j == i + 1 ? 0.25 * std::min(len, room[i]) / 64 : len / 16;
            for (double s = 0.25 * len; s >= floor_s && !done; s *= 0.7) {
                /* skewed so that no spoke from v runs along the path or across it at a right
                 * angle: the last piece's fan meets v there, and a spoke along one of its
                 * edges would overlap it */
                Piece P;
                P.a = a;
                P.b = b;
                Vec2 R[6] = {a - s * u + 0.5 * s * n, a - 0.25 * s * u - s * n, b + 0.25 * s * u - s * n,
                             b + s * u - 0.5 * s * n, b + 0.25 * s * u + s * n, a - 0.25 * s * u + s * n};
                if (orient(R[0], R[1], R[2]) < 0) std::reverse(R, R + 6);
                if (!region_free(m, v, R, 6, feature, G, seen, ++stamp)) continue;
                std::copy(R, R + 6, P.R);
                pieces.push_back(P);
                at = b;
                i = j;
                done = true;
            }
        }
        if (!done) return false;
    }
    /* the tube: the pieces composed on a mesh of their own, first a box round them all (v its
     * vertex 0); each piece cuts in its hexagon and spokes once */
    double bx0 = m.img[v].x, by0 = m.img[v].y, bx1 = bx0, by1 = by0;
    for (const Piece &P : pieces)
        for (Vec2 c : P.R) {
            bx0 = std::min(bx0, c.x); bx1 = std::max(bx1, c.x);
            by0 = std::min(by0, c.y); by1 = std::max(by1, c.y);
        }
    double pad = 0.1 * std::max(bx1 - bx0, by1 - by0);
    mvec<Vec2> tsrc = {m.img[v], {bx0 - pad, by0 - pad}, {bx1 + pad, by0 - pad}, {bx1 + pad, by1 + pad}, {bx0 - pad, by1 + pad}};
    mvec<int> ttri = {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 1};
    mvec<Vec2> timg(tsrc.begin(), tsrc.end());
    mvec<int> tube_patch(4, 0), tvedge(5, -1);
    mvec<char> tlocked(5, 0);
    PushMesh tube{ttri, tube_patch, tsrc, timg, tlocked, tvedge};
    /* one piece: its hexagon and spokes cut into a mesh, the fan map applied */
    auto piece_into = [](PushMesh &into, int w, const Piece &P) {
        mvec<Vec2> cp(P.R, P.R + 6);
        mvec<int> cs;
        for (int k = 0; k < 6; k++) {
            cs.push_back(k);
            cs.push_back((k + 1) % 6);
            cs.push_back(-1);
            cs.push_back(k);
        }
        FanMove fan{P.a, P.b, P.R};
        return cut_and_map(into, w, cp, cs, fan);
    };
    /* where the tube's composite does not cut in cleanly (slivers of an earlier push nearby),
     * the pieces go into the mesh one by one instead */
    auto piece_by_piece = [&]() {
        for (const Piece &P : pieces)
            if (!piece_into(m, v, P)) return false;
        m.locked[v] = 1;
        return true;
    };
    for (const Piece &P : pieces)
        if (!piece_into(tube, 0, P)) return piece_by_piece();
    /* the image mesh cut by the tube's triangles that moved (the rest is the identity), then
     * moved by them */
    mvec<int> cs;
    mvec<char> moved(ttri.size() / 3, 0);
    for (size_t t = 0; t < ttri.size(); t += 3)
        for (int k = 0; k < 3; k++)
            if (!same(tsrc[ttri[t + k]], timg[ttri[t + k]])) moved[t / 3] = 1;
    {
        /* an edge between two moved triangles on which the composite is the same affine map
         * needs no cut: a piece's fan sector keeps every earlier cut inside it, all on one map */
        int ntt = (int)ttri.size() / 3;
        mvec<Affine> amap(ntt);
        for (int t = 0; t < ntt; t++)
            if (moved[t])
                amap[t] = affine_from(tsrc[ttri[3 * t]], tsrc[ttri[3 * t + 1]], tsrc[ttri[3 * t + 2]], timg[ttri[3 * t]],
                                      timg[ttri[3 * t + 1]], timg[ttri[3 * t + 2]]);
        mvec<int> tnb = edge_neighbours(ttri);
        auto same_map = [&](int t, int u) {
            if (u < 0 || !moved[u]) return false;
            double scale = 1;
            for (int c = 0; c < 6; c++) scale = std::max(scale, std::fabs(amap[t].m[c]));
            for (int c = 0; c < 6; c++)
                if (!(std::fabs(amap[t].m[c] - amap[u].m[c]) <= 1e-12 * scale)) return false;
            return true;
        };
        mvec<uint64_t> keys;
        for (int t = 0; t < ntt; t++)
            if (moved[t])
                for (int k = 0; k < 3; k++)
                    if (!same_map(t, tnb[3 * t + k])) keys.push_back(ukey(ttri[3 * t + k], ttri[3 * t + nx3(k)]));
        std::sort(keys.begin(), keys.end());
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
        for (uint64_t k : keys) {
            cs.push_back((int)(k >> 32));
            cs.push_back((int)(k & 0xffffffffu));
        }
    }
    /* cutter points: the tube vertices those edges use (v, vertex 0, is the mesh's own v) */
    mvec<int> cut_of(tsrc.size(), -1), tube_of;
    mvec<Vec2> cp;
    for (int &i : cs) {
        if (i == 0) { i = -1; continue; }
        if (cut_of[i] < 0) {
            cut_of[i] = (int)cp.size();
            cp.push_back(tsrc[i]);
            tube_of.push_back(i);
        }
        i = cut_of[i];
    }
    auto through_tube = [&](Vec2 x, int c) -> Vec2 {
        if (c == -2) return timg[0];
        if (c >= 0) return timg[tube_of[c]];
        for (size_t t = 0; t < ttri.size(); t += 3) {
            if (!moved[t / 3]) continue;
            Vec2 p0 = tsrc[ttri[t]], p1 = tsrc[ttri[t + 1]], p2 = tsrc[ttri[t + 2]];
            if (orient(p0, p1, x) < 0 || orient(p1, p2, x) < 0 || orient(p2, p0, x) < 0) continue;
            return carry(p0, p1, p2, x, timg[ttri[t]], timg[ttri[t + 1]], timg[ttri[t + 2]]);
        }
        return x;
    };
    if (!cut_and_map(m, v, cp, cs, through_tube)) return piece_by_piece();
    m.locked[v] = 1;
    return true;
}

/* The triangles a frame rasterises. A triangular patch whose dense vertices all lie where its
 * corners' affine map puts them (every triangular patch of the direct mode, and the disk mode's
 * affine fallbacks) is one affine map: a frame draws it as its coarse triangle, which samples
 * the same source and target points (to rounding) and spares the per-triangle work of its
 * dense triangles (some 70 a patch at 10k dense vertices). The frame's triangles must still
 * tile the shape exactly once after snapping, so a coarse edge is one straight edge only where
 * the patches on both sides draw it so; beside a patch drawn dense (a loop's interior, a
 * patch that L3 or a travelling point reshaped) it is the seam's dense vertices, fanned from
 * the opposite corner. A patch with two such sides is drawn dense itself, and so on until
 * nothing changes. Left empty (the dense mesh is drawn) when no patch gains. It relies on the
 * frames' linear vertex paths: a patch affine at both ends is affine at every t (a path that
 * bends per vertex, as-rigid-as-possible say, must draw the dense mesh). */
void make_render_triangles(morph_map &M) {
    M.render_tri.clear();
    M.render_owner.clear();
    const mvec<int> &tri = M.tri[0], &patch = M.patch[0], &ctri = M.ctri, &cpatch = M.cpatch;
    const mvec<Vec2> &xy = M.xy[0], &img = M.mapped[0];
    const int nt = (int)tri.size() / 3, nc = (int)ctri.size() / 3, nv = (int)xy.size();
    if (nt == 0 || nc == 0) return;
    int np = 0;
    for (int q : patch) np = std::max(np, q + 1);
    for (int q : cpatch) np = std::max(np, q + 1);
    /* the dense triangles' orientation (one for all, as the build checked) */
    const int sign = orient(xy[tri[0]], xy[tri[1]], xy[tri[2]]);
    if (sign == 0) return;
    mvec<int> coarse_of((size_t)np, -1), ncoarse((size_t)np, 0);
    for (int t = 0; t < nc; t++)
        if (cpatch[t] >= 0) {
            ncoarse[(size_t)cpatch[t]]++;
            coarse_of[(size_t)cpatch[t]] = t;
        }
    /* corners in the dense triangles' orientation; a candidate has one coarse triangle whose
     * corners are dense vertices at its samples' positions */
    mvec<int> corner(3 * (size_t)np, -1);
    mvec<Affine> affine((size_t)np);
    mvec<char> dense((size_t)np, 1);
    for (int q = 0; q < np; q++) {
        const int t = coarse_of[(size_t)q];
        if (ncoarse[(size_t)q] != 1) continue;
        int c[3] = {ctri[3 * (size_t)t], ctri[3 * (size_t)t + 1], ctri[3 * (size_t)t + 2]};
        bool ok = true;
        for (int k = 0; k < 3; k++)
            ok = ok && c[k] >= 0 && c[k] < nv && (size_t)c[k] < M.cs.size() && same(xy[c[k]], M.cs[c[k]]) && same(img[c[k]], M.cd[c[k]]);
        if (!ok) continue;
        const int o = orient(xy[c[0]], xy[c[1]], xy[c[2]]);
        if (o == 0 || orient(img[c[0]], img[c[1]], img[c[2]]) != o) continue;
        if (o != sign) std::swap(c[1], c[2]);
        for (int k = 0; k < 3; k++) corner[3 * (size_t)q + k] = c[k];
        affine[(size_t)q] = affine_from(xy[c[0]], xy[c[1]], xy[c[2]], img[c[0]], img[c[1]], img[c[2]]);
        dense[(size_t)q] = 0;
    }
    for (int t = 0; t < nt; t++) {
        const int q = patch[t];
        if (q < 0 || dense[(size_t)q]) continue;
        for (int k = 0; k < 3; k++) {
            const int v = tri[3 * (size_t)t + k];
            const Vec2 want = img[v], got = affine[(size_t)q].apply(xy[v]);
            const double tol = 1e-9 * (1 + std::max(std::fabs(want.x), std::fabs(want.y)));
            if (!(std::fabs(got.x - want.x) <= tol && std::fabs(got.y - want.y) <= tol)) dense[(size_t)q] = 1;
        }
    }
    /* the coarse edges' neighbours: side k of a candidate runs from corner k to corner k + 1 */
    mvec<std::pair<uint64_t, int>> sides;
    sides.reserve(3 * (size_t)nc);
    for (int t = 0; t < nc; t++)
        for (int k = 0; k < 3; k++) sides.push_back({ukey(ctri[3 * (size_t)t + k], ctri[3 * (size_t)t + (k + 1) % 3]), t});
    std::sort(sides.begin(), sides.end());
    auto across = [&](int q, int k) -> int { /* the patch across side k of candidate q, or -1 */
        const uint64_t key = ukey(corner[3 * (size_t)q + k], corner[3 * (size_t)q + (k + 1) % 3]);
        auto it = std::lower_bound(sides.begin(), sides.end(), std::make_pair(key, -1));
        for (; it != sides.end() && it->first == key; ++it)
            if (cpatch[it->second] != q) return cpatch[it->second];
        return -1;
    };
    mvec<int> fan_side((size_t)np, -1); /* the side drawn by its seam's dense vertices, or -1 */
    mvec<int> chain_start((size_t)np + 1, 0), chain;
    for (bool changed = true; changed;) {
        changed = false;
        for (int q = 0; q < np; q++) {
            if (dense[(size_t)q]) continue;
            int n = 0, side = -1;
            for (int k = 0; k < 3; k++) {
                const int r = across(q, k);
                if (r >= 0 && dense[(size_t)r]) n++, side = k;
            }
            if (n >= 2) { dense[(size_t)q] = 1; changed = true; }
            fan_side[(size_t)q] = n == 1 ? side : -1;
        }
        if (changed) continue;
        /* the seams to fan: the patch's boundary edges, followed from the side's first corner */
        mvec<int> slot((size_t)np, -1), count, start, tris;
        int nslots = 0;
        for (int q = 0; q < np; q++)
            if (!dense[(size_t)q] && fan_side[(size_t)q] >= 0) slot[(size_t)q] = nslots++;
        if (nslots == 0) break;
        count.assign((size_t)nslots + 1, 0);
        for (int t = 0; t < nt; t++)
            if (patch[t] >= 0 && slot[(size_t)patch[t]] >= 0) count[(size_t)slot[(size_t)patch[t]] + 1]++;
        for (int i = 0; i < nslots; i++) count[(size_t)i + 1] += count[(size_t)i];
        start = count;
        tris.resize((size_t)count[(size_t)nslots]);
        for (int t = 0; t < nt; t++)
            if (patch[t] >= 0 && slot[(size_t)patch[t]] >= 0) tris[(size_t)start[(size_t)slot[(size_t)patch[t]]]++] = t;
        chain.clear();
        chain_start.assign((size_t)np + 1, 0);
        mvec<std::pair<uint64_t, std::pair<int, int>>> half;
        for (int q = 0; q < np; q++) {
            chain_start[(size_t)q] = (int)chain.size();
            const int i = slot[(size_t)q];
            if (i < 0) continue;
            half.clear();
            for (int j = count[(size_t)i]; j < count[(size_t)i + 1]; j++)
                for (int k = 0; k < 3; k++) {
                    const int a = tri[3 * (size_t)tris[(size_t)j] + k], b = tri[3 * (size_t)tris[(size_t)j] + (k + 1) % 3];
                    half.push_back({ukey(a, b), {a, b}});
                }
            std::sort(half.begin(), half.end());
            mvec<std::pair<int, int>> rim; /* (from, to), the patch's inside on the left */
            for (size_t j = 0; j < half.size();) {
                size_t e = j;
                while (e < half.size() && half[e].first == half[j].first) e++;
                if (e - j == 1) rim.push_back(half[j].second);
                j = e;
            }
            std::sort(rim.begin(), rim.end());
            const int k = fan_side[(size_t)q];
            const int from = corner[3 * (size_t)q + k], to = corner[3 * (size_t)q + (k + 1) % 3], apex = corner[3 * (size_t)q + (k + 2) % 3];
            bool ok = true;
            chain.push_back(from);
            for (int v = from, steps = 0; v != to && ok; steps++) {
                auto it = std::lower_bound(rim.begin(), rim.end(), std::make_pair(v, std::numeric_limits<int>::min()));
                ok = it != rim.end() && it->first == v && (it + 1 == rim.end() || (it + 1)->first != v) && steps < (int)rim.size();
                if (!ok) break;
                v = it->second;
                ok = v != apex;
                chain.push_back(v);
            }
            if (!ok) {
                chain.resize((size_t)chain_start[(size_t)q]);
                dense[(size_t)q] = 1;
                changed = true;
            }
        }
        chain_start[(size_t)np] = (int)chain.size();
    }
    /* the frame's triangles: dense patches' dense triangles in mesh order, then one triangle or
     * one fan a patch; an outline edge's owner is its dense triangle's frame triangle, or the
     * first of its patch's (one affine map) */
    size_t kept = 0;
    for (int t = 0; t < nt; t++) kept += patch[t] < 0 || dense[(size_t)patch[t]];
    size_t total = kept;
    for (int q = 0; q < np; q++)
        if (!dense[(size_t)q]) total += fan_side[(size_t)q] >= 0 ? (size_t)(chain_start[(size_t)q + 1] - chain_start[(size_t)q] - 1) : 1;
    if (total >= (size_t)nt) return; /* nothing gained */
    mvec<int> frame_of_dense((size_t)nt, -1), first_of_patch((size_t)np, -1);
    M.render_tri.reserve(3 * total);
    for (int t = 0; t < nt; t++) {
        if (patch[t] >= 0 && !dense[(size_t)patch[t]]) continue;
        frame_of_dense[(size_t)t] = (int)(M.render_tri.size() / 3);
        for (int k = 0; k < 3; k++) M.render_tri.push_back(tri[3 * (size_t)t + k]);
    }
    for (int q = 0; q < np; q++) {
        if (dense[(size_t)q]) continue;
        first_of_patch[(size_t)q] = (int)(M.render_tri.size() / 3);
        const int *c = &corner[3 * (size_t)q];
        const int k = fan_side[(size_t)q];
        if (k < 0) {
            M.render_tri.insert(M.render_tri.end(), c, c + 3);
            continue;
        }
        const int apex = c[(k + 2) % 3];
        for (int j = chain_start[(size_t)q]; j + 1 < chain_start[(size_t)q + 1]; j++) {
            M.render_tri.push_back(apex);
            M.render_tri.push_back(chain[(size_t)j]);
            M.render_tri.push_back(chain[(size_t)j + 1]);
        }
    }
    M.render_owner.resize(M.outline.size() / 3);
    for (size_t i = 0; i < M.render_owner.size(); i++) {
        const int t = M.outline[3 * i + 2];
        M.render_owner[i] = frame_of_dense[(size_t)t] >= 0 ? frame_of_dense[(size_t)t] : first_of_patch[(size_t)patch[t]];
    }
}

/* ---- the map build ---------------------------------------------------------------------------
 * build_map is a short driver over the stages of one Build: validate and sample the shapes,
 * triangulate the source samples (the coarse mesh), repair what folds in the target (L1: flips,
 * then the target's own CDT; L2: polygon patches), refine the dense source mesh, map every patch
 * (the direct mode's affine maps, the disk mode's harmonic composites, L3 on polygon patches),
 * untangle what still folds (L3 on the whole mesh), push travelling points in, store the meshes
 * in the map, then fill the figures and check the guarantees.
 *
 * Each stage is a member function of Build that fills the group of fields headed by its name and
 * reads only the groups above it. A stage that fails sets the diagnostic and returns its status;
 * the driver returns that status at once (the caller frees the half-built map).
 *
 * Invariants between stages: after `repair` every coarse triangle of a triangular patch is
 * positive in the target or counted in coarse_left for L3; after `dense_mesh` the samples are
 * dense vertices 0 .. ns-1 and every dense triangle has a patch; after `map_patches` smap holds
 * every source dense vertex's target position, and the target mesh is either the image of the
 * source mesh (image, nothing stored) or written out in dxy/dtri; after `untangle_folds` no
 * triangle folds on either side unless the build fails. */

/* A patch's working arrays, kept from patch to patch (a build has hundreds of small patches:
 * allocating and growing these for each made thousands of allocations). */
struct PatchWork {
    mvec<int> ring;    /* the rim: dense seam vertices, counter-clockwise in the source */
    mvec<int> sverts;  /* the source patch mesh's vertices (global ids): ring first, interior after */
    int nring = 0;     /* ring size */
    int nlt = 0;       /* target patch mesh's vertex count */
    LocalMesh Ls, Lt;  /* source and target patch meshes in local numbering */
    LocalMesh Gs, Gt;  /* their disk maps (disk mode, polygon patches) */
    mvec<Vec2> tring;  /* the ring's target positions */
    Affine Fwd = {}, Inv = {}; /* a triangular patch's affine map and its inverse */
    bool folded = false;    /* a triangle L2 could not repair (inverted in the target) */
    bool direct_ok = false; /* the target patch mesh came without a target CDT */
    mvec<Vec2> tsrc;   /* source position of each target-patch vertex */
    mvec<Vec2> sdst;   /* target position of each source-patch vertex */
    /* scratch */
    mvec<int> rs, gid;
    mvec<Vec2> ps, img, tp;
    mvec<char> fs, fixed_t, fixed_s;
    mvec<double> ang;
};

struct Build {
    Build(const morph_shape *src_, const morph_shape *dst_, const BuildOptions &O_, morph_map *M_, morph_diagnostic *diag_,
          const mvec<PushedPoint> *pushes_)
        : src(src_), dst(dst_), O(O_), M(M_), diag(diag_), pushes(pushes_), npush(pushes_ ? (int)pushes_->size() : 0),
          disk(O_.mode == MORPH_MAP_DISK), stri(M_->tri[0]), spatch(M_->patch[0]), sxy(M_->xy[0]), smap(M_->mapped[0]),
          dxy(M_->xy[1]), dmap(M_->mapped[1]), dtri(M_->tri[1]), dpatch(M_->patch[1]) {
        ctx.opt = &O;
        t0 = now_ms();
        std::memset(&coarse_report, 0, sizeof coarse_report);
    }

    /* ---- the call ---- */
    const morph_shape *src, *dst;
    const BuildOptions &O;
    morph_map *M;
    morph_diagnostic *diag;
    const mvec<PushedPoint> *pushes; /* travelling points to push in (a retry), or null */
    int npush;
    bool disk; /* the disk mode (else the direct mode) */
    BuildCtx ctx;
    double t0 = 0, t1 = 0, t2 = 0, t3 = 0; /* starts of the build, coarse, dense and patch stages */

    /* ---- sample, validate ---- */
    Sampled S;  /* both sides' samples and each constraint's chain of them */
    int ns = 0; /* samples (travelling points not among them) */

    /* ---- coarse mesh ---- */
    mvec<int> ctris, ccon;     /* coarse triangles (sample ids) and each edge's constraint piece (-1: none) */
    mvec<int> segs, seg_owner; /* constraint pieces (two samples each) and the constraint of each */
    mvec<char> bounding;       /* per piece: on an outline */
    mvec<std::pair<uint64_t, int>> ckey; /* constraint pieces by their samples' key */

    /* ---- repair ---- */
    Coarse C;                       /* the coarse mesh and its patches, after L1 and L2 */
    morph_diagnostic coarse_report; /* the fold report, given only if L3 fails too */
    int coarse_left = 0;            /* coarse triangles L1 and L2 left folded, for L3 */

    /* ---- dense mesh ---- */
    int ne = 0;                    /* coarse edges */
    int nv = 0, nt = 0;            /* source dense vertices and triangles (as the later stages change them) */
    mvec<int> dvseg;               /* per dense vertex: the coarse edge it lies on (-1: inside a patch) */
    mvec<double> dvt;              /* and its parameter along that edge */
    mvec<std::pair<uint64_t, int>> ekey; /* coarse edges by their corners' key */
    mvec<int> &stri, &spatch;      /* the map's source dense mesh: triangles, the patch of each */
    mvec<Vec2> &sxy;               /* and its vertices */
    morph_status fill_status = MORPH_OK; /* a region in no patch (flood_patches) */
    bool outline_stale = false;    /* the source mesh changed since its outline was written */

    /* ---- patch maps ---- */
    mvec<Vec2> &smap;              /* target position of each source dense vertex */
    mvec<Vec2> &dxy, &dmap;        /* the target dense mesh (when not the image): vertices, their sources */
    mvec<int> &dtri, &dpatch;      /* its triangles and their patches */
    bool image = true;             /* the target mesh is the image of the source mesh, so not stored */
    size_t room_v = 0, room_t = 0; /* the target mesh's reserve */
    int np = 0;                    /* patches */
    mvec<char> seam;               /* per dense vertex: on a coarse edge (or a sample) */
    mvec<int> edge_start;          /* coarse edge e's dense vertices are on_edge[edge_start[e] .. edge_start[e + 1]) */
    mvec<std::pair<double, int>> on_edge; /* (parameter, vertex), by parameter */
    mvec<char> locked;             /* what the untangler may not move: samples and vertices on features */
    mvec<int> vedge;               /* dvseg, following the renumberings of the later stages */
    mvec<int> pstart, plist;       /* patch p's dense triangles are plist[pstart[p] .. pstart[p + 1]) */
    mvec<int> tid;                 /* a seam vertex's id in the target mesh */
    mvec<int> local_of;            /* a dense vertex's id in the current patch mesh (-1 between patches) */
    Cdt patch_cdt;                 /* reused by every target patch CDT */
    mvec<int> remesh_tri, remesh_patch, gid_src; /* source patch meshes replaced by L3: triangles (global ids), patches */
    mvec<char> replaced;           /* per patch: replaced by L3 */
    PatchWork W;                   /* the current patch */

    /* ---- smooth ---- */
    SmoothStats smooth;            /* what the smoothing stage did (nothing unless O.smooth) */

    /* ---- figures ---- */
    int inv = 0;                   /* dense triangles inverted on either side */
    mvec<char> bad_patch;          /* the patches they are in */

    /* stages, in order */
    morph_status sample();
    morph_status check_target_crossings();
    morph_status check_junction_order();
    morph_status coarse_mesh();
    void index_constraint_pieces();
    int repair_l1_flips();
    void repair_l1_target_cdt();
    void repair_l2_polygons();
    morph_status report_coarse_folds();
    morph_status refine_dense(Cdt &D);
    morph_status extract_dense(Cdt &D);
    void index_seams();
    morph_status map_patches();
    void drop_replaced_patches();
    morph_status untangle_folds();
    morph_status push_points();
    morph_status smooth_map();
    void store_meshes();
    void fill_info();
    double dense_inversions();
    void fill_distortion(double g);
    double feature_error();
    void fill_costs();
    morph_status check_guarantees();

    /* one patch of map_patches */
    morph_status map_patch(int p);
    void patch_ring(const CoarsePatch &P);
    void source_patch_mesh(int p);
    morph_status target_patch_mesh(int p, const CoarsePatch &P);
    morph_status target_patch_cdt(int p, const CoarsePatch &P);
    void patch_correspondence(const CoarsePatch &P);
    void carry_disk_patch();
    bool repair_polygon_patch(int p);
    morph_status commit_patch(int p, bool remeshed);

    /* lookups and helpers the stages share */
    int con_of(int a, int b) const;
    void rebuild_con(const mvec<int> &tr, mvec<int> &con) const;
    double param(int v, int e) const;
    int edge_of(int a, int b) const;
    int coarse_edge_of(int a, int b) const;
    template <class Border, class Corner> void make_outline(int n, Border border, Corner corner);
    template <class Kept, class Nbr, class Corner> void flood_patches(int n, Kept kept, Nbr nbr, Corner corner, mvec<int> &out);
    void patches_and_outline(const SlotView &V);
    void reserve_target();
    void push_seams();
    void write_out_target(int upto);
    void list_patch(morph_diagnostic *dg, int p);
    void forget_patch() { for (int v : W.sverts) local_of[v] = -1; }
};

/* The driver: each stage in order, the first failure returned as it is. */
morph_status build_map(const morph_shape *src, const morph_shape *dst, const BuildOptions &O, morph_map *M,
                       morph_diagnostic *diag, const mvec<PushedPoint> *pushes = nullptr) {
    Build B(src, dst, O, M, diag, pushes);
    morph_status s;
    /* validate and sample */
    if ((s = B.sample()) != MORPH_OK || (s = B.check_target_crossings()) != MORPH_OK || (s = B.check_junction_order()) != MORPH_OK)
        return s;
    B.ctx.t_sampling = now_ms() - B.t0;
    /* coarse mesh and its repair (L1, L2) */
    B.t1 = now_ms();
    if ((s = B.coarse_mesh()) != MORPH_OK) return s;
    B.index_constraint_pieces();
    if (B.C.inverted_before > 0 && !O.no_repair && B.repair_l1_flips() > 0) B.repair_l1_target_cdt();
    B.repair_l2_polygons();
    if ((s = B.report_coarse_folds()) != MORPH_OK) return s;
    B.ctx.t_coarse = now_ms() - B.t1;
    /* dense mesh */
    B.t2 = now_ms();
    {
        Cdt D;
        if ((s = B.refine_dense(D)) != MORPH_OK || (s = B.extract_dense(D)) != MORPH_OK) return s;
    }
    B.ctx.t_dense = now_ms() - B.t2;
    /* patch maps, L3, travelling points */
    B.t3 = now_ms();
    B.index_seams();
    if ((s = B.map_patches()) != MORPH_OK) return s;
    B.drop_replaced_patches();
    if ((s = B.untangle_folds()) != MORPH_OK || (s = B.push_points()) != MORPH_OK) return s;
    /* smoothing, the last stage */
    if ((s = B.smooth_map()) != MORPH_OK) return s;
    B.ctx.t_compose = now_ms() - B.t3 - B.ctx.t_solve;
    /* the map */
    B.store_meshes();
    B.fill_info();
    return B.check_guarantees();
}

/* Stage "sample": every constraint sampled at the spacing, equally on both sides (travelling
 * points already left out by the caller). */
morph_status Build::sample() {
    BuildError E;
    if (!sample_shapes(src, dst, O.spacing, S, E, O.max_vertices)) {
        fill_error(diag, E, &S);
        return E.st;
    }
    ns = (int)S.s.size();
    if (ns > O.max_vertices) {
        diag_set(diag, MORPH_ERR_LIMIT, "%d samples exceed the limit of %d vertices", ns, O.max_vertices);
        return MORPH_ERR_LIMIT;
    }
    return MORPH_OK;
}

/* Validation: the target's sampled chords must not cross (the source's are checked by its CDT). */
morph_status Build::check_target_crossings() {
    mvec<SegRef> chords;
    mvec<char> closed_of(S.nc);
    mvec<int> count_of(S.nc);
    for (int c = 0; c < S.nc; c++) {
        int a0 = S.chain_start[c], m = S.chain_start[c + 1] - a0;
        closed_of[c] = S.closed[c];
        int nseg = S.kind[c] == MORPH_POINT ? 0 : (S.closed[c] ? m : m - 1);
        count_of[c] = nseg;
        for (int k = 0; k < nseg; k++) {
            int x = S.chain[a0 + k], y = S.chain[a0 + (k + 1) % m];
            chords.push_back({c, k, S.d[x], S.d[y], x, y});
        }
    }
    /* isolated points: tiny zero-length probes are not needed; they are checked below */
    int i1, i2;
    Vec2 w;
    if (find_crossing(chords, closed_of, count_of, &i1, &i2, &w)) {
        const SegRef &x = chords[i1], &y = chords[i2];
        BuildError F;
        fail(F, x.c == y.c ? MORPH_ERR_SELF_INTERSECTION : MORPH_ERR_INTERSECTING_CONSTRAINTS, x.c, 1,
             "%s %d and %s %d (dst) cross at (%g, %g) once sampled every %g px: lower the spacing or move them apart",
             kind_name(S.kind[x.c]), x.c, kind_name(S.kind[y.c]), y.c, w.x, w.y, O.spacing);
        F.c2 = y.c;
        F.seg1 = x.k;
        F.seg2 = y.k;
        F.where = w;
        fill_error(diag, F, &S);
        return F.st;
    }
    return MORPH_OK;
}

/* Validation: where three or more feature arms meet at a junction, they must meet in the same
 * cyclic order on both sides: a stroke may not swing over to the other side of its neighbours
 * there (no bijection keeps the features and reverses the order round a point). */
morph_status Build::check_junction_order() {
    struct Arm {
        int sample, constraint, other;
        double as, ad;
    };
    mvec<Arm> arms;
    for (int c = 0; c < S.nc; c++) {
        int a0 = S.chain_start[c], m = S.chain_start[c + 1] - a0;
        if (S.kind[c] == MORPH_POINT || m < 2) continue;
        for (int k = 0; k < m; k++) {
            int i = S.chain[a0 + k];
            for (int dir = -1; dir <= 1; dir += 2) {
                int q = k + dir;
                if (S.closed[c]) q = (q + m) % m;
                else if (q < 0 || q >= m) continue;
                int j = S.chain[a0 + q];
                Vec2 es = S.s[j] - S.s[i], ed = S.d[j] - S.d[i];
                arms.push_back({i, c, j, std::atan2(es.y, es.x), std::atan2(ed.y, ed.x)});
            }
        }
    }
    std::sort(arms.begin(), arms.end(), [](const Arm &x, const Arm &y) {
        return x.sample != y.sample ? x.sample < y.sample : x.as < y.as;
    });
    for (size_t a = 0; a < arms.size();) {
        size_t b = a;
        while (b < arms.size() && arms[b].sample == arms[a].sample) b++;
        size_t k = b - a;
        if (k >= 3) {
            /* the arms in source order; their rank in target order must be a rotation */
            mvec<std::pair<double, int>> by_d;
            for (size_t q = 0; q < k; q++) by_d.push_back({arms[a + q].ad, (int)q});
            std::sort(by_d.begin(), by_d.end());
            size_t start = 0;
            while (by_d[start].second != 0) start++;
            bool same_order = true;
            for (size_t q = 0; q < k && same_order; q++)
                if (by_d[(start + q) % k].second != (int)q) same_order = false;
            if (!same_order) {
                const Arm &x = arms[a];
                BuildError F;
                fail(F, MORPH_ERR_TOPOLOGY, x.constraint, 1,
                     "the %d feature arms meeting at (%g, %g) (src) go round it in another order on the target: "
                     "a feature there crosses over to the other side of its neighbours",
                     (int)k, S.s[x.sample].x, S.s[x.sample].y);
                for (size_t q = 1; q < k; q++)
                    if (arms[a + q].constraint != x.constraint) { F.c2 = arms[a + q].constraint; break; }
                F.where = S.s[x.sample];
                fill_error(diag, F, &S);
                return F.st;
            }
        }
        a = b;
    }
    return MORPH_OK;
}

/* Stage "coarse mesh": the CDT of the source samples with every constraint piece as a segment.
 * Samples of two features that coincide (they touch where neither ends), pieces that cross, a
 * sample that the coarse sampling left outside the outline, and a region too big for the vertex
 * limit are refused here, each naming the constraints. */
morph_status Build::coarse_mesh() {
    {
        Cdt cdt;
        CdtResult r;
        morph_status s = coarse_cdt(S, 0, cdt, segs, bounding, seg_owner, r);
        if (s == MORPH_OK && cdt.num_duplicates > 0) {
            for (int i = 0; i < ns; i++)
                if (cdt.vertex_of_point[i] != i) {
                    int j = cdt.vertex_of_point[i];
                    int ci = -1, cj = -1;
                    for (int c = 0; c < S.nc; c++)
                        for (int k = S.chain_start[c]; k < S.chain_start[c + 1]; k++) {
                            if (S.chain[k] == i) ci = c;
                            if (S.chain[k] == j) cj = c;
                        }
                    BuildError F;
                    fail(F, MORPH_ERR_INTERSECTING_CONSTRAINTS, cj, 0,
                         "%s %d and %s %d (src) touch at (%g, %g) where neither ends: features may meet only where a stroke "
                         "ends or a point sits",
                         cj >= 0 ? kind_name(S.kind[cj]) : "constraint", cj, ci >= 0 ? kind_name(S.kind[ci]) : "constraint", ci,
                         S.s[i].x, S.s[i].y);
                    F.c2 = ci;
                    F.where = S.s[i];
                    fill_error(diag, F, &S);
                    return F.st;
                }
        }
        if (s != MORPH_OK) {
            BuildError F;
            if (s == MORPH_ERR_INTERSECTING_CONSTRAINTS) {
                int ca = seg_owner[r.bad_a], cb = seg_owner[r.bad_b];
                Vec2 w = r.where;
                fail(F, ca == cb ? MORPH_ERR_SELF_INTERSECTION : s, ca, 0,
                     "%s %d and %s %d (src) cross at (%g, %g) once sampled every %g px: lower the spacing or move them apart",
                     kind_name(S.kind[ca]), ca, kind_name(S.kind[cb]), cb, w.x, w.y, O.spacing);
                F.c2 = cb;
                F.where = w;
            } else {
                fail(F, s, -1, 0, "coarse triangulation of the source samples failed: %s", morph_status_string(s));
            }
            fill_error(diag, F, &S);
            return F.st;
        }
        cdt.extract(ctris, nullptr, nullptr, &ccon);
    }
    /* Validation saw the drawn curves; a coarse sampling cuts corners, and a feature near a corner
     * can end up outside the sampled outline (or inside a sampled hole). Such a sample is in no
     * inside triangle, and the map could not reach it. */
    {
        mvec<char> used(ns, 0);
        for (int v : ctris) used[v] = 1;
        for (int c = 0; c < S.nc; c++)
            for (int k = S.chain_start[c]; k < S.chain_start[c + 1]; k++) {
                int i = S.chain[k];
                if (used[i]) continue;
                BuildError F;
                fail(F, MORPH_ERR_OUTSIDE_SHAPE, c, 0,
                     "%s %d (src) at (%g, %g) is outside the outline once sampled every %g px: lower the spacing or give "
                     "the outline more samples",
                     kind_name(S.kind[c]), c, S.s[i].x, S.s[i].y, O.spacing);
                F.where = S.s[i];
                fill_error(diag, F, &S);
                return F.st;
            }
        /* Every dense triangle has at most max_area and a triangulation has more than half as
         * many vertices as triangles: a lower bound that answers at once what refinement would
         * find out only after filling memory. */
        double area = 0;
        for (size_t t = 0; t < ctris.size(); t += 3)
            area += 0.5 * std::fabs(cross(S.s[ctris[t + 1]] - S.s[ctris[t]], S.s[ctris[t + 2]] - S.s[ctris[t]]));
        double at_least = area / (2 * O.max_area);
        if (at_least > (double)O.max_vertices) {
            diag_set(diag, MORPH_ERR_LIMIT,
                     "the region's %g px^2 at an area bound of %g px^2 needs at least %.0f dense vertices, over the limit of %d; "
                     "raise the spacing or the area bound",
                     area, O.max_area, at_least, O.max_vertices);
            return MORPH_ERR_LIMIT;
        }
    }
    return MORPH_OK;
}

/* Constrained coarse edges by key (for repairs that change the connectivity), each coarse edge's
 * constraint piece, the patches, and the coarse triangles that invert in the target. */
void Build::index_constraint_pieces() {
    for (size_t i = 0; i < segs.size() / 2; i++) ckey.push_back({ukey(segs[2 * i], segs[2 * i + 1]), (int)i});
    std::sort(ckey.begin(), ckey.end());
    auto con_of = [&](int a, int b) -> int {
        auto it = std::lower_bound(ckey.begin(), ckey.end(), std::make_pair(ukey(a, b), -1));
        return (it != ckey.end() && it->first == ukey(a, b)) ? it->second : -1;
    };
    auto rebuild_con = [&](const mvec<int> &tr, mvec<int> &con) {
        con.assign(tr.size(), -1);
        for (size_t t = 0; t < tr.size() / 3; t++)
            for (int k = 0; k < 3; k++) con[3 * t + k] = con_of(tr[3 * t + k], tr[3 * t + nx3(k)]);
    };
    rebuild_con(ctris, ccon); /* split constraint pieces are looked up by their vertices too */
    make_patches(S, ctris, ccon, seg_owner, bounding, C);
    C.inverted_before = count_inverted(C, S, nullptr);
}

/* The constraint piece between samples a and b, or -1. */
int Build::con_of(int a, int b) const {
    auto it = std::lower_bound(ckey.begin(), ckey.end(), std::make_pair(ukey(a, b), -1));
    return (it != ckey.end() && it->first == ukey(a, b)) ? it->second : -1;
}

/* Each edge's constraint piece for triangles tr. */
void Build::rebuild_con(const mvec<int> &tr, mvec<int> &con) const {
    con.assign(tr.size(), -1);
    for (size_t t = 0; t < tr.size() / 3; t++)
        for (int k = 0; k < 3; k++) con[3 * t + k] = con_of(tr[3 * t + k], tr[3 * t + nx3(k)]);
}

/* Repair L1: flips that stay valid in the source and shrink the inverted target area, kept when
 * they fold fewer triangles. Returns the folds the flipped mesh has left. */
int Build::repair_l1_flips() {
    mvec<int> tr = ctris, con1 = ccon;
    greedy_flips(S, tr, con1);
    mvec<int> con2;
    rebuild_con(tr, con2);
    Coarse C2;
    make_patches(S, tr, con2, seg_owner, bounding, C2);
    int left = count_inverted(C2, S, nullptr);
    if (left < C.inverted_before) {
        C2.inverted_before = C.inverted_before;
        C2.fixed_by[1] = C.inverted_before - left;
        ctris = tr;
        ccon = con2;
        C = C2;
    }
    return left;
}

/* Repair L1: the target's own CDT, when it is valid in the source too (every triangle sound and
 * the angles round every inner sample closing to 2 pi) and folds nothing. */
void Build::repair_l1_target_cdt() {
    Cdt cdt;
    CdtResult r;
    mvec<int> s2, o2;
    mvec<char> b2;
    if (coarse_cdt(S, 1, cdt, s2, b2, o2, r) == MORPH_OK && cdt.num_duplicates == 0) {
        mvec<int> tt;
        cdt.extract(tt, nullptr, nullptr, nullptr);
        bool valid = true;
        for (size_t t = 0; t < tt.size() / 3 && valid; t++)
            if (!sound_triangle(S.s[tt[3 * t]], S.s[tt[3 * t + 1]], S.s[tt[3 * t + 2]])) valid = false;
        /* positive triangles can still overlap around a branch point: angles must close to 2 pi */
        if (valid) {
            mvec<double> sum(S.s.size(), 0.0);
            mvec<std::pair<uint64_t, int>> ek2;
            for (size_t t = 0; t < tt.size() / 3; t++)
                for (int k = 0; k < 3; k++) {
                    int v = tt[3 * t + k];
                    Vec2 o = S.s[v], a = S.s[tt[3 * t + nx3(k)]], b = S.s[tt[3 * t + pv3(k)]];
                    sum[v] += std::atan2(cross(a - o, b - o), dot(a - o, b - o));
                    ek2.push_back({ukey(tt[3 * t + k], tt[3 * t + nx3(k)]), 0});
                }
            std::sort(ek2.begin(), ek2.end());
            mvec<char> rim(S.s.size(), 0);
            for (size_t i = 0; i < ek2.size(); i++) {
                bool single = (i == 0 || ek2[i - 1].first != ek2[i].first) &&
                              (i + 1 == ek2.size() || ek2[i + 1].first != ek2[i].first);
                if (single) rim[ek2[i].first >> 32] = rim[ek2[i].first & 0xffffffffu] = 1;
            }
            for (size_t v = 0; v < S.s.size() && valid; v++)
                if (!rim[v] && sum[v] != 0 && std::fabs(sum[v] - 2 * kPi) > 1e-6) valid = false;
        }
        if (valid && tt.size() == ctris.size()) {
            mvec<int> con3;
            rebuild_con(tt, con3);
            Coarse C3;
            make_patches(S, tt, con3, seg_owner, bounding, C3);
            if (count_inverted(C3, S, nullptr) == 0) {
                C3.inverted_before = C.inverted_before;
                C3.fixed_by[1] = C.inverted_before;
                ctris = tt;
                ccon = con3;
                C = C3;
            }
        }
    }
}

/* Repair L2: what still folds (or is a sliver) in the target grows into polygon patches, mapped
 * as one region each. */
void Build::repair_l2_polygons() {
    int unfit = 0;
    for (size_t t = 0; t < C.tri.size() / 3; t++)
        if (!C.patches[C.tri_patch[t]].polygon && !target_fine(S, C.tri, (int)t)) unfit++;
    if (!O.no_repair && unfit > 0) {
        /* L2: polygon patches around what still folds */
        mvec<char> in_poly(ctris.size() / 3, 0);
        for (size_t t = 0; t < ctris.size() / 3; t++) in_poly[t] = C.patches[C.tri_patch[t]].polygon;
        mvec<int> region_of;
        int fixed = grow_polygon_patches(S, ctris, ccon, C.tri_patch, C.patches, in_poly, region_of, 256);
        if (fixed > 0) {
            Coarse C4;
            make_patches(S, ctris, ccon, seg_owner, bounding, C4, &region_of);
            C4.inverted_before = C.inverted_before;
            for (int l = 0; l < 5; l++) C4.fixed_by[l] = C.fixed_by[l];
            C4.fixed_by[2] = fixed;
            C = C4;
        }
    }
}

/* What L1 and L2 left folded: the report (the triangles, where, a suggested move) is written
 * now, into the caller's diagnostic when repair is off (the build fails here), else into
 * coarse_report for L3's untangler on the dense mesh, given only if that fails too. */
morph_status Build::report_coarse_folds() {
    mvec<int> inv_list;
    int still = count_inverted(C, S, &inv_list);
    coarse_left = O.no_repair ? 0 : still;
    if (still > 0) {
        morph_diagnostic *dg = coarse_left > 0 ? &coarse_report : diag;
        if (dg) {
            dg->status = MORPH_ERR_FOLDOVER;
            dg->inverted_count = still;
            for (int i = 0; i < still; i++) list_triangle(diag, i, C, S, inv_list[i]);
            int t = inv_list[0];
            Vec2 c = (1.0 / 3) * (S.d[C.tri[3 * t]] + S.d[C.tri[3 * t + 1]] + S.d[C.tri[3 * t + 2]]);
            dg->x = c.x;
            dg->y = c.y;
            dg->index = t;
            int sv = -1;
            Vec2 sq = {0, 0};
            char hint[96] = "";
            if (suggest_move(C, S, inv_list, &sv, &sq)) {
                dg->suggest_sample = sv;
                dg->suggest_x = sq.x;
                dg->suggest_y = sq.y;
                std::snprintf(hint, sizeof hint, "; try moving target sample %d to (%g, %g)", sv, sq.x, sq.y);
            }
            std::snprintf(dg->message, sizeof dg->message,
                          "%d coarse triangle%s invert in the target%s (first: triangle %d of samples %d %d %d near (%g, %g))%s",
                          still, still > 1 ? "s" : "", O.no_repair ? "" : " and could not be repaired", t, C.tri[3 * t],
                          C.tri[3 * t + 1], C.tri[3 * t + 2], c.x, c.y, hint);
        }
        if (coarse_left == 0) return MORPH_ERR_FOLDOVER;
    }
    return MORPH_OK;
}

/* Stage "dense mesh", refinement: one global refined CDT of the samples with every coarse edge
 * as a constraint, so every patch's mesh shares its seams with its neighbours'. */
morph_status Build::refine_dense(Cdt &D) {
    ne = (int)C.edges.size();
    mvec<int> dseg(2 * (size_t)ne);
    mvec<char> dbound(ne);
    for (int e = 0; e < ne; e++) {
        dseg[2 * e] = C.edges[e].p;
        dseg[2 * e + 1] = C.edges[e].q;
        dbound[e] = C.edges[e].bounding;
    }
    {
        CdtSettings st;
        st.refine = true;
        st.min_angle_deg = O.min_angle;
        st.max_area = O.max_area;
        st.max_steiner = std::max(1, O.max_vertices - ns);
        /* never split below a fiftieth of the spacing: small angles between coarse edges then
         * cost a bounded number of vertices instead of a cascade */
        double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
        for (auto &q : S.s) {
            minx = std::min(minx, q.x); maxx = std::max(maxx, q.x);
            miny = std::min(miny, q.y); maxy = std::max(maxy, q.y);
        }
        double ext = std::max(maxx - minx, maxy - miny);
        if (ext > 0) st.min_edge_rel = std::max(1e-9, 0.02 * O.spacing / ext);
        CdtResult r;
        morph_status s = cdt_run(D, S.s.data(), ns, dseg.data(), ne, dbound.data(), nullptr, 0, st, r);
        if (s != MORPH_OK && s != MORPH_PARTIAL) {
            diag_set(diag, s, "dense triangulation failed: %s", morph_status_string(s));
            return s;
        }
        if (s == MORPH_PARTIAL && D.num_steiner >= st.max_steiner) {
            diag_set(diag, MORPH_ERR_LIMIT, "the dense mesh needs more than %d vertices; raise max_vertices or the area bound",
                     O.max_vertices);
            return MORPH_ERR_LIMIT;
        }
        D.release_scratch();
    }
    return MORPH_OK;
}

/* Stage "dense mesh", extraction: the kept triangles as the map's source mesh, each with its
 * patch, and the mesh's outline. Refinement numbers its vertices in the order it inserts them,
 * scattered over the region; every later stage (patches, maps, statistics, point location,
 * rendering) walks the mesh, so a mesh too big for the caches has its added vertices renumbered
 * along a Hilbert curve and its triangles by their lowest corner (a third less build time at a
 * million vertices; below the threshold the sorts cost more than they save). The samples keep
 * their indices. */
morph_status Build::extract_dense(Cdt &D) {
    nv = (int)D.P.size();
    for (int e = 0; e < ne; e++) ekey.push_back({ukey(C.edges[e].p, C.edges[e].q), e});
    std::sort(ekey.begin(), ekey.end());
    if ((size_t)D.T.size() >= (size_t)kConstrainedEdge) {
        diag_set(diag, MORPH_ERR_LIMIT, "the dense mesh needs more than %d triangles", kConstrainedEdge - 1);
        return MORPH_ERR_LIMIT;
    }
    if (nv - ns >= 32768) {
        extract_renumbered(D, ns, S.s, sxy, dvseg, dvt, stri, [this](const SlotView &V) { patches_and_outline(V); });
    } else {
        mvec<int> nbr0, scon; /* adjacency, constrained edges marked (pack_link) */
        D.extract(stri, &nbr0, nullptr, &scon);
        for (size_t i = 0; i < nbr0.size(); i++) nbr0[i] = pack_link(nbr0[i], scon[i] >= 0);
        sxy.resize(nv);
        for (int v = 0; v < nv; v++) sxy[v] = v < ns ? S.s[v] : D.out_xy(v);
        dvseg.assign(D.vseg.begin(), D.vseg.end());
        D.dense_vt(dvt);
        const int n = (int)stri.size() / 3;
        auto corner = [&](int t, int k) { return stri[3 * (size_t)t + k]; };
        flood_patches(n, [](int) { return true; }, [&](int t, int k) { return nbr0[3 * (size_t)t + k]; }, corner, spatch);
        make_outline(n, [&](int t, int k) { return nbr0[3 * (size_t)t + k] < 0; }, corner);
        release(nbr0);
    }
    if (fill_status != MORPH_OK) return fill_status;
    /* the triangulation is not needed again: its blocks (some 120 bytes a vertex) go now, where
     * the arrays that follow can take them back from a workspace */
    D = Cdt();
    nt = (int)stri.size() / 3;
    return MORPH_OK;
}

/* The parameter of dense vertex v along coarse edge e (-1: not on it). */
double Build::param(int v, int e) const {
    if (v == C.edges[e].p) return 0.0;
    if (v == C.edges[e].q) return 1.0;
    return dvseg[v] == e ? dvt[v] : -1.0;
}

/* The coarse edge between samples a and b, or -1. */
int Build::edge_of(int a, int b) const {
    auto it = std::lower_bound(ekey.begin(), ekey.end(), std::make_pair(ukey(a, b), -1));
    return (it != ekey.end() && it->first == ukey(a, b)) ? it->second : -1;
}

/* The coarse edge a constrained dense edge a-b lies on: the one its added end was put on, or the
 * coarse edge between its two ends where both are samples. */
int Build::coarse_edge_of(int a, int b) const {
    if (a >= ns && dvseg[a] >= 0) return dvseg[a];
    if (b >= ns && dvseg[b] >= 0) return dvseg[b];
    return edge_of(a, b);
}

/* The outline of the source dense mesh, for coverage: its border edges, (a, b, triangle). */
template <class Border, class Corner>
void Build::make_outline(int n, Border border, Corner corner) {
    M->outline.clear();
    for (int t = 0; t < n; t++)
        for (int k = 0; k < 3; k++)
            if (border(t, k)) {
                M->outline.push_back(corner(t, k));
                M->outline.push_back(corner(t, nx3(k)));
                M->outline.push_back(t);
            }
}

/* Patches of dense triangles: the regions between coarse edges, each named by a bounding
 * edge. The mesh comes through kept(t), nbr(t, k) (a pack_link) and corner(t, k) for n ids,
 * so the extraction of a big mesh can run this on the triangulation's own adjacency (the
 * renumbered adjacency is never stored: at a million vertices, 23 MB of fresh pages fewer).
 * The regions are joined by union-find in one pass over the ids rather than walked: a walk
 * of a million-triangle mesh by slot was a cache miss a step. out[t] is t's patch, -1 where
 * t is not kept; out is the union-find forest until then, and a root holds -2 - patch once
 * its region is named. */
template <class Kept, class Nbr, class Corner>
void Build::flood_patches(int n, Kept kept, Nbr nbr, Corner corner, mvec<int> &out) {
    out.resize((size_t)n);
    for (int t = 0; t < n; t++) out[(size_t)t] = kept(t) ? t : -1;
    auto find = [&](int x) {
        while (out[(size_t)x] != x) {
            out[(size_t)x] = out[(size_t)out[(size_t)x]]; /* path halving */
            x = out[(size_t)x];
        }
        return x;
    };
    for (int t = 0; t < n; t++) {
        if (out[(size_t)t] < 0) continue;
        for (int k = 0; k < 3; k++) {
            const int u = nbr(t, k);
            if (u < 0 || link_constrained(u)) continue;
            int a = find(t), b = find(u);
            if (a != b) out[(size_t)std::max(a, b)] = std::min(a, b);
        }
    }
    for (int t = 0; t < n; t++)
        if (out[(size_t)t] >= 0) out[(size_t)t] = find(t);
    /* name each region by the first of its bounding edges */
    for (int t = 0; t < n; t++) {
        if (out[(size_t)t] < 0) continue;
        const int r = out[(size_t)t] <= -2 ? t : out[(size_t)t];
        if (out[(size_t)r] <= -2) continue;
        for (int k = 0; k < 3; k++) {
            if (!link_constrained(nbr(t, k))) continue;
            int a = corner(t, k), b = corner(t, nx3(k));
            int e = coarse_edge_of(a, b);
            if (e < 0) continue;
            const int pid = param(a, e) < param(b, e) ? C.edges[e].left : C.edges[e].right;
            if (pid < 0) continue; /* no patch on that side: look further */
            out[(size_t)r] = -2 - pid;
            break;
        }
    }
    /* a region's root is its smallest id (unions keep the smaller root), so an unnamed
     * region is found at its root, before any of its other ids */
    for (int t = 0; t < n; t++) {
        const int r = out[(size_t)t];
        if (r < 0 || r == t) {
            if (r == t) {
                /* a region that no coarse edge names a patch for: only inputs at the edge of
                 * what floating point resolves get here (points 1e-139 apart on a 100-pixel
                 * shape) */
                const Vec2 &q = sxy[corner(t, 0)];
                diag_set(diag, MORPH_ERR_DEGENERATE_INPUT,
                         "the dense mesh has a region in no patch near (%g, %g): the input is too degenerate", q.x, q.y);
                fill_status = MORPH_ERR_DEGENERATE_INPUT;
                return;
            }
            continue;
        }
        out[(size_t)t] = -2 - out[(size_t)r]; /* r still holds -2 - patch (roots are rewritten below) */
    }
    for (int t = 0; t < n; t++)
        if (out[(size_t)t] <= -2) out[(size_t)t] = -2 - out[(size_t)t];
}

/* The big mesh's patches by slot, then in the renumbered order, and its outline. */
void Build::patches_and_outline(const SlotView &V) {
    mvec<int> by_slot;
    flood_patches(V.nslots(), [&](int s) { return V.kept(s); }, [&](int s, int k) { return V.nbr(s, k); },
                  [&](int s, int k) { return V.corner(s, k); }, by_slot);
    if (fill_status != MORPH_OK) return;
    spatch.resize((size_t)V.nt());
    for (int u = 0; u < V.nt(); u++) spatch[(size_t)u] = by_slot[(size_t)V.slot(u)];
    release(by_slot);
    make_outline(V.nt(), [&](int u, int k) { return V.border(u, k); }, [&](int u, int k) { return V.corner(V.slot(u), k); });
}

/* Stage "patch maps", set-up: the seam vertices (on coarse edges) with their targets, linear
 * along each coarse edge; each coarse edge's dense vertices in order; what the untangler may not
 * move; each patch's dense triangles.
 *
 * The target mesh grows patch by patch to about the source mesh's size. Room for a quarter
 * more is reserved up front: grown by doubling instead, a million-vertex map allocated and
 * copied some 50 MB of arrays it then dropped, and a fresh page costs more than a copy.
 * Room never written is never touched. Reserved before the stage's other arrays (when the
 * target mesh is stored, below), biggest first: the blocks the triangulation gave back then
 * go to the arrays they fit best.
 *
 * Usually every patch's target mesh is its source mesh carried by the map (the direct
 * mode's affine image, or the disk composite's image where that is a valid mesh, below):
 * while that holds nothing of the target mesh is stored (a million-vertex map is half the
 * memory and its build some 60 MB of fresh pages less); the first patch whose target mesh
 * is its own writes out the target mesh so far, which is what the patches before it would
 * have written. */
void Build::index_seams() {
    room_v = (size_t)nv + (size_t)nv / 4 + 64;
    room_t = (size_t)nt + (size_t)nt / 4 + 64;
    /* seam vertices and their targets */
    smap.assign(nv, {0, 0});
    seam.assign(nv, 0);
    for (int v = 0; v < ns; v++) { smap[v] = S.d[v]; seam[v] = 1; }
    /* each coarse edge's dense vertices by parameter: edge e's are on_edge[edge_start[e] ..
     * edge_start[e + 1]) (one array for all: an edge holds a few) */
    edge_start.assign((size_t)ne + 1, 0);
    for (int v = ns; v < nv; v++)
        if (dvseg[v] >= 0) edge_start[(size_t)dvseg[v] + 1]++;
    for (int e = 0; e < ne; e++) edge_start[(size_t)e + 1] += edge_start[(size_t)e];
    on_edge.resize((size_t)edge_start[(size_t)ne]);
    {
        mvec<int> at(edge_start.begin(), edge_start.end() - 1);
        for (int v = ns; v < nv; v++) {
            int e = dvseg[v];
            if (e < 0) continue;
            seam[v] = 1;
            smap[v] = lerp(S.d[C.edges[e].p], S.d[C.edges[e].q], dvt[v]);
            on_edge[(size_t)at[(size_t)e]++] = {dvt[v], v};
        }
    }
    for (int e = 0; e < ne; e++) std::sort(on_edge.begin() + edge_start[(size_t)e], on_edge.begin() + edge_start[(size_t)e + 1]);
    release(dvt);
    /* what the untangler may not move: the samples and the dense vertices on features */
    locked.assign(nv, 0);
    for (int v = 0; v < nv; v++) locked[v] = v < ns || (dvseg[v] >= 0 && C.edges[dvseg[v]].constrained);
    vedge = std::move(dvseg); /* follows the renumbering below */
    /* per patch: its dense triangles and interior vertices */
    np = (int)C.patches.size();
    pstart.assign(np + 1, 0);
    plist.assign(nt, 0);
    for (int t = 0; t < nt; t++) pstart[spatch[t] + 1]++;
    for (int p = 0; p < np; p++) pstart[p + 1] += pstart[p];
    {
        mvec<int> fill(pstart.begin(), pstart.end() - 1);
        for (int t = 0; t < nt; t++) plist[fill[spatch[t]]++] = t;
    }
    /* target dense mesh: seam vertices first (same order as the source ids that are seams) */
    tid.assign(nv, -1);
    local_of.assign(nv, -1);
    replaced.assign(np, 0);
}

/* Room for the target mesh (see index_seams). */
void Build::reserve_target() {
    dtri.clear();
    dtri.reserve(3 * room_t);
    dxy.clear();
    dxy.reserve(room_v);
    dmap.clear();
    dmap.reserve(room_v);
    dpatch.clear();
    dpatch.reserve(room_t);
}

/* The target dense mesh starts with the seam vertices (same order as the source ids that are seams). */
void Build::push_seams() {
    for (int v = 0; v < nv; v++)
        if (seam[v]) {
            tid[v] = (int)dxy.size();
            dxy.push_back(smap[v]);
            dmap.push_back(sxy[v]);
        }
}

/* The target mesh of patches 0 .. upto-1, each the image of its source patch mesh, as the patch
 * loop would have appended them: interior vertices in the order of first use. */
void Build::write_out_target(int upto) {
    reserve_target();
    push_seams();
    for (int q = 0; q < upto; q++)
        for (int k = pstart[q]; k < pstart[q + 1]; k++) {
            const int t = plist[k];
            for (int j = 0; j < 3; j++) {
                const int v = stri[3 * t + j];
                if (tid[v] < 0) {
                    tid[v] = (int)dxy.size();
                    dxy.push_back(smap[v]);
                    dmap.push_back(sxy[v]);
                }
                dtri.push_back(tid[v]);
            }
            dpatch.push_back(q);
        }
}

/* A patch that cannot be meshed in the target is reported like a fold: its triangles. */
void Build::list_patch(morph_diagnostic *dg, int p) {
    if (!dg) return;
    dg->index = p;
    int n = 0;
    for (int t = 0; t < (int)C.tri.size() / 3; t++)
        if (C.tri_patch[t] == p) list_triangle(dg, n++, C, S, t);
    dg->inverted_count = n;
    if (n == 0) return;
    /* where it is: the target centre of its first triangle, in the message as well */
    const double *q = dg->inverted[0].xy;
    dg->x = (q[0] + q[2] + q[4]) / 3;
    dg->y = (q[1] + q[3] + q[5]) / 3;
    size_t len = std::strlen(dg->message);
    std::snprintf(dg->message + len, sizeof dg->message - len, " near (%.6g, %.6g)", dg->x, dg->y);
}

/* Stage "patch maps": every patch mapped in turn (map_patch). */
morph_status Build::map_patches() {
    for (int p = 0; p < np; p++) {
        morph_status s = map_patch(p);
        if (s != MORPH_OK) return s;
    }
    return MORPH_OK;
}

/* One patch: its rim, its source mesh, its target mesh, the correspondence between them (affine,
 * harmonic onto the target polygon, or the disk maps' composite), then repair (a local Tutte
 * relaxation; L3 on a polygon patch), and the patch joins the map.
 * The composite is bijective, but its vertex samples joined by straight edges can fold
 * where it bends sharply inside one source triangle. Such vertices are relaxed toward
 * the average of their neighbours (a local Tutte step), seam vertices never moving,
 * and a move is kept only when it lowers the number of folded triangles around. */
morph_status Build::map_patch(int p) {
    const CoarsePatch &P = C.patches[p];
    const int mean_value_before = ctx.solve.mean_value_solves;
    patch_ring(P);
    source_patch_mesh(p);
    morph_status s = target_patch_mesh(p, P);
    if (s != MORPH_OK) return s;
    patch_correspondence(P);
    if (ctx.solve.mean_value_solves > mean_value_before) ctx.mean_value_patches++;
    if (P.polygon) untangle(W.Ls, W.nring, W.sdst);
    if (!P.polygon && disk && !W.folded) carry_disk_patch();
    const bool remeshed = P.polygon && repair_polygon_patch(p);
    return commit_patch(p, remeshed);
}

/* The patch's rim: its corners and the dense seam vertices between, counter-clockwise in the source. */
void Build::patch_ring(const CoarsePatch &P) {
    W.ring.clear();
    int nc = (int)P.corners.size();
    for (int i = 0; i < nc; i++) {
        int a = P.corners[i], b = P.corners[(i + 1) % nc];
        W.ring.push_back(a);
        int e = edge_of(a, b);
        if (e < 0) continue;
        const int l0 = edge_start[(size_t)e], l1 = edge_start[(size_t)e + 1];
        if (C.edges[e].p == a)
            for (int k = l0; k < l1; k++) W.ring.push_back(on_edge[(size_t)k].second);
        else
            for (int k = l1; k-- > l0;) W.ring.push_back(on_edge[(size_t)k].second);
    }
}

/* The source patch mesh in local numbering: ring first, interior after. */
void Build::source_patch_mesh(int p) {
    W.Ls.p.clear();
    W.Ls.tri.clear();
    W.sverts.clear();
    for (int v : W.ring) { local_of[v] = (int)W.sverts.size(); W.sverts.push_back(v); }
    W.nring = (int)W.ring.size();
    for (int k = pstart[p]; k < pstart[p + 1]; k++) {
        int t = plist[k];
        for (int q = 0; q < 3; q++) {
            int v = stri[3 * t + q];
            if (local_of[v] < 0) { local_of[v] = (int)W.sverts.size(); W.sverts.push_back(v); }
            W.Ls.tri.push_back(local_of[v]);
        }
    }
    for (int v : W.sverts) W.Ls.p.push_back(sxy[v]);
}

/* The target patch mesh. Its boundary is the mapped ring and it adds no boundary vertex.
 * A triangular patch takes the CDT of the ring and of the affine images of the source
 * patch's interior points (Delaunay in the target, the same vertex count, and for a
 * similarity the very same mesh, so the disk maps agree exactly); a polygon patch is
 * refined on its own inside its frozen ring. */
morph_status Build::target_patch_mesh(int p, const CoarsePatch &P) {
    W.tring.resize(W.nring);
    for (int i = 0; i < W.nring; i++) W.tring[i] = smap[W.ring[i]];
    W.Lt.p.clear();
    W.Lt.tri.clear();
    W.Fwd = {};
    W.Inv = {};
    if (!P.polygon) {
        Vec2 a0 = S.s[P.corners[0]], a1 = S.s[P.corners[1]], a2 = S.s[P.corners[2]];
        Vec2 b0 = S.d[P.corners[0]], b1 = S.d[P.corners[1]], b2 = S.d[P.corners[2]];
        W.Fwd = affine_from(a0, a1, a2, b0, b1, b2);
        W.Inv = affine_from(b0, b1, b2, a0, a1, a2);
    }
    /* A polygon patch first tries the harmonic map straight onto the target polygon (linear
     * precision: exact for affine targets). It is kept only if no triangle folds (a
     * non-convex target voids Tutte's guarantee); its image is then the target mesh. */
    W.direct_ok = false;
    /* a triangle L2 could not repair: its affine (inverted) image is the untangler's start */
    W.folded = !P.polygon && orient(S.d[P.corners[0]], S.d[P.corners[1]], S.d[P.corners[2]]) <= 0;
    if (W.folded) {
        W.Lt.p.assign(W.tring.begin(), W.tring.end());
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.Lt.p.push_back(W.Fwd.apply(W.Ls.p[i]));
        W.Lt.tri = W.Ls.tri;
        W.direct_ok = true;
    }
    W.ps.clear();
    if (P.polygon) {
        double ts = now_ms();
        W.fs.assign(W.sverts.size(), 0);
        W.ps.assign(W.Ls.p.begin(), W.Ls.p.end());
        for (int i = 0; i < W.nring; i++) { W.fs[i] = 1; W.ps[i] = W.tring[i]; }
        harmonic(W.Ls, W.fs, W.ps, O.tol, ctx.solve, O.mean_value);
        ctx.t_solve += now_ms() - ts;
        W.direct_ok = count_unsound(W.Ls.tri, W.ps) == 0;
        if (W.direct_ok) {
            W.Lt.p = W.ps;
            W.Lt.tri = W.Ls.tri;
        }
    }
    /* In the direct mode a triangular patch's map is the affine map itself, so the target
     * patch mesh is the affine image of the source one (the same map from either side, with
     * no second triangulation); its orientation is checked exactly, since the rim takes the
     * shared seam positions, which may round differently from the image of the source rim. */
    if (!P.polygon && !disk && !W.folded) {
        W.img.resize(W.sverts.size());
        for (int i = 0; i < W.nring; i++) W.img[i] = W.tring[i];
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.img[i] = W.Fwd.apply(W.Ls.p[i]);
        if (count_folds(W.Ls.tri, W.img) == 0) {
            W.Lt.p.swap(W.img);
            W.Lt.tri = W.Ls.tri;
            W.direct_ok = true;
        }
    }
    if (!W.direct_ok) return target_patch_cdt(p, P);
    return MORPH_OK;
}

/* The target patch mesh from a CDT in the target: of the mapped ring and the affine images of a
 * triangular patch's interior points (Delaunay in the target, the same vertex count), or refined
 * inside the frozen ring of a polygon patch. A triangle too flat to mesh keeps the affine image
 * of the source patch mesh where that folds nothing; anything else fails the build, reported
 * like a fold. */
morph_status Build::target_patch_cdt(int p, const CoarsePatch &P) {
    Cdt &T = patch_cdt;
    CdtSettings st;
    W.tp.assign(W.tring.begin(), W.tring.end());
    if (!P.polygon) {
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.tp.push_back(W.Fwd.apply(W.Ls.p[i]));
    } else {
        st.refine = true;
        st.freeze_segments = true;
        st.min_angle_deg = O.min_angle;
        st.max_area = O.max_area;
        st.max_steiner = std::max(16, 4 * (int)W.sverts.size() + 64);
    }
    W.rs.resize(2 * (size_t)W.nring);
    for (int i = 0; i < W.nring; i++) { W.rs[2 * i] = i; W.rs[2 * i + 1] = (i + 1) % W.nring; }
    CdtResult r;
    morph_status s = cdt_run(T, W.tp.data(), (int)W.tp.size(), W.rs.data(), W.nring, nullptr, nullptr, 0, st, r);
    bool ok = (s == MORPH_OK || s == MORPH_PARTIAL) && T.num_duplicates == 0;
    for (int v = 0; ok && v < W.nring; v++)
        if (T.vseg.size() > (size_t)v && T.vseg[v] >= 0) ok = false;
    if (ok && !P.polygon && (int)T.P.size() != (int)W.tp.size()) ok = false; /* a point fell on the ring */
    if (ok) {
        mvec<int> tt;
        T.extract(tt, nullptr, nullptr, nullptr);
        W.Lt.tri = tt;
        W.Lt.p.resize(T.P.size());
        for (size_t v = 0; v < T.P.size(); v++) W.Lt.p[v] = v < W.tp.size() ? W.tp[v] : T.out_xy((int)v);
    } else if (!P.polygon) {
        /* a sliver whose mapped ring rounds into itself: the affine image of the source
         * patch mesh is still a valid mesh of the target triangle */
        W.Lt.p.assign(W.tp.begin(), W.tp.end());
        W.Lt.tri = W.Ls.tri;
        if (count_folds(W.Lt.tri, W.Lt.p) > 0) {
            forget_patch();
            diag_set(diag, MORPH_ERR_FOLDOVER, "target patch %d is too flat to mesh (%s)", p, morph_status_string(s));
            list_patch(diag, p);
            return MORPH_ERR_FOLDOVER;
        }
    } else {
        forget_patch();
        diag_set(diag, MORPH_ERR_FOLDOVER, "target patch %d could not be meshed (%s)", p, morph_status_string(s));
        list_patch(diag, p);
        return MORPH_ERR_FOLDOVER;
    }
    return MORPH_OK;
}

/* Where each patch mesh's vertices go on the other side: tsrc for the target patch mesh, sdst for
 * the source one (the affine map, the harmonic map onto the target polygon, or the disk maps'
 * composite g^-1 o f both ways). */
void Build::patch_correspondence(const CoarsePatch &P) {
    W.nlt = (int)W.Lt.p.size();
    W.tsrc.assign(W.nlt, Vec2{0, 0});           /* source position of each target-patch vertex */
    W.sdst.assign(W.sverts.size(), Vec2{0, 0}); /* target position of each source-patch vertex */
    for (int i = 0; i < W.nring; i++) { W.tsrc[i] = sxy[W.ring[i]]; W.sdst[i] = smap[W.ring[i]]; }
    bool done = false;
    if (W.folded) {
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.sdst[i] = W.Lt.p[i];
        for (int i = W.nring; i < W.nlt; i++) W.tsrc[i] = W.Ls.p[i];
        done = true;
    } else if (!P.polygon && !disk) {
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.sdst[i] = W.Lt.p[i]; /* = Fwd(source point) */
        for (int i = W.nring; i < W.nlt; i++) W.tsrc[i] = i < (int)W.sverts.size() ? W.Ls.p[i] : W.Inv.apply(W.Lt.p[i]);
        /* a target-Delaunay sliver against the rim can flip when carried back (the rim is
         * linear along the coarse edges, the inside affine): then the target mesh is the
         * affine image of the source patch mesh itself */
        if (count_folds(W.Lt.tri, W.tsrc) > 0 && W.nlt == (int)W.sverts.size()) {
            if (count_folds(W.Ls.tri, W.sdst) == 0) {
                W.Lt.p.assign(W.sdst.begin(), W.sdst.end());
                W.Lt.tri = W.Ls.tri;
                W.tsrc.assign(W.Ls.p.begin(), W.Ls.p.end());
            }
        }
        done = true;
    } else if (W.direct_ok && !disk) { /* a polygon patch mapped straight onto its target */
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.sdst[i] = W.ps[i];
        for (int i = W.nring; i < W.nlt; i++) W.tsrc[i] = W.Ls.p[i];
        done = true;
    }
    if (!done) {
        /* disk maps: g for the target patch, h o f for the source patch, same rim angles */
        ring_angles(W.tring, W.ang);
        double ts = now_ms();
        W.Gt = W.Lt;
        W.fixed_t.assign(W.nlt, 0);
        for (int i = 0; i < W.nring; i++) { W.fixed_t[i] = 1; W.Gt.p[i] = {std::cos(W.ang[i]), std::sin(W.ang[i])}; }
        harmonic(W.Lt, W.fixed_t, W.Gt.p, O.tol, ctx.solve, O.mean_value);
        W.Gs = W.Ls;
        W.fixed_s.assign(W.sverts.size(), 0);
        for (int i = 0; i < W.nring; i++) { W.fixed_s[i] = 1; W.Gs.p[i] = W.Gt.p[i]; }
        harmonic(W.Ls, W.fixed_s, W.Gs.p, O.tol, ctx.solve, O.mean_value);
        ctx.t_solve += now_ms() - ts;
        W.Gt.build_adjacency();
        W.Gs.build_adjacency();
        int hint = 0;
        for (size_t i = W.nring; i < W.sverts.size(); i++) {
            double b[3];
            int t = W.Gt.locate(W.Gs.p[i], hint, b);
            hint = t;
            W.sdst[i] = b[0] * W.Lt.p[W.Gt.tri[3 * t]] + b[1] * W.Lt.p[W.Gt.tri[3 * t + 1]] + b[2] * W.Lt.p[W.Gt.tri[3 * t + 2]];
        }
        hint = 0;
        for (int i = W.nring; i < W.nlt; i++) {
            double b[3];
            int t = W.Gs.locate(W.Gt.p[i], hint, b);
            hint = t;
            W.tsrc[i] = b[0] * W.Ls.p[W.Gs.tri[3 * t]] + b[1] * W.Ls.p[W.Gs.tri[3 * t + 1]] + b[2] * W.Ls.p[W.Gs.tri[3 * t + 2]];
        }
    }
}

/* Disk mode, triangular patch: a's target mesh becomes the image of its source mesh when that image is a valid
 * triangulation (checked exactly): both directions are then the same piecewise-linear
 * map, inverse to each other vertex for vertex. The target patch's own mesh was needed
 * for its disk map; kept as the target side, the two directions would be two
 * different piecewise-linear maps, whose round trip strays by up to a pixel where a
 * target shears the shape (the disk maps bend sharply at patch corners). */
void Build::carry_disk_patch() {
    bool carried = count_unsound(W.Ls.tri, W.sdst) == 0;
    if (!carried) {
        /* The composite folds the source patch mesh (it bends sharply at the corners
         * of a thin or strongly sheared target triangle), and carried back the target
         * patch mesh may fold too, which only the untangler could then mend, or not
         * (a valid pair the direct mode maps failed here): the patch takes the direct
         * mode's affine map, valid wherever the target triangle is. */
        W.img.resize(W.sverts.size());
        for (int i = 0; i < W.nring; i++) W.img[i] = W.sdst[i];
        for (size_t i = W.nring; i < W.sverts.size(); i++) W.img[i] = W.Fwd.apply(W.Ls.p[i]);
        if (count_unsound(W.Ls.tri, W.img) == 0) {
            W.sdst.swap(W.img);
            carried = true;
            ctx.affine_patches++;
        }
    }
    /* slivers but no fold, and no better map: carried as before */
    if (!carried && count_folds(W.Ls.tri, W.sdst) == 0) carried = true;
    if (carried) {
        W.Lt.p.assign(W.sdst.begin(), W.sdst.end());
        W.Lt.tri = W.Ls.tri;
        W.nlt = (int)W.Lt.p.size();
        W.tsrc.assign(W.Ls.p.begin(), W.Ls.p.end());
    }
}

/* A polygon patch's map, checked: the source mesh carried, else (L3) the target patch mesh
 * carried back, else their overlay in the disk. Returns whether the patch was re-meshed (its
 * source mesh replaced, see drop_replaced_patches). */
bool Build::repair_polygon_patch(int p) {
    bool remeshed = false;
        /* a sliver is as bad as a fold here: a source triangle with three rim vertices
         * that the target has on a straight line maps onto a line (32 px^2 of source onto
         * 5e-15 in a test) */
        const int folds = count_folds(W.Ls.tri, W.sdst), unsound = folds > 0 ? folds : count_unsound(W.Ls.tri, W.sdst);
        auto carry_source_mesh = [&] {
            W.Lt.p.assign(W.sdst.begin(), W.sdst.end());
            W.Lt.tri = W.Ls.tri;
            W.nlt = (int)W.Lt.p.size();
            W.tsrc.assign(W.Ls.p.begin(), W.Ls.p.end());
        };
        if (unsound == 0) {
            carry_source_mesh();
        } else {
            /* L3: no placement of the source mesh's free vertices may exist (a triangle
             * with three rim vertices across a reflex target corner, say). The target
             * patch mesh carried back is then tried as the source patch mesh: it was
             * built inside the target polygon, so it has no such triangle there. */
            untangle(W.Lt, W.nring, W.tsrc);
            if (count_unsound(W.Lt.tri, W.tsrc) > 0 || count_unsound(W.Lt.tri, W.Lt.p) > 0) {
                /* neither mesh can carry the map: their overlay in the disk can */
                LocalMesh Ov;
                mvec<Vec2> osrc;
                if (disk_overlay(W.Ls, W.Gs, W.Lt, W.Gt, W.nring, patch_cdt, Ov, osrc)) {
                    untangle(Ov, W.nring, osrc);
                    untangle(Ov, W.nring, Ov.p);
                    if (count_unsound(Ov.tri, osrc) == 0 && count_unsound(Ov.tri, Ov.p) == 0) {
                        W.Lt.p.swap(Ov.p);
                        W.Lt.tri.swap(Ov.tri);
                        W.tsrc.swap(osrc);
                        W.nlt = (int)W.Lt.p.size();
                    }
                }
            }
            if (count_unsound(W.Lt.tri, W.tsrc) == 0 && count_unsound(W.Lt.tri, W.Lt.p) == 0) {
                remeshed = true;
                ctx.l3_unfolded += folds;
                for (int i = 0; i < W.nlt; i++) {
                    int g = i < W.nring ? W.ring[i] : (int)sxy.size();
                    if (i >= W.nring) {
                        sxy.push_back(W.tsrc[i]);
                        smap.push_back(W.Lt.p[i]);
                        locked.push_back(0);
                        vedge.push_back(-1);
                    }
                    gid_src.push_back(g);
                }
                for (int k : W.Lt.tri) remesh_tri.push_back(gid_src[gid_src.size() - W.nlt + k]);
                for (size_t k = 0; k < W.Lt.tri.size() / 3; k++) remesh_patch.push_back(p);
                replaced[p] = 1;
            } else if (folds == 0) {
                carry_source_mesh(); /* slivers only, and nothing better: as it was */
            }
        }
    return remeshed;
}

/* The patch joins the map: its source vertices' targets, and its target mesh appended to the
 * target dense mesh unless it is still the image of the source mesh. */
morph_status Build::commit_patch(int p, bool remeshed) {
    if (!remeshed)
        for (size_t i = W.nring; i < W.sverts.size(); i++) smap[W.sverts[i]] = W.sdst[i];
    if (image) {
        /* still the image of the source patch mesh, position for position? */
        bool same = !remeshed && W.nlt == (int)W.sverts.size() && W.Lt.tri == W.Ls.tri;
        for (int i = 0; same && i < W.nlt; i++)
            same = W.Lt.p[i].x == smap[W.sverts[i]].x && W.Lt.p[i].y == smap[W.sverts[i]].y && W.tsrc[i].x == sxy[W.sverts[i]].x &&
                   W.tsrc[i].y == sxy[W.sverts[i]].y;
        if (same) {
            forget_patch();
            return MORPH_OK;
        }
        image = false;
        write_out_target(p);
    }
    /* append the target patch to the global target mesh */
    W.gid.resize(W.nlt);
    for (int i = 0; i < W.nring; i++) W.gid[i] = tid[W.ring[i]];
    for (int i = W.nring; i < W.nlt; i++) {
        W.gid[i] = (int)dxy.size();
        dxy.push_back(W.Lt.p[i]);
        dmap.push_back(W.tsrc[i]);
    }
    for (size_t k = 0; k < W.Lt.tri.size(); k++) dtri.push_back(W.gid[W.Lt.tri[k]]);
    for (size_t k = 0; k < W.Lt.tri.size() / 3; k++) dpatch.push_back(p);
    forget_patch();
    if ((int)dxy.size() > O.max_vertices) {
        diag_set(diag, MORPH_ERR_LIMIT, "the target mesh needs more than %d vertices", O.max_vertices);
        return MORPH_ERR_LIMIT;
    }
    return MORPH_OK;
}

/* The source patch meshes L3 replaced: their old triangles and interior vertices leave the source
 * mesh; the samples keep their indices (every sample is a vertex of a kept triangle). */
void Build::drop_replaced_patches() {
    if (remesh_tri.empty()) return;
    {
        /* the replaced patches' old triangles and interior vertices leave the source mesh;
         * the samples keep their indices (every sample is a vertex of a kept triangle) */
        mvec<int> keep_tri, keep_patch;
        keep_tri.reserve(stri.size() + remesh_tri.size());
        for (int t = 0; t < nt; t++)
            if (!replaced[spatch[t]]) {
                for (int k = 0; k < 3; k++) keep_tri.push_back(stri[3 * t + k]);
                keep_patch.push_back(spatch[t]);
            }
        keep_tri.insert(keep_tri.end(), remesh_tri.begin(), remesh_tri.end());
        keep_patch.insert(keep_patch.end(), remesh_patch.begin(), remesh_patch.end());
        mvec<int> new_id(sxy.size(), -1);
        for (int v : keep_tri) new_id[v] = 0;
        for (int v = 0; v < ns; v++) new_id[v] = v;
        int nn = ns;
        for (size_t v = ns; v < sxy.size(); v++)
            if (new_id[v] >= 0) {
                new_id[v] = nn;
                sxy[nn] = sxy[v];
                smap[nn] = smap[v];
                locked[nn] = locked[v];
                vedge[nn] = vedge[v];
                nn++;
            }
        sxy.resize(nn);
        smap.resize(nn);
        locked.resize(nn);
        vedge.resize(nn);
        for (int &v : keep_tri) v = new_id[v];
        stri.swap(keep_tri);
        spatch.swap(keep_patch);
        outline_stale = true;
        nt = (int)stri.size() / 3;
        nv = nn;
    }
}

/* Stage "untangle", L3, the last net: a fold left on either side (a triangle L2 could not absorb, or a
 * patch map that folds) is untangled on the whole source mesh with the features locked;
 * the target mesh is then the image of the source mesh, the same map both ways. */
morph_status Build::untangle_folds() {
    if (!O.no_repair) {
        int folds_src = count_folds(stri, smap);
        int folds_dst = image ? count_folds(stri, sxy) : count_folds(dtri, dmap);
        if (folds_src + folds_dst > 0) {
            double tu = now_ms();
            bool clean = folds_src == 0;
            if (!clean) {
                int added = split_locked_edges(stri, spatch, sxy, smap, locked, vedge, ns, C,
                                               [this](int a, int b) { return edge_of(a, b); });
                if (added > 0) {
                    outline_stale = true;
                    nt = (int)stri.size() / 3;
                    nv = (int)sxy.size();
                }
                /* only the free vertices within eight rings of the folds move: the rest of the
                 * map stays as the patches made it (a wider ring never helped on the corpus) */
                mvec<int> vs, vl;
                vertex_triangles(stri, (int)sxy.size(), vs, vl);
                const int rings = 8;
                mvec<int> depth(sxy.size(), -1), queue;
                for (int t = 0; t < nt; t++)
                    if (orient(smap[stri[3 * t]], smap[stri[3 * t + 1]], smap[stri[3 * t + 2]]) <= 0)
                        for (int k = 0; k < 3; k++)
                            if (depth[stri[3 * t + k]] < 0) { depth[stri[3 * t + k]] = 0; queue.push_back(stri[3 * t + k]); }
                for (size_t h = 0; h < queue.size(); h++) {
                    int v = queue[h];
                    if (depth[v] >= rings) continue;
                    for (int q = vs[v]; q < vs[v + 1]; q++)
                        for (int k = 0; k < 3; k++) {
                            int w = stri[3 * vl[q] + k];
                            if (depth[w] < 0) { depth[w] = depth[v] + 1; queue.push_back(w); }
                        }
                }
                mvec<char> near_lock(locked.begin(), locked.end());
                for (size_t v = 0; v < sxy.size(); v++)
                    if (depth[v] < 0) near_lock[v] = 1;
                Untangler U(stri, sxy, smap, near_lock);
                /* A bounded effort in proportion to the triangles that move: the corpus's
                 * successful untangles use at most ~3700 evaluations per moving triangle, and a
                 * fixed floor of 6e7 let a hopeless small one run for over a second. */
                U.budget = std::max(5e6, 4000.0 * (double)U.active.size());
                clean = U.run(80, 300);
            }
            ctx.t_untangle = now_ms() - tu;
            if (clean) {
                ctx.l3_unfolded += coarse_left + folds_src + folds_dst;
                coarse_left = 0;
                image = true;
            }
        }
    }
    if (coarse_left > 0) {
        if (diag) *diag = coarse_report;
        M->info.inverted_coarse = C.inverted_before; /* for a retry with travelling points */
        return MORPH_ERR_FOLDOVER;
    }
    return MORPH_OK;
}

/* Stage "push": travelling points, left out of the mesh so far, are pushed in; the target mesh is then
 * the image of the source mesh, the same map both ways */
morph_status Build::push_points() {
    if (npush == 0) return MORPH_OK;
    {
        PushMesh pm{stri, spatch, sxy, smap, locked, vedge};
        auto feature = [&](int a, int b) { return feature_edge(a, b, ns, C, vedge, [this](int x, int y) { return edge_of(x, y); }); };
        /* what a push must not change: the rim (boundary edges, by their length both ways) and
         * the area covered on either side; with every triangle positive, an unchanged rim makes
         * the map a bijection, and the areas catch a region lost or covered twice */
        auto rim_and_area = [&](double out[4]) {
            mvec<int> nbp = edge_neighbours(stri);
            out[0] = out[1] = out[2] = out[3] = 0;
            for (size_t t = 0; t < stri.size() / 3; t++) {
                const int *q = &stri[3 * t];
                out[2] += cross(sxy[q[1]] - sxy[q[0]], sxy[q[2]] - sxy[q[0]]);
                out[3] += cross(smap[q[1]] - smap[q[0]], smap[q[2]] - smap[q[0]]);
                for (int k = 0; k < 3; k++)
                    if (nbp[3 * t + k] < 0) {
                        out[0] += norm(sxy[q[nx3(k)]] - sxy[q[k]]);
                        out[1] += norm(smap[q[nx3(k)]] - smap[q[k]]);
                    }
            }
        };
        double before[4], after[4];
        rim_and_area(before);
        /* the pushes fix every locked vertex in exact arithmetic; carried through their fan maps
         * in floating point, one on a hexagon's rim can come back an ulp off, which puts its
         * feature sample outside the mesh: such vertices get their exact positions back */
        mvec<std::pair<int, Vec2>> fixed_at;
        for (size_t v = 0; v < smap.size() && v < locked.size(); v++)
            if (locked[v]) fixed_at.push_back({(int)v, smap[v]});
        for (const PushedPoint &pp : *pushes)
            if (!push_point(pm, pp.s, pp.d, feature)) {
                diag_set(diag, MORPH_ERR_FOLDOVER, "the point at (%g, %g) could not be carried to its target (%g, %g)", pp.s.x,
                         pp.s.y, pp.d.x, pp.d.y);
                if (diag) diag->x = pp.s.x, diag->y = pp.s.y;
                return MORPH_ERR_FOLDOVER;
            }
        {
            mvec<std::pair<int, Vec2>> pushed_at;
            for (auto &f : fixed_at)
                if (!same(smap[f.first], f.second)) {
                    pushed_at.push_back({f.first, smap[f.first]});
                    smap[f.first] = f.second;
                }
            if (!pushed_at.empty() && count_folds(stri, smap) > 0)
                for (auto &f : pushed_at) smap[f.first] = f.second; /* a rounded fold: keep the pushed ones */
        }
        rim_and_area(after);
        for (int k = 0; k < 4; k++)
            if (!(std::fabs(after[k] - before[k]) <= 1e-9 * std::fabs(before[k]))) {
                diag_set(diag, MORPH_ERR_FOLDOVER, "pushing the travelling points changed the mesh's %s", k < 2 ? "rim" : "area");
                return MORPH_ERR_FOLDOVER;
            }
        if ((int)sxy.size() > O.max_vertices) {
            diag_set(diag, MORPH_ERR_LIMIT, "pushing the travelling points takes %d dense vertices, over the limit of %d",
                     (int)sxy.size(), O.max_vertices);
            return MORPH_ERR_LIMIT;
        }
        outline_stale = true;
        nt = (int)stri.size() / 3;
        nv = (int)sxy.size();
        image = true;
    }
    return MORPH_OK;
}

/* Stage "smooth" (with O.smooth): the map's distortion lowered over the whole source dense mesh
 * with the features pinned, never folding ([SECTION] SMOOTHING); a smoothed map's target mesh is
 * the source mesh's image. Its time is not part of ms_compose. */
morph_status Build::smooth_map() {
    if (!O.smooth) return MORPH_OK;
    SmoothInput si{stri, sxy, smap, locked, O.smooth_iterations, O.smooth_ms};
    morph_status s = smooth_dense_map(si, smooth);
    if (s != MORPH_OK) return s;
    if (smooth.applied) image = true;
    t3 += smooth.ms;
    return MORPH_OK;
}

/* Stage "store": the target mesh dropped when it is the image, the coarse mesh for the API (a
 * pushed point is a sample but no coarse triangle's corner), the outline rewritten where the
 * mesh changed, and the triangles a frame draws. */
void Build::store_meshes() {
    M->target_is_image = image;
    if (image) {
        release(dxy);
        release(dmap);
        release(dtri);
        release(dpatch);
    }
    /* coarse mesh for the API; a pushed point is a sample but no coarse triangle's corner */
    M->cs = S.s;
    M->cd = S.d;
    M->ctri = C.tri;
    M->cpatch = C.tri_patch;
    if (npush > 0) {
        int total = ns + npush;
        mvec<char> pushed(total, 0);
        for (const PushedPoint &pp : *pushes) pushed[pp.sample] = 1;
        mvec<int> renum(ns);
        for (int i = 0, j = 0; i < total; i++)
            if (!pushed[i]) renum[j++] = i;
        M->cs.assign(total, Vec2{0, 0});
        M->cd.assign(total, Vec2{0, 0});
        for (int j = 0; j < ns; j++) M->cs[renum[j]] = S.s[j], M->cd[renum[j]] = S.d[j];
        for (const PushedPoint &pp : *pushes) M->cs[pp.sample] = pp.s, M->cd[pp.sample] = pp.d;
        for (int &v : M->ctri) v = renum[v];
    }
    if (outline_stale) {
        mvec<int> nbr0 = edge_neighbours(stri);
        make_outline(nt, [&](int t, int k) { return nbr0[3 * (size_t)t + k] < 0; }, [&](int t, int k) { return stri[3 * (size_t)t + k]; });
        release(nbr0);
    }
    if (npush == 0) make_render_triangles(*M);
}

/* Stage "figures": the map info: counts, the dense inversions and the feature error measured on
 * the stored meshes (check_guarantees refuses the map on them), distortion, costs. */
void Build::fill_info() {
    morph_map_info &I = M->info;
    std::memset(&I, 0, sizeof I);
    I.num_constraints = S.nc + npush;
    I.num_samples = ns + npush;
    I.num_coarse_triangles = (int)C.tri.size() / 3;
    I.num_patches = np;
    for (auto &P : C.patches) I.num_polygon_patches += P.polygon;
    I.num_mean_value_patches = ctx.mean_value_patches;
    I.num_affine_patches = ctx.affine_patches;
    I.num_frame_triangles = (int)((M->render_tri.empty() ? M->tri[0].size() : M->render_tri.size()) / 3);
    I.inverted_coarse = C.inverted_before;
    for (int l = 0; l < 5; l++) I.repaired_by_layer[l] = C.fixed_by[l];
    I.repaired_by_layer[3] += ctx.l3_unfolded;
    for (int s = 0; s < 2; s++) {
        I.num_dense_vertices[s] = (int)M->side_xy(s).size();
        I.num_dense_triangles[s] = (int)M->side_tri(s).size() / 3;
    }
    const double g = dense_inversions();
    fill_distortion(g);
    I.max_feature_error = feature_error();
    fill_costs();
}

/* The dense triangles inverted (or flat) on either side, and the patches they are in; returns
 * the global area ratio (target over source). */
double Build::dense_inversions() {
    morph_map_info &I = M->info;
    inv = 0;
    double area_s = 0, area_t = 0;
    bad_patch.assign(np, 0);
    for (int s = 0; s < 2; s++)
        for (size_t t = 0; t < M->side_tri(s).size() / 3; t++) {
            const int *v = &M->side_tri(s)[3 * t];
            if (orient(M->side_mapped(s)[v[0]], M->side_mapped(s)[v[1]], M->side_mapped(s)[v[2]]) <= 0) {
                inv++;
                bad_patch[M->side_patch(s)[t]] = 1;
            }
            if (s == 0) {
                area_s += 0.5 * cross(M->xy[0][v[1]] - M->xy[0][v[0]], M->xy[0][v[2]] - M->xy[0][v[0]]);
                area_t += 0.5 * cross(M->mapped[0][v[1]] - M->mapped[0][v[0]], M->mapped[0][v[2]] - M->mapped[0][v[0]]);
            }
        }
    I.inverted_dense = inv;
    return area_s > 0 ? area_t / area_s : 1;
}

/* The conformal distortion (mean and maximum) and the area distortion against the global ratio
 * g, over the source dense mesh's triangles; the crease and symmetric Dirichlet figures and
 * what the smoothing did. */
void Build::fill_distortion(double g) {
    morph_map_info &I = M->info;
    double cw = 0, cm = 0, cmax = 1, amax = 1;
    for (int t = 0; t < nt; t++) {
        const int *v = &stri[3 * t];
        Affine A = affine_from(sxy[v[0]], sxy[v[1]], sxy[v[2]], smap[v[0]], smap[v[1]], smap[v[2]]);
        double s1, s2;
        singular_values(A.m[0], A.m[1], A.m[3], A.m[4], s1, s2);
        double ar = 0.5 * cross(sxy[v[1]] - sxy[v[0]], sxy[v[2]] - sxy[v[0]]);
        double c = s2 > 0 ? s1 / s2 : 1e300;
        cw += ar;
        cm += ar * std::min(c, 1e6);
        cmax = std::max(cmax, c);
        double ad = g > 0 ? (s1 * s2) / g : 1;
        amax = std::max(amax, std::max(ad, ad > 0 ? 1 / ad : 1e300));
    }
    I.conformal_mean = cw > 0 ? cm / cw : 1;
    I.conformal_max = cmax;
    I.area_distortion_max = amax;
    crease_figures(stri, sxy, smap, [this](int a, int b) { return feature_edge(a, b, ns, C, vedge, [this](int x, int y) { return edge_of(x, y); }); },
                   I.crease_p95, I.crease_max);
    I.symmetric_dirichlet = symmetric_dirichlet_mean(stri, sxy, smap);
    I.smooth_iterations = smooth.iterations;
    I.smooth_ms = smooth.ms;
}

/* The feature error: each sample (pushed points too) through the dense maps, both ways. A sample
 * that is the dense vertex of its number (every sample but a pushed point) maps to that vertex's
 * image: what a point query gives there, since its barycentrics in a triangle of the vertex are
 * exactly 1, 0, 0. Any other sample is located like a query. */
double Build::feature_error() {
    double fe = 0;
    mvec<char> in_triangle(M->cs.size(), 0);
    for (int s = 0; s < 2; s++)
        for (int v : M->side_tri(s))
            if ((size_t)v < in_triangle.size()) in_triangle[(size_t)v] |= (char)(1 << s);
    for (size_t i = 0; i < M->cs.size(); i++) {
        for (int s = 0; s < 2; s++) {
            Vec2 q = s == 0 ? M->cs[i] : M->cd[i], want = s == 0 ? M->cd[i] : M->cs[i];
            if (i < M->side_xy(s).size() && M->side_xy(s)[i].x == q.x && M->side_xy(s)[i].y == q.y && (in_triangle[i] >> s & 1)) {
                fe = std::max(fe, norm(M->side_mapped(s)[i] - want));
                continue;
            }
            const TriGrid *G = map_grid(M, s);
            if (!G) throw std::bad_alloc();
            double b[3];
            int t = grid_locate(*G, M->side_xy(s), M->side_tri(s), q, b);
            if (t < 0) { fe = std::max(fe, 1e300); continue; }
            const int *v = &M->side_tri(s)[3 * t];
            Vec2 got = b[0] * M->side_mapped(s)[v[0]] + b[1] * M->side_mapped(s)[v[1]] + b[2] * M->side_mapped(s)[v[2]];
            fe = std::max(fe, norm(got - want));
        }
    }
    return fe;
}

/* The solver's figures, the stages' times and the map's bytes. */
void Build::fill_costs() {
    morph_map_info &I = M->info;
    I.cg_iterations = ctx.solve.iterations;
    I.cg_max_residual = ctx.solve.residual;
    I.ms_assembly = ctx.solve.ms_assembly;
    I.ms_sampling = ctx.t_sampling;
    I.ms_coarse = ctx.t_coarse;
    I.ms_dense = ctx.t_dense;
    I.ms_solve = ctx.t_solve;
    I.ms_compose = ctx.t_compose;
    I.ms_total = now_ms() - t0;
    size_t bytes = sizeof(morph_map);
    for (int s = 0; s < 2; s++)
        bytes += (M->xy[s].capacity() + M->mapped[s].capacity()) * sizeof(Vec2) +
                 (M->tri[s].capacity() + M->patch[s].capacity() + M->grid[s].start.capacity() + M->grid[s].items.capacity()) *
                     sizeof(int);
    bytes += (M->cs.capacity() + M->cd.capacity()) * sizeof(Vec2) +
             (M->ctri.capacity() + M->cpatch.capacity() + M->outline.capacity() + M->render_tri.capacity() + M->render_owner.capacity()) *
                 sizeof(int);
    I.bytes = bytes;
    M->spacing = O.spacing;
}

/* The promises of morph.h, checked on every build: no dense triangle inverted on either side, and
 * every feature sample within kFeatureTolerance of its counterpart; a map that misses one is no map. */
morph_status Build::check_guarantees() {
    if (inv > 0) {
        diag_set(diag, MORPH_ERR_FOLDOVER, "%d dense triangles invert after mapping", inv);
        if (diag) {
            /* the coarse triangles of the patches that fold: where a sketching UI should look */
            int n = 0;
            for (int t = 0; t < (int)C.tri.size() / 3; t++)
                if (bad_patch[C.tri_patch[t]]) list_triangle(diag, n++, C, S, t);
            diag->inverted_count = n;
        }
        return MORPH_ERR_FOLDOVER;
    }
    const morph_map_info &I = M->info;
    if (!(I.max_feature_error <= kFeatureTolerance)) {
        diag_set(diag, MORPH_ERR_INTERNAL, "a feature sample maps %g px from its counterpart (the guarantee is %g px); please report the input",
                 I.max_feature_error, kFeatureTolerance);
        return MORPH_ERR_INTERNAL;
    }
    return MORPH_OK;
}


/* The travelling points of a sampled pair: its isolated point features (those that are no
 * junction: their sample is on no other constraint), marked in drop and listed by sample. */
void find_travelling_points(const Sampled &full, mvec<PushedPoint> &pushes, mvec<char> &drop) {
    mvec<int> uses(full.s.size(), 0);
    for (int id : full.chain) uses[id]++;
    drop.assign(full.nc, 0);
    for (int c = 0; c < full.nc; c++) {
        if (full.kind[c] != MORPH_POINT) continue;
        int id = full.chain[full.chain_start[c]];
        if (uses[id] != 1) continue;
        drop[c] = 1;
        pushes.push_back({full.s[id], full.d[id], id});
    }
    std::sort(pushes.begin(), pushes.end(), [](const PushedPoint &a, const PushedPoint &b) { return a.sample < b.sample; });
}

/* Whether the pair without its travelling points samples exactly as the full pair does (every
 * other sample at the same index and position), so the pushes can name their samples. */
bool samples_agree(const Sampled &full, const Sampled &rest, const mvec<PushedPoint> &pushes) {
    if (rest.s.size() + pushes.size() != full.s.size()) return false;
    size_t j = 0, k = 0;
    for (size_t i = 0; i < full.s.size(); i++) {
        if (k < pushes.size() && pushes[k].sample == (int)i) { k++; continue; }
        if (!same(rest.s[j], full.s[i]) || !same(rest.d[j], full.d[i])) return false;
        j++;
    }
    return true;
}

/* The retry for travelling points, after a build that failed with a fold: the pipeline again on
 * the same shapes without their travelling points (find_travelling_points), whose points its
 * "push" stage then pushes into the map. The samples of the rest must come out exactly as
 * before, so every sample keeps its index. A bounded effort: at most 64 points, each walking its
 * own path through the mesh. */
morph_status build_with_pushed_points(const morph_shape *src, const morph_shape *dst, const BuildOptions &O, morph_map *M,
                                      morph_diagnostic *diag) {
    Sampled full;
    BuildError E;
    if (!sample_shapes(src, dst, O.spacing, full, E, O.max_vertices)) return E.st;
    mvec<PushedPoint> pushes;
    mvec<char> drop;
    find_travelling_points(full, pushes, drop);
    if (pushes.empty() || pushes.size() > 64 || (int)src->items.size() != full.nc || (int)dst->items.size() != full.nc)
        return MORPH_ERR_FOLDOVER;
    morph_shape rs, rd;
    rs.hook = src->hook;
    rd.hook = dst->hook;
    for (int c = 0; c < full.nc; c++)
        if (!drop[c]) {
            rs.items.push_back(src->items[c]);
            rd.items.push_back(dst->items[c]);
        }
    Sampled rest;
    if (!sample_shapes(&rs, &rd, O.spacing, rest, E, O.max_vertices)) return E.st;
    if (!samples_agree(full, rest, pushes)) return MORPH_ERR_FOLDOVER;
    return build_map(&rs, &rd, O, M, diag, &pushes);
}

/* The build's settings from the caller's options: all-zero fields mean the defaults; an unknown
 * mode or weighting, or a negative or non-finite number, is refused. */
morph_status build_options_from(const morph_map_options &o, BuildOptions &B, morph_diagnostic *diag) {
    if (enum_int(o.mode) != MORPH_MAP_DIRECT && enum_int(o.mode) != MORPH_MAP_DISK) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_map_build: unknown mode %d", (int)o.mode);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    if (enum_int(o.weights) != MORPH_WEIGHTS_AUTO && enum_int(o.weights) != MORPH_WEIGHTS_MEAN_VALUE) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_map_build: unknown weights %d", (int)o.weights);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    if (o.spacing < 0 || o.max_area < 0 || o.min_angle_deg < 0 || o.tolerance < 0 || o.max_vertices < 0 ||
        !std::isfinite(o.spacing) || !std::isfinite(o.max_area) || !std::isfinite(o.min_angle_deg) || !std::isfinite(o.tolerance) ||
        o.smooth_iterations < 0 || o.smooth_ms < 0 || !std::isfinite(o.smooth_ms)) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_map_build: negative or non-finite option");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    B.spacing = o.spacing > 0 ? o.spacing : 8.0;
    B.max_area = o.max_area > 0 ? o.max_area : B.spacing * B.spacing;
    B.min_angle = o.min_angle_deg > 0 ? std::min(o.min_angle_deg, 30.0) : 25.0;
    B.tol = o.tolerance > 0 ? o.tolerance : 1e-10;
    B.mode = o.mode;
    B.no_repair = o.no_repair != 0;
    B.mean_value = o.weights == MORPH_WEIGHTS_MEAN_VALUE;
    B.max_vertices = o.max_vertices > 0 ? std::min(o.max_vertices, 1 << 26) : 4000000;
    B.smooth = o.smooth != 0;
    B.smooth_iterations = o.smooth_iterations > 0 ? o.smooth_iterations : 30;
    B.smooth_ms = o.smooth_ms;
    return MORPH_OK;
}

/* What morph_map_build runs in its allocation scope: the pipeline, and after a fold that no
 * connectivity repairs, the retry with travelling points, kept only where it succeeds. m is the
 * map built (the caller frees it on failure). */
morph_status build_with_retry(const morph_shape *src, const morph_shape *dst, const BuildOptions &B, const HookState &hook,
                              morph_map *&m, morph_diagnostic *diag) {
    m = hook_new<morph_map>();
    m->hook = hook;
    morph_status st = build_map(src, dst, B, m, diag);
    if (st != MORPH_ERR_FOLDOVER || B.no_repair) return st;
    /* a fold no connectivity repairs may be a point that travels round another feature */
    int inverted_first = m->info.inverted_coarse;
    morph_map *retry = hook_new<morph_map>();
    retry->hook = hook;
    morph_diagnostic scratch;
    std::memset(&scratch, 0, sizeof scratch);
    if (build_with_pushed_points(src, dst, B, retry, &scratch) != MORPH_OK) {
        hook_delete(retry);
        return st;
    }
    hook_delete(m);
    m = retry;
    morph_map_info &I = m->info;
    /* what the first connectivity folded counts as fixed by the Steiner-point layer */
    int more = std::max(1, inverted_first - I.inverted_coarse);
    I.inverted_coarse = std::max(I.inverted_coarse, inverted_first);
    I.repaired_by_layer[3] += more;
    diag_clear(diag);
    return MORPH_OK;
}

} /* namespace */

/* ============================================================================================
 * [SECTION] PATHS
 * Job: the intermediate mesh's vertex positions at t, on the linear path (each dense vertex on
 * its straight line) or the rigid one, with every rigid frame checked for folds and corrected.
 * How: the rigid path is as-rigid-as-possible shape interpolation (Alexa, Cohen-Or, Levin 2000)
 * in the normal-equations form of Baxter, Barla, Anjyo 2008. Per dense triangle of the source
 * mesh, the source-to-target Jacobian is split as J = R(theta) S (polar decomposition), with
 * theta chosen continuously over the dual graph; at t the triangle's wanted Jacobian is
 * R(t theta) ((1 - t) I + t S), and the vertices are the least-squares fit of those Jacobians,
 * H x = b(t) with H the (cotangent) Laplacian of the source mesh, the same for both coordinates
 * and every t. One vertex per connected part is pinned (the energy ignores translation), H is
 * ordered by nested dissection and factorised once per map (sparse Cholesky, up-looking), so a
 * frame costs its right-hand side and two triangular solves; each part is then moved so that
 * its area-weighted centroid travels on a straight line. A frame whose fit inverts a triangle
 * (exact test) has the vertices round the folds moved by the foldover-free untangler (the one
 * L3 uses) from the fitted positions, in rings of 4, 8, then 16 around the folds, each with a
 * bounded effort, until no triangle folds; what it could not unfold is reported, never hidden.
 * Invariants: t <= 0 gives the source positions and t >= 1 the target positions, bit for bit,
 * on both paths. The set-up is built at most once per map (under the map's lock, through the
 * map's allocator) and is immutable afterwards; a frame's positions depend only on (map, t,
 * path), never on threads or on earlier calls.
 * ========================================================================================== */

namespace {

const double kPathPi = 3.14159265358979323846;

/* A sparse Cholesky factor L of a symmetric positive definite matrix (A = L L^T), by columns,
 * each column's diagonal first. */
struct Cholesky {
    int n = 0;
    mvec<size_t> p; /* column starts, n + 1 */
    mvec<int> i;    /* row indices */
    mvec<double> x;
};

/* The rigid path's per-map set-up: per dense triangle its area-weighted barycentric gradients
 * on the source, its continuous rotation angle and its stretch; per vertex its unknown in the
 * factor's order (-1: pinned, or in no triangle), its part and its centroid weight; per part
 * its centroid at both ends; and the factor. `factored` is false when the factorisation met a
 * pivot that was not positive (a mesh of flat triangles): the path then starts from the linear
 * positions, still corrected for folds. */
struct RigidSetup {
    mvec<double> agrad;   /* 6 per triangle: area * gradient of each corner's barycentric function */
    mvec<double> theta;   /* per triangle */
    mvec<double> stretch; /* 3 per triangle: S00, S01, S11 */
    mvec<int> slot, part;
    mvec<double> weight;  /* a third of the source area of the vertex's triangles */
    mvec<Vec2> c0, c1;    /* per part: weighted centroid of the source and of the target positions */
    mvec<double> part_weight;
    Cholesky L;
    bool factored = false;
};

/* The connected parts of a triangle list over nv vertices (union-find over the triangles'
 * edges), numbered in the order of their lowest vertex; -1 for a vertex in no triangle.
 * Returns the number of parts. */
int mesh_parts(const mvec<int> &tri, int nv, mvec<int> &part) {
    mvec<int> up((size_t)nv);
    for (int v = 0; v < nv; v++) up[(size_t)v] = v;
    auto find = [&](int v) {
        while (up[(size_t)v] != v) v = up[(size_t)v] = up[(size_t)up[(size_t)v]];
        return v;
    };
    mvec<char> used((size_t)nv, 0);
    for (size_t k = 0; k + 2 < tri.size(); k += 3)
        for (int e = 0; e < 3; e++) {
            int a = find(tri[k + e]), b = find(tri[k + (e + 1) % 3]);
            used[(size_t)tri[k + e]] = 1;
            if (a != b) up[(size_t)std::max(a, b)] = std::min(a, b);
        }
    part.assign((size_t)nv, -1);
    mvec<int> id_of_root((size_t)nv, -1);
    int n = 0;
    for (int v = 0; v < nv; v++) {
        if (!used[(size_t)v]) continue;
        int r = find(v);
        if (id_of_root[(size_t)r] < 0) id_of_root[(size_t)r] = n++;
        part[(size_t)v] = id_of_root[(size_t)r];
    }
    return n;
}

/* The polar decomposition of a 2x2 matrix [a b; c d] of positive determinant: R(theta) S with
 * theta = atan2(c - b, a + d), the rotation nearest to it, and S = R(-theta) J symmetric
 * (its off-diagonal taken as the mean of the two, equal but for rounding). */
void polar2(double a, double b, double c, double d, double &theta, double s[3]) {
    theta = std::atan2(c - b, a + d);
    double cs = std::cos(theta), sn = std::sin(theta);
    s[0] = cs * a + sn * c;
    s[1] = 0.5 * ((cs * b + sn * d) + (cs * c - sn * a));
    s[2] = -sn * b + cs * d;
}

/* Makes the triangles' angles continuous: over each connected piece of the dual graph (edge
 * neighbours), breadth first from its lowest triangle, each angle is moved by a multiple of
 * 2 pi to within pi of the neighbour it was reached from; then the whole piece by one multiple
 * of 2 pi so that its area-weighted mean angle lies in (-pi, pi]. Neighbours then never differ
 * by a turn, and a piece does not spin the long way round. */
void unwrap_angles(const mvec<int> &tri, const mvec<double> &area, mvec<double> &theta) {
    int nt = (int)theta.size();
    mvec<int> nbr = edge_neighbours(tri);
    mvec<char> seen((size_t)nt, 0);
    mvec<int> queue;
    for (int s = 0; s < nt; s++) {
        if (seen[(size_t)s]) continue;
        queue.clear();
        queue.push_back(s);
        seen[(size_t)s] = 1;
        for (size_t h = 0; h < queue.size(); h++) {
            int t = queue[h];
            for (int k = 0; k < 3; k++) {
                int u = nbr[3 * (size_t)t + k];
                if (u < 0 || seen[(size_t)u]) continue;
                seen[(size_t)u] = 1;
                double d = theta[(size_t)u] - theta[(size_t)t];
                theta[(size_t)u] -= 2 * kPathPi * std::floor(d / (2 * kPathPi) + 0.5);
                queue.push_back(u);
            }
        }
        double sw = 0, sa = 0;
        for (int t : queue) { sw += area[(size_t)t]; sa += area[(size_t)t] * theta[(size_t)t]; }
        double mean = sw > 0 ? sa / sw : 0.0;
        double shift = 2 * kPathPi * std::ceil((mean - kPathPi) / (2 * kPathPi));
        if (shift != 0)
            for (int t : queue) theta[(size_t)t] -= shift;
    }
}

/* Nested dissection of the vertex set `vs` (positions p, adjacency adj_start/adj): split at
 * the median of the wider coordinate, take as separator the vertices of the lower half with a
 * neighbour in the upper half, order each half the same way, then the separator last. Sets of
 * 16 or fewer keep their order (smaller leaves than that save little fill). On a planar mesh the separators are about the square root of
 * the set, and the factor's fill about n log n instead of the n^1.5 of a banded order. */
void dissect(mvec<int> &vs, const mvec<Vec2> &p, const mvec<int> &adj_start, const mvec<int> &adj, mvec<int> &stamp,
             mvec<char> &side, int &next_stamp, mvec<int> &order) {
    if (vs.size() <= 16) {
        order.insert(order.end(), vs.begin(), vs.end());
        return;
    }
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (int v : vs) {
        x0 = std::min(x0, p[(size_t)v].x); x1 = std::max(x1, p[(size_t)v].x);
        y0 = std::min(y0, p[(size_t)v].y); y1 = std::max(y1, p[(size_t)v].y);
    }
    const bool by_x = x1 - x0 >= y1 - y0;
    auto less = [&](int a, int b) {
        double ka = by_x ? p[(size_t)a].x : p[(size_t)a].y, kb = by_x ? p[(size_t)b].x : p[(size_t)b].y;
        return ka < kb || (ka == kb && a < b);
    };
    size_t mid = vs.size() / 2;
    std::nth_element(vs.begin(), vs.begin() + (long)mid, vs.end(), less);
    const int id = next_stamp++;
    for (size_t k = 0; k < vs.size(); k++) {
        stamp[(size_t)vs[k]] = id;
        side[(size_t)vs[k]] = k < mid ? 0 : 1;
    }
    mvec<int> lower, upper, sep;
    for (size_t k = 0; k < mid; k++) {
        int v = vs[k];
        bool cut = false;
        for (int q = adj_start[(size_t)v]; q < adj_start[(size_t)v + 1] && !cut; q++) {
            int u = adj[(size_t)q];
            cut = stamp[(size_t)u] == id && side[(size_t)u] == 1;
        }
        (cut ? sep : lower).push_back(v);
    }
    upper.assign(vs.begin() + (long)mid, vs.end());
    release(vs);
    dissect(lower, p, adj_start, adj, stamp, side, next_stamp, order);
    dissect(upper, p, adj_start, adj, stamp, side, next_stamp, order);
    order.insert(order.end(), sep.begin(), sep.end());
}

/* The elimination tree of C (upper triangle by columns, Cp/Ci) and, per column of L, its entry
 * count: the row patterns come from the tree (ereach of Davis, "Direct Methods for Sparse
 * Linear Systems", 2006). */
int chol_reach(int k, const mvec<size_t> &Cp, const mvec<int> &Ci, const mvec<int> &parent, mvec<int> &mark,
               mvec<int> &stack) {
    int n = (int)parent.size(), top = n, len;
    mark[(size_t)k] = k;
    for (size_t q = Cp[(size_t)k]; q < Cp[(size_t)k + 1]; q++) {
        int i = Ci[q];
        if (i > k) continue;
        for (len = 0; mark[(size_t)i] != k; i = parent[(size_t)i]) {
            stack[(size_t)len++] = i;
            mark[(size_t)i] = k;
        }
        while (len > 0) stack[(size_t)--top] = stack[(size_t)--len];
    }
    return top;
}

/* Factorises the symmetric matrix whose upper triangle C holds by columns (Cp, Ci, Cx), row by
 * row (the up-looking Cholesky of Davis 2006): row k of L solves a triangular system on the
 * rows its elimination-tree reach names. False on a pivot that is not positive. */
bool chol_factor(int n, const mvec<size_t> &Cp, const mvec<int> &Ci, const mvec<double> &Cx, Cholesky &L) {
    mvec<int> parent((size_t)n, -1), ancestor((size_t)n, -1);
    for (int k = 0; k < n; k++)
        for (size_t q = Cp[(size_t)k]; q < Cp[(size_t)k + 1]; q++)
            for (int i = Ci[q], next; i != -1 && i < k; i = next) {
                next = ancestor[(size_t)i];
                ancestor[(size_t)i] = k;
                if (next == -1) parent[(size_t)i] = k;
            }
    release(ancestor);
    mvec<int> mark((size_t)n, -1), stack((size_t)n);
    mvec<size_t> count((size_t)n, 1);
    for (int k = 0; k < n; k++) {
        int top = chol_reach(k, Cp, Ci, parent, mark, stack);
        for (int q = top; q < n; q++) count[(size_t)stack[(size_t)q]]++;
    }
    L.n = n;
    L.p.assign((size_t)n + 1, 0);
    for (int k = 0; k < n; k++) L.p[(size_t)k + 1] = L.p[(size_t)k] + count[(size_t)k];
    L.i.assign(L.p[(size_t)n], 0);
    L.x.assign(L.p[(size_t)n], 0.0);
    mvec<size_t> &fill = count;
    for (int k = 0; k < n; k++) fill[(size_t)k] = L.p[(size_t)k];
    std::fill(mark.begin(), mark.end(), -1);
    mvec<double> x((size_t)n, 0.0);
    for (int k = 0; k < n; k++) {
        int top = chol_reach(k, Cp, Ci, parent, mark, stack);
        x[(size_t)k] = 0;
        for (size_t q = Cp[(size_t)k]; q < Cp[(size_t)k + 1]; q++)
            if (Ci[q] <= k) x[(size_t)Ci[q]] = Cx[q];
        double d = x[(size_t)k];
        x[(size_t)k] = 0;
        for (; top < n; top++) {
            int i = stack[(size_t)top];
            double lki = x[(size_t)i] / L.x[L.p[(size_t)i]];
            x[(size_t)i] = 0;
            for (size_t q = L.p[(size_t)i] + 1; q < fill[(size_t)i]; q++) x[(size_t)L.i[q]] -= L.x[q] * lki;
            d -= lki * lki;
            size_t q = fill[(size_t)i]++;
            L.i[q] = k;
            L.x[q] = lki;
        }
        if (!(d > 0) || !std::isfinite(d)) return false;
        size_t q = fill[(size_t)k]++;
        L.i[q] = k;
        L.x[q] = std::sqrt(d);
    }
    return true;
}

/* Solves L L^T x = b in place for two interleaved columns (x and y). */
void chol_solve2(const Cholesky &L, double *b) {
    const size_t *P = L.p.data();
    const int *I = L.i.data();
    const double *X = L.x.data();
    for (int j = 0; j < L.n; j++) {
        D2 v = d2_load(b + 2 * (size_t)j) * d2_set(1.0 / X[P[j]]);
        d2_store(b + 2 * (size_t)j, v);
        for (size_t q = P[j] + 1; q < P[j + 1]; q++) {
            double *r = b + 2 * (size_t)I[q];
            d2_store(r, d2_load(r) - d2_set(X[q]) * v);
        }
    }
    for (int j = L.n - 1; j >= 0; j--) {
        D2 s = d2_load(b + 2 * (size_t)j);
        for (size_t q = P[j] + 1; q < P[j + 1]; q++) s = s - d2_set(X[q]) * d2_load(b + 2 * (size_t)I[q]);
        d2_store(b + 2 * (size_t)j, s * d2_set(1.0 / X[P[j]]));
    }
}

/* The vertex graph of a triangle list as adjacency lists: each vertex's neighbours in the order
 * its triangles (vertex_triangles) first name them, each once. */
void vertex_graph(const mvec<int> &tri, int nv, mvec<int> &start, mvec<int> &adj) {
    mvec<int> vs, vl, seen((size_t)nv, -1);
    vertex_triangles(tri, nv, vs, vl);
    start.assign((size_t)nv + 1, 0);
    adj.clear();
    adj.reserve(2 * vl.size());
    for (int v = 0; v < nv; v++) {
        for (int q = vs[(size_t)v]; q < vs[(size_t)v + 1]; q++)
            for (int k = 0; k < 3; k++) {
                int u = tri[3 * (size_t)vl[(size_t)q] + (size_t)k];
                if (u == v || seen[(size_t)u] == v) continue;
                seen[(size_t)u] = v;
                adj.push_back(u);
            }
        start[(size_t)v + 1] = (int)adj.size();
    }
}

/* Per triangle: the area-weighted barycentric gradients on the source, and the rotation and
 * stretch of its source-to-target Jacobian (angles made continuous). */
void rigid_triangles(const morph_map *M, RigidSetup &R) {
    const mvec<int> &tri = M->tri[0];
    const mvec<Vec2> &xs = M->xy[0], &xd = M->mapped[0];
    size_t nt = tri.size() / 3;
    R.agrad.resize(6 * nt);
    R.theta.resize(nt);
    R.stretch.resize(3 * nt);
    mvec<double> area(nt);
    for (size_t t = 0; t < nt; t++) {
        const int *c = &tri[3 * t];
        Vec2 p[3] = {xs[(size_t)c[0]], xs[(size_t)c[1]], xs[(size_t)c[2]]};
        Vec2 q[3] = {xd[(size_t)c[0]], xd[(size_t)c[1]], xd[(size_t)c[2]]};
        double a = 0.5 * cross(p[1] - p[0], p[2] - p[0]);
        area[t] = a > 0 ? a : 0.0;
        double g[6] = {0, 0, 0, 0, 0, 0};
        if (a > 0)
            for (int i = 0; i < 3; i++) {
                Vec2 e = p[(i + 2) % 3] - p[(i + 1) % 3];
                g[2 * i] = -e.y / (2 * a);
                g[2 * i + 1] = e.x / (2 * a);
            }
        /* J = sum_i q_i grad_i^T */
        double j00 = 0, j01 = 0, j10 = 0, j11 = 0;
        for (int i = 0; i < 3; i++) {
            j00 += q[i].x * g[2 * i]; j01 += q[i].x * g[2 * i + 1];
            j10 += q[i].y * g[2 * i]; j11 += q[i].y * g[2 * i + 1];
        }
        double th = 0, s[3] = {1, 0, 1};
        if (a > 0 && j00 * j11 - j01 * j10 > 0) polar2(j00, j01, j10, j11, th, s);
        R.theta[t] = th;
        for (int k = 0; k < 3; k++) R.stretch[3 * t + (size_t)k] = s[k];
        for (int k = 0; k < 6; k++) R.agrad[6 * t + (size_t)k] = area[t] * g[k];
    }
    unwrap_angles(tri, area, R.theta);
    /* the centroid weights */
    R.weight.assign(xs.size(), 0.0);
    for (size_t t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) R.weight[(size_t)tri[3 * t + (size_t)k]] += area[t] / 3;
}

/* The system's unknowns (every vertex in a triangle but one pinned per part, in nested
 * dissection order), the parts' end centroids, and H = sum_t area_t G_t^T G_t assembled in that
 * order (upper triangle, by columns) and factorised. */
void rigid_system(const morph_map *M, RigidSetup &R) {
    const mvec<int> &tri = M->tri[0];
    const mvec<Vec2> &xs = M->xy[0], &xd = M->mapped[0];
    int nv = (int)xs.size();
    int np = mesh_parts(tri, nv, R.part);
    R.c0.assign((size_t)np, {0, 0});
    R.c1.assign((size_t)np, {0, 0});
    R.part_weight.assign((size_t)np, 0.0);
    mvec<char> pinned((size_t)np, 0);
    mvec<int> free_vs;
    for (int v = 0; v < nv; v++) {
        int c = R.part[(size_t)v];
        if (c < 0) continue;
        double w = R.weight[(size_t)v];
        R.c0[(size_t)c] = R.c0[(size_t)c] + w * xs[(size_t)v];
        R.c1[(size_t)c] = R.c1[(size_t)c] + w * xd[(size_t)v];
        R.part_weight[(size_t)c] += w;
        if (!pinned[(size_t)c]) pinned[(size_t)c] = 1; /* its lowest vertex */
        else free_vs.push_back(v);
    }
    for (int c = 0; c < np; c++) {
        double w = R.part_weight[(size_t)c] > 0 ? 1.0 / R.part_weight[(size_t)c] : 0.0;
        R.c0[(size_t)c] = w * R.c0[(size_t)c];
        R.c1[(size_t)c] = w * R.c1[(size_t)c];
    }
    mvec<int> order, start, adj;
    vertex_graph(tri, nv, start, adj);
    {
        mvec<int> stamp((size_t)nv, -1);
        mvec<char> side((size_t)nv, 0);
        order.reserve(free_vs.size());
        int next_stamp = 0;
        dissect(free_vs, xs, start, adj, stamp, side, next_stamp, order);
    }
    R.slot.assign((size_t)nv, -1);
    for (size_t k = 0; k < order.size(); k++) R.slot[(size_t)order[k]] = (int)k;
    int n = (int)order.size();
    /* H on the vertex graph (an entry per adjacency, the diagonal apart), summed in the order
     * of the triangles: area g_i . g_j = (area g_i) . (area g_j) / area */
    mvec<double> off(adj.size(), 0.0), diag((size_t)nv, 0.0);
    size_t nt = tri.size() / 3;
    for (size_t t = 0; t < nt; t++) {
        const int *c = &tri[3 * t];
        const double *g = &R.agrad[6 * t];
        double ar = 0.5 * cross(xs[(size_t)c[1]] - xs[(size_t)c[0]], xs[(size_t)c[2]] - xs[(size_t)c[0]]);
        if (!(ar > 0)) continue;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double v = (g[2 * i] * g[2 * j] + g[2 * i + 1] * g[2 * j + 1]) / ar;
                if (i == j) { diag[(size_t)c[i]] += v; continue; }
                int q = start[(size_t)c[i]];
                while (adj[(size_t)q] != c[j]) q++;
                off[(size_t)q] += v;
            }
    }
    /* the upper triangle in the unknowns' order, by columns: column k holds the rows of the
     * neighbours ordered before it, then the diagonal */
    mvec<size_t> Cp((size_t)n + 1, 0);
    mvec<int> Ci;
    mvec<double> Cx;
    Ci.reserve((adj.size() + 2 * (size_t)n) / 2);
    Cx.reserve(Ci.capacity());
    for (int k = 0; k < n; k++) {
        int v = order[(size_t)k];
        for (int q = start[(size_t)v]; q < start[(size_t)v + 1]; q++) {
            int r = R.slot[(size_t)adj[(size_t)q]];
            if (r < 0 || r > k) continue;
            Ci.push_back(r);
            Cx.push_back(off[(size_t)q]);
        }
        Ci.push_back(k);
        Cx.push_back(diag[(size_t)v]);
        Cp[(size_t)k + 1] = Ci.size();
    }
    release(order);
    release(off);
    release(adj);
    R.factored = chol_factor(n, Cp, Ci, Cx, R.L);
    if (!R.factored) R.L = Cholesky();
}

/* The rigid set-up of a map, built once (whatever the number of threads asking) under the
 * map's allocator, as the point-location grid is; null when that ran out of memory (a later
 * call tries again). Built on first use rather than by the build: it costs about a build's
 * solve and several times the map's memory, which a map only rendered linearly or only
 * queried never needs. */
const RigidSetup *rigid_setup(const morph_map *M) {
    if (M->rigid_built.load(std::memory_order_acquire)) return M->rigid;
    std::lock_guard<std::mutex> guard(M->rigid_lock);
    if (!M->rigid_built.load(std::memory_order_relaxed)) {
        AllocScope scope(&M->hook);
        RigidSetup *R = nullptr;
        try {
            R = hook_new<RigidSetup>();
            rigid_triangles(M, *R);
            rigid_system(M, *R);
        } catch (const std::bad_alloc &) {
            hook_delete(R); /* nothing half-built stays */
            return nullptr;
        }
        M->rigid = R;
        M->rigid_built.store(true, std::memory_order_release);
    }
    return M->rigid;
}

/* The least-squares fit at t of the triangles' interpolated Jacobians R(t theta)((1-t)I + tS):
 * the right-hand side b(t) = sum_t area_t G_t^T A_t(t), two triangular solves, and each part
 * moved so that its weighted centroid is (1 - t) c0 + t c1. Vertices in no triangle move
 * linearly. */
void rigid_fit(const morph_map *M, const RigidSetup &R, double t, mvec<Vec2> &pos) {
    const mvec<int> &tri = M->tri[0];
    size_t nv = M->xy[0].size(), nt = tri.size() / 3;
    mvec<double> b(2 * (size_t)R.L.n, 0.0);
    for (size_t k = 0; k < nt; k++) {
        double th = t * R.theta[k], cs = std::cos(th), sn = std::sin(th);
        const double *s = &R.stretch[3 * k];
        double m00 = (1 - t) + t * s[0], m01 = t * s[1], m11 = (1 - t) + t * s[2];
        double a00 = cs * m00 - sn * m01, a01 = cs * m01 - sn * m11;
        double a10 = sn * m00 + cs * m01, a11 = sn * m01 + cs * m11;
        const double *g = &R.agrad[6 * k];
        for (int i = 0; i < 3; i++) {
            int q = R.slot[(size_t)tri[3 * k + (size_t)i]];
            if (q < 0) continue;
            b[2 * (size_t)q] += a00 * g[2 * i] + a01 * g[2 * i + 1];
            b[2 * (size_t)q + 1] += a10 * g[2 * i] + a11 * g[2 * i + 1];
        }
    }
    chol_solve2(R.L, b.data());
    pos.resize(nv);
    size_t np = R.c0.size();
    mvec<Vec2> sum(np, {0, 0});
    for (size_t v = 0; v < nv; v++) {
        int q = R.slot[v], c = R.part[v];
        if (c < 0) { pos[v] = lerp(M->xy[0][v], M->mapped[0][v], t); continue; }
        pos[v] = q >= 0 ? Vec2{b[2 * (size_t)q], b[2 * (size_t)q + 1]} : Vec2{0, 0};
        sum[(size_t)c] = sum[(size_t)c] + R.weight[v] * pos[v];
    }
    for (size_t c = 0; c < np; c++) {
        double w = R.part_weight[c] > 0 ? 1.0 / R.part_weight[c] : 0.0;
        sum[c] = lerp(R.c0[c], R.c1[c], t) - w * sum[c];
    }
    for (size_t v = 0; v < nv; v++)
        if (R.part[v] >= 0) pos[v] = pos[v] + sum[(size_t)R.part[v]];
}

/* Unfolds a frame: the vertices within `rings` rings of the folded triangles move under the
 * foldover-free untangler (reference: the source mesh), starting from the fitted positions;
 * four rings, then eight, then sixteen, until nothing folds. Each try has an effort bound in
 * proportion to the triangles that move (a frame's correction stays a bounded multiple of a
 * local solve); the state with the fewest folds is kept. Returns the folds left; *moved counts
 * the vertices that moved. */
int unfold_frame(const morph_map *M, mvec<Vec2> &pos, int *moved) {
    const mvec<int> &tri = M->tri[0];
    size_t nv = pos.size(), nt = tri.size() / 3;
    mvec<Vec2> fitted(pos.begin(), pos.end());
    mvec<int> vs, vl;
    vertex_triangles(tri, (int)nv, vs, vl);
    int folds = count_folds(tri, pos), fewest = folds;
    mvec<Vec2> best(pos.begin(), pos.end()); /* a failed try may leave more folds than it found */
    for (int rings = 4; folds > 0 && rings <= 16; rings *= 2) {
        mvec<int> depth(nv, -1), queue;
        for (size_t t = 0; t < nt; t++)
            if (orient(pos[(size_t)tri[3 * t]], pos[(size_t)tri[3 * t + 1]], pos[(size_t)tri[3 * t + 2]]) <= 0)
                for (int k = 0; k < 3; k++)
                    if (depth[(size_t)tri[3 * t + (size_t)k]] < 0) {
                        depth[(size_t)tri[3 * t + (size_t)k]] = 0;
                        queue.push_back(tri[3 * t + (size_t)k]);
                    }
        for (size_t h = 0; h < queue.size(); h++) {
            int v = queue[h];
            if (depth[(size_t)v] >= rings) continue;
            for (int q = vs[(size_t)v]; q < vs[(size_t)v + 1]; q++)
                for (int k = 0; k < 3; k++) {
                    int w = tri[3 * (size_t)vl[(size_t)q] + (size_t)k];
                    if (depth[(size_t)w] < 0) { depth[(size_t)w] = depth[(size_t)v] + 1; queue.push_back(w); }
                }
        }
        mvec<char> locked(nv, 0);
        for (size_t v = 0; v < nv; v++) locked[v] = depth[v] < 0;
        Untangler U(tri, M->xy[0], pos, locked);
        U.budget = std::max(2e5, 1000.0 * (double)U.active.size());
        U.run(40, 200);
        folds = count_folds(tri, pos);
        if (folds < fewest) {
            fewest = folds;
            best.assign(pos.begin(), pos.end());
        }
        if (queue.size() >= nv) break; /* the whole mesh moved */
    }
    if (folds > fewest) pos.swap(best);
    folds = fewest;
    int n = 0;
    for (size_t v = 0; v < nv; v++) n += !same(pos[v], fitted[v]);
    *moved = n;
    return folds;
}

/* The intermediate positions at t (in [0, 1]) on `path`, into pos, and what the path needed
 * into *info when given. The linear path is (1 - t) source + t target, exactly the target at
 * t = 1; the rigid one is rigid_fit, unfolded where it folds. MORPH_ERR_OUT_OF_MEMORY when the
 * rigid set-up could not be built; other allocation failures throw. */
morph_status path_positions(const morph_map *M, double t, morph_path path, mvec<Vec2> &pos, morph_path_info *info) {
    const mvec<Vec2> &xs = M->xy[0], &xd = M->mapped[0];
    size_t nv = xs.size();
    morph_path_info I = {0, 0, 0};
    pos.resize(nv);
    if (path != MORPH_PATH_RIGID || t <= 0 || t >= 1) {
        for (size_t i = 0; i < nv; i++) pos[i] = t >= 1 ? xd[i] : lerp(xs[i], xd[i], t);
        if (info) I.inverted_before = I.inverted = count_folds(M->tri[0], pos);
    } else {
        const RigidSetup *R = rigid_setup(M);
        if (!R) return MORPH_ERR_OUT_OF_MEMORY;
        if (R->factored) rigid_fit(M, *R, t, pos);
        else
            for (size_t i = 0; i < nv; i++) pos[i] = lerp(xs[i], xd[i], t);
        I.inverted_before = count_folds(M->tri[0], pos);
        I.inverted = I.inverted_before > 0 ? unfold_frame(M, pos, &I.corrected_vertices) : 0;
    }
    if (info) *info = I;
    return MORPH_OK;
}

} /* namespace */

/* The map's rigid set-up goes with it (under the hook the map is destroyed with). */
morph_map::~morph_map() { hook_delete(rigid); }

/* ============================================================================================
 * [SECTION] RENDERING
 * Job: morph frames, deformations and mesh export from a built map.
 * How: the intermediate mesh (linear vertex paths at t) is rasterised triangle by triangle with
 * a top-left rule on vertex positions snapped to 1/256 px (integer edge functions, so a pixel on
 * a shared edge belongs to exactly one triangle). Within a triangle the source and target
 * points are affine in the pixel position, so they are stepped along each span in fixed point
 * (16.16 in 32-bit lanes for nearly every triangle); a small triangle's rows are tested eight
 * pixels at a time (sixteen with AVX-512) against its edge functions instead of walked as
 * spans. The pixels of a band are queued and sampled bilinearly (clamped edges) in
 * premultiplied alpha and mixed at w in one pass, eight at a time where the CPU has AVX2 and
 * sixteen where it has AVX-512 (the same integers on every path). The outline's exact pixel
 * coverage comes from a signed-area accumulation of the intermediate outline edges, row band
 * by row band; pixels the outline only grazes take the colour of the outline triangle that
 * touches them, extrapolated. Work is split in bands of kBand rows aligned to the image (a
 * triangle is set up in the first band it reaches and handed on to the next), so any row range
 * or thread split computes every pixel the same way (bit-identical output).
 * Entry: frame_setup prepares a frame in named steps (frame_positions: the intermediate mesh at
 * t, where another vertex path slots in; frame_triangles; frame_band_lists; frame_band_parts),
 * then run_rows hands bands to workers, render_rows walks a worker's bands and render_band
 * shades one (a triangle's spans, then the band's colours and its outline coverage).
 * Invariants: nothing outside [row_begin, row_end) x [0, width) of the output is written; no
 * buffer is read outside its view.
 * ========================================================================================== */

namespace {

#if defined(__GNUC__) || defined(__clang__)
#define MORPH_HOT_INLINE inline __attribute__((always_inline))
#else
#define MORPH_HOT_INLINE inline
#endif

/* rows per band: 32 against 16 made a 1024x1024 frame 6% faster on one thread and 10% on two
 * (fewer triangles cut by a band edge and set up twice); 64 is another 3-4% on one thread since
 * the set-up is batched, but its scratch sizes defeat a workspace's reuse in the two-thread
 * test (a second call allocates one block afresh) */
const int kBand = 32;
const int kMaxImageSide = 1 << 15;

bool image_ok(const morph_image *im, bool writable, int *stride_out) {
    (void)writable;
    if (!im || !im->data || im->width <= 0 || im->height <= 0) return false;
    if (im->width > kMaxImageSide || im->height > kMaxImageSide) return false;
    if (im->channels != 1 && im->channels != 3 && im->channels != 4) return false;
    long long row = (long long)im->width * im->channels;
    long long stride = im->stride == 0 ? row : im->stride;
    if (stride < row) return false;
    if (stride > (1ll << 31) - 1) return false;
    *stride_out = (int)stride;
    return true;
}

struct View {
    const unsigned char *data;
    int w, h, stride, ch;
};

View view_of(const morph_image *im, int stride) { return {im->data, im->width, im->height, stride, im->channels}; }

struct Px {
    float r, g, b, a; /* premultiplied, 0..255 */
};

inline Px fetch(const View &v, int x, int y) {
    const unsigned char *p = v.data + (size_t)y * v.stride + (size_t)x * v.ch;
    if (v.ch == 4) {
        float a = p[3];
        if (p[3] == 255) return {(float)p[0], (float)p[1], (float)p[2], 255.f};
        float s = a / 255.f;
        return {p[0] * s, p[1] * s, p[2] * s, a};
    }
    if (v.ch == 3) return {(float)p[0], (float)p[1], (float)p[2], 255.f};
    return {(float)p[0], (float)p[0], (float)p[0], 255.f};
}

/* Bilinear sample at continuous position (x, y), pixel centres at +0.5, clamped edges. */
inline Px bilinear(const View &v, double x, double y) {
    double u = x - 0.5, w = y - 0.5;
    double fu = std::floor(u), fw = std::floor(w);
    int x0 = (int)std::max(-1.0, std::min((double)v.w, fu)), y0 = (int)std::max(-1.0, std::min((double)v.h, fw));
    float ax = (float)(u - fu), ay = (float)(w - fw);
    if (fu < -1 || fu > v.w) ax = 0;
    if (fw < -1 || fw > v.h) ay = 0;
    int x1 = x0 + 1, y1 = y0 + 1;
    x0 = std::max(0, std::min(v.w - 1, x0));
    x1 = std::max(0, std::min(v.w - 1, x1));
    y0 = std::max(0, std::min(v.h - 1, y0));
    y1 = std::max(0, std::min(v.h - 1, y1));
    Px a = fetch(v, x0, y0), b = fetch(v, x1, y0), c = fetch(v, x0, y1), d = fetch(v, x1, y1);
    float bx = 1.f - ax, by = 1.f - ay;
    Px r;
    r.r = (a.r * bx + b.r * ax) * by + (c.r * bx + d.r * ax) * ay;
    r.g = (a.g * bx + b.g * ax) * by + (c.g * bx + d.g * ax) * ay;
    r.b = (a.b * bx + b.b * ax) * by + (c.b * bx + d.b * ax) * ay;
    r.a = (a.a * bx + b.a * ax) * by + (c.a * bx + d.a * ax) * ay;
    return r;
}

inline unsigned char to_u8(float v) {
    v = v + 0.5f;
    if (!(v > 0)) return 0;
    if (v >= 255.f) return 255;
    return (unsigned char)v;
}

inline void store(unsigned char *p, int ch, Px c) {
    if (ch == 4) {
        if (c.a <= 0.f) { p[0] = p[1] = p[2] = p[3] = 0; return; }
        float s = c.a >= 255.f ? 1.f : 255.f / c.a;
        p[0] = to_u8(c.r * s);
        p[1] = to_u8(c.g * s);
        p[2] = to_u8(c.b * s);
        p[3] = to_u8(c.a);
    } else if (ch == 3) {
        p[0] = to_u8(c.r);
        p[1] = to_u8(c.g);
        p[2] = to_u8(c.b);
    } else {
        p[0] = to_u8(0.299f * c.r + 0.587f * c.g + 0.114f * c.b);
    }
}

/* Per-triangle affine maps from the output pixel position to the source and target points. */
struct TriMap {
    double s[6], d[6];
    int nsub; /* supersamples per axis (high quality) */
};

/* A triangle of the intermediate mesh, ready to raster and shade: its corners snapped to
 * 1/256 px in counter-clockwise order, the box of pixel centres it can hold (clipped to the
 * output, the same whatever rows are rendered, so every split shades a pixel alike), and its
 * maps in fixed point at the box's corner pixel (i0, j0), 16.16 where `small`, else 32.32.
 * Where the maps do not fit fixed point, or the high-quality mode supersamples, `slow` is set
 * and `tm` is used. TriFixed is what the fixed-point paths need; FrameTri adds the float maps. */
struct TriFixed {
    int X[3], Y[3];
    int i0, j0, i1, j1;
    int tri;    /* in the mesh */
    bool slow;  /* shaded in floating point with tm */
    bool small; /* every position in the box lies within 2^14 px: fc, fdx, fdy are 16.16 */
    long long fc[4], fdx[4], fdy[4];
};

struct FrameTri : TriFixed {
    TriMap tm;
};

struct Frame {
    const morph_map *map;
    View src, dst, bgimg;
    bool have_bg = false;
    unsigned char *out;
    int ow, oh, ostride, och;
    double t, w;
    morph_background bg;
    Px color;
    bool hq, aa;
    bool deform = false;       /* colours from src only, outline alpha kept for compositing */
    const int *rtri = nullptr; /* the triangles rasterised (morph_map::render_tri, else the dense mesh's) */
    int nrt = 0;
    const int *rowner = nullptr; /* per outline edge, its frame triangle (null: the edge's own) */
    mvec<Vec2> pos;            /* intermediate positions */
    mvec<long long> fx;        /* snapped, 2 per vertex */
    mvec<int> band_start, band_tris; /* per band, its triangles in the order of shading */
    int nbands;
    size_t band_tris_max = 0, band_parts_max = 0; /* bounds over the bands, to size a worker's scratch */
    bool overlaps = true;      /* some intermediate triangle is inverted: spans may overlap */
    bool avx2 = false;         /* the CPU has AVX2 (and the build its path), and the caller allows it */
    bool avx512 = false;       /* likewise AVX-512 (F, BW and VL) */
    bool allow_avx2 = true, allow_avx512 = true; /* what the caller's limit allows */
    bool sse2 = true;          /* the caller allows SSE2 (where the build has it) */
    morph_path path = MORPH_PATH_LINEAR;  /* how the vertices travel ([SECTION] PATHS) */
    morph_path_info *path_info = nullptr; /* what the path needed, when the caller asks */
};

MORPH_HOT_INLINE TriMap tri_map(const Frame &F, int t) {
    const morph_map *M = F.map;
    const int *v = F.rtri + 3 * (size_t)t;
    Vec2 p0 = F.pos[v[0]], e1 = F.pos[v[1]] - p0, e2 = F.pos[v[2]] - p0;
    /* J [e1 e2] = [E1 E2] on each side, with one inverse of the pixel-space triangle */
    double inv = 1.0 / cross(e1, e2);
    double i00 = e2.y * inv, i01 = -e2.x * inv, i10 = -e1.y * inv, i11 = e1.x * inv;
    TriMap m;
    auto fill = [&](const mvec<Vec2> &to, double *a) {
        Vec2 b0 = to[v[0]], E1 = to[v[1]] - b0, E2 = to[v[2]] - b0;
        a[0] = E1.x * i00 + E2.x * i10;
        a[1] = E1.x * i01 + E2.x * i11;
        a[3] = E1.y * i00 + E2.y * i10;
        a[4] = E1.y * i01 + E2.y * i11;
        a[2] = b0.x - (a[0] * p0.x + a[1] * p0.y);
        a[5] = b0.y - (a[3] * p0.x + a[4] * p0.y);
    };
    fill(M->xy[0], m.s);
    fill(M->mapped[0], m.d);
    m.nsub = 1;
    if (F.hq) {
        double s1, s2, t1, t2;
        singular_values(m.s[0], m.s[1], m.s[3], m.s[4], s1, s2);
        singular_values(m.d[0], m.d[1], m.d[3], m.d[4], t1, t2);
        double k = std::max(s1, F.w > 0 ? t1 : 0.0);
        if (!(k >= 1)) k = 1;
        m.nsub = (int)std::min(8.0, std::ceil(k - 1e-9));
        if (m.nsub < 1) m.nsub = 1;
    }
    double zero = 0; /* stays 0 unless a coefficient is not finite */
    for (int i = 0; i < 6; i++) zero += m.s[i] * 0.0 + m.d[i] * 0.0;
    if (zero != 0.0) { std::memset(m.s, 0, sizeof m.s); std::memset(m.d, 0, sizeof m.d); }
    return m;
}

inline Px shade(const Frame &F, const TriMap &m, double x, double y) {
    if (m.nsub <= 1) {
        Px a = bilinear(F.src, m.s[0] * x + m.s[1] * y + m.s[2], m.s[3] * x + m.s[4] * y + m.s[5]);
        if (F.w <= 0) return a;
        Px b = bilinear(F.dst, m.d[0] * x + m.d[1] * y + m.d[2], m.d[3] * x + m.d[4] * y + m.d[5]);
        if (F.w >= 1) return b;
        float w = (float)F.w, u = 1.f - w;
        return {a.r * u + b.r * w, a.g * u + b.g * w, a.b * u + b.b * w, a.a * u + b.a * w};
    }
    Px acc = {0, 0, 0, 0};
    int n = m.nsub;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double sx = x - 0.5 + (i + 0.5) / n, sy = y - 0.5 + (j + 0.5) / n;
            TriMap one = m;
            one.nsub = 1;
            Px c = shade(F, one, sx, sy);
            acc.r += c.r; acc.g += c.g; acc.b += c.b; acc.a += c.a;
        }
    float k = 1.f / (n * n);
    return {acc.r * k, acc.g * k, acc.b * k, acc.a * k};
}

Px background_at(const Frame &F, int x, int y, const unsigned char *cur) {
    switch (F.bg) {
    case MORPH_BG_COLOR: return F.color;
    case MORPH_BG_IMAGE: {
        if (!F.have_bg) return {0, 0, 0, 0};
        int bx = std::min(x, F.bgimg.w - 1), by = std::min(y, F.bgimg.h - 1);
        return fetch(F.bgimg, bx, by);
    }
    case MORPH_BG_DISSOLVE: {
        /* the two whole images, unwarped, at the output's pixel centre scaled to each image */
        double cx = (x + 0.5) * F.src.w / F.ow, cy = (y + 0.5) * F.src.h / F.oh;
        Px a = bilinear(F.src, cx, cy);
        double dx = (x + 0.5) * F.dst.w / F.ow, dy = (y + 0.5) * F.dst.h / F.oh;
        Px b = bilinear(F.dst, dx, dy);
        float w = (float)F.w, u = 1.f - w;
        return {a.r * u + b.r * w, a.g * u + b.g * w, a.b * u + b.b * w, a.a * u + b.a * w};
    }
    case MORPH_BG_KEEP: {
        View o = {F.out, F.ow, F.oh, F.ostride, F.och};
        (void)cur;
        return fetch(o, x, y);
    }
    default: return {0, 0, 0, 0};
    }
}

const double kCoverageScale = 4294967296.0;

/* An area in 2^-32 px^2 units: integer sums are exact, so a closed outline adds up to whole pixels. */
inline long long to_area(double a) { return std::llround(a * kCoverageScale); }

/* A pixel's coverage from its summed area, clamped to [0, 1]. */
inline float coverage_of(long long area) {
    double c = std::fabs((double)area) * (1.0 / kCoverageScale);
    return (float)(c >= 1 - 1e-9 ? 1.0 : (c <= 1e-9 ? 0.0 : c));
}

/* The signed area of edge (x0,y0)->(x1,y1) over the pixel rows [r0, r1), as contributions
 * add(row, column, area, triangle): a pixel's coverage is the sum of the contributions at or
 * left of it in its row (the part of an edge's area right of the edge's own pixel goes to the
 * next column, and area left of the image to column 0). A contribution that names the
 * triangle marks a pixel the outline passes through, whose colour comes from that triangle. */
template <class Add>
void accumulate(double x0, double y0, double x1, double y1, int r0, int r1, int W, int tri, Add add) {
    if (y0 == y1) {
        /* no area, but the pixels it runs through are partly covered: they need its triangle */
        int r = (int)std::floor(y0);
        for (int rr = (y0 == r ? r - 1 : r); rr <= r; rr++) {
            if (rr < r0 || rr >= r1) continue;
            int c0 = std::max(0, (int)std::floor(std::min(x0, x1))), c1 = std::min(W - 1, (int)std::floor(std::max(x0, x1)));
            for (int c = c0; c <= c1; c++) add(rr, c, 0ll, tri);
        }
        return;
    }
    double dir = y1 > y0 ? 1.0 : -1.0;
    if (y0 > y1) { std::swap(x0, x1); std::swap(y0, y1); }
    int ra = std::max(r0, (int)std::floor(y0)), rb = std::min(r1 - 1, (int)std::ceil(y1) - 1);
    double dxdy = (x1 - x0) / (y1 - y0);
    for (int r = ra; r <= rb; r++) {
        double ya = std::max(y0, (double)r), yb = std::min(y1, (double)r + 1);
        if (yb <= ya) continue;
        double xa = x0 + (ya - y0) * dxdy, xb = x0 + (yb - y0) * dxdy;
        double dy = (yb - ya) * dir;
        double lo = std::min(xa, xb), hi = std::max(xa, xb);
        int c0 = (int)std::floor(lo), c1 = (int)std::floor(hi);
        if (c0 == c1 || hi - lo < 1e-12) {
            int c = c0;
            double f = 0.5 * (xa + xb) - c;
            if (c < 0) add(r, 0, to_area(dy), -1);
            else if (c < W) {
                long long whole = to_area(dy), part = to_area(dy * f);
                add(r, c, whole - part, tri);
                add(r, c + 1, part, -1);
            }
            continue;
        }
        /* split at integer x; y is linear in x along the piece */
        double slope = dy / (hi - lo); /* dy per unit x */
        for (int c = c0; c <= c1; c++) {
            double u0 = std::max(lo, (double)c), u1 = std::min(hi, (double)c + 1);
            if (u1 <= u0) continue;
            double d = (u1 - u0) * slope;
            if (c < 0) { add(r, 0, to_area(d), -1); continue; }
            if (c >= W) continue;
            double f = 0.5 * (u0 + u1) - c;
            long long whole = to_area(d), part = to_area(d * f);
            add(r, c, whole - part, tri);
            add(r, c + 1, part, -1);
        }
    }
}

/* ---- the fixed-point span path ---------------------------------------------------------
 * Within a triangle the source point is affine in the pixel position, so along a span it is
 * stepped in 32.32 fixed point; the bilinear weights are its fraction rounded to 8 bits. Colours
 * are premultiplied RGBA8 packed in a uint32 (R in the low byte) and interpolated two channels
 * per multiply. Positions with a zero fraction give the pixel itself, exactly. */


MORPH_HOT_INLINE uint32_t premultiply(uint32_t c) {
    uint32_t a = c >> 24;
    if (a == 255) return c;
    auto mul = [a](uint32_t v) {
        uint32_t x = v * a + 128;
        return (x + (x >> 8)) >> 8; /* round(v * a / 255) */
    };
    return mul(c & 255) | mul((c >> 8) & 255) << 8 | mul((c >> 16) & 255) << 16 | a << 24;
}

template <int CH>
MORPH_HOT_INLINE uint32_t load_px(const unsigned char *p) {
    if (CH == 4) return premultiply((uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24);
    if (CH == 3) return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | 0xFF000000u;
    return (uint32_t)p[0] * 0x010101u | 0xFF000000u;
}

/* (1 - f/256) a + (f/256) b per channel, rounded; f in [0, 256]. */
MORPH_HOT_INLINE uint32_t lerp_px(uint32_t a, uint32_t b, uint32_t f) {
    uint32_t g = 256 - f;
    uint32_t rb = (((a & 0x00FF00FFu) * g + (b & 0x00FF00FFu) * f + 0x00800080u) >> 8) & 0x00FF00FFu;
    uint32_t ag = (((a >> 8) & 0x00FF00FFu) * g + ((b >> 8) & 0x00FF00FFu) * f + 0x00800080u) & 0xFF00FF00u;
    return rb | ag;
}

struct FixedImage {
    const unsigned char *data;
    long long w1, h1; /* last column and row */
    size_t stride;
};

/* A sample position in 1/256 px ("q8"): the 32.32 position less half a pixel, rounded to the
 * nearest 1/256, as floor((U + 2^23) / 2^24). Its integer part is the left (top) tap, its low
 * byte the weight of the right (bottom) one. A position a pixel or more outside the image
 * samples the edge pixel whatever its fraction, so clamping it there changes nothing and makes
 * it fit 32 bits. */
inline int32_t q8_of(long long U, long long last) {
    long long v = (U + (1ll << 23)) >> 24;
    return (int32_t)std::max(-256ll, std::min((last + 1) * 256, v));
}

/* The bilinear sample at a q8 position, edges clamped. */
template <int CH>
MORPH_HOT_INLINE uint32_t bilinear_q8(const FixedImage &im, int32_t u, int32_t v) {
    long long xi = u >> 8, yi = v >> 8;
    uint32_t fx = (uint32_t)u & 255u, fy = (uint32_t)v & 255u;
    size_t x0 = (size_t)std::max(0ll, std::min(im.w1, xi)), x1 = (size_t)std::max(0ll, std::min(im.w1, xi + 1));
    size_t y0 = (size_t)std::max(0ll, std::min(im.h1, yi)), y1 = (size_t)std::max(0ll, std::min(im.h1, yi + 1));
    const unsigned char *r0 = im.data + y0 * im.stride, *r1 = im.data + y1 * im.stride;
    uint32_t top = lerp_px(load_px<CH>(r0 + x0 * CH), load_px<CH>(r0 + x1 * CH), fx);
    uint32_t bot = lerp_px(load_px<CH>(r1 + x0 * CH), load_px<CH>(r1 + x1 * CH), fx);
    return lerp_px(top, bot, fy);
}

/* ---- the pixel queue ---------------------------------------------------------------------
 * A dense mesh's triangle covers a few dozen pixels, so its spans are a few pixels long: too
 * short for a wide loop. A band's spans are therefore queued (each pixel's source and target
 * positions in q8, and where its colour goes), the colours of the whole queue are computed in
 * one pass, eight or sixteen pixels at a time where the CPU has AVX2 or AVX-512, into the
 * band's colour buffer. Every path computes the same integers, so the output does not depend
 * on the CPU, the split or the thread count. */

const int kQueue = 4096; /* pixels per pass: the queue's arrays stay in the first-level caches */

struct QueueArgs {
    FixedImage src, dst;
    uint32_t wq; /* colour weight of the target, /256 */
    int mode;    /* 0: source only; 1: target only; 2: mixed at wq */
};

struct PixelQueue {
    mvec<int32_t> su, sv, du, dv; /* q8 positions, kQueue + 16 (a group's stores may pass the end) */
    mvec<int32_t> at;             /* where each colour goes in the band's colour buffer */
    int n = 0;
};

/* Premultiplied colours of queue entries [a, b), stored at out[at[i]]. */
using QueueFn = void (*)(const QueueArgs &, const PixelQueue &, int, int, uint32_t *);

/* The colour pass on any CPU. */
template <int CS, int CD, int MODE>
void queue_colors(const QueueArgs &A, const PixelQueue &Q, int a, int b, uint32_t *out) {
    for (int i = a; i < b; i++) {
        uint32_t c;
        if (MODE == 0) c = bilinear_q8<CS>(A.src, Q.su[i], Q.sv[i]);
        else if (MODE == 1) c = bilinear_q8<CD>(A.dst, Q.du[i], Q.dv[i]);
        else c = lerp_px(bilinear_q8<CS>(A.src, Q.su[i], Q.sv[i]), bilinear_q8<CD>(A.dst, Q.du[i], Q.dv[i]), A.wq);
        out[Q.at[i]] = c;
    }
}

#if MORPH_SSE2
/* [lo lo lo lo hi hi hi hi] in 16-bit lanes. */
MORPH_HOT_INLINE __m128i weights2(uint32_t lo, uint32_t hi) {
    __m128i v = _mm_cvtsi32_si128((int)(lo | hi << 16));
    v = _mm_unpacklo_epi16(v, v);
    return _mm_unpacklo_epi32(v, v);
}

/* Where a sample's 2x2 neighbourhood lies inside the image, its two rows are two 8-byte loads. */
struct Tap {
    const unsigned char *row0, *row1;
    uint32_t fx, fy;
    bool inner;
};

MORPH_HOT_INLINE Tap tap_of(const FixedImage &im, int32_t u, int32_t v) {
    long long xi = u >> 8, yi = v >> 8;
    Tap t;
    t.fx = (uint32_t)u & 255u;
    t.fy = (uint32_t)v & 255u;
    t.inner = (unsigned long long)xi < (unsigned long long)im.w1 && (unsigned long long)yi < (unsigned long long)im.h1;
    size_t off = t.inner ? (size_t)yi * im.stride + (size_t)xi * 4 : 0;
    t.row0 = im.data + off;
    t.row1 = t.row0 + (t.inner ? im.stride : 0);
    return t;
}

/* All four alpha bytes of two 2-pixel rows are 255 (so premultiplying changes nothing). */
MORPH_HOT_INLINE bool opaque_pair(__m128i a, __m128i b) {
    int m = _mm_movemask_epi8(_mm_cmpeq_epi8(_mm_unpacklo_epi64(a, b), _mm_set1_epi8((char)-1)));
    return (m & 0x8888) == 0x8888;
}

/* RGBA sources, the two samples of a pixel side by side in one register: source in the low
 * four lanes, target in the high four; the same integer steps as lerp_px. */
void queue_colors_sse2_mix(const QueueArgs &A, const PixelQueue &Q, int a, int b, uint32_t *out) {
    const __m128i zero = _mm_setzero_si128(), half = _mm_set1_epi16(128);
    const __m128i mix = weights2(256 - A.wq, A.wq);
    for (int k = a; k < b; k++) {
        Tap ts = tap_of(A.src, Q.su[k], Q.sv[k]), td = tap_of(A.dst, Q.du[k], Q.dv[k]);
        __m128i s0, s1, d0, d1;
        if (ts.inner && td.inner) {
            s0 = _mm_loadl_epi64((const __m128i *)(const void *)ts.row0);
            s1 = _mm_loadl_epi64((const __m128i *)(const void *)ts.row1);
            d0 = _mm_loadl_epi64((const __m128i *)(const void *)td.row0);
            d1 = _mm_loadl_epi64((const __m128i *)(const void *)td.row1);
        }
        if (!ts.inner || !td.inner || !opaque_pair(s0, s1) || !opaque_pair(d0, d1)) {
            out[Q.at[k]] = lerp_px(bilinear_q8<4>(A.src, Q.su[k], Q.sv[k]), bilinear_q8<4>(A.dst, Q.du[k], Q.dv[k]), A.wq);
            continue;
        }
        __m128i ws = weights2(256 - ts.fx, ts.fx), wd = weights2(256 - td.fx, td.fx);
        __m128i hs0 = _mm_mullo_epi16(_mm_unpacklo_epi8(s0, zero), ws), hs1 = _mm_mullo_epi16(_mm_unpacklo_epi8(s1, zero), ws);
        __m128i hd0 = _mm_mullo_epi16(_mm_unpacklo_epi8(d0, zero), wd), hd1 = _mm_mullo_epi16(_mm_unpacklo_epi8(d1, zero), wd);
        __m128i top = _mm_add_epi16(_mm_unpacklo_epi64(hs0, hd0), _mm_unpackhi_epi64(hs0, hd0));
        __m128i bot = _mm_add_epi16(_mm_unpacklo_epi64(hs1, hd1), _mm_unpackhi_epi64(hs1, hd1));
        top = _mm_srli_epi16(_mm_add_epi16(top, half), 8);
        bot = _mm_srli_epi16(_mm_add_epi16(bot, half), 8);
        __m128i wy0 = weights2(256 - ts.fy, 256 - td.fy), wy1 = weights2(ts.fy, td.fy);
        __m128i v = _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(top, wy0), _mm_mullo_epi16(bot, wy1)), half);
        v = _mm_srli_epi16(v, 8);
        __m128i m = _mm_mullo_epi16(v, mix);
        m = _mm_add_epi16(_mm_add_epi16(m, _mm_srli_si128(m, 8)), half);
        m = _mm_srli_epi16(m, 8);
        out[Q.at[k]] = (uint32_t)_mm_cvtsi128_si32(_mm_packus_epi16(m, m));
    }
}

/* One RGBA source: the two rows of the neighbourhood side by side. */
template <bool TARGET>
void queue_colors_sse2_one(const QueueArgs &A, const PixelQueue &Q, int a, int b, uint32_t *out) {
    const __m128i zero = _mm_setzero_si128(), half = _mm_set1_epi16(128);
    const FixedImage &im = TARGET ? A.dst : A.src;
    const int32_t *us = TARGET ? Q.du.data() : Q.su.data(), *vs = TARGET ? Q.dv.data() : Q.sv.data();
    for (int k = a; k < b; k++) {
        Tap t = tap_of(im, us[k], vs[k]);
        __m128i r0, r1;
        if (t.inner) {
            r0 = _mm_loadl_epi64((const __m128i *)(const void *)t.row0);
            r1 = _mm_loadl_epi64((const __m128i *)(const void *)t.row1);
        }
        if (!t.inner || !opaque_pair(r0, r1)) {
            out[Q.at[k]] = bilinear_q8<4>(im, us[k], vs[k]);
            continue;
        }
        __m128i wx = weights2(256 - t.fx, t.fx);
        __m128i h0 = _mm_mullo_epi16(_mm_unpacklo_epi8(r0, zero), wx), h1 = _mm_mullo_epi16(_mm_unpacklo_epi8(r1, zero), wx);
        __m128i tb = _mm_add_epi16(_mm_unpacklo_epi64(h0, h1), _mm_unpackhi_epi64(h0, h1)); /* [top | bottom] */
        tb = _mm_srli_epi16(_mm_add_epi16(tb, half), 8);
        __m128i m = _mm_mullo_epi16(tb, weights2(256 - t.fy, t.fy));
        m = _mm_add_epi16(_mm_add_epi16(m, _mm_srli_si128(m, 8)), half);
        m = _mm_srli_epi16(m, 8);
        out[Q.at[k]] = (uint32_t)_mm_cvtsi128_si32(_mm_packus_epi16(m, m));
    }
}
#endif

#if MORPH_AVX2
/* Eight queued pixels at a time, compiled for AVX2 by a function attribute and taken only where
 * the CPU reports it: the integers of lerp_px on eight packed colours per register. A group
 * with a neighbourhood outside the image, or a pixel that is not opaque, goes to the scalar
 * path (premultiplying and clamping), which gives the same integers. */
#define MORPH_TARGET_AVX2 __attribute__((target("avx2"), always_inline))

MORPH_TARGET_AVX2 inline __m256i lerp8(__m256i a, __m256i b, __m256i f, __m256i g) {
    const __m256i lo = _mm256_set1_epi32(0x00FF00FF), half = _mm256_set1_epi16(128);
    __m256i rb = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_and_si256(a, lo), g), _mm256_mullo_epi16(_mm256_and_si256(b, lo), f));
    rb = _mm256_srli_epi16(_mm256_add_epi16(rb, half), 8);
    __m256i ag = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_srli_epi16(a, 8), g), _mm256_mullo_epi16(_mm256_srli_epi16(b, 8), f));
    ag = _mm256_andnot_si256(lo, _mm256_add_epi16(ag, half));
    return _mm256_or_si256(rb, ag);
}

/* The weight f (0..256) in both 16-bit halves of each lane (fw), and 256 - f likewise (gw). */
MORPH_TARGET_AVX2 inline void weights8(__m256i f, __m256i &fw, __m256i &gw) {
    fw = _mm256_or_si256(f, _mm256_slli_epi32(f, 16));
    gw = _mm256_sub_epi16(_mm256_set1_epi16(256), fw);
}

/* An image's constants for bilinear8, set up once per pass. */
struct Lanes8 {
    __m256i wl, hl, stride; /* last column and row a neighbourhood may start at; the row pitch */
};

MORPH_TARGET_AVX2 inline Lanes8 lanes8_of(const FixedImage &im) {
    return {_mm256_set1_epi32((int)im.w1 - 1), _mm256_set1_epi32((int)im.h1 - 1), _mm256_set1_epi32((int)im.stride)};
}

/* The bilinear samples at eight q8 positions; false unless every neighbourhood lies inside
 * the image and is opaque. */
MORPH_TARGET_AVX2 inline bool bilinear8(const FixedImage &im, const Lanes8 &k, __m256i u, __m256i v, __m256i &out) {
    __m256i xi = _mm256_srai_epi32(u, 8), yi = _mm256_srai_epi32(v, 8);
    __m256i in = _mm256_and_si256(_mm256_cmpeq_epi32(_mm256_min_epu32(xi, k.wl), xi), _mm256_cmpeq_epi32(_mm256_min_epu32(yi, k.hl), yi));
    if (_mm256_movemask_epi8(in) != -1) return false;
    __m256i off = _mm256_add_epi32(_mm256_mullo_epi32(yi, k.stride), _mm256_slli_epi32(xi, 2));
    /* each neighbourhood's two rows are two 8-byte loads (gathers are slow on some CPUs),
     * placed so that the even and odd 32-bit lanes of the pairs split into pixel order */
    alignas(32) int o[8];
    _mm256_store_si256((__m256i *)(void *)o, off);
    const unsigned char *d0 = im.data, *d1 = im.data + im.stride;
    auto q = [](const unsigned char *p) {
        long long word;
        std::memcpy(&word, p, 8);
        return word;
    };
    __m256i ta = _mm256_setr_epi64x(q(d0 + o[0]), q(d0 + o[1]), q(d0 + o[4]), q(d0 + o[5]));
    __m256i tb = _mm256_setr_epi64x(q(d0 + o[2]), q(d0 + o[3]), q(d0 + o[6]), q(d0 + o[7]));
    __m256i ba = _mm256_setr_epi64x(q(d1 + o[0]), q(d1 + o[1]), q(d1 + o[4]), q(d1 + o[5]));
    __m256i bb = _mm256_setr_epi64x(q(d1 + o[2]), q(d1 + o[3]), q(d1 + o[6]), q(d1 + o[7]));
    __m256i p00 = _mm256_castps_si256(_mm256_shuffle_ps(_mm256_castsi256_ps(ta), _mm256_castsi256_ps(tb), 0x88));
    __m256i p01 = _mm256_castps_si256(_mm256_shuffle_ps(_mm256_castsi256_ps(ta), _mm256_castsi256_ps(tb), 0xDD));
    __m256i p10 = _mm256_castps_si256(_mm256_shuffle_ps(_mm256_castsi256_ps(ba), _mm256_castsi256_ps(bb), 0x88));
    __m256i p11 = _mm256_castps_si256(_mm256_shuffle_ps(_mm256_castsi256_ps(ba), _mm256_castsi256_ps(bb), 0xDD));
    const __m256i amask = _mm256_set1_epi32((int)0xFF000000u);
    __m256i a = _mm256_and_si256(_mm256_and_si256(p00, p01), _mm256_and_si256(p10, p11));
    if (_mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_and_si256(a, amask), amask)) != -1) return false;
    const __m256i m255 = _mm256_set1_epi32(255);
    __m256i fw, gw, hw, iw;
    weights8(_mm256_and_si256(u, m255), fw, gw);
    weights8(_mm256_and_si256(v, m255), hw, iw);
    out = lerp8(lerp8(p00, p01, fw, gw), lerp8(p10, p11, fw, gw), hw, iw);
    return true;
}

/* The wide path computes its load offsets in 32-bit lanes (images under 2 GiB and 2^22 px a
 * side) and its inside test as x <= w1 - 1 unsigned (an image one pixel wide or high would pass
 * it everywhere: the scalar path takes those). */
inline bool avx2_fits(const FixedImage &im) {
    return im.w1 >= 1 && im.h1 >= 1 && im.w1 < (1 << 22) && im.h1 < (1 << 22) && im.stride * (size_t)(im.h1 + 1) < ((size_t)1 << 31);
}

template <int MODE>
__attribute__((target("avx2"))) void queue_colors_avx2(const QueueArgs &A, const PixelQueue &Q, int a, int b, uint32_t *out) {
    int k = a;
    if ((MODE == 1 || avx2_fits(A.src)) && (MODE == 0 || avx2_fits(A.dst))) {
        __m256i mf, mg;
        weights8(_mm256_set1_epi32((int)A.wq), mf, mg);
        const Lanes8 ks = lanes8_of(A.src), kd = lanes8_of(A.dst);
        for (; k + 8 <= b; k += 8) {
            __m256i s, d, c;
            bool good = true;
            if (MODE != 1)
                good = bilinear8(A.src, ks, _mm256_loadu_si256((const __m256i *)(const void *)(Q.su.data() + k)),
                                 _mm256_loadu_si256((const __m256i *)(const void *)(Q.sv.data() + k)), s);
            if (good && MODE != 0)
                good = bilinear8(A.dst, kd, _mm256_loadu_si256((const __m256i *)(const void *)(Q.du.data() + k)),
                                 _mm256_loadu_si256((const __m256i *)(const void *)(Q.dv.data() + k)), d);
            if (!good) {
                _mm256_zeroupper();
                queue_colors<4, 4, MODE>(A, Q, k, k + 8, out);
                continue;
            }
            c = MODE == 0 ? s : MODE == 1 ? d : lerp8(s, d, mf, mg);
            alignas(32) uint32_t v[8];
            _mm256_store_si256((__m256i *)(void *)v, c);
            const int32_t *to = Q.at.data() + k;
            MORPH_UNROLL for (int i = 0; i < 8; i++) out[to[i]] = v[i];
        }
    }
    /* the upper halves of the wide registers are left clear: code built without AVX (the rest
     * of the library, the caller's) runs slowly on some CPUs while they hold anything */
    _mm256_zeroupper();
    queue_colors<4, 4, MODE>(A, Q, k, b, out);
}

bool cpu_has_avx2() {
    __builtin_cpu_init(); /* idempotent; needed only where this runs before constructors */
    return __builtin_cpu_supports("avx2");
}
#endif

#if MORPH_AVX512
/* The colour pass sixteen queued pixels at a time: bilinear8's integers in 512-bit registers. */
#define MORPH_TARGET_AVX512 __attribute__((target("avx512f,avx512bw,avx512vl,avx2"), always_inline))

/* shifts by an immediate through their masked forms: GCC 12's plain forms read an
 * "undefined" register that its uninitialized-use warning flags */
#define srai16(a, n) _mm512_maskz_srai_epi32((__mmask16)0xFFFF, (a), (n))
#define slli16(a, n) _mm512_maskz_slli_epi32((__mmask16)0xFFFF, (a), (n))

MORPH_TARGET_AVX512 inline __m512i lerp16(__m512i a, __m512i b, __m512i f, __m512i g) {
    const __m512i lo = _mm512_set1_epi32(0x00FF00FF), half = _mm512_set1_epi16(128);
    __m512i rb = _mm512_add_epi16(_mm512_mullo_epi16(_mm512_and_si512(a, lo), g), _mm512_mullo_epi16(_mm512_and_si512(b, lo), f));
    rb = _mm512_srli_epi16(_mm512_add_epi16(rb, half), 8);
    __m512i ag = _mm512_add_epi16(_mm512_mullo_epi16(_mm512_srli_epi16(a, 8), g), _mm512_mullo_epi16(_mm512_srli_epi16(b, 8), f));
    ag = _mm512_and_si512(_mm512_set1_epi32((int)0xFF00FF00u), _mm512_add_epi16(ag, half));
    return _mm512_or_si512(rb, ag);
}

MORPH_TARGET_AVX512 inline void weights16(__m512i f, __m512i &fw, __m512i &gw) {
    fw = _mm512_or_si512(f, slli16(f, 16));
    gw = _mm512_sub_epi16(_mm512_set1_epi16(256), fw);
}

struct Lanes16 {
    __m512i wl, hl, stride;
};

MORPH_TARGET_AVX512 inline Lanes16 lanes16_of(const FixedImage &im) {
    return {_mm512_set1_epi32((int)im.w1 - 1), _mm512_set1_epi32((int)im.h1 - 1), _mm512_set1_epi32((int)im.stride)};
}

/* Two neighbouring qwords at p and q as one 128-bit lane. */
MORPH_TARGET_AVX512 inline __m128i pair_at(const unsigned char *p, const unsigned char *q) {
    return _mm_castpd_si128(_mm_loadh_pd(_mm_castsi128_pd(_mm_loadl_epi64((const __m128i *)(const void *)p)), (const double *)(const void *)q));
}

MORPH_TARGET_AVX512 inline __m512i lanes_of(__m128i a, __m128i b, __m128i c, __m128i d) {
    __m512i v = _mm512_castsi128_si512(a);
    v = _mm512_inserti32x4(v, b, 1);
    v = _mm512_inserti32x4(v, c, 2);
    return _mm512_inserti32x4(v, d, 3);
}

/* The sixteen neighbourhoods' rows as pairs of 8-byte loads (four 512-bit gathers of the pairs
 * were 2% of a frame slower on Zen 4). */
MORPH_TARGET_AVX512 inline bool bilinear16(const FixedImage &im, const Lanes16 &k, __m512i u, __m512i v, __m512i &out) {
    const __m512i m255 = _mm512_set1_epi32(255);
    __m512i xi = srai16(u, 8), yi = srai16(v, 8), fx = _mm512_and_si512(u, m255), fy = _mm512_and_si512(v, m255);
    if ((__mmask16)(_mm512_cmple_epu32_mask(xi, k.wl) & _mm512_cmple_epu32_mask(yi, k.hl)) != 0xFFFF) {
        /* a tap past an edge takes the edge pixel (bilinear_q8 clamps both taps): past the last
         * column, the last two columns with all the weight on the last; before the first, the
         * first two with none on the second. The same integers. */
        const __m512i zero = _mm512_setzero_si512(), full = _mm512_set1_epi32(256);
        const __mmask16 xo = _mm512_cmpgt_epi32_mask(xi, k.wl), xu = _mm512_cmplt_epi32_mask(xi, zero);
        const __mmask16 yo = _mm512_cmpgt_epi32_mask(yi, k.hl), yu = _mm512_cmplt_epi32_mask(yi, zero);
        xi = _mm512_mask_mov_epi32(_mm512_mask_mov_epi32(xi, xo, k.wl), xu, zero);
        fx = _mm512_mask_mov_epi32(_mm512_mask_mov_epi32(fx, xo, full), xu, zero);
        yi = _mm512_mask_mov_epi32(_mm512_mask_mov_epi32(yi, yo, k.hl), yu, zero);
        fy = _mm512_mask_mov_epi32(_mm512_mask_mov_epi32(fy, yo, full), yu, zero);
    }
    __m512i off = _mm512_add_epi32(_mm512_mullo_epi32(yi, k.stride), slli16(xi, 2));
    alignas(64) int o[16];
    _mm512_store_si512((void *)o, off);
    const unsigned char *d0 = im.data, *d1 = im.data + im.stride;
    /* a 128-bit lane L holds pixels 4L, 4L + 1 (ta) and 4L + 2, 4L + 3 (tb): the shuffles
     * below then give the pixels in order */
    __m512i ta = lanes_of(pair_at(d0 + o[0], d0 + o[1]), pair_at(d0 + o[4], d0 + o[5]), pair_at(d0 + o[8], d0 + o[9]), pair_at(d0 + o[12], d0 + o[13]));
    __m512i tb = lanes_of(pair_at(d0 + o[2], d0 + o[3]), pair_at(d0 + o[6], d0 + o[7]), pair_at(d0 + o[10], d0 + o[11]), pair_at(d0 + o[14], d0 + o[15]));
    __m512i ba = lanes_of(pair_at(d1 + o[0], d1 + o[1]), pair_at(d1 + o[4], d1 + o[5]), pair_at(d1 + o[8], d1 + o[9]), pair_at(d1 + o[12], d1 + o[13]));
    __m512i bb = lanes_of(pair_at(d1 + o[2], d1 + o[3]), pair_at(d1 + o[6], d1 + o[7]), pair_at(d1 + o[10], d1 + o[11]), pair_at(d1 + o[14], d1 + o[15]));
    __m512i p00 = _mm512_castps_si512(_mm512_shuffle_ps(_mm512_castsi512_ps(ta), _mm512_castsi512_ps(tb), 0x88));
    __m512i p01 = _mm512_castps_si512(_mm512_shuffle_ps(_mm512_castsi512_ps(ta), _mm512_castsi512_ps(tb), 0xDD));
    __m512i p10 = _mm512_castps_si512(_mm512_shuffle_ps(_mm512_castsi512_ps(ba), _mm512_castsi512_ps(bb), 0x88));
    __m512i p11 = _mm512_castps_si512(_mm512_shuffle_ps(_mm512_castsi512_ps(ba), _mm512_castsi512_ps(bb), 0xDD));
    const __m512i amask = _mm512_set1_epi32((int)0xFF000000u);
    __m512i a = _mm512_and_si512(_mm512_and_si512(p00, p01), _mm512_and_si512(p10, p11));
    if (_mm512_cmpeq_epi32_mask(_mm512_and_si512(a, amask), amask) != 0xFFFF) return false;
    __m512i fw, gw, hw, iw;
    weights16(fx, fw, gw);
    weights16(fy, hw, iw);
    out = lerp16(lerp16(p00, p01, fw, gw), lerp16(p10, p11, fw, gw), hw, iw);
    return true;
}

template <int MODE>
__attribute__((target("avx512f,avx512bw,avx512vl,avx2"))) void queue_colors_avx512(const QueueArgs &A, const PixelQueue &Q, int a, int b, uint32_t *out) {
    int k = a;
    if ((MODE == 1 || avx2_fits(A.src)) && (MODE == 0 || avx2_fits(A.dst))) {
        __m512i mf, mg;
        weights16(_mm512_set1_epi32((int)A.wq), mf, mg);
        const Lanes16 ks = lanes16_of(A.src), kd = lanes16_of(A.dst);
        for (; k + 16 <= b; k += 16) {
            __m512i s, d, c;
            bool good = true;
            if (MODE != 1) good = bilinear16(A.src, ks, _mm512_loadu_si512((const void *)(Q.su.data() + k)), _mm512_loadu_si512((const void *)(Q.sv.data() + k)), s);
            if (good && MODE != 0) good = bilinear16(A.dst, kd, _mm512_loadu_si512((const void *)(Q.du.data() + k)), _mm512_loadu_si512((const void *)(Q.dv.data() + k)), d);
            if (!good) {
                _mm256_zeroupper();
                queue_colors<4, 4, MODE>(A, Q, k, k + 16, out);
                continue;
            }
            c = MODE == 0 ? s : MODE == 1 ? d : lerp16(s, d, mf, mg);
            alignas(64) uint32_t v[16];
            _mm512_store_si512((void *)v, c);
            const int32_t *to = Q.at.data() + k;
            MORPH_UNROLL for (int i = 0; i < 16; i++) out[to[i]] = v[i];
        }
    }
    _mm256_zeroupper();
    queue_colors_avx2<MODE>(A, Q, k, b, out);
}

bool cpu_has_avx512() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
}
#endif

template <int CS, int CD>
QueueFn queue_fn_mode(int mode) {
    return mode == 0 ? queue_colors<CS, CD, 0> : mode == 1 ? queue_colors<CS, CD, 1> : queue_colors<CS, CD, 2>;
}

template <int CS>
QueueFn queue_fn_dst(int cd, int mode) {
    return cd == 4 ? queue_fn_mode<CS, 4>(mode) : cd == 3 ? queue_fn_mode<CS, 3>(mode) : queue_fn_mode<CS, 1>(mode);
}

/* The fastest colour pass for the images' channels and the mode (avx512, avx2: the CPU has it). */
QueueFn queue_fn(int cs, int cd, int mode, bool avx512, bool avx2, bool sse2) {
    (void)avx512;
    (void)avx2;
    (void)sse2;
#if MORPH_AVX512
    if (avx512) {
        if (mode == 0 && cs == 4) return queue_colors_avx512<0>;
        if (mode == 1 && cd == 4) return queue_colors_avx512<1>;
        if (mode == 2 && cs == 4 && cd == 4) return queue_colors_avx512<2>;
    }
#endif
#if MORPH_AVX2
    if (avx2) {
        if (mode == 0 && cs == 4) return queue_colors_avx2<0>;
        if (mode == 1 && cd == 4) return queue_colors_avx2<1>;
        if (mode == 2 && cs == 4 && cd == 4) return queue_colors_avx2<2>;
    }
#endif
#if MORPH_SSE2
    if (sse2 && mode == 0 && cs == 4) return queue_colors_sse2_one<false>;
    if (sse2 && mode == 1 && cd == 4) return queue_colors_sse2_one<true>;
    if (sse2 && mode == 2 && cs == 4 && cd == 4) return queue_colors_sse2_mix;
#endif
    return cs == 4 ? queue_fn_dst<4>(cd, mode) : cs == 3 ? queue_fn_dst<3>(cd, mode) : queue_fn_dst<1>(cd, mode);
}

inline Px unpack(uint32_t c) {
    return {(float)(c & 255), (float)((c >> 8) & 255), (float)((c >> 16) & 255), (float)(c >> 24)};
}

inline void store_packed(unsigned char *p, int ch, uint32_t c) {
    uint32_t r = c & 255, g = (c >> 8) & 255, b = (c >> 16) & 255, a = c >> 24;
    if (ch == 4) {
        if (a != 255) {
            if (a == 0) { p[0] = p[1] = p[2] = p[3] = 0; return; }
            r = std::min(255u, (r * 255 + a / 2) / a);
            g = std::min(255u, (g * 255 + a / 2) / a);
            b = std::min(255u, (b * 255 + a / 2) / a);
        }
        p[0] = (unsigned char)r;
        p[1] = (unsigned char)g;
        p[2] = (unsigned char)b;
        p[3] = (unsigned char)a;
    } else if (ch == 3) {
        p[0] = (unsigned char)r;
        p[1] = (unsigned char)g;
        p[2] = (unsigned char)b;
    } else {
        p[0] = (unsigned char)((77 * r + 150 * g + 29 * b + 128) >> 8);
    }
}

/* The colour buffer's mark of a pixel no triangle holds: no premultiplied colour has colour
 * above its alpha. */
const uint32_t kUnpainted = 0x00FFFFFFu;

/* A colour buffer of n pixels, every one unpainted. The plain fill loop is not vectorised at
 * -O2 (GCC), and a band's buffer is filled once a band: it was 5% of a frame. */
void fill_unpainted(mvec<uint32_t> &col, size_t n) {
    col.resize(n);
    uint32_t *c = col.data();
    size_t k = 0;
#if MORPH_SSE2
    const __m128i v = _mm_set1_epi32((int)kUnpainted);
    for (; k + 4 <= n; k += 4) _mm_storeu_si128((__m128i *)(void *)(c + k), v);
#endif
    for (; k < n; k++) c[k] = kUnpainted;
}

/* A packed colour (r | g << 8 | b << 16 | a << 24) as four bytes, in that order on any CPU. */
inline void store_word_rgba(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)(v & 255);
    p[1] = (unsigned char)((v >> 8) & 255);
    p[2] = (unsigned char)((v >> 16) & 255);
    p[3] = (unsigned char)(v >> 24);
}

inline void store_colour_rgba(unsigned char *p, uint32_t v, uint32_t bg) {
    if (v == kUnpainted) v = bg;
    else if ((v >> 24) != 255) { store_packed(p, 4, v); return; }
    store_word_rgba(p, v);
}

/* A row of the colour buffer to RGBA pixels: unpainted ones take the colour bg, opaque ones
 * are their own pixel, others are divided by their alpha. */
void store_row_rgba(unsigned char *p, const uint32_t *c, int n, uint32_t bg, bool sse2) {
    int k = 0;
    (void)sse2;
#if MORPH_SSE2
    if (sse2) {
        const __m128i unpainted = _mm_set1_epi32((int)kUnpainted), alpha = _mm_set1_epi32((int)0xFF000000u), bgv = _mm_set1_epi32((int)bg);
        for (; k + 4 <= n; k += 4) {
            __m128i v = _mm_loadu_si128((const __m128i *)(const void *)(c + k));
            __m128i un = _mm_cmpeq_epi32(v, unpainted);
            __m128i opaque = _mm_cmpeq_epi32(_mm_and_si128(v, alpha), alpha);
            if (_mm_movemask_epi8(_mm_or_si128(un, opaque)) != 0xFFFF) {
                for (int i = k; i < k + 4; i++) store_colour_rgba(p + 4 * (size_t)i, c[i], bg);
                continue;
            }
            v = _mm_or_si128(_mm_and_si128(un, bgv), _mm_andnot_si128(un, v));
            _mm_storeu_si128((__m128i *)(void *)(p + 4 * (size_t)k), v);
        }
    }
#endif
    for (; k < n; k++) store_colour_rgba(p + 4 * (size_t)k, c[k], bg);
}

#if MORPH_AVX2
/* store_row_rgba eight pixels at a time */
__attribute__((target("avx2"))) void store_row_rgba_avx2(unsigned char *p, const uint32_t *c, int n, uint32_t bg) {
    int k = 0;
    const __m256i unpainted = _mm256_set1_epi32((int)kUnpainted), alpha = _mm256_set1_epi32((int)0xFF000000u), bgv = _mm256_set1_epi32((int)bg);
    for (; k + 8 <= n; k += 8) {
        __m256i v = _mm256_loadu_si256((const __m256i *)(const void *)(c + k));
        __m256i un = _mm256_cmpeq_epi32(v, unpainted);
        __m256i opaque = _mm256_cmpeq_epi32(_mm256_and_si256(v, alpha), alpha);
        if (_mm256_movemask_epi8(_mm256_or_si256(un, opaque)) != -1) {
            for (int i = k; i < k + 8; i++) store_colour_rgba(p + 4 * (size_t)i, c[i], bg);
            continue;
        }
        _mm256_storeu_si256((__m256i *)(void *)(p + 4 * (size_t)k), _mm256_blendv_epi8(v, bgv, un));
    }
    _mm256_zeroupper();
    for (; k < n; k++) store_colour_rgba(p + 4 * (size_t)k, c[k], bg);
}
#endif

/* v + 0.5 (v - 0.5 below zero), truncated; without a branch, since a triangle's twelve signs
 * are a coin toss each */
inline long long round_half_away(double v) { return (long long)(v + std::copysign(0.5, v)); }

/* std::llround for |v| < 2^63, inline: the fraction left by truncation is exact */
inline long long round_nearest_away(double v) {
    long long r = (long long)v;
    double f = v - (double)r;
    return r + (long long)(f >= 0.5) - (long long)(f <= -0.5);
}

/* Fixed point of the four sample coordinates over a triangle's pixel box [i0, i1] x [j0, j1]:
 * fc the value at pixel centre (i0, j0) less half a pixel, fdx and fdy the steps per pixel.
 * False when a value in the box reaches 2^28 px or a scale 2^8 (the float path then takes the
 * triangle), which also keeps every span start below 2^63. Where every value in the box lies
 * within 2^14 px (`small`, nearly every triangle of an image-sized mesh) the point is 16.16,
 * so that a pixel's value and a row of eight fit 32-bit lanes and are stepped there exactly;
 * elsewhere it is 32.32. */
MORPH_HOT_INLINE bool triangle_fixed(const TriMap &tm, int i0, int j0, int i1, int j1, long long fc[4], long long fdx[4], long long fdy[4], bool &small) {
    const double lim = 1 << 28;
    const double *rows[4] = {&tm.s[0], &tm.s[3], &tm.d[0], &tm.d[3]};
    double w = i1 - i0 + 1.0, h = j1 - j0 + 1.0, a[4], worst = 0, steep = 0;
    for (int k = 0; k < 4; k++) {
        const double *m = rows[k];
        a[k] = m[0] * (i0 + 0.5) + m[1] * (j0 + 0.5) + m[2] - 0.5;
        double reach = std::fabs(a[k]) + std::fabs(m[0]) * w + std::fabs(m[1]) * h; /* bounds every value in the box */
        worst = std::max(worst, reach);
        steep = std::max(steep, std::max(std::fabs(m[0]), std::fabs(m[1])));
        if (!(reach < lim)) return false; /* NaN included (std::max may drop it) */
    }
    if (!(steep <= 256)) return false;
    small = worst < 16384.0;
    const double scale = small ? 65536.0 : 4294967296.0;
    for (int k = 0; k < 4; k++) {
        fc[k] = round_half_away(a[k] * scale);
        fdx[k] = round_half_away(rows[k][0] * scale);
        fdy[k] = round_half_away(rows[k][1] * scale);
    }
    return true;
}



/* A triangle's snapped corners, counter-clockwise, and its box of pixel centres; false when it
 * has no area or holds no pixel centre of the output. *inverted (when given) tells whether the
 * snapped triangle is clockwise. */
MORPH_HOT_INLINE bool tri_box(const Frame &F, int t, TriFixed &ft, bool *inverted = nullptr) {
    const int *tri = F.rtri + 3 * (size_t)t;
    const long long *fx = F.fx.data();
    /* in locals first: stores to ft might alias the mesh's indices, and the compiler would
     * load everything again after each */
    int a = tri[0], b = tri[1], c = tri[2];
    int x0 = (int)fx[2 * a], y0 = (int)fx[2 * a + 1], x1 = (int)fx[2 * b], y1 = (int)fx[2 * b + 1], x2 = (int)fx[2 * c], y2 = (int)fx[2 * c + 1];
    long long area = ((long long)x1 - x0) * ((long long)y2 - y0) - ((long long)y1 - y0) * ((long long)x2 - x0);
    if (inverted) *inverted = area < 0;
    if (area == 0) return false;
    if (area < 0) { std::swap(x1, x2); std::swap(y1, y2); }
    ft.X[0] = x0; ft.X[1] = x1; ft.X[2] = x2;
    ft.Y[0] = y0; ft.Y[1] = y1; ft.Y[2] = y2;
    int ymin = std::min(y0, std::min(y1, y2)), ymax = std::max(y0, std::max(y1, y2));
    int xmin = std::min(x0, std::min(x1, x2)), xmax = std::max(x0, std::max(x1, x2));
    /* pixel rows and columns whose centre (j + 0.5) * 256 lies in [ymin, ymax] (|coordinates|
     * < 2^29, so none of this overflows) */
    ft.j0 = std::max(0, (ymin - 128 + 255) >> 8);
    ft.j1 = std::min(F.oh - 1, (ymax - 128) >> 8);
    ft.i0 = std::max(0, (xmin - 128 + 255) >> 8);
    ft.i1 = std::min(F.ow - 1, (xmax - 128) >> 8);
    return ft.j0 <= ft.j1 && ft.i0 <= ft.i1;
}

/* tri_box, then the triangle's maps, in fixed point where they fit. */
bool frame_tri(const Frame &F, int t, FrameTri &ft) {
    if (!tri_box(F, t, ft)) return false;
    ft.tri = t;
    ft.tm = tri_map(F, t);
    ft.small = false;
    ft.slow = ft.tm.nsub > 1 || !triangle_fixed(ft.tm, ft.i0, ft.j0, ft.i1, ft.j1, ft.fc, ft.fdx, ft.fdy, ft.small);
    return true;
}

/* A pixel the outline passes: its coverage and the outline triangle that reaches it. */
struct EdgePixel {
    int x, row, owner;
    float cov;
};

struct CoverPart {
    long long key; /* row * (W + 1) + column, then the order of arrival */
    long long area;
    int owner;
};

/* Colour c over background b at coverage cov, premultiplied. */
inline Px over(Px c, Px b, float cov) {
    float u = 1.f - cov;
    return {c.r * cov + b.r * u, c.g * cov + b.g * u, c.b * cov + b.b * u, c.a * cov + b.a * u};
}

/* An outline pixel's final colour, premultiplied. */
struct FixPixel {
    int x, row;
    Px c;
};


/* One triangle edge's column limit, row after row. The pixel centres (256 i + 128, py) of a row
 * that pass the edge function E = ex (py - Y) - ey (px - X) (>= 0 on top-left edges, > 0
 * elsewhere) are i <= floor(N / D) where ey > 0 and i >= -floor(N / D) where ey < 0, with
 * D = 256 |ey| and N = ex (py - Y) + ey X - [not top-left] - 128 ey. Going down a row adds
 * 256 ex to N, so the quotient is stepped exactly with its remainder instead of divided again. */
struct EdgeWalk {
    long long q, r, D, dq, dr;
    /* floor(n / d) and the remainder, d > 0, from a floating-point estimate (n times 1 / d,
     * truncated: a call to floor costs more than the step the loops below take for it) settled
     * exactly: the estimate is off by a unit or two at most, and q * d stays near n, so nothing
     * overflows */
    static void divide(long long n, long long d, double inv_d, long long &q, long long &r) {
        q = (long long)((double)n * inv_d);
        r = n - q * d;
        while (r < 0) { q--; r += d; }
        while (r >= d) { q++; r -= d; }
    }
    void start(long long N, long long d, long long step) {
        D = d;
        double inv = 1.0 / (double)d;
        divide(N, D, inv, q, r);
        divide(step, D, inv, dq, dr);
    }
    void next() { /* without a branch: which way it goes is a coin toss row after row */
        q += dq;
        r += dr;
        long long carry = r >= D;
        q += carry;
        r -= D & -carry;
    }
};

/* The spans of a triangle's pixels under the top-left rule in rows [ja, jb] of its box, one
 * row after another. Every edge's half-plane holds the triangle on every row (not only on the
 * rows the edge spans), so each row takes all three limits without a test of which edges
 * reach it. */
struct SpanWalker {
    EdgeWalk right[3], left[3];
    int nr = 0, nl = 0, j = 0, jb = -1;
    long long i0 = 0, i1 = -1, skip_row = -1; /* skip_row: on a horizontal edge, left out by the fill rule */

    void init(const FrameTri &ft, int ja, int jb_) {
        nr = nl = 0;
        j = ja;
        jb = jb_;
        i0 = ft.i0;
        i1 = ft.i1;
        skip_row = -1;
        long long py = ((long long)ja << 8) + 128;
        MORPH_UNROLL for (int q = 0; q < 3; q++) {
            int n = nx3(q);
            long long ex = (long long)ft.X[n] - ft.X[q], ey = (long long)ft.Y[n] - ft.Y[q];
            bool tl = ey > 0 || (ey == 0 && ex < 0);
            if (ey == 0) {
                if (!tl && ((ft.Y[q] - 128) & 255) == 0) skip_row = (ft.Y[q] - 128) >> 8;
                continue;
            }
            long long d = ex * (py - ft.Y[q]) + ey * ft.X[q] - (tl ? 0 : 1);
            EdgeWalk &w = ey > 0 ? right[nr++] : left[nl++];
            w.start(d - 128 * ey, 256 * (ey > 0 ? ey : -ey), 256 * ex);
        }
    }
    /* the next row that has pixels: false when none is left */
    bool next(int &row, int &x0, int &x1) {
        while (j <= jb) {
            long long sx0 = i0, sx1 = i1;
            for (int k = 0; k < nr; k++) {
                sx1 = std::min(sx1, right[k].q);
                right[k].next();
            }
            for (int k = 0; k < nl; k++) {
                sx0 = std::max(sx0, -left[k].q);
                left[k].next();
            }
            row = j++;
            if (sx0 <= sx1 && row != skip_row) {
                x0 = (int)sx0;
                x1 = (int)sx1;
                return true;
            }
        }
        return false;
    }
};

/* A triangle set up for shading, and its walk down the rows. */
struct SetUpTri {
    FrameTri ft;
    SpanWalker w;
};

struct BandScratch {
    mvec<CoverPart> parts; /* the outline's area contributions in the band */
    mvec<EdgePixel> edge;  /* the pixels the outline passes */
    mvec<FixPixel> fix;
    mvec<uint32_t> col;    /* per pixel, its premultiplied colour, or kUnpainted */
    mvec<int> ids;         /* where triangles overlap: per pixel, the first to hold it, else -1 */
    PixelQueue queue, one; /* the band's pixels to shade; one pixel */
    mvec<SetUpTri> carry, next_carry; /* set-up triangles that reach the next band */
    mvec<TriFixed> dcarry, next_dcarry; /* the same, of the direct path (no walk, no float maps) */
    int carry_row = -1;                /* the row their walks have reached */
};

/* The q8 positions of n pixels along a span, from the 32.32 position of the first and the
 * step per pixel. */
inline void queue_positions(int32_t *q, long long U, long long step, int n, long long last) {
    for (int k = 0; k < n; k++, U += step) q[k] = q8_of(U, last);
}

/* The same from a 16.16 position (a small triangle's): rounded to the nearest 1/256. Every
 * value is within 2^14 px, so it needs no clamp to fit. */
inline void queue_positions16(int32_t *q, long long U, long long step, int n) {
    for (int k = 0; k < n; k++, U += step) q[k] = (int32_t)((U + 128) >> 8);
}

/* Computes the queued pixels' colours into the band's colour buffer. */
inline void flush_queue(const QueueArgs &A, QueueFn colors, PixelQueue &Q, uint32_t *col) {
    if (Q.n == 0) return;
    colors(A, Q, 0, Q.n, col);
    Q.n = 0;
}

/* Queues pixels x0..x1 of row j of a fixed-point triangle (at most kQueue), whose colours go to
 * the colour buffer from index `to` on. */
inline void queue_span(const QueueArgs &A, PixelQueue &Q, const FrameTri &ft, int j, int x0, int x1, int to) {
    int n = x1 - x0 + 1, at = Q.n;
    for (int k = 0; k < n; k++) Q.at[(size_t)at + k] = to + k;
    long long ox = x0 - ft.i0, oy = j - ft.j0;
    int32_t *qs[4] = {&Q.su[(size_t)at], &Q.sv[(size_t)at], &Q.du[(size_t)at], &Q.dv[(size_t)at]};
    const long long last[4] = {A.src.w1, A.src.h1, A.dst.w1, A.dst.h1};
    for (int c = A.mode == 1 ? 2 : 0; c < (A.mode == 0 ? 2 : 4); c++) {
        long long U = ft.fc[c] + ox * ft.fdx[c] + oy * ft.fdy[c];
        if (ft.small) queue_positions16(qs[c], U, ft.fdx[c], n);
        else queue_positions(qs[c], U, ft.fdx[c], n, last[c]);
    }
    Q.n += n;
}

#if MORPH_AVX2
/* A small triangle's steps along a row for eight lanes: k * step for k = 0..7, in 16.16. */
struct LaneSteps {
    __m256i D[4];
};

MORPH_TARGET_AVX2 inline void lane_steps(const TriFixed &ft, LaneSteps &ls) {
    const __m256i k = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for (int c = 0; c < 4; c++) ls.D[c] = _mm256_mullo_epi32(k, _mm256_set1_epi32((int)ft.fdx[c]));
}

/* The q8 positions of eight pixels from the 16.16 position U of the first: queue_positions16 */
MORPH_TARGET_AVX2 inline __m256i q8_of_lanes(int32_t U, __m256i D) {
    return _mm256_srai_epi32(_mm256_add_epi32(_mm256_add_epi32(_mm256_set1_epi32(U), D), _mm256_set1_epi32(128)), 8);
}

/* queue_span for a small triangle, eight positions per store (the queue has room past its end) */
MORPH_TARGET_AVX2 inline void q8_lanes(int32_t *dst, long long U, long long step, __m256i D, int n) {
    for (int k = 0; k < n; k += 8, U += 8 * step) _mm256_storeu_si256((__m256i *)(void *)(dst + k), q8_of_lanes((int32_t)U, D));
}

MORPH_TARGET_AVX2 inline void queue_span_avx2(const QueueArgs &A, PixelQueue &Q, const FrameTri &ft, const LaneSteps &ls, int j,
                                              int x0, int x1, int to) {
    int n = x1 - x0 + 1, at = Q.n;
    long long ox = x0 - ft.i0, oy = j - ft.j0;
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for (int k = 0; k < n; k += 8)
        _mm256_storeu_si256((__m256i *)(void *)(Q.at.data() + at + k), _mm256_add_epi32(_mm256_set1_epi32(to + k), lane));
    int32_t *qs[4] = {Q.su.data() + at, Q.sv.data() + at, Q.du.data() + at, Q.dv.data() + at};
    for (int c = A.mode == 1 ? 2 : 0; c < (A.mode == 0 ? 2 : 4); c++)
        q8_lanes(qs[c], ft.fc[c] + ox * ft.fdx[c] + oy * ft.fdy[c], ft.fdx[c], ls.D[c], n);
    Q.n += n;
}
#endif

/* A floating-point colour, premultiplied, packed like the colour pass's (r, g, b <= a). */
inline uint32_t pack_px(Px c) {
    unsigned a = to_u8(c.a);
    unsigned r = std::min<unsigned>(a, to_u8(c.r)), g = std::min<unsigned>(a, to_u8(c.g)), b = std::min<unsigned>(a, to_u8(c.b));
    return r | g << 8 | b << 16 | a << 24;
}

/* Pixels x0..x1 of row j of a triangle into the colour buffer `col` (of rows from r0): queued,
 * or shaded in floating point. */
inline void shade_span(const Frame &F, const FrameTri &ft, const QueueArgs &A, QueueFn colors, PixelQueue &Q, int j, int x0, int x1,
                       int r0, uint32_t *col) {
    int to = (j - r0) * F.ow + x0;
    if (ft.slow) {
        const TriMap &tm = ft.tm;
        for (int k = x0; k <= x1; k++) col[to++] = pack_px(shade(F, tm, k + 0.5, j + 0.5));
        return;
    }
    while (x0 <= x1) {
        int e = std::min(x1, x0 + kQueue - 1);
        if (Q.n + (e - x0 + 1) > kQueue) flush_queue(A, colors, Q, col);
        queue_span(A, Q, ft, j, x0, e, to);
        to += e - x0 + 1;
        x0 = e + 1;
    }
}

/* A triangle's pixels in rows [ja, jb], where no other triangle holds them. */
void shade_triangle(const Frame &F, const FrameTri &ft, const QueueArgs &A, QueueFn colors, PixelQueue &Q, SpanWalker &w, int r0,
                    uint32_t *col) {
    int j, x0, x1;
    while (w.next(j, x0, x1)) shade_span(F, ft, A, colors, Q, j, x0, x1, r0, col);
}

#if MORPH_AVX2
/* shade_triangle for a small fixed-point triangle, its positions queued eight at a time */
__attribute__((target("avx2"))) void shade_triangle_avx2(const FrameTri &ft, const QueueArgs &A, QueueFn colors, PixelQueue &Q,
                                                         SpanWalker &w, int r0, int W, uint32_t *col) {
    LaneSteps ls;
    lane_steps(ft, ls);
    int j, x0, x1;
    while (w.next(j, x0, x1)) {
        int to = (j - r0) * W + x0;
        while (x0 <= x1) {
            int e = std::min(x1, x0 + kQueue - 1);
            if (Q.n + (e - x0 + 1) > kQueue) flush_queue(A, colors, Q, col);
            queue_span_avx2(A, Q, ft, ls, j, x0, e, to);
            to += e - x0 + 1;
            x0 = e + 1;
        }
    }
    _mm256_zeroupper(); /* as in queue_colors_avx2 */
}

#if MORPH_AVX512
/* shade_triangle_avx2 sixteen positions per store: a triangle drawn for a whole affine patch has
 * rows of dozens of pixels. The same positions (U + k step, in 32 bits, to q8). */
__attribute__((target("avx512f,avx512bw,avx512vl,avx2"))) void shade_triangle_avx512(const FrameTri &ft, const QueueArgs &A, QueueFn colors,
                                                                                    PixelQueue &Q, SpanWalker &w, int r0, int W, uint32_t *col) {
    const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15), half = _mm512_set1_epi32(128);
    const int c0 = A.mode == 1 ? 2 : 0, c1 = A.mode == 0 ? 2 : 4;
    __m512i D[4];
    for (int c = 0; c < 4; c++) D[c] = _mm512_add_epi32(_mm512_mullo_epi32(lane, _mm512_set1_epi32((int)ft.fdx[c])), half);
    int j, x0, x1;
    while (w.next(j, x0, x1)) {
        int to = (j - r0) * W + x0;
        while (x0 <= x1) {
            const int e = std::min(x1, x0 + kQueue - 1), n = e - x0 + 1;
            if (Q.n + n > kQueue) flush_queue(A, colors, Q, col);
            const int at = Q.n;
            for (int k = 0; k < n; k += 16)
                _mm512_storeu_si512((void *)(Q.at.data() + at + k), _mm512_add_epi32(_mm512_set1_epi32(to + k), lane));
            int32_t *qs[4] = {Q.su.data() + at, Q.sv.data() + at, Q.du.data() + at, Q.dv.data() + at};
            const long long ox = x0 - ft.i0, oy = j - ft.j0;
            for (int c = c0; c < c1; c++) {
                long long U = ft.fc[c] + ox * ft.fdx[c] + oy * ft.fdy[c];
                for (int k = 0; k < n; k += 16, U += 16 * ft.fdx[c])
                    _mm512_storeu_si512((void *)(qs[c] + k), srai16(_mm512_add_epi32(_mm512_set1_epi32((int32_t)U), D[c]), 8));
            }
            Q.n += n;
            to += n;
            x0 = e + 1;
        }
    }
    _mm256_zeroupper();
}
#endif
#endif

#if MORPH_AVX2
/* ---- small triangles, queued without the span walker -----------------------------------
 * A triangle whose box is at most kDirectSide px a side is queued a row of its box at a time,
 * eight columns per step: the three edge functions are tested in 32-bit lanes (they fit there
 * at this size), the positions stepped in 16.16 lanes, and the lanes inside packed to the
 * front (a permutation from a table of the 256 masks) and stored at the queue's end. The
 * pixels and positions are the span path's, so nothing else changes. A mesh of image size has
 * triangles of a few dozen pixels: the walker's divisions and per-span set-up cost more than
 * the lanes this leaves empty. */
const int kDirectSide = 64;

/* The box of the snapped corners is small enough for the direct path's 32-bit edge functions. */
inline bool direct_fits(const TriFixed &ft) {
    int xmin = std::min(ft.X[0], std::min(ft.X[1], ft.X[2])), xmax = std::max(ft.X[0], std::max(ft.X[1], ft.X[2]));
    int ymin = std::min(ft.Y[0], std::min(ft.Y[1], ft.Y[2])), ymax = std::max(ft.Y[0], std::max(ft.Y[1], ft.Y[2]));
    return xmax - xmin <= 256 * kDirectSide && ymax - ymin <= 256 * kDirectSide && ft.i1 - ft.i0 < kDirectSide + 1;
}

/* A corner's source and target positions as lanes (source x, source y, target x, target y). */
MORPH_TARGET_AVX2 inline __m256d corner_lanes(const Vec2 &s, const Vec2 &d) { return _mm256_set_m128d(_mm_loadu_pd(&d.x), _mm_loadu_pd(&s.x)); }

/* round_half_away(m * 2^16) of four lanes, each within 2^30, stored as four 64-bit integers. */
MORPH_TARGET_AVX2 inline void fixed16_lanes(__m256d m, long long *to) {
    __m256d s = _mm256_mul_pd(m, _mm256_set1_pd(65536.0));
    __m256d r = _mm256_add_pd(s, _mm256_or_pd(_mm256_and_pd(s, _mm256_set1_pd(-0.0)), _mm256_set1_pd(0.5)));
    _mm256_storeu_si256((__m256i *)(void *)to, _mm256_cvtepi32_epi64(_mm256_cvttpd_epi32(r)));
}

/* frame_tri for a triangle the direct path takes, its four coordinates' maps computed in the
 * four lanes of a register: the operations of tri_map and triangle_fixed in the same order (and
 * no fused multiply-add, which the target does not have), so the same integers. Returns 0 when
 * the triangle holds no pixel, 1 when it is set up for the direct path, and 2 when the general
 * set-up must decide (a box too big, maps not finite or not 16.16, the high-quality mode). */
__attribute__((target("avx2"))) int direct_setup(const Frame &F, int t, TriFixed &ft) {
    if (!tri_box(F, t, ft)) return 0;
    if (F.hq || !direct_fits(ft)) return 2;
    const int *v = F.rtri + 3 * (size_t)t;
    Vec2 p0 = F.pos[v[0]], e1 = F.pos[v[1]] - p0, e2 = F.pos[v[2]] - p0;
    double inv = 1.0 / cross(e1, e2);
    double i00 = e2.y * inv, i01 = -e2.x * inv, i10 = -e1.y * inv, i11 = e1.x * inv;
    /* lanes: source x, source y, target x, target y */
    const Vec2 *S = F.map->xy[0].data(), *D = F.map->mapped[0].data();
    __m256d b0 = corner_lanes(S[v[0]], D[v[0]]);
    __m256d E1 = _mm256_sub_pd(corner_lanes(S[v[1]], D[v[1]]), b0), E2 = _mm256_sub_pd(corner_lanes(S[v[2]], D[v[2]]), b0);
    __m256d mx = _mm256_add_pd(_mm256_mul_pd(E1, _mm256_set1_pd(i00)), _mm256_mul_pd(E2, _mm256_set1_pd(i10)));
    __m256d my = _mm256_add_pd(_mm256_mul_pd(E1, _mm256_set1_pd(i01)), _mm256_mul_pd(E2, _mm256_set1_pd(i11)));
    __m256d mc = _mm256_sub_pd(b0, _mm256_add_pd(_mm256_mul_pd(mx, _mm256_set1_pd(p0.x)), _mm256_mul_pd(my, _mm256_set1_pd(p0.y))));
    const __m256d zero = _mm256_setzero_pd();
    __m256d z = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(mx, zero), _mm256_mul_pd(my, zero)), _mm256_mul_pd(mc, zero));
    if (_mm256_movemask_pd(_mm256_cmp_pd(z, zero, _CMP_EQ_OQ)) != 0xF) return 2; /* not finite */
    __m256d a = _mm256_sub_pd(_mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(mx, _mm256_set1_pd(ft.i0 + 0.5)), _mm256_mul_pd(my, _mm256_set1_pd(ft.j0 + 0.5))), mc),
                              _mm256_set1_pd(0.5));
    const __m256d sign = _mm256_set1_pd(-0.0);
    __m256d ax = _mm256_andnot_pd(sign, mx), ay = _mm256_andnot_pd(sign, my);
    __m256d reach = _mm256_add_pd(_mm256_add_pd(_mm256_andnot_pd(sign, a), _mm256_mul_pd(ax, _mm256_set1_pd(ft.i1 - ft.i0 + 1.0))),
                                  _mm256_mul_pd(ay, _mm256_set1_pd(ft.j1 - ft.j0 + 1.0)));
    /* every value within 2^14 px (16.16, which also passes the 2^28 limit) and a scale of at most 2^8 */
    __m256d fits = _mm256_and_pd(_mm256_cmp_pd(reach, _mm256_set1_pd(16384.0), _CMP_LT_OQ),
                                 _mm256_cmp_pd(_mm256_max_pd(ax, ay), _mm256_set1_pd(256.0), _CMP_LE_OQ));
    if (_mm256_movemask_pd(fits) != 0xF) return 2;
    fixed16_lanes(a, ft.fc);
    fixed16_lanes(mx, ft.fdx);
    fixed16_lanes(my, ft.fdy);
    ft.tri = t;
    ft.slow = false;
    ft.small = true;
    return 1;
}

#if MORPH_AVX512
/* bitwise operations on doubles through the integer forms (the double forms are AVX-512 DQ) */
#define bits_or(a, b) _mm512_castsi512_pd(_mm512_or_si512(_mm512_castpd_si512(a), _mm512_castpd_si512(b)))
#define bits_and(a, b) _mm512_castsi512_pd(_mm512_and_si512(_mm512_castpd_si512(a), _mm512_castpd_si512(b)))
#define bits_xor(a, b) _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(a), _mm512_castpd_si512(b)))

/* direct_setup for up to eight triangles at once, one a lane: the integers of tri_box and
 * direct_fits and the floating-point operations of direct_setup in the same order (contraction
 * is off in this file), so the same TriFixed and the same answer in how[k]. The corners' data
 * are copied into lanes first (gathers are slower here than loads). Masked forms (all lanes)
 * stand for some plain operations, which in GCC 12's headers read an "undefined" register that
 * its uninitialized-use warning flags. */
__attribute__((target("avx512f,avx512bw,avx512vl,avx2"))) void direct_setup8(const Frame &F, const int *ts, int cnt, TriFixed *out, int *how) {
    alignas(64) long long fxv[6][8];   /* x0 y0 x1 y1 x2 y2, snapped */
    alignas(64) double fv[3][6][8];    /* [intermediate, source, target][x0 y0 x1 y1 x2 y2][lane] */
    const long long *fx = F.fx.data();
    const int *mtri = F.rtri;
    const Vec2 *P = F.pos.data(), *S = F.map->xy[0].data(), *D = F.map->mapped[0].data();
    for (int k = 0; k < 8; k++) {
        const int t = ts[k < cnt ? k : 0];
        const int *v = mtri + 3 * (size_t)t;
        MORPH_UNROLL for (int q = 0; q < 3; q++) {
            const int c = v[q];
            fxv[2 * q][k] = fx[2 * (size_t)c];
            fxv[2 * q + 1][k] = fx[2 * (size_t)c + 1];
            fv[0][2 * q][k] = P[c].x;
            fv[0][2 * q + 1][k] = P[c].y;
            fv[1][2 * q][k] = S[c].x;
            fv[1][2 * q + 1][k] = S[c].y;
            fv[2][2 * q][k] = D[c].x;
            fv[2][2 * q + 1][k] = D[c].y;
        }
    }
    /* tri_box: the snapped corners (int, as there), the area's sign in 64 bits */
    __m256i X0 = _mm512_maskz_cvtepi64_epi32((__mmask8)0xFF, _mm512_load_si512((const void *)fxv[0])), Y0 = _mm512_maskz_cvtepi64_epi32((__mmask8)0xFF, _mm512_load_si512((const void *)fxv[1]));
    __m256i X1 = _mm512_maskz_cvtepi64_epi32((__mmask8)0xFF, _mm512_load_si512((const void *)fxv[2])), Y1 = _mm512_maskz_cvtepi64_epi32((__mmask8)0xFF, _mm512_load_si512((const void *)fxv[3]));
    __m256i X2 = _mm512_maskz_cvtepi64_epi32((__mmask8)0xFF, _mm512_load_si512((const void *)fxv[4])), Y2 = _mm512_maskz_cvtepi64_epi32((__mmask8)0xFF, _mm512_load_si512((const void *)fxv[5]));
    __m512i dx1 = _mm512_maskz_cvtepi32_epi64((__mmask8)0xFF, _mm256_sub_epi32(X1, X0)), dy1 = _mm512_maskz_cvtepi32_epi64((__mmask8)0xFF, _mm256_sub_epi32(Y1, Y0));
    __m512i dx2 = _mm512_maskz_cvtepi32_epi64((__mmask8)0xFF, _mm256_sub_epi32(X2, X0)), dy2 = _mm512_maskz_cvtepi32_epi64((__mmask8)0xFF, _mm256_sub_epi32(Y2, Y0));
    __m512i area = _mm512_sub_epi64(_mm512_maskz_mul_epi32((__mmask8)0xFF, dx1, dy2), _mm512_maskz_mul_epi32((__mmask8)0xFF, dy1, dx2));
    const __mmask8 flat = _mm512_cmpeq_epi64_mask(area, _mm512_setzero_si512()), cw = _mm512_cmplt_epi64_mask(area, _mm512_setzero_si512());
    __m256i sx1 = _mm256_mask_blend_epi32(cw, X1, X2), sy1 = _mm256_mask_blend_epi32(cw, Y1, Y2);
    __m256i sx2 = _mm256_mask_blend_epi32(cw, X2, X1), sy2 = _mm256_mask_blend_epi32(cw, Y2, Y1);
    __m256i ymin = _mm256_min_epi32(Y0, _mm256_min_epi32(Y1, Y2)), ymax = _mm256_max_epi32(Y0, _mm256_max_epi32(Y1, Y2));
    __m256i xmin = _mm256_min_epi32(X0, _mm256_min_epi32(X1, X2)), xmax = _mm256_max_epi32(X0, _mm256_max_epi32(X1, X2));
    const __m256i c127 = _mm256_set1_epi32(127), c128 = _mm256_set1_epi32(128), zero8 = _mm256_setzero_si256();
    __m256i j0 = _mm256_max_epi32(zero8, _mm256_srai_epi32(_mm256_add_epi32(ymin, c127), 8));
    __m256i j1 = _mm256_min_epi32(_mm256_set1_epi32(F.oh - 1), _mm256_srai_epi32(_mm256_sub_epi32(ymax, c128), 8));
    __m256i i0 = _mm256_max_epi32(zero8, _mm256_srai_epi32(_mm256_add_epi32(xmin, c127), 8));
    __m256i i1 = _mm256_min_epi32(_mm256_set1_epi32(F.ow - 1), _mm256_srai_epi32(_mm256_sub_epi32(xmax, c128), 8));
    const __mmask8 boxed = (__mmask8)(_mm256_cmple_epi32_mask(j0, j1) & _mm256_cmple_epi32_mask(i0, i1) & ~flat);
    /* direct_fits */
    const __m256i side = _mm256_set1_epi32(256 * kDirectSide);
    const __mmask8 fits_box = (__mmask8)(_mm256_cmple_epi32_mask(_mm256_sub_epi32(xmax, xmin), side) &
                                         _mm256_cmple_epi32_mask(_mm256_sub_epi32(ymax, ymin), side) &
                                         _mm256_cmplt_epi32_mask(_mm256_sub_epi32(i1, i0), _mm256_set1_epi32(kDirectSide + 1)));
    /* the maps: the inverse of the pixel-space triangle, then each coordinate's rows */
    const __m512d p0x = _mm512_load_pd(fv[0][0]), p0y = _mm512_load_pd(fv[0][1]);
    const __m512d e1x = _mm512_sub_pd(_mm512_load_pd(fv[0][2]), p0x), e1y = _mm512_sub_pd(_mm512_load_pd(fv[0][3]), p0y);
    const __m512d e2x = _mm512_sub_pd(_mm512_load_pd(fv[0][4]), p0x), e2y = _mm512_sub_pd(_mm512_load_pd(fv[0][5]), p0y);
    const __m512d inv = _mm512_div_pd(_mm512_set1_pd(1.0), _mm512_sub_pd(_mm512_mul_pd(e1x, e2y), _mm512_mul_pd(e1y, e2x)));
    const __m512d sign = _mm512_set1_pd(-0.0), magnitude = _mm512_castsi512_pd(_mm512_set1_epi64(0x7FFFFFFFFFFFFFFFll));
    const __m512d i00 = _mm512_mul_pd(e2y, inv), i01 = _mm512_mul_pd(bits_xor(e2x, sign), inv);
    const __m512d i10 = _mm512_mul_pd(bits_xor(e1y, sign), inv), i11 = _mm512_mul_pd(e1x, inv);
    const __m512d ci0 = _mm512_add_pd(_mm512_maskz_cvtepi32_pd((__mmask8)0xFF, i0), _mm512_set1_pd(0.5)), cj0 = _mm512_add_pd(_mm512_maskz_cvtepi32_pd((__mmask8)0xFF, j0), _mm512_set1_pd(0.5));
    const __m512d wbox = _mm512_add_pd(_mm512_maskz_cvtepi32_pd((__mmask8)0xFF, _mm256_sub_epi32(i1, i0)), _mm512_set1_pd(1.0));
    const __m512d hbox = _mm512_add_pd(_mm512_maskz_cvtepi32_pd((__mmask8)0xFF, _mm256_sub_epi32(j1, j0)), _mm512_set1_pd(1.0));
    const __m512d zero = _mm512_setzero_pd();
    __mmask8 good = 0xFF;
    alignas(64) int32_t fixed[3][4][8]; /* fc, fdx, fdy by coordinate */
    auto fixed16 = [&](__m512d m, int32_t *to) MORPH_TARGET_AVX512 {
        __m512d sc = _mm512_mul_pd(m, _mm512_set1_pd(65536.0));
        __m512d r = _mm512_add_pd(sc, bits_or(bits_and(sc, sign), _mm512_set1_pd(0.5)));
        _mm256_store_si256((__m256i *)(void *)to, _mm512_maskz_cvttpd_epi32((__mmask8)0xFF, r));
    };
    for (int c = 0; c < 4; c++) {
        const double(*ch)[8] = fv[1 + c / 2];
        const int o = c % 2; /* x or y */
        const __m512d b0 = _mm512_load_pd(ch[o]);
        const __m512d E1 = _mm512_sub_pd(_mm512_load_pd(ch[2 + o]), b0), E2 = _mm512_sub_pd(_mm512_load_pd(ch[4 + o]), b0);
        const __m512d mx = _mm512_add_pd(_mm512_mul_pd(E1, i00), _mm512_mul_pd(E2, i10));
        const __m512d my = _mm512_add_pd(_mm512_mul_pd(E1, i01), _mm512_mul_pd(E2, i11));
        const __m512d mc = _mm512_sub_pd(b0, _mm512_add_pd(_mm512_mul_pd(mx, p0x), _mm512_mul_pd(my, p0y)));
        const __m512d z = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(mx, zero), _mm512_mul_pd(my, zero)), _mm512_mul_pd(mc, zero));
        good &= _mm512_cmp_pd_mask(z, zero, _CMP_EQ_OQ);
        const __m512d a = _mm512_sub_pd(_mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(mx, ci0), _mm512_mul_pd(my, cj0)), mc), _mm512_set1_pd(0.5));
        const __m512d ax = bits_and(magnitude, mx), ay = bits_and(magnitude, my);
        const __m512d reach = _mm512_add_pd(_mm512_add_pd(bits_and(magnitude, a), _mm512_mul_pd(ax, wbox)), _mm512_mul_pd(ay, hbox));
        good &= _mm512_cmp_pd_mask(reach, _mm512_set1_pd(16384.0), _CMP_LT_OQ) & _mm512_cmp_pd_mask(_mm512_maskz_max_pd((__mmask8)0xFF, ax, ay), _mm512_set1_pd(256.0), _CMP_LE_OQ);
        /* a lane that fails is never read; its conversions may be anything */
        fixed16(a, fixed[0][c]);
        fixed16(mx, fixed[1][c]);
        fixed16(my, fixed[2][c]);
    }
    alignas(32) int32_t lx0[8], ly0[8], lx1[8], ly1[8], lx2[8], ly2[8], li0[8], lj0[8], li1[8], lj1[8];
    _mm256_store_si256((__m256i *)(void *)lx0, X0);
    _mm256_store_si256((__m256i *)(void *)ly0, Y0);
    _mm256_store_si256((__m256i *)(void *)lx1, sx1);
    _mm256_store_si256((__m256i *)(void *)ly1, sy1);
    _mm256_store_si256((__m256i *)(void *)lx2, sx2);
    _mm256_store_si256((__m256i *)(void *)ly2, sy2);
    _mm256_store_si256((__m256i *)(void *)li0, i0);
    _mm256_store_si256((__m256i *)(void *)lj0, j0);
    _mm256_store_si256((__m256i *)(void *)li1, i1);
    _mm256_store_si256((__m256i *)(void *)lj1, j1);
    _mm256_zeroupper();
    for (int k = 0; k < cnt; k++) {
        TriFixed &ft = out[k];
        ft.X[0] = lx0[k]; ft.X[1] = lx1[k]; ft.X[2] = lx2[k];
        ft.Y[0] = ly0[k]; ft.Y[1] = ly1[k]; ft.Y[2] = ly2[k];
        ft.i0 = li0[k]; ft.j0 = lj0[k]; ft.i1 = li1[k]; ft.j1 = lj1[k];
        if (!(boxed >> k & 1)) { how[k] = 0; continue; }
        if (!(fits_box >> k & 1) || !(good >> k & 1)) { how[k] = 2; continue; }
        for (int c = 0; c < 4; c++) {
            ft.fc[c] = fixed[0][c][k];
            ft.fdx[c] = fixed[1][c][k];
            ft.fdy[c] = fixed[2][c][k];
        }
        ft.tri = ts[k];
        ft.slow = false;
        ft.small = true;
        how[k] = 1;
    }
}
#endif

/* For each 8-bit lane mask, the indices of its set lanes in order, a byte each (the rest 0):
 * the permutation that packs a group's inside lanes to the front. */
struct PackTable {
    uint64_t idx[256];
    constexpr PackTable() : idx() {
        for (int m = 0; m < 256; m++) {
            uint64_t v = 0;
            int n = 0;
            for (int k = 0; k < 8; k++)
                if (m >> k & 1) v |= (uint64_t)k << (8 * n++);
            idx[m] = v;
        }
    }
};
constexpr PackTable kPack{};

/* Queues rows [ja, jb] of a small fixed-point triangle (colours to `col`, rows from r0, W
 * wide), flushing the queue through `colors` when it is full. */
template <int MODE>
__attribute__((target("avx2"))) void queue_direct_avx2(const TriFixed &ft, const QueueArgs &A, QueueFn colors, PixelQueue &Q, int ja, int jb,
                                                      int r0, int W, uint32_t *col) {
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), half = _mm256_set1_epi32(128);
    const int c0 = MODE == 1 ? 2 : 0, c1 = MODE == 0 ? 2 : 4;
    /* E_q = ex (py - Y_q) - ey (px - X_q), less one off the top-left edges, at the box's
     * first column of row ja; per column -256 ey, per row 256 ex */
    int e_row[3], e_down[3];
    __m256i e_lane[3], e_group[3];
    long long py = ((long long)ja << 8) + 128, px = ((long long)ft.i0 << 8) + 128;
    MORPH_UNROLL for (int q = 0; q < 3; q++) {
        int n = nx3(q);
        long long ex = (long long)ft.X[n] - ft.X[q], ey = (long long)ft.Y[n] - ft.Y[q];
        bool tl = ey > 0 || (ey == 0 && ex < 0);
        e_row[q] = (int)(ex * (py - ft.Y[q]) - ey * (px - ft.X[q]) - (tl ? 0 : 1));
        e_down[q] = (int)(256 * ex);
        e_lane[q] = _mm256_mullo_epi32(lane, _mm256_set1_epi32((int)(-256 * ey)));
        e_group[q] = _mm256_set1_epi32((int)(-2048 * ey));
    }
    /* the positions (16.16): per lane k * fdx, per group 8 fdx, per row fdy */
    __m256i p_lane[4], p_group[4];
    int32_t p_row[4], p_down[4];
    MORPH_UNROLL for (int c = c0; c < c1; c++) {
        p_lane[c] = _mm256_mullo_epi32(lane, _mm256_set1_epi32((int)ft.fdx[c]));
        p_group[c] = _mm256_set1_epi32((int)(8 * ft.fdx[c]));
        p_row[c] = (int32_t)(ft.fc[c] + (long long)(ja - ft.j0) * ft.fdy[c]);
        p_down[c] = (int32_t)ft.fdy[c];
    }
    /* the queue's count and arrays in locals: the stores through them could alias the queue */
    int32_t *qs[4] = {Q.su.data(), Q.sv.data(), Q.du.data(), Q.dv.data()}, *qat = Q.at.data();
    int n = Q.n;
    /* a group's inside lanes to the queue's end, with no branch on whether it has any (which is
     * a coin toss for the rows at a box's edges): an empty group's stores land past the end,
     * where the next group's go */
    auto put = [&](int inside, __m256i at, const __m256i *pos) MORPH_TARGET_AVX2 {
        if (n > kQueue - 8) {
            Q.n = n;
            flush_queue(A, colors, Q, col);
            n = 0;
        }
        __m256i pack = _mm256_cvtepu8_epi32(_mm_loadl_epi64((const __m128i *)(const void *)&kPack.idx[inside]));
        _mm256_storeu_si256((__m256i *)(void *)(qat + n), _mm256_permutevar8x32_epi32(at, pack));
        MORPH_UNROLL for (int c = c0; c < c1; c++)
            _mm256_storeu_si256((__m256i *)(void *)(qs[c] + n), _mm256_permutevar8x32_epi32(_mm256_srai_epi32(pos[c], 8), pack));
        n += __builtin_popcount((unsigned)inside);
    };
    const __m256i last = _mm256_set1_epi32(ft.i1 - ft.i0);
    if (ft.i1 - ft.i0 < 16) {
        /* one or two groups a row (nearly every triangle of an image-sized mesh): the first
         * group's values stepped by rows in the lanes, the second's one group step from them */
        const bool two = ft.i1 - ft.i0 >= 8;
        const __m256i beyond0 = _mm256_cmpgt_epi32(lane, last), beyond1 = _mm256_cmpgt_epi32(_mm256_add_epi32(lane, _mm256_set1_epi32(8)), last);
        __m256i e0 = _mm256_add_epi32(_mm256_set1_epi32(e_row[0]), e_lane[0]), d0 = _mm256_set1_epi32(e_down[0]);
        __m256i e1 = _mm256_add_epi32(_mm256_set1_epi32(e_row[1]), e_lane[1]), d1 = _mm256_set1_epi32(e_down[1]);
        __m256i e2 = _mm256_add_epi32(_mm256_set1_epi32(e_row[2]), e_lane[2]), d2 = _mm256_set1_epi32(e_down[2]);
        __m256i p[4], pd[4];
        MORPH_UNROLL for (int c = c0; c < c1; c++) {
            p[c] = _mm256_add_epi32(_mm256_add_epi32(_mm256_set1_epi32(p_row[c]), p_lane[c]), half);
            pd[c] = _mm256_set1_epi32(p_down[c]);
        }
        __m256i to = _mm256_add_epi32(_mm256_set1_epi32((ja - r0) * W + ft.i0), lane);
        const __m256i to_down = _mm256_set1_epi32(W), to_group = _mm256_set1_epi32(8);
        for (int j = ja; j <= jb; j++) {
            __m256i out = _mm256_or_si256(_mm256_or_si256(e0, e1), _mm256_or_si256(e2, beyond0));
            put(~_mm256_movemask_ps(_mm256_castsi256_ps(out)) & 0xFF, to, p); /* sign clear: inside */
            if (two) {
                __m256i f0 = _mm256_add_epi32(e0, e_group[0]), f1 = _mm256_add_epi32(e1, e_group[1]), f2 = _mm256_add_epi32(e2, e_group[2]);
                out = _mm256_or_si256(_mm256_or_si256(f0, f1), _mm256_or_si256(f2, beyond1));
                __m256i q[4];
                MORPH_UNROLL for (int c = c0; c < c1; c++) q[c] = _mm256_add_epi32(p[c], p_group[c]);
                put(~_mm256_movemask_ps(_mm256_castsi256_ps(out)) & 0xFF, _mm256_add_epi32(to, to_group), q);
            }
            e0 = _mm256_add_epi32(e0, d0);
            e1 = _mm256_add_epi32(e1, d1);
            e2 = _mm256_add_epi32(e2, d2);
            MORPH_UNROLL for (int c = c0; c < c1; c++) p[c] = _mm256_add_epi32(p[c], pd[c]);
            to = _mm256_add_epi32(to, to_down);
        }
        Q.n = n;
        _mm256_zeroupper(); /* as in queue_colors_avx2 */
        return;
    }
    const int groups = (ft.i1 - ft.i0) / 8 + 1;
    for (int j = ja; j <= jb; j++) {
        int to = (j - r0) * W + ft.i0;
        __m256i e0 = _mm256_add_epi32(_mm256_set1_epi32(e_row[0]), e_lane[0]);
        __m256i e1 = _mm256_add_epi32(_mm256_set1_epi32(e_row[1]), e_lane[1]);
        __m256i e2 = _mm256_add_epi32(_mm256_set1_epi32(e_row[2]), e_lane[2]);
        __m256i p[4], x = lane;
        MORPH_UNROLL for (int c = c0; c < c1; c++) p[c] = _mm256_add_epi32(_mm256_add_epi32(_mm256_set1_epi32(p_row[c]), p_lane[c]), half);
        for (int g = 0; g < groups; g++) {
            __m256i out = _mm256_or_si256(_mm256_or_si256(e0, e1), _mm256_or_si256(e2, _mm256_cmpgt_epi32(x, last)));
            int inside = ~_mm256_movemask_ps(_mm256_castsi256_ps(out)) & 0xFF; /* sign clear: inside */
            if (inside) put(inside, _mm256_add_epi32(_mm256_set1_epi32(to), x), p); /* a big box's groups are mostly empty */
            e0 = _mm256_add_epi32(e0, e_group[0]);
            e1 = _mm256_add_epi32(e1, e_group[1]);
            e2 = _mm256_add_epi32(e2, e_group[2]);
            MORPH_UNROLL for (int c = c0; c < c1; c++) p[c] = _mm256_add_epi32(p[c], p_group[c]);
            x = _mm256_add_epi32(x, _mm256_set1_epi32(8));
        }
        MORPH_UNROLL for (int q = 0; q < 3; q++) e_row[q] += e_down[q];
        MORPH_UNROLL for (int c = c0; c < c1; c++) p_row[c] += p_down[c];
    }
    Q.n = n;
    _mm256_zeroupper(); /* as in queue_colors_avx2 */
}

#if MORPH_AVX512
/* queue_direct_avx2 for a box at most sixteen columns wide, a row in one sixteen-lane group,
 * the inside lanes packed by the compress instruction */
template <int MODE>
__attribute__((target("avx512f,avx512bw,avx512vl,avx2"))) void queue_direct_avx512(const TriFixed &ft, const QueueArgs &A, QueueFn colors, PixelQueue &Q, int ja, int jb,
                                                      int r0, int W, uint32_t *col) {
    if (ft.i1 - ft.i0 >= 16) {
        queue_direct_avx2<MODE>(ft, A, colors, Q, ja, jb, r0, W, col);
        return;
    }
    const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15), half = _mm512_set1_epi32(128);
    const int c0 = MODE == 1 ? 2 : 0, c1 = MODE == 0 ? 2 : 4;
    __m512i e[3], ed[3];
    long long py = ((long long)ja << 8) + 128, px = ((long long)ft.i0 << 8) + 128;
    MORPH_UNROLL for (int q = 0; q < 3; q++) {
        int n = nx3(q);
        long long ex = (long long)ft.X[n] - ft.X[q], ey = (long long)ft.Y[n] - ft.Y[q];
        bool tl = ey > 0 || (ey == 0 && ex < 0);
        int row = (int)(ex * (py - ft.Y[q]) - ey * (px - ft.X[q]) - (tl ? 0 : 1));
        e[q] = _mm512_add_epi32(_mm512_set1_epi32(row), _mm512_mullo_epi32(lane, _mm512_set1_epi32((int)(-256 * ey))));
        ed[q] = _mm512_set1_epi32((int)(256 * ex));
    }
    __m512i p[4], pd[4];
    MORPH_UNROLL for (int c = c0; c < c1; c++) {
        int32_t row = (int32_t)(ft.fc[c] + (long long)(ja - ft.j0) * ft.fdy[c]);
        p[c] = _mm512_add_epi32(_mm512_add_epi32(_mm512_set1_epi32(row), _mm512_mullo_epi32(lane, _mm512_set1_epi32((int)ft.fdx[c]))), half);
        pd[c] = _mm512_set1_epi32((int32_t)ft.fdy[c]);
    }
    const __mmask16 box = (__mmask16)((1u << (ft.i1 - ft.i0 + 1)) - 1);
    const __m512i sign = _mm512_set1_epi32((int)0x80000000u);
    int32_t *qs[4] = {Q.su.data(), Q.sv.data(), Q.du.data(), Q.dv.data()}, *qat = Q.at.data();
    int n = Q.n;
    __m512i to = _mm512_add_epi32(_mm512_set1_epi32((ja - r0) * W + ft.i0), lane);
    const __m512i to_down = _mm512_set1_epi32(W);
    for (int j = ja; j <= jb; j++) {
        __mmask16 inside = _mm512_mask_testn_epi32_mask(box, _mm512_or_si512(_mm512_or_si512(e[0], e[1]), e[2]), sign);
        if (n > kQueue - 16) {
            Q.n = n;
            flush_queue(A, colors, Q, col);
            n = 0;
        }
        /* one compress for the lanes' order, then permutes: five compresses a row were 1-2%
         * of a frame slower on Zen 4 */
        const __m512i pack = _mm512_maskz_compress_epi32(inside, lane);
        _mm512_storeu_si512((void *)(qat + n), _mm512_maskz_permutexvar_epi32((__mmask16)0xFFFF, pack, to));
        MORPH_UNROLL for (int c = c0; c < c1; c++) _mm512_storeu_si512((void *)(qs[c] + n), _mm512_maskz_permutexvar_epi32((__mmask16)0xFFFF, pack, srai16(p[c], 8)));
        n += __builtin_popcount((unsigned)inside);
        MORPH_UNROLL for (int q = 0; q < 3; q++) e[q] = _mm512_add_epi32(e[q], ed[q]);
        MORPH_UNROLL for (int c = c0; c < c1; c++) p[c] = _mm512_add_epi32(p[c], pd[c]);
        to = _mm512_add_epi32(to, to_down);
    }
    Q.n = n;
    _mm256_zeroupper();
}
#endif

using DirectFn = void (*)(const TriFixed &, const QueueArgs &, QueueFn, PixelQueue &, int, int, int, int, uint32_t *);

/* The direct path for the mode; null where the CPU has no AVX2. */
DirectFn direct_fn(int mode, bool avx512, bool avx2) {
    (void)avx512;
    if (!avx2) return nullptr;
#if MORPH_AVX512
    if (avx512) return mode == 0 ? queue_direct_avx512<0> : mode == 1 ? queue_direct_avx512<1> : queue_direct_avx512<2>;
#endif
    return mode == 0 ? queue_direct_avx2<0> : mode == 1 ? queue_direct_avx2<1> : queue_direct_avx2<2>;
}
#endif

/* The outline's pixels in rows [r0, r1) with their exact coverage: the area contributions,
 * sorted by row and column, summed left to right. */
void outline_pixels(const Frame &F, int r0, int r1, BandScratch &S) {
    const morph_map *M = F.map;
    const int W = F.ow;
    S.parts.clear();
    S.edge.clear();
    const long long cols = (long long)W + 1;
    auto add = [&](int r, int c, long long area, int owner) {
        S.parts.push_back({((long long)(r - r0) * cols + c) * (1ll << 32) + (long long)S.parts.size(), area, owner});
    };
    const mvec<int> &ol = M->outline;
    for (size_t i = 0; i < ol.size(); i += 3) {
        Vec2 a = F.pos[ol[i]], b = F.pos[ol[i + 1]];
        if (std::max(a.y, b.y) <= r0 || std::min(a.y, b.y) >= r1) continue;
        accumulate(a.x, a.y, b.x, b.y, r0, r1, W, F.rowner ? F.rowner[i / 3] : ol[i + 2], add);
    }
    std::sort(S.parts.begin(), S.parts.end(), [](const CoverPart &p, const CoverPart &q) { return p.key < q.key; });
    long long run = 0, row_key = -1;
    for (size_t k = 0; k < S.parts.size();) {
        long long cell = S.parts[k].key >> 32;
        long long row = cell / cols;
        int c = (int)(cell % cols);
        if (row != row_key) { run = 0; row_key = row; }
        int owner = -1;
        for (; k < S.parts.size() && (S.parts[k].key >> 32) == cell; k++) {
            run += S.parts[k].area;
            if (S.parts[k].owner >= 0) owner = S.parts[k].owner; /* the last edge through the pixel */
        }
        if (owner < 0 || c >= W) continue;
        S.edge.push_back({c, (int)row + r0, owner, coverage_of(run)});
    }
}

/* Renders rows [r0, r1) of one band: each triangle's spans are queued and their colours
 * computed into the band's colour buffer; the outline's pixels are blended by their coverage;
 * then each row goes to the output, the background where no triangle holds the pixel. */
void render_band(const Frame &F, int r0, int r1, BandScratch &S) {
    const int W = F.ow, rows = r1 - r0;
    fill_unpainted(S.col, (size_t)rows * W);
    if (F.overlaps) S.ids.assign((size_t)rows * W, -1);
    uint32_t *col = S.col.data();
    uint32_t wq = (uint32_t)std::max(0.0, std::min(256.0, std::round(F.w * 256.0)));
    QueueArgs A;
    A.src = {F.src.data, (long long)F.src.w - 1, (long long)F.src.h - 1, (size_t)F.src.stride};
    A.dst = {F.dst.data, (long long)F.dst.w - 1, (long long)F.dst.h - 1, (size_t)F.dst.stride};
    A.wq = wq;
    A.mode = wq == 0 ? 0 : (wq == 256 ? 1 : 2);
    QueueFn colors = queue_fn(F.src.ch, F.dst.ch, A.mode, F.avx512, F.avx2, F.sse2);
#if MORPH_AVX2
    DirectFn direct = F.overlaps ? nullptr : direct_fn(A.mode, F.avx512, F.avx2);
#endif
    PixelQueue &Q = S.queue;
    for (mvec<int32_t> *v : {&Q.su, &Q.sv, &Q.du, &Q.dv, &Q.at})
        if (v->size() < (size_t)kQueue + 16) v->resize((size_t)kQueue + 16, 0);
    for (mvec<int32_t> *v : {&S.one.su, &S.one.sv, &S.one.du, &S.one.dv, &S.one.at})
        if (v->size() < 8) v->resize(8, 0);
    Q.n = 0;
    int band = r0 / kBand;
    /* the triangles of the band before that reach into this one come first, in the same
     * order: set up there, they are taken over, their walks at this band's first row */
    bool take_over = S.carry_row == r0;
    size_t ci = 0, di = 0;
    S.next_carry.clear();
    S.next_dcarry.clear();
    SetUpTri fresh;
    const int kend = F.band_start[band + 1];
#if MORPH_AVX512
    /* with AVX-512 the triangles a band sets up are set up eight at a time, a chunk ahead */
    const bool batch = direct && F.avx512 && !F.hq;
    const int kChunk = 32;
    TriFixed pre[kChunk];
    int pre_how[kChunk], slot_of[kChunk], ids[kChunk];
    int chunk_at = 0, chunk_end = F.band_start[band];
#endif
    for (int k = F.band_start[band]; k < kend; k++) {
        int t = F.band_tris[k];
#if MORPH_AVX512
        if (batch && k >= chunk_end) {
            /* the chunk's triangles not taken over from the band before, in order */
            chunk_at = k;
            chunk_end = std::min(kend, k + kChunk);
            size_t dq = di, cq = ci;
            int nfresh = 0;
            for (int q = k; q < chunk_end; q++) {
                const int tq = F.band_tris[q];
                slot_of[q - k] = -1;
                if (take_over && dq < S.dcarry.size() && S.dcarry[dq].tri == tq) { dq++; continue; }
                if (take_over && cq < S.carry.size() && S.carry[cq].ft.tri == tq) { cq++; continue; }
                slot_of[q - k] = nfresh;
                ids[nfresh++] = tq;
            }
            for (int b = 0; b < nfresh; b += 8) direct_setup8(F, ids + b, std::min(8, nfresh - b), pre + b, pre_how + b);
        }
#endif
#if MORPH_AVX2
        if (take_over && di < S.dcarry.size() && S.dcarry[di].tri == t) {
            const TriFixed &ft = S.dcarry[di++];
            direct(ft, A, colors, Q, r0, std::min(ft.j1, r1 - 1), r0, W, col);
            if (ft.j1 >= r1) S.next_dcarry.push_back(ft);
            continue;
        }
#endif
        SetUpTri *p = &fresh;
        int jb;
        if (take_over && ci < S.carry.size() && S.carry[ci].ft.tri == t) {
            p = &S.carry[ci++];
            jb = std::min(p->ft.j1, r1 - 1);
            p->w.jb = jb;
        } else {
#if MORPH_AVX2
            if (direct) {
                const TriFixed *set = &fresh.ft;
                int how;
#if MORPH_AVX512
                if (batch) {
                    const int slot = slot_of[k - chunk_at];
                    set = &pre[slot];
                    how = pre_how[slot];
                } else
#endif
                    how = direct_setup(F, t, fresh.ft);
                if (how == 0) continue;
                if (how == 1) {
                    int ja = std::max(set->j0, r0), je = std::min(set->j1, r1 - 1);
                    if (ja > je) continue;
                    direct(*set, A, colors, Q, ja, je, r0, W, col);
                    if (set->j1 >= r1) S.next_dcarry.push_back(*set);
                    continue;
                }
            }
#endif
            if (!frame_tri(F, t, fresh.ft)) continue;
            int ja = std::max(fresh.ft.j0, r0);
            jb = std::min(fresh.ft.j1, r1 - 1);
            if (ja > jb) continue;
#if MORPH_AVX2
            if (direct && !fresh.ft.slow && fresh.ft.small && direct_fits(fresh.ft)) { /* no walk, no float maps */
                direct(fresh.ft, A, colors, Q, ja, jb, r0, W, col);
                if (fresh.ft.j1 >= r1) S.next_dcarry.push_back(fresh.ft);
                continue;
            }
#endif
            fresh.w.init(fresh.ft, ja, jb);
        }
        const FrameTri &ft = p->ft;
        SpanWalker &w = p->w;
        if (!F.overlaps) {
#if MORPH_AVX2
            if (F.avx2 && !ft.slow && ft.small) {
#if MORPH_AVX512
                if (F.avx512) shade_triangle_avx512(ft, A, colors, Q, w, r0, W, col);
                else
#endif
                    shade_triangle_avx2(ft, A, colors, Q, w, r0, W, col);
                if (ft.j1 >= r1) S.next_carry.push_back(*p);
                continue;
            }
#endif
            shade_triangle(F, ft, A, colors, Q, w, r0, col);
            if (ft.j1 >= r1) S.next_carry.push_back(*p);
            continue;
        }
        /* first come first kept where triangles overlap */
        int j, x0, x1;
        while (w.next(j, x0, x1)) {
            int *idr = &S.ids[(size_t)(j - r0) * W];
            for (int i = x0; i <= x1;) {
                if (idr[i] >= 0) { i++; continue; }
                int e = i;
                while (e < x1 && idr[e + 1] < 0) e++;
                for (int q = i; q <= e; q++) idr[q] = t;
                shade_span(F, ft, A, colors, Q, j, i, e, r0, col);
                i = e + 1;
            }
        }
        if (ft.j1 >= r1) S.next_carry.push_back(*p);
    }
    flush_queue(A, colors, Q, col);
    S.carry.swap(S.next_carry);
    S.dcarry.swap(S.next_dcarry);
    S.carry_row = r1;
    /* the outline's pixels, blended over the background by their exact coverage; computed
     * before the rows go out, since the background may be the output as it was */
    S.fix.clear();
    if (F.aa) {
        FrameTri owner;
        int owner_tri = -1;
        bool owner_ok = false;
        outline_pixels(F, r0, r1, S);
        for (const EdgePixel &e : S.edge) {
            int x = e.x, j = e.row;
            uint32_t c = col[(size_t)(j - r0) * W + x];
            if (c != kUnpainted) {
                if (e.cov >= 1.f || F.deform) continue; /* shaded in full already */
                S.fix.push_back({x, j, over(unpack(c), background_at(F, x, j, nullptr), e.cov)});
                continue;
            }
            /* not inside any triangle, but partly covered: the outline triangle's colour,
             * extrapolated (its fixed-point maps hold a pixel beyond its box as well) */
            if (e.cov <= 0.f) continue;
            if (owner_tri != e.owner) {
                owner_tri = e.owner;
                owner_ok = frame_tri(F, e.owner, owner);
                if (!owner_ok) owner.tm = tri_map(F, e.owner);
            }
            Px p;
            if (owner_ok && !owner.slow) {
                S.one.n = 0;
                queue_span(A, S.one, owner, j, x, x, 0);
                uint32_t c1;
                colors(A, S.one, 0, 1, &c1);
                p = unpack(c1);
            } else {
                p = shade(F, owner.tm, x + 0.5, j + 0.5);
            }
            if (F.deform) {
                S.fix.push_back({x, j, p});
            } else {
                S.fix.push_back({x, j, over(p, background_at(F, x, j, nullptr), e.cov)});
            }
        }
    }
    /* the rows to the output */
    bool flat_bg = F.bg == MORPH_BG_TRANSPARENT || F.bg == MORPH_BG_COLOR || (F.bg == MORPH_BG_IMAGE && !F.have_bg);
    unsigned char flat[4] = {0, 0, 0, 0};
    if (flat_bg) store(flat, F.och, background_at(F, 0, 0, nullptr));
    for (int j = r0; j < r1; j++) {
        unsigned char *orow = F.out + (size_t)j * F.ostride;
        const uint32_t *crow = col + (size_t)(j - r0) * W;
        if (F.och == 4 && flat_bg) {
            const uint32_t bg = (uint32_t)flat[0] | (uint32_t)flat[1] << 8 | (uint32_t)flat[2] << 16 | (uint32_t)flat[3] << 24;
#if MORPH_AVX2
            if (F.avx2) {
                store_row_rgba_avx2(orow, crow, W, bg);
                continue;
            }
#endif
            store_row_rgba(orow, crow, W, bg, F.sse2);
            continue;
        }
        for (int x = 0; x < W; x++) {
            unsigned char *o = orow + (size_t)x * F.och;
            uint32_t c = crow[x];
            if (c != kUnpainted) store_packed(o, F.och, c);
            else if (flat_bg) std::memcpy(o, flat, (size_t)F.och);
            else if (F.bg != MORPH_BG_KEEP) store(o, F.och, background_at(F, x, j, nullptr));
        }
    }
    for (const FixPixel &f : S.fix) store(F.out + (size_t)f.row * F.ostride + (size_t)f.x * F.och, F.och, f.c);
}

void render_rows(const Frame &F, int r0, int r1, BandScratch &S) {
    for (int b = (r0 / kBand) * kBand; b < r1; b += kBand) {
        int a = std::max(b, r0), e = std::min(b + kBand, r1);
        if (a < e) render_band(F, a, e, S);
    }
}

/* The intermediate mesh at F.t: every vertex's position on the frame's path (path_positions:
 * linear, or as rigid as possible; exactly the target at t = 1), and snapped to 1/256 px for the
 * integer edge functions. */
morph_status frame_positions(Frame &F) {
    const morph_map *M = F.map;
    size_t nv = M->xy[0].size();
    F.fx.resize(2 * nv);
    /* the intermediate positions at t come from the path ([SECTION] PATHS) */
    morph_status ps = path_positions(M, F.t, F.path, F.pos, F.path_info);
    if (ps != MORPH_OK) return ps;
    for (size_t i = 0; i < nv; i++) {
        Vec2 p = F.pos[i];
        /* 2^21 px keeps the 1/256-px edge functions' products within 64 bits (and the snapped
         * coordinates within 32) */
        if (!(std::fabs(p.x) < (1 << 21)) || !(std::fabs(p.y) < (1 << 21))) return MORPH_ERR_LIMIT;
        F.fx[2 * i] = round_nearest_away(p.x * 256.0);
        F.fx[2 * i + 1] = round_nearest_away(p.y * 256.0);
    }
    return MORPH_OK;
}

/* The triangles a frame draws: the map's frame triangles (affine patches drawn whole), else the
 * dense mesh's. */
void frame_triangles(Frame &F) {
    const morph_map *M = F.map;
    /* the fanned patches are affine at every t only on the linear path */
    const bool own = !M->render_tri.empty() && F.path == MORPH_PATH_LINEAR;
    F.rtri = own ? M->render_tri.data() : M->tri[0].data();
    F.nrt = (int)((own ? M->render_tri.size() : M->tri[0].size()) / 3);
    F.rowner = own ? M->render_owner.data() : nullptr;
}

/* Whether frame triangle t is inverted once snapped. With every snapped triangle positive the
 * mesh is an embedding, so the fill rule alone writes each pixel once and the per-pixel painted
 * test can be skipped. */
inline bool frame_inverted(const Frame &F, int t) {
    const int *v = &F.rtri[3 * (size_t)t];
    long long X0 = F.fx[2 * v[0]], Y0 = F.fx[2 * v[0] + 1];
    return (F.fx[2 * v[1]] - X0) * (F.fx[2 * v[2] + 1] - Y0) - (F.fx[2 * v[1] + 1] - Y0) * (F.fx[2 * v[2]] - X0) < 0;
}

/* Each band's list of the triangles that reach rows [r0, r1), in the order of shading: by the
 * band of the first row, then left to right (by the box's first column), so that consecutive
 * triangles read neighbouring texels (the dense mesh's own order jumps across the image); one counting sort on band * width + column. Only for
 * an embedding: where triangles overlap, the first one to paint a pixel keeps it, and that
 * order stays the mesh's. Each triangle is set up for shading where a band takes it
 * (render_band): a table of them for the frame would take some 170 bytes a triangle. */
void frame_band_lists(Frame &F, int r0, int r1) {
    const int nt = F.nrt;
    mvec<int> first_band((size_t)nt), last_band((size_t)nt); /* the bands a triangle's rows reach */
    mvec<int> order, order_last, fresh_start((size_t)F.nbands + 1, 0);
    size_t entries = 0; /* band list entries: a triangle once in each band it reaches */
    {
        const size_t nkeys = (size_t)F.nbands * (size_t)F.ow;
        mvec<int> first(nkeys + 1, 0), key((size_t)nt); /* key: -1 when no pixel of the rows */
        int kept = 0;
        for (int t = 0; t < nt; t++) {
            TriFixed ft;
            bool flipped;
            key[(size_t)t] = -1;
            bool boxed = tri_box(F, t, ft, &flipped);
            if (flipped) F.overlaps = true;
            if (!boxed || ft.j1 < r0 || ft.j0 >= r1) continue;
            first_band[(size_t)t] = ft.j0 / kBand;
            last_band[(size_t)t] = ft.j1 / kBand;
            int k = (ft.j0 / kBand) * F.ow + ft.i0;
            key[(size_t)t] = k;
            first[(size_t)k + 1]++;
            entries += (size_t)(ft.j1 / kBand - ft.j0 / kBand + 1);
            kept++;
        }
        order.resize((size_t)kept);
        order_last.resize((size_t)kept);
        int *ord = order.data(), *ordl = order_last.data();
        if (F.overlaps) {
            size_t o = 0;
            for (int t = 0; t < nt; t++)
                if (key[(size_t)t] >= 0) ord[o++] = t;
        } else {
            for (size_t k = 0; k < nkeys; k++) first[k + 1] += first[k];
            for (int b = 0; b <= F.nbands; b++) fresh_start[(size_t)b] = first[(size_t)b * (size_t)F.ow];
            for (int t = 0; t < nt; t++)
                if (key[(size_t)t] >= 0) {
                    int at = first[(size_t)key[(size_t)t]]++;
                    ord[at] = t;
                    ordl[at] = last_band[(size_t)t];
                }
        }
    }
    F.band_start.assign(F.nbands + 1, 0);
    F.band_tris.resize(entries);
    /* through plain pointers: a store through a vector's element could be its own bounds */
    int *start = F.band_start.data(), *tris = F.band_tris.data();
    if (!F.overlaps) {
        /* a band's list: the triangles of the band before that reach into it, in their order
         * there (render_band takes them over), then those whose first band it is, by column */
        mvec<int> entry_last(entries);
        int *el = entry_last.data();
        const int *ord = order.data(), *ordl = order_last.data();
        size_t n = 0;
        for (int b = 0; b < F.nbands; b++) {
            size_t prev = b > 0 ? (size_t)start[b - 1] : 0, prev_end = n;
            start[b] = (int)n;
            for (size_t e = prev; e < prev_end; e++)
                if (el[e] >= b) { tris[n] = tris[e]; el[n++] = el[e]; }
            for (int i = fresh_start[(size_t)b]; i < fresh_start[(size_t)b + 1]; i++) { tris[n] = ord[i]; el[n++] = ordl[i]; }
        }
        start[F.nbands] = (int)n;
    } else {
        /* each band's triangles in the mesh's order: where triangles overlap, the first one to
         * paint a pixel keeps it */
        for (int t : order)
            for (int b = first_band[(size_t)t]; b <= last_band[(size_t)t]; b++) start[b + 1]++;
        for (int b = 0; b < F.nbands; b++) start[b + 1] += start[b];
        mvec<int> fill(F.band_start.begin(), F.band_start.end() - 1);
        int *at = fill.data();
        for (int t : order)
            for (int b = first_band[(size_t)t]; b <= last_band[(size_t)t]; b++) tris[at[b]++] = t;
    }
    F.band_tris_max = 0;
    for (int b = 0; b < F.nbands; b++) F.band_tris_max = std::max(F.band_tris_max, (size_t)(start[b + 1] - start[b]));
}

/* A bound on each band's outline contributions (accumulate), to size a worker's scratch. */
void frame_band_parts(Frame &F) {
    const morph_map *M = F.map;
    /* a bound on a band's outline contributions (accumulate): an edge adds at most two per
     * pixel it crosses, 2 (|dx/dy| h + 2) in a row it spans h of, and 2 (|dx| + 2) if level */
    mvec<size_t> parts((size_t)F.nbands, 0);
    const mvec<int> &ol = M->outline;
    for (size_t i = 0; i + 2 < ol.size(); i += 3) {
        Vec2 a = F.pos[(size_t)ol[i]], b = F.pos[(size_t)ol[i + 1]];
        double ylo = std::min(a.y, b.y), yhi = std::max(a.y, b.y), dx = std::fabs(b.x - a.x);
        if (!(yhi >= -1) || !(ylo <= F.oh + 1)) continue;
        int rlo = std::max(0, (int)std::floor(ylo) - 1), rhi = std::min(F.oh - 1, (int)std::ceil(yhi));
        double per_row = yhi > ylo ? dx / (yhi - ylo) : dx;
        for (int band = rlo / kBand; band <= rhi / kBand; band++) {
            int rows = std::min(rhi, band * kBand + kBand - 1) - std::max(rlo, band * kBand) + 1;
            double cols = std::min(dx, per_row * rows);
            parts[(size_t)band] += 2 * ((size_t)std::ceil(cols) + 2 * (size_t)rows + 4);
        }
    }
    F.band_parts_max = 0;
    for (size_t n : parts) F.band_parts_max = std::max(F.band_parts_max, n);
}

/* Prepares the intermediate mesh; with `shade`, also the triangles that reach rows [r0, r1),
 * ready to shade, bucketed by band: positions, triangles, then (to shade) the band lists and the
 * scratch bounds. The frame's bands are then rendered by run_rows. */
morph_status frame_setup(Frame &F, int r0 = 0, int r1 = 0, bool shade = false) {
    if (morph_status s = frame_positions(F)) return s;
    F.nbands = (F.oh + kBand - 1) / kBand;
    frame_triangles(F);
    F.overlaps = false;
    if (!shade) {
        for (int t = 0; t < F.nrt && !F.overlaps; t++) F.overlaps = frame_inverted(F, t);
        return MORPH_OK;
    }
#if MORPH_AVX2
    F.avx2 = F.sse2 && F.allow_avx2 && cpu_has_avx2();
#endif
#if MORPH_AVX512
    F.avx512 = F.avx2 && F.allow_avx512 && cpu_has_avx512();
#endif
    frame_band_lists(F, r0, r1);
    frame_band_parts(F);
    return MORPH_OK;
}

/* Sizes a worker's scratch for any band of the frame before its first band, alike in every
 * thread. Grown band by band instead, a thread's blocks would depend on which bands it took,
 * and the next call's threads could ask a shared workspace for sizes this one never gave back. */
void reserve_scratch(const Frame &F, BandScratch &S) {
    const size_t px = (size_t)kBand * (size_t)F.ow;
    S.col.reserve(px);
    if (F.overlaps) S.ids.reserve(px);
    S.parts.reserve(F.band_parts_max);
    S.edge.reserve(F.band_parts_max);
    S.fix.reserve(F.band_parts_max);
    S.carry.reserve(F.band_tris_max);
    S.next_carry.reserve(F.band_tris_max);
    S.dcarry.reserve(F.band_tris_max);
    S.next_dcarry.reserve(F.band_tris_max);
}

/* Renders rows [r0, r1), on up to `threads` threads. An allocation failure in a worker is
 * caught there (an exception may not leave a thread) and reported as out of memory. */
morph_status run_rows(const Frame &F, int r0, int r1, int threads) {
    if (threads <= 1 || r1 - r0 < 2 * kBand) {
        BandScratch S;
        reserve_scratch(F, S);
        render_rows(F, r0, r1, S);
        return MORPH_OK;
    }
    int nb = (r1 - r0 + kBand - 1) / kBand;
    threads = std::min(threads, std::min(nb, 64));
    /* every worker's scratch, reserved here in order: reserved by the workers themselves, a
     * shared workspace would serve their requests in whatever order the threads came, and a
     * block one took (up to twice its request) could be the one another's request needs in
     * the next call, which then allocates afresh */
    mvec<BandScratch> scratch((size_t)threads);
    for (BandScratch &S : scratch) reserve_scratch(F, S);
    std::atomic<int> next(0);
    std::atomic<bool> failed(false);
    const HookState *hook = t_alloc;
    auto work = [&](int worker) {
        AllocScope scope(hook);
        try {
            BandScratch &S = scratch[(size_t)worker];
            for (;;) {
                /* a few bands at a time: a band takes over the triangles the one before set up */
                const int chunk = 4;
                int b = next.fetch_add(chunk);
                if (b >= nb || failed.load()) break;
                int a = r0 + b * kBand;
                int e = std::min(a + chunk * kBand, r1);
                render_rows(F, a, e, S);
            }
        } catch (...) {
            failed.store(true);
        }
    };
    std::vector<std::thread> pool;
    try {
        pool.reserve(threads);
        for (int i = 1; i < threads; i++) pool.emplace_back(work, i);
    } catch (...) {
        /* fewer threads than asked: the calling thread does the rest */
    }
    work(0);
    for (auto &th : pool) th.join();
    return failed.load() ? MORPH_ERR_OUT_OF_MEMORY : MORPH_OK;
}

/* Exact coverage of every pixel by the intermediate shape at t (the outline's signed area). */
morph_status coverage_map(const morph_map *map, double t, int W, int H, mvec<float> &cov,
                          morph_path path = MORPH_PATH_LINEAR) {
    Frame G;
    G.map = map;
    G.t = t;
    G.path = path;
    G.oh = H;
    G.ow = W;
    morph_status s = frame_setup(G);
    if (s != MORPH_OK) return s;
    cov.assign((size_t)W * H, 0.f);
    mvec<long long> acc;
    const mvec<int> &ol = map->outline;
    for (int r0 = 0; r0 < H; r0 += kBand) {
        int r1 = std::min(H, r0 + kBand), rows = r1 - r0;
        acc.assign((size_t)rows * (W + 2), 0);
        auto add = [&](int r, int c, long long area, int) { acc[(size_t)(r - r0) * (W + 2) + c] += area; };
        for (size_t i = 0; i < ol.size(); i += 3) {
            Vec2 a = G.pos[ol[i]], b = G.pos[ol[i + 1]];
            if (std::max(a.y, b.y) <= r0 || std::min(a.y, b.y) >= r1) continue;
            accumulate(a.x, a.y, b.x, b.y, r0, r1, W, 0, add);
        }
        for (int r = 0; r < rows; r++) {
            long long run = 0, *row = &acc[(size_t)r * (W + 2)];
            for (int x = 0; x < W; x++) {
                row[x] = run += row[x];
                cov[(size_t)(r0 + r) * W + x] = coverage_of(row[x]);
            }
        }
    }
    return MORPH_OK;
}

/* ---- inpainting -------------------------------------------------------------------------- */

/* Four floats (a pixel's channels) and per-lane double dot products, like the solver's D2: SSE2
 * where there is SSE2, else plain arrays; the same IEEE operations lane by lane either way. */
#if MORPH_SSE2
struct F4 {
    __m128 v;
};
inline F4 load4(const float *p) { return {_mm_loadu_ps(p)}; }
inline void store4(float *p, F4 a) { _mm_storeu_ps(p, a.v); }
inline F4 splat4(float a) { return {_mm_set1_ps(a)}; }
inline F4 operator+(F4 a, F4 b) { return {_mm_add_ps(a.v, b.v)}; }
inline F4 operator-(F4 a, F4 b) { return {_mm_sub_ps(a.v, b.v)}; }
inline F4 operator*(F4 a, F4 b) { return {_mm_mul_ps(a.v, b.v)}; }
struct Dot4 { /* lanes 0-1 and 2-3 */
    __m128d lo = _mm_setzero_pd(), hi = _mm_setzero_pd();
    void add(F4 a, F4 b) {
        lo = _mm_add_pd(lo, _mm_mul_pd(_mm_cvtps_pd(a.v), _mm_cvtps_pd(b.v)));
        hi = _mm_add_pd(hi, _mm_mul_pd(_mm_cvtps_pd(_mm_movehl_ps(a.v, a.v)), _mm_cvtps_pd(_mm_movehl_ps(b.v, b.v))));
    }
    void get(double *out) const {
        _mm_storeu_pd(out, lo);
        _mm_storeu_pd(out + 2, hi);
    }
};
#else
struct F4 {
    float v[4];
};
inline F4 load4(const float *p) { return {{p[0], p[1], p[2], p[3]}}; }
inline void store4(float *p, F4 a) { for (int c = 0; c < 4; c++) p[c] = a.v[c]; }
inline F4 splat4(float a) { return {{a, a, a, a}}; }
inline F4 operator+(F4 a, F4 b) { return {{a.v[0] + b.v[0], a.v[1] + b.v[1], a.v[2] + b.v[2], a.v[3] + b.v[3]}}; }
inline F4 operator-(F4 a, F4 b) { return {{a.v[0] - b.v[0], a.v[1] - b.v[1], a.v[2] - b.v[2], a.v[3] - b.v[3]}}; }
inline F4 operator*(F4 a, F4 b) { return {{a.v[0] * b.v[0], a.v[1] * b.v[1], a.v[2] * b.v[2], a.v[3] * b.v[3]}}; }
struct Dot4 {
    double s[4] = {0, 0, 0, 0};
    void add(F4 a, F4 b) { for (int c = 0; c < 4; c++) s[c] += (double)a.v[c] * (double)b.v[c]; }
    void get(double *out) const { for (int c = 0; c < 4; c++) out[c] = s[c]; }
};
#endif

/* Harmonic fill of the unknown pixels (mask 1) of a four-channel float image, by conjugate
 * gradients on the 5-point Laplacian, started from the solution of the same problem at half
 * resolution (cascadic), so the iteration count stays near constant in the hole size. */
void inpaint(int W, int H, const mvec<unsigned char> &mask, mvec<float> &val, int depth = 0) {
    constexpr int k = 4; /* channels */
    /* mask: 0 known (a boundary value), 1 unknown, 2 outside the problem (no flux across) */
    size_t N = 0;
    for (unsigned char m : mask) N += m == 1;
    if (N == 0) return;
    if (W >= 8 && H >= 8 && N > 256 && depth < 12) {
        int W2 = (W + 1) / 2, H2 = (H + 1) / 2;
        mvec<unsigned char> m2((size_t)W2 * H2, 2);
        mvec<float> v2((size_t)W2 * H2 * k, 0.f);
        for (int y = 0; y < H2; y++)
            for (int x = 0; x < W2; x++) {
                float s[4] = {0, 0, 0, 0};
                int n = 0;
                bool any_unknown = false;
                for (int dy = 0; dy < 2; dy++)
                    for (int dx = 0; dx < 2; dx++) {
                        int X = 2 * x + dx, Y = 2 * y + dy;
                        if (X >= W || Y >= H) continue;
                        size_t i = (size_t)Y * W + X;
                        if (mask[i] == 1) any_unknown = true;
                        if (mask[i] != 0) continue;
                        for (int c = 0; c < k; c++) s[c] += val[i * k + c];
                        n++;
                    }
                size_t j = (size_t)y * W2 + x;
                if (n) {
                    m2[j] = 0;
                    for (int c = 0; c < k; c++) v2[j * k + c] = s[c] / n;
                } else if (any_unknown) {
                    m2[j] = 1;
                }
            }
        inpaint(W2, H2, m2, v2, depth + 1);
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++) {
                size_t i = (size_t)y * W + x;
                if (mask[i] != 1) continue;
                size_t j = (size_t)(y / 2) * W2 + x / 2;
                for (int c = 0; c < k; c++) val[i * k + c] = v2[j * k + c];
            }
    }
    /* CG on the unknowns, all channels in lockstep. The unknowns are listed in pixel order,
     * so the one above and the one below a pixel are found by two pointers moving down the
     * list (no image-sized index) */
    mvec<int> px;
    px.reserve(N);
    for (size_t i = 0; i < mask.size(); i++)
        if (mask[i] == 1) px.push_back((int)i);
    int n = (int)px.size();
    size_t up = 0, down = 0;
    auto id = [&](int u, int j) -> int { /* index of unknown pixel j, a neighbour of unknown u */
        if (j == px[u] - 1) return px[u - 1] == j ? u - 1 : -1;
        if (j == px[u] + 1) return px[u + 1] == j ? u + 1 : -1;
        size_t &ptr = j < px[u] ? up : down;
        while (ptr < (size_t)n && px[ptr] < j) ptr++;
        return ptr < (size_t)n && px[ptr] == j ? (int)ptr : -1;
    };
    /* a neighbour that is no unknown points at index n, whose values stay zero: subtracting
     * +0 changes no sum, so the products need no branch and are what the plain loop gave */
    const size_t padded = ((size_t)n + 1) * k;
    mvec<int> nb(4 * (size_t)n);
    mvec<float> diag(n), b(padded, 0.f), x(padded, 0.f), r(padded, 0.f), p(padded, 0.f), q(padded, 0.f);
    for (int u = 0; u < n; u++) {
        int i = px[u], X = i % W, Y = i / W;
        int cand[4] = {X > 0 ? i - 1 : -1, X < W - 1 ? i + 1 : -1, Y > 0 ? i - W : -1, Y < H - 1 ? i + W : -1};
        int d = 0;
        for (int e = 0; e < 4; e++) {
            nb[4 * u + e] = n;
            if (cand[e] < 0 || mask[cand[e]] == 2) continue;
            d++;
            if (mask[cand[e]] == 1) {
                int j = id(u, cand[e]);
                nb[4 * u + e] = j >= 0 ? j : n;
            } else {
                for (int c = 0; c < k; c++) b[(size_t)u * k + c] += val[(size_t)cand[e] * k + c];
            }
        }
        diag[u] = (float)std::max(d, 1);
        for (int c = 0; c < k; c++) x[(size_t)u * k + c] = val[(size_t)i * k + c];
    }
    mvec<float> inv_diag(n);
    for (int u = 0; u < n; u++) inv_diag[u] = 1.f / diag[u];
    /* the four channels of a pixel side by side: each operation is the plain loop's, per
     * channel, in the same order (dot products in double, accumulated pixel after pixel) */
    /* the preconditioned residual z = r / diag is not kept: recomputed where p takes it */
    float *const X_ = x.data(), *const R = r.data(), *const P = p.data(), *const Q = q.data();
    const float *const B = b.data();
    const int *const NB = nb.data();
    /* out = A v (v's padding zero), with v.out per channel when dotv is given */
    auto apply = [&](const float *v, float *out, double *dotv) {
        Dot4 dot;
        for (int u = 0; u < n; u++) {
            const int *e = NB + 4 * (size_t)u;
            const F4 sum = splat4(diag[u]) * load4(v + 4 * (size_t)u) - load4(v + 4 * (size_t)e[0]) - load4(v + 4 * (size_t)e[1]) -
                           load4(v + 4 * (size_t)e[2]) - load4(v + 4 * (size_t)e[3]);
            store4(out + 4 * (size_t)u, sum);
            if (dotv) dot.add(load4(v + 4 * (size_t)u), sum);
        }
        if (dotv) dot.get(dotv);
    };
    apply(X_, Q, nullptr);
    double rz[4] = {0, 0, 0, 0}, bn[4] = {0, 0, 0, 0}, rr[4] = {0, 0, 0, 0};
    {
        Dot4 drz, drr, dbn;
        for (int u = 0; u < n; u++) {
            const size_t i = 4 * (size_t)u;
            const F4 rv = load4(B + i) - load4(Q + i), zv = rv * splat4(inv_diag[u]);
            store4(R + i, rv);
            store4(P + i, zv);
            drz.add(rv, zv);
            drr.add(rv, rv);
            dbn.add(load4(B + i), load4(B + i));
        }
        drz.get(rz);
        drr.get(rr);
        dbn.get(bn);
    }
    int max_it = depth == 0 ? 400 : 200;
    for (int it = 0; it < max_it; it++) {
        bool done = true;
        for (int c = 0; c < k; c++)
            if (rr[c] > 1e-8 * std::max(bn[c], 1.0)) done = false;
        if (done) break;
        double pq[4] = {0, 0, 0, 0};
        apply(P, Q, pq);
        float al[4];
        for (int c = 0; c < k; c++) al[c] = (float)(pq[c] != 0 ? rz[c] / pq[c] : 0);
        double rz2[4] = {0, 0, 0, 0};
        {
            const F4 alv = load4(al);
            Dot4 drz, drr;
            for (int u = 0; u < n; u++) {
                const size_t i = 4 * (size_t)u;
                store4(X_ + i, load4(X_ + i) + alv * load4(P + i));
                const F4 rv = load4(R + i) - alv * load4(Q + i), zv = rv * splat4(inv_diag[u]);
                store4(R + i, rv);
                drz.add(rv, zv);
                drr.add(rv, rv);
            }
            drz.get(rz2);
            drr.get(rr);
        }
        float be[4];
        for (int c = 0; c < k; c++) be[c] = (float)(rz[c] != 0 ? rz2[c] / rz[c] : 0);
        const F4 bev = load4(be);
        for (int u = 0; u < n; u++) {
            const size_t i = 4 * (size_t)u;
            store4(P + i, load4(R + i) * splat4(inv_diag[u]) + bev * load4(P + i));
        }
        for (int c = 0; c < k; c++) rz[c] = rz2[c];
    }
    for (int u = 0; u < n; u++)
        for (int c = 0; c < k; c++) val[(size_t)px[u] * k + c] = x[(size_t)u * k + c];
}


} /* namespace */
/* ============================================================================================
 * [SECTION] TRACING
 * Job: turn an image channel into outlines (the iso-contour of a threshold, by marching
 * squares), simplify them without changing how they nest, and pair and align the outlines of
 * two images so that their arc-length correspondence twists least.
 * Invariants: traced outlines are simple and pairwise disjoint, before and after
 * simplification (every shortcut is checked exactly against the outlines as they are at that
 * moment); an outer outline has positive signed area, a hole negative; everything runs in one
 * fixed order, so the same image gives the same outlines.
 * ========================================================================================== */

namespace {

/* The channel as (w + 2) x (h + 2) samples with a border of zeros, which is always outside,
 * so every contour closes: sample (i, j) is the centre of pixel (i - 1, j - 1), at
 * (i - 0.5, j - 0.5). Read straight from the image, a row of inside flags (1 where a sample
 * reaches the threshold) at a time: two rows are all the scan keeps. */
struct TraceSource {
    const unsigned char *data;
    int stride, ch, w, h; /* w, h: samples per row and rows, the image's size + 2 */
    unsigned char flip;   /* 255 to invert */
    int threshold;

    int value(int i, int j) const {
        if (i <= 0 || j <= 0 || i >= w - 1 || j >= h - 1) return 0;
        return data[(size_t)(j - 1) * stride + (size_t)(i - 1) * ch] ^ flip;
    }
    void inside_row(int j, unsigned char *out) const {
        std::memset(out, 0, (size_t)w);
        if (j <= 0 || j >= h - 1) return;
        const unsigned char *row = data + (size_t)(j - 1) * stride;
        const int n = w - 2, c = ch, t = threshold;
        const unsigned char f = flip;
        for (int x = 0; x < n; x++) out[x + 1] = (unsigned char)((row[(size_t)x * c] ^ f) >= t);
    }
};

/* One cell's contour pieces: up to two segments, each from one cell edge to another (edges 0
 * top, 1 right, 2 bottom, 3 left; corners 0 top-left, 1 top-right, 2 bottom-right, 3
 * bottom-left), oriented so that the inside lies on the left (cross(direction, inside) > 0 in
 * pixel coordinates), which makes outer outlines come out with positive signed area and holes
 * with negative. Saddles (cases 5 and 10) join their two inside corners when the cell's mean
 * reaches the threshold (index [1]), else keep them apart (index [0]). Made per call from the
 * cell's geometry, 32 entries. */
struct MsCase {
    int n;
    int from[2], to[2];
};

void ms_table(MsCase table[16][2]) {
    static const double cx[4] = {0, 1, 1, 0}, cy[4] = {0, 0, 1, 1};     /* corners */
    static const double ex[4] = {0.5, 1, 0.5, 0}, ey[4] = {0, 0.5, 1, 0.5}; /* edge midpoints */
    static const int ea[4] = {0, 1, 2, 3}, eb[4] = {1, 2, 3, 0};         /* corners of each edge */
    /* orients edge pair (e1, e2) with corner c on the left when c is inside, on the right if not */
    auto put = [&](MsCase &m, int e1, int e2, int c, bool c_inside) {
        double d = (ex[e2] - ex[e1]) * (cy[c] - ey[e1]) - (ey[e2] - ey[e1]) * (cx[c] - ex[e1]);
        if ((d > 0) != c_inside) std::swap(e1, e2);
        m.from[m.n] = e1;
        m.to[m.n] = e2;
        m.n++;
    };
    for (int cs = 0; cs < 16; cs++)
        for (int joined = 0; joined < 2; joined++) {
            MsCase &m = table[cs][joined];
            m.n = 0;
            auto in = [cs](int c) { return ((cs >> c) & 1) != 0; };
            if (cs == 5 || cs == 10) {
                /* cut off each corner of the kind that stays apart */
                bool cut_inside = !joined;
                for (int c = 0; c < 4; c++)
                    if (in(c) == cut_inside) put(m, (c + 3) % 4, c, c, in(c)); /* edges (c-1) and c meet at corner c */
                continue;
            }
            int e[2], k = 0;
            for (int q = 0; q < 4; q++)
                if (in(ea[q]) != in(eb[q])) e[k++] = q;
            if (k != 2) continue;
            int c = 0;
            while (!in(c)) c++;
            put(m, e[0], e[1], c, true);
        }
}

/* Marching squares over the grid: every edge between two samples of which exactly one is
 * inside has one crossing, where the linear interpolation of the two values meets the level
 * threshold - 0.5 (never at a sample: the values are integers); next[] links each crossing to
 * the one its contour goes to. Crossing ids are given in scan order, rows top to bottom, the
 * ids of a row's horizontal edges and of a cell row's vertical edges kept in rolling arrays. */
struct MsContours {
    mvec<Vec2> at;
    mvec<int> next;
};

void ms_crossings(const TraceSource &g, MsContours &out) {
    MsCase table[16][2];
    ms_table(table);
    const double level = g.threshold - 0.5;
    const int W = g.w, H = g.h;
    mvec<int> top(W, -1), bot(W, -1), vert(W, -1);
    mvec<unsigned char> rows(2 * (size_t)W + 8, 0);
    unsigned char *r0 = &rows[0], *r1 = &rows[(size_t)W];
    auto cross_at = [&](int i0, int j0, int i1, int j1) {
        double a = g.value(i0, j0), b = g.value(i1, j1);
        double t = (level - a) / (b - a);
        out.at.push_back({i0 - 0.5 + t * (i1 - i0), j0 - 0.5 + t * (j1 - j0)});
        out.next.push_back(-1);
        return (int)out.at.size() - 1;
    };
    g.inside_row(0, r1);
    for (int j = 0; j + 1 < H; j++) {
        std::swap(r0, r1);
        g.inside_row(j + 1, r1);
        std::fill(bot.begin(), bot.end(), -1);
        std::fill(vert.begin(), vert.end(), -1);
        for (int i = 0; i + 1 < W; i++) {
            /* skip eight uniform cells at a time: samples i .. i + 8 of both rows all equal */
            while (i + 9 < W) {
                uint64_t a, b, c;
                std::memcpy(&a, r0 + i, 8);
                std::memcpy(&b, r1 + i, 8);
                std::memcpy(&c, r0 + i + 1, 8);
                if ((a ^ b) | (a ^ c) || r1[i + 8] != r0[i + 8]) break;
                i += 8;
            }
            int cs = r0[i] | r0[i + 1] << 1 | r1[i + 1] << 2 | r1[i] << 3;
            if (cs == 0 || cs == 15) continue;
            int joined = 0;
            if (cs == 5 || cs == 10) {
                int sum = g.value(i, j) + g.value(i + 1, j) + g.value(i, j + 1) + g.value(i + 1, j + 1);
                joined = sum >= 4 * level;
            }
            const MsCase &m = table[cs][joined];
            auto edge = [&](int e) {
                switch (e) {
                case 0: return top[i] >= 0 ? top[i] : (top[i] = cross_at(i, j, i + 1, j));
                case 1: return vert[i + 1] >= 0 ? vert[i + 1] : (vert[i + 1] = cross_at(i + 1, j, i + 1, j + 1));
                case 2: return bot[i] >= 0 ? bot[i] : (bot[i] = cross_at(i, j + 1, i + 1, j + 1));
                default: return vert[i] >= 0 ? vert[i] : (vert[i] = cross_at(i, j, i, j + 1));
                }
            };
            for (int k = 0; k < m.n; k++) {
                int from = edge(m.from[k]), to = edge(m.to[k]);
                out.next[from] = to;
            }
        }
        top.swap(bot);
    }
}

/* The closed contours as polygons, each started at its lowest crossing id (the first met in
 * scan order). */
void ms_polygons(const MsContours &c, mvec<mvec<Vec2>> &polys) {
    const int n = (int)c.at.size();
    mvec<char> seen(n, 0);
    for (int s = 0; s < n; s++) {
        if (seen[s]) continue;
        mvec<Vec2> p;
        for (int k = s, steps = 0; k >= 0 && !seen[k] && steps <= n; k = c.next[k], steps++) {
            seen[k] = 1;
            p.push_back(c.at[k]);
        }
        if (p.size() >= 3) polys.push_back(std::move(p));
    }
}

/* Topology-preserving Douglas-Peucker (after Saalfeld 1999). The outlines start simple and
 * pairwise disjoint. A shortcut from vertex i to vertex j of one outline replaces the chain
 * between them; it is taken only when every chain vertex lies within the tolerance of it, the
 * chain does not properly cross it, and no other live vertex (of any outline, this one's
 * included) lies inside or on the sliver polygon chain + shortcut (exact orientation tests).
 * Then nothing can cross the shortcut: a segment that did would have an end inside the sliver,
 * or cross the chain, which the arrangement before did not. Since the sliver lies within the
 * tolerance band of the shortcut, the vertices to test come from the grid cells along that
 * band. Outlines are simplified one after another against the current state, so the invariant
 * holds after each step. */
struct Simplifier {
    double tol;
    mvec<mvec<Vec2>> *polys;
    mvec<int> first;            /* polys' first global vertex index */
    mvec<char> alive;
    double x0, y0, cell;
    int gw, gh;
    mvec<int> cell_start, cell_items;

    Vec2 vert(int g) const {
        int o = (int)(std::upper_bound(first.begin(), first.end(), g) - first.begin()) - 1;
        return (*polys)[o][g - first[o]];
    }

    void build_grid() {
        const mvec<mvec<Vec2>> &P = *polys;
        first.resize(P.size() + 1);
        int total = 0;
        double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
        for (size_t o = 0; o < P.size(); o++) {
            first[o] = total;
            total += (int)P[o].size();
            for (Vec2 q : P[o]) {
                minx = std::min(minx, q.x); maxx = std::max(maxx, q.x);
                miny = std::min(miny, q.y); maxy = std::max(maxy, q.y);
            }
        }
        first[P.size()] = total;
        alive.assign(total, 1);
        double ext = std::max(maxx - minx, maxy - miny) + 1;
        cell = std::max(std::max(2 * tol, 1.0), ext / std::max(1.0, std::sqrt((double)total)));
        x0 = minx - cell;
        y0 = miny - cell;
        gw = (int)((maxx - x0) / cell) + 2;
        gh = (int)((maxy - y0) / cell) + 2;
        cell_start.assign((size_t)gw * gh + 1, 0);
        auto cell_of = [&](Vec2 q) { return (size_t)((int)((q.y - y0) / cell) * gw + (int)((q.x - x0) / cell)); };
        for (size_t o = 0; o < P.size(); o++)
            for (Vec2 q : P[o]) cell_start[cell_of(q) + 1]++;
        for (size_t c = 0; c + 1 < cell_start.size(); c++) cell_start[c + 1] += cell_start[c];
        cell_items.resize(total);
        mvec<int> fill(cell_start.begin(), cell_start.end() - 1);
        for (size_t o = 0; o < P.size(); o++)
            for (size_t k = 0; k < P[o].size(); k++) cell_items[fill[cell_of(P[o][k])]++] = first[o] + (int)k;
    }

    /* vertex q inside or on the polygon p[i..j] (cyclic indices of outline p) closed by the
     * shortcut: exact even-odd test */
    static bool in_sliver(const mvec<Vec2> &p, int i, int j, Vec2 q) {
        const int n = (int)p.size();
        bool in = false;
        for (int k = i;; k = (k + 1) % n) {
            Vec2 a = p[k], b = p[k == j ? i : (k + 1) % n];
            int o = orient(a, b, q);
            if (o == 0 && std::min(a.x, b.x) <= q.x && q.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= q.y &&
                q.y <= std::max(a.y, b.y))
                return true;
            if ((a.y > q.y) != (b.y > q.y)) {
                if (b.y > a.y ? o > 0 : o < 0) in = !in;
            }
            if (k == j) break;
        }
        return in;
    }

    bool shortcut_ok(int o, int i, int j) const {
        const mvec<Vec2> &p = (*polys)[o];
        const int n = (int)p.size();
        Vec2 a = p[i], b = p[j];
        for (int k = i; k != j; k = (k + 1) % n)
            if (seg_intersect(a, b, p[k], p[(k + 1) % n]) == 1) return false;
        /* live vertices within the band: cell rows over the band, per row the x range of the
         * segment within the row's y range widened by the tolerance */
        const double t = tol * (1 + 1e-9) + 1e-12 * (std::fabs(a.x) + std::fabs(a.y) + 1);
        int r0 = std::max(0, (int)((std::min(a.y, b.y) - t - y0) / cell));
        int r1 = std::min(gh - 1, (int)((std::max(a.y, b.y) + t - y0) / cell));
        const int gi = first[o] + i, gj = first[o] + j, n0 = first[o];
        auto in_chain = [&](int g) {
            if (g < n0 || g >= n0 + n) return false;
            int k = g - n0;
            return i < j ? (k >= i && k <= j) : (k >= i || k <= j);
        };
        for (int r = r0; r <= r1; r++) {
            double ya = y0 + r * cell - t, yb = y0 + (r + 1) * cell + t;
            double xa, xb;
            if (a.y == b.y) {
                xa = std::min(a.x, b.x);
                xb = std::max(a.x, b.x);
            } else {
                double ta = (ya - a.y) / (b.y - a.y), tb = (yb - a.y) / (b.y - a.y);
                if (ta > tb) std::swap(ta, tb);
                ta = std::max(0.0, ta);
                tb = std::min(1.0, tb);
                if (ta > tb) continue;
                xa = a.x + ta * (b.x - a.x);
                xb = a.x + tb * (b.x - a.x);
                if (xa > xb) std::swap(xa, xb);
            }
            int c0 = std::max(0, (int)((xa - t - x0) / cell)), c1 = std::min(gw - 1, (int)((xb + t - x0) / cell));
            for (int c = c0; c <= c1; c++) {
                size_t cc = (size_t)r * gw + c;
                for (int s = cell_start[cc]; s < cell_start[cc + 1]; s++) {
                    int g = cell_items[s];
                    if (!alive[g] || g == gi || g == gj || in_chain(g)) continue;
                    if (in_sliver(p, i, j, vert(g))) return false;
                }
            }
        }
        return true;
    }

    /* Distance from q to segment ab (for the tolerance; decisions on topology are exact). */
    static double seg_dist(Vec2 q, Vec2 a, Vec2 b) {
        Vec2 d = b - a;
        double l2 = dot(d, d), u = l2 > 0 ? dot(q - a, d) / l2 : 0;
        u = std::max(0.0, std::min(1.0, u));
        return norm(q - lerp(a, b, u));
    }

    /* Simplifies the chain i..j (cyclic, j != i) of outline o; `force` splits it once whatever
     * the tolerance (so a closed outline keeps at least three vertices). Explicit stack. */
    void chain(int o, int i, int j, bool force) {
        const mvec<Vec2> &p = (*polys)[o];
        const int n = (int)p.size();
        struct Job {
            int i, j;
            bool force;
        };
        mvec<Job> stack;
        stack.push_back({i, j, force});
        while (!stack.empty()) {
            Job jb = stack.back();
            stack.pop_back();
            int len = (jb.j - jb.i + n) % n;
            if (len < 2) continue;
            double far = -1;
            int kf = -1;
            for (int k = (jb.i + 1) % n; k != jb.j; k = (k + 1) % n) {
                double d = seg_dist(p[k], p[jb.i], p[jb.j]);
                if (d > far) { far = d; kf = k; }
            }
            if (!jb.force && far <= tol && shortcut_ok(o, jb.i, jb.j)) {
                for (int k = (jb.i + 1) % n; k != jb.j; k = (k + 1) % n) alive[first[o] + k] = 0;
                continue;
            }
            stack.push_back({kf, jb.j, false});
            stack.push_back({jb.i, kf, false});
        }
    }

    void run() {
        build_grid();
        mvec<mvec<Vec2>> &P = *polys;
        for (size_t o = 0; o < P.size(); o++) {
            const mvec<Vec2> &p = P[o];
            const int n = (int)p.size();
            int far = 1;
            double best = -1;
            for (int k = 1; k < n; k++) {
                Vec2 d = p[k] - p[0];
                double d2 = dot(d, d);
                if (d2 > best) { best = d2; far = k; }
            }
            chain((int)o, 0, far, true);
            chain((int)o, far, 0, true);
        }
        for (size_t o = 0; o < P.size(); o++) {
            mvec<Vec2> q;
            for (size_t k = 0; k < P[o].size(); k++)
                if (alive[first[o] + (int)k]) q.push_back(P[o][k]);
            P[o].swap(q);
        }
    }
};

/* What morph_trace computes before it touches the shape. */
struct TraceResult {
    mvec<mvec<Vec2>> polys;
    mvec<morph_kind> kind;
    int dropped = 0, traced_points = 0;
};

void trace_outlines(const morph_image &im, int stride, int channel, int threshold, bool invert, double tol,
                    double min_area, TraceResult &R) {
    mvec<mvec<Vec2>> all;
    {
        TraceSource g = {im.data + channel, stride, im.channels, im.width + 2, im.height + 2,
                         (unsigned char)(invert ? 255 : 0), threshold};
        MsContours c;
        ms_crossings(g, c);
        ms_polygons(c, all);
    }
    for (mvec<Vec2> &p : all) {
        double a = signed_area(p);
        if (std::fabs(a) < min_area) {
            R.dropped++;
            continue;
        }
        R.traced_points += (int)p.size();
        R.kind.push_back(a > 0 ? MORPH_BOUNDARY : MORPH_HOLE);
        R.polys.push_back(std::move(p));
    }
    if (tol >= 0 && !R.polys.empty()) {
        Simplifier s;
        s.tol = tol;
        s.polys = &R.polys;
        s.run();
    }
}

/* ---- pairing and alignment ---------------------------------------------------------------- */

/* One side's outline as the pairing sees it: the points in positive orientation (first point
 * kept), arc lengths, area, area centroid, and where it sits in the nesting. */
struct PairOutline {
    int index;        /* in the caller's shape */
    morph_kind kind;
    mvec<Vec2> p;
    mvec<double> cum; /* cum[k] = arc length from p[0] to p[k]; cum[n] = perimeter */
    double area = 0;
    Vec2 centroid = {0, 0};
    int parent = -1, depth = 0;
    mvec<int> children;
};

void pair_outline_setup(PairOutline &o) {
    if (signed_area(o.p) < 0) std::reverse(o.p.begin() + 1, o.p.end());
    const size_t n = o.p.size();
    o.cum.assign(n + 1, 0);
    double a = 0, cx = 0, cy = 0;
    Vec2 base = o.p[0];
    for (size_t k = 0; k < n; k++) {
        Vec2 u = o.p[k] - base, v = o.p[(k + 1) % n] - base;
        double c = cross(u, v);
        a += c;
        cx += (u.x + v.x) * c;
        cy += (u.y + v.y) * c;
        o.cum[k + 1] = o.cum[k] + norm(o.p[(k + 1) % n] - o.p[k]);
    }
    o.area = 0.5 * a;
    o.centroid = a != 0 ? Vec2{base.x + cx / (3 * a), base.y + cy / (3 * a)} : base;
}

/* M points at arc-length fractions (offset + i) / M of the perimeter, i = 0..M-1, minus
 * `centre`; offset in sample units, any real. */
void sample_closed(const PairOutline &o, double offset, int M, Vec2 centre, mvec<Vec2> &out) {
    out.resize(M);
    const double L = o.cum.back();
    const int n = (int)o.p.size();
    double f0 = offset / M;
    f0 -= std::floor(f0);
    size_t seg = std::upper_bound(o.cum.begin(), o.cum.end(), f0 * L) - o.cum.begin() - 1;
    for (int i = 0; i < M; i++) {
        double f = f0 + (double)i / M;
        if (f >= 1) f -= 1;
        double s = f * L;
        if (i > 0 && s < o.cum[seg]) seg = 0; /* wrapped */
        while (seg + 1 < (size_t)n && o.cum[seg + 1] <= s) seg++;
        double len = o.cum[seg + 1] - o.cum[seg];
        double u = len > 0 ? (s - o.cum[seg]) / len : 0;
        out[i] = lerp(o.p[seg], o.p[(seg + 1) % n], u) - centre;
    }
}

/* A similarity w = a z + b as a complex a (a_re, a_im) about centres cz -> cw. */
struct Similarity {
    double re = 1, im = 0;
    Vec2 cz = {0, 0}, cw = {0, 0};
    Vec2 apply(Vec2 z) const {
        Vec2 d = z - cz;
        return {cw.x + re * d.x - im * d.y, cw.y + im * d.x + re * d.y};
    }
};

/* Residual of matching samples z (fixed) against the target sampled from `offset`: with
 * `free`, after the best similarity about the two centroids (sum |w|^2 - |sum conj(z) w|^2 /
 * sum |z|^2), else of z as given (the component similarity's prediction of the source). */
struct AlignProblem {
    const PairOutline *dst;
    bool free;
    int M;
    mvec<Vec2> z, w;
    double zz = 0;

    double residual(double offset, double *are = nullptr, double *aim = nullptr) {
        sample_closed(*dst, offset, M, free ? dst->centroid : Vec2{0, 0}, w);
        if (free) {
            double cre = 0, cim = 0, ww = 0;
            for (int i = 0; i < M; i++) {
                cre += z[i].x * w[i].x + z[i].y * w[i].y;
                cim += z[i].x * w[i].y - z[i].y * w[i].x;
                ww += dot(w[i], w[i]);
            }
            if (are) *are = zz > 0 ? cre / zz : 1;
            if (aim) *aim = zz > 0 ? cim / zz : 0;
            return ww - (zz > 0 ? (cre * cre + cim * cim) / zz : 0);
        }
        double r = 0;
        for (int i = 0; i < M; i++) {
            Vec2 d = z[i] - w[i];
            r += dot(d, d);
        }
        return r;
    }
};

/* The target's start offset (in units of 1/M of its perimeter) that twists the arc-length
 * correspondence least: every integer shift of M samples (O(M^2), M up to 256), then a golden
 * section search over the two sample steps around the best. For a root pair the similarity is
 * free (the cyclic shift maximising |sum conj(z_i) w_i+k| about the centroids); for an outline
 * inside another it is the root's, so a round hole follows its sprite's rotation. Ties (within
 * 1e-9 of the residuals' scale) keep the smaller shift. */
double align_offset(const PairOutline &s, const PairOutline &d, bool free, Similarity &sim, int M) {
    AlignProblem P;
    P.dst = &d;
    P.free = free;
    P.M = M;
    mvec<Vec2> zs;
    sample_closed(s, 0, M, free ? s.centroid : Vec2{0, 0}, zs);
    P.z = zs;
    if (!free)
        for (int i = 0; i < M; i++) P.z[i] = sim.apply(zs[i]);
    for (Vec2 q : P.z) P.zz += dot(q, q);
    /* all integer shifts from one base sampling */
    mvec<Vec2> wb;
    sample_closed(d, 0, M, free ? d.centroid : Vec2{0, 0}, wb);
    double wwb = 0;
    for (Vec2 q : wb) wwb += dot(q, q);
    /* residuals this close are ties (a symmetric outline: a square onto itself turned a quarter
     * fits as well as unturned), and a tie keeps the smaller shift */
    const double tie = 1e-9 * (P.zz + wwb);
    int best = 0;
    double best_r = std::numeric_limits<double>::infinity();
    for (int k = 0; k < M; k++) {
        double cre = 0, cim = 0;
        for (int i = 0, m = k; i < M; i++, m = m + 1 == M ? 0 : m + 1) {
            cre += P.z[i].x * wb[m].x + P.z[i].y * wb[m].y;
            cim += P.z[i].x * wb[m].y - P.z[i].y * wb[m].x;
        }
        double r = free ? wwb - (P.zz > 0 ? (cre * cre + cim * cim) / P.zz : 0) : wwb + P.zz - 2 * cre;
        if (r < best_r - tie) {
            best_r = r;
            best = k;
        }
    }
    double lo = best - 1.0, hi = best + 1.0;
    const double g = 0.6180339887498949;
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
    double f1 = P.residual(x1), f2 = P.residual(x2);
    for (int it = 0; it < 40; it++) {
        if (f1 <= f2) {
            hi = x2; x2 = x1; f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = P.residual(x1);
        } else {
            lo = x1; x1 = x2; f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = P.residual(x2);
        }
    }
    double off = 0.5 * (lo + hi);
    if (P.residual(best) <= P.residual(off) + tie) off = best;
    if (free) {
        double are = 1, aim = 0;
        P.residual(off, &are, &aim);
        sim.re = are;
        sim.im = aim;
        sim.cz = s.centroid;
        sim.cw = d.centroid;
    }
    return off;
}

/* A polygon's edges bucketed by rows of y, for point-in-polygon tests against a big outline:
 * the edges a horizontal ray at y can meet are those of y's bucket. */
struct EdgeRows {
    double y0 = 0, h = 1;
    mvec<int> start, items;

    void build(const mvec<Vec2> &p) {
        const int n = (int)p.size();
        double lo = 1e300, hi = -1e300;
        for (Vec2 q : p) { lo = std::min(lo, q.y); hi = std::max(hi, q.y); }
        const int nb = std::max(1, n / 4);
        y0 = lo;
        h = hi > lo ? (hi - lo) / nb : 1;
        start.assign(nb + 2, 0);
        auto range = [&](int k, int &b0, int &b1) {
            double a = p[k].y, b = p[(k + 1) % n].y;
            b0 = std::min(nb - 1, std::max(0, (int)((std::min(a, b) - y0) / h)));
            b1 = std::min(nb - 1, std::max(0, (int)((std::max(a, b) - y0) / h)));
        };
        for (int k = 0; k < n; k++) {
            int b0, b1;
            range(k, b0, b1);
            for (int b = b0; b <= b1; b++) start[b + 1]++;
        }
        for (int b = 0; b <= nb; b++) start[b + 1] += start[b];
        items.resize(start[nb]);
        mvec<int> fill(start.begin(), start.end() - 1);
        for (int k = 0; k < n; k++) {
            int b0, b1;
            range(k, b0, b1);
            for (int b = b0; b <= b1; b++) items[fill[b]++] = k;
        }
    }

    /* point_in_poly over the bucket's edges: 1 inside, 0 outside, 2 on the outline */
    int test(const mvec<Vec2> &p, Vec2 q) const {
        const int nb = (int)start.size() - 2, n = (int)p.size();
        if (q.y < y0 || nb < 0) return 0;
        int b = (int)((q.y - y0) / h);
        if (b > nb) return 0;
        b = std::min(b, nb - 1);
        bool in = false;
        for (int s = start[b]; s < start[b + 1]; s++) {
            Vec2 a = p[items[s]], c = p[(items[s] + 1) % n];
            int o = orient(a, c, q);
            if (o == 0 && std::min(a.x, c.x) <= q.x && q.x <= std::max(a.x, c.x) && std::min(a.y, c.y) <= q.y &&
                q.y <= std::max(a.y, c.y))
                return 2;
            if ((a.y > q.y) != (c.y > q.y)) {
                if (c.y > a.y ? o > 0 : o < 0) in = !in;
            }
        }
        return in ? 1 : 0;
    }
};

/* The nesting of one side's outlines: each one's parent is the smallest outline containing its
 * first point (exact test; big outlines through an EdgeRows index), found among the larger ones. Kinds must follow the depth: an
 * outline at even depth is a boundary, at odd depth a hole; else a message naming it. */
bool pair_nesting(mvec<PairOutline> &O, const char *side, morph_diagnostic *diag, morph_status *st) {
    const int n = (int)O.size();
    mvec<int> order(n);
    for (int i = 0; i < n; i++) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) {
        return O[a].area > O[b].area || (O[a].area == O[b].area && a < b);
    });
    mvec<double> bx0(n), by0(n), bx1(n), by1(n);
    for (int i = 0; i < n; i++) {
        bx0[i] = by0[i] = 1e300;
        bx1[i] = by1[i] = -1e300;
        for (Vec2 q : O[i].p) {
            bx0[i] = std::min(bx0[i], q.x); bx1[i] = std::max(bx1[i], q.x);
            by0[i] = std::min(by0[i], q.y); by1[i] = std::max(by1[i], q.y);
        }
    }
    mvec<EdgeRows> rows(n);
    mvec<char> indexed(n, 0);
    for (int r = 0; r < n; r++) {
        int i = order[r];
        Vec2 q = O[i].p[0];
        for (int s = r - 1; s >= 0; s--) {
            int j = order[s];
            if (q.x < bx0[j] || q.x > bx1[j] || q.y < by0[j] || q.y > by1[j]) continue;
            if (O[j].p.size() > 64 && !indexed[j]) {
                rows[j].build(O[j].p);
                indexed[j] = 1;
            }
            if ((indexed[j] ? rows[j].test(O[j].p, q) : point_in_poly(O[j].p, q)) == 1) {
                O[i].parent = j;
                O[i].depth = O[j].depth + 1;
                break;
            }
        }
        if (O[i].parent >= 0) O[O[i].parent].children.push_back(i);
    }
    for (int i = 0; i < n; i++) std::sort(O[i].children.begin(), O[i].children.end());
    for (int i = 0; i < n; i++) {
        bool hole = O[i].depth % 2 != 0;
        if ((O[i].kind == MORPH_HOLE) == hole) continue;
        if (diag) {
            diag->constraint = O[i].index;
            diag->side = side[0] == 's' ? MORPH_SRC : MORPH_DST;
            diag->x = O[i].p[0].x;
            diag->y = O[i].p[0].y;
        }
        if (O[i].kind == MORPH_HOLE) {
            *st = MORPH_ERR_HOLE_OUTSIDE;
            diag_set(diag, *st, "morph_pair_outlines: %s outline %d is a hole but lies in no boundary (depth %d)", side,
                     O[i].index, O[i].depth);
        } else {
            *st = MORPH_ERR_INVALID_ARGUMENT;
            diag_set(diag, *st, "morph_pair_outlines: %s outline %d is a boundary directly inside boundary %d", side,
                     O[i].index, O[O[i].parent].index);
        }
        return false;
    }
    return true;
}

/* Greedy matching of two lists of outlines by a cost (smallest first, ties by indices): the
 * pairs, and the first outline of the longer list left without a partner (-1 when none). Past
 * 2^18 candidate pairs the lists are paired in the order of their areas instead, which
 * cost(i, -1) and cost(-1, j) give. */
template <class Cost>
void pair_match(const mvec<int> &a, const mvec<int> &b, Cost cost, mvec<std::pair<int, int>> &pairs, int *left_a,
                int *left_b) {
    struct C {
        double c;
        int i, j;
    };
    mvec<C> all;
    mvec<char> ua(a.size(), 0), ub(b.size(), 0);
    if ((double)a.size() * (double)b.size() > (double)(1 << 18)) {
        /* many outlines (speckle, not sprites): in the order of their area, largest first */
        auto by_area = [](const mvec<int> &v, const mvec<double> &area) {
            mvec<int> o(v.size());
            for (size_t i = 0; i < v.size(); i++) o[i] = (int)i;
            std::sort(o.begin(), o.end(), [&](int x, int y) { return area[x] > area[y] || (area[x] == area[y] && x < y); });
            return o;
        };
        mvec<double> aa(a.size()), ab(b.size());
        for (size_t i = 0; i < a.size(); i++) aa[i] = cost(a[i], -1);
        for (size_t j = 0; j < b.size(); j++) ab[j] = cost(-1, b[j]);
        mvec<int> oa = by_area(a, aa), ob = by_area(b, ab);
        for (size_t k = 0; k < oa.size() && k < ob.size(); k++) all.push_back({0, oa[k], ob[k]});
    } else {
        for (size_t i = 0; i < a.size(); i++)
            for (size_t j = 0; j < b.size(); j++) all.push_back({cost(a[i], b[j]), (int)i, (int)j});
    }
    for (C &c : all)
        if (!(c.c == c.c)) c.c = std::numeric_limits<double>::infinity();
    std::sort(all.begin(), all.end(), [](const C &x, const C &y) {
        return x.c < y.c || (x.c == y.c && (x.i < y.i || (x.i == y.i && x.j < y.j)));
    });
    for (const C &c : all) {
        if (ua[c.i] || ub[c.j]) continue;
        ua[c.i] = ub[c.j] = 1;
        pairs.push_back({a[c.i], b[c.j]});
    }
    std::sort(pairs.begin(), pairs.end());
    *left_a = *left_b = -1;
    for (size_t i = 0; i < a.size(); i++)
        if (!ua[i]) { *left_a = a[i]; break; }
    for (size_t j = 0; j < b.size(); j++)
        if (!ub[j]) { *left_b = b[j]; break; }
}

/* A matched pair of outlines, resampled: n points from each one's aligned start (off, a
 * fraction of the target's perimeter). */
struct PairedOutline {
    morph_kind kind;
    int s, d, n;
    double off;
    mvec<Vec2> src, dst;
};

void pair_resample(const PairOutline &s, const PairOutline &d, PairedOutline &po) {
    sample_closed(s, 0, po.n, {0, 0}, po.src);
    sample_closed(d, po.off * po.n, po.n, {0, 0}, po.dst);
}

/* Even samples cut an outline's corners by up to half their spacing, so two outlines closer
 * than that (a thin wall between a hole and its boundary, a narrow neck) may touch after
 * resampling though their polygons did not. Each side's resampled outlines are checked for a
 * crossing or touch (exactly, as a build checks them); the pairs of one get twice the samples,
 * until none is left, a pair has 16 times its first count or 16 rounds have run (the build then
 * names what still crosses). */
void pair_untangle(const mvec<PairOutline> &S, const mvec<PairOutline> &D, mvec<PairedOutline> &out) {
    mvec<int> first_n(out.size());
    for (size_t k = 0; k < out.size(); k++) first_n[k] = out[k].n;
    for (int round = 0; round < 16; round++) {
        bool changed = false;
        for (int side = 0; side < 2 && !changed; side++) {
            mvec<SegRef> segs;
            mvec<char> closed_of(out.size(), 1);
            mvec<int> count_of(out.size());
            for (size_t c = 0; c < out.size(); c++) {
                const mvec<Vec2> &p = side ? out[c].dst : out[c].src;
                count_of[c] = (int)p.size();
                for (size_t k = 0; k < p.size(); k++) segs.push_back({(int)c, (int)k, p[k], p[(k + 1) % p.size()], -1, -1});
            }
            int i1, i2;
            Vec2 where;
            if (!find_crossing(segs, closed_of, count_of, &i1, &i2, &where)) continue;
            for (int c : {segs[i1].c, segs[i2].c}) {
                PairedOutline &po = out[c];
                if (po.n >= 16 * first_n[c] || po.n > (1 << 19)) continue;
                po.n *= 2;
                pair_resample(S[po.s], D[po.d], po);
                changed = true;
            }
        }
        if (!changed) return;
    }
}

struct PairJob {
    int s, d;        /* outlines (-1, -1: the virtual root of all) */
    Similarity sim;  /* the component root's, once aligned */
};

const char *depth_word(int depth) { return depth % 2 ? "hole" : depth ? "island" : "outline"; }

/* Names an unpaired outline in the diagnostic: its side, index, kind, area and centroid. */
morph_status pair_unpaired(const mvec<PairOutline> &O, int k, int side, const mvec<PairOutline> &other_side,
                           int parent_other, morph_diagnostic *diag) {
    const PairOutline &o = O[k];
    const char *sn = side == MORPH_SRC ? "src" : "dst", *on = side == MORPH_SRC ? "dst" : "src";
    int count_other = 0, count_here = 0;
    if (parent_other >= 0) count_other = (int)other_side[parent_other].children.size();
    else for (const PairOutline &q : other_side) count_other += q.parent < 0;
    if (o.parent >= 0) count_here = (int)O[o.parent].children.size();
    else for (const PairOutline &q : O) count_here += q.parent < 0;
    if (diag) {
        diag->constraint = o.index;
        diag->side = side;
        diag->x = o.centroid.x;
        diag->y = o.centroid.y;
    }
    if (o.parent >= 0)
        diag_set(diag, MORPH_ERR_TOPOLOGY,
                 "%s outline %d (a %s inside %s outline %d, area %.1f px^2 at (%.1f, %.1f)) has no partner in %s: "
                 "there it has %d %s%s where %s has %d",
                 sn, o.index, depth_word(o.depth), sn, O[o.parent].index, o.area, o.centroid.x, o.centroid.y, on,
                 count_other, depth_word(o.depth), count_other == 1 ? "" : "s", sn, count_here);
    else
        diag_set(diag, MORPH_ERR_TOPOLOGY,
                 "%s outline %d (area %.1f px^2 at (%.1f, %.1f)) has no partner in %s: %s has %d outer outline%s, "
                 "%s %d",
                 sn, o.index, o.area, o.centroid.x, o.centroid.y, on, on, count_other, count_other == 1 ? "" : "s", sn,
                 count_here);
    return MORPH_ERR_TOPOLOGY;
}

/* Pairs the outlines of two shapes top-down through their nesting and aligns each pair. Roots
 * are matched by position in the box of all roots and by their share of the roots' area;
 * outlines inside a matched pair by where the component's similarity puts them and by their
 * area against the scaled one. Each pair is then resampled with the same count from the
 * source's first point and the target's aligned start, more densely where that would make
 * outlines touch (pair_untangle). */
morph_status pair_all(mvec<PairOutline> &S, mvec<PairOutline> &D, double spacing, mvec<PairedOutline> &out,
                      morph_diagnostic *diag) {
    mvec<int> roots_s, roots_d;
    for (int i = 0; i < (int)S.size(); i++)
        if (S[i].parent < 0) roots_s.push_back(i);
    for (int i = 0; i < (int)D.size(); i++)
        if (D[i].parent < 0) roots_d.push_back(i);
    auto frame = [](const mvec<PairOutline> &O, const mvec<int> &r, Vec2 &lo, double &ext, double &area) {
        double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
        area = 0;
        for (int i : r) {
            for (Vec2 q : O[i].p) {
                x0 = std::min(x0, q.x); x1 = std::max(x1, q.x);
                y0 = std::min(y0, q.y); y1 = std::max(y1, q.y);
            }
            area += O[i].area;
        }
        lo = {x0, y0};
        ext = std::max(std::max(x1 - x0, y1 - y0), 1e-300);
    };
    Vec2 ls, ld;
    double es, ed, as, ad;
    frame(S, roots_s, ls, es, as);
    frame(D, roots_d, ld, ed, ad);
    auto root_cost = [&](int i, int j) {
        if (i < 0 || j < 0) return i < 0 ? D[j].area : S[i].area;
        Vec2 u = (1 / es) * (S[i].centroid - ls), v = (1 / ed) * (D[j].centroid - ld);
        double r = std::log((D[j].area / ad) / (S[i].area / as));
        return dot(u - v, u - v) + r * r;
    };
    mvec<PairJob> stack;
    {
        mvec<std::pair<int, int>> pairs;
        int la, lb;
        pair_match(roots_s, roots_d, root_cost, pairs, &la, &lb);
        if (la >= 0) return pair_unpaired(S, la, MORPH_SRC, D, -1, diag);
        if (lb >= 0) return pair_unpaired(D, lb, MORPH_DST, S, -1, diag);
        for (size_t k = pairs.size(); k-- > 0;) stack.push_back({pairs[k].first, pairs[k].second, Similarity()});
    }
    while (!stack.empty()) {
        PairJob jb = stack.back();
        stack.pop_back();
        const PairOutline &s = S[jb.s], &d = D[jb.d];
        bool root = s.parent < 0;
        Similarity sim = jb.sim;
        /* as many alignment samples as the outlines have vertices, four times, 32..256 */
        const int M = (int)std::min<size_t>(256, std::max<size_t>(32, 4 * std::max(s.p.size(), d.p.size())));
        double off = align_offset(s, d, root, sim, M);
        PairedOutline po;
        po.kind = s.depth % 2 ? MORPH_HOLE : MORPH_BOUNDARY;
        double L = std::max(s.cum.back(), d.cum.back());
        po.s = jb.s;
        po.d = jb.d;
        po.off = off / M;
        po.n = (int)std::max(8.0, std::min(std::ceil(L / spacing), (double)(1 << 20)));
        pair_resample(s, d, po);
        out.push_back(std::move(po));
        double scale2 = sim.re * sim.re + sim.im * sim.im;
        auto child_cost = [&](int i, int j) {
            if (i < 0 || j < 0) return i < 0 ? D[j].area : S[i].area;
            Vec2 p = sim.apply(S[i].centroid) - D[j].centroid;
            double r = std::log(D[j].area / (scale2 * S[i].area));
            return dot(p, p) / (scale2 * std::fabs(s.area)) + r * r;
        };
        mvec<std::pair<int, int>> pairs;
        int la, lb;
        pair_match(s.children, d.children, child_cost, pairs, &la, &lb);
        if (la >= 0) return pair_unpaired(S, la, MORPH_SRC, D, jb.d, diag);
        if (lb >= 0) return pair_unpaired(D, lb, MORPH_DST, S, jb.s, diag);
        for (size_t k = pairs.size(); k-- > 0;) stack.push_back({pairs[k].first, pairs[k].second, sim});
    }
    pair_untangle(S, D, out);
    return MORPH_OK;
}

} /* namespace */
/* ============================================================================================
 * [SECTION] FILE FORMAT
 * Job: the .morph reader (the constraint file format, version 1)
 *
 * One pass over the text, line by line, without copying it: a token is a run of bytes between
 * white space (space, tab, CR, VT, FF and the comma) that stops at '#'. Blocks are checked as
 * soon as each of their lines is complete so that errors come in the order of the text. Nothing
 * here needs the text to be NUL-terminated, and a NUL byte is just an invalid character.
 * It is built on the public shape functions only, so every binding gets the same reader.
 * ========================================================================================== */

namespace {
namespace morph_parse_detail {

enum { MAX_SAMPLES_ATTR = 4000000, MAX_SIZE = 1 << 30, NAME_SHOW = 24 };

struct Token {
    const char *p;
    size_t n;
    int col; /* 1-based, counted in UTF-8 code points */
};

/* Walks the tokens of one line; the column counter runs along so long lines stay linear. */
struct LineReader {
    const char *p, *end;
    int col;

    static bool is_space(unsigned char c) { return c == ' ' || c == '\t' || c == '\r' || c == ',' || c == '\v' || c == '\f'; }
    static bool is_cont(unsigned char c) { return (c & 0xC0) == 0x80; }

    void advance() {
        if (!is_cont((unsigned char)*p)) ++col;
        ++p;
    }
    bool next(Token &t) {
        while (p < end && is_space((unsigned char)*p)) advance();
        if (p >= end) return false;
        t.p = p;
        /* the column of a byte is one more than the code points before it: a continuation byte
           (possible in a malformed token) shares its lead byte's column, or is column 1 */
        t.col = (is_cont((unsigned char)*p) && col > 0) ? col : col + 1;
        while (p < end && !is_space((unsigned char)*p)) advance();
        t.n = (size_t)(p - t.p);
        return true;
    }
};

static bool tok_is(const Token &t, const char *word) {
    size_t n = std::strlen(word);
    return t.n == n && std::memcmp(t.p, word, n) == 0;
}

/* A printable, bounded copy of a token for messages. */
static void tok_show(const Token &t, char *out, size_t cap) {
    size_t k = 0;
    for (size_t i = 0; i < t.n && k + 4 < cap; ++i) {
        if (i == NAME_SHOW) {
            out[k++] = '.'; out[k++] = '.'; out[k++] = '.';
            break;
        }
        unsigned char c = (unsigned char)t.p[i];
        out[k++] = (c >= 0x20 && c < 0x7F) ? (char)c : '?';
    }
    out[k] = 0;
}

static bool starts_number(const Token &t) {
    unsigned char c = (unsigned char)t.p[0];
    return (c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.';
}

static bool ieq(const char *p, size_t n, const char *word) {
    size_t m = std::strlen(word);
    if (n != m) return false;
    for (size_t i = 0; i < n; ++i) {
        char c = p[i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != word[i]) return false;
    }
    return true;
}

/* Spellings of NaN and infinity that strtod and most writers produce; named in the error rather
   than called "not a number". */
static bool is_nonfinite_word(const Token &t) {
    const char *p = t.p;
    size_t n = t.n;
    if (n > 0 && (*p == '+' || *p == '-')) { ++p; --n; }
    if (n >= 3 && ieq(p, 3, "nan")) return true; /* nan, nan(...) */
    return ieq(p, n, "inf") || ieq(p, n, "infinity");
}

enum NumResult { NUM_OK = 0, NUM_SYNTAX, NUM_NONFINITE, NUM_RANGE };

/* Decimal number: [+-] digits [. digits] [(e|E) [+-] digits], at least one mantissa digit.
   Locale-independent: short numbers take the exact fast path (at most 15 significant digits and
   a power of ten up to 1e22 are both exact doubles, so one operation rounds correctly); others
   are rewritten as "DIGITSe-EXP" (no decimal point, which is the only locale-dependent part)
   and handed to strtod. */
static NumResult parse_number(const Token &t, double *out, mvec<char> &buf) {
    const char *p = t.p, *end = t.p + t.n;
    bool neg = false;
    if (p < end && (*p == '+' || *p == '-')) { neg = (*p == '-'); ++p; }
    const char *int_b = p;
    while (p < end && *p >= '0' && *p <= '9') ++p;
    const char *int_e = p;
    const char *frac_b = p, *frac_e = p;
    if (p < end && *p == '.') {
        ++p;
        frac_b = p;
        while (p < end && *p >= '0' && *p <= '9') ++p;
        frac_e = p;
    }
    if (int_e == int_b && frac_e == frac_b) return is_nonfinite_word(t) ? NUM_NONFINITE : NUM_SYNTAX;
    long long exp10 = 0;
    if (p < end && (*p == 'e' || *p == 'E')) {
        ++p;
        bool eneg = false;
        if (p < end && (*p == '+' || *p == '-')) { eneg = (*p == '-'); ++p; }
        if (p >= end || *p < '0' || *p > '9') return NUM_SYNTAX;
        while (p < end && *p >= '0' && *p <= '9') {
            if (exp10 < 100000000) exp10 = exp10 * 10 + (*p - '0');
            ++p;
        }
        if (eneg) exp10 = -exp10;
    }
    if (p != end) return NUM_SYNTAX;

    /* significant digits, without leading zeros; the decimal exponent absorbs the fraction */
    long long frac_n = (long long)(frac_e - frac_b);
    exp10 -= frac_n;
    const char *digits[2][2] = {{int_b, int_e}, {frac_b, frac_e}};
    unsigned long long mant = 0;
    int nsig = 0;
    bool leading = true;
    for (int part = 0; part < 2; ++part)
        for (const char *q = digits[part][0]; q < digits[part][1]; ++q) {
            if (leading && *q == '0') continue;
            leading = false;
            if (nsig < 19) mant = mant * 10 + (unsigned)(*q - '0');
            ++nsig;
        }
    if (nsig == 0) {
        *out = neg ? -0.0 : 0.0;
        return NUM_OK;
    }
    if (nsig <= 15 && exp10 >= -22 && exp10 <= 22) {
        static const double pow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                         1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
        double v = (double)mant;
        v = exp10 >= 0 ? v * pow10[exp10] : v / pow10[-exp10];
        *out = neg ? -v : v;
        return NUM_OK;
    }
    /* Beyond any double's range whatever the digits say: decide without building a huge string. */
    long long mag = exp10 + nsig; /* value is in [10^(mag-1), 10^mag) */
    if (mag > 400) return NUM_RANGE;
    if (mag < -400) {
        *out = neg ? -0.0 : 0.0;
        return NUM_OK;
    }
    buf.clear();
    if (neg) buf.push_back('-');
    leading = true;
    for (int part = 0; part < 2; ++part)
        for (const char *q = digits[part][0]; q < digits[part][1]; ++q) {
            if (leading && *q == '0') continue;
            leading = false;
            buf.push_back(*q);
        }
    char ebuf[32];
    std::snprintf(ebuf, sizeof ebuf, "e%lld", exp10);
    for (const char *q = ebuf; *q; ++q) buf.push_back(*q);
    buf.push_back(0);
    char *stop = nullptr;
    double v = std::strtod(buf.data(), &stop);
    if (!(v == v) || v == HUGE_VAL || v == -HUGE_VAL) return NUM_RANGE;
    *out = v;
    return NUM_OK;
}

struct Side {
    mvec<double> v;
    int line = 0, col = 0; /* of the src / dst keyword */
    int num_line[4] = {0, 0, 0, 0}, num_col[4] = {0, 0, 0, 0}; /* of the first numbers */
    int points = 0;        /* after the closing-point drop */
};

static const char *const kind_names[] = {"boundary", "hole", "loop", "circle", "stroke", "point"};

static int kind_of(const Token &t) {
    for (int k = 0; k < 6; ++k)
        if (tok_is(t, kind_names[k])) return k;
    return -1;
}

static bool closed_kind(int k) { return k == MORPH_BOUNDARY || k == MORPH_HOLE || k == MORPH_LOOP; }

static void diag_reset(morph_diagnostic *d) {
    if (!d) return;
    std::memset(d, 0, sizeof *d);
    d->status = MORPH_OK;
    d->constraint = d->other_constraint = d->side = d->segment = d->other_segment = d->index = -1;
}

struct Parser {
    const char *text = nullptr;
    size_t len = 0;
    int frame_w = 0, frame_h = 0;
    const morph_allocator *allocator = nullptr;
    morph_diagnostic *diag = nullptr;
    morph_shape *shape[2] = {nullptr, nullptr};
    morph_file_info info{};

    enum State { PRE, HEADERS, EXPECT_SRC, IN_SRC, IN_DST } state = PRE;
    int line = 0;
    int frame_line = 0, frame_col = 0, size_line = 0;
    bool frame_added = false;
    int ncons = 0; /* constraints added so far, frame included */

    /* the current block */
    int kind = -1, kind_line = 0, kind_col = 0;
    morph_constraint_options opts{};
    Side side[2];
    mvec<char> numbuf;

    morph_status fail(int l, int c, int constraint, int sd, const char *what, const char *fmt, ...)
#if defined(__GNUC__)
        __attribute__((format(printf, 7, 8)))
#endif
    {
        if (diag) {
            diag_reset(diag);
            diag->status = MORPH_ERR_PARSE;
            diag->line = l;
            diag->column = c;
            diag->constraint = constraint;
            diag->side = sd;
            int k = std::snprintf(diag->message, sizeof diag->message, "%d:%d: %s: ", l, c, what);
            if (k < 0) k = 0;
            if ((size_t)k < sizeof diag->message) {
                va_list ap;
                va_start(ap, fmt);
                std::vsnprintf(diag->message + k, sizeof diag->message - (size_t)k, fmt, ap);
                va_end(ap);
            }
        }
        return MORPH_ERR_PARSE;
    }

    const char *kname() const { return kind >= 0 ? kind_names[kind] : "?"; }
    static const char *side_name(int s) { return s == 0 ? "src" : "dst"; }

    morph_status add_frame() {
        if (!info.frame || frame_added) return MORPH_OK;
        int w = info.has_size ? info.width : frame_w;
        int h = info.has_size ? info.height : frame_h;
        if (w <= 0 || h <= 0)
            return fail(frame_line, frame_col, -1, -1, "frame",
                        "the image size is unknown: add a `size W H` line or give the image size");
        const double rect[8] = {0.0, 0.0, (double)w, 0.0, (double)w, (double)h, 0.0, (double)h};
        morph_constraint_options o{};
        o.tag = 0;
        o.corners = 1; /* a whole-picture morph covers every pixel, corners included */
        for (int s = 0; s < 2; ++s) {
            morph_status st = morph_shape_add(shape[s], MORPH_BOUNDARY, rect, 4, &o, nullptr);
            if (st == MORPH_ERR_OUT_OF_MEMORY) return st;
            if (st != MORPH_OK)
                return fail(frame_line, frame_col, 0, s, "frame", "the rectangle was refused: %s",
                            morph_status_string(st));
        }
        frame_added = true;
        ++ncons;
        return MORPH_OK;
    }

    /* Reads the numbers of a src/dst line (or its continuation) into the side's list. */
    morph_status read_numbers(LineReader &lr, Side &sd, int s) {
        Token t;
        while (lr.next(t)) {
            double v = 0;
            NumResult r = parse_number(t, &v, numbuf);
            if (r != NUM_OK) {
                char shown[40];
                tok_show(t, shown, sizeof shown);
                if (r == NUM_NONFINITE)
                    return fail(line, t.col, ncons, s, kname(), "%s: `%s`: NaN and infinity are not allowed",
                                side_name(s), shown);
                if (r == NUM_RANGE)
                    return fail(line, t.col, ncons, s, kname(), "%s: `%s` is out of the range of a double",
                                side_name(s), shown);
                return fail(line, t.col, ncons, s, kname(), "%s: `%s` is not a number", side_name(s), shown);
            }
            size_t i = sd.v.size();
            if (i < 4) {
                sd.num_line[i] = line;
                sd.num_col[i] = t.col;
            }
            if (i >= (size_t)0x7FFFFFFE)
                return fail(line, t.col, ncons, s, kname(), "%s: too many numbers", side_name(s));
            sd.v.push_back(v);
        }
        return MORPH_OK;
    }

    /* Checks one side once all its numbers are in. */
    morph_status check_side(int s) {
        Side &sd = side[s];
        const char *sn = side_name(s);
        size_t n = sd.v.size();
        if (kind == MORPH_POINT) {
            if (n != 2)
                return fail(sd.line, sd.col, ncons, s, kname(), "%s has %zu number%s, a point needs exactly x y", sn, n,
                            n == 1 ? "" : "s");
            sd.points = 1;
            return MORPH_OK;
        }
        if (kind == MORPH_CIRCLE) {
            if (n != 3 && n != 4)
                return fail(sd.line, sd.col, ncons, s, kname(), "%s has %zu number%s, a circle needs cx cy r [a]", sn,
                            n, n == 1 ? "" : "s");
            if (!(sd.v[2] > 0.0))
                return fail(sd.num_line[2], sd.num_col[2], ncons, s, kname(), "%s radius %g, it must be > 0", sn,
                            sd.v[2]);
            sd.points = 0;
            return MORPH_OK;
        }
        if (n % 2 != 0)
            return fail(sd.line, sd.col, ncons, s, kname(), "%s has %zu numbers, an odd count (x y pairs expected)",
                        sn, n);
        int pts = (int)(n / 2);
        if (closed_kind(kind) && pts >= 2 && sd.v[0] == sd.v[n - 2] && sd.v[1] == sd.v[n - 1]) {
            --pts; /* the repeated closing point */
            sd.v.resize(n - 2);
        }
        int need = closed_kind(kind) ? 3 : 2;
        if (pts < need)
            return fail(sd.line, sd.col, ncons, s, kname(), "%s has %d point%s, a %s needs at least %d", sn, pts,
                        pts == 1 ? "" : "s", kname(), need);
        sd.points = pts;
        return MORPH_OK;
    }

    morph_status finish_block() {
        morph_status st = check_side(1);
        if (st != MORPH_OK) return st;
        if (opts.exact && side[0].points != side[1].points)
            return fail(side[1].line, side[1].col, ncons, 1, kname(),
                        "exact needs equal counts, src has %d point%s and dst has %d", side[0].points,
                        side[0].points == 1 ? "" : "s", side[1].points);
        for (int s = 0; s < 2; ++s) {
            Side &sd = side[s];
            if (kind == MORPH_CIRCLE)
                st = morph_shape_add_circle(shape[s], sd.v[0], sd.v[1], sd.v[2], sd.v.size() > 3 ? sd.v[3] : 0.0,
                                            &opts, nullptr);
            else
                st = morph_shape_add(shape[s], (morph_kind)kind, sd.v.data(), sd.points, &opts, nullptr);
            if (st == MORPH_ERR_OUT_OF_MEMORY) return st;
            if (st != MORPH_OK)
                return fail(sd.line, sd.col, ncons, s, kname(), "%s was refused: %s", side_name(s),
                            morph_status_string(st));
        }
        ++ncons;
        ++info.num_constraints;
        kind = -1;
        return MORPH_OK;
    }

    /* The block of kind line `line` lacks a src or dst line; `found` is what came instead. */
    morph_status missing(const char *which, const Token *found) {
        if (!found)
            return fail(kind_line, kind_col, ncons, -1, kname(), "the block ends without its %s line", which);
        char shown[40];
        tok_show(*found, shown, sizeof shown);
        return fail(line, found->col, ncons, -1, kname(), "expected the block's %s line, found `%s`", which, shown);
    }

    morph_status start_block(int k, const Token &kt, LineReader &lr) {
        kind = k;
        kind_line = line;
        kind_col = kt.col;
        opts = morph_constraint_options{};
        opts.tag = line;
        side[0].v.clear();
        side[1].v.clear();
        bool seen_samples = false;
        Token t;
        while (lr.next(t)) {
            char shown[40];
            tok_show(t, shown, sizeof shown);
            if (tok_is(t, "exact")) {
                if (opts.exact) return fail(line, t.col, ncons, -1, kname(), "`exact` is given twice");
                if (k == MORPH_CIRCLE)
                    return fail(line, t.col, ncons, -1, kname(), "`exact` does not apply to a circle (it has no points)");
                opts.exact = 1;
            } else if (t.n >= 8 && std::memcmp(t.p, "samples=", 8) == 0) {
                if (seen_samples) return fail(line, t.col, ncons, -1, kname(), "`samples=` is given twice");
                seen_samples = true;
                if (k == MORPH_POINT)
                    return fail(line, t.col, ncons, -1, kname(), "`samples=` does not apply to a point");
                if (t.n == 8) return fail(line, t.col, ncons, -1, kname(), "`samples=` needs a count, e.g. samples=24");
                long long v = 0;
                for (size_t i = 8; i < t.n; ++i) {
                    char c = t.p[i];
                    if (c < '0' || c > '9')
                        return fail(line, t.col, ncons, -1, kname(), "`%s`: the count must be a whole number", shown);
                    if (v <= MAX_SAMPLES_ATTR) v = v * 10 + (c - '0');
                }
                int need = k == MORPH_STROKE ? 2 : 3;
                if (v < need)
                    return fail(line, t.col, ncons, -1, kname(), "`%s`: a %s needs samples >= %d", shown, kname(), need);
                if (v > MAX_SAMPLES_ATTR)
                    return fail(line, t.col, ncons, -1, kname(), "`%s`: at most %d samples", shown, (int)MAX_SAMPLES_ATTR);
                opts.samples = (int)v;
            } else if (t.n == 7 && std::memcmp(t.p, "samples", 7) == 0) {
                return fail(line, t.col, ncons, -1, kname(), "`samples` needs a count, written samples=N");
            } else {
                return fail(line, t.col, ncons, -1, kname(), "unknown attribute `%s` (known: samples=N, exact)", shown);
            }
        }
        if (opts.exact && seen_samples)
            return fail(line, kind_col, ncons, -1, kname(), "`exact` and `samples=` cannot be combined");
        state = EXPECT_SRC;
        return MORPH_OK;
    }

    morph_status header_morph(const Token &t0, LineReader &lr) {
        Token t;
        if (!lr.next(t)) return fail(line, t0.col, -1, -1, "morph", "the version is missing: the first line is `morph 1`");
        char shown[40];
        tok_show(t, shown, sizeof shown);
        long long v = 0;
        for (size_t i = 0; i < t.n; ++i) {
            if (t.p[i] < '0' || t.p[i] > '9')
                return fail(line, t.col, -1, -1, "morph", "`%s` is not a version number: the first line is `morph 1`",
                            shown);
            if (v < 1000000000) v = v * 10 + (t.p[i] - '0');
        }
        info.version = (int)v;
        if (v != 1)
            return fail(line, t.col, -1, -1, "morph", "version %s is not supported (this reader reads version 1)", shown);
        Token extra;
        if (lr.next(extra)) {
            tok_show(extra, shown, sizeof shown);
            return fail(line, extra.col, -1, -1, "morph", "unexpected `%s` after the version", shown);
        }
        state = HEADERS;
        return MORPH_OK;
    }

    morph_status header_size(const Token &t0, LineReader &lr) {
        if (size_line) return fail(line, t0.col, -1, -1, "size", "a second size line (the first is on line %d)", size_line);
        int got[2] = {0, 0};
        Token t;
        for (int i = 0; i < 2; ++i) {
            if (!lr.next(t)) return fail(line, t0.col, -1, -1, "size", "needs a width and a height: size W H");
            char shown[40];
            tok_show(t, shown, sizeof shown);
            double v = 0;
            NumResult r = parse_number(t, &v, numbuf);
            if (r == NUM_NONFINITE) return fail(line, t.col, -1, -1, "size", "`%s`: NaN and infinity are not allowed", shown);
            if (r != NUM_OK || !(v >= 1.0) || v > (double)MAX_SIZE || v != (double)(long long)v)
                return fail(line, t.col, -1, -1, "size", "`%s` is not a whole number of pixels from 1 to %d", shown,
                            (int)MAX_SIZE);
            got[i] = (int)v;
        }
        if (lr.next(t)) {
            char shown[40];
            tok_show(t, shown, sizeof shown);
            return fail(line, t.col, -1, -1, "size", "unexpected `%s` after W H", shown);
        }
        info.has_size = 1;
        info.width = got[0];
        info.height = got[1];
        size_line = line;
        return MORPH_OK;
    }

    morph_status header_frame(const Token &t0, LineReader &lr) {
        if (frame_line) return fail(line, t0.col, -1, -1, "frame", "a second frame line (the first is on line %d)", frame_line);
        Token t;
        if (lr.next(t)) {
            char shown[40];
            tok_show(t, shown, sizeof shown);
            return fail(line, t.col, -1, -1, "frame", "unexpected `%s`: frame takes nothing (the size comes from `size W H`)",
                        shown);
        }
        info.frame = 1;
        frame_line = line;
        frame_col = t0.col;
        ++info.num_constraints;
        return MORPH_OK;
    }

    morph_status do_line(const char *b, const char *e) {
        LineReader lr{b, e, 0};
        Token t0;
        if (!lr.next(t0)) return MORPH_OK;
        char shown[40];
        tok_show(t0, shown, sizeof shown);

        if (state == PRE) {
            if (tok_is(t0, "morph")) return header_morph(t0, lr);
            return fail(line, t0.col, -1, -1, "morph", "the first line must be `morph 1`, found `%s`", shown);
        }
        if (starts_number(t0) || ((state == IN_SRC || state == IN_DST) && is_nonfinite_word(t0))) {
            if (state == IN_SRC || state == IN_DST) {
                lr = LineReader{b, e, 0};
                int s = state == IN_SRC ? 0 : 1;
                return read_numbers(lr, side[s], s);
            }
            if (state == EXPECT_SRC) return missing("src", &t0);
            return fail(line, t0.col, -1, -1, "numbers", "`%s`... outside a src or dst line", shown);
        }
        if (tok_is(t0, "src") || tok_is(t0, "dst")) {
            int s = tok_is(t0, "src") ? 0 : 1;
            if (state == HEADERS)
                return fail(line, t0.col, -1, s, shown, "a %s line before any kind line (boundary, stroke, ...)", shown);
            if (s == 0 && state != EXPECT_SRC)
                return fail(line, t0.col, ncons, 0, kname(), "a second src line: a block has one src then one dst line");
            if (s == 1 && state == EXPECT_SRC)
                return fail(line, t0.col, ncons, 1, kname(), "dst line before the src line");
            if (s == 1 && state == IN_DST)
                return fail(line, t0.col, ncons, 1, kname(), "a second dst line: a block has one src then one dst line");
            if (s == 1) {
                morph_status st = check_side(0);
                if (st != MORPH_OK) return st;
            }
            side[s].line = line;
            side[s].col = t0.col;
            state = s == 0 ? IN_SRC : IN_DST;
            return read_numbers(lr, side[s], s);
        }
        int k = kind_of(t0);
        if (k >= 0) {
            if (state == EXPECT_SRC) return missing("src", &t0);
            if (state == IN_SRC) return missing("dst", &t0);
            if (state == IN_DST) {
                morph_status st = finish_block();
                if (st != MORPH_OK) return st;
            }
            if (state == HEADERS) {
                morph_status st = add_frame();
                if (st != MORPH_OK) return st;
            }
            return start_block(k, t0, lr);
        }
        bool is_header = tok_is(t0, "size") || tok_is(t0, "frame") || tok_is(t0, "morph");
        if (is_header && state != HEADERS) {
            if (state == EXPECT_SRC) return missing("src", &t0);
            if (state == IN_SRC) return missing("dst", &t0);
            return fail(line, t0.col, -1, -1, shown, "header lines (morph, size, frame) must come before the first block");
        }
        if (tok_is(t0, "morph")) return fail(line, t0.col, -1, -1, "morph", "a second `morph` line");
        if (tok_is(t0, "size")) return header_size(t0, lr);
        if (tok_is(t0, "frame")) return header_frame(t0, lr);
        if (state == EXPECT_SRC) return missing("src", &t0);
        if (state == IN_SRC) return missing("dst", &t0);
        return fail(line, t0.col, -1, -1, shown,
                    "unknown kind (expected boundary, hole, loop, circle, stroke, point, size or frame)");
    }

    morph_status run() {
        const char *p = text, *end = text + len;
        if (len >= 3 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB && (unsigned char)p[2] == 0xBF)
            p += 3; /* a UTF-8 byte order mark, as some editors write */
        while (p < end) {
            ++line;
            const char *nl = (const char *)std::memchr(p, '\n', (size_t)(end - p));
            const char *le = nl ? nl : end;
            const char *hash = (const char *)std::memchr(p, '#', (size_t)(le - p));
            morph_status st = do_line(p, hash ? hash : le);
            if (st != MORPH_OK) return st;
            p = nl ? nl + 1 : end;
        }
        if (line == 0) line = 1;
        switch (state) {
        case PRE:
            return fail(line, 1, -1, -1, "morph", "the text has no `morph 1` line");
        case EXPECT_SRC:
            return missing("src", nullptr);
        case IN_SRC:
            return missing("dst", nullptr);
        case IN_DST: {
            morph_status st = finish_block();
            if (st != MORPH_OK) return st;
            break;
        }
        case HEADERS: {
            morph_status st = add_frame();
            if (st != MORPH_OK) return st;
            break;
        }
        }
        return MORPH_OK;
    }
};

static void fail_simple(morph_diagnostic *diag, morph_status st, const char *msg, const char *arg) {
    if (!diag) return;
    diag_reset(diag);
    diag->status = st;
    std::snprintf(diag->message, sizeof diag->message, msg, arg);
}

} /* namespace morph_parse_detail */
} /* namespace */

morph_status morph_parse(const char *text, size_t len, int frame_w, int frame_h, const morph_allocator *allocator,
                         morph_shape **src, morph_shape **dst, morph_file_info *info, morph_diagnostic *diag) {
    namespace D = morph_parse_detail;
    HookState parse_hook = make_hook(allocator);
    AllocScope parse_scope(&parse_hook);
    if (src) *src = nullptr;
    if (dst) *dst = nullptr;
    if (info) std::memset(info, 0, sizeof *info);
    D::diag_reset(diag);
    if (!src || !dst || src == dst || (!text && len > 0)) {
        D::fail_simple(diag, MORPH_ERR_INVALID_ARGUMENT, "%s", "morph_parse: null text, or src/dst missing or the same");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    if (len > (size_t)MORPH_FILE_MAX_BYTES) {
        char lim[64];
        std::snprintf(lim, sizeof lim, "%zu bytes, over the limit of %d", len, (int)MORPH_FILE_MAX_BYTES);
        D::fail_simple(diag, MORPH_ERR_LIMIT, "the text is too long: %s", lim);
        return MORPH_ERR_LIMIT;
    }
    morph_shape *shapes[2] = {nullptr, nullptr};
    morph_status st = MORPH_OK;
    morph_file_info got{};
    try {
        D::Parser ps;
        ps.text = text ? text : "";
        ps.len = len;
        ps.frame_w = frame_w;
        ps.frame_h = frame_h;
        ps.allocator = allocator;
        ps.diag = diag;
        for (int s = 0; s < 2 && st == MORPH_OK; ++s) st = morph_shape_create(allocator, &shapes[s]);
        if (st == MORPH_OK) {
            ps.shape[0] = shapes[0];
            ps.shape[1] = shapes[1];
            st = ps.run();
        }
        got = ps.info;
    } catch (const std::bad_alloc &) {
        st = MORPH_ERR_OUT_OF_MEMORY;
    } catch (...) {
        st = MORPH_ERR_INTERNAL;
    }
    if (info) *info = got;
    if (st != MORPH_OK) {
        morph_shape_destroy(shapes[0]);
        morph_shape_destroy(shapes[1]);
        if (diag && diag->status == MORPH_OK) {
            diag->status = st;
            std::snprintf(diag->message, sizeof diag->message, "%s", morph_status_string(st));
        }
        return st;
    }
    *src = shapes[0];
    *dst = shapes[1];
    return MORPH_OK;
}

namespace {
namespace morph_parse_detail {
static const char *io_reason(int err) {
    switch (err) {
    case ENOENT: return "no such file";
    case EACCES: return "permission denied";
    case EISDIR: return "is a directory";
    case ENOTDIR: return "a part of the path is not a directory";
    case EMFILE: case ENFILE: return "too many open files";
    default: return "read error";
    }
}
} /* namespace morph_parse_detail */
} /* namespace */

morph_status morph_parse_file(const char *path, int frame_w, int frame_h, const morph_allocator *allocator,
                              morph_shape **src, morph_shape **dst, morph_file_info *info, morph_diagnostic *diag) {
    namespace D = morph_parse_detail;
    if (src) *src = nullptr;
    if (dst) *dst = nullptr;
    if (info) std::memset(info, 0, sizeof *info);
    D::diag_reset(diag);
    if (!path || !src || !dst || src == dst) {
        D::fail_simple(diag, MORPH_ERR_INVALID_ARGUMENT, "%s", "morph_parse_file: null path, or src/dst missing or the same");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    auto io_fail = [&](morph_status st, const char *why) {
        if (diag) {
            D::diag_reset(diag);
            diag->status = st;
            std::snprintf(diag->message, sizeof diag->message, "%.200s: %s", path, why);
        }
        return st;
    };
    errno = 0;
    std::FILE *f = std::fopen(path, "rb");
    if (!f) return io_fail(MORPH_ERR_IO, D::io_reason(errno));
    morph_status st = MORPH_OK;
    try {
        mvec<char> buf;
        /* Read in chunks rather than trusting a seek: pipes and special files have no size. */
        const size_t limit = (size_t)MORPH_FILE_MAX_BYTES;
        size_t used = 0;
        size_t first = 1 << 16;
        /* Where the file has a size, refuse at once and read it in one go. */
        if (std::fseek(f, 0, SEEK_END) == 0) {
            long sz = std::ftell(f);
            if (sz == std::numeric_limits<long>::max()) sz = -1; /* a directory or a device: no size */
            if (sz > 0 && (unsigned long)sz > (unsigned long)limit) {
                std::fclose(f);
                char why[96];
                std::snprintf(why, sizeof why, "the file is over the limit of %d bytes", (int)MORPH_FILE_MAX_BYTES);
                return io_fail(MORPH_ERR_LIMIT, why);
            }
            if (sz > 0) first = (size_t)sz + 1; /* one more so the end is seen in the first read */
        }
        std::rewind(f);
        buf.resize(first);
        for (;;) {
            if (used == buf.size()) {
                if (buf.size() > limit) break;
                buf.resize(std::min(buf.size() * 2, limit + 1));
            }
            errno = 0;
            size_t got = std::fread(buf.data() + used, 1, buf.size() - used, f);
            used += got;
            if (got == 0) {
                if (std::ferror(f)) {
                    int e = errno;
                    std::fclose(f);
                    return io_fail(MORPH_ERR_IO, D::io_reason(e));
                }
                break;
            }
        }
        std::fclose(f);
        f = nullptr;
        if (used > limit) {
            char why[96];
            std::snprintf(why, sizeof why, "the file is over the limit of %d bytes", (int)MORPH_FILE_MAX_BYTES);
            return io_fail(MORPH_ERR_LIMIT, why);
        }
        st = morph_parse(buf.data(), used, frame_w, frame_h, allocator, src, dst, info, diag);
    } catch (const std::bad_alloc &) {
        st = MORPH_ERR_OUT_OF_MEMORY;
    } catch (...) {
        st = MORPH_ERR_INTERNAL;
    }
    if (f) std::fclose(f);
    if (st == MORPH_ERR_OUT_OF_MEMORY || st == MORPH_ERR_INTERNAL) {
        if (diag && diag->status == MORPH_OK) {
            diag->status = st;
            std::snprintf(diag->message, sizeof diag->message, "%.200s: %s", path, morph_status_string(st));
        }
    }
    return st;
}
/* ============================================================================================
 * [SECTION] C API (part 1: status, predicates, triangulation)
 * Job: check arguments, install the allocator, run, convert exceptions to statuses.
 * ========================================================================================== */

namespace {
/* Input indices sorted along a Hilbert curve over the points' box (ties by index, so duplicates
 * keep their input order); left empty when the box is not finite. */
/* Hilbert order of the input points: perm[i] is the input point at place i, keys[i] its key. */
void spatial_order(const double *xy, int n, mvec<int> &perm, mvec<uint32_t> &keys) {
    auto pts = [xy](int i) { return Vec2{xy[2 * i], xy[2 * i + 1]}; };
    double minx = 1e300, miny = 1e300, maxx = -1e300, maxy = -1e300;
    for (int i = 0; i < n; i++) {
        Vec2 p = pts(i);
        if (!std::isfinite(p.x) || !std::isfinite(p.y)) return;
        minx = std::min(minx, p.x); maxx = std::max(maxx, p.x);
        miny = std::min(miny, p.y); maxy = std::max(maxy, p.y);
    }
    double ext = std::max(maxx - minx, maxy - miny);
    if (!std::isfinite(ext)) return;
    if (!(ext > 0)) ext = 1;
    mvec<uint64_t> word(n), tmp;
    for (int i = 0; i < n; i++) {
        uint32_t hx = (uint32_t)std::min(65535.0, (pts(i).x - minx) / ext * 65535.0);
        uint32_t hy = (uint32_t)std::min(65535.0, (pts(i).y - miny) / ext * 65535.0);
        word[i] = (uint64_t)Cdt::hilbert(hx, hy) << 32 | (uint32_t)i;
    }
    radix_sort_by_key32(word, tmp);
    tmp = mvec<uint64_t>();
    perm.resize(n);
    keys.resize(n);
    for (int i = 0; i < n; i++) {
        perm[i] = (int)(uint32_t)word[i];
        keys[i] = (uint32_t)(word[i] >> 32);
    }
}
}  // namespace

struct morph_cdt {
    HookState hook;
    mvec<Vec2> xy;
    mvec<Tri> tri; /* vertices and neighbours (-1 at the border) */
    mvec<int> vseg, vop;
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
    if (o.min_angle_deg < 0) o.min_angle_deg = 0; /* a negative bound asks for nothing: the default */
    if (o.max_steiner < 0 || !(o.max_area >= 0) || !(o.min_angle_deg >= 0) || !(o.min_edge_rel >= 0) ||
        !std::isfinite(o.max_area) || !std::isfinite(o.min_angle_deg) || !std::isfinite(o.min_edge_rel)) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_triangulate: negative or non-finite option");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    if (enum_int(o.region) != MORPH_REGION_ENCLOSED && enum_int(o.region) != MORPH_REGION_HULL) {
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
        /* The triangulation numbers the points in Hilbert order, so that vertices close in the
         * mesh are close in memory (at a million random points, cache misses on vertices otherwise
         * take most of the time), and points in that order need no sort of their own for the
         * insertion rounds or the duplicate search (a quarter of the time at 1000 points); every
         * index is mapped back on output. */
        mvec<int> perm; /* internal vertex -> input point; empty: the identity */
        mvec<int> ssegs;
        mvec<uint32_t> perm_keys;
        if (n >= 256) spatial_order(in->points, n, perm, perm_keys);
        st.sorted_keys = perm.empty() ? nullptr : perm_keys.data();
        auto input_xy = [in](int i) { return Vec2{in->points[2 * i], in->points[2 * i + 1]}; };
        PointSource run_pts;
        run_pts.xy = in->points;
        const int *run_segs = in->segments;
        if (!perm.empty()) {
            run_pts.perm = perm.data();
            if (m > 0) {
                mvec<int> inv(n);
                for (int i = 0; i < n; i++) inv[perm[i]] = i;
                ssegs.resize(2 * (size_t)m);
                for (size_t i = 0; i < 2 * (size_t)m; i++) ssegs[i] = inv[in->segments[i]];
                run_segs = ssegs.data();
            }
        }
        auto input_of = [&](int v) { return v >= 0 && v < n && !perm.empty() ? perm[v] : v; };
        Cdt cdt;
        CdtResult r;
        morph_status s = cdt_run(cdt, run_pts, n, run_segs, m, nullptr, holes.data(), in->num_holes, st, r);
        if (s == MORPH_ERR_INVALID_ARGUMENT) { /* duplicates: two point indices */
            int a = input_of(r.bad_point), b = input_of(r.bad_a);
            r.bad_point = std::max(a, b);
            r.bad_a = std::min(a, b);
        } else {
            r.bad_point = input_of(r.bad_point);
        }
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
        morph_cdt_info &inf = res->info;
        std::memset(&inf, 0, sizeof inf);
        inf.num_vertices = nv;
        /* Quality figures over the kept triangles, in normalised coordinates (angles and areas
         * without overflow or underflow). A constrained edge is counted from its lower slot. */
        int ce = 0, kept = 0;
        double min_tan = 1e300, maxar = 0;
        for (int t = 0; t < (int)cdt.T.size(); t++) {
            if (!cdt.kept(t)) continue;
            kept++;
            Vec2 p[3];
            for (int k = 0; k < 3; k++) {
                p[k] = cdt.P[cdt.T[t].v[k]];
                int u = cdt.T[t].n[k];
                if (cdt.cons[3 * t + k] >= 0 && (!cdt.kept(u) || u > t)) ce++;
            }
            /* the smallest angle faces the shortest edge and is acute: compare tangents */
            int k = 0;
            double best = 1e300;
            for (int q = 0; q < 3; q++) {
                Vec2 e = p[pv3(q)] - p[nx3(q)];
                double l2 = dot(e, e);
                if (l2 < best) { best = l2; k = q; }
            }
            Vec2 u = p[nx3(k)] - p[k], w = p[pv3(k)] - p[k];
            double cr = cross(u, w);
            if (std::fabs(cr) < 1e-8 * std::sqrt(dot(u, u) * dot(w, w)))
                cr = orient_value(p[k], p[nx3(k)], p[pv3(k)]); /* no cancellation loss */
            double d = dot(u, w);
            double tn = d > 0 ? std::fabs(cr) / d : 1e300;
            min_tan = std::min(min_tan, tn);
            maxar = std::max(maxar, std::fabs(Cdt::tri_area(p[0], p[1], p[2])));
        }
        inf.num_triangles = kept;
        /* back to input units: the normalisation scales by a power of two (one factor at a time:
         * the square could over- or underflow where the area does not) */
        maxar = maxar / cdt.scale / cdt.scale;
        /* The result takes the triangulation's own arrays, rewritten in place: the kept
         * triangles compacted with input point numbers, the positions in input order. At a
         * million points, fresh output arrays cost more in page faults than the copying. */
        cdt.compact_kept(perm.empty() ? nullptr : perm.data(), n, res->con);
        for (int v = n; v < nv; v++) cdt.P[v] = cdt.out_xy(v);
        for (int w = 0; w < n; w++) cdt.P[w] = input_xy(w); /* input points exactly as given */
        /* input points lie on no segment (-1, parameter 0): numbering does not change them */
        cdt.dense_vt(res->vt); /* sized by the positions, so before they move */
        res->xy.swap(cdt.P);
        res->vseg.swap(cdt.vseg);
        res->tri.swap(cdt.T);
        if (perm.empty() || cdt.num_duplicates == 0) {
            res->vop.swap(cdt.vertex_of_point);
            if (!perm.empty())
                for (int w = 0; w < n; w++) res->vop[w] = w;
        } else {
            res->vop.resize(n);
            for (int v = 0; v < n; v++) res->vop[perm[v]] = perm[cdt.vertex_of_point[v]];
        }
        inf.num_constrained_edges = ce;
        inf.num_duplicates = cdt.num_duplicates;
        inf.num_steiner = cdt.num_steiner;
        inf.num_unrefined_small_angle = cdt.unrefined_small;
        inf.num_unrefined_budget = cdt.unrefined_budget;
        inf.min_angle_deg = inf.num_triangles ? std::atan(std::min(min_tan, 1e300)) * 180.0 / 3.14159265358979323846 : 0;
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
    if (xy)
        for (size_t v = 0; v < cdt->xy.size(); v++) {
            xy[2 * v] = cdt->xy[v].x;
            xy[2 * v + 1] = cdt->xy[v].y;
        }
    for (size_t t = 0; t < cdt->tri.size() && (triangles || neighbors); t++)
        for (int k = 0; k < 3; k++) {
            if (triangles) triangles[3 * t + k] = cdt->tri[t].v[k];
            if (neighbors) neighbors[3 * t + k] = cdt->tri[t].n[k];
        }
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

/* ============================================================================================
 * [SECTION] C API (part 2: shapes and maps)
 * Job: shapes (constraints appended, read back), the .morph reader's entry points, map builds
 * (options checked and defaulted by build_options_from, the build and its retry in the
 * caller's allocator and workspace), map queries and figures.
 * Invariant: a built map is immutable; what a query builds lazily (the location grids) is
 * built once under the map's own lock, so a map is shared across threads as it is.
 * ========================================================================================== */

namespace {

template <class F>
morph_status guarded(morph_diagnostic *diag, F &&f) {
    try {
        return f();
    } catch (const std::bad_alloc &) {
        diag_set(diag, MORPH_ERR_OUT_OF_MEMORY, "out of memory");
        return MORPH_ERR_OUT_OF_MEMORY;
    } catch (...) {
        diag_set(diag, MORPH_ERR_INTERNAL, "internal error");
        return MORPH_ERR_INTERNAL;
    }
}

bool valid_kind(morph_kind k) { return enum_int(k) >= MORPH_BOUNDARY && enum_int(k) <= MORPH_POINT; }

} /* namespace */

extern "C" {

MORPH_API morph_status morph_shape_create(const morph_allocator *allocator, morph_shape **out) {
    if (!out) return MORPH_ERR_INVALID_ARGUMENT;
    *out = nullptr;
    HookState hook = make_hook(allocator);
    AllocScope scope(&hook);
    return guarded(nullptr, [&]() {
        morph_shape *s = hook_new<morph_shape>();
        s->hook = hook;
        *out = s;
        return MORPH_OK;
    });
}

MORPH_API void morph_shape_destroy(morph_shape *shape) {
    if (!shape) return;
    HookState h = shape->hook;
    AllocScope scope(&h);
    hook_delete(shape);
}

static morph_status shape_append(morph_shape *shape, ShapeConstraint &&c, int *index) {
    AllocScope scope(&shape->hook);
    return guarded(nullptr, [&]() {
        if (shape->items.size() >= (1u << 20)) return MORPH_ERR_LIMIT;
        shape->items.push_back(std::move(c));
        if (index) *index = (int)shape->items.size() - 1;
        return MORPH_OK;
    });
}

MORPH_API morph_status morph_shape_add(morph_shape *shape, morph_kind kind, const double *xy, int num_points,
                                       const morph_constraint_options *options, int *index) {
    if (index) *index = -1;
    if (!shape || !valid_kind(kind) || kind == MORPH_CIRCLE || num_points < 0 || (num_points > 0 && !xy))
        return MORPH_ERR_INVALID_ARGUMENT;
    if (num_points > (1 << 24)) return MORPH_ERR_LIMIT;
    for (int i = 0; i < 2 * num_points; i++)
        if (!std::isfinite(xy[i])) return MORPH_ERR_NON_FINITE;
    int n = num_points;
    bool closed = kind_closed(kind);
    if (closed && n >= 2 && xy[0] == xy[2 * (n - 1)] && xy[1] == xy[2 * (n - 1) + 1]) n--;
    int need = closed ? 3 : (kind == MORPH_STROKE ? 2 : 1);
    if (n < need) return MORPH_ERR_TOO_FEW_POINTS;
    if (kind == MORPH_POINT && n != 1) return MORPH_ERR_INVALID_ARGUMENT;
    morph_constraint_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    if (o.samples < 0 || (o.samples > 0 && o.samples < (closed ? 3 : 2)) || o.samples > (1 << 24)) return MORPH_ERR_INVALID_ARGUMENT;
    AllocScope scope(&shape->hook);
    return guarded(nullptr, [&]() {
        ShapeConstraint c;
        c.kind = kind;
        c.pts.resize(n);
        for (int i = 0; i < n; i++) c.pts[i] = {xy[2 * i], xy[2 * i + 1]};
        std::memset(c.circle, 0, sizeof c.circle);
        c.opt = o;
        return shape_append(shape, std::move(c), index);
    });
}

MORPH_API morph_status morph_shape_add_circle(morph_shape *shape, double cx, double cy, double r, double angle_deg,
                                              const morph_constraint_options *options, int *index) {
    if (index) *index = -1;
    if (!shape) return MORPH_ERR_INVALID_ARGUMENT;
    if (!std::isfinite(cx) || !std::isfinite(cy) || !std::isfinite(r) || !std::isfinite(angle_deg)) return MORPH_ERR_NON_FINITE;
    if (!(r > 0)) return MORPH_ERR_DEGENERATE_INPUT;
    morph_constraint_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    if (o.samples < 0 || (o.samples > 0 && o.samples < 3) || o.samples > (1 << 24)) return MORPH_ERR_INVALID_ARGUMENT;
    AllocScope scope(&shape->hook);
    return guarded(nullptr, [&]() {
        ShapeConstraint c;
        c.kind = MORPH_CIRCLE;
        c.circle[0] = cx;
        c.circle[1] = cy;
        c.circle[2] = r;
        c.circle[3] = angle_deg;
        c.opt = o;
        return shape_append(shape, std::move(c), index);
    });
}

MORPH_API int morph_shape_count(const morph_shape *shape) { return shape ? (int)shape->items.size() : 0; }

MORPH_API morph_status morph_shape_get(const morph_shape *shape, int i, morph_kind *kind, int *num_points, double *xy,
                                       int capacity, double circle[4], morph_constraint_options *options) {
    if (!shape || i < 0 || i >= (int)shape->items.size()) return MORPH_ERR_INVALID_ARGUMENT;
    const ShapeConstraint &c = shape->items[i];
    if (kind) *kind = c.kind;
    if (num_points) *num_points = (int)c.pts.size();
    if (circle) std::memcpy(circle, c.circle, sizeof c.circle);
    if (options) *options = c.opt;
    if (xy) {
        if (capacity < (int)c.pts.size()) return MORPH_ERR_BUFFER_TOO_SMALL;
        for (size_t k = 0; k < c.pts.size(); k++) { xy[2 * k] = c.pts[k].x; xy[2 * k + 1] = c.pts[k].y; }
    }
    return MORPH_OK;
}

/* Why an image view is unusable, for a diagnostic (null when image_ok accepts it). */
static const char *image_problem(const morph_image *im, char *buf, size_t n) {
    if (!im || !im->data) return "the image or its pixels are null";
    if (im->width <= 0 || im->height <= 0 || im->width > kMaxImageSide || im->height > kMaxImageSide) {
        std::snprintf(buf, n, "image size %dx%d (each side 1..%d)", im->width, im->height, kMaxImageSide);
        return buf;
    }
    if (im->channels != 1 && im->channels != 3 && im->channels != 4) {
        std::snprintf(buf, n, "%d channels (1, 3 or 4)", im->channels);
        return buf;
    }
    std::snprintf(buf, n, "stride %d (at least a row, %d bytes, and below 2^31)", im->stride, im->width * im->channels);
    return buf;
}

MORPH_API morph_status morph_trace(const morph_image *image, int channel, const morph_trace_options *options,
                                   morph_shape *shape, morph_trace_info *info, morph_diagnostic *diag) {
    diag_clear(diag);
    if (info) std::memset(info, 0, sizeof *info);
    if (!shape) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_trace: null shape");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    int stride = 0;
    if (!image_ok(image, false, &stride)) {
        char buf[160];
        diag_set(diag, MORPH_ERR_IMAGE, "morph_trace: unusable image: %s", image_problem(image, buf, sizeof buf));
        return MORPH_ERR_IMAGE;
    }
    int ch = channel == -1 ? image->channels - 1 : channel;
    if (ch < 0 || ch >= image->channels) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_trace: channel %d of a %d-channel image (0..%d, or -1 for the last)",
                 channel, image->channels, image->channels - 1);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    morph_trace_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    if (o.threshold < 0 || o.threshold > 255 || !std::isfinite(o.tolerance) || !std::isfinite(o.min_area) || o.min_area < 0) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT,
                 "morph_trace: threshold %d (1..255, 0 = 128), tolerance %g (finite), min_area %g (finite, >= 0)",
                 o.threshold, o.tolerance, o.min_area);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    const int threshold = o.threshold ? o.threshold : 128;
    const double tol = o.tolerance == 0 ? 0.25 : o.tolerance;
    const double min_area = o.min_area > 0 ? o.min_area : 16.0;
    AllocScope scope(&shape->hook);
    return guarded(diag, [&]() {
        TraceResult R;
        trace_outlines(*image, stride, ch, threshold, o.invert != 0, tol, min_area, R);
        if (R.polys.empty()) {
            if (R.dropped)
                diag_set(diag, MORPH_ERR_NO_INTERIOR,
                         "morph_trace: all %d outlines of channel %d at threshold %d enclose less than %g px^2", R.dropped,
                         ch, threshold, min_area);
            else
                diag_set(diag, MORPH_ERR_NO_INTERIOR, "morph_trace: no pixel of channel %d is %s the threshold %d", ch,
                         o.invert ? "below" : "at or above", threshold);
            return MORPH_ERR_NO_INTERIOR;
        }
        const size_t before = shape->items.size();
        if (before + R.polys.size() > (1u << 20)) {
            diag_set(diag, MORPH_ERR_LIMIT, "morph_trace: %zu outlines would make the shape longer than 2^20 constraints",
                     R.polys.size());
            return MORPH_ERR_LIMIT;
        }
        int points = 0, holes = 0;
        try {
            for (size_t k = 0; k < R.polys.size(); k++) {
                ShapeConstraint c;
                c.kind = R.kind[k];
                c.pts.swap(R.polys[k]);
                std::memset(c.circle, 0, sizeof c.circle);
                std::memset(&c.opt, 0, sizeof c.opt);
                points += (int)c.pts.size();
                holes += c.kind == MORPH_HOLE;
                shape->items.push_back(std::move(c));
            }
        } catch (...) {
            shape->items.erase(shape->items.begin() + (std::ptrdiff_t)before, shape->items.end());
            throw;
        }
        if (info) {
            info->num_outlines = (int)R.polys.size();
            info->num_holes = holes;
            info->num_dropped = R.dropped;
            info->num_traced_points = R.traced_points;
            info->num_points = points;
        }
        return MORPH_OK;
    });
}

/* Pairing is quadratic in the outlines of a side (nesting, matching): this many at most. */
static const size_t kPairMaxOutlines = 4096;

/* One shape's constraints as pairing outlines; a kind other than boundary or hole, or an
 * outline without area, is refused by name. */
static morph_status pair_read(const morph_shape *sh, const char *side, mvec<PairOutline> &O, morph_diagnostic *diag) {
    for (size_t i = 0; i < sh->items.size(); i++) {
        const ShapeConstraint &c = sh->items[i];
        if (diag) {
            diag->constraint = (int)i;
            diag->side = side[0] == 's' ? MORPH_SRC : MORPH_DST;
        }
        if (c.kind != MORPH_BOUNDARY && c.kind != MORPH_HOLE) {
            diag_set(diag, MORPH_ERR_INVALID_ARGUMENT,
                     "morph_pair_outlines: %s constraint %zu is a %s; only boundaries and holes are paired", side, i,
                     kind_name(c.kind));
            return MORPH_ERR_INVALID_ARGUMENT;
        }
        PairOutline o;
        o.index = (int)i;
        o.kind = c.kind;
        o.p = c.pts;
        if (o.p.size() < 3 || !(std::fabs(signed_area(o.p)) > 0)) {
            diag_set(diag, MORPH_ERR_DEGENERATE_INPUT, "morph_pair_outlines: %s outline %zu encloses no area", side, i);
            return MORPH_ERR_DEGENERATE_INPUT;
        }
        pair_outline_setup(o);
        if (!std::isfinite(o.area) || !std::isfinite(o.cum.back()) || !std::isfinite(o.centroid.x) ||
            !std::isfinite(o.centroid.y)) {
            diag_set(diag, MORPH_ERR_NON_FINITE, "morph_pair_outlines: %s outline %zu overflows (area or length)", side, i);
            return MORPH_ERR_NON_FINITE;
        }
        O.push_back(std::move(o));
    }
    if (diag) diag->constraint = diag->side = -1;
    if (O.empty()) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_pair_outlines: the %s shape has no outlines", side);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    return MORPH_OK;
}

/* Appends the pairs, each side under its own shape's allocator; on failure both shapes are cut
 * back to their length before. */
static void pair_append(const mvec<PairedOutline> &pairs, morph_shape *so, morph_shape *dout) {
    const size_t ns = so->items.size(), nd = dout->items.size();
    auto make = [](morph_kind kind, const mvec<Vec2> &p) {
        ShapeConstraint c;
        c.kind = kind;
        c.pts.assign(p.begin(), p.end());
        std::memset(c.circle, 0, sizeof c.circle);
        std::memset(&c.opt, 0, sizeof c.opt);
        c.opt.exact = 1;
        return c;
    };
    try {
        for (const PairedOutline &po : pairs) {
            {
                AllocScope s(&so->hook);
                so->items.push_back(make(po.kind, po.src));
            }
            AllocScope d(&dout->hook);
            dout->items.push_back(make(po.kind, po.dst));
        }
    } catch (...) {
        {
            AllocScope s(&so->hook);
            so->items.erase(so->items.begin() + (std::ptrdiff_t)ns, so->items.end());
        }
        AllocScope d(&dout->hook);
        dout->items.erase(dout->items.begin() + (std::ptrdiff_t)nd, dout->items.end());
        throw;
    }
}

MORPH_API morph_status morph_pair_outlines(const morph_shape *src, const morph_shape *dst,
                                           const morph_pair_options *options, morph_shape *src_out,
                                           morph_shape *dst_out, morph_diagnostic *diag) {
    diag_clear(diag);
    if (!src || !dst || !src_out || !dst_out || src_out == dst_out) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_pair_outlines: null shape, or src_out and dst_out the same");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    morph_pair_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    if (!std::isfinite(o.spacing) || o.spacing < 0) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_pair_outlines: spacing %g (finite, >= 0)", o.spacing);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    const double spacing = o.spacing > 0 ? o.spacing : 4.0;
    AllocScope scope(&src_out->hook);
    return guarded(diag, [&]() {
        mvec<PairOutline> S, D;
        morph_status st = pair_read(src, "src", S, diag);
        if (st == MORPH_OK) st = pair_read(dst, "dst", D, diag);
        if (st != MORPH_OK) return st;
        if (S.size() > kPairMaxOutlines || D.size() > kPairMaxOutlines) {
            diag_set(diag, MORPH_ERR_LIMIT, "morph_pair_outlines: %zu src and %zu dst outlines; at most %zu a side",
                     S.size(), D.size(), kPairMaxOutlines);
            return MORPH_ERR_LIMIT;
        }
        if (!pair_nesting(S, "src", diag, &st) || !pair_nesting(D, "dst", diag, &st)) return st;
        mvec<PairedOutline> pairs;
        st = pair_all(S, D, spacing, pairs, diag);
        if (st != MORPH_OK) return st;
        if (src_out->items.size() + pairs.size() > (1u << 20) || dst_out->items.size() + pairs.size() > (1u << 20)) {
            diag_set(diag, MORPH_ERR_LIMIT, "morph_pair_outlines: the shapes would hold more than 2^20 constraints");
            return MORPH_ERR_LIMIT;
        }
        pair_append(pairs, src_out, dst_out);
        return MORPH_OK;
    });
}

MORPH_API morph_status morph_map_build(const morph_shape *src, const morph_shape *dst, const morph_map_options *options,
                                       morph_map **out, morph_diagnostic *diag) {
    diag_clear(diag);
    if (out) *out = nullptr;
    if (!src || !dst || !out) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_map_build: null shape or output pointer");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    morph_map_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    BuildOptions B;
    if (morph_status st = build_options_from(o, B, diag)) return st;
    HookState hook = make_hook(o.allocator);
    if (o.workspace && !same_allocator(o.workspace->base, hook)) {
        diag_set(diag, MORPH_ERR_INVALID_ARGUMENT, "morph_map_build: the workspace was created with another allocator");
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    /* the build keeps and takes big blocks in the workspace; the map frees its own through the
     * allocator alone. Without one the build has its own for the call: what it frees (the
     * dense triangulation, above all) is taken back by its later arrays instead of going to
     * the system and coming back as fresh pages, which cost about 9 us a page on the machine of
     * README.md. */
    morph_workspace own;
    own.n = 0;
    own.nlent = 0;
    own.own = true;
    own.base = hook;
    struct Release {
        morph_workspace &own, *caller;
        ~Release() {
            for (int i = 0; i < own.n; i++) base_free(&own.base, own.slot[i].p);
            if (caller) {
                workspace_ready(caller);
                workspace_forget_lent(caller);
            }
        }
    } release{own, o.workspace};
    if (o.workspace) workspace_forget_lent(o.workspace);
    HookState build_hook = hook;
    build_hook.ws = o.workspace ? o.workspace : &own;
    AllocScope scope(&build_hook);
    morph_map *m = nullptr;
    morph_status s = guarded(diag, [&]() { return build_with_retry(src, dst, B, hook, m, diag); });
    if (s != MORPH_OK) {
        try {
            hook_delete(m);
        } catch (...) {
        }
        if (diag && diag->status == MORPH_OK) diag->status = s;
        if (diag && diag->message[0] == 0) std::snprintf(diag->message, sizeof diag->message, "%s", morph_status_string(s));
        return s;
    }
    *out = m;
    return MORPH_OK;
}

MORPH_API void morph_map_destroy(morph_map *map) {
    if (!map) return;
    HookState h = map->hook;
    AllocScope scope(&h);
    hook_delete(map);
}

MORPH_API morph_status morph_workspace_create(const morph_allocator *allocator, morph_workspace **out) {
    if (!out) return MORPH_ERR_INVALID_ARGUMENT;
    *out = nullptr;
    HookState base = make_hook(allocator);
    void *p = base.custom ? base.hook.alloc(base.hook.user, sizeof(morph_workspace)) : std::malloc(sizeof(morph_workspace));
    if (!p) return MORPH_ERR_OUT_OF_MEMORY;
    morph_workspace *w = new (p) morph_workspace;
    w->n = 0;
    w->nlent = 0;
    w->own = false;
    w->base = base;
    *out = w;
    return MORPH_OK;
}

MORPH_API void morph_workspace_destroy(morph_workspace *ws) {
    if (!ws) return;
    HookState base = ws->base;
    for (int i = 0; i < ws->n; i++) base_free(&base, ws->slot[i].p);
    ws->~morph_workspace();
    base_free(&base, ws);
}

MORPH_API morph_status morph_workspace_recycle(morph_workspace *ws, morph_map *map) {
    if (!map) return MORPH_OK;
    if (!ws || !same_allocator(ws->base, map->hook)) {
        morph_map_destroy(map);
        return MORPH_ERR_INVALID_ARGUMENT;
    }
    HookState h = map->hook;
    h.ws = ws;
    h.recycling = true;
    AllocScope scope(&h);
    hook_delete(map);
    return MORPH_OK;
}

MORPH_API morph_status morph_map_get_info(const morph_map *map, morph_map_info *info) {
    if (!map || !info) return MORPH_ERR_INVALID_ARGUMENT;
    *info = map->info;
    return MORPH_OK;
}

MORPH_API morph_status morph_map_copy_coarse(const morph_map *map, double *src_xy, double *dst_xy, int *triangles,
                                             int *patch_of_triangle) {
    if (!map) return MORPH_ERR_INVALID_ARGUMENT;
    for (size_t i = 0; i < map->cs.size(); i++) {
        if (src_xy) { src_xy[2 * i] = map->cs[i].x; src_xy[2 * i + 1] = map->cs[i].y; }
        if (dst_xy) { dst_xy[2 * i] = map->cd[i].x; dst_xy[2 * i + 1] = map->cd[i].y; }
    }
    if (triangles) std::memcpy(triangles, map->ctri.data(), map->ctri.size() * sizeof(int));
    if (patch_of_triangle) std::memcpy(patch_of_triangle, map->cpatch.data(), map->cpatch.size() * sizeof(int));
    return MORPH_OK;
}

MORPH_API morph_status morph_map_copy_dense(const morph_map *map, morph_side side, double *xy, int *triangles,
                                            double *mapped, int *patch) {
    if (!map || (enum_int(side) != MORPH_SRC && enum_int(side) != MORPH_DST)) return MORPH_ERR_INVALID_ARGUMENT;
    int s = side == MORPH_SRC ? 0 : 1;
    const mvec<Vec2> &sxy = map->side_xy(s), &smapped = map->side_mapped(s);
    for (size_t i = 0; i < sxy.size(); i++) {
        if (xy) { xy[2 * i] = sxy[i].x; xy[2 * i + 1] = sxy[i].y; }
        if (mapped) { mapped[2 * i] = smapped[i].x; mapped[2 * i + 1] = smapped[i].y; }
    }
    if (triangles) std::memcpy(triangles, map->side_tri(s).data(), map->side_tri(s).size() * sizeof(int));
    if (patch) std::memcpy(patch, map->side_patch(s).data(), map->side_patch(s).size() * sizeof(int));
    return MORPH_OK;
}

MORPH_API morph_status morph_map_point(const morph_map *map, morph_side from, double x, double y, double *out_x,
                                       double *out_y) {
    if (!map || !out_x || !out_y || (enum_int(from) != MORPH_SRC && enum_int(from) != MORPH_DST)) return MORPH_ERR_INVALID_ARGUMENT;
    if (!std::isfinite(x) || !std::isfinite(y)) return MORPH_ERR_NON_FINITE;
    int s = from == MORPH_SRC ? 0 : 1;
    const TriGrid *G = map_grid(map, s);
    if (!G) return MORPH_ERR_OUT_OF_MEMORY;
    double b[3];
    int t = grid_locate(*G, map->side_xy(s), map->side_tri(s), {x, y}, b);
    if (t < 0) return MORPH_ERR_OUTSIDE_SHAPE;
    const int *v = &map->side_tri(s)[3 * t];
    const mvec<Vec2> &img = map->side_mapped(s);
    Vec2 r = b[0] * img[v[0]] + b[1] * img[v[1]] + b[2] * img[v[2]];
    *out_x = r.x;
    *out_y = r.y;
    return MORPH_OK;
}

MORPH_API int morph_map_inverted_at(const morph_map *map, double t) {
    if (!map) return -1;
    t = t >= 1 ? 1.0 : (t > 0 ? t : 0.0);
    int n = 0;
    const mvec<int> &tri = map->tri[0];
    for (size_t i = 0; i < tri.size() / 3; i++) {
        Vec2 p[3];
        for (int k = 0; k < 3; k++) p[k] = lerp(map->xy[0][tri[3 * i + k]], map->mapped[0][tri[3 * i + k]], t);
        if (orient(p[0], p[1], p[2]) <= 0) n++;
    }
    return n;
}

/* The intermediate positions on a path at t (clamped to [0, 1]) into xy (doubles) or xyf (floats),
 * either may be null, and what the path needed into info: the part morph_map_positions_at and
 * morph_mesh_export_path share, run in the map's allocator. */
static morph_status positions_on_path(const morph_map *map, double t, morph_path path, double *xy, float *xyf,
                                      morph_path_info *info) {
    t = t >= 1 ? 1.0 : (t > 0 ? t : 0.0);
    HookState hook = map->hook;
    AllocScope scope(&hook);
    return guarded(nullptr, [&]() {
        mvec<Vec2> pos;
        morph_path_info I;
        morph_status s = path_positions(map, t, path, pos, &I);
        if (s != MORPH_OK) return s;
        for (size_t i = 0; i < pos.size(); i++) {
            if (xy) { xy[2 * i] = pos[i].x; xy[2 * i + 1] = pos[i].y; }
            if (xyf) { xyf[2 * i] = (float)pos[i].x; xyf[2 * i + 1] = (float)pos[i].y; }
        }
        if (info) *info = I;
        return MORPH_OK;
    });
}

MORPH_API morph_status morph_map_positions_at(const morph_map *map, double t, morph_path path, double *xy, int capacity,
                                              morph_path_info *info) {
    if (info) std::memset(info, 0, sizeof *info);
    if (!map || enum_int(path) < MORPH_PATH_LINEAR || enum_int(path) > MORPH_PATH_RIGID) return MORPH_ERR_INVALID_ARGUMENT;
    size_t nv = map->xy[0].size();
    if (xy && (capacity < 0 || (size_t)capacity < nv)) return MORPH_ERR_BUFFER_TOO_SMALL;
    return positions_on_path(map, t, path, xy, nullptr, info);
}

MORPH_API int morph_map_inverted_on_path(const morph_map *map, double t, morph_path path) {
    morph_path_info I;
    if (morph_map_positions_at(map, t, path, nullptr, 0, &I) != MORPH_OK) return -1;
    return I.inverted;
}

} /* extern "C" */

/* ============================================================================================
 * [SECTION] C API (part 3: rendering and export)
 * Job: frames (a Frame filled from the options, frame_setup, run_rows), deformations
 * (deform_layer, vacated_area, fill_vacated, composite_deform), mesh export.
 * Invariant: every output pixel is written once per call, whatever the thread count, and the
 * same on every SIMD level.
 * ========================================================================================== */

extern "C" {

/* A render call's allocation hook: the map's, with the caller's workspace for its scratch
 * (what the call frees may serve its next request at once); false for a workspace of another
 * allocator. */
static bool render_hook(const morph_map *map, const morph_render_options &o, HookState &hook) {
    hook = map->hook;
    if (!o.workspace) return true;
    if (!same_allocator(o.workspace->base, hook)) return false;
    hook.ws = o.workspace;
    hook.recycling = true;
    workspace_forget_lent(o.workspace);
    return true;
}

/* Ends a render call's use of its workspace. */
struct RenderDone {
    morph_workspace *ws;
    ~RenderDone() {
        if (ws) workspace_forget_lent(ws);
    }
};

/* The caller's options that are out of range. */
static bool render_options_bad(const morph_render_options &o) {
    return enum_int(o.background) < MORPH_BG_TRANSPARENT || enum_int(o.background) > MORPH_BG_KEEP ||
           enum_int(o.quality) < MORPH_QUALITY_FAST || enum_int(o.quality) > MORPH_QUALITY_HIGH || o.threads < 0 ||
           enum_int(o.simd) < MORPH_SIMD_BEST || enum_int(o.simd) > MORPH_SIMD_AVX2 ||
           enum_int(o.path) < MORPH_PATH_LINEAR || enum_int(o.path) > MORPH_PATH_RIGID;
}

/* The caller's limit on the instruction sets (checked by render_options_bad). */
static void simd_limits(Frame &F, morph_simd limit) {
    F.sse2 = limit == MORPH_SIMD_BEST || limit >= MORPH_SIMD_SSE2;
    F.allow_avx2 = limit == MORPH_SIMD_BEST || limit >= MORPH_SIMD_AVX2;
    F.allow_avx512 = limit == MORPH_SIMD_BEST;
}

MORPH_API morph_status morph_render_frame(const morph_map *map, const morph_image *src, const morph_image *dst,
                                          morph_image *out, const morph_render_options *options) {
    if (!map) return MORPH_ERR_INVALID_ARGUMENT;
    int ss, ds, os, bs = 0;
    if (!image_ok(src, false, &ss) || !image_ok(dst, false, &ds) || !image_ok(out, true, &os)) return MORPH_ERR_IMAGE;
    morph_render_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    if (render_options_bad(o)) return MORPH_ERR_INVALID_ARGUMENT;
    if (o.background == MORPH_BG_IMAGE) {
        if (!image_ok(o.background_image, false, &bs)) return MORPH_ERR_IMAGE;
        if (o.background_image->width != out->width || o.background_image->height != out->height) return MORPH_ERR_IMAGE;
    }
    int rb = o.row_begin, re = o.row_end;
    if (rb == 0 && re == 0) re = out->height;
    if (rb < 0 || re > out->height || rb > re) return MORPH_ERR_INVALID_ARGUMENT;
    if (rb == re) return MORPH_OK;
    HookState hook;
    if (!render_hook(map, o, hook)) return MORPH_ERR_INVALID_ARGUMENT;
    RenderDone done{hook.ws};
    AllocScope scope(&hook);
    return guarded(nullptr, [&]() {
        Frame F;
        F.map = map;
        F.src = view_of(src, ss);
        F.dst = view_of(dst, ds);
        if (o.background == MORPH_BG_IMAGE) { F.bgimg = view_of(o.background_image, bs); F.have_bg = true; }
        F.out = out->data;
        F.ow = out->width;
        F.oh = out->height;
        F.ostride = os;
        F.och = out->channels;
        F.t = o.t >= 1 ? 1.0 : (o.t > 0 ? o.t : 0.0); /* NaN -> 0, +inf -> 1 */
        F.w = o.w >= 1 ? 1.0 : (o.w > 0 ? o.w : 0.0);
        F.bg = o.background;
        F.color = {(float)o.color[0] * o.color[3] / 255.f, (float)o.color[1] * o.color[3] / 255.f,
                   (float)o.color[2] * o.color[3] / 255.f, (float)o.color[3]};
        F.hq = o.quality == MORPH_QUALITY_HIGH;
        F.aa = !o.no_antialias;
        simd_limits(F, o.simd);
        F.path = o.path;
        F.path_info = o.path_info;
        morph_status s = frame_setup(F, rb, re, true);
        if (s != MORPH_OK) return s;
        return run_rows(F, rb, re, o.threads);
    });
}

/* A deformation's state after its warped layer: the vacated pixels (state 1: covered by the
 * source region more than by the edited one; 2: inside the edited region) and the base image
 * kept for their box and one pixel round it. */
namespace {
struct Vacated {
    mvec<unsigned char> state;
    size_t vacated = 0;
    int bx0 = 0, by0 = 0, bx1 = -1, by1 = -1, bw = 0, bh = 0;
    mvec<float> base;          /* premultiplied, 4 floats a pixel of the box */
    mvec<unsigned char> bstate;
};
} /* namespace */

/* Deformation, step 1: the warped layer (RGBA, coverage in alpha) of the image at t. */
static morph_status deform_layer(const morph_map *map, View src, int W, int H, double t, const morph_render_options &o,
                          mvec<unsigned char> &layer) {
    morph_image L = {layer.data(), W, H, W * 4, 4};
    Frame F;
    F.map = map;
    F.src = src;
    F.dst = F.src;
    F.out = L.data;
    F.ow = W;
    F.oh = H;
    F.ostride = W * 4;
    F.och = 4;
    F.t = t;
    F.w = 0;
    F.bg = MORPH_BG_TRANSPARENT;
    F.hq = o.quality == MORPH_QUALITY_HIGH;
    F.aa = !o.no_antialias;
    simd_limits(F, o.simd);
    F.deform = true;
    F.path = o.path;
    F.path_info = o.path_info;
    morph_status s = frame_setup(F, 0, H, true);
    if (s != MORPH_OK) return s;
    s = run_rows(F, 0, H, o.threads);
    if (s != MORPH_OK) return s;
    return MORPH_OK;
}

/* Deformation, step 3a: the vacated pixels and the base's box. The base differs from the image
 * only at vacated pixels, so it is kept for their box and one pixel round it (the fill's
 * boundary values); elsewhere it is the image: a full-size float copy costs more in page faults
 * than all the rest. */
static void vacated_area(View img, const mvec<float> &scov, const mvec<float> &tcov, int W, int H, Vacated &V) {
    mvec<unsigned char> &state = V.state;
    size_t &vacated = V.vacated;
    int &bx0 = V.bx0, &by0 = V.by0, &bx1 = V.bx1, &by1 = V.by1; /* box of the vacated pixels */
    state.assign((size_t)W * H, 0);
    vacated = 0;
    bx0 = W, by0 = H, bx1 = -1, by1 = -1;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            size_t i = (size_t)y * W + x;
            if (scov[i] > tcov[i] + 2e-3f) {
                state[i] = 1;
                vacated++;
                bx0 = std::min(bx0, x); bx1 = std::max(bx1, x);
                by0 = std::min(by0, y); by1 = std::max(by1, y);
            } else if (tcov[i] > 0.f) {
                state[i] = 2;
            }
        }
    /* The base differs from the image only at vacated pixels, so it is kept for their box
     * and one pixel round it (the fill's boundary values); elsewhere it is the image: a
     * full-size float copy costs more in page faults than all the rest. */
    if (bx1 < 0) bx0 = by0 = 0, bx1 = by1 = -1;
    else {
        bx0 = std::max(0, bx0 - 1); by0 = std::max(0, by0 - 1);
        bx1 = std::min(W - 1, bx1 + 1); by1 = std::min(H - 1, by1 + 1);
    }
    int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
    mvec<float> base((size_t)bw * bh * 4);
    mvec<unsigned char> bstate((size_t)bw * bh);
    for (int y = 0; y < bh; y++)
        for (int x = 0; x < bw; x++) {
            size_t j = (size_t)y * bw + x;
            Px c = fetch(img, x + bx0, y + by0);
            base[j * 4] = c.r;
            base[j * 4 + 1] = c.g;
            base[j * 4 + 2] = c.b;
            base[j * 4 + 3] = c.a;
            bstate[j] = state[(size_t)(y + by0) * W + (x + bx0)];
        }
    V.bw = bw;
    V.bh = bh;
    V.base.swap(base);
    V.bstate.swap(bstate);
}

/* Deformation, step 3b: the vacated pixels filled (inpainted from their surroundings, a colour,
 * a background image, or transparent). */
static void fill_vacated(Vacated &V, morph_fill fill, const morph_render_options &o, View bgimage) {
    const int bw = V.bw, bh = V.bh, bx0 = V.bx0, by0 = V.by0;
    const size_t vacated = V.vacated;
    mvec<float> &base = V.base;
    mvec<unsigned char> &bstate = V.bstate;
    Px fillc = {(float)o.color[0] * o.color[3] / 255.f, (float)o.color[1] * o.color[3] / 255.f,
                (float)o.color[2] * o.color[3] / 255.f, (float)o.color[3]};
    const View &bgv = bgimage;
    if (fill == MORPH_FILL_INPAINT) {
        if (vacated) inpaint(bw, bh, bstate, base);
    } else {
        for (size_t j = 0; j < bstate.size(); j++) {
            if (bstate[j] != 1) continue;
            Px c = fill == MORPH_FILL_COLOR ? fillc
                 : fill == MORPH_FILL_BACKGROUND ? fetch(bgv, (int)(j % bw) + bx0, (int)(j / bw) + by0)
                 : Px{0, 0, 0, 0};
            base[j * 4] = c.r; base[j * 4 + 1] = c.g; base[j * 4 + 2] = c.b; base[j * 4 + 3] = c.a;
        }
    }
}

/* Deformation, step 4: the warped pixels over the base, by the edited region's coverage; pixels
 * outside both regions are the image's. */
static void composite_deform(const morph_image *image, int is, morph_image *out, int os, const mvec<unsigned char> &layer,
                      const mvec<float> &tcov, const Vacated &V) {
    const int W = image->width, H = image->height, ch = image->channels;
    const View img = view_of(image, is);
    const mvec<unsigned char> &state = V.state;
    const int bw = V.bw, bx0 = V.bx0, by0 = V.by0, bx1 = V.bx1, by1 = V.by1;
    const mvec<float> &base = V.base;
    View lv = {layer.data(), W, H, W * 4, 4};
    for (int y = 0; y < H; y++) {
        unsigned char *orow = out->data + (size_t)y * os;
        for (int x = 0; x < W; x++) {
            size_t i = (size_t)y * W + x;
            float a = tcov[i];
            if (a <= 0.f && state[i] != 1) {
                std::memcpy(orow + (size_t)x * ch, image->data + (size_t)y * is + (size_t)x * ch, ch);
                continue;
            }
            if (a >= 1.f) {
                if (ch == 4) std::memcpy(orow + (size_t)x * 4, &layer[i * 4], 4);
                else store(orow + (size_t)x * ch, ch, fetch(lv, x, y));
                continue;
            }
            Px l = fetch(lv, x, y);
            float u = 1.f - a;
            Px b;
            if (x >= bx0 && x <= bx1 && y >= by0 && y <= by1) {
                size_t j = (size_t)(y - by0) * bw + (x - bx0);
                b = {base[j * 4], base[j * 4 + 1], base[j * 4 + 2], base[j * 4 + 3]};
            } else {
                b = fetch(img, x, y);
            }
            store(orow + (size_t)x * ch, ch, {l.r * a + b.r * u, l.g * a + b.g * u, l.b * a + b.b * u, l.a * a + b.a * u});
        }
    }
}

MORPH_API morph_status morph_render_deform(const morph_map *map, const morph_image *image, morph_image *out, morph_fill fill,
                                           const morph_render_options *options, double *ms_inpaint) {
    if (ms_inpaint) *ms_inpaint = 0;
    if (!map) return MORPH_ERR_INVALID_ARGUMENT;
    int is, os, bs = 0;
    if (!image_ok(image, false, &is) || !image_ok(out, true, &os)) return MORPH_ERR_IMAGE;
    if (out->width != image->width || out->height != image->height || out->channels != image->channels) return MORPH_ERR_IMAGE;
    if (out->data == image->data) return MORPH_ERR_INVALID_ARGUMENT;
    if (enum_int(fill) < MORPH_FILL_INPAINT || enum_int(fill) > MORPH_FILL_BACKGROUND) return MORPH_ERR_INVALID_ARGUMENT;
    morph_render_options o;
    std::memset(&o, 0, sizeof o);
    if (options) o = *options;
    if (render_options_bad(o)) return MORPH_ERR_INVALID_ARGUMENT;
    if (fill == MORPH_FILL_BACKGROUND) {
        if (!image_ok(o.background_image, false, &bs)) return MORPH_ERR_IMAGE;
        if (o.background_image->width != out->width || o.background_image->height != out->height) return MORPH_ERR_IMAGE;
    }
    {
        /* the buffers must not overlap */
        const unsigned char *a0 = image->data, *a1 = a0 + (size_t)is * (image->height - 1) + (size_t)image->width * image->channels;
        const unsigned char *b0 = out->data, *b1 = b0 + (size_t)os * (out->height - 1) + (size_t)out->width * out->channels;
        if (a0 < b1 && b0 < a1) return MORPH_ERR_INVALID_ARGUMENT;
    }
    HookState hook;
    if (!render_hook(map, o, hook)) return MORPH_ERR_INVALID_ARGUMENT;
    RenderDone done{hook.ws};
    AllocScope scope(&hook);
    return guarded(nullptr, [&]() {
        const int W = image->width, H = image->height;
        double t = std::isfinite(o.t) && o.t > 0 ? std::min(1.0, o.t) : 1.0;
        /* 1. the warped layer with coverage in alpha */
        mvec<unsigned char> layer((size_t)W * H * 4, 0);
        morph_status s = deform_layer(map, view_of(image, is), W, H, t, o, layer);
        if (s != MORPH_OK) return s;
        /* 2. coverage of the source region (t = 0) and of the edited region (t) */
        mvec<float> scov, tcov;
        s = coverage_map(map, 0.0, W, H, scov);
        if (s == MORPH_OK) s = coverage_map(map, t, W, H, tcov, o.path);
        if (s != MORPH_OK) return s;
        /* 3. the base: the image, with the vacated area (more source than edited coverage) filled
         * from the pixels outside both regions; the edited region is a no-flux wall for the fill */
        double tf = now_ms();
        Vacated V;
        vacated_area(view_of(image, is), scov, tcov, W, H, V);
        fill_vacated(V, fill, o, fill == MORPH_FILL_BACKGROUND ? view_of(o.background_image, bs) : view_of(image, is));
        if (ms_inpaint) *ms_inpaint = now_ms() - tf;
        /* 4. the warped pixels over the base, by the edited region's coverage */
        composite_deform(image, is, out, os, layer, tcov, V);
        return MORPH_OK;
    });
}

MORPH_API morph_status morph_mesh_export_size(const morph_map *map, int *num_vertices, int *num_triangles) {
    if (!map) return MORPH_ERR_INVALID_ARGUMENT;
    if (num_vertices) *num_vertices = (int)map->xy[0].size();
    if (num_triangles) *num_triangles = (int)map->tri[0].size() / 3;
    return MORPH_OK;
}

MORPH_API morph_status morph_mesh_export(const morph_map *map, double t, int src_w, int src_h, int dst_w, int dst_h,
                                         float *positions, float *uv_src, float *uv_dst, int vertex_capacity,
                                         uint32_t *indices, int triangle_capacity) {
    if (!map) return MORPH_ERR_INVALID_ARGUMENT;
    int nv = (int)map->xy[0].size(), nt = (int)map->tri[0].size() / 3;
    if ((uv_src && (src_w <= 0 || src_h <= 0)) || (uv_dst && (dst_w <= 0 || dst_h <= 0))) return MORPH_ERR_INVALID_ARGUMENT;
    if ((positions || uv_src || uv_dst) && vertex_capacity < nv) return MORPH_ERR_BUFFER_TOO_SMALL;
    if (indices && triangle_capacity < nt) return MORPH_ERR_BUFFER_TOO_SMALL;
    t = t >= 1 ? 1.0 : (t > 0 ? t : 0.0);
    for (int i = 0; i < nv; i++) {
        Vec2 a = map->xy[0][i], b = map->mapped[0][i];
        Vec2 p = t >= 1 ? b : lerp(a, b, t);
        if (positions) { positions[2 * i] = (float)p.x; positions[2 * i + 1] = (float)p.y; }
        if (uv_src) { uv_src[2 * i] = (float)(a.x / src_w); uv_src[2 * i + 1] = (float)(a.y / src_h); }
        if (uv_dst) { uv_dst[2 * i] = (float)(b.x / dst_w); uv_dst[2 * i + 1] = (float)(b.y / dst_h); }
    }
    if (indices)
        for (int k = 0; k < 3 * nt; k++) indices[k] = (uint32_t)map->tri[0][k];
    return MORPH_OK;
}

MORPH_API morph_status morph_mesh_export_path(const morph_map *map, double t, morph_path path, int src_w, int src_h,
                                              int dst_w, int dst_h, float *positions, float *uv_src, float *uv_dst,
                                              int vertex_capacity, uint32_t *indices, int triangle_capacity,
                                              morph_path_info *info) {
    if (info) std::memset(info, 0, sizeof *info);
    if (!map || enum_int(path) < MORPH_PATH_LINEAR || enum_int(path) > MORPH_PATH_RIGID) return MORPH_ERR_INVALID_ARGUMENT;
    if (positions && vertex_capacity < (int)map->xy[0].size()) return MORPH_ERR_BUFFER_TOO_SMALL;
    /* the uv coordinates and indices as the linear export gives them, then the path's positions */
    morph_status s = morph_mesh_export(map, t, src_w, src_h, dst_w, dst_h, path == MORPH_PATH_LINEAR ? positions : nullptr,
                                       uv_src, uv_dst, vertex_capacity, indices, triangle_capacity);
    if (s != MORPH_OK || (path == MORPH_PATH_LINEAR && !info)) return s;
    return positions_on_path(map, t, path, nullptr, positions, info);
}

} /* extern "C" */
