"""Fitted models: what can be evaluated again (:class:`FittedModel`) and the full fit record (:class:`FitResult`).

Both are frozen: a fit builds its record once (``dataclasses.replace`` derives a changed copy).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fit.models import Model
from fit.prediction import predict
from fit.sweep_data import SweepData
from weave.atomic import write_text


@dataclass(frozen=True, eq=False)
class FittedModel:
    """A model with parameter values: enough to evaluate it anywhere.

    Attributes
    ----------
    name : str
        The model the user asked for (e.g. ``paper``).
    model : Model
        The model evaluated (``two-lobe`` for a ``paper`` fit whose ρ, k_d, k_s, τ are undetermined).
    params : (p,) float
        Physical parameter values in ``model.param_names`` order.
    """

    name: str
    model: Model
    params: np.ndarray

    @property
    def values(self) -> dict[str, float]:
        """Parameter name -> physical value."""
        return self.model.unpack(self.params)

    def evaluate(self, incident, outgoing) -> np.ndarray:
        """BSSTDF (n,), sr⁻¹, at unit direction pairs (sample frame)."""
        return self.model.evaluate(self.params, incident, outgoing)

    def predict(self, data: SweepData) -> np.ndarray:
        """Prediction (n,) for each point of ``data``: averaged over its quadratures, ballistic peak added."""
        return predict(self.model, self.params, data)

    def hemispherical(self, incident) -> np.ndarray:
        """Directional-hemispherical transmittance (or reflectance) (m,) at unit incident directions."""
        return self.model.hemispherical(self.params, incident)


def file_sha256(path) -> str | None:
    """Hex SHA-256 of a file, None when it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _num(x):
    """JSON-safe float (None for inf/nan)."""
    return float(x) if x is not None and np.isfinite(x) else None


@dataclass(frozen=True, eq=False)
class FitResult(FittedModel):
    """Everything one fit found (see :meth:`to_dict` for the PARAMS.json layout).

    Attributes
    ----------
    success : bool
        Whether the optimiser converged (stopped at a tolerance, not at a cap or by failure).
    status : str
        How it stopped, a word: ``ftol_reached``, ``xtol_reached``, ``converged``,
        ``roundoff_limited``, ``maxeval_reached``, ``failure``, …
        (:data:`fit.optimizer.STATUS_MESSAGES`); ``unknown`` for a record not made by a fit.
    message : str
        The same as a sentence.
    stderr : (p,) float
        Standard errors in physical units (inf where undetermined, nan where fixed).
    fixed : dict name -> str
        Fixed parameters and where their value came from.
    undetermined : tuple of str
        Parameters of ``name`` not determined by the data and not fixed (reported as null).
    derived : dict name -> (value, stderr)
        Identifiable combinations reported beside the parameters (e.g. A_d, A_s of ``paper``).
    correlation : (k, k) float
        Correlations of the free parameters (``free_names`` order).
    metrics, identifiability, fit_info : dict
    source : str
        The input file.
    candidates : tuple of dict
        ``auto`` only: each candidate's figures.
    selection : dict
        ``auto`` only: the rule and why the winner won.
    notes : tuple of str
    channels : dict
        A colour sweep's per-channel amplitudes (:func:`fit.channels.channel_record`), else empty.
    """

    success: bool = False
    status: str = "unknown"
    message: str = ""
    stderr: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fixed: dict = field(default_factory=dict)
    undetermined: tuple = ()
    derived: dict = field(default_factory=dict)
    free_names: tuple = ()
    correlation: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    metrics: dict = field(default_factory=dict)
    identifiability: dict = field(default_factory=dict)
    fit_info: dict = field(default_factory=dict)
    side: str = "T"
    source: str = ""
    candidates: tuple = ()
    selection: dict = field(default_factory=dict)
    notes: tuple = ()
    channels: dict = field(default_factory=dict)

    def parameter_table(self) -> dict:
        """name -> {value, stderr, ...} as in PARAMS.json."""
        table = {n: {"value": None, "stderr": None, "determined": False} for n in self.undetermined}
        poorly = set(self.identifiability.get("poorly_determined_parameters", ()))
        for n, v, e in zip(self.model.param_names, self.params, self.stderr):
            entry = {"value": float(v), "stderr": None if n in self.fixed else _num(e)}
            if n in self.fixed:
                entry.update(fixed=True, source=self.fixed[n])
            elif n in poorly:  # kept for evaluation, but only a combination with others is known
                entry.update(determined=False, see="identifiability.weakly_determined")
            table[n] = entry
        for n, (v, e) in self.derived.items():
            table.setdefault(n, {"value": float(v), "stderr": _num(e), "derived": True})
        return table

    def to_dict(self) -> dict:
        """The PARAMS.json document."""
        doc = {"model": self.name}
        if self.model.name != self.name:
            doc["evaluation_model"] = self.model.name
        doc.update(
            side=self.side,
            parameters=self.parameter_table(),
            correlation={"parameters": list(self.free_names),
                         "matrix": [[round(float(c), 6) for c in row] for row in self.correlation]},
            metrics=self.metrics,
            identifiability=self.identifiability,
            fit={"success": self.success, "status": self.status, "message": self.message, **self.fit_info},
            source={"file": self.source, "sha256": file_sha256(self.source) if self.source else None},
        )
        if self.candidates:
            doc["candidates"] = list(self.candidates)
            doc["selection"] = self.selection
        if self.notes:
            doc["notes"] = list(self.notes)
        if self.channels:
            doc["channels"] = self.channels
        return doc

    def write(self, path, source_file: str | None = None) -> None:
        """Write :meth:`to_dict` as indented JSON (PARAMS.json) to ``path``, whole or not at all.

        ``source_file`` replaces the sweep's path in ``source.file`` (a PARAMS.json published beside
        a copy of its sweep names that copy)."""
        doc = self.to_dict()
        if source_file is not None:
            doc["source"]["file"] = source_file
        write_text(path, json.dumps(doc, indent=2, ensure_ascii=False, allow_nan=False) + "\n")
