"""Validation shared by the frozen range configs of the renderer (camera effects, light from
above, the medium, pool textures, gate families): one wording for every error."""

from __future__ import annotations


def check_probabilities(cfg, names) -> None:
    """Each named field is a probability in [0, 1]."""
    for name in names:
        value = getattr(cfg, name)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{type(cfg).__name__}.{name} must be a probability in [0, 1], got {value}")


def check_ranges(cfg, names, low: float = 0.0) -> None:
    """Each named field is a (lo, hi) pair with low <= lo <= hi."""
    for name in names:
        lo, hi = getattr(cfg, name)
        if not low <= lo <= hi:
            raise ValueError(f"{type(cfg).__name__}.{name} must be (low, high) with {low:g} <= low <= high, "
                             f"got {(lo, hi)}")
