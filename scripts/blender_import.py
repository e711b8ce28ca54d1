"""Import a mesh and its voxelize bake (.vdb) into Blender, aligned.

    blender -b --python scripts/blender_import.py -- MESH BAKE.vdb [--save OUT.blend]
    blender    --python scripts/blender_import.py -- MESH BAKE.vdb          (interactive)

or open it in Blender's Text Editor, set MESH_PATH and VDB_PATH below and press Run Script.
Written against the Blender 3.4 Python API (bpy.ops.wm.obj_import, bpy.ops.import_scene.gltf, bpy.data.volumes);
not run in voxelize's CI, which has no Blender: scripts/check_clients.sh runs it in Blender 3.4.1 and measures the
alignment (README "Blender").

Two things misalign a bake with its mesh in Blender (README, "Blender"), and this script undoes both on the volume:
  1. Blender's OBJ and glTF importers convert the file's y-up coordinates to Blender's z-up: a file point (x, y, z)
     becomes (x, -z, y), a +90 degree rotation about X. voxelize writes the grid in the file's coordinates, so the
     volume object gets the same rotation.
  2. The .vdb follows OpenVDB's cell-centred convention (index (i, j, k) is the centre of voxel i, j, k; voxelize
     stores that transform), while Blender's volume renderers (Cycles, Eevee) and vdb_render sample the grid as if
     index (i, j, k) were the voxel's low corner, so the volume is drawn half a voxel towards +x +y +z. The volume
     object is moved back by half a voxel along each file axis, before the rotation. (Blender's own Mesh to Volume
     modifier subtracts the same half voxel.) Blender's Volume to Mesh modifier adds its half voxel along its own
     object's axes instead, after the rotation: a mesh made from the volume with it lands one voxel off on Blender's
     Y (README "Blender").
"""
import math
import os
import sys

import bpy
from mathutils import Matrix

MESH_PATH = ""  # used when run from the Text Editor (no arguments after "--")
VDB_PATH = ""


def arguments():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    save = None
    if "--save" in argv:
        i = argv.index("--save")
        save = argv[i + 1]
        del argv[i:i + 2]
    if len(argv) >= 2:
        return argv[0], argv[1], save
    if MESH_PATH and VDB_PATH:
        return MESH_PATH, VDB_PATH, save
    raise SystemExit("usage: blender -b --python scripts/blender_import.py -- MESH BAKE.vdb [--save OUT.blend]")


def numpy_bool_alias():
    """Blender 3.4's glTF importer (io_scene_gltf2 3.4, gltf2_blender_mesh.py) uses `np.bool`, an alias NumPy 1.24
    removed: with Debian 12's python3-numpy 1.24.2 every glTF import fails with AttributeError. `np.bool` was the
    builtin bool, so restoring the alias is exact; newer importers use `bool` and never need it."""
    import numpy
    if "bool" not in numpy.__dict__:
        numpy.bool = bool


def import_mesh(path):
    """Imports with the importers' defaults (y-up file to z-up Blender); returns the new objects."""
    before = set(bpy.data.objects)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".obj":
        # The C++ OBJ importer (Blender 3.2+); its defaults forward -Z, up Y are the y-up to z-up conversion.
        if hasattr(bpy.ops.wm, "obj_import"):
            bpy.ops.wm.obj_import(filepath=path, forward_axis='NEGATIVE_Z', up_axis='Y')
        else:  # the Python importer of Blender < 3.2, same conversion
            bpy.ops.import_scene.obj(filepath=path, axis_forward='-Z', axis_up='Y')
    elif ext in (".gltf", ".glb"):
        numpy_bool_alias()
        bpy.ops.import_scene.gltf(filepath=path)  # glTF is y-up by definition; always converted
    else:
        raise SystemExit(f"blender_import.py: {path}: only .obj, .gltf and .glb meshes are imported")
    return [o for o in bpy.data.objects if o not in before]


def import_volume(path):
    """Adds the .vdb as a volume object placed in the mesh's frame; returns it."""
    name = os.path.splitext(os.path.basename(path))[0]
    volume = bpy.data.volumes.new(name)
    volume.filepath = path
    volume.grids.load()
    grids = volume.grids
    # density for fog volumes, else the first grid (surface for an --sdf level set)
    grid = grids.get("density") or (grids[grids.active_index] if len(grids) else None)
    if grid is None:
        raise SystemExit(f"blender_import.py: {path}: no grid Blender can read")
    # The index-to-object matrix of the grid (OpenVDB's transform): its scale is the voxel size.
    voxel = grid.matrix_object.to_scale()[0]
    obj = bpy.data.objects.new(name, volume)
    bpy.context.scene.collection.objects.link(obj)
    half = Matrix.Translation((-0.5 * voxel, -0.5 * voxel, -0.5 * voxel))  # 2. the half-voxel shift
    y_up_to_z_up = Matrix.Rotation(math.radians(90.0), 4, 'X')  # 1. what the importers apply to the mesh
    obj.matrix_world = y_up_to_z_up @ half
    return obj, voxel


def main():
    mesh_path, vdb_path, save = arguments()
    meshes = import_mesh(os.path.abspath(mesh_path))
    volume, voxel = import_volume(os.path.abspath(vdb_path))
    print(f"blender_import.py: {len(meshes)} mesh object(s) from {mesh_path}; volume '{volume.name}' "
          f"(voxel {voxel:g}) rotated +90 deg about X and moved -{0.5 * voxel:g} on each file axis")
    if save:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(save))


main()
