"""The CMU smooth-wheel trials at a slip angle, as hub kinematics for the lateral model.

Each steady trial of ``steady_state_smooth.csv`` becomes a hub velocity in the wheel
frame, ``(v_x, v_y) = V (cos beta, -sin beta)`` with the measured carriage speed V and
steering angle beta (the data's beta is this package's slip angle alpha,
``docs/lateral.md``), and a spin rate ``rim speed / R`` (0: locked). No slip
convention is needed in between; the data's own slip ratio is kept for the
Magic-Formula-type baseline and the reports.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import ArrayLike

from ..data.cmu import CMU_WHEEL_RADIUS_M, load_cmu_steady
from ..data.errors import DataError
from ..data.tables import PathArg, SteadyTable

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class YawedTrials:
    """Steady trials with their kinematics and forces (arrays of one length).

    Attributes:
        slip_angle_nominal_deg: commanded steering angle [deg] (the folds' label).
        slip_angle_rad: measured angle alpha [rad].
        spin_rate_rad_s: rim speed / R [rad/s] (0 for the locked trials).
        vx_m_s, vy_m_s: hub velocity along the heading and the axle [m/s].
        slip_ratio: the data's slip ratio (rim - V)/max(V, rim), -1 locked.
        load_n, side_force_n, tractive_force_n: terrain on wheel [N].
        side_force_std_n: spread of the side force within the trial's window [N].
        sinkage_m: measured sinkage of the wheel bottom [m] (its zero is assumed).
        group: test day; trial_id: the data's id.
        radius_m: wheel radius; source: file read.
    """

    slip_angle_nominal_deg: Array
    slip_angle_rad: Array
    spin_rate_rad_s: Array
    vx_m_s: Array
    vy_m_s: Array
    slip_ratio: Array
    load_n: Array
    side_force_n: Array
    tractive_force_n: Array
    side_force_std_n: Array
    sinkage_m: Array
    group: Array
    trial_id: Array
    radius_m: float = CMU_WHEEL_RADIUS_M
    source: str = ""

    def __len__(self) -> int:
        return int(self.load_n.shape[0])

    def subset(self, mask: ArrayLike) -> "YawedTrials":
        """The trials selected by a boolean mask or an index array."""
        sel = np.asarray(mask)
        return replace(self, **{f.name: getattr(self, f.name)[sel] for f in fields(self)
                                if isinstance(getattr(self, f.name), np.ndarray)})

    @property
    def angles(self) -> list[float]:
        """Nominal slip angles present, ascending [deg]."""
        return sorted(float(a) for a in np.unique(self.slip_angle_nominal_deg))


def from_steady_table(table: SteadyTable, min_angle_deg: float = 0.0) -> YawedTrials:
    """Trials at a nominal slip angle above ``min_angle_deg`` from a CMU-format steady table.

    Raises:
        DataError: a column the lateral model needs is missing, or no trial is left.
    """
    need = ("slip_angle_nominal_deg", "slip_angle_deg", "carriage_speed_m_s", "rim_speed_m_s", "side_force_n")
    missing = [k for k in need if k not in table.extra]
    if missing:
        raise DataError(f"steady table lacks {', '.join(missing)} (the CMU columns of the yawed trials)",
                        path=table.source)
    extra = table.extra
    nominal = np.asarray(extra["slip_angle_nominal_deg"], dtype=float)
    keep = nominal > min_angle_deg
    if not keep.any():
        raise DataError(f"no trial at a slip angle above {min_angle_deg} deg", path=table.source)
    radius = float(table.meta.get("wheel_radius_m", CMU_WHEEL_RADIUS_M))
    beta = np.radians(np.asarray(extra["slip_angle_deg"], dtype=float))
    speed = np.asarray(extra["carriage_speed_m_s"], dtype=float)
    rim = np.asarray(extra["rim_speed_m_s"], dtype=float)
    spread = extra.get("side_force_std_n", np.zeros_like(speed))
    trials = YawedTrials(
        slip_angle_nominal_deg=nominal, slip_angle_rad=beta, spin_rate_rad_s=rim / radius,
        vx_m_s=speed * np.cos(beta), vy_m_s=-speed * np.sin(beta), slip_ratio=np.asarray(table.slip_ratio),
        load_n=np.asarray(table.load_n), side_force_n=np.asarray(extra["side_force_n"], dtype=float),
        tractive_force_n=np.asarray(table.tractive_force_n), side_force_std_n=np.asarray(spread, dtype=float),
        sinkage_m=np.asarray(table.sinkage_m if table.sinkage_m is not None else np.full(len(table), np.nan)),
        group=np.asarray(table.group), trial_id=np.asarray(extra.get("trial_id", np.arange(len(table)))),
        radius_m=radius, source=table.source)
    return trials.subset(keep)


def load_yawed_trials(path: PathArg | None = None, min_angle_deg: float = 0.0) -> YawedTrials:
    """The CMU smooth-wheel trials at a slip angle (162 at 15-90 deg in the data pack).

    Raises:
        DataError: the data directory or file is missing or malformed.
    """
    return from_steady_table(load_cmu_steady(path, slip_angle_deg=None), min_angle_deg)
