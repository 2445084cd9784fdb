"""The node's input-to-model stepping as a class without rclpy: held inputs, fixed-dt steps.

The node (:mod:`.node`) keeps only its ROS handles and steps through this class: each
input message goes to :meth:`Stepper.joint_state`, :meth:`~Stepper.twist` or
:meth:`~Stepper.height` with its receipt time; its step timer calls :meth:`~Stepper.start`
on the first tick and after the clock jumped back, then runs ``schedule.due`` steps
(beyond its catch-up limit ``schedule.skip``), each by :meth:`~Stepper.step`, and
publishes :meth:`~Stepper.outputs` when a step's outputs are due. An offline replay that
feeds the recorded messages in the order the node handled them, at the same receipt
times (``now_ns``), and steps at the recorded step times runs the same code, so it
reproduces the node's outputs bit for bit.

Inputs: the latest valid message of each input is held. Between messages the positions
advance with the held rates from the receipt time (spin with the joint velocity, x and
height with the twist); without a height topic, x and height are integrated from the
twist, starting at ``start_height_m``. Step k falls at start + round(k / rate_hz) in
integer nanoseconds; dt counts skipped steps.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Protocol, Sequence

import numpy as np

from ..model import KinematicsError, SpokeWheels, TireParams
from . import messages as m

KINDS = ("joint", "twist", "height")
_NS = 1_000_000_000


class WheelSettings(Protocol):
    """What the stepper needs of a wheel's configuration (``node_params.WheelConfig``)."""

    name: str
    joint_name: str
    start_height_m: float
    height_topic: str
    tire: TireParams


def _since_s(t_ns: int, ref_ns: int | None) -> float:
    return 0.0 if ref_ns is None else (t_ns - ref_ns) / _NS


@dataclass
class InputTimes:
    """Receipt time and header stamp of the last accepted message of one input."""

    received_ns: int | None = None
    stamp_ns: int = -1

    def age_s(self, now_ns: int) -> float | None:
        return None if self.received_ns is None else max(0.0, (now_ns - self.received_ns) / _NS)


