"""Underwater look: per-channel attenuation and backscatter from the range buffer, the
light, and camera effects.

Image formation (Akkaynak & Treibitz 2018; PAPER.md, "Underwater image formation")::

    I_c = J_c * E_c(depth) * exp(-beta_D,c * r) + B_c * (1 - exp(-beta_B,c * r))

with r the range along each pixel's ray and, per Jerlov water type, taken from the
``jerlov`` package (never a hand-typed table):

- ``beta_D = beta_B = c = a + b`` at 650/550/450 nm for R/G/B: jerlov's single-scattering
  model cannot tell the two apart (``AttenuationCoefficients.are_distinct`` is False).
- ``E_c(depth)``: the colour of the downwelling light at the camera's depth,
  ``jerlov.descend`` of a D65 surface spectrum, as sRGB relative to the surface light,
  so that red is lost with depth as well as with range.
- the hue of ``B`` (the veiling light): ``jerlov.veiling_radiance_estimate`` at that depth
  (bb/b = 0.0183, Petzold's average particle; the ratio only scales B, it does not change
  its hue), converted with ``jerlov.spectrum_to_srgb``. Its brightness is drawn from
  ``WaterConfig.veil_brightness``: jerlov says the absolute level is an order-of-magnitude
  estimate, and a camera's exposure sets it anyway.

jerlov's provenance warnings (flagged or extrapolated coefficients) are caught and kept
in ``WaterOptics.caveats``, which the dataset generator writes into the dataset's config.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

RGB_WAVELENGTHS_NM = (650.0, 550.0, 450.0)
"""R, G, B as single wavelengths (PAPER.md, after Solonenko & Mobley 2015)."""
_SPECTRUM_NM = np.arange(400.0, 701.0, 10.0)
_DEPTHS = np.arange(0.0, 15.01, 0.5)
_PETZOLD_BB_RATIO = 0.0183


JERLOV_FULL = ("solonenko2015:I", "solonenko2015:IA", "solonenko2015:IB", "solonenko2015:II", "solonenko2015:III",
               "solonenko2015:1C", "williamson2022:3C", "williamson2022:5C", "solonenko2015:7C")
"""Every Jerlov type the ``jerlov`` package serves, clearest to most turbid: oceanic I-III and
coastal 1C-7C (``gatevision-datagen --water-range full``)."""


@dataclass(frozen=True)
class WaterConfig:
    """Randomization ranges of the water, the light and the camera. Each image draws one
    value from every range (uniformly; ``types`` uniformly by name)."""

    types: tuple[str, ...] = ("solonenko2015:I", "solonenko2015:IB", "williamson2022:IB", "williamson2022:II")
    """Jerlov water types as ``source:type`` (sources and types of the jerlov package),
    from clear oceanic I (gate crisp at 3 m, red gone by 9 m) to II (faded at 9 m)."""
    veil_brightness: tuple[float, float] = (0.12, 0.45)
    """Linear brightness (max channel, 0-1) of the veiling light B at infinite range."""
    light_elevation_deg: tuple[float, float] = (60.0, 120.0)
    """Sun elevation over the horizon, deg (90 = overhead); the paper's fork: U(60, 120)."""
    light_intensity: tuple[float, float] = (1.0, 1.4)
    """Light intensity multiplier; the paper's fork: U(1.0, 1.4)."""
    noise_sigma: tuple[float, float] = (0.0, 6.0)
    """Gaussian sensor noise, standard deviation in 8-bit levels."""
    blur_sigma: tuple[float, float] = (0.0, 1.2)
    """Gaussian blur (forward scatter, focus), pixels at 416 px; 0 = none."""
    colour_cast: float = 0.08
    """Per-channel white-balance error: each gain drawn from U(1 - x, 1 + x)."""

    def __post_init__(self) -> None:
        if not self.types:
            raise ValueError("WaterConfig.types must name at least one water type")
        for name in ("veil_brightness", "light_elevation_deg", "light_intensity", "noise_sigma", "blur_sigma"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"WaterConfig.{name} must be (low, high) with low <= high, got {(lo, hi)}")
        if not (0 <= self.veil_brightness[0] and self.veil_brightness[1] <= 1):
            raise ValueError(f"veil_brightness must lie in [0, 1], got {self.veil_brightness}")
        if self.noise_sigma[0] < 0 or self.blur_sigma[0] < 0:
            raise ValueError("noise_sigma and blur_sigma must be >= 0")
        if not 0 <= self.colour_cast < 1:
            raise ValueError(f"colour_cast must lie in [0, 1), got {self.colour_cast}")
        for t in self.types:
            water_optics(t)  # fails early, naming the bad type


