"""``tire-terrain replay``: re-run a recorded bag's inputs through the model, offline.

The recorded inputs go to the node's :class:`~tire_terrain_ros.ros.stepper.Stepper` in
the order the node handled them (the node writes its bag as it goes, so the MCAP file
order is that order), at their recorded receipt times, and the model steps at the
recorded step times; the recomputed wrenches and phases are compared with the recorded
ones and written, with the inputs, to a new bag. A bag recorded from the node's start
with ``publish_divisor`` 1 is reproduced exactly.

The replay is a tool over the ROS layer rather than part of it: the node never runs it,
and it reuses the node's stepping, configuration and bag code unchanged, which is what
makes the reproduction exact.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Callable

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message
from std_msgs.msg import UInt8MultiArray

from ...bag import BagWriter, Channel, cdr, write_order
from ...jsontypes import JSONObject
from ...ros import messages as m
from ...ros.diagnostics import MAX_SUBSTEPS_KEY, format_substep_limits
from ...ros.node import NODE_NAME
from ...ros.node_params import NodeConfig
from ...ros.inputs import Drops
from ...ros.stepper import Stepper
from .routes import ReplayError, Route, open_bag, schedule_starts

_NS = 1_000_000_000


@dataclass
class FieldDiff:
    """Largest difference of one output field; ``rel`` is relative to the field's largest recorded magnitude."""

    topic: str
    field: str
    count: int = 0
    max_abs: float = 0.0
    max_recorded: float = 0.0
    at_ns: int | None = None
    differing: int = 0  # messages with any difference

    @property
    def rel(self) -> float:
        if self.max_abs == 0.0:
            return 0.0
        return self.max_abs / self.max_recorded if self.max_recorded > 0.0 else math.inf

    def add(self, recorded: float, replayed: float, t_ns: int) -> None:
        same = recorded == replayed or (math.isnan(recorded) and math.isnan(replayed))
        diff = 0.0 if same else abs(recorded - replayed)
        if math.isnan(diff):
            diff = math.inf
        self.count += 1
        self.max_recorded = max(self.max_recorded, abs(recorded))
        if diff > 0.0:
            self.differing += 1
        if diff > self.max_abs:
            self.max_abs, self.at_ns = diff, t_ns


@dataclass
class ReplayResult:
    """What an offline replay did and how far its outputs are from the recorded ones."""

    bag: Path
    config: Path
    out: Path | None
    rate_hz: float
    wheels: list[str]
    steps: int = 0
    skipped_steps: int = 0
    inputs: int = 0
    dropped: int = 0
    model_errors: int = 0
    diffs: dict[tuple[str, str], FieldDiff] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def diff(self, topic: str, name: str) -> FieldDiff:
        return self.diffs.setdefault((topic, name), FieldDiff(topic, name))

    @property
    def max_abs(self) -> float:
        return max((d.max_abs for d in self.diffs.values()), default=0.0)

    @property
    def max_rel(self) -> float:
        return max((d.rel for d in self.diffs.values()), default=0.0)

    def as_dict(self) -> JSONObject:
        return {"bag": str(self.bag), "config": str(self.config), "out": str(self.out) if self.out else None,
                "rate_hz": self.rate_hz, "wheels": self.wheels, "steps": self.steps,
                "skipped_steps": self.skipped_steps, "inputs": self.inputs, "dropped": self.dropped,
                "model_errors": self.model_errors, "warnings": self.warnings,
                "diffs": [{"topic": d.topic, "field": d.field, "messages": d.count, "max_abs": d.max_abs,
                           "max_rel": d.rel, "differing": d.differing, "at_ns": d.at_ns}
                          for d in self.diffs.values()]}

    def format(self) -> str:
        lines = [f"replayed {self.bag} with {self.config}: {len(self.wheels)} wheel(s) at {self.rate_hz:g} Hz, "
                 f"{self.steps} steps ({self.skipped_steps} skipped), {self.inputs} inputs "
                 f"({self.dropped} dropped), {self.model_errors} refused model steps"]
        lines += [f"warning: {w}" for w in self.warnings]
        lines.append(f"{'topic':32} {'field':9} {'messages':>8} {'max abs':>10} {'max rel':>10} {'differ':>7}")
        for d in self.diffs.values():
            lines.append(f"{d.topic:32} {d.field:9} {d.count:8d} {d.max_abs:10.3g} {d.rel:10.3g} {d.differing:7d}")
        if not self.diffs:
            lines.append("(no recorded outputs to compare)")
        lines.append("max rel = largest |recorded - replayed| / largest |recorded| of the field; phases: spokes")
        if self.out is not None:
            lines.append(f"wrote {self.out} (recorded inputs + recomputed outputs)")
        return "\n".join(lines)


