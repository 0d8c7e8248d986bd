"""Ctrl-C and SIGTERM at any moment, and pool workers dying with their parent (issue 14).

Real processes: ``python -m sheetlab ...`` is started, signalled after a delay,
and its exit code, its stderr (one line, no traceback) and its folder (no
temporary file; a started trajectory says "interrupted") are checked.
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
