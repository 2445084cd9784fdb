"""Run one tool's subcommands without the main ``tire-terrain`` dispatcher."""
from __future__ import annotations

import argparse
from typing import Callable, Sequence


def run(register: Callable[[argparse._SubParsersAction], None], argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` with the subcommands ``register`` adds and run the chosen one."""
    parser = argparse.ArgumentParser(prog="tire-terrain")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))
