"""Run a sheet simulation: initial shape -> integrator loop -> saves.

The loop is independent of the file format: it hands every saved frame to a
*writer* (anything with ``save(t, points, observables)``), so the HDF5 file in
:mod:`sheetlab.trajectory_file`, an in-memory list, or a sweep's reducer can
all receive the same stream. Blow-ups are detected at every step and end the
run with a :class:`SimulationBlowup` that names the cause and a safer step.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .errors import InstabilityError, SimulationBlowup
from .initial import initial_shape
from .integrators import make_integrator
from .mesh import Mesh, sheet_mesh
from .model import SheetModel
from .observables import OBSERVABLES, observables
from .orientation import orient
from .params import SheetParams, SimConfig

log = logging.getLogger(__name__)

__all__ = ["Writer", "MemoryWriter", "RunResult", "SimulationBlowup", "run_simulation",
           "resolve_epsilon", "MAX_DELTA_Z", "MAX_SPAN"]

#: Δz (units of a) beyond which a run is declared blown up (a disk of radius 1
#: cannot honestly span more than its diameter; 10 leaves a wide margin).
MAX_DELTA_Z = 10.0

#: In-plane span (max over x and y of max - min, units of a) beyond which a run
#: is declared blown up: a nearly inextensible disk spans about 2.
MAX_SPAN = 10.0


class Writer(Protocol):
    def save(self, t: float, points: np.ndarray, obs: dict[str, float]) -> None: ...


@dataclass
class MemoryWriter:
    """Keeps every saved frame in memory (tests, small runs, sweeps)."""

    t: list = field(default_factory=list)
    points: list = field(default_factory=list)
    obs: dict = field(default_factory=lambda: {k: [] for k in OBSERVABLES})

    def save(self, t, points, obs):
        self.t.append(float(t))
        self.points.append(np.array(points, copy=True))
        for k, v in obs.items():
            self.obs[k].append(v)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        return (np.asarray(self.t), np.asarray(self.points),
                {k: np.asarray(v) for k, v in self.obs.items()})


@dataclass
class RunResult:
    """What a run did: final state, timing and the integrator's account."""

    t_end: float
    points: np.ndarray
    n_saves: int
    wall_s: float
    integrator: dict
    epsilon: float
    status: str = "complete"
    final_observables: dict = field(default_factory=dict)
    #: Stokeslet sums run serial and parallel (:class:`sim.hydro.StokesletEvaluator`)
    kernel_calls: dict = field(default_factory=dict)


def resolve_epsilon(config: SimConfig, mesh: Mesh) -> SimConfig:
    """``config`` with its Stokeslet regularization fixed for ``mesh``.

    ``config.epsilon = None`` becomes :func:`sim.hydro.default_epsilon` of the
    mesh; an explicit value is kept (``config`` itself is returned). A caller
    that records the run's parameters before the run (a trajectory file's
    attributes) resolves once here and passes the result on.
    """
    if config.epsilon is not None:
        return config
    from dataclasses import replace

    from .hydro import default_epsilon

    return replace(config, epsilon=default_epsilon(mesh))


def _safe_dt(model: SheetModel, states: tuple[np.ndarray, ...], dt: float) -> float:
    """A step that forward Euler would survive, ``0.9 * 2 / rho``.

    ``rho`` (:func:`sim.stability.spectral_radius`) is the smallest estimate
    over ``states`` (the run passes its initial state and its last saved
    frame): the stiffness of a sane sheet hardly changes during a run, while a
    frame already wrecked by the instability reports a meaningless, huge rho.
    Falls back to a tenth of the failed step.
    """
    from .stability import spectral_radius

    rhos = []
    for y in states:
        try:
            rhos.append(spectral_radius(model.rhs, 0.0, y))
        except Exception as exc:  # a broken state cannot be linearized around
            log.debug("no spectral radius at a saved state (%s); skipped", exc)
            continue
    rho = min((r for r in rhos if np.isfinite(r) and r > 0), default=0.0)
    return min(dt / 2, 0.9 * 2.0 / rho) if rho > 0 else dt / 10


