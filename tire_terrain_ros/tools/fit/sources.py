"""Fit rows from data sources: steady tables (in a measurement frame), load-deflection curves, ratio curves.

:func:`load_fit_data` resolves a DATA specification ('cmu', 'cmu-pressing',
'brixius:bias', a CSV path, several joined with '+'); :func:`from_steady_table`
and :func:`from_load_deflection_table` turn tables into :class:`.data.FitData`.
"""
from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..data import brixius, cmu
from ..data.errors import DataError
from ..data.tables import (LoadDeflectionTable, SteadyTable, is_steady_csv, read_csv_rows, read_load_deflection_csv,
                           read_steady_csv)
from ..ident.frames import FRAMES, choose_frame, slip_index, thesis_slip
from ..ident.noise import condition_labels, noise_level
from .data import (BRIXIUS_BN, BRIXIUS_SLIPS, CMU_COMPLIANCE_M_PER_N, CMU_PRESSING_TRIALS, PRESS_BINS,
                   PRESS_SIGMA_REL, QUANTITIES, ROVER_SAND, SIGMA_FLOOR, TRACTOR_LOAM, FitData, concat, finite_column)

Array = NDArray[np.float64]
#: What :func:`load_fit_data` resolves: a spec string ('cmu', 'brixius:bias', a CSV path, ...), a table or fit rows.
DataSpec = str | FitData | SteadyTable | LoadDeflectionTable
#: A keyword option passed on to :func:`from_steady_table` / :func:`from_load_deflection_table`.
TableOption = str | float | bool | Mapping[str, object] | Mapping[str, float] | None


