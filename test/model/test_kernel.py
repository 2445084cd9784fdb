"""The compiled kernel against the NumPy reference: the same phases, and outputs to 1e-12, step for step."""
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tire_terrain_ros.model import INF, KinematicsError, ParameterError, SpokeWheels, TireParams, steady_rolling
from tire_terrain_ros.model.effects import Effects
from tire_terrain_ros.model.kernel import available
from tire_terrain_ros.model.kernel.layout import LEDGER, SPOKE_STATE
from tire_terrain_ros.model.loading import load_deflection

from .helpers import run_without_numba

pytestmark = pytest.mark.skipif(not available(), reason="numba cannot be imported here")

FORCES = [LEDGER.index(k) for k in ("force_x_n", "force_y_n", "force_z_n")]
TORQUES = [LEDGER.index(k) for k in ("torque_x_nm", "torque_y_nm", "torque_z_nm")]
ENERGIES = [i for i, k in enumerate(LEDGER) if k.endswith("_j")]
POWERS = [i for i, k in enumerate(LEDGER) if k.endswith("_w")]

#: One entry per effect, a value that switches it on (shaping fields drawn with it).
EFFECTS = {
    "sinkage_exponent": st.sampled_from([0.6, 1.4, 2.0]).map(lambda n: {"sinkage_exponent": n}),
    "plastic": st.floats(0.05, 0.6).map(lambda r: {"plastic_ratio": r}),
    "slip_sinkage": st.floats(0.005, 0.2).map(lambda v: {"slip_sinkage": v}),
    "excavation": st.tuples(st.floats(0.002, 0.05), st.floats(0.005, 0.2)).map(
        lambda t: {"excavation_depth_m": t[0], "excavation_scale_m": t[1]}),
    "bulldozing": st.floats(1e3, 1e6).map(lambda v: {"bulldozing_n_m2": v}),
    "soil_wedge": st.tuples(st.floats(0.0, 1e5), st.floats(1e2, 1e5)).map(
        lambda t: {"soil_wedge_weight_n_m3": t[0], "soil_wedge_cohesion_n_m2": t[1]}),
    "side_wedge": st.floats(1e3, 1e5).map(lambda v: {"side_wedge_n_m3": v}),
    "shear": st.floats(0.002, 0.1).map(lambda v: {"shear_length_m": v}),
    "rate_friction": st.tuples(st.floats(0.01, 0.3), st.floats(0.001, 0.5)).map(
        lambda t: {"rate_friction": t[0], "rate_friction_ref_m_s": t[1]}),
    "grouser_thrust": st.tuples(st.floats(0.005, 0.05), st.integers(4, 40)).map(
        lambda t: {"grouser_height_m": t[0], "grouser_count": t[1]}),
}

stiffness = st.floats(1e4, 1e7)


