"""One fitted quantity: its name, physical box, scale and the coordinates an optimiser moves it in.

Both the macroscopic model fits (:mod:`fit.models`) and the calibration of a draft's yarns
(:mod:`weave_sim.twin.parameters`) describe what they fit with :class:`Parameter`:

- the *internal* coordinate (:meth:`Parameter.to_internal`, :meth:`Parameter.to_physical`,
  :meth:`Parameter.dphysical`): ``log`` (value = eˣ), ``tanh`` (value = G_MAX · tanh x) or
  ``linear``, unbounded in principle and smooth, for the gradient-based model fits;
- the *unit* coordinate (:meth:`Parameter.to_unit`, :meth:`Parameter.from_unit`): the box
  [lower, upper] mapped onto [0, 1], per e-fold for ``log`` and linearly otherwise, for the
  derivative-free searches in a unit box, whose initial simplex step is then one fraction of the
  box for every parameter;
- a finite-difference step in physical units (:meth:`Parameter.step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G_MAX = 0.9995
"""Asymmetry scale of the tanh coordinate; physical g bounds stay inside ±0.999."""


@dataclass(frozen=True)
class Parameter:
    """One fitted quantity.

    Attributes
    ----------
    name : str
    lower, upper : float
        Physical bounds.
    transform : {"log", "tanh", "linear"}
        Scale: the internal coordinate, and the unit coordinate (per e-fold for ``log``, linear
        for the others).
    start : (float, float) or None
        Physical range multi-start points are drawn from (model fits). For ``amplitude``
        parameters it is relative to the data's scale (4π × median value, sr⁻¹·sr).
    amplitude : bool
        True when the parameter scales the BSSTDF (its start range scales with the data).
    description : str
    unit : str
        Physical unit ("" for none).
    """

    name: str
    lower: float
    upper: float
    transform: str
    start: tuple[float, float] | None = None
    amplitude: bool = False
    description: str = ""
    unit: str = ""

    def to_internal(self, value):
        """Physical value(s) -> internal coordinate."""
        value = np.asarray(value, dtype=float)
        if self.transform == "log":
            return np.log(value)
        if self.transform == "tanh":
            return np.arctanh(value / G_MAX)
        return value

    def to_physical(self, x):
        """Internal coordinate(s) -> physical value."""
        x = np.asarray(x, dtype=float)
        if self.transform == "log":
            return np.exp(x)
        if self.transform == "tanh":
            return G_MAX * np.tanh(x)
        return x

    def dphysical(self, x):
        """d(physical)/d(internal) at ``x``."""
        x = np.asarray(x, dtype=float)
        if self.transform == "log":
            return np.exp(x)
        if self.transform == "tanh":
            return G_MAX / np.cosh(x) ** 2
        return np.ones_like(x)

    def at_bound(self, value, tol: float = 1e-3) -> bool:
        """True where a physical value lies within ``tol`` of a bound (an optimiser may stall there)."""
        return bool(min(abs(value - self.lower), abs(value - self.upper)) < tol)

    @property
    def internal_bounds(self) -> tuple[float, float]:
        return float(self.to_internal(self.lower)), float(self.to_internal(self.upper))

    def to_unit(self, value: float) -> float:
        """Physical value -> [0, 1] (clipped into the box)."""
        v = min(max(float(value), self.lower), self.upper)
        if self.transform == "log":
            return math.log(v / self.lower) / math.log(self.upper / self.lower)
        return (v - self.lower) / (self.upper - self.lower)

    def from_unit(self, u: float) -> float:
        """[0, 1] (clipped) -> physical value."""
        u = min(max(float(u), 0.0), 1.0)
        if self.transform == "log":
            return self.lower * (self.upper / self.lower) ** u
        return self.lower + u * (self.upper - self.lower)

    def step(self, value: float, fraction: float = 0.08) -> float:
        """A finite-difference step from ``value`` (``fraction`` of the box, per e-fold for log),
        pointing inwards near the upper bound."""
        if self.transform == "log":
            h = value * (math.exp(fraction * math.log(self.upper / self.lower)) - 1.0)
        else:
            h = fraction * (self.upper - self.lower)
        return -h if value + h > self.upper else h
