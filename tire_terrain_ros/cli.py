"""The ``tire-terrain`` command: thin dispatch to the model, ROS and tool layers.

Layers are imported only by the subcommand that needs them, so the model and
the tools run without ROS installed.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Sequence

from .model.config import ConfigError, bundled_config


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _params(args: argparse.Namespace):
    from .model.config import load_tire_params

    return load_tire_params(args.config, getattr(args, "wheel", None))


def _print(rows: object, as_json: bool) -> None:
    from .tools.analysis import format_rows

    print(json.dumps(rows, indent=2) if as_json else format_rows(rows))  # type: ignore[arg-type]


def _load_deflection(args: argparse.Namespace) -> int:
    from .tools.analysis import load_deflection_table

    _print(load_deflection_table(_params(args), args.deflection), args.json)
    return 0


def _steady(args: argparse.Namespace) -> int:
    from .tools.analysis import steady_table

    _print(steady_table(_params(args), args.deflection, args.slip, args.spin_rate, args.slip_angle_deg), args.json)
    return 0


def _plot_steady(args: argparse.Namespace) -> int:
    from .tools.plots import steady_maps

    for path in steady_maps(_params(args), args.out):
        print(path)
    return 0


def _bench(args: argparse.Namespace) -> int:
    if args.node:
        from .tools.bench_node import main as bench_node

        modes = {"both": ("timer", "lockstep"), "off": ("timer",), "on": ("lockstep",)}[args.lockstep]
        return bench_node(args.config, duration_s=args.duration, as_json=args.json, null_model=args.null_model,
                          modes=modes, cpu_wake_latency_us=args.cpu_wake_latency_us, stages=args.stages)
    if args.lateral:
        from .tools.bench_lateral import LateralCase
        from .tools.bench_lateral import main as bench_lateral

        return bench_lateral(_params(args), as_json=args.json, case=LateralCase(slip_angle_deg=args.slip_angle_deg))
    from .tools.bench import main

    return main(_params(args), as_json=args.json)


def _convergence(args: argparse.Namespace) -> int:
    from .tools.convergence import main

    return main(_params(args), as_json=args.json, slip_angle_deg=args.slip_angle_deg)


def default_config() -> str:
    """The bundled default parameter file (the source tree's or the installed one)."""
    try:
        return str(bundled_config())
    except ConfigError as exc:
        raise SystemExit(f"tire-terrain: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tire-terrain", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def model_command(name: str, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_)
        p.add_argument("--config", default=None, help="ROS 2 parameter file (default: the bundled tractor tyre)")
        p.add_argument("--wheel", default=None, help="wheel name in the file (default: the first)")
        p.add_argument("--json", action="store_true", help="JSON on stdout")
        return p

    p = model_command("load-deflection", "normal load and spoke phases of a wheel lowered without rotation")
    p.add_argument("--deflection", type=_floats, required=True, help="deflections [m], comma-separated")
    p.set_defaults(func=_load_deflection)
    p = model_command("steady", "steady rolling: W, NP, GT, GTR, NPR, stick share (and F_y, M_z) per slip")
    p.add_argument("--deflection", type=float, required=True, help="deflection [m]")
    p.add_argument("--slip", type=_floats, required=True,
                   help="slip ratios s = 1 - U/(R omega), U the speed along the heading, comma-separated")
    p.add_argument("--slip-angle-deg", type=_floats, default=None, metavar="A1,...",
                   help="slip angles alpha = atan2(-v_y, v_x) [deg]: every slip at every angle, with the side "
                        "force and aligning moment")
    p.add_argument("--spin-rate", type=float, default=1.0, help="spin rate [rad/s] (matters with damping)")
    p.set_defaults(func=_steady)
    p = model_command("plot-steady", "PNG maps of GTR, NPR, W, stick share over (deflection, slip)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_plot_steady)
    p = model_command("bench", "speed of the model step (or of the node with --node)")
    p.add_argument("--node", action="store_true", help="run the node with 4 wheels x 360 spokes at 1 kHz")
    p.add_argument("--lateral", action="store_true", help="the 3-D step at a slip angle against the planar step")
    p.add_argument("--slip-angle-deg", type=float, default=5.0, help="slip angle of --lateral [deg] (default 5)")
    p.add_argument("--duration", type=float, default=60.0, help="node benchmark duration [s] (3600: a soak run)")
    p.add_argument("--null-model", action="store_true",
                   help="with --node: a stand-in model that costs nothing, to show the node's own costs")
    p.add_argument("--lockstep", choices=("both", "off", "on"), default="both",
                   help="with --node: the node's lockstep parameter; both: one node of each, one after the other "
                        "(default)")
    p.add_argument("--cpu-wake-latency-us", type=int, default=-1,
                   help="with --node: the node's cpu_wake_latency_us (0: idle cores poll; default -1: the system's "
                        "idle states)")
    p.add_argument("--stages", action="store_true",
                   help="with --node: a node that notes the clock at each stage; prints where the latency of the "
                        "slowest 2%% of inputs goes")
    p.set_defaults(func=_bench)
    p = model_command("convergence", "dependence of the results on the spoke count and the input rate")
    p.add_argument("--slip-angle-deg", type=float, default=0.0, help="slip angle [deg]: compare F_y and M_z too")
    p.set_defaults(func=_convergence)
    for module in _TOOL_MODULES:
        __import__(module, fromlist=["register"]).register(sub)
    return parser


#: Modules that add their own subcommands with ``register(subparsers)``.
_TOOL_MODULES: tuple[str, ...] = ("tire_terrain_ros.tools.fit.cli", "tire_terrain_ros.tools.diagnose.cli",
                                  "tire_terrain_ros.tools.batch.cli",
                                  "tire_terrain_ros.tools.demo.cli", "tire_terrain_ros.tools.replay.cli",
                                  "tire_terrain_ros.tools.lateral.cli", "tire_terrain_ros.tools.sim.cli")


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--slip -0.2,0,0.1`` through: argparse would read '-0.2,0,0.1' as an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i].startswith("--") and "=" not in argv[i] and i + 1 < len(argv) and re.match(r"^-[\d.]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "node":  # ROS arguments pass through untouched
        from .ros.node import main as node_main

        return int(node_main(argv[1:]) or 0)
    args = build_parser().parse_args(_join_negative_values(argv))
    if getattr(args, "config", "unset") is None:
        args.config = default_config()
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"tire-terrain {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
