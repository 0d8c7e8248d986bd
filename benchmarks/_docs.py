"""Shared by the benchmark scripts: rewrite one ``## section`` of a Markdown page."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["replace_section"]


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
