"""Where a probe input's latency goes, stage by stage, from the traced node's stamps (``bench --node --stages``).

Per probe input (publish in the driver ``p``, receipt in the node ``r``, start of the step
that used it ``b``, its wrench handed to the middleware ``w``, arrival in the driver ``a``,
all on the host's CLOCK_REALTIME): transport in ``r - p`` (the driver's publish call, DDS and
the node's executor up to the callback), wait ``b - r`` (for the set's other inputs in
lock-step, for the next timer tick on the timer), step ``w - b`` (model step and the
probe wheel's wrench publish, the three wheels before it included) and back ``a - w`` (DDS
and the driver's executor up to its callback). The step is the one whose stamp the first
wrench with the probe's load carries; an input whose matched step began before the node
received it (under heavy load, when a wrench of the same level from an older input
arrives late) is left out.
"""
from __future__ import annotations

from pathlib import Path
from typing import TypedDict

import numpy as np

from .driver import WHEELS, Driver

STAGES = ("transport_in", "wait", "step", "back")
#: What ran the step that used a probe input.
TRIGGERS = ("probe", "other_input", "timer")
#: What the node was doing when a probe input was published (the traced node's callback kinds).
BUSY = ("input", "timer_step", "diagnostics", "input_and_step", "idle")


class StageFigures(TypedDict):
    """Stage medians [ms] of all probe inputs and of the slowest share, and what ran their steps."""

    inputs: int
    slow_share: float
    all_p50_ms: dict[str, float]
    slow_p50_ms: dict[str, float]
    slow_p90_ms: dict[str, float]
    slow_triggers: dict[str, int]
    all_triggers: dict[str, int]
    slow_other_inputs_after_probe: float  # mean count of inputs received between probe receipt and step
    all_busy_at_publish: dict[str, int]
    slow_busy_at_publish: dict[str, int]
    slow_busy_left_p50_ms: float  # of the slow inputs published during a callback: its time left then


