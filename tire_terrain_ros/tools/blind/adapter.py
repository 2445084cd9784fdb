"""Run the diagnosis on one dataset from its data and config alone, and read its answer in one form.

This is the only module of the suite that knows how the diagnosis is called and
how it reports. It runs :func:`..diagnose.diagnose.diagnose` on the data and
reads the diagnosis's ``summary.json`` contract (:func:`..diagnose.summary.summary_dict`,
the same dictionary :func:`..diagnose.run.run_diagnosis` writes, without the
report pages and figures, which the suite does not read). :func:`diagnose_blind`
returns

    {"verdict": "explained" | "partly explained" | "not explained",
     "verdict_text": the diagnosis's own words, "named": [candidate names],
     "ambiguous": [[candidate names], ...] explanations the data do not separate (then "named" is empty),
     "components": {component: {"heldout_rms_before", "heldout_rms_after", "unit",
                                "mean_load_n", "interval", ...}},
     "frame": "load" | "sinkage", "heldout_unit": str,
     "rows": int, "elapsed_s": float,
     "improvement": {candidate: held-out improvement} for every applicable single candidate}

It is given the data and the config, never a label.
"""
from __future__ import annotations

import time
from typing import TypedDict, Union

from ...model.config import read_params_file, tire_params, wheel_names
from ..diagnose.diagnose import VERDICTS, diagnose
from ..diagnose.measured import Topics, load_mcap, load_steady_csv
from ..diagnose.summary import ComponentSummary, summary_dict


class BlindAnswer(TypedDict):
    """What the suite reads of one diagnosis (module docstring)."""

    verdict: str
    verdict_text: str
    named: list[str]
    ambiguous: list[list[str]]
    components: dict[str, ComponentSummary]
    frame: str
    heldout_unit: str
    rows: int
    elapsed_s: float
    improvement: dict[str, float]


class Crash(TypedDict):
    """The answer of a diagnosis that raised: the exception's type and message."""

    error: str


#: A diagnosis's answer, or its crash (scored as wrong).
Answer = Union[BlindAnswer, Crash]


def verdict_kind(text: str) -> str:
    """One of :data:`VERDICTS` from a verdict sentence (its opening words)."""
    t = text.strip().lower()
    for kind in ("not explained", "partly explained", "explained"):
        if t.startswith(kind):
            return kind
    raise ValueError(f"verdict {text!r} is none of {VERDICTS}")


def diagnose_blind(kind: str, data_path: str, config_path: str, seed: int = 0,
                   measured_topic: str = "/wheel/measured_wrench") -> BlindAnswer:
    """Diagnose one dataset ('steady' CSV or 'series' MCAP bag) with its config; the answer in the suite's form."""
    t0 = time.perf_counter()
    flat = read_params_file(config_path)
    wheel = wheel_names(flat)[0]
    base = tire_params(flat, wheel)
    if kind == "steady":
        data = load_steady_csv(data_path, base.radius_m)
    elif kind == "series":
        data = load_mcap(data_path, base.radius_m, measured_topic, Topics.from_config(flat, wheel, base.radius_m))
    else:
        raise ValueError(f"data kind must be 'steady' or 'series', not {kind!r}")
    summary = summary_dict(diagnose(data, base, seed=seed, progress=False))
    improvement = {s["name"]: s["improvement"] for s in summary["ranking"]
                   if s["applicable"] and s["improvement"] is not None}
    return {"verdict": verdict_kind(summary["verdict"]), "verdict_text": summary["summary"],
            "named": list(summary["named"]), "ambiguous": [list(c) for c in summary["ambiguous"]],
            "components": summary["components"], "frame": summary["frame"],
            "heldout_unit": summary["heldout_unit"], "rows": int(summary["rows"]),
            "elapsed_s": time.perf_counter() - t0, "improvement": improvement}
