"""The bridge's record of a run: one row per physics step, written as ``trace.npz``.

Row k holds the rover at physics time k dt as published to the tyre node, the wrench
the node answered with (applied from k dt to (k+1) dt), the commands of that step and
what the step cost: ``wait_s`` from publishing the clock until the last wheel's wrench
arrived, ``bridge_s`` the bridge's own work (physics, kinematics, encoding, publishing).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...jsontypes import JSONObject

_ARRAYS = {  # name: shape after the step axis
    "t_s": (), "body_position_m": (3,), "body_velocity_m_s": (3,), "pitch_rad": (), "heading_rad": (),
    "yaw_rate_rad_s": (),
    "height_m": (4,), "hub_velocity_m_s": (4, 3), "spin_rate_rad_s": (4,), "joint_rate_rad_s": (4,),
    "wrench": (4, 6), "motor_torque_nm": (4,), "speed_ref_rad_s": (4,), "drawbar_n": (),
    "wait_s": (), "bridge_s": (),
}


@dataclass
class Trace:
    """Preallocated per-step arrays of a run and what it was (``meta``: JSON-able)."""

    capacity: int
    meta: JSONObject = field(default_factory=dict)
    rows: int = 0

    def __post_init__(self) -> None:
        self.arrays = {name: np.full((self.capacity, *shape), np.nan) for name, shape in _ARRAYS.items()}

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays")
        if arrays is not None and name in arrays:
            return arrays[name][:self.rows]
        raise AttributeError(name)

    def row(self) -> int:
        """Index of a new row (the arrays grow when full)."""
        if self.rows == self.capacity:
            self.capacity = max(2 * self.capacity, 1024)
            for name, arr in self.arrays.items():
                grown = np.full((self.capacity, *arr.shape[1:]), np.nan)
                grown[:self.rows] = arr[:self.rows]
                self.arrays[name] = grown
        self.rows += 1
        return self.rows - 1

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, meta=np.array(json.dumps(self.meta)),
                            **{name: arr[:self.rows] for name, arr in self.arrays.items()})
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Trace":
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            rows = int(data["t_s"].shape[0])
            trace = cls(capacity=max(rows, 1), meta=meta)
            for name in _ARRAYS:
                if name in data:  # a trace written before a field existed leaves it NaN
                    trace.arrays[name][:rows] = data[name]
        trace.rows = rows
        return trace
