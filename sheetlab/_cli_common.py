"""What every ``sheetlab`` subcommand shares: option types, output checks, the summary line.

Conventions (README, "Conventions"):

- every subcommand takes ``--quiet`` (no progress bars or step reports; the
  summary line stays) and, if it writes, ``--overwrite``: without it an output
  that exists (a file, or a non-empty output folder) is refused, exit 2;
- exactly one summary line goes to stdout, prefixed ``sheetlab <command>: ``
  (:func:`summary`); progress, step reports, warnings and errors go to stderr
  (:func:`info`);
- outputs are written through :mod:`sheetlab._atomic`.

A command module uses::

    p = sub.add_parser(...)
    p.add_argument("--radius-mm", type=positive("--radius-mm"))
    add_common_flags(p, writes=True)
    ...
    check_outputs([out], overwrite=args.overwrite)
    summary("render", f"... -> {out}")
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Iterable
from pathlib import Path

from .errors import UsageError

__all__ = ["positive", "nonnegative", "finite", "int_at_least", "jobs_flag", "laser_angle",
           "float_list",
           "int_list", "ranged", "at_most", "in_range", "physical", "PHYSICAL_RANGES",
           "add_common_flags", "check_outputs", "output_dir", "summary", "info"]


def _number(name: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
    return v


def finite(name: str):
    """Argparse type: a finite number."""
    return lambda text: _number(name, text)


def positive(name: str):
    """Argparse type: a finite number > 0."""
    def conv(text: str) -> float:
        v = _number(name, text)
        if not v > 0:
            raise argparse.ArgumentTypeError(f"{name} must be positive, got {text!r}")
        return v
    return conv


def nonnegative(name: str):
    """Argparse type: a finite number >= 0."""
    def conv(text: str) -> float:
        v = _number(name, text)
        if not v >= 0:
            raise argparse.ArgumentTypeError(f"{name} must be >= 0, got {text!r}")
        return v
    return conv


def laser_angle(name: str = "--laser-angle"):
    """Argparse type: a laser-sheet angle to the disk plane, degrees, in [0.1, 89.9].

    (0, 90) is the geometric range; the last tenth of a degree at either end
    is refused because ``tan`` there under- or overflows the line's scale.
    """
    def conv(text: str) -> float:
        v = _number(name, text)
        if not 0.1 <= v <= 89.9:
            raise argparse.ArgumentTypeError(f"{name} must be in [0.1, 89.9] degrees, "
                                             f"got {text!r}")
        return v
    return conv


def int_at_least(name: str, lo: int, hi: int | None = None):
    """Argparse type: an integer >= ``lo`` (and <= ``hi`` if given)."""
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") \
                from None
        if v < lo or (hi is not None and v > hi):
            rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"{name} must be {rng}, got {str(v)[:30]}")
        return v
    return conv


def jobs_flag(name: str = "--jobs"):
    """Argparse type of a worker count: an integer in [1, :data:`imaging._pool.MAX_JOBS`]."""
    from imaging._pool import MAX_JOBS

    return int_at_least(name, 1, MAX_JOBS)


def ranged(key: str):
    """Argparse type for a simulation parameter: its range from :data:`sim.ranges.RANGES`.

    The text is parsed as the key's type (integer or number; ``none`` for an
    optional key) and checked by :func:`sim.ranges.check`, so the flag, the
    TOML key and the dataclass field share one range and one message.
    """
    from sim.ranges import RANGES, check

    r = RANGES[key]

    def conv(text: str):
        if r.optional and text.strip().lower() == "none":
            return None
        try:
            v = int(text) if r.kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key} must be {r.text()}, got {text!r}") \
                from None
        try:  # argparse names the flag; the message names the key and its range
            return check(key, v)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return conv


def at_most(name: str, base, hi: float):
    """Argparse type ``base`` (e.g. ``positive(name)``) with an upper bound ``hi``."""
    def conv(text: str):
        v = base(text)
        if v > hi:
            raise argparse.ArgumentTypeError(f"{name} must be <= {hi:g}, got {text!r}")
        return v
    return conv


def in_range(name: str, lo: float, hi: float):
    """Argparse type: a finite number in ``[lo, hi]``."""
    def conv(text: str) -> float:
        v = _number(name, text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} must be in [{lo:g}, {hi:g}], got {text!r}")
        return v
    return conv


#: The measurement options of extract and render, declared once: flag -> (lo, hi).
PHYSICAL_RANGES = {
    "--um-per-px": (1e-3, 1e6),     # micrometres per pixel
    "--radius-mm": (1e-3, 1e4),     # disk radius, mm
    "--shear-rate": (1e-9, 1e6),    # 1/s
    "--fps": (1e-3, 1e6),           # frames per second
}


def physical(flag: str):
    """Argparse type for a measurement option: a number in ``PHYSICAL_RANGES[flag]``."""
    return in_range(flag, *PHYSICAL_RANGES[flag])


def float_list(text: str) -> list[float]:
    """Argparse type: comma-separated finite numbers (at least one)."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") \
            from None
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one number")
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return vals


