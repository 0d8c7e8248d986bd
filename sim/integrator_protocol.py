"""The integrator protocol: what every time integrator offers and counts.

An integrator advances ``dy/dt = rhs(t, y)`` by one accepted step::

    y_new, t_new, dt_next = integrator.advance(rhs, t, y, dt)

``rhs(t, y, out)`` writes the time derivative of ``y`` (any shape, float64)
into ``out`` and returns it (:data:`RHS`). ``dt`` is the step to try;
fixed-step methods take it as it is and return ``dt_next = dt``; adaptive ones
may shrink it (rejecting internally) and propose the next step.
``integrator.stats`` (:class:`IntegratorStats`) counts right-hand-side
evaluations, accepted and rejected steps; ``integrator.summary()`` returns what
a run records in its output attributes.

This module depends on nothing else in :mod:`sim`, so the integrators
(:mod:`sim.integrators`, :mod:`sim.rkc`) import it without importing each other.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["RHS", "IntegratorStats", "Integrator"]

#: ``rhs(t, y, out) -> out``: writes ``dy/dt`` at ``(t, y)`` into ``out`` (same shape as ``y``).
RHS = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class IntegratorStats:
    """Counts of one integrator's work.

    Attributes
    ----------
    n_rhs : int
        Right-hand-side evaluations, all included (stages, error estimates,
        spectral-radius estimates).
    n_accepted : int
        Accepted steps.
    n_rejected : int
        Rejected steps (adaptive methods only).
    """

    n_rhs: int = 0
    n_accepted: int = 0
    n_rejected: int = 0


class Integrator(Protocol):
    """A time integrator (see the module docstring for the contract of :meth:`advance`)."""

    name: str
    order: int
    adaptive: bool
    stats: IntegratorStats

    def advance(self, rhs: RHS, t: float, y: np.ndarray, dt: float
                ) -> tuple[np.ndarray, float, float]:
        """One accepted step from ``(t, y)`` trying ``dt``: ``(y_new, t_new, dt_next)``."""
        ...

    def summary(self) -> dict:
        """What a run records about the integrator (name, order, counts, settings)."""
        ...
