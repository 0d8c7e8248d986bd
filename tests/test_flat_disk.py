"""A flat disk at small E_V in shear: stays flat, rolls at gamma_dot/2, keeps its area."""

import numpy as np
import pytest

from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, run_simulation


@pytest.fixture(scope="module")
def flat_run():
    w = MemoryWriter()
    cfg = SimConfig(n_rings=6, t_end=2 * np.pi, dt=1e-3, perturbation="flat", save_every=np.pi / 8)
    run_simulation(SheetParams(ev=5.0, ca=0.01), cfg, writer=w)
    return w.arrays()


def test_flat_disk_stays_flat_to_round_off(flat_run):
    t, pts, obs = flat_run
    assert np.abs(pts[:, :, 2]).max() < 1e-14
    assert np.abs(obs["delta_z"]).max() < 1e-14


def test_flat_disk_rotates_at_half_the_shear_rate(flat_run):
    """Jeffery: a disk with its normal along the vorticity spins at -gamma_dot/2."""
    t, pts, obs = flat_run
    ang = np.unwrap(np.arctan2(obs["marker_y"], obs["marker_x"]))
    rate = np.polyfit(t, ang, 1)[0]
    print(f"measured rotation rate {rate:.5f} gamma_dot")
    assert rate == pytest.approx(-0.5, rel=0.01)
    # the whole body rotates rigidly: the marker stays on the unit circle
    r = np.hypot(obs["marker_x"], obs["marker_y"])
    assert np.abs(r - 1).max() < 0.01


def test_flat_disk_area_change_below_one_percent(flat_run):
    _, _, obs = flat_run
    assert np.abs(obs["area_ratio"] - 1).max() < 0.01
