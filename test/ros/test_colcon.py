"""The package builds with colcon (ament_python) where ``ros2 run`` finds it, and the
installed executable starts the node."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from geometry_msgs.msg import WrenchStamped

from .conftest import REPO_ROOT, RosClient

PACKAGE = "tire_terrain_ros"


def _colcon() -> str:
    found = shutil.which("colcon") or str(Path(sys.executable).with_name("colcon"))
    if not Path(found).exists():
        pytest.fail("colcon is not installed: pip install colcon-common-extensions (in the test extras)")
    return found


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / PACKAGE
    shutil.copytree(REPO_ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "install", "log", "runs", "__pycache__", ".pytest_cache", ".hypothesis"))
    out = subprocess.run([_colcon(), "build", "--packages-select", PACKAGE], cwd=ws, capture_output=True,
                         text=True, timeout=300, env={**os.environ, "AMENT_PREFIX_PATH": sys.prefix})
    assert out.returncode == 0, out.stdout + out.stderr
    return ws


def test_colcon_installs_the_executables_where_ros2_run_looks(workspace: Path) -> None:
    prefix = workspace / "install" / PACKAGE
    for exe in ("tire_terrain_node", "tire-terrain"):
        path = prefix / "lib" / PACKAGE / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} missing"
    share = prefix / "share" / PACKAGE
    assert (share / "package.xml").is_file()
    assert {p.name for p in (share / "config").glob("*.yaml")} >= {"tractor_rear_loam.yaml", "rover_sand.yaml"}
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file()


def test_installed_executable_starts_the_node(workspace: Path, ros: RosClient, domain_id: int,
                                              tmp_path: Path) -> None:
    prefix = workspace / "install" / PACKAGE
    site = prefix / Path(sysconfig.get_path("purelib")).relative_to(sys.prefix)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "AMENT_PREFIX_PATH": f"{prefix}{os.pathsep}{sys.prefix}", "PYTHONPATH": str(site),
           "PYTHONUNBUFFERED": "1"}
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    where = subprocess.run([sys.executable, "-c", "import tire_terrain_ros; print(tire_terrain_ros.__file__)"],
                           env=env, cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    assert Path(where.strip()).is_relative_to(prefix), where  # the node below runs the installed copy
    config = prefix / "share" / PACKAGE / "config" / "rover_sand.yaml"
    log = (tmp_path / "node.log").open("w")
    proc = subprocess.Popen([str(prefix / "lib" / PACKAGE / "tire_terrain_node"), "--ros-args", "--params-file",
                             str(config), "-p", "rate_hz:=200.0"], env=env, cwd=tmp_path, stdout=log,
                            stderr=subprocess.STDOUT)
    try:
        got = ros.collect(WrenchStamped, "/wheel/contact_wrench")
        # the installed copy compiles its kernels cold (its own source files): 7.5 s alone, over 30 s under load
        ros.spin_until(lambda: len(got) >= 5, "wrenches from the colcon-installed node", timeout_s=120.0)
        assert got[-1].header.frame_id == "wheel_hub"
    finally:
        proc.send_signal(2)
        code = proc.wait(15)
        log.close()
    text = (tmp_path / "node.log").read_text()
    assert code == 0, text
    installed = next(prefix.rglob("fastdds_writers.xml"))  # the writer profile ships and is read without error
    assert f"Fast DDS profiles from {installed}" in text, text
    assert "XMLPARSER" not in text, text
