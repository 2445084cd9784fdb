"""Held inputs of one wheel: what each input message changes, what is dropped, what a stale input holds.

The latest valid message of each input is held. Between messages the positions advance
with the held rates from the time the message was received (spin with the joint
velocity, x and height with the twist); without a height topic, x and height are
integrated from the twist, starting at ``start_height_m``. The lateral position y (along
the axle) is always the integral of the twist's ``linear.y``: only its change per step
moves the anchors, and no height message carries a lateral position the model could use. An input older than the
timeout is stale: its rates no longer move anything, so the spin angle, x and height
hold where they were when it went stale and the model sees the hub at rest.

A message is dropped, counted under a reason of :data:`~.messages.DROP_REASONS` and the
held input kept, when it cannot be used (NaN or infinite values, malformed arrays, a
JointState naming none of the joints), when it is beyond a plausibility limit (the
:class:`InputLimits` of hub speed, spin rate and a step of the hub position, and
positions beyond :data:`MAX_POSITION`), or when its header stamp is older than the
last accepted one. The last two compare the message
with the held input, so they apply while the held input is fresh: once it is stale, the
next valid message is taken as the new reference whatever its stamp or position (a
resync, counted), so that one wild message cannot lock an input out for good. A spin
angle is taken modulo 2 pi nearest to the held spin, so joints that report wrapped
angles turn the wheel as continuous ones do.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry

from ..model import TireParams
from . import messages as m

KINDS = ("joint", "twist", "height")
#: Largest |x|, |height| [m] and |spin angle| [rad] an input may carry: beyond, a double no longer
#: resolves a spoke's position (its spacing would drown in rounding).
MAX_POSITION = 1e9
_NS = 1_000_000_000
_TWO_PI = 2.0 * math.pi
#: An input handler's result: the drops, each (wheel name or None, error).
Drops = list[tuple[str | None, m.InputError]]


class WheelSettings(Protocol):
    """What the inputs and the stepper need of a wheel's configuration (``node_params.WheelConfig``)."""

    name: str
    joint_name: str
    start_height_m: float
    height_topic: str
    tire: TireParams


@dataclass(frozen=True)
class InputLimits:
    """Plausibility limits of the inputs and the age after which an input is stale.

    Attributes:
        max_hub_speed_m_s: largest |vx|, |vy| and |vz| of a hub twist [m/s].
        max_spin_rate_rad_s: largest |spin rate| of a joint [rad/s].
        max_position_step_m: largest change of x or height a position input may make
            against the hub's current position [m].
        timeout_s: an input older than this is stale [s].
    """

    max_hub_speed_m_s: float = 100.0
    max_spin_rate_rad_s: float = 1000.0
    max_position_step_m: float = 0.5
    timeout_s: float = 0.1
    timeout_ns: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "timeout_ns", int(self.timeout_s * _NS))


@dataclass
class InputTimes:
    """Receipt time and header stamp of the last accepted message of one input."""

    received_ns: int | None = None
    stamp_ns: int = -1

    def age_s(self, now_ns: int) -> float | None:
        return None if self.received_ns is None else max(0.0, (now_ns - self.received_ns) / _NS)

    def fresh(self, now_ns: int, timeout_ns: int) -> bool:
        return self.received_ns is not None and now_ns - self.received_ns <= timeout_ns

    def held_until(self, timeout_ns: int) -> int | None:
        """When this input stops moving anything (it goes stale), or None before the first message."""
        return None if self.received_ns is None else self.received_ns + timeout_ns


def _held_s(t_ns: int, ref_ns: int | None, until_ns: int | None) -> float:
    """Seconds from ``ref_ns`` to ``t_ns``, no further than ``until_ns`` (0 without a reference).

    Negative for a step due before the message was received (a timer that fires late runs
    it after the receipt): the held rate then places the hub where it was at the step's time.
    """
    if ref_ns is None or until_ns is None:
        return 0.0
    return (min(t_ns, until_ns) - ref_ns) / _NS


