"""Soil mechanics of the effects that act beyond the spoke springs, as closed forms.

Vectorised over any array shape; the contact law (:mod:`.law`), the wheel and the
steady pass call them, so the node, the fit and the diagnosis run the same forms.

Excavation (saturating slip sinkage). Lyasko (2010, "Slip sinkage effect in
soil-vehicle mechanics", J. Terramechanics 47(1), 21-31) gives the sinkage of a
slipping wheel as z = z0 (1 + i) / (1 - 0.5 i): it grows with the slip ratio i and
stays finite, 4 z0, at full slip. Ding et al. (2011, J. Terramechanics 48(1),
27-45) measured slip sinkage of planetary rover wheels in sand. The spoke model
expresses that saturation per spoke, in the path j its tip has made over the soil
since contact onset (the shear displacement of Janosi and Hanamoto, 1961, and of
Wong and Reece, 1967, j = R [(theta_f - theta) - (1 - s)(sin theta_f - sin theta)]
for a rigid wheel): the soil dug from under it is
    h(j) = D (1 - exp(-j / L)),
D the saturation depth [m] and L the path over which it builds up [m]. The soil is
carried away by the rim moving over it, whether the terrain spring holds the
motion (stick) or the anchor slides: digging by the anchor's slide alone leaves
a soft terrain spring with a high friction limit (the CMU fit's) with no slide in
rolling, and so no slip sinkage at any rolling slip. A rolling wheel's tip path
grows with |s| = |1 - U/(R omega)| (about |s| times the arc: 0.9 arcs at i = 0.9,
2.3 when braking at i = -0.7); a locked wheel's tips move over the soil by its
whole forward travel, so a dragged locked wheel sinks by at most D more than it
would without slip.

Shear displacement of the soil under a spoke. Janosi and Hanamoto's (1961)
build-up of the shear strength, mu (1 - exp(-j/K)), is a law of the soil's shear
displacement j. Wong (2008, Theory of Ground Vehicles, 4th ed., ch. 2) writes j in
two forms: for a driven wheel the rim point's slip since it entered the contact,
j = R [(theta_f - theta) - (1 - i)(sin theta_f - sin theta)], and for a braked wheel
the slip over the soil element since the contact's front edge passed over it,
j = R [(1 - i_s)(theta_f - theta) - (sin theta_f - sin theta)] with the skid
i_s = 1 - R omega / V, which for a locked wheel is the distance behind the front
edge (Janosi's j = x of a skidding track). Each is the shorter of the two contact
histories: a driven rim passes a soil element in less time than the element spends
under the rim, a braked one in more. A spoke follows its rim point (its tip's path
since contact onset, which a locked wheel's tip makes without end); the soil element
under it has been slid over at most by
    J = R int_{theta}^{theta_f} cos psi |1 - (R omega / V) cos psi| dpsi
in the wheel's plane (the horizontal path of a Winkler element that stays in place
while the hub passes at V; R omega = 0: J = R (sin theta_f - sin theta)) and by
|v_y| / V times the distance behind the front edge across it. The build-up uses
the smaller of the two, so that the soil under a locked or skidding wheel's front
is as fresh as it is, and a driven wheel's spoke keeps Janosi's rim form.

Soil wedge (bulldozing). Bekker's (1969, Introduction to Terrain-Vehicle
Systems) resistance of the soil wedge pushed ahead of a wheel of sinkage z and
radius R, as given by Wong (2008, Theory of Ground Vehicles, 4th ed.) and Li &
Bingham (2022, Terramechanics for LTV modeling and simulation, NASA NTRS
20220010732): R_b = b sin(alpha + phi) / (2 sin alpha cos phi) (2 z c K_c + gamma z² K_gamma)
with the approach angle cos alpha = 1 - z / R. Its factor is ½ + ½ tan phi cot alpha;
b c K_c and b gamma K_gamma lump the width and the soil (two parameters), phi is the
soil's friction angle, tan phi = mu. The smaller edge terms of the full form
(the side wedges, in l0 = z tan²(pi/4 - phi/2)) are left out. It is the horizontal
resistance of the form; no vertical component is modelled.

Grouser thrust (Rankine passive earth pressure). A grouser of height h pushed
through the soil under the rim bears like a small retaining wall in the passive
state: with the rim pressure p as surcharge, K_p p h per unit width,
K_p = tan²(pi/4 + phi/2) (the weight and cohesion terms are small under a loaded
wheel and left out). Spread over the rim, n grousers on radius R add
kappa = K_p h n / (2 pi R) times the normal load to a spoke's tangential limit:
mu -> mu + kappa. The passive wedge reaches h tan(pi/4 + phi/2) ahead of its
grouser; where grousers stand closer, the soil between them moves as a block and
more grousers add nothing: kappa <= sqrt(K_p). h = 0 is off.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Below this hub speed over the ground [m/s] the wedge resistance ramps linearly to zero,
#: so a wheel at rest feels none (a motion resistance; holding comes from the spokes' friction).
WEDGE_REST_SPEED_M_S = 1e-3


def excavation_depth(slip_travel_m: ArrayLike, depth_m: ArrayLike, scale_m: ArrayLike) -> Array:
    """Soil dug from under a spoke after its tip's path j over the soil: D (1 - exp(-j / L)) [m]."""
    return -np.asarray(depth_m) * np.expm1(-np.asarray(slip_travel_m) / np.asarray(scale_m))


