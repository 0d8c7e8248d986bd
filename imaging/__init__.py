"""imaging: camera frames of a laser line on a dark disk -> kappa(t) with known accuracy.

Pipeline (one module per job): :mod:`~imaging.frames` (lazy frame sources) ->
:mod:`~imaging.disk` (dark-disk segmentation) -> :mod:`~imaging.line`
(sub-pixel line centres: centroid, Gaussian fit, Steger) -> :mod:`~imaging.fit`
(robust parabola -> curvature and height at the centre) with
:mod:`~imaging.bitdepth` (effective bit depth), :mod:`~imaging.calibration`
(camera and laser-sheet calibration), :mod:`~imaging.overlay` (what was measured) and
:mod:`~imaging.geometry` (pixel size, sheet angle, sign, calibration,
undistortion); :mod:`~imaging.extract` runs it over a video. The ground truth
for all of it is :mod:`~imaging.synthetic`.

``imaging`` never imports ``sheetlab``. :mod:`~imaging.synthetic` (SciPy) is
imported on first use, so worker processes that only measure start faster.
"""

from .bitdepth import detect_bit_depth
from .calibration import calibrate_camera, calibrate_laser
from .disk import Disk, find_disk
from .extract import ExtractOptions, FrameMeasurement, extract_kappa, measure_frame
from .fit import LineFit, fit_laser_line
from .frames import (ArrayFrames, FrameSource, ImageFolderFrames, TiffStackFrames,
                     UnreadableFrame, VideoFrames, open_frames)
from .geometry import Calibration, Geometry, calibrate_from_frames, calibrate_tan_alpha
from .line import detect_orientation, row_line_points, steger_line_points

__all__ = ["synthetic", "Disk", "find_disk", "ExtractOptions", "FrameMeasurement", "extract_kappa",
           "measure_frame", "LineFit", "fit_laser_line", "ArrayFrames", "FrameSource",
           "ImageFolderFrames", "TiffStackFrames", "VideoFrames", "open_frames", "Calibration",
           "Geometry", "calibrate_from_frames", "calibrate_tan_alpha", "detect_orientation",
           "row_line_points", "steger_line_points", "detect_bit_depth", "calibrate_camera",
           "calibrate_laser", "UnreadableFrame"]


def __getattr__(name):
    if name == "synthetic":
        import importlib
        return importlib.import_module(".synthetic", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
