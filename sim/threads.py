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
from collections.abc import Iterator, MutableMapping

__all__ = ["apply_thread_settings", "thread_settings"]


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
