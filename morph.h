/* morph.h - sketch-based image morphing and deformation with guaranteed feature correspondence.
 *
 * morph turns two sets of matching features (outlines, holes, loops, circles, strokes, points)
 * drawn on a source and a target shape into a dense, fold-free, bijective map in which every
 * feature sample lands exactly on its counterpart; then it renders morph frames and sketched
 * deformations with it, or exports the mesh for a GPU.
 *
 * Embedding: copy morph.h and morph.cpp into your project and compile morph.cpp as C++17; it
 * needs nothing but the C++ standard library. Or `make install PREFIX=...`.
 *
 * Conventions
 *   - Every name starts with morph_ (functions, types) or MORPH_ (macros, enum values).
 *   - Functions return a morph_status. MORPH_OK is 0, errors are negative, and
 *     morph_status_string() gives a fixed text for each. Where a call can say more (which
 *     constraint, segment, triangle, where), it fills an optional morph_diagnostic.
 *   - Option structs: an all-zero struct (or a NULL pointer) means "all defaults"; each field
 *     says what its zero means.
 *   - Stateful objects are opaque handles created and destroyed by the library. Outputs of a
 *     size the caller can learn first are written into caller-owned buffers: ask for the counts
 *     (a _info call), allocate, then copy.
 *   - Coordinates are doubles, in pixels for maps and images: x to the right, y down, pixel
 *     (i, j) covers the square [i, i+1] x [j, j+1] and its centre is (i + 0.5, j + 0.5).
 *   - Indices are 0-based int32.
 *
 * Memory: every allocation of a call goes through the optional morph_allocator it is given
 * (or, for calls on a handle, the one the handle was created with); NULL means malloc/free.
 * An allocation failure is reported as MORPH_ERR_OUT_OF_MEMORY and leaves no handle behind.
 * A tool that rebuilds maps or renders frames over and over can keep a morph_workspace, which
 * hands the big blocks one call frees to the next (see morph_workspace_create and
 * morph_render_options.workspace).
 *
 * Threads: the library has no global mutable state. Distinct handles may be used on distinct
 * threads at once. A built morph_cdt or morph_map is immutable: any number of threads may
 * query it and render from it at the same time. A morph_shape is not thread-safe while it is
 * being filled. Results are deterministic: the same input gives bit-identical output, whatever
 * the thread count or row split.
 *
 * License: MIT (see the end of this file).
 */
#ifndef MORPH_H
#define MORPH_H

#include <stddef.h>
#include <stdint.h>

#define MORPH_VERSION_MAJOR 0
#define MORPH_VERSION_MINOR 1
#define MORPH_VERSION_PATCH 0
#define MORPH_VERSION (MORPH_VERSION_MAJOR * 10000 + MORPH_VERSION_MINOR * 100 + MORPH_VERSION_PATCH)

#ifndef MORPH_API
#define MORPH_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* ============================================================================================
 * Status, diagnostics, allocation
 * ========================================================================================== */

typedef enum morph_status {
    MORPH_OK = 0,
    MORPH_PARTIAL = 1,                      /* done, but refinement stopped at a budget (counts in the info) */
    MORPH_ERR_INVALID_ARGUMENT = -1,        /* null pointer, negative count, bad enum value, bad index */
    MORPH_ERR_OUT_OF_MEMORY = -2,
    MORPH_ERR_NON_FINITE = -3,              /* NaN or infinity in the input */
    MORPH_ERR_DEGENERATE_INPUT = -4,        /* fewer than 3 distinct points, all collinear, zero length or area */
    MORPH_ERR_TOO_FEW_POINTS = -5,          /* a constraint has fewer points than its kind needs */
    MORPH_ERR_INTERSECTING_CONSTRAINTS = -6,/* two constraint segments cross or overlap */
    MORPH_ERR_SELF_INTERSECTION = -7,       /* a closed or open constraint crosses itself */
    MORPH_ERR_NO_INTERIOR = -8,             /* nothing is enclosed: no triangle is inside a boundary */
    MORPH_ERR_OUTSIDE_SHAPE = -9,           /* a feature (or a queried point) lies outside every boundary or inside a hole */
    MORPH_ERR_HOLE_OUTSIDE = -10,           /* a hole is not inside a boundary */
    MORPH_ERR_MISMATCH = -11,               /* source and target constraints differ in kind, count or attributes */
    MORPH_ERR_TOPOLOGY = -12,               /* the two sides differ in topology: no feature-preserving bijection exists */
    MORPH_ERR_FOLDOVER = -13,               /* triangles invert in the target and could not be repaired */
    MORPH_ERR_SOLVER = -14,                 /* an iterative solve did not converge */
    MORPH_ERR_LIMIT = -15,                  /* over a documented size limit (vertices, image size, file size) */
    MORPH_ERR_PARSE = -16,                  /* a .morph text is malformed (line and column in the diagnostic) */
    MORPH_ERR_IO = -17,                     /* a file could not be read */
    MORPH_ERR_BUFFER_TOO_SMALL = -18,       /* a caller buffer's capacity is less than the count asked for */
    MORPH_ERR_IMAGE = -19,                  /* an image view is unusable: null data, zero size, short stride, bad channel count */
    MORPH_ERR_INTERNAL = -100,              /* a safety cap was hit; please report the input */
    MORPH_STATUS_FORCE_32 = 0x7FFFFFFF
} morph_status;

/* A fixed English text for a status ("ok", "invalid argument", ...). Never NULL. */
MORPH_API const char *morph_status_string(morph_status status);

/* Which side of a map a constraint, vertex or point belongs to. */
typedef enum morph_side {
    MORPH_SRC = 0,
    MORPH_DST = 1,
    MORPH_SIDE_FORCE_32 = 0x7FFFFFFF
} morph_side;

#define MORPH_DIAG_MAX_TRIANGLES 16

