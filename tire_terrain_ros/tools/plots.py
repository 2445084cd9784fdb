"""PNG maps of the steady-state model, after the thesis' figures 3.3-3.7 and 3.9."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model import TireParams, critical_mu, load_deflection, steady_rolling
from ..model.loading import critical_mu_of_angle


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def steady_maps(params: TireParams, out_dir: str | Path, max_deflection_ratio: float = 0.15,
                slips: tuple[float, float] = (-0.3, 0.6), n: int = 41) -> list[Path]:
    """GTR, NPR, W and stick share over (deflection, slip), and the root manifold. Returns the files."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    r = params.radius_m
    delta = np.linspace(0.01, max_deflection_ratio, n) * r
    slip = np.linspace(slips[0], slips[1], n)
    res = steady_rolling(params, delta[:, None], slip[None, :], n_points=201)
    maps = [("gross_thrust_ratio", res.gross_thrust_ratio, "GTR = GT / W", "fig. 3.3"),
            ("net_pull_ratio", res.net_pull_ratio, "NPR = NP / W", "fig. 3.4"),
            ("normal_load", res.load_n, "W [N]", "fig. 3.5"),
            ("stick_share", 100 * res.stick_share, "contact time in stick [%]", "fig. 3.6")]
    files = []
    for name, z, label, ref in maps:
        fig, ax = plt.subplots(figsize=(6, 4.5))
        cs = ax.contourf(slip, delta / r, z, levels=20, cmap="viridis")
        if name in ("gross_thrust_ratio", "net_pull_ratio"):
            ax.contour(slip, delta / r, z, levels=[0.0], colors="w", linewidths=1.2)
        fig.colorbar(cs, ax=ax, label=label)
        ax.set_xlabel("slip ratio s = 1 - U/(R ω)")
        ax.set_ylabel("deflection δ / R")
        ax.set_title(f"{label} ({params.variant}, μ = {params.mu:g}; cf. thesis {ref})", fontsize=9)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    files.append(root_manifold(params, out / "root_manifold.png", deflection_m=0.5 * max_deflection_ratio * r))
    files.append(load_deflection_family(params, out / "load_deflection_mu.png", max_deflection_ratio))
    return files


def root_manifold(params: TireParams, path: Path, deflection_m: float) -> Path:
    """Fig. 3.7: mu at which a vertically loaded spoke at phi is on the stick/slip boundary."""
    plt = _pyplot()
    phi = np.linspace(0.0, np.pi / 2, 721)
    curve = critical_mu_of_angle(params, phi)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.fill_between(np.degrees(phi), 0, curve, color="0.8", label="slip")
    ax.plot(np.degrees(phi), curve, "k", label="root manifold |K12|/K22 (eq. 3.45)")
    mu_star = critical_mu(params)
    ax.axhline(mu_star, color="C3", ls=":", label=f"μ* = {mu_star:.3g} (Lemma 3)")
    ax.axhline(params.mu, color="C0", ls="--", label=f"configured μ = {params.mu:g}")
    phi0 = np.degrees(np.arccos(1 - deflection_m / params.radius_m))
    ax.axvline(phi0, color="C2", ls="-.", label=f"patch edge at δ = {deflection_m:.3g} m")
    ax.set_xlabel("spoke angle φ [deg]")
    ax.set_ylabel("friction coefficient μ")
    ax.set_ylim(0, max(1.2 * mu_star, 1.1 * params.mu, 0.05))
    ax.set_title("stick (white) and slip (shaded) in vertical loading")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def load_deflection_family(params: TireParams, path: Path, max_deflection_ratio: float) -> Path:
    """Fig. 3.9: W(delta) for several mu around mu*."""
    plt = _pyplot()
    mu_star = critical_mu(params)
    delta = np.linspace(0.002, max(max_deflection_ratio, 0.3), 60) * params.radius_m
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for factor in (0.0, 0.5, 0.8, 1.0):
        mu = factor * mu_star if mu_star > 0 else factor
        ld = load_deflection(params.replace(mu=mu), delta)
        ax.plot(delta / params.radius_m, ld.load_n, label=f"μ = {mu:.3g}" + (" = μ*" if factor == 1.0 else ""))
    ax.set_xlabel("deflection δ / R")
    ax.set_ylabel("normal load W [N]")
    ax.set_title("load–deflection below and at μ* (cf. thesis fig. 3.9)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
