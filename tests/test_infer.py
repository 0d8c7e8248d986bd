"""Inference of E_V (and Ca): cache keys, features, emulator, likelihood, posterior, command.

No real simulation runs here: the library is filled with prescribed frames
(:func:`fake_library`: a cylinder bent by a known a kappa(t) whose amplitude and
period are closed-form functions of E_V and Ca), read through the same laser
sheet and fit as real entries.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sheetlab import simlibrary
from sheetlab.cli import main
from sheetlab.emulator import Emulator
from sheetlab.features import FEATURE_NAMES, FeatureSet, features
from sheetlab.infer import (
    LibraryDesign,
    credible_interval,
    infer,
    infer_features,
    log_likelihood,
    posterior_grid,
    series_from_table,
)
from sheetlab.simlibrary import RunSettings, SimLibrary

# --------------------------------------------------------------------------- cache key


def test_same_settings_same_key_and_resolved_defaults():
    a = RunSettings(ev=30, ca=0.01)
    b = RunSettings(ev=30.0, ca=0.01, n_rings=8, tol=1e-3)
    assert a.key() == b.key()
    eps = a.canonical()["epsilon"]
    assert RunSettings(ev=30, epsilon=eps).key() == a.key()   # the default, made explicit
    assert RunSettings(ev=30, seed=5).key() == a.key()         # a C start does not use it


@pytest.mark.parametrize("change", [
    {"ev": 30.0001}, {"ca": 0.02}, {"n_rings": 10}, {"epsilon": 0.03}, {"tol": 1e-4},
    {"precision": "float64"}, {"t_end": 201.0}, {"save_every": 0.5},
    {"perturbation": "random"}, {"amplitude": 0.2}, {"kb_ratio": 1.0}, {"dt": 5e-4},
])
def test_any_change_gives_another_key(change):
    assert RunSettings(**{"ev": 30.0, **change}).key() != RunSettings(ev=30.0).key()


def test_seed_of_a_random_start_and_model_version_enter_the_key(monkeypatch):
    r0 = RunSettings(ev=30, perturbation="random", amplitude=1e-3, seed=0)
    r1 = RunSettings(ev=30, perturbation="random", amplitude=1e-3, seed=1)
    assert r0.key() != r1.key()
    k = r0.key()
    monkeypatch.setattr(simlibrary, "model_version", lambda: "another-model")
    assert r0.key() != k


def test_bad_settings_raise():
    with pytest.raises(ValueError):
        RunSettings(ev=-1)
    with pytest.raises(ValueError):
        RunSettings(ev=30, precision="float16")
    with pytest.raises(ValueError):
        RunSettings(ev=30, n_rings=2.5)


# --------------------------------------------------------------------------- fake library

def _truth(ev, ca):
    """Closed-form (amplitude, period) of the fake model; flat below E_V 11."""
    if ev < 11:
        return 0.005, 14.0
    return 0.3 + 0.25 * math.log(ev / 11.0) + 8.0 * ca, 13.8 + 0.15 * math.log(ev) + 30 * ca


def _fake_record(s: RunSettings) -> dict:
    from sim.mesh import disk_mesh

    mesh = disk_mesh(s.n_rings)
    t = np.arange(0.0, s.t_end + 1e-9, s.save_every)
    amp, period = _truth(s.ev, s.ca)
    if s.n_rings != 4:  # the "fine" mesh: 2 % less amplitude, 1 % longer period
        amp, period = 0.98 * amp, 1.01 * period
    w = 2 * np.pi / period
    k = amp * (np.sin(w * t) + 0.05 * np.sin(3 * w * t))
    p = np.repeat(mesh.points[None], t.size, axis=0).astype(np.float64)
    p[:, :, 2] = 0.5 * k[:, None] * p[:, :, 1] ** 2
    return {"status": "complete", "t": t, "points": p.astype(np.float32),
            "triangles": np.asarray(mesh.triangles, np.int32), "centre": int(mesh.centre),
            "kappa_y": k, "normal_z": np.ones_like(t), "tilt": np.zeros_like(t), "wall_s": 0.0}


FAKE = dict(ev_grid=(10.0, 12.0, 15.0, 19.0, 24.0, 30.0, 38.0), ca_grid=(0.005, 0.01, 0.02),
            n_rings=4, check_n_rings=5, t_end=100.0, save_every=1.0)


def fake_library(root, design: LibraryDesign, cas=None) -> SimLibrary:
    lib = SimLibrary(root)
    cas = design.ca_grid if cas is None else cas
    for s in design.grid(cas) + [x for pair in design.checks() for x in pair]:
        if s not in lib:
            lib.put(s, _fake_record(s))
    return lib


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    design = LibraryDesign(**FAKE)
    root = tmp_path_factory.mktemp("lib")
    return fake_library(root, design), design


def _record(ev, ca, *, span=120.0, step=0.05, noise=0.01, seed=0):
    amp, period = _truth(ev, ca)
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, span, step)
    w = 2 * np.pi / period
    y = amp * (np.sin(w * t + 1.0) + 0.05 * np.sin(3 * (w * t + 1.0))) + rng.normal(0, noise,
                                                                                     t.size)
    return pd.DataFrame({"strain": t + 37.0, "a_kappa": y, "ok": True})


def test_library_is_resumable_and_computes_only_missing(tmp_path, monkeypatch):
    calls = []

    def fake_run(s):
        calls.append(s)
        return _fake_record(s)

    monkeypatch.setattr(simlibrary, "run_entry", fake_run)
    design = LibraryDesign(**FAKE)
    lib = SimLibrary(tmp_path / "lib")
    grid = design.grid([0.01])
    lib.ensure(grid[:3])
    assert len(calls) == 3
    entries = lib.ensure(grid)                 # resumes: only the rest
    assert len(calls) == len(grid)
    assert [e.settings for e in entries] == grid
    lib.ensure(grid)
    assert len(calls) == len(grid)


def test_fake_library_reads_back_its_closed_form(fake):
    lib, design = fake
    from sheetlab.infer import library_features

    e = lib.get(design.settings(24.0, 0.01))
    row = library_features([e], design, lib).iloc[0]
    amp, period = _truth(24.0, 0.01)
    assert row["regime"] == "flapping"
    assert row["period"] == pytest.approx(period, rel=1e-3)
    # a cylinder, read exactly but for the chords of the 4-ring mesh
    assert row["a1"] == pytest.approx(amp, rel=0.05)
    flat = library_features([lib.get(design.settings(10.0, 0.01))], design, lib).iloc[0]
    assert flat["regime"] == "flat"


# --------------------------------------------------------------------------- features

def test_features_recover_a_known_waveform_with_calibrated_errors():
    z = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        t = np.arange(0, 100, 0.25)
        w = 2 * np.pi / 14.3
        y = 0.8 * np.cos(w * t + 0.3) + 0.1 * np.cos(3 * (w * t + 0.3) + 0.5) \
            + rng.normal(0, 0.05, t.size)
        fs = features(t, y, rng=seed)
        assert fs.regime == "flapping"
        assert fs.values["period"] == pytest.approx(14.3, rel=2e-3)
        zh = (fs.values["h3_re"] - 0.125 * math.cos(0.5)) / fs.std(["h3_re"])[0]
        assert abs(zh) < 4.0
        z.append((fs.values["a1"] - 0.8) / fs.std(["a1"])[0])
    z = np.asarray(z)
    assert abs(np.mean(z)) < 0.6 and 0.6 < np.std(z) < 1.5   # mean's sd: 1/sqrt(30) = 0.18


def test_flat_and_irregular_records():
    t = np.arange(0, 100, 0.1)
    assert features(t, 0.01 * np.sin(t)).regime == "flat"
    rng = np.random.default_rng(1)
    assert features(t, rng.normal(0, 0.5, t.size)).regime == "irregular"


# --------------------------------------------------------------------------- emulator

def test_emulator_is_exact_on_a_function_linear_in_the_logs_and_its_loo_error_bounds_a_curved_one():
    ev = np.array([10, 13, 17, 22, 29, 38, 50.0])
    ca = np.full(ev.size, 0.01)
    lin = 0.3 + 0.4 * np.log(ev)
    emu = Emulator(ev, ca, lin[:, None], ("f",))
    q = np.array([11.0, 19.0, 44.0])
    assert np.allclose(emu.predict(q, 0.01)[:, 0], 0.3 + 0.4 * np.log(q), atol=1e-9)
    assert np.nanmax(np.abs(emu.loo)) < 1e-8
    curved = np.sin(np.log(ev) * 2.0)
    emu = Emulator(ev, ca, curved[:, None], ("f",))
    q = np.sqrt(ev[1:] * ev[:-1])                      # midpoints in log
    err = np.abs(emu.predict(q, 0.01)[:, 0] - np.sin(np.log(q) * 2.0))
    assert np.all(err <= emu.error(q, 0.01)[:, 0])     # the LOO error is conservative


# --------------------------------------------------------------------------- likelihood, posterior

class _Linear:
    """A closed-form emulator: one feature f = A + B log E_V, no error."""

    names = ("period",)
    A, B = 1.0, 2.0

    def predict(self, ev, ca):
        return (self.A + self.B * np.log(np.asarray(ev, float)))[:, None]

    def error(self, ev, ca):
        return np.zeros((np.asarray(ev).size, 1))


def _obs(value, sigma):
    cov = np.zeros((len(FEATURE_NAMES),) * 2)
    cov[0, 0] = sigma ** 2
    return FeatureSet("flapping", "", {"period": value}, cov)


def test_posterior_of_a_closed_form_emulator_is_the_analytic_gaussian():
    emu, sigma = _Linear(), 0.1
    ev0 = 25.0
    obs = _obs(emu.A + emu.B * math.log(ev0), sigma)
    grid = np.exp(np.linspace(np.log(5), np.log(125), 4001))
    post = posterior_grid(emu, obs, ["period"], grid, np.array([0.01]))
    med, lo, hi = credible_interval(post.ev, post.ev_marginal, 0.9)
    sd = sigma / emu.B                                      # of log E_V
    assert math.log(med) == pytest.approx(math.log(ev0), abs=2e-3)
    assert math.log(hi) - math.log(ev0) == pytest.approx(1.6449 * sd, rel=0.01)
    assert math.log(ev0) - math.log(lo) == pytest.approx(1.6449 * sd, rel=0.01)


def test_likelihood_with_known_noise_gives_calibrated_coverage():
    emu, sigma = _Linear(), 0.2
    rng = np.random.default_rng(7)
    grid = np.exp(np.linspace(np.log(2), np.log(400), 1500))
    hits, n = 0, 300
    for _ in range(n):
        ev0 = math.exp(rng.uniform(math.log(10), math.log(80)))
        obs = _obs(emu.A + emu.B * math.log(ev0) + rng.normal(0, sigma), sigma)
        post = posterior_grid(emu, obs, ["period"], grid, np.array([0.01]))
        _, lo, hi = credible_interval(post.ev, post.ev_marginal, 0.9)
        hits += lo <= ev0 <= hi
    assert 0.85 <= hits / n <= 0.95          # binomial sd 0.017 at n = 300


def test_log_likelihood_adds_model_variance():
    ll0 = log_likelihood(np.array([1.0]), np.array([[0.01]]), np.array([[1.5]]),
                         np.array([[0.0]]))
    ll1 = log_likelihood(np.array([1.0]), np.array([[0.01]]), np.array([[1.5]]),
                         np.array([[0.24]]))
    assert ll0[0] == pytest.approx(-0.5 * 25 - math.log(0.1))
    assert ll1[0] == pytest.approx(-0.5 * 0.25 / 0.25 - 0.5 * math.log(0.25))


# --------------------------------------------------------------------------- end to end

def test_infer_recovers_ev_at_known_ca(fake):
    lib, design = fake
    res = infer(_record(20.0, 0.01), ca=0.01, library=lib, design=design, model_error_scale=1.0)
    assert res.regime == "flapping"
    assert res.ev_lo <= 20.0 <= res.ev_hi
    assert res.ev_hi / res.ev_lo < 2.0
    assert res.summary().startswith("E_V = ")


def test_joint_inference_reports_the_ridge_when_only_amplitude_and_period_move(fake):
    lib, design = fake
    res = infer(_record(20.0, 0.01), ca=None, library=lib, design=design,
                names=("a1",), model_error_scale=1.0)
    assert res.ca_free and res.posterior.density.shape[0] > 1
    assert "not separated" in res.identifiability and res.ridge


def test_a_flat_record_gives_the_flat_range(fake):
    lib, design = fake
    df = pd.DataFrame({"strain": np.arange(0, 100, 0.1), "a_kappa": 0.004, "ok": True})
    res = infer(df, ca=0.01, library=lib, design=design)
    assert res.regime == "flat" and res.posterior is None
    assert res.ev_lo == 0.0 and 10.0 < res.ev_hi < 12.0     # flat below the library's lowest
    assert "not flapping (flat): E_V <= 11" in res.summary()


def test_a_ca_off_the_grid_gets_its_row_on_demand(fake, monkeypatch):
    lib, design = fake
    calls = []

    def fake_run(s):
        calls.append(s)
        return _fake_record(s)

    monkeypatch.setattr(simlibrary, "run_entry", fake_run)
    res = infer(_record(20.0, 0.013), ca=0.013, library=lib, design=design,
                model_error_scale=1.0)
    assert len(calls) == len(design.ev_grid) and all(s.ca == 0.013 for s in calls)
    assert res.ev_lo <= 20.0 <= res.ev_hi and res.ca == 0.013


def test_physical_intervals_follow_the_definitions(fake):
    from sheetlab.infer import PhysicalConditions

    lib, design = fake
    cond = PhysicalConditions(radius_m=(11.4e-3, 0.0), shear_rate_per_s=(5.0, 0.0),
                              viscosity_pa_s=(1.0, 0.0))
    res = infer(_record(20.0, 0.01), ca=0.01, library=lib, design=design, conditions=cond,
                model_error_scale=1.0)
    kb = res.physical["bending_stiffness_n_m"]
    scale = 1.0 * 5.0 * 11.4e-3 ** 3
    assert kb["lo"] == pytest.approx(scale / res.ev_hi, rel=0.02)
    assert kb["hi"] == pytest.approx(scale / res.ev_lo, rel=0.02)


def test_infer_features_rejects_a_ca_outside_the_library(fake):
    lib, design = fake
    from sheetlab.infer import library_features

    table = library_features(lib.ensure(design.grid([0.01])), design, lib)
    with pytest.raises(ValueError, match="not in the library"):
        infer_features(features(np.arange(0, 100, 0.1), np.sin(np.arange(0, 100, 0.1) * 0.44)),
                       table, ca=0.05, model_error=None)


# --------------------------------------------------------------------------- bad tables

def test_series_from_table_reads_time_and_kappa_per_m():
    t = np.arange(0, 20, 0.01)
    df = pd.DataFrame({"time_s": t, "kappa_per_m": 50 * np.sin(t), "ok": True})
    x, y, _ = series_from_table(df, shear_rate_per_s=4.0, radius_m=0.01)
    assert x[-1] == pytest.approx(4.0 * t[-1]) and np.max(y) == pytest.approx(0.5, rel=1e-3)


@pytest.mark.parametrize("kind, words", [
    ("short", "too short"), ("flagged", "all 200 rows are flagged"),
    ("no_time", "no time column"), ("time_only", "shear rate"),
])
def test_bad_tables_are_one_line_and_exit_2(kind, words, tmp_path, capsys):
    t = np.arange(200) * 0.5
    df = pd.DataFrame({"strain": t, "a_kappa": np.sin(t * 0.44), "ok": True})
    if kind == "short":
        df = df.iloc[:40]
    elif kind == "flagged":
        df["ok"] = False
    elif kind == "no_time":
        df = df.drop(columns="strain")
    elif kind == "time_only":
        df = df.rename(columns={"strain": "time_s"})
    path = tmp_path / "k.csv"
    df.to_csv(path, index=False)
    code = main(["infer", str(path), "--out", str(tmp_path / "o"), "--library",
                 str(tmp_path / "lib"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err
    assert not (tmp_path / "o").exists() and not (tmp_path / "lib").exists()


@pytest.mark.parametrize("ca", ["0.01", "free"])
def test_cli_writes_table_summary_and_plot(ca, fake, tmp_path, capsys):
    lib, design = fake
    path = tmp_path / "k.csv"
    _record(20.0, 0.01).to_csv(path, index=False)
    out = tmp_path / "o"
    argv = ["infer", str(path), "--out", str(out), "--library", str(lib.root), "--n-rings", "4",
            "--check-n-rings", "5", "--t-end", "100", "--ev-grid",
            ",".join(f"{v:g}" for v in FAKE["ev_grid"]), "--model-error-scale", "1",
            "--save-every", "1", "--ca", ca]
    assert main([*argv, "--quiet"]) == 0
    line = capsys.readouterr().out
    assert line.startswith("sheetlab infer: E_V = ") and "(90 %)" in line
    post = pd.read_csv(out / "posterior.csv")
    assert {"ev", "ca", "posterior"} <= set(post.columns)
    assert post["posterior"].sum() == pytest.approx(1.0)
    assert (out / "infer.png").is_file() and (out / "summary.json").is_file()