/* What went wrong and where. Every field that does not apply is -1 (indices) or 0 (positions).
 * inverted[] lists up to MORPH_DIAG_MAX_TRIANGLES inverted target triangles of a fold-over
 * (inverted or flat: an area of at most 1e-9 times the longest edge squared, whose inverse map
 * would be useless; the coarse triangle index, its three sample indices, and their target
 * positions), with the
 * total in inverted_count: what a sketching UI shows the user. For a coarse fold-over,
 * suggest_sample names the target sample whose move unfolds the most triangles around it, and
 * suggest_x, suggest_y where to move it (-1 when no single move helps). */
typedef struct morph_diagnostic {
    morph_status status;
    char message[320];
    int constraint;        /* index of the (first) offending constraint, in the order added */
    int other_constraint;  /* the second one, for crossings and mismatches */
    int side;              /* MORPH_SRC, MORPH_DST, or -1 */
    int segment;           /* segment index within `constraint` (segment k joins point k and k+1) */
    int other_segment;     /* segment index within `other_constraint` */
    int index;             /* a point, vertex or triangle index, as the message says */
    double x, y;           /* a location: an intersection, a stray point */
    int line, column;      /* 1-based position in a .morph text, or 0 */
    int inverted_count;
    struct {
        int triangle;
        int samples[3];
        double xy[6];
    } inverted[MORPH_DIAG_MAX_TRIANGLES];
    int suggest_sample;
    double suggest_x, suggest_y;
} morph_diagnostic;

/* An allocator hook. alloc returns NULL on failure; free accepts NULL. Either field NULL means
 * both are malloc/free. user is passed back unchanged. Calls that run on several threads at
 * once through the same hook need it thread-safe: a render with threads > 1, and renders or
 * first point queries (morph_map_point) of maps made with the hook on several threads. */
typedef struct morph_allocator {
    void *(*alloc)(void *user, size_t size);
    void (*free)(void *user, void *ptr);
    void *user;
} morph_allocator;

/* The library's version as MORPH_VERSION computes it; lets a program check the header it was
 * compiled with against the library it runs with. */
MORPH_API int morph_version(void);

/* ============================================================================================
 * Constrained Delaunay triangulation (usable on its own: polygon triangulation, meshing)
 * ========================================================================================== */

/* Input of morph_triangulate. points holds num_points (x, y) pairs; segments holds num_segments
 * pairs of point indices (constraint edges); holes holds num_holes (x, y) seed points: the
 * region around each seed, bounded by constraints, is removed. */
typedef struct morph_cdt_input {
    const double *points;
    int num_points;
    const int *segments;
    int num_segments;
    const double *holes;
    int num_holes;
} morph_cdt_input;

/* What triangles morph_triangulate keeps. */
typedef enum morph_region_mode {
    MORPH_REGION_ENCLOSED = 0,  /* default: keep triangles enclosed an odd number of times by constraint
                                   loops (outside boundaries and inside holes removed, islands in holes kept),
                                   minus the hole seeds' regions. If constraints enclose nothing, MORPH_ERR_NO_INTERIOR */
    MORPH_REGION_HULL = 1,      /* keep the whole convex hull, minus the hole seeds' regions */
    MORPH_REGION_FORCE_32 = 0x7FFFFFFF
} morph_region_mode;

/* Options of morph_triangulate; all zero means: no refinement, enclosed region, crossings and
 * duplicates handled as below. */
typedef struct morph_cdt_options {
    int refine;                /* non-zero: Delaunay refinement with the bounds below */
    double min_angle_deg;      /* refinement angle bound; 0 = 20 degrees; clamped to [0, 34] */
    double max_area;           /* refinement area bound in input units squared; 0 = none */
    int max_steiner;           /* refinement budget of added vertices; 0 = 16 * (points + segments) + 100000 */
    double min_edge_rel;       /* edges shorter than this fraction of the input's extent are not split; 0 = 1e-9 */
    morph_region_mode region;
    int split_crossings;       /* non-zero: properly crossing segments are split at a new vertex at the
                                  crossing; zero (default): MORPH_ERR_INTERSECTING_CONSTRAINTS naming both */
    int reject_duplicates;     /* non-zero: exact duplicate points are an error; zero: merged and counted */
    const morph_allocator *allocator;
} morph_cdt_options;

typedef struct morph_cdt morph_cdt;

/* Counts of a built triangulation. */
typedef struct morph_cdt_info {
    int num_vertices;          /* input points (duplicates included, see vertex_of_point) plus added ones */
    int num_triangles;
    int num_constrained_edges; /* output edges lying on input segments */
    int num_duplicates;        /* input points merged into an earlier identical point */
    int num_steiner;           /* vertices added (crossings, segment splits, refinement) */
    int num_unrefined_small_angle;  /* bad triangles left alone beside small input angles */
    int num_unrefined_budget;       /* bad triangles left when a budget or the minimum edge length stopped refinement */
    double min_angle_deg;      /* smallest angle in the output */
    double max_area;           /* largest triangle area in the output */
} morph_cdt_info;

/* Builds the constrained Delaunay triangulation of the input (Bowyer-Watson insertion in
 * spatially coherent order, exact predicates, a vertex at infinity instead of a super triangle),
 * inserts the segments, removes the regions as options->region says, and, if asked, refines it
 * to the quality bounds. A segment running exactly through other points is split there; exact
 * duplicate points are merged; a segment given twice is inserted once (a bounding one still
 * counts twice for the enclosed region, as overlapping outlines do). Non-finite coordinates: MORPH_ERR_NON_FINITE with the point's
 * index in diag->index. Segment indices out of range: MORPH_ERR_INVALID_ARGUMENT. Returns
 * MORPH_PARTIAL (with a usable *out) when refinement stopped at a budget. */
