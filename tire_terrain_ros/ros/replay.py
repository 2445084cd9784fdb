"""``tire-terrain replay``: re-run a recorded bag's inputs through the model, offline or live.

Offline, the recorded inputs go to :class:`~.stepper.Stepper` in the order the node
handled them (the node writes its bag as it goes, so the MCAP file order is that order),
at their recorded receipt times, and the model steps at the recorded step times; the
recomputed wrenches and phases are compared with the recorded ones and written, with the
inputs, to a new bag. A bag recorded from the node's start with ``publish_divisor`` 1 is
reproduced exactly. Live, the inputs and a ``/clock`` are published in recorded timing
to a running node with ``use_sim_time``.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader

from ..model import INF, VARIANTS
from ..model.config import TIRE_PREFIX, ConfigError, read_params_file
from . import messages as m
from .bagio import ReaderError, bag_files, bag_topics
from .node_params import NodeConfig, read_config, tire_defaults
from .stepper import Stepper

#: Key of the node's schedule start in its ``/diagnostics`` stepping status.
START_KEY = "schedule_start_ns"
_NS = 1_000_000_000


class ReplayError(ValueError):
    """The bag and the configuration do not fit together; the message says how."""


# -- configuration and bag ------------------------------------------------------------------


def node_config(flat: dict[str, Any]) -> NodeConfig:
    """The node's configuration from a flat parameter mapping, with the node's declared defaults."""
    values: dict[str, Any] = {f"{TIRE_PREFIX}{k}": v for k, v in tire_defaults().items()}
    for key in VARIANTS.get(flat.get(f"{TIRE_PREFIX}variant", ""), ()):
        values[f"{TIRE_PREFIX}{key}"] = INF
    values.update(flat)
    return read_config(values)


def config_path(bag: Path, config: str | None) -> Path:
    """``config``, else ``params.yaml`` in the bag folder, else the bundled default."""
    if config:
        return Path(config)
    if (bag / "params.yaml").is_file():
        return bag / "params.yaml"
    from ..cli import default_config

    return Path(default_config())


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else f"/{topic}"


@dataclass(frozen=True)
class Route:
    """What a recorded topic is to the node: an input (joint, twist, height) or an output."""

    kind: str  # joint | twist | height | wrench | phases
    wheel: str | None
    msg_type: type


def routes(cfg: NodeConfig) -> dict[str, Route]:
    """The node's input and output topics (absolute names) for ``cfg``."""
    from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import UInt8MultiArray

    out = {_absolute(cfg.joint_states_topic): Route("joint", None, JointState)}
    for w in cfg.wheels:
        out[_absolute(w.twist_topic)] = Route("twist", w.name, TwistStamped)
        if w.height_topic:
            out[_absolute(w.height_topic)] = Route("height", w.name,
                                                   Odometry if w.height_source == "odometry" else PoseStamped)
        out[_absolute(w.wrench_topic)] = Route("wrench", w.name, WrenchStamped)
        out[_absolute(w.phase_topic)] = Route("phases", w.name, UInt8MultiArray)
    return out


@dataclass(frozen=True)
class Channel:
    topic: str
    type_name: str
    qos: list[dict[str, Any]]


def file_order(bag: Path, topics: set[str] | None = None) -> Iterator[tuple[Channel, int, bytes]]:
    """Messages of a bag in the order they were written: (channel, log time, CDR bytes).

    Raises:
        ReaderError: missing, non-MCAP, truncated or corrupt file.
    """
    bag_topics(bag)  # checks every file is a complete MCAP file
    for path in bag_files(bag):
        channels: dict[int, Channel] = {}
        try:
            with path.open("rb") as stream:
                for schema, channel, message in SeekingReader(stream).iter_messages(log_time_order=False):
                    if topics is not None and channel.topic not in topics:
                        continue
                    known = channels.get(channel.id)
                    if known is None:
                        qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]")
                        known = channels[channel.id] = Channel(channel.topic, schema.name if schema else "",
                                                               qos if isinstance(qos, list) else [])
                    yield known, message.log_time, message.data
        except (McapError, EOFError, ValueError, yaml.YAMLError) as exc:
            raise ReaderError(f"{path}: corrupt MCAP data ({exc})") from None
        except OSError as exc:
            raise ReaderError(f"cannot read {path}: {exc}") from None


