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

#: Limits of a TOML input (a config or a sweep spec): its size in bytes, its nesting,
#: a string's length and a list's length; beyond them it is refused before use.
MAX_TOML_BYTES = 1 << 20
MAX_TOML_DEPTH = 8
MAX_TOML_STRING = 1000
MAX_TOML_LIST = 100_000


def read_toml(path: str | Path, *, what: str = "config") -> dict:
    """The tables of a TOML file; ``InputError`` (a ValueError) naming the file and ``what``
    it is for a missing or unreadable file or invalid TOML."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_TOML_BYTES:
            raise InputError(f"{what} {str(p)!r} is {size} bytes (limit {MAX_TOML_BYTES})")
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"{what} file {str(p)!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} {str(p)!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {str(p)!r} is not valid TOML: {str(exc)[:200]}") from None
    except RecursionError:
        raise InputError(f"{what} {str(p)!r} nests deeper than {MAX_TOML_DEPTH} levels") \
            from None
    _check_shape(data, f"{what} {str(p)!r}")
    return data


def _check_shape(data, where: str) -> None:
    """Depth, string length and list length limits of parsed TOML (iteratively)."""
    todo = [(data, 1, "")]
    while todo:
        obj, depth, key = todo.pop()
        if depth > MAX_TOML_DEPTH:
            raise InputError(f"{where} nests deeper than {MAX_TOML_DEPTH} levels (at {key!r})")
        if isinstance(obj, str) and len(obj) > MAX_TOML_STRING:
            raise InputError(f"{where}: {key or 'a value'} is a string of {len(obj)} "
                             f"characters (limit {MAX_TOML_STRING})")
        if isinstance(obj, dict):
            todo.extend((v, depth + 1, f"{key}.{k}" if key else str(k)) for k, v in obj.items())
        elif isinstance(obj, list):
            if len(obj) > MAX_TOML_LIST:
                raise InputError(f"{where}: {key} has {len(obj)} values (limit "
                                 f"{MAX_TOML_LIST})")
            todo.extend((v, depth + 1, key) for v in obj)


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
