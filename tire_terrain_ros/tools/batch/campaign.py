"""A test campaign diagnosed run by run: the datasets of a folder or glob, one diagnosis each, and what recurs.

Each dataset (a steady CSV, an ``.mcap`` file or a bag folder) is one unit: its
worker reads it from disk, diagnoses it with :func:`..diagnose.run.run_diagnosis`,
writes its report in ``REPORT/<name>/`` and sends back a small summary only. The
campaign summary then says, per candidate effect, in which runs it was named and
what it did to each component's held-out error there, and which residual
structures (component x factor: slip, load, sinkage, speed, test day, run order)
are left significant in several runs and where.
"""
from __future__ import annotations

import glob
import math
import statistics
from pathlib import Path
from typing import Sequence, TypedDict

from ...errors import TireTerrainError
from ...jsontypes import JSONObject
from ..diagnose.run import run_diagnosis
from ..diagnose.samples import QUANTITIES


class CampaignError(TireTerrainError, ValueError):
    """No dataset found, or a dataset without a configuration (the message names the path)."""


def _is_bag(p: Path) -> bool:
    return p.is_dir() and ((p / "metadata.yaml").is_file() or any(p.glob("*.mcap")))


def find_datasets(spec: str) -> list[Path]:
    """Datasets of DIR (its .csv and .mcap files and bag folders, sorted) or of a GLOB; a bag folder counts once.

    Raises:
        CampaignError: nothing matches.
    """
    root = Path(spec)
    if root.is_dir() and not _is_bag(root):
        found = [p for p in sorted(root.iterdir())
                 if (p.is_file() and p.suffix.lower() in (".csv", ".mcap")) or _is_bag(p)]
    else:
        found = []
        for m in sorted(glob.glob(spec)):
            p = Path(m)
            if (p.is_file() and p.suffix.lower() in (".csv", ".mcap")) or _is_bag(p):
                if p.suffix.lower() == ".mcap" and _is_bag(p.parent):
                    p = p.parent
                if p not in found:
                    found.append(p)
    if not found:
        raise CampaignError(f"no dataset (.csv, .mcap or bag folder) in {spec!r}")
    return found


def config_for(data: Path, config: str | Path | None) -> Path:
    """The base-tyre config of a dataset: ``config`` if given, else ``<name>.yaml`` beside it, else the bag's
    ``params.yaml``.

    Raises:
        CampaignError: none of them exists.
    """
    if config is not None:
        return Path(config)
    stem = data.with_suffix("") if data.suffix.lower() in (".csv", ".mcap") else data
    for c in (stem.parent / f"{stem.name}.yaml", data / "params.yaml" if data.is_dir() else None):
        if c is not None and c.is_file():
            return c
    raise CampaignError(f"{data}: no config (give --config, or put {stem.name}.yaml beside it"
                        f"{' or params.yaml in the bag' if data.is_dir() else ''})")


def run_names(datasets: Sequence[Path]) -> list[str]:
    """A report folder name per dataset: its stem, made unique with a counter."""
    names: list[str] = []
    for d in datasets:
        base = (d.stem if d.suffix.lower() in (".csv", ".mcap") else d.name) or "run"
        name, k = base, 2
        while name in names:
            name, k = f"{base}_{k}", k + 1
        names.append(name)
    return names


class ComponentChange(TypedDict):
    """One component's held-out error before and after the named effects, in one run."""

    unit: str
    heldout_rms_before: float | None
    heldout_rms_after: float | None
    pct_before: float | None
    pct_after: float | None
    ratio: float | None
    worse: bool
    reference_name: str | None


class LeftStructure(TypedDict):
    """Residual structure a run leaves: the component, the factor it follows, where, its Holm p-value."""

    component: str
    factor: str
    where: str
    p_holm: float


class DatasetAnswer(TypedDict):
    """The small summary one campaign unit returns (its full report is on disk)."""

    data: str
    config: str
    verdict: str
    named: list[str]
    summary: str
    components: dict[str, ComponentChange]
    left: list[LeftStructure]
    rows: int
    kind: str
    frame: str
    elapsed_s: float
    report: list[str]


def diagnose_dataset(data: str, config: str, report_dir: str, options: dict[str, str | int | Sequence[str] | None]
                     ) -> DatasetAnswer:
    """One unit: diagnose ``data`` against ``config``, write its report, return its small summary."""
    _, s, files = run_diagnosis(data, config, report_dir, progress=False, **options)
    comps = {q: {k: c.get(k) for k in ("unit", "heldout_rms_before", "heldout_rms_after", "pct_before", "pct_after",
                                       "ratio", "worse", "reference_name")}
             for q, c in s["components"].items()}
    left = [{"component": f["component"], "factor": f["factor"], "where": f["where"], "p_holm": f["p_holm"]}
            for f in s["left"]["significant"]]
    return {"data": data, "config": config, "verdict": s["verdict"], "named": list(s["named"]),
            "summary": s["summary"], "components": comps, "left": left, "rows": s["rows"], "kind": s["kind"],
            "frame": s["frame"], "elapsed_s": s["elapsed_s"], "report": [str(f) for f in files]}


def _label(q: str) -> str:
    return QUANTITIES[q][0] if q in QUANTITIES else q


