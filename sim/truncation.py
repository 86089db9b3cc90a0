"""Walks cut at the collision bound: how much weight, and when that is a warning or an error.

The tracer bounds every walk (:data:`sim.tracer.MAX_COLLISIONS` collisions) and books a
walk still alive there as absorbed; :attr:`sim.tracer.Tally.truncated` is the weight so
booked, per light direction, as a fraction of the incident weight. It is a bias of A
(and a missing part of R and T) of that size, so every result carries it (the slab's
``truncated``, the sweep sidecar's ``truncated``, the command-line summaries) and
:func:`check_truncated` judges it:

* above :data:`TRUNCATION_WARN` (1e-4): a warning (:func:`warnings.warn`, printed by the
  command line as one line) — below the Monte Carlo error of any default run, but not
  silent;
* above :data:`TRUNCATION_ERROR` (1e-2): an :class:`~weave.errors.InputError` saying what
  to change — the numbers would be wrong by more than a default sweep's 2 % error.

Long walks come from media that scatter much and absorb little (albedo near 1) and
are optically deep (a deep slab, thick yarns of large σ_t).
"""

from __future__ import annotations

import warnings

import numpy as np

from weave.errors import InputError

#: Truncated weight (fraction of the incident weight) above which a result carries a warning.
TRUNCATION_WARN = 1e-4
#: Truncated weight above which a result is refused.
TRUNCATION_ERROR = 1e-2


class TruncationWarning(UserWarning):
    """Some of the photon weight was cut at the collision bound (less than :data:`TRUNCATION_ERROR`)."""


def check_truncated(truncated, *, what: str, remedy: str, section: str | None = None) -> float:
    """Warn about or refuse a result by the largest weight cut at the collision bound.

    Parameters
    ----------
    truncated : float, array of float or None
        Truncated weight per light direction (:attr:`sim.tracer.Tally.truncated`); None: none.
    what : str
        The result, for the message (``"the slab (optical depth 1e+09, albedo 0.999)"``).
    remedy : str
        What to do about it, for the message.
    section : str, optional
        The option or setting the :class:`InputError` names.

    Returns
    -------
    float : the largest truncated weight.

    Raises
    ------
    InputError
        Above :data:`TRUNCATION_ERROR`.
    """
    if truncated is None or np.size(truncated) == 0:  # a tracer that does not bound its walks
        return 0.0
    worst = float(np.max(np.asarray(truncated, dtype=float)))
    if not np.isfinite(worst):
        raise RuntimeError(f"truncated weight of {what} is not finite: {worst}")
    if worst > TRUNCATION_ERROR:
        raise InputError(f"{worst:.3g} of the photon weight of {what} was cut at the collision bound "
                         f"(more than {TRUNCATION_ERROR:g}: the result would be wrong by about that much); "
                         f"{remedy}", section=section)
    if worst > TRUNCATION_WARN:
        warnings.warn(f"{worst:.3g} of the photon weight of {what} was cut at the collision bound and booked "
                      f"as absorbed (above {TRUNCATION_WARN:g}); {remedy}", TruncationWarning, stacklevel=2)
    return worst
