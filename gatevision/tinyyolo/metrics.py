"""Detection metrics for a one-box-per-image detector: IoU, precision/recall/AP, FPR."""

from __future__ import annotations

import numpy as np

IOU_THRESHOLDS = np.round(np.arange(0.5, 0.96, 0.05), 2)
"""IoU thresholds of AP@0.5:0.95 (COCO's 0.50, 0.55, ..., 0.95)."""

DEFAULT_THRESHOLD = 0.5
"""Confidence threshold of a model that has no chosen one (the usual YOLO default; every
training run chooses its own with ``choose_threshold`` and saves it with the weights), and
the first candidate of that choice."""


def saved_threshold(meta: dict, source: str) -> float:
    """The operating threshold saved with a model (``meta``: a checkpoint payload or the ONNX
    metadata); a model without one gets DEFAULT_THRESHOLD, with a warning naming ``source``."""
    if "threshold" in meta:
        return float(meta["threshold"])
    import warnings

    warnings.warn(f"{source!r} holds no chosen confidence threshold; using {DEFAULT_THRESHOLD}", stacklevel=3)
    return DEFAULT_THRESHOLD


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise IoU of (N, 4) (cx, cy, w, h) boxes."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ax0, ay0, ax1, ay1 = a[:, 0] - a[:, 2] / 2, a[:, 1] - a[:, 3] / 2, a[:, 0] + a[:, 2] / 2, a[:, 1] + a[:, 3] / 2
    bx0, by0, bx1, by1 = b[:, 0] - b[:, 2] / 2, b[:, 1] - b[:, 3] / 2, b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2
    iw = np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0, None)
    ih = np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0, None)
    inter = iw * ih
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def best_ious(pred: np.ndarray, gt_boxes: list[np.ndarray]) -> np.ndarray:
    """IoU of each image's predicted box with its best-matching ground-truth box (0 for
    negatives)."""
    out = np.zeros(len(pred))
    for i, gt in enumerate(gt_boxes):
        if len(gt):
            out[i] = box_iou(np.repeat(pred[i:i + 1, 1:5], len(gt), axis=0), gt).max()
    return out


