"""Draws the two cartoon heads of the object morph (sun.png -> cat.png, 320x320) and writes
heads.morph, whose constraints are the very curves the pictures are drawn from, so every outline
hugs its object exactly.  Standard library only.  Usage: python3 make_synthetic.py"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pngio

W = H = 320
SS = 3  # supersampling per axis
# Both pictures share one background colour, which demo.sh passes to `morph frames --background`,
# so nothing of either object shows outside the morphing shape.
BACKGROUND = (244, 238, 228)


def smooth_closed(keys, sharp=(), n=8):
    """A closed Catmull-Rom curve through keys, n points per span; indices in sharp stay corners."""
    out = []
    m = len(keys)
    for i in range(m):
        p0, p1, p2, p3 = keys[i - 1], keys[i], keys[(i + 1) % m], keys[(i + 2) % m]
        if i in sharp:
            p0 = p1
        if (i + 1) % m in sharp:
            p3 = p2
        for k in range(n):
            t = k / n
            out.append(tuple(0.5 * (2 * p1[c] + (-p0[c] + p2[c]) * t + (2 * p0[c] - 5 * p1[c] + 4 * p2[c] - p3[c]) * t * t
                                    + (-p0[c] + 3 * p1[c] - 3 * p2[c] + p3[c]) * t ** 3) for c in range(2)))
    return out


def arc(cx, cy, rx, ry, a0, a1, n):
    return [(cx + rx * math.cos(math.radians(a0 + (a1 - a0) * k / n)),
             cy + ry * math.sin(math.radians(a0 + (a1 - a0) * k / n))) for k in range(n + 1)]


# ---- the geometry: (outline, eyes, nose, mouth, brows) per head ---------------------------------
SUN = dict(
    outline=[(160 - 118 * math.sin(math.radians(a)), 172 + 112 * math.cos(math.radians(a))) for a in range(0, 360, 5)],
    eyes=[(116, 150, 25), (204, 150, 25)],
    nose=(160, 192),
    mouth=arc(160, 205, 50, 38, 160, 20, 14),
    brows=[[(90, 114), (112, 104), (138, 108)], [(182, 108), (208, 104), (230, 114)]],
)
CAT_KEYS = [(160, 282), (110, 272), (68, 244), (50, 200), (52, 150), (62, 118), (58, 34), (108, 84), (160, 76),
            (212, 84), (262, 34), (258, 118), (268, 150), (270, 200), (252, 244), (210, 272)]
CAT = dict(
    outline=smooth_closed(CAT_KEYS, sharp=(6, 10), n=6),
    eyes=[(120, 162, 19), (200, 162, 19)],
    nose=(160, 204),
    mouth=[(128, 226), (138, 233), (149, 234), (160, 224), (171, 234), (182, 233), (192, 226)],
    brows=[[(104, 128), (120, 120), (138, 124)], [(182, 124), (200, 120), (216, 128)]],
)


# ---- a tiny scan rasteriser --------------------------------------------------------------------
def inside(poly, x, y):
    c = False
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i - 1], poly[i]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            c = not c
    return c


def dist_polyline(pts, x, y):
    best = 1e9
    for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
        dx, dy = x1 - x0, y1 - y0
        t = max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(x - x0 - t * dx, y - y0 - t * dy))
    return best


def render(path, g, paint):
    poly = g["outline"]
    closed = poly + poly[:1]
    px = bytearray(W * H * 3)
    for j in range(H):
        for i in range(W):
            acc = [0.0, 0.0, 0.0]
            for sj in range(SS):
                for si in range(SS):
                    x, y = i + (si + 0.5) / SS, j + (sj + 0.5) / SS
                    c = paint(g, x, y, inside(poly, x, y), closed)
                    for k in range(3):
                        acc[k] += c[k]
            px[(j * W + i) * 3:(j * W + i) * 3 + 3] = bytes(int(a / (SS * SS) + 0.5) for a in acc)
    pngio.write_png(path, W, H, 3, px)


def mix(a, b, t):
    return tuple(a[k] + (b[k] - a[k]) * t for k in range(3))


def features(g, x, y, skin, closed, iris, pupil_slit):
    """Eyes, nose, mouth, brows and the outline, drawn over the skin colour."""
    c = skin
    for ex, ey, r in g["eyes"]:
        d = math.hypot(x - ex, y - ey)
        if d < r:
            c = (250, 250, 245) if d < r - 2.5 else (40, 30, 30)
            if d < r * 0.62:
                c = iris
            if (abs(x - ex) < r * 0.12 and abs(y - ey) < r * 0.5) if pupil_slit else d < r * 0.3:
                c = (15, 15, 20)
            if math.hypot(x - ex + r * 0.35, y - ey + r * 0.3) < r * 0.12:
                c = (255, 255, 255)
    nx, ny = g["nose"]
    if abs(x - nx) < 9 - (y - ny + 5) * 0.9 and ny - 5 < y < ny + 4:
        c = (200, 90, 110) if pupil_slit else (150, 70, 40)
    if dist_polyline(g["mouth"], x, y) < 2.6:
        c = (90, 30, 30)
    for b in g["brows"]:
        if dist_polyline(b, x, y) < 3.2:
            c = (70, 50, 60) if pupil_slit else (130, 60, 20)
    if dist_polyline(closed, x, y) < 2.0:
        c = (60, 40, 40)
    return c


def paint_sun(g, x, y, ins, closed):
    if not ins:
        return BACKGROUND
    r = math.hypot(x - 140, y - 140) / 150
    skin = mix((255, 215, 90), (235, 140, 40), min(r, 1.0))
    if (int(x / 14) + int(y / 14)) % 2 == 0 and math.hypot(x - 160, y - 172) > 60:
        skin = mix(skin, (230, 120, 30), 0.25)  # a faint checker shows how the texture moves
    for cx in (95, 225):
        if math.hypot(x - cx, y - 200) < 17:
            skin = mix(skin, (240, 110, 110), 0.5)
    return features(g, x, y, skin, closed, (70, 120, 200), False)


def paint_cat(g, x, y, ins, closed):
    if not ins:
        return BACKGROUND
    r = math.hypot(x - 150, y - 150) / 150
    skin = mix((190, 190, 200), (110, 110, 130), min(r, 1.0))
    # tabby stripes: bands across the forehead and the cheeks
    if y < 140 and 120 < x < 200 and (int((x - 160) / 9) % 2 == 0) and abs(x - 160) > 4:
        skin = mix(skin, (70, 70, 90), 0.6)
    if y > 175 and (x < 95 or x > 225) and int(y / 10) % 2 == 0:
        skin = mix(skin, (70, 70, 90), 0.6)
    for tip, b0, b1 in (((58, 34), (62, 118), (108, 84)), ((262, 34), (258, 118), (212, 84))):  # inner ears
        cx, cy = (tip[0] + b0[0] + b1[0]) / 3, (tip[1] + b0[1] + b1[1]) / 3
        tri = [(cx + (p[0] - cx) * 0.55, cy + (p[1] - cy) * 0.55 + 4) for p in (tip, b0, b1)]
        if inside(tri, x, y):
            skin = mix(skin, (240, 170, 180), 0.8)
    for s in (-1, 1):  # whiskers
        for k in (-1, 0, 1):
            if dist_polyline([(160 + s * 30, 214 + k * 6), (160 + s * 95, 205 + k * 16)], x, y) < 0.9:
                skin = (245, 245, 245)
    return features(g, x, y, skin, closed, (120, 190, 70), True)


def fmt(pts):
    return "  ".join("%.1f %.1f" % p for p in pts)


def morph_text():
    lines = ["morph 1",
             "# sun.png -> cat.png (320x320): a round face into a cat's head.  Made by make_synthetic.py.",
             "size 320 320",
             "boundary              # the outlines, both starting at the chin",
             "  src " + fmt(SUN["outline"]),
             "  dst " + fmt(CAT["outline"])]
    for k in range(2):
        (sx, sy, sr), (dx, dy, dr) = SUN["eyes"][k], CAT["eyes"][k]
        lines += ["circle                # eye", "  src %g %g %g" % (sx, sy, sr + 1), "  dst %g %g %g" % (dx, dy, dr + 1)]
    lines += ["point                 # nose", "  src %g %g" % SUN["nose"], "  dst %g %g" % CAT["nose"],
              "stroke samples=15      # mouth", "  src " + fmt(SUN["mouth"]), "  dst " + fmt(CAT["mouth"])]
    for k in range(2):
        lines += ["stroke                # brow", "  src " + fmt(SUN["brows"][k]), "  dst " + fmt(CAT["brows"][k])]
    return "\n".join(lines) + "\n"


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "heads.morph"), "w") as f:
        f.write(morph_text())
    render(os.path.join(here, "sun.png"), SUN, paint_sun)
    render(os.path.join(here, "cat.png"), CAT, paint_cat)


if __name__ == "__main__":
    main()
