"""The vision configurations of the paper's Table 6, selectable by name, plus ``oracle-bb``.

Every configuration is: which visual input (the bounding box, a YOLO feature map, the
built-in CNN on the image), optional trainable Vision-FC layers after the map, and the
Data-Processing FC layers over [vision features, acceleration, angular velocity,
rotation, depth] that feed the LSTM (Fig. 3-5).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

MAPS = ("basic", "raw")
SENSOR_DIM = 10
"""What every configuration reads besides vision: IMU (9: acceleration, angular velocity,
rotation) and depth (1)."""
BOX_DIM = 5
"""The box [C, x, y, w, h]."""


@dataclass(frozen=True)
class FeatureSpec:
    name: str
    vision: str
    """'bbox' (box only), 'basic' or 'raw' (YOLO map), 'conv' (built-in CNN) or 'oracle'."""
    with_bbox: bool
    """Also feed the detector's (or the oracle's) box [C, x, y, w, h]."""
    vision_fc: tuple[int, ...]
    """Trainable Vision-FC layers after the map / CNN (the '-fc' variants)."""
    dp_fc: tuple[int, ...]
    """Data-Processing FC layers (Table 6)."""
    description: str

    @property
    def reads_box(self) -> bool:
        """The policy reads a box [C, x, y, w, h] (the detector's or the oracle's)."""
        return self.with_bbox or self.vision in ("bbox", "oracle")

    @property
    def reads_map(self) -> bool:
        """The policy reads a flattened YOLO map (``basic`` or ``raw``)."""
        return self.vision in MAPS

    @property
    def reads_pixels(self) -> bool:
        """The policy reads something image-shaped (a map or the image itself), so it cannot
        be swapped for a box-only configuration."""
        return self.vision in (*MAPS, "conv")

    @property
    def is_oracle(self) -> bool:
        """The privileged box from the env (a teacher's input, never a deployable policy's)."""
        return self.vision == "oracle"

    def input_size(self, tap_sizes: dict[str, int] | None = None) -> int | str:
        """Length of the Data-Processing input before any map (SENSOR_DIM + BOX_DIM if a box
        is read); with ``tap_sizes`` the map's length is added, else '+map' / '+image'."""
        size = SENSOR_DIM + (BOX_DIM if self.reads_box else 0)
        if self.reads_map:
            return size + tap_sizes[self.vision] if tap_sizes else f"{size}+map"
        if self.vision == "conv":
            return f"{size}+image"
        return size

    @property
    def needs_image(self) -> bool:
        """The env must render camera images (for the CNN or the detector)."""
        return self.vision != "oracle"

    @property
    def needs_detector(self) -> bool:
        return self.vision in ("bbox", "basic", "raw") or (self.vision == "conv" and self.with_bbox)

    @property
    def keeps_image(self) -> bool:
        """The policy reads the raw image (the built-in CNN is trained end to end)."""
        return self.vision == "conv"

    @property
    def detector_taps(self) -> tuple[str, ...]:
        taps = []
        if self.reads_map:
            taps.append(self.vision)
        if self.reads_box:
            taps.append("bbox")
        return tuple(taps) if self.needs_detector else ()


def _specs() -> dict[str, FeatureSpec]:
    specs = {"bbox": FeatureSpec("bbox", "bbox", True, (), (64, 64, 64, 64),
                                 "the paper's 'default': the detector's box [C, x, y, w, h] (Eq. 9)")}
    for base, fc, dp in (("conv", (256,), (256, 64, 64, 64)), ("raw", (1024, 256), (1024, 256, 64, 64)),
                         ("basic", (1024, 256), (1024, 256, 64, 64))):
        what = {"conv": "built-in CNN (Nature DQN) on the image, trained end to end",
                "raw": "YOLO penultimate feature map", "basic": "YOLO early feature map"}[base]
        for bb in (False, True):
            for with_fc in (False, True):
                name = base + ("-bb" if bb else "") + ("-fc" if with_fc else "")
                specs[name] = FeatureSpec(name, base, bb, fc if with_fc else (), (64, 64, 64, 64) if with_fc else dp,
                                          what + (" + box" if bb else "") + (" + Vision FC" if with_fc else ""))
    specs["oracle-bb"] = FeatureSpec("oracle-bb", "oracle", True, (), (64, 64, 64, 64),
                                     "ground-truth box from the env (privileged), same layout as 'bbox'")
    return specs


FEATURES: dict[str, FeatureSpec] = _specs()
ALIASES = {"default": "bbox"}


def get_feature(name: str) -> FeatureSpec:
    """The spec of ``name``; an unknown name gets the closest names suggested."""
    key = ALIASES.get(name, name)
    if key in FEATURES:
        return FEATURES[key]
    close = difflib.get_close_matches(name, list(FEATURES) + list(ALIASES), n=3)
    hint = f" Did you mean {', '.join(close)}?" if close else ""
    raise ValueError(f"unknown feature configuration {name!r}; known: {', '.join(FEATURES)}.{hint}")
