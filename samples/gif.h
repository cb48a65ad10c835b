/* gif.h - a small animated GIF writer for the morph samples (C++, header only, no dependencies).
 *
 *   gif_writer g;
 *   if (!gif_begin(&g, "out.gif", w, h, 0)) ...;               // 0 = loop forever
 *   gif_frame(&g, rgba, w * 4, 4, 4, nullptr);                   // 4 centiseconds per frame
 *   ...
 *   gif_end(&g);                                                 // false if any write failed
 *
 * Each frame gets its own 256-colour palette chosen by median cut from that frame's pixels (the
 * frames of a morph change colour as they go, so one palette for all would waste entries), or
 * every frame shares one palette given by gif_set_global_palette(), e.g. computed once with
 * gif_median_cut() over a histogram of all frames. Ordered (Bayer) dithering is off unless asked
 * for. There is no transparency: composite onto a background before passing a frame. Pixels are
 * 8-bit RGB or RGBA (alpha ignored), rows `stride` bytes apart.
 */
#ifndef MORPH_SAMPLES_GIF_H
#define MORPH_SAMPLES_GIF_H

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

struct gif_frame_options {
    int dither;                    /* non-zero: 8x8 ordered dithering */
    int max_colors;                /* palette entries per frame, 2..256; 0 = 256 */
};

struct gif_writer {
    std::FILE *f = nullptr;
    int width = 0, height = 0;
    bool ok = false;
    bool global = false;
    unsigned char global_palette[256 * 3];
    int global_bits = 8;
    int global_count = 0;
    std::vector<uint32_t> hist;    /* 32768 bins of 5:5:5 colour, reused per frame */
    std::vector<uint64_t> sums;    /* r, g, b sums per bin */
    std::vector<int16_t> lookup;   /* 6:6:6 colour -> palette index, -1 = not yet computed */
    std::vector<uint8_t> indices;  /* the frame as palette indices */
    std::vector<uint8_t> out;      /* packed LZW sub-blocks */
};

/* ---- palette ------------------------------------------------------------------------------ */

namespace gif_detail {

struct Box {
    int lo[3], hi[3]; /* inclusive bin ranges per channel, 0..31 */
    uint64_t count;
};

inline int bin_of(int r, int g, int b) { return ((r >> 3) << 10) | ((g >> 3) << 5) | (b >> 3); }

/* Shrinks a box to the bins that are used and counts its pixels. */
inline void fit_box(Box &bx, const std::vector<uint32_t> &hist) {
    int lo[3] = {31, 31, 31}, hi[3] = {0, 0, 0};
    uint64_t count = 0;
    for (int r = bx.lo[0]; r <= bx.hi[0]; ++r)
        for (int g = bx.lo[1]; g <= bx.hi[1]; ++g)
            for (int b = bx.lo[2]; b <= bx.hi[2]; ++b) {
                uint32_t c = hist[(size_t)((r << 10) | (g << 5) | b)];
                if (!c) continue;
                count += c;
                int v[3] = {r, g, b};
                for (int k = 0; k < 3; ++k) {
                    if (v[k] < lo[k]) lo[k] = v[k];
                    if (v[k] > hi[k]) hi[k] = v[k];
                }
            }
    bx.count = count;
    if (count)
        for (int k = 0; k < 3; ++k) {
            bx.lo[k] = lo[k];
            bx.hi[k] = hi[k];
        }
}

} // namespace gif_detail

/* Median cut over a 32x32x32 histogram (index (r>>3)<<10 | (g>>3)<<5 | b>>3) with per-bin colour
 * sums (3 per bin). Writes up to max_colors RGB entries to palette and returns how many. */
