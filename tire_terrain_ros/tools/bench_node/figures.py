"""Figures of the node benchmark from what the driver received and the node's own /diagnostics.

Per run: the model rate, overruns (share of steps), input-to-wrench latency percentiles,
the node's CPU and resident memory, where its time goes (model, publishing, inputs,
diagnostics; the rest of its CPU is the executor and rclpy), and, over blocks of the
run, the drift of the rate, the latency and the memory.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from ...model import load_deflection
from .driver import INPUT_RATE_HZ, RATE_HZ, SPOKES, WARMUP_S, WHEELS, Driver, Received
from .null_model import null_load_n

_NS = 1_000_000_000
#: Stepping counters read from the node's diagnostics (missing ones are NaN).
DIAG_KEYS = ("steps", "skipped_steps", "overruns", "degraded_steps", "step_time_mean_us", "step_time_max_us",
             "catch_up_steps", "lockstep_steps", "time_model_s", "time_publish_s", "time_inputs_s",
             "time_diagnostics_s",
             "inputs_handled")
COMPONENTS = ("model", "publish", "inputs", "diagnostics")


def _latencies_ms(probe: list[tuple[int, int]], received: Received, level_loads_n: list[float],
                  window: tuple[int, int]) -> tuple[np.ndarray, int]:
    """Per probe input published in ``window``: time to the first wrench with its level's load.

    An input whose load does not show before the next input of the same level is
    published is unseen (a later input superseded it, or it took a whole cycle); the
    second value counts those.
    """
    loads = np.array(received.loads)[:, None]
    expected = np.array(level_loads_n)[None, :]
    nearest = np.argmin(np.abs(loads - expected), axis=1)
    known = np.abs(loads[:, 0] - expected[0, nearest]) <= 0.03 * expected[0, nearest]
    arrivals = np.array(received.arrivals, dtype=np.int64)
    by_level = [arrivals[known & (nearest == j)] for j in range(len(level_loads_n))]
    cycle = len(level_loads_n)
    out, unseen = [], 0
    for k, (published_ns, level) in enumerate(probe):
        if not window[0] <= published_ns <= window[1]:
            continue
        times = by_level[level]
        i = int(np.searchsorted(times, published_ns, side="right"))
        limit = probe[k + cycle][0] if k + cycle < len(probe) else np.iinfo(np.int64).max
        if i < len(times) and times[i] < limit:
            out.append((times[i] - published_ns) / 1e6)
        else:
            unseen += 1
    return np.array(out), unseen


def _diag_series(diags: list[tuple[int, dict[str, str]]]) -> dict[str, np.ndarray]:
    """The node's stepping counters over time (NaN where the node lacks one)."""
    rows = [(t, *(float(kv.get(k, "nan")) for k in DIAG_KEYS)) for t, kv in diags if "steps" in kv]
    arr = np.array(rows, dtype=float).reshape(-1, len(DIAG_KEYS) + 1)
    return {"t": arr[:, 0], **{k: arr[:, i + 1] for i, k in enumerate(DIAG_KEYS)}}


def _pct(a: np.ndarray, q: float) -> float:
    a = a[np.isfinite(a)]
    return float(np.percentile(a, q)) if a.size else float("nan")


def _delta(d: dict[str, np.ndarray], key: str) -> float:
    return float(d[key][-1] - d[key][0]) if len(d["t"]) > 1 else float("nan")


def probe_loads(driver: Driver, tire: Any, null_model: bool) -> list[float]:
    """The load each probe level gives, by the model the node runs."""
    if null_model:
        return [null_load_n(x) for x in driver.deflections_m]
    return [float(load_deflection(tire, x).load_n) for x in driver.deflections_m]


def _blocks(driver: Driver, d: dict[str, np.ndarray], samples: list[tuple[float, float, float, float]],
            loads: list[float], window: tuple[int, int], count: int) -> list[dict[str, float]]:
    """Per block of the window: model steps/s, overrun share, latency p99, node CPU and RSS at the end."""
    begin_ns, end_ns = window
    edges = np.linspace(begin_ns, end_ns, count + 1).astype(np.int64)
    wall = np.array([s[0] for s in samples])
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (d["t"] >= lo) & (d["t"] <= hi)
        sub = {k: v[inside] for k, v in d.items()}
        span = (sub["t"][-1] - sub["t"][0]) / _NS if inside.sum() > 1 else float("nan")
        steps = _delta(sub, "steps")
        latency, _ = _latencies_ms(driver.probe, driver.received[WHEELS[3]], loads, (int(lo), int(hi)))
        frac = (wall - wall[0]) / max(wall[-1] - wall[0], 1e-9)
        at = [i for i, f in enumerate(frac) if (lo - begin_ns) / (end_ns - begin_ns) <= f
              <= (hi - begin_ns) / (end_ns - begin_ns) + 1e-9]
        cpu = ((samples[at[-1]][1] - samples[at[0]][1]) / (samples[at[-1]][0] - samples[at[0]][0])
               if len(at) > 1 else float("nan"))
        out.append({"steps_per_s": steps / span if span else float("nan"),
                    "overrun_share": _delta(sub, "overruns") / steps if steps else float("nan"),
                    "latency_p99_ms": _pct(latency, 99), "cpu_share": cpu,
                    "rss_mb": samples[at[-1]][2] if at else float("nan")})
    return out


