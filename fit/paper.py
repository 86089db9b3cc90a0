"""The ``paper`` model (the paper's eq. 3) as a special case: ρ and τ from the sweep's sidecar.

From one sweep only A_d = ρ k_d e^{−τ}, A_s = ρ k_s (1 − e^{−τ}), g_d and g_s are
determined: ρ, k_d, k_s and τ trade off exactly. So a ``paper`` fit

* fixes ρ (the cover) and τ (the yarns' optical depth) from the one documented place, the
  sidecar's ``fabric`` record (keys ``cover`` and ``optical_depth``, written by ``sim``:
  :data:`sim.sweepfile.SIDECAR_FABRIC`), fits k_d, k_s, g_d, g_s and reports A_d, A_s
  beside them; or,
* where the sidecar lacks either, fits ``two-lobe`` and reports ρ, k_d, k_s, τ as
  undetermined, with the identifiable A_d, A_s.

Either way the identifiability report adds ``full_model``: the rank of the full
six-parameter Jacobian at an equivalent point, which states the trade-off.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fit.identifiability import analyse
from fit.model_fit import fit_model
from fit.models import get_model
from fit.objective import Objective, ObjectiveOptions
from fit.optimizer import FitSettings
from fit.result import FitResult
from fit.sweep_data import SweepData
from sim.sweepfile import FABRIC_COVER, FABRIC_OPTICAL_DEPTH, SIDECAR_FABRIC

SIDECAR_FIXES = {"rho": FABRIC_COVER, "tau": FABRIC_OPTICAL_DEPTH}
"""Paper parameter -> the key of the sidecar's ``fabric`` record that fixes it."""

UNDETERMINED = ("rho", "k_d", "k_s", "tau")
"""The paper parameters one sweep cannot separate."""

_RANK_NOTE = ("from one sweep only A_d = ρ k_d e^{−τ}, A_s = ρ k_s (1 − e^{−τ}), g_d and g_s are "
              "determined: ρ, k_d, k_s and τ trade off exactly (Jacobian rank 4 of 6)")


def paper_fixes(meta: dict) -> dict:
    """ρ and τ from a sidecar's ``fabric`` record: name -> (value, where), for positive finite numbers only."""
    fabric = meta.get(SIDECAR_FABRIC)
    if not isinstance(fabric, dict):
        return {}
    found = {}
    for name, key in SIDECAR_FIXES.items():
        value = fabric.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and value > 0:
            found[name] = (float(value), f"sidecar {SIDECAR_FABRIC}.{key}")
    return found


def paper_equivalent(result: FitResult) -> np.ndarray:
    """Six paper parameters reproducing a fit (ρ, τ as fixed, or ρ = 1, τ = ln 2 when undetermined)."""
    if result.model.name == "paper":
        return result.params.copy()
    v = result.model.unpack(result.params)
    # e^{−τ} = 1/2: any τ gives the same f, this one keeps both factors equal
    return get_model("paper").pack({"rho": 1.0, "k_d": v["A_d"] / 0.5, "k_s": v["A_s"] / 0.5,
                                    "tau": np.log(2.0), "g_d": v["g_d"], "g_s": v["g_s"]})


def fit_paper(data: SweepData, options: ObjectiveOptions, settings: FitSettings) -> FitResult:
    """The paper's eq. 3: ρ and τ from the sidecar when it has them, else report A_d, A_s only."""
    paper = get_model("paper")
    fixes = paper_fixes(data.meta)
    if len(fixes) == len(SIDECAR_FIXES):
        result = fit_model(data, paper, fixed={k: v for k, (v, _) in fixes.items()}, options=options,
                           settings=settings, fixed_sources={k: w for k, (_, w) in fixes.items()})
        v, e = paper.unpack(result.params), paper.unpack(result.stderr)
        att, gain = np.exp(-v["tau"]), -np.expm1(-v["tau"])
        details = {"derived": {"A_d": (v["rho"] * v["k_d"] * att, v["rho"] * e["k_d"] * att),
                               "A_s": (v["rho"] * v["k_s"] * gain, v["rho"] * e["k_s"] * gain)},
                   "notes": (*result.notes, _RANK_NOTE + "; ρ and τ are fixed from the sidecar, k_d and k_s derived")}
    else:
        result = fit_model(data, get_model("two-lobe"), options=options, settings=settings, name="paper")
        missing = " and ".join(key for name, key in SIDECAR_FIXES.items() if name not in fixes)
        details = {"undetermined": UNDETERMINED,
                   "notes": (*result.notes, _RANK_NOTE + f"; the sidecar's {SIDECAR_FABRIC} record gives no "
                             f"{missing}, so they are reported as undetermined and the identifiable A_d, A_s "
                             "given instead")}
    # the rank statement, measured on the full six-parameter Jacobian at an equivalent point
    params6 = paper_equivalent(result)
    _, j6 = Objective(paper, data, {}, options).residuals(params6)
    return replace(result, identifiability={**result.identifiability,
                                            "full_model": analyse(j6, paper.parameters, params6)}, **details)
