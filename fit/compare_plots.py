"""Figures of a :class:`fit.compare.Comparison`, on the common layout (OGM-3 by default).

* :func:`plot_profiles` — the paper's Fig. 6/7: log₁₀ BSSTDF against camera elevation,
  one panel per light elevation, light azimuth 180° (the straight-through direction on
  the camera arc), both data sets (markers) and both fits (lines) overlaid.
* :func:`plot_polar` — the paper's Fig. 10: each fit against its data in the principal
  plane, polar angle = camera angle from the back normal (positive on the
  straight-through side, light azimuth 180°; negative on the light's side, light
  azimuth 0°), radius = log₁₀ BSSTDF above the plot's floor.
* :func:`plot_residuals` — heat maps of log₁₀(fit / data) over (light direction ×
  camera elevation): each data set against its own fit and against the other's.

All write PNG whole or not at all; :func:`residual_grid` is the heat maps' data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fit.arcs import camera_arc
from fit.sweep_data import SweepData
from weave.atomic import atomic_path

COLOURS = {"A": "tab:blue", "B": "tab:orange"}
PRINCIPAL_AZIMUTH = 180.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _arc(data, light_elevation, light_azimuth):
    """Indices of the main camera arc for one light direction, sorted by camera elevation."""
    idx = np.flatnonzero(camera_arc(data, light_elevation, light_azimuth))
    return idx[np.argsort(data.camera_elevation_deg[idx])]


def _elevations(comparison):
    return np.unique(np.concatenate([comparison.a.layout.light_elevation_deg, comparison.b.layout.light_elevation_deg]))


def _log(values):
    """log₁₀ of positive values, NaN elsewhere (not drawn)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(values > 0, np.log10(values), np.nan)


def _save(fig, path):
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    _pyplot().close(fig)


def _predictions(comparison) -> dict:
    """(fit label, data label) -> prediction on that data set's layout, sr⁻¹."""
    return {(f.label, d.label): f.fit.predict(d.layout) for f in (comparison.a, comparison.b)
            for d in (comparison.a, comparison.b)}