@st.composite
def tyres(draw: st.DrawFn, spokes: int) -> TireParams:
    """A random valid parameter set: variant, stiffnesses, friction, damping and a few effects."""
    variant = draw(st.sampled_from(["compliant-on-compliant", "rigid-on-compliant", "compliant-on-rigid"]))
    k = {name: draw(stiffness) for name in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")}
    if variant == "rigid-on-compliant":
        k["k_w_par"] = k["k_w_perp"] = INF
    elif variant == "compliant-on-rigid":
        k["k_f_par"] = k["k_f_perp"] = INF
    effects: dict[str, float] = {}
    for name in draw(st.lists(st.sampled_from(sorted(EFFECTS)), max_size=3, unique=True)):
        effects.update(draw(EFFECTS[name]))
    damped = draw(st.booleans())
    lateral = {}
    if draw(st.booleans()):  # lateral stiffnesses of their own (else the tangential ones)
        if variant != "rigid-on-compliant":
            lateral["k_w_lat"] = draw(stiffness)
        if variant != "compliant-on-rigid":
            lateral["k_f_lat"] = draw(stiffness)
    try:
        return TireParams(radius_m=draw(st.floats(0.2, 1.0)), spokes=spokes, mu=draw(st.floats(0.0, 1.2)),
                          c1=draw(st.floats(0.0, 3e3)) if damped else 0.0,
                          c2=draw(st.floats(0.0, 3e3)) if damped else 0.0, effects=Effects(**effects), **k,
                          **lateral)
    except ParameterError:  # e.g. a non-linear terrain spring with mu beyond the tyre's cap
        assume(False)
        raise


def drive(wheels: SpokeWheels, kinematics: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """Step through (steps, 6, N) kinematics; per step the phases, ledger, spoke state and window forces."""
    wheels.reset(kinematics[0, 0], kinematics[0, 1], kinematics[0, 4])
    out = []
    for kin in kinematics[1:]:
        wheels.step(1e-3, *kin)
        forces = np.concatenate([wheels.spoke_force_n, wheels.spoke_force_y_n[..., None]], axis=-1)
        out.append((wheels.phase.copy(), wheels._ledger.copy(), wheels._state.copy(), forces,
                    wheels.substeps_last))
    return out


def drive_from_reference(ref: SpokeWheels, fast: SpokeWheels, kinematics: np.ndarray
                         ) -> tuple[list[tuple[np.ndarray, ...]], list[tuple[np.ndarray, ...]]]:
    """Step both through the kinematics, ``fast`` restarted from ``ref``'s state before every step: each
    step compares the kernel with the reference from the same state, so what is compared is one step's
    error, not its growth along a trajectory that amplifies it."""
    ref.reset(kinematics[0, 0], kinematics[0, 1], kinematics[0, 4])
    out_ref, out_fast = [], []
    for kin in kinematics[1:]:
        fast.restore(ref.snapshot())
        for wheels, out in ((ref, out_ref), (fast, out_fast)):
            wheels.step(1e-3, *kin)
            forces = np.concatenate([wheels.spoke_force_n, wheels.spoke_force_y_n[..., None]], axis=-1)
            out.append((wheels.phase.copy(), wheels._ledger.copy(), wheels._state.copy(), forces,
                        wheels.substeps_last))
    return out_ref, out_fast


def scenario(radius: np.ndarray, deflection: float, slip: float, spin_rate: float, steps: int,
             slip_angle: float = 0.0) -> np.ndarray:
    """Drop onto the terrain, roll at a slip (rising to it), lift off: onset, slip and exit all happen.
    With a slip angle [rad] the hub also moves sideways, the angle swinging through zero and back,
    so lateral sliding, sticking and the return to the planar step all occur (8 rows, else 6)."""
    t = np.arange(steps + 1)[:, None] * 1e-3
    n = radius.size
    ramp = np.clip(t / (0.3 * steps * 1e-3), 0.0, 1.0)
    lift = np.clip((t - 0.75 * steps * 1e-3) / (0.2 * steps * 1e-3), 0.0, 1.0)
    height = radius + 0.01 * radius - (deflection * radius + 0.01 * radius) * ramp + 1.5 * (
        deflection * radius + 0.01 * radius) * lift + 0.002 * radius * np.sin(40.0 * t + np.arange(n))
    spin = spin_rate * t + 0.37 * np.arange(n)
    speed = radius * spin_rate * (1.0 - slip * ramp)
    x = np.cumsum(speed * 1e-3, axis=0)
    vz = np.gradient(height, 1e-3, axis=0)
    shape = (steps + 1, n)
    rows = [x, height, speed, vz, spin, spin_rate]
    if slip_angle:
        vy = -speed * np.tan(slip_angle * np.cos(12.0 * t) * (t < 0.6 * steps * 1e-3))
        rows += [np.cumsum(vy * 1e-3, axis=0), vy]
    return np.stack([np.broadcast_to(a, shape) for a in rows], axis=1)


#: Effects whose laws call expm1 or log1p: NumPy evaluates them with its own SIMD code, which differs from
#: the C library's (the kernel's) by one ulp in a few % of arguments. Excavation feeds a spoke's slip travel
#: back into its penetration, so over a hundred steps of full sliding those ulps grow: typically to ~1e-11 of
#: the load, and to 7e-7 of the load in the worst draw found (excavation of 47 mm over a 6 mm scale: more slip digs deeper, which changes the slip, a loop of
#: gain above one that amplifies any difference step after step). With these effects on, the trajectory test
#: compares each step from the reference's state (:func:`drive_from_reference`), to 1e-10.
ULP_EFFECTS = ("excavation_depth_m", "shear_length_m", "rate_friction")


def tolerance(params: list[TireParams]) -> float:
    """1e-12, or 1e-10 where an effect of :data:`ULP_EFFECTS` is on."""
    return 1e-10 if any(getattr(p.effects, name) > 0.0 for p in params for name in ULP_EFFECTS) else 1e-12


def assert_agree(ref: list, fast: list, radius: float, rel: float = 1e-12) -> None:
    """Phases equal at every step; forces and torques to ``rel`` of the largest load (times R), energies to
    ``rel`` of the largest energy, powers of the largest power, anchors to ``rel`` R."""
    load = max(1e-9, max(float(np.abs(r[1][FORCES]).max()) for r in ref))
    energy = max(1e-12, max(float(np.abs(r[1][ENERGIES]).max()) for r in ref))
    power = max(1e-12, max(float(np.abs(r[1][POWERS]).max()) for r in ref))
    anchors = [SPOKE_STATE.index("anchor_x_m"), SPOKE_STATE.index("anchor_y_m")]
    for k, (a, b) in enumerate(zip(ref, fast)):
        assert np.array_equal(a[0], b[0]), f"step {k}: phases differ at {np.argwhere(a[0] != b[0])[:5].tolist()}"
        assert a[4] == b[4], f"step {k}: substeps {a[4]} != {b[4]}"
        d = np.abs(a[1] - b[1])
        assert d[FORCES].max() <= rel * load, f"step {k}: force differs by {d[FORCES].max() / load:.2e} of the load"
        assert d[TORQUES].max() <= rel * load * radius, f"step {k}: torque"
        assert d[ENERGIES].max() <= rel * energy, f"step {k}: energy differs by {d[ENERGIES].max() / energy:.2e}"
        assert d[POWERS].max() <= rel * power, f"step {k}: power"
        np.testing.assert_allclose(b[3], a[3], rtol=0.0, atol=rel * load, err_msg=f"step {k}: spoke forces")
        contact = a[0] != 0
        for anchor in anchors:
            np.testing.assert_allclose(b[2][anchor][contact], a[2][anchor][contact], rtol=0.0,
                                       atol=rel * radius, err_msg=f"step {k}: anchors")


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data(), spokes=st.sampled_from([36, 90, 180]), n_wheels=st.integers(1, 3),
       deflection=st.floats(0.01, 0.08), slip=st.floats(-0.6, 0.6), spin_rate=st.floats(0.5, 6.0),
       slip_angle=st.one_of(st.just(0.0), st.floats(-1.2, 1.2)), always_3d=st.booleans())
def test_kernel_agrees_with_numpy_phase_for_phase(data, spokes, n_wheels, deflection, slip, spin_rate, slip_angle,
                                                  always_3d):
    """Random variants, stiffnesses (lateral too), damping and effects, one parameter set per wheel;
    planar, 3-D at a swinging slip angle, and the disc forced on a planar motion."""
    params = [data.draw(tyres(spokes)) for _ in range(n_wheels)]
    radius = np.array([p.radius_m for p in params])
    kin = scenario(radius, deflection, slip, spin_rate, 120, slip_angle)
    numpy_wheels = SpokeWheels(params, backend="numpy", always_3d=always_3d)
    numba_wheels = SpokeWheels(params, backend="numba", always_3d=always_3d)
    if tolerance(params) > 1e-12:  # expm1/log1p ulps: step by step from the same state
        ref, fast = drive_from_reference(numpy_wheels, numba_wheels, kin)
    else:
        ref, fast = drive(numpy_wheels, kin), drive(numba_wheels, kin)
    assert max(float(r[1][FORCES[2]].max()) for r in ref) > 0.0  # the wheels did touch
    assert_agree(ref, fast, float(radius.max()), tolerance(params))


#: Fixed strengths of each effect alone: a deterministic check of each code path.
EFFECT_VALUES = {
    "sinkage_exponent": {"sinkage_exponent": 1.4}, "plastic": {"plastic_ratio": 0.3},
    "slip_sinkage": {"slip_sinkage": 0.05}, "excavation": {"excavation_depth_m": 0.02, "excavation_scale_m": 0.03},
    "bulldozing": {"bulldozing_n_m2": 2e5}, "soil_wedge": {"soil_wedge_weight_n_m3": 4e4,
                                                           "soil_wedge_cohesion_n_m2": 2e3},
    "side_wedge": {"side_wedge_n_m3": 4e4}, "shear": {"shear_length_m": 0.02},
    "rate_friction": {"rate_friction": 0.1, "rate_friction_ref_m_s": 0.01},
    "grouser_thrust": {"grouser_height_m": 0.02, "grouser_count": 20}}


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_each_effect_agrees(name):
    """Every effect on its own, at a braking and a driving slip, so each code path runs."""
    values = EFFECT_VALUES[name]
    base = TireParams(radius_m=0.5, spokes=180, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6,
                      c1=200.0, c2=400.0)
    params = [base.replace(effects=Effects(**values)), base.replace(effects=Effects(**values), mu=0.4)]
    for slip in (-0.4, 0.3):
        kin = scenario(np.array([0.5, 0.5]), 0.06, slip, 3.0, 150)
        ref = drive(SpokeWheels(params, backend="numpy"), kin)
        fast = drive(SpokeWheels(params, backend="numba"), kin)
        assert_agree(ref, fast, 0.5, tolerance(params))
        assert max(r[1][FORCES[2]].max() for r in ref) > 0.0  # the wheels did touch


def test_kernel_keeps_errors_and_state():
    """Bad kinematics raise the reference's error and change nothing; 3-D steps agree and the planar step
    follows them."""
    p = TireParams(radius_m=0.5, spokes=90, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)
    fast, ref = SpokeWheels(p, 2, backend="numba"), SpokeWheels(p, 2, backend="numpy")
    for w in (fast, ref):
        w.reset(0.0, 0.47, 0.0)
        w.step(1e-3, 1e-3, 0.47, 1.0, 0.0, 0.002, 2.0)
    before = fast.snapshot()
    with pytest.raises(KinematicsError, match=r"height_m = nan for wheel 1"):
        fast.step(1e-3, 2e-3, [0.47, math.nan], 1.0, 0.0, 0.004, 2.0)
    for key in ("phase", "anchor_x_m", "work_in_j", "force_z_n"):
        assert np.array_equal(getattr(fast, key), before[key]), key
    assert fast.time_s == before["time_s"]
    for w in (fast, ref):
        w.step(1e-3, 2e-3, 0.47, 1.0, 0.0, 0.004, 2.0, 1e-4, 0.1)  # lateral: the 3-D step
        w.step(1e-3, 3e-3, 0.47, 1.0, 0.0, 0.006, 2.0, 1e-4, 0.0)  # still deflected laterally
    assert abs(fast.force_y_n[0]) > 1.0  # the anchors are still deflected laterally
    for name in ("force_x_n", "force_y_n", "force_z_n", "torque_x_nm", "torque_y_nm", "torque_z_nm"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0.0, atol=1e-12 * ref.force_z_n[0])
    assert np.array_equal(fast.phase, ref.phase)


def test_snapshot_holds_the_window():
    """A snapshot taken before a compiled step restores the spoke forces of its own time."""
    p = TireParams(radius_m=0.5, spokes=90, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)
    w = SpokeWheels(p, 1, backend="numba")
    w.reset(0.0, 0.47, 0.0)
    w.step(1e-3, 1e-3, 0.47, 1.0, 0.0, 0.002, 2.0)
    forces = w.spoke_force_n
    snap = w.snapshot()
    w.step(1e-3, 2e-3, 0.46, 1.0, -10.0, 0.004, 2.0)
    assert not np.array_equal(w.spoke_force_n, forces)
    w.restore(snap)
    assert np.array_equal(w.spoke_force_n, forces)


def test_without_numba_the_numpy_path_runs_and_says_so_once():
    code = (
        "import warnings\n"
        "from tire_terrain_ros.model import SpokeWheels, TireParams\n"
        "p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    a, b = SpokeWheels(p, 1), SpokeWheels(p, 2, backend='numba')\n"
        "    a.reset(0.0, 0.48, 0.0); a.step(1e-3, 0.0, 0.48, 0.0, 0.0, 0.0, 0.0)\n"
        "print(a.backend, b.backend, len(caught), caught[0].message if caught else '', a.force_z_n[0] > 0)\n")
    out = run_without_numba(code)
    backend_a, backend_b, warned, *message = out.stdout.split()
    assert (backend_a, backend_b, warned) == ("numpy", "numpy", "1"), out.stdout + out.stderr
    assert "NumPy implementation runs" in " ".join(message) and message[-1] == "True"


def test_unknown_backend_is_refused():
    p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)
    with pytest.raises(ValueError, match=r"backend = 'cuda': must be one of auto, numba, numpy"):
        SpokeWheels(p, 1, backend="cuda")


