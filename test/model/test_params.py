"""Parameter validation: every bad value is named, rigid limits are accepted."""
import math

import pytest

from tire_terrain_ros.model import INF, ParameterError, TireParams
from tire_terrain_ros.model.effects import Effects

from .helpers import tractor


@pytest.mark.parametrize("name, value", [
    ("k_w_par", -1.0), ("k_w_perp", float("nan")), ("k_f_par", 0.0), ("k_f_perp", -INF),
    ("mu", -0.1), ("mu", float("nan")), ("spokes", 2), ("spokes", 3.5), ("radius_m", 0.0), ("radius_m", -0.3),
    ("radius_m", INF), ("c1", -1.0), ("c2", float("nan")),
])
def test_invalid_parameter_is_named_with_its_value(name, value):
    with pytest.raises(ParameterError) as err:
        tractor(**{name: value})
    assert err.value.name == name
    assert f"'{name}'" in str(err.value) and repr(value) in str(err.value)


def test_infinite_stiffness_is_a_valid_rigid_limit():
    p = tractor(k_w_par=INF, k_w_perp=INF)
    assert p.variant == "rigid-on-compliant"
    assert tractor(k_f_par=INF, k_f_perp=INF).variant == "compliant-on-rigid"
    assert tractor().variant == "compliant-on-compliant"


def test_rigid_on_rigid_is_rejected():
    with pytest.raises(ParameterError, match="no normal compliance"):
        tractor(k_w_perp=INF, k_f_perp=INF)


def test_variant_names_force_the_rigid_side():
    values = dict(radius_m=0.3, spokes=90, k_f_par=1e5, k_f_perp=2e5, mu=0.5, variant="rigid-on-compliant")
    p = TireParams.from_mapping(values)
    assert math.isinf(p.k_w_par) and math.isinf(p.k_w_perp)
    with pytest.raises(ParameterError, match="k_w_par.*must be inf"):
        TireParams.from_mapping({**values, "k_w_par": 1e5})
    with pytest.raises(ParameterError, match="variant"):
        TireParams.from_mapping({**values, "variant": "soft-on-soft"})


def test_missing_and_unknown_keys_are_named():
    with pytest.raises(ParameterError, match="'mu'.*missing"):
        TireParams.from_mapping(dict(radius_m=0.3, spokes=90, k_w_par=1, k_w_perp=1, k_f_par=1, k_f_perp=1))
    with pytest.raises(ParameterError, match="'stiffness'.*unknown"):
        TireParams.from_mapping({**tractor().to_mapping(), "stiffness": 3.0})


def test_effects_round_trip_and_validation():
    p = TireParams.from_mapping({**tractor().to_mapping(), "effects.plastic_ratio": 0.4})
    assert p.effects.plastic_ratio == 0.4 and p.effects.active == ("plastic_ratio",)
    assert TireParams.from_mapping(p.to_mapping()) == p
    with pytest.raises(ParameterError, match="effects.plastic_ratio"):
        Effects(plastic_ratio=1.0)
    with pytest.raises(ParameterError, match="effects.sinkage_exponent"):
        Effects(sinkage_exponent=float("nan"))
