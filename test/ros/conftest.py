"""Fixtures for the node tests: a DDS domain per test, the node as a subprocess, a test-side client.

Every test gets its own ``ROS_DOMAIN_ID`` (from the pid, the xdist worker and a
counter) with discovery limited to this host, so parallel runs never see each other.
The client spins with timeouts only: a missing message fails the test, never hangs it.
"""
from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

REPO_ROOT = Path(__file__).resolve().parents[2]
_COUNTER = itertools.count()
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # the test process's own participants too


def _next_domain_id() -> int:
    worker = int(re.sub(r"\D", "", os.environ.get("PYTEST_XDIST_WORKER", "")) or 0)
    return (os.getpid() * 31 + worker * 17 + next(_COUNTER)) % 100 + 1


@pytest.fixture
def domain_id() -> int:
    """A DDS domain id (1..100) of this test alone."""
    return _next_domain_id()


def node_env(domain: int) -> dict[str, str]:
    """Environment of a ROS child process: this checkout first on PYTHONPATH, own domain, localhost."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p)
    return env


class NodeProcess:
    """The node running in a subprocess; its output goes to a log file."""

    def __init__(self, params_file: Path, domain: int, log_path: Path, cwd: Path) -> None:
        self.log_path = log_path
        self._log = log_path.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tire_terrain_ros.ros.node", "--ros-args", "--params-file", str(params_file)],
            env=node_env(domain), cwd=cwd, stdout=self._log, stderr=subprocess.STDOUT)

    def log(self) -> str:
        return self.log_path.read_text()

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 15.0) -> int:
        """Send ``sig`` and wait for the exit code (killed if it does not end in time)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def wait_exit(self, timeout_s: float = 15.0) -> int:
        """Exit code of a node that ends by itself."""
        try:
            return self.proc.wait(timeout_s)
        finally:
            self.stop()


def params_yaml(params: dict[str, Any]) -> str:
    """A ROS 2 parameter file for every node (``/**``)."""
    return yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False)


@pytest.fixture
def start_node(tmp_path: Path, domain_id: int) -> Iterator[Callable[[dict[str, Any]], NodeProcess]]:
    """Start the node with the given parameters (nested as in a params file); stopped at teardown."""
    started: list[NodeProcess] = []

    def start(params: dict[str, Any]) -> NodeProcess:
        n = len(started)
        path = tmp_path / f"params_{n}.yaml"
        path.write_text(params_yaml(params))
        node = NodeProcess(path, domain_id, tmp_path / f"node_{n}.log", tmp_path)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()
        print(f"--- node log {node.log_path} ---\n{node.log()}")


class RosClient:
    """Test-side rclpy node in its own context and domain, spun only with timeouts."""

    def __init__(self, domain: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("node_test_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(end - time.monotonic(), 0.0)))

    def spin_until(self, predicate: Callable[[], Any], what: str, timeout_s: float = 10.0) -> Any:
        """Spin until ``predicate()`` is truthy and return it; fail naming ``what`` on timeout."""
        end = time.monotonic() + timeout_s
        while True:
            result = predicate()
            if result:
                return result
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def collect(self, msg_type: type, topic: str, depth: int = 1000) -> list[Any]:
        """Subscribe (reliable) and return the list the messages are appended to."""
        received: list[Any] = []
        self.node.create_subscription(msg_type, topic, received.append, depth)
        return received

    def call(self, srv_type: type, name: str, request: Any, timeout_s: float = 10.0) -> Any:
        client = self.node.create_client(srv_type, name)
        self.spin_until(client.service_is_ready, f"service {name}", timeout_s)
        future = client.call_async(request)
        self.spin_until(future.done, f"response of {name}", timeout_s)
        self.node.destroy_client(client)
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros(domain_id: int) -> Iterator[RosClient]:
    """A client in the test's domain."""
    client = RosClient(domain_id)
    yield client
    client.close()
