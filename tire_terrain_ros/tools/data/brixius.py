"""Brixius traction equations: reference curves for pneumatic tyres on soil.

Source: Brixius, W. W. (1987), "Traction prediction equations for bias ply
tires", ASAE Paper No. 87-1622, St. Joseph, MI; adopted in ASAE/ASABE D497
("Agricultural Machinery Management Data", tractive performance section).
With cone index CI, unloaded section width b, unloaded diameter d, load W,
deflection δ and section height h, the mobility number is

    Bn = (CI b d / W) (1 + 5 δ/h) / (1 + 3 b/d)

and with slip s (travel reduction, 0 <= s < 1), in the thesis' notation,

    GTR = c1 (1 - exp(-c2 Bn)) (1 - exp(-c3 s)) + c4     gross traction ratio
    MRR = c4 + c5/Bn + c6 s/sqrt(Bn)                     motion resistance ratio
    NTR = GTR - MRR                                      net traction ratio (thesis: NPR)

Coefficients, and what was checked. The ASABE D497 text itself could not be
consulted. Bias ply (c1..c6 = 0.88, 0.1, 7.5, 0.04, 1.0, 0.5) agrees with
every secondary source found: the John Deere tyre routine of the FEDEM solver
(SAP-archive/fedem-solvers, src/vpmSolver/JDTire/JD_dostire.f, "ICONST = 1 -
BIAS TIRE CONSTRUCTION") and other public tractor-performance code. Radial
ply (0.88, 0.1, 9.5, 0.0325, 0.9, 0.5) is taken from that same FEDEM routine
("ICONST = 2 - RADIAL TIRE CONSTRUCTION": GTR = 0.88 (1 - e^{-0.1 Bn})
(1 - e^{-9.5 s}) + 0.0325, MRR = 0.9/Bn + 0.0325 + 0.5 s/sqrt(Bn)); it is
the only source found for them, so they are not verified against D497. Note
c5 = 0.9, not 1.0, in that source.

GTR, MRR and NTR are ratios to the load W, so they serve as measurements of
gross thrust / load and net pull / load for any wheel size.
"""
from __future__ import annotations

from dataclasses import dataclass
import numpy as np
from numpy.typing import ArrayLike

from .errors import DataError
from .containers import SteadyTable

Number = float | np.ndarray


@dataclass(frozen=True)
class BrixiusCoefficients:
    """Constants c1..c6 of the Brixius equations (thesis notation).

    Attributes:
        name: tyre construction.
        c1: amplitude of the gross traction ratio.
        c2: rate in Bn of the gross traction ratio.
        c3: rate in slip of the gross traction ratio.
        c4: offset shared by gross traction and motion resistance.
        c5: coefficient of 1/Bn in the motion resistance.
        c6: coefficient of s/sqrt(Bn) in the motion resistance.
        source: where the values come from.
    """

    name: str
    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    c6: float
    source: str


BIAS_PLY = BrixiusCoefficients(
    "bias ply", 0.88, 0.1, 7.5, 0.04, 1.0, 0.5,
    source="Brixius (1987) ASAE Paper 87-1622, ASABE D497; "
    "as in fedem-solvers src/vpmSolver/JDTire/JD_dostire.f (ICONST=1)",
)
RADIAL = BrixiusCoefficients(
    "radial ply", 0.88, 0.1, 9.5, 0.0325, 0.9, 0.5,
    source="fedem-solvers src/vpmSolver/JDTire/JD_dostire.f (ICONST=2); "
    "not verified against ASABE D497",
)


def _out(x: np.ndarray) -> Number:
    """Plain float for 0-d results, the array otherwise."""
    return float(x) if x.ndim == 0 else x


def _array(name: str, values: ArrayLike) -> np.ndarray:
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise DataError("not numeric", argument=name, value=values) from None


def _reject(name: str, arr: np.ndarray, bad: np.ndarray, reason: str) -> None:
    """Raise DataError for the first element flagged in ``bad``."""
    if np.any(bad):
        k = int(np.flatnonzero(bad.ravel())[0])
        index = tuple(int(i) for i in np.unravel_index(k, arr.shape))
        where = f" (index {index[0] if len(index) == 1 else index})" if arr.ndim else ""
        raise DataError(reason + where, argument=name, value=float(arr.ravel()[k]))


def _positive(name: str, values: ArrayLike) -> np.ndarray:
    arr = _array(name, values)
    _reject(name, arr, ~(np.isfinite(arr) & (arr > 0.0)), "must be finite and > 0")
    return arr


def _bn(bn: ArrayLike) -> np.ndarray:
    return _positive("bn", bn)


def _slip(slip: ArrayLike) -> np.ndarray:
    arr = _array("slip", slip)
    _reject("slip", arr, ~(np.isfinite(arr) & (arr >= 0.0) & (arr < 1.0)), "must lie in [0, 1)")
    return arr


