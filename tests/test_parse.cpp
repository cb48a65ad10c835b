// The .morph reader: valid texts give the shapes they describe, every malformed text gives a
// MORPH_ERR_PARSE that points at the right line and column.
#include "doctest.h"

#include "morph.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct Parsed {
    morph_status status = MORPH_OK;
    morph_shape *src = nullptr;
    morph_shape *dst = nullptr;
    morph_file_info info{};
    morph_diagnostic diag{};
    Parsed() = default;
    Parsed(const Parsed &) = delete;
    Parsed &operator=(const Parsed &) = delete;
    ~Parsed() {
        morph_shape_destroy(src);
        morph_shape_destroy(dst);
    }
};

void parse(Parsed &p, const std::string &text, int fw = 0, int fh = 0) {
    p.status = morph_parse(text.data(), text.size(), fw, fh, nullptr, &p.src, &p.dst, &p.info, &p.diag);
}

struct Con {
    morph_kind kind = MORPH_KIND_FORCE_32;
    std::vector<double> xy;
    double circle[4] = {0, 0, 0, 0};
    morph_constraint_options opt{};
};

Con get(const morph_shape *s, int i) {
    Con c;
    int n = -1;
    REQUIRE(morph_shape_get(s, i, &c.kind, &n, nullptr, 0, c.circle, &c.opt) == MORPH_OK);
    REQUIRE(n >= 0);
    c.xy.resize(2 * (size_t)n);
    if (n > 0) REQUIRE(morph_shape_get(s, i, nullptr, nullptr, c.xy.data(), n, nullptr, nullptr) == MORPH_OK);
    return c;
}

const char *kExample = "morph 1\n"
                       "# a leaf morphing into a narrower leaf; coordinates are pixels, x right, y down\n"
                       "boundary\n"
                       "  src 40 200  120 60  260 40  380 120  400 260  300 360  140 360\n"
                       "  dst 60 210  150 90  250 80  340 140  360 250  280 330  150 340\n"
                       "stroke samples=24          # the midrib\n"
                       "  src 80 300  300 90\n"
                       "  dst 100 290  310 120\n"
                       "point\n"
                       "  src 200 200\n"
                       "  dst 210 190\n"
                       "circle\n"
                       "  src 300 250 20\n"
                       "  dst 290 240 14\n";

// Expects a parse error at line:col whose message starts with "line:col: " and contains `part`.
void expect_error(const std::string &text, int line, int col, const char *part, int fw = 0, int fh = 0) {
    CAPTURE(text);
    Parsed p;
    parse(p, text, fw, fh);
    CAPTURE(p.diag.message);
    CHECK(p.status == MORPH_ERR_PARSE);
    CHECK(p.diag.status == MORPH_ERR_PARSE);
    CHECK(p.src == nullptr);
    CHECK(p.dst == nullptr);
    CHECK(p.diag.line == line);
    CHECK(p.diag.column == col);
    char prefix[32];
    std::snprintf(prefix, sizeof prefix, "%d:%d: ", line, col);
    CHECK(std::strncmp(p.diag.message, prefix, std::strlen(prefix)) == 0);
    CHECK(std::strstr(p.diag.message, part) != nullptr);
}

} // namespace