class WheelInputs:
    """Held inputs, drop counters and last kinematics of one wheel."""

    def __init__(self, cfg: WheelSettings) -> None:
        self.cfg = cfg
        self.inputs = {kind: InputTimes() for kind in KINDS}
        self.spin_rad = self.spin_rate_rad_s = self.vx_m_s = self.vz_m_s = 0.0
        self.x_m, self.height_m = 0.0, cfg.start_height_m  # last height input, or the integrated state
        self.position_ref_ns: int | None = None  # time at which x_m, height_m hold (height input)
        self.kin: tuple[float, ...] = (0.0, cfg.start_height_m, 0.0, 0.0, 0.0, 0.0)
        self.dropped = dict.fromkeys(m.DROP_REASONS, 0)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The inputs this wheel takes (no height without a height topic)."""
        return KINDS if self.cfg.height_topic else KINDS[:2]

    def kinematics(self, t_ns: int, dt_s: float) -> tuple[float, ...]:
        """(x, height, vx, vz, spin, spin rate) at step time ``t_ns``, ``dt_s`` after the last step."""
        spin = self.spin_rad + self.spin_rate_rad_s * _since_s(t_ns, self.inputs["joint"].received_ns)
        if self.cfg.height_topic:
            since = _since_s(t_ns, self.position_ref_ns)
            x, height = self.x_m + self.vx_m_s * since, self.height_m + self.vz_m_s * since
        else:
            x, height = self.x_m + self.vx_m_s * dt_s, self.height_m + self.vz_m_s * dt_s
        return x, height, self.vx_m_s, self.vz_m_s, spin, self.spin_rate_rad_s

    def commit(self, kin: tuple[float, ...]) -> None:
        self.kin = kin
        if not self.cfg.height_topic:
            self.x_m, self.height_m = kin[0], kin[1]

    def accept_stamp(self, kind: str, stamp: int) -> bool:
        """Whether a header stamp is not older than the last accepted one (then it becomes that)."""
        inp = self.inputs[kind]
        if stamp < inp.stamp_ns:
            return False
        inp.stamp_ns = stamp
        return True

    def forget_times(self) -> None:
        """After the clock jumped back: no input is fresh, no stamp is the newest."""
        for inp in self.inputs.values():
            inp.received_ns, inp.stamp_ns = None, -1
        self.position_ref_ns = None


@dataclass
class WheelGroup:
    """Wheels of one spoke count, stepped as one model (rows in wheel order)."""

    model: SpokeWheels
    wheels: list[WheelInputs]


class Schedule:
    """Step times start + k/rate_hz in exact integer nanoseconds."""

    def __init__(self, rate_hz: float) -> None:
        self.dt_s = 1.0 / rate_hz
        self._period_ns = Fraction(_NS) / Fraction(rate_hz)
        self.dt_ns = round(self._period_ns)
        self.start_ns: int | None = None
        self.index = 0  # last step run or skipped
        self._done = 0  # last step run

    def start(self, now_ns: int) -> None:
        self.start_ns, self.index, self._done = now_ns, 0, 0

    def time_ns(self, k: int) -> int:
        assert self.start_ns is not None
        return self.start_ns + round(k * self._period_ns)

    def index_at(self, t_ns: int) -> int:
        """The step index whose time is ``t_ns``, or -1 if no step falls exactly there."""
        assert self.start_ns is not None
        k = round((t_ns - self.start_ns) / self._period_ns)
        return k if k >= 0 and self.time_ns(k) == t_ns else -1

    def due(self, now_ns: int) -> int:
        assert self.start_ns is not None
        return max(0, int((now_ns - self.start_ns) / self._period_ns) - self.index)

    def skip(self, n: int) -> None:
        self.index += n

    def advance(self) -> tuple[int, int, float]:
        """Next step: its index, time and dt since the last step run (skipped ones included)."""
        k = self.index + 1
        dt = (k - self._done) * self.dt_s
        self.index = self._done = k
        return k, self.time_ns(k), dt


@dataclass(frozen=True)
class StepResult:
    """One step run: index, time, whether its wrenches and its phases are due, and the refused model groups."""

    index: int
    time_ns: int
    publish: bool
    errors: tuple[KinematicsError, ...]
    phases: bool = False


class Stepper:
    """Held inputs of every wheel and their fixed-dt stepping through :class:`SpokeWheels`.

    Args:
        wheels: wheel configurations in the node's ``wheels`` order.
        rate_hz: model step rate; dt = 1 / rate_hz.
        publish_divisor: outputs are due every this many steps.
        phase_divisor: the phases are due with every this many-th output.
    """

    def __init__(self, wheels: Sequence[WheelSettings], rate_hz: float, publish_divisor: int = 1,
                 phase_divisor: int = 1) -> None:
        self.wheels = [WheelInputs(w) for w in wheels]
        self.by_joint = {w.cfg.joint_name: w for w in self.wheels}
        self.by_name = {w.cfg.name: w for w in self.wheels}
        self.groups = self._build_groups()
        self.schedule = Schedule(rate_hz)
        self.publish_divisor = publish_divisor
        self.phase_divisor = phase_divisor
        self.dropped = dict.fromkeys(m.DROP_REASONS, 0)  # drops that belong to no wheel

    def _build_groups(self) -> list[WheelGroup]:
        by_spokes: dict[int, list[WheelInputs]] = {}
        for wheel in self.wheels:
            by_spokes.setdefault(wheel.cfg.tire.spokes, []).append(wheel)
        return [WheelGroup(SpokeWheels([w.cfg.tire for w in ws]), ws) for ws in by_spokes.values()]

    # -- inputs ---------------------------------------------------------------------------

    def _drop(self, wheel: WheelInputs | None, exc: m.InputError,
              drops: list[tuple[str | None, m.InputError]]) -> None:
        (self.dropped if wheel is None else wheel.dropped)[exc.reason] += 1
        drops.append((None if wheel is None else wheel.cfg.name, exc))

    def drop_malformed(self, detail: str) -> tuple[str | None, m.InputError]:
        """Count a payload that could not be deserialized."""
        drops: list[tuple[str | None, m.InputError]] = []
        self._drop(None, m.InputError("malformed", detail), drops)
        return drops[0]

    def joint_state(self, msg: Any, now_ns: int) -> list[tuple[str | None, m.InputError]]:
        """Take the spin of every configured joint in a ``JointState``; returns the drops (wheel, error)."""
        drops: list[tuple[str | None, m.InputError]] = []
        try:
            entries = m.joint_entries(msg, list(self.by_joint))
        except m.InputError as exc:
            self._drop(None, exc, drops)
            return drops
        stamp = m.stamp_ns(msg.header.stamp)
        for joint, entry in entries.items():
            wheel = self.by_joint[joint]
            if isinstance(entry, m.InputError):
                self._drop(wheel, entry, drops)
            elif not wheel.accept_stamp("joint", stamp):
                self._drop(wheel, m.InputError("stamp_backwards", f"{joint} stamp {stamp} ns"), drops)
            else:
                wheel.spin_rad, wheel.spin_rate_rad_s = entry
                wheel.inputs["joint"].received_ns = now_ns
        return drops

    def twist(self, name: str, msg: Any, now_ns: int) -> list[tuple[str | None, m.InputError]]:
        """Take the hub velocity of wheel ``name`` from a ``TwistStamped``; returns the drops."""
        wheel, drops = self.by_name[name], []
        try:
            vx, vz = m.twist_velocity(msg)
        except m.InputError as exc:
            self._drop(wheel, exc, drops)
            return drops
        stamp = m.stamp_ns(msg.header.stamp)
        if not wheel.accept_stamp("twist", stamp):
            self._drop(wheel, m.InputError("stamp_backwards", f"twist stamp {stamp} ns"), drops)
            return drops
        if wheel.position_ref_ns is not None:  # keep the extrapolated position continuous
            since = _since_s(now_ns, wheel.position_ref_ns)
            wheel.x_m += wheel.vx_m_s * since
            wheel.height_m += wheel.vz_m_s * since
            wheel.position_ref_ns = now_ns
        wheel.vx_m_s, wheel.vz_m_s = vx, vz
        wheel.inputs["twist"].received_ns = now_ns
        return drops

    def height(self, name: str, msg: Any, now_ns: int) -> list[tuple[str | None, m.InputError]]:
        """Take the hub position of wheel ``name`` from an ``Odometry`` or ``PoseStamped``; returns the drops."""
        wheel, drops = self.by_name[name], []
        try:
            x, height = m.hub_position(msg)
        except m.InputError as exc:
            self._drop(wheel, exc, drops)
            return drops
        stamp = m.stamp_ns(msg.header.stamp)
        if not wheel.accept_stamp("height", stamp):
            self._drop(wheel, m.InputError("stamp_backwards", f"height stamp {stamp} ns"), drops)
            return drops
        wheel.x_m, wheel.height_m, wheel.position_ref_ns = x, height, now_ns
        wheel.inputs["height"].received_ns = now_ns
        return drops

    # -- stepping -------------------------------------------------------------------------

    def start(self, now_ns: int, clock_jumped_back: bool = False) -> None:
        """Start the schedule at ``now_ns`` and place every model at the held kinematics.

        After a clock jump back the inputs' times are forgotten first.
        """
        if clock_jumped_back:
            for wheel in self.wheels:
                wheel.forget_times()
        self.schedule.start(now_ns)
        for group in self.groups:
            kin = np.array([w.kinematics(now_ns, 0.0) for w in group.wheels]).T
            group.model.reset(x_m=kin[0], height_m=kin[1], spin_rad=kin[4], vx_m_s=kin[2], vz_m_s=kin[3],
                              spin_rate_rad_s=kin[5])
            for wheel, column in zip(group.wheels, kin.T):
                wheel.commit(tuple(float(v) for v in column))

    def step(self) -> StepResult:
        """Run the next step with the held inputs; a group the model refuses keeps its state."""
        k, t_ns, dt = self.schedule.advance()
        errors: list[KinematicsError] = []
        for group in self.groups:
            kins = [w.kinematics(t_ns, dt) for w in group.wheels]
            try:
                group.model.step(dt, *np.array(kins).T)
            except KinematicsError as exc:
                errors.append(exc)
                continue
            for wheel, kin in zip(group.wheels, kins):
                wheel.commit(kin)
        return StepResult(k, t_ns, k % self.publish_divisor == 0, tuple(errors),
                          k % (self.publish_divisor * self.phase_divisor) == 0)

    def outputs(self) -> list[tuple[WheelInputs, float, float, float, np.ndarray]]:
        """Per wheel in group order: (wheel, force_x_n, force_z_n, torque_y_nm, phase codes) of the last step."""
        return [(wheel, float(g.model.force_x_n[row]), float(g.model.force_z_n[row]),
                 float(g.model.torque_y_nm[row]), g.model.phase[row])
                for g in self.groups for row, wheel in enumerate(g.wheels)]

    def set_wheels(self, wheels: Sequence[WheelSettings]) -> list[WheelGroup]:
        """New settings for the same wheels (same spoke counts); returns the groups whose tyres changed."""
        for wheel, cfg in zip(self.wheels, wheels):
            wheel.cfg = cfg
        changed = []
        for group in self.groups:
            tires = [w.cfg.tire for w in group.wheels]
            if tires != list(group.model.params):
                group.model.set_params(tires)
                changed.append(group)
        return changed
