"""`sheetlab sweep`: the table it writes and its one-line errors."""

import pandas as pd
import pytest

from sheetlab.cli import main


def test_sweep_table_rows_follow_the_cases(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert main(["sweep", "--ev", "3,40", "--amplitude", "0.05,0.1", "--n-rings", "3",
                 "--t-end", "1", "--save-every", "0.25", "--jobs", "2", "--quiet",
                 "--out", str(out), "--plot"]) == 0
    t = pd.read_csv(out)
    assert list(zip(t["ev"], t["amplitude"])) == [(3, 0.05), (3, 0.1), (40, 0.05), (40, 0.1)]
    assert (t["status"] == "complete").all()
    # the C-shape's initial curvature 2 * amplitude bounds nothing at t = 1, but the
    # stiffer sheet (small E_V) must have relaxed more than the softer one
    assert t["a_kappa_y_final"][0] < t["a_kappa_y_final"][2]
    assert (tmp_path / "sweep.png").is_file()
    assert "4 cases, 4 complete" in capsys.readouterr().out


@pytest.mark.parametrize("argv, word", [
    (["--ev", "x"], "--ev"), (["--ev", "5", "--out", "s.txt"], ".csv"),
    (["--ev", "-5"], "ev"), (["--ev", "5", "--jobs", "0"], "--jobs"),
])
def test_sweep_bad_input(tmp_path, capsys, argv, word):
    args = ["sweep", *argv]
    if "--out" not in argv:
        args += ["--out", str(tmp_path / "s.csv")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]
    assert not (tmp_path / "s.csv").exists()


SPEC = """
[grid]
ev = {start = 10, stop = 40, num = 2}
n_rings = 3
t_end = 1.0
save_every = 0.25
[start.random]
seeds = [0, 1]
[start.c-shape]
dz0 = [0.05, 0.1]
"""


def test_spec_expands_to_the_product_of_axes_and_starts(tmp_path):
    from sheetlab.sweep_spec import load_sweep_spec

    p = tmp_path / "s.toml"
    p.write_text(SPEC)
    cases = load_sweep_spec(p).cases()
    got = [(c.ev, c.perturbation, c.amplitude, c.seed) for c in cases]
    assert got == [(ev, "random", 1e-4, 0) for ev in (10.0,)] + [(10.0, "random", 1e-4, 1),
                   (10.0, "c-shape", 0.05, 0), (10.0, "c-shape", 0.1, 0)] + \
        [(40.0, "random", 1e-4, 0), (40.0, "random", 1e-4, 1), (40.0, "c-shape", 0.05, 0),
         (40.0, "c-shape", 0.1, 0)]
    assert all(c.n_rings == 3 and c.t_end == 1.0 for c in cases)


@pytest.mark.parametrize("text, word", [
    ("[grid]\nev = [5]\nbanana = 1\n[start.flat]\n", "banana"),
    ("[grid]\nev = [5]\n[start.spiral]\n", "spiral"),
    ("[grid]\nev = [5]\n[start.random]\ndz0 = [0.1]\n", "dz0"),
    ("[grid]\nev = [5]\n[start.flat]\n[extra]\n", "extra"),
    ("[grid]\nev = [5]\n", "start"),
    ("[grid]\nev = [-5]\n[start.flat]\n", "ev"),
    ("[grid]\nev = [5]\nperturbation = 'flat'\n[start.flat]\n", "perturbation"),
    ("[grid\n", "TOML"),
])
def test_bad_spec_is_a_one_line_error(tmp_path, capsys, text, word):
    p = tmp_path / "s.toml"
    p.write_text(text)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]
    assert not (tmp_path / "o.csv").exists()


def test_spec_run_and_rerun_resumes(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SPEC)
    out = tmp_path / "o.csv"
    assert main(["sweep", str(p), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    first = pd.read_csv(out)
    assert len(first) == 8 and (first["status"] == "complete").all()
    assert "8 cases, 8 complete" in capsys.readouterr().out
    # an existing table is refused without --resume (or --overwrite)
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    # nothing left to do: the resumed run keeps every row as it was
    assert main(["sweep", str(p), "--out", str(out), "--quiet", "--resume"]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(out), first)
    assert main(["sweep", str(p), "--ev", "5", "--out", str(out), "--resume"]) == 2
    assert main(["sweep", str(p), "--scheduler", "banana", "--out", str(out), "--resume"]) == 2
    assert "--scheduler" in capsys.readouterr().err
