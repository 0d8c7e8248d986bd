"""Time integrators behind one interface.

An integrator advances ``dy/dt = rhs(t, y)`` by one accepted step::

    y_new, t_new, dt_next = integrator.advance(rhs, t, y, dt)

``rhs(t, y, out)`` writes the time derivative of ``y`` (any shape, float64)
into ``out`` and returns it. ``dt`` is the step to try; fixed-step methods take
it as it is and return ``dt_next = dt``; adaptive ones may shrink it (rejecting
internally) and propose the next step. ``integrator.stats`` counts
right-hand-side evaluations, accepted and rejected steps; ``integrator.summary()``
returns what the run records in its output attributes.

Integrators hold their own work arrays (no allocation per step after the first)
and their state (e.g. a spectral-radius estimate); they are cheap to create, so
a run makes a fresh one with :func:`make_integrator`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

__all__ = ["Integrator", "IntegratorStats", "ForwardEuler", "Heun", "INTEGRATORS",
           "make_integrator", "RHS"]

RHS = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class IntegratorStats:
    n_rhs: int = 0
    n_accepted: int = 0
    n_rejected: int = 0


class Integrator(Protocol):
    name: str
    order: int
    adaptive: bool
    stats: IntegratorStats

    def advance(self, rhs: RHS, t: float, y: np.ndarray, dt: float
                ) -> tuple[np.ndarray, float, float]: ...

    def summary(self) -> dict: ...


class _FixedStep:
    name = "fixed"
    order = 0
    adaptive = False

    def __init__(self, **options):
        if options:
            raise ValueError(f"{self.name} takes no options, got {sorted(options)}")
        self.stats = IntegratorStats()
        self._k: list[np.ndarray] = []

    def _work(self, y: np.ndarray, n: int) -> list[np.ndarray]:
        if len(self._k) != n or self._k[0].shape != y.shape:
            self._k = [np.empty_like(y) for _ in range(n)]
        return self._k

    def summary(self) -> dict:
        return {"integrator": self.name, "order": self.order, "n_rhs": self.stats.n_rhs,
                "n_steps": self.stats.n_accepted}


class ForwardEuler(_FixedStep):
    """Forward Euler, ``y += dt f(t, y)``: first order, the paper's reference method."""

    name = "euler"
    order = 1

    def advance(self, rhs, t, y, dt):
        (k,) = self._work(y, 1)
        rhs(t, y, k)
        self.stats.n_rhs += 1
        self.stats.n_accepted += 1
        y_new = y + dt * k
        return y_new, t + dt, dt


class Heun(_FixedStep):
    """Heun's method (explicit trapezoidal RK2): second order."""

    name = "heun"
    order = 2

    def advance(self, rhs, t, y, dt):
        k1, k2 = self._work(y, 2)
        rhs(t, y, k1)
        y_pred = y + dt * k1
        rhs(t + dt, y_pred, k2)
        self.stats.n_rhs += 2
        self.stats.n_accepted += 1
        return y + (0.5 * dt) * (k1 + k2), t + dt, dt


#: name -> integrator class; adaptive/stabilized methods register here too.
INTEGRATORS: dict[str, type] = {"euler": ForwardEuler, "heun": Heun}


def make_integrator(name: str, **options) -> Integrator:
    """A fresh integrator by name; options go to its constructor (e.g. ``rtol``)."""
    try:
        cls = INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}; choose from "
                         f"{', '.join(sorted(INTEGRATORS))}") from None
    return cls(**options)
