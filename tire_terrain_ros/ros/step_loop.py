"""The node's stepping: the steps that are due on its clock, lock-step steps, and publishing their outputs.

:class:`StepLoop` runs what the node's step timer and its inputs ask for. On the timer,
every step that is due runs, at most :data:`MAX_CATCH_UP` and :data:`CATCH_UP_WALL_S`
of wall time per call (the rest are skipped and counted). With ``lockstep``, an input
that completes a set (:meth:`.Stepper.inputs_complete`: every input of every wheel accepted
since the last step, or a set a timer step cut in two, by its header stamp) runs the
next step at once, if it is due within one period dt; the timer then finds it done. A
step that misses its deadline (on the system clock: finished later than one period
after its due time; on either clock: took longer than dt of wall time) is an overrun; a
step run late because the timer fired late, but within its deadline, is a catch-up step.

Outputs are stamped with their step's time. The wrench and the phases go out as CDR
bytes written into per-wheel templates (:class:`~.messages.WrenchEncoder`,
:class:`~.messages.PhasesEncoder`), the spoke cloud through
:class:`~.spoke_cloud.CloudEncoder`; each is recorded right after it is published, so
a bag's order is the order of events and a replay steps where the node stepped.
"""
from __future__ import annotations

import math
import time
from typing import Callable

from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.publisher import Publisher

from . import messages as m
from .diagnostics import StepStats
from .inputs import WheelInputs
from .recorder import Recorder
from .spoke_cloud import CloudEncoder
from .stepper import Stepper

__all__ = ["CATCH_UP_WALL_S", "MAX_CATCH_UP", "StepLoop", "Throttle", "WheelPorts"]

#: Most model steps one timer callback runs; older due steps are skipped and counted.
MAX_CATCH_UP = 100
#: Most wall time one timer callback spends catching up [s]; the rest is skipped and counted.
CATCH_UP_WALL_S = 0.25


