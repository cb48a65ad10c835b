"""ctypes binding of libmorph (morph.h): shapes, maps, rendering, triangulation, tracing, .morph files.

The shared library is found through the MORPH_LIB environment variable, else as build/libmorph.so
of the repository this file sits in.  Nothing is compiled: the structures below mirror morph.h
field for field, so they must change when it does.

Images are numpy arrays (height x width x channels, or height x width for grey, uint8,
C-contiguous) when numpy is importable, or Image objects (width, height, channels and a
bytearray of rows) otherwise; both are accepted everywhere.

    import morph
    src, dst = morph.Shape(), morph.Shape()
    src.add(morph.BOUNDARY, [(0, 0), (100, 0), (100, 100), (0, 100)])
    dst.add(morph.BOUNDARY, [(10, 0), (110, 10), (100, 110), (0, 100)])
    m = morph.Map(src, dst, spacing=6)
    print(m.info["max_feature_error"], m.map_point(50, 50))
    frame = m.render_frame(img_a, img_b, t=0.5, w=0.5)
"""
import ctypes
import os
from ctypes import (POINTER, Structure, byref, c_char, c_char_p, c_double, c_float, c_int, c_size_t, c_ubyte,
                    c_uint32, c_void_p)

try:
    import numpy as _np
except ImportError:  # the binding works without numpy, on bytes
    _np = None

# ---- enums (values as in morph.h) --------------------------------------------------------------
OK, PARTIAL = 0, 1
STATUS_NAMES = {
    0: "MORPH_OK", 1: "MORPH_PARTIAL", -1: "MORPH_ERR_INVALID_ARGUMENT", -2: "MORPH_ERR_OUT_OF_MEMORY",
    -3: "MORPH_ERR_NON_FINITE", -4: "MORPH_ERR_DEGENERATE_INPUT", -5: "MORPH_ERR_TOO_FEW_POINTS",
    -6: "MORPH_ERR_INTERSECTING_CONSTRAINTS", -7: "MORPH_ERR_SELF_INTERSECTION", -8: "MORPH_ERR_NO_INTERIOR",
    -9: "MORPH_ERR_OUTSIDE_SHAPE", -10: "MORPH_ERR_HOLE_OUTSIDE", -11: "MORPH_ERR_MISMATCH",
    -12: "MORPH_ERR_TOPOLOGY", -13: "MORPH_ERR_FOLDOVER", -14: "MORPH_ERR_SOLVER", -15: "MORPH_ERR_LIMIT",
    -16: "MORPH_ERR_PARSE", -17: "MORPH_ERR_IO", -18: "MORPH_ERR_BUFFER_TOO_SMALL", -19: "MORPH_ERR_IMAGE",
    -100: "MORPH_ERR_INTERNAL",
}
for _code, _name in STATUS_NAMES.items():
    globals()[_name[len("MORPH_"):]] = _code

SRC, DST = 0, 1
BOUNDARY, HOLE, LOOP, CIRCLE, STROKE, POINT = range(6)
KIND_NAMES = {"boundary": BOUNDARY, "hole": HOLE, "loop": LOOP, "circle": CIRCLE, "stroke": STROKE, "point": POINT}
REGION_ENCLOSED, REGION_HULL = 0, 1
MAP_DIRECT, MAP_DISK = 0, 1
WEIGHTS_AUTO, WEIGHTS_MEAN_VALUE = 0, 1
BG_TRANSPARENT, BG_COLOR, BG_IMAGE, BG_DISSOLVE, BG_KEEP = range(5)
QUALITY_FAST, QUALITY_HIGH = 0, 1
FILL_INPAINT, FILL_TRANSPARENT, FILL_COLOR, FILL_BACKGROUND = range(4)
PATH_LINEAR, PATH_RIGID = 0, 1
DIAG_MAX_TRIANGLES = 16
FILE_MAX_BYTES = 64 * 1024 * 1024


# ---- structures (mirror morph.h exactly) -------------------------------------------------------
class _Inverted(Structure):
    _fields_ = [("triangle", c_int), ("samples", c_int * 3), ("xy", c_double * 6)]


