"""Benchmark of batch work on Dask: a blind suite over 1 and 2 local workers, and the per-task overhead.

1. The suite (default 60 cases, seed 1) runs on a LocalCluster of 1 and of 2
   worker processes, then serially in this process (the reference): wall time,
   CPU time of this process and its workers, and the efficiency
   ``T(1 worker) / (n * T(n workers))``. Every run must name the same causes with
   the same verdict per case (checked, printed).
2. The per-task overhead of the Dask path against the serial path, from tiny
   tasks (``--tiny`` of them, each a 1 ms sleep, on 1 worker): cluster start and
   per-task cost, and from the suite: (wall on 1 worker - serial wall) / cases.
3. A paper estimate of a campaign of ``--campaign`` bags on ``--cluster``
   workers from the measured mean time of a time-series (bag) case and the
   measured per-task overhead, assuming the workers as fast as this machine's.

Prints the load average with every figure, since the machine may be shared.

    python -m tire_terrain_ros.tools.bench_batch [--count 60] [--seed 1] [--workers 1,2] [--out DIR] [--json]
"""
from __future__ import annotations

import argparse
import io
import json
import math
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

from ..jsontypes import JSONObject
from .batch import Engine, Unit, open_client, run_units
from .blind.suite import run_suite


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)   # worker processes, once the cluster has closed
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def tiny_task(delay_s: float) -> float:
    """A unit that does (almost) nothing: what is left of its wall time is the engine's."""
    time.sleep(delay_s)
    return delay_s


def overhead(n: int, delay_s: float = 1e-3) -> dict[str, float]:
    """Per-task cost of the serial path and of 1 Dask worker on ``n`` tiny tasks, and the cluster start [s]."""
    units = [Unit(f"tiny{k}", tiny_task, (delay_s,)) for k in range(n)]
    serial = run_units(units, Engine(0), "tiny")
    t0 = time.perf_counter()
    with open_client(Engine(1)) as client:
        start_s = time.perf_counter() - t0
        dask = run_units(units, name="tiny", client=client)
    return {"tasks": n, "delay_s": delay_s, "cluster_start_s": start_s, "serial_per_task_s": serial.wall_s / n,
            "dask_per_task_s": dask.wall_s / n, "overhead_per_task_s": (dask.wall_s - serial.wall_s) / n}


def suite_run(workers: int, count: int, seed: int, out: Path) -> JSONObject:
    load0, cpu0, t0 = _load(), _cpu_s(), time.perf_counter()
    s = run_suite(seed, count, out / f"w{workers}", workers, stream=io.StringIO())
    wall, cpu = time.perf_counter() - t0, _cpu_s() - cpu0
    task_s = s["batch"]["task_s"]
    kinds = {r["case"]: r["kind"] for r in s["cases"]}
    per_kind = {}
    for kind in ("steady", "series"):
        vals = [t for r, t in zip(s["cases"], task_s) if kinds[r["case"]] == kind and math.isfinite(t)]
        per_kind[kind] = {"n": len(vals), "mean_s": statistics.fmean(vals) if vals else math.nan}
    return {"workers": workers, "wall_s": wall, "cpu_s": cpu, "generate_s": s["generate_s"],
            "diagnose_s": s["diagnose_s"], "task_s_sum": sum(t for t in task_s if math.isfinite(t)),
            "per_kind": per_kind, "failed": [f["unit"] for f in s["batch"]["failed"]],
            "peak_rss_mib_per_worker": s["batch"]["peak_rss_mib_per_worker"],
            "answers": [(r["case"], r["verdict"], sorted(r["named"])) for r in s["cases"]],
            "load_before": load0, "load_after": _load()}