def test_a_read_only_installation_caches_under_the_temporary_folder(tmp_path):
    """Sources and home not writable: NUMBA_CACHE_DIR goes to the temporary folder; otherwise Numba's own."""
    from tire_terrain_ros.model.kernel import cache_folder

    ro = tmp_path / "ro"
    (ro / "pkg").mkdir(parents=True)
    home = tmp_path / "home"
    home.mkdir()
    assert cache_folder(ro / "pkg", home / ".cache", {}) is None  # writable: in the tree
    assert cache_folder(tmp_path / "nowhere" / "pkg", home / ".cache", {}) is None  # the home cache
    assert cache_folder(ro / "pkg", home / ".cache", {"NUMBA_CACHE_DIR": "/x"}) is None
    missing = Path("/proc/1/nonexistent")  # under a folder nobody may write, root included
    folder = cache_folder(missing / "pkg", missing / ".cache", {})
    assert folder is not None and folder.parent == Path(tempfile.gettempdir())


def on_both_backends(compute):
    """(NumPy's result, the compiled one's) of ``compute()``, TIRE_TERRAIN_BACKEND restored after (Hypothesis
    tests cannot take the monkeypatch fixture)."""
    old = os.environ.get("TIRE_TERRAIN_BACKEND")
    try:
        results = []
        for backend in ("numpy", "numba"):
            os.environ["TIRE_TERRAIN_BACKEND"] = backend
            results.append(compute())
    finally:
        if old is None:
            os.environ.pop("TIRE_TERRAIN_BACKEND", None)
        else:
            os.environ["TIRE_TERRAIN_BACKEND"] = old
    return tuple(results)