class _Offline:
    """Feeds one bag's messages, in file order, to a stepper and compares its outputs."""

    def __init__(self, cfg: NodeConfig, result: ReplayResult, starts: list[int], first_output_ns: int | None,
                 writer: BagWriter | None) -> None:
        self.cfg = cfg
        self.stepper = Stepper(cfg.wheels, cfg.rate_hz, cfg.publish_divisor, cfg.phase_divisor, cfg.limits)
        self.result = result
        self.writer = writer
        self.period_ns = Fraction(_NS) / Fraction(cfg.rate_hz)
        self.starts = deque(starts)
        self.pending: int | None = self.starts.popleft() if self.starts else self._inferred_start(first_output_ns)
        self.jumped = False
        self.started = False
        self.current: dict[str, tuple[float, float, float, np.ndarray]] = {}
        self.handlers: dict[str, Callable[[str | None, object, int], Drops]] = {
            "joint": lambda wheel, msg, now: self.stepper.joint_state(msg, now),
            "twist": lambda wheel, msg, now: self.stepper.twist(wheel, msg, now),
            "height": lambda wheel, msg, now: self.stepper.height(wheel, msg, now),
        }

    def _inferred_start(self, first_output_ns: int | None) -> int | None:
        """Without a recorded schedule start: the one before the first output, assuming no skipped step."""
        if first_output_ns is None:
            return None
        return first_output_ns - round(self.cfg.publish_divisor * self.period_ns)

    def _time_seen(self, t_ns: int) -> None:
        """Start (or restart) the schedule once the bag's time passes it; notice the clock going back.

        The node starts its schedule in a timer callback at the start time: an input received
        earlier was handled before, a later one after (an equal one, on sim time only, is taken
        as before).
        """
        sched = self.stepper.schedule
        if self.started and self.pending is None and t_ns < sched.time_ns(sched.index):
            self.jumped = True
            self.pending = self.starts.popleft() if self.starts else None
            if self.pending is None:
                self.started = False  # _run_to infers the restart from the next output
                self.result.warnings.append(f"clock went back at {t_ns} ns without a recorded new schedule "
                                            "start; the restart is inferred from the next output")
        if self.pending is not None and t_ns > self.pending:
            self.stepper.start(self.pending, clock_jumped_back=self.jumped)
            self.pending, self.started, self.current = None, True, {}

    def _run_unpublished(self, t_ns: int) -> None:
        """With a publish divisor: run the unpublished steps due by ``t_ns`` (the node is taken as punctual)."""
        sched, divisor = self.stepper.schedule, self.cfg.publish_divisor
        while divisor > 1 and (sched.index + 1) % divisor and sched.time_ns(sched.index + 1) <= t_ns:
            self._step()

    def _step(self) -> None:
        res = self.stepper.step()
        self.result.steps += 1
        self.result.model_errors += len(res.errors)
        self.current = {}

    def _run_to(self, t_ns: int) -> None:
        """Step up to the step published at ``t_ns``."""
        sched = self.stepper.schedule
        if not self.started:
            if self.pending is None:
                self.pending = self._inferred_start(t_ns)
            self._time_seen(t_ns)
        k = sched.index_at(t_ns)
        if k <= 0:
            raise ReplayError(f"recorded output at {t_ns} ns is not on the step grid start + k/{self.cfg.rate_hz:g} Hz "
                              f"(start {sched.start_ns} ns): is {self.result.config} the node's configuration?")
        if k < sched.index:
            raise ReplayError(f"recorded output at {t_ns} ns comes after step {sched.index}, at "
                              f"{sched.time_ns(sched.index)} ns")
        if self.cfg.publish_divisor == 1 and k - 1 > sched.index:
            gap = k - 1 - sched.index  # every step run is published: a gap is skipped steps
            sched.skip(gap)
            self.result.skipped_steps += gap
        while sched.index < k:
            self._step()
        if not self.current:
            self.current = {out.wheel.cfg.name: (out.wrench, out.phase.copy()) for out in self.stepper.outputs()}

    def on_input(self, channel: Channel, route: Route, t_ns: int, data: bytes) -> None:
        self._time_seen(t_ns)
        if self.started:
            self._run_unpublished(t_ns)
        self.result.inputs += 1
        try:
            msg = cdr.deserialize(data, route.msg_type)
        except Exception as exc:  # noqa: BLE001 - as the node: a payload that is not this type is dropped
            self.stepper.drop_malformed(f"{channel.topic}: cannot deserialize ({exc})")
            self.result.dropped += 1
        else:
            self.result.dropped += len(self.handlers[route.kind](route.wheel, msg, t_ns))
        if self.writer is not None:
            self.writer.write_raw(channel.topic, data, t_ns)

    def on_output(self, channel: Channel, route: Route, t_ns: int, data: bytes) -> None:
        self._time_seen(t_ns)
        self._run_to(t_ns)
        values, codes = self.current[route.wheel]
        recorded = deserialize_message(data, route.msg_type)
        topic, result = channel.topic, self.result
        if route.kind == "wrench":
            w = recorded.wrench
            for name, rec, new in zip(m.WRENCH_FIELDS, (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                                                        w.torque.z), values):
                result.diff(topic, name).add(rec, new, t_ns)
            frame = next(c.frame_id for c in self.cfg.wheels if c.name == route.wheel)
            if recorded.header.frame_id != frame and len(result.warnings) < 20:
                result.warnings.append(f"{topic}: recorded frame {recorded.header.frame_id!r}, configured {frame!r}")
            replayed: WrenchStamped | UInt8MultiArray = m.wrench(t_ns, frame, values)
        else:
            rec_codes = np.frombuffer(bytes(recorded.data), dtype=np.uint8)
            if rec_codes.size != codes.size:
                raise ReplayError(f"{topic}: {rec_codes.size} spokes recorded, {codes.size} configured")
            d = result.diff(topic, "spokes")
            differing = int(np.count_nonzero(rec_codes != codes))
            d.count += 1
            d.max_recorded = float(codes.size)
            if differing:
                d.differing += 1
                if differing > d.max_abs:
                    d.max_abs, d.at_ns = float(differing), t_ns
            replayed = m.phases(codes)
        if self.writer is not None:
            self.writer.write(topic, replayed, t_ns)


