"""One step of the time-stepped wheels on the spokes that may touch the terrain (the contact window).

:class:`~.wheel.SpokeWheels` picks, per step, the spokes around the bottom that can reach
the terrain, and this window advances them substep by substep as (N, W) working arrays:
onset and loss of contact, the return map of :mod:`.law` (planar, or on the friction disc
when anything is deflected along the axle), the losses booked by trapezoids, and the
wheel's outputs summed. It writes the spokes back into the wheels' arrays at the end.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .disc import norm
from .effects import side_wedge_force
from .law import SpokeLaw
from .phase import Phase
from .soil import wedge_direction, wedge_resistance

Array = NDArray[np.float64]

_OUTPUTS_3D = ("force_y_n", "torque_x_nm", "torque_z_nm")


class WheelArrays(Protocol):
    """The arrays of :class:`~.wheel.SpokeWheels` a window reads and writes: (N, M) per spoke, (N,) per wheel."""

    law: SpokeLaw
    n_wheels: int
    phase: NDArray[np.uint8]
    anchor_x_m: Array
    anchor_y_m: Array
    spoke_energy_j: Array
    pen_max_m: Array
    slip_travel_m: Array
    shear_travel_m: Array
    spring_fx_n: Array
    spring_fz_n: Array
    depth_m: Array
    pen_m: Array
    force_x_n: Array
    force_y_n: Array
    force_z_n: Array
    torque_x_nm: Array
    torque_y_nm: Array
    torque_z_nm: Array
    stored_energy_j: Array
    work_in_j: Array
    slip_dissipation_j: Array
    exit_loss_j: Array
    damping_dissipation_j: Array
    bulldozing_dissipation_j: Array
    terrain_work_j: Array
    damping_power_w: Array
    bulldozing_power_w: Array
    disc_iterations_last: int
    _rows: NDArray[np.intp]
    _base_trig: Array
    _radius_w: Array
    _win_idx: NDArray[np.intp]
    _win_force: tuple[Array, Array, Array | None]
    _win_spring: tuple[Array, Array, Array | None, Array | float]
    _lateral: bool
    _any_contact: bool


class ContactWindow:
    """The spokes of one step that may be in contact, as (N, W) working arrays.

    A handful of whole-array operations per substep; rare events (onset, loss
    of contact) touch masked subsets only.
    """

    def __init__(self, wheels: WheelArrays, idx: NDArray[np.intp], start: Array, lateral: bool = False) -> None:
        self.w, self.idx, rows = wheels, idx, wheels._rows
        self.law = wheels.law
        self.base_cos, self.base_sin = wheels._base_trig[0][idx], wheels._base_trig[1][idx]
        self.anchor = wheels.anchor_x_m[rows, idx]
        self.lateral = lateral
        if lateral:
            self.anchor_y = wheels.anchor_y_m[rows, idx]
            self.spring_fy = self.anchor_y / self.law.s_lat  # the lateral spring is linear: F_y = c_y / s_lat
        self.energy = wheels.spoke_energy_j[rows, idx]
        self.spring_fx = wheels.spring_fx_n[rows, idx]
        self.contact = wheels.phase[rows, idx] != Phase.FREE
        self.terrain = self.law.history  # the surface under a spoke moves: book the terrain's work
        self.history = self.terrain or self.law.shear
        if self.history:
            self.pen_max = wheels.pen_max_m[rows, idx]
            self.slip_travel = wheels.slip_travel_m[rows, idx]
            self.shear_travel = wheels.shear_travel_m[rows, idx]
        if self.terrain:
            self.spring_fz = wheels.spring_fz_n[rows, idx]
            self.depth = wheels.depth_m[rows, idx]
        self.start = start
        self.cos = self.sin = self.pen = None  # the previous substep's geometry, made when needed
        self.phase = wheels.phase[rows, idx]
        self.anchor_z: Array | None = None

    def _trig(self, spin: Array) -> tuple[Array, Array]:
        """cos and sin of phi = 2 pi i / M - spin: the spokes' base angles turned by the spin (two products
        per spoke; also what the compiled kernel computes, to the bit)."""
        c, s = np.cos(spin)[:, None], np.sin(spin)[:, None]
        return self.base_cos * c + self.base_sin * s, self.base_sin * c - self.base_cos * s

    def _previous(self) -> tuple[Array, Array, Array]:
        if self.pen is None:
            self.cos, self.sin = self._trig(self.start[4])
            geo = self.law.radius * self.cos - self.start[1][:, None]
            # over a rut or dig, the penetration of the last substep (a dig booked since then acts in this step)
            self.pen = np.where(self.pen_max > 0.0, self.w.pen_m[self.w._rows, self.idx], geo) if self.history else geo
        return self.cos, self.sin, self.pen  # type: ignore[return-value]

    def _effective(self, geo: Array, cos_phi: Array) -> Array:
        """Penetration the springs see; a spoke over its own rut (pen_max > 0) sees the rut."""
        return np.where(self.pen_max > 0.0,
                        self.law.effective_penetration(geo, self.pen_max, self.slip_travel, cos_phi), geo)

    def substep(self, kin: Array, increment: Array, dt: float, last: bool = True) -> None:
        law = self.law
        radius = law.radius
        cos_phi, sin_phi = self._trig(kin[4])
        geo = radius * cos_phi - kin[1][:, None]
        pen = geo
        if self.history:
            prev_sin = self._previous()[1]
            pen = self._effective(geo, cos_phi)
        contact = pen > 0.0
        was = self.contact
        dx_hub = increment[0][:, None]
        anchor = self.anchor - dx_hub  # C is fixed on the ground while the hub moves
        lateral = self.lateral
        if lateral:
            dy_hub = increment[6][:, None]
            anchor_y = self.anchor_y - dy_hub
        changed = contact != was
        leaving = was & changed
        share = None  # share of the substep in contact, for the terrain's work
        if changed.any():
            prev_cos, prev_sin, prev_pen = self._previous()
            onset = contact & changed
            if onset.any():  # C = P where the tip crossed the surface
                before = np.minimum(prev_pen[onset], 0.0)  # > 0 only for a wheel placed below the surface
                f = before / (before - pen[onset])
                sin_at = prev_sin[onset] + f * (sin_phi[onset] - prev_sin[onset])
                anchor[onset] = (np.broadcast_to(radius, pen.shape)[onset] * sin_at
                                 - (1.0 - f) * np.broadcast_to(dx_hub, pen.shape)[onset])
                if lateral:
                    anchor_y[onset] = -(1.0 - f) * np.broadcast_to(dy_hub, pen.shape)[onset]
                if self.history:
                    self.shear_travel[onset] = 0.0
                if self.terrain:
                    share = np.ones(pen.shape)
                    share[onset] = 1.0 - f
        mu = None
        speed = kin[2][:, None] - radius * kin[5][:, None] * cos_phi if law.rate else None
        if lateral and speed is not None:
            speed = norm(speed, kin[7][:, None])  # the tip's sliding speed over the ground
        if self.history:
            tip_move = dx_hub + radius * (sin_phi - prev_sin)
            tip_path = (norm(tip_move, dy_hub) if lateral else np.abs(tip_move)) * contact
            self.shear_travel = self.shear_travel + tip_path
            shear_j = self.shear_travel
            if law.shear:  # at most the path of the soil under the tip since the patch's front passed it
                shear_j = law.soil_shear(shear_j, np.arctan2(sin_phi, cos_phi), kin[1][:, None], kin[2][:, None],
                                         radius * kin[5][:, None], kin[7][:, None] if lateral else 0.0)
            mu = law.friction(shear_j, speed)
        elif law.rate:
            mu = law.friction(None, speed)
        if leaving.any():
            g = self._leave(leaving, cos_phi, sin_phi, pen, anchor, dx_hub, mu,
                            (anchor_y, dy_hub) if lateral else None)
            if self.terrain:
                share = np.ones(pen.shape) if share is None else share
                share[leaving] = g
        # fx, fz, slip loss, e_new, torque_y, energy kept; in 3-D also fy, torque_x, torque_z
        buf = np.empty((9 if lateral else 6,) + pen.shape)
        if lateral:
            res = law.resolve(cos_phi, sin_phi, pen, anchor, contact, mu, out=buf, anchor_y=anchor_y, out_fy=buf[6],
                              held_energy=False)  # buf[2] gets the friction work below
            self.w.disc_iterations_last = max(self.w.disc_iterations_last, res.iterations)
        else:
            res = law.resolve(cos_phi, sin_phi, pen, anchor, contact, mu, out=buf)
        np.multiply(self.energy, was & contact, out=buf[5])
        # friction work -F·dC, trapezoid over the substep (2nd order, like the steady pass; the return
        # map's catch-up e_held - e_new overshoots by ½ dC K dC, 1st order); the end force's rectangle
        # where the force changed side within the substep, so that the loss is never negative
        # the linear disc moves no spoke out of contact; the planar and non-linear maps may (masked)
        moved = res.slip if lateral and not law.nonlinear else res.slip * contact
        trap = (self.spring_fx + res.fx) * moved
        if lateral:
            moved_y = res.slip_y
            trap = trap + (self.spring_fy + res.fy) * moved_y
        np.multiply(trap, -0.5, out=buf[2])
        if (trap > 0.0).any():
            end = -res.fx * moved - res.fy * moved_y if lateral else -res.fx * moved
            np.copyto(buf[2], end, where=trap > 0.0)
        w = self.w
        if self.terrain:
            # the anchor sits this deep below the undisturbed surface; the terrain takes F_z times its increase
            depth = geo - pen
            deeper = depth - self.depth if share is None else (depth - self.depth) * share
            work = 0.5 * ((self.spring_fz + res.fz) * deeper).sum(axis=1)
            w.terrain_work_j += work
            w.work_in_j += work
            self.spring_fz, self.depth = res.fz.copy(), depth
        if self.history:  # the rut stays under a spoke until its tip is above the surface
            over = geo > 0.0
            self.pen_max = np.where(over, np.where(contact, np.maximum(self.pen_max, geo), self.pen_max), 0.0)
            self.slip_travel = np.where(over, self.slip_travel + tip_path, 0.0)  # the tip's path over the soil
            self.shear_travel = self.shear_travel * contact
        if last:
            tol = 1e-12 * w._radius_w.max()
            code = 1 + (res.slip > tol) + 2 * (res.slip < -tol)
            if lateral:  # sliding along the axle only
                code = code + 3 * ((np.abs(res.slip) <= tol) & (np.abs(res.slip_y) > tol))
            self.phase = code.astype(np.uint8) * contact
        self.anchor, self.energy = res.anchor, res.e_new
        if lateral:
            self.anchor_y, self.fy = res.anchor_y, res.fy
            self.spring_fy = res.fy
        self.anchor_z = pen - radius * cos_phi if self.terrain else None  # C's height relative to the hub
        self.spring = (res.fx.copy(), res.fz.copy(), res.z) if law.damped else (res.fx, res.fz, res.z)
        self.spring_fx = self.spring[0]
        self.cos, self.sin, self.pen, self.contact = cos_phi, sin_phi, pen, contact
        self._sum(kin, dt, buf)

    def _leave(self, leaving: NDArray[np.bool_], cos_phi: Array, sin_phi: Array, pen: Array, anchor: Array,
               dx_hub: Array, mu: Array | float | None, lateral: tuple[Array, Array] | None = None) -> Array:
        """Spokes leaving contact: elastic work up to the crossing, slip onto the bounds at zero
        penetration there (with the spoke's own friction limit and spring), and whatever stays
        stored is lost. In 3-D the lateral spring (energy c_y²/(2 s_lat)) keeps at most the force
        the disc allows at zero penetration, sqrt((mu F_z)² - F_x²): none where a, b > 0."""
        law, w, shape = self.law, self.w, pen.shape
        before = np.maximum(self.pen[leaving], 0.0)  # type: ignore[index]
        # a dig at the end of the last step may already have taken the spoke out: crossing at the start (g = 0)
        g = np.divide(before, before - pen[leaving], out=np.zeros_like(before), where=before > 0.0)
        c = self.cos[leaving] + g * (cos_phi[leaving] - self.cos[leaving])  # type: ignore[index]
        s = self.sin[leaving] + g * (sin_phi[leaving] - self.sin[leaving])  # type: ignore[index]
        norm = np.hypot(c, s)
        c, s = c / norm, s / norm
        anchor_at = anchor[leaving] + (1.0 - g) * np.broadcast_to(dx_hub, shape)[leaving]
        friction = np.broadcast_to(law.mu if mu is None else mu, shape)[leaving]
        at = law.take(leaving, shape).resolve(c, s, np.zeros_like(c), anchor_at, np.ones(c.shape, dtype=bool),
                                              friction)
        e_cross, e_left = at.e_held, at.e_new
        if lateral is not None:
            anchor_y, dy_hub = lateral
            s_lat = law.s_lat if np.ndim(law.s_lat) == 0 else np.broadcast_to(law.s_lat, shape)[leaving]
            y_at = anchor_y[leaving] + (1.0 - g) * dy_hub[np.nonzero(leaving)[0], 0]
            e_cross = e_cross + (0.5 / s_lat) * y_at * y_at
            if at.e_new.any():  # a or b <= 0: the disc at zero penetration is not a point
                room = np.sqrt(np.maximum((friction * np.maximum(at.fz, 0.0)) ** 2 - at.fx ** 2, 0.0))
                fy_left = np.clip(y_at / s_lat, -room, room)
                e_left = e_left + 0.5 * s_lat * fy_left * fy_left
        rows = np.nonzero(leaving)[0]
        np.add.at(w.work_in_j, rows, e_cross - self.energy[leaving])
        np.add.at(w.slip_dissipation_j, rows, e_cross - e_left)
        np.add.at(w.exit_loss_j, rows, e_left)
        return g

    def _sum(self, kin: Array, dt: float, buf: Array) -> None:
        """Wheel force and torque about the centre (+y), energy increments; damping acts at P."""
        law, w = self.law, self.w
        fx, fz, z = self.spring
        anchor_z = -kin[1][:, None] if self.anchor_z is None else self.anchor_z
        buf[4] = law.torque(fx, fz, self.anchor, anchor_z, z)
        if self.lateral:
            buf[7], buf[8] = law.torque_xz(fx, self.fy, fz, self.anchor, self.anchor_y, anchor_z, z)
        self.anchor_z_used = anchor_z
        if law.damped:
            r = law.radius
            omega = kin[5][:, None]
            vpx = kin[2][:, None] - r * omega * self.cos
            vpz = kin[3][:, None] - r * omega * self.sin
            fdx, fdz = -law.c1 * vpx * self.contact, -law.c2 * vpz * self.contact
            buf[0] += fdx
            buf[1] += fdz
            buf[4] -= r * (self.cos * fdx + self.sin * fdz)  # (P - B) x F_d, P - B = R (sin, -cos)
            _book(w, "damping", -(fdx * vpx + fdz * vpz).sum(axis=1), dt)
        sums = buf.sum(axis=2)
        w.force_x_n[:] = sums[0]
        w.force_z_n[:] = sums[1]
        w.torque_y_nm[:] = sums[4]
        if self.lateral:
            w.force_y_n[:], w.torque_x_nm[:], w.torque_z_nm[:] = sums[6], sums[7], sums[8]
        elif w._lateral:  # back to planar: nothing is deflected laterally any more
            for name in _OUTPUTS_3D:
                getattr(w, name)[:] = 0.0
        w.work_in_j += sums[3] - sums[5] + sums[2]
        w.slip_dissipation_j += sums[2]
        w.stored_energy_j[:] = sums[3]
        self.total_fx, self.total_fz = buf[0], buf[1]
        self.total_fy = buf[6] if self.lateral else None
        if law.wedge or law.pushes:
            power = np.zeros(w.n_wheels)
            if law.wedge or law.bulldozes:
                # soil pushed ahead of the wheel: a motion resistance against the travel, on the hub
                push = np.zeros(w.n_wheels)
                if law.bulldozes:
                    depth = np.maximum(w._radius_w - kin[1], 0.0)
                    push -= _per_wheel(law.bulldozing_n_m2, w.n_wheels) * depth * depth * np.sign(kin[2])
                if law.wedge:  # Bekker's wedge on the deepest terrain point under the wheel, slip sinkage included
                    sinkage = np.where(self.contact, -anchor_z - kin[1][:, None] + (
                        law.sf_perp * fz if z is None else z), 0.0).max(axis=1)
                    push -= wedge_resistance(sinkage, w._radius_w, _per_wheel(law.mu_soil, w.n_wheels),
                                             _per_wheel(law.soil_wedge_weight_n_m3, w.n_wheels),
                                             _per_wheel(law.soil_wedge_cohesion_n_m2, w.n_wheels)) * wedge_direction(kin[2])
                w.force_x_n += push
                power -= push * kin[2]
            if law.side_pushes:  # the side wall's soil wedge against the hub's lateral motion (side_wedge_force)
                wedge = side_wedge_force(_per_wheel(law.side_wedge_n_m3, w.n_wheels), w._radius_w,
                                         w._radius_w - kin[1], kin[2], kin[7])
                # on the planar path nothing else sets the side force: it is the wedge's alone, never summed over steps
                w.force_y_n[:] = (w.force_y_n if self.lateral else 0.0) + wedge
                power -= wedge * kin[7]
            _book(w, "bulldozing", power, dt)

    def store(self) -> None:
        """Write the window back into the wheels' full spoke arrays."""
        w, rows, idx = self.w, self.w._rows, self.idx
        w.anchor_x_m[rows, idx] = self.anchor
        w.spoke_energy_j[rows, idx] = self.energy
        w.spring_fx_n[rows, idx] = self.spring_fx
        w.phase[rows, idx] = self.phase
        if self.history:
            w.pen_max_m[rows, idx] = self.pen_max
            w.slip_travel_m[rows, idx] = self.slip_travel
            w.shear_travel_m[rows, idx] = self.shear_travel
        if self.terrain:
            w.spring_fz_n[rows, idx] = self.spring_fz
            w.depth_m[rows, idx] = self.depth
        if self.history:
            w.pen_m[rows, idx] = self.pen
        w._win_idx = idx
        if self.lateral:
            # free spokes carry no lateral deflection, so a later planar step finds them at y = 0
            self.anchor_y = self.anchor_y * self.contact
            w.anchor_y_m[rows, idx] = self.anchor_y
            w._win_force = (self.total_fx, self.total_fz, self.total_fy)
            w._lateral = bool(self.anchor_y.any())
        else:
            w._win_force = (self.total_fx, self.total_fz, None)
        w._win_spring = (*self.spring, self.anchor_z_used)
        w._any_contact = bool(self.contact.any())


def _book(wheels: WheelArrays, loss: str, power_w: Array, dt: float) -> None:
    """Book a loss at ``power_w`` [W] >= 0: trapezoid in time with the last substep's power, as the
    work of the output forces is integrated; it is also work done on the contact."""
    last = getattr(wheels, f"{loss}_power_w")
    energy = 0.5 * (last + power_w) * dt
    getattr(wheels, f"{loss}_dissipation_j")[:] += energy
    wheels.work_in_j += energy
    last[:] = power_w


def _per_wheel(value: Array | float, n: int) -> Array:
    """A law coefficient (float or (N, 1)) as one value per wheel."""
    return np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (n,))