STEADY_FIELDS = ("load_n", "net_pull_n", "gross_thrust_n", "torque_y_nm", "dissipation_w", "input_power_w",
                 "terrain_power_w")


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data(), spin_rate=st.floats(0.2, 8.0))
def test_steady_pass_through_the_kernel_agrees(data, spin_rate):
    """The compiled rolling pass against NumPy's, one random parameter set (variant, damping, effects) over a
    grid of deflections and slips, every field to 1e-12 (1e-10 with expm1/log1p effects) of its scale."""
    params = data.draw(tyres(360))
    delta = np.array([0.02, 0.06, 0.12])[:, None] * params.radius_m
    slip = np.array([-0.8, -0.2, 0.0, 0.05, 0.3, 0.9])
    ref, fast = on_both_backends(lambda: steady_rolling(params, delta, slip, spin_rate_rad_s=spin_rate,
                                                        n_points=201))
    rel = tolerance([params])
    load = float(np.abs(ref.load_n).max())
    # powers are differences of force x speed terms: their scale is the load times the rim speed
    power = max(float(np.abs(ref.dissipation_w).max()), load * params.radius_m * spin_rate)
    for name in STEADY_FIELDS:
        scale = power if name.endswith("_w") else load * (params.radius_m if name.endswith("_nm") else 1.0)
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0.0, atol=rel * scale, err_msg=name)
    np.testing.assert_array_equal(fast.stick_share, ref.stick_share)