class Diagnostic(Structure):
    _fields_ = [("status", c_int), ("message", c_char * 320), ("constraint", c_int), ("other_constraint", c_int),
                ("side", c_int), ("segment", c_int), ("other_segment", c_int), ("index", c_int),
                ("x", c_double), ("y", c_double), ("line", c_int), ("column", c_int), ("inverted_count", c_int),
                ("inverted", _Inverted * DIAG_MAX_TRIANGLES), ("suggest_sample", c_int), ("suggest_x", c_double),
                ("suggest_y", c_double)]

    def as_dict(self):
        d = {k: getattr(self, k) for k in ("status", "constraint", "other_constraint", "side", "segment",
                                           "other_segment", "index", "x", "y", "line", "column",
                                           "inverted_count", "suggest_sample", "suggest_x", "suggest_y")}
        d["message"] = self.message.decode("utf-8", "replace")
        d["inverted"] = [{"triangle": t.triangle, "samples": list(t.samples), "xy": list(t.xy)}
                         for t in self.inverted[:min(self.inverted_count, DIAG_MAX_TRIANGLES)]]
        return d


_ALLOC_FN = ctypes.CFUNCTYPE(c_void_p, c_void_p, c_size_t)
_FREE_FN = ctypes.CFUNCTYPE(None, c_void_p, c_void_p)


class Allocator(Structure):
    _fields_ = [("alloc", _ALLOC_FN), ("free", _FREE_FN), ("user", c_void_p)]


class CdtInput(Structure):
    _fields_ = [("points", POINTER(c_double)), ("num_points", c_int), ("segments", POINTER(c_int)),
                ("num_segments", c_int), ("holes", POINTER(c_double)), ("num_holes", c_int)]


class CdtOptions(Structure):
    _fields_ = [("refine", c_int), ("min_angle_deg", c_double), ("max_area", c_double), ("max_steiner", c_int),
                ("min_edge_rel", c_double), ("region", c_int), ("split_crossings", c_int),
                ("reject_duplicates", c_int), ("allocator", POINTER(Allocator))]


class CdtInfo(Structure):
    _fields_ = [("num_vertices", c_int), ("num_triangles", c_int), ("num_constrained_edges", c_int),
                ("num_duplicates", c_int), ("num_steiner", c_int), ("num_unrefined_small_angle", c_int),
                ("num_unrefined_budget", c_int), ("min_angle_deg", c_double), ("max_area", c_double)]


class ConstraintOptions(Structure):
    _fields_ = [("samples", c_int), ("exact", c_int), ("tag", c_int), ("corners", c_int)]


class MapOptions(Structure):
    _fields_ = [("spacing", c_double), ("max_area", c_double), ("min_angle_deg", c_double), ("mode", c_int),
                ("tolerance", c_double), ("no_repair", c_int), ("max_vertices", c_int),
                ("allocator", POINTER(Allocator)), ("weights", c_int), ("workspace", c_void_p),
                ("smooth", c_int), ("smooth_iterations", c_int), ("smooth_ms", c_double)]


class MapInfo(Structure):
    _fields_ = [("num_constraints", c_int), ("num_samples", c_int), ("num_coarse_triangles", c_int),
                ("num_patches", c_int), ("num_polygon_patches", c_int), ("num_mean_value_patches", c_int),
                ("inverted_coarse", c_int), ("repaired_by_layer", c_int * 5), ("num_dense_vertices", c_int * 2),
                ("num_dense_triangles", c_int * 2), ("inverted_dense", c_int), ("max_feature_error", c_double),
                ("conformal_mean", c_double), ("conformal_max", c_double), ("area_distortion_max", c_double),
                ("cg_iterations", c_int), ("cg_max_residual", c_double), ("ms_sampling", c_double),
                ("ms_coarse", c_double), ("ms_dense", c_double), ("ms_solve", c_double), ("ms_compose", c_double),
                ("ms_total", c_double), ("bytes", c_size_t), ("ms_assembly", c_double),
                ("num_affine_patches", c_int), ("num_frame_triangles", c_int), ("crease_p95", c_double),
                ("crease_max", c_double), ("symmetric_dirichlet", c_double), ("smooth_iterations", c_int),
                ("smooth_ms", c_double)]


class ImageView(Structure):
    _fields_ = [("data", POINTER(c_ubyte)), ("width", c_int), ("height", c_int), ("stride", c_int),
                ("channels", c_int)]


class PathInfo(Structure):
    _fields_ = [("inverted_before", c_int), ("corrected_vertices", c_int), ("inverted", c_int)]


class RenderOptions(Structure):
    _fields_ = [("t", c_double), ("w", c_double), ("background", c_int), ("color", c_ubyte * 4),
                ("background_image", POINTER(ImageView)), ("quality", c_int), ("row_begin", c_int),
                ("row_end", c_int), ("no_antialias", c_int), ("threads", c_int), ("simd", c_int),
                ("workspace", c_void_p), ("path", c_int), ("path_info", POINTER(PathInfo))]


