"""The sweep estimator against Mitsuba 3's own ``volpath``, in the same run.

What a user would otherwise do (:mod:`bench.volpath_baseline`): render each OGM-3
configuration with an orthographic camera and a directional emitter over a replicated
patch of tiles, yarns as index-matched meshes with homogeneous HG media. It sees only
the scattered part, so that is what is compared.

Steps, all in one process:

1. **Convention check** on a homogeneous slab: volpath's ``L / (E cos(incidence))`` against
   :func:`sim.slab.run_slab` (z-scores; an independent implementation of the same physics).
2. **Our sweep**: the full OGM-3 sweep (1920 points) of the fabric at ``--rel-error``,
   on the scene of :func:`sim.prepare_fabric`, as ``weave-sim simulate`` runs it
   (:func:`sim.sweep.simulate_sweep`).
3. **volpath** on a subset: every camera elevation for a few light configurations
   (``--lights``), ``--renders`` independent renders of ``--spp`` samples per pixel each.
   Its time per configuration (compilation excluded by a warm-up render) is extrapolated
   to the 1920 configurations, and to our error by time ∝ 1/error² (Monte Carlo).
4. **Figures**: median relative standard error of both on the subset's points, the speed
   ratio at equal error (volpath's extrapolated sweep time at our error over our sweep's
   wall time; goal >= 8), and agreement: z = (f_volpath − f_ours) / hypot(σ_volpath, σ_ours)
   per point (goal: consistent with N(0, 1): |z| < 3 everywhere, χ²/dof near 1; the 40
   points of one light come from the same photons and renders' seeds, so they are correlated
   and χ²/dof of a subset of a few lights scatters far more than as many independent points
   would).

Our time is the sweep's whole wall time (ballistic part, all batches, compilation: Dr.Jit
caches compiled kernels on disk, so a second run compiles almost nothing; both figures are
printed).

Usage::

    .venv/bin/python bench/bench_volpath.py [--fabric wif_samples/plain.wif] [--rel-error 0.02]
        [--lights 40:0,60:90,50:180,70:270] [--spp 4] [--renders 8] [--resolution 32]
        [--csv bench/results/bench_volpath.csv]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

GOAL_SPEED = 8.0
SIGMA_AGREE = 3.0
DEFAULT_LIGHTS = "40:0,60:90,50:180,70:270"


def parse_lights(text: str) -> np.ndarray:
    """``"40:0,60:90"`` -> [[40, 0], [60, 90]] (elevation, azimuth in degrees)."""
    pairs = [p.split(":") for p in text.split(",") if p.strip()]
    return np.array([[float(e), float(a)] for e, a in pairs])


def subset_index(preset, lights: np.ndarray) -> np.ndarray:
    """Row indices (light configuration) of ``lights`` in the preset's light order."""
    angles = preset.light_angles
    idx = []
    for e, a in lights:
        hit = np.flatnonzero(np.isclose(angles[:, 0], e) & np.isclose(angles[:, 1], a))
        if not len(hit):
            raise SystemExit(f"light ({e}, {a}) is not a configuration of preset {preset.name}")
        idx.append(int(hit[0]))
    return np.array(idx)


def slab_check(spp: int, renders: int) -> dict:
    """volpath's BSSTDF convention on a homogeneous slab against sim.slab.run_slab."""
    from bench.volpath_baseline import render_configurations
    from weave_sim.render.yarn_level import slab_volpath_scene
    from sim.optics import YarnOptics
    from sim.slab import incidence_light, run_slab

    tau, albedo, g, inc = 2.0, 0.9, 0.5, 30.0
    polar = np.array([0.0, 30.0, 60.0])
    light = incidence_light(inc)
    cams = np.stack([-np.sin(np.radians(polar)), 0 * polar, -np.cos(np.radians(polar))], axis=1)  # azimuth 180
    vs = slab_volpath_scene(YarnOptics(tau, albedo, g))
    vp = render_configurations(vs, np.repeat(light, len(polar), axis=0), cams, spp=4 * spp, renders=renders, seed=7)
    ours = run_slab(tau, albedo, g, inc, photons=40_000, seed=5, camera_polar_deg=polar, n_azimuth=1)
    z = (vp.f - np.asarray(ours["f_T"])) / np.hypot(vp.stderr, ours["f_T_stderr"])
    return {"polar_deg": polar.tolist(), "volpath": vp.f.tolist(), "ours": ours["f_T"], "z": z.tolist(),
            "settings": f"slab tau {tau}, albedo {albedo}, g {g}, incidence {inc} deg; cameras at azimuth 180"}


