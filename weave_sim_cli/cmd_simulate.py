"""``weave-sim simulate``: the virtual gonioreflectometer on a WIF draft.

Reads the draft, builds the periodic yarn tile and the tracer scene, runs the sweep of
a preset (error control or a fixed budget), writes ``SWEEP.csv`` with its sidecar
``SWEEP.json`` and image ``SWEEP.exr`` (and optionally the paper-style figure), and
prints a summary: T_b, T, R, A for a few light directions, the error reached, the time
and what took it.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from weave.errors import InputError

EPILOG = """examples:
  weave-sim simulate wif_samples/plain.wif -o out/plain.csv --rel-error 0.02 --plot out/plain.png
  weave-sim simulate twill.wif -o twill.csv --photons 20000 --side both --seed 3
  weave-sim simulate plain.wif -o clipped.csv --dynamic-range-db 30   # emulate one exposure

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
                   help="photons per light direction in one batch (default 1024)")
    p.add_argument("--max-seconds", type=float, metavar="S", help="stop adding batches after S seconds")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same numbers; default 0)")
    p.add_argument("--variant", help="Mitsuba variant (default $WEAVE_SIM_VARIANT or llvm_ad_mono)")
    p.add_argument("--side", default="T", help="T (transmission), R (reflection) or both (default T)")
    for name, unit in (("sigma-t", "extinction, 1/mm"), ("albedo", "single-scattering albedo"),
                       ("g", "HG asymmetry")):
        p.add_argument(f"--{name}", type=float, nargs="+", metavar="X", help=f"{unit}: X or WARP WEFT")
    p.add_argument("--aperture-deg", type=float, default=1.0, metavar="A", help="camera aperture half-angle (1.0)")
    p.add_argument("--source-radius-deg", type=float, default=1.0, metavar="B",
                   help="light source angular radius (1.0)")
    p.add_argument("--dynamic-range-db", type=float, metavar="D",
                   help="emulate one exposure of D dB metered on the scattered peak; flags clipped points")
    p.add_argument("--plot", metavar="PNG", help="also write the paper-style figure")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    result, paths, seconds_writing = execute(args)
    print(summary(result, paths, seconds_writing, Path(args.fabric).name))
    return 0


def execute(args):
    """Do the work of ``simulate`` for parsed ``args``: check the outputs, :func:`sim.simulate_draft`,
    :meth:`~sim.sweep.SweepResult.write` and the figure.

    Returns
    -------
    result : sim.sweep.SweepResult
    paths : dict of str -> Path
        The files written (``csv``, ``json``, ``exr``; ``png`` with ``--plot``).
    seconds_writing : float
    """
    from sim import simulate_draft
    from sim.instrument import Exposure, Instrument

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

    result = simulate_draft(args.fabric, preset=args.preset, side=args.side, rel_error=args.rel_error,
                            photons=args.photons, seed=args.seed, optics=optics, variant=args.variant,
                            progress=not args.no_progress, batch_photons=args.batch_photons,
                            max_seconds=args.max_seconds, instrument=instrument)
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
    if path.is_dir():
        raise InputError("is a directory", file=str(path), section=option)
    parent = next((p for p in [path.parent, *path.parent.parents] if p.exists()), Path("."))
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise InputError(f"cannot write into {parent}", file=str(path), section=option)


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
    target = result.meta["budget"]["rel_error"]
    goal = f" (target {target:g})" if target is not None else ""
    state = "" if result.converged else ", stopped by --max-seconds before the target"
    lines.append(f"  median rel. error {result.median_rel_error:.4f}{goal} after {result.batches} batches, "
                 f"{result.photons} photons per light direction{state}")
    parts = result.time_breakdown(seconds_writing)
    total = sum(parts.values())
    lines.append(f"  time {total:.1f} s: " + ", ".join(f"{k} {v:.1f} s" for k, v in parts.items())
                 + f"; dominated by {max(parts, key=parts.get)}")
    return "\n".join(lines)