def average_precision(conf: np.ndarray, tp: np.ndarray, n_gt: int) -> float:
    """All-point interpolated AP (VOC 2010+) of detections ranked by confidence."""
    if n_gt == 0:
        return float("nan")
    order = np.argsort(-conf, kind="stable")
    tp = tp[order].astype(float)
    fp = 1.0 - tp
    recall = np.cumsum(tp) / n_gt
    precision = np.cumsum(tp) / np.maximum(np.cumsum(tp) + np.cumsum(fp), 1e-12)
    mrec = np.concatenate([[0.0], recall, [recall[-1] if len(recall) else 0.0]])
    mpre = np.concatenate([[1.0], precision, [0.0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))


def _at_or_above(values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """How many of ``values`` are >= each of ``t`` (sorted counting: O(N log N), no N x T table)."""
    return len(values) - np.searchsorted(np.sort(values), t, side="left")


def threshold_curve(conf: np.ndarray, ious: np.ndarray, positive: np.ndarray) -> dict[str, np.ndarray]:
    """At each candidate threshold t (every confidence seen, DEFAULT_THRESHOLD and 1.0, rising):
    recall@0.5, precision@0.5, F1 and the share of negatives with a box of confidence >= t
    (``fpr``), as arrays of the candidates' order."""
    conf, ious, positive = np.asarray(conf, float), np.asarray(ious, float), np.asarray(positive, bool)
    t = np.unique(np.concatenate([conf, [DEFAULT_THRESHOLD, 1.0]]))
    det = _at_or_above(conf, t)
    tp = _at_or_above(conf[positive & (ious >= 0.5)], t)
    fp = det - tp
    n_gt, n_neg = int(positive.sum()), int((~positive).sum())
    return {"threshold": t, "recall": tp / max(n_gt, 1), "precision": tp / np.maximum(tp + fp, 1),
            "f1": 2 * tp / np.maximum(2 * tp + fp + (n_gt - tp), 1),
            "fpr": _at_or_above(conf[~positive], t) / max(n_neg, 1)}


def check_max_fpr(max_fpr: float | None) -> None:
    """A false-positive cap is None or a share of negatives in [0, 1]."""
    if max_fpr is not None and not 0.0 <= max_fpr <= 1.0:
        raise ValueError(f"max_fpr must be a share of negatives in [0, 1] or None, got {max_fpr!r}")


def pick_threshold(curve: dict[str, np.ndarray], max_fpr: float | None = None) -> float:
    """The threshold of highest F1 on a ``threshold_curve`` (the lowest of equals), only among
    those at which at most ``max_fpr`` of the negatives get a box. When none meets the cap
    (negatives boxed at confidence 1.0), the thresholds of the fewest false positives are the
    candidates, with a warning: a training run under a cap never stops on it."""
    check_max_fpr(max_fpr)
    allowed = np.ones(len(curve["threshold"]), bool) if max_fpr is None else curve["fpr"] <= max_fpr + 1e-12
    if not allowed.any():
        import warnings

        warnings.warn(f"no threshold keeps the false positives at or below {max_fpr}: even at 1.0 "
                      f"{float(curve['fpr'].min()):.1%} of the negatives have a box; using the thresholds of that share",
                      stacklevel=3)
        allowed = curve["fpr"] <= curve["fpr"].min() + 1e-12
    f1 = np.where(allowed, curve["f1"], -1.0)
    return float(curve["threshold"][np.flatnonzero(f1 >= f1.max() - 1e-12)[0]])


def choose_threshold(conf: np.ndarray, ious: np.ndarray, positive: np.ndarray, max_fpr: float | None = None) -> float:
    """Operating confidence threshold: the one maximizing F1 at IoU 0.5 on this data (the
    lowest of equals). ``max_fpr``: only among thresholds at which at most that share of the
    negatives gets a box (a cap on false positives, e.g. 0.05 for issue 9's real-photo target;
    with no negatives it binds nothing; ``pick_threshold``)."""
    return pick_threshold(threshold_curve(conf, ious, positive), max_fpr)


def detection_metrics(pred: np.ndarray, gt_boxes: list[np.ndarray], threshold: float | None = None,
                      max_fpr: float | None = None) -> dict:
    """Metrics of one (N, 5) [C, x, y, w, h] prediction per image against the ground truth.

    ``threshold`` None chooses the operating threshold on this data (``choose_threshold``, with
    its false-positive cap ``max_fpr``).
    """
    pred = np.asarray(pred, dtype=np.float64)
    positive = np.array([len(g) > 0 for g in gt_boxes])
    conf = pred[:, 0]
    ious = best_ious(pred, gt_boxes)
    n_gt = int(positive.sum())
    if threshold is None:
        threshold = choose_threshold(conf, ious, positive, max_fpr=max_fpr)
    det = conf >= threshold
    tp50 = det & positive & (ious >= 0.5)
    out = {
        "images": len(pred), "positives": n_gt, "negatives": int((~positive).sum()),
        "threshold": float(threshold),
        "mean_iou": float(ious[positive].mean()) if n_gt else float("nan"),
        "median_iou": float(np.median(ious[positive])) if n_gt else float("nan"),
        "frac_iou_below_0.3": float((ious[positive] < 0.3).mean()) if n_gt else float("nan"),
        "precision_50": float(tp50.sum() / max(det.sum(), 1)),
        "recall_50": float(tp50.sum() / max(n_gt, 1)),
        "fpr_negatives": float((det & ~positive).sum() / max((~positive).sum(), 1)),
        "ap_50": average_precision(conf, positive & (ious >= 0.5), n_gt),
        "ap_50_95": float(np.mean([average_precision(conf, positive & (ious >= t), n_gt) for t in IOU_THRESHOLDS])),
    }
    return out


def iou_histogram(pred: np.ndarray, gt_boxes: list[np.ndarray], bins: int = 20) -> tuple[list[int], list[float]]:
    positive = np.array([len(g) > 0 for g in gt_boxes])
    ious = best_ious(np.asarray(pred), gt_boxes)[positive]
    counts, edges = np.histogram(ious, bins=bins, range=(0.0, 1.0))
    return counts.tolist(), edges.tolist()


def format_metrics(m: dict) -> str:
    rows = [("images (pos/neg)", f"{m['images']} ({m['positives']}/{m['negatives']})"),
            ("threshold", f"{m['threshold']:.3f}"), ("mean IoU (positives)", f"{m['mean_iou']:.4f}"),
            ("median IoU", f"{m['median_iou']:.4f}"), ("IoU < 0.3", f"{m['frac_iou_below_0.3']:.2%}"),
            ("precision @0.5", f"{m['precision_50']:.4f}"), ("recall @0.5", f"{m['recall_50']:.4f}"),
            ("AP @0.5", f"{m['ap_50']:.4f}"), ("AP @0.5:0.95", f"{m['ap_50_95']:.4f}"),
            ("FPR on negatives", f"{m['fpr_negatives']:.2%}")]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