MORPH_API morph_status morph_triangulate(const morph_cdt_input *input, const morph_cdt_options *options,
                                         morph_cdt **out, morph_diagnostic *diag);

/* Frees a triangulation; NULL is ignored. */
MORPH_API void morph_cdt_destroy(morph_cdt *cdt);

/* Fills *info. */
MORPH_API morph_status morph_cdt_get_info(const morph_cdt *cdt, morph_cdt_info *info);

/* Copies the output into caller buffers of the sizes the info gives; any pointer may be NULL.
 *   xy:           2 * num_vertices doubles. The first num_points vertices are the input points in
 *                 input order (a merged duplicate repeats its twin's position), added ones follow.
 *   triangles:    3 * num_triangles vertex indices, counter-clockwise (y up; clockwise on screen)
 *   neighbors:    3 * num_triangles triangle indices, neighbour k across edge (v_k, v_k+1), -1 at the border
 *   constrained:  3 * num_triangles flags, 1 where edge (v_k, v_k+1) lies on an input segment
 * Vertex indices in triangles never name a merged duplicate: they use its twin. */
MORPH_API morph_status morph_cdt_copy(const morph_cdt *cdt, double *xy, int *triangles, int *neighbors,
                                      unsigned char *constrained);

/* For each vertex, where it came from: segment[i] is the input segment an added vertex lies on
 * (-1 for input points and refinement vertices off the segments) and t[i] its parameter along
 * that segment from its first point (0..1). vertex_of_point (num_points ints) gives for each input
 * point the vertex that represents it (itself, or its earlier duplicate). Any pointer may be NULL. */
MORPH_API morph_status morph_cdt_copy_origins(const morph_cdt *cdt, int *segment, double *t, int *vertex_of_point);

/* Exact predicates, exposed for tests and callers: the sign of the orientation of (a, b, c)
 * (positive when counter-clockwise with y up) and of the in-circle test of d against the circle
 * through a, b, c (positive when d is inside and a, b, c counter-clockwise). Exact for all
 * finite doubles whose products do not overflow. */
MORPH_API int morph_orient2d(const double a[2], const double b[2], const double c[2]);
MORPH_API int morph_incircle(const double a[2], const double b[2], const double c[2], const double d[2]);

/* ============================================================================================
 * Shapes: one side's features
 * ========================================================================================== */

typedef enum morph_kind {
    MORPH_BOUNDARY = 0,  /* closed outer outline; its inside is part of the shape */
    MORPH_HOLE = 1,      /* closed outline inside a boundary; its inside is not part of the shape */
    MORPH_LOOP = 2,      /* closed feature curve inside the shape; its inside is mapped as one patch */
    MORPH_CIRCLE = 3,    /* a loop given as centre, radius and start angle */
    MORPH_STROKE = 4,    /* open feature polyline inside the shape */
    MORPH_POINT = 5,     /* a single feature point inside the shape */
    MORPH_KIND_FORCE_32 = 0x7FFFFFFF
} morph_kind;

/* Per-constraint attributes; all zero means "sample by the map's spacing". */
typedef struct morph_constraint_options {
    int samples;   /* exact number of samples on both sides (>= 2 stroke, >= 3 closed); 0 = from spacing */
    int exact;     /* non-zero: the given points are the samples (both sides need equal counts) */
    int tag;       /* the caller's label, e.g. the line of a .morph block; copied into diagnostics as `line` */
    int corners;   /* non-zero: every given point is also a sample (corners stay sharp on any spacing), with
                      samples by the spacing (or `samples`) between them; both sides alike. The `frame`
                      rectangle of a .morph file is added so, so its four corners are always samples */
} morph_constraint_options;

typedef struct morph_shape morph_shape;

/* Creates an empty shape; allocator may be NULL. */
MORPH_API morph_status morph_shape_create(const morph_allocator *allocator, morph_shape **out);

/* Frees a shape; NULL is ignored. */
MORPH_API void morph_shape_destroy(morph_shape *shape);

/* Appends a constraint of the given kind (not MORPH_CIRCLE) from num_points (x, y) pairs. A closed
 * kind is given without repeating its first point (an equal last point is dropped); its first
 * point is where sampling starts. options may be NULL. Checks only the count and finiteness;
 * geometry is validated when a map is built. Returns the constraint's index through *index
 * (may be NULL). */
MORPH_API morph_status morph_shape_add(morph_shape *shape, morph_kind kind, const double *xy, int num_points,
                                       const morph_constraint_options *options, int *index);

/* Appends a circle of centre (cx, cy) and radius r whose first sample sits at angle_deg
 * (0 = +x, 90 = +y). */
MORPH_API morph_status morph_shape_add_circle(morph_shape *shape, double cx, double cy, double r, double angle_deg,
                                              const morph_constraint_options *options, int *index);

/* Number of constraints in the shape (0 for NULL). */
MORPH_API int morph_shape_count(const morph_shape *shape);

/* Reads back constraint i: its kind, its point count (a circle reports 0 points and its
 * parameters through circle[4] = cx, cy, r, angle), and copies its points into xy if xy is
 * non-NULL and capacity (in points) is enough. Any output pointer may be NULL. */
MORPH_API morph_status morph_shape_get(const morph_shape *shape, int i, morph_kind *kind, int *num_points,
                                       double *xy, int capacity, double circle[4],
                                       morph_constraint_options *options);

/* ============================================================================================
 * Maps: the dense bijective correspondence between two shapes
 * ========================================================================================== */

typedef enum morph_map_mode {
    MORPH_MAP_DIRECT = 0,  /* default: each patch mapped by one harmonic map straight onto its target
                              (affine on triangular patches: exact for any affine target); polygon patches
                              (loop interiors, repaired regions) through the disk */
    MORPH_MAP_DISK = 1,    /* the paper's composite: source and target patch each mapped to the unit disk,
                              corners matched by a disk-to-disk map, composed; where the composite carries
                              the source patch mesh to a valid mesh (usually everywhere), that image is the
                              target mesh, so both directions are one piecewise-linear map */
    MORPH_MAP_MODE_FORCE_32 = 0x7FFFFFFF
} morph_map_mode;

