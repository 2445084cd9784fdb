"""Offline replay of a folder of bags: one bag per task, a table of how far each is from its recording.

Each task opens its bag from disk, re-runs its inputs through the model
(:func:`..replay.offline.replay_offline`), writes ``<name>_replay`` and returns the
comparison only. Bags named ``*_replay`` (outputs of an earlier replay) are skipped.
"""
from __future__ import annotations

import glob
import math
from pathlib import Path
from typing import Sequence

from ...jsontypes import JSONObject
from ..replay.offline import replay_offline
from .run import BatchRun


def is_bag(p: Path) -> bool:
    """A bag folder (metadata.yaml or an .mcap inside) or an .mcap file."""
    return (p.is_dir() and ((p / "metadata.yaml").is_file() or any(p.glob("*.mcap")))) or \
        (p.is_file() and p.suffix.lower() == ".mcap")


def is_folder_of_bags(spec: str) -> bool:
    """DIR holding bags (not itself a bag), or a glob."""
    p = Path(spec)
    return any(ch in spec for ch in "*?[") or (p.is_dir() and not is_bag(p))


def find_bags(spec: str) -> list[Path]:
    """The bags of DIR or of a GLOB, sorted; an .mcap inside a bag folder counts as its folder."""
    p = Path(spec)
    from_glob = not (p.is_dir() and not is_bag(p))
    cands = [Path(m) for m in sorted(glob.glob(spec))] if from_glob else sorted(p.iterdir())
    out: list[Path] = []
    for c in cands:
        if from_glob and c.suffix.lower() == ".mcap" and (c.parent / "metadata.yaml").is_file():
            c = c.parent
        name = c.stem if c.suffix.lower() == ".mcap" else c.name
        if is_bag(c) and not name.endswith("_replay") and c not in out:
            out.append(c)
    return out


def replay_bag(bag: str, config: str | None, out: str, overwrite: bool) -> JSONObject:
    """One task: replay ``bag`` offline into ``out``; the comparison as a dict with ``max_rel``."""
    result = replay_offline(bag, config, out, overwrite=overwrite)
    return {**result.as_dict(), "max_rel": result.max_rel, "max_abs": result.max_abs}


def format_replays(names: Sequence[str], run: BatchRun, tolerance: float) -> str:
    """One line per bag: steps, the worst field and its relative difference, reproduced or not."""
    lines = [f"{'bag':28} {'steps':>7} {'dropped':>7} {'worst field':40} {'max rel':>10}  result"]
    for name, o in zip(names, run.outcomes):
        if not o.ok:
            lines.append(f"{name:28} {'':>7} {'':>7} {'':40} {'':>10}  FAILED: {o.error}")
            continue
        v = o.value
        worst = max(v["diffs"], key=lambda d: d["max_rel"], default=None)
        field = f"{worst['topic']} {worst['field']}" if worst else "(no recorded outputs)"
        ok = v["max_rel"] <= tolerance and math.isfinite(v["max_rel"])
        lines.append(f"{name:28} {v['steps']:7d} {v['dropped']:7d} {field:40} {v['max_rel']:10.3g}  "
                     f"{'reproduced' if ok else 'DIFFERS'}")
    return "\n".join(lines)