def int_list(text: str) -> list[int]:
    """Argparse type: comma-separated integers (at least one)."""
    try:
        vals = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") \
            from None
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one integer")
    return vals


def add_common_flags(p: argparse.ArgumentParser, *, writes: bool = True) -> None:
    """Add ``--quiet`` and (for a command that writes) ``--overwrite``."""
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars or step reports (the summary line stays)")
    if writes:
        p.add_argument("--overwrite", action="store_true",
                       help="replace existing outputs (default: refuse, exit 2)")


def check_outputs(paths: Iterable[str | os.PathLike], *, overwrite: bool,
                  suffixes: tuple[str, ...] | None = None) -> list[Path]:
    """Validate output files before any work starts (nothing is created).

    :func:`sheetlab._atomic.check_writable` on each: a path that is a folder, a
    missing or unwritable folder (``InputError``), or an existing file without
    ``overwrite`` (``OutputExistsError``; the command line adds "pass --overwrite").
    With ``suffixes``, a file name ending otherwise is a ``UsageError``.
    """
    from ._atomic import check_writable

    paths = [Path(p) for p in paths]
    for p in paths:
        if suffixes is not None and p.suffix.lower() not in suffixes:
            raise UsageError(f"--out must end in {' or '.join(suffixes)}, got {p.name}")
    return [check_writable(p, overwrite=overwrite) for p in paths]


def output_dir(path: str | os.PathLike, *, overwrite: bool, create: bool = True) -> Path:
    """Validate (and create, unless ``create=False``) an output folder.

    An existing non-empty folder is refused without ``overwrite``; with it,
    the command's files in it are replaced (others are left alone).
    """
    d = Path(path)
    if d.exists() and not d.is_dir():
        raise UsageError(f"--out {str(d)!r} exists and is not a folder")
    if d.is_dir() and any(d.iterdir()) and not overwrite:
        raise UsageError(f"output folder {str(d)!r} exists and is not empty "
                         "(pass --overwrite to replace its outputs)")
    parent = d.parent if str(d.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"--out: parent folder {str(parent)!r} does not exist")
    if create:
        try:
            d.mkdir(exist_ok=True)
        except OSError as exc:
            raise UsageError(f"cannot create --out folder {str(d)!r}: "
                             f"{exc.strerror or exc}") from None
        from ._atomic import probe_writable

        probe_writable(d)
    return d


def summary(command: str, text: str) -> None:
    """Print the command's one summary line on stdout: ``sheetlab <command>: <text>``."""
    print(f"sheetlab {command}: {' '.join(text.split())}", flush=True)


def info(args, text: str) -> None:
    """A step report or note on stderr, unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(text, file=sys.stderr, flush=True)
