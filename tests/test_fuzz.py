"""Fuzz every subcommand and the public parameter API with hypothesis (issue 14).

Each example starts from a valid, fast baseline argument list and replaces one
option's value (or one input file) by something hostile: finite, huge, tiny,
negative, NaN, inf, the wrong type, empty, lists and strings in TOML; empty,
truncated, wrong-format files, files without the expected groups or columns.
It runs in-process through :func:`sheetlab.cli.main` and asserts:

- the exit code is 0, 2 or 3, with no traceback and at most one stderr line
  (captured at the file descriptor, so C libraries writing there count)
  (the baselines are ``--quiet``);
- no temporary file is left, and no file other than the command's own output
  is created, changed or removed.

Work is bounded so that every example is quick: the run limits
(:data:`sim.estimate.DEFAULT_LIMITS`) and render's largest frame are lowered,
so a valid but long run is refused with exit 2 instead of being run. ``sweep``
and ``demo`` are fuzzed up to the point their work starts (their workers and
pipeline are replaced by a stand-in that validates the cases): the sweep
runner is being rewritten (issue 9), and a demo takes minutes.

The default suite tries FUZZ_EXAMPLES examples per command (a few seconds
each); ``-m slow`` runs ``test_fuzz_cli_long`` with 20x as many. The number of
examples tried is printed at the end of the module (``pytest -s``).
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import hdf5_edits

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from sheetlab.cli import main  # noqa: E402

FUZZ_EXAMPLES = 25
DATA = Path(__file__).resolve().parents[1] / "sheetlab" / "data"
TRIED: dict[str, int] = {}

# -- hostile values -----------------------------------------------------------------------

_SPECIAL = ["nan", "inf", "-inf", "1e308", "-1e308", "1e-300", "5e-324", "0", "-0", "-1", "",
            " ", "abc", "[1]", "1,2", "true", "None", "none", "0x10", "1e", "--",
            "99999999999999999999", "3.5", "2", "1e6", "-7", "😀"]

hostile_text = st.one_of(
    st.sampled_from(_SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**30, max_value=10**30).map(str),
    st.floats(min_value=-1e3, max_value=1e3).map(lambda v: f"{v:g}"),
    st.text(max_size=6),
)


def _toml_value():
    scalar = st.one_of(st.integers(-10**20, 10**20), st.floats(allow_nan=True),
                       st.booleans(), st.text(max_size=5))
    return st.one_of(scalar, st.lists(scalar, max_size=3),
                     st.dictionaries(st.sampled_from(["a", "b"]), scalar, max_size=2))


def _toml_literal(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode().replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_literal(x) for x in v) + "]"
    return "{" + ", ".join(f"{k} = {_toml_literal(x)}" for k, x in v.items()) + "}"


# -- inputs (made once, checked unchanged after every example) -----------------------------

@pytest.fixture(scope="module")
def inputs(tmp_path_factory, short_trajectory):
    d = tmp_path_factory.mktemp("fuzz_inputs")
    shutil.copy(short_trajectory, d / "sim.h5")
    shutil.copy(DATA / "flapping_sample_truth.csv", d / "exp.csv")
    import cv2

    cap = cv2.VideoCapture(str(DATA / "flapping_sample.avi"))  # a 4-frame video
    frames = [cap.read()[1] for _ in range(4)]
    cap.release()
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(d / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h))
    for f in frames:
        vw.write(f)
    vw.release()
    # hostile files
    (d / "empty.csv").write_text("")
    (d / "empty.h5").write_bytes(b"")
    raw = (d / "sim.h5").read_bytes()
    (d / "truncated.h5").write_bytes(raw[: len(raw) // 2])
    (d / "truncated.csv").write_text((d / "exp.csv").read_text()[:300])
    (d / "text.h5").write_text("not hdf5\n")
    (d / "binary.csv").write_bytes(bytes(range(256)) * 4)
    (d / "nocols.csv").write_text("frame,time_s\n0,0\n1,1\n")
    (d / "nans.csv").write_text("strain,a_kappa\n" + "nan,nan\n" * 20)
    (d / "video.txt").write_text("not a video")
    import h5py

    with h5py.File(d / "nogroups.h5", "w") as f:
        f["x"] = np.arange(3)
    with h5py.File(d / "badshape.h5", "w") as f:
        f["trajectory/t"] = np.arange(3.0)
        f["trajectory/points"] = np.zeros((3, 4))
        f["mesh/triangles"] = np.zeros((1, 3), dtype=np.int64)
    (d / "config.toml").write_text("[sheet]\nev = 20.0\n[run]\nn_rings = 2\n")
    (d / "bad.toml").write_text("[sheet\nev = \n")
    (d / "sample.json").write_text("[1, 2]")
    return d


FILES = ["sim.h5", "exp.csv", "video.avi", "empty.csv", "empty.h5", "truncated.h5",
         "truncated.csv", "text.h5", "binary.csv", "nocols.csv", "nans.csv", "video.txt",
         "nogroups.h5", "badshape.h5", "config.toml", "bad.toml", "sample.json", "missing.h5",
         "."]

#: command -> (baseline argv with {in} for the inputs folder, options to vary,
#: positional-file indices to vary, output name)
BASE = {
    "simulate": (["simulate", "--ev", "20", "--n-rings", "2", "--t-end", "0.002", "--dt",
                  "1e-4", "--save-every", "0.001", "--integrator", "euler", "--quiet"],
                 ["--ev", "--ca", "--kb-ratio", "--n-rings", "--t-end", "--dt", "--integrator",
                  "--tol", "--perturbation", "--amplitude", "--seed", "--save-every",
                  "--epsilon", "--free-surface", "--precision", "--config"], "o.h5"),
    "extract": (["extract", "{in}/video.avi", "--um-per-px", "50", "--laser-angle", "45",
                 "--quiet"],
                ["--um-per-px", "--laser-angle", "--fps", "--radius-mm", "--shear-rate",
                 "--method", "--fit", "--line-sigma", "--orientation", "--channel", "--start",
                 "--stop", "--jobs", "SOURCE"], "o.csv"),
    "compare": (["compare", "{in}/exp.csv", "{in}/exp.csv", "--quiet"],
                ["--laser-angle", "--laser-x0", "--fit-halfwidth-frac", "--rim-margin",
                 "--max-shift", "EXP", "SIM"], "o"),
    "plot": (["plot", "{in}/sim.h5", "--quiet"],
             ["--frame", "--laser-angle", "--laser-x0", "--observables", "SIM"], "o"),
    "render": (["render", "{in}/sim.h5", "--um-per-px", "500", "--size", "64", "--quiet"],
               ["--radius-mm", "--um-per-px", "--laser-angle", "--shear-rate", "--size",
                "--noise", "--seed", "SIM"], "o.avi"),
    "sweep": (["sweep", "--ev", "5,14", "--quiet"],
              ["--ev", "--ca", "--perturbation", "--amplitude", "--seed", "--n-rings", "--t-end",
               "--tol", "--save-every", "--jobs"], "o.csv"),
    "demo": (["demo", "--quiet"], ["--sample", "--n-rings", "--tol", "--transient"], "o"),
}
POSITIONAL = {"SOURCE": 1, "EXP": 1, "SIM": {"compare": 2, "plot": 1, "render": 1}}


def _snapshot(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(folder))] = hashlib.sha1(p.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def bounded(inputs):
    """Lower the run limits and render's frame size; stand-ins for sweep's and demo's work."""
    import sheetlab.commands.demo as demo
    import sheetlab.commands.render as render
    import sheetlab.sweep as sweep
    import sim.estimate as est
    from sim.params import SimConfig

    mp = pytest.MonkeyPatch()
    mp.setattr(est, "DEFAULT_LIMITS", {"n_steps": 400, "n_frames": 50, "memory_bytes": 2**26,
                                       "disk_bytes": 2**26, "pair_evaluations": 1e8})
    mp.setattr(render, "MAX_SIZE", 128)

    def fake_sweep(cases, **kw):
        import pandas as pd

        for c in cases:  # what a worker would check first
            SimConfig(n_rings=c.n_rings, t_end=c.t_end, tol=c.tol, save_every=c.save_every,
                      amplitude=c.amplitude, seed=c.seed, perturbation=c.perturbation,
                      integrator="rkc")
        return pd.DataFrame({"ev": [c.ev for c in cases], "status": "complete",
                             "period_ok": False, "a_kappa_max_late": 0.0, "regime": "flat"})

    mp.setattr(sweep, "run_sweep", fake_sweep)

    import types

    import pandas as pd

    import sheetlab.pipeline as pipeline

    def fake_run_experiment(spec, out, **kw):   # the demo's one library call, stood in
        (Path(out) / "summary.json").write_text("{}")
        v = types.SimpleNamespace(value=1.0)
        return types.SimpleNamespace(
            table=lambda name: pd.DataFrame({"frame": [0], "ok": [True], "a_kappa": [0.0]}),
            conditions=types.SimpleNamespace(notes=[], ev=v, ca=v),
            comparison=types.SimpleNamespace(period_ratio=1.0, period_ratio_err=0.0,
                                             amplitude_ratio=1.0, amplitude_ratio_err=0.0))

    mp.setattr(pipeline, "run_experiment", fake_run_experiment)
    assert demo
    yield
    mp.undo()