/* Options of morph_map_build; all zero means defaults. */
/* Edge weights of the harmonic maps. */
typedef enum morph_weights {
    MORPH_WEIGHTS_AUTO = 0,        /* default: cotangent weights (the discrete harmonic map; non-negative on a
                                      Delaunay mesh), mean-value weights for a patch mesh that is not Delaunay */
    MORPH_WEIGHTS_MEAN_VALUE = 1,  /* mean-value weights for every patch: positive on any mesh, not symmetric
                                      (solved by BiCGSTAB), still exact for affine targets */
    MORPH_WEIGHTS_FORCE_32 = 0x7FFFFFFF
} morph_weights;

/* A workspace keeps the big blocks of memory (64 KiB and more) that map builds (and render
 * calls, see morph_render_options) free, and hands them to the next call that uses it. First-touch page faults are a large part of a big
 * build's time (on the machine of README.md 9-14 us per 4 KiB page, some 350 MB at a million
 * vertices): a tool that rebuilds a map on every drag of a stroke keeps one workspace, and after
 * the first build its builds mostly reuse memory they have touched before. A workspace is used
 * by one call at a time, holds what it keeps until it is destroyed, and serves only builds with
 * the allocator it was created with. A build without one reuses the blocks it frees itself
 * (its triangulation's, above all) for its later arrays, within the call only: with the C
 * allocator a block is given back to the size of the array it then holds (realloc), with a
 * caller's allocator it is at most a quarter bigger than that array. */
typedef struct morph_workspace morph_workspace;

typedef struct morph_map_options {
    double spacing;        /* sample spacing in pixels along the longer side of each constraint; 0 = 8 */
    double max_area;       /* dense triangle area bound in px^2; 0 = spacing^2 */
    double min_angle_deg;  /* dense mesh angle bound; 0 = 25 */
    morph_map_mode mode;
    double tolerance;      /* CG relative residual; 0 = 1e-10 */
    int no_repair;         /* non-zero: fail with MORPH_ERR_FOLDOVER instead of repairing fold-overs */
    int max_vertices;      /* limit on dense vertices per side; 0 = 4,000,000 */
    const morph_allocator *allocator;
    morph_weights weights;
    morph_workspace *workspace; /* optional: big blocks are taken from it and freed into it (see above) */
    /* Smoothing, the build's last stage (with smooth set): the map the patches make is
     * creased along the coarse triangles' edges; the stage lowers the symmetric Dirichlet
     * distortion over the whole source dense mesh with every feature vertex pinned (samples
     * exact, features linear between samples) and never inverts a triangle. The smoothed map
     * is one piecewise-linear map both ways (the target mesh is the source mesh carried by
     * it), and its frames draw the dense mesh. */
    int smooth;               /* non-zero: smooth the map; zero (the default for now): the unsmoothed
                                 map, the paper's. Smoothing costs 4-7x the build's time (see
                                 docs/PERFORMANCE.md), so it is the caller's choice */
    int smooth_iterations;    /* iteration budget of the smoothing; 0 = 30 */
    double smooth_ms;         /* time budget in ms for interactive callers; 0 = none. Unlike the
                                 iteration budget, a time budget makes the map depend on the
                                 machine's speed (not bit-identical from run to run) */
} morph_map_options;

typedef struct morph_map morph_map;

/* Figures of a built map. */
typedef struct morph_map_info {
    int num_constraints;
    int num_samples;             /* coarse vertices: samples of all constraints, shared junctions once */
    int num_coarse_triangles;
    int num_patches;             /* coarse triangles plus polygon patches */
    int num_polygon_patches;     /* loop interiors and repaired regions mapped as one polygon */
    int num_mean_value_patches;  /* patches solved with mean-value weights (not Delaunay) */
    int inverted_coarse;         /* coarse target triangles inverted or degenerate before repair */
    int repaired_by_layer[5];    /* folds fixed by repair layers L0..L4: coarse triangles for L1 and L2;
                                    for L3 the coarse triangles it untangled plus the dense triangles of
                                    patch maps it re-meshed or untangled, or the coarse folds a
                                    travelling point caused (L0 refuses, L4 reports) */
    int num_dense_vertices[2];   /* per side */
    int num_dense_triangles[2];
    int inverted_dense;          /* inverted dense triangles after everything, both directions (0 on success) */
    double max_feature_error;    /* px, largest |map(sample) - counterpart| either way */
    double conformal_mean;       /* area-weighted mean of sigma1/sigma2 over the dense source triangles */
    double conformal_max;
    double area_distortion_max;  /* max of sigma1*sigma2 / (global area ratio) or its inverse */
    int cg_iterations;           /* total over all solves */
    double cg_max_residual;      /* largest relative residual reached */
    double ms_sampling, ms_coarse, ms_dense, ms_solve, ms_compose, ms_total;
    size_t bytes;                /* memory held by the map after the build (a side's first
                                  * morph_map_point adds its point-location grid, about 25
                                  * bytes per dense vertex of the side, and the first rigid-path
                                  * call its set-up, see MORPH_PATH_RIGID) */
    double ms_assembly;          /* the part of ms_solve spent building the linear systems (edge
                                  * weights, matrices, right-hand sides); the rest solves them */
    int num_affine_patches;      /* MORPH_MAP_DISK: triangular patches whose disk composite folded their
                                    mesh, mapped by the affine map instead (the direct mode's) */
    int num_frame_triangles;     /* triangles a frame rasterises: a triangular patch that is one affine
                                    map (every one in the direct mode, unless reshaped by repair) is drawn
                                    as its coarse triangle, the rest by their dense triangles */
    double crease_p95;           /* crease of the source dense mesh: for each interior dense edge not on a
                                    feature, |J1 - J2|_F / ((|J1|_F + |J2|_F) / 2), J1 and J2 the Jacobians of
                                    its two triangles' affine maps (source to target); the 95th percentile */
    double crease_max;           /* and the largest */
    double symmetric_dirichlet;  /* area-weighted mean over the source dense triangles of |J|^2 + |J^-1|^2,
                                    J scaled by the global area ratio (4 for a similarity) */
    int smooth_iterations;       /* smoothing iterations taken (0: off, or nothing to smooth) */
    double smooth_ms;            /* time the smoothing took (part of ms_total) */
} morph_map_info;

