"""Shared by the benchmark scripts: interleaved timing, and rewriting one ``## section``
of a Markdown page."""

from __future__ import annotations

import os
import time
from pathlib import Path

__all__ = ["replace_section", "publish", "log_run", "time_interleaved", "RUN_LOG"]

#: Where a benchmark records when, where and how long it ran: the pages (docs/*.md) keep
#: the results and the command that makes them, this log the dated provenance.
RUN_LOG = Path(__file__).resolve().parents[1] / "docs" / "notes" / "runs.md"


def replace_section(path: Path, heading: str, body: str, *, header: str = "# Performance\n"
                    ) -> None:
    """Replace (or append) the ``heading`` section of ``path``, leaving the others intact.

    ``body`` is the section's text without its heading line; a section runs to the
    next ``## `` heading. The file (created with ``header`` if missing) is written
    under a temporary name and renamed.
    """
    path = Path(path)
    text = path.read_text() if path.exists() else header
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.rstrip() == heading), None)
    block = heading + "\n\n" + body.strip("\n") + "\n\n"
    if start is None:
        new = text.rstrip() + "\n\n" + block
    else:
        end = next((j for j in range(start + 1, len(lines)) if lines[j].startswith("## ")),
                   len(lines))
        new = "".join(lines[:start]) + block + "".join(lines[end:])
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(new.rstrip() + "\n")
    os.replace(tmp, path)


def publish(path: Path, heading: str, text: str, *, write: bool = True) -> None:
    """Print ``text`` and, if ``write``, make it the ``heading`` section of ``path``."""
    print(text)
    if write:
        replace_section(path, heading, text)
        print(f"wrote {heading!r} in {path}")


def log_run(page: str, heading: str, provenance: str, *, path: Path = RUN_LOG) -> None:
    """Add one dated line for a section a benchmark wrote: ``page``, ``heading``, ``provenance``.

    ``provenance`` is the run's wall time, machine and load, in words. The log is
    rewritten under a temporary name and renamed, like the pages.
    """
    import datetime as _dt

    path = Path(path)
    text = path.read_text() if path.exists() else (
        "# Benchmark runs: when, where, how long\n\nOne line per run that rewrote a section "
        "of a page in docs/ (newest last).\n")
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    line = f"- {stamp}, {page}, \"{heading.lstrip('# ')}\": {provenance.strip()}\n"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text.rstrip("\n") + "\n" + line)
    os.replace(tmp, path)


def time_interleaved(fns: dict, rounds: int, min_seconds: float) -> dict:
    """``{name: (median, min)}`` seconds per call; the variants alternate round by round.

    The machine is shared: interleaving gives every variant the same load, and the
    minimum over many short batches (each at least ``min_seconds``, about a scheduler
    time slice) is the figure least disturbed by other jobs. The first call of each
    variant compiles and warms caches; a second one sizes the batch unless the first
    already took half a second.
    """
    import numpy as np

    reps = {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        fn()
        one = time.perf_counter() - t0
        if one < 0.5:
            t0 = time.perf_counter()
            fn()
            one = time.perf_counter() - t0
        reps[name] = max(1, int(min_seconds / max(one, 1e-6)))
    ts = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(reps[name]):
                fn()
            ts[name].append((time.perf_counter() - t0) / reps[name])
    return {name: (float(np.median(v)), float(np.min(v))) for name, v in ts.items()}
