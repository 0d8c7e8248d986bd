"""Measurement options: :class:`ExtractOptions` (validated, picklable).

One job: say what a measurement of one frame may use and reject what makes no
sense (``ValueError`` in plain words) before any frame is read. Used by
:mod:`imaging.measure` (one frame) and :mod:`imaging.extract` (a video).
"""

from __future__ import annotations

from dataclasses import dataclass

from .bitdepth import check_bit_depth
from .fit import FIT_METHODS
from .geometry import Geometry
from .line import METHODS, line_window
from .roi import Roi, as_roi

__all__ = ["ExtractOptions"]


@dataclass(frozen=True)
class ExtractOptions:
    """Everything :func:`~imaging.measure.measure_frame` needs (picklable, validated).

    Attributes
    ----------
    geometry : Geometry, optional
        Pixel size, tan(alpha), sign, optional undistortion (needed to measure;
        :func:`~imaging.extract.extract_kappa` sets it from its ``geometry``).
    method : {"centroid", "gaussian", "steger", "parabola3"}
        Line-centre estimator (see :mod:`imaging.line`).
    line_sigma_px : float
        Gaussian sigma of the line across it, px (window, Steger scale).
    orientation : {"auto", "vertical", "horizontal"}
    fit_method : {"irls", "ransac"}
    disk_px : (cx, cy, r), optional
        Fixed disk (full-frame px) instead of segmenting each frame.
    roi : Roi, optional
        Only this part of the frame is used (disk detection and measurement);
        ``Roi(x, y, w, h)`` or ``"x,y,w,h"`` (px).
    no_disk : bool
        Measure the line over the whole region of interest (or frame) with
        no disk (flat targets; a disk filling the view). Kappa and height are
        then evaluated at the region's centre.
    bit_depth : int, optional
        Effective bit depth of integer frames (8, 10, 12, 14, 16); default
        found per frame from its dtype and data (see :mod:`imaging.bitdepth`).
        Grey-level thresholds (``min_contrast``) and the saturation level
        scale with it.
    margin_px : float, optional
        Points closer than this to the rim are not used (default
        ``max(min(3 k, k + 10), 0.03 r)``, ``k`` the window half-width: 15 px
        for the default line sigma; a wide line's window no longer eats the
        disk).
    min_contrast : float
        Smallest line peak above background, 8-bit grey levels (scaled to
        the frame's effective bit depth).
    min_amp_frac : float
        Rows whose peak is below this fraction of the median peak are dropped.
    max_gap_frac : float
        A gap along the line longer than this fraction of the radius ->
        "broken line".
    min_span_frac : float
        The points must reach this fraction of the usable radius on both
        sides of the centre.
    max_rms_px : float
        A fit with a larger RMS residual is flagged.
    min_points : int
    fit_halfwidth_frac : float
        Fit only points within this fraction of the usable radius from the
        centre (1: the whole line, as in the paper). A parabola through the
        whole line gives the line's mean curvature; a smaller window gets
        closer to the curvature *at* the centre for non-parabolic shapes
        (saddles) at the price of more noise.
    reference_across_px : float, optional
        Across position (full-frame px) of the line on the plane z = 0; the
        default is the disk centre's, so ``height_m`` is the height above the
        level where the sheet meets the disk-centre column (row).
    roll_deg : float
        Camera roll: angle (degrees, |roll| < 45) between the sheet's trace
        on a flat surface and the image's along axis (the rows' direction of
        a vertical line, the columns' of a horizontal one), positive when the
        trace's across position grows along +along. The line points are
        rotated by it about the disk centre before the fit, so the parabola
        is fitted in the sheet's own frame. A straight line on a flat target
        (``sheetlab inspect`` reports its slope) gives it: roll =
        atan(slope). Left at 0 on a rolled camera, a parabola is fitted to a
        rotated curve: a·kappa off by ~0.02 at 5 degrees, ~0.09 at 10 (a
        C-shape with a·kappa = 1.5), with an error bar that does not cover it.
    """
    geometry: Geometry | None = None
    method: str = "centroid"
    line_sigma_px: float = 1.5
    orientation: str = "auto"
    fit_method: str = "irls"
    disk_px: tuple[float, float, float] | None = None
    roi: Roi | None = None
    no_disk: bool = False
    bit_depth: int | None = None
    margin_px: float | None = None
    min_contrast: float = 20.0
    min_amp_frac: float = 0.3
    max_gap_frac: float = 0.25
    min_span_frac: float = 0.5
    max_rms_px: float = 1.5
    min_points: int = 20
    fit_halfwidth_frac: float = 1.0
    reference_across_px: float | None = None
    roll_deg: float = 0.0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {tuple(METHODS)}, got {self.method!r}")
        if self.fit_method not in FIT_METHODS:
            raise ValueError(f"fit method must be one of {FIT_METHODS}, got {self.fit_method!r}")
        if self.orientation not in ("auto", "vertical", "horizontal"):
            raise ValueError("orientation must be auto, vertical or horizontal, "
                             f"got {self.orientation!r}")
        line_window(self.line_sigma_px)
        if not (isinstance(self.roll_deg, (int, float)) and abs(float(self.roll_deg)) < 45.0):
            raise ValueError(f"roll_deg must be a number in (-45, 45) degrees, got "
                             f"{self.roll_deg!r}")
        if not 0.0 < self.fit_halfwidth_frac <= 1.0:
            raise ValueError(f"fit_halfwidth_frac must be in (0, 1], got {self.fit_halfwidth_frac}")
        if self.disk_px is not None:
            if len(self.disk_px) != 3 or not self.disk_px[2] > 0:
                raise ValueError(f"disk_px must be (cx, cy, r) with r > 0, got {self.disk_px}")
        if self.no_disk and self.disk_px is not None:
            raise ValueError("a fixed disk and measuring without a disk exclude each other")
        check_bit_depth(self.bit_depth)
        object.__setattr__(self, "roi", as_roi(self.roi))
