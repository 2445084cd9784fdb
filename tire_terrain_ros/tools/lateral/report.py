"""Report of the lateral fit: text table, JSON summary, PNG plots, and the fitted parameter file."""
from __future__ import annotations

import json
import math
import os
from datetime import date
from pathlib import Path

import numpy as np
import yaml

from ...jsontypes import JSONObject
from ...model.config import read_params_file
from ..plots import _pyplot
from . import magic
from .fit import VARIANTS, Comparison, SpokeFit

MODEL_LABELS = {"magic-formula": "Magic-Formula-type", **{k: v[0] for k, v in VARIANTS.items()}}


def summary_dict(cmp: Comparison) -> JSONObject:
    """Everything the text report shows, as plain data."""
    return {
        "data": cmp.trials.source, "trials": len(cmp.trials), "slip_angles_deg": cmp.trials.angles,
        "folds": "one per nominal slip angle: fit on the others, predict it",
        "held_out": [{"slip_angle_deg": s.angle_deg, "model": s.model, "trials": s.trials, "rms_n": s.rms_n,
                      "rms_load_pct": s.rms_load_pct, "bias_n": s.bias_n} for s in cmp.scores],
        "fits_to_all_trials": {
            **{v: {"free": f.free, "training_rms_n": f.rms_n, "evaluations": f.evaluations}
               for v, f in cmp.full_fits.items()},
            "magic-formula": {"free": cmp.magic_full.as_dict(), "training_rms_n": cmp.magic_full.rms_n,
                              "at_bounds": _mf_at_bounds(cmp.magic_full)},
        },
        "base": cmp.base.to_mapping(), "settings": dict(cmp.meta),
    }


def _mf_at_bounds(fit: magic.MagicFit) -> list[str]:
    return [n for n, v, lo, hi in zip(magic.NAMES, fit.x, magic.LOWER, magic.UPPER)
            if math.isclose(v, lo, rel_tol=1e-6, abs_tol=1e-9) or math.isclose(v, hi, rel_tol=1e-6, abs_tol=1e-9)]


def format_text(cmp: Comparison) -> str:
    """The report: held-out side-force RMS per slip angle and model, then the fitted values."""
    models = list(cmp.predictions)
    lines = [f"Side force of the CMU smooth wheel at slip angles {', '.join(f'{a:g}' for a in cmp.trials.angles)} deg "
             f"({len(cmp.trials)} trials), held out by slip angle.",
             "Each trial at its measured load (the model's deflection is searched for it); RMS of F_y in N and as a "
             "share of each trial's load.", ""]
    head = f"{'alpha [deg]':>11} " + " ".join(f"{m:>22}" for m in models)
    lines += [head, f"{'':>11} " + " ".join(f"{'N':>11}{'% W':>11}" for _ in models), "-" * len(head)]
    for angle in cmp.trials.angles + ["all"]:
        cells = []
        for m in models:
            s = next(x for x in cmp.scores if x.model == m and x.angle_deg == angle)
            cells.append(f"{s.rms_n:>11.2f}{s.rms_load_pct:>11.1f}")
        lines.append(f"{angle if isinstance(angle, str) else f'{angle:g}':>11} " + " ".join(cells))
    lines += ["", "Models:"]
    for m in models:
        lines.append(f"  {m}: {MODEL_LABELS[m]}")
    lines += ["", "Fits to all trials (training RMS of F_y):"]
    for v, f in cmp.full_fits.items():
        values = ", ".join(f"{k} = {x:.4g}" for k, x in f.free.items())
        lines.append(f"  {v}: {values}; RMS {f.rms_n:.2f} N")
    bounds = _mf_at_bounds(cmp.magic_full)
    lines.append(f"  magic-formula: " + ", ".join(f"{k} = {x:.4g}" for k, x in cmp.magic_full.as_dict().items())
                 + f"; RMS {cmp.magic_full.rms_n:.2f} N" + (f" (at bounds: {', '.join(bounds)})" if bounds else ""))
    lines += ["", "Notes:",
              "  - wedge-sinkage uses the measured sinkage, an input the Magic-Formula-type model does not get; at "
              "the measured load the base model sits far higher than the real wheel (no slip-sinkage), so on the "
              "model's own deflection the wedge needs an unphysical coefficient.",
              "  - the data's sinkage zero is assumed (31.5 mm above the sand at the start of each trial); the load "
              "is not controlled (15-26 N)."]
    return "\n".join(lines)


