"""The ``fit`` subcommand of ``tire-terrain``.

    tire-terrain fit DATA --variant VARIANT [--free NAME,NAME,...] [--holdout SPEC]
                     [--kfold K] [--fold-by auto|slip|group|row] [--frame auto|load|sinkage]
                     [--group-column COL] [--starts N] [--base-config FILE] --out fitted.yaml
                     [--report DIR] [--json] [--workers N | --scheduler ADDRESS] [--progress]
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from ...model import VARIANTS, ParameterError
from ...model.config import ConfigError, read_params_file, tire_values, wheel_names
from ..data.errors import DataError
from ..batch import BatchError
from ..batch.options import add_batch_options, engine_from_args, progress_from_args
from .output import write_params_file
from .problem import FitError
from .report import format_text, summary_dict, write_report
from .solve import fit

DESCRIPTION = """\
Fit the spoke model to measured data in one of the thesis' variants and write a ROS 2
parameter file. DATA: 'cmu' (CMU smooth wheel, steady trials at slip angle 0, sinkage
offset per test day), 'cmu:trial' (offset per trial), 'cmu-pressing' (its pressing
tests), 'brixius:bias' / 'brixius:radial' (Brixius curves at Bn 20, 30, 45, 60; or
'brixius:bias:20,40'), a CSV, or several joined with '+'. A CSV with slip_ratio or
tractive_force_N is a steady table in the CMU columns (slip_ratio, load_N,
tractive_force_N, sinkage_m or sinkage_mm; all required) fitted as steady rolling in the
load frame (load imposed, sinkage and tractive force predicted) or the sinkage frame
(sinkage imposed, load and tractive force predicted), chosen from how the data vary
unless --frame says; any other CSV is a load-deflection curve (deflection and load).
Validation: --holdout fits on the other rows and predicts these; otherwise --kfold
folds (default 3 over slip levels; 0 for none) estimate the prediction error."""

HOLDOUT_HELP = ("rows to hold out: 'slip:-0.5,0.5' (within 0.01), 'slip:0.3..0.4', 'group:2020-12-07', "
                "'bn:30', 'deflection:0.01..0.02'; join criteria with ';'")


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> argparse.ArgumentParser:
    """Add the ``fit`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("fit", help="fit the model to measured data (system identification)",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", metavar="DATA", help="data specification (see above)")
    p.add_argument("--variant", required=True, choices=list(VARIANTS), help="which side is rigid")
    p.add_argument("--free", metavar="NAME,...", help="model parameters to fit (default: all of the variant)")
    p.add_argument("--holdout", metavar="SPEC", help=HOLDOUT_HELP)
    p.add_argument("--kfold", type=int, metavar="K", help="cross-validation folds without --holdout (default 3)")
    p.add_argument("--fold-by", default="auto", choices=["auto", "slip", "group", "row"],
                   help="what the folds split (default: slip levels)")
    p.add_argument("--frame", default="auto", choices=["auto", "load", "sinkage"],
                   help="imposed quantity of steady rows: load (predict sinkage) or sinkage (predict load)")
    p.add_argument("--group-column", metavar="COL",
                   help="column of a steady CSV holding the groups (sinkage offset per group, --fold-by group); "
                        "default test_date, else trial_num, else trial_id")
    p.add_argument("--starts", type=int, default=8, metavar="N", help="multi-start count (default 8)")
    p.add_argument("--base-config", metavar="FILE", help="params file: starting/fixed values, settings kept")
    p.add_argument("--out", required=True, metavar="FILE", help="parameter file to write")
    p.add_argument("--report", metavar="DIR", help="write report.txt, report.json and PNG plots here")
    p.add_argument("--json", action="store_true", help="print the JSON summary instead of the text report")
    p.add_argument("--n-points", type=int, default=151, help="contact-arc grid during the fit (default 151)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    add_batch_options(p, workers_help="default: none, the starts run in lockstep in this process; "
                                       "with N, every start and every fold is a task")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run a fit from parsed arguments; 0 on success, 2 on a data, usage or write error."""
    try:
        if args.starts < 1:
            raise FitError(f"--starts must be >= 1 (got {args.starts})")
        base = None
        if args.base_config:
            flat = read_params_file(args.base_config)
            base = tire_values(flat, wheel_names(flat)[0])
        engine = None if args.workers is None and args.scheduler is None else engine_from_args(args)
        result = fit(args.data, args.variant, args.free, holdout=args.holdout, kfold=args.kfold,
                     fold_by=args.fold_by, starts=args.starts, base=base, n_points=args.n_points, seed=args.seed,
                     frame=args.frame, group_column=args.group_column, engine=engine,
                     progress=progress_from_args(args))
        out = write_params_file(result, args.out, base_config=args.base_config)
        written = write_report(result, args.report) if args.report else []
    except (DataError, FitError, ConfigError, ParameterError, BatchError) as exc:
        print(f"tire-terrain fit: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"tire-terrain fit: error: cannot write {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    if args.json:
        summary = summary_dict(result)
        summary["output"] = str(out)
        summary["report_files"] = [str(p) for p in written]
        if result.batch is not None:
            summary["batch"] = result.batch.as_dict()
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        sys.stdout.write(format_text(result))
        if result.batch is not None:
            print(result.batch.format())
        print(f"wrote {out}" + "".join(f", {p}" for p in written))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry: ``python -m tire_terrain_ros.tools.fit.cli fit ...``."""
    from ..standalone import run as run_standalone

    return run_standalone(register, argv)


if __name__ == "__main__":
    sys.exit(main())
