"""DATA of ``tire-terrain diagnose``: steady tables, the CMU trials, MCAP bags (:mod:`.bagdata`).

Sources: a steady CSV in the CMU column names (``slip_ratio`` as the bounded
index (rim - carriage)/max(rim, carriage), ``load_N``, ``tractive_force_N``,
``sinkage_m`` or ``sinkage_mm``; optional ``torque_y_Nm``, ``rim_speed_m_s``,
``carriage_speed_m_s``, ``*_std_*``, ``pass_index``, ``track_id``,
``test_date``, ``trial_num``, ``trial_id``, ``trial_index``), or the word
``cmu`` (CMU smooth wheel at slip angle 0, shipped with the package),
``cmu-yawed`` (its trials at slip angles 15-75 deg, with the side force), or an
MCAP bag with the node's input topics and a measured wrench.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..data import cmu
from ..data.errors import DataError
from ..data.tables import read_steady_csv
from ..ident.frames import thesis_slip
from ..ident.units import Labels
from .bagdata import Topics, load_mcap
from .samples import QUANTITIES, Measured, Series

__all__ = ["LABEL_COLUMNS", "QUANTITIES", "Measured", "Series", "Topics", "load", "load_cmu", "load_mcap",
           "load_cmu_yawed", "load_steady_csv", "steady_rows"]

Array = NDArray[np.float64]
#: Label columns a steady CSV may carry (held-out units, test day, run order).
LABEL_COLUMNS = ("group", "test_date", "trial_num", "trial_id", "trial")


# ----------------------------------------------------------------------------- checks


def _check_sinkage(sinkage: Array, radius_m: float, source: str, column: str) -> None:
    big = np.flatnonzero(sinkage > 2.0 * radius_m)
    if big.size:
        raise DataError(f"sinkage {sinkage[big[0]]:g} m exceeds twice the wheel radius R = {radius_m:g} m: "
                        "a sinkage in millimetres written as metres? (convert, or name the column sinkage_mm)",
                        path=source, column=column, value=float(sinkage[big[0]]))


def _check_slip(slip: Array, source: str) -> None:
    bad = np.flatnonzero((slip < -1.0) | (slip >= 1.0))
    if bad.size:
        raise DataError("slip ratio outside [-1, 1): a percentage? (the CMU convention is a ratio, -1 locked)",
                        path=source, column="slip_ratio", value=float(slip[bad[0]]))


def _check_load(load: Array, source: str, column: str = "load_N") -> None:
    bad = np.flatnonzero(load <= 0.0)
    if bad.size:
        raise DataError("load must be > 0 (terrain pushes the wheel up; z up)", path=source, column=column,
                        value=float(load[bad[0]]))


def _finite(name: str, values: ArrayLike, source: str) -> Array:
    arr = np.asarray(values, dtype=float)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise DataError(f"not a finite number (row {int(bad[0])}; {bad.size} such rows)", path=source,
                        column=name, value=float(arr[bad[0]]))
    return arr


# ----------------------------------------------------------------------------- steady tables


def steady_rows(slip_index_values: Array, load_n: Array, tractive_force_n: Array, sinkage_m: Array,
                radius_m: float, *, name: str, source: str, labels: Mapping[str, Labels] | None = None,
                torque_nm: Array | None = None, rim_speed_m_s: Array | None = None,
                carriage_speed_m_s: Array | None = None, within: Mapping[str, Array | None] | None = None,
                run_order: Array | None = None, pass_index: Array | None = None, track: ArrayLike | None = None,
                notes: tuple[str, ...] = ()) -> Measured:
    """Steady measurements -> :class:`Measured` (slip index converted to the thesis' s).

    Raises:
        DataError: NaN, slip outside [-1, 1), load <= 0, sinkage beyond 2R (mm as m).
    """
    n = len(slip_index_values)
    cols = {"slip_ratio": slip_index_values, "load_N": load_n, "tractive_force_N": tractive_force_n,
            "sinkage_m": sinkage_m}
    if torque_nm is not None:
        cols["torque_y_Nm"] = torque_nm
    arrays = {k: _finite(k, v, source) for k, v in cols.items()}
    _check_slip(arrays["slip_ratio"], source)
    _check_load(arrays["load_N"], source)
    _check_sinkage(arrays["sinkage_m"], radius_m, source, "sinkage_m")
    slip = thesis_slip(arrays["slip_ratio"])
    locked = np.isneginf(slip)
    notes_out = list(notes)
    if rim_speed_m_s is not None:
        rim = np.abs(np.asarray(rim_speed_m_s, dtype=float))
        carriage = (np.abs(np.asarray(carriage_speed_m_s, dtype=float)) if carriage_speed_m_s is not None
                    else rim * (1.0 - np.where(locked, 0.0, slip)))
        speed = np.where(locked | (rim <= 0.0), carriage, rim)
        omega = speed / radius_m
    else:
        speed = np.full(n, radius_m)
        omega = np.ones(n)
        notes_out.append("no speed column: spin rate 1 rad/s assumed (speed-dependent candidates not testable)")
    values = {"tractive_force": arrays["tractive_force_N"], "load": arrays["load_N"],
              "sinkage": arrays["sinkage_m"]}
    if torque_nm is not None:
        values["torque"] = arrays["torque_y_Nm"]
    spread = {k: np.asarray(v, dtype=float) for k, v in (within or {}).items() if v is not None}
    passes = np.ones(n, dtype=np.int64) if pass_index is None else np.asarray(pass_index).astype(np.int64)
    if np.any(passes < 1):
        raise DataError("pass_index must be >= 1", path=source, column="pass_index", value=int(passes.min()))
    labels = {k: np.asarray(v, dtype=str) for k, v in (labels or {}).items()}
    day = labels.get("test_date", labels.get("group", np.full(n, "")))
    tracks = (np.array([f"{g}|{s:.4f}|{w:.4f}" for g, s, w in zip(day, arrays["slip_ratio"], speed)])
              if track is None else np.asarray(track, dtype=str))
    order = np.arange(n, dtype=float) if run_order is None else np.asarray(run_order, dtype=float)
    return Measured(name=name, source=source, kind="steady", radius_m=float(radius_m), slip=slip,
                    spin_rate_rad_s=omega, speed_m_s=speed, values=values, within=spread, labels=labels,
                    run_order=order, pass_index=passes, track=tracks, notes=tuple(notes_out))


def load_steady_csv(path: str | Path, radius_m: float, group_column: str | None = None) -> Measured:
    """A steady-state CSV in the CMU column names (read by :func:`..data.tables.read_steady_csv`).

    Required: ``slip_ratio`` (bounded index, -1 locked), ``load_N``,
    ``tractive_force_N``, ``sinkage_m`` (or ``sinkage_mm``, converted). Optional:
    ``torque_y_Nm``, ``rim_speed_m_s``, ``carriage_speed_m_s``, ``load_std_N``,
    ``tractive_force_std_N``, ``sinkage_std_m``, ``torque_y_std_Nm``,
    ``pass_index``, ``track_id``, ``trial_index`` (run order) and label columns
    (:data:`LABEL_COLUMNS`, and ``group_column`` if given).

    Raises:
        DataError: missing file or column (named), empty or non-numeric cell, NaN,
            a unit mismatch (sinkage in mm written as m, slip in percent, forces in kN),
            load <= 0.
    """
    t = read_steady_csv(path, group_column)
    ex = t.extra
    labels = {c: ex[c] for c in LABEL_COLUMNS + ((group_column,) if group_column else ()) if c in ex}
    notes = ("sinkage_mm converted to m",) if t.meta.get("sinkage_unit_in_file") == "mm" else ()
    passes = ex.get("pass_index")
    return steady_rows(t.slip_ratio, t.load_n, t.tractive_force_n, t.sinkage_m, radius_m, name=str(path),
                       source=t.source, labels=labels, torque_nm=ex.get("torque_y_nm"),
                       rim_speed_m_s=ex.get("rim_speed_m_s"), carriage_speed_m_s=ex.get("carriage_speed_m_s"),
                       within={"load": ex.get("load_std_n"), "tractive_force": ex.get("tractive_force_std_n"),
                               "sinkage": ex.get("sinkage_std_m"), "torque": ex.get("torque_y_std_nm")},
                       run_order=ex.get("trial_index"),
                       pass_index=None if passes is None else np.asarray(passes).astype(np.int64),
                       track=ex.get("track_id"), notes=notes)


def load_cmu(radius_m: float | None = None, path: str | Path | None = None) -> Measured:
    """CMU smooth-wheel steady trials at slip angle 0 (the table shipped with the package by default).

    Raises:
        DataError: the table is missing or malformed.
    """
    t = cmu.load_cmu_steady(path, slip_angle_deg=0.0)
    r = float(radius_m or cmu.CMU_WHEEL_RADIUS_M)
    ex = t.extra
    labels = {"test_date": np.asarray(t.group, dtype=str), "trial_id": np.asarray(ex["trial_id"], dtype=str)}
    if "trial_num" in ex:
        labels["trial_num"] = np.asarray(ex["trial_num"], dtype=str)
    return steady_rows(np.asarray(t.slip_ratio), np.asarray(t.load_n), np.asarray(t.tractive_force_n),
                       np.asarray(t.sinkage_m), r, name="cmu", source=t.source, labels=labels,
                       rim_speed_m_s=ex["rim_speed_m_s"], carriage_speed_m_s=ex["carriage_speed_m_s"],
                       within={"load": ex["load_std_n"], "tractive_force": ex["tractive_force_std_n"],
                               "sinkage": ex.get("sinkage_std_m")},
                       run_order=np.asarray(ex["trial_index"], dtype=float),
                       notes=("CMU smooth wheel, slip angle 0; sinkage zero assumed by the source "
                              "(each trial taken to start 31.5 mm above the sand)",))


#: Nominal slip angles of ``cmu-yawed`` [deg]: the 90 deg trials have v_x ~ 0, outside steady rolling.
YAWED_ANGLES_DEG = (15.0, 30.0, 45.0, 60.0, 75.0)


def load_cmu_yawed(radius_m: float | None = None, path: str | Path | None = None,
                   angles_deg: tuple[float, ...] = YAWED_ANGLES_DEG) -> Measured:
    """CMU smooth-wheel steady trials at the nominal slip angles ``angles_deg``, with the side force.

    Each row's slip angle is the measured steering angle beta (alpha of this package,
    ``docs/lateral.md``); its slip is s = 1 - V cos(beta) / rim speed (V the carriage speed:
    U = v_x is the speed along the heading), -inf locked (dragged at V along (cos beta, -sin beta)).
    ``side_force`` is the data's ``side_force_N`` (terrain on wheel, + left, as the model's F_y).

    Raises:
        DataError: the table is missing or malformed, or an angle not in (0, 90) deg.
    """
    bad = [a for a in angles_deg if not 0.0 < a < 90.0]
    if bad:
        raise DataError("slip angles of rolling trials must lie in (0, 90) deg", column="slip_angle_nominal_deg",
                        value=float(bad[0]))
    t = cmu.load_cmu_steady(path, slip_angle_deg=None)
    ex = t.extra
    keep = np.isin(np.asarray(ex["slip_angle_nominal_deg"], dtype=float), np.asarray(angles_deg, dtype=float))
    if not keep.any():
        raise DataError(f"no trial at slip angles {angles_deg} deg", path=t.source)
    r = float(radius_m or cmu.CMU_WHEEL_RADIUS_M)
    pick = {k: np.asarray(v)[keep] for k, v in ex.items()}
    labels = {"test_date": np.asarray(t.group, dtype=str)[keep], "trial_id": np.asarray(pick["trial_id"], dtype=str),
              "trial_num": np.asarray(pick["trial_num"], dtype=str)}
    m = steady_rows(np.asarray(t.slip_ratio)[keep], np.asarray(t.load_n)[keep],
                    np.asarray(t.tractive_force_n)[keep], np.asarray(t.sinkage_m)[keep], r, name="cmu-yawed",
                    source=t.source, labels=labels, rim_speed_m_s=pick["rim_speed_m_s"],
                    carriage_speed_m_s=pick["carriage_speed_m_s"],
                    within={"load": pick["load_std_n"], "tractive_force": pick["tractive_force_std_n"],
                            "sinkage": pick.get("sinkage_std_m"), "side_force": pick["side_force_std_n"]},
                    run_order=np.asarray(pick["trial_index"], dtype=float),
                    notes=("CMU smooth wheel at slip angles " + ", ".join(f"{a:g}" for a in angles_deg)
                           + " deg (90 deg left out: v_x ~ 0); slip from the speeds along the heading; sinkage zero "
                           "assumed by the source",))
    alpha = np.radians(_finite("slip_angle_deg", pick["slip_angle_deg"], t.source))
    rim = np.abs(pick["rim_speed_m_s"])
    carriage = np.abs(pick["carriage_speed_m_s"])
    locked = np.isneginf(m.slip) | (rim <= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        slip = np.where(locked, -np.inf, 1.0 - carriage * np.cos(alpha) / np.where(locked, 1.0, rim))
    values = {**m.values, "side_force": _finite("side_force_N", pick["side_force_n"], t.source)}
    return replace(m, slip=slip, values=values, slip_angle_rad=alpha)


def load(spec: str, radius_m: float, measured_topic: str | None = None, topics: Topics = Topics(),
         group_column: str | None = None) -> Measured:
    """Dispatch on DATA: 'cmu', 'cmu-yawed', a ``.csv`` file, or an MCAP bag (folder or ``.mcap``).

    Raises:
        DataError: unknown specification or unreadable data.
    """
    if spec == "cmu":
        return load_cmu(radius_m)
    if spec == "cmu-yawed":
        return load_cmu_yawed(radius_m)
    p = Path(spec)
    if p.suffix.lower() == ".csv":
        return load_steady_csv(p, radius_m, group_column)
    if p.suffix.lower() == ".mcap" or p.is_dir():
        return load_mcap(p, radius_m, measured_topic or "", topics)
    if not p.exists():
        raise DataError("no such file or bag (DATA is 'cmu', a .csv, or an MCAP bag)", path=p)
    raise DataError("unknown data kind: use a .csv, an .mcap file or bag folder, or 'cmu'", path=p)