def write_report(cmp: Comparison, out_dir: str | os.PathLike[str]) -> list[Path]:
    """report.txt, summary.json and the plots; returns the files."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "report.txt", out / "summary.json"]
    files[0].write_text(format_text(cmp) + "\n")
    files[1].write_text(json.dumps(summary_dict(cmp), indent=2, default=float) + "\n")
    files += plot_held_out(cmp, out)
    return files


def plot_held_out(cmp: Comparison, out: Path) -> list[Path]:
    """Per slip angle: measured and held-out predicted F_y/W over the data's slip ratio; a parity plot."""
    plt = _pyplot()
    t = cmp.trials
    angles = t.angles
    fig, axes = plt.subplots(2, math.ceil(len(angles) / 2), figsize=(12, 6.5), sharex=True, squeeze=False)
    for ax, angle in zip(axes.ravel(), angles):
        sel = t.slip_angle_nominal_deg == angle
        order = np.argsort(t.slip_ratio[sel])
        s = t.slip_ratio[sel][order]
        ax.plot(s, (t.side_force_n / t.load_n)[sel][order], "ko", ms=3, label="measured")
        for k, m in enumerate(cmp.predictions):
            ax.plot(s + 0.012 * (k - 1.5), (cmp.predictions[m] / t.load_n)[sel][order], "x", color=f"C{k}", ms=4,
                    label=m)
        ax.set_title(f"held out: α = {angle:g} deg", fontsize=9)
        ax.set_xlabel("slip ratio (data's definition)")
        ax.set_ylabel("F_y / W")
    axes.ravel()[0].legend(fontsize=7)
    fig.tight_layout()
    files = [out / "held_out_side_force.png"]
    fig.savefig(files[0], dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    top = float(np.nanmax([t.side_force_n.max()] + [np.nanmax(p) for p in cmp.predictions.values()]))
    for k, m in enumerate(cmp.predictions):
        ax.plot(t.side_force_n, cmp.predictions[m], ".", color=f"C{k}", ms=4, label=m)
    ax.plot([0, top], [0, top], "k:", lw=1)
    ax.set_xlabel("measured F_y [N]")
    ax.set_ylabel("held-out prediction [N]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(out / "held_out_parity.png")
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    return files


def write_params_file(fit: SpokeFit, cmp: Comparison, path: str | os.PathLike[str],
                      base_config: str | os.PathLike[str] | None) -> Path:
    """The base parameter file with the fitted lateral values (ROS 2 params file), provenance in comments."""
    path = Path(path)
    flat = read_params_file(base_config) if base_config else {}
    doc: dict[str, dict[str, JSONObject]] = {"/**": {"ros__parameters": {}}}
    params = doc["/**"]["ros__parameters"]
    for key, value in flat.items():
        node = params
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    tire = params.setdefault("tire", {})
    for name, value in fit.free.items():
        if name == "side_wedge_n_m3":
            tire.setdefault("effects", {})["side_wedge_n_m3"] = float(f"{value:.6g}")
        else:
            tire[name] = float(f"{value:.6g}")
    score = next(s for s in cmp.scores if s.model == fit.variant and s.angle_deg == "all")
    header = [f"# Lateral fit ({fit.variant}: {MODEL_LABELS[fit.variant]}), {date.today().isoformat()}",
              f"# data: {cmp.trials.source} ({len(cmp.trials)} trials at slip angles "
              f"{', '.join(f'{a:g}' for a in cmp.trials.angles)} deg)",
              f"# base: {base_config or 'none'}; fitted: " + ", ".join(f"{k} = {v:.4g}" for k, v in fit.free.items()),
              f"# side force RMS: training {fit.rms_n:.2f} N, held out by slip angle {score.rms_n:.2f} N "
              f"({score.rms_load_pct:.1f} % of load)"]
    path.write_text("\n".join(header) + "\n" + yaml.safe_dump(doc, sort_keys=False))
    return path
