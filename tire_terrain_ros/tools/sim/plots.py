"""PNG plots of a rover run: speed, slip and forces over time, per wheel; for a turn, its yaw rate and side slip."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...jsontypes import JSON  # noqa: E402
from .trace import Trace  # noqa: E402


def run_plots(trace: Trace, names: Sequence[str], radius_m: float, out: str | Path,
              summary: Mapping[str, JSON] | None = None) -> list[Path]:
    """Write ``speed.png``, ``slip.png`` and ``forces.png`` into ``out``, and for a turn ``turn.png``
    (with the steady expectations of ``summary`` where it has them); returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = trace.t_s
    title = f"{trace.meta.get('scenario', '')} ({trace.meta.get('mode', '')}), {trace.meta.get('config', '')}"
    paths = []

    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(t, trace.body_velocity_m_s[:, 0], "k", lw=2, label="body, forward")
    for i, name in enumerate(names):
        ax.plot(t, radius_m * trace.spin_rate_rad_s[:, i], lw=1, label=f"{name}: R omega")
    ax.set(xlabel="time [s]", ylabel="speed [m/s]", title=f"Speed: {title}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "speed.png"))

    fig, ax = plt.subplots(figsize=(9, 4.5))
    rim = radius_m * trace.spin_rate_rad_s
    with np.errstate(divide="ignore", invalid="ignore"):
        slip = np.where(np.abs(rim) > 1e-3, 1.0 - trace.hub_velocity_m_s[:, :, 0] / rim, np.nan)
    for i, name in enumerate(names):
        ax.plot(t, slip[:, i], lw=1, label=name)
    ax.set(xlabel="time [s]", ylabel="slip ratio s = 1 - U/(R omega)", title=f"Slip: {title}", ylim=(-1.05, 1.05))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "slip.png"))

    fig, axes = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    for i, name in enumerate(names):
        for ax, column in zip(axes, (0, 1, 2)):
            ax.plot(t, trace.wrench[:, i, column], lw=1, label=name)
    axes[0].plot(t, trace.drawbar_n / max(len(names), 1), "k--", lw=1, label=f"drawbar pull / {len(names)}")
    axes[0].set(ylabel="Fx, net pull [N]", title=f"Terrain on wheel, hub frame: {title}")
    axes[1].set(ylabel="Fy, side force [N]")
    axes[2].set(xlabel="time [s]", ylabel="Fz, load [N]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    paths.append(_save(fig, out / "forces.png"))
    if trace.meta.get("scenario") == "turn":
        paths.append(_turn_plot(trace, names, title, summary or {}, out / "turn.png"))
    return paths


def _turn_plot(trace: Trace, names: Sequence[str], title: str, summary: Mapping[str, JSON], path: Path) -> Path:
    """Yaw rate against the kinematic and the model's steady yaw rate; side slip and slip angles."""
    t = trace.t_s
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(t, trace.yaw_rate_rad_s, "k", lw=1.5, label="rover")
    for key, style, label in (("kinematic_yaw_rate_rad_s", "C0--", "kinematic, R (omega_r - omega_l) / track"),
                              ("model_yaw_rate_rad_s", "C3--", "steady turn from the model's tyre forces")):
        if summary.get(key) is not None:
            axes[0].axhline(summary[key], color=style[:2], ls="--", lw=1, label=f"{label}: {summary[key]:.4g}")
    axes[0].set(ylabel="yaw rate [rad/s]", title=f"Turn: {title}")
    hub = trace.hub_velocity_m_s
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.degrees(np.arctan2(-hub[:, :, 1], hub[:, :, 0]))
        beta = np.degrees(np.arctan2(trace.body_velocity_m_s[:, 1], trace.body_velocity_m_s[:, 0]))
    moving = np.abs(hub[:, :, 0]) > 1e-3
    for i, name in enumerate(names):
        axes[1].plot(t, np.where(moving[:, i], alpha[:, i], np.nan), lw=1, label=f"{name}: slip angle")
    axes[1].plot(t, np.where(moving.all(axis=1), beta, np.nan), "k", lw=1.5, label="body: side slip beta")
    if summary.get("model_side_slip_deg") is not None:
        axes[1].axhline(summary["model_side_slip_deg"], color="k", ls="--", lw=1,
                        label=f"model steady side slip: {summary['model_side_slip_deg']:.3g} deg")
    axes[1].set(xlabel="time [s]", ylabel="angle [deg], atan2(-v_y, v_x) per wheel")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