/* Builds the map from a source and a target shape whose constraints match one to one in kind,
 * order and attributes. Validates both shapes first (each failure names the constraint, side,
 * segment and location in diag), samples each constraint equally on both sides, triangulates the
 * source samples, copies the connectivity to the target, repairs fold-overs (unless
 * options->no_repair), refines every patch into a dense conforming mesh, and solves the harmonic
 * maps. A point feature that has to travel round another feature (across a stroke, round its
 * free end) folds every shared connectivity: when repair fails, the map is built again without
 * the isolated points, and each is then pushed in along a path that crosses no feature (the map
 * stays a bijection, and is strongly distorted along that path). The result is immutable and
 * may be shared between threads. Every built map has each feature sample within 1e-4 px of its
 * counterpart both ways (max_feature_error, checked on every build; a build that misses it
 * fails with MORPH_ERR_INTERNAL). Coordinates are resolved to 1e-10 of their largest magnitude
 * on that side: two consecutive points of a constraint closer than that, or a closed outline
 * thinner than that everywhere, are MORPH_ERR_DEGENERATE_INPUT. */
MORPH_API morph_status morph_map_build(const morph_shape *src, const morph_shape *dst, const morph_map_options *options,
                                       morph_map **out, morph_diagnostic *diag);

/* Frees a map; NULL is ignored. */
MORPH_API void morph_map_destroy(morph_map *map);

/* Creates an empty workspace whose blocks come from `allocator` (NULL: malloc/free). */
MORPH_API morph_status morph_workspace_create(const morph_allocator *allocator, morph_workspace **out);

/* Frees the workspace and every block it keeps; NULL is ignored. Maps built with it stay valid:
 * a map owns its memory. */
MORPH_API void morph_workspace_destroy(morph_workspace *ws);

/* Destroys `map` and keeps its big blocks in `ws` for the next build: the usual end of a map
 * that an interactive tool replaces. The map is destroyed in every case; MORPH_ERR_INVALID_ARGUMENT
 * (and nothing kept) when ws is NULL or was created with another allocator than the map's. */
MORPH_API morph_status morph_workspace_recycle(morph_workspace *ws, morph_map *map);

/* Fills *info. */
MORPH_API morph_status morph_map_get_info(const morph_map *map, morph_map_info *info);

/* Copies the coarse mesh: src_xy and dst_xy (2 * num_samples doubles each), triangles
 * (3 * num_coarse_triangles sample indices, counter-clockwise in the source with y up), and
 * patch_of_triangle (num_coarse_triangles ints: the patch each coarse triangle belongs to; a
 * polygon patch groups several). Any pointer may be NULL. When the last repair layer untangled
 * the dense mesh (a fold no patch could absorb), a coarse triangle may still be inverted in
 * dst_xy: the dense meshes are the map, and the coarse one is where it started. A pushed
 * (travelling) point is a sample but the corner of no coarse triangle. */
MORPH_API morph_status morph_map_copy_coarse(const morph_map *map, double *src_xy, double *dst_xy, int *triangles,
                                             int *patch_of_triangle);

/* Copies one side's dense mesh: xy (2 * num_dense_vertices[side] doubles), triangles
 * (3 * num_dense_triangles[side] indices), mapped (2 * num_dense_vertices[side] doubles: each
 * vertex's image on the other side), and patch (num_dense_triangles[side] ints). Any pointer may
 * be NULL. */
MORPH_API morph_status morph_map_copy_dense(const morph_map *map, morph_side side, double *xy, int *triangles,
                                            double *mapped, int *patch);

/* Maps a point from one side to the other: from MORPH_SRC gives the target position, from
 * MORPH_DST the source position. MORPH_ERR_OUTSIDE_SHAPE when the point is outside the shape.
 * The first call for a side builds that side's point-location grid (linear in its dense
 * triangles; a build does not make it, since rendering and export do not need it) through the
 * map's allocator, once, even when many threads make their first calls at once; later calls
 * allocate nothing. When that allocation fails: MORPH_ERR_OUT_OF_MEMORY, and a later call
 * tries again. */
MORPH_API morph_status morph_map_point(const morph_map *map, morph_side from, double x, double y, double *out_x,
                                       double *out_y);

/* Number of dense triangles inverted (or degenerate) in the intermediate mesh at shape parameter t
 * (linear vertex paths); t outside [0, 1] is clamped. Returns -1 for a NULL map. */
MORPH_API int morph_map_inverted_at(const morph_map *map, double t);

/* ============================================================================================
 * Rendering
 * ========================================================================================== */

/* An 8-bit image view; the caller owns the pixels. stride is in bytes between rows (0 means
 * width * channels, at most 2^31 - 1); channels is 1 (grey), 3 (RGB) or 4 (RGBA, straight
 * alpha). Width and height are at most 32768; larger views get MORPH_ERR_IMAGE. */
typedef struct morph_image {
    unsigned char *data;
    int width, height;
    int stride;
    int channels;
} morph_image;

