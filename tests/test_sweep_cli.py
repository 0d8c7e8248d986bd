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
