// morph - the command-line tool of the morph library.
//
//   morph frames  SRC.png DST.png C.morph -o DIR [--gif FILE] [--strip FILE] ...
//   morph deform  IMAGE.png EDIT.morph -o OUT.png [--fill inpaint|transparent|COLOR] [--gif FILE]
//   morph inspect C.morph [--json]
//   morph mesh    C.morph -o mesh.svg [--dense]
//   morph trace   IMAGE.png [B.png] [-o OUT.morph] [--threshold A] [--tolerance PX]
//   morph bench   SRC.png DST.png C.morph [--frames N]
// frames, deform, inspect and mesh take --auto: outlines traced from the images' alpha, paired
// and aligned, alone or added to a .morph file's features.
//
// Exit status: 0 success, 1 bad input (one line on stderr, FILE:LINE:COL where it applies),
// 2 bad usage. `morph COMMAND --help` describes each command.
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include "stb_image.h"
#include "stb_image_write.h"

#include "morph.h"
#include "gif.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <errno.h>
#include <sys/stat.h>
#include <unistd.h>

namespace {

// ---------------------------------------------------------------------------------------------
// Errors and messages

struct CliError {
    int code; // 1 bad input, 2 bad usage
    std::string msg;
};

std::string vformat(const char *fmt, va_list ap) {
    va_list ap2;
    va_copy(ap2, ap);
    int n = std::vsnprintf(nullptr, 0, fmt, ap2);
    va_end(ap2);
    if (n <= 0) return std::string();
    std::string s((size_t)n + 1, '\0');
    std::vsnprintf(&s[0], s.size(), fmt, ap);
    s.resize((size_t)n);
    return s;
}

std::string format(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    std::string s = vformat(fmt, ap);
    va_end(ap);
    return s;
}

const char *g_cmd = "morph"; // "morph frames" etc., for messages

[[noreturn]] void bad_input(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
[[noreturn]] void bad_input(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    std::string s = vformat(fmt, ap);
    va_end(ap);
    throw CliError{1, s};
}

[[noreturn]] void bad_usage(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
[[noreturn]] void bad_usage(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    std::string s = vformat(fmt, ap);
    va_end(ap);
    throw CliError{2, format("%s: %s (see `%s --help`)", g_cmd, s.c_str(), g_cmd)};
}

double now_ms() {
    using namespace std::chrono;
    return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

// ---------------------------------------------------------------------------------------------
// Command lines

struct OptSpec {
    const char *name;  // "--gif", "-o"
    const char *alias; // another spelling or nullptr
    bool takes_value;
};

struct Args {
    std::vector<std::string> pos;
    std::map<std::string, std::string> val;
    bool help = false;

    bool has(const char *name) const { return val.count(name) != 0; }
    const char *get(const char *name, const char *def = nullptr) const {
        auto it = val.find(name);
        return it == val.end() ? def : it->second.c_str();
    }
};

const OptSpec kMapSpecs[] = {
    {"--spacing", nullptr, true}, {"--max-area", nullptr, true}, {"--min-angle", nullptr, true},
    {"--mode", nullptr, true},    {"--no-repair", nullptr, false}, {"--quiet", "-q", false},
    {"--smooth", nullptr, false}, {"--smooth-iterations", nullptr, true}, {"--smooth-ms", nullptr, true},
};

Args parse_args(int argc, char **argv, int first, std::vector<OptSpec> spec) {
    spec.insert(spec.end(), std::begin(kMapSpecs), std::end(kMapSpecs));
    Args a;
    bool only_pos = false;
    for (int i = first; i < argc; ++i) {
        std::string arg = argv[i];
        if (only_pos || arg.size() < 2 || arg[0] != '-' || (arg[1] >= '0' && arg[1] <= '9')) {
            a.pos.push_back(arg);
            continue;
        }
        if (arg == "--") {
            only_pos = true;
            continue;
        }
        if (arg == "--help" || arg == "-h") {
            a.help = true;
            continue;
        }
        std::string name = arg, value;
        bool inline_value = false;
        size_t eq = arg.find('=');
        if (arg.compare(0, 2, "--") == 0 && eq != std::string::npos) {
            name = arg.substr(0, eq);
            value = arg.substr(eq + 1);
            inline_value = true;
        }
        const OptSpec *s = nullptr;
        for (const OptSpec &o : spec)
            if (name == o.name || (o.alias && name == o.alias)) s = &o;
        if (!s) bad_usage("unknown option %s", name.c_str());
        if (s->takes_value) {
            if (!inline_value) {
                if (i + 1 >= argc) bad_usage("%s needs a value", name.c_str());
                value = argv[++i];
            }
        } else if (inline_value) {
            bad_usage("%s takes no value", name.c_str());
        }
        a.val[s->name] = value;
    }
    return a;
}

double parse_double(const char *opt, const char *s, double lo, double hi) {
    char *end = nullptr;
    errno = 0;
    double v = std::strtod(s, &end);
    if (end == s || *end || errno == ERANGE || !std::isfinite(v)) bad_usage("%s: `%s` is not a number", opt, s);
    if (v < lo || v > hi) bad_usage("%s: %s is out of range [%g, %g]", opt, s, lo, hi);
    return v;
}

int parse_int(const char *opt, const char *s, int lo, int hi) {
    char *end = nullptr;
    errno = 0;
    long v = std::strtol(s, &end, 10);
    if (end == s || *end || errno == ERANGE) bad_usage("%s: `%s` is not a whole number", opt, s);
    if (v < lo || v > hi) bad_usage("%s: %s is out of range [%d, %d]", opt, s, lo, hi);
    return (int)v;
}

// COLOR: #rrggbb, #rrggbbaa, #rgb, r,g,b or r,g,b,a (0..255), or a few names.
bool parse_color(const char *s, unsigned char rgba[4]) {
    rgba[3] = 255;
    struct Named {
        const char *name;
        unsigned char c[3];
    };
    static const Named names[] = {{"white", {255, 255, 255}}, {"black", {0, 0, 0}},   {"gray", {128, 128, 128}},
                                  {"grey", {128, 128, 128}},  {"red", {255, 0, 0}},   {"green", {0, 128, 0}},
                                  {"blue", {0, 0, 255}},      {"magenta", {255, 0, 255}}};
    for (const Named &n : names)
        if (std::strcmp(s, n.name) == 0) {
            std::memcpy(rgba, n.c, 3);
            return true;
        }
    if (s[0] == '#') {
        size_t n = std::strlen(s + 1);
        if (n != 3 && n != 6 && n != 8) return false;
        unsigned v[8];
        for (size_t i = 0; i < n; ++i) {
            char c = s[1 + i];
            if (c >= '0' && c <= '9') v[i] = (unsigned)(c - '0');
            else if (c >= 'a' && c <= 'f') v[i] = (unsigned)(c - 'a' + 10);
            else if (c >= 'A' && c <= 'F') v[i] = (unsigned)(c - 'A' + 10);
            else return false;
        }
        if (n == 3) {
            for (int k = 0; k < 3; ++k) rgba[k] = (unsigned char)(v[k] * 17);
        } else {
            for (size_t k = 0; k < n / 2; ++k) rgba[k] = (unsigned char)(v[2 * k] * 16 + v[2 * k + 1]);
        }
        return true;
    }
    int c[4] = {0, 0, 0, 255};
    int k = 0;
    const char *p = s;
    while (k < 4) {
        char *end = nullptr;
        long v = std::strtol(p, &end, 10);
        if (end == p || v < 0 || v > 255) return false;
        c[k++] = (int)v;
        p = end;
        if (*p == 0) break;
        if (*p != ',') return false;
        ++p;
    }
    if (*p || k < 3) return false;
    for (int i = 0; i < 4; ++i) rgba[i] = (unsigned char)c[i];
    return true;
}

morph_map_options map_options(const Args &a) {
    morph_map_options o;
    std::memset(&o, 0, sizeof o);
    if (a.has("--spacing")) o.spacing = parse_double("--spacing", a.get("--spacing"), 0.05, 1e6);
    if (a.has("--max-area")) o.max_area = parse_double("--max-area", a.get("--max-area"), 1e-4, 1e12);
    if (a.has("--min-angle")) o.min_angle_deg = parse_double("--min-angle", a.get("--min-angle"), 1, 34);
    if (a.has("--mode")) {
        std::string m = a.get("--mode");
        if (m == "direct") o.mode = MORPH_MAP_DIRECT;
        else if (m == "disk") o.mode = MORPH_MAP_DISK;
        else bad_usage("--mode: `%s`, expected direct or disk", m.c_str());
    }
    if (a.has("--no-repair")) o.no_repair = 1;
    if (a.has("--smooth")) o.smooth = 1;
    if (a.has("--smooth-iterations"))
        o.smooth_iterations = (int)parse_double("--smooth-iterations", a.get("--smooth-iterations"), 1, 1e6);
    if (a.has("--smooth-ms")) o.smooth_ms = parse_double("--smooth-ms", a.get("--smooth-ms"), 1e-3, 1e9);
    return o;
}

const char *kMapHelp = "Map options (every command):\n"
                       "  --spacing PX        sample spacing along the constraints (default 8)\n"
                       "  --max-area PX2      largest dense triangle area (default spacing^2)\n"
                       "  --min-angle DEG     smallest dense triangle angle (default 25)\n"
                       "  --mode direct|disk  how each patch is mapped (default direct)\n"
                       "  --no-repair         fail on fold-overs instead of repairing them\n"
                       "  --smooth            smooth the map (no creases along the coarse edges; 4-7x the build time)\n"
                       "  --smooth-iterations N  smoothing iteration budget (default 30)\n"
                       "  --smooth-ms MS      smoothing time budget (default none)\n"
                       "  -q, --quiet         no progress or summary on stderr\n"
                       "  -h, --help          this text\n";

// ---------------------------------------------------------------------------------------------
// Progress on stderr: a bar on a terminal, plain lines otherwise, nothing with --quiet.

struct Progress {
    bool quiet, tty;
    const char *what;
    int total;
    int last_len = 0;
    Progress(bool q, const char *w, int n) : quiet(q), tty(isatty(2) != 0), what(w), total(n) {}
    void step(int done) {
        if (quiet) return;
        if (!tty) {
            std::fprintf(stderr, "%s: %s %d/%d\n", g_cmd, what, done, total);
            return;
        }
        const int width = 30;
        int fill = total > 0 ? done * width / total : width;
        char bar[width + 1];
        for (int i = 0; i < width; ++i) bar[i] = i < fill ? '#' : '.';
        bar[width] = 0;
        std::fprintf(stderr, "\r%s: %s [%s] %d/%d", g_cmd, what, bar, done, total);
        if (done >= total) std::fputc('\n', stderr);
        std::fflush(stderr);
    }
};

void note(bool quiet, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void note(bool quiet, const char *fmt, ...) {
    if (quiet) return;
    va_list ap;
    va_start(ap, fmt);
    std::string s = vformat(fmt, ap);
    va_end(ap);
    std::fprintf(stderr, "%s: %s\n", g_cmd, s.c_str());
}

// ---------------------------------------------------------------------------------------------
// Library objects with owners

struct ShapeDel {
    void operator()(morph_shape *s) const { morph_shape_destroy(s); }
};
struct MapDel {
    void operator()(morph_map *m) const { morph_map_destroy(m); }
};
using ShapePtr = std::unique_ptr<morph_shape, ShapeDel>;
using MapPtr = std::unique_ptr<morph_map, MapDel>;
struct WorkspaceDel {
    void operator()(morph_workspace *w) const { morph_workspace_destroy(w); }
};
// A render workspace: frame after frame takes its scratch from it instead of fresh memory.
using WorkspacePtr = std::unique_ptr<morph_workspace, WorkspaceDel>;
WorkspacePtr make_workspace() {
    morph_workspace *w = nullptr;
    if (morph_workspace_create(nullptr, &w) != MORPH_OK) return nullptr;
    return WorkspacePtr(w);
}

struct Image {
    std::vector<unsigned char> px; // RGBA
    int w = 0, h = 0;
    morph_image view() {
        morph_image v;
        v.data = px.data();
        v.width = w;
        v.height = h;
        v.stride = w * 4;
        v.channels = 4;
        return v;
    }
};

Image load_image(const std::string &path) {
    int w = 0, h = 0, n = 0;
    unsigned char *p = stbi_load(path.c_str(), &w, &h, &n, 4);
    if (!p) bad_input("%s: cannot read the image: %s", path.c_str(), stbi_failure_reason());
    Image im;
    im.w = w;
    im.h = h;
    im.px.assign(p, p + (size_t)w * (size_t)h * 4);
    stbi_image_free(p);
    return im;
}

void write_png(const std::string &path, const unsigned char *rgba, int w, int h) {
    if (!stbi_write_png(path.c_str(), w, h, 4, rgba, w * 4)) bad_input("%s: cannot write the PNG", path.c_str());
}

struct Loaded {
    ShapePtr src, dst;
    morph_file_info info;
};

// A `frame` file without `size`, read without an image: inspect and mesh can be told the size.
bool l_frame_size_missing(const morph_diagnostic &d) {
    return std::strstr(d.message, ": frame: ") != nullptr && std::strstr(d.message, "size") != nullptr;
}

Loaded load_morph(const std::string &path, int frame_w, int frame_h, bool size_option = false) {
    morph_shape *s = nullptr, *d = nullptr;
    morph_file_info info;
    morph_diagnostic diag;
    morph_status st = morph_parse_file(path.c_str(), frame_w, frame_h, nullptr, &s, &d, &info, &diag);
    if (st != MORPH_OK) {
        if (st == MORPH_ERR_PARSE)
            bad_input("%s:%s%s", path.c_str(), diag.message,
                      size_option && l_frame_size_missing(diag) ? " (here: --size W,H)" : "");
        if (diag.message[0]) bad_input("%s", diag.message);
        bad_input("%s: %s", path.c_str(), morph_status_string(st));
    }
    Loaded l;
    l.src.reset(s);
    l.dst.reset(d);
    l.info = info;
    return l;
}

// "file:line:col: message" for a diagnostic of a build or render call; the constraint's tag
// (its block's kind line) comes back as diag.line.
std::string diag_text(const std::string &path, morph_status st, const morph_diagnostic &diag) {
    const char *msg = diag.message[0] ? diag.message : morph_status_string(st);
    if (diag.line > 0 && diag.column > 0) return format("%s:%d:%d: %s", path.c_str(), diag.line, diag.column, msg);
    if (diag.line > 0) return format("%s:%d: %s", path.c_str(), diag.line, msg);
    return format("%s: %s", path.c_str(), msg);
}

struct Built {
    MapPtr map;
    morph_status status = MORPH_OK;
    morph_diagnostic diag;
    double ms = 0;
};

Built try_build(const Loaded &l, const morph_map_options &opt) {
    Built b;
    morph_map *m = nullptr;
    double t0 = now_ms();
    b.status = morph_map_build(l.src.get(), l.dst.get(), &opt, &m, &b.diag);
    b.ms = now_ms() - t0;
    b.map.reset(m);
    return b;
}

MapPtr build_map(const std::string &path, const Loaded &l, const morph_map_options &opt, bool quiet) {
    Built b = try_build(l, opt);
    if (b.status < 0) bad_input("%s", diag_text(path, b.status, b.diag).c_str());
    if (b.status == MORPH_PARTIAL) note(quiet, "%s: refinement stopped at a budget; the map is usable", path.c_str());
    note(quiet, "map built in %.1f ms", b.ms);
    return std::move(b.map);
}

void check_size(const std::string &mpath, const morph_file_info &info, const std::string &ipath, const Image &im,
                bool quiet) {
    if (info.has_size && (info.width != im.w || info.height != im.h))
        note(quiet, "note: %s says size %dx%d but %s is %dx%d", mpath.c_str(), info.width, info.height, ipath.c_str(),
             im.w, im.h);
}

void make_dir(const std::string &dir) {
    std::string cur;
    for (size_t i = 0; i <= dir.size(); ++i) {
        if (i == dir.size() || dir[i] == '/') {
            if (!cur.empty() && cur != "." && cur != "..") {
                struct stat sb;
                if (stat(cur.c_str(), &sb) != 0) {
                    if (mkdir(cur.c_str(), 0777) != 0 && errno != EEXIST)
                        bad_input("%s: cannot create the directory: %s", cur.c_str(), std::strerror(errno));
                } else if (!S_ISDIR(sb.st_mode)) {
                    bad_input("%s: exists and is not a directory", cur.c_str());
                }
            }
        }
        if (i < dir.size()) cur += dir[i];
    }
}

// ---------------------------------------------------------------------------------------------
// Tracing: outlines from the images' alpha, paired and aligned (`morph trace`, `--auto`)

std::vector<OptSpec> trace_specs() {
    return {{"--threshold", nullptr, true}, {"--tolerance", nullptr, true}, {"--min-area", nullptr, true},
            {"--channel", nullptr, true},   {"--invert", nullptr, false},   {"--pair-spacing", nullptr, true}};
}

const char *kTraceOptsHelp = "Tracing options (trace, and --auto):\n"
                             "  --threshold A       a pixel is inside when its channel is at least A, 1..255 (default 128)\n"
                             "  --tolerance PX      simplification tolerance, negative = none (default 0.25)\n"
                             "  --min-area PX2      outlines enclosing less are dropped (default 16)\n"
                             "  --channel N         the channel traced: 0 red, 1 green, 2 blue, 3 alpha (default 3)\n"
                             "  --invert            inside where the channel is below the threshold\n"
                             "  --pair-spacing PX   paired outlines: px between samples (default 4)\n";

struct TraceSetup {
    morph_trace_options opt;
    morph_pair_options pair;
    int channel = 3;
};

TraceSetup trace_setup(const Args &a) {
    TraceSetup t;
    std::memset(&t.opt, 0, sizeof t.opt);
    std::memset(&t.pair, 0, sizeof t.pair);
    if (a.has("--threshold")) t.opt.threshold = parse_int("--threshold", a.get("--threshold"), 1, 255);
    if (a.has("--tolerance")) {
        t.opt.tolerance = parse_double("--tolerance", a.get("--tolerance"), -1, 1e6);
        if (t.opt.tolerance == 0) t.opt.tolerance = 1e-300; // zero means none to simplify, not the default
    }
    if (a.has("--min-area")) t.opt.min_area = parse_double("--min-area", a.get("--min-area"), 1e-9, 1e18);
    if (a.has("--channel")) t.channel = parse_int("--channel", a.get("--channel"), 0, 3);
    if (a.has("--invert")) t.opt.invert = 1;
    if (a.has("--pair-spacing")) t.pair.spacing = parse_double("--pair-spacing", a.get("--pair-spacing"), 0.05, 1e6);
    return t;
}

ShapePtr new_shape() {
    morph_shape *s = nullptr;
    if (morph_shape_create(nullptr, &s) != MORPH_OK) throw std::bad_alloc();
    return ShapePtr(s);
}

ShapePtr trace_image(const std::string &path, Image &im, const TraceSetup &t, morph_trace_info *info) {
    ShapePtr s = new_shape();
    morph_image v = im.view();
    morph_diagnostic d;
    morph_status st = morph_trace(&v, t.channel, &t.opt, s.get(), info, &d);
    if (st != MORPH_OK) bad_input("%s: %s", path.c_str(), d.message[0] ? d.message : morph_status_string(st));
    return s;
}

// Traces a (and b; without b, a on both sides): the two traced shapes.
struct Traced {
    ShapePtr a, b;
    morph_trace_info ia, ib;
    double ms = 0;
};

Traced trace_pair_inputs(const std::string &pa, Image &a, const std::string *pb, Image *b, const TraceSetup &t) {
    Traced r;
    double t0 = now_ms();
    r.a = trace_image(pa, a, t, &r.ia);
    if (b) r.b = trace_image(*pb, *b, t, &r.ib);
    else r.ib = r.ia;
    r.ms = now_ms() - t0;
    return r;
}

// Pairs and aligns the traced outlines and appends them to src and dst.
void add_paired(const Traced &tr, const std::string &pa, const std::string *pb, const morph_pair_options &po,
                morph_shape *src, morph_shape *dst) {
    morph_diagnostic d;
    morph_status st = morph_pair_outlines(tr.a.get(), tr.b ? tr.b.get() : tr.a.get(), &po, src, dst, &d);
    if (st != MORPH_OK)
        bad_input("%s -> %s: %s", pa.c_str(), pb ? pb->c_str() : pa.c_str(), d.message[0] ? d.message : morph_status_string(st));
}

void add_traced(const std::string &pa, Image &a, const std::string *pb, Image *b, const TraceSetup &t,
                morph_shape *src, morph_shape *dst, bool quiet) {
    Traced tr = trace_pair_inputs(pa, a, pb, b, t);
    double t1 = now_ms();
    add_paired(tr, pa, pb, t.pair, src, dst);
    note(quiet, "traced %d outline%s (%d hole%s) from %s%s in %.1f ms, paired in %.1f ms", tr.ia.num_outlines,
         tr.ia.num_outlines == 1 ? "" : "s", tr.ia.num_holes, tr.ia.num_holes == 1 ? "" : "s", pa.c_str(),
         b ? format(" and %d from %s", tr.ib.num_outlines, pb->c_str()).c_str() : "", tr.ms, now_ms() - t1);
}

bool is_morph_file(const std::string &p) {
    return p.size() > 6 && (p.compare(p.size() - 6, 6, ".morph") == 0 || p.compare(p.size() - 6, 6, ".MORPH") == 0);
}

// The constraints of a command with --auto: the .morph given (if any) plus the outlines traced
// from the images (one image: the same outlines on both sides). Outlines of very different
// shapes sampled densely can fold a coarse triangle the build cannot repair (an ear of three
// samples on a convex stretch of the source against a straight or concave one in the target);
// unless --pair-spacing is given, other sample spacings are tried until a map builds.
Loaded auto_constraints(const std::string *mpath, const std::string &pa, Image &a, const std::string *pb, Image *b,
                        const Args &args, bool quiet) {
    TraceSetup t = trace_setup(args);
    Traced tr = trace_pair_inputs(pa, a, pb, b, t);
    morph_map_options mo = map_options(args);
    std::vector<double> spacings = {4, 6, 8, 3, 5, 10};
    if (args.has("--pair-spacing")) spacings.assign(1, t.pair.spacing);
    auto attempt = [&](double spacing) {
        Loaded l;
        if (mpath) {
            l = load_morph(*mpath, a.w, a.h);
        } else {
            l.src = new_shape();
            l.dst = new_shape();
            std::memset(&l.info, 0, sizeof l.info);
            l.info.version = 1;
        }
        morph_pair_options po = t.pair;
        po.spacing = spacing;
        add_paired(tr, pa, pb, po, l.src.get(), l.dst.get());
        l.info.num_constraints = morph_shape_count(l.src.get());
        return l;
    };
    std::string from = b ? format(" and %d from %s", tr.ib.num_outlines, pb->c_str()) : std::string();
    double t1 = now_ms();
    for (size_t k = 0; k < spacings.size(); ++k) {
        Loaded l = attempt(spacings[k]);
        Built bt;
        if (spacings.size() > 1) bt = try_build(l, mo);
        if (spacings.size() == 1 || bt.status != MORPH_ERR_FOLDOVER || k + 1 == spacings.size()) {
            note(quiet, "traced %d outline%s from %s%s in %.1f ms; paired at %g px spacing%s in %.1f ms",
                 tr.ia.num_outlines, tr.ia.num_outlines == 1 ? "" : "s", pa.c_str(), from.c_str(), tr.ms, spacings[k],
                 k ? format(" (after %zu that folded)", k).c_str() : "", now_ms() - t1);
            if (bt.status == MORPH_ERR_FOLDOVER) return attempt(spacings[0]);
            return l;
        }
    }
    return attempt(spacings[0]);
}

// A shape's outlines as .morph blocks (src from a, dst from b); `exact` when the pairs are
// sampled point for point.
std::string morph_text(const morph_shape *a, const morph_shape *b, bool exact) {
    std::string o;
    auto coord = [](double v) {
        std::string s = format("%.5f", v);
        while (!s.empty() && s.back() == '0') s.pop_back();
        if (!s.empty() && s.back() == '.') s.pop_back();
        return s == "-0" ? std::string("0") : s;
    };
    for (int i = 0; i < morph_shape_count(a); ++i) {
        const morph_shape *side[2] = {a, b};
        morph_kind k;
        int np = 0;
        morph_shape_get(a, i, &k, &np, nullptr, 0, nullptr, nullptr);
        o += format("%s%s\n", k == MORPH_HOLE ? "hole" : "boundary", exact ? " exact" : "");
        for (int s = 0; s < 2; ++s) {
            int n = 0;
            morph_shape_get(side[s], i, nullptr, &n, nullptr, 0, nullptr, nullptr);
            std::vector<double> xy((size_t)2 * n);
            morph_shape_get(side[s], i, nullptr, nullptr, xy.data(), n, nullptr, nullptr);
            o += s ? "  dst" : "  src";
            for (int j = 0; j < n; ++j) {
                if (j && j % 8 == 0) o += "\n     ";
                o += " " + coord(xy[2 * j]) + " " + coord(xy[2 * j + 1]);
            }
            o += "\n";
        }
    }
    return o;
}

void write_text(const char *path, const std::string &text) {
    if (!path) {
        std::fwrite(text.data(), 1, text.size(), stdout);
        return;
    }
    std::FILE *f = std::fopen(path, "wb");
    if (!f) bad_input("%s: cannot write: %s", path, std::strerror(errno));
    bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    ok = (std::fclose(f) == 0) && ok;
    if (!ok) bad_input("%s: cannot write", path);
}

const char *kTraceHelp =
    "usage: morph trace IMAGE.png [-o OUT.morph] [options]\n"
    "       morph trace A.png B.png -o PAIR.morph [options]\n"
    "\n"
    "Traces the outlines of an image's alpha channel (outer outlines as boundaries, their holes as\n"
    "holes, islands in holes as boundaries again), simplified without touching or crossing, and\n"
    "writes them as a .morph file with both sides the same, ready to edit. With two images, the\n"
    "outlines of A (src) and B (dst) are paired by nesting, area and position and each pair aligned\n"
    "(the start point and direction that twist the correspondence least), written as `exact` blocks\n"
    "with equal counts. Without -o the file goes to standard output.\n"
    "\n"
    "  -o, --out FILE          the .morph file\n";

int cmd_trace(int argc, char **argv) {
    g_cmd = "morph trace";
    std::vector<OptSpec> spec = {{"-o", "--out", true}};
    for (const OptSpec &o : trace_specs()) spec.push_back(o);
    Args a = parse_args(argc, argv, 2, spec);
    if (a.help) {
        std::fputs(kTraceHelp, stdout);
        std::fputs(kTraceOptsHelp, stdout);
        return 0;
    }
    if (a.pos.size() != 1 && a.pos.size() != 2) bad_usage("expected IMAGE.png or A.png B.png, got %zu file(s)", a.pos.size());
    bool quiet = a.has("--quiet");
    TraceSetup t = trace_setup(a);
    Image ia = load_image(a.pos[0]);
    std::string text = format("morph 1\n# traced from %s", a.pos[0].c_str());
    if (a.pos.size() == 2) text += format(" (src) and %s (dst)", a.pos[1].c_str());
    text += format("; threshold %d, channel %d\nsize %d %d\n", t.opt.threshold ? t.opt.threshold : 128, t.channel, ia.w, ia.h);
    if (a.pos.size() == 1) {
        morph_trace_info info;
        ShapePtr s = trace_image(a.pos[0], ia, t, &info);
        text += morph_text(s.get(), s.get(), false);
        note(quiet, "%d outline%s (%d hole%s, %d dropped under the area floor), %d points (%d traced)", info.num_outlines,
             info.num_outlines == 1 ? "" : "s", info.num_holes, info.num_holes == 1 ? "" : "s", info.num_dropped,
             info.num_points, info.num_traced_points);
    } else {
        Image ib = load_image(a.pos[1]);
        ShapePtr s = new_shape(), d = new_shape();
        add_traced(a.pos[0], ia, &a.pos[1], &ib, t, s.get(), d.get(), quiet);
        text += morph_text(s.get(), d.get(), true);
    }
    write_text(a.get("-o"), text);
    if (a.has("-o")) note(quiet, "wrote %s", a.get("-o"));
    return 0;
}

// ---------------------------------------------------------------------------------------------
// Pixels

// Straight-alpha RGBA over an opaque colour, into RGB or RGBA (alpha 255).
void composite(const unsigned char *rgba, int n, const unsigned char bg[3], unsigned char *out, int out_ch) {
    for (int i = 0; i < n; ++i) {
        const unsigned char *p = rgba + 4 * (size_t)i;
        unsigned char *q = out + (size_t)out_ch * (size_t)i;
        int a = p[3];
        for (int k = 0; k < 3; ++k) q[k] = (unsigned char)((p[k] * a + bg[k] * (255 - a) + 127) / 255);
        if (out_ch == 4) q[3] = 255;
    }
}

// Box-filtered downscale of RGBA by an integer-free factor, weighting colour by alpha.
void downscale(const unsigned char *src, int sw, int sh, unsigned char *dst, int dw, int dh) {
    for (int y = 0; y < dh; ++y) {
        double y0 = (double)y * sh / dh, y1 = (double)(y + 1) * sh / dh;
        for (int x = 0; x < dw; ++x) {
            double x0 = (double)x * sw / dw, x1 = (double)(x + 1) * sw / dw;
            double acc[4] = {0, 0, 0, 0}, wsum = 0;
            for (int j = (int)y0; j < std::min(sh, (int)std::ceil(y1)); ++j) {
                double wy = std::min(y1, j + 1.0) - std::max(y0, (double)j);
                for (int i = (int)x0; i < std::min(sw, (int)std::ceil(x1)); ++i) {
                    double wx = std::min(x1, i + 1.0) - std::max(x0, (double)i);
                    double wgt = wx * wy;
                    const unsigned char *p = src + ((size_t)j * sw + i) * 4;
                    double a = p[3] / 255.0;
                    for (int k = 0; k < 3; ++k) acc[k] += wgt * a * p[k];
                    acc[3] += wgt * a;
                    wsum += wgt;
                }
            }
            unsigned char *q = dst + ((size_t)y * dw + x) * 4;
            if (acc[3] > 0) {
                for (int k = 0; k < 3; ++k) q[k] = (unsigned char)std::lround(std::min(255.0, acc[k] / acc[3]));
            } else {
                q[0] = q[1] = q[2] = 0;
            }
            q[3] = (unsigned char)std::lround(std::min(255.0, 255.0 * acc[3] / (wsum > 0 ? wsum : 1)));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Shared by frames and deform: the time curve and the GIF

enum Ease { EASE_LINEAR, EASE_SMOOTH };

Ease parse_ease(const Args &a) {
    std::string e = a.get("--ease", "smooth");
    if (e == "linear") return EASE_LINEAR;
    if (e == "smooth") return EASE_SMOOTH;
    bad_usage("--ease: `%s`, expected linear or smooth", e.c_str());
}

double ease(Ease e, double s) { return e == EASE_SMOOTH ? s * s * (3 - 2 * s) : s; }

struct GifOut {
    gif_writer g;
    std::string path;
    std::vector<unsigned char> rgb;
    unsigned char bg[3] = {255, 255, 255};
    int delay = 4, hold = 50;
    bool open = false;

    void begin(const std::string &p, int w, int h, double fps, double hold_s) {
        path = p;
        delay = std::max(2, (int)std::lround(100.0 / fps));
        hold = std::max(delay, (int)std::lround(hold_s * 100.0));
        if (!gif_begin(&g, p.c_str(), w, h, 0)) bad_input("%s: cannot write the GIF", p.c_str());
        rgb.resize((size_t)w * (size_t)h * 3);
        open = true;
    }
    // The first and last frames are held so a looping animation shows both ends.
    void frame(const unsigned char *rgba, int w, int h, bool is_end) {
        composite(rgba, w * h, bg, rgb.data(), 3);
        if (!gif_frame(&g, rgb.data(), w * 3, 3, is_end ? hold : delay, nullptr))
            bad_input("%s: cannot write the GIF", path.c_str());
    }
    void end() {
        if (open && !gif_end(&g)) bad_input("%s: cannot write the GIF", path.c_str());
        open = false;
    }
    ~GifOut() {
        if (open) gif_end(&g);
    }
};

std::vector<OptSpec> gif_specs() {
    return {{"--gif", nullptr, true}, {"--fps", nullptr, true}, {"--hold", nullptr, true}};
}

// ---------------------------------------------------------------------------------------------
// morph frames

const char *kFramesHelp =
    "usage: morph frames SRC.png DST.png C.morph -o DIR [options]\n"
    "       morph frames SRC.png DST.png [C.morph] --auto -o DIR [options]\n"
    "\n"
    "Renders the morph from SRC (frame 0) to DST (the last frame) as DIR/frame_000.png ...\n"
    "-o may be left out when --gif or --strip is given. --auto traces the outlines of both\n"
    "images' alpha, pairs and aligns them, and adds them to C.morph's features (or uses them alone).\n"
    "\n"
    "  -o, --out DIR           directory for the frames (created if missing)\n"
    "  -n, --count N           number of frames, at least 2 (default 30)\n"
    "  --gif FILE              also write a looping animated GIF\n"
    "  --fps F                 GIF frame rate (default 25)\n"
    "  --hold S                GIF: seconds the first and last frames stay (default 0.6)\n"
    "  --strip FILE            also write a filmstrip PNG of 5 frames side by side\n"
    "                          (at shape parameters 0, 1/4, 1/2, 3/4, 1)\n"
    "  --ease linear|smooth    how the shape parameter advances over the frames (default smooth)\n"
    "  --dissolve A,B          colour goes from source to target between shape parameters A and B\n"
    "                          (default 0,1)\n"
    "  --background transparent|COLOR|dissolve\n"
    "                          outside the shape: nothing, a colour (#rrggbb or r,g,b), or both\n"
    "                          whole images cross-dissolved (default transparent)\n"
    "  --quality fast|high     high averages subsamples where the map shrinks (default high)\n"
    "  --threads N             render threads (default 1)\n"
    "  --path rigid|linear|both\n"
    "                          how the shape travels: rigid turns parts as-rigid-as-possible (no\n"
    "                          triangle folds at any frame), linear moves every point on a straight\n"
    "                          line, which squashes a part that turns; both draws each frame twice,\n"
    "                          rigid on the left and linear on the right (default rigid)\n";

// --path rigid|linear (default rigid); `both` is frames' own and is checked there.
morph_path parse_path(const Args &a, bool both_allowed = false) {
    std::string p = a.get("--path", "rigid");
    if (p == "rigid") return MORPH_PATH_RIGID;
    if (p == "linear") return MORPH_PATH_LINEAR;
    bad_usage("--path: `%s`, expected rigid%s linear", p.c_str(), both_allowed ? ", both or" : " or");
}

struct RenderSetup {
    morph_render_options ro;
    Ease ease_kind = EASE_SMOOTH;
    double dis_a = 0, dis_b = 1;
    unsigned char gif_bg[3] = {255, 255, 255};

    void at(double s, bool eased) { // s in [0, 1]: position in the sequence
        double t = eased ? ease(ease_kind, s) : s;
        ro.t = t;
        if (dis_b > dis_a) ro.w = std::min(1.0, std::max(0.0, (t - dis_a) / (dis_b - dis_a)));
        else ro.w = t < dis_a ? 0.0 : 1.0;
    }
};

void render_common(const Args &a, RenderSetup &rs) {
    std::memset(&rs.ro, 0, sizeof rs.ro);
    rs.ease_kind = parse_ease(a);
    std::string q = a.get("--quality", "high");
    if (q == "fast") rs.ro.quality = MORPH_QUALITY_FAST;
    else if (q == "high") rs.ro.quality = MORPH_QUALITY_HIGH;
    else bad_usage("--quality: `%s`, expected fast or high", q.c_str());
    if (a.has("--threads")) rs.ro.threads = parse_int("--threads", a.get("--threads"), 1, 256);
}

int cmd_frames(int argc, char **argv) {
    g_cmd = "morph frames";
    std::vector<OptSpec> spec = {{"-o", "--out", true},        {"-n", "--count", true},    {"--strip", nullptr, true},
                                 {"--ease", nullptr, true},    {"--dissolve", nullptr, true},
                                 {"--background", nullptr, true}, {"--quality", nullptr, true},
                                 {"--threads", nullptr, true}, {"--path", nullptr, true}};
    for (const OptSpec &o : gif_specs()) spec.push_back(o);
    spec.push_back({"--auto", nullptr, false});
    for (const OptSpec &o : trace_specs()) spec.push_back(o);
    Args a = parse_args(argc, argv, 2, spec);
    if (a.help) {
        std::fputs(kFramesHelp, stdout);
        std::fputs(kMapHelp, stdout);
        std::fputs(kTraceOptsHelp, stdout);
        return 0;
    }
    const bool autom = a.has("--auto");
    if (autom && a.pos.size() != 2 && a.pos.size() != 3)
        bad_usage("--auto: expected SRC.png DST.png [C.morph], got %zu file(s)", a.pos.size());
    if (!autom && a.pos.size() != 3) bad_usage("expected SRC.png DST.png C.morph (or --auto), got %zu file(s)", a.pos.size());
    if (!a.has("-o") && !a.has("--gif") && !a.has("--strip")) bad_usage("nothing to write: give -o DIR, --gif or --strip");
    bool quiet = a.has("--quiet");
    int n = a.has("-n") ? parse_int("-n", a.get("-n"), 2, 100000) : 30;
    RenderSetup rs;
    render_common(a, rs);
    const bool both = std::string(a.get("--path", "")) == "both";
    rs.ro.path = both ? MORPH_PATH_RIGID : parse_path(a, true);
    morph_path_info path_info;
    rs.ro.path_info = &path_info;
    int corrected = 0, still_folded = 0; /* frames the rigid path had to unfold, and any it could not */
    if (a.has("--dissolve")) {
        const char *d = a.get("--dissolve");
        double x, y;
        char tail;
        if (std::sscanf(d, "%lf,%lf%c", &x, &y, &tail) != 2 || !(x >= 0 && y <= 1 && x <= y))
            bad_usage("--dissolve: `%s`, expected A,B with 0 <= A <= B <= 1", d);
        rs.dis_a = x;
        rs.dis_b = y;
    }
    std::string bgs = a.get("--background", "transparent");
    if (bgs == "transparent") {
        rs.ro.background = MORPH_BG_TRANSPARENT;
    } else if (bgs == "dissolve") {
        rs.ro.background = MORPH_BG_DISSOLVE;
    } else {
        if (!parse_color(bgs.c_str(), rs.ro.color))
            bad_usage("--background: `%s`, expected transparent, dissolve, #rrggbb or r,g,b", bgs.c_str());
        rs.ro.background = MORPH_BG_COLOR;
        std::memcpy(rs.gif_bg, rs.ro.color, 3);
    }
    double fps = a.has("--fps") ? parse_double("--fps", a.get("--fps"), 1, 100) : 25;
    double hold = a.has("--hold") ? parse_double("--hold", a.get("--hold"), 0, 60) : 0.6;
    morph_map_options mo = map_options(a);

    const std::string &sp = a.pos[0], &dp = a.pos[1];
    const std::string mp = a.pos.size() == 3 ? a.pos[2] : sp + " -> " + dp + " (traced)";
    Image src = load_image(sp), dst = load_image(dp);
    Loaded l = autom ? auto_constraints(a.pos.size() == 3 ? &a.pos[2] : nullptr, sp, src, &dp, &dst, a, quiet)
                     : load_morph(mp, src.w, src.h);
    check_size(mp, l.info, sp, src, quiet);
    MapPtr map = build_map(mp, l, mo, quiet);

    // with --path both, each frame is the rigid one and the linear one side by side
    const int IW = std::max(src.w, dst.w), H = std::max(src.h, dst.h), gap = both ? 8 : 0; /* the strip copies at IW + 8 */
    const int W = both ? 2 * IW + gap : IW;
    Image out;
    out.w = W;
    out.h = H;
    out.px.assign((size_t)W * (size_t)H * 4, 0);
    morph_image sv = src.view(), dv = dst.view(), ov = out.view();
    morph_image right = ov;
    if (both) {
        ov.width = right.width = IW;
        right.data += (size_t)(IW + gap) * 4;
    }
    WorkspacePtr ws = make_workspace();
    rs.ro.workspace = ws.get();

    auto render = [&](double s, bool eased) {
        rs.at(s, eased);
        morph_status st = morph_render_frame(map.get(), &sv, &dv, &ov, &rs.ro);
        if (st < 0) bad_input("%s: rendering failed: %s", mp.c_str(), morph_status_string(st));
        if (both) {
            morph_render_options lin = rs.ro;
            lin.path = MORPH_PATH_LINEAR;
            lin.path_info = nullptr;
            st = morph_render_frame(map.get(), &sv, &dv, &right, &lin);
            if (st < 0) bad_input("%s: rendering failed: %s", mp.c_str(), morph_status_string(st));
        }
        if (path_info.inverted_before > 0) {
            ++corrected;
            note(quiet, "t = %.3f: %d triangle%s folded, %d vertices moved to unfold them%s", rs.ro.t,
                 path_info.inverted_before, path_info.inverted_before == 1 ? "" : "s", path_info.corrected_vertices,
                 path_info.inverted ? format(", %d still folded", path_info.inverted).c_str() : "");
        }
        still_folded += path_info.inverted > 0;
    };

    std::string dir = a.get("-o", "");
    if (!dir.empty()) make_dir(dir);
    GifOut gif;
    if (a.has("--gif")) {
        std::memcpy(gif.bg, rs.gif_bg, 3);
        gif.begin(a.get("--gif"), W, H, fps, hold);
    }
    double t_render = 0;
    if (!dir.empty() || a.has("--gif")) {
        int digits = 3;
        for (int m = n - 1; m >= 1000; m /= 10) ++digits;
        Progress pr(quiet, "frame", n);
        for (int k = 0; k < n; ++k) {
            double t0 = now_ms();
            render((double)k / (n - 1), true);
            t_render += now_ms() - t0;
            if (!dir.empty()) write_png(format("%s/frame_%0*d.png", dir.c_str(), digits, k), out.px.data(), W, H);
            if (gif.open) gif.frame(out.px.data(), W, H, k == 0 || k == n - 1);
            pr.step(k + 1);
        }
        gif.end();
        if (!dir.empty())
            note(quiet, "wrote %s/frame_%0*d.png .. frame_%0*d.png (%.1f ms per frame)", dir.c_str(), digits, 0, digits,
                 n - 1, t_render / n);
        if (a.has("--gif")) note(quiet, "wrote %s", a.get("--gif"));
    }
    if (a.has("--strip")) {
        // with --path both, two rows: the rigid frames above the linear ones
        const int count = 5, gap = 6, max_w = 1600, rows = both ? 2 : 1;
        int fw = IW, fh = H;
        if (count * IW + (count - 1) * gap > max_w) {
            fw = std::max(1, (max_w - (count - 1) * gap) / count);
            fh = std::max(1, (int)std::lround((double)H * fw / IW));
        }
        int sw = count * fw + (count - 1) * gap, sh = rows * fh + (rows - 1) * gap;
        std::vector<unsigned char> strip((size_t)sw * (size_t)sh * 4, 0), small((size_t)fw * (size_t)fh * 4),
            half((size_t)IW * (size_t)H * 4);
        for (int k = 0; k < count; ++k) {
            render((double)k / (count - 1), false); // evenly spaced shape parameters, whatever the easing
            for (int r = 0; r < rows; ++r) {
                for (int y = 0; y < H; ++y) // this row's frame, on its own
                    std::memcpy(&half[(size_t)y * IW * 4], &out.px[((size_t)y * W + (size_t)r * (IW + 8)) * 4], (size_t)IW * 4);
                const unsigned char *px = half.data();
                if (fw != IW) {
                    downscale(half.data(), IW, H, small.data(), fw, fh);
                    px = small.data();
                }
                for (int y = 0; y < fh; ++y)
                    std::memcpy(&strip[((size_t)(y + r * (fh + gap)) * sw + (size_t)k * (fw + gap)) * 4], px + (size_t)y * fw * 4,
                                (size_t)fw * 4);
            }
        }
        write_png(a.get("--strip"), strip.data(), sw, sh);
        note(quiet, "wrote %s", a.get("--strip"));
    }
    if (corrected) note(quiet, "%d frame%s unfolded by the rigid path's correction%s", corrected, corrected == 1 ? "" : "s",
                        still_folded ? format(", %d still folded", still_folded).c_str() : "");
    return 0;
}

// ---------------------------------------------------------------------------------------------
// morph deform

const char *kDeformHelp =
    "usage: morph deform IMAGE.png EDIT.morph -o OUT.png [options]\n"
    "       morph deform IMAGE.png [EDIT.morph] --auto [--target B.png] -o OUT.png [options]\n"
    "\n"
    "Applies an edit to one image: each constraint's src is where a feature is, its dst where it\n"
    "goes. The area the shape leaves is filled as --fill says. --auto adds the outlines traced\n"
    "from IMAGE's alpha: kept where they are, or moved onto B.png's outlines with --target.\n"
    "\n"
    "  -o, --out OUT.png       the edited image\n"
    "  --fill inpaint|transparent|COLOR\n"
    "                          the vacated area: smooth fill from its surroundings (default),\n"
    "                          nothing, or a colour (#rrggbb or r,g,b)\n"
    "  --gif FILE              also write a GIF of the edit going from before to after\n"
    "  -n, --count N           GIF frames, at least 2 (default 30)\n"
    "  --fps F, --hold S       GIF frame rate (default 25) and end hold in seconds (default 0.6)\n"
    "  --ease linear|smooth    GIF timing (default smooth)\n"
    "  --quality fast|high     (default high)\n"
    "  --threads N             render threads (default 1)\n";

int cmd_deform(int argc, char **argv) {
    g_cmd = "morph deform";
    std::vector<OptSpec> spec = {{"-o", "--out", true},     {"--fill", nullptr, true},    {"-n", "--count", true},
                                 {"--ease", nullptr, true}, {"--quality", nullptr, true}, {"--threads", nullptr, true}};
    for (const OptSpec &o : gif_specs()) spec.push_back(o);
    spec.push_back({"--auto", nullptr, false});
    spec.push_back({"--target", nullptr, true});
    for (const OptSpec &o : trace_specs()) spec.push_back(o);
    Args a = parse_args(argc, argv, 2, spec);
    if (a.help) {
        std::fputs(kDeformHelp, stdout);
        std::fputs(kMapHelp, stdout);
        std::fputs(kTraceOptsHelp, stdout);
        return 0;
    }
    const bool autom = a.has("--auto");
    if (a.has("--target") && !autom) bad_usage("--target goes with --auto");
    if (autom && (a.pos.size() < 1 || a.pos.size() > 2))
        bad_usage("--auto: expected IMAGE.png [EDIT.morph], got %zu file(s)", a.pos.size());
    if (autom && a.pos.size() == 1 && !a.has("--target")) bad_usage("--auto: nothing to edit: give EDIT.morph or --target B.png");
    if (!autom && a.pos.size() != 2) bad_usage("expected IMAGE.png EDIT.morph, got %zu file(s)", a.pos.size());
    if (!a.has("-o") && !a.has("--gif")) bad_usage("nothing to write: give -o OUT.png (and/or --gif FILE)");
    bool quiet = a.has("--quiet");
    int n = a.has("-n") ? parse_int("-n", a.get("-n"), 2, 100000) : 30;
    if (a.has("-n") && !a.has("--gif")) bad_usage("-n counts GIF frames: give --gif FILE too");
    RenderSetup rs;
    render_common(a, rs);
    morph_fill fill = MORPH_FILL_INPAINT;
    std::string fs = a.get("--fill", "inpaint");
    if (fs == "inpaint") fill = MORPH_FILL_INPAINT;
    else if (fs == "transparent") fill = MORPH_FILL_TRANSPARENT;
    else if (parse_color(fs.c_str(), rs.ro.color)) fill = MORPH_FILL_COLOR;
    else bad_usage("--fill: `%s`, expected inpaint, transparent, #rrggbb or r,g,b", fs.c_str());
    double fps = a.has("--fps") ? parse_double("--fps", a.get("--fps"), 1, 100) : 25;
    double hold = a.has("--hold") ? parse_double("--hold", a.get("--hold"), 0, 60) : 0.6;
    morph_map_options mo = map_options(a);

    const std::string &ip = a.pos[0];
    const std::string tp = a.get("--target", "");
    const std::string mp = a.pos.size() == 2 ? a.pos[1] : ip + " -> " + tp + " (traced)";
    Image img = load_image(ip), target;
    if (!tp.empty()) target = load_image(tp);
    Loaded l = autom ? auto_constraints(a.pos.size() == 2 ? &a.pos[1] : nullptr, ip, img, tp.empty() ? nullptr : &tp,
                                        tp.empty() ? nullptr : &target, a, quiet)
                     : load_morph(mp, img.w, img.h);
    check_size(mp, l.info, ip, img, quiet);
    MapPtr map = build_map(mp, l, mo, quiet);

    Image out;
    out.w = img.w;
    out.h = img.h;
    out.px.assign(img.px.size(), 0);
    morph_image iv = img.view(), ov = out.view();
    WorkspacePtr ws = make_workspace();
    rs.ro.workspace = ws.get();
    auto render = [&](double t) {
        double ms = 0;
        if (t <= 0) { // before the edit; the library reads t = 0 as "the whole edit" (its zero default)
            std::memcpy(out.px.data(), img.px.data(), img.px.size());
            return ms;
        }
        rs.ro.t = t;
        morph_status st = morph_render_deform(map.get(), &iv, &ov, fill, &rs.ro, &ms);
        if (st < 0) bad_input("%s: rendering the edit failed: %s", mp.c_str(), morph_status_string(st));
        return ms;
    };
    if (a.has("-o")) {
        double t0 = now_ms();
        double ms_fill = render(1.0);
        write_png(a.get("-o"), out.px.data(), out.w, out.h);
        note(quiet, "wrote %s (%.1f ms, fill %.1f ms)", a.get("-o"), now_ms() - t0, ms_fill);
    }
    if (a.has("--gif")) {
        GifOut gif;
        gif.begin(a.get("--gif"), out.w, out.h, fps, hold);
        Progress pr(quiet, "frame", n);
        for (int k = 0; k < n; ++k) {
            render(ease(rs.ease_kind, (double)k / (n - 1)));
            gif.frame(out.px.data(), out.w, out.h, k == 0 || k == n - 1);
            pr.step(k + 1);
        }
        gif.end();
        note(quiet, "wrote %s", a.get("--gif"));
    }
    return 0;
}

// ---------------------------------------------------------------------------------------------
// morph inspect

const char *kInspectHelp =
    "usage: morph inspect C.morph [--json] [--size W,H]\n"
    "       morph inspect [C.morph] A.png [B.png] --auto [--json]\n"
    "\n"
    "Reads the file, builds the map and prints its figures; exit status 1 when either fails.\n"
    "--auto adds the outlines traced from A's (and B's) alpha, paired and aligned.\n"
    "\n"
    "  --json                  one JSON object on stdout (status, code and message on an error)\n"
    "  --size W,H              the image size for a `frame` file without a size line\n"
    "  --path rigid|linear     the in-between path whose folds are counted over 64 steps (default\n"
    "                          rigid, as morph frames draws)\n";

std::string json_str(const char *s) {
    std::string o = "\"";
    for (const unsigned char *p = (const unsigned char *)s; *p; ++p) {
        if (*p == '"' || *p == '\\') {
            o += '\\';
            o += (char)*p;
        } else if (*p < 0x20) {
            o += format("\\u%04x", *p);
        } else {
            o += (char)*p;
        }
    }
    return o + "\"";
}

std::string json_num(double v) { return std::isfinite(v) ? format("%.6g", v) : std::string("null"); }

void parse_size_opt(const Args &a, int *w, int *h) {
    *w = *h = 0;
    if (!a.has("--size")) return;
    const char *s = a.get("--size");
    char sep, tail;
    if (std::sscanf(s, "%d%c%d%c", w, &sep, h, &tail) != 3 || (sep != ',' && sep != 'x') || *w < 1 || *h < 1)
        bad_usage("--size: `%s`, expected W,H", s);
}

const char *side_name(int s) { return s == MORPH_SRC ? "src" : s == MORPH_DST ? "dst" : nullptr; }

// The files of inspect and mesh with --auto: one .morph (optional) and one or two images.
struct AutoFiles {
    const std::string *morph = nullptr;
    std::vector<std::string> images;
    std::string label;
    Image a, b;
    Loaded load(const Args &args, bool quiet) {
        a = load_image(images[0]);
        if (images.size() == 2) b = load_image(images[1]);
        return auto_constraints(morph, images[0], a, images.size() == 2 ? &images[1] : nullptr,
                                images.size() == 2 ? &b : nullptr, args, quiet);
    }
};

AutoFiles auto_files(const Args &a) {
    AutoFiles f;
    for (const std::string &p : a.pos) {
        if (is_morph_file(p)) {
            if (f.morph) bad_usage("--auto: two .morph files");
            f.morph = &p;
        } else {
            f.images.push_back(p);
        }
    }
    if (f.images.empty() || f.images.size() > 2)
        bad_usage("--auto: expected [C.morph] A.png [B.png], got %zu image(s)", f.images.size());
    f.label = f.morph ? *f.morph : f.images[0] + (f.images.size() == 2 ? " -> " + f.images[1] : "") + " (traced)";
    return f;
}

// Errors of inspect are reported here rather than thrown so that --json can describe them.
int inspect_error(bool json, morph_status st, const std::string &line, const morph_diagnostic *d) {
    if (json) {
        std::string o = format("{\"status\": \"error\", \"code\": %d, \"error\": %s, \"message\": %s", (int)st,
                               json_str(morph_status_string(st)).c_str(), json_str(line.c_str()).c_str());
        if (d && d->line > 0) o += format(", \"line\": %d", d->line);
        if (d && d->line > 0 && d->column > 0) o += format(", \"column\": %d", d->column);
        if (d && d->constraint >= 0) o += format(", \"constraint\": %d", d->constraint);
        if (d && side_name(d->side)) o += format(", \"side\": \"%s\"", side_name(d->side));
        if (d && d->inverted_count > 0) o += format(", \"inverted_count\": %d", d->inverted_count);
        if (d && d->suggest_sample >= 0)
            o += format(", \"suggest\": {\"sample\": %d, \"x\": %.17g, \"y\": %.17g}", d->suggest_sample, d->suggest_x,
                        d->suggest_y);
        std::printf("%s}\n", o.c_str());
    }
    std::fprintf(stderr, "%s\n", line.c_str());
    return 1;
}

int cmd_inspect_with(const Args &a, Loaded &l, const std::string &mp);

int inspect_auto(const Args &a) {
    AutoFiles f = auto_files(a);
    Loaded l = f.load(a, a.has("--quiet") || a.has("--json"));
    return cmd_inspect_with(a, l, f.label);
}

int cmd_inspect(int argc, char **argv) {
    g_cmd = "morph inspect";
    std::vector<OptSpec> spec = {{"--json", nullptr, false}, {"--size", nullptr, true}, {"--auto", nullptr, false}, {"--path", nullptr, true}};
    for (const OptSpec &o : trace_specs()) spec.push_back(o);
    Args a = parse_args(argc, argv, 2, spec);
    if (a.help) {
        std::fputs(kInspectHelp, stdout);
        std::fputs(kMapHelp, stdout);
        std::fputs(kTraceOptsHelp, stdout);
        return 0;
    }
    if (a.has("--auto")) return inspect_auto(a);
    if (a.pos.size() != 1) bad_usage("expected one C.morph file, got %zu", a.pos.size());
    bool json = a.has("--json");
    (void)parse_path(a); // a bad path is bad usage before the file is read
    int fw, fh;
    parse_size_opt(a, &fw, &fh);
    (void)map_options(a); // bad options are bad usage before the file is read
    const std::string &mp = a.pos[0];

    morph_shape *s = nullptr, *d = nullptr;
    morph_file_info info;
    morph_diagnostic diag;
    morph_status st = morph_parse_file(mp.c_str(), fw, fh, nullptr, &s, &d, &info, &diag);
    if (st != MORPH_OK) {
        std::string line = st == MORPH_ERR_PARSE ? mp + ":" + diag.message
                           : diag.message[0]     ? std::string(diag.message)
                                                 : mp + ": " + morph_status_string(st);
        if (st == MORPH_ERR_PARSE && l_frame_size_missing(diag)) line += " (here: --size W,H)";
        return inspect_error(json, st, line, &diag);
    }
    Loaded l;
    l.src.reset(s);
    l.dst.reset(d);
    l.info = info;
    return cmd_inspect_with(a, l, mp);
}

// Builds the map of l and prints its figures.
int cmd_inspect_with(const Args &a, Loaded &l, const std::string &mp) {
    const bool json = a.has("--json");
    const morph_path path = parse_path(a);
    const morph_file_info &info = l.info;
    morph_map_options mo = map_options(a);
    Built b = try_build(l, mo);
    if (b.status < 0) return inspect_error(json, b.status, diag_text(mp, b.status, b.diag), &b.diag);

    morph_map_info mi;
    morph_map_get_info(b.map.get(), &mi);
    // the path's folds over 64 steps: what a frame draws (inverted), what the rigid fit folded
    // before its correction (before), and the steps that needed the correction
    int inter_max = 0, before_max = 0, corrected_steps = 0;
    double inter_t = 0;
    for (int k = 0; k <= 64; ++k) {
        morph_path_info pi;
        morph_status ps = morph_map_positions_at(b.map.get(), k / 64.0, path, nullptr, 0, &pi);
        if (ps != MORPH_OK) return inspect_error(json, ps, mp + ": the in-between path failed: " + morph_status_string(ps), nullptr);
        if (pi.inverted > inter_max) {
            inter_max = pi.inverted;
            inter_t = k / 64.0;
        }
        before_max = std::max(before_max, pi.inverted_before);
        corrected_steps += path == MORPH_PATH_RIGID && pi.inverted_before > 0;
    }
    const char *path_name = path == MORPH_PATH_RIGID ? "rigid" : "linear";
    if (json) {
        std::string o = "{";
        o += format("\"status\": \"ok\", \"partial\": %s, ", b.status == MORPH_PARTIAL ? "true" : "false");
        o += format("\"constraints\": %d, \"coarse_vertices\": %d, \"coarse_triangles\": %d, ", mi.num_constraints,
                    mi.num_samples, mi.num_coarse_triangles);
        o += format("\"patches\": %d, \"polygon_patches\": %d, \"mean_value_patches\": %d, \"affine_patches\": %d, ",
                    mi.num_patches, mi.num_polygon_patches, mi.num_mean_value_patches, mi.num_affine_patches);
        o += format("\"inverted_coarse\": %d, \"repair\": {\"L0\": %d, \"L1\": %d, \"L2\": %d, \"L3\": %d, \"L4\": %d}, ",
                    mi.inverted_coarse, mi.repaired_by_layer[0], mi.repaired_by_layer[1], mi.repaired_by_layer[2],
                    mi.repaired_by_layer[3], mi.repaired_by_layer[4]);
        o += format("\"dense_vertices_src\": %d, \"dense_vertices_dst\": %d, \"dense_triangles_src\": %d, "
                    "\"dense_triangles_dst\": %d, \"inverted_dense\": %d, \"frame_triangles\": %d, ",
                    mi.num_dense_vertices[0], mi.num_dense_vertices[1], mi.num_dense_triangles[0],
                    mi.num_dense_triangles[1], mi.inverted_dense, mi.num_frame_triangles);
        o += "\"max_feature_error_px\": " + json_num(mi.max_feature_error) + ", ";
        o += "\"conformal_distortion_mean\": " + json_num(mi.conformal_mean) + ", ";
        o += "\"conformal_distortion_max\": " + json_num(mi.conformal_max) + ", ";
        o += "\"area_distortion_max\": " + json_num(mi.area_distortion_max) + ", ";
        o += "\"crease_p95\": " + json_num(mi.crease_p95) + ", \"crease_max\": " + json_num(mi.crease_max) + ", ";
        o += "\"symmetric_dirichlet\": " + json_num(mi.symmetric_dirichlet) + ", ";
        o += format("\"smooth_iterations\": %d, \"smooth_ms\": %s, ", mi.smooth_iterations, json_num(mi.smooth_ms).c_str());
        o += format("\"path\": \"%s\", \"inverted_intermediate_max\": %d, \"inverted_intermediate_t\": %s, "
                    "\"inverted_intermediate_before_correction_max\": %d, \"corrected_steps\": %d, ",
                    path_name, inter_max, json_num(inter_t).c_str(), before_max, corrected_steps);
        o += format("\"cg_iterations\": %d, \"cg_max_residual\": %s, ", mi.cg_iterations,
                    json_num(mi.cg_max_residual).c_str());
        o += "\"build_ms\": " + json_num(b.ms) + ", ";
        o += "\"ms\": {\"sampling\": " + json_num(mi.ms_sampling) + ", \"coarse\": " + json_num(mi.ms_coarse) +
             ", \"dense\": " + json_num(mi.ms_dense) + ", \"solve\": " + json_num(mi.ms_solve) +
             ", \"solve_assembly\": " + json_num(mi.ms_assembly) +
             ", \"compose\": " + json_num(mi.ms_compose) + ", \"total\": " + json_num(mi.ms_total) + "}, ";
        o += format("\"bytes\": %zu", mi.bytes);
        std::printf("%s}\n", o.c_str());
        return 0;
    }
    std::printf("%s: ok%s\n", mp.c_str(), b.status == MORPH_PARTIAL ? " (refinement stopped at a budget)" : "");
    std::printf("  constraints            %d%s\n", mi.num_constraints, info.frame ? " (with the frame)" : "");
    std::printf("  coarse mesh            %d vertices, %d triangles, %d patches (%d polygon", mi.num_samples,
                mi.num_coarse_triangles, mi.num_patches, mi.num_polygon_patches);
    if (mi.num_affine_patches) std::printf(", %d affine where the disk composite folded", mi.num_affine_patches);
    std::printf(")\n");
    std::printf("  inverted before repair %d", mi.inverted_coarse);
    if (mi.inverted_coarse)
        std::printf("  (repaired by layer L0..L4: %d %d %d %d %d)", mi.repaired_by_layer[0], mi.repaired_by_layer[1],
                    mi.repaired_by_layer[2], mi.repaired_by_layer[3], mi.repaired_by_layer[4]);
    std::printf("\n");
    std::printf("  dense mesh             src %d vertices / %d triangles, dst %d / %d\n", mi.num_dense_vertices[0],
                mi.num_dense_triangles[0], mi.num_dense_vertices[1], mi.num_dense_triangles[1]);
    std::printf("  frame triangles        %d (each affine patch drawn as one)\n", mi.num_frame_triangles);
    std::printf("  inverted (dense)       %d\n", mi.inverted_dense);
    std::printf("  inverted in between    %d at most on the %s path (t = k/64%s)", inter_max, path_name,
                inter_max ? format(", worst at %.3g", inter_t).c_str() : "");
    if (corrected_steps)
        std::printf("; %d steps unfolded by the correction (up to %d folds before it)", corrected_steps, before_max);
    std::printf("\n");
    std::printf("  feature error          %.3g px\n", mi.max_feature_error);
    std::printf("  conformal distortion   mean %.4g, max %.4g\n", mi.conformal_mean, mi.conformal_max);
    std::printf("  area distortion        max %.4g\n", mi.area_distortion_max);
    std::printf("  crease                 p95 %.4g, max %.4g\n", mi.crease_p95, mi.crease_max);
    std::printf("  symmetric Dirichlet    %.6g (4 = a similarity)\n", mi.symmetric_dirichlet);
    if (mi.smooth_iterations > 0) std::printf("  smoothing              %d iterations, %.2f ms\n", mi.smooth_iterations, mi.smooth_ms);
    else std::printf("  smoothing              none\n");
    std::printf("  solver                 %d CG iterations, residual %.2g\n", mi.cg_iterations, mi.cg_max_residual);
    std::printf("  build                  %.1f ms, %.1f MB\n", b.ms, mi.bytes / 1048576.0);
    return 0;
}

// ---------------------------------------------------------------------------------------------
// morph mesh

const char *kMeshHelp =
    "usage: morph mesh C.morph -o mesh.svg [--dense] [--size W,H]\n"
    "       morph mesh [C.morph] A.png [B.png] --auto -o mesh.svg [--dense]\n"
    "\n"
    "Draws the source mesh (left) and the target mesh (right): constraints in colour (a dot marks\n"
    "each one's first point), inverted triangles filled red, polygon patches outlined in blue.\n"
    "When the map cannot be built because triangles fold, the drawing still shows the constraints\n"
    "and the folded triangles, and the exit status is 1.\n"
    "\n"
    "  -o, --out FILE          the SVG file\n"
    "  --dense                 draw the dense meshes (the source mesh and its image in the target)\n"
    "  --size W,H              the image size for a `frame` file without a size line\n";

struct Svg {
    std::string body;
    double scale = 1, ox[2] = {0, 0}, oy = 0; // panel origins
    double minx[2], miny[2];
    void x_y(int side, double x, double y, double *X, double *Y) const {
        *X = ox[side] + (x - minx[side]) * scale;
        *Y = oy + (y - miny[side]) * scale;
    }
    std::string pt(int side, double x, double y) const {
        double X, Y;
        x_y(side, x, y, &X, &Y);
        return format("%.2f %.2f", X, Y);
    }
};

const char *kind_color(morph_kind k) {
    switch (k) {
    case MORPH_BOUNDARY: return "#1f2937";
    case MORPH_HOLE: return "#6b7280";
    case MORPH_LOOP: return "#059669";
    case MORPH_CIRCLE: return "#7c3aed";
    case MORPH_STROKE: return "#ea580c";
    case MORPH_POINT: return "#dc2626";
    default: return "#000";
    }
}

// Sign of the area of triangle (a, b, c) in screen coordinates; 0 for degenerate.
int orient(const double *a, const double *b, const double *c) {
    double v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    return v > 0 ? 1 : v < 0 ? -1 : 0;
}

int cmd_mesh(int argc, char **argv) {
    g_cmd = "morph mesh";
    std::vector<OptSpec> spec = {{"-o", "--out", true}, {"--dense", nullptr, false}, {"--size", nullptr, true},
                                 {"--auto", nullptr, false}};
    for (const OptSpec &o : trace_specs()) spec.push_back(o);
    Args a = parse_args(argc, argv, 2, spec);
    if (a.help) {
        std::fputs(kMeshHelp, stdout);
        std::fputs(kMapHelp, stdout);
        std::fputs(kTraceOptsHelp, stdout);
        return 0;
    }
    const bool autom = a.has("--auto");
    if (!autom && a.pos.size() != 1) bad_usage("expected one C.morph file, got %zu", a.pos.size());
    if (!a.has("-o")) bad_usage("give -o FILE.svg");
    bool dense = a.has("--dense"), quiet = a.has("--quiet");
    int fw, fh;
    parse_size_opt(a, &fw, &fh);
    morph_map_options mo = map_options(a);
    AutoFiles af;
    if (autom) af = auto_files(a);
    const std::string mp = !autom ? a.pos[0] : af.label;
    Loaded l = autom ? af.load(a, quiet) : load_morph(mp, fw, fh, true);
    Built b = try_build(l, mo);
    bool folded = b.status == MORPH_ERR_FOLDOVER && b.diag.inverted_count > 0;
    if (b.status < 0 && !folded) bad_input("%s", diag_text(mp, b.status, b.diag).c_str());

    // What to draw: per side, triangles (as point triples) and their flags.
    struct Tri {
        double p[6];
        bool inverted;
    };
    std::vector<Tri> tris[2];
    std::vector<std::pair<int, int>> outline_edges[2]; // indices into pts of the side
    std::vector<double> pts[2];
    int num_inverted = 0, num_inverted_in_polygons = 0;
    if (b.map) {
        morph_map_info mi;
        morph_map_get_info(b.map.get(), &mi);
        std::vector<int> tri, coarse_patch((size_t)mi.num_coarse_triangles);
        std::vector<double> cs((size_t)2 * mi.num_samples), cd((size_t)2 * mi.num_samples);
        tri.resize((size_t)3 * mi.num_coarse_triangles);
        morph_map_copy_coarse(b.map.get(), cs.data(), cd.data(), tri.data(), coarse_patch.data());
        // polygon patches: patch ids shared by more than one coarse triangle
        std::unordered_map<int, int> patch_count;
        for (int p : coarse_patch) ++patch_count[p];
        std::vector<int> patch;
        if (dense) {
            int nv = mi.num_dense_vertices[0], nt = mi.num_dense_triangles[0];
            pts[0].resize((size_t)2 * nv);
            pts[1].resize((size_t)2 * nv);
            tri.assign((size_t)3 * nt, 0);
            patch.assign((size_t)nt, 0);
            morph_map_copy_dense(b.map.get(), MORPH_SRC, pts[0].data(), tri.data(), pts[1].data(), patch.data());
        } else {
            pts[0] = cs;
            pts[1] = cd;
            patch = coarse_patch;
        }
        size_t nt = tri.size() / 3;
        for (int side = 0; side < 2; ++side) tris[side].resize(nt);
        for (size_t t = 0; t < nt; ++t) {
            int o[2];
            for (int side = 0; side < 2; ++side) {
                Tri &T = tris[side][t];
                for (int k = 0; k < 3; ++k) {
                    T.p[2 * k] = pts[side][2 * (size_t)tri[3 * t + k]];
                    T.p[2 * k + 1] = pts[side][2 * (size_t)tri[3 * t + k] + 1];
                }
                o[side] = orient(T.p, T.p + 2, T.p + 4);
                T.inverted = false;
            }
            bool inv = o[1] == 0 || o[1] != o[0];
            tris[1][t].inverted = inv;
            num_inverted += inv;
            if (inv && !dense) {
                auto pc = patch_count.find(patch[t]);
                if (pc != patch_count.end() && pc->second > 1) ++num_inverted_in_polygons;
            }
        }
        // outlines of polygon patches: edges whose two sides differ in patch, or have one side only
        std::unordered_map<uint64_t, std::pair<int, int>> edge; // -> (patch, count)
        std::vector<std::pair<uint64_t, int>> order;
        for (size_t t = 0; t < nt; ++t)
            for (int k = 0; k < 3; ++k) {
                uint32_t u = (uint32_t)tri[3 * t + k], v = (uint32_t)tri[3 * t + (k + 1) % 3];
                uint64_t key = (uint64_t)std::min(u, v) << 32 | std::max(u, v);
                auto it = edge.find(key);
                if (it == edge.end()) {
                    edge[key] = {patch[t], 1};
                    order.push_back({key, patch[t]});
                } else if (it->second.first != patch[t]) {
                    it->second.second = -1; // a patch border: drawn if either side is a polygon patch
                    order.push_back({key, patch[t]});
                } else {
                    it->second.second = 2;
                }
            }
        for (auto &e : order) {
            auto &info = edge[e.first];
            if (info.second == 2) continue;
            auto pc = patch_count.find(e.second);
            if (pc == patch_count.end() || pc->second < 2) continue;
            for (int side = 0; side < 2; ++side)
                outline_edges[side].push_back({(int)(e.first >> 32), (int)(e.first & 0xFFFFFFFFu)});
        }
    } else {
        // the build failed on folds: the diagnostic's triangles, target side only
        for (int i = 0; i < std::min(b.diag.inverted_count, MORPH_DIAG_MAX_TRIANGLES); ++i) {
            Tri T;
            std::memcpy(T.p, b.diag.inverted[i].xy, sizeof T.p);
            T.inverted = true;
            tris[1].push_back(T);
        }
        num_inverted = b.diag.inverted_count;
    }

    // Extents: constraints and meshes of each side.
    Svg svg;
    double maxx[2], maxy[2];
    for (int side = 0; side < 2; ++side) {
        svg.minx[side] = svg.miny[side] = 1e300;
        maxx[side] = maxy[side] = -1e300;
    }
    auto grow = [&](int side, double x, double y) {
        svg.minx[side] = std::min(svg.minx[side], x);
        svg.miny[side] = std::min(svg.miny[side], y);
        maxx[side] = std::max(maxx[side], x);
        maxy[side] = std::max(maxy[side], y);
    };
    morph_shape *shapes[2] = {l.src.get(), l.dst.get()};
    int ncons = morph_shape_count(shapes[0]);
    for (int side = 0; side < 2; ++side) {
        for (int i = 0; i < ncons; ++i) {
            morph_kind k;
            int np = 0;
            double c[4];
            morph_shape_get(shapes[side], i, &k, &np, nullptr, 0, c, nullptr);
            if (k == MORPH_CIRCLE) {
                grow(side, c[0] - c[2], c[1] - c[2]);
                grow(side, c[0] + c[2], c[1] + c[2]);
                continue;
            }
            std::vector<double> xy((size_t)2 * np);
            morph_shape_get(shapes[side], i, nullptr, nullptr, xy.data(), np, nullptr, nullptr);
            for (int j = 0; j < np; ++j) grow(side, xy[2 * j], xy[2 * j + 1]);
        }
        for (const Tri &T : tris[side])
            for (int k = 0; k < 3; ++k) grow(side, T.p[2 * k], T.p[2 * k + 1]);
        if (svg.minx[side] > maxx[side]) svg.minx[side] = svg.miny[side] = maxx[side] = maxy[side] = 0;
    }
    double ext = 1e-9;
    for (int side = 0; side < 2; ++side)
        ext = std::max(ext, std::max(maxx[side] - svg.minx[side], maxy[side] - svg.miny[side]));
    svg.scale = 640.0 / ext;
    const double margin = 24, top = 40;
    svg.ox[0] = margin;
    svg.ox[1] = margin + (maxx[0] - svg.minx[0]) * svg.scale + 2 * margin;
    svg.oy = top;
    double width = svg.ox[1] + (maxx[1] - svg.minx[1]) * svg.scale + margin;
    double height = top + std::max(maxy[0] - svg.miny[0], maxy[1] - svg.miny[1]) * svg.scale + margin + 22;

    std::string &o = svg.body;
    o += format("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\">\n",
                width, height, width, height);
    o += "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
    std::string target_label =
        folded ? format("target: %d folded triangle%s (%s)", num_inverted, num_inverted == 1 ? "" : "s",
                        morph_status_string(b.status))
               : format("target: %d inverted triangle%s", num_inverted, num_inverted == 1 ? "" : "s");
    if (!folded && num_inverted_in_polygons)
        target_label += format(", %d inside polygon patches", num_inverted_in_polygons);
    o += format("<g font-family=\"sans-serif\" font-size=\"14\" fill=\"#111\">"
                "<text x=\"%.1f\" y=\"22\">%s</text>"
                "<text x=\"%.1f\" y=\"22\">%s</text></g>\n",
                svg.ox[0],
                b.map ? format("source: %zu %s triangles", tris[0].size(), dense ? "dense" : "coarse").c_str()
                      : "source: constraints (no map was built)",
                svg.ox[1], target_label.c_str());
    {
        static const morph_kind kinds[] = {MORPH_BOUNDARY, MORPH_HOLE, MORPH_LOOP, MORPH_CIRCLE, MORPH_STROKE, MORPH_POINT};
        static const char *names[] = {"boundary", "hole", "loop", "circle", "stroke", "point"};
        double x = margin, y = height - 8;
        o += "<g font-family=\"sans-serif\" font-size=\"12\">";
        for (int i = 0; i < 6; ++i) {
            o += format("<rect x=\"%.1f\" y=\"%.1f\" width=\"10\" height=\"10\" fill=\"%s\"/>"
                        "<text x=\"%.1f\" y=\"%.1f\" fill=\"#333\">%s</text>",
                        x, y - 9, kind_color(kinds[i]), x + 14, y, names[i]);
            x += 24 + 7.2 * std::strlen(names[i]);
        }
        o += format("<rect x=\"%.1f\" y=\"%.1f\" width=\"10\" height=\"10\" fill=\"#ef4444\"/>"
                    "<text x=\"%.1f\" y=\"%.1f\" fill=\"#333\">inverted</text>",
                    x, y - 9, x + 14, y);
        x += 24 + 7.2 * 8;
        o += format("<rect x=\"%.1f\" y=\"%.1f\" width=\"10\" height=\"10\" fill=\"none\" stroke=\"#2563eb\" "
                    "stroke-width=\"2\"/><text x=\"%.1f\" y=\"%.1f\" fill=\"#333\">polygon patch</text></g>\n",
                    x, y - 9, x + 14, y);
    }
    double lw = dense ? 0.3 : 0.6;
    for (int side = 0; side < 2; ++side) {
        std::string normal, inv;
        for (const Tri &T : tris[side]) {
            std::string &d = T.inverted ? inv : normal;
            d += "M" + svg.pt(side, T.p[0], T.p[1]) + "L" + svg.pt(side, T.p[2], T.p[3]) + "L" +
                 svg.pt(side, T.p[4], T.p[5]) + "Z";
        }
        if (!normal.empty())
            o += format("<path fill=\"none\" stroke=\"#9ca3af\" stroke-width=\"%.2f\" d=\"%s\"/>\n", lw, normal.c_str());
        if (!inv.empty())
            o += format("<path fill=\"#ef4444\" fill-opacity=\"0.75\" stroke=\"#b91c1c\" stroke-width=\"%.2f\" d=\"%s\"/>\n",
                        lw, inv.c_str());
        if (!outline_edges[side].empty()) {
            std::string d;
            for (auto &e : outline_edges[side])
                d += "M" + svg.pt(side, pts[side][2 * (size_t)e.first], pts[side][2 * (size_t)e.first + 1]) + "L" +
                     svg.pt(side, pts[side][2 * (size_t)e.second], pts[side][2 * (size_t)e.second + 1]);
            o += format("<path fill=\"none\" stroke=\"#2563eb\" stroke-width=\"1.6\" d=\"%s\"/>\n", d.c_str());
        }
        for (int i = 0; i < ncons; ++i) {
            morph_kind k;
            int np = 0;
            double c[4];
            morph_shape_get(shapes[side], i, &k, &np, nullptr, 0, c, nullptr);
            const char *col = kind_color(k);
            double X, Y;
            if (k == MORPH_CIRCLE) {
                svg.x_y(side, c[0], c[1], &X, &Y);
                o += format("<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%.2f\" fill=\"none\" stroke=\"%s\" stroke-width=\"2\"/>\n",
                            X, Y, c[2] * svg.scale, col);
                double a0 = c[3] * 3.14159265358979323846 / 180.0;
                svg.x_y(side, c[0] + c[2] * std::cos(a0), c[1] + c[2] * std::sin(a0), &X, &Y);
                o += format("<circle cx=\"%.2f\" cy=\"%.2f\" r=\"3.5\" fill=\"%s\"/>\n", X, Y, col);
                continue;
            }
            std::vector<double> xy((size_t)2 * np);
            morph_shape_get(shapes[side], i, nullptr, nullptr, xy.data(), np, nullptr, nullptr);
            if (np == 0) continue;
            svg.x_y(side, xy[0], xy[1], &X, &Y);
            if (k == MORPH_POINT) {
                o += format("<circle cx=\"%.2f\" cy=\"%.2f\" r=\"4\" fill=\"%s\"/>\n", X, Y, col);
                continue;
            }
            std::string d = "M" + svg.pt(side, xy[0], xy[1]);
            for (int j = 1; j < np; ++j) d += "L" + svg.pt(side, xy[2 * j], xy[2 * j + 1]);
            if (k != MORPH_STROKE) d += "Z";
            o += format("<path fill=\"none\" stroke=\"%s\" stroke-width=\"2\"%s d=\"%s\"/>\n", col,
                        k == MORPH_HOLE ? " stroke-dasharray=\"6 3\"" : "", d.c_str());
            o += format("<circle cx=\"%.2f\" cy=\"%.2f\" r=\"3.5\" fill=\"%s\"/>\n", X, Y, col);
        }
    }
    o += "</svg>\n";
    std::FILE *f = std::fopen(a.get("-o"), "wb");
    if (!f) bad_input("%s: cannot write: %s", a.get("-o"), std::strerror(errno));
    bool ok = std::fwrite(o.data(), 1, o.size(), f) == o.size();
    ok = (std::fclose(f) == 0) && ok;
    if (!ok) bad_input("%s: cannot write", a.get("-o"));
    note(quiet, "wrote %s", a.get("-o"));
    if (folded) bad_input("%s", diag_text(mp, b.status, b.diag).c_str());
    return 0;
}

// ---------------------------------------------------------------------------------------------
// morph bench

const char *kBenchHelp = "usage: morph bench SRC.png DST.png C.morph [--frames N] [--repeats R]\n"
                         "\n"
                         "Times the map build (median of R builds) and the rendering of one frame (median over N\n"
                         "frames at evenly spread t, one thread, one reused output buffer) and prints one JSON\n"
                         "object: build_ms, render_ms, width, height and the mesh sizes.\n"
                         "\n"
                         "  --frames N              frames rendered (default 20)\n"
                         "  --repeats R             map builds (default 5)\n"
                         "  --quality fast|high     (default fast)\n";

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    size_t n = v.size();
    if (n == 0) return 0;
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int cmd_bench(int argc, char **argv) {
    g_cmd = "morph bench";
    Args a = parse_args(argc, argv, 2,
                        {{"--frames", "-n", true}, {"--repeats", nullptr, true}, {"--quality", nullptr, true}});
    if (a.help) {
        std::fputs(kBenchHelp, stdout);
        std::fputs(kMapHelp, stdout);
        return 0;
    }
    if (a.pos.size() != 3) bad_usage("expected SRC.png DST.png C.morph, got %zu file(s)", a.pos.size());
    int frames = a.has("--frames") ? parse_int("--frames", a.get("--frames"), 1, 100000) : 20;
    int repeats = a.has("--repeats") ? parse_int("--repeats", a.get("--repeats"), 1, 1000) : 5;
    std::string q = a.get("--quality", "fast");
    morph_render_options ro;
    std::memset(&ro, 0, sizeof ro);
    if (q == "fast") ro.quality = MORPH_QUALITY_FAST;
    else if (q == "high") ro.quality = MORPH_QUALITY_HIGH;
    else bad_usage("--quality: `%s`, expected fast or high", q.c_str());
    bool quiet = a.has("--quiet");
    morph_map_options mo = map_options(a);
    const std::string &sp = a.pos[0], &dp = a.pos[1], &mp = a.pos[2];
    Image src = load_image(sp), dst = load_image(dp);
    Loaded l = load_morph(mp, src.w, src.h);

    std::vector<double> build_ms;
    MapPtr map;
    Progress pr(quiet, "build", repeats);
    for (int r = 0; r < repeats; ++r) {
        Built b = try_build(l, mo);
        if (b.status < 0) bad_input("%s", diag_text(mp, b.status, b.diag).c_str());
        build_ms.push_back(b.ms);
        map = std::move(b.map);
        pr.step(r + 1);
    }
    const int W = std::max(src.w, dst.w), H = std::max(src.h, dst.h);
    std::vector<unsigned char> out((size_t)W * (size_t)H * 4);
    morph_image sv = src.view(), dv = dst.view();
    morph_image ov = {out.data(), W, H, W * 4, 4};
    ro.threads = 1;
    WorkspacePtr ws = make_workspace();
    ro.workspace = ws.get();
    std::vector<double> render_ms;
    Progress pf(quiet, "frame", frames);
    for (int k = 0; k < frames; ++k) {
        ro.t = ro.w = (k + 0.5) / frames;
        double t0 = now_ms();
        morph_status st = morph_render_frame(map.get(), &sv, &dv, &ov, &ro);
        render_ms.push_back(now_ms() - t0);
        if (st < 0) bad_input("%s: rendering failed: %s", mp.c_str(), morph_status_string(st));
        pf.step(k + 1);
    }
    morph_map_info mi;
    morph_map_get_info(map.get(), &mi);
    std::printf("{\"build_ms\": %s, \"render_ms\": %s, \"width\": %d, \"height\": %d, \"frames\": %d, "
                "\"repeats\": %d, \"quality\": \"%s\", \"coarse_triangles\": %d, \"dense_triangles_src\": %d, "
                "\"dense_triangles_dst\": %d, \"build_ms_min\": %s, \"render_ms_min\": %s}\n",
                json_num(median(build_ms)).c_str(), json_num(median(render_ms)).c_str(), W, H, frames, repeats,
                q.c_str(), mi.num_coarse_triangles, mi.num_dense_triangles[0], mi.num_dense_triangles[1],
                json_num(*std::min_element(build_ms.begin(), build_ms.end())).c_str(),
                json_num(*std::min_element(render_ms.begin(), render_ms.end())).c_str());
    return 0;
}

// ---------------------------------------------------------------------------------------------

const char *kHelp = "usage: morph COMMAND [ARGS] [OPTIONS]\n"
                    "\n"
                    "Sketch-based image morphing and deformation with guaranteed feature correspondence.\n"
                    "\n"
                    "Commands:\n"
                    "  frames SRC.png DST.png C.morph -o DIR   render a morph as PNG frames, a GIF, a filmstrip\n"
                    "  deform IMAGE.png EDIT.morph -o OUT.png  apply an edit (features moved on one image)\n"
                    "  inspect C.morph [--json]                check a file, build its map, print its figures\n"
                    "  mesh C.morph -o mesh.svg [--dense]      draw the source and target meshes\n"
                    "  trace IMAGE.png [B.png] [-o OUT.morph]  outlines from alpha as a .morph (two images: paired)\n"
                    "  bench SRC.png DST.png C.morph           time the map build and one frame, as JSON\n"
                    "\n"
                    "`morph COMMAND --help` describes each one. Exit status: 0 success, 1 bad input,\n"
                    "2 bad usage.\n";

} // namespace

int main(int argc, char **argv) {
    if (argc < 2) {
        std::fputs(kHelp, stderr);
        return 2;
    }
    std::string cmd = argv[1];
    // `morph help CMD` is `morph CMD --help`
    static char help_flag[] = "--help";
    char *help_argv[] = {argv[0], argc > 2 ? argv[2] : argv[0], help_flag, nullptr};
    try {
        if (cmd == "--help" || cmd == "-h" || cmd == "help") {
            if (cmd == "help" && argc > 2) {
                cmd = argv[2];
                argv = help_argv;
                argc = 3;
            } else {
                std::fputs(kHelp, stdout);
                return 0;
            }
        }
        if (cmd == "--version") {
            int v = morph_version();
            std::printf("morph %d.%d.%d\n", v / 10000, v / 100 % 100, v % 100);
            return 0;
        }
        if (cmd == "frames") return cmd_frames(argc, argv);
        if (cmd == "deform") return cmd_deform(argc, argv);
        if (cmd == "inspect") return cmd_inspect(argc, argv);
        if (cmd == "mesh") return cmd_mesh(argc, argv);
        if (cmd == "bench") return cmd_bench(argc, argv);
        if (cmd == "trace") return cmd_trace(argc, argv);
        std::fprintf(stderr, "morph: unknown command `%s` (commands: frames, deform, inspect, mesh, trace, bench; see morph --help)\n",
                     cmd.c_str());
        return 2;
    } catch (const CliError &e) {
        std::fflush(stdout);
        std::fprintf(stderr, "%s\n", e.msg.c_str());
        return e.code;
    } catch (const std::bad_alloc &) {
        std::fprintf(stderr, "%s: out of memory\n", g_cmd);
        return 1;
    }
}
