"""The compiled locked-wheel steady pass against the NumPy pass it follows, operation for operation."""
import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tire_terrain_ros.model import TireParams, steady_rolling, steady_state
from tire_terrain_ros.model.effects import Effects
from tire_terrain_ros.model.errors import ParameterError
from tire_terrain_ros.model.kernel import available
from tire_terrain_ros.model.loading import compiled_locked_pass
from tire_terrain_ros.model.steady import SteadyRolling
from tire_terrain_ros.tools.ident.locked import locked_forces

from .helpers import run_without_numba
from .test_kernel import EFFECT_VALUES, EFFECTS, ULP_EFFECTS, on_both_backends, tolerance, tyres
from .test_locked import R as SMALL_R
from .test_locked import SELF_LOCKING

pytestmark = pytest.mark.skipif(not available(), reason="numba cannot be imported here")
FIELDS = [f.name for f in dataclasses.fields(SteadyRolling)]
#: Drag directions of a locked wheel [rad from straight ahead, + to the right]: straight, oblique, sideways
#: (a yawed test bed's 90 deg) and backward-oblique.
DRAG_ANGLES = (0.0, 0.25, -0.6, 0.5 * math.pi, -0.5 * math.pi, 2.2)


def drag_table(radius: float, angles: tuple[float, ...]) -> tuple[np.ndarray, ...]:
    """(deflection [m], omega = 0, v_x, v_y [m/s]): three deflections x the drag directions, two ground speeds."""
    delta = np.array([0.02, 0.05, 0.1])[:, None, None] * radius
    beta = np.array(angles)[:, None]
    speed = np.array([0.05, 0.4])
    return delta, np.zeros(1), speed * np.cos(beta), -speed * np.sin(beta)


def assert_locked_agree(ref: SteadyRolling, fast: SteadyRolling, radius: float, rel: float) -> None:
    """Every field to ``rel`` of its scale (forces: the largest finite load; moments: that load times R; powers:
    the largest finite dissipation or that load times 1 m/s; the field's own largest finite value where that is
    larger), infinite and NaN entries in the same places."""
    finite = np.isfinite(ref.load_n)
    load = float(np.abs(ref.load_n[finite]).max(initial=0.0)) or 1.0
    power = max(float(np.abs(ref.dissipation_w[np.isfinite(ref.dissipation_w)]).max(initial=0.0)), load)
    for name in FIELDS:
        want, got = np.broadcast_arrays(np.asarray(getattr(ref, name), dtype=float),
                                        np.asarray(getattr(fast, name), dtype=float))
        same = ~np.isfinite(want)
        np.testing.assert_array_equal(got[same], want[same], err_msg=name)
        scale = power if name.endswith("_w") else load * (radius if name.endswith("_nm") else 1.0)
        # or the field's own largest value: an aligning moment of spokes sliding near a zero sliding slope
        scale = max(scale, float(np.abs(want[~same]).max(initial=0.0)))
        np.testing.assert_allclose(got[~same], want[~same], rtol=0.0, atol=rel * scale, err_msg=name)


def test_locked_rows_run_through_the_locked_kernel(monkeypatch):
    """With Numba the locked rows of a batch go through the compiled locked pass in one call, planar and 3-D,
    beside the rolling pass; none where TIRE_TERRAIN_BACKEND=numpy."""
    module = compiled_locked_pass()
    assert module is not None
    calls = []
    kernel = module.locked_pass

    def counted(*args):
        calls.append((args[2].size, args[-2]))
        return kernel(*args)

    monkeypatch.setattr(module, "locked_pass", counted)
    p = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numba")
    steady_rolling(p, 0.03, np.array([-np.inf, 0.1, -np.inf]), n_points=101)
    steady_rolling(p, np.array([[0.02], [0.04]]), -np.inf, slip_angle_rad=0.3, n_points=101)
    assert calls == [(2, False), (2, True)]
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    steady_rolling(p, 0.03, -np.inf, n_points=101)
    assert calls == [(2, False), (2, True)]
    assert compiled_locked_pass() is None


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data(), lateral=st.booleans(), travel=st.sampled_from([0.0, 0.003, 0.05, math.inf]),
       angle=st.one_of(st.floats(-0.5 * math.pi, 0.5 * math.pi), st.sampled_from([1e-9, -1e-9, 1e-5])),
       self_locking=st.booleans())
