"""``tire-terrain rover``: the tyre node and the MuJoCo rover as two processes over DDS, one scenario.

The processes and their parameters come from ``launch/rover.launch.xml`` (read by
:mod:`.launch_xml`, so ``ros2 launch`` and this command start the same thing). The run
folder gets the node's bag (``--record``), the rover's ``trace.npz``, ``summary.json``,
``speed.png``, ``slip.png``, ``forces.png``, both logs and ``node_params.yaml`` (the node's
parameters as it got them, also copied into the bag as ``params.yaml`` for
``tire-terrain replay``). :func:`register` adds the subcommand; ``python -m
tire_terrain_ros.tools.sim.cli rover ...`` runs it on its own.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import yaml

from ...jsontypes import JSONObject
from .scenarios import SCENARIOS

if TYPE_CHECKING:  # loaded when the command runs
    from .launch_xml import Processes

def _bundled(name: str) -> str:
    from .launch_xml import package_share

    return str(package_share("tire_terrain_ros") / "config" / name)


def _run_dir(args: argparse.Namespace) -> Path:
    if args.out:
        return Path(args.out)
    base = Path(args.runs) / f"rover_{args.scenario}_{time.strftime('%Y%m%d-%H%M%S')}"
    target, n = base, 1
    while target.exists():
        n += 1
        target = base.with_name(f"{base.name}_{n}")
    return target


def _format(summary: JSONObject) -> str:
    lines = [f"scenario {summary.get('scenario')} ({summary.get('mode')}): {summary.get('steps')} steps, "
             f"{summary.get('sim_time_s', 0):.3f} s sim time, real-time factor {summary.get('real_time_factor')}"]
    for key in ("lockstep_wait_p50_ms", "lockstep_wait_p99_ms", "bridge_step_p50_us", "resent_clock_ticks",
                "step_wall_us", "node_cpu_per_step_us", "rover_cpu_per_step_us", "node_step_time_mean_us",
                "drawbar_n", "drive_speed_m_s",
                "brake_speed_m_s", "stopped", "stop_time_s", "stop_distance_m", "travel_after_stop_m",
                "final_speed_m_s", "coulomb_stop_distance_m", "slope_deg", "mu", "expected", "observed",
                "window_accel_m_s2", "model_accel_m_s2", "turn_speed_m_s", "kinematic_yaw_rate_rad_s",
                "yaw_rate_rad_s", "model_yaw_rate_rad_s", "yaw_rate_rel_error", "side_slip_deg",
                "model_side_slip_deg", "turn_radius_m", "failure"):
        if key in summary and summary[key] is not None:
            value = summary[key]
            lines.append(f"  {key:28} {value:.6g}" if isinstance(value, float) else f"  {key:28} {value}")
    wheels = summary.get("wheels", [])
    per_wheel = [k for k, v in summary.items() if isinstance(v, dict) and set(v) == set(wheels)]
    if per_wheel:
        lines.append(f"  {'per wheel':28} " + " ".join(f"{w:>12}" for w in wheels))
        for key in per_wheel:
            lines.append(f"  {key:28} " + " ".join(f"{summary[key].get(w, math.nan):12.6g}" for w in wheels))
    return "\n".join(lines)


def _budget(summary: JSONObject, procs: Processes, bag: Path) -> dict[str, float]:
    """Per step of the stepping loop: wall time, and each process's CPU time in that loop [us];
    from a recorded bag, the node's own step time (model step and wrench publishing)."""
    steps, wall = summary.get("steps") or 0, summary.get("wall_time_s")
    if not steps or not wall:
        return {}
    out: dict[str, float] = {"step_wall_us": 1e6 * wall / steps}
    if summary.get("loop_cpu_s") is not None:
        out["rover_cpu_per_step_us"] = 1e6 * summary["loop_cpu_s"] / steps
    window = summary.get("loop_wall_clock_s")
    if window:
        node_cpu = procs.cpu_between("tire_terrain_node", window[0], window[1])
        if node_cpu is not None:
            out["node_cpu_per_step_us"] = 1e6 * node_cpu / steps
    if (bag / "metadata.yaml").is_file():
        from ...bag.errors import BagError
        from ...bag.reader import read_messages
        from ...ros.messages import diagnostic_values

        try:
            for _, _, _, msg in read_messages(bag, ["/diagnostics"]):
                for status in msg.status:
                    values = diagnostic_values(status)
                    if "step_time_mean_us" in values:
                        out["node_step_time_mean_us"] = float(values["step_time_mean_us"])
        except BagError:
            pass
    return out


