"""``weave-sim fit``: fit a macroscopic BSSTDF model to a sweep (CSV) or a Klems BSDF (XML)."""

from __future__ import annotations

import argparse
from pathlib import Path

from weave.errors import InputError

EPILOG = """examples:
  weave-sim fit plain.csv -o plain.params.json --model auto --plot plain.fit.png
  weave-sim fit mecho.xml -o mecho.params.json --model two-lobe-streak --side T --incidence-max 50"""


def register(subparsers) -> None:
    from fit.models import MODEL_NAMES
    from fit.optimizer import GLOBAL_ALGORITHMS, LOCAL_ALGORITHMS

    p = subparsers.add_parser("fit", help="fit a macroscopic model (two-lobe BSSTDF, ...) with nlopt",
                              description="Fit a macroscopic BSSTDF model to one side of a sweep and write "
                                          "PARAMS.json (parameters with standard errors, metrics, "
                                          "identifiability, fit record, source hash).",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", help="SWEEP.csv (sweep layout of docs/formats.md, simulated or measured) or BSDF.xml (LBNL Klems)")
    p.add_argument("-o", "--output", required=True, help="PARAMS.json to write")
    p.add_argument("--model", default="auto", choices=(*MODEL_NAMES, "auto"),
                   help="model to fit (default auto: cross-validated choice among the two-lobe family)")
    p.add_argument("--side", default="T", choices=("T", "R"), help="transmission (T, default) or reflection (R)")
    p.add_argument("--robust", nargs="?", const="soft_l1", default=None, choices=("soft_l1", "cauchy"),
                   help="robust loss (default soft_l1 when given without a value)")
    p.add_argument("--starts", type=int, default=12, help="multi-start points (default 12)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start sequence (default 0)")
    p.add_argument("--local", default="LD_LBFGS", choices=LOCAL_ALGORITHMS, help="local nlopt algorithm")
    p.add_argument("--global", dest="global_", default="multistart", choices=GLOBAL_ALGORITHMS,
                   help="global stage (default multistart: low-discrepancy starts, each polished locally)")
    p.add_argument("--incidence-max", type=float, default=None, metavar="DEG",
                   help="fit only light directions within DEG of the normal (e.g. 50 for a Klems file)")
    p.add_argument("--plot", metavar="PNG", help="also write a data-vs-fit figure")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="with --model auto: processes fitting the candidates side by side (default 1; the "
                        "result is the same; run uses one per CPU, at most 4: fit.selection.MACHINE_WORKERS)")
    p.set_defaults(func=run)


def run(args) -> int:
    import fit
    from weave.atomic import check_writable
    from weave_sim.cli.checks import check_fit_options

    check_fit_options(args)
    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}", section="--workers")
    check_writable(args.output, section="-o")
    if args.plot:
        check_writable(args.plot, section="--plot")
    result = fit.fit_sweep(args.sweep, model=args.model, side=args.side, incidence_max_deg=args.incidence_max,
                           robust=args.robust or False, seed=args.seed, starts=args.starts, local=args.local,
                           global_=args.global_, workers=args.workers)
    result.write(args.output)
    if args.plot:
        from fit.plot_fit import plot_fit
        from fit.sources import load_sweep

        data = load_sweep(args.sweep, side=args.side, incidence_max_deg=args.incidence_max)  # read again to draw
        plot_fit(data, result.predict(data), args.plot,
                 title=f"{Path(args.sweep).name}: {result.name}, log10 RMS {result.metrics['log10_rms']:.3f}")
    print("\n".join(report_lines(result, args.output)))
    return 0


def report_lines(result, output) -> list:
    """What ``fit`` prints of a fit written to ``output``: the model, its error and values, and the
    parameters the data leave weakly determined."""
    m = result.metrics
    lines = [f"{result.name}: log10 RMS {m['log10_rms']:.4f} over {m['points']} points, "
             f"{', '.join(f'{k} = {v:.4g}' for k, v in result.values.items())} -> {output}"]
    poorly = result.identifiability.get("poorly_determined_parameters")
    if poorly:
        lines.append(f"  weakly determined (only in combination with other parameters): {', '.join(poorly)} "
                     f"(see identifiability in {output})")
    return lines
