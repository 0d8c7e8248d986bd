"""Sweep specifications: a TOML file -> frozen dataclasses -> the list of :class:`SweepCase`.

A specification has a ``[grid]`` table and one ``[start.<kind>]`` table per
kind of initial perturbation; anything else is an error::

    [grid]
    ev = [5, 10, 14, 18, 22]          # or ev = {start = 5, stop = 80, num = 20}
    ca = 0.01                         # a scalar, or a list (another grid axis)
    n_rings = 8
    t_end = 800.0
    integrator = "rkc"
    tol = 1e-3
    save_every = 0.25
    early_stop = true                 # end a run once its regime is settled

    [start.random]                    # the paper's random node displacements
    amplitude = 1e-4                  # default 1e-4 a, as in the paper
    seeds = [0, 1]

    [start.c-shape]                   # z = dz0 * y**2: Δz0 = dz0 (units of a)
    dz0 = [0.05, 0.1, 0.3]

    [start.flat]                      # no perturbation (round-off only)

    [fidelity]                        # optional: mesh, tol and precision from the
    quantity = "regime"               # fidelity table (sheetlab.fidelity.choose_fidelity)
    accuracy = 0.0                    # for this quantity and accuracy; [grid] then sets
                                      # none of n_rings, tol, precision, integrator

Every key of ``[grid]`` is a :class:`sheetlab.sweep.SweepCase` field other than
``perturbation``, ``amplitude`` and ``seed`` (which the starts set), so a new
case field (say ``free_surface``) becomes a grid key without touching this
module. A list is a grid axis; the cases are the product of the axes (in the
order of the case fields, ``ev`` outermost) and the starts (in file order, each
expanded over its amplitudes and seeds). With ``[fidelity]`` every case gets the
chosen ``n_rings``, ``tol`` and ``precision`` (RKC, the default eps/h 0.4) and records
the choice in its ``fidelity`` field; a choice the table has no evidence for is an
error (:class:`sheetlab.fidelity.NoFidelityEvidence`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .fidelity import FidelityChoice, choose_fidelity
from .sweep import SweepCase

__all__ = ["Start", "SweepSpec", "load_sweep_spec", "parse_sweep_spec", "START_KEYS"]

#: keys each start kind accepts (and their defaults)
START_KEYS = {
    "random": {"amplitude": 1e-4, "seeds": [0]},
    "c-shape": {"dz0": [0.1]},
    "flat": {},
}
#: case fields set by the starts, not by [grid]
_START_FIELDS = ("perturbation", "amplitude", "seed", "fidelity")
#: [grid] keys that a [fidelity] table sets instead
_FIDELITY_FIELDS = ("n_rings", "tol", "precision", "integrator")


@dataclass(frozen=True)
class Start:
    """One kind of initial perturbation, expanded over amplitudes and seeds.

    Parameters
    ----------
    kind : {"random", "c-shape", "flat"}
    amplitudes : tuple of float
        Perturbation sizes (units of a): the random amplitude, or the C shape's Δz0.
    seeds : tuple of int
        Seeds of the random perturbation (``(0,)`` for the deterministic kinds).
    """

    kind: str
    amplitudes: tuple[float, ...]
    seeds: tuple[int, ...] = (0,)

    def variants(self) -> list[dict]:
        return [dict(perturbation=self.kind, amplitude=a, seed=s)
                for a in self.amplitudes for s in self.seeds]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep specification.

    Parameters
    ----------
    grid : tuple of (name, values)
        The grid axes, SweepCase field names with a tuple of values each, in
        case-field order.
    starts : tuple of Start
    fidelity : FidelityChoice or None
        The ``[fidelity]`` choice, if the spec has one.
    """

    grid: tuple[tuple[str, tuple], ...]
    starts: tuple[Start, ...]
    fidelity: FidelityChoice | None = None

    def n_cases(self) -> int:
        """How many cases :meth:`cases` makes (counted, not built)."""
        n = 1
        for _, v in self.grid:
            n *= len(v)
        return n * sum(len(st.amplitudes) * len(st.seeds) for st in self.starts)

    def cases(self) -> list[SweepCase]:
        """The cases, validated (raises ValueError on a bad value, or past
        :data:`sheetlab.sweep.MAX_CASES` cases, counted before any is built)."""
        from .sweep import MAX_CASES

        if self.n_cases() > MAX_CASES:
            raise ValueError(f"the spec makes {self.n_cases():,} cases (limit {MAX_CASES:,})")
        names = [n for n, _ in self.grid]
        out = []
        fid = {} if self.fidelity is None else dict(
            n_rings=self.fidelity.n_rings, tol=self.fidelity.tol,
            precision=self.fidelity.precision, integrator="rkc",
            fidelity=self.fidelity.record())
        for combo in itertools.product(*(v for _, v in self.grid)):
            base = dict(zip(names, combo)) | fid
            for start in self.starts:
                for var in start.variants():
                    out.append(SweepCase(**base, **var))
        return out


