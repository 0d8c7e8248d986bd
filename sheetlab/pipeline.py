"""The one-call path from a video to a comparison report.

:func:`run_experiment` takes an :class:`~sheetlab.experiment_spec.ExperimentSpec`
(:func:`~sheetlab.experiment_spec.load_experiment` reads one from TOML) and runs

1. **extract**: the footage -> kappa(t) table in physical units (``imaging``);
2. **conditions**: material, fluid, disk and flow -> E_V, Ca, Re with their
   uncertainties (:func:`sheetlab.conditions.estimate_conditions`), and the
   table's ``a_kappa`` and ``strain`` columns from the radius and shear rate;
3. **simulate**: the matching disk at the spec's fidelity (``"demo"``: the
   documented choice, n_rings 8 and RKC tol 1e-3, docs/results.md "Fidelity"),
   C-shape start, run ``transient`` strain units beyond the experiment's span;
4. **measure**: the simulation cut by the same laser sheet and fitted as the
   camera's line is (:func:`sheetlab.compare.load_sim_kappa`), its clock
   started after the transient;
5. **compare**: period, amplitude and their ratios with errors, in the
   analysis window (:func:`sheetlab.compare.compare`);
6. **report**: ``report.png``/``.pdf``, ``simulation_observables.png``,
   ``summary.json`` (every setting, every stage's key, the results), and the
   kappa tables and trajectory at the top of *out_dir*.

Each stage's product is kept in ``out_dir/stages/<stage>-<key>/``, where the
key is a hash of the settings the stage depends on (its own and its inputs'
keys), written all at once (a stage folder is complete or absent). With
``resume=True`` a stage whose key has a folder is reused, so a rerun resumes
and a changed setting reruns only the stages downstream of it.

Imaging is called in one place, :func:`_measure_video`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .experiment_spec import ExperimentSpec, load_experiment, parse_experiment
from .render import Rendering, render_trajectory, write_rendering

__all__ = ["run_experiment", "ExperimentResult", "StageRun", "load_experiment",
           "parse_experiment", "render_trajectory", "write_rendering", "Rendering",
           "STAGES", "resolve_calibration", "sample_experiment"]

#: The stages in order.
STAGES = ("extract", "conditions", "simulate", "measure", "compare")
#: Bump when a stage's product changes meaning (old caches are then not reused).
_CACHE_VERSION = 1


@dataclass(frozen=True)
class StageRun:
    """One stage of a run: its key, where its product is, and whether it ran."""

    name: str
    key: str
    folder: Path
    ran: bool
    wall_s: float


@dataclass(frozen=True)
class ExperimentResult:
    """What :func:`run_experiment` made.

    Attributes
    ----------
    comparison : sheetlab.compare.Comparison
    conditions : sheetlab.conditions.ConditionsEstimate
    stages : tuple of StageRun
        In :data:`STAGES` order.
    out_dir : Path
    summary : dict
        The content of ``summary.json``.
    """

    comparison: object
    conditions: object
    stages: tuple[StageRun, ...]
    out_dir: Path
    summary: dict = field(repr=False)

    def stage(self, name: str) -> StageRun:
        return next(s for s in self.stages if s.name == name)

    @property
    def ran(self) -> tuple[str, ...]:
        """Names of the stages that ran (not reused)."""
        return tuple(s.name for s in self.stages if s.ran)

    def table(self, which: str = "experiment") -> pd.DataFrame:
        """The kappa table of ``"experiment"`` or ``"simulation"``."""
        name = {"experiment": "kappa_experiment.csv", "simulation": "kappa_simulation.csv"}
        return pd.read_csv(self.out_dir / name[which])


# --------------------------------------------------------------------------- imaging

def _measure_video(path: Path, *, fps, um_per_px, laser_angle_deg, tan_alpha, camera,
                   roi, disk_px, no_disk, channel, method, fit, line_sigma_px, orientation,
                   flip_sign, start, stop, jobs, progress) -> pd.DataFrame:
    """The footage -> kappa table in physical units: the pipeline's one call into imaging
    (:func:`imaging.extract_kappa` with a :class:`imaging.geometry.Geometry` read from the
    calibration files and an :class:`imaging.options.ExtractOptions`)."""
    from imaging import extract_kappa, open_frames
    from imaging.geometry import Geometry
    from imaging.options import ExtractOptions
    from imaging.roi import Roi

    frames = open_frames(str(path), fps=fps, channel=channel)
    if stop is not None:
        stop = min(stop, len(frames))
    if start >= len(frames):
        raise ValueError(f"the footage's start frame {start} is past its last "
                         f"({len(frames)} frames)")
    geometry = Geometry.from_files(camera=None if camera is None else str(camera),
                                   um_per_px=um_per_px, laser_angle_deg=laser_angle_deg,
                                   tan_alpha=tan_alpha, flip_sign=flip_sign,
                                   no_disk=no_disk)
    options = ExtractOptions(method=method, line_sigma_px=line_sigma_px,
                             orientation=orientation, fit_method=fit, disk_px=disk_px,
                             roi=None if roi is None else Roi(*roi), no_disk=no_disk)
    return extract_kappa(frames, geometry, options, start=start, stop=stop, jobs=jobs,
                         progress=progress)


def resolve_calibration(spec: ExperimentSpec) -> dict:
    """The scales the extraction uses: the spec's, else the footage's sidecar's.

    Returns ``um_per_px``, ``laser_angle_deg``, ``tan_alpha`` (one of the two
    set), ``fps`` (None: the file's) and ``from_sidecar`` (the keys taken from it).
    """
    from .sidecar import read_sidecar

    cal = spec.calibration
    out = {"um_per_px": cal.um_per_px, "laser_angle_deg": cal.laser_angle_deg,
           "tan_alpha": cal.tan_alpha, "fps": spec.footage.fps, "from_sidecar": []}
    if cal.laser is not None:
        from imaging.calibration import read_laser_file

        out["tan_alpha"] = float(read_laser_file(str(cal.laser)).tan_alpha)
    no_laser = out["laser_angle_deg"] is None and out["tan_alpha"] is None
    if out["um_per_px"] is None or no_laser or out["fps"] is None:
        side = read_sidecar(spec.footage.path)
        if side is not None:
            for k in ("um_per_px", "fps"):
                if out[k] is None and k in side:
                    out[k] = float(side[k])
                    out["from_sidecar"].append(k)
            if no_laser:
                for k in ("laser_angle_deg", "tan_alpha"):
                    if k in side:
                        out[k] = float(side[k])
                        out["from_sidecar"].append(k)
                        break
    if out["um_per_px"] is None:
        raise ValueError("[calibration] um_per_px is missing (and the footage has no sidecar "
                         "that gives it)")
    if out["laser_angle_deg"] is None and out["tan_alpha"] is None:
        raise ValueError("[calibration] needs laser_angle_deg, tan_alpha or laser (and the "
                         "footage has no sidecar that gives it)")
    return out


def _laser_angle(cal: dict) -> float:
    if cal["laser_angle_deg"] is not None:
        return float(cal["laser_angle_deg"])
    return math.degrees(math.atan(cal["tan_alpha"]))


# --------------------------------------------------------------------------- stages

def _key(settings: dict) -> str:
    text = json.dumps({"v": _CACHE_VERSION, **settings}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _file_id(p: Path) -> dict:
    """A file's identity for a cache key: path, size, modification time."""
    st = p.stat()
    return {"path": str(p), "size": st.st_size, "mtime_ns": st.st_mtime_ns}


class _Runner:
    def __init__(self, out_dir: Path, resume: bool, log: Callable[[str], None]):
        self.root = out_dir / "stages"
        self.root.mkdir(parents=True, exist_ok=True)
        self.resume = resume
        self.log = log
        self.runs: list[StageRun] = []

    def stage(self, name: str, settings: dict, build: Callable[[Path], None]) -> StageRun:
        from ._atomic import atomic_dir

        key = _key(settings)
        folder = self.root / f"{name}-{key}"
        t0 = time.perf_counter()
        done = (folder / "settings.json").is_file()
        if done and self.resume:
            self.log(f"{name}: reused ({folder.name})")
            run = StageRun(name, key, folder, False, 0.0)
        else:
            if folder.exists():
                shutil.rmtree(folder)
            with atomic_dir(folder) as tmp:
                build(tmp)
                (tmp / "settings.json").write_text(
                    json.dumps(settings, indent=1, sort_keys=True, default=str) + "\n")
            run = StageRun(name, key, folder, True, time.perf_counter() - t0)
            self.log(f"{name}: done in {run.wall_s:.1f} s ({folder.name})")
        self.runs.append(run)
        return run


def _conditions_kwargs(spec: ExperimentSpec) -> dict:
    m = spec.material
    kw = {"radius_m": spec.disk.radius_mm.scaled(1e-3),
          "viscosity_pa_s": spec.fluid.viscosity_pa_s,
          "shear_rate_per_s": spec.flow.shear_rate_per_s}
    if spec.fluid.density_kg_m3 is not None:
        kw["density_kg_m3"] = spec.fluid.density_kg_m3
    if m.young_kpa is not None:
        kw.update(young_pa=m.young_kpa.scaled(1e3), thickness_m=m.thickness_um.scaled(1e-6),
                  poisson=m.poisson)
    else:
        kw.update(bending_stiffness_n_m=m.bending_stiffness_n_m,
                  shear_modulus_n_per_m=m.shear_modulus_n_per_m)
    return kw


def _with_physics(df: pd.DataFrame, radius_m: float, shear_rate: float) -> pd.DataFrame:
    """``strain`` and ``a_kappa`` (and ``a_kappa_err``) columns from a and gamma_dot."""
    df = df.copy()
    df["strain"] = shear_rate * pd.to_numeric(df["time_s"], errors="coerce")
    df["a_kappa"] = radius_m * pd.to_numeric(df["kappa_per_m"], errors="coerce")
    df["a_kappa_err"] = radius_m * pd.to_numeric(df["kappa_err_per_m"], errors="coerce")
    return df


def _link_or_copy(src: Path, dst: Path) -> None:
    from ._atomic import atomic_output

    with atomic_output(dst) as tmp:
        try:
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)


