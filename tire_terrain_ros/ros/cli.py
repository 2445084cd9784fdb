"""The ROS subcommands of ``tire-terrain``: ``demo`` and ``replay``.

:func:`register` adds them to the main command's subparsers; ``python -m
tire_terrain_ros.ros.cli`` runs them on their own. Modules load only when a command runs.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any, Sequence


def _demo(args: argparse.Namespace) -> int:
    from .demo import run

    return run(args)


def _replay(args: argparse.Namespace) -> int:
    from .replay import run

    return run(args)


def register(subparsers: Any) -> None:
    """Add ``demo`` and ``replay`` to the subparsers of the ``tire-terrain`` command."""
    p = subparsers.add_parser("demo", help="run the node with a single-wheel test rig over DDS: drop, roll, "
                                           "slip sweep; bag, summary table and plots")
    p.add_argument("--config", default=None, help="ROS 2 parameter file (default: the bundled tractor tyre)")
    p.add_argument("--name", default=None, help="run name: the bag is runs/<name>/ (default demo_<time>)")
    p.add_argument("--duration", type=float, default=35.0, help="rig schedule length [s] (default 35; ~42 s in all)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--runs", default="runs", help="folder of the runs (default ./runs)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of node and rig (default: from the pid)")
    p.set_defaults(func=_demo)
    p = subparsers.add_parser("replay", help="re-run a recorded bag's inputs through the model (offline, compared "
                                             "with the recorded outputs) or publish them to a node (--live)")
    p.add_argument("bag", help="bag folder (or .mcap file) recorded by the node")
    p.add_argument("--out", default=None, help="new bag: inputs + recomputed outputs (default <bag>_replay)")
    p.add_argument("--config", dest="replay_config", default=None, metavar="FILE",
                   help="the node's parameter file (default: params.yaml in the bag folder, else the bundled one)")
    p.add_argument("--live", action="store_true",
                   help="publish the inputs and /clock over DDS to a running node (use_sim_time)")
    p.add_argument("--rate", type=float, default=1.0, help="live: playback speed factor (default 1)")
    p.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    p.add_argument("--tolerance", type=float, default=1e-9,
                   help="offline: exit 1 if a field's relative difference exceeds this (default 1e-9)")
    p.add_argument("--json", action="store_true", help="offline: the report as JSON")
    p.set_defaults(func=_replay)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tire-terrain")
    register(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    args = parser.parse_args(argv)
    if getattr(args, "config", "unset") is None:
        from ..cli import default_config

        args.config = default_config()
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
