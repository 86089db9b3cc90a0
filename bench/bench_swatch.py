"""The swatch at viewing distances either side of the close-up threshold: what ``render`` chooses, and its cost.

``weave_sim.render.swatch.render_swatch`` of the plain sample's transmission fit at four distances, each with
``close_up=True`` (the yarn-level cloth where a pixel covers less than half a tile, the fitted model
elsewhere) and with ``close_up=False`` (the model throughout), 320 × 240 at 64 spp: the level each
chose and why, the render times of both in the same run, the mean radiance of both (their ratio
is the fit's bias at this configuration, plus the yarn level's Monte Carlo noise), and a montage
of the images (``bench/results/bench_swatch.png``, each PNG exposed by its own mean).

Usage::

    .venv/bin/python bench/bench_swatch.py [--fabric wif_samples/plain.wif] [--params PARAMS.json] [--spp 64]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DISTANCES_M = (0.01, 0.04, 0.15, 0.6)
RESOLUTION = (320, 240)


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    from bench.bench_closeup import fitted_params, swatch_arguments

    args = swatch_arguments(__doc__.splitlines()[0]).parse_args(argv)
    from bench.results_io import machine, write_records
    from weave_sim.render.swatch import render_swatch

    rows, images = [], []
    with tempfile.TemporaryDirectory() as tmp:
        params = fitted_params(args.fabric, args.params, Path(tmp))
        for distance in DISTANCES_M:
            for close_up in (True, False):
                load = os.getloadavg()[0]
                out = Path(tmp) / f"swatch_{distance}_{close_up}.png"
                t0 = time.perf_counter()
                result = render_swatch(out, params, fabric=args.fabric, distance_m=distance, close_up=close_up,
                                       resolution=RESOLUTION, spp=args.spp, variant=args.variant)
                seconds = time.perf_counter() - t0
                rows.append({"distance_m": distance, "close_up": close_up, "level": result.level,
                             "tiles_per_pixel": result.tiles_per_pixel, "seconds": seconds,
                             "render_seconds": result.seconds["render"], "triangles": result.triangles,
                             "mean_radiance": result.mean_radiance, "spp": args.spp, "load": load,
                             "machine": machine(), "reason": result.reason})
                print(f"{distance:5.2f} m, close_up={close_up!s:5}: {result.level:5} ({result.tiles_per_pixel:.3g} "
                      f"tiles/pixel), {seconds:5.1f} s, mean radiance {result.mean_radiance:.4g}; load {load:.1f}",
                      flush=True)
                if close_up:
                    from PIL import Image

                    images.append((distance, result, Image.open(out).copy()))
    write_records(args.out / "bench_swatch.csv", rows, float_format=".5g")
    montage(images, args.out / "bench_swatch.png")
    return 0


def montage(images, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(images), figsize=(3.2 * len(images), 2.9))
    for ax, (distance, result, image) in zip(axes, images):
        ax.imshow(image)
        ax.set_axis_off()
        ax.set_title(f"{distance:g} m: {'yarns' if result.level == 'yarns' else 'fitted model'}\n"
                     f"{result.tiles_per_pixel:.2g} tiles/pixel, {result.seconds['render']:.1f} s", fontsize=9)
    fig.suptitle("weave-sim render --scene swatch --close-up (320×240, each exposed by its mean)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