def run(args: argparse.Namespace) -> int:
    """Start node and rover from the launch file, wait for the scenario, print the summary."""
    if importlib.util.find_spec("mujoco") is None:
        print("tire-terrain rover: the MuJoCo rover needs the mujoco package: pip install 'tire_terrain_ros[sim]'",
              file=sys.stderr)
        return 2
    from .launch_xml import LaunchFileError, Processes, load, package_share

    config = str(Path(args.rover_config or _bundled("rover_sand.yaml")).resolve())
    run_dir = _run_dir(args).resolve()
    if run_dir.exists() and any(run_dir.iterdir()):
        print(f"tire-terrain rover: {run_dir} exists and is not empty; choose another --out", file=sys.stderr)
        return 2
    run_dir.mkdir(parents=True, exist_ok=True)
    extra = {k: v for k, v in (("speed_m_s", args.speed), ("drawbar_ratio", args.drawbar_ratio),
                               ("slope_deg", args.slope), ("yaw_rate_rad_s", args.yaw_rate)) if v is not None}
    extra_file = run_dir / "scenario_params.yaml"
    extra_file.write_text(yaml.safe_dump({"mujoco_rover": {"ros__parameters": extra}}, sort_keys=False))
    launch_args = {"config": config, "extra_params": str(extra_file), "scenario": args.scenario,
                   "duration": repr(float(args.duration)), "mode": args.mode,
                   "use_sim_time": "true" if args.mode == "lockstep" else "false",
                   "run_dir": str(run_dir), "record": "true" if args.record else "false"}
    try:
        nodes = load(package_share("tire_terrain_ros") / "launch" / "rover.launch.xml", launch_args)
        tyre_node = next(n for n in nodes if n.exec == "tire_terrain_node")
        node_params = tyre_node.parameters()
    except LaunchFileError as exc:
        print(f"tire-terrain rover: {exc}", file=sys.stderr)
        return 2
    params_file = run_dir / "node_params.yaml"
    params_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": node_params}}, sort_keys=False))
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    procs = Processes(nodes, run_dir, env=env, cwd=run_dir)
    codes = procs.wait(timeout_s=args.timeout)
    if args.record and (run_dir / "bag").is_dir():
        shutil.copyfile(params_file, run_dir / "bag" / "params.yaml")
    summary_path = run_dir / "summary.json"
    rover_code = codes.get("mujoco_rover")
    if not summary_path.is_file():
        print(f"tire-terrain rover: no summary (exit codes {codes}); see {run_dir}/mujoco_rover.log:\n"
              + procs.log("mujoco_rover")[-3000:], file=sys.stderr)
        return 2 if rover_code in (0, None) else int(rover_code)
    summary = json.loads(summary_path.read_text())
    summary.update(_budget(summary, procs, run_dir / "bag"))
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    summary["run_dir"] = str(run_dir)
    summary["exit_codes"] = codes
    print(json.dumps(summary, indent=2) if args.json else _format(summary) + f"\n  run folder: {run_dir}")
    return 0 if rover_code == 0 and not summary.get("failure") else 1


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``rover`` to the subparsers of the ``tire-terrain`` command."""
    p = subparsers.add_parser("rover", help="the node and a MuJoCo rover over DDS: one scenario, bag, summary, plots")
    p.add_argument("--config", dest="rover_config", default=None, metavar="FILE",
                   help="tyre and vehicle parameter file (default: the bundled rover_sand.yaml)")
    p.add_argument("--scenario", choices=SCENARIOS[1:], default="settle", help="what the rover does (default settle)")
    p.add_argument("--duration", type=float, default=0.0, help="run length [s] (default: the scenario's)")
    p.add_argument("--mode", choices=("lockstep", "free"), default="lockstep",
                   help="lockstep (the node on the rover's /clock, deterministic) or free (real time)")
    p.add_argument("--speed", type=float, default=None, help="forward speed [m/s] (default: the config's)")
    p.add_argument("--drawbar-ratio", type=float, default=None, help="straight: drawbar pull / weight")
    p.add_argument("--slope", type=float, default=None, help="slope: angle [deg]")
    p.add_argument("--yaw-rate", type=float, default=None,
                   help="turn: yaw rate whose skid-steer wheel speeds are commanded [rad/s] (default 0.2)")
    p.add_argument("--record", action="store_true", help="the node records a bag into the run folder")
    p.add_argument("--out", default=None, help="run folder (default runs/rover_<scenario>_<time>)")
    p.add_argument("--runs", default="runs", help="parent of the default run folder")
    p.add_argument("--timeout", type=float, default=None, help="stop both processes after this wall time [s]")
    p.add_argument("--json", action="store_true", help="the summary as JSON")
    p.set_defaults(func=run)


def main(argv: Sequence[str] | None = None) -> int:
    from ..standalone import run as standalone

    return standalone(register, argv)


if __name__ == "__main__":
    sys.exit(main())
