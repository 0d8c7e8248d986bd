"""The parts of :class:`sim.rkc.RKC` that are not the method's arithmetic.

- :class:`SpectralRadiusTracker`: the spectral-radius estimate the stage count
  is chosen from (power iteration, warm-started, refreshed on a schedule);
- :class:`StepController`: the error norm of a step and the next step size
  (the RKC code's elementary and predictive controller);
- :class:`RKCStats`: the counts and extremes a run records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .integrator_protocol import IntegratorStats
from .rkc_coefficients import error_norms
from .stability import estimate_spectral_radius

__all__ = ["SpectralRadiusTracker", "StepController", "RKCStats"]


class SpectralRadiusTracker:
    """Spectral radius of the right-hand side's Jacobian, as the stage count needs it.

    Nonlinear power iteration (:func:`sim.stability.estimate_spectral_radius`),
    warm-started from the last eigenvector, multiplied by ``safety``; due again
    after ``every`` accepted steps, or at once after :meth:`mark_stale`.

    Parameters
    ----------
    every : int
        Accepted steps between refreshes (>= 1).
    safety : float
        Factor on the power-iteration estimate (>= 1).
    seed : int
        Seed of the first iteration's random start (the ``k``-th refresh uses
        ``seed + k``).
    """

    def __init__(self, every: int = 25, safety: float = 1.2, seed: int = 0):
        if int(every) != every or every < 1:
            raise ValueError(f"rho_every must be an integer >= 1, got {every!r}")
        if not safety >= 1.0:
            raise ValueError(f"rho_safety must be >= 1, got {safety!r}")
        self.every = int(every)
        self.safety = float(safety)
        self.seed = int(seed)
        #: the current estimate (0 before the first)
        self.rho = 0.0
        self._vector = None
        self._age = 10**9
        #: refreshes so far and the right-hand-side evaluations they cost
        self.n_estimates = 0
        self.n_rhs = 0

    @property
    def due(self) -> bool:
        """Whether the next step should refresh the estimate first."""
        return self._age >= self.every or self.rho == 0.0

    @property
    def fresh(self) -> bool:
        """Whether the estimate was made at the current step's start."""
        return self._age == 0

    def refresh(self, rhs, t: float, y: np.ndarray, f0: np.ndarray) -> int:
        """Re-estimate at ``(t, y)`` with ``f0 = rhs(t, y)``; returns the evaluations it cost."""
        est = estimate_spectral_radius(rhs, t, y, f0=f0, v0=self._vector,
                                       safety=self.safety, rng=self.seed + self.n_estimates)
        self.n_rhs += est.n_rhs
        self.n_estimates += 1
        self.rho = max(est.rho, 1e-300)  # a zero Jacobian: refresh on schedule only
        self._vector = est.vector
        self._age = 0
        return est.n_rhs

    def assume(self, rho: float) -> None:
        """Take ``rho`` (> 0) as the estimate at the next step, without power iteration."""
        if not (rho > 0 and math.isfinite(rho)):
            raise ValueError(f"rho must be finite and > 0, got {rho!r}")
        self.rho = float(rho)
        self._age = 0

    def step_accepted(self) -> None:
        """Age the estimate by one accepted step."""
        self._age += 1

    def mark_stale(self) -> None:
        """Refresh at the next step (the step saw more stiffness than its stages covered)."""
        self._age = self.every


