"""The node and its companions as child processes: own ROS domain, this host only, this checkout.

Used by the demo and by the node benchmark.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from ...errors import TireTerrainError


class DemoError(TireTerrainError, RuntimeError):
    """The demo or the node benchmark cannot run or did not complete; the message says why."""


def child_env(domain_id: int, **extra: str) -> dict[str, str]:
    """Environment of a ROS child: its own domain, this host only, this checkout importable."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[3])
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p), **extra)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    return env


def start_node(params_file: Path, domain_id: int, log_path: Path,
               module: str = "tire_terrain_ros.ros.node") -> subprocess.Popen[bytes]:
    """The tyre-terrain node (``python -m module``) as a subprocess; stdout and stderr go to ``log_path``."""
    with log_path.open("wb") as log:
        return subprocess.Popen([sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)],
                                env=child_env(domain_id), stdout=log, stderr=subprocess.STDOUT)


def stop(proc: subprocess.Popen[bytes], timeout_s: float = 20.0) -> int:
    """SIGINT, then SIGKILL if ``proc`` has not ended within ``timeout_s``; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
