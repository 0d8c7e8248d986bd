"""Start-up cost: ``sheetlab --version`` / ``--help`` and ``import sim`` / ``import imaging``.

Each command runs in a fresh interpreter ``--repeat`` times (best taken: the
development machine is shared). Writes the section "Start-up" of
docs/performance.md.

Run: ``python benchmarks/bench_startup.py [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _docs import replace_section  # noqa: E402  (benchmarks/ is the script's folder)

CASES = [
    ("sheetlab --version", ["-m", "sheetlab.cli", "--version"]),
    ("sheetlab --help", ["-m", "sheetlab.cli", "--help"]),
    ("import sim", ["-c", "import sim"]),
    ("import sim; sim.SheetModel (loads numba)", ["-c", "import sim; sim.SheetModel"]),
    ("import imaging", ["-c", "import imaging"]),
    ("python -c pass (interpreter alone)", ["-c", "pass"]),
]


def best_of(argv: list[str], repeat: int) -> float:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *argv], check=True, capture_output=True, env=env)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    rows = [(name, best_of(argv, args.repeat)) for name, argv in CASES]
    for name, t in rows:
        print(f"{name:45s} {1e3 * t:7.0f} ms")
    load = os.getloadavg()[0]
    table = "\n".join(f"| `{name}` | {1e3 * t:.0f} |" for name, t in rows)
    body = f"""Wall time of a fresh interpreter running each command, best of {args.repeat}
({platform.processor() or platform.machine()}, {os.cpu_count()} cores, shared: load average
{load:.1f} while measuring). `sheetlab --version` and `--help` import no numba, scipy or
OpenCV: the subcommands import their libraries inside `run`, and `sim` loads its modules
on first use. `python benchmarks/bench_startup.py` makes this table.

| command | best wall time (ms) |
|---|---:|
{table}
"""
    replace_section(ROOT / "docs" / "performance.md", "## Start-up", body)


if __name__ == "__main__":
    main()
