"""Reports of a fit: text, JSON, and PNG plots (matplotlib, Agg backend).

Plots show the measured values and the fit against slip (or deflection for
load-deflection rows) per data group, held-out predictions as open squares,
and the normalised residuals.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...jsontypes import JSON, JSONObject
from ...model import steady_rolling
from ...model.steady import param_arrays
from ..ident.frames import solve_deflection, thesis_slip
from .output import format_estimate, provenance
from .solve import Estimate, FitResult

if TYPE_CHECKING:  # matplotlib loads only when a plot is drawn
    from matplotlib.axes import Axes
    from matplotlib.typing import ColorType

LABELS = {"sinkage": "sinkage [m]", "load": "normal load W [N]", "net_pull": "net pull NP [N]",
          "gross_thrust": "gross thrust GT [N]", "gtr": "gross thrust ratio GTR [-]", "npr": "net pull ratio NPR [-]",
          "press_load": "load (pressing) [N]"}


def _num(value: float) -> float | None:
    """JSON has no inf or nan: those become null."""
    return float(value) if math.isfinite(value) else None


def _estimate_dict(e: Estimate) -> JSONObject:
    return {"name": e.name, "kind": e.kind, "unit": e.unit, "value": _num(e.value), "lower95": _num(e.lower95),
            "upper95": _num(e.upper95), "identified": e.identified, "at_bound": e.at_bound,
            "well_determined": e.well_determined}


def summary_dict(result: FitResult) -> JSONObject:
    """JSON-ready summary of the fit (inf and nan as null)."""
    v = result.validation
    out: dict[str, object] = {
        "date": result.date, "data": result.data.name, "source": result.data.source, "variant": result.variant,
        "free": list(result.free), "params": result.params.to_mapping(),
        "estimates": [_estimate_dict(e) for e in result.estimates],
        "derived": [_estimate_dict(e) for e in result.derived],
        "nuisance": [_estimate_dict(e) for e in result.nuisance],
        "unknowns": result.names,
        "correlation": [[round(float(c), 4) for c in row] for row in result.correlation],
        "n_values": result.n_values, "dof": result.dof, "cost": result.cost, "s2": result.s2,
        "rms": [{"group": g.group, "quantity": g.quantity, "unit": g.unit, "n": g.n, "rms": g.rms,
                 "rms_normalized": g.rms_normalized} for g in result.rms],
        "starts": [{"cost": s.cost, "iterations": s.iterations, "finite": s.finite, "reached_best": s.reached_best}
                   for s in result.starts],
        "grid": None if result.grid is None else vars(result.grid),
        "unidentified": result.unidentified, "notes": result.notes, "elapsed_s": result.elapsed_s,
        "validation": None if v is None else {
            "kind": v.kind, "spec": v.spec, "n_test": v.n_test, "rms_normalized": _num(v.rms_normalized),
            "baseline_normalized": _num(v.baseline_normalized), "beats_baseline": v.beats_baseline,
            "quantities": {q: dict(s) for q, s in v.quantities.items()},
            "fold_values": [dict(f) for f in v.fold_values], "notes": list(v.notes)},
    }
    return _clean(out)


def _clean(obj: object) -> JSON:
    """Recursively: floats that JSON cannot hold (inf, nan) -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _num(float(obj))
    return obj


def format_text(result: FitResult) -> str:
    """Human-readable report: provenance, per-group RMS, starts, correlations."""
    lines = provenance(result)
    lines.append("nuisance estimates:" if result.nuisance else "no nuisance parameters")
    lines += [f"  {format_estimate(e)}" for e in result.nuisance]
    lines.append("residual RMS per group (physical, normalised by the spread):")
    for g in result.rms:
        unit = g.unit if g.unit != "1" else ""
        lines.append(f"  {g.group:<40s} {g.quantity:<10s} n={g.n:<3d} {g.rms:10.4g} {unit:<2s} {g.rms_normalized:8.3g}")
    reached = sum(s.reached_best for s in result.starts)
    lines.append(f"multi-start: {reached}/{len(result.starts)} starts reached the best cost {result.cost:.6g}")
    model = [j for j, n in enumerate(result.names) if n in result.free]
    strong = [(result.names[a], result.names[b], result.correlation[a, b])
              for a in range(len(result.names)) for b in range(a + 1, len(result.names))
              if abs(result.correlation[a, b]) > 0.9 and (a in model or b in model)]
    lines.append("correlations |r| > 0.9 involving model parameters: "
                 + ("; ".join(f"{a}~{b} {r:+.3f}" for a, b, r in strong) if strong else "none"))
    if result.validation is not None and result.validation.fold_values:
        lines.append("fold fits: " + "; ".join(", ".join(f"{k}={v:.4g}" for k, v in f.items())
                                               for f in result.validation.fold_values))
    if result.validation is not None:
        lines += [f"validation note: {n}" for n in result.validation.notes]
    lines.append(f"elapsed: {result.elapsed_s:.1f} s")
    return "\n".join(lines) + "\n"


