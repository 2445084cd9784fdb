"""Read tyre parameters from a ROS 2 parameter file, without ROS.

The node and the command line read the same YAML (``--params-file``)::

    tire_terrain_node:          # or /**
      ros__parameters:
        wheels: [rear_left, rear_right]
        tire:                   # shared set
          variant: compliant-on-compliant
          radius_m: 0.85
          ...
        rear_right:
          tire:                 # per-wheel overrides of the shared set
            mu: 0.5

Nested keys flatten to dotted ROS parameter names (``tire.radius_m``,
``rear_right.tire.mu``), exactly as rclpy does.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Mapping

import yaml

from ..errors import TireTerrainError
from ..jsontypes import JSON, JSONMapping
from .params import ParameterError, TireParams

TIRE_PREFIX = "tire."
DEFAULT_WHEELS = ("wheel",)


class ConfigError(TireTerrainError, ValueError):
    """The parameter file cannot be read; the message names the file and key."""


def flatten(tree: JSONMapping, prefix: str = "") -> dict[str, JSON]:
    """Flatten nested mappings to dotted keys, as ROS 2 parameter files do."""
    out: dict[str, JSON] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def read_params_file(path: str | Path, node_name: str = "tire_terrain_node") -> dict[str, JSON]:
    """Flat parameter dict of ``node_name`` (merged over ``/**``) from a params file.

    Raises:
        ConfigError: missing file, bad YAML, or no ``ros__parameters`` section.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read parameter file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a mapping of node names at the top level")
    flat: dict[str, JSON] = {}
    found = False
    for key in ("/**", node_name, "/" + node_name):
        section = doc.get(key)
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            flat.update(flatten(section["ros__parameters"]))
            found = True
    if not found:
        raise ConfigError(f"{path}: no '{node_name}' or '/**' section with 'ros__parameters'")
    return flat


def wheel_names(flat: Mapping[str, object]) -> list[str]:
    """The configured wheel names (``wheels`` parameter), default ``["wheel"]``."""
    names = flat.get("wheels", list(DEFAULT_WHEELS))
    if isinstance(names, str) or not names or not all(isinstance(n, str) and n for n in names):
        raise ConfigError(f"parameter 'wheels' = {names!r}: must be a non-empty list of names")
    if len(set(names)) != len(names):
        raise ConfigError(f"parameter 'wheels' = {names!r}: names must be unique")
    return list(names)


def tire_values(flat: Mapping[str, object], wheel: str | None = None) -> dict[str, object]:
    """Shared ``tire.*`` values with ``<wheel>.tire.*`` overrides, unprefixed."""
    values = {k[len(TIRE_PREFIX):]: v for k, v in flat.items() if k.startswith(TIRE_PREFIX)}
    if wheel is not None:
        own = f"{wheel}.{TIRE_PREFIX}"
        values.update({k[len(own):]: v for k, v in flat.items() if k.startswith(own)})
    return values


def tire_params(flat: Mapping[str, object], wheel: str | None = None) -> TireParams:
    """Validated parameters of one wheel (or of the shared set).

    Raises:
        ParameterError: naming the full parameter (e.g. ``rear_left.tire.mu``).
    """
    values = tire_values(flat, wheel)
    try:
        return TireParams.from_mapping(values)
    except ParameterError as exc:
        own = f"{wheel}.{TIRE_PREFIX}{exc.name}"
        full = own if wheel is not None and own in flat else f"{TIRE_PREFIX}{exc.name}"
        raise ParameterError(full, exc.value, exc.reason) from None


def load_tire_params(path: str | Path, wheel: str | None = None) -> TireParams:
    """Parameters of ``wheel`` (default: the first configured wheel) from a params file."""
    flat = read_params_file(path)
    if wheel is None:
        wheel = wheel_names(flat)[0]
    return tire_params(flat, wheel)


#: The bundled configuration the commands use without ``--config``.
DEFAULT_CONFIG = "tractor_rear_loam.yaml"


def bundled_config(name: str = DEFAULT_CONFIG) -> Path:
    """A bundled parameter file: from the source tree, else the installed ``share/tire_terrain_ros/config``.

    The installed copies are looked up under ``sys.prefix`` and every ``AMENT_PREFIX_PATH``
    entry, where ``colcon`` and ``pip`` put them.

    Raises:
        ConfigError: naming the places searched.
    """
    here = Path(__file__).resolve().parents[2] / "config" / name
    prefixes = [Path(sys.prefix), *(Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p)]
    candidates = [here, *(p / "share" / "tire_terrain_ros" / "config" / name for p in prefixes)]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise ConfigError(f"cannot find the bundled config/{name} (searched {', '.join(map(str, candidates))}); "
                      "pass --config")
