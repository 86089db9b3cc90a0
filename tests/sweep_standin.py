"""A stand-in for ``sim.tracer.trace`` with known truth and known noise (for the sweep tests).

Each call is one independent batch: the scattered value of every (light, camera) pair is
drawn from a gamma distribution with mean ``truth`` and relative standard deviation
``noise(truth) / sqrt(photons_per_light)``, seeded by ``seed`` alone, so the same seed
gives the same numbers and the exact standard error of a batch mean is known. Its
per-photon standard error (``f_stderr``, as the real tracer reports it) is that exact value
times the scatter a sample standard deviation of ``photons_per_light`` normal draws has.

:class:`FakeClock` and the tracer's ``clock``/``seconds_per_batch`` give every batch a known
duration without waiting; ``interrupt_at`` raises KeyboardInterrupt (Ctrl-C) in that call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class FakeClock:
    """A clock for ``simulate_sweep(clock=...)``: stands still until :meth:`advance`."""

    def __init__(self, now: float = 0.0):
        self.now = now

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


@dataclass
class Tally:
    f_scattered: np.ndarray
    f_stderr: np.ndarray
    R: np.ndarray
    T: np.ndarray
    A: np.ndarray
    t_ballistic_sampled: np.ndarray
    R_stderr: np.ndarray
    T_stderr: np.ndarray
    A_stderr: np.ndarray
    photons: int
    segments: int
    seconds: float
    truncated: np.ndarray | None = None  # weight cut at the collision bound (sim.tracer.Tally.truncated)


def lobe(light_dirs, camera_dirs, g=0.6, scale=0.2):
    """A forward HG lobe about the straight-through direction s = -light (sr^-1), (L, C)."""
    mu = -np.asarray(light_dirs) @ np.asarray(camera_dirs).T
    return scale * (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * mu) ** 1.5)


def nothing(light_dirs, camera_dirs):
    return np.zeros((len(light_dirs), len(camera_dirs)))


def ballistic(scene, light_dirs, rays_per_light=None):
    """T_b = 0.3 sin(elevation): a known value per light direction."""
    return 0.3 * np.asarray(light_dirs)[:, 2]


class StandInTracer:
    """Callable with the signature of ``sim.tracer.trace``.

    Parameters
    ----------
    truth : callable (light_dirs, camera_dirs) -> (L, C)
    noise : float
        Relative standard deviation of one photon's worth of estimate.
    faint_noise : float, optional
        The same for points below 1 % of the peak truth (default ``noise``).
    negative : bool
        Return one negative value (a tracer bug).
    clock : FakeClock, optional
        Advanced by ``seconds_per_batch`` (seconds, or a callable of the call's 0-based index)
        in every call; the first call also by ``first_extra`` (a compilation).
    interrupt_at : int, optional
        Raise KeyboardInterrupt in this call (0-based), as Ctrl-C would.
    truncated : float
        Weight cut at the collision bound in every batch, per light direction (default 0).
    """

    def __init__(self, truth=lobe, noise=1.0, faint_noise=None, negative=False, clock=None,
                 seconds_per_batch=1.0, first_extra=0.0, interrupt_at=None, truncated=0.0):
        self.truth, self.noise, self.negative = truth, noise, negative
        self.faint_noise = noise if faint_noise is None else faint_noise
        self.clock, self.seconds_per_batch, self.first_extra = clock, seconds_per_batch, first_extra
        self.interrupt_at = interrupt_at
        self.truncated = truncated
        self.seeds = []
        self.tallies = []

    def __call__(self, scene, light_dirs, camera_dirs, photons_per_light, seed, estimator="nee",
                 aperture_half_angle_deg=1.0, lights="separate"):
        if self.clock is not None:
            k = len(self.seeds)
            per = self.seconds_per_batch(k) if callable(self.seconds_per_batch) else self.seconds_per_batch
            self.clock.advance(per + (self.first_extra if k == 0 else 0.0))
        if self.interrupt_at is not None and len(self.seeds) == self.interrupt_at:
            self.seeds.append(None)
            raise KeyboardInterrupt
        self.seeds.append(seed)
        rng = np.random.default_rng(seed)
        mu = self.truth(light_dirs, camera_dirs)
        faint = mu < 0.01 * mu.max() if mu.max() > 0 else np.ones(mu.shape, bool)
        rel = np.where(faint, self.faint_noise, self.noise) / np.sqrt(photons_per_light)
        shape = 1.0 / rel**2
        f = np.where(mu > 0, rng.gamma(shape, np.where(mu > 0, mu, 1.0) / shape), 0.0)
        if self.negative:
            f[0, 0] = -1e-3
        n_l = len(light_dirs)
        # like sim.tracer: T is the scattered transmittance, R + T + T_b + A = 1 per batch
        t = 0.4 + 0.01 * rng.standard_normal(n_l)
        r = 0.2 + 0.01 * rng.standard_normal(n_l)
        t_b = ballistic(None, light_dirs)
        # per-photon errors: exact ones times a sample standard deviation's scatter (drawn last: f, R, T as before)
        dof = photons_per_light - 1
        f_err = mu * rel * np.sqrt(rng.chisquare(dof, mu.shape) / dof)
        small = 0.01 * np.sqrt(rng.chisquare(dof, (3, n_l)) / dof)
        tally = Tally(f_scattered=f, f_stderr=f_err, R=r, T=t, A=1 - r - t - t_b, t_ballistic_sampled=t_b,
                      R_stderr=small[0], T_stderr=small[1], A_stderr=np.sqrt(2) * small[2],
                      photons=photons_per_light * n_l, segments=10 * photons_per_light * n_l, seconds=0.0,
                      truncated=np.full(n_l, self.truncated))
        self.tallies.append(tally)
        return tally


def stand_in_sweep(scene, preset, *, trace=None, resume_from=None, fabric_id=None, clock=None, **options):
    """:func:`sim.sweep.simulate_sweep` of ``preset`` with a :class:`StandInTracer` (default) and the
    stand-in :func:`ballistic`, its :class:`sim.sweep.SweepOptions` given as keywords."""
    from sim.sweep import SweepOptions, simulate_sweep

    return simulate_sweep(scene, preset, SweepOptions(**options), resume_from=resume_from, fabric_id=fabric_id,
                          trace=trace or StandInTracer(), ballistic=ballistic, clock=clock)


def with_standin(monkeypatch, **tracer_kwargs) -> StandInTracer:
    """Route :func:`sim.simulate_draft`'s sweeps (the CLI's) through a stand-in tracer and its fake clock."""
    import sim.pipeline
    from sim.sweep import simulate_sweep

    clock = FakeClock()
    tracer = StandInTracer(clock=clock, **tracer_kwargs)

    def sweep(*args, **kwargs):
        return simulate_sweep(*args, trace=tracer, clock=clock, **kwargs)

    monkeypatch.setattr(sim.pipeline, "simulate_sweep", sweep)
    return tracer
