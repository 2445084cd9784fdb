"""The node with time stamps at each stage of an input's way to its wrench, for ``bench --node --stages``.

``python -m tire_terrain_ros.tools.bench_node.traced_node --ros-args ...`` runs the node
(with the spoke model, or with :class:`~.null_model.NullWheels` when the environment
variable :data:`MODEL_ENV` is ``null``) and writes, when it closes, to the ``.npz`` file
named by :data:`TRACE_ENV`:

- ``input_ns``, ``input_topic``, ``input_stamp_ns``: host clock (``time.time_ns``,
  CLOCK_REALTIME, shared with the driver) at the receipt of every input message (when its
  callback starts), the index of its topic in ``topics`` and its header stamp (which
  tells the driver's messages apart);
- ``busy_begin_ns``, ``busy_end_ns``, ``busy_kind``: every callback of the node (0 an
  input, 1 the step timer, 2 the diagnostics timer, 3 an input that ran a lock-step step), so that a wait for the executor can
  be put on what held it;
- ``step_due_ns``, ``step_begin_ns``, ``step_publish_ns``, ``step_trigger``: per step, its
  due time (its wrenches' stamp), the clock when the model step starts and when the probe
  wheel's wrench has been handed to the middleware, and the index of the input topic
  whose callback ran the step (-1: the step timer).

The stamps live in a subclass in the benchmark's package: the node users run has none
of this code and pays nothing for it.
"""
from __future__ import annotations

import os
import struct
import sys
import time
from typing import Callable

import numpy as np

from ...model import SpokeWheels
from ...ros.node import NODE_NAME, TireTerrainNode
from ...ros.spin import run
from .driver import WHEELS
from .null_model import NullWheels

#: Environment variable naming the ``.npz`` file the trace is written to.
TRACE_ENV = "TIRE_TERRAIN_BENCH_TRACE"
#: Environment variable choosing the model: ``spoke`` (default) or ``null``.
MODEL_ENV = "TIRE_TERRAIN_BENCH_MODEL"


class _TracedPublisher:
    """A publisher that notes the clock after each publish (the probe wheel's wrench)."""

    def __init__(self, pub: object, out: list[int]) -> None:
        self._pub, self._out = pub, out
        self.topic_name = pub.topic_name  # type: ignore[attr-defined]

    def publish(self, data: object) -> None:
        self._pub.publish(data)  # type: ignore[attr-defined]
        self._out.append(time.time_ns())


class TracedNode(TireTerrainNode):
    """:class:`~tire_terrain_ros.ros.node.TireTerrainNode` noting the clock at receipt, step and publish."""

    def __init__(self, model_factory: Callable[..., SpokeWheels]) -> None:
        super().__init__(model_factory=model_factory)
        self.topics: list[str] = []
        self._input_ns: list[int] = []
        self._input_topic: list[int] = []
        self._input_stamp: list[int] = []
        self._busy: list[tuple[int, int, int]] = []
        self._step_begin: list[int] = []
        self._step_due: list[int] = []
        self._step_trigger: list[int] = []
        self._publish_ns: list[int] = []
        self._current = -1  # topic index of the input callback running, -1 outside one
        ports = self._ports[WHEELS[3]]
        ports.wrench_pub = _TracedPublisher(ports.wrench_pub, self._publish_ns)  # type: ignore[assignment]
        loop = self._loop
        step = loop._step

        def traced_step() -> int:
            self._step_begin.append(time.time_ns())
            self._step_trigger.append(self._current)
            due = step()
            self._step_due.append(due)
            return due
        loop._step = traced_step  # type: ignore[method-assign]

    def _on_step(self) -> None:
        began = time.time_ns()
        super()._on_step()
        self._busy.append((began, time.time_ns(), 1))

    def _on_diagnostics(self) -> None:
        began = time.time_ns()
        super()._on_diagnostics()
        self._busy.append((began, time.time_ns(), 2))

    def _on_input(self, topic, msg_type, data, handler) -> None:  # type: ignore[no-untyped-def, override]
        now = time.time_ns()
        sec, nanosec = struct.unpack_from("<iI", data, 4) if len(data) >= 12 else (0, 0)
        self._input_stamp.append(sec * 1_000_000_000 + nanosec)
        try:
            index = self.topics.index(topic)
        except ValueError:
            index = len(self.topics)
            self.topics.append(topic)
        self._input_ns.append(now)
        self._input_topic.append(index)
        self._current = index
        steps = len(self._step_begin)
        try:
            super()._on_input(topic, msg_type, data, handler)
        finally:
            self._current = -1
            self._busy.append((now, time.time_ns(), 0 if len(self._step_begin) == steps else 3))

    def close(self) -> None:
        super().close()
        path = os.environ.get(TRACE_ENV)
        if not path:
            return
        n = min(len(self._step_due), len(self._publish_ns))  # a step may have been cut off by the end
        np.savez(path, topics=np.array(self.topics), input_ns=np.array(self._input_ns, dtype=np.int64),
                 input_topic=np.array(self._input_topic, dtype=np.int64),
                 input_stamp_ns=np.array(self._input_stamp, dtype=np.int64),
                 busy_begin_ns=np.array([b[0] for b in self._busy], dtype=np.int64),
                 busy_end_ns=np.array([b[1] for b in self._busy], dtype=np.int64),
                 busy_kind=np.array([b[2] for b in self._busy], dtype=np.int64),
                 step_due_ns=np.array(self._step_due[:n], dtype=np.int64),
                 step_begin_ns=np.array(self._step_begin[:n], dtype=np.int64),
                 step_publish_ns=np.array(self._publish_ns[:n], dtype=np.int64),
                 step_trigger=np.array(self._step_trigger[:n], dtype=np.int64))


def main(args: list[str] | None = None) -> int:
    """The traced node until SIGINT or SIGTERM."""
    factory = NullWheels if os.environ.get(MODEL_ENV) == "null" else SpokeWheels
    return run(lambda: TracedNode(factory), NODE_NAME, args, end_process=True)


if __name__ == "__main__":
    sys.exit(main())
