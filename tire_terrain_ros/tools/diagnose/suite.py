"""``diagnose-suite``: generated datasets with withheld effects, diagnosed blind, scored against their labels.

Datasets come from :mod:`.truth` (steady CSVs and MCAP time series): single
effects in turn, pairs, and "none" cases (clean, or with an effect that is not
a candidate). Each diagnosis runs in a worker process that is given the data
and the config only; the labels, in their own folder, are read afterwards to
score: a confusion table (named effect vs truth), the attribution rate on
effect cases, the false-attribution rate on "none" cases, and the median
held-out shrink of the right candidate.
"""
from __future__ import annotations

import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .truth import SERIES_EFFECTS, STEADY_EFFECTS, TruthCase, make_series_case, make_steady_case

#: Time-series runs of the suite: duration [s] and measured rate [Hz].
SERIES_RUN = (8.0, 50.0)


@dataclass(frozen=True)
class Planned:
    name: str
    kind: str
    effects: tuple[str, ...]
    seed: int


def plan(seed: int, count: int, series_share: float = 0.15, none_share: float = 0.2, pair_share: float = 0.15
         ) -> list[Planned]:
    """A balanced, seeded list of cases: every effect in turn, some pairs, some 'none'."""
    rng = np.random.default_rng(seed)
    n_series = int(round(series_share * count))
    n_none = max(1, int(round(none_share * count)))
    n_pair = int(round(pair_share * count))
    out: list[Planned] = []
    kinds = ["series"] * n_series + ["steady"] * (count - n_series)
    roles = ["none"] * n_none + ["pair"] * n_pair + ["single"] * (count - n_none - n_pair)
    rng.shuffle(roles)
    singles = {"steady": list(rng.permutation(STEADY_EFFECTS)), "series": list(rng.permutation(SERIES_EFFECTS))}
    turn = {"steady": 0, "series": 0}
    for i, (kind, role) in enumerate(zip(kinds, roles)):
        pool = STEADY_EFFECTS if kind == "steady" else SERIES_EFFECTS
        if role == "none":
            effects: tuple[str, ...] = ("soil_variation",) if kind == "steady" and rng.random() < 0.5 else ()
        elif role == "pair":
            effects = tuple(sorted(rng.choice(pool, 2, replace=False).tolist()))
        else:
            effects = (str(singles[kind][turn[kind] % len(pool)]),)
            turn[kind] += 1
        out.append(Planned(f"case{seed}_{i:02d}_{kind}", kind, effects, int(seed * 1000 + i)))
    return out


def generate(planned: list[Planned], out_dir: Path) -> list[TruthCase]:
    """Write every planned dataset (data and config in data/, labels in labels/)."""
    cases = []
    for p in planned:
        make = make_steady_case if p.kind == "steady" else make_series_case
        kwargs = {} if p.kind == "steady" else {"duration_s": SERIES_RUN[0], "rate_hz": SERIES_RUN[1]}
        cases.append(make(p.name, p.seed, p.effects, out_dir / "data", out_dir / "labels", **kwargs))
    return cases


def diagnose_blind(kind: str, data_path: str, config_path: str, seed: int = 0) -> dict[str, Any]:
    """Diagnose one dataset from its data and config alone (the worker never sees a label)."""
    from ...model.config import read_params_file, tire_params, wheel_names
    from .diagnose import diagnose
    from .measured import Topics, load_mcap, load_steady_csv

    flat = read_params_file(config_path)
    wheel = wheel_names(flat)[0]
    base = tire_params(flat, wheel)
    if kind == "steady":
        data = load_steady_csv(data_path, base.radius_m)
    else:
        data = load_mcap(data_path, base.radius_m, "/wheel/measured_wrench",
                         Topics.from_config(flat, wheel, base.radius_m))
    d = diagnose(data, base, seed=seed, progress=False)
    return {"named": list(d.named), "verdict": d.verdict, "shrink": d.shrink, "elapsed_s": d.elapsed_s,
            "rows": len(data),
            "improvement": {s.name: s.improvement for s in d.ranking if s.applicable},
            "significant": {s.name: s.significant for s in d.ranking if s.applicable},
            "pairs": {s.name: s.improvement for s in d.pairs}}


def _truth_key(effects: list[str]) -> str:
    real = [e for e in effects if e != "soil_variation"]
    if not real:
        return "none (unlisted effect)" if effects else "none"
    return "+".join(sorted(real))


def score(result: dict[str, Any], effects: list[str]) -> dict[str, Any]:
    """Compare one blind result with its label: correct attribution and the right candidate's shrink."""
    real = [e for e in effects if e != "soil_variation"]
    named = result["named"]
    out = {"truth": _truth_key(effects), "named": "+".join(named) if named else "none", "none_case": not real}
    if not real:
        out["correct"] = not named
        out["false_attribution"] = bool(named) and named != ["error"]
        out["right_shrink"] = math.nan
        return out
    out["correct"] = bool(named) and named[0] in real
    out["pair_exact"] = sorted(named) == sorted(real)
    imp = result["improvement"]
    if len(real) == 1:
        out["right_shrink"] = imp.get(real[0], math.nan)
    else:
        pair = result["pairs"].get("+".join(real), result["pairs"].get("+".join(real[::-1])))
        out["right_shrink"] = pair if pair is not None else max(imp.get(e, math.nan) for e in real)
    return out


