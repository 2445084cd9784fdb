"""The node's ``/diagnostics``: one status per wheel and one for the stepping, and the spoke markers.

A status is WARN when something happened since the last report (overruns, skipped or
degraded steps, dropped inputs) or an input is stale; its values carry the running
totals, so a monitor that misses a report loses nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypedDict

from visualization_msgs.msg import MarkerArray

from ..model import Phase
from . import messages as m
from .inputs import KINDS, WheelInputs
from .stepper import Stepper, WheelGroup

#: Keys of a wheel's spoke counts per phase, in :class:`~..model.Phase` order.
_SPOKE_KEYS = tuple(f"spokes_{p.name.lower()}" for p in Phase)
#: Key of the node's schedule start in its stepping status (read by the replay).
START_KEY = "schedule_start_ns"
#: Key of a wheel's substep limit in its status, and of all of them in a recording's custom_data
#: (``wheel=limit,...``; read by the replay).
MAX_SUBSTEPS_KEY = "max_substeps"


class NodeContext(TypedDict):
    """Node-level values of the stepping status, which the stepper does not hold."""

    rate_hz: float
    clock: str  # 'sim' or 'system'
    recording: str  # the bag being written, '' when none
    recorded_messages: int


def format_substep_limits(limits: dict[str, int | None]) -> str:
    """Substep limits by wheel as ``name=limit`` pairs (``none`` without a limit)."""
    return ",".join(f"{name}={'none' if limit is None else limit}" for name, limit in limits.items())


def substep_limits_text(stepper: Stepper) -> str:
    """The substep limit of every wheel of a stepper, as :func:`format_substep_limits`."""
    return format_substep_limits({w.cfg.name: g.max_substeps for g in stepper.groups for w in g.wheels})


def parse_substep_limits(text: str) -> dict[str, int | None]:
    """The inverse of :func:`substep_limits_text` (unreadable pairs are left out)."""
    out: dict[str, int | None] = {}
    for pair in text.split(","):
        name, _, value = pair.partition("=")
        if name and (value.isdigit() or value == "none"):
            out[name] = int(value) if value.isdigit() else None
    return out


@dataclass
class StepStats:
    """Counters of the stepping, kept by the node."""

    steps: int = 0
    skipped_steps: int = 0
    overruns: int = 0
    catch_up_steps: int = 0
    lockstep_steps: int = 0  # run on the arrival of the input that completed their set, before due
    degraded_steps: int = 0
    model_errors: int = 0
    clock_jumps_back: int = 0
    published_steps: int = 0
    step_time_sum_s: float = 0.0
    step_time_max_s: float = 0.0
    # wall time [s] spent in each part of the node since it started (the rest of its CPU time is the
    # executor's and rclpy's): the model steps, publishing and recording outputs, handling inputs
    # (deserialization included), and building and publishing /diagnostics
    model_time_s: float = 0.0
    publish_time_s: float = 0.0
    input_time_s: float = 0.0
    inputs: int = 0
    diagnostics_time_s: float = 0.0


@dataclass
class _Staleness:
    """Whether one input is stale, and how often it went stale after being fresh."""

    stale: bool = True  # until the first message: going stale counts only after being fresh
    events: int = 0


@dataclass
class Diagnostics:
    """Builds the ``/diagnostics`` arrays of a node from its stepper and counters.

    Args:
        node_name: the status names are ``<node_name>: <wheel>`` and ``<node_name>: stepping``.
        stepper, stats: what is reported.
    """

    node_name: str
    stepper: Stepper
    stats: StepStats
    reported: dict[str, int] = field(default_factory=dict)  # counters at the last report
    staleness: dict[str, dict[str, _Staleness]] = field(default_factory=dict)

    def _new(self, key: str, value: int) -> int:
        return value - self.reported.get(key, 0)

    def statuses(self, now_ns: int, context: NodeContext) -> list[m.Status]:
        """All statuses at ``now_ns`` (:func:`~.messages.diagnostic_array` makes the message of them,
        :func:`~.messages.encode_diagnostic_array` its bytes); ``context`` adds node-level values (clock, rate,
        recording). The counters reported become the base of the next report's news."""
        statuses = []
        for group in self.stepper.groups:
            counts = group.model.phase_counts().tolist()  # once per model, not per wheel
            statuses += [self._wheel(group, row, wheel, now_ns, counts[row]) for row, wheel in enumerate(group.wheels)]
        statuses.append(self._stepping(now_ns, any(s.level != m.OK for s in statuses), context))
        stats = self.stats
        self.reported = {"overruns": stats.overruns, "skipped": stats.skipped_steps,
                         "degraded": stats.degraded_steps, "dropped": sum(self.stepper.dropped.values())}
        for wheel in self.stepper.wheels:
            self.reported[f"dropped:{wheel.cfg.name}"] = sum(wheel.dropped.values())
        return statuses

    def _wheel(self, group: WheelGroup, row: int, wheel: WheelInputs, now: int, counts: list[int]) -> m.Status:
        model, cfg = group.model, wheel.cfg
        staleness = self.staleness.setdefault(cfg.name, {kind: _Staleness() for kind in KINDS})
        ages = {kind: wheel.inputs[kind].age_s(now) for kind in wheel.kinds}
        stale = [kind for kind in wheel.kinds if wheel.stale(kind, now)]
        for kind in wheel.kinds:
            inp = staleness[kind]
            if kind in stale and not inp.stale:
                inp.events += 1
            inp.stale = kind in stale
        new_drops = self._new(f"dropped:{cfg.name}", sum(wheel.dropped.values()))
        problems = [f"stale {kind} input, held ({'never received' if ages[kind] is None else f'{ages[kind]:.3g} s old'})"
                    for kind in stale]
        if new_drops:
            problems.append(f"dropped {new_drops} input(s)")
        values: dict[str, m.DiagnosticValue] = {
            "force_x_n": model.force_x_n[row], "force_y_n": model.force_y_n[row], "force_z_n": model.force_z_n[row],
            "torque_x_nm": model.torque_x_nm[row], "torque_y_nm": model.torque_y_nm[row],
            "torque_z_nm": model.torque_z_nm[row],
            **{key: count for key, count in zip(_SPOKE_KEYS, counts)},
            "contact_arc_rad": sum(counts[1:]) * (2.0 * math.pi / model.n_spokes),  # as model.contact_arc_rad
            "stored_energy_j": model.stored_energy_j[row], "dissipated_j": model.dissipated_j[row],
            "work_in_j": model.work_in_j[row],
            "x_m": wheel.kin[0], "height_m": wheel.kin[1], "vx_m_s": wheel.kin[2], "vz_m_s": wheel.kin[3],
            "spin_rad": wheel.kin[4], "spin_rate_rad_s": wheel.kin[5], "y_m": wheel.kin[6], "vy_m_s": wheel.kin[7],
            **{f"input_age_{kind}_s": "never" if age is None else age for kind, age in ages.items()},
            "stale_events": sum(staleness[kind].events for kind in wheel.kinds),
            "resyncs": wheel.resyncs, MAX_SUBSTEPS_KEY: "none" if group.max_substeps is None else group.max_substeps,
            **{f"dropped_{reason}": n for reason, n in wheel.dropped.items()},
        }
        return m.diagnostic_status(f"{self.node_name}: {cfg.name}", cfg.joint_name, m.WARN if problems else m.OK,
                                   "; ".join(problems) or "ok", values)

    def _stepping(self, now: int, wheel_warns: bool, context: NodeContext) -> m.Status:
        stats, stepper = self.stats, self.stepper
        schedule = stepper.schedule
        dropped = dict(stepper.dropped)
        for wheel in stepper.wheels:
            for reason, n in wheel.dropped.items():
                dropped[reason] += n
        ages = [w.inputs[k].age_s(now) for w in stepper.wheels for k in w.kinds]
        known_ages = [age for age in ages if age is not None]
        news = ((self._new("overruns", stats.overruns), "overrun(s)"),
                (self._new("skipped", stats.skipped_steps), "skipped step(s)"),
                (self._new("degraded", stats.degraded_steps), "degraded step(s) (substeps cut to the budget)"))
        problems = [f"{n} {text}" for n, text in news if n]
        new_drops = self._new("dropped", sum(stepper.dropped.values()))
        if new_drops:
            problems.append(f"dropped {new_drops} input(s)")
        if wheel_warns:
            problems.append("wheel warnings")
        started = schedule.start_ns is not None
        values: dict[str, m.DiagnosticValue] = {
            "rate_hz": context["rate_hz"], "clock": context["clock"],
            "steps": stats.steps, "skipped_steps": stats.skipped_steps, "overruns": stats.overruns,
            "catch_up_steps": stats.catch_up_steps, "lockstep_steps": stats.lockstep_steps,
            "degraded_steps": stats.degraded_steps,
            "step_time_mean_us": 1e6 * stats.step_time_sum_s / stats.steps if stats.steps else 0.0,
            "step_time_max_us": 1e6 * stats.step_time_max_s,
            "time_model_s": stats.model_time_s, "time_publish_s": stats.publish_time_s,
            "time_inputs_s": stats.input_time_s, "inputs_handled": stats.inputs,
            "time_diagnostics_s": stats.diagnostics_time_s,
            START_KEY: "none" if schedule.start_ns is None else schedule.start_ns,
            "last_step_ns": schedule.time_ns(schedule.index) if started else "none",
            "published_steps": stats.published_steps, "clock_jumps_back": stats.clock_jumps_back,
            "model_errors": stats.model_errors,
            "max_input_age_s": "never" if len(known_ages) < len(ages) or not ages else max(known_ages),
            **{f"dropped_{reason}": n for reason, n in dropped.items()},
            "dropped_total": sum(dropped.values()),
            "recording": context["recording"], "recorded_messages": context["recorded_messages"],
        }
        return m.diagnostic_status(f"{self.node_name}: stepping", self.node_name, m.WARN if problems else m.OK,
                                   "; ".join(problems) or "ok", values)

    def markers(self, stamp_ns: int) -> MarkerArray:
        """The spokes of every wheel coloured by phase (:func:`~.messages.spoke_marker`)."""
        return MarkerArray(markers=[
            m.spoke_marker(stamp_ns, wheel.cfg.frame_id, wheel.cfg.name, 0, group.model.spoke_angle_rad[row],
                           group.model.phase[row], wheel.cfg.tire.radius_m, wheel.kin[1])
            for group in self.stepper.groups for row, wheel in enumerate(group.wheels)])
