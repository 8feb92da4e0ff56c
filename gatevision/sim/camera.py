"""Pinhole camera of the vehicle: intrinsics, view/projection matrices and point projection.

The matrices handed to PyBullet are the very ones ``project`` uses, so a projected
3-D point and a rendered pixel agree by construction (tested against the mask).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from gatevision.sim.geometry import Pose


REFERENCE_WIDTH = 416
"""The image width (the paper's network input) at which pixel-sized effects (blur, noise
grain, snow, bubbles) are specified; other sizes scale them by width / REFERENCE_WIDTH."""

CAMERAS = {"square": None, "paper": 16.0 / 9.0}
"""Named cameras (their ``sensor_aspect``): ``square`` renders a square 62-degree view (this
project's images until the option existed); ``paper`` the paper's: a 16:9 sensor at 62 degrees
vertical (93.8 horizontal) squeezed into the square network input, as its 1280x720 frames
rescaled to 416x416 (Sec. 3.2)."""


def camera_aspect(name: str) -> float | None:
    """``sensor_aspect`` of a named camera; unknown names raise ValueError."""
    if name not in CAMERAS:
        raise ValueError(f"unknown camera {name!r}; known: {', '.join(CAMERAS)}")
    return CAMERAS[name]


@dataclass(frozen=True)
class CameraConfig:
    """Front camera. Defaults: the paper's controller input (Sec. 3, Eq. 2) and its Unity
    project (vertical FOV about 62 deg, near clip 0.3 m, 0.12 m ahead of the body centre)."""

    width: int = 416
    """Output image width in pixels (paper: 416, the TinyYOLO input)."""
    height: int = 416
    """Output image height in pixels (paper: 416)."""
    vfov_deg: float = 62.0
    """Vertical field of view of the rendered image, degrees."""
    render_width: int | None = None
    """Render at this width and rescale to ``width`` (paper: 1280, rescaled, not cropped). None: render at ``width``."""
    render_height: int | None = None
    """Render at this height and rescale to ``height`` (paper: 720). None: render at ``height``."""
    near: float = 0.3
    """Near clip plane, m."""
    far: float = 60.0
    """Far clip plane, m (beyond a few tens of metres of water nothing but backscatter is left)."""
    offset_forward: float = 0.12
    """Camera position ahead of the vehicle centre along body x, m."""
    sensor_aspect: float | None = None
    """Width / height of the SENSOR's view when it differs from the rendered image's: the
    view is squeezed into the image, as a 1280x720 frame rescaled (not cropped) to 416x416
    (the paper: ``sensor_aspect=16/9``, 93.8 deg horizontal at 62 deg vertical). None: the
    image's own aspect (square pixels)."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 8:
                raise ValueError(f"CameraConfig.{name} must be an integer >= 8, got {value!r}")
        if (self.render_width is None) != (self.render_height is None):
            raise ValueError("CameraConfig.render_width and render_height must be given together")
        if self.render_width is not None and (self.render_width < 8 or self.render_height < 8):
            raise ValueError(f"render size must be >= 8 px, got {self.render_width}x{self.render_height}")
        if not 1.0 < self.vfov_deg < 179.0:
            raise ValueError(f"CameraConfig.vfov_deg must lie in (1, 179), got {self.vfov_deg}")
        if self.sensor_aspect is not None and not 0.1 <= self.sensor_aspect <= 10.0:
            raise ValueError(f"CameraConfig.sensor_aspect must be None or in [0.1, 10], got {self.sensor_aspect}")
        if not 0.0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")

    @property
    def render_size(self) -> tuple[int, int]:
        """(width, height) that PyBullet renders at."""
        if self.render_width is None:
            return self.width, self.height
        return self.render_width, self.render_height

    @property
    def aspect(self) -> float:
        """Width / height of the view (the sensor's; a squeezed camera's differs from the image's)."""
        if self.sensor_aspect is not None:
            return float(self.sensor_aspect)
        w, h = self.render_size
        return w / h

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view, degrees."""
        return float(np.degrees(2.0 * np.arctan(self.aspect * np.tan(np.radians(self.vfov_deg) / 2.0))))

    @property
    def name(self) -> str:
        """The preset this camera's view matches (``CAMERAS``), or 'custom': 'square' when the
        view has the image's aspect, 'paper' when a 16:9 view lands in a square image (by
        ``sensor_aspect`` or by rendering 16:9 and rescaling, e.g. ``--render-size 1280x720``)."""
        image_aspect = self.width / self.height
        if abs(self.aspect - image_aspect) < 1e-6:
            return "square"
        if abs(self.aspect - CAMERAS["paper"]) < 1e-6 and self.width == self.height:
            return "paper"
        return "custom"

    @cached_property
    def projection_matrix(self) -> np.ndarray:
        """OpenGL perspective matrix (4x4, row-major numpy) for the render size."""
        f = 1.0 / np.tan(np.radians(self.vfov_deg) / 2.0)
        n, fa = self.near, self.far
        return np.array([
            [f / self.aspect, 0.0, 0.0, 0.0],
            [0.0, f, 0.0, 0.0],
            [0.0, 0.0, (fa + n) / (n - fa), 2.0 * fa * n / (n - fa)],
            [0.0, 0.0, -1.0, 0.0],
        ])

    @cached_property
    def rays(self) -> np.ndarray:
        """Per-pixel ray directions (H, W, 3) in the camera's body frame (x forward, y left,
        z up), scaled so that the forward component is 1 (depth-along-axis units)."""
        w, h = self.render_size
        f = 1.0 / np.tan(np.radians(self.vfov_deg) / 2.0)
        xs = ((np.arange(w) + 0.5) / w * 2.0 - 1.0) * self.aspect / f
        ys = (1.0 - (np.arange(h) + 0.5) / h * 2.0) / f
        out = np.empty((h, w, 3), dtype=np.float32)
        out[..., 0] = 1.0
        out[..., 1] = -xs[None, :]
        out[..., 2] = ys[:, None]
        return out

    @cached_property
    def unit_rays(self) -> np.ndarray:
        """``rays`` normalized to unit length, flattened to (H * W, 3)."""
        r = self.rays.reshape(-1, 3)
        return (r / np.linalg.norm(r, axis=1, keepdims=True)).astype(np.float32)

    @cached_property
    def unit_ray_components(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The x, y, z components of ``unit_rays`` as three contiguous (H, W) arrays."""
        w, h = self.render_size
        return tuple(np.ascontiguousarray(self.unit_rays[:, k].reshape(h, w)) for k in range(3))

    @cached_property
    def ray_length(self) -> np.ndarray:
        """Per-pixel factor turning depth along the optical axis into range along the ray."""
        return np.linalg.norm(self.rays, axis=-1).astype(np.float32)

    def linear_depth(self, zbuffer: np.ndarray) -> np.ndarray:
        """PyBullet's non-linear depth buffer -> metres along the optical axis."""
        n, fa = self.near, self.far
        return (fa * n / (fa - (fa - n) * np.asarray(zbuffer, dtype=np.float32))).astype(np.float32)


