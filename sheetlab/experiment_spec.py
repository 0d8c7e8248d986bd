"""The experiment file: one TOML from footage to comparison, parsed into frozen dataclasses.

Every table and key is optional unless marked; an unknown table or key, a value
of the wrong type, or a file that does not exist is an
:class:`~sheetlab.errors.InputError` (a ``ValueError``) naming the file, the
table and the key. Paths are relative to the experiment file. A value with an
uncertainty is a number, ``"11.4+-0.2"`` (or ``"11.4+-2%"``) or ``[11.4, 0.2]``::

    [footage]
    path = "flapping_sample.avi"   # required: video, multi-page TIFF or image folder
    fps = 10.0                     # default: the sidecar's, else the file's
    start = 0                      # frame range [start, stop)
    stop = 200

    [calibration]                  # default: the video's sidecar (<stem>.json)
    um_per_px = 50.0               # pixel size in the object plane, micrometres
    laser_angle_deg = 45.0         # or tan_alpha = 1.0, or laser = "laser.json"
    camera = "camera.yml"          # optional: undistort the line points

    [roi]                          # optional: where to look (px)
    rect = [0, 0, 512, 512]        # x, y, w, h (OpenCV's rectangle)
    disk = [256, 256, 228]         # cx, cy, r: a fixed disk instead of detecting it
    no_disk = false                # measure the line over the region, no disk

    [disk]
    radius_mm = "11.4+-0.1"        # required

    [material]                     # young_kpa, thickness_um, poisson, or
    young_kpa = 35.623             # bending_stiffness_n_m, shear_modulus_n_per_m
    thickness_um = 288.0
    poisson = 0.5

    [fluid]
    viscosity_pa_s = 1.0           # required
    density_kg_m3 = 1200.0         # for the Reynolds number

    [flow]
    shear_rate_per_s = "3.0+-0.03" # required

    [analysis]
    channel = "luminance"          # colour frames: which channel
    method = "centroid"            # line-centre estimator
    fit = "irls"                   # robust parabola fit
    line_sigma_px = 1.5
    t_min = 0.0                    # strain window of the comparison
    t_max = 60.0
    period_method = "auto"

    [simulation]
    fidelity = "demo"              # "demo": n_rings 8, RKC tol 1e-3 (docs/results.md,
                                   # "Fidelity"); "explicit": give n_rings and tol
    transient = 15.0               # strain simulated before the comparison window
    t_end = 80.0                   # default: transient + the experiment's span
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from .errors import InputError
from .uncertain import Quantity

__all__ = ["ExperimentSpec", "Footage", "Calibration", "Roi", "Disk", "MaterialSpec",
           "FluidSpec", "Flow", "Analysis", "Simulation", "load_experiment",
           "parse_experiment", "FIDELITIES", "DEMO_FIDELITY"]

#: The fidelity choices; "demo" is the documented cheapest that serves (docs/results.md).
FIDELITIES = ("demo", "explicit")
#: What "demo" means: n_rings, RKC tolerance.
DEMO_FIDELITY = {"n_rings": 8, "tol": 1e-3}


@dataclass(frozen=True)
class Footage:
    path: Path
    fps: float | None = None
    start: int = 0
    stop: int | None = None


@dataclass(frozen=True)
class Calibration:
    um_per_px: float | None = None
    laser_angle_deg: float | None = None
    tan_alpha: float | None = None
    laser: Path | None = None
    camera: Path | None = None


@dataclass(frozen=True)
class Roi:
    rect: tuple[int, int, int, int] | None = None
    disk: tuple[float, float, float] | None = None
    no_disk: bool = False


@dataclass(frozen=True)
class Disk:
    radius_mm: Quantity


@dataclass(frozen=True)
class MaterialSpec:
    young_kpa: Quantity | None = None
    thickness_um: Quantity | None = None
    poisson: Quantity | None = None
    bending_stiffness_n_m: Quantity | None = None
    shear_modulus_n_per_m: Quantity | None = None


@dataclass(frozen=True)
class FluidSpec:
    viscosity_pa_s: Quantity
    density_kg_m3: Quantity | None = None


@dataclass(frozen=True)
class Flow:
    shear_rate_per_s: Quantity


@dataclass(frozen=True)
class Analysis:
    channel: str = "luminance"
    method: str = "centroid"
    fit: str = "irls"
    line_sigma_px: float = 1.5
    orientation: str = "auto"
    flip_sign: bool = False
    t_min: float | None = None
    t_max: float | None = None
    period_method: str = "auto"
    jobs: int = 1


@dataclass(frozen=True)
class Simulation:
    fidelity: str = "demo"
    n_rings: int | None = None
    tol: float | None = None
    transient: float = 15.0
    t_end: float | None = None
    perturbation: str = "c-shape"
    amplitude: float = 0.1
    save_every: float = 0.25
    kb_ratio: float = 1.09

    def resolved(self) -> dict:
        """``n_rings`` and ``tol`` the fidelity stands for, and the fidelity's name."""
        if self.fidelity == "demo":
            return {"fidelity": "demo", **DEMO_FIDELITY}
        return {"fidelity": self.fidelity, "n_rings": self.n_rings, "tol": self.tol}


