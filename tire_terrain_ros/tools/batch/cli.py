"""The ``diagnose-batch`` subcommand of ``tire-terrain``: a campaign of datasets or bags, one diagnosis each.

    tire-terrain diagnose-batch DIR|GLOB --report DIR [--config FILE] [--measured-topic T]
                                [--frame load|sinkage] [--group-column COL] [--sinkage-zero ...]
                                [--candidates A,B] [--seed N] [--workers N | --scheduler ADDRESS]
                                [--progress] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from .options import add_batch_options, engine_from_args, progress_from_args

DESCRIPTION = """\
Diagnose every dataset of a test campaign: DIR (its .csv and .mcap files and bag folders)
or a quoted GLOB. Each one is diagnosed as by 'tire-terrain diagnose' (same options) in a
task of a local Dask cluster (--workers, default the core count) or of an existing one
(--scheduler), and gets its report in REPORT/<name>/. The base tyre: --config, else
<name>.yaml beside the dataset, else params.yaml in the bag folder. REPORT/campaign.md and
campaign.json say which effects are named in which runs and what they do per component,
which residual structures recur and where; a dataset that fails is a failed row with its
error. Exit 0 when every dataset was diagnosed, 1 when some failed, 2 on a usage error."""


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``diagnose-batch`` to an argparse subparsers object."""
    p = subparsers.add_parser("diagnose-batch", help="diagnose a campaign of datasets or bags, one report each",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("datasets", metavar="DIR|GLOB", help="folder of datasets or a quoted glob")
    p.add_argument("--report", required=True, metavar="DIR", help="campaign.md/.json here, one folder per run")
    p.add_argument("--config", metavar="FILE", dest="base_config", help="base tyre of every run (see above)")
    p.add_argument("--measured-topic", metavar="T", help="measured WrenchStamped topic of the bags")
    p.add_argument("--frame", choices=["load", "sinkage"], help="imposed quantity (default from each dataset)")
    p.add_argument("--group-column", metavar="COL", help="column whose values are the held-out units")
    p.add_argument("--sinkage-zero", choices=["measured", "global", "unit"], default="global",
                   help="sinkage zero: as measured, one unknown constant (default), or one per held-out unit")
    p.add_argument("--candidates", metavar="A,B", help="candidates to test (default: all applicable)")
    p.add_argument("--seed", type=int, default=0, help="seed of every run's starts, folds and bootstrap")
    p.add_argument("--json", action="store_true", help="print campaign.json instead of the text")
    add_batch_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``diagnose-batch``; 0 all diagnosed, 1 some failed, 2 usage error."""
    from .campaign import CampaignError, campaign_summary, config_for, diagnose_dataset, find_datasets, \
        format_campaign, run_names
    from .cluster import BatchError
    from .run import Unit, run_units

    try:
        datasets = find_datasets(args.datasets)
        configs = [config_for(d, args.base_config) for d in datasets]
        engine = engine_from_args(args)
    except (CampaignError, BatchError) as exc:
        print(f"tire-terrain diagnose-batch: error: {exc}", file=sys.stderr)
        return 2
    report = Path(args.report)
    report.mkdir(parents=True, exist_ok=True)
    names = run_names(datasets)
    cands = [c.strip() for c in args.candidates.split(",") if c.strip()] if args.candidates else None
    options = {"measured_topic": args.measured_topic, "frame": args.frame, "group_column": args.group_column,
               "sinkage_zero": args.sinkage_zero, "candidates": cands, "seed": args.seed}
    units = [Unit(n, diagnose_dataset, (str(d), str(c), str(report / n), options))
             for n, d, c in zip(names, datasets, configs)]
    try:
        batch = run_units(units, engine, "diagnose-batch", progress_from_args(args))
    except BatchError as exc:
        print(f"tire-terrain diagnose-batch: error: {exc}", file=sys.stderr)
        return 2
    answers = [o.value if o.ok else None for o in batch.outcomes]
    errors = [o.error for o in batch.outcomes]
    summary = campaign_summary(names, answers, errors)
    summary["batch"] = batch.as_dict()
    summary["run_summaries"] = {n: a for n, a in zip(names, answers) if a is not None}
    text = format_campaign(summary, list(zip(names, answers, errors))) + "\n```\n" + batch.format() + "\n```\n"
    (report / "campaign.json").write_text(json.dumps(summary, indent=1, default=float))
    (report / "campaign.md").write_text(text)
    if args.json:
        print(json.dumps(summary, indent=1, default=float))
    else:
        sys.stdout.write(text)
        print(f"wrote {report / 'campaign.md'}, {report / 'campaign.json'} and {len(datasets)} run folder(s)")
    return 1 if batch.failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry: ``python -m tire_terrain_ros.tools.batch.cli diagnose-batch ...``."""
    from ..standalone import run as run_standalone

    return run_standalone(register, argv)


if __name__ == "__main__":
    sys.exit(main())
