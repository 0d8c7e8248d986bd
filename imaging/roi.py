"""The region of interest: one type, one convention, one check.

:class:`Roi` is OpenCV's rectangle as the command line writes it,
``x, y, w, h`` (left column, top row, width, height; px, full frame). Everything
in :mod:`imaging` takes a ``Roi``; :meth:`Roi.check` is the one place that
says whether it fits a frame.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Roi"]


@dataclass(frozen=True)
class Roi:
    """A rectangle of the frame, px: ``x, y`` its top-left pixel, ``w, h`` its size.

    Raises
    ------
    ValueError
        Non-integer values, ``x`` or ``y`` < 0, or ``w``, ``h`` < 1.
    """
    x: int
    y: int
    w: int
    h: int

    def __post_init__(self):
        for name in ("x", "y", "w", "h"):
            v = getattr(self, name)
            if isinstance(v, bool) or not float(v).is_integer():
                raise ValueError(f"roi {name} must be an integer number of px, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.x < 0 or self.y < 0 or self.w < 1 or self.h < 1:
            raise ValueError(f"roi x,y,w,h needs x, y >= 0 and w, h >= 1, got {self.text}")

    @classmethod
    def parse(cls, text: str) -> Roi:
        """``"x,y,w,h"`` -> Roi (ValueError naming the problem)."""
        parts = [t.strip() for t in str(text).split(",")]
        if len(parts) != 4 or not all(parts):
            raise ValueError(f"roi takes 4 comma-separated integers x,y,w,h, got {text!r}")
        try:
            vals = [int(t) for t in parts]
        except ValueError:
            raise ValueError(f"roi takes 4 comma-separated integers x,y,w,h, got {text!r}") \
                from None
        return cls(*vals)

    @property
    def text(self) -> str:
        """``"x,y,w,h"``, as on the command line."""
        return f"{self.x},{self.y},{self.w},{self.h}"

    @property
    def rows(self) -> slice:
        return slice(self.y, self.y + self.h)

    @property
    def cols(self) -> slice:
        return slice(self.x, self.x + self.w)

    def contains(self, col: float, row: float) -> bool:
        """Whether the point (column, row), px, lies inside."""
        return self.x <= col < self.x + self.w and self.y <= row < self.y + self.h

    def check(self, shape) -> None:
        """Raise ValueError unless the rectangle lies inside a frame of ``shape`` (H, W, ...)."""
        H, W = int(shape[0]), int(shape[1])
        if self.x + self.w > W or self.y + self.h > H:
            raise ValueError(f"region of interest {self.text} (x,y,w,h) is not inside the "
                             f"{W}x{H} px frame")

    def crop(self, frame):
        """``frame[rows, cols]`` after :meth:`check`."""
        self.check(frame.shape)
        return frame[self.rows, self.cols]


def as_roi(value) -> Roi | None:
    """None, a Roi, or ``"x,y,w,h"`` -> Roi or None (anything else: ValueError)."""
    if value is None or isinstance(value, Roi):
        return value
    if isinstance(value, str):
        return Roi.parse(value)
    raise ValueError(f"roi must be an imaging.Roi(x, y, w, h) or 'x,y,w,h', got {value!r}")