inline int gif_median_cut(const std::vector<uint32_t> &hist, const std::vector<uint64_t> &sums, int max_colors,
                          unsigned char *palette) {
    using gif_detail::Box;
    if (max_colors < 2) max_colors = 2;
    if (max_colors > 256) max_colors = 256;
    std::vector<Box> boxes;
    Box all = {{0, 0, 0}, {31, 31, 31}, 0};
    gif_detail::fit_box(all, hist);
    if (all.count == 0) {
        std::memset(palette, 0, 6);
        return 2;
    }
    boxes.push_back(all);
    while ((int)boxes.size() < max_colors) {
        /* split the box with the most pixels times its longest side: big, spread-out clusters
           first, single bins never */
        int best = -1;
        uint64_t best_score = 0;
        for (size_t i = 0; i < boxes.size(); ++i) {
            int ext = 0;
            for (int k = 0; k < 3; ++k) ext = std::max(ext, boxes[i].hi[k] - boxes[i].lo[k]);
            uint64_t score = boxes[i].count * (uint64_t)ext;
            if (ext > 0 && score > best_score) {
                best_score = score;
                best = (int)i;
            }
        }
        if (best < 0) break;
        Box bx = boxes[(size_t)best];
        int axis = 0;
        for (int k = 1; k < 3; ++k)
            if (bx.hi[k] - bx.lo[k] > bx.hi[axis] - bx.lo[axis]) axis = k;
        /* counts of the slices along the axis, then the weighted median */
        uint64_t slice[32] = {0};
        for (int r = bx.lo[0]; r <= bx.hi[0]; ++r)
            for (int g = bx.lo[1]; g <= bx.hi[1]; ++g)
                for (int b = bx.lo[2]; b <= bx.hi[2]; ++b) {
                    int v[3] = {r, g, b};
                    slice[v[axis]] += hist[(size_t)((r << 10) | (g << 5) | b)];
                }
        uint64_t acc = 0;
        int cut = bx.lo[axis];
        for (int v = bx.lo[axis]; v < bx.hi[axis]; ++v) {
            acc += slice[v];
            cut = v;
            if (acc * 2 >= bx.count) break;
        }
        Box a = bx, b = bx;
        a.hi[axis] = cut;
        b.lo[axis] = cut + 1;
        gif_detail::fit_box(a, hist);
        gif_detail::fit_box(b, hist);
        boxes[(size_t)best] = a;
        boxes.push_back(b);
    }
    int n = 0;
    for (const Box &bx : boxes) {
        uint64_t s[3] = {0, 0, 0};
        for (int r = bx.lo[0]; r <= bx.hi[0]; ++r)
            for (int g = bx.lo[1]; g <= bx.hi[1]; ++g)
                for (int b = bx.lo[2]; b <= bx.hi[2]; ++b) {
                    size_t i = (size_t)((r << 10) | (g << 5) | b);
                    for (int k = 0; k < 3; ++k) s[k] += sums[3 * i + (size_t)k];
                }
        for (int k = 0; k < 3; ++k)
            palette[3 * n + k] = (unsigned char)((s[k] + bx.count / 2) / (bx.count ? bx.count : 1));
        ++n;
    }
    if (n < 2) {
        palette[3] = palette[0];
        palette[4] = palette[1];
        palette[5] = palette[2];
        n = 2;
    }
    return n;
}

/* Adds a frame's pixels to a histogram for gif_median_cut (hist: 32768, sums: 3 * 32768). */
inline void gif_histogram_add(std::vector<uint32_t> &hist, std::vector<uint64_t> &sums, const unsigned char *pixels,
                              int width, int height, int stride, int channels) {
    if (hist.size() != 32768) hist.assign(32768, 0);
    if (sums.size() != 3 * 32768) sums.assign(3 * 32768, 0);
    for (int y = 0; y < height; ++y) {
        const unsigned char *p = pixels + (size_t)y * (size_t)stride;
        for (int x = 0; x < width; ++x, p += channels) {
            size_t i = (size_t)gif_detail::bin_of(p[0], p[1], p[2]);
            ++hist[i];
            sums[3 * i] += p[0];
            sums[3 * i + 1] += p[1];
            sums[3 * i + 2] += p[2];
        }
    }
}

/* ---- LZW ---------------------------------------------------------------------------------- */

