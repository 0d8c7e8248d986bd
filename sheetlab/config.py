"""TOML run configurations parsed into the simulator's dataclasses.

A file has two tables; an unknown table or key is an error::

    [sheet]
    ev = 47.0
    ca = 0.01
    # kb_ratio = 1.09

    [run]
    n_rings = 12
    t_end = 50.0
    integrator = "euler"
    dt = 6e-5
    perturbation = "c-shape"
    amplitude = 1e-4
    seed = 0
    save_every = 0.5
"""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path

from sim.params import SheetParams, SimConfig
from sim.ranges import RANGES, check

from .errors import InputError

__all__ = ["load_run_config"]

_TABLES = {"sheet": SheetParams, "run": SimConfig}


def read_toml(path: str | Path, *, what: str = "config") -> dict:
    """The tables of a TOML file; ``InputError`` (a ValueError) naming the file and ``what``
    it is for a missing or unreadable file or invalid TOML."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"{what} file {str(p)!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} {str(p)!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {str(p)!r} is not valid TOML: {exc}") from None


def load_run_config(path) -> tuple[dict, dict]:
    """Read ``path`` and return the ``[sheet]`` and ``[run]`` keyword dicts.

    Raises
    ------
    InputError
        Missing or unreadable file, invalid TOML, unknown table or key, or a
        value outside its range (:data:`sim.ranges.RANGES`; the message names
        the key and the range).
    """
    p = Path(path)
    data = read_toml(p, what="config")
    out = []
    for table in data:
        if table not in _TABLES:
            raise InputError(f"config {str(p)!r}: unknown table [{table}] "
                             f"(expected {', '.join(_TABLES)})")
    for table, cls in _TABLES.items():
        section = data.get(table, {})
        if not isinstance(section, dict):
            raise InputError(f"config {str(p)!r}: {table} must be a table")
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(section) - allowed)
        if unknown:
            raise InputError(f"config {str(p)!r}: unknown key(s) in [{table}]: "
                             f"{', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})")
        for key, value in section.items():  # the ranges of sim.ranges, naming file and key
            if key not in RANGES:
                continue
            try:
                check(key, value, label=f"[{table}] {key}")
            except ValueError as exc:
                raise InputError(f"config {str(p)!r}: {exc}") from None
        out.append(dict(section))
    return out[0], out[1]
