"""The readers for a user's steady-state and load-deflection CSVs, into the tables of :mod:`.containers`.

CSV files are read with the ``csv`` module; failures raise :class:`DataError`
naming the file, line, column and value. The table types are importable from
here too.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .containers import LoadDeflectionTable, Meta, SteadyTable
from .errors import DataError

__all__ = ["DEFLECTION_UNITS_M", "LOAD_UNITS_N", "MAX_PLAUSIBLE_DEFLECTION_M", "MIN_ROWS", "STEADY_GROUPS",
           "STEADY_LABELS", "STEADY_OPTIONAL", "STEADY_REQUIRED", "CsvRows", "LoadDeflectionTable", "Meta", "PathArg",
           "SteadyTable", "is_steady_csv", "read_csv_rows", "read_load_deflection_csv", "read_steady_csv"]

#: Deflection units accepted by :func:`read_load_deflection_csv` [m per unit].
DEFLECTION_UNITS_M: dict[str, float] = {"m": 1.0, "mm": 1e-3, "in": 0.0254}
#: Load units accepted by :func:`read_load_deflection_csv` [N per unit].
LOAD_UNITS_N: dict[str, float] = {"n": 1.0, "kn": 1e3, "lbf": 4.4482216152605}
#: Largest tyre deflection taken as plausible; more suggests mm read as m.
MAX_PLAUSIBLE_DEFLECTION_M = 1.0
#: Fewest rows a load-deflection curve may have.
MIN_ROWS = 3

PathArg = str | PathLike[str]


@dataclass(frozen=True)
class CsvRows:
    """A CSV file read as text: header, and cells with their file line numbers."""

    path: Path
    header: list[str]
    lines: list[int]
    cells: list[list[str]]

    def index(self, column: str) -> int:
        """Position of ``column``; DataError listing the columns if absent."""
        try:
            return self.header.index(column)
        except ValueError:
            raise DataError(
                f"no such column; available: {', '.join(self.header)}",
                path=self.path,
                column=column,
            ) from None

    def require(self, columns: Sequence[str]) -> None:
        """Raise DataError for the first of ``columns`` the file lacks."""
        missing = [c for c in columns if c not in self.header]
        if missing:
            more = f" (also missing: {', '.join(missing[1:])})" if missing[1:] else ""
            raise DataError(
                f"required column absent{more}; available: {', '.join(self.header)}",
                path=self.path,
                column=missing[0],
            )

    def text(self, column: str) -> np.ndarray:
        """Column as stripped strings ('' where the row is short)."""
        j = self.index(column)
        return np.array([row[j].strip() if j < len(row) else "" for row in self.cells], dtype=str)

    def floats(self, column: str, *, allow_empty: bool = False) -> np.ndarray:
        """Column as floats; empty cells become NaN only if ``allow_empty``."""
        j = self.index(column)
        out = np.empty(len(self.cells))
        for k, (line, row) in enumerate(zip(self.lines, self.cells)):
            cell = row[j].strip() if j < len(row) else ""
            if cell == "" and allow_empty:
                out[k] = math.nan
                continue
            try:
                value = float(cell)
            except ValueError:
                reason = "empty cell" if cell == "" else "not a number"
                raise DataError(reason, path=self.path, line=line, column=column, value=cell) from None
            if not math.isfinite(value):
                raise DataError("not a finite number", path=self.path, line=line, column=column, value=cell)
            out[k] = value
        return out


def read_csv_rows(path: PathArg) -> CsvRows:
    """Read a CSV file with a header row; blank rows are skipped.

    Raises:
        DataError: the file is missing, unreadable or has no header.
    """
    p = Path(path)
    if not p.is_file():
        raise DataError("file not found" if not p.exists() else "not a file", path=p)
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header: list[str] | None = None
            lines: list[int] = []
            cells: list[list[str]] = []
            for row in reader:
                if not any(c.strip() for c in row):
                    continue
                if header is None:
                    header = [c.strip() for c in row]
                    continue
                lines.append(reader.line_num)
                cells.append(row)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"cannot read: {exc}", path=p) from exc
    if header is None:
        raise DataError("empty file, no header row", path=p)
    return CsvRows(p, header, lines, cells)


def _unit_from_name(column: str, table: Mapping[str, float]) -> str | None:
    """Unit named by the column's last ``_`` part (``deflection_mm`` -> mm)."""
    suffix = column.rsplit("_", 1)[-1].lower() if "_" in column else ""
    return suffix if suffix in table else None


def _resolve_unit(
    path: Path, column: str, unit: str | None, table: Mapping[str, float], argument: str, default: str
) -> str:
    """The unit to read ``column`` in: the argument, else the column name, else ``default``."""
    named = _unit_from_name(column, table)
    if unit is None:
        return named or default
    key = unit.strip().lower()
    if key not in table:
        raise DataError(f"unknown unit; use one of {', '.join(table)}", argument=argument, value=unit)
    if named is not None and named != key:
        raise DataError(
            f"the column name says '{named}' but {argument}={unit!r}", path=path, column=column
        )
    return key


