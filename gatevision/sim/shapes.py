"""Primitive parts that the gate, the props and the pool are built from (no PyBullet here)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gatevision.sim.geometry import rot_x, rot_y

_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Part:
    """One rigid visual/collision primitive in its body's frame.

    ``shape`` is ``box`` (``size`` = full extents x, y, z), ``cylinder`` (``size`` =
    (radius, length), axis along local z), ``sphere`` (``size`` = (radius,)) or ``mesh``
    (``vertices``/``faces`` in metres).
    """

    shape: str
    size: tuple[float, ...]
    position: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    rotation: tuple[tuple[float, ...], ...] = _IDENTITY
    vertices: np.ndarray | None = field(default=None, compare=False)
    faces: np.ndarray | None = field(default=None, compare=False)

    def corners(self) -> np.ndarray:
        """Corners (8, 3) of this part's bounding box, in the body frame."""
        if self.shape == "mesh":
            lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
            local = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            return local @ np.asarray(self.rotation).T + np.asarray(self.position)
        if self.shape == "box":
            half = np.asarray(self.size) / 2.0
        elif self.shape == "cylinder":
            half = np.array([self.size[0], self.size[0], self.size[1] / 2.0])
        elif self.shape == "sphere":
            half = np.full(3, self.size[0])
        else:
            raise ValueError(f"unknown part shape {self.shape!r}")
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return (signs * half) @ np.asarray(self.rotation).T + np.asarray(self.position)


def box(size, position, rgba) -> Part:
    return Part("box", tuple(float(v) for v in size), tuple(float(v) for v in position), tuple(rgba))


def cylinder(radius: float, length: float, position, rgba, axis: str = "z") -> Part:
    """A cylinder whose axis runs along the body's ``axis``."""
    rotation = {"z": np.eye(3), "y": rot_x(np.pi / 2), "x": rot_y(np.pi / 2)}[axis]
    return Part("cylinder", (float(radius), float(length)), tuple(float(v) for v in position), tuple(rgba),
                tuple(tuple(float(v) for v in row) for row in rotation))


def sphere(radius: float, position, rgba) -> Part:
    return Part("sphere", (float(radius),), tuple(float(v) for v in position), tuple(rgba))


def bounding_corners(parts: list[Part] | tuple[Part, ...]) -> np.ndarray:
    """The 8 corners of the axis-aligned box (body frame) around all parts."""
    pts = np.concatenate([p.corners() for p in parts])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
