"""The fitting objective: weighted log₁₀ residuals, noise floor, censoring, robust loss.

For a usable point i with value v_i and prediction m_i(params),

    r_i = (log₁₀ m_i − log₁₀ v_i) / σ_i,   σ_i = √(σ_stat,i² + σ_floor²),

with σ_stat,i = stderr_i / (v_i ln 10) (delta method; 0 without standard errors) and
σ_floor a model-error floor in log₁₀ units, so that no point is trusted beyond what a
few-parameter model can reach. A *clipped* (saturated) point only says m_i ≥ v_i is
allowed: its residual is min(0, ·), zero once the model reaches the clip level; a point
read at the exposure's *floor* (``below_floor``) only says m_i ≤ v_i: residual max(0, ·).
The loss is ½ Σ ρ(r_i²): ρ(z) = z (least squares), or the robust ``soft_l1``,
2 c² (√(1 + z/c²) − 1), or ``cauchy``, c² ln(1 + z/c²), with scale c in σ units.

*Noise floor*: points with v_i ≤ ``floor_rel`` · max(v), and, where standard errors
exist, points with v_i < ``min_snr`` · stderr_i carry no usable log₁₀ information and
are left out (counted in the metrics).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fit.sweep_data import SweepData
from fit.models import Model
from fit.prediction import EvaluationPoints, evaluation_points, predict_points

LN10 = np.log(10.0)
TINY = 1e-300
ROBUST_LOSSES = ("soft_l1", "cauchy")


def log10_residual(prediction, value) -> np.ndarray:
    """log₁₀ prediction − log₁₀ value, elementwise, with the prediction floored at :data:`TINY`.

    The floor keeps a model that predicts zero (or underflows) finite: such a point then
    shows a large negative residual instead of −inf. ``value`` must be positive.
    """
    return np.log10(np.maximum(prediction, TINY)) - np.log10(value)


def log10_rms(prediction, value) -> float:
    """RMS of :func:`log10_residual` over the points given (the fits' and baselines' figure)."""
    return float(np.sqrt(np.mean(log10_residual(prediction, value) ** 2)))


@dataclass
class ObjectiveOptions:
    """Settings of the objective (defaults carry their reasons).

    Attributes
    ----------
    sigma_floor : float, log₁₀ units
        Model-error floor added in quadrature to each point's σ (0.01 ≈ 2.3 %).
    floor_rel : float
        Points at or below this fraction of the sweep's maximum are below the noise floor.
    min_snr : float
        With standard errors, points with value < min_snr · stderr are below the noise floor.
    robust : str or None
        None, ``"soft_l1"`` or ``"cauchy"``.
    robust_scale : float, σ units
        Residual size where the robust loss starts to discount (3 σ).
    """

    sigma_floor: float = 0.01
    floor_rel: float = 1e-6
    min_snr: float = 2.0
    robust: str | None = None
    robust_scale: float = 3.0


def censored_points(data: SweepData) -> np.ndarray:
    """Boolean mask (n,) of points that are bounds, not values (clipped or at the exposure floor)."""
    return data.clipped | (data.below_floor if data.below_floor is not None else False)


def usable_points(data: SweepData, options: ObjectiveOptions) -> np.ndarray:
    """Boolean mask (n,) of points above the noise floor (clipped points always count)."""
    v = data.value
    positive = v[v > 0]
    floor = options.floor_rel * positive.max() if positive.size else np.inf
    usable = v > floor
    if data.stderr is not None:
        usable &= ~(data.stderr > 0) | (v >= options.min_snr * data.stderr)
    return usable | (censored_points(data) & (v > 0))


@dataclass
class Objective:
    """Loss and gradient of one model on one sweep, in the optimiser's internal coordinates.

    Parameters
    ----------
    model : Model
    data : SweepData
    fixed : dict name -> physical value
        Parameters held fixed; the others are free.
    options : ObjectiveOptions
    subset : (n,) bool, optional
        Further restrict the points used (cross-validation).
    points : EvaluationPoints, optional
        ``evaluation_points(data)`` prepared before (its cached geometry is then shared by
        every objective on the same data, e.g. the cross-validation folds).
    """

    model: Model
    data: SweepData
    fixed: dict = field(default_factory=dict)
    options: ObjectiveOptions = field(default_factory=ObjectiveOptions)
    subset: np.ndarray | None = None
    points: EvaluationPoints | None = None

    def __post_init__(self):
        names = self.model.param_names
        unknown = set(self.fixed) - set(names)
        if unknown:
            raise ValueError(f"fixed parameters {sorted(unknown)} not in model {self.model.name}")
        self.free = np.array([n not in self.fixed for n in names])
        self.free_parameters = [p for p, f in zip(self.model.parameters, self.free) if f]
        self.base_params = np.array([self.fixed.get(n, np.nan) for n in names], dtype=float)
        if self.points is None:
            self.points = evaluation_points(self.data)
        use = usable_points(self.data, self.options)
        if self.subset is not None:
            use &= self.subset
        self.use = use
        v = self.data.value[use]
        self.value = v
        sig = np.zeros_like(v)
        if self.data.stderr is not None:
            sig = self.data.stderr[use] / (v * LN10)
        self.sigma = np.sqrt(sig ** 2 + self.options.sigma_floor ** 2)
        self.sigma[self.sigma <= 0] = 1.0
        self.censored = self.data.clipped[use]
        self.floored = (self.data.below_floor[use] if self.data.below_floor is not None
                        else np.zeros(len(v), dtype=bool))
        self.evaluations = 0
        if self.options.robust not in (None, *ROBUST_LOSSES):
            raise ValueError(f"robust loss must be one of {ROBUST_LOSSES}, got {self.options.robust!r}")

    # -- coordinates -------------------------------------------------------------------
    @property
    def n_free(self) -> int:
        return int(self.free.sum())

    def params_of(self, x_free) -> np.ndarray:
        """Full physical parameter vector (p,) from the free internal coordinates (k,)."""
        params = self.base_params.copy()
        params[self.free] = [p.to_physical(v) for p, v in zip(self.free_parameters, x_free)]
        return params

    def x_free(self, params) -> np.ndarray:
        """Free internal coordinates (k,) from a full physical parameter vector (p,)."""
        return self.model.to_internal(params)[self.free]

    def internal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = np.array([p.internal_bounds for p in self.free_parameters])
        return b[:, 0], b[:, 1]

    # -- residuals -----------------------------------------------------------------------
    def residuals(self, params, jacobian: bool = True):
        """(r (m,), ∂r/∂params_free (m, k) in *physical* coordinates or None) over the used points."""
        pred, jac = predict_points(self.model, params, self.points, jacobian=jacobian)
        pred = pred[self.use]
        r = log10_residual(pred, self.value) / self.sigma
        active = (~self.censored | (r < 0)) & (~self.floored | (r > 0))
        r = np.where(active, r, 0.0)
        if not jacobian:
            return r, None
        if not self.use.all():
            jac = jac[self.use]
        if not self.free.all():
            jac = jac[:, self.free]
        m = np.maximum(pred, TINY)  # d log10(m)/dm, where the floor of log10_residual applies
        return r, jac * np.where(active, 1.0 / (m * LN10 * self.sigma), 0.0)[:, None]

    def _rho(self, z):
        """(ρ(z), ρ'(z)) of the chosen loss at z = r²."""
        robust, c2 = self.options.robust, self.options.robust_scale ** 2
        if robust == "soft_l1":
            s = np.sqrt(1.0 + z / c2)
            return 2.0 * c2 * (s - 1.0), 1.0 / s
        if robust == "cauchy":
            return c2 * np.log1p(z / c2), 1.0 / (1.0 + z / c2)
        return z, np.ones_like(z)

    def loss(self, x_free, grad=None) -> float:
        """½ Σ ρ(r²) at internal ``x_free``; fills ``grad`` (internal coordinates) when it has size."""
        self.evaluations += 1
        params = self.params_of(x_free)
        want = grad is not None and np.size(grad) > 0
        r, jr = self.residuals(params, jacobian=want)
        rho, drho = self._rho(r * r)
        if want:
            dparams_dx = np.array([p.dphysical(v) for p, v in zip(self.free_parameters, x_free)])
            grad[:] = (drho * r) @ jr * dparams_dx
        return float(0.5 * np.sum(rho))
