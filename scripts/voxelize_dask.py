#!/usr/bin/env python3
"""Runs one voxelize batch manifest over a Dask cluster (README "Batch", "On a cluster").

    voxelize_dask.py MANIFEST --report REPORT.jsonl [--scheduler tcp://HOST:PORT | --workers N]
                     [--shards N] [--bin voxelize] [--retries 2] [--resume] [-- BATCH OPTIONS...]

The manifest is split into N shards (`voxelize batch --shard K/N`, every N-th asset), one Dask task each, run by the
workers with the voxelize binary installed there (--bin: its path on the workers). Each task streams its assets'
report lines back through a Dask queue as they finish; this driver writes them, one line per asset, to REPORT as they
come, then a summary line, and prints the summary. A shard whose worker died is run again by the scheduler on another
worker (up to --retries more times for a shard that failed otherwise); the rerun resumes from the shard's own report
(under --work-dir), so it skips exactly the assets already made and none is reported twice. The manifest, the
outputs and --work-dir must be on storage every worker sees (the manifest's paths are read and written there).
Options after `--` go to every `voxelize batch` (the batch's defaults, -r 128 ...).
Without --scheduler a LocalCluster of --workers processes (default: the cores) runs here.

Exit code: 0 every asset made or skipped, 6 some failed (each with its own code in the report), 4 some asset never
reported (a shard failed beyond its retries), 1 usage error.
Needs python3-distributed (Debian; scripts/install-deps.sh).
"""
import argparse
import ctypes
import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid

import distributed

_PR_SET_PDEATHSIG = 1


def _die_with_parent():
    # The voxelize child gets SIGTERM when the worker that started it dies (killed, out of memory): it then abandons its
    # in-flight assets cleanly instead of racing the shard's rerun on another worker.
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def run_shard(binary, manifest, k, n, work_dir, batch_args, queue_name):
    """A Dask task: `voxelize batch MANIFEST --shard K/N`, its report lines put on the queue as they are written.

    The shard's report is a file under work_dir, so that a rerun (the worker died) resumes from it. Returns the
    shard's summary."""
    queue = distributed.Queue(queue_name)
    worker = distributed.get_worker().address
    queue.put(json.dumps({"shard_start": k, "worker": worker}))
    # The driver removed the shards' reports before a fresh run, so a first attempt resumes from nothing, and a rerun
    # (its worker died) from what the attempts before it made.
    report = os.path.join(work_dir, "shard-%d-of-%d.jsonl" % (k, n))
    open(report, "a").close()
    cmd = [binary, "batch", manifest, "--shard", "%d/%d" % (k, n), "--report", report, "--resume", "-q"] + batch_args
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=_die_with_parent)
    summary = None
    with open(report) as f:
        pending = ""
        while True:
            done = proc.poll() is not None
            chunk = f.read()
            pending += chunk
            while "\n" in pending:
                line, pending = pending.split("\n", 1)
                if not line.strip():
                    continue
                j = json.loads(line)
                if "summary" in j:
                    summary = j["summary"]
                else:
                    queue.put(line)
            if done and not chunk:
                break
            if not chunk:
                time.sleep(0.02)
    stderr = proc.stderr.read().decode(errors="replace")
    if proc.returncode < 0 or proc.returncode >= 128 or summary is None:
        # Stopped by a signal or crashed: a task error, which the driver retries.
        raise RuntimeError("shard %d/%d on %s: voxelize exited with %d: %s" % (k, n, worker, proc.returncode,
                                                                               stderr.strip()[-500:]))
    return summary


def count_assets(manifest):
    with open(manifest) as f:
        return sum(1 for line in f if line.strip())


