#!/usr/bin/env python3
"""ctest: scripts/voxelize_dask.py on a LocalCluster of 2 workers, a small manifest with one bad asset, and one
worker killed while it runs a shard. Every asset is reported exactly once, the bad one failed with its exit code
(2, missing input), the others made; the killed worker's shard was run again.

    dask_driver_test.py VOXELIZE SCRIPTS_DIR WORK_DIR
"""
import json
import os
import shutil
import signal
import sys
import threading
import time

import distributed

def torus_obj(path, segments=48):
    import math
    with open(path, "w") as f:
        for i in range(segments):
            for j in range(segments):
                u, v = 2 * math.pi * i / segments, 2 * math.pi * j / segments
                r = 2 + 0.6 * math.cos(v)
                f.write("v %.6f %.6f %.6f\n" % (r * math.cos(u), r * math.sin(u), 0.6 * math.sin(v)))
        for i in range(segments):
            for j in range(segments):
                a = i * segments + j + 1
                b = ((i + 1) % segments) * segments + j + 1
                c = ((i + 1) % segments) * segments + (j + 1) % segments + 1
                d = i * segments + (j + 1) % segments + 1
                f.write("f %d %d %d\nf %d %d %d\n" % (a, b, c, a, c, d))


def kill_a_busy_worker(client, report, killed):
    """Once a shard has reported its first asset, SIGKILLs the process of a worker running a shard."""
    pids = client.run(os.getpid)
    deadline = time.time() + 60
    while time.time() < deadline and not killed:
        shards = report + ".shards"
        shard_reports = [os.path.join(shards, n) for n in os.listdir(shards)] if os.path.isdir(shards) else []
        if any(os.path.getsize(p) > 0 for p in shard_reports):
            busy = [w for w, keys in client.processing().items() if keys and w in pids]
            if busy:
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])
        time.sleep(0.01)


def main():
    voxelize, scripts, work = sys.argv[1:4]
    sys.path.insert(0, scripts)
    import voxelize_dask

    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(os.path.join(work, "out"))
    mesh = os.path.join(work, "torus.obj")
    torus_obj(mesh)
    kAssets, kBad = 16, 5
    with open(os.path.join(work, "m.jsonl"), "w") as f:
        for i in range(kAssets):
            src = os.path.join(work, "missing.obj") if i == kBad else mesh
            f.write(json.dumps({"input": src, "output": os.path.join(work, "out", "a%d.vdb" % i),
                                "resolution": 96 + 8 * (i % 3)}) + "\n")
    report = os.path.join(work, "report.jsonl")
    killed = []

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        killer = threading.Thread(target=kill_a_busy_worker, args=(client, report, killed))
        killer.start()
        argv = [os.path.join(work, "m.jsonl"), "--report", report, "--bin", voxelize, "--shards", "2",
                "--", "--jobs", "1"]
        code = voxelize_dask.main(argv, client=client)
        killer.join()

    lines = [json.loads(line) for line in open(report)]
    assets, summary = lines[:-1], lines[-1]["summary"]
    print("summary:", summary, "killed:", killed)
    fails = []
    if code != 6:
        fails.append("driver exit code %d, expected 6 (one asset failed)" % code)
    if sorted(a["index"] for a in assets) != list(range(kAssets)):
        fails.append("indices reported: %s" % sorted(a["index"] for a in assets))
    for a in assets:
        bad = a["index"] == kBad
        if bad and (a["status"] != "failed" or a["exit_code"] != 2):
            fails.append("the bad asset: %s" % a)
        if not bad and a["status"] != "ok":
            fails.append("asset %d: %s" % (a["index"], a))
        if os.path.exists(a["output"]) != (not bad):
            fails.append("output of asset %d: exists %s" % (a["index"], os.path.exists(a["output"])))
    if not killed:
        fails.append("no worker was killed")
    if summary["shard_reruns"] < 1:
        fails.append("the killed worker's shard was not run again: %s" % summary)
    if summary["ok"] != kAssets - 1 or summary["failed"] != 1 or summary["missing"] != 0:
        fails.append("summary: %s" % summary)
    leftovers = [n for n in os.listdir(os.path.join(work, "out")) if ".tmp." in n]
    if leftovers:
        fails.append("temporaries left: %s" % leftovers)
    for f in fails:
        print("FAIL:", f)
    return 1 if fails else 0


# Guarded: the LocalCluster's worker processes import this file again (spawn).
if __name__ == "__main__":
    sys.exit(main())
