"""A batch with locked rows: the rolling rows through the compiled rolling pass, the locked ones through the
compiled locked pass, put back in place."""
import dataclasses
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tire_terrain_ros.model import TireParams, steady_rolling, steady_state
from tire_terrain_ros.model import steady
from tire_terrain_ros.model.effects import Effects
from tire_terrain_ros.model.kernel import available
from tire_terrain_ros.model.law import SpokeLaw
from tire_terrain_ros.model.loading import compiled_passes
from tire_terrain_ros.model.locked import locked_anchor

from .test_kernel import on_both_backends, tolerance, tyres
from .test_kernel_steady3d import assert_steady_agree

needs_numba = pytest.mark.skipif(not available(), reason="numba cannot be imported here")
FIELDS = [f.name for f in dataclasses.fields(steady.SteadyRolling)]


def params(**effects: float) -> TireParams:
    return TireParams(radius_m=0.3, spokes=360, k_w_par=3e5, k_w_perp=2e5, k_f_par=1.5e5, k_f_perp=1e5, mu=0.6,
                      effects=Effects(**effects))


def hub_table(lateral: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(deflection [m], omega [rad/s], v_x, v_y [m/s]) of 12 rows, every third locked (omega = 0), as the CMU
    table mixes them; ``lateral``: slip angles 0-60 deg on the rolling rows and the drag of the locked ones."""
    i = np.arange(12)
    omega = np.where(i % 3 == 0, 0.0, 2.0 + 0.3 * i)
    beta = np.radians(5.0 * i) if lateral else np.zeros(12)
    speed = 0.2 + 0.05 * i
    return 0.004 + 0.001 * i, omega, speed * np.cos(beta), -speed * np.sin(beta)


def assert_rows(result, expected, rows: np.ndarray, exact: bool, rel: float = 0.0, scale: float | None = None) -> None:
    """Every field of ``result`` on ``rows`` against ``expected`` (of the whole batch, or of those rows alone):
    bit for bit, or to ``rel`` of ``scale`` (default: the field's largest finite magnitude)."""
    for name in FIELDS:
        got = np.broadcast_to(getattr(result, name), rows.shape)[rows]
        want = np.asarray(getattr(expected, name))
        want = np.broadcast_to(want, rows.shape)[rows] if want.shape == rows.shape else np.broadcast_to(want, got.shape)
        if exact:
            np.testing.assert_array_equal(got, want, err_msg=name)
        else:
            own = float(np.max(np.abs(want[np.isfinite(want)]), initial=0.0)) or 1.0
            np.testing.assert_allclose(got, want, rtol=0.0, atol=rel * (own if scale is None else scale), err_msg=name)


@needs_numba
@pytest.mark.parametrize("lateral", [False, True])
@pytest.mark.parametrize("effects", [{}, {"plastic_ratio": 0.3, "slip_sinkage": 0.05},
                                     {"sinkage_exponent": 1.4}, {"shear_length_m": 0.02, "rate_friction": 0.1}])
def test_a_mixed_batch_splits_and_agrees(lateral, effects):
    """Each kind of row bit for bit as its compiled pass gives it alone, and to the kernels' agreement (1e-12,
    1e-10 with expm1/log1p effects) with NumPy's whole-batch pass."""
    p = params(**effects)
    delta, omega, vx, vy = hub_table(lateral)
    locked = omega == 0.0
    ref, fast = on_both_backends(lambda: steady_state(p, delta, omega, vx, vy, n_points=151,
                                                       locked_travel_m=0.05))  # endless: dug out
    for rows in (locked, ~locked):
        _, alone = on_both_backends(lambda: steady_state(p, delta[rows], omega[rows], vx[rows], vy[rows],
                                                         n_points=151, locked_travel_m=0.05))
        assert_rows(fast, alone, rows, exact=True)
    assert np.all(np.isfinite(ref.load_n)) and np.all(ref.load_n > 0.0)
    assert_rows(fast, ref, locked, exact=False, rel=tolerance([p]))
    assert_rows(fast, ref, ~locked, exact=False, rel=tolerance([p]))


@needs_numba
@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data(), lateral=st.booleans())
def test_a_mixed_batch_of_random_tyres_splits_and_agrees(data, lateral):
    """Random parameter sets (variant, damping, effects): locked and rolling rows agree with NumPy's whole-batch
    pass to the kernels' tolerance, the locked ones of the batch's largest load (a locked row may be dug out:
    no load), times R omega for powers."""
    p = data.draw(tyres(360))
    delta, omega, vx, vy = hub_table(lateral)
    delta = delta / 0.3 * 0.5 * p.radius_m
    locked = omega == 0.0
    ref, fast = on_both_backends(lambda: steady_state(p, delta, omega, vx, vy, n_points=101, locked_travel_m=0.05))
    load = float(np.abs(ref.load_n[np.isfinite(ref.load_n)]).max(initial=0.0)) or 1.0
    assert_rows(fast, ref, locked, exact=False, rel=tolerance([p]),
                scale=load * max(1.0, p.radius_m * float(np.max(ref.spin_rate_rad_s))))
    assert_steady_agree(rows_of(ref, ~locked), rows_of(fast, ~locked), p.radius_m, float(omega.max()),
                        tolerance([p]))


def rows_of(result, rows: np.ndarray) -> types.SimpleNamespace:
    """The fields of a result on ``rows``."""
    return types.SimpleNamespace(**{name: np.broadcast_to(getattr(result, name), rows.shape)[rows] for name in FIELDS})


@needs_numba
def test_parameter_arrays_split_row_by_row(monkeypatch):
    """A Jacobian's call: parameter arrays broadcast against a mixed table; each row keeps its own parameters."""
    values = {"radius_m": 0.3, "k_w_par": np.array([3e5, 3.3e5])[:, None], "k_w_perp": 2e5, "k_f_par": 1.5e5,
              "k_f_perp": 1e5, "mu": np.array([0.6, 0.66])[:, None], "effects.slip_sinkage": 0.05}
    delta, omega, vx, vy = hub_table(True)
    locked = np.broadcast_to(omega == 0.0, (2, 12))
    ref, fast = on_both_backends(lambda: steady_state(values, delta, omega, vx, vy, n_points=101,
                                                      locked_travel_m=0.05))
    assert fast.load_n.shape == (2, 12)
    assert np.all(fast.load_n[1] != fast.load_n[0])  # the perturbed set differs on every row
    assert_rows(fast, ref, locked, exact=False, rel=1e-12)
    assert_rows(fast, ref, ~locked, exact=False, rel=1e-12)


@needs_numba
@pytest.mark.parametrize("which", ["locked", "rolling"])
def test_an_all_locked_and_an_all_rolling_batch(which):
    """All locked: the compiled locked pass alone; all rolling: the rolling one; each to the kernels' agreement."""
    p = params(plastic_ratio=0.2)
    delta, omega, vx, vy = hub_table(True)
    omega = np.zeros(12) if which == "locked" else np.where(omega == 0.0, 1.5, omega)
    ref, fast = on_both_backends(lambda: steady_state(p, delta, omega, vx, vy, n_points=101, locked_travel_m=0.05))
    rows = np.ones(12, dtype=bool)
    assert_rows(fast, ref, rows, exact=False, rel=1e-12)


def test_without_numba_the_whole_batch_runs_numpy(monkeypatch):
    """Where no compiled pass exists (Numba missing), a mixed batch is NumPy's unsplit pass, bit for bit."""
    p = params(slip_sinkage=0.05)
    delta, omega, vx, vy = hub_table(True)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    ref = steady_state(p, delta, omega, vx, vy, n_points=101, locked_travel_m=0.05)
    taken = []
    monkeypatch.setattr(SpokeLaw, "take", lambda self, *a: taken.append(a) or self)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "auto")
    monkeypatch.setattr(steady, "compiled_passes", lambda lateral=False: None)
    out = steady_state(p, delta, omega, vx, vy, n_points=101, locked_travel_m=0.05)
    assert taken == []  # not split
    assert_rows(out, ref, np.ones(12, dtype=bool), exact=True)


def test_a_locked_rows_anchor_does_not_depend_on_the_other_rows():
    """locked_anchor row by row: a straight drag's anchor in a batch with oblique drags is the one it has alone
    (the planar bound), and an oblique one's is the one it has alone."""
    law = SpokeLaw.build([params()], 1.0)
    pen = np.array([0.002, 0.004, 0.006])
    drag_x, drag_y = np.array([1.0, np.cos(0.4), 1.0]), np.array([0.0, -np.sin(0.4), 0.0])
    cos_phi, sin_phi = np.cos(0.1), np.sin(0.1)
    mixed = locked_anchor(law, cos_phi, sin_phi, pen, 0.6, drag_x, drag_y)
    for i in range(3):
        alone = locked_anchor(law, cos_phi, sin_phi, pen[i:i + 1], 0.6, drag_x[i:i + 1], drag_y[i:i + 1])
        assert mixed[0][i] == alone[0][0] and mixed[1][i] == alone[1][0]
    assert mixed[1][1] > 0.0 and mixed[1][0] == mixed[1][2] == 0.0  # dragged to -y: the force points +y
