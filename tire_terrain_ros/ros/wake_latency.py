"""A PM QoS request on the cores' wake-up latency, held while the node runs (``cpu_wake_latency_us``).

An idle core sleeps in a state that takes time to leave: on this test machine, a virtual
machine whose idle cores halt, the node at 1 kHz on an otherwise quiet host overran 5.1 %
of its steps (8.3 % in lock-step) and its input-to-wrench p99 was 2.8 ms, against 0.95 %
and 1.46 ms with the request at 0 (``tire-terrain bench --node``). Writing a latency in
microseconds to ``/dev/cpu_dma_latency`` and keeping the file open asks the kernel to
use no idle state slower to leave than that, for as long as it is open; closing it (or
the process ending) withdraws the request. cyclictest and other real-time tools do the
same. It costs power on the host, not CPU time of the node. Opening the file needs
root or a udev rule; when it cannot be opened, the node says so and runs without.
"""
from __future__ import annotations

import struct
from typing import BinaryIO

__all__ = ["PM_QOS_PATH", "WakeLatency"]

PM_QOS_PATH = "/dev/cpu_dma_latency"


class WakeLatency:
    """Holds one wake-up latency request until :meth:`release`."""

    def __init__(self) -> None:
        self._file: BinaryIO | None = None
        self.latency_us: int | None = None

    def hold(self, latency_us: int, path: str = PM_QOS_PATH) -> None:
        """Request at most ``latency_us`` [µs] of wake-up latency (replacing a request held before).

        Raises:
            OSError: the request file cannot be opened or written (nothing is held then).
        """
        self.release()
        handle = open(path, "wb", buffering=0)  # noqa: SIM115 - held open: closing it ends the request
        try:
            handle.write(struct.pack("=i", int(latency_us)))
        except OSError:
            handle.close()
            raise
        self._file, self.latency_us = handle, int(latency_us)

    def release(self) -> None:
        """Withdraw the request, if one is held."""
        if self._file is not None:
            self._file.close()
        self._file, self.latency_us = None, None

    @property
    def held(self) -> bool:
        return self._file is not None
