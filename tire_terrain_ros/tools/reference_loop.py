"""A plain per-spoke Python loop of the spoke model: the benchmark's reference.

It implements the same stepping rules as :class:`SpokeWheels` (same substeps,
onset and loss interpolation, return map) spoke by spoke with ``math`` only,
and K_eff from MODEL.md's closed form in stiffnesses rather than compliances,
so that agreement with the vectorised model is an independent check. Base
model only (no effects, no damping); slow on purpose.
"""
from __future__ import annotations

import math
from typing import Sequence

from ..model.params import TireParams
from ..model.wheel import Substepping


def _k_eff(kwp: float, kwr: float, kfp: float, kfr: float, c: float, s: float) -> tuple[float, float, float]:
    """MODEL.md closed form; rigid parts (inf) are taken as limits."""
    if math.isinf(kwp) and math.isinf(kwr):
        return kfp, 0.0, kfr
    if math.isinf(kfp) and math.isinf(kfr):
        k11 = kwp * c * c + kwr * s * s
        k12 = (kwp - kwr) * c * s
        k22 = kwp * s * s + kwr * c * c
        return k11, k12, k22
    d = kfr * kfp + kfr * (kwp * c * c + kwr * s * s) + kfp * (kwp * s * s + kwr * c * c) + kwp * kwr
    k11 = kfp * (kfr * (kwp * c * c + kwr * s * s) + kwp * kwr) / d
    k12 = kfr * kfp * (kwp - kwr) * 2.0 * s * c / (2.0 * d)
    k22 = kfr * (kfp * (kwp * s * s + kwr * c * c) + kwp * kwr) / d
    return k11, k12, k22


