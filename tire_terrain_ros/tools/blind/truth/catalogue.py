"""The withheld mechanisms of the blind suite and the diagnosis candidates that count as naming them.

One table, :data:`MECHANISMS`. Each truth mechanism is either *in the
library* (a candidate of the diagnosis stands for the same physical cause, in
another functional form; naming one of ``right`` is right) or *outside* it (no
candidate models the cause; the only right answers are "not explained", or
"partly explained" with nothing wrongly named). The truth forms are written in
:mod:`.soil` (steady) and :mod:`.series` (time series), never with candidate or
effect code.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

LIBRARY = "library"
OUTSIDE = "outside"
STEADY = "steady"
SERIES = "series"


@dataclass(frozen=True)
class Mechanism:
    """A cause the suite withholds from the diagnosis.

    Attributes:
        name: key in labels and tables.
        where: :data:`LIBRARY` or :data:`OUTSIDE` the candidate library.
        kinds: data kinds it is drawn for (steady tables, time series).
        right: candidate names that count as naming it (empty when outside).
        truth_form: how the truth makes it.
        candidate_form: the form of the candidate that should name it, or why none can.
    """

    name: str
    where: str
    kinds: tuple[str, ...]
    right: tuple[str, ...]
    truth_form: str
    candidate_form: str


MECHANISMS: dict[str, Mechanism] = {m.name: m for m in (
    # ---- in the library: the cause is a candidate's, the form is not
    Mechanism("soil_rebound", LIBRARY, (STEADY,), ("plastic",),
              "behind the deepest point the soil unloads along a line of slope sigma'/lambda (rebound ratio "
              "lambda down to 0.1), so the rear contact is shorter",
              "permanent set rho x the spoke's deepest penetration"),
    Mechanism("excavation", LIBRARY, (STEADY,), ("slip_sinkage", "excavation"),
              "the surface under each soil element drops by d (1 - exp(-J/L)) with the rim's slip path J over it: "
              "saturating, finite for a locked wheel",
              "terrain dug per metre of anchor slip (linear, unbounded); Lyasko / Ding saturating laws in slip"),
    Mechanism("soil_wedge", LIBRARY, (STEADY,), ("bulldozing", "soil_wedge"),
              "passive wedge ahead of the rim b (a1 h + a2 h^2) (cohesion and weight terms) against the travel, "
              "tilted up by the wall friction, at every slip including locked",
              "c_b delta^2 against the travel on the hub"),
    Mechanism("shear_mobilisation", LIBRARY, (STEADY,), ("shear",),
              "friction mobilised hyperbolically with each soil element's slip path, J / (J + K_h) (Kondner)",
              "Janosi-Hanamoto mu (1 - exp(-j/K)) on the spoke tip's shear travel"),
    Mechanism("rate_strength", LIBRARY, (STEADY,), ("rate_friction",),
              "friction mu (1 + c (v_j / 10 mm/s)^p) on the rim's slip speed v_j over the soil, p 0.25-0.6, "
              "c up to 0.6",
              "mu (1 + c ln(1 + v / v_ref))"),
    Mechanism("viscous_shear", LIBRARY, (STEADY,), ("damping",),
              "a viscous shear stress eta (v_j / 10 mm/s)^q, q 0.4-0.7 or 1.4-2, independent of the normal stress",
              "linear tip damping c1, c2"),
    Mechanism("sensor_bias", LIBRARY, (STEADY, SERIES), ("offset",),
              "a zero error of the load cell on every test day (plus the day-to-day jitter every case has); in a "
              "time series also a slow thermal drift",
              "a constant offset per component"),
    Mechanism("sensor_dynamics", LIBRARY, (SERIES,), ("lag",),
              "a transport delay then a critically damped second-order sensor",
              "a first-order lag"),
    # ---- outside the library: no candidate models the cause
    Mechanism("compaction_drift", OUTSIDE, (STEADY,), (),
              "soil stiffness and friction grow with the run order within a day as the box compacts",
              "no candidate depends on run order"),
    Mechanism("moisture_days", OUTSIDE, (STEADY,), (),
              "each test day has its own apparent cohesion (moisture): shear strength c + mu sigma, stiffer bearing",
              "no candidate varies by test day (the sinkage zero per day is a nuisance, not a cause)"),
    Mechanism("load_crosstalk", OUTSIDE, (STEADY, SERIES), (),
              "the load channel reads load + kappa x traction, kappa of either sign, up to 0.35",
              "no candidate couples channels (gain and offset act per channel)"),
    Mechanism("rate_weakening", OUTSIDE, (STEADY,), (),
              "friction that falls with the slip speed, mu (1 - c (1 - exp(-v_j / v_w))), c up to 0.6, v_w 10-60 mm/s",
              "rate friction can only rise with the slip velocity; damping only adds resistance"),
    Mechanism("peak_shift", OUTSIDE, (STEADY,), (),
              "Wong-Reece two-region stress: the peak moves to (a0 + a1 i) theta_f with slip index i",
              "no candidate changes the shape of the stress distribution with slip"),
    Mechanism("zero_drift", OUTSIDE, (STEADY,), (),
              "the load-cell zero drifts linearly with the run order through each day (warm-up)",
              "the offset candidate is constant"),
    Mechanism("runout", OUTSIDE, (SERIES,), (),
              "an eccentric rim: the contact rises and falls once per revolution, which the hub odometry never sees",
              "no candidate depends on the spin angle"),
    Mechanism("soft_patch", OUTSIDE, (SERIES,), (),
              "the terrain's stiffness changes along the track (a softer or harder stretch)",
              "no candidate depends on the position along the track"),
)}


def right_candidates(mechanism: str) -> tuple[str, ...]:
    """Candidate names that count as naming ``mechanism`` (empty for a cause outside the library)."""
    return MECHANISMS[mechanism].right


def in_library(mechanisms: Sequence[str]) -> list[str]:
    """The mechanisms of a truth that a candidate stands for."""
    return [m for m in mechanisms if MECHANISMS[m].where == LIBRARY]


def outside(mechanisms: Sequence[str]) -> list[str]:
    """The mechanisms of a truth that no candidate stands for."""
    return [m for m in mechanisms if MECHANISMS[m].where == OUTSIDE]


def of_kind(kind: str, where: str) -> list[str]:
    """Mechanisms drawn for a data kind, in or outside the library, in table order."""
    return [m.name for m in MECHANISMS.values() if kind in m.kinds and m.where == where]


def table_markdown() -> str:
    """The catalogue as a Markdown table (README, reports)."""
    lines = ["| mechanism | library? | data | truth form | counts as named by |", "| --- | --- | --- | --- | --- |"]
    for m in MECHANISMS.values():
        lines.append(f"| `{m.name}` | {'in' if m.where == LIBRARY else 'outside'} | {', '.join(m.kinds)} | "
                     f"{m.truth_form} | {', '.join(f'`{c}`' for c in m.right) or 'nothing: ' + m.candidate_form} |")
    return "\n".join(lines)
