"""compare's strain window and the uncertainties of its ratios, on synthetic kappa
series of known period and amplitude."""

import numpy as np
import pandas as pd
import pytest

from sheetlab.compare import compare, compare_series, kappa_errors, noise_from_differences

P = 15.1


def f(x, period=P):
    return np.sin(2 * np.pi * x / period) + 0.4 * np.sin(4 * np.pi * x / period + 0.7)


def transient_then_flapping(x):
    """A start-up (decaying offset and another frequency) for x < 30, then f."""
    return np.where(x < 30, 2.5 * np.exp(-x / 6) + 0.8 * np.sin(2 * np.pi * x / 9.0), f(x))


def test_window_recovers_the_period_a_transient_hides():
    rng = np.random.default_rng(1)
    x = np.arange(0.0, 150.0, 0.5)
    y = transient_then_flapping(x) + 0.05 * rng.standard_normal(x.size)
    xs = np.arange(0.0, 150.0, 0.25)
    ys = 0.9 * f(xs + 2.0)
    whole = compare_series(x, y, xs, ys)
    assert not whole.period_exp.ok  # the transient reads as a drifting mean
    c = compare_series(x, y, xs, ys, t_min=30.0)
    pe = c.period_exp
    assert pe.ok and abs(pe.period - P) < 2.5 * pe.period_err
    assert c.window_strain[0] == 30.0 and np.isnan(c.window_strain[1])
    assert c.period_ratio == pytest.approx(1.0, abs=3 * c.period_ratio_err)
    # and the window's end works the same way
    c2 = compare_series(x, y, xs, ys, t_min=30.0, t_max=140.0)
    assert c2.overlap_strain[1] <= 140.0 and c2.period_exp.ok


@pytest.mark.parametrize("given_errors", [True, False])
def test_ratio_errors_cover_the_truth_on_noisy_draws(given_errors):
    """40 noisy experiments against a simulation of 0.9 the amplitude and 1.05 the
    period: the pulls (ratio - truth) / error have mean ~0 and std ~1."""
    rng = np.random.default_rng(11)
    sigma, r, q = 0.08, 0.9, 1.05
    x = np.arange(0.0, 150.0, 0.5)
    xs = np.arange(0.0, 150.0, 0.25)
    ys = r * f(xs + 2.0, period=q * P)
    amp, per = [], []
    for _ in range(40):
        ye = f(x) + sigma * rng.standard_normal(x.size)
        c = compare_series(x, ye, xs, ys, ye_err=np.full(x.size, sigma) if given_errors
                           else None)
        amp.append((c.amplitude_ratio - r) / c.amplitude_ratio_err)
        per.append((c.period_ratio - q) / c.period_ratio_err)
    for pulls in (np.array(amp), np.array(per)):
        # 40 draws: the mean of unit-normal pulls is within 0.5, their std in [0.6, 1.5]
        assert abs(pulls.mean()) < 0.5
        assert 0.6 < pulls.std() < 1.5
        assert np.mean(np.abs(pulls) < 2.0) >= 0.85


def test_noise_estimate_from_differences():
    rng = np.random.default_rng(2)
    x = np.arange(0.0, 150.0, 0.5)
    y = f(x) + 0.05 * rng.standard_normal(x.size)
    assert noise_from_differences(y) == pytest.approx(0.05, rel=0.12)
    assert noise_from_differences(f(x)) < 0.002


def test_kappa_errors_from_the_imaging_columns():
    df = pd.DataFrame({"kappa_per_m": [10.0, 20.0], "kappa_err_per_m": [0.5, 1.0],
                       "a_kappa": [0.114, 0.228]})
    assert np.allclose(kappa_errors(df), [0.5 * 0.0114, 1.0 * 0.0114])
    assert np.allclose(kappa_errors(df.assign(a_kappa_err=[0.1, 0.2])), [0.1, 0.2])
    assert np.isnan(kappa_errors(df.drop(columns="kappa_err_per_m"))).all()


