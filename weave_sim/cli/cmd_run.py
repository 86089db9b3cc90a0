"""``weave-sim run``: the whole pipeline on one draft, with sensible defaults.

The stages of :func:`weave_sim.pipeline.run_pipeline`, in order (each prints the subcommand that
does the same on its own):

1. ``info``      -> ``DIR/info.json`` (its optics and defaults printed: what the draft
   left unsaid and weave-sim assumed, :mod:`weave.defaults`; the simulate stage warns where
   such a default drives the answer)
2. ``drawdown``  -> ``DIR/drawdown.png``
3. ``geometry``  -> ``DIR/tile.ply`` and ``DIR/tile.png``
4. ``simulate``  -> ``DIR/sweep.csv`` (+ ``.json``, ``.exr``) and ``DIR/sweep.png``
5. ``fit``       -> ``DIR/params.json`` and ``DIR/fit.png`` (transmission, ``--model auto``); with ``--side R``
   or ``both`` also ``DIR/params.R.json`` and ``DIR/fit.R.png`` (reflection)
6. ``export``    -> ``DIR/params.md``
7. ``klems``     -> ``DIR/klems.xml``: the LBNL BSDF file for WINDOW/pywincalc, Radiance
   and EnergyPlus (with ``--side both`` all four blocks; with ``T`` transmission only; none for ``R``)

The stages run in one process and build the draft's tile and tracer scene once
(:func:`weave.last_build.reusing`). Every file is written whole or not at all; a failing
stage stops the run with its own message and exit status, leaving the earlier stages' files in place;
a draft that cannot be read, whose ``[PRIVATE WEAVE-SIM]`` section is bad, or whose tile cannot fit
``--max-memory-gb`` (estimated in a fraction of a second, :func:`sim.budget.check_draft`) stops it before the
output folder is made.

A draft of several weaves (a sampler; ``weave-sim info`` lists its regions) runs region by region with
``--region NAME`` or ``--region all``: each region's repeat alone (:func:`weave.regions.region_draft`) as
``DIR/regions/NAME/region.wif``, with the files above beside it, and ``DIR/regions.json`` giving each
region's share of the cloth. With ``--region all`` (and a transmission fit), a draft of several regions ends
with the curtain textured by region, each region's fit where the draft has it
(:func:`weave_sim.render.stage.regions_render_stage`, a still of :data:`REGION_CURTAIN`): ``DIR/curtain.png``
(+ ``.exr``, ``.noisy.exr``), and with ``--side both`` ``DIR/evening.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: The curtain textured by region of ``--region all``: (width, height) and samples per pixel (the catalogue's).
REGION_CURTAIN = {"resolution": (320, 240), "spp": 16}

EPILOG = """examples:
  weave-sim run wif_samples/plain.wif -o out/plain
  weave-sim run wif_samples/twill_2x2.wif -o out/twill --rel-error 0.05 --seed 2
  weave-sim run wif_samples/plain.wif -o out/plain --side both    # klems.xml with T and R, front and back
  weave-sim run wif_samples/sampler_twill_plain.wif -o out/sampler --region all   # each weave on its own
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
    p.add_argument("--variant", help="Mitsuba variant (default $WEAVE_SIM_VARIANT, else llvm_ad_rgb for a draft "
                                     "of more than one thread colour, else llvm_ad_mono)")
    p.add_argument("--model", default="auto", help="macroscopic model to fit (default auto)")
    p.add_argument("--side", default="T", choices=("T", "R", "both"),
                   help="simulate and fit transmission (T, default), reflection (R) or both; both gives a "
                        "complete Klems file")
    p.add_argument("--max-memory-gb", type=float, default=4.0, metavar="GB",
                   help="memory budget of the tile and scene (default 4): a draft that cannot fit is refused "
                        "before any file is written")
    p.add_argument("--region", metavar="NAME",
                   help="run one weave region of the draft (A, B, ... as weave-sim info lists them) on its own "
                        "repeat, or each of them (all), into DIR/regions/NAME/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from weave_sim.pipeline import PipelineSettings, StageInterrupted, run_pipeline

    settings = PipelineSettings(rel_error=args.rel_error, seed=args.seed, side=args.side, model=args.model,
                                variant=args.variant, progress=not args.no_progress,
                                max_memory_gb=args.max_memory_gb, region=args.region)
    fabric = Path(args.fabric)
    if not fabric.is_file():
        from weave.errors import InputError

        raise InputError("no such WIF file", file=str(fabric))
    settings, note = settings.for_draft(fabric)  # the variant the draft runs in, shown in the stage lines
    if note:
        print(note)
    out = Path(args.output) if args.output else Path("out") / fabric.stem
    lines = _Lines(fabric, out, settings)
    try:
        done = run_pipeline(fabric, out, settings=settings, before=lines.before, after=lines.after,
                            region_start=lines.region_start)
    except StageInterrupted as exc:  # the sweep so far is written: say so, exit 1
        return _sweep_report(exc.result, lines.fabric)
    if done.regions:
        for name, region in done.regions.items():
            print(f"run: region {name} ({lines.shares[name]}) -> {region.folder}/")
        print(f"run: {done.files['regions']}: the regions' shares of the cloth and their folders")
        if settings.region == "all" and len(done.regions) > 1 and "T" in settings.fit_sides:
            _region_curtain(done.files["regions"], out, settings)
        return 0
    klems = "; klems.xml: the BSDF for WINDOW/pywincalc, Radiance, EnergyPlus" if "klems" in done.stages else ""
    print(f"run: all outputs in {out}/ (sweep.png: the sweep; fit.png: the fitted model; params.md: the table"
          f"{klems})")
    return 0


class _Lines:
    """What ``run`` prints as the stages of :func:`weave_sim.pipeline.run_pipeline` start and end: a header
    with the subcommand that does the same, the subcommand's own lines, the stage's time."""

    def __init__(self, fabric: Path, out: Path, settings):
        self.fabric, self.out, self.settings = fabric, out, settings
        self.total = 0
        self.shares = {}

    def region_start(self, region, fabric: Path, folder: Path) -> None:
        """A region's run starts: its stages' lines name its own WIF and folder."""
        self.fabric, self.out = fabric, folder
        self.shares[region.name] = (f"{region.weave} {region.size[0]} × {region.size[1]}, "
                                    f"{region.fraction:.1%} of the cloth")
        print(f"run: region {region.name}: {self.shares[region.name]}, on its own repeat ({fabric})", flush=True)

    def before(self, stage, number: int, total: int) -> None:
        self.total = total
        if stage.name != "info":  # its line follows its document
            print(f"[{number}/{total}] {stage.name:<9} weave-sim {self.command(stage.name)}", flush=True)

    def after(self, stage, result, seconds: float) -> None:
        from weave_sim.cli import cmd_export, cmd_fit, cmd_geometry
        from weave_sim.cli.cmd_info import optics_lines

        if stage.name == "info":
            print(f"[1/{self.total}] info      -> {result.files['json']}")
            for line in optics_lines(result.value):  # what the file left unsaid and was assumed
                print(f"        {line}")
            return
        if stage.name == "geometry":
            print("\n".join(cmd_geometry.report_lines(*result.value)))
        elif stage.name == "simulate":
            _sweep_report(result, self.fabric)
        elif stage.name.startswith("fit"):
            print("\n".join(cmd_fit.report_lines(result.value, result.files["params"])))
        elif stage.name == "export":
            print(f"{len(result.value)} rows (md) -> {result.files['md']}")
        elif stage.name == "klems":
            cmd_export.report_klems(*result.value, result.files["xml"])
        if stage.name in ("drawdown", "geometry"):
            print("\n".join(f"wrote {path}" for path in result.files.values()))
        print(f"          ({seconds:.1f} s)", flush=True)

    def command(self, name: str) -> str:
        """The subcommand line that does what stage ``name`` does (shown, so that a stage can be rerun alone)."""
        from weave_sim.pipeline import params_name

        s, fabric, out = self.settings, self.fabric, self.out
        params = " ".join(str(out / params_name(side)) for side in s.fit_sides)
        if name == "drawdown":
            return f"drawdown {fabric} -o {out / 'drawdown.png'}"
        if name == "geometry":
            return f"geometry {fabric} -o {out / 'tile.ply'} --preview {out / 'tile.png'}"
        if name == "simulate":
            return (f"simulate {fabric} -o {out / 'sweep.csv'} --rel-error {s.rel_error} --seed {s.seed} "
                    f"--plot {out / 'sweep.png'} --side {s.side}" + (f" --variant {s.variant}" if s.variant else "")
                    + ("" if s.progress else " --no-progress"))
        if name.startswith("fit"):
            side = "R" if name == "fit R" else "T"
            png = out / ("fit.png" if side == "T" else "fit.R.png")
            return (f"fit {out / 'sweep.csv'} -o {out / params_name(side)}" + (" --side R" if side == "R" else "")
                    + f" --model {s.model_for(side)} --plot {png} --workers {s.fit_workers}")
        if name == "export":
            return f"export {params} --format md -o {out / 'params.md'}"
        return f"export {params} --format klems -o {out / 'klems.xml'} --fabric {fabric}"


def _region_curtain(regions_json: Path, out: Path, settings) -> None:
    """The curtain textured by region (:func:`weave_sim.render.stage.regions_render_stage`) into ``out``, with
    the line of the subcommand that does the same."""
    import time

    from weave_sim.render.render_scene import RenderOptions
    from weave_sim.render.stage import regions_render_stage

    (width, height), spp = REGION_CURTAIN["resolution"], REGION_CURTAIN["spp"]
    print(f"[render] weave-sim render {regions_json} -o {out / 'curtain.png'} --resolution {width}x{height} "
          f"--spp {spp} --seed {settings.seed}: the curtain textured by region, each region's fit where the draft "
          "has it", flush=True)
    t0 = time.perf_counter()
    options = RenderOptions(resolution=(width, height), spp=spp, seed=settings.seed)
    done = regions_render_stage(regions_json, out, options)
    print("\n".join(f"wrote {out / name}" for name in done.summary["files"]))
    print(f"          ({time.perf_counter() - t0:.1f} s)", flush=True)


def _sweep_report(result, fabric: Path) -> int:
    """The simulate stage's lines (``weave-sim simulate``'s); 1 after Ctrl-C, else 0."""
    from weave_sim.cli.cmd_simulate import report

    sweep = result.value
    return report(sweep, result.files, result.seconds["writing"], fabric.name, sweep.meta["budget"]["max_seconds"])
