"""Compiled kernels of the spoke model (Numba), with the NumPy code as reference and fallback.

:class:`~..wheel.SpokeWheels` runs its step through :func:`.step.step_wheels`
when Numba can be imported (``backend="auto"``, the default, or ``"numba"``);
``backend="numpy"`` keeps the readable NumPy implementation. Where Numba is
missing, the NumPy path runs and a warning says so once per process.

Kernels are compiled on first use and cached on disk (``cache=True``): next to
the sources where that folder is writable, otherwise in Numba's per-user cache
folder (``NUMBA_CACHE_DIR`` overrides both); where neither is writable (a read-only
installation and home) ``NUMBA_CACHE_DIR`` is set to a folder under the temporary
directory (:func:`cache_folder`), so the cache works there too. :func:`compile_kernels` compiles (or loads) them ahead of a real-time
loop and reports how long it took.
"""
from __future__ import annotations

import importlib
import logging
import os
import tempfile
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import Mapping

from ...errors import TireTerrainError

__all__ = ["BACKENDS", "KernelUnavailable", "available", "cache_folder", "compile_kernels", "describe", "kernels",
           "locked_steady", "resolve_backend", "steady_3d"]

BACKENDS = ("auto", "numba", "numpy")

_log = logging.getLogger(__name__)
_state: dict[str, object] = {}


class KernelUnavailable(TireTerrainError, RuntimeWarning):
    """Numba cannot be imported: the NumPy implementation runs instead."""


def cache_folder(package_dir: Path, home_cache: Path, environ: Mapping[str, str]) -> Path | None:
    """Where the kernels' disk cache goes when Numba would find no place for it, else None.

    Numba caches next to the sources, else in the per-user cache folder, else nowhere (and then
    refuses ``cache=True``); for a read-only installation without a writable home this gives a
    folder under the temporary directory, for ``NUMBA_CACHE_DIR``.
    """
    if environ.get("NUMBA_CACHE_DIR"):
        return None
    if _writable(package_dir / "__pycache__") or _writable(home_cache / "numba"):
        return None
    return Path(tempfile.gettempdir()) / f"tire_terrain_ros-numba-{os.getuid() if hasattr(os, 'getuid') else 0}"


def _writable(folder: Path) -> bool:
    """Whether ``folder`` exists writable, or could be made in a writable parent."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            return False
        probe = probe.parent
    return os.access(probe, os.W_OK | os.X_OK)


def kernels() -> ModuleType | None:
    """The compiled-kernel module, or None when Numba cannot be imported (warned once)."""
    if "module" not in _state:
        folder = cache_folder(Path(__file__).parent, Path(os.path.expanduser("~")) / ".cache", os.environ)
        if folder is not None:
            os.environ["NUMBA_CACHE_DIR"] = str(folder)  # read when numba's config loads (below, or on first use)
            _log.info("no writable cache folder for the compiled kernels: using %s", folder)
        try:
            module: ModuleType | None = importlib.import_module(f"{__name__}.wheel_step")
        except (ImportError, RuntimeError) as exc:  # numba (or llvmlite) missing or broken; no cache locator
            module = None
            warnings.warn(f"the compiled spoke kernel is unavailable ({exc}); the NumPy implementation runs "
                          "(pip install numba for ~10x faster steps)", KernelUnavailable, stacklevel=3)
        _state["module"] = module
    return _state["module"]  # type: ignore[return-value]


def steady_3d() -> ModuleType | None:
    """The compiled 3-D steady pass's module (:mod:`.steady3d`), or None when Numba cannot be imported."""
    if kernels() is None:
        return None
    if "steady3d" not in _state:
        _state["steady3d"] = importlib.import_module(f"{__name__}.steady3d")
    return _state["steady3d"]  # type: ignore[return-value]


def locked_steady() -> ModuleType | None:
    """The compiled locked-wheel steady pass's module (:mod:`.locked`), or None when Numba cannot be imported."""
    if kernels() is None:
        return None
    if "locked" not in _state:
        _state["locked"] = importlib.import_module(f"{__name__}.locked")
    return _state["locked"]  # type: ignore[return-value]


def describe() -> str:
    """Which implementation steps the wheels here, for logs."""
    if not available():
        return "the NumPy step (Numba cannot be imported)"
    return f"the compiled kernel (Numba {kernels().NUMBA_VERSION})"  # type: ignore[union-attr]


def available() -> bool:
    """Whether the compiled kernels can run here."""
    return kernels() is not None


def resolve_backend(backend: str) -> str:
    """``"numba"`` or ``"numpy"`` for a requested backend (``auto``/``numba`` fall back, warned once).

    Raises:
        ValueError: an unknown backend name.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r}: must be one of {', '.join(BACKENDS)}")
    if backend == "numpy":
        return "numpy"
    return "numba" if available() else "numpy"


def compile_kernels() -> float:
    """Compile (or load from the disk cache) every kernel by running it once on a small wheel.

    Returns:
        The wall time it took [s], measured by the first call in the process (later calls return
        that figure at once); ~0 when Numba is unavailable.
    """
    if "compile_s" in _state:
        return float(_state["compile_s"])  # type: ignore[arg-type]
    t0 = time.perf_counter()
    if available():
        kernels().warm()  # type: ignore[union-attr]
        steady_3d().warm()  # type: ignore[union-attr]
        locked_steady().warm()  # type: ignore[union-attr]
    elapsed = time.perf_counter() - t0
    _state["compile_s"] = elapsed
    _log.debug("spoke kernels ready in %.3f s", elapsed)
    return elapsed
