"""The node benchmark's stage breakdown on a made-up trace whose stage times are known."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tire_terrain_ros.tools.bench_node.driver import PROBE_LEVELS, WHEELS
from tire_terrain_ros.tools.bench_node.figures import Received
from tire_terrain_ros.tools.bench_node.stages import stage_figures

MS = 1_000_000
LOADS = [1000.0 * f for f in PROBE_LEVELS]


def test_stages_are_the_differences_of_the_stamps_and_the_slowest_input_is_found(tmp_path: Path) -> None:
    count, slow_k = 50, 17
    published = [1_000 * MS + 5 * MS * k for k in range(count)]
    transport = [2.0 * MS if k == slow_k else 0.1 * MS for k in range(count)]
    received = [int(p + t) for p, t in zip(published, transport)]
    begin = [r + 50_000 for r in received]
    publish = [b + 200_000 for b in begin]
    arrival = [w + 70_000 for w in publish]
    due = [p + MS for p in published]
    probe = [(p, k % len(LOADS)) for k, p in enumerate(published)]
    rx = {w: Received() for w in WHEELS}
    rx[WHEELS[3]] = Received(stamps=due, arrivals=arrival, loads=[LOADS[k % len(LOADS)] for k in range(count)])
    driver = SimpleNamespace(received=rx, probe=probe, probe_stamps=published)
    trace = tmp_path / "trace.npz"
    np.savez(trace, topics=np.array([f"/{WHEELS[3]}/hub_pose"]), input_ns=np.array(received),
             input_topic=np.zeros(count, dtype=np.int64), input_stamp_ns=np.array(published),
             busy_begin_ns=np.array(received), busy_end_ns=np.array(publish),
             busy_kind=np.full(count, 3), step_due_ns=np.array(due), step_begin_ns=np.array(begin),
             step_publish_ns=np.array(publish), step_trigger=np.zeros(count, dtype=np.int64))
    f = stage_figures(driver, LOADS, (published[0], published[-1]), trace)
    assert f["inputs"] == count
    assert f["all_p50_ms"] == pytest.approx({"transport_in": 0.1, "wait": 0.05, "step": 0.2, "back": 0.07})
    assert f["slow_p50_ms"]["transport_in"] == pytest.approx(2.0)  # the one input in the slowest 2 %
    assert f["all_triggers"] == {"probe": count, "other_input": 0, "timer": 0}
    assert f["all_busy_at_publish"]["idle"] == count  # each published before the node took it
