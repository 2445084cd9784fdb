"""Held-out units: what the data's repeats are, and k folds over them.

A prediction is only tested on rows the fit did not see, and rows that share a
test day (one sensor zero, one sand preparation) are not independent, so whole
units are held out. The unit comes from the data: the test day, else the repeat
number (``trial_num``), else the trial, else single rows (k-fold by rows). A
named column (``--group-column``) overrides the choice.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..data.errors import DataError

#: A text label per row (test day, trial, held-out unit).
Labels = NDArray[np.str_]

#: Unit name -> the columns that can hold it, in order of preference.
UNIT_COLUMNS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("test_date", ("test_date",)),
    ("trial_num", ("trial_num",)),
    ("trial", ("trial_id", "trial")),
)
ROWS = "k-fold rows"
MAX_FOLDS = 5


@dataclass(frozen=True, eq=False)
class HeldoutUnits:
    """The held-out unit of every row.

    Attributes:
        name: 'test_date', 'trial_num', 'trial', 'k-fold rows', 'time block' or a user's column.
        labels: unit label per row.
        reason: why this unit was chosen, for the report.
    """

    name: str
    labels: Labels
    reason: str

    @property
    def units(self) -> list[str]:
        """Unit labels in order of first appearance."""
        return list(dict.fromkeys(str(v) for v in self.labels))


def choose_units(columns: Mapping[str, ArrayLike], n_rows: int, group_column: str | None = None,
                 source: str | None = None) -> HeldoutUnits:
    """Held-out units of steady rows from their label columns.

    Args:
        columns: text columns of the table by name (test_date, trial_num, trial_id, ...).
        n_rows: rows in the table.
        group_column: a column named by the user; it must exist and hold at least 2 values.
        source: file named in errors.

    Raises:
        DataError: the named column is absent or holds a single value.
    """
    if group_column is not None:
        if group_column not in columns:
            raise DataError(f"--group-column names a column the data lack; available: {', '.join(columns)}",
                            path=source, column=group_column)
        labels = np.asarray(columns[group_column], dtype=str)
        distinct = len(set(labels.tolist()))
        if distinct < 2:
            raise DataError(f"holds a single value ({labels[0]!r}); held-out scoring needs at least 2 units",
                            path=source, column=group_column)
        return HeldoutUnits(group_column, labels, f"column {group_column} (given), {distinct} units")
    for name, candidates in UNIT_COLUMNS:
        col = next((c for c in candidates if c in columns), None)
        if col is None:
            continue
        labels = np.asarray(columns[col], dtype=str)
        distinct = len(set(labels.tolist()))
        if distinct >= 2:
            return HeldoutUnits(name, labels, f"{distinct} distinct values of {col}")
    labels = np.array([f"row {k}" for k in range(n_rows)])
    return HeldoutUnits(ROWS, labels, "no test day, repeat or trial column with 2 or more values: single rows")


def kfold(units: Sequence[str], seed: int = 0, ordered: bool = False, max_folds: int = MAX_FOLDS
          ) -> list[list[str]]:
    """Held-out units of each fold: k = min(max_folds, units) folds.

    Units are dealt round-robin in a seeded random order, or in their order when
    ``ordered`` (time blocks: every k-th block is held out, so a held-out block has
    training blocks on both sides).

    Raises:
        DataError: fewer than 2 units.
    """
    units = list(units)
    k = min(max_folds, len(units))
    if k < 2:
        raise DataError(f"the data have {len(units)} held-out unit(s); held-out scoring needs at least 2",
                        argument="data")
    order = units if ordered else [units[i] for i in np.random.default_rng(seed).permutation(len(units))]
    return [order[f::k] for f in range(k)]
