"""Threading settings for the numba kernels: an explicit call, never an import side effect.

numba's OpenMP workers wait for the next parallel region as GNU OpenMP tells
them: ``OMP_WAIT_POLICY=PASSIVE`` puts them to sleep at once, so every
fork-join pays a wake-up (at the paper's N = 625 two threads then gain
nothing); unbounded spinning (``ACTIVE``) is fastest on an idle machine but, on
one loaded beyond its cores, a spinning worker steals the core the other thread
needs. A bounded spin sits between: ``GOMP_SPINCOUNT=100000`` (about a tenth
of a millisecond of spinning, then sleep) lets two threads pay on an idle
machine and is no worse than serial on a loaded one (docs/performance.md,
"One time step"). The Stokeslet evaluator also times serial against
parallel on the run itself and keeps the faster (:class:`sim.hydro.StokesletEvaluator`),
so on a crowded machine it runs serial and the workers sleep.

Timing alone is not enough beside other work: a parallel region waits for its
slowest thread, and with another busy process on the cores one thread is
descheduled for a whole time slice now and then, so the parallel blocks of
every probe cost many serial calls each. The evaluator therefore first reads
how busy the cores are with *other* work (:class:`CpuLoad`: the busy time of
the cores this process may run on, from ``/proc/stat``, less this process' own
CPU time, over the time since the last reading) and does not try parallel at
all while fewer idle cores are left than it has threads (:func:`room_for`);
it reads the load again before every probe and, while running parallel, every
few hundred calls.

The variables are read when the OpenMP runtime starts (the first parallel
kernel), so set them before that:

- :func:`apply_thread_settings` sets ``GOMP_SPINCOUNT=100000`` unless the user
  chose ``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT``; the ``sheetlab`` command
  line calls it at start-up;
- :func:`thread_settings` does the same for a ``with`` block and restores the
  variables (and numba's thread count, if ``n_threads`` is given) afterwards.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator, MutableMapping

__all__ = ["apply_thread_settings", "thread_settings", "CpuLoad", "room_for", "usable_cores"]


#: Spin iterations of an idle OpenMP worker before it sleeps (GNU OpenMP).
SPIN_COUNT = 100_000

_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")


def apply_thread_settings(environ: MutableMapping[str, str] | None = None) -> None:
    """Set ``GOMP_SPINCOUNT`` in ``environ`` (default ``os.environ``) unless the wait is chosen.

    Nothing changes when ``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` is already set.
    """
    env = os.environ if environ is None else environ
    if not any(v in env for v in _VARIABLES):
        env["GOMP_SPINCOUNT"] = str(SPIN_COUNT)


@contextlib.contextmanager
def thread_settings(*, n_threads: int | None = None) -> Iterator[None]:
    """:func:`apply_thread_settings` (and ``numba.set_num_threads``) for a block, then restore."""
    old = {v: os.environ.get(v) for v in _VARIABLES}
    prev = None
    apply_thread_settings()
    try:
        if n_threads is not None:
            import numba

            prev = numba.get_num_threads()
            numba.set_num_threads(int(n_threads))
        yield
    finally:
        if prev is not None:
            import numba

            numba.set_num_threads(prev)
        for v, value in old.items():
            if value is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = value


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity; ``os.cpu_count()`` without one)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):
        return max(os.cpu_count() or 1, 1)


def room_for(n_threads: int, others_busy: float | None, cores: int) -> bool:
    """Whether ``n_threads`` threads fit beside ``others_busy`` cores of other work.

    ``None`` (no reading) is room (the timing decides). One core's worth of idle
    time is kept per thread, less half a core of slack: with 2 threads on 2 cores
    any other process using more than half a core means serial.
    """
    if others_busy is None:
        return True
    return cores - others_busy >= n_threads - 0.5


class CpuLoad:
    """Cores kept busy by other processes, averaged since the previous reading.

    ``reading()`` returns ``(busy cores of the others, seconds covered)``, or
    ``None`` where ``/proc/stat`` cannot be read or less than ``min_window``
    seconds have passed since the previous reading (the kernel counts in
    1/100 s ticks); a reading that returns a value starts the next window.
    Only the cores of this process' affinity are counted, and this process' own
    CPU time (all its threads) is subtracted.
    """

    def __init__(self, *, min_window: float = 0.1, stat_path: str = "/proc/stat"):
        self.min_window = float(min_window)
        self._path = stat_path
        try:
            self._cpus = {f"cpu{c}" for c in os.sched_getaffinity(0)}
        except (AttributeError, OSError):
            self._cpus = None
        try:
            self._tick = float(os.sysconf("SC_CLK_TCK"))
        except (ValueError, OSError, AttributeError):
            self._tick = 100.0
        self._last = self._sample()

    def _sample(self):
        try:
            with open(self._path) as fh:
                lines = fh.read().splitlines()
        except OSError:
            return None
        busy = 0.0
        seen = 0
        for line in lines:
            name, _, rest = line.partition(" ")
            if not name.startswith("cpu") or name == "cpu":
                continue
            if self._cpus is not None and name not in self._cpus:
                continue
            v = [float(x) for x in rest.split()]
            if len(v) < 4:
                continue
            idle = v[3] + (v[4] if len(v) > 4 else 0.0)       # idle + iowait
            busy += sum(v[:8]) - idle                          # without guest (in user)
            seen += 1
        if not seen:
            return None
        t = os.times()
        return time.monotonic(), busy / self._tick, t.user + t.system

    def reading(self) -> tuple[float, float] | None:
        now = self._sample()
        if now is None or self._last is None:
            self._last = now
            return None
        dt = now[0] - self._last[0]
        if dt < self.min_window:
            return None
        others = ((now[1] - self._last[1]) - (now[2] - self._last[2])) / dt
        self._last = now
        return max(others, 0.0), dt

    def __call__(self) -> float | None:
        """Busy cores of the others since the previous reading, or ``None`` (no reading)."""
        r = self.reading()
        return None if r is None else r[0]
