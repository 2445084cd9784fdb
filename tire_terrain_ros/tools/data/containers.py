"""Containers for measured data: steady-state tables and load-deflection curves.

All columns are float numpy arrays in SI units (names end in the unit), read
only, one entry per measurement. ``group`` labels the measurements that belong
together (a test day, a trial, a mobility number) so fits can weight or split
by it. Shapes that do not match raise :class:`DataError` naming the column.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Mapping, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from .errors import DataError

#: Unit of each standard column, filled into a table's ``units``.
_UNITS = {
    "slip_ratio": "1",
    "load_n": "N",
    "tractive_force_n": "N",
    "sinkage_m": "m",
    "gross_thrust_ratio": "1",
    "net_pull_ratio": "1",
    "deflection_m": "m",
    "time_s": "s",
}

def _column(name: str, values: ArrayLike, n: int | None) -> np.ndarray:
    """Return ``values`` as a read-only 1-D float array of length ``n``."""
    arr = np.array(values, dtype=float)
    if arr.ndim != 1:
        raise DataError(f"must be 1-D, got shape {arr.shape}", column=name)
    if n is not None and arr.shape[0] != n:
        raise DataError(f"has {arr.shape[0]} entries, expected {n}", column=name)
    arr.setflags(write=False)
    return arr


def _groups(group: str | ArrayLike, n: int) -> np.ndarray:
    """Return the group labels as a read-only string array of length ``n``."""
    arr = np.array([group] * n if isinstance(group, str) else group, dtype=str)
    if arr.shape != (n,):
        raise DataError(f"has shape {arr.shape}, expected ({n},)", column="group")
    arr.setflags(write=False)
    return arr


def _mask(mask: ArrayLike, n: int) -> np.ndarray:
    """Return a boolean mask or an index array, checked against length ``n``."""
    sel = np.asarray(mask)
    if sel.dtype == bool and sel.shape != (n,):
        raise DataError(f"mask has shape {sel.shape}, expected ({n},)", argument="mask")
    return sel


TableT = TypeVar("TableT", bound="_Table")
#: Per-table facts: wheel geometry, units in the file, caveats (numbers, text, pairs of numbers, fit coefficients).
Meta = Mapping[str, object]


class _Table:
    """Shared behaviour: length, column look-up and row selection."""

    _required: tuple[str, ...] = ()
    _optional: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(getattr(self, self._required[0]).shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        """Return a column by name, from the fields or from ``extra``."""
        if name in self._required + self._optional + ("group",):
            value = getattr(self, name)
            if value is not None:
                return value
        extra = getattr(self, "extra", {})
        if name in extra:
            return extra[name]
        raise KeyError(f"no column {name!r}; available: {', '.join(self.column_names())}")

    def column_names(self) -> list[str]:
        """Names of the columns present, fields first, then ``extra``."""
        names = [n for n in self._required + self._optional if getattr(self, n) is not None]
        return names + list(getattr(self, "extra", {}))

    def _finish(self) -> None:
        n = int(np.asarray(getattr(self, self._required[0])).shape[0])
        for name in self._required:
            object.__setattr__(self, name, _column(name, getattr(self, name), n))
        for name in self._optional:
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _column(name, getattr(self, name), n))
        object.__setattr__(self, "group", _groups(getattr(self, "group"), n))
        if hasattr(self, "extra"):
            extra = {}
            for key, values in self.extra.items():
                arr = np.array(values)
                if arr.shape != (n,):
                    raise DataError(f"has shape {arr.shape}, expected ({n},)", column=key)
                arr.setflags(write=False)
                extra[key] = arr
            object.__setattr__(self, "extra", extra)
        present = {k: v for k, v in _UNITS.items() if k in self.column_names()}
        object.__setattr__(self, "units", {**present, **dict(self.units)})

    def subset(self: TableT, mask: ArrayLike) -> TableT:
        """Return the rows selected by a boolean mask or an index array."""
        sel = _mask(mask, len(self))
        changes: dict[str, np.ndarray | dict[str, np.ndarray]] = {"group": self.group[sel]}
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if f.name in self._required or (f.name in self._optional and value is not None):
                changes[f.name] = value[sel]
        if hasattr(self, "extra"):
            changes["extra"] = {k: v[sel] for k, v in self.extra.items()}
        return replace(self, **changes)  # type: ignore[type-var]


@dataclass(frozen=True, eq=False)
class SteadyTable(_Table):
    """Steady-state wheel measurements, one row per operating point.

    Attributes:
        slip_ratio: longitudinal slip ratio s (+ driving) [-].
        load_n: vertical load on the wheel [N].
        tractive_force_n: net pull, terrain on wheel along the heading [N].
        group: label per row (test day, mobility number, ...).
        source: where the data came from (file path or generator).
        units: unit per column name; filled in for the standard columns.
        sinkage_m: sinkage of the wheel bottom, + down [m], if known.
        gross_thrust_ratio: gross thrust / load [-], if known.
        net_pull_ratio: net pull / load [-], if known.
        deflection_m: tyre deflection [m], if known.
        extra: further per-row columns by name (side force, spreads, ...).
        meta: per-table facts (wheel geometry, caveats).
    """

    slip_ratio: np.ndarray
    load_n: np.ndarray
    tractive_force_n: np.ndarray
    group: np.ndarray | str
    source: str
    units: Mapping[str, str] = field(default_factory=dict)
    sinkage_m: np.ndarray | None = None
    gross_thrust_ratio: np.ndarray | None = None
    net_pull_ratio: np.ndarray | None = None
    deflection_m: np.ndarray | None = None
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    meta: Meta = field(default_factory=dict)

    _required = ("slip_ratio", "load_n", "tractive_force_n")
    _optional = ("sinkage_m", "gross_thrust_ratio", "net_pull_ratio", "deflection_m")

    def __post_init__(self) -> None:
        self._finish()

@dataclass(frozen=True, eq=False)
class LoadDeflectionTable(_Table):
    """Vertical load against deflection (or sinkage), one row per sample.

    Attributes:
        deflection_m: deflection or sinkage, + into the terrain/tyre [m].
        load_n: vertical load [N].
        group: label per row (trial id, file stem).
        source: where the data came from.
        units: unit per column name; filled in for the standard columns.
        time_s: sample time [s], if known (separates loading and unloading).
        meta: per-table facts (body, offsets, caveats).
    """

    deflection_m: np.ndarray
    load_n: np.ndarray
    group: np.ndarray | str = ""
    source: str = ""
    units: Mapping[str, str] = field(default_factory=dict)
    time_s: np.ndarray | None = None
    meta: Meta = field(default_factory=dict)

    _required = ("deflection_m", "load_n")
    _optional = ("time_s",)

    def __post_init__(self) -> None:
        self._finish()
