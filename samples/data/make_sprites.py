"""Draws the two sprites of the zero-input morph (fish.png -> bird.png, 320x320 RGBA): a fish and a
bird, each with a see-through eye (a hole in the alpha), anti-aliased by a one-pixel alpha ramp
across the outline.  `morph frames fish.png bird.png --auto` traces, pairs and aligns their
outlines by itself.  Standard library only.  Usage: python3 make_sprites.py"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pngio

W = H = 320


def ellipse(x, y, cx, cy, rx, ry):
    """Approximate signed distance to an ellipse (exact for a circle), negative inside."""
    return (math.hypot((x - cx) / rx, (y - cy) / ry) - 1) * min(rx, ry)


def polygon(x, y, pts):
    """Signed distance to a polygon, negative inside."""
    best, inside = 1e9, False
    for i in range(len(pts)):
        (x0, y0), (x1, y1) = pts[i - 1], pts[i]
        dx, dy = x1 - x0, y1 - y0
        t = max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(x - x0 - t * dx, y - y0 - t * dy))
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * dx / dy:
            inside = not inside
    return -best if inside else best


def smooth_min(a, b, k=8.0):
    """Union of two distance fields with a rounded seam of about k px."""
    h = max(0.0, min(1.0, 0.5 + 0.5 * (b - a) / k))
    return b + (a - b) * h - k * h * (1 - h)


def fish(x, y):
    d = ellipse(x, y, 168, 165, 100, 62)
    d = smooth_min(d, polygon(x, y, [(92, 165), (22, 100), (40, 165), (22, 232)]))
    d = smooth_min(d, polygon(x, y, [(130, 112), (175, 70), (205, 112)]), 6)
    d = max(d, 11 - math.hypot(x - 228, y - 150))  # the eye
    return d


def fish_colour(x, y):
    t = (y - 100) / 130
    stripe = 0.5 + 0.5 * math.cos((x - 150) / 11.0)
    r = 250 - 20 * t
    fade = 0.5 + 0.5 * math.cos(math.pi * max(0.0, min(1.0, (x - 140) / 90)))  # stripes fade out towards the head
    g = 150 + 70 * (1 - t) - 50 * stripe * fade
    b = 40 + 40 * t
    return r, g, b


def bird(x, y):
    d = ellipse(x, y, 150, 195, 85, 66)
    d = smooth_min(d, ellipse(x, y, 222, 118, 46, 44), 18)
    d = smooth_min(d, polygon(x, y, [(258, 102), (306, 124), (256, 140)]), 4)
    d = smooth_min(d, polygon(x, y, [(84, 185), (18, 140), (36, 190), (26, 236)]), 8)
    d = max(d, 9 - math.hypot(x - 236, y - 108))  # the eye
    return d


def bird_colour(x, y):
    wing = ellipse(x, y, 140, 200, 55, 32) < 0
    t = (y - 70) / 200
    r = 40 + 60 * t
    g = 120 + 70 * (1 - t) + (40 if wing else 0)
    b = 200 + 40 * (1 - t)
    if x > 258:  # the beak
        r, g, b = 250, 190, 40
    return r, g, b


def render(path, sd, colour):
    px = bytearray(W * H * 4)
    for j in range(H):
        for i in range(W):
            x, y = i + 0.5, j + 0.5
            a = max(0.0, min(1.0, 0.5 - sd(x, y)))
            r, g, b = colour(x, y)
            k = (j * W + i) * 4
            px[k:k + 4] = bytes([int(round(max(0, min(255, v)))) for v in (r, g, b, 255 * a)])
    pngio.write_png(path, W, H, 4, px)


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    render(os.path.join(here, "fish.png"), fish, fish_colour)
    render(os.path.join(here, "bird.png"), bird, bird_colour)
