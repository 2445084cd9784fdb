"""The ``diagnose`` and ``diagnose-suite`` subcommands of ``tire-terrain``.

    tire-terrain diagnose DATA [--config FILE] --report DIR [--frame load|sinkage] [--group-column COL]
                          [--sinkage-zero global|auto|measured|unit] [--measured-topic T] [--wheel W]
                          [--candidates a,b] [--seed N] [--json] [--progress]
    tire-terrain diagnose-suite [--seed N] [--count N] [--out DIR] [--workers N | --scheduler ADDR] [--progress]

The dispatcher registers every tool's subcommands, so the heavy modules are
imported inside :func:`run`, only for the subcommand that runs.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from ..batch.options import add_batch_options

DESCRIPTION = """\
Diagnose the gap between the spoke model and measurements. The base model (the config's
variant: its finite stiffnesses and mu) and every candidate effect are fitted on training
units (test days, repeats, trials or rows) and scored on held-out ones, per component
(tractive force, sinkage or load, torque). A candidate is named only if it improves the
held-out error beyond noise (Holm-corrected) and worsens no component beyond its interval;
what is left is tested for structure against slip, load, sinkage, speed, test day and run
order. Verdict: explained, partly explained or not explained. DATA: a steady CSV in the CMU
column names, 'cmu' (CMU smooth wheel, slip angle 0, shipped with the package), 'cmu-yawed'
(its trials at slip angles 15-75 deg: side force becomes a component, the slip angle a factor,
k_f_lat a base parameter, the side-wall wedge a candidate), or an MCAP bag with the node's
input topics and a measured geometry_msgs/WrenchStamped topic."""


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``diagnose`` and ``diagnose-suite`` to an argparse subparsers object."""
    p = subparsers.add_parser("diagnose", help="diagnose the sim-to-real gap against candidate effects",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", metavar="DATA", help="steady CSV, 'cmu', 'cmu-yawed', or an MCAP bag")
    p.add_argument("--config", metavar="FILE", dest="base_config",
                   help="ROS 2 parameter file with the base tyre (default for 'cmu' and 'cmu-yawed': the bundled "
                   "rover_sand.yaml)")
    p.add_argument("--report", required=True, metavar="DIR", help="write report.md/.html, summary.json, PNGs here")
    p.add_argument("--frame", choices=["load", "sinkage"],
                   help="imposed quantity: load (predict sinkage) or sinkage (predict load); default from the data")
    p.add_argument("--group-column", metavar="COL", help="column whose values are the held-out units "
                   "(default: test_date, else trial_num, else trial_id, else single rows)")
    p.add_argument("--sinkage-zero", choices=["global", "auto", "measured", "unit"], default="global",
                   help="sinkage zero: one unknown constant (default), as measured, or one per held-out unit (a "
                   "held-out unit's own from its sinkage level); auto: per unit when the units are test days in "
                   "the load frame and the sinkage level differs between them, else one constant")
    p.add_argument("--measured-topic", metavar="T", help="measured WrenchStamped topic of an MCAP bag")
    p.add_argument("--wheel", help="wheel of the config (default: the first)")
    p.add_argument("--candidates", metavar="A,B", help="candidates to test (default: all applicable)")
    p.add_argument("--seed", type=int, default=0, help="seed of starts, folds, bootstrap and permutations")
    p.add_argument("--json", action="store_true", help="print the JSON summary instead of the text summary")
    p.add_argument("--progress", action="store_true", help="progress bar on stderr also when it is no terminal")
    p.set_defaults(func=run, diagnose_command="diagnose")
    s = subparsers.add_parser("diagnose-suite", help="diagnose generated datasets blind and score the attribution")
    s.add_argument("--seed", type=int, default=1, help="seed of the generated suite (default 1)")
    s.add_argument("--count", type=int, default=30, help="number of datasets (default 30)")
    s.add_argument("--out", default="diagnose_suite", metavar="DIR", help="folder for data/, labels/, suite.json")
    add_batch_options(s)
    s.add_argument("--series-share", type=float, default=0.15, help="share of MCAP time-series datasets")
    s.set_defaults(func=run, diagnose_command="suite")


def run(args: argparse.Namespace) -> int:
    """Run ``diagnose`` or ``diagnose-suite``; 0 on success, 2 on a data or usage error."""
    from ...model import ParameterError
    from ...model.config import ConfigError
    from ..batch import BatchError
    from ..data.errors import DataError

    try:
        if args.diagnose_command == "suite":
            from ..blind.suite import run_suite

            if args.count < 1:
                raise ValueError(f"--count must be >= 1 (got {args.count})")
            run_suite(args.seed, args.count, args.out, args.workers, args.series_share, scheduler=args.scheduler,
                      progress=True if args.progress else None)
            return 0
        return _diagnose(args)
    except (DataError, ConfigError, ParameterError, ValueError, BatchError) as exc:
        print(f"tire-terrain {'diagnose-suite' if args.diagnose_command == 'suite' else 'diagnose'}: error: {exc}",
              file=sys.stderr)
        return 2


def _diagnose(args: argparse.Namespace) -> int:
    from ...model.config import bundled_config
    from .run import run_diagnosis
    from .summary import format_text

    config = args.base_config  # not 'config': the dispatcher fills an unset 'config' with the tractor tyre
    if config is None:
        if args.data not in ("cmu", "cmu-yawed"):
            raise ValueError("--config is required (the base tyre); only 'cmu' and 'cmu-yawed' have a bundled default")
        config = str(bundled_config("rover_sand.yaml"))
    cands = [c.strip() for c in args.candidates.split(",") if c.strip()] if args.candidates else None
    result, summary, files = run_diagnosis(args.data, config, args.report, measured_topic=args.measured_topic,
                                           wheel=args.wheel, frame=args.frame, group_column=args.group_column,
                                           sinkage_zero=args.sinkage_zero, candidates=cands, seed=args.seed,
                                           progress=True if args.progress else None)
    if args.json:
        summary["report_files"] = [str(f) for f in files]
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        sys.stdout.write(format_text(result))
        print("wrote " + ", ".join(str(f) for f in files))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry: ``python -m tire_terrain_ros.tools.diagnose.cli diagnose ...``."""
    from ..standalone import run as run_standalone

    return run_standalone(register, argv)


if __name__ == "__main__":
    sys.exit(main())