typedef enum morph_background {
    MORPH_BG_TRANSPARENT = 0,  /* outside the shape: zero (alpha 0) */
    MORPH_BG_COLOR = 1,        /* outside the shape: options->color */
    MORPH_BG_IMAGE = 2,        /* outside the shape: options->background (same size as the output) */
    MORPH_BG_DISSOLVE = 3,     /* outside the shape: the two whole images cross-dissolved at w, unwarped */
    MORPH_BG_KEEP = 4,         /* leave the output's pixels outside the shape as they are */
    MORPH_BG_FORCE_32 = 0x7FFFFFFF
} morph_background;

typedef enum morph_quality {
    MORPH_QUALITY_FAST = 0,    /* one bilinear sample per pixel */
    MORPH_QUALITY_HIGH = 1,    /* where the map shrinks, average up to 8x8 bilinear subsamples per pixel */
    MORPH_QUALITY_FORCE_32 = 0x7FFFFFFF
} morph_quality;

/* The widest instruction set a render call may use. Every path gives the same pixels, bit for
 * bit: a limit is there to check a build or a CPU against the plain path, or to compare paths. */
typedef enum morph_simd {
    MORPH_SIMD_BEST = 0,       /* the widest the build and the CPU have (AVX-512, AVX2 or SSE2 on x86-64) */
    MORPH_SIMD_NONE = 1,       /* the plain C++ path only */
    MORPH_SIMD_SSE2 = 2,       /* at most SSE2 */
    MORPH_SIMD_AVX2 = 3,       /* at most AVX2 */
    MORPH_SIMD_FORCE_32 = 0x7FFFFFFF
} morph_simd;

/* How the vertices travel between the two ends of a morph (the shape at t strictly between 0
 * and 1); both paths give exactly the source mesh at t = 0 and the target mesh at t = 1. */
typedef enum morph_path {
    MORPH_PATH_LINEAR = 0,     /* each dense vertex on the straight line from its source to its target
                                  position (the default): cheap, and a part that turns shrinks and can
                                  fold part way */
    MORPH_PATH_RIGID = 1,      /* as-rigid-as-possible: each dense triangle's rotation and stretch are
                                  interpolated and the vertices fitted to them by least squares, the
                                  area-weighted centroid moving on a straight line; a part turns
                                  instead of collapsing. Every intermediate mesh is checked with the
                                  exact orientation test and corrected where it folds (see
                                  morph_path_info). The first rigid call on a map builds its set-up
                                  (a factorised system, once per map, thread-safe, through the map's
                                  allocator; about 600 bytes per dense vertex at 10k vertices, the
                                  factor growing as n log n), which later calls reuse */
    MORPH_PATH_FORCE_32 = 0x7FFFFFFF
} morph_path;

/* What a path needed at one t. */
typedef struct morph_path_info {
    int inverted_before;       /* dense triangles inverted or flat (exact test) in the path's own positions */
    int corrected_vertices;    /* vertices the fold correction moved (0 when nothing folded) */
    int inverted;              /* dense triangles still inverted or flat in the positions used: 0 unless
                                  the correction failed (the frame is then drawn with its overlaps) */
} morph_path_info;

/* The intermediate mesh's vertex positions at shape parameter t (clamped to [0, 1]) on `path`:
 * the source side's dense vertices (morph_map_copy_dense with MORPH_SRC gives the triangles), 2 *
 * num_dense_vertices[MORPH_SRC] doubles into xy (capacity in vertices; xy may be NULL to learn
 * only the info). info may be NULL. Errors: MORPH_ERR_INVALID_ARGUMENT (NULL map, bad path),
 * MORPH_ERR_BUFFER_TOO_SMALL, MORPH_ERR_OUT_OF_MEMORY (the rigid set-up or the call's scratch;
 * a later call tries again). */
MORPH_API morph_status morph_map_positions_at(const morph_map *map, double t, morph_path path, double *xy, int capacity,
                                              morph_path_info *info);

/* Number of dense triangles inverted (or degenerate) in the intermediate mesh at t on `path`, as
 * a frame draws it (after the rigid path's correction; morph_map_positions_at tells what it
 * needed); t is clamped. Returns -1 for a NULL map, a bad path or an allocation failure. */
MORPH_API int morph_map_inverted_on_path(const morph_map *map, double t, morph_path path);

/* Options of the render calls; all zero means: t = w = 0, transparent background, fast, all rows,
 * anti-aliased outline, calling thread only, linear path. */
typedef struct morph_render_options {
    double t;                  /* shape parameter, 0 = source shape, 1 = target shape; clamped to [0, 1] */
    double w;                  /* colour parameter, 0 = source colours, 1 = target colours; clamped to [0, 1] */
    morph_background background;
    unsigned char color[4];    /* for MORPH_BG_COLOR (and the deformation's colour fill) */
    const morph_image *background_image;
    morph_quality quality;
    int row_begin, row_end;    /* render only rows [row_begin, row_end); both 0 = all rows */
    int no_antialias;          /* non-zero: hard outline (pixel centres inside) */
    int threads;               /* 0 or 1 = calling thread only; N > 1 = up to N std::threads */
    morph_simd simd;           /* the widest instruction set to use (0 = the best there is) */
    morph_workspace *workspace; /* optional: the call's scratch (see below) */
    morph_path path;           /* how vertices travel (0 = MORPH_PATH_LINEAR); with MORPH_PATH_RIGID a
                                  frame draws the dense mesh, each triangle its own affine map */
    morph_path_info *path_info; /* optional: receives what the path needed at t */
} morph_render_options;

/* A call renders with scratch of its own: the intermediate mesh, the band buffers, and for a
 * deformation an image-sized layer and the inpainting's arrays. Its big blocks come from and go
 * back to options->workspace when one is given (created with the map's allocator, used by one
 * call at a time; the call's worker threads share it under a lock), so a caller that renders
 * frame after frame, or an edit on every drag, touches no fresh memory after the first call;
 * without one they come from the allocator each call, and how much of that is fresh pages
 * depends on the allocator's state (with glibc, up to some 110 page faults a 1024x1024 frame
 * over a 10k-vertex map, 6,900 a deformation). The pixels are the same with or without it. */

