"""Detector features for a batch of environments: one detector call per step for all envs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gatevision.features.registry import FeatureSpec
from gatevision.tinyyolo.runtime import GateDetector


class DetectorFeaturizer:
    """Turns a batch of camera images (N, H, W, 3) into the flattened taps a feature
    configuration needs (``bbox``: (N, 5); ``basic``/``raw``: (N, C*S*S)), with one
    ONNX Runtime (or torch) call for the whole batch."""

    def __init__(self, spec: FeatureSpec, detector: str | Path, image_size: int, threads: int | None = None,
                 spinning: bool = True) -> None:
        if not spec.needs_detector:
            raise ValueError(f"feature configuration {spec.name!r} uses no detector")
        path = Path(detector)
        if not path.is_file():
            raise FileNotFoundError(f"detector file {str(path)!r} does not exist; train one with "
                                    f"gatevision-train-yolo and export it with gatevision-export-onnx")
        self.spec = spec
        self.detector = GateDetector(path, threads=threads, spinning=spinning)
        if image_size < self.detector.input_size:
            raise ValueError(f"the env renders {image_size}x{image_size} images but the detector {str(path)!r} "
                             f"expects {self.detector.input_size}x{self.detector.input_size}: upsampling would feed it "
                             f"images unlike its training data; render at >= {self.detector.input_size}")
        self.taps = spec.detector_taps
        self.sizes = {k: int(np.prod(self.detector.tap_shapes[k])) for k in self.taps}

    def __call__(self, images: np.ndarray) -> dict[str, np.ndarray]:
        out = self.detector(images, outputs=self.taps)
        return {k: v.reshape(len(images), -1).astype(np.float32) for k, v in out.items()}