@dataclass(frozen=True)
class WaterOptics:
    """What jerlov gives for one water type, tabulated over depth."""

    name: str
    beta: np.ndarray
    """c = a + b at R/G/B, 1/m (beta_D = beta_B)."""
    depths: np.ndarray
    illumination: np.ndarray
    """(len(depths), 3) linear RGB of the downwelling light relative to the surface."""
    veil_hue: np.ndarray
    """(len(depths), 3) linear RGB hue of B, max channel 1."""
    caveats: tuple[str, ...]

    def at_depth(self, depth: float) -> tuple[np.ndarray, np.ndarray]:
        d = float(np.clip(depth, self.depths[0], self.depths[-1]))
        ill = np.array([np.interp(d, self.depths, self.illumination[:, k]) for k in range(3)])
        hue = np.array([np.interp(d, self.depths, self.veil_hue[:, k]) for k in range(3)])
        return ill, hue / hue.max()


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


@lru_cache(maxsize=None)
def water_optics(spec: str) -> WaterOptics:
    """Tabulate one ``source:type`` water with jerlov (cached per process)."""
    import jerlov

    source, sep, wtype = spec.partition(":")
    if not sep or not source or not wtype:
        raise ValueError(f"water type {spec!r} must be written 'source:type', e.g. 'williamson2022:II'; "
                         f"sources: {', '.join(jerlov.SOURCES)}")
    caught: list[str] = []
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        try:
            water = jerlov.water(wtype, source=source)
            beta = np.asarray(water.c(np.array(RGB_WAVELENGTHS_NM)), dtype=float)
            dwl, dval = jerlov.d65()
            surface = np.interp(_SPECTRUM_NM, dwl, dval)
            ill_rows, veil_rows = [], []
            for depth in _DEPTHS:
                descent = jerlov.descend(wtype, float(depth), _SPECTRUM_NM)
                ed = surface * descent.transmittance
                veil = jerlov.veiling_radiance_estimate(water, ed, _SPECTRUM_NM,
                                                        backscatter_ratio=_PETZOLD_BB_RATIO)
                ill_rows.append(_srgb_to_linear(jerlov.spectrum_to_srgb(ed, _SPECTRUM_NM, white=surface)))
                veil_rows.append(_srgb_to_linear(jerlov.spectrum_to_srgb(veil, _SPECTRUM_NM, white=surface)))
        except (KeyError, ValueError, LookupError) as exc:
            raise ValueError(f"water type {spec!r} is not available from jerlov: {exc}") from exc
        caught = sorted({f"{w.category.__name__}: {w.message}" for w in record})
    beta = np.asarray(beta)
    veil = np.asarray(veil_rows)
    if not np.all(np.isfinite(beta)) or not np.all(np.isfinite(veil)) or np.any(veil.max(axis=1) <= 0):
        raise ValueError(f"water type {spec!r}: jerlov gives no complete attenuation/veiling colour at 450-650 nm "
                         f"(c = {beta.tolist()}); choose another type or source")
    return WaterOptics(name=spec, beta=beta, depths=_DEPTHS.copy(), illumination=np.asarray(ill_rows),
                       veil_hue=np.maximum(veil, 1e-6), caveats=tuple(caught))


@dataclass(frozen=True)
class WaterSample:
    """The water, light and camera effects of one image (all recorded in the manifest)."""

    water_type: str
    beta: tuple[float, float, float]
    veil: tuple[float, float, float]
    """B, linear RGB."""
    illumination: tuple[float, float, float]
    light_direction: tuple[float, float, float]
    light_intensity: float
    noise_sigma: float
    blur_sigma: float
    gains: tuple[float, float, float]

    def to_dict(self) -> dict:
        return {k: (list(np.round(v, 6)) if isinstance(v, tuple) else (round(v, 6) if isinstance(v, float) else v))
                for k, v in self.__dict__.items()}


