"""The simulator's argument checks, each written once (``ValueError`` in plain words)."""

from __future__ import annotations

import math

__all__ = ["finite_positive"]


def finite_positive(name: str, value) -> float:
    """``value`` as a float, checked to be a finite number > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v