def run_experiment(spec: ExperimentSpec | str | os.PathLike, out_dir: str | os.PathLike, *,
                   resume: bool = True, progress: bool = False,
                   log: Callable[[str], None] | None = None) -> ExperimentResult:
    """Footage -> kappa table -> conditions -> matching simulation -> comparison -> report.

    Parameters
    ----------
    spec : ExperimentSpec or path-like
        The experiment (a path is read with :func:`load_experiment`).
    out_dir : path-like
        Folder for the stages' products and the report (created).
    resume : bool
        Reuse the stages whose settings are unchanged (default); False reruns all.
    progress : bool
        Progress bars on stderr.
    log : callable, optional
        Receives one line per stage (e.g. ``print`` to stderr).

    Returns
    -------
    ExperimentResult

    Raises
    ------
    ValueError
        Bad settings or footage (one line, naming the setting).
    sim.errors.SimulationBlowup
        The matching simulation blew up.
    """
    from . import __version__
    from ._atomic import write_json_atomic
    from .compare import compare, load_sim_kappa
    from .conditions import estimate_conditions

    if not isinstance(spec, ExperimentSpec):
        spec = load_experiment(spec)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runner = _Runner(out, resume, log or (lambda s: None))
    cal = resolve_calibration(spec)
    fp, an, sm = spec.footage, spec.analysis, spec.simulation

    # 1. extract ------------------------------------------------------------------------
    ex_settings = {
        "footage": _file_id(fp.path) if fp.path.is_file() else {"path": str(fp.path)},
        "start": fp.start, "stop": fp.stop, "fps": cal["fps"], "um_per_px": cal["um_per_px"],
        "laser_angle_deg": cal["laser_angle_deg"], "tan_alpha": cal["tan_alpha"],
        "camera": None if spec.calibration.camera is None
        else _file_id(spec.calibration.camera),
        "roi": spec.roi.rect, "disk_px": spec.roi.disk, "no_disk": spec.roi.no_disk,
        **{k: getattr(an, k) for k in ("channel", "method", "fit", "line_sigma_px",
                                       "orientation", "flip_sign")}}

    def do_extract(d: Path):
        df = _measure_video(fp.path, fps=cal["fps"], um_per_px=cal["um_per_px"],
                            laser_angle_deg=cal["laser_angle_deg"],
                            tan_alpha=None if cal["laser_angle_deg"] is not None
                            else cal["tan_alpha"],
                            camera=spec.calibration.camera, roi=spec.roi.rect,
                            disk_px=spec.roi.disk, no_disk=spec.roi.no_disk,
                            channel=an.channel, method=an.method, fit=an.fit,
                            line_sigma_px=an.line_sigma_px, orientation=an.orientation,
                            flip_sign=an.flip_sign, start=fp.start, stop=fp.stop,
                            jobs=an.jobs, progress=progress)
        df.to_csv(d / "kappa.csv", index=False)

    s_ex = runner.stage("extract", ex_settings, do_extract)

    # 2. conditions ---------------------------------------------------------------------
    ckw = _conditions_kwargs(spec)
    co_settings = {"extract": s_ex.key,
                   **{k: [v.value, v.err] for k, v in ckw.items()}}

    def do_conditions(d: Path):
        res = estimate_conditions(**ckw, seed=0)
        (d / "conditions.json").write_text(json.dumps(res.to_dict(), indent=1) + "\n")
        raw = pd.read_csv(s_ex.folder / "kappa.csv")
        _with_physics(raw, ckw["radius_m"].value, ckw["shear_rate_per_s"].value) \
            .to_csv(d / "kappa_experiment.csv", index=False)

    s_co = runner.stage("conditions", co_settings, do_conditions)
    cond = estimate_conditions(**ckw, seed=0)  # cheap: the same numbers as the stage's
    exp_df = pd.read_csv(s_co.folder / "kappa_experiment.csv")
    ok = exp_df["ok"].astype(bool)
    if not ok.any():
        raise ValueError(f"{fp.path}: no usable frame (all {len(exp_df)} flagged: "
                         f"{exp_df['reason'].iloc[0] if len(exp_df) else 'no frames'})")

    # 3. simulate -----------------------------------------------------------------------
    fid = sm.resolved()
    span = float(np.nanmax(exp_df.loc[ok, "strain"]))
    if an.t_max is not None:
        span = min(span, an.t_max)
    t_end = sm.t_end if sm.t_end is not None else sm.transient + span
    if not t_end > sm.transient:
        raise ValueError(f"[simulation] t_end {t_end:g} must exceed the transient "
                         f"{sm.transient:g}")
    si_settings = {"ev": cond.ev.value, "ca": cond.ca.value, "kb_ratio": sm.kb_ratio,
                   **fid, "t_end": t_end, "perturbation": sm.perturbation,
                   "amplitude": sm.amplitude, "save_every": sm.save_every}

    def do_simulate(d: Path):
        from sim.mesh import disk_mesh
        from sim.params import SheetParams, SimConfig

        from .runner import simulate_to_file

        params = SheetParams(ev=cond.ev.value, ca=cond.ca.value, kb_ratio=sm.kb_ratio)
        cfg = SimConfig(n_rings=fid["n_rings"], t_end=t_end, dt=1e-3, integrator="rkc",
                        tol=fid["tol"], perturbation=sm.perturbation, amplitude=sm.amplitude,
                        save_every=sm.save_every)
        res = simulate_to_file(params, cfg, d / "simulation.h5", mesh=disk_mesh(cfg.n_rings),
                               overwrite=True, progress=progress,
                               extra_attrs={"source": "sheetlab.pipeline",
                                            "fidelity": fid["fidelity"]})
        (d / "run.json").write_text(json.dumps(
            {**cfg.as_dict(), "ev": params.ev, "ca": params.ca, "wall_s": res.wall_s,
             "integrator": res.integrator}, indent=1, default=str) + "\n")

    s_si = runner.stage("simulate", si_settings, do_simulate)

    # 4. measure the simulation with the experiment's laser sheet -----------------------
    angle = _laser_angle(cal)
    me_settings = {"simulate": s_si.key, "laser_angle_deg": angle, "transient": sm.transient}

    def do_measure(d: Path):
        df = load_sim_kappa(s_si.folder / "simulation.h5", laser_angle_deg=angle)
        df["strain"] = df["strain"] - sm.transient
        df = df[df["strain"] >= 0].reset_index(drop=True)
        df.to_csv(d / "kappa_simulation.csv", index=False)

    s_me = runner.stage("measure", me_settings, do_measure)
    sim_df = pd.read_csv(s_me.folder / "kappa_simulation.csv")

    # 5. compare ------------------------------------------------------------------------
    cm_settings = {"conditions": s_co.key, "measure": s_me.key, "t_min": an.t_min,
                   "t_max": an.t_max, "period_method": an.period_method}

    # cheap, and the same numbers whether the stage runs or is reused
    c = compare(exp_df, sim_df, t_min=an.t_min, t_max=an.t_max, period_method=an.period_method)
    runner.stage("compare", cm_settings, lambda d: c.to_json(d / "comparison.json"))

    # 6. report -------------------------------------------------------------------------
    run_info = json.loads((s_si.folder / "run.json").read_text())
    flagged = exp_df.loc[~ok, "reason"].astype(str).value_counts().to_dict()
    summary = {
        "sheetlab_version": __version__, "experiment": spec.as_dict(),
        "calibration_used": {k: v for k, v in cal.items()},
        "conditions": {"ev": cond.ev.value, "ca": cond.ca.value,
                       "reynolds": cond.reynolds.value,
                       "shear_rate_per_s": cond["shear_rate_per_s"].value,
                       "radius_m": cond["radius_m"].value,
                       "bending_stiffness_n_m": cond["bending_stiffness_n_m"].value,
                       "shear_modulus_n_per_m": cond["shear_modulus_n_per_m"].value},
        "conditions_uncertain": cond.to_dict(),
        "simulation": {**run_info, "fidelity": fid["fidelity"], "transient_strain": sm.transient,
                       "laser_angle_deg": angle},
        "extract": {"frames": int(len(exp_df)), "ok": int(ok.sum()),
                    "flagged": {str(k): int(v) for k, v in flagged.items()}},
        "comparison": c.to_dict(),
        "stages": {s.name: {"key": s.key, "folder": str(s.folder.relative_to(out)),
                            "ran": s.ran,
                            "wall_s": s.wall_s} for s in runner.runs},
        "files": {"kappa_experiment": "kappa_experiment.csv",
                  "kappa_simulation": "kappa_simulation.csv",
                  "trajectory": "simulation.h5", "report": ["report.png", "report.pdf"]},
    }
    _report(out, exp_df, sim_df, c, cond, s_si.folder / "simulation.h5")
    _link_or_copy(s_co.folder / "kappa_experiment.csv", out / "kappa_experiment.csv")
    _link_or_copy(s_me.folder / "kappa_simulation.csv", out / "kappa_simulation.csv")
    _link_or_copy(s_si.folder / "simulation.h5", out / "simulation.h5")
    from .compare import _jsonable

    summary = _jsonable(summary)  # NaN (e.g. Re without a density) as null
    write_json_atomic(out / "summary.json", summary)
    return ExperimentResult(comparison=c, conditions=cond, stages=tuple(runner.runs),
                            out_dir=out, summary=summary)


