"""Steady test-bed datasets from the rigid-wheel soil truth, with withheld mechanisms of known size.

Each dataset is a :class:`~.campaign.Campaign` run on a :class:`~.soil.Soil`
with random base properties, plus zero, one or two mechanisms of
:data:`~.catalogue.MECHANISMS`. The rig imposes the load, so the truth solves
for the sinkage that carries it and reports sinkage, traction and torque; the
measurement layer adds the nuisances every dataset has.

A mechanism's size is drawn as an *impact*: the RMS, in noise units over every
measured channel and trial, of what it changes that the truth's own base
properties (normal and shear modulus, friction) and a sinkage zero per day
cannot take up (the change projected off their linearised effect). So every
mechanism, in the library or outside it, leaves a comparable visible mark that
a refit of the base alone would not remove.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, TypedDict, Union

import numpy as np
from numpy.typing import NDArray

from . import campaign as cp
from .catalogue import MECHANISMS, STEADY
from .soil import Soil, SoilValue, solve_sinkage

Array = NDArray[np.float64]
#: A value as the label holds it: a number or a (nested) list of numbers. The truth keeps its own
#: types: it shares nothing with the rest of the package but the base model and the bag writer.
Plain = Union[float, list["Plain"]]

#: Impact of a drawn mechanism [noise units, RMS over channels and trials, beyond what a base refit takes up].
IMPACT_RANGE = (6.0, 18.0)
CALIBRATION_GRID = 14
#: Campaigns drawn at most, until every mechanism can reach its impact (else the best one is kept).
DESIGN_ATTEMPTS = 3
#: A campaign is kept when every mechanism reaches this share of its impact target within its plausible range.
REACHED_SHARE = 0.75


@dataclass(frozen=True)
class TruthCase:
    """A generated dataset: where its data, config and (separate) label are."""

    name: str
    kind: str
    mechanisms: tuple[str, ...]
    data: Path
    config: Path
    label: Path


def base_soil(rng: np.random.Generator) -> Soil:
    """Random base soil in the range of the CMU sand: sinkage 8-22 mm at 15-26 N."""
    k_n = float(np.exp(rng.uniform(math.log(3.5e5), math.log(1.1e6))))
    return Soil(cp.RADIUS_M, cp.WIDTH_M, k_n=k_n, k_t=k_n * float(np.exp(rng.uniform(math.log(0.6), math.log(2.0)))),
                mu=float(rng.uniform(0.5, 0.75)))


# ----------------------------------------------------------------------------- mechanisms

class Shape(TypedDict, total=False):
    """What is drawn of a mechanism besides its magnitude; the keys its applier reads (by mechanism)."""

    path_m: float       # excavation: slip path L over which the dig saturates [m]
    lin: float          # soil wedge: share of the wedge force at h_ref_m from the term linear in sinkage
    lift: float         # soil wedge: upward tilt of the wedge force (wall friction)
    h_ref_m: float      # soil wedge: the campaign's median sinkage [m]
    p: float            # rate strength: exponent p of mu (1 + c (|v_j| / v_ref)^p)
    q: float            # viscous shear: exponent q of eta (|v_j| / v_ref)^q
    dir: Array          # sensor bias (fz, fx, ty) or zero drift (fz, fx): unit direction of the error
    jitter: Array       # sensor bias: relative change of the bias per test day
    mu_share: float     # compaction drift: growth of mu as a share of the moduli's growth
    wet: Array          # moisture days: wetness per test day in [0, 1]
    sign: float         # load crosstalk: +1 or -1
    v_m_s: float        # rate weakening: velocity scale v_w [m/s]
    a0_share: float     # peak shift: a0 as a share of a1 (the magnitude)


#: Soil overrides and an output transform outputs -> outputs (None: the soil alone).
Applied = tuple[dict[str, SoilValue], Callable[[dict[str, Array]], dict[str, Array]] | None]


def _soil_only(fields: dict[str, SoilValue]) -> Applied:
    return fields, None


def _rebound(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"rebound": 1.0 - m})


def _excavation(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"dig_m": m, "dig_path_m": s["path_m"]})


def _wedge(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    h, b = s["h_ref_m"], camp.width_m   # m is the wedge force at the campaign's median sinkage [N]
    return _soil_only({"wedge_lin_n_m2": s["lin"] * m / (b * h), "wedge_quad_n_m3": (1 - s["lin"]) * m / (b * h * h),
                       "wedge_lift": s["lift"]})


def _mobilisation(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"shear_build_m": m})


def _rate(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"rate_c": m, "rate_p": s["p"]})


def _viscous(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"visc_pa": m, "visc_q": s["q"]})


def _bias(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    per_day = (1.0 + s["jitter"])[camp.day]

    def f(o: dict[str, Array]) -> dict[str, Array]:
        return {**o, "fz": o["fz"] + m * s["dir"][0] * per_day, "fx": o["fx"] + m * s["dir"][1] * per_day,
                "ty": o["ty"] + m * s["dir"][2] * per_day * camp.radius_m}
    return {}, f


def _compaction(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    grow = 1.0 + m * camp.rank[None, :]
    return _soil_only({"k_n": soil.k_n * grow, "k_t": soil.k_t * grow, "mu": soil.mu * (1.0 + s["mu_share"] *
                                                                                        m * camp.rank[None, :])})


def _moisture(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"cohesion_pa": m * s["wet"][camp.day][None, :]})


def _crosstalk(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return {}, lambda o: {**o, "fz": o["fz"] + s["sign"] * m * o["fx"]}


def _weakening(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"weak_c": m, "weak_v_m_s": s["v_m_s"]})


def _peak(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    return _soil_only({"peak_a0": s["a0_share"] * m, "peak_a1": m})


def _drift(m: Array, s: Shape, camp: cp.Campaign, soil: Soil) -> Applied:
    rank = camp.rank[None, :]
    return {}, lambda o: {**o, "fz": o["fz"] + m * s["dir"][0] * rank, "fx": o["fx"] + m * s["dir"][1] * rank}


def _unit(rng: np.random.Generator, n: int) -> Array:
    v = rng.normal(size=n)
    return v / np.linalg.norm(v)


#: name -> (shape drawer, magnitude range, applier). The applier maps magnitudes m (S, 1) to soil
#: overrides and an output transform (outputs, m) -> outputs.
STEADY_MECHANISMS: dict[str, tuple[Callable[[np.random.Generator, cp.Campaign, dict[str, float]], Shape],
                                   tuple[float, float], Callable[..., Applied]]] = {
    "soil_rebound": (lambda g, c, t: {}, (0.005, 0.9), _rebound),
    "excavation": (lambda g, c, t: {"path_m": c.radius_m * float(np.exp(g.uniform(math.log(0.2), math.log(1.5))))},
                   (1e-5, 0.6 * cp.RADIUS_M), _excavation),
    "soil_wedge": (lambda g, c, t: {"lin": float(g.uniform(0.3, 0.7)), "lift": float(g.uniform(0.15, 0.4)),
                                    "h_ref_m": t["h_ref_m"]}, (1e-3, 40.0), _wedge),
    "shear_mobilisation": (lambda g, c, t: {}, (1e-5, 2.0 * cp.RADIUS_M), _mobilisation),
    "rate_strength": (lambda g, c, t: {"p": float(g.uniform(0.25, 0.6))}, (1e-3, 0.6), _rate),
    "viscous_shear": (lambda g, c, t: {"q": float(g.uniform(0.4, 0.7) if g.random() < 0.5 else g.uniform(1.4, 2.0))},
                      (1.0, 1e4), _viscous),
    "sensor_bias": (lambda g, c, t: {"dir": _unit(g, 3), "jitter": g.normal(0.0, 0.2, c.days)}, (1e-3, 5.0), _bias),
    "compaction_drift": (lambda g, c, t: {"mu_share": float(g.uniform(0.2, 0.6))}, (1e-3, 1.0), _compaction),
    "moisture_days": (lambda g, c, t: {"wet": g.uniform(0.0, 1.0, c.days)}, (1.0, 8e3), _moisture),
    "load_crosstalk": (lambda g, c, t: {"sign": 1.0 if g.random() < 0.5 else -1.0}, (1e-3, 0.35), _crosstalk),
    "rate_weakening": (lambda g, c, t: {"v_m_s": float(np.exp(g.uniform(math.log(0.01), math.log(0.06))))},
                       (1e-3, 0.6), _weakening),
    "peak_shift": (lambda g, c, t: {"a0_share": float(g.uniform(0.2, 1.0))}, (1e-3, 0.7), _peak),
    "zero_drift": (lambda g, c, t: {"dir": _unit(g, 2)}, (1e-3, 4.0), _drift),
}
assert set(STEADY_MECHANISMS) == {m for m, v in MECHANISMS.items() if STEADY in v.kinds}


# ----------------------------------------------------------------------------- truth and calibration


def outputs(camp: cp.Campaign, soil: Soil, active: dict[str, tuple[Shape, Array]], sets: int = 1
            ) -> dict[str, Array]:
    """True (sinkage z, fx, fz as read, ty) of every trial, (sets, N), with the mechanisms applied.

    ``active`` maps mechanism name -> (shape, magnitude per set (sets,)).
    """
    overrides: dict[str, SoilValue] = {}
    transforms = []
    for name, (shape, m) in active.items():
        fields, f = STEADY_MECHANISMS[name][2](np.asarray(m, dtype=float).reshape(-1, 1), shape, camp, soil)
        overrides.update(fields)
        if f is not None:
            transforms.append(f)
    s = soil.replace(**overrides)
    load = np.broadcast_to(camp.load_n, (sets, len(camp)))
    c = solve_sinkage(s, load, camp.carriage_m_s[None, :], camp.rim_m_s[None, :])
    out = {"z": np.broadcast_to(c.sinkage_m, load.shape), "fx": np.broadcast_to(c.fx_n, load.shape),
           "fz": np.broadcast_to(c.fz_n, load.shape).copy(), "ty": np.broadcast_to(c.ty_nm, load.shape)}
    for f in transforms:
        out = f(out)
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def _sigmas(nz: cp.Noise, with_torque: bool) -> dict[str, Array]:
    out = {"z": np.full(nz.load_n.shape, nz.sinkage_m), "fx": nz.traction_n, "fz": nz.load_n}
    if with_torque:
        out["ty"] = nz.torque_nm
    return out


def _stack(o: dict[str, Array], sig: dict[str, Array]) -> Array:
    return np.concatenate([o[c] / sig[c] for c in sig], axis=-1)


def base_directions(camp: cp.Campaign, soil: Soil, sig: dict[str, Array]) -> Array:
    """Columns of what a refit of the base can take up: log k_n, log k_t, mu, a sinkage zero per day (noise units)."""
    steps = [soil.replace(k_n=soil.k_n * 1.05), soil.replace(k_t=soil.k_t * 1.1), soil.replace(mu=soil.mu + 0.02)]
    ref = _stack(outputs(camp, soil, {}), sig)[0]
    cols = [(_stack(outputs(camp, s, {}), sig)[0] - ref) for s in steps]
    for d in range(camp.days):
        z = {c: np.zeros(len(camp)) for c in sig}
        z["z"] = (camp.day == d).astype(float) * 1e-3
        cols.append(_stack(z, sig))
    return np.stack(cols, axis=1)


def impact(changes: Array, basis: Array) -> Array:
    """RMS of each row of ``changes`` (sets, n) after projecting off the columns of ``basis`` (n, k)."""
    q, _ = np.linalg.qr(basis)
    left = changes - (changes @ q) @ q.T
    return np.sqrt(np.mean(left ** 2, axis=-1))


def calibrate(name: str, shape: Shape, camp: cp.Campaign, soil: Soil, sig: dict[str, Array], basis: Array,
              target: float) -> tuple[float, float]:
    """Magnitude of ``name`` whose impact is ``target``: (magnitude, impact reached)."""
    lo, hi = STEADY_MECHANISMS[name][1]
    grid = np.geomspace(lo, hi, CALIBRATION_GRID)
    ref = _stack(outputs(camp, soil, {}), sig)
    imp = impact(_stack(outputs(camp, soil, {name: (shape, grid)}, sets=grid.size), sig) - ref, basis)
    imp = np.where(np.isfinite(imp), imp, 0.0)
    above = np.flatnonzero(imp >= target)
    if not above.size:
        return float(grid[int(np.argmax(imp))]), float(np.max(imp))
    k = int(above[0])
    if k == 0:
        return float(grid[0]), float(imp[0])
    # log-log interpolation between the bracketing grid points, then one check
    t = (math.log(target) - math.log(max(imp[k - 1], 1e-12))) / (math.log(imp[k]) - math.log(max(imp[k - 1], 1e-12)))
    m = float(math.exp(math.log(grid[k - 1]) + min(max(t, 0.0), 1.0) * (math.log(grid[k]) - math.log(grid[k - 1]))))
    got = float(impact(_stack(outputs(camp, soil, {name: (shape, np.array([m]))}), sig) - ref, basis)[0])
    return m, got


def _plain(v: SoilValue) -> Plain:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def make_steady_case(name: str, seed: int, mechanisms: tuple[str, ...], data_dir: Path, label_dir: Path,
                     noisy: bool = True) -> TruthCase:
    """Write a steady CSV in the CMU columns and a config to ``data_dir``, and the label to ``label_dir``.

    ``noisy=False`` writes exact trial means (sizes are still drawn against the noise).
    """
    unknown = [m for m in mechanisms if m not in STEADY_MECHANISMS]
    if unknown:
        raise ValueError(f"not a steady truth mechanism: {unknown} (known: {sorted(STEADY_MECHANISMS)})")
    rng = np.random.default_rng(seed)
    best: tuple[float, int, cp.Campaign, Soil, cp.Noise, bool, dict[str, tuple[Shape, Array]],
                dict[str, dict[str, Plain]]] | None = None
    for attempt in range(1, DESIGN_ATTEMPTS + 1):
        camp = cp.design(rng)
        soil = base_soil(rng)
        clean = outputs(camp, soil, {})
        nz = cp.noise(rng, camp, clean["fx"][0])
        with_torque = bool(rng.random() < 1.0 / 3.0)
        sig = _sigmas(nz, with_torque)
        basis = base_directions(camp, soil, sig)
        typical = {"h_ref_m": float(np.median(clean["z"]))}
        active: dict[str, tuple[Shape, Array]] = {}
        drawn: dict[str, dict[str, Plain]] = {}
        reached: dict[str, float] = {}   # impact reached / impact target, per mechanism
        for mech in mechanisms:
            shape = STEADY_MECHANISMS[mech][0](rng, camp, typical)
            target = float(rng.uniform(*IMPACT_RANGE))
            m, got = calibrate(mech, shape, camp, soil, sig, basis, target)
            active[mech] = (shape, np.array([m]))
            drawn[mech] = {"magnitude": m, "impact_target": target, "impact": got,
                           **{k: _plain(v) for k, v in shape.items()}}
            reached[mech] = got / target
        worst = min(reached.values(), default=1.0)
        if best is None or worst > best[0]:
            best = (worst, attempt, camp, soil, nz, with_torque, active, drawn)
        if worst >= REACHED_SHARE:
            break  # else: this campaign cannot show a mechanism at a plausible size; draw another
    _, attempt, camp, soil, nz, with_torque, active, drawn = best
    truth = {k: v[0] for k, v in outputs(camp, soil, active).items()}
    measured = cp.measure(camp, nz, truth, noisy)
    if not with_torque:
        measured = {k: v for k, v in measured.items() if not k.startswith("torque")}
    keep = rng.random(len(camp)) > 0.04
    data_dir.mkdir(parents=True, exist_ok=True)
    label_dir.mkdir(parents=True, exist_ok=True)
    path = data_dir / f"{name}.csv"
    rows = cp.write_table(path, camp, measured, keep, with_torque)
    config = data_dir / f"{name}.yaml"
    config.write_text(cp.config_text(*cp.spoke_guess(float(soil.k_n), float(soil.mu), rng)))
    label = label_dir / f"{name}.json"
    label.write_text(json.dumps({
        "case": name, "kind": "steady", "seed": seed, "mechanisms": list(mechanisms), "parameters": drawn,
        "soil": {k: _plain(v) for k, v in soil.fields().items()}, "rows": rows, "torque_measured": with_torque,
        "noisy": noisy,
        "sinkage_zero_per_day_m": nz.day_sinkage_zero_m.tolist(), "design_attempts": attempt, "dates": list(camp.dates),
        "truth": {k: v[keep].tolist() for k, v in truth.items()}}, indent=1))
    return TruthCase(name, "steady", tuple(mechanisms), path, config, label)
