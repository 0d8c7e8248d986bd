"""OpenCV, imported without its side effect on the environment.

opencv-python's loader appends its library folder to ``LD_LIBRARY_PATH`` in
``os.environ`` when ``cv2`` is first imported. The libraries are loaded by then,
so the variable is put back as it was: importing :mod:`imaging` changes no
environment variable. Modules of :mod:`imaging` use ``from ._cv import cv2``.
"""

import os

_saved = os.environ.get("LD_LIBRARY_PATH")
import cv2  # noqa: E402

if _saved is None:
    os.environ.pop("LD_LIBRARY_PATH", None)
else:
    os.environ["LD_LIBRARY_PATH"] = _saved
del _saved

__all__ = ["cv2"]