def run(fabric: Path, rel_error: float, lights_text: str, spp: int, renders: int, resolution: int,
        variant: str | None, seed: int = 0) -> dict:
    """All figures of the benchmark as a dict (module docstring)."""
    import mitsuba as mi

    from bench.results_io import machine
    from bench.volpath_baseline import render_configurations
    from weave_sim.render.yarn_level import build_volpath_scene
    from sim import prepare_fabric
    from sim.presets import load_preset
    from sim.sweep import SweepOptions, median_relative_error, simulate_sweep

    prepared = prepare_fabric(fabric, variant=variant)
    tile, optics, scene = prepared.tile, prepared.optics, prepared.scene
    slab = slab_check(spp, renders)

    preset = load_preset("ogm3")
    start = time.perf_counter()
    sweep = simulate_sweep(scene, preset, SweepOptions(rel_error=rel_error, seed=seed))
    ours_s = time.perf_counter() - start

    rows = subset_index(preset, parse_lights(lights_text))
    cams = preset.camera_dirs("T")
    f_ours = sweep.side_block("bsstdf_scattered", "T")[rows]
    e_ours = sweep.side_block("stderr", "T")[rows]

    clock = time.perf_counter()
    vs = build_volpath_scene(tile, optics, resolution=resolution)
    load_s = time.perf_counter() - clock
    light_dirs = preset.light_dirs[rows]
    render_configurations(vs, light_dirs[:1], cams[:1], spp=1, renders=2)  # compile once
    lv = np.repeat(light_dirs, len(cams), axis=0)
    cv = np.tile(cams, (len(rows), 1))
    vp = render_configurations(vs, lv, cv, spp=spp, renders=renders, seed=seed + 1)
    f_vp, e_vp = vp.f.reshape(f_ours.shape), vp.stderr.reshape(f_ours.shape)
    per_config = float(vp.seconds.mean())

    err_ours = median_relative_error(f_ours, e_ours)
    err_vp = median_relative_error(f_vp, e_vp)
    n_full = len(preset)
    vp_full_s = per_config * n_full
    vp_equal_s = vp_full_s * (err_vp / err_ours) ** 2
    z = (f_vp - f_ours) / np.hypot(e_vp, e_ours)
    tracing_s = sweep.timings["total"] - sweep.timings["jit"]
    return {
        "fabric": str(fabric), "variant": mi.variant(), "machine": machine(),
        "slab": slab,
        "ours_sweep_s": ours_s, "ours_sweep_s_without_jit": tracing_s, "ours_photons_per_light": sweep.photons,
        "ours_median_rel_error_sweep": sweep.median_rel_error, "ours_median_rel_error_subset": err_ours,
        "volpath_per_config_s": per_config, "volpath_load_s": load_s, "volpath_patch_tiles": 2 * vs.half + 1,
        "volpath_triangles": vs.triangles, "volpath_paths_per_config": resolution ** 2 * spp * renders,
        "volpath_median_rel_error_subset": err_vp, "volpath_sweep_s_extrapolated": vp_full_s,
        "volpath_sweep_s_at_our_error": vp_equal_s, "speed_ratio_at_equal_error": vp_equal_s / ours_s,
        "speed_ratio_without_jit": vp_equal_s / tracing_s,
        "subset_configurations": int(z.size), "subset_lights": lights_text,
        "z_max_abs": float(np.max(np.abs(z))), "z_median_abs": float(np.median(np.abs(z))),
        "chi2_per_dof": float(np.mean(z ** 2)), "z_mean": float(np.mean(z)),
        "fraction_within_3_sigma": float(np.mean(np.abs(z) < SIGMA_AGREE)),
        "points": {"light": np.repeat(preset.light_angles[rows], len(cams), axis=0), "camera": np.tile(
            preset.camera_angles, (len(rows), 1)), "f_ours": f_ours.ravel(), "stderr_ours": e_ours.ravel(),
            "f_volpath": f_vp.ravel(), "stderr_volpath": e_vp.ravel(), "z": z.ravel()},
        "settings": f"ours: OGM-3 sweep at --rel-error {rel_error}, seed {seed}; volpath: {resolution}x{resolution} "
                    f"film over 1 tile, {spp} spp x {renders} renders per configuration, patch of "
                    f"{2 * vs.half + 1}x{2 * vs.half + 1} tiles",
    }


