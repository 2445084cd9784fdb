"""Tests of the identification core shared by the fit and the diagnosis: frames, solver, units, statistics.

Expected values come from independent computations: the steady pass itself for
the load frame, numpy's linear least squares and central differences for the
solver, enumerations by hand and SciPy for the statistics.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from tire_terrain_ros.model import TireParams, steady_rolling
from tire_terrain_ros.model.steady import param_arrays
from tire_terrain_ros.tools.data.errors import DataError
from tire_terrain_ros.tools.ident.frames import (SOLVE_TOL, choose_frame, slip_index, solve_deflection,
                                                 steady_forces, thesis_slip)
from tire_terrain_ros.tools.ident.noise import condition_labels, noise_level, pooled_spread
from tire_terrain_ros.tools.ident.params import Param
from tire_terrain_ros.tools.ident.resample import (block_permutations, eta_squared, holm, paired_t_pvalue,
                                                   permutation_pvalue, sign_flip_pvalue)
from tire_terrain_ros.tools.ident.solver import BatchProblem, Task, evaluate, jacobians, solve_batch
from tire_terrain_ros.tools.ident.units import ROWS, choose_units, kfold

R = 0.058
ROVER = TireParams(radius_m=R, spokes=360, k_w_par=math.inf, k_w_perp=math.inf, k_f_par=700.0, k_f_perp=3000.0,
                   mu=0.6)


# ----------------------------------------------------------------------------- frames


def test_slip_conventions_round_trip():
    index = np.array([-1.0, -0.7, -0.5, -0.2, 0.0, 0.23, 0.9])
    s = thesis_slip(index)
    assert s[0] == -np.inf
    np.testing.assert_allclose(s[1:], [-0.7 / 0.3, -1.0, -0.25, 0.0, 0.23, 0.9])
    np.testing.assert_allclose(slip_index(s), index)


def test_load_frame_gives_back_steady_rollings_load_at_the_solved_deflection():
    # several parameter sets x rows, braking, locked and driving, loads of the CMU range
    rng = np.random.default_rng(1)
    sets = 6
    model = {**param_arrays(ROVER), "k_f_par": rng.uniform(200, 2000, (sets, 1)),
             "k_f_perp": rng.uniform(1000, 8000, (sets, 1)), "mu": rng.uniform(0.3, 1.5, (sets, 1))}
    slip = np.array([-np.inf, -2.0, -0.5, 0.0, 0.1, 0.5, 0.9])
    omega = np.full(slip.shape, 0.2)
    load = rng.uniform(15.0, 26.0, slip.size)
    delta, forces, mismatch = solve_deflection(model, load, slip, omega, 121)
    assert delta.shape == (sets, slip.size) and np.all((delta > 0) & (delta < R))
    assert np.max(np.abs(mismatch)) < SOLVE_TOL  # 1e-6 in log load
    for i in range(sets):
        p = ROVER.replace(k_f_par=float(model["k_f_par"][i, 0]), k_f_perp=float(model["k_f_perp"][i, 0]),
                          mu=float(model["mu"][i, 0]))
        direct = steady_rolling(p, delta[i], slip, omega, n_points=121)
        np.testing.assert_allclose(direct.load_n, load, rtol=1.01 * SOLVE_TOL)
        np.testing.assert_allclose(direct.net_pull_n, forces["fx"][i], rtol=1e-12, atol=1e-12)
    # a warm start converges to the same deflection
    again, _, _ = solve_deflection(model, load, slip, omega, 121, start=delta * 1.05)
    np.testing.assert_allclose(again, delta, rtol=10 * SOLVE_TOL)


def test_load_frame_reaches_the_range_end_when_the_load_cannot_be_carried():
    soft = {**param_arrays(ROVER), "k_f_perp": 1.0, "k_f_par": 1.0}
    delta, _, mismatch = solve_deflection(soft, np.array([500.0]), np.array([0.1]), np.array([1.0]), 61)
    assert float(delta[0, 0]) == pytest.approx(0.97 * R, rel=1e-9)
    assert float(mismatch[0, 0]) < 0


def test_locked_rows_take_the_steady_passs_locked_branch_with_the_sinkage_effects():
    for effects in ({}, {"effects.excavation_depth_m": 0.004, "effects.excavation_scale_m": 0.01},
                    {"effects.slip_sinkage": 0.02}):
        model = {**param_arrays(ROVER), **effects}
        f = steady_forces(model, np.array([0.02]), np.array([-np.inf]), np.array([0.2]), 121)
        direct = steady_rolling(model, 0.02, -np.inf, 0.2, n_points=121)
        assert float(f["fx"][0]) == pytest.approx(float(direct.net_pull_n), rel=1e-12)
        assert float(f["load"][0]) == pytest.approx(float(direct.load_n), rel=1e-12)
    # a dragged locked wheel that digs carries less load at the same deflection
    dug = steady_forces({**param_arrays(ROVER), "effects.excavation_depth_m": 0.004}, np.array([0.02]),
                        np.array([-np.inf]), np.array([0.2]), 121)
    plain = steady_forces(param_arrays(ROVER), np.array([0.02]), np.array([-np.inf]), np.array([0.2]), 121)
    assert float(dug["load"][0]) < 0.9 * float(plain["load"][0])


@pytest.mark.parametrize("effects", [
    {}, {"plastic_ratio": 0.3, "shear_length_m": 0.01, "rate_friction": 0.1},
    {"excavation_depth_m": 0.004, "excavation_scale_m": 0.02, "soil_wedge_weight_n_m3": 1.5e4},
    {"slip_sinkage": 0.05, "bulldozing_n_m2": 2e4, "sinkage_exponent": 1.3},
    {"sinkage_exponent": 0.8, "grouser_height_m": 0.003, "grouser_count": 12.0, "soil_wedge_cohesion_n_m2": 300.0}])
def test_a_table_of_locked_and_rolling_rows_gives_the_point_by_point_passs_forces(effects):
    # locked rows go through the vectorised locked pass, rolling rows through the compiled one; the
    # point-by-point pass of the whole table (one batch, locked rows in it) is the reference
    sets = 1 if "sinkage_exponent" in effects else 3
    model = {**param_arrays(ROVER.replace(c1=0.5)), **{f"effects.{k}": v for k, v in effects.items()}}
    if sets > 1:
        model["k_f_perp"] = np.linspace(2500.0, 3500.0, sets)[:, None]
    slip = np.array([-np.inf, 0.1, 0.5, -0.3, -np.inf, 0.8])
    delta = np.broadcast_to([0.009, 0.005, 0.006, 0.004, 0.008, 0.007], (sets, 6))  # locked: deeper than the dig
    omega = np.array([2.0, 1.0, 3.0, 2.0, 0.5, 2.0])
    f = steady_forces(model, delta, slip, omega, 101)
    r = steady_rolling(model, delta, slip, omega, n_points=101)
    for key, ref in (("load", r.load_n), ("fx", r.net_pull_n), ("ty", r.torque_y_nm),
                     ("gross_thrust", r.gross_thrust_n)):
        assert f[key].shape == (sets, 6)
        np.testing.assert_allclose(f[key], ref, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(r.load_n))))
    if "slip_sinkage" not in effects:  # the unbounded slip sinkage digs a wheel dragged for good out of contact
        assert np.all(f["load"][:, [0, 4]] > 0.0)


def test_frame_choice_follows_what_varies():
    rng = np.random.default_rng(2)
    # CMU-like: load within 18-26 N, sinkage tripling with slip -> the load is imposed
    frame, why = choose_frame(rng.uniform(18, 26, 27), rng.uniform(0.014, 0.05, 27))
    assert frame == "load" and "imposed" in why
    # a rig setting the axle height: sinkage 10-30 mm, load ~ delta^1.5 with slip scatter
    z = rng.uniform(0.01, 0.03, 27)
    frame, _ = choose_frame(3e4 * z ** 1.5 * rng.uniform(0.5, 1.5, 27), z)
    assert frame == "sinkage"


# ----------------------------------------------------------------------------- solver


class _Linear(BatchProblem):
    """r = (A x - b) / 1 with x = (p0, p1 / 2): a known least-squares solution."""

    def __init__(self, A: np.ndarray, b: np.ndarray) -> None:
        self.A, self.b, self.n_res = A, b, b.size

    def defaults(self):
        return {"p0": 0.0, "p1": 0.0}

    def evaluate(self, values, state=None):
        x = np.stack([values["p0"], values["p1"] / 2.0], axis=1)
        return x @ self.A.T - self.b[None, :], None


def test_batched_levenberg_marquardt_finds_the_least_squares_solution():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(20, 2))
    b = rng.normal(size=20)
    want = np.linalg.lstsq(A, b, rcond=None)[0]
    problem = _Linear(A, b)
    params = [Param("p0", 0.0, -10, 10, scale=0.1), Param("p1", 1.0, -10, 10, scale=0.5)]
    tasks = [Task(("t", k), params, np.array([k, -k], dtype=float), {}, np.ones(20, dtype=bool)) for k in range(3)]
    for res in solve_batch(problem, tasks, max_iter=100, rtol=1e-14):
        assert res.values["p0"] == pytest.approx(want[0], abs=1e-7)
        assert res.values["p1"] / 2.0 == pytest.approx(want[1], abs=1e-7)
    # a bound that binds: p0 <= want[0] - 0.5 leaves p0 on it
    capped = [Param("p0", 0.0, -10, float(want[0]) - 0.5, scale=0.1), params[1]]
    res = solve_batch(problem, [Task(("c",), capped, np.zeros(2), {}, np.ones(20, dtype=bool))], max_iter=100)[0]
    assert res.values["p0"] == pytest.approx(want[0] - 0.5, abs=1e-9)


class _LoadFrame(BatchProblem):
    """Residuals of net pull and deflection of a rigid wheel in the load frame (inner state: deflection)."""

    def __init__(self, load: np.ndarray, slip: np.ndarray) -> None:
        self.load, self.slip = load, slip
        self.n_res = 2 * load.size
        self.n_state = load.size
        self.res_state = np.concatenate([np.arange(load.size)] * 2)

    def defaults(self):
        return {"k_f_par": 700.0, "k_f_perp": 3000.0, "mu": 0.6}

    def _model(self, values):
        return {**param_arrays(ROVER), **{k: np.asarray(values[k])[:, None] for k in ("k_f_par", "k_f_perp", "mu")}}

    def _stack(self, delta, forces):
        return np.concatenate([forces["fx"], 1e3 * delta], axis=1)

    def evaluate(self, values, state=None, slope=None):
        delta, forces, _ = solve_deflection(self._model(values), self.load, self.slip, np.ones(self.slip.size), 121,
                                            start=state)
        return self._stack(delta, forces), delta

    def at_state(self, values, state):
        forces = steady_forces(self._model(values), state, self.slip, np.ones(self.slip.size), 121)
        return self._stack(state, forces), np.log(forces["load"]) - np.log(self.load)


def test_implicit_jacobian_through_the_load_frame_solve_matches_central_differences():
    load = np.array([18.0, 22.0, 25.0])
    slip = np.array([-0.5, 0.1, 0.6])
    problem = _LoadFrame(load, slip)
    params = [Param("k_f_par", 700.0, 1, 1e5, log=True), Param("k_f_perp", 3000.0, 1, 1e6, log=True),
              Param("mu", 0.6, 0.01, 3.0, scale=0.1)]
    x = np.array([math.log(900.0), math.log(2500.0), 5.0])
    task = Task(("j",), params, x, {}, np.ones(problem.n_res, dtype=bool))
    R, states = evaluate(problem, [(task, x, None)])
    J = jacobians(problem, [(task, x, states[0])], [R[0]])[0]
    h = 1e-5
    for j in range(3):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        rp, _ = evaluate(problem, [(task, xp, None)])
        rm, _ = evaluate(problem, [(task, xm, None)])
        central = (rp[0] - rm[0]) / (2 * h)
        np.testing.assert_allclose(J[:, j], central, rtol=2e-3, atol=2e-4 * np.max(np.abs(central)))


# ----------------------------------------------------------------------------- held-out units


def test_heldout_units_follow_the_data():
    cols = {"test_date": np.array(["d1", "d1", "d2", "d2"]), "trial_num": np.array(["1", "2", "1", "2"]),
            "trial_id": np.array(["a", "b", "c", "d"])}
    assert choose_units(cols, 4).name == "test_date"
    one_day = {**cols, "test_date": np.array(["d1"] * 4)}
    units = choose_units(one_day, 4)
    assert units.name == "trial_num" and units.units == ["1", "2"]
    assert choose_units({"trial_id": cols["trial_id"]}, 4).name == "trial"
    assert choose_units({}, 4).name == ROWS
    assert choose_units(cols, 4, group_column="trial_id").name == "trial_id"
    with pytest.raises(DataError, match="'session'.*available: test_date, trial_num, trial_id"):
        choose_units(cols, 4, group_column="session")
    with pytest.raises(DataError, match="'test_date'.*single value"):
        choose_units(one_day, 4, group_column="test_date")


def test_kfold_partitions_the_units():
    units = [f"u{k}" for k in range(11)]
    folds = kfold(units, seed=4)
    assert len(folds) == 5 and sorted(sum(folds, [])) == sorted(units)
    assert kfold(units, seed=4) == folds
    ordered = kfold(units[:6], ordered=True)
    assert ordered == [["u0", "u5"], ["u1"], ["u2"], ["u3"], ["u4"]]
    with pytest.raises(DataError, match="1 held-out unit"):
        kfold(["only"])


# ----------------------------------------------------------------------------- noise and statistics


def test_noise_from_repeats_is_the_pooled_within_condition_spread():
    slip = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.9])
    values = np.array([1.0, 2.0, 3.0, 10.0, 12.0, 7.0])
    cond = condition_labels(slip)
    sd, dof = pooled_spread(values, cond)
    assert dof == 3  # 6 rows - 3 conditions
    assert sd == pytest.approx(math.sqrt((1 + 0 + 1 + 1 + 1) / 3.0))
    spread = noise_level(values, cond, None, 0.1)
    assert spread.sd == pytest.approx(sd) and spread.dof == 3 and spread.source == "repeats"
    # no repeats: the within-trial spread, then the floor
    lone = condition_labels(np.array([0.1, 0.2, 0.3]))
    assert noise_level(np.ones(3), lone, np.array([0.3, 0.4, 0.5]), 0.01).source == "within-trial spread"
    assert noise_level(np.ones(3), lone, None, 0.2).sd == 0.2
    # in the sinkage frame the imposed deflection is part of the condition
    assert len(set(condition_labels(np.zeros(3), None, np.array([0.01, 0.02, 0.04])).tolist())) == 3


def test_sign_flip_test_is_exact_for_few_units():
    d = np.array([3.0, 1.0, -0.5, 2.0])
    count = sum(1 for s in itertools.product((1, -1), repeat=4) if np.dot(s, d) >= d.sum() - 1e-12)
    assert sign_flip_pvalue(d) == pytest.approx(count / 16)
    assert sign_flip_pvalue(np.ones(6)) == pytest.approx(1 / 64)
    assert sign_flip_pvalue(-np.ones(6)) == 1.0


def test_paired_t_and_holm_against_hand_values():
    d = np.array([0.5, 1.2, 0.3, 0.9, -0.1])
    assert paired_t_pvalue(d) == pytest.approx(stats.ttest_1samp(d, 0.0, alternative="greater").pvalue, rel=1e-12)
    adjusted = holm([0.01, 0.04, 0.03, 0.5])
    assert adjusted == pytest.approx([0.04, 0.09, 0.09, 0.5])


def test_permutation_test_finds_a_factor_and_not_noise():
    rng = np.random.default_rng(5)
    labels = np.repeat(np.arange(4), 10)
    noise = rng.normal(size=40)
    _, p_noise = permutation_pvalue(noise, labels, 1999, seed=1)
    assert p_noise > 0.05
    stat, p_shift = permutation_pvalue(noise + 1.5 * (labels == 2), labels, 1999, seed=1)
    assert p_shift < 0.01 and stat > 0.3
    # eta squared by hand: between-group share of the variance
    r = np.array([1.0, 1.0, -1.0, -1.0, 0.5, -0.5])
    lab = np.array([0, 0, 1, 1, 2, 2])
    assert float(eta_squared(r, lab, 3)[0]) == pytest.approx(4.0 / 4.5)
    # blocks keep their rows together
    perm = block_permutations(12, 5, 0, blocks=4)
    for row in perm:
        assert sorted(row.tolist()) == list(range(12))
        for k in (0, 3, 6, 9):
            assert row[k] % 3 == 0 and row[k + 1] == row[k] + 1 and row[k + 2] == row[k] + 2
