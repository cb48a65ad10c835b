"""Makes astronaut_face.png: the astronaut's head cropped from astronaut.png and scaled by 1.5 to
the cat photo's size (451x300), so the two faces of faces.morph are of similar scale and one
`frame` rectangle serves both sides; and writes faces.morph.  Usage: python3 make_faces.py path/to/astronaut.png"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pngio

X0, Y0, SCALE, W, H = 75.0, 0.0, 1.5, 451, 300


def main():
    w, h, ch, px = pngio.read_png(sys.argv[1])
    out = bytearray(W * H * ch)
    for j in range(H):
        # Pixel centres map to pixel centres: (j + 0.5) / SCALE + Y0 is a continuous coordinate.
        sy = (j + 0.5) / SCALE + Y0 - 0.5
        y0 = min(max(int(sy), 0), h - 1)
        y1 = min(y0 + 1, h - 1)
        fy = min(max(sy - y0, 0.0), 1.0)
        for i in range(W):
            sx = (i + 0.5) / SCALE + X0 - 0.5
            x0 = min(max(int(sx), 0), w - 1)
            x1 = min(x0 + 1, w - 1)
            fx = min(max(sx - x0, 0.0), 1.0)
            for c in range(ch):
                a = px[(y0 * w + x0) * ch + c] * (1 - fx) + px[(y0 * w + x1) * ch + c] * fx
                b = px[(y1 * w + x0) * ch + c] * (1 - fx) + px[(y1 * w + x1) * ch + c] * fx
                out[(j * W + i) * ch + c] = int(a * (1 - fy) + b * fy + 0.5)
    here = os.path.dirname(os.path.abspath(__file__))
    pngio.write_png(os.path.join(here, "astronaut_face.png"), W, H, ch, out)
    with open(os.path.join(here, "faces.morph"), "w") as f:
        f.write(faces_morph())


# ---- faces.morph: matched key points, cat (chelsea.png) on the left, astronaut_face.png on the right.
# Each feature lists the same number of keys on both sides; every span between two keys is cut
# into the same number of pieces on both sides and written as an `exact` block, so a key on one
# side lands exactly on its partner (an ear tip on a corner of the hair, a mouth corner on a
# mouth corner) rather than wherever arc length puts it.
FEATURES = [
    # The cat's right ear is left outside the outline: its notch turns the other way from the
    # round of the hair, and copying the triangles across such a turn folds them.
    ("stroke", "head outline: the cat's cheeks and left ear, her hair", [
        ((40, 212), (147, 192)), ((32, 150), (128, 160)), ((30, 85), (118, 103)), ((37, 30), (128, 72)),
        ((47, 8), (160, 42)), ((120, 32), (190, 28)), ((220, 36), (233, 22)), ((320, 32), (276, 29)),
        ((360, 26), (308, 52)), ((368, 40), (330, 85)), ((372, 90), (338, 127)), ((370, 135), (322, 170)),
        ((362, 172), (302, 197))]),
    ("stroke", "jaw and chin", [
        ((48, 226), (160, 197)), ((62, 258), (165, 225)), ((110, 286), (178, 246)), ((190, 294), (190, 255)),
        ((257, 296), (227, 268)), ((324, 294), (262, 256)), ((345, 280), (277, 246)), ((356, 250), (287, 228)),
        ((362, 214), (292, 203))]),
    ("loop", "left eye, from the outer corner over the top", [
        ((135, 105), (175, 152)), ((153, 88), (183, 146)), ((173, 86), (192, 144)), ((193, 92), (201, 146)),
        ((205, 110), (206, 149)), ((209, 133), (208, 154)), ((193, 143), (201, 159)), ((173, 145), (192, 160)),
        ((152, 137), (183, 159)), ((138, 123), (177, 156))]),
    ("loop", "right eye, from the outer corner over the top", [
        ((342, 120), (274, 155)), ((333, 112), (266, 149)), ((317, 110), (257, 147)), ((302, 120), (248, 150)),
        ((298, 136), (243, 153)), ((297, 153), (240, 157)), ((307, 162), (246, 161)), ((323, 163), (257, 162)),
        ((337, 153), (266, 161)), ((342, 137), (272, 158))]),
    ("point", "left pupil", [((172, 114), (192, 152))]),
    ("point", "right pupil", [((316, 133), (257, 154))]),
    ("stroke", "left brow", [((132, 80), (172, 138)), ((170, 68), (190, 133)), ((205, 78), (208, 137))]),
    ("stroke", "right brow", [((298, 99), (244, 139)), ((320, 92), (262, 135)), ((344, 101), (280, 140))]),
    ("point", "forehead", [((255, 72), (226, 122))]),
    # Cheeks, each the mean of the eye's bottom, the mouth corner and the outline beside them on
    # its own side: it breaks the long thin triangles that would otherwise span the cheek.
    ("point", "left cheek", [((136, 211), (177, 187))]),
    ("point", "right cheek", [((335, 210), (271, 190))]),
    ("loop", "nose: the cat's nose pad, her nose tip and nostrils", [
        ((236, 232), (209, 193)), ((250, 232), (216, 190)), ((263, 232), (224, 189)), ((277, 232), (232, 190)),
        ((291, 233), (239, 193)), ((281, 246), (236, 197)), ((268, 256), (230, 199)), ((257, 263), (224, 200)),
        ((249, 253), (218, 199)), ((242, 242), (212, 197))]),
    ("stroke", "mouth, corner to corner", [
        ((195, 277), (192, 210)), ((226, 276), (208, 215)), ((257, 272), (224, 217)), ((288, 276), (240, 216)),
        ((319, 277), (254, 212))]),
]
SPACING = 8.0


def resample(keys, closed):
    import math
    src, dst = [k[0] for k in keys], [k[1] for k in keys]
    if closed:
        src, dst = src + src[:1], dst + dst[:1]
    out_s, out_d = [], []
    for i in range(len(src) - 1):
        n = max(1, int(math.ceil(max(math.dist(src[i], src[i + 1]), math.dist(dst[i], dst[i + 1])) / SPACING)))
        for k in range(n):
            t = k / n
            out_s.append(tuple(src[i][c] + (src[i + 1][c] - src[i][c]) * t for c in range(2)))
            out_d.append(tuple(dst[i][c] + (dst[i + 1][c] - dst[i][c]) * t for c in range(2)))
    if not closed:
        out_s.append(src[-1])
        out_d.append(dst[-1])
    return out_s, out_d


def faces_morph():
    fmt = lambda pts: "  ".join("%.1f %.1f" % p for p in pts)
    lines = ["morph 1",
             "# chelsea.png (the cat) -> astronaut_face.png, both 451x300: the whole picture morphs.",
             "# Made by make_faces.py from matched key points.",
             "size 451 300", "frame"]
    for kind, what, keys in FEATURES:
        if kind == "point":
            lines += ["point                 # " + what, "  src %g %g" % keys[0][0], "  dst %g %g" % keys[0][1]]
            continue
        s, d = resample(keys, kind == "loop")
        lines += ["%s exact            # %s" % (kind, what), "  src " + fmt(s), "  dst " + fmt(d)]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