def camera_pose(vehicle: Pose, config: CameraConfig) -> Pose:
    """The camera sits ``offset_forward`` ahead of the vehicle centre, same orientation."""
    r = vehicle.matrix
    eye = np.asarray(vehicle.position) + r[:, 0] * config.offset_forward
    return Pose.from_matrix(eye, r)


def view_matrix(camera: Pose) -> np.ndarray:
    """World -> OpenGL eye coordinates (camera looks along -z_eye, up +y_eye), row-major.

    The camera pose uses the body convention: x forward, y left, z up.
    """
    r = camera.matrix
    forward, left, up = r[:, 0], r[:, 1], r[:, 2]
    right = -left
    rot = np.stack([right, up, -forward])  # rows: eye axes in world coordinates
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ np.asarray(camera.position)
    return m


def gl_list(matrix: np.ndarray) -> list[float]:
    """Row-major numpy 4x4 -> the column-major flat list PyBullet expects."""
    return [float(v) for v in np.asarray(matrix).T.reshape(-1)]


def project(points: np.ndarray, camera: Pose, config: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> normalized image coordinates (N, 2) in [0, 1] (x right, y down)
    and a mask of points in front of the near plane."""
    pts = np.asarray(points, dtype=float)
    homo = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    eye = homo @ view_matrix(camera).T
    clip = eye @ config.projection_matrix.T
    in_front = -eye[:, 2] > config.near
    wdiv = np.where(np.abs(clip[:, 3]) < 1e-9, 1e-9, clip[:, 3])
    ndc = clip[:, :2] / wdiv[:, None]
    uv = np.stack([(ndc[:, 0] + 1.0) / 2.0, (1.0 - ndc[:, 1]) / 2.0], axis=1)
    return uv, in_front
