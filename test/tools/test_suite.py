"""The blind suite: scoring rules, what a suite holds, that the diagnosis never sees a label, a small run."""
from __future__ import annotations

import argparse
import builtins
import io
import json
import math
import pathlib

import pytest

from tire_terrain_ros.tools.blind import adapter, plan, scoring, suite
from tire_terrain_ros.tools.blind.truth.catalogue import LIBRARY, MECHANISMS, OUTSIDE, SERIES, STEADY, of_kind
from tire_terrain_ros.tools.blind.truth.steady import make_steady_case
from tire_terrain_ros.tools.diagnose import cli


def _answer(named, verdict="explained", ambiguous=()):
    comps = {"force x (net pull)": {"heldout_rms_before": 2.0, "heldout_rms_after": 1.0, "unit": "N",
                                    "mean_load_n": 20.0, "interval": None}}
    return {"named": list(named), "verdict": verdict, "components": comps, "ambiguous": [list(a) for a in ambiguous]}


# ----------------------------------------------------------------------------- scoring rules


def test_a_two_effect_truth_is_right_only_with_both_effects_named():
    truth = ("excavation", "soil_wedge")
    assert scoring.score_case(truth, _answer(["slip_sinkage", "bulldozing"]))["right"]
    one = scoring.score_case(truth, _answer(["bulldozing"]))
    assert not one["right"] and one["missed"] == ["excavation"]
    extra = scoring.score_case(truth, _answer(["slip_sinkage", "bulldozing", "offset"]))
    assert not extra["right"] and extra["wrongly_named"] == ["offset"]


def test_a_crash_is_wrong_and_counts_as_a_false_naming():
    for truth in ((), ("soil_wedge",), ("peak_shift",)):
        s = scoring.score_case(truth, {"error": "RuntimeError: boom"})
        assert not s["right"] and s["crashed"]
        assert s["false_naming"] or s["category"] == "library"


def test_outside_causes_are_right_only_when_nothing_is_named_and_not_explained():
    assert scoring.score_case(("peak_shift",), _answer([], "not explained"))["right"]
    wrong = scoring.score_case(("peak_shift",), _answer(["offset"], "explained"))
    assert not wrong["right"] and wrong["false_naming"]
    silent = scoring.score_case(("peak_shift",), _answer([], "explained"))  # nothing named yet "all explained"
    assert not silent["right"] and not silent["false_naming"]


def test_a_mixed_truth_needs_partly_explained_with_nothing_wrongly_named():
    truth = ("rate_strength", "zero_drift")
    assert scoring.score_case(truth, _answer(["rate_friction"], "partly explained"))["right"]
    full = scoring.score_case(truth, _answer(["rate_friction"], "explained"))
    assert not full["right"] and full["named_right"] and not full["false_naming"]
    assert scoring.score_case(truth, _answer(["rate_friction", "offset"], "partly explained"))["false_naming"]


def test_none_is_right_only_when_nothing_is_named():
    assert scoring.score_case((), _answer([], "not explained"))["right"]
    s = scoring.score_case((), _answer(["sinkage_exponent"]))
    assert not s["right"] and s["false_naming"]


def test_an_ambiguity_is_not_strictly_right_and_its_members_count_as_named():
    rate = [("damping",), ("rate_friction",)]
    s = scoring.score_case(("rate_strength",), _answer([], "partly explained", rate))
    assert not s["right"] and s["right_or_ambiguous"] and not s["false_naming"]
    # the right candidate among three explanations, or beside a wrong name, is not the second figure either
    three = scoring.score_case(("rate_strength",), _answer([], "partly explained", rate + [("offset",)]))
    assert not three["right_or_ambiguous"]
    assert not scoring.score_case(("rate_strength",), _answer([], "explained", [("damping",), ("offset",)]))[
        "right_or_ambiguous"]
    assert scoring.score_case(("rate_strength",), _answer(["rate_friction"]))["right_or_ambiguous"]
    # on an outside or none case, an ambiguity puts its candidates forward: false naming, and wrong
    out = scoring.score_case(("load_crosstalk",), _answer([], "partly explained", rate))
    assert out["false_naming"] and not out["right"] and out["wrongly_named"] == ["damping", "rate_friction"]
    assert scoring.score_case((), _answer([], "explained", rate))["false_naming"]
    rows = [{"case": "a", "mechanisms": ["rate_strength"], "named": [], "ambiguous": [list(c) for c in rate],
             **s}, {"case": "b", "mechanisms": ["rate_strength"], "named": ["damping"], "ambiguous": [],
                    **scoring.score_case(("rate_strength",), _answer(["damping"]))}]
    r = scoring.rates(rows)
    assert r["attribution"][1:] == (0, 2) and r["attribution_or_ambiguous"][1:] == (1, 2)
    assert "damping|rate_friction" in scoring.confusion(rows)


