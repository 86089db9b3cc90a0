"""PARAMS.json read back as a model that can be evaluated (:meth:`fit.result.FitResult.write` writes it)."""

from __future__ import annotations

import json
from pathlib import Path

from fit.models import get_model
from fit.result import FittedModel
from weave.errors import InputError


def read_params(path) -> FittedModel:
    """The fitted model of a PARAMS.json (its ``evaluation_model`` when the document has one).

    Raises
    ------
    InputError
        Unreadable JSON, an unknown model, or a parameter without a numeric value.
    """
    return fitted_from_doc(read_params_doc(path), path)


def read_params_doc(path) -> dict:
    """The PARAMS.json document itself, checked to have ``model`` and ``parameters``."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read parameters: {exc}", file=str(path)) from None
    if not isinstance(doc, dict) or "model" not in doc or not isinstance(doc.get("parameters"), dict):
        raise InputError("not a PARAMS.json document (needs 'model' and 'parameters')", file=str(path))
    return doc


def fitted_from_doc(doc: dict, path) -> FittedModel:
    """The fitted model a checked PARAMS.json document describes (``path`` for messages)."""
    path = Path(path)
    try:
        model = get_model(doc.get("evaluation_model", doc["model"]))
    except InputError as exc:
        raise InputError(exc.message, file=str(path), section="model") from None
    values = {}
    for name in model.param_names:
        entry = doc["parameters"].get(name)
        value = entry.get("value") if isinstance(entry, dict) else None
        if not isinstance(value, (int, float)):
            raise InputError(f"parameter {name} has no numeric value", file=str(path), section="parameters")
        values[name] = float(value)
    return FittedModel(name=str(doc["model"]), model=model, params=model.pack(values))
