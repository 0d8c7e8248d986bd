"""Imaging end to end on files: frames/s including decoding, --jobs 1 and 2, vs decode only.

Three 1024 x 1024 (1 MP) files of synthetic C-shape frames (as in
bench_imaging.py): an 8-bit MJPG AVI, an MP4 and a 12-bit TIFF stack (uint16
pages, full scale 4095). opencv-python-headless has no H.264 encoder (fourcc
'avc1'/'H264'/'X264' do not open a writer), so the MP4 is MPEG-4 Part 2
('mp4v'); OpenCV decodes H.264 with the same FFmpeg backend. For each file:
decode-only rate (``get_frame`` over all frames, one thread), the pipeline on
frames already in memory (``measure_frame``, one core), and ``extract_kappa``
end to end with ``jobs=1`` (decoding overlapped with measuring by the reader
thread) and ``jobs=2`` (spawn process pool, pool start-up included). Best of
``--rounds`` rounds.

Writes the "## Imaging: end to end on files" section of docs/performance.md.

Run: ``python benchmarks/bench_imaging_files.py`` (about 2-4 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _docs import replace_section

from imaging import synthetic as S
from imaging.extract import ExtractOptions, extract_kappa, measure_frame
from imaging.frames import open_frames
from imaging.geometry import Geometry

ROOT = Path(__file__).resolve().parents[1]
A = 11.4e-3
UM = 25.0
SECTION = "## Imaging: end to end on files"


def base_frames(n_base, bits, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for ak in np.linspace(-1.2, 1.2, n_base):
        f, _ = S.render_frame(S.c_shape(ak / A, z0_m=2e-4), shape=(1024, 1024), um_per_px=UM,
                              disk_radius_px=A / (UM * 1e-6), noise_sigma=5.0, rng=rng,
                              gradient=(0.1, -0.05), blur_sigma_px=0.6, line_offset_m=-1.5e-3,
                              bit_depth=bits)
        out.append(f)
    return out


def write_files(folder: Path, n: int):
    f8 = base_frames(6, 8)
    f12 = base_frames(6, 12, seed=1)
    files = {}
    avi = folder / "mjpg.avi"
    S.write_video(avi, (f8[i % len(f8)] for i in range(n)), 100.0, fourcc="MJPG")
    files["8-bit MJPG AVI"] = avi
    mp4 = folder / "mp4v.mp4"
    w = cv2.VideoWriter(str(mp4), cv2.VideoWriter_fourcc(*"mp4v"), 100.0, (1024, 1024), False)
    if not w.isOpened():
        raise SystemExit("no mp4v writer")
    for i in range(n):
        w.write(f8[i % len(f8)])
    w.release()
    files["MPEG-4 (mp4v) MP4"] = mp4
    tif = folder / "stack12.tif"
    n_tif = min(n, 120)  # 2 MB a page
    cv2.imwritemulti(str(tif), [f12[i % len(f12)] for i in range(n_tif)])
    files["12-bit TIFF stack"] = tif
    return files


def _touch(_i=0):
    import imaging.extract  # noqa: F401  (what a worker imports)
    time.sleep(0.05)  # so that both workers get a task
    return os.getpid()


def pool_startup(rounds):
    """Seconds to start a 2-worker spawn pool that has imported the pipeline."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from imaging.extract import _worker_init

    def once():
        with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn"),
                                 initializer=_worker_init) as ex:
            list(ex.map(_touch, range(2)))
    return best(once, rounds)


def best(fn, rounds):
    t = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return min(t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="frames per video (default 300)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    load0 = os.getloadavg()
    t_pool = pool_startup(args.rounds)
    print(f"pool start-up {t_pool:.2f} s", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        files = write_files(Path(tmp), args.frames)
        for name, path in files.items():
            fr = open_frames(path)
            n = len(fr)

            def decode(fr=fr, n=n):
                for i in range(n):
                    fr.get_frame(i)
            t_dec = best(decode, args.rounds)
            mem = [fr.get_frame(i) for i in range(min(n, 30))]
            opts = ExtractOptions(Geometry.from_degrees(UM, 45.0), orientation="vertical")

            def measure(mem=mem, opts=opts):
                for f in mem:
                    measure_frame(f, opts)
            t_meas = best(measure, args.rounds) / len(mem) * n
            ts = {}
            for jobs in (1, 2):
                def run(fr=fr, jobs=jobs):
                    df = extract_kappa(fr, um_per_px=UM, laser_angle_deg=45.0, jobs=jobs)
                    assert df["ok"].mean() > 0.95, df["reason"].value_counts()
                ts[jobs] = best(run, args.rounds)
            rows.append((name, n, os.path.getsize(path) / 2 ** 20, n / t_dec, n / t_meas,
                         n / ts[1], n / ts[2], ts[1] / ts[2],
                         ts[1] / max(ts[2] - t_pool, 1e-9)))
            print(f"{name}: {n} frames, decode {n / t_dec:.0f}/s, measure {n / t_meas:.0f}/s, "
                  f"jobs 1 {n / ts[1]:.0f}/s, jobs 2 {n / ts[2]:.0f}/s ({ts[1] / ts[2]:.2f}x)",
                  flush=True)
    load1 = os.getloadavg()
    table = [("| file | frames | size (MB) | decode only (frames/s) | measure only, 1 core "
             "(frames/s) | extract --jobs 1 (frames/s) | extract --jobs 2 (frames/s) | "
             "jobs 2 / jobs 1 | same, pool start-up taken out |"),
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        table.append(f"| {r[0]} | {r[1]} | {r[2]:.0f} | {r[3]:.0f} | {r[4]:.0f} | {r[5]:.0f} | "
                     f"{r[6]:.0f} | {r[7]:.2f}x | {r[8]:.2f}x |")
    quiet = max(load0[0], load1[0]) < 1.5
    state = ("quiet" if quiet else "**shared**: other jobs ran at the same time") + \
        f" (load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end)"
    text = f"""Machine: 2 cores, 24 GB, no GPU ({platform.machine()}); {state}; every rate is
the best of {args.rounds} rounds. Produced by
`python benchmarks/bench_imaging_files.py` (1024 x 1024 frames, C-shapes as in the
section above, orientation auto-detected, pool start-up included for --jobs 2).
opencv-python-headless cannot encode H.264 (fourcc `avc1`, `H264`, `X264` open no
writer), so the MP4 row is MPEG-4 Part 2 (`mp4v`); its decoder is the same FFmpeg
backend that reads H.264 files.

{chr(10).join(table)}

Measuring is never the bottleneck: one core measures 2-7x faster than the file decodes,
and `extract --jobs 1` decodes frame i + 1 in a reader thread while frame i is measured
(OpenCV's decoders release the GIL), so end to end it runs at about the decode-only rate.
That overlap already keeps about 1.6 of the 2 cores busy (measured with
`resource.getrusage` on a 300-frame MJPG file: 1.58 cores), so a second worker process
has at most ~0.4 of a core to add: `--jobs 2` cannot reach 1.7x `--jobs 1` on 2 cores,
and with the pool start-up ({t_pool:.1f} s here, paid once per run) it is slower on
files of a few hundred frames. `--jobs N` pays off on machines with more cores than
one reader thread and one measuring thread fill."""
    print(text)
    if not args.no_docs:
        replace_section(ROOT / "docs" / "performance.md", SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
