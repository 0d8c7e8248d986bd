"""The valid range of every parameter of a run, declared once.

:data:`RANGES` maps each key of :class:`sim.params.SheetParams` and
:class:`sim.params.SimConfig` to its type, its bounds and a line of
documentation. The dataclasses check their fields with :func:`check`; the
command line (``sheetlab._cli_common.ranged``) and the TOML loader
(``sheetlab.config``) call the same function, so a value outside its range is
refused with the same words everywhere ("n_rings must be an integer in [2, 200],
got 300").

The bounds are generous for physics and tight enough that nothing overflows:
an absurd value is refused here instead of reaching the integrator as an
overflow, an endless loop or a misleading blow-up. Relations between keys
(:func:`check_relations`): ``dt`` and ``save_every`` may not be below
``t_end * 1e-9`` (such a run would never end).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

__all__ = ["Range", "RANGES", "check", "check_relations", "describe", "MIN_STEP_FRACTION"]

#: ``dt`` and ``save_every`` must be at least ``t_end`` times this.
MIN_STEP_FRACTION = 1e-9


@dataclass(frozen=True)
class Range:
    """Type and bounds of one parameter.

    ``kind`` is ``"float"``, ``"int"`` or ``"choice"``; ``lo``/``hi`` are
    inclusive unless ``lo_open``; ``optional`` allows ``None``.
    """

    name: str
    kind: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    optional: bool = False
    choices: tuple = ()
    doc: str = ""

    def text(self) -> str:
        """The range in words: ``a number in (0, 1e+06]``."""
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        left = "(" if self.lo_open else "["
        if self.kind == "int":
            return f"an integer in {left}{self.lo}, {self.hi}]"
        return f"a number in {left}{self.lo:g}, {self.hi:g}]"


_R = [
    # [sheet]
    Range("ev", "float", 1e-6, 1e9,
          doc="elasto-viscous number eta gamma_dot a^3 / K_B"),
    Range("ca", "float", 1e-9, 1e3, doc="capillary number eta gamma_dot a / G"),
    Range("kb_ratio", "float", 0.0, 1e3, lo_open=True,
          doc="dihedral constant over bending stiffness k_b / K_B (paper: 1.09)"),
    # [run]
    Range("n_rings", "int", 2, 200, doc="disk mesh rings (N = 1 + 4 n (n + 1) nodes)"),
    Range("t_end", "float", 1e-9, 1e7, doc="final time, strain units"),
    Range("dt", "float", 0.0, 1e3, lo_open=True, optional=True,
          doc="time step (first step of an adaptive integrator), >= t_end * 1e-9 "
              "(None: the integrator's default, sim.params.DEFAULT_DT)"),
    Range("integrator", "choice", choices=("euler", "heun", "rkc"), doc="time integrator"),
    Range("perturbation", "choice", choices=("flat", "random", "c-shape", "c-shape-x"),
          doc="initial shape"),
    Range("amplitude", "float", 0.0, 2.0, doc="perturbation size, units of a"),
    Range("seed", "int", 0, 2**63 - 1, doc="seed of the random perturbation"),
    Range("save_every", "float", 0.0, 1e7, lo_open=True,
          doc="strain units between saved frames, >= t_end * 1e-9"),
    Range("epsilon", "float", 1e-6, 10.0, optional=True,
          doc="Stokeslet regularization, units of a (None: default_epsilon of the mesh)"),
    Range("tol", "float", 1e-12, 1.0, optional=True,
          doc="error tolerance of an adaptive integrator"),
    Range("damping", "float", 0.0, 1e3, lo_open=True, optional=True,
          doc="RKC damping epsilon (w0 = 1 + epsilon / s^2; None: 2 with the default tol, "
              "10 with an explicit tol; sim.params.DEFAULT_DAMPING)"),
    Range("precision", "choice", choices=("float64", "float32"),
          doc="arithmetic of the Stokeslet sum"),
    Range("free_surface", "float", 0.0, 1e4, lo_open=True, optional=True,
          doc="height of a flat free surface above the sheet, units of a (None: free space)"),
    Range("shape", "choice", choices=("disk", "rectangle"), doc="the sheet"),
    Range("triangulation", "choice", choices=("rings", "spiral"),
          doc="how the disk is triangulated: concentric rings or a Vogel spiral"),
    Range("aspect_ratio", "float", 1.0, 1e3,
          doc="length over width of a rectangular sheet (ignored for the disk)"),
]

#: name -> :class:`Range`
RANGES: dict[str, Range] = {r.name: r for r in _R}


def describe(name: str) -> str:
    """``"name: a number in (0, 1e+07]"`` -- for help texts and error messages."""
    return f"{name}: {RANGES[name].text()}"


def check(name: str, value, *, label: str | None = None):
    """``value`` converted and checked against ``RANGES[name]``.

    Parameters
    ----------
    name : str
        A key of :data:`RANGES`.
    value
        A number (``int``/``float``/NumPy scalar; integral floats for ``int``
        keys), a string for ``choice`` keys, or ``None`` where optional.
    label : str, optional
        How the value is named in the message (default ``name``).

    Returns
    -------
    float, int, str or None

    Raises
    ------
    ValueError
        Wrong type, non-finite, or outside the range: one line naming the key
        and its range.
    """
    r = RANGES[name]
    label = label or name
    if value is None and r.optional:
        return None
    shown = repr(value)
    shown = shown if len(shown) <= 40 else shown[:37] + "..."
    bad = ValueError(f"{label} must be {r.text()}"
                     + (" or none" if r.optional else "") + f", got {shown}")
    if r.kind == "choice":
        if not isinstance(value, str) or value not in r.choices:
            raise bad
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise bad
    if r.kind == "int":
        if isinstance(value, numbers.Integral):
            v = int(value)
        else:
            f = float(value)
            if not math.isfinite(f) or f != int(f):
                raise bad
            v = int(f)
    else:
        try:
            v = float(value)
        except OverflowError:   # an integer beyond any float
            raise bad from None
        if not math.isfinite(v):
            raise bad
    if (v <= r.lo if r.lo_open else v < r.lo) or v > r.hi:
        raise bad
    return v


def check_relations(t_end: float, *, dt: float | None = None,
                    save_every: float | None = None) -> None:
    """Refuse a step or save interval below ``t_end * MIN_STEP_FRACTION`` (a run without end)."""
    floor = t_end * MIN_STEP_FRACTION
    for name, v in (("dt", dt), ("save_every", save_every)):
        if v is not None and v < floor:
            raise ValueError(f"{name} must be >= t_end * {MIN_STEP_FRACTION:g} = {floor:.3g} "
                             f"(t_end = {t_end:g}), got {v!r}")
