"""nlopt plumbing: algorithm names, optimiser settings, the tracked objective and one optimiser run.

Local algorithms (``local``): gradient-based ``LD_LBFGS`` (default), ``LD_SLSQP``,
``LD_MMA``, ``LD_TNEWTON_PRECOND_RESTART``, ``LD_VAR2``, or derivative-free ``LN_BOBYQA``,
``LN_SBPLX``, ``LN_NELDERMEAD``, ``LN_COBYLA``, ``LN_PRAXIS``. All run in the models'
internal coordinates (log amplitudes, g through tanh) inside finite bounds. LD_LBFGS is
the default because it brings the most starts to the same optimum for every model;
LD_SLSQP needs fewer evaluations but stops short from many starts
(``bench/bench_fit.py`` measures both).

Global stages (``global_``): ``"multistart"`` and ``"none"`` are the project's own
(:mod:`fit.fitting`); any other name is an nlopt global algorithm.

Derivative-free searches in a box (the calibration's, :mod:`weave_sim.twin.calibrate`) go through
:func:`minimize`: an algorithm by name, an evaluation budget, tolerances, an initial step, the start
evaluated as given, the same run loop. Parameters and their coordinates: :mod:`fit.parameters`.

An optimiser run ends with an :class:`OptimizerRun` whose ``status`` is a word
(:data:`STATUS_MESSAGES`), never nlopt's integer result code; ``reason`` says it in a few words
(:data:`STOP_REASONS`).
"""

from __future__ import annotations

from dataclasses import dataclass

import nlopt
import numpy as np

from fit.objective import Objective
from weave.errors import InputError

LOCAL_ALGORITHMS = ("LD_LBFGS", "LD_SLSQP", "LD_MMA", "LD_TNEWTON_PRECOND_RESTART", "LD_VAR2",
                    "LN_BOBYQA", "LN_SBPLX", "LN_NELDERMEAD", "LN_COBYLA", "LN_PRAXIS")
GLOBAL_ALGORITHMS = ("multistart", "none", "GN_MLSL_LDS", "GN_DIRECT_L", "GN_CRS2_LM", "GN_ISRES", "GN_ESCH")

_STATUS = {
    nlopt.SUCCESS: "converged",
    nlopt.STOPVAL_REACHED: "stopval_reached",
    nlopt.FTOL_REACHED: "ftol_reached",
    nlopt.XTOL_REACHED: "xtol_reached",
    nlopt.MAXEVAL_REACHED: "maxeval_reached",
    nlopt.MAXTIME_REACHED: "maxtime_reached",
    nlopt.ROUNDOFF_LIMITED: "roundoff_limited",
    nlopt.FAILURE: "failure",
    nlopt.INVALID_ARGS: "invalid_args",
    nlopt.OUT_OF_MEMORY: "out_of_memory",
    nlopt.FORCED_STOP: "forced_stop",
}
"""nlopt result code -> status word."""

STATUS_MESSAGES = {
    "converged": "the optimiser reported convergence",
    "stopval_reached": "the loss reached the stopping value",
    "ftol_reached": "the loss changed by less than the relative tolerance ftol_rel between steps",
    "xtol_reached": "the parameters changed by less than the relative tolerance xtol_rel between steps",
    "maxeval_reached": "it used its whole evaluation budget before meeting a tolerance",
    "maxtime_reached": "it ran out of its time budget before meeting a tolerance",
    "roundoff_limited": "round-off limited further progress: the loss cannot be lowered at working precision",
    "failure": "the optimiser failed (the line search gave up) and its retries did not finish either",
    "invalid_args": "the optimiser rejected its arguments",
    "out_of_memory": "the optimiser ran out of memory",
    "forced_stop": "the optimiser was stopped from outside",
}
"""Status word -> what it means, as a sentence fragment."""

STOP_REASONS = {
    "converged": "converged",
    "stopval_reached": "stopping value reached",
    "ftol_reached": "objective change below tolerance",
    "xtol_reached": "step below tolerance",
    "maxeval_reached": "evaluation limit",
    "maxtime_reached": "nlopt time limit",
    "roundoff_limited": "roundoff",
    "failure": "failure",
    "invalid_args": "invalid arguments",
    "out_of_memory": "out of memory",
    "forced_stop": "forced stop",
}
"""Status word -> how a search's stage reports it (a few words)."""

CONVERGED_STATUSES = frozenset({"converged", "stopval_reached", "ftol_reached", "xtol_reached", "roundoff_limited"})
"""Statuses that count as converged (a round-off stop included: the loss cannot be lowered further)."""


