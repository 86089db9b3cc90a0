"""Standard errors, correlations and identifiability from the residual Jacobian at the optimum.

With J (m, k) = ∂r/∂params of the weighted residuals (k free parameters) and
s² = Σ r² / (m − k) the residual variance, cov(params) ≈ s² (JᵀJ)⁺ (Gauss–Newton; s²
absorbs model error, so the errors stay honest when the model does not fit to the noise level).

Identifiability uses the singular values of J with each column expressed per natural
unit of its parameter (per e-fold, v ∂/∂v for a value v, for log-coordinate parameters such as
amplitudes; per unit for g and η): its rank, its condition number, and the parameter
combinations (right singular vectors) that the data determine, or do not.
"""

from __future__ import annotations

import numpy as np

RANK_TOL = 1e-7
"""Singular values below RANK_TOL × the largest are exact trade-offs (rank deficiency)."""
WEAK_TOL = 1e-3
"""Singular values below WEAK_TOL × the largest are reported as weakly determined."""
POORLY_COEFFICIENT = 0.3
"""A parameter whose coefficient in a weak or missing direction reaches this is poorly determined."""


def _label(parameter) -> str:
    return f"ln {parameter.name}" if parameter.transform == "log" else parameter.name


def _combination(vector, labels) -> str:
    k = int(np.argmax(np.abs(vector)))
    v = vector * np.sign(vector[k])  # largest coefficient positive
    terms = [f"{c:+.3f}·{lab}" for c, lab in zip(v, labels) if abs(c) >= 0.05]
    return " ".join(terms)


def analyse(jacobian, parameters, values) -> dict:
    """Identifiability report of a residual Jacobian in physical coordinates.

    Parameters
    ----------
    jacobian : (m, k) float
        ∂r/∂params for the k free parameters.
    parameters : sequence of :class:`fit.models.Parameter`
        The free parameters, in column order.
    values : (k,) float
        Their physical values at the optimum.

    Returns
    -------
    dict
        ``parameters`` (column labels), ``rank``, ``free``, ``condition_number``,
        ``singular_values`` (relative to the largest), ``determined`` and
        ``weakly_determined`` / ``undetermined`` combinations, as text, and
        ``poorly_determined_parameters``: names of the parameters that enter a weak or
        missing combination (their values alone mean little; the combination is known).
    """
    labels = [_label(p) for p in parameters]
    scale = np.array([v if p.transform == "log" else 1.0 for p, v in zip(parameters, values)])
    js = np.asarray(jacobian, dtype=float) * scale[None, :]
    if js.size == 0:
        return {"parameters": labels, "rank": 0, "free": len(labels), "condition_number": None,
                "singular_values": [], "determined": [], "weakly_determined": [], "undetermined": labels,
                "poorly_determined_parameters": [p.name for p in parameters]}
    _, sv, vt = np.linalg.svd(js, full_matrices=False)
    rel = sv / sv[0] if sv[0] > 0 else np.zeros_like(sv)
    rank = int(np.sum(rel > RANK_TOL))
    groups = {"determined": [], "weakly_determined": [], "undetermined": []}
    poorly = np.zeros(len(labels), dtype=bool)
    for r, v in zip(rel, vt):
        key = "determined" if r > WEAK_TOL else "weakly_determined" if r > RANK_TOL else "undetermined"
        groups[key].append(_combination(v, labels))
        if key != "determined":
            poorly |= np.abs(v) >= POORLY_COEFFICIENT
    return {
        "parameters": labels,
        "rank": rank,
        "free": len(labels),
        "condition_number": float(sv[0] / sv[-1]) if sv[-1] > 0 else None,  # None: exactly singular
        "singular_values": [float(x) for x in rel],
        **groups,
        # parameters that enter a weak or missing direction: only their combination is known
        "poorly_determined_parameters": [p.name for p, bad in zip(parameters, poorly) if bad],
    }


def covariance(jacobian, residuals, groups=None) -> tuple[np.ndarray, np.ndarray, float]:
    """(covariance (k, k), standard errors (k,), s²) in physical coordinates.

    ``groups`` (m,), optional: a label per residual, for a residual vector made of groups weighted
    differently (each group's residuals share one weight and one noise level): the covariance is then
    the sandwich (JᵀJ)⁺ Jᵀ V J (JᵀJ)⁺, V diagonal with each group's own mean square residual (times
    m / (m − k)), which a single group reduces to s² (JᵀJ)⁺. Parameters that lie (partly) in the
    Jacobian's null space get an infinite standard error.
    """
    jac = np.asarray(jacobian, dtype=float)
    m, k = jac.shape
    dof = max(m - k, 1)
    residuals = np.asarray(residuals, dtype=float)
    s2 = float(np.sum(residuals ** 2) / dof)
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    keep = sv > RANK_TOL * (sv[0] if sv.size else 0.0)
    inv = (vt[keep].T / sv[keep] ** 2) @ vt[keep]
    if groups is None:
        cov = s2 * inv
    else:
        groups = np.asarray(groups)
        variance = np.empty(m)
        for g in np.unique(groups):
            sel = groups == g
            variance[sel] = np.mean(residuals[sel] ** 2) * m / dof
        cov = inv @ (jac.T * variance) @ jac @ inv
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    null = vt[~keep]
    if null.size:
        err = np.where(np.any(np.abs(null) > 1e-6, axis=0), np.inf, err)
    return cov, err, s2


def correlation(cov) -> np.ndarray:
    """Correlation matrix from a covariance matrix (zero where a variance is zero)."""
    d = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = cov / np.outer(d, d)
    return np.nan_to_num(c)
