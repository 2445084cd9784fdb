"""``tire-terrain demo``: the node and a single-wheel test rig talking over DDS, then a report.

The node (recording its inputs and outputs) and the rig of :mod:`.rig` run as two
processes in their own ROS domain on this host. The run is the bag folder
``runs/<name>/`` as ``ros2 bag record -o runs/<name>`` lays it out (``metadata.yaml``,
``<name>_0.mcap``), next to which the folder also keeps the parameter file (so
``tire-terrain replay runs/<name>`` needs no ``--config``), the rig's plan, the logs,
the summary and the plots. The summary averages the settled part of every slip plateau
of the first wheel and sets the model's steady rolling at the same deflection beside it.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from argparse import Namespace
from pathlib import Path
from typing import Mapping, TypedDict

import numpy as np
import yaml

from ...bag import read_messages
from ...jsontypes import JSON, JSONObject
from ...model import Phase, TireParams, steady_rolling
from ...model.config import read_params_file, wheel_names
from ...ros.messages import PHASE_RGB, diagnostic_values, stamp_ns
from ...ros.node_params import NodeConfig, node_config
from .processes import DemoError, child_env, start_node, stop

#: Share of a plateau at its start left out of the averages (the transient).
SETTLE_SHARE = 0.4
_NS = 1_000_000_000
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


def nest(flat: Mapping[str, JSON]) -> JSONObject:
    """Dotted parameter names back to a nested parameter tree; numbers written as text become numbers."""
    tree: JSONObject = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = tree
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = float(value) if isinstance(value, str) and _NUMBER.fullmatch(value) else value
    return tree


def demo_params(config: Path, bag: Path) -> JSONObject:
    """The config's parameters for the first wheel alone (the rig has one), recording to ``bag``,
    the hub height from ``<wheel>/hub_pose``, the phases with every wrench (for the phase plot)."""
    flat = read_params_file(config)
    wheel = wheel_names(flat)[0]
    others = [f"{w}." for w in wheel_names(flat)[1:]]
    flat = {k: v for k, v in flat.items() if not k.startswith(tuple(others))}
    flat.update({"wheels": [wheel], "record": True, "record_path": str(bag.resolve()), "phase_divisor": 1,
                 f"{wheel}.height_topic": f"{wheel}/hub_pose", f"{wheel}.height_source": "pose"})
    return {"/**": {"ros__parameters": nest(flat)}}


# -- the run ----------------------------------------------------------------------------


def run(args: Namespace) -> int:
    """The ``demo`` command."""
    try:
        return _run(Path(args.config), args.name or time.strftime("demo_%Y%m%d_%H%M%S"), float(args.duration),
                    not args.no_plots, Path(args.runs), args.domain_id)
    except DemoError as exc:
        print(f"tire-terrain demo: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tire-terrain demo: interrupted (node and rig stopped)", file=sys.stderr)
        return 130


def _run(config: Path, name: str, duration_s: float, plots: bool, runs: Path, domain_id: int | None) -> int:
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise DemoError(f"--name {name!r}: use letters, digits, '_', '-' and '.' only")
    if duration_s < 5.0:
        raise DemoError(f"--duration {duration_s:g}: needs at least 5 s for drop, rolling and the sweep")
    bag = runs / name
    if bag.exists():
        raise DemoError(f"{bag} exists; choose another --name")
    domain = domain_id if domain_id is not None else os.getpid() % 100 + 1
    runs.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{name}_", dir=runs) as tmp_dir:
        tmp = Path(tmp_dir)
        params_file, plan_file = tmp / "params.yaml", tmp / "rig_plan.json"
        params_file.write_text(yaml.safe_dump(demo_params(config, bag), sort_keys=False))
        try:
            cfg = node_config(read_params_file(params_file))
        except ValueError as exc:
            raise DemoError(f"{config}: {exc}") from None
        print(f"demo {name}: {config}, wheels {', '.join(w.name for w in cfg.wheels)}, ROS_DOMAIN_ID {domain}, "
              f"{duration_s:g} s", flush=True)
        node = start_node(params_file, domain, tmp / "node.log")
        rig = None
        try:
            with (tmp / "rig.log").open("wb") as rig_log:
                rig = subprocess.Popen([sys.executable, "-m", "tire_terrain_ros.tools.demo.rig", "--params-file",
                                        str(params_file), "--duration", str(duration_s), "--plan", str(plan_file)],
                                       env=child_env(domain, RCUTILS_LOGGING_USE_STDOUT="1"), stdout=rig_log)
            deadline = time.monotonic() + duration_s + 60.0
            while rig.poll() is None:
                if node.poll() is not None:
                    raise DemoError(f"the node ended early (exit {node.returncode}):\n{_tail(tmp / 'node.log')}")
                if time.monotonic() > deadline:
                    raise DemoError("the rig did not finish in time")
                time.sleep(0.1)
            if rig.returncode != 0:
                raise DemoError(f"the rig failed (exit {rig.returncode}):\n{_tail(tmp / 'rig.log')}\n"
                                f"node log:\n{_tail(tmp / 'node.log')}")
        finally:
            if rig is not None:
                stop(rig)
            code = stop(node)
        if code != 0 or not (bag / "metadata.yaml").is_file():
            raise DemoError(f"the node did not close the bag (exit {code}):\n{_tail(tmp / 'node.log')}")
        for path in (params_file, plan_file, tmp / "node.log", tmp / "rig.log"):
            shutil.copy2(path, bag / path.name)
    report = analyse(bag, cfg)
    text = report_text(report)
    (bag / "summary.txt").write_text(text + "\n")
    print(text)
    if plots:
        for path in plot(report, bag):
            print(f"plot: {path}")
    print(f"bag: {bag}/ (rosbag2 folder: metadata.yaml, {name}_0.mcap); replay: tire-terrain replay {bag}")
    return 0


# -- analysis ---------------------------------------------------------------------------


class DemoReport(TypedDict):
    """What :func:`analyse` reads from a demo's bag: per-plateau rows and the first wheel's time series
    (columns: time [ns] first; wrench: F_x, F_z [N], tau_y [N m]; joint: angle [rad], rate [rad/s];
    twist: v_x [m/s]; pose: hub height [m]), spoke phase codes per phase message."""

    wheel: str
    tire: TireParams
    plan: JSONObject
    rows: list[dict[str, str | float]]
    wrench: np.ndarray
    joint: np.ndarray
    twist: np.ndarray
    pose: np.ndarray
    phase_t: np.ndarray
    codes: np.ndarray
    node: dict[str, str]


#: One sample of a time series as read from the bag: its time [ns] and values (a phase message's codes).
Sample = tuple[float | np.ndarray, ...]


def analyse(bag: Path, cfg: NodeConfig) -> DemoReport:
    """Time series of the first wheel and the per-plateau averages, from the bag and the rig plan."""
    import json

    wheel = cfg.wheels[0]
    tire = wheel.tire
    plan = json.loads((bag / "rig_plan.json").read_text())
    topics = {f"/{t.lstrip('/')}": key for t, key in ((wheel.wrench_topic, "wrench"), (wheel.phase_topic, "phases"),
                                                      (cfg.joint_states_topic, "joint"), (wheel.twist_topic, "twist"),
                                                      (wheel.height_topic, "pose"))}
    data: dict[str, list[Sample]] = {k: [] for k in ("wrench", "phases", "joint", "twist", "pose")}
    node_status: dict[str, str] = {}
    for topic, _, t, msg in read_messages(bag, [*topics, "/diagnostics"]):
        key = topics.get(topic)
        if key == "wrench":
            data[key].append((stamp_ns(msg.header.stamp), msg.wrench.force.x, msg.wrench.force.z, msg.wrench.torque.y))
        elif key == "phases":
            data[key].append((t, np.frombuffer(bytes(msg.data), dtype=np.uint8)))
        elif key == "joint":
            if wheel.joint_name in msg.name:
                i = list(msg.name).index(wheel.joint_name)
                data[key].append((t, msg.position[i], msg.velocity[i]))
        elif key == "twist":
            data[key].append((t, msg.twist.linear.x))
        elif key == "pose":
            data[key].append((t, msg.pose.position.z))
        else:
            node_status.update(next((diagnostic_values(s) for s in msg.status if s.name.endswith(": stepping")), {}))
    if not data["wrench"] or not data["joint"]:
        raise DemoError(f"{bag} holds no wrenches or joint states of {wheel.name}")
    begin, end = plan["t0_ns"], plan["segments"][-1]["end_ns"]  # the rig's schedule, not the hold after it

    def during(rows: list[Sample]) -> list[Sample]:
        return [r for r in rows if begin <= r[0] <= end]
    wrench, joint, twist, pose = (np.array(during(data[k]), dtype=float).reshape(-1, n)
                                  for k, n in (("wrench", 4), ("joint", 3), ("twist", 2), ("pose", 2)))
    phases = during(data["phases"])
    phase_t = np.array([t for t, _ in phases], dtype=float)
    codes = np.array([c for _, c in phases]) if phases else np.zeros((0, tire.spokes), np.uint8)
    radius = tire.radius_m
    rows = []
    for seg in plan["segments"]:
        if seg["kind"] != "plateau":
            continue
        lo = seg["start_ns"] + SETTLE_SHARE * (seg["end_ns"] - seg["start_ns"])
        hi = seg["end_ns"]

        def window(t: np.ndarray) -> np.ndarray:
            return (t >= lo) & (t < hi)
        w, j, v, p = (window(a[:, 0]) for a in (wrench, joint, twist, pose))
        c = window(phase_t)
        if not (w.any() and j.any() and v.any() and p.any()):
            continue
        load = float(wrench[w, 2].mean())
        pull = float(wrench[w, 1].mean())
        thrust = float(-wrench[w, 3].mean() / radius)
        rate = float(joint[j, 2].mean())
        slip = 1.0 - float(twist[v, 1].mean()) / (radius * rate) if rate > 0 else float("nan")
        contact = np.count_nonzero(codes[c] != Phase.FREE)
        stick = float(np.count_nonzero(codes[c] == Phase.STICK) / contact) if contact else float("nan")
        deflection = radius - float(pose[p, 1].mean())
        model = steady_rolling(tire, deflection, slip, spin_rate_rad_s=rate) if 0 < deflection < radius else None
        rows.append({"segment": seg["name"], "slip": slip, "deflection_m": deflection, "load_n": load,
                     "net_pull_n": pull, "gross_thrust_n": thrust, "npr": pull / load, "gtr": thrust / load,
                     "stick_share": stick,
                     "model_npr": float(model.net_pull_ratio) if model else float("nan"),
                     "model_gtr": float(model.gross_thrust_ratio) if model else float("nan")})
    return {"wheel": wheel.name, "tire": tire, "plan": plan, "rows": rows, "wrench": wrench, "joint": joint,
            "twist": twist, "pose": pose, "phase_t": phase_t, "codes": codes, "node": node_status}


_COLUMNS = (("segment", "segment", "{}"), ("slip", "slip", "{:+.3f}"), ("load_n", "load [N]", "{:.4g}"),
            ("net_pull_n", "net pull [N]", "{:.4g}"), ("gross_thrust_n", "gross thrust [N]", "{:.4g}"),
            ("npr", "NPR", "{:+.3f}"), ("gtr", "GTR", "{:+.3f}"), ("stick_share", "stick", "{:.2f}"),
            ("model_npr", "model NPR", "{:+.3f}"), ("model_gtr", "model GTR", "{:+.3f}"))


def report_text(report: DemoReport) -> str:
    """The summary: rig and node figures, one table row per slip plateau."""
    plan, node = report["plan"], report["node"]
    rig = next(w for w in plan["wheels"] if w["name"] == report["wheel"])
    lines = [f"wheel {report['wheel']}: dead weight {rig['weight_n']:.4g} N, moving mass {rig['mass_kg']:.4g} kg, "
             f"carriage {plan['speed_m_s']:.3g} m/s; averages over the last {100 * (1 - SETTLE_SHARE):.0f}% "
             "of each plateau"]
    age = plan.get("wrench_age_ms", {})
    if age:
        lines.append(f"rig loop: the wrench it integrates is {age['p50']:.2f} ms old (p50), {age['p99']:.2f} ms (p99), "
                     f"{age['max']:.1f} ms at most")
    if node:
        lines.append(f"node: {node.get('steps', '?')} steps at {node.get('rate_hz', '?')} Hz, "
                     f"{node.get('skipped_steps', '?')} skipped, {node.get('overruns', '?')} overruns, "
                     f"step time mean {node.get('step_time_mean_us', '?')} us")
    cells = [[fmt.format(r[key]) for key, _, fmt in _COLUMNS] for r in report["rows"]]
    widths = [max(len(head), *(len(c[i]) for c in cells)) if cells else len(head)
              for i, (_, head, _) in enumerate(_COLUMNS)]
    lines.append("  ".join(head.rjust(w) for (_, head, _), w in zip(_COLUMNS, widths)))
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
    lines.append("NPR = net pull / load, GTR = gross thrust (= -torque_y / R) / load, stick = share of contact "
                 "spokes sticking; model = steady rolling at the measured deflection")
    return "\n".join(lines)


# -- plots ------------------------------------------------------------------------------


def plot(report: DemoReport, out_dir: Path) -> list[Path]:
    """forces_vs_slip.png (against the model's steady curve) and spoke_phases.png (phases over time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    tire, rows = report["tire"], report["rows"]
    deflections = [r["deflection_m"] for r in rows if 0.0 < r["deflection_m"] < tire.radius_m]
    deflection = float(np.median(deflections)) if deflections else 0.05 * tire.radius_m
    slip_grid = np.linspace(-0.5, 0.8, 131)
    model = steady_rolling(tire, deflection, slip_grid)
    s = np.array([r["slip"] for r in rows])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, series in ((ax1, (("load_n", "load W", "k", model.load_n / 1e3, 1e-3),
                              ("net_pull_n", "net pull NP", "tab:blue", model.net_pull_n / 1e3, 1e-3),
                              ("gross_thrust_n", "gross thrust GT", "tab:red", model.gross_thrust_n / 1e3, 1e-3))),
                       (ax2, (("npr", "NPR", "tab:blue", model.net_pull_ratio, 1.0),
                              ("gtr", "GTR", "tab:red", model.gross_thrust_ratio, 1.0),
                              ("stick_share", "stick share", "tab:green", model.stick_share, 1.0)))):
        for i, (key, label, colour, curve, scale) in enumerate(series):
            ax.plot(slip_grid, curve, "-" if i != 1 else "--", color=colour, lw=1, label=f"{label}, model")
            ax.plot(s, [r[key] * scale for r in rows], "s" if i == 1 else "o", color=colour,
                    mfc="none" if i == 1 else colour, ms=8 if i == 1 else 5, label=f"{label}, node over DDS")
    for ax, ylabel in ((ax1, "force [kN]"), (ax2, "ratio")):
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.axvline(0.0, color="0.7", lw=0.8)
        ax.set_xlabel("slip ratio s = 1 - U/(R ω)")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    fig.suptitle(f"{report['wheel']}: rig plateaus vs steady rolling at δ = {1e3 * deflection:.1f} mm", fontsize=10)
    fig.tight_layout()
    forces = out_dir / "forces_vs_slip.png"
    fig.savefig(forces, dpi=110)
    plt.close(fig)

    phases = out_dir / "spoke_phases.png"
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, gridspec_kw={"height_ratios": [1, 2]})
    t0 = report["plan"]["t0_ns"]
    wrench, joint, twist = report["wrench"], report["joint"], report["twist"]
    top.plot((wrench[:, 0] - t0) / _NS, wrench[:, 2] / 1e3, color="k", lw=0.8, label="load W [kN]")
    rate = np.interp(twist[:, 0], joint[:, 0], joint[:, 2])
    moving = (rate > 1e-6) & (twist[:, 1] > 0.01 * report["plan"]["speed_m_s"])
    slip = 1.0 - twist[moving, 1] / (tire.radius_m * rate[moving])
    right = top.twinx()
    right.plot((twist[moving, 0] - t0) / _NS, slip, color="tab:purple", lw=0.8)
    right.set_ylabel("slip", color="tab:purple")
    top.set_ylabel("load [kN]")
    image, view_deg, times = _phase_image(report)
    colours = [(1.0, 1.0, 1.0)] + [PHASE_RGB[p] for p in (Phase.STICK, Phase.FORWARD_SLIP, Phase.BACKWARD_SLIP)]
    if image.size:
        bottom.imshow(image, aspect="auto", origin="lower", interpolation="nearest", vmin=0, vmax=3,
                      cmap=ListedColormap(colours), extent=[times[0], times[-1], -view_deg, view_deg])
    bottom.set_ylabel("spoke angle from bottom [deg]")
    bottom.set_xlabel("time since the rig started [s]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours[1:]]
    bottom.legend(handles, ["stick", "forward slip", "backward slip"], fontsize=7, loc="upper right")
    top.set_title(f"{report['wheel']}: load, slip and spoke phases (white = free)", fontsize=10)
    fig.tight_layout()
    fig.savefig(phases, dpi=110)
    plt.close(fig)
    return [forces, phases]


def _phase_image(report: DemoReport, columns: int = 1200) -> tuple[np.ndarray, float, np.ndarray]:
    """(angle bins x time) phase codes of the spokes near the bottom, in the non-spinning hub frame."""
    codes, phase_t, joint = report["codes"], report["phase_t"], report["joint"]
    if not len(codes):
        return np.zeros((0, 0), np.uint8), 1.0, np.zeros(1)
    m = codes.shape[1]
    pick = np.unique(np.linspace(0, len(codes) - 1, min(columns, len(codes))).astype(int))
    held = np.clip(np.searchsorted(joint[:, 0], phase_t[pick], side="right") - 1, 0, len(joint) - 1)
    spin = joint[held, 1] + joint[held, 2] * (phase_t[pick] - joint[held, 0]) / _NS  # as the node holds it
    angle = np.angle(np.exp(1j * (2.0 * np.pi * np.arange(m)[None, :] / m - spin[:, None])))
    touching = codes[pick] != Phase.FREE
    reach = float(np.abs(angle[touching]).max()) if touching.any() else 0.3
    pitch = 2 * np.pi / m  # one row per spoke pitch, centred on the bottom
    half = int(np.ceil(min(np.pi, 1.25 * reach + pitch) / pitch))
    bins = 2 * half + 1
    rows = np.rint(angle / pitch).astype(int) + half
    view = (half + 0.5) * pitch
    image = np.zeros((bins, len(pick)), np.uint8)
    inside = (rows >= 0) & (rows < bins)
    cols = np.broadcast_to(np.arange(len(pick))[:, None], rows.shape)
    image[rows[inside], cols[inside]] = codes[pick][inside]
    return image, float(np.degrees(view)), (phase_t[pick] - report["plan"]["t0_ns"]) / _NS
