"""Renders coloured voxel point clouds (.ply from `voxelize --attributes color[,normal] -o X.ply`) side by side
into one PNG: the README's picture of a textured model and its coloured voxels.

Each panel is an orthographic view (yaw/pitch in degrees, the model's +y up) of the voxels as squares one voxel
wide, nearest first, in the voxels' own colour (sRGB as stored), lit by a light from the upper left on the baked
normal when the file has one. Standard library only (zlib for PNG).
  python3 scripts/render_attributes.py OUT.png [--size 320] [--yaw 35] [--pitch 20] LABEL=FILE.ply ...
"""
import argparse
import math
import struct
import zlib

PLY_TYPES = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I", "float": "f",
             "double": "d", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i", "uint32": "I",
             "float32": "f", "float64": "d"}


def read_ply(path):
    """The vertex element of a binary little-endian PLY: a dict of property name -> list of values."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    count, props, in_vertex = 0, [], False
    for line in data[:end].decode("ascii", "replace").splitlines():
        w = line.split()
        if not w:
            continue
        if w[0] == "format" and w[1] != "binary_little_endian":
            raise SystemExit(f"{path}: only binary_little_endian PLY is read here")
        if w[0] == "element":
            in_vertex = w[1] == "vertex"
            if in_vertex:
                count = int(w[2])
        elif w[0] == "property" and in_vertex:
            props.append((w[-1], PLY_TYPES[w[1]]))
    fmt = "<" + "".join(t for _, t in props)
    size = struct.calcsize(fmt)
    rows = struct.iter_unpack(fmt, data[end:end + size * count])
    cols = list(zip(*rows)) if count else [[] for _ in props]
    return {name: cols[i] for i, (name, _) in enumerate(props)}


def render(ply, size, yaw, pitch):
    xs, ys, zs = ply["x"], ply["y"], ply["z"]
    n = len(xs)
    red = ply.get("red", [200] * n)
    green = ply.get("green", [200] * n)
    blue = ply.get("blue", [200] * n)
    normals = (ply["nx"], ply["ny"], ply["nz"]) if "nx" in ply else None
    cy, sy = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    cp, sp = math.cos(math.radians(pitch)), math.sin(math.radians(pitch))

    def view(x, y, z):  # yaw about +y, then pitch about the view's x axis; depth grows away from the viewer
        x, z = cy * x + sy * z, -sy * x + cy * z
        y, z = cp * y - sp * z, sp * y + cp * z
        return x, y, -z

    pts = [view(xs[i], ys[i], zs[i]) for i in range(n)]
    lo = [min(p[k] for p in pts) for k in range(2)]
    hi = [max(p[k] for p in pts) for k in range(2)]
    extent = max(hi[0] - lo[0], hi[1] - lo[1]) or 1.0
    # Voxel size: the smallest non-zero spacing along x of the input grid.
    sx = sorted(set(round(v, 6) for v in xs[:20000]))
    voxel = min((b - a for a, b in zip(sx, sx[1:]) if b - a > 1e-9), default=extent / 64)
    scale = (size - 8) / (extent + voxel)
    half = max(0.5, voxel * scale * 0.75)
    img = [[(255, 255, 255)] * size for _ in range(size)]
    zbuf = [[math.inf] * size for _ in range(size)]
    light = (-0.5, 0.6, 0.62)
    for i in range(n):
        px = 4 + (pts[i][0] - lo[0] + voxel / 2) * scale
        py = size - 4 - (pts[i][1] - lo[1] + voxel / 2) * scale
        shade = 1.0
        if normals:
            nx, ny, nz = view(normals[0][i], normals[1][i], normals[2][i])
            nz = -nz
            shade = 0.35 + 0.65 * max(0.0, nx * light[0] + ny * light[1] + nz * light[2])
        colour = (int(red[i] * shade), int(green[i] * shade), int(blue[i] * shade))
        for yy in range(max(0, int(py - half)), min(size, int(py + half) + 1)):
            row, zrow = img[yy], zbuf[yy]
            for xx in range(max(0, int(px - half)), min(size, int(px + half) + 1)):
                if pts[i][2] <= zrow[xx]:
                    zrow[xx] = pts[i][2]
                    row[xx] = colour
    return img


def write_png(path, panels, labels):
    size = len(panels[0])
    width = size * len(panels)
    rows = []
    for y in range(size):
        rows.append(b"\0" + b"".join(bytes(c) for p in panels for c in p[y]))
    label_note = ", ".join(labels)

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, size, 8, 2, 0, 0, 0)) +
                chunk(b"tEXt", b"Title\0" + label_note.encode()) + chunk(b"IDAT", zlib.compress(b"".join(rows), 9)) +
                chunk(b"IEND", b""))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("panels", nargs="+", help="LABEL=FILE.ply")
    ap.add_argument("--size", type=int, default=320)
    ap.add_argument("--yaw", type=float, default=35)
    ap.add_argument("--pitch", type=float, default=20)
    a = ap.parse_args()
    labels, images = [], []
    for spec in a.panels:
        label, _, path = spec.partition("=")
        labels.append(label)
        images.append(render(read_ply(path), a.size, a.yaw, a.pitch))
    write_png(a.out, images, labels)


if __name__ == "__main__":
    main()
