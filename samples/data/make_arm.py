"""Draws a figure raising its arm (arm_down.png -> arm_up.png, 360x360) and writes arm.morph, whose
outline is the very polygon the pictures are filled from.  The arm turns by 130 degrees about the
shoulder (from pointing down-right to pointing up), the turn spread over its first 45 px, as a
sleeve bends at the shoulder; the stripes across the sleeve show how each part of it travels.
Standard library only.  Usage: python3 make_arm.py"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pngio

W = H = 360
SS = 3  # supersampling per axis
BACKGROUND = (244, 238, 228)
SHOULDER_X, ARM_Y, HALF, LENGTH, RAMP = 200.0, 172.0, 13.0, 130.0, 45.0
DOWN, UP = math.radians(50.0), math.radians(-80.0)  # y down: a negative angle turns up


def bend(p, angle):
    """The straight figure (arm pointing right) with the arm turned by angle about the shoulder,
    the turn growing smoothly over the arm's first RAMP px."""
    x, y = p
    u = (x - SHOULDER_X) / RAMP
    if u <= 0:
        return p
    s = 1.0 if u >= 1 else u * u * (3 - 2 * u)
    a = angle * s
    dx, dy = x - SHOULDER_X, y - ARM_Y
    return (SHOULDER_X + math.cos(a) * dx - math.sin(a) * dy, ARM_Y + math.sin(a) * dx + math.cos(a) * dy)


def densify(corners, step):
    out = []
    for i in range(len(corners)):
        a, b = corners[i], corners[(i + 1) % len(corners)]
        n = max(1, int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / step)))
        out += [(a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n) for k in range(n)]
    return out


def circle(cx, cy, r, n):
    return [(cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n)) for k in range(n)]


# ---- the straight figure: body, neck and head in one outline with the arm ------------------------
def outline():
    """Down the right side (neck, shoulder, round the arm), along the bottom, up the left side,
    then round the head from the neck's left to its right."""
    top = 92 + math.sqrt(36.0 ** 2 - 12.0 ** 2)  # where the neck meets the head
    body = [(172.0, top), (172.0, 140.0), (SHOULDER_X, 150.0), (SHOULDER_X, ARM_Y - HALF),
            (SHOULDER_X + LENGTH, ARM_Y - HALF), (SHOULDER_X + LENGTH, ARM_Y + HALF), (SHOULDER_X, ARM_Y + HALF),
            (SHOULDER_X, 320.0), (120.0, 320.0), (120.0, 150.0), (148.0, 140.0), (148.0, top)]
    pts = densify(body, 6)[:-int(math.ceil(math.hypot(24.0, 0.0) / 6))]  # no closing side back to the start
    a0, a1 = math.atan2(top - 92, -12.0), math.atan2(top - 92, 12.0) + 2 * math.pi
    pts += [(160 + 36 * math.cos(a0 + (a1 - a0) * k / 40), 92 + 36 * math.sin(a0 + (a1 - a0) * k / 40)) for k in range(1, 40)]
    return pts


def sleeve_bands():
    """Quads across the arm, every 16 px, alternately coloured; the last 18 px are the hand."""
    bands = []
    x = SHOULDER_X
    k = 0
    while x < SHOULDER_X + LENGTH - 18:
        x1 = min(x + 16, SHOULDER_X + LENGTH - 18)
        bands.append((densify([(x, ARM_Y - HALF), (x1, ARM_Y - HALF), (x1, ARM_Y + HALF), (x, ARM_Y + HALF)], 4),
                      (200, 60, 50) if k % 2 == 0 else (245, 245, 240)))
        x, k = x1, k + 1
    hand = densify([(SHOULDER_X + LENGTH - 18, ARM_Y - HALF), (SHOULDER_X + LENGTH, ARM_Y - HALF),
                    (SHOULDER_X + LENGTH, ARM_Y + HALF), (SHOULDER_X + LENGTH - 18, ARM_Y + HALF)], 4)
    return bands + [(hand, (236, 200, 170))]


# ---- a scanline rasteriser (even-odd, supersampled) ---------------------------------------------
def fill(cover, poly, colour):
    n = len(poly)
    for sy in range(H * SS):
        y = (sy + 0.5) / SS
        xs = []
        for i in range(n):
            (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
            if (y0 <= y) != (y1 <= y):
                xs.append(x0 + (y - y0) * (x1 - x0) / (y1 - y0))
        xs.sort()
        row = cover[sy]
        for a, b in zip(xs[0::2], xs[1::2]):
            for sx in range(max(0, int(math.ceil(a * SS - 0.5))), min(W * SS, int(math.ceil(b * SS - 0.5)))):
                row[sx] = colour


def picture(angle):
    cover = [[BACKGROUND] * (W * SS) for _ in range(H * SS)]
    out = outline()
    fill(cover, [bend(p, angle) for p in out], (70, 110, 170))  # shirt
    fill(cover, circle(160, 92, 36, 48), (236, 200, 170))        # head over the shirt's neck
    fill(cover, circle(147, 86, 4, 16), (40, 40, 50))
    fill(cover, circle(173, 86, 4, 16), (40, 40, 50))
    fill(cover, [(150, 106), (170, 106), (166, 111), (154, 111)], (170, 70, 70))
    fill(cover, densify([(120, 250), (200, 250), (200, 262), (120, 262)], 4), (40, 60, 100))  # belt
    for band, colour in sleeve_bands():
        fill(cover, [bend(p, angle) for p in band], colour)
    img = bytearray(W * H * 3)
    for y in range(H):
        for x in range(W):
            acc = [0, 0, 0]
            for j in range(SS):
                row = cover[y * SS + j]
                for i in range(SS):
                    c = row[x * SS + i]
                    acc[0] += c[0]
                    acc[1] += c[1]
                    acc[2] += c[2]
            o = (y * W + x) * 3
            img[o:o + 3] = bytes(int(v / (SS * SS) + 0.5) for v in acc)
    return img


def fmt(points):
    return "  ".join("%.2f %.2f" % p for p in points)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    for name, angle in (("arm_down.png", DOWN), ("arm_up.png", UP)):
        pngio.write_png(os.path.join(here, name), W, H, 3, picture(angle))
    out = outline()
    along = [(x, ARM_Y) for x in range(int(SHOULDER_X) + 20, int(SHOULDER_X + LENGTH) - 12, 8)]
    lines = ["morph 1",
             "# arm_down.png -> arm_up.png (%dx%d): a figure raises its arm by 130 degrees.  Made by make_arm.py." % (W, H),
             "size %d %d" % (W, H),
             "boundary              # the figure",
             "  src " + fmt([bend(p, DOWN) for p in out]),
             "  dst " + fmt([bend(p, UP) for p in out]),
             "stroke                # along the arm",
             "  src " + fmt([bend(p, DOWN) for p in along]),
             "  dst " + fmt([bend(p, UP) for p in along]),
             "point                 # the hand",
             "  src " + fmt([bend((SHOULDER_X + LENGTH - 9, ARM_Y), DOWN)]),
             "  dst " + fmt([bend((SHOULDER_X + LENGTH - 9, ARM_Y), UP)]),
             "stroke                # the belt",
             "  src 124 256  196 256",
             "  dst 124 256  196 256",
             ""]
    with open(os.path.join(here, "arm.morph"), "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    main()
