"""The conventions every subcommand follows (README, "Conventions").

For each subcommand, on tiny inputs: ``--quiet`` leaves stderr empty and stdout
one summary line ``sheetlab <command>: ...``; a second run without
``--overwrite`` exits 2 and leaves the first outputs byte-identical; a failure
while the outputs are being written (the flush before the rename fails, as on
a full disk) leaves no output and no temporary file.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from test_compare import write_exp_csv, write_sim_h5

from sheetlab import _atomic
from sheetlab.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "sheetlab" / "data" / "flapping_sample.avi"


def _case(name, tmp: Path, short_trajectory: Path):
    """``(argv, outputs)`` of a tiny, fast run of subcommand ``name`` writing under ``tmp``."""
    if name == "simulate":
        out = tmp / "run.h5"
        return (["simulate", "--ev", "20", "--n-rings", "3", "--t-end", "0.2", "--dt", "1e-3",
                 "--integrator", "rkc", "--tol", "1e-2", "--save-every", "0.1",
                 "--out", str(out)], [out])
    if name == "extract":
        out = tmp / "kappa.csv"
        return (["extract", str(SAMPLE), "--um-per-px", "50", "--laser-angle", "45",
                 "--stop", "4", "--out", str(out)], [out])
    if name == "compare":
        write_sim_h5(tmp / "sim.h5", t_end=40.0, n_rings=4)
        write_exp_csv(tmp / "exp.csv", n=160)
        out = tmp / "report"
        return (["compare", str(tmp / "exp.csv"), str(tmp / "sim.h5"), "--out", str(out)], [out])
    if name == "plot":
        out = tmp / "figs"
        return (["plot", str(short_trajectory), "--out", str(out)], [out])
    if name == "render":
        out = tmp / "cam.avi"
        return (["render", str(short_trajectory), "--out", str(out), "--size", "64",
                 "--um-per-px", "400"], [out, tmp / "cam_truth.csv"])
    if name == "sweep":
        out = tmp / "sweep.csv"
        return (["sweep", "--ev", "20", "--n-rings", "3", "--t-end", "0.5", "--save-every",
                 "0.25", "--tol", "1e-2", "--jobs", "1", "--out", str(out)], [out])
    if name == "calibrate":
        import cv2
        from test_imaging_calibration import _flat_target_frames

        heights = [0.0, 1.0, 2.0]
        d = tmp / "flat"
        d.mkdir()
        for i, f in enumerate(_flat_target_frames(heights, 0.78, 25.0, shape=(80, 120))):
            cv2.imwrite(str(d / f"h{i}.png"), f)
        out = tmp / "laser.json"
        return (["calibrate", "laser", str(d), "--heights-mm", "0,1,2", "--um-per-px", "25",
                 "--out", str(out)], [out])
    if name == "inspect":
        out = tmp / "frame.png"
        return (["inspect", str(SAMPLE), "--um-per-px", "50", "--laser-angle", "45",
                 "--frame", "1", "--out", str(out)], [out])
    if name == "stability":
        out = tmp / "stab"
        return (["stability", "--ev", "5", "--n-rings", "3", "--modes", "2", "--steps", "4",
                 "--out", str(out)], [out])
    if name == "demo":
        out = tmp / "demo"
        return (["demo", "--out", str(out), "--n-rings", "3", "--tol", "1e-2",
                 "--transient", "0.5"], [out])
    if name == "infer":
        from test_infer import FAKE, _record, fake_library

        from sheetlab.infer import LibraryDesign

        lib = fake_library(tmp / "lib", LibraryDesign(**FAKE), cas=[0.01])
        _record(20.0, 0.01).to_csv(tmp / "k.csv", index=False)
        out = tmp / "inferred"
        return (["infer", str(tmp / "k.csv"), "--out", str(out), "--library", str(lib.root),
                 "--n-rings", "4", "--check-n-rings", "5", "--t-end", "100", "--save-every",
                 "1", "--ev-grid", ",".join(f"{v:g}" for v in FAKE["ev_grid"])], [out])
    if name == "experiment":
        spec = tmp / "exp.toml"
        spec.write_text(f"""[footage]\npath = "{SAMPLE}"\nstop = 10\n[calibration]