@dataclass(frozen=True)
class FitSettings:
    """Optimiser settings (defaults carry their reasons).

    Attributes
    ----------
    starts : int
        Multi-start points: enough for every model here to reach its optimum from every start
        (the tests check it).
    local, global_ : str
        Algorithm names (:data:`LOCAL_ALGORITHMS`, :data:`GLOBAL_ALGORITHMS`).
    seed : int
        Scrambling seed of the start sequence.
    local_max_eval : int
        Evaluation cap per local run.
    global_max_eval : int or None
        Cap for an nlopt global stage (default starts × local_max_eval / 4).
    ftol_rel, xtol_rel : float
        Local stopping tolerances (relative change of the loss, of the internal coordinates).
    """

    starts: int = 12
    local: str = "LD_LBFGS"
    global_: str = "multistart"
    seed: int = 0
    local_max_eval: int = 1000
    global_max_eval: int | None = None
    ftol_rel: float = 1e-10
    xtol_rel: float = 1e-8


@dataclass(frozen=True, eq=False)
class OptimizerRun:
    """Where one optimiser run ended.

    Attributes
    ----------
    x : (k,) float
        The free parameters in the optimiser's internal coordinates
        (:meth:`fit.objective.Objective.params_of` gives the physical parameters).
    loss : float
        The objective there.
    status : str
        How the run stopped: a key of :data:`STATUS_MESSAGES`.
    evaluations : int
        Objective evaluations of the run (the start's included, where :func:`minimize` evaluated it).
    """

    x: np.ndarray
    loss: float
    status: str
    evaluations: int = 0

    @property
    def converged(self) -> bool:
        """True when the run stopped at a tolerance (or at round-off), not at a cap or by failure."""
        return self.status in CONVERGED_STATUSES

    @property
    def reason(self) -> str:
        """The stopping reason in a few words (:data:`STOP_REASONS`)."""
        return STOP_REASONS.get(self.status, self.status)


def status_message(status: str, success: bool) -> str:
    """The sentence a fit reports for its final ``status``."""
    what = STATUS_MESSAGES.get(status, status)
    if success:
        return f"the local optimiser converged: {what}"
    return f"the local optimiser stopped without converging: {what}"


def nlopt_algorithm(name: str, kind: str):
    """The nlopt constant for an algorithm name (None for ``multistart``/``none``).

    Parameters
    ----------
    name : str
    kind : {"local", "global"}

    Raises
    ------
    InputError
        For a name not in :data:`LOCAL_ALGORITHMS` / :data:`GLOBAL_ALGORITHMS`.
    """
    allowed = LOCAL_ALGORITHMS if kind == "local" else GLOBAL_ALGORITHMS
    if name not in allowed:
        raise InputError(f"unknown {kind} algorithm {name!r}; choose one of {', '.join(allowed)}",
                         section=f"--{kind}")
    return None if name in ("multistart", "none") else getattr(nlopt, name)


class TrackedObjective:
    """The objective as nlopt calls it, remembering the best point seen (nlopt may stop by exception).

    ``objective`` is a :class:`fit.objective.Objective` (its ``loss(x, grad)``) or any callable
    ``f(x) -> float`` of a derivative-free search. A non-finite loss counts as 1e300 (zero
    gradient). An exception raised by the objective is kept (:attr:`error`): the run passes it on
    instead of retrying, since it is the caller's (a time limit, bad input), not nlopt's.
    """

    def __init__(self, objective):
        self.objective = objective
        self._loss = objective.loss if isinstance(objective, Objective) else (lambda x, grad: objective(x))
        self.best_f = np.inf
        self.best_x = None
        self.evaluations = 0
        self.error: BaseException | None = None

    def __call__(self, x, grad):
        try:
            f = self._loss(x, grad)
        except BaseException as err:
            self.error = err
            raise
        self.evaluations += 1
        if not np.isfinite(f):
            f = 1e300
            if grad.size:
                grad[:] = 0.0
        if f < self.best_f:
            self.best_f, self.best_x = f, np.array(x, dtype=float)
        return f