def from_steady_table(table: SteadyTable, *, name: str | None = None, nuisance: str = "auto",
                      slip_convention: str = "cmu", sigma_floor: Mapping[str, float] | None = None,
                      compliance_m_per_n: float = 0.0, radius_m: float | None = None,
                      base: Mapping[str, object] | None = None, frame: str = "auto") -> FitData:
    """Fit rows from a steady-state table.

    Where the table has a deflection or sinkage, the rows are fitted in a frame:
    'load' (the load is the input; sinkage and net pull are measured) or 'sinkage'
    (the sinkage is the input; load and net pull are measured); 'auto' takes the one
    whose input varies less (:func:`..ident.frames.choose_frame`). Without a
    deflection the ratios GTR and NPR are fitted (scale-free, Brixius). Spreads: the
    ``load_std_n`` / ``tractive_force_std_n`` / ``sinkage_std_m`` columns, floored.

    Args:
        table: the measurements.
        name: label of the data.
        nuisance: 'auto' (sinkage -> offset per group; no deflection -> deflection per
            group; deflection_m -> none), 'offset', 'deflection' or 'none'.
        slip_convention: 'cmu' (braking (rim - carriage)/carriage, -1 locked) or 'thesis'.
        sigma_floor: smallest spread per quantity (defaults :data:`SIGMA_FLOOR`).
        compliance_m_per_n: rig compliance subtracted from sinkage (x load).
        radius_m: wheel radius of the data (default ``table.meta['wheel_radius_m']``).
        base: starting values for the parameters.
        frame: 'auto', 'load' or 'sinkage'.

    Raises:
        DataError: missing column, NaN, implausible units, unknown convention or frame.
    """
    if frame not in ("auto",) + FRAMES:
        raise DataError("use auto, load or sinkage", argument="frame", value=frame)
    floor = {**SIGMA_FLOOR, **dict(sigma_floor or {})}
    src = table.source
    n = len(table)
    if n == 0:
        raise DataError("no rows", path=src)
    slip_data = finite_column("slip_ratio", table.slip_ratio, n, src)
    if slip_convention == "cmu":
        bad = np.flatnonzero((slip_data < -1.0) | (slip_data >= 1.0))
        if bad.size:
            raise DataError("slip ratio outside [-1, 1): not a slip ratio (percent?)", path=src,
                            column="slip_ratio", value=float(slip_data[bad[0]]))
        slip = thesis_slip(slip_data)
    elif slip_convention == "thesis":
        bad = np.flatnonzero(slip_data >= 1.0)
        if bad.size:
            raise DataError("thesis slip must be < 1", path=src, column="slip_ratio", value=float(slip_data[bad[0]]))
        slip = slip_data.copy()
    else:
        raise DataError("use 'cmu' or 'thesis'", argument="slip_convention", value=slip_convention)
    radius = radius_m if radius_m is not None else table.meta.get("wheel_radius_m")
    groups = np.asarray(table.group, dtype=str)
    observed: dict[str, Array] = {}
    sigma: dict[str, Array] = {}
    deflection = np.full(n, np.nan)
    load = np.full(n, np.nan)
    frames = np.full(n, "ratio")
    measured = table.deflection_m if table.deflection_m is not None else table.sinkage_m
    column = "deflection_m" if table.deflection_m is not None else "sinkage_m"
    notes: list[str] = []
    if measured is not None:
        load = finite_column("load_n", table.load_n, n, src)
        bad = np.flatnonzero(load <= 0.0)
        if bad.size:
            raise DataError("load must be > 0", path=src, column="load_n", value=float(load[bad[0]]))
        deflection = finite_column(column, measured, n, src) - compliance_m_per_n * load
        if radius is not None and np.max(deflection) >= radius:
            raise DataError(f"{column} {np.max(deflection):g} m is not below the wheel radius {radius:g} m "
                            "(millimetres given as metres?)", path=src, column=column, value=float(np.max(deflection)))
        if compliance_m_per_n:
            notes.append(f"{column} corrected for rig compliance {compliance_m_per_n:g} m/N x load")
        chosen, why = (frame, f"{frame} frame (given)") if frame != "auto" else choose_frame(load, deflection)
        notes.append(f"steady rows in the {chosen} frame: {why}")
        frames = np.full(n, chosen)
        speed = table.extra.get("rim_speed_m_s")
        cond = condition_labels(slip_index(slip), speed, deflection if chosen == "sinkage" else None)
        pull = finite_column("tractive_force_n", table.tractive_force_n, n, src)
        measured_q = {"sinkage": (deflection, "sinkage_std_m")} if chosen == "load" else {"load": (load, "load_std_n")}
        measured_q["net_pull"] = (pull, "tractive_force_std_n")
        for q, (values, std) in measured_q.items():
            covariate = np.log(load) if chosen == "load" else None
            spread = noise_level(values, cond, table.extra.get(std), floor[q], covariate=covariate)
            observed[q] = values
            sigma[q] = np.full(n, spread.sd)
            notes.append(f"noise of {q}: {spread.sd:.3g} {QUANTITIES[q]} ({spread.source}"
                         + (f", {spread.dof} dof)" if spread.dof else ")"))
        if table.gross_thrust_ratio is not None:
            observed["gross_thrust"] = finite_column("gross_thrust_ratio", table.gross_thrust_ratio, n, src) * load
            sigma["gross_thrust"] = np.full(n, floor["gross_thrust"])
    else:
        for key, col in (("gtr", "gross_thrust_ratio"), ("npr", "net_pull_ratio")):
            values = getattr(table, col)
            if values is not None:
                observed[key] = finite_column(col, values, n, src)
                big = np.flatnonzero(np.abs(observed[key]) > 5.0)
                if big.size:
                    raise DataError("|ratio| > 5: a force in N given as a ratio to the load?", path=src,
                                    column=col, value=float(observed[key][big[0]]))
                sigma[key] = np.full(n, floor[key])
        if not observed:
            raise DataError("a table without sinkage_m or deflection_m needs gross_thrust_ratio or net_pull_ratio "
                            f"(columns present: {', '.join(table.column_names())})", path=src,
                            column="gross_thrust_ratio")
    kind = _nuisance_kind(nuisance, measured is not None, table.deflection_m is not None)
    covariate = np.asarray(table.extra.get("mobility_number", np.full(n, np.nan)), dtype=float)
    return FitData(name=name or src, source=src, kind=np.full(n, "steady"), frame=frames, load_n=load,
                   slip=slip, slip_data=slip_data,
                   deflection_m=deflection, group=groups, covariate=covariate, observed=observed, sigma=sigma,
                   nuisance={g: kind for g in dict.fromkeys(groups)}, radius_m=radius,
                   base=dict(base or {}), covariate_name="Bn" if "mobility_number" in table.extra else "",
                   group_name=("Bn" if "mobility_number" in table.extra
                               else str(table.meta.get("group_column") or "group")),
                   notes=tuple(notes))


