"""``weave-sim simulate``: the virtual gonioreflectometer on a WIF draft.

Reads the draft, builds the periodic yarn tile and the tracer scene, runs the sweep of
a preset (error control or a fixed budget), writes ``SWEEP.csv`` with its sidecar
``SWEEP.json`` and image ``SWEEP.exr`` (and optionally the paper-style figure), and
prints a summary: T_b, T, R, A for a few light directions, the error reached, the time
and what took it.
"""

from __future__ import annotations

import argparse
import dataclasses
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
    result, paths, timings = execute(args)
    print(summary(result, paths, timings, Path(args.fabric).name))
    return 0


def execute(args):
    """Do the work of ``simulate`` for parsed ``args``.

    Returns
    -------
    result : sim.sweep.SweepResult
    paths : dict of str -> Path
        The files written (``csv``, ``json``, ``exr``; ``png`` with ``--plot``).
    timings : dict of str -> float, seconds
        ``start`` (Mitsuba variant), ``read`` (WIF), ``geometry`` (tile), ``scene``, ``write`` (all files).
    """
    from sim.instrument import Exposure, Instrument
    from sim.presets import load_preset
    from sim.sweep import DEFAULT_BATCH_PHOTONS, SIDES, check_budget, simulate_sweep

    # ---- every check before any work
    if args.rel_error is not None and args.photons is not None:
        raise InputError("--rel-error and --photons exclude each other: give one budget", section="--rel-error")
    if args.side not in SIDES:
        raise InputError(f"--side must be T, R or both, not {args.side!r}", section="--side")
    batch_photons = DEFAULT_BATCH_PHOTONS if args.batch_photons is None else args.batch_photons
    check_budget(side=args.side, photons=args.photons, rel_error=args.rel_error, seed=args.seed,
                 batch_photons=batch_photons, max_seconds=args.max_seconds)
    fabric, output = Path(args.fabric), Path(args.output)
    if not fabric.is_file():
        raise InputError("no such WIF file", file=str(fabric))
    _check_output(output, ".csv", "-o")
    if args.plot:
        _check_output(Path(args.plot), ".png", "--plot")
    preset = load_preset(args.preset)
    exposure = Exposure(args.dynamic_range_db) if args.dynamic_range_db is not None else None
    instrument = Instrument(aperture_deg=args.aperture_deg, source_radius_deg=args.source_radius_deg,
                            exposure=exposure)
    overrides = {field: _per_system(getattr(args, attr), option)
                 for field, attr, option in (("sigma_t_per_mm", "sigma_t", "--sigma-t"),
                                             ("albedo", "albedo", "--albedo"), ("g", "g", "--g"))}

    from sim.variant import set_variant

    timings = {}
    t0 = time.perf_counter()
    variant = set_variant(args.variant).variant()  # checks --variant, starts Mitsuba
    timings["start"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    from weave.analysis import cover_factor
    from weave.private_settings import override, settings
    from weave.wif import read_wif

    draft = read_wif(fabric)
    config = settings(draft)
    for i, system in enumerate(("warp", "weft")):
        config = override(config, system, **{f: v[i] if v else None for f, v in overrides.items()})
    timings["read"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    from sim.optics import optics_from_settings
    from sim.scene import build_scene
    from weave.geometry import tile_from_draft

    tile = tile_from_draft(draft)
    timings["geometry"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    optics = optics_from_settings(config)
    scene = build_scene(tile, optics)
    timings["scene"] = time.perf_counter() - t0

    result = simulate_sweep(scene, preset, side=args.side, photons=args.photons, rel_error=args.rel_error,
                            seed=args.seed, batch_photons=batch_photons,
                            instrument=instrument, max_seconds=args.max_seconds, progress=not args.no_progress)

    from sim.sweepfile import write_sweep

    t0 = time.perf_counter()
    metadata = {
        "fabric": {"file": str(fabric), "title": draft.title, "ends": draft.ends, "picks": draft.picks,
                   # what the `paper` model's ρ and τ are fixed from (fit/fitting.py: paper_fixes)
                   "cover": float(cover_factor(draft)["total"]), "optical_depth": _optical_depth(draft, optics)},
        "parameters": {"optics": {s: dataclasses.asdict(o) for s, o in optics.items()},
                       "settings": dataclasses.asdict(config),
                       "tile": {"period_mm": [float(v) for v in tile.period],
                                "z_range_mm": [float(v) for v in tile.z_range],
                                "triangles": tile.triangle_count, "tolerance_mm": float(tile.tolerance_mm)}},
        "variant": variant,
        "timings": timings,
    }
    paths = write_sweep(result, output, metadata=metadata)
    if args.plot:
        from sim.sweep_plot import plot_sweep

        plot_sweep(result.columns, args.plot, title=f"{fabric.name}: {preset.name}, {variant}")
        paths["png"] = Path(args.plot)
    timings["write"] = time.perf_counter() - t0
    return result, paths, timings


def _optical_depth(draft, optics) -> float:
    """Mean optical depth across one yarn, σ_t × mean thickness, averaged over warp and weft."""
    thickness = {"warp": draft.warp_thickness_mm.mean(), "weft": draft.weft_thickness_mm.mean()}
    return float(sum(optics[s].sigma_t_per_mm * thickness[s] for s in thickness) / 2.0)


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


def summary(result, paths, timings: dict, fabric: str) -> str:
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
    t = result.timings
    parts = {"JIT": t["jit"], "tracing": t["tracing"], "ballistic": t["ballistic"],
             "start+geometry+scene": timings.get("start", 0) + timings.get("geometry", 0) + timings.get("scene", 0),
             "I/O": timings.get("read", 0) + timings.get("write", 0)}
    total = sum(parts.values())
    lines.append(f"  time {total:.1f} s: " + ", ".join(f"{k} {v:.1f} s" for k, v in parts.items())
                 + f"; dominated by {max(parts, key=parts.get)}")
    return "\n".join(lines)
