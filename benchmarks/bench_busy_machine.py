"""The default thread choice against ``--threads 1`` on a machine with other work.

Starts its own competing load (0, 1 and 2 busy processes: pure-Python spin
loops, one core each) and times ``sheetlab simulate`` with the default threads
and with ``--threads 1`` beside it, alternating the two, several rounds each;
reports the median wall time of every pair and the ratio default / one thread
into docs/performance.md ("Beside other work: the default against one thread").

The contract it checks: the default is never slower than ``--threads 1`` by more
than 10 % with one or two busy processes, and keeps its speed-up on an idle
machine (``sim.threads``: the Stokeslet evaluator does not try two threads while
the cores are busy with other work).

    nice -n 15 python benchmarks/bench_busy_machine.py            # the shipped case
    python benchmarks/bench_busy_machine.py --t-end 5 --rounds 1 --no-write   # a quick look

Run it on a machine with nothing else running: the competing load is the
benchmark's own. ``--cpus 0,1`` pins everything (the runs and the load) to those
cores, to stand in for a 2-core machine on a larger one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import publish

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "performance.md"
HEADING = "## Beside other work: the default against one thread"

SPIN = "import os\nwhile True:\n    pass\n"


def _busy(n: int, cpus: set[int] | None) -> list[subprocess.Popen]:
    procs = []
    for _ in range(n):
        p = subprocess.Popen([sys.executable, "-c", SPIN])
        if cpus:
            os.sched_setaffinity(p.pid, cpus)
        procs.append(p)
    return procs


def _simulate(args, threads: int | None, out: Path, cpus) -> float:
    cmd = [sys.executable, "-m", "sheetlab", "simulate", "--ev", str(args.ev), "--n-rings",
           str(args.n_rings), "--t-end", str(args.t_end), "--perturbation", "c-shape",
           "--amplitude", "0.1", "--out", str(out), "--overwrite", "--quiet"]
    if threads is not None:
        cmd += ["--threads", str(threads)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    if cpus:
        os.sched_setaffinity(p.pid, cpus)
    _, err = p.communicate()
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"simulate failed: {err.strip()}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ev", type=float, default=47.0)
    ap.add_argument("--n-rings", type=int, default=12)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--loads", default="0,1,2", help="busy processes to compete with")
    ap.add_argument("--cpus", default=None, help="pin to these cores, e.g. 0,1")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    cpus = {int(c) for c in args.cpus.split(",")} if args.cpus else None
    if cpus:
        os.sched_setaffinity(0, cpus)
    loads = [int(v) for v in args.loads.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.h5"
        _simulate(args, 1, out, cpus)     # compile and warm numba's cache once
        for n_busy in loads:
            busy = _busy(n_busy, cpus)
            try:
                time.sleep(0.5)
                times = {"default": [], "one": []}
                for r in range(args.rounds):   # alternate, and swap the order each round
                    order = ("default", "one") if r % 2 == 0 else ("one", "default")
                    for name in order:
                        times[name].append(_simulate(args, None if name == "default" else 1,
                                                     out, cpus))
            finally:
                for p in busy:
                    p.kill()
                    p.wait()
            d, o = statistics.median(times["default"]), statistics.median(times["one"])
            rows.append((n_busy, d, o, d / o, max(times["default"]) / o))
            print(f"{n_busy} busy: default {d:.2f} s, --threads 1 {o:.2f} s, ratio {d / o:.3f}",
                  flush=True)
    cores = len(cpus) if cpus else len(os.sched_getaffinity(0))
    lines = [
        f"`sheetlab simulate --ev {args.ev:g} --n-rings {args.n_rings} --t-end {args.t_end:g} "
        "--perturbation c-shape --amplitude 0.1` with the default threads and with "
        f"`--threads 1`, beside 0, 1 and 2 busy processes started by the benchmark, on "
        f"{cores} cores; median wall time (s, start-up included) of {args.rounds} "
        "alternated runs each.",
        "",
        "| busy processes | default (s) | `--threads 1` (s) | default / one thread "
        "| slowest default / one thread |",
        "|---:|---:|---:|---:|---:|",
        *[f"| {n} | {d:.2f} | {o:.2f} | {q:.3f} | {w:.3f} |" for n, d, o, q, w in rows],
        "",
        "The contract: the ratio at most 1.10 with one or two busy processes, below 1 idle. "
        "How: the Stokeslet evaluator reads the other work on its cores (`sim.threads."
        "CpuLoad`) and does not try two threads while fewer cores are idle than it has "
        "threads; it reads again before each timing probe and every 256 parallel calls.",
        "",
        "Regenerate: `nice -n 15 python benchmarks/bench_busy_machine.py` (on an otherwise "
        "idle machine; `--cpus 0,1` to stand in for a 2-core one).",
    ]
    publish(DOC, HEADING, "\n".join(lines), write=not args.no_write)


if __name__ == "__main__":
    main()
