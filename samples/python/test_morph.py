"""Tests of the ctypes binding against the real library: python3 samples/python/test_morph.py
(MORPH_LIB=path/to/libmorph.so to pick the library).  Exits non-zero when a test fails."""
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import morph  # noqa: E402

ANGLE = math.radians(30.0)
SHIFT = (120.0, 10.0)


def rigid(p):
    """Rotation by 30 degrees about the origin, then a shift: the target of the square tests."""
    c, s = math.cos(ANGLE), math.sin(ANGLE)
    return (c * p[0] - s * p[1] + SHIFT[0], s * p[0] + c * p[1] + SHIFT[1])


SQUARE = [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)]


def square_map(**opts):
    src, dst = morph.Shape(), morph.Shape()
    src.add(morph.BOUNDARY, SQUARE)
    dst.add(morph.BOUNDARY, [rigid(p) for p in SQUARE])
    return morph.Map(src, dst, **opts)


def pattern(w, h, ch):
    """A deterministic image whose neighbouring pixels all differ, so any shift shows."""
    img = morph.Image(w, h, ch)
    for y in range(h):
        for x in range(w):
            for c in range(ch):
                img.data[(y * w + x) * ch + c] = (x * 7 + y * 13 + c * 61 + (x * y) % 17) & 255
    return img


def _orient(a, b, c):
    """Exact orientation sign of a, b, c (the doubles as exact fractions)."""
    from fractions import Fraction as F
    ax, ay, bx, by, cx, cy = (F(v) for v in (a[0], a[1], b[0], b[1], c[0], c[1]))
    d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return (d > 0) - (d < 0)


def _param_on(poly, p, tol):
    """Arc-length parameter of p on the closed polygon, or None when p is not on it."""
    acc = 0.0
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        dx, dy = b[0] - a[0], b[1] - a[1]
        L = math.hypot(dx, dy)
        t = max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (L * L)))
        if math.hypot(a[0] + t * dx - p[0], a[1] + t * dy - p[1]) <= tol:
            total = sum(math.hypot(poly[(j + 1) % len(poly)][0] - poly[j][0], poly[(j + 1) % len(poly)][1] - poly[j][1])
                        for j in range(len(poly)))
            s = acc + t * L
            return 0.0 if s > total - tol else s
        acc += L
    return None


