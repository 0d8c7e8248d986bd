"""Ctrl-C and SIGTERM at any moment, and pool workers dying with their parent (issue 14).

Real processes: ``python -m sheetlab ...`` is started, signalled after a delay,
and its exit code, its stderr (one line, no traceback) and its folder (no
temporary file; a started trajectory says "interrupted") are checked.
Tests that signal at a chosen moment are marked ``timing`` (out of the default
run: on a loaded machine the moment may fall elsewhere, e.g. before Python has
run any of sheetlab's code); ``python -m pytest -m timing tests/test_signals.py``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sheetlab" / "data" / "flapping_sample.avi"
#: a run of ten seconds or more on a tiny mesh (Euler, 200,000 steps of 49 nodes)
LONG_SIM = ["simulate", "--ev", "20", "--n-rings", "3", "--t-end", "20", "--dt", "1e-4",
            "--integrator", "euler", "--save-every", "0.05", "--quiet"]


def _start(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "sheetlab", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _descendants(pid: int) -> set[int]:
    """All live descendants of ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(d))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated")])
@pytest.mark.timing
@pytest.mark.parametrize("delay", [0.3, 2.5])  # start-up (imports); the run
def test_signal_one_line_exit_code_no_temp(tmp_path, sig, code, word, delay):
    p = _start([*LONG_SIM, "--out", "run.h5"], tmp_path)
    time.sleep(delay)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert "Traceback" not in err
    assert err.strip().splitlines() == [f"sheetlab simulate: {word}"]
    names = os.listdir(tmp_path)
    assert not [n for n in names if ".part" in n or n.startswith(".sheetlab-probe")], names
    if names:  # the first frame was saved: a valid file that says so
        assert names == ["run.h5"]
        with h5py.File(tmp_path / "run.h5") as f:
            assert f.attrs["status"] == "interrupted"
            assert f.attrs["n_saved"] >= 1


@pytest.mark.timing
def test_extract_workers_die_with_a_killed_parent(tmp_path):
    p = _start(["extract", str(SAMPLE), "--um-per-px", "50", "--laser-angle", "45",
                "--jobs", "2", "--quiet", "--out", "k.csv"], tmp_path)
    workers: set[int] = set()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30 and len(workers) < 2:  # wait for the pool
        workers = _descendants(p.pid)
        time.sleep(0.1)
    assert len(workers) >= 2, "the pool did not start"
    time.sleep(1.0)  # workers initialised, measuring
    p.kill()  # SIGKILL: no clean-up in the parent at all
    p.communicate(timeout=10)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10 and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "workers outlived their parent"


@pytest.mark.timing
def test_ctrl_c_to_the_process_group_of_extract_jobs_2(tmp_path):
    """A terminal's Ctrl-C reaches the parent and its workers: one line, exit 130, no
    worker traceback, no worker left, no output."""
    import cv2

    video = tmp_path / "long.avi"  # the sample four times over: a run of several seconds
    cap = cv2.VideoCapture(str(SAMPLE))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 50, (w, h))
    for _ in range(4):
        for f in frames:
            vw.write(f)
    vw.release()
    run = tmp_path / "run"
    run.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "sheetlab", "extract", str(video),
                          "--um-per-px", "50", "--laser-angle", "45", "--jobs", "2", "--quiet",
                          "--out", "k.csv"], cwd=run, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.monotonic()  # the workers exist, then have started measuring
    while len(_descendants(p.pid)) < 2 and time.monotonic() - t0 < 30:
        time.sleep(0.02)
    time.sleep(1.5)
    workers = _descendants(p.pid)
    assert p.poll() is None, "the run ended before the Ctrl-C"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["sheetlab extract: interrupted"]
    assert os.listdir(run) == []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10 and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)]


