"""Shared fixtures: a tiny mesh, a seeded generator, and trajectories in the real file layout.

Trajectory files in the tests are written through :class:`sheetlab.trajectory_file.
TrajectoryWriter` (the layout the commands read), either from a short real run
(:func:`short_trajectory`) or from prescribed frames (:func:`write_trajectory`).
"""

from __future__ import annotations

import numpy as np
import pytest

from sheetlab.trajectory_file import TrajectoryWriter
from sim.mesh import disk_mesh
from sim.observables import observables as _observables
from sim.threads import apply_thread_settings

#: The imaging tests' synthetic scene: disk radius a (m) and image scale (µm per pixel).
IMAGING_A = 11.4e-3
IMAGING_UM_PER_PX = 100.0


def imaging_budget(kappa_per_m: float) -> float:
    """The imaging accuracy budget (1/m): 2 % of kappa or 0.01/a, whichever is larger."""
    return max(0.02 * abs(kappa_per_m), 0.01 / IMAGING_A)


def imaging_geometry():
    """The scene's geometry: 100 µm/px, laser sheet at 45 degrees."""
    from imaging.geometry import Geometry

    return Geometry.from_degrees(IMAGING_UM_PER_PX, 45.0)


def pytest_configure(config):
    """The test run is an entry point, like the command line: passive OpenMP waiting."""
    apply_thread_settings()


@pytest.fixture
def rng():
    """A fresh seeded generator per test (no module-level or global random state)."""
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def tiny_mesh():
    """``disk_mesh(3)``: 37 nodes, fast enough for any command test."""
    return disk_mesh(3)


def write_trajectory(path, mesh, t, points, *, overrides=None, attrs=None):
    """Write prescribed frames through :class:`TrajectoryWriter`.

    Parameters
    ----------
    path : path-like
    mesh : sim.mesh.Mesh
    t : (T,) array
        Strain of each frame.
    points : (T, N, 3) array
        Node positions of each frame (units of a).
    overrides : dict of name -> (T,) array, optional
        Observables to record instead of the ones measured by
        :func:`sim.observables.observables` (e.g. an exact ``kappa_y``).
    """
    w = TrajectoryWriter(path, mesh, {"ev": 47.0, "ca": 0.01, **(attrs or {})})
    for i, ti in enumerate(np.asarray(t, dtype=float)):
        obs = _observables(points[i], mesh)
        for k, v in (overrides or {}).items():
            obs[k] = float(v[i])
        w.save(float(ti), np.ascontiguousarray(points[i], dtype=np.float64), obs)
    w.close("complete")
    return path


@pytest.fixture(scope="session")
def short_trajectory(tmp_path_factory, tiny_mesh):
    """A short real run (C-shape start, RKC) written by ``simulate_to_file``; its path."""
    from sheetlab.runner import simulate_to_file
    from sim.params import SheetParams, SimConfig

    path = tmp_path_factory.mktemp("traj") / "short.h5"
    cfg = SimConfig(n_rings=3, t_end=1.0, dt=1e-3, integrator="rkc", tol=1e-2,
                    perturbation="c-shape", amplitude=0.1, save_every=0.25)
    simulate_to_file(SheetParams(ev=20.0, ca=0.01), cfg, path, mesh=tiny_mesh, progress=False)
    return path


def hdf5_edits():
    """``(drop, attr, replace)``: makers of edits of an open h5py file (damaged layouts)."""
    def drop(key):
        return lambda f: f.__delitem__(key)

    def attr(key, value, where="/"):
        return lambda f: f[where].attrs.__setitem__(key, value)

    def replace(key, data):
        def change(f):
            del f[key]
            f[key] = data
        return change

    return drop, attr, replace