def test_steady_pass_with_parameter_arrays_agrees(monkeypatch):
    """A fit's Jacobian call: parameter arrays broadcast against the operating points, one call each way."""
    values = {"radius_m": 0.88, "k_w_par": np.array([5e5, 6e5, 7e5])[:, None, None], "k_w_perp": 1e6,
              "k_f_par": 8e5, "k_f_perp": 1.5e6, "mu": np.array([0.5, 0.65])[:, None, None, None],
              "effects.sinkage_exponent": 1.3, "c1": 100.0}
    delta, slip = np.array([[0.02], [0.05]]), np.array([-0.5, -0.1, 0.0, 0.1, 0.4])
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    ref = steady_rolling(values, delta, slip, spin_rate_rad_s=2.0)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numba")
    fast = steady_rolling(values, delta, slip, spin_rate_rad_s=2.0)
    assert fast.load_n.shape == (2, 3, 2, 5)
    for name in STEADY_FIELDS:
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-12,
                                   atol=1e-12 * float(np.abs(ref.load_n).max()), err_msg=name)


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_vertical_loading_through_the_kernel_agrees(data):
    """The compiled pressing pass against NumPy's load_deflection, one random parameter set (variant, effects)
    over a range of deflections: load and horizontal force to 1e-12 of the largest load, slip shares exactly."""
    params = data.draw(tyres(360))
    delta = np.array([0.005, 0.02, 0.06, 0.12, 0.3]) * params.radius_m
    ref, fast = on_both_backends(lambda: load_deflection(params, delta, n_points=301))
    scale = float(np.abs(ref.load_n).max())
    assert scale > 0.0
    for name in ("load_n", "net_pull_n"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0.0, atol=1e-12 * scale, err_msg=name)
    np.testing.assert_array_equal(fast.slip_share, ref.slip_share)


def test_vertical_loading_with_parameter_arrays_agrees(monkeypatch):
    """A pressing-curve fit's Jacobian call: parameter arrays broadcast against the deflections, one call."""
    values = {"radius_m": 0.88, "k_w_par": np.array([5e5, 6e5, 7e5])[:, None], "k_w_perp": 1e6,
              "k_f_par": 8e5, "k_f_perp": np.array([1.2e6, 1.5e6])[:, None, None], "mu": 0.6,
              "effects.sinkage_exponent": 1.3}
    delta = np.array([0.01, 0.03, 0.05, 0.08])
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    ref = load_deflection(values, delta)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numba")
    fast = load_deflection(values, delta)
    assert fast.load_n.shape == ref.load_n.shape == (2, 3, 4)
    np.testing.assert_allclose(fast.load_n, ref.load_n, rtol=1e-12)
    np.testing.assert_array_equal(fast.slip_share, ref.slip_share)
