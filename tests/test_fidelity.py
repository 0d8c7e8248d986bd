"""Fidelity per question: choices against the table, refusals, the choice recorded in outputs."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from sheetlab.cli import main
from sheetlab.fidelity import (
    QUANTITIES,
    NoFidelityEvidence,
    choose_fidelity,
    load_fidelity_table,
    validate_fidelity_table,
)
from sheetlab.sweep_spec import parse_sweep_spec

ROOT = Path(__file__).resolve().parents[1]


def _row(quantity, n, error, *, eps=0.4, tol=1e-3, precision="float64", evidence="runs x"):
    return dict(quantity=quantity, n_rings=n, eps_over_h=eps, tol=tol, precision=precision,
                error=error, conditions="E_V 47", reference="limit", evidence=evidence, note="")


TABLE = pd.DataFrame([
    _row("period", 8, 0.05), _row("period", 12, 0.03), _row("period", 16, 0.02),
    _row("period", 12, 0.025, tol=1e-4), _row("period", 12, 0.025, tol=1e-3, eps=0.3),
    _row("amplitude", 12, 0.08), _row("amplitude", 12, 0.08, precision="float32"),
    _row("regime", 8, 0.5), _row("regime", 12, 0.0),
    _row("threshold", np.nan, np.nan, evidence=""),
])


@pytest.mark.parametrize("quantity, accuracy, n, tol, eps, precision, error", [
    ("period", 0.06, 8, 1e-3, 0.4, "float64", 0.05),     # the cheapest that serves
    ("period", 0.05, 8, 1e-3, 0.4, "float64", 0.05),     # error == accuracy serves
    ("period", 0.04, 12, 1e-3, 0.3, "float64", 0.025),   # equal cost: the smaller error
    ("period", 0.026, 12, 1e-3, 0.3, "float64", 0.025),  # at equal mesh the loosest tol
    ("period", 0.021, 16, 1e-3, 0.4, "float64", 0.02),
    ("amplitude", 0.1, 12, 1e-3, 0.4, "float32", 0.08),  # then float32
    ("regime", 0.0, 12, 1e-3, 0.4, "float64", 0.0),
    ("regime", 0.5, 8, 1e-3, 0.4, "float64", 0.5),
])
def test_choice_is_the_cheapest_row_that_serves(quantity, accuracy, n, tol, eps, precision,
                                                 error):
    c = choose_fidelity(quantity, accuracy, table=TABLE)
    assert (c.n_rings, c.tol, c.eps_over_h, c.precision, c.error) == (n, tol, eps, precision,
                                                                      error)
    assert c.error <= accuracy and c.evidence == "runs x"


def test_eps_filter_and_refusals():
    assert choose_fidelity("period", 0.026, table=TABLE, eps_over_h=0.4).tol == 1e-4
    with pytest.raises(NoFidelityEvidence, match=r"best shown is 0.02 \(n_rings 16"):
        choose_fidelity("period", 0.01, table=TABLE)
    with pytest.raises(NoFidelityEvidence, match="no evidence for threshold"):
        choose_fidelity("threshold", 0.5, table=TABLE)
    with pytest.raises(NoFidelityEvidence, match="growth_rate"):
        choose_fidelity("growth_rate", 0.5, table=TABLE)
    for q, acc in (("period", 0.0), ("period", -1), ("period", float("nan")), ("regime", 2.0)):
        with pytest.raises(ValueError, match="accuracy"):
            choose_fidelity(q, acc, table=TABLE)
    with pytest.raises(ValueError, match="unknown quantity"):
        choose_fidelity("colour", 0.1, table=TABLE)


def test_table_validation():
    bad = TABLE.copy()
    bad.loc[0, "evidence"] = ""
    with pytest.raises(ValueError, match="evidence"):
        validate_fidelity_table(bad)
    with pytest.raises(ValueError, match="column"):
        validate_fidelity_table(TABLE.drop(columns="evidence"))
    with pytest.raises(ValueError, match="unknown quantity"):
        validate_fidelity_table(pd.concat([TABLE, pd.DataFrame([_row("speed", 8, 0.1)])]))


def test_packaged_table_is_the_results_table_and_covers_every_quantity():
    pkg = load_fidelity_table()
    assert set(pkg.quantity) == set(QUANTITIES)
    docs = ROOT / "docs" / "results" / "fidelity.csv"
    if docs.exists():
        pd.testing.assert_frame_equal(load_fidelity_table(docs), pkg)
    # the Floquet quantities have no evidence yet: auto refuses them
    for q in ("threshold", "growth_rate"):
        if pkg[pkg.quantity == q].error.isna().all():
            with pytest.raises(NoFidelityEvidence):
                choose_fidelity(q, 1.0)
    # every choosable row of the packaged table is what choose_fidelity returns at its error
    for _, r in pkg[pkg.error.notna()].iterrows():
        c = choose_fidelity(r.quantity, max(r.error, 1e-9))
        assert c.error <= max(r.error, 1e-9) and c.n_rings <= r.n_rings


def test_sweep_spec_fidelity_sets_the_cases(monkeypatch):
    import sheetlab.sweep_spec as ss

    monkeypatch.setattr(ss, "choose_fidelity",
                        lambda q, a, eps_over_h=None: choose_fidelity(q, a, table=TABLE,
                                                                      eps_over_h=eps_over_h))
    spec = parse_sweep_spec({"grid": {"ev": [10, 20], "t_end": 5.0},
                             "start": {"flat": {}},
                             "fidelity": {"quantity": "regime", "accuracy": 0.0}})
    cases = spec.cases()
    assert [c.n_rings for c in cases] == [12, 12] and all(c.tol == 1e-3 for c in cases)
    assert all(c.fidelity.startswith("auto: regime to 0 -> n_rings 12") for c in cases)
    assert "runs x" in cases[0].fidelity
    with pytest.raises(ValueError, match="cannot be combined"):
        parse_sweep_spec({"grid": {"ev": [10], "n_rings": 8}, "start": {"flat": {}},
                          "fidelity": {"quantity": "regime", "accuracy": 0.0}})
    with pytest.raises(ValueError, match="quantity and accuracy"):
        parse_sweep_spec({"grid": {"ev": [10]}, "start": {"flat": {}},
                          "fidelity": {"quantity": "regime"}})
    with pytest.raises(NoFidelityEvidence):
        parse_sweep_spec({"grid": {"ev": [10]}, "start": {"flat": {}},
                          "fidelity": {"quantity": "threshold", "accuracy": 0.5}})


def _fake_table(monkeypatch):
    import sheetlab.fidelity as fid

    t = TABLE.copy()
    t.loc[len(t)] = _row("period", 3, 0.04)      # a tiny mesh, so the CLI run is quick
    monkeypatch.setattr(fid, "_packaged_table", lambda: validate_fidelity_table(t))


def test_simulate_records_the_choice(tmp_path, capsys, monkeypatch):
    _fake_table(monkeypatch)
    out = tmp_path / "run.h5"
    code = main(["simulate", "--ev", "5", "--t-end", "0.2", "--save-every", "0.1", "--quiet",
                 "--fidelity", "auto", "--quantity", "period", "--accuracy", "0.045",
                 "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 0 and "fidelity auto: period to 0.045, shown 0.04" in cap.out
    with h5py.File(out) as f:
        a = dict(f.attrs)
        assert a["n_rings"] == 3 and a["fidelity_n_rings"] == 3
        assert a["fidelity_quantity"] == "period" and a["fidelity_error"] == 0.04
        assert a["fidelity_evidence"] == "runs x" and a["tol"] == 1e-3
        assert np.isclose(a["epsilon"], 0.4 * f["mesh"].attrs["spacing"])


@pytest.mark.parametrize("extra, word", [
    (["--quantity", "period", "--accuracy", "0.001"], "no evidence for period to 0.001"),
    (["--quantity", "threshold", "--accuracy", "0.5"], "no evidence for threshold"),
    (["--quantity", "period"], "needs --quantity and --accuracy"),
    (["--quantity", "period", "--accuracy", "0.1", "--n-rings", "4"], "--n-rings cannot"),
    (["--quantity", "period", "--accuracy", "0.1", "--tol", "1e-4"], "--tol cannot"),
])
def test_simulate_refuses_in_one_line(tmp_path, capsys, monkeypatch, extra, word):
    _fake_table(monkeypatch)
    out = tmp_path / "run.h5"
    code = main(["simulate", "--ev", "5", "--t-end", "0.2", "--quiet", "--fidelity", "auto",
                 *extra, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and word in err
    assert not out.exists()
    assert main(["simulate", "--ev", "5", "--quantity", "period", "--out", str(out)]) == 2


def test_sweep_and_stability_refuse_without_evidence(tmp_path, capsys, monkeypatch):
    _fake_table(monkeypatch)
    out = tmp_path / "t.csv"
    assert main(["sweep", "--ev", "5", "--fidelity", "auto", "--quantity", "threshold",
                 "--accuracy", "0.5", "--out", str(out), "--quiet"]) == 2
    assert "no evidence for threshold" in capsys.readouterr().err and not out.exists()
    assert main(["stability", "--ev", "20", "--fidelity", "auto", "--quantity", "growth_rate",
                 "--accuracy", "0.5", "--out", str(tmp_path / "st"), "--quiet"]) == 2
    assert "no evidence for growth_rate" in capsys.readouterr().err
    assert main(["stability", "--ev", "20", "--fidelity", "auto", "--quantity", "period",
                 "--accuracy", "0.5", "--out", str(tmp_path / "st"), "--quiet"]) == 2
    assert "threshold or growth_rate" in capsys.readouterr().err


def test_sweep_records_the_choice_per_row(tmp_path, capsys, monkeypatch):
    _fake_table(monkeypatch)
    import argparse

    from sheetlab.commands.sweep import _cases, add_parser

    sub = argparse.ArgumentParser().add_subparsers()
    p = add_parser(sub)
    args = p.parse_args(["--ev", "5,6", "--fidelity", "auto", "--quantity", "regime",
                         "--accuracy", "0", "--out", str(tmp_path / "t.csv")])
    cases = _cases(args)
    assert [c.n_rings for c in cases] == [12, 12]
    assert all("regime to 0 -> n_rings 12" in c.fidelity for c in cases)


def test_stability_records_the_choice(tmp_path, capsys, monkeypatch):
    import json

    import sheetlab.fidelity as fid

    t = TABLE.copy()
    t.loc[len(t)] = _row("threshold", 3, 0.3)
    monkeypatch.setattr(fid, "_packaged_table", lambda: validate_fidelity_table(t))
    out = tmp_path / "st"
    assert main(["stability", "--ev", "20", "--modes", "2", "--steps", "2", "--fidelity",
                 "auto", "--quantity", "threshold", "--accuracy", "0.5", "--out", str(out),
                 "--quiet"]) == 0
    assert "fidelity auto: n_rings 3 for threshold to 0.5 (shown 0.3)" in capsys.readouterr().out
    rec = json.loads((out / "fidelity.json").read_text())
    assert rec["fidelity_n_rings"] == 3 and rec["fidelity_evidence"] == "runs x"
    assert set(pd.read_csv(out / "stability.csv").n_rings) == {3}
