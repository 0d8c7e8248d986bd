"""Floquet stability of the rolling disk (sim.rolling): base state, linearization, symmetry.

Small meshes (n_rings 3-4) keep these fast; the physics checked does not depend on
the resolution: the linearization against finite differences of the full model,
the T/8 map with relabelling against the full-period map, the neutral rigid
modes, and growth rates against direct nonlinear integrations.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.floquet import leading_multipliers
from sim.mesh import disk_mesh, rectangle_mesh
from sim.model import SheetModel
from sim.params import SheetParams, SimConfig
from sim.rolling import (
    SECTORS,
    rigid_modes,
    rolling_base_state,
    rolling_period_map,
    sector_permutation,
    z_jacobian,
    z_jacobian_fd,
)
from sim.run import MemoryWriter, run_simulation

CA = 0.01


@pytest.fixture(scope="module")
def base3():
    return rolling_base_state(SheetParams(ev=1.0, ca=CA), disk_mesh(3))


@pytest.fixture(scope="module")
def base4():
    return rolling_base_state(SheetParams(ev=1.0, ca=CA), disk_mesh(4))


@pytest.mark.parametrize("n_rings", [2, 3, 5])
def test_sector_permutation_is_a_mesh_automorphism_of_order_8(n_rings):
    mesh = disk_mesh(n_rings)
    perm = sector_permutation(mesh)
    a = -2 * np.pi / SECTORS
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    assert np.allclose(mesh.points[:, :2] @ rot.T, mesh.points[perm, :2], atol=1e-12)
    p = np.arange(mesh.n_nodes)
    for k in range(SECTORS):
        p = perm[p]
        assert np.array_equal(p, np.arange(mesh.n_nodes)) == (k == SECTORS - 1)
    with pytest.raises(ValueError):
        sector_permutation(rectangle_mesh())


def test_base_state_is_flat_rolls_at_the_rigid_rate_and_repeats_after_relabelling(base3):
    b = base3
    assert np.abs(b.states[:, :, 2]).max() == 0.0          # z -> -z symmetry
    # rigid disk: T = 4 pi; the slightly stretched disk turns a little slower
    assert 0 < b.period / (4 * np.pi) - 1 < 1e-3
    assert b.defect < 1e-8                                   # relative periodic orbit
    # the disk is stretched (prestress) but nearly inextensible at Ca = 0.01
    r = np.hypot(b.start[:, 0], b.start[:, 1])
    assert 1e-4 < np.abs(r[b.mesh.boundary_nodes] - 1).max() < 0.05


def test_analytic_jacobian_matches_finite_differences_of_the_full_model(base4):
    b = base4
    params = SheetParams(ev=30.0, ca=CA)
    x = b.state(b.t0 + 0.3 * b.tau)
    model = SheetModel(b.mesh, params, epsilon=b.epsilon)
    ja = z_jacobian(x, b.mesh, params, b.epsilon)
    errs = {}
    for delta in (1e-5, 1e-6):
        jf = z_jacobian_fd(x, model, delta)
        errs[delta] = np.abs(jf - ja).max() / np.abs(ja).max()
    assert errs[1e-6] < 1e-8
    # the one-sided difference is O(delta^2) (rhs_z is odd in z at a flat state)
    assert 70 < errs[1e-5] / errs[1e-6] < 130
    # and the prestress terms matter: without them the Jacobian is far off
    xr = b.mesh.points.copy()
    assert np.abs(z_jacobian(xr, b.mesh, params, b.epsilon) - ja).max() > 1e-2 * np.abs(ja).max()


def test_reduced_map_to_the_eighth_equals_the_full_period_map(base3):
    params = SheetParams(ev=30.0, ca=CA)
    full = rolling_base_state(params, disk_mesh(3), n_sectors=SECTORS)
    assert abs(full.tau - base3.tau) < 1e-9
    a1 = rolling_period_map(base3, params, n_steps=16).matrix()
    a8 = rolling_period_map(full, params, n_steps=16).matrix()
    a18 = np.linalg.matrix_power(a1, SECTORS)
    assert np.abs(a18 - a8).max() < 1e-5 * np.abs(a8).max()
    r1 = leading_multipliers(rolling_period_map(base3, params, n_steps=16), k=4)
    r8 = leading_multipliers(rolling_period_map(full, params, n_steps=16), k=4)
    assert np.allclose(r1.growth_rates, r8.growth_rates, rtol=1e-5)
    assert np.allclose(np.sort(np.abs(r1.multipliers ** SECTORS)),
                       np.sort(np.abs(r8.multipliers)), rtol=1e-5)


def test_rigid_body_modes_are_neutral(base4):
    params = SheetParams(ev=30.0, ca=CA)
    pm = rolling_period_map(base4, params, project=False)
    q = np.linalg.qr(rigid_modes(base4.start))[0]
    w = pm.apply(q, project=False)
    # translation in z: exactly invariant, multiplier 1
    one = q[:, 0]
    assert np.allclose(pm.apply(one, project=False), one, atol=1e-10)
    # the span {1, x, y} is invariant and its multipliers lie on the unit circle
    leak = np.linalg.norm(w - q @ (q.T @ w)) / np.linalg.norm(w)
    assert leak < 1e-4
    mu = np.linalg.eigvals(q.T @ w)
    assert np.allclose(np.abs(mu), 1.0, atol=1e-4)
    # projected out, they leave the other multipliers alone
    full = np.linalg.eigvals(pm.matrix(project=False))
    proj = np.linalg.eigvals(rolling_period_map(base4, params).matrix())
    top = np.sort(np.abs(proj))[::-1][:4]
    rest = np.sort(np.abs(full))[::-1]
    rest = rest[np.abs(rest - 1.0) > 1e-3][:4]
    assert np.allclose(top, rest, rtol=1e-5)


def test_growth_rate_converges_with_the_step_count(base3):
    params = SheetParams(ev=30.0, ca=CA)
    sig = [leading_multipliers(rolling_period_map(base3, params, n_steps=k), k=2)
           .growth_rates[0] for k in (4, 8, 16)]
    assert abs(sig[2] - sig[1]) < 0.35 * abs(sig[1] - sig[0])   # second order: ~1/4
    assert abs(sig[2] - sig[1]) < 0.01 * abs(sig[2])


def test_finite_difference_delta_does_not_change_sigma(base3):
    params = SheetParams(ev=30.0, ca=CA)
    sig = {}
    for jac, delta in (("analytic", None), ("fd", 1e-4), ("fd", 1e-7)):
        pm = rolling_period_map(base3, params, n_steps=8, jacobian=jac, delta=delta or 1e-6)
        sig[delta] = leading_multipliers(pm, k=2).growth_rates[0]
    assert abs(sig[1e-4] - sig[1e-7]) < 0.01 * abs(sig[None])
    assert abs(sig[1e-7] - sig[None]) < 1e-4 * abs(sig[None])


def test_below_threshold_every_mode_decays(base4):
    res = leading_multipliers(rolling_period_map(base4, SheetParams(ev=5.0, ca=CA)), k=12)
    assert res.growth_rates.max() < 0


def _direct_run(base, params, *, n_tau, t_fit, seed):
    """A random 1e-4 perturbation under the full nonlinear model, for ``n_tau`` T/8 windows.

    Returns the growth rate fitted to the amplitude (rms of z after removing the
    best-fit plane, i.e. the neutral rigid modes) for ``t - t0 >= t_fit``, and the
    final plane-free z field.
    """
    y0 = base.start.copy()
    y0[:, 2] += 1e-4 * np.random.default_rng(seed).uniform(-1, 1, len(y0))
    cfg = SimConfig(n_rings=base.mesh.shape["n_rings"], t_end=n_tau * base.tau, dt=1e-3,
                    integrator="rkc", tol=1e-7, save_every=base.tau / 4, epsilon=base.epsilon,
                    perturbation="flat")
    w = MemoryWriter()
    run_simulation(params, cfg, writer=w, mesh=base.mesh, y0=y0, t0=base.t0,
                   integrator_options={"atol": 1e-10})
    t, pts, _ = w.arrays()
    amp, resid = [], None
    for p in pts:
        a = np.column_stack([np.ones(len(p)), p[:, 0], p[:, 1]])
        c = np.linalg.lstsq(a, p[:, 2], rcond=None)[0]
        resid = p[:, 2] - a @ c
        amp.append(np.sqrt(np.mean(resid ** 2)))
    sel = t - base.t0 >= t_fit
    assert np.max(amp) < 1e-2  # still linear
    return np.polyfit(t[sel], np.log(amp)[sel], 1)[0], resid


@pytest.mark.slow
@pytest.mark.parametrize("ev", [12.0, 15.0])
def test_leading_mode_matches_a_direct_integration(base4, ev):
    """Growth rate within 10 %, and the grown shape is the leading mode's."""
    params = SheetParams(ev=ev, ca=CA)
    pm = rolling_period_map(base4, params)
    res = leading_multipliers(pm, k=6)
    sig = res.growth_rates[0]
    assert sig > 0
    # 40 windows = 5 periods: perm^40 is the identity, so the final field is in
    # the labelling of t0, where the modes live
    fit, z = _direct_run(base4, params, n_tau=40, t_fit=20.0, seed=1)
    assert abs(fit - sig) < 0.1 * sig
    v = res.vectors[:, 0]
    u, sv, _ = np.linalg.svd(pm._project(np.column_stack([v.real, v.imag])),
                             full_matrices=False)
    span = u[:, sv > 1e-6 * sv[0]]  # the real fields Re(v e^{i phi})
    z = pm._project(z)
    assert np.linalg.norm(span.T @ z) / np.linalg.norm(z) > 0.99