def _pool_started(pid: int) -> bool:
    """Whether ``pid`` has started a spawn worker (its children, from /proc)."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            kids = fh.read().split()
    except OSError:
        return False
    for k in kids:
        try:
            with open(f"/proc/{k}/cmdline", "rb") as fh:
                if b"spawn_main" in fh.read():
                    return True
        except OSError:
            continue
    return False


def _session_alive(sid: int) -> list[int]:
    """Live processes of process group ``sid`` (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z" and int(fields[2]) == sid:
            out.append(int(d))
    return out


@pytest.mark.timing
def test_ctrl_c_while_extract_jobs_2_starts(tmp_path):
    """Ctrl-C to the process group while ``extract --jobs 2`` starts (its own imports,
    the pool's workers being started, the workers' imports): one line, exit 130, no
    traceback of the parent or of a worker, no file, no process left. Timing-dependent
    by nature: the contract must hold at every moment tried."""
    moments = [("start", 0.1), ("start", 0.3), ("start", 0.6),  # after the command starts
               ("pool", 0.0), ("pool", 0.03), ("pool", 0.15)]  # after its first worker exists
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for ref, delay in moments:
        run = tmp_path / f"{ref}-{delay}"
        run.mkdir()
        p = subprocess.Popen([sys.executable, "-m", "sheetlab", "extract", str(SAMPLE),
                              "--um-per-px", "50", "--laser-angle", "45", "--jobs", "2",
                              "--quiet", "--out", "k.csv"], cwd=run, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
        t0 = time.monotonic()
        if ref == "pool":
            while not _pool_started(p.pid) and p.poll() is None and time.monotonic() - t0 < 30:
                pass  # no sleep: the first worker's start is the moment aimed at
            t0 = time.monotonic()
        time.sleep(max(delay - (time.monotonic() - t0), 0.0))
        assert p.poll() is None, f"the run ended before the Ctrl-C ({ref} + {delay} s)"
        os.killpg(p.pid, signal.SIGINT)
        try:
            _, err = p.communicate(timeout=60)
        finally:
            if p.poll() is None or _session_alive(p.pid):
                os.killpg(p.pid, signal.SIGKILL)
        where = f"Ctrl-C at {ref} + {delay} s"
        assert p.returncode == 130, (where, err)
        assert "Traceback" not in err, (where, err)
        assert err.strip().splitlines() == ["sheetlab extract: interrupted"], (where, err)
        assert os.listdir(run) == [], where
        t1 = time.monotonic()
        while time.monotonic() - t1 < 10 and _session_alive(p.pid):
            time.sleep(0.05)
        assert not _session_alive(p.pid), f"{where}: a process outlived the run"


def test_signals_deferred_until_the_pool_is_started():
    """SIGINT and SIGTERM inside the block act on leaving it, through the handlers that
    were in place; the handlers are back afterwards."""
    from imaging._pool import _signals_deferred

    got = []

    def on_term(signum, frame):
        got.append(signum)

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        for order in ((signal.SIGTERM, signal.SIGINT, signal.SIGINT),
                      (signal.SIGINT, signal.SIGTERM)):   # SIGTERM acts even when second
            got.clear()
            reached = False
            with pytest.raises(KeyboardInterrupt):
                with _signals_deferred():
                    for sig in order:
                        signal.raise_signal(sig)
                    assert got == []
                    reached = True
            assert reached  # nothing was raised inside the block
            assert got == [signal.SIGTERM]
            assert signal.getsignal(signal.SIGTERM) is on_term
            assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, old)


def test_pool_workers_are_terminated_on_an_error():
    """An exception in the parent stops the workers at once, not after their task."""
    import multiprocessing as mp

    from imaging._pool import run_in_pool

    def fail(i, result):
        raise RuntimeError("stop")

    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="stop"):  # the first (short) task ends the run
        run_in_pool(time.sleep, [(0.0,), (60.0,), (60.0,)], jobs=2, on_result=fail)
    while time.monotonic() - t0 < 30 and mp.active_children():
        time.sleep(0.05)
    assert not mp.active_children(), "a worker went on with its task"


def test_pool_workers_start_with_ctrl_c_blocked():
    """Each worker's main thread (where tasks run) has SIGINT blocked from its start; the
    parent's mask is as before."""
    from imaging._pool import run_in_pool

    before = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    masks = {}
    run_in_pool(signal.pthread_sigmask, [(signal.SIG_BLOCK, ())] * 4, jobs=2,
                on_result=masks.__setitem__)
    assert sorted(masks) == [0, 1, 2, 3]
    assert all(signal.SIGINT in m for m in masks.values()), masks
    assert signal.pthread_sigmask(signal.SIG_BLOCK, ()) == before


_SWEEP_SCRIPT = """
import sys
from sheetlab.sweep import SweepCase, run_sweep
fast = dict(n_rings=3, integrator="euler", tol=None, dt=1e-3, save_every=0.5)
cases = [SweepCase(ev=47.0, t_end=1.0, **fast)] + \\
        [SweepCase(ev=20.0 + k, t_end=5000.0, dt=1e-4, n_rings=3, integrator="euler", tol=None,
                   save_every=0.5) for k in range(3)]
run_sweep(cases, max_workers=2, progress=False, csv_path=sys.argv[1])
"""


@pytest.mark.timing
def test_a_stopped_sweep_ends_within_2_s_and_keeps_its_finished_rows(tmp_path):
    """Ctrl-C while cases are in flight: the workers are terminated (not waited for), the
    process ends within 2 s, the table holds the finished row, and no worker is left."""
    import pandas as pd

    csv = tmp_path / "t.csv"
    p = subprocess.Popen([sys.executable, "-c", _SWEEP_SCRIPT, str(csv)], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while not csv.exists() and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert csv.exists(), p.communicate()
    workers = _descendants(p.pid)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=30)
    assert time.monotonic() - t0 < 2.0
    table = pd.read_csv(csv)
    assert list(table["status"]) == ["complete"] and table["ev"].tolist() == [47.0]
    time.sleep(1.0)
    assert not [w for w in workers if _alive(w)]
    assert not list(tmp_path.glob(".*.part*"))