@dataclass(frozen=True)
class ExperimentSpec:
    """A parsed experiment file (:func:`load_experiment`); paths are absolute."""

    source: Path | None
    footage: Footage
    calibration: Calibration
    roi: Roi
    disk: Disk
    material: MaterialSpec
    fluid: FluidSpec
    flow: Flow
    analysis: Analysis
    simulation: Simulation

    def as_dict(self) -> dict:
        """Every setting, JSON-ready (quantities as ``[value, err]``, paths as text)."""
        def conv(v):
            if isinstance(v, Quantity):
                return [v.value, v.err]
            if isinstance(v, Path):
                return str(v)
            if isinstance(v, dict):
                return {k: conv(x) for k, x in v.items()}
            if isinstance(v, tuple | list):
                return [conv(x) for x in v]
            return v
        out = {f.name: conv(asdict(getattr(self, f.name))) for f in fields(self)
               if f.name != "source"}
        # asdict turns Quantity into dicts: put them back as [value, err]
        for table in out.values():
            for k, v in list(table.items()):
                if isinstance(v, dict) and set(v) == {"value", "err"}:
                    table[k] = [v["value"], v["err"]]
        out["source"] = None if self.source is None else str(self.source)
        return out


# --------------------------------------------------------------------------- parsing

class _Ctx:
    def __init__(self, source: Path | None):
        self.source = source
        self.base = source.parent if source is not None else Path.cwd()

    def fail(self, msg: str):
        where = f"experiment {str(self.source)!r}: " if self.source else "experiment: "
        raise InputError(where + msg)