def _first_output_ns(bag: Path, outputs: set[str]) -> int | None:
    for _, t_ns, _ in write_order(bag, outputs):
        return t_ns
    return None


def replay_offline(bag: str | Path, config: str | None = None, out: str | Path | None = None,
                   overwrite: bool = False, write: bool = True) -> ReplayResult:
    """Re-run a bag's inputs through the model and compare with its recorded outputs.

    Args:
        bag: bag folder (or MCAP file) recorded by the node.
        config: the node's parameter file (default: see :func:`config_path`).
        out: bag folder for the inputs and recomputed outputs (default ``<bag>_replay``).
        overwrite: replace ``out`` if it exists.
        write: write ``out`` at all.

    Raises:
        ReaderError: the bag cannot be read (missing, truncated, corrupt).
        ReplayError: the bag does not fit the configuration.
        RecordingError: ``out`` cannot be written.
    """
    bag, path, cfg, topics, table = open_bag(bag, config)
    outputs = {t for t, r in table.items() if r.kind in ("wrench", "phases") and t in topics}
    missing = [t for t, r in table.items() if r.kind == "wrench" and t not in topics]
    if missing:
        raise ReplayError(f"bag {bag} lacks the outputs {missing} of {path}'s wheels; recorded topics: "
                          f"{sorted(topics)}; pass the node's parameter file with --config")
    recorded = schedule_starts(bag)
    starts, rate_hz = recorded.starts, recorded.rate_hz
    if rate_hz is not None and f"{rate_hz:.6g}" != f"{cfg.rate_hz:.6g}":
        raise ReplayError(f"bag {bag} was recorded at rate_hz {rate_hz:g}, {path} says {cfg.rate_hz:g}")
    result = ReplayResult(bag, path, None, cfg.rate_hz, [w.name for w in cfg.wheels])
    first_output = _first_output_ns(bag, outputs)
    if starts and first_output is not None:
        late = (first_output - starts[0]) / _NS * cfg.rate_hz - cfg.publish_divisor
        if late > 1.5 * cfg.publish_divisor:
            result.warnings.append(f"the first recorded output is {late:.0f} steps after the node's start: the "
                                   "recording began mid-run, the state then is not in the bag, so the "
                                   "replay starts fresh at the first recorded output")
            starts = []
    limits = {w.name: recorded.max_substeps.get(f"{NODE_NAME}: {w.name}") for w in cfg.wheels}
    if recorded.degraded and None in limits.values():
        result.warnings.append(f"the node cut {recorded.degraded} step(s) to its substep limit, which the bag "
                               "does not record: the replay runs every substep, so it differs from those steps on")
    if cfg.publish_divisor > 1:
        result.warnings.append(f"publish_divisor {cfg.publish_divisor}: unpublished steps are placed by time, "
                               "so an input arriving just after one of them can land a step early")
    writer = None
    if write:
        result.out = Path(out) if out else bag.with_name(bag.name + "_replay")
        writer = BagWriter(result.out, overwrite=overwrite, custom_data={
            "replay_of": str(bag), MAX_SUBSTEPS_KEY: format_substep_limits(limits)})
    try:
        replayer = _Offline(cfg, result, starts, first_output, writer)
        replayer.stepper.set_max_substeps(limits)
        added: set[str] = set()
        for channel, t_ns, data in write_order(bag):
            route = table.get(channel.topic)
            if route is None and channel.topic != "/clock":
                continue  # diagnostics, markers: not recomputed
            if writer is not None and channel.topic not in added:
                writer.add_topic(channel.topic, channel.type_name, channel.qos)
                added.add(channel.topic)
            if route is None:
                if writer is not None:
                    writer.write_raw(channel.topic, data, t_ns)
            elif route.kind in ("wrench", "phases"):
                replayer.on_output(channel, route, t_ns, data)
            else:
                replayer.on_input(channel, route, t_ns, data)
    finally:
        if writer is not None:
            writer.close()
    return result