TEST_CASE("parse: the format's example") {
    Parsed p;
    parse(p, kExample);
    REQUIRE(p.status == MORPH_OK);
    REQUIRE(p.src != nullptr);
    REQUIRE(p.dst != nullptr);
    CHECK(p.info.version == 1);
    CHECK(p.info.has_size == 0);
    CHECK(p.info.frame == 0);
    CHECK(p.info.num_constraints == 4);
    REQUIRE(morph_shape_count(p.src) == 4);
    REQUIRE(morph_shape_count(p.dst) == 4);

    const morph_kind kinds[4] = {MORPH_BOUNDARY, MORPH_STROKE, MORPH_POINT, MORPH_CIRCLE};
    const int lines[4] = {3, 6, 9, 12};
    for (int i = 0; i < 4; ++i) {
        Con s = get(p.src, i), d = get(p.dst, i);
        CHECK(s.kind == kinds[i]);
        CHECK(d.kind == kinds[i]);
        CHECK(s.opt.tag == lines[i]);
        CHECK(d.opt.tag == lines[i]);
        CHECK(s.opt.exact == 0);
    }
    const double bs[14] = {40, 200, 120, 60, 260, 40, 380, 120, 400, 260, 300, 360, 140, 360};
    const double bd[14] = {60, 210, 150, 90, 250, 80, 340, 140, 360, 250, 280, 330, 150, 340};
    Con b = get(p.src, 0), bb = get(p.dst, 0);
    REQUIRE(b.xy.size() == 14);
    REQUIRE(bb.xy.size() == 14);
    for (int k = 0; k < 14; ++k) {
        CHECK(b.xy[k] == bs[k]);
        CHECK(bb.xy[k] == bd[k]);
    }
    CHECK(b.opt.samples == 0);

    Con st = get(p.src, 1), sd = get(p.dst, 1);
    CHECK(st.opt.samples == 24);
    CHECK(sd.opt.samples == 24);
    REQUIRE(st.xy.size() == 4);
    CHECK(st.xy[2] == 300);
    CHECK(sd.xy[3] == 120);

    Con pt = get(p.dst, 2);
    REQUIRE(pt.xy.size() == 2);
    CHECK(pt.xy[0] == 210);
    CHECK(pt.xy[1] == 190);

    Con cs = get(p.src, 3), cd = get(p.dst, 3);
    CHECK(cs.circle[0] == 300);
    CHECK(cs.circle[1] == 250);
    CHECK(cs.circle[2] == 20);
    CHECK(cs.circle[3] == 0);
    CHECK(cd.circle[0] == 290);
    CHECK(cd.circle[1] == 240);
    CHECK(cd.circle[2] == 14);
}

TEST_CASE("parse: frame with size, frame from the caller's image size") {
    {
        Parsed p;
        parse(p, "morph 1\nframe\nsize 640 480\npoint\n src 10 10\n dst 20 20\n", 99, 77);
        REQUIRE(p.status == MORPH_OK);
        CHECK(p.info.frame == 1);
        CHECK(p.info.has_size == 1);
        CHECK(p.info.width == 640);
        CHECK(p.info.height == 480);
        CHECK(p.info.num_constraints == 2);
        REQUIRE(morph_shape_count(p.src) == 2);
        Con r = get(p.src, 0);
        CHECK(r.kind == MORPH_BOUNDARY);
        CHECK(r.opt.tag == 0);
        REQUIRE(r.xy.size() == 8);
        double minx = 1e9, maxx = -1e9, miny = 1e9, maxy = -1e9;
        for (int k = 0; k < 4; ++k) {
            minx = std::fmin(minx, r.xy[2 * k]);
            maxx = std::fmax(maxx, r.xy[2 * k]);
            miny = std::fmin(miny, r.xy[2 * k + 1]);
            maxy = std::fmax(maxy, r.xy[2 * k + 1]);
        }
        CHECK(minx == 0);
        CHECK(miny == 0);
        CHECK(maxx == 640); // the size line wins over the caller's size
        CHECK(maxy == 480);
        Con q = get(p.dst, 1);
        CHECK(q.kind == MORPH_POINT);
        CHECK(q.opt.tag == 4);
    }
    {
        Parsed p;
        parse(p, "morph 1\nframe\n", 300, 200);
        REQUIRE(p.status == MORPH_OK);
        CHECK(p.info.has_size == 0);
        REQUIRE(morph_shape_count(p.dst) == 1);
        Con r = get(p.dst, 0);
        double maxx = 0, maxy = 0;
        for (int k = 0; k < 4; ++k) {
            maxx = std::fmax(maxx, r.xy[2 * k]);
            maxy = std::fmax(maxy, r.xy[2 * k + 1]);
        }
        CHECK(maxx == 300);
        CHECK(maxy == 200);
    }
    {
        // size without frame adds nothing
        Parsed p;
        parse(p, "morph 1\nsize 10 10\n");
        REQUIRE(p.status == MORPH_OK);
        CHECK(morph_shape_count(p.src) == 0);
        CHECK(p.info.width == 10);
    }
}

