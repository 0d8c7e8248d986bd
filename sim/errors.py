"""The exceptions of :mod:`sim` (one small hierarchy; no command-line vocabulary).

``SimError`` is the base. ``InstabilityError`` is raised by a time integrator
that detects a numerical instability within a step; ``SimulationBlowup`` by
:func:`sim.run.run_simulation` when a run became unphysical. Both carry
``cause``, ``t`` and ``safe_dt`` (a step expected to be stable, or ``None``), so
a caller (the command line) can turn them into advice of its own.
"""

from __future__ import annotations

__all__ = ["SimError", "InstabilityError", "SimulationBlowup", "ResourceLimitError"]


class SimError(Exception):
    """Base of the simulator's own exceptions (bad input raises ``ValueError``)."""


class InstabilityError(SimError, RuntimeError):
    """A time integrator detected a numerical instability.

    Attributes
    ----------
    cause : str
        What was detected, in words.
    safe_dt : float or None
        A step expected to be stable (``0.9 * beta / rho``), when known.
    t : float or None
        Time at which the instability was detected.
    rho : float or None
        Spectral-radius estimate behind ``safe_dt``.
    """

    def __init__(self, cause: str, safe_dt: float | None = None, *, t: float | None = None,
                 rho: float | None = None):
        self.cause = cause
        self.safe_dt = None if safe_dt is None else float(safe_dt)
        self.t = None if t is None else float(t)
        self.rho = None if rho is None else float(rho)
        where = f" at t = {t:.6g}" if t is not None else ""
        hint = f"; a stable step is dt <= {self.safe_dt:.3g}" if self.safe_dt else ""
        super().__init__(f"numerical instability{where}: {cause}{hint}")


class SimulationBlowup(SimError, RuntimeError):
    """The run became unphysical; ``cause``, ``t`` and ``safe_dt`` say why and what helps.

    ``safe_dt`` is a step that forward Euler would survive at the last sane
    state (``None`` where a smaller step would not help).
    """

    def __init__(self, cause: str, t: float, safe_dt: float | None):
        self.cause, self.t, self.safe_dt = cause, float(t), safe_dt
        hint = f"; a stable step is about dt <= {safe_dt:.3g}" if safe_dt else ""
        super().__init__(f"simulation blew up at strain {t:.6g}: {cause}{hint}")


class ResourceLimitError(SimError, ValueError):
    """A run estimated to exceed a resource limit; ``estimate`` is the
    :class:`sim.estimate.RunEstimate` behind the refusal."""

    def __init__(self, message: str, estimate=None):
        self.estimate = estimate
        super().__init__(message)
