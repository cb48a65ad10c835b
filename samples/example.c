/* example.c - morph in plain C99: map a square onto a rotated, shrunken copy of itself with one
 * matching feature point, and render the halfway frame of two synthetic images. */
#include "morph.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define N 128
#define CHECK(call) do { morph_status s_ = (call); if (s_ != MORPH_OK) { \
    fprintf(stderr, "example: %s: %s %s\n", #call, morph_status_string(s_), diag.message); ok = 0; } } while (0)

int main(void)
{
    static unsigned char a[N * N * 4], b[N * N * 4], frame[N * N * 4];
    const double src[8] = {16, 16, 112, 16, 112, 112, 16, 112}, src_pt[2] = {64, 64}, dst_pt[2] = {60, 70};
    double dst[8], th = 0.35;
    morph_shape *s = NULL, *d = NULL;
    morph_map *map = NULL;
    morph_image ia = {a, N, N, 0, 4}, ib = {b, N, N, 0, 4}, out = {frame, N, N, 0, 4};
    morph_render_options ro;
    morph_map_info info;
    morph_diagnostic diag;
    int i, ok = 1;

    memset(&ro, 0, sizeof ro);
    memset(&diag, 0, sizeof diag);
    memset(&info, 0, sizeof info);
    for (i = 0; i < 4; ++i) { /* rotate by th about the centre and scale by 0.7 */
        double x = src[2 * i] - 64, y = src[2 * i + 1] - 64;
        dst[2 * i] = 64 + 0.7 * (cos(th) * x - sin(th) * y);
        dst[2 * i + 1] = 64 + 0.7 * (sin(th) * x + cos(th) * y);
    }
    for (i = 0; i < N * N; ++i) { /* a checkerboard and a colour ramp */
        int x = i % N, y = i / N, on = ((x / 16) + (y / 16)) & 1;
        a[4 * i] = a[4 * i + 1] = a[4 * i + 2] = (unsigned char)(on ? 230 : 30);
        b[4 * i] = (unsigned char)(2 * x); b[4 * i + 1] = (unsigned char)(2 * y); b[4 * i + 2] = 128;
        a[4 * i + 3] = b[4 * i + 3] = 255;
    }
    CHECK(morph_shape_create(NULL, &s));
    CHECK(morph_shape_create(NULL, &d));
    CHECK(morph_shape_add(s, MORPH_BOUNDARY, src, 4, NULL, NULL));
    CHECK(morph_shape_add(d, MORPH_BOUNDARY, dst, 4, NULL, NULL));
    CHECK(morph_shape_add(s, MORPH_POINT, src_pt, 1, NULL, NULL));
    CHECK(morph_shape_add(d, MORPH_POINT, dst_pt, 1, NULL, NULL));
    if (ok) CHECK(morph_map_build(s, d, NULL, &map, &diag));
    ro.t = ro.w = 0.5;
    if (ok) CHECK(morph_render_frame(map, &ia, &ib, &out, &ro));
    if (ok) CHECK(morph_map_get_info(map, &info));
    printf("example: %s, %d samples, %d dense triangles, centre pixel %d %d %d %d\n", ok ? "ok" : "FAILED",
           info.num_samples, info.num_dense_triangles[0], frame[4 * (N * N / 2 + N / 2)],
           frame[4 * (N * N / 2 + N / 2) + 1], frame[4 * (N * N / 2 + N / 2) + 2], frame[4 * (N * N / 2 + N / 2) + 3]);
    morph_map_destroy(map);
    morph_shape_destroy(s);
    morph_shape_destroy(d);
    return ok ? 0 : 1;
}
