"""Coverage of ``sheetlab.infer`` on synthetic experiments with known E_V and Ca.

Truths: (a) the four mesh-check runs at n_rings 12 (finer than the library's 8:
E_V 18, 33 at Ca 0.01; E_V 24 at Ca 0.005, 0.02), each at record lengths of
60, 100 and 150 strain units; (b) n_rings 8 library runs (E_V 14-46, all three
Ca), one record length each. In every case the truth's (E_V, Ca) point is left
out of the library, so its E_V is off the library's grid (the nearest library
E_V are 12-20 % away). Each record is measured like the paper's experiment
(disk a = 11.4 mm, E 370 kPa, h 180 um, glycerol 1 Pa s: the shear rate follows
from E_V; a camera frame every 0.01 s, 25 um/px, laser 45 degrees, noise 3 grey
levels):

1. the laser reading of the simulated mesh (imaging's parabola fit) at the
   saved frames (0.25 strain apart), interpolated to the camera's frame times;
2. ``N_RENDER`` frames of each fine-mesh truth drawn by
   :func:`imaging.synthetic.render_frame` at 1024 x 1024 px and measured by
   :func:`imaging.extract.extract_kappa`; their errors against the laser reading
   (and the share of flagged frames) are pooled and resampled onto every camera
   frame of every record (rendering every frame would take hours on the shared
   2 cores).

The joint posterior over (E_V, Ca) (``ca=None``, the library's Ca 0.005-0.02)
is computed for two model errors, scale 1 (the n_rings 8 vs 12 difference: the
error against a truth at n_rings 12) and scale 3 (the default: the error
against the continuum), on the full library and on every other E_V of it (the
first answer). Resumable: one row per case in docs/results/infer_coverage.csv;
simulations cached in the library.

Usage::

    nice -n 15 python benchmarks/infer_coverage.py --library out/simlibrary --cases 24
    python benchmarks/infer_coverage.py --report     # the docs table from the CSV
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sheetlab.conditions import PAPER_FLUID, PAPER_MATERIAL, shear_rate_for_ev  # noqa: E402
from sheetlab.features import FEATURE_NAMES, FeatureSet, features  # noqa: E402
from sheetlab.infer import (  # noqa: E402
    DEFAULT_FEATURES,
    LibraryDesign,
    infer_features,
    library_features,
    model_error_from_pairs,
)
from sheetlab.simlibrary import RunSettings, SimLibrary  # noqa: E402

TABLE = ROOT / "docs" / "results" / "infer_coverage.csv"
LIBRARY_TABLE = ROOT / "docs" / "results" / "infer_library.csv"
N_RENDER = 3
FRAME_S = 0.01
UM_PER_PX = 25.0
LENGTHS = (60.0, 100.0, 150.0)


def cases(n: int) -> list[dict]:
    """Fine-mesh truths first (the mesh checks, n_rings 12, at 3 record lengths), then
    n_rings 8 library runs left out of the library, cycling the lengths; ``n`` in all."""
    d = LibraryDesign()
    out = []
    for ev, ca in d.mesh_checks:
        for length in LENGTHS:
            out.append({"ev": ev, "ca": ca, "n_rings": d.check_n_rings, "length": length})
    inner = [(e, c) for c in d.ca_grid for e in d.ev_grid if 14 <= e <= 46]
    rng = np.random.default_rng(2026)
    for j, k in enumerate(rng.permutation(len(inner))):
        ev, ca = inner[k]
        out.append({"ev": ev, "ca": ca, "n_rings": d.n_rings, "length": LENGTHS[j % 3]})
    out = out[:n]
    for i, c in enumerate(out):
        c.update(case=i, seed=100 + i)
    return out


def truth_settings(c: dict) -> RunSettings:
    return LibraryDesign().settings(c["ev"], c["ca"], c["n_rings"])


def _render_errors(entry, lib, idx, rng):
    """Imaging errors (extract - laser reading) on frames ``idx`` of an entry, and flags."""
    from imaging.extract import extract_kappa
    from imaging.frames import ArrayFrames
    from imaging.synthetic import render_frame
    from sim.laser import mesh_surface

    a_m = PAPER_MATERIAL.radius_m
    size = 1024
    r_px = a_m / (UM_PER_PX * 1e-6)
    frames = []
    tri = np.asarray(entry.triangles, dtype=np.int64)
    for i in idx:
        xyz = np.asarray(entry.points[i], dtype=np.float64)
        c = (xyz[entry.centre, 0], xyz[entry.centre, 1])
        height, inside = mesh_surface(xyz, tri, scale=a_m, centre=c)
        f, _ = render_frame(height, shape=(size, size), um_per_px=UM_PER_PX,
                            disk_centre_px=(size / 2 - 0.5 + c[0] * r_px,
                                            size / 2 - 0.5 + c[1] * r_px),
                            disk_mask=inside, laser_angle_deg=45.0, line_offset_m=-c[0] * a_m,
                            line_sigma_px=1.5, line_peak=300.0, disk_level=18.0,
                            background_level=140.0, background_line_peak=50.0,
                            background_z_m=-0.4 * a_m, blur_sigma_px=0.5, noise_sigma=3.0,
                            rng=rng)
        frames.append(f)
    # the rendered mesh's piecewise-linear line is not a parabola at |a kappa| ~ 1
    # (rms ~2 px): the fit-quality limit is raised so those frames are measured
    df = extract_kappa(ArrayFrames(np.array(frames), fps=1.0), um_per_px=UM_PER_PX,
                       laser_angle_deg=45.0, radius_m=a_m, max_rms_px=5.0)
    xs, ks = lib.laser(entry)
    truth = np.interp(entry.t[idx], xs, ks)
    ok = df["ok"].to_numpy(bool)
    return (df["a_kappa"].to_numpy(float) - truth)[ok], 1.0 - ok.mean()


def imaging_errors(lib: SimLibrary, design: LibraryDesign) -> tuple[np.ndarray, float]:
    """Imaging errors on ``N_RENDER`` rendered frames of each fine-mesh truth, pooled."""
    errs, flags = [], []
    for i, (ev, ca) in enumerate(design.mesh_checks):
        entry = lib.get(design.settings(ev, ca, design.check_n_rings))
        rng = np.random.default_rng(900 + i)
        late = np.flatnonzero(entry.t >= 50.0)
        idx = np.sort(rng.choice(late, size=N_RENDER, replace=False))
        e, f = _render_errors(entry, lib, idx, rng)
        errs.append(e)
        flags.append(f)
        print(f"imaging: E_V {ev:g} Ca {ca:g}: {e.size} ok of {N_RENDER}, errors "
              f"{np.round(e, 4)}", file=sys.stderr, flush=True)
    return np.concatenate(errs), float(np.mean(flags))


def measure_case(c: dict, lib: SimLibrary, err: np.ndarray, flagged: float):
    """The record of case ``c``: the last ``length`` strain units of its run at the
    camera's frame times, plus resampled imaging errors; flagged frames dropped."""
    entry = lib.get(truth_settings(c))
    rng = np.random.default_rng(c["seed"])
    gd = shear_rate_for_ev(PAPER_MATERIAL, PAPER_FLUID, c["ev"])
    step = gd * FRAME_S
    xs, ks = lib.laser(entry)
    t0 = xs[-1] - c["length"]
    tf = t0 + np.arange(0.0, c["length"], step)
    y = np.interp(tf, xs, ks) + rng.choice(err, size=tf.size, replace=True)
    keep = rng.random(y.size) >= flagged
    info = {"shear_rate": gd, "strain_per_frame": step, "n_frames": int(keep.sum()),
            "sim_wall_s": entry.wall_s}
    return tf[keep], y[keep], info


