"""Numbers with one-sigma uncertainties and their propagation through a function.

:class:`Quantity` is an input (value and one-sigma error, parsed from text such
as ``"11.4+-0.2"``); :func:`propagate` pushes a set of them through a
vectorised function of named arrays and returns one :class:`Estimate` per
output: the first-order (linear) error from a central-difference Jacobian and,
on request, a Monte Carlo check (Gaussian draws of every uncertain input,
draws outside an input's domain rejected) with its 16th/84th percentiles,
which stay right where the first-order error does not (a quantity that goes as
``a**3 / h**3`` with 10 % errors on *a* and *h* is skewed).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = ["Quantity", "Estimate", "propagate", "MC_SAMPLES", "MC_REL_THRESHOLD"]

#: Monte Carlo draws of :func:`propagate`.
MC_SAMPLES = 20_000
#: ``monte_carlo="auto"`` runs the check when an output's first-order relative
#: error exceeds this (where the linearisation of ``x**3`` starts to show).
MC_REL_THRESHOLD = 0.05

_PM = re.compile(r"^\s*([^+±]+?)\s*(?:(?:\+-|\+/-|±)\s*(\S+?)\s*(%?))?\s*$")


@dataclass(frozen=True)
class Quantity:
    """A value with a one-sigma uncertainty (same units; ``err = 0``: exact).

    Parameters
    ----------
    value : float
        Finite.
    err : float
        One-sigma error, finite and >= 0.
    """

    value: float
    err: float = 0.0

    def __post_init__(self):
        for name in ("value", "err"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
                raise ValueError(f"{name} must be a number, got {v!r}")
            if not math.isfinite(float(v)):
                raise ValueError(f"{name} must be finite, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.err < 0:
            raise ValueError(f"an uncertainty must be >= 0, got {self.err!r}")

    @classmethod
    def parse(cls, text: str, *, name: str = "value") -> Quantity:
        """``"11.4"``, ``"11.4+-0.2"``, ``"11.4±0.2"`` or ``"11.4+-2%"`` (relative)."""
        m = _PM.match(str(text))
        try:
            if not m:
                raise ValueError
            value = float(m.group(1))
            err = 0.0 if m.group(2) is None else float(m.group(2))
            if m.group(3):
                err = abs(value) * err / 100.0
            return cls(value, err)
        except ValueError:
            raise ValueError(f"{name} must be a number or NUMBER+-ERROR, got {text!r}") from None

    @classmethod
    def of(cls, v, *, name: str = "value") -> Quantity:
        """A Quantity from a Quantity, a number, a ``(value, err)`` pair or a text."""
        if isinstance(v, Quantity):
            return v
        if isinstance(v, str):
            return cls.parse(v, name=name)
        if isinstance(v, tuple | list) and len(v) == 2:
            try:
                return cls(*v)
            except ValueError as exc:
                raise ValueError(f"{name}: {exc}") from None
        try:
            return cls(v)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None

    def scaled(self, factor: float) -> Quantity:
        """The same quantity in other units (value and error times *factor*)."""
        return Quantity(self.value * factor, self.err * abs(factor))

    def __str__(self) -> str:
        return f"{self.value:.6g}" + (f" +- {self.err:.2g}" if self.err else "")


@dataclass(frozen=True)
class Estimate:
    """A derived number and its uncertainty.

    Attributes
    ----------
    value : float
        The function at the inputs' values.
    err : float
        First-order one-sigma error (sqrt of the sum of (df/dx_i sigma_i)^2).
    err_mc : float
        Standard deviation over the Monte Carlo draws (NaN: not run).
    lo_mc, hi_mc : float
        16th and 84th percentiles of the draws (NaN: not run); for a skewed
        output they differ from ``value -+ err``.
    """

    value: float
    err: float
    err_mc: float = math.nan
    lo_mc: float = math.nan
    hi_mc: float = math.nan

    @property
    def rel(self) -> float:
        """``err / |value|`` (NaN for a zero value)."""
        return self.err / abs(self.value) if self.value else math.nan

    def as_dict(self) -> dict:
        return {k: (v if math.isfinite(v) else None) for k, v in
                (("value", self.value), ("err", self.err), ("err_mc", self.err_mc),
                 ("lo_mc", self.lo_mc), ("hi_mc", self.hi_mc))}

    def __str__(self) -> str:
        s = f"{self.value:.4g} +- {self.err:.2g}"
        if math.isfinite(self.lo_mc):
            s += f" (Monte Carlo 68%: {self.lo_mc:.4g} to {self.hi_mc:.4g})"
        return s


def propagate(func: Callable[[dict], dict], inputs: Mapping[str, Quantity], *,
              valid: Callable[[dict], np.ndarray] | None = None,
              monte_carlo: bool | str = "auto", n_samples: int = MC_SAMPLES,
              rng: np.random.Generator | int | None = 0) -> tuple[dict[str, Estimate], int]:
    """Values and uncertainties of ``func(inputs)``.

    Parameters
    ----------
    func : callable
        ``func({name: (n,) array}) -> {name: (n,) array}``, elementwise in the
        samples (NaN for an output that cannot be formed).
    inputs : mapping name -> Quantity
        Independent inputs (no correlations).
    valid : callable, optional
        ``valid({name: (n,) array}) -> (n,) bool``: which Monte Carlo draws lie
        in the inputs' domains (others are rejected and redrawn once).
    monte_carlo : bool or "auto"
        Run the Monte Carlo check; ``"auto"`` when some output's first-order
        relative error exceeds :data:`MC_REL_THRESHOLD`.
    n_samples : int
    rng : numpy Generator or int seed

    Returns
    -------
    (dict name -> Estimate, int)
        The outputs, and the number of Monte Carlo draws used (0: not run).
    """
    names = list(inputs)
    x0 = {k: np.array([inputs[k].value]) for k in names}
    y0 = {k: float(v[0]) for k, v in func(x0).items()}
    var = dict.fromkeys(y0, 0.0)
    for k in names:
        s = inputs[k].err
        if s == 0:
            continue
        h = 1e-6 * max(abs(inputs[k].value), s)
        up = func({**x0, k: x0[k] + h})
        dn = func({**x0, k: x0[k] - h})
        for out in y0:
            d = (float(up[out][0]) - float(dn[out][0])) / (2 * h)
            var[out] += (d * s) ** 2 if math.isfinite(d) else math.nan
    first = {k: Estimate(v, math.sqrt(var[k]) if math.isfinite(y0[k]) else math.nan)
             for k, v in y0.items()}
    if monte_carlo == "auto":
        monte_carlo = any(e.rel > MC_REL_THRESHOLD for e in first.values()
                          if math.isfinite(e.rel))
    if not monte_carlo or not any(inputs[k].err for k in names):
        return first, 0
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    def draw(n):
        return {k: inputs[k].value + inputs[k].err * gen.standard_normal(n) for k in names}

    xs = draw(n_samples)
    if valid is not None:
        for _ in range(4):  # rejected draws redrawn (a truncated Gaussian)
            bad = ~np.asarray(valid(xs), dtype=bool)
            if not bad.any():
                break
            fresh = draw(int(bad.sum()))
            for k in names:
                xs[k][bad] = fresh[k]
        keep = np.asarray(valid(xs), dtype=bool)
        xs = {k: v[keep] for k, v in xs.items()}
    ys = func(xs)
    out = {}
    for k, e in first.items():
        y = np.asarray(ys[k], dtype=np.float64)
        y = y[np.isfinite(y)]
        if y.size < 2:
            out[k] = e
            continue
        lo, hi = np.percentile(y, [15.865, 84.135])
        out[k] = Estimate(e.value, e.err, float(np.std(y, ddof=1)), float(lo), float(hi))
    return out, int(next(iter(xs.values())).size)