class TraceOptions(Structure):
    _fields_ = [("threshold", c_int), ("invert", c_int), ("tolerance", c_double), ("min_area", c_double)]


class TraceInfo(Structure):
    _fields_ = [("num_outlines", c_int), ("num_holes", c_int), ("num_dropped", c_int),
                ("num_traced_points", c_int), ("num_points", c_int)]


class PairOptions(Structure):
    _fields_ = [("spacing", c_double)]


class FileInfo(Structure):
    _fields_ = [("version", c_int), ("has_size", c_int), ("width", c_int), ("height", c_int), ("frame", c_int),
                ("num_constraints", c_int)]


# ---- loading -----------------------------------------------------------------------------------
def _library_path():
    env = os.environ.get("MORPH_LIB")
    if env:
        return env
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(here, "..", "..", "build", "libmorph.so")


_lib = ctypes.CDLL(_library_path())

_P = c_void_p
_PD, _PI = POINTER(c_double), POINTER(c_int)
_SIGNATURES = {
    "morph_status_string": (c_char_p, [c_int]),
    "morph_version": (c_int, []),
    "morph_triangulate": (c_int, [POINTER(CdtInput), POINTER(CdtOptions), POINTER(_P), POINTER(Diagnostic)]),
    "morph_cdt_destroy": (None, [_P]),
    "morph_cdt_get_info": (c_int, [_P, POINTER(CdtInfo)]),
    "morph_cdt_copy": (c_int, [_P, _PD, _PI, _PI, POINTER(c_ubyte)]),
    "morph_cdt_copy_origins": (c_int, [_P, _PI, _PD, _PI]),
    "morph_orient2d": (c_int, [_PD, _PD, _PD]),
    "morph_incircle": (c_int, [_PD, _PD, _PD, _PD]),
    "morph_shape_create": (c_int, [POINTER(Allocator), POINTER(_P)]),
    "morph_shape_destroy": (None, [_P]),
    "morph_shape_add": (c_int, [_P, c_int, _PD, c_int, POINTER(ConstraintOptions), _PI]),
    "morph_shape_add_circle": (c_int, [_P, c_double, c_double, c_double, c_double, POINTER(ConstraintOptions), _PI]),
    "morph_shape_count": (c_int, [_P]),
    "morph_shape_get": (c_int, [_P, c_int, _PI, _PI, _PD, c_int, _PD, POINTER(ConstraintOptions)]),
    "morph_map_build": (c_int, [_P, _P, POINTER(MapOptions), POINTER(_P), POINTER(Diagnostic)]),
    "morph_map_destroy": (None, [_P]),
    "morph_workspace_create": (c_int, [POINTER(Allocator), POINTER(_P)]),
    "morph_workspace_destroy": (None, [_P]),
    "morph_workspace_recycle": (c_int, [_P, _P]),
    "morph_map_get_info": (c_int, [_P, POINTER(MapInfo)]),
    "morph_map_copy_coarse": (c_int, [_P, _PD, _PD, _PI, _PI]),
    "morph_map_copy_dense": (c_int, [_P, c_int, _PD, _PI, _PD, _PI]),
    "morph_map_point": (c_int, [_P, c_int, c_double, c_double, _PD, _PD]),
    "morph_map_inverted_at": (c_int, [_P, c_double]),
    "morph_map_positions_at": (c_int, [_P, c_double, c_int, _PD, c_int, POINTER(PathInfo)]),
    "morph_map_inverted_on_path": (c_int, [_P, c_double, c_int]),
    "morph_render_frame": (c_int, [_P, POINTER(ImageView), POINTER(ImageView), POINTER(ImageView),
                                   POINTER(RenderOptions)]),
    "morph_render_deform": (c_int, [_P, POINTER(ImageView), POINTER(ImageView), c_int, POINTER(RenderOptions), _PD]),
    "morph_mesh_export_size": (c_int, [_P, _PI, _PI]),
    "morph_mesh_export": (c_int, [_P, c_double, c_int, c_int, c_int, c_int, POINTER(c_float), POINTER(c_float),
                                  POINTER(c_float), c_int, POINTER(c_uint32), c_int]),
    "morph_mesh_export_path": (c_int, [_P, c_double, c_int, c_int, c_int, c_int, c_int, POINTER(c_float),
                                       POINTER(c_float), POINTER(c_float), c_int, POINTER(c_uint32), c_int,
                                       POINTER(PathInfo)]),
    "morph_trace": (c_int, [POINTER(ImageView), c_int, POINTER(TraceOptions), _P, POINTER(TraceInfo),
                            POINTER(Diagnostic)]),
    "morph_pair_outlines": (c_int, [_P, _P, POINTER(PairOptions), _P, _P, POINTER(Diagnostic)]),
    "morph_parse": (c_int, [c_char_p, c_size_t, c_int, c_int, POINTER(Allocator), POINTER(_P), POINTER(_P),
                            POINTER(FileInfo), POINTER(Diagnostic)]),
    "morph_parse_file": (c_int, [c_char_p, c_int, c_int, POINTER(Allocator), POINTER(_P), POINTER(_P),
                                 POINTER(FileInfo), POINTER(Diagnostic)]),
}
for _name, (_res, _args) in _SIGNATURES.items():
    _f = getattr(_lib, _name)
    _f.restype, _f.argtypes = _res, _args


