#!/usr/bin/python3
"""Opens voxelize's .nhdr outputs with VTK's vtkNrrdReader (what ParaView uses) and, where installed, teem's unu,
and checks that both see the grid voxelize wrote: dims, components, spacing, origin and occupied count (issue 12:
vtkNrrdReader took a fastest axis of 9 or fewer samples for vector components).

usage: nrrd_vtk.py VOXELIZE WORK_DIR      exit 0 pass, 1 fail, 77 skipped (no python3-vtk9)
"""
import json
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from client_meshes import box_obj  # noqa: E402

try:
    from vtkmodules.vtkIOImage import vtkNrrdReader
    from vtkmodules.util.numpy_support import vtk_to_numpy
except ImportError:
    print("skipped: VTK's Python modules (Debian python3-vtk9) are not installed")
    sys.exit(77)

MODELS = "/usr/share/assimp/models"


def run(cmd):
    subprocess.run(cmd, check=True)


failures = []


def check(name, cond, what):
    if not cond:
        failures.append(f"{name}: {what}")


def vtk_read(path):
    r = vtkNrrdReader()
    r.SetFileName(path)
    r.Update()
    img = r.GetOutput()
    scalars = img.GetPointData().GetScalars()
    return img, scalars


def check_volume(name, path, info, components, occupied_test):
    """The volume at `path` as VTK reads it against `info` (voxelize info --json of the main output)."""
    img, scalars = vtk_read(path)
    dims = tuple(info["dims"])
    s = info["voxel_size"]
    check(name, img.GetDimensions() == dims, f"VTK dims {img.GetDimensions()}, voxelize {dims}")
    check(name, scalars.GetNumberOfComponents() == components,
          f"VTK components {scalars.GetNumberOfComponents()}, expected {components}")
    check(name, all(abs(a - s) <= 1e-12 * s for a in img.GetSpacing()), f"VTK spacing {img.GetSpacing()}, voxel {s}")
    centre = [o + 0.5 * s for o in info["origin"]]
    check(name, all(abs(a - b) <= 1e-9 for a, b in zip(img.GetOrigin(), centre)),
          f"VTK origin {img.GetOrigin()}, voxel (0,0,0) centre {centre}")
    values = vtk_to_numpy(scalars).reshape(-1, components)
    occupied = int(occupied_test(values).sum())
    check(name, occupied == info["occupied"], f"VTK sees {occupied} occupied voxels, voxelize {info['occupied']}")


def check_teem(name, path, info, components):
    unu = shutil.which("teem-unu") or shutil.which("unu")
    if not unu:
        return
    head = subprocess.run([unu, "head", path], check=True, capture_output=True, text=True).stdout
    sizes = next(l for l in head.splitlines() if l.startswith("sizes:")).split()[1:]
    want = [str(components)] + [str(d) for d in info["dims"]]
    check(name, sizes == want, f"teem sizes {sizes}, expected {want}")
    # teem reads the data the header describes (a size mismatch would fail here).
    mm = subprocess.run([unu, "minmax", path], capture_output=True, text=True)
    check(name, mm.returncode == 0 and "max:" in mm.stdout, f"teem minmax failed: {mm.stderr.strip()}")


def main():
    voxelize, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    plate = os.path.join(work, "plate.obj")
    cube = os.path.join(work, "cube.obj")
    box_obj(plate, (0.02, 1, 1))
    box_obj(cube, (1, 1, 1))
    textured = f"{MODELS}/glTF2/BoxTextured-glTF/BoxTextured.gltf"
    cases = [
        # x of 6, 4 and 1 voxels: the sizes vtkNrrdReader took for components before issue 12
        ("plate", [plate, "-r", "256", "--reference"]),
        ("cube4", [cube, "-r", "4", "--reference"]),
        ("cube1", [cube, "--voxel-size", "2", "--reference"]),
        ("cube64", [cube, "-r", "64", "--reference"]),
        ("textured8", [textured, "-r", "8", "--reference", "--attributes", "color,normal,material"]),
        ("textured40", [textured, "-r", "40", "--reference", "--attributes", "color,normal,material"]),
    ]
    for name, args in cases:
        out = os.path.join(work, name + ".nhdr")
        run([voxelize, *args, "-q", "-o", out])
        info = json.loads(subprocess.run([voxelize, "info", out, "--json"], check=True, capture_output=True,
                                         text=True).stdout)
        attrs = info["attributes"]
        if "color" in attrs:
            check_volume(name, out, info, 4, lambda v: v[:, 3] != 0)
            check_teem(name, out, info, 4)
        else:
            check_volume(name, out, info, 1, lambda v: v[:, 0] != 0)
            check_teem(name, out, info, 1)
        base = out[: -len(".nhdr")]
        if "normal" in attrs:
            check_volume(name + " normal", base + ".normal.nhdr", info, 3, lambda v: (v != 0).any(axis=1))
            check_teem(name + " normal", base + ".normal.nhdr", info, 3)
        if "material" in attrs:
            # -1 where empty; the box's voxels all carry material 0.
            check_volume(name + " material", base + ".material.nhdr", info, 1, lambda v: v[:, 0] != -1)
            check_teem(name + " material", base + ".material.nhdr", info, 1)
        print(f"{name}: dims {info['dims']}, {info['occupied']} voxels, attributes {attrs or 'none'}")
    for f in failures:
        print("FAIL", f)
    return 1 if failures else 0


sys.exit(main())
