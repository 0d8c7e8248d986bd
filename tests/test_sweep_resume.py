"""Sweeps survive being killed: the table on disk stays valid, a rerun resumes it to the
uninterrupted table, the pool's workers die with their parent, and Dask gives the
serial table."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from sheetlab.sweep import SweepCase, run_case, run_sweep
from sheetlab.sweep_spec import load_sweep_spec

ROOT = Path(__file__).resolve().parents[1]

SPEC = """
[grid]
ev = [3, 10, 20, 30, 40, 47, 55, 64]
n_rings = 4
t_end = 8.0
save_every = 0.25
integrator = "rkc"
tol = 1e-3
[start.c-shape]
dz0 = [0.1]
"""


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _table(path) -> pd.DataFrame:
    return pd.read_csv(path).drop(columns=["wall_s"])


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the workers")
def test_sigkill_leaves_a_valid_table_no_workers_and_resumes_to_the_full_table(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    cases = load_sweep_spec(spec).cases()
    out = tmp_path / "killed.csv"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "sheetlab", "sweep", str(spec), "--out", str(out),
           "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        n_rows = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists():
                n_rows = len(pd.read_csv(out))
                if n_rows >= 1:
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        workers = [p for p in _children(proc.pid) if _alive(p)]
        assert workers, "no worker processes found"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        t0 = time.monotonic()
        while any(_alive(p) for p in workers) and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers), "workers outlived their killed parent"
        assert time.monotonic() - t0 < 5
    finally:
        if proc.poll() is None:
            proc.kill()
    # the table on disk is whole: finished rows only, each a complete record
    killed = pd.read_csv(out)
    assert 1 <= len(killed) < len(cases)
    assert (killed["status"] == "complete").all() and killed["regime"].notna().all()
    # a SIGKILL mid-write may leave the killed writer's temporary file; the next writer
    # of the table removes it (its pid is dead)
    # resume: the same command with --resume runs only the rest
    done = subprocess.run([*cmd, "--resume"], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    resumed = pd.read_csv(out)
    assert not list(tmp_path.glob(".*.part*"))
    # the killed run's rows were kept, not redone (same wall time)
    m = resumed.merge(killed[["ev", "wall_s"]], on="ev", suffixes=("", "_k"))
    assert len(m) == len(killed) and (m["wall_s"] == m["wall_s_k"]).all()
    ref = tmp_path / "ref.csv"
    run_sweep(cases, max_workers=2, progress=False, csv_path=ref)
    pd.testing.assert_frame_equal(_table(out), _table(ref), check_exact=True)


def test_resume_skips_finished_rows_and_redoes_errors(tmp_path, monkeypatch):
    cases = [SweepCase(ev=ev, n_rings=3, t_end=1.0, save_every=0.25) for ev in (5.0, 30.0)]
    path = tmp_path / "t.csv"
    run_sweep(cases, max_workers=1, progress=False, csv_path=path)
    full = _table(path)
    # turn the second row into an error row, as a dead worker leaves it
    t = pd.read_csv(path)
    t.loc[1, "status"] = "error: BrokenProcessPool: a worker died"
    t.to_csv(path, index=False)
    calls = []
    import sheetlab.sweep as sweep

    class Serial:
        def submit(self, fn, case):
            import concurrent.futures as cf

            calls.append(case)
            f = cf.Future()
            f.set_result(fn(case))
            return f

    again = run_sweep(cases, executor=Serial(), progress=False, csv_path=path, resume=True)
    assert calls == [cases[1]]                 # only the error row was redone
    assert again.loc[1, "status"] == "complete"
    pd.testing.assert_frame_equal(_table(path), full, check_exact=True)
    assert sweep.FINISHED == ("complete", "blew-up")


def test_resume_refuses_a_table_that_is_not_a_sweep(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a sweep table"):
        run_sweep([SweepCase(ev=5.0, n_rings=3, t_end=1.0, save_every=0.25)], progress=False,
                  csv_path=p, resume=True)


def test_dask_local_cluster_gives_the_serial_table():
    pytest.importorskip("distributed")
    from sheetlab.sweep import dask_executor

    cases = [SweepCase(ev=ev, perturbation=p, amplitude=0.05, seed=s, n_rings=3, t_end=1.0,
                       save_every=0.25)
             for ev in (10.0, 47.0) for p, s in (("c-shape", 0), ("random", 3))]
    serial = pd.DataFrame.from_records([run_case(c) for c in cases]).drop(columns=["wall_s"])
    with dask_executor("local", n_workers=2) as ex:
        table = run_sweep(cases, executor=ex, progress=False)
    table = table.drop(columns=["wall_s"])
    pd.testing.assert_frame_equal(table, serial[table.columns], check_exact=True,
                                  check_dtype=False)
    assert table.loc[0, "delta_z"] != table.loc[1, "delta_z"]


def test_bad_scheduler_is_a_value_error():
    from sheetlab.sweep import dask_executor

    with pytest.raises(ValueError, match="scheduler"), dask_executor("banana"):
        pass