def make_optimizer(algorithm: str, lower, upper, *, max_evaluations: int, ftol_rel: float | None = None,
                   xtol_rel: float | None = None, xtol_abs: float | None = None,
                   initial_step: float | None = None) -> nlopt.opt:
    """The local nlopt optimiser ``algorithm`` (:data:`LOCAL_ALGORITHMS`) inside [lower, upper].

    Tolerances and the initial step (one for every coordinate) are set where given, else
    nlopt's defaults stand. ``LN_BOBYQA`` needs two or more dimensions: in one it is
    ``LN_NELDERMEAD``.
    """
    k = len(lower)
    code = nlopt_algorithm(algorithm, "local")
    if code == nlopt.LN_BOBYQA and k == 1:
        code = nlopt.LN_NELDERMEAD
    opt = nlopt.opt(code, k)
    opt.set_lower_bounds(lower)
    opt.set_upper_bounds(upper)
    if ftol_rel is not None:
        opt.set_ftol_rel(ftol_rel)
    if xtol_rel is not None:
        opt.set_xtol_rel(xtol_rel)
    if xtol_abs is not None:
        opt.set_xtol_abs(xtol_abs)
    if initial_step is not None:
        opt.set_initial_step(np.full(k, float(initial_step)))
    opt.set_maxeval(int(max_evaluations))
    return opt


def local_optimizer(settings: FitSettings, lower, upper) -> nlopt.opt:
    """The local nlopt optimiser of ``settings`` inside the internal box [lower, upper]."""
    return make_optimizer(settings.local, lower, upper, max_evaluations=settings.local_max_eval,
                          ftol_rel=settings.ftol_rel, xtol_rel=settings.xtol_rel)


def global_optimizer(settings: FitSettings, lower, upper, local: nlopt.opt) -> nlopt.opt:
    """The nlopt global optimiser of ``settings`` (``GN_MLSL_LDS`` runs ``local`` inside)."""
    opt = nlopt.opt(nlopt_algorithm(settings.global_, "global"), len(lower))
    opt.set_lower_bounds(lower)
    opt.set_upper_bounds(upper)
    opt.set_maxeval(settings.global_max_eval or settings.starts * settings.local_max_eval // 4)
    if settings.global_ == "GN_MLSL_LDS":
        opt.set_local_optimizer(local)
    return opt


def run_optimizer(opt: nlopt.opt, tracked: TrackedObjective, x0, retries: int = 2) -> OptimizerRun:
    """Optimise from ``x0`` (internal coordinates), also when nlopt stops by exception.

    A generic failure (LD_LBFGS's line search now and then gives up) restarts the same
    algorithm from the best point seen, up to ``retries`` times; a round-off stop keeps
    that point as converged (the loss cannot be lowered at working precision). The run
    ends at the best point seen, whatever nlopt returned. An exception the objective raised
    passes through.
    """
    opt.set_min_objective(tracked)
    start = np.asarray(x0, dtype=float)
    for _ in range(retries + 1):
        try:
            x = opt.optimize(start)
            code, f = opt.last_optimize_result(), opt.last_optimum_value()
            break
        except nlopt.RoundoffLimited:
            code, x, f = nlopt.ROUNDOFF_LIMITED, tracked.best_x, tracked.best_f
            break
        except (nlopt.runtime_error, RuntimeError, ValueError) as err:
            if tracked.error is err:
                raise
            code, x, f = nlopt.FAILURE, tracked.best_x, tracked.best_f
            if x is None:
                break
            start = x
    if x is None or tracked.best_f < f:
        x, f = tracked.best_x, tracked.best_f
    return OptimizerRun(np.asarray(x, dtype=float), float(f), _STATUS.get(int(code), "failure"), tracked.evaluations)


def minimize(f, x0, lower, upper, *, algorithm: str = "LN_BOBYQA", max_evaluations: int,
             ftol_rel: float | None = None, xtol_rel: float | None = None, xtol_abs: float | None = None,
             initial_step: float | None = None, evaluate_start: bool = False, retries: int = 2) -> OptimizerRun:
    """Minimise ``f(x) -> float`` over the box [lower, upper] from ``x0`` with the local nlopt
    ``algorithm`` (:func:`make_optimizer`), in at most ``max_evaluations`` evaluations.

    With ``evaluate_start`` the start, pulled 10⁻⁶ of the box inside it, is evaluated first and
    counts against the budget: BOBYQA moves a start closer than its step to a bound onto the
    bound or a step inside it, never evaluating the start itself, so the run would otherwise
    not be sure to end at least as low as its start. The run ends at the best point seen
    (:func:`run_optimizer`, with ``retries``); an exception ``f`` raises passes through.
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    tracked = TrackedObjective(f)
    start = np.asarray(x0, dtype=float)
    budget = int(max_evaluations)
    if evaluate_start:
        margin = 1e-6 * (upper - lower)
        start = np.clip(start, lower + margin, upper - margin)
        tracked(start, np.empty(0))
        budget = max(1, budget - 1)
    opt = make_optimizer(algorithm, lower, upper, max_evaluations=budget, ftol_rel=ftol_rel, xtol_rel=xtol_rel,
                         xtol_abs=xtol_abs, initial_step=initial_step)
    return run_optimizer(opt, tracked, start, retries)
