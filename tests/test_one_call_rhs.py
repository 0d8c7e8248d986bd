"""The default model's one-call right-hand side equals the parts called one by one, bit for bit."""

import numba
import numpy as np
import pytest

from sim.initial import initial_shape
from sim.mesh import disk_mesh
from sim.model import SheetModel, SimpleShear
from sim.params import SheetParams

PARAMS = SheetParams(ev=47.0, ca=0.01)


@pytest.fixture(scope="module")
def mesh():
    return disk_mesh(6)


def _states(mesh, n=3, seed=0):
    rng = np.random.default_rng(seed)
    y = initial_shape(mesh, "c-shape", 0.2, rng=0)
    for _ in range(n):
        # a rigid turn and a random deformation: stretching, bending and shear all act
        th = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
        yield y @ rot.T + 0.02 * rng.standard_normal(y.shape)


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("parallel", [False, True])
def test_one_call_equals_the_parts_bit_for_bit(mesh, precision, parallel):
    model = SheetModel(mesh, PARAMS, precision=precision, flow=SimpleShear(0.7))
    assert model.one_call is not None
    model.stokeslets.evaluator.parallel = parallel   # force the kernel (no timing)
    model.stokeslets.evaluator._choice = None
    threads = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS) if parallel else 1)
    try:
        for y in _states(mesh):
            a = model.rhs(0.0, y, np.empty_like(y))
            b = model.rhs_by_parts(0.0, y, np.empty_like(y))
            assert np.array_equal(a, b)
            # and the parts are the physics: shear + Stokeslet velocity of the elastic forces
            u = model.stokeslets.evaluator(y, model.forces(y), np.empty_like(y))
            u[:, 0] += 0.7 * y[:, 1]
            assert np.array_equal(a, u)
    finally:
        numba.set_num_threads(threads)


def test_one_call_only_for_the_default_composition(mesh):
    class Push:
        def add_forces(self, t, y, out):
            out[:, 2] += 1e-3

    class Swirl:
        def add_velocity(self, t, y, out):
            out[:, 1] += 1e-3 * y[:, 0]

    class Flow(SimpleShear):
        pass

    assert SheetModel(mesh, PARAMS, forces=[Push()]).one_call is None
    assert SheetModel(mesh, PARAMS, parts=[Swirl()]).one_call is None
    assert SheetModel(mesh, PARAMS, free_surface_z=2.0).one_call is None
    assert SheetModel(mesh, PARAMS, flow=Flow()).one_call is None
    # the general path still adds every part
    y = initial_shape(mesh, "c-shape", 0.2, rng=0)
    base = SheetModel(mesh, PARAMS).rhs(0.0, y, np.empty_like(y))
    swirl = SheetModel(mesh, PARAMS, parts=[Swirl()]).rhs(0.0, y, np.empty_like(y))
    assert np.allclose(swirl[:, 1] - base[:, 1], 1e-3 * y[:, 0], atol=1e-15)


def test_one_call_validates_out_and_takes_any_layout_of_y(mesh):
    model = SheetModel(mesh, PARAMS)
    y = initial_shape(mesh, "c-shape", 0.2, rng=0)
    ref = model.rhs(0.0, y, np.empty_like(y))
    yf = np.asfortranarray(y)
    assert np.array_equal(model.rhs(0.0, yf, np.empty_like(y)), ref)
    for bad in (np.empty((y.shape[0], 3), dtype=np.float32), np.empty((y.shape[0] + 1, 3)),
                np.empty((3, y.shape[0])).T):
        with pytest.raises(ValueError, match="out must be"):
            model.rhs(0.0, y, bad)
    with pytest.raises(ValueError, match="y must have shape"):
        model.rhs(0.0, y[:-1], np.empty_like(y))


def test_one_call_counts_its_kernel_calls(mesh):
    # the evaluator's serial/parallel account covers the one-call path too; the first
    # call also runs the parts once (its bit-identity check)
    from sim.hydro import _TimedChoice

    model = SheetModel(mesh, PARAMS)
    ev = model.stokeslets.evaluator
    ev._choice, ev.parallel = _TimedChoice(), "timed"
    y = initial_shape(mesh, "c-shape", 0.2, rng=0)
    out = np.empty_like(y)
    for _ in range(5):
        model.rhs(0.0, y, out)
    assert model.n_rhs == 5
    assert sum(ev.choices.values()) == 5 + 1


def test_a_one_call_that_disagrees_with_its_parts_is_dropped(mesh, monkeypatch):
    """A stale compiled call (here: a kernel that is off by one ulp) is caught on the
    first call: a RuntimeWarning, the parts' result, and the parts from then on."""
    import sim._rhs_kernels as rk

    good = rk.sheet_rhs_f64

    def stale(*args):
        good(*args)
        args[-1][0, 0] = np.nextafter(args[-1][0, 0], np.inf)

    monkeypatch.setattr(rk, "sheet_rhs_f64", stale)
    model = SheetModel(mesh, PARAMS)
    y = initial_shape(mesh, "c-shape", 0.2, rng=0)
    with pytest.warns(RuntimeWarning, match="differs from its parts"):
        a = model.rhs(0.0, y, np.empty_like(y))
    assert model.one_call.disabled
    b = model.rhs(0.0, y, np.empty_like(y))
    ref = model.rhs_by_parts(0.0, y, np.empty_like(y))
    assert np.array_equal(a, ref) and np.array_equal(b, ref)
