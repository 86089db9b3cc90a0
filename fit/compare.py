"""Two sweeps side by side: fit both, evaluate each fit on the other's data, tabulate, draw.

Inputs are any two of a simulated sweep CSV, a measured sweep CSV and a Klems BSDF XML
(:func:`fit.sources`-style dispatch on the suffix). Each is fitted in its own form —
a CSV on its points, a Klems file on its patch pairs (:func:`fit.klems.read_klems_sweep`,
patch-averaged by default, see ``klems_averaging``) — and each fit is then scored on
the *other* data set in that set's own form: the cross-validation between simulation
and measurement. For tables per light elevation and for the figures both data sets
are also put on one instrument layout (OGM-3 by default; a Klems file through
:func:`fit.resample.resample_klems`), where both fits are evaluated at the layout's
directions.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from fit.compare_plots import plot_polar, plot_profiles, plot_residuals
from fit.export import Record, table_markdown
from fit.fitting import fit_sweep
from fit.klems import read_klems, read_klems_sweep
from fit.metrics import metrics
from fit.objective import ObjectiveOptions
from fit.resample import resample_klems
from fit.sources import load_sweep
from fit.sweep_data import SweepData
from weave.atomic import write_text
from weave.errors import InputError


@dataclass
class Dataset:
    """One input of a comparison.

    Attributes
    ----------
    label : str
        ``"A"`` or ``"B"``.
    path : str
    data : SweepData
        As fitted (Klems: patch pairs).
    layout : SweepData
        On the common layout (CSV: the data themselves; Klems: resampled).
    fit : fit.result.FitResult
    """

    label: str
    path: str
    data: SweepData
    layout: SweepData
    fit: object

    @property
    def name(self) -> str:
        return f"{self.label}: {Path(self.path).name}"


@dataclass
class Comparison:
    """The result of :func:`compare`.

    Attributes
    ----------
    a, b : Dataset
    model : str
    cross : dict
        ``"A on B"`` and ``"B on A"``: metrics (:func:`fit.metrics.metrics`) of one data
        set's fit on the other's data, in that data's own form.
    layout_metrics : dict
        ``"fit X on data Y"`` -> metrics on the common layout, for all four pairs.
    """

    a: Dataset
    b: Dataset
    model: str
    cross: dict
    layout_metrics: dict

    def summary(self) -> dict:
        """JSON-ready record: both parameter sets with uncertainties and all metrics."""
        return {
            "model": self.model,
            "inputs": {d.label: {"file": d.path, "points": len(d.data), "side": d.data.side,
                                 "form": d.data.meta.get("format", "sweep CSV")} for d in (self.a, self.b)},
            "fits": {d.label: d.fit.to_dict() for d in (self.a, self.b)},
            "cross_validation": self.cross,
            "layout_metrics": self.layout_metrics,
        }

    def markdown(self) -> str:
        """Tables: parameters (value ± stderr), cross-validation, log₁₀ RMS per light elevation."""
        records = [Record(d.name, d.fit.to_dict(), d.fit) for d in (self.a, self.b)]
        lines = [f"# Comparison ({self.model})", "", f"- A: `{self.a.path}`", f"- B: `{self.b.path}`", "",
                 "## Parameters", "", table_markdown(records),
                 "## Each fit on each data set (own form: CSV points, Klems patch pairs)", "",
                 "| fit | data | log₁₀ RMS | rel. RMS | max abs log₁₀ | points |", "| --- | --- | --- | --- | --- | --- |"]
        own = {f"{d.label} on {d.label}": d.fit.metrics for d in (self.a, self.b)}
        for key, m in {**own, **self.cross}.items():
            fit_label, data_label = key.split(" on ")
            lines.append(f"| {fit_label} | {data_label} | {m['log10_rms']:.4f} | {m['rel_rms']:.4f} | "
                         f"{m['max_abs_log10']:.3f} | {m['points']} |")
        elevations = sorted({e for m in self.layout_metrics.values() for e in m["log10_rms_by_light_elevation"]},
                            key=float)
        lines += ["", "## log₁₀ RMS per light elevation (common layout)", "",
                  "| fit on data | " + " | ".join(f"φ_L = {e}°" for e in elevations) + " | all |",
                  "|" + " --- |" * (len(elevations) + 2)]
        for key, m in self.layout_metrics.items():
            by = m["log10_rms_by_light_elevation"]
            lines.append(f"| {key} | " + " | ".join(f"{by[e]:.4f}" if e in by else "" for e in elevations)
                         + f" | {m['log10_rms']:.4f} |")
        return "\n".join(lines) + "\n"


def load_for_comparison(path, side: str = "T", incidence_max_deg: float | None = None,
                        klems_averaging: str = "patch", preset="ogm3") -> tuple[SweepData, SweepData]:
    """(data as fitted, data on the common layout) for a sweep CSV or a Klems XML."""
    suffix = Path(path).suffix.lower()
    if not Path(path).is_file():
        raise InputError("no such file", file=str(path))
    if suffix == ".xml":
        bsdf = read_klems(path)  # parsed once for both views
        data = read_klems_sweep(bsdf, side=side, incidence_max_deg=incidence_max_deg, averaging=klems_averaging)
        return data, resample_klems(bsdf, side=side, preset=preset)
    data = load_sweep(path, side=side)
    return data, data


def compare(path_a, path_b, model: str = "two-lobe", side: str = "T", incidence_max_deg: float | None = None,
            klems_averaging: str = "patch", preset="ogm3", **fit_options) -> Comparison:
    """Fit ``model`` to both inputs and score each fit on both.

    Parameters
    ----------
    path_a, path_b : str or Path
        Sweep CSV (simulated or measured) or Klems BSDF XML.
    model : str
        A model name or ``auto`` (each input then picks its own).
    side : {"T", "R"}
    incidence_max_deg : float, optional
        Klems inputs: keep incident patches up to this angle from the normal.
    klems_averaging : {"patch", "centre"}
        How a Klems input is fitted (:func:`fit.klems.read_klems_sweep`): model
        averaged over the patches (default) or at patch centres.
    preset : str
        The common layout for tables per light elevation and figures.
    **fit_options
        Passed to :func:`fit.fitting.fit_sweep` (``starts``, ``seed``, ``robust``…).

    Returns
    -------
    Comparison
    """
    sets = []
    for label, path in (("A", path_a), ("B", path_b)):
        data, layout = load_for_comparison(path, side, incidence_max_deg, klems_averaging, preset)
        sets.append(Dataset(label, str(path), data, layout, fit_sweep(data, model=model, **fit_options)))
    a, b = sets
    options = ObjectiveOptions()
    cross = {f"{f.label} on {d.label}": metrics(f.fit.predict(d.data), d.data, options) for f, d in ((a, b), (b, a))}
    layout_metrics = {f"fit {f.label} on data {d.label}": metrics(f.fit.predict(d.layout), d.layout, options)
                      for d in (a, b) for f in (a, b)}
    return Comparison(a, b, model, cross, layout_metrics)


def write_comparison(comparison: Comparison, out_dir) -> list[Path]:
    """Write the tables, both PARAMS.json and the figures into ``out_dir``; return the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for d in (comparison.a, comparison.b):
        d.fit.write(out / f"{d.label}.params.json")
        written.append(out / f"{d.label}.params.json")
    write_text(out / "comparison.json", json.dumps(comparison.summary(), indent=2, ensure_ascii=False) + "\n")
    write_text(out / "comparison.md", comparison.markdown())
    written += [out / "comparison.json", out / "comparison.md"]
    for name, plot in (("profiles.png", plot_profiles), ("polar.png", plot_polar), ("residuals.png", plot_residuals)):
        plot(comparison, out / name)
        written.append(out / name)
    return written

