"""Renders voxel outputs (.nhdr + .raw) side by side into one PNG, like the seed article's figures.

Each panel is an orthographic view down the z axis of the first occupied voxel along every column, shaded
by depth (near is bright) with a light from the upper left on the depth gradient, so a crack or hole in
the near surface shows as a dark spot where the far side shows through.
  python3 scripts/render_modes.py OUT.png LABEL=FILE.nhdr [LABEL=FILE.nhdr ...]
Standard library only (zlib for PNG).
"""
import os
import struct
import sys
import zlib


def read_nhdr(path):
    fields = {}
    for line in open(path, encoding="utf-8"):
        if ":" in line and not line.startswith("#") and ":=" not in line:
            k, v = line.split(":", 1)
            fields[k.strip()] = v.strip()
    sx, sy, sz = (int(v) for v in fields["sizes"].split())
    raw = os.path.join(os.path.dirname(path), fields["data file"])
    return (sx, sy, sz), open(raw, "rb").read()


def render(dims, data, scale):
    sx, sy, sz = dims
    depth = [[None] * sx for _ in range(sy)]
    for y in range(sy):
        for x in range(sx):
            for z in range(sz - 1, -1, -1):  # look down from +z
                if data[(z * sy + y) * sx + x]:
                    depth[y][x] = z
                    break
    img = []
    for y in range(sy - 1, -1, -1):
        row = []
        for x in range(sx):
            d = depth[y][x]
            if d is None:
                row.append((255, 255, 255))
                continue
            up = depth[y + 1][x] if y + 1 < sy and depth[y + 1][x] is not None else d
            left = depth[y][x - 1] if x > 0 and depth[y][x - 1] is not None else d
            light = max(0.0, min(1.0, 0.75 + 0.12 * ((d - up) + (d - left))))
            t = 0.25 + 0.75 * d / max(1, sz - 1)
            v = int(255 * t * light)
            row.append((v, int(v * 0.85), int(v * 0.6)))
        img.append([px for px in row for _ in range(scale)])
    return [r for r in img for _ in range(scale)]


def write_png(path, rows):
    h, w = len(rows), len(rows[0])
    raw = b"".join(b"\x00" + bytes(c for px in r for c in px) for r in rows)
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    open(path, "wb").write(png)


def main():
    out, panels = sys.argv[1], sys.argv[2:]
    scale = 4
    images = []
    for p in panels:
        label, path = p.split("=", 1)
        dims, data = read_nhdr(path)
        images.append(render(dims, data, scale))
    gap = [(255, 255, 255)] * 8
    h = max(len(i) for i in images)
    rows = []
    for y in range(h):
        row = []
        for i in images:
            row += (i[y] if y < len(i) else [(255, 255, 255)] * len(i[0])) + gap
        rows.append(row)
    write_png(out, rows)
    print("wrote", out, "panels:", ", ".join(p.split("=", 1)[0] for p in panels))


if __name__ == "__main__":
    main()
