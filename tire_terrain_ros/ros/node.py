"""The tyre-terrain node: spoke-model contact wrenches for every configured wheel.

Per wheel it takes the spin (``sensor_msgs/JointState`` on ``joint_states_topic``,
picked by ``<wheel>.joint_name``), the hub velocity (``geometry_msgs/TwistStamped``,
non-spinning hub frame, x forward, y left along the axle, z up) and optionally the hub
height above the surface (``nav_msgs/Odometry`` or ``geometry_msgs/PoseStamped``,
position.x and .z); it publishes the terrain-on-wheel wrench (all six components), the
per-spoke phases, the per-spoke contact state (``sensor_msgs/PointCloud2``) and
``/diagnostics``.

The node holds ROS handles only: what an input changes is :mod:`.inputs`, the stepping
:mod:`.stepper`, running due steps and publishing them :mod:`.step_loop`, the parameters
:mod:`.node_params`, the statuses :mod:`.diagnostics`, the recording :mod:`.recorder`.

Timing: the model advances in fixed steps dt = 1/rate_hz on the node's clock (sim
time with ``use_sim_time``). Step k falls at start + k dt; a timer runs every step
that is due (:mod:`.step_loop`: catch-up limits, overruns, skipped and catch-up steps).
With ``lockstep`` an input that completes a set (every input of every wheel received
since the last step, or, when that step ran while the set came in, the set's rest with
its header stamp: :meth:`.Stepper.inputs_complete`) runs the next step at once, up to one period before its due time,
so a simulator that sends its state at the step rate gets the wrench without waiting
for the grid. A step whose substeps would take longer than ``step_budget_share`` x dt
runs fewer of them and is counted as degraded. Outputs are stamped with their step's time.

Outputs: the wrench of every wheel every ``publish_divisor`` steps; its spoke phases
and its spoke cloud with every ``phase_divisor``-th wrench only (default 10: 100 Hz at
1 kHz steps), stamped like that wrench. The wrench, the phases and the cloud are published as
CDR bytes written into per-wheel templates, and the node runs on rclpy's events executor
where rclpy has it (see :func:`make_executor`).

Parameters: a change applies or is refused with a reason naming the parameter and the
value, whatever its type; accepted tyre changes go into the running model, spoke
state kept; a change of a wheel's spoke count is refused (restart the node for that).

SIGINT and SIGTERM end the node and close its recording within about 0.1 s.
"""
from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, Callable, TypedDict, TypeVar

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import UInt8MultiArray
from std_srvs.srv import SetBool
from visualization_msgs.msg import MarkerArray

from ..bag import RecordingError, cdr
from ..model import ParameterError, SpokeWheels, TireParams
from ..model.kernel import compile_kernels
from ..model.kernel import describe as describe_kernel
from . import messages as m
from .diagnostics import MAX_SUBSTEPS_KEY, Diagnostics, StepStats, substep_limits_text
from .inputs import Drops
from .node_params import NodeConfig, declare, read_config, spec_of
from .param_changes import checked_change
from .param_specs import normalized
from .recorder import Recorder
from .spin import run
from .step_loop import StepLoop, Throttle, WheelPorts
from .stepper import Stepper
from .wake_latency import PM_QOS_PATH, WakeLatency

if TYPE_CHECKING:  # typing.Unpack is new in Python 3.11; the package runs on 3.10
    from typing import Unpack

NODE_NAME = "tire_terrain_node"
#: Largest input message handled [bytes]; a larger one (a JointState of 64 wheels is ~5 kB) is dropped
#: undecoded, so that no single message can hold the executor for long.
MAX_INPUT_BYTES = 1 << 20
#: Inputs: best effort matches reliable and best-effort publishers alike.
INPUT_QOS = qos_profile_sensor_data
OUTPUT_QOS = QoSProfile(depth=10)
_MsgT = TypeVar("_MsgT")
#: An input handler: takes a message of its topic's type and its receipt time, returns the drops.
_Handler = Callable[[_MsgT, int], Drops]


class NodeOptions(TypedDict, total=False):
    """Options of ``rclpy.node.Node`` the node passes on (the name and the automatic declaration are its own)."""

    context: Context | None
    cli_args: list[str] | None
    namespace: str | None
    use_global_arguments: bool
    enable_rosout: bool
    start_parameter_services: bool
    parameter_overrides: list[Parameter] | None
    allow_undeclared_parameters: bool
    enable_logger_service: bool


