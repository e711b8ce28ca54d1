"""Driver of scripts/bench.sh: runs voxelize and its peers, prints one Markdown table.

Every figure is the median of --reps runs; peak RSS is the child's ru_maxrss. Ratios are peer time over
our time for the voxelization stage (GPU timestamps where the device has them), so > 1 means we are faster.
"""
import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import re
import shutil
import tempfile
import time


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[:300]}")
    return p.stdout


def run_rss(cmd):
    """Peak RSS of exactly this command, via a fresh python child that waits for it."""
    code = ("import resource,subprocess,sys;"
            "p=subprocess.run(sys.argv[1:],stdout=subprocess.PIPE,stderr=subprocess.PIPE,text=True);"
            "sys.stdout.write(p.stdout);sys.stderr.write(p.stderr);"
            "print('\\nRSS_KIB',resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss);sys.exit(p.returncode)")
    p = subprocess.run([sys.executable, "-c", code] + cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[:300]}")
    out, _, rss = p.stdout.rpartition("RSS_KIB")
    return out, int(rss.strip()) / 1024.0


def write_obj(path, verts, tris):
    with open(path, "w") as f:
        f.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts))
        f.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in tris))


def gen_sphere(path, target_tris):
    rings = int(math.sqrt(target_tris / 4))
    seg = 2 * rings
    verts = [(math.sin(math.pi * i / rings) * math.cos(2 * math.pi * j / seg),
              math.sin(math.pi * i / rings) * math.sin(2 * math.pi * j / seg),
              math.cos(math.pi * i / rings)) for i in range(rings + 1) for j in range(seg)]
    tris = []
    for i in range(rings):
        for j in range(seg):
            a, b = i * seg + j, i * seg + (j + 1) % seg
            tris += [(a, a + seg, b), (b, a + seg, b + seg)]
    write_obj(path, verts, tris)
    return len(tris)


def gen_huge(path):
    # Four triangles spanning the whole box diagonally, plus a tiny one to pin the bounds.
    verts = [(0, 0, 0), (1, 0.1, 1), (0.1, 1, 0.9), (1, 1, 0), (0, 1, 1), (1, 0, 0.2)]
    tris = [(0, 1, 2), (0, 3, 4), (1, 3, 5), (2, 4, 5)]
    write_obj(path, verts, tris)
    return len(tris)


