"""The calibrated twin as a Klems file, and the macroscopic model fitted to it beside the measurement.

:func:`twin_klems_xml` writes the final simulation of a calibration against a Klems
measurement in the measurement's own basis and layout (LBNL BSDF XML,
:func:`fit.klems.klems_xml`): every block the measurement holds (front and back transmission with
the ballistic part on its diagonal, as in the measured file, and reflection). Only the incident patches up to
the calibration's ``incidence_max_deg`` were simulated: the other columns are zero, and the
file's comment says so. It is a file for ``fit`` and ``compare`` (with ``--incidence-max``),
not for WINDOW.

:func:`macroscopic_pair` fits the same macroscopic model (``fit.fit_sweep``) to the measured
file and to the twin over the same incidences, so their parameter sets can be tabled side by
side: the cross-validation of simulation and measurement in the model's terms.
"""

from __future__ import annotations

import numpy as np

from fit.klems import KlemsMaterial, klems_xml
from weave_sim.twin.measurement import block_name


def twin_klems_xml(result) -> str | None:
    """The twin's LBNL BSDF XML text, or None when the measurement is not a Klems file."""
    m = result.measurement
    if m.kind != "klems" or m.basis is None:
        return None
    n = m.basis.size
    blocks = {}
    for key, pred in result.final["prediction"].items():  # "T", "R" (the front's), "back T", "back R"
        data = m.side(key).data
        matrix = np.zeros((n, n))
        matrix[data.meta["outgoing_patch"], data.meta["incident_patch"]] = np.nan_to_num(np.maximum(pred.value, 0.0))
        face, side = block_name(key).split()
        blocks[(side, face)] = matrix
    title = result.draft.title or "draft"
    material = KlemsMaterial(name=f"{title} (weave-sim twin)", manufacturer="weave-sim")
    comment = (f"weave-sim calibrate: the simulated twin of {m.source} with the calibrated draft {title}; "
               f"incident patches up to {result.settings.incidence_max_deg:g} deg simulated at the patch centres, "
               "the others zero (not simulated): for fit/compare with --incidence-max, not for WINDOW")
    return klems_xml({"visible": blocks}, m.basis, material=material, comment=comment)


def macroscopic_pair(measured_path, twin_path, incidence_max_deg: float, model: str = "two-lobe") -> dict:
    """``model`` fitted to the measured file and to the twin over incidences up to ``incidence_max_deg``:
    ``{"model", "measured": {name: {value, stderr}}, "twin": {...}, "log10_rms": {...}}``."""
    import fit

    out = {"model": model, "incidence_max_deg": incidence_max_deg, "log10_rms": {}}
    for key, path in (("measured", measured_path), ("twin", twin_path)):
        fitted = fit.fit_sweep(path, model=model, incidence_max_deg=incidence_max_deg)
        out[key] = {name: {"value": entry["value"], "stderr": entry.get("stderr")}
                    for name, entry in fitted.parameter_table().items()}
        out["log10_rms"][key] = fitted.metrics.get("log10_rms")
    return out
