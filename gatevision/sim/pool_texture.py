"""Pool textures (``gatevision-datagen --pool-texture random``): the analytic shell's flat
colours replaced by what a real pool shows: tiled walls with grout lines, a dark waterline
band and depth marks, concrete or tiled floors, stains and algae. Procedural, in world
coordinates (a texture sticks to the pool as the camera moves), drawn per image from the
generator handed in; the labels are not touched."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gatevision.sim.checks import check_probabilities, check_ranges
from gatevision.sim.shell import FLOOR, LANE, RIM_FLOOR, STEP, WALL


@dataclass(frozen=True)
class PoolTexture:
    p_tiles: float = 0.6
    """Walls tiled (grout lines), else plain painted concrete."""
    tile_size: tuple[float, float] = (0.1, 0.4)
    """Tile side, m."""
    p_floor_tiles: float = 0.4
    p_waterline: float = 0.6
    """A dark tile band just under the surface along the walls."""
    p_depth_marks: float = 0.5
    stains: tuple[float, float] = (0.0, 0.35)
    """Strength of the dark blotches (0: none)."""
    algae: tuple[float, float] = (0.0, 0.4)
    """Green-brown tint of the floor and the walls' lower parts."""

    def __post_init__(self) -> None:
        check_probabilities(self, ("p_tiles", "p_floor_tiles", "p_waterline", "p_depth_marks"))
        check_ranges(self, ("tile_size", "stains", "algae"))


WALL_IDS = tuple(WALL.values()) + tuple(STEP.values())
FLOOR_IDS = (FLOOR, LANE, RIM_FLOOR)
_WALL_AXIS = {i: ax for (ax, _), i in list(WALL.items()) + list(STEP.items())}
"""The horizontal axis a wall's plane is normal to (its texture runs along the other one)."""


def _grid_lines(u: np.ndarray, v: np.ndarray, size: float, width: float) -> np.ndarray:
    """1 on grout lines of a square tiling of side ``size`` (line width ``width``), else 0."""
    fu, fv = np.mod(u / size, 1.0), np.mod(v / size, 1.0)
    w = width / size
    return ((fu < w) | (fv < w)).astype(np.float32)


def _world_noise(rng: np.random.Generator, x: np.ndarray, y: np.ndarray, scale: float) -> np.ndarray:
    """Smooth noise in [-1, 1]-ish of world coordinates, features of ~``scale`` m, tiling every
    64 cells (a random 64 x 64 field sampled bilinearly)."""
    field = cv2.GaussianBlur(rng.normal(0.0, 1.0, (64, 64)).astype(np.float32), (0, 0), 1.5)
    field /= max(float(field.std()), 1e-6)
    mx = np.mod(x / scale, 64.0).astype(np.float32)
    my = np.mod(y / scale, 64.0).astype(np.float32)
    return cv2.remap(field, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)


def apply_pool_texture(rgb: np.ndarray, frame, rng: np.random.Generator, cfg: PoolTexture = PoolTexture(),
                       surface_z: float = 0.0) -> np.ndarray:
    """The frame's lit colours (uint8 RGB, before the water model) with textured walls and
    floors on the shell pixels (``frame.shell``, world points ``frame.points``)."""
    if frame.shell is None or frame.points is None:
        raise ValueError("apply_pool_texture needs a Frame with shell ids and points (PoolWorld.render)")
    out = rgb.astype(np.float32)
    x, y, z = frame.points[..., 0], frame.points[..., 1], frame.points[..., 2]
    shell = frame.shell
    walls = np.isin(shell, WALL_IDS)
    floors = np.isin(shell, FLOOR_IDS)
    factor = np.ones(shell.shape, np.float32)
    # the coordinate along each wall: y on walls normal to x, x on walls normal to y
    along = np.where(np.isin(shell, [i for i, ax in _WALL_AXIS.items() if ax == 0]), y, x)
    if rng.random() < cfg.p_tiles:
        size = rng.uniform(*cfg.tile_size)
        factor -= 0.35 * _grid_lines(along, z, size, max(0.008, 0.06 * size)) * walls
    if rng.random() < cfg.p_floor_tiles:
        size = rng.uniform(*cfg.tile_size)
        factor -= 0.3 * _grid_lines(x, y, size, max(0.008, 0.06 * size)) * floors
    else:  # concrete grain
        factor += 0.06 * _world_noise(rng, x, y, 0.05) * floors
    if rng.random() < cfg.p_waterline:
        band = rng.uniform(0.15, 0.35)
        factor = np.where(walls & (z > surface_z - band), factor * 0.35, factor)
    if rng.random() < cfg.p_depth_marks:  # dark marks every few metres along the walls, under the waterline
        spacing, mark_w, mark_h = rng.uniform(3.0, 8.0), rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.3)
        top = surface_z - rng.uniform(0.4, 0.6)
        marks = (np.mod(along, spacing) < mark_w) & (z < top) & (z > top - mark_h)
        factor = np.where(walls & marks, factor * 0.2, factor)
    stains = rng.uniform(*cfg.stains)
    if stains > 0:
        blotch = np.clip(_world_noise(rng, x + 0.37 * z, y - 0.21 * z, 0.6), 0.0, None)
        factor *= 1.0 - stains * np.clip(blotch / 2.0, 0.0, 1.0) * (walls | floors)
    algae = rng.uniform(*cfg.algae)
    if algae > 0:
        low = np.clip((surface_z - 1.5 - z) / 3.0, 0.0, 1.0)  # more towards the bottom
        amount = algae * np.clip(0.5 + 0.5 * _world_noise(rng, x, y, 1.2), 0.0, 1.0) * (walls | floors) * np.where(
            floors, 1.0, low)
        tint = np.array([0.55, 0.7, 0.35], np.float32) * 255.0
        out = out * (1.0 - amount[..., None]) + tint * amount[..., None] * (out.mean(-1, keepdims=True) / 255.0)
    out *= np.where(walls | floors, factor, 1.0)[..., None]
    return np.clip(out, 0, 255).astype(np.uint8)
