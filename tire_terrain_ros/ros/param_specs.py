"""Every parameter of the node: kind, default, range and description, and the check of one value.

All parameters are declared with dynamic typing, so that a value of the wrong type
reaches :func:`check` and is refused with a reason that names the parameter and the
value (rclpy's own type check names neither). Ranges go into the descriptors
(``FloatingPointRange`` / ``IntegerRange``, shown by ``ros2 param describe``); rclpy
applies them to values of the parameter's own type before the node sees them. Parameters
that are fixed while the node runs accept their current value again (so that ``ros2
param load`` of a ``ros2 param dump`` succeeds) and refuse any other; they are not
``read_only`` in the descriptor, which rclpy would refuse even the same value with, but
say so in ``additional_constraints``. A per-wheel tyre override holds ``''`` while unset
(never null, which a parameter file cannot carry).
"""
from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, fields, is_dataclass
from typing import TypeGuard, Union

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..model import INF, VARIANTS, ParameterError, TireParams
from ..model.effects import FIELD_DOCS, FIELD_LIMITS

#: A parameter value as the node uses it, after :func:`check`.
ParamValue = Union[bool, int, float, str, list[str]]
#: Required tyre fields default to the bundled default tyre (config/tractor_rear_loam.yaml).
DEFAULT_TIRE: dict[str, float] = {"radius_m": 0.88, "spokes": 360, "k_w_par": 5.0e5, "k_w_perp": 1.0e6,
                                "k_f_par": 8.0e5, "k_f_perp": 1.5e6, "mu": 0.65}
HEIGHT_SOURCES = ("odometry", "pose")
#: Largest finite stiffness [N/m per rad]: beyond it the energies (F^2 / k) overflow; .inf is rigid.
MAX_FINITE_STIFFNESS = 1e15
#: Longest text value (frame ids, paths, topics) [characters].
MAX_TEXT = 4096
FIXED = "fixed while the node runs: the current value is accepted again, another is refused (restart to change)"
UNSET = ""  # a per-wheel override (or a lateral stiffness: its tangential value) that is not set


@dataclass(frozen=True)
class Spec:
    """One parameter: its kind (float, int, bool, str, str_list), default, closed range and description.

    A float range with ``high`` = inf takes .inf; ``stiffness`` adds the rule
    ``0 < k <= MAX_FINITE_STIFFNESS or k = inf``; ``choices`` lists the strings allowed.
    """

    kind: str
    default: ParamValue
    description: str
    low: float | None = None
    high: float | None = None
    fixed: bool = False
    stiffness: bool = False
    choices: tuple[str, ...] = ()
    max_len: int = MAX_TEXT

    def descriptor(self, name: str) -> ParameterDescriptor:
        constraints = [FIXED] if self.fixed else []
        if self.stiffness:
            constraints.append(f"> 0 and at most {MAX_FINITE_STIFFNESS:g}, or .inf (rigid)")
        if self.choices:
            constraints.append("one of " + ", ".join(repr(c) for c in self.choices))
        d = ParameterDescriptor(name=name, description=self.description, dynamic_typing=True,
                                additional_constraints="; ".join(constraints))
        if self.kind == "float" and self.low is not None and self.high is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.low), to_value=float(self.high),
                                                         step=0.0)]
        elif self.kind == "int" and self.low is not None and self.high is not None:
            d.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
        return d

    def override(self, wheel: str, key: str) -> "Spec":
        """The spec of ``<wheel>.tire.<key>``: this one, unset by default."""
        return Spec(self.kind, UNSET, f"{wheel}'s own tire.{key} ('' = the shared value): {self.description}",
                    self.low, self.high, self.fixed, self.stiffness, self.choices)


def _is_number(value: object) -> TypeGuard[int | float]:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number_text(name: str, text: str, kind: str) -> int | float:
    """A number written as text (a YAML 1.1 reader gives ``3.7e3`` as a string)."""
    try:
        return int(text) if kind == "int" else float(text)
    except ValueError:
        raise ParameterError(name, text[:80], f"must be {'an integer' if kind == 'int' else 'a number'}, "
                                              "not text") from None