def _argv(command, option, value, inputs, out):
    base, _, _ = BASE[command]
    argv = [a.replace("{in}", str(inputs)) for a in base]
    if option in POSITIONAL:
        i = POSITIONAL[option]
        i = i[command] if isinstance(i, dict) else i
        argv[i] = str(inputs / value)
    else:
        if option in argv:
            j = argv.index(option)
            del argv[j:j + 2]
        argv += [option, value]
    return [*argv, "--out", str(out)]


def _check_one(command, option, value, inputs, capfd):
    before = _snapshot(inputs)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / BASE[command][2]
        argv = _argv(command, option, value, inputs, out)
        code = main(argv)
        captured = capfd.readouterr()
        err = captured.err.strip()
        assert code in (0, 2, 3), (argv, code, err)
        assert "Traceback" not in err, (argv, err)
        assert len(err.splitlines()) <= 1, (argv, err)
        if code != 0:
            assert err, argv
        own = {out.name, out.stem + "_truth.csv", out.stem + ".png", out.stem + ".pdf",
               *([out.stem + ".json"] if command == "render" else []),  # its sidecar
               *([out.stem + ".meta.json"] if command == "extract" else [])}  # settings
        left = [p.name for p in Path(tmp).iterdir() if p.name not in own]
        assert not left, (argv, left)  # no temp file, nothing but the output
    assert _snapshot(inputs) == before, argv  # inputs untouched
    TRIED[command] = TRIED.get(command, 0) + 1


