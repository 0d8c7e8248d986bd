"""Nothing lost, nothing half-written: a full disk (a file-size limit stands in for it,
set in a subprocess with SIGXFSZ ignored), two writers racing for one output, and
special files (FIFOs, devices, links to them) at an output path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sheetlab._atomic import atomic_dir, atomic_output, commit, temp_path
from sheetlab.errors import InputError, OutputExistsError

ROOT = Path(__file__).resolve().parents[1]

_LIMIT = """
import resource, signal
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
"""


def _run_limited(code: str, limit: int, cwd, *args) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", _LIMIT.format(limit=limit) + code, *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def _no_temps(folder: Path) -> None:
    assert not [p.name for p in folder.rglob(".*.part*")]


def test_simulate_on_a_full_disk_is_refused_by_its_estimate(tmp_path):
    res = _run_limited("from sheetlab.cli import entry; import sys; "
                       "sys.argv = ['sheetlab'] + sys.argv[1:]; entry()", 200_000, tmp_path,
                       "simulate", "--ev", "20", "--n-rings", "4", "--t-end", "20",
                       "--save-every", "0.05", "--out", "s.h5", "--quiet")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs up to" in lines[0] and "MB" in lines[0]
    assert not (tmp_path / "s.h5").exists()
    _no_temps(tmp_path)


_WRITER = """
import numpy as np
from sheetlab.trajectory_file import TrajectoryWriter, read_trajectory
from sim.mesh import disk_mesh
from sim.observables import observables
m = disk_mesh(6)
w = TrajectoryWriter("t.h5", m, {"ev": 47.0})
saved = 0
try:
    for i in range(100000):
        w.save(0.1 * i, m.points, observables(m.points, m))
        saved += 1
except OSError as exc:
    print("stopped:", exc)
w.close("failed", "disk full")
tr = read_trajectory("t.h5")
print("frames", saved, tr["t"].size, tr["attrs"]["status"])
"""


def test_a_trajectory_that_outgrows_the_disk_stops_with_a_valid_file(tmp_path):
    """The space check before each save stops the run while the closing writes still fit:
    the file is valid and holds every saved frame; no crash (HDF5 never hits the limit)."""
    res = _run_limited(_WRITER, 3_000_000, tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout.splitlines()
    assert out[0].startswith("stopped: no space left to save frame")
    _, saved, read, status = out[-1].split()
    assert int(saved) == int(read) > 10 and status == "failed"
    _no_temps(tmp_path)


_H5TABLE = """
import numpy as np
from sheetlab._atomic import atomic_output, hdf5_file
try:
    with atomic_output("k.h5") as tmp:
        with hdf5_file(tmp, name="k.h5") as f:
            g = f.create_group("kappa")
            for k in range(20):
                g.create_dataset(f"c{k}", data=np.arange(20000, dtype=float))
except OSError as exc:
    print("refused:", exc)
"""


def test_an_hdf5_table_on_a_full_disk_is_an_oserror_not_a_crash(tmp_path):
    res = _run_limited(_H5TABLE, 100_000, tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.startswith("refused: writing 'k.h5' failed (File too large")
    assert os.listdir(tmp_path) == []


_VIDEO = """
import numpy as np
from imaging.synthetic import write_video
from sheetlab._atomic import atomic_output, verify_video
frames = [np.random.default_rng(i).integers(0, 255, (128, 128), dtype=np.uint8)
          for i in range(30)]
try:
    with atomic_output("v.avi") as tmp:
        write_video(tmp, frames, 25.0)
        verify_video(tmp, len(frames), (128, 128), name="v.avi")
except OSError as exc:
    print("refused:", exc)
else:
    print("written")
