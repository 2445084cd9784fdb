"""Figures of a diagnosis (matplotlib, Agg): residual map, before/after, per-component ranking, what is left."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)
import numpy as np  # noqa: E402

from .diagnose import Diagnosis  # noqa: E402
from .samples import QUANTITIES  # noqa: E402

SLIP_AXIS = "slip index i = (rim - carriage)/max(rim, carriage), -1 locked"


def _label(q: str) -> str:
    return f"{QUANTITIES[q][0]} [{QUANTITIES[q][1]}]"


def residual_map(d: Diagnosis, path: Path) -> None:
    """Baseline held-out residual of every component over slip (steady) or time (series), coloured by load."""
    per = d.model.by_component(d.baseline.heldout)
    comps = list(per)
    fig, axes = plt.subplots(len(comps), 1, figsize=(9, 3.0 * len(comps)), squeeze=False)
    series = d.data.series is not None
    x = d.data.series.time_s if series else d.data.slip_index
    for ax, q in zip(axes[:, 0], comps):
        sc = ax.scatter(x, per[q] * QUANTITIES[q][2], c=d.data.values["load"], s=12, cmap="viridis")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel(f"{QUANTITIES[q][0]}\nresidual [{QUANTITIES[q][1]}]", fontsize=8)
        ax.set_xlabel("time [s]" if series else SLIP_AXIS, fontsize=8)
        fig.colorbar(sc, ax=ax, label="measured load [N]")
    fig.suptitle("baseline held-out residual (model - measured)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def before_after(d: Diagnosis, path: Path) -> None:
    """Measured, baseline held-out and explained held-out predictions per component."""
    before = d.model.by_component(d.baseline.heldout)
    after = d.model.by_component(d.explanation.heldout) if d.explanation is not None else None
    comps = list(before)
    fig, axes = plt.subplots(len(comps), 1, figsize=(9, 3.0 * len(comps)), squeeze=False)
    series = d.data.series is not None
    xs = d.data.series.time_s if series else d.data.slip_index
    order = np.argsort(xs, kind="stable")
    for i, (ax, q) in enumerate(zip(axes[:, 0], comps)):
        f = QUANTITIES[q][2]
        obs = d.data.values[q] * f
        curves = [("measured", obs, "k", "-" if series else ".")]
        curves.append(("baseline (held-out)", obs + before[q] * f, "tab:blue", "-" if series else "x"))
        if after is not None:
            curves.append((f"with {' + '.join(d.explanation.candidates)} (held-out)", obs + after[q] * f, "tab:red",
                           "-" if series else "+"))
        for label, y, color, marker in curves:
            if series:
                ax.plot(xs[order], y[order], marker, color=color, lw=0.7, label=label)
            else:
                ax.plot(xs[order], y[order], marker, color=color, ls="none", ms=5, label=label)
        ax.set_ylabel(_label(q), fontsize=8)
        ax.set_xlabel("time [s]" if series else SLIP_AXIS, fontsize=8)
        if i == 0:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ranking(d: Diagnosis, path: Path) -> None:
    """Held-out RMS after / before per component for every candidate and pair, with 95 % intervals."""
    rows = [s for s in d.ranking + d.pairs if s.applicable]
    comps = d.model.components
    fig, ax = plt.subplots(figsize=(9, 0.5 * len(rows) + 1.8))
    y = np.arange(len(rows))[::-1]
    height = 0.8 / max(len(comps), 1)
    colors = plt.get_cmap("tab10")
    for k, q in enumerate(comps):
        val = np.array([s.changes[q].ratio for s in rows])
        lo = np.array([s.changes[q].ratio_interval[0] for s in rows])
        hi = np.array([s.changes[q].ratio_interval[1] for s in rows])
        ax.barh(y + 0.4 - (k + 0.5) * height, val, height=height, color=colors(k), label=QUANTITIES[q][0],
                xerr=np.vstack([np.maximum(val - lo, 0), np.maximum(hi - val, 0)]), capsize=2)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(y, [s.name + (" (named)" if s is d.explanation else " (passes)" if s.nameable else "")
                      for s in rows], fontsize=8)
    ax.set_xlabel("held-out RMS with the candidate / baseline (95 % interval over held-out units)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def left(d: Diagnosis, path: Path) -> None:
    """-log10 of the Holm-corrected p of every structure test on the final residual (component x factor)."""
    tests = d.after.findings
    factors = list(dict.fromkeys(f.factor for f in tests))
    comps = d.model.components
    grid = np.full((len(comps), len(factors)), np.nan)
    for f in tests:
        i, j = comps.index(f.component), factors.index(f.factor)
        grid[i, j] = max(grid[i, j] if np.isfinite(grid[i, j]) else 0.0, -np.log10(max(f.p_holm, 1e-12)))
    fig, ax = plt.subplots(figsize=(1.0 + 0.8 * len(factors), 1.2 + 0.6 * len(comps)))
    im = ax.imshow(grid, aspect="auto", cmap="magma_r", vmin=0.0, vmax=max(4.0, float(np.nanmax(grid, initial=0))))
    for i in range(len(comps)):
        for j in range(len(factors)):
            if np.isfinite(grid[i, j]) and grid[i, j] >= -np.log10(0.05):
                ax.text(j, i, "*", ha="center", va="center", color="w", fontsize=12)
    ax.set_xticks(range(len(factors)), factors, rotation=40, ha="right", fontsize=8)
    ax.set_yticks(range(len(comps)), [QUANTITIES[q][0] for q in comps], fontsize=8)
    fig.colorbar(im, ax=ax, label="-log10 Holm p (* significant)")
    ax.set_title("structure left in the held-out residual", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: File name -> the function that draws that figure of a diagnosis into a path.
FIGURES: dict[str, Callable[[Diagnosis, Path], None]] = {
    "residual_map.png": residual_map, "before_after.png": before_after, "ranking.png": ranking, "left.png": left}


def write_figures(d: Diagnosis, out: Path) -> list[str]:
    """Write every figure into ``out``; returns their file names."""
    for name, plot in FIGURES.items():
        plot(d, out / name)
    return list(FIGURES)
