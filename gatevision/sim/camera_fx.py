"""What a real underwater camera adds to a clean render (issue 9, first group): exposure
and white-balance errors, vignetting, lateral chromatic aberration, motion blur, marine snow,
caustic light patterns, a photon-shot + read noise sensor model, low resolution and JPEG
artefacts. Applied to the final image (after the water model), each effect with its own
probability and range, all drawn from the image's own generator, so an image stays a
function of (config, split, index). None of them moves the gate by more than a pixel or
two (motion blur smears it by at most half its kernel), so the labels are kept.

Not here yet (issue 9): lens distortion (needs the mask warped with the image), Snell's
window and sun glint (need the surface in the render), geometry-aware caustics."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gatevision.sim.camera import REFERENCE_WIDTH
from gatevision.sim.checks import check_probabilities, check_ranges


CAMERA_EFFECTS = ("exposure", "white_balance", "vignetting", "chromatic", "motion_blur", "snow", "caustics", "noise",
                  "low_res", "jpeg")
"""The effects by name (each has a probability ``p_<name>``)."""


@dataclass(frozen=True)
class CameraEffects:
    """Probabilities (``p_*``) and ranges of each effect; sizes in pixels at 416 px."""

    p_exposure: float = 0.7
    exposure: tuple[float, float] = (0.6, 1.6)
    """Auto-exposure error: the image is multiplied by a gain from this range."""
    p_white_balance: float = 0.6
    white_balance: float = 0.15
    """Per-channel gain error U(1 - x, 1 + x) (on top of the water model's colour cast)."""
    p_vignetting: float = 0.5
    vignetting: tuple[float, float] = (0.15, 0.55)
    """Brightness lost in the corners (fraction), radial falloff ~ r^2."""
    p_chromatic: float = 0.3
    chromatic: tuple[float, float] = (0.002, 0.008)
    """Lateral chromatic aberration: red scaled up and blue down by this fraction about the centre."""
    p_motion_blur: float = 0.25
    motion_blur: tuple[int, int] = (3, 11)
    """Motion-blur kernel length (px at 416), any direction."""
    p_snow: float = 0.5
    snow_count: tuple[int, int] = (10, 160)
    """Marine snow: bright suspended particles (count per image, radius 0.5-2.5 px at 416)."""
    p_caustics: float = 0.3
    caustics: tuple[float, float] = (0.03, 0.15)
    """Amplitude of a multiplicative caustic pattern (cells of 25-90 px at 416)."""
    p_noise: float = 0.7
    full_well: tuple[float, float] = (150.0, 2000.0)
    """Photons at full scale (fewer = noisier: a small sensor in a dim pool)."""
    read_noise: tuple[float, float] = (0.5, 4.0)
    """Read noise, 8-bit levels."""
    p_low_res: float = 0.3
    low_res: tuple[float, float] = (0.35, 0.8)
    """Down-scale factor before scaling back (a low-resolution or defocused camera)."""
    p_jpeg: float = 0.5
    jpeg_quality: tuple[int, int] = (25, 85)
    stable_noise: bool = False
    """Draw the photon shot noise as a Gaussian of the Poisson's mean and variance (clipped at
    0) instead of a Poisson: the same number of random draws whatever the image holds, so two
    renders of a scene that differ in one object (the visibility rule's with/without-gate
    pair, ``DatagenConfig.min_visibility``) get the same noise everywhere else. A Poisson's
    draw count depends on its means and puts the rest of the stream out of step."""

    def __post_init__(self) -> None:
        check_probabilities(self, [n for n in self.__dict__ if n.startswith("p_")])
        check_ranges(self, ("exposure", "vignetting", "chromatic", "motion_blur", "snow_count", "caustics", "full_well",
                            "read_noise", "low_res", "jpeg_quality"))
        if not 0 <= self.white_balance < 1 or not 0 < self.low_res[1] <= 1 or self.jpeg_quality[1] > 100:
            raise ValueError("white_balance must lie in [0, 1), low_res in (0, 1], jpeg_quality in [0, 100]")


def vignette(img: np.ndarray, strength: float) -> np.ndarray:
    """Multiply by 1 - strength * (r / r_corner)^2 (1 at the centre, 1 - strength in the corners)."""
    h, w = img.shape[:2]
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((x - (w - 1) / 2) ** 2 + (y - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    return img * (1.0 - strength * r2)[..., None]


def _scale_channel(channel: np.ndarray, factor: float) -> np.ndarray:
    h, w = channel.shape
    m = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), 0.0, factor)
    return cv2.warpAffine(channel, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def _caustic_pattern(h: int, w: int, cell: float, rng: np.random.Generator) -> np.ndarray:
    """An irregular bright network (a refracting wavy surface focusing the light): the zero
    set of a sum of waves of random directions and wavelengths, on coordinates warped by a
    smooth random field so it does not repeat; mean 0, max about 1."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    warp = cv2.resize(rng.normal(0, 1, (4, 4, 2)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    x = x + warp[..., 0] * cell * 0.8
    y = y + warp[..., 1] * cell * 0.8
    field = np.zeros((h, w), np.float32)
    for _ in range(7):
        angle, phase = rng.uniform(0, 2 * np.pi), rng.uniform(0, 2 * np.pi)
        k = 2 * np.pi / (cell * rng.uniform(0.5, 1.6))
        field += np.sin(k * (x * np.cos(angle) + y * np.sin(angle)) + phase)
    lines = np.exp(-(field ** 2) * 0.8)
    fade = cv2.resize(rng.uniform(0.2, 1.0, (3, 3)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    lines = lines * np.clip(fade, 0, 1)  # patchy: strong in some parts of the view, weak in others
    return lines - lines.mean()


def apply_camera_effects(image: np.ndarray, fx: CameraEffects, rng: np.random.Generator) -> np.ndarray:
    """``image`` (H, W, 3) uint8 RGB -> the same with the drawn camera effects."""
    h, w = image.shape[:2]
    s = w / REFERENCE_WIDTH
    img = image.astype(np.float32)
    if rng.random() < fx.p_caustics:
        cell = rng.uniform(25, 90) * s
        img *= (1.0 + rng.uniform(*fx.caustics) * 2.0 * _caustic_pattern(h, w, max(cell, 2.0), rng))[..., None]
    if rng.random() < fx.p_snow:
        snow = np.zeros((h, w), np.float32)
        for _ in range(int(rng.integers(fx.snow_count[0], fx.snow_count[1] + 1))):
            cx, cy = rng.uniform(0, w), rng.uniform(0, h)
            r = max(rng.uniform(0.5, 2.5) * s, 0.5)
            cv2.circle(snow, (int(cx), int(cy)), int(round(r)), float(rng.uniform(0.3, 1.0)), -1, cv2.LINE_AA)
        snow = cv2.GaussianBlur(snow, (0, 0), max(0.6 * s, 0.3))
        img = img + (255.0 - img) * np.clip(snow, 0, 1)[..., None] * 0.8
    if rng.random() < fx.p_motion_blur:
        length = int(max(3, round(rng.integers(fx.motion_blur[0], fx.motion_blur[1] + 1) * s)))
        kernel = np.zeros((length, length), np.float32)
        kernel[length // 2, :] = 1.0
        m = cv2.getRotationMatrix2D(((length - 1) / 2, (length - 1) / 2), float(rng.uniform(0, 180)), 1.0)
        kernel = cv2.warpAffine(kernel, m, (length, length))
        img = cv2.filter2D(img, -1, kernel / max(kernel.sum(), 1e-6), borderType=cv2.BORDER_REFLECT)
    if rng.random() < fx.p_chromatic:
        shift = rng.uniform(*fx.chromatic)
        img[..., 0] = _scale_channel(img[..., 0], 1.0 + shift)
        img[..., 2] = _scale_channel(img[..., 2], 1.0 - shift)
    if rng.random() < fx.p_vignetting:
        img = vignette(img, rng.uniform(*fx.vignetting))
    if rng.random() < fx.p_exposure:
        img *= rng.uniform(*fx.exposure)
    if rng.random() < fx.p_white_balance:
        img *= rng.uniform(1 - fx.white_balance, 1 + fx.white_balance, 3)[None, None, :]
    if rng.random() < fx.p_noise:
        well = rng.uniform(*fx.full_well)
        lam = np.clip(img, 0, 255) / 255.0 * well
        photons = (np.maximum(lam + np.sqrt(lam) * rng.standard_normal(lam.shape), 0.0) if fx.stable_noise
                   else rng.poisson(lam))
        img = photons.astype(np.float32) * (255.0 / well) + rng.normal(0, rng.uniform(*fx.read_noise), img.shape)
    out = np.clip(img, 0, 255).astype(np.uint8)
    if rng.random() < fx.p_low_res:
        f = rng.uniform(*fx.low_res)
        small = cv2.resize(out, (max(8, int(w * f)), max(8, int(h * f))), interpolation=cv2.INTER_AREA)
        out = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    if rng.random() < fx.p_jpeg:
        q = int(rng.integers(fx.jpeg_quality[0], fx.jpeg_quality[1] + 1))
        ok, buf = cv2.imencode(".jpg", out[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, q])
        if ok:
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    return out
