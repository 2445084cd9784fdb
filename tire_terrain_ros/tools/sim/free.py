"""Free-running: the rover in real time on the system clock, the node on its own clock.

The rover steps MuJoCo every 1/rate_hz of wall time with the latest wrenches, carried to
the present by :class:`.latency.LatencyCompensation`, and publishes the hub state every
``state_divisor`` steps. After each step it takes the callbacks that came in, even when
the step is late; when it falls more than ``FREE_MAX_BEHIND_STEPS`` behind (a process
descheduled on a busy machine), the schedule moves on from now instead of running the
missed steps in a burst, and the lost time is reported as ``slipped_s``.
"""
from __future__ import annotations

import threading
import time
from typing import Protocol

import numpy as np
from rclpy.executors import Executor

from ...model import TireParams
from ...ros.node_params import NodeConfig

from .errors import BridgeError
from .latency import LatencyCompensation
from .rover import HubState, Rover
from .settings import Settings
from .trace import Trace

_NS = 1_000_000_000
#: Free-running: the node's wrenches must come from this long after the rover's first state [s].
FREE_WARM_UP_S = 0.2
#: Free-running: callbacks taken after every step, and the lag after which the schedule moves on.
FREE_DRAIN, FREE_MAX_BEHIND_STEPS = 8, 5


class FreeBridge(Protocol):
    """What the free-running loop uses of :class:`~.bridge.RoverBridge` (which imports this module)."""

    cfg: NodeConfig
    settings: Settings
    rover: Rover
    tires: list[TireParams]
    trace: Trace
    dt_ns: int
    wrench: np.ndarray  # (4, 6) the last wrench per wheel
    wrench_ns: np.ndarray  # (4,) its stamp [ns], -1 before the first
    failure: str | None

    def publish_state(self, stamp_ns: int) -> HubState: ...

    def _record(self, hubs: HubState, t_s: float, wait_s: float, bridge_s: float) -> None: ...

    def _physics(self, t_s: float, wrench: np.ndarray | None = None) -> None: ...


def warm_up(bridge: FreeBridge, executor: Executor, stop: threading.Event) -> None:
    """Hold the rover still, publishing its state, until the node's wrenches come from steps
    after it had that state (``FREE_WARM_UP_S`` past the first publication).

    Raises:
        BridgeError: not within ``start_timeout_s``.
    """
    first = time.time_ns()
    end = time.monotonic() + bridge.settings.start_timeout_s
    while not stop.is_set():
        bridge.publish_state(time.time_ns())
        if np.all(bridge.wrench_ns > first + int(FREE_WARM_UP_S * _NS)):
            return
        if time.monotonic() > end:
            raise BridgeError(f"no wrenches of every wheel for the rover's state within "
                              f"{bridge.settings.start_timeout_s:g} s: is the node running on the system clock?")
        pause = time.monotonic() + 0.01
        while (left := pause - time.monotonic()) > 0.0:
            executor.spin_once(timeout_sec=left)


def run_free(bridge: FreeBridge, executor: Executor, stop: threading.Event) -> None:
    """Step in real time on the system clock, with the latest wrenches carried to the
    present by :class:`.latency.LatencyCompensation`."""
    s = bridge.settings
    carry = LatencyCompensation(bridge.tires)
    steps = round(s.scenario.duration_s * bridge.cfg.rate_hz) if s.scenario.duration_s else None
    warm_up(bridge, executor, stop)
    bridge._record(bridge.publish_state(time.time_ns()), 0.0, 0.0, 0.0)
    k, overruns, slipped_s = 0, 0, 0.0
    wall0, cpu0, clock0 = time.perf_counter(), time.process_time(), time.time()
    start = time.monotonic_ns()
    while (steps is None or k < steps) and not stop.is_set():
        began = time.perf_counter()
        now = bridge.rover.hubs()
        carry.remember(time.time_ns(), now.height_m)
        received = carry.carry(bridge.wrench, bridge.wrench_ns)
        bridge._physics(k * bridge.rover.dt_s, received)
        k += 1
        hubs = bridge.publish_state(time.time_ns()) if k % s.state_divisor == 0 else bridge.rover.hubs()
        worked = time.perf_counter()
        for _ in range(FREE_DRAIN):  # the wrenches that came in, even when the step is late
            executor.spin_once(timeout_sec=0.0)
        due = start + k * bridge.dt_ns
        behind = time.monotonic_ns() - due
        if behind > 0:
            overruns += 1
            if behind > FREE_MAX_BEHIND_STEPS * bridge.dt_ns:  # descheduled: go on from now, no burst
                start += behind
                slipped_s += behind / _NS
        while (left := due - time.monotonic_ns()) > 0:
            executor.spin_once(timeout_sec=left / _NS)
        if bridge.failure:
            raise BridgeError(bridge.failure)
        bridge._record(hubs, k * bridge.rover.dt_s, time.perf_counter() - worked, worked - began)
    wall = time.perf_counter() - wall0
    bridge.trace.meta.update(wall_time_s=wall, real_time_factor=(k * bridge.rover.dt_s / wall) if wall > 0 else None,
                             overruns=overruns, slipped_s=slipped_s, loop_cpu_s=time.process_time() - cpu0,
                             loop_wall_clock_s=(clock0, time.time()))