def _group_deflection(result: FitResult, group: str) -> float:
    """Median model deflection of a group's rows at the fit."""
    problem = result.problem
    deflection = problem.row_deflections(result.x)
    sel = problem.data.group == group
    return float(np.median(deflection[sel])) if sel.any() else math.nan


def plot(result: FitResult, directory: str | Path) -> list[Path]:
    """fit.png (measured, fitted, held-out per quantity) and residuals.png.

    Raises:
        OSError: the directory cannot be written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    data, problem = result.data, result.problem
    train = problem.data
    pred = {q: v[0] for q, v in problem.predict(result.x[None, :]).items()}
    quantities = list(data.observed)
    colors = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, len(quantities), figsize=(6.0 * len(quantities), 4.6), squeeze=False)
    for ax, q in zip(axes[0], quantities):
        press = q == "press_load"
        for k, g in enumerate(data.groups):
            c = colors(k % 10)
            sel = (data.group == g) & np.isfinite(data.observed[q])
            xs = data.deflection_m if press else data.slip_data
            tsel = (train.group == g) & np.isfinite(train.observed[q])
            txs = train.deflection_m if press else train.slip_data
            ax.plot(xs[sel], data.observed[q][sel], "o", color=c, ms=4, label=g if len(data.groups) <= 12 else None)
            ax.plot(txs[tsel], pred[q][tsel], "x", color=c, ms=5)
            steady_group = bool(np.any((train.group == g) & (train.kind == "steady")))
            if not press and steady_group:
                _curve(ax, result, q, g, c)
            v = result.validation
            if v is not None:
                hsel = sel & v.test_mask & np.isfinite(v.prediction[q])
                ax.plot(xs[hsel], v.prediction[q][hsel], "s", mfc="none", color=c, ms=7)
        ax.set_xlabel("measured deflection [m]" if press else "slip (data convention; -1 locked)")
        ax.set_ylabel(LABELS[q])
        ax.grid(alpha=0.3)
    if len(data.groups) <= 12:
        axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{data.name}: {result.variant}; o measured, x fitted, lines model at the group deflection"
                 + (", squares held-out prediction" if result.validation is not None else ""), fontsize=9)
    fig.tight_layout()
    out = [directory / "fit.png"]
    fig.savefig(out[0], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(quantities), figsize=(6.0 * len(quantities), 3.6), squeeze=False)
    for ax, q in zip(axes[0], quantities):
        press = q == "press_load"
        for k, g in enumerate(train.groups):
            sel = (train.group == g) & np.isfinite(train.observed[q])
            xs = train.deflection_m if press else train.slip_data
            r = (pred[q][sel] - train.observed[q][sel]) / train.sigma[q][sel]
            ax.plot(xs[sel], r, "o", color=colors(k % 10), ms=4)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("measured deflection [m]" if press else "slip (data convention)")
        ax.set_ylabel(f"({q} fit - measured) / spread")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.append(directory / "residuals.png")
    fig.savefig(out[1], dpi=110)
    plt.close(fig)
    return out


def _curve(ax: Axes, result: FitResult, q: str, group: str, color: ColorType) -> None:
    """Model against slip: at the group's median fitted deflection, or (load frame) its median load."""
    data = result.problem.data
    sel = data.group == group
    lo, hi = float(np.min(data.slip_data[sel])), float(np.max(data.slip_data[sel]))
    lo, hi = min(lo, 0.0), max(hi, 0.05)
    slip_data = np.linspace(lo, hi, 80)
    slip = thesis_slip(slip_data) if np.any(slip_data < 0) else slip_data
    n = result.problem.n_points
    load_frame = bool(np.all(data.frame[sel] == "load"))
    if load_frame:
        load = float(np.median(data.load_n[sel]))
        offset = result.problem.nuisance_values(result.x).get(group, 0.0)
        delta, forces, _ = solve_deflection(param_arrays(result.params), np.full(slip.shape, load), slip,
                                            np.ones(slip.shape), n)
        values = {"sinkage": delta + offset, "net_pull": forces["fx"], "gross_thrust": forces["gross_thrust"]}
    else:
        delta = _group_deflection(result, group)
        if not (0.0 < delta < result.params.radius_m):
            return
        r = steady_rolling(result.params, delta, slip, n_points=n)
        values = {"load": r.load_n, "net_pull": r.net_pull_n, "gross_thrust": r.gross_thrust_n,
                  "gtr": r.gross_thrust_ratio, "npr": r.net_pull_ratio}
    if q in values:
        ax.plot(slip_data, np.ravel(values[q]), "-", color=color, lw=1.0, alpha=0.8)


def write_report(result: FitResult, directory: str | Path) -> list[Path]:
    """Write report.txt, report.json, fit.png and residuals.png into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    text = directory / "report.txt"
    text.write_text(format_text(result))
    js = directory / "report.json"
    js.write_text(json.dumps(summary_dict(result), indent=2, allow_nan=False))
    return [text, js] + plot(result, directory)

