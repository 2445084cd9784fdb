"""Shared test setup: keep any ROS traffic of the tests on this host and in its own domain."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
# One domain per test session (0..100 are valid on Linux alongside other participants).
ROS_DOMAIN_ID = str(os.getpid() % 90 + 10)

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", ROS_DOMAIN_ID)
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


def ros_env(**extra: str) -> dict[str, str]:
    """Environment for a child process that may start ROS: localhost only, own domain.

    The repository root goes first on PYTHONPATH so the child imports this checkout.
    """
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p
    )
    env.update(extra)
    return env


@pytest.fixture
def ros_child_env() -> dict[str, str]:
    """:func:`ros_env` as a fixture, for tests that spawn ROS processes."""
    return ros_env()


# Property tests: random examples on a developer's machine, a fixed sequence in CI
# (CI=true), so a CI run is reproducible; HYPOTHESIS_PROFILE=deep searches harder.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("default", max_examples=30)
_hypothesis_settings.register_profile("ci", max_examples=30, derandomize=True, print_blob=True)
_hypothesis_settings.register_profile("deep", max_examples=400)
_hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "default"))
