"""The calibration's figure: the measurement against the calibrated twin and the baselines, block by block.

In the style of the paper's figures, drawn from the calibration's per-point table (:attr:`CalibrationResult.points`,
CALIBRATED.points.csv), so that every block the measurement holds is drawn alike:

- one row of panels per measured block (``front T``, ``front R``, ``back T``, ``back R``: the faces, and whether the
  block was trained on or predicted), one column per incidence (the normal, the highest training incidence and the
  highest held-out one): the BSDF in the plane of incidence against the signed exit angle from the normal
  (positive towards the straight-through direction in T, the mirror direction in R), log scale; the measurement
  as dots, the twin as a line, each baseline as a dashed line;
- the hemispherical T and R per incidence (Σ_o Λ_o f over the outgoing patches, the mean over a ring's lights),
  measured, twin and baselines, each face, with the ±10 % band of the goal;
- the optimiser's trace (the objective against the evaluations, by stage).
"""

from __future__ import annotations

import numpy as np

#: The per-point table's columns that are not a model's values (:func:`weave_sim.twin.scores.point_table`).
POINT_COLUMNS = ("side", "block", "light_incidence_deg", "light_azimuth_deg", "incident_patch",
                 "camera_elevation_deg", "camera_azimuth_deg", "outgoing_patch", "part", "set", "measured", "twin")
#: The blocks in the order the figure draws them (names as the table's ``block`` column writes them).
BLOCK_ORDER = ("front T", "front R", "back T", "back R")
#: How each model is drawn: the twin and up to three baselines (others cycle the last styles).
STYLES = {"twin": dict(color="#c0392b", lw=1.8, ls="-"), "lambertian": dict(color="#7f8c8d", lw=1.1, ls="--"),
          "woven-shade": dict(color="#2874a6", lw=1.1, ls="--"), "two-lobe": dict(color="#229954", lw=1.1, ls="-.")}


def baseline_names(points: list) -> list:
    """The baselines the per-point table has a column for, in its order."""
    return [k for k in (points[0] if points else {}) if k not in POINT_COLUMNS]


def blocks_of(points: list) -> list:
    """The blocks in the table, in :data:`BLOCK_ORDER` (others after it, as found)."""
    found = list(dict.fromkeys(r["block"] for r in points))
    return sorted(found, key=lambda b: BLOCK_ORDER.index(b) if b in BLOCK_ORDER else len(BLOCK_ORDER))


def _wrap(deg):
    return (np.asarray(deg, dtype=float) + 180.0) % 360.0 - 180.0


def profile(points: list, block: str, incidence: float, models=("measured", "twin")) -> dict:
    """The profile in the plane of incidence of one light of ``block`` at ``incidence`` (degrees): the light of that
    ring whose azimuth lies nearest 0° or 180° (on the measurement's axes); per camera elevation ring the camera
    nearest the plane on each side of the normal. Returns ``{"x": signed exit angle from the normal, degrees
    (positive towards the straight-through or mirror direction, whose azimuth is the light's + 180°), sorted,
    "light_azimuth_deg": the light's, model: values}`` for ``models`` (columns of the table)."""
    rows = [r for r in points if r["block"] == block and abs(r["light_incidence_deg"] - incidence) < 1e-6]
    if not rows:
        return {"x": np.zeros(0), "light_azimuth_deg": None, **{m: np.zeros(0) for m in models}}
    azimuths = np.unique([r["light_azimuth_deg"] for r in rows])
    light_az = float(azimuths[np.argmin(np.abs(_wrap(2.0 * azimuths)))])  # nearest an axis (0° or 180°)
    rows = [r for r in rows if r["light_azimuth_deg"] == light_az]
    elevation = np.array([r["camera_elevation_deg"] for r in rows])
    offset = _wrap(np.array([r["camera_azimuth_deg"] for r in rows]) - light_az - 180.0)  # 0: forward
    chosen = []
    for e in np.unique(elevation):
        ring = np.flatnonzero(elevation == e)
        if e >= 90.0 - 1e-6:  # the normal: one camera, on the plane
            chosen.append((0.0, ring[0]))
            continue
        forward = ring[np.argmin(np.abs(offset[ring]))]
        backward = ring[np.argmin(np.abs(_wrap(offset[ring] - 180.0)))]
        chosen += [(90.0 - e, forward), (-(90.0 - e), backward)]
    chosen.sort()
    return {"x": np.array([x for x, _ in chosen]), "light_azimuth_deg": light_az,
            **{m: np.array([float(rows[k][m]) for _, k in chosen]) for m in models}}