TEST_CASE("parse: attributes, continuation lines, commas, comments, closing point") {
    Parsed p;
    parse(p, "\xEF\xBB\xBF# leading comment\r\n"
             "\r\n"
             "morph 1   # version\r\n"
             "loop exact\r\n"
             "  src 0,0, 10,0 10,10 0,10 0,0\r\n"
             "  dst 1 1 11 1\r\n"
             "      11 11   # continued\r\n"
             "\r\n"
             "      1 11\r\n"
             "hole samples=5\n"
             "\tsrc 1e1 2.5E+1 -3.5 .5 7. 1e-1\n"
             "\tdst +1 2 3 4 5 6\n"
             "circle samples=12\n"
             "  src 5 5 2 45\n"
             "  dst 6 6 3 75\n");
    CAPTURE(p.diag.message);
    REQUIRE(p.status == MORPH_OK);
    REQUIRE(morph_shape_count(p.src) == 3);
    Con l = get(p.src, 0), ld = get(p.dst, 0);
    CHECK(l.kind == MORPH_LOOP);
    CHECK(l.opt.exact != 0);
    CHECK(l.opt.tag == 4);
    CHECK(l.xy.size() == 8); // the repeated first point is dropped
    CHECK(ld.xy.size() == 8);
    CHECK(ld.xy[6] == 1);
    CHECK(ld.xy[7] == 11);
    Con h = get(p.src, 1);
    CHECK(h.kind == MORPH_HOLE);
    CHECK(h.opt.samples == 5);
    CHECK(h.opt.tag == 10);
    REQUIRE(h.xy.size() == 6);
    CHECK(h.xy[0] == 10);
    CHECK(h.xy[1] == 25);
    CHECK(h.xy[2] == -3.5);
    CHECK(h.xy[3] == 0.5);
    CHECK(h.xy[4] == 7);
    CHECK(h.xy[5] == 0.1);
    Con c = get(p.dst, 2);
    CHECK(c.kind == MORPH_CIRCLE);
    CHECK(c.opt.samples == 12);
    CHECK(c.circle[3] == 75);
}

TEST_CASE("parse: numbers are read as correctly rounded doubles") {
    const char *nums[] = {"0.1", "123.456", "-0.000123", "1e-300", "1.7976931348623157e308", "2.2250738585072014e-308",
                          "12345678901234567890123", "3.14159265358979323846264338327950288", "4.9e-324", "0.3e23"};
    for (const char *s : nums) {
        CAPTURE(s);
        std::string t = std::string("morph 1\npoint\n src ") + s + " 0\n dst 0 " + s + "\n";
        Parsed p;
        parse(p, t);
        REQUIRE(p.status == MORPH_OK);
        double want = std::strtod(s, nullptr);
        CHECK(get(p.src, 0).xy[0] == want);
        CHECK(get(p.dst, 0).xy[1] == want);
    }
}