def test_rates_and_shrink_per_component_from_rows():
    rows = []
    for i, (truth, ans) in enumerate([(("soil_wedge",), _answer(["bulldozing"])),
                                      (("soil_wedge",), _answer(["offset"])),
                                      ((), _answer([], "not explained")),
                                      (("peak_shift",), _answer(["offset"]))]):
        rows.append({"case": f"c{i}", "mechanisms": list(truth), "named": ans["named"],
                     **scoring.score_case(truth, ans)})
    r = scoring.rates(rows)
    assert r["attribution"] == (0.5, 1, 2)
    assert r["false_naming_none"] == (0.0, 0, 1) and r["false_naming_outside"] == (1.0, 1, 1)
    assert r["median_shrink_library"] == {"force x (net pull)": 0.5}
    assert "soil_wedge" in scoring.confusion(rows)


# ----------------------------------------------------------------------------- what a suite holds


def test_sixty_cases_hold_a_third_outside_the_library_and_every_mechanism():
    cases = plan.plan(11, 60)
    cats = [scoring.category(c.mechanisms) for c in cases]
    assert len(cases) == 60 and cats.count("outside") + cats.count("mixed") >= 20
    assert cats.count("none") >= 6 and cats.count("library") >= 25
    seen = {m for c in cases for m in c.mechanisms}
    assert set(of_kind(STEADY, LIBRARY)) <= seen and set(of_kind(STEADY, OUTSIDE)) <= seen
    assert sum(c.kind == SERIES for c in cases) == 9
    assert all(len(set(c.mechanisms)) == len(c.mechanisms) for c in cases)
    assert all(set(c.mechanisms) <= {m for m, v in MECHANISMS.items() if c.kind in v.kinds} for c in cases)
    assert [c.mechanisms for c in plan.plan(11, 60)] == [c.mechanisms for c in cases]
    assert [c.mechanisms for c in plan.plan(12, 60)] != [c.mechanisms for c in cases]


@pytest.mark.parametrize("count", [1, 2, 3, 7, 30])
def test_small_suites_keep_the_outside_share(count):
    n = plan.counts(count)
    assert sum(n.values()) == count and min(n.values()) >= 0
    assert n["outside"] + n["mixed"] >= math.ceil(count / 3)


def test_bad_plan_arguments_are_refused():
    with pytest.raises(ValueError, match="count"):
        plan.plan(1, 0)
    with pytest.raises(ValueError, match="series_share"):
        plan.plan(1, 5, series_share=1.5)


# ----------------------------------------------------------------------------- blindness and crashes


def test_the_diagnosis_never_opens_a_label(tmp_path, monkeypatch):
    case = make_steady_case("blind", 8301, ("soil_wedge",), tmp_path / "data", tmp_path / "labels")
    labels = str(tmp_path / "labels")
    real_open, real_read = builtins.open, pathlib.Path.read_text
    opened = []

    def guarded_open(file, *a, **k):
        opened.append(str(file))
        if str(file).startswith(labels):
            raise AssertionError(f"the diagnosis opened a label: {file}")
        return real_open(file, *a, **k)

    def guarded_read(self, *a, **k):
        opened.append(str(self))
        if str(self).startswith(labels):
            raise AssertionError(f"the diagnosis read a label: {self}")
        return real_read(self, *a, **k)

    real_path_open = pathlib.Path.open

    def guarded_path_open(self, *a, **k):
        opened.append(str(self))
        if str(self).startswith(labels):
            raise AssertionError(f"the diagnosis opened a label: {self}")
        return real_path_open(self, *a, **k)

    monkeypatch.setattr(builtins, "open", guarded_open)
    monkeypatch.setattr(pathlib.Path, "read_text", guarded_read)
    monkeypatch.setattr(pathlib.Path, "open", guarded_path_open)
    answer = adapter.diagnose_blind("steady", str(case.data), str(case.config))
    assert str(case.data) in opened  # the guard did see the files the diagnosis opened
    assert answer["verdict"] in adapter.VERDICTS and isinstance(answer["named"], list)
    assert answer["components"] and all(v["unit"] for v in answer["components"].values())