def read_load_deflection_csv(
    path: PathArg,
    deflection_column: str = "deflection_m",
    load_column: str = "load_n",
    deflection_unit: str | None = None,
    load_unit: str | None = None,
) -> LoadDeflectionTable:
    """Read a tyre load-deflection curve from a CSV file with a header row.

    The unit of each column is the argument if given, else the one its name
    ends in (``deflection_mm``, ``load_kN``), else m and N. Deflections are
    m, mm or in; loads N, kN or lbf (case-insensitive). Values are returned
    in m and N, grouped under the file stem.

    Args:
        path: the CSV file.
        deflection_column: header of the deflection column.
        load_column: header of the load column.
        deflection_unit: unit of the deflection column, or None.
        load_unit: unit of the load column, or None.

    Raises:
        DataError: missing file or column (the columns present are listed),
            an empty, non-numeric or non-finite cell (with its line), a
            negative deflection, an unknown or contradicting unit, fewer
            than 3 rows, or deflections over 1 m (likely mm read as m).
    """
    rows = read_csv_rows(path)
    d_unit = _resolve_unit(rows.path, deflection_column, deflection_unit, DEFLECTION_UNITS_M,
                           "deflection_unit", "m")
    l_unit = _resolve_unit(rows.path, load_column, load_unit, LOAD_UNITS_N, "load_unit", "n")
    rows.require([deflection_column, load_column])
    deflection = rows.floats(deflection_column)
    load = rows.floats(load_column)
    negative = np.flatnonzero(deflection < 0.0)
    if negative.size:
        k = int(negative[0])
        raise DataError("negative deflection", path=rows.path, line=rows.lines[k],
                        column=deflection_column, value=float(deflection[k]))
    if len(rows.cells) < MIN_ROWS:
        raise DataError(f"{len(rows.cells)} data rows; a curve needs at least {MIN_ROWS}", path=rows.path)
    deflection_m = deflection * DEFLECTION_UNITS_M[d_unit]
    k = int(np.argmax(deflection_m))
    if deflection_m[k] > MAX_PLAUSIBLE_DEFLECTION_M:
        raise DataError(
            f"read as '{d_unit}' this is a {deflection_m[k]:g} m deflection, implausible for a tyre; "
            f"if the column is in millimetres pass deflection_unit='mm' or name it '..._mm'",
            path=rows.path, line=rows.lines[k], column=deflection_column, value=float(deflection[k]),
        )
    return LoadDeflectionTable(
        deflection_m=deflection_m,
        load_n=load * LOAD_UNITS_N[l_unit],
        group=rows.path.stem,
        source=str(rows.path),
        meta={"deflection_unit_in_file": d_unit, "load_unit_in_file": l_unit},
    )


#: Columns of a steady-state CSV in the CMU names: required, and optional numeric ones -> SteadyTable.extra key.
STEADY_REQUIRED = ("slip_ratio", "load_N", "tractive_force_N", "sinkage_m")
STEADY_OPTIONAL = {
    "torque_y_Nm": "torque_y_nm", "rim_speed_m_s": "rim_speed_m_s", "carriage_speed_m_s": "carriage_speed_m_s",
    "load_std_N": "load_std_n", "tractive_force_std_N": "tractive_force_std_n", "sinkage_std_m": "sinkage_std_m",
    "torque_y_std_Nm": "torque_y_std_nm", "pass_index": "pass_index", "trial_index": "trial_index",
    "slip_angle_deg": "slip_angle_deg",
}
#: Text columns kept as labels (held-out units, test day).
STEADY_LABELS = ("group", "test_date", "trial_num", "trial_id", "trial", "track_id")
#: Columns tried in order for the group of a steady CSV.
STEADY_GROUPS = ("group", "test_date", "trial_num", "trial_id", "trial")


def read_steady_csv(path: PathArg, group_column: str | None = None) -> SteadyTable:
    """Read a steady-state table in the CMU column names (one row per steady trial).

    Required: ``slip_ratio`` (bounded index (rim - carriage)/max(rim, carriage), -1
    locked), ``load_N``, ``tractive_force_N`` and ``sinkage_m`` (or ``sinkage_mm``).
    Optional numeric columns (:data:`STEADY_OPTIONAL`) and labels
    (:data:`STEADY_LABELS`) go to ``extra``; the group is ``group_column``, else the
    first of :data:`STEADY_GROUPS` present, else the file stem.

    Raises:
        DataError: missing file or required column (named, with the columns present),
            a bad cell (line and column), forces in kN.
    """
    rows = read_csv_rows(path)
    if "load_kN" in rows.header or "tractive_force_kN" in rows.header:
        raise DataError("forces in kN: a steady table holds load_N / tractive_force_N in newtons", path=rows.path,
                        column="load_kN" if "load_kN" in rows.header else "tractive_force_kN")
    millimetres = "sinkage_m" not in rows.header and "sinkage_mm" in rows.header
    rows.require([c for c in STEADY_REQUIRED if not (millimetres and c == "sinkage_m")])
    if group_column is not None:
        rows.require([group_column])
    extra: dict[str, np.ndarray] = {key: rows.floats(col) for col, key in STEADY_OPTIONAL.items() if col in rows.header}
    for col in STEADY_LABELS + ((group_column,) if group_column and group_column not in STEADY_LABELS else ()):
        if col in rows.header:
            extra[col] = rows.text(col)
    found = group_column or next((c for c in STEADY_GROUPS if c in rows.header), None)
    group = rows.text(found) if found else rows.path.stem
    sinkage = rows.floats("sinkage_mm") * 1e-3 if millimetres else rows.floats("sinkage_m")
    return SteadyTable(slip_ratio=rows.floats("slip_ratio"), load_n=rows.floats("load_N"),
                       tractive_force_n=rows.floats("tractive_force_N"), group=group, source=str(rows.path),
                       sinkage_m=sinkage, extra=extra,
                       meta={"group_column": found or "", "sinkage_unit_in_file": "mm" if millimetres else "m"})


def is_steady_csv(path: PathArg) -> bool:
    """Whether a CSV's header names a steady table (slip or tractive force) rather than a curve."""
    header = read_csv_rows(path).header
    return any(c in header for c in ("slip_ratio", "tractive_force_N", "tractive_force_n"))
