"""``weave-sim simulate``: the virtual gonioreflectometer on a WIF draft.

Reads the draft, builds the periodic yarn tile and the tracer scene, runs the sweep of
a preset (error control or a fixed budget), writes ``SWEEP.csv`` with its sidecar
``SWEEP.json`` and image ``SWEEP.exr`` (and optionally the paper-style figure), and
prints a summary: T_b, T, R, A for a few light directions, the error reached, the time
and what took it.

Time limit and resume (``--max-seconds``, default 600 s; ``inf`` for none): once a batch time
free of compilation is known (after the 2nd batch) the time to the target is estimated; a
run estimated to need longer than the limit stops there with exit 2 and one line (the
estimate, the option that raises the limit), writing nothing. A run that passed that check
but still reaches the limit, or one stopped by Ctrl-C, writes what it has traced as a valid
sweep marked incomplete (sidecar ``complete: false``, its error stated) with
``SWEEP.resume.npz`` beside it; rerunning the same command with ``--resume`` continues it to
exactly the numbers of an uninterrupted run. Exit status: 0 for a complete sweep and for one
stopped by the time limit (a warning says so), 1 after Ctrl-C (the partial sweep written).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

from weave.atomic import check_writable
from weave.errors import InputError
from weave.turnover import FACES

EPILOG = """examples:
  weave-sim simulate wif_samples/plain.wif -o out/plain.csv --rel-error 0.02 --plot out/plain.png
  weave-sim simulate twill.wif -o twill.csv --photons 20000 --side both --seed 3
  weave-sim simulate plain.wif -o clipped.csv --dynamic-range-db 30   # emulate one exposure
  weave-sim simulate plain.wif -o s.csv --rel-error 0.005 --max-seconds 3600
  weave-sim simulate plain.wif -o s.csv --rel-error 0.005 --max-seconds 3600 --resume  # after Ctrl-C
  weave-sim simulate gingham.wif -o g.csv --variant llvm_ad_rgb   # the draft's colours: per-channel columns