def _nuisance_kind(nuisance: str, has_depth: bool, is_deflection: bool) -> str:
    if nuisance == "auto":
        return "none" if is_deflection else ("offset" if has_depth else "deflection")
    if nuisance not in ("offset", "deflection", "none"):
        raise DataError("use auto, offset, deflection or none", argument="nuisance", value=nuisance)
    if nuisance in ("offset", "none") and not has_depth:
        raise DataError(f"nuisance '{nuisance}' needs a measured deflection or sinkage; the data have none",
                        argument="nuisance", value=nuisance)
    return nuisance


def from_load_deflection_table(table: LoadDeflectionTable, *, name: str | None = None, offset: bool = False,
                               bins: int | None = None, compliance_m_per_n: float = 0.0,
                               radius_m: float | None = None, base: Mapping[str, object] | None = None,
                               sigma_floor: Mapping[str, float] | None = None) -> FitData:
    """Fit rows from a load-deflection curve (residual: load at the measured deflection).

    Rows with load <= 0 (and, without an offset, deflection <= 0) are left out: the
    model cannot represent them. Spread: max(floor, 2 % of the load), or the spread
    within a bin when ``bins`` is set.

    Args:
        table: the curve(s); each group is one curve.
        name: label of the data.
        offset: fit a deflection-zero offset per group (assumed zero).
        bins: average each curve in this many equal deflection bins (None: all rows).
        compliance_m_per_n: rig compliance subtracted from the deflection (x load).
        radius_m: wheel radius the curve belongs to (None: from the base config).
        base: starting values for the parameters.
        sigma_floor: smallest spread per quantity.

    Raises:
        DataError: NaN, negative or non-positive values, too few rows.
    """
    floor = {**SIGMA_FLOOR, **dict(sigma_floor or {})}["press_load"]
    src = table.source
    n = len(table)
    defl = finite_column("deflection_m", table.deflection_m, n, src)
    load = finite_column("load_n", table.load_n, n, src)
    defl = defl - compliance_m_per_n * load
    groups = np.asarray(table.group, dtype=str)
    spread = np.maximum(floor, PRESS_SIGMA_REL * np.abs(load))
    if bins:
        rows = [_bin_curve(defl[groups == g], load[groups == g], bins, floor, g) for g in dict.fromkeys(groups)]
        defl = np.concatenate([r[0] for r in rows])
        load = np.concatenate([r[1] for r in rows])
        spread = np.concatenate([r[2] for r in rows])
        groups = np.concatenate([r[3] for r in rows])
    keep = (load > 0.0) & ((defl > 0.0) | offset)
    defl, load, spread, groups = defl[keep], load[keep], spread[keep], groups[keep]
    if not np.any(defl > 0.0):
        raise DataError("no sample with positive deflection and load", path=src, column="deflection_m")
    m = load.shape[0]
    notes = [f"press rows: load > 0{'' if offset else ' and deflection > 0'} only; "
             f"spread max({floor:g} N, {PRESS_SIGMA_REL:.0%} of load)"]
    if compliance_m_per_n:
        notes.append(f"press deflection corrected for rig compliance {compliance_m_per_n:g} m/N x load")
    if bins:
        notes.append(f"press curves averaged in {bins} deflection bins per trial")
    nan = np.full(m, np.nan)
    return FitData(name=name or src, source=src, kind=np.full(m, "press"), frame=np.full(m, "press"),
                   load_n=load.copy(), slip=nan, slip_data=nan.copy(),
                   deflection_m=defl, group=groups, covariate=nan.copy(), observed={"press_load": load},
                   sigma={"press_load": spread},
                   nuisance={g: ("offset" if offset else "none") for g in dict.fromkeys(groups)},
                   radius_m=radius_m, base=dict(base or {}), group_name="trial", notes=tuple(notes))


def _bin_curve(defl: Array, load: Array, bins: int, floor: float, group: str) -> tuple[Array, ...]:
    edges = np.linspace(defl.min(), defl.max(), bins + 1)
    index = np.clip(np.searchsorted(edges, defl, side="right") - 1, 0, bins - 1)
    d, w, s = [], [], []
    for k in range(bins):
        sel = index == k
        if sel.sum() >= 2:
            d.append(defl[sel].mean())
            w.append(load[sel].mean())
            s.append(max(floor, PRESS_SIGMA_REL * abs(load[sel].mean()), float(load[sel].std(ddof=1))))
    return np.array(d), np.array(w), np.array(s), np.full(len(d), group)


