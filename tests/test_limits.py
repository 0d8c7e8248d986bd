"""The run estimate (sim.estimate) against a real run, and the limits it enforces."""

from __future__ import annotations

import gc
import tracemalloc

import pytest

from sim.errors import ResourceLimitError
from sim.estimate import check_limits, disk_nodes, estimate_run
from sim.mesh import disk_mesh
from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, run_simulation


@pytest.mark.parametrize("n_rings", [2, 5, 12])
def test_node_count_formula_is_the_mesh(n_rings):
    assert disk_nodes(n_rings) == disk_mesh(n_rings).n_nodes


@pytest.mark.parametrize("integrator, t_end, dt, save_every",
                         [("euler", 0.1, 1e-4, 1e-4), ("heun", 0.0973, 7e-5, 1.4e-4)])
def test_fixed_step_estimate_matches_the_run(integrator, t_end, dt, save_every):
    """Steps, rhs evaluations and frames exactly; peak memory (tracemalloc) within 10 %.

    The runs keep 700-1000 frames in memory, as a long run does; the work arrays
    (WORK_BYTES_PER_NODE, 910-1730 bytes per node measured, varying with what
    the first calls allocate) are under a tenth of the total here.
    """
    p = SheetParams(ev=20.0, ca=0.01)
    c = SimConfig(n_rings=6, t_end=t_end, dt=dt, save_every=save_every, integrator=integrator)
    # warm: kernels loaded, lazy imports done, on the same mesh size
    run_simulation(p, SimConfig(n_rings=6, t_end=2 * dt, dt=dt, integrator=integrator),
                   writer=MemoryWriter())
    est = estimate_run(c, frames_in_memory=True)
    w = MemoryWriter()
    gc.collect()
    tracemalloc.start()
    try:
        r = run_simulation(p, c, writer=w)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert r.integrator["n_steps"] == est.n_steps
    assert r.integrator["n_rhs"] == est.n_rhs
    assert r.n_saves == est.n_frames
    print(f"{integrator}: estimated {est.memory_bytes} B, peak {peak} B, "
          f"{est.memory_bytes / peak - 1:+.1%}; {est.n_steps} steps")
    assert est.memory_bytes == pytest.approx(peak, rel=0.10), (est.memory_bytes, peak)


def test_limits_refuse_with_the_estimate():
    c = SimConfig(n_rings=200, t_end=50.0, dt=6e-5, integrator="euler")
    with pytest.raises(ResourceLimitError, match="160,801 nodes") as info:
        run_simulation(SheetParams(ev=20.0, ca=0.01), c)  # refused before the mesh is built
    assert info.value.estimate.n_steps == 100 * 8334  # 100 saves of ceil(0.5 / 6e-5) steps
    assert check_limits(info.value.estimate, limits={}) is info.value.estimate  # no limits
    with pytest.raises(ResourceLimitError, match="n frames"):
        check_limits(estimate_run(SimConfig(t_end=1e7, dt=1.0, save_every=1.0,
                                           integrator="rkc", tol=1e-3)))


def test_limits_checked_and_epsilon_resolved_once_per_run(monkeypatch, tmp_path):
    """simulate_to_file -> run_simulation: one resource check, one default epsilon."""
    import sim.estimate
    import sim.hydro
    import sim.model
    from sheetlab.runner import simulate_to_file
    from sheetlab.trajectory_file import read_trajectory

    checks, eps = [], []
    check, default = sim.estimate.check_limits, sim.hydro.default_epsilon
    monkeypatch.setattr(sim.estimate, "check_limits",
                        lambda *a, **k: checks.append(1) or check(*a, **k))
    counted = lambda mesh: eps.append(1) or default(mesh)
    monkeypatch.setattr(sim.hydro, "default_epsilon", counted)
    monkeypatch.setattr(sim.model, "default_epsilon", counted)
    config = SimConfig(n_rings=2, t_end=0.02, save_every=0.01)
    res = simulate_to_file(SheetParams(ev=5.0, ca=0.01), config, tmp_path / "r.h5",
                           progress=False)
    assert len(checks) == 1 and len(eps) == 1
    # the epsilon recorded in the file is the one the run used
    assert read_trajectory(tmp_path / "r.h5")["attrs"]["epsilon"] == res.epsilon == \
        default(disk_mesh(2))
    # a direct library call checks and resolves once too
    checks.clear(), eps.clear()
    run_simulation(SheetParams(ev=5.0, ca=0.01), config)
    assert len(checks) == 1 and len(eps) == 1
