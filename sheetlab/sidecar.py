"""The sidecar of a video: the scales that made it, in ``<video stem>.json`` beside it.

``sheetlab render`` (:func:`sheetlab.render.write_rendered`) writes one; ``sheetlab
extract`` and ``sheetlab compare`` read it, so a rendered video's pixel size,
laser angle, frame rate, radius and shear rate are not typed again. The bundled
sample's description (``sheetlab/data/flapping_sample.json``) has the same keys.

Keys (all optional except ``um_per_px``): ``video`` (file name), ``um_per_px``
(µm/px), ``laser_angle_deg`` or ``tan_alpha``, ``fps`` (1/s), ``n_frames``,
``radius_mm``, ``shear_rate_per_s``, ``truth`` (ground-truth table beside the
video), ``simulation`` (``ev``, ``ca``, ``n_rings``, ``source``), ``render``
(size, noise, seed).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ._atomic import write_json_atomic

__all__ = ["sidecar_path", "read_sidecar", "write_sidecar", "SCALE_KEYS"]

#: The numeric keys a reader may take from a sidecar, each > 0.
SCALE_KEYS = ("um_per_px", "laser_angle_deg", "tan_alpha", "fps", "radius_mm",
              "shear_rate_per_s")


def read_json_object(path: str | os.PathLike, what: str) -> dict:
    """A JSON file holding one object, or ValueError naming ``what`` and the problem
    (unreadable, not JSON, nested past the parser's depth, not an object)."""
    p = Path(path)
    try:
        meta = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ValueError(f"cannot read {what} {str(p)!r}: {first}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{what} {str(p)!r} is not a JSON object")
    return meta


def sidecar_path(video: str | os.PathLike) -> Path:
    """``<folder>/<stem>.json`` for a video ``<folder>/<stem>.<ext>``."""
    p = Path(video)
    return p.with_name(p.stem + ".json") if p.suffix else p.with_name(p.name + ".json")


def read_sidecar(video: str | os.PathLike, *, required: bool = False) -> dict | None:
    """The sidecar of *video* (a dict), or None when there is none.

    Raises ``ValueError`` (one line, naming the file) for a sidecar that is
    not a JSON object, or whose scale keys are not positive numbers; with
    ``required``, also when there is none.
    """
    p = sidecar_path(video) if Path(video).suffix.lower() != ".json" else Path(video)
    if not p.is_file():
        if required:
            raise ValueError(f"no sidecar {str(p)!r} beside the video")
        return None
    meta = read_json_object(p, "the sidecar")
    for k in SCALE_KEYS:
        if k in meta:
            v = meta[k]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or not v > 0:
                raise ValueError(f"the sidecar {str(p)!r}: {k} must be a positive number, "
                                 f"got {v!r}")
    meta["_path"] = str(p)
    return meta


def write_sidecar(video: str | os.PathLike, meta: dict, *, path=None) -> Path:
    """Write *meta* as the sidecar of *video* (atomically); returns its path."""
    out = Path(path) if path is not None else sidecar_path(video)
    return write_json_atomic(out, {k: v for k, v in meta.items() if not k.startswith("_")})