class StepController:
    """Error norm of an RKC step and the next step size.

    Parameters
    ----------
    rtol, atol : float or None
        Local error tolerances; both ``None``: fixed steps (no control; the
        error is still computed, as an absolute RMS). One ``None``: taken as 0.
    error_per : {"unit_time", "step"}
        ``"unit_time"``: the local error per unit time must stay under the
        tolerance (global error proportional to ``tol``); ``"step"``: the local
        error per step, as in the RKC code (global error ~ ``tol**(2/3)``).
    """

    def __init__(self, rtol: float | None = None, atol: float | None = None, *,
                 error_per: str = "unit_time"):
        if (rtol is None) != (atol is None):
            if rtol is None:
                rtol = 0.0
            else:
                atol = 0.0
        self.adaptive = rtol is not None
        if self.adaptive:
            if not (rtol >= 0 and atol >= 0 and rtol + atol > 0
                    and math.isfinite(rtol) and math.isfinite(atol)):
                raise ValueError(f"RKC tolerances must be finite, >= 0 and not both 0; got "
                                 f"rtol={rtol!r}, atol={atol!r}")
        if error_per not in ("unit_time", "step"):
            raise ValueError(f"error_per must be 'unit_time' or 'step', got {error_per!r}")
        self.rtol = None if rtol is None else float(rtol)
        self.atol = None if atol is None else float(atol)
        self.error_per = error_per
        #: the error's order in the step: err ~ h**q
        self.q = 2.0 if error_per == "unit_time" else 3.0
        self._h_proposed: float | None = None
        self._err_old: float | None = None
        self._h_old: float | None = None

    def shortened(self, h: float) -> bool:
        """Whether the caller asks for less than the controller last proposed."""
        return self._h_proposed is not None and h < self._h_proposed

    def error(self, y, y_new, f0, f1, h: float) -> tuple[float, float]:
        """(weighted error, absolute RMS error) of the step ``y -> y_new`` of size ``h``.

        The weighted error is <= 1 for an acceptable step; both are per unit
        time with ``error_per="unit_time"``.
        """
        rt, at = (self.rtol, self.atol) if self.adaptive else (0.0, 1.0)
        err, abs_err = error_norms(y, y_new, f0, f1, h, rt, at)
        if self.error_per == "unit_time":  # local error per unit time (1/gamma_dot)
            err /= h
            abs_err /= h
        return err, abs_err

    def retry_factor(self, err: float) -> float:
        """Factor on a rejected step (0.1 for a non-finite error)."""
        return 0.1 if not math.isfinite(err) else max(0.1, 0.8 * err ** (-1.0 / self.q))

    def next_step(self, h: float, err: float, n_rejected: int, shortened: bool) -> float:
        """The step to try after accepting ``h`` at error ``err`` (adaptive only).

        Elementary and Gustafsson's predictive factors, bounded to
        ``[0.1, 10]``, no growth after a rejection; a step the caller shortened
        (``shortened``, e.g. to land on a save time) does not slow the pace.
        """
        fac = 10.0
        e = max(err, 1e-10)
        q = self.q
        fac = min(fac, 0.8 * e ** (-1.0 / q))
        if self._err_old is not None and self._h_old is not None:  # Gustafsson
            fac = min(fac, 0.8 * (h / self._h_old) * self._err_old ** (1.0 / q)
                      / e ** (2.0 / q))
        if n_rejected:
            fac = min(fac, 1.0)
        h_next = h * max(0.1, fac)
        if shortened and n_rejected == 0:  # the caller shortened this step: keep the old pace
            h_next = max(h_next, self._h_proposed)
        self._err_old, self._h_old = e, h
        self._h_proposed = h_next
        return h_next


@dataclass
class RKCStats(IntegratorStats):
    """:class:`~sim.integrator_protocol.IntegratorStats` with the RKC steps' extremes.

    Attributes
    ----------
    stages_max, stages_sum : int
        Largest and summed stage counts of the accepted steps.
    err_last, err_max : float
        Weighted error estimate (<= 1 when accepted) of the last step, largest.
    abs_err_max : float
        Largest absolute RMS error estimate (per unit time with ``error_per="unit_time"``).
    dt_min, dt_max, dt_last : float
        Accepted step sizes (``dt_min`` is ``inf`` before the first step).
    """

    stages_max: int = 0
    stages_sum: int = 0
    err_last: float = 0.0
    err_max: float = 0.0
    abs_err_max: float = 0.0
    dt_min: float = math.inf
    dt_max: float = 0.0
    dt_last: float = 0.0

    def accepted(self, s: int, h: float, err: float, abs_err: float) -> None:
        """Record an accepted step of ``s`` stages and size ``h``."""
        self.n_accepted += 1
        self.stages_max = max(self.stages_max, s)
        self.stages_sum += s
        self.err_last = err
        self.err_max = max(self.err_max, err)
        self.abs_err_max = max(self.abs_err_max, abs_err)
        self.dt_min = min(self.dt_min, h)
        self.dt_max = max(self.dt_max, h)
        self.dt_last = h
