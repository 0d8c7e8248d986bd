"""Fidelity per question: the cheapest model settings shown to answer a quantity to an accuracy.

The table (``sheetlab/data/fidelity.csv``, a copy of ``docs/results/fidelity.csv``;
both written by ``benchmarks/fidelity_table.py`` from the result tables it cites)
has one row per quantity and model setting, with the accuracy that setting was
shown to reach and the runs that show it. Columns:

``quantity``
    One of :data:`QUANTITIES`: ``period`` (flapping period of ``kappa_y``),
    ``amplitude`` (max ``|a kappa_y|`` of flapping), ``regime`` (the label of
    :func:`sheetlab.regimes.classify`), ``threshold`` (E_V where a Floquet mode of
    the rolling disk turns unstable), ``growth_rate`` (a Floquet growth rate).
``n_rings``, ``eps_over_h``, ``tol``, ``precision``
    The setting: disk mesh rings, Stokeslet regularization over the mean edge
    length, RKC tolerance, Stokeslet arithmetic.
``error``
    The accuracy shown. For ``period``, ``amplitude``, ``threshold`` and
    ``growth_rate``: a bound on the relative error against the continuum limit
    (``|x - x0| / x0`` plus the limit's own one-sigma, plus the tolerance's
    share). For ``regime``: the fraction of the E_V tested where the label
    differs from the next finer mesh's (0 = the same everywhere tested). NaN:
    no evidence (never chosen).
``conditions``
    Where the evidence holds (E_V, Ca, start); outside it the row is an
    extrapolation, which the choice records.
``reference``, ``evidence``, ``note``
    What the error is taken against, the runs it rests on (tables and case
    ids), remarks.

:func:`choose_fidelity` picks, among the rows of a quantity whose ``error`` is
at most the accuracy asked, the cheapest: the fewest rings; at equal mesh the
loosest tolerance; then float32 before float64; then the smaller error. It raises
:class:`NoFidelityEvidence` (a ValueError) when no row qualifies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import pandas as pd

__all__ = ["QUANTITIES", "TABLE_COLUMNS", "FidelityChoice", "NoFidelityEvidence",
           "choose_fidelity", "load_fidelity_table", "validate_fidelity_table"]

#: quantities the table answers for
QUANTITIES = ("period", "amplitude", "regime", "threshold", "growth_rate")
#: columns of the fidelity table, in order
TABLE_COLUMNS = ("quantity", "n_rings", "eps_over_h", "tol", "precision", "error",
                 "conditions", "reference", "evidence", "note")
_PRECISIONS = ("float64", "float32")


class NoFidelityEvidence(ValueError):
    """No row of the fidelity table shows the quantity at the accuracy asked."""


@dataclass(frozen=True)
class FidelityChoice:
    """The model setting chosen for a quantity and accuracy, and why.

    Attributes
    ----------
    quantity : str
    accuracy : float
        The accuracy asked (the meaning of the table's ``error`` column for this quantity).
    n_rings : int
    eps_over_h : float
        Regularization over the mean edge length; ``epsilon = eps_over_h * mesh.spacing``.
    tol : float
        RKC tolerance.
    precision : {"float64", "float32"}
    error : float
        The accuracy the row was shown to reach (``<= accuracy``).
    conditions, reference, evidence, note : str
        As in the table.
    """

    quantity: str
    accuracy: float
    n_rings: int
    eps_over_h: float
    tol: float
    precision: str
    error: float
    conditions: str
    reference: str
    evidence: str
    note: str = ""

    def epsilon(self, mesh) -> float:
        """The regularization for ``mesh`` (units of a): ``eps_over_h * mesh.spacing``."""
        return float(self.eps_over_h * mesh.spacing)

    def as_attrs(self) -> dict:
        """The choice as flat ``fidelity_*`` attributes (HDF5 attrs, JSON, table columns)."""
        return {"fidelity": "auto", "fidelity_quantity": self.quantity,
                "fidelity_accuracy": float(self.accuracy), "fidelity_n_rings": int(self.n_rings),
                "fidelity_eps_over_h": float(self.eps_over_h), "fidelity_tol": float(self.tol),
                "fidelity_precision": self.precision, "fidelity_error": float(self.error),
                "fidelity_conditions": self.conditions, "fidelity_reference": self.reference,
                "fidelity_evidence": self.evidence}

    def record(self) -> str:
        """The choice in one string (a table cell): what was asked, what was shown, the evidence."""
        return (f"auto: {self.quantity} to {self.accuracy:g} -> n_rings {self.n_rings}, eps/h "
                f"{self.eps_over_h:g}, tol {self.tol:g}, {self.precision}; shown "
                f"{self.error:.3g} at {self.conditions}; evidence: {self.evidence}")

    def describe(self) -> str:
        """One line: quantity, accuracy asked, the setting and the error shown."""
        return (f"fidelity auto for {self.quantity} to {self.accuracy:g}: n_rings "
                f"{self.n_rings}, eps/h {self.eps_over_h:g}, tol {self.tol:g}, "
                f"{self.precision} (shown: {self.error:.3g} at {self.conditions})")


def _table_path() -> Path:
    return Path(str(resources.files("sheetlab") / "data" / "fidelity.csv"))


def validate_fidelity_table(df: pd.DataFrame) -> pd.DataFrame:
    """Check a fidelity table's columns and values; return it with clean dtypes.

    Raises
    ------
    ValueError
        A missing column, an unknown quantity or precision, or a row with evidence
        (finite ``error``) whose setting is incomplete or out of range.
    """
    missing = [c for c in TABLE_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"fidelity table lacks column(s) {', '.join(missing)}")
    df = df.loc[:, list(TABLE_COLUMNS)].copy()
    for c in ("n_rings", "eps_over_h", "tol", "error"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    for c in ("quantity", "precision", "conditions", "reference", "evidence", "note"):
        df[c] = df[c].fillna("").astype(str)
    bad = sorted(set(df.quantity) - set(QUANTITIES))
    if bad:
        raise ValueError(f"fidelity table: unknown quantity {', '.join(bad)}")
    for i, r in df[df.error.notna()].iterrows():
        ok = (r.error >= 0 and r.n_rings >= 2 and float(r.n_rings).is_integer()
              and r.eps_over_h > 0 and r.tol > 0 and r.precision in _PRECISIONS
              and r.evidence.strip())
        if not ok:
            raise ValueError(f"fidelity table row {i} ({r.quantity}): a row with an error "
                             "needs n_rings >= 2, eps_over_h > 0, tol > 0, a precision "
                             "and its evidence")
    return df.reset_index(drop=True)


@lru_cache(maxsize=1)
def _packaged_table() -> pd.DataFrame:
    return validate_fidelity_table(pd.read_csv(_table_path(), keep_default_na=False,
                                               na_values=[""]))


def load_fidelity_table(path=None) -> pd.DataFrame:
    """The fidelity table (the packaged one, or a CSV at ``path``), validated."""
    if path is None:
        return _packaged_table().copy()
    return validate_fidelity_table(pd.read_csv(path, keep_default_na=False, na_values=[""]))


def choose_fidelity(quantity: str, accuracy: float, *, table: pd.DataFrame | None = None,
                    eps_over_h: float | None = None) -> FidelityChoice:
    """The cheapest setting shown to give ``quantity`` to ``accuracy``.

    Parameters
    ----------
    quantity : str
        One of :data:`QUANTITIES`.
    accuracy : float
        For ``regime``: the fraction of E_V (>= 0) at which the label may differ
        from the next finer mesh's; otherwise the relative error (> 0) allowed.
    table : DataFrame, optional
        A fidelity table (default: the packaged one).
    eps_over_h : float, optional
        Only consider rows at this regularization (for a caller that cannot set
        epsilon, e.g. the sweep cases, which use the default 0.4).

    Raises
    ------
    NoFidelityEvidence
        No row of the quantity has evidence at that accuracy (the message names
        the best accuracy the table shows, if any).
    ValueError
        An unknown quantity or an accuracy out of range.
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r} (one of {', '.join(QUANTITIES)})")
    acc = float(accuracy)
    low = 0.0 if quantity == "regime" else math.ulp(0.0)
    if not (math.isfinite(acc) and acc >= low) or (quantity == "regime" and acc > 1):
        rng = "in [0, 1]" if quantity == "regime" else "> 0"
        raise ValueError(f"accuracy for {quantity} must be {rng}, got {accuracy!r}")
    df = load_fidelity_table() if table is None else validate_fidelity_table(table)
    rows = df[df.quantity == quantity]
    if eps_over_h is not None:
        rows = rows[(rows.eps_over_h - eps_over_h).abs() < 1e-9]
    known = rows[rows.error.notna()]
    if known.empty:
        where = "" if eps_over_h is None else f" at eps/h {eps_over_h:g}"
        raise NoFidelityEvidence(f"no evidence for {quantity}{where} in the fidelity table")
    fit = known[known.error <= acc * (1 + 1e-12)]
    if fit.empty:
        best = known.loc[known.error.idxmin()]
        raise NoFidelityEvidence(
            f"no evidence for {quantity} to {acc:g}: the best shown is {best.error:.3g} "
            f"(n_rings {int(best.n_rings)}, eps/h {best.eps_over_h:g}, {best.conditions})")
    order = fit.assign(_f32=(fit.precision != "float32"), _tol=-fit.tol)
    r = order.sort_values(["n_rings", "_tol", "_f32", "error"], kind="stable").iloc[0]
    return FidelityChoice(quantity=quantity, accuracy=acc, n_rings=int(r.n_rings),
                          eps_over_h=float(r.eps_over_h), tol=float(r.tol),
                          precision=str(r.precision), error=float(r.error),
                          conditions=r.conditions, reference=r.reference, evidence=r.evidence,
                          note=r.note)
