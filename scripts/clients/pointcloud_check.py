#!/usr/bin/python3
"""Open3D and MeshLab side of scripts/check_clients.sh: opens a voxelize .ply with colour, normal and material
attributes and checks what each program reads against `voxelize info --json` of the same file.

    /usr/bin/python3 scripts/clients/pointcloud_check.py PLY INFO_JSON MESHLAB_OUT_PLY|-

- Open3D (Debian python3-open3d 0.16): o3d.io.read_point_cloud has colours and normals, as many points as voxelize's
  occupied count, and a mean colour (sRGB bytes decoded to linear, as `voxelize info` averages) equal to info's
  color_mean within 1/255.
- MeshLab: MESHLAB_OUT_PLY is what `meshlabserver -i PLY -o OUT -m vc vn` wrote (check_clients.sh runs it under
  xvfb-run); read back with Open3D, it has the same points, colours (exactly) and normals as the input.

Prints `ROW<TAB>client<TAB>file<TAB>what<TAB>result<TAB>PASS|FAIL` lines.
"""
import json
import os
import sys

import numpy as np
import open3d as o3d


def row(client, path, what, result, ok):
    print("ROW\t%s\t%s\t%s\t%s\t%s" % (client, os.path.basename(path), what, result, "PASS" if ok else "FAIL"),
          flush=True)


def linear(srgb):
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def sorted_cloud(pc):
    """Points, colours and normals in one order (lexicographic on the point), so two files compare row by row."""
    p, c, n = np.asarray(pc.points), np.asarray(pc.colors), np.asarray(pc.normals)
    order = np.lexsort((p[:, 2], p[:, 1], p[:, 0]))
    return p[order], c[order], n[order]


def main():
    ply, info_path, meshlab_out = sys.argv[1:4]
    info = json.load(open(info_path))
    want_n = info["occupied"]
    want_mean = np.array(info["color"]["mean"], dtype=np.float64)
    pc = o3d.io.read_point_cloud(ply)
    n = len(pc.points)
    row("open3d " + o3d.__version__, ply, "read_point_cloud: points vs info occupied; has_colors, has_normals",
        "%d vs %d; %s, %s" % (n, want_n, pc.has_colors(), pc.has_normals()),
        n == want_n and pc.has_colors() and pc.has_normals())
    # Open3D gives the uchar colours as byte / 255; info's mean is of the linear colours the bytes encode.
    mean = linear(np.asarray(pc.colors)).mean(axis=0)
    diff = np.abs(mean - want_mean).max()
    row("open3d " + o3d.__version__, ply, "mean colour (linear) vs info color_mean",
        "(%.4f %.4f %.4f) vs (%.4f %.4f %.4f), max diff %.5f" % (*mean, *want_mean, diff), diff <= 1.0 / 255)
    lengths = np.linalg.norm(np.asarray(pc.normals), axis=1)
    unit = int(np.sum(np.abs(lengths - 1) < 1e-3))
    row("open3d " + o3d.__version__, ply, "unit normals (length within 1e-3; info normal_zero voxels are zero)",
        "%d unit, %d zero (info normal_zero %d)" % (unit, int(np.sum(lengths < 1e-6)), info["normal"]["zero"]),
        unit + info["normal"]["zero"] == n)
    if meshlab_out == "-":
        return
    if not os.path.exists(meshlab_out):
        row("meshlab", ply, "meshlabserver -m vc vn wrote the file back", "no output", False)
        return
    back = o3d.io.read_point_cloud(meshlab_out)
    a, b = sorted_cloud(pc), sorted_cloud(back)
    same_n = len(b[0]) == len(a[0])
    pos = np.abs(a[0] - b[0]).max() if same_n else float("inf")
    col = np.abs(a[1] - b[1]).max() * 255 if same_n and back.has_colors() else float("inf")
    nrm = np.abs(a[2] - b[2]).max() if same_n and back.has_normals() else float("inf")
    row("meshlab", ply, "meshlabserver load + save (vc vn), read back: points; max position, colour (steps), "
        "normal difference", "%d vs %d; %.2g, %.0f, %.2g" % (len(b[0]), len(a[0]), pos, col, nrm),
        same_n and pos == 0 and col == 0 and nrm <= 1e-6)


main()
