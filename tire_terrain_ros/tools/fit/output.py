"""Write a fit as a ROS 2 parameter file the node loads with ``--params-file``.

Same schema as ``config/rover_sand.yaml``::

    /**:
      ros__parameters:
        wheels: [wheel]
        tire: {variant, radius_m, spokes, <compliant stiffnesses>, mu, ...}

The fit's provenance (data, variant, free parameters, values with 95 %
intervals, held-out error, date) goes into YAML comments at the top. With a
base config, everything else in it (node settings, wheels) is kept; per-wheel
``tire`` overrides of fitted values are dropped so the fitted set applies.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Mapping

import yaml

from ...jsontypes import JSON, JSONObject
from ...model import VARIANTS
from ...model.config import ConfigError, load_tire_params
from .data import QUANTITIES, STIFFNESSES
from .solve import Estimate, FitResult


def _round(value: float) -> float:
    return float(f"{value:.6g}")


class _Dumper(yaml.SafeDumper):
    """Block-style mappings, flow-style lists of names (``wheels: [wheel]``)."""


_Dumper.add_representer(list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))


def _unit(unit: str) -> str:
    return "" if unit == "1" else f" {unit}"


def format_estimate(e: Estimate) -> str:
    """'name = value unit (95 %: lo .. hi)' with the flags that qualify it."""
    unit = _unit(e.unit)
    if not e.identified:
        return f"{e.name} = {e.value:.5g}{unit} (not determined by the data)"
    text = f"{e.name} = {e.value:.5g}{unit} (95 %: {e.lower95:.4g} .. {e.upper95:.4g})"
    if e.at_bound:
        text += " [at a bound: interval not meaningful]"
    elif not e.well_determined:
        text += " [poorly determined]"
    return text


def provenance(result: FitResult) -> list[str]:
    """Comment lines describing the fit."""
    fixed = [n for n in STIFFNESSES + ("mu",) if n not in result.free and n not in VARIANTS[result.variant]]
    p = result.params
    lines = [
        f"Fitted by `tire-terrain fit` on {result.date}.",
        f"data: {result.data.name} ({result.data.source})",
        f"variant: {result.variant} (rigid side inf: {', '.join(VARIANTS[result.variant]) or 'none'})",
        f"free: {', '.join(result.free)}; held: radius_m = {p.radius_m:g}, spokes = {p.spokes}"
        + "".join(f", {n} = {getattr(p, n):.5g}" for n in fixed),
        "values (linearised 95 % intervals, stiffnesses in N/m per rad of circumference):",
    ]
    lines += [f"  {format_estimate(e)}" for e in result.estimates + result.derived]
    if result.nuisance:
        kind = result.nuisance[0].kind
        items = [f"{e.name.split('[', 1)[-1].rstrip(']')} {e.value:.4g}" for e in result.nuisance]
        lines.append(f"nuisance ({len(result.nuisance)} {kind}s per group, m):")
        lines += ["  " + ", ".join(items[k:k + 4]) for k in range(0, len(items), 4)]
    rows = int(result.train_mask.sum())
    lines.append(f"fit: {result.n_values} values from {rows} rows, {len(result.names)} unknowns, "
                 f"normalised residual RMS {math.sqrt(2 * result.cost / result.n_values):.3g}")
    for q, (rms, n) in _overall_rms(result).items():
        lines.append(f"  residual RMS {q}: {rms:.4g}{_unit(QUANTITIES[q])} over {n} values")
    v = result.validation
    if v is not None:
        lines.append(f"held-out ({v.kind}, {v.spec}, {v.n_test} rows): normalised RMS {v.rms_normalized:.3g} "
                     f"vs {v.baseline_normalized:.3g} for the training mean")
        for q, s in v.quantities.items():
            lines.append(f"  {q}: RMS {s['rms']:.4g}{_unit(s['unit'])} (training-mean baseline {s['baseline_rms']:.4g})"
                         + (f"; {s['not_finite']} predictions not finite, left out" if s["not_finite"] else ""))
    lines += [f"note: {text}" for text in result.unidentified + result.notes]
    if result.grid is not None:
        g = result.grid
        lines.append(f"grid: fitted with n_points = {g.n_points}; on {g.n_points_check} values change by "
                     f"<= {g.max_rel_change:.2g} (relative), {g.max_change_half_widths:.2g} half-widths")
    return lines


def _overall_rms(result: FitResult) -> dict[str, tuple[float, int]]:
    out = {}
    for q in result.data.observed:
        items = [g for g in result.rms if g.quantity == q]
        n = sum(g.n for g in items)
        if n:
            out[q] = (math.sqrt(sum(g.rms ** 2 * g.n for g in items) / n), n)
    return out


def tire_section(result: FitResult, base_tire: Mapping[str, object] | None = None) -> JSONObject:
    """The ``tire`` mapping: variant, geometry, compliant stiffnesses, mu (and damping if set)."""
    p = result.params
    tire: JSONObject = {"variant": result.variant, "radius_m": _round(p.radius_m), "spokes": int(p.spokes)}
    for name in STIFFNESSES:
        if name not in VARIANTS[result.variant]:
            tire[name] = _round(getattr(p, name))
    tire["mu"] = _round(p.mu)
    for name in ("c1", "c2"):
        if getattr(p, name) or (base_tire and name in base_tire):
            tire[name] = _round(getattr(p, name))
    return tire


def write_params_file(result: FitResult, path: str | os.PathLike[str],
                      base_config: str | os.PathLike[str] | None = None) -> Path:
    """Write the fitted parameters as a ROS 2 parameter file, and check it loads back.

    Args:
        result: the fit.
        path: file to write (replaced if it exists).
        base_config: parameter file whose other settings are kept.

    Raises:
        ConfigError: unreadable base config, or the written file does not reproduce the fit.
    """
    path = Path(path)
    doc: JSON = {}
    if base_config is not None:
        try:
            doc = yaml.safe_load(Path(base_config).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"{base_config}: cannot read base config ({exc})") from None
        if not isinstance(doc, dict):
            raise ConfigError(f"{base_config}: expected a mapping of node names at the top level")
    sections = [s["ros__parameters"] for s in doc.values()
                if isinstance(s, dict) and isinstance(s.get("ros__parameters"), dict)]
    if not sections:
        doc.setdefault("/**", {})["ros__parameters"] = {"wheels": ["wheel"]}
        sections = [doc["/**"]["ros__parameters"]]
    dropped = []
    for params in sections:
        old = params.get("tire") if isinstance(params.get("tire"), dict) else None
        if old is not None or params is sections[0]:
            params["tire"] = tire_section(result, old)
        for wheel in params.get("wheels", []) or []:
            own = params.get(wheel, {}).get("tire") if isinstance(params.get(wheel), dict) else None
            if isinstance(own, dict):
                for key in [k for k in own if k in params["tire"] or k in STIFFNESSES]:
                    dropped.append(f"{wheel}.tire.{key}")
                    del own[key]
                if not own:
                    del params[wheel]["tire"]
    lines = provenance(result)
    if base_config is not None:
        lines.append(f"base config: {base_config}")
    lines += [f"dropped per-wheel override {d} (the fitted value applies)" for d in dropped]
    text = "\n".join(f"# {line}".rstrip() for line in lines) + "\n"
    text += yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False, allow_unicode=True)
    tmp = path.with_name(path.name + ".tmp")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text(text)
    os.replace(tmp, path)
    loaded = load_tire_params(path)
    for name in result.free:
        if not math.isclose(getattr(loaded, name), getattr(result.params, name), rel_tol=1e-5):
            raise ConfigError(f"{path}: {name} reads back as {getattr(loaded, name)!r}, "
                              f"fitted {getattr(result.params, name)!r}")
    return path
