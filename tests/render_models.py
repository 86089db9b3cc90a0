"""PARAMS.json files of every model the render plugin takes, with physical values inside fit's bounds.

Shared by the render tests (a plain module, as :mod:`helpers`).
"""

from __future__ import annotations

import json

VALUES = {
    "paper": {"rho": 0.8, "k_d": 0.5, "k_s": 0.6, "tau": 0.7, "g_d": 0.15, "g_s": 0.75},
    "two-lobe": {"A_d": 0.35, "g_d": 0.1, "A_s": 0.2, "g_s": 0.85},
    "two-lobe-path": {"A_d": 0.4, "g_d": -0.1, "A_s": 0.3, "g_s": 0.7, "tau0": 0.4},
    "two-lobe-aniso": {"A_d": 0.3, "g_d": 0.2, "A_s": 0.25, "g_s": 0.8, "eta": 0.45},
    "two-lobe-streak": {"A_d": 0.25, "g_d": 0.2, "eta_d": 0.3, "A_s": 0.15, "g_s": 0.8, "eta_s": -0.25,
                        "A_x": 0.06, "w_x": 0.12, "r_x": 0.35, "A_y": 0.05, "w_y": 0.25, "r_y": -0.2,
                        "kappa": 0.4},
    "reflect-lobe": {"A_l": 0.15, "A_r": 0.08, "g_r": -0.4},
}
TRANSMISSION = tuple(name for name in VALUES if name != "reflect-lobe")
#: A two-lobe-path fit run to its bounds (as plain.wif's auto fit does: A_s ≈ 4472, τ₀ = 1e-4): its
#: directional weight A_s (1 − e^{−τ₀/cos ϑ_i}) grows to A_s at grazing incidence, creating energy.
DEGENERATE_PATH = {"A_d": 0.56, "g_d": 0.06, "A_s": 4472.0, "g_s": 0.67, "tau0": 1e-4}


def write_params(folder, model: str, values: dict | None = None, name: str | None = None) -> str:
    """A minimal PARAMS.json of ``model`` with ``values`` (default :data:`VALUES`) in ``folder``; its path."""
    side = "R" if model == "reflect-lobe" else "T"
    path = folder / f"{name or model}.{side}.json"
    path.write_text(json.dumps({"model": model, "side": side,
                                "parameters": {k: {"value": v} for k, v in (values or VALUES[model]).items()}}))
    return str(path)
