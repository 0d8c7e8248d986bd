"""imaging's argument checks, each written once (``ValueError`` in plain words)."""

from __future__ import annotations

import math

__all__ = ["finite_positive", "laser_angle"]


def finite_positive(name: str, value) -> float:
    """``value`` as a float, checked to be a finite number > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def laser_angle(value) -> float:
    """A laser-sheet angle to the disk plane, degrees, checked to lie in (0, 90)."""
    a = float(value)
    if not (0.0 < a < 90.0):
        raise ValueError(f"laser angle must be in (0, 90) degrees, got {value}")
    return a