def estimate(bags: int, workers: int, task_s: float, overhead_s: float, start_s: float) -> dict[str, float]:
    """Wall time of ``bags`` tasks of ``task_s`` each on ``workers`` workers: start + ceil(bags/workers) rounds."""
    rounds = math.ceil(bags / workers)
    wall = start_s + rounds * (task_s + overhead_s)
    return {"bags": bags, "workers": workers, "task_s": task_s, "overhead_s": overhead_s, "rounds": rounds,
            "wall_s": wall, "serial_s": bags * task_s}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tire_terrain_ros.tools.bench_batch",
                                description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=60, help="suite cases (default 60)")
    p.add_argument("--seed", type=int, default=1, help="suite seed (default 1)")
    p.add_argument("--workers", default="1,2", help="worker counts to run (default 1,2)")
    p.add_argument("--no-serial", action="store_true", help="skip the serial reference run")
    p.add_argument("--tiny", type=int, default=200, help="tiny tasks for the per-task overhead (default 200)")
    p.add_argument("--campaign", type=int, default=1000, help="bags of the paper estimate (default 1000)")
    p.add_argument("--cluster", type=int, default=16, help="workers of the paper estimate (default 16)")
    p.add_argument("--overhead-only", action="store_true", help="only the tiny-task overhead")
    p.add_argument("--out", default=None, help="folder for the suites (default: a temporary one)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    args = p.parse_args(argv)
    counts = [int(v) for v in args.workers.split(",") if v.strip()]
    out = Path(args.out or tempfile.mkdtemp(prefix="bench_batch_"))

    def say(text: str) -> None:
        if not args.json:
            print(text, flush=True)

    say(f"bench_batch: {args.count}-case suite, seed {args.seed}, on {os.cpu_count()} cores; load average {_load()}")
    tiny = overhead(args.tiny)
    say(f"tiny tasks ({tiny['tasks']} x {1e3 * tiny['delay_s']:.0f} ms sleep, 1 worker): cluster start "
        f"{tiny['cluster_start_s']:.2f} s; per task serial {1e3 * tiny['serial_per_task_s']:.2f} ms, Dask "
        f"{1e3 * tiny['dask_per_task_s']:.2f} ms, overhead {1e3 * tiny['overhead_per_task_s']:.2f} ms "
        f"(load {_load()})")
    if args.overhead_only:
        if args.json:
            print(json.dumps({"tiny": tiny}, indent=1, default=float))
        return 0
    runs = []
    for w in counts + ([] if args.no_serial else [0]):   # the serial reference last
        r = suite_run(w, args.count, args.seed, out)
        runs.append(r)
        say(f"  {'serial' if w == 0 else f'{w} worker(s)'}: wall {r['wall_s']:.1f} s "
            f"(generate {r['generate_s']:.1f} s, "
            f"diagnose {r['diagnose_s']:.1f} s), CPU {r['cpu_s']:.1f} s, sum of task times {r['task_s_sum']:.1f} s, "
            f"mean task steady {r['per_kind']['steady']['mean_s']:.2f} s (n {r['per_kind']['steady']['n']}), "
            f"series {r['per_kind']['series']['mean_s']:.2f} s (n {r['per_kind']['series']['n']}); "
            f"failed {len(r['failed'])}; peak RSS per worker "
            + ", ".join(f"{v:.0f} MiB" for v in r["peak_rss_mib_per_worker"].values())
            + f"; load {r['load_before']} -> {r['load_after']}")
    ref = runs[0]
    same = all(r["answers"] == ref["answers"] for r in runs)
    say(f"  same verdict and named causes per case in every run: {'yes' if same else 'NO'}")
    one = next((r for r in runs if r["workers"] == 1), None)
    result: JSONObject = {"count": args.count, "seed": args.seed, "tiny": tiny, "runs": runs, "identical": same}
    if one is not None:
        for r in runs:
            if r["workers"] >= 1:
                r["speedup"] = one["wall_s"] / r["wall_s"]
                r["efficiency"] = one["wall_s"] / (r["workers"] * r["wall_s"])
                say(f"  {r['workers']} worker(s): speed-up {r['speedup']:.2f}, "
                    f"efficiency {100 * r['efficiency']:.0f} %")
        serial = next((r for r in runs if r["workers"] == 0), None)
        if serial is not None:
            result["suite_overhead_per_task_s"] = (one["wall_s"] - serial["wall_s"]) / args.count
            say(f"  suite overhead per case, 1 worker against serial: "
                f"{result['suite_overhead_per_task_s']:.3f} s")
        series = one["per_kind"]["series"]["mean_s"]
        kind = "time-series (bag) case" if math.isfinite(series) else "case (no time series in this suite)"
        task = series if math.isfinite(series) else statistics.fmean(
            [k["mean_s"] for k in one["per_kind"].values() if math.isfinite(k["mean_s"])])
        est = estimate(args.campaign, args.cluster, task, max(tiny["overhead_per_task_s"], 0.0),
                       tiny["cluster_start_s"])
        result["estimate"] = est
        say(f"paper estimate: {est['bags']} bags on {est['workers']} workers at {est['task_s']:.1f} s per bag "
            f"(measured mean of a {kind} on 1 worker) + {1e3 * est['overhead_s']:.1f} ms overhead: "
            f"{est['rounds']} rounds, {est['wall_s'] / 60:.0f} min (serial {est['serial_s'] / 3600:.1f} h)")
    if args.json:
        print(json.dumps(result, indent=1, default=float))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