def write_png(path, width, height, row):
    """An 8-bit RGBA PNG; row(y) gives the bytes of row y (width * 4)."""
    import struct
    import zlib

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    raw = b"".join(b"\0" + row(y) for y in range(height))
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def gen_textured(path, target_tris, tex):
    """A UV sphere as .gltf + .bin + a tex x tex PNG (a coloured checker, 64 cells a side): the textured mesh of
    the attribute benchmark (issue 9: >= 100k triangles, a >= 2048^2 texture)."""
    import array
    import struct
    rings = max(2, int(math.sqrt(target_tris / 4)))
    seg = 2 * rings
    pos, uv, idx = array.array("f"), array.array("f"), array.array("I")
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(seg + 1):  # a seam column of its own, so u runs 0..1
            ph = 2 * math.pi * j / seg
            pos.extend((math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)))
            uv.extend((j / seg, i / rings))
    for i in range(rings):
        for j in range(seg):
            a, b = i * (seg + 1) + j, i * (seg + 1) + j + 1
            idx.extend((a, a + seg + 1, b, b, a + seg + 1, b + seg + 1))
    base = os.path.splitext(path)[0]
    cell = tex // 64
    palette = [bytes((40 + (c * 53) % 200, 40 + (c * 97) % 200, 40 + (c * 31) % 200, 255)) for c in range(4096)]
    write_png(base + ".png", tex, tex, lambda y: b"".join(palette[(y // cell) * 64 + x] * cell for x in range(64)))
    blob = pos.tobytes() + uv.tobytes() + idx.tobytes()
    with open(base + ".bin", "wb") as f:
        f.write(blob)
    n = len(pos) // 3
    views = [(0, len(pos) * 4), (len(pos) * 4, len(uv) * 4), ((len(pos) + len(uv)) * 4, len(idx) * 4)]
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "textures": [{"source": 0, "sampler": 0}], "samplers": [{}],
        "images": [{"uri": os.path.basename(base) + ".png"}],
        "buffers": [{"uri": os.path.basename(base) + ".bin", "byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": l} for o, l in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": [-1, -1, -1], "max": [1, 1, 1]},
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": len(idx), "type": "SCALAR"}],
    }
    with open(path, "w") as f:
        json.dump(doc, f)
    return len(idx) // 3


def attribute_section(a, tmp):
    """Cost of --attributes color over the occupancy-only bake of the same mesh, both as whole processes
    (alternated, medians), on a generated textured glTF; the bound of issue 9 is 2x."""
    mesh = os.path.join(tmp, "textured-sphere.gltf")
    tris = gen_textured(mesh, a.attr_tris, a.attr_texture)
    print(f"\nAttributes (textured sphere: {tris} triangles, {a.attr_texture}^2 texture; medians of --reps):\n")
    cols = ["N", "mode", "occupancy ms", "--attributes color ms", "ratio", "attributes stage ms", "on"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    out = os.path.join(tmp, "attr.vdb")
    # The GPU mode twice: --attributes-on auto (the attribute pass on a GPU, the CPU rule on lavapipe) and cpu.
    variants = [("reference", ["--reference"], []), ("auto", [], []), ("auto, on cpu", [], ["--attributes-on", "cpu"])]
    for n in a.attr_res.split():
        for label, mode, extra in variants:
            plain, colour, stage, where = [], [], [], ""
            for _ in range(a.reps):
                plain.append(wall_ms([a.bin, mesh, "-r", n, "-q", "-o", out] + mode)[0])
                ms, text = wall_ms([a.bin, mesh, "-r", n, "-q", "-o", out, "--attributes", "color", "--stats",
                                    "json"] + mode + extra)
                colour.append(ms)
                j = json.loads(text[text.index("{"):])
                stage.append(j["ms"].get("attributes", float("nan")))
                where = j.get("attributes_on", "")
            med = statistics.median
            cells = [n, label, f"{med(plain):.0f}", f"{med(colour):.0f}",
                     f"{med(colour) / med(plain):.2f}", f"{med(stage):.0f}", where]
            print("| " + " | ".join(cells) + " |", flush=True)


def solid_section(a, meshes):
    """--fill solid against the surface bake of the same mesh and mode (bound of issue 10: 1.5x), and --sdf HW
    against OpenVDB's meshToLevelSet (vdb_sdf, same grid and half width; bound: 10x faster on the same CPU), as
    whole processes alternated rep by rep, with the stages the run reports; medians."""
    med = statistics.median
    for mesh in meshes:
        name = os.path.basename(mesh)
        print(f"\nSolid fill ({name}; medians of {a.reps}):\n")
        # "fill ms": what the fill adds after the surface (waiting for the inside, the union); "inside ms": the inside
        # rule's own time, overlapped with the surface bake (bake.cpp InteriorTask).
        cols = ["N", "mode", "surface ms", "solid ms", "ratio", "fill ms", "inside ms", "solid write ms", "occupied",
                "on"]
        print("| " + " | ".join(cols) + " |")
        print("|" + "---|" * len(cols))
        out = os.path.join(tempfile.gettempdir(), f"voxbench-solid-{os.getpid()}.vdb")
        for n in a.solid_res.split():
            for mode in (["--reference"], []):
                surf, solid, stage, inside, writes, occ, where = [], [], [], [], [], 0, ""
                for _ in range(a.reps):
                    surf.append(wall_ms([a.bin, mesh, "-r", n, "-q", "-o", out] + mode)[0])
                    ms, text = wall_ms([a.bin, mesh, "-r", n, "-q", "-o", out, "--fill", "solid", "--stats", "json"]
                                       + mode)
                    solid.append(ms)
                    j = json.loads(text[text.index("{"):])
                    stage.append(j["ms"].get("fill", float("nan")))
                    inside.append(j["ms"].get("fill_inside", float("nan")))
                    writes.append(j["ms"].get("write", float("nan")))
                    occ, where = j["occupied"], j.get("fill_on", "")
                cells = [n, "reference" if mode else "auto", f"{med(surf):.0f}", f"{med(solid):.0f}",
                         f"{med(solid) / med(surf):.2f}", f"{med(stage):.0f}", f"{med(inside):.0f}",
                         f"{med(writes):.0f}", str(occ), where]
                print("| " + " | ".join(cells) + " |", flush=True)
        if a.no_sdf:
            continue
        print(f"\nSigned distance, half width {a.sdf_width} ({name}; medians of {a.reps}):\n")
        # Two ratios: meshToLevelSet's call against our sdf stage, and the peer's whole process (loading the mesh and
        # the call; it writes nothing) against ours (loading, the field, writing the .vdb).
        # Each size with --sdf-on cpu (the default) and, on a GPU, --sdf-on gpu (the GPU distance pass; lavapipe runs
        # it far slower than the CPU code on the same cores). The stage excludes the wait for the device ("startup").
        cols = ["N", "--sdf-on", "sdf on", "--sdf process ms", "sdf stage ms", "startup wait ms", "band voxels",
                "meshToLevelSet ms", "peer process ms", "its active", "OpenVDB / ours (stage)",
                "OpenVDB / ours (process)"]
        print("| " + " | ".join(cols) + " |")
        print("|" + "---|" * len(cols))
        for n in a.solid_res.split():
            rows = {on: ([], [], [], 0, "") for on in (("cpu",) if a.cpu_device else ("cpu", "gpu"))}
            peer, peerProc, active = [], [], 0
            for _ in range(a.reps):
                for on, (proc, stage, wait, _, _) in list(rows.items()):
                    ms, text = wall_ms([a.bin, mesh, "-r", n, "-q", "-o", out, "--sdf", a.sdf_width, "--sdf-on", on,
                                        "--stats", "json"])
                    proc.append(ms)
                    j = json.loads(text[text.index("{"):])
                    stage.append(j["ms"]["sdf"])
                    wait.append(j["ms"].get("startup", 0.0))
                    rows[on] = (proc, stage, wait, j["sdf"]["active"], j.get("sdf_on", ""))
                if a.sdf_peer:
                    pms, ptext = wall_ms([a.sdf_peer, mesh, "-r", n, a.sdf_width])
                    pj = json.loads(ptext[ptext.index("{"):])
                    peer.append(pj["ms"])
                    peerProc.append(pms)
                    active = pj["active"]
            for on, (proc, stage, wait, band, where) in rows.items():
                cells = [n, on, where, f"{med(proc):.0f}", f"{med(stage):.0f}", f"{med(wait):.0f}", str(band),
                         f"{med(peer):.0f}" if peer else "-", f"{med(peerProc):.0f}" if peer else "-",
                         str(active) if peer else "-", f"{med(peer) / med(stage):.2f}" if peer else "-",
                         f"{med(peerProc) / med(proc):.2f}" if peer else "-"]
                print("| " + " | ".join(cells) + " |", flush=True)
        os.remove(out) if os.path.exists(out) else None


def wall_ms(cmd, cwd=None):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=cwd)
    ms = (time.perf_counter() - t0) * 1e3
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stdout.strip()[:300]}")
    return ms, p.stdout


# Stages between the mesh in memory and the voxels on the host (start-up only as far as it holds up the run).
T2V_STAGES = ("setup", "startup", "bin", "upload", "voxelize", "readback")


def load_section(a, meshes):
    """OBJ load time alone (issue 12): io/obj_parser.cpp against the tinyobjloader path it replaced, alternately in
    one process (scripts/peers/obj_load), pinned to one core."""
    objs = [m for m in meshes if m.lower().endswith(".obj") and not m.endswith("huge-triangles.obj")]
    pin = ["taskset", "-c", "0"] if shutil.which("taskset") else []
    out = run(pin + [a.load_peer, "--reps", str(a.reps)] + objs)
    rows = {}
    for line in out.splitlines():
        parser, size, tris, cpu, wall, path = line.split(" ", 5)
        rows.setdefault(path, {})[parser] = (int(size), int(tris), float(cpu), float(wall))
    print("OBJ load, one core: loadMesh (read, parse, check, triangulate), median of %d; CPU time of the loading "
          "thread (wall time in brackets)\n" % a.reps)
    cols = ["mesh", "MB", "triangles", "parser ms", "parser MB/s", "tinyobjloader ms", "tinyobjloader MB/s",
            "speed-up"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for path, r in rows.items():
        size, tris, ours, ours_wall = r["parser"]
        theirs, theirs_wall = r["tinyobjloader"][2:]
        mb = size / 1e6
        print(f"| {os.path.basename(path)} | {mb:.1f} | {tris} | {ours:.1f} ({ours_wall:.0f}) | {mb / ours * 1e3:.0f} | "
              f"{theirs:.1f} ({theirs_wall:.0f}) | {mb / theirs * 1e3:.0f} | {theirs / ours:.1f}x |")


def process_section(a, meshes, tmp):
    """Whole processes, timed from outside and alternated rep by rep: ours, the --baseline build if given, and
    cuda_voxelizer (its README: -s N along the longest axis, a copy of the mesh in a scratch folder), on its CPU
    path, or its CUDA path with --cuda-gpu."""
    peer = a.cuda_voxelizer if a.cuda_voxelizer and os.path.exists(a.cuda_voxelizer) else None
    peer_args = [] if a.cuda_gpu else ["-cpu"]
    peer_loop = r"Voxelization GPU time: ([0-9.]+) ms" if a.cuda_gpu else r"CPU voxelization time: ([0-9.]+) ms"
    cols = ["mesh", "N", "ours ms"]
    if a.baseline:
        cols += ["baseline ms", "ours/baseline"]
    if peer:
        cols += ["cuda_voxelizer" + (" (CUDA)" if a.cuda_gpu else " -cpu") + " ms", "ours/theirs"]
    cols += ["ours triangles-to-voxels ms"]
    if peer:
        cols += ["their voxelization loop ms", "ours/theirs (loop)"]
    print("\nWhole process (medians of --reps, contenders alternated; ratios < 1 mean ours is faster):\n")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    out = os.path.join(tmp, "process.vdb")
    for mesh in meshes:
        scratch = os.path.join(tmp, "cv")
        os.makedirs(scratch, exist_ok=True)
        copy = os.path.join(scratch, os.path.basename(mesh))
        shutil.copyfile(mesh, copy)
        for n in a.res.split():
            ours, base, theirs, t2v, loop = [], [], [], [], []
            for _ in range(a.reps):
                ms, text = wall_ms([a.bin, mesh, "-r", n, "-q", "-o", out, "--stats", "json"])
                ours.append(ms)
                stages = json.loads(text[text.index("{"):])["ms"]
                t2v.append(sum(stages.get(k, 0.0) for k in T2V_STAGES))
                if a.baseline:
                    base.append(wall_ms([a.baseline, mesh, "-r", n, "-q", "-o", out])[0])
                if peer:
                    ms, text = wall_ms([peer, "-f", copy, "-s", n, "-o", "morton"] + peer_args)
                    theirs.append(ms)
                    m = re.search(peer_loop, text)
                    loop.append(float(m.group(1)) if m else float("nan"))
            med = statistics.median
            cells = [os.path.basename(mesh), n, f"{med(ours):.0f}"]
            if a.baseline:
                cells += [f"{med(base):.0f}", f"{med(ours) / med(base):.2f}"]
            if peer:
                cells += [f"{med(theirs):.0f}", f"{med(ours) / med(theirs):.2f}"]
            cells += [f"{med(t2v):.0f}"]
            if peer:
                cells += [f"{med(loop):.0f}", f"{med(t2v) / med(loop):.2f}"]
            print("| " + " | ".join(cells) + " |", flush=True)
        shutil.rmtree(scratch, ignore_errors=True)
    print("\ntriangles-to-voxels = " + " + ".join(T2V_STAGES) + " from --stats json (the mesh in memory to the "
          "voxels on the host); their loop = cuda_voxelizer's own '[Perf] " +
          ("Voxelization GPU time" if a.cuda_gpu else "CPU voxelization time") + "'.")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--peer", required=True)
    ap.add_argument("--res", default="256 512 1024")
    ap.add_argument("--modes", default="auto")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--process", action="store_true", help="only the whole-process section")
    ap.add_argument("--no-process", action="store_true", help="only the stage table")
    ap.add_argument("--baseline", help="another voxelize build, timed as a process beside ours")
    ap.add_argument("--cuda-gpu", action="store_true", help="cuda_voxelizer's CUDA path instead of -cpu")
    ap.add_argument("--cuda-voxelizer", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                                                              "shared", "peers", "cuda_voxelizer", "cuda_voxelizer"))
    ap.add_argument("--attributes", action="store_true", help="only the attribute section (issue 9)")
    ap.add_argument("--attr-res", default="512 1024", help="resolutions of the attribute section")
    ap.add_argument("--attr-tris", type=int, default=102400, help="triangles of the textured sphere")
    ap.add_argument("--attr-texture", type=int, default=2048, help="its texture's side in texels")
    ap.add_argument("--solid", action="store_true", help="only the --fill solid and --sdf section (issue 10)")
    ap.add_argument("--solid-res", default="256 512 1024", help="resolutions of the solid section")
    ap.add_argument("--sdf-width", default="3", help="--sdf half width (voxels) of the solid section")
    ap.add_argument("--no-sdf", action="store_true", help="the solid section without its --sdf table")
    ap.add_argument("--sdf-peer", help="the meshToLevelSet peer (scripts/peers/vdb_sdf)")
    ap.add_argument("--load", action="store_true", help="only the OBJ load section (issue 12)")
    ap.add_argument("--load-peer", help="the OBJ load bench (scripts/peers/obj_load)")
    ap.add_argument("meshes", nargs="*")
    a = ap.parse_args()

    tmp = tempfile.mkdtemp(prefix="voxbench.")
    meshes = []
    for m in a.meshes:  # "@sphere-1m" and "@huge" name the generated meshes
        if m == "@sphere-1m":
            m = os.path.join(tmp, "sphere-1m.obj")
            gen_sphere(m, 1_000_000)
        elif m == "@huge":
            m = os.path.join(tmp, "huge-triangles.obj")
            gen_huge(m)
        meshes.append(m)
    if not meshes:
        bunny = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "testdata", "stanford-bunny.obj")
        if os.path.exists(bunny):
            meshes.append(os.path.normpath(bunny))
        sphere = os.path.join(tmp, "sphere-1m.obj")
        gen_sphere(sphere, 1_000_000)
        meshes.append(sphere)
        huge = os.path.join(tmp, "huge-triangles.obj")
        gen_huge(huge)
        meshes.append(huge)
        engine = "/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"
        if os.path.exists(engine):
            meshes.append(engine)

    if a.load:
        load_section(a, [m for m in meshes if m.lower().endswith(".obj")])
        return
    dev = subprocess.run([a.bin, "--list-devices"], stdout=subprocess.PIPE, text=True).stdout.splitlines()
    print(f"device: {dev[0] if dev else 'none'}; cores: {os.cpu_count()}; reps: {a.reps} (median)\n")
    if a.attributes:
        attribute_section(a, tmp)
        return
    if a.solid:
        a.cpu_device = bool(dev) and "(cpu," in dev[0]
        solid_section(a, [m for m in meshes if m.endswith("stanford-bunny.obj")] or meshes[:1])
        return
    if not a.no_process:
        process_section(a, meshes, tmp)
    if a.process:
        return
    print()
    cols = ["mesh", "tris", "N", "mode", "occupied", "startup", "load", "upload", "voxelize", "readback", "write",
            "total", "Mvox/s", "Mtri/s", "RSS MiB", "reference", "ref/ours", "vdb udf", "udf/ours"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    out = os.path.join(tmp, "out.vdb")
    for mesh in meshes:
        for n in a.res.split():
            ref_ms = udf_ms = None
            if not a.no_peers:
                ref = []
                for _ in range(a.reps):
                    s = run([a.bin, mesh, "-r", n, "--reference", "-q", "-o", out, "--stats", "json"])
                    ref.append(json.loads(s)["ms"]["voxelize"])
                ref_ms = statistics.median(ref)
                udf = []
                for _ in range(a.reps):
                    s = run([a.peer, mesh, "-r", n])
                    udf.append(json.loads(s)["ms"])
                udf_ms = statistics.median(udf)
            for mode in a.modes.split():
                rows = []
                for _ in range(a.reps):
                    s, rss = run_rss([a.bin, mesh, "-r", n, "--conservative", mode, "-q", "-o", out, "--stats", "json"])
                    j = json.loads(s)
                    j["rss"] = rss
                    rows.append(j)
                med = lambda k: statistics.median(r["ms"].get(k, 0.0) for r in rows)
                j = rows[0]
                vox = med("gpu") or med("voxelize")
                occ, tris = j["occupied"], j["triangles_read"]
                cells = [os.path.basename(mesh), str(tris), n, j["mode"], str(occ),
                         f"{med('startup'):.0f}", f"{med('load'):.0f}", f"{med('upload'):.1f}", f"{vox:.1f}",
                         f"{med('readback'):.1f}", f"{med('write'):.0f}", f"{med('total'):.0f}",
                         f"{occ / vox / 1e3:.1f}", f"{tris / vox / 1e3:.2f}",
                         f"{statistics.median(r['rss'] for r in rows):.0f}",
                         f"{ref_ms:.1f}" if ref_ms else "", f"{ref_ms / vox:.2f}" if ref_ms else "",
                         f"{udf_ms:.0f}" if udf_ms else "", f"{udf_ms / vox:.1f}" if udf_ms else ""]
                print("| " + " | ".join(cells) + " |", flush=True)
    print("\nms per stage; voxelize = GPU timestamps of the tile passes (host wall time for --reference);"
          " total = whole process as measured inside it (start-up included).")


if __name__ == "__main__":
    main()