namespace gif_detail {

struct BitSink {
    std::vector<uint8_t> &out;
    uint8_t block[255];
    int nblock = 0;
    uint32_t acc = 0;
    int nbits = 0;
    explicit BitSink(std::vector<uint8_t> &o) : out(o) {}
    void byte(uint8_t b) {
        block[nblock++] = b;
        if (nblock == 255) flush_block();
    }
    void flush_block() {
        if (!nblock) return;
        out.push_back((uint8_t)nblock);
        out.insert(out.end(), block, block + nblock);
        nblock = 0;
    }
    void put(int code, int width) { /* GIF packs codes least significant bit first */
        acc |= (uint32_t)code << nbits;
        nbits += width;
        while (nbits >= 8) {
            byte((uint8_t)(acc & 0xFF));
            acc >>= 8;
            nbits -= 8;
        }
    }
    void finish() {
        if (nbits > 0) byte((uint8_t)(acc & 0xFF));
        acc = 0;
        nbits = 0;
        flush_block();
        out.push_back(0); /* block terminator */
    }
};

/* Variable-width LZW as GIF wants it: clear code first, the dictionary grows to 4096 codes and
 * is then cleared; (prefix, byte) pairs are found with an open-addressing hash. */
inline void lzw_encode(const uint8_t *data, size_t n, int min_bits, std::vector<uint8_t> &out) {
    const int clear = 1 << min_bits, eoi = clear + 1;
    enum { HASH = 8192 };
    static_assert((HASH & (HASH - 1)) == 0, "power of two");
    uint32_t keys[HASH]; /* (prefix << 8 | byte) + 1, 0 = empty */
    uint16_t codes[HASH];
    std::memset(keys, 0, sizeof keys);
    BitSink bs(out);
    int width = min_bits + 1, next = eoi + 1;
    bs.put(clear, width);
    if (n == 0) {
        bs.put(eoi, width);
        bs.finish();
        return;
    }
    int prefix = data[0];
    for (size_t i = 1; i < n; ++i) {
        int c = data[i];
        uint32_t key = ((uint32_t)prefix << 8 | (uint32_t)c) + 1;
        uint32_t h = (key * 2654435761u) >> 19 & (HASH - 1);
        while (keys[h] && keys[h] != key) h = (h + 1) & (HASH - 1);
        if (keys[h] == key) {
            prefix = codes[h];
            continue;
        }
        bs.put(prefix, width);
        if (next < 4096) {
            keys[h] = key;
            codes[h] = (uint16_t)next;
            ++next;
            /* The decoder adds each entry one code later than this side does, so it widens when
               our `next` is one past a power of two; the code after this one may be next - 1. */
            if (next > (1 << width) && width < 12) ++width;
        } else {
            bs.put(clear, width);
            std::memset(keys, 0, sizeof keys);
            width = min_bits + 1;
            next = eoi + 1;
        }
        prefix = c;
    }
    bs.put(prefix, width);
    bs.put(eoi, width);
    bs.finish();
}

inline void put16(std::FILE *f, int v) {
    std::fputc(v & 0xFF, f);
    std::fputc((v >> 8) & 0xFF, f);
}

inline int bits_for(int count) {
    int b = 1;
    while ((1 << b) < count) ++b;
    return b;
}

} // namespace gif_detail

/* ---- writer ------------------------------------------------------------------------------- */

/* Opens path and writes the header. loop_count 0 = loop forever, N = play N+1 times, -1 = no
 * looping extension (play once). Width and height 1..65535. */
inline bool gif_begin(gif_writer *g, const char *path, int width, int height, int loop_count) {
    if (!g || !path || width < 1 || height < 1 || width > 65535 || height > 65535) return false;
    g->f = std::fopen(path, "wb");
    if (!g->f) return false;
    g->width = width;
    g->height = height;
    g->ok = true;
    std::fwrite("GIF89a", 1, 6, g->f);
    gif_detail::put16(g->f, width);
    gif_detail::put16(g->f, height);
    if (g->global) {
        std::fputc(0x80 | 0x70 | (g->global_bits - 1), g->f);
        std::fputc(0, g->f);
        std::fputc(0, g->f);
        unsigned char table[256 * 3] = {0};
        std::memcpy(table, g->global_palette, (size_t)g->global_count * 3);
        std::fwrite(table, 1, (size_t)(3 << g->global_bits), g->f);
    } else {
        std::fputc(0x70, g->f); /* no global table, 8 bits of colour resolution */
        std::fputc(0, g->f);
        std::fputc(0, g->f);
    }
    if (loop_count >= 0) {
        static const unsigned char app[] = {0x21, 0xFF, 0x0B, 'N', 'E', 'T', 'S', 'C', 'A', 'P', 'E', '2', '.', '0', 0x03, 0x01};
        std::fwrite(app, 1, sizeof app, g->f);
        gif_detail::put16(g->f, loop_count > 65535 ? 65535 : loop_count);
        std::fputc(0, g->f);
    }
    return !std::ferror(g->f);
}

/* Makes every following frame use this palette (call before gif_begin): count RGB entries. */
inline void gif_set_global_palette(gif_writer *g, const unsigned char *palette, int count) {
    if (count < 2) count = 2;
    if (count > 256) count = 256;
    g->global = true;
    g->global_count = count;
    std::memset(g->global_palette, 0, sizeof g->global_palette);
    std::memcpy(g->global_palette, palette, (size_t)count * 3);
    g->global_bits = gif_detail::bits_for(count);
}