"""


@pytest.mark.parametrize("limit, word", [(60_000, "refused: writing 'v.avi' failed: "),
                                         (10**8, "written")])
def test_a_truncated_video_is_never_committed(tmp_path, limit, word):
    """OpenCV's writer says nothing about a failed write; reading the frames back does."""
    res = _run_limited(_VIDEO, limit, tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.startswith(word), res.stdout
    assert (tmp_path / "v.avi").exists() == (word == "written")
    _no_temps(tmp_path)


# -- two writers, one output --------------------------------------------------------

def test_exclusive_commit_refuses_an_output_that_appeared_meanwhile(tmp_path):
    out = tmp_path / "a.csv"
    with pytest.raises(OutputExistsError, match="meanwhile"):
        with atomic_output(out, exclusive=True) as tmp:
            tmp.write_text("mine\n")
            out.write_text("theirs\n")      # the other writer got there first
    assert out.read_text() == "theirs\n"
    _no_temps(tmp_path)
    tmp = temp_path(tmp_path / "b.csv")
    tmp.write_text("x")
    (tmp_path / "b.csv").write_text("first")
    with pytest.raises(OutputExistsError):
        commit(tmp, tmp_path / "b.csv", exclusive=True)
    assert (tmp_path / "b.csv").read_text() == "first"


def test_two_trajectory_writers_on_one_output_cannot_both_succeed(tmp_path, tiny_mesh):
    from sheetlab.trajectory_file import TrajectoryWriter, read_trajectory
    from sim.observables import observables

    out = tmp_path / "t.h5"
    first = TrajectoryWriter(out, tiny_mesh, {"ev": 1.0})
    second = TrajectoryWriter(out, tiny_mesh, {"ev": 2.0})   # both checked before any save
    obs = observables(tiny_mesh.points, tiny_mesh)
    first.save(0.0, tiny_mesh.points, obs)
    with pytest.raises(OutputExistsError):
        second.save(0.0, tiny_mesh.points, obs)
    first.save(0.5, tiny_mesh.points, obs)
    first.close("complete")
    second.close("failed")
    tr = read_trajectory(out)
    assert tr["attrs"]["ev"] == 1.0 and tr["t"].size == 2
    _no_temps(tmp_path)


def test_two_simulate_runs_started_together_one_is_refused(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "sheetlab", "simulate", "--ev", "20", "--n-rings", "3",
           "--t-end", "2", "--save-every", "0.5", "--out", "s.h5", "--quiet"]
    procs = [subprocess.Popen(cmd + ["--seed", str(k)], cwd=tmp_path, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in (1, 2)]
    outs = [p.communicate(timeout=300) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], outs
    err = next(e for p, (_, e) in zip(procs, outs) if p.returncode == 2)
    assert len(err.strip().splitlines()) == 1 and "exists" in err
    _no_temps(tmp_path)


# -- special files ---------------------------------------------------------------------

def _specials(folder: Path, name: str) -> list[Path]:
    fifo = folder / f"fifo_{name}"
    os.mkfifo(fifo)
    link = folder / f"link_{name}"
    link.symlink_to(fifo)
    dev = folder / f"dev_{name}"
    dev.symlink_to("/dev/null")
    return [fifo, link, dev]


def test_special_files_are_refused_at_every_atomic_output(tmp_path):
    for p in _specials(tmp_path, "x.csv"):
        with pytest.raises(InputError, match="not a regular file"):
            with atomic_output(p) as tmp:
                tmp.write_text("x")
    assert (tmp_path / "fifo_x.csv").is_fifo()
    _no_temps(tmp_path)


def test_special_files_inside_an_output_folder_are_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "summary.json")
    (out / "report.png").symlink_to("/dev/null")
    with pytest.raises(InputError, match="not a regular file"):
        with atomic_dir(out) as tmp:
            (tmp / "summary.json").write_text("{}")
    with pytest.raises(InputError, match="not a regular file"):   # written by a writer in it
        with atomic_output(out / "report.png") as tmp:
            tmp.write_bytes(b"png")
    assert (out / "summary.json").is_fifo() and os.readlink(out / "report.png") == "/dev/null"
    _no_temps(tmp_path)


def test_an_overlay_is_never_written_over_a_fifo(tmp_path):
    from imaging.overlay import write_overlay

    os.mkfifo(tmp_path / "frame_000000.png")
    with pytest.raises(OSError, match="not a regular file"):
        write_overlay(tmp_path / "frame_000000.png", np.zeros((8, 8), np.uint8), None,
                      px_m=1e-4)
    assert (tmp_path / "frame_000000.png").is_fifo()