class TireTerrainNode(Node):
    """Serves terrain contact wrenches of all wheels listed in the ``wheels`` parameter.

    Args:
        model_factory: the model of a group of wheels (see :class:`~.stepper.Stepper`).
        kwargs: passed to ``rclpy.node.Node`` (e.g. ``context``, ``parameter_overrides``).

    Raises:
        ParameterError: a parameter given at start-up is invalid (the message names it).
        RecordingError: ``record`` is true and the bag cannot be created.
    """

    def __init__(self, model_factory: Callable[[list[TireParams]], SpokeWheels] = SpokeWheels,
                 **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(NODE_NAME, automatically_declare_parameters_from_overrides=True, **kwargs)
        self._declared = set(declare(self))
        cfg = self._cfg = read_config(self._values())
        self._wake = WakeLatency()
        if cfg.cpu_wake_latency_us >= 0:
            try:
                self._wake.hold(cfg.cpu_wake_latency_us)
            except OSError as exc:
                self.get_logger().warning(f"cpu_wake_latency_us {cfg.cpu_wake_latency_us}: cannot hold the request "
                                          f"({exc}); running with the system's idle states")
            else:
                self.get_logger().info(f"holding a wake-up latency of at most {cfg.cpu_wake_latency_us} us "
                                       f"({PM_QOS_PATH}) while the node runs")
        # compile (or load from the disk cache) before anything steps, the substep probe included
        ready_s = compile_kernels()
        self.get_logger().info(f"wheel steps run on {describe_kernel()}, ready in {ready_s * 1e3:.0f} ms "
                               "(compiled or loaded from the disk cache before the first step)")
        self._stepper = Stepper(cfg.wheels, cfg.rate_hz, cfg.publish_divisor, cfg.phase_divisor, cfg.limits,
                                model_factory)
        limits = self._stepper.budget_substeps(cfg.step_budget_share * self._stepper.schedule.dt_s)
        self._stats = StepStats()
        self._diagnostics = Diagnostics(NODE_NAME, self._stepper, self._stats)
        self._ports: dict[str, WheelPorts] = {}
        self._pending: NodeConfig | None = None
        self._marker_pub: Publisher | None = None
        self._drop_log, self._error_log = Throttle(1.0), Throttle(1.0)
        recorded: dict[str, tuple[str, QoSProfile]] = {}
        self._create_interfaces(recorded)
        self._recorder = Recorder(recorded, self.get_fully_qualified_name(), self._on_recording_failed)
        self._loop = StepLoop(self._stepper, self._stats, self._ports, self._recorder, self.get_logger(),
                              lambda: self._step_timer.reset())
        self._step_timer = self.create_timer(self._stepper.schedule.dt_s, self._on_step)
        self.create_timer(1.0 / cfg.diagnostics_rate_hz, self._on_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_service(SetBool, "~/record", self._on_record_service)
        self.add_pre_set_parameters_callback(self._normalize_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        if cfg.record:
            self.get_logger().info(f"recording to {self._recorder.start(cfg.record_path, self._custom_data())}")
        for wheel in self._stepper.wheels:
            self.get_logger().info(f"wheel {wheel.cfg.name}: joint {wheel.cfg.joint_name}, "
                                   f"tyre {_describe(wheel.cfg.tire)}")
        self.get_logger().info(f"stepping {len(self._stepper.wheels)} wheel(s) at {cfg.rate_hz:g} Hz on "
                               f"{'sim' if self._sim_time() else 'system'} time, at most {limits} substeps per step")

    # -- set-up -----------------------------------------------------------------------

    def _values(self) -> dict[str, object]:
        return {p.name: p.value for p in self.get_parameters(sorted(self._declared))}

    def _sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    def _create_interfaces(self, recorded: dict[str, tuple[str, QoSProfile]]) -> None:
        stepper = self._stepper
        self._subscribe(JointState, self._cfg.joint_states_topic, "joint_states_topic", stepper.joint_state,
                        recorded)
        for wheel in stepper.wheels:
            cfg = wheel.cfg
            self._subscribe(TwistStamped, cfg.twist_topic, f"{cfg.name}.twist_topic",
                            lambda msg, now, name=cfg.name: stepper.twist(name, msg, now), recorded)
            if cfg.height_topic:
                height_type = Odometry if cfg.height_source == "odometry" else PoseStamped
                self._subscribe(height_type, cfg.height_topic, f"{cfg.name}.height_topic",
                                lambda msg, now, name=cfg.name: stepper.height(name, msg, now), recorded)
            self._ports[cfg.name] = WheelPorts(
                wheel, self._publish_on(WrenchStamped, cfg.wrench_topic, f"{cfg.name}.wrench_topic", recorded),
                self._publish_on(UInt8MultiArray, cfg.phase_topic, f"{cfg.name}.phase_topic", recorded),
                self._publish_on(PointCloud2, cfg.spoke_cloud_topic, f"{cfg.name}.spoke_cloud_topic", recorded)
                if cfg.spoke_cloud_topic else None)
        self._diag_pub = self._publish_on(DiagnosticArray, "/diagnostics", "", recorded)
        if self._sim_time():  # recorded, so that a replay can drive the clock
            self._subscribe(ClockMsg, "/clock", "use_sim_time", None, recorded)

    def _subscribe(self, msg_type: type[_MsgT], topic: str, param: str, handler: _Handler[_MsgT] | None,
                   recorded: dict[str, tuple[str, QoSProfile]]) -> None:
        resolved: list[str] = []

        def on_data(data: bytes) -> None:
            self._on_input(resolved[0], msg_type, data, handler)
        try:
            sub = self.create_subscription(msg_type, topic, on_data, INPUT_QOS, raw=True)
        except InvalidTopicNameException as exc:
            raise ParameterError(param, topic, f"invalid topic name ({exc})") from None
        resolved.append(sub.topic_name)
        recorded[sub.topic_name] = (m.type_name(msg_type), INPUT_QOS)

    def _publish_on(self, msg_type: type, topic: str, param: str,
                    recorded: dict[str, tuple[str, QoSProfile]]) -> Publisher:
        try:
            pub = self.create_publisher(msg_type, topic, OUTPUT_QOS)
        except InvalidTopicNameException as exc:
            raise ParameterError(param, topic, f"invalid topic name ({exc})") from None
        recorded[pub.topic_name] = (m.type_name(msg_type), OUTPUT_QOS)
        return pub

    # -- inputs -----------------------------------------------------------------------

    def _now_ns(self) -> int:
        """The node's clock [ns]: sim time when it is active, else the system clock (as ``Clock.now``,
        without building a ``Time``: this runs for every input and step)."""
        clock = self.get_clock()
        return clock.now().nanoseconds if clock.ros_time_is_active else time.time_ns()

    def _on_input(self, topic: str, msg_type: type[_MsgT], data: bytes, handler: _Handler[_MsgT] | None) -> None:
        began = time.perf_counter()
        now = self._now_ns()
        self._recorder.write_raw(topic, data, now)
        if handler is not None:
            self._handle(topic, msg_type, data, handler, now)
        stats = self._stats
        stats.inputs += 1
        stats.input_time_s += time.perf_counter() - began
        if handler is not None and self._cfg.lockstep:  # the step it may run is timed as a step
            self._loop.on_input(now, not self._sim_time())

    def _handle(self, topic: str, msg_type: type[_MsgT], data: bytes, handler: _Handler[_MsgT], now: int) -> None:
        if len(data) > MAX_INPUT_BYTES:
            self._log_drops([self._stepper.drop_malformed(f"{topic}: {len(data)} bytes, too large (at most "
                                                          f"{MAX_INPUT_BYTES})")])
            return
        try:  # the bag package's CDR decoder: the same messages as rclpy's, in a third to half the time
            msg = cdr.deserialize(data, msg_type)
        except Exception as exc:  # noqa: BLE001 - a payload that is not this type, whatever the middleware let through
            self._log_drops([self._stepper.drop_malformed(f"{topic}: cannot deserialize ({exc})")])
            return
        try:
            drops = handler(msg, now)
        except Exception as exc:  # noqa: BLE001 - no input may end the node; counted and logged instead
            drops = [self._stepper.drop_malformed(f"{topic}: {type(exc).__name__}: {exc}")]
            if self._error_log.due():
                self.get_logger().error(f"input on {topic} raised {type(exc).__name__}: {exc}")
        if drops:
            self._log_drops(drops)

    def _log_drops(self, drops: Drops) -> None:
        for wheel, exc in drops:
            if self._drop_log.due():
                where = "" if wheel is None else f"wheel {wheel}: "
                self.get_logger().warning(f"{where}dropped input, {str(exc)[:300]}")

    # -- stepping -------------------------------------------------------------------------

    def _on_step(self) -> None:
        """The step timer: run the steps that are due (:meth:`.StepLoop.run_due`)."""
        self._loop.run_due(self._now_ns(), not self._sim_time())

    # -- diagnostics ------------------------------------------------------------------

    def _on_diagnostics(self) -> None:
        began = time.perf_counter()
        now = self._now_ns()
        writer = self._recorder.writer
        data = m.encode_diagnostic_array(now, self._diagnostics.statuses(now, {
            "rate_hz": self._cfg.rate_hz, "clock": "sim" if self._sim_time() else "system",
            "recording": "" if writer is None else str(writer.path),
            "recorded_messages": 0 if writer is None else writer.message_count}))
        self._diag_pub.publish(data)
        self._recorder.write_raw(self._diag_pub.topic_name, data, now)
        if self._cfg.markers:
            if self._marker_pub is None:
                self._marker_pub = self.create_publisher(MarkerArray, "~/spoke_markers", OUTPUT_QOS)
            schedule = self._stepper.schedule
            stamp = schedule.time_ns(schedule.index) if schedule.start_ns is not None else now
            self._marker_pub.publish(self._diagnostics.markers(stamp))
        self._stats.diagnostics_time_s += time.perf_counter() - began

    # -- parameters -------------------------------------------------------------------

    def _normalize_parameters(self, params: list[Parameter]) -> list[Parameter]:
        """Numbers given as text or as integers become the parameter's own type before they are set, so that
        a dump shows them as they are used (:func:`~.param_specs.normalized`). Never raises."""
        try:
            wheels = [w.name for w in self._cfg.wheels]
            out = []
            for p in params:
                spec = spec_of(p.name, wheels, self._cfg.hub_frame_suffix) if p.name in self._declared else None
                value = p.value if spec is None or p.type_ == Parameter.Type.NOT_SET else normalized(spec, p.value)
                out.append(p if value is p.value else Parameter(p.name, value=value))
            return out
        except Exception:  # noqa: BLE001 - leave the change as given; the check refuses what is wrong
            return params

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a change as a whole (:func:`~.param_changes.checked_change`); only the recording
        starts or stops here. Never raises."""
        cfg = checked_change(params, self._declared, self._values(), self._cfg)
        if isinstance(cfg, str):
            return SetParametersResult(successful=False, reason=cfg)
        if any(p.name == "record" for p in params) and cfg.record != self._recorder.active:
            try:
                if cfg.record:
                    self.get_logger().info(f"recording to {self._recorder.start(cfg.record_path, self._custom_data())}")
                else:
                    self.get_logger().info(self._recorder.stop())
            except RecordingError as exc:
                return SetParametersResult(successful=False, reason=f"parameter 'record' = {cfg.record}: {exc}")
        self._pending = cfg
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply an accepted change: settings, limits and tyre parameters into the running model."""
        cfg, self._pending = self._pending, None
        if cfg is None:
            return
        old, self._cfg = self._cfg, cfg
        stepper = self._stepper
        stepper.publish_divisor, stepper.phase_divisor = cfg.publish_divisor, cfg.phase_divisor
        stepper.set_limits(cfg.limits)
        if cfg.step_budget_share != old.step_budget_share:
            limits = stepper.budget_substeps(cfg.step_budget_share * stepper.schedule.dt_s)
            self.get_logger().info(f"at most {limits} substeps per step")
        for wheel_cfg in cfg.wheels:
            self._ports[wheel_cfg.name].set_frame(wheel_cfg.frame_id)
        for group in stepper.set_wheels(cfg.wheels):
            names = ", ".join(w.cfg.name for w in group.wheels)
            self.get_logger().info(f"tyre of {names} now {', '.join(_describe(w.cfg.tire) for w in group.wheels)}")

    # -- recording --------------------------------------------------------------------

    def _custom_data(self) -> dict[str, str]:
        """What a recording's metadata carries for a replay: the substep limits."""
        return {MAX_SUBSTEPS_KEY: substep_limits_text(self._stepper)}

    def _on_recording_failed(self, reason: str) -> None:
        self.get_logger().error(reason)
        self.set_parameters([Parameter("record", Parameter.Type.BOOL, False)])

    def _on_record_service(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        result = self.set_parameters([Parameter("record", Parameter.Type.BOOL, bool(request.data))])[0]
        response.success = result.successful
        writer = self._recorder.writer
        if not result.successful:
            response.message = result.reason
        elif writer is not None:
            response.message = f"recording to {writer.path}"
        else:
            response.message = self._recorder.last or "not recording"
        return response

    def close(self) -> None:
        """Close the recording, if any, and withdraw the wake-up latency request (call before destroying
        the node)."""
        self._wake.release()
        try:
            last = self._recorder.stop()
        except RecordingError as exc:
            self.get_logger().error(f"closing the recording failed: {exc}")
        else:
            if last:
                self.get_logger().info(last)


def _describe(tire: TireParams) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in tire.to_mapping().items())


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM (:func:`~.spin.run`), then end the process; 2 when it cannot start."""
    return run(TireTerrainNode, NODE_NAME, args, end_process=True)


if __name__ == "__main__":
    sys.exit(main())
