"""Run a simulation into a trajectory file, with a progress bar: shared by the CLI commands."""

from __future__ import annotations

import sys

from sim.mesh import Mesh, sheet_mesh
from sim.params import SheetParams, SimConfig
from sim.run import RunResult, SimulationBlowup, resolve_epsilon, run_simulation

from . import __version__
from ._atomic import check_space
from .trajectory_file import TrajectoryWriter

__all__ = ["simulate_to_file", "run_attrs"]


def run_attrs(params: SheetParams, config: SimConfig, mesh: Mesh, **extra) -> dict:
    """Every parameter of a run, as recorded in the trajectory file's root attributes.

    ``config`` has its epsilon resolved (:func:`sim.run.resolve_epsilon`).
    """
    if config.epsilon is None:
        raise ValueError("run_attrs needs the resolved epsilon (sim.run.resolve_epsilon)")
    return {**config.as_dict(), "ev": params.ev, "ca": params.ca, "kb_ratio": params.kb_ratio,
            "epsilon": config.epsilon, "n_nodes": mesh.n_nodes, "n_triangles": mesh.n_triangles,
            "package_version": __version__, **extra}


def simulate_to_file(params: SheetParams, config: SimConfig, out, *, mesh: Mesh | None = None,
                     overwrite: bool = False, progress: bool = True,
                     extra_attrs: dict | None = None,
                     limits: dict | None | str = "default") -> RunResult:
    """Run :func:`sim.run.run_simulation` writing every save to ``out`` (HDF5).

    The file's ``status`` ends as "complete", "blew-up" (the exception is
    re-raised after the file is closed, valid up to its last save),
    "interrupted" or "failed". ``limits`` as in :func:`sim.run.run_simulation`
    (checked here, before the mesh is built or the file created, and not again
    by the run; ``None`` where the caller checked). The default epsilon is
    resolved here too, once, for the file's attributes and the run.
    """
    if limits is not None:
        from sim.estimate import enforce_limits

        enforce_limits(config, limits, n_nodes=None if mesh is None else mesh.n_nodes)
    if mesh is None:
        mesh = sheet_mesh(config.shape, config.n_rings, config.aspect_ratio,
                          config.triangulation)
    config = resolve_epsilon(config, mesh)
    writer = TrajectoryWriter(out, mesh, run_attrs(params, config, mesh, **(extra_attrs or {})),
                              overwrite=overwrite)
    n_saves = int(config.t_end / config.save_every) + 2
    check_space(writer.path.parent, n_saves * writer.frame_bytes() + writer.MARGIN,
                what=f"the trajectory ({n_saves} frames of {mesh.n_nodes} nodes)")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.t_end, unit="strain", desc="simulate", file=sys.stderr,
                   bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} strain [{elapsed}<{remaining}]")
    try:
        result = run_simulation(params, config, writer=writer, mesh=mesh,
                                progress=bar.update if bar else None, limits=None)
    except SimulationBlowup as exc:
        writer.close("blew-up", str(exc), {"blowup_t": exc.t, "blowup_cause": exc.cause,
                                           "safe_dt": exc.safe_dt or 0.0})
        raise
    except KeyboardInterrupt:
        writer.close("interrupted", "stopped by the user")
        raise
    except BaseException:
        writer.close("failed", "the run stopped on an internal error")
        raise
    finally:
        if bar:
            bar.close()
    extra = {f"integrator_{k}": v for k, v in result.integrator.items() if k != "integrator"}
    extra["wall_s"] = result.wall_s
    writer.close("complete", "", extra)
    return result
