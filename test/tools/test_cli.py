"""The tire-terrain command: JSON outputs against the model API, tables, errors."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tire_terrain_ros.model import load_deflection_all_stick, steady_rolling
from tire_terrain_ros.model.config import load_tire_params

ROOT = Path(__file__).resolve().parents[2]
TRACTOR = ROOT / "config" / "tractor_rear_loam.yaml"


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tire_terrain_ros.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


def test_load_deflection_json_agrees_with_the_closed_form():
    out = cli("load-deflection", "--config", str(TRACTOR), "--deflection", "0.01,0.03,0.05", "--json")
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    p = load_tire_params(TRACTOR)
    closed = load_deflection_all_stick(p, np.array([0.01, 0.03, 0.05]))
    assert [r["deflection_m"] for r in rows] == [0.01, 0.03, 0.05]
    for row, want in zip(rows, closed):
        assert row["load_all_stick_n"] == pytest.approx(want, rel=1e-9)
        assert row["load_n"] == pytest.approx(want, rel=5e-3)  # 360 spokes
        total = sum(row[f"spokes_{k}"] for k in ("free", "stick", "forward_slip", "backward_slip"))
        assert total == p.spokes and row["spokes_stick"] > 0


def test_steady_json_and_table():
    out = cli("steady", "--config", str(TRACTOR), "--deflection", "0.05", "--slip", "-0.2,0,0.1", "--json")
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    res = steady_rolling(load_tire_params(TRACTOR), 0.05, np.array([-0.2, 0.0, 0.1]))
    np.testing.assert_allclose([r["net_pull_n"] for r in rows], res.net_pull_n, rtol=1e-12)
    np.testing.assert_allclose([r["gross_thrust_ratio"] for r in rows], res.gross_thrust_ratio, rtol=1e-12)
    assert rows[0]["net_pull_n"] < 0 < rows[2]["net_pull_n"]
    table = cli("steady", "--config", str(TRACTOR), "--deflection", "0.05", "--slip", "0.1")
    assert table.returncode == 0 and "net_pull_ratio" in table.stdout.splitlines()[0]


def test_bad_input_gets_a_clear_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TRACTOR.read_text().replace("mu: 0.65", "mu: -0.3"))
    out = cli("steady", "--config", str(bad), "--deflection", "0.05", "--slip", "0.1")
    assert out.returncode == 2 and "tire.mu" in out.stderr and "-0.3" in out.stderr
    out = cli("load-deflection", "--config", str(TRACTOR), "--deflection", "2.0")
    assert out.returncode == 2 and "deflection" in out.stderr
    out = cli("steady", "--config", str(tmp_path / "missing.yaml"), "--deflection", "0.05", "--slip", "0.1")
    assert out.returncode == 2 and "missing.yaml" in out.stderr


def test_plot_steady_writes_the_maps(tmp_path):
    out = cli("plot-steady", "--config", str(ROOT / "config" / "rover_sand.yaml"), "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {"gross_thrust_ratio.png", "net_pull_ratio.png", "normal_load.png", "stick_share.png",
            "root_manifold.png"} <= names
    assert all((tmp_path / n).stat().st_size > 10_000 for n in names)