def hemispherical(points: list, block: str, lam: np.ndarray, models=("measured", "twin")) -> dict:
    """Σ_o Λ_o f(o, i) per light of ``block`` from the table (``lam``: Λ of each outgoing patch, the table's
    ``outgoing_patch``), the mean over each incidence ring's lights: ``{"incidence_deg": (k,), model: (k,)}``
    (NaN where a model has no value at some point of the ring)."""
    rows = [r for r in points if r["block"] == block]
    lights = {}
    for r in rows:
        lights.setdefault((r["light_incidence_deg"], r["light_azimuth_deg"]), []).append(r)
    per_light = {key: {m: sum(lam[int(r["outgoing_patch"])] * float(r[m]) for r in group) for m in models}
                 for key, group in lights.items()}
    rings = sorted({inc for inc, _ in per_light})
    out = {"incidence_deg": np.array(rings, dtype=float)}
    for m in models:
        out[m] = np.array([np.mean([v[m] for (inc, _), v in per_light.items() if inc == ring]) for ring in rings])
    return out


def _incidences(points: list, train_max: float) -> list:
    """The normal, the highest training incidence and the highest held-out one (those the table has)."""
    rings = sorted({r["light_incidence_deg"] for r in points})
    train = [x for x in rings if x <= train_max + 1e-9]
    held = [x for x in rings if x > train_max + 1e-9]
    return list(dict.fromkeys([rings[0], *(train[-1:]), *(held[-1:])]))


def _block_role(points: list, block: str) -> str:
    sets = {r["set"] for r in points if r["block"] == block}
    return "predicted" if sets <= {"predicted", "reflection"} else "trained"


