"""`sheetlab demo` end to end on the bundled sample, at a coarse (fast) fidelity."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sheetlab.cli import main

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "sheetlab" / "data"
META = json.loads((DATA / "flapping_sample.json").read_text())


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    code = main(["demo", "--out", str(out), "--n-rings", "4", "--tol", "1e-2",
                 "--transient", "3", "--quiet"])
    return code, out


def test_demo_writes_its_outputs(demo):
    code, out = demo
    assert code == 0
    for name in ("report.png", "report.pdf", "summary.json", "kappa_experiment.csv",
                 "simulation.h5", "simulation_observables.png"):
        assert (out / name).is_file(), name


def test_demo_recovers_the_sample_ground_truth(demo):
    """The sample's known period (15.1 strain units) and kappa(t) come back from the video."""
    _, out = demo
    s = json.loads((out / "summary.json").read_text())
    assert s["conditions"]["ev"] == pytest.approx(47, rel=0.01)
    assert s["conditions"]["ca"] == pytest.approx(0.01, rel=0.01)
    pe = s["comparison"]["period_exp"]
    assert pe["ok"] and pe["period"] == pytest.approx(META["period_strain"], rel=0.005)
    exp = pd.read_csv(out / "kappa_experiment.csv")
    truth = pd.read_csv(DATA / META["truth"])
    ok = truth["ok"].to_numpy(bool)
    assert (exp["ok"].to_numpy(bool) == ok).all()
    # imaging error: against what a perfect camera reads with the same whole-line
    # parabola, within issue 3's budget (2% of a*kappa or 0.01, whichever is larger)
    line = truth["a_kappa_line"][ok].to_numpy()
    err = np.abs(exp["a_kappa"][ok].to_numpy() - line)
    assert (err <= np.maximum(0.02 * np.abs(line), 0.01)).all()
    # against the centre value (column a_kappa) the difference is in addition the
    # method's own bias on this saddle, a_kappa_line - a_kappa ~ -0.044 (a kappa)^3:
    # tests/test_imaging_cli.py derives it from the closed-form intersection curve


def test_demo_bad_sample_is_one_line_exit_2(tmp_path, capsys):
    assert main(["demo", "--sample", str(tmp_path / "nope.json"), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not found" in err