def library_tables(lib: SimLibrary, design: LibraryDesign, progress=True):
    grid = design.grid(design.ca_grid)
    checks = [s for pair in design.checks() for s in pair]
    entries = lib.ensure(grid + checks, max_workers=2, progress=progress)
    tab = library_features(entries[:len(grid)], design, lib)
    chk = library_features(entries[len(grid):], design, lib)
    tab["wall_s"] = [e.wall_s for e in entries[:len(grid)]]
    chk["wall_s"] = [e.wall_s for e in entries[len(grid):]]
    return tab, chk


def posterior_row(obs: FeatureSet, tab, chk, scale, *, half=False):
    me = model_error_from_pairs(chk.iloc[0::2].reset_index(drop=True),
                                chk.iloc[1::2].reset_index(drop=True), scale=scale)
    t = tab
    if half:  # every other E_V of the library: the first answer
        evs = sorted(set(tab["ev"]))
        t = tab[tab["ev"].isin(evs[::2] + [evs[-1]])]
    return infer_features(obs, t, ca=None, model_error=me, names=DEFAULT_FEATURES)


def run(args):
    lib = SimLibrary(args.library)
    design = LibraryDesign()
    tab, chk = library_tables(lib, design)
    LIBRARY_TABLE.parent.mkdir(parents=True, exist_ok=True)
    pd.concat([tab, chk]).drop(columns=["key"]).to_csv(LIBRARY_TABLE, index=False)
    cs = cases(args.cases)
    done = pd.read_csv(TABLE) if TABLE.exists() else pd.DataFrame()
    have = set(done["case"]) if len(done) else set()
    todo = [c for c in cs if c["case"] not in have]
    lib.ensure([truth_settings(c) for c in todo], max_workers=args.jobs, progress=True)
    rows = done.to_dict("records") if len(done) else []
    if todo:
        err, flagged = imaging_errors(lib, design)
    for c in todo:
        t0 = time.perf_counter()
        x, y, info = measure_case(c, lib, err, flagged)
        info.update(n_rendered=err.size, imaging_err_rms=float(np.sqrt(np.mean(err ** 2))),
                    imaging_err_mean=float(np.mean(err)), flagged_share=flagged)
        obs = features(x, y, rng=c["seed"])
        row = {**c, **info, "regime": obs.regime}
        # the truth's (E_V, Ca) is left out of the library: E_V off the library's grid
        t_lib = tab[~(np.isclose(tab["ev"], c["ev"]) & np.isclose(tab["ca"], c["ca"]))]
        for scale in (1.0, 3.0):
            for half in (False, True):
                tag = f"s{scale:g}" + ("_half" if half else "")
                if obs.regime != "flapping":
                    continue
                r = posterior_row(obs, t_lib, chk, scale, half=half)
                row.update({f"{tag}_ev": r.ev, f"{tag}_ev_lo": r.ev_lo, f"{tag}_ev_hi": r.ev_hi,
                            f"{tag}_ca": r.ca, f"{tag}_ca_lo": r.ca_lo, f"{tag}_ca_hi": r.ca_hi,
                            f"{tag}_ident": r.identifiability})
        row["infer_wall_s"] = time.perf_counter() - t0
        rows.append(row)
        pd.DataFrame(rows).to_csv(TABLE, index=False)
        print(f"case {c['case']}: E_V {c['ev']:g} Ca {c['ca']:g} L {c['length']:g} -> "
              f"{row.get('s1_ev', float('nan')):.3g} [{row.get('s1_ev_lo', float('nan')):.3g}, "
              f"{row.get('s1_ev_hi', float('nan')):.3g}]", file=sys.stderr, flush=True)


