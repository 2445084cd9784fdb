"""Rows to fit (steady rolling, load-deflection curves, ratio curves) in the thesis' conventions.

A :class:`FitData` holds the rows (slip s = 1 - U/(R omega), -inf for a locked
wheel) with the measured quantities and their spreads, the measurement frame of
each steady row and the kind of nuisance kinematics of each group (thesis
section 3.3): a sinkage offset per group where the sinkage zero is only assumed
(CMU), or the unknown deflection of each condition where only ratios are known
(Brixius).

Steady rows with load and sinkage are fitted in one of the two frames of
:mod:`..ident.frames`: the **load frame** (load imposed: the model predicts
sinkage and net pull) or the **sinkage frame** (sinkage imposed: it predicts
load and net pull), chosen from how the data vary unless given. The sources
that produce the rows are in :mod:`.sources`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import TireTerrainError
from ..data.errors import DataError
from ..data.package import PRESSING_TRIALS

Array = NDArray[np.float64]

STIFFNESSES = ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")
MODEL_NAMES = STIFFNESSES + ("mu",)
#: Quantities a row can carry, with their units.
QUANTITIES: dict[str, str] = {"load": "N", "net_pull": "N", "gross_thrust": "N", "gtr": "1", "npr": "1",
                              "press_load": "N", "sinkage": "m"}
#: Measurement spread assumed where the data give none (or less) [unit of the quantity].
SIGMA_FLOOR: dict[str, float] = {"load": 0.5, "net_pull": 0.5, "gross_thrust": 0.5, "gtr": 0.01, "npr": 0.01,
                                 "press_load": 0.5, "sinkage": 5e-4}
#: Relative spread floor of load-deflection samples (model error dominates there).
PRESS_SIGMA_REL = 0.02
#: Test-bed compliance of the CMU rig (data README): measured sinkage includes 1.52e-5 m/N x load.
CMU_COMPLIANCE_M_PER_N = 1.52e-5
#: Pressing trials of the smooth wheel used by 'cmu-pressing' (those with a repo z offset).
CMU_PRESSING_TRIALS = PRESSING_TRIALS
PRESS_BINS = 25
BRIXIUS_BN = (20.0, 30.0, 45.0, 60.0)
BRIXIUS_SLIPS = tuple(np.round(np.linspace(0.02, 0.4, 10), 4))
#: Starting values when no base config is given: config/rover_sand.yaml (CMU) and
#: config/tractor_rear_loam.yaml (Brixius curves, user load-deflection files).
ROVER_SAND = {"radius_m": 0.058, "spokes": 360, "k_f_par": 3.7e3, "k_f_perp": 3.7e3, "mu": 0.55}
TRACTOR_LOAM = {"radius_m": 0.88, "spokes": 360, "k_w_par": 5.0e5, "k_w_perp": 1.0e6, "k_f_par": 8.0e5,
                "k_f_perp": 1.5e6, "mu": 0.65}
MAX_OFFSET_M = 0.02
MIN_DEFLECTION_R = 0.002
MAX_DEFLECTION_R = 0.95
MAX_NUISANCE_DEFLECTION_R = 0.3
_PARTNER = {"k_w_par": "k_f_par", "k_f_par": "k_w_par", "k_w_perp": "k_f_perp", "k_f_perp": "k_w_perp"}


class FitError(TireTerrainError, ValueError):
    """A fit cannot be set up as asked (variant, free parameters, hold-out); the message says why."""


# ----------------------------------------------------------------------------- data


@dataclass(frozen=True, eq=False)
class FitData:
    """Rows to fit, in thesis conventions, one per operating point or curve sample.

    Attributes:
        name: data specification ('cmu', 'brixius:bias', a path, ...).
        source: where the rows came from.
        kind: 'steady' (rolling) or 'press' (vertical loading) per row.
        frame: per row 'load' (load imposed, sinkage predicted), 'sinkage' (sinkage imposed, load
            predicted), 'ratio' (GTR / NPR at a nuisance deflection) or 'press'.
        slip: thesis slip s = 1 - U/(R omega), -inf locked; nan for press rows.
        slip_data: slip as the source gives it (CMU convention); nan for press rows.
        deflection_m: measured deflection or sinkage [m]; nan where unknown.
        group: label per row (test day, Bn condition, pressing trial).
        covariate: per-row condition value (Bn), nan if none.
        observed: quantity -> measured values, nan where not measured.
        sigma: quantity -> measurement spread used as residual scale.
        nuisance: group -> 'offset' (sinkage zero), 'deflection' (unknown) or 'none'.
        load_n: measured load per row, the load frame's input (nan where none).
        radius_m: wheel radius the data belong to, or None if scale-free.
        base: starting parameter values for this kind of data.
        covariate_name: what ``covariate`` is ('Bn').
        group_name: what the groups are ('test_date', 'Bn', 'trial', a CSV column), for reports.
        notes: conversions applied, for the report.
    """

    name: str
    source: str
    kind: np.ndarray
    frame: np.ndarray
    slip: Array
    slip_data: Array
    deflection_m: Array
    group: np.ndarray
    covariate: Array
    observed: Mapping[str, Array]
    sigma: Mapping[str, Array]
    nuisance: Mapping[str, str]
    radius_m: float | None
    load_n: Array
    base: Mapping[str, object] = field(default_factory=dict)
    covariate_name: str = ""
    group_name: str = "group"
    notes: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    @property
    def groups(self) -> list[str]:
        """Group labels in order of first appearance."""
        return list(dict.fromkeys(str(g) for g in self.group))

    @property
    def n_values(self) -> int:
        """Number of measured values (residuals) over all quantities."""
        return int(sum(np.isfinite(v).sum() for v in self.observed.values()))

    def subset(self, mask: ArrayLike) -> "FitData":
        """The rows selected by a boolean mask or an index array."""
        sel = np.asarray(mask)
        groups = set(str(g) for g in self.group[sel])
        return replace(self, kind=self.kind[sel], frame=self.frame[sel], load_n=self.load_n[sel],
                       slip=self.slip[sel], slip_data=self.slip_data[sel],
                       deflection_m=self.deflection_m[sel], group=self.group[sel], covariate=self.covariate[sel],
                       observed={q: v[sel] for q, v in self.observed.items()},
                       sigma={q: v[sel] for q, v in self.sigma.items()},
                       nuisance={g: k for g, k in self.nuisance.items() if g in groups})


def finite_column(name: str, values: ArrayLike, rows: int, source: str) -> Array:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (rows,):
        raise DataError(f"has shape {arr.shape}, expected ({rows},)", path=source, column=name)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise DataError(f"not a finite number (row {int(bad[0])}; {bad.size} such rows)", path=source,
                        column=name, value=float(arr[bad[0]]))
    return arr


def concat(parts: Sequence[FitData]) -> FitData:
    """One FitData from several sources; clashing group names are prefixed with the source."""
    if len(parts) == 1:
        return parts[0]
    seen: set[str] = set()
    renamed = []
    for part in parts:
        clash = seen & set(part.groups)
        if clash:
            part = replace(part, group=np.array([f"{part.name}/{g}" for g in part.group]),
                           nuisance={f"{part.name}/{g}": k for g, k in part.nuisance.items()})
        seen |= set(part.groups)
        renamed.append(part)
    radii = {p.radius_m for p in renamed if p.radius_m is not None}
    if len(radii) > 1:
        raise DataError(f"sources belong to different wheel radii {sorted(radii)} m", argument="data")
    quantities = list(dict.fromkeys(q for p in renamed for q in p.observed))

    def column(p: FitData, table: Mapping[str, Array], q: str) -> Array:
        return table[q] if q in table else np.full(len(p), np.nan)

    cat = np.concatenate
    return FitData(
        name="+".join(dict.fromkeys(p.name for p in renamed)),
        source="; ".join(dict.fromkeys(p.source for p in renamed)),
        kind=cat([p.kind for p in renamed]), frame=cat([p.frame for p in renamed]),
        load_n=cat([p.load_n for p in renamed]), slip=cat([p.slip for p in renamed]),
        slip_data=cat([p.slip_data for p in renamed]), deflection_m=cat([p.deflection_m for p in renamed]),
        group=cat([p.group for p in renamed]), covariate=cat([p.covariate for p in renamed]),
        observed={q: cat([column(p, p.observed, q) for p in renamed]) for q in quantities},
        sigma={q: cat([column(p, p.sigma, q) for p in renamed]) for q in quantities},
        nuisance={g: k for p in renamed for g, k in p.nuisance.items()},
        radius_m=radii.pop() if radii else None, base=renamed[0].base,
        covariate_name=next((p.covariate_name for p in renamed if p.covariate_name), ""),
        group_name="/".join(dict.fromkeys(p.group_name for p in renamed)),
        notes=tuple(n for p in renamed for n in p.notes))