def _report(out: Path, exp_df, sim_df, c, cond, h5: Path) -> None:
    from .plots import new_axes, plot_kappa_overlay, plot_observables, save_figure
    from .trajectory_file import read_trajectory

    ax = new_axes(figsize=(7.5, 4.4))
    plot_kappa_overlay(exp_df, sim_df, comparison=c, ax=ax)
    ax.set_title(f"E_V = {cond.ev.value:.3g} ± {cond.ev.err:.2g}, Ca = {cond.ca.value:.2g}: "
                 f"{ax.get_title()}", fontsize=8)
    save_figure(ax.figure, out / "report")
    traj = read_trajectory(h5)
    keys = [k for k in ("delta_z", "kappa_y", "gaussian_curvature", "area_ratio", "normal_z")
            if k in traj["observables"]]
    if keys:
        axes = plot_observables(traj["t"], {k: traj["observables"][k] for k in keys})
        save_figure(axes[0].figure, out / "simulation_observables")


def _stderr_log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- the sample

def sample_experiment(path: str | os.PathLike | None = None, *, n_rings: int | None = None,
                      tol: float | None = None, transient: float = 15.0,
                      stop: int | None = None) -> ExperimentSpec:
    """The experiment of a sample description (the bundled sample's JSON by default:
    video, um_per_px, laser_angle_deg, fps, radius_mm, shear_rate_per_s, material,
    fluid; ``truth`` optional), at fidelity "demo" unless *n_rings* or *tol* differ
    from it.

    Raises ``ValueError`` (one line, naming the file and the key) for a missing
    file, missing or wrong keys.
    """
    from importlib import resources

    from .errors import InputError
    from .experiment_spec import DEMO_FIDELITY

    p = Path(path) if path is not None else \
        Path(str(resources.files("sheetlab") / "data" / "flapping_sample.json"))
    if not p.is_file():
        raise InputError(f"sample description {str(p)!r} not found")
    from .sidecar import read_json_object

    try:
        meta = read_json_object(p, "sample description")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    need = ("video", "um_per_px", "laser_angle_deg", "fps", "radius_mm", "shear_rate_per_s",
            "material", "fluid")
    missing = [k for k in need if k not in meta]
    if missing:
        raise InputError(f"sample description {str(p)!r} lacks {', '.join(missing)}")
    mat, fl = meta["material"], meta["fluid"]
    for name, d, keys in (("material", mat, ("young_pa", "thickness_m", "poisson")),
                          ("fluid", fl, ("viscosity_pa_s", "density_kg_m3"))):
        if not isinstance(d, dict):
            raise InputError(f"sample description {str(p)!r}: {name} must be a table of "
                             f"{', '.join(keys)}")
        extra = sorted(set(d) - set(keys))
        lack = [k for k in keys if k not in d]
        if extra or lack:
            what = (f"unknown key {', '.join(map(repr, extra))}" if extra
                    else f"lacks {', '.join(lack)}")
            raise InputError(f"sample description {str(p)!r}: {name} {what} (it takes "
                             f"exactly {', '.join(keys)})")
    explicit = (n_rings is not None and n_rings != DEMO_FIDELITY["n_rings"]) or \
        (tol is not None and tol != DEMO_FIDELITY["tol"])
    sim = {"transient": transient}
    if explicit:
        sim.update(fidelity="explicit", n_rings=n_rings or DEMO_FIDELITY["n_rings"],
                   tol=tol or DEMO_FIDELITY["tol"])

    def num(v):  # the spec's parser names a wrong value; pass others through as given
        return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v

    def scaled(v, f):
        return num(v) * f if isinstance(num(v), float) else v

    data = {
        "footage": {"path": meta["video"], "fps": num(meta["fps"]),
                    **({"stop": stop} if stop is not None else {})},
        "calibration": {"um_per_px": num(meta["um_per_px"]),
                        "laser_angle_deg": num(meta["laser_angle_deg"])},
        "disk": {"radius_mm": num(meta["radius_mm"])},
        "material": {"young_kpa": scaled(mat["young_pa"], 1e-3),
                     "thickness_um": scaled(mat["thickness_m"], 1e6),
                     "poisson": num(mat["poisson"])},
        "fluid": {k: num(v) for k, v in fl.items()},
        "flow": {"shear_rate_per_s": num(meta["shear_rate_per_s"])},
        "simulation": sim,
    }
    return parse_experiment(data, source=p)
