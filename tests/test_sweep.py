"""Sweeps: a spawn pool gives the serial records bit for bit, blow-ups are rows, bad cases
fail early."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sheetlab.sweep import CASE_FIELDS, RECORD_FIELDS, SweepCase, run_case, run_sweep, save_table

# tiny but real runs: 37-node disk, 2 strain units
FAST = dict(n_rings=3, t_end=2.0, integrator="rkc", tol=1e-3, dt=1e-3, save_every=0.1)

CASES = [
    SweepCase(ev=47.0, perturbation="c-shape", amplitude=0.1, **FAST),
    SweepCase(ev=10.0, perturbation="random", amplitude=0.05, seed=3, **FAST),
    SweepCase(ev=47.0, perturbation="random", amplitude=0.05, seed=4, **FAST),
]

TIMING = ["wall_s"]


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=TIMING).reset_index(drop=True)


@pytest.fixture(scope="module")
def serial_table():
    return pd.DataFrame.from_records([run_case(c) for c in CASES])


def test_spawn_pool_matches_serial_bitwise(serial_table):
    pooled = run_sweep(CASES, max_workers=2, progress=False)
    # rows in case order, whatever order the workers finished in
    assert list(pooled["seed"]) == [c.seed for c in CASES]
    assert list(pooled["perturbation"]) == [c.perturbation for c in CASES]
    assert (pooled["status"] == "complete").all()
    a = _comparable(pooled)
    b = _comparable(serial_table)[a.columns]
    pd.testing.assert_frame_equal(a, b, check_exact=True, check_dtype=False)
    # determinism is real, not a copy of one run: different seeds give different shapes
    assert pooled.loc[1, "delta_z_final"] != pooled.loc[2, "delta_z_final"]


def test_record_reduces_the_saved_frames():
    """The reduced record equals the same reductions done by hand on the full trajectory."""
    from sheetlab.periods import estimate_period
    from sim.run import MemoryWriter, run_simulation

    case = CASES[0]
    w = MemoryWriter()
    res = run_simulation(case.sheet_params(), case.sim_config(), writer=w)
    t, _, obs = w.arrays()
    rec = run_case(case)
    late = t >= t[-1] / 2
    assert rec["t_reached"] == pytest.approx(case.t_end)
    assert rec["n_saves"] == t.size == round(case.t_end / case.save_every) + 1
    assert rec["delta_z_final"] == obs["delta_z"][-1]
    assert rec["a_kappa_max_late"] == np.max(np.abs(obs["kappa_y"][late]))
    assert rec["normal_z_final"] == abs(obs["normal_z"][-1])
    assert rec["area_ratio_min"] == obs["area_ratio"].min()
    assert rec["area_ratio_max"] == obs["area_ratio"].max()
    est = estimate_period(t[late], obs["kappa_y"][late])
    assert rec["period_ok"] == est.ok and rec["period_reason"] == est.reason
    # 1 strain unit of a ~14-unit flap is not periodic, and the record says why
    assert not rec["period_ok"] and rec["period_reason"]
    assert rec["int_n_rhs"] == res.integrator["n_rhs"] > 0
    assert rec["epsilon"] == res.epsilon
    # the C shape z = 0.1 y^2 starts with a kappa_y = 0.2 and stays bent (E_V 47 does not
    # flatten it)
    assert 0.05 < rec["a_kappa_max_late"] < 1.0
    assert set(CASE_FIELDS) | set(RECORD_FIELDS) <= set(rec)


def test_blowup_is_a_row_with_its_cause(tmp_path):
    bad = SweepCase(ev=47.0, n_rings=3, t_end=2.0, integrator="euler", tol=None, dt=0.5,
                    save_every=0.5)
    table = run_sweep([CASES[0], bad], max_workers=2, progress=False,
                      csv_path=tmp_path / "sweep.csv")
    assert table.loc[0, "status"] == "complete"
    status = table.loc[1, "status"]
    assert status.startswith("blew-up: ") and len(status) > len("blew-up: ") + 5
    assert table.loc[1, "t_reached"] < bad.t_end
    assert table.loc[1, "n_saves"] >= 1          # the t = 0 frame is kept and reduced
    assert math.isfinite(table.loc[1, "delta_z_final"])
    back = pd.read_csv(tmp_path / "sweep.csv")
    assert list(back["status"]) == list(table["status"])
    assert not list(tmp_path.glob(".*.tmp"))      # atomic write left no temporary file


def test_save_table_replaces_atomically(tmp_path):
    p = tmp_path / "sub" / "t.csv"
    save_table(pd.DataFrame({"a": [1, 2]}), p)
    save_table(pd.DataFrame({"a": [3]}), p)
    assert pd.read_csv(p)["a"].tolist() == [3]


class _Serial:
    """A minimal third-party Executor (stands in for Dask's ClientExecutor)."""

    def __init__(self):
        import concurrent.futures as cf

        self._ex = cf.ThreadPoolExecutor(max_workers=1)
        self.submitted = 0

    def submit(self, fn, *a, **k):
        self.submitted += 1
        return self._ex.submit(fn, *a, **k)


def test_any_executor_is_used_as_given(serial_table):
    ex = _Serial()
    table = run_sweep(CASES[:2], executor=ex, progress=False)
    assert ex.submitted == 2
    pd.testing.assert_frame_equal(_comparable(table),
                                  _comparable(serial_table.iloc[:2])[_comparable(table).columns],
                                  check_exact=True, check_dtype=False)
    ex._ex.shutdown()


@pytest.mark.parametrize("kw, word", [
    (dict(ev=-1.0), "ev"),
    (dict(ev=47.0, ca=0.0), "ca"),
    (dict(ev=float("nan")), "ev"),
    (dict(ev=47.0, n_rings=1), "n_rings"),
    (dict(ev=47.0, perturbation="banana"), "perturbation"),
    (dict(ev=47.0, integrator="rk99"), "integrator"),
    (dict(ev=47.0, tol=-1e-3), "tol"),
    (dict(ev=47.0, dt=0.0), "dt"),
    (dict(ev=47.0, t_end=float("inf")), "t_end"),
    (dict(ev=47.0, seed=-2), "seed"),
    (dict(ev=47.0, amplitude=-0.1), "amplitude"),
    (dict(ev=47.0, kb_ratio=0.0), "kb_ratio"),
    (dict(ev=47.0, t_end=1.0, save_every=2.0), "save_every"),
])
def test_bad_cases_rejected_at_construction(kw, word):
    with pytest.raises(ValueError, match=word):
        SweepCase(**kw)


def test_run_sweep_rejects_non_cases():
    with pytest.raises(ValueError, match="SweepCase"):
        run_sweep([dict(ev=47.0)], progress=False)
    with pytest.raises(ValueError, match="max_workers"):
        run_sweep(CASES, max_workers=0, progress=False)


def test_tilt_growth_rate_of_a_synthetic_instability():
    """A tilt 1e-15 exp(0.053 t) under a flapping-like modulation, saturating at 0.05."""
    from sheetlab.sweep import tilt_growth

    t = np.arange(0.0, 800.0, 0.25)
    sigma = 0.053
    tilt = np.minimum(1e-15 * np.exp(sigma * t) * (1 + 0.5 * np.sin(2 * np.pi * t / 14)), 0.05)
    assert tilt_growth(t, tilt) == pytest.approx(sigma, rel=0.02)
    # round-off that never grows: no rate, not a spurious one
    flat = 1e-15 * (1 + 0.5 * np.sin(t))
    assert math.isnan(tilt_growth(t, flat))
    # a tilt that decays from a finite seed has a negative rate
    assert tilt_growth(t, 1e-4 * np.exp(-0.02 * t)) == pytest.approx(-0.02, rel=1e-6)
