"""The plugin's energy cap: the fitted models' directional albedo against 1 − T_b, per incidence.

A fit can be extrapolated past its data into parameters that create energy (plain.wif's auto
fit runs two-lobe-path to A_s ≈ 4·10³ with τ₀ = 10⁻⁴, whose weight A_s (1 − e^{−τ₀/cos ϑ_i})
reaches A_s at grazing incidence; its reflect-lobe to A_r ≈ 10³ with g_r = −0.999). The plugin
scales f down where R + T + T_b would exceed 1. R and T are the models' own hemispherical
integrals (:meth:`fit.models.Model.hemispherical`, the quadrature ``fit`` and the Klems export
use; the largest over :data:`AZIMUTHS` light azimuths), tabulated at :data:`CAP_NODES` evenly
spaced |cos ϑ| in [0, 1] and interpolated linearly. Their azimuth means also set how often the
sampler picks each side: by a term's weight alone, a reflect-lobe at g_r = −0.999 (its mass behind
the sheet, 10³ × more weight than it reflects) would be picked for nearly every sample and make
the rare ballistic sample's weight 10³.
"""

from __future__ import annotations

import numpy as np

#: Nodes of the cap's table in |cos ϑ| (evenly spaced on [0, 1]) and light azimuths per node.
CAP_NODES = 33
AZIMUTHS = 8


def albedo_tables(models, cos_nodes: np.ndarray) -> dict:
    """Per side model: its directional albedo (T or R) at |cos ϑ| ``cos_nodes`` over :data:`AZIMUTHS`
    light azimuths, as ``{side: (mean (n,), max (n,))}``."""
    import warnings

    from fit.models import get_model

    from weave.frame import direction

    cos = np.clip(np.asarray(cos_nodes, dtype=float), 1e-4, 1.0)
    elevation = np.degrees(np.arcsin(cos))  # the elevation (docs/formats.md) from the sample plane
    incident = direction(elevation[:, None], np.arange(AZIMUTHS) * (360.0 / AZIMUTHS)).reshape(-1, 3)
    tables = {}
    for side in models:
        if side is None:
            continue
        model = get_model(side.name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # "creates energy": what the cap is for
            albedo = model.hemispherical(model.pack(side.values), incident, warn=False).reshape(len(cos), AZIMUTHS)
        tables[side.side] = (albedo.mean(axis=1), albedo.max(axis=1))
    return tables


def cap_table(tables: dict, t_ballistic: np.ndarray) -> np.ndarray | None:
    """min(1, (1 − T_b) / (R + T)) at the nodes of ``tables`` (:func:`albedo_tables`, the largest over
    azimuths), T_b (n,) there; None where it is 1 throughout."""
    albedo = sum((largest for _, largest in tables.values()), np.zeros_like(t_ballistic))
    room = np.maximum(1.0 - t_ballistic, 0.0)
    cap = np.where(albedo > room, room / np.maximum(albedo, 1e-30), 1.0)
    return None if np.all(cap >= 1.0) else cap
