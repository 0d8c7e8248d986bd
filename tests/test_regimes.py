"""Regimes: the classifier labels synthetic trajectories of each regime, the angular
structure tells S from C exactly, and a run is declared settled only when it is."""

from __future__ import annotations

import numpy as np
import pytest

from sheetlab.regimes import ODD_WIGGLE, AngularBasis, classify, settled
from sheetlab.sweep import ReducingWriter, SweepCase, _reduce, run_case
from sim.mesh import disk_mesh
from sim.observables import observables

MESH = disk_mesh(6)
REF = MESH.points
T_FLAP = 14.0


def _rot_z(p, phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]])


def _rot_x(p, alpha):
    c, s = np.cos(alpha), np.sin(alpha)
    return np.column_stack([p[:, 0], c * p[:, 1] - s * p[:, 2], s * p[:, 1] + c * p[:, 2]])


def _trajectory(shape, *, t_end=300.0, dt=0.5, tilt=lambda t: 0.0):
    """Reduced record of a synthetic run: the disk rolls (material frame turns at
    -1/2 per strain unit, as a rigid disk in the flow-gradient plane), takes the
    out-of-plane shape ``shape(t, x, y)`` in the lab frame and is tilted about x by
    ``tilt(t)``; the frames go through the same writer and reduction as a sweep."""
    w = ReducingWriter(REF)
    for t in np.arange(0.0, t_end + 1e-9, dt):
        p = _rot_z(REF, -t / 2)
        p[:, 2] = shape(t, p[:, 0], p[:, 1])
        p = _rot_x(p, tilt(t))
        w.save(t, p, observables(p, MESH))
    t, obs, odd, dw = w.arrays()
    rec = dict(status="complete")
    rec.update(_reduce(t, obs, odd, dw))
    return rec, (t, obs, odd, dw)


def _flap(t, x, y):
    return 0.2 * np.sin(2 * np.pi * t / T_FLAP) * y**2


NOISE = np.random.default_rng(5).uniform(-1, 1, len(REF))


def _irregular(t, x, y):
    # a C that flips at irregular times: intervals drawn at random, 4..25 strain units
    edges = np.cumsum(np.random.default_rng(1).uniform(4, 25, 200))
    k = np.searchsorted(edges, t)
    return 0.2 * (-1.0) ** k * (1 + 0.5 * np.sin(0.37 * k)) * y**2


CASES = {
    "flat/rolling": dict(shape=lambda t, x, y: 1e-4 * np.exp(-t / 30) * NOISE),
    "flapping": dict(shape=_flap),
    "wiggling": dict(shape=lambda t, x, y: 0.2 * np.sin(2 * np.pi * t / 20) * y**3),
    "reoriented": dict(shape=lambda t, x, y: 1e-3 * y**2,
                       tilt=lambda t: min(1.0, t / 100) * 1.5),
    "tilted": dict(shape=_flap, tilt=lambda t: 0.05 * min(1.0, t / 300)),
    "irregular": dict(shape=_irregular),
}


@pytest.mark.parametrize("regime", list(CASES))
def test_synthetic_trajectories_are_labelled(regime):
    rec, _ = _trajectory(**CASES[regime])
    assert classify(rec).regime == regime, classify(rec)


def test_flapping_record_measures_the_synthetic_period_and_curvature():
    rec, _ = _trajectory(shape=_flap)
    assert rec["period"] == pytest.approx(T_FLAP, rel=1e-3)
    # z = A y^2 has a_kappa_y = 2A at the centre: max 0.4
    assert rec["kappa_max"] == pytest.approx(0.4, rel=1e-2)
    assert rec["odd_fraction_late"] < 1e-10
    # the rigid disk's marker turns at 1/2 per strain unit: period 4 pi
    assert rec["marker_period"] == pytest.approx(4 * np.pi, rel=1e-2)


def test_a_blown_up_run_is_failed_with_its_reason():
    bad = SweepCase(ev=47.0, n_rings=3, t_end=2.0, integrator="euler", tol=None, dt=0.5,
                    save_every=0.5)
    rec = run_case(bad)
    assert rec["regime"] == "failed"
    assert rec["regime_reason"].startswith("blew-up: ") and rec["regime_reason"] == rec["status"]
    assert classify({"status": "error: RuntimeError: x", "period_ok": float("nan")}).regime \
        == "failed"


def test_nan_period_ok_is_not_periodic():
    rec, _ = _trajectory(shape=_irregular)
    rec["period_ok"] = float("nan")     # what an error row reads back as from a CSV
    assert classify(rec).regime == "irregular"


def test_odd_fraction_separates_c_from_s_and_ignores_rotation_and_tilt():
    b = AngularBasis(REF)
    x, y = REF[:, 0], REF[:, 1]
    for z, want in ((y**2, 0.0), (x * y, 0.0), (y**3, 1.0), (x**3 - 3 * x * y**2, 1.0)):
        p = REF.copy()
        p[:, 2] = 0.1 * z
        f = b.odd_fraction(p)
        assert f == pytest.approx(want, abs=1e-2)
        # a rigid in-plane rotation and a rigid tilt leave it unchanged
        q = _rot_x(_rot_z(p, 0.7), 0.3) + np.array([0.2, -0.1, 0.5])
        assert b.odd_fraction(q) == pytest.approx(f, abs=1e-9)
    # node-by-node noise spreads over all modes: far from an S
    p = REF.copy()
    p[:, 2] = 1e-3 * NOISE
    assert b.odd_fraction(p) < 0.3


