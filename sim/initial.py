"""Initial shapes of the sheet: flat, random out-of-plane noise, C-shape."""

from __future__ import annotations

import numpy as np

from .mesh import Mesh
from .params import PERTURBATIONS

__all__ = ["initial_shape"]


def initial_shape(mesh: Mesh, perturbation: str = "flat", amplitude: float = 0.0, *,
                  rng: np.random.Generator | int | None = None) -> np.ndarray:
    """Node positions of the perturbed reference sheet.

    Parameters
    ----------
    mesh : Mesh
        Flat reference mesh (z = 0).
    perturbation : {"flat", "random", "c-shape", "c-shape-x"}
        ``"random"``: every node moves out of plane by ``amplitude * U(-1, 1)``
        (the paper's random perturbation, magnitude ``1e-4``);
        ``"c-shape"``: ``z = amplitude * y**2`` (the paper's Δz0/a, with y the
        in-plane gradient direction; centre below the rim, so the centre
        curvature is ``+2 amplitude``); ``"c-shape-x"``: ``z = amplitude * x**2``
        (the same C bent along the reference x axis, a rectangle's length).
    amplitude : float
        Perturbation size in units of *a*.
    rng : numpy Generator or int seed
        Source of randomness for ``"random"`` (required there).

    Returns
    -------
    (N, 3) float64 array, a fresh copy.
    """
    if perturbation not in PERTURBATIONS:
        raise ValueError(f"unknown perturbation {perturbation!r}; choose from {PERTURBATIONS}")
    amplitude = float(amplitude)
    if not np.isfinite(amplitude) or amplitude < 0:
        raise ValueError(f"amplitude must be finite and >= 0, got {amplitude}")
    x = np.array(mesh.points, dtype=np.float64, copy=True)
    if perturbation == "random":
        if rng is None:
            raise ValueError("a random perturbation needs rng (a numpy Generator or a seed)")
        rng = np.random.default_rng(rng)
        x[:, 2] += amplitude * rng.uniform(-1.0, 1.0, size=x.shape[0])
    elif perturbation == "c-shape":
        x[:, 2] += amplitude * x[:, 1] ** 2
    elif perturbation == "c-shape-x":
        x[:, 2] += amplitude * x[:, 0] ** 2
    return x
