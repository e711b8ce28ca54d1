"""scripts/bench.sh --batch: 'voxelize batch' against a shell loop of single runs over the same manifest.

    bench.sh --batch [--assets 200] [--long 10000] [--jobs N] [MESH...]

The manifest cycles through the bundled example, generated meshes, assimp-testmodels files, the bunny (from
../shared/testdata when present) and any MESH given, at resolutions 32..256. Both runs are timed in this one bench
run, each under /usr/bin/time -v (wall clock, peak RSS of the process or of the loop's largest child), and their
outputs are compared byte for byte. "work" is each asset's own stages (load, setup, bin, upload, voxelize, readback,
attributes, write: from the batch's report and the loop's --stats json); "overhead" is what the wall clock adds per
asset beyond that (process and device start-up, pipelines, waiting). Then --long: a manifest of N tiny assets and one
of N/10, to show peak RSS flat in the manifest's length.
"""
import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench  # noqa: E402  (its mesh generators)

WORK_STAGES = ("load", "setup", "bin", "upload", "voxelize", "readback", "attributes", "write")
RESOLUTIONS = (32, 64, 96, 128, 192, 256)


def timed(cmd, **kw):
    """Runs cmd under /usr/bin/time -v; returns (wall s, peak RSS MiB, returncode)."""
    p = subprocess.run(["/usr/bin/time", "-v"] + cmd, stderr=subprocess.PIPE, text=True, **kw)
    wall = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", p.stderr)
    h, m, s = wall.groups()
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1))
    return int(h or 0) * 3600 + int(m) * 60 + float(s), rss / 1024.0, p.returncode


def sources(tmp, extra):
    repo = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    out = [os.path.join(repo, "examples", "torus_knot.obj")]
    sphere = os.path.join(tmp, "sphere-20k.obj")
    bench.gen_sphere(sphere, 20000)
    huge = os.path.join(tmp, "huge.obj")
    bench.gen_huge(huge)
    out += [sphere, huge]
    assimp = "/usr/share/assimp/models"
    for rel in ("OBJ/spider.obj", "OBJ/WusonOBJ.obj", "OBJ/box.obj", "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb",
                "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"):
        if os.path.exists(os.path.join(assimp, rel)):
            out.append(os.path.join(assimp, rel))
    bunny = os.path.join(repo, "..", "shared", "testdata", "stanford-bunny.obj")
    if os.path.exists(bunny):
        out.append(os.path.abspath(bunny))
    return out + extra


def digest_dir(d):
    return {n: hashlib.sha256(open(os.path.join(d, n), "rb").read()).hexdigest() for n in sorted(os.listdir(d))}


def work_ms(ms):
    return sum(v for k, v in ms.items() if k in WORK_STAGES)


def row(name, n, wall, work, rss):
    per = 1e3 * wall / n
    cells = (name, n, wall, n / wall, per, work, per - work, rss)
    return "| %s | %d | %.2f | %.1f | %.1f | %.1f | %.1f | %.0f |" % cells


def compare(args, tmp):
    meshes = sources(tmp, args.meshes)
    assets = [(meshes[i % len(meshes)], RESOLUTIONS[(i // len(meshes)) % len(RESOLUTIONS)]) for i in range(args.assets)]
    for d in ("batch", "loop", "stats"):
        os.makedirs(os.path.join(tmp, d))
    manifest = os.path.join(tmp, "m.jsonl")
    with open(manifest, "w") as f, open(os.path.join(tmp, "loop.sh"), "w") as loop:
        for i, (mesh, res) in enumerate(assets):
            f.write(json.dumps({"input": mesh, "output": os.path.join(tmp, "batch", "a%d.vdb" % i),
                                "resolution": res}) + "\n")
            out = os.path.join(tmp, "loop", "a%d.vdb" % i)
            stats = os.path.join(tmp, "stats", "%d.json" % i)
            loop.write("%s %s -r %d -q -o %s --stats json > %s\n" % (args.bin, mesh, res, out, stats))
    report = os.path.join(tmp, "report.jsonl")
    jobs = ["--jobs", str(args.jobs)] if args.jobs else []
    loop_wall, loop_rss, rc = timed(["bash", os.path.join(tmp, "loop.sh")])
    if rc:
        sys.exit("the loop failed")
    batch_wall, batch_rss, rc = timed([args.bin, "batch", manifest, "-q", "--report", report] + jobs)
    if rc:
        sys.exit("the batch failed (%d); see %s" % (rc, report))
    lines = [json.loads(l) for l in open(report)]
    summary = lines[-1]["summary"]
    batch_work = sum(work_ms(a["ms"]) for a in lines[:-1]) / len(assets)
    loop_work = sum(work_ms(json.load(open(os.path.join(tmp, "stats", "%d.json" % i)))["ms"])
                    for i in range(len(assets))) / len(assets)
    same = digest_dir(os.path.join(tmp, "batch")) == digest_dir(os.path.join(tmp, "loop"))
    print("%d assets: %d meshes x resolutions %s; %d cores; batch max_in_flight %d of queue depth %d, %d pipeline "
          "set(s) built" % (len(assets), len(meshes), " ".join(map(str, RESOLUTIONS)), os.cpu_count(),
                            summary["max_in_flight"], summary["queue_depth"], summary["pipeline_builds"]))
    print()
    print("| run | assets | wall s | assets/s | wall ms/asset | work ms/asset | overhead ms/asset | peak RSS MiB |")
    print("|---|---|---|---|---|---|---|---|")
    print(row("loop of single runs", len(assets), loop_wall, loop_work, loop_rss))
    print(row("voxelize batch", len(assets), batch_wall, batch_work, batch_rss))
    print()
    print("batch is %.2fx faster than the loop; outputs byte-identical: %s" % (loop_wall / batch_wall,
                                                                              "yes" if same else "NO"))
    return same


def long_manifest(args, tmp):
    box = os.path.join(tmp, "box.obj")
    bench.write_obj(box, [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)])
    os.makedirs(os.path.join(tmp, "long"))
    print()
    print("| manifest lines | wall s | assets/s | peak RSS MiB | max in flight |")
    print("|---|---|---|---|---|")
    for n in (args.long // 10, args.long):
        manifest = os.path.join(tmp, "long%d.jsonl" % n)
        with open(manifest, "w") as f:
            for i in range(n):
                f.write(json.dumps({"input": box, "output": os.path.join(tmp, "long", "o%d.ply" % (i % 16)),
                                    "resolution": 8}) + "\n")
        report = os.path.join(tmp, "long%d.report.jsonl" % n)
        wall, rss, rc = timed([args.bin, "batch", manifest, "-q", "--report", report])
        summary = json.loads(open(report).readlines()[-1])["summary"]
        if rc or summary["ok"] != n:
            sys.exit("the long batch failed: %s" % summary)
        print("| %d | %.1f | %.0f | %.0f | %d |" % (n, wall, n / wall, rss, summary["max_in_flight"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--assets", type=int, default=200)
    ap.add_argument("--long", type=int, default=10000, help="lines of the flat-memory manifest (0: skip)")
    ap.add_argument("--jobs", type=int, default=0)
    ap.add_argument("meshes", nargs="*")
    args = ap.parse_args()
    args.bin = os.path.abspath(args.bin)
    tmp = tempfile.mkdtemp(prefix="vox-bench-batch-")
    try:
        same = compare(args, tmp)
        if args.long:
            long_manifest(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