def confusion_table(rows: list[dict[str, Any]]) -> str:
    """Text table: truth (rows) against the first named effect (columns)."""
    truths = sorted({r["truth"] for r in rows})
    cols = sorted({(r["named"].split("+")[0]) for r in rows} | {"none"})
    width = max(len(t) for t in truths) + 2
    head = "truth \\ named".ljust(width) + "".join(c[:12].rjust(13) for c in cols)
    lines = [head, "-" * len(head)]
    for t in truths:
        counts = [sum(1 for r in rows if r["truth"] == t and r["named"].split("+")[0] == c) for c in cols]
        lines.append(t.ljust(width) + "".join((str(n) if n else ".").rjust(13) for n in counts))
    return "\n".join(lines)


def run_suite(seed: int = 1, count: int = 30, out_dir: str | Path = "diagnose_suite", workers: int = 2,
              series_share: float = 0.15, stream: Any = sys.stdout) -> dict[str, Any]:
    """Generate, diagnose blind, score, print the confusion table and rates; returns the summary."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    planned = plan(seed, count, series_share)
    cases = generate(planned, out)
    t_gen = time.perf_counter() - t0
    jobs = [(c.kind, str(c.data), str(c.config), seed) for c in cases]
    with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = [pool.submit(diagnose_blind, *j) for j in jobs]
        results = []
        for f in futures:
            try:
                results.append(f.result())
            except Exception as exc:  # noqa: BLE001 - a failed case is scored as such, the suite goes on
                results.append({"named": ["error"], "verdict": f"error: {exc}", "shrink": math.nan,
                                "elapsed_s": math.nan, "rows": 0, "improvement": {}, "significant": {},
                                "pairs": {}})
    rows = []
    for c, res in zip(cases, results):
        label = json.loads(c.label.read_text())
        rows.append({"case": c.name, "kind": c.kind, **res, "named_effects": res["named"],
                     **score(res, label["effects"])})
    effect_rows = [r for r in rows if not r["none_case"]]
    none_rows = [r for r in rows if r["none_case"]]
    shrinks = [r["right_shrink"] for r in effect_rows if math.isfinite(r["right_shrink"])]
    summary = {
        "seed": seed, "count": count, "cases": rows,
        "attribution_rate": float(np.mean([r["correct"] for r in effect_rows])) if effect_rows else math.nan,
        "false_attribution_rate": (float(np.mean([r["false_attribution"] for r in none_rows])) if none_rows
                                   else math.nan),
        "errors": [r["case"] for r in rows if r["named"] == "error"],
        "median_right_shrink": float(np.median(shrinks)) if shrinks else math.nan,
        "generate_s": t_gen, "total_s": time.perf_counter() - t0,
        "diagnose_s": {k: float(np.nanmean([r["elapsed_s"] for r in rows if r["kind"] == k]))
                       for k in ("steady", "series") if any(r["kind"] == k for r in rows)},
    }
    (out / "suite.json").write_text(json.dumps(summary, indent=2, default=float))
    p = lambda *a: print(*a, file=stream)  # noqa: E731
    p(f"diagnose-suite seed {seed}: {count} datasets ({sum(r['kind'] == 'series' for r in rows)} time series), "
      f"labels in {out / 'labels'} (never given to the diagnosis)")
    for r in rows:
        p(f"  {r['case']:<24} truth {r['truth']:<28} named {r['named']:<28} "
          f"{'ok ' if r['correct'] else 'BAD'} right-shrink {r['right_shrink']:.2f}  {r['elapsed_s']:.1f} s")
    p("")
    p(confusion_table(rows))
    p("")
    p(f"attribution rate (effect cases, first named effect is a true one): {summary['attribution_rate']:.1%} "
      f"of {len(effect_rows)}   [target >= 90 %]")
    p(f"false attributions on 'none' cases: {summary['false_attribution_rate']:.1%} of {len(none_rows)}   "
      f"[target <= 10 %]")
    p(f"median held-out shrink with the right effect added: {summary['median_right_shrink']:.1%}   "
      f"[target >= 70 %]")
    if summary["errors"]:
        p(f"cases that failed to run (scored as wrong): {', '.join(summary['errors'])}")
    p(f"time: generate {t_gen:.0f} s, total {summary['total_s']:.0f} s with {workers} worker(s); mean per "
      "diagnosis " + ", ".join(f"{k} {v:.1f} s" for k, v in summary["diagnose_s"].items()))
    return summary
