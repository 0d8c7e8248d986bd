"""Regularized Stokeslets: node velocities from node forces, free space, viscosity 1.

The Cortez--Fauci--Medovikov (2005) blob ``phi = 15 eps**4 / (8 pi (r**2 + eps**2)**3.5)``
gives the regularized Stokeslet (the ``1/(8 pi)`` included, ``eta = 1``)::

    u_i = sum_j [(r**2 + 2 eps**2) f_j + (f_j . r) r] / (8 pi (r**2 + eps**2)**1.5),
    r = x_i - x_j,

the ``j = i`` term included (it is finite, ``f_i / (4 pi eps)``). Units are the
simulator's: lengths in *a*, forces in ``eta gamma_dot a**2``, velocities in
``gamma_dot a``.

Public functions validate their inputs and call the numba kernels of
:mod:`sim._hydro_kernels`; plain-NumPy references used by the tests are in
:mod:`sim._reference`, and the rigid-disk drag validation in :mod:`sim.validation`.

Serial or parallel
------------------
:func:`stokeslet_velocity` runs the ``prange`` kernel when numba has more than
one thread (``numba.get_num_threads()``) and the pair count ``T * N`` is at
least :data:`PARALLEL_MIN_PAIRS` (8192, about 90 nodes); below that the
thread start-up costs more than it saves. :class:`StokesletEvaluator`, the
time stepper's path, goes further: above that size it times serial against
parallel on its own calls (blocks of calls at the start and again every few
thousand, totals compared) and
runs the faster, because on a machine loaded beyond its cores two threads
gain nothing. The symmetric kernels cut the pair triangle into a fixed number
of chunks (:data:`SYM_CHUNKS`) whatever the thread count, so serial and
parallel results are bit-identical and the choice never changes a trajectory.
Timings: docs/performance.md, "Stokeslet kernel". How idle OpenMP workers
wait decides whether two threads pay at the paper's size (N = 625):
:mod:`sim.threads`. ``parallel=True/False`` forces the choice;
``numba.set_num_threads(1)`` makes it serial.

Pair symmetry
-------------
The sheet's own sum (targets = sources, float64) evaluates each pair once and
uses it for both nodes (the tensor is even in ``r``): half the divisions and
square roots, in float64 and with float32 pair terms. ``symmetric=False``
keeps the one-sided target loop (also used for other targets).

Precision
---------
``precision="float64"`` (default) is float64 throughout. ``precision="float32"``
rounds positions and forces to float32, does the pair arithmetic in float32,
sums blocks of at most 512 sources in float32 and the block sums in float64;
it is faster (docs/performance.md) and its relative error against float64 is
a few 1e-7 per evaluation. Use it only where that error is acceptable
(e.g. explicit time stepping whose own error is far larger) and where nothing grows
from round-off: a mode that is unstable on the trajectory (the tilt of the flapping
disk at E_V = 47) starts from a seed ~1e9 times larger than in float64 and shows
hundreds of strain units earlier.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from . import _hydro_kernels as _k
from ._validate import finite_positive
from .mesh import Mesh

__all__ = ["stokeslet_velocity", "stokeslet_velocity_at", "free_surface_velocity_at",
           "mobility_matrix", "default_epsilon",
           "StokesletEvaluator", "EPSILON_OVER_H", "PARALLEL_MIN_PAIRS",
           "DISK_DRAG_BROADSIDE", "DISK_DRAG_EDGEWISE"]

#: Default regularization as a multiple of the mesh spacing ``mesh.spacing``;
#: chosen from the rigid-disk drag table in docs/validation.md.
EPSILON_OVER_H = 0.4

#: Smallest ``targets * sources`` for which the parallel kernel is used.
PARALLEL_MIN_PAIRS = 8192

#: Chunks of the pair triangle in the symmetric kernels: fixed, so that the sum
#: (its rounding) is the same for every thread count, serial or parallel.
SYM_CHUNKS = 8

#: Exact Stokes drag on a rigid disk of radius 1 at unit speed, eta = 1.
DISK_DRAG_BROADSIDE = 16.0
DISK_DRAG_EDGEWISE = 32.0 / 3.0

_PRECISIONS = ("float64", "float32")


# ----------------------------------------------------------------------------- validation

def _as_points(name: str, a, n: int | None = None) -> np.ndarray:
    raw = np.asarray(a)
    if raw.dtype.kind not in "fiu":  # no bool, complex, object or text arrays
        raise ValueError(f"{name} must be an array of real numbers, got dtype {raw.dtype}")
    arr = raw.astype(np.float64, copy=False)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} must have {n} rows, got {arr.shape[0]}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} must have at least one row")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    return arr


def _as_epsilon(epsilon) -> float:
    eps = finite_positive("epsilon", epsilon)
    if not 1e-150 <= eps <= 1e150:  # epsilon**2 must neither underflow nor overflow
        raise ValueError(f"epsilon must be in [1e-150, 1e150], got {epsilon!r}")
    return eps


def _check_precision(precision: str, eps: float | None = None) -> str:
    if precision not in _PRECISIONS:
        raise ValueError(f"precision must be one of {_PRECISIONS}, got {precision!r}")
    if precision == "float32" and eps is not None and not 1e-15 <= eps <= 1e15:
        # epsilon**2 (and the self term 2/epsilon) must stay normal float32 numbers
        raise ValueError(f"epsilon must be in [1e-15, 1e15] for float32 arithmetic, "
                         f"got {eps!r}")
    return precision


def _check_out(out, n: int) -> np.ndarray:
    if out is None:
        return np.empty((n, 3))
    if not isinstance(out, np.ndarray) or out.dtype != np.float64 or out.shape != (n, 3):
        raise ValueError(f"out must be a float64 array of shape ({n}, 3)")
    if not out.flags.writeable:
        raise ValueError("out must be writeable")
    return out


def _use_parallel(parallel: bool | None, n_targets: int, n_sources: int) -> bool:
    if parallel is not None:
        return bool(parallel)
    return numba.get_num_threads() > 1 and n_targets * n_sources >= PARALLEL_MIN_PAIRS


def _kernel(precision: str, parallel: bool):
    if precision == "float32":
        return _k.stokeslet_f32_parallel if parallel else _k.stokeslet_f32_serial
    return _k.stokeslet_parallel if parallel else _k.stokeslet_serial


def _run(tgt_soa: np.ndarray, src_soa: np.ndarray, f_soa: np.ndarray, eps: float,
         precision: str, parallel: bool, out: np.ndarray) -> None:
    """Kernel call on (3, T), (3, N), (3, N) C-contiguous arrays of the right dtype."""
    eps2 = np.float32(eps * eps) if precision == "float32" else eps * eps
    _kernel(precision, parallel)(tgt_soa[0], tgt_soa[1], tgt_soa[2], src_soa[0], src_soa[1],
                                 src_soa[2], f_soa[0], f_soa[1], f_soa[2], eps2, out)


def _sym_work(n: int, precision: str = "float64") -> tuple[np.ndarray, np.ndarray | None]:
    """Accumulators of the symmetric kernels: ``(SYM_CHUNKS, 3, n)`` float64 (and float32)."""
    work = np.empty((SYM_CHUNKS, 3, n))
    work32 = np.empty((SYM_CHUNKS, 3, n), dtype=np.float32) if precision == "float32" else None
    return work, work32


def _run_self(p_soa: np.ndarray, f_soa: np.ndarray, eps: float, precision: str, parallel: bool,
              symmetric: bool, out: np.ndarray,
              work: tuple[np.ndarray, np.ndarray | None] | None = None) -> None:
    """Velocities at the sources themselves (pair-symmetric unless ``symmetric=False``)."""
    if not symmetric:
        _run(p_soa, p_soa, f_soa, eps, precision, parallel, out)
        return
    w, w32 = _sym_work(p_soa.shape[1], precision) if work is None else work
    args = (p_soa[0], p_soa[1], p_soa[2], f_soa[0], f_soa[1], f_soa[2])
    if precision == "float64":
        kern = _k.stokeslet_sym_parallel if parallel else _k.stokeslet_sym_serial
        kern(*args, eps * eps, w, out)
    else:  # float32 pair terms, float64 sums
        kern = _k.stokeslet_sym_f32_parallel if parallel else _k.stokeslet_sym_f32_serial
        kern(*args, np.float32(eps * eps), w32, w, out)


def _soa(a: np.ndarray, precision: str) -> np.ndarray:
    return np.ascontiguousarray(a.T, dtype=np.float32 if precision == "float32" else np.float64)


# ----------------------------------------------------------------------------- public API

def stokeslet_velocity(points, forces, epsilon: float, *, out: np.ndarray | None = None,
                       precision: str = "float64", parallel: bool | None = None,
                       symmetric: bool = True) -> np.ndarray:
    """Velocities at the nodes induced by regularized Stokeslets at the same nodes.

    Parameters
    ----------
    points : (N, 3) array_like of float
        Node positions (units of *a*).
    forces : (N, 3) array_like of float
        Point forces the nodes exert on the fluid (units of ``eta gamma_dot a**2``).
    epsilon : float
        Regularization length, > 0 (units of *a*).
    out : (N, 3) float64 ndarray, optional
        Where to write the result; allocated if omitted.
    precision : {"float64", "float32"}
        Kernel arithmetic (see the module docstring); the result is float64.
    parallel : bool, optional
        Force the parallel (True) or serial (False) kernel; by default chosen
        from ``numba.get_num_threads()`` and ``N**2`` (module docstring).
    symmetric : bool
        Evaluate each pair once for both nodes (default; half the pair
        evaluations, module docstring); ``False`` runs the one-sided target loop.

    Returns
    -------
    (N, 3) float64 ndarray
        ``u_i`` (units of ``gamma_dot a``), equal to
        ``mobility_matrix(points, eps) @ forces.ravel()``.
    """
    p = _as_points("points", points)
    f = _as_points("forces", forces, p.shape[0])
    eps = _as_epsilon(epsilon)
    _check_precision(precision, eps)
    n = p.shape[0]
    out = _check_out(out, n)
    ps = _soa(p, precision)
    _run_self(ps, _soa(f, precision), eps, precision, _use_parallel(parallel, n, n),
              bool(symmetric), out)
    return out


def stokeslet_velocity_at(targets, sources, forces, epsilon: float, *,
                          out: np.ndarray | None = None, precision: str = "float64",
                          parallel: bool | None = None) -> np.ndarray:
    """Velocities at arbitrary targets induced by regularized Stokeslets at sources.

    Parameters
    ----------
    targets : (T, 3) array_like of float
        Where the velocity is wanted (units of *a*).
    sources : (N, 3) array_like of float
        Stokeslet positions.
    forces : (N, 3) array_like of float
        Force of each Stokeslet on the fluid.
    epsilon : float
        Regularization length, > 0.
    out, precision, parallel
        As in :func:`stokeslet_velocity`; ``out`` has shape ``(T, 3)``.

    Returns
    -------
    (T, 3) float64 ndarray
    """
    t = _as_points("targets", targets)
    s = _as_points("sources", sources)
    f = _as_points("forces", forces, s.shape[0])
    eps = _as_epsilon(epsilon)
    _check_precision(precision, eps)
    out = _check_out(out, t.shape[0])
    _run(_soa(t, precision), _soa(s, precision), _soa(f, precision), eps, precision,
         _use_parallel(parallel, t.shape[0], s.shape[0]), out)
    return out


class _TimedChoice:
    """Serial or parallel kernel, chosen from the cores' load and by timing both.

    Before each probe the load of *other* work is read (``load``, by default
    :class:`sim.threads.CpuLoad`): while fewer cores are idle than there are
    threads (:func:`sim.threads.room_for`) the probe is skipped and the serial
    kernel runs; until a first reading exists (0.1 s into the run) it runs serial
    too. A probe runs ``2 * rounds`` blocks of ``block`` calls, alternating serial
    and parallel, and keeps the kernel with the smaller total time: totals over
    blocks, not the fastest call, because on a loaded machine two threads are
    fast on most calls and far slower on the few where a worker was
    descheduled; a whole parallel block 1.5x slower per call than serial ends
    the probe early. The next probe comes ``period`` calls later (the load of a
    shared machine changes); each probe that confirms the choice doubles the
    wait, up to ``max_period``. While parallel runs, the load is read every
    ``recheck`` calls and other work appearing switches to serial at once. Both
    kernels give bit-identical results, so the choice changes only the speed.
    ``choices`` counts the calls run each way, ``skipped`` the probes not run
    for lack of idle cores.

    ``clock`` (seconds) and ``load`` (a callable returning the busy cores of other
    work, or ``None`` for no reading) are there to be replaced in tests.
    """

    def __init__(self, *, block: int = 40, rounds: int = 2, period: int = 2000,
                 max_period: int = 64000, load=None, n_threads: int | None = None,
                 cores: int | None = None, recheck: int = 256, clock=time.perf_counter):
        from .threads import usable_cores

        self.block, self.rounds = int(block), int(rounds)
        self.period, self.max_period = int(period), int(max_period)
        self._wait = self.period
        self._k = 0                          # calls since the current probe began
        self._tot = [0.0, 0.0]               # serial, parallel time in this probe
        self._n = [0, 0]                     # serial, parallel calls in this probe
        self.parallel = False
        self._chosen = False                 # no probe finished yet
        self.choices = {"serial": 0, "parallel": 0}
        self.skipped = 0
        self._load = load
        self._read_once = load is None
        self._threads = int(n_threads) if n_threads is not None else numba.get_num_threads()
        self._cores = int(cores) if cores is not None else usable_cores()
        self.recheck = int(recheck)
        self._clock = clock

    def _room(self) -> bool | None:
        """Whether the threads fit beside the other work now (None: no reading yet)."""
        from .threads import room_for

        if self._load is None:
            return True
        busy = self._load()
        if busy is None:
            return True if self._read_once else None
        self._read_once = True
        return room_for(self._threads, busy, self._cores)

    def run(self, fn, *args) -> None:
        """Call ``fn(parallel, *args)`` with the current choice (timed while probing).

        The first call of every block is run untimed: the first call of each kind
        in a process loads compiled code (far longer than a call) and would
        decide the comparison by itself.
        """
        n_probe = 2 * self.rounds * self.block
        if self._k == 0:
            room = self._room()
            if not room:                     # busy cores (or no reading yet): serial
                if room is False:
                    self.skipped += 1
                    self.parallel, self._wait = False, self.period
                    self._k = n_probe        # the next look in ``period`` calls
                fn(False, *args)
                self.choices["serial"] += 1
                if room is False:
                    self._k += 1
                return
        k = self._k
        self._k += 1
        if k < n_probe:
            par = bool((k // self.block) % 2)
            if k % self.block == 0:
                fn(par, *args)               # warm-up: not timed
            else:
                t0 = self._clock()
                fn(par, *args)
                self._tot[par] += self._clock() - t0
                self._n[par] += 1
            end_of_block = k % self.block == self.block - 1
            if par and end_of_block and (self._tot[1] / self._n[1]
                                         > 1.5 * self._tot[0] / self._n[0]):
                self._k = k = n_probe - 1    # a whole block clearly slower: stop paying
            if k == n_probe - 1:
                self._decide(self._tot[1] / self._n[1] < self._tot[0] / self._n[0])
        else:
            par = self.parallel
            if par and (k - n_probe) % self.recheck == self.recheck - 1 and \
                    self._room() is False:   # other work came: serial now, look again later
                self.parallel, self._wait, par = False, self.period, False
                self.skipped += 1
                self._k = n_probe + 1
            fn(par, *args)
            if self._k >= n_probe + self._wait:
                self._k, self._tot, self._n = 0, [0.0, 0.0], [0, 0]
        self.choices["parallel" if par else "serial"] += 1

    def _decide(self, choice: bool) -> None:
        confirmed = self._chosen and choice == self.parallel
        self._wait = min(2 * self._wait, self.max_period) if confirmed else self.period
        self.parallel, self._chosen = choice, True
        self._k = 2 * self.rounds * self.block


class StokesletEvaluator:
    """Allocation-free repeated :func:`stokeslet_velocity` for a fixed node count.

    Holds the struct-of-arrays work buffers, so a time stepper calling it every
    right-hand-side evaluation allocates nothing. Inputs are not re-validated
    beyond their shape (the caller owns them); use the function for one-off calls.

    Parameters
    ----------
    n_nodes : int
        N, the number of nodes.
    epsilon : float
        Regularization length, > 0.
    precision : {"float64", "float32"}
    parallel : bool or "timed", optional
        ``True``/``False`` force the kernel; ``None`` (default) is serial on one
        numba thread or below :data:`PARALLEL_MIN_PAIRS` pairs, else ``"timed"``:
        serial while other work leaves fewer idle cores than threads
        (:class:`sim.threads.CpuLoad`, read before each probe and every few hundred
        parallel calls); otherwise serial and parallel are timed on blocks of calls
        at the start and every few thousand calls after (:class:`_TimedChoice`),
        and the faster runs. The results do not depend on the choice (the kernels
        are bit-identical).
    free_surface_z : float, optional
        Height of a flat free surface (no penetration, no shear stress) above
        the sheet: each Stokeslet gets its mirror image, see
        :func:`free_surface_velocity_at`.
    symmetric : bool
        As in :func:`stokeslet_velocity` (the sheet's own sum; the image sum of a
        free surface has other targets than sources and runs one-sided).
    """

    def __init__(self, n_nodes: int, epsilon: float, *, precision: str = "float64",
                 parallel: bool | str | None = None, free_surface_z: float | None = None,
                 symmetric: bool = True):
        n = int(n_nodes)
        if n < 1:
            raise ValueError(f"n_nodes must be >= 1, got {n_nodes}")
        self.n_nodes = n
        self.epsilon = _as_epsilon(epsilon)
        self.precision = _check_precision(precision, self.epsilon)
        if parallel is None:
            parallel = "timed" if _use_parallel(None, n, n) else False
        if isinstance(parallel, str):
            if parallel != "timed":
                raise ValueError(f"parallel must be True, False, None or 'timed', got {parallel!r}")
            from .threads import CpuLoad

            self._choice: _TimedChoice | None = _TimedChoice(load=CpuLoad())
            self.parallel: bool | str = "timed"
        else:
            self._choice = None
            self.parallel = bool(parallel)
        self.symmetric = bool(symmetric)
        self._work = _sym_work(n, self.precision) if self.symmetric else None
        dtype = np.float32 if precision == "float32" else np.float64
        self._p = np.empty((3, n), dtype=dtype)
        self._f = np.empty((3, n), dtype=dtype)
        self.free_surface_z = None if free_surface_z is None else float(free_surface_z)
        if self.free_surface_z is not None:
            if not math.isfinite(self.free_surface_z):
                raise ValueError(f"free_surface_z must be finite, got {free_surface_z!r}")
            self._q = np.empty((3, n), dtype=dtype)   # image sources
            self._g = np.empty((3, n), dtype=dtype)   # image forces
            self._u = np.empty((n, 3))              # image velocities

    @property
    def symmetric_work(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Scratch of the pair-symmetric sum: ``(SYM_CHUNKS, 3, n)`` float64 (and float32).

        Overwritten by every symmetric sum, so a caller running the same kernels
        for these nodes (the one-call right-hand side, :mod:`sim.model`) may use
        it between calls instead of allocating its own. ``ValueError`` if the
        evaluator is not symmetric.
        """
        if self._work is None:
            raise ValueError("a non-symmetric StokesletEvaluator has no symmetric scratch")
        return self._work

    @property
    def current_parallel(self) -> bool:
        """Whether the kernel forced or last chosen by timing is the parallel one."""
        return self._choice.parallel if self._choice is not None else bool(self.parallel)

    @property
    def choices(self) -> dict[str, int]:
        """Calls run serial and parallel so far (all on one side unless ``"timed"``)."""
        if self._choice is not None:
            return dict(self._choice.choices)
        return {"serial": 0, "parallel": 0}

    def run_with_choice(self, fn, *args) -> None:
        """Call ``fn(parallel, *args)`` with this evaluator's serial/parallel choice.

        For a caller that fuses other work with the Stokeslet sum into one kernel
        call (:class:`sim.model.SheetModel`'s one-call right-hand side): the choice
        (timed if ``"timed"``) is then made, and counted, for the whole call.
        """
        if self._choice is None:
            fn(bool(self.parallel), *args)
        else:
            self._choice.run(fn, *args)

    def __call__(self, points: np.ndarray, forces: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the node velocities for ``points``, ``forces`` (N, 3) into ``out`` (N, 3)."""
        n = self.n_nodes
        for name, a in (("points", points), ("forces", forces), ("out", out)):
            if not isinstance(a, np.ndarray) or a.shape != (n, 3):
                raise ValueError(f"{name} must be an ({n}, 3) array, got "
                                 f"{getattr(a, 'shape', type(a).__name__)}")
        if out.dtype != np.float64 or not out.flags.writeable:
            raise ValueError(f"out must be a writeable float64 array, got {out.dtype}")
        if self.free_surface_z is not None and points[:, 2].max() >= self.free_surface_z:
            raise ValueError(f"points must lie below the free surface z = "
                             f"{self.free_surface_z:g} (max z = {points[:, 2].max():.3g})")
        np.copyto(self._p, points.T, casting="same_kind")
        np.copyto(self._f, forces.T, casting="same_kind")
        if self._choice is None:
            self._sum(self.parallel, out)
        else:
            self._choice.run(self._sum, out)
        return out

    def _sum(self, parallel: bool, out: np.ndarray) -> None:
        _run_self(self._p, self._f, self.epsilon, self.precision, parallel, self.symmetric,
                  out, self._work)
        if self.free_surface_z is not None:
            self._q[:2] = self._p[:2]
            np.subtract(2.0 * self.free_surface_z, self._p[2], out=self._q[2],
                        casting="same_kind")
            self._g[:2] = self._f[:2]
            np.negative(self._f[2], out=self._g[2])
            _run(self._p, self._q, self._g, self.epsilon, self.precision, parallel, self._u)
            out += self._u


def free_surface_velocity_at(targets, sources, forces, epsilon: float, surface_z: float, *,
                             precision: str = "float64") -> np.ndarray:
    """Regularized Stokeslets below a flat free surface ``z = surface_z``.

    A free surface (no penetration, no tangential stress) acts as a mirror:
    each Stokeslet at ``x`` with force ``(fx, fy, fz)`` gets an image at the
    reflected point ``(x, y, 2 h - z)`` with force ``(fx, fy, -fz)``. The sum is
    then mirror-symmetric about the surface: on it the normal velocity vanishes
    and the tangential velocity has zero normal derivative (zero shear stress),
    exactly, for the regularized kernel too. The background simple shear
    ``(y, 0, 0)`` satisfies both conditions on a horizontal surface already.

    Parameters
    ----------
    targets : (T, 3), sources : (N, 3), forces : (N, 3) array_like
        Units of *a* and ``eta gamma_dot a**2``; sources below the surface.
    epsilon : float
    surface_z : float
        Height h of the surface.

    Returns
    -------
    (T, 3) float64 ndarray of velocities.
    """
    s = _as_points("sources", sources)
    f = _as_points("forces", forces, s.shape[0])
    h = float(surface_z)
    if not math.isfinite(h):
        raise ValueError(f"surface_z must be finite, got {surface_z!r}")
    if np.any(s[:, 2] >= h):
        raise ValueError("sources must lie below the free surface")
    img = s.copy()
    img[:, 2] = 2.0 * h - s[:, 2]
    g = f * np.array([1.0, 1.0, -1.0])
    u = stokeslet_velocity_at(targets, s, f, epsilon, precision=precision)
    return u + stokeslet_velocity_at(targets, img, g, epsilon, precision=precision)


def mobility_matrix(points, epsilon: float) -> np.ndarray:
    """Dense regularized-Stokeslet mobility, node-major.

    Parameters
    ----------
    points : (N, 3) array_like of float
        Node positions (units of *a*).
    epsilon : float
        Regularization length, > 0.

    Returns
    -------
    (3N, 3N) float64 ndarray
        ``M[3i+k, 3j+l] = [(r**2 + 2 eps**2) delta_kl + r_k r_l] / (8 pi (r**2 + eps**2)**1.5)``
        with ``r = x_i - x_j``, so that ``u.ravel() = M @ f.ravel()``. Symmetric,
        and positive definite for distinct points.
    """
    p = _as_points("points", points)
    eps = _as_epsilon(epsilon)
    n = p.shape[0]
    out = np.empty((3 * n, 3 * n))
    ps = _soa(p, "float64")
    _k.mobility_fill(ps[0], ps[1], ps[2], eps * eps, out)
    return out


def default_epsilon(mesh: Mesh) -> float:
    """The regularization the simulator uses: ``EPSILON_OVER_H * mesh.spacing`` = 0.4 h.

    ``h = mesh.spacing`` is the mean edge length. The multiple 0.4 is chosen
    from the rigid-disk drag table (docs/validation.md, "Hydrodynamics:
    rigid-disk drag and the choice of epsilon"): at n_rings = 12 it gives the
    broadside drag 16 within 0.3% and the edgewise drag 32/3 within 4.7%, both
    errors falling monotonically with refinement at fixed epsilon/h (n_rings
    4 to 24). epsilon = 0.5 h (a prototype's choice) leaves the edgewise error
    at 6.4%, near the 7% bound, for a problem 1.46x less stiff (spectral radius of
    the sheet's right-hand side in the paper case, 2430 against 3540); 0.3 h
    balances the two errors (2.0%, 2.4%) but is 1.54x stiffer than 0.4 h and its
    broadside error converges slowly; at 0.35 h, where the broadside error changes
    sign, it does not shrink monotonically.

    Parameters
    ----------
    mesh : Mesh

    Returns
    -------
    float
        epsilon in units of *a*.
    """
    return float(EPSILON_OVER_H * mesh.spacing)
