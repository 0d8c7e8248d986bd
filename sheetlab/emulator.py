"""Interpolation of features across a simulation library, with its error from leave-one-out.

:class:`Emulator` interpolates each feature over the library's points in
``(log E_V, log Ca)`` (or ``log E_V`` alone when the library has one Ca) by a
thin-plate radial-basis function with a linear polynomial
(:class:`scipy.interpolate.RBFInterpolator`; a feature linear in the logs is
reproduced exactly). Its own error comes from the data, not assumed: each point is
left out in turn and predicted from the others (:attr:`Emulator.loo`); the
emulator's one-sigma error at any point, :meth:`Emulator.error`, is a linear
RBF interpolation of those absolute residuals (at least :data:`ERROR_FLOOR`
of the feature's spread). Leaving a point out doubles the local spacing, so
this overstates the error of the full interpolant: the likelihood's emulator
term is conservative.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Emulator", "ERROR_FLOOR"]

#: Smallest emulator error, as a fraction of the feature's spread over the library.
ERROR_FLOOR = 1e-3


def _rbf(x, y, kernel="thin_plate_spline", degree=1, smoothing=0.0):
    from scipy.interpolate import RBFInterpolator

    return RBFInterpolator(x, y, kernel=kernel, degree=degree, smoothing=smoothing)


@dataclass(frozen=True)
class Emulator:
    """Features over (E_V, Ca) from library points.

    Parameters
    ----------
    ev, ca : (n,) array_like
        The library points (all > 0).
    values : (n, F) array_like
        Feature values at the points.
    names : sequence of str
        The F feature names.

    Attributes
    ----------
    loo : (n, F) ndarray
        Leave-one-out residuals, prediction minus value (NaN where too few points remain).
    """

    ev: np.ndarray
    ca: np.ndarray
    values: np.ndarray
    names: tuple
    loo: np.ndarray = field(init=False, repr=False)
    _one_ca: bool = field(init=False, repr=False)

    def __post_init__(self):
        ev = np.asarray(self.ev, dtype=float).ravel()
        ca = np.asarray(self.ca, dtype=float).ravel()
        v = np.asarray(self.values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        if not (ev.size == ca.size == v.shape[0]) or v.shape[1] != len(self.names):
            raise ValueError("ev, ca and values must describe the same points and features")
        if ev.size < 3 or np.any(ev <= 0) or np.any(ca <= 0) or not np.isfinite(v).all():
            raise ValueError("the emulator needs >= 3 points with positive E_V, Ca and "
                             "finite features")
        object.__setattr__(self, "ev", ev)
        object.__setattr__(self, "ca", ca)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "_one_ca", bool(np.ptp(np.log(ca)) < 1e-12))
        x = self._coords(ev, ca)
        if np.unique(x, axis=0).shape[0] != x.shape[0]:
            raise ValueError("the emulator's points must be distinct")
        object.__setattr__(self, "_fit", _rbf(x, v))
        loo = np.full_like(v, np.nan)
        need = 3 if self._one_ca else 4
        for i in range(ev.size):
            keep = np.arange(ev.size) != i
            if keep.sum() >= need:
                try:
                    loo[i] = _rbf(x[keep], v[keep])(x[i:i + 1])[0] - v[i]
                except (np.linalg.LinAlgError, ValueError):
                    pass
        object.__setattr__(self, "loo", loo)
        spread = np.ptp(v, axis=0)
        floor = np.maximum(ERROR_FLOOR * spread, 1e-12)
        absres = np.where(np.isfinite(loo), np.abs(loo), np.nan)
        fill = np.nanmax(np.where(np.isfinite(absres), absres, 0.0), axis=0)
        absres = np.where(np.isfinite(absres), absres, fill)
        object.__setattr__(self, "_err", _rbf(x, absres, kernel="linear", degree=0))
        object.__setattr__(self, "_floor", floor)

    def _coords(self, ev, ca) -> np.ndarray:
        u = np.log(np.asarray(ev, dtype=float)).ravel()
        if self._one_ca:
            return u[:, None]
        return np.column_stack([u, np.log(np.asarray(ca, dtype=float)).ravel()])

    def predict(self, ev, ca) -> np.ndarray:
        """Features at the points ``(ev, ca)`` (broadcast to 1-D): (m, F)."""
        ev, ca = np.broadcast_arrays(np.asarray(ev, float), np.asarray(ca, float))
        return self._fit(self._coords(ev.ravel(), ca.ravel()))

    def error(self, ev, ca) -> np.ndarray:
        """One-sigma emulator error at ``(ev, ca)`` from the leave-one-out residuals: (m, F)."""
        ev, ca = np.broadcast_arrays(np.asarray(ev, float), np.asarray(ca, float))
        e = self._err(self._coords(ev.ravel(), ca.ravel()))
        return np.maximum(e, self._floor)

    def loo_table(self):
        """Leave-one-out residuals as a DataFrame: ``ev, ca`` then one column per feature."""
        import pandas as pd

        df = pd.DataFrame(self.loo, columns=list(self.names))
        df.insert(0, "ca", self.ca)
        df.insert(0, "ev", self.ev)
        return df
