"""A fitted PARAMS.json (``weave-sim fit``) as the terms the BSDF plugin evaluates and samples.

Read as any user reads the file, through ``fit``'s own reader (:mod:`fit.params_file`): its
``model`` (or ``evaluation_model``), ``side`` and ``parameters[name].value`` (docs/formats.md; the
models' formulas in :mod:`fit.models`). Every model is a sum of terms, each a
density on the sphere times a weight:

* ``lobe``: an HG lobe about the straight-through direction s = −ω_i (transmission) or about
  ω_i (``reflect-lobe``), optionally stretched by η along weft/warp;
* ``streak``: a yarn system's cone of scattered light (two-lobe-streak);
* ``lambert``: the reflect-lobe's A_l/π (its density on the hemisphere is cos/π);

with weights that are constants or, for ``two-lobe-path``, A_d e^{−τ₀/cos ϑ_i} and
A_s (1 − e^{−τ₀/cos ϑ_i}); two-lobe-streak also multiplies everything by |cos ϑ_o|^κ.

A fit of a colour sweep also carries ``channels.scale`` (:mod:`fit.channels`): one factor per
channel (r, g, b) on all its amplitudes, read as :attr:`SideModel.channel_scale`; the plugin
multiplies f by it in an RGB variant (a monochrome variant renders the channel-mean fit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from weave.errors import InputError

#: Models the plugin renders, per side (those :mod:`fit.models` fits).
TRANSMISSION_MODELS = ("paper", "two-lobe", "two-lobe-path", "two-lobe-aniso", "two-lobe-streak")
REFLECTION_MODELS = ("reflect-lobe",)


@dataclass(frozen=True)
class Term:
    """One term: ``kind`` ("lobe", "streak", "lambert"), its weight and shape.

    ``weight`` is a constant, or with ``path`` ("diffuse"/"directional") and ``tau0`` the
    two-lobe-path weights weight·e^{−τ₀/cos ϑ_i} and weight·(1 − e^{−τ₀/cos ϑ_i}).
    ``about`` is "straight" (s = −ω_i) or "incident" (ω_i); ``axis`` the yarn axis of a streak
    (0 weft x, 1 warp y).
    """

    kind: str
    weight: float
    g: float = 0.0
    eta: float | None = None
    width: float = 0.0
    forward: float = 0.0
    axis: int = 0
    about: str = "straight"
    path: str = ""
    tau0: float = 0.0

    def weight_at(self, cos_i):
        """The term's weight at cos ϑ_i (a float or a Dr.Jit array)."""
        if not self.path:
            return self.weight
        import drjit as dr

        attenuation = dr.exp(-self.tau0 / cos_i)
        return self.weight * (attenuation if self.path == "diffuse" else 1.0 - attenuation)


@dataclass(frozen=True)
class SideModel:
    """One side's fitted model: its name, terms and exit-mask exponent κ (0: none)."""

    name: str
    side: str
    terms: tuple = field(default_factory=tuple)
    kappa: float = 0.0
    source: str = ""
    values: dict = field(default_factory=dict)
    channel_scale: tuple | None = None