Optical settings default to the WIF's [PRIVATE WEAVE-SIM] section (or 4/mm, 0.9, 0.7);
--sigma-t/--albedo/--g take one value (both yarn systems) or two (warp, weft)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("simulate", help="the virtual gonioreflectometer: a sweep from a WIF draft",
                              description=__doc__.splitlines()[0], epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("fabric", metavar="FABRIC.wif", help="the weaving draft")
    p.add_argument("-o", "--output", metavar="SWEEP.csv", required=True,
                   help="sweep CSV; SWEEP.json and SWEEP.exr are written beside it")
    p.add_argument("--preset", default="ogm3", help="built-in preset name or a preset .json (default ogm3)")
    p.add_argument("--rel-error", type=float, metavar="E",
                   help="add batches until the median relative standard error is <= E (default 0.02)")
    p.add_argument("--photons", type=int, metavar="N", help="fixed budget: N photons per light direction")
    p.add_argument("--batch-photons", type=int, metavar="N", default=None,
                   help="photons per light direction in one batch (default 16384 with shared lights, "
                        "1024 with separate ones)")
    p.add_argument("--lights", choices=("shared", "separate"), default="shared",
                   help="shared (default): each walk serves every light direction, weighted by multiple "
                        "importance sampling; separate: each light its own photons (the same sweep in "
                        "expectation, slower)")
    p.add_argument("--max-seconds", type=float, metavar="S", default=600.0,
                   help="time limit of the sweep (default 600; inf: none): a run estimated to need longer is "
                        "refused after its first batches; one that reaches it anyway writes an incomplete sweep")
    p.add_argument("--resume", action="store_true",
                   help="continue the incomplete sweep at -o (same fabric and options; the budget may change)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same numbers; default 0)")
    p.add_argument("--max-memory-gb", type=float, default=4.0, metavar="GB",
                   help="memory budget of the tile and scene (default 4): estimated before they are built; a "
                        "default mesh tolerance is coarsened to fit, a draft that cannot fit is refused")
    p.add_argument("--tolerance", type=float, metavar="MM",
                   help="largest distance between mesh and ideal yarn surface, mm (default 2%% of the thinnest "
                        "yarn, coarsened up to 4%% where the memory budget needs it)")
    p.add_argument("--variant", help="Mitsuba variant (default $WEAVE_SIM_VARIANT, else llvm_ad_rgb for a draft of "
                                     "more than one thread colour, else llvm_ad_mono); an RGB variant "
                                     "(llvm_ad_rgb, cuda_ad_rgb) traces the draft's colours, one channel each")
    p.add_argument("--side", default="T", help="T (transmission), R (reflection) or both (default T)")
    p.add_argument("--face", choices=FACES, default="front",
                   help="the face the light arrives at (default front); back traces the draft turned over, "
                        "angles in the turned-over frame (docs/formats.md)")
    for name, unit in (("sigma-t", "extinction, 1/mm"), ("albedo", "single-scattering albedo"),
                       ("g", "HG asymmetry")):
        p.add_argument(f"--{name}", type=float, nargs="+", metavar="X", help=f"{unit}: X or WARP WEFT")
    p.add_argument("--aperture-deg", type=float, default=1.0, metavar="A", help="camera aperture half-angle (1.0)")
    p.add_argument("--source-radius-deg", type=float, default=1.0, metavar="B",
                   help="light source angular radius (1.0)")
    p.add_argument("--dynamic-range-db", type=float, metavar="D",
                   help="emulate one exposure of D dB metered on the scattered peak; flags clipped points")
    p.add_argument("--plot", metavar="PNG", help="also write the paper-style figure")
    p.add_argument("--region", metavar="NAME",
                   help="simulate one weave region of the draft (A, B, ... as weave-sim info lists them) on its own "
                        "repeat, or each of them (all), into SWEEP.NAME.csv (and PNG.NAME.png)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.region is not None:
        return _run_regions(args)
    result, paths, seconds_writing = execute(args)
    return report(result, paths, seconds_writing, Path(args.fabric).name, args.max_seconds)


def _run_regions(args) -> int:
    """``simulate --region NAME|all``: each region chosen (:func:`weave.regions.select_regions`) checked against
    the memory budget first, then its repeat alone (:func:`weave.regions.region_draft`) simulated into
    ``SWEEP.NAME.csv``; a line per region gives its share of the cloth."""
    from weave.regions import region_draft, select_regions

    draft = _read(args.fabric)
    _check_output(Path(args.output), ".csv", "-o")
    chosen = [(region, region_draft(draft, region)) for region in select_regions(draft, args.region)]
    for _, alone in chosen:
        _check_budget(alone, args)
    status = 0
    for region, alone in chosen:
        one = argparse.Namespace(**{**vars(args), "region": None,
                                    "output": str(_named(Path(args.output), region.name)),
                                    "plot": str(_named(Path(args.plot), region.name)) if args.plot else None})
        print(f"region {region.name}: {region.weave} {region.size[0]} × {region.size[1]}, "
              f"{region.fraction:.1%} of the cloth, on its own repeat", flush=True)
        result, paths, seconds_writing = execute(one, draft=alone)
        status = report(result, paths, seconds_writing, f"{Path(args.fabric).name} [region {region.name}]",
                        args.max_seconds)
        if status:  # Ctrl-C: the regions after it are not started
            break
    return status


def _named(path: Path, name: str) -> Path:
    """``SWEEP.csv`` -> ``SWEEP.NAME.csv``."""
    return path.with_name(f"{path.stem}.{name}{path.suffix}")


def _read(fabric):
    """The draft at ``fabric`` (InputError where there is none)."""
    from weave.wif import read_wif

    if not Path(fabric).is_file():
        raise InputError("no such WIF file", file=str(fabric))
    return read_wif(fabric)


def _check_budget(draft, args) -> None:
    """Refuse, before any work, a draft whose tile cannot fit ``--max-memory-gb`` (:func:`sim.budget.check_draft`)."""
    from sim.budget import check_draft

    check_draft(draft, args.max_memory_gb, tolerance_mm=args.tolerance)


def report(result, paths, seconds_writing: float, fabric: str, max_seconds: float) -> int:
    """Print the :func:`summary` of a written sweep and, for an incomplete one, why (a line on stderr
    after Ctrl-C, a warning after the time limit); the exit status (1 after Ctrl-C, else 0)."""
    print(summary(result, paths, seconds_writing, fabric))
    if result.stopped == "interrupted":
        print(f"weave-sim: interrupted: {paths['csv']} holds the {result.batches} batches traced so far "
              f"(incomplete, median rel. error {result.median_rel_error:.4f}); rerun with --resume to continue",
              file=sys.stderr)
        return 1
    if not result.converged:
        goal = "the target" if result.meta["budget"]["rel_error"] is not None else "its photon budget"
        warnings.warn(f"--max-seconds {max_seconds:g} reached before {goal}: {paths['csv']} is incomplete "
                      f"(median rel. error {result.median_rel_error:.4f} after {result.batches} batches); "
                      "rerun with --resume to continue")
    return 0


def execute(args, draft=None):
    """Do the work of ``simulate`` for parsed ``args`` (on ``draft`` where given, else the draft read from
    ``args.fabric``): check the outputs, :func:`sim.simulate_draft` (which refuses a draft over the memory
    budget before it builds anything),
    :meth:`~sim.sweep.SweepResult.write` and the figure. After Ctrl-C during the batches the sweep
    so far is written (incomplete, with its resume state) and returned (``stopped="interrupted"``).

    Returns
    -------
    result : sim.sweep.SweepResult
    paths : dict of str -> Path
        The files written (``csv``, ``json``, ``exr``; ``png`` with ``--plot``).
    seconds_writing : float
    """
    from sim import simulate_draft
    from sim.instrument import Exposure, Instrument
    from sim.sweep import SweepInterrupted, SweepOptions

    # ---- every check before any work (simulate_draft checks the rest before tracing)
    output = Path(args.output)
    _check_output(output, ".csv", "-o")
    if args.plot:
        _check_output(Path(args.plot), ".png", "--plot")
    exposure = Exposure(args.dynamic_range_db) if args.dynamic_range_db is not None else None
    instrument = Instrument(aperture_deg=args.aperture_deg, source_radius_deg=args.source_radius_deg,
                            exposure=exposure)
    per_system = {field: _per_system(getattr(args, attr), option)
                  for field, attr, option in (("sigma_t_per_mm", "sigma_t", "--sigma-t"),
                                              ("albedo", "albedo", "--albedo"), ("g", "g", "--g"))}
    optics = {system: {f: v[i] for f, v in per_system.items() if v} for i, system in enumerate(("warp", "weft"))}

    max_seconds = None if args.max_seconds == float("inf") else args.max_seconds
    options = SweepOptions(side=args.side, photons=args.photons, rel_error=args.rel_error, seed=args.seed,
                           batch_photons=args.batch_photons, instrument=instrument, max_seconds=max_seconds,
                           progress=not args.no_progress, lights=args.lights, face=args.face)
    from sim.variant import variant_for_draft

    fabric = args.fabric if draft is None else draft
    try:
        variant = variant_for_draft(fabric, args.variant)  # --variant, else by the draft's colours
    except InputError:  # a draft that cannot be read: simulate_draft says so, after the options
        variant = (args.variant, None)
    if variant[1]:
        print(variant[1], flush=True)
    try:
        result = simulate_draft(fabric, options, preset=args.preset, optics=optics, variant=variant[0],
                                resume_from=output if args.resume else None, max_memory_gb=args.max_memory_gb,
                                tolerance_mm=args.tolerance)
    except SweepInterrupted as exc:
        result = exc.result
    t0 = time.perf_counter()
    paths = result.write(output)
    if args.plot:
        from sim.sweep_plot import plot_sweep

        plot_sweep(result.columns, args.plot,
                   title=f"{Path(args.fabric).name}: {result.preset.name}, {result.meta['variant']}")
        paths["png"] = Path(args.plot)
    return result, paths, time.perf_counter() - t0


def _check_output(path: Path, suffix: str, option: str) -> None:
    """Refuse an output path that cannot be written, before any work."""
    if path.suffix.lower() != suffix:
        raise InputError(f"the output must end in {suffix}", file=str(path), section=option)
    check_writable(path, section=option)  # a real probe: os.access says yes to root where writing fails


def _per_system(values, option: str):
    """One value for both yarn systems or two (warp, weft) -> (warp, weft), or None."""
    if values is None:
        return None
    if len(values) not in (1, 2):
        raise InputError(f"{option} takes one value (both systems) or two (warp weft)", section=option)
    return (values[0], values[-1])


def summary(result, paths, seconds_writing: float, fabric: str) -> str:
    """The text printed after a run: a few light directions, the error, the time and what took it."""
    lines = [f"{fabric}: {len(result)} rows ({'+'.join(result.sides)}) -> "
             + ", ".join(str(p) for p in paths.values())]
    lines.append("  light φ,θ (deg)     T_b      T        R        A")
    for i, (el, az) in enumerate(result.light_angles):
        if az == result.light_angles[0, 1]:  # one row per light elevation
            lines.append(f"  {el:5.1f},{az:6.1f}     {result.t_ballistic[i]:.4f}   {result.T[i]:.4f}   "
                         f"{result.R[i]:.4f}   {result.A[i]:.4f}")
    colour = result.meta.get("colour")
    if colour:
        first = colour["hemispherical"][0]
        lines.append(f"  colour ({', '.join(colour['channels'])}) at {first['light_elevation_deg']:g},"
                     f"{first['light_azimuth_deg']:g}: T " + " / ".join(f"{v:.4f}" for v in first["T"])
                     + ", R " + " / ".join(f"{v:.4f}" for v in first["R"]))
    target = result.meta["budget"]["rel_error"]
    goal = f" (target {target:g})" if target is not None else ""
    lines.append(f"  median rel. error {result.median_rel_error:.4f}{goal} after {result.batches} batches, "
                 f"{result.photons} photons per light direction")
    if result.truncated is not None:
        lines.append(f"  truncated weight (walks cut at the collision bound, in A): {float(max(result.truncated)):.2g}")
    if not result.converged:
        why = {"interrupted": "interrupted (Ctrl-C)"}.get(result.stopped, "stopped by --max-seconds")
        lines.append(f"  INCOMPLETE: {why} before the {'target' if target is not None else 'photon budget'}; "
                     "the error above is what was reached; --resume continues")
    resumed = result.meta.get("resumed")
    if resumed:
        lines.append(f"  resumed from {resumed['from_batches']} batches "
                     f"({resumed['seconds_all_runs']:.1f} s in all runs)")
    parts = result.time_breakdown(seconds_writing)
    total = sum(parts.values())
    lines.append(f"  time {total:.1f} s: " + ", ".join(f"{k} {v:.1f} s" for k, v in parts.items())
                 + f"; dominated by {max(parts, key=parts.get)}")
    return "\n".join(lines)