# ---- errors ------------------------------------------------------------------------------------
def status_string(status):
    """The library's fixed text for a status code."""
    return _lib.morph_status_string(status).decode()


def version():
    """The library's version as MORPH_VERSION computes it (major * 10000 + minor * 100 + patch)."""
    return _lib.morph_version()


class MorphError(Exception):
    """A failed call: .status (negative code), .name ("MORPH_ERR_..."), .message, .diagnostic (dict or None)."""

    def __init__(self, status, diag=None, what=None):
        self.status = status
        self.name = STATUS_NAMES.get(status, str(status))
        self.diagnostic = diag.as_dict() if diag is not None and diag.status == status else None
        self.message = (self.diagnostic or {}).get("message") or status_string(status)
        super().__init__("%s%s: %s" % (what + ": " if what else "", self.name, self.message))


def _check(status, diag=None, what=None):
    if status < 0:
        raise MorphError(status, diag, what)
    return status


def _doubles(values):
    vals = [float(v) for v in values]
    return (c_double * max(len(vals), 1))(*vals), len(vals)


def _flatten(points):
    """[(x, y), ...] or [x0, y0, x1, ...] or an (n, 2) array -> flat list of floats."""
    if _np is not None and isinstance(points, _np.ndarray):
        return [float(v) for v in points.reshape(-1)]
    out = []
    for p in points:
        if isinstance(p, (tuple, list)) or (_np is not None and isinstance(p, _np.ndarray)):
            out.extend(float(v) for v in p)
        else:
            out.append(float(p))
    return out


# ---- images ------------------------------------------------------------------------------------
class Image:
    """An 8-bit image held in a bytearray (rows top to bottom, channels interleaved)."""

    def __init__(self, width, height, channels=3, data=None):
        self.width, self.height, self.channels = int(width), int(height), int(channels)
        self.data = bytearray(self.width * self.height * self.channels) if data is None else bytearray(data)
        if len(self.data) != self.width * self.height * self.channels:
            raise ValueError("image data has %d bytes, %dx%dx%d needs %d" % (
                len(self.data), width, height, channels, self.width * self.height * self.channels))

    def pixel(self, x, y):
        i = (y * self.width + x) * self.channels
        return tuple(self.data[i:i + self.channels])

    def __repr__(self):
        return "Image(%d, %d, %d)" % (self.width, self.height, self.channels)


def _view(img):
    """A morph_image viewing img's pixels (no copy) and the object that keeps them alive."""
    if _np is not None and isinstance(img, _np.ndarray):
        if img.dtype != _np.uint8 or not img.flags["C_CONTIGUOUS"] or img.ndim not in (2, 3):
            raise ValueError("images must be C-contiguous uint8 arrays of shape (h, w) or (h, w, c)")
        h, w = img.shape[:2]
        ch = 1 if img.ndim == 2 else img.shape[2]
        ptr = img.ctypes.data_as(POINTER(c_ubyte))
        return ImageView(ptr, w, h, w * ch, ch), img
    if isinstance(img, Image):
        buf = (c_ubyte * len(img.data)).from_buffer(img.data) if img.data else None
        return ImageView(ctypes.cast(buf, POINTER(c_ubyte)) if buf is not None else None,
                         img.width, img.height, img.width * img.channels, img.channels), buf
    raise TypeError("expected a numpy array or a morph.Image, got %r" % type(img))


def _new_image(like, width, height, channels):
    if _np is not None and isinstance(like, _np.ndarray):
        return _np.zeros((height, width, channels) if channels > 1 else (height, width), dtype=_np.uint8)
    return Image(width, height, channels)