def load_fit_data(spec: DataSpec | Sequence[DataSpec], *, frame: str = "auto", group_column: str | None = None,
                  **options: TableOption) -> FitData:
    """Resolve a data specification to fit rows.

    Specs: 'cmu' (CMU smooth wheel, steady trials at slip angle 0, sinkage offset per
    test day), 'cmu:trial' (the same, one offset per trial), 'cmu-pressing' (its three
    large-box pressing tests, offset per trial), 'brixius:bias' / 'brixius:radial'
    (optionally ':20,30,45' for the Bn values; deflection per Bn), a CSV path (a
    steady table in the CMU columns when it has ``slip_ratio`` or
    ``tractive_force_N``, else a load-deflection curve), or several joined with '+'.
    Tables are converted with :func:`from_steady_table` / :func:`from_load_deflection_table`
    (``options`` are passed on).

    Args:
        spec: the data.
        frame: frame of steady rows with load and sinkage: 'auto', 'load' or 'sinkage'.
        group_column: column of a steady CSV whose values are the groups (sinkage offset
            per group, ``--fold-by group``); default test_date, trial_num or trial_id.

    Raises:
        DataError: unknown spec, unreadable or invalid data, a missing required column.
    """
    if isinstance(spec, FitData):
        return spec
    if isinstance(spec, SteadyTable):
        return from_steady_table(spec, frame=frame, **options)
    if isinstance(spec, LoadDeflectionTable):
        return from_load_deflection_table(spec, **options)
    if isinstance(spec, (list, tuple)):
        return concat([load_fit_data(s, frame=frame, group_column=group_column, **options) for s in spec])
    text = str(spec)
    if "+" in text and not Path(text).exists():
        return concat([load_fit_data(s, frame=frame, group_column=group_column) for s in text.split("+")])
    if text in ("cmu", "cmu:trial"):
        table = cmu.load_cmu_steady(slip_angle_deg=0.0)
        if text == "cmu:trial":
            table = replace(table, group=table["trial_id"])
        return from_steady_table(table, name=text, compliance_m_per_n=CMU_COMPLIANCE_M_PER_N, base=ROVER_SAND,
                                 frame=frame)
    if text == "cmu-pressing":
        parts = [cmu.load_cmu_pressing(t) for t in CMU_PRESSING_TRIALS]
        tables = [from_load_deflection_table(t, name="cmu-pressing", offset=True, bins=PRESS_BINS,
                                             compliance_m_per_n=CMU_COMPLIANCE_M_PER_N,
                                             radius_m=cmu.CMU_WHEEL_RADIUS_M, base=ROVER_SAND) for t in parts]
        data = concat(tables)
        return replace(data, name="cmu-pressing", notes=tuple(dict.fromkeys(data.notes)))
    match = re.fullmatch(r"brixius:(bias|radial)(?::([0-9.,\s]+))?", text)
    if match:
        coeffs = brixius.BIAS_PLY if match.group(1) == "bias" else brixius.RADIAL
        bn = BRIXIUS_BN if match.group(2) is None else tuple(float(v) for v in match.group(2).split(",") if v)
        table = brixius.brixius_dataset(bn, BRIXIUS_SLIPS, coeffs)
        return from_steady_table(table, name=text, base=TRACTOR_LOAM)
    path = Path(text)
    if path.suffix.lower() == ".csv" or path.exists():
        if path.is_file() and is_steady_csv(path):
            return from_steady_table(read_steady_csv(path, group_column), name=text, base=TRACTOR_LOAM, frame=frame,
                                     **options)
        if group_column is not None:
            raise DataError("--group-column applies to steady tables; this CSV is a load-deflection curve",
                            path=path, argument="group_column", value=group_column)
        return from_load_deflection_table(_read_curve_csv(path), name=text, base=TRACTOR_LOAM, **options)
    raise DataError("unknown data: use cmu, cmu-pressing, brixius:bias, brixius:radial or a CSV path "
                    "(join several with '+')", argument="data", value=text)


def _read_curve_csv(path: Path) -> LoadDeflectionTable:
    """A load-deflection CSV whose columns are deflection/sinkage and load, units in the name."""
    header = read_csv_rows(path).header
    pick = {}
    for key, pattern in (("deflection", r"(deflection|sinkage)(_(m|mm|in))?"), ("load", r"load(_(n|kn|lbf))?")):
        hits = [c for c in header if re.fullmatch(pattern, c, flags=re.IGNORECASE)]
        pick[key] = hits[0] if hits else f"{key}_{'m' if key == 'deflection' else 'n'}"
    return read_load_deflection_csv(path, deflection_column=pick["deflection"], load_column=pick["load"])


