"""The medium beyond uniform water (``--randomization full``): turbidity that varies across
the view (patches of suspended sediment) and bubbles (bright rings of forward-scattered
light, from thrusters or divers). Drawn from the generator handed in; labels untouched."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gatevision.sim.camera import REFERENCE_WIDTH
from gatevision.sim.checks import check_probabilities, check_ranges


@dataclass(frozen=True)
class MediumEffects:
    p_turbidity: float = 0.6
    turbidity: tuple[float, float] = (0.1, 0.5)
    """Relative spread of the attenuation across the view (the effective range is scaled by
    1 + x * noise, a smooth field clipped to [0.5, 2])."""
    p_bubbles: float = 0.25
    bubbles: tuple[int, int] = (5, 60)
    radius_px: tuple[float, float] = (1.0, 6.0)
    """At a 416-pixel-wide image; scaled with the width."""

    def __post_init__(self) -> None:
        check_probabilities(self, ("p_turbidity", "p_bubbles"))
        check_ranges(self, ("turbidity", "bubbles", "radius_px"))


def turbid_range(rng_range: np.ndarray, rng: np.random.Generator, fx: MediumEffects = MediumEffects()) -> np.ndarray:
    """Range per pixel scaled by a smooth turbidity field (with probability ``p_turbidity``):
    the water model then attenuates patches more or less (``apply_water``'s exp(-beta r))."""
    if rng.random() >= fx.p_turbidity:
        return rng_range
    h, w = rng_range.shape
    grid = rng.normal(0.0, 1.0, (5, 5)).astype(np.float32)
    field = cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
    scale = np.clip(1.0 + rng.uniform(*fx.turbidity) * field, 0.5, 2.0).astype(np.float32)
    return (rng_range * scale).astype(np.float32)


def add_bubbles(image: np.ndarray, rng: np.random.Generator, fx: MediumEffects = MediumEffects()) -> np.ndarray:
    """Bright-rimmed bubbles (with probability ``p_bubbles``), more of them near the bottom
    of a rising column, on a uint8 RGB image."""
    if rng.random() >= fx.p_bubbles:
        return image
    h, w = image.shape[:2]
    out = image.astype(np.float32)
    layer = np.zeros((h, w), np.float32)
    column = rng.uniform(0.1, 0.9) * w
    for _ in range(int(rng.integers(fx.bubbles[0], fx.bubbles[1] + 1))):
        r = rng.uniform(*fx.radius_px) * w / REFERENCE_WIDTH
        x = int(np.clip(rng.normal(column, 0.12 * w), 0, w - 1))
        y = int(rng.uniform(0, h))
        cv2.circle(layer, (x, y), max(1, int(round(r))), float(rng.uniform(0.4, 1.0)), thickness=max(1, int(r / 3)),
                   lineType=cv2.LINE_AA)
    layer = cv2.GaussianBlur(layer, (0, 0), max(0.5, w / 800))
    out += 255.0 * layer[..., None] * np.array([0.9, 1.0, 1.0], np.float32)
    return np.clip(out, 0, 255).astype(np.uint8)
