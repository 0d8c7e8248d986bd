"""All figures live in sheetlab.plots, take ax=None (or axes=None) and return what they drew
into; the command line's defaults shown and shared (issue 21)."""

import inspect

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

import sheetlab.plots as plots
from sheetlab.plots import new_axes


def test_every_plot_function_takes_ax_none():
    funcs = [getattr(plots, n) for n in plots.__all__ if n.startswith("plot_")]
    assert len(funcs) >= 7
    for f in funcs:
        params = inspect.signature(f).parameters
        name = "axes" if "axes" in params else "ax"
        assert params[name].default is None and params[name].kind == params[name].KEYWORD_ONLY


def _calls():
    from sim import disk_mesh

    m = disk_mesh(3)
    x = np.arange(0.0, 60.0, 0.5)
    k = pd.DataFrame({"strain": x, "a_kappa": np.sin(x / 2)})
    sweep = pd.DataFrame({"ev": [10.0, 20.0], "perturbation": ["random", "c-shape"],
                          "amplitude": [1e-4, 0.1], "regime": ["flat/rolling", "flapping"],
                          "delta_z": [1e-8, 0.3], "a_kappa_max": [0.0, 1.0]})
    growth = pd.DataFrame({"ev": [10.0, 10.0, 20.0], "growth_rate": [-0.1, 0.0, 0.1],
                           "shape": ["S", "M", "S"]})
    pts = m.points
    return [
        (plots.plot_kappa_overlay, (k, k), {}),
        (plots.plot_kappa_max_vs_ev, (sweep,), {}),
        (plots.plot_disk_snapshot, (pts, m.triangles), {}),
        (plots.plot_bifurcation, (sweep,), {}),
        (plots.plot_growth_rates, (growth,), {}),
    ], (m, pts)


def test_plot_functions_draw_into_the_given_axes():
    calls, _ = _calls()
    for f, args, kw in calls:
        ax = new_axes()
        assert f(*args, ax=ax, **kw) is ax, f.__name__
        assert f(*args, **kw) is not None


def test_multi_panel_plots_take_and_return_axes():
    _, (m, pts) = _calls()
    axes = new_axes(2, 1)
    out = plots.plot_observables(np.arange(3.0), {"a": np.zeros(3), "b": np.ones(3)}, axes=axes)
    assert list(out) == list(axes)
    shapes = [np.asarray(pts[:, 0], dtype=complex), np.asarray(pts[:, 1], dtype=complex)]
    axes = new_axes(1, 2)
    out = plots.plot_mode_shapes(pts, m.triangles, shapes, ["a", "b"], axes=axes)
    assert list(out) == list(axes.ravel())
    assert len(plots.plot_mode_shapes(pts, m.triangles, shapes, ["a", "b"])) == 2


def test_old_import_paths_still_work():
    from sheetlab.plot_bifurcation import plot_bifurcation
    from sheetlab.stability import plot_growth_rates

    assert plot_bifurcation is plots.plot_bifurcation
    assert plot_growth_rates is plots.plot_growth_rates


def test_simulate_help_shows_the_defaults(capsys):
    from sheetlab.cli import main

    assert main(["simulate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for flag, default in (("--n-rings", "default 8"), ("--perturbation", "default c-shape"),
                          ("--amplitude", "default 0.0001"), ("--save-every", "default 0.5")):
        i = text.index(f"{flag} ", text.index("options:"))
        assert default in text[i:i + 400], flag
    assert "measured on" not in text


def test_n_rings_default_is_one_for_simulate_demo_and_sweep():
    from sheetlab.cli import build_parser
    from sheetlab.commands.demo import DEMO_N_RINGS
    from sheetlab.commands.simulate import DEFAULT_N_RINGS, _resolve
    from sheetlab.sweep import SweepCase

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    sweep_default = next(a.default for a in sub["sweep"]._actions if a.dest == "n_rings")
    demo_default = next(a.default for a in sub["demo"]._actions if a.dest == "n_rings")
    assert DEFAULT_N_RINGS == DEMO_N_RINGS == sweep_default == demo_default == 8
    assert SweepCase.__dataclass_fields__["n_rings"].default == 8
    args = sub["simulate"].parse_args(["--ev", "47", "--out", "x.h5"])
    assert _resolve(args)[1].n_rings == DEFAULT_N_RINGS


@pytest.mark.parametrize("name", ["pipeline", "conditions", "compare", "plots", "render",
                                  "sidecar", "uncertain", "experiment_spec"])
def test_no_timings_in_my_docstrings(name):
    import importlib

    mod = importlib.import_module(f"sheetlab.{name}")
    src = inspect.getsource(mod)
    assert "measured on" not in src and " s on 2 cores" not in src