def test_a_failing_diagnosis_is_recorded_not_raised(tmp_path):
    ans = suite._blind("steady", str(tmp_path / "missing.csv"), str(tmp_path / "missing.yaml"), 0)
    assert "error" in ans and not scoring.score_case(("soil_wedge",), ans)["right"]


def test_verdict_sentences_map_to_the_three_verdicts():
    assert adapter.verdict_kind("explained by offset (weak: ...)") == "explained"
    assert adapter.verdict_kind("not explained by any candidate") == "not explained"
    assert adapter.verdict_kind("Partly explained: rate_friction; the rest lies in run order") == "partly explained"
    with pytest.raises(ValueError, match="none of"):
        adapter.verdict_kind("inconclusive")


# ----------------------------------------------------------------------------- a small run


def stand_in_diagnosis(kind, data, config, seed):
    """A quick stand-in for the diagnosis in worker processes: reads the table, names 'offset' when the mean
    traction is negative, and fails on a table with an odd number of rows."""
    lines = pathlib.Path(data).read_text().splitlines()
    if (len(lines) - 1) % 2:
        raise RuntimeError("odd table")
    col = lines[0].split(",").index("tractive_force_N")
    mean = sum(float(r.split(",")[col]) for r in lines[1:]) / (len(lines) - 1)
    named = ["offset"] if mean < 0 else []
    return {"verdict": "explained" if named else "not explained", "verdict_text": "", "named": named,
            "components": {"traction": {"heldout_rms_before": 2.0, "heldout_rms_after": 1.0, "unit": "N",
                                        "mean_load_n": 20.0, "interval": None}}, "rows": len(lines) - 1,
            "elapsed_s": 0.0, "improvement": {"offset": 0.3, "bulldozing": 0.1}}


def test_small_suite_scores_blind_and_prints_the_rates(tmp_path):
    out = io.StringIO()
    s = suite.run_suite(seed=7301, count=8, out_dir=tmp_path / "suite", workers=2, series_share=0.0, stream=out,
                        diagnosis=stand_in_diagnosis)
    text = out.getvalue()
    rows = json.loads((tmp_path / "suite" / "suite.json").read_text())["cases"]
    assert len(rows) == 8 and len(list((tmp_path / "suite" / "labels").glob("*.json"))) == 8
    crashed = [r for r in rows if r["crashed"]]
    assert crashed and all(not r["right"] and "odd table" in r["verdict_text"] for r in crashed)
    assert s["crashed"] == [r["case"] for r in crashed] and "crashed (scored as wrong)" in text
    assert not list((tmp_path / "suite" / "data").glob("*.json"))
    assert {r["category"] for r in rows} >= {"outside"}
    for r in rows:   # the rate's rule, applied here by hand
        wrong = [n for n in r["named"] if all(n not in MECHANISMS[m].right for m in r["mechanisms"])]
        assert r["false_naming"] == (r["crashed"] or (bool(wrong) if r["category"] != "library" else False))
    k = sum(r["false_naming"] for r in rows if r["category"] in ("outside", "mixed"))
    n = sum(r["category"] in ("outside", "mixed") for r in rows)
    assert s["false_naming_outside"][1:] == (k, n)
    for needle in ("attribution on causes in the library", "false naming on 'none'",
                   "false naming on causes outside the library", "median held-out RMS shrink per component",
                   "wall time", "truth \\ named"):
        assert needle in text


def test_cli_refuses_a_bad_count(capsys):
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    for argv, needle in ((["diagnose-suite", "--count", "0"], "--count"),
                         (["diagnose-suite", "--count", "3", "--series-share", "2"], "series_share")):
        assert cli.run(parser.parse_args(argv)) == 2
        assert needle in capsys.readouterr().err
