"""Makes horse_neck.morph: the horse lowers its head.  The outline is traced from horse.png; the
part from the chest to the withers is bent along the neck's axis (a rod bend: points keep their
distance from the axis, the axis curves by a constant curvature over the neck, the head turns
rigidly), every other outline point stays where it is.  `exact` blocks make each listed point its
own sample, so the unchanged outline maps onto itself point for point.
Usage: python3 make_horse.py > horse_neck.morph"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import outline as tracer

BASE = (285.0, 110.0)    # the neck's axis runs from its base ...
POLL = (335.0, 45.0)     # ... to the poll, between the ears
S0, S1 = 12.0, 86.0      # the bend spans this stretch of the axis (px from BASE)
ANGLE = 26.0             # degrees, clockwise on screen: the head goes forward and down
CHEST, WITHERS = (308.2, 154.5), (248.7, 79.5)  # outline points that bound the edited part

ux, uy = POLL[0] - BASE[0], POLL[1] - BASE[1]
n_ = math.hypot(ux, uy)
ux, uy = ux / n_, uy / n_
nx, ny = -uy, ux


def bend(p):
    s = (p[0] - BASE[0]) * ux + (p[1] - BASE[1]) * uy
    d = (p[0] - BASE[0]) * nx + (p[1] - BASE[1]) * ny
    if s <= S0:
        return p
    k = math.radians(ANGLE) / (S1 - S0)
    a = k * (min(s, S1) - S0)
    # The axis is straight up to S0, an arc of curvature k to S1, then straight in the new direction.
    cx = BASE[0] + S0 * ux + (math.sin(a) * ux - (1 - math.cos(a)) * -nx) / k
    cy = BASE[1] + S0 * uy + (math.sin(a) * uy - (1 - math.cos(a)) * -ny) / k
    c, sn = math.cos(a), math.sin(a)
    tx, ty = c * ux - sn * uy, sn * ux + c * uy
    mx, my = -ty, tx
    rest = max(s - S1, 0.0)
    return (cx + rest * tx + d * mx, cy + rest * ty + d * my)


def densify(pts, step):
    out = []
    for i in range(len(pts) - 1):
        (x0, y0), (x1, y1) = pts[i], pts[i + 1]
        n = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / step)))
        out += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n)]
    return out + [pts[-1]]


def fmt(pts):
    rows = []
    for i in range(0, len(pts), 8):
        rows.append("  ".join("%.2f %.2f" % p for p in pts[i:i + 8]))
    return "\n      ".join(rows)


def block(kind, src, dst, out):
    out.append("%s exact\n  src %s\n  dst %s" % (kind, fmt(src), fmt(dst)))


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    outline = tracer.outline(os.path.join(here, "horse.png"), 0.6, 0.08)
    near = lambda q: min(range(len(outline)), key=lambda i: math.hypot(outline[i][0] - q[0], outline[i][1] - q[1]))
    a, b = sorted((near(CHEST), near(WITHERS)))
    # A bent stretch must be finely sampled to stay smooth; the rest keeps the traced points.
    src = outline[:a] + densify(outline[a:b + 1], 5.0) + outline[b + 1:]
    lo, hi = a, a + len(densify(outline[a:b + 1], 5.0))
    dst = [bend(p) if lo < i < hi - 1 else p for i, p in enumerate(src)]
    out = ["morph 1",
           "# horse.png: the horse lowers its head.  Made by make_horse.py; src is the traced outline,",
           "# dst the same outline with the neck bent %g degrees; only the neck and head move." % ANGLE,
           "size 400 328"]
    block("boundary", src, dst, out)
    # Three lines along the neck and one into the head make the neck bend as a whole rather
    # than shear between the crest and the throat.
    for d, s_from, s_to in ((0.0, -5.0, 88.0), (-16.0, 8.0, 70.0), (12.0, -8.0, 34.0)):
        line = [(BASE[0] + s * ux + d * nx, BASE[1] + s * uy + d * ny)
                for s in [s_from + (s_to - s_from) * k / 12 for k in range(13)]]
        block("stroke", line, [bend(p) for p in line], out)
    head = densify([(338.0, 48.0), (356.0, 62.0), (372.0, 80.0), (380.0, 92.0)], 8.0)
    block("stroke", head, [bend(p) for p in head], out)
    # The body stays put: a line through it, the same on both sides, pins it.
    body = densify([(80.0, 140.0), (160.0, 135.0), (250.0, 135.0)], 10.0)
    block("stroke", body, body, out)
    print("\n".join(out))


if __name__ == "__main__":
    main()
