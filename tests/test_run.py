"""The run loop: blow-up guards and the step they advise, restarts from a state."""

import numpy as np
import pytest

from sim.initial import initial_shape
from sim.mesh import disk_mesh
from sim.model import SheetModel
from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, SimulationBlowup, run_simulation
from sim.stability import spectral_radius

PARAMS = SheetParams(ev=47.0, ca=0.01)


@pytest.mark.parametrize("factor", [1.5, 4.0, 20.0])
def test_blowup_advises_a_step_near_the_linear_stability_limit(factor):
    """Forward Euler above 2/rho blows up; the advice is within [0.5, 1] x 2/rho0."""
    mesh = disk_mesh(4)
    y0 = initial_shape(mesh, "c-shape", 0.1)
    rho0 = spectral_radius(SheetModel(mesh, PARAMS).rhs, 0.0, y0)
    limit = 2.0 / rho0
    cfg = SimConfig(n_rings=4, t_end=3.0, dt=factor * limit, integrator="euler",
                    perturbation="c-shape",
                    amplitude=0.1, save_every=0.02)
    with pytest.raises(SimulationBlowup) as info:
        run_simulation(PARAMS, cfg, mesh=mesh)
    assert 0.5 * limit <= info.value.safe_dt <= limit
    # the library says what is stable, in its own words (the CLI adds the flag)
    assert "dt <=" in str(info.value) and "--" not in str(info.value)


def test_restart_from_a_saved_state_continues_the_same_trajectory():
    """Two runs of 0.2 joined at a save equal one run of 0.4 (fixed-step Euler)."""
    cfg = SimConfig(n_rings=3, t_end=0.4, dt=1e-3, integrator="euler", perturbation="c-shape",
                    amplitude=0.1,
                    save_every=0.2)
    whole = MemoryWriter()
    run_simulation(PARAMS, cfg, writer=whole)
    half = SimConfig(**{**cfg.as_dict(), "t_end": 0.2})
    first, second = MemoryWriter(), MemoryWriter()
    r = run_simulation(PARAMS, half, writer=first)
    run_simulation(PARAMS, half, writer=second, y0=r.points, t0=r.t_end)
    np.testing.assert_allclose(second.t, whole.t[1:], atol=1e-12)
    np.testing.assert_allclose(second.points[-1], whole.points[-1], rtol=0, atol=1e-12)


def test_float32_stokeslets_give_the_same_trajectory():
    """The float32 lever changes each evaluation by ~1e-7: far below the step error."""
    base = dict(n_rings=6, t_end=5.0, dt=1e-3, integrator="rkc", tol=1e-4,
                perturbation="c-shape", amplitude=0.1, save_every=0.5)
    runs = {}
    for p in ("float64", "float32"):
        w = MemoryWriter()
        run_simulation(PARAMS, SimConfig(**base, precision=p), writer=w)
        runs[p] = w.arrays()
    for k in ("delta_z", "kappa_y"):
        a, b = runs["float64"][2][k], runs["float32"][2][k]
        assert np.abs(a - b).max() < 1e-5 * np.ptp(a)


def test_a_new_force_is_a_new_object_moving_the_sheet_through_the_stokeslets(tiny_mesh):
    """A uniform force F per node on a flat disk: the velocity it adds is M F, exactly."""
    from sim.hydro import mobility_matrix
    from sim.model import SheetModel

    class Uniform:
        def __init__(self, f):
            self.f = np.asarray(f, dtype=float)

        def add_forces(self, t, y, out):
            out += self.f

    y = tiny_mesh.points.copy()  # flat, unstressed: the elastic forces vanish
    base = SheetModel(tiny_mesh, PARAMS)
    pushed = SheetModel(tiny_mesh, PARAMS, forces=[Uniform((0.0, 0.0, 1.0))])
    du = pushed.velocity(y) - base.velocity(y)
    m = mobility_matrix(y, base.epsilon)
    expect = (m @ np.tile([0.0, 0.0, 1.0], tiny_mesh.n_nodes)).reshape(-1, 3)
    np.testing.assert_allclose(du, expect, rtol=1e-10, atol=1e-13)
    # a new velocity part adds as it is: a uniform drift moves every node alike
    drift = type("Drift", (), {"add_velocity": lambda self, t, y, out: out.__iadd__(0.25)})()
    moved = SheetModel(tiny_mesh, PARAMS, parts=[drift])
    np.testing.assert_allclose(moved.velocity(y) - base.velocity(y), 0.25, rtol=0, atol=1e-15)


def test_the_default_tolerance_comes_with_damping_2_an_explicit_one_with_10():
    """The default pair (tol 7.5e-5, damping 2) and the stored results' damping 10."""
    from sim.params import DEFAULT_DAMPING, DEFAULT_TOL, EXPLICIT_TOL_DAMPING

    assert SimConfig().damping == DEFAULT_DAMPING == 2.0
    assert SimConfig().tol == DEFAULT_TOL["rkc"]
    assert SimConfig(tol=1e-3).damping == EXPLICIT_TOL_DAMPING == 10.0
    assert SimConfig(tol=1e-3, damping=0.5).damping == 0.5
    assert SimConfig(integrator="euler").damping is None
    with pytest.raises(ValueError, match="damping applies to the rkc integrator only"):
        SimConfig(integrator="heun", damping=2.0)
    with pytest.raises(ValueError, match="damping"):
        SimConfig(damping=0.0)
    with pytest.raises(ValueError, match="damping"):
        SimConfig(damping=float("nan"))


def test_run_passes_the_damping_to_rkc():
    """The configured damping reaches the integrator: a different stability polynomial,
    so a different (equally accurate) trajectory; the option given directly wins."""
    params = SheetParams(ev=47.0, ca=0.01)
    base = dict(n_rings=4, t_end=2.0, perturbation="c-shape", amplitude=0.1, tol=1e-4)
    r2 = run_simulation(params, SimConfig(damping=2.0, **base))
    r10 = run_simulation(params, SimConfig(damping=10.0, **base))
    assert r2.integrator["damping"] == 2.0 and r10.integrator["damping"] == 10.0
    # weaker damping: a longer stability interval per stage, so fewer stages per step
    assert r2.integrator["stages_mean"] < r10.integrator["stages_mean"]
    assert 0 < np.abs(r2.points - r10.points).max() < 50 * 1e-4
    forced = run_simulation(params, SimConfig(damping=2.0, **base),
                            integrator_options={"damping": 10.0})
    assert forced.integrator["damping"] == 10.0
    np.testing.assert_array_equal(forced.points, r10.points)