def _option_value(command):
    opts = BASE[command][1]

    @st.composite
    def strat(draw):
        opt = draw(st.sampled_from(opts))
        if opt in POSITIONAL or opt in ("--config", "--sample"):
            files = FILES + (["config.toml"] * 3 if opt == "--config" else [])
            return opt, draw(st.sampled_from(files))
        return opt, draw(hostile_text)
    return strat()


def _fuzz_test(command, n, *, derandomize=True):
    @settings(max_examples=n, deadline=None, database=None, derandomize=derandomize,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
    @given(case=_option_value(command))
    def inner(case, inputs, bounded, capfd):
        opt, value = case
        if opt in ("--config", "--sample") and not value.startswith("/"):
            value = str(inputs / value)
        _check_one(command, opt, value, inputs, capfd)
    return inner


@pytest.mark.parametrize("command", list(BASE))
def test_fuzz_cli(command, inputs, bounded, capfd):
    _fuzz_test(command, FUZZ_EXAMPLES)(inputs=inputs, bounded=bounded, capfd=capfd)


@pytest.mark.slow
@pytest.mark.parametrize("command", list(BASE))
def test_fuzz_cli_long(command, inputs, bounded, capfd):
    _fuzz_test(command, 20 * FUZZ_EXAMPLES, derandomize=False)(inputs=inputs, bounded=bounded,
                                                               capfd=capfd)


_RUN_KEYS = ["n_rings", "t_end", "dt", "integrator", "perturbation", "amplitude", "seed",
             "save_every", "epsilon", "tol", "precision", "free_surface"]


@settings(max_examples=4 * FUZZ_EXAMPLES, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(_RUN_KEYS), value=_toml_value())
def test_fuzz_toml(key, value, inputs, bounded, capfd):
    """A TOML [run] key with any value (lists, tables, strings, nan): a run or one line."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "c.toml"
        run = {"n_rings": "2", "t_end": "0.002", "dt": "1e-4", "save_every": "0.001",
               key: _toml_literal(value)}
        cfg.write_text("[sheet]\nev = 20.0\n[run]\n"
                       + "".join(f"{k} = {v}\n" for k, v in run.items()))
        code = main(["simulate", "--config", str(cfg), "--quiet", "--out", str(Path(tmp) /
                                                                              "o.h5")])
        err = capfd.readouterr().err.strip()
        assert code in (0, 2, 3), (key, value, err)
        assert "Traceback" not in err and len(err.splitlines()) <= 1, err
        if code == 2 and "must be" in err:
            assert key in err, (key, err)
        assert not [p for p in os.listdir(tmp) if ".part" in p]
    TRIED["simulate --config"] = TRIED.get("simulate --config", 0) + 1


# -- the Python API -------------------------------------------------------------------------

api_value = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**25, 10**25),
                      st.text(max_size=4), st.none(), st.booleans(),
                      st.lists(st.floats(), max_size=2), st.sampled_from([np.float32(2.0),
                                                                         np.int64(3)]))


@settings(max_examples=6 * FUZZ_EXAMPLES, deadline=None, database=None, derandomize=True)
@given(key=st.sampled_from(_RUN_KEYS + ["ev", "ca", "kb_ratio"]), value=api_value)
def test_fuzz_parameter_api(key, value):
    """SimConfig / SheetParams: built, or a ValueError that names the argument."""
    from sim.params import SheetParams, SimConfig

    try:
        if key in ("ev", "ca", "kb_ratio"):
            SheetParams(**{"ev": 20.0, "ca": 0.01, key: value})
        else:
            SimConfig(**{key: value})
    except ValueError as exc:
        assert key in str(exc), (key, value, exc)
    TRIED["SimConfig/SheetParams"] = TRIED.get("SimConfig/SheetParams", 0) + 1


@settings(max_examples=4 * FUZZ_EXAMPLES, deadline=None, database=None, derandomize=True)
@given(shape=st.lists(st.integers(0, 5), min_size=0, max_size=3),
       dtype=st.sampled_from([np.float64, np.float32, np.float16, np.int64, np.complex128,
                              object, bool]),
       eps=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(0.1)))
def test_fuzz_stokeslet_api(shape, dtype, eps):
    """stokeslet_velocity with any shape, dtype and epsilon: a result or a ValueError."""
    from sim.hydro import stokeslet_velocity

    a = np.ones(shape, dtype=dtype)
    try:
        u = stokeslet_velocity(a, a, eps)
    except ValueError as exc:
        assert any(w in str(exc) for w in ("points", "forces", "epsilon")), exc
    else:
        assert u.shape == (a.shape[0], 3) and np.isfinite(u).all()
    TRIED["stokeslet_velocity"] = TRIED.get("stokeslet_velocity", 0) + 1


def teardown_module(module):
    if TRIED:
        print("\nfuzz examples tried: " + ", ".join(f"{k} {v}" for k, v in TRIED.items())
              + f"; total {sum(TRIED.values())}")


# -- issue 24: the input files (calibration files, sweep specs, trajectory layouts) -------
#
# Profiles: "ci" (the default: derandomized, FUZZ_EXAMPLES examples, the same every run, so
# CI is reproducible) and "thorough" (random, 20x as many); pick one with
# SHEETLAB_FUZZ_PROFILE=thorough. The tests below take their settings from the profile.

settings.register_profile("ci", max_examples=FUZZ_EXAMPLES, derandomize=True, database=None,
                          deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
settings.register_profile("thorough", max_examples=20 * FUZZ_EXAMPLES, derandomize=False,
                          database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
_PROFILE = settings.get_profile(os.environ.get("SHEETLAB_FUZZ_PROFILE", "ci"))

_hostile_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**400, 10**400),
    st.sampled_from([0, -1, 1, 1e308, -1e308, 5e-324, 1e-308, 10**400, True, False]))
_json_scalar = st.one_of(_hostile_number, st.text(max_size=8), st.none(), st.booleans())
_json_value = st.recursive(_json_scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=12)
_LASER_KEYS = ["tan_alpha", "tan_alpha_err", "alpha_deg", "across0_px", "orientation",
               "heights_mm", "across_px", "residuals_px", "rms_px", "um_per_px", "sign"]


def _dumps(obj) -> str:
    import json

    return json.dumps(obj, allow_nan=True, default=str)   # NaN/Infinity literals too


@_PROFILE
@given(doc=st.dictionaries(st.sampled_from(_LASER_KEYS), _json_value, max_size=11),
       nest=st.integers(0, 3000))
def test_fuzz_laser_file(doc, nest, tmp_path_factory):
    """Any JSON (deep, infinite, wrong types): a calibration within its ranges or ValueError."""
    from imaging.calibration import LASER_RANGES, read_laser_file

    p = tmp_path_factory.mktemp("laser") / "l.json"
    text = _dumps(doc)
    if nest:
        text = '{"tan_alpha": 1.0, "heights_mm": ' + "[" * nest + "]" * nest + "}"
    p.write_text(text)
    try:
        cal = read_laser_file(p)
    except ValueError as exc:
        assert "laser calibration file" in str(exc) and "\n" not in str(exc)
        return
    lo, hi = LASER_RANGES["tan_alpha"]
    assert lo <= cal.tan_alpha <= hi and cal.sign in (1, -1)
    assert all(math.isfinite(v) for v in cal.heights_mm + cal.across_px + cal.residuals_px)


@_PROFILE
@given(w=_hostile_number, h=_hostile_number, f=_hostile_number, k1=_hostile_number)
def test_fuzz_camera_file(w, h, f, k1, tmp_path_factory):
    """A camera file with any numbers: a bounded calibration or ValueError."""
    import cv2

    from imaging.calibration import CAMERA_RANGES, read_camera_file

    def num(v):
        try:
            return float(v)
        except OverflowError:
            return math.inf

    p = tmp_path_factory.mktemp("camera") / "c.yml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array([[num(f), 0, 320.0], [0, num(f), 240.0], [0, 0, 1.0]]))
    fs.write("distortion_coefficients", np.array([[num(k1), 0, 0, 0, 0]]))
    fs.write("image_width", num(w))
    fs.write("image_height", num(h))
    fs.release()
    try:
        cal = read_camera_file(p)
    except ValueError as exc:
        assert "\n" not in str(exc)
        return
    assert CAMERA_RANGES["image_px"][0] <= min(cal.image_size)
    assert max(cal.image_size) <= CAMERA_RANGES["image_px"][1]
    assert np.all(np.isfinite(cal.camera_matrix)) and np.all(np.isfinite(cal.dist_coeffs))


_spec_value = st.one_of(_json_scalar, st.lists(_json_scalar, max_size=5),
                        st.lists(st.floats(0.01, 100), min_size=1, max_size=400))


@_PROFILE
@given(grid=st.dictionaries(st.sampled_from(["ev", "ca", "n_rings", "t_end", "tol", "bogus"]),
                            _spec_value, max_size=4),
       starts=st.lists(st.sampled_from(["flat", "random", "c-shape", "spiral"]), max_size=3),
       nest=st.integers(0, 2000))
def test_fuzz_sweep_spec(grid, starts, nest, tmp_path_factory):
    """Any spec (deep, huge products, wrong types): a spec of at most MAX_CASES cases, or
    ValueError with one line."""
    from sheetlab.sweep import MAX_CASES
    from sheetlab.sweep_spec import load_sweep_spec

    def lit(v):
        if isinstance(v, list):
            return "[" + ", ".join(lit(x) for x in v if x is not None) + "]"
        if v is None:
            return '"none"'
        return _toml_literal(v)

    text = "[grid]\n" + "".join(f"{k} = {lit(v)}\n" for k, v in grid.items())
    text += "".join(f"[start.{s}]\n" for s in starts)
    if nest:
        text += "[extra]\nx = " + "[" * nest + "]" * nest + "\n"
    p = tmp_path_factory.mktemp("spec") / "s.toml"
    p.write_text(text)
    try:
        spec = load_sweep_spec(p)
    except ValueError as exc:
        assert "\n" not in str(exc).strip() and len(str(exc)) < 2000
        return
    assert spec.n_cases() <= MAX_CASES


def _mutations():
    drop, attr, replace = hdf5_edits()

    values = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True),
                       st.binary(max_size=4), st.text(max_size=4),
                       st.lists(st.integers(-5, 5), min_size=0, max_size=3).map(np.asarray))
    arrays = st.tuples(st.lists(st.integers(0, 4), min_size=0, max_size=3),
                       st.sampled_from(["f8", "i8", "S2", "u1"])).map(
        lambda sd: np.zeros(sd[0], dtype=sd[1]))
    keys = st.sampled_from(["trajectory/t", "trajectory/points", "mesh/triangles",
                            "observables/kappa_y", "mesh/points0"])
    return st.one_of(
        keys.map(drop),
        st.tuples(st.sampled_from(["n_saved", "centre", "marker"]), values).map(
            lambda kv: attr(kv[0], kv[1], "/" if kv[0] == "n_saved" else "mesh")),
        st.tuples(keys, arrays).map(lambda ka: replace(*ka)))


@_PROFILE
@given(changes=st.lists(_mutations(), min_size=1, max_size=3))
def test_fuzz_trajectory_layout(changes, inputs, tmp_path_factory):
    """A trajectory with groups dropped, datasets of other ranks and types, hostile
    attributes: it opens with 1 <= n <= T frames readable, or InputError."""
    import h5py

    from sheetlab.errors import InputError
    from sheetlab.trajectory_file import open_trajectory

    p = tmp_path_factory.mktemp("traj") / "t.h5"
    shutil.copy(inputs / "sim.h5", p)
    with h5py.File(p, "r+") as f:
        for change in changes:
            try:
                change(f)
            except (KeyError, ValueError, TypeError, OSError):
                pass                                  # that mutation does not apply here
    try:
        with open_trajectory(p) as (f, n):
            assert 1 <= n <= f["trajectory/t"].shape[0]
            f["trajectory/points"][n - 1]
            tri = f["mesh/triangles"][...]
            assert tri.min() >= 0 and tri.max() < f["trajectory/points"].shape[1]
    except InputError as exc:
        assert "\n" not in str(exc)