def _size(img):
    if _np is not None and isinstance(img, _np.ndarray):
        return img.shape[1], img.shape[0], 1 if img.ndim == 2 else img.shape[2]
    return img.width, img.height, img.channels


# ---- handles -----------------------------------------------------------------------------------
class _Handle:
    """Owns one library handle in ._h: close() frees it with the class's morph_*_destroy (so does
    garbage collection, and the end of a with block)."""

    _destroy = None
    _h = None

    def close(self):
        if getattr(self, "_h", None):
            getattr(_lib, self._destroy)(self._h)
            self._h = None

    __del__ = close

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---- shapes ------------------------------------------------------------------------------------
class Shape(_Handle):
    """One side's constraints, added in order; the k-th of the source pairs with the k-th of the target."""

    _destroy = "morph_shape_destroy"

    def __init__(self, _handle=None):
        if _handle is None:
            h = c_void_p()
            _check(_lib.morph_shape_create(None, byref(h)), what="morph_shape_create")
            _handle = h
        self._h = _handle


    @staticmethod
    def _opts(samples, exact, tag):
        return ConstraintOptions(int(samples), 1 if exact else 0, int(tag))

    def add(self, kind, points, samples=0, exact=False, tag=0):
        """Appends a constraint (kind: BOUNDARY, HOLE, LOOP, STROKE, POINT or its name) and returns its index."""
        kind = KIND_NAMES.get(kind, kind)
        arr, n = _doubles(_flatten(points))
        if n % 2:
            raise ValueError("points need an even number of coordinates")
        idx = c_int(-1)
        opts = self._opts(samples, exact, tag)
        _check(_lib.morph_shape_add(self._h, kind, arr, n // 2, byref(opts), byref(idx)), what="morph_shape_add")
        return idx.value

    def add_circle(self, cx, cy, r, angle_deg=0.0, samples=0, exact=False, tag=0):
        """Appends a circle whose first sample sits at angle_deg (0 = +x, 90 = +y); returns its index."""
        idx = c_int(-1)
        opts = self._opts(samples, exact, tag)
        _check(_lib.morph_shape_add_circle(self._h, cx, cy, r, angle_deg, byref(opts), byref(idx)),
               what="morph_shape_add_circle")
        return idx.value

    def __len__(self):
        return _lib.morph_shape_count(self._h)

    def get(self, i):
        """Constraint i as a dict: kind, points [(x, y)...] (a circle: circle=(cx, cy, r, angle)), options."""
        kind, n = c_int(), c_int()
        circle = (c_double * 4)()
        opts = ConstraintOptions()
        _check(_lib.morph_shape_get(self._h, i, byref(kind), byref(n), None, 0, circle, byref(opts)),
               what="morph_shape_get")
        xy = (c_double * max(2 * n.value, 1))()
        _check(_lib.morph_shape_get(self._h, i, None, None, xy, n.value, None, None), what="morph_shape_get")
        d = {"kind": kind.value, "points": [(xy[2 * k], xy[2 * k + 1]) for k in range(n.value)],
             "samples": opts.samples, "exact": bool(opts.exact), "tag": opts.tag}
        if kind.value == CIRCLE:
            d["circle"] = tuple(circle)
        return d


def parse(text, frame_w=0, frame_h=0):
    """Parses .morph text (str or bytes) into (src Shape, dst Shape, header dict)."""
    if isinstance(text, str):
        text = text.encode("utf-8")
    s, d = c_void_p(), c_void_p()
    info, diag = FileInfo(), Diagnostic()
    _check(_lib.morph_parse(text, len(text), frame_w, frame_h, None, byref(s), byref(d), byref(info), byref(diag)),
           diag, "morph_parse")
    return Shape(s), Shape(d), {k: getattr(info, k) for k, _ in FileInfo._fields_}


def parse_file(path, frame_w=0, frame_h=0):
    """Reads and parses a .morph file into (src Shape, dst Shape, header dict)."""
    s, d = c_void_p(), c_void_p()
    info, diag = FileInfo(), Diagnostic()
    _check(_lib.morph_parse_file(os.fsencode(path), frame_w, frame_h, None, byref(s), byref(d), byref(info),
                                 byref(diag)), diag, "morph_parse_file")
    return Shape(s), Shape(d), {k: getattr(info, k) for k, _ in FileInfo._fields_}


# ---- tracing -----------------------------------------------------------------------------------
def trace(image, channel=-1, threshold=0, tolerance=0.0, min_area=0.0, invert=False, shape=None):
    """Traces the outlines of one channel of image (-1: the last, alpha of RGBA) into a Shape (a new
    one, or appended to `shape`): boundaries and holes, simplified without touching or crossing.
    Returns (shape, info dict). Zero options mean the library's defaults (threshold 128,
    tolerance 0.25 px, area floor 16 px^2); a negative tolerance keeps every vertex."""
    view, keep = _view(image)
    out = shape if shape is not None else Shape()
    opts = TraceOptions(int(threshold), 1 if invert else 0, float(tolerance), float(min_area))
    info, diag = TraceInfo(), Diagnostic()
    _check(_lib.morph_trace(byref(view), int(channel), byref(opts), out._h, byref(info), byref(diag)), diag,
           "morph_trace")
    del keep
    return out, {k: getattr(info, k) for k, _ in TraceInfo._fields_}


def pair_outlines(src, dst, spacing=0.0):
    """Pairs the outlines of two shapes (boundaries and holes, e.g. two traced ones) by nesting, area
    and position and aligns each pair's start point; returns (src Shape, dst Shape) of exact
    constraints with equal counts, ready for Map. A topology mismatch raises MorphError with
    status TOPOLOGY naming the outline (diagnostic: constraint, side)."""
    so, do = Shape(), Shape()
    opts, diag = PairOptions(float(spacing)), Diagnostic()
    _check(_lib.morph_pair_outlines(src._h, dst._h, byref(opts), so._h, do._h, byref(diag)), diag,
           "morph_pair_outlines")
    return so, do


# ---- maps --------------------------------------------------------------------------------------
class Workspace(_Handle):
    """Keeps the big blocks of memory that map builds free, for the next build (morph_workspace_create):
    a tool that rebuilds a map on every drag passes Map(..., workspace=ws) and ends each old map with
    ws.recycle(old_map)."""

    _destroy = "morph_workspace_destroy"

    def __init__(self):
        h = c_void_p()
        self._h = None
        _check(_lib.morph_workspace_create(None, byref(h)), what="morph_workspace_create")
        self._h = h

    def recycle(self, m):
        """Closes map m, keeping its big blocks here."""
        h, m._h = m._h, None
        if h:
            _check(_lib.morph_workspace_recycle(self._h, h), what="morph_workspace_recycle")



def _struct_dict(s):
    out = {}
    for name, _ in s._fields_:
        v = getattr(s, name)
        out[name] = list(v) if isinstance(v, ctypes.Array) else v
    return out


class Map(_Handle):
    """The dense bijective map between two shapes.  Map(src, dst, spacing=8, ...) builds it; a failure
    raises MorphError whose .diagnostic says which constraint, side and segment.  .partial is True when
    the build returned MORPH_PARTIAL.  smooth=True smooths the map (the default, False, gives the paper's); smooth_iterations
    and smooth_ms budget the smoothing (0 = the library's defaults: 30 iterations, no time limit)."""

    _destroy = "morph_map_destroy"

    def __init__(self, src, dst, spacing=0.0, max_area=0.0, min_angle_deg=0.0, mode=MAP_DIRECT, tolerance=0.0,
                 no_repair=False, max_vertices=0, weights=WEIGHTS_AUTO, workspace=None, smooth=False,
                 smooth_iterations=0, smooth_ms=0.0):
        opts = MapOptions(spacing, max_area, min_angle_deg, mode, tolerance, 1 if no_repair else 0, max_vertices,
                          None, weights, workspace._h if workspace is not None else None, 1 if smooth else 0,
                          smooth_iterations, smooth_ms)
        h = c_void_p()
        self.diagnostic = Diagnostic()
        self._h = None
        status = _check(_lib.morph_map_build(src._h, dst._h, byref(opts), byref(h), byref(self.diagnostic)),
                        self.diagnostic, "morph_map_build")
        self._h = h
        self.partial = status == PARTIAL


    @property
    def info(self):
        """The map's figures (morph_map_info) as a dict."""
        info = MapInfo()
        _check(_lib.morph_map_get_info(self._h, byref(info)), what="morph_map_get_info")
        return _struct_dict(info)

    def map_point(self, x, y, side=SRC):
        """Maps (x, y) from side to the other side; MorphError (MORPH_ERR_OUTSIDE_SHAPE) outside the shape."""
        ox, oy = c_double(), c_double()
        _check(_lib.morph_map_point(self._h, side, x, y, byref(ox), byref(oy)), what="morph_map_point")
        return ox.value, oy.value

    def inverted_at(self, t, path=PATH_LINEAR):
        """Inverted dense triangles of the intermediate mesh at shape parameter t on path (PATH_LINEAR or
        PATH_RIGID, after its fold correction)."""
        if path == PATH_LINEAR:
            return _lib.morph_map_inverted_at(self._h, t)
        return _lib.morph_map_inverted_on_path(self._h, t, path)

    def positions_at(self, t, path=PATH_RIGID):
        """The intermediate positions of the source side's dense vertices at t on path: (list of (x, y),
        dict of what the path needed: inverted_before, corrected_vertices, inverted)."""
        n = self.info["num_dense_vertices"][SRC]
        xy = (c_double * max(2 * n, 1))()
        info = PathInfo()
        _check(_lib.morph_map_positions_at(self._h, t, path, xy, n, byref(info)), what="morph_map_positions_at")
        return [(xy[2 * i], xy[2 * i + 1]) for i in range(n)], _struct_dict(info)

    def coarse(self):
        """The coarse mesh: dict of src [(x, y)], dst [(x, y)], triangles [(a, b, c)], patch [int]."""
        info = self.info
        n, m = info["num_samples"], info["num_coarse_triangles"]
        s, d = (c_double * max(2 * n, 1))(), (c_double * max(2 * n, 1))()
        tri, patch = (c_int * max(3 * m, 1))(), (c_int * max(m, 1))()
        _check(_lib.morph_map_copy_coarse(self._h, s, d, tri, patch), what="morph_map_copy_coarse")
        return {"src": [(s[2 * i], s[2 * i + 1]) for i in range(n)],
                "dst": [(d[2 * i], d[2 * i + 1]) for i in range(n)],
                "triangles": [tuple(tri[3 * i:3 * i + 3]) for i in range(m)], "patch": list(patch[:m])}

    def dense(self, side=SRC):
        """One side's dense mesh: dict of xy [(x, y)], triangles [(a, b, c)], mapped [(x, y)], patch [int]."""
        info = self.info
        n, m = info["num_dense_vertices"][side], info["num_dense_triangles"][side]
        xy, mapped = (c_double * max(2 * n, 1))(), (c_double * max(2 * n, 1))()
        tri, patch = (c_int * max(3 * m, 1))(), (c_int * max(m, 1))()
        _check(_lib.morph_map_copy_dense(self._h, side, xy, tri, mapped, patch), what="morph_map_copy_dense")
        return {"xy": [(xy[2 * i], xy[2 * i + 1]) for i in range(n)],
                "triangles": [tuple(tri[3 * i:3 * i + 3]) for i in range(m)],
                "mapped": [(mapped[2 * i], mapped[2 * i + 1]) for i in range(n)], "patch": list(patch[:m])}

    @staticmethod
    def _render_options(t, w, background, color, background_image, quality, rows, antialias, threads,
                        path=PATH_LINEAR):
        opts = RenderOptions()
        opts.path = path
        opts.t, opts.w = t, w
        opts.background = background
        c = list(color) + [255] * (4 - len(color))
        opts.color = (c_ubyte * 4)(*c[:4])
        keep = None
        if background_image is not None:
            view, keep = _view(background_image)
            opts.background_image = ctypes.pointer(view)
        opts.quality = quality
        opts.row_begin, opts.row_end = rows if rows else (0, 0)
        opts.no_antialias = 0 if antialias else 1
        opts.threads = threads
        return opts, keep

    def render_frame(self, src, dst, t=0.0, w=None, out=None, size=None, channels=None,
                     background=BG_TRANSPARENT, color=(0, 0, 0, 0), background_image=None, quality=QUALITY_FAST,
                     rows=None, antialias=True, threads=0, path=PATH_LINEAR):
        """The morph frame at shape parameter t and colour parameter w (default w = t) with the vertices
        travelling on path (PATH_LINEAR or PATH_RIGID).  out (optional) is written in place; otherwise a new
        image of size (width, height) (default: the source's) with channels (default 4) is returned."""
        if out is None:
            sw, sh, _ = _size(src)
            width, height = size if size else (sw, sh)
            out = _new_image(src, width, height, channels or 4)
        sv, k1 = _view(src)
        dv, k2 = _view(dst)
        ov, k3 = _view(out)
        opts, k4 = self._render_options(t, t if w is None else w, background, color, background_image, quality,
                                        rows, antialias, threads, path)
        _check(_lib.morph_render_frame(self._h, byref(sv), byref(dv), byref(ov), byref(opts)),
               what="morph_render_frame")
        return out

    def render_deform(self, image, fill=FILL_INPAINT, t=1.0, out=None, color=(0, 0, 0, 0), background_image=None,
                      quality=QUALITY_FAST, threads=0):
        """The edit applied to image (part way for t < 1).  Returns (out, ms_inpaint)."""
        if out is None:
            w, h, ch = _size(image)
            out = _new_image(image, w, h, ch)
        iv, k1 = _view(image)
        ov, k2 = _view(out)
        opts, k3 = self._render_options(t, 0.0, BG_TRANSPARENT, color, background_image, quality, None, True,
                                        threads)
        ms = c_double()
        _check(_lib.morph_render_deform(self._h, byref(iv), byref(ov), fill, byref(opts), byref(ms)),
               what="morph_render_deform")
        return out, ms.value

    def export_mesh(self, t, src_w, src_h, dst_w, dst_h, path=PATH_LINEAR):
        """The intermediate mesh at t on path for a GPU: dict of positions, uv_src, uv_dst (lists of (u, v))
        and indices."""
        nv, nt = c_int(), c_int()
        _check(_lib.morph_mesh_export_size(self._h, byref(nv), byref(nt)), what="morph_mesh_export_size")
        pos, us, ud = ((c_float * max(2 * nv.value, 1))() for _ in range(3))
        idx = (c_uint32 * max(3 * nt.value, 1))()
        _check(_lib.morph_mesh_export_path(self._h, t, path, src_w, src_h, dst_w, dst_h, pos, us, ud, nv.value, idx,
                                           nt.value, None), what="morph_mesh_export_path")
        pairs = lambda a: [(a[2 * i], a[2 * i + 1]) for i in range(nv.value)]
        return {"positions": pairs(pos), "uv_src": pairs(us), "uv_dst": pairs(ud),
                "indices": [tuple(idx[3 * i:3 * i + 3]) for i in range(nt.value)]}


# ---- triangulation -----------------------------------------------------------------------------
def triangulate(points, segments=(), holes=(), refine=False, min_angle_deg=0.0, max_area=0.0, max_steiner=0,
                min_edge_rel=0.0, region=REGION_ENCLOSED, split_crossings=False, reject_duplicates=False):
    """Constrained Delaunay triangulation.  Returns a dict: vertices [(x, y)], triangles [(a, b, c)],
    neighbors [(n0, n1, n2)], constrained [(f0, f1, f2)], info (morph_cdt_info as a dict), partial."""
    pts, n = _doubles(_flatten(points))
    seg = [int(v) for s in segments for v in s]
    segs = (c_int * max(len(seg), 1))(*seg)
    hol, nh = _doubles(_flatten(holes))
    inp = CdtInput(pts, n // 2, segs, len(seg) // 2, hol, nh // 2)
    opts = CdtOptions(1 if refine else 0, min_angle_deg, max_area, max_steiner, min_edge_rel, region,
                      1 if split_crossings else 0, 1 if reject_duplicates else 0, None)
    h, diag = c_void_p(), Diagnostic()
    status = _check(_lib.morph_triangulate(byref(inp), byref(opts), byref(h), byref(diag)), diag, "morph_triangulate")
    try:
        info = CdtInfo()
        _check(_lib.morph_cdt_get_info(h, byref(info)))
        nv, nt = info.num_vertices, info.num_triangles
        xy = (c_double * max(2 * nv, 1))()
        tri, nb = (c_int * max(3 * nt, 1))(), (c_int * max(3 * nt, 1))()
        con = (c_ubyte * max(3 * nt, 1))()
        _check(_lib.morph_cdt_copy(h, xy, tri, nb, con))
        return {"vertices": [(xy[2 * i], xy[2 * i + 1]) for i in range(nv)],
                "triangles": [tuple(tri[3 * i:3 * i + 3]) for i in range(nt)],
                "neighbors": [tuple(nb[3 * i:3 * i + 3]) for i in range(nt)],
                "constrained": [tuple(con[3 * i:3 * i + 3]) for i in range(nt)],
                "info": _struct_dict(info), "partial": status == PARTIAL}
    finally:
        _lib.morph_cdt_destroy(h)


def orient2d(a, b, c):
    """Exact sign of the orientation of (a, b, c): +1 counter-clockwise (y up), -1 clockwise, 0 collinear."""
    arr = [(c_double * 2)(*p) for p in (a, b, c)]
    return _lib.morph_orient2d(*arr)


def incircle(a, b, c, d):
    """Exact sign of d against the circle through a, b, c (+1 inside when a, b, c are counter-clockwise)."""
    arr = [(c_double * 2)(*p) for p in (a, b, c, d)]
    return _lib.morph_incircle(*arr)
