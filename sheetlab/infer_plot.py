"""Plots of an inference: the record against library runs, and the posterior."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_record_vs_runs", "plot_posterior", "library_curves"]


def plot_record_vs_runs(x, y, runs, *, ax=None):
    """The record (strain, a kappa) and library runs overlaid by the best shift.

    ``runs`` is a list of ``(label, strain, a_kappa)``; each run is shifted by
    :func:`sheetlab.compare.align_shift` onto the record (as ``compare`` does).
    """
    from .compare import align_shift
    from .plots import new_axes

    ax = ax if ax is not None else new_axes(figsize=(7.5, 3.6))
    ax.plot(x, y, ".", ms=2.5, color="k", label="record")
    for (label, xs, ys), colour in zip(runs, ("C3", "C0", "C2", "C1")):
        sel = (xs >= x[0] - 0.6 * 15) & (xs <= xs[-1])
        try:
            shift, corr, _ = align_shift(x, y, xs[sel], ys[sel], max_shift=0.6 * 15.0,
                                         centre=x[0] - xs[sel][0])
        except ValueError:
            continue
        ax.plot(xs + shift, ys, "-", lw=1.0, color=colour, label=f"{label} (r = {corr:.2f})")
    ax.set_xlim(x[0], x[-1])
    ax.set_xlabel(r"strain $\dot\gamma t$")
    ax.set_ylabel(r"$a\kappa$")
    ax.legend(fontsize=7, loc="upper right")
    return ax


def plot_posterior(result, *, ax=None):
    """E_V marginal with its interval, or (``--ca free``) the joint posterior and its ridge."""
    from .plots import new_axes

    ax = ax if ax is not None else new_axes(figsize=(4.5, 3.6))
    post = result.posterior
    if post is None:
        ax.text(0.5, 0.5, f"{result.regime}: no posterior", ha="center", va="center",
                transform=ax.transAxes)
        return ax
    if post.ca.size == 1:
        dle = np.gradient(np.log(post.ev))
        ax.plot(post.ev, post.ev_marginal / dle, color="k")
        sel = (post.ev >= result.ev_lo) & (post.ev <= result.ev_hi)
        ax.fill_between(post.ev[sel], 0, (post.ev_marginal / dle)[sel], color="C0", alpha=0.3,
                        label=f"{100 * result.level:g} % interval")
        ax.axvline(result.ev, color="C3", lw=1, label=f"median {result.ev:.3g}")
        ax.set_xscale("log")
        ax.set_xlabel(r"$E_V$")
        ax.set_ylabel(r"posterior density per $\ln E_V$")
        ax.legend(fontsize=7, loc="upper right")
        return ax
    d = post.density
    ax.pcolormesh(post.ev, post.ca, d, shading="auto", cmap="Blues")
    show_ridge = bool(result.ridge) and "not separated" in result.identifiability
    if show_ridge:
        s, c = result.ridge
        ax.plot(np.exp(s * np.log(post.ca) + c), post.ca, "C3--", lw=1,
                label=rf"ridge $E_V \propto Ca^{{{s:.2g}}}$")
    ax.plot([result.ev], [result.ca], "C3o", ms=4)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$E_V$")
    ax.set_ylabel("Ca")
    if show_ridge:
        ax.legend(fontsize=7, loc="upper right")
    if not math.isfinite(result.ev):
        ax.set_title("no posterior")
    return ax


def library_curves(result, library, design, *, n_max: int = 3):
    """``[(label, strain, a_kappa)]`` of the library runs nearest the median and the
    interval's edges (at the library Ca nearest the answer's), read through the laser."""
    lib = result.library
    base = lib[lib["n_rings"] == lib["n_rings"].min()]
    if not math.isfinite(result.ev):
        return []
    cas = np.unique(base["ca"].to_numpy(float))
    ca = float(cas[np.argmin(np.abs(np.log(cas / result.ca)))])
    row = base[np.isclose(base["ca"], ca) & (base["regime"] == "flapping")]
    if row.empty:
        return []
    evs = row["ev"].to_numpy(float)
    out, seen = [], set()
    for label, target in (("best", result.ev), ("interval low", result.ev_lo),
                          ("interval high", result.ev_hi)):
        ev = float(evs[np.argmin(np.abs(np.log(evs / target)))])
        if ev in seen:
            continue
        seen.add(ev)
        entry = library.get(design.settings(ev, ca))
        if entry is None:
            continue
        xs, ys = library.laser(entry, laser_angle_deg=design.laser_angle_deg, x0=design.laser_x0)
        out.append((f"{label}: library run E_V {ev:g}, Ca {ca:g}", xs, ys))
        if len(out) >= n_max:
            break
    return out
