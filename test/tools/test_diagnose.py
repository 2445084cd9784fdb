"""Tests of the sim-to-real diagnosis: each verdict on data built for it, the no-worse rule, detection of
structure no candidate has, the load frame, held-out units, the summary contract, bad inputs, blindness.

The data come from :mod:`diagnose_data` (the base model in the load frame, plus a model effect and/or causes
outside the candidate library, with noise), never from the diagnosis' own candidate code.
"""
from __future__ import annotations

import argparse
import builtins
import io
import json
import math
import os
import pathlib
import shutil

import numpy as np
import pytest

from tire_terrain_ros.model import steady_rolling
from tire_terrain_ros.model.config import load_tire_params, read_params_file
from tire_terrain_ros.model.effects import Effects
from tire_terrain_ros.model.steady import param_arrays
from tire_terrain_ros.tools.data import cmu
from tire_terrain_ros.tools.data.errors import DataError
from tire_terrain_ros.tools.diagnose import cli, diagnose, load_mcap, load_steady_csv
from tire_terrain_ros.tools.diagnose.diagnose import VERDICTS, _rivals, _verdict, ambiguity_text, pair_pool
from tire_terrain_ros.tools.diagnose.forward import SteadyModel, noise_levels
from tire_terrain_ros.tools.diagnose.candidates import (GAIN_RANGE, RATE_FRICTION_MAX, base_parameters, cause,
                                                         library, limited)
from tire_terrain_ros.tools.diagnose.measured import Topics, load_cmu, load_cmu_yawed
from tire_terrain_ros.tools.diagnose.run import run_diagnosis
from tire_terrain_ros.tools.diagnose.scoring import Score, beyond, decide, score, shadow, strength_on_bound
from tire_terrain_ros.tools.diagnose.structure import factors, structure
from tire_terrain_ros.tools.ident.frames import SOLVE_TOL, solve_deflection

from .diagnose_data import RADIUS, WRENCH, config, series_run, steady_table, yawed_rows

BULLDOZING = Effects(bulldozing_n_m2=2.5e4)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("diag")


@pytest.fixture(scope="module")
def base(folder):
    return load_tire_params(config(folder / "base.yaml"))


def _diagnose(folder, base, name, seed=11, **truth):
    data = load_steady_csv(steady_table(folder / f"{name}.csv", seed, **truth), base.radius_m)
    return diagnose(data, base, progress=False)


def _factors(findings):
    return {f.factor for f in findings}


# ----------------------------------------------------------------------------- the four verdicts


def test_clean_data_are_explained_by_the_base_model(folder, base):
    d = _diagnose(folder, base, "clean")
    assert d.verdict == "explained" and d.named == ()
    assert not d.after.significant
    assert d.frame == "load" and d.units.name == "test_date"
    # at the noise level: 0.3 N of tractive force, 0.5 mm of sinkage
    assert d.baseline.changes["tractive_force"].rms_before < 0.45
    assert d.baseline.changes["sinkage"].rms_before < 0.75


def _bulldozing_or_not_separated(named, ambiguous, summary):
    """Bulldozing (c_b delta^2) is named, or, where a constant offset comes within noise of it on these days,
    reported with the offset as not separated, and how to separate them; never anything else."""
    if named:
        assert tuple(named) == ("bulldozing",) and not ambiguous
    else:
        assert [tuple(c) for c in ambiguous] == [("bulldozing",), ("offset",)]
        assert "bulldozing or offset, the data do not separate them; add trials at other loads" in summary


def test_an_in_library_cause_is_named_and_leaves_nothing(folder, base):
    d = _diagnose(folder, base, "bulldozing", effects=BULLDOZING)
    assert d.verdict == "explained" and d.explanation.candidates == ("bulldozing",)
    _bulldozing_or_not_separated(d.named, d.ambiguous, d.summary)
    trac = d.explanation.changes["tractive_force"]
    assert trac.rms_after < 0.5 * trac.rms_before and trac.better
    assert not any(c.worse for c in d.explanation.changes.values())
    assert not d.after.significant


def test_a_cause_partly_in_the_library_is_named_and_the_rest_located(folder, base):
    d = _diagnose(folder, base, "bulldozing_drift", effects=BULLDOZING, drift_n_per_trial=0.03)
    assert d.verdict == "partly explained" and d.explanation.candidates == ("bulldozing",)
    _bulldozing_or_not_separated(d.named, d.ambiguous, d.summary)
    left = d.after.significant
    assert left and all(f.component == "tractive_force" for f in left)
    # the sensor drift lies along run order, and so across test days
    assert _factors(left) & {"run order", "test day"}
    assert "no candidate or pair fits it" in d.summary