TEST_CASE("parse: the error messages point at the line and column") {
    const std::string h = "morph 1\n";
    // the format's own example message
    expect_error(h + "boundary\n src 0 0 1 0 0 1\n dst 0 0 1 0 0 1\nstroke\n  src 0 0 1 1\n  dst 5 5\n", 7, 3,
                 "7:3: stroke: dst has 1 point, a stroke needs at least 2");
    // header
    expect_error("morph 2\n", 1, 7, "version 2");
    expect_error("\n# x\n  morph 7\n", 3, 9, "version 7");
    expect_error("morph\n", 1, 1, "version");
    expect_error("boundary\n src 0 0 1 0 0 1\n dst 0 0 1 0 0 1\n", 1, 1, "morph 1");
    expect_error("", 1, 1, "morph 1");
    expect_error("# only a comment\n", 1, 1, "morph 1");
    expect_error(h + "frame\n", 2, 1, "size");
    expect_error(h + "size 10\n", 2, 1, "size");
    expect_error(h + "size 10 0\n", 2, 9, "size");
    expect_error(h + "size 10 2.5\n", 2, 9, "size");
    expect_error(h + "point\n src 1 1\n dst 1 1\nsize 4 4\n", 5, 1, "before");
    // kinds and attributes
    expect_error(h + "boundry\n src 0 0 1 0 0 1\n dst 0 0 1 0 0 1\n", 2, 1, "unknown kind");
    expect_error(h + "stroke smooth\n src 0 0 1 1\n dst 0 0 1 1\n", 2, 8, "unknown attribute");
    expect_error(h + "stroke samples=1\n src 0 0 1 1\n dst 0 0 1 1\n", 2, 8, "samples");
    expect_error(h + "boundary samples=2\n src 0 0 1 0 0 1\n dst 0 0 1 0 0 1\n", 2, 10, "samples");
    expect_error(h + "circle samples=2\n src 0 0 1\n dst 0 0 1\n", 2, 8, "samples");
    expect_error(h + "stroke samples=x\n src 0 0 1 1\n dst 0 0 1 1\n", 2, 8, "samples");
    // missing lines
    expect_error(h + "point\npoint\n src 1 1\n dst 1 1\n", 3, 1, "src");
    expect_error(h + "point\n src 1 1\npoint\n src 1 1\n dst 1 1\n", 4, 1, "dst");
    expect_error(h + "\nstroke\n src 0 0 1 1\n", 3, 1, "dst");
    expect_error(h + "  point\n", 2, 3, "src");
    expect_error(h + "point\n dst 1 1\n", 3, 2, "src");
    expect_error(h + "src 1 1\n", 2, 1, "src");
    expect_error(h + "point\n src 1 1\n dst 1 1\n dst 2 2\n", 5, 2, "dst");
    expect_error(h + "1 2 3\n", 2, 1, "outside");
    // numbers
    expect_error(h + "stroke\n src 0 0 1x 1\n dst 0 0 1 1\n", 3, 10, "not a number");
    expect_error(h + "stroke\n src 0 0 1 1\n dst 0 0 1 nan\n", 4, 12, "NaN");
    expect_error(h + "stroke\n src 0 0 1 1\n dst 0 0 1 1\n   -inf 4\n", 5, 4, "infinity");
    expect_error(h + "stroke\n src 0 0 Infinity 1\n dst 0 0 1 1\n", 3, 10, "infinity");
    expect_error(h + "stroke\n src 0 0 1e999 1\n dst 0 0 1 1\n", 3, 10, "range");
    expect_error(h + "stroke\n src 0 0 0x10 1\n dst 0 0 1 1\n", 3, 10, "not a number");
    expect_error(h + "stroke\n src 0 0 1 1 2\n dst 0 0 1 1\n", 3, 2, "odd");
    expect_error(h + "point\n src 1 1\n dst 1 1 2 2\n", 4, 2, "point");
    expect_error(h + "boundary\n src 0 0 1 0 0 0\n dst 0 0 1 0 0 1\n", 3, 2, "at least 3");
    // circles
    expect_error(h + "circle\n src 5 5 0\n dst 5 5 1\n", 3, 10, "radius");
    expect_error(h + "circle\n src 5 5 1\n dst 5 5\n      -2\n", 5, 7, "radius");
    expect_error(h + "circle\n src 5 5\n dst 5 5 1\n", 3, 2, "circle");
    expect_error(h + "circle exact\n src 5 5 1\n dst 5 5 1\n", 2, 8, "exact");
    // exact
    expect_error(h + "stroke exact\n src 0 0 1 1 2 2\n dst 0 0 1 1\n", 4, 2, "exact");
    // bytes that belong to no token kind
    expect_error(h + std::string("stroke\n src 0 0 1\0 1\n dst 0 0 1 1\n", 30), 3, 10, "not a number");
}

TEST_CASE("parse: constraint index and side in the diagnostic") {
    Parsed p;
    parse(p, "morph 1\npoint\n src 1 1\n dst 1 1\nstroke\n src 0 0 1 1\n dst 0 0\n");
    REQUIRE(p.status == MORPH_ERR_PARSE);
    CHECK(p.diag.constraint == 1);
    CHECK(p.diag.side == MORPH_DST);
}

