"""Naming out-of-plane mode shapes of the disk by their azimuthal Fourier content.

A field ``z`` on the ring mesh (:func:`sim.mesh.disk_mesh`: ring ``k`` holds
``8 k`` equally spaced nodes at radius ``k / n_rings``) is expanded on every
ring, ``c_{k,m} = mean_ring(z e^{-i m theta})``, and the azimuthal spectrum is
``E_m = sum_k k (|c_{k,m}|^2 + |c_{k,-m}|^2)`` (``m > 0``; ``E_0`` with one
term), normalised to sum 1 over ``m = 0 .. m_max``: the weight ``k`` is the
ring's share of the disk's area, and only rings with more than ``2 m_max``
nodes count (on the inner rings high ``m`` alias onto low ones). Complex fields
(Floquet modes) are handled as they are: the spectrum of ``Re(z e^{i phi})``
averaged over the phase ``phi``.

The disk's modes are stripe-like (a function of one in-plane direction). The
point inversion ``theta -> theta + pi`` splits them: odd fields contain odd
``m`` only, even fields even ``m`` only. The names follow the letter a cut
across the stripes draws:

- ``"C"``: even, dominant ``m`` 0 or 2 (a cup or a cylinder ``z ~ y^2``:
  one bend, rim up, centre down);
- ``"S"``: odd, dominant ``m`` 1 or 3 (antisymmetric lobes about a nodal line
  through the centre, a cut reads S);
- ``"M"``: even, dominant ``m = 4`` (two crests, a central dip: a cut reads M);
- ``"m<k>"`` otherwise (``k`` the dominant wavenumber: higher wrinkles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh

__all__ = ["real_shape", "ShapeClass", "azimuthal_spectrum", "classify_shape"]


def _rings(mesh: Mesh):
    if mesh.kind != "disk":
        raise ValueError("azimuthal spectra need a disk mesh")
    n = int(mesh.shape["n_rings"])
    start = 1
    for k in range(1, n + 1):
        idx = np.arange(start, start + 8 * k)
        theta = 2.0 * np.pi * np.arange(8 * k) / (8 * k)
        yield k, idx, theta
        start += 8 * k


def azimuthal_spectrum(z: np.ndarray, mesh: Mesh, m_max: int = 8) -> np.ndarray:
    """Normalised azimuthal energy ``E_m``, ``m = 0 .. m_max`` (module docstring).

    Parameters
    ----------
    z : (N,) real or complex
        Field on the mesh nodes (in the mesh's node order; the angles are the
        reference ones, so any rigid turn of the disk leaves the spectrum alone).
    mesh : Mesh
        A disk mesh.
    m_max : int
        Largest wavenumber kept (>= 1).

    Returns
    -------
    (m_max + 1,) float, summing to 1 (all zeros for a field that vanishes on
    every ring).
    """
    z = np.asarray(z)
    if mesh.kind != "disk":
        raise ValueError("azimuthal spectra need a disk mesh")
    if z.shape != (mesh.n_nodes,):
        raise ValueError(f"z must have shape ({mesh.n_nodes},), got {z.shape}")
    if int(m_max) != m_max or m_max < 1:
        raise ValueError(f"m_max must be an integer >= 1, got {m_max!r}")
    e = np.zeros(int(m_max) + 1)
    m_eff = min(int(m_max), 4 * int(mesh.shape["n_rings"]) - 1)
    for k, idx, theta in _rings(mesh):
        if 8 * k <= 2 * m_eff:  # too few nodes to tell m_eff from its aliases
            continue
        zk = z[idx]
        for m in range(m_eff + 1):
            terms = (m,) if m == 0 else (m, -m)
            e[m] += k * sum(abs(np.mean(zk * np.exp(-1j * s * theta))) ** 2 for s in terms)
    total = e.sum()
    return e / total if total > 0 else e


@dataclass(frozen=True)
class ShapeClass:
    """A mode's name and the numbers behind it.

    Attributes
    ----------
    label : str
        ``"C"``, ``"S"``, ``"M"`` or ``"m<k>"``.
    m_dominant : int
        Wavenumber with the largest ``E_m``.
    odd_fraction : float
        Share of the energy in odd ``m`` (1 for S-type, 0 for C/M-type).
    spectrum : tuple of float
        ``E_0 .. E_m_max``.
    """

    label: str
    m_dominant: int
    odd_fraction: float
    spectrum: tuple


def classify_shape(z: np.ndarray, mesh: Mesh, m_max: int = 8) -> ShapeClass:
    """Name an out-of-plane shape by its azimuthal content (module docstring)."""
    e = azimuthal_spectrum(z, mesh, m_max)
    if not e.sum() > 0:
        raise ValueError("cannot classify a field that vanishes on every ring")
    m = int(np.argmax(e))
    odd = float(e[1::2].sum())
    if m in (0, 2):
        label = "C"
    elif m in (1, 3):
        label = "S"
    elif m == 4:
        label = "M"
    else:
        label = f"m{m}"
    return ShapeClass(label=label, m_dominant=m, odd_fraction=odd,
                      spectrum=tuple(float(v) for v in e))


def real_shape(v: np.ndarray) -> np.ndarray:
    """The real field ``Re(v e^{i phi})`` of largest norm, scaled to max |z| = 1."""
    v = np.asarray(v, dtype=complex)
    # |Re(v e^{i phi})|^2 = (|v|^2 + Re(e^{2 i phi} v.v)) / 2: largest at phi = -arg(v.v)/2
    phi = -0.5 * np.angle(np.sum(v * v))
    z = (v * np.exp(1j * phi)).real
    return z / np.abs(z).max()