def plot_profiles(comparison, path) -> None:
    """Fig. 6/7 style profiles (see the module docstring)."""
    plt = _pyplot()
    elevations = _elevations(comparison)
    predictions = _predictions(comparison)
    fig, axes = plt.subplots(1, len(elevations), figsize=(3.3 * len(elevations), 3.8), sharey=True, squeeze=False)
    for ax, elev in zip(axes[0], elevations):
        for d in (comparison.a, comparison.b):
            idx = _arc(d.layout, elev, PRINCIPAL_AZIMUTH)
            if idx.size == 0:
                continue
            x = d.layout.camera_elevation_deg[idx]
            ax.plot(x, _log(d.layout.value[idx]), "o", ms=3, color=COLOURS[d.label], label=f"data {d.name}")
            for f, style in ((comparison.a, "-"), (comparison.b, "--")):
                ax.plot(x, _log(predictions[(f.label, d.label)][idx]), style, color=COLOURS[f.label], lw=1,
                        label=f"fit {f.label} at {d.label}'s points")
        ax.set_title(f"light elevation {elev:g}°", fontsize=9)
        ax.set_xlabel("camera elevation (°)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("log₁₀ BSSTDF (sr⁻¹)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.suptitle(f"{comparison.model}: light azimuth {PRINCIPAL_AZIMUTH:g}° (straight-through on the arc)", fontsize=9)
    fig.tight_layout(rect=(0, 0.14, 1, 0.95))
    _save(fig, path)


def plot_polar(comparison, path) -> None:
    """Fig. 10 style polar plots of each fit against its data (see the module docstring)."""
    plt = _pyplot()
    elevations = _elevations(comparison)
    predictions = _predictions(comparison)
    curves = []  # (axis index, data label, signed angle, data, fit)
    for k, elev in enumerate(elevations):
        for d in (comparison.a, comparison.b):
            for light_azimuth, sign in ((PRINCIPAL_AZIMUTH, 1.0), (0.0, -1.0)):
                idx = _arc(d.layout, elev, light_azimuth)
                if idx.size:
                    angle = sign * np.radians(90.0 - d.layout.camera_elevation_deg[idx])
                    curves.append((k, d.label, angle, _log(d.layout.value[idx]),
                                   _log(predictions[(d.label, d.label)][idx])))
    finite = np.concatenate([np.concatenate([c[3], c[4]]) for c in curves]) if curves else np.zeros(1)
    floor = np.floor(np.nanmin(finite[np.isfinite(finite)])) if np.isfinite(finite).any() else 0.0
    fig, axes = plt.subplots(1, len(elevations), figsize=(3.3 * len(elevations), 3.6),
                             subplot_kw={"projection": "polar"}, squeeze=False)
    for ax, elev in zip(axes[0], elevations):
        ax.set_theta_zero_location("S")
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
        ax.set_title(f"light elevation {elev:g}°", fontsize=9)
    for k, label, angle, data, fit in curves:
        order = np.argsort(angle)
        ax = axes[0][k]
        ax.plot(angle[order], (data - floor)[order], "o", ms=2.5, color=COLOURS[label])
        ax.plot(angle[order], (fit - floor)[order], "-", lw=1, color=COLOURS[label])
    fig.suptitle(f"{comparison.model}: each fit (line) on its data (dots); radius log₁₀ BSSTDF − ({floor:g}); "
                 "A blue, B orange; + side: straight through", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    _save(fig, path)


def plot_residuals(comparison, path) -> None:
    """Heat maps of log₁₀(fit / data) (see the module docstring)."""
    plt = _pyplot()
    predictions = _predictions(comparison)
    fig, axes = plt.subplots(2, 2, figsize=(10, 8), squeeze=False)
    image = None
    for r, d in enumerate((comparison.a, comparison.b)):
        for c, f in enumerate((d, comparison.b if d is comparison.a else comparison.a)):
            grid, lights, cameras = residual_grid(d.layout, predictions[(f.label, d.label)])
            ax = axes[r][c]
            image = ax.imshow(grid, aspect="auto", cmap="RdBu_r", vmin=-0.5, vmax=0.5, interpolation="nearest",
                              extent=(cameras[0], cameras[-1], len(lights) - 0.5, -0.5))
            ticks = np.flatnonzero(np.r_[True, np.diff(lights[:, 0]) != 0])
            ax.set_yticks(ticks, [f"φ_L {lights[t, 0]:g}°" for t in ticks], fontsize=7)
            ax.set_xlabel("camera elevation (°)")
            ax.set_title(f"fit {f.label} on data {d.label} ({Path(d.path).name[:40]})", fontsize=8)
    fig.subplots_adjust(hspace=0.35, right=0.85)
    fig.colorbar(image, ax=axes, shrink=0.8, label="log₁₀(fit / data)")
    fig.suptitle(f"{comparison.model}: residuals; rows: light elevation, then azimuth", fontsize=9)
    _save(fig, path)


def residual_grid(data: SweepData, prediction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """log₁₀(prediction / data) on a (light configuration × camera elevation) grid, for heat maps.

    Only points on the main camera arc (:func:`fit.arcs.camera_arc`) are used; cells
    without a positive value are NaN.

    Returns
    -------
    grid : (L, C) float
    lights : (L, 2) float
        (elevation, azimuth) of each row, degrees.
    cameras : (C,) float
        Camera elevations, degrees.
    """
    prediction = np.asarray(prediction, dtype=float)
    arc = camera_arc(data)
    lights, row = np.unique(np.stack([data.light_elevation_deg[arc], data.light_azimuth_deg[arc]], axis=1).round(6),
                            axis=0, return_inverse=True)
    cameras, col = np.unique(data.camera_elevation_deg[arc].round(6), return_inverse=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        residual = np.log10(prediction[arc] / data.value[arc])
    grid = np.full((len(lights), len(cameras)), np.nan)
    grid[row.ravel(), col.ravel()] = np.where(np.isfinite(residual), residual, np.nan)
    return grid, lights, cameras
