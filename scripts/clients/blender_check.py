"""Blender side of scripts/check_clients.sh: opens voxelize's .vdb bakes in Blender and measures them.

    blender -b --factory-startup --python scripts/clients/blender_check.py -- WORK_DIR

WORK_DIR holds the bakes and `voxelize info --json` digests that check_clients.sh wrote (names below). Each check
prints one line `ROW<TAB>client<TAB>file<TAB>what was checked<TAB>result<TAB>PASS|FAIL`; check_clients.sh makes the
table and the exit status from them. Written against Blender 3.4 (Debian 12's blender 3.4.1).

What is measured (README "Blender"):
- align: scripts/blender_import.py is run for real (runpy, with its own argv) on a mesh and its fog .vdb; then the
  world bounds of the imported mesh objects are compared with the world bounds of the volume, read through a Volume
  to Mesh modifier (grid density, threshold 0.5: the faces between occupied and empty voxel centres), for the
  volume matrix the script sets and for the uncorrected ones. With --render, the centre of a Cycles silhouette of the
  volume (orthographic, from +Z) is compared with the centre of the mesh's voxel box, which shows the half voxel.
- attr: a --attributes color bake: grid names and types, the README's Principled Volume set-up, a Cycles render.
- solid / sdf: a --fill solid fog volume and a --sdf level set through Volume to Mesh: closed, bounds, orientation.
"""
import json
import math
import os
import runpy
import sys

import bpy
import numpy as np
from mathutils import Matrix, Vector

HERE = os.path.dirname(os.path.abspath(__file__))
IMPORT_SCRIPT = os.path.join(os.path.dirname(HERE), "blender_import.py")
RENDER_SIZE = (160, 120)


def row(client, path, what, result, ok):
    """ok None: a figure reported for comparison, not checked."""
    verdict = "info" if ok is None else "PASS" if ok else "FAIL"
    print("ROW\t%s\t%s\t%s\t%s\t%s" % (client, os.path.basename(path), what, result, verdict), flush=True)


def fmt(v):
    return "(" + ", ".join("%+.2f" % x for x in v) + ")"


