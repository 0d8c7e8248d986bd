"""Regularized Stokeslets: kernels against NumPy references, the mobility matrix,
exact Stokes drag on a rigid flat disk, and the far field against the Oseen tensor."""

from __future__ import annotations

import numpy as np
import pytest

from sim import _hydro_kernels as hk
from sim._reference import _mobility_matrix_reference, _stokeslet_velocity_reference
from sim.hydro import (
    DISK_DRAG_BROADSIDE,
    DISK_DRAG_EDGEWISE,
    EPSILON_OVER_H,
    StokesletEvaluator,
    default_epsilon,
    mobility_matrix,
    stokeslet_velocity,
    stokeslet_velocity_at,
)
from sim.mesh import disk_mesh
from sim.validation import drag_error_table, rigid_disk_drag, rigid_disk_forces

F32_EPS = float(np.finfo(np.float32).eps)


def _cloud(rng, n, scale=1.0):
    return scale * rng.standard_normal((n, 3)), rng.standard_normal((n, 3))


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# ----------------------------------------------------------------------------- kernels

@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("n", [1, 7, 157])
def test_float64_kernels_match_reference(n, parallel):
    rng = np.random.default_rng(10 + n)
    p, f = _cloud(rng, n)
    eps = 0.07
    ref = _stokeslet_velocity_reference(p, p, f, eps)
    u = stokeslet_velocity(p, f, eps, parallel=parallel)
    np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("symmetric", [False, True])
@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("n", [2, 157, 625])
def test_symmetric_and_one_sided_kernels_match_reference(n, parallel, symmetric):
    """Both float64 paths (each pair once for both nodes, or one-sided) to round-off."""
    rng = np.random.default_rng(20 + n)
    p, f = _cloud(rng, n)
    eps = 0.05
    ref = _stokeslet_velocity_reference(p, p, f, eps)
    u = stokeslet_velocity(p, f, eps, parallel=parallel, symmetric=symmetric)
    assert _rel(u, ref) < 1e-13
    np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("n_chunks", [1, 2, 3, 5])
def test_symmetric_parallel_chunks_cover_every_pair_once(n_chunks):
    """Any chunk count (threads) gives the same sum; the split balances the pair counts."""
    rng = np.random.default_rng(7)
    n = 301
    p, f = _cloud(rng, n)
    eps = 0.05
    ref = _stokeslet_velocity_reference(p, p, f, eps)
    soa = [np.ascontiguousarray(a) for a in (*p.T, *f.T)]
    out = np.empty((n, 3))
    hk.stokeslet_sym_parallel(*soa, eps * eps, np.empty((n_chunks, 3, n)), out)
    assert _rel(out, ref) < 1e-13
    b = hk.sym_row_split(n, n_chunks)
    assert b[0] == 0 and b[-1] == n and np.all(np.diff(b) >= 0)
    pairs = [sum(n - 1 - i for i in range(b[c], b[c + 1])) for c in range(n_chunks)]
    assert sum(pairs) == n * (n - 1) // 2
    assert max(pairs) - min(pairs) <= n  # balanced to within one row


@pytest.mark.parametrize("n", [157, hk.F32_BLOCK * 2 + 37])
def test_symmetric_float32_kernel_matches_reference(n):
    """Pair-symmetric float32 terms with float64 sums: a few float32 ulps, as one-sided."""
    rng = np.random.default_rng(n + 1)
    p, f = _cloud(rng, n)
    eps = 0.1
    r32 = [a.astype(np.float32).astype(np.float64) for a in (p, f)]
    ref_rounded = _stokeslet_velocity_reference(r32[0], r32[0], r32[1], eps)
    ref = _stokeslet_velocity_reference(p, p, f, eps)
    u = stokeslet_velocity(p, f, eps, precision="float32", parallel=False, symmetric=True)
    assert _rel(u, ref_rounded) < 20 * F32_EPS
    assert _rel(u, ref) < 50 * F32_EPS
    assert _rel(u, ref) > 1e-3 * F32_EPS  # really float32 arithmetic
    ev = StokesletEvaluator(n, eps, precision="float32", parallel=False)
    out = np.empty((n, 3))
    assert _rel(ev(p, f, out), u) < 1e-15


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("n", [5, 301, hk.F32_BLOCK * 2 + 37])
def test_symmetric_serial_and_parallel_are_bit_identical(n, precision):
    """Fixed chunks: the thread count never changes the rounding (so never a trajectory)."""
    rng = np.random.default_rng(30 + n)
    p, f = _cloud(rng, n)
    eps = 0.05
    a = stokeslet_velocity(p, f, eps, precision=precision, parallel=False)
    b = stokeslet_velocity(p, f, eps, precision=precision, parallel=True)
    assert np.array_equal(a, b)
    ev = StokesletEvaluator(n, eps, precision=precision, parallel="timed")
    out = np.empty((n, 3))
    for _ in range(170):                # through the timing blocks and past them
        assert np.array_equal(ev(p, f, out), a)
    assert sum(ev.choices.values()) == 170 and ev.choices["serial"] >= 80


