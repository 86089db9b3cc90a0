"""fit: macroscopic BSSTDF models and their fitting (nlopt) to simulated or measured sweeps.

Reads sweep files (docs/formats.md CSV layout) and LBNL Klems BSDF XML. Of ``sim`` it uses only the
numpy-only pieces that both stages must share: the Henyey–Greenstein phase function (``sim.hg``),
the instrument's peak kernel (``sim.instrument``), the sweep presets (``sim.presets``, to put
Klems data on the OGM-3 layout) and the sweep-file module (``sim.sweepfile``: the CSV, its sidecar
and the sidecar's key names); it never starts Mitsuba. What needs the tile again (a Klems export's ballistic part) is in :mod:`weave_sim.twin`, above
both, and reaches :func:`fit.export.export_klems` as data.

The public entry point::

    import fit
    result = fit.fit_sweep("plain.csv", model="auto")   # a SweepData, a sweep CSV or a Klems XML
    result.success, result.status, result.message       # how the optimiser stopped
    result.write("plain.params.json")                   # PARAMS.json, whole or not at all

:func:`fit_sweep` and :class:`FitResult` are loaded on first use, so that importing a
light submodule (``fit.models``, ``fit.klems``) does not load nlopt and scipy.
"""

from __future__ import annotations

__all__ = ["fit_sweep", "FitResult"]


def __getattr__(name: str):
    if name == "fit_sweep":
        from fit.fitting import fit_sweep

        return fit_sweep
    if name == "FitResult":
        from fit.result import FitResult

        return FitResult
    raise AttributeError(f"module 'fit' has no attribute {name!r}")
