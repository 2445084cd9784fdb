"""Samples to diagnose: one row per steady trial or time-series sample, in the thesis' conventions.

A :class:`Measured` holds slip s = 1 - U/(R omega) (-inf locked), spin rate,
and the measured quantities (terrain on wheel, non-spinning hub frame, REP 103):
``tractive_force`` (net pull, + forward), ``load`` (+ up), ``sinkage`` (+ down,
below the undisturbed surface, with a zero that may be off) and ``torque``
(about +y); at a slip angle alpha = atan2(-v_y, v_x) also ``side_force``
(+ left, +y). Label columns (test day, repeat, trial) give the held-out units and
the factors "test day" and "run order" of the diagnosis.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Union

import numpy as np
from numpy.typing import NDArray

from ..ident.frames import slip_index
from ..ident.units import Labels

Array = NDArray[np.float64]
#: Rows to keep: a boolean mask or an index array.
Rows = Union[NDArray[np.bool_], NDArray[np.intp]]

#: Quantities: key -> (label, unit in reports, factor from SI to that unit).
QUANTITIES: dict[str, tuple[str, str, float]] = {
    "tractive_force": ("tractive force (net pull)", "N", 1.0),
    "load": ("load", "N", 1.0),
    "sinkage": ("sinkage", "mm", 1e3),
    "torque": ("torque about the axle", "N m", 1.0),
    "side_force": ("side force (+ left)", "N", 1.0),
}


@dataclass(frozen=True, eq=False)
class Series:
    """Hub kinematics at the sample times of a time series (all (N,) arrays, SI)."""

    time_s: Array
    x_m: Array
    height_m: Array
    vx_m_s: Array
    vz_m_s: Array
    spin_rad: Array
    spin_rate_rad_s: Array

    def subset(self, sel: Rows) -> "Series":
        return Series(*(getattr(self, f)[sel] for f in self.__dataclass_fields__))


@dataclass(frozen=True, eq=False)
class Measured:
    """Samples to diagnose, one per row.

    Attributes:
        name: data specification.
        source: file the rows came from.
        kind: 'steady' or 'series'.
        radius_m: wheel radius R [m].
        slip: thesis slip (-inf locked; nan where undefined, series only).
        spin_rate_rad_s: omega [rad/s] (for a locked wheel U/R, as the steady model reads it).
        speed_m_s: rim speed R|omega| (U when locked) [m/s].
        values: quantity -> measured values in SI (nan where not measured).
        within: quantity -> within-trial spread of a time-averaged row, if given.
        labels: label columns by name (test_date, trial_num, trial_id, group; 'time block' for series).
        run_order: order in which the rows were taken (trial index, row order, or time).
        pass_index: pass over the same track (1 = fresh terrain).
        track: track label (rows of one track, in pass order, share a rut).
        series: hub kinematics for time series, else None.
        notes: conversions applied.
        slip_angle_rad: slip angle alpha = atan2(-v_y, v_x) per row [rad], or None (planar data).
    """

    name: str
    source: str
    kind: str
    radius_m: float
    slip: Array
    spin_rate_rad_s: Array
    speed_m_s: Array
    values: Mapping[str, Array]
    within: Mapping[str, Array]
    labels: Mapping[str, Labels]
    run_order: Array
    pass_index: NDArray[np.int64]
    track: Labels
    series: Series | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    slip_angle_rad: Array | None = None

    def __len__(self) -> int:
        return int(self.slip.shape[0])

    def measured(self, quantity: str) -> bool:
        """Whether ``quantity`` has finite values."""
        return quantity in self.values and bool(np.isfinite(self.values[quantity]).any())

    @property
    def slip_index(self) -> Array:
        """Bounded slip index i in [-1, 1) (-1 locked)."""
        return slip_index(self.slip)

    @property
    def has_passes(self) -> bool:
        return bool(np.any(self.pass_index > 1))

    def subset(self, sel: Rows) -> "Measured":
        """Rows selected by a mask or index array (a time series keeps its kinematics at those rows)."""
        return replace(self, slip=self.slip[sel], spin_rate_rad_s=self.spin_rate_rad_s[sel],
                       speed_m_s=self.speed_m_s[sel], values={k: v[sel] for k, v in self.values.items()},
                       within={k: v[sel] for k, v in self.within.items()},
                       labels={k: v[sel] for k, v in self.labels.items()}, run_order=self.run_order[sel],
                       pass_index=self.pass_index[sel], track=self.track[sel],
                       series=None if self.series is None else self.series.subset(sel),
                       slip_angle_rad=None if self.slip_angle_rad is None else self.slip_angle_rad[sel])

    @property
    def yawed(self) -> bool:
        """Whether the rows carry a slip angle other than 0 and a measured side force."""
        return (self.slip_angle_rad is not None and bool(np.any(self.slip_angle_rad != 0.0))
                and self.measured("side_force"))
