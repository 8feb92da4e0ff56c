"""The TRANSDEC-like pool: floor with a shallow rim and a deep centre, walls, the water
surface, floor lane markings, and the four quarters A-D obtained by mirroring.

Numbers from PAPER.md ("What the paper's own simulator did"): 91.4 x 60.9 m, about 3.7 m
deep in the shallow part and 11 m in the central deep area; the gate origin 2.7 m below
the surface; the start about 5.9 m in front of the gate plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gatevision.sim.shapes import Part, box

QUARTERS = ("A", "B", "C", "D")
_SIGNS = {"A": (1.0, 1.0), "B": (-1.0, 1.0), "C": (-1.0, -1.0), "D": (1.0, -1.0)}


@dataclass(frozen=True)
class PoolSpec:
    """Pool geometry; every default is the paper simulator's value or an approximation of
    TRANSDEC where the paper is silent (documented per field)."""

    length: float = 91.4
    """Pool length along world x, m."""
    width: float = 60.9
    """Pool width along world y, m."""
    shallow_depth: float = 3.7
    """Water depth of the shallow rim, m."""
    deep_depth: float = 11.0
    """Water depth of the central deep area, m."""
    deep_length: float = 60.0
    """Length (x) of the deep central area, m (approximation: covers all four gate sites)."""
    deep_width: float = 36.0
    """Width (y) of the deep central area, m (approximation)."""
    gate_site: tuple[float, float] = (20.0, 10.0)
    """Gate centre (x, y) in quarter A, m; quarters B-D mirror it."""
    gate_depth: float = 2.7
    """Depth of the gate's centre below the surface, m."""
    start_distance: float = 5.9
    """Dock distance in front of the gate plane, m."""
    lane_spacing: float = 5.0
    """Spacing of the dark lane markings on the floor, m (0: none)."""

    def __post_init__(self) -> None:
        if not 0 < self.shallow_depth <= self.deep_depth:
            raise ValueError(f"need 0 < shallow_depth <= deep_depth, got {self.shallow_depth}, {self.deep_depth}")
        if not 0 < self.gate_depth < self.deep_depth:
            raise ValueError(f"gate_depth must lie in (0, {self.deep_depth}), got {self.gate_depth}")

    def quarter_signs(self, quarter: str) -> tuple[float, float]:
        """Sign flips (x, y) of quarter ``quarter`` (A: none)."""
        try:
            return _SIGNS[quarter]
        except KeyError:
            raise ValueError(f"unknown quarter {quarter!r}; expected one of {', '.join(QUARTERS)}") from None

    def gate_centre(self, quarter: str) -> np.ndarray:
        sx, sy = self.quarter_signs(quarter)
        return np.array([sx * self.gate_site[0], sy * self.gate_site[1], -self.gate_depth])

    def gate_yaw(self, quarter: str) -> float:
        """Yaw (rad) of the gate normal, pointing from the dock through the gate: towards
        the pool's nearer end wall of that quarter."""
        sx, _ = self.quarter_signs(quarter)
        return 0.0 if sx > 0 else np.pi

    def water_depth_at(self, x: float, y: float) -> float:
        inside = abs(x) <= self.deep_length / 2 and abs(y) <= self.deep_width / 2
        return self.deep_depth if inside else self.shallow_depth

    def parts(self) -> list[Part]:
        """Static geometry in world coordinates (one body)."""
        floor_c = (0.55, 0.58, 0.55, 1.0)
        wall_c = (0.62, 0.66, 0.64, 1.0)
        lane_c = (0.12, 0.12, 0.14, 1.0)
        surface_c = (0.85, 0.93, 1.0, 1.0)
        L, W, t = self.length, self.width, 0.5
        parts = [
            # deep floor
            box((self.deep_length, self.deep_width, t), (0, 0, -self.deep_depth - t / 2), floor_c),
        ]
        # shallow rim: four slabs around the deep area
        rim_x = (L - self.deep_length) / 2
        rim_y = (W - self.deep_width) / 2
        z_sh = -self.shallow_depth - t / 2
        for sx in (-1, 1):
            parts.append(box((rim_x, W, t), (sx * (self.deep_length / 2 + rim_x / 2), 0, z_sh), floor_c))
            parts.append(box((self.deep_length, rim_y, t), (0, sx * (self.deep_width / 2 + rim_y / 2), z_sh), floor_c))
        # step walls between the rim and the deep area
        step = self.deep_depth - self.shallow_depth
        if step > 0:
            zc = -self.shallow_depth - step / 2
            for sx in (-1, 1):
                parts.append(box((t, self.deep_width, step), (sx * (self.deep_length / 2 + t / 2), 0, zc), wall_c))
                parts.append(box((self.deep_length, t, step), (0, sx * (self.deep_width / 2 + t / 2), zc), wall_c))
        # outer walls
        h = self.shallow_depth + 1.0
        for sx in (-1, 1):
            parts.append(box((t, W, h), (sx * (L / 2 + t / 2), 0, -self.shallow_depth + h / 2), wall_c))
            parts.append(box((L, t, h), (0, sx * (W / 2 + t / 2), -self.shallow_depth + h / 2), wall_c))
        # lane markings on the deep floor, along x
        if self.lane_spacing > 0:
            n = int(self.deep_width // self.lane_spacing)
            for k in range(-(n // 2), n // 2 + 1):
                parts.append(box((self.deep_length - 2.0, 0.3, 0.02),
                                 (0, k * self.lane_spacing, -self.deep_depth + 0.01), lane_c))
        # water surface seen from below
        parts.append(box((L, W, 0.05), (0, 0, 0.025), surface_c))
        return parts
