#!/usr/bin/python3
"""Opens a --fill solid .vdb with pyopenvdb (OpenVDB's own Python reader, what Houdini-style tools use) and checks
that it sees the voxels voxelize wrote: the interior stored as active tiles (issue 10), the same active voxel count as
'voxelize info' and as the same bake written as .nhdr, and 'voxelize compare' of the two finding no difference.

usage: solid_pyopenvdb.py VOXELIZE WORK_DIR      exit 0 pass, 1 fail, 77 skipped (no python3-openvdb)
"""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from client_meshes import box_obj  # noqa: E402

try:
    import pyopenvdb
except ImportError:
    print("skipped: pyopenvdb (Debian python3-openvdb) is not installed")
    sys.exit(77)


failures = []


def check(name, cond, what):
    if not cond:
        failures.append(f"{name}: {what}")
        print(f"FAIL {name}: {what}")


def main():
    voxelize, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    mesh = os.path.join(work, "box.obj")
    # A box a little off the lattice inside wider bounds: whole 128^3 nodes and whole leaves inside, partial
    # leaves at its faces.
    box_obj(mesh, (9.4, 9.4, 9.7), lo=(0.3, 0.2, 0.1))
    vdb, nhdr = os.path.join(work, "solid.vdb"), os.path.join(work, "solid.nhdr")
    for out in (vdb, nhdr):
        subprocess.run([voxelize, mesh, "-r", "300", "--bounds", "0", "0", "0", "10", "10", "10", "--fill", "solid",
                        "-q", "-o", out], check=True)
    info = json.loads(subprocess.run([voxelize, "info", vdb, "--json"], check=True, capture_output=True,
                                     text=True).stdout)
    raw_info = json.loads(subprocess.run([voxelize, "info", nhdr, "--json"], check=True, capture_output=True,
                                         text=True).stdout)
    check("info", info["occupied"] == raw_info["occupied"] and info["hash"] == raw_info["hash"],
          f".vdb {info['occupied']} voxels ({info['hash']}), .nhdr {raw_info['occupied']} ({raw_info['hash']})")
    compared = subprocess.run([voxelize, "compare", vdb, nhdr], capture_output=True, text=True)
    check("compare", compared.returncode == 0, f"voxelize compare exit {compared.returncode}: {compared.stdout}")

    grid = pyopenvdb.read(vdb, "density")
    check("class", grid.gridClass == pyopenvdb.GridClass.FOG_VOLUME, f"grid class {grid.gridClass}")
    check("count", grid.activeVoxelCount() == info["occupied"],
          f"pyopenvdb sees {grid.activeVoxelCount()} active voxels, voxelize {info['occupied']}")
    tile_voxels = grid.activeVoxelCount() - grid.activeLeafVoxelCount()
    check("tiles", tile_voxels > grid.activeLeafVoxelCount(),
          f"{tile_voxels} voxels in tiles, {grid.activeLeafVoxelCount()} in {grid.leafCount()} leaves: the interior "
          "should be tiles")
    # The interior's value through the tiles, a face voxel's through its leaf, outside the background.
    acc = grid.getConstAccessor()
    for ijk, want in (((150, 150, 150), (1.0, True)), ((10, 150, 150), (1.0, True)), ((5, 150, 150), (0.0, False))):
        got = (acc.getValue(ijk), acc.isValueOn(ijk))
        check("value", got == want, f"voxel {ijk}: {got}, expected {want}")
    if failures:
        return 1
    print(f"ok: {grid.activeVoxelCount()} voxels, {tile_voxels} of them in tiles, {grid.leafCount()} leaves")
    return 0


if __name__ == "__main__":
    sys.exit(main())