class LoopWheels:
    """Same interface subset as SpokeWheels: reset, step, wheel forces and torque,
    per-spoke phases, stored energy, work in and slip dissipation."""

    def __init__(self, params: TireParams, n_wheels: int, substepping: Substepping = Substepping()) -> None:
        if params.c1 or params.c2 or params.effects.active:
            raise ValueError("the reference loop covers the base model only (no damping, no effects)")
        self.p, self.n, self.m, self.sub = params, n_wheels, params.spokes, substepping
        scale = 2.0 * math.pi / self.m
        self.k = tuple(getattr(params, k) * scale for k in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp"))
        self.sf = (1.0 / (params.k_f_par * scale), 1.0 / (params.k_f_perp * scale))
        self.kin = [[0.0] * 6 for _ in range(n_wheels)]
        self.state = [[[False, 0.0, -1.0] for _ in range(self.m)] for _ in range(n_wheels)]  # contact, anchor, pen
        self.force_x_n = [0.0] * n_wheels
        self.force_z_n = [0.0] * n_wheels
        self.torque_y_nm = [0.0] * n_wheels
        self.phase = [[0] * self.m for _ in range(n_wheels)]
        self.energy = [[0.0] * self.m for _ in range(n_wheels)]
        self.work_in_j = [0.0] * n_wheels
        self.slip_dissipation_j = [0.0] * n_wheels
        self.exit_loss_j = [0.0] * n_wheels
        self.last_spin = [0.0] * n_wheels

    def reset(self, x_m: float, height_m: float, spin_rad: float | Sequence[float]) -> None:
        """Place the wheels (spin per wheel or shared), all spokes free."""
        r = self.p.radius_m
        spins = [float(spin_rad)] * self.n if isinstance(spin_rad, (int, float)) else [float(v) for v in spin_rad]
        self.last_spin = list(spins)
        for w in range(self.n):
            self.kin[w] = [x_m, height_m, 0.0, 0.0, spins[w], 0.0]
            for i in range(self.m):
                phi = 2.0 * math.pi * i / self.m - spins[w]
                self.state[w][i] = [False, 0.0, r * math.cos(phi) - height_m]

    def step(self, dt: float, kin: Sequence[Sequence[float]]) -> None:
        """kin[w] = (x, height, vx, vz, spin, spin_rate) at the end of the step."""
        sub = self.sub
        r = self.p.radius_m
        for w in range(self.n):
            start, new = self.kin[w], list(kin[w])
            n_sub = int(min(sub.max_substeps, max(1, math.ceil(max(
                abs(new[4] - start[4]) / sub.max_angle_rad,
                max(abs(new[0] - start[0]), abs(new[1] - start[1])) / (sub.max_travel_fraction * r)) - 1e-9))))
            for k in range(1, n_sub + 1):
                cur = new if k == n_sub else [a + k * (b - a) / n_sub for a, b in zip(start, new)]
                self._substep(w, cur, (new[0] - start[0]) / n_sub)
            self.kin[w] = new

    def _substep(self, w: int, kin: Sequence[float], dx_hub: float) -> None:
        r, mu = self.p.radius_m, self.p.mu
        kwp, kwr, kfp, kfr = self.k
        fx_sum = fz_sum = tau_sum = 0.0
        eta = kin[1]
        for i in range(self.m):
            contact_was, anchor, pen_was = self.state[w][i]
            phi = 2.0 * math.pi * i / self.m - kin[4]
            c, s = math.cos(phi), math.sin(phi)
            pen = r * c - eta
            anchor -= dx_hub
            if pen <= 0.0:
                if contact_was:  # leaving: work to the crossing, slip there, the rest is lost
                    self._leave(w, i, anchor, pen_was, pen, phi, kin, dx_hub)
                self.state[w][i] = [False, anchor, pen]
                self.phase[w][i] = 0
                self.energy[w][i] = 0.0
                continue
            if not contact_was:
                prev_phi = 2.0 * math.pi * i / self.m - self.last_spin[w]
                before = min(pen_was, 0.0)
                f = before / (before - pen)
                sin_at = math.sin(prev_phi) + f * (s - math.sin(prev_phi))
                anchor = r * sin_at - (1.0 - f) * dx_hub
            k11, k12, k22 = _k_eff(kwp, kwr, kfp, kfr, c, s)
            tip = r * s
            slope_f, slope_b = k11 + mu * k12, k11 - mu * k12
            lo = tip - (mu * k22 + k12) * pen / slope_f if slope_f > 0.0 else -math.inf
            hi = tip + (mu * k22 - k12) * pen / slope_b if slope_b > 0.0 else math.inf
            held = tip - anchor
            e_held = 0.5 * (k11 * held * held - 2.0 * k12 * held * pen + k22 * pen * pen)
            moved = min(max(anchor, lo), hi)
            tol = 1e-12 * r
            self.phase[w][i] = 2 if moved > anchor + tol else 3 if moved < anchor - tol else 1
            anchor = moved
            dx = tip - anchor
            fx = k12 * pen - k11 * dx
            fz = k22 * pen - k12 * dx
            e_new = 0.5 * (fz * pen - fx * dx)
            self.work_in_j[w] += e_held - (self.energy[w][i] if contact_was else 0.0)
            self.slip_dissipation_j[w] += e_held - e_new
            self.energy[w][i] = e_new
            fx_sum += fx
            fz_sum += fz
            tau_sum += (self.sf[0] - self.sf[1]) * fx * fz - anchor * fz - eta * fx
            self.state[w][i] = [True, anchor, pen]
        self.force_x_n[w], self.force_z_n[w], self.torque_y_nm[w] = fx_sum, fz_sum, tau_sum
        self.last_spin[w] = kin[4]

    def _leave(self, w: int, i: int, anchor: float, pen_was: float, pen: float, phi: float,
               kin: Sequence[float], dx_hub: float) -> None:
        r, mu = self.p.radius_m, self.p.mu
        g = pen_was / (pen_was - pen)
        prev_phi = 2.0 * math.pi * i / self.m - self.last_spin[w]
        c = math.cos(prev_phi) + g * (math.cos(phi) - math.cos(prev_phi))
        s = math.sin(prev_phi) + g * (math.sin(phi) - math.sin(prev_phi))
        norm = math.hypot(c, s)
        c, s = c / norm, s / norm
        k11, k12, _ = _k_eff(*self.k, c, s)
        at = anchor + (1.0 - g) * dx_hub
        tip = r * s
        e_cross = 0.5 * k11 * (tip - at) ** 2
        lo = tip if k11 + mu * k12 > 0.0 else -math.inf
        hi = tip if k11 - mu * k12 > 0.0 else math.inf
        e_left = 0.5 * k11 * (tip - min(max(at, lo), hi)) ** 2
        self.work_in_j[w] += e_cross - self.energy[w][i]
        self.slip_dissipation_j[w] += e_cross - e_left
        self.exit_loss_j[w] += e_left
