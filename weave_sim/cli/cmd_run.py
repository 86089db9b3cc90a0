"""``weave-sim run``: the whole pipeline on one draft, with sensible defaults.

Stages, each the same code as its own subcommand (so they cannot drift apart):

1. ``info --json``         -> ``DIR/info.json`` (its optics and defaults printed: what the draft
   left unsaid and weave-sim assumed, :mod:`weave.defaults`; the simulate stage warns where
   such a default drives the answer)
2. ``drawdown``            -> ``DIR/drawdown.png``
3. ``geometry``            -> ``DIR/tile.ply`` and ``DIR/tile.png``
4. ``simulate``            -> ``DIR/sweep.csv`` (+ ``.json``, ``.exr``) and ``DIR/sweep.png``
5. ``fit --model auto``    -> ``DIR/params.json`` and ``DIR/fit.png`` (transmission); with ``--side R``
   or ``both`` also ``DIR/params.R.json`` and ``DIR/fit.R.png`` (reflection)
6. ``export --format md``  -> ``DIR/params.md``
7. ``export --format klems`` -> ``DIR/klems.xml``: the LBNL BSDF file for WINDOW/pywincalc, Radiance
   and EnergyPlus (with ``--side both`` all four blocks; with ``T`` transmission only; none for ``R``)

The stages run in one process and build the draft's tile and tracer scene once
(:func:`weave.last_build.reusing`). Every file is written whole or not at all; a failing
stage stops the run with its own message and exit status, leaving the earlier stages' files in place;
a draft that cannot be read, or whose ``[PRIVATE WEAVE-SIM]`` section is bad, stops it before the
output folder is made.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import time
from pathlib import Path

from weave.atomic import check_writable, write_text
from weave.errors import InputError
from weave.last_build import reusing

EPILOG = """examples:
  weave-sim run wif_samples/plain.wif -o out/plain
  weave-sim run wif_samples/twill_2x2.wif -o out/twill --rel-error 0.05 --seed 2
  weave-sim run wif_samples/plain.wif -o out/plain --side both    # klems.xml with T and R, front and back
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="the whole pipeline: draft -> tile -> sweep -> fitted model",
                              description=__doc__.splitlines()[0], epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("fabric", metavar="FABRIC.wif", help="the weaving draft")
    p.add_argument("-o", "--output", metavar="DIR", help="output folder (default out/<draft name>)")
    p.add_argument("--rel-error", type=float, default=0.03, metavar="E",
                   help="median relative standard error the sweep stops at (default 0.03)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--variant", help="Mitsuba variant (default $WEAVE_SIM_VARIANT or llvm_ad_mono)")
    p.add_argument("--model", default="auto", help="macroscopic model to fit (default auto)")
    p.add_argument("--side", default="T", choices=("T", "R", "both"),
                   help="simulate and fit transmission (T, default), reflection (R) or both; both gives a "
                        "complete Klems file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def stage_arguments(fabric: Path, out: Path, args) -> list:
    """The subcommand lines of the pipeline, in order: list of (name, argv)."""
    side = getattr(args, "side", "T")
    simulate = ["simulate", str(fabric), "-o", str(out / "sweep.csv"), "--rel-error", str(args.rel_error),
                "--seed", str(args.seed), "--plot", str(out / "sweep.png"), "--side", side]
    if args.variant:
        simulate += ["--variant", args.variant]
    if args.no_progress:
        simulate.append("--no-progress")
    fits, params = [], []
    from fit.selection import MACHINE_WORKERS

    workers = ["--workers", str(MACHINE_WORKERS)]
    if side in ("T", "both"):
        fits.append(("fit", ["fit", str(out / "sweep.csv"), "-o", str(out / "params.json"), "--model", args.model,
                             "--plot", str(out / "fit.png"), *workers]))
        params.append(str(out / "params.json"))
    if side in ("R", "both"):
        model = args.model if args.model in ("auto", "reflect-lobe") else "auto"  # a T model cannot fit R
        fits.append(("fit R", ["fit", str(out / "sweep.csv"), "-o", str(out / "params.R.json"), "--side", "R",
                               "--model", model, "--plot", str(out / "fit.R.png"), *workers]))
        params.append(str(out / "params.R.json"))
    stages = [
        ("drawdown", ["drawdown", str(fabric), "-o", str(out / "drawdown.png")]),
        ("geometry", ["geometry", str(fabric), "-o", str(out / "tile.ply"), "--preview", str(out / "tile.png")]),
        ("simulate", simulate),
        *fits,
        ("export", ["export", *params, "--format", "md", "-o", str(out / "params.md")]),
    ]
    if side in ("T", "both"):  # a Klems file needs the transmission fit
        stages.append(("klems", ["export", *params, "--format", "klems", "-o", str(out / "klems.xml"),
                                 "--fabric", str(fabric)]))
    return stages


def run(args) -> int:
    from weave_sim.cli.cmd_info import optics_lines
    from weave_sim.cli.main import build_parser

    fabric = Path(args.fabric)
    if not fabric.is_file():
        raise InputError("no such WIF file", file=str(fabric))
    if not 0 < args.rel_error < 1:
        raise InputError(f"--rel-error must lie in (0, 1), not {args.rel_error}", section="--rel-error")
    out = Path(args.output) if args.output else Path("out") / fabric.stem
    check_writable(out, folder=True, section="-o")

    parser = build_parser()
    info = parser.parse_args(["info", str(fabric), "--json"])
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        status = info.func(info)  # reads the draft: a malformed one stops here, before the folder exists
    if status:
        return status
    doc = json.loads(buffer.getvalue())
    problem = doc["defaults"].get("settings_error")  # info only notes it; every later stage would stop on it
    if problem:
        raise InputError(problem)  # so it stops here too, before the folder exists
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "info.json", buffer.getvalue())
    stages = stage_arguments(fabric, out, args)
    total = len(stages) + 1
    print(f"[1/{total}] info      -> {out / 'info.json'}")
    for line in optics_lines(doc):  # what the file left unsaid and was assumed
        print(f"        {line}")

    with reusing():  # the tile and scene built once, shared by geometry, simulate and the Klems export
        for number, (name, argv) in enumerate(stages, start=2):
            t0 = time.perf_counter()
            print(f"[{number}/{total}] {name:<9} weave-sim {' '.join(argv)}", flush=True)
            stage = parser.parse_args(argv)
            status = stage.func(stage)
            if status:
                return status
            print(f"          ({time.perf_counter() - t0:.1f} s)", flush=True)
    klems = ("; klems.xml: the BSDF for WINDOW/pywincalc, Radiance, EnergyPlus"
             if any(name == "klems" for name, _ in stages) else "")
    print(f"run: all outputs in {out}/ (sweep.png: the sweep; fit.png: the fitted model; params.md: the table"
          f"{klems})")
    return 0
