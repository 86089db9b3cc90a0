"""The calibration's figure: measured against calibrated-simulated profiles, energy, optimiser trace.

Profiles in the style of the paper's figures: the BSSTDF in the plane of incidence against the
signed exit angle (positive towards the straight-through direction), log scale, for a light of
each incidence ring (training rings solid, held-out rings dashed); the hemispherical
transmittance per incidence; and the objective against the evaluations, by stage.
"""

from __future__ import annotations

import numpy as np

from weave.frame import polar_deg
from weave_sim.twin.calibrate import CalibrationResult


def _profile(result: CalibrationResult, light: int):
    """(signed exit angle deg, measured, simulated, stderr) in the plane of incidence of ``light``."""
    side = result.measurement.transmission
    pred = result.final["prediction"]["T"]
    sel = side.light_index == light
    out = side.data.outgoing[sel]
    incident = result.measurement.lights[light]
    straight = -incident
    polar = polar_deg(out)
    az_s = np.arctan2(straight[1], straight[0]) if np.hypot(straight[0], straight[1]) > 1e-9 else 0.0
    az = np.arctan2(out[:, 1], out[:, 0])
    delta = np.degrees(np.angle(np.exp(1j * (az - az_s))))
    along = (np.abs(delta) < 1.0) | (np.abs(np.abs(delta) - 180.0) < 1.0) | (polar < 1e-6)
    x = np.where(np.abs(delta) < 90.0, polar, -polar)[along]
    order = np.argsort(x)
    return (x[order], side.data.value[sel][along][order], pred.value[sel][along][order],
            pred.stderr[sel][along][order])


def plot_calibration(result: CalibrationResult, path, title: str = "") -> None:
    """Write the figure to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = result.measurement
    rings = np.unique(np.round(m.incidence_deg, 6))
    train_max = result.settings.train_max_deg
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), gridspec_kw={"width_ratios": [2.2, 1, 1.2]})
    ax = axes[0]
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(rings)))
    for colour, inc in zip(colours, rings):
        light = int(np.flatnonzero(np.isclose(m.incidence_deg, inc))[0])  # the ring's first azimuth
        x, measured, simulated, err = _profile(result, light)
        style = "-" if inc <= train_max + 1e-9 else "--"
        ax.semilogy(x, measured, "o", color=colour, ms=3.5, label=f"{inc:g}° measured")
        ax.semilogy(x, np.maximum(simulated, 1e-6), style, color=colour, lw=1.2,
                    label=f"{inc:g}° simulated" + ("" if inc <= train_max + 1e-9 else " (held out)"))
    ax.set_xlabel("exit angle in the plane of incidence, degrees (+: towards straight through)")
    ax.set_ylabel("BSSTDF, sr⁻¹")
    ax.legend(fontsize=6, ncol=2)
    ax.set_title("profiles: measured (dots) against the calibrated twin (lines)", fontsize=9)

    ax = axes[1]
    hemi = result.hemispherical.get("T", {})
    if hemi:
        inc = np.array([float(k) for k in hemi])
        ax.plot(inc, [v["measured"] for v in hemi.values()], "ko", label="measured")
        ax.plot(inc, [v["simulated"] for v in hemi.values()], "r-s", ms=4, label="simulated")
        ax.fill_between(inc, [0.9 * v["measured"] for v in hemi.values()],
                        [1.1 * v["measured"] for v in hemi.values()], color="0.85", label="±10 %")
        ax.axvline(train_max, color="0.5", ls=":", lw=0.8)
        ax.legend(fontsize=7)
    ax.set_xlabel("incidence, degrees")
    ax.set_ylabel("hemispherical transmittance")
    ax.set_title("energy (training | held out)", fontsize=9)

    ax = axes[2]
    for stage in dict.fromkeys(t["stage"] for t in result.trace):
        rows = [t for t in result.trace if t["stage"] == stage]
        ax.semilogy([t["evaluation"] for t in rows], [t["loss"] for t in rows], ".", label=f"{stage} "
                    f"({rows[0]['walks']} walks)")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("loss (½ mean square of log₁₀ residuals + energy)")
    ax.legend(fontsize=7)
    ax.set_title(f"optimiser trace: {result.stopped}", fontsize=9)
    train = result.metrics.get("train", {}).get("log10_rms")
    held = result.metrics.get("held_out", {}).get("log10_rms")
    figures = f"log₁₀ RMS train {train:.3f}" + (f", held out {held:.3f}" if held is not None else "")
    fig.suptitle(f"{title}  {figures}" if title else figures, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