def figures(driver: Driver, diags: list[tuple[int, dict[str, str]]], samples: list[tuple[float, float, float, float]],
            tire: Any, window: tuple[int, int], duration_s: float, null_model: bool,
            lockstep: bool = False) -> dict[str, Any]:
    """Every figure of one run, as a JSON-able mapping with the targets and whether each is met."""
    begin_ns, end_ns = window
    d = _diag_series([(t, kv) for t, kv in diags if begin_ns <= t <= end_ns])
    span_s = (d["t"][-1] - d["t"][0]) / _NS if len(d["t"]) > 1 else float("nan")
    steps = np.diff(d["steps"])
    window_means = (np.diff(d["step_time_mean_us"] * d["steps"]) / np.where(steps > 0, steps, np.nan))
    rates, gaps, lateness = {}, 0, []
    intervals = 0
    for w, r in driver.received.items():
        stamps = np.array(r.stamps, dtype=np.int64)
        arrivals = np.array(r.arrivals, dtype=np.int64)
        inside = (stamps >= begin_ns) & (stamps <= end_ns)
        s = stamps[inside]
        rates[w] = (len(s) - 1) / ((s[-1] - s[0]) / _NS) if len(s) > 1 else 0.0
        diffs = np.diff(s)
        intervals += diffs.size
        gaps += int(np.count_nonzero(diffs != round(_NS / RATE_HZ)))
        lateness.append((arrivals[inside] - s) / 1e6)
    late = np.concatenate(lateness) if lateness else np.zeros(1)
    loads = probe_loads(driver, tire, null_model)
    latency, unseen = _latencies_ms(driver.probe, driver.received[WHEELS[3]], loads, window)
    n = max(1, min(5, len(samples) // 4))
    cpu_start = (samples[n][1] - samples[0][1]) / (samples[n][0] - samples[0][0])
    cpu_end = (samples[-1][1] - samples[-1 - n][1]) / (samples[-1][0] - samples[-1 - n][0])
    cpu_mean = (samples[-1][1] - samples[0][1]) / (samples[-1][0] - samples[0][0])
    rss_start, rss_end = samples[0][2], samples[-1][2]
    total_steps = _delta(d, "steps")
    model_rate = total_steps / span_s if len(steps) else float("nan")
    overruns = int(_delta(d, "overruns")) if len(steps) else -1
    skipped = int(_delta(d, "skipped_steps")) if len(steps) else -1
    degraded = _delta(d, "degraded_steps")
    catch_up = _delta(d, "catch_up_steps")
    early = _delta(d, "lockstep_steps")
    components = {c: _delta(d, f"time_{c}_s") / span_s for c in COMPONENTS}
    components["executor_and_rest"] = cpu_mean - sum(v for v in components.values() if math.isfinite(v))
    inputs_per_s = _delta(d, "inputs_handled") / span_s
    blocks = _blocks(driver, d, samples, loads, window, max(1, min(12, int(duration_s // 10))))
    block_rates = [b["steps_per_s"] for b in blocks if math.isfinite(b["steps_per_s"])]
    growth = (rss_end - rss_start) / rss_start
    overrun_share = overruns / total_steps if total_steps else float("nan")
    return {
        "setup": {"wheels": len(WHEELS), "spokes": SPOKES, "rate_hz": RATE_HZ, "input_rate_hz": INPUT_RATE_HZ,
                  "duration_s": duration_s, "radius_m": tire.radius_m, "model": "null" if null_model else "spoke",
                  "mode": "lockstep" if lockstep else "timer"},
        "model_steps_per_s": model_rate, "overruns": overruns, "overrun_share": overrun_share,
        "skipped_steps": skipped, "degraded_steps": None if math.isnan(degraded) else int(degraded),
        "catch_up_steps": None if math.isnan(catch_up) else int(catch_up),
        "lockstep_steps": None if math.isnan(early) else int(early),
        "publish_rate_hz": {"min": min(rates.values()), "max": max(rates.values())},
        "step_time_us": {"window_mean_p50": _pct(window_means, 50), "window_mean_p99": _pct(window_means, 99),
                         "max": float(d["step_time_max_us"][-1]) if len(d["t"]) else float("nan")},
        "stamp_intervals": {"total": intervals, "not_1ms": gaps},
        "arrival_after_stamp_ms": {"p50": _pct(late, 50), "p99": _pct(late, 99), "max": float(np.max(late))},
        "latency_ms": {"p50": _pct(latency, 50), "p90": _pct(latency, 90), "p99": _pct(latency, 99),
                       "max": float(latency.max()) if latency.size else float("nan"), "samples": int(latency.size),
                       "unseen": unseen},
        "cpu_share": {"start": cpu_start, "end": cpu_end, "mean": cpu_mean},
        "time_share": components, "inputs_per_s": inputs_per_s,
        "host_load_1min": {"start": samples[0][3], "end": samples[-1][3]},
        "rss_mb": {"start": rss_start, "end": rss_end, "growth": growth},
        "blocks": blocks,
        "rate_drift_hz": max(abs(r - RATE_HZ) for r in block_rates) if block_rates else float("nan"),
        "targets_met": {
            "model_rate": abs(model_rate - RATE_HZ) <= 0.5 and skipped == 0,
            "overruns": overrun_share < 0.01,
            "publish_rate": all(abs(r - RATE_HZ) <= 0.01 * RATE_HZ for r in rates.values()),
            "latency_p99": _pct(latency, 99) < 1.0,
            "cpu": cpu_mean < 0.5,
            "memory_growth": growth < 0.01,
        },
    }


def format_figures(f: dict[str, Any]) -> str:
    """The figures as a table next to their targets."""
    s, met = f["setup"], f["targets_met"]

    def mark(ok: bool) -> str:
        return "ok" if ok else "MISSED"
    st, lat, late, pr = f["step_time_us"], f["latency_ms"], f["arrival_after_stamp_ms"], f["publish_rate_hz"]
    share = f["time_share"]
    rows = [
        ("model steps per second", f"{f['model_steps_per_s']:.1f} ({f['skipped_steps']} skipped)",
         f"{s['rate_hz']:g} exactly", mark(met["model_rate"])),
        ("overruns", f"{f['overruns']} ({100 * f['overrun_share']:.2f}% of steps)", "< 1%", mark(met["overruns"])),
        ("degraded / catch-up / lock-step steps",
         f"{f['degraded_steps']} / {f['catch_up_steps']} / {f['lockstep_steps']}", "", ""),
        ("wrench rate per wheel", f"{pr['min']:.1f} .. {pr['max']:.1f} Hz", f"{s['rate_hz']:g} Hz +- 1%",
         mark(met["publish_rate"])),
        ("step time p50 / p99 (0.1 s means)", f"{st['window_mean_p50']:.0f} / {st['window_mean_p99']:.0f} us",
         "", ""),
        ("step time max (since the node started)", f"{st['max']:.0f} us", "", ""),
        ("stamp intervals not 1/rate", f"{f['stamp_intervals']['not_1ms']} of {f['stamp_intervals']['total']}",
         "0", ""),
        ("arrival - stamp p50 / p99 / max", f"{late['p50']:.2f} / {late['p99']:.2f} / {late['max']:.1f} ms", "", ""),
        ("input-to-wrench latency p50 / p90 / p99 / max", f"{lat['p50']:.2f} / {lat['p90']:.2f} / {lat['p99']:.2f} / "
         f"{lat['max']:.2f} ms "
         f"({lat['samples']} inputs, {lat['unseen']} unseen)", "p99 < 1 ms", mark(met["latency_p99"])),
        ("node CPU (all its threads) / one core", f"{100 * f['cpu_share']['mean']:.0f}% mean "
         f"({100 * f['cpu_share']['start']:.0f}% start, {100 * f['cpu_share']['end']:.0f}% end)", "< 50%",
         mark(met["cpu"])),
        ("  of which model / publish / inputs / diag", " / ".join(f"{100 * share[c]:.1f}%" for c in COMPONENTS),
         "", ""),
        ("  executor, rclpy and the rest", f"{100 * share['executor_and_rest']:.1f}% "
         f"({f['inputs_per_s']:.0f} inputs/s)", "", ""),
        (f"host load average (1 min, {os.cpu_count()} CPUs)", f"{f['host_load_1min']['start']:.2f} start, "
         f"{f['host_load_1min']['end']:.2f} end", "", ""),
        ("node resident memory", f"{f['rss_mb']['start']:.1f} -> {f['rss_mb']['end']:.1f} MB "
         f"({100 * f['rss_mb']['growth']:+.2f}%)", "growth < 1%", mark(met["memory_growth"])),
        ("model rate drift (largest block |rate - nominal|)", f"{f['rate_drift_hz']:.2f} Hz over "
         f"{len(f['blocks'])} blocks", "", ""),
    ]
    width = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = [f"node benchmark ({s['model']} model, {s['mode']} stepping): {s['wheels']} wheels x {s['spokes']} "
             f"spokes at {s['rate_hz']:g} "
             f"Hz, inputs at {s['input_rate_hz']:g} Hz, {s['duration_s']:g} s measured after {WARMUP_S:g} s warm-up"]
    lines += [f"{r[0]:<{width[0]}}  {r[1]:<{width[1]}}  {r[2]:<{width[2]}}  {r[3]}".rstrip() for r in rows]
    if len(f["blocks"]) > 1:
        lines.append("blocks: " + "; ".join(f"{b['steps_per_s']:.1f}/s {100 * b['overrun_share']:.1f}% over "
                                             f"p99 {b['latency_p99_ms']:.2f} ms {100 * b['cpu_share']:.0f}% CPU "
                                             f"{b['rss_mb']:.1f} MB" for b in f["blocks"]))
    lines.append("step time: mean per diagnostics period and max, from the node; time shares: wall time in the "
                 "node's callbacks per second; latency: publish of a probe-wheel input to arrival of the first "
                 "wrench carrying its load")
    return "\n".join(lines)