def _blowup(config: SimConfig, cause: str, t: float, safe_dt: float | None) -> SimulationBlowup:
    """The blow-up to raise: step advice only where a usable smaller step exists.

    A stable step below ``t_end * MIN_STEP_FRACTION`` (the smallest step
    :class:`SimConfig` accepts) or one needing more steps than
    ``DEFAULT_LIMITS["n_steps"]`` is no advice: the problem itself is too
    stiff (e.g. a tiny ``epsilon``), and the cause says so instead.
    """
    from .estimate import DEFAULT_LIMITS
    from .ranges import MIN_STEP_FRACTION

    floor = config.t_end * max(MIN_STEP_FRACTION, 1.0 / DEFAULT_LIMITS["n_steps"])
    if safe_dt is not None and safe_dt < floor:
        cause = (f"{cause} (a stable step would be about {safe_dt:.3g}, below any usable "
                 "step: check epsilon and the material parameters)")
        safe_dt = None
    return SimulationBlowup(cause, t, safe_dt)


def _initial_state(config: SimConfig, mesh: Mesh, y0) -> np.ndarray:
    """The first state: ``config``'s perturbed, oriented shape, or a checked copy of ``y0``."""
    if y0 is None:
        y = initial_shape(mesh, config.perturbation, config.amplitude, rng=config.seed)
        y = orient(y, config.orientation)
    else:
        try:
            y = np.array(y0, dtype=np.float64, copy=True)
        except (TypeError, ValueError):
            raise ValueError(f"y0 must be a finite {mesh.points.shape} array of numbers") from None
        if y.shape != mesh.points.shape or not np.isfinite(y).all():
            raise ValueError(f"y0 must be a finite {mesh.points.shape} array")
    if config.free_surface is not None and y[:, 2].max() >= config.free_surface:
        raise ValueError("the initial sheet reaches the free surface at "
                         f"z = {config.free_surface:g}")
    return y


def _check_step(config: SimConfig, model: SheetModel, y_new: np.ndarray, t: float,
                dt_try: float, states: tuple[np.ndarray, ...]) -> None:
    """Raise the :class:`SimulationBlowup` a step's result ``y_new`` calls for, if any.

    ``states`` (the initial and last saved states) are where a safe step is
    estimated (:func:`_safe_dt`).
    """
    if not np.isfinite(y_new).all():
        raise _blowup(config, "non-finite node positions (step too large for the "
                      "elastic stiffness, or an inverted triangle)", t,
                      _safe_dt(model, states, dt_try))
    span = np.ptp(y_new, axis=0)
    if span[2] > MAX_DELTA_Z:
        raise _blowup(config, f"delta_z = {span[2]:.3g} a exceeds {MAX_DELTA_Z:g} a",
                      t, _safe_dt(model, states, dt_try))
    if config.free_surface is not None and y_new[:, 2].max() >= config.free_surface:
        raise _blowup(config, f"the sheet reached the free surface at z = "
                      f"{config.free_surface:g} a (a smaller step will not "
                      "help: the model has no contact)", t, None)
    if max(span[0], span[1]) > MAX_SPAN:
        raise _blowup(config, f"in-plane span {max(span[0], span[1]):.3g} a exceeds "
                      f"{MAX_SPAN:g} a (runaway stretching)", t,
                      _safe_dt(model, states, dt_try))