def test_locked_pass_through_the_kernel_agrees(data, lateral, travel, angle, self_locking):
    """One random parameter set (variant, lateral stiffnesses, damping, up to three effects), dragged straight
    and obliquely at three deflections and two speeds, after a random travel since it locked: every field to
    1e-12 of its scale (1e-10 with expm1/log1p effects; 1e-9 for the ill-conditioned self-locking stiffnesses and
    drags within 1e-4 rad of straight), the limits of an unbounded stick in the same places.
    Half the sets take the self-locking tyre's stiffnesses (MODEL.md's a < 0 example, at a random mu), so
    oblique drags reach the spokes without a slip bound at mu |d_x|, also a hair off straight."""
    params = data.draw(tyres(360))
    if self_locking:
        try:
            params = params.replace(k_w_par=1e3, k_w_perp=1e4, k_f_par=1e5, k_f_perp=1e5,
                                    mu=data.draw(st.floats(0.6, 1.2)))
        except ParameterError:  # e.g. a non-linear terrain spring with mu beyond this tyre's cap
            assume(False)
    angles = (0.0, angle) if not lateral else DRAG_ANGLES + (angle,)
    delta, omega, vx, vy = drag_table(params.radius_m, angles)
    if not lateral:
        vy = np.zeros_like(vy)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        ref, fast = on_both_backends(lambda: steady_state(params, delta, omega, vx, vy, n_points=151,
                                                          locked_travel_m=travel))
    assert fast.load_n.shape == (3, len(angles), 2)
    # ill-conditioned sets lose digits: a drag a hair off straight makes side forces of ~1e-8 N from terms that
    # nearly cancel (they agreed to 2e-11 of the load), and the self-locking sets slide where the slip bound's
    # slope K11 + mu d_x K12 is near 0, whose inverse amplifies rounding (1.3e-10 of a 1.5 MN m moment seen)
    ill = self_locking or abs(angle) < 1e-4
    rel = max(tolerance([params]), 1e-9) if ill else tolerance([params])
    assert_locked_agree(ref, fast, params.radius_m, rel)


@pytest.mark.parametrize("angle", [1e-9, -1e-9, 1e-6, 0.3, -0.2, 0.6, 2.2])
@pytest.mark.parametrize("lateral_stiffness", [None, 3e3])
def test_the_kernel_gives_the_oblique_drags_limits_as_numpy_does(angle, lateral_stiffness):
    """The self-locking tyre and an ordinary one dragged near straight and obliquely, ahead and back, with the
    tangential or a lateral stiffness of their own: the same infinities (load, pull, torque) in the same
    places, the finite fields (the side force of the spokes that slide, the moments) to 1e-12."""
    ordinary = TireParams(radius_m=SMALL_R, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5,
                          mu=0.7)
    for p in (SELF_LOCKING, ordinary):
        if lateral_stiffness is not None:
            p = p.replace(k_w_lat=lateral_stiffness)
        delta = np.array([0.02, 0.05, 0.1])[:, None] * SMALL_R
        speed = np.array([0.01, -0.01])  # ahead, back
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            ref, fast = on_both_backends(lambda: steady_state(p, delta, 0.0, speed * math.cos(angle),
                                                              -abs(speed) * math.sin(angle), n_points=121))
        assert_locked_agree(ref, fast, SMALL_R, 1e-12)
        if p is SELF_LOCKING and abs(angle) < 1e-3:
            assert np.all(np.isinf(fast.load_n[2])) and np.all(np.isfinite(fast.side_force_n))


@pytest.mark.parametrize("lateral", [False, True])
@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_each_effect_agrees_when_locked(name, lateral):
    """Every effect on its own, damped, on a tyre stiff laterally and an isotropic one, after a short and an
    endless travel, so each code path (the dig, the non-linear spring's bounds and its lateral spring, the disc,
    the shear build-up at the patch's front, rate friction, the wedges) runs."""
    values = EFFECT_VALUES[name]
    tractor = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6,
                         c1=200.0, c2=400.0, k_w_lat=1e6, effects=Effects(**values))
    isotropic = TireParams(radius_m=0.3, spokes=360, k_w_par=3e5, k_w_perp=3e5, k_f_par=2e5, k_f_perp=4e5, mu=0.5,
                           effects=Effects(**values))
    for params in (tractor, isotropic):
        delta, omega, vx, vy = drag_table(params.radius_m, DRAG_ANGLES if lateral else (0.0, math.pi))
        for travel in (0.01, math.inf):
            ref, fast = on_both_backends(lambda: steady_state(params, delta, omega, vx, vy if lateral else 0.0,
                                                              n_points=201, locked_travel_m=travel))
            if name == "slip_sinkage" and travel == math.inf:  # the unbounded slip sinkage digs it out of contact
                assert np.all(fast.load_n == 0.0)
                continue
            assert float(np.nanmax(ref.load_n)) > 0.0
            if lateral:
                assert np.abs(ref.side_force_n).max() > 0.01 * np.abs(ref.load_n).max()  # the lateral law acted
            assert_locked_agree(ref, fast, params.radius_m, tolerance([params]))