def test_settled_only_when_the_regime_will_not_change():
    _, (t, obs, odd, dw) = _trajectory(shape=_flap)
    assert settled(t, obs, odd, dw, t_end=800.0) == "flapping"
    _, (t, obs, odd, dw) = _trajectory(shape=lambda t, x, y: 1e-4 * np.exp(-t / 30) * NOISE)
    assert settled(t, obs, odd, dw, t_end=800.0) == "flat/rolling"
    # a tilt growing from 1e-9 at 0.05 per strain unit would be visible before t = 800
    _, (t, obs, odd, dw) = _trajectory(shape=_flap, tilt=lambda t: 1e-9 * np.exp(0.05 * t))
    assert settled(t, obs, odd, dw, t_end=800.0) is None
    # ... and a growing amplitude is not settled either
    _, (t, obs, odd, dw) = _trajectory(shape=lambda t, x, y: _flap(t, x, y) * (1 + t / 300))
    assert settled(t, obs, odd, dw, t_end=800.0) is None
    # too early to tell
    _, (t, obs, odd, dw) = _trajectory(shape=_flap, t_end=150.0)
    assert settled(t, obs, odd, dw, t_end=800.0) is None


def test_early_stop_ends_a_settled_run_and_says_so(monkeypatch):
    """A real tiny run whose C shape decays at E_V 2 stops as soon as it is settled."""
    import sheetlab.regimes as regimes

    monkeypatch.setattr(regimes, "SETTLE_T_MIN", 40.0)
    monkeypatch.setattr(regimes, "SETTLE_WINDOW", 5.0)
    import sheetlab.sweep as sweep

    monkeypatch.setattr(sweep, "SETTLE_CHECK", 5.0)
    case = SweepCase(ev=1.0, n_rings=3, t_end=200.0, save_every=0.25, amplitude=1e-3,
                     early_stop=True)
    rec = run_case(case)
    assert rec["stop_reason"].startswith("settled (flat/rolling) at t = ")
    assert rec["t_reached"] < case.t_end
    assert rec["regime"] == "flat/rolling" and rec["status"] == "complete"
    assert rec["regime_reason"] == rec["stop_reason"]


def _trajectory_on(mesh, shape, *, t_end=300.0, dt=0.5, tilt=lambda t: 0.0):
    """:func:`_trajectory` on another mesh (the same lab-frame shape, its own nodes)."""
    ref = mesh.points
    w = ReducingWriter(ref)
    for t in np.arange(0.0, t_end + 1e-9, dt):
        p = _rot_z(ref, -t / 2)
        p[:, 2] = shape(t, p[:, 0], p[:, 1])
        p = _rot_x(p, tilt(t))
        w.save(t, p, observables(p, mesh))
    t, obs, odd, dw = w.arrays()
    rec = dict(status="complete")
    rec.update(_reduce(t, obs, odd, dw))
    return rec


def _noise_on(mesh):
    return np.random.default_rng(5).uniform(-1, 1, mesh.n_nodes)


@pytest.mark.parametrize("regime", list(CASES))
def test_the_same_motion_on_two_meshes_gets_the_same_label(regime):
    """The classifier's criteria are mesh-independent: one motion sampled on a coarse and a
    fine ring mesh (and the spiral triangulation) gets one label, the same period and the
    same odd share."""
    from sim.mesh import spiral_disk_mesh

    recs = []
    meshes = (disk_mesh(6), disk_mesh(9), spiral_disk_mesh(6))
    for mesh in meshes:
        kw = dict(CASES[regime])
        if regime == "flat/rolling":      # node noise: each mesh its own nodes
            noise = _noise_on(mesh)
            kw["shape"] = lambda t, x, y, noise=noise: 1e-4 * np.exp(-t / 30) * noise
        recs.append(_trajectory_on(mesh, dt=1.0, **kw))
    labels = [classify(r).regime for r in recs]
    assert labels == [regime] * 3, labels
    if regime == "flapping":
        periods = [r["period"] for r in recs]
        assert np.allclose(periods, T_FLAP, rtol=2e-3), periods
    if regime in ("flapping", "wiggling"):
        odd = [r["odd_fraction_late"] for r in recs]
        assert abs(odd[0] - odd[1]) < 0.02, odd     # the rings resolve the modes exactly
        # the spiral (radial bins, not rings) leaks between modes but stays far on the
        # same side of the wiggling threshold
        assert abs(odd[2] - ODD_WIGGLE) > 0.3 and (odd[2] > ODD_WIGGLE) == (odd[0] > ODD_WIGGLE)


def test_real_runs_on_two_meshes_get_the_same_label():
    """A stiff sheet's C start (E_V 1) decays to flat on n_rings 3 and 4 alike."""
    recs = [run_case(SweepCase(ev=1.0, perturbation="c-shape", amplitude=0.1, n_rings=n,
                               t_end=60.0, save_every=0.5)) for n in (3, 4)]
    assert [r["regime"] for r in recs] == ["flat/rolling"] * 2, [r["regime"] for r in recs]
