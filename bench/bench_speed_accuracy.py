"""Error against wall time across photon budgets, three weaves, three methods.

For ``plain``, ``twill_2x2`` and ``satin_5`` (``wif_samples/``, each with its own optics):

* ``nee``: the sweep estimator (:func:`sim.sweep.simulate_sweep`, next-event estimation, walks
  shared by all lights: its default);
* ``nee-separate``: the same with each light's own photons (``lights="separate"``, the estimator
  before shared walks);
* ``bins``: the same sweep with the bin-counting baseline (``estimator="bins"``, 1° cones);
* ``volpath``: Mitsuba 3's ``volpath`` per configuration (:mod:`bench.volpath_baseline`).

Each method runs at several budgets. The OGM-3 arc (40 camera elevations) is kept whole;
``nee`` and ``nee-separate`` run the whole sweep (48 lights: a shared walk weighs every light,
so its time does not scale with a subset) and are judged on a subset of the light
configurations (all four elevations at the azimuths of :class:`Settings`: 12 lights, or 4 with
``--quick``); ``bins`` runs that subset and ``volpath`` a few of the same configurations (12, or
4: each light of the subset in turn, camera elevations spread over the arc), their times scaled to
the full 1920-point sweep by the number of configurations (stated in the CSV: ``configurations``
measured, ``seconds`` measured, ``seconds_full_sweep`` extrapolated). Compilation is excluded (each
kernel is warmed up first); times include everything else a run does.

Two error measures, both over the points carrying at least 1 % of the reference's peak:

* ``median_rel_stderr``: median of stderr / reference (the error bar a run reports; as
  :func:`sim.sweep.median_relative_error`, normalised by the reference so that bins
  that caught no photon count too);
* ``rms_rel_deviation``: RMS of (estimate − reference) / reference, the error actually
  made. The reference is a long ``nee`` run (``--reference-photons``) on the same lights;
  its own median relative error, listed in the CSV, is the floor of this measure.

A point whose estimate is exactly 0 (a bin no photon reached: its batches agree on 0, so
its reported stderr is 0) counts as 100 % off in ``median_rel_stderr``.

Usage::

    .venv/bin/python bench/bench_speed_accuracy.py [--out bench/results/] [--quick] [--variant V]

writes ``speed_accuracy.csv`` and ``speed_accuracy.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

FABRICS = ("plain", "twill_2x2", "satin_5")


@dataclass(frozen=True)
class Settings:
    """Budgets of one benchmark run."""

    nee_photons: tuple
    bins_photons: tuple
    volpath_spp: tuple
    reference_photons: int
    light_azimuths: tuple
    volpath_configurations: int
    volpath_renders: int = 4
    volpath_resolution: int = 32


FULL = Settings(nee_photons=(256, 1024, 4096), bins_photons=(4096, 16384, 65536), volpath_spp=(1, 4, 16),
                reference_photons=16384, light_azimuths=(0.0, 120.0, 240.0), volpath_configurations=12)
QUICK = Settings(nee_photons=(256, 1024), bins_photons=(4096, 16384), volpath_spp=(1, 4),
                 reference_photons=4096, light_azimuths=(0.0,), volpath_configurations=4)


def sub_preset(azimuths):
    """The OGM-3 preset restricted to some light azimuths (all elevations, the whole camera arc)."""
    from dataclasses import replace

    from sim.presets import load_preset

    ogm3 = load_preset("ogm3")
    return replace(ogm3, name="ogm3-subset", light_azimuth_deg=np.asarray(azimuths, dtype=float))


def subset_light_rows(full, subset) -> np.ndarray:
    """Indices of ``subset``'s light configurations among ``full``'s (same elevations, fewer azimuths;
    light configurations run elevation-major, docs/formats.md's row order)."""
    az = list(np.round(full.light_azimuth_deg, 6))
    n_az = len(az)
    return np.array([e * n_az + az.index(round(float(a), 6))
                     for e in range(len(full.light_elevation_deg)) for a in subset.light_azimuth_deg])


def full_sweep_rows() -> int:
    """Rows of the full OGM-3 sweep (one side), the configurations every time is scaled to."""
    from sim.presets import load_preset

    return len(load_preset("ogm3"))


def errors(f, stderr, ref) -> tuple[float, float]:
    """(median stderr/ref, RMS (f − ref)/ref) over the points with ref >= 1 % of its peak."""
    from sim.sweep import SIGNAL_FRACTION

    f, stderr, ref = (np.asarray(a, dtype=float).ravel() for a in (f, stderr, ref))
    keep = ref >= SIGNAL_FRACTION * ref.max()
    rel = np.where(f > 0, stderr / ref, 1.0)[keep]  # an empty bin reports stderr 0 but is 100 % off
    return float(np.median(rel)), float(np.sqrt(np.mean(((f - ref)[keep] / ref[keep]) ** 2)))


def sweep_run(scene, preset, photons: int, estimator: str, seed: int, lights: str = "shared"):
    """One sweep of ``photons`` per light in 4 batches: (scattered (L, C), stderr (L, C), seconds)."""
    from sim.sweep import MIN_BATCHES, SweepOptions, simulate_sweep

    start = time.perf_counter()
    sweep = simulate_sweep(scene, preset, SweepOptions(photons=photons, batch_photons=max(photons // MIN_BATCHES, 2),
                                                       seed=seed, estimator=estimator, ballistic_rays=1024,
                                                       lights=lights))
    seconds = time.perf_counter() - start
    return sweep.side_block("bsstdf_scattered", "T"), sweep.side_block("stderr", "T"), seconds


def fabric_rows(name: str, settings: Settings, variant, seed: int = 0) -> list[dict]:
    """All budgets of all methods on one fabric."""
    from bench.volpath_baseline import render_configurations
    from weave_sim.render.yarn_level import build_volpath_scene
    from sim import prepare_fabric

    from sim.presets import load_preset

    fabric = prepare_fabric(REPO / "wif_samples" / f"{name}.wif", variant=variant)
    tile, optics, scene = fabric.tile, fabric.optics, fabric.scene
    preset = sub_preset(settings.light_azimuths)
    n_configs, n_full = len(preset), full_sweep_rows()

    sweep_run(scene, preset, 8, "nee", seed=99)  # compile
    ref, ref_err, _ = sweep_run(scene, preset, settings.reference_photons, "nee", seed=seed + 1000)
    ref_rel = errors(ref, ref_err, ref)[0]
    rows = []

    def row(method, budget, unit, configs, seconds, f, e, r):
        med, rms = errors(f, e, r)
        rows.append(dict(fabric=name, method=method, budget=budget, budget_unit=unit, configurations=configs,
                         seconds=seconds, seconds_full_sweep=seconds * n_full / configs,
                         median_rel_stderr=med, rms_rel_deviation=rms, reference_median_rel_error=ref_rel))

    # the sweep estimators run the whole preset (48 lights): shared walks cost more per walk as lights are
    # added (each walk weighs every light), so a subset's time does not scale; their error is measured
    # on the subset's lights, against the same reference
    full = load_preset("ogm3")
    rows_of_subset = subset_light_rows(full, preset)
    for lights, method, offset in (("shared", "nee", 0), ("separate", "nee-separate", 50)):
        sweep_run(scene, full, 8, "nee", seed=97 + offset, lights=lights)  # compile
        for k, photons in enumerate(settings.nee_photons):
            f, e, s = sweep_run(scene, full, photons, "nee", seed=seed + offset + k, lights=lights)
            row(method, photons, "photons per light", n_full, s, f[rows_of_subset], e[rows_of_subset], ref)
    sweep_run(scene, preset, 8, "bins", seed=98, lights="separate")  # compile (bins: separate beams only)
    for k, photons in enumerate(settings.bins_photons):
        f, e, s = sweep_run(scene, preset, photons, "bins", seed=seed + 100 + k, lights="separate")
        row("bins", photons, "photons per light", n_configs, s, f, e, ref)

    vs = build_volpath_scene(tile, optics, resolution=settings.volpath_resolution)
    # volpath's configurations: every light of the subset in turn, camera elevations spread evenly and
    # shuffled (fixed), so that its points sample the same sweep as nee's and bins'
    n_vp = settings.volpath_configurations
    li = np.arange(n_vp) % preset.n_lights
    ci = np.random.default_rng(0).permutation(np.linspace(0, preset.n_cameras - 1, n_vp).round().astype(int))
    lights, cams = preset.light_dirs[li], preset.camera_dirs("T")[ci]
    render_configurations(vs, lights[:1], cams[:1], spp=1, renders=2)  # compile
    for k, spp in enumerate(settings.volpath_spp):
        vp = render_configurations(vs, lights, cams, spp=spp, renders=settings.volpath_renders, seed=seed + 200 + k)
        paths = settings.volpath_resolution ** 2 * spp * settings.volpath_renders
        row("volpath", paths, "paths per configuration", len(ci), float(vp.seconds.sum()), vp.f, vp.stderr,
            ref[li, ci])
    return rows


def plot(rows: list[dict], path: Path, machine: str) -> None:
    """One log-log panel per fabric: error against (extrapolated) full-sweep wall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from weave.atomic import write_bytes

    fabrics = list(dict.fromkeys(r["fabric"] for r in rows))
    colours = {"nee": "C0", "nee-separate": "C1", "bins": "C3", "volpath": "C2"}
    fig, axes = plt.subplots(1, len(fabrics), figsize=(4.6 * len(fabrics), 4.2), sharey=True, squeeze=False)
    for ax, fabric in zip(axes[0], fabrics):
        for method, colour in colours.items():
            sel = [r for r in rows if r["fabric"] == fabric and r["method"] == method]
            if not sel:
                continue
            t = [r["seconds_full_sweep"] for r in sel]
            ax.loglog(t, [r["median_rel_stderr"] for r in sel], "o-", color=colour,
                      label=f"{method}: median rel. stderr")
            ax.loglog(t, [r["rms_rel_deviation"] for r in sel], "s--", color=colour, mfc="none",
                      label=f"{method}: RMS deviation from reference")
        floor = [r["reference_median_rel_error"] for r in rows if r["fabric"] == fabric][0]
        ax.axhline(floor, color="grey", lw=0.8, ls=":", label="reference's own median rel. error")
        ax.set_title(fabric)
        ax.set_xlabel("wall time of a full OGM-3 sweep, s (extrapolated)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("relative error (transmission, scattered part)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"weave-sim: error against time ({machine}, compilation excluded)")
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


def main(argv=None) -> int:
    from bench.results_io import machine as machine_name  # imported first: it notes the load at the start
    from bench.results_io import write_records

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results", help="output folder")
    parser.add_argument("--quick", action="store_true", help="fewer budgets, lights and cameras (under a minute)")
    parser.add_argument("--fabrics", nargs="+", default=list(FABRICS), help=f"samples (default {' '.join(FABRICS)})")
    parser.add_argument("--variant", default=None)
    args = parser.parse_args(argv)
    settings = QUICK if args.quick else FULL
    start = time.perf_counter()
    rows = []
    for name in args.fabrics:
        rows += fabric_rows(name, settings, args.variant)
        for r in rows[-len(settings.nee_photons) - len(settings.bins_photons) - len(settings.volpath_spp):]:
            print(f"{r['fabric']:>10} {r['method']:>8} {r['budget']:>7} {r['budget_unit']:<24} "
                  f"{r['seconds']:7.2f} s measured ({r['configurations']} configurations) -> "
                  f"{r['seconds_full_sweep']:8.1f} s full sweep   median rel. stderr {r['median_rel_stderr']:.4f}   "
                  f"RMS deviation {r['rms_rel_deviation']:.4f}", flush=True)
    import mitsuba as mi

    machine = f"{machine_name()}, {mi.variant()}"
    write_records(args.out / "speed_accuracy.csv", rows, machine=machine)
    plot(rows, args.out / "speed_accuracy.png", machine)
    print(f"wrote {args.out / 'speed_accuracy.csv'} and {args.out / 'speed_accuracy.png'} "
          f"in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