def test_a_locked_batch_with_parameter_arrays_agrees(monkeypatch):
    """A fit's Jacobian call on locked trials: parameter arrays broadcast against the drag table, one call each
    way, the non-linear spring and the lateral stiffness among them."""
    values = {"radius_m": 0.88, "k_w_par": np.array([5e5, 6e5, 7e5])[:, None, None, None], "k_w_perp": 1e6,
              "k_f_par": 8e5, "k_f_perp": 1.5e6, "mu": np.array([0.5, 0.65])[:, None, None, None, None],
              "k_w_lat": 9e5, "effects.sinkage_exponent": 1.3, "c1": 100.0}
    delta, omega, vx, vy = drag_table(0.88, DRAG_ANGLES)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    ref = steady_state(values, delta, omega, vx, vy)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numba")
    fast = steady_state(values, delta, omega, vx, vy)
    assert fast.load_n.shape == (2, 3, 3, len(DRAG_ANGLES), 2)
    assert np.all(np.diff(fast.load_n, axis=1) != 0.0)  # each set its own
    assert_locked_agree(ref, fast, 0.88, 1e-12)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_an_unbounded_stick_gives_its_limits_on_both_backends(monkeypatch, backend):
    """MODEL.md's a <= 0 dragged for good: load +inf, net pull -inf, torque +inf, gross thrust -inf, the input
    power (the drawbar's; a locked axle does no work) equal to the dissipation, +inf, and no side force nor
    moments on a straight drag, planar, in 3-D and beside oblique drags (steep enough to have a bound at
    mu |d_x|: finite); a hair off straight, the same limits; no RuntimeWarning on the way."""
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", backend)
    delta = 0.1 * SMALL_R
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        runs = [steady_rolling(SELF_LOCKING, delta, -np.inf, 0.17, n_points=121),
                steady_rolling(SELF_LOCKING, delta, -np.inf, 0.17, n_points=121, always_3d=True),
                steady_rolling(SELF_LOCKING, delta, -np.inf, 0.17, n_points=121,
                               slip_angle_rad=np.array([0.0, 0.9, -0.8]))]
        near = steady_rolling(SELF_LOCKING, delta, -np.inf, 0.17, n_points=121,
                              slip_angle_rad=np.array([1e-9, -1e-9, 0.3, -0.2]))
    for r in runs:
        row = lambda a: float(np.asarray(a).reshape(-1)[0])  # noqa: E731 (the straight drag)
        assert [row(r.load_n), row(r.net_pull_n), row(r.torque_y_nm), row(r.gross_thrust_n)] == [
            math.inf, -math.inf, math.inf, -math.inf]
        assert row(r.input_power_w) == row(r.dissipation_w) == math.inf
        assert row(r.side_force_n) == row(r.aligning_moment_nm) == row(r.overturning_moment_nm) == 0.0
    assert np.all(near.load_n == math.inf) and np.all(near.net_pull_n == -math.inf)
    assert np.all(near.torque_y_nm == math.inf) and np.all(near.input_power_w == math.inf)
    assert np.all(np.isfinite(near.side_force_n)) and np.all(np.sign(near.side_force_n) == [1.0, -1.0, 1.0, -1.0])
    rigid = SELF_LOCKING.replace(k_f_par=math.inf, k_f_perp=math.inf, effects=Effects(soil_wedge_weight_n_m3=4e4))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        on_rock = steady_rolling(rigid, delta, -np.inf, 0.17, n_points=121)
    # rigid terrain is not compressed under the inf load: no sinkage (0 x inf warned and gave a NaN sinkage)
    assert [float(on_rock.load_n), float(on_rock.net_pull_n)] == [math.inf, -math.inf]
    oblique = runs[2]
    assert np.all(np.isfinite(oblique.load_n[1:])) and np.all(oblique.load_n[1:] > 0.0)
    assert np.all(np.sign(oblique.side_force_n[1:]) == [1.0, -1.0])  # against the drag's lateral part
    np.testing.assert_allclose(oblique.input_power_w[1:], oblique.dissipation_w[1:], rtol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_wheel_dragged_straight_back_is_the_mirror_of_one_dragged_ahead(monkeypatch, backend):
    """v_x < 0, v_y = 0: every spoke at its backward-slip bound, so the mirror image of the forward drag (same
    load and dissipation, net pull and torque of opposite sign, to rounding), as a drag a hair off straight
    gives; a spoke without a backward-slip bound (b <= 0, the self-locking tyre's mirror) sticks without
    bound: load +inf, net pull +inf, torque -inf."""
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", backend)
    p = TireParams(radius_m=0.3, spokes=360, k_w_par=3e5, k_w_perp=2e5, k_f_par=1.5e5, k_f_perp=1e5, mu=0.6,
                   c1=50.0, effects=Effects(soil_wedge_weight_n_m3=4e4))
    ahead, back, skew = (steady_state(p, np.array([0.005, 0.01, 0.02]), 0.0, vx, vy, n_points=101)
                         for vx, vy in ((0.2, 0.0), (-0.2, 0.0), (-0.2, -1e-12)))
    assert np.all(ahead.net_pull_n < 0.0) and np.all(back.net_pull_n > 0.0)
    np.testing.assert_allclose(back.load_n, ahead.load_n, rtol=1e-12)
    np.testing.assert_allclose(back.net_pull_n, -ahead.net_pull_n, rtol=1e-12)
    np.testing.assert_allclose(back.torque_y_nm, -ahead.torque_y_nm, rtol=1e-12)
    np.testing.assert_allclose(back.dissipation_w, ahead.dissipation_w, rtol=1e-12)
    np.testing.assert_allclose(back.net_pull_n, skew.net_pull_n, rtol=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        locked = steady_state(SELF_LOCKING, 0.1 * SMALL_R, 0.0, -0.01, 0.0, n_points=121)
    assert [float(locked.load_n), float(locked.net_pull_n), float(locked.torque_y_nm)] == [
        math.inf, math.inf, -math.inf]


def test_without_numba_the_locked_pass_runs_on_numpy():
    """Where Numba cannot be imported the locked pass is NumPy's, to the bit, planar and 3-D."""
    code = (
        "import warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from tire_terrain_ros.model import TireParams, steady_rolling\n"
        "from tire_terrain_ros.model.loading import compiled_locked_pass\n"
        "p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)\n"
        "a = steady_rolling(p, 0.03, -float('inf'), n_points=101)\n"
        "b = steady_rolling(p, 0.03, -float('inf'), slip_angle_rad=0.3, n_points=101)\n"
        "print(compiled_locked_pass(), repr(float(a.net_pull_n)), repr(float(b.side_force_n)))\n")
    out = run_without_numba(code)
    module, pull, side = out.stdout.split()
    p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)
    planar, _ = on_both_backends(lambda: steady_rolling(p, 0.03, -np.inf, n_points=101))
    lateral, _ = on_both_backends(lambda: steady_rolling(p, 0.03, -np.inf, slip_angle_rad=0.3, n_points=101))
    assert module == "None"
    assert (float(pull), float(side)) == (float(planar.net_pull_n), float(lateral.side_force_n))


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_the_identifications_locked_forces_are_the_compiled_passes(name):
    """``locked_forces`` (the fits' locked rows): the compiled locked pass where it runs, the vectorised arrays
    where NumPy runs, the same forces to 1e-12 of the load (1e-10 with expm1/log1p effects) for every effect,
    at a finite and an endless travel, with parameter arrays as a Jacobian passes them."""
    model = {"radius_m": 0.058, "k_w_par": np.array([[4e4], [5e4]]), "k_w_perp": 8e4, "k_f_par": 3e4,
             "k_f_perp": 6e4, "mu": 0.6, "c1": 20.0, **{f"effects.{k}": v for k, v in EFFECT_VALUES[name].items()}}
    delta, spin = np.array([0.004, 0.008, 0.012]), np.array([0.5, 1.0, 2.0])
    rel = 1e-10 if any(k in ULP_EFFECTS for k in EFFECT_VALUES[name]) else 1e-12
    for travel in (0.01, math.inf):
        ref, fast = on_both_backends(lambda: locked_forces(model, delta, spin, 121, locked_travel_m=travel))
        load = float(np.abs(ref["load"]).max()) or 1.0
        assert fast["load"].shape == (2, 3)
        for key in ("load", "fx", "ty", "gross_thrust"):
            scale = load * (0.058 if key == "ty" else 1.0)
            np.testing.assert_allclose(fast[key], ref[key], rtol=0.0, atol=rel * scale, err_msg=key)
