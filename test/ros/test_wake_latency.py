"""The wake-up latency request: written as the kernel reads it, held while open, withdrawn on release."""
from __future__ import annotations

import struct
from pathlib import Path

import pytest

from tire_terrain_ros.ros.param_specs import GLOBAL, check
from tire_terrain_ros.ros.wake_latency import WakeLatency
from tire_terrain_ros.model import ParameterError


def test_the_request_is_a_native_int32_held_until_released(tmp_path: Path) -> None:
    path = tmp_path / "cpu_dma_latency"
    path.write_bytes(b"")
    wake = WakeLatency()
    wake.hold(0, str(path))
    assert wake.held and wake.latency_us == 0 and path.read_bytes() == struct.pack("=i", 0)
    wake.hold(20, str(path))  # a new request replaces the old one
    assert path.read_bytes()[-4:] == struct.pack("=i", 20) and wake.latency_us == 20
    wake.release()
    assert not wake.held and wake.latency_us is None
    wake.release()  # twice is harmless


def test_a_request_that_cannot_be_opened_holds_nothing(tmp_path: Path) -> None:
    wake = WakeLatency()
    with pytest.raises(OSError):
        wake.hold(0, str(tmp_path / "missing" / "cpu_dma_latency"))
    assert not wake.held


def test_the_parameter_is_off_by_default_and_refuses_values_below_minus_one() -> None:
    spec = GLOBAL["cpu_wake_latency_us"]
    assert spec.default == -1 and spec.fixed
    assert check("cpu_wake_latency_us", spec, 0) == 0
    with pytest.raises(ParameterError, match="cpu_wake_latency_us"):
        check("cpu_wake_latency_us", spec, -2)