def test_a_cause_outside_the_library_is_not_explained_and_located(folder, base):
    d = _diagnose(folder, base, "day_zero", day_offsets_n=1.0)
    assert d.verdict == "not explained" and d.named == ()
    left = d.after.significant
    assert "test day" in _factors(left) and all(f.component == "tractive_force" for f in left)
    assert "matches no candidate" in d.summary


def test_a_saturating_slip_sinkage_is_named_excavation(folder, base):
    # seed 12 draws a chance finding (tractive force against load, Holm p = 0.048) since the dig follows the
    # tip's path over the soil; seeds 11 and 13-17 are all explained by the excavation alone
    d = _diagnose(folder, base, "excavation", seed=13,
                  effects=Effects(excavation_depth_m=0.006, excavation_scale_m=0.01))
    assert d.named == ("excavation",) and d.verdict == "explained"
    sink = d.explanation.changes["sinkage"]
    assert sink.rms_after < 0.4 * sink.rms_before
    # a smooth wheel has no grousers to push: that candidate is not tested, and says why
    grousers = next(s for s in d.ranking if s.name == "grouser_thrust")
    assert not grousers.applicable and "no grousers" in grousers.reason


# ----------------------------------------------------------------------------- the naming rule


def _layout(folder, base):
    data = load_steady_csv(steady_table(folder / "layout.csv", 3), base.radius_m)
    units = data.labels["test_date"]
    return SteadyModel(data, base, noise_levels(data), units, "load")


def test_a_candidate_that_worsens_a_component_is_not_named(folder, base):
    model = _layout(folder, base)
    rng = np.random.default_rng(4)
    trac = model.res_component == "tractive_force"
    r_base = rng.normal(0.0, 1.0, model.n_res) + np.where(trac, 6.0, 0.0)
    # traction error removed, sinkage error tripled: a large weighted gain, but a trade
    r_new = np.where(trac, rng.normal(0.0, 1.0, model.n_res), 3.0 * r_base)
    s = score(Score("trader", "test", ("trader",), heldout=r_new), model, r_base, seed=0)
    s.p_holm = s.p_value
    assert s.improvement > 0.5 and s.significant
    assert s.changes["sinkage"].worse and s.changes["tractive_force"].better
    assert not decide(s)
    assert "worsens sinkage" in s.why_not()
    assert s.trade().startswith("tractive force -") and "sinkage +" in s.trade()
    # the same traction gain with sinkage untouched is named
    fair = score(Score("fair", "test", ("fair",), heldout=np.where(trac, r_new, r_base)), model, r_base, seed=0)
    fair.p_holm = fair.p_value
    assert decide(fair) and not fair.worsened