def import_with_script(mesh, vdb):
    """Empties the scene and runs blender_import.py exactly as `blender -b --python` would; returns (meshes, volume)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    saved = sys.argv
    sys.argv = [saved[0], "--python", IMPORT_SCRIPT, "--", mesh, vdb]
    try:
        runpy.run_path(IMPORT_SCRIPT, run_name="__main__")
    finally:
        sys.argv = saved
    meshes = [o for o in bpy.data.objects if o.type == 'MESH']
    volumes = [o for o in bpy.data.objects if o.type == 'VOLUME']
    return meshes, volumes[0]


def world_vertices(objects):
    dg = bpy.context.evaluated_depsgraph_get()
    parts = []
    for o in objects:
        ev = o.evaluated_get(dg)
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3, dtype=np.float64)
        me.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3)
        m = np.array(ev.matrix_world)
        parts.append(co @ m[:3, :3].T + m[:3, 3])
        ev.to_mesh_clear()
    return np.concatenate(parts)


def bounds(points):
    return points.min(axis=0), points.max(axis=0)


def voxel_size(volume):
    grids = volume.data.grids
    grids.load()
    return grids[0].matrix_object.to_scale()[0]


def volume_to_mesh(volume, grid, threshold, matrix=None):
    """The Volume to Mesh modifier (resolution 'GRID', adaptivity 0) on an empty mesh object with the given world
    matrix (identity by default); the modifier maps the volume object's space into its own object's. Returns
    (world vertices, faces as a list of vertex index tuples)."""
    bpy.context.view_layer.update()
    me = bpy.data.meshes.new("v2m")
    ob = bpy.data.objects.new("v2m", me)
    bpy.context.scene.collection.objects.link(ob)
    if matrix is not None:
        ob.matrix_world = matrix
    mod = ob.modifiers.new("v2m", 'VOLUME_TO_MESH')
    mod.object = volume
    mod.grid_name = grid
    mod.threshold = threshold
    mod.resolution_mode = 'GRID'
    mod.adaptivity = 0.0
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = ob.evaluated_get(dg)
    out = ev.to_mesh()
    co = np.empty(len(out.vertices) * 3, dtype=np.float64)
    out.vertices.foreach_get("co", co)
    faces = [tuple(p.vertices) for p in out.polygons]
    m = np.array(ob.matrix_world)
    co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    ev.to_mesh_clear()
    bpy.data.objects.remove(ob)
    bpy.data.meshes.remove(me)
    return co, faces


def closed_and_volume(verts, faces):
    """(edges used by other than exactly two faces, signed volume of the fan-triangulated faces)."""
    uses = {}
    vol = 0.0
    for f in faces:
        for a, b in zip(f, f[1:] + f[:1]):
            key = (a, b) if a < b else (b, a)
            uses[key] = uses.get(key, 0) + 1
        p0 = verts[f[0]]
        for i in range(1, len(f) - 1):
            vol += np.dot(p0, np.cross(verts[f[i]], verts[f[i + 1]])) / 6.0
    return sum(1 for n in uses.values() if n != 2), vol


def offsets(box, ref, voxel):
    """Per-axis offsets of box's min and max from ref's, in voxels."""
    return (box[0] - ref[0]) / voxel, (box[1] - ref[1]) / voxel


def setup_render(center, extent, top):
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = 8
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = RENDER_SIZE
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.render.image_settings.file_format = 'PNG'
    scene.render.image_settings.color_mode = 'RGBA'
    scene.view_settings.view_transform = 'Standard'  # PNG = sRGB of the linear render, no Filmic curve
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.color = (1.0, 1.0, 1.0)
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type = 'ORTHO'
    cam_data.ortho_scale = 1.2 * max(extent[0], extent[1] * RENDER_SIZE[0] / RENDER_SIZE[1])
    cam_data.clip_end = 1e4 * max(extent)
    cam = bpy.data.objects.new("cam", cam_data)
    cam.location = (center[0], center[1], top + max(extent))  # identity rotation: looking down -Z
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam_data.ortho_scale


def render_png(path):
    bpy.context.scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], dtype=np.float64).reshape(RENDER_SIZE[1], RENDER_SIZE[0], 4)[::-1]  # top row first
    bpy.data.images.remove(img)
    return px


def silhouette_center(px, center, scale):
    """World (x, y) centre of the bounding box of the pixels with alpha > 0.5 (pixel centres)."""
    rows, cols = np.nonzero(px[:, :, 3] > 0.5)
    w, h = RENDER_SIZE
    pix = scale / w
    x = center[0] + ((cols.min() + cols.max()) / 2 + 0.5 - w / 2) * pix
    y = center[1] + (h / 2 - (rows.min() + rows.max()) / 2 - 0.5) * pix
    return np.array([x, y]), pix


def opaque_volume_material(volume):
    mat = bpy.data.materials.new("opaque")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    pv = nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Density"].default_value = 1e4  # any occupied voxel stops the ray: the silhouette is the voxel set
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(pv.outputs["Volume"], out.inputs["Volume"])
    volume.data.materials.clear()
    volume.data.materials.append(mat)


def box_corners(lo, hi):
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def check_align(work, mesh, vdb, render):
    meshes, volume = import_with_script(mesh, vdb)
    s = voxel_size(volume)
    mesh_box = bounds(world_vertices(meshes))
    script_matrix = volume.matrix_world.copy()
    rot = Matrix.Rotation(math.radians(90.0), 4, 'X')
    variants = [("no correction", Matrix.Identity(4)), ("rotation only", rot), ("script (Rx90 T(-s/2))", script_matrix)]
    # The box Blender draws in the volume object's space: Volume to Mesh of the object at identity, where the
    # modifier's own +s/2 (added along its output object's axes) is the renderers' +s/2 (the Cycles rows below
    # confirm it). Each matrix then places that box in the world.
    volume.matrix_world = Matrix.Identity(4)
    drawn = bounds(volume_to_mesh(volume, "density", 0.5)[0])
    for name, m in variants:
        corners = box_corners(*drawn) @ np.array(m)[:3, :3].T + np.array(m)[:3, 3]
        lo, hi = offsets(bounds(corners), mesh_box, s)
        worst = max(np.abs(lo).max(), np.abs(hi).max())
        row("blender", vdb, "%s: drawn voxel box - mesh bounds (voxels)" % name,
            "min %s max %s, worst %.2f" % (fmt(lo), fmt(hi), worst), worst <= 1.0 if m is script_matrix else None)
    # What the Volume to Mesh modifier itself gives under the script's matrix: it adds its +s/2 along its own
    # object's axes, so on an object at identity it no longer cancels the script's -s/2 on Blender's Y (file z); on
    # an object rotated as the importers rotate the mesh it does, exactly.
    volume.matrix_world = script_matrix
    for where, m in (("identity", None), ("Rx90", rot)):
        lo, hi = offsets(bounds(volume_to_mesh(volume, "density", 0.5, m)[0]), mesh_box, s)
        worst = max(np.abs(lo).max(), np.abs(hi).max())
        row("blender", vdb, "script: Volume to Mesh on a mesh object at %s - mesh bounds (voxels)" % where,
            "min %s max %s, worst %.2f" % (fmt(lo), fmt(hi), worst), None if m is None else worst <= 1.0)
    if not render:
        return
    # The half voxel is a renderer's: Cycles' silhouette centre against the centre of the mesh's voxel box, whose
    # faces are the occupied voxels' faces: in file space origin + (bbox_min, bbox_max + 1) * s.
    info = json.load(open(os.path.join(work, os.path.basename(vdb) + ".json")))
    o = np.array(info["origin"], dtype=np.float64)
    lo = o + np.array(info["bbox"][0], dtype=np.float64) * s  # bbox: the first and last occupied voxel
    hi = o + (np.array(info["bbox"][1], dtype=np.float64) + 1.0) * s
    file_center = (lo + hi) / 2
    truth = np.array(rot @ Vector(file_center))  # the file's frame as Blender's importers place it
    for o_ in meshes:
        o_.hide_render = True
    opaque_volume_material(volume)
    extent = hi - lo
    scale = setup_render(truth, (extent[0], extent[2], extent[1]), truth[2] + extent[1])
    for name, m in variants[1:]:
        volume.matrix_world = m
        px = render_png(os.path.join(work, "render_%s_%s.png" % (os.path.basename(vdb), name.split()[0])))
        c, pix = silhouette_center(px, truth, scale)
        d = (c - truth[:2]) / s
        ok = np.abs(d).max() <= 0.25 if m is script_matrix else None
        row("blender", vdb, "%s: Cycles silhouette centre - voxel box centre, X Y (voxels; pixel %.2f voxel)"
            % (name, pix / s), fmt(d), ok)


def check_attr(work, mesh, vdb, png):
    meshes, volume = import_with_script(mesh, vdb)
    grids = volume.data.grids
    types = {g.name: g.data_type for g in grids}
    ok = types.get("density") == 'FLOAT' and types.get("color") == 'VECTOR_FLOAT'
    row("blender", vdb, "grids and types", " ".join("%s:%s" % kv for kv in sorted(types.items())), ok)
    # README "Attributes in the outputs", Blender: a Principled Volume, Density Attribute density, Color Attribute
    # color; the rest of the node's defaults.
    mat = bpy.data.materials.new("voxel colour")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    pv = nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Density Attribute"].default_value = "density"
    pv.inputs["Color Attribute"].default_value = "color"
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(pv.outputs["Volume"], out.inputs["Volume"])
    volume.data.materials.append(mat)
    for o in meshes:
        o.hide_render = True
    verts, _ = volume_to_mesh(volume, "density", 0.5)
    lo, hi = bounds(verts)
    setup_render((lo + hi) / 2, hi - lo, hi[2])
    # Density is per Blender unit: at the node's default 1 a surface bake (a shell one voxel thick) lets
    # exp(-s) of the light through, nearly all; 4 / s makes one voxel absorb 1 - exp(-4) = 98% (README). The node's
    # Color (default grey 0.5) multiplies the Color Attribute: white keeps the baked colour.
    px = render_png(png.replace(".png", "_density1.png"))
    alpha1 = float((px[:, :, 3] > 0.5).mean())
    pv.inputs["Density"].default_value = 4.0 / voxel_size(volume)
    px = render_png(png.replace(".png", "_grey.png"))
    grey = px[px[:, :, 3] > 0.5][:, :3].mean(axis=0)
    pv.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    px = render_png(png)
    row("blender", png, "coverage (alpha > 0.5) at Density 1 and at Density 4 / voxel",
        "%.1f%% and %.1f%% of the picture" % (100 * alpha1, 100 * float((px[:, :, 3] > 0.5).mean())), None)
    white = px[px[:, :, 3] > 0.5][:, :3].mean(axis=0)
    row("blender", png, "mean sRGB of the volume's pixels, node Color grey 0.5 (default) vs white",
        "%s vs %s" % (fmt(grey), fmt(white)), bool(np.all(white > grey)))
    fg = px[px[:, :, 3] > 0.5]
    srgb = fg[:, :3].mean(axis=0)
    lin = np.where(fg[:, :3] <= 0.04045, fg[:, :3] / 12.92, ((fg[:, :3] + 0.055) / 1.055) ** 2.4).mean(axis=0)
    info = json.load(open(os.path.join(work, os.path.basename(vdb) + ".json")))
    want = np.array(info["color"]["mean"], dtype=np.float64)
    chroma = (fg[:, :3].max(axis=1) - fg[:, :3].min(axis=1))
    coloured = float((chroma > 0.1).mean())
    norm = lambda c: c / c.sum()
    ok = len(fg) > 0 and coloured > 0.25 and np.abs(norm(lin) - norm(want)).max() < 0.05
    row("blender", png, "Cycles %dx%d, %d px: mean linear RGB (chromaticity) vs info color_mean (chromaticity)"
        % (RENDER_SIZE[0], RENDER_SIZE[1], len(fg)),
        "%s %s vs %s %s; %.0f%% px chroma>0.1" % (fmt(lin), fmt(norm(lin)), fmt(want), fmt(norm(want)),
                                                 100 * coloured), ok)
    if os.environ.get("CLIENTS_DOCS_PNG"):
        render_docs_picture(volume, os.environ["CLIENTS_DOCS_PNG"])


def render_docs_picture(volume, path):
    """The README's picture (CLIENTS_DOCS_PNG): the coloured volume of check_attr from an oblique camera, lit by a
    sun, 320 x 240, 32 samples."""
    scene = bpy.context.scene
    verts, _ = volume_to_mesh(volume, "density", 0.5)
    lo, hi = bounds(verts)
    center = Vector((lo + hi) / 2)
    cam = scene.camera
    cam.data.type = 'PERSP'
    cam.data.lens = 50
    cam.location = center + Vector((1.6, -2.2, 1.5)) * float(max(hi - lo))
    cam.rotation_euler = (center - cam.location).to_track_quat('-Z', 'Y').to_euler()
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(40), math.radians(10), math.radians(30))
    scene.collection.objects.link(sun)
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    scene.cycles.samples = 32
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)


def check_closed(mesh, vdb, grid, threshold, label, grow=None):
    meshes, volume = import_with_script(mesh, vdb)
    s = voxel_size(volume)
    names = [g.name for g in volume.data.grids]
    row("blender", vdb, "grids", " ".join(names), grid in names)
    mesh_box = bounds(world_vertices(meshes))
    # The modifier on a mesh object rotated as the importers rotate the mesh (README "Blender"), the volume as
    # blender_import.py placed it.
    verts, faces = volume_to_mesh(volume, grid, threshold, Matrix.Rotation(math.radians(90.0), 4, 'X'))
    if len(faces) == 0:
        row("blender", vdb, "Volume to Mesh %s threshold %g" % (grid, threshold), "no faces", False)
        return
    open_edges, vol = closed_and_volume(verts, faces)
    row("blender", vdb, "%s: Volume to Mesh %s threshold %g: faces, open edges, signed volume (voxels^3)"
        % (label, grid, threshold), "%d, %d, %+.0f" % (len(faces), open_edges, vol / s ** 3),
        open_edges == 0 and vol > 0)
    lo, hi = offsets(bounds(verts), mesh_box, s)
    worst = max(np.abs(lo).max(), np.abs(hi).max())
    row("blender", vdb, "%s: Volume to Mesh bounds - mesh bounds (voxels)" % label,
        "min %s max %s, worst %.2f" % (fmt(lo), fmt(hi), worst), worst <= 1.0)
    if grow is not None:
        # Which side of the threshold is inside: a level set's values are distances, negative inside, so a
        # threshold of +1 voxel (world units) should give the surface one voxel further out.
        big_verts, big_faces = volume_to_mesh(volume, grid, grow * s, Matrix.Rotation(math.radians(90.0), 4, 'X'))
        big_open, big_vol = closed_and_volume(big_verts, big_faces)
        row("blender", vdb, "%s: Volume to Mesh threshold %+g voxel (%+.4g): open edges, signed volume (voxels^3)"
            % (label, grow, grow * s), "%d, %+.0f (threshold 0: %+.0f)" % (big_open, big_vol / s ** 3, vol / s ** 3),
            big_open == 0 and big_vol > vol)


def main():
    work = sys.argv[sys.argv.index("--") + 1]
    p = lambda name: os.path.join(work, name)
    check_align(work, p("torus_knot.obj"), p("torus_knot.vdb"), render=True)
    check_align(work, p("2CylinderEngine.glb"), p("engine.vdb"), render=False)
    check_attr(work, p("BoxTextured.glb"), p("box_color.vdb"), p("box_color_cycles.png"))
    check_closed(p("torus_knot.obj"), p("torus_solid.vdb"), "density", 0.5, "--fill solid")
    check_closed(p("torus_knot.obj"), p("torus_sdf.vdb"), "surface", 0.0, "--sdf 3", grow=1.0)


main()