@pytest.mark.parametrize("n", [301, hk.F32_BLOCK * 2 + 37])
def test_symmetric_float32_parallel_matches_reference(n):
    """The chunked float32 tiles keep every float32 partial sum short: a few ulps."""
    rng = np.random.default_rng(n + 2)
    p, f = _cloud(rng, n)
    eps = 0.1
    r32 = [a.astype(np.float32).astype(np.float64) for a in (p, f)]
    ref_rounded = _stokeslet_velocity_reference(r32[0], r32[0], r32[1], eps)
    u = stokeslet_velocity(p, f, eps, precision="float32", parallel=True, symmetric=True)
    assert _rel(u, ref_rounded) < 20 * F32_EPS
    assert _rel(u, ref_rounded) > 1e-3 * F32_EPS


@pytest.mark.parametrize("n", [1, 2, 4200])
def test_symmetric_float32_chunks_of_several_tiles(n):
    """N = 4200: chunks of more than one 512-row block (the last one 1485 rows) and tiles
    off multiples of 512; N = 1, 2: empty chunks. Against the float64 pair-symmetric sum
    of the same float32-rounded inputs (itself tested against the NumPy reference)."""
    rng = np.random.default_rng(n)
    p, f = _cloud(rng, n)
    eps = 0.05
    r32 = [a.astype(np.float32).astype(np.float64) for a in (p, f)]
    ref = stokeslet_velocity(*r32, eps, parallel=False)
    for parallel in (False, True):
        u = stokeslet_velocity(p, f, eps, precision="float32", parallel=parallel)
        assert _rel(u, ref) < 20 * F32_EPS
        np.testing.assert_allclose(u, ref, rtol=0, atol=50 * F32_EPS * np.abs(ref).max())