def _matches(driver: Driver, loads: list[float], window: tuple[int, int]) -> np.ndarray:
    """Rows (publish ns, arrival ns, wrench stamp ns, input stamp ns) of the probe inputs published in
    ``window`` and seen."""
    received = driver.received[WHEELS[3]]
    load = np.array(received.loads)[:, None]
    expected = np.array(loads)[None, :]
    nearest = np.argmin(np.abs(load - expected), axis=1)
    known = np.abs(load[:, 0] - expected[0, nearest]) <= 0.03 * expected[0, nearest]
    arrivals = np.array(received.arrivals, dtype=np.int64)
    stamps = np.array(received.stamps, dtype=np.int64)
    by_level = [np.flatnonzero(known & (nearest == j)) for j in range(len(loads))]
    probe, cycle, rows = driver.probe, len(loads), []
    for k, (published_ns, level) in enumerate(probe):
        if not window[0] <= published_ns <= window[1]:
            continue
        idx = by_level[level]
        i = int(np.searchsorted(arrivals[idx], published_ns, side="right"))
        limit = probe[k + cycle][0] if k + cycle < len(probe) else np.iinfo(np.int64).max
        if i < len(idx) and arrivals[idx[i]] < limit:
            rows.append((published_ns, arrivals[idx[i]], stamps[idx[i]], driver.probe_stamps[k]))
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def stage_figures(driver: Driver, loads: list[float], window: tuple[int, int], trace_path: Path,
                  slow_share: float = 0.02) -> StageFigures:
    """The stage breakdown of the probe inputs in ``window``, from the driver's records and the node's trace."""
    with np.load(trace_path) as t:
        topics = [str(x) for x in t["topics"]]
        input_ns, input_topic, input_stamp = t["input_ns"], t["input_topic"], t["input_stamp_ns"]
        busy_begin, busy_end, busy_kind = t["busy_begin_ns"], t["busy_end_ns"], t["busy_kind"]
        due, begin, publish, trigger = t["step_due_ns"], t["step_begin_ns"], t["step_publish_ns"], t["step_trigger"]
    probe_topic = topics.index(f"/{WHEELS[3]}/hub_pose")
    probe_rx, probe_stamp = input_ns[input_topic == probe_topic], input_stamp[input_topic == probe_topic]
    by_stamp = np.argsort(probe_stamp, kind="stable")
    rows = _matches(driver, loads, window)
    j = np.minimum(np.searchsorted(probe_stamp[by_stamp], rows[:, 3]), len(by_stamp) - 1)
    rows = rows[probe_stamp[by_stamp][j] == rows[:, 3]]  # inputs the node received (best effort may lose one)
    rx_of = probe_rx[by_stamp][np.searchsorted(probe_stamp[by_stamp], rows[:, 3])]
    order = np.argsort(due)
    due, begin, publish, trigger = due[order], begin[order], publish[order], trigger[order]
    step = np.searchsorted(due, rows[:, 2])
    ok = (step < len(due)) & (due[np.minimum(step, len(due) - 1)] == rows[:, 2])
    ok &= begin[np.minimum(step, len(due) - 1)] >= rx_of  # a step begun before the receipt: the load aliased
    rows, step, rx = rows[ok], step[ok], rx_of[ok]
    ms = {"transport_in": (rx - rows[:, 0]) / 1e6, "wait": (begin[step] - rx) / 1e6,
          "step": (publish[step] - begin[step]) / 1e6, "back": (rows[:, 1] - publish[step]) / 1e6}
    latency = (rows[:, 1] - rows[:, 0]) / 1e6
    slow = latency >= np.percentile(latency, 100 * (1 - slow_share)) if latency.size else latency.astype(bool)
    kind = np.where(trigger[step] == -1, 2, np.where(trigger[step] == probe_topic, 0, 1))
    between = np.searchsorted(input_ns, begin[step]) - np.searchsorted(input_ns, rx, side="right")
    b_order = np.argsort(busy_begin)
    busy_begin, busy_end, busy_kind = busy_begin[b_order], busy_end[b_order], busy_kind[b_order]
    last = np.searchsorted(busy_begin, rows[:, 0], side="right") - 1  # the callback begun last before publish
    held = (last >= 0) & (busy_end[np.maximum(last, 0)] > rows[:, 0])
    busy = np.where(held, busy_kind[np.maximum(last, 0)], len(BUSY) - 1)
    left_ms = (busy_end[np.maximum(last, 0)] - rows[:, 0]) / 1e6

    def busy_counts(mask: np.ndarray) -> dict[str, int]:
        return {name: int(np.count_nonzero(busy[mask] == i)) for i, name in enumerate(BUSY)}

    def counts(mask: np.ndarray) -> dict[str, int]:
        return {name: int(np.count_nonzero(kind[mask] == i)) for i, name in enumerate(TRIGGERS)}
    return {"inputs": int(latency.size), "slow_share": slow_share,
            "all_p50_ms": {s: float(np.median(ms[s])) for s in STAGES},
            "slow_p50_ms": {s: float(np.median(ms[s][slow])) for s in STAGES},
            "slow_p90_ms": {s: float(np.percentile(ms[s][slow], 90)) for s in STAGES},
            "slow_triggers": counts(slow), "all_triggers": counts(np.ones_like(slow)),
            "slow_other_inputs_after_probe": float(np.mean(between[slow])),
            "all_busy_at_publish": busy_counts(np.ones_like(slow)), "slow_busy_at_publish": busy_counts(slow),
            "slow_busy_left_p50_ms": float(np.median(left_ms[slow & held])) if np.any(slow & held) else 0.0}


def format_stages(f: StageFigures) -> str:
    """The breakdown as three lines."""
    def row(d: dict[str, float]) -> str:
        return " / ".join(f"{d[s]:.3f}" for s in STAGES)
    return "\n".join([
        f"stages ({' / '.join(STAGES)}) [ms], {f['inputs']} probe inputs:",
        f"  all p50: {row(f['all_p50_ms'])}; steps run by {f['all_triggers']}",
        f"  slowest {100 * f['slow_share']:g}%: p50 {row(f['slow_p50_ms'])}; p90 {row(f['slow_p90_ms'])}; "
        f"steps run by {f['slow_triggers']}; {f['slow_other_inputs_after_probe']:.1f} inputs received "
        f"between the probe and its step (mean)",
        f"  node at the probe's publish: all {f['all_busy_at_publish']}; slowest {f['slow_busy_at_publish']}, "
        f"callback time left p50 {f['slow_busy_left_p50_ms']:.3f} ms"])
