"""Small rigid-body helpers shared by the world, the camera and the samplers (numpy only).

World frame: z up, the water surface at z = 0, so depth below the surface is ``-z``.
A body frame has x forward, y left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (radians).

    With the body convention above, a positive pitch turns the nose DOWN (right-handed
    about y = left); ``look_rotation`` below takes an elevation where up is positive.
    """
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def matrix_to_quaternion(m: np.ndarray) -> tuple[float, float, float, float]:
    """Rotation matrix -> quaternion (x, y, z, w), PyBullet's order."""
    m = np.asarray(m, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        w = 0.25 * s
        x = (m[2, 1] - m[1, 2]) / s
        y = (m[0, 2] - m[2, 0]) / s
        z = (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w = (m[2, 1] - m[1, 2]) / s
        x = 0.25 * s
        y = (m[0, 1] + m[1, 0]) / s
        z = (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w = (m[0, 2] - m[2, 0]) / s
        x = (m[0, 1] + m[1, 0]) / s
        y = 0.25 * s
        z = (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w = (m[1, 0] - m[0, 1]) / s
        x = (m[0, 2] + m[2, 0]) / s
        y = (m[1, 2] + m[2, 1]) / s
        z = 0.25 * s
    return (float(x), float(y), float(z), float(w))


def look_rotation(direction: np.ndarray) -> tuple[float, float]:
    """Yaw and elevation (radians) of a world direction; elevation > 0 points up."""
    d = np.asarray(direction, dtype=float)
    yaw = float(np.arctan2(d[1], d[0]))
    elevation = float(np.arctan2(d[2], np.hypot(d[0], d[1])))
    return yaw, elevation


@dataclass(frozen=True)
class Pose:
    """A position (m) and a rotation matrix (columns: body x, y, z in the world)."""

    position: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    @classmethod
    def from_yaw(cls, position, yaw: float) -> "Pose":
        return cls.from_matrix(position, rot_z(yaw))

    @classmethod
    def from_matrix(cls, position, rotation: np.ndarray) -> "Pose":
        r = np.asarray(rotation, dtype=float)
        return cls(tuple(float(v) for v in position), tuple(tuple(float(v) for v in row) for row in r))

    @property
    def matrix(self) -> np.ndarray:
        return np.asarray(self.rotation, dtype=float)

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        return matrix_to_quaternion(self.matrix)

    def transform(self, points: np.ndarray) -> np.ndarray:
        """Body-frame points (N, 3) -> world frame."""
        return np.asarray(points, dtype=float) @ self.matrix.T + np.asarray(self.position)

    def to_dict(self) -> dict:
        yaw = float(np.degrees(np.arctan2(self.matrix[1, 0], self.matrix[0, 0])))
        return {"position": [round(v, 6) for v in self.position], "yaw_deg": round(yaw, 4),
                "rotation": [[round(v, 6) for v in row] for row in self.rotation]}