def mobility_number(
    cone_index_pa: ArrayLike,
    width_m: ArrayLike,
    diameter_m: ArrayLike,
    load_n: ArrayLike,
    deflection_m: ArrayLike,
    section_height_m: ArrayLike,
) -> Number:
    """Brixius mobility number Bn [-] (numpy broadcasting).

    CI b d / W is [Pa m m / N] = [-]; any consistent set works (kPa, m, kN
    as in D497), but mixing Pa with kN is off by 1000.

    Args:
        cone_index_pa: soil cone index CI [Pa].
        width_m: unloaded tyre section width b [m].
        diameter_m: unloaded overall tyre diameter d [m].
        load_n: dynamic vertical load W [N].
        deflection_m: tyre deflection δ under the load [m] (>= 0).
        section_height_m: tyre section height h [m].

    Raises:
        DataError: a non-positive or non-finite input, or δ < 0.
    """
    ci = _positive("cone_index_pa", cone_index_pa)
    b = _positive("width_m", width_m)
    d = _positive("diameter_m", diameter_m)
    w = _positive("load_n", load_n)
    h = _positive("section_height_m", section_height_m)
    delta = _array("deflection_m", deflection_m)
    _reject("deflection_m", delta, ~(np.isfinite(delta) & (delta >= 0.0)), "must be finite and >= 0")
    return _out(ci * b * d / w * (1.0 + 5.0 * delta / h) / (1.0 + 3.0 * b / d))


def gross_traction_ratio(bn: ArrayLike, slip: ArrayLike, coeffs: BrixiusCoefficients = BIAS_PLY) -> Number:
    """Gross traction ratio GT/W = c1 (1 - e^{-c2 Bn})(1 - e^{-c3 s}) + c4.

    Raises:
        DataError: Bn not finite and > 0, or slip outside [0, 1).
    """
    b, s = _bn(bn), _slip(slip)
    c = coeffs
    return _out(c.c1 * (1.0 - np.exp(-c.c2 * b)) * (1.0 - np.exp(-c.c3 * s)) + c.c4)


def motion_resistance_ratio(bn: ArrayLike, slip: ArrayLike, coeffs: BrixiusCoefficients = BIAS_PLY) -> Number:
    """Motion resistance ratio MR/W = c4 + c5/Bn + c6 s/sqrt(Bn).

    Raises:
        DataError: Bn not finite and > 0, or slip outside [0, 1).
    """
    b, s = _bn(bn), _slip(slip)
    c = coeffs
    return _out(c.c4 + c.c5 / b + c.c6 * s / np.sqrt(b))


def net_traction_ratio(bn: ArrayLike, slip: ArrayLike, coeffs: BrixiusCoefficients = BIAS_PLY) -> Number:
    """Net traction (pull) ratio NT/W = GTR - MRR.

    Raises:
        DataError: Bn not finite and > 0, or slip outside [0, 1).
    """
    gtr = np.asarray(gross_traction_ratio(bn, slip, coeffs))
    mrr = np.asarray(motion_resistance_ratio(bn, slip, coeffs))
    return _out(gtr - mrr)


def brixius_dataset(
    bn_values: ArrayLike,
    slips: ArrayLike,
    coeffs: BrixiusCoefficients = BIAS_PLY,
    load_n: float = 1.0,
) -> SteadyTable:
    """Synthetic steady-state "measurements" on the grid Bn x slip.

    One row per (Bn, slip), Bn-major, grouped by Bn. ``gross_thrust_ratio``
    is GTR and ``net_pull_ratio`` NTR; ``tractive_force_n`` = NTR * load_n
    (net pull). ``extra['mobility_number']`` and
    ``extra['motion_resistance_ratio']`` hold Bn and MRR. Sinkage is unknown.

    Args:
        bn_values: mobility numbers (1-D, each finite and > 0).
        slips: slip ratios (1-D, each in [0, 1)).
        coeffs: BIAS_PLY or RADIAL (or own constants).
        load_n: vertical load assigned to every row [N].

    Raises:
        DataError: invalid Bn, slip or load, or inputs that are not 1-D.
    """
    bn = _bn(bn_values)
    s = _slip(slips)
    for name, arr in (("bn_values", bn), ("slips", s)):
        if arr.ndim != 1 or arr.size == 0:
            raise DataError(f"must be a non-empty 1-D sequence, got shape {arr.shape}", argument=name)
    load = float(_positive("load_n", load_n))
    bn_grid, s_grid = (g.ravel() for g in np.meshgrid(bn, s, indexing="ij"))
    gtr = np.asarray(gross_traction_ratio(bn_grid, s_grid, coeffs))
    mrr = np.asarray(motion_resistance_ratio(bn_grid, s_grid, coeffs))
    ntr = gtr - mrr
    return SteadyTable(
        slip_ratio=s_grid,
        load_n=np.full(s_grid.shape, load),
        tractive_force_n=ntr * load,
        group=np.array([f"Bn={v:g}" for v in bn_grid]),
        source=f"Brixius equations, {coeffs.name} ({coeffs.source})",
        gross_thrust_ratio=gtr,
        net_pull_ratio=ntr,
        extra={"mobility_number": bn_grid, "motion_resistance_ratio": mrr},
        units={"mobility_number": "1", "motion_resistance_ratio": "1"},
        meta={"coefficients": coeffs},
    )
