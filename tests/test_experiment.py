"""The experiment file and its pipeline: parsing, resume by stage keys, end to end on the
bundled sample (cheapest settings), and the demo as a shell over it."""

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sheetlab.cli import main
from sheetlab.errors import InputError
from sheetlab.experiment_spec import load_experiment, parse_experiment
from sheetlab.pipeline import run_experiment

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "sheetlab" / "data"
SAMPLE = DATA / "flapping_sample.avi"
META = json.loads((DATA / "flapping_sample.json").read_text())

CHEAP = """
[footage]
path = "{video}"
stop = 30

[calibration]
um_per_px = 50.0
laser_angle_deg = 45.0

[disk]
radius_mm = "11.4+-0.1"

[material]
young_kpa = 35.623
thickness_um = "288+-3"
poisson = 0.5

[fluid]
viscosity_pa_s = 1.0
density_kg_m3 = {density}

[flow]
shear_rate_per_s = "3.0+-0.03"

[analysis]
t_min = {t_min}

[simulation]
fidelity = "explicit"
n_rings = 4
tol = 1e-2
transient = 1.0
"""


def write_spec(path, *, video=SAMPLE, density=1200.0, t_min=0.0):
    path.write_text(CHEAP.format(video=video, density=density, t_min=t_min))
    return path


def base_tables(video=SAMPLE):
    return {"footage": {"path": str(video)}, "disk": {"radius_mm": 11.4},
            "material": {"young_kpa": 35.6, "thickness_um": 288.0, "poisson": 0.5},
            "fluid": {"viscosity_pa_s": 1.0}, "flow": {"shear_rate_per_s": 3.0}}


# --------------------------------------------------------------------------- parsing

def test_the_bundled_example_parses():
    spec = load_experiment(ROOT / "data_samples" / "flapping_sample_experiment.toml")
    assert spec.footage.path == SAMPLE.resolve()
    assert spec.disk.radius_mm.value == 11.4 and spec.disk.radius_mm.err == 0.1
    assert spec.simulation.resolved() == {"fidelity": "demo", "n_rings": 8, "tol": 1e-3}
    d = spec.as_dict()
    assert d["flow"]["shear_rate_per_s"] == [3.0, 0.03] and d["simulation"]["fidelity"] == "demo"


@pytest.mark.parametrize("change, match", [
    (lambda t: t.update(extra={}), r"unknown table \[extra\]"),
    (lambda t: t["disk"].update(diameter_mm=3.0), r"unknown key 'diameter_mm' in \[disk\]"),
    (lambda t: t["flow"].update(shear_rate_per_s="fast"), r"\[flow\] shear_rate_per_s"),
    (lambda t: t["footage"].update(start="0"), r"\[footage\] start must be an integer"),
    (lambda t: t["footage"].update(path="nope.avi"), r"\[footage\] path: .*not found"),
    (lambda t: t.pop("flow"), r"missing table \[flow\]"),
    (lambda t: t["material"].pop("poisson"), r"\[material\] needs"),
    (lambda t: t.update(simulation={"n_rings": 6}), "need fidelity"),
    (lambda t: t.update(simulation={"fidelity": "explicit"}), "needs n_rings and tol"),
    (lambda t: t.update(simulation={"fidelity": "auto"}), "fidelity must be one of"),
    (lambda t: t.update(analysis={"t_min": 5.0, "t_max": 1.0}), "must be below t_max"),
    (lambda t: t.update(calibration={"laser_angle_deg": 45.0, "tan_alpha": 1.0}), "one of"),
    (lambda t: t["disk"].update(radius_mm=-1.0), r"radius_mm must be > 0"),
])
def test_bad_spec_names_the_problem(tmp_path, change, match):
    tables = base_tables()
    change(tables)
    with pytest.raises(InputError, match=match):
        parse_experiment(tables, source=tmp_path / "e.toml")


