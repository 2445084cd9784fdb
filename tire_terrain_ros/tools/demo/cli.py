"""The ``demo`` subcommand of ``tire-terrain``.

:func:`register` adds it to the main command's subparsers; ``python -m
tire_terrain_ros.tools.demo.cli`` runs it on its own. The ROS modules load only when
the command runs, so the other subcommands work without ROS installed.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from ..standalone import run

from ...model.config import ConfigError, bundled_config


def _demo(args: argparse.Namespace) -> int:
    from .demo import run

    if args.config is None:
        try:
            args.config = str(bundled_config())
        except ConfigError as exc:
            print(f"tire-terrain demo: {exc}", file=sys.stderr)
            return 2
    return run(args)


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``demo`` to the subparsers of the ``tire-terrain`` command."""
    p = subparsers.add_parser("demo", help="run the node with a single-wheel test rig over DDS: drop, roll, "
                                           "slip sweep; bag, summary table and plots")
    p.add_argument("--config", default=None, help="ROS 2 parameter file (default: the bundled tractor tyre)")
    p.add_argument("--name", default=None, help="run name: the bag is runs/<name>/ (default demo_<time>)")
    p.add_argument("--duration", type=float, default=35.0, help="rig schedule length [s] (default 35; ~42 s in all)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--runs", default="runs", help="folder of the runs (default ./runs)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of node and rig (default: from the pid)")
    p.set_defaults(func=_demo)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry, without the main dispatcher."""
    return run(register, argv)


if __name__ == "__main__":
    sys.exit(main())