class _FakeClock:
    """A clock that advances only when a call 'costs' time (deterministic timing)."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_timed_choice_keeps_the_faster_and_times_again():
    """Blocks alternate (first call of each untimed), the faster wins, a clearly slower
    parallel block ends the probe, confirmed choices wait twice as long."""
    from sim.hydro import _TimedChoice

    clock = _FakeClock()
    slow = {True: 0.003, False: 0.0}    # parallel slower first, then serial slower
    calls = []

    def fn(par):
        calls.append(par)
        clock.now += 0.001 + slow[par]

    ch = _TimedChoice(block=2, rounds=2, period=10, max_period=40, clock=clock)
    for _ in range(14):                 # probe stopped after one parallel block + 10 serial
        ch.run(fn)
    assert calls[:4] == [False, False, True, True] and calls[4:] == [False] * 10
    assert not ch.parallel
    slow.update({True: 0.0, False: 0.003})
    for _ in range(18):                 # a whole probe (8 calls), then 10 parallel
        ch.run(fn)
    assert calls[14:22] == [False, False, True, True] * 2 and all(calls[22:32])
    assert ch.parallel and ch._wait == 10  # a changed choice waits the base period
    for _ in range(8 + 10 + 8):
        ch.run(fn)
    assert ch._wait == 20                   # confirmed: twice the wait
    assert ch.choices == {"serial": calls.count(False), "parallel": calls.count(True)}


def test_timed_choice_ignores_the_first_calls_cost():
    """The first call of each kind loads compiled code (here 50 ms); it must not decide."""
    from sim.hydro import _TimedChoice

    clock = _FakeClock()
    seen = set()

    def fn(par):
        clock.now += 0.002 if par else 0.001
        if par not in seen:
            seen.add(par)
            clock.now += 0.05

    ch = _TimedChoice(block=5, rounds=2, period=100, clock=clock)
    for _ in range(20):
        ch.run(fn)
    assert ch._chosen and not ch.parallel


def test_busy_cores_mean_serial_without_a_probe():
    """Other work on the cores (an injected load reading): parallel is never tried, even
    where it would time faster; idle again, the next look probes and takes parallel."""
    from sim.hydro import _TimedChoice

    clock = _FakeClock()
    busy = {"others": 1.0}
    calls = []

    def fn(par):
        calls.append(par)
        clock.now += 0.001 if par else 0.002     # parallel would be faster

    ch = _TimedChoice(block=4, rounds=1, period=20, clock=clock, n_threads=2, cores=2,
                      load=lambda: busy["others"])
    for _ in range(100):
        ch.run(fn)
    assert not any(calls) and ch.skipped >= 4 and ch.choices["parallel"] == 0
    busy["others"] = 0.1
    for _ in range(40):
        ch.run(fn)
    assert ch.parallel and any(calls[100:])


def test_no_reading_yet_means_serial_and_other_work_ends_parallel():
    from sim.hydro import _TimedChoice

    clock = _FakeClock()
    reading = {"v": None}
    calls = []

    def fn(par):
        calls.append(par)
        clock.now += 0.001 if par else 0.002

    ch = _TimedChoice(block=4, rounds=1, period=1000, recheck=8, clock=clock, n_threads=2,
                      cores=2, load=lambda: reading["v"])
    for _ in range(10):                      # the load not known yet: serial, no probe
        ch.run(fn)
    assert calls == [False] * 10 and ch._k == 0
    reading["v"] = 0.0
    for _ in range(30):                      # idle: probe, parallel chosen
        ch.run(fn)
    assert ch.parallel
    reading["v"] = 2.0                       # two busy processes start
    for _ in range(10):                      # seen within ``recheck`` calls
        ch.run(fn)
    assert not ch.parallel and calls[-1] is False


@pytest.mark.parametrize("threads, others, cores, room", [
    (2, None, 2, True), (2, 0.0, 2, True), (2, 0.4, 2, True), (2, 0.6, 2, False),
    (2, 1.0, 2, False), (2, 2.0, 2, False), (4, 1.0, 8, True), (8, 1.0, 8, False)])
def test_room_for_threads_beside_other_work(threads, others, cores, room):
    from sim.threads import room_for

    assert room_for(threads, others, cores) is room


def test_cpu_load_counts_other_work_on_this_process_cores(tmp_path):
    """A fake /proc/stat: 150 ticks busy on one of this process' cores and 900 on a core
    it may not use, over a 1 s window: 1.5 cores of other work (less this process' own
    CPU time in the window, a few ms here)."""
    import os
    import time as _t

    from sim.threads import CpuLoad

    stat = tmp_path / "stat"
    cpus = sorted(os.sched_getaffinity(0))
    tick = os.sysconf("SC_CLK_TCK")

    def write(busy):
        lines = ["cpu  0 0 0 0 0 0 0 0 0 0"]
        lines += [f"cpu{c} {busy if i == 0 else 0} 0 0 1000 0 0 0 0 0 0"
                  for i, c in enumerate(cpus)]
        lines.append(f"cpu{max(cpus) + 1} {6 * busy} 0 0 1000 0 0 0 0 0 0")  # not ours
        stat.write_text("\n".join(lines) + "\n")

    write(0)
    load = CpuLoad(min_window=0.0, stat_path=str(stat))
    t0, _, own0 = load._last
    load._last = (_t.monotonic() - 1.0, 0.0, own0)   # the window began 1 s ago at 0 ticks
    write(int(1.5 * tick))
    others, dt = load.reading()
    assert abs(dt - 1.0) < 0.05
    assert 1.5 / dt - 0.05 < others <= 1.5 / dt + 1e-9
    assert CpuLoad(stat_path=str(tmp_path / "missing"))() is None


def test_evaluator_parallel_argument():
    assert StokesletEvaluator(10, 0.1).parallel is False       # below PARALLEL_MIN_PAIRS
    with pytest.raises(ValueError, match="parallel"):
        StokesletEvaluator(10, 0.1, parallel="fast")


def test_evaluator_symmetric_matches_one_sided():
    rng = np.random.default_rng(8)
    p, f = _cloud(rng, 200)
    a, b = np.empty((200, 3)), np.empty((200, 3))
    StokesletEvaluator(200, 0.1, symmetric=True)(p, f, a)
    StokesletEvaluator(200, 0.1, symmetric=False)(p, f, b)
    assert _rel(a, b) < 1e-14


@pytest.mark.parametrize("parallel", [False, True])
def test_target_source_form_matches_reference(parallel):
    rng = np.random.default_rng(3)
    src, f = _cloud(rng, 93)
    tgt = rng.uniform(-2, 2, (41, 3))
    tgt[:5] = src[:5]                  # coincident target and source: finite, included
    ref = _stokeslet_velocity_reference(tgt, src, f, 0.2)
    u = stokeslet_velocity_at(tgt, src, f, 0.2, parallel=parallel)
    np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
    # the node form is the target form with targets = sources
    np.testing.assert_allclose(stokeslet_velocity_at(src, src, f, 0.2),
                               stokeslet_velocity(src, f, 0.2, symmetric=False), rtol=1e-13,
                               atol=0)
    assert _rel(stokeslet_velocity_at(src, src, f, 0.2), stokeslet_velocity(src, f, 0.2)) < 1e-14


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("n_src", [157, hk.F32_BLOCK * 2 + 37])
def test_float32_kernels_match_reference(n_src, parallel):
    """Float32 arithmetic on float32-rounded inputs: error a few float32 ulps.

    The reference is evaluated in float64 on the same rounded inputs, so the
    difference is the kernel's own arithmetic (pair terms and block sums); the
    total error against float64 inputs adds the input rounding.
    """
    rng = np.random.default_rng(n_src)
    src, f = _cloud(rng, n_src)
    tgt = rng.uniform(-2, 2, (33, 3))
    eps = 0.1
    r32 = [a.astype(np.float32).astype(np.float64) for a in (tgt, src, f)]
    ref_rounded = _stokeslet_velocity_reference(*r32, eps)
    ref = _stokeslet_velocity_reference(tgt, src, f, eps)
    u = stokeslet_velocity_at(tgt, src, f, eps, precision="float32", parallel=parallel)
    assert u.dtype == np.float64
    assert _rel(u, ref_rounded) < 20 * F32_EPS
    assert _rel(u, ref) < 50 * F32_EPS
    # and it is really float32 arithmetic, not float64 in disguise
    assert _rel(u, ref) > 1e-3 * F32_EPS


def test_self_term_is_finite_and_exact():
    # a lone blob moves at f / (4 pi eps): (2 eps^2 f) / (8 pi eps^3)
    f = np.array([[0.3, -1.2, 0.7]])
    for eps in (0.01, 0.3):
        u = stokeslet_velocity(np.zeros((1, 3)), f, eps)
        np.testing.assert_allclose(u, f / (4 * np.pi * eps), rtol=1e-14)


def test_translation_invariance_and_linearity():
    rng = np.random.default_rng(5)
    p, f = _cloud(rng, 80)
    g = rng.standard_normal((80, 3))
    u = stokeslet_velocity(p, f, 0.1)
    np.testing.assert_allclose(stokeslet_velocity(p + [3.0, -1.0, 2.0], f, 0.1), u,
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(stokeslet_velocity(p, 2 * f - 3 * g, 0.1),
                               2 * u - 3 * stokeslet_velocity(p, g, 0.1), rtol=1e-12, atol=1e-12)


def test_evaluator_matches_function_and_writes_out():
    rng = np.random.default_rng(8)
    p, f = _cloud(rng, 120)
    for precision in ("float64", "float32"):
        ev = StokesletEvaluator(120, 0.05, precision=precision)
        out = np.full((120, 3), np.nan)
        res = ev(p, f, out)
        assert res is out
        np.testing.assert_allclose(out, stokeslet_velocity(p, f, 0.05, precision=precision),
                                   rtol=1e-13, atol=0)


def test_out_argument_is_used():
    rng = np.random.default_rng(9)
    p, f = _cloud(rng, 30)
    out = np.zeros((30, 3))
    res = stokeslet_velocity(p, f, 0.1, out=out)
    assert res is out
    np.testing.assert_allclose(out, _stokeslet_velocity_reference(p, p, f, 0.1), rtol=1e-12)


# ----------------------------------------------------------------------------- mobility

def test_mobility_matches_reference_and_velocity():
    mesh = disk_mesh(6)
    rng = np.random.default_rng(1)
    p = mesh.points + 0.05 * rng.standard_normal(mesh.points.shape)
    eps = default_epsilon(mesh)
    m = mobility_matrix(p, eps)
    assert m.shape == (3 * mesh.n_nodes, 3 * mesh.n_nodes)
    np.testing.assert_allclose(m, _mobility_matrix_reference(p, eps), rtol=1e-12, atol=1e-14)
    f = rng.standard_normal(p.shape)
    np.testing.assert_allclose((m @ f.ravel()).reshape(-1, 3), stokeslet_velocity(p, f, eps),
                               rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("n_rings", [4, 6])
def test_mobility_symmetric_positive_definite(n_rings):
    mesh = disk_mesh(n_rings)
    rng = np.random.default_rng(n_rings)
    jiggled = mesh.points + 0.1 * mesh.spacing * rng.standard_normal((mesh.n_nodes, 3))
    for pts in (mesh.points, jiggled):
        m = mobility_matrix(pts, default_epsilon(mesh))
        np.testing.assert_allclose(m, m.T, rtol=1e-14, atol=1e-15)
        w = np.linalg.eigvalsh(m)
        # positive definite, and well away from singular
        assert w[0] > 1e-3 * w[-1]


# ----------------------------------------------------------------------------- rigid disk

@pytest.fixture(scope="module")
def default_ratio_table():
    """Drag errors at the default epsilon / h on n_rings 4, 6, 8, 12 (one Cholesky each)."""
    return drag_error_table(n_rings_list=(4, 6, 8, 12), eps_over_h_list=(EPSILON_OVER_H,))


def test_rigid_disk_drag_paper_mesh_default_epsilon(default_ratio_table):
    """Exact Stokes drag on a disk of radius 1 at unit speed: 16 broadside, 32/3 edgewise."""
    row = default_ratio_table[-1]
    mesh = disk_mesh(12)
    assert row["n_rings"] == 12 and row["epsilon"] == pytest.approx(default_epsilon(mesh))
    assert abs(row["broadside"] / DISK_DRAG_BROADSIDE - 1) < 0.03
    assert abs(row["edgewise"] / DISK_DRAG_EDGEWISE - 1) < 0.07
    # the public one-direction function gives the same numbers
    assert rigid_disk_drag(mesh, default_epsilon(mesh), "broadside") == pytest.approx(
        row["broadside"], rel=1e-10)


def test_rigid_disk_drag_direction_and_in_plane_isotropy():
    """The force is along the motion, and (8-fold symmetric mesh) in-plane drag is isotropic."""
    mesh = disk_mesh(6)
    eps = default_epsilon(mesh)
    for d in ("broadside", "edgewise", (0.0, 1.0, 0.0)):
        f = rigid_disk_forces(mesh, eps, d).sum(axis=0)
        u = np.array({"broadside": (0, 0, 1), "edgewise": (1, 0, 0)}.get(d, d), float)
        assert np.linalg.norm(f - (f @ u) * u) < 1e-9 * np.linalg.norm(f)
        assert f @ u > 0
    ex = rigid_disk_drag(mesh, eps, "edgewise")
    for ang in (0.3, 1.1):
        d = (np.cos(ang), np.sin(ang), 0.0)
        assert rigid_disk_drag(mesh, eps, d) == pytest.approx(ex, rel=1e-10)


def _assert_converges(rows):
    h = [r["h"] for r in rows]
    for key in ("err_broadside", "err_edgewise"):
        err = [abs(r[key]) for r in rows]
        assert all(b < a for a, b in zip(err, err[1:])), (key, err)
        order = np.polyfit(np.log(h), np.log(err), 1)[0]
        assert order > 0.5, (key, order, err)


def test_rigid_disk_drag_converges_at_default_eps_over_h(default_ratio_table):
    """|drag error| falls monotonically with refinement, with a positive fitted order."""
    _assert_converges(default_ratio_table)


def test_rigid_disk_drag_converges_at_eps_equal_h():
    _assert_converges(drag_error_table(n_rings_list=(4, 6, 8, 12), eps_over_h_list=(1.0,)))


@pytest.mark.slow
def test_rigid_disk_drag_keeps_converging_on_finer_meshes():
    """n_rings 12, 16, 20 (N up to 1681, a 5043^2 Cholesky): still monotone at the default."""
    _assert_converges(drag_error_table(n_rings_list=(12, 16, 20),
                                       eps_over_h_list=(EPSILON_OVER_H,)))


# ----------------------------------------------------------------------------- far field

def test_far_field_approaches_oseen_tensor_as_eps2_over_r2():
    """u_reg - u_Oseen = (eps^2 / r^2) [f/2 - 3/2 (f.rh) rh] / (8 pi r) + O(eps^4/r^4)."""
    eps = 0.1
    f = np.array([[0.3, -0.5, 0.8]])
    rh = np.array([2.0, 1.0, -2.0]) / 3.0
    r = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    x = r[:, None] * rh
    u = stokeslet_velocity_at(x, np.zeros((1, 3)), f, eps)
    fr = f[0] @ rh
    oseen = (f[0] + fr * rh) / (8 * np.pi * r[:, None])
    err = np.linalg.norm(u - oseen, axis=1) / np.linalg.norm(oseen, axis=1)
    slope = np.polyfit(np.log(r), np.log(err), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)
    # and the leading coefficient itself, at the farthest points
    lead = (eps / r[:, None]) ** 2 * (0.5 * f[0] - 1.5 * fr * rh) / (8 * np.pi * r[:, None])
    rel_lead = np.linalg.norm(u - oseen - lead, axis=1) / np.linalg.norm(lead, axis=1)
    assert np.all(rel_lead[2:] < 10 * (eps / r[2:]) ** 2)


# ----------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("eps", [1e-20, 1e20])
def test_float32_refuses_an_epsilon_it_cannot_square(eps):
    """float32 eps**2 would underflow (or overflow): a ValueError, not an inf self term."""
    p = np.zeros((2, 3))
    assert np.isfinite(stokeslet_velocity(p, p, eps)).all()          # float64 is fine
    with pytest.raises(ValueError, match="float32"):
        stokeslet_velocity(p, p, eps, precision="float32")
    with pytest.raises(ValueError, match="float32"):
        StokesletEvaluator(2, eps, precision="float32")


@pytest.mark.parametrize("eps", [0.0, -1.0, np.nan, np.inf, "x"])
def test_bad_epsilon(eps):
    with pytest.raises(ValueError, match="epsilon"):
        stokeslet_velocity(np.zeros((2, 3)), np.zeros((2, 3)), eps)
    with pytest.raises(ValueError, match="epsilon"):
        mobility_matrix(np.zeros((2, 3)), eps)


def test_bad_shapes_and_values():
    p = np.zeros((4, 3))
    with pytest.raises(ValueError, match="points"):
        stokeslet_velocity(np.zeros((4, 2)), p, 0.1)
    with pytest.raises(ValueError, match="forces"):
        stokeslet_velocity(p, np.zeros((3, 3)), 0.1)
    bad = p.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        stokeslet_velocity(p, bad, 0.1)
    with pytest.raises(ValueError, match="targets"):
        stokeslet_velocity_at(np.zeros((0, 3)), p, p, 0.1)
    with pytest.raises(ValueError, match="out"):
        stokeslet_velocity(p, p, 0.1, out=np.zeros((4, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="precision"):
        stokeslet_velocity(p, p, 0.1, precision="float16")
    with pytest.raises(ValueError, match="direction"):
        rigid_disk_drag(disk_mesh(2), 0.1, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="direction"):
        rigid_disk_drag(disk_mesh(2), 0.1, "sideways")


def test_thread_settings_bounded_spin_unless_chosen():
    from sim.threads import SPIN_COUNT, apply_thread_settings

    env: dict[str, str] = {}
    apply_thread_settings(env)
    assert env == {"GOMP_SPINCOUNT": str(SPIN_COUNT)}
    for chosen in ({"OMP_WAIT_POLICY": "PASSIVE"}, {"GOMP_SPINCOUNT": "0"}):
        env = dict(chosen)
        apply_thread_settings(env)
        assert env == chosen


def test_timed_choice_stops_timing_a_clearly_slower_parallel_kernel():
    import time

    from sim.hydro import _TimedChoice

    calls = []

    def fn(par):
        calls.append(par)
        time.sleep(0.003 if par else 0.0)

    ch = _TimedChoice(block=10, rounds=2, period=50)
    for _ in range(30):
        ch.run(fn)
    # one serial block, one parallel block (clearly slower), then serial only
    assert calls[:20] == [False] * 10 + [True] * 10 and not any(calls[20:])