/* Renders the morph frame at (t, w) into out: each output pixel inside the intermediate shape
 * gets w * target(p_t) + (1 - w) * source(p_s), both sampled bilinearly with clamped edges, with
 * premultiplied alpha; the outline is anti-aliased by exact coverage. src and dst may have any
 * sizes; out's channel count may differ from theirs (grey is expanded, alpha added as 255).
 * Output is bit-identical whatever the row split or thread count. */
MORPH_API morph_status morph_render_frame(const morph_map *map, const morph_image *src, const morph_image *dst,
                                          morph_image *out, const morph_render_options *options);

typedef enum morph_fill {
    MORPH_FILL_INPAINT = 0,      /* default: harmonic (Laplace) inpainting from the surrounding pixels */
    MORPH_FILL_TRANSPARENT = 1,  /* zero, alpha 0 */
    MORPH_FILL_COLOR = 2,        /* options->color */
    MORPH_FILL_BACKGROUND = 3,   /* options->background_image */
    MORPH_FILL_FORCE_32 = 0x7FFFFFFF
} morph_fill;

/* Renders a deformation (edit) of one image: the map's source side is the region before the
 * edit, its target side the region after it. out (same size and channel count as image, not
 * aliasing it) gets the image outside both regions, the source region's pixels pulled through
 * the inverse map inside the target region (anti-aliased outline), and the vacated area (inside
 * the source region, outside the target region) filled as fill says. options->t in (0, 1)
 * renders the edit part way, for an animation; 0 (the default) and 1 render the whole edit.
 * options->w, background and row ranges are ignored here. ms_inpaint (may be NULL) receives the
 * time the fill took. Its scratch includes an image-sized layer (see options->workspace). */
MORPH_API morph_status morph_render_deform(const morph_map *map, const morph_image *image, morph_image *out,
                                           morph_fill fill, const morph_render_options *options, double *ms_inpaint);

/* ============================================================================================
 * Mesh export for GPUs
 * ========================================================================================== */

/* The counts the export needs: vertices and triangles of the intermediate mesh. */
MORPH_API morph_status morph_mesh_export_size(const morph_map *map, int *num_vertices, int *num_triangles);

/* Writes the intermediate mesh at shape parameter t: positions (2 floats per vertex, pixels),
 * uv_src and uv_dst (2 floats per vertex, normalized by the source image size src_w x src_h and
 * the target size dst_w x dst_h; u right, v down), and indices (3 per triangle). Any pointer may
 * be NULL; capacities are in vertices and triangles. Draw it with one two-texture shader mixing
 * the two samples at w.
 * Conventions:
 *   - Winding: every triangle is counter-clockwise with y up, so clockwise on screen (pixel
 *     coordinates, y down); after the y flip below it is counter-clockwise in clip space, which
 *     is OpenGL's default front face.
 *   - Positions are in output pixels of the library's convention (pixel (i, j) covers
 *     [i, i+1] x [j, j+1]). For an output of W x H pixels: x_clip = 2 x / W - 1 and
 *     y_clip = 1 - 2 y / H (the y flip), so the rectangle (0,0)-(W,H) fills the viewport.
 *   - UVs are the source (target) pixel position divided by the image size, exactly: they span
 *     [0, 1] over the image with no half-pixel offset, which is what a GPU's texture lookup
 *     expects (texel i's centre is at u = (i + 0.5) / width); sample with linear filtering and
 *     clamp-to-edge to match morph_render_frame.
 *   - The outline is not anti-aliased here: the GPU rasterises the triangles as they are, where
 *     morph_render_frame computes each outline pixel's exact coverage. Inside the shape the two
 *     agree to within rounding of the texture filtering. */
MORPH_API morph_status morph_mesh_export(const morph_map *map, double t, int src_w, int src_h, int dst_w, int dst_h,
                                         float *positions, float *uv_src, float *uv_dst, int vertex_capacity,
                                         uint32_t *indices, int triangle_capacity);

/* morph_mesh_export with the positions on `path` (morph_mesh_export is MORPH_PATH_LINEAR); info
 * (may be NULL) receives what the path needed. MORPH_ERR_OUT_OF_MEMORY as morph_map_positions_at. */
MORPH_API morph_status morph_mesh_export_path(const morph_map *map, double t, morph_path path, int src_w, int src_h,
                                              int dst_w, int dst_h, float *positions, float *uv_src, float *uv_dst,
                                              int vertex_capacity, uint32_t *indices, int triangle_capacity,
                                              morph_path_info *info);

/* ============================================================================================
 * Tracing: outlines from an image, and matched outline pairs from two traced shapes
 * ========================================================================================== */

/* Options of morph_trace; all zero means: threshold 128, 0.25 px tolerance, 16 px^2 floor. */
typedef struct morph_trace_options {
    int threshold;      /* a pixel is inside when its value is at least this, 1..255; the outline runs where
                           the values, interpolated linearly between pixel centres, cross threshold - 0.5;
                           0 = 128 */
    int invert;         /* non-zero: inside where the value is below the threshold (dark on light) */
    double tolerance;   /* simplification tolerance in px (every dropped vertex within it of the outline
                           kept); 0 = 0.25 (outlines then stay within 0.5 px of a smooth contour);
                           negative = no simplification */
    double min_area;    /* outlines enclosing less than this many px^2 are dropped (with everything in
                           them); 0 = 16 */
} morph_trace_options;

/* Figures of one morph_trace call. */
typedef struct morph_trace_info {
    int num_outlines;       /* constraints appended: boundaries and holes */
    int num_holes;
    int num_dropped;        /* outlines under the area floor */
    int num_traced_points;  /* marching-squares vertices of the kept outlines */
    int num_points;         /* their vertices after simplification */
} morph_trace_info;

