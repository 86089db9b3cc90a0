"""Fit a macroscopic model to a sweep: the public entry point :func:`fit_sweep`.

``fit_sweep`` takes a sweep in any form (:func:`fit.sources.sweep_source`: a
:class:`~fit.sweep_data.SweepData`, a simulated sweep, a ``.csv`` sweep or an ``.xml`` Klems
file), checks the settings and dispatches:

* ``model="auto"``: the candidates fitted and cross-validated (:mod:`fit.selection`);
* ``model="paper"``: the paper's eq. 3 with ρ and τ from the sidecar (:mod:`fit.paper`);
* any other model name: one fit (:func:`fit.model_fit.fit_model`: multistart or nlopt
  global stage, then local runs, :mod:`fit.optimizer`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from fit.channels import channel_record
from fit.model_fit import fit_model
from fit.models import get_model
from fit.objective import ROBUST_LOSSES, ObjectiveOptions
from fit.optimizer import FitSettings, nlopt_algorithm
from fit.paper import fit_paper
from fit.result import FitResult
from fit.selection import select_model
from fit.sources import sweep_source, within_incidence
from fit.sweep_data import SweepData
from weave.errors import InputError

__all__ = ["fit_sweep"]


def fit_sweep(sweep_or_path, *, model: str = "auto", side: str = "T", incidence_max_deg: float | None = None,
              robust: bool | str = False, seed: int = 0, starts: int = 12, local: str = "LD_LBFGS",
              global_: str = "multistart", options: ObjectiveOptions | None = None,
              candidates=None, workers: int = 1) -> FitResult:
    """Fit ``model`` (a name from :data:`fit.models.MODEL_NAMES`, or ``auto``) to a sweep.

    Parameters
    ----------
    sweep_or_path : SweepData, SweepResult, SweepFile, str or Path
        The data, a sweep just simulated (:func:`sim.simulate_draft`), a sweep table
        (:func:`sim.sweepfile.read_sweep`), or a file to read them from: a ``.csv`` sweep
        (sweep layout of docs/formats.md) or an ``.xml`` LBNL Klems BSDF (:func:`fit.sources.sweep_source`).
    model : str
        ``auto`` selects among candidates by cross-validation (:mod:`fit.selection`);
        ``paper`` fixes ρ and τ from the sidecar (:mod:`fit.paper`).
    side : {"T", "R"}
        The side to fit; a SweepData carries its own side.
    incidence_max_deg : float, optional, degrees
        Keep only light directions at most this far from the normal. Not accepted with a
        SweepData (subset it instead).
    robust : bool or str
        True for the soft-L1 loss, or a loss name (``soft_l1``, ``cauchy``).
    seed, starts, local, global_ :
        Optimiser settings (:class:`fit.optimizer.FitSettings`).
    options : ObjectiveOptions, optional
        Objective settings; ``robust`` overrides its loss.
    candidates : sequence of str, optional
        For ``auto``: the models to compare.
    workers : int
        For ``auto``: processes fitting the candidates side by side (default 1; the result does
        not depend on it: :func:`fit.selection.select_model`).

    Returns
    -------
    FitResult
        ``success``, ``status`` and ``message`` say how the optimiser stopped;
        :meth:`FitResult.write` writes PARAMS.json. A colour sweep is fitted on its channel
        mean and gets per-channel amplitudes (``channels``, :mod:`fit.channels`).

    Raises
    ------
    InputError
        Unknown model, algorithm or loss, an unreadable file, or a sweep that cannot
        determine the model.

    Examples
    --------
    >>> import fit                                          # doctest: +SKIP
    >>> result = fit.fit_sweep("plain.csv", model="two-lobe")  # doctest: +SKIP
    >>> result.success, result.metrics["log10_rms"]         # doctest: +SKIP
    >>> result.write("plain.params.json")                   # doctest: +SKIP
    """
    options = ObjectiveOptions(**vars(options)) if options else ObjectiveOptions()
    if robust:
        options.robust = robust if isinstance(robust, str) else "soft_l1"
        if options.robust not in ROBUST_LOSSES:
            raise InputError(f"robust loss must be one of {ROBUST_LOSSES}", section="--robust")
    nlopt_algorithm(local, "local")
    nlopt_algorithm(global_, "global")
    settings = FitSettings(starts=starts, local=local, global_=global_, seed=seed)
    chosen = None if model == "auto" else get_model(model)
    data = sweep_source(sweep_or_path, side=side, incidence_max_deg=incidence_max_deg)
    channels = colour_channels(sweep_or_path, side, incidence_max_deg)  # {} unless a colour sweep
    if chosen is None:
        result = select_model(data, candidates=candidates, options=options, settings=settings, workers=workers)
    elif chosen.name == "paper":
        result = fit_paper(data, options, settings)
    else:
        result = fit_model(data, chosen, options=options, settings=settings)
    if not channels:
        return result
    return replace(result, channels=channel_record(result, channels, options))


def colour_channels(sweep_or_path, side: str = "T", incidence_max_deg: float | None = None) -> dict:
    """``{channel: SweepData}`` of a colour sweep (:mod:`fit.channels`); ``{}`` for any other source
    (a monochrome sweep, a Klems file, data already as a SweepData)."""
    from fit.sweep_csv import sweep_data
    from sim.sweepfile import SweepFile, read_sweep

    sweep = sweep_or_path
    if hasattr(sweep, "as_sweep_file"):
        sweep = sweep.as_sweep_file()
    if not isinstance(sweep, SweepFile):
        if isinstance(sweep, SweepData) or Path(sweep).suffix.lower() != ".csv":
            return {}
        sweep = read_sweep(sweep)
    return {c: within_incidence(sweep_data(sweep, side, channel=c), incidence_max_deg) for c in sweep.channels}