def _number(ctx, where, v, *, lo=-math.inf, hi=math.inf, positive=False):
    if isinstance(v, bool) or not isinstance(v, int | float):
        ctx.fail(f"{where} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v) or not lo <= v <= hi or (positive and not v > 0):
        ctx.fail(f"{where} must be {'> 0' if positive else f'in [{lo:g}, {hi:g}]'}, got {v!r}")
    return v


def _int(ctx, where, v, *, lo=0):
    if isinstance(v, bool) or not isinstance(v, int):
        ctx.fail(f"{where} must be an integer, got {v!r}")
    if v < lo:
        ctx.fail(f"{where} must be >= {lo}, got {v}")
    return v


def _choice(choices):
    def conv(ctx, where, v):
        if not isinstance(v, str) or v not in choices:
            ctx.fail(f"{where} must be one of {', '.join(choices)}, got {v!r}")
        return v
    return conv


def _bool(ctx, where, v):
    if not isinstance(v, bool):
        ctx.fail(f"{where} must be true or false, got {v!r}")
    return v


def _quantity(positive=True):
    def conv(ctx, where, v):
        if isinstance(v, bool) or not isinstance(v, int | float | str | list):
            ctx.fail(f"{where} must be a number, 'X+-ERR' or [X, ERR], got {v!r}")
        try:
            q = Quantity.of(tuple(v) if isinstance(v, list) else v, name=where)
        except (ValueError, TypeError) as exc:
            ctx.fail(f"{where}: {exc}")
        if positive and not q.value > 0:
            ctx.fail(f"{where} must be > 0, got {q.value:g}")
        return q
    return conv


def _file(kind="file"):
    def conv(ctx, where, v):
        if not isinstance(v, str) or not v:
            ctx.fail(f"{where} must be a file name, got {v!r}")
        p = (ctx.base / v).resolve()
        if not p.exists() or (kind == "file" and not p.is_file()):
            ctx.fail(f"{where}: {str(p)!r} not found")
        return p
    return conv


def _numbers(n, kind):
    def conv(ctx, where, v):
        if not isinstance(v, list) or len(v) != n:
            ctx.fail(f"{where} must be a list of {n} numbers, got {v!r}")
        return tuple(_int(ctx, where, x) if kind is int
                     else _number(ctx, where, x) for x in v)
    return conv


def _pos(lo=0.0, hi=math.inf):
    def conv(ctx, where, v):
        x = _number(ctx, where, v, hi=hi)
        if not x > lo:
            ctx.fail(f"{where} must be > {lo:g}, got {v!r}")
        return x
    return conv


def _real(ctx, where, v):
    return _number(ctx, where, v)


def _nonneg(ctx, where, v):
    return _number(ctx, where, v, lo=0.0)


def _pint(ctx, where, v):
    return _int(ctx, where, v, lo=1)


def _nint(ctx, where, v):
    return _int(ctx, where, v, lo=0)


#: table -> (dataclass, {key: converter}, required keys)
_TABLES = {
    "footage": (Footage, {"path": _file("any"), "fps": _pos(), "start": _nint, "stop": _pint},
                ("path",)),
    "calibration": (Calibration, {"um_per_px": _pos(), "laser_angle_deg": _pos(0.0, 89.9),
                                  "tan_alpha": _pos(), "laser": _file(), "camera": _file()}, ()),
    "roi": (Roi, {"rect": _numbers(4, int), "disk": _numbers(3, float), "no_disk": _bool}, ()),
    "disk": (Disk, {"radius_mm": _quantity()}, ("radius_mm",)),
    "material": (MaterialSpec, {"young_kpa": _quantity(), "thickness_um": _quantity(),
                                "poisson": _quantity(positive=False),
                                "bending_stiffness_n_m": _quantity(),
                                "shear_modulus_n_per_m": _quantity()}, ()),
    "fluid": (FluidSpec, {"viscosity_pa_s": _quantity(), "density_kg_m3": _quantity()},
              ("viscosity_pa_s",)),
    "flow": (Flow, {"shear_rate_per_s": _quantity()}, ("shear_rate_per_s",)),
    "analysis": (Analysis, {"channel": _choice(("luminance", "red", "green", "blue",
                                                "red-excess", "green-excess", "blue-excess")),
                            "method": _choice(("centroid", "gaussian", "steger")),
                            "fit": _choice(("irls", "ransac")), "line_sigma_px": _pos(0, 100),
                            "orientation": _choice(("auto", "vertical", "horizontal")),
                            "flip_sign": _bool, "t_min": _real, "t_max": _real,
                            "period_method": _choice(("auto", "zero_crossings", "fft",
                                                      "autocorrelation", "lombscargle")),
                            "jobs": _pint}, ()),
    "simulation": (Simulation, {"fidelity": _choice(FIDELITIES), "n_rings": _pint,
                                "tol": _pos(0, 1), "transient": _nonneg, "t_end": _pos(),
                                "perturbation": _choice(("c-shape", "random", "flat")),
                                "amplitude": _nonneg, "save_every": _pos(), "kb_ratio": _pos()},
                   ()),
}
_REQUIRED_TABLES = ("footage", "disk", "fluid", "flow")


def parse_experiment(data: dict, *, source: str | Path | None = None) -> ExperimentSpec:
    """An :class:`ExperimentSpec` from the tables of an experiment file (paths relative
    to *source*'s folder, or the working folder)."""
    ctx = _Ctx(None if source is None else Path(source).resolve())
    if not isinstance(data, dict):
        ctx.fail("must be a TOML document of tables")
    for name in data:
        if name not in _TABLES:
            ctx.fail(f"unknown table [{name}] (expected {', '.join(_TABLES)})")
    for name in _REQUIRED_TABLES:
        if name not in data:
            ctx.fail(f"missing table [{name}]")
    parts = {}
    for name, (cls, conv, required) in _TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, dict):
            ctx.fail(f"[{name}] must be a table")
        for key in table:
            if key not in conv:
                ctx.fail(f"unknown key {key!r} in [{name}] (allowed: {', '.join(conv)})")
        for key in required:
            if key not in table:
                ctx.fail(f"[{name}] needs {key}")
        parts[name] = cls(**{k: conv[k](ctx, f"[{name}] {k}", v) for k, v in table.items()})
    fp, cal, sim = parts["footage"], parts["calibration"], parts["simulation"]
    if fp.stop is not None and fp.stop <= fp.start:
        ctx.fail(f"[footage] stop {fp.stop} must be after start {fp.start}")
    laser = [k for k in ("laser_angle_deg", "tan_alpha", "laser") if getattr(cal, k) is not None]
    if len(laser) > 1:
        ctx.fail(f"[calibration] takes one of laser_angle_deg, tan_alpha, laser (got "
                 f"{', '.join(laser)})")
    an = parts["analysis"]
    if an.t_min is not None and an.t_max is not None and not an.t_min < an.t_max:
        ctx.fail(f"[analysis] t_min {an.t_min:g} must be below t_max {an.t_max:g}")
    if sim.fidelity == "explicit" and (sim.n_rings is None or sim.tol is None):
        ctx.fail("[simulation] fidelity = \"explicit\" needs n_rings and tol")
    if sim.fidelity == "demo" and (sim.n_rings is not None or sim.tol is not None):
        ctx.fail("[simulation] n_rings and tol need fidelity = \"explicit\" (\"demo\" is "
                 f"n_rings {DEMO_FIDELITY['n_rings']}, tol {DEMO_FIDELITY['tol']:g})")
    if sim.n_rings is not None:
        from sim.ranges import check

        try:
            check("n_rings", sim.n_rings)
        except ValueError as exc:
            ctx.fail(f"[simulation] {exc}")
    mat = parts["material"]
    given = {k for k in ("young_kpa", "thickness_um", "poisson", "bending_stiffness_n_m",
                         "shear_modulus_n_per_m") if getattr(mat, k) is not None}
    if given not in ({"young_kpa", "thickness_um", "poisson"},
                     {"bending_stiffness_n_m", "shear_modulus_n_per_m"}):
        ctx.fail("[material] needs young_kpa, thickness_um, poisson or bending_stiffness_n_m, "
                 f"shear_modulus_n_per_m (got {', '.join(sorted(given)) or 'nothing'})")
    return ExperimentSpec(source=ctx.source, **parts)


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Read and check an experiment file (:class:`~sheetlab.errors.InputError`, one line,
    for a missing or invalid file, an unknown table or key, a wrong type or a missing
    referenced file)."""
    from .config import read_toml

    return parse_experiment(read_toml(path, what="experiment"), source=path)
