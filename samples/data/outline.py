"""Traces the outer outline of a dark object on a light ground (the 50% iso-line, by marching squares, in
pixel coordinates with pixel centres at +0.5) and simplifies it (Douglas-Peucker).
Usage: python3 outline.py IMAGE.png [tolerance_px [level]]  -> prints "x y" per line of the largest outline.
A level below 0.5, or growing the object first by a few pixels, puts the outline outside the
anti-aliased edge, so an edit carries the whole soft edge and a margin of the ground along: then
nothing of the edge is left behind, and the area the part leaves is bordered by ground on every
side, which is what its inpainting is made from."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pngio


def contours(w, h, val, level):
    """All closed iso-lines of val (a function of integer pixel i, j; 0 outside) at level."""
    def v(i, j):
        return val(i, j) if 0 <= i < w and 0 <= j < h else 0.0

    def cross(i0, j0, i1, j1):
        a, b = v(i0, j0), v(i1, j1)
        t = (level - a) / (b - a)
        return (i0 + 0.5 + (i1 - i0) * t, j0 + 0.5 + (j1 - j0) * t)

    # Edges of the cell grid between pixel centres; each crossing is keyed by its grid edge.
    nxt = {}
    for j in range(-1, h):
        for i in range(-1, w):
            c = [v(i, j) >= level, v(i + 1, j) >= level, v(i + 1, j + 1) >= level, v(i, j + 1) >= level]
            k = c[0] | c[1] << 1 | c[2] << 2 | c[3] << 3
            if k in (0, 15):
                continue
            e = {'t': ('h', i, j), 'r': ('v', i + 1, j), 'b': ('h', i, j + 1), 'l': ('v', i, j)}
            # Walk with the inside on the right (y down), so every loop closes consistently.
            table = {1: [('l', 't')], 2: [('t', 'r')], 3: [('l', 'r')], 4: [('r', 'b')],
                     5: [('l', 't'), ('r', 'b')], 6: [('t', 'b')], 7: [('l', 'b')], 8: [('b', 'l')],
                     9: [('b', 't')], 10: [('t', 'r'), ('b', 'l')], 11: [('b', 'r')], 12: [('r', 'l')],
                     13: [('r', 't')], 14: [('t', 'l')]}
            for a, b in table[k]:
                nxt[e[a]] = e[b]

    def point(edge):
        kind, i, j = edge
        return cross(i, j, i + 1, j) if kind == 'h' else cross(i, j, i, j + 1)

    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, e = [], start
        while e not in seen:
            seen.add(e)
            loop.append(point(e))
            e = nxt[e]
        loops.append(loop)
    return loops


def area(p):
    return 0.5 * sum(p[i - 1][0] * p[i][1] - p[i][0] * p[i - 1][1] for i in range(len(p)))


def simplify(p, tol):
    """Douglas-Peucker on a closed polyline, anchored at its leftmost-topmost point."""
    def rec(a, b, out):
        (x0, y0), (x1, y1) = p[a], p[b % len(p)]
        dx, dy = x1 - x0, y1 - y0
        n = (dx * dx + dy * dy) ** 0.5 or 1.0
        best, bi = -1.0, -1
        for k in range(a + 1, b):
            x, y = p[k]
            d = abs((x - x0) * dy - (y - y0) * dx) / n
            if d > best:
                best, bi = d, k
        if best > tol:
            rec(a, bi, out)
            rec(bi, b, out)
        else:
            out.append(p[a])

    s = min(range(len(p)), key=lambda k: (p[k][0], p[k][1]))
    p = p[s:] + p[:s]
    far = max(range(len(p)), key=lambda k: (p[k][0] - p[0][0]) ** 2 + (p[k][1] - p[0][1]) ** 2)
    out = []
    rec(0, far, out)
    rec(far, len(p), out)
    return out


def grown(w, h, val, r):
    """val dilated by a (2r+1)-pixel square (a max filter, rows then columns), as a function again."""
    grid = [[val(i, j) for i in range(w)] for j in range(h)]
    rows = [[max(row[max(0, i - r):i + r + 1]) for i in range(w)] for row in grid]
    cols = [[max(rows[k][i] for k in range(max(0, j - r), min(h, j + r + 1))) for i in range(w)] for j in range(h)]
    return lambda i, j: cols[j][i]


def outline(path, tol=0.6, level=0.5, grow=0):
    w, h, ch, px = pngio.read_png(path)
    def ink(i, j):
        # A dark object on a light ground (the horse's PNG is opaque): darkness times alpha.
        q = (j * w + i) * ch
        dark = 1.0 - sum(px[q:q + min(ch, 3)]) / (255.0 * min(ch, 3))
        return dark * (px[q + 3] / 255.0 if ch == 4 else 1.0)
    if grow:
        ink = grown(w, h, ink, grow)
    loops = contours(w, h, ink, level)
    return simplify(max(loops, key=lambda p: abs(area(p))), tol)


def main():
    tol = float(sys.argv[2]) if len(sys.argv) > 2 else 0.6
    level = float(sys.argv[3]) if len(sys.argv) > 3 else 0.5
    for x, y in outline(sys.argv[1], tol, level):
        print("%.1f %.1f" % (x, y))


if __name__ == "__main__":
    main()