def sample_water(rng: np.random.Generator, config: WaterConfig, depth: float) -> WaterSample:
    """Draw the conditions of one image for a camera at ``depth`` m."""
    name = config.types[int(rng.integers(len(config.types)))]
    optics = water_optics(name)
    illumination, hue = optics.at_depth(depth)
    veil = hue * rng.uniform(*config.veil_brightness)
    elevation = np.radians(rng.uniform(*config.light_elevation_deg))
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    direction = (np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation))
    gains = rng.uniform(1.0 - config.colour_cast, 1.0 + config.colour_cast, size=3)
    return WaterSample(
        water_type=name,
        beta=tuple(float(v) for v in optics.beta),
        veil=tuple(float(v) for v in veil),
        illumination=tuple(float(v) for v in illumination),
        light_direction=tuple(float(v) for v in direction),
        light_intensity=float(rng.uniform(*config.light_intensity)),
        noise_sigma=float(rng.uniform(*config.noise_sigma)),
        blur_sigma=float(rng.uniform(*config.blur_sigma)),
        gains=tuple(float(v) for v in gains),
    )


_TO_LINEAR = _srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)
_ENCODE_STEPS = 4096
_TO_SRGB = np.clip(np.where(np.linspace(0, 1, _ENCODE_STEPS) <= 0.0031308,
                            12.92 * np.linspace(0, 1, _ENCODE_STEPS),
                            1.055 * np.linspace(0, 1, _ENCODE_STEPS) ** (1 / 2.4) - 0.055) * 255.0 + 0.5,
                   0, 255).astype(np.uint8)


def apply_water(rgb: np.ndarray, rng_range: np.ndarray, sample: WaterSample, noise_seed: np.random.Generator,
                scale: float = 1.0) -> np.ndarray:
    """The formation model, then camera effects, on an sRGB uint8 render (H, W, 3), with
    ``rng_range`` the range in metres per pixel. ``scale`` is the image width / 416, so blur
    is in the same angular units at every size.

    Written as ``I = B + (J E - B) exp(-beta r)`` (the same equation, fewer passes), with
    OpenCV's vectorized kernels where numpy would take several times longer."""
    linear = cv2.LUT(rgb, _TO_LINEAR_LUT)
    h, w = rng_range.shape
    beta = np.asarray(sample.beta, dtype=np.float32)
    transmission = cv2.exp(cv2.multiply(cv2.merge([rng_range, rng_range, rng_range]),
                                        tuple(float(-b) for b in beta) + (0.0,)))
    gain = np.asarray(sample.gains, dtype=np.float32)
    veil = np.asarray(sample.veil, dtype=np.float32) * gain
    lit = np.asarray(sample.illumination, dtype=np.float32) * gain
    direct = cv2.multiply(linear, tuple(float(v) for v in lit) + (0.0,))
    out = cv2.add(cv2.multiply(cv2.subtract(direct, tuple(float(v) for v in veil) + (0.0,)), transmission),
                  tuple(float(v) for v in veil) + (0.0,))
    if sample.blur_sigma * scale > 0.05:
        out = cv2.GaussianBlur(out, (0, 0), sample.blur_sigma * scale)
    top = (_ENCODE_STEPS - 1.0,) * 4  # a bare float would be Scalar(v, 0, 0, 0) to OpenCV
    index = cv2.min(cv2.max(cv2.multiply(out, top), 0.0), top).astype(np.uint16)
    encoded = _TO_SRGB[index]
    if sample.noise_sigma > 0:
        # a window of a fixed bank of gaussian noise at an offset drawn from the image's
        # stream: deterministic per image and 20x cheaper than drawing H*W*3 normals
        bank = _noise_bank(h, w)
        oy, ox = (int(v) for v in noise_seed.integers(0, _NOISE_MARGIN + 1, size=2))
        noisy = cv2.scaleAdd(bank[oy:oy + h, ox:ox + w], float(sample.noise_sigma), encoded.astype(np.float32))
        encoded = cv2.convertScaleAbs(cv2.max(noisy, 0.0))  # rounds and saturates to 0..255
    return encoded


_NOISE_MARGIN = 97


@lru_cache(maxsize=4)
def _noise_bank(h: int, w: int) -> np.ndarray:
    return np.random.default_rng(20210607).standard_normal((h + _NOISE_MARGIN, w + _NOISE_MARGIN, 3),
                                                           dtype=np.float32)


_TO_LINEAR_LUT = _TO_LINEAR.reshape(1, 256).repeat(3, axis=0).T.reshape(256, 1, 3).copy()
