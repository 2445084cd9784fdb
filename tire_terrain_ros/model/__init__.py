"""The spoke model: pure NumPy, no ROS. Usable from a notebook.

    >>> from tire_terrain_ros.model import TireParams, SpokeWheels, steady_rolling
    >>> p = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5,
    ...                k_f_par=3e5, k_f_perp=6e5, mu=0.7)
    >>> round(float(steady_rolling(p, 0.03, 0.1).net_pull_ratio), 3)
    0.288
"""
from .contact import critical_mu, effective_stiffness, lemma3_delta, worst_spoke_angle
from .params import INF, VARIANTS, ParameterError, TireParams
from .loading import LoadDeflection, load_deflection, load_deflection_all_stick, load_deflection_rigid_tyre
from .steady import SteadyRolling, free_rolling_slip_estimate, steady_rolling, steady_state
from .wheel import KinematicsError, Phase, SpokeWheels, Substepping

__all__ = [
    "INF", "VARIANTS", "KinematicsError", "LoadDeflection", "ParameterError", "Phase", "SpokeWheels",
    "SteadyRolling", "Substepping", "TireParams", "critical_mu", "effective_stiffness", "free_rolling_slip_estimate",
    "lemma3_delta", "load_deflection", "load_deflection_all_stick", "load_deflection_rigid_tyre", "steady_rolling",
    "steady_state", "worst_spoke_angle",
]
