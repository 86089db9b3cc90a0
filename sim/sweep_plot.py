"""The paper-style figure of a sweep: log10 BSSTDF against camera elevation.

One panel per light elevation (columns) and side (rows), one curve per light azimuth
(and camera azimuth, when the preset has several), as in the paper's Figs. 6-8.
Saturated points (``clipped``) are marked with crosses.
"""

from __future__ import annotations

import numpy as np

from weave.atomic import atomic_path


def plot_sweep(columns: dict, path, *, title: str = "", dpi: int = 120) -> None:
    """Write the figure of a sweep table as PNG, atomically.

    Parameters
    ----------
    columns : dict of str -> (n,) array
        A sweep table (:attr:`sim.sweep.SweepResult.columns` or :func:`sim.sweepfile.read_sweep_csv`).
    path : path
        The PNG to write.
    title : str
    dpi : int
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    side = np.asarray(columns["side"])
    light_el = np.asarray(columns["light_elevation_deg"])
    light_az = np.asarray(columns["light_azimuth_deg"])
    cam_el = np.asarray(columns["camera_elevation_deg"])
    cam_az = np.asarray(columns["camera_azimuth_deg"])
    value = np.asarray(columns["bsstdf"], dtype=float)
    clipped = np.asarray(columns.get("clipped", np.zeros(len(value), dtype=bool)), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_value = np.where(value > 0, np.log10(value), np.nan)

    sides = [s for s in ("T", "R") if np.any(side == s)]
    elevations = np.unique(light_el)
    azimuths = np.unique(light_az)
    cam_azimuths = np.unique(cam_az)
    colours = plt.get_cmap("hsv")(np.linspace(0, 1, len(azimuths), endpoint=False))
    fig, axes = plt.subplots(len(sides), len(elevations), figsize=(3.2 * len(elevations), 3.0 * len(sides)),
                             sharex=True, sharey="row", squeeze=False)
    for r, s in enumerate(sides):
        for c, el in enumerate(elevations):
            ax = axes[r, c]
            for colour, az in zip(colours, azimuths):
                for caz in cam_azimuths:
                    rows = (side == s) & (light_el == el) & (light_az == az) & (cam_az == caz)
                    order = np.argsort(cam_el[rows])
                    x, y = cam_el[rows][order], log_value[rows][order]
                    label = f"θL={az:g}°" + (f", θC={caz:g}°" if len(cam_azimuths) > 1 else "")
                    ax.plot(x, y, color=colour, lw=1.2, label=label if (r, c) == (0, 0) else None)
                    hit = clipped[rows][order]
                    if hit.any():
                        ax.plot(x[hit], y[hit], "x", color=colour, ms=4)
            ax.set_title(f"{'transmission' if s == 'T' else 'reflection'}, φL={el:g}°", fontsize=9)
            ax.grid(alpha=0.3)
            if r == len(sides) - 1:
                ax.set_xlabel("camera elevation φC (°)")
            if c == 0:
                ax.set_ylabel("log10 BSSTDF (sr⁻¹)")
    fig.legend(loc="center right", fontsize=7, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
    finally:
        plt.close(fig)