def _median(vals: list[float]) -> float:
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return statistics.median(vals) if vals else math.nan


def campaign_summary(names: Sequence[str], answers: Sequence[DatasetAnswer | None],
                     errors: Sequence[str]) -> JSONObject:
    """What recurs across the runs: named effects with their per-component change, residual structure left."""
    done = [(n, a) for n, a in zip(names, answers) if a is not None]
    verdicts: dict[str, list[str]] = {}
    for n, a in done:
        verdicts.setdefault(a["verdict"], []).append(n)
    effects: dict[str, JSONObject] = {}
    for n, a in done:
        for e in a["named"]:
            eff = effects.setdefault(e, {"runs": [], "components": {}})
            eff["runs"].append(n)
            for q, c in a["components"].items():
                acc = eff["components"].setdefault(q, {"unit": c["unit"], "before": [], "after": [], "worse": []})
                acc["before"].append(c["heldout_rms_before"])
                acc["after"].append(c["heldout_rms_after"])
                if c["worse"]:
                    acc["worse"].append(n)
    for eff in effects.values():
        eff["components"] = {q: {"unit": c["unit"], "median_heldout_rms_before": _median(c["before"]),
                                 "median_heldout_rms_after": _median(c["after"]), "worse_in": c["worse"]}
                             for q, c in eff["components"].items()}
    left: dict[tuple[str, str], list[dict[str, str]]] = {}
    for n, a in done:
        for f in a["left"]:
            left.setdefault((f["component"], f["factor"]), []).append({"run": n, "where": f["where"]})
    per_component: dict[str, JSONObject] = {}
    for n, a in done:
        for q, c in a["components"].items():
            acc = per_component.setdefault(q, {"unit": c["unit"], "before": [], "after": [], "worse_in": [],
                                               "reference": c.get("reference_name")})
            acc["before"].append(c["pct_before"])
            acc["after"].append(c["pct_after"])
            if c["worse"]:
                acc["worse_in"].append(n)
    return {
        "runs": len(names), "diagnosed": len(done),
        "failed": [{"run": n, "error": e} for n, a, e in zip(names, answers, errors) if a is None],
        "verdicts": verdicts,
        "effects": dict(sorted(effects.items(), key=lambda kv: (-len(kv[1]["runs"]), kv[0]))),
        "left": [{"component": q, "factor": f, "runs": len(v), "where": v}
                 for (q, f), v in sorted(left.items(), key=lambda kv: (-len(kv[1]), kv[0]))],
        "components": {q: {"reference": c["reference"], "median_pct_before": _median(c["before"]),
                           "median_pct_after": _median(c["after"]), "worse_in": c["worse_in"], "runs": len(c["before"])}
                       for q, c in per_component.items()},
    }


def _pct(v: float | None) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{100 * v:.1f} %"


def _num(v: float | None) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.3g}"


def format_campaign(c: JSONObject, rows: Sequence[tuple[str, DatasetAnswer | None, str]]) -> str:
    """The campaign as Markdown: one line per run, the recurring effects, the structure left, per component."""
    lines = [f"# Campaign: {c['diagnosed']} of {c['runs']} run(s) diagnosed", "", "## Runs", "",
             "| run | verdict | named | rows | time [s] |", "| --- | --- | --- | --- | --- |"]
    for name, a, err in rows:
        if a is None:
            lines.append(f"| {name} | FAILED: {err} | | | |")
        else:
            lines.append(f"| {name} | {a['verdict']} | {', '.join(a['named']) or '-'} | {a['rows']} | "
                         f"{a['elapsed_s']:.1f} |")
    lines += ["", "## Effects named, and where", ""]
    if not c["effects"]:
        lines.append("No candidate effect is named in any run.")
    for e, eff in c["effects"].items():
        lines.append(f"- **{e}**: named in {len(eff['runs'])} of {c['diagnosed']} run(s): {', '.join(eff['runs'])}")
        for q, s in eff["components"].items():
            worse = f"; worse in {', '.join(s['worse_in'])}" if s["worse_in"] else ""
            lines.append(f"  - {_label(q)}: median held-out RMS {_num(s['median_heldout_rms_before'])} -> "
                         f"{_num(s['median_heldout_rms_after'])} {s['unit']}{worse}")
    lines += ["", "## Residual structure left in several runs (Holm-corrected, per run)", ""]
    recurring = [f for f in c["left"] if f["runs"] >= 2]
    if not recurring:
        lines.append("No structure is left significant in two runs or more.")
    for f in recurring:
        lines.append(f"- {_label(f['component'])} against {f['factor']}: {f['runs']} run(s)")
        lines += [f"  - {w['run']}: {w['where']}" for w in f["where"]]
    lines += ["", "## Per component over the diagnosed runs", "",
              "| component | runs | median held-out RMS before [% of reference] | after | reference | worse in |",
              "| --- | --- | --- | --- | --- | --- |"]
    for q, s in c["components"].items():
        lines.append(f"| {_label(q)} | {s['runs']} | {_pct(s['median_pct_before'])} | {_pct(s['median_pct_after'])} | "
                     f"{s['reference'] or ''} | {', '.join(s['worse_in']) or '-'} |")
    return "\n".join(lines) + "\n"
