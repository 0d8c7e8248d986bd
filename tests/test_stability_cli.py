"""``sheetlab stability``: outputs, resuming, thresholds, bad input."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sheetlab.cli import main
from sheetlab.stability import TABLE_COLUMNS, real_shape, thresholds


def test_thresholds_interpolate_linear_growth_rates_exactly():
    rows = []
    for ev in np.arange(10.0, 40.0, 2.0):
        for mode, (slope, ev0, shape) in enumerate(((0.01, 23.3, "S"), (0.02, 31.5, "M")), 1):
            rows.append({"ev": ev, "mode": mode, "growth_rate": slope * (ev - ev0),
                         "shape": shape})
    thr = thresholds(pd.DataFrame(rows), n=3)
    m1 = thr[(thr.kind == "rank") & (thr.name == "M1")].iloc[0]
    assert m1.ev_cross == pytest.approx(23.3) and (m1.ev_lo, m1.ev_hi) == (22.0, 24.0)
    assert m1["shape"] == "S"
    m2 = thr[(thr.kind == "shape") & (thr.name == "M")].iloc[0]
    assert m2.ev_cross == pytest.approx(31.5) and (m2.ev_lo, m2.ev_hi) == (30.0, 32.0)
    m3 = thr[(thr.kind == "rank") & (thr.name == "M3")].iloc[0]
    assert np.isnan(m3.ev_cross) and m3.note == "no data"


def test_real_shape_picks_the_phase_of_largest_norm():
    rng = np.random.default_rng(0)
    z = rng.standard_normal(50)
    v = (z + 1e-3j * rng.standard_normal(50)) * np.exp(1j * 1.1)
    w = real_shape(v)
    assert np.abs(w).max() == pytest.approx(1.0)
    assert abs(np.dot(w, z)) / (np.linalg.norm(w) * np.linalg.norm(z)) > 1 - 1e-5


def test_stability_command_writes_and_resumes(tmp_path, capsys):
    out = tmp_path / "stab"
    rc = main(["stability", "--ev", "5,30", "--n-rings", "3", "--modes", "3", "--steps", "8",
               "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0
    assert cap.out.count("\n") == 1 and cap.out.startswith("sheetlab stability: 2 E_V")
    assert "base state (computed)" in cap.err
    for name in ("stability.csv", "thresholds.csv", "modes.npz", "stability.png", "base.npz"):
        assert (out / name).is_file()
    table = pd.read_csv(out / "stability.csv")
    assert tuple(table.columns) == TABLE_COLUMNS
    assert sorted(table.ev.unique()) == [5.0, 30.0]
    # rank order and the growth rate's definition
    for _, grp in table.groupby("ev"):
        assert np.all(np.diff(grp.growth_rate.to_numpy()) <= 0)
    assert np.allclose(table.growth_rate, np.log(table.multiplier_abs) / table.tau)
    assert table[table.ev == 5.0].growth_rate.max() < 0 < table[table.ev == 30.0].growth_rate.max()
    assert main(["stability", "--ev", "5,30", "--n-rings", "3", "--out", str(out),
                 "--quiet"]) == 2  # an existing folder: neither --resume nor --overwrite
    assert "--overwrite" in capsys.readouterr().err
    rc = main(["stability", "--ev", "5:30:12.5", "--n-rings", "3", "--modes", "3", "--steps",
               "8", "--out", str(out), "--resume"])
    cap = capsys.readouterr()
    assert rc == 0 and "resuming: 2 E_V already" in cap.err
    assert "base state (cached)" in cap.err     # the first run computed and cached it
    table2 = pd.read_csv(out / "stability.csv")
    assert sorted(table2.ev.unique()) == [5.0, 17.5, 30.0]
    pd.testing.assert_frame_equal(table2[table2.ev != 17.5].reset_index(drop=True),
                                  table.reset_index(drop=True))
    with np.load(out / "modes.npz") as z:
        assert sorted(z["ev"]) == [5.0, 17.5, 30.0]
    # another mesh in the same directory is refused
    rc = main(["stability", "--ev", "40", "--n-rings", "4", "--out", str(out), "--quiet",
               "--resume"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "another n_rings" in err


@pytest.mark.parametrize("argv", [
    ["--ev", "abc"], ["--ev", "10:5:1"], ["--ev", "-3"], ["--ev", "10", "--n-rings", "1"],
    ["--ev", "10", "--ca", "0"], ["--ev", "10", "--modes", "0"],
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv):
    rc = main(["stability", *argv, "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_out_must_not_be_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["stability", "--ev", "10", "--out", str(f), "--quiet"]) == 2
    assert f.read_text() == "x"


def test_rational_and_dense_propagators_give_one_table(tmp_path, capsys):
    """The factored (rational) map and the dense-exponential one: the same growth rates."""
    tabs = {}
    for prop in ("dense", "rational"):
        out = tmp_path / prop
        assert main(["stability", "--ev", "30", "--n-rings", "3", "--modes", "4",
                     "--propagator", prop, "--eps-over-h", "0.5", "--out", str(out),
                     "--quiet"]) == 0
        tabs[prop] = pd.read_csv(out / "stability.csv")
    d, r = tabs["dense"], tabs["rational"]
    assert (d.propagator == "dense").all() and (r.propagator == "rational").all()
    assert np.allclose(d.eps_over_h, 0.5) and np.allclose(d.epsilon, 0.5 * d.h)
    assert np.allclose(d.growth_rate, r.growth_rate, rtol=0, atol=1e-7)
    assert list(d["shape"]) == list(r["shape"])
    # another eps/h in the same folder is refused
    rc = main(["stability", "--ev", "40", "--n-rings", "3", "--out", str(tmp_path / "dense"),
               "--quiet", "--resume"])
    assert rc == 2 and "eps/h" in capsys.readouterr().err