def normalized(spec: Spec, value: object) -> object:
    """``value`` as the parameter's own type where it means one: numbers written as text (``ros2 param
    load`` reads a dumped ``.inf`` back as the text 'inf') and integers given for a float. Anything
    else is returned as it is, for :func:`check` to judge."""
    if spec.kind not in ("float", "int"):
        return value
    if isinstance(value, str):
        try:
            value = int(value) if spec.kind == "int" else float(value)
        except ValueError:
            return value
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool) and abs(value) <= 2**53:
        return float(value)  # exactly: a larger integer is left for check() to judge as given
    return value


def _span(spec: Spec) -> str:
    return f"[{spec.low:g}, {spec.high:g}]"


def check(name: str, spec: Spec, value: object) -> ParamValue:
    """The value of parameter ``name`` as the node uses it.

    Raises:
        ParameterError: naming ``name`` and ``value``, with what is allowed.
    """
    kind = spec.kind
    if isinstance(value, str) and kind in ("float", "int"):
        value = _number_text(name, value, kind)
    if kind == "float":
        if not _is_number(value):
            raise ParameterError(name, value, f"must be a number, not {type(value).__name__}")
        v = float(value)
        if math.isnan(v):
            raise ParameterError(name, value, "is not a number (NaN)")
        if spec.stiffness:
            if not (0.0 < v <= MAX_FINITE_STIFFNESS or v == INF):
                raise ParameterError(name, value, f"stiffness must be > 0 and at most {MAX_FINITE_STIFFNESS:g}, "
                                                  "or .inf for rigid")
        elif spec.low is not None and spec.high is not None and not spec.low <= v <= spec.high:
            raise ParameterError(name, value, f"must be in {_span(spec)}")
        return v
    if kind == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            raise ParameterError(name, value, f"must be an integer, not {type(value).__name__}")
        if spec.low is not None and spec.high is not None and not spec.low <= value <= spec.high:
            raise ParameterError(name, value, f"must be an integer in [{int(spec.low)}, {int(spec.high)}]")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParameterError(name, value, f"must be true or false, not {type(value).__name__}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ParameterError(name, value, f"must be a string, not {type(value).__name__}")
        if len(value) > spec.max_len or "\0" in value:
            raise ParameterError(name, value[:80] + ("..." if len(value) > 80 else ""),
                                 f"must be a string of at most {spec.max_len} characters without NUL")
        if spec.choices and value not in spec.choices:
            raise ParameterError(name, value, f"must be one of {', '.join(repr(c) for c in spec.choices)}")
        return value
    if kind == "str_list":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ParameterError(name, value, "must be a list of strings")
        return list(value)
    raise ParameterError(name, value, f"has an unknown kind {kind!r}")  # a spec table error


# -- the node's parameters -----------------------------------------------------------------------


GLOBAL: dict[str, Spec] = {
    "rate_hz": Spec("float", 1000.0, "model step rate; dt = 1/rate_hz on the node's clock [Hz]", 1.0, 1e5, True),
    "publish_divisor": Spec("int", 1, "publish the wrench every this many model steps", 1, 100_000),
    "phase_divisor": Spec("int", 10, "publish the spoke phases with every this many-th wrench (they are "
                                     "diagnostics)", 1, 100_000),
    "diagnostics_rate_hz": Spec("float", 10.0, "rate of /diagnostics and of the markers, on the steady clock [Hz]",
                                0.1, 1000.0, True),
    "markers": Spec("bool", False, "publish visualization_msgs/MarkerArray of the spokes on ~/spoke_markers"),
    "lockstep": Spec("bool", False, "run the next step as soon as an input completes a set (every input of every "
                                    "wheel received since the last step), up to one period dt before its due time, "
                                    "instead of at its due time: for simulators that send the state at the step rate "
                                    "and wait for the wrench"),
    "cpu_wake_latency_us": Spec("int", -1, "while the node runs, ask the kernel (PM QoS, /dev/cpu_dma_latency) "
                                          "for idle states the cores leave within this time, as real-time tools "
                                          "do; 0 keeps idle cores polling, -1 leaves the system's setting [us]",
                                -1, 10_000_000, True),
    "input_timeout_s": Spec("float", 0.1, "an input older than this is stale: WARN, and its rates no longer move "
                                          "the hub (positions and spin hold) [s]", 1e-3, 3600.0),
    "max_hub_speed_m_s": Spec("float", 100.0, "a hub twist with |vx|, |vy| or |vz| above this is dropped as "
                                              "implausible [m/s]", 1e-3, 1e4),
    "max_spin_rate_rad_s": Spec("float", 1000.0, "a joint velocity with a magnitude above this is dropped as "
                                                 "implausible [rad/s]", 1e-3, 1e5),
    "max_position_step_m": Spec("float", 0.5, "a height input whose x or height differs more than this from the "
                                              "hub's current position is dropped as implausible (while the input "
                                              "is fresh) [m]", 1e-6, 1e3),
    "step_budget_share": Spec("float", 5.0, "step periods dt the model may spend on one step (a bound against "
                                            "stalls, not a real-time guarantee); a step "
                                            "that needs longer runs fewer substeps and counts as degraded",
                              0.01, 100.0),
    "hub_frame_suffix": Spec("str", "_hub", "default <wheel>.frame_id is <wheel> followed by this suffix",
                             fixed=True, max_len=255),
    "record": Spec("bool", False, "record inputs and outputs to a rosbag2 MCAP bag (also the ~/record service)"),
    "record_path": Spec("str", "", "bag folder of the next recording; '' = runs/<timestamp>"),
    "joint_states_topic": Spec("str", "/joint_states", "sensor_msgs/JointState with the spin of every wheel",
                               fixed=True, max_len=255),
}
WHEELS_SPEC = Spec("str_list", ["wheel"], "names of the wheels served", fixed=True)


def wheel_specs(wheel: str, hub_frame_suffix: str, radius_m: float) -> dict[str, Spec]:
    """Per-wheel parameters (without the ``<wheel>.`` prefix)."""
    return {
        "joint_name": Spec("str", f"{wheel}_joint", "joint of this wheel in the JointState messages", fixed=True,
                           max_len=255),
        "frame_id": Spec("str", f"{wheel}{hub_frame_suffix}", "frame of the wrench and markers (non-spinning hub)",
                         max_len=255),
        "start_height_m": Spec("float", radius_m, "hub height above the surface until a height input arrives [m]",
                               1e-6, 1e4, True),
        "twist_topic": Spec("str", f"{wheel}/hub_twist", "geometry_msgs/TwistStamped hub velocity (x fwd, y left, "
                                                         "z up)", fixed=True, max_len=255),
        "height_topic": Spec("str", "", "hub height input; '' = integrate the twist from start_height_m", fixed=True,
                             max_len=255),
        "height_source": Spec("str", "odometry", "type on height_topic: odometry (nav_msgs/Odometry) or pose "
                                                 "(geometry_msgs/PoseStamped)", fixed=True, choices=HEIGHT_SOURCES),
        "wrench_topic": Spec("str", f"{wheel}/contact_wrench", "geometry_msgs/WrenchStamped output", fixed=True,
                             max_len=255),
        "phase_topic": Spec("str", f"{wheel}/spoke_phases", "std_msgs/UInt8MultiArray per-spoke phase codes",
                            fixed=True, max_len=255),
        "spoke_cloud_topic": Spec("str", f"{wheel}/spoke_cloud", "sensor_msgs/PointCloud2 of the spokes in contact "
                                                                 "(anchor, phase, forces), with the phases; '' = off",
                                  fixed=True, max_len=255),
    }


_TIRE: dict[str, Spec] = {
    "variant": Spec("str", "", "one of rigid-on-compliant, compliant-on-rigid, compliant-on-compliant; '' = from "
                               "the stiffnesses", choices=("", *VARIANTS)),
    "radius_m": Spec("float", 0.88, "undeformed radius R [m]", 1e-3, 50.0),
    "spokes": Spec("int", 360, "spoke count M; a running wheel keeps its count (restart to change)", 3, 20_000),
    "k_w_par": Spec("float", 5e5, "tyre circumferential stiffness [N/m per rad], .inf = rigid", 0.0, INF,
                    stiffness=True),
    "k_w_perp": Spec("float", 1e6, "tyre radial stiffness [N/m per rad], .inf = rigid", 0.0, INF, stiffness=True),
    "k_f_par": Spec("float", 8e5, "terrain tangential stiffness [N/m per rad], .inf = rigid", 0.0, INF,
                    stiffness=True),
    "k_f_perp": Spec("float", 1.5e6, "terrain normal stiffness [N/m per rad], .inf = rigid", 0.0, INF,
                     stiffness=True),
    "mu": Spec("float", 0.65, "Coulomb friction coefficient", 0.0, 10.0),
    "c1": Spec("float", 0.0, "tangential damping at the spoke tip [N s/m per rad]", 0.0, 1e12),
    "c2": Spec("float", 0.0, "normal damping at the spoke tip [N s/m per rad]", 0.0, 1e12),
    "k_w_lat": Spec("float", UNSET, "tyre lateral stiffness, along the axle [N/m per rad], .inf = rigid; "
                                    "'' = k_w_par", 0.0, INF, stiffness=True),
    "k_f_lat": Spec("float", UNSET, "terrain lateral stiffness, across the heading [N/m per rad], .inf = rigid; "
                                    "'' = k_f_par", 0.0, INF, stiffness=True),
    "effects.sinkage_exponent": Spec("float", 1.0, "pressure-sinkage exponent n (1 = linear)", 0.2, 3.0),
    "effects.plastic_ratio": Spec("float", 0.0, "share of the deepest penetration the terrain keeps (rut)", 0.0,
                                  1.0),
    "effects.slip_sinkage": Spec("float", 0.0, "terrain dug away per metre of anchor slip [m/m]", 0.0, 10.0),
    "effects.bulldozing_n_m2": Spec("float", 0.0, "bulldozing resistance c_b x deflection^2 [N/m^2]", 0.0, 1e12),
    "effects.shear_length_m": Spec("float", 0.0, "Janosi-Hanamoto shear length K [m] (0 = Coulomb)", 0.0, 100.0),
    "effects.rate_friction": Spec("float", 0.0, "slip-rate friction gain c in mu (1 + c ln(1 + |v|/v_ref))", 0.0,
                                  100.0),
    "effects.rate_friction_ref_m_s": Spec("float", 0.01, "reference sliding speed v_ref [m/s]", 1e-9, 100.0),
}


def tire_defaults() -> dict[str, ParamValue | None]:
    """Tyre parameter keys (without ``tire.``) and defaults; nested sets flatten to ``a.b``."""
    out: dict[str, ParamValue | None] = {"variant": ""}
    for f in fields(TireParams):
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            default = DEFAULT_TIRE.get(f.name)
        if is_dataclass(default):
            out.update({f"{f.name}.{g.name}": getattr(default, g.name) for g in fields(default)})
        else:
            out[f.name] = default
    return out


def _effect_spec(key: str, default: ParamValue) -> Spec | None:
    """The spec of ``effects.<field>`` from the model's own limits and docs, or None for another key."""
    field = key[len("effects."):] if key.startswith("effects.") else None
    if field not in FIELD_LIMITS:
        return None
    low, high, _, _ = FIELD_LIMITS[field]
    kind = "int" if isinstance(default, int) and not isinstance(default, bool) else "float"
    return Spec(kind, default, FIELD_DOCS.get(field, "tyre model effect"), low, high)


def tire_specs() -> dict[str, Spec]:
    """Specs of the shared tyre parameters (without ``tire.``), defaults from the model's own."""
    out = {}
    for key, model_default in tire_defaults().items():
        default = UNSET if model_default is None else model_default
        known = _TIRE.get(key) or _effect_spec(key, default)
        if known is None:  # a model field this table does not know yet: a plain number
            kind = "int" if isinstance(default, int) and not isinstance(default, bool) else "float"
            known = Spec(kind, default, "tyre model parameter (tire_terrain_ros.model)")
        out[key] = Spec(known.kind, default, known.description, known.low, known.high, known.fixed,
                        known.stiffness, known.choices)
    return out
