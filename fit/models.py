"""Macroscopic BSSTDF models: the paper's eq. 3, its identifiable forms, and a reflection lobe.

Conventions (docs/formats.md): ``incident`` (n, 3) are unit vectors towards the light (z > 0),
``outgoing`` (n, 3) towards the camera (z < 0 in transmission). s = −incident is the
straight-through direction, μ = ω_o · s, p(μ; g) the HG function (:mod:`sim.hg`);
ϑ_i and ϑ_o are the light's and the camera's polar angles from the normal (θ is the formats doc's
azimuth). Every model returns the BSSTDF in sr⁻¹.

| name | f_t | parameters |
| --- | --- | --- |
| ``paper`` | ρ [k_d e^{−τ} p(μ; g_d) + k_s (1 − e^{−τ}) p(μ; g_s)] | ρ, k_d, k_s, τ, g_d, g_s |
| ``two-lobe`` | A_d p(μ; g_d) + A_s p(μ; g_s) | A_d, g_d, A_s, g_s |
| ``two-lobe-path`` | A_d e^{−τ₀/cos ϑ_i} p(μ; g_d) + A_s (1 − e^{−τ₀/cos ϑ_i}) p(μ; g_s) | A_d, g_d, A_s, g_s, tau0 |
| ``two-lobe-aniso`` | two-lobe with both lobes stretched by η along weft/warp (:mod:`fit.lobes`) | A_d, g_d, A_s, g_s, eta |
| ``two-lobe-streak`` | (cos ϑ_o)^κ × [two stretched lobes + yarn streaks (:mod:`fit.streaks`)] | the lobes' + eta_d, eta_s, A_x, w_x, r_x, A_y, w_y, r_y, kappa |
| ``reflect-lobe`` | A_l/π + A_r p(ω_o · ω_i; g_r), a lobe about the light direction | A_l, A_r, g_r |

In ``paper`` only A_d = ρ k_d e^{−τ}, A_s = ρ k_s (1 − e^{−τ}), g_d, g_s are determined
by one sweep (its Jacobian has rank 4 of 6); ``two-lobe-path`` keeps the paper's split of
diffuse (e^{−τ}) and directional (1 − e^{−τ}) but lets τ grow with the path through the
cloth, which the light elevations separate.

Each parameter (:class:`fit.parameters.Parameter`) has physical bounds and a smooth internal
coordinate for the optimiser: ``log`` (value = eˣ) for amplitudes and depths, ``tanh``
(g = G_MAX · tanh x) for asymmetries, ``linear`` for the stretches η and the mask exponent κ;
the internal box is finite, so every start evaluates to finite numbers.

A parameter vector ``params`` (p,) holds physical values in :attr:`Model.param_names`
order; :attr:`Model.param_index`, :meth:`Model.unpack` and :meth:`Model.pack` convert
between it and names.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from functools import cached_property

import numpy as np

from fit.direction_pairs import DirectionPairs
from fit.hemisphere import HEMISPHERE_NODES
from fit.lobes import hemispherical_lobe, lobe_in_frame
from fit.parameters import Parameter
from fit.streaks import YARN_AXES, hemispherical_streak, streak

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

    @cached_property
    def param_index(self) -> dict[str, int]:
        """Parameter name -> its position in a parameter vector."""
        return {n: k for k, n in enumerate(self.param_names)}

    def unpack(self, params) -> dict[str, float]:
        """A parameter vector (p,) as name -> float."""
        return {n: float(v) for n, v in zip(self.param_names, params)}

    def pack(self, values: Mapping[str, float]) -> np.ndarray:
        """name -> value (every parameter) as a parameter vector (p,)."""
        return np.array([values[n] for n in self.param_names], dtype=float)

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """Physical bounds per parameter."""
        return [(p.lower, p.upper) for p in self.parameters]

    def __repr__(self) -> str:
        return f"<Model {self.name} ({', '.join(self.param_names)})>"

    # -- evaluation -------------------------------------------------------------------
    def evaluate(self, params, incident, outgoing) -> np.ndarray:
        """BSSTDF (n,), sr⁻¹, at physical parameters ``params`` (p,)."""
        return self.evaluate_with_jacobian(params, incident, outgoing, jacobian=False)[0]

    def jacobian(self, params, incident, outgoing) -> np.ndarray:
        """Analytic ∂f/∂params (n, p) with respect to the physical parameters."""
        return self.evaluate_with_jacobian(params, incident, outgoing, jacobian=True)[1]

    def evaluate_with_jacobian(self, params, incident, outgoing, jacobian: bool = True):
        """(f (n,), ∂f/∂params (n, p) or None)."""
        return self.evaluate_geometry(params, DirectionPairs(incident, outgoing), jacobian)

    def evaluate_geometry(self, params, geometry: DirectionPairs, jacobian: bool = True):
        """:meth:`evaluate_with_jacobian` on a prepared :class:`~fit.direction_pairs.DirectionPairs`, whose
        parameter-free quantities are computed once and reused by every evaluation of a fit."""
        raise NotImplementedError

    # -- integrals --------------------------------------------------------------------
    def components(self, params, incident):
        """The model as a sum of lobes: list of (weight (m,), axis (m, 3), g, eta), and a Lambertian weight (m,)."""
        raise NotImplementedError

    def hemispherical(self, params, incident, warn: bool = True, nodes: int = HEMISPHERE_NODES) -> np.ndarray:
        """Directional-hemispherical integral ∫ f |cos ϑ_o| dω_o over the model's side, (m,).

        ``nodes``: quadrature nodes per dimension of each lobe and streak (nodes × 2 nodes).
        Warns (RuntimeWarning) where it exceeds 1: such parameters create energy.
        """
        incident = np.atleast_2d(np.asarray(incident, dtype=float))
        total = self.hemispherical_terms(np.asarray(params, dtype=float), incident, nodes)
        if warn and np.any(total > 1.0 + 1e-9):
            warnings.warn(f"model {self.name}: directional-hemispherical integral up to {total.max():.4g} > 1 "
                          "(the parameters create energy)", RuntimeWarning, stacklevel=2)
        return total

    def hemispherical_terms(self, params, incident, nodes: int = HEMISPHERE_NODES) -> np.ndarray:
        """The integral without the warning (m,): by default the sum over :meth:`components`."""
        lobes, lambert = self.components(params, incident)
        total = np.array(lambert, dtype=float, copy=True)
        for weight, axis, g, eta in lobes:
            total += weight * hemispherical_lobe(axis, g, eta, side=self.side, nodes=nodes)
        return total

    # -- coordinates ------------------------------------------------------------------
    def to_internal(self, params) -> np.ndarray:
        return np.array([p.to_internal(v) for p, v in zip(self.parameters, params)], dtype=float)

    def to_physical(self, x) -> np.ndarray:
        return np.array([p.to_physical(v) for p, v in zip(self.parameters, x)], dtype=float)

    def dphysical(self, x) -> np.ndarray:
        return np.array([p.dphysical(v) for p, v in zip(self.parameters, x)], dtype=float)

    def canonical(self, params) -> np.ndarray:
        """The same model with lobes in a fixed order (g_d ≤ g_s) where the lobes can swap."""
        params = np.array(params, dtype=float)
        if self.symmetric_lobes:
            i = self.param_index
            if params[i["g_d"]] > params[i["g_s"]]:
                for a, b in (("A_d", "A_s"), ("g_d", "g_s")):
                    params[i[a]], params[i[b]] = params[i[b]], params[i[a]]
        return params

    optional_terms: tuple[tuple[str, ...], ...] = ()
    """Terms the model adds to a nested smaller model, each as (amplitude, its shape parameters).

    A multi-start fits the nested model first from each start (:meth:`nested_fixed`: these
    terms switched off, their shapes held at the start's values) and only then the whole
    model with the terms switched on (:meth:`switch_on`). Started at once, such terms take
    over a lobe's role or switch themselves off (plateaus without gradient) from most starts."""

    TERM_SHARE = 0.1
    """Amplitude an optional term is switched on with, relative to the nested model's total
    amplitude: small enough that the term does not push the nested model's lobes away, large
    enough to give it a gradient; the starts' agreement barely depends on the share in that
    range and worsens as it approaches 1."""

    def nested_fixed(self, params) -> dict:
        """Parameters held in the nested model's fit from physical ``params`` (name -> value):
        each optional term's amplitude at its lower bound, its shape parameters at ``params``."""
        i = self.param_index
        fixed = {}
        for amplitude, *shape in self.optional_terms:
            fixed[amplitude] = self.parameters[i[amplitude]].lower
            fixed.update({n: float(params[i[n]]) for n in shape})
        return fixed

    def switch_on(self, params) -> np.ndarray:
        """``params`` (the nested model's optimum) with each optional term's amplitude set to
        :data:`TERM_SHARE` of the other amplitudes' sum."""
        params = np.array(params, dtype=float)
        i = self.param_index
        optional = {term[0] for term in self.optional_terms}
        total = sum(params[k] for k, p in enumerate(self.parameters) if p.amplitude and p.name not in optional)
        for amplitude in optional:
            params[i[amplitude]] = self.TERM_SHARE * total
        return params

    def restarts(self, params) -> list[np.ndarray]:
        """Physical points worth a second local run after one converged at ``params``.

        An asymmetry stuck at its bound, or an amplitude switched off (under 10⁻³ of the
        largest), leaves a lobe almost without gradient: offer the point with such asymmetries
        moved to the middle of their start ranges and such amplitudes raised to the largest.
        """
        params = np.asarray(params, dtype=float)
        moved = params.copy()
        amplitudes = [k for k, p in enumerate(self.parameters) if p.amplitude]
        top = max((params[k] for k in amplitudes), default=0.0)
        for k, p in enumerate(self.parameters):
            if p.transform == "tanh" and p.at_bound(params[k]):
                moved[k] = 0.5 * sum(p.start)
            if p.amplitude and params[k] < 1e-3 * top:
                moved[k] = top
        return [] if np.array_equal(moved, params) else [moved]


_COS_REF = np.array([0.8])
"""cos ϑ_i of a middle light elevation, where restarts compare the lobes' weights."""


class _LobePair(Model):
    """Two HG lobes about the straight-through direction with weights set by the subclass."""

    anisotropic = False

    def weights(self, params, cos_i):
        """(w_d (n,), w_s (n,), ∂w_d/∂params (n, p), ∂w_s/∂params (n, p)) at cos ϑ_i ``cos_i`` (n,)."""
        raise NotImplementedError

    def _eta(self, params):
        return float(params[self.param_index["eta"]]) if self.anisotropic else None

    def evaluate_geometry(self, params, geometry: DirectionPairs, jacobian: bool = True):
        params = np.asarray(params, dtype=float)
        i = self.param_index
        eta = self._eta(params)
        w_d, w_s, dw_d, dw_s = self.weights(params, geometry.cos_incident)
        a, b, c = geometry.frame_coordinates("straight")
        p_d, dpd_dg, dpd_deta = lobe_in_frame(a, b, c, float(params[i["g_d"]]), eta, jacobian)
        p_s, dps_dg, dps_deta = lobe_in_frame(a, b, c, float(params[i["g_s"]]), eta, jacobian)
        f = w_d * p_d + w_s * p_s
        if not jacobian:
            return f, None
        jac = dw_d * p_d[:, None] + dw_s * p_s[:, None]
        jac[:, i["g_d"]] += w_d * dpd_dg
        jac[:, i["g_s"]] += w_s * dps_dg
        if eta is not None:
            jac[:, i["eta"]] += w_d * dpd_deta + w_s * dps_deta
        return f, jac

    def _shared(self, params, total: float) -> np.ndarray:
        """``params`` with amplitudes set so that each lobe carries ``total``/2 of weight at cos ϑ_i = 0.8."""
        i = self.param_index
        amp = ("A_d", "A_s") if "A_d" in i else ("k_d", "k_s")
        unit = np.array(params, dtype=float)
        unit[i[amp[0]]] = unit[i[amp[1]]] = 1.0
        u_d, u_s, _, _ = self.weights(unit, _COS_REF)
        unit[i[amp[0]]], unit[i[amp[1]]] = 0.5 * total / u_d[0], 0.5 * total / u_s[0]
        return unit

    def restarts(self, params) -> list[np.ndarray]:
        """Local optima worth leaving: an asymmetry at its bound, or one lobe switched off through τ
        (both plateaus where a lobe gets almost no gradient), and, where the lobes' roles are not
        interchangeable, lobes the wrong way round. Offers g moved to the middle of its start
        range with the live lobe's weight shared equally, τ reset to 1 likewise, and the
        swapped lobes."""
        params = np.asarray(params, dtype=float)
        i = self.param_index
        w_d, w_s, _, _ = self.weights(params, _COS_REF)
        out = []
        for g, live in (("g_d", w_s[0]), ("g_s", w_d[0])):
            p = self.parameters[i[g]]
            if p.at_bound(params[i[g]]):
                moved = params.copy()
                moved[i[g]] = 0.5 * sum(p.start)
                out.append(self._shared(moved, live))
        if self.symmetric_lobes:
            return out
        amp = ("A_d", "A_s") if "A_d" in i else ("k_d", "k_s")
        swapped = params.copy()
        for a, b in (amp, ("g_d", "g_s")):
            swapped[i[a]], swapped[i[b]] = params[i[b]], params[i[a]]
        out.append(swapped)
        if min(w_d[0], w_s[0]) < 1e-3 * (w_d[0] + w_s[0]):  # one lobe switched off
            reset = params.copy()
            reset[i["tau0" if "tau0" in i else "tau"]] = 1.0
            out.append(self._shared(reset, w_d[0] + w_s[0]))
        return out

    def components(self, params, incident):
        i = self.param_index
        w_d, w_s, _, _ = self.weights(params, np.clip(incident[:, 2], 1e-6, 1.0))
        axis = -incident
        eta = self._eta(params)
        lobes = [(w_d, axis, float(params[i["g_d"]]), eta),
                 (w_s, axis, float(params[i["g_s"]]), eta)]
        return lobes, np.zeros(len(incident))


class TwoLobe(_LobePair):
    """f = A_d p(μ; g_d) + A_s p(μ; g_s): the identifiable form of the paper's eq. 3."""

    name = "two-lobe"
    parameters = (A_D, G_D, A_S, G_S)
    symmetric_lobes = True

    def weights(self, params, cos_i):
        i = self.param_index
        n = len(cos_i)
        dw_d = np.zeros((n, len(params)))
        dw_s = np.zeros((n, len(params)))
        dw_d[:, i["A_d"]] = 1.0
        dw_s[:, i["A_s"]] = 1.0
        return np.full(n, params[i["A_d"]]), np.full(n, params[i["A_s"]]), dw_d, dw_s


class TwoLobeAniso(TwoLobe):
    """Two-lobe with both lobes stretched along weft/warp by the log factor η (energy-preserving)."""

    name = "two-lobe-aniso"
    parameters = (A_D, G_D, A_S, G_S,
                  Parameter("eta", -2.0, 2.0, "linear", (-0.5, 0.5), False,
                            "log stretch of both lobes: > 0 wider along weft (x), < 0 along warp (y)"))
    anisotropic = True


class TwoLobePath(_LobePair):
    """Paper's split with a path-length optical depth τ(ϑ_i) = τ₀ / cos ϑ_i."""

    name = "two-lobe-path"
    parameters = (Parameter("A_d", 1e-10, 1e4, "log", (1e-3, 3.0), True, "diffuse-lobe amplitude ρ k_d"),
                  G_D,
                  Parameter("A_s", 1e-10, 1e4, "log", (1e-3, 3.0), True, "directional-lobe amplitude ρ k_s"),
                  G_S,
                  Parameter("tau0", 1e-4, 50.0, "log", (0.05, 3.0), False, "optical depth at normal incidence"))

    def weights(self, params, cos_i):
        i = self.param_index
        a_d, a_s, tau0 = params[i["A_d"]], params[i["A_s"]], params[i["tau0"]]
        att = np.exp(-tau0 / cos_i)
        n = len(cos_i)
        dw_d = np.zeros((n, len(params)))
        dw_s = np.zeros((n, len(params)))
        dw_d[:, i["A_d"]] = att
        dw_s[:, i["A_s"]] = -np.expm1(-tau0 / cos_i)
        dw_d[:, i["tau0"]] = -a_d * att / cos_i
        dw_s[:, i["tau0"]] = a_s * att / cos_i
        return a_d * att, a_s * dw_s[:, i["A_s"]], dw_d, dw_s


class Paper(_LobePair):
    """The paper's eq. 3 exactly: f = ρ [k_d e^{−τ} p(μ; g_d) + k_s (1 − e^{−τ}) p(μ; g_s)]."""

    name = "paper"
    parameters = (Parameter("rho", 1e-4, 1e3, "log", (0.3, 1.0), False, "yarn density (cover)"),
                  Parameter("k_d", 1e-10, 1e4, "log", (1e-3, 3.0), True, "diffuse-transmission coefficient"),
                  Parameter("k_s", 1e-10, 1e4, "log", (1e-3, 3.0), True, "directional-transmission coefficient"),
                  Parameter("tau", 1e-4, 50.0, "log", (0.1, 3.0), False, "optical depth"),
                  G_D, G_S)

    def weights(self, params, cos_i):
        i = self.param_index
        rho, k_d, k_s, tau = (params[i[n]] for n in ("rho", "k_d", "k_s", "tau"))
        att, gain = np.exp(-tau), -np.expm1(-tau)
        n = len(cos_i)
        dw_d = np.zeros((n, len(params)))
        dw_s = np.zeros((n, len(params)))
        dw_d[:, i["rho"]], dw_d[:, i["k_d"]], dw_d[:, i["tau"]] = k_d * att, rho * att, -rho * k_d * att
        dw_s[:, i["rho"]], dw_s[:, i["k_s"]], dw_s[:, i["tau"]] = k_s * gain, rho * gain, rho * k_s * att
        return np.full(n, rho * k_d * att), np.full(n, rho * k_s * gain), dw_d, dw_s

    def canonical(self, params) -> np.ndarray:
        """Lobes ordered g_d ≤ g_s: swapping (k_d e^{−τ}, g_d) with (k_s (1 − e^{−τ}), g_s) gives the same f."""
        params = np.array(params, dtype=float)
        i, v = self.param_index, self.unpack(params)
        if v["g_d"] > v["g_s"]:
            ratio = np.expm1(v["tau"])  # (1 − e^{−τ}) / e^{−τ}
            params[i["k_d"]], params[i["k_s"]] = v["k_s"] * ratio, v["k_d"] / ratio
            params[i["g_d"]], params[i["g_s"]] = v["g_s"], v["g_d"]
        return params


def _stretch(name, description):
    return Parameter(name, -2.0, 2.0, "linear", (-0.5, 0.5), False, description)


class TwoLobeStreak(Model):
    """Two stretched lobes, the two yarn systems' streaks, and an exit mask.

    f = |cos ϑ_o|^κ [A_d L(ω_o; g_d, η_d) + A_s L(ω_o; g_s, η_s) + A_x S_x(ω_o) + A_y S_y(ω_o)]

    * L: HG lobes about s stretched along weft/warp (:func:`fit.lobes.lobe`), each with its
      own stretch: the diffuse light of an uneven weave spreads along one yarn direction
      while the light through the gaps between yarns spreads along the other.
    * S_x, S_y: the cones of light scattered by the weft (x) and warp (y) yarns
      (:mod:`fit.streaks`), widths w_x, w_y, forwardness round the cone r_x, r_y: the cross
      through the peak of measured BSDFs.
    * |cos ϑ_o|^κ: the yarns' relief hides the sheet's far side from grazing cameras
      (a Minnaert-type exit factor; κ = 0 switches it off).

    Every term but the mask integrates to its amplitude over the sphere. On the measured
    Mecho shade fabric it fits clearly closer than ``two-lobe-aniso`` and ``two-lobe``
    (``tests/test_fit_mecho.py`` pins its figure).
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
                            "exit-mask exponent: f ∝ |cos ϑ_o|^κ"))
    _LOBES = (("A_d", "g_d", "eta_d"), ("A_s", "g_s", "eta_s"))
    _STREAKS = (("A_x", "w_x", "r_x", "x"), ("A_y", "w_y", "r_y", "y"))
    optional_terms = tuple(streak[:3] for streak in _STREAKS)

    def evaluate_geometry(self, params, geometry: DirectionPairs, jacobian: bool = True):
        params = np.asarray(params, dtype=float)
        i = self.param_index
        a, b, c = geometry.frame_coordinates("straight")
        parts = []  # (amplitude index, value, [(index, ∂value/∂parameter)])
        for amp, g, eta in self._LOBES:
            value, d_g, d_eta = lobe_in_frame(a, b, c, float(params[i[g]]), float(params[i[eta]]), jacobian)
            parts.append((i[amp], value, [(i[g], d_g), (i[eta], d_eta)]))
        for amp, width, forward, axis in self._STREAKS:
            t, t0, cos_dpsi = geometry.yarn_coordinates(YARN_AXES[axis])
            value, d_w, d_r = streak(t, t0, float(params[i[width]]), cos_dpsi, float(params[i[forward]]), jacobian)
            parts.append((i[amp], value, [(i[width], d_w), (i[forward], d_r)]))
        log_cos = geometry.log_cos_outgoing
        mask = np.exp(params[i["kappa"]] * log_cos)
        base = sum(params[k] * value for k, value, _ in parts)
        f = mask * base
        if not jacobian:
            return f, None
        rows = np.empty((len(params), len(f)))  # ∂f/∂params_j as rows: contiguous writes, returned transposed
        for k, value, derivatives in parts:
            rows[k] = value
            for j, d in derivatives:
                np.multiply(d, params[k], out=rows[j])
        rows[i["kappa"]] = base * log_cos  # ∂f/∂κ = f ln|cos ϑ_o|; every row is written before the mask
        rows *= mask
        return f, rows.T

    def hemispherical_terms(self, params, incident, nodes: int = HEMISPHERE_NODES) -> np.ndarray:
        params = np.asarray(params, dtype=float)
        i = self.param_index
        power = 1.0 + params[i["kappa"]]
        axis = -incident
        total = np.zeros(len(incident))
        for amp, g, eta in self._LOBES:
            total += params[i[amp]] * hemispherical_lobe(axis, float(params[i[g]]), float(params[i[eta]]),
                                                        side=self.side, power=power, nodes=nodes)
        for amp, width, forward, name in self._STREAKS:
            total += params[i[amp]] * hemispherical_streak(name, axis, float(params[i[width]]), float(params[i[forward]]),
                                                          side=self.side, power=power, nodes=nodes)
        return total

    def canonical(self, params) -> np.ndarray:
        """Lobes ordered g_d ≤ g_s (swapping (A, g, η) of the two lobes gives the same f)."""
        params = np.array(params, dtype=float)
        i = self.param_index
        if params[i["g_d"]] > params[i["g_s"]]:
            for a, b in zip(*self._LOBES):
                params[i[a]], params[i[b]] = params[i[b]], params[i[a]]
        return params


class ReflectLobe(Model):
    """Reflection side: f_r = A_l / π + A_r p(ω_o · ω_i; g_r), a lobe about the light direction ω_i.

    g_r > 0 reflects back towards the light (retro-reflection); g_r < 0 is the same as a
    forward-scattering lobe about the straight-through direction s = −ω_i, which in the front
    hemisphere grows towards grazing cameras opposite the light, as light scattered forwards
    in the yarns' first layers does; on the simulated plain weave it fits far closer than a
    lobe about the mirror direction.
    """

    name = "reflect-lobe"
    side = "R"
    parameters = (Parameter("A_l", 1e-10, 1e4, "log", (1e-3, 3.0), True, "Lambertian reflectance"),
                  Parameter("A_r", 1e-10, 1e4, "log", (1e-3, 3.0), True, "lobe amplitude"),
                  _asymmetry("g_r", "lobe HG asymmetry about the light direction (< 0: forwards)", (-0.9, 0.9)))

    def evaluate_geometry(self, params, geometry: DirectionPairs, jacobian: bool = True):
        v = self.unpack(params)
        p, dp_dg, _ = lobe_in_frame(None, None, geometry.frame_coordinates("incident")[2], v["g_r"], None, jacobian)
        f = v["A_l"] / np.pi + v["A_r"] * p
        if not jacobian:
            return f, None
        columns = {"A_l": np.full_like(p, 1.0 / np.pi), "A_r": p, "g_r": v["A_r"] * dp_dg}
        return f, np.stack([columns[n] for n in self.param_names], axis=1)

    def components(self, params, incident):
        v = self.unpack(params)
        a_l, a_r, g_r = v["A_l"], v["A_r"], v["g_r"]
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