def run_simulation(params: SheetParams, config: SimConfig, *, writer: Writer | None = None,
                   mesh: Mesh | None = None, progress: Callable[[float], None] | None = None,
                   integrator_options: dict | None = None, y0: np.ndarray | None = None,
                   t0: float = 0.0, limits: dict | None | str = "default") -> RunResult:
    """Integrate the sheet from its initial shape to ``config.t_end``.

    Parameters
    ----------
    params : SheetParams
        Sheet material (``ev``, ``ca``).
    config : SimConfig
        Mesh size, step, integrator, initial perturbation, save interval.
    writer : Writer, optional
        Receives ``save(t, points, observables)`` at t = 0 and every
        ``config.save_every`` strain units (and at ``t_end``).
    mesh : Mesh, optional
        Overrides the mesh ``config`` asks for (:func:`sim.mesh.sheet_mesh`).
    progress : callable, optional
        Called with the strain advanced since the previous call.
    integrator_options : dict, optional
        Extra keyword options for the integrator (``rtol``... ); ``config.tol``
        is passed as ``rtol = atol = tol`` to adaptive integrators and
        ``config.damping`` as RKC's ``damping`` (an option given here wins).
    y0 : (N, 3) array, optional
        Start from this configuration instead of ``config``'s perturbation
        (continuations, period maps); ``t0`` is its time and the run ends at
        ``t0 + config.t_end``.

    limits : dict, "default" or None, optional
        Resource limits checked before anything is built
        (:func:`sim.estimate.enforce_limits`; default
        :data:`sim.estimate.DEFAULT_LIMITS`). ``None``: no check here (a
        caller that checked already passes ``None``).

    Raises
    ------
    ValueError
        Bad ``y0``/``t0``, a sheet at or above the free surface, or
        (:class:`~sim.errors.ResourceLimitError`) a run estimated beyond ``limits``.
    SimulationBlowup
        Non-finite positions or velocities, ``delta_z > MAX_DELTA_Z``, or an
        integrator's own instability guard. Frames saved before stay saved.
    """
    from .estimate import enforce_limits

    if not isinstance(config, SimConfig):
        raise ValueError(f"config must be a SimConfig, got {type(config).__name__}")
    if not isinstance(params, SheetParams):
        raise ValueError(f"params must be a SheetParams, got {type(params).__name__}")
    try:
        t0 = float(t0)
    except (TypeError, ValueError):
        raise ValueError(f"t0 must be a finite number, got {t0!r}") from None
    if not math.isfinite(t0) or abs(t0) > 1e12:
        raise ValueError(f"t0 must be a finite number of at most 1e12 in size, got {t0!r}")
    if limits is not None:
        enforce_limits(config, limits, n_nodes=None if mesh is None else mesh.n_nodes,
                       frames_in_memory=isinstance(writer, MemoryWriter))
    if mesh is None:
        mesh = sheet_mesh(config.shape, config.n_rings, config.aspect_ratio,
                          config.triangulation)
    config = resolve_epsilon(config, mesh)
    model = SheetModel(mesh, params, epsilon=config.epsilon, precision=config.precision,
                       free_surface_z=config.free_surface)
    opts = dict(integrator_options or {})
    if config.tol is not None:
        opts.setdefault("rtol", config.tol)
        opts.setdefault("atol", config.tol)
    if config.damping is not None:
        opts.setdefault("damping", config.damping)
    integ = make_integrator(config.integrator, **opts)
    y = _initial_state(config, mesh, y0)
    t, dt = float(t0), config.dt
    n_saves = 0
    wall0 = time.perf_counter()

    y_start = y.copy()  # the initial and the last saved states: where a safe step
    y_good = y.copy()   # is estimated if the run blows up

    def save(t_, y_):
        nonlocal n_saves, y_good
        y_good = y_.copy()
        obs = observables(y_, mesh)
        if writer is not None:
            writer.save(t_, y_, obs)
        n_saves += 1
        return obs

    last_obs = save(t, y)
    n_save_total = max(1, math.ceil(config.t_end / config.save_every - 1e-9))
    reported = t
    for k in range(1, n_save_total + 1):
        t_save = t0 + min(k * config.save_every, config.t_end)
        while t < t_save - 1e-12 * max(1.0, t_save):
            dt_try = min(dt, t_save - t)
            try:
                y_new, t_new, dt_next = integ.advance(model.rhs, t, y, dt_try)
            except (FloatingPointError, ZeroDivisionError) as exc:
                raise _blowup(config, f"arithmetic failure ({exc})", t,
                                       _safe_dt(model, (y_start, y_good), dt_try)) from None
            except InstabilityError as exc:  # an integrator's instability guard
                # the guard's growth rate is estimated on a state already going
                # bad; the linearization at the last saved frame is more reliable
                safe = _safe_dt(model, (y_start, y_good), dt_try)
                raise _blowup(config, exc.cause, t, safe or exc.safe_dt) from None
            _check_step(config, model, y_new, t, dt_try, (y_start, y_good))
            # a step cut short to land on a save time must not shrink the next one
            if dt_try < dt and not integ.adaptive:
                dt_next = dt
            y, t, dt = y_new, t_new, dt_next
            if progress is not None and t - reported >= 0.01 * config.save_every:
                progress(t - reported)
                reported = t
        last_obs = save(t, y)
    if progress is not None and t > reported:
        progress(t - reported)
    return RunResult(t_end=t, points=y, n_saves=n_saves, wall_s=time.perf_counter() - wall0,
                     integrator=integ.summary(), epsilon=model.epsilon,
                     final_observables=last_obs,
                     kernel_calls=model.stokeslets.evaluator.choices)
