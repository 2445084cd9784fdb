"""Tests of the nested selection: the choice inside each fold's training units, its one held-out test, and the
majority of folds a named candidate needs.

Residuals are built by hand on the layout of a steady table (five test days), so the expected choices and
p-values follow from how they were built, not from the code under test.
"""
from __future__ import annotations

import numpy as np
import pytest

from tire_terrain_ros.model.config import load_tire_params
from tire_terrain_ros.tools.diagnose import load_steady_csv
from tire_terrain_ros.tools.diagnose.forward import SteadyModel, noise_levels
from tire_terrain_ros.tools.diagnose.scoring import ALPHA, Score, decide, score
from tire_terrain_ros.tools.diagnose.selection import (NONE, Selection, inner_choice, overall_choice,
                                                        procedure_residual, stability)
from tire_terrain_ros.tools.ident.resample import holm

from .diagnose_data import config, steady_table

FOLDS = 5


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("selection")
    base = load_tire_params(config(folder / "base.yaml"))
    data = load_steady_csv(steady_table(folder / "layout.csv", 3), base.radius_m)
    days = np.array([f"day{k % FOLDS}" for k in range(len(data))])
    m = SteadyModel(data, base, noise_levels(data), days, "load")
    assert m.n_stat == FOLDS and not m.stat_rows
    return m


def _fold_rows(model):
    return [model.res_unit == f for f in range(FOLDS)]


def test_the_inner_choice_takes_the_candidate_that_removes_a_misfit_and_none_in_noise():
    rng = np.random.default_rng(1)
    n = 200
    misfit = np.where(np.arange(n) % 2 == 0, 2.0, -2.0)
    base = rng.normal(0.0, 1.0, (FOLDS, n)) + misfit
    fix = base - misfit  # the misfit removed: about 80 % of the inner squared error
    # ten candidates that only fit noise: the base model's errors, perturbed
    noise = {f"noise{k}": base + 0.3 * rng.normal(0.0, 1.0, (FOLDS, n)) for k in range(10)}
    chosen, gains = inner_choice({"fix": fix, **noise}, base, {k: [True] * FOLDS for k in ["fix", *noise]})
    assert chosen == ["fix"] * FOLDS and all(g > 0.7 for g in gains)
    # candidates that fit noise only: a gain below MIN_IMPROVEMENT in every fold, so none is chosen
    chosen, gains = inner_choice(noise, base, {k: [True] * FOLDS for k in noise})
    assert chosen == [NONE] * FOLDS and gains == [0.0] * FOLDS
    # a stand-in in a fold's training fit may not be chosen there
    chosen, _ = inner_choice({"fix": fix}, base, {"fix": [True, False, True, True, True]})
    assert chosen == ["fix", NONE, "fix", "fix", "fix"]


def test_a_gain_holm_over_thirteen_misses_is_one_test_of_the_procedure(model):
    # the candidate removes a shape within each day: 35 % of the squared error on four of five days, a little
    # on the fifth; 12 other candidates fit noise. Holm over 13 spends the power of five days.
    rng = np.random.default_rng(7)
    shape = np.where((model.res_row // 3) % 2 == 0, 1.0, -1.0)
    day_size = np.array([0.9, 0.9, 0.9, 0.9, 0.25])[model.res_unit]
    noise = rng.normal(0.0, 1.0, model.n_res)
    r_base = noise + day_size * shape
    r_fix = noise + 0.2 * day_size * shape
    fix = score(Score("fix", "test", ("fix",), heldout=r_fix), model, r_base, seed=0)
    assert fix.units_better == FOLDS and 0.2 < fix.improvement < 0.5 and fix.p_value <= ALPHA
    others = [score(Score(f"c{k}", "test", (f"c{k}",), heldout=noise + day_size * shape
                          + 0.3 * rng.normal(0.0, 1.0, model.n_res)), model, r_base, seed=k) for k in range(12)]
    assert holm([fix.p_value] + [o.p_value for o in others])[0] > ALPHA
    # the folds chose it on their training units: the procedure's held-out residual is the candidate's
    r = procedure_residual(["fix"] * FOLDS, _fold_rows(model), {"fix": r_fix}, r_base)
    np.testing.assert_array_equal(r, r_fix)
    proc = score(Score("nested selection", "test", heldout=r), model, r_base, seed=0)
    sel = Selection(["fix"] * FOLDS, [0.3] * FOLDS, overall_choice([fix] + others), proc,
                    stability(["fix"] * FOLDS, "fix"))
    assert sel.selected == "fix" and sel.passed and sel.majority and sel.gate() == ""
    assert decide(fix) and fix.p_rule == fix.p_value


def test_noise_only_names_nothing_and_a_minority_choice_is_a_weaker_claim(model):
    rng = np.random.default_rng(3)
    r_base = rng.normal(0.0, 1.0, model.n_res)
    held = {f"c{k}": rng.normal(0.0, 1.0, model.n_res) for k in range(3)}
    chosen = ["c0", NONE, "c1", NONE, "c2"]  # what noise gives: no fold agrees with another
    r = procedure_residual(chosen, _fold_rows(model), held, r_base)
    rows = _fold_rows(model)
    np.testing.assert_array_equal(r[rows[1]], r_base[rows[1]])
    np.testing.assert_array_equal(r[rows[0]], held["c0"][rows[0]])
    proc = score(Score("nested selection", "test", heldout=r), model, r_base, seed=0)
    sel = Selection(chosen, [0.12, 0.0, 0.11, 0.0, 0.15], "c2", proc, stability(chosen, "c2"))
    assert not sel.passed and sel.gate().startswith("the nested selection")
    assert sel.stable == 1 and not sel.majority and "none" in sel.choices()
    # another form of the selected candidate's cause counts towards its majority
    forms = {"bulldozing": "soil resistance", "soil_wedge": "soil resistance"}
    assert stability(["soil_wedge", "bulldozing", "bulldozing", NONE, "offset"], "bulldozing",
                     lambda c: forms.get(c, c)) == 3
    # a strong gain chosen in two of five folds: beyond noise, but not named
    s = score(Score("c2", "test", ("c2",), heldout=r_base - 0.8 * r_base), model, r_base, seed=0)
    s.selection = "chosen in only 2 of 5 outer folds"
    assert not decide(s) and s.significant and s.qualified and "2 of 5" in s.why_not()
    # a failed procedure blocks every candidate and pair, whatever its own test
    s.selection, s.gate = "", sel.gate()
    assert not decide(s) and not s.qualified and sel.gate() in s.why_not()


def test_on_all_data_the_procedure_takes_the_best_candidate_that_is_no_stand_in():
    def cand(name, improvement, stand_in=()):
        return Score(name, "test", (name,), improvement=improvement, stand_in=list(stand_in))
    ranking = [cand("offset", 0.5, ["obs.offset_load"]), cand("soil_wedge", 0.3), cand("plastic", 0.05)]
    assert overall_choice(ranking) == "soil_wedge"
    assert overall_choice([cand("plastic", 0.05), cand("gain", -0.1)]) == NONE
