"""Makes horse_edit.morph: the horse lowers its head and steps forward with its near hind leg.
The outline is traced from horse.png.  Each edited part is bent along an axis (a rod bend: a point
keeps its distance from the axis while the axis curves, and what lies beyond the bend turns
rigidly); every other outline point stays where it is.  `exact` blocks make each listed point its
own sample, so the unchanged outline maps onto itself point for point.
Usage: python3 make_horse.py > horse_edit.morph"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import outline as tracer

STEP = 0.25


class Rod:
    """An axis from base towards tip that curves by `bends`: (from, to, degrees) along its length,
    degrees clockwise on screen.  ends: two outline points bounding the part of the outline it moves."""

    def __init__(self, base, tip, bends, ends):
        self.base, self.bends, self.ends = base, bends, ends
        ux, uy = tip[0] - base[0], tip[1] - base[1]
        n = math.hypot(ux, uy)
        self.u = (ux / n, uy / n)
        self.n = (-self.u[1], self.u[0])

    def curvature(self, s):
        return sum(math.radians(a) / (s1 - s0) for s0, s1, a in self.bends if s0 <= s < s1)

    def axis(self, s):
        """The bent axis at arc length s: its point and how far its direction has turned (radians)."""
        (ux, uy), (x, y), a, t = self.u, self.base, 0.0, 0.0
        while t < s:
            h = min(STEP, s - t)
            k = self.curvature(t + h / 2)
            am = a + k * h / 2
            x += h * (math.cos(am) * ux - math.sin(am) * uy)
            y += h * (math.sin(am) * ux + math.cos(am) * uy)
            a += k * h
            t += h
        return x, y, a

    def coords(self, p):
        dx, dy = p[0] - self.base[0], p[1] - self.base[1]
        return dx * self.u[0] + dy * self.u[1], dx * self.n[0] + dy * self.n[1]

    def point(self, s, d):
        return (self.base[0] + s * self.u[0] + d * self.n[0], self.base[1] + s * self.u[1] + d * self.n[1])

    def __call__(self, p):
        s, d = self.coords(p)
        if s <= min(b[0] for b in self.bends):
            return p
        x, y, a = self.axis(s)
        ux, uy = self.u
        return (x - d * (math.sin(a) * ux + math.cos(a) * uy), y + d * (math.cos(a) * ux - math.sin(a) * uy))


# The neck bends forward and down along its length and back a little behind the poll, so the
# head turns less than the neck.
NECK = Rod(base=(285.0, 110.0), tip=(335.0, 45.0), bends=((10.0, 90.0, 42.0), (72.0, 102.0, -30.0)),
           ends=((308.2, 154.5), (248.7, 79.5)))
# The near hind leg swings forward from below the stifle and bends at the hock.
LEG = Rod(base=(101.0, 212.0), tip=(122.0, 298.0), bends=((8.0, 40.0, -28.0), (40.0, 62.0, -18.0)),
          ends=((90.5, 206.0), (118.5, 198.1)))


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


def block(kind, src, dst, out, note=""):
    out.append("%s exact%s\n  src %s\n  dst %s" % (kind, "    # " + note if note else "", fmt(src), fmt(dst)))


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    # Traced 3 px outside the silhouette (see outline.py): the edited parts take a margin of
    # white along, so the inpainted area they leave is bordered by white.
    src = tracer.outline(os.path.join(here, "horse.png"), 0.6, 0.5, grow=3)
    dst = list(src)
    for rod in (NECK, LEG):
        near = lambda q: min(range(len(src)), key=lambda i: math.hypot(src[i][0] - q[0], src[i][1] - q[1]))
        a, b = sorted(near(q) for q in rod.ends)
        # A bent stretch must be finely sampled to stay smooth; the rest keeps the traced points.
        part = densify(src[a:b + 1], 4.0)
        src = src[:a] + part + src[b + 1:]
        dst = dst[:a] + [part[0]] + [rod(p) for p in part[1:-1]] + [part[-1]] + dst[b + 1:]
    out = ["morph 1",
           "# horse.png: the horse lowers its head and steps forward with its near hind leg.",
           "# Made by make_horse.py: src is the traced outline, dst the same outline with the neck",
           "# and the leg bent; nothing else moves.",
           "size 400 328"]
    block("boundary", src, dst, out)
    # Lines along each bent part make it bend as a whole rather than shear from side to side.
    for d, s0, s1 in ((0.0, -5.0, 88.0), (-16.0, 8.0, 70.0), (12.0, -8.0, 34.0)):
        line = [NECK.point(s0 + (s1 - s0) * k / 16, d) for k in range(17)]
        block("stroke", line, [NECK(p) for p in line], out, "neck")
    head = densify([(338.0, 48.0), (356.0, 62.0), (372.0, 80.0), (380.0, 92.0)], 8.0)
    block("stroke", head, [NECK(p) for p in head], out, "head")
    leg = densify([(100.0, 214.0), (103.5, 245.0), (107.0, 270.0), (114.0, 288.0)], 5.0)
    block("stroke", leg, [LEG(p) for p in leg], out, "the leg's middle")
    # The body stays put: a line through it, the same on both sides, pins it.
    body = densify([(80.0, 140.0), (160.0, 135.0), (250.0, 135.0)], 10.0)
    block("stroke", body, body, out, "body, unchanged")
    print("\n".join(out))


if __name__ == "__main__":
    main()
