"""Time-stepped spoke model of N wheels at once.

Each wheel has M spokes; spoke i sits at phi_i = 2 pi i / M - spin (spin about
+y, REP 103, so forward rolling carries spokes from the front of the patch to
the rear). Per spoke the state is its phase, its terrain anchor C (stored
relative to the hub, so travelled distance costs no precision; x along the
heading and y along the axle, in the terrain plane) and its stored energy. A
step moves the hub linearly from the previous kinematics to the new ones in
substeps small enough that contact onset and loss are located within a substep
and every stick/slip change is a projection on the friction bound. Only the
spokes that can touch the terrain during a step (a window around the bottom,
:mod:`.window`) are computed. While no spoke is deflected laterally and the hub
does not move sideways, a step is the planar model's, operation for operation; otherwise every
spoke in contact is resolved on the friction disc (:mod:`.disc`). The hub frame
does not yaw with respect to the terrain within a step (no turn slip).

Energy: ``work_in_j`` is the work done on the contact by the hub's motion and
spin. It is booked as the change of the stored energy (a state function) plus
the losses, each integrated the way the work of the output forces is: friction
-F·dC and the terrain's work F_z d(depth) by trapezoids over the substep, damping
and bulldozing power by trapezoids in time. So -∫ F·v_hub + tau_y omega dt from
the outputs agrees with it to O(dt²) (test/model/test_energy.py), whatever the
effects; in 3-D the friction work and the hub's work include the lateral parts.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import KinematicsError
from .kernel import kernels, resolve_backend
from .kernel.layout import BACKEND_ENV, LEDGER, NOT_FINITE, SPOKE_STATE
from .law import SpokeLaw, spoke_scale
from .params import TireParams
from .phase import Phase
from .window import ContactWindow

Array = NDArray[np.float64]

KINEMATIC_FIELDS = ("x_m", "height_m", "vx_m_s", "vz_m_s", "spin_rad", "spin_rate_rad_s", "y_m", "vy_m_s")

__all__ = ["BACKEND_ENV", "KINEMATIC_FIELDS", "KinematicsError", "Phase", "SpokeWheels", "Substepping"]


@dataclass(frozen=True)
class Substepping:
    """Substep limits: per substep the spin may turn at most ``max_angle_rad`` and
    the hub may move at most ``max_travel_fraction`` x R in x, y or height."""

    max_angle_rad: float = 0.004
    max_travel_fraction: float = 0.004
    max_substeps: int = 10000


_LEDGER = LEDGER
_STATE = ("phase",) + SPOKE_STATE + _LEDGER


class SpokeWheels:
    """N wheels of M spokes, stepped together.

    Args:
        params: one parameter set shared by all wheels, or one per wheel
            (all with the same spoke count).
        n_wheels: number of wheels when ``params`` is a single set.
        substepping: substep limits (see :class:`Substepping`).
        always_3d: resolve every step on the friction disc, also without lateral
            motion (the same results as the planar step to rounding; a check and
            a reference for other implementations of the 3-D step).
        backend: ``"auto"`` (the compiled kernel of :mod:`.kernel` where Numba can be
            imported, else NumPy), ``"numba"`` (the same) or ``"numpy"`` (the readable
            reference, which the kernel follows operation for operation, 3-D steps,
            damping and every effect included); None: the environment variable
            ``TIRE_TERRAIN_BACKEND``, else auto.

    After :meth:`step`, per-wheel outputs are ``force_x_n``, ``force_y_n``,
    ``force_z_n`` (terrain on wheel, non-spinning hub frame: x forward, y left,
    z up) and ``torque_x_nm``, ``torque_y_nm``, ``torque_z_nm`` (about the wheel
    centre: overturning, spin axis, aligning moment), per-spoke ``phase`` (N, M)
    and ``spoke_force_n`` (N, M, 2) in (x, z) with ``spoke_force_y_n`` (N, M),
    and energies ``stored_energy_j``, ``work_in_j`` (the work done on the contact by
    the hub's motion and spin, -∫ F·v + tau_y omega dt), ``slip_dissipation_j``,
    ``exit_loss_j``, ``damping_dissipation_j``, ``bulldozing_dissipation_j`` (soil pushed
    ahead) and ``terrain_work_j`` (terrain deformed for good: plastic set, excavation),
    cumulative since reset. work in = stored + the losses, every step.
    ``damping_power_w`` and ``bulldozing_power_w`` are those losses' power at the last substep.
    """

    def __init__(self, params: TireParams | Sequence[TireParams], n_wheels: int | None = None,
                 substepping: Substepping = Substepping(), always_3d: bool = False, backend: str | None = None) -> None:
        self.substepping = substepping
        self.always_3d = bool(always_3d)
        self.backend = resolve_backend(os.environ.get(BACKEND_ENV, "auto") if backend is None else backend)
        self.n_spokes = 0
        self._set_params(params, n_wheels)
        self._compiled = (kernels().CompiledStep(self.n_wheels, self.n_spokes)  # type: ignore[union-attr]
                          if self.backend == "numba" else None)
        n, m = self.n_wheels, self.n_spokes
        self._rows = np.arange(n)[:, None]
        self._all_spokes = np.broadcast_to(np.arange(m)[None, :], (n, m))
        self.phase = np.zeros((n, m), dtype=np.uint8)
        # per-spoke state, views of one block (the compiled step takes it in one argument):
        # anchor_x_m, anchor_y_m: C relative to the hub [m], along the heading and the axle (0 for free spokes);
        # spoke_energy_j; pen_max_m: deepest penetration of the contact so far; slip_travel_m: tip path over the soil
        # while over the spoke's dig (what slip sinkage digs by); shear_travel_m: tip travel over the ground since onset; spring_fx_n, spring_fz_n: spring
        # force at the last substep (slip and terrain work); depth_m: depth of the anchor below the undisturbed
        # surface; pen_m: penetration the springs saw at the last substep
        self._state = np.zeros((len(SPOKE_STATE), n, m))
        for k, name in enumerate(SPOKE_STATE):
            setattr(self, name, self._state[k])
        self._ledger = np.zeros((len(_LEDGER), n))  # one block, so the compiled step takes it in one argument
        for k, name in enumerate(_LEDGER):
            setattr(self, name, self._ledger[k])
        self.time_s = 0.0
        self.substeps_last = 0
        self.substeps_capped = False  # the last step ran fewer substeps than the accuracy limits asked for
        self._kin = np.zeros((len(KINEMATIC_FIELDS), n))
        self._initialised = False
        self._any_contact = False
        self._lateral = False  # some spoke in contact is deflected along the axle
        self.disc_iterations_last = 0  # Newton iterations of the friction disc in the last step (0: closed form)
        self._win_idx: NDArray[np.intp] = self._all_spokes
        self._win_force: tuple[Array, Array, Array | None] = (np.zeros((n, m)), np.zeros((n, m)), None)
        self._win_spring: tuple[Array, Array, Array | None, Array | float] = (
            np.zeros((n, m)), np.zeros((n, m)), None, 0.0)

    # -- parameters -------------------------------------------------------------
    def _set_params(self, params: TireParams | Sequence[TireParams], n_wheels: int | None) -> None:
        if isinstance(params, TireParams):
            plist = [params] * (1 if n_wheels is None else int(n_wheels))
        else:
            plist = list(params)
            if n_wheels is not None and n_wheels != len(plist):
                raise ValueError(f"n_wheels = {n_wheels} but {len(plist)} parameter sets given")
        if not plist:
            raise ValueError("n_wheels must be >= 1")
        spokes = {p.spokes for p in plist}
        if len(spokes) != 1:
            raise ValueError(f"all wheels of one SpokeWheels must share the spoke count, got {sorted(spokes)}")
        if self.n_spokes and plist[0].spokes != self.n_spokes:
            raise ValueError(f"spokes = {plist[0].spokes}: cannot change the spoke count of running wheels "
                             f"({self.n_spokes})")
        if self.n_spokes and len(plist) != self.n_wheels:
            raise ValueError(f"{len(plist)} parameter sets given for {self.n_wheels} wheels")
        self.law = SpokeLaw.build(plist, spoke_scale(plist[0].spokes))
        self.params = plist
        self.n_wheels = len(plist)
        self.n_spokes = plist[0].spokes
        self._radius_w = np.array([p.radius_m for p in plist])
        self._radius_min = float(self._radius_w.min())
        self._radius_max = float(self._radius_w.max())
        base = np.arange(self.n_spokes) * (2.0 * math.pi / self.n_spokes)
        self._base_trig = np.ascontiguousarray(np.stack([np.cos(base), np.sin(base)]))  # (2, M)
        self._half, self._offsets = -1, np.zeros((1, 0), dtype=np.intp)

    def set_params(self, params: TireParams | Sequence[TireParams]) -> None:
        """Replace parameters (same wheel and spoke count); spoke state is kept.

        Raises:
            ValueError: another spoke or wheel count; the old parameters stay.
        """
        self._set_params(params, self.n_wheels if isinstance(params, TireParams) else None)

    # -- state ------------------------------------------------------------------
    def reset(self, x_m: ArrayLike = 0.0, height_m: ArrayLike = 1.0, spin_rad: ArrayLike = 0.0,
              vx_m_s: ArrayLike = 0.0, vz_m_s: ArrayLike = 0.0, spin_rate_rad_s: ArrayLike = 0.0,
              y_m: ArrayLike = 0.0, vy_m_s: ArrayLike = 0.0) -> None:
        """Place the wheels: every spoke free, energies zeroed; spokes already below
        the surface start unloaded (C = P) on the first step."""
        self._kin = self._checked(x_m, height_m, vx_m_s, vz_m_s, spin_rad, spin_rate_rad_s, y_m, vy_m_s)
        for name in _STATE:
            getattr(self, name)[...] = 0
        self._win_idx = self._all_spokes
        self._win_force = (np.zeros((self.n_wheels, self.n_spokes)), np.zeros((self.n_wheels, self.n_spokes)), None)
        self._win_spring = (self._win_force[0], self._win_force[1], None, 0.0)
        self._any_contact = False
        self._lateral = False
        self.time_s = 0.0
        self._initialised = True

    def snapshot(self) -> dict[str, object]:
        """A deep copy of the whole state, for :meth:`restore`."""
        snap: dict[str, object] = {k: getattr(self, k).copy() for k in _STATE}
        copy = lambda a: a.copy() if isinstance(a, np.ndarray) else a  # noqa: E731 - None and floats as they are
        snap.update(time_s=self.time_s, initialised=self._initialised, params=list(self.params),
                    kin=self._kin.copy(), any_contact=self._any_contact, lateral=self._lateral,
                    window=(self._win_idx.copy(), tuple(map(copy, self._win_force)), tuple(map(copy, self._win_spring))))
        return snap

    def restore(self, snap: dict[str, object]) -> None:
        """Return to a :meth:`snapshot`."""
        self.set_params(snap["params"])  # type: ignore[arg-type]
        for key in _STATE:
            getattr(self, key)[...] = snap[key]
        self._kin = snap["kin"].copy()  # type: ignore[union-attr]
        self.time_s = float(snap["time_s"])  # type: ignore[arg-type]
        self._initialised = bool(snap["initialised"])
        self._any_contact = bool(snap["any_contact"])
        self._lateral = bool(snap["lateral"])
        self._win_idx, self._win_force, self._win_spring = snap["window"]  # type: ignore[misc]

    @property
    def dissipated_j(self) -> Array:
        """Slip, exit, damping and bulldozing losses and the terrain's work since reset [J]."""
        return (self.slip_dissipation_j + self.exit_loss_j + self.damping_dissipation_j
                + self.bulldozing_dissipation_j + self.terrain_work_j)

    def phase_counts(self) -> NDArray[np.int64]:
        """(N, 5) spokes per phase, columns in :class:`Phase` order."""
        n, kinds = self.n_wheels, len(Phase)  # one pass: codes offset per wheel, then counted
        codes = self.phase + (kinds * np.arange(n, dtype=np.intp))[:, None]
        return np.bincount(codes.ravel(), minlength=kinds * n).reshape(n, kinds)

    def contact_arc_rad(self) -> Array:
        """Arc of circumference in contact per wheel [rad]."""
        return (self.phase != Phase.FREE).sum(axis=1) * (2.0 * math.pi / self.n_spokes)

    @property
    def spoke_force_n(self) -> Array:
        """(N, M, 2) force of the terrain on each spoke in the wheel plane, (x, z) [N]."""
        out = np.zeros((self.n_wheels, self.n_spokes, 2))
        out[self._rows, self._win_idx, 0] = self._win_force[0]
        out[self._rows, self._win_idx, 1] = self._win_force[1]
        return out

    @property
    def spoke_force_y_n(self) -> Array:
        """(N, M) lateral force of the terrain on each spoke, along +y (left) [N]."""
        out = np.zeros((self.n_wheels, self.n_spokes))
        if self._win_force[2] is not None:
            out[self._rows, self._win_idx] = self._win_force[2]
        return out

    @property
    def spoke_angle_rad(self) -> Array:
        """(N, M) spoke angles from the downward vertical, wrapped to (-pi, pi] [rad]."""
        phi = 2.0 * np.pi * np.arange(self.n_spokes)[None, :] / self.n_spokes - self._kin[4][:, None]
        return np.angle(np.exp(1j * phi))

    def contact_spokes(self, row: int) -> tuple[NDArray[np.intp], Array, Array]:
        """Wheel ``row``'s spokes in contact: their indices, their (k, 3) anchors C relative to the
        hub (x, y, z) [m] and the (k, 3) forces of the terrain on them (x, y, z) [N].

        The values of ``spoke_points(lateral=True)["anchor"]``, ``spoke_force_n`` and
        ``spoke_force_y_n`` at those spokes, for one wheel, without building every spoke of
        every wheel (a spoke cloud needs only these, 100 times a second per wheel).
        """
        inside = np.flatnonzero(self.phase[row] != Phase.FREE)
        win = self._win_idx[row]
        fx, _, _, anchor_z = self._win_spring
        height = np.full(self.n_spokes, -self._kin[1][row])
        height[win] = np.broadcast_to(anchor_z, np.shape(fx))[row]
        force = np.zeros((self.n_spokes, 3))
        force[win, 0], force[win, 2] = self._win_force[0][row], self._win_force[1][row]
        if self._win_force[2] is not None:
            force[win, 1] = self._win_force[2][row]
        anchor = np.stack([self.anchor_x_m[row, inside], self.anchor_y_m[row, inside], height[inside]], axis=1)
        return inside, anchor, force[inside]

    def spoke_points(self, lateral: bool = False) -> dict[str, Array]:
        """(N, M, 2) points of every spoke relative to the hub, (x, z) [m]: the tip P, the
        terrain anchor C (below the surface where a rut or excavation lies) and the spring
        junction T = C - (s_f∥ F_x, z), z the terrain spring's normal compression (NaN where free).
        With ``lateral``, (N, M, 3) in (x, y, z): C at y = anchor_y_m, T at C - s_f_lat F_y."""
        phi = self.spoke_angle_rad
        r = self._radius_w[:, None]
        n, m = self.n_wheels, self.n_spokes
        free = self.phase == Phase.FREE
        tip = np.stack([r * np.sin(phi), -r * np.cos(phi)], axis=-1)
        fx, fz, z, anchor_z = self._win_spring
        rows, idx = self._rows, self._win_idx
        spring = np.zeros((n, m, 3))
        spring[rows, idx, 0], spring[rows, idx, 1] = fx, fz
        spring[rows, idx, 2] = np.broadcast_to(self.law.sf_perp, np.shape(fz)) * fz if z is None else z
        height = np.broadcast_to(-self._kin[1][:, None], (n, m)).copy()
        height[rows, idx] = np.broadcast_to(anchor_z, np.shape(fx))
        anchor = np.stack([self.anchor_x_m, height], axis=-1)
        junction = anchor - np.stack([np.broadcast_to(self.law.sf_par, (n, m)) * spring[..., 0], spring[..., 2]],
                                     axis=-1)
        if lateral:
            side = self.anchor_y_m - np.broadcast_to(self.law.sf_lat, (n, m)) * self.spoke_force_y_n
            tip = np.stack([tip[..., 0], np.zeros((n, m)), tip[..., 1]], axis=-1)
            anchor = np.stack([anchor[..., 0], self.anchor_y_m, anchor[..., 1]], axis=-1)
            junction = np.stack([junction[..., 0], side, junction[..., 1]], axis=-1)
        for arr in (anchor, junction):
            arr[free] = np.nan
        return {"tip": tip, "anchor": anchor, "junction": junction}

    @property
    def kinematics(self) -> Array:
        """(8, N) the last kinematics, rows as :data:`KINEMATIC_FIELDS`."""
        return self._kin.copy()

    # -- stepping ---------------------------------------------------------------
    def step(self, dt: float, x_m: ArrayLike, height_m: ArrayLike, vx_m_s: ArrayLike, vz_m_s: ArrayLike,
             spin_rad: ArrayLike, spin_rate_rad_s: ArrayLike, y_m: ArrayLike = 0.0, vy_m_s: ArrayLike = 0.0,
             max_substeps: int | None = None) -> None:
        """Advance by ``dt`` [s] to the given end-of-step hub kinematics.

        Args:
            x_m, y_m: hub position along the heading and along the axle [m] (their
            changes move the anchors; the hub frame does not yaw); height_m: hub
            centre height above the undisturbed surface [m]; vx_m_s, vy_m_s,
            vz_m_s: hub velocity [m/s] (non-spinning hub frame, x forward, y left,
            z up); spin_rad, spin_rate_rad_s: wheel spin angle and rate about +y
            [rad, rad/s]. Each a scalar or (N,).
            max_substeps: a tighter substep limit for this step only (a caller's
            compute budget); ``substeps_capped`` tells whether it cut the substeps
            the accuracy limits asked for.

        Raises:
            KinematicsError: a value is NaN or infinite, or dt is not > 0;
                the state is left exactly as it was.
        """
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0.0):
            raise KinematicsError(f"dt = {dt!r}: must be finite and > 0")
        if self._compiled is not None and self._initialised:
            six = (x_m, height_m, vx_m_s, vz_m_s, spin_rad, spin_rate_rad_s)
            planar = isinstance(y_m, (int, float)) and isinstance(vy_m_s, (int, float)) and y_m == 0.0 and vy_m_s == 0.0
            try:  # all scalars or all (N,): checked, planned and stepped in the compiled kernels
                values = np.array(six if planar else six + (y_m, vy_m_s), dtype=float)
            except (ValueError, TypeError):  # mixed shapes (or bad input: raises here, nothing changed)
                values = self._checked(*six, y_m, vy_m_s)
            if values.ndim == 1 or values.ndim == 2 and values.shape[1] == self.n_wheels:
                sub = self.substepping
                cap = sub.max_substeps if max_substeps is None else max(1, min(sub.max_substeps, int(max_substeps)))
                if self._compiled(self, values.reshape(len(values), -1), float(dt), cap) != NOT_FINITE:
                    return
        new = self._checked(x_m, height_m, vx_m_s, vz_m_s, spin_rad, spin_rate_rad_s, y_m, vy_m_s)
        if not self._initialised:
            self.reset(new[0], new[1], new[4], new[2], new[3], new[5], new[6], new[7])
        start = self._kin
        self.time_s += dt
        ratio = np.minimum(start[1], new[1]) / self._radius_w
        lowest = float(ratio.min())
        if lowest >= 1.0 and not self._any_contact:
            self._kin = new  # free flight: nothing touches, outputs stay zero
            self.substeps_last = 0
            self.substeps_capped = False
            self.damping_power_w[:] = 0.0
            self.bulldozing_power_w[:] = 0.0
            return
        sub = self.substepping
        change = np.abs(new - start).max(axis=1)
        dspin = float(change[4])
        lateral = self.always_3d or self._lateral or bool(change[6] > 0.0)
        wanted = max(dspin / sub.max_angle_rad,
                     max(float(change[0]), float(change[1]), float(change[6]))
                     / (sub.max_travel_fraction * self._radius_min)) - 1e-9
        cap = sub.max_substeps if max_substeps is None else max(1, min(sub.max_substeps, int(max_substeps)))
        n_sub = cap if wanted > cap else max(1, math.ceil(wanted))
        self.substeps_last = n_sub
        self.substeps_capped = wanted > n_sub
        self.disc_iterations_last = 0
        win = ContactWindow(self, self._window(start, new, lowest, dspin), start, lateral)
        increment = (new - start) / n_sub
        for k in range(1, n_sub + 1):
            win.substep(new if k == n_sub else start + k * increment, increment, dt / n_sub, last=k == n_sub)
        win.store()
        self._kin = new

    def _window(self, start: Array, new: Array, lowest: float, dspin: float) -> NDArray[np.intp]:
        """Spoke indices that can touch the terrain during this step, per wheel."""
        m = self.n_spokes
        per_rad = m / (2.0 * math.pi)
        half = self._window_half(lowest, dspin)
        if 2 * half + 1 >= m:
            return self._all_spokes
        if half != self._half:
            self._half, self._offsets = half, np.arange(-half, half + 1)[None, :]
        centre = np.rint((start[4] + new[4]) * (0.5 * per_rad)).astype(np.intp)[:, None]
        return (centre + self._offsets) % m

    def _window_half(self, lowest: float, dspin: float) -> int:
        """Half-width of the window in spokes: the arc below the surface at the lowest height, plus the spin."""
        return math.ceil((math.acos(max(-1.0, min(1.0, lowest))) + dspin) * (self.n_spokes / (2.0 * math.pi))) + 2

    def _checked(self, *values: ArrayLike) -> Array:
        n, rows = self.n_wheels, len(KINEMATIC_FIELDS)
        try:
            y, vy = values[6], values[7]
            if isinstance(y, (int, float)) and isinstance(vy, (int, float)) and y == 0.0 and vy == 0.0:
                # planar callers: six values (all scalars or all (N,)) and the default lateral zeros
                six = np.array(values[:6], dtype=float)
                out = np.zeros((rows,) + six.shape[1:])
                out[:6] = six
            else:
                out = np.array(values, dtype=float)  # fast path: all scalars or all (N,)
        except (ValueError, TypeError):
            out = np.empty((rows, n))
            for i, (name, value) in enumerate(zip(KINEMATIC_FIELDS, values)):
                try:
                    out[i] = np.broadcast_to(np.asarray(value, dtype=float), (n,))
                except (ValueError, TypeError):
                    raise KinematicsError(f"{name} = {value!r}: expected a number or {n} numbers") from None
        if out.shape != (rows, n):
            try:
                out = np.array(np.broadcast_to(out.reshape(rows, -1), (rows, n)))
            except ValueError:
                raise KinematicsError(f"kinematics of shape {out.shape[1:]} do not match {n} wheels") from None
        if not np.isfinite(out).all():
            i, w = np.argwhere(~np.isfinite(out))[0]
            raise KinematicsError(f"{KINEMATIC_FIELDS[i]} = {float(out[i, w])!r} for wheel {w}: must be finite")
        return out
