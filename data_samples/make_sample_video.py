"""Make the synthetic sample video ``flapping_sample.avi`` and its ground truth.

A dark disk (a = 11.4 mm) seen from above at 50 um/px (512 x 512 px, radius
228 px; half the experiment's resolution to keep the file small) flaps like
the disk of the paper: along the laser line its curvature follows
``a kappa(t) = 1.0 sin(2 pi gamma_dot t / 15.1)`` with a weaker opposite
curvature across (a saddle, negative Gaussian curvature), a slow drift of its
height and of its position in the image, sheet angle 45 deg, shear rate
3 1/s, 10 frames/s, 200 frames (60 strain units: four flapping periods, so
the period estimators see three full cycles after any phase). The laser line is a Gaussian of sigma
1.5 px whose core clips at full scale; noise sigma 3 grey levels; a weaker
line on the background; an illumination gradient. Frame 60 is all black
(a dropped frame) and frame 100 has no laser line: both must be flagged.

Written with MJPG at quality 100 (encodes and decodes with
opencv-python-headless everywhere). The ground truth
``flapping_sample_truth.csv`` has, per frame, ``frame, time_s, strain,
kappa_per_m, a_kappa, height_m, ok, kappa_line_per_m, a_kappa_line`` (``ok``
False where the frame cannot be measured); ``kappa_per_m`` and ``height_m``
are those of the sheet/surface intersection curve at the disk centre (see
:func:`imaging.synthetic.true_kappa`), height relative to the sheet level at
the disk centre's column.

``kappa_line_per_m`` is what a perfect camera reads with the paper's method:
the same robust parabola (:func:`imaging.fit.fit_laser_line`) fitted to the
exact intersection curve (:attr:`imaging.synthetic.SyntheticTruth.across_px`,
one point per image row) over the part of the line the extractor uses (rows
within ``R - margin`` of the centre, inside the disk, with the extractor's
default rim margin ``max(3 k, 0.03 R)``, ``k = ceil(3 line_sigma)``). On a
saddle the whole-line parabola reads the line's mean curvature, not the
centre's: the intersection curve ``z(s)`` with ``z = z0 + kappa_y s^2/2 +
kappa_x (z / tan alpha)^2 / 2`` has a quartic part, so the fitted
``|a kappa|`` falls below the centre value, by ``0.044 (a kappa)^3`` here
(to leading order ``(3/14) (kappa_x/kappa_y) (L/a)^2 (a kappa)^3`` for a
line of half-length ``L``, 0.86-0.93 a once the bent line meets the rim
margin; ``tests/test_imaging_cli.py`` checks the columns against the
closed-form curve). The imaging error is the extracted value against
``a_kappa_line`` (max 0.0009 for this video); the method's bias is
``a_kappa_line - a_kappa`` (max 0.044).

The description ``flapping_sample.json`` (read by ``sheetlab demo``) holds the
calibration and the physical conditions: a soft elastomer disk (E = 35.6 kPa,
h = 288 um, nu = 0.5, a = 11.4 mm) in glycerol (eta = 1 Pa s, rho = 1200
kg/m^3) at 3 1/s, chosen so that E_V = 47 and Ca = 0.01 as in the paper's
Fig. 2 simulations.

Run: ``python data_samples/make_sample_video.py`` (about half a minute); it writes
into ``sheetlab/data/``, the package data that ``sheetlab demo`` reads.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from imaging import synthetic as S
from imaging.fit import fit_laser_line
from imaging.line import line_window

HERE = Path(__file__).resolve().parent
#: The sample ships with the package (sheetlab/data/, read by ``sheetlab demo``
#: through importlib.resources); this script is what made it.
DATA = HERE.parent / "sheetlab" / "data"
A = 11.4e-3          # disk radius, m
UM_PER_PX = 50.0
SHAPE = (512, 512)
FPS = 10.0
SHEAR_RATE = 3.0     # 1/s
PERIOD = 15.1        # flapping period, strain units
N = 200
ANGLE = 45.0
LINE_SIGMA_PX = 1.5


def line_kappa(tr: S.SyntheticTruth, *, line_sigma_px: float = LINE_SIGMA_PX) -> float:
    """Curvature (1/m) a perfect camera reads: :func:`imaging.fit.fit_laser_line`
    on the exact line centre over the rows the extractor fits.

    Parameters
    ----------
    tr : SyntheticTruth
        Truth of one rendered frame (vertical line: one point per image row).
    line_sigma_px : float
        Line sigma, px: sets the extractor's default rim margin.
    """
    cx, cy = tr.disk_centre_px
    R = tr.disk_radius_px
    k, _ = line_window(line_sigma_px)
    rm = R - max(3.0 * k, 0.03 * R)  # imaging.extract.measure_frame's default margin
    al, ac = tr.along_px, tr.across_px
    use = ((al >= np.ceil(cy - rm)) & (al <= np.floor(cy + rm))
           & (np.hypot(al - cy, ac - cx) <= rm))
    px = UM_PER_PX * 1e-6
    fit = fit_laser_line(al[use] * px, ac[use] * px, tan_alpha=math.tan(math.radians(ANGLE)),
                         centre_along_m=cy * px, reference_across_m=cx * px)
    if not fit.ok:
        raise RuntimeError(f"exact line did not fit: {fit.reason}")
    return fit.kappa_per_m


#: kappa_x / kappa_y of the saddle (the weaker, opposite curvature across the line)
ACROSS_RATIO = -0.3


def frame_params(i: int) -> dict:
    """The surface and placement of frame *i*: ``time_s``, ``strain``,
    ``kappa_y_per_m`` (along the line), ``kappa_x_per_m`` (across), ``z0_m``
    (height at the disk centre) and the disk centre ``cx_px, cy_px``."""
    t = i / FPS
    strain = SHEAR_RATE * t
    k = 1.0 * math.sin(2 * math.pi * strain / PERIOD) / A
    return dict(time_s=t, strain=strain, kappa_y_per_m=k, kappa_x_per_m=ACROSS_RATIO * k,
                z0_m=0.3e-3 * math.sin(2 * math.pi * t / 11.0),
                cx_px=255.5 + 6.0 * math.sin(2 * math.pi * t / 9.0),
                cy_px=255.5 + 4.0 * math.cos(2 * math.pi * t / 13.0))


def main(out_dir: Path = DATA, seed: int = 2026) -> None:
    rng = np.random.default_rng(seed)
    frames, rows = [], []
    for i in range(N):
        fp = frame_params(i)
        t, strain, cx, cy = fp["time_s"], fp["strain"], fp["cx_px"], fp["cy_px"]
        height = S.saddle(fp["kappa_y_per_m"], fp["kappa_x_per_m"], z0_m=fp["z0_m"])
        peak = 0.0 if i == 100 else 320.0
        f, tr = S.render_frame(height, shape=SHAPE, um_per_px=UM_PER_PX, disk_centre_px=(cx, cy),
                               disk_radius_px=A / (UM_PER_PX * 1e-6), laser_angle_deg=ANGLE,
                               line_sigma_px=LINE_SIGMA_PX, line_peak=peak, disk_level=18.0,
                               background_level=140.0, background_line_peak=50.0,
                               background_z_m=-4e-3, gradient=(0.08, -0.05),
                               blur_sigma_px=0.5, noise_sigma=3.0, rng=rng)
        ok = i not in (60, 100)
        kl = line_kappa(tr)
        if i == 60:
            f = np.zeros_like(f)
        frames.append(f)
        rows.append(dict(frame=i, time_s=t, strain=strain, kappa_per_m=tr.kappa_per_m,
                         a_kappa=A * tr.kappa_per_m, height_m=tr.height_m, ok=ok,
                         kappa_line_per_m=kl, a_kappa_line=A * kl))
    S.write_video(out_dir / "flapping_sample.avi", frames, FPS, fourcc="MJPG")
    pd.DataFrame(rows).to_csv(out_dir / "flapping_sample_truth.csv", index=False)
    meta = {
        "description": "synthetic laser-line video of a flapping disk (ground truth in 'truth')",
        "video": "flapping_sample.avi", "truth": "flapping_sample_truth.csv",
        "um_per_px": UM_PER_PX, "laser_angle_deg": ANGLE, "fps": FPS,
        "radius_mm": A * 1e3, "shear_rate_per_s": SHEAR_RATE,
        "material": {"young_pa": 35.623e3, "thickness_m": 288.0e-6, "poisson": 0.5},
        "fluid": {"viscosity_pa_s": 1.0, "density_kg_m3": 1.2e3},
        "seed": seed, "period_strain": PERIOD,
    }
    (out_dir / "flapping_sample.json").write_text(json.dumps(meta, indent=2) + "\n")


if __name__ == "__main__":
    main()
