"""imaging: camera frames of a laser line on a dark disk -> kappa(t) with known accuracy.

Pipeline (one module per job): :mod:`~imaging.frames` (lazy frame sources) ->
:mod:`~imaging.disk` (dark-disk segmentation) -> :mod:`~imaging.line`
(sub-pixel line centres: centroid, Gaussian fit, Steger) -> :mod:`~imaging.fit`
(robust parabola -> curvature and height at the centre) with
:mod:`~imaging.bitdepth` (effective bit depth), :mod:`~imaging.calibration`
(camera and laser-sheet calibration), :mod:`~imaging.overlay` (what was found) and
:mod:`~imaging.geometry` (pixel size, sheet angle, sign, calibration,
undistortion); :mod:`~imaging.measure` measures one frame with
:mod:`~imaging.options`' validated options, and :mod:`~imaging.extract` runs it
over a video (work units in :mod:`~imaging._rows`, the process pool in
:mod:`~imaging._pool`). The ground truth
for all of it is :mod:`~imaging.synthetic`.

``imaging`` never imports ``sheetlab``. Its modules are imported on first use, so
worker processes that only measure start faster and the command line starts quickly.
"""

import importlib

#: public name -> submodule; loaded on first use (PEP 562), so ``import imaging`` is
#: cheap and ``sheetlab --help`` starts neither numba nor OpenCV.
_EXPORTS = {
    "detect_bit_depth": "bitdepth", "calibrate_camera": "calibration",
    "calibrate_laser": "geometry", "Disk": "disk", "find_disk": "disk",
    "ExtractOptions": "options", "FrameMeasurement": "measure", "extract_kappa": "extract",
    "measure_frame": "measure", "LineFit": "fit", "fit_laser_line": "fit",
    "ArrayFrames": "frames", "FrameSource": "frames", "ImageFolderFrames": "frames",
    "TiffStackFrames": "frames", "UnreadableFrame": "frames", "VideoFrames": "frames",
    "open_frames": "frames", "as_frames": "frames", "CHANNELS": "frames", "Roi": "roi",
    "annotate": "overlay", "Calibration": "geometry",
    "Geometry": "geometry", "calibrate_from_frames": "geometry",
    "calibrate_tan_alpha": "geometry", "detect_orientation": "line",
    "row_line_points": "line", "steger_line_points": "line",
}
_SUBMODULES = ("synthetic",)

__all__ = [*_SUBMODULES, *_EXPORTS]


def __getattr__(name: str):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    try:
        mod = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
