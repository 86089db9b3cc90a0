"""Data against fit, in the paper's Fig. 6/10 style: log₁₀ BSSTDF against camera elevation,
one panel per light elevation, a few light azimuths per panel."""

from __future__ import annotations

import numpy as np

from fit.arcs import angle_difference_deg, camera_arc
from fit.sweep_data import SweepData
from weave.atomic import atomic_path

AZIMUTHS_SHOWN = (180.0, 150.0, 90.0, 0.0)
"""Light azimuths drawn (180° puts the straight-through direction on a camera arc at azimuth 0)."""


def plot_fit(data: SweepData, prediction, path, title: str = "") -> None:
    """Write a PNG of ``data`` (markers) and ``prediction`` (lines), both sr⁻¹, to ``path`` atomically.

    Only points on the main camera arc (:func:`fit.arcs.camera_arc`) are drawn, so each curve
    is one camera arc.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prediction = np.asarray(prediction, dtype=float)
    on_arc = camera_arc(data)
    elevations = np.unique(data.light_elevation_deg[on_arc])
    fig, axes = plt.subplots(1, len(elevations), figsize=(3.2 * len(elevations), 3.4), sharey=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, elev in zip(axes[0], elevations):
        in_panel = camera_arc(data, light_elevation_deg=elev)
        available = np.unique(data.light_azimuth_deg[in_panel])
        chosen = {float(available[np.argmin(np.abs(angle_difference_deg(available, a)))]) for a in AZIMUTHS_SHOWN}
        for k, az in enumerate(sorted(chosen)):
            sel = camera_arc(data, light_elevation_deg=elev, light_azimuth_deg=az)
            order = np.argsort(data.camera_elevation_deg[sel])
            x = data.camera_elevation_deg[sel][order]
            with np.errstate(divide="ignore"):
                ax.plot(x, np.log10(data.value[sel][order]), "o", ms=2.5, color=colours[k % len(colours)],
                        label=f"data θ_L={az:g}°")
                ax.plot(x, np.log10(prediction[sel][order]), "-", lw=1.2, color=colours[k % len(colours)],
                        label=f"fit θ_L={az:g}°")
        ax.set_title(f"light elevation {elev:g}°")
        ax.set_xlabel("camera elevation (deg)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"log10 BSSTDF ({data.side}), sr$^{{-1}}$")
    axes[0][-1].legend(fontsize=6, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