@pytest.mark.parametrize("text, match", [
    ("[footage]\npath = 'x.avi'\n[disk]\nradius_mm = 1\n", "missing table [fluid]"),
    ("not toml = = 1", "not valid TOML"),
    ("[footage]\npath = '{video}'\n[disk]\nradius_mm = 1\n[fluid]\nviscosity_pa_s = 1\n"
     "[flow]\nshear_rate_per_s = 1\n[material]\nyoung_kpa = 1\nthickness_um = 1\n"
     "poisson = 0.5\nfoo = 2\n", "unknown key 'foo' in [material]"),
])
def test_cli_bad_spec_one_line_exit_2(tmp_path, capsys, text, match):
    (tmp_path / "e.toml").write_text(text.format(video=SAMPLE))
    assert main(["experiment", str(tmp_path / "e.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err
    assert not (tmp_path / "o").exists()
    assert main(["experiment", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err


# --------------------------------------------------------------------------- the pipeline

@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """The bundled sample's first 30 frames at the cheapest fidelity, once."""
    d = tmp_path_factory.mktemp("exp")
    spec = write_spec(d / "e.toml")
    res = run_experiment(spec, d / "out", resume=True)
    return d, spec, res


def test_end_to_end_on_the_bundled_sample(first_run):
    d, _, res = first_run
    out = d / "out"
    assert res.ran == ("extract", "conditions", "simulate", "measure", "compare")
    for name in ("report.png", "report.pdf", "summary.json", "kappa_experiment.csv",
                 "kappa_simulation.csv", "simulation.h5", "simulation_observables.png"):
        assert (out / name).is_file(), name
    s = json.loads((out / "summary.json").read_text())
    # every setting is recorded, with its uncertainty
    assert s["experiment"]["flow"]["shear_rate_per_s"] == [3.0, 0.03]
    assert s["experiment"]["simulation"]["n_rings"] == 4
    assert s["simulation"]["fidelity"] == "explicit" and s["simulation"]["n_rings"] == 4
    # the sample's E_V = 47 with its propagated error: 3 x 1 % (a) (+) 3 x 1.04 % (h) (+) 1 %
    ev = s["conditions_uncertain"]["quantities"]["ev"]
    assert ev["value"] == pytest.approx(47.0, rel=0.01)
    assert ev["err"] / ev["value"] == pytest.approx(
        np.sqrt((3 * 0.1 / 11.4) ** 2 + (3 * 3 / 288) ** 2 + 0.01 ** 2), rel=1e-3)
    # the experiment's table: the sample's ground truth within the imaging budget
    exp = pd.read_csv(out / "kappa_experiment.csv")
    truth = pd.read_csv(DATA / META["truth"]).iloc[:30]
    assert len(exp) == 30
    np.testing.assert_allclose(exp["strain"], truth["strain"], atol=1e-9)
    ok = exp["ok"].to_numpy(bool) & truth["ok"].to_numpy(bool)
    line = truth["a_kappa_line"][ok].to_numpy()
    assert (np.abs(exp["a_kappa"][ok] - line) <= np.maximum(0.02 * np.abs(line), 0.01)).all()
    assert (exp["a_kappa_err"][ok] > 0).all()
    # the simulation's clock starts after the transient
    sim = pd.read_csv(out / "kappa_simulation.csv")
    assert sim["strain"].min() == pytest.approx(0.0, abs=1e-9)


def test_resume_reuses_every_stage(first_run):
    d, spec, _ = first_run
    again = run_experiment(spec, d / "out", resume=True)
    assert again.ran == ()
    assert [s.key for s in again.stages] == \
        [s.key for s in first_run[2].stages]


def test_a_changed_setting_reruns_only_downstream(first_run):
    d, _, res = first_run
    # the analysis window: only the comparison
    r1 = run_experiment(write_spec(d / "e1.toml", t_min=2.0), d / "out", resume=True)
    assert r1.ran == ("compare",)
    assert r1.comparison.window_strain[0] == 2.0
    # the density changes Re, not E_V or Ca: conditions and compare run, the
    # simulation (keyed by E_V, Ca and the fidelity) is reused
    r2 = run_experiment(write_spec(d / "e2.toml", density=1000.0), d / "out", resume=True)
    assert r2.ran == ("conditions", "compare")
    assert r2.stage("simulate").key == res.stage("simulate").key
    assert r2.conditions.reynolds.value == pytest.approx(
        res.conditions.reynolds.value * 1000 / 1200, rel=1e-12)


def test_cli_experiment_resume_and_refusal(first_run, tmp_path, capsys):
    d, spec, _ = first_run
    out = tmp_path / "o"
    shutil.copytree(d / "out", out)
    assert main(["experiment", str(spec), "--out", str(out), "--resume", "--quiet"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("sheetlab experiment: ") and "stages run: none" in line
    assert main(["experiment", str(spec), "--out", str(out), "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_demo_sample_without_truth(tmp_path, first_run, capsys):
    """A sample description without a `truth` key runs (it failed with "Invalid name ''")."""
    meta = {k: v for k, v in META.items() if k != "truth"}
    meta["video"] = str(SAMPLE)
    (tmp_path / "my.json").write_text(json.dumps(meta))
    from sheetlab.pipeline import sample_experiment

    spec = sample_experiment(tmp_path / "my.json", n_rings=4, tol=1e-2, transient=1.0, stop=30)
    assert spec.footage.path == SAMPLE.resolve()
    assert spec.simulation.resolved() == {"fidelity": "explicit", "n_rings": 4, "tol": 1e-2}
    # the same settings as the first run's (apart from the uncertainties): its stages
    # are reused where the keys agree, so the demo's shell is cheap to run here
    res = run_experiment(spec, first_run[0] / "out", resume=True)
    assert res.stage("extract").key == first_run[2].stage("extract").key
    assert not res.stage("extract").ran


def test_demo_bad_sample_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "s.json").write_text(json.dumps({"video": "v.avi"}))
    assert main(["demo", "--sample", str(tmp_path / "s.json"), "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "lacks" in err
