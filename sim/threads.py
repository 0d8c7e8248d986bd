"""Threading settings for the numba kernels: an explicit call, never an import side effect.

numba's OpenMP threading layer spins its worker threads by default. On a
machine loaded beyond its cores each fork-join then waits a scheduler tick for
a parked worker: at N = 625 on the shared 2-core development machine one
Stokeslet sum took 15 ms with two spinning threads against 1.2 ms serial;
passive waiting brought it back to about 1.2 ms (docs/performance.md). The
variable is read when the OpenMP runtime starts (the first parallel kernel), so
set it before that:

- :func:`apply_thread_settings` sets ``OMP_WAIT_POLICY=PASSIVE`` unless the
  user chose a value; the ``sheetlab`` command line calls it at start-up;
- :func:`thread_settings` does the same for a ``with`` block and restores the
  variable (and numba's thread count, if ``n_threads`` is given) afterwards.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, MutableMapping

__all__ = ["apply_thread_settings", "thread_settings"]


def apply_thread_settings(environ: MutableMapping[str, str] | None = None) -> None:
    """Set ``OMP_WAIT_POLICY=PASSIVE`` in ``environ`` (default ``os.environ``) unless set."""
    (os.environ if environ is None else environ).setdefault("OMP_WAIT_POLICY", "PASSIVE")


@contextlib.contextmanager
def thread_settings(*, n_threads: int | None = None) -> Iterator[None]:
    """:func:`apply_thread_settings` (and ``numba.set_num_threads``) for a block, then restore."""
    old = os.environ.get("OMP_WAIT_POLICY")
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
        if old is None:
            os.environ.pop("OMP_WAIT_POLICY", None)
        else:
            os.environ["OMP_WAIT_POLICY"] = old