class WheelInputs:
    """Held inputs, drop counters and last kinematics of one wheel."""

    def __init__(self, cfg: WheelSettings, limits: InputLimits) -> None:
        self.cfg, self.limits = cfg, limits
        self.inputs = {kind: InputTimes() for kind in KINDS}
        self.spin_rad = self.spin_rate_rad_s = self.vx_m_s = self.vy_m_s = self.vz_m_s = 0.0
        self.x_m, self.height_m = 0.0, cfg.start_height_m  # last height input, or the integrated state
        self.y_m = 0.0  # lateral position, always integrated from the twist
        self.position_ref_ns: int | None = None  # time at which x_m, height_m hold (height input)
        #: (x, height, vx, vz, spin, spin rate, y, vy) of the last step, in SpokeWheels.step's order
        self.kin: tuple[float, ...] = (0.0, cfg.start_height_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.dropped = dict.fromkeys(m.DROP_REASONS, 0)
        self.resyncs = 0
        #: inputs accepted since the last step (a lock-step set is complete when it holds all of ``kinds``)
        self.since_step: set[str] = set()
        #: inputs of a set accepted before the last step, which ran while that set was coming in
        self.before_step: set[str] = set()

    @property
    def kinds(self) -> tuple[str, ...]:
        """The inputs this wheel takes (no height without a height topic)."""
        return KINDS if self.cfg.height_topic else KINDS[:2]

    def stale(self, kind: str, now_ns: int) -> bool:
        return not self.inputs[kind].fresh(now_ns, self.limits.timeout_ns)

    # -- kinematics ------------------------------------------------------------------------

    def _spin_at(self, t_ns: int) -> float:
        joint = self.inputs["joint"]
        return self.spin_rad + self.spin_rate_rad_s * _held_s(t_ns, joint.received_ns,
                                                              joint.held_until(self.limits.timeout_ns))

    def _position_at(self, t_ns: int) -> tuple[float, float]:
        """(x, height) with a height topic: the last position moved by the held twist until either goes stale."""
        timeout = self.limits.timeout_ns
        ends = [self.inputs[k].held_until(timeout) for k in ("twist", "height")]
        until = None if None in ends else min(ends)  # type: ignore[type-var]
        since = _held_s(t_ns, self.position_ref_ns, until)
        return self.x_m + self.vx_m_s * since, self.height_m + self.vz_m_s * since

    def kinematics(self, t_ns: int, dt_s: float) -> tuple[float, ...]:
        """(x, height, vx, vz, spin, spin rate, y, vy) at step time ``t_ns``, ``dt_s`` after the last step.

        :meth:`_spin_at`, :meth:`_position_at` and the freshness tests written out (the same operations):
        this runs for every wheel on every step.
        """
        timeout = self.limits.timeout_ns
        inputs = self.inputs
        joint_ns, twist_ns = inputs["joint"].received_ns, inputs["twist"].received_ns
        spin_rate = self.spin_rate_rad_s if joint_ns is not None and t_ns - joint_ns <= timeout else 0.0
        moving = twist_ns is not None and t_ns - twist_ns <= timeout
        vx, vy, vz = (self.vx_m_s, self.vy_m_s, self.vz_m_s) if moving else (0.0, 0.0, 0.0)
        y = self.y_m + vy * dt_s
        if self.cfg.height_topic:
            height_ns = inputs["height"].received_ns
            if height_ns is None or t_ns - height_ns > timeout:
                vx = vz = 0.0
            ref = self.position_ref_ns
            if ref is None or twist_ns is None or height_ns is None:
                since = 0.0
            else:
                since = (min(t_ns, twist_ns + timeout, height_ns + timeout) - ref) / _NS
            x, height = self.x_m + self.vx_m_s * since, self.height_m + self.vz_m_s * since
        else:
            x, height = self.x_m + vx * dt_s, self.height_m + vz * dt_s
        held = 0.0 if joint_ns is None else (min(t_ns, joint_ns + timeout) - joint_ns) / _NS
        return x, height, vx, vz, self.spin_rad + self.spin_rate_rad_s * held, spin_rate, y, vy

    def commit(self, kin: tuple[float, ...]) -> None:
        """The kinematics the model was stepped to."""
        self.kin = kin
        self.y_m = kin[6]
        if not self.cfg.height_topic:
            self.x_m, self.height_m = kin[0], kin[1]

    def forget_times(self) -> None:
        """After the clock jumped back: no input is fresh, no stamp is the newest."""
        for inp in self.inputs.values():
            inp.received_ns, inp.stamp_ns = None, -1
        self.position_ref_ns = None

    # -- messages --------------------------------------------------------------------------

    def _stamp_ok(self, kind: str, stamp: int, now_ns: int, drops: Drops, what: str) -> bool | None:
        """Whether a stamp may be accepted: True, False (dropped: counted here) or None (a resync)."""
        inp = self.inputs[kind]
        if stamp >= inp.stamp_ns:
            return True
        if not self.stale(kind, now_ns):
            self.drop(m.InputError("stamp_backwards", f"{what} stamp {stamp} ns < {inp.stamp_ns} ns"), drops)
            return False
        return None

    def _accept(self, kind: str, stamp: int, now_ns: int, resync: bool) -> None:
        inp = self.inputs[kind]
        inp.stamp_ns, inp.received_ns = stamp, now_ns
        self.resyncs += resync
        self.since_step.add(kind)

    def drop(self, exc: m.InputError, drops: Drops) -> None:
        self.dropped[exc.reason] += 1
        drops.append((self.cfg.name, exc))

    def joint(self, entry: tuple[float, float] | m.InputError, stamp: int, now_ns: int, drops: Drops) -> None:
        """Take one joint's (position, velocity) from a JointState."""
        if isinstance(entry, m.InputError):
            self.drop(entry, drops)
            return
        position, velocity = entry
        if abs(position) > MAX_POSITION:
            self.drop(m.InputError("implausible_position", f"{self.cfg.joint_name} position {position:g} rad "
                                                           f"beyond {MAX_POSITION:g}"), drops)
            return
        limit = self.limits.max_spin_rate_rad_s
        if abs(velocity) > limit:
            self.drop(m.InputError("implausible_spin_rate", f"{self.cfg.joint_name} velocity {velocity:g} rad/s "
                                                            f"beyond max_spin_rate_rad_s {limit:g}"), drops)
            return
        ok = self._stamp_ok("joint", stamp, now_ns, drops, self.cfg.joint_name)
        if ok is False:
            return
        if self.inputs["joint"].received_ns is not None:  # continue the held angle, whatever the wrapping
            position += _TWO_PI * round((self._spin_at(now_ns) - position) / _TWO_PI)
        self.spin_rad, self.spin_rate_rad_s = position, velocity
        self._accept("joint", stamp, now_ns, ok is None)

    def twist(self, msg: TwistStamped, now_ns: int, drops: Drops) -> None:
        """Take the hub velocity from a ``TwistStamped``."""
        try:
            vx, vy, vz = m.twist_velocity(msg)
        except m.InputError as exc:
            self.drop(exc, drops)
            return
        limit = self.limits.max_hub_speed_m_s
        if max(abs(vx), abs(vy), abs(vz)) > limit:
            self.drop(m.InputError("implausible_speed", f"twist (vx, vy, vz) = ({vx:g}, {vy:g}, {vz:g}) m/s beyond "
                                                        f"max_hub_speed_m_s {limit:g}"), drops)
            return
        stamp = m.stamp_ns(msg.header.stamp)
        ok = self._stamp_ok("twist", stamp, now_ns, drops, "twist")
        if ok is False:
            return
        if self.position_ref_ns is not None:  # keep the extrapolated position continuous
            self.x_m, self.height_m = self._position_at(now_ns)
            self.position_ref_ns = now_ns
        self.vx_m_s, self.vy_m_s, self.vz_m_s = vx, vy, vz
        self._accept("twist", stamp, now_ns, ok is None)

    def height(self, msg: Odometry | PoseStamped, now_ns: int, drops: Drops) -> None:
        """Take the hub position from an ``Odometry`` or ``PoseStamped``."""
        try:
            x, height = m.hub_position(msg)
        except m.InputError as exc:
            self.drop(exc, drops)
            return
        if max(abs(x), abs(height)) > MAX_POSITION:
            self.drop(m.InputError("implausible_position", f"position (x, z) = ({x:g}, {height:g}) m beyond "
                                                           f"{MAX_POSITION:g}"), drops)
            return
        stamp = m.stamp_ns(msg.header.stamp)
        ok = self._stamp_ok("height", stamp, now_ns, drops, "height")
        if ok is False:
            return
        jump = False
        if self.inputs["height"].received_ns is not None:
            held_x, held_height = self._position_at(now_ns)
            step = max(abs(x - held_x), abs(height - held_height))
            limit = self.limits.max_position_step_m
            if step > limit:
                if not self.stale("height", now_ns):
                    self.drop(m.InputError(
                        "implausible_position", f"position (x, z) = ({x:g}, {height:g}) m is {step:g} m from the "
                                                f"hub's ({held_x:g}, {held_height:g}), beyond max_position_step_m "
                                                f"{limit:g}"), drops)
                    return
                jump = True
        self.x_m, self.height_m, self.position_ref_ns = x, height, now_ns
        self._accept("height", stamp, now_ns, ok is None or jump)
