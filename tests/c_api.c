/* Compiled as C99 with -pedantic -Werror: proves morph.h is a C header, and that the library
 * links into a C program. Each failed step returns its own number so the C++ test can say which. */
#include "morph.h"

#include <stdlib.h>
#include <string.h>

void morph_c_api_sizes(size_t out[8]);
int morph_c_api_smoke(void);

void morph_c_api_sizes(size_t out[8])
{
    out[0] = sizeof(morph_diagnostic);
    out[1] = sizeof(morph_cdt_input);
    out[2] = sizeof(morph_cdt_options);
    out[3] = sizeof(morph_cdt_info);
    out[4] = sizeof(morph_map_options);
    out[5] = sizeof(morph_map_info);
    out[6] = sizeof(morph_render_options);
    out[7] = sizeof(morph_status);
}

int morph_c_api_smoke(void)
{
    /* A 4x4 square with a 2x2 square hole: an annulus of 8 vertices, hence exactly 8 triangles. */
    static const double pts[] = {0, 0, 4, 0, 4, 4, 0, 4, 1, 1, 3, 1, 3, 3, 1, 3};
    static const int segs[] = {0, 1, 1, 2, 2, 3, 3, 0, 4, 5, 5, 6, 6, 7, 7, 4};
    static const double a[2] = {0, 0}, b[2] = {1, 0}, c[2] = {0, 1}, d[2] = {1, 1};
    morph_cdt_input in;
    morph_cdt_options opt;
    morph_cdt *cdt = NULL;
    morph_cdt_info info;
    morph_diagnostic diag;
    morph_shape *shape = NULL;
    morph_workspace *ws = NULL;
    morph_map *map = NULL;
    morph_map_options mopt;
    double *xy = NULL, area = 0.0;
    int *tri = NULL, i, count = -1, idx = -1;
    int result = 0;

    if (morph_version() != MORPH_VERSION) return 1;
    if (morph_status_string(MORPH_OK) == NULL || morph_status_string(MORPH_ERR_NON_FINITE) == NULL) return 2;
    if (strcmp(morph_status_string(MORPH_OK), morph_status_string(MORPH_ERR_OUT_OF_MEMORY)) == 0) return 3;
    if (morph_orient2d(a, b, c) <= 0 || morph_orient2d(a, c, b) >= 0) return 4;
    if (morph_incircle(a, b, d, c) != 0) return 5; /* the four corners of a square are cocircular */

    memset(&in, 0, sizeof in);
    memset(&opt, 0, sizeof opt);
    in.points = pts;
    in.num_points = 8;
    in.segments = segs;
    in.num_segments = 8;
    if (morph_triangulate(&in, &opt, &cdt, &diag) != MORPH_OK || cdt == NULL) return 6;
    if (morph_cdt_get_info(cdt, &info) != MORPH_OK) { result = 7; goto done; }
    if (info.num_vertices != 8 || info.num_triangles != 8 || info.num_constrained_edges != 8) { result = 8; goto done; }
    xy = (double *)malloc(sizeof(double) * 2 * (size_t)info.num_vertices);
    tri = (int *)malloc(sizeof(int) * 3 * (size_t)info.num_triangles);
    if (xy == NULL || tri == NULL) { result = 9; goto done; }
    if (morph_cdt_copy(cdt, xy, tri, NULL, NULL) != MORPH_OK) { result = 10; goto done; }
    for (i = 0; i < info.num_triangles; ++i) {
        const double *p = xy + 2 * tri[3 * i], *q = xy + 2 * tri[3 * i + 1], *r = xy + 2 * tri[3 * i + 2];
        area += 0.5 * ((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]));
    }
    if (area != 12.0) { result = 11; goto done; }

    if (morph_shape_create(NULL, &shape) != MORPH_OK || shape == NULL) { result = 12; goto done; }
    if (morph_shape_add(shape, MORPH_BOUNDARY, pts, 4, NULL, &idx) != MORPH_OK || idx != 0) { result = 13; goto done; }
    if (morph_shape_add_circle(shape, 2, 2, 0.5, 0, NULL, &idx) != MORPH_OK || idx != 1) { result = 14; goto done; }
    count = morph_shape_count(shape);
    if (count != 2) { result = 15; goto done; }

    /* two builds through a workspace: the first map recycled into it, the second destroyed */
    if (morph_workspace_create(NULL, &ws) != MORPH_OK || ws == NULL) { result = 16; goto done; }
    memset(&mopt, 0, sizeof mopt);
    mopt.workspace = ws;
    if (morph_map_build(shape, shape, &mopt, &map, &diag) != MORPH_OK || map == NULL) { result = 17; goto done; }
    if (morph_workspace_recycle(ws, map) != MORPH_OK) { map = NULL; result = 18; goto done; }
    map = NULL;
    if (morph_map_build(shape, shape, &mopt, &map, &diag) != MORPH_OK || map == NULL) { result = 19; goto done; }

done:
    morph_map_destroy(map);
    morph_workspace_destroy(ws);
    morph_shape_destroy(shape);
    morph_cdt_destroy(cdt);
    free(xy);
    free(tri);
    return result;
}