def paper_case(tab, chk, scale=3.0, period=15.1, period_err=0.1):
    """The paper's experiment: only its period (15.1) and material are published."""
    from sheetlab.conditions import conditions

    nf = len(FEATURE_NAMES)
    cov = np.zeros((nf, nf))
    cov[0, 0] = period_err ** 2
    obs = FeatureSet("flapping", "", {"period": period}, cov)
    me = model_error_from_pairs(chk.iloc[0::2].reset_index(drop=True),
                                chk.iloc[1::2].reset_index(drop=True), scale=scale)
    r = infer_features(obs, tab, ca=None, model_error=me, names=("period",))
    gd = shear_rate_for_ev(PAPER_MATERIAL, PAPER_FLUID, 47.0)
    cond = conditions(PAPER_MATERIAL, PAPER_FLUID, gd, re_max=np.inf)
    return r, cond


def report(lib_path: str) -> str:
    """Markdown: coverage, width and bias per model-error setting, the cost, the paper's case."""
    df = pd.read_csv(TABLE)
    tab = pd.read_csv(LIBRARY_TABLE)
    lines = [f"{len(df)} cases ({(df['regime'] == 'flapping').sum()} flapping records).", "",
             "| model error | library | E_V in 90 % interval | Ca in 90 % interval | median "
             "width hi/lo (E_V) | median bias ln(E_V est / true) | median \\|bias\\| |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for scale in (1, 3):
        for half in (False, True):
            tag = f"s{scale}" + ("_half" if half else "")
            if f"{tag}_ev" not in df:
                continue
            d = df.dropna(subset=[f"{tag}_ev"])
            hit = ((d[f"{tag}_ev_lo"] <= d["ev"]) & (d["ev"] <= d[f"{tag}_ev_hi"])).mean()
            hitc = ((d[f"{tag}_ca_lo"] <= d["ca"]) & (d["ca"] <= d[f"{tag}_ca_hi"])).mean()
            width = np.median(d[f"{tag}_ev_hi"] / d[f"{tag}_ev_lo"])
            bias = np.log(d[f"{tag}_ev"] / d["ev"])
            lines.append(f"| scale {scale} | {'every other E_V' if half else 'full'} | "
                         f"{hit:.0%} ({int(round(hit * len(d)))}/{len(d)}) | {hitc:.0%} | "
                         f"{width:.2f} | {np.median(bias):+.3f} | {np.median(np.abs(bias)):.3f} |")
    tab = tab.drop_duplicates(subset=["ev", "ca", "n_rings"])
    base = tab[tab["n_rings"] == 8]
    fine = tab[tab["n_rings"] != 8]
    lines += ["", f"Library: {len(base)} runs at n_rings 8 ({base['wall_s'].sum() / 60:.0f} "
              f"minutes of run time, median {base['wall_s'].median():.0f} s a run), mesh checks: "
              f"{len(fine)} runs at n_rings 12 ({fine['wall_s'].sum() / 60:.0f} minutes). "
              f"Per case (features, 4 posteriors on 400 x 60 grids): median "
              f"{df['infer_wall_s'].median():.0f} s; imaging: {int(df['n_rendered'].iloc[0])} "
              f"rendered frames, error rms {df['imaging_err_rms'].iloc[0]:.4f}, mean "
              f"{df['imaging_err_mean'].iloc[0]:+.4f}, flagged {df['flagged_share'].iloc[0]:.0%}."]
    return "\n".join(lines)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library", default=str(ROOT / "out" / "simlibrary"))
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--report", action="store_true", help="print the docs table from the CSV")
    ap.add_argument("--paper", action="store_true", help="the paper's experiment (period only)")
    args = ap.parse_args()
    if args.report:
        print(report(args.library))
    elif args.paper:
        tab, chk = library_tables(SimLibrary(args.library), LibraryDesign(), progress=False)
        for scale in (1.0, 3.0):
            r, cond = paper_case(tab, chk, scale=scale)
            print(f"model error scale {scale:g}: {r.summary()}")
        print(f"paper material at E_V 47: shear rate {cond.shear_rate_per_s:.3g} 1/s, "
              f"Ca {cond.ca:.3g}, Ca/E_V {cond.ca / cond.ev:.3g}")
    else:
        run(args)
