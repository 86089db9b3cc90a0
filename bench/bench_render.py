"""The curtain render: the goal, a 640 × 480 denoised colour day still in ≤ 40 s, and its RMSE against 1024 spp.

The goal case renders :func:`weave_sim.render.render_scene.render_fabric` (what ``weave-sim render`` runs)
as the catalogue does for a coloured sample: the largest model (two-lobe-streak: two stretched lobes
and two streaks, plus reflect-lobe and a ballistic table) with the channel scales of gingham's colour
fit and wif_samples/gingham.wif's drawdown as the texture, the day lighting, ``--spp`` (32) one-sample
passes, denoised (OIDN, the albedo and normal buffers rendered beside the frame). Its quality: the
per-pixel relative RMSE of the denoised and the raw frame against a 1024-spp reference of the same
scene, the reference's own noise taken out (two independent 512-spp halves, (a − b)²/4 its variance,
as tests/test_denoise.py; δ a fifth of its mean luminance keeps dark pixels finite). The reference is
rendered once and cached (``--cache``, default /tmp/weave_sim_bench_render: 7 MB, never committed),
keyed by everything that shapes it. Prints the time, both RMSEs and the load; writes
``bench_render_goal.csv`` (:mod:`bench.results_io`: date, machine, load stamped).

``--baselines`` also runs the earlier cases into ``bench_render.csv``: the grey plugin still at 64 spp
without denoising, the same scene with the stock-Mitsuba approximation that ``export --format
mitsuba`` writes (a mask over a two-sided diffuse; what the Python plugin costs against a built-in
BSDF), and an animation's time per frame.

Usage::

    .venv/bin/python bench/bench_render.py [--spp 32] [--baselines [--frames 4]] [--variant llvm_ad_rgb]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOAL_SECONDS = 60.0
#: The goal case: a 640 × 480 denoised colour day still in this many seconds or less.
STILL_GOAL_SECONDS = 40.0
REFERENCE_SPP = 1024
#: The colour sample whose drawdown textures the goal case, and its colour fit's channel scales (r, g, b).
COLOUR_DRAFT = REPO / "wif_samples" / "gingham.wif"
COLOUR_SCALE = (1.197, 0.922, 0.878)
LUMINANCE = (0.2126, 0.7152, 0.0722)
STREAK = {"A_d": 0.25, "g_d": 0.2, "eta_d": 0.3, "A_s": 0.15, "g_s": 0.8, "eta_s": -0.25, "A_x": 0.06, "w_x": 0.12,
          "r_x": 0.35, "A_y": 0.05, "w_y": 0.25, "r_y": -0.2, "kappa": 0.4}
REFLECT = {"A_l": 0.2, "A_r": 0.1, "g_r": -0.4}
BALLISTIC = "0:0.3, 20:0.28, 40:0.18, 60:0.05, 80:0, 90:0"


def write_fits(folder: Path, colour: bool = False) -> tuple[Path, Path]:
    """The bench's transmission (two-lobe-streak; with ``colour`` the :data:`COLOUR_SCALE` channel scales)
    and reflection (reflect-lobe) PARAMS.json in ``folder``."""
    t, r = folder / ("T.colour.json" if colour else "T.json"), folder / "R.json"
    for path, model, side, values in ((t, "two-lobe-streak", "T", STREAK), (r, "reflect-lobe", "R", REFLECT)):
        doc = {"model": model, "side": side, "parameters": {k: {"value": v} for k, v in values.items()}}
        if colour and side == "T":
            doc["channels"] = {"order": ["r", "g", "b"], "scale": list(COLOUR_SCALE)}
        path.write_text(json.dumps(doc))
    return t, r


def relative_rmse(x, reference, reference_var, delta: float) -> float:
    """sqrt(mean(((x − r)² − var r) / (r² + δ²))): per-pixel relative RMSE against the truth, the reference's
    own noise (its estimated variance) taken out (tests/test_denoise.py)."""
    import numpy as np

    return float(np.sqrt(max(0.0, np.mean(((x - reference) ** 2 - reference_var) / (reference ** 2 + delta ** 2)))))


def reference_halves(t: Path, r: Path, resolution, variant: str, cache: Path, spp: int = REFERENCE_SPP,
                     seed: int = 10**6):
    """Two independent (``spp`` / 2)-spp renders (float64 (h, w, 3) each) of the goal case's scene,
    from the cache when there (keyed by the fits, the draft, the resolution, the variant and the scene code)."""
    import numpy as np

    from weave_sim.render import render_scene, scenes, texture

    key = hashlib.sha256()
    for part in (t.read_bytes(), r.read_bytes(), COLOUR_DRAFT.read_bytes(), BALLISTIC.encode(),
                 repr((tuple(resolution), variant, spp, seed)).encode(),
                 *(Path(m.__file__).read_bytes() for m in (render_scene, scenes, texture))):
        key.update(part)
    path = Path(cache) / f"reference_{key.hexdigest()[:16]}.npz"
    if path.is_file():
        with np.load(path) as done:
            return done["a"].astype(np.float64), done["b"].astype(np.float64), True
    from sim.variant import set_variant
    from weave_sim.render.bsdf import register
    from weave_sim.render.render_scene import plugin_spec
    from weave_sim.render.scenes import curtain_extent_mm, curtain_scene
    from weave_sim.render.texture import drawdown_textures
    from weave.wif import read_wif

    mi = set_variant(variant)
    register()
    spec = plugin_spec(t, r, BALLISTIC)
    spec.update(drawdown_textures(read_wif(COLOUR_DRAFT), curtain_extent_mm()) or {})
    width, height = resolution
    scene = mi.load_dict(curtain_scene(mi, spec, width=width, height=height, spp=1, lighting="day"))
    half, chunk = spp // 2, min(64, spp // 2)
    halves = []
    for h in range(2):
        total = 0.0
        for j in range(half // chunk):
            total = total + np.asarray(mi.render(scene, seed=seed + 1000 * h + j, spp=chunk), dtype=np.float64)[..., :3]
        halves.append(total / (half // chunk))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, a=halves[0].astype(np.float32), b=halves[1].astype(np.float32))
    os.replace(tmp, path)
    return halves[0], halves[1], False


def goal_case(args, tmp: Path) -> dict:
    """The denoised colour day still (640 × 480: ``args.resolution``): its time and its relative RMSE (denoised
    and raw) against ``args.reference_spp`` (1024)."""
    import time

    import numpy as np

    from bench.results_io import load_average, machine
    from weave_sim.render.render_scene import DEFAULT_VARIANT, RenderOptions, render_fabric

    t, r = write_fits(tmp, colour=True)
    variant = args.variant or DEFAULT_VARIANT
    load = load_average()
    options = RenderOptions(resolution=args.resolution, spp=args.spp, variant=variant, lighting="day")
    result = render_fabric(tmp / "goal.png", t, r, BALLISTIC, options, fabric=COLOUR_DRAFT)
    load_end = load_average()
    print(f"colour day still, denoised: {result.seconds['total']:.1f} s at {args.spp} spp (load {load:.1f} -> "
          f"{load_end:.1f}); now its {args.reference_spp}-spp reference", flush=True)
    import mitsuba as mi

    clean, raw = (np.asarray(mi.Bitmap(str(tmp / name)), dtype=np.float64)[..., :3]
                  for name in ("goal.exr", "goal.noisy.exr"))
    clock = time.perf_counter()
    a, b, cached = reference_halves(t, r, args.resolution, variant, args.cache, args.reference_spp)
    reference_s = time.perf_counter() - clock
    reference, variance = (a + b) / 2, (a - b) ** 2 / 4
    delta = 0.2 * float(np.mean(reference @ np.asarray(LUMINANCE)))
    row = {"case": "colour day still, denoised (gingham)", "resolution": "x".join(map(str, args.resolution)),
           "spp": args.spp,
           "total_s": result.seconds["total"], "frame_s": result.seconds["frames"][0],
           "goal_s": STILL_GOAL_SECONDS, "met": "yes" if result.seconds["total"] <= STILL_GOAL_SECONDS else "no",
           "rel_rmse_denoised": relative_rmse(clean, reference, variance, delta),
           "rel_rmse_raw": relative_rmse(raw, reference, variance, delta), "reference_spp": args.reference_spp,
           "reference_s": "cached" if cached else round(reference_s, 1), "load_start": load, "load_end": load_end,
           "machine": machine()}
    print(f"{row['case']}: {row['total_s']:.1f} s at {args.spp} spp (goal <= {STILL_GOAL_SECONDS:.0f} s: "
          f"{'met' if row['met'] == 'yes' else 'NOT met'}); relative RMSE against {args.reference_spp} spp: denoised "
          f"{row['rel_rmse_denoised']:.3f}, raw {row['rel_rmse_raw']:.3f}; load {load:.1f} -> {load_end:.1f}"
          f" (reference {'cached' if cached else f'rendered in {reference_s:.0f} s'})", flush=True)
    return row


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    from bench.results_io import machine, write_records
    from weave_sim.render.render_scene import RenderOptions, render_fabric

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spp", type=int, default=32, help="samples per pixel of the goal still (default 32)")
    p.add_argument("--resolution", type=lambda v: tuple(int(x) for x in v.split("x")), default=(640, 480),
                   help="WxH of the goal still (default 640x480: the goal's)")
    p.add_argument("--reference-spp", type=int, default=REFERENCE_SPP)
    p.add_argument("--baselines", action="store_true", help="also the grey plugin and stock stills and the animation")
    p.add_argument("--baseline-spp", type=int, default=64)
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--variant", default=None)
    p.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "weave_sim_bench_render",
                   help="where the 1024-spp reference is kept between runs")
    p.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        goal = goal_case(args, Path(tmp))
    write_records(args.out / "bench_render_goal.csv", [goal], float_format=".4g")
    if not args.baselines:
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t, r = write_fits(tmp)
        stock = {"type": "mask", "opacity": 0.45, "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse"}}}
        cases = [("plugin still", {}, 1), ("stock approximation still (baseline)", {"bsdf": stock}, 1),
                 (f"plugin animation, {args.frames} frames", {}, args.frames)]
        for name, extra, frames in cases:
            load = os.getloadavg()[0]
            options = RenderOptions(spp=args.baseline_spp, frames=frames, variant=args.variant, denoise=False)
            result = render_fabric(tmp / "c.png", t, r, BALLISTIC, options, **extra)
            per_frame = result.seconds["frames"]
            rows.append({"case": name, "resolution": "640x480", "spp": args.baseline_spp, "frames": frames,
                         "total_s": result.seconds["total"], "first_frame_s": per_frame[0],
                         "later_frame_s": (sum(per_frame[1:]) / (len(per_frame) - 1)) if len(per_frame) > 1 else "",
                         "load_start": load, "load_end": os.getloadavg()[0], "machine": machine()})
            print(f"{name}: {result.seconds['total']:.1f} s in all, first frame {per_frame[0]:.1f} s"
                  + (f", later frames {rows[-1]['later_frame_s']:.1f} s each" if frames > 1 else "")
                  + f" (load {load:.1f} -> {rows[-1]['load_end']:.1f})", flush=True)
    plugin, stock = rows[0]["first_frame_s"], rows[1]["first_frame_s"]
    print(f"plugin / stock BSDF: {plugin / stock:.2f}x per frame; grey still goal <= {GOAL_SECONDS:.0f} s: "
          f"{'met' if rows[0]['total_s'] <= GOAL_SECONDS else 'NOT met'} ({rows[0]['total_s']:.1f} s)")
    write_records(args.out / "bench_render.csv", rows, float_format=".4g")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
