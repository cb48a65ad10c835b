"""Makes grid.png (240x240: a black grid every 12 px on white, with a blue diagonal) and
grid_warp.morph: the whole picture (frame) with two strokes bent by up to 25 px, a strong but
valid edit.  demo.sh deforms the grid with and without smoothing: the unsmoothed map
bends straight lines into polylines with kinks along its coarse triangles' edges, the smoothed
one bends them smoothly.  Standard library only.
Usage: python3 make_grid.py                      writes grid.png and grid_warp.morph here
       python3 make_grid.py --side A B OUT.png   puts two images of one size side by side"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pngio

W = H = 240
STEP = 12


def grid_pixels():
    px = bytearray(W * H * 3)
    for y in range(H):
        for x in range(W):
            i = 3 * (y * W + x)
            c = (255, 255, 255)
            if x % STEP in (0, 1) or y % STEP in (0, 1):
                c = (20, 20, 20)
            if abs(x - y) <= 1:
                c = (30, 80, 220)
            px[i:i + 3] = bytes(c)
    return px


MORPH = """morph 1
# grid.png: a strong edit of the whole picture (the frame is the first boundary on both sides).
# Made by make_grid.py: two strokes are bent by up to 25 px.
size 240 240
frame
stroke
  src 50 70  120 62  190 72
  dst 52 88  120 44  188 90
stroke
  src 60 172  120 182  180 168
  dst 66 158  122 200  176 156
"""

def side_by_side(a, b, out, gap=8):
    w, h, ch, pa = pngio.read_png(a)
    w2, h2, ch2, pb = pngio.read_png(b)
    if (w, h, ch) != (w2, h2, ch2):
        sys.exit("make_grid.py: %s and %s differ in size" % (a, b))
    ow = 2 * w + gap
    px = bytearray([255] * (ow * h * ch))
    for y in range(h):
        px[y * ow * ch:(y * ow + w) * ch] = pa[y * w * ch:(y + 1) * w * ch]
        px[(y * ow + w + gap) * ch:(y * ow + 2 * w + gap) * ch] = pb[y * w * ch:(y + 1) * w * ch]
    pngio.write_png(out, ow, h, ch, px)


if __name__ == "__main__" and len(sys.argv) == 5 and sys.argv[1] == "--side":
    side_by_side(sys.argv[2], sys.argv[3], sys.argv[4])
elif __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    pngio.write_png(os.path.join(here, "grid.png"), W, H, 3, grid_pixels())
    with open(os.path.join(here, "grid_warp.morph"), "w") as f:
        f.write(MORPH)