def plot_points(points: list, path, *, train_max: float, lam: np.ndarray | None = None, trace=(), title: str = "",
                subtitle: str = "") -> None:
    """Write the figure (module docstring) of a per-point table ``points`` to ``path`` (PNG): ``lam`` the outgoing
    patches' Λ (None: a sweep, no hemispherical panels), ``trace`` the optimiser's (None or empty: no panel)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks, baselines = blocks_of(points), baseline_names(points)
    models = ["twin", *baselines]
    incidences = _incidences(points, train_max)
    ncols = max(len(incidences), 3)
    fig = plt.figure(figsize=(4.2 * ncols, 3.0 * (len(blocks) + 1) + 1.0))
    grid = fig.add_gridspec(len(blocks) + 1, ncols, hspace=0.5, wspace=0.25)
    handles = None
    for row, block in enumerate(blocks):
        for col, inc in enumerate(incidences):
            ax = fig.add_subplot(grid[row, col])
            found = profile(points, block, inc, ("measured", *models))
            if found["x"].size:
                ax.semilogy(found["x"], np.where(found["measured"] > 0, found["measured"], np.nan), "o", color="k",
                            ms=3.5, label="measured", zorder=3)
                for name in models:
                    ax.semilogy(found["x"], np.where(found[name] > 0, found[name], np.nan), label=name,
                                **STYLES.get(name, dict(lw=1.0, ls=":")))
            held = " (held out)" if inc > train_max + 1e-9 else ""
            azimuth = found["light_azimuth_deg"]
            ax.set_title(f"{block}, incidence {inc:g}°{held}" + (f", azimuth {azimuth:g}°" if azimuth is not None
                                                                  else ""), fontsize=9)
            ax.set_xlim(-90, 90)
            ax.set_xticks([-90, -60, -30, 0, 30, 60, 90])
            ax.tick_params(which="both", labelsize=7)
            ax.grid(True, which="major", color="0.9", lw=0.6)
            if col == 0:
                ax.set_ylabel(f"{block} ({_block_role(points, block)})\nBSDF, sr⁻¹", fontsize=8)
            if row == len(blocks) - 1:
                ax.set_xlabel("exit angle, ° (+: forward)", fontsize=8)
            if handles is None and found["x"].size:
                handles = ax.get_legend_handles_labels()
    bottom = len(blocks)
    if lam is not None:
        for col, side in enumerate(("T", "R")):
            ax = fig.add_subplot(grid[bottom, col])
            for block in [b for b in blocks if b.endswith(side)]:
                face_style = "-" if block.startswith("front") else ":"
                hemi = hemispherical(points, block, lam, ("measured", *models))
                inc = hemi["incidence_deg"]
                ax.fill_between(inc, 0.9 * hemi["measured"], 1.1 * hemi["measured"], color="0.9", lw=0)
                ax.plot(inc, hemi["measured"], "o", color="k", ms=4, mfc="k" if face_style == "-" else "w",
                        label=f"{block} measured")
                for name in models:
                    style = {**STYLES.get(name, dict(lw=1.0)), "ls": face_style}
                    ax.plot(inc, hemi[name], label=f"{block} {name}", **style)
            ax.axvline(train_max, color="0.5", ls=":", lw=0.8)
            ax.set_xlabel("incidence, ° (training | held out)", fontsize=8)
            ax.set_ylabel(f"hemispherical {side}", fontsize=8)
            ax.tick_params(which="both", labelsize=7)
            ax.set_title(f"hemispherical {side} (back dotted; band ±10 %)", fontsize=9)
    if trace:
        ax = fig.add_subplot(grid[bottom, ncols - 1])
        for stage in dict.fromkeys(t["stage"] for t in trace):
            rows = [t for t in trace if t["stage"] == stage]
            ax.semilogy([t["evaluation"] for t in rows], [t["loss"] for t in rows], ".", ms=3,
                        label=f"{stage} ({rows[0]['walks']} walks)")
        ax.set_xlabel("evaluation", fontsize=8)
        ax.set_ylabel("loss", fontsize=8)
        ax.tick_params(which="both", labelsize=7)
        ax.set_title("optimiser trace", fontsize=9)
        ax.legend(fontsize=6, frameon=False)
    if handles:
        fig.legend(*handles, loc="upper center", ncol=len(handles[0]), frameon=False, fontsize=9,
                   bbox_to_anchor=(0.5, 0.955))
    fig.suptitle(title + (f"\n{subtitle}" if subtitle else ""), fontsize=11, y=1.0)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _figures(result) -> str:
    """The headline figures: log₁₀ RMS train / held out / reflection, and each baseline's held-out figure."""
    parts = []
    for key in ("train", "held_out", "reflection"):
        value = (result.metrics.get(key) or {}).get("log10_rms")
        if value is not None:
            parts.append(f"{key.replace('_', '-')} {value:.3f}")
    text = "twin log₁₀ RMS " + ", ".join(parts)
    held = {name: (entry["metrics"].get("held_out") or {}).get("log10_rms") for name, entry in result.baselines.items()}
    if any(v is not None for v in held.values()):
        text += "; held out, baselines: " + ", ".join(f"{k} {v:.3f}" for k, v in held.items() if v is not None)
    return text


def plot_calibration(result, path, title: str = "") -> None:
    """Write the figure of a :class:`weave_sim.twin.calibrate.CalibrationResult` to ``path`` (PNG)."""
    plot_points(result.points, path, train_max=result.settings.train_max_deg,
                lam=result.measurement.projected_solid_angle, trace=result.trace, title=title or "calibration",
                subtitle=_figures(result))
