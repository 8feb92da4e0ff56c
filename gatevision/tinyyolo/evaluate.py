"""One detector evaluation: a .pt or .onnx detector on a YOLO-layout split, the metrics of
``metrics.detection_metrics`` at the model's own operating threshold (or a given one)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gatevision.tinyyolo.data import YoloDataset
from gatevision.tinyyolo.metrics import detection_metrics
from gatevision.tinyyolo.runtime import GateDetector


def predict_split(detector: GateDetector, ds: YoloDataset, batch: int = 32) -> np.ndarray:
    """(N, 5) boxes [C, x, y, w, h] for every image of ``ds``, in batches."""
    preds = [detector([ds.read(i) for i in range(s, min(s + batch, len(ds)))], outputs=("bbox",))["bbox"]
             for s in range(0, len(ds), batch)]
    return np.concatenate(preds) if preds else np.zeros((0, 5), np.float32)


def evaluate_detector(weights: str | Path | GateDetector, data: str | Path, split: str = "test",
                      threshold: float | None = None, batch: int = 32, missing_labels: str = "error",
                      kinds: tuple[str, ...] | None = None) -> dict:
    """Metrics of ``weights`` on ``data``'s ``split``; ``threshold`` None: the model's own;
    ``missing_labels`` 'negative' reads an image without a label file as a negative (real
    photos of other pool objects), 'error' (default) refuses it; ``kinds``: only the images of
    these manifest kinds of a gatevision-datagen dataset (``YoloDataset.of_kinds``; None: all)."""
    if not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch size must be an integer >= 1, got {batch!r}")
    if threshold is not None and not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must be a box confidence in [0, 1], got {threshold!r}")
    det = weights if isinstance(weights, GateDetector) else GateDetector(weights)
    ds = YoloDataset.load(data, split, missing_labels=missing_labels)
    if kinds is not None:
        ds = ds.of_kinds(kinds)
    return detection_metrics(predict_split(det, ds, batch), ds.boxes,
                             threshold=det.threshold if threshold is None else threshold)
