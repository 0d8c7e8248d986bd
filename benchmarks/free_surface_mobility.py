"""A rigid sphere of blobs below a free surface against the image correction in a/h.

The construction of ``tests/test_free_surface_mobility.py`` (200 blobs on a
Fibonacci unit sphere, epsilon = half the mean nearest spacing, the production
image kernel :func:`sim.hydro.free_surface_velocity_at`) at more heights, with
the leading-order predictions mu/mu_0 = 1 + 3/8 a/h (parallel) and
1 - 3/4 a/h (towards the surface); a is the cluster's own hydrodynamic radius.

Writes the "## Free surface: image correction of a blob sphere" section of
docs/validation.md.

Usage::

    nice -n 5 python benchmarks/free_surface_mobility.py      # ~15 s
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _docs import replace_section  # noqa: E402
from test_free_surface_mobility import EPS, POINTS, N, _drag, _surface_mobility  # noqa: E402

from sim.hydro import mobility_matrix  # noqa: E402

SECTION = "## Free surface: image correction of a blob sphere"
HS = (1.5, 2.0, 4.0, 8.0, 16.0, 32.0)


def main() -> int:
    t0 = time.perf_counter()
    m0 = mobility_matrix(POINTS, EPS)
    d0x, d0z = _drag(m0, [1, 0, 0])[0], _drag(m0, [0, 0, 1])[2]
    a = d0x / (6 * np.pi)
    lines = [("| h / a | μ∥/μ0 | 1 + 3a/8h | (μ∥/μ0 − 1) h/a | μ⊥/μ0 | 1 − 3a/4h | "
             "(μ⊥/μ0 − 1) h/a |"), "|---:|---:|---:|---:|---:|---:|---:|"]
    for h in HS:
        m = _surface_mobility(h)
        px, pz = d0x / _drag(m, [1, 0, 0])[0], d0z / _drag(m, [0, 0, 1])[2]
        lines.append(f"| {h / a:.3g} | {px:.4f} | {1 + 3 * a / (8 * h):.4f} | "
                     f"{(px - 1) * h / a:.4f} | {pz:.4f} | {1 - 3 * a / (4 * h):.4f} | "
                     f"{(pz - 1) * h / a:.4f} |")
        print(lines[-1], flush=True)
    body = f"""Written by `benchmarks/free_surface_mobility.py` ({time.perf_counter() - t0:.0f} s);
tested in `tests/test_free_surface_mobility.py`. A rigid sphere-like cluster of {N}
regularized blobs (Fibonacci points on the unit sphere, ε = {EPS:.3f} = half the mean
nearest spacing; hydrodynamic radius a = free-space drag / 6π = {a:.4f}, isotropic to
{abs(d0z / d0x - 1):.0e}) translates parallel to and towards a free surface at a height h
above its centre (the production image kernel, `sim.hydro.free_surface_velocity_at`).
Method of images: the image Stokeslet (tangential force kept, normal force reversed) at
2h gives to leading order μ∥/μ0 = 1 + (3/8) a/h (a free surface eases parallel motion;
a no-slip wall would give 1 − (9/16) a/h) and μ⊥/μ0 = 1 − (3/4) a/h (Brenner 1961),
the next terms O((a/h)³):

{chr(10).join(lines)}

(μ/μ0 − 1) h/a tends to +3/8 and −3/4 with an error falling 3-4x per doubling of h
(O((a/h)²)); free space is recovered as h → ∞; near the surface the trend holds
(parallel mobility up, normal mobility down, monotonically in h).
"""
    replace_section(ROOT / "docs" / "validation.md", SECTION, body, header="# Validation\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
