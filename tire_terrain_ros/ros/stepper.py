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

What a message changes, what is dropped and what a stale input holds is
:mod:`.inputs`. Step k falls at start + round(k / rate_hz) in integer nanoseconds; dt
counts skipped steps. A compute budget becomes a substep limit per group, measured once
(:meth:`Stepper.budget_substeps`): a step that needs more substeps runs that many
(``SpokeWheels.step``'s ``max_substeps``) and is marked degraded. The node reports the
limits on /diagnostics, so a replay applies the same ones and reproduces those steps too.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from ..model import KinematicsError, SpokeWheels, TireParams
from . import messages as m
from .inputs import KINDS, Drops, InputLimits, WheelInputs, WheelSettings

__all__ = ["KINDS", "InputLimits", "Schedule", "StepResult", "Stepper", "WheelGroup", "WheelInputs"]

_NS = 1_000_000_000


def substep_cost_s(model_factory: Callable[[list[TireParams]], SpokeWheels], tires: list[TireParams],
                   substeps: int = 40, repeats: int = 3) -> float:
    """Wall time of one substep of a model of these tyres [s], the median of a few probe steps.

    The probe is a scratch model deflected by 5 % of R and turned through ``substeps``
    angle limits in one step, so every substep has spokes in contact.
    """
    probe = model_factory(tires)
    radius = min(t.radius_m for t in tires)
    angle = substeps * probe.substepping.max_angle_rad
    times = []
    for _ in range(repeats):
        probe.reset(x_m=0.0, height_m=0.95 * radius, spin_rad=0.0)
        probe.step(1e-3, 0.0, 0.95 * radius, 0.0, 0.0, 0.0, 0.0)
        began = time.perf_counter()
        probe.step(1e-3, 0.0, 0.95 * radius, 0.0, 0.0, angle, angle * 1e3)
        times.append((time.perf_counter() - began) / max(1, probe.substeps_last))
    return sorted(times)[len(times) // 2]


@dataclass
class WheelGroup:
    """Wheels of one spoke count, stepped as one model (rows in wheel order)."""

    model: SpokeWheels
    wheels: list[WheelInputs]
    max_substeps: int | None = None  # the budget as a substep count (None: as many as the accuracy asks)


class Schedule:
    """Step times start + k/rate_hz in exact integer nanoseconds."""

    def __init__(self, rate_hz: float) -> None:
        self.dt_s = 1.0 / rate_hz
        self._period_ns = Fraction(_NS) / Fraction(rate_hz)
        self._num, self._den = self._period_ns.numerator, self._period_ns.denominator
        self.dt_ns = round(self._period_ns)
        self.start_ns: int | None = None
        self.index = 0  # last step run or skipped
        self._done = 0  # last step run

    def start(self, now_ns: int) -> None:
        self.start_ns, self.index, self._done = now_ns, 0, 0

    def time_ns(self, k: int) -> int:
        """start + round(k period) in integers, halves to even as ``round(Fraction)`` does."""
        assert self.start_ns is not None
        q, r = divmod(k * self._num, self._den)
        twice = 2 * r
        return self.start_ns + q + (twice > self._den or (twice == self._den and q % 2 == 1))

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
class WheelOutput:
    """One wheel's outputs after a step.

    Attributes:
        wheel: its inputs and configuration.
        wrench: (F_x, F_y, F_z [N], M_x, M_y, M_z [N m]) of the terrain on the wheel at its centre,
            non-spinning hub frame (``messages.WRENCH_FIELDS``).
        phase: (M,) phase codes of its spokes (a view into the model's state).
        model, row: the model of its group and its row there (per-spoke state).
    """

    wheel: WheelInputs
    wrench: tuple[float, ...]
    phase: np.ndarray
    model: SpokeWheels
    row: int


@dataclass(frozen=True)
class StepResult:
    """One step run: index, time, whether its wrenches and its phases are due, the refused model
    groups, and whether a group ran fewer substeps than its accuracy asked for (degraded)."""

    index: int
    time_ns: int
    publish: bool
    errors: tuple[KinematicsError, ...]
    phases: bool = False
    degraded: bool = False


class Stepper:
    """Held inputs of every wheel and their fixed-dt stepping through :class:`SpokeWheels`.

    Args:
        wheels: wheel configurations in the node's ``wheels`` order.
        rate_hz: model step rate; dt = 1 / rate_hz.
        publish_divisor: outputs are due every this many steps.
        phase_divisor: the phases are due with every this many-th output.
        limits: plausibility limits and input timeout (:class:`InputLimits`).
        model_factory: builds the model of a group of wheels from their tyres (a stand-in that
            costs nothing measures the node's own costs).
    """

    def __init__(self, wheels: Sequence[WheelSettings], rate_hz: float, publish_divisor: int = 1,
                 phase_divisor: int = 1, limits: InputLimits = InputLimits(),
                 model_factory: Callable[[list[TireParams]], SpokeWheels] = SpokeWheels) -> None:
        self._model_factory = model_factory
        self.wheels = [WheelInputs(w, limits) for w in wheels]
        self.by_joint = {w.cfg.joint_name: w for w in self.wheels}
        self.by_name = {w.cfg.name: w for w in self.wheels}
        self.groups = self._build_groups()
        self.schedule = Schedule(rate_hz)
        self.publish_divisor = publish_divisor
        self.phase_divisor = phase_divisor
        self.limits = limits
        self.dropped = dict.fromkeys(m.DROP_REASONS, 0)  # drops that belong to no wheel
        #: header stamp of the set the last step found partly in (None: it found none, all, or mixed stamps)
        self._cut_stamp_ns: int | None = None

    def _build_groups(self) -> list[WheelGroup]:
        by_spokes: dict[int, list[WheelInputs]] = {}
        for wheel in self.wheels:
            by_spokes.setdefault(wheel.cfg.tire.spokes, []).append(wheel)
        return [WheelGroup(self._model_factory([w.cfg.tire for w in ws]), ws) for ws in by_spokes.values()]

    def budget_substeps(self, budget_s: float) -> list[int]:
        """Set each group's substep limit to what ``budget_s`` of wall time holds (measured now, at least 1),
        the budget shared by the groups; returns the limits. The limits, not the clock, bound the steps
        from then on, so a replay given the same limits (:meth:`set_max_substeps`) steps alike."""
        share = budget_s / len(self.groups)
        for group in self.groups:
            cost = substep_cost_s(self._model_factory, [w.cfg.tire for w in group.wheels])
            group.max_substeps = max(1, int(share / cost)) if cost > 0.0 else None
        return [g.max_substeps for g in self.groups if g.max_substeps is not None]

    def set_max_substeps(self, limits: dict[str, int | None]) -> None:
        """Substep limits by wheel name (a wheel's group takes the smallest given for its wheels)."""
        for group in self.groups:
            given = [limits[w.cfg.name] for w in group.wheels if limits.get(w.cfg.name) is not None]
            group.max_substeps = min(given) if given else None  # type: ignore[type-var]

    def set_limits(self, limits: InputLimits) -> None:
        self.limits = limits
        for wheel in self.wheels:
            wheel.limits = limits

    # -- inputs ---------------------------------------------------------------------------

    def _drop(self, exc: m.InputError, drops: Drops) -> None:
        self.dropped[exc.reason] += 1
        drops.append((None, exc))

    def drop_malformed(self, detail: str) -> tuple[str | None, m.InputError]:
        """Count a payload that could not be deserialized."""
        drops: Drops = []
        self._drop(m.InputError("malformed", detail), drops)
        return drops[0]

    def joint_state(self, msg: JointState, now_ns: int) -> Drops:
        """Take the spin of every configured joint in a ``JointState``; returns the drops (wheel, error)."""
        drops: Drops = []
        try:
            entries = m.joint_entries(msg, list(self.by_joint))
        except m.InputError as exc:
            self._drop(exc, drops)
            return drops
        stamp = m.stamp_ns(msg.header.stamp)
        for joint, entry in entries.items():
            self.by_joint[joint].joint(entry, stamp, now_ns, drops)
        return drops

    def twist(self, name: str, msg: TwistStamped, now_ns: int) -> Drops:
        """Take the hub velocity of wheel ``name`` from a ``TwistStamped``; returns the drops."""
        drops: Drops = []
        self.by_name[name].twist(msg, now_ns, drops)
        return drops

    def height(self, name: str, msg: Odometry | PoseStamped, now_ns: int) -> Drops:
        """Take the hub position of wheel ``name`` from an ``Odometry`` or ``PoseStamped``; returns the drops."""
        drops: Drops = []
        self.by_name[name].height(msg, now_ns, drops)
        return drops

    def inputs_complete(self) -> bool:
        """Whether every input of every wheel has been accepted since the last step (a lock-step set), or,
        when that step ran while a set was coming in, since the step before with the set's header stamp.

        Without the second case a timer step that falls inside a set's burst of messages would hold
        the set's wrench back to the next grid time, up to a period. The stamp tells the rest of that
        set from the next state's messages, so a set that lost a message never pairs with them.
        """
        if all(len(w.since_step) == len(w.kinds) for w in self.wheels):
            return True
        stamp = self._cut_stamp_ns
        if stamp is None:
            return False
        for w in self.wheels:
            if len(w.since_step | w.before_step) != len(w.kinds):
                return False
            inputs = w.inputs
            if any(inputs[k].stamp_ns != stamp for k in w.since_step):
                return False
        return True

    def _close_set(self) -> None:
        """At a step: a set it finds partly in, all of one stamp, stays open (:meth:`inputs_complete`);
        any other is done."""
        wheels = self.wheels
        stamps = {w.inputs[k].stamp_ns for w in wheels for k in w.since_step}
        partial = len(stamps) == 1 and not self.inputs_complete()
        if partial:
            self._cut_stamp_ns = stamps.pop()
            for w in wheels:
                w.before_step, w.since_step = w.since_step, w.before_step
                w.since_step.clear()
        else:
            self._cut_stamp_ns = None
            for w in wheels:
                w.since_step.clear()
                w.before_step.clear()

    # -- stepping -------------------------------------------------------------------------

    def start(self, now_ns: int, clock_jumped_back: bool = False) -> None:
        """Start the schedule at ``now_ns`` and place every model at the held kinematics.

        After a clock jump back the inputs' times are forgotten first.
        """
        if clock_jumped_back:
            for wheel in self.wheels:
                wheel.forget_times()
        self.schedule.start(now_ns)
        self._cut_stamp_ns = None
        for group in self.groups:
            kin = np.array([w.kinematics(now_ns, 0.0) for w in group.wheels]).T
            group.model.reset(x_m=kin[0], height_m=kin[1], spin_rad=kin[4], vx_m_s=kin[2], vz_m_s=kin[3],
                              spin_rate_rad_s=kin[5], y_m=kin[6], vy_m_s=kin[7])
            for wheel, column in zip(group.wheels, kin.T):
                wheel.commit(tuple(float(v) for v in column))

    def step(self) -> StepResult:
        """Run the next step with the held inputs; a group the model refuses keeps its state.

        A group with a substep limit (:meth:`budget_substeps`) runs at most that many; a
        step the limit cuts short is degraded.
        """
        k, t_ns, dt = self.schedule.advance()
        errors: list[KinematicsError] = []
        degraded = False
        self._close_set()
        for group in self.groups:
            kins = [w.kinematics(t_ns, dt) for w in group.wheels]
            model = group.model
            try:
                model.step(dt, *np.array(kins).T, max_substeps=group.max_substeps)
            except KinematicsError as exc:
                errors.append(exc)
                continue
            degraded = degraded or model.substeps_capped
            for wheel, kin in zip(group.wheels, kins):
                wheel.commit(kin)
        return StepResult(k, t_ns, k % self.publish_divisor == 0, tuple(errors),
                          k % (self.publish_divisor * self.phase_divisor) == 0, degraded)

    def outputs(self) -> list[WheelOutput]:
        """Per wheel in group order: its wrench and phase codes of the last step."""
        out = []
        for g in self.groups:
            model = g.model
            wrench = zip(model.force_x_n.tolist(), model.force_y_n.tolist(), model.force_z_n.tolist(),
                         model.torque_x_nm.tolist(), model.torque_y_nm.tolist(), model.torque_z_nm.tolist())
            out += [WheelOutput(wheel, values, model.phase[row], model, row)
                    for row, (wheel, values) in enumerate(zip(g.wheels, wrench))]
        return out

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