def _as_list(key: str, value) -> list:
    if isinstance(value, dict):
        extra = set(value) - {"start", "stop", "num"}
        if extra or not {"start", "stop", "num"} <= set(value):
            raise ValueError(f"{key}: a range is {{start = .., stop = .., num = ..}}, got "
                             f"{sorted(value)}")
        num = value["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ValueError(f"{key}: num must be an integer >= 1, got {num!r}")
        return [float(v) for v in np.round(np.linspace(value["start"], value["stop"], num), 10)]
    vals = list(value) if isinstance(value, list) else [value]
    if not vals:
        raise ValueError(f"{key}: empty list")
    return vals


def parse_sweep_spec(data: dict) -> SweepSpec:
    """Validate a decoded TOML document (a dict) into a :class:`SweepSpec`.

    Raises
    ------
    ValueError
        Unknown table or key, a missing ``[grid].ev`` or start, or a value that
        makes an invalid case.
    """
    unknown = sorted(set(data) - {"grid", "start", "fidelity"})
    if unknown:
        raise ValueError(f"unknown table(s) {', '.join(unknown)} (expected [grid], "
                         "[start.<kind>] and optionally [fidelity])")
    grid = data.get("grid")
    if not isinstance(grid, dict) or "ev" not in grid:
        raise ValueError("a [grid] table with ev is required")
    allowed = [f.name for f in fields(SweepCase) if f.name not in _START_FIELDS]
    bad = sorted(set(grid) - set(allowed))
    if bad:
        raise ValueError(f"unknown key(s) in [grid]: {', '.join(bad)} (allowed: "
                         f"{', '.join(allowed)})")
    fidelity = _fidelity(data["fidelity"], grid) if "fidelity" in data else None
    axes = tuple((name, tuple(_as_list(f"grid.{name}", grid[name])))
                 for name in allowed if name in grid)
    starts_raw = data.get("start")
    if not isinstance(starts_raw, dict) or not starts_raw:
        raise ValueError("at least one [start.<kind>] table is required (kinds: "
                         f"{', '.join(START_KEYS)})")
    starts = []
    for kind, opts in starts_raw.items():
        if kind not in START_KEYS:
            raise ValueError(f"unknown start [start.{kind}] (kinds: {', '.join(START_KEYS)})")
        if not isinstance(opts, dict):
            raise ValueError(f"start.{kind} must be a table")
        bad = sorted(set(opts) - set(START_KEYS[kind]))
        if bad:
            raise ValueError(f"unknown key(s) in [start.{kind}]: {', '.join(bad)} (allowed: "
                             f"{', '.join(START_KEYS[kind]) or 'none'})")
        o = {**START_KEYS[kind], **opts}
        if kind == "random":
            starts.append(Start(kind, tuple(_as_list("start.random.amplitude", o["amplitude"])),
                                tuple(_as_list("start.random.seeds", o["seeds"]))))
        elif kind == "c-shape":
            starts.append(Start(kind, tuple(_as_list("start.c-shape.dz0", o["dz0"]))))
        else:
            starts.append(Start(kind, (0.0,)))
    spec = SweepSpec(grid=axes, starts=tuple(starts), fidelity=fidelity)
    spec.cases()            # validate every value now
    return spec


def _fidelity(opts, grid: dict) -> FidelityChoice:
    """The ``[fidelity]`` table's choice (at the sweep cases' default eps/h)."""
    from sim.hydro import EPSILON_OVER_H

    if not isinstance(opts, dict):
        raise ValueError("fidelity must be a table")
    bad = sorted(set(opts) - {"quantity", "accuracy"})
    if bad or not {"quantity", "accuracy"} <= set(opts):
        raise ValueError("[fidelity] takes quantity and accuracy (got "
                         f"{', '.join(sorted(opts)) or 'nothing'})")
    clash = [k for k in _FIDELITY_FIELDS if k in grid]
    if clash:
        raise ValueError(f"[grid] {', '.join(clash)} cannot be combined with [fidelity] "
                         "(the fidelity table sets them)")
    acc = opts["accuracy"]
    if isinstance(acc, bool) or not isinstance(acc, (int, float)):
        raise ValueError(f"fidelity.accuracy must be a number, got {acc!r}")
    return choose_fidelity(str(opts["quantity"]), float(acc), eps_over_h=EPSILON_OVER_H)


def load_sweep_spec(path) -> SweepSpec:
    """Read and validate a sweep specification file.

    Raises
    ------
    ValueError
        Missing or unreadable file, invalid TOML, or anything :func:`parse_sweep_spec` rejects
        (the message names the file).
    """
    from .config import read_toml

    p = Path(path)
    data = read_toml(p, what="sweep spec")
    try:
        return parse_sweep_spec(data)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"sweep spec {str(p)!r}: {exc}") from None