/* Appends a full-size frame shown for delay_cs hundredths of a second. */
inline bool gif_frame(gif_writer *g, const unsigned char *pixels, int stride, int channels, int delay_cs,
                      const gif_frame_options *opt) {
    if (!g || !g->f || !g->ok || !pixels || (channels != 3 && channels != 4)) return false;
    const int w = g->width, h = g->height;
    if (stride == 0) stride = w * channels;
    gif_frame_options o = {0, 0};
    if (opt) o = *opt;

    unsigned char palette[256 * 3] = {0};
    int count;
    if (g->global) {
        count = g->global_count;
        std::memcpy(palette, g->global_palette, (size_t)count * 3);
    } else {
        g->hist.assign(32768, 0);
        g->sums.assign(3 * 32768, 0);
        gif_histogram_add(g->hist, g->sums, pixels, w, h, stride, channels);
        count = gif_median_cut(g->hist, g->sums, o.max_colors ? o.max_colors : 256, palette);
    }
    const int bits = gif_detail::bits_for(count);

    /* nearest palette entry per 6:6:6 colour, computed when first met */
    g->lookup.assign(1 << 18, -1);
    auto nearest = [&](int r, int gg, int b) -> int {
        int key = ((r >> 2) << 12) | ((gg >> 2) << 6) | (b >> 2);
        int16_t &slot = g->lookup[(size_t)key];
        if (slot >= 0) return slot;
        int cr = (r & ~3) + 2, cg = (gg & ~3) + 2, cb = (b & ~3) + 2;
        int best = 0, bd = 1 << 30;
        for (int i = 0; i < count; ++i) {
            int dr = cr - palette[3 * i], dg = cg - palette[3 * i + 1], db = cb - palette[3 * i + 2];
            /* weights close to the eye's sensitivity keep greens and skin tones steadier */
            int d = 3 * dr * dr + 4 * dg * dg + 2 * db * db;
            if (d < bd) {
                bd = d;
                best = i;
            }
        }
        slot = (int16_t)best;
        return best;
    };
    static const int bayer[8][8] = {{0, 32, 8, 40, 2, 34, 10, 42},  {48, 16, 56, 24, 50, 18, 58, 26},
                                    {12, 44, 4, 36, 14, 46, 6, 38}, {60, 28, 52, 20, 62, 30, 54, 22},
                                    {3, 35, 11, 43, 1, 33, 9, 41},  {51, 19, 59, 27, 49, 17, 57, 25},
                                    {15, 47, 7, 39, 13, 45, 5, 37}, {63, 31, 55, 23, 61, 29, 53, 21}};
    g->indices.resize((size_t)w * (size_t)h);
    for (int y = 0; y < h; ++y) {
        const unsigned char *p = pixels + (size_t)y * (size_t)stride;
        uint8_t *q = g->indices.data() + (size_t)y * (size_t)w;
        for (int x = 0; x < w; ++x, p += channels) {
            int r = p[0], gg = p[1], b = p[2];
            if (o.dither) {
                int d = (bayer[y & 7][x & 7] - 32) / 3; /* about +-10 levels */
                r = std::min(255, std::max(0, r + d));
                gg = std::min(255, std::max(0, gg + d));
                b = std::min(255, std::max(0, b + d));
            }
            q[x] = (uint8_t)nearest(r, gg, b);
        }
    }

    std::FILE *f = g->f;
    /* graphic control: disposal "do not dispose", no transparency */
    const unsigned char gce[4] = {0x21, 0xF9, 0x04, 0x04};
    std::fwrite(gce, 1, 4, f);
    gif_detail::put16(f, delay_cs < 0 ? 0 : (delay_cs > 65535 ? 65535 : delay_cs));
    std::fputc(0, f);
    std::fputc(0, f);
    std::fputc(0x2C, f);
    gif_detail::put16(f, 0);
    gif_detail::put16(f, 0);
    gif_detail::put16(f, w);
    gif_detail::put16(f, h);
    if (g->global) {
        std::fputc(0, f);
    } else {
        std::fputc(0x80 | (bits - 1), f);
        std::fwrite(palette, 1, (size_t)(3 << bits), f);
    }
    const int min_bits = bits < 2 ? 2 : bits;
    std::fputc(min_bits, f);
    g->out.clear();
    gif_detail::lzw_encode(g->indices.data(), g->indices.size(), min_bits, g->out);
    std::fwrite(g->out.data(), 1, g->out.size(), f);
    if (std::ferror(f)) g->ok = false;
    return g->ok;
}

/* Writes the trailer and closes the file; true when everything was written. */
inline bool gif_end(gif_writer *g) {
    if (!g || !g->f) return false;
    std::fputc(0x3B, g->f);
    bool ok = g->ok && !std::ferror(g->f);
    if (std::fclose(g->f) != 0) ok = false;
    g->f = nullptr;
    return ok;
}

#endif /* MORPH_SAMPLES_GIF_H */