def test_a_mesh_without_the_eighth_symmetry_takes_the_full_period_map():
    from sim.mesh import spiral_disk_mesh

    mesh = spiral_disk_mesh(3)
    params = SheetParams(ev=30.0, ca=CA)
    with pytest.raises(ValueError, match="n_sectors = 8"):
        rolling_base_state(params, mesh)
    base = rolling_base_state(params, mesh, n_sectors=SECTORS)
    ring = rolling_base_state(params, disk_mesh(3))
    # the state repeats after the marker's full turn, with no relabelling
    assert np.array_equal(base.perm, np.arange(mesh.n_nodes))
    assert base.defect < 1e-6
    assert abs(base.tau - ring.tau) < 2e-3 * ring.tau        # both roll at ~ the rigid rate
    pm = rolling_period_map(base, params, project=False)
    one = np.ones(mesh.n_nodes) / np.sqrt(mesh.n_nodes)
    assert np.allclose(pm.apply(one, project=False), one, atol=1e-9)   # z-translation


def test_zz_kernel_matches_its_numpy_reference():
    from sim._rolling_kernels import zz_mobility_and_prestress
    from sim.rolling import _zz_mobility_and_prestress_reference

    rng = np.random.default_rng(4)
    n = 37
    xy = rng.uniform(-1, 1, (n, 2))
    f = rng.standard_normal((n, 2))
    eps = 0.07
    want = _zz_mobility_and_prestress_reference(xy, f, eps)
    mzz, g, rs = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    zz_mobility_and_prestress(xy[:, 0].copy(), xy[:, 1].copy(), f[:, 0].copy(), f[:, 1].copy(),
                              eps * eps, mzz, g, rs)
    for got, ref in zip((mzz, g, rs), want):
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-14 * np.abs(ref).max())
    assert np.allclose(mzz, mzz.T, rtol=1e-14)                 # the mobility is symmetric


def test_a_plate_poisson_ratio_keeps_the_neutral_modes_and_moves_the_rates(base3):
    params = SheetParams(ev=30.0, ca=CA)
    x = base3.start.copy()
    x[:, 2] = 0.0
    j = z_jacobian(x, base3.mesh, params, base3.epsilon, bending_poisson=0.5)
    assert np.abs(j @ np.ones(base3.mesh.n_nodes)).max() < 1e-9   # z-translation
    r0 = leading_multipliers(rolling_period_map(base3, params), k=4)
    r5 = leading_multipliers(rolling_period_map(base3, params, bending_poisson=0.5), k=4)
    assert not np.allclose(r0.growth_rates, r5.growth_rates, atol=1e-4)
    with pytest.raises(ValueError):
        rolling_period_map(base3, params, jacobian="fd", bending_poisson=0.5)
