"""Random camera optics per image (``gatevision-datagen --optics random``): the sensor's
aspect ratio (square, 4:3, 16:9, squeezed into the square image as real robots and the
paper do), the vertical field of view, and radial lens distortion (barrel or pincushion).

Unlike the photometric effects these change the geometry, so they act on the whole frame
(colours, ranges and the segmentation mask) before the box is measured: labels stay exact.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from gatevision.sim.camera import CameraConfig


@dataclass(frozen=True)
class OpticsRanges:
    """What ``draw_optics`` draws per image."""

    aspects: tuple[float, ...] = (1.0, 4.0 / 3.0, 16.0 / 9.0)
    """Sensor aspect ratios (width / height), drawn uniformly."""
    vfov_deg: tuple[float, float] = (50.0, 75.0)
    """Vertical field of view, deg."""
    p_distortion: float = 0.7
    k1: tuple[float, float] = (-0.25, 0.08)
    """Radial distortion coefficient (negative: barrel, as wide-angle lenses; positive:
    pincushion), in x_d = x_u (1 + k1 r_u^2) with r the radius over the half-diagonal."""

    def __post_init__(self) -> None:
        if not self.aspects or min(self.aspects) <= 0:
            raise ValueError(f"OpticsRanges.aspects must be positive ratios, got {self.aspects}")
        if not 1 < self.vfov_deg[0] <= self.vfov_deg[1] < 179:
            raise ValueError(f"OpticsRanges.vfov_deg must be (low, high) in (1, 179), got {self.vfov_deg}")
        if not 0 <= self.p_distortion <= 1 or self.k1[0] > self.k1[1] or not -0.5 <= self.k1[0]:
            raise ValueError(f"bad distortion ranges: p {self.p_distortion}, k1 {self.k1} (k1 >= -0.5)")


@dataclass(frozen=True)
class Optics:
    aspect: float
    vfov_deg: float
    k1: float

    def camera(self, base: CameraConfig) -> CameraConfig:
        return replace(base, sensor_aspect=None if self.aspect == base.width / base.height else self.aspect,
                       vfov_deg=self.vfov_deg)

    def to_dict(self) -> dict:
        return {"aspect": round(self.aspect, 6), "vfov_deg": round(self.vfov_deg, 4), "k1": round(self.k1, 6)}


def draw_optics(rng: np.random.Generator, ranges: OpticsRanges = OpticsRanges()) -> Optics:
    aspect = float(ranges.aspects[int(rng.integers(len(ranges.aspects)))])
    vfov = float(rng.uniform(*ranges.vfov_deg))
    k1 = float(rng.uniform(*ranges.k1)) if rng.random() < ranges.p_distortion else 0.0
    return Optics(aspect, vfov, k1)


def distortion_maps(w: int, h: int, k1: float) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` maps: for each pixel of the distorted image, where to read the
    undistorted one (the first-order inverse x_u = x_d / (1 + k1 r_d^2))."""
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    half_diag = np.float32(np.hypot(w / 2.0, h / 2.0))
    dx, dy = (xs - cx) / half_diag, (ys - cy) / half_diag
    factor = 1.0 / (1.0 + np.float32(k1) * (dx * dx + dy * dy))
    return (cx + dx * factor * half_diag).astype(np.float32), (cy + dy * factor * half_diag).astype(np.float32)


def distort_frame(frame, k1: float):
    """The frame seen through a lens with radial distortion ``k1`` (colours and ranges
    bilinear, segmentation and shell ids nearest); k1 = 0 returns the frame unchanged."""
    if k1 == 0.0:
        return frame
    h, w = frame.segmentation.shape
    mx, my = distortion_maps(w, h, k1)
    border = dict(borderMode=cv2.BORDER_REPLICATE)
    nearest = dict(interpolation=cv2.INTER_NEAREST, **border)
    out = replace(frame, rgb=cv2.remap(frame.rgb, mx, my, cv2.INTER_LINEAR, **border),
                  range=cv2.remap(frame.range, mx, my, cv2.INTER_LINEAR, **border),
                  segmentation=cv2.remap(frame.segmentation.astype(np.float32), mx, my, **nearest).astype(np.int32))
    if frame.shell is not None:
        out = replace(out, shell=cv2.remap(frame.shell.astype(np.float32), mx, my, **nearest).astype(np.int8),
                      ray_up=cv2.remap(frame.ray_up, mx, my, cv2.INTER_LINEAR, **border))
    if frame.points is not None:
        out = replace(out, points=cv2.remap(frame.points, mx, my, cv2.INTER_LINEAR, **border))
    return out
