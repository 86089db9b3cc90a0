"""When is the fitted BSSTDF enough? Yarn-level volpath against the macroscopic model, by pixel footprint.

A flat swatch of the fabric, lit by a directional light from the front and seen in transmission by
an orthographic camera (:mod:`weave_sim.render.yarn_level`: volumetric yarns of the replicated tile,
Mitsuba 3's ``volpath``), is rendered with a film of 2 and of 16 tiles across at 128 × 128 pixels;
box-filter averages of k × k pixel blocks are the same film at k times the footprint, so one pair of
renders gives pixel footprints from 1/64 of a tile to 16 tiles. The macroscopic model's image is
uniform: f(ω_i, ω_o) E cos ϑ_i from the fitted PARAMS.json (the ``weave_bsstdf`` plugin reproduces
it within 1 %: tests/test_render_bsdf.py), and its render time is that of the plugin's swatch at the
same resolution and samples. Per footprint: the relative RMSE of the yarn-level image against the
model's, the same between two yarn-level renders of different seeds (/√2: the Monte Carlo floor),
the first with that noise taken out in quadrature (the yarns' pattern plus the fit's bias), and a
one-window SSIM (a perceptual measure: 1 where the images agree in mean, contrast and structure).

The footprint where the error reaches the floor of the fit's own bias is where the macroscopic model
suffices; as a viewing distance it is ``footprint / pixel angle`` (a 640-pixel image across 62°:
1.69 mrad per pixel).

Usage::

    .venv/bin/python bench/bench_closeup.py [--fabric wif_samples/plain.wif] [--params PARAMS.json] [--spp 64]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
RESOLUTION = 128
FILMS = (2, 16)
LIGHT = (60.0, 0.0)   # elevation, azimuth (deg): polar 30°
CAMERA = (50.0, 0.0)  # on the back; azimuth 0 keeps the film on whole tiles
PIXEL_ANGLE = math.radians(62.0) / 640  # the curtain scene's camera


def ssim_one_window(x, y, dynamic_range):
    """SSIM of two images over one window (the whole image)."""
    c1, c2 = (0.01 * dynamic_range) ** 2, (0.03 * dynamic_range) ** 2
    mx, my = x.mean(), y.mean()
    vx, vy = x.var(), y.var()
    cov = ((x - mx) * (y - my)).mean()
    return float((2 * mx * my + c1) * (2 * cov + c2) / ((mx * mx + my * my + c1) * (vx + vy + c2)))


def blocks(image, k):
    """k × k block means (the same film at k times the pixel footprint)."""
    n = image.shape[0] // k
    return image[: n * k, : n * k].reshape(n, k, n, k).mean(axis=(1, 3))


def fitted_params(fabric: Path, params: Path | None, tmp: Path) -> Path:
    """The given PARAMS.json, or the auto fit of a fresh sweep of ``fabric`` at 3 %."""
    if params:
        return params
    import fit
    import sim

    sweep = sim.simulate_draft(fabric, rel_error=0.03, seed=0)
    files = sweep.write(tmp / "sweep.csv", exr=False)
    result = fit.fit_sweep(files["csv"], model="auto")
    result.write(tmp / "params.json")
    return tmp / "params.json"


def swatch_arguments(description: str) -> argparse.ArgumentParser:
    """The options of the swatch benchmarks (this one and bench_swatch.py)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--fabric", type=Path, default=REPO / "wif_samples" / "plain.wif")
    p.add_argument("--params", type=Path, help="a transmission fit of the fabric (default: simulate and fit)")
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--variant", default=None)
    p.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    return p


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    args = swatch_arguments(__doc__.splitlines()[0]).parse_args(argv)

    from sim.variant import set_variant

    mi = set_variant(args.variant)
    from bench.results_io import machine, write_records
    from weave_sim.render.yarn_level import build_volpath_scene, emitter_to_world, sensor_to_world
    from fit.models import get_model
    from weave_sim.render import register
    from weave_sim.render.scenes import swatch_scene
    from sim.pipeline import prepare_fabric
    from weave.frame import direction

    register()
    load = os.getloadavg()[0]
    light, camera = direction(*LIGHT), direction(*CAMERA, back=True)
    with tempfile.TemporaryDirectory() as tmp:
        params = fitted_params(args.fabric, args.params, Path(tmp))
        doc = json.loads(params.read_text())
        model = get_model(doc["model"])
        values = {k: v["value"] for k, v in doc["parameters"].items()}
        f_model = float(model.evaluate(model.pack(values), light[None], camera[None])[0])
        fabric = prepare_fabric(args.fabric, variant=args.variant)
        tile_mm = float(max(fabric.tile.period))
        renders, seconds = {}, {}
        for film in FILMS:
            vs = build_volpath_scene(fabric.tile, fabric.optics, film_tiles=film, resolution=RESOLUTION)
            vs.params["sensor.to_world"] = sensor_to_world(mi, camera, vs.period, film, vs.centre)
            vs.params["light.to_world"] = emitter_to_world(mi, light)
            vs.params.update()
            mi.render(vs.scene, spp=1)  # compile
            images = []
            for seed in (1, 2):
                t0 = time.perf_counter()
                images.append(np.array(mi.render(vs.scene, seed=seed, spp=args.spp), dtype=float)[:, :, 0])
                seconds[film] = time.perf_counter() - t0
            renders[film] = images
        spec = {"type": "weave_bsstdf", "transmission": str(params)}
        scene = mi.load_dict(swatch_scene(mi, spec, light, camera, size=RESOLUTION, spp=args.spp))
        mi.render(scene)
        t0 = time.perf_counter()
        plugin_image = np.array(mi.render(scene, seed=3), dtype=float)
        plugin_seconds = time.perf_counter() - t0
    model_value = f_model * light[2]  # E = 1
    rows = []
    for film, (a, b) in renders.items():
        base = film / RESOLUTION  # tiles per pixel
        for k in ((1, 2, 4) if film == FILMS[0] else (1, 2, 4, 8, 16, 32, 64, 128)):  # film 2 below 1/8 tile
            ya, yb = blocks(a, k), blocks(b, k)
            mean = 0.5 * (ya.mean() + yb.mean())
            rows.append({
                "tiles_per_pixel": base * k, "film_tiles": film, "block": k,
                "distance_m_at_640px_62deg": base * k * tile_mm / 1000.0 / PIXEL_ANGLE,
                "rel_rmse_model": float(np.sqrt(np.mean((ya - model_value) ** 2)) / mean),
                "rel_rmse_seeds": float(np.sqrt(np.mean((ya - yb) ** 2) / 2.0) / mean),
                "rel_rmse_model_noise_free": float(np.sqrt(max(0.0, np.mean((ya - model_value) ** 2)
                                                               - np.mean((ya - yb) ** 2) / 2.0)) / mean),
                "ssim_model": ssim_one_window(ya, np.full_like(ya, model_value), float(a.max())),
                "yarn_mean_f": float(mean / light[2]), "model_f": f_model,
                "volpath_seconds": seconds[film], "plugin_seconds": plugin_seconds,
                "plugin_mean_f": float(plugin_image.mean() / light[2]), "spp": args.spp,
                "load": load, "machine": machine()})
    rows.sort(key=lambda r: r["tiles_per_pixel"])
    for r in rows:
        print(f"{r['tiles_per_pixel']:8.4f} tiles/pixel ({r['distance_m_at_640px_62deg']:6.2f} m): rel. RMSE vs model "
              f"{r['rel_rmse_model']:.3f} (seed-to-seed {r['rel_rmse_seeds']:.3f}; noise taken out "
              f"{r['rel_rmse_model_noise_free']:.3f}), SSIM {r['ssim_model']:.3f}")
    print(f"f: yarn-level {rows[-1]['yarn_mean_f']:.4f} sr^-1, model {f_model:.4f}, plugin render "
          f"{rows[0]['plugin_mean_f']:.4f}; time per {RESOLUTION}^2 image at {args.spp} spp: volpath "
          f"{seconds[FILMS[0]]:.2f} / {seconds[FILMS[1]]:.2f} s, plugin {plugin_seconds:.3f} s (load {load:.1f})")
    write_records(args.out / "bench_closeup.csv", rows, float_format=".5g")
    chart(rows, args.out / "bench_closeup.png", tile_mm)
    return 0


def chart(rows, path: Path, tile_mm: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from weave.atomic import write_bytes

    x = [r["tiles_per_pixel"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.loglog(x, [r["rel_rmse_model"] for r in rows], "o-", label="yarn-level vs fitted model (rel. RMSE)")
    ax.loglog(x, [r["rel_rmse_model_noise_free"] for r in rows], "o:", color="C0", alpha=0.6,
              label="the same, Monte Carlo noise taken out")
    ax.loglog(x, [r["rel_rmse_seeds"] for r in rows], "s--", color="grey", label="yarn-level, seed to seed (MC floor)")
    ax.loglog(x, [max(1e-4, 1 - r["ssim_model"]) for r in rows], "^:", label="1 − SSIM (one window)")
    ax.set_xlabel(f"pixel footprint, tiles (tile {tile_mm:.2g} mm)")
    ax.set_ylabel("image error")
    top = ax.secondary_xaxis("top", functions=(lambda t: t * tile_mm / 1000 / PIXEL_ANGLE,
                                                lambda d: d * PIXEL_ANGLE * 1000 / tile_mm))
    top.set_xlabel("viewing distance, m (640 px across 62°)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    write_bytes(path, buffer.getvalue())


if __name__ == "__main__":
    raise SystemExit(main())
