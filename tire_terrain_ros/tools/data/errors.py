"""The one exception type of the data layer."""
from __future__ import annotations

from os import PathLike

from ...errors import TireTerrainError

_UNSET = object()  # no value given (None is a value)


class DataError(TireTerrainError, ValueError):
    """Data or an argument cannot be used; the message names what is at fault.

    The message reads ``<file>, line <n>, column '<c>' = <value>: <reason>``,
    with each part present when known; ``argument`` replaces ``column`` for
    function arguments. The parts are kept as attributes for callers.
    """

    def __init__(
        self,
        reason: str,
        *,
        path: str | PathLike[str] | None = None,
        line: int | None = None,
        column: str | None = None,
        argument: str | None = None,
        value: object = _UNSET,
    ) -> None:
        where: list[str] = []
        if path is not None:
            where.append(str(path))
        if line is not None:
            where.append(f"line {line}")
        name = f"column '{column}'" if column is not None else None
        if argument is not None:
            name = f"argument '{argument}'"
        if name is not None:
            where.append(name if value is _UNSET else f"{name} = {value!r}")
        elif value is not _UNSET:
            where.append(f"value {value!r}")
        super().__init__(f"{', '.join(where)}: {reason}" if where else reason)
        self.reason = reason
        self.path = None if path is None else str(path)
        self.line = line
        self.column = column
        self.argument = argument
        self.value = None if value is _UNSET else value
