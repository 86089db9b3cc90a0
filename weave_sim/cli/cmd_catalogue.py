"""``weave-sim catalogue``: many fabrics through the whole pipeline into a static site (:mod:`weave_sim.catalogue`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from weave.errors import InputError

EPILOG = """examples:
  weave-sim catalogue wif_samples/*.wif -o site/                     # a LocalCluster, one worker per CPU (<= 4)
  weave-sim catalogue --from drafts.txt -o site/ --workers 2 --frames 24
  weave-sim catalogue --from drafts.txt -o /shared/site --scheduler tcp://scheduler:8786
  weave-sim catalogue wif_samples/sampler_twill_plain.wif -o site/ --region all   # + the cloth textured by region

A rerun (or a run after an interruption) takes every finished stage from SITE/.store and traces
nothing again. Exit status 0 when every fabric is complete, 2 when the failures are bad input
(a malformed draft, a sweep over its budget), 1 otherwise; the index page shows each failure.
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("catalogue", help="a curtain catalogue of many fabrics: a static site, built on Dask",
                              description="For each draft: info, drawdown, tile, sweep, auto fit, parameter table, "
                                          "Klems XML, Mitsuba fragment and the curtain still and animation; then "
                                          "SITE/index.html (a card per fabric, sorting and filtering) and a page per "
                                          "fabric. Static files only: it works from file:// and any web server.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("fabrics", nargs="*", metavar="FABRIC.wif", help="the drafts")
    p.add_argument("--from", dest="from_list", metavar="LIST.txt",
                   help="a file naming drafts, one per line (# comments; relative to the list's folder)")
    p.add_argument("-o", "--output", required=True, metavar="SITE", help="the site folder (created)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (tcp://host:8786); its workers must see the drafts and SITE. "
                        "Default: a LocalCluster on this machine")
    p.add_argument("--workers", type=int, help="worker processes of the LocalCluster (default: CPUs, at most 4)")
    p.add_argument("--rel-error", type=float, default=0.03, metavar="E",
                   help="median relative standard error of each sweep (default 0.03)")
    p.add_argument("--model", default="auto", help="macroscopic model to fit (default auto: chosen by "
                                                   "cross-validation)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sweeps and renders (default 0)")
    p.add_argument("--frames", type=int, default=12, help="frames of each curtain animation (default 12)")
    p.add_argument("--fps", type=float, default=12.0, help="frames per second (default 12)")
    p.add_argument("--region", metavar="NAME",
                   help="each draft's weave region NAME (A, B, ... as weave-sim info lists them), or each of its "
                        "regions (all), on its own repeat: an entry per region")
    p.add_argument("--resolution", default="320x240", metavar="WxH", help="curtain render size (default 320x240)")
    p.add_argument("--spp", type=int, default=16, help="samples per pixel of the renders (default 16)")
    p.add_argument("--variant", help="Mitsuba variant of the sweeps (default $WEAVE_SIM_VARIANT, else each draft's: "
                                     "llvm_ad_rgb for more than one thread colour, else llvm_ad_mono)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def fabric_list(args) -> list:
    """The drafts named on the command line and in ``--from``, in order."""
    paths = [Path(p) for p in args.fabrics]
    if args.from_list:
        listing = Path(args.from_list)
        try:
            lines = listing.read_text().splitlines()
        except OSError as exc:
            raise InputError(f"cannot read the list of drafts ({exc.strerror or exc})", file=str(listing)) from None
        for line in lines:
            name = line.split("#", 1)[0].strip()
            if name:
                path = Path(name)
                paths.append(path if path.is_absolute() else listing.parent / path)
    if not paths:
        raise InputError("no drafts given: name FABRIC.wif files or --from LIST.txt", section="FABRIC.wif")
    return paths


def run(args) -> int:
    from weave_sim.catalogue import Settings, build_catalogue
    from weave_sim.catalogue.engine import check_workers
    from weave.atomic import check_writable
    from weave_sim.cli.checks import parse_resolution

    fabrics = fabric_list(args)
    settings = Settings(rel_error=args.rel_error, seed=args.seed, model=args.model, variant=args.variant,
                        resolution=parse_resolution(args.resolution), spp=args.spp, frames=args.frames, fps=args.fps,
                        region=args.region)
    settings.check()  # the options before -o is probed, as every command checks them
    check_workers(args.workers)
    check_writable(args.output, folder=True, section="-o")
    for path in fabrics:  # each draft's variant, said before the sweeps (a draft that cannot be read fails later)
        try:
            note = settings.resolved().for_fabric(path)[1]
        except InputError:
            continue
        if note:
            print(f"{path.name}: {note}")
    result = build_catalogue(fabrics, args.output, settings=settings, scheduler=args.scheduler,
                             workers=args.workers, progress=not args.no_progress)
    for entry in result.failed:
        failure = entry.failure
        print(f"weave-sim: error: {entry.path}: {failure['stage']} stage: {failure['error']}", file=sys.stderr)
    for group in result.region_curtains:  # --region all: each draft of several regions, its regions' fits at once
        names = ", ".join(r.name for r in group.regions)
        print(f"catalogue: {group.path.name}: the curtain textured by region ({names}) on each region's page as "
              "cloth.png" if group.result.get("ok") else
              f"catalogue: {group.path.name}: no curtain textured by region: {group.result.get('error')}")
    complete = len(result.fabrics) - len(result.failed)
    print(f"catalogue: {complete} of {len(result.fabrics)} fabrics complete -> {Path(args.output) / 'index.html'} "
          f"({len(result.computed)} stages computed, {len(result.cached)} from the store, {result.seconds:.0f} s)")
    return result.exit_status()
