"""The ``replay`` subcommand of ``tire-terrain``.

:func:`register` adds it to the main command's subparsers; ``python -m
tire_terrain_ros.tools.replay.cli`` runs it on its own. The ROS modules load only when
the command runs, so the other subcommands work without ROS installed.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from ..batch.options import add_batch_options, engine_from_args, progress_from_args
from ..standalone import run


def _replay(args: argparse.Namespace) -> int:
    """The ``replay`` command; exit 0 = reproduced (or published), 1 = differences, 2 = error."""
    from ...bag import ReaderError, RecordingError
    from .live import replay_live
    from .offline import replay_offline
    from .routes import ReplayError

    if args.live and args.out:
        print("tire-terrain replay: --out is for the offline replay; --live only publishes", file=sys.stderr)
        return 2
    from ..batch.replays import is_folder_of_bags

    if is_folder_of_bags(args.bag):
        if args.live:
            print("tire-terrain replay: --live takes one bag, not a folder", file=sys.stderr)
            return 2
        return _replay_folder(args)
    try:
        if args.live:
            print(replay_live(args.bag, args.replay_config, rate=args.rate).format(args.rate))
            return 0
        result = replay_offline(args.bag, args.replay_config, args.out, overwrite=args.overwrite)
    except (ReaderError, ReplayError, RecordingError) as exc:
        print(f"tire-terrain replay: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result.as_dict(), indent=2) if args.json else result.format())
    return 1 if result.max_rel > args.tolerance else 0


def _replay_folder(args: argparse.Namespace) -> int:
    """Offline replay of every bag of a folder or glob as batch tasks; exit 0 = all reproduced."""
    from pathlib import Path

    from ..batch import BatchError, Unit, run_units
    from ..batch.replays import find_bags, format_replays, replay_bag

    try:
        engine = engine_from_args(args)
    except BatchError as exc:
        print(f"tire-terrain replay: {exc}", file=sys.stderr)
        return 2
    bags = find_bags(args.bag)
    if not bags:
        print(f"tire-terrain replay: no bag in {args.bag!r}", file=sys.stderr)
        return 2
    names = [b.stem if b.suffix.lower() == ".mcap" else b.name for b in bags]
    outs = [Path(args.out) / f"{n}_replay" if args.out else b.with_name(f"{n}_replay") for n, b in zip(names, bags)]
    units = [Unit(n, replay_bag, (str(b), args.replay_config, str(o), args.overwrite))
             for n, b, o in zip(names, bags, outs)]
    try:
        batch = run_units(units, engine, "replay", progress_from_args(args))
    except BatchError as exc:
        print(f"tire-terrain replay: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"bags": [{"bag": n, "ok": o.ok, "error": o.error, "replay": o.value}
                                   for n, o in zip(names, batch.outcomes)], "batch": batch.as_dict()}, indent=2))
    else:
        print(format_replays(names, batch, args.tolerance))
        print(batch.format())
    bad = [o for o in batch.outcomes if not o.ok or o.value["max_rel"] > args.tolerance]
    return 1 if bad else 0


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``replay`` to the subparsers of the ``tire-terrain`` command."""
    p = subparsers.add_parser("replay", help="re-run a recorded bag's inputs through the model (offline, compared "
                                             "with the recorded outputs) or publish them to a node (--live)")
    p.add_argument("bag", help="bag folder (or .mcap file) recorded by the node; or a folder of bags (or a "
                               "quoted glob), replayed offline one bag per task")
    p.add_argument("--out", default=None, help="new bag: inputs + recomputed outputs (default <bag>_replay); "
                                               "for a folder of bags, the folder of the <name>_replay bags")
    p.add_argument("--config", dest="replay_config", default=None, metavar="FILE",
                   help="the node's parameter file (default: params.yaml in the bag folder, else the bundled one)")
    p.add_argument("--live", action="store_true",
                   help="publish the inputs and /clock over DDS to a running node (use_sim_time)")
    p.add_argument("--rate", type=float, default=1.0, help="live: playback speed factor (default 1)")
    p.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    p.add_argument("--tolerance", type=float, default=1e-9,
                   help="offline: exit 1 if a field's relative difference exceeds this (default 1e-9)")
    p.add_argument("--json", action="store_true", help="offline: the report as JSON")
    add_batch_options(p)
    p.set_defaults(func=_replay)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry, without the main dispatcher."""
    return run(register, argv)


if __name__ == "__main__":
    sys.exit(main())