/* Traces the outlines of one channel of an image (channel 0..channels-1, or -1 for the last:
 * the alpha of RGBA, the grey of a one-channel image) and appends them to `shape` as
 * MORPH_BOUNDARY (outer outlines, and islands inside holes) and MORPH_HOLE constraints, in the
 * order their first crossing is met scanning rows top to bottom. Marching squares on the
 * pixel centres with linear interpolation (sub-pixel outlines); a saddle cell joins its two
 * inside corners when the cell's mean reaches the level. Beyond the image everything is
 * outside, so an opaque image traces as its rectangle (corners cut). Each outline is then simplified by
 * Douglas-Peucker with a topology check (Saalfeld): a shortcut is taken only when no vertex of
 * any outline moves to its other side, so the outlines stay simple and never touch or cross one
 * another; each keeps at least three vertices. Deterministic; allocations through the shape's
 * allocator. Nothing is appended on failure. Errors: MORPH_ERR_IMAGE (unusable view, with the
 * reason in diag), MORPH_ERR_INVALID_ARGUMENT (channel, options), MORPH_ERR_NO_INTERIOR (no pixel
 * reaches the threshold, or every outline is under the area floor). info may be NULL. */
MORPH_API morph_status morph_trace(const morph_image *image, int channel, const morph_trace_options *options,
                                   morph_shape *shape, morph_trace_info *info, morph_diagnostic *diag);

/* Options of morph_pair_outlines; all zero means 4 px spacing. */
typedef struct morph_pair_options {
    double spacing;     /* px between consecutive samples along the longer outline of each pair; 0 = 4 */
} morph_pair_options;

/* Pairs the outlines (boundaries and holes only) of two shapes, such as two traced ones, and
 * appends the pairs to src_out and dst_out as `exact` constraints of equal point counts, ready
 * for morph_map_build. Outlines are paired top-down through their nesting (holes inside
 * boundaries, islands inside holes): outer outlines by position in the box of all of them and
 * by their share of the area, inner ones by where their component's similarity puts them and by
 * area. For each outer pair the target's start point is the one whose arc-length
 * correspondence twists least: the cyclic shift of up to 256 samples that minimises the summed
 * squared distance after the best similarity about the centroids (maximising
 * |sum conj(z_i) w_i+k|), refined below one sample step; an inner pair's start minimises the
 * distance to the prediction of its component's similarity, so a sprite rotated by any angle
 * maps onto itself rotated, holes included. Both outlines of a pair are taken in the same
 * orientation (a map never reverses one). Each pair is resampled with the same count from the
 * source's first point and the target's aligned start, evenly by arc length; where that would
 * make outlines touch that did not (a corner cut near a thin wall), the pairs concerned get up
 * to 16 times the samples. Errors: MORPH_ERR_TOPOLOGY when an outline has no partner
 * (diag->constraint, diag->side and the message name it), MORPH_ERR_HOLE_OUTSIDE for a hole in
 * no boundary, MORPH_ERR_INVALID_ARGUMENT for another kind of constraint or a boundary directly
 * inside a boundary, MORPH_ERR_DEGENERATE_INPUT for an outline without area, MORPH_ERR_LIMIT for
 * more than 4096 outlines on a side. Allocations through src_out's allocator (dst_out's for
 * what it keeps); nothing is appended on failure. src_out and dst_out must differ. */
MORPH_API morph_status morph_pair_outlines(const morph_shape *src, const morph_shape *dst,
                                           const morph_pair_options *options, morph_shape *src_out,
                                           morph_shape *dst_out, morph_diagnostic *diag);

/* ============================================================================================
 * The .morph constraint file (format version 1)
 * ========================================================================================== */

#define MORPH_FILE_MAX_BYTES (64 * 1024 * 1024)

/* Header fields of a .morph text. */
typedef struct morph_file_info {
    int version;
    int has_size;
    int width, height;   /* from `size W H` */
    int frame;           /* the `frame` header was given: the image rectangle is the first boundary */
    int num_constraints; /* blocks read (plus the frame rectangle); each constraint's tag is its kind line */
} morph_file_info;

/* Parses a .morph text of len bytes (need not be NUL-terminated) into two new shapes. With
 * `frame`, the rectangle (0,0)-(W,H) becomes constraint 0 of both; frame_w / frame_h > 0 give
 * the size when the text has no `size` line (e.g. the images' size), else they are ignored.
 * Errors: MORPH_ERR_PARSE with diag->line, diag->column and a message like
 * "7:3: stroke: dst has 1 point, a stroke needs at least 2"; texts over MORPH_FILE_MAX_BYTES get
 * MORPH_ERR_LIMIT. info may be NULL. */
MORPH_API morph_status morph_parse(const char *text, size_t len, int frame_w, int frame_h,
                                   const morph_allocator *allocator, morph_shape **src, morph_shape **dst,
                                   morph_file_info *info, morph_diagnostic *diag);

/* Reads a file and parses it as morph_parse does; MORPH_ERR_IO when it cannot be read. */
MORPH_API morph_status morph_parse_file(const char *path, int frame_w, int frame_h, const morph_allocator *allocator,
                                        morph_shape **src, morph_shape **dst, morph_file_info *info,
                                        morph_diagnostic *diag);

#ifdef __cplusplus
}
#endif

#endif /* MORPH_H */

/*
MIT License

Copyright (c) 2026 the morph authors

Permission is hereby granted, free of charge, to any person obtaining a copy of this software and
associated documentation files (the "Software"), to deal in the Software without restriction,
including without limitation the rights to use, copy, modify, merge, publish, distribute,
sublicense, and/or sell copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all copies or
substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING BUT
NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM, OUT
OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.
*/
