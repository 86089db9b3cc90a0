"""``weave-sim compare``: two sweeps (simulated CSV, measured CSV, Klems XML) fitted and cross-validated."""

from __future__ import annotations

import argparse


EPILOG = """examples:
  weave-sim compare plain.csv measured_plain.csv -o cmp/plain
  weave-sim compare plain.csv mecho.xml -o cmp/mecho --model two-lobe --incidence-max 50

writes into DIR: A.params.json, B.params.json, comparison.json, comparison.md,
profiles.png (Fig. 6/7 style), polar.png (Fig. 10 style), residuals.png (heat maps)"""


def register(subparsers) -> None:
    from fit.models import MODEL_NAMES

    p = subparsers.add_parser("compare", help="two sweeps side by side: fit both, score each fit on the other",
                              description="Fit a model to each of two sweeps (sweep CSV, simulated or measured, "
                                          "or LBNL Klems BSDF XML), evaluate each fit on the other's data "
                                          "(cross-validation), and write both parameter sets with "
                                          "uncertainties, residual metrics per light elevation and figures.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("a", metavar="A", help="first sweep: SWEEP.csv or BSDF.xml")
    p.add_argument("b", metavar="B", help="second sweep: SWEEP.csv or BSDF.xml")
    p.add_argument("-o", "--output", default="compare", metavar="DIR", help="output folder (default ./compare)")
    p.add_argument("--model", default="two-lobe", choices=(*MODEL_NAMES, "auto"),
                   help="model fitted to both (default two-lobe; auto lets each pick)")
    p.add_argument("--side", default="T", choices=("T", "R"), help="transmission (T, default) or reflection (R)")
    p.add_argument("--incidence-max", type=float, default=None, metavar="DEG",
                   help="Klems inputs: keep incident patches up to DEG from the normal (default all)")
    p.add_argument("--klems-averaging", default="patch", choices=("patch", "centre"),
                   help="fit Klems values as patch averages (default) or at patch centres")
    p.add_argument("--preset", default="ogm3", help="common layout for tables and figures (default ogm3)")
    p.add_argument("--starts", type=int, default=12, help="multi-start points per fit (default 12)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start sequence (default 0)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fit.compare import compare, write_comparison
    from weave.atomic import check_writable
    from weave_sim.cli.checks import check_fit_options

    check_fit_options(args)
    check_writable(args.output, folder=True, section="-o")
    comparison = compare(args.a, args.b, model=args.model, side=args.side, incidence_max_deg=args.incidence_max,
                         klems_averaging=args.klems_averaging, preset=args.preset, starts=args.starts,
                         seed=args.seed)
    written = write_comparison(comparison, args.output)
    for d in (comparison.a, comparison.b):
        m = d.fit.metrics
        print(f"{d.name}: {d.fit.name}, log10 RMS {m['log10_rms']:.4f} ({m['points']} points)")
    for key, m in comparison.cross.items():
        print(f"fit {key}: log10 RMS {m['log10_rms']:.4f} ({m['points']} points)")
    print(f"{len(written)} files -> {args.output}")
    return 0