def test_a_gain_most_of_four_test_days_share_is_named_and_one_days_gain_is_not(folder, base):
    # four test days, each with its own level per component (a zero per day); the candidate removes a misfit
    # that every day has. The sign-flip p over 4 days cannot go below 1/16: the old clause named nothing here.
    data = load_steady_csv(steady_table(folder / "layout.csv", 3), base.radius_m)
    days = np.array([f"day{k % 4}" for k in range(len(data))])
    model = SteadyModel(data, base, noise_levels(data), days, "load")
    assert model.n_stat == 4 and not model.stat_rows
    rng = np.random.default_rng(12)
    cell = model.res_unit * 2 + (model.res_component == "sinkage")
    level = rng.normal(0.0, 1.0, 8)[cell]
    misfit = np.where((model.res_row // 4) % 2 == 0, 2.5, -2.5)  # a shape within each day
    r_base = level + misfit + rng.normal(0.0, 1.0, model.n_res)
    r_new = level + rng.normal(0.0, 1.0, model.n_res)
    s = score(Score("fix", "test", ("fix",), heldout=r_new), model, r_base, seed=0)
    s.p_holm = s.p_value
    assert s.test == "days" and s.units_better == 4 and s.p_sign == 1 / 16
    assert s.p_holm <= 0.05 and s.significant and decide(s)
    # 3 of 4 days better is most of them; 2 of 4 is not
    s.units_better = 3
    assert s.agreeing and decide(s)
    s.units_better = 2
    assert not s.agreeing and not decide(s) and "2 of 4 units better" in s.why_not()
    # the same gain on one day only: 1 of 4 better, not named whatever its size
    one = score(Score("one", "test", ("one",), heldout=np.where(model.res_unit == 0, r_new, r_base)), model,
                r_base, seed=0)
    one.p_holm = one.p_value
    assert one.material and one.units_better == 1 and not one.significant and not decide(one)
    # a model no better than the baseline (independent noise of the same size) is not named
    same = score(Score("same", "test", ("same",), heldout=level + misfit + rng.normal(0.0, 1.0, model.n_res)),
                 model, r_base, seed=0)
    same.p_holm = same.p_value
    assert not decide(same)
    # a pair or a rival beyond another explanation: the same clause (4 days, the sign-flip alone cannot pass)
    gain, p = beyond(model, r_base, r_base, r_new, seed=0)
    assert gain == pytest.approx(s.improvement) and p == pytest.approx(s.p_value) and p <= 0.05
    assert beyond(model, r_base, r_base, np.where(model.res_unit == 0, r_new, r_base), seed=0)[1] == 1.0


# ----------------------------------------------------------------------------- structure no candidate has


def test_structure_finds_a_trend_in_run_order_and_nothing_in_noise(folder, base):
    model = _layout(folder, base)
    rng = np.random.default_rng(6)
    noise = rng.normal(0.0, 1.0, model.n_res)
    assert not structure(model, noise, "test_date", 3).significant
    order = model.data.run_order[model.res_row]
    trend = noise + np.where(model.res_component == "sinkage", 0.25 * (order - order.mean()), 0.0)
    found = structure(model, trend, "test_date", 3).significant
    assert found and {f.component for f in found} == {"sinkage"}
    assert "run order" in _factors(found)
    run_order = next(f for f in found if f.factor == "run order")
    assert run_order.where.startswith("run order") and run_order.p_holm <= 0.05
    # a residual is never tested against its own measured value (its noise would show as a trend)
    assert not any(f.component == f.factor for f in structure(model, trend, "test_date", 3).findings)


# ----------------------------------------------------------------------------- frame, units, summary


def test_the_load_frame_predicts_the_sinkage_at_which_steady_rolling_carries_the_load(folder, base):
    model = _layout(folder, base)
    values = {k: np.array([v]) for k, v in model.defaults().items()}
    values["sinkage_zero"] = np.array([0.002])
    r, state = model.evaluate(values)
    pred = model.by_component(r[0])
    data = model.data
    delta = state[0]
    direct = steady_rolling(base, delta, data.slip, data.spin_rate_rad_s, n_points=model.n_points)
    np.testing.assert_allclose(direct.load_n, data.values["load"], rtol=1.01 * SOLVE_TOL)
    np.testing.assert_allclose(data.values["sinkage"] + pred["sinkage"], delta + 0.002, rtol=1e-12)
    np.testing.assert_allclose(data.values["tractive_force"] + pred["tractive_force"], direct.net_pull_n,
                               rtol=1e-9, atol=1e-9)
    want, _, _ = solve_deflection(param_arrays(base), data.values["load"], data.slip, data.spin_rate_rad_s, 401)
    np.testing.assert_allclose(delta, want[0], rtol=2e-3)  # 61-point pass against 401 points


def test_a_single_test_day_falls_back_to_the_repeats_and_a_named_group_column_is_checked(folder, base):
    path = steady_table(folder / "one_day.csv", 5)
    text = path.read_text().splitlines()
    rows = [text[0]] + [",".join(["2021-05-05"] + line.split(",")[1:]) for line in text[1:]]
    path.write_text("\n".join(rows) + "\n")
    data = load_steady_csv(path, base.radius_m)
    d = diagnose(data, base, progress=False, candidates=["offset", "bulldozing"], pairs=0)
    assert d.units.name == "trial_num" and "test day" in " ".join(d.after.missing)
    with pytest.raises(DataError, match="'session'"):
        diagnose(data, base, progress=False, group_column="session")
    with pytest.raises(DataError, match="'test_date'.*single value"):
        diagnose(data, base, progress=False, group_column="test_date")
    by_trial = diagnose(data, base, progress=False, group_column="trial_id", candidates=["offset"], pairs=0)
    assert by_trial.units.name == "trial_id"


def test_a_sinkage_zero_per_test_day_is_left_as_a_day_effect_or_taken_as_each_days_level(folder, base):
    path = steady_table(folder / "day_level.csv", 12, day_sinkage_zero_m=0.003)
    data = load_steady_csv(path, base.radius_m)
    one = diagnose(data, base, progress=False, candidates=["offset"], pairs=0)
    assert one.sinkage_zero == "global" and one.verdict == "not explained"
    day = one.after.of("sinkage", "test day")
    assert day is not None and day.significant
    auto = diagnose(data, base, progress=False, candidates=["offset"], pairs=0, sinkage_zero="auto")
    assert auto.sinkage_zero == "unit" and auto.model.profiled_zero
    assert any("one sinkage zero per test day" in n for n in auto.notes)
    left = auto.model.by_component(auto.baseline.heldout)["sinkage"]
    for d in set(data.labels["test_date"].tolist()):   # each held-out day's own level removed
        assert abs(np.nanmean(left[data.labels["test_date"] == d])) < 1e-6
    assert auto.verdict == "explained" and auto.named == ()
    # at the 0.5 mm noise, where one zero for all days leaves the 3 mm day levels
    assert auto.baseline.changes["sinkage"].rms_before < 0.75 < one.baseline.changes["sinkage"].rms_before
    clean = diagnose(load_steady_csv(steady_table(folder / "no_level.csv", 12), base.radius_m), base,
                     progress=False, candidates=["offset"], pairs=0, sinkage_zero="auto")
    assert clean.sinkage_zero == "global" and any("one sinkage zero for all days" in n for n in clean.notes)


def test_summary_json_keeps_the_contract(folder, base):
    path = steady_table(folder / "contract.csv", 8, effects=BULLDOZING)
    result, summary, files = run_diagnosis(path, folder / "base.yaml", folder / "report")
    assert summary["verdict"] in VERDICTS and summary["verdict"] == result.verdict
    assert summary["named"] == list(result.named)
    assert summary["frame"] == "load" and summary["heldout_unit"] == "test_date"
    assert set(summary["components"]) == {"tractive_force", "sinkage"}
    for q, c in summary["components"].items():
        assert {"unit", "heldout_rms_before", "heldout_rms_after", "mean_load_n", "interval"} <= set(c)
        assert c["unit"] == ("mm" if q == "sinkage" else "N")
        lo, hi = c["interval"]
        assert lo <= c["heldout_rms_after"] <= hi
        assert c["mean_load_n"] == pytest.approx(float(np.mean(result.data.values["load"])))
    assert summary["components"]["sinkage"]["reference_name"] == "mean measured sinkage"
    for name in ("report.md", "report.html", "summary.json", "ranking.png", "residual_map.png", "before_after.png",
                 "left.png"):
        assert (folder / "report" / name).stat().st_size > 0
    assert "Verdict" in (folder / "report" / "report.md").read_text()


def test_cmu_is_diagnosed_from_the_shipped_table_without_the_pack(monkeypatch):
    monkeypatch.delenv(cmu.ENV_VAR, raising=False)
    monkeypatch.setattr(cmu, "DEFAULT_DIR", pathlib.Path("/nonexistent/cmu_single_wheel"))
    base = load_tire_params(pathlib.Path(__file__).resolve().parents[2] / "config" / "rover_sand.yaml")
    data = load_cmu(base.radius_m)
    assert len(data) == 27 and data.source.endswith("steady_state_smooth.csv")
    d = diagnose(data, base, progress=False, candidates=["offset", "slip_sinkage"], pairs=0)
    assert d.frame == "load" and d.units.name == "test_date" and len(d.units.units) == 10
    assert d.verdict in VERDICTS
    # the base model cannot follow the sinkage, which triples with slip at almost constant load
    assert d.baseline.changes["sinkage"].pct_before > 0.3


# ----------------------------------------------------------------------------- time series


@pytest.fixture(scope="module")
def lagged(folder):
    return series_run(folder / "series", 21, lag_s=0.04)


def test_a_sensor_lag_in_a_recorded_run_is_named(lagged):
    bag, cfg = lagged
    base = load_tire_params(cfg)
    data = load_mcap(bag, base.radius_m, WRENCH, Topics.from_config(read_params_file(cfg), "wheel", base.radius_m))
    assert data.kind == "series" and len(data) > 200
    d = diagnose(data, base, progress=False, candidates=["lag", "offset", "damping"])
    assert d.named == ("lag",) and d.verdict in ("explained", "partly explained")
    assert d.units.name == "time block" and d.frame == "sinkage"
    assert all(c.rms_after < 0.5 * c.rms_before for c in d.explanation.changes.values())


def test_truncated_mcap_and_missing_topics_are_reported(lagged, tmp_path):
    bag, _ = lagged
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    mcap = next(cut.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    topics = Topics(twist="/wheel/hub_twist", height="/wheel/hub_odom")
    with pytest.raises(DataError, match="truncated"):
        load_mcap(cut, 0.3, WRENCH, topics)
    with pytest.raises(DataError, match="available"):
        load_mcap(bag, 0.3, "/wheel/no_such_wrench", topics)
    with pytest.raises(DataError, match="hub_twist_missing"):
        load_mcap(bag, 0.3, WRENCH, Topics(twist="/wheel/hub_twist_missing"))
    with pytest.raises(DataError, match="WrenchStamped topics"):
        load_mcap(bag, 0.3, "", topics)
    with pytest.raises(DataError, match="not geometry_msgs/msg/WrenchStamped"):
        load_mcap(bag, 0.3, "/wheel/hub_twist", topics)


# ----------------------------------------------------------------------------- bad steady input


def _csv(path, header, rows):
    path.write_text("\n".join([",".join(header)] + [",".join(str(v) for v in r) for r in rows]) + "\n")
    return path


GOOD = ["slip_ratio", "load_N", "tractive_force_N", "sinkage_m", "test_date"]


def test_missing_column_unit_mistakes_and_nan_are_named(tmp_path):
    with pytest.raises(DataError, match="'tractive_force_N'"):
        load_steady_csv(_csv(tmp_path / "a.csv", ["slip_ratio", "load_N", "sinkage_m"], [[0.1, 20, 0.02]] * 3),
                        RADIUS)
    with pytest.raises(DataError, match="millimetres"):
        load_steady_csv(_csv(tmp_path / "b.csv", GOOD, [[0.1, 20, 1.0, 25.0, "d1"], [0.2, 21, 1.2, 30.0, "d1"]]),
                        RADIUS)
    with pytest.raises(DataError, match="percentage"):
        load_steady_csv(_csv(tmp_path / "c.csv", GOOD, [[20.0, 20, 1.0, 0.02, "d1"]]), RADIUS)
    with pytest.raises(DataError, match="load_N"):
        load_steady_csv(_csv(tmp_path / "d.csv", GOOD, [[0.1, "nan", 1.0, 0.02, "d1"]]), RADIUS)
    with pytest.raises(DataError, match="load must be > 0"):
        load_steady_csv(_csv(tmp_path / "e.csv", GOOD, [[0.1, -2.0, 1.0, 0.02, "d1"]]), RADIUS)
    mm = load_steady_csv(_csv(tmp_path / "f.csv", ["slip_ratio", "load_N", "tractive_force_N", "sinkage_mm"],
                              [[0.1, 20, 1.0, 25.0]]), RADIUS)
    assert mm.values["sinkage"][0] == pytest.approx(0.025)


# ----------------------------------------------------------------------------- CLI and blindness


def _parse(argv):
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_reports_bad_data_with_exit_code_2(tmp_path, capsys):
    path = _csv(tmp_path / "e.csv", ["slip_ratio", "load_N"], [[0.1, 20]])
    cfg = pathlib.Path(__file__).resolve().parents[2] / "config" / "rover_sand.yaml"
    args = _parse(["diagnose", str(path), "--config", str(cfg), "--report", str(tmp_path / "r")])
    assert args.func(args) == 2
    assert "tractive_force_N" in capsys.readouterr().err
    args = _parse(["diagnose", str(path), "--report", str(tmp_path / "r")])
    assert args.func(args) == 2
    assert "--config is required" in capsys.readouterr().err


def test_cli_reads_only_its_inputs(folder, tmp_path, monkeypatch, capsys):
    data = steady_table(tmp_path / "data" / "case.csv", 9, effects=BULLDOZING)
    secret = tmp_path / "labels"
    secret.mkdir()
    (secret / "case.json").write_text(json.dumps({"effects": ["bulldozing"]}))
    opened: list[str] = []

    def guard(path):
        text = os.fspath(path) if isinstance(path, (str, bytes, os.PathLike)) else ""
        text = text.decode() if isinstance(text, bytes) else text
        if text and os.path.abspath(text).startswith(str(secret.resolve())):
            raise AssertionError(f"the diagnosis opened a label: {text}")
        opened.append(text)

    real_open, real_io_open, real_os_open, real_path_open = builtins.open, io.open, os.open, pathlib.Path.open
    monkeypatch.setattr(builtins, "open", lambda f, *a, **k: (guard(f), real_open(f, *a, **k))[1])
    monkeypatch.setattr(io, "open", lambda f, *a, **k: (guard(f), real_io_open(f, *a, **k))[1])
    monkeypatch.setattr(os, "open", lambda f, *a, **k: (guard(f), real_os_open(f, *a, **k))[1])
    monkeypatch.setattr(pathlib.Path, "open", lambda self, *a, **k: (guard(self), real_path_open(self, *a, **k))[1])
    with pytest.raises(AssertionError, match="opened a label"):  # the guard works
        (secret / "case.json").read_text()
    args = _parse(["diagnose", str(data), "--config", str(folder / "base.yaml"), "--report", str(tmp_path / "r"),
                   "--json"])
    assert args.func(args) == 0
    monkeypatch.undo()
    assert any(str(data) in o for o in opened)
    summary = json.loads(capsys.readouterr().out)
    assert summary["verdict"] == "explained"
    _bulldozing_or_not_separated(summary["named"], summary["ambiguous"], summary["summary"])
    assert math.isfinite(summary["components"]["tractive_force"]["heldout_rms_after"])


# ----------------------------------------------------------------------------- side force at a slip angle

SIDE_WEDGE = Effects(side_wedge_n_m3=2.0e6)


def test_a_side_wall_wedge_is_named_and_explains_the_side_force(base):
    data = yawed_rows(31, SIDE_WEDGE)
    d = diagnose(data, base, progress=False, candidates=["side_wedge", "bulldozing", "offset"], pairs=0)
    assert "side_force" in d.baseline.changes
    assert d.verdict == "explained" and d.named == ("side_wedge",)
    side = d.explanation.changes["side_force"]
    assert side.better and side.rms_after < 0.6 * side.rms_before
    assert side.rms_after < 1.5 * 0.3  # back to the side-force noise (0.3 N)
    assert not any(c.worse for c in d.explanation.changes.values())


def test_without_a_wedge_the_side_force_is_the_base_models_and_the_slip_angle_a_factor(base):
    data = yawed_rows(32)
    d = diagnose(data, base, progress=False, candidates=["side_wedge", "offset"], pairs=0)
    assert d.verdict == "explained" and d.named == ()
    assert d.baseline.changes["side_force"].rms_before < 1.5 * 0.3
    model = SteadyModel(data, base, noise_levels(data, "load"), data.labels["test_date"], "load")
    assert model.components == ["tractive_force", "sinkage", "side_force"]
    assert "slip angle" in {f.name for f in factors(data, "test_date", model.units)[0]}


def test_planar_data_take_the_planar_path(folder, base):
    """No side force, no slip angle: the components, parameters and factors of the planar diagnosis."""
    data = load_steady_csv(steady_table(folder / "planar.csv", 11), base.radius_m)
    assert not data.yawed
    model = SteadyModel(data, base, noise_levels(data, "load"), data.labels["test_date"], "load")
    assert model.components == ["tractive_force", "sinkage"] and model.alpha is None
    assert "k_f_lat" not in model.defaults() and "k_f_lat" not in model.model_arrays(
        {k: np.atleast_1d(v) for k, v in model.defaults().items()})
    assert "slip angle" not in {f.name for f in factors(data, "test_date", model.units)[0]}
    lib = {c.name: c for c in library(data, "load", model.components, base.effects)}
    assert not lib["side_wedge"].applicable and "no side force" in lib["side_wedge"].reason
    assert "k_f_lat" not in {p.name for p in base_parameters(base)}


def test_cmu_yawed_trials_load_with_their_slip_angle_and_the_side_force_sign(monkeypatch):
    monkeypatch.delenv(cmu.ENV_VAR, raising=False)
    monkeypatch.setattr(cmu, "DEFAULT_DIR", pathlib.Path("/nonexistent/cmu_single_wheel"))
    base = load_tire_params(pathlib.Path(__file__).resolve().parents[2] / "config" / "rover_sand.yaml")
    data = load_cmu_yawed(base.radius_m)
    alpha = np.degrees(data.slip_angle_rad)
    assert len(data) == 135 and data.yawed and alpha.min() > 10.0 and alpha.max() < 80.0
    # alpha > 0 slides the hub to its right: terrain pushes left, F_y > 0 (the data and the model alike)
    assert np.mean(data.values["side_force"] > 0) > 0.9
    model = SteadyModel(data, base, noise_levels(data, "load"), data.labels["test_date"], "load")
    r, _ = model.evaluate({k: np.atleast_1d(v) for k, v in model.defaults().items()})
    side = model.by_component(r[0])["side_force"] + data.values["side_force"]
    assert np.mean(side > 0) > 0.9
    with pytest.raises(DataError, match="slip angles of rolling trials"):
        load_cmu_yawed(base.radius_m, angles_deg=(90.0,))


# ----------------------------------------------------------------------------- stand-ins and ambiguities


def test_a_strength_on_its_far_bound_is_a_stand_in_and_a_shape_or_off_value_is_not(folder, base):
    model = _layout(folder, base)
    lib = {c.name: c for c in library(model.data, "load", model.components)}
    offset, plastic, excavation = lib["offset"], lib["plastic"], lib["excavation"]
    span = offset.params[0].upper
    at = {p.name: (-span if p.name == "obs.offset_load" else 0.3 * span) for p in offset.params}
    assert strength_on_bound(offset.params, at, dict(offset.null)) == ["obs.offset_load"]
    assert strength_on_bound(offset.params, {k: 0.3 * v for k, v in at.items()}, dict(offset.null)) == []
    ratio = plastic.params[0]
    assert strength_on_bound(plastic.params, {ratio.name: ratio.upper}, dict(plastic.null)) == [ratio.name]
    assert strength_on_bound(plastic.params, {ratio.name: 0.0}, dict(plastic.null)) == []  # off: not a bound hit
    depth, scale = excavation.params
    # a saturation length on its bound is a shape the data do not pin down, not an effect pushed too far
    assert strength_on_bound(excavation.params, {depth.name: 0.5 * depth.upper, scale.name: scale.upper},
                             dict(excavation.null)) == []
    # the damping's bounds bound the search, they are no physical limit: only limited strengths count
    damping = lib["damping"]
    top = {p.name: p.upper for p in damping.params}
    assert strength_on_bound(damping.params, top, dict(damping.null)) == ["c1", "c2"]
    assert limited(damping.params) == [] and limited(plastic.params) == list(plastic.params)
    assert limited(offset.params) == list(offset.params)
    # the slip-rate friction's gain is a physical limit (an order of magnitude above measured soil rate effects),
    # its reference speed a shape: a gain on its top bound is a stand-in, a reference speed there is not
    rate = lib["rate_friction"]
    gain, ref = rate.params
    assert limited(rate.params) == [gain] and gain.upper == RATE_FRICTION_MAX == 1.0
    assert strength_on_bound(limited(rate.params), {gain.name: gain.upper, ref.name: 0.5 * ref.upper},
                             dict(rate.null)) == [gain.name]
    assert strength_on_bound(limited(rate.params), {gain.name: 0.4, ref.name: ref.upper}, dict(rate.null)) == []
    # a channel's gain relative to the load is bounded by what a calibrated sensor can be off (ten times its
    # accuracy): a gain that wants to go past 0.8 or 1.25 is a stand-in, one within is not
    sensor = lib["gain"]
    assert all((p.lower, p.upper) == GAIN_RANGE == (0.8, 1.25) for p in sensor.params)
    assert limited(sensor.params) == list(sensor.params)
    low = {p.name: p.lower for p in sensor.params}
    assert strength_on_bound(sensor.params, low, dict(sensor.null)) == [p.name for p in sensor.params]
    assert strength_on_bound(sensor.params, {k: 0.9 for k in low}, dict(sensor.null)) == []
    rng = np.random.default_rng(5)
    r_base = rng.normal(0.0, 1.0, model.n_res) + 4.0
    s = score(Score("offset", "test", ("offset",), heldout=rng.normal(0.0, 1.0, model.n_res)), model, r_base, 0)
    s.p_holm = s.p_value
    assert decide(s)
    s.stand_in = ["obs.offset_load"]
    assert not decide(s) and "a stand-in: obs.offset_load on its bound" in s.why_not()


@pytest.mark.parametrize("offset_n, named", [(3.0, True), (15.0, False)])
def test_a_sensor_offset_beyond_half_the_load_is_not_named_an_offset(folder, base, offset_n, named):
    # 3 N is a zero error; 15 N (0.7 of the mean load) is no sensor zero, and the offset that reaches its
    # bound (half the load) only stands in for it
    data = load_steady_csv(steady_table(folder / f"fx_offset_{offset_n:g}.csv", 11, fx_offset_n=offset_n),
                           base.radius_m)
    d = diagnose(data, base, progress=False, candidates=["offset"])
    s = d.ranking[0]
    assert s.improvement > 0.5 and s.significant
    if named:
        assert d.named == ("offset",) and not s.stand_in
        assert abs(s.values["obs.offset_tractive_force"] - offset_n) < 0.5
    else:
        assert d.named == () and "obs.offset_tractive_force" in s.stand_in and d.verdict == "not explained"


def _rival_scores(model, r_base, residuals):
    out = []
    for names, r in residuals:
        s = score(Score("+".join(names), "test", names, heldout=r), model, r_base, seed=0)
        s.p_holm = s.p_value
        decide(s)
        out.append(s)
    return out


def test_explanations_of_two_causes_the_data_do_not_separate_are_an_ambiguity(folder, base):
    model = _layout(folder, base)
    model.use_units(rows=True)
    rng = np.random.default_rng(6)
    r_base = rng.normal(0.0, 1.0, model.n_res) + 4.0
    r_best = rng.normal(0.0, 1.0, model.n_res)
    twin = r_best * (1.0 + 0.01 * rng.normal(size=model.n_res))  # the same held-out errors, to noise
    worse = r_best + 1.5 * np.sign(r_best)  # passes the rule, but clearly worse than the best on every row
    best, rate, wedge = _rival_scores(model, r_base, [(("damping",), r_best), (("rate_friction",), twin),
                                                       (("offset",), worse)])
    assert all(s.nameable for s in (best, rate, wedge))
    rivals = _rivals(model, best, [best, rate, wedge], r_base, seed=0)
    assert rivals == [rate]  # the offset is worse beyond noise: the data separate it
    text = ambiguity_text([best.candidates, rate.candidates])
    assert text.startswith("rate dependence: damping or rate_friction, the data do not separate them; add trials "
                           "at other speeds")
    # two forms of one cause are no ambiguity: the better form is named
    wedge_forms = _rival_scores(model, r_base, [(("soil_wedge",), r_best), (("bulldozing",), twin)])
    assert _rivals(model, wedge_forms[0], wedge_forms, r_base, seed=0) == []
    kind, summary = _verdict((), structure(model, r_best, "test_date", 3), [best, rate], best,
                             (best.candidates, rate.candidates))
    assert kind in ("explained", "partly explained") and "damping or rate_friction" in summary


def test_pairs_combine_causes_not_two_forms_of_one():
    def cand(name, improvement):
        return Score(name, "test", (name,), improvement=improvement)
    ranking = [cand("soil_wedge", 0.9), cand("bulldozing", 0.88), cand("offset", 0.3), cand("excavation", 0.1),
               cand("slip_sinkage", 0.09), cand("plastic", -0.2)]
    assert [s.name for s in pair_pool(ranking, 3)] == ["soil_wedge", "offset", "excavation"]
    assert [s.name for s in pair_pool(ranking, 5)] == ["soil_wedge", "offset", "excavation"]  # plastic helps nowhere


def _passing(name, improvement, stand_in=(), **kw):
    candidates = tuple(name.split("+"))
    return Score(name, "test", candidates, improvement=improvement, stand_in=list(stand_in),
                 nameable=not stand_in, **kw)


def test_a_candidate_that_takes_the_gap_of_a_better_stand_in_is_not_named():
    offset = _passing("offset", 0.45, ["obs.offset_load"])
    wedge, dozer = _passing("soil_wedge", 0.36), _passing("bulldozing", 0.32)
    exponent = _passing("sinkage_exponent", 0.12)
    # soil_wedge adds nothing beyond the stand-in offset; bulldozing is another form of the same cause
    same_gap = _passing("offset+soil_wedge", 0.45, ["obs.offset_load"], beyond_best=0.0, p_beyond=0.6)
    pair = _passing("soil_wedge+sinkage_exponent", 0.48, beyond_best=0.12, p_beyond=0.002)
    singles, pairs = [offset, wedge, dozer, exponent], [same_gap, pair]
    for s in singles + pairs:
        shadow(s, singles, pairs, cause)
    assert (wedge.shadowed_by, dozer.shadowed_by) == ("offset", "offset")
    assert not wedge.nameable and not dozer.nameable and "stand-in offset absorbs" in wedge.why_not()
    assert exponent.nameable  # worse than the stand-in, but no pair with it was fitted: no evidence either way
    assert not pair.nameable  # a shadowed member, and only 3 % beyond the stand-in
    # a candidate that adds its own part beyond the stand-in is named, and so is a pair well beyond it
    wedge, dozer = _passing("soil_wedge", 0.36), _passing("bulldozing", 0.32)
    own = _passing("offset+soil_wedge", 0.7, ["obs.offset_load"], beyond_best=0.25, p_beyond=0.001)
    pair = _passing("soil_wedge+sinkage_exponent", 0.6, beyond_best=0.24, p_beyond=0.002)
    singles, pairs = [offset, wedge, dozer], [own, pair]
    for s in singles + pairs:
        shadow(s, singles, pairs, cause)
    assert wedge.nameable and dozer.nameable and pair.nameable and not wedge.shadowed_by