def schedule_starts(bag: Path) -> tuple[list[int], float | None]:
    """The node's schedule starts (in order) and its rate, from the recorded ``/diagnostics``."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    starts: list[int] = []
    rate_hz = None
    if "/diagnostics" not in bag_topics(bag):
        return starts, rate_hz
    for _, _, data in file_order(bag, {"/diagnostics"}):
        for status in deserialize_message(data, DiagnosticArray).status:
            kv = m.diagnostic_values(status)
            start = kv.get(START_KEY, "none")
            if start != "none" and (not starts or int(start) != starts[-1]):
                starts.append(int(start))
            if "rate_hz" in kv:
                rate_hz = float(kv["rate_hz"])
    return starts, rate_hz


# -- offline --------------------------------------------------------------------------------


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

    def as_dict(self) -> dict[str, Any]:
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
                 writer: Any) -> None:
        self.cfg = cfg
        self.stepper = Stepper(cfg.wheels, cfg.rate_hz, cfg.publish_divisor, cfg.phase_divisor)
        self.result = result
        self.writer = writer
        self.period_ns = Fraction(_NS) / Fraction(cfg.rate_hz)
        self.starts = deque(starts)
        self.pending: int | None = self.starts.popleft() if self.starts else self._inferred_start(first_output_ns)
        self.jumped = False
        self.started = False
        self.current: dict[str, tuple[float, float, float, np.ndarray]] = {}
        self.handlers: dict[str, Callable[[str | None, Any, int], list[Any]]] = {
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
            self.current = {wheel.cfg.name: (fx, fz, ty, codes.copy())
                            for wheel, fx, fz, ty, codes in self.stepper.outputs()}

    def on_input(self, channel: Channel, route: Route, t_ns: int, data: bytes) -> None:
        from rclpy.serialization import deserialize_message

        self._time_seen(t_ns)
        if self.started:
            self._run_unpublished(t_ns)
        self.result.inputs += 1
        try:
            msg = deserialize_message(data, route.msg_type)
        except Exception as exc:  # as the node: a payload that is not this type is dropped
            self.stepper.drop_malformed(f"{channel.topic}: cannot deserialize ({exc})")
            self.result.dropped += 1
        else:
            self.result.dropped += len(self.handlers[route.kind](route.wheel, msg, t_ns))
        if self.writer is not None:
            self.writer.write_raw(channel.topic, data, t_ns)

    def on_output(self, channel: Channel, route: Route, t_ns: int, data: bytes) -> None:
        from rclpy.serialization import deserialize_message

        self._time_seen(t_ns)
        self._run_to(t_ns)
        fx, fz, ty, codes = self.current[route.wheel]
        recorded = deserialize_message(data, route.msg_type)
        topic, result = channel.topic, self.result
        if route.kind == "wrench":
            w = recorded.wrench
            for name, rec, new in (("force.x", w.force.x, fx), ("force.z", w.force.z, fz),
                                   ("torque.y", w.torque.y, ty)):
                result.diff(topic, name).add(rec, new, t_ns)
            frame = next(c.frame_id for c in self.cfg.wheels if c.name == route.wheel)
            if recorded.header.frame_id != frame and len(result.warnings) < 20:
                result.warnings.append(f"{topic}: recorded frame {recorded.header.frame_id!r}, configured {frame!r}")
            replayed: Any = m.wrench(t_ns, frame, fx, fz, ty)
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
    for _, t_ns, _ in file_order(bag, outputs):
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
    from .recording import BagWriter

    bag, path, cfg, topics, table = _open(bag, config)
    outputs = {t for t, r in table.items() if r.kind in ("wrench", "phases") and t in topics}
    missing = [t for t, r in table.items() if r.kind == "wrench" and t not in topics]
    if missing:
        raise ReplayError(f"bag {bag} lacks the outputs {missing} of {path}'s wheels; recorded topics: "
                          f"{sorted(topics)}; pass the node's parameter file with --config")
    starts, rate_hz = schedule_starts(bag)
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
    if cfg.publish_divisor > 1:
        result.warnings.append(f"publish_divisor {cfg.publish_divisor}: unpublished steps are placed by time, "
                               "so an input arriving just after one of them can land a step early")
    writer = None
    if write:
        result.out = Path(out) if out else bag.with_name(bag.name + "_replay")
        writer = BagWriter(result.out, overwrite=overwrite, custom_data={"replay_of": str(bag)})
    try:
        replayer = _Offline(cfg, result, starts, first_output, writer)
        added: set[str] = set()
        for channel, t_ns, data in file_order(bag):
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


# -- live -----------------------------------------------------------------------------------


@dataclass
class LiveResult:
    """What a live replay published and how many wrenches the node answered with."""

    published: int = 0
    clock_ticks: int = 0
    wrenches: int = 0
    duration_s: float = 0.0
    bag_span_s: float = 0.0

    def format(self, rate: float) -> str:
        return (f"published {self.published} inputs and {self.clock_ticks} /clock ticks over {self.duration_s:.2f} s "
                f"({self.bag_span_s:.2f} s of bag time at rate {rate:g}); the node answered with "
                f"{self.wrenches} wrenches")


def replay_live(bag: str | Path, config: str | None = None, rate: float = 1.0, clock_period_s: float = 0.002,
                wait_s: float = 10.0, tail_s: float = 0.3) -> LiveResult:
    """Publish a bag's inputs and a ``/clock`` over DDS in recorded timing, scaled by ``rate``.

    The clock is the recorded receipt time: it is published before every input and at
    least every ``clock_period_s`` of bag time, so a node with ``use_sim_time`` steps as
    it did. Wrenches the node publishes meanwhile are counted.

    Raises:
        ReaderError, ReplayError: as :func:`replay_offline`; ReplayError also when no node
            subscribes within ``wait_s``.
    """
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    if not rate > 0.0:
        raise ReplayError(f"--rate must be > 0, got {rate}")
    bag, path, cfg, topics, table = _open(bag, config)
    wanted = {t: r for t, r in table.items() if r.kind in ("joint", "twist", "height")}
    inputs = {t: r for t, r in wanted.items() if t in topics}
    if not inputs:
        raise ReplayError(f"bag {bag} holds none of the inputs {sorted(wanted)} of {path}")
    result = LiveResult()
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("tire_terrain_replay", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        qos = QoSProfile(depth=100)
        pubs = {t: node.create_publisher(r.msg_type, t, qos) for t, r in inputs.items()}
        clock_pub = node.create_publisher(Clock, "/clock", qos)
        for w in cfg.wheels:
            node.create_subscription(WrenchStamped, _absolute(w.wrench_topic),
                                     lambda msg: setattr(result, "wrenches", result.wrenches + 1), 100)
        end = time.monotonic() + wait_s
        waiting = [p for p in (*pubs.values(), clock_pub) if p.get_subscription_count() == 0]
        while waiting and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            waiting = [p for p in waiting if p.get_subscription_count() == 0]
        if waiting:
            raise ReplayError(f"no subscriber on {sorted(p.topic_name for p in waiting)} after {wait_s:g} s: is the "
                              "node running (with use_sim_time) in this ROS_DOMAIN_ID?")
        period_ns = max(1, int(clock_period_s * _NS))
        t0_ns: int | None = None
        wall0 = time.monotonic()
        last_clock = -1

        def wait_until(t_ns: int) -> None:
            target = wall0 + (t_ns - t0_ns) / _NS / rate
            while (left := target - time.monotonic()) > 0.0:
                executor.spin_once(timeout_sec=min(left, 0.005))

        def tick(t_ns: int) -> None:
            nonlocal last_clock
            if t_ns <= last_clock:
                return
            wait_until(t_ns)
            clock_pub.publish(Clock(clock=m.to_stamp(t_ns)))
            last_clock = t_ns
            result.clock_ticks += 1

        t_ns = 0
        for channel, log_ns, data in file_order(bag, set(inputs)):
            if t0_ns is None:
                t0_ns = log_ns
            t_ns = max(log_ns, t_ns)
            while last_clock >= 0 and last_clock + period_ns < t_ns:
                tick(last_clock + period_ns)
            tick(t_ns)
            pubs[channel.topic].publish(bytes(data))
            result.published += 1
        if t0_ns is not None:
            result.bag_span_s = (t_ns - t0_ns) / _NS
            stop = t_ns + int(tail_s * rate * _NS)
            while last_clock + period_ns <= stop:
                tick(last_clock + period_ns)
            result.duration_s = time.monotonic() - wall0
        end = time.monotonic() + tail_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return result


# -- command --------------------------------------------------------------------------------


def run(args: Any) -> int:
    """The ``replay`` command; exit 0 = reproduced (or published), 1 = differences, 2 = error."""
    import json
    import sys

    from .recording import RecordingError

    if args.live and args.out:
        print("tire-terrain replay: --out is for the offline replay; --live only publishes", file=sys.stderr)
        return 2
    try:
        if args.live:
            print(replay_live(args.bag, args.replay_config, rate=args.rate).format(args.rate))
            return 0
        result = replay_offline(args.bag, args.replay_config, args.out, overwrite=args.overwrite)
    except (ReaderError, ReplayError, RecordingError) as exc:
        print(f"tire-terrain replay: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result.as_dict(), indent=2) if args.json else result.format())
    return 1 if result.max_rel > args.tolerance else 0


def _open(bag: str | Path, config: str | None) -> tuple[Path, Path, Any, dict[str, str], dict[str, Any]]:
    """The bag, its node configuration (file, parsed), its topics and the node's topic routes."""
    bag = Path(bag)
    path = config_path(bag if bag.is_dir() else bag.parent, config)
    try:
        cfg = node_config(read_params_file(path))
    except (ConfigError, ValueError) as exc:
        raise ReplayError(f"configuration {path}: {exc}") from None
    return bag, path, cfg, bag_topics(bag), routes(cfg)
