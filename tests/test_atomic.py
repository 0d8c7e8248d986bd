"""The atomic writer cleans up after writers that were killed outright."""

from __future__ import annotations

import subprocess
import sys

from sheetlab._atomic import atomic_output, remove_stale_temps


def test_stale_temp_of_a_dead_writer_is_removed_and_a_live_ones_kept(tmp_path):
    out = tmp_path / "table.csv"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    stale = tmp_path / f".table.{int(dead.stdout)}.part.csv"
    stale.write_text("half a tab")
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        running = tmp_path / f".table.{live.pid}.part.csv"
        running.write_text("being written")
        other = tmp_path / ".other.123.part.csv"  # another output's temporary file
        other.write_text("x")
        with atomic_output(out) as tmp:
            tmp.write_text("a,b\n1,2\n")
        assert out.read_text() == "a,b\n1,2\n"
        assert not stale.exists() and running.exists() and other.exists()
        assert remove_stale_temps(out) == []
    finally:
        live.kill()
        live.wait()
