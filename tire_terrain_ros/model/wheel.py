"""Time-stepped spoke model of N wheels at once.

Each wheel has M spokes; spoke i sits at phi_i = 2 pi i / M - spin (spin about
+y, REP 103, so forward rolling carries spokes from the front of the patch to
the rear). Per spoke the state is its phase, its terrain anchor C (stored
relative to the hub, so travelled distance costs no precision) and its stored
energy. A step moves the hub linearly from the previous kinematics to the new
ones in substeps small enough that contact onset and loss are located within a
substep and every stick/slip change is a projection on a monotone bound; the
friction law is the return map of MODEL.md (project psi on the feasible set).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .contact import compliances, effective_stiffness, slip_bounds, stored_energy
from .params import TireParams

Array = NDArray[np.float64]

KINEMATIC_FIELDS = ("x_m", "height_m", "vx_m_s", "vz_m_s", "spin_rad", "spin_rate_rad_s")


class Phase(IntEnum):
    """Spoke phase codes (also the wire codes of the node's phase topic)."""

    FREE = 0
    STICK = 1
    FORWARD_SLIP = 2
    BACKWARD_SLIP = 3


class KinematicsError(ValueError):
    """Step input is not finite; the message names the field, wheel and value."""


@dataclass(frozen=True)
class Substepping:
    """Substep limits: per substep the spin may turn at most ``max_angle_rad`` and
    the hub may move at most ``max_travel_fraction`` x R in x or height."""

    max_angle_rad: float = 0.004
    max_travel_fraction: float = 0.004
    max_substeps: int = 10000


class SpokeWheels:
    """N wheels of M spokes, stepped together.

    Args:
        params: one parameter set shared by all wheels, or one per wheel
            (all with the same spoke count).
        n_wheels: number of wheels when ``params`` is a single set.
        substepping: substep limits (see :class:`Substepping`).

    After :meth:`step`, per-wheel outputs are ``force_x_n``, ``force_z_n``
    (terrain on wheel, hub frame x forward z up) and ``torque_y_nm`` (about the
    wheel centre, +y), per-spoke ``phase`` (N, M) and ``spoke_force_n`` (N, M, 2),
    and energies ``stored_energy_j``, ``work_in_j``, ``slip_dissipation_j``,
    ``exit_loss_j``, ``damping_dissipation_j`` (cumulative since reset).
    """

    def __init__(self, params: TireParams | Sequence[TireParams], n_wheels: int | None = None,
                 substepping: Substepping = Substepping()) -> None:
        self.substepping = substepping
        self._set_params(params, n_wheels)
        n, m = self.n_wheels, self.n_spokes
        self._base_cos = np.cos(2.0 * np.pi * np.arange(m) / m)[None, :]
        self._base_sin = np.sin(2.0 * np.pi * np.arange(m) / m)[None, :]
        self._rows = np.arange(n)[:, None]
        self._all_spokes = np.broadcast_to(np.arange(m)[None, :], (n, m))
        self.phase = np.zeros((n, m), dtype=np.uint8)
        self.anchor_x_m = np.zeros((n, m))  # C relative to the hub [m]
        self.spoke_energy_j = np.zeros((n, m))
        self.force_x_n = np.zeros(n)
        self.force_z_n = np.zeros(n)
        self.torque_y_nm = np.zeros(n)
        self.stored_energy_j = np.zeros(n)
        self.work_in_j = np.zeros(n)
        self.slip_dissipation_j = np.zeros(n)
        self.exit_loss_j = np.zeros(n)
        self.damping_dissipation_j = np.zeros(n)
        self.time_s = 0.0
        self.substeps_last = 0
        self._kin = np.zeros((6, n))
        self._initialised = False
        self._any_contact = False
        self._win_rows, self._win_idx = self._rows, self._all_spokes
        self._win_force = (np.zeros((n, m)), np.zeros((n, m)))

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
        if hasattr(self, "params") and plist[0].spokes != self.n_spokes:
            raise ValueError(f"spokes = {plist[0].spokes}: cannot change the spoke count of running wheels "
                             f"({self.n_spokes})")
        self.params = plist
        self.n_wheels = len(plist)
        self.n_spokes = plist[0].spokes

        shared = all(p == plist[0] for p in plist)

        def col(values: list[float]) -> Array | float:
            # one shared set: plain floats, which numpy combines fastest
            return float(values[0]) if shared else np.asarray(values, dtype=float)[:, None]

        per = [compliances(p, scale=p.spokes / (2.0 * math.pi)) for p in plist]
        self._sw_par, self._sw_perp, self._sf_par, self._sf_perp = (col([c[i] for c in per]) for i in range(4))
        self._radius = col([p.radius_m for p in plist])
        # K_eff from compliances: s11 = a1 + d cos², s22 = a2 - d cos², s12 = d cos sin
        self._a1 = self._sf_par + self._sw_perp
        self._a2 = self._sf_perp + self._sw_par
        self._d = self._sw_par - self._sw_perp
        self._couple_coef = self._sf_par - self._sf_perp
        self._radius_w = np.array([p.radius_m for p in plist])
        self._mu = col([p.mu for p in plist])
        self._c1 = col([p.c1 * p.spoke_arc_rad for p in plist])
        self._c2 = col([p.c2 * p.spoke_arc_rad for p in plist])
        self._damped = any(p.c1 > 0.0 or p.c2 > 0.0 for p in plist)
        self._couple = any(p.k_f_par != p.k_f_perp for p in plist)

    def set_params(self, params: TireParams | Sequence[TireParams]) -> None:
        """Replace parameters (same wheel and spoke count); spoke state is kept."""
        n = self.n_wheels
        self._set_params(params, n if isinstance(params, TireParams) else None)
        if self.n_wheels != n:
            self._set_params([self.params[0]] * n, None)
            raise ValueError(f"{len(params)} parameter sets given for {n} wheels")  # type: ignore[arg-type]

    # -- state ------------------------------------------------------------------
    def reset(self, x_m: ArrayLike = 0.0, height_m: ArrayLike = 1.0, spin_rad: ArrayLike = 0.0,
              vx_m_s: ArrayLike = 0.0, vz_m_s: ArrayLike = 0.0, spin_rate_rad_s: ArrayLike = 0.0) -> None:
        """Place the wheels: every spoke free, energies zeroed; spokes already below
        the surface start unloaded (C = P) on the first step."""
        kin = self._checked(x_m, height_m, vx_m_s, vz_m_s, spin_rad, spin_rate_rad_s)
        self._kin = kin
        for arr in (self.anchor_x_m, self.spoke_energy_j, self.force_x_n, self.force_z_n, self.torque_y_nm,
                    self.stored_energy_j, self.work_in_j, self.slip_dissipation_j, self.exit_loss_j,
                    self.damping_dissipation_j):
            arr[...] = 0.0
        self._win_rows, self._win_idx = self._rows, self._all_spokes
        self._win_force = (np.zeros((n_w := self.n_wheels, self.n_spokes)), np.zeros((n_w, self.n_spokes)))
        self.phase[...] = Phase.FREE
        self._any_contact = False
        self.time_s = 0.0
        self._initialised = True

    _STATE = ("phase", "anchor_x_m", "spoke_energy_j", "force_x_n", "force_z_n", "torque_y_nm",
              "stored_energy_j", "work_in_j", "slip_dissipation_j", "exit_loss_j", "damping_dissipation_j")

    def snapshot(self) -> dict[str, object]:
        """A deep copy of the whole state, for :meth:`restore`."""
        snap: dict[str, object] = {k: getattr(self, k).copy() for k in self._STATE}
        snap.update(time_s=self.time_s, initialised=self._initialised, params=list(self.params),
                    kin=self._kin.copy(), any_contact=self._any_contact,
                    window=(self._win_rows, self._win_idx, self._win_force))
        return snap

    def restore(self, snap: dict[str, object]) -> None:
        """Return to a :meth:`snapshot`."""
        self.set_params(snap["params"])  # type: ignore[arg-type]
        for key in self._STATE:
            getattr(self, key)[...] = snap[key]
        self._kin = snap["kin"].copy()  # type: ignore[union-attr]
        self.time_s = float(snap["time_s"])  # type: ignore[arg-type]
        self._initialised = bool(snap["initialised"])
        self._any_contact = bool(snap["any_contact"])
        rows, idx, force = snap["window"]  # type: ignore[misc]
        self._win_rows, self._win_idx, self._win_force = rows, idx, force

    @property
    def dissipated_j(self) -> Array:
        """Slip, exit and damping losses since reset [J]."""
        return self.slip_dissipation_j + self.exit_loss_j + self.damping_dissipation_j

    def phase_counts(self) -> NDArray[np.int64]:
        """(N, 4) spokes per phase, columns in :class:`Phase` order."""
        return np.stack([(self.phase == p).sum(axis=1) for p in Phase], axis=1)

    def contact_arc_rad(self) -> Array:
        """Arc of circumference in contact per wheel [rad]."""
        return (self.phase != Phase.FREE).sum(axis=1) * (2.0 * math.pi / self.n_spokes)

    # -- stepping ---------------------------------------------------------------
    def step(self, dt: float, x_m: ArrayLike, height_m: ArrayLike, vx_m_s: ArrayLike, vz_m_s: ArrayLike,
             spin_rad: ArrayLike, spin_rate_rad_s: ArrayLike) -> None:
        """Advance by ``dt`` [s] to the given end-of-step hub kinematics.

        Args:
            x_m: hub position along the terrain [m]; height_m: hub centre height
            above the undisturbed surface [m]; vx_m_s, vz_m_s: hub velocity [m/s]
            (non-spinning hub frame, x forward, z up); spin_rad, spin_rate_rad_s:
            wheel spin angle and rate about +y [rad, rad/s]. Each a scalar or (N,).

        Raises:
            KinematicsError: a value is NaN or infinite, or dt is not > 0;
                the state is left exactly as it was.
        """
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0.0):
            raise KinematicsError(f"dt = {dt!r}: must be finite and > 0")
        new = self._checked(x_m, height_m, vx_m_s, vz_m_s, spin_rad, spin_rate_rad_s)
        if not self._initialised:
            self.reset(new[0], new[1], new[4], new[2], new[3], new[5])
        start = self._kin
        self.time_s += dt
        radius = self._radius_w
        eta_min = np.minimum(start[1], new[1])
        if not self._any_contact and bool(np.all(eta_min >= radius)):
            self._kin = new  # free flight: nothing touches, outputs stay zero
            self.substeps_last = 0
            return
        sub = self.substepping
        dspin = new[4] - start[4]
        travel = np.maximum(np.abs(new[0] - start[0]), np.abs(new[1] - start[1])) / radius
        n_sub = int(min(sub.max_substeps, max(1, math.ceil(max(
            float(np.max(np.abs(dspin))) / sub.max_angle_rad,
            float(np.max(travel)) / sub.max_travel_fraction) - 1e-9))))
        self.substeps_last = n_sub
        rows, idx = self._window(start, new, eta_min, radius, dspin)
        win = _Window(self, rows, idx, start)
        step_kin = (new - start) / n_sub
        dx_hub = step_kin[0][:, None]
        for k in range(1, n_sub + 1):
            kin = new if k == n_sub else start + k * step_kin
            win.substep(kin, dx_hub, dt / n_sub, last=k == n_sub)
        win.store()
        self._kin = new

    def _window(self, start: Array, new: Array, eta_min: Array, radius: Array, dspin: Array
                ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Spoke indices that can touch the terrain during this step, per wheel."""
        m = self.n_spokes
        rows = self._rows
        phi0 = np.arccos(np.clip(eta_min / radius, -1.0, 1.0))
        half = int(np.max(np.ceil((phi0 + np.abs(dspin)) * (m / (2.0 * math.pi))))) + 2
        if 2 * half + 1 >= m:
            return rows, self._all_spokes
        centre = np.rint(0.5 * (start[4] + new[4]) * (m / (2.0 * math.pi))).astype(np.intp)
        return rows, (centre[:, None] + np.arange(-half, half + 1)[None, :]) % m

    @property
    def spoke_force_n(self) -> Array:
        """(N, M, 2) force of the terrain on each spoke, (x, z) [N]."""
        out = np.zeros((self.n_wheels, self.n_spokes, 2))
        out[self._win_rows, self._win_idx, 0] = self._win_force[0]
        out[self._win_rows, self._win_idx, 1] = self._win_force[1]
        return out

    @property
    def spoke_angle_rad(self) -> Array:
        """(N, M) spoke angles from the downward vertical, wrapped to (-pi, pi] [rad]."""
        phi = 2.0 * np.pi * np.arange(self.n_spokes)[None, :] / self.n_spokes - self._kin[4][:, None]
        return np.angle(np.exp(1j * phi))

    def _checked(self, *values: ArrayLike) -> Array:
        try:
            out = np.array(values, dtype=float)
            if out.shape != (6, self.n_wheels):
                out = np.array(np.broadcast_to(out.reshape(6, -1), (6, self.n_wheels)))
        except ValueError:
            for name, value in zip(KINEMATIC_FIELDS, values):
                shape = np.shape(value)
                if shape not in ((), (1,), (self.n_wheels,)):
                    raise KinematicsError(f"{name}: shape {shape} does not match {self.n_wheels} wheels") from None
            raise KinematicsError(f"kinematics must be numbers, got {values!r}") from None
        if not np.isfinite(out).all():
            i, w = np.argwhere(~np.isfinite(out))[0]
            raise KinematicsError(f"{KINEMATIC_FIELDS[i]} = {out[i, w]!r} for wheel {w}: must be finite")
        return out


class _Window:
    """The spokes of one step that may be in contact, as (N, W) working arrays.

    Written for speed: a handful of whole-array operations per substep, rare
    events (onset, loss of contact, a negative a or b) on masked subsets only.
    """

    def __init__(self, wheels: SpokeWheels, rows: NDArray[np.intp], idx: NDArray[np.intp], start: Array) -> None:
        self.w, self.rows, self.idx = wheels, rows, idx
        self.base_angle = idx * (2.0 * math.pi / wheels.n_spokes)
        self.anchor = wheels.anchor_x_m[rows, idx]
        self.energy = wheels.spoke_energy_j[rows, idx]
        self.contact = wheels.phase[rows, idx] != Phase.FREE
        self.start = start
        self.cos = self.sin = self.pen = None  # the previous substep's geometry, made when needed

    def _trig(self, spin: Array) -> tuple[Array, Array]:
        phi = self.base_angle - spin[:, None]
        return np.cos(phi), np.sin(phi)

    def _previous(self) -> tuple[Array, Array, Array]:
        if self.pen is None:
            self.cos, self.sin = self._trig(self.start[4])
            self.pen = self.w._radius * self.cos - self.start[1][:, None]
        return self.cos, self.sin, self.pen  # type: ignore[return-value]

    def substep(self, kin: Array, dx_hub: Array, dt: float, last: bool = True) -> None:
        w = self.w
        radius, mu = w._radius, w._mu
        cos_phi, sin_phi = self._trig(kin[4])
        pen = radius * cos_phi - kin[1][:, None]
        contact = pen > 0.0
        was = self.contact
        anchor = self.anchor - dx_hub  # C is fixed on the ground while the hub moves
        changed = contact != was
        if changed.any():
            prev_cos, prev_sin, prev_pen = self._previous()
            onset = contact & changed
            if onset.any():  # C = P where the tip crossed the surface
                before = np.minimum(prev_pen[onset], 0.0)  # > 0 only for a wheel placed below the surface
                f = before / (before - pen[onset])
                sin_at = prev_sin[onset] + f * (sin_phi[onset] - prev_sin[onset])
                anchor[onset] = (np.broadcast_to(radius, pen.shape)[onset] * sin_at
                                 - (1.0 - f) * np.broadcast_to(dx_hub, pen.shape)[onset])
            leaving = was & changed
            if leaving.any():
                self._leave(leaving, cos_phi, sin_phi, pen, anchor, dx_hub)
        # K_eff from the summed compliances (rigid parts are exact zeros)
        dcc = w._d * (cos_phi * cos_phi)
        s11 = w._a1 + dcc
        s22 = w._a2 - dcc
        s12 = w._d * (cos_phi * sin_phi)
        inv = 1.0 / (s11 * s22 - s12 * s12)
        k11, k12, k22 = s22 * inv, s12 * -inv, s11 * inv
        k12_pen = k12 * pen
        k22_pen = k22 * pen
        # elastic state with C held: the work the wheel did on the spring
        tip_x = radius * sin_phi
        held = tip_x - anchor
        e_held = (k22_pen - k12 * held) * pen - (k12_pen - k11 * held) * held
        # return map: project C onto the friction bounds beta± >= 0
        mu_k12 = mu * k12
        slope_f = k11 + mu_k12
        slope_b = k11 - mu_k12
        mu_k22_pen = mu * k22_pen
        ok_f = slope_f > 0.0
        ok_b = slope_b > 0.0
        if ok_f.all() and ok_b.all():
            lo = tip_x - (mu_k22_pen + k12_pen) / slope_f
            hi = tip_x + (mu_k22_pen - k12_pen) / slope_b
        else:  # a or b <= 0: that side of the feasible set is open (MODEL.md)
            with np.errstate(divide="ignore", invalid="ignore"):
                lo = np.where(ok_f, tip_x - (mu_k22_pen + k12_pen) / slope_f, -np.inf)
                hi = np.where(ok_b, tip_x + (mu_k22_pen - k12_pen) / slope_b, np.inf)
        moved = np.minimum(np.maximum(anchor, lo), hi)
        dx = tip_x - moved
        fx = k12_pen - k11 * dx
        fz = k22_pen - k12 * dx
        fx *= contact
        fz *= contact
        e_new = 0.5 * (fz * pen - fx * dx)
        w.work_in_j += 0.5 * (e_held * contact).sum(axis=1) - (self.energy * (was & contact)).sum(axis=1)
        w.slip_dissipation_j += 0.5 * (e_held * contact).sum(axis=1) - e_new.sum(axis=1)
        if last:
            shift = moved - anchor
            tol = 1e-12 * w._radius_w.max()
            self.phase = (1 + (shift > tol) + 2 * (shift < -tol)).astype(np.uint8) * contact
        self.anchor = np.where(contact, moved, anchor)
        self.energy = e_new
        self.fx, self.fz = fx, fz
        self.cos, self.sin, self.pen, self.contact = cos_phi, sin_phi, pen, contact
        self._sum(kin, dt)

    def _leave(self, leaving: NDArray[np.bool_], cos_phi: Array, sin_phi: Array, pen: Array, anchor: Array,
               dx_hub: Array) -> None:
        """Spokes leaving contact: elastic work up to the crossing, slip onto the
        bounds at zero penetration there, and whatever stays stored is lost."""
        w, shape = self.w, pen.shape
        g = self.pen[leaving] / (self.pen[leaving] - pen[leaving])
        c = self.cos[leaving] + g * (cos_phi[leaving] - self.cos[leaving])
        s = self.sin[leaving] + g * (sin_phi[leaving] - self.sin[leaving])
        norm = np.hypot(c, s)
        c, s = c / norm, s / norm
        sw_par, sw_perp, sf_par, sf_perp, r, mu = (np.broadcast_to(a, shape)[leaving] for a in (
            w._sw_par, w._sw_perp, w._sf_par, w._sf_perp, w._radius, w._mu))
        k11, k12, k22 = effective_stiffness(c, s, sw_par, sw_perp, sf_par, sf_perp)
        anchor_at = anchor[leaving] + (1.0 - g) * np.broadcast_to(dx_hub, shape)[leaving]
        zero = np.zeros_like(c)
        e_cross = stored_energy(k11, k12, k22, r * s - anchor_at, zero)
        lo, hi = slip_bounds(k11, k12, k22, mu, r * s, zero)
        e_left = stored_energy(k11, k12, k22, r * s - np.clip(anchor_at, lo, hi), zero)
        rows = np.nonzero(leaving)[0]
        np.add.at(w.work_in_j, rows, e_cross - self.energy[leaving])
        np.add.at(w.slip_dissipation_j, rows, e_cross - e_left)
        np.add.at(w.exit_loss_j, rows, e_left)

    def _sum(self, kin: Array, dt: float) -> None:
        """Wheel force and torque about the centre (+y); damping acts at P."""
        w = self.w
        fx, fz = self.fx, self.fz
        # tau = (T - B) x F with T = C - S_f F: the contact couple of eq. 3.6
        torque = self.anchor * fz + kin[1][:, None] * fx
        if w._couple:
            torque -= w._couple_coef * fx * fz
        if w._damped:
            r = w._radius
            omega = kin[5][:, None]
            gate = self.contact * 1.0
            vpx = kin[2][:, None] - r * omega * self.cos
            vpz = kin[3][:, None] - r * omega * self.sin
            fdx, fdz = -w._c1 * vpx * gate, -w._c2 * vpz * gate
            fx, fz = fx + fdx, fz + fdz
            torque = torque + r * (self.cos * fdx + self.sin * fdz)
            power = -(fdx * vpx + fdz * vpz).sum(axis=1) * dt
            w.damping_dissipation_j += power
            w.work_in_j += power
        self.total_fx, self.total_fz = fx, fz
        w.force_x_n[:] = fx.sum(axis=1)
        w.force_z_n[:] = fz.sum(axis=1)
        w.torque_y_nm[:] = -torque.sum(axis=1)

    def store(self) -> None:
        """Write the window back into the wheels' full spoke arrays."""
        w, rows, idx = self.w, self.rows, self.idx
        w.anchor_x_m[rows, idx] = self.anchor
        w.spoke_energy_j[rows, idx] = self.energy
        w.phase[rows, idx] = self.phase
        w._win_rows, w._win_idx = rows, idx
        w._win_force = (self.total_fx, self.total_fz)
        w.stored_energy_j[:] = self.energy.sum(axis=1)
        w._any_contact = bool(self.contact.any())
