"""Mode-shape names from the azimuthal Fourier content (sim.modeshape), on synthetic shapes."""

from __future__ import annotations

import numpy as np
import pytest

from sim.mesh import disk_mesh, rectangle_mesh
from sim.modeshape import azimuthal_spectrum, classify_shape
from sim.rolling import sector_permutation

MESH = disk_mesh(10)
X, Y = MESH.points[:, 0], MESH.points[:, 1]
R, TH = np.hypot(X, Y), np.arctan2(Y, X)


def _along(angle):
    return X * np.cos(angle) + Y * np.sin(angle)


def test_spectrum_of_pure_harmonics():
    for m in range(6):
        e = azimuthal_spectrum(R ** 2 * np.cos(m * TH + 0.3), MESH)
        assert e[m] == pytest.approx(1.0, abs=1e-12)
    e = azimuthal_spectrum(R * np.cos(TH) + 2 * R * np.sin(3 * TH), MESH)
    assert e[1] == pytest.approx(0.2) and e[3] == pytest.approx(0.8)


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.0])
def test_synthetic_shapes_are_named(angle):
    u = _along(angle)
    cases = {
        "C": [u ** 2, R ** 2, np.cosh(2 * u)],                       # cylinder, cup
        "S": [u, u ** 3 - 0.5 * u, np.sin(np.pi * u)],               # antisymmetric lobes
        "M": [-np.cos(2 * np.pi * u), R ** 3 * np.cos(4 * (TH - angle))],  # two crests
    }
    for label, shapes in cases.items():
        for z in shapes:
            sc = classify_shape(z, MESH)
            assert sc.label == label, (label, sc)
            assert sc.odd_fraction == pytest.approx(1.0 if label == "S" else 0.0, abs=1e-9)
    assert classify_shape(np.cos(5 * TH) * R, MESH).label == "m5"


def test_name_ignores_sign_scale_phase_and_a_turn_of_the_disk():
    z = np.sin(np.pi * _along(0.4)) + 0.3j * _along(0.4) ** 3
    ref = classify_shape(z, MESH)
    perm = sector_permutation(MESH)
    for w in (-3 * z, z * np.exp(1j * 0.8), z[perm]):
        sc = classify_shape(w, MESH)
        assert sc.label == ref.label
        assert np.allclose(sc.spectrum, ref.spectrum, atol=1e-12)


def test_bad_input():
    with pytest.raises(ValueError):
        classify_shape(np.zeros(MESH.n_nodes), MESH)
    with pytest.raises(ValueError):
        azimuthal_spectrum(np.ones(5), MESH)
    m = rectangle_mesh()
    with pytest.raises(ValueError):
        azimuthal_spectrum(np.ones(m.n_nodes), m)
