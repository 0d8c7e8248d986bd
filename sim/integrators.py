"""Time integrators behind one interface.

Every integrator follows :class:`sim.integrator_protocol.Integrator`: it
advances ``dy/dt = rhs(t, y)`` by one accepted step,
``y_new, t_new, dt_next = integrator.advance(rhs, t, y, dt)``, counts its work
in ``integrator.stats`` and reports it with ``integrator.summary()``.

Integrators hold their own work arrays (nothing is allocated per stage; each
step returns one fresh array, the new state, so callers may keep it) and their
state (e.g. a spectral-radius estimate); they are cheap to create, so a run
makes a fresh one with :func:`make_integrator`.

Registered: ``euler`` (forward Euler), ``heun`` (RK2), ``rkc`` (second-order
Runge–Kutta–Chebyshev, :mod:`sim.rkc`; adaptive under ``rtol``/``atol``, fixed
steps without). Euler and Heun take ``guard=True`` (default): a
:class:`sim.stability.GrowthMonitor` raises
:class:`sim.stability.InstabilityError` (with ``.cause`` and ``.safe_dt``)
when the step is beyond the method's stability limit.
"""

from __future__ import annotations

import numpy as np

from .integrator_protocol import RHS, Integrator, IntegratorStats
from .params import INTEGRATOR_NAMES
from .rkc import RKC

__all__ = ["Integrator", "IntegratorStats", "ForwardEuler", "Heun", "RKC", "INTEGRATORS",
           "make_integrator", "RHS"]

class _FixedStep:
    name = "fixed"
    order = 0
    adaptive = False
    beta = 2.0  # real stability interval [-beta, 0]

    def __init__(self, *, guard: bool = True, guard_window: int = 10):
        """Fixed-step method; ``guard`` enables the :class:`sim.stability.GrowthMonitor`."""
        from .stability import GrowthMonitor

        self.stats = IntegratorStats()
        self._k: list[np.ndarray] = []
        self.guard = bool(guard)
        self._monitor = GrowthMonitor(self.beta, window=guard_window, method=self.name)

    def _work(self, y: np.ndarray, n: int) -> list[np.ndarray]:
        if len(self._k) != n or self._k[0].shape != y.shape:
            self._k = [np.empty_like(y) for _ in range(n)]
        return self._k

    def _check(self, t, y, f, dt):
        if self.guard:
            self._monitor.check(t, y, f, dt)

    def summary(self) -> dict:
        return {"integrator": self.name, "order": self.order, "n_rhs": self.stats.n_rhs,
                "n_steps": self.stats.n_accepted, "adaptive": 0,
                "local_stiffness_max": self._monitor.lam_max}


class ForwardEuler(_FixedStep):
    """Forward Euler, ``y += dt f(t, y)``: first order, the paper's reference method.

    Stable for ``dt * rho <= 2`` (``rho`` the spectral radius of the Jacobian);
    the guard raises :class:`sim.stability.InstabilityError` beyond that.
    """

    name = "euler"
    order = 1
    beta = 2.0

    def advance(self, rhs, t, y, dt):
        (k,) = self._work(y, 1)
        rhs(t, y, k)
        self.stats.n_rhs += 1
        self._check(t, y, k, dt)
        self.stats.n_accepted += 1
        y_new = y + dt * k
        return y_new, t + dt, dt


class Heun(_FixedStep):
    """Heun's method (explicit trapezoidal RK2): second order, stable for ``dt * rho <= 2``."""

    name = "heun"
    order = 2
    beta = 2.0

    def advance(self, rhs, t, y, dt):
        k1, k2 = self._work(y, 2)
        rhs(t, y, k1)
        self._check(t, y, k1, dt)
        y_pred = y + dt * k1
        rhs(t + dt, y_pred, k2)
        self.stats.n_rhs += 2
        self.stats.n_accepted += 1
        k1 += k2
        k1 *= 0.5 * dt
        y_pred[...] = y
        y_pred += k1
        return y_pred, t + dt, dt


#: name -> integrator class.
INTEGRATORS: dict[str, type] = {"euler": ForwardEuler, "heun": Heun, "rkc": RKC}
assert set(INTEGRATORS) == set(INTEGRATOR_NAMES), "keep sim.params.INTEGRATOR_NAMES in step"


def make_integrator(name: str, **options) -> Integrator:
    """A fresh integrator by name; options go to its constructor (e.g. ``rtol``)."""
    try:
        cls = INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}; choose from "
                         f"{', '.join(sorted(INTEGRATORS))}") from None
    return cls(**options)