def test_tables_carry_their_errors_into_the_ratio():
    x = np.arange(0.0, 100.0, 0.5)
    rng = np.random.default_rng(3)
    exp = pd.DataFrame({"strain": x, "a_kappa": f(x) + 0.2 * rng.standard_normal(x.size),
                        "a_kappa_err": 0.2})
    sim = pd.DataFrame({"strain": x, "a_kappa": f(x), "a_kappa_err": 0.0})
    big = compare(exp, sim)
    small = compare(exp.assign(a_kappa_err=0.02), sim)
    assert big.amplitude_ratio_err > 5 * small.amplitude_ratio_err


@pytest.mark.parametrize("kw, match", [(dict(t_min=50.0, t_max=40.0), "t_min < t_max"),
                                       (dict(t_min=1e4), "strain window")])
def test_bad_window(kw, match):
    x = np.arange(0.0, 100.0, 0.5)
    with pytest.raises(ValueError, match=match):
        compare_series(x, f(x), x, f(x), **kw)


def _tables(tmp_path):
    rng = np.random.default_rng(4)
    x = np.arange(0.0, 150.0, 0.5)
    ok = np.ones(x.size, bool)
    ok[[7, 40, 41]] = False
    exp = pd.DataFrame({"frame": np.arange(x.size), "strain": x,
                        "a_kappa": transient_then_flapping(x) + 0.05 * rng.standard_normal(x.size),
                        "a_kappa_err": 0.05, "ok": ok})
    xs = np.arange(0.0, 150.0, 0.25)
    sim = pd.DataFrame({"frame": np.arange(xs.size), "strain": xs, "a_kappa": 0.9 * f(xs + 2)})
    exp.to_csv(tmp_path / "exp.csv", index=False)
    sim.to_csv(tmp_path / "sim.csv", index=False)
    return exp, sim


def test_overlay_has_error_bars_flagged_ticks_window_and_units(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from sheetlab.plots import plot_kappa_overlay

    exp, sim = _tables(tmp_path)
    c = compare(exp, sim, t_min=30.0)
    ax = plot_kappa_overlay(exp, sim, comparison=c)
    bars = [b for b in ax.containers if b.get_label().startswith("experiment, one")]
    assert len(bars) == 1
    segs = bars[0].lines[2][0].get_segments()
    assert len(segs) == int(exp["ok"].sum())
    seg = segs[0]
    assert seg[1, 1] - seg[0, 1] == pytest.approx(2 * 0.05)
    ticks = [ln for ln in ax.get_lines() if ln.get_label().startswith("flagged frame")]
    assert len(ticks) == 1 and np.array_equal(ticks[0].get_xdata(), exp["strain"][~exp["ok"]])
    shaded = [p for p in ax.patches if p.get_label() == "outside the compared window"]
    assert len(shaded) == 1
    xs = ax.transData.inverted().transform(shaded[0].get_verts())[:, 0]  # any patch type
    assert xs.min() < 0.0 and xs.max() == pytest.approx(30.0)
    assert "(units of $1/a$)" in ax.get_ylabel() and "strain units" in ax.get_xlabel()
    assert "±" in ax.get_title()


def test_cli_compare_window(tmp_path, capsys):
    import json

    from sheetlab.cli import main

    _tables(tmp_path)
    base = ["compare", str(tmp_path / "exp.csv"), str(tmp_path / "sim.csv"), "--quiet"]
    assert main([*base, "--out", str(tmp_path / "o"), "--t-min", "30"]) == 0
    line = capsys.readouterr().out
    assert "RMS amplitude ratio" in line and "+-" in line
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["t_min"] == 30.0 and s["comparison"]["window_strain"] == [30.0, None]
    pe = s["comparison"]["period_exp"]
    assert pe["ok"] and abs(pe["period"] - P) < 2.5 * pe["period_err"]
    assert main([*base, "--out", str(tmp_path / "o2"), "--t-min", "30", "--t-max", "20"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "t_min < t_max" in err