class Merger:
    """The merged report: each asset's first final line (ok, failed, skipped), written and flushed as it comes."""

    def __init__(self, path):
        self.out = open(path, "w")
        self.final = {}
        self.starts = {}
        self.lock = threading.Lock()

    def add(self, line):
        j = json.loads(line)
        with self.lock:
            if "shard_start" in j:
                self.starts[j["shard_start"]] = self.starts.get(j["shard_start"], 0) + 1
                return
            if j.get("status") not in ("ok", "failed", "skipped") or j["index"] in self.final:
                return  # cancelled when its worker died (the rerun makes it), or already reported
            self.final[j["index"]] = j["status"]
            self.out.write(line + "\n")
            self.out.flush()


def drive(client, args, batch_args):
    total = count_assets(args.manifest)
    work_dir = os.path.abspath(args.work_dir or args.report + ".shards")
    os.makedirs(work_dir, exist_ok=True)
    if not args.resume:
        for name in os.listdir(work_dir):
            if name.startswith("shard-"):
                os.remove(os.path.join(work_dir, name))
    shards = args.shards or max(1, 2 * len(client.scheduler_info()["workers"]))
    client.upload_file(os.path.abspath(__file__))  # run_shard, on workers that do not have this script
    queue_name = "voxelize-report-" + uuid.uuid4().hex
    queue = distributed.Queue(queue_name, client=client)
    merger = Merger(args.report)
    t0 = time.time()
    futures = [client.submit(run_shard, args.bin, os.path.abspath(args.manifest), k, shards, work_dir, batch_args,
                             queue_name, key="voxelize-shard-%d-of-%d-%s" % (k, shards, queue_name[-8:]),
                             retries=args.retries, pure=False)
               for k in range(shards)]
    errors = []
    remaining = set(futures)
    while remaining:
        for line in queue.get(batch=True):
            merger.add(line)
        done = [f for f in remaining if f.done()]
        for f in done:
            remaining.discard(f)
            if f.status == "error":
                errors.append(str(f.exception()))
        if remaining:
            time.sleep(0.05)
    for line in queue.get(batch=True):
        merger.add(line)
    statuses = list(merger.final.values())
    summary = {"assets": total, "ok": statuses.count("ok"), "failed": statuses.count("failed"),
               "skipped": statuses.count("skipped"), "missing": total - len(statuses), "shards": shards,
               "shard_reruns": sum(n - 1 for n in merger.starts.values()), "errors": errors,
               "seconds": round(time.time() - t0, 3)}
    summary["exit_code"] = 4 if summary["missing"] else 6 if summary["failed"] else 0
    merger.out.write(json.dumps({"summary": summary}) + "\n")
    merger.out.close()
    print(json.dumps(summary), flush=True)
    return summary["exit_code"]


def parse_args(argv):
    batch_args = []
    if "--" in argv:
        cut = argv.index("--")
        argv, batch_args = argv[:cut], argv[cut + 1:]
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("manifest")
    p.add_argument("--report", required=True, help="the merged report (JSON Lines)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a running dask scheduler; else a LocalCluster")
    p.add_argument("--workers", type=int, default=0, help="LocalCluster workers (default: the cores)")
    p.add_argument("--shards", type=int, default=0, help="shards (default: 2 per worker)")
    p.add_argument("--bin", default="voxelize", help="the voxelize binary on the workers")
    p.add_argument("--retries", type=int, default=2, help="reruns of a shard that failed (its worker's death aside)")
    p.add_argument("--work-dir", help="the shards' own reports, seen by every worker (default: REPORT.shards)")
    p.add_argument("--resume", action="store_true", help="skip the assets the shards' reports list as made")
    return p.parse_args(argv), batch_args


def main(argv=None, client=None):
    args, batch_args = parse_args(sys.argv[1:] if argv is None else argv)
    if client is not None:
        return drive(client, args, batch_args)
    if args.scheduler:
        with distributed.Client(args.scheduler) as c:
            return drive(c, args, batch_args)
    workers = args.workers or os.cpu_count() or 1
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        return drive(c, args, batch_args)


if __name__ == "__main__":
    sys.exit(main())