um_per_px = 50.0\nlaser_angle_deg = 45.0\n[disk]\nradius_mm = 11.4\n[material]
young_kpa = 35.623\nthickness_um = 288.0\npoisson = 0.5\n[fluid]\nviscosity_pa_s = 1.0
[flow]\nshear_rate_per_s = 3.0\n[simulation]\nfidelity = "explicit"\nn_rings = 3
tol = 1e-2\ntransient = 0.5\n""")
        out = tmp / "exp_out"
        return (["experiment", str(spec), "--out", str(out)], [out])
    raise AssertionError(name)


COMMANDS = ["simulate", "extract", "compare", "plot", "render", "sweep", "demo", "calibrate",
            "inspect", "stability", "infer", "experiment"]
#: commands that write nothing (no --overwrite): argv of a tiny run
READ_ONLY = {"conditions": ["conditions", "--young-kpa", "370", "--thickness-um", "180+-5",
                            "--poisson", "0.5", "--radius-mm", "11.4", "--viscosity", "1",
                            "--shear-rate", "0.5"]}


def _snapshot(paths) -> dict:
    """Every output file's bytes (files inside output folders included)."""
    snap = {}
    for p in paths:
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        for f in files:
            snap[str(f)] = f.read_bytes()
    return snap


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if _atomic.TEMP_MARK in p.name)


def test_every_command_follows_the_conventions():
    from sheetlab.cli import COMMANDS as ALL

    assert sorted(ALL) == sorted(COMMANDS + list(READ_ONLY))


@pytest.mark.parametrize("name", READ_ONLY)
def test_read_only_commands_quiet_one_summary_line(name, capsys):
    assert main([*READ_ONLY[name], "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and cap.out.count("\n") == 1
    assert cap.out.startswith(f"sheetlab {name}: ")


@pytest.mark.parametrize("name", COMMANDS)
def test_quiet_summary_and_refusal_to_overwrite(name, tmp_path, short_trajectory, capsys):
    argv, outputs = _case(name, tmp_path, short_trajectory)
    assert main([*argv, "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert cap.out.count("\n") == 1 and cap.out.startswith(f"sheetlab {name}: ")
    assert all(p.exists() for p in outputs)
    first = _snapshot(outputs)
    assert first
    assert main([*argv, "--quiet"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.count("\n") == 1 and "--overwrite" in cap.err
    assert _snapshot(outputs) == first
    assert main([*argv, "--quiet", "--overwrite"]) == 0  # and --overwrite replaces them
    assert capsys.readouterr().err == ""
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("name", COMMANDS)
def test_failure_while_writing_leaves_nothing(name, tmp_path, short_trajectory, capsys,
                                              monkeypatch):
    argv, outputs = _case(name, tmp_path, short_trajectory)

    def disk_full(path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_atomic, "_fsync", disk_full)
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left" in err
    assert not any(p.exists() for p in outputs)
    assert _leftovers(tmp_path) == []


def test_overwrite_into_a_folder_replaces_only_the_commands_files(tmp_path, short_trajectory,
                                                                   capsys):
    """An input kept in the output folder survives ``plot --overwrite`` into that folder."""
    import shutil

    out = tmp_path / "figs"
    out.mkdir()
    traj = shutil.copy(short_trajectory, out / "mine.h5")
    before = (out / "mine.h5").read_bytes()
    (out / "snapshot.png").write_bytes(b"old")
    assert main(["plot", str(traj), "--out", str(out), "--quiet"]) == 2  # not empty
    assert main(["plot", str(traj), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert (out / "mine.h5").read_bytes() == before
    assert (out / "snapshot.png").read_bytes()[:4] == b"\x89PNG"
    assert _leftovers(tmp_path) == []
