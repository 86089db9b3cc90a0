"""Macroscopic BSSTDF models: the paper's eq. 3, its identifiable forms, and a reflection lobe.

Conventions (SPEC.md): ``incident`` (n, 3) are unit vectors towards the light (z > 0),
``outgoing`` (n, 3) towards the camera (z < 0 in transmission). s = −incident is the
straight-through direction, μ = ω_o · s, p(μ; g) the HG function (:mod:`fit.hg`).
Every model returns the BSSTDF in sr⁻¹.

| name | f_t | parameters |
| --- | --- | --- |
| ``paper`` | ρ [k_d e^{−τ} p(μ; g_d) + k_s (1 − e^{−τ}) p(μ; g_s)] | ρ, k_d, k_s, τ, g_d, g_s |
| ``two-lobe`` | A_d p(μ; g_d) + A_s p(μ; g_s) | A_d, g_d, A_s, g_s |
| ``two-lobe-path`` | A_d e^{−τ₀/cosθ_i} p(μ; g_d) + A_s (1 − e^{−τ₀/cosθ_i}) p(μ; g_s) | A_d, g_d, A_s, g_s, tau0 |
| ``two-lobe-aniso`` | two-lobe with both lobes stretched by η along weft/warp (:mod:`fit.lobes`) | A_d, g_d, A_s, g_s, eta |
| ``two-lobe-streak`` | (cos θ_o)^κ × [two stretched lobes + yarn streaks (:mod:`fit.streaks`)] | the lobes' + eta_d, eta_s, A_x, w_x, r_x, A_y, w_y, r_y, kappa |
| ``reflect-lobe`` | A_l/π + A_r p(ω_o · ω_i; g_r), a lobe about the light direction | A_l, A_r, g_r |

In ``paper`` only A_d = ρ k_d e^{−τ}, A_s = ρ k_s (1 − e^{−τ}), g_d, g_s are determined
by one sweep (its Jacobian has rank 4 of 6); ``two-lobe-path`` keeps the paper's split of
diffuse (e^{−τ}) and directional (1 − e^{−τ}) but lets τ grow with the path through the
cloth, which the light elevations separate.

Each parameter has physical bounds and a smooth internal coordinate for the optimiser:
``log`` (θ = eˣ) for amplitudes and depths, ``tanh`` (g = G_MAX · tanh x) for
asymmetries, ``linear`` for the stretches η and the mask exponent κ; the internal box
is finite, so every start evaluates to finite numbers.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from fit.direction_pairs import DirectionPairs
from fit.lobes import hemispherical_lobe, lobe_in_frame
from fit.streaks import YARN_AXES, hemispherical_streak, streak

G_MAX = 0.9995
"""Asymmetry scale of the tanh coordinate; physical g bounds stay inside ±0.999."""


@dataclass(frozen=True)
class Parameter:
    """One model parameter.

    Attributes
    ----------
    name : str
    lower, upper : float
        Physical bounds.
    transform : {"log", "tanh", "linear"}
        Internal coordinate (see module docstring).
    start : (float, float)
        Physical range multi-start points are drawn from. For ``amplitude`` parameters it
        is relative to the data's scale (4π × median value, sr⁻¹·sr).
    amplitude : bool
        True when the parameter scales the BSSTDF (its start range scales with the data).
    description : str
    """

    name: str
    lower: float
    upper: float
    transform: str
    start: tuple[float, float]
    amplitude: bool = False
    description: str = ""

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


def _amplitude(name, description):
    return Parameter(name, 1e-10, 1e4, "log", (1e-3, 3.0), True, description)


def _asymmetry(name, description, start):
    return Parameter(name, -0.999, 0.999, "tanh", start, False, description)


A_D = _amplitude("A_d", "diffuse-lobe amplitude (hemispherical share, dimensionless)")
A_S = _amplitude("A_s", "directional-lobe amplitude (hemispherical share, dimensionless)")
G_D = _asymmetry("g_d", "diffuse-lobe HG asymmetry", (-0.3, 0.7))
G_S = _asymmetry("g_s", "directional-lobe HG asymmetry", (0.3, 0.99))


class Model:
    """Base of all models: parameters, coordinates, Jacobians, hemispherical integral.

    Subclasses implement :meth:`evaluate_geometry` and either :meth:`components` (a sum of
    HG lobes) or :meth:`hemispherical_terms`.
    """

    name: str = ""
    side: str = "T"
    parameters: tuple[Parameter, ...] = ()
    symmetric_lobes: bool = False  # True where (A_d, g_d) <-> (A_s, g_s) swap gives the same model

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """Physical bounds per parameter."""
        return [(p.lower, p.upper) for p in self.parameters]

    def __repr__(self) -> str:
        return f"<Model {self.name} ({', '.join(self.param_names)})>"

    # -- evaluation -------------------------------------------------------------------
    def evaluate(self, theta, incident, outgoing) -> np.ndarray:
        """BSSTDF (n,), sr⁻¹, at physical parameters ``theta`` (p,)."""
        return self.evaluate_with_jacobian(theta, incident, outgoing, jacobian=False)[0]

    def jacobian(self, theta, incident, outgoing) -> np.ndarray:
        """Analytic ∂f/∂θ (n, p) with respect to the physical parameters."""
        return self.evaluate_with_jacobian(theta, incident, outgoing, jacobian=True)[1]

    def evaluate_with_jacobian(self, theta, incident, outgoing, jacobian: bool = True):
        """(f (n,), ∂f/∂θ (n, p) or None)."""
        return self.evaluate_geometry(theta, DirectionPairs(incident, outgoing), jacobian)

    def evaluate_geometry(self, theta, geometry: DirectionPairs, jacobian: bool = True):
        """:meth:`evaluate_with_jacobian` on a prepared :class:`~fit.direction_pairs.DirectionPairs`, whose
        parameter-free quantities are computed once and reused by every evaluation of a fit."""
        raise NotImplementedError

    # -- integrals --------------------------------------------------------------------
    def components(self, theta, incident):
        """The model as a sum of lobes: list of (weight (m,), axis (m, 3), g, eta), and a Lambertian weight (m,)."""
        raise NotImplementedError

    def hemispherical(self, theta, incident, warn: bool = True) -> np.ndarray:
        """Directional-hemispherical integral ∫ f |cos θ_o| dω_o over the model's side, (m,).

        Warns (RuntimeWarning) where it exceeds 1: such parameters create energy.
        """
        incident = np.atleast_2d(np.asarray(incident, dtype=float))
        total = self.hemispherical_terms(np.asarray(theta, dtype=float), incident)
        if warn and np.any(total > 1.0 + 1e-9):
            warnings.warn(f"model {self.name}: directional-hemispherical integral up to {total.max():.4g} > 1 "
                          "(the parameters create energy)", RuntimeWarning, stacklevel=2)
        return total

    def hemispherical_terms(self, theta, incident) -> np.ndarray:
        """The integral without the warning (m,): by default the sum over :meth:`components`."""
        lobes, lambert = self.components(theta, incident)
        total = np.array(lambert, dtype=float, copy=True)
        for weight, axis, g, eta in lobes:
            total += weight * hemispherical_lobe(axis, g, eta, side=self.side)
        return total

    # -- coordinates ------------------------------------------------------------------
    def to_internal(self, theta) -> np.ndarray:
        return np.array([p.to_internal(v) for p, v in zip(self.parameters, theta)], dtype=float)

    def to_physical(self, x) -> np.ndarray:
        return np.array([p.to_physical(v) for p, v in zip(self.parameters, x)], dtype=float)

    def dphysical(self, x) -> np.ndarray:
        return np.array([p.dphysical(v) for p, v in zip(self.parameters, x)], dtype=float)

    def canonical(self, theta) -> np.ndarray:
        """The same model with lobes in a fixed order (g_d ≤ g_s) where the lobes can swap."""
        theta = np.array(theta, dtype=float)
        if self.symmetric_lobes:
            i = {n: k for k, n in enumerate(self.param_names)}
            if theta[i["g_d"]] > theta[i["g_s"]]:
                for a, b in (("A_d", "A_s"), ("g_d", "g_s")):
                    theta[i[a]], theta[i[b]] = theta[i[b]], theta[i[a]]
        return theta

    optional_terms: tuple[tuple[str, ...], ...] = ()
    """Terms the model adds to a nested smaller model, each as (amplitude, its shape parameters).

    A multi-start fits the nested model first from each start (:meth:`nested_fixed`: these
    terms switched off, their shapes held at the start's values) and only then the whole
    model with the terms switched on (:meth:`switch_on`). Started at once, such terms take
    over a lobe's role or switch themselves off (plateaus without gradient) from most starts."""

    TERM_SHARE = 0.1
    """Amplitude an optional term is switched on with, relative to the nested model's total
    amplitude (two-lobe-streak on its synthetic sweep: 48–49 of 50 starts reach the best
    optimum for shares 0.03–0.3, 41 for 1)."""

    def nested_fixed(self, theta) -> dict:
        """Parameters held in the nested model's fit from physical ``theta`` (name -> value):
        each optional term's amplitude at its lower bound, its shape parameters at ``theta``."""
        i = {n: k for k, n in enumerate(self.param_names)}
        fixed = {}
        for amplitude, *shape in self.optional_terms:
            fixed[amplitude] = self.parameters[i[amplitude]].lower
            fixed.update({n: float(theta[i[n]]) for n in shape})
        return fixed

    def switch_on(self, theta) -> np.ndarray:
        """``theta`` (the nested model's optimum) with each optional term's amplitude set to
        :data:`TERM_SHARE` of the other amplitudes' sum."""
        theta = np.array(theta, dtype=float)
        i = {n: k for k, n in enumerate(self.param_names)}
        optional = {term[0] for term in self.optional_terms}
        total = sum(theta[k] for k, p in enumerate(self.parameters) if p.amplitude and p.name not in optional)
        for amplitude in optional:
            theta[i[amplitude]] = self.TERM_SHARE * total
        return theta

    def restarts(self, theta) -> list[np.ndarray]:
        """Physical points worth a second local run after one converged at ``theta``.

        An asymmetry stuck at its bound, or an amplitude switched off (under 10⁻³ of the
        largest), leaves a lobe almost without gradient: offer the point with such asymmetries
        moved to the middle of their start ranges and such amplitudes raised to the largest.
        """
        theta = np.asarray(theta, dtype=float)
        moved = theta.copy()
        amplitudes = [k for k, p in enumerate(self.parameters) if p.amplitude]
        top = max((theta[k] for k in amplitudes), default=0.0)
        for k, p in enumerate(self.parameters):
            if p.transform == "tanh" and p.at_bound(theta[k]):
                moved[k] = 0.5 * sum(p.start)
            if p.amplitude and theta[k] < 1e-3 * top:
                moved[k] = top
        return [] if np.array_equal(moved, theta) else [moved]


_COS_REF = np.array([0.8])
"""cos θ_i of a middle light elevation, where restarts compare the lobes' weights."""


class _LobePair(Model):
    """Two HG lobes about the straight-through direction with weights set by the subclass."""

    anisotropic = False

    def weights(self, theta, cos_i):
        """(w_d (n,), w_s (n,), ∂w_d/∂θ (n, p), ∂w_s/∂θ (n, p))."""
        raise NotImplementedError

    def _eta(self, theta):
        return float(theta[self.param_names.index("eta")]) if self.anisotropic else None

    def evaluate_geometry(self, theta, geometry: DirectionPairs, jacobian: bool = True):
        theta = np.asarray(theta, dtype=float)
        names = self.param_names
        eta = self._eta(theta)
        w_d, w_s, dw_d, dw_s = self.weights(theta, geometry.cos_incident)
        a, b, c = geometry.frame_coordinates("straight")
        p_d, dpd_dg, dpd_deta = lobe_in_frame(a, b, c, float(theta[names.index("g_d")]), eta)
        p_s, dps_dg, dps_deta = lobe_in_frame(a, b, c, float(theta[names.index("g_s")]), eta)
        f = w_d * p_d + w_s * p_s
        if not jacobian:
            return f, None
        jac = dw_d * p_d[:, None] + dw_s * p_s[:, None]
        jac[:, names.index("g_d")] += w_d * dpd_dg
        jac[:, names.index("g_s")] += w_s * dps_dg
        if eta is not None:
            jac[:, names.index("eta")] += w_d * dpd_deta + w_s * dps_deta
        return f, jac

    def _shared(self, theta, total: float) -> np.ndarray:
        """``theta`` with amplitudes set so that each lobe carries ``total``/2 of weight at cos θ_i = 0.8."""
        i = {n: k for k, n in enumerate(self.param_names)}
        amp = ("A_d", "A_s") if "A_d" in i else ("k_d", "k_s")
        unit = np.array(theta, dtype=float)
        unit[i[amp[0]]] = unit[i[amp[1]]] = 1.0
        u_d, u_s, _, _ = self.weights(unit, _COS_REF)
        unit[i[amp[0]]], unit[i[amp[1]]] = 0.5 * total / u_d[0], 0.5 * total / u_s[0]
        return unit

    def restarts(self, theta) -> list[np.ndarray]:
        """Local optima worth leaving: an asymmetry at its bound, or one lobe switched off through τ
        (both plateaus where a lobe gets almost no gradient), and, where the lobes' roles are not
        interchangeable, lobes the wrong way round. Offers g moved to the middle of its start
        range with the live lobe's weight shared equally, τ reset to 1 likewise, and the
        swapped lobes."""
        theta = np.asarray(theta, dtype=float)
        i = {n: k for k, n in enumerate(self.param_names)}
        w_d, w_s, _, _ = self.weights(theta, _COS_REF)
        out = []
        for g, live in (("g_d", w_s[0]), ("g_s", w_d[0])):
            p = self.parameters[i[g]]
            if p.at_bound(theta[i[g]]):
                moved = theta.copy()
                moved[i[g]] = 0.5 * sum(p.start)
                out.append(self._shared(moved, live))
        if self.symmetric_lobes:
            return out
        amp = ("A_d", "A_s") if "A_d" in i else ("k_d", "k_s")
        swapped = theta.copy()
        for a, b in (amp, ("g_d", "g_s")):
            swapped[i[a]], swapped[i[b]] = theta[i[b]], theta[i[a]]
        out.append(swapped)
        if min(w_d[0], w_s[0]) < 1e-3 * (w_d[0] + w_s[0]):  # one lobe switched off
            reset = theta.copy()
            reset[i["tau0" if "tau0" in i else "tau"]] = 1.0
            out.append(self._shared(reset, w_d[0] + w_s[0]))
        return out

    def components(self, theta, incident):
        names = self.param_names
        w_d, w_s, _, _ = self.weights(theta, np.clip(incident[:, 2], 1e-6, 1.0))
        axis = -incident
        eta = self._eta(theta)
        lobes = [(w_d, axis, float(theta[names.index("g_d")]), eta),
                 (w_s, axis, float(theta[names.index("g_s")]), eta)]
        return lobes, np.zeros(len(incident))


class TwoLobe(_LobePair):
    """f = A_d p(μ; g_d) + A_s p(μ; g_s): the identifiable form of the paper's eq. 3."""

    name = "two-lobe"
    parameters = (A_D, G_D, A_S, G_S)
    symmetric_lobes = True

    def weights(self, theta, cos_i):
        n = len(cos_i)
        dw_d = np.zeros((n, len(theta)))
        dw_s = np.zeros((n, len(theta)))
        dw_d[:, 0] = 1.0
        dw_s[:, 2] = 1.0
        return np.full(n, theta[0]), np.full(n, theta[2]), dw_d, dw_s


class TwoLobeAniso(TwoLobe):
    """Two-lobe with both lobes stretched along weft/warp by the log factor η (energy-preserving)."""

    name = "two-lobe-aniso"
    parameters = (A_D, G_D, A_S, G_S,
                  Parameter("eta", -2.0, 2.0, "linear", (-0.5, 0.5), False,
                            "log stretch of both lobes: > 0 wider along weft (x), < 0 along warp (y)"))
    anisotropic = True


class TwoLobePath(_LobePair):
    """Paper's split with a path-length optical depth τ(θ_i) = τ₀ / cos θ_i."""

    name = "two-lobe-path"
    parameters = (Parameter("A_d", 1e-10, 1e4, "log", (1e-3, 3.0), True, "diffuse-lobe amplitude ρ k_d"),
                  G_D,
                  Parameter("A_s", 1e-10, 1e4, "log", (1e-3, 3.0), True, "directional-lobe amplitude ρ k_s"),
                  G_S,
                  Parameter("tau0", 1e-4, 50.0, "log", (0.05, 3.0), False, "optical depth at normal incidence"))

    def weights(self, theta, cos_i):
        a_d, a_s, tau0 = theta[0], theta[2], theta[4]
        att = np.exp(-tau0 / cos_i)
        n = len(cos_i)
        dw_d = np.zeros((n, 5))
        dw_s = np.zeros((n, 5))
        dw_d[:, 0] = att
        dw_s[:, 2] = -np.expm1(-tau0 / cos_i)
        dw_d[:, 4] = -a_d * att / cos_i
        dw_s[:, 4] = a_s * att / cos_i
        return a_d * att, a_s * dw_s[:, 2], dw_d, dw_s


class Paper(_LobePair):
    """The paper's eq. 3 exactly: f = ρ [k_d e^{−τ} p(μ; g_d) + k_s (1 − e^{−τ}) p(μ; g_s)]."""

    name = "paper"
    parameters = (Parameter("rho", 1e-4, 1e3, "log", (0.3, 1.0), False, "yarn density (cover)"),
                  Parameter("k_d", 1e-10, 1e4, "log", (1e-3, 3.0), True, "diffuse-transmission coefficient"),
                  Parameter("k_s", 1e-10, 1e4, "log", (1e-3, 3.0), True, "directional-transmission coefficient"),
                  Parameter("tau", 1e-4, 50.0, "log", (0.1, 3.0), False, "optical depth"),
                  G_D, G_S)

    def weights(self, theta, cos_i):
        rho, k_d, k_s, tau = theta[:4]
        att, gain = np.exp(-tau), -np.expm1(-tau)
        n = len(cos_i)
        dw_d = np.zeros((n, 6))
        dw_s = np.zeros((n, 6))
        dw_d[:, :4] = [k_d * att, rho * att, 0.0, -rho * k_d * att]
        dw_s[:, :4] = [k_s * gain, 0.0, rho * gain, rho * k_s * att]
        return np.full(n, rho * k_d * att), np.full(n, rho * k_s * gain), dw_d, dw_s

    def canonical(self, theta) -> np.ndarray:
        """Lobes ordered g_d ≤ g_s: swapping (k_d e^{−τ}, g_d) with (k_s (1 − e^{−τ}), g_s) gives the same f."""
        theta = np.array(theta, dtype=float)
        rho, k_d, k_s, tau, g_d, g_s = theta
        if g_d > g_s:
            ratio = np.expm1(tau)  # (1 − e^{−τ}) / e^{−τ}
            theta[1:3] = k_s * ratio, k_d / ratio
            theta[4:6] = g_s, g_d
        return theta


def _stretch(name, description):
    return Parameter(name, -2.0, 2.0, "linear", (-0.5, 0.5), False, description)


class TwoLobeStreak(Model):
    """Two stretched lobes, the two yarn systems' streaks, and an exit mask.

    f = |cos θ_o|^κ [A_d L(ω_o; g_d, η_d) + A_s L(ω_o; g_s, η_s) + A_x S_x(ω_o) + A_y S_y(ω_o)]

    * L: HG lobes about s stretched along weft/warp (:func:`fit.lobes.lobe`), each with its
      own stretch: the diffuse light of an uneven weave spreads along one yarn direction
      while the light through the gaps between yarns spreads along the other.
    * S_x, S_y: the cones of light scattered by the weft (x) and warp (y) yarns
      (:mod:`fit.streaks`), widths w_x, w_y, forwardness round the cone r_x, r_y: the cross
      through the peak of measured BSDFs.
    * |cos θ_o|^κ: the yarns' relief hides the sheet's far side from grazing cameras
      (a Minnaert-type exit factor; κ = 0 switches it off).

    Every term but the mask integrates to its amplitude over the sphere. On the measured
    Mecho shade fabric (front T to 50°, patch-averaged) it reaches log₁₀ RMS 0.1183 against
    0.1865 for ``two-lobe-aniso`` and 0.2017 for ``two-lobe`` (``tests/test_fit_mecho.py``).
    """

    name = "two-lobe-streak"
    parameters = (A_D, G_D, _stretch("eta_d", "log stretch of the diffuse lobe (> 0 wider along weft x)"),
                  A_S, G_S, _stretch("eta_s", "log stretch of the directional lobe (> 0 wider along weft x)"),
                  _amplitude("A_x", "weft-streak amplitude (yarns along x)"),
                  Parameter("w_x", 0.01, 2.0, "log", (0.05, 0.8), False, "weft-streak width in ω·x"),
                  _asymmetry("r_x", "weft-streak forwardness round the cone (wrapped Cauchy)", (-0.3, 0.6)),
                  _amplitude("A_y", "warp-streak amplitude (yarns along y)"),
                  Parameter("w_y", 0.01, 2.0, "log", (0.05, 0.8), False, "warp-streak width in ω·y"),
                  _asymmetry("r_y", "warp-streak forwardness round the cone (wrapped Cauchy)", (-0.3, 0.6)),
                  Parameter("kappa", -0.5, 3.0, "linear", (0.0, 1.0), False,
                            "exit-mask exponent: f ∝ |cos θ_o|^κ"))
    _LOBES = (("A_d", "g_d", "eta_d"), ("A_s", "g_s", "eta_s"))
    _STREAKS = (("A_x", "w_x", "r_x", "x"), ("A_y", "w_y", "r_y", "y"))
    optional_terms = tuple(streak[:3] for streak in _STREAKS)

    def evaluate_geometry(self, theta, geometry: DirectionPairs, jacobian: bool = True):
        theta = np.asarray(theta, dtype=float)
        i = {n: k for k, n in enumerate(self.param_names)}
        a, b, c = geometry.frame_coordinates("straight")
        parts = []  # (amplitude index, value, [(index, ∂value/∂parameter)])
        for amp, g, eta in self._LOBES:
            value, d_g, d_eta = lobe_in_frame(a, b, c, float(theta[i[g]]), float(theta[i[eta]]))
            parts.append((i[amp], value, [(i[g], d_g), (i[eta], d_eta)]))
        for amp, width, forward, axis in self._STREAKS:
            t, t0, cos_dpsi = geometry.yarn_coordinates(YARN_AXES[axis])
            value, d_w, d_r = streak(t, t0, float(theta[i[width]]), cos_dpsi, float(theta[i[forward]]))
            parts.append((i[amp], value, [(i[width], d_w), (i[forward], d_r)]))
        log_cos = geometry.log_cos_outgoing
        mask = np.exp(theta[i["kappa"]] * log_cos)
        base = sum(theta[k] * value for k, value, _ in parts)
        f = mask * base
        if not jacobian:
            return f, None
        rows = np.empty((len(theta), len(f)))  # ∂f/∂θ_j as rows: contiguous writes, returned transposed
        for k, value, derivatives in parts:
            rows[k] = value
            for j, d in derivatives:
                np.multiply(d, theta[k], out=rows[j])
        rows[i["kappa"]] = base * log_cos  # ∂f/∂κ = f ln|cos θ_o|; every row is written before the mask
        rows *= mask
        return f, rows.T

    def hemispherical_terms(self, theta, incident) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        i = {n: k for k, n in enumerate(self.param_names)}
        power = 1.0 + theta[i["kappa"]]
        axis = -incident
        total = np.zeros(len(incident))
        for amp, g, eta in self._LOBES:
            total += theta[i[amp]] * hemispherical_lobe(axis, float(theta[i[g]]), float(theta[i[eta]]),
                                                        side=self.side, power=power)
        for amp, width, forward, name in self._STREAKS:
            total += theta[i[amp]] * hemispherical_streak(name, axis, float(theta[i[width]]), float(theta[i[forward]]),
                                                          side=self.side, power=power)
        return total

    def canonical(self, theta) -> np.ndarray:
        """Lobes ordered g_d ≤ g_s (swapping (A, g, η) of the two lobes gives the same f)."""
        theta = np.array(theta, dtype=float)
        i = {n: k for k, n in enumerate(self.param_names)}
        if theta[i["g_d"]] > theta[i["g_s"]]:
            for a, b in zip(*self._LOBES):
                theta[i[a]], theta[i[b]] = theta[i[b]], theta[i[a]]
        return theta


class ReflectLobe(Model):
    """Reflection side: f_r = A_l / π + A_r p(ω_o · ω_i; g_r), a lobe about the light direction ω_i.

    g_r > 0 reflects back towards the light (retro-reflection); g_r < 0 is the same as a
    forward-scattering lobe about the straight-through direction s = −ω_i, which in the front
    hemisphere grows towards grazing cameras opposite the light, as light scattered forwards
    in the yarns' first layers does (the simulated plain weave: log₁₀ RMS 0.096 against 0.21
    for a lobe about the mirror direction).
    """

    name = "reflect-lobe"
    side = "R"
    parameters = (Parameter("A_l", 1e-10, 1e4, "log", (1e-3, 3.0), True, "Lambertian reflectance"),
                  Parameter("A_r", 1e-10, 1e4, "log", (1e-3, 3.0), True, "lobe amplitude"),
                  _asymmetry("g_r", "lobe HG asymmetry about the light direction (< 0: forwards)", (-0.9, 0.9)))

    def evaluate_geometry(self, theta, geometry: DirectionPairs, jacobian: bool = True):
        a_l, a_r, g_r = (float(v) for v in theta)
        p, dp_dg, _ = lobe_in_frame(None, None, geometry.frame_coordinates("incident")[2], g_r)
        f = a_l / np.pi + a_r * p
        if not jacobian:
            return f, None
        return f, np.stack([np.full_like(p, 1.0 / np.pi), p, a_r * dp_dg], axis=1)

    def components(self, theta, incident):
        a_l, a_r, g_r = (float(v) for v in theta)
        return [(np.full(len(incident), a_r), np.asarray(incident, dtype=float), g_r, None)], np.full(len(incident), a_l)


_MODELS = {cls.name: cls for cls in (Paper, TwoLobe, TwoLobePath, TwoLobeAniso, TwoLobeStreak, ReflectLobe)}
MODEL_NAMES: tuple[str, ...] = tuple(_MODELS)
"""Names accepted by :func:`get_model` (``auto`` is handled by :mod:`fit.selection`)."""


def get_model(name: str) -> Model:
    """The model called ``name`` (one of :data:`MODEL_NAMES`).

    Raises
    ------
    InputError
        For an unknown name, listing the known ones.
    """
    from weave.errors import InputError

    try:
        return _MODELS[name]()
    except KeyError:
        raise InputError(f"unknown model {name!r}; choose one of {', '.join(MODEL_NAMES)}",
                         section="--model") from None