class Throttle:
    """At most one message per period [s] of the steady clock.

    rclpy's ``throttle_duration_sec`` looks up its call site on every call (about 0.2 ms),
    too much for a path that a bad input stream hits hundreds of times a second.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._next = -math.inf

    def due(self) -> bool:
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period_s
        return True


class WheelPorts:
    """The ROS side of one wheel: its publishers and the encoders of its message bytes."""

    def __init__(self, wheel: WheelInputs, wrench_pub: Publisher, phase_pub: Publisher,
                 cloud_pub: Publisher | None) -> None:
        self.wheel, self.wrench_pub, self.phase_pub, self.cloud_pub = wheel, wrench_pub, phase_pub, cloud_pub
        self.wrench_topic, self.phase_topic = wrench_pub.topic_name, phase_pub.topic_name
        self.cloud_topic = "" if cloud_pub is None else cloud_pub.topic_name
        self.wrench = m.WrenchEncoder(wheel.cfg.frame_id)
        self.phases = m.PhasesEncoder(wheel.cfg.tire.spokes)
        self.cloud = CloudEncoder(wheel.cfg.frame_id)

    def set_frame(self, frame_id: str) -> None:
        """A new frame of the wrench and the cloud (a parameter change)."""
        if self.wrench.frame_id != frame_id:
            self.wrench, self.cloud = m.WrenchEncoder(frame_id), CloudEncoder(frame_id)


class StepLoop:
    """Runs the node's steps and publishes their outputs.

    Args:
        stepper, stats, ports, recorder: the node's stepping, counters, wheel ports and recording.
        logger: the node's logger (model errors, at most one a second).
        restart_timer: restarts the step timer's grid (called when the schedule starts).
    """

    def __init__(self, stepper: Stepper, stats: StepStats, ports: dict[str, WheelPorts], recorder: Recorder,
                 logger: RcutilsLogger, restart_timer: Callable[[], None]) -> None:
        self.stepper, self.stats, self.ports, self.recorder = stepper, stats, ports, recorder
        self._logger, self._restart_timer = logger, restart_timer
        self._error_log = Throttle(1.0)
        self._early_at: int | None = None  # the clock when the last step ran before its time (lock-step)

    def _jumped_back(self, now: int) -> bool:
        """Whether the clock reads earlier than when the last step ran: its time, or for a lock-step step
        run before its time, the clock then."""
        schedule = self.stepper.schedule
        return now < (schedule.time_ns(schedule.index) if self._early_at is None else self._early_at)

    def run_due(self, now: int, system_clock: bool) -> None:
        """Run the steps due at ``now`` [ns] (at most MAX_CATCH_UP and CATCH_UP_WALL_S), counting overruns,
        skipped and degraded steps; the first call, and one after the clock jumped back, starts the schedule.

        ``system_clock``: ``now`` is ``time.time_ns()``, so a step finished later than one period after its
        due time is an overrun (sim time jumps with /clock: only the compute budget counts there).
        """
        stepper, stats = self.stepper, self.stats
        schedule = stepper.schedule
        if now <= 0:  # simulated time has not started
            return
        if schedule.start_ns is None or self._jumped_back(now):
            jumped = schedule.start_ns is not None
            if jumped:
                stats.clock_jumps_back += 1
                self._logger.warning("clock jumped back: model reset, inputs wait for new messages")
            # the timer ticks on its own grid (its creation time + k period); restarted now, it ticks
            # just after each step's due time instead of up to a period later
            self._restart_timer()
            stepper.start(now, clock_jumped_back=jumped)
            self._early_at = None
            return
        due = schedule.due(now)
        run = min(due, MAX_CATCH_UP)
        if due > run:
            schedule.skip(due - run)
            stats.skipped_steps += due - run
        if run:
            self._early_at = None
        callback_began = time.perf_counter()
        for i in range(run):
            began = time.perf_counter()
            if i and began - callback_began > CATCH_UP_WALL_S:
                schedule.skip(run - i)
                stats.skipped_steps += run - i
                break
            if not self._timed_step(began, system_clock) and i < run - 1:
                stats.catch_up_steps += 1

    def on_input(self, now: int, system_clock: bool) -> None:
        """Lock-step: after an input at ``now`` [ns], run the due steps, or else the next step if the inputs
        form a complete set and that step is due within one period."""
        stepper = self.stepper
        schedule = stepper.schedule
        if schedule.start_ns is None or not stepper.inputs_complete():
            return
        if schedule.due(now) or self._jumped_back(now):  # the timer's work
            self.run_due(now, system_clock)
        elif schedule.time_ns(schedule.index + 1) - now < schedule.dt_ns:
            self.stats.lockstep_steps += 1
            self._early_at = now
            self._timed_step(time.perf_counter(), system_clock)

    def _timed_step(self, began: float, system_clock: bool) -> bool:
        """One step, timed and counted; returns whether it overran."""
        stats, schedule = self.stats, self.stepper.schedule
        due_ns = self._step()
        wall = time.perf_counter() - began
        stats.steps += 1
        stats.step_time_sum_s += wall
        stats.step_time_max_s = max(stats.step_time_max_s, wall)
        overran = wall > schedule.dt_s or (system_clock and time.time_ns() > due_ns + schedule.dt_ns)
        stats.overruns += overran
        return overran

    def _step(self) -> int:
        """Run one model step of every wheel group and publish its outputs; returns the step's due time [ns]."""
        stats = self.stats
        began = time.perf_counter()
        result = self.stepper.step()
        stats.model_time_s += time.perf_counter() - began
        for exc in result.errors:
            stats.model_errors += 1
            if self._error_log.due():
                self._logger.error(f"model step refused: {exc}")
        stats.degraded_steps += result.degraded
        if result.publish:
            began = time.perf_counter()
            self._publish(result.time_ns, result.phases)
            stats.publish_time_s += time.perf_counter() - began
        return result.time_ns

    def _publish(self, t_ns: int, with_phases: bool) -> None:
        """Publish (and record) the wrench of every wheel, then, with ``with_phases``, the spoke phases and
        spoke clouds stamped like them: no wrench waits for another wheel's cloud."""
        ports_of, recorder = self.ports, self.recorder
        outputs = self.stepper.outputs()
        for out in outputs:
            ports = ports_of[out.wheel.cfg.name]
            wrench = ports.wrench.encode(t_ns, out.wrench)
            ports.wrench_pub.publish(wrench)
            if recorder.active:
                recorder.write_raw(ports.wrench_topic, wrench, t_ns)
        if with_phases:
            for out in outputs:
                ports = ports_of[out.wheel.cfg.name]
                phases = ports.phases.encode(out.phase)
                ports.phase_pub.publish(phases)
                cloud = None
                if ports.cloud_pub is not None:
                    cloud = ports.cloud.encode(t_ns, out.model, out.row)
                    ports.cloud_pub.publish(cloud)
                if recorder.active:
                    recorder.write_raw(ports.phase_topic, phases, t_ns)
                    if cloud is not None:
                        recorder.write_raw(ports.cloud_topic, cloud, t_ns)
        self.stats.published_steps += 1
