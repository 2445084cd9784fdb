"""Run independent units of work as tasks and gather plain results, in the order the units were given.

Every unit runs through :func:`execute`, on a Dask worker or (serial path) in this
process: it times the call, catches what it raises (the unit becomes a failed row
with the error; the batch goes on) and notes the worker and its peak resident set
size. Results are gathered in batches as tasks finish and released at once, so the
client holds only the small results, never the inputs (units get paths, seeds and
small arrays). A unit's result depends only on its arguments (seeds included), so
it is the same whatever the worker count or the order in which tasks finish.
"""
from __future__ import annotations

import os
import resource
import sys
import time
import traceback
import uuid
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, Sequence

from ...jsontypes import JSONObject
from .cluster import BatchError, Engine, open_client
from .progress import TaskProgress

if TYPE_CHECKING:  # Dask is optional: the serial path runs without it
    from distributed import Client
    from distributed.scheduler import Scheduler

#: What a unit returns: whatever its function gives (a fit, a replay summary, a diagnosis); the batch only
#: carries it back to the caller, so its type is the unit's own.
UnitValue = Any


@dataclass(frozen=True)
class Unit:
    """One independent unit of work: ``fn(*args)``; ``fn`` a module-level function, ``args`` picklable."""

    name: str
    fn: Callable[..., UnitValue]
    args: tuple[object, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """What became of one unit.

    Attributes:
        name: the unit's name.
        ok: it returned (False: it raised, or its worker died more often than allowed).
        value: what it returned (None when not ok).
        error: 'Type: message' of the failure ('' when ok).
        elapsed_s: time inside the unit [s] (nan when its worker died).
        worker: where it ran (worker address, or 'this process').
        peak_rss_mib: peak resident set size of that worker process after the unit [MiB].
        retries: times the scheduler re-ran it because the worker running it died.
    """

    name: str
    ok: bool
    value: UnitValue
    error: str
    elapsed_s: float
    worker: str
    peak_rss_mib: float
    retries: int = 0


def _peak_rss_mib() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0  # bytes on macOS, KiB on Linux


def _where() -> str:
    dist = sys.modules.get("distributed")
    if dist is not None:
        try:
            return str(dist.get_worker().address)
        except ValueError:  # not inside a worker
            pass
    return "this process"


def execute(fn: Callable[..., UnitValue], args: tuple[object, ...]) -> Outcome:
    """Run one unit; never raises (a unit that raises is returned as a failure with its error). The
    outcome is named by the caller."""
    t0 = time.perf_counter()
    try:
        value, error = fn(*args), ""
    except Exception as exc:  # noqa: BLE001 - a failing unit is a failed row; the batch goes on
        value, error = None, f"{type(exc).__name__}: {exc}"
        tb = traceback.extract_tb(exc.__traceback__)
        if tb:
            error += f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})"
    return Outcome("", not error, value, error, time.perf_counter() - t0, _where(), _peak_rss_mib())


