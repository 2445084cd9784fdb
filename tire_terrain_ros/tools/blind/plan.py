"""What a suite of N cases holds: categories, data kinds and mechanisms, seeded and balanced.

Shares of the cases: 12 % none, 25 % outside the library only, 12 % mixed (one
cause outside, one inside), 36 % one library cause, 15 % two library causes;
so at least a third have a cause outside the library. A share of them (15 %
by default) are time series. Mechanisms are taken in turn from a shuffled list
per data kind, so each appears about equally often.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import AbstractSet

import numpy as np

from .truth.catalogue import LIBRARY, OUTSIDE, SERIES, STEADY, of_kind
from .truth.series import PHYSICAL

SHARES = {"none": 0.12, "outside": 0.25, "mixed": 0.12, "pair": 0.15}


@dataclass(frozen=True)
class Planned:
    """One case to generate."""

    name: str
    kind: str
    mechanisms: tuple[str, ...]
    seed: int


class _Turns:
    """Mechanisms of one pool in a shuffled order, round and round."""

    def __init__(self, pool: list[str], rng: np.random.Generator) -> None:
        self.pool, self.rng, self.i = pool, rng, 0
        self.order: list[str] = []

    def next(self, avoid: AbstractSet[str] = frozenset()) -> str:
        for _ in range(2 * len(self.pool) + 2):
            if self.i >= len(self.order):
                self.order, self.i = [str(m) for m in self.rng.permutation(self.pool)], 0
            m = self.order[self.i]
            self.i += 1
            if m not in avoid:
                return m
        raise ValueError(f"no mechanism left in {self.pool} besides {sorted(avoid)}")


def counts(count: int) -> dict[str, int]:
    """Cases per role; outside + mixed >= count / 3."""
    n = {k: int(round(v * count)) for k, v in SHARES.items()}
    n["none"] = max(n["none"], 1 if count >= 3 else 0)
    while n["outside"] + n["mixed"] < math.ceil(count / 3):
        n["outside"] += 1
    n["single"] = count - sum(n.values())
    while n["single"] < 0:
        biggest = max(("pair", "mixed", "outside", "none"), key=lambda k: n[k])
        n[biggest] -= 1
        n["single"] += 1
    return n


def plan(seed: int, count: int, series_share: float = 0.15) -> list[Planned]:
    """The cases of suite ``seed``: roles and kinds shuffled, mechanisms in turn."""
    if count < 1:
        raise ValueError(f"count must be >= 1 (got {count})")
    if not 0.0 <= series_share <= 1.0:
        raise ValueError(f"series_share must be in [0, 1] (got {series_share})")
    rng = np.random.default_rng(seed)
    n = counts(count)
    roles = [r for r, k in n.items() for _ in range(k)]
    rng.shuffle(roles)
    kinds = [SERIES] * int(round(series_share * count)) + [STEADY] * (count - int(round(series_share * count)))
    rng.shuffle(kinds)
    turns = {(k, w): _Turns(of_kind(k, w), rng) for k in (STEADY, SERIES) for w in (LIBRARY, OUTSIDE)}
    out = []
    for i, (role, kind) in enumerate(zip(roles, kinds)):
        lib, far = turns[(kind, LIBRARY)], turns[(kind, OUTSIDE)]
        if role == "none":
            mechs: tuple[str, ...] = ()
        elif role == "single":
            mechs = (lib.next(),)
        elif role == "outside":
            mechs = (far.next(),)
        elif role == "pair":
            first = lib.next()
            mechs = (first, lib.next({first}))
        else:
            mechs = (lib.next(), far.next())
        if kind == SERIES and sum(m in PHYSICAL for m in mechs) > 1:
            mechs = (mechs[0],)
        out.append(Planned(f"case{seed}_{i:02d}_{kind}", kind, tuple(sorted(mechs)), int(seed) * 1000 + i))
    return out
