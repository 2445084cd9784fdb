"""Where batch tasks run: this process, a LocalCluster of worker processes, or an existing Dask cluster.

A LocalCluster listens on loopback only, has no dashboard, runs one thread per
worker process (the model's NumPy work is not shared across threads) and lets a
task whose worker dies be retried once (``allowed-failures`` = 1): a second death
makes it a failed row. An existing cluster keeps its own retry setting.
"""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterator

from ...errors import TireTerrainError

if TYPE_CHECKING:  # Dask is optional: the serial path runs without it
    from distributed import Client

#: Times the scheduler re-runs a task whose worker died before it fails it (LocalCluster only).
ALLOWED_FAILURES = 1


class BatchError(TireTerrainError, RuntimeError):
    """The batch cannot start: bad worker count or scheduler address, or Dask is missing."""


def core_count() -> int:
    """Cores this process may use (the default worker count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Engine:
    """How a batch runs: ``workers`` = 0 runs in this process (the serial path); else Dask.

    Attributes:
        workers: worker processes of a LocalCluster (0: serial, in this process).
        scheduler: address of an existing Dask scheduler ('tcp://host:8786'); overrides ``workers``.
        connect_timeout_s: how long to try reaching ``scheduler`` [s].
    """

    workers: int = 0
    scheduler: str | None = None
    connect_timeout_s: float = 20.0

    @classmethod
    def from_options(cls, workers: int | None, scheduler: str | None) -> "Engine":
        """From ``--workers`` (None: the core count) and ``--scheduler``.

        Raises:
            BatchError: a negative worker count, or both options given.
        """
        if scheduler is not None and workers is not None:
            raise BatchError(f"--workers {workers} and --scheduler {scheduler!r}: give one of them")
        if scheduler is not None:
            if not scheduler.strip():
                raise BatchError("--scheduler: empty address")
            return cls(0, scheduler.strip())
        n = core_count() if workers is None else int(workers)
        if n < 0:
            raise BatchError(f"--workers must be >= 0 (0 runs in this process), got {n}")
        return cls(n, None)

    @property
    def serial(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def describe(self) -> str:
        if self.scheduler:
            return f"Dask cluster at {self.scheduler}"
        return "serial (this process)" if self.serial else f"LocalCluster of {self.workers} worker process(es)"


@contextlib.contextmanager
def open_client(engine: Engine) -> Iterator[Client | None]:
    """A ``distributed.Client`` for ``engine`` (None for the serial path), closed on exit with its cluster.

    Raises:
        BatchError: Dask is not installed, or the scheduler cannot be reached.
    """
    if engine.serial:
        yield None
        return
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise BatchError(f"Dask is needed for --workers/--scheduler (pip install 'dask[distributed]'): {exc}") \
            from None
    if engine.scheduler:
        try:
            client = Client(engine.scheduler, timeout=f"{engine.connect_timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise BatchError(f"cannot reach the Dask scheduler at {engine.scheduler!r}: {exc}") from None
        with client:
            yield client
        return
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          "distributed.scheduler.worker-saturation": 1.0}):  # one task per worker at a time
        cluster = LocalCluster(n_workers=engine.workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None, silence_logs=50)
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()
