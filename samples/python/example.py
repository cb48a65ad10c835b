"""Morphs a drawn sun-like disk into a drawn square through the ctypes binding and writes a
filmstrip of five frames:  python3 samples/python/example.py [OUT.png]
The two pictures are drawn here (the standard library reads no PNG); with numpy present they are
numpy arrays, otherwise morph.Image byte buffers."""
import math
import os
import struct
import sys
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import morph  # noqa: E402

SIZE = 160


def write_png(path, width, height, channels, data):
    """A minimal PNG writer (8-bit, no filtering), enough to look at the result."""
    kind = {1: 0, 3: 2, 4: 6}[channels]
    stride = width * channels
    raw = b"".join(b"\x00" + bytes(data[y * stride:(y + 1) * stride]) for y in range(height))

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, kind, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def draw(colour_of):
    img = morph.Image(SIZE, SIZE, 3)
    for y in range(SIZE):
        for x in range(SIZE):
            img.data[(y * SIZE + x) * 3:(y * SIZE + x) * 3 + 3] = bytes(colour_of(x + 0.5, y + 0.5))
    if morph._np is not None:  # hand numpy arrays to the binding when numpy is there
        return morph._np.frombuffer(bytes(img.data), morph._np.uint8).reshape(SIZE, SIZE, 3).copy()
    return img


BACKGROUND = (250, 245, 235)
SMILE = [(50, 100), (80, 112), (110, 100)]
LINE = [(50, 110), (110, 110)]


def near_line(pts, x, y, width):
    for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
        dx, dy = x1 - x0, y1 - y0
        t = max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy)))
        if math.hypot(x - x0 - t * dx, y - y0 - t * dy) < width:
            return True
    return False


def sun(x, y):
    r = math.hypot(x - 80, y - 80)
    if r >= 60:
        return BACKGROUND
    if math.hypot(x - 80, y - 60) < 8 or near_line(SMILE, x, y, 2.5):
        return (90, 40, 0)                    # the feature point (a dot) and the smile
    return (255, 200 - int(r), 40) if int(x / 10) % 2 else (240, 160, 30)


def box(x, y):
    if abs(x - 80) >= 50 or abs(y - 80) >= 50:
        return BACKGROUND
    if math.hypot(x - 80, y - 45) < 6 or near_line(LINE, x, y, 2.5):
        return (20, 20, 90)                   # their counterparts, placed differently
    return (60, 120, 220) if int(y / 10) % 2 else (90, 160, 240)


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "morph_example.png"
    src_img, dst_img = draw(sun), draw(box)

    src, dst = morph.Shape(), morph.Shape()
    # Both outlines start at the top so their first samples correspond.
    src.add(morph.BOUNDARY, [(80 + 60 * math.sin(a * math.pi / 32), 80 - 60 * math.cos(a * math.pi / 32))
                             for a in range(64)])
    dst.add(morph.BOUNDARY, [(80, 30), (130, 30), (130, 130), (30, 130), (30, 30)])
    src.add(morph.POINT, [(80, 60)])
    dst.add(morph.POINT, [(80, 45)])
    src.add(morph.STROKE, SMILE, samples=12)   # a smile ...
    dst.add(morph.STROKE, LINE, samples=12)    # ... flattened

    try:
        m = morph.Map(src, dst, spacing=5)
    except morph.MorphError as e:
        print("map failed:", e, file=sys.stderr)
        return 1
    info = m.info
    print("samples %d, dense vertices %d/%d, feature error %.2g px, built in %.1f ms" % (
        info["num_samples"], info["num_dense_vertices"][0], info["num_dense_vertices"][1],
        info["max_feature_error"], info["ms_total"]))
    print("the dot's centre (80, 60) goes to (%.2f, %.2f)" % m.map_point(80, 60))

    frames = [m.render_frame(src_img, dst_img, t=k / 4, background=morph.BG_COLOR, color=BACKGROUND, channels=3,
                             quality=morph.QUALITY_HIGH) for k in range(5)]
    strip = bytearray(5 * SIZE * SIZE * 3)
    for k, f in enumerate(frames):
        data = f.tobytes() if hasattr(f, "tobytes") else f.data
        for y in range(SIZE):
            row = data[y * SIZE * 3:(y + 1) * SIZE * 3]
            strip[(y * 5 * SIZE + k * SIZE) * 3:(y * 5 * SIZE + (k + 1) * SIZE) * 3] = row
    write_png(out_path, 5 * SIZE, SIZE, 3, strip)
    print("wrote", out_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
