"""The outcome of one return map of the contact law, planar or three-dimensional."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass
class Resolved:
    """Outcome of one return map: new anchor, its slip move, force, energies."""

    anchor: Array
    slip: Array
    fx: Array
    fz: Array
    e_held: Array  # stored energy with C held (before slip) [J]
    e_new: Array  # stored energy after slip [J]
    z: Array | None = None  # normal terrain compression of the non-linear spring [m]; None: s_f⊥ F_z
    anchor_y: Array | None = None  # 3-D only: C's y, its slip move, the lateral force
    slip_y: Array | None = None
    fy: Array | None = None
    iterations: int = 0  # Newton iterations of the disc's return map (0: closed form)
