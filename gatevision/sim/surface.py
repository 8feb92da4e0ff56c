"""Light from above, as a camera under water sees it (``--randomization full``).

- Snell's window: looking up, the sky is compressed into a cone of half-angle
  asin(1 / 1.333) = 48.6 deg around the vertical; beyond it the surface reflects the pool
  totally (dark). The cone's edge is rippled by the waves and rimmed bright.
- Sun glint: bright specks on the surface inside the window, where wave facets point at the
  refracted sun.
- Light shafts: streaks of forward-scattered sunlight converging towards the refracted sun's
  direction, fading with depth.
- Depth-dependent brightness: the scene dims with the camera's depth (the downwelling light
  falls with depth beyond what the water model's colour already does).

Every draw comes from the generator handed in (the caller derives it from the image's seed),
so an image is fixed by its seed; the labels are not touched (these are light, not geometry).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gatevision.sim.checks import check_probabilities, check_ranges
from gatevision.sim.shell import SURFACE

N_WATER = 1.333
CRITICAL_DEG = float(np.degrees(np.arcsin(1.0 / N_WATER)))
"""Snell's window half-angle: 48.6 deg."""


@dataclass(frozen=True)
class SurfaceLight:
    """Probabilities and ranges of the light-from-above effects, per image."""

    p_window: float = 0.9
    """Snell's window on the surface pixels (else the flat surface colour of ``paper``)."""
    sky: tuple[float, float] = (0.75, 0.95)
    """Brightness of the sky inside the window, relative to white."""
    ripple: tuple[float, float] = (0.5, 2.5)
    """Amplitude of the window edge's ripple, deg."""
    outside: tuple[float, float] = (0.25, 0.55)
    """Brightness of the totally reflecting surface outside the window, times its colour."""
    p_glint: float = 0.5
    glints: tuple[int, int] = (50, 400)
    """Specks of sun glint inside the window."""
    p_shafts: float = 0.5
    shaft_strength: tuple[float, float] = (0.05, 0.22)
    """Peak added brightness of the light shafts at the surface (fades over ~6 m of depth)."""
    depth_dimming: tuple[float, float] = (0.03, 0.08)
    """Brightness loss per metre of camera depth (x depth, capped at 50%)."""

    def __post_init__(self) -> None:
        check_probabilities(self, ("p_window", "p_glint", "p_shafts"))
        check_ranges(self, ("sky", "ripple", "outside", "glints", "shaft_strength", "depth_dimming"))


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cells: int) -> np.ndarray:
    """Zero-mean smooth noise (H, W) of unit standard deviation from a (cells x cells) grid."""
    h, w = shape
    grid = rng.normal(0.0, 1.0, (cells, cells)).astype(np.float32)
    field = cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
    return (field - field.mean()) / max(float(field.std()), 1e-6)


def apply_surface_light(rgb: np.ndarray, frame, depth: float, light_dir, rng: np.random.Generator,
                        cfg: SurfaceLight = SurfaceLight(), glint_surface: np.ndarray | None = None) -> np.ndarray:
    """The frame's lit colours (uint8 RGB, before the water model) with the light from above:
    Snell's window and glint on the surface pixels (``frame.shell == SURFACE``, angles from
    ``frame.ray_up``), shafts and depth dimming everywhere. ``light_dir``: towards the sun.
    ``glint_surface``: the surface pixels the window's presence and the glints' positions are
    drawn from (default: this frame's); the visibility rule passes the same mask, that of the
    render without the gate, to both renders of a pair, so both draw the same glints (a glint
    landing on an object in front of the surface is not drawn)."""
    if frame.shell is None or frame.ray_up is None:
        raise ValueError("apply_surface_light needs a Frame with shell ids and rays (PoolWorld.render)")
    out = rgb.astype(np.float32) / 255.0
    h, w = out.shape[:2]
    surface = frame.shell == SURFACE
    candidates = surface if glint_surface is None else glint_surface
    zenith = np.degrees(np.arccos(np.clip(frame.ray_up, -1.0, 1.0)))  # 0: straight up
    sun = np.asarray(light_dir, dtype=np.float64)
    sun = sun / np.linalg.norm(sun)
    if rng.random() < cfg.p_window and candidates.any():
        waves = 0.75 * _smooth_noise(rng, (h, w), 36) + 0.25 * _smooth_noise(rng, (h, w), 7)
        edge = CRITICAL_DEG + rng.uniform(*cfg.ripple) * waves
        inside = surface & (zenith < edge)
        sky = rng.uniform(*cfg.sky)
        rim = np.exp(-((zenith - edge) / 1.2) ** 2) * surface  # the bright, slightly blue rim
        base = out.copy()
        texture = 1.0 + 0.07 * _smooth_noise(rng, (h, w), 20)  # the waves' refraction inside the window
        out[inside] = np.clip((base[inside] * 0.3 + sky * np.array([0.92, 0.97, 1.0])) * texture[inside, None], 0, None)
        outside = surface & ~inside
        out[outside] = base[outside] * rng.uniform(*cfg.outside)
        out += (0.6 * sky * rim)[..., None] * np.array([0.85, 0.95, 1.0], dtype=np.float32)
        pool = inside if glint_surface is None else candidates & (zenith < edge)
        if rng.random() < cfg.p_glint and pool.any():
            ys, xs = np.nonzero(pool)
            k = int(rng.integers(cfg.glints[0], cfg.glints[1] + 1))
            pick = rng.integers(0, len(ys), size=k)
            glint = np.zeros((h, w), np.float32)
            glint[ys[pick], xs[pick]] = rng.uniform(1.0, 3.0, k).astype(np.float32) * surface[ys[pick], xs[pick]]
            sigma = max(0.7, w / 350)
            glint = cv2.GaussianBlur(glint, (0, 0), sigma) * (2 * np.pi * sigma ** 2) ** 0.5
            out += glint[..., None]
    if rng.random() < cfg.p_shafts:
        # streaks converging to the sun's direction: an angular noise around the image point
        # that the refracted sun would project to (above the top edge when it is behind)
        cx = 0.5 + 0.5 * float(rng.uniform(-1, 1))
        cy = -0.2 - 0.6 * float(rng.random())
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        ang = np.arctan2(yy / h - cy, xx / w - cx)
        streaks = np.zeros_like(ang)
        for _ in range(3):
            f, phase = rng.uniform(20, 90), rng.uniform(0, 2 * np.pi)
            streaks += np.sin(f * ang + phase) ** 2
        streaks = np.clip(streaks / 3.0, 0, 1) ** 3
        fade = np.exp(-np.hypot(yy / h - cy, xx / w - cx) * 1.2) * np.exp(-max(depth, 0.0) / 6.0)
        out += (rng.uniform(*cfg.shaft_strength) * streaks * fade)[..., None] * np.array([0.9, 1.0, 0.95],
                                                                                          dtype=np.float32)
    dim = 1.0 - min(0.5, rng.uniform(*cfg.depth_dimming) * max(depth, 0.0))
    out *= dim
    return (np.clip(out, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