def check_map(test, m, src_outline, dst_outline):
    """An independent check of a built map with one boundary: samples on the drawn outlines in the
    same order on both sides, starting at the first point; both dense meshes exactly oriented both
    ways (flat and sliver images counted as folds); features within 1e-4 px through map_point;
    round trips at points inside triangles within 0.5 px; the info's inverted_dense agrees."""
    c = m.coarse()
    on = []
    for i, (ps, pd) in enumerate(zip(c["src"], c["dst"])):
        a, b = _param_on(src_outline, ps, 1e-7), _param_on(dst_outline, pd, 1e-7)
        test.assertIsNotNone(a, "sample %r is not on the source outline" % (ps,))
        test.assertIsNotNone(b, "sample %r is not on the target outline" % (pd,))
        on.append((a, b))
    on.sort()
    test.assertEqual(on[0], (0.0, 0.0), "no sample at the outline's first point on both sides")
    test.assertTrue(all(on[k][1] < on[k + 1][1] for k in range(len(on) - 1)), "samples in another order on the target")
    folds = 0
    for side in (morph.SRC, morph.DST):
        d = m.dense(side)
        signs = set(_orient(d["xy"][a], d["xy"][b], d["xy"][c_]) for a, b, c_ in d["triangles"])
        test.assertEqual(len(signs), 1, "dense triangles flat or wound both ways")
        sign = signs.pop()
        test.assertNotEqual(sign, 0)
        for a, b, c_ in d["triangles"]:
            p, q, r = d["mapped"][a], d["mapped"][b], d["mapped"][c_]
            area = 0.5 * abs((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))
            longest = max((q[0] - p[0]) ** 2 + (q[1] - p[1]) ** 2, (r[0] - q[0]) ** 2 + (r[1] - q[1]) ** 2,
                          (p[0] - r[0]) ** 2 + (p[1] - r[1]) ** 2)
            folds += _orient(p, q, r) != sign or area <= 1e-9 * longest
        for a, b, c_ in d["triangles"][::max(1, len(d["triangles"]) // 200)]:
            p = tuple((d["xy"][a][k] + d["xy"][b][k] * 2 + d["xy"][c_][k] * 3) / 6 for k in range(2))
            q = m.map_point(p[0], p[1], side)
            back = m.map_point(q[0], q[1], 1 - side)
            test.assertLess(math.hypot(back[0] - p[0], back[1] - p[1]), 0.5, "round trip from %r" % (p,))
    test.assertEqual(folds, 0, "dense triangles fold when carried over")
    test.assertEqual(m.info["inverted_dense"], folds)
    for ps, pd in zip(c["src"], c["dst"]):
        q = m.map_point(ps[0], ps[1], morph.SRC)
        test.assertLess(math.hypot(q[0] - pd[0], q[1] - pd[1]), 1e-4)
        q = m.map_point(pd[0], pd[1], morph.DST)
        test.assertLess(math.hypot(q[0] - ps[0], q[1] - ps[1]), 1e-4)


class Status(unittest.TestCase):
    def test_strings(self):
        texts = {code: morph.status_string(code) for code in morph.STATUS_NAMES}
        for code, text in texts.items():
            self.assertTrue(text, "empty text for %d" % code)
        # every status has its own text, so a message names what went wrong
        self.assertEqual(len(set(texts.values())), len(texts))
        self.assertTrue(morph.status_string(-12345))

    def test_version(self):
        self.assertEqual(morph.version() // 10000, 0)


class SquareToRotatedSquare(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.map = square_map(spacing=10, smooth=True)  # smoothed: an affine map stays exact

    def test_corners(self):
        for p in SQUARE:
            q = self.map.map_point(p[0], p[1], morph.SRC)
            e = rigid(p)
            self.assertLess(math.hypot(q[0] - e[0], q[1] - e[1]), 1e-4, "corner %r went to %r, not %r" % (p, q, e))
            back = self.map.map_point(e[0], e[1], morph.DST)
            self.assertLess(math.hypot(back[0] - p[0], back[1] - p[1]), 1e-4)

    def test_centre_and_interior(self):
        for p in [(50.0, 50.0), (12.5, 80.25), (99.0, 1.0), (33.3, 66.6)]:
            q = self.map.map_point(p[0], p[1])
            e = rigid(p)
            self.assertLess(math.hypot(q[0] - e[0], q[1] - e[1]), 1e-4, "%r went to %r, not %r" % (p, q, e))

    def test_independent_check(self):
        check_map(self, self.map, SQUARE, [rigid(p) for p in SQUARE])

    def test_info(self):
        info = self.map.info
        self.assertEqual(info["num_constraints"], 1)
        self.assertEqual(info["inverted_dense"], 0)
        self.assertLess(info["max_feature_error"], 1e-6)
        self.assertGreater(info["num_dense_vertices"][0], info["num_samples"] - 1)
        # a rigid motion is conformal: no triangle is stretched
        self.assertLess(info["conformal_max"], 1.0 + 1e-6)
        # and affine: nothing to smooth, no crease
        self.assertEqual(info["smooth_iterations"], 0)
        self.assertLess(info["crease_max"], 1e-9)
        self.assertEqual(self.map.inverted_at(0.5), 0)

    def test_dense_mesh_maps_onto_the_target(self):
        d = self.map.dense(morph.SRC)
        self.assertEqual(len(d["xy"]), self.map.info["num_dense_vertices"][0])
        worst = max(math.hypot(m[0] - rigid(p)[0], m[1] - rigid(p)[1]) for p, m in zip(d["xy"], d["mapped"]))
        self.assertLess(worst, 1e-4)
        c = self.map.coarse()
        self.assertEqual(len(c["src"]), len(c["dst"]))

    def test_workspace_rebuilds_the_same_map(self):
        with morph.Workspace() as ws:
            first = square_map(spacing=10, workspace=ws)
            d0 = first.dense(morph.SRC)
            ws.recycle(first)
            self.assertIsNone(first._h)
            again = square_map(spacing=10, workspace=ws)
            self.assertEqual(again.dense(morph.SRC), d0)
            again.close()

    def test_outside_point(self):
        with self.assertRaises(morph.MorphError) as cm:
            self.map.map_point(150.0, 50.0)
        self.assertEqual(cm.exception.status, morph.ERR_OUTSIDE_SHAPE)


class Smoothing(unittest.TestCase):
    """A warped square with a stroke: smoothing (smooth=True) lowers the crease of the unsmoothed map."""

    @staticmethod
    def warp(p):
        return (p[0] + 12 * math.sin(p[1] / 30.0), p[1] + 10 * math.cos(p[0] / 25.0))

    def build(self, **opts):
        src, dst = morph.Shape(), morph.Shape()
        src.add(morph.BOUNDARY, SQUARE)
        dst.add(morph.BOUNDARY, [self.warp(p) for p in SQUARE])
        stroke = [(30.0, 40.0), (50.0, 55.0), (70.0, 45.0)]
        src.add(morph.STROKE, stroke, exact=True)
        dst.add(morph.STROKE, [self.warp(p) for p in stroke], exact=True)
        src.add(morph.POINT, [(50.0, 80.0)])
        dst.add(morph.POINT, [self.warp((50.0, 80.0))])
        return morph.Map(src, dst, spacing=6, **opts)

    def test_smoothing_lowers_the_crease(self):
        off, on = self.build().info, self.build(smooth=True).info
        self.assertEqual(off["smooth_iterations"], 0)
        self.assertGreater(on["smooth_iterations"], 0)
        self.assertLessEqual(on["smooth_iterations"], 30)
        self.assertLess(on["crease_p95"], off["crease_p95"])
        self.assertLessEqual(on["crease_p95"], on["crease_max"])
        self.assertLess(on["symmetric_dirichlet"], off["symmetric_dirichlet"])
        self.assertGreaterEqual(on["symmetric_dirichlet"], 4.0 - 1e-9)
        self.assertGreaterEqual(on["smooth_ms"], 0.0)
        self.assertEqual(on["inverted_dense"], 0)
        self.assertLess(on["max_feature_error"], 1e-4)

    def test_budget(self):
        info = self.build(smooth=True, smooth_iterations=2).info
        self.assertGreater(info["smooth_iterations"], 0)
        self.assertLessEqual(info["smooth_iterations"], 2)
        with self.assertRaises(morph.MorphError):
            self.build(smooth_iterations=-1)


class BadInput(unittest.TestCase):
    def test_self_intersecting_outline(self):
        src, dst = morph.Shape(), morph.Shape()
        bowtie = [(0, 0), (100, 100), (100, 0), (0, 100)]
        src.add(morph.BOUNDARY, bowtie)
        dst.add(morph.BOUNDARY, bowtie)
        with self.assertRaises(morph.MorphError) as cm:
            morph.Map(src, dst)
        e = cm.exception
        self.assertEqual(e.status, morph.ERR_SELF_INTERSECTION)
        self.assertTrue(e.message)
        self.assertEqual(e.diagnostic["constraint"], 0)
        # the crossing of the two diagonals is at the centre
        self.assertAlmostEqual(e.diagnostic["x"], 50.0, places=6)
        self.assertAlmostEqual(e.diagnostic["y"], 50.0, places=6)

    def test_mismatched_kinds(self):
        src, dst = morph.Shape(), morph.Shape()
        src.add(morph.BOUNDARY, SQUARE)
        dst.add(morph.BOUNDARY, SQUARE)
        src.add(morph.POINT, [(50, 50)])
        dst.add(morph.STROKE, [(40, 50), (60, 50)])
        with self.assertRaises(morph.MorphError) as cm:
            morph.Map(src, dst)
        self.assertEqual(cm.exception.status, morph.ERR_MISMATCH)
        self.assertEqual(cm.exception.diagnostic["constraint"], 1)

    def test_too_few_points(self):
        s = morph.Shape()
        with self.assertRaises(morph.MorphError) as cm:
            s.add(morph.BOUNDARY, [(0, 0), (1, 1)])
        self.assertEqual(cm.exception.status, morph.ERR_TOO_FEW_POINTS)
        self.assertEqual(len(s), 0)

    def test_parse_error_has_line_and_column(self):
        text = "morph 1\nboundary\n  src 0 0 10 0 10 10\n  dst 0 0 10 0 10 10\nstroke\n  src 1 2\n  dst 1 1 3 3\n"
        with self.assertRaises(morph.MorphError) as cm:
            morph.parse(text)
        e = cm.exception
        self.assertEqual(e.status, morph.ERR_PARSE)
        self.assertEqual(e.diagnostic["line"], 6)
        self.assertIn("6:", e.message)

    def test_parse_other_version(self):
        with self.assertRaises(morph.MorphError) as cm:
            morph.parse("morph 2\n")
        self.assertIn("2", cm.exception.message)


class Parse(unittest.TestCase):
    def test_round_trip(self):
        src, dst, info = morph.parse("morph 1\nsize 64 48\nframe\ncircle\n  src 20 20 5\n  dst 30 25 6 45\n")
        self.assertEqual((info["width"], info["height"], info["frame"]), (64, 48, 1))
        self.assertEqual(len(src), 2)
        self.assertEqual(len(dst), 2)
        frame = src.get(0)
        self.assertEqual(frame["kind"], morph.BOUNDARY)
        xs = sorted(set(p[0] for p in frame["points"]))
        self.assertEqual((xs[0], xs[-1]), (0.0, 64.0))
        c = dst.get(1)
        self.assertEqual(c["kind"], morph.CIRCLE)
        self.assertEqual(c["circle"], (30.0, 25.0, 6.0, 45.0))


class Rendering(unittest.TestCase):
    W, H = 64, 48
    BOX = [(8.0, 6.0), (56.0, 6.0), (56.0, 42.0), (8.0, 42.0)]

    def identity_map(self):
        src, dst = morph.Shape(), morph.Shape()
        src.add(morph.BOUNDARY, self.BOX)
        dst.add(morph.BOUNDARY, self.BOX)
        src.add(morph.STROKE, [(20, 20), (40, 30)])
        dst.add(morph.STROKE, [(20, 20), (40, 30)])
        return morph.Map(src, dst, spacing=6)

    def test_identity_frame_equals_source_inside(self):
        m = self.identity_map()
        img = pattern(self.W, self.H, 3)
        other = morph.Image(self.W, self.H, 3, bytes([200]) * (self.W * self.H * 3))
        out = m.render_frame(img, other, t=0.0, w=0.0)
        self.assertEqual((out.width, out.height, out.channels), (self.W, self.H, 4))
        inside = outside = 0
        for y in range(self.H):
            for x in range(self.W):
                px = out.pixel(x, y)
                if 9 <= x < 55 and 7 <= y < 41:      # pixels entirely inside the box
                    self.assertEqual(px[:3], img.pixel(x, y), "pixel %d,%d" % (x, y))
                    self.assertEqual(px[3], 255)
                    inside += 1
                elif not (8 <= x < 56 and 6 <= y < 42):  # entirely outside: transparent
                    self.assertEqual(px[3], 0, "pixel %d,%d" % (x, y))
                    outside += 1
        self.assertGreater(inside, 1000)
        self.assertGreater(outside, 500)

    def test_full_colour_parameter_takes_the_target(self):
        m = self.identity_map()
        img = pattern(self.W, self.H, 3)
        grey = morph.Image(self.W, self.H, 1, bytes([90]) * (self.W * self.H))
        out = m.render_frame(img, grey, t=0.0, w=1.0, channels=3, background=morph.BG_COLOR, color=(1, 2, 3, 255))
        self.assertEqual(out.pixel(30, 20), (90, 90, 90))
        self.assertEqual(out.pixel(2, 2), (1, 2, 3))

    def test_identity_edit_changes_nothing(self):
        # translucent pixels too: the edit replaces pixels, it does not composite them over the
        # old. Colours are compared premultiplied by alpha: a fully transparent pixel carries no
        # colour, and the library works in premultiplied alpha.
        m = self.identity_map()
        img = pattern(self.W, self.H, 4)
        out, ms = m.render_deform(img)
        self.assertGreaterEqual(ms, 0.0)

        def premul(d, i):
            c = i - i % 4
            a = d[c + 3]
            return a if i % 4 == 3 else d[i] * a / 255.0

        worst = max(range(len(img.data)), key=lambda i: abs(premul(out.data, i) - premul(img.data, i)))
        px = worst // 4
        self.assertLessEqual(abs(premul(out.data, worst) - premul(img.data, worst)), 1.01, "pixel %d,%d: %r became %r" % (
            px % self.W, px // self.W, img.pixel(px % self.W, px // self.W), out.pixel(px % self.W, px // self.W)))

    def test_identity_edit_leaves_the_outline_alone(self):
        # an outline off the pixel grid: its pixels are partly inside both regions, partly outside
        # both, and never vacated, so the fill colour must not show anywhere
        box = [(10.3, 10.3), (30.7, 10.3), (30.7, 30.7), (10.3, 30.7)]
        src, dst = morph.Shape(), morph.Shape()
        src.add(morph.BOUNDARY, box)
        dst.add(morph.BOUNDARY, box)
        m = morph.Map(src, dst)
        img = morph.Image(40, 40, 4, bytes([255]) * (40 * 40 * 4))
        out, _ = m.render_deform(img, fill=morph.FILL_COLOR, color=(255, 0, 0, 255))
        tinted = [(i // 4 % 40, i // 4 // 40) for i in range(0, len(out.data), 4) if out.data[i + 1] < 254]
        self.assertEqual(tinted, [], "%d pixels took the fill colour, first %r" % (len(tinted), tinted[:1]))

    def test_bad_image(self):
        m = self.identity_map()
        with self.assertRaises(morph.MorphError) as cm:
            m.render_frame(morph.Image(0, 0, 3), morph.Image(0, 0, 3), size=(8, 8))
        self.assertEqual(cm.exception.status, morph.ERR_IMAGE)

    @unittest.skipIf(morph._np is None, "numpy is not installed")
    def test_numpy_matches_bytes(self):
        np = morph._np
        m = self.identity_map()
        a, b = pattern(self.W, self.H, 3), pattern(self.W, self.H, 3)
        b.data = bytearray(255 - v for v in b.data)
        ref = m.render_frame(a, b, t=0.4, w=0.6)
        na = np.frombuffer(bytes(a.data), np.uint8).reshape(self.H, self.W, 3).copy()
        nb = np.frombuffer(bytes(b.data), np.uint8).reshape(self.H, self.W, 3).copy()
        got = m.render_frame(na, nb, t=0.4, w=0.6)
        self.assertEqual(got.shape, (self.H, self.W, 4))
        self.assertEqual(got.tobytes(), bytes(ref.data))


class Triangulation(unittest.TestCase):
    def test_square_with_a_hole(self):
        pts = [(0, 0), (10, 0), (10, 10), (0, 10), (4, 4), (6, 4), (6, 6), (4, 6)]
        segs = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4)]
        r = morph.triangulate(pts, segs, holes=[(5, 5)])
        area = 0.0
        for a, b, c in r["triangles"]:
            (x0, y0), (x1, y1), (x2, y2) = r["vertices"][a], r["vertices"][b], r["vertices"][c]
            cross = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
            self.assertGreater(cross, 0.0)  # counter-clockwise with y up, as documented
            area += cross / 2
        self.assertAlmostEqual(area, 100.0 - 4.0, places=9)
        self.assertEqual(r["info"]["num_triangles"], len(r["triangles"]))
        # the outside and the hole are removed, so each of the 8 segments borders one kept triangle
        # (a segment split by the triangulation counts once per piece, hence at least 8)
        self.assertGreaterEqual(sum(sum(f) for f in r["constrained"]), 8)
        self.assertEqual(r["info"]["num_constrained_edges"], sum(sum(f) for f in r["constrained"]))

    def test_refinement_meets_the_angle_bound(self):
        r = morph.triangulate([(0, 0), (100, 0), (50, 80)], [(0, 1), (1, 2), (2, 0)], refine=True,
                              min_angle_deg=20.0, max_area=20.0)
        self.assertGreater(len(r["triangles"]), 10)
        self.assertLessEqual(r["info"]["max_area"], 20.0 + 1e-9)
        self.assertGreaterEqual(r["info"]["min_angle_deg"], 20.0 - 1e-9)

    def test_predicates(self):
        self.assertEqual(morph.orient2d((0, 0), (1, 0), (0, 1)), 1)
        self.assertEqual(morph.orient2d((0, 0), (1, 1), (2, 2)), 0)
        self.assertEqual(morph.incircle((0, 0), (1, 0), (0, 1), (0.5, 0.5)), 1)
        self.assertEqual(morph.incircle((0, 0), (1, 0), (0, 1), (1, 1)), 0)


class Paths(unittest.TestCase):
    """The rigid in-between path: a bar turning 150 degrees about one end keeps its area."""

    def bar_map(self):
        def turn(p):
            a = -math.radians(150.0)
            dx, dy = p[0] - 150.0, p[1] - 150.0
            return (150.0 + math.cos(a) * dx - math.sin(a) * dy, 150.0 + math.sin(a) * dx + math.cos(a) * dy)
        corners = [(150.0, 135.0), (290.0, 135.0), (290.0, 165.0), (150.0, 165.0)]
        outline = []
        for i in range(4):
            a, b = corners[i], corners[(i + 1) % 4]
            n = max(1, int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / 10)))
            outline += [(a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n) for k in range(n)]
        src, dst = morph.Shape(), morph.Shape()
        src.add(morph.BOUNDARY, outline)
        dst.add(morph.BOUNDARY, [turn(p) for p in outline])
        return morph.Map(src, dst)

    @staticmethod
    def area(img):
        return sum(img.data[3::4]) / 255.0

    def test_rigid_keeps_the_area_linear_collapses(self):
        m = self.bar_map()
        img = morph.Image(300, 300, 4, bytes([90, 160, 40, 255]) * (300 * 300))
        a0 = self.area(m.render_frame(img, img, t=0.0, path=morph.PATH_RIGID))
        self.assertGreater(a0, 3000)
        rigid = self.area(m.render_frame(img, img, t=0.5, path=morph.PATH_RIGID))
        linear = self.area(m.render_frame(img, img, t=0.5, path=morph.PATH_LINEAR))
        self.assertLess(abs(rigid / a0 - 1), 0.02)
        self.assertLess(linear / a0, 0.2)

    def test_positions_ends_and_folds(self):
        m = self.bar_map()
        dense = m.dense(morph.SRC)
        p0, info0 = m.positions_at(0.0)
        p1, _ = m.positions_at(1.0)
        self.assertEqual(p0, dense["xy"])
        self.assertEqual(p1, dense["mapped"])
        mid, info = m.positions_at(0.5)
        self.assertEqual(info["inverted"], 0)
        self.assertEqual(m.inverted_at(0.5, morph.PATH_RIGID), 0)
        mesh = m.export_mesh(0.5, 300, 300, 300, 300, path=morph.PATH_RIGID)
        self.assertEqual(len(mesh["positions"]), len(mid))
        self.assertLess(max(abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in zip(mesh["positions"], mid)), 1e-3)
        with self.assertRaises(morph.MorphError):
            m.positions_at(0.5, path=7)


def alpha_disc(w, h, cx, cy, r, hole=0.0):
    """An RGBA image whose alpha is a disc (with a round hole of radius `hole`), one-pixel ramp."""
    img = morph.Image(w, h, 4)
    for y in range(h):
        for x in range(w):
            d = math.hypot(x + 0.5 - cx, y + 0.5 - cy)
            sd = max(d - r, hole - d) if hole else d - r
            k = (y * w + x) * 4
            img.data[k:k + 3] = bytes(((x * 3) & 255, (y * 5) & 255, 128))
            img.data[k + 3] = int(round(255 * min(1.0, max(0.0, 0.5 - sd))))
    return img


class Tracing(unittest.TestCase):
    def test_disc_traces_within_half_a_pixel(self):
        shape, info = morph.trace(alpha_disc(60, 50, 30.3, 24.6, 17.0))
        self.assertEqual(len(shape), 1)
        self.assertEqual(info["num_outlines"], 1)
        c = shape.get(0)
        self.assertEqual(c["kind"], morph.BOUNDARY)
        for x, y in c["points"]:
            self.assertLess(abs(math.hypot(x - 30.3, y - 24.6) - 17.0), 0.5)

    def test_ring_pairs_with_a_moved_ring_and_builds(self):
        a, _ = morph.trace(alpha_disc(80, 80, 40, 40, 30, hole=12))
        b, _ = morph.trace(alpha_disc(90, 80, 48, 42, 33, hole=14))
        self.assertEqual([a.get(i)["kind"] for i in range(len(a))], [morph.BOUNDARY, morph.HOLE])
        s, d = morph.pair_outlines(a, b)
        self.assertEqual(len(s), 2)
        for i in range(2):
            self.assertEqual(len(s.get(i)["points"]), len(d.get(i)["points"]))
        m = morph.Map(s, d)
        self.assertLess(m.info["max_feature_error"], 1e-4)

    def test_topology_mismatch_names_the_hole(self):
        a, _ = morph.trace(alpha_disc(80, 80, 40, 40, 30, hole=12))
        b, _ = morph.trace(alpha_disc(80, 80, 40, 40, 30))
        with self.assertRaises(morph.MorphError) as e:
            morph.pair_outlines(a, b)
        self.assertEqual(e.exception.status, morph.ERR_TOPOLOGY)
        self.assertEqual(e.exception.diagnostic["constraint"], 1)
        self.assertEqual(e.exception.diagnostic["side"], morph.SRC)

    def test_no_opaque_pixel(self):
        with self.assertRaises(morph.MorphError) as e:
            morph.trace(morph.Image(10, 10, 4))
        self.assertEqual(e.exception.status, morph.ERR_NO_INTERIOR)


if __name__ == "__main__":
    result = unittest.main(exit=False, verbosity=1).result
    failed = len(result.failures) + len(result.errors)
    skipped = len(result.skipped)
    print("python: %d passed, %d failed, %d skipped" % (result.testsRun - failed - skipped, failed, skipped))
    sys.exit(1 if failed or result.testsRun == 0 else 0)