TEST_CASE("parse: argument checks, limits, NULL info and diag") {
    morph_shape *s = reinterpret_cast<morph_shape *>(1), *d = reinterpret_cast<morph_shape *>(1);
    morph_diagnostic diag;
    CHECK(morph_parse(nullptr, 5, 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_ERR_INVALID_ARGUMENT);
    CHECK(s == nullptr);
    CHECK(d == nullptr);
    CHECK(morph_parse("morph 1\n", 8, 0, 0, nullptr, nullptr, &d, nullptr, nullptr) == MORPH_ERR_INVALID_ARGUMENT);

    std::string ok = "morph 1\npoint\n src 1 1\n dst 2 2\n";
    CHECK(morph_parse(ok.data(), ok.size(), 0, 0, nullptr, &s, &d, nullptr, nullptr) == MORPH_OK);
    CHECK(morph_shape_count(s) == 1);
    morph_shape_destroy(s);
    morph_shape_destroy(d);

    // the text need not be NUL-terminated: only len bytes are read
    std::string cut = ok + "garbage";
    CHECK(morph_parse(cut.data(), ok.size(), 0, 0, nullptr, &s, &d, nullptr, nullptr) == MORPH_OK);
    morph_shape_destroy(s);
    morph_shape_destroy(d);

    std::vector<char> big((size_t)MORPH_FILE_MAX_BYTES + 1, ' ');
    std::memcpy(big.data(), ok.data(), ok.size());
    CHECK(morph_parse(big.data(), big.size(), 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_ERR_LIMIT);
    CHECK(diag.status == MORPH_ERR_LIMIT);
    CHECK(s == nullptr);
    // exactly at the limit is allowed (trailing white space)
    CHECK(morph_parse(big.data(), big.size() - 1, 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_OK);
    morph_shape_destroy(s);
    morph_shape_destroy(d);
}

namespace {
struct CountingAlloc {
    long live = 0;
    long calls = 0;
    long fail_at = -1; // the call number that fails, -1 = never
};
void *ca_alloc(void *user, size_t n) {
    CountingAlloc *c = static_cast<CountingAlloc *>(user);
    if (c->fail_at >= 0 && c->calls++ >= c->fail_at) return nullptr;
    void *p = std::malloc(n ? n : 1);
    if (p) ++c->live;
    return p;
}
void ca_free(void *user, void *p) {
    if (!p) return;
    --static_cast<CountingAlloc *>(user)->live;
    std::free(p);
}
} // namespace

TEST_CASE("parse: allocation failures leave nothing behind") {
    int saw_oom = 0, saw_ok = 0;
    for (long k = 0; k < 400 && !saw_ok; ++k) {
        CountingAlloc c;
        c.fail_at = k;
        morph_allocator a{ca_alloc, ca_free, &c};
        morph_shape *s = reinterpret_cast<morph_shape *>(1), *d = reinterpret_cast<morph_shape *>(1);
        morph_status st = morph_parse(kExample, std::strlen(kExample), 0, 0, &a, &s, &d, nullptr, nullptr);
        if (st == MORPH_OK) {
            ++saw_ok;
            CHECK(morph_shape_count(s) == 4);
            morph_shape_destroy(s);
            morph_shape_destroy(d);
        } else {
            ++saw_oom;
            CHECK(st == MORPH_ERR_OUT_OF_MEMORY);
            CHECK(s == nullptr);
            CHECK(d == nullptr);
        }
        CHECK(c.live == 0);
    }
    CHECK(saw_ok == 1);
    CHECK(saw_oom >= 1);
}

TEST_CASE("parse_file: reads a file, names the path on I/O errors, refuses big files") {
    char path[] = "/tmp/morph_test_parse_XXXXXX";
    int fd = mkstemp(path);
    REQUIRE(fd >= 0);
    std::FILE *f = fdopen(fd, "wb");
    REQUIRE(f != nullptr);
    std::fputs(kExample, f);
    std::fclose(f);

    morph_shape *s = nullptr, *d = nullptr;
    morph_file_info info;
    morph_diagnostic diag;
    CHECK(morph_parse_file(path, 0, 0, nullptr, &s, &d, &info, &diag) == MORPH_OK);
    CHECK(info.num_constraints == 4);
    CHECK(morph_shape_count(d) == 4);
    morph_shape_destroy(s);
    morph_shape_destroy(d);

    // a parse error keeps its line:col message
    f = std::fopen(path, "wb");
    std::fputs("morph 1\npoint\n src 1\n dst 1 1\n", f);
    std::fclose(f);
    CHECK(morph_parse_file(path, 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_ERR_PARSE);
    CHECK(diag.line == 3);
    CHECK(std::strncmp(diag.message, "3:2: ", 5) == 0);

    // over the limit: a sparse file one byte too long
    f = std::fopen(path, "wb");
    REQUIRE(f != nullptr);
    std::fputs("morph 1\n", f);
    std::fseek(f, (long)MORPH_FILE_MAX_BYTES, SEEK_SET);
    std::fputc(' ', f);
    std::fclose(f);
    CHECK(morph_parse_file(path, 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_ERR_LIMIT);
    CHECK(s == nullptr);
    std::remove(path);

    CHECK(morph_parse_file(path, 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_ERR_IO);
    CHECK(diag.status == MORPH_ERR_IO);
    CHECK(std::strstr(diag.message, path) != nullptr);
    CHECK(s == nullptr);
    CHECK(d == nullptr);
    CHECK(morph_parse_file(nullptr, 0, 0, nullptr, &s, &d, nullptr, &diag) == MORPH_ERR_INVALID_ARGUMENT);
}