def _element_primitive(psi: Array, k: Array) -> Array:
    """G(psi) = int cos psi (1 - k cos psi) dpsi = sin psi - k (psi + sin psi cos psi) / 2."""
    sin = np.sin(psi)
    return sin - k * (psi + sin * np.cos(psi)) * 0.5


def soil_shear_path(radius_m: ArrayLike, phi_rad: ArrayLike, height_m: ArrayLike, vx_m_s: ArrayLike,
                    rim_m_s: ArrayLike, vy_m_s: ArrayLike = 0.0) -> Array:
    """Shear displacement of the soil element under a spoke's tip since the patch's front edge passed it [m].

    The front edge is where the rim meets the undisturbed surface, at theta_f = acos(height / R) on the side
    the hub moves to (v_x's sign). In the plane: R int_{theta}^{theta_f} cos psi |1 - k cos psi| dpsi,
    k = R omega / v_x (the rim speed ``rim_m_s`` = R omega, both signed), in closed form between the roots
    cos psi = 1 / k; across it |v_y / v_x| R (sin theta_f - sin theta); the two as a displacement, their
    hypot. inf where v_x = 0 (no element stays under a wheel that does not move along its heading).
    """
    r = np.asarray(radius_m, dtype=float)
    vx = np.asarray(vx_m_s, dtype=float)
    ahead = np.where(vx < 0.0, -1.0, 1.0)
    speed = np.abs(vx)
    moving = speed > 0.0
    edge = np.arccos(np.clip(np.asarray(height_m, dtype=float) / r, -1.0, 1.0))
    lo = np.clip(ahead * np.asarray(phi_rad, dtype=float), -edge, edge)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(moving, ahead * np.asarray(rim_m_s, dtype=float) / np.where(moving, speed, 1.0), 0.0)
        root = np.where(k > 1.0, np.arccos(1.0 / np.maximum(k, 1.0)), 0.0)
    c1 = np.clip(-root, lo, edge)
    c2 = np.clip(root, lo, edge)
    g_lo, g1, g2, g_hi = (_element_primitive(a, k) for a in (lo, c1, c2, edge))
    along = r * (np.abs(g1 - g_lo) + np.abs(g2 - g1) + np.abs(g_hi - g2))
    with np.errstate(divide="ignore", invalid="ignore"):
        across = np.where(moving, np.abs(np.asarray(vy_m_s, dtype=float)) / np.where(moving, speed, 1.0), 0.0) * (
            r * (np.sin(edge) - np.sin(lo)))
    return np.where(moving, np.hypot(along, across), np.inf)


def passive_coefficient(mu: ArrayLike) -> Array:
    """Rankine's passive earth pressure coefficient tan²(pi/4 + phi/2), phi = atan mu."""
    phi = np.arctan(np.asarray(mu, dtype=float))
    return np.tan(0.25 * np.pi + 0.5 * phi) ** 2


def grouser_friction(mu: ArrayLike, height_m: ArrayLike, count: ArrayLike, radius_m: ArrayLike) -> Array:
    """kappa = min(K_p h n / (2 pi R), sqrt(K_p)): the grousers' share of the tangential limit per unit load."""
    kp = passive_coefficient(mu)
    share = kp * np.asarray(height_m) * np.asarray(count) / (2.0 * np.pi * np.asarray(radius_m))
    return np.minimum(share, np.sqrt(kp))


def wedge_resistance(sinkage_m: ArrayLike, radius_m: ArrayLike, tan_phi: ArrayLike, weight_n_m3: ArrayLike,
                     cohesion_n_m2: ArrayLike) -> Array:
    """Bekker's wedge resistance (½ + ½ tan phi cot alpha)(cohesion z + weight z²) [N], cos alpha = 1 - z/R.

    ``weight_n_m3`` = b gamma K_gamma and ``cohesion_n_m2`` = 2 b c K_c; 0 for z <= 0. A term whose
    coefficient is 0 adds nothing, also at the unbounded sinkage of a locked spoke's unbounded stick.
    """
    z = np.maximum(np.asarray(sinkage_m, dtype=float), 0.0)
    ratio = np.minimum(z / np.asarray(radius_m), 1.0)
    cos_a = 1.0 - ratio
    sin_a = np.sqrt(ratio * (2.0 - ratio))
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = 0.5 + 0.5 * np.asarray(tan_phi) * cos_a / sin_a
        cohesion = np.where(np.asarray(cohesion_n_m2) != 0.0, np.asarray(cohesion_n_m2) * z, 0.0)
        weight = np.where(np.asarray(weight_n_m3) != 0.0, np.asarray(weight_n_m3) * z * z, 0.0)
        return np.where(z > 0.0, factor * (cohesion + weight), 0.0)


def wedge_direction(speed_m_s: ArrayLike) -> Array:
    """sign(v), ramped linearly below WEDGE_REST_SPEED_M_S."""
    v = np.asarray(speed_m_s, dtype=float)
    return v / np.maximum(np.abs(v), WEDGE_REST_SPEED_M_S)
