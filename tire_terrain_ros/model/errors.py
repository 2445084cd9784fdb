"""Exceptions of the model layer."""
from __future__ import annotations

from ..errors import TireTerrainError


class ParameterError(TireTerrainError, ValueError):
    """A model parameter is invalid; the message names it and its value."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        super().__init__(f"parameter '{name}' = {value!r}: {reason}")
        self.name = name
        self.value = value
        self.reason = reason


class KinematicsError(TireTerrainError, ValueError):
    """Step input is not finite; the message names the field, wheel and value."""