def model_terms(model: str, values: dict) -> tuple[tuple, float]:
    """(terms, κ) of a model named ``model`` with physical parameters ``values`` (name -> float)."""
    v = values
    if model in ("two-lobe", "two-lobe-aniso"):
        eta = v.get("eta") if model == "two-lobe-aniso" else None
        return (Term("lobe", v["A_d"], g=v["g_d"], eta=eta), Term("lobe", v["A_s"], g=v["g_s"], eta=eta)), 0.0
    if model == "two-lobe-path":
        return (Term("lobe", v["A_d"], g=v["g_d"], path="diffuse", tau0=v["tau0"]),
                Term("lobe", v["A_s"], g=v["g_s"], path="directional", tau0=v["tau0"])), 0.0
    if model == "paper":
        att = math.exp(-v["tau"])
        return (Term("lobe", v["rho"] * v["k_d"] * att, g=v["g_d"]),
                Term("lobe", v["rho"] * v["k_s"] * -math.expm1(-v["tau"]), g=v["g_s"])), 0.0
    if model == "two-lobe-streak":
        return (Term("lobe", v["A_d"], g=v["g_d"], eta=v["eta_d"]),
                Term("lobe", v["A_s"], g=v["g_s"], eta=v["eta_s"]),
                Term("streak", v["A_x"], width=v["w_x"], forward=v["r_x"], axis=0),
                Term("streak", v["A_y"], width=v["w_y"], forward=v["r_y"], axis=1)), v["kappa"]
    if model == "reflect-lobe":
        return (Term("lambert", v["A_l"]), Term("lobe", v["A_r"], g=v["g_r"], about="incident")), 0.0
    raise KeyError(model)


def read_params_document(path) -> dict:
    """A PARAMS.json as :func:`fit.params_file.read_params_doc` checks it, a missing file said in one line.

    Raises
    ------
    InputError
        A missing file, unreadable JSON, or a document without ``model`` and ``parameters``.
    """
    from fit.params_file import read_params_doc

    if not Path(path).is_file():
        raise InputError("no such PARAMS.json", file=str(path))
    return read_params_doc(path)


def load_side_model(path, side: str) -> SideModel:
    """The model of a PARAMS.json for ``side`` ("T" or "R"), read as ``fit`` reads it back
    (:func:`fit.params_file.fitted_from_doc`: a ``paper`` fit whose ρ and τ one sweep leaves
    undetermined is evaluated through its ``evaluation_model``, two-lobe).

    Raises
    ------
    InputError
        A missing or unreadable file, a model of the other side, or one the plugin does not know.
    """
    from fit.params_file import fitted_from_doc

    path = Path(path)
    doc = read_params_document(path)
    fitted = fitted_from_doc(doc, path)
    name = fitted.model.name
    fitted_side = str(doc.get("side", fitted.model.side))
    known = TRANSMISSION_MODELS if side == "T" else REFLECTION_MODELS
    if fitted_side != side or name not in known:
        role = "transmission" if side == "T" else "reflection"
        raise InputError(f"model {doc['model']!r} (side {fitted_side}) given as the {role}; the {role} takes one of "
                         f"{', '.join(known)} fitted with --side {side}", file=str(path), section="model")
    values = fitted.model.unpack(fitted.params)
    terms, kappa = model_terms(name, values)
    undetermined = sorted(n for n in values if (doc["parameters"].get(n) or {}).get("determined") is False)
    if undetermined:
        import warnings

        warnings.warn(f"{path}: the fit left {', '.join(undetermined)} undetermined (their values are where the "
                      "optimiser stopped, often a bound): the rendered fabric follows the data only where they were "
                      "measured, and such a lobe can be sharp enough to leave fireflies", stacklevel=2)
    return SideModel(name=name, side=side, terms=terms, kappa=kappa, source=str(path), values=values,
                     channel_scale=channel_scale(doc, path))


def is_colour_fit(path) -> bool:
    """Whether the PARAMS.json at ``path`` is a colour fit (it has a ``channels`` entry); False for None."""
    return path is not None and "channels" in read_params_document(path)


def channel_scale(doc: dict, path) -> tuple | None:
    """``channels.scale`` of a PARAMS.json document (three positive numbers, r g b), None without it.

    Raises
    ------
    InputError
        A ``channels`` entry whose ``scale`` is not three positive finite numbers.
    """
    entry = doc.get("channels")
    if entry is None:
        return None
    scale = entry.get("scale") if isinstance(entry, dict) else None
    if (not isinstance(scale, list) or len(scale) != 3
            or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in scale)):
        raise InputError(f"channels.scale must be three positive numbers (r, g, b), not {scale!r}", file=str(path),
                         section="channels")
    return tuple(float(v) for v in scale)