@dataclass
class BatchRun:
    """The outcomes of a batch in unit order, with where and how long it ran."""

    name: str
    engine: str
    workers: int
    wall_s: float
    outcomes: list[Outcome] = field(default_factory=list)

    @property
    def failed(self) -> list[Outcome]:
        return [o for o in self.outcomes if not o.ok]

    @property
    def retried(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.retries]

    def values(self) -> list[UnitValue]:
        """The units' results in unit order (None for a failed unit)."""
        return [o.value for o in self.outcomes]

    def peak_rss_per_worker(self) -> dict[str, float]:
        """Largest peak RSS seen per worker process [MiB]."""
        out: dict[str, float] = {}
        for o in self.outcomes:
            if o.worker:
                out[o.worker] = max(out.get(o.worker, 0.0), o.peak_rss_mib)
        return dict(sorted(out.items()))

    def tasks_per_worker(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for o in self.outcomes:
            if o.worker:
                out[o.worker] = out.get(o.worker, 0) + 1
        return dict(sorted(out.items()))

    def as_dict(self) -> JSONObject:
        """JSON-ready: engine, worker count, wall time, failures and retries, peak RSS per worker."""
        return {"name": self.name, "engine": self.engine, "workers": self.workers, "wall_s": self.wall_s,
                "tasks": len(self.outcomes), "failed": [{"unit": o.name, "error": o.error} for o in self.failed],
                "retried": [{"unit": o.name, "retries": o.retries, "ok": o.ok} for o in self.retried],
                "peak_rss_mib_per_worker": self.peak_rss_per_worker(), "tasks_per_worker": self.tasks_per_worker(),
                "task_s": [o.elapsed_s for o in self.outcomes]}

    def format(self) -> str:
        """A few lines for the end of a report."""
        n = len(self.outcomes)
        where = self.engine if not self.workers else f"{self.engine} ({self.workers} worker(s))"
        lines = [f"{self.name}: {n} task(s) on {where}: {n - len(self.failed)} done, "
                 f"{len(self.failed)} failed, {len(self.retried)} retried after a worker died; "
                 f"wall time {self.wall_s:.1f} s"]
        tasks = self.tasks_per_worker()
        rss = ", ".join(f"{w} {v:.0f} MiB ({tasks.get(w, 0)} tasks)" for w, v in self.peak_rss_per_worker().items())
        lines.append(f"  peak RSS per worker: {rss or 'n/a'}")
        for o in self.retried:
            lines.append(f"  retried: {o.name}: its worker died {o.retries} time(s); "
                         f"{'done on the retry' if o.ok else 'failed'}")
        for o in self.failed:
            lines.append(f"  failed: {o.name}: {o.error}")
        return "\n".join(lines)


def _outcome(name: str, res: Outcome, retries: int) -> Outcome:
    return replace(res, name=name, retries=retries)


def _suspicious(keys: list[str], dask_scheduler: Scheduler | None = None) -> dict[str, int]:
    """On the scheduler: how often each task's worker died under it (Dask's 'suspicious' count)."""
    out = {}
    for k in keys:
        ts = dask_scheduler.tasks.get(k)
        out[k] = int(getattr(ts, "suspicious", 0) or 0) if ts is not None else 0
    return out


def _retries(client: Client, keys: list[str]) -> dict[str, int]:
    try:
        return client.run_on_scheduler(_suspicious, keys)
    except Exception:  # noqa: BLE001 - a scheduler that refuses run_on_scheduler: retries not known, not fatal
        return {}


def worker_count(client: Client) -> int:
    return len(client.scheduler_info().get("workers", {}))


def run_units(units: Sequence[Unit], engine: Engine = Engine(), name: str = "batch", progress: bool | None = None,
              client: Client | None = None) -> BatchRun:
    """Run ``units`` on ``engine`` (or on an open ``client``); outcomes in unit order.

    Raises:
        BatchError: the cluster cannot start or has no worker.
    """
    units = list(units)
    if client is not None:   # opened by the caller for several batches; ``engine`` says what it is
        where = f"Dask cluster at {client.scheduler.address}" if engine.serial else engine.describe()
        return _run_dask(units, client, name, progress, where)
    if engine.serial:
        t0 = time.perf_counter()
        bar = TaskProgress(name, len(units), progress)
        outcomes = []
        for u in units:
            o = _outcome(u.name, execute(u.fn, u.args), 0)
            outcomes.append(o)
            bar.update(not o.ok)
        return BatchRun(name, engine.describe(), 0, time.perf_counter() - t0, outcomes)
    with open_client(engine) as c:
        return _run_dask(units, c, name, progress, engine.describe())


def _slots(client: Client | None) -> int:
    """Tasks the cluster runs at once (its threads), at least 1."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 - a scheduler that does not say: one at a time is always safe
        return 1


def _run_dask(units: list[Unit], client: Client, name: str, progress: bool | None, engine: str) -> BatchRun:
    """Keep as many tasks in flight as the cluster has threads, so a worker only ever holds the unit it runs.

    Were more queued on a worker, a unit that kills it would make the units waiting behind it count as
    killed too, and fail them on the second death; with one unit per thread the retry goes to the unit
    that was running.
    """
    from distributed import as_completed

    try:
        client.wait_for_workers(1, timeout=60)
    except TimeoutError:
        raise BatchError(f"{engine}: no worker joined within 60 s") from None
    workers = worker_count(client)
    t0 = time.perf_counter()
    tag = uuid.uuid4().hex[:8]   # keys unique on a shared cluster
    index: dict[str, int] = {}
    queue = iter(enumerate(units))
    flight = as_completed()

    def submit_next() -> bool:
        i, u = next(queue, (-1, None))
        if u is None:
            return False
        f = client.submit(execute, u.fn, u.args, key=f"{name}-{i}-{tag}", pure=False)
        index[f.key] = i
        flight.add(f)
        return True

    slots = _slots(client)
    for _ in range(slots):
        if not submit_next():
            break
    outcomes: list[Outcome | None] = [None] * len(units)
    bar = TaskProgress(name, len(units), progress)
    for f in flight:
        i = index[f.key]
        n = _retries(client, [f.key]).get(f.key, 0)
        try:   # a result lost with a dead worker is recomputed: result() waits for it
            o = _outcome(units[i].name, f.result(), n)
        except Exception as exc:  # noqa: BLE001 - KilledWorker, or the unit's arguments failed to unpickle
            msg = f"{type(exc).__name__}: {exc}"
            if type(exc).__name__ == "KilledWorker":
                msg = f"its worker died {max(n, 1)} time(s) running it (Dask KilledWorker)"
            o = Outcome(units[i].name, False, None, msg, float("nan"), "", 0.0, n)
        outcomes[i] = o
        f.release()
        bar.update(not o.ok, bool(n))
        if n or not o.ok:   # a worker died or was replaced: count the threads again
            workers = max(workers, worker_count(client))
            slots = _slots(client)
        while flight.count() < slots and submit_next():
            pass
    return BatchRun(name, engine, workers, time.perf_counter() - t0, [o for o in outcomes if o is not None])