def report(fig: dict) -> str:
    s = fig["slab"]
    verdict = "meets" if fig["speed_ratio_at_equal_error"] >= GOAL_SPEED else "MISSES"
    return "\n".join([
        f"volpath benchmark on {fig['fabric']} ({fig['variant']}, {fig['machine']})",
        f"  slab convention check ({s['settings']}): z = " + ", ".join(f"{v:+.2f}" for v in s["z"]),
        f"  ours: full sweep {fig['ours_sweep_s']:.1f} s ({fig['ours_sweep_s_without_jit']:.1f} s without JIT), "
        f"{fig['ours_photons_per_light']} photons/light, median rel. error {fig['ours_median_rel_error_sweep']:.4f} "
        f"(sweep), {fig['ours_median_rel_error_subset']:.4f} (subset)",
        f"  volpath: {fig['volpath_per_config_s']:.3f} s per configuration ({fig['volpath_paths_per_config']} paths, "
        f"{fig['volpath_triangles']} triangles, scene load {fig['volpath_load_s']:.1f} s), median rel. error "
        f"{fig['volpath_median_rel_error_subset']:.4f}; 1920 configurations: "
        f"{fig['volpath_sweep_s_extrapolated']:.0f} s "
        f"(extrapolated from {fig['subset_configurations']}), {fig['volpath_sweep_s_at_our_error']:.0f} s at our error",
        f"  speed ratio at equal error: {fig['speed_ratio_at_equal_error']:.1f}x ({verdict} goal {GOAL_SPEED:g}x; "
        f"{fig['speed_ratio_without_jit']:.1f}x without our JIT)",
        f"  agreement on {fig['subset_configurations']} points: max |z| {fig['z_max_abs']:.2f}, median |z| "
        f"{fig['z_median_abs']:.2f}, chi2/dof {fig['chi2_per_dof']:.2f}, mean z {fig['z_mean']:+.2f}, "
        f"{fig['fraction_within_3_sigma']:.0%} within 3 sigma",
        f"  {fig['settings']}",
    ])


def write_csv(fig: dict, path: Path) -> None:
    """``path``: one row per subset point (both estimates, errors, z); ``<stem>_summary.csv``: the figures."""
    from bench.results_io import write_rows, write_summary
    from sim.sweepfile import COLUMNS

    p = fig["points"]
    write_rows(path, [*COLUMNS[:4], "f_ours", "stderr_ours", "f_volpath", "stderr_volpath", "z"],
               ([*p["light"][k], *p["camera"][k], p["f_ours"][k], p["stderr_ours"][k], p["f_volpath"][k],
                 p["stderr_volpath"][k], p["z"][k]] for k in range(len(p["z"]))))
    summary = {k: v for k, v in fig.items() if k not in ("points", "slab", "machine")}  # machine: a column
    slab = fig["slab"]
    summary.update({f"slab_z_polar_{polar:g}": zk for polar, zk in zip(slab["polar_deg"], slab["z"])})
    write_summary(path.with_name(path.stem + "_summary.csv"), summary)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fabric", type=Path, default=REPO / "wif_samples" / "plain.wif")
    parser.add_argument("--rel-error", type=float, default=0.02, help="our sweep's target (default 0.02)")
    parser.add_argument("--lights", default=DEFAULT_LIGHTS,
                        help=f"light configurations rendered by volpath, ELEV:AZ,... (default {DEFAULT_LIGHTS})")
    parser.add_argument("--spp", type=int, default=4, help="volpath samples per pixel per render (default 4)")
    parser.add_argument("--renders", type=int, default=8, help="independent volpath renders per configuration")
    parser.add_argument("--resolution", type=int, default=32, help="volpath film pixels per side (default 32)")
    parser.add_argument("--variant", default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv", type=Path, default=REPO / "bench" / "results" / "bench_volpath.csv")
    args = parser.parse_args(argv)
    fig = run(args.fabric, args.rel_error, args.lights, args.spp, args.renders, args.resolution, args.variant,
              args.seed)
    print(report(fig))
    write_csv(fig, args.csv)
    print(f"wrote {args.csv} and {args.csv.with_name(args.csv.stem + '_summary.csv')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
