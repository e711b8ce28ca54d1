"""Renders a cut through voxelize outputs (.nhdr + .raw): one z slice of each, side by side, into one PNG: the
README's picture of the solid bunny. Occupancy volumes (uint8) draw occupied voxels dark grey; a distance field
(float) draws negative values blue and positive ones orange, darker towards the surface, with the band's outside
(|value| = background) pale. Standard library only (zlib for PNG).
  python3 scripts/render_solid_cut.py OUT.png [--slice 0.5] [--scale 2] LABEL=FILE.nhdr ...
"""
import argparse
import os
import struct
import zlib


def read_nhdr(path):
    """(sizes, type, values as a flat list x fastest) of a voxelize .nhdr and its .raw."""
    fields = {}
    for line in open(path, encoding="ascii", errors="replace"):
        if ": " in line and ":=" not in line:
            k, v = line.rstrip("\n").split(": ", 1)
            fields[k] = v
    sizes = [int(s) for s in fields["sizes"].split()]
    raw = open(os.path.join(os.path.dirname(path), fields["data file"]), "rb").read()
    kind = fields["type"]
    values = raw if kind == "uint8" else struct.unpack(f"<{len(raw) // 4}f", raw)
    return sizes, kind, values


def png(path, width, height, rows):
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    body = b"".join(b"\0" + bytes(r) for r in rows)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(body, 9)) + chunk(b"IEND", b""))


def colour(kind, v, scale):
    if kind == "uint8":
        return (60, 60, 60) if v else (255, 255, 255)
    t = min(abs(v) / scale, 1.0)
    if t >= 1.0:
        return (205, 225, 245) if v < 0 else (250, 235, 215)
    base = (40, 90, 200) if v < 0 else (220, 110, 30)
    return tuple(int(c + (255 - c) * t * 0.8) for c in base)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--slice", type=float, default=0.5, help="z of the cut, as a fraction of the grid")
    ap.add_argument("--scale", type=int, default=2, help="pixels a voxel")
    ap.add_argument("panels", nargs="+", help="LABEL=FILE.nhdr")
    a = ap.parse_args()
    panels = []
    for p in a.panels:
        _, path = p.split("=", 1)
        sizes, kind, values = read_nhdr(path)
        nx, ny, nz = sizes
        z = min(nz - 1, int(a.slice * nz))
        vmax = max(abs(v) for v in values) if kind != "uint8" else 1
        rows = []
        for y in reversed(range(ny)):  # +y up
            row = []
            for x in range(nx):
                row += colour(kind, values[(z * ny + y) * nx + x], vmax) * a.scale
            rows += [row] * a.scale
        panels.append(rows)
    gap = [255, 255, 255] * 8
    height = max(len(p) for p in panels)
    width = sum(len(p[0]) // 3 for p in panels) + 8 * (len(panels) - 1)
    out = []
    for i in range(height):
        line = []
        for j, p in enumerate(panels):
            line += p[i] if i < len(p) else [255] * len(p[0])
            if j + 1 < len(panels):
                line += gap
        out.append(line)
    png(a.out, width, height, out)


if __name__ == "__main__":
    main()
