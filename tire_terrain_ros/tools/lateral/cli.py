"""Subcommands of ``tire-terrain`` for the lateral model.

    tire-terrain cornering    [--config F] --deflection D1,... [--slip S1,...] [--json]
    tire-terrain plot-lateral [--config F] [--deflection D] --out DIR
    tire-terrain fit-lateral  [--data DIR] [--base-config F] [--variants V,...] [--report DIR]
                              [--out FILE [--write V]] [--json]
"""
from __future__ import annotations

import argparse
import json


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=None, help="ROS 2 parameter file (default: the bundled tractor tyre)")
    p.add_argument("--wheel", default=None, help="wheel name in the file (default: the first)")


def _params(args: argparse.Namespace):
    from ...model.config import load_tire_params

    return load_tire_params(args.config, args.wheel)


FIT_DESCRIPTION = """\
Fit the lateral model to the CMU smooth-wheel trials at slip angles 15-90 deg, held out by
slip angle (one fold per angle), and compare with a Magic-Formula-type model fitted to the
same training folds. Each trial is evaluated at its measured load. Variants: 'spoke'
(lateral stiffness and mu), 'wedge-model' (+ side-wall soil wedge on the model's
deflection), 'wedge-sinkage' (+ the wedge on the measured sinkage)."""


def register(subparsers: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``cornering``, ``plot-lateral`` and ``fit-lateral`` to an argparse subparsers object."""
    p = subparsers.add_parser("cornering", help="cornering stiffness, aligning stiffness and trail at alpha = 0")
    _common(p)
    p.add_argument("--deflection", type=_floats, required=True, help="deflections [m], comma-separated")
    p.add_argument("--slip", type=_floats, default=[0.0], help="slip ratios along the heading (default 0)")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=_cornering)
    p = subparsers.add_parser("plot-lateral", help="PNG maps of F_y, M_z over slip angle and combined slip")
    _common(p)
    p.add_argument("--deflection", type=float, default=None, help="deflection [m] (default 5 %% of R)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_plot_lateral)
    p = subparsers.add_parser("fit-lateral", help="fit side force to the CMU yawed trials, vs a Magic-Formula type",
                              description=FIT_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default=None, help="CMU data folder (default: $TIRE_TERRAIN_CMU_DATA or ../shared)")
    p.add_argument("--base-config", default=None, help="params file of the base model (default config/rover_sand.yaml)")
    p.add_argument("--variants", default="spoke,wedge-model,wedge-sinkage", help="spoke-model variants to fit")
    p.add_argument("--n-points", type=int, default=61, help="contact-arc grid during the fit (default 61)")
    p.add_argument("--starts", type=int, default=1, help="multi-start count per fit (default 1)")
    p.add_argument("--report", default=None, help="write report.txt, summary.json and PNG plots here")
    p.add_argument("--out", default=None, help="write the base params file with the fitted lateral values")
    p.add_argument("--write", default="wedge-model", help="variant whose all-trial fit --out writes")
    p.add_argument("--json", action="store_true", help="print the JSON summary instead of the text report")
    p.set_defaults(func=_fit_lateral)


def _cornering(args: argparse.Namespace) -> int:
    from ..analysis import format_rows
    from .analysis import cornering_stiffness

    rows = cornering_stiffness(_params(args), args.deflection, args.slip)
    print(json.dumps(rows, indent=2) if args.json else format_rows(rows))
    return 0


def _plot_lateral(args: argparse.Namespace) -> int:
    from .plots import lateral_maps

    for path in lateral_maps(_params(args), args.out, args.deflection):
        print(path)
    return 0


def _fit_lateral(args: argparse.Namespace) -> int:
    from ...model.config import bundled_config, load_tire_params
    from .cmu import load_yawed_trials
    from .fit import VARIANTS, compare
    from .report import format_text, summary_dict, write_params_file, write_report

    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown or not variants:
        raise ValueError(f"--variants {args.variants!r}: use some of {', '.join(VARIANTS)}")
    if args.out and args.write not in variants:
        raise ValueError(f"--write {args.write!r} is not among the fitted --variants {args.variants!r}")
    if args.n_points < 11 or args.starts < 1:
        raise ValueError(f"--n-points must be >= 11 and --starts >= 1 (got {args.n_points}, {args.starts})")
    base_config = args.base_config or str(bundled_config("rover_sand.yaml"))
    cmp = compare(load_yawed_trials(args.data), load_tire_params(base_config), variants, args.n_points, args.starts)
    print(json.dumps(summary_dict(cmp), indent=2, default=float) if args.json else format_text(cmp))
    if args.report:
        for path in write_report(cmp, args.report):
            if not args.json:
                print(path)
    if args.out:
        write_params_file(cmp.full_fits[args.write], cmp, args.out, base_config)
    return 0
